"""Section 4's claims, for every law on every DOF of Table 3, on config/scenarios/section4.yaml.

Section 4 reports: PD's errors stay bounded (and, Sec. 3.1, do not vanish: it tracks with a
lasting error); EL and NL drive dx and dv to zero; AEL and ANL drive dv to zero with bounded
estimates that converge to constants, while dx does not vanish; eANL drives both to zero.
The PID baseline (7) of Sec. 1.2, run beside PD: bounded with a lasting tracking error as well,
but without PD's constant offset b / k_p; and the model-based laws outperform it too.

The paper's simulations are continuous in time; ours are sampled data (T = 10 ms, zero-order
hold, docs/design.md), so "zero" can only mean "zero up to an error that vanishes with T". Every
test therefore either compares a run at T with the same run at T/2 (a discretisation effect halves,
a property of the closed loop does not), or uses a number derived from the equations. The
analysis window is 60 s, three reference periods, so periodic parts average out (conftest).
"""

from __future__ import annotations

import numpy as np
import pytest

from rov_control.core.laws import lyapunov_adaptive
from rov_sim.params import DOF_NAMES

DOFS = list(range(len(DOF_NAMES)))
DOF_IDS = list(DOF_NAMES)
ADAPTIVE = ('ael', 'anl', 'eanl')


def initial_dv(study, law: str) -> np.ndarray:
    """|dv(0)| = |v_d(0) - v(0)|: the vehicle starts at rest, the reference does not."""
    return np.abs(study.series('dv', law)[0])


def residual_position_error(study, law: str) -> np.ndarray:
    """The position error c at which AEL/ANL settle, per DOF, from the equations.

    The buoyancy component of the regressor is 1, so (25)/(31) give b^' = gamma_b dv = gamma_b dx'
    and b^(t) - b^(0) = gamma_b (dx(t) - dx(0)) in continuous time. Our Euler update sums
    T dv_k, which is the trapezoid rule plus T (dv(0) - dv(t)) / 2, hence
        b^(t) - b^(0) = gamma_b (dx(t) - dx(0) + T dv(0) / 2)        (dv(t) -> 0).
    With dv -> 0 and dPsi -> const, (23)/(29) average over whole reference periods to
    kp dx + db = 0 (vd', v_d and v_d|v_d| average to zero over a period), so dx -> c with
        c = (gamma_b (dx(0) - T dv(0) / 2) - db(0)) / (kp + gamma_b),   db(0) = b^(0) - b.
    With section4.yaml's b^(0) = 0 and gamma_b = kp this is b / (2 kp) - T dv(0) / 4 != 0.
    """
    scenario = study.scenario(law)
    kp = scenario.controller.kp
    gamma_b = scenario.controller.gamma[:, 3]
    db0 = scenario.controller.psi_hat0[:, 3] - scenario.plant.buoyancy
    dx0 = study.series('dx', law)[0]
    dv0 = study.series('dv', law)[0]
    return (gamma_b * (dx0 - study.period * dv0 / 2.0) - db0) / (kp + gamma_b)


def test_section4_covers_every_law_and_dof(section4):
    """The documented study is the paper's: its six laws and the PID baseline (7), the four DOFs
    of Table 3, 600 s."""
    assert [s.label for s in section4.scenarios] == ['pd', 'pid', 'el', 'nl', 'ael', 'anl',
                                                     'eanl']
    for scenario in section4.scenarios:
        assert scenario.dof_names == DOF_NAMES
        assert scenario.duration == 600.0
        assert scenario.control_period == 0.01
        assert scenario.plant_substeps == 10
    # No run diverged and every record is finite.
    assert not np.any(section4.result.diverged)
    for name in ('x', 'v', 'tau', 'dx', 'dv', 'psi_hat'):
        assert np.all(np.isfinite(getattr(section4.result, name)))


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
@pytest.mark.parametrize('law', ['pd', 'pid'])
def test_pd_errors_stay_bounded_and_do_not_vanish(section4, section4_half, law, dof):
    """PD (8), Fig. 1: bounded errors that settle to a lasting periodic error, not to zero;
    and so do PID's (7): its integral acts on the mean error only."""
    for name in ('dx', 'dv'):
        peaks = section4.window_max(name, law)[:, dof]
        # Bounded and settled: a periodic steady state, the last two windows (whole periods)
        # have the same peak error to 1% -- neither growing nor decaying.
        np.testing.assert_allclose(peaks[-1], peaks[-2], rtol=0.01)
        # Not a discretisation effect: halving T leaves the final error unchanged (to 1%),
        # so it survives in the continuous-time limit, whereas EL/NL's halves (next test).
        half = section4_half.window_max(name, law)[-1, dof]
        np.testing.assert_allclose(half, peaks[-1], rtol=0.01)
        # And it is far from the discretisation floor: >= 100x the final error of NL at the
        # same T (NL's final error is that floor, shown first order in T below).
        assert peaks[-1] >= 100.0 * section4.window_max(name, 'nl')[-1, dof]


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
def test_pid_removes_the_constant_offset_pd_keeps(section4, dof):
    """PD's mean error over whole periods is b / k_p; PID's is zero.

    At the periodic steady state, averaging (10) over whole reference periods: m v' averages to
    zero and so does the drag (the loop with b is the loop without b, which is half-wave
    symmetric, shifted by dx = b / k_p), so k_p mean(dx) = b for PD. PID's integral is periodic
    there and changes by T sum(dx_k) over a window of whole periods: mean(dx) = 0.
    """
    scenario = section4.scenario('pd')
    offset = scenario.plant.buoyancy[dof] / scenario.controller.kp[dof]
    assert abs(offset) > 0                     # b != 0 in every DOF of Table 3
    np.testing.assert_allclose(section4.final('dx', 'pd')[:, dof].mean(), offset, rtol=0.02)
    assert abs(section4.final('dx', 'pid')[:, dof].mean()) < 0.01 * abs(offset)
    # The same gains kp, kd: the integral is the only difference.
    pid = section4.scenario('pid').controller
    np.testing.assert_array_equal(pid.kp, scenario.controller.kp)
    np.testing.assert_array_equal(pid.kd, scenario.controller.kd)
    assert pid.ki[dof] > 0


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
@pytest.mark.parametrize('baseline', ['pd', 'pid'])
def test_model_based_laws_outperform_the_baselines(section4, baseline, dof):
    """Conclusion: the model-based laws track better than PD, and (beyond the paper) better
    than the PID baseline (7): RMS dx and dv over the whole run, transient included."""
    def rms(name: str, law: str) -> float:
        return float(np.sqrt(np.mean(section4.series(name, law)[:, dof] ** 2)))

    for law in ('el', 'nl', *ADAPTIVE):
        for name in ('dx', 'dv'):
            assert rms(name, law) < rms(name, baseline), (law, name)


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
@pytest.mark.parametrize('law', ['el', 'nl'])
def test_el_nl_drive_dx_dv_to_discretisation_level_zero(section4, section4_half, law, dof):
    """EL (11) / NL (15), Figs. 2-3: dx, dv -> 0; here: the residual is O(T), first order."""
    for name in ('dx', 'dv'):
        at_t = section4.window_max(name, law)[-1, dof]
        at_half = section4_half.window_max(name, law)[-1, dof]
        # First order in T: halving T halves the final error. 0.5 +- 0.1 allows for the
        # higher-order terms of the zero-order hold; a residual that did not vanish with T
        # (like PD's, ratio 1.0) fails.
        np.testing.assert_allclose(at_half / at_t, 0.5, atol=0.1)
    # The transient from rest has gone: the final velocity error is < 1% of dv(0).
    assert section4.window_max('dv', law)[-1, dof] < 0.01 * initial_dv(section4, law)[dof]


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
@pytest.mark.parametrize('law', ADAPTIVE)
def test_adaptive_laws_drive_dv_to_zero(section4, law, dof):
    """AEL, ANL, eANL, Figs. 4-6: dv -> 0 (Sec. 3.4 item 6, 3.5 item 7).

    Convergence is asymptotic and 600 s is finite, so the test asks for what a finite run can
    show: the peak |dv| falls in every 60 s window after the first (no plateau, no growth), and
    by the final window it is below 1% of the initial velocity error dv(0).
    """
    peaks = section4.window_max('dv', law)[:, dof]
    assert np.all(np.diff(peaks[1:]) < 0), peaks
    assert peaks[-1] < 0.01 * initial_dv(section4, law)[dof]


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
@pytest.mark.parametrize('law', ADAPTIVE)
def test_adaptive_estimates_bounded_and_converging(section4, law, dof):
    """Psi^ stays bounded (Sec. 3.4 items 1-2) and Psi^' -> 0 (item 7): it converges to a constant.

    The paper claims convergence to *a* value, not to the true Psi (d_Q and d_L trade off:
    v_d|v_d| and v_d are 98% correlated over a sinusoid), so only that is tested.
    """
    scenario = section4.scenario(law)
    plant, controller = scenario.plant, scenario.controller
    gamma = controller.gamma[dof]
    psi_hat = section4.series('psi_hat', law)[:, dof]
    d_psi = psi_hat - plant.psi[dof]
    eps = controller.epsilon[dof] if law == 'eanl' else 0.0
    w = lyapunov_adaptive(section4.series('dx', law)[:, dof], section4.series('dv', law)[:, dof],
                          d_psi, plant.mass[dof], controller.kp[dof], gamma, eps)
    # Bounded, with the bound the paper's argument gives: the parameter part of (24)/(30)/(33)
    # never exceeds W(0) (for (33), eps^2 <= kp/m makes the rest of W non-negative).
    assert eps ** 2 <= controller.kp[dof] / plant.mass[dof]
    parameter_energy = 0.5 * np.sum(d_psi ** 2 / gamma, axis=-1)
    assert parameter_energy.max() <= w[0]
    # Converging: the distance moved per 60 s window, in the metric of (24) (Gamma^-1, so the
    # four parameters are comparable), falls every window and in the last window is below 5%
    # of the first window's -- the estimates are settling, not wandering.
    windows = section4.windows('psi_hat', law)[:, :, dof]
    step = windows[:, -1] - windows[:, 0]
    drift = np.sqrt(np.sum(step ** 2 / gamma, axis=-1))
    assert np.all(np.diff(drift) < 0), drift
    assert drift[-1] < 0.05 * drift[0]


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
@pytest.mark.parametrize('law', ['ael', 'anl'])
def test_ael_anl_position_error_settles_at_predicted_nonzero_value(section4, section4_half,
                                                                   law, dof):
    """AEL/ANL: dx does not vanish (Sec. 3.4-3.5, Figs. 4-5); it settles at c (see above)."""
    for study in (section4, section4_half):
        c = residual_position_error(study, law)[dof]
        mean_dx = study.final('dx', law)[:, dof].mean()
        # 2%: the prediction neglects the still-decaying dv (< 1% of dv(0), previous test) and
        # the O(T^2) remainder of the trapezoid rule. c != 0, so 2% excludes zero.
        np.testing.assert_allclose(mean_dx, c, rtol=0.02)
    # The offset is a property of the continuous-time loop, not of T: its T -> 0 limit is
    # (gamma_b dx(0) - db(0)) / (kp + gamma_b) = b / (2 kp) here, nonzero in every DOF.
    scenario = section4.scenario(law)
    limit = scenario.plant.buoyancy[dof] / (2.0 * scenario.controller.kp[dof])
    assert abs(limit) > 0
    np.testing.assert_allclose(scenario.controller.gamma[dof, 3], scenario.controller.kp[dof])
    np.testing.assert_allclose(scenario.controller.psi_hat0[dof], 0.0, atol=0)


@pytest.mark.parametrize('dof', DOFS, ids=DOF_IDS)
def test_eanl_drives_dx_and_dv_to_zero(section4, section4_half, dof):
    """eANL (27)+(34), Fig. 6: both errors -> 0; the eps dx term removes ANL's offset c."""
    for study in (section4, section4_half):
        final_dx = study.final('dx', 'eanl')[:, dof]
        c = residual_position_error(study, 'anl')[dof]
        # No offset: the mean position error is below 1% of the offset ANL settles at.
        assert abs(final_dx.mean()) < 0.01 * abs(c)
        # And the peak is at the floor of NL, the exact-model law, at the same T.
        assert np.abs(final_dx).max() <= study.window_max('dx', 'nl')[-1, dof]
    # Still falling in every window after the first (dv: test_adaptive_laws_drive_dv_to_zero).
    peaks = section4.window_max('dx', 'eanl')[:, dof]
    assert np.all(np.diff(peaks[1:]) < 0), peaks

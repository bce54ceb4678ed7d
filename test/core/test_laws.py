"""The six laws reproduce the paper's closed-loop equations (12), (16), (22), (28)."""

from __future__ import annotations

import numpy as np
import pytest

from rov_control.core import laws
from rov_control.core.laws import Law
from rov_control.core.loop_arrays import Controller
from rov_control.core.sampled_data import law_step
from rov_sim.dynamics import acceleration

RNG = np.random.default_rng(11)
N = 200
M, DQ, DL, B = 266.3, 1173.4, 3.0, -1.96
KP, KD = 266.3, 532.6
KI = 50.0
X, V = RNG.normal(size=N), RNG.normal(scale=0.3, size=N)
XD, VD, AD = RNG.normal(size=N), RNG.normal(scale=0.3, size=N), RNG.normal(scale=0.1, size=N)
DX, DV = XD - X, VD - V
PSI_HAT = RNG.normal(size=(N, 4)) * [100.0, 500.0, 10.0, 5.0] + [266.3, 1173.4, 3.0, -1.96]


def closed_loop_dv_dot(tau: np.ndarray) -> np.ndarray:
    """dv' = vd' - v' with v' from the plant (4)."""
    return AD - acceleration(V, tau, M, DQ, DL, B)


def test_el_gives_the_linear_error_dynamics_12() -> None:
    tau = laws.el(laws.Errors(DX, DV, V, VD, AD), (M, DQ, DL, B), KP, KD)
    residual = M * closed_loop_dv_dot(tau) + (DL + KD) * DV + KP * DX
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)


def test_nl_gives_16() -> None:
    tau = laws.nl(laws.Errors(DX, DV, V, VD, AD), (M, DQ, DL, B), KP, KD)
    residual = (M * closed_loop_dv_dot(tau) + DQ * (VD * np.abs(VD) - V * np.abs(V))
                + (DL + KD) * DV + KP * DX)
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)


def test_ael_gives_22_with_regressor_23() -> None:
    tau = laws.ael(laws.Errors(DX, DV, V, VD, AD), PSI_HAT.T, KP, KD)
    d_psi = PSI_HAT - [M, DQ, DL, B]
    regressor = laws.regressor_ael(V, VD, AD)
    residual = (np.sum(d_psi * regressor, axis=-1) + M * closed_loop_dv_dot(tau)
                + (DL + KD) * DV + KP * DX)
    np.testing.assert_allclose(residual, 0.0, atol=1e-8)


def test_anl_gives_28_with_regressor_29() -> None:
    tau = laws.anl(laws.Errors(DX, DV, V, VD, AD), PSI_HAT.T, KP, KD)
    d_psi = PSI_HAT - [M, DQ, DL, B]
    regressor = laws.regressor_anl(VD, AD)
    residual = (np.sum(d_psi * regressor, axis=-1) + M * closed_loop_dv_dot(tau)
                + DQ * (VD * np.abs(VD) - V * np.abs(V)) + (DL + KD) * DV + KP * DX)
    np.testing.assert_allclose(residual, 0.0, atol=1e-8)


def test_pd_closed_loop_is_10() -> None:
    tau = laws.pd(DX, DV, KP, KD)
    v_dot = acceleration(V, tau, M, DQ, DL, B)
    residual = M * v_dot + DQ * V * np.abs(V) + DL * V + B - KP * DX - KD * DV
    np.testing.assert_allclose(residual, 0.0, atol=1e-9)


@pytest.mark.parametrize('law', list(Law))
def test_law_step_applies_each_law_and_its_update(law: Law) -> None:
    """The compiled per-sample step equals the equation functions and the Euler-updated (25),
    (31), (34); fixed laws leave the estimates unchanged."""
    n = 8
    shape = (1, n)
    rng = np.random.default_rng(int(law))
    x, v, xd, vd, ad = (rng.normal(size=n) for _ in range(5))
    dx, dv = xd - x, vd - v
    gamma = rng.uniform(0.5, 2.0, size=(1, n, 4))
    model = np.tile([M, DQ, DL, B], (1, n, 1))
    psi_hat = PSI_HAT[:n]
    eps = np.full(shape, 0.3)
    integral = rng.normal(size=n)
    period = 0.01
    controller = Controller(np.full(shape, int(law), dtype=np.int64), np.full(shape, KP),
                            np.full(shape, KD), np.full(shape, KI), eps, gamma, model,
                            psi_hat[None].copy())
    tau, psi_next = np.empty(n), np.empty((n, 4))
    for j in range(n):
        tau[j], psi_next[j] = law_step(controller, 0, j,
                                       laws.Errors(dx[j], dv[j], v[j], vd[j], ad[j]),
                                       tuple(psi_hat[j]), integral[j], period)
    e = laws.Errors(dx, dv, v, vd, ad)
    expected = {
        Law.PD: laws.pd(dx, dv, KP, KD),
        Law.PID: KP * dx + KD * dv + KI * integral,
        Law.EL: laws.el(e, (M, DQ, DL, B), KP, KD),
        Law.NL: laws.nl(e, (M, DQ, DL, B), KP, KD),
        Law.AEL: laws.ael(e, psi_hat.T, KP, KD),
        Law.ANL: laws.anl(e, psi_hat.T, KP, KD),
        Law.EANL: laws.anl(e, psi_hat.T, KP, KD),
    }[law]
    np.testing.assert_allclose(tau, expected, rtol=1e-13, atol=1e-12)
    if not law.is_adaptive:
        np.testing.assert_array_equal(psi_next, psi_hat)
        return
    regressor = laws.regressor_ael(v, vd, ad) if law is Law.AEL else laws.regressor_anl(vd, ad)
    drive = (dv + eps[0] * dx)[..., None] if law is Law.EANL else dv[..., None]
    np.testing.assert_allclose(psi_next, psi_hat + period * gamma[0] * regressor * drive,
                               rtol=1e-13, atol=1e-12)


def test_yaw_error_is_wrapped() -> None:
    angles = np.array([0.0, np.pi, -np.pi, 3 * np.pi, 2 * np.pi - 0.1, -2 * np.pi + 0.1])
    wrapped = laws.wrap_angle(angles)
    assert np.all(wrapped > -np.pi) and np.all(wrapped <= np.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(wrapped[[1, 2, 3]], np.pi)
    assert laws.position_error(-3.0, 3.0, True) == laws.wrap_angle(-6.0)
    dx = laws.position_error(-3.0, 3.0, True)
    np.testing.assert_allclose(dx, 2 * np.pi - 6.0)


def test_law_names_parse() -> None:
    assert [Law.parse(k) for k in laws.LAW_KEYS] == list(Law)
    assert Law.parse('εANL') is Law.EANL
    assert Law.parse('PID') is Law.PID
    with pytest.raises(ValueError, match='unknown law'):
        Law.parse('pi')

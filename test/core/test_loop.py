"""The controller's per-sample step (:class:`rov_control.core.loop.ControlLoop`), the one the
controller node calls for every accepted odometry message.

- Without options it is the law's sample (:func:`law_step`): τ, Δx, Δv and Ψ̂_k as
  published, Ψ̂_{k+1} as the next state; the inputs are not modified.
- Clip: a τ beyond ±max_thrust is clipped per DOF and flagged; the other DOFs and Δx, Δv and
  the Euler step of Ψ̂ are untouched.
- Non-finite: a NaN in the odometry, or a Ψ̂ update that overflows, gives zero thrust (never
  clipped), keeps Ψ̂ and is flagged; the next finite sample steps from the kept Ψ̂.
- Before any reference the first measured position is held (v_d = vd' = 0).
- Safeguards see the clipped τ (freeze when saturated) and turn the Euler step into Ψ̂_{k+1}.
"""

from __future__ import annotations

import numpy as np

from rov_control.core.config import controller_from_mapping, ControllerConfig
from rov_control.core.laws import Errors, position_error
from rov_control.core.loop import ControlLoop, node_sample
from rov_control.core.loop_arrays import Controller
from rov_control.core.sampled_data import law_step
from rov_control.ros import controller_options as copt

PERIOD = 0.01
IS_ANGLE = np.array([False, True])
MODEL = {'mass': [266.3, 98.04], 'quadratic_drag': [1173.4, 187.1], 'linear_drag': [0.0, 0.0],
         'buoyancy': [-1.96, 0.1197]}


def config(law: str = 'anl', **changes: object) -> ControllerConfig:
    values = {'law': law, 'kp': [300.0, 100.0], 'kd': [600.0, 200.0], 'epsilon': [0.5, 0.5],
              'model': MODEL, 'gamma': {k: [10.0, 1.0] for k in MODEL},
              'psi_hat0': {k: [1.0, 2.0] for k in MODEL}, **changes}
    return controller_from_mapping(values, None, 2, prefix='')


def reference(x_d: float = 0.5) -> np.ndarray:
    ref = np.zeros((2, 3))
    ref[:, 0] = [x_d, -0.2]
    ref[:, 1] = [0.1, 0.05]
    ref[:, 2] = [0.01, -0.02]
    return ref


def direct(cfg: ControllerConfig, x: np.ndarray, v: np.ndarray, ref: np.ndarray,
           psi_hat: np.ndarray) -> tuple[np.ndarray, ...]:
    """The law's sample alone (:func:`law_step` per DOF, decoupled errors (9)): (tau, dx, dv,
    Psi^+), arrays (1, D[, 4])."""
    n = cfg.n_dofs
    controller = Controller(cfg.law_codes[None], cfg.kp[None], cfg.kd[None], cfg.ki[None],
                            cfg.epsilon[None], cfg.gamma[None], cfg.model[None],
                            cfg.psi_hat0[None])
    tau, psi_next = np.empty((1, n)), np.empty((1, n, 4))
    dx = np.array([[position_error(ref[j, 0], x[j], IS_ANGLE[j]) for j in range(n)]])
    dv = (ref[:, 1] - v)[None]
    for j in range(n):
        e = Errors(dx[0, j], dv[0, j], v[j], ref[j, 1], ref[j, 2])
        tau[0, j], psi_next[0, j] = law_step(controller, 0, j, e, tuple(psi_hat[0, j]), 0.0,
                                             PERIOD)
    return tau, dx, dv, psi_next


def test_the_step_is_the_law_sample_and_advances_the_estimates() -> None:
    cfg = config()
    loop = ControlLoop(cfg, PERIOD, np.full(2, 1e5), IS_ANGLE)
    x, v, ref = np.array([0.1, 3.0]), np.array([0.2, -0.1]), reference()
    x0, v0, ref0 = x.copy(), v.copy(), ref.copy()
    psi_k = loop.psi_hat.copy()
    step = loop.step(x, v, ref)
    tau, dx, dv, psi_next = direct(cfg, x, v, ref, psi_k)
    np.testing.assert_array_equal(step.tau, tau[0])
    np.testing.assert_array_equal(step.dx, dx[0])
    np.testing.assert_array_equal(step.dv, dv[0])
    np.testing.assert_array_equal(step.psi_hat, psi_k[0])          # Ψ̂_k, published
    np.testing.assert_array_equal(loop.psi_hat, psi_next)          # Ψ̂_{k+1}, the state
    assert not step.clipped and not step.non_finite
    assert abs(step.dx[1]) <= np.pi                                 # yaw wrapped
    for before, after in ((x0, x), (v0, v), (ref0, ref)):
        np.testing.assert_array_equal(before, after)


def test_a_saturating_tau_is_clipped_per_dof() -> None:
    cfg = config('pd')
    limit = np.array([50.0, 1e5])
    loop = ControlLoop(cfg, PERIOD, limit, IS_ANGLE)
    x, v, ref = np.array([-2.0, 0.0]), np.zeros(2), reference()
    tau, dx, dv, psi_next = direct(cfg, x, v, ref, loop.psi_hat)
    assert tau[0, 0] > 50.0                                         # would saturate surge
    step = loop.step(x, v, ref)
    assert step.clipped and not step.non_finite
    assert step.tau[0] == 50.0 and step.tau[1] == tau[0, 1]
    np.testing.assert_array_equal(step.dx, dx[0])
    np.testing.assert_array_equal(step.dv, dv[0])
    np.testing.assert_array_equal(loop.psi_hat, psi_next)
    step = loop.step(-x, v, ref)                                    # and the negative side
    assert step.clipped and step.tau[0] == -50.0
    step = loop.step(np.array([0.45, -0.2]), np.array([0.1, 0.05]), ref)   # within the limit
    assert not step.clipped and step.tau[0] == 300.0 * (0.5 - 0.45)


def test_a_nan_odometry_gives_zero_thrust_and_keeps_the_estimates() -> None:
    cfg = config('anl')
    loop = ControlLoop(cfg, PERIOD, np.full(2, 1e-3), IS_ANGLE)    # clipping would act too
    psi_k = loop.psi_hat.copy()
    step = loop.step(np.array([np.nan, 0.0]), np.zeros(2), reference())
    assert step.non_finite and not step.clipped
    np.testing.assert_array_equal(step.tau, [0.0, 0.0])
    assert np.isnan(step.dx[0])                                    # published as computed
    np.testing.assert_array_equal(step.psi_hat, psi_k[0])
    np.testing.assert_array_equal(loop.psi_hat, psi_k)             # Ψ̂ held
    x, v, ref = np.array([0.1, 0.2]), np.array([0.0, 0.1]), reference()
    tau, _, _, psi_next = direct(cfg, x, v, ref, psi_k)
    loop.configure(cfg, PERIOD, np.full(2, 1e5))
    step = loop.step(x, v, ref)                                    # the next sample is normal
    assert not step.non_finite
    np.testing.assert_array_equal(step.tau, tau[0])
    np.testing.assert_array_equal(loop.psi_hat, psi_next)


def test_an_overflowing_update_gives_zero_thrust_and_keeps_the_estimates() -> None:
    cfg = config('ael', gamma={k: [1e308, 1.0] for k in MODEL})
    loop = ControlLoop(cfg, PERIOD, np.full(2, 1e5), IS_ANGLE)
    psi_k = loop.psi_hat.copy()
    x, v, ref = np.array([0.1, 0.2]), np.array([-3.0, 0.1]), reference()
    tau, _, _, psi_next = direct(cfg, x, v, ref, psi_k)
    assert np.isfinite(tau).all() and not np.isfinite(psi_next).all()
    step = loop.step(x, v, ref)
    assert step.non_finite
    np.testing.assert_array_equal(step.tau, [0.0, 0.0])
    np.testing.assert_array_equal(loop.psi_hat, psi_k)


def test_before_a_reference_the_first_position_is_held() -> None:
    cfg = config('pd')
    loop = ControlLoop(cfg, PERIOD, np.full(2, 1e5), IS_ANGLE)
    first = np.array([1.0, 0.3])
    step = loop.step(first, np.zeros(2), None)
    np.testing.assert_array_equal(step.tau, [0.0, 0.0])
    later = np.array([1.5, 0.1])
    step = loop.step(later, np.array([0.2, 0.0]), None)
    held = np.zeros((2, 3))
    held[:, 0] = first
    tau, dx, _, _ = direct(cfg, later, np.array([0.2, 0.0]), held, loop.psi_hat)
    np.testing.assert_array_equal(step.tau, tau[0])
    np.testing.assert_array_equal(step.dx, first - later)


def test_the_safeguards_freeze_the_update_on_the_clipped_command() -> None:
    values = {row.name: list(row.default) if isinstance(row.default, list) else row.default
              for row in copt.parameter_rows(2)}
    values.update({'safeguards.freeze_when_saturated': True,
                   'safeguards.thrust_limit': [10.0, 0.0]})
    options = copt.parse_options(values, 2, period=PERIOD)
    cfg = config('anl')
    loop = ControlLoop(cfg, PERIOD, np.full(2, 1e5), IS_ANGLE)
    loop.set_options(options, project=True)
    psi_k = loop.psi_hat.copy()
    x, v, ref = np.array([-1.0, 0.0]), np.zeros(2), reference()
    _, _, _, psi_next = direct(cfg, x, v, ref, psi_k)
    step = loop.step(x, v, ref)
    assert abs(step.tau[0]) > 10.0                                  # saturates the thrusters
    np.testing.assert_array_equal(loop.psi_hat[0, 0], psi_k[0, 0])  # surge frozen
    np.testing.assert_array_equal(loop.psi_hat[0, 1], psi_next[0, 1])


def test_configure_keeps_or_resets_the_estimates() -> None:
    cfg = config('anl')
    loop = ControlLoop(cfg, PERIOD, np.full(2, 1e5), IS_ANGLE)
    loop.step(np.array([0.3, 0.1]), np.zeros(2), reference())
    moved = loop.psi_hat.copy()
    assert not np.array_equal(moved, cfg.psi_hat0[None])
    loop.configure(config('el'), PERIOD, np.full(2, 1e5))         # a law switch keeps Ψ̂
    np.testing.assert_array_equal(loop.psi_hat, moved)
    loop.configure(config('anl'), PERIOD, np.full(2, 1e5), reset_estimates=True)
    np.testing.assert_array_equal(loop.psi_hat, cfg.psi_hat0[None])


def test_warm_up_compiles_what_the_first_samples_run() -> None:
    """numba compiles one version per array layout: after warm_up, neither a sample before
    any reference (the held pose) nor one with a reference compiles anything (on a cold cache
    that compile took about 0.5 s inside the first control cycle)."""
    loop = ControlLoop(config(), PERIOD, np.full(2, 1e5), IS_ANGLE)
    loop.warm_up()
    compiled = list(node_sample.signatures)
    assert compiled
    loop.step(np.zeros(2), np.zeros(2), None)
    loop.step(np.array([0.1, 0.2]), np.zeros(2), reference())
    assert list(node_sample.signatures) == compiled

"""The sampled-data closed loop of docs/design.md, compiled once and shared by nodes and simulator.

At each sample t_k = k T the controller reads (x_k, v_k) and the reference (x_d, v_d, vd')(t_k),
forms dx, dv (9), computes tau_k with its law and the estimates Psi^_k, and advances the
estimates by explicit Euler, Psi^_{k+1} = Psi^_k + T Psi^'(t_k) with (25), (31) or (34). The
plant holds tau_k over [t_k, t_{k+1}) and integrates (4) with ``substeps`` RK4 steps.

The controller node calls :func:`control_batch` once per odometry message (inside the
per-sample step :meth:`rov_control.core.loop.ControlLoop.step`); the offline
simulator's :func:`rov_control.sim.kernel.simulate_kernel` calls the very same compiled
per-DOF step :func:`law_step`, so a lockstep ROS run and an offline run of one scenario give one
answer.
"""

from __future__ import annotations

import numpy as np

from rov_control.core.laws import adaptation_rate, ael, anl, el, Law, nl, pd, position_error
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.jit import jit

PD, EL, NL, AEL, ANL, EANL = (int(law) for law in Law)


@jit
def law_step(code: int, dx: float, dv: float, v: float, v_d: float, vd_dot: float,
             model: FloatArray, psi_hat: FloatArray, kp: float, kd: float, gamma: FloatArray,
             eps: float, period: float, psi_next: FloatArray) -> float:
    """tau of law ``code`` for one DOF; writes Psi^_{k+1} (Euler, step ``period``) to psi_next.

    ``model``, ``psi_hat``, ``gamma`` and ``psi_next`` are length-4 arrays ordered
    [m, d_Q, d_L, b]; non-adaptive laws copy psi_hat unchanged.
    """
    for p in range(4):
        psi_next[p] = psi_hat[p]
    if code == PD:
        return pd(dx, dv, kp, kd)
    if code == EL:
        return el(dx, dv, v, v_d, vd_dot, model[0], model[1], model[2], model[3], kp, kd)
    if code == NL:
        return nl(dx, dv, v_d, vd_dot, model[0], model[1], model[2], model[3], kp, kd)
    if code == AEL:
        tau = ael(dx, dv, v, v_d, vd_dot, psi_hat[0], psi_hat[1], psi_hat[2], psi_hat[3], kp, kd)
        q = v * np.abs(v)                      # X of (23)
        e = 0.0                                # (25)
    else:
        tau = anl(dx, dv, v_d, vd_dot, psi_hat[0], psi_hat[1], psi_hat[2], psi_hat[3], kp, kd)
        q = v_d * np.abs(v_d)                  # X of (29)
        e = eps if code == EANL else 0.0       # (34), else (31)
    psi_next[0] = psi_hat[0] + period * adaptation_rate(gamma[0], vd_dot, dv, dx, e)
    psi_next[1] = psi_hat[1] + period * adaptation_rate(gamma[1], q, dv, dx, e)
    psi_next[2] = psi_hat[2] + period * adaptation_rate(gamma[2], v_d, dv, dx, e)
    psi_next[3] = psi_hat[3] + period * adaptation_rate(gamma[3], 1.0, dv, dx, e)
    return tau


@jit
def control_batch(law: IntArray, x: FloatArray, v: FloatArray, x_d: FloatArray, v_d: FloatArray,
                  vd_dot: FloatArray, is_angle: BoolArray, kp: FloatArray, kd: FloatArray,
                  eps: FloatArray, gamma: FloatArray, model: FloatArray, psi_hat: FloatArray,
                  period: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """One control sample for arrays (B, D) (Psi arrays (B, D, 4)).

    Returns (tau, dx, dv, psi_hat_next); the inputs are not modified.
    """
    n_b, n_d = x.shape
    tau = np.empty((n_b, n_d))
    dx = np.empty((n_b, n_d))
    dv = np.empty((n_b, n_d))
    psi_next = np.empty((n_b, n_d, 4))
    for i in range(n_b):
        for j in range(n_d):
            dx[i, j] = position_error(x_d[i, j], x[i, j], is_angle[j])
            dv[i, j] = v_d[i, j] - v[i, j]
            tau[i, j] = law_step(law[i, j], dx[i, j], dv[i, j], v[i, j], v_d[i, j],
                                 vd_dot[i, j], model[i, j], psi_hat[i, j], kp[i, j], kd[i, j],
                                 gamma[i, j], eps[i, j], period, psi_next[i, j])
    return tau, dx, dv, psi_next

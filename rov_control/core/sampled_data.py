"""The sampled-data closed loop of docs/design.md, compiled once and shared by nodes and simulator.

At each sample t_k = k T the controller reads (x_k, v_k) and the reference (x_d, v_d, vd')(t_k),
forms dx, dv (9) in body coordinates (:mod:`rov_control.core.tracking_errors`), computes tau_k
with its law and the estimates Psi^_k, and advances the estimates by explicit Euler,
Psi^_{k+1} = Psi^_k + T Psi^'(t_k) with (25), (31) or (34), and PID's integral likewise,
I_{k+1} = I_k + T dx_k (held while saturated, :func:`rov_control.core.laws.pid_integral`). The
plant holds tau_k over [t_k, t_{k+1}) and integrates (4) with ``substeps`` RK4 steps.

The controller node calls :func:`control_batch` once per odometry message (inside the
per-sample step :meth:`rov_control.core.loop.ControlLoop.step`); the offline
simulator's :func:`rov_control.sim.kernel.simulate_kernel` calls the very same compiled
per-DOF step :func:`law_step`, so a lockstep ROS run and an offline run of one scenario give one
answer.
"""

from __future__ import annotations

import numpy as np

from rov_control.core.laws import (adaptation_rate, ael, anl, el, Law, nl, pd, pid,
                                   pid_integral)
from rov_control.core.tracking_errors import tracking_errors
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.jit import jit

PD, PID, EL, NL = int(Law.PD), int(Law.PID), int(Law.EL), int(Law.NL)
AEL, ANL, EANL = int(Law.AEL), int(Law.ANL), int(Law.EANL)


@jit
def law_step(code: int, dx: float, dv: float, v: float, v_d: float, vd_dot: float,
             model: FloatArray, psi_hat: FloatArray, kp: float, kd: float, ki: float,
             integral: float, gamma: FloatArray, eps: float, period: float,
             psi_next: FloatArray) -> float:
    """tau of law ``code`` for one DOF; writes Psi^_{k+1} (Euler, step ``period``) to psi_next.

    ``model``, ``psi_hat``, ``gamma`` and ``psi_next`` are length-4 arrays ordered
    [m, d_Q, d_L, b]; non-adaptive laws copy psi_hat unchanged. ``integral`` is PID's I_k
    (the caller advances it with :func:`rov_control.core.laws.pid_integral`, which needs the
    saturation of tau_k).
    """
    for p in range(4):
        psi_next[p] = psi_hat[p]
    if code == PD:
        return pd(dx, dv, kp, kd)
    if code == PID:
        return pid(dx, dv, integral, kp, kd, ki)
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
                  vd_dot: FloatArray, is_angle: BoolArray, axes: IntArray, kp: FloatArray,
                  kd: FloatArray, ki: FloatArray, integral: FloatArray, eps: FloatArray,
                  gamma: FloatArray, model: FloatArray, psi_hat: FloatArray,
                  period: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """One control sample for arrays (B, D) (Psi arrays (B, D, 4)); the reference x_d, v_d,
    vd_dot in the world frame, the errors in body coordinates along ``axes``
    (:func:`rov_control.core.tracking_errors.tracking_errors`).

    Returns (tau, dx, dv, psi_hat_next); the inputs are not modified.
    """
    n_b, n_d = x.shape
    tau = np.empty((n_b, n_d))
    dx = np.empty((n_b, n_d))
    dv = np.empty((n_b, n_d))
    psi_next = np.empty((n_b, n_d, 4))
    v_db = np.empty(n_d)
    a_db = np.empty(n_d)
    for i in range(n_b):
        tracking_errors(x[i], v[i], x_d[i], v_d[i], vd_dot[i], is_angle, axes, dx[i], v_db,
                        a_db)
        for j in range(n_d):
            dv[i, j] = v_db[j] - v[i, j]
            tau[i, j] = law_step(law[i, j], dx[i, j], dv[i, j], v[i, j], v_db[j], a_db[j],
                                 model[i, j], psi_hat[i, j], kp[i, j], kd[i, j], ki[i, j],
                                 integral[i, j], gamma[i, j], eps[i, j], period,
                                 psi_next[i, j])
    return tau, dx, dv, psi_next


@jit
def settle_sample(tau: FloatArray, psi_next: FloatArray, psi_hat: FloatArray, dx: FloatArray,
                  max_tau: FloatArray, over: BoolArray) -> tuple[bool, bool, bool]:
    """What follows :func:`control_batch` in a control cycle, in place, in one pass: a
    non-finite τ_k or Ψ̂_{k+1} anywhere gives τ_k = 0 and Ψ̂ held (``psi_next`` = ``psi_hat``);
    then τ_k is clipped to ±``max_tau`` [N | N m] and ``over`` marks where it was beyond.
    Arrays (B, D) (Ψ (B, D, 4)). Returns (non_finite, clipped, Δx all finite)."""
    non_finite = False
    for i in range(tau.shape[0]):
        for j in range(tau.shape[1]):
            if not np.isfinite(tau[i, j]):
                non_finite = True
            for p in range(psi_next.shape[2]):
                if not np.isfinite(psi_next[i, j, p]):
                    non_finite = True
    if non_finite:
        tau[:] = 0.0
        psi_next[:] = psi_hat
    clipped = False
    dx_finite = True
    for i in range(tau.shape[0]):
        for j in range(tau.shape[1]):
            limit = max_tau[i, j]
            over[i, j] = abs(tau[i, j]) > limit
            if over[i, j]:
                clipped = True
                tau[i, j] = limit if tau[i, j] > 0.0 else -limit
            if not np.isfinite(dx[i, j]):
                dx_finite = False
    return non_finite, clipped, dx_finite


@jit
def control_step(law: IntArray, x: FloatArray, v: FloatArray, ref: FloatArray,
                 is_angle: BoolArray, axes: IntArray, kp: FloatArray, kd: FloatArray,
                 ki: FloatArray, integral: FloatArray, eps: FloatArray, gamma: FloatArray,
                 model: FloatArray, psi_hat: FloatArray, period: float, max_tau: FloatArray,
                 over: BoolArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray,
                                           bool, bool, bool]:
    """One control sample of the node in one compiled call: :func:`control_batch` for x, v
    (D,) and the reference sample ``ref`` (D, 3) [x_d, v_d, vd'], then :func:`settle_sample`
    (the other arrays (1, D), Ψ (1, D, 4)). Returns (tau, dx, dv, psi_next, non_finite,
    clipped, dx_finite), arrays (1, D) and (1, D, 4); the inputs are not modified."""
    n_d = ref.shape[0]
    xb, vb = np.empty((1, n_d)), np.empty((1, n_d))
    x_d, v_d, vd_dot = np.empty((1, n_d)), np.empty((1, n_d)), np.empty((1, n_d))
    for j in range(n_d):
        xb[0, j], vb[0, j] = x[j], v[j]
        x_d[0, j], v_d[0, j], vd_dot[0, j] = ref[j, 0], ref[j, 1], ref[j, 2]
    tau, dx, dv, psi_next = control_batch(law, xb, vb, x_d, v_d, vd_dot, is_angle, axes, kp, kd,
                                          ki, integral, eps, gamma, model, psi_hat, period)
    non_finite, clipped, dx_finite = settle_sample(tau, psi_next, psi_hat, dx, max_tau, over)
    return tau, dx, dv, psi_next, non_finite, clipped, dx_finite


@jit
def integral_batch(law: IntArray, integral: FloatArray, dx: FloatArray, tau: FloatArray,
                   saturated: BoolArray, period: float) -> FloatArray:
    """PID's I_{k+1} (B, D) from I_k, dx_k and the saturation of tau_k
    (:func:`rov_control.core.laws.pid_integral`); zero for the other laws."""
    out = np.zeros_like(integral)
    for i in range(integral.shape[0]):
        for j in range(integral.shape[1]):
            if law[i, j] == PID:
                out[i, j] = pid_integral(integral[i, j], dx[i, j], tau[i, j], saturated[i, j],
                                         period)
    return out

"""The sampled-data closed loop of DESIGN.md, compiled once and shared by nodes and simulator.

At each sample t_k = k T the controller reads (x_k, v_k) and the reference (x_d, v_d, vd')(t_k),
forms dx, dv (9), computes tau_k with its law and the estimates Psi^_k, and advances the
estimates by explicit Euler, Psi^_{k+1} = Psi^_k + T Psi^'(t_k) with (25), (31) or (34). The
plant holds tau_k over [t_k, t_{k+1}) and integrates (4) with ``substeps`` RK4 steps.

The controller node calls :func:`control_batch` once per odometry message; the offline
simulator runs :func:`simulate_kernel`, which calls the very same compiled per-DOF step, so a
lockstep ROS run and an offline run of one scenario give one answer.
"""

from __future__ import annotations

import numpy as np

from rov_control.laws import adaptation_rate, ael, anl, el, Law, nl, pd, position_error
from rov_sim.dynamics import hold_and_integrate
from rov_sim.jit import jit, jit_parallel, prange

PD, EL, NL, AEL, ANL, EANL = (int(law) for law in Law)

# Columns of the per-(run, DOF) metrics array filled by simulate_kernel.
METRICS = ('sum_dx2', 'sum_dv2', 'max_abs_dx', 'max_abs_dv', 'sum_abs_tau', 'sum_tau2',
           'final_sum_dx2', 'final_sum_dv2', 'final_max_abs_dx', 'final_max_abs_dv',
           'max_abs_tau', 'diverged_at', 'steps')
M_SUM_DX2, M_SUM_DV2, M_MAX_DX, M_MAX_DV, M_SUM_TAU, M_SUM_TAU2 = range(6)
M_FIN_DX2, M_FIN_DV2, M_FIN_MAX_DX, M_FIN_MAX_DV, M_MAX_TAU, M_DIVERGED, M_STEPS = range(6, 13)


@jit
def law_step(code, dx, dv, v, v_d, vd_dot, model, psi_hat, kp, kd, gamma, eps, period,
             psi_next):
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
def control_batch(law, x, v, x_d, v_d, vd_dot, is_angle, kp, kd, eps, gamma, model, psi_hat,
                  period):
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


@jit_parallel
def simulate_kernel(law, kp, kd, eps, gamma, model, psi_hat0, mass, d_q, d_l, buoyancy,
                    x0, v0, is_angle, ref, period, substeps, stride, final_steps, divergence,
                    rec_x, rec_v, rec_tau, rec_dx, rec_dv, rec_psi, metrics):
    """Run B x D independent sampled-data loops for ref.shape[0] control periods.

    ``ref`` is (N, R, D, 3) with R = 1 (shared) or B; records (M, B, D[, 4]) are written every
    ``stride`` samples when M > 0; ``metrics`` (B, D, len(METRICS)) is filled. A loop whose
    |x| or |v| exceeds ``divergence`` or turns non-finite stops and records ``diverged_at``.
    """
    n_b, n_d = law.shape
    n_steps = ref.shape[0]
    n_rec = rec_x.shape[0]
    first_final = n_steps - final_steps
    shared_ref = ref.shape[1] == 1
    for i in prange(n_b):
        r = np.int64(0) if shared_ref else np.int64(i)
        psi = np.empty(4)
        psi_next = np.empty(4)
        for j in range(n_d):
            x = x0[i, j]
            v = v0[i, j]
            for p in range(4):
                psi[p] = psi_hat0[i, j, p]
            acc = np.zeros(len(metrics[i, j]))
            for k in range(n_steps):
                dx = position_error(ref[k, r, j, 0], x, is_angle[j])
                dv = ref[k, r, j, 1] - v
                tau = law_step(law[i, j], dx, dv, v, ref[k, r, j, 1], ref[k, r, j, 2],
                               model[i, j], psi, kp[i, j], kd[i, j], gamma[i, j], eps[i, j],
                               period, psi_next)
                if n_rec > 0 and k % stride == 0:
                    m = k // stride
                    rec_x[m, i, j] = x
                    rec_v[m, i, j] = v
                    rec_tau[m, i, j] = tau
                    rec_dx[m, i, j] = dx
                    rec_dv[m, i, j] = dv
                    for p in range(4):
                        rec_psi[m, i, j, p] = psi[p]
                acc[M_SUM_DX2] += dx * dx
                acc[M_SUM_DV2] += dv * dv
                acc[M_MAX_DX] = max(acc[M_MAX_DX], abs(dx))
                acc[M_MAX_DV] = max(acc[M_MAX_DV], abs(dv))
                acc[M_SUM_TAU] += abs(tau)
                acc[M_SUM_TAU2] += tau * tau
                acc[M_MAX_TAU] = max(acc[M_MAX_TAU], abs(tau))
                if k >= first_final:
                    acc[M_FIN_DX2] += dx * dx
                    acc[M_FIN_DV2] += dv * dv
                    acc[M_FIN_MAX_DX] = max(acc[M_FIN_MAX_DX], abs(dx))
                    acc[M_FIN_MAX_DV] = max(acc[M_FIN_MAX_DV], abs(dv))
                acc[M_STEPS] = k + 1
                for p in range(4):
                    psi[p] = psi_next[p]
                x, v = hold_and_integrate(x, v, tau, mass[i, j], d_q[i, j], d_l[i, j],
                                          buoyancy[i, j], period, substeps)
                if not (abs(x) <= divergence and abs(v) <= divergence):
                    acc[M_DIVERGED] = k + 1
                    break
            for c in range(len(acc)):
                metrics[i, j, c] = acc[c]

"""The offline simulator's compiled kernel for vehicles in the world (body kinematics).

The loops of :mod:`rov_control.sim.kernel` run each DOF on its own; with body kinematics
(:mod:`rov_sim.kinematics`) the heading couples surge and sway into the world position, and
the controller forms its errors in body coordinates from all DOFs at once
(:mod:`rov_control.core.tracking_errors`). So here the sample loop is outside the DOF loop:
per run and sample k, every DOF's sensor reading, then the body-frame errors, then per DOF the
law, thrusters, safeguards, PID integral, records and metrics, and then one joint RK4
integration of pose, velocity and thruster lag (:func:`rov_sim.kinematics.advance_body`).

The steps, options, records and metrics are those of :func:`rov_control.sim.kernel.
simulate_kernel` (read its docstring); the differences:

- records and metrics hold the pose in the world frame, the velocity in the body frame and
  Δx, Δv in the frame of the controller (``error_axes``); the true-error metrics rotate the true
  state the same way;
- a run whose vehicle diverges stops as a whole (its DOFs are coupled): every DOF of the run
  records the same ``diverged_at``. The error limit is checked on the world-frame position
  error.

With (-1, -1, -1) axes a run is the decoupled model, and while no DOF diverges it gives the
records and metrics of :func:`rov_control.sim.kernel.simulate_kernel` bit for bit
(test/sim/test_body_kernel.py); :func:`rov_control.sim.simulator.run_arrays` sends decoupled
runs to that kernel and body runs (or naive ones, world-frame errors on a body plant) here.
"""

from __future__ import annotations

import math

import numpy as np

from rov_control.core.laws import is_adaptive_code, Law, pid_integral
from rov_control.core.safeguards import guard_update
from rov_control.core.sampled_data import law_step
from rov_control.core.tracking_errors import tracking_errors
from rov_control.sim.kernel_types import (Controller, Disturbance, Kinematics, Plant, Records,
                                          Reference, Safeguards, Sensing, Stops, Streams,
                                          Thrusters, Timing)
from rov_sim.disturbance import gauss_markov_step
from rov_sim.jit import jit, jit_parallel, prange
from rov_sim.kinematics import advance_body
from rov_sim.sensing import (CHANNEL_CURRENT, CHANNEL_SENSOR, normal_pair, stream_key,
                             velocity_estimate)
from rov_sim.thrusters import actuator_output, dead_band

EANL, PID = int(Law.EANL), int(Law.PID)
# columns of the per-DOF accumulators, the order of kernel.ALL_METRICS
S_DX2, S_DV2, MX_DX, MX_DV, S_TAU, S_TAU2, F_DX2, F_DV2, F_MX_DX, F_MX_DV, MX_TAU = range(11)
DIVERGED, STEPS, S_TAU_A, N_SAT, S_TDX2, S_TDV2 = range(11, 17)


@jit
def _accumulate(out: np.ndarray, dx: float, dv: float, tau: float, applied: float, final: bool,
                saturated: bool, true_dx: float, true_dv: float, k: int) -> None:
    """Add sample k to one DOF's metrics row (kernel.ALL_METRICS)."""
    out[S_DX2] += dx * dx
    out[S_DV2] += dv * dv
    out[MX_DX] = max(out[MX_DX], abs(dx))
    out[MX_DV] = max(out[MX_DV], abs(dv))
    out[S_TAU] += abs(tau)
    out[S_TAU2] += tau * tau
    out[MX_TAU] = max(out[MX_TAU], abs(tau))
    if final:
        out[F_DX2] += dx * dx
        out[F_DV2] += dv * dv
        out[F_MX_DX] = max(out[F_MX_DX], abs(dx))
        out[F_MX_DV] = max(out[F_MX_DV], abs(dv))
    out[S_TAU_A] += abs(applied)
    out[S_TDX2] += true_dx * true_dx
    out[S_TDV2] += true_dv * true_dv
    if saturated:
        out[N_SAT] += 1.0
    out[STEPS] = k + 1


@jit_parallel
def simulate_body_kernel(controller: Controller, plant: Plant, reference: Reference,
                         kinematics: Kinematics, timing: Timing, thrusters: Thrusters,
                         sensing: Sensing, disturbance: Disturbance, safeguards: Safeguards,
                         streams: Streams, stops: Stops, records: Records,
                         metrics: np.ndarray) -> None:
    """Run B vehicles of D DOFs for N = reference.samples.shape[0] samples; the arguments as
    in :func:`rov_control.sim.kernel.simulate_kernel`, plus the frames of each run."""
    law, kp, kd, ki, eps, gamma, model, psi_hat0 = controller
    mass, d_q, d_l, buoyancy, x0, v0 = plant
    ref, is_angle = reference
    plant_axes, error_axes = kinematics
    period, substeps, stride, final_steps = timing
    limit, rate_step, lag, band = thrusters
    sigma_x, sigma_v, delay, vel_gain = sensing
    current, gm_sigma, gm_decay = disturbance
    psi_lo, psi_hi, dead_zone, leak, freeze = safeguards
    seed, stream = streams
    divergence, error_limit = stops
    rec_x, rec_v, rec_tau, rec_tau_a, rec_dx, rec_dv, rec_psi = records
    n_b, n_d = law.shape
    n_steps = ref.shape[0]
    n_rec = rec_x.shape[0]
    first_final = n_steps - final_steps
    shared_ref = ref.shape[1] == 1
    for i in prange(n_b):
        r = np.int64(0) if shared_ref else np.int64(i)
        lag_d = delay[i]
        buf_x = np.empty((lag_d + 1, n_d))
        buf_v = np.empty((lag_d + 1, n_d))
        x = x0[i].copy()
        v = v0[i].copy()
        psi = psi_hat0[i].copy()
        psi_next = np.empty((n_d, 4))
        xm = np.empty(n_d)
        vm = np.empty(n_d)
        dx = np.empty(n_d)
        v_db = np.empty(n_d)
        a_db = np.empty(n_d)
        t_dx = np.empty(n_d)
        t_vdb = np.empty(n_d)
        t_adb = np.empty(n_d)
        u = np.zeros(n_d)
        u_prev = np.zeros(n_d)
        tau_a = np.zeros(n_d)
        d = np.zeros(n_d)
        g = np.zeros(n_d)
        integral = np.zeros(n_d)
        v_hat = np.zeros(n_d)
        x_prev = np.zeros(n_d)
        acc = np.zeros((n_d, 17))
        guarded = np.zeros(n_d, dtype=np.bool_)
        keys = np.zeros((n_d, 4), dtype=np.int64)
        noisy = False
        estimating = False
        disturbed = False
        for j in range(n_d):
            guarded[j] = is_adaptive_code(law[i, j]) and (
                freeze[i] or dead_zone[i, j] > 0.0 or leak[i, j] > 0.0
                or np.any(np.isfinite(psi_lo[i, j])) or np.any(np.isfinite(psi_hi[i, j])))
            if guarded[j]:
                for p in range(4):
                    psi[j, p] = min(max(psi[j, p], psi_lo[i, j, p]), psi_hi[i, j, p])
            keys[j, 0], keys[j, 1] = stream_key(seed[i], stream[i], j, CHANNEL_SENSOR)
            keys[j, 2], keys[j, 3] = stream_key(seed[i], stream[i], j, CHANNEL_CURRENT)
            if gm_sigma[i, j] > 0.0:
                g[j] = gm_sigma[i, j] * normal_pair(keys[j, 2], keys[j, 3], 0)[0]
            noisy = noisy or sigma_x[i, j] > 0.0 or sigma_v[i, j] > 0.0
            estimating = estimating or vel_gain[i, j] >= 0.0
            disturbed = disturbed or gm_sigma[i, j] > 0.0 or current[i, j] != 0.0
        true_errors = noisy or lag_d > 0 or estimating
        diverged = 0
        for k in range(n_steps):
            for j in range(n_d):                       # 1. the readings
                xm[j] = x[j]
                vm[j] = v[j]
                if sigma_x[i, j] > 0.0 or sigma_v[i, j] > 0.0:
                    z0, z1 = normal_pair(keys[j, 0], keys[j, 1], k)
                    xm[j] = x[j] + sigma_x[i, j] * z0
                    vm[j] = v[j] + sigma_v[i, j] * z1
                if lag_d > 0:
                    slot = k % (lag_d + 1)
                    buf_x[slot, j] = xm[j]
                    buf_v[slot, j] = vm[j]
                    src = (k - lag_d) % (lag_d + 1) if k >= lag_d else 0
                    xm[j] = buf_x[src, j]
                    vm[j] = buf_v[src, j]
                if vel_gain[i, j] >= 0.0:
                    if k > 0:
                        v_hat[j] = velocity_estimate(v_hat[j], x_prev[j], xm[j], vel_gain[i, j],
                                                     period, is_angle[j])
                    x_prev[j] = xm[j]
                    vm[j] = v_hat[j]
            # 2. the errors in the controller's frame, from the world reference
            tracking_errors(xm, vm, ref[k, r, :, 0], ref[k, r, :, 1], ref[k, r, :, 2],
                            is_angle, error_axes[i], dx, v_db, a_db)
            if true_errors:
                tracking_errors(x, v, ref[k, r, :, 0], ref[k, r, :, 1], ref[k, r, :, 2],
                                is_angle, error_axes[i], t_dx, t_vdb, t_adb)
            for j in range(n_d):
                code = law[i, j]
                dv = v_db[j] - vm[j]
                tau = law_step(code, dx[j], dv, vm[j], v_db[j], a_db[j], model[i, j], psi[j],
                               kp[i, j], kd[i, j], ki[i, j], integral[j], gamma[i, j],
                               eps[i, j], period, psi_next[j])
                u[j] = tau
                saturated = False
                if band[i, j] > 0.0 or rate_step[i, j] < math.inf or limit[i, j] < math.inf:
                    u[j] = actuator_output(tau, u_prev[j], band[i, j], rate_step[i, j],
                                           limit[i, j])
                    saturated = u[j] != dead_band(tau, band[i, j])
                    u_prev[j] = u[j]
                if code == PID:
                    integral[j] = pid_integral(integral[j], dx[j], tau, saturated, period)
                if guarded[j]:
                    e_gain = eps[i, j] if code == EANL else 0.0
                    guard_update(psi[j], psi_next[j], psi_hat0[i, j], psi_lo[i, j],
                                 psi_hi[i, j], dead_zone[i, j], leak[i, j], freeze[i],
                                 saturated, dv + e_gain * dx[j], period)
                applied = tau_a[j] if lag[i, j] > 0.0 else u[j]
                if n_rec > 0 and k % stride == 0:
                    m = k // stride
                    rec_x[m, i, j] = x[j]
                    rec_v[m, i, j] = v[j]
                    rec_tau[m, i, j] = tau
                    rec_tau_a[m, i, j] = applied
                    rec_dx[m, i, j] = dx[j]
                    rec_dv[m, i, j] = dv
                    for p in range(4):
                        rec_psi[m, i, j, p] = psi[j, p]
                if true_errors:
                    _accumulate(acc[j], dx[j], dv, tau, applied, k >= first_final, saturated,
                                t_dx[j], t_vdb[j] - v[j], k)
                else:
                    _accumulate(acc[j], dx[j], dv, tau, applied, k >= first_final, saturated,
                                dx[j], dv, k)
                for p in range(4):
                    psi[j, p] = psi_next[j, p]
                d[j] = current[i, j] + g[j] if disturbed else 0.0
            # 4. the vehicle over [t_k, t_k + T)
            advance_body(x, v, tau_a, u, d, mass[i], d_q[i], d_l[i], buoyancy[i], lag[i],
                         limit[i], plant_axes[i], period, substeps)
            for j in range(n_d):
                if gm_sigma[i, j] > 0.0:
                    g[j] = gauss_markov_step(g[j], gm_decay[i, j], gm_sigma[i, j],
                                             normal_pair(keys[j, 2], keys[j, 3], k + 1)[0])
                if not (abs(x[j]) <= divergence and abs(v[j]) <= divergence):
                    diverged = k + 1
                if k + 1 < n_steps and not abs(ref[k + 1, r, j, 0] - x[j]) <= error_limit[i, j]:
                    diverged = k + 1
            if diverged:
                break
        for j in range(n_d):
            acc[j, DIVERGED] = diverged
            for c in range(17):
                metrics[i, j, c] = acc[j, c]

"""The offline simulator's compiled kernel: B x D independent sampled-data loops of docs/design.md,
with the options of :mod:`rov_control.sim.options` (thrusters, sensing, disturbance, safeguards).

Per (run, DOF) and sample k, in this order:

1. the sensor reads x~_k, v~_k (noise), the controller gets the reading of sample k - delay
   and, position-only, replaces v~ by the filtered difference v^ (:mod:`rov_sim.sensing`);
2. dx, dv (9) and the law's tau_k and Psi^+ by :func:`rov_control.core.sampled_data.law_step`, the
   very step the controller node runs; tau_k is recorded as the *commanded* thrust;
3. the thruster set value u_k = saturate(rate_limit(dead_band(tau_k))) and whether it clipped
   (:mod:`rov_sim.thrusters`); the safeguards turn Psi^+ into Psi^_{k+1}
   (:mod:`rov_control.core.safeguards`);
4. the plant integrates over [t_k, t_k + T) with u_k and the disturbance d_k held (RK4,
   ``substeps`` per period); with a lag the applied thrust tau_a is a plant state of the RK4
   sub-steps; the applied thrust at t_k is recorded beside the commanded one;
5. metrics (:data:`METRICS`) over the errors the controller sees, plus (:data:`OPTION_METRICS`)
   the applied thrust, saturated steps and the sums of squares of the true errors;
6. divergence: |x| or |v| above ``divergence``, non-finite, or the true position error
   |x_d - x| (not wrapped) above ``error_limit`` stops the loop and records ``diverged_at``.

With every option off (the default) the option branches are skipped and each step performs
exactly the floating-point operations of the paper's laws: the records equal, bit for bit, the
controller node's path (:func:`rov_control.core.sampled_data.control_batch` followed by
:func:`rov_sim.dynamics.advance_batch`), as test_simulator_matches_node_path shows.
"""

from __future__ import annotations

import math

import numpy as np

from rov_sim.disturbance import gauss_markov_step
from rov_control.core.laws import is_adaptive_code, Law, pid_integral, position_error
from rov_control.core.safeguards import guard_update
from rov_control.core.sampled_data import law_step
from rov_sim.sensing import (CHANNEL_CURRENT, CHANNEL_SENSOR, normal_pair, stream_key,
                             velocity_estimate)
from rov_sim.dynamics import hold_and_integrate
from rov_sim.jit import jit_parallel, prange
from rov_sim.thrusters import actuator_output, dead_band, hold_and_integrate_lag
from rov_control.sim.kernel_types import (Controller, Disturbance, Plant, Records, Reference,
                                          Safeguards, Sensing, Stops, Streams, Thrusters, Timing)

EANL, PID = int(Law.EANL), int(Law.PID)
# Columns of the per-(run, DOF) metrics array filled by simulate_kernel.
METRICS = ('sum_dx2', 'sum_dv2', 'max_abs_dx', 'max_abs_dv', 'sum_abs_tau', 'sum_tau2',
           'final_sum_dx2', 'final_sum_dv2', 'final_max_abs_dx', 'final_max_abs_dv',
           'max_abs_tau', 'diverged_at', 'steps')
OPTION_METRICS = ('sum_abs_tau_applied', 'saturated_steps', 'sum_true_dx2', 'sum_true_dv2')
ALL_METRICS = METRICS + OPTION_METRICS


@jit_parallel
def simulate_kernel(controller: Controller, plant: Plant, reference: Reference, timing: Timing,
                    thrusters: Thrusters, sensing: Sensing, disturbance: Disturbance,
                    safeguards: Safeguards, streams: Streams, stops: Stops, records: Records,
                    metrics: np.ndarray) -> None:
    """Run B x D loops for N = reference.samples.shape[0] samples.

    The groups and their shapes are those of :mod:`rov_control.sim.kernel_types`. metrics
    (B, D, len(ALL_METRICS)) is filled; the records (M, B, D[, 4]) when M > 0.
    """
    law, kp, kd, ki, eps, gamma, model, psi_hat0 = controller
    mass, d_q, d_l, buoyancy, x0, v0 = plant
    ref, is_angle = reference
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
        psi = np.empty(4)
        psi_next = np.empty(4)
        lag_d = delay[i]
        buf_x = np.empty(lag_d + 1)
        buf_v = np.empty(lag_d + 1)
        for j in range(n_d):
            code = law[i, j]
            angle = is_angle[j]
            x = x0[i, j]
            v = v0[i, j]
            for p in range(4):
                psi[p] = psi_hat0[i, j, p]
            guarded = is_adaptive_code(code) and (
                freeze[i] or dead_zone[i, j] > 0.0 or leak[i, j] > 0.0
                or np.any(np.isfinite(psi_lo[i, j])) or np.any(np.isfinite(psi_hi[i, j])))
            if guarded:
                for p in range(4):
                    psi[p] = min(max(psi[p], psi_lo[i, j, p]), psi_hi[i, j, p])
            e_gain = eps[i, j] if code == EANL else 0.0
            noisy = sigma_x[i, j] > 0.0 or sigma_v[i, j] > 0.0
            ks1, ks2 = stream_key(seed[i], stream[i], j, CHANNEL_SENSOR)
            gm_on = gm_sigma[i, j] > 0.0
            kc1, kc2 = stream_key(seed[i], stream[i], j, CHANNEL_CURRENT)
            g = gm_sigma[i, j] * normal_pair(kc1, kc2, 0)[0] if gm_on else 0.0
            disturbed = gm_on or current[i, j] != 0.0
            lagged = lag[i, j] > 0.0
            actuated = (band[i, j] > 0.0 or rate_step[i, j] < math.inf
                        or limit[i, j] < math.inf)
            estimating = vel_gain[i, j] >= 0.0
            u_prev = 0.0
            tau_a = 0.0
            integral = 0.0
            v_hat = 0.0
            x_prev = 0.0
            s_dx2 = 0.0
            s_dv2 = 0.0
            mx_dx = 0.0
            mx_dv = 0.0
            s_tau = 0.0
            s_tau2 = 0.0
            mx_tau = 0.0
            f_dx2 = 0.0
            f_dv2 = 0.0
            f_mx_dx = 0.0
            f_mx_dv = 0.0
            s_tau_a = 0.0
            s_tdx2 = 0.0
            s_tdv2 = 0.0
            n_sat = 0.0
            steps = 0.0
            diverged = 0.0
            for k in range(n_steps):
                x_d = ref[k, r, j, 0]
                v_d = ref[k, r, j, 1]
                xm = x
                vm = v
                if noisy:
                    z0, z1 = normal_pair(ks1, ks2, k)
                    xm = x + sigma_x[i, j] * z0
                    vm = v + sigma_v[i, j] * z1
                if lag_d > 0:
                    slot = k % (lag_d + 1)
                    buf_x[slot] = xm
                    buf_v[slot] = vm
                    src = (k - lag_d) % (lag_d + 1) if k >= lag_d else 0
                    xm = buf_x[src]
                    vm = buf_v[src]
                if estimating:
                    if k > 0:
                        v_hat = velocity_estimate(v_hat, x_prev, xm, vel_gain[i, j], period,
                                                  angle)
                    x_prev = xm
                    vm = v_hat
                dx = position_error(x_d, xm, angle)
                dv = v_d - vm
                tau = law_step(code, dx, dv, vm, v_d, ref[k, r, j, 2], model[i, j], psi,
                               kp[i, j], kd[i, j], ki[i, j], integral, gamma[i, j], eps[i, j],
                               period, psi_next)
                u = tau
                saturated = False
                if actuated:
                    u = actuator_output(tau, u_prev, band[i, j], rate_step[i, j], limit[i, j])
                    saturated = u != dead_band(tau, band[i, j])
                    u_prev = u
                if code == PID:
                    integral = pid_integral(integral, dx, tau, saturated, period)
                if guarded:
                    guard_update(psi, psi_next, psi_hat0[i, j], psi_lo[i, j], psi_hi[i, j],
                                 dead_zone[i, j], leak[i, j], freeze[i], saturated,
                                 dv + e_gain * dx, period)
                applied = tau_a if lagged else u
                if n_rec > 0 and k % stride == 0:
                    m = k // stride
                    rec_x[m, i, j] = x
                    rec_v[m, i, j] = v
                    rec_tau[m, i, j] = tau
                    rec_tau_a[m, i, j] = applied
                    rec_dx[m, i, j] = dx
                    rec_dv[m, i, j] = dv
                    for p in range(4):
                        rec_psi[m, i, j, p] = psi[p]
                s_dx2 += dx * dx
                s_dv2 += dv * dv
                mx_dx = max(mx_dx, abs(dx))
                mx_dv = max(mx_dv, abs(dv))
                s_tau += abs(tau)
                s_tau2 += tau * tau
                mx_tau = max(mx_tau, abs(tau))
                if k >= first_final:
                    f_dx2 += dx * dx
                    f_dv2 += dv * dv
                    f_mx_dx = max(f_mx_dx, abs(dx))
                    f_mx_dv = max(f_mx_dv, abs(dv))
                s_tau_a += abs(applied)
                if noisy or lag_d > 0 or estimating:
                    e_x = position_error(x_d, x, angle)
                    s_tdx2 += e_x * e_x
                    s_tdv2 += (v_d - v) * (v_d - v)
                else:
                    s_tdx2 += dx * dx
                    s_tdv2 += dv * dv
                if saturated:
                    n_sat += 1.0
                steps = k + 1
                for p in range(4):
                    psi[p] = psi_next[p]
                if lagged:
                    d = current[i, j] + g if disturbed else 0.0
                    x, v, tau_a = hold_and_integrate_lag(
                        x, v, tau_a, u, d, mass[i, j], d_q[i, j], d_l[i, j], buoyancy[i, j],
                        lag[i, j], limit[i, j], period, substeps)
                elif disturbed:
                    x, v = hold_and_integrate(x, v, u + (current[i, j] + g), mass[i, j],
                                              d_q[i, j], d_l[i, j], buoyancy[i, j], period,
                                              substeps)
                else:
                    x, v = hold_and_integrate(x, v, u, mass[i, j], d_q[i, j], d_l[i, j],
                                              buoyancy[i, j], period, substeps)
                if gm_on:
                    g = gauss_markov_step(g, gm_decay[i, j], gm_sigma[i, j],
                                          normal_pair(kc1, kc2, k + 1)[0])
                if not (abs(x) <= divergence and abs(v) <= divergence):
                    diverged = k + 1
                    break
                if k + 1 < n_steps and not abs(ref[k + 1, r, j, 0] - x) <= error_limit[i, j]:
                    diverged = k + 1
                    break
            out = metrics[i, j]
            out[0] = s_dx2
            out[1] = s_dv2
            out[2] = mx_dx
            out[3] = mx_dv
            out[4] = s_tau
            out[5] = s_tau2
            out[6] = f_dx2
            out[7] = f_dv2
            out[8] = f_mx_dx
            out[9] = f_mx_dv
            out[10] = mx_tau
            out[11] = diverged
            out[12] = steps
            out[13] = s_tau_a
            out[14] = n_sat
            out[15] = s_tdx2
            out[16] = s_tdv2

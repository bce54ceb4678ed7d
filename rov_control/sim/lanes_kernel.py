"""The per-DOF kernel with the runs of a batch in SIMD lanes.

:func:`rov_control.sim.kernel.simulate_kernel` runs one loop at a time. Most of a sample is the
RK4 sub-steps of (4): a chain of dependent divisions, so the core waits on each one and its
vector units stay idle. Here the runs of a DOF are the innermost loop. A block of
:data:`LANES` runs keeps its states in contiguous arrays; each sample is

1. the control sample, run by run: sensing, dx and dv (9), the law's tau and Psi^+
   (:func:`rov_control.core.sampled_data.law_step`), the thrusters, PID's integral, the
   safeguards, the metrics: the very functions and order of :func:`simulate_kernel`;
2. the ``substeps`` RK4 steps of (4) with tau held, each one pass over the block
   (:func:`rov_sim.dynamics.rk4_step`, inlined): the compiler turns that pass into vector
   instructions (8 doubles per AVX-512 instruction), and the chains of 8 runs overlap;
3. the disturbance update and the divergence checks, run by run.

Each run performs the same floating-point operations in the same order as in
:func:`simulate_kernel`, so its numbers are the same bit for bit (tested for every law and
option served here). Served: every law and option but the measurement delay, the velocity
estimate and the thruster lag, in calls without records (:func:`eligible` says when it is
faster); the others go to :func:`simulate_kernel`.
"""

from __future__ import annotations

from functools import partial
import math

import numpy as np

from rov_sim.disturbance import gauss_markov_step
from rov_control.core.laws import is_adaptive_code, Law, pid_integral, position_error
from rov_control.core.safeguards import guard_update
from rov_control.core.sampled_data import law_step
from rov_sim.dynamics import rk4_step
from rov_sim.jit import jit_lanes, prange
from rov_sim.sensing import CHANNEL_CURRENT, CHANNEL_SENSOR, normal_pair, stream_key
from rov_sim.thrusters import actuator_output, dead_band
from rov_control.sim.kernel_types import (Controller, Disturbance, Plant, Reference,
                                          Safeguards, Sensing, Stops, Streams, Thrusters,
                                          Timing)

LANES = 64
"""Runs per block: the block's lane arrays stay in the L1 cache."""

EANL, PID = int(Law.EANL), int(Law.PID)


def eligible(thrusters: Thrusters, sensing: Sensing, disturbance: Disturbance,
             safeguards: Safeguards, substeps: int, record: bool) -> bool:
    """Whether a per-DOF batch runs in lanes: no records, no measurement delay, no velocity
    estimate, no thruster lag; and either no run with an option or ``substeps`` >= 2.

    The control sample is run by run in both kernels but costs more here (its per-run values
    live in arrays, not registers): with sensor noise (four transcendental functions per
    sample), a current, thrusters or safeguards and a single RK4 sub-step it was 0.81-1.12x
    of :func:`simulate_kernel` (the robustness study's batches, measured); each sub-step in
    lanes saves about ten times what that costs."""
    if record or np.any(sensing.delay != 0) or np.any(sensing.vel_gain >= 0.0) \
            or np.any(thrusters.lag > 0.0):
        return False
    options = (np.any(np.isfinite(thrusters.limit)) or np.any(np.isfinite(thrusters.rate_step))
               or np.any(thrusters.band != 0.0) or np.any(sensing.sigma_x != 0.0)
               or np.any(sensing.sigma_v != 0.0) or np.any(disturbance.current != 0.0)
               or np.any(disturbance.gm_sigma != 0.0) or np.any(safeguards.dead_zone != 0.0)
               or np.any(safeguards.leak != 0.0) or np.any(safeguards.freeze)
               or np.any(np.isfinite(safeguards.psi_lo))
               or np.any(np.isfinite(safeguards.psi_hi)))
    return substeps >= 2 or not options


@partial(jit_lanes, parallel=True)
def simulate_lanes_kernel(controller: Controller, plant: Plant, reference: Reference,
                          timing: Timing, thrusters: Thrusters, sensing: Sensing,
                          disturbance: Disturbance, safeguards: Safeguards, streams: Streams,
                          stops: Stops, metrics: np.ndarray) -> None:
    """Fill ``metrics`` (B, D, len(ALL_METRICS)) as :func:`simulate_kernel` does for the
    batches of :func:`eligible`; the blocks of (DOF, LANES runs) are spread over the cores."""
    n_b, n_d = controller.law.shape
    n_blocks = (n_b + LANES - 1) // LANES
    for task in prange(n_d * n_blocks):
        j = task // n_blocks
        start = (task % n_blocks) * LANES
        stop = min(start + LANES, n_b)
        _block(j, start, stop, controller, plant, reference, timing, thrusters, sensing,
               disturbance, safeguards, streams, stops, metrics)


@jit_lanes
def _block(j: int, start: int, stop: int, controller: Controller, plant: Plant,
           reference: Reference, timing: Timing, thrusters: Thrusters, sensing: Sensing,
           disturbance: Disturbance, safeguards: Safeguards, streams: Streams, stops: Stops,
           metrics: np.ndarray) -> None:
    """Runs ``start:stop`` of DOF ``j``, every sample."""
    law, kp, kd, ki, eps, gamma, model, psi_hat0 = controller
    mass, d_q, d_l, buoyancy, x0, v0 = plant
    ref, is_angle = reference
    period, substeps, _, final_steps = timing
    limit, rate_step, _, band = thrusters
    sigma_x, sigma_v, _, _ = sensing
    current, gm_sigma, gm_decay = disturbance
    psi_lo, psi_hi, dead_zone, leak, freeze = safeguards
    seed, stream = streams
    divergence, error_limit = stops
    n = stop - start
    n_steps = ref.shape[0]
    first_final = n_steps - final_steps
    shared_ref = ref.shape[1] == 1
    angle = is_angle[j]
    h = period / substeps
    # the block's lanes: states, held inputs and plant parameters in contiguous arrays
    x = np.empty(n)
    v = np.empty(n)
    u_held = np.empty(n)                # u_k (+ the disturbance d_k) over the period
    m = np.empty(n)
    dq = np.empty(n)
    dl = np.empty(n)
    b = np.empty(n)
    psi = np.empty((n, 4))
    psi_next = np.empty((n, 4))
    u_prev = np.zeros(n)
    integral = np.zeros(n)
    g = np.zeros(n)
    keys = np.empty((n, 4), dtype=np.int64)    # the two streams' keys
    acc = np.zeros((n, 17))             # the columns of ALL_METRICS
    alive = np.ones(n, dtype=np.bool_)
    guarded = np.zeros(n, dtype=np.bool_)
    for lane in range(n):
        i = start + lane
        x[lane] = x0[i, j]
        v[lane] = v0[i, j]
        m[lane] = mass[i, j]
        dq[lane] = d_q[i, j]
        dl[lane] = d_l[i, j]
        b[lane] = buoyancy[i, j]
        for p in range(4):
            psi[lane, p] = psi_hat0[i, j, p]
        guarded[lane] = is_adaptive_code(law[i, j]) and (
            freeze[i] or dead_zone[i, j] > 0.0 or leak[i, j] > 0.0
            or np.any(np.isfinite(psi_lo[i, j])) or np.any(np.isfinite(psi_hi[i, j])))
        if guarded[lane]:
            for p in range(4):
                psi[lane, p] = min(max(psi[lane, p], psi_lo[i, j, p]), psi_hi[i, j, p])
        keys[lane, 0], keys[lane, 1] = stream_key(seed[i], stream[i], j, CHANNEL_SENSOR)
        keys[lane, 2], keys[lane, 3] = stream_key(seed[i], stream[i], j, CHANNEL_CURRENT)
        if gm_sigma[i, j] > 0.0:
            g[lane] = gm_sigma[i, j] * normal_pair(keys[lane, 2], keys[lane, 3], 0)[0]
    live = n
    for k in range(n_steps):
        for lane in range(n):
            if not alive[lane]:
                u_held[lane] = 0.0
                continue
            i = start + lane
            r = 0 if shared_ref else i
            code = law[i, j]
            x_d = ref[k, r, j, 0]
            v_d = ref[k, r, j, 1]
            noisy = sigma_x[i, j] > 0.0 or sigma_v[i, j] > 0.0
            xm = x[lane]
            vm = v[lane]
            if noisy:
                z0, z1 = normal_pair(keys[lane, 0], keys[lane, 1], k)
                xm = x[lane] + sigma_x[i, j] * z0
                vm = v[lane] + sigma_v[i, j] * z1
            dx = position_error(x_d, xm, angle)
            dv = v_d - vm
            tau = law_step(code, dx, dv, vm, v_d, ref[k, r, j, 2], model[i, j], psi[lane],
                           kp[i, j], kd[i, j], ki[i, j], integral[lane], gamma[i, j],
                           eps[i, j], period, psi_next[lane])
            u = tau
            saturated = False
            if band[i, j] > 0.0 or rate_step[i, j] < math.inf or limit[i, j] < math.inf:
                u = actuator_output(tau, u_prev[lane], band[i, j], rate_step[i, j],
                                    limit[i, j])
                saturated = u != dead_band(tau, band[i, j])
                u_prev[lane] = u
            if code == PID:
                integral[lane] = pid_integral(integral[lane], dx, tau, saturated, period)
            if guarded[lane]:
                e_gain = eps[i, j] if code == EANL else 0.0
                guard_update(psi[lane], psi_next[lane], psi_hat0[i, j], psi_lo[i, j],
                             psi_hi[i, j], dead_zone[i, j], leak[i, j], freeze[i], saturated,
                             dv + e_gain * dx, period)
            a = acc[lane]
            a[0] += dx * dx
            a[1] += dv * dv
            a[2] = max(a[2], abs(dx))
            a[3] = max(a[3], abs(dv))
            a[4] += abs(tau)
            a[5] += tau * tau
            a[10] = max(a[10], abs(tau))
            if k >= first_final:
                a[6] += dx * dx
                a[7] += dv * dv
                a[8] = max(a[8], abs(dx))
                a[9] = max(a[9], abs(dv))
            a[13] += abs(u)
            if noisy:
                e_x = position_error(x_d, x[lane], angle)
                a[15] += e_x * e_x
                a[16] += (v_d - v[lane]) * (v_d - v[lane])
            else:
                a[15] += dx * dx
                a[16] += dv * dv
            if saturated:
                a[14] += 1.0
            a[12] = k + 1
            for p in range(4):
                psi[lane, p] = psi_next[lane, p]
            if gm_sigma[i, j] > 0.0 or current[i, j] != 0.0:
                u_held[lane] = u + (current[i, j] + g[lane])
            else:
                u_held[lane] = u
        for _ in range(substeps):               # the lane pass: vector instructions
            for lane in range(n):
                x[lane], v[lane] = rk4_step(x[lane], v[lane], u_held[lane], m[lane],
                                            dq[lane], dl[lane], b[lane], h)
        for lane in range(n):
            if not alive[lane]:
                continue
            i = start + lane
            if gm_sigma[i, j] > 0.0:
                g[lane] = gauss_markov_step(g[lane], gm_decay[i, j], gm_sigma[i, j],
                                            normal_pair(keys[lane, 2], keys[lane, 3], k + 1)[0])
            r = 0 if shared_ref else i
            if not (abs(x[lane]) <= divergence and abs(v[lane]) <= divergence) or (
                    k + 1 < n_steps and not abs(ref[k + 1, r, j, 0] - x[lane])
                    <= error_limit[i, j]):
                alive[lane] = False
                acc[lane, 11] = k + 1
                live -= 1
        if live == 0:
            break
    for lane in range(n):
        for col in range(17):
            metrics[start + lane, j, col] = acc[lane, col]

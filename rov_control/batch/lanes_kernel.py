"""The kernel of decoupled runs with the runs of a batch in SIMD lanes.

:func:`rov_control.batch.kernel.simulate_kernel` runs one run (its DOFs) at a time. Most of a
sample is the RK4 sub-steps of (4): a chain of dependent divisions, so the core waits on each
one and its vector units stay idle. Here the loops of a batch are the innermost loop: a block
of :data:`LANES` loops (the runs of a DOF, or the DOFs of a few runs) keeps its states in
contiguous arrays; each sample is

1. the control sample of the block's loops together (one call): sensing, dx and dv (9), the control
   sample (:func:`rov_control.core.sampled_data.control_samples`), the metrics: the very
   functions and order of :func:`simulate_kernel`;
2. the ``substeps`` RK4 steps of (4) with tau held, each one pass over the block
   (:func:`rov_sim.dynamics.rk4_step`, inlined): the compiler turns that pass into vector
   instructions (8 doubles per AVX-512 instruction), and the chains of 8 runs overlap;
3. the disturbance update and the divergence checks, run by run.

Each run performs the same floating-point operations in the same order as in
:func:`simulate_kernel`, so its numbers are the same bit for bit (tested for every law and
option served here). Served: every law and option but the measurement delay, the velocity
estimate and the thruster lag (:func:`eligible` says when it is faster); the others go to
:func:`simulate_kernel`. Records are written every ``stride``-th sample as there.
"""

from __future__ import annotations

from functools import partial
import math

import numpy as np

from rov_control.core.laws import position_error
from rov_control.core.loop_arrays import Controller, Loop, new_state, Safeguards, Thrusters
from rov_control.core.sampled_data import control_samples, DV, DX, new_samples, set_errors
from rov_control.batch.kernel_types import (Disturbance, Plant, Records, Reference, Sensing,
                                            Stops, Streams, Timing)
from rov_control.batch.steps import (accumulate, ALL_METRICS, currents_at, DIVERGED,
                                     new_readings, Observed, out_of_bounds, read_samples,
                                     record_estimates, record_sample, start_samples)
from rov_sim.dynamics import rk4_step
from rov_sim.jit import jit_lanes, prange

LANES = 64
"""Loops per block: the block's lane arrays stay in the L1 cache."""


def eligible(thrusters: Thrusters, sensing: Sensing, disturbance: Disturbance,
             safeguards: Safeguards, substeps: int) -> bool:
    """Whether a batch of decoupled runs runs in lanes: no measurement delay, no velocity
    estimate, no thruster lag; and either no run with an option or ``substeps`` >= 2.

    The control sample is run by run in both kernels but costs more here (its per-run values
    live in arrays, not registers): with sensor noise (four transcendental functions per
    sample), a current, thrusters or safeguards and a single RK4 sub-step it was slower than
    :func:`simulate_kernel` for the robustness study's batches; each sub-step in lanes saves
    about ten times what that costs (docs/performance.md)."""
    if np.any(sensing.delay != 0) or np.any(sensing.vel_gain >= 0.0) \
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


@jit_lanes
def simulate_lanes_kernel(loop: Loop, plant: Plant, reference: Reference, timing: Timing,
                          sensing: Sensing, disturbance: Disturbance, streams: Streams,
                          stops: Stops, records: Records, metrics: np.ndarray) -> None:
    """Fill ``metrics`` (B, D, len(ALL_METRICS)) as :func:`simulate_kernel` does for the
    batches of :func:`eligible`; the blocks of (DOF, LANES runs) are spread over the cores."""
    _blocks(loop.controller, loop.thrusters, loop.safeguards, loop.command_limit, plant,
            reference, timing, sensing, disturbance, streams, stops, records, metrics)


@partial(jit_lanes, parallel=True)
def _blocks(controller: Controller, thrusters: Thrusters, safeguards: Safeguards,
            command_limit: np.ndarray, plant: Plant, reference: Reference, timing: Timing,
            sensing: Sensing, disturbance: Disturbance, streams: Streams, stops: Stops,
            records: Records, metrics: np.ndarray) -> None:
    """The blocks over the cores (numba's parallel loop passes groups of arrays: no Loop).

    The loops (i, j) in the order DOF by DOF, run by run, cut into blocks of LANES: a block
    holds the runs of one DOF, or (a batch of fewer runs) the DOFs of several runs, so that
    a sample of every block is one call of the control sample for LANES loops."""
    n_b, n_d = controller.law.shape
    n_blocks = (n_b * n_d + LANES - 1) // LANES
    for task in prange(n_blocks):
        _block(task * LANES, min((task + 1) * LANES, n_b * n_d), controller, thrusters,
               safeguards, command_limit, plant, reference, timing, sensing, disturbance,
               streams, stops, records, metrics)


@jit_lanes
def _block(start: int, stop: int, controller: Controller, thrusters: Thrusters,
           safeguards: Safeguards, command_limit: np.ndarray, plant: Plant,
           reference: Reference, timing: Timing, sensing: Sensing, disturbance: Disturbance,
           streams: Streams, stops: Stops, records: Records, metrics: np.ndarray) -> None:
    """The loops ``start:stop`` (loop t is run t % B of DOF t // B), every sample."""
    loop = Loop(controller, thrusters, safeguards, command_limit, timing.period)
    mass, d_q, d_l, buoyancy, x0, v0 = plant
    ref, is_angle = reference
    period, substeps, stride, final_steps = timing
    n_rec = records.x.shape[0]
    current = disturbance.current
    n_b = controller.law.shape[0]
    n = stop - start
    n_steps = ref.shape[0]
    first_final = n_steps - final_steps
    shared_ref = ref.shape[1] == 1
    h = period / substeps
    # the block's lanes: states, held inputs and plant parameters in contiguous arrays
    x = np.empty(n)
    v = np.empty(n)
    u_held = np.empty(n)                # u_k (+ the disturbance d_k) over the period
    m = np.empty(n)
    dq = np.empty(n)
    dl = np.empty(n)
    b = np.empty(n)
    g = np.zeros(n)
    loops = np.arange(start, stop)
    runs, dofs = loops % n_b, loops // n_b
    state = new_state(n)
    samples = new_samples(runs, dofs)
    readings = new_readings(sensing.delay[runs].max(), n)
    xm = np.empty(n)
    vm = np.empty(n)
    row = np.zeros((n, len(ALL_METRICS)))
    for lane in range(n):
        i, j = runs[lane], dofs[lane]
        x[lane] = x0[i, j]
        v[lane] = v0[i, j]
        m[lane] = mass[i, j]
        dq[lane] = d_q[i, j]
        dl[lane] = d_l[i, j]
        b[lane] = buoyancy[i, j]
    sensed, drifting = start_samples(loop, state, streams, readings, samples, sensing,
                                     disturbance, g)
    seen_x, seen_v = (xm, vm) if sensed else (x, v)
    live = n
    for k in range(n_steps):
        if sensed:
            read_samples(sensing, readings, samples, k, (x, v), period, is_angle, (xm, vm))
        recorded = n_rec > 0 and k % stride == 0
        for lane in range(n):
            if samples.live[lane]:
                i, j = runs[lane], dofs[lane]
                r = 0 if shared_ref else i
                set_errors(samples, lane, position_error(ref[k, r, j, 0], seen_x[lane],
                                                         is_angle[j]),
                           seen_v[lane], ref[k, r, j, 1], ref[k, r, j, 2])
                if recorded:
                    record_estimates(records, k // stride, i, j, state.psi, lane)
        control_samples(loop, state, samples)
        for lane in range(n):
            if not samples.live[lane]:
                u_held[lane] = 0.0
                continue
            i, j = runs[lane], dofs[lane]
            dx, dv = samples.errors[lane, DX], samples.errors[lane, DV]
            u = samples.u[lane]
            if recorded:
                record_sample(records, k // stride, i, j,
                              (x[lane], v[lane], samples.tau[lane], u, dx, dv))
            true_dx, true_dv = dx, dv
            if sensing.sigma_x[i, j] > 0.0 or sensing.sigma_v[i, j] > 0.0:
                r = 0 if shared_ref else i
                true_dx = position_error(ref[k, r, j, 0], x[lane], is_angle[j])
                true_dv = ref[k, r, j, 1] - v[lane]
            accumulate(row[lane], Observed(dx, dv, samples.tau[lane], u, true_dx, true_dv,
                                           samples.saturated[lane]), k >= first_final, k)
            if disturbance.gm_sigma[i, j] > 0.0 or current[i, j] != 0.0:
                u_held[lane] = u + (current[i, j] + g[lane])
            else:
                u_held[lane] = u
        for _ in range(substeps):               # the lane pass: vector instructions
            for lane in range(n):
                x[lane], v[lane] = rk4_step(x[lane], v[lane], u_held[lane], m[lane],
                                            dq[lane], dl[lane], b[lane], h)
        if drifting:
            currents_at(disturbance, readings, samples, k + 1, g)
        for lane in range(n):
            if not samples.live[lane]:
                continue
            i, j = runs[lane], dofs[lane]
            r = 0 if shared_ref else i
            x_d_next = ref[k + 1, r, j, 0] if k + 1 < n_steps else math.nan
            if out_of_bounds(x[lane], v[lane], stops.divergence, x_d_next,
                             stops.error_limit[i, j]):
                samples.live[lane] = False
                row[lane, DIVERGED] = k + 1
                live -= 1
        if live == 0:
            break
    for lane in range(n):
        for col in range(len(ALL_METRICS)):
            metrics[runs[lane], dofs[lane], col] = row[lane, col]

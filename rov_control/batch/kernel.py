"""The offline simulator's compiled kernel: B runs of D DOFs, the sampled-data loops of
docs/design.md with the options of :mod:`rov_control.batch.scenario_options` (thrusters,
sensing, disturbance, safeguards), decoupled (the paper's Section 4) or in the world (body
kinematics, :mod:`rov_sim.kinematics`).

Per run i (the runs spread over the cores) and sample k, the DOFs of the run together:

1. the sensor reads x~_k, v~_k (noise), the controller gets the reading of sample k - delay
   and, position-only, replaces v~ by the filtered difference v^ (:mod:`rov_sim.sensing`);
2. Δx, Δv in the controller's frame (``error_axes``; (9) per DOF without a rotation,
   :func:`rov_control.core.tracking_errors.tracking_errors`);
3. the control sample (:func:`rov_control.core.sampled_data.control_samples`, the function the
   controller node runs): the law's τ_k (recorded as the *commanded* thrust), the thruster set
   value u_k and whether it clipped, PID's integral and the safeguards (Ψ̂⁺ → Ψ̂_{k+1});
4. the plant over [t_k, t_k + T) with u_k and the disturbance d_k held: RK4, ``substeps`` per
   period, of pose, velocity and (with a lag) the applied thrust τ_a, surge, sway and yaw
   jointly where ``plant_axes`` rotate (:func:`rov_sim.kinematics.advance_body`), every other
   DOF on its own; the applied thrust at t_k is recorded beside the commanded one;
5. metrics (:data:`rov_control.batch.steps.ALL_METRICS`,
   :func:`rov_control.batch.steps.accumulate`), of the errors the controller sees and of the
   true state's errors in the same frame;
6. divergence: |x| or |v| above ``divergence``, non-finite, or the true world position error
   |x_d - x| (not wrapped) above ``error_limit`` stops the DOF and records ``diverged_at``; in
   a run whose DOFs are coupled (a rotation acts) it stops the whole run.

Records and metrics hold the pose in the world frame, the velocity in the body frame and Δx,
Δv in the controller's frame. With every option off the option branches are skipped and each
step performs exactly the floating-point operations of the paper's laws: the records equal, bit
for bit, the controller node's path (:class:`rov_control.core.loop.ControlLoop` followed by
:func:`rov_sim.dynamics.advance_batch`), as test_simulator_matches_node_path shows.
"""

from __future__ import annotations

import math

import numpy as np

from rov_control.core.loop_arrays import (Controller, Loop, new_state, Safeguards,
                                          Thrusters)
from rov_control.core.sampled_data import control_samples, DV, DX, new_samples, set_errors
from rov_control.core.tracking_errors import Frame, tracking_errors
from rov_control.batch.kernel_types import (Disturbance, Kinematics, Plant, Records, Reference,
                                            Sensing, Stops, Streams, Timing)
from rov_control.batch.steps import (accumulate, ALL_METRICS, currents_at, DIVERGED,
                                     new_readings, Observed, out_of_bounds, read_samples,
                                     record_estimates, record_sample, start_samples)
from rov_sim.jit import jit, jit_parallel, prange
from rov_sim.kinematics import advance_body


@jit
def simulate_kernel(loop: Loop, plant: Plant, reference: Reference, kinematics: Kinematics,
                    timing: Timing, sensing: Sensing, disturbance: Disturbance,
                    streams: Streams, stops: Stops, records: Records,
                    metrics: np.ndarray) -> None:
    """Run B x D loops for N = reference.samples.shape[0] samples.

    The groups and their shapes are those of :mod:`rov_control.core.loop_arrays` and
    :mod:`rov_control.batch.kernel_types`. metrics (B, D, len(ALL_METRICS)) is filled; the
    records (M, B, D[, 4]) when M > 0.
    """
    _runs(loop.controller, loop.thrusters, loop.safeguards, loop.command_limit, plant,
          reference, kinematics, timing, sensing, disturbance, streams, stops, records, metrics)


@jit_parallel
def _runs(controller: Controller, thrusters: Thrusters, safeguards: Safeguards,
          command_limit: np.ndarray, plant: Plant, reference: Reference,
          kinematics: Kinematics, timing: Timing, sensing: Sensing, disturbance: Disturbance,
          streams: Streams, stops: Stops, records: Records, metrics: np.ndarray) -> None:
    """The runs over the cores (numba's parallel loop passes groups of arrays: no Loop)."""
    for i in prange(controller.law.shape[0]):
        _run(i, controller, thrusters, safeguards, command_limit, plant, reference,
             kinematics, timing, sensing, disturbance, streams, stops, records, metrics)


@jit
def _run(i: int, controller: Controller, thrusters: Thrusters, safeguards: Safeguards,
         command_limit: np.ndarray, plant: Plant, reference: Reference,
         kinematics: Kinematics, timing: Timing, sensing: Sensing, disturbance: Disturbance,
         streams: Streams, stops: Stops, records: Records, metrics: np.ndarray) -> None:
    """Run i of the kernel."""
    loop = Loop(controller, thrusters, safeguards, command_limit, timing.period)
    mass, d_q, d_l, buoyancy, x0, v0 = plant
    ref, is_angle = reference
    plant_axes, error_axes = kinematics
    period, substeps, stride, final_steps = timing
    lag, limit = loop.thrusters.lag, loop.thrusters.limit
    current = disturbance.current
    n_d = loop.controller.law.shape[1]
    n_steps = ref.shape[0]
    n_rec = records.x.shape[0]
    first_final = n_steps - final_steps
    r = np.int64(0) if ref.shape[1] == 1 else np.int64(i)
    coupled = plant_axes[i, 0] >= 0 or error_axes[i, 0] >= 0
    frame = Frame(is_angle, error_axes[i])
    x = x0[i].copy()
    v = v0[i].copy()
    state = new_state(n_d)
    samples = new_samples(np.full(n_d, i), np.arange(n_d))
    readings = new_readings(sensing.delay[i], n_d)
    xm = np.empty(n_d)
    vm = np.empty(n_d)
    seen = np.empty((n_d, 3))          # Δx, v_d, v_d' in the controller's frame
    true = np.empty((n_d, 3))          # the same of the true state
    u = np.zeros(n_d)
    tau_a = np.zeros(n_d)
    d = np.zeros(n_d)
    g = np.zeros(n_d)
    row = np.zeros((n_d, len(ALL_METRICS)))
    disturbed = False
    for j in range(n_d):
        disturbed = disturbed or disturbance.gm_sigma[i, j] > 0.0 or current[i, j] != 0.0
    sensed, drifting = start_samples(loop, state, streams, readings, samples, sensing,
                                     disturbance, g)
    seen_x, seen_v = (xm, vm) if sensed else (x, v)
    live = n_d
    for k in range(n_steps):
        if sensed:
            read_samples(sensing, readings, samples, k, (x, v), period, is_angle, (xm, vm))
        tracking_errors(seen_x, seen_v, ref[k, r], frame, seen)
        if sensed:                     # the true state's errors, where the reading differs
            tracking_errors(x, v, ref[k, r], frame, true)
        recorded = n_rec > 0 and k % stride == 0
        for j in range(n_d):
            if samples.live[j]:
                set_errors(samples, j, seen[j, 0], seen_v[j], seen[j, 1], seen[j, 2])
                if recorded:
                    record_estimates(records, k // stride, i, j, state.psi, j)
        control_samples(loop, state, samples)
        for j in range(n_d):
            if not samples.live[j]:
                continue
            dx, dv = samples.errors[j, DX], samples.errors[j, DV]
            u[j] = samples.u[j]
            applied = tau_a[j] if lag[i, j] > 0.0 else u[j]
            if recorded:
                record_sample(records, k // stride, i, j,
                              (x[j], v[j], samples.tau[j], applied, dx, dv))
            true_dx, true_dv = (true[j, 0], true[j, 1] - v[j]) if sensed else (dx, dv)
            accumulate(row[j], Observed(dx, dv, samples.tau[j], applied, true_dx, true_dv,
                                        samples.saturated[j]), k >= first_final, k)
            d[j] = current[i, j] + g[j] if disturbed else 0.0
        advance_body(x, v, tau_a, u, d, mass[i], d_q[i], d_l[i], buoyancy[i], lag[i],
                     limit[i], plant_axes[i], period, substeps)
        if drifting:
            currents_at(disturbance, readings, samples, k + 1, g)
        for j in range(n_d):
            x_d_next = ref[k + 1, r, j, 0] if k + 1 < n_steps else math.nan
            if samples.live[j] and out_of_bounds(x[j], v[j], stops.divergence, x_d_next,
                                                 stops.error_limit[i, j]):
                row[j, DIVERGED] = k + 1
                samples.live[j] = False
                live -= 1
        if live < n_d and (coupled or live == 0):
            break
    stopped = row[:, DIVERGED].max()
    for j in range(n_d):
        if coupled:
            row[j, DIVERGED] = stopped
        for c in range(len(ALL_METRICS)):
            metrics[i, j, c] = row[j, c]

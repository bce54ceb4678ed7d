"""The offline simulator's compiled kernel for the coupled 6-DOF vehicle (one vehicle per run).

The loop shape of a thruster-driven rigid body: per run i (the runs spread over the cores) and
sample t_k = k T,

1. the reference sample [x_d, v_d, vd'] of world north, east, down and heading;
2. the errors in body coordinates with the full rotation R(q)
   (:func:`rov_control.core.body_errors.body_errors`);
3. per DOF j of [surge, sway, heave, roll, pitch, yaw] the control sample
   (:func:`rov_control.core.sampled_data.control_samples`, the function the other kernels and
   the controller node call, on the :class:`rov_control.core.loop_arrays.Loop` and
   :class:`~rov_control.core.loop_arrays.LoopState` groups with D = 6): τ_c,j;
4. allocation of the wrench τ_c (6) to the thrusters: f = k T⁺ τ_c with the largest k <= 1 that
   keeps every f_i in [f_min, f_max] (the direction of τ_c is kept;
   :func:`rov_control.core.allocation.allocate_scaled`), or the pseudo-inverse clipped per
   thruster (:func:`~rov_control.core.allocation.allocate_clipped`). The QP of
   :class:`rov_control.core.allocation.Allocator` calls its solver (DAQP) from Python and does
   not run in numba, so a vehicle scenario refuses it;
5. the vehicle over [t_k, t_k + T): thruster lag and saturation and the rigid body,
   M ν' + C(ν)ν + D(ν)ν + g(η) = τ = T f, one RK4 of pose, velocity and thrust with f_cmd held
   (:func:`rov_sim.rigid_body.rk4_step`, ``substeps`` sub-steps);
6. records every ``stride``-th sample and the metrics of :mod:`rov_control.batch.steps` per
   DOF (the applied value is the produced wrench T f at t_k, ``saturated`` that the allocation
   scaled τ_c down or clipped a thruster), plus per thruster the samples at a limit and per
   run the allocation's residual |τ_c - T f_cmd|² summed; a non-finite or out-of-bounds state
   stops the run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rov_control.batch.steps import accumulate, ALL_METRICS, DIVERGED, Observed
from rov_control.core.allocation import allocate, Allocation
from rov_control.core.body_errors import dof_errors, N_DOFS
from rov_control.core.loop_arrays import (Controller, Loop, new_state, Safeguards,
                                          Thrusters)
from rov_control.core.sampled_data import new_samples, start_loop
from rov_control.core.vehicle_loop import vehicle_control_sample
from rov_sim.jit import jit, jit_parallel, prange
from rov_sim.rigid_body import rk4_step, thrust
from rov_sim.vehicle import RigidBody, ThrusterBank

POSE = 7                 # p (3), q (4) of the state s = [p, q, ν, f]
STATE_HEAD = 13          # p, q, ν: the thrust states f follow
RUN_METRICS = ('sum_residual2', 'saturated_steps')
"""Per run: Σ |τ_c - T f_cmd|² [N², N² m²] over the samples, samples where the allocation
could not give τ_c (scaled or clipped)."""
THRUSTER_METRICS = ('saturated_steps', 'sum_abs_thrust')
"""Per thruster: samples whose setpoint is at f_min or f_max, Σ |f| produced [N]."""


class VehicleRecords(NamedTuple):
    """(M, B, ...) every ``stride``-th sample, filled when M > 0."""

    pose: np.ndarray         # (M, B, 7) p [m], q [w, x, y, z]
    nu: np.ndarray           # (M, B, 6) [m/s | rad/s] body
    tau: np.ndarray          # (M, B, 6) commanded wrench τ_c [N | N m]
    tau_applied: np.ndarray  # (M, B, 6) produced wrench T f at t_k
    setpoint: np.ndarray     # (M, B, n) allocated thrust f_cmd [N]
    thrust: np.ndarray       # (M, B, n) produced thrust f at t_k [N]
    dx: np.ndarray           # (M, B, 6) [m | rad] body
    dv: np.ndarray           # (M, B, 6)
    psi_hat: np.ndarray      # (M, B, 6, 4) the estimates used for τ_c


class VehicleTiming(NamedTuple):
    period: float            # control period T [s]
    substeps: int            # RK4 sub-steps per period
    stride: int              # record every stride-th sample
    final_steps: int         # samples of the final window of the final_* metrics
    divergence: float        # |p| or |ν| above it (or non-finite) stops the run


class VehicleMetrics(NamedTuple):
    dofs: np.ndarray         # (B, 6, len(ALL_METRICS))
    runs: np.ndarray         # (B, len(RUN_METRICS))
    thrusters: np.ndarray    # (B, n, len(THRUSTER_METRICS))


@jit
def simulate_vehicle_kernel(loop: Loop, body: RigidBody, bank: ThrusterBank,
                            allocation: Allocation, ref: np.ndarray, s0: np.ndarray,
                            current: np.ndarray, timing: VehicleTiming,
                            records: VehicleRecords, metrics: VehicleMetrics) -> None:
    """Run B vehicles for N = ref.shape[0] samples: ``ref`` (N, 4, 3) the reference shared by
    the runs, ``s0`` (B, 13 + n) their initial states, ``current`` (B, 3) each run's ocean
    current (:func:`rov_sim.rigid_body.rk4_step`); ``loop`` (B, 6) the controllers."""
    _runs(loop.controller, loop.thrusters, loop.safeguards, loop.command_limit, body, bank,
          allocation, ref, s0, current, timing, records, metrics)


@jit_parallel
def _runs(controller: Controller, thrusters: Thrusters, safeguards: Safeguards,
          command_limit: np.ndarray, body: RigidBody, bank: ThrusterBank, allocation: Allocation,
          ref: np.ndarray, s0: np.ndarray, current: np.ndarray, timing: VehicleTiming,
          records: VehicleRecords, metrics: VehicleMetrics) -> None:
    """The runs over the cores (numba's parallel loop passes groups of arrays: no Loop)."""
    for i in prange(controller.law.shape[0]):
        _run(i, controller, thrusters, safeguards, command_limit, body, bank, allocation, ref,
             s0, current, timing, records, metrics)


@jit
def _run(i: int, controller: Controller, thrusters: Thrusters, safeguards: Safeguards,
         command_limit: np.ndarray, body: RigidBody, bank: ThrusterBank,
         allocation: Allocation, ref: np.ndarray, s0: np.ndarray, current: np.ndarray,
         timing: VehicleTiming, records: VehicleRecords, metrics: VehicleMetrics) -> None:
    """Run i of the kernel."""
    loop = Loop(controller, thrusters, safeguards, command_limit, timing.period)
    period, substeps, stride, final_steps, divergence = timing
    n_th = allocation.t.shape[1]
    n_steps = ref.shape[0]
    n_rec = records.pose.shape[0]
    first_final = n_steps - final_steps
    s = s0[i].copy()
    state = new_state(N_DOFS)
    samples = new_samples(np.full(N_DOFS, i), np.arange(N_DOFS))
    out = np.empty((N_DOFS, 3))
    tau_c = np.zeros(N_DOFS)
    f_cmd = np.zeros(n_th)
    row = metrics.dofs[i]
    row[:, :] = 0.0
    run_row = metrics.runs[i]
    run_row[:] = 0.0
    th_row = metrics.thrusters[i]
    th_row[:, :] = 0.0
    for j in range(N_DOFS):
        start_loop(loop, state, i, j, j)
    for k in range(n_steps):
        p, q, nu = s[0:3], s[3:POSE], s[POSE:STATE_HEAD]
        recording = n_rec > 0 and k % stride == 0
        m = k // stride
        if recording:
            for j in range(N_DOFS):
                for c in range(4):
                    records.psi_hat[m, i, j, c] = state.psi[j, c]
        # 2.-3. the errors and the control samples (rov_control.core.vehicle_loop)
        vehicle_control_sample(loop, state, samples, (p, q, nu), ref[k], out, tau_c)
        saturated = allocate(allocation, tau_c, f_cmd)         # 4. the allocation
        tau_a = thrust(bank, s[STATE_HEAD:])
        residual = 0.0
        for j in range(N_DOFS):
            produced = 0.0
            for t in range(n_th):
                produced += allocation.t[j, t] * f_cmd[t]
            residual += (tau_c[j] - produced) ** 2
            e = dof_errors(out, nu, j)
            accumulate(row[j], Observed(e.dx, e.dv, tau_c[j], tau_a[j], e.dx, e.dv, saturated),
                       k >= first_final, k)
            if recording:
                records.tau[m, i, j] = tau_c[j]
                records.tau_applied[m, i, j] = tau_a[j]
                records.dx[m, i, j] = e.dx
                records.dv[m, i, j] = e.dv
                records.nu[m, i, j] = nu[j]
        run_row[0] += residual
        if saturated:
            run_row[1] += 1.0
        for t in range(n_th):
            if f_cmd[t] >= allocation.f_max[t] or f_cmd[t] <= allocation.f_min[t]:
                th_row[t, 0] += 1.0
            th_row[t, 1] += abs(s[STATE_HEAD + t])
            if recording:
                records.setpoint[m, i, t] = f_cmd[t]
                records.thrust[m, i, t] = s[STATE_HEAD + t]
        if recording:
            for c in range(POSE):
                records.pose[m, i, c] = s[c]
        rk4_step(body, bank, s, f_cmd, current[i], period, substeps, s)   # 5. the vehicle
        if not _bounded(s, divergence):
            for j in range(N_DOFS):
                row[j, DIVERGED] = k + 1
            break


@jit
def _bounded(s: np.ndarray, divergence: float) -> bool:
    """Position and velocity finite and within ``divergence``."""
    for c in range(3):
        if not abs(s[c]) <= divergence:
            return False
    for c in range(POSE, STATE_HEAD):
        if not abs(s[c]) <= divergence:
            return False
    return True


def new_records(n_rec: int, n_b: int, n_th: int) -> VehicleRecords:
    """NaN records of ``n_rec`` samples (0: none) of ``n_b`` runs with ``n_th`` thrusters."""
    shapes = {'pose': (POSE,), 'setpoint': (n_th,), 'thrust': (n_th,), 'psi_hat': (N_DOFS, 4)}
    return VehicleRecords(**{name: np.full((n_rec, n_b) + shapes.get(name, (N_DOFS,)), np.nan)
                             for name in VehicleRecords._fields})


def new_metrics(n_b: int, n_th: int) -> VehicleMetrics:
    return VehicleMetrics(np.zeros((n_b, N_DOFS, len(ALL_METRICS))),
                          np.zeros((n_b, len(RUN_METRICS))),
                          np.zeros((n_b, n_th, len(THRUSTER_METRICS))))

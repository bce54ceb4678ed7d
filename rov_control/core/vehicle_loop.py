"""The coupled 6-DOF vehicle's control sample, written once for the offline kernel and the node.

One sample k at t_k of the vehicle with pose (p, q) (odom_ned) and body velocity ν (6,):

1. the errors in body coordinates with the full rotation R(q) from the world reference sample
   (4, 3) [x_d, v_d, vd'] of north, east, down and heading
   (:func:`rov_control.core.body_errors.body_errors`);
2. the control sample of the six DOFs [surge, sway, heave, roll, pitch, yaw]
   (:func:`rov_control.core.sampled_data.control_samples`): the commanded wrench τ_c (6,)
   [N | N m] is each DOF's thrusters' set value u_k (τ_k when the thruster model of the
   options is off);
3. (after, by the caller) the allocation of τ_c to the thrusters,
   :func:`rov_control.core.allocation.allocate`.

:func:`vehicle_control_sample` is steps 1-2 as :mod:`rov_control.batch.vehicle_kernel` calls
them; :func:`vehicle_node_sample` adds what the controller node adds to
:func:`rov_control.core.loop.node_sample`'s sample: τ clipped at ``max_thrust`` (the command
limit of the loop) and a sample that is not finite dropped on every DOF (τ_c = 0, the state
kept). No rclpy here.
"""

from __future__ import annotations

import numpy as np

from rov_control.core.body_errors import body_errors, N_DOFS
from rov_control.core.loop import Control, finish_sample, keep_state
from rov_control.core.loop_arrays import Loop, LoopState
from rov_control.core.sampled_data import control_samples, DV, DX, Samples, set_errors
from rov_sim.arrays import FloatArray
from rov_sim.jit import jit


@jit
def vehicle_control_sample(loop: Loop, state: LoopState, samples: Samples,
                           motion: tuple[FloatArray, FloatArray, FloatArray], ref: FloatArray,
                           errors: FloatArray, tau_c: FloatArray) -> None:
    """Steps 1-2 of the module docstring: the errors into ``errors`` (6, 3) [Δx, ν_d, ν_d'],
    the control samples of ``samples`` (slot j = DOF j), τ_c (6,) [N | N m] out. ``motion``
    is (p (3,) [m], q (4,) [w, x, y, z], ν (6,) [m/s | rad/s]), ``ref`` (4, 3)."""
    p, q, nu = motion
    body_errors(p, q, nu, ref, errors)
    for j in range(N_DOFS):
        set_errors(samples, j, errors[j, 0], nu[j], errors[j, 1], errors[j, 2])
    control_samples(loop, state, samples)
    for j in range(N_DOFS):
        tau_c[j] = samples.u[j]


@jit
def vehicle_node_sample(control: Control, p: FloatArray, q: FloatArray, nu: FloatArray,
                        ref: FloatArray) -> tuple[bool, bool]:
    """The node's sample of the vehicle (B = 1, slot = DOF): ``control.out`` gets τ_c (in
    ``tau``), Δx, Δv and Ψ̂_k; returns (held: not finite, so τ_c = 0 and the state kept,
    clipped at ``max_thrust``). The inputs are not modified."""
    out = control.out
    keep_state(control.state, out, N_DOFS)
    vehicle_control_sample(control.loop, control.state, out.samples, (p, q, nu), ref,
                           out.errors, out.tau)
    for j in range(N_DOFS):
        out.dx[j] = out.samples.errors[j, DX]
        out.dv[j] = out.samples.errors[j, DV]
    return finish_sample(control.state, out, N_DOFS, out.tau)


def vehicle_is_angle() -> np.ndarray:
    """(6,) which DOFs of the vehicle are angles (roll, pitch, yaw)."""
    return np.array([False, False, False, True, True, True])

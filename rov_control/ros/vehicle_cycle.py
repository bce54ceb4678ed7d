"""The controller node's cycle on the coupled 6-DOF vehicle as one compiled call.

The vehicle's counterpart of :mod:`rov_control.ros.controller_cycle` (the same statuses, the
same :class:`~rov_control.ros.controller_cycle.OdometryFormat` and
:class:`~rov_control.ros.controller_cycle.Messages`, so the node handles both alike). No
rclpy here. For each serialized nav_msgs/Odometry :func:`vehicle_cycle`

1. reads and checks it (:func:`rov_control.codec.compiled.read_vehicle_odometry`): p, q, ν;
2. samples the reference (north, east, down, heading) at its stamp (no reference: the first
   position and heading are held);
3. runs the vehicle's control sample (:func:`rov_control.core.vehicle_loop.vehicle_node_sample`,
   the body errors and the six DOFs' control samples the offline vehicle kernel takes);
4. writes cmd_wrench (six components), controller/error and controller/estimates;
5. allocates τ_c to the thrusters (:func:`rov_control.core.allocation.allocate`, scaled or the
   clipped pseudo-inverse, the kernel's step 4) and writes thrusters/setpoint (effort f_cmd
   [N], position the PWM [us] of the thrust curve that gives it). With the QP
   (``Thrusters.compiled`` False) the node allocates in Python (DAQP) and calls
   :func:`write_setpoint`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rov_control.codec import compiled
from rov_control.core.allocation import allocate, Allocation
from rov_control.core.loop import Control
from rov_control.core.reference import ReferenceArrays, sample_at
from rov_control.core.vehicle_loop import vehicle_node_sample
from rov_control.ros.controller_cycle import (DONE, Messages, OdometryFormat, REFUSED,
                                              stamp_status)
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.jit import jit
from rov_sim.t200 import pwm_from_thrust_array, ThrustCurve

REFERENCE_SLOTS = np.array([0, 1, 2, 3], dtype=np.int64)
"""The reference's DOFs (north, east, down, heading): the slots of surge, sway, heave, yaw."""


class Thrusters(NamedTuple):
    """The allocation and the thrusters' setpoint message."""

    allocation: Allocation
    curve: ThrustCurve
    compiled: BoolArray    # (1,) allocate in the cycle (else: the QP, by the node)
    f_cmd: FloatArray      # (n,) the setpoint [N]
    pwm: FloatArray        # (n,) its PWM [us]
    saturated: BoolArray   # (1,) the allocation could not give τ_c
    setpoint: np.ndarray   # uint8: sensor_msgs/JointState thrusters/setpoint
    setpoint_at: IntArray  # (3,) bytes of position (PWM), velocity (none), effort (f_cmd)
    scratch: FloatArray    # (1,)


class VehicleControl(NamedTuple):
    """What the vehicle's cycle takes besides the message: the control and the thrusters."""

    control: Control
    thrusters: Thrusters


class VehicleCycle(NamedTuple):
    """The node's state between cycles (the fields the node reads as in controller_cycle)."""

    pose: FloatArray       # (7,) p [m], q [w, x, y, z]
    nu: FloatArray         # (6,) [m/s | rad/s]
    x: FloatArray          # (4,) north, east, down [m], heading [rad]: the path's pose
    last_ns: IntArray      # (1,)
    fast: BoolArray        # (1,)
    hold: FloatArray       # (4, 3)
    held: BoolArray        # (1,)
    has_reference: BoolArray   # (1,)


def new_cycle(last_ns: int) -> VehicleCycle:
    pose = np.zeros(7)
    pose[3] = 1.0
    return VehicleCycle(pose, np.zeros(6), np.zeros(4), np.full(1, last_ns, dtype=np.int64),
                        np.ones(1, dtype=np.bool_), np.zeros((4, 3)),
                        np.zeros(1, dtype=np.bool_), np.zeros(1, dtype=np.bool_))


@jit
def write_setpoint(thrusters: Thrusters, ns: int) -> None:
    """thrusters/setpoint stamped ``ns`` [ns] of ``thrusters.f_cmd``, with its PWM."""
    pwm_from_thrust_array(thrusters.curve, thrusters.f_cmd, thrusters.pwm)
    compiled.write_joint_state(thrusters.setpoint, thrusters.setpoint_at, ns, thrusters.pwm,
                               thrusters.pwm[:0], thrusters.f_cmd, thrusters.scratch)


@jit
def respond(ns: int, reference: ReferenceArrays, vehicle: VehicleControl, messages: Messages,
            cycle: VehicleCycle) -> tuple[bool, bool]:
    """Steps 2-5 for the odometry read into ``cycle`` stamped ``ns`` [ns]; returns (held,
    clipped) as :func:`rov_control.ros.controller_cycle.respond`."""
    p, q = cycle.pose[0:3], cycle.pose[3:7]
    if cycle.has_reference[0]:
        ref = sample_at(reference, ns)
    else:
        if not cycle.held[0]:
            for c in range(4):
                cycle.hold[c, 0] = cycle.x[c]
            cycle.held[0] = True
        ref = cycle.hold
    control = vehicle.control
    held, clipped = vehicle_node_sample(control, p, q, cycle.nu, ref)
    out = control.out
    compiled.write_controller_outputs(messages.cmd, messages.wrench_at, messages.error,
                                      messages.error_at, messages.estimates,
                                      messages.estimates_at, ns, messages.columns, out.tau,
                                      out.dx, out.dv, out.psi_hat, messages.scratch)
    th = vehicle.thrusters
    if th.compiled[0]:
        th.saturated[0] = allocate(th.allocation, out.tau, th.f_cmd)
        write_setpoint(th, ns)
    cycle.last_ns[0] = ns
    return held, clipped


@jit
def _heading(q: FloatArray) -> float:
    """ψ of the attitude q [w, x, y, z] (ZYX), in (-pi, pi]."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


@jit
def vehicle_cycle(data: compiled.Bytes, odometry: OdometryFormat, reference: ReferenceArrays,
                  vehicle: VehicleControl, messages: Messages,
                  cycle: VehicleCycle) -> tuple[int, int, int, bool, bool]:
    """Steps 1-5 for one serialized odometry ``data``; returns what
    :func:`rov_control.ros.controller_cycle.controller_cycle` returns."""
    b = odometry.bounds
    code, ns = compiled.read_vehicle_odometry(data, odometry.world, odometry.body, b[0], b[1],
                                              b[2], cycle.pose, cycle.nu, messages.scratch)
    if code != compiled.OK:
        return REFUSED, ns, code, False, False
    for c in range(3):
        cycle.x[c] = cycle.pose[c]
    cycle.x[3] = _heading(cycle.pose[3:7])
    status = stamp_status(ns, cycle.last_ns[0], cycle.fast[0])
    if status != DONE:
        return status, ns, code, False, False
    held, clipped = respond(ns, reference, vehicle, messages, cycle)
    return DONE, ns, code, held, clipped

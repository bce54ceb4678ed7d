"""The one codec of the loop's messages: compiled CDR readers and writers, one call per message.

In the running nodes a Python line costs three to five times what it costs in a warm benchmark
loop: every cycle starts with cold caches, after the other processes ran (docs/performance.md,
"Measured reasons in the code"). So the readers and
writers of the loop's messages are compiled (:func:`rov_sim.jit.jit`), on byte arrays that share
memory with the preallocated messages of :mod:`rov_control.codec.views`; the readers take the
received ``bytes`` as they are (numba reads a buffer: no array is made of them).

- :func:`read_odometry` and :func:`read_wrench` read a serialized message and decide whether it
  is usable, once: they return ``(code, stamp [ns])``, ``code`` :data:`OK` or the first fault
  found (:class:`Fault`, and the field it is in: :func:`fault`), in the order the fields are
  checked: the message must hold its strings and fixed part (else :attr:`Fault.DECODE`, stamp
  0), then every value must be finite and within its bound (odometry: the positions, a unit
  quaternion, the velocities), then the frames must be the expected ones (the order in which
  the nodes name a reason). Only an OK message is read into the caller's arrays; for any other
  ``scratch[0]`` tells what was found (:func:`fault`), and
  :func:`rov_control.ros.message_checks.odometry_rejection` (``wrench_rejection``) words it. The
  stamp's order is the caller's (it needs the node's state).
- :func:`read_vehicle_odometry` and :func:`write_vehicle_odometry`: the coupled vehicle's
  whole pose (p, the quaternion) and twist (six velocities), checked as :func:`read_odometry`.
- :func:`write_odometry` and :func:`write_controller_outputs` fill the stamp and values of
  preallocated messages (:mod:`rov_control.codec.views`).
- sensor_msgs/JointState, one codec for the controller's error and the thrusters' setpoint and
  thrust: :func:`write_joint_state` (position, velocity, effort; a sequence the message has
  empty is skipped) and :func:`read_joint_state` (the thrusters' setpoint: PWM and thrust).

Layout (little-endian CDR; offsets from the 4-byte encapsulation header, as alignment is; the
fixed spans are those of the layouts of :mod:`rov_control.codec.columns`): the stamp at byte 4
(int32 sec, uint32 nanosec), then ``header.frame_id``; Odometry's ``child_frame_id``, pose
(position, orientation x, y, z, w) at the next 8-aligned offset, its twist (linear, angular)
344 bytes later; WrenchStamped's force and torque after the frame.
"""

from __future__ import annotations

from enum import IntEnum
import math
import sys
from typing import Sequence

import numpy as np

from rov_control.codec.layout import NS_PER_S
from rov_control.core.frames import YAW_SLOT
from rov_sim.arrays import FloatArray, IntArray
from rov_sim.jit import jit

ByteArray = np.ndarray
Bytes = bytes | ByteArray    # what a reader takes: the bytes rclpy hands over, or a byte array
TWIST_AFTER_POSE = 344       # [bytes] pose (7 doubles) + its covariance (36 doubles)
ODOMETRY_AFTER_TWIST = 336   # [bytes] twist (6 doubles) + its covariance: the end of the message
WRENCH_SIZE = 48             # [bytes] force, torque (6 doubles): the end of a WrenchStamped


class Fault(IntEnum):
    """What a reader found; the code it returns is ``fault + FIELD * field`` (:func:`fault`)."""

    OK = 0
    DECODE = 1            # too short for the part named by the field; scratch[0]: bytes needed
    FRAME = 2             # a frame id other than the expected; scratch[0]: its string's offset
    NON_FINITE = 3        # scratch[0]: the value
    POSITION_BOUND = 4    # |value| > max_position; scratch[0]: the value
    VELOCITY_BOUND = 5    # |value| > max_velocity; scratch[0]: the value
    QUATERNION = 6        # the orientation's norm differs from 1 by more than the tolerance;
    #                       scratch[0]: the norm
    THRUST_BOUND = 7      # |value| > its bound; scratch[0]: the value


OK = 0                   # the code of a message that is read
FIELD = 16               # code = fault + FIELD * field
ODOMETRY_FIELDS = ('header.frame_id', 'child_frame_id', 'position.x', 'position.y',
                   'position.z', 'orientation.x', 'orientation.y', 'orientation.z',
                   'orientation.w', 'linear.x', 'linear.y', 'linear.z', 'angular.x',
                   'angular.y', 'angular.z')
"""The fields of a nav_msgs/Odometry a code names (DECODE: the part the bytes end in, 2 the
pose and twist)."""
WRENCH_FIELDS = ('header.frame_id', 'force.x', 'force.y', 'force.z', 'torque.x', 'torque.y',
                 'torque.z')
"""The fields of a geometry_msgs/WrenchStamped a code names (DECODE: 1 the wrench)."""
JOINT_STATE_FIELDS = ('header.frame_id', 'name', 'position', 'velocity', 'effort')
"""The fields of a sensor_msgs/JointState a code names."""
_POSITION, _ORIENTATION, _TWIST, _WRENCH = 2, 5, 9, 1     # their first field numbers
_FINITE = sys.float_info.max     # a bound that every finite value, and only those, is within


def fault(code: int) -> tuple[Fault, int]:
    """(fault, field number) of a reader's code."""
    return Fault(code % FIELD), code // FIELD


def frame_bytes(frame: str) -> ByteArray:
    """A frame id as the byte array the readers compare with."""
    return np.frombuffer(frame.encode(), np.uint8).copy()


def string_at(data: bytes, pos: int) -> str:
    """The CDR string whose length field is at ``pos`` (a refused frame, for the message)."""
    length = int.from_bytes(data[pos:pos + 4], 'little')
    return bytes(data[pos + 4:pos + 3 + length]).decode(errors='backslashreplace')


def wrench_columns(slots: Sequence[int] | IntArray) -> IntArray:
    """The values of a WrenchStamped (0..5: force x, y, z, torque x, y, z) of the DOF ``slots``
    (yaw: torque.z)."""
    return np.array([5 if slot == YAW_SLOT else int(slot) for slot in slots], dtype=np.int64)


def wrench_bounds(columns: IntArray, max_thrust: Sequence[float] | FloatArray) -> FloatArray:
    """The (6,) bounds of :func:`read_wrench`: ``max_thrust`` [N | N m] at ``columns``, any
    finite value on the axes that are not a DOF."""
    bounds = np.full(6, _FINITE)
    bounds[columns] = max_thrust
    return bounds


@jit
def _octets(data: Bytes, pos: int, n: int, scratch: FloatArray) -> ByteArray:
    """``n`` <= 8 bytes of ``data`` from ``pos``, copied into the 8-byte ``scratch``, as bytes."""
    octets = scratch.view(np.uint8)
    for i in range(n):
        octets[i] = data[pos + i]
    return octets


@jit
def _f64(data: Bytes, pos: int, scratch: FloatArray) -> float:
    return float(_octets(data, pos, 8, scratch).view(np.float64)[0])


@jit
def _u32(data: Bytes, pos: int, scratch: FloatArray) -> int:
    return int(_octets(data, pos, 4, scratch).view(np.uint32)[0])


@jit
def _stamp(data: Bytes, scratch: FloatArray) -> int:
    stamp = _octets(data, 4, 8, scratch)
    return int(stamp.view(np.int32)[0]) * NS_PER_S + int(stamp.view(np.uint32)[1])


@jit
def _aligned(pos: int, size: int) -> int:
    return pos + (-(pos - 4)) % size


@jit
def _fault(kind: int, field: int, value: float, scratch: FloatArray) -> int:
    scratch[0] = value
    return kind + FIELD * field


@jit
def _string_end(data: Bytes, pos: int, scratch: FloatArray) -> int:
    """The end of the CDR string whose length field is at ``pos``; past len(data) if cut."""
    if pos + 4 > len(data):
        return pos + 4
    return pos + 4 + _u32(data, pos, scratch)


@jit
def _is_frame(data: Bytes, pos: int, frame: ByteArray, scratch: FloatArray) -> bool:
    """The (whole) CDR string whose length field is at ``pos`` is ``frame``."""
    if _u32(data, pos, scratch) != frame.size + 1:
        return False
    for i in range(frame.size):
        if data[pos + 4 + i] != frame[i]:
            return False
    return True


@jit
def _within(value: float, bound: float) -> bool:
    return -bound <= value <= bound          # False for NaN


@jit
def _bounded(data: Bytes, pos: int, n: int, bound: float, field: int, beyond: int,
             scratch: FloatArray) -> int:
    """OK if the ``n`` doubles from ``pos`` are within +-``bound`` (one comparison each: the
    usual case), else the code of the first non-finite one or, if all are finite, of the first
    beyond (fault ``beyond``); ``field``: the field number of the first double."""
    for i in range(n):
        value = _f64(data, pos + 8 * i, scratch)
        if not _within(value, bound):
            for k in range(n):
                other = _f64(data, pos + 8 * k, scratch)
                if not math.isfinite(other):
                    return _fault(Fault.NON_FINITE, field + k, other, scratch)
            return _fault(beyond, field + i, value, scratch)
    return OK


@jit
def _checked_odometry(data: Bytes, world: ByteArray, body: ByteArray, max_position: float,
                      max_velocity: float, tolerance: float,
                      scratch: FloatArray) -> tuple[int, int, int, int]:
    """(code, stamp [ns], the pose's byte, the twist's byte) of a serialized Odometry, checked
    as :func:`read_odometry` says."""
    n = len(data)
    header = 12
    end = _string_end(data, header, scratch)
    if end > n:
        return _fault(Fault.DECODE, 0, end, scratch), 0, 0, 0
    child = _aligned(end, 4)
    end = _string_end(data, child, scratch)
    if end > n:
        return _fault(Fault.DECODE, 1, end, scratch), 0, 0, 0
    pose = _aligned(end, 8)
    twist = pose + TWIST_AFTER_POSE
    if twist + ODOMETRY_AFTER_TWIST > n:
        return _fault(Fault.DECODE, 2, twist + ODOMETRY_AFTER_TWIST, scratch), 0, 0, 0
    ns = _stamp(data, scratch)
    code = _bounded(data, pose, 3, max_position, _POSITION, Fault.POSITION_BOUND, scratch)
    if code != OK:
        return code, ns, pose, twist
    qx, qy = _f64(data, pose + 24, scratch), _f64(data, pose + 32, scratch)
    qz, qw = _f64(data, pose + 40, scratch), _f64(data, pose + 48, scratch)
    norm = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if not abs(norm - 1.0) <= tolerance:     # NaN passes none
        code = _bounded(data, pose + 24, 4, _FINITE, _ORIENTATION, Fault.NON_FINITE, scratch)
        if code != OK:
            return code, ns, pose, twist
        return _fault(Fault.QUATERNION, _ORIENTATION, norm, scratch), ns, pose, twist
    code = _bounded(data, twist, 6, max_velocity, _TWIST, Fault.VELOCITY_BOUND, scratch)
    if code != OK:
        return code, ns, pose, twist
    if not _is_frame(data, header, world, scratch):
        return _fault(Fault.FRAME, 0, header, scratch), ns, pose, twist
    if not _is_frame(data, child, body, scratch):
        return _fault(Fault.FRAME, 1, child, scratch), ns, pose, twist
    return OK, ns, pose, twist


@jit
def read_odometry(data: Bytes, world: ByteArray, body: ByteArray, max_position: float,
                  max_velocity: float, tolerance: float, slots: IntArray, x: FloatArray,
                  v: FloatArray, scratch: FloatArray) -> tuple[int, int]:
    """(code, stamp [ns]) of a serialized nav_msgs/Odometry; if the code is OK, the positions
    of ``slots`` [m | rad] (yaw from the quaternion, in (-pi, pi]) are in x (D,) and the body
    velocities [m/s | rad/s] in v (D,). OK: every position finite and |.| <= max_position, the
    orientation a unit quaternion to ``tolerance``, every velocity (those of the DOFs not
    read too) finite and |.| <= max_velocity, frames ``world`` and ``body`` (checked in this
    order; the module docstring has the codes). The stamp is 0 if the code is DECODE.
    ``scratch``: any float64 array of one element."""
    code, ns, pose, twist = _checked_odometry(data, world, body, max_position, max_velocity,
                                              tolerance, scratch)
    if code != OK:
        return code, ns
    qx, qy = _f64(data, pose + 24, scratch), _f64(data, pose + 32, scratch)
    qz, qw = _f64(data, pose + 40, scratch), _f64(data, pose + 48, scratch)
    for j in range(slots.size):
        slot = slots[j]
        if slot == YAW_SLOT:     # frames.quaternion_to_yaw_scalar
            x[j] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            v[j] = _f64(data, twist + 40, scratch)
        else:
            x[j] = _f64(data, pose + 8 * slot, scratch)
            v[j] = _f64(data, twist + 8 * slot, scratch)
    return OK, ns


@jit
def read_vehicle_odometry(data: Bytes, world: ByteArray, body: ByteArray, max_position: float,
                          max_velocity: float, tolerance: float, pose: FloatArray,
                          nu: FloatArray, scratch: FloatArray) -> tuple[int, int]:
    """(code, stamp [ns]) of a serialized nav_msgs/Odometry of the coupled vehicle, checked as
    :func:`read_odometry`; if OK, ``pose`` (7,) holds p [m] and q [w, x, y, z] (the state's
    order, :mod:`rov_sim.rigid_body`) and ``nu`` (6,) the twist [u v w p q r]."""
    code, ns, at, twist = _checked_odometry(data, world, body, max_position, max_velocity,
                                            tolerance, scratch)
    if code != OK:
        return code, ns
    for c in range(3):
        pose[c] = _f64(data, at + 8 * c, scratch)
    pose[3] = _f64(data, at + 48, scratch)
    for c in range(3):
        pose[4 + c] = _f64(data, at + 24 + 8 * c, scratch)
    for c in range(6):
        nu[c] = _f64(data, twist + 8 * c, scratch)
    return OK, ns


@jit
def read_wrench(data: Bytes, body: ByteArray, bounds: FloatArray, columns: IntArray,
                tau: FloatArray, scratch: FloatArray) -> tuple[int, int]:
    """(code, stamp [ns]) of a serialized geometry_msgs/WrenchStamped; if the code is OK, tau
    (D,) [N | N m] holds its values at ``columns`` (0..5: force x, y, z, torque x, y, z). OK:
    every value finite and within ``bounds`` (6,) (:func:`wrench_bounds`), frame ``body``
    (checked in this order). The stamp is 0 if the code is DECODE. ``scratch``: any float64
    array of one element."""
    n = len(data)
    end = _string_end(data, 12, scratch)
    if end > n:
        return _fault(Fault.DECODE, 0, end, scratch), 0
    start = _aligned(end, 8)
    if start + WRENCH_SIZE > n:
        return _fault(Fault.DECODE, 1, start + WRENCH_SIZE, scratch), 0
    ns = _stamp(data, scratch)
    for i in range(6):
        value = _f64(data, start + 8 * i, scratch)
        if not _within(value, bounds[i]):
            code = _bounded(data, start, 6, _FINITE, _WRENCH, Fault.NON_FINITE, scratch)
            if code != OK:
                return code, ns
            return _fault(Fault.THRUST_BOUND, _WRENCH + i, value, scratch), ns
    if not _is_frame(data, 12, body, scratch):
        return _fault(Fault.FRAME, 0, 12, scratch), ns
    for j in range(columns.size):
        tau[j] = _f64(data, start + 8 * columns[j], scratch)
    return OK, ns


@jit
def _put_f64(buf: ByteArray, pos: int, value: float, scratch: FloatArray) -> None:
    scratch[0] = value
    octets = scratch.view(np.uint8)
    for i in range(8):
        buf[pos + i] = octets[i]


@jit
def _put_stamp(buf: ByteArray, ns: int) -> None:
    sec = ns // NS_PER_S
    stamp = np.empty(2, np.uint32)
    stamp.view(np.int32)[0] = sec
    stamp[1] = ns - sec * NS_PER_S
    octets = stamp.view(np.uint8)
    for i in range(8):
        buf[4 + i] = octets[i]


@jit
def write_odometry(buf: ByteArray, pose: int, twist: int, ns: int, slots: IntArray,
                   x: FloatArray, v: FloatArray, scratch: FloatArray) -> None:
    """Stamp ``ns`` [ns], positions x (D,) and velocities v (D,) of ``slots`` into a serialized
    Odometry whose pose starts at byte ``pose`` and twist at ``twist`` (yaw as the quaternion
    (0, 0, sin(yaw/2), cos(yaw/2)), as frames.yaw_to_quaternion_scalar)."""
    _put_stamp(buf, ns)
    for j in range(slots.size):
        slot = slots[j]
        if slot == YAW_SLOT:
            half = 0.5 * x[j]
            _put_f64(buf, pose + 40, math.sin(half), scratch)
            _put_f64(buf, pose + 48, math.cos(half), scratch)
            _put_f64(buf, twist + 40, v[j], scratch)
        else:
            _put_f64(buf, pose + 8 * slot, x[j], scratch)
            _put_f64(buf, twist + 8 * slot, v[j], scratch)


@jit
def write_vehicle_odometry(buf: ByteArray, pose: int, twist: int, ns: int, s: FloatArray,
                           scratch: FloatArray) -> None:
    """Stamp ``ns`` [ns] and the vehicle's state s = [p, q (w, x, y, z), nu, ...]
    (:mod:`rov_sim.rigid_body`) into a serialized Odometry: position p [m], orientation q (as
    x, y, z, w), twist nu [u v w p q r] [m/s | rad/s] (REP-105: pose in the world frame, twist
    in the body frame)."""
    _put_stamp(buf, ns)
    for c in range(3):
        _put_f64(buf, pose + 8 * c, s[c], scratch)
        _put_f64(buf, pose + 24 + 8 * c, s[4 + c], scratch)
    _put_f64(buf, pose + 48, s[3], scratch)
    for c in range(6):
        _put_f64(buf, twist + 8 * c, s[7 + c], scratch)


@jit
def write_controller_outputs(cmd: ByteArray, wrench: int, error: ByteArray, error_at: IntArray,
                             estimates: ByteArray, estimates_at: int, ns: int, columns: IntArray,
                             tau: FloatArray, dx: FloatArray, dv: FloatArray,
                             psi_hat: FloatArray, scratch: FloatArray) -> None:
    """One control sample into the serialized cmd_wrench (tau (D,) at ``columns`` of the
    wrench starting at byte ``wrench``), controller/error (dx, dv, tau at the starts
    ``error_at`` (3,)) and controller/estimates (psi_hat (D, 4) row-major at ``estimates_at``);
    both stamped ``ns`` [ns]."""
    _put_stamp(cmd, ns)
    write_joint_state(error, error_at, ns, dx, dv, tau, scratch)
    for j in range(tau.size):
        _put_f64(cmd, wrench + 8 * columns[j], tau[j], scratch)
        for p in range(psi_hat.shape[1]):
            _put_f64(estimates, estimates_at + 8 * (j * psi_hat.shape[1] + p), psi_hat[j, p],
                     scratch)


@jit
def write_joint_state(buf: ByteArray, at: IntArray, ns: int, position: FloatArray,
                      velocity: FloatArray, effort: FloatArray, scratch: FloatArray) -> None:
    """Stamp ``ns`` [ns] and the values (D,) into a serialized sensor_msgs/JointState whose
    position, velocity and effort sequences start at bytes ``at`` (3,) (-1: the message has
    that sequence empty, the values are not written): the controller's error (dx, dv, tau)
    and the thrusters' setpoint (PWM [us] in position, thrust [N] in effort) and thrust."""
    _put_stamp(buf, ns)
    _put_values(buf, at[0], position, scratch)
    _put_values(buf, at[1], velocity, scratch)
    _put_values(buf, at[2], effort, scratch)


@jit
def _put_values(buf: ByteArray, start: int, values: FloatArray, scratch: FloatArray) -> None:
    """The doubles ``values`` from byte ``start`` (< 0: none, the sequence is empty)."""
    if start < 0:
        return
    for j in range(values.size):
        _put_f64(buf, start + 8 * j, values[j], scratch)


@jit
def read_joint_state(data: Bytes, count: int, bound: float, position: FloatArray,
                     effort: FloatArray, scratch: FloatArray) -> tuple[int, int]:
    """(code, stamp [ns]) of a serialized sensor_msgs/JointState of ``count`` joints (the
    thrusters' setpoint); if the code is OK, its position (D,) (NaN where the message has
    none: the PWM) and effort (D,) [N] are in the arrays. OK: ``count`` names, a position and
    a velocity of 0 or ``count`` values and an effort of ``count`` (else DECODE, the field of
    :data:`JOINT_STATE_FIELDS` and scratch[0] the size found), then the position and the
    effort finite (NON_FINITE) and the effort within +-``bound`` [N] (THRUST_BOUND, scratch[0]
    the value). The names are not compared (the caller knows its thrusters' order); the stamp
    is 0 if the code is DECODE. ``scratch``: any float64 array of one element."""
    n = len(data)
    end = _string_end(data, 12, scratch)
    if end > n:
        return _fault(Fault.DECODE, 0, end, scratch), 0
    pos = _aligned(end, 4)
    if pos + 4 > n or _u32(data, pos, scratch) != count:
        return _fault(Fault.DECODE, 1, _u32(data, pos, scratch) if pos + 4 <= n else 0,
                      scratch), 0
    pos += 4
    for _ in range(count):
        pos = _string_end(data, _aligned(pos, 4), scratch)
        if pos > n:
            return _fault(Fault.DECODE, 1, pos, scratch), 0
    starts = np.full(3, -1, np.int64)
    for c in range(3):
        pos = _aligned(pos, 4)
        size = _u32(data, pos, scratch) if pos + 4 <= n else count + 1
        if size != count and (size != 0 or c == 2):
            return _fault(Fault.DECODE, 2 + c, size, scratch), 0
        pos += 4
        if size:
            pos = _aligned(pos, 8)
            starts[c] = pos
            pos += 8 * size
            if pos > n:
                return _fault(Fault.DECODE, 2 + c, size, scratch), 0
    ns = _stamp(data, scratch)
    for c in (0, 2):
        for j in range(count if starts[c] >= 0 else 0):
            value = _f64(data, starts[c] + 8 * j, scratch)
            if not math.isfinite(value):
                return _fault(Fault.NON_FINITE, 2 + c, value, scratch), ns
    for j in range(count):
        value = _f64(data, starts[2] + 8 * j, scratch)
        if not _within(value, bound):
            return _fault(Fault.THRUST_BOUND, 4, value, scratch), ns
    for j in range(count):
        position[j] = _f64(data, starts[0] + 8 * j, scratch) if starts[0] >= 0 else math.nan
        effort[j] = _f64(data, starts[2] + 8 * j, scratch)
    return OK, ns

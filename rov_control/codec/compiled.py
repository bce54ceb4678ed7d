"""Compiled CDR readers and writers of the 1 kHz paths: one call per message, no Python per field.

In the running nodes a Python line costs three to five times what it costs in a warm benchmark
loop: every cycle starts with cold caches, after the other processes ran (measured in the
controller at 1 kHz: ~135 us of CPU per odometry message, ~40 us in a loop). So the readers and
writers of the loop's messages are compiled (:func:`rov_sim.jit.jit`), on byte arrays that share
memory with the message buffers of :mod:`rov_control.codec.views`; the readers take the received
``bytes`` as they are (numba reads a buffer: no array is made of them).

- :func:`read_odometry` and :func:`read_wrench` accept only a message that the checks of
  :mod:`rov_control.ros.validation` accept too (well formed, the expected frames, every value
  within its bound); for anything else they return ``ok = False`` and the node decodes and
  checks the message in Python, which gives the reason. The stamp is left to the caller.
- :func:`write_odometry` and :func:`write_controller_outputs` fill the stamp and values of
  preallocated messages, as the encoders of :mod:`rov_control.codec.views` do.

Layout (little-endian CDR; offsets from the 4-byte encapsulation header, as alignment is): the
stamp at byte 4 (int32 sec, uint32 nanosec), then ``header.frame_id``; Odometry's
``child_frame_id``, pose (position, orientation x, y, z, w) at the next 8-aligned offset, its
twist (linear, angular) 344 bytes later; WrenchStamped's force and torque after the frame.
"""

from __future__ import annotations

import math

import numpy as np

from rov_control.codec.layout import NS_PER_S
from rov_control.core.frames import YAW_SLOT
from rov_sim.arrays import FloatArray, IntArray
from rov_sim.jit import jit

ByteArray = np.ndarray
Bytes = bytes | ByteArray    # what a reader takes: the bytes rclpy hands over, or a byte array
TWIST_AFTER_POSE = 344       # [bytes] pose (7 doubles) + its covariance (36 doubles)
ODOMETRY_AFTER_TWIST = 336   # [bytes] twist (6 doubles) + its covariance: the end of the message


def frame_bytes(frame: str) -> ByteArray:
    """A frame id as the byte array the readers compare with."""
    return np.frombuffer(frame.encode(), np.uint8).copy()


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
def _after_frame(data: Bytes, pos: int, frame: ByteArray, scratch: FloatArray) -> int:
    """The position after the 4-aligned CDR string at ``pos`` if it is ``frame``, else -1."""
    pos += (-(pos - 4)) % 4
    if pos + 4 > len(data):
        return -1
    length = _u32(data, pos, scratch)
    if length != frame.size + 1 or pos + 4 + length > len(data):
        return -1
    for i in range(frame.size):
        if data[pos + 4 + i] != frame[i]:
            return -1
    return pos + 4 + length


@jit
def _within(value: float, bound: float) -> bool:
    return -bound <= value <= bound          # False for NaN


@jit
def read_odometry(data: Bytes, world: ByteArray, body: ByteArray, max_position: float,
                  max_velocity: float, tolerance: float, slots: IntArray, x: FloatArray,
                  v: FloatArray, scratch: FloatArray) -> tuple[bool, int]:
    """(ok, stamp [ns]) of a serialized nav_msgs/Odometry; if ok, the positions of ``slots``
    [m | rad] (yaw from the quaternion, in (-pi, pi]) are in x (D,) and the body velocities
    [m/s | rad/s] in v (D,). ok: frames ``world`` and ``body``, |position| <= max_position,
    |velocity| <= max_velocity, a unit quaternion to ``tolerance`` (NaN passes none).
    ``scratch``: any float64 array of one element."""
    if len(data) < 12:
        return False, 0
    end = _after_frame(data, 12, world, scratch)
    if end < 0:
        return False, 0
    end = _after_frame(data, end, body, scratch)
    if end < 0:
        return False, 0
    pose = end + (-(end - 4)) % 8
    twist = pose + TWIST_AFTER_POSE
    if twist + ODOMETRY_AFTER_TWIST > len(data):
        return False, 0
    for i in range(3):
        if not _within(_f64(data, pose + 8 * i, scratch), max_position):
            return False, 0
    for i in range(6):
        if not _within(_f64(data, twist + 8 * i, scratch), max_velocity):
            return False, 0
    qx, qy = _f64(data, pose + 24, scratch), _f64(data, pose + 32, scratch)
    qz, qw = _f64(data, pose + 40, scratch), _f64(data, pose + 48, scratch)
    if not abs(math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw) - 1.0) <= tolerance:
        return False, 0
    for j in range(slots.size):
        slot = slots[j]
        if slot == YAW_SLOT:     # frames.quaternion_to_yaw_scalar
            x[j] = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            v[j] = _f64(data, twist + 40, scratch)
        else:
            x[j] = _f64(data, pose + 8 * slot, scratch)
            v[j] = _f64(data, twist + 8 * slot, scratch)
    return True, _stamp(data, scratch)


@jit
def read_wrench(data: Bytes, body: ByteArray, bounds: FloatArray, columns: IntArray,
                tau: FloatArray, scratch: FloatArray) -> tuple[bool, int]:
    """(ok, stamp [ns]) of a serialized geometry_msgs/WrenchStamped; if ok, tau (D,) [N | N m]
    holds its values at ``columns`` (0..5: force x, y, z, torque x, y, z). ok: frame ``body``
    and every value within ``bounds`` (6,) (NaN passes none). ``scratch``: any float64 array of
    one element."""
    if len(data) < 12:
        return False, 0
    end = _after_frame(data, 12, body, scratch)
    if end < 0:
        return False, 0
    start = end + (-(end - 4)) % 8
    if start + 48 > len(data):
        return False, 0
    for i in range(6):
        if not _within(_f64(data, start + 8 * i, scratch), bounds[i]):
            return False, 0
    for j in range(columns.size):
        tau[j] = _f64(data, start + 8 * columns[j], scratch)
    return True, _stamp(data, scratch)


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
def write_controller_outputs(cmd: ByteArray, wrench: int, error: ByteArray, error_at: IntArray,
                             estimates: ByteArray, estimates_at: int, ns: int, columns: IntArray,
                             tau: FloatArray, dx: FloatArray, dv: FloatArray,
                             psi_hat: FloatArray, scratch: FloatArray) -> None:
    """One control sample into the serialized cmd_wrench (tau (D,) at ``columns`` of the
    wrench starting at byte ``wrench``), controller/error (dx, dv, tau at the starts
    ``error_at`` (3,)) and controller/estimates (psi_hat (D, 4) row-major at ``estimates_at``);
    both stamped ``ns`` [ns]."""
    _put_stamp(cmd, ns)
    _put_stamp(error, ns)
    for j in range(tau.size):
        _put_f64(cmd, wrench + 8 * columns[j], tau[j], scratch)
        _put_f64(error, error_at[0] + 8 * j, dx[j], scratch)
        _put_f64(error, error_at[1] + 8 * j, dv[j], scratch)
        _put_f64(error, error_at[2] + 8 * j, tau[j], scratch)
        for p in range(psi_hat.shape[1]):
            _put_f64(estimates, estimates_at + 8 * (j * psi_hat.shape[1] + p), psi_hat[j, p],
                     scratch)

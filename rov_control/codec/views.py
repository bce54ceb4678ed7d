"""The nodes' preallocated messages: serialized once, then written in place by the compiled codec.

The lockstep and 1 kHz loops publish serialized messages (``publish(bytes)``): rclpy's
conversion of an Odometry from its Python object costs about ten times a write in place
(docs/performance.md). Each buffer starts as the serialization of its message with the fixed
fields set (the frames, the DOF names, the layout of the estimates), made by the vectorised
encoders of :mod:`.columns`, with the field layout of docs/design.md and zeros elsewhere; the
writers of :mod:`rov_control.codec.compiled` overwrite the stamp and the values (the messages
are read by the readers there too: one codec per message).

A node handles a subset of the DOFs [surge, sway, heave, yaw], given as ``slots`` (indices into
DOF_NAMES); the other fields stay zero (the orientation: the quaternion of yaw, or identity).
"""

from __future__ import annotations

import struct
from typing import Sequence

import numpy as np

from rov_control.codec import compiled
from rov_control.codec.columns import (encode_clock, encode_float64_multiarray,
                                       encode_joint_state, encode_odometry, encode_wrench)
from rov_control.codec.layout import NS_PER_S
from rov_sim.params import PARAM_NAMES

_TIME = struct.Struct('<iI')
_POSE = struct.Struct('<7d')
_VEC6 = struct.Struct('<6d')


def _offset_of(data: bytes | bytearray, value: float) -> int:
    """Offset of the float64 ``value`` (a sentinel placed in a message) in its CDR bytes."""
    needle = struct.pack('<d', value)
    pos = data.find(needle)
    if pos < 0 or data.find(needle, pos + 1) >= 0:
        raise ValueError('sentinel not found exactly once in the serialized message')
    return pos


class OdometryCdr:
    """nav_msgs/Odometry with fixed frames as CDR bytes (the plant's odometry, in place)."""

    def __init__(self, world_frame: str, body_frame: str) -> None:
        self._buf = bytearray(encode_odometry(
            [0], world_frame, body_frame, [[1.5e-300, 0.0, 0.0]], [[0.0, 0.0, 0.0, 1.0]],
            [[2.5e-300, 0.0, 0.0]], [[0.0, 0.0, 0.0]])[0].tobytes())
        self._pose = _offset_of(self._buf, 1.5e-300)
        self._twist = _offset_of(self._buf, 2.5e-300)
        _POSE.pack_into(self._buf, self._pose, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        _VEC6.pack_into(self._buf, self._twist, *[0.0] * 6)
        self._array = np.frombuffer(self._buf, np.uint8)      # the same memory, for numba
        self._scratch = np.zeros(1)

    def encode(self, ns: int, slots: np.ndarray, x: np.ndarray, v: np.ndarray) -> bytes:
        """The odometry stamped ``ns`` [ns] as bytes: positions x (D,) [m | rad] and body
        velocities v (D,) [m/s | rad/s] (float64) of ``slots`` (int64): position x/y/z and
        linear x/y/z, yaw as the quaternion (0, 0, sin(yaw/2), cos(yaw/2)) and angular.z."""
        compiled.write_odometry(self._array, self._pose, self._twist, int(ns), slots, x, v,
                                self._scratch)
        return bytes(self._buf)

    def encode_vehicle(self, ns: int, s: np.ndarray) -> bytes:
        """The coupled vehicle's odometry stamped ``ns`` [ns] from its state s (13 + n,)
        [p, q, nu, f] (:func:`rov_control.codec.compiled.write_vehicle_odometry`)."""
        compiled.write_vehicle_odometry(self._array, self._pose, self._twist, int(ns), s,
                                        self._scratch)
        return bytes(self._buf)


class ControllerOutputs:
    """The controller's three messages of one control sample, preallocated: cmd_wrench
    (geometry_msgs/WrenchStamped, the body frame), controller/error (sensor_msgs/JointState,
    the DOF names) and controller/estimates (std_msgs/Float64MultiArray (D, 4)), written in one
    compiled call (:func:`rov_control.codec.compiled.write_controller_outputs`). ``columns``:
    the wrench value (0..5: force x, y, z, torque x, y, z) of each DOF; by default those of
    the four-DOF ``slots`` (:func:`rov_control.codec.compiled.wrench_columns`), for the
    coupled vehicle's six DOFs ``arange(6)``: all six components."""

    def __init__(self, body_frame: str, dof_names: Sequence[str], slots: np.ndarray, *,
                 columns: np.ndarray | None = None) -> None:
        d = len(dof_names)
        self._cmd = bytearray(encode_wrench([0], body_frame, [[1.5e-300, 0.0, 0.0]],
                                            [[0.0, 0.0, 0.0]])[0].tobytes())
        self._wrench = _offset_of(self._cmd, 1.5e-300)
        _VEC6.pack_into(self._cmd, self._wrench, *[0.0] * 6)
        self._error, self._error_at = joint_state_buffer('', dof_names, (True, True, True))
        count = d * len(PARAM_NAMES)
        values = (1.5e-300 * (1.0 + np.arange(count))).reshape(1, d, -1)
        self._estimates = bytearray(encode_float64_multiarray(values, ('dof', 'param'))[0]
                                    .tobytes())
        self._estimates_at = _offset_of(self._estimates, 1.5e-300)
        self._arrays = [np.frombuffer(buf, np.uint8)     # the same memory, for numba
                        for buf in (self._cmd, self._error, self._estimates)]
        self._columns = (compiled.wrench_columns(slots) if columns is None
                         else np.ascontiguousarray(columns, dtype=np.int64))
        self._scratch = np.zeros(1)

    def encode(self, ns: int, tau: np.ndarray, dx: np.ndarray, dv: np.ndarray,
               psi_hat: np.ndarray) -> tuple[bytes, bytes, bytes]:
        """(cmd_wrench, controller/error, controller/estimates) stamped ``ns`` [ns] (not the
        estimates: Float64MultiArray has no header): tau (D,) [N | N m] in the wrench (yaw:
        torque.z, the other axes zero), the error's position dx, velocity dv and effort tau
        (D,), and psi_hat (D, 4) row-major."""
        cmd, error, estimates = self._arrays
        compiled.write_controller_outputs(cmd, self._wrench, error, self._error_at,
                                          estimates, self._estimates_at, int(ns),
                                          self._columns, tau, dx, dv, psi_hat, self._scratch)
        return self.messages()

    def messages(self) -> tuple[bytes, bytes, bytes]:
        """The three messages as last written."""
        return bytes(self._cmd), bytes(self._error), bytes(self._estimates)

    def targets(self) -> tuple[np.ndarray, int, np.ndarray, np.ndarray, np.ndarray, int,
                               np.ndarray, np.ndarray]:
        """Where :func:`rov_control.codec.compiled.write_controller_outputs` writes: (cmd,
        wrench start, error, error starts, estimates, estimates start, wrench columns,
        scratch); the byte arrays share memory with the messages."""
        cmd, error, estimates = self._arrays
        return (cmd, self._wrench, error, self._error_at, estimates, self._estimates_at,
                self._columns, self._scratch)


def joint_state_buffer(frame: str, names: Sequence[str], present: tuple[bool, bool, bool]
                       ) -> tuple[bytearray, np.ndarray]:
    """A serialized sensor_msgs/JointState of ``names`` with zero values, and the starts (3,)
    of its position, velocity and effort (-1 where ``present`` says the sequence is empty)."""
    d = len(names)
    sentinels = [1.5e-300, 2.5e-300, 3.5e-300]       # first elements; then 1.5e-290 ...
    columns = [np.array([[s] + [s * 1e10 * (j + 1) for j in range(1, d)]]) if there else None
               for s, there in zip(sentinels, present)]
    buf = bytearray(encode_joint_state([0], frame, names, *columns)[0].tobytes())
    at = np.array([_offset_of(buf, s) if there and d else -1
                   for s, there in zip(sentinels, present)], dtype=np.int64)
    for start in at[at >= 0]:
        buf[start:start + 8 * d] = bytes(8 * d)
    return buf, at


class JointStateCdr:
    """sensor_msgs/JointState of fixed names as CDR bytes, written in place
    (:func:`rov_control.codec.compiled.write_joint_state`): the thrusters' setpoint (PWM [us]
    in ``position``, the allocated thrust [N] in ``effort``) and thrust (``effort`` only),
    ``name`` the thruster names."""

    def __init__(self, frame: str, names: Sequence[str], *, position: bool = False,
                 velocity: bool = False, effort: bool = True) -> None:
        self._buf, self._at = joint_state_buffer(frame, names, (position, velocity, effort))
        self._array = np.frombuffer(self._buf, np.uint8)      # the same memory, for numba
        self._empty = np.zeros(0)
        self._scratch = np.zeros(1)

    def encode(self, ns: int, *, position: np.ndarray | None = None,
               velocity: np.ndarray | None = None,
               effort: np.ndarray | None = None) -> bytes:
        """The message stamped ``ns`` [ns] with the given values (D,) float64 (a sequence the
        message has must be given)."""
        given = (position, velocity, effort)
        for name, start, values in zip(('position', 'velocity', 'effort'), self._at, given):
            if start >= 0 and values is None:
                raise ValueError(f'{name}: the message has it; give its values')
        arrays = [self._empty if v is None else v for v in given]
        compiled.write_joint_state(self._array, self._at, int(ns), arrays[0], arrays[1],
                                   arrays[2], self._scratch)
        return bytes(self._buf)


class ClockCdr:
    """rosgraph_msgs/Clock as CDR bytes."""

    def __init__(self) -> None:
        self._buf = bytearray(encode_clock([0])[0].tobytes())

    def encode(self, ns: int) -> bytes:
        _TIME.pack_into(self._buf, 4, *divmod(int(ns), NS_PER_S))
        return bytes(self._buf)

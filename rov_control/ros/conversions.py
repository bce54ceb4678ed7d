"""Every message <-> array conversion of the nodes, in one place (no ``rclpy.init`` needed).

Field layout (DESIGN.md), for the DOFs [surge, sway, heave, yaw] = slots 0..3:

- ``nav_msgs/Odometry``: ``pose.pose.position.{x,y,z}`` = x1..x3 [m], orientation = quaternion
  of yaw x4 [rad] about z; ``twist.twist.linear.{x,y,z}`` = v1..v3 [m/s],
  ``twist.twist.angular.z`` = v4 [rad/s].
- ``geometry_msgs/WrenchStamped``: ``force.{x,y,z}`` = tau1..tau3 [N], ``torque.z`` = tau4 [N m].
- ``trajectory_msgs/MultiDOFJointTrajectory``: one joint; per point ``transforms[0]``
  (translation, yaw quaternion), ``velocities[0]``, ``accelerations[0]``, ``time_from_start``.
- ``sensor_msgs/JointState``: name = DOF names, position = dx, velocity = dv, effort = tau.
- ``std_msgs/Float64MultiArray``: Psi^ (D, 4) row-major, dims ``dof`` and ``param``.

A node handles a subset of the DOFs, given as ``slots`` (indices into DOF_NAMES); the other
fields are left at zero. Trajectories of many points are also converted straight to and from
their CDR bytes (:func:`trajectory_cdr`, :func:`knots_from_trajectory_cdr`): building the
Python message objects of a 60,000-point trajectory takes seconds, the CDR codec a fraction.
Writers fill preallocated messages in place (the hot loops reuse one message object per topic);
readers write into preallocated arrays.
"""

from __future__ import annotations

import array
import math
import struct
from typing import Sequence

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Transform, Twist, WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from rov_control.codec.cdr import (decode_multidof_trajectory, encode_multidof_trajectory,
                                   TrajectoryPoints)
from rov_control.bag.errors import BagFormatError
from rov_control.core.reference import Knots
from rov_sim.params import DOF_NAMES, PARAM_NAMES
from rov_sim.validation import ConfigError

YAW = DOF_NAMES.index('yaw')
NS_PER_S = 1_000_000_000


def dof_slots(names: Sequence[str]) -> np.ndarray:
    """Slots (indices into DOF_NAMES) of the DOF names; ConfigError for unknown or repeated."""
    names = list(names)
    if not names or len(set(names)) != len(names) or any(n not in DOF_NAMES for n in names):
        raise ConfigError('dof_names', f'must be distinct names drawn from {list(DOF_NAMES)} '
                          f'(got {names})')
    return np.array([DOF_NAMES.index(n) for n in names], dtype=np.int64)


# --- time -------------------------------------------------------------------------------------

def stamp_to_ns(stamp: Time) -> int:
    return stamp.sec * NS_PER_S + stamp.nanosec


def set_stamp(stamp: Time, ns: int) -> None:
    """Write ``ns`` [ns] into a builtin_interfaces Time (or Duration) in place."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def ns_to_seconds(ns: int) -> float:
    """[ns] -> [s], correctly rounded (k * 10 ms gives exactly the float k * 0.01 s would)."""
    return ns / NS_PER_S


def seconds_to_ns(seconds: float) -> int:
    return int(round(seconds * NS_PER_S))


# --- yaw <-> quaternion -----------------------------------------------------------------------

def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` [rad] about z."""
    half = 0.5 * yaw
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] in (-pi, pi] of a quaternion (the z rotation of its ZYX Euler angles)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


# --- odometry ---------------------------------------------------------------------------------

def odometry_message(world_frame: str, body_frame: str) -> Odometry:
    """An Odometry with frames set and identity orientation, to be filled by write_odometry."""
    msg = Odometry()
    msg.header.frame_id = world_frame
    msg.child_frame_id = body_frame
    msg.pose.pose.orientation.w = 1.0
    return msg


def write_odometry(msg: Odometry, ns: int, slots: np.ndarray, x: np.ndarray,
                   v: np.ndarray) -> None:
    """Fill ``msg`` for time ``ns`` with positions x (D,) and body velocities v (D,) in slots."""
    set_stamp(msg.header.stamp, ns)
    p = msg.pose.pose.position
    q = msg.pose.pose.orientation
    lin = msg.twist.twist.linear
    ang = msg.twist.twist.angular
    for j, slot in enumerate(slots):
        if slot == 0:
            p.x, lin.x = float(x[j]), float(v[j])
        elif slot == 1:
            p.y, lin.y = float(x[j]), float(v[j])
        elif slot == 2:
            p.z, lin.z = float(x[j]), float(v[j])
        else:
            q.x, q.y, q.z, q.w = yaw_to_quaternion(float(x[j]))
            ang.z = float(v[j])


def read_odometry(msg: Odometry, slots: np.ndarray, x: np.ndarray, v: np.ndarray) -> None:
    """Write the positions and velocities of ``slots`` from ``msg`` into x (D,) and v (D,).

    Yaw is read from the quaternion, so it comes back in (-pi, pi]; the controller wraps the
    yaw error dx anyway (9).
    """
    p = msg.pose.pose.position
    lin = msg.twist.twist.linear
    for j, slot in enumerate(slots):
        if slot == 0:
            x[j], v[j] = p.x, lin.x
        elif slot == 1:
            x[j], v[j] = p.y, lin.y
        elif slot == 2:
            x[j], v[j] = p.z, lin.z
        else:
            q = msg.pose.pose.orientation
            x[j] = quaternion_to_yaw(q.x, q.y, q.z, q.w)
            v[j] = msg.twist.twist.angular.z


# --- wrench -----------------------------------------------------------------------------------

def wrench_message(body_frame: str) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.frame_id = body_frame
    return msg


def write_wrench(msg: WrenchStamped, ns: int, slots: np.ndarray, tau: np.ndarray) -> None:
    """Fill ``msg`` stamped ``ns`` with tau (D,) [N | N m] in ``slots``; other axes stay 0."""
    set_stamp(msg.header.stamp, ns)
    f = msg.wrench.force
    for j, slot in enumerate(slots):
        if slot == 0:
            f.x = float(tau[j])
        elif slot == 1:
            f.y = float(tau[j])
        elif slot == 2:
            f.z = float(tau[j])
        else:
            msg.wrench.torque.z = float(tau[j])


def read_wrench(msg: WrenchStamped, slots: np.ndarray, tau: np.ndarray) -> None:
    """Write the thrust of ``slots`` from ``msg`` into tau (D,)."""
    f = msg.wrench.force
    axes = (f.x, f.y, f.z, msg.wrench.torque.z)
    for j, slot in enumerate(slots):
        tau[j] = axes[slot]


# --- controller outputs -----------------------------------------------------------------------

def error_message(dof_names: Sequence[str]) -> JointState:
    msg = JointState()
    msg.name = list(dof_names)
    return msg


def write_error(msg: JointState, ns: int, dx: np.ndarray, dv: np.ndarray,
                tau: np.ndarray) -> None:
    """controller/error: position = dx [m | rad], velocity = dv [m/s | rad/s], effort = tau."""
    set_stamp(msg.header.stamp, ns)
    msg.position = array.array('d', dx.tobytes())
    msg.velocity = array.array('d', dv.tobytes())
    msg.effort = array.array('d', tau.tobytes())


def estimates_message(n_dofs: int) -> Float64MultiArray:
    """Float64MultiArray laid out (dof, param) = (D, 4), params in PARAM_NAMES order."""
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label='dof', size=n_dofs, stride=4 * n_dofs),
        MultiArrayDimension(label='param', size=len(PARAM_NAMES), stride=len(PARAM_NAMES)),
    ]
    msg.layout.data_offset = 0
    return msg


def write_estimates(msg: Float64MultiArray, psi_hat: np.ndarray) -> None:
    """psi_hat (D, 4) [m, d_Q, d_L, b] row-major into ``msg.data``."""
    msg.data = array.array('d', np.ascontiguousarray(psi_hat, dtype=float).tobytes())


def read_estimates(msg: Float64MultiArray) -> np.ndarray:
    """The (D, 4) estimates of a controller/estimates message."""
    dims = msg.layout.dim
    if len(dims) != 2 or dims[0].label != 'dof' or dims[1].label != 'param':
        raise ValueError('estimates layout must have dims (dof, param)')
    return np.asarray(msg.data, dtype=float).reshape(dims[0].size, dims[1].size)


# --- trajectories -----------------------------------------------------------------------------

def trajectory_from_knots(knots: Knots, slots: np.ndarray, *, start_ns: int = 0,
                          frame_id: str = '', joint_name: str = 'base_link_fsd'
                          ) -> MultiDOFJointTrajectory:
    """A MultiDOFJointTrajectory of the knots (times [s] from start, per-DOF columns in slots).

    ``start_ns`` 0 means: start at the next odometry the controller receives.
    """
    msg = MultiDOFJointTrajectory()
    set_stamp(msg.header.stamp, start_ns)
    msg.header.frame_id = frame_id
    msg.joint_names = [joint_name]
    points = []
    for k, t in enumerate(knots.times):
        point = MultiDOFJointTrajectoryPoint()
        transform, velocity, acceleration = Transform(), Twist(), Twist()
        transform.rotation.w = 1.0
        for j, slot in enumerate(slots):
            p, vel, acc = (float(knots.positions[k, j]), float(knots.velocities[k, j]),
                           float(knots.accelerations[k, j]))
            if slot == YAW:
                r = transform.rotation
                r.x, r.y, r.z, r.w = yaw_to_quaternion(p)
                velocity.angular.z, acceleration.angular.z = vel, acc
            else:
                axis = 'xyz'[slot]
                setattr(transform.translation, axis, p)
                setattr(velocity.linear, axis, vel)
                setattr(acceleration.linear, axis, acc)
        point.transforms = [transform]
        point.velocities = [velocity]
        point.accelerations = [acceleration]
        set_stamp(point.time_from_start, seconds_to_ns(float(t)))
        points.append(point)
    msg.points = points
    return msg


def knots_from_trajectory(msg: MultiDOFJointTrajectory, slots: np.ndarray) -> Knots:
    """The Knots (times [s] from the start stamp) of a trajectory message, for ``slots``.

    Yaw comes from the quaternions and is unwrapped across points (a turn through pi stays
    continuous). Missing velocities/accelerations count as zero. Raises ConfigError when the
    message cannot be a trajectory (no points, non-increasing times, non-finite values).
    """
    points = msg.points
    if not points:
        raise ConfigError('points', 'a trajectory needs at least one point')
    n, d = len(points), len(slots)
    times = np.empty(n)
    pos, vel, acc = np.zeros((n, d)), np.zeros((n, d)), np.zeros((n, d))
    for k, point in enumerate(points):
        if not point.transforms:
            raise ConfigError(f'points[{k}].transforms', 'needs one transform')
        times[k] = ns_to_seconds(stamp_to_ns(point.time_from_start))
        tr = point.transforms[0]
        twist_v = point.velocities[0] if point.velocities else None
        twist_a = point.accelerations[0] if point.accelerations else None
        for j, slot in enumerate(slots):
            if slot == YAW:
                r = tr.rotation
                pos[k, j] = quaternion_to_yaw(r.x, r.y, r.z, r.w)
                vel[k, j] = twist_v.angular.z if twist_v is not None else 0.0
                acc[k, j] = twist_a.angular.z if twist_a is not None else 0.0
            else:
                axis = 'xyz'[slot]
                pos[k, j] = getattr(tr.translation, axis)
                vel[k, j] = getattr(twist_v.linear, axis) if twist_v is not None else 0.0
                acc[k, j] = getattr(twist_a.linear, axis) if twist_a is not None else 0.0
    for j, slot in enumerate(slots):
        if slot == YAW:
            pos[:, j] = np.unwrap(pos[:, j])
    return Knots(times, pos, vel, acc)


def trajectory_cdr(knots: Knots, slots: np.ndarray, *, start_ns: int = 0, frame_id: str = '',
                   joint_name: str = 'base_link_fsd') -> bytes:
    """:func:`trajectory_from_knots` as serialized CDR bytes (for ``publisher.publish``)."""
    k = len(knots.times)
    table = np.zeros((k, 4, 3))                   # [translation/yaw, velocity, acceleration]
    for j, slot in enumerate(slots):
        table[:, slot, 0] = knots.positions[:, j]
        table[:, slot, 1] = knots.velocities[:, j]
        table[:, slot, 2] = knots.accelerations[:, j]
    yaw = table[:, YAW, 0]
    rotation = np.zeros((k, 4))
    rotation[:, 2], rotation[:, 3] = np.sin(0.5 * yaw), np.cos(0.5 * yaw)
    zeros = np.zeros((k, 2))
    angular = [np.column_stack([zeros, table[:, YAW, c]]) for c in (1, 2)]
    tfs = np.array([seconds_to_ns(float(t)) for t in knots.times], dtype=np.int64)
    return encode_multidof_trajectory(start_ns, frame_id, [joint_name], table[:, :3, 0],
                                      rotation, table[:, :3, 1], angular[0], table[:, :3, 2],
                                      angular[1], tfs)


def knots_from_trajectory_cdr(data: bytes, slots: np.ndarray) -> tuple[int, Knots]:
    """(header stamp [ns], Knots) of a serialized MultiDOFJointTrajectory; same rules as
    :func:`knots_from_trajectory` (yaw from the quaternions, unwrapped; missing velocities or
    accelerations are zero). Raises ConfigError for a payload that is not a trajectory."""
    try:
        points = decode_multidof_trajectory(data)
    except BagFormatError as error:
        raise ConfigError('reference', f'cannot decode: {error}') from None
    return knots_from_points(points, slots)


def knots_from_points(points: TrajectoryPoints, slots: np.ndarray) -> tuple[int, Knots]:
    """:func:`knots_from_trajectory_cdr` of an already decoded trajectory."""
    if len(points.time_from_start_ns) == 0:
        raise ConfigError('points', 'a trajectory needs at least one point')
    if np.isnan(points.translation).any() or np.isnan(points.rotation_xyzw).any():
        raise ConfigError('points', 'every point needs one transform')
    d = len(slots)
    n = len(points.time_from_start_ns)
    pos, vel, acc = np.empty((n, d)), np.empty((n, d)), np.empty((n, d))
    q = points.rotation_xyzw
    yaw = np.unwrap(np.arctan2(2.0 * (q[:, 3] * q[:, 2] + q[:, 0] * q[:, 1]),
                               1.0 - 2.0 * (q[:, 1] ** 2 + q[:, 2] ** 2)))
    for j, slot in enumerate(slots):
        if slot == YAW:
            pos[:, j] = yaw
            vel[:, j] = points.angular_velocity[:, 2]
            acc[:, j] = points.angular_acceleration[:, 2]
        else:
            pos[:, j] = points.translation[:, slot]
            vel[:, j] = points.linear_velocity[:, slot]
            acc[:, j] = points.linear_acceleration[:, slot]
    vel, acc = np.nan_to_num(vel, nan=0.0), np.nan_to_num(acc, nan=0.0)
    times = points.time_from_start_ns / NS_PER_S
    return int(points.stamp_ns), Knots(times, pos, vel, acc)


# --- serialized (CDR) hot paths -----------------------------------------------------------------
# The lockstep and 1 kHz loops publish and take serialized messages (``publish(bytes)``,
# ``create_subscription(..., raw=True)``): rclpy's conversion of an Odometry to and from its
# Python object costs ~13 us and ~50 us per message, these codecs ~1-2 us. Each encoder starts
# from rclpy's own serialization of the message built by the functions above (subscribers decode
# exactly the message ``publish(msg)`` would send) and overwrites the stamp and values in place.
# The views (:class:`OdometryView`, :class:`WrenchView`) decode received bytes into one reused
# object that reads like the rclpy message, parsing whatever strings the sender put there.

_TIME = struct.Struct('<iI')
_U4 = struct.Struct('<I')
_POSE = struct.Struct('<7d')
_VEC6 = struct.Struct('<6d')


def _serialize(msg: object) -> bytearray:
    from rclpy.serialization import serialize_message
    return bytearray(serialize_message(msg))


def _offset_of(data: bytes, value: float) -> int:
    """Offset of the float64 ``value`` (a sentinel placed in a message) in its CDR bytes."""
    needle = struct.pack('<d', value)
    pos = data.find(needle)
    if pos < 0 or data.find(needle, pos + 1) >= 0:
        raise ValueError('sentinel not found exactly once in the serialized message')
    return pos


def _after_string(data: bytes, pos: int) -> int:
    """Position after the CDR string whose length field is at the 4-aligned ``pos``."""
    pos += (-(pos - 4)) % 4
    return pos + 4 + _U4.unpack_from(data, pos)[0]


def _doubles_at(pos: int) -> int:
    return pos + (-(pos - 4)) % 8


class OdometryCdr:
    """nav_msgs/Odometry with fixed frames as CDR bytes (the plant's odometry, in place)."""

    def __init__(self, world_frame: str, body_frame: str) -> None:
        msg = odometry_message(world_frame, body_frame)
        msg.pose.pose.position.x = 1.5e-300
        msg.twist.twist.linear.x = 2.5e-300
        self._buf = _serialize(msg)
        self._pose = _offset_of(self._buf, 1.5e-300)
        self._twist = _offset_of(self._buf, 2.5e-300)
        self._values = [0.0] * 13     # position, orientation (x, y, z, w), linear, angular
        self._values[6] = 1.0

    def encode(self, ns: int, slots: np.ndarray, x: np.ndarray, v: np.ndarray) -> bytes:
        """:func:`write_odometry` as bytes: positions x (D,) and velocities v (D,) in slots."""
        values = self._values
        for slot, xj, vj in zip(slots.tolist(), x.tolist(), v.tolist()):
            if slot == YAW:
                values[3:7] = yaw_to_quaternion(xj)
                values[12] = vj
            else:
                values[slot] = xj
                values[7 + slot] = vj
        buf = self._buf
        _TIME.pack_into(buf, 4, *divmod(int(ns), NS_PER_S))
        _POSE.pack_into(buf, self._pose, *values[:7])
        _VEC6.pack_into(buf, self._twist, *values[7:])
        return bytes(buf)


class WrenchCdr:
    """geometry_msgs/WrenchStamped with a fixed frame as CDR bytes (the controller's command)."""

    def __init__(self, body_frame: str) -> None:
        msg = wrench_message(body_frame)
        msg.wrench.force.x = 1.5e-300
        self._buf = _serialize(msg)
        self._wrench = _offset_of(self._buf, 1.5e-300)
        self._values = [0.0] * 6
        _VEC6.pack_into(self._buf, self._wrench, *self._values)

    def encode(self, ns: int, slots: np.ndarray, tau: np.ndarray) -> bytes:
        """:func:`write_wrench` as bytes: tau (D,) in slots (yaw: torque.z), others zero."""
        values = self._values
        for slot, tj in zip(slots.tolist(), tau.tolist()):
            values[5 if slot == YAW else slot] = tj
        buf = self._buf
        _TIME.pack_into(buf, 4, *divmod(int(ns), NS_PER_S))
        _VEC6.pack_into(buf, self._wrench, *values)
        return bytes(buf)


class ErrorCdr:
    """sensor_msgs/JointState controller/error (names fixed) as CDR bytes."""

    def __init__(self, dof_names: Sequence[str]) -> None:
        d = len(dof_names)
        msg = error_message(dof_names)
        sentinels = [1.5e-300, 2.5e-300, 3.5e-300]       # first elements; then 1.5e-290 ...
        write_error(msg, 0, *(np.array([s] + [s * 1e10 * (j + 1) for j in range(1, d)])
                              for s in sentinels))
        self._buf = _serialize(msg)
        self._starts = [_offset_of(self._buf, s) for s in sentinels]
        self._pack = struct.Struct(f'<{d}d')

    def encode(self, ns: int, dx: np.ndarray, dv: np.ndarray, tau: np.ndarray) -> bytes:
        """:func:`write_error` as bytes: position dx, velocity dv, effort tau."""
        buf, pack = self._buf, self._pack.pack_into
        _TIME.pack_into(buf, 4, *divmod(int(ns), NS_PER_S))
        for start, values in zip(self._starts, (dx, dv, tau)):
            pack(buf, start, *values.tolist())
        return bytes(buf)


class EstimatesCdr:
    """std_msgs/Float64MultiArray controller/estimates (D, 4) as CDR bytes."""

    def __init__(self, n_dofs: int) -> None:
        msg = estimates_message(n_dofs)
        count = n_dofs * len(PARAM_NAMES)
        write_estimates(msg, (1.5e-300 * (1.0 + np.arange(count))).reshape(n_dofs, -1))
        self._buf = _serialize(msg)
        self._start = _offset_of(self._buf, 1.5e-300)
        self._pack = struct.Struct(f'<{count}d')

    def encode(self, psi_hat: np.ndarray) -> bytes:
        """:func:`write_estimates` as bytes: psi_hat (D, 4) row-major."""
        self._pack.pack_into(self._buf, self._start, *psi_hat.ravel().tolist())
        return bytes(self._buf)


class ClockCdr:
    """rosgraph_msgs/Clock as CDR bytes."""

    def __init__(self) -> None:
        from rosgraph_msgs.msg import Clock
        self._buf = _serialize(Clock())

    def encode(self, ns: int) -> bytes:
        _TIME.pack_into(self._buf, 4, *divmod(int(ns), NS_PER_S))
        return bytes(self._buf)


class _Record:
    """A mutable stand-in for a part of a message (duck-typed like the rclpy object)."""

    __slots__ = ('x', 'y', 'z', 'w', 'sec', 'nanosec', 'stamp', 'frame_id', 'position',
                 'orientation', 'linear', 'angular', 'force', 'torque', 'pose', 'twist')


def _record(**fields: object) -> _Record:
    record = _Record()
    for key, value in fields.items():
        setattr(record, key, value)
    return record


def _vector(*names: str) -> _Record:
    return _record(**{name: 0.0 for name in names})


class OdometryView:
    """A serialized Odometry decoded into one reused object with the fields the nodes read
    (header, child_frame_id, pose.pose.position/orientation, twist.twist.linear/angular; no
    covariances): what :func:`read_odometry`, :func:`stamp_to_ns` and the validation read,
    without building rclpy's Python message (~50 us)."""

    __slots__ = ('header', 'child_frame_id', 'pose', 'twist')

    def __init__(self) -> None:
        self.header = _record(stamp=_record(sec=0, nanosec=0), frame_id='')
        self.child_frame_id = ''
        self.pose = _record(pose=_record(position=_vector('x', 'y', 'z'),
                                         orientation=_vector('x', 'y', 'z', 'w')))
        self.twist = _record(twist=_record(linear=_vector('x', 'y', 'z'),
                                           angular=_vector('x', 'y', 'z')))

    def decode(self, data: bytes) -> OdometryView:
        """Fill from CDR bytes (struct.error or UnicodeDecodeError if malformed); self."""
        stamp = self.header.stamp
        stamp.sec, stamp.nanosec = _TIME.unpack_from(data, 4)
        end = _after_string(data, 12)
        self.header.frame_id = data[16:end - 1].decode()
        child = end + (-(end - 4)) % 4
        end = _after_string(data, child)
        self.child_frame_id = data[child + 4:end - 1].decode()
        pos = _doubles_at(end)
        pose = self.pose.pose
        p, q = pose.position, pose.orientation
        p.x, p.y, p.z, q.x, q.y, q.z, q.w = _POSE.unpack_from(data, pos)
        twist = self.twist.twist
        lin, ang = twist.linear, twist.angular
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = _VEC6.unpack_from(data, pos + 344)
        return self


class WrenchView:
    """A serialized WrenchStamped decoded into one reused object (header, wrench)."""

    __slots__ = ('header', 'wrench')

    def __init__(self) -> None:
        self.header = _record(stamp=_record(sec=0, nanosec=0), frame_id='')
        self.wrench = _record(force=_vector('x', 'y', 'z'), torque=_vector('x', 'y', 'z'))

    def decode(self, data: bytes) -> WrenchView:
        """Fill from CDR bytes (struct.error or UnicodeDecodeError if malformed); self."""
        stamp = self.header.stamp
        stamp.sec, stamp.nanosec = _TIME.unpack_from(data, 4)
        end = _after_string(data, 12)
        self.header.frame_id = data[16:end - 1].decode()
        f, t = self.wrench.force, self.wrench.torque
        f.x, f.y, f.z, t.x, t.y, t.z = _VEC6.unpack_from(data, _doubles_at(end))
        return self

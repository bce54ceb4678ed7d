"""Validation of incoming messages: a :class:`Rejection` (reason key + detail) or None.

Pure functions (no ``rclpy``; message objects are read field by field, duck-typed), used by the
nodes before a message touches their state, and unit-tested in test/ros/test_message_validation.py.
A rejected message leaves the node in its last good state; the node counts the rejection under
its reason key (:data:`REASONS`) and warns, throttled per reason (:class:`WarnThrottle`).

Checks:

- ``odom`` (nav_msgs/Odometry): every pose/twist number finite; |position| <= ``max_position``
  [m], |velocity| <= ``max_velocity`` [m/s | rad/s]; orientation a unit quaternion (to
  ``quaternion_tolerance``); ``header.frame_id`` = the world frame and ``child_frame_id`` = the
  body frame; stamp not older than the last accepted one (equal: a lockstep retransmission);
  optionally within ``max_clock_skew`` [s] of the receiver's clock.
- ``cmd_wrench`` (geometry_msgs/WrenchStamped): six finite numbers, each |.| <= ``max_thrust``
  [N | N m] (per controlled DOF), frame = the body frame, stamp order and clock skew as above.
- ``reference`` (trajectory_msgs/MultiDOFJointTrajectory, decoded by
  :func:`rov_control.codec.trajectory.decode_multidof_trajectory`): at least one point, one
  joint, per point exactly one transform and at most one velocity and acceleration, finite
  values within bounds, unit quaternions, time_from_start >= 0 and strictly increasing, frame =
  world frame.

:class:`OdometryCheck` and :class:`WrenchCheck` are the first two for one configuration, on the
values of a decoded view (:mod:`rov_control.codec.views`): the usual case in one comparison per
value (the 1 kHz loop), anything else decided by the functions themselves, so the outcome and
the reason are theirs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import sys
from typing import Any, NamedTuple, Sequence

import numpy as np

from rov_control.core.frames import YAW_SLOT

NS_PER_S = 1_000_000_000
_FINITE = sys.float_info.max    # a bound that every finite value, and only those, is within

NON_FINITE = 'non_finite'
OUT_OF_BOUNDS = 'out_of_bounds'
QUATERNION = 'quaternion'
FRAME_ID = 'frame_id'
STAMP_ORDER = 'stamp_order'
STAMP_SKEW = 'stamp_skew'
EMPTY = 'empty_points'
TIME_ORDER = 'time_order'
ARRAY_LENGTH = 'array_length'
DECODE = 'decode'
REASONS = (NON_FINITE, OUT_OF_BOUNDS, QUATERNION, FRAME_ID, STAMP_ORDER, STAMP_SKEW, EMPTY,
           TIME_ORDER, ARRAY_LENGTH, DECODE)


class Rejection(NamedTuple):
    """Why a message was refused: ``reason`` (one of REASONS) and a human-readable detail."""

    reason: str
    detail: str

    def __str__(self) -> str:
        return f'{self.reason}: {self.detail}'


@dataclass(frozen=True)
class Limits:
    """Physical plausibility bounds of incoming data (SI units).

    ``max_clock_skew`` [s]: largest |stamp - receiver clock|; 0 disables the check (the
    controller takes its time from stamps only, and a lockstep plant's simulated time is not
    the controller's wall clock).
    """

    max_position: float = 1.0e4          # [m]
    max_velocity: float = 50.0           # [m/s | rad/s]
    max_acceleration: float = 1.0e3      # [m/s^2 | rad/s^2] (reference only)
    max_thrust: float = 1.0e5            # [N | N m]
    quaternion_tolerance: float = 1.0e-3
    max_clock_skew: float = 0.0          # [s]; 0: off


def _stamp_ns(stamp: Any) -> int:
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def check_stamp(ns: int, *, last_ns: int | None = None, now_ns: int | None = None,
                max_skew: float = 0.0) -> Rejection | None:
    """Stamp ``ns`` [ns] older than ``last_ns`` or more than ``max_skew`` [s] from ``now_ns``."""
    if last_ns is not None and last_ns >= 0 and ns < last_ns:
        return Rejection(STAMP_ORDER, f'stamp {ns / 1e9:.6f} s is older than the last accepted '
                         f'{last_ns / 1e9:.6f} s')
    if max_skew > 0 and now_ns is not None and abs(ns - now_ns) > max_skew * NS_PER_S:
        return Rejection(STAMP_SKEW, f'stamp {ns / 1e9:.3f} s is {(ns - now_ns) / 1e9:+.3f} s '
                         f'from the clock (limit {max_skew:g} s)')
    return None


def check_frame(actual: str, expected: str, what: str) -> Rejection | None:
    if actual != expected:
        shown = repr(actual) if actual else 'empty'
        return Rejection(FRAME_ID, f'{what} is {shown}, expected {expected!r}')
    return None


def _finite_bounded(values: Sequence[float], names: str, bound: float,
                    unit: str) -> Rejection | None:
    for value in values:            # the usual case in one comparison each (NaN fails it)
        if not -bound <= value <= bound:
            break
    else:
        return None
    for name, value in zip(names.split(), values):
        if not math.isfinite(value):
            return Rejection(NON_FINITE, f'{name} = {value}')
    for name, value in zip(names.split(), values):
        if abs(value) > bound:
            return Rejection(OUT_OF_BOUNDS, f'|{name}| = {abs(value):.4g} {unit} > {bound:g}')
    return None


def check_quaternion(x: float, y: float, z: float, w: float,
                     tolerance: float) -> Rejection | None:
    if abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) <= tolerance:
        return None                 # the usual case (NaN fails it)
    values = (x, y, z, w)
    if not all(math.isfinite(v) for v in values):
        return Rejection(NON_FINITE, f'orientation = {values}')
    norm = math.sqrt(sum(v * v for v in values))
    if abs(norm - 1.0) > tolerance:
        return Rejection(QUATERNION, f'orientation norm {norm:.6g} is not 1')
    return None


def check_odometry(msg: Any, *, world_frame: str, body_frame: str, limits: Limits = Limits(),
                   last_ns: int | None = None, now_ns: int | None = None) -> Rejection | None:
    """None if the Odometry ``msg`` is usable, else why not (checks: module docstring)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    return (_finite_bounded((p.x, p.y, p.z), 'position.x position.y position.z',
                            limits.max_position, 'm')
            or check_quaternion(q.x, q.y, q.z, q.w, limits.quaternion_tolerance)
            or _finite_bounded((lin.x, lin.y, lin.z, ang.x, ang.y, ang.z),
                               'linear.x linear.y linear.z angular.x angular.y angular.z',
                               limits.max_velocity, 'm/s | rad/s')
            or check_frame(msg.header.frame_id, world_frame, 'header.frame_id')
            or check_frame(msg.child_frame_id, body_frame, 'child_frame_id')
            or check_stamp(_stamp_ns(msg.header.stamp), last_ns=last_ns, now_ns=now_ns,
                           max_skew=limits.max_clock_skew))


def check_wrench(msg: Any, *, body_frame: str,
                 max_thrust: Sequence[float] | np.ndarray | float = 1.0e5,
                 slots: Sequence[int] | np.ndarray = (0, 1, 2, 3), last_ns: int | None = None,
                 now_ns: int | None = None, max_skew: float = 0.0) -> Rejection | None:
    """None if the WrenchStamped ``msg`` is usable, else why not.

    ``max_thrust`` [N | N m]: a bound per entry of ``slots`` (DOF slots 0..3 = force.x/y/z,
    torque.z) or one for all; the axes that are not a DOF (torque.x/y) must be finite only.
    """
    f, t = msg.wrench.force, msg.wrench.torque
    axes = (f.x, f.y, f.z, t.z)
    names = ('force.x', 'force.y', 'force.z', 'torque.z')
    for name, value in zip(names + ('torque.x', 'torque.y'), axes + (t.x, t.y)):
        if not math.isfinite(value):
            return Rejection(NON_FINITE, f'{name} = {value}')
    bounds = np.broadcast_to(np.asarray(max_thrust, dtype=float), (len(slots),))
    for slot, bound in zip(slots, bounds):
        if abs(axes[slot]) > bound:
            return Rejection(OUT_OF_BOUNDS, f'|{names[slot]}| = {abs(axes[slot]):.4g} > '
                             f'{bound:g} (max_thrust)')
    return (check_frame(msg.header.frame_id, body_frame, 'header.frame_id')
            or check_stamp(_stamp_ns(msg.header.stamp), last_ns=last_ns, now_ns=now_ns,
                           max_skew=max_skew))


class WrenchCheck:
    """:func:`check_wrench` with fixed ``body_frame``, ``max_thrust``, ``slots`` and
    ``max_skew``, for a :class:`rov_control.codec.views.WrenchView` (its ``values``: force x, y,
    z, torque x, y, z, and ``stamp_ns``): None at once when every value is within its bound
    (a NaN is within none), the frame and the stamp are good; else :func:`check_wrench`."""

    def __init__(self, *, body_frame: str, max_thrust: Sequence[float] | np.ndarray | float,
                 slots: Sequence[int] | np.ndarray, max_skew: float = 0.0) -> None:
        self._body_frame, self._max_thrust, self._slots = body_frame, max_thrust, slots
        self._max_skew = max_skew
        bounds = [_FINITE] * 6
        for slot, bound in zip(slots, np.broadcast_to(np.asarray(max_thrust, dtype=float),
                                                      (len(slots),))):
            bounds[5 if slot == YAW_SLOT else int(slot)] = float(bound)
        self.bounds = tuple(bounds)      # force x, y, z, torque x, y, z [N | N m]
        self._frame = body_frame
        self._skew_ns = max_skew * NS_PER_S if max_skew > 0 else 0.0

    def __call__(self, view: Any, last_ns: int | None = None,
                 now_ns: int | None = None) -> Rejection | None:
        if view.header.frame_id == self._frame:
            for value, bound in zip(view.values, self.bounds):
                if not -bound <= value <= bound:
                    break
            else:
                ns = view.stamp_ns
                if ((last_ns is None or last_ns < 0 or ns >= last_ns)
                        and (not self._skew_ns or now_ns is None
                             or abs(ns - now_ns) <= self._skew_ns)):
                    return None
        return check_wrench(view, body_frame=self._body_frame, max_thrust=self._max_thrust,
                            slots=self._slots, last_ns=last_ns, now_ns=now_ns,
                            max_skew=self._max_skew)


class OdometryCheck:
    """:func:`check_odometry` with fixed frames and limits, for a
    :class:`rov_control.codec.views.OdometryView` (its ``values``: position, orientation
    (x, y, z, w), linear, angular, and ``stamp_ns``): None at once in the usual case, else
    :func:`check_odometry`."""

    def __init__(self, *, world_frame: str, body_frame: str, limits: Limits = Limits()) -> None:
        self._frames = (world_frame, body_frame)
        self._limits = limits
        self._bounds = (limits.max_position,) * 3 + (_FINITE,) * 4 + (limits.max_velocity,) * 6
        self._tolerance = limits.quaternion_tolerance
        skew = limits.max_clock_skew
        self._skew_ns = skew * NS_PER_S if skew > 0 else 0.0

    def __call__(self, view: Any, last_ns: int | None = None,
                 now_ns: int | None = None) -> Rejection | None:
        values = view.values
        if (view.header.frame_id, view.child_frame_id) == self._frames:
            for value, bound in zip(values, self._bounds):
                if not -bound <= value <= bound:
                    break
            else:
                x, y, z, w = values[3:7]
                ns = view.stamp_ns
                if (abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) <= self._tolerance
                        and (last_ns is None or last_ns < 0 or ns >= last_ns)
                        and (not self._skew_ns or now_ns is None
                             or abs(ns - now_ns) <= self._skew_ns)):
                    return None
        return check_odometry(view, world_frame=self._frames[0], body_frame=self._frames[1],
                              limits=self._limits, last_ns=last_ns, now_ns=now_ns)


def check_trajectory(points: Any, *, world_frame: str, limits: Limits = Limits()
                     ) -> Rejection | None:
    """None if a decoded trajectory (:class:`rov_control.codec.trajectory.TrajectoryPoints`) is
    usable.

    Velocities and accelerations may be absent (they read as NaN and count as zero).
    """
    n = len(points.time_from_start_ns)
    if n == 0:
        return Rejection(EMPTY, 'a trajectory needs at least one point')
    if len(points.joint_names) != 1:
        return Rejection(ARRAY_LENGTH, f'{len(points.joint_names)} joint names, expected 1')
    counts = getattr(points, 'counts', None)
    if counts is not None:
        for column, (what, allowed) in enumerate((('transforms', (1,)),
                                                  ('velocities', (0, 1)),
                                                  ('accelerations', (0, 1)))):
            bad = np.flatnonzero(~np.isin(counts[:, column], allowed))
            if bad.size:
                k = int(bad[0])
                return Rejection(ARRAY_LENGTH, f'points[{k}] has {int(counts[k, column])} '
                                 f'{what}, expected {" or ".join(map(str, allowed))}')
    elif np.isnan(points.translation).any() or np.isnan(points.rotation_xyzw).any():
        return Rejection(ARRAY_LENGTH, 'every point needs one transform')
    for what, table, bound in (('translation', points.translation, limits.max_position),
                               ('rotation', points.rotation_xyzw, 1.0 + limits.
                                quaternion_tolerance),
                               ('velocity', np.concatenate([points.linear_velocity,
                                                            points.angular_velocity], 1),
                                limits.max_velocity),
                               ('acceleration', np.concatenate([points.linear_acceleration,
                                                                points.angular_acceleration],
                                                               1), limits.max_acceleration)):
        values = table
        if what in ('velocity', 'acceleration'):        # absent (count 0) reads as NaN
            present = (counts[:, 1 if what == 'velocity' else 2] > 0 if counts is not None
                       else ~np.isnan(table).all(axis=1))
            values = np.where(present[:, None], table, 0.0)
        if not np.isfinite(values).all():
            k = int(np.flatnonzero(~np.isfinite(values).all(axis=1))[0])
            return Rejection(NON_FINITE, f'points[{k}] {what} is not finite')
        if (np.abs(values) > bound).any():
            k = int(np.flatnonzero((np.abs(values) > bound).any(axis=1))[0])
            return Rejection(OUT_OF_BOUNDS, f'points[{k}] |{what}| > {bound:g}')
    norms = np.linalg.norm(points.rotation_xyzw, axis=1)
    bad = np.flatnonzero(np.abs(norms - 1.0) > limits.quaternion_tolerance)
    if bad.size:
        return Rejection(QUATERNION, f'points[{int(bad[0])}] rotation norm '
                         f'{norms[bad[0]]:.6g} is not 1')
    tfs = np.asarray(points.time_from_start_ns)
    if tfs[0] < 0:
        return Rejection(TIME_ORDER, 'points[0] time_from_start is negative')
    steps = np.diff(tfs)
    if (steps <= 0).any():
        k = int(np.flatnonzero(steps <= 0)[0]) + 1
        return Rejection(TIME_ORDER, f'points[{k}] time_from_start {tfs[k] / 1e9:.6f} s does '
                         f'not increase (previous {tfs[k - 1] / 1e9:.6f} s)')
    return check_frame(points.frame_id, world_frame, 'header.frame_id')


class WarnThrottle:
    """At most one warning per (topic, reason) every ``period`` [s] of the caller's clock."""

    def __init__(self, period: float = 5.0) -> None:
        self.period = period
        self._last: dict[tuple[str, str], float] = {}

    def due(self, topic: str, reason: str, now: float) -> bool:
        last = self._last.get((topic, reason))
        if last is not None and now - last < self.period:
            return False
        self._last[(topic, reason)] = now
        return True

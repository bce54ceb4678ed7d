"""Checks of incoming messages: a :class:`Rejection` (reason key + detail) or None.

Pure functions (no ``rclpy``), used by the nodes before a message touches their state, and
unit-tested in test/ros/test_message_checks.py. A rejected message leaves the node in its
last good state; the node counts the rejection under its reason key (:data:`REASONS`) and warns,
throttled per reason (:class:`WarnThrottle`).

Checks:

- ``odom`` (nav_msgs/Odometry) and ``cmd_wrench`` (geometry_msgs/WrenchStamped) are decided
  by the compiled readers that read them, in one call
  (:func:`rov_control.codec.compiled.read_odometry`, ``read_wrench``: every value finite and
  within its bound, a unit quaternion, the expected frames); :func:`odometry_rejection` and
  :func:`wrench_rejection` only word what they found (which field, its value, the bound). Here:
  the stamp, against the node's state (:func:`check_stamp`): not older than the last accepted
  one (equal: a lockstep retransmission), optionally within ``max_clock_skew`` [s] of the
  receiver's clock.
- ``reference`` (trajectory_msgs/MultiDOFJointTrajectory, decoded by
  :func:`rov_control.codec.trajectory.decode_multidof_trajectory`): at least one point, one
  joint, per point exactly one transform and at most one velocity and acceleration, finite
  values within bounds, unit quaternions, time_from_start >= 0 and strictly increasing, frame =
  world frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from rov_control.codec import compiled

NS_PER_S = 1_000_000_000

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


_ODOMETRY_PARTS = ('header.frame_id', 'child_frame_id', 'pose and twist')
_WRENCH_PARTS = ('header.frame_id', 'wrench')


def _rejection(fault: compiled.Fault, name: str, value: float, data: bytes, expected: str,
               bound: str) -> Rejection:
    """The words of a fault a compiled reader found (``value``: its ``scratch[0]``)."""
    if fault == compiled.Fault.FRAME:
        return check_frame(compiled.string_at(data, int(value)), expected, name) or Rejection(
            FRAME_ID, f'{name} is not {expected!r}')
    if fault == compiled.Fault.NON_FINITE:
        return Rejection(NON_FINITE, f'{name} = {value}')
    if fault == compiled.Fault.QUATERNION:
        return Rejection(QUATERNION, f'orientation norm {value:.6g} is not 1')
    return Rejection(OUT_OF_BOUNDS, f'|{name}| = {abs(value):.4g} {bound}')


def odometry_rejection(code: int, data: bytes, value: float, *, world_frame: str,
                       body_frame: str, limits: Limits) -> Rejection:
    """Why :func:`rov_control.codec.compiled.read_odometry` refused ``data`` with ``code``
    (not OK), ``value`` its ``scratch[0]``, for the frames and limits it was given."""
    fault, field = compiled.fault(code)
    if fault == compiled.Fault.DECODE:
        return Rejection(DECODE, f'cannot decode: {len(data)} bytes, too short for the '
                         f'{_ODOMETRY_PARTS[field]} ({int(value)} needed)')
    bound = (f'm > {limits.max_position:g}' if fault == compiled.Fault.POSITION_BOUND
             else f'm/s | rad/s > {limits.max_velocity:g}')
    return _rejection(fault, compiled.ODOMETRY_FIELDS[field], value, data,
                      body_frame if field == 1 else world_frame, bound)


def wrench_rejection(code: int, data: bytes, value: float, *, body_frame: str,
                     bounds: np.ndarray) -> Rejection:
    """Why :func:`rov_control.codec.compiled.read_wrench` refused ``data`` with ``code`` (not
    OK), ``value`` its ``scratch[0]``, for the frame and the (6,) ``bounds`` it was given."""
    fault, field = compiled.fault(code)
    if fault == compiled.Fault.DECODE:
        return Rejection(DECODE, f'cannot decode: {len(data)} bytes, too short for the '
                         f'{_WRENCH_PARTS[field]} ({int(value)} needed)')
    bound = f'> {bounds[field - 1]:g} (max_thrust)' if field else ''
    return _rejection(fault, compiled.WRENCH_FIELDS[field], value, data, body_frame, bound)


def joint_state_rejection(code: int, data: bytes, value: float, *, count: int,
                          bound: float) -> Rejection:
    """Why :func:`rov_control.codec.compiled.read_joint_state` refused ``data`` (the thrusters'
    setpoint of ``count`` thrusters) with ``code``, ``value`` its ``scratch[0]``."""
    fault, field = compiled.fault(code)
    name = compiled.JOINT_STATE_FIELDS[field]
    if fault == compiled.Fault.DECODE:
        if field == 0:
            return Rejection(DECODE, f'cannot decode: {len(data)} bytes, too short for the '
                             f'header ({int(value)} needed)')
        return Rejection(ARRAY_LENGTH, f'{name} has {int(value)} entries, expected {count} '
                         'thrusters' + ('' if field == 1 else ' (or none)'))
    return _rejection(fault, name, value, data, '', f'N > {bound:g} (max_setpoint)')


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

"""Message checks (rov_control.ros.message_checks) and the /diagnostics bookkeeping, pure.

No ``rclpy.init``. Odometry and wrenches are built as rclpy message objects field by field and
serialized by rclpy (a reference encoder independent of ours); the compiled reader that the
nodes call decides (:mod:`rov_control.codec.compiled`) and validation words its code as the
nodes log it. Trajectories are encoded to CDR and decoded as the controller does. Each bad case
changes one field and names the reason it must be rejected for.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

from rov_control.codec import compiled
from rov_control.codec.trajectory import (decode_multidof_trajectory, encode_multidof_trajectory,
                                          trajectory_cdr)
from rov_control.ros import conversions as conv
from rov_control.ros import message_checks as checks
from rov_control.ros.diagnostics import NodeStatus
from rov_control.core.reference import Knots

ALL = conv.dof_slots(['surge', 'sway', 'heave', 'yaw'])
SLOTS = {'all': ALL, 'surge': conv.dof_slots(['surge']),
         'yaw_heave': conv.dof_slots(['yaw', 'heave'])}
W, B = 'odom_ned', 'base_link_fsd'
LIMITS = checks.Limits(max_position=100.0, max_velocity=5.0)
YAW = 2.5


def odom(ns: int = 7_000_000_123) -> Odometry:
    """A good Odometry, every pose and twist field set (the DOFs' and the others')."""
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id, msg.child_frame_id = W, B
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = 1.0, -2.0, 3.0
    q.z, q.w = math.sin(YAW / 2), math.cos(YAW / 2)
    lin, ang = msg.twist.twist.linear, msg.twist.twist.angular
    lin.x, lin.y, lin.z = 0.1, 0.2, -0.3
    ang.x, ang.y, ang.z = 0.01, -0.02, 0.05
    msg.pose.covariance[0] = msg.twist.covariance[35] = math.nan   # not read
    return msg


def wrench(ns: int = -3_000_000_001) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id = B
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z, t.x, t.y, t.z = 10.0, -20.0, 30.0, 1.0, -2.0, 4.0
    return msg


def _set(path: str, value: Any) -> Callable[[Any], None]:
    def apply(msg: Any) -> None:
        *parents, leaf = path.split('.')
        for part in parents:
            msg = getattr(msg, part)
        setattr(msg, leaf, value)
    return apply


def read_odometry(data: bytes, slots: np.ndarray = ALL, limits: checks.Limits = LIMITS
                  ) -> tuple[checks.Rejection | None, int, np.ndarray, np.ndarray]:
    """(rejection, stamp, x, v) as the controller reads serialized odometry (x, v: 99 where
    not read)."""
    x, v, scratch = np.full(len(slots), 99.0), np.full(len(slots), 99.0), np.zeros(1)
    code, ns = compiled.read_odometry(data, compiled.frame_bytes(W), compiled.frame_bytes(B),
                                      limits.max_position, limits.max_velocity,
                                      limits.quaternion_tolerance, slots, x, v, scratch)
    rejection = None if code == compiled.OK else checks.odometry_rejection(
        code, data, scratch[0], world_frame=W, body_frame=B, limits=limits)
    return rejection, ns, x, v


MAX_THRUST = {'all': [50.0, 50.0, 50.0, 8.0], 'surge': [50.0], 'yaw_heave': [8.0, 50.0]}


def read_wrench(data: bytes, slots: str = 'all'
                ) -> tuple[checks.Rejection | None, int, np.ndarray]:
    """(rejection, stamp, tau) as the plant reads a serialized command (tau: 99 where not
    read)."""
    columns = compiled.wrench_columns(SLOTS[slots])
    bounds = compiled.wrench_bounds(columns, MAX_THRUST[slots])
    tau, scratch = np.full(len(columns), 99.0), np.zeros(1)
    code, ns = compiled.read_wrench(data, compiled.frame_bytes(B), bounds, columns, tau,
                                    scratch)
    rejection = None if code == compiled.OK else checks.wrench_rejection(
        code, data, scratch[0], body_frame=B, bounds=bounds)
    return rejection, ns, tau


@pytest.mark.parametrize('slots', list(SLOTS))
def test_good_messages_pass_and_read_as_rclpy_has_them(slots: str) -> None:
    msg = odom()
    rejection, ns, x, v = read_odometry(serialize_message(msg), SLOTS[slots])
    assert rejection is None and ns == 7_000_000_123
    p, lin = msg.pose.pose.position, msg.twist.twist.linear
    expected = {0: (p.x, lin.x), 1: (p.y, lin.y), 2: (p.z, lin.z),
                3: (YAW, msg.twist.twist.angular.z)}
    for j, slot in enumerate(SLOTS[slots]):
        assert x[j] == pytest.approx(expected[slot][0], abs=1e-15) and v[j] == expected[slot][1]
    rejection, ns, tau = read_wrench(serialize_message(wrench()), slots)
    assert rejection is None and ns == -3_000_000_001
    assert tau.tolist() == [[10.0, -20.0, 30.0, 4.0][slot] for slot in SLOTS[slots]]


ODOMETRY_CHANGES = [
    ('nan x', _set('pose.pose.position.x', math.nan), checks.NON_FINITE, 'position.x = nan'),
    ('inf z', _set('pose.pose.position.z', -math.inf), checks.NON_FINITE, 'position.z = -inf'),
    ('y beyond', _set('pose.pose.position.y', -100.0000001), checks.OUT_OF_BOUNDS,
     '|position.y| = 100 m > 100'),
    ('inf yaw rate', _set('twist.twist.angular.z', math.inf), checks.NON_FINITE,
     'angular.z = inf'),
    ('nan roll rate, not a DOF', _set('twist.twist.angular.x', math.nan), checks.NON_FINITE,
     'angular.x = nan'),
    ('sway beyond', _set('twist.twist.linear.y', 5.001), checks.OUT_OF_BOUNDS,
     '|linear.y| = 5.001 m/s | rad/s > 5'),
    ('nan w', _set('pose.pose.orientation.w', math.nan), checks.NON_FINITE, 'orientation.w = nan'),
    ('inf qx', _set('pose.pose.orientation.x', math.inf), checks.NON_FINITE,
     'orientation.x = inf'),
    ('not unit', _set('pose.pose.orientation.w', 0.0), checks.QUATERNION,
     f'orientation norm {math.sin(YAW / 2):.6g} is not 1'),
    ('qx', _set('pose.pose.orientation.x', 0.5), checks.QUATERNION, 'orientation norm 1.11803'),
    ('empty frame', _set('header.frame_id', ''), checks.FRAME_ID,
     "header.frame_id is empty, expected 'odom_ned'"),
    ('other frame', _set('header.frame_id', 'odom_neu'), checks.FRAME_ID,
     "header.frame_id is 'odom_neu', expected 'odom_ned'"),
    ('longer frame', _set('header.frame_id', 'odom_ned2'), checks.FRAME_ID, "'odom_ned2'"),
    ('prefix frame', _set('header.frame_id', 'odom'), checks.FRAME_ID, "is 'odom'"),
    ('empty child', _set('child_frame_id', ''), checks.FRAME_ID,
     "child_frame_id is empty, expected 'base_link_fsd'"),
    ('other child', _set('child_frame_id', 'base_link'), checks.FRAME_ID,
     "child_frame_id is 'base_link', expected 'base_link_fsd'"),
    ('unicode child', _set('child_frame_id', 'base_link_fsd\u00e9'), checks.FRAME_ID,
     "child_frame_id is 'base_link_fsd\u00e9'"),
    # values are checked before frames (as the node names the reason)
    ('nan x, other frame', lambda msg: (_set('pose.pose.position.x', math.nan)(msg),
                                        _set('header.frame_id', 'map')(msg)),
     checks.NON_FINITE, 'position.x = nan'),
]


@pytest.mark.parametrize('name,change,reason,detail', ODOMETRY_CHANGES,
                         ids=[c[0] for c in ODOMETRY_CHANGES])
@pytest.mark.parametrize('slots', list(SLOTS))
def test_bad_odometry_is_refused_for_its_reason(name: str, change: Callable[[Any], None],
                                                reason: str, detail: str, slots: str) -> None:
    msg = odom()
    change(msg)
    rejection, ns, x, v = read_odometry(serialize_message(msg), SLOTS[slots])
    assert rejection is not None and rejection.reason == reason, rejection
    assert detail in rejection.detail and '\n' not in str(rejection), rejection
    assert ns == 7_000_000_123                      # for the retransmission check
    assert (x == 99.0).all() and (v == 99.0).all()  # nothing read


@pytest.mark.parametrize('path,value', [('pose.pose.position.x', 100.0),
                                        ('pose.pose.position.z', -100.0),
                                        ('twist.twist.linear.x', -5.0),
                                        ('twist.twist.angular.y', 5.0),
                                        ('pose.pose.orientation.w', math.cos(YAW / 2) + 5e-4)])
def test_values_at_their_bounds_pass(path: str, value: float) -> None:
    msg = odom()
    _set(path, value)(msg)
    assert read_odometry(serialize_message(msg))[0] is None


def test_every_truncation_is_refused_as_decode_without_raising() -> None:
    data = serialize_message(odom())
    parts = set()
    for n in range(len(data)):
        rejection = read_odometry(data[:n])[0]
        assert rejection is not None and rejection.reason == checks.DECODE, n
        assert rejection.detail.startswith(f'cannot decode: {n} bytes, too short for the ')
        parts.add(rejection.detail.split('too short for the ')[1].split(' (')[0])
    assert parts == {'header.frame_id', 'child_frame_id', 'pose and twist'}
    data = serialize_message(wrench())
    for n in range(len(data)):
        rejection = read_wrench(data[:n])[0]
        assert rejection is not None and rejection.reason == checks.DECODE, n
    assert read_wrench(data[:len(data) - 1])[0] == checks.Rejection(
        checks.DECODE, f'cannot decode: {len(data) - 1} bytes, too short for the wrench '
        f'({len(data)} needed)')


def test_stamps_out_of_order_or_far_from_the_clock() -> None:
    ns = 1_000_000_000
    assert checks.check_stamp(ns, last_ns=ns) is None                 # a lockstep retransmission
    assert checks.check_stamp(ns, last_ns=-1) is None                 # nothing accepted yet
    assert checks.check_stamp(ns, last_ns=ns + 1).reason == checks.STAMP_ORDER
    far = checks.check_stamp(ns, now_ns=4_000_000_000, max_skew=2.0)
    assert far.reason == checks.STAMP_SKEW and '-3.000 s' in far.detail
    assert checks.check_stamp(ns, now_ns=2_500_000_000, max_skew=2.0) is None
    # skew off (0): simulated stamps are fine whatever the wall clock says
    assert checks.check_stamp(ns, now_ns=10 ** 18) is None


WRENCH_CHANGES = [
    ('nan surge', _set('wrench.force.x', math.nan), checks.NON_FINITE, 'force.x = nan'),
    ('inf yaw', _set('wrench.torque.z', math.inf), checks.NON_FINITE, 'torque.z = inf'),
    ('inf roll, not a DOF', _set('wrench.torque.x', -math.inf), checks.NON_FINITE,
     'torque.x = -inf'),
    ('surge beyond', _set('wrench.force.x', 50.5), checks.OUT_OF_BOUNDS,
     '|force.x| = 50.5 > 50 (max_thrust)'),
    ('yaw beyond', _set('wrench.torque.z', -8.01), checks.OUT_OF_BOUNDS,
     '|torque.z| = 8.01 > 8 (max_thrust)'),
    ('empty frame', _set('header.frame_id', ''), checks.FRAME_ID,
     "header.frame_id is empty, expected 'base_link_fsd'"),
    ('other frame', _set('header.frame_id', 'odom_ned'), checks.FRAME_ID,
     "header.frame_id is 'odom_ned'"),
]


@pytest.mark.parametrize('name,change,reason,detail', WRENCH_CHANGES,
                         ids=[c[0] for c in WRENCH_CHANGES])
def test_bad_wrench_is_refused_for_its_reason(name: str, change: Callable[[Any], None],
                                              reason: str, detail: str) -> None:
    msg = wrench()
    change(msg)
    rejection, ns, tau = read_wrench(serialize_message(msg))
    assert rejection is not None and rejection.reason == reason, rejection
    assert detail in rejection.detail, rejection
    assert ns == -3_000_000_001 and (tau == 99.0).all()


def test_wrench_limits_are_per_dof_and_the_others_need_only_be_finite() -> None:
    msg = wrench()
    msg.wrench.torque.y = 1e300                     # not a DOF: finite is enough
    assert read_wrench(serialize_message(msg))[0] is None
    msg.wrench.force.x = -50.0                      # at the bound
    assert read_wrench(serialize_message(msg))[0] is None
    msg.wrench.force.z = 60.0                       # heave beyond 50 N ...
    assert read_wrench(serialize_message(msg), 'all')[0].reason == checks.OUT_OF_BOUNDS
    assert read_wrench(serialize_message(msg), 'surge')[0] is None   # ... not a DOF here
    msg.wrench.force.z, msg.wrench.torque.z = 30.0, 9.0     # yaw beyond 8 N m
    assert read_wrench(serialize_message(msg), 'surge')[0] is None
    assert read_wrench(serialize_message(msg), 'yaw_heave')[0].detail.startswith('|torque.z|')


def trajectory(times: Any = (0.0, 1.0, 2.0), *, frame: str = W, names: Any = (B,),
               positions: Any = None, rotation: Any = None, velocity: Any = None) -> bytes:
    k = len(times)
    pos = np.zeros((k, 3)) if positions is None else np.asarray(positions, float)
    rot = np.tile([0.0, 0.0, 0.0, 1.0], (k, 1)) if rotation is None else np.asarray(rotation)
    vel = np.zeros((k, 3)) if velocity is None else np.asarray(velocity, float)
    zeros = np.zeros((k, 3))
    tfs = np.array([round(t * 1e9) for t in times], dtype=np.int64)
    return encode_multidof_trajectory(0, frame, list(names), pos, rot, vel, zeros, zeros,
                                      zeros, tfs)


def check(data: bytes) -> checks.Rejection | None:
    return checks.check_trajectory(decode_multidof_trajectory(data), world_frame=W)


def test_good_trajectories_pass() -> None:
    assert check(trajectory()) is None
    assert check(trajectory([0.0])) is None                 # a setpoint
    knots = Knots(np.array([0.0, 0.5]), np.ones((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    assert check(trajectory_cdr(knots, ALL, frame_id=W)) is None


@pytest.mark.parametrize('data,reason', [
    (trajectory([]), checks.EMPTY),
    (trajectory([0.0, 1.0, 1.0]), checks.TIME_ORDER),
    (trajectory([0.0, 2.0, 1.0]), checks.TIME_ORDER),
    (trajectory([-1.0, 0.0]), checks.TIME_ORDER),
    (trajectory(frame=''), checks.FRAME_ID),
    (trajectory(frame='map'), checks.FRAME_ID),
    (trajectory(names=()), checks.ARRAY_LENGTH),
    (trajectory(names=('a', 'b')), checks.ARRAY_LENGTH),
    (trajectory(positions=[[0, 0, 0], [math.nan, 0, 0], [0, 0, 0]]), checks.NON_FINITE),
    (trajectory(velocity=[[0, 0, 0], [0, math.inf, 0], [0, 0, 0]]), checks.NON_FINITE),
    (trajectory(positions=[[0, 0, 0], [0, 0, 1e5], [0, 0, 0]]), checks.OUT_OF_BOUNDS),
    (trajectory(velocity=[[0, 0, 0], [0, 0, 0], [99, 0, 0]]), checks.OUT_OF_BOUNDS),
    (trajectory(rotation=[[0, 0, 0, 1], [0, 0, 0, 0.5], [0, 0, 0, 1]]), checks.QUATERNION),
])
def test_bad_trajectory_is_rejected_for_its_reason(data: bytes, reason: str) -> None:
    rejection = check(data)
    assert rejection is not None and rejection.reason == reason, rejection


def _point_counts(transforms: int, velocities: int) -> bytes:
    """A one-point trajectory with the given numbers of transforms and velocities (CDR).

    (rclpy's serializer needs no ``rclpy.init``.)"""
    from geometry_msgs.msg import Transform, Twist
    from rclpy.serialization import serialize_message
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = W
    msg.joint_names = [B]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform() for _ in range(transforms)]
    for transform in point.transforms:
        transform.rotation.w = 1.0
    point.velocities = [Twist() for _ in range(velocities)]
    msg.points = [point]
    return serialize_message(msg)


@pytest.mark.parametrize('transforms,velocities,ok', [(1, 0, True), (1, 1, True),
                                                      (0, 0, False), (2, 1, False),
                                                      (1, 2, False)])
def test_arrays_of_the_wrong_length(transforms: int, velocities: int, ok: bool) -> None:
    rejection = check(_point_counts(transforms, velocities))
    assert (rejection is None) == ok, rejection
    if not ok:
        assert rejection.reason == checks.ARRAY_LENGTH


def test_warn_throttle_is_per_topic_and_reason() -> None:
    throttle = checks.WarnThrottle(period=5.0)
    assert throttle.due('odom', 'non_finite', 0.0)
    assert not throttle.due('odom', 'non_finite', 4.9)
    assert throttle.due('odom', 'frame_id', 4.9)          # another reason is not masked
    assert throttle.due('reference', 'non_finite', 4.9)
    assert throttle.due('odom', 'non_finite', 5.0)


def test_node_status_levels_rates_and_counters() -> None:
    status = NodeStatus('/ns/controller', now=0.0)
    status.count('odom', 100)
    first = status.build(now=1.0)
    values = {kv.key: kv.value for kv in first.values}
    assert first.level == DiagnosticStatus.OK and values['rate.odom'] == '100.000'
    status.reject('odom', checks.Rejection(checks.NON_FINITE, 'x'))
    status.reject('odom', checks.Rejection(checks.NON_FINITE, 'x'))
    status.count('odom', 50)
    second = status.build(now=2.0)
    values = {kv.key: kv.value for kv in second.values}
    assert second.level == DiagnosticStatus.WARN and '2 message(s) rejected' in second.message
    assert values['rejected.odom.non_finite'] == '2' and values['rate.odom'] == '50.000'
    assert status.build(now=3.0).level == DiagnosticStatus.OK   # no new rejection
    assert status.set_flag('odom_stale', True, level=DiagnosticStatus.ERROR, message='stale')
    assert not status.set_flag('odom_stale', True, level=DiagnosticStatus.ERROR,
                               message='stale')
    third = status.build(now=4.0)
    assert third.level == DiagnosticStatus.ERROR and third.message == 'stale'
    assert {kv.key: kv.value for kv in third.values}['odom_stale'] == 'true'
    status.set_flag('odom_stale', False)
    assert status.build(now=5.0).level == DiagnosticStatus.OK


def test_validation_module_has_no_ros_client_library() -> None:
    import ast
    from pathlib import Path
    source = Path(checks.__file__).read_text()
    imported = {alias.name.split('.')[0] for node in ast.walk(ast.parse(source))
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split('.')[0] for node in ast.walk(ast.parse(source))
                 if isinstance(node, ast.ImportFrom) and node.module}
    assert 'rclpy' not in imported


@pytest.mark.parametrize('count, effort, reason, words', [
    (7, [1.0] * 7, checks.ARRAY_LENGTH, 'name has 7 entries, expected 8'),
    (8, [float('nan')] + [1.0] * 7, checks.NON_FINITE, 'effort = nan'),
    (8, [2000.0] + [1.0] * 7, checks.OUT_OF_BOUNDS, 'max_setpoint'),
])
def test_a_thrusters_setpoint_is_refused_for_its_reason(count: int, effort: list[float],
                                                        reason: str, words: str) -> None:
    """The vehicle plant's setpoint (sensor_msgs/JointState of its eight thrusters): the
    reader's code worded with the reason the plant counts."""
    msg = JointState(name=[f'thruster{k}' for k in range(1, count + 1)], effort=effort)
    data = serialize_message(msg)
    position, f, scratch = np.zeros(8), np.zeros(8), np.zeros(1)
    code, _ = compiled.read_joint_state(data, 8, 1000.0, position, f, scratch)
    assert code != compiled.OK
    rejection = checks.joint_state_rejection(code, data, float(scratch[0]), count=8,
                                             bound=1000.0)
    assert rejection.reason == reason and words in rejection.detail, rejection

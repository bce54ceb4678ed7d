"""Message validation (rov_control.ros.validation) and the /diagnostics bookkeeping, pure.

No ``rclpy.init``: messages are built from the message packages, trajectories encoded to CDR and
decoded as the controller does. Each bad case names the reason it must be rejected for.
"""

from __future__ import annotations

import math
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest

from rov_control.codec.trajectory import (decode_multidof_trajectory, encode_multidof_trajectory,
                                          trajectory_cdr)
from rov_control.ros import conversions as conv
from rov_control.ros import validation as val
from rov_control.ros.diagnostics import NodeStatus
from rov_control.core.reference import Knots

ALL = conv.dof_slots(['surge', 'sway', 'heave', 'yaw'])
W, B = 'odom_ned', 'base_link_fsd'


def odom(ns: int = 10_000_000) -> Any:
    msg = conv.odometry_message(W, B)
    conv.write_odometry(msg, ns, ALL, np.array([1.0, -2.0, 3.0, 0.5]),
                        np.array([0.1, 0.2, -0.3, 0.05]))
    return msg


def wrench(ns: int = 10_000_000) -> Any:
    msg = conv.wrench_message(B)
    conv.write_wrench(msg, ns, ALL, np.array([10.0, -20.0, 30.0, 4.0]))
    return msg


def _set(path: str, value: Any) -> Callable[[Any], None]:
    def apply(msg: Any) -> None:
        *parents, leaf = path.split('.')
        for part in parents:
            msg = getattr(msg, part)
        setattr(msg, leaf, value)
    return apply


def test_good_messages_pass() -> None:
    assert val.check_odometry(odom(), world_frame=W, body_frame=B) is None
    assert val.check_wrench(wrench(), body_frame=B) is None
    assert val.check_odometry(odom(5), world_frame=W, body_frame=B, last_ns=5) is None  # resend


@pytest.mark.parametrize('change,reason', [
    (_set('pose.pose.position.x', math.nan), val.NON_FINITE),
    (_set('pose.pose.position.z', -math.inf), val.NON_FINITE),
    (_set('twist.twist.angular.z', math.inf), val.NON_FINITE),
    (_set('twist.twist.angular.x', math.nan), val.NON_FINITE),   # not a DOF, still checked
    (_set('pose.pose.orientation.w', math.nan), val.NON_FINITE),
    (_set('pose.pose.position.y', 2e4), val.OUT_OF_BOUNDS),
    (_set('twist.twist.linear.x', -51.0), val.OUT_OF_BOUNDS),
    (_set('pose.pose.orientation.w', 0.0), val.QUATERNION),
    (_set('pose.pose.orientation.x', 0.5), val.QUATERNION),
    (_set('header.frame_id', ''), val.FRAME_ID),
    (_set('header.frame_id', 'map'), val.FRAME_ID),
    (_set('child_frame_id', ''), val.FRAME_ID),
])
def test_bad_odometry_is_rejected_for_its_reason(change: Callable[[Any], None],
                                                 reason: str) -> None:
    msg = odom()
    change(msg)
    rejection = val.check_odometry(msg, world_frame=W, body_frame=B)
    assert rejection is not None and rejection.reason == reason, rejection
    assert '\n' not in str(rejection)


def test_odometry_stamps_out_of_order_or_far_from_the_clock() -> None:
    msg = odom(ns=1_000_000_000)
    assert val.check_odometry(msg, world_frame=W, body_frame=B,
                              last_ns=1_000_000_001).reason == val.STAMP_ORDER
    limits = val.Limits(max_clock_skew=2.0)
    far = val.check_odometry(msg, world_frame=W, body_frame=B, limits=limits,
                             now_ns=4_000_000_000)
    assert far.reason == val.STAMP_SKEW and '-3.000 s' in far.detail
    assert val.check_odometry(msg, world_frame=W, body_frame=B, limits=limits,
                              now_ns=2_500_000_000) is None
    # skew off (default): simulated stamps are fine whatever the wall clock says
    assert val.check_odometry(msg, world_frame=W, body_frame=B, now_ns=10 ** 18) is None


@pytest.mark.parametrize('change,reason', [
    (_set('wrench.force.x', math.nan), val.NON_FINITE),
    (_set('wrench.torque.z', math.inf), val.NON_FINITE),
    (_set('wrench.torque.x', -math.inf), val.NON_FINITE),
    (_set('wrench.force.y', 2e5), val.OUT_OF_BOUNDS),
    (_set('header.frame_id', ''), val.FRAME_ID),
    (_set('header.frame_id', 'odom_ned'), val.FRAME_ID),
])
def test_bad_wrench_is_rejected_for_its_reason(change: Callable[[Any], None],
                                               reason: str) -> None:
    msg = wrench()
    change(msg)
    assert val.check_wrench(msg, body_frame=B).reason == reason


def test_wrench_limits_per_dof_and_stamps() -> None:
    msg = wrench(ns=2_000_000_000)
    assert val.check_wrench(msg, body_frame=B, max_thrust=[100.0, 100.0, 25.0, 100.0]
                            ).reason == val.OUT_OF_BOUNDS              # |force.z| = 30 > 25
    surge = conv.dof_slots(['surge'])
    assert val.check_wrench(msg, body_frame=B, max_thrust=[11.0], slots=surge) is None
    assert val.check_wrench(msg, body_frame=B, last_ns=3_000_000_000).reason == val.STAMP_ORDER
    assert val.check_wrench(msg, body_frame=B, now_ns=3_500_000_000,
                            max_skew=1.0).reason == val.STAMP_SKEW
    assert val.check_wrench(msg, body_frame=B, now_ns=2_500_000_000, max_skew=1.0) is None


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


def check(data: bytes) -> val.Rejection | None:
    return val.check_trajectory(decode_multidof_trajectory(data), world_frame=W)


def test_good_trajectories_pass() -> None:
    assert check(trajectory()) is None
    assert check(trajectory([0.0])) is None                 # a setpoint
    knots = Knots(np.array([0.0, 0.5]), np.ones((2, 4)), np.zeros((2, 4)), np.zeros((2, 4)))
    assert check(trajectory_cdr(knots, ALL, frame_id=W)) is None


@pytest.mark.parametrize('data,reason', [
    (trajectory([]), val.EMPTY),
    (trajectory([0.0, 1.0, 1.0]), val.TIME_ORDER),
    (trajectory([0.0, 2.0, 1.0]), val.TIME_ORDER),
    (trajectory([-1.0, 0.0]), val.TIME_ORDER),
    (trajectory(frame=''), val.FRAME_ID),
    (trajectory(frame='map'), val.FRAME_ID),
    (trajectory(names=()), val.ARRAY_LENGTH),
    (trajectory(names=('a', 'b')), val.ARRAY_LENGTH),
    (trajectory(positions=[[0, 0, 0], [math.nan, 0, 0], [0, 0, 0]]), val.NON_FINITE),
    (trajectory(velocity=[[0, 0, 0], [0, math.inf, 0], [0, 0, 0]]), val.NON_FINITE),
    (trajectory(positions=[[0, 0, 0], [0, 0, 1e5], [0, 0, 0]]), val.OUT_OF_BOUNDS),
    (trajectory(velocity=[[0, 0, 0], [0, 0, 0], [99, 0, 0]]), val.OUT_OF_BOUNDS),
    (trajectory(rotation=[[0, 0, 0, 1], [0, 0, 0, 0.5], [0, 0, 0, 1]]), val.QUATERNION),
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
        assert rejection.reason == val.ARRAY_LENGTH


def test_warn_throttle_is_per_topic_and_reason() -> None:
    throttle = val.WarnThrottle(period=5.0)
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
    status.reject('odom', val.Rejection(val.NON_FINITE, 'x'))
    status.reject('odom', val.Rejection(val.NON_FINITE, 'x'))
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
    source = Path(val.__file__).read_text()
    imported = {alias.name.split('.')[0] for node in ast.walk(ast.parse(source))
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split('.')[0] for node in ast.walk(ast.parse(source))
                 if isinstance(node, ast.ImportFrom) and node.module}
    assert 'rclpy' not in imported

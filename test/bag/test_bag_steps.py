"""Counting the steps of a lockstep bag written by another tool (rosbags, as `ros2 bag record`
would write it): retransmitted duplicates count once, a missing step is found and named."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_typestore, Stores

from rov_control.bag.steps import missing_steps, steps_per_topic

STORE = get_typestore(Stores.ROS2_JAZZY)
PERIOD_NS = 10_000_000


def _odometry(k: int) -> object:
    t = STORE.types
    point = t['geometry_msgs/msg/Point'](x=0.0, y=0.0, z=0.0)
    quat = t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0)
    pose = t['geometry_msgs/msg/PoseWithCovariance'](
        pose=t['geometry_msgs/msg/Pose'](position=point, orientation=quat),
        covariance=np.zeros(36))
    vec = t['geometry_msgs/msg/Vector3'](x=0.0, y=0.0, z=0.0)
    twist = t['geometry_msgs/msg/TwistWithCovariance'](
        twist=t['geometry_msgs/msg/Twist'](linear=vec, angular=vec), covariance=np.zeros(36))
    stamp = t['builtin_interfaces/msg/Time'](sec=k * PERIOD_NS // 10**9,
                                             nanosec=k * PERIOD_NS % 10**9)
    return t['nav_msgs/msg/Odometry'](header=t['std_msgs/msg/Header'](stamp=stamp, frame_id='w'),
                                      child_frame_id='b', pose=pose, twist=twist)


def _write(path: Path, odom_steps: list[int], estimate_count: int) -> None:
    t = STORE.types
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        odom = writer.add_connection('/rov1/odom', 'nav_msgs/msg/Odometry', typestore=STORE)
        est = writer.add_connection('/rov1/controller/estimates', 'std_msgs/msg/Float64MultiArray',
                                    typestore=STORE)
        for k in odom_steps:
            writer.write(odom, k * PERIOD_NS + 1,
                         STORE.serialize_cdr(_odometry(k), 'nav_msgs/msg/Odometry'))
        for k in range(estimate_count):
            msg = t['std_msgs/msg/Float64MultiArray'](
                layout=t['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                data=np.zeros(4, dtype=np.float64))
            writer.write(est, k * PERIOD_NS + 2,
                         STORE.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))


def test_duplicates_count_once(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    _write(bag, [0, 0, 0, 1, 2, 3, 4], 5)           # step 0 retransmitted twice
    counts = steps_per_topic(bag, ['/rov1/odom', '/rov1/controller/estimates', '/rov1/absent'])
    assert counts == {'/rov1/odom': 5, '/rov1/controller/estimates': 5, '/rov1/absent': 0}
    assert missing_steps(counts, {'/rov1/odom': 5, '/rov1/controller/estimates': 5}) == {}


def test_a_missing_step_is_found(tmp_path: Path) -> None:
    bag = tmp_path / 'bag'
    _write(bag, [0, 1, 1, 3, 4], 4)                 # step 2 lost, a duplicate in its place
    counts = steps_per_topic(bag, ['/rov1/odom', '/rov1/controller/estimates'])
    assert missing_steps(counts, {'/rov1/odom': 5, '/rov1/controller/estimates': 5}) == {
        '/rov1/odom': 1, '/rov1/controller/estimates': 1}

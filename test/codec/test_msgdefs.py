"""Schema text and type hashes of the message definitions (:mod:`rov_control.codec.msgdefs`)."""

from __future__ import annotations

from typing import Any

import pytest

from rov_control.codec.errors import MsgdefError
from rov_control.codec.msgdefs import msgdef, register_msg, type_hash

SEPARATOR = '=' * 80


def test_schema_text_has_rosbag2_layout() -> None:
    text = msgdef('nav_msgs/msg/Odometry')
    blocks = text.split(f'\n{SEPARATOR}\n')
    assert blocks[0].splitlines() == [
        'std_msgs/Header header', 'string child_frame_id',
        'geometry_msgs/PoseWithCovariance pose', 'geometry_msgs/TwistWithCovariance twist']
    deps = [b.splitlines()[0] for b in blocks[1:]]
    assert all(d.startswith('MSG: ') for d in deps)
    assert {'MSG: std_msgs/Header', 'MSG: builtin_interfaces/Time', 'MSG: geometry_msgs/Pose',
            'MSG: geometry_msgs/Vector3'} <= set(deps)
    assert len(deps) == len(set(deps))
    assert msgdef('nav_msgs/Odometry') == text
    assert msgdef('nav_msgs/msg/Odometry') is msgdef('nav_msgs/msg/Odometry')  # cached


def test_schema_text_parses_in_rosbags(store: Any) -> None:
    from rosbags.typesys import get_types_from_msg

    for msgtype in ('sensor_msgs/msg/JointState', 'trajectory_msgs/msg/MultiDOFJointTrajectory',
                    'std_msgs/msg/Float64MultiArray'):
        types = get_types_from_msg(msgdef(msgtype).split(f'\n{SEPARATOR}\n')[0], msgtype)
        assert types[msgtype][1] == store.fielddefs[msgtype][1]


def test_type_hash_is_rihs01() -> None:
    digest = type_hash('rosgraph_msgs/msg/Clock')
    assert digest.startswith('RIHS01_') and len(digest) == 7 + 64


def test_unknown_type_is_named() -> None:
    with pytest.raises(MsgdefError, match='nope_msgs/msg/Missing'):
        msgdef('nope_msgs/msg/Missing')
    with pytest.raises(MsgdefError, match='not a ROS 2 message type'):
        msgdef('no slash')


def test_registered_type_gets_a_schema() -> None:
    register_msg('rov_test_msgs/msg/Sample', 'geometry_msgs/Point p\nstring label\n')
    text = msgdef('rov_test_msgs/msg/Sample')
    assert text.startswith('geometry_msgs/Point p\nstring label')
    assert f'{SEPARATOR}\nMSG: geometry_msgs/Point\n' in text

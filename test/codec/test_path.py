"""nav_msgs/Path CDR (rov_control.codec.path) read back by rosbags, an independent reader, and
byte for byte what rosbags' own serializer writes; and the vehicle path's sampling."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.typesys import get_typestore, Stores

from rov_control.codec.path import encode_path, PATH_TYPE
from rov_control.core.frames import quaternion_to_yaw
from rov_control.ros.vehicle_path import VehiclePath

STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.mark.parametrize('frame_id', ['odom_ned', '', 'w', 'abcdefg'])
@pytest.mark.parametrize('n', [0, 1, 2, 5])
def test_path_decodes_and_equals_the_reference_serializer(frame_id: str, n: int) -> None:
    rng = np.random.default_rng(n)
    stamps = np.arange(n) * 500_000_000 + 3 * 10**9 + 7
    positions, quaternions = rng.normal(size=(n, 3)), rng.normal(size=(n, 4))
    data = encode_path(frame_id, 12 * 10**9 + 5, stamps, positions, quaternions)
    msg = STORE.deserialize_cdr(data, PATH_TYPE)
    assert msg.header.frame_id == frame_id and len(msg.poses) == n
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 5)
    for k, pose in enumerate(msg.poses):
        assert pose.header.frame_id == frame_id
        assert pose.header.stamp.sec * 10**9 + pose.header.stamp.nanosec == stamps[k]
        p, q = pose.pose.position, pose.pose.orientation
        assert [p.x, p.y, p.z] == positions[k].tolist()
        assert [q.x, q.y, q.z, q.w] == quaternions[k].tolist()
    assert STORE.serialize_cdr(msg, PATH_TYPE) == data


def test_the_vehicle_path_keeps_one_pose_per_spacing_and_the_newest() -> None:
    path = VehiclePath(['surge', 'sway', 'heave', 'yaw'], 'odom_ned', 500_000_000, 4)
    assert path.take() is None
    for k in range(100):                        # 1 s of 100 Hz odometry
        path.add(k * 10_000_000, np.array([k, -k, 0.5, 0.01 * k]))
    msg = STORE.deserialize_cdr(path.take(), PATH_TYPE)
    assert [p.pose.position.x for p in msg.poses] == [0.0, 50.0]
    assert path.take() is None                   # nothing new: nothing to publish
    for k in range(100, 400):
        path.add(k * 10_000_000, np.array([k, -k, 0.5, 0.01 * k]))
    msg = STORE.deserialize_cdr(path.take(), PATH_TYPE)
    assert [p.pose.position.x for p in msg.poses] == [200.0, 250.0, 300.0, 350.0]  # newest 4
    q = msg.poses[-1].pose.orientation
    assert quaternion_to_yaw(np.array([q.x, q.y, q.z, q.w])) == pytest.approx(3.5 - 2 * np.pi)
    path.add(0, np.zeros(4))                     # time restarted (a new run): a new path
    assert len(STORE.deserialize_cdr(path.take(), PATH_TYPE).poses) == 1

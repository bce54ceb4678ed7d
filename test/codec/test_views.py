"""The in-place single-message codecs (:mod:`rov_control.codec.views`) against rclpy: the bytes
of each encoder are the message :mod:`rov_control.ros.conversions` builds, serialized (with the
zero padding of a canonical serializer: rclpy leaves padding bytes uninitialised)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rov_control.codec import views

rclpy_serialization = pytest.importorskip('rclpy.serialization')
conv = pytest.importorskip('rov_control.ros.conversions')

DOFS = ['surge', 'sway', 'heave', 'yaw']


def _canonical(store: Any, msg: object, msgtype: str) -> bytes:
    """rclpy's serialization of ``msg``, re-serialized by rosbags (padding zero)."""
    raw = bytes(rclpy_serialization.serialize_message(msg))
    return bytes(store.serialize_cdr(store.deserialize_cdr(raw, msgtype), msgtype))


@pytest.mark.parametrize('frames', [('odom_ned', 'base_link_fsd'), ('', ''), ('a', 'bcd')])
@pytest.mark.parametrize('names', [DOFS, ['yaw'], ['surge', 'yaw'], ['heave', 'sway']])
def test_encoders_match_the_messages_of_conversions(
        store: Any, frames: tuple[str, str], names: list[str]) -> None:
    rng = np.random.default_rng(3)
    slots = conv.dof_slots(names)
    d = len(names)
    world, body = frames
    odom, odom_cdr = conv.odometry_message(world, body), views.OdometryCdr(world, body)
    wrench, wrench_cdr = conv.wrench_message(body), views.WrenchCdr(body)
    error, error_cdr = conv.error_message(names), views.ErrorCdr(names)
    estimates, estimates_cdr = conv.estimates_message(d), views.EstimatesCdr(d)
    for _ in range(5):
        ns = int(rng.integers(0, 10**12))
        x, v, tau, dx, dv = rng.normal(size=(5, d))
        psi = rng.normal(size=(d, 4))
        conv.write_odometry(odom, ns, slots, x, v)
        assert odom_cdr.encode(ns, slots, x, v) == _canonical(store, odom,
                                                              'nav_msgs/msg/Odometry')
        conv.write_wrench(wrench, ns, slots, tau)
        assert wrench_cdr.encode(ns, slots, tau) == _canonical(
            store, wrench, 'geometry_msgs/msg/WrenchStamped')
        conv.write_error(error, ns, dx, dv, tau)
        assert error_cdr.encode(ns, dx, dv, tau) == _canonical(store, error,
                                                               'sensor_msgs/msg/JointState')
        conv.write_estimates(estimates, psi)
        assert estimates_cdr.encode(psi) == _canonical(store, estimates,
                                                       'std_msgs/msg/Float64MultiArray')
        view = views.OdometryView().decode(odom_cdr.encode(ns, slots, x, v))
        x_back, v_back = np.zeros(d), np.zeros(d)
        conv.read_odometry(view, slots, x_back, v_back)
        x_ref, v_ref = np.zeros(d), np.zeros(d)
        conv.read_odometry(odom, slots, x_ref, v_ref)
        np.testing.assert_array_equal(x_back, x_ref)
        np.testing.assert_array_equal(v_back, v_ref)
        assert view.header.frame_id == world and view.child_frame_id == body
        wview = views.WrenchView().decode(wrench_cdr.encode(ns, slots, tau))
        tau_back = np.zeros(d)
        conv.read_wrench(wview, slots, tau_back)
        np.testing.assert_array_equal(tau_back, tau)


def test_clock_encoder_matches_rclpy(store: Any) -> None:
    from rosgraph_msgs.msg import Clock

    msg = Clock()
    conv.set_stamp(msg.clock, 1_234_567_890_123)
    assert views.ClockCdr().encode(1_234_567_890_123) == _canonical(
        store, msg, 'rosgraph_msgs/msg/Clock')

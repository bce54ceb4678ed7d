"""The thrusters' messages and the coupled vehicle's six-component wrench in the one codec
(:func:`rov_control.codec.compiled.write_joint_state`, :func:`~rov_control.codec.compiled.
read_joint_state`, :class:`rov_control.codec.views.JointStateCdr`, the wrench of
:class:`~rov_control.codec.views.ControllerOutputs` on six DOFs) against rclpy's and rosbags'
serializers. (rclpy pads a JointState with an empty sequence past its end, which rosbags'
reader refuses, so the thrusters' messages are compared with rosbags' serialization and read
back by rclpy.)"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from rov_control.codec import compiled, views

rclpy_serialization = pytest.importorskip('rclpy.serialization')
geometry_msgs = pytest.importorskip('geometry_msgs.msg')
sensor_msgs = pytest.importorskip('sensor_msgs.msg')

THRUSTERS = [f'thruster{i}' for i in range(1, 9)]
SIX = ['surge', 'sway', 'heave', 'roll', 'pitch', 'yaw']


def _canonical(store: Any, msg: object, msgtype: str) -> bytes:
    raw = bytes(rclpy_serialization.serialize_message(msg))
    return bytes(store.serialize_cdr(store.deserialize_cdr(raw, msgtype), msgtype))


def _joint_state(ns: int, frame: str, names: list[str], position: list[float],
                 effort: list[float]) -> Any:
    msg = sensor_msgs.JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id = frame
    msg.name, msg.position, msg.effort = names, position, effort
    return msg


def _rosbags_joint_state(store: Any, ns: int, frame: str, names: list[str],
                         position: np.ndarray, effort: np.ndarray) -> bytes:
    """rosbags' own serialization of the JointState, built as a rosbags message."""
    types = store.types
    stamp = types['builtin_interfaces/msg/Time'](sec=ns // 10**9, nanosec=ns % 10**9)
    header = types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame)
    msg = types['sensor_msgs/msg/JointState'](header=header, name=names, position=position,
                                              velocity=np.zeros(0), effort=effort)
    return bytes(store.serialize_cdr(msg, 'sensor_msgs/msg/JointState'))


@pytest.mark.parametrize('names', [THRUSTERS, ['t'], THRUSTERS[:6]])
@pytest.mark.parametrize('with_pwm', [True, False])
def test_the_thruster_messages_are_those_rosbags_serializes_and_rclpy_reads(
        store: Any, names: list[str], with_pwm: bool) -> None:
    rng = np.random.default_rng(7)
    message = views.JointStateCdr('base_link_fsd', names, position=with_pwm)
    for _ in range(4):
        ns = int(rng.integers(0, 10**12))
        pwm = rng.uniform(1100, 1900, len(names))
        f = rng.uniform(-40, 51, len(names))
        data = message.encode(ns, position=pwm if with_pwm else None, effort=f)
        assert data == _rosbags_joint_state(store, ns, 'base_link_fsd', names,
                                            pwm if with_pwm else np.zeros(0), f)
        back = rclpy_serialization.deserialize_message(data, sensor_msgs.JointState)
        assert list(back.name) == names and list(back.effort) == f.tolist()
        assert list(back.position) == (pwm.tolist() if with_pwm else [])
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == divmod(ns, 10**9)


def test_a_sequence_the_message_has_must_be_given() -> None:
    with pytest.raises(ValueError, match='position'):
        views.JointStateCdr('b', THRUSTERS, position=True).encode(0, effort=np.zeros(8))


def test_the_setpoint_reader_reads_rclpy_and_refuses_what_does_not_fit() -> None:
    pwm, f = np.linspace(1200, 1800, 8), np.linspace(-30, 40, 8)
    position, effort, scratch = np.zeros(8), np.zeros(8), np.zeros(1)
    good = rclpy_serialization.serialize_message(
        _joint_state(3_000_000_001, 'b', THRUSTERS, pwm.tolist(), f.tolist()))
    assert compiled.read_joint_state(good, 8, 60.0, position, effort, scratch) == (
        compiled.OK, 3_000_000_001)
    np.testing.assert_array_equal(position, pwm)
    np.testing.assert_array_equal(effort, f)
    no_pwm = rclpy_serialization.serialize_message(_joint_state(5, 'b', THRUSTERS, [],
                                                                f.tolist()))
    assert compiled.read_joint_state(no_pwm, 8, 60.0, position, effort, scratch)[0] == (
        compiled.OK)
    assert np.all(np.isnan(position))
    cases = {
        'seven names': (_joint_state(5, 'b', THRUSTERS[:7], [], f[:7].tolist()),
                        compiled.Fault.DECODE, 'name'),
        'no effort': (_joint_state(5, 'b', THRUSTERS, pwm.tolist(), []),
                      compiled.Fault.DECODE, 'effort'),
        'beyond the bound': (_joint_state(5, 'b', THRUSTERS, [], (f * 2).tolist()),
                             compiled.Fault.THRUST_BOUND, 'effort'),
        'a NaN PWM': (_joint_state(5, 'b', THRUSTERS, [float('nan')] + pwm[1:].tolist(),
                                   f.tolist()), compiled.Fault.NON_FINITE, 'position'),
    }
    for case, (msg, kind, field) in cases.items():
        code, _ = compiled.read_joint_state(rclpy_serialization.serialize_message(msg), 8,
                                            60.0, position, effort, scratch)
        found, number = compiled.fault(code)
        assert (found, compiled.JOINT_STATE_FIELDS[number]) == (kind, field), case
    assert compiled.fault(compiled.read_joint_state(good[:-9], 8, 60.0, position, effort,
                                                    scratch)[0])[0] == compiled.Fault.DECODE


def test_the_coupled_vehicles_cmd_wrench_carries_all_six_components(store: Any) -> None:
    """Six DOFs in the order of the wrench: the controller's outputs write force x, y, z and
    torque x, y, z, and the wrench reader gives all six back."""
    columns = np.arange(6, dtype=np.int64)
    outputs = views.ControllerOutputs('base_link_fsd', SIX, columns, columns=columns)
    tau = np.array([1.0, -2.0, 3.0, -0.4, 0.5, -0.6])
    cmd, _, _ = outputs.encode(7, tau, np.zeros(6), np.zeros(6), np.zeros((6, 4)))
    msg = geometry_msgs.WrenchStamped()
    msg.header.stamp.nanosec, msg.header.frame_id = 7, 'base_link_fsd'
    (msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z, msg.wrench.torque.x,
     msg.wrench.torque.y, msg.wrench.torque.z) = tau.tolist()
    assert cmd == _canonical(store, msg, 'geometry_msgs/msg/WrenchStamped')
    back = np.zeros(6)
    code, ns = compiled.read_wrench(cmd, compiled.frame_bytes('base_link_fsd'),
                                    np.full(6, 100.0), columns, back, np.zeros(1))
    assert (code, ns) == (compiled.OK, 7)
    np.testing.assert_array_equal(back, tau)


def _vehicle_odometry(ns: int, p: np.ndarray, q: np.ndarray, nu: np.ndarray) -> Any:
    nav_msgs = pytest.importorskip('nav_msgs.msg')
    msg = nav_msgs.Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
    msg.header.frame_id, msg.child_frame_id = 'odom_ned', 'base_link_fsd'
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = p.tolist()
    pose.orientation.w, pose.orientation.x, pose.orientation.y, pose.orientation.z = q.tolist()
    twist.linear.x, twist.linear.y, twist.linear.z = nu[:3].tolist()
    twist.angular.x, twist.angular.y, twist.angular.z = nu[3:].tolist()
    return msg


def test_the_vehicles_odometry_is_what_rclpy_serializes_and_reads_back(store: Any) -> None:
    """The whole pose (p, the quaternion of a rolled, pitched and turned vehicle) and the six
    velocities: written from the state s = [p, q, nu, f] as rclpy serializes the message, and
    read back by the vehicle's reader; a non-unit quaternion is refused."""
    rng = np.random.default_rng(3)
    message = views.OdometryCdr('odom_ned', 'base_link_fsd')
    world, body = compiled.frame_bytes('odom_ned'), compiled.frame_bytes('base_link_fsd')
    pose, nu_back, scratch = np.zeros(7), np.zeros(6), np.zeros(1)
    for _ in range(4):
        ns = int(rng.integers(0, 10**12))
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        p, nu = rng.uniform(-5, 5, 3), rng.uniform(-1, 1, 6)
        s = np.concatenate([p, q, nu, rng.uniform(-40, 50, 8)])
        data = message.encode_vehicle(ns, s)
        assert data == _canonical(store, _vehicle_odometry(ns, p, q, nu),
                                  'nav_msgs/msg/Odometry')
        assert compiled.read_vehicle_odometry(data, world, body, 1e4, 50.0, 1e-6, pose,
                                              nu_back, scratch) == (compiled.OK, ns)
        np.testing.assert_array_equal(pose, s[:7])
        np.testing.assert_array_equal(nu_back, nu)
    bad = rclpy_serialization.serialize_message(_vehicle_odometry(
        5, np.zeros(3), np.array([0.9, 0.0, 0.0, 0.0]), np.zeros(6)))
    code, _ = compiled.read_vehicle_odometry(bad, world, body, 1e4, 50.0, 1e-6, pose, nu_back,
                                             scratch)
    assert compiled.fault(code)[0] == compiled.Fault.QUATERNION

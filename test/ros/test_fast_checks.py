"""The 1 kHz paths' checks decide as the reference checks do.

:class:`rov_control.ros.validation.OdometryCheck` and ``WrenchCheck`` must give the very
rejection (reason and detail) of :func:`check_odometry` and :func:`check_wrench`, and the compiled
readers of :mod:`rov_control.codec.compiled` must accept exactly the messages those accept
(stamps aside, which the nodes check after them), reading the same numbers. The messages are
serialized by rclpy; each bad case changes one field.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from rov_control.codec import compiled, views
from rov_control.ros import conversions as conv
from rov_control.ros import validation as val
from test_message_validation import _set

W, B = 'odom_ned', 'base_link_fsd'
SLOTS = {'all': conv.dof_slots(['surge', 'sway', 'heave', 'yaw']),
         'surge': conv.dof_slots(['surge']), 'yaw_heave': conv.dof_slots(['yaw', 'heave'])}
LIMITS = val.Limits(max_position=100.0, max_velocity=5.0, max_clock_skew=1.0)


def _odom() -> Any:
    msg = conv.odometry_message(W, B)
    conv.write_odometry(msg, 7_000_000_123, SLOTS['all'], np.array([1.0, -2.0, 3.0, 2.5]),
                        np.array([0.1, 0.2, -0.3, 0.05]))
    return msg


ODOMETRY_CHANGES = [
    ('good', lambda msg: None),
    ('nan x', _set('pose.pose.position.x', math.nan)),
    ('inf z', _set('pose.pose.position.z', -math.inf)),
    ('x at the bound', _set('pose.pose.position.x', 100.0)),
    ('y beyond', _set('pose.pose.position.y', -100.0000001)),
    ('inf yaw rate', _set('twist.twist.angular.z', math.inf)),
    ('nan roll rate', _set('twist.twist.angular.x', math.nan)),
    ('surge at the bound', _set('twist.twist.linear.x', -5.0)),
    ('sway beyond', _set('twist.twist.linear.y', 5.001)),
    ('nan w', _set('pose.pose.orientation.w', math.nan)),
    ('not unit', _set('pose.pose.orientation.w', 0.0)),
    ('inf qx', _set('pose.pose.orientation.x', math.inf)),
    ('empty frame', _set('header.frame_id', '')),
    ('other frame', _set('header.frame_id', 'odom_neu')),
    ('longer frame', _set('header.frame_id', 'odom_ned2')),
    ('prefix frame', _set('header.frame_id', 'odom')),
    ('empty child', _set('child_frame_id', '')),
    ('other child', _set('child_frame_id', 'base_link')),
    ('unicode child', _set('child_frame_id', 'base_link_fsd\u00e9')),
]
# (last accepted stamp, receiver clock) [ns] around the message's 7.000000123 s
STAMPS = [(None, None), (-1, None), (7_000_000_123, None), (7_000_000_124, None),
          (0, 8_000_000_123), (0, 8_000_000_124), (0, 5_000_000_000)]


@pytest.mark.parametrize('name,change', ODOMETRY_CHANGES, ids=[c[0] for c in ODOMETRY_CHANGES])
@pytest.mark.parametrize('slots', list(SLOTS), ids=list(SLOTS))
def test_odometry_fast_checks_decide_as_check_odometry(name: str, change: Callable[[Any], None],
                                                       slots: str) -> None:
    msg = _odom()
    change(msg)
    data = serialize_message(msg)
    view = views.OdometryView(SLOTS[slots]).decode(data)
    check = val.OdometryCheck(world_frame=W, body_frame=B, limits=LIMITS)
    for last_ns, now_ns in STAMPS:
        reference = val.check_odometry(msg, world_frame=W, body_frame=B, limits=LIMITS,
                                       last_ns=last_ns, now_ns=now_ns)
        assert check(view, last_ns, now_ns) == reference
    d = len(SLOTS[slots])
    x, v = np.full(d, 99.0), np.full(d, 99.0)
    ok, ns = compiled.read_odometry(
        data, compiled.frame_bytes(W), compiled.frame_bytes(B), LIMITS.max_position,
        LIMITS.max_velocity, LIMITS.quaternion_tolerance, SLOTS[slots], x, v, np.zeros(1))
    accepted = val.check_odometry(msg, world_frame=W, body_frame=B, limits=LIMITS) is None
    assert ok == accepted
    assert accepted == (name in ('good', 'x at the bound', 'surge at the bound'))
    if ok:
        assert ns == conv.stamp_to_ns(msg.header.stamp)
        x_ref, v_ref = np.zeros(d), np.zeros(d)
        conv.read_odometry(msg, SLOTS[slots], x_ref, v_ref)
        np.testing.assert_array_equal(x, x_ref)
        np.testing.assert_array_equal(v, v_ref)
        view.read(x, v)
        np.testing.assert_array_equal(x, x_ref)
        np.testing.assert_array_equal(v, v_ref)


def _wrench() -> Any:
    msg = conv.wrench_message(B)
    conv.write_wrench(msg, -3_000_000_001, SLOTS['all'], np.array([10.0, -20.0, 30.0, 4.0]))
    return msg


WRENCH_CHANGES = [
    ('good', lambda msg: None),
    ('nan surge', _set('wrench.force.x', math.nan)),
    ('inf yaw', _set('wrench.torque.z', math.inf)),
    ('inf roll, not a DOF', _set('wrench.torque.x', -math.inf)),
    ('big roll, not a DOF', _set('wrench.torque.y', 1e300)),
    ('surge at the bound', _set('wrench.force.x', -50.0)),
    ('surge beyond', _set('wrench.force.x', 50.5)),
    ('yaw beyond', _set('wrench.torque.z', -8.01)),
    ('empty frame', _set('header.frame_id', '')),
    ('other frame', _set('header.frame_id', 'odom_ned')),
]
MAX_THRUST = {'all': [50.0, 50.0, 50.0, 8.0], 'surge': [50.0], 'yaw_heave': [8.0, 50.0]}


@pytest.mark.parametrize('name,change', WRENCH_CHANGES, ids=[c[0] for c in WRENCH_CHANGES])
@pytest.mark.parametrize('slots', list(SLOTS), ids=list(SLOTS))
def test_wrench_fast_checks_decide_as_check_wrench(name: str, change: Callable[[Any], None],
                                                   slots: str) -> None:
    msg = _wrench()
    change(msg)
    data = serialize_message(msg)
    view = views.WrenchView(SLOTS[slots]).decode(data)
    args = {'body_frame': B, 'max_thrust': MAX_THRUST[slots], 'slots': SLOTS[slots]}
    check = val.WrenchCheck(**args, max_skew=1.0)
    for last_ns, now_ns in [(None, None), (-3_000_000_001, -2_000_000_001),
                            (-3_000_000_000, None), (0, -2_000_000_000)]:
        reference = val.check_wrench(msg, **args, max_skew=1.0, last_ns=last_ns, now_ns=now_ns)
        assert check(view, last_ns, now_ns) == reference
    d = len(SLOTS[slots])
    tau = np.full(d, 99.0)
    ok, ns = compiled.read_wrench(data, compiled.frame_bytes(B), np.array(check.bounds),
                                  np.array(view.columns), tau, np.zeros(1))
    assert ok == (val.check_wrench(msg, **args) is None)
    if ok:
        assert ns == -3_000_000_001
        expected = np.zeros(d)
        conv.read_wrench(msg, SLOTS[slots], expected)
        np.testing.assert_array_equal(tau, expected)
    # what a DOF the node does not control carries need only be finite
    assert ok == (name in ('good', 'surge at the bound', 'big roll, not a DOF')
                  or (name, slots) in {('yaw beyond', 'surge'), ('surge beyond', 'yaw_heave')})


def test_the_compiled_readers_refuse_every_truncation_without_raising() -> None:
    odom, wrench = serialize_message(_odom()), serialize_message(_wrench())
    x = v = tau = np.zeros(4)
    for n in range(len(odom)):
        ok, _ = compiled.read_odometry(odom[:n], compiled.frame_bytes(W),
                                       compiled.frame_bytes(B), 1e4, 50.0, 1e-3, SLOTS['all'],
                                       x, v, np.zeros(1))
        assert not ok, n
    for n in range(len(wrench)):
        ok, _ = compiled.read_wrench(wrench[:n], compiled.frame_bytes(B), np.full(6, 1e5),
                                     np.array([0, 1, 2, 5]), tau, np.zeros(1))
        assert not ok, n


@pytest.mark.parametrize('names', [['surge', 'sway', 'heave', 'yaw'], ['yaw'], ['heave', 'sway']])
def test_controller_outputs_are_the_three_encoders(names: list[str]) -> None:
    rng = np.random.default_rng(5)
    slots, d = conv.dof_slots(names), len(names)
    outputs = views.ControllerOutputs(B, names, slots)
    for ns in (0, -1, 1_234_567_890_123):
        tau, dx, dv = rng.normal(size=(3, d))
        psi = rng.normal(size=(d, 4))
        assert outputs.encode(ns, tau, dx, dv, psi) == (
            views.WrenchCdr(B).encode(ns, slots, tau),
            views.ErrorCdr(names).encode(ns, dx, dv, tau), views.EstimatesCdr(d).encode(psi))

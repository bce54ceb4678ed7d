"""Controller adapter in-process (private context, no other process): guards of the hot path."""

from __future__ import annotations

import math

import numpy as np
import rclpy
from rclpy.context import Context

from rov_control.ros import conversions as conv
from rov_control.ros.controller_node import ControllerNode

SURGE = conv.dof_slots(['surge'])


def _node(context: Context, **overrides: object) -> ControllerNode:
    params = {'dof_names': ['surge'], 'law': 'el', 'law_per_dof': [''], 'kp': [300.0],
              'kd': [600.0], 'epsilon': [0.1], 'model.mass': [266.3],
              'model.quadratic_drag': [1173.4], 'model.linear_drag': [0.0],
              'model.buoyancy': [-1.96], **overrides}
    from rclpy.parameter import Parameter
    return ControllerNode(context=context, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])


def test_non_finite_state_gives_zero_wrench_and_keeps_estimates(ros_session):
    context = Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        node = _node(context, law='ael', **{'gamma.mass': [10.0], 'gamma.quadratic_drag': [1.0],
                                            'gamma.linear_drag': [1.0], 'gamma.buoyancy': [1.0],
                                            'psi_hat0.mass': [100.0]})
        odom = conv.odometry_message('odom_ned', 'base_link_fsd')
        conv.write_odometry(odom, 10_000_000, SURGE, np.array([0.1]), np.array([0.0]))
        node._on_odom(odom)                      # first odometry: its pose is held
        assert node._cmd.wrench.force.x == node._error.effort[0]
        assert node._error.position[0] == 0.0    # station keeping at the first pose
        psi = node._loop.psi_hat.copy()
        conv.write_odometry(odom, 20_000_000, SURGE, np.array([math.nan]), np.array([0.0]))
        node._on_odom(odom)                      # rejected: answered with zero wrench
        assert node._zero_cmd.wrench.force.x == 0.0
        assert node._zero_cmd.header.stamp.nanosec == 20_000_000
        np.testing.assert_array_equal(node._loop.psi_hat, psi)
        conv.write_odometry(odom, 30_000_000, SURGE, np.array([0.2]), np.array([math.inf]))
        node._on_odom(odom)
        assert node._zero_cmd.header.stamp.nanosec == 30_000_000
        assert node._status.rejections == {('odom', 'non_finite'): 2}
        np.testing.assert_array_equal(node._loop.psi_hat, psi)
        conv.write_odometry(odom, 40_000_000, SURGE, np.array([0.2]), np.array([0.01]))
        node._on_odom(odom)
        assert math.isfinite(node._cmd.wrench.force.x) and node._cmd.wrench.force.x != 0.0
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)

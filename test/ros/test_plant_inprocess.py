"""Plant adapter in-process (private context, no executor): realtime ticks driven by hand."""

from __future__ import annotations

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter

from rov_sim.plant_node import PlantNode

PERIOD_NS = 10_000_000
V0 = 0.5                        # [m/s], no drag, no thrust: x = V0 t exactly


def _plant(context: Context, name: str) -> PlantNode:
    params = {'dof_names': ['surge'], 'mode': 'realtime', 'rate': 100.0,
              'command_timeout': 0.0, 'initial_velocity': [V0], 'measurement_delay_steps': 2}
    return PlantNode(context=context, node_name=name, parameter_overrides=[
        Parameter(k, value=v) for k, v in params.items()])


@pytest.mark.parametrize('late_ticks', [[4, 5], [1, 2, 3, 4, 5, 6, 7, 8], [9]])
def test_a_late_tick_delays_the_reading_by_plant_steps(ros_session, late_ticks):
    """measurement_delay_steps counts plant steps: a tick that advances several missed periods
    publishes the same reading as ticks on time (the state two steps before)."""
    context = Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        on_time, late = _plant(context, 'on_time'), _plant(context, 'late')
        t0 = 1_000 * PERIOD_NS
        for k in range(11):
            on_time.tick(t0 + k * PERIOD_NS)
            if k not in late_ticks:                 # skipped: the next tick advances them all
                late.tick(t0 + k * PERIOD_NS)
        assert on_time._k == late._k == 11 and late._overruns == len(late_ticks)
        np.testing.assert_array_equal(late._x, on_time._x)
        for node in (on_time, late):
            x_read, v_read = node._opts._readings[0]        # what the last odom carried
            assert x_read[0] == pytest.approx(V0 * 9 * PERIOD_NS * 1e-9, abs=1e-12)
            assert v_read[0] == pytest.approx(V0)
        on_time.destroy_node()
        late.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)

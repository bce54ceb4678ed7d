"""Waits at start-up are named, not silent: a lockstep graph that lacks its reference says so.

Under ``ros2 launch`` every node starts at once, so each must tell what it waits for: the
controller (``wait_for_reference``) that odometry arrives but no reference has, the lockstep
plant that step 0 is out and no command has come back. Neither is a fault while a graph starts;
once the missing node appears the run goes on to its end.
"""

from __future__ import annotations

import harness
from rov_control.ros.bringup import scenario_node_parameters
from rov_control.sim.scenario import load_scenarios


def test_a_lockstep_graph_names_the_missing_reference_then_runs(ros_session, probe,
                                                                scenario_path):
    scenario = load_scenarios(scenario_path, laws=['el'])[0]
    params = scenario_node_parameters(scenario, mode='lockstep')
    params['plant']['duration'] = 1.0
    ns = 'startup_wait'
    with ros_session.graph(ns) as graph:
        controller = harness.node(graph, 'rov_control.ros.controller_node',
                                  name='controller', namespace=ns,
                                  parameters=params['controller'])
        plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                             parameters=params['plant'])
        probe.wait_for(lambda: f'waiting for a reference on /{ns}/reference'
                       in controller.output(), 60.0, 'the controller to name its wait')
        probe.wait_for(lambda: f'waiting for the first command on /{ns}/cmd_wrench'
                       in plant.output(), 60.0, 'the plant to name its wait')
        assert 'WARN' not in plant.output() and 'ERROR' not in plant.output(), plant.output()
        assert plant.returncode() is None
        harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                     namespace=ns, parameters=params['reference'])
        assert probe.wait_exit(plant, 60.0) == 0, plant.output()
        assert 'misses=0' in plant.output(), plant.output()

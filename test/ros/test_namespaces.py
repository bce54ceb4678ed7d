"""Two vehicles under two namespaces, side by side on one domain, without crosstalk."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

import harness
from test_parameters import CONTROLLER, MODEL

DURATION = 8.0                 # [s] simulated, lockstep at 100 Hz -> 800 steps per vehicle
TARGETS = {'rov_a': 0.5, 'rov_b': -0.8}


def test_two_namespaced_vehicles(ros_session, probe):
    errors = {ns: probe.collect(JointState, f'/{ns}/controller/error', 2000) for ns in TARGETS}
    odom = {ns: probe.collect(Odometry, f'/{ns}/odom', 2000) for ns in TARGETS}
    status = {ns: probe.collect(DiagnosticArray, f'/{ns}/plant/status', 50) for ns in TARGETS}
    plants = {}
    with ros_session.graph('two-vehicles') as graph:
        for ns, target in TARGETS.items():
            harness.node(graph, 'rov_control.ros.controller_node', name='controller',
                         namespace=ns, parameters={**CONTROLLER, 'wait_for_reference': True})
            probe.wait_for_publishers(f'/{ns}/controller/error')
            harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                         namespace=ns, parameters={'dof_names': ['surge'], 'type': 'setpoint',
                                                   'position': [target]})
            plants[ns] = harness.node(graph, 'rov_control.ros.plant_node', name='plant',
                                      namespace=ns,
                                      parameters={'dof_names': ['surge'],
                                                  **{k: [v] for k, v in MODEL.items()},
                                                  'initial_position': [0.0],
                                                  'initial_velocity': [0.0],
                                                  'mode': 'lockstep', 'duration': DURATION})
        for ns, plant in plants.items():
            assert probe.wait_exit(plant, 60.0) == 0, plant.output()
        probe.wait_for(lambda: all(len(errors[ns]) >= 800 for ns in TARGETS), 10.0,
                       'all control cycles')
    for ns, target in TARGETS.items():
        # exactly one controller answered each plant: one error message per step
        assert len(errors[ns]) == 800, ns
        assert {m.header.frame_id for m in odom[ns]} == {'odom_ned'}
        final = odom[ns][-1].pose.pose.position.x
        assert abs(final - target) < 0.02, (ns, final)      # each went to its own setpoint
        values = {kv.key: kv.value for kv in status[ns][-1].status[0].values}
        assert status[ns][-1].status[0].name == f'/{ns}/plant'
        assert values['misses'] == '0' and values['steps'] == '800'

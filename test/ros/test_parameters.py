"""Controller parameters: live law switching over SetParameters, refusals, start-up failures."""

from __future__ import annotations

from pathlib import Path

from nav_msgs.msg import Odometry
import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import MultiDOFJointTrajectory

import harness
from rov_control.ros.qos import REFERENCE_QOS
from rov_control.ros.conversions import read_estimates

KP, KD = 300.0, 600.0
MODEL = {'mass': 266.3, 'quadratic_drag': 1173.4, 'linear_drag': 0.0, 'buoyancy': -1.96}
CONTROLLER = {
    'dof_names': ['surge'], 'law': 'el', 'law_per_dof': [''], 'kp': [KP], 'kd': [KD],
    'epsilon': [0.2], 'control_period': 0.01,
    **{f'model.{k}': [v] for k, v in MODEL.items()},
    **{f'gamma.{k}': [100.0] for k in MODEL},
    **{f'psi_hat0.{k}': [v] for k, v in MODEL.items()},
}
PLANT = {'dof_names': ['surge'], **{k: [v] for k, v in MODEL.items()},
         'initial_position': [0.0], 'initial_velocity': [0.0], 'mode': 'realtime', 'rate': 100.0}
REFERENCE = {'dof_names': ['surge'], 'type': 'setpoint', 'position': [0.5]}


def el_tau(dx, dv):
    """EL (11) for a setpoint (v_d = vd' = 0, so v = -dv)."""
    v = -dv
    return MODEL['quadratic_drag'] * v * np.abs(v) + MODEL['buoyancy'] + KP * dx + KD * dv


def eanl_tau(dx, dv, psi):
    """ANL/eANL (27) for a setpoint: only b^ remains of the model terms."""
    return psi[:, 3] + KP * dx + KD * dv


def test_live_law_switch_and_refusals(ros_session, probe):
    ns = 'params'
    errors = probe.collect(JointState, f'/{ns}/controller/error', 10000)
    estimates = probe.collect(Float64MultiArray, f'/{ns}/controller/estimates', 10000)
    odom = probe.collect(Odometry, f'/{ns}/odom', 10)
    with ros_session.graph('params') as graph:
        controller = harness.node(graph, 'rov_control.ros.controller_node', name='controller',
                                  namespace=ns, parameters=CONTROLLER)
        harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                     namespace=ns, parameters=REFERENCE)
        probe.wait_for_publishers(f'/{ns}/controller/error')
        probe.wait_for_publishers(f'/{ns}/controller/estimates')
        harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                     parameters=PLANT)
        probe.wait_for_messages(errors, 100, 30.0, 'control cycles under EL')
        fqn = f'/{ns}/controller'

        (result,) = probe.set_parameters(fqn, {'law': 'eanl'})
        assert result.successful, result.reason
        switched_at = len(errors)
        probe.wait_for_messages(errors, switched_at + 100, 10.0, 'cycles under eANL')

        refusals = {
            'law': ('foo', 'unknown law'),
            'kp': ([-1.0], 'kp[0]: must be > 0'),
            'kd': ([1.0, 2.0], 'kd: must have 1 values'),
            'epsilon': ([0.0], 'eANL needs eps > 0'),
            'gamma.mass': ([-3.0], 'gamma.mass[0]: must be >= 0'),
            'law_per_dof': (['pd', 'el'], 'law_per_dof'),
        }
        for name, (value, reason) in refusals.items():
            (result,) = probe.set_parameters(fqn, {name: value})
            assert not result.successful, name
            assert reason in result.reason, (name, result.reason)
        (result,) = probe.set_parameters(fqn, {'kp': 'abc'})    # wrong type: refused by rclpy
        assert not result.successful
        law, kp, epsilon = probe.get_parameters(fqn, ['law', 'kp', 'epsilon'])
        assert (law, list(kp), list(epsilon)) == ('eanl', [KP], [0.2])
        before = len(errors)
        probe.wait_for_messages(errors, before + 50, 10.0, 'cycles after the refusals')
        assert controller.returncode() is None
        assert odom, 'no odometry seen'

        # the reference node republishes when its parameters change (transient local: a late
        # subscriber such as this one gets the latest message)
        refs = probe.collect(MultiDOFJointTrajectory, f'/{ns}/reference', REFERENCE_QOS)
        probe.wait_for_messages(refs, 1, 10.0, 'the latched reference')
        (result,) = probe.set_parameters(f'/{ns}/reference', {'position': [0.8]})
        assert result.successful, result.reason
        probe.wait_for(lambda: refs[-1].points[0].transforms[0].translation.x == 0.8, 10.0,
                       'the republished reference')
        (result,) = probe.set_parameters(f'/{ns}/reference', {'type': 'spiral'})
        assert not result.successful and 'unknown reference type' in result.reason
        # ~/reset puts the vehicle back at its initial state
        probe.wait_for(lambda: abs(odom[-1].pose.pose.position.x) > 0.3, 10.0,
                       'the vehicle away from its initial position')
        seen = len(odom)
        response = probe.call(Trigger, f'/{ns}/plant/reset', Trigger.Request())
        assert response.success
        probe.wait_for(lambda: any(abs(m.pose.pose.position.x) < 0.05 for m in odom[seen:]),
                       10.0, 'odometry back near the initial position')

    n = min(len(errors), len(estimates))
    dx = np.array([m.position[0] for m in errors[:n]])
    dv = np.array([m.velocity[0] for m in errors[:n]])
    tau = np.array([m.effort[0] for m in errors[:n]])
    psi = np.array([read_estimates(m)[0] for m in estimates[:n]])
    is_el = np.isclose(tau, el_tau(dx, dv), rtol=0, atol=1e-9)
    is_eanl = np.isclose(tau, eanl_tau(dx, dv, psi), rtol=0, atol=1e-9)
    # Every published tau is exactly one of the two laws with the state and estimates of its
    # cycle (so the switch adds no jump of its own), EL first, then eANL after one switch.
    assert np.all(is_el | is_eanl)
    first_eanl = int(np.argmax(is_eanl & ~is_el))
    assert first_eanl <= switched_at + 5
    assert np.all(is_el[:first_eanl]) and np.all(is_eanl[first_eanl:])
    # eANL adapts b^ from the value EL left (Psi^(0) = the model), and only b^ for a setpoint.
    assert psi[first_eanl, 3] == pytest.approx(MODEL['buoyancy'], abs=1e-6)
    assert abs(psi[-1, 3] - psi[first_eanl, 3]) > 1e-9
    np.testing.assert_array_equal(psi[:, :3], np.broadcast_to(psi[0, :3], psi[:, :3].shape))


BAD_CONTROLLER_YAML = {
    'unknown_law': ('law: foo', 'law: unknown law'),
    'negative_gain': ('kp: [-300.0, 400.0, 1600.0, 100.0]', 'kp[0]: must be > 0'),
    'wrong_length': ('kd: [600.0, 800.0]', 'kd: must have 4 values'),
    'wrong_type': ("kp: 'fast'", 'kp'),
}


def _write(tmp: Path, name: str, override: str) -> Path:
    base = (harness.REPO / 'config' / 'controller.yaml').read_text().splitlines()
    key = override.split(':')[0]
    lines = [line for line in base if not line.strip().startswith(f'{key}:')]
    at = next(i for i, line in enumerate(lines) if 'ros__parameters:' in line)
    lines.insert(at + 1, f'    {override}')
    path = tmp / f'{name}.yaml'
    path.write_text('\n'.join(lines) + '\n')
    return path


def test_bad_yaml_stops_nodes_with_a_clear_message(ros_session, tmp_path):
    files = {name: _write(tmp_path, name, text) for name, (text, _) in
             BAD_CONTROLLER_YAML.items()}
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**/controller:\n  ros__parameters:\n    kp: [1.0, 2.0\n')
    bad_plant = tmp_path / 'plant.yaml'
    bad_plant.write_text((harness.REPO / 'config' / 'jhu_rov.yaml').read_text().replace(
        'mass: [266.3,', 'mass: [-266.3,'))
    with ros_session.graph('bad-yaml') as graph:
        children = {name: harness.node(graph, 'rov_control.ros.controller_node',
                                       name='controller', namespace=f'bad_{name}',
                                       params_files=[path]) for name, path in files.items()}
        children['broken'] = harness.node(graph, 'rov_control.ros.controller_node',
                                          name='controller', namespace='bad_broken',
                                          params_files=[broken])
        children['plant'] = harness.node(graph, 'rov_control.ros.plant_node', name='plant',
                                         namespace='bad_plant', params_files=[bad_plant])
        for child in children.values():
            harness.wait_exit(child, 30.0)
    expected = {name: reason for name, (_, reason) in BAD_CONTROLLER_YAML.items()}
    expected.update(broken='cannot start', plant='mass: must be > 0')
    for name, child in children.items():
        output = child.output()
        assert child.returncode() == 2, (name, output)
        assert expected[name] in output, (name, output)
        assert 'Traceback' not in output, (name, output)

"""The coupled 6-DOF vehicle over ROS: plant and controller with ``vehicle_file``, real DDS.

- Lockstep equals the offline vehicle simulator (:func:`rov_control.batch.vehicle_simulator.
  simulate_vehicle`) to 1e-9 on odom (the whole pose and twist), thrusters/setpoint (thrust
  and PWM), thrusters/thrust and controller/error, for one adaptive law over 2 s of the
  BlueROV2 Heavy scenario (every DOF moves: the vehicle starts off the track and tilted).
- ``failed_thrusters`` set live: on the plant the thruster's produced thrust goes to 0, on the
  controller its setpoint goes to 0 and the others re-allocate; an unknown name is refused with
  a reason and both nodes keep running. Then ``allocation: qp`` live: the failed thruster stays
  out and T f = tau on the others.
- A thrusters/setpoint with a NaN is rejected (counted on /diagnostics by its reason); the
  vehicle's odometry stays finite and the plant runs on.
- ``rov run --vehicle-file`` (lockstep, ``--record``): a bag with every step of the vehicle's
  topics, the scenario's track as the reference.
"""

from __future__ import annotations

from dataclasses import replace
import math
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from sensor_msgs.msg import JointState

import harness
from rov_control.batch.vehicle_scenario import load_vehicle_scenarios
from rov_control.batch.vehicle_simulator import simulate_vehicle, thruster_pwm
from rov_control.core.paths import config_file
from rov_control.ros.bringup import vehicle_node_parameters
from rov_control.ros.conversions import stamp_to_ns
from rov_sim.vehicle import thruster_arrays

TOLERANCE = 1e-9
DEPTH = 5000


def _scenario(law: str, duration: float):
    path = config_file('scenarios/bluerov2_heavy.yaml')
    return replace(load_vehicle_scenarios(path, laws=[law])[0], duration=duration)


def _by_stamp(messages: list) -> dict[int, object]:
    """The first message of each stamp (the lockstep plant retransmits while it waits)."""
    out: dict[int, object] = {}
    for msg in messages:
        out.setdefault(stamp_to_ns(msg.header.stamp), msg)
    return out


@pytest.mark.parametrize('law, allocation, failed', [
    ('anl', 'scaled', False), ('pid', 'pseudo_inverse', True)])
def test_vehicle_lockstep_matches_offline(ros_session, probe, law, allocation, failed):
    """ANL with the scaled allocation; PID with the clipped pseudo-inverse and thruster3
    failed (from the scenario, on both nodes)."""
    scenario = replace(_scenario(law, 2.0), allocation=allocation)
    if failed:
        scenario = replace(scenario, failed=np.array(
            [name == 'thruster3' for name in scenario.vehicle.thruster_names]))
    offline = simulate_vehicle(scenario)
    n = scenario.n_steps
    ns = f'veh_lock_{law}'
    odom = probe.collect(Odometry, f'/{ns}/odom', DEPTH)
    setpoint = probe.collect(JointState, f'/{ns}/thrusters/setpoint', DEPTH)
    thrust = probe.collect(JointState, f'/{ns}/thrusters/thrust', DEPTH)
    params = vehicle_node_parameters(scenario, mode='lockstep')
    errors, _ = harness.run_lockstep(
        ros_session, probe, ns, params, n, 120.0,
        then=lambda: len(_by_stamp(odom)) >= n and len(_by_stamp(setpoint)) >= n
        and len(_by_stamp(thrust)) >= n)
    assert len(errors) == n
    steps = np.arange(n) * 10_000_000
    odom_k, setpoint_k, thrust_k = _by_stamp(odom), _by_stamp(setpoint), _by_stamp(thrust)
    for received in (odom_k, setpoint_k, thrust_k):
        np.testing.assert_array_equal(sorted(received)[:n], steps)
    rec = offline.records
    pose = np.array([[m.pose.pose.position.x, m.pose.pose.position.y, m.pose.pose.position.z,
                      m.pose.pose.orientation.w, m.pose.pose.orientation.x,
                      m.pose.pose.orientation.y, m.pose.pose.orientation.z]
                     for m in (odom_k[k] for k in steps)])
    twist = np.array([[m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.linear.z,
                       m.twist.twist.angular.x, m.twist.twist.angular.y,
                       m.twist.twist.angular.z] for m in (odom_k[k] for k in steps)])
    np.testing.assert_allclose(pose, rec['pose'][:, 0], rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(twist, rec['nu'][:, 0], rtol=0, atol=TOLERANCE)
    names = list(scenario.vehicle.thruster_names)
    assert list(setpoint_k[0].name) == names and list(thrust_k[0].name) == names
    f_cmd = np.array([setpoint_k[k].effort for k in steps])
    pwm = np.array([setpoint_k[k].position for k in steps])
    produced = np.array([thrust_k[k].effort for k in steps])
    np.testing.assert_allclose(f_cmd, rec['setpoint'][:, 0], rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(pwm, thruster_pwm(scenario.vehicle, rec['setpoint'][:, 0]),
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(produced, rec['thrust'][:, 0], rtol=0, atol=TOLERANCE)
    tau = np.array([m.effort for m in errors])
    np.testing.assert_allclose(tau, rec['tau'][:, 0], rtol=0, atol=TOLERANCE)
    np.testing.assert_allclose(np.array([m.position for m in errors]), rec['dx'][:, 0],
                               rtol=0, atol=TOLERANCE)
    # not vacuous: every DOF moved, roll and pitch too, and the thrusters worked
    assert np.all(np.ptp(twist, axis=0) > 1e-3)
    assert np.abs(f_cmd).max() > 5.0
    if failed:
        assert np.all(f_cmd[:, 2] == 0.0) and np.all(produced[:, 2] == 0.0)


def _start_vehicle(session, probe, graph, ns: str, mode: str = 'realtime'):
    scenario = _scenario('pd', 600.0)
    params = vehicle_node_parameters(scenario, mode=mode)
    params['plant'].pop('duration')
    plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                         parameters=params['plant'])
    controller = harness.node(graph, 'rov_control.ros.controller_node', name='controller',
                              namespace=ns, parameters=params['controller'])
    harness.node(graph, 'rov_control.ros.reference_node', name='reference', namespace=ns,
                 parameters=params['reference'])
    return scenario, plant, controller


def test_failed_thrusters_live(ros_session, probe):
    ns = 'veh_fail'
    setpoint = probe.collect(JointState, f'/{ns}/thrusters/setpoint', harness.BEST_EFFORT)
    thrust = probe.collect(JointState, f'/{ns}/thrusters/thrust', harness.BEST_EFFORT)
    wrench = probe.collect(WrenchStamped, f'/{ns}/cmd_wrench', harness.BEST_EFFORT)
    with ros_session.graph(ns) as graph:
        scenario, plant, controller = _start_vehicle(ros_session, probe, graph, ns)
        names = list(scenario.vehicle.thruster_names)
        probe.wait_for(lambda: len(thrust) > 20 and len(setpoint) > 20 and abs(
            thrust[-1].effort[0]) > 0.5, 60.0, 'thruster 1 at work')
        for node in ('plant', 'controller'):
            refused = probe.set_parameters(f'/{ns}/{node}', {'failed_thrusters': ['nope']})
            assert not refused[0].successful and 'nope' in refused[0].reason
            assert names[0] in refused[0].reason          # the reason lists the thrusters
            done = probe.set_parameters(f'/{ns}/{node}', {'failed_thrusters': [names[0]]})
            assert done[0].successful, done[0].reason
        mark = len(thrust), len(setpoint)
        probe.wait_for(lambda: len(thrust) > mark[0] + 20 and len(setpoint) > mark[1] + 20,
                       20.0, 'messages after the failure')
        assert all(m.effort[0] == 0.0 for m in thrust[mark[0] + 3:])   # 3 in flight
        assert all(m.effort[0] == 0.0 for m in setpoint[mark[1] + 3:])
        others = np.array([m.effort[1:] for m in setpoint[mark[1] + 3:]])
        assert np.abs(others).max() > 0.5            # the healthy thrusters carry on
        # the QP, live: still without the failed thruster, and T f = tau on the others
        refused = probe.set_parameters(f'/{ns}/controller', {'allocation': 'lp'})
        assert not refused[0].successful and 'qp' in refused[0].reason
        done = probe.set_parameters(f'/{ns}/controller', {'allocation': 'qp'})
        assert done[0].successful, done[0].reason
        mark = len(setpoint), len(wrench)
        probe.wait_for(lambda: len(setpoint) > mark[0] + 20, 20.0, 'setpoints of the QP')
        taus = {stamp_to_ns(m.header.stamp): m.wrench for m in wrench[mark[1]:]}
        T = thruster_arrays(scenario.vehicle).T
        checked = 0
        for m in setpoint[mark[0] + 3:]:
            w = taus.get(stamp_to_ns(m.header.stamp))
            if w is None:
                continue
            tau = np.array([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                            w.torque.z])
            assert m.effort[0] == 0.0
            np.testing.assert_allclose(T @ np.array(m.effort), tau, atol=1e-3)
            checked += 1
        assert checked > 10
        assert plant.returncode() is None and controller.returncode() is None


def test_nan_setpoint_rejected_state_finite(ros_session, probe):
    ns = 'veh_nan'
    odom = probe.collect(Odometry, f'/{ns}/odom', harness.BEST_EFFORT)
    statuses = probe.collect(DiagnosticArray, '/diagnostics', 100)
    with ros_session.graph(ns) as graph:
        scenario, plant, _ = _start_vehicle(ros_session, probe, graph, ns)
        probe.wait_for(lambda: len(odom) > 20, 60.0, 'odometry')
        names = list(scenario.vehicle.thruster_names)
        pub = probe.node.create_publisher(JointState, f'/{ns}/thrusters/setpoint', 10)
        bad = JointState(name=names, effort=[math.nan] + [1.0] * (len(names) - 1))
        bad.header.frame_id = 'base_link_fsd'

        def rejected() -> int:
            for array in statuses:
                for status in array.status:
                    if status.name == f'/{ns}/plant':
                        for kv in status.values:
                            if 'thrusters/setpoint' in kv.key and 'non_finite' in kv.key:
                                return int(kv.value)
            return 0

        def sent() -> bool:
            bad.header.stamp = probe.node.get_clock().now().to_msg()
            pub.publish(bad)
            return rejected() > 0
        probe.wait_for(sent, 20.0, 'the NaN setpoint counted as rejected (non_finite)')
        mark = len(odom)
        probe.wait_for(lambda: len(odom) > mark + 20, 10.0, 'odometry after the NaN')
        for m in odom:
            p, q = m.pose.pose.position, m.pose.pose.orientation
            t = m.twist.twist
            assert all(math.isfinite(v) for v in (p.x, p.y, p.z, q.w, q.x, q.y, q.z, t.linear.x,
                                                  t.linear.y, t.linear.z, t.angular.x,
                                                  t.angular.y, t.angular.z))
        assert plant.returncode() is None


def test_rov_run_vehicle_file_records_the_vehicle(ros_session, tmp_path):
    """``rov run --vehicle-file`` in lockstep with ``--record``: every step of the vehicle's
    topics in the bag (read by rosbags), the wrench with all six components, the scenario's
    track as the reference and its initial state as the first pose."""
    scenario = _scenario('pd', 1.0)
    n = scenario.n_steps
    bag = tmp_path / 'bag'
    argv = [sys.executable, '-m', 'rov_control.cli.main', 'run', '--vehicle-file',
            str(scenario.vehicle_file), '--mode', 'lockstep', '--duration', '1',
            '--record', str(bag), '--domain-id', str(ros_session.domain_id)]
    done = subprocess.run(argv, env=ros_session.env, cwd=tmp_path, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr
    topics = harness.read_bag(bag)
    for topic in ('/odom', '/cmd_wrench', '/controller/error', '/thrusters/setpoint',
                  '/thrusters/thrust'):
        stamps = {stamp_to_ns(m.header.stamp) for _, m in topics[topic][1]}
        assert stamps == set(range(0, n * 10_000_000, 10_000_000)), topic
    first = min(topics['/odom'][1], key=lambda item: stamp_to_ns(item[1].header.stamp))[1]
    p = first.pose.pose.position
    np.testing.assert_allclose([p.x, p.y, p.z], scenario.initial_position, atol=1e-12)
    torques = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z]
                        for _, m in topics['/cmd_wrench'][1]])
    assert np.all(np.abs(torques).max(axis=0) > 1e-3)    # roll, pitch and yaw commanded
    points = topics['/reference'][1][-1][1].points
    times = np.array([pt.time_from_start.sec + pt.time_from_start.nanosec * 1e-9
                      for pt in points[:101:50]])
    xyz = np.array([[pt.transforms[0].translation.x, pt.transforms[0].translation.y,
                     pt.transforms[0].translation.z] for pt in points[:101:50]])
    np.testing.assert_allclose(xyz, scenario.reference.sample(times)[:, :3, 0], atol=1e-9)

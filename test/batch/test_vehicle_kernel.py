"""The coupled 6-DOF vehicle offline (rov_control.batch.vehicle_kernel): the laws track on the
BlueROV2 Heavy, the records obey the vehicle's kinematics, the allocation keeps T f = τ or the
direction of τ, a failed thruster gets no thrust, and the bags read back by rosbags and mcap
with the topics of issue 26."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from rov_control.bag.export import VEHICLE_TOPICS, write_simulation_bags
from rov_control.batch.vehicle_scenario import (load_vehicle_scenarios,
                                                vehicle_scenarios_from_document)
from rov_control.batch.vehicle_simulator import simulate_vehicle, thruster_pwm, VehicleResult
from rov_control.core.paths import config_dir
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.config_values import ConfigError

SCENARIO = config_dir() / 'scenarios' / 'bluerov2_heavy.yaml'


def document(**changes: Any) -> dict[str, Any]:
    doc = copy.deepcopy(load_yaml_file(SCENARIO))
    doc['vehicle'] = str(config_dir() / 'vehicles' / 'bluerov2_heavy.yaml')
    doc.pop('sweep')
    doc.update(changes)
    return doc


def run(laws: tuple[str, ...] = ('pd',), **changes: Any) -> VehicleResult:
    scenarios = vehicle_scenarios_from_document(document(**changes), laws=list(laws))
    return simulate_vehicle(scenarios)


@pytest.fixture(scope='module')
def tracked() -> VehicleResult:
    return run(('pd', 'nl'), duration=120.0)


def test_the_laws_track_the_reference_on_the_coupled_vehicle(tracked: VehicleResult) -> None:
    """NL (15) with the vehicle's diagonal terms shrinks every driven DOF's error to a
    fraction of the start's (its first 10 s) and below PD's lasting error; roll and pitch are
    held near zero under both."""
    assert not np.any(tracked.diverged)
    dx = tracked.records['dx']
    start = np.sqrt(np.mean(dx[:1000] ** 2, axis=0))         # (B, 6)
    final = tracked.rms('dx', final=True)
    pd, nl = 0, 1
    for j in (0, 1, 2, 5):
        assert final[nl, j] < 0.5 * start[nl, j], (j, final[nl, j], start[nl, j])
        assert final[nl, j] < final[pd, j], (j, final[nl, j], final[pd, j])
    assert np.all(final[:, 3:5] < 0.02)                      # [rad]


def test_the_bags_odometry_obeys_the_vehicles_kinematics(tmp_path: Path, store: Any,
                                                         tracked: VehicleResult) -> None:
    """Read back by rosbags, the odometry of a run has p' = R(q) ν_lin and q' = q ⊗ (0, ω) / 2
    by central differences, and a unit quaternion."""
    from rov_sim.rigid_body import rotation

    paths = write_simulation_bags(tracked, tmp_path / 'bags')
    rows = []
    with AnyReader([paths[0]], default_typestore=store) as reader:
        odom = [c for c in reader.connections if c.topic == '/odom']
        for connection, _, raw in reader.messages(connections=odom):
            m = reader.deserialize(raw, connection.msgtype)
            p, o, tw = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist
            rows.append([p.x, p.y, p.z, o.w, o.x, o.y, o.z, tw.linear.x, tw.linear.y,
                         tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z])
    data = np.array(rows)
    assert data.shape[0] == tracked.t.shape[0]
    pose, nu = data[:, :7], data[:, 7:]
    h = tracked.t[1] - tracked.t[0]
    p_dot = (pose[2:, :3] - pose[:-2, :3]) / (2 * h)
    q_dot = (pose[2:, 3:] - pose[:-2, 3:]) / (2 * h)
    attitudes = np.ascontiguousarray(pose[1:-1, 3:])
    world = np.array([rotation(q) @ v for q, v in zip(attitudes, nu[1:-1, :3])])
    np.testing.assert_allclose(p_dot, world, atol=2e-4)
    w, x, y, z = pose[1:-1, 3:].T
    p, q, r = nu[1:-1, 3:].T
    half = 0.5 * np.stack([-x * p - y * q - z * r, w * p + y * r - z * q,
                           w * q + z * p - x * r, w * r + x * q - y * p], axis=-1)
    np.testing.assert_allclose(q_dot, half, atol=2e-3)
    assert np.max(np.abs(np.linalg.norm(pose[:, 3:], axis=-1) - 1.0)) < 1e-12
    assert np.max(np.abs(q_dot)) > 1e-3                      # the attitude does move


def test_the_allocation_gives_the_wrench_or_keeps_its_direction() -> None:
    """Far off the track at the start the thrusters saturate: the scaled allocation then
    produces a shorter wrench of τ_c's direction; elsewhere T f = τ_c."""
    from rov_sim.vehicle import thruster_arrays

    result = run(duration=20.0, initial_state={'position': [4.0, -4.0, 6.0],
                                               'attitude': [0.3, -0.3, 1.5]})
    bank = thruster_arrays(result.scenarios[0].vehicle)
    f, tau = result.records['setpoint'][:, 0], result.records['tau'][:, 0]
    produced = f @ np.asarray(bank.T).T
    margin = 1e-9                                            # k f_j may round below f_max
    inside = np.all((f > bank.f_min + margin) & (f < bank.f_max - margin), axis=-1)
    assert inside.sum() > 100 and (~inside).sum() > 10       # both cases happen
    np.testing.assert_allclose(produced[inside], tau[inside], atol=1e-9)
    cos = np.sum(produced * tau, axis=-1) / (np.linalg.norm(produced, axis=-1)
                                             * np.linalg.norm(tau, axis=-1))
    np.testing.assert_allclose(cos[~inside], 1.0, atol=1e-9)
    assert np.all(np.linalg.norm(produced[~inside], axis=-1)
                  < np.linalg.norm(tau[~inside], axis=-1))
    assert result.run_metrics['saturated_steps'][0] == pytest.approx((~inside).sum(), abs=2)


def test_a_failed_thruster_gets_no_thrust_and_the_others_take_over() -> None:
    result = run(duration=30.0, failed_thrusters=['thruster5'])
    assert not np.any(result.diverged)
    assert np.all(result.records['setpoint'][:, 0, 4] == 0.0)
    assert np.all(result.records['thrust'][:, 0, 4] == 0.0)
    assert result.rms('dx', final=True)[0, 2] < 0.1          # heave still tracked [m]


def test_a_scenario_refuses_what_the_kernel_cannot_do() -> None:
    with pytest.raises(ConfigError, match='does not run inside the compiled kernel'):
        vehicle_scenarios_from_document(document(allocation='qp'))
    with pytest.raises(ConfigError, match='failed_thrusters'):
        vehicle_scenarios_from_document(document(failed_thrusters=['thruster9']))
    assert len(load_vehicle_scenarios(SCENARIO)) == 7


def test_the_bags_read_back_with_rosbags(tmp_path: Path, store: Any) -> None:
    result = run(duration=5.0)
    (path,) = write_simulation_bags(result, tmp_path / 'bag')
    names = list(result.scenarios[0].vehicle.thruster_names)
    seen: dict[str, list[Any]] = {}
    with AnyReader([path], default_typestore=store) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            f'/{topic}': msgtype for topic, msgtype in VEHICLE_TOPICS.items()}
        for connection, _, raw in reader.messages():
            seen.setdefault(connection.topic, []).append(reader.deserialize(raw,
                                                                            connection.msgtype))
    rec = {k: v[:, 0] for k, v in result.records.items()}
    assert all(len(messages) == 500 for messages in seen.values())
    odom = seen['/odom'][123]
    o = odom.pose.pose.orientation
    np.testing.assert_array_equal([o.w, o.x, o.y, o.z], rec['pose'][123, 3:])
    twist = odom.twist.twist
    np.testing.assert_array_equal([twist.linear.x, twist.linear.y, twist.linear.z,
                                   twist.angular.x, twist.angular.y, twist.angular.z],
                                  rec['nu'][123])
    w = seen['/cmd_wrench'][77].wrench
    np.testing.assert_array_equal([w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y,
                                   w.torque.z], rec['tau'][77])
    setpoint, produced = seen['/thrusters/setpoint'][200], seen['/thrusters/thrust'][200]
    assert list(setpoint.name) == names == list(produced.name)
    np.testing.assert_array_equal(setpoint.effort, rec['setpoint'][200])
    np.testing.assert_array_equal(setpoint.position,
                                  thruster_pwm(result.scenarios[0].vehicle,
                                               rec['setpoint'][200]))
    np.testing.assert_array_equal(produced.effort, rec['thrust'][200])
    assert len(produced.position) == 0
    assert seen['/odom'][5].header.stamp.nanosec == 50_000_000
    (mcap_file,) = path.glob('*.mcap')                       # and the mcap library's reader
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, validate_crcs=True, decoder_factories=[DecoderFactory()])
        thrust = [m.effort for _, channel, _, m in reader.iter_decoded_messages()
                  if channel.topic == '/thrusters/thrust']
    np.testing.assert_array_equal(np.array(thrust), rec['thrust'])


def test_the_pwm_is_the_curves(tracked: VehicleResult) -> None:
    """1500 us (the dead band's middle) for no thrust, the curve's ends at the limits, and
    more PWM for more thrust."""
    from rov_sim.vehicle import thruster_arrays

    vehicle = tracked.scenarios[0].vehicle
    bank = thruster_arrays(vehicle)
    pwm = thruster_pwm(vehicle, np.array([bank.f_min[0], -5.0, 0.0, 5.0, bank.f_max[0]]))
    assert pwm[0] == pytest.approx(1100.0) and pwm[-1] == pytest.approx(1900.0)
    assert 1472.0 <= pwm[2] <= 1528.0
    assert np.all(np.diff(pwm) > 0)


def test_each_run_of_a_batch_has_its_own_current() -> None:
    """A batch of runs in different currents gives each run what it gives alone."""
    currents = ([0.0, 0.0, 0.0], [0.15, -0.1, 0.0])
    docs = [document(duration=5.0, current=c) for c in currents]
    scenarios = [vehicle_scenarios_from_document(d, laws=['pd'])[0] for d in docs]
    together = simulate_vehicle(scenarios, record=False)
    for b, scenario in enumerate(scenarios):
        alone = simulate_vehicle([scenario], record=False)
        np.testing.assert_array_equal(together.metrics['sum_dx2'][b], alone.metrics['sum_dx2'][0])
    assert not np.array_equal(together.metrics['sum_dx2'][0], together.metrics['sum_dx2'][1])

"""Replay over real DDS: timing and rate, start/topics/remap/clock, and a controller driven by a
replayed bag whose output, recorded again, equals the original run's."""

from __future__ import annotations

from pathlib import Path
import signal
import subprocess
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock

import harness
from rov_control.bag import BagWriter, encode_clock, encode_odometry
from rov_control.ros.bringup import scenario_node_parameters
from rov_control.sim.scenario import load_scenarios

REPO = Path(__file__).resolve().parents[2]
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
N = 200                       # messages per topic in the synthetic bag, 100 Hz: 2 s
TYPES = ['odom=nav_msgs/msg/Odometry', 'cmd_wrench=geometry_msgs/msg/WrenchStamped',
         'reference=trajectory_msgs/msg/MultiDOFJointTrajectory',
         'controller/error=sensor_msgs/msg/JointState',
         'controller/estimates=std_msgs/msg/Float64MultiArray']


def synthetic_bag(path: Path) -> Path:
    """/syn/odom and /syn/odom2 at 100 Hz for 2 s (stamp = log time), /clock alongside."""
    logs = 5_000_000_000 + np.arange(N, dtype=np.int64) * 10_000_000
    zeros = np.zeros((N, 3))
    quat = np.tile([0.0, 0.0, 0.0, 1.0], (N, 1))
    with BagWriter(path) as writer:
        for topic in ('/syn/odom', '/syn/odom2'):
            writer.add_topic(topic, 'nav_msgs/msg/Odometry')
            writer.write_block(topic, logs, encode_odometry(logs, 'odom_ned', 'base_link_fsd',
                                                            zeros, quat, zeros, zeros))
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        writer.write_block('/clock', logs, encode_clock(logs))
    return path


def replay_cli(*options: str) -> list[str]:
    return [sys.executable, '-m', 'rov_control.cli.main', 'replay', *options]


def stamps(messages: list[Any]) -> list[int]:
    return [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in messages]


def timed_collect(probe: harness.Probe, msg_type: Any,
                  topic: str) -> tuple[list[Any], list[float]]:
    received: list[Any] = []
    times: list[float] = []
    probe.collect(msg_type, topic, RELIABLE,
                  callback=lambda msg: (received.append(msg), times.append(time.monotonic())))
    return received, times


def run_replay(ros_session: harness.Session, probe: harness.Probe, label: str,
               argv: list[str], done: Any) -> None:
    with ros_session.graph(label) as graph:
        child = graph.start(label, argv)
        probe.wait_for(lambda: done() or child.returncode() is not None, 30.0, label)
        status = harness.wait_exit(child, 20.0)
        assert status == 0, child.output()


def test_rate_two_takes_half_the_time(ros_session, probe, tmp_path):
    bag = synthetic_bag(tmp_path / 'syn')
    durations = {}
    for rate, remap in ((1.0, '/syn/odom:=/r1/odom'), (2.0, '/syn/odom:=/r2/odom')):
        target = remap.split(':=')[1]
        got, times = timed_collect(probe, Odometry, target)
        run_replay(ros_session, probe, f'replay-rate{rate:g}', replay_cli(
            str(bag), '--rate', str(rate), '--topics', '/syn/odom', '--remap', remap,
            '--wait-for-subscribers', '1', '--delay', '0.5'), lambda got=got: len(got) >= N)
        probe.wait_for(lambda got=got: len(got) >= N, 10.0, 'all messages')
        assert len(got) == N                                  # counts equal, no duplicates
        assert stamps(got) == sorted(stamps(got))             # in order
        assert stamps(got)[0] == 5_000_000_000
        durations[rate] = middle_half_duration(times)
    recorded = (N // 2) * 0.01                                # the bag time of the middle half
    assert abs(durations[1.0] - recorded) < 0.15, durations
    assert abs(durations[2.0] - recorded / 2) < 0.1, durations
    assert 0.4 < durations[2.0] / durations[1.0] < 0.6, durations


def middle_half_duration(times: list[float]) -> float:
    """Wall time from the first to the third quartile message: the replay's pace, without the
    first messages (delayed while the last discovery completes) or the acknowledged tail."""
    return times[3 * len(times) // 4] - times[len(times) // 4]


def test_start_topics_remap_and_clock(ros_session, probe, tmp_path):
    bag = synthetic_bag(tmp_path / 'syn')
    odom, _ = timed_collect(probe, Odometry, '/moved/odom2')
    other, _ = timed_collect(probe, Odometry, '/syn/odom')
    clock, _ = timed_collect(probe, Clock, '/clock')
    run_replay(ros_session, probe, 'replay-start', replay_cli(
        str(bag), '--start', '1.0', '--rate', '4', '--topics', '/syn/odom2', '/clock',
        '--remap', '/syn/:=/moved/', '--clock', '200', '--wait-for-subscribers', '1',
        '--delay', '0.5'),
        lambda: len(odom) >= N // 2)
    probe.wait_for(lambda: len(odom) >= N // 2 and any(
        c.clock.sec == 6 and c.clock.nanosec >= 900_000_000 for c in clock), 10.0,
        'the second half and its clock')
    assert len(odom) == N // 2 and not other                  # start 1 s in; odom not chosen
    assert stamps(odom)[0] == 6_000_000_000
    # /clock is global: another session sharing the domain id may publish one too; keep the
    # ticks within the bag's time span (5-7 s) and check that they cover the replayed part.
    ticks = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in clock]
    ticks = [t for t in ticks if 5_000_000_000 <= t < 7_000_000_000]
    assert ticks and ticks == sorted(ticks)                   # our /clock, bag time, monotonic
    assert 6_000_000_000 <= ticks[0] <= 6_050_000_000 and 6_900_000_000 <= ticks[-1]
    assert len(set(ticks)) >= 50                              # it followed the bag time


def test_recorder_with_sim_time_logs_the_replayed_clock(ros_session, probe, tmp_path):
    """A recorder with use_sim_time follows the /clock of a replay: log times are bag times."""
    bag = synthetic_bag(tmp_path / 'syn')
    out = tmp_path / 'simtime'
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics', 100)
    with ros_session.graph('replay-simtime') as graph:
        rec = harness.node(graph, 'rov_control.ros.recorder_node', name='recorder',
                           namespace='simt', parameters={
                               'output': str(out), 'topics': ['odom'], 'use_sim_time': True,
                               'status_period': 0.1,
                               'topic_types': ['odom=nav_msgs/msg/Odometry']})
        replay = graph.start('replay', replay_cli(
            str(bag), '--topics', '/syn/odom', '--remap', '/syn/odom:=/simt/odom', '--clock',
            '1000', '--wait-for-subscribers', '1', '--delay', '0.5'))
        assert harness.wait_exit(replay, 30.0) == 0, replay.output()
        probe.wait_for(lambda: _count(diagnostics, '/simt/recorder', '/simt/odom') >= N, 20.0,
                       'the replay recorded')
        rec.process.send_signal(signal.SIGINT)
        assert harness.wait_exit(rec, 20.0) == 0, rec.output()
    with AnyReader([out]) as reader:
        logs = np.array([log for _, log, _ in reader.messages()])
    assert len(logs) == N
    assert 5_000_000_000 <= np.median(logs) <= 7_000_000_000      # bag time, not wall time
    assert np.all(np.diff(logs) >= 0)


def test_loop_until_interrupted(ros_session, probe, tmp_path):
    bag = synthetic_bag(tmp_path / 'syn')
    got, _ = timed_collect(probe, Odometry, '/looped/odom')
    with ros_session.graph('replay-loop') as graph:
        replay = graph.start('replay', replay_cli(
            str(bag), '--loop', '--rate', '10', '--topics', '/syn/odom', '--remap',
            '/syn/odom:=/looped/odom', '--wait-for-subscribers', '1', '--delay', '0.5',
            '--node-name', 'looping_replay'))
        probe.wait_for(lambda: len(got) >= 2 * N + 10 or replay.returncode() is not None, 20.0,
                       'more than two passes')
        playing = len(got)                    # its parameter services answer while it plays
        assert probe.get_parameters('/looping_replay', ['rate', 'loop']) == [10.0, True]
        probe.wait_for(lambda: len(got) > playing, 5.0, 'the replay going on')
        replay.process.send_signal(signal.SIGINT)
        assert harness.wait_exit(replay, 10.0) == 0, replay.output()
    seq = stamps(got)
    assert seq[:N] == seq[N:2 * N] and seq[2 * N] == seq[0]   # the bag again, from its start


def test_replay_refuses_bad_input(tmp_path):
    missing = subprocess.run(replay_cli(str(tmp_path / 'nope')), cwd=REPO, capture_output=True,
                             text=True, timeout=30)
    assert missing.returncode == 2 and 'no such bag' in missing.stderr
    bad_rate = subprocess.run(replay_cli(str(tmp_path), '--rate', '0'), cwd=REPO,
                              capture_output=True, text=True, timeout=30)
    assert bad_rate.returncode == 2 and 'rate' in bad_rate.stderr
    assert 'Traceback' not in missing.stderr + bad_rate.stderr


def _recorder(graph: Any, ns: str, bag: Path) -> Any:
    return harness.node(graph, 'rov_control.ros.recorder_node', name='recorder',
                        namespace=ns, parameters={
                            'output': str(bag), 'topic_types': TYPES, 'status_period': 0.1,
                            'topics': [t.split('=')[0] for t in TYPES]})


def _count(diagnostics: list[DiagnosticArray], recorder: str, topic: str) -> int:
    for msg in reversed(diagnostics):
        for status in msg.status:
            if status.name == recorder:
                return next((int(kv.value) for kv in status.values if kv.key == topic), 0)
    return 0


def _errors(bag: Path, topic: str) -> dict[int, np.ndarray]:
    """controller/error of a bag: stamp -> [dx, dv, tau] (first message of each stamp)."""
    out: dict[int, np.ndarray] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, _, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            out.setdefault(ns, np.concatenate([msg.position, msg.velocity, msg.effort]))
    return out


def test_controller_driven_by_a_replay_matches_the_original(ros_session, probe, scenario_path,
                                                            tmp_path):
    """Lockstep plant + controller + reference recorded (bag A); a second controller fed by the
    replay of A's odom and reference, its output recorded (bag B): B's controller/error = A's.

    EL has no state but the reference start, so every odometry message the replayed controller
    answers gives exactly the original answer even if a loaded machine made its 10-deep odom
    queue drop some (its answers are checked at every stamp it produced; under a load of 15
    on two cores it answered 85-100 % of the cycles, >= 50 % are required)."""
    scenario = load_scenarios(scenario_path, laws=['el'])[0]
    params = scenario_node_parameters(scenario, mode='lockstep')
    params['plant']['duration'] = 2.0
    diagnostics = probe.collect(DiagnosticArray, '/diagnostics', 100)
    bag_a, bag_b = tmp_path / 'original', tmp_path / 'again'
    with ros_session.graph('replay-original') as graph:
        rec = _recorder(graph, 'orig', bag_a)
        harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                     namespace='orig', parameters=params['reference'])
        probe.wait_for(lambda: _count(diagnostics, '/orig/recorder', '/orig/reference') >= 1,
                       30.0, 'the recorder to hold the reference')
        plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace='orig',
                             parameters=params['plant'])
        probe.wait_for(lambda: _count(diagnostics, '/orig/recorder', '/orig/odom') >= 1, 30.0,
                       'the recorder to receive the first odometry')
        harness.node(graph, 'rov_control.ros.controller_node', name='controller',
                     namespace='orig', parameters=params['controller'])
        assert harness.wait_exit(plant, 60.0) == 0, plant.output()
        # the first few errors may go out before DDS has matched the controller's new writer
        # with the recorder's reader (volatile QoS): those are not the recorder's to keep
        n = int(round(2.0 / scenario.control_period)) - 10
        probe.wait_for(lambda: _count(diagnostics, '/orig/recorder', '/orig/controller/error')
                       >= n, 20.0, f'{n} errors recorded')
        rec.process.send_signal(signal.SIGINT)
        assert harness.wait_exit(rec, 20.0) == 0, rec.output()
    original = _errors(bag_a, '/orig/controller/error')
    assert len(original) >= n
    with AnyReader([bag_a]) as reader:
        first_odom = min(log for conn, log, _ in reader.messages() if conn.topic == '/orig/odom')
        odom_start = (first_odom - reader.start_time) / 1e9 - 0.001
    with ros_session.graph('replay-again') as graph:
        rec = _recorder(graph, 'again', bag_b)
        controller = harness.node(graph, 'rov_control.ros.controller_node',
                                  name='controller', namespace='again',
                                  parameters=params['controller'])
        # the reference first; then the odometry from just before its first message, at half
        # the recorded pace (the lockstep run was faster than real time)
        replay = graph.start('replay-reference', replay_cli(
            str(bag_a), '--topics', '/orig/reference', '--remap', '/orig/:=/again/',
            '--wait-for-subscribers', '2', '--delay', '0.5'))
        assert harness.wait_exit(replay, 60.0) == 0, replay.output()
        probe.wait_for(lambda: 'reference: ' in controller.output(), 30.0,
                       'the controller to hold the reference')
        replay = graph.start('replay-odom', replay_cli(
            str(bag_a), '--topics', '/orig/odom', '--start', f'{odom_start:.6f}', '--rate',
            '0.5', '--remap', '/orig/:=/again/', '--wait-for-subscribers', '2', '--delay',
            '0.5'))
        assert harness.wait_exit(replay, 60.0) == 0, replay.output()
        probe.wait_for(lambda: _count(diagnostics, '/again/recorder', '/again/cmd_wrench')
                       >= _count(diagnostics, '/again/recorder', '/again/odom') - 20, 20.0,
                       'the replayed run answered and recorded')
        rec.process.send_signal(signal.SIGINT)
        assert harness.wait_exit(rec, 20.0) == 0, rec.output()
    again = _errors(bag_b, '/again/controller/error')
    assert set(again) <= set(original) and len(again) >= 0.5 * len(original), len(again)
    common = sorted(again)
    a = np.array([original[k] for k in common])
    b = np.array([again[k] for k in common])
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
    assert np.abs(a[:, 2]).max() > 1.0                       # tau really moved
    print(f'replayed controller answered {len(again)} of {len(original)} control cycles')

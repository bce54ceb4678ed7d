"""``rov run --view`` seen by a Foxglove client that no one here wrote: Foxglove's own
``@foxglove/ws-protocol`` (npm, pinned in test/foxglove/package-lock.json) driven by
test/foxglove/client.mjs under node.

- During a lockstep ``rov run --record``, the client lists the advertised channels with their
  schemas, subscribes to ``odom`` and ``controller/error`` and hands the payloads back: they
  are the recorder's bytes for the same stamps and decode (rosbags) to the same values; the
  server time and the log times are simulated time.
- A client that stops reading does not slow the lockstep run.
- A client that sends invalid JSON, an unknown binary opcode or a subscription to an unknown
  channel is answered with an error status, logged and dropped; bytes that are no WebSocket
  frame drop it too; an unsubscription of an unknown id is ignored (the SDK says nothing). The
  viewer, the other clients and the graph go on.

The client's packages are installed by the test (``npm ci`` into ``.cache/foxglove-client``,
gitignored), so a clean clone needs only node and the npm registry; without node the tests
are skipped and say so.
"""

from __future__ import annotations

import base64
import json
import logging
from pathlib import Path
import re
import shutil
import signal
import os
import subprocess
import sys
from typing import Any, Iterator

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

import harness
from rov_control.bag.writer import BagWriter
from rov_control.codec.columns import (encode_clock, encode_float64_multiarray, encode_joint_state,
                                       encode_odometry)
from rov_control.codec.msgdefs import msgdef
from rov_control.ros.bringup import NODE_MODULES
from rov_control.ros.view_node import broke_protocol, clock_ns, nearest_stamped, served

REPO = harness.REPO
CLIENT_FILES = ('package.json', 'package-lock.json', 'client.mjs')
TYPES = {'/odom': 'nav_msgs/msg/Odometry', '/controller/error': 'sensor_msgs/msg/JointState',
         '/controller/estimates': 'std_msgs/msg/Float64MultiArray',
         '/cmd_wrench': 'geometry_msgs/msg/WrenchStamped', '/clock': 'rosgraph_msgs/msg/Clock',
         '/reference': 'trajectory_msgs/msg/MultiDOFJointTrajectory'}
STORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='session')
def client_script() -> Path:
    """client.mjs with its pinned packages installed next to it (npm ci, once per lock)."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None or npm is None:
        pytest.skip('node/npm are not installed: the Foxglove client (@foxglove/ws-protocol, '
                    'an npm package) cannot run')
    source = REPO / 'test' / 'foxglove'
    cache = REPO / '.cache' / 'foxglove-client'
    cache.mkdir(parents=True, exist_ok=True)
    lock = (source / 'package-lock.json').read_bytes()
    installed = cache / 'node_modules' / '.installed-lock.json'
    for name in CLIENT_FILES:
        shutil.copyfile(source / name, cache / name)
    if not installed.exists() or installed.read_bytes() != lock:
        done = subprocess.run([npm, 'ci', '--no-audit', '--no-fund'], cwd=cache,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout + done.stderr
        installed.write_bytes(lock)
    return cache / 'client.mjs'


def client(script: Path, port: int, topics: list[str], *, count: int = 50,
           mode: str = 'normal', garbage: str = 'json',
           timeout: float = 120.0) -> subprocess.Popen:
    argv = [shutil.which('node') or 'node', str(script), '--url', f'ws://127.0.0.1:{port}',
            '--subscribe', ','.join(topics), '--count', str(count), '--mode', mode,
            '--garbage', garbage, '--timeout', str(timeout)]
    return subprocess.Popen(argv, cwd=script.parent, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def client_result(process: subprocess.Popen, timeout: float = 180.0) -> dict[str, Any]:
    out, err = process.communicate(timeout=timeout)
    assert process.returncode == 0, (out, err)
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture
def processes() -> Iterator[list[subprocess.Popen]]:
    """Processes a test starts; any still running at its end are interrupted, then killed."""
    started: list[subprocess.Popen] = []
    yield started
    for process in started:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
            try:
                process.wait(20.0)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(5.0)


def rov_run(session: harness.Session, tmp: Path, *options: str) -> subprocess.Popen:
    argv = [sys.executable, '-m', 'rov_control.cli.main', 'run', '--domain-id',
            str(session.domain_id), *options]
    log = open(tmp / 'rov_run.log', 'w')
    return subprocess.Popen(argv, env=session.env, cwd=tmp, stdout=log,
                            stderr=subprocess.STDOUT, text=True)


def plant_wall_s(log: str) -> float:
    match = re.search(r'plant: done at t = .*?misses=(\d+).*?wall_s=([0-9.]+)', log)
    assert match, log
    assert match.group(1) == '0', log
    return float(match.group(2))


def stamp_ns(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def recorded(bag: Path, topic: str) -> dict[int, tuple[bytes, Any]]:
    """stamp -> (CDR bytes, decoded message) of ``topic`` in the bag, read by rosbags."""
    out = {}
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, _, raw in reader.messages(connections=connections):
            msg = reader.deserialize(raw, connection.msgtype)
            out[stamp_ns(msg)] = (bytes(raw), msg)
    return out


def test_a_foxglove_client_sees_the_lockstep_run_as_recorded(ros_session, client_script,
                                                             processes, tmp_path):
    port, bag, steps = harness.free_port(), tmp_path / 'bag', 2000
    run = rov_run(ros_session, tmp_path, '--mode', 'lockstep', '--duration', '20', '--record',
                  str(bag), '--view', '--view-port', str(port))
    processes.append(run)
    fox = client(client_script, port, ['/odom', '/controller/error'], count=100)
    processes.append(fox)
    result = client_result(fox)
    assert run.wait(240.0) == 0, (tmp_path / 'rov_run.log').read_text()
    log = (tmp_path / 'rov_run.log').read_text()
    assert f'recorded every step ({steps})' in log, log
    channels = {c['topic']: c for c in result['channels']}
    for topic, msgtype in TYPES.items():        # advertised with the schema rosbag2 stores
        channel = channels[topic]
        assert (channel['encoding'], channel['schemaEncoding'], channel['schemaName']) == (
            'cdr', 'ros2msg', msgtype), channel
        assert channel['schema'] == msgdef(msgtype)
    for topic in ('/odom', '/controller/error'):
        bag_messages = recorded(bag, topic)
        got = result['messages'][topic]
        assert len(got) >= 100, (topic, len(got))
        stamps = [stamp_ns(STORE.deserialize_cdr(base64.b64decode(m['data']), TYPES[topic]))
                  for m in got]
        assert stamps == sorted(set(stamps))    # in order, none twice
        for item in got:
            data = base64.b64decode(item['data'])
            msg = STORE.deserialize_cdr(data, TYPES[topic])
            raw, expected = bag_messages[stamp_ns(msg)]
            assert data == raw                  # passed through, not re-encoded
            if topic == '/odom':
                for part in ('position', 'orientation'):
                    a, b = getattr(msg.pose.pose, part), getattr(expected.pose.pose, part)
                    assert [a.x, a.y, a.z] == [b.x, b.y, b.z]
                assert msg.twist.twist.linear.x == expected.twist.twist.linear.x
                assert msg.twist.twist.angular.z == expected.twist.twist.angular.z
            else:
                assert list(msg.name) == list(expected.name)
                for field in ('position', 'velocity', 'effort'):
                    assert list(getattr(msg, field)) == list(getattr(expected, field))
            assert int(item['logTime']) == stamp_ns(msg)    # a stamped message: its stamp
    assert result['times'] > 0 and 0 < int(result['lastTime']) <= 20 * 10**9, result['times']
    # the time came from the stamps: /clock (held until its first message for the lockstep
    # start) was given up, not kept as a reader of every step
    assert 0 <= log.rfind('subscribed /clock (') < log.rfind('unsubscribed /clock'), log


def test_a_client_that_stops_reading_does_not_slow_the_lockstep_run(ros_session, client_script,
                                                                    processes, tmp_path):
    """The same lockstep run, with the viewer alone and with a client subscribed to every
    stepped topic that then never reads its socket again: it ends in about the same time.
    Every message is forwarded (``--view-max-rate 0``), so the client's socket and backlog
    fill up many times over. The run alone goes before and after the stalled one, so that a
    change of the machine's load between runs is not taken for the client's doing."""
    duration = '100'            # 10,000 steps: far more than the socket buffers and backlog
    walls: dict[str, list[float]] = {'alone': [], 'stalled': []}
    for round_, case in enumerate(('alone', 'stalled', 'alone')):
        port, out = harness.free_port(), tmp_path / f'{case}{round_}'
        out.mkdir()
        run = rov_run(ros_session, out, '--mode', 'lockstep', '--duration', duration,
                      '--view', '--view-port', str(port), '--view-max-rate', '0')
        processes.append(run)
        if case == 'stalled':
            fox = client(client_script, port, ['/odom', '/controller/error', '/clock',
                                               '/controller/estimates', '/cmd_wrench'],
                         mode='stall', timeout=120)
            processes.append(fox)
            assert fox.stdout is not None
            assert json.loads(fox.stdout.readline())['stalled']
        assert run.wait(240.0) == 0, (out / 'rov_run.log').read_text()
        log = (out / 'rov_run.log').read_text()
        walls[case].append(plant_wall_s(log))
        if case == 'stalled':
            assert 'subscribed /controller/estimates' in log, log
            fox.communicate(input='', timeout=30)
    # a graph the client held up would stall for good (the run would not end); the margin is
    # the variation of a run on the shared 2 cores (+-30 %)
    assert walls['stalled'][0] < 2.0 * max(walls['alone']) + 2.0, walls


# what the SDK answers each kind of garbage with (None: nothing, the client stays)
GARBAGE_STATUS = {'json': 'Invalid message: key must be a string at line 1 column 2',
                  'channel': 'Unknown channel ID: 424242',
                  'opcode': 'Invalid message: Unknown binary opcode 127',
                  'frame': None, 'unsubscribe': None}
GARBAGE_LOG = {'json': r'dropped client 127\.0\.0\.1:\d+: key must be a string',
               'channel': r'dropped client 127\.0\.0\.1:\d+: subscribe to unknown channel: 424242',
               'opcode': r'dropped client 127\.0\.0\.1:\d+: Unknown binary opcode 127',
               'frame': r'foxglove: Error receiving from client 127\.0\.0\.1:\d+: WebSocket '
                        r'protocol error'}


def test_a_client_that_breaks_the_protocol_is_dropped_and_the_rest_go_on(
        ros_session, client_script, processes, tmp_path):
    port = harness.free_port()
    run = rov_run(ros_session, tmp_path, '--mode', 'realtime', '--view', '--view-port',
                  str(port), '--namespace', 'viewbad')
    processes.append(run)
    watcher = client(client_script, port, ['/viewbad/controller/error'], count=10 ** 9,
                     timeout=170)
    processes.append(watcher)
    results = {}
    for kind in GARBAGE_STATUS:
        bad = client(client_script, port, ['/viewbad/odom'], count=200, mode='garbage',
                     garbage=kind)
        processes.append(bad)
        results[kind] = client_result(bad)
    for kind, status in GARBAGE_STATUS.items():
        result = results[kind]
        statuses = [s['message'] for s in result['statuses']]
        if status is None:
            assert statuses == [], (kind, statuses)
        else:
            assert statuses == [status], (kind, statuses)   # told why, before the drop
        if kind == 'unsubscribe':
            assert result['closed'] is None and result['afterGarbage'] == 200, result
        else:
            assert result['closed'] is not None, (kind, result['closed'])
            assert result['afterGarbage'] < 200, (kind, result['afterGarbage'])
    good = client(client_script, port, ['/viewbad/odom', '/viewbad/controller/error'],
                  count=20)
    processes.append(good)
    assert all(len(v) >= 20 for v in client_result(good)['messages'].values())
    assert watcher.poll() is None               # the first client was served throughout
    watcher.stdin.close()
    watcher.send_signal(signal.SIGTERM)
    assert run.poll() is None                   # the graph goes on
    run.send_signal(signal.SIGINT)
    assert run.wait(30.0) == 130
    log = (tmp_path / 'rov_run.log').read_text()
    assert 'exit status reference=0, controller=0, view=0, plant=0' in log, log
    for kind, line in GARBAGE_LOG.items():
        assert re.search(line, log), (kind, log)
    assert log.count('[viewbad.view]: dropped client') == 3, log


def _record(name: str, level: int, text: str) -> logging.LogRecord:
    return logging.LogRecord(name, level, 'x.rs', 1, text, None, None)


def test_the_sdk_errors_that_name_a_client_breaking_the_protocol():
    client = 'foxglove.websocket.connected_client'
    assert broke_protocol(_record(client, logging.ERROR, 'Invalid message from 127.0.0.1:4000: '
                                  'key must be a string')) == ('127.0.0.1:4000',
                                                               'key must be a string')
    assert broke_protocol(_record(client, logging.ERROR, 'Client [::1]:81 attempted to subscribe '
                                  'to unknown channel: 7')) == (
        '[::1]:81', 'subscribe to unknown channel: 7')
    for name, level, text in [
            (client, logging.DEBUG, 'Client 127.0.0.1:4000 subscribed to channel 1'),
            (client, logging.WARNING, 'Invalid message from 127.0.0.1:4000: x'),
            ('elsewhere', logging.ERROR, 'Invalid message from 127.0.0.1:4000: x'),
            (client + '.poller', logging.ERROR, 'Error receiving from client 127.0.0.1:4000')]:
        assert broke_protocol(_record(name, level, text)) is None, text


def test_a_subscription_to_a_channel_just_advertised_is_not_a_reason_to_drop(
        ros_session, monkeypatch):
    """foxglove-sdk 0.30.3 advertises a channel a moment before it takes subscriptions to it:
    "unknown channel" for an id the viewer has is that race (the client stays); for an id it
    never had, the client broke the protocol (its connection is shut down)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from rov_control.ros import view_node

    shut: list[str] = []
    monkeypatch.setattr(view_node, 'shutdown_connection',
                        lambda port, peer: shut.append(peer) or True)
    context = Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        node = view_node.ViewNode(context=context, parameter_overrides=[
            Parameter('port', value=0), Parameter('nice', value=0),
            Parameter('topic_types', value=['/odom=nav_msgs/msg/Odometry'])])
        try:
            known = node._channels['/odom'].id()
            node._drop('127.0.0.1:1001', f'subscribe to unknown channel: {known}')
            assert shut == []
            node._drop('127.0.0.1:1002', f'subscribe to unknown channel: {known + 1000}')
            node._drop('127.0.0.1:1003', 'key must be a string at line 1 column 2')
            assert shut == ['127.0.0.1:1002', '127.0.0.1:1003']
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_what_is_served_and_the_clock_decoding():
    assert served('/rov1/odom', '/rov1', set()) and served('/clock', '/rov1', set())
    assert not served('/rov2/odom', '/rov1', set())
    assert served('/rov2/odom', '/', set())                 # the root: every topic
    assert served('/a', '/rov1', {'/a'}) and not served('/rov1/odom', '/rov1', {'/a'})
    logs = np.array([5_000_000_000, 12_345_678_901], dtype=np.int64)
    assert [clock_ns(bytes(b)) for b in encode_clock(logs)] == list(logs)
    assert clock_ns(b'\x00\x01\x00\x00') is None


def test_view_is_an_executable_and_a_node_module():
    assert "'view = rov_control.ros.entry:view'" in (REPO / 'setup.py').read_text()
    assert 'rov_control.ros.view_node' in NODE_MODULES     # started with the stop handler


def replay_to_client(session: harness.Session, script: Path,
                     processes: list[subprocess.Popen], bag: Path, topic: str,
                     count: int) -> tuple[dict[str, Any], str]:
    """``rov replay BAG --view`` (every message forwarded) to a client of ``topic`` until it
    has ``count`` messages: (the client's result, the replay's output; it exited 0)."""
    port = harness.free_port()
    replay = subprocess.Popen(
        [sys.executable, '-m', 'rov_control.cli.main', 'replay', str(bag), '--view',
         '--view-port', str(port), '--view-max-rate', '0', '--delay', '3'],
        env=session.env, cwd=bag.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    processes.append(replay)
    fox = client(script, port, [topic], count=count)
    processes.append(fox)
    result = client_result(fox)
    out, _ = replay.communicate(timeout=60)
    assert replay.returncode == 0, out
    return result, out


def test_rov_replay_view_serves_the_bag_in_its_time(ros_session, client_script, processes,
                                                    tmp_path):
    """``rov replay BAG --view``: the bag's topics to a Foxglove client, the log times and the
    server time from the bag's /clock."""
    n, t0 = 200, 5_000_000_000
    logs = t0 + np.arange(n, dtype=np.int64) * 10_000_000
    zeros = np.zeros((n, 3))
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/syn/odom', 'nav_msgs/msg/Odometry')
        writer.write_block('/syn/odom', logs, encode_odometry(
            logs, 'odom_ned', 'base_link_fsd', zeros, np.tile([0.0, 0.0, 0.0, 1.0], (n, 1)),
            zeros, zeros))
        writer.add_topic('/clock', 'rosgraph_msgs/msg/Clock')
        writer.write_block('/clock', logs, encode_clock(logs))
    result, out = replay_to_client(ros_session, client_script, processes, bag, '/syn/odom',
                                   n // 2)
    got = result['messages']['/syn/odom']
    assert len(got) >= n // 2
    # the log time is the latest /clock, i.e. the stamp of the odometry of the same step or
    # of the one before; 0 for an odometry replayed before the first /clock (the first one)
    for k, item in enumerate(got):
        msg = STORE.deserialize_cdr(base64.b64decode(item['data']), 'nav_msgs/msg/Odometry')
        if k == 0 and int(item['logTime']) == 0:
            continue
        assert 0 <= stamp_ns(msg) - int(item['logTime']) <= 10_000_000, item['logTime']
    assert result['times'] > 0 and t0 <= int(result['lastTime']) <= logs[-1]
    assert 'replay done: 400 messages' in out, out


def test_a_topic_without_a_stamp_is_served_in_the_time_of_its_stamped_sibling(
        ros_session, client_script, processes, tmp_path):
    """A replay without /clock, a client watching only the estimates (no Header): their log
    times are the stamps of the controller's error of the same steps (read for that), not
    the wall clock."""
    n, t0, dt = 300, 2_000_000_000, 10_000_000
    logs = t0 + np.arange(n, dtype=np.int64) * dt
    dofs = ('surge', 'sway', 'heave', 'yaw')
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.add_topic('/pd/controller/error', 'sensor_msgs/msg/JointState')
        writer.write_block('/pd/controller/error', logs, encode_joint_state(
            logs, 'base_link_fsd', dofs, np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 4))))
        writer.add_topic('/pd/controller/estimates', 'std_msgs/msg/Float64MultiArray')
        steps = np.broadcast_to(np.arange(n, dtype=float)[:, None, None], (n, 4, 3))
        writer.write_block('/pd/controller/estimates', logs + 1,
                           encode_float64_multiarray(steps))
    result, out = replay_to_client(ros_session, client_script, processes, bag,
                                   '/pd/controller/estimates', n // 2)
    got = result['messages']['/pd/controller/estimates']
    assert len(got) >= n // 2
    late = []
    for item in got[1:]:                        # the first may come before any error
        k = int(STORE.deserialize_cdr(base64.b64decode(item['data']),
                                      'std_msgs/msg/Float64MultiArray').data[0])
        late.append((int(item['logTime']) - int(logs[k])) // dt)
    assert late and all(0 <= d <= 1 for d in late), late   # this step's stamp or the last
    assert 'subscribed /pd/controller/error' in out, out


def test_the_stamped_topic_nearest_an_unstamped_one():
    stamped = {'/pd/controller/error', '/pd/odom', '/el/controller/error', '/odom'}
    assert nearest_stamped('/pd/controller/estimates', stamped) == '/pd/controller/error'
    assert nearest_stamped('/pd/status', stamped) == '/pd/controller/error'
    assert nearest_stamped('/controller/estimates', {'/controller/error', '/odom'}) == (
        '/controller/error')
    assert nearest_stamped('/rov9/controller/estimates', stamped) is None
    assert nearest_stamped('/estimates', {'/odom', '/cmd_wrench'}) == '/cmd_wrench'
    assert nearest_stamped('/estimates', set()) is None


def test_the_view_parameter_file_lists_every_parameter_with_its_type():
    from rov_control.cli.view import TOPIC_TYPES
    from rov_control.ros.param_files import read_parameter_file
    from rov_control.ros.view_node import parameter_specs

    path = REPO / 'config' / 'foxglove' / 'view.yaml'
    values = read_parameter_file(path, 'view')
    specs = {spec.name: spec for spec in parameter_specs()}
    commented = {'topics', 'subscribe'}             # empty lists: explained in a comment
    assert set(values) == set(specs) - commented
    assert all(f'# {name}: []' in path.read_text() for name in commented)
    for name, value in values.items():
        assert type(value) is type(specs[name].default) or (
            isinstance(value, list) and isinstance(specs[name].default, list)), name
        if not isinstance(value, list):
            assert value == specs[name].default, name
    assert values['topic_types'] == list(TOPIC_TYPES)


def test_the_viewer_lowers_every_thread_of_its_process():
    """Niceness is per thread on Linux: ``renice`` lowers the threads that already run (as
    rclpy's DDS threads do when the node starts) and those started after it."""
    code = """
import threading
from pathlib import Path
from rov_control.ros.view_node import renice
stop = threading.Event()
before = [threading.Thread(target=stop.wait) for _ in range(3)]
for t in before:
    t.start()
renice(5)
after = threading.Thread(target=stop.wait)
after.start()
print(sorted({int(p.joinpath('stat').read_text().rsplit(')', 1)[1].split()[16])
              for p in Path('/proc/self/task').iterdir()}))
stop.set()
"""
    base = os.getpriority(os.PRIO_PROCESS, 0)
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, check=True).stdout
    assert out.strip() == f'[{min(19, base + 5)}]', out


def layout_topics(tree: Any) -> set[str]:
    """The topics a layout reads: its plots' message paths and its 3-D panels' topics (not
    the topics a 3-D panel publishes to)."""
    found: set[str] = set()
    if isinstance(tree, dict):
        for key, value in tree.items():
            if key == 'publish':
                continue
            if key == 'value' and isinstance(value, str) and value.startswith('/'):
                found.add(value.split('.')[0])
            elif key == 'topics' and isinstance(value, dict):
                found.update(value)
            else:
                found |= layout_topics(value)
    elif isinstance(tree, list):
        for item in tree:
            found |= layout_topics(item)
    return found


def test_a_vehicle_view_advertises_every_topic_of_the_bluerov2_layout():
    from rov_control.bag.export import VEHICLE_TOPICS
    from rov_control.cli.run_vehicle import THRUSTER_TOPICS
    from rov_control.cli.view import view_parameters

    layout = json.loads((REPO / 'config' / 'foxglove' / 'bluerov2.json').read_text())
    wanted = layout_topics(layout)
    assert {'/odom', '/cmd_wrench', '/thrusters/setpoint', '/thrusters/thrust'} <= wanted
    for vehicle in (False, True):
        types = dict(entry.split('=') for entry in view_parameters(
            '127.0.0.1', 0, vehicle=vehicle)['topic_types'])
        advertised = {'/' + name.lstrip('/'): kind for name, kind in types.items()}
        assert (wanted <= set(advertised)) is vehicle, wanted - set(advertised)
    for topic in wanted:                        # the vehicle's types, as its bags have them
        assert advertised[topic] == VEHICLE_TOPICS[topic.lstrip('/')]
    assert {name: types[name] for name in THRUSTER_TOPICS} == THRUSTER_TOPICS


def test_a_foxglove_client_sees_the_vehicles_thrusters_and_six_dof_wrench(
        ros_session, client_script, processes, tmp_path):
    """rov run --vehicle-file --view in lockstep: the client subscribes to the thrusters'
    topics and cmd_wrench before the run starts and gets the eight thrusters by name and a
    wrench whose roll and pitch moments are not zero (the scenario starts tilted)."""
    from rov_sim.vehicle import load_vehicle

    vehicle_file = REPO / 'config' / 'vehicles' / 'bluerov2_heavy.yaml'
    names = list(load_vehicle(vehicle_file).thruster_names)
    port = harness.free_port()
    run = rov_run(ros_session, tmp_path, '--vehicle-file', str(vehicle_file), '--mode',
                  'lockstep', '--duration', '5', '--view', '--view-port', str(port),
                  '--view-max-rate', '0')
    processes.append(run)
    topics = ['/thrusters/setpoint', '/thrusters/thrust', '/cmd_wrench']
    fox = client(client_script, port, topics, count=50)
    processes.append(fox)
    result = client_result(fox)
    assert run.wait(240.0) == 0, (tmp_path / 'rov_run.log').read_text()
    channels = {c['topic']: c for c in result['channels']}
    for topic in topics:
        msgtype = 'geometry_msgs/msg/WrenchStamped' if topic == '/cmd_wrench' else (
            'sensor_msgs/msg/JointState')
        assert channels[topic]['schemaName'] == msgtype
        assert len(result['messages'][topic]) >= 50, topic
    moments = []
    for item in result['messages']['/cmd_wrench']:
        msg = STORE.deserialize_cdr(base64.b64decode(item['data']),
                                    'geometry_msgs/msg/WrenchStamped')
        moments.append((msg.wrench.torque.x, msg.wrench.torque.y))
    assert np.any(np.abs(moments) > 0)
    for topic in ('/thrusters/setpoint', '/thrusters/thrust'):
        msg = STORE.deserialize_cdr(base64.b64decode(result['messages'][topic][-1]['data']),
                                    'sensor_msgs/msg/JointState')
        assert list(msg.name) == names and len(msg.effort) == len(names)

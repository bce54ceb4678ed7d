"""``rov run``: starts the graph, forwards Ctrl-C, and leaves no process behind."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

import harness
import pytest
from rclpy.qos import ReliabilityPolicy


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def test_rov_run_forwards_ctrl_c_and_stops_every_child(ros_session, probe, tmp_path):
    ns = 'run_cli'
    odom = probe.collect(Odometry, f'/{ns}/odom', harness.BEST_EFFORT)
    errors = probe.collect(JointState, f'/{ns}/controller/error', harness.BEST_EFFORT)
    log = tmp_path / 'rov_run.log'
    with open(log, 'wb') as out:
        run = subprocess.Popen(
            [sys.executable, '-c', 'import sys; from rov_control.cli.main import main; '
             'sys.exit(main())', 'run', '--mode', 'realtime', '--namespace', ns,
             '--record', str(tmp_path / 'bag'), '--domain-id', str(ros_session.domain_id)],
            env=ros_session.env, cwd=harness.REPO, stdout=out, stderr=subprocess.STDOUT)
        try:
            probe.wait_for_messages(errors, 50, 30.0, 'control cycles from rov run')
            assert odom
            for topic in ('odom', 'cmd_wrench', 'controller/error'):   # the realtime loop
                [offered] = probe.node.get_publishers_info_by_topic(f'/{ns}/{topic}')
                assert offered.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT, topic
            pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', log.read_text())]
            assert len(pids) == 4 and all(_alive(p) for p in pids)
            run.send_signal(signal.SIGINT)                      # Ctrl-C
            assert run.wait(20.0) == 130, log.read_text()
        finally:
            if run.poll() is None:
                os.kill(run.pid, signal.SIGKILL)
                run.wait(5.0)
    text = log.read_text()
    assert 'exit status reference=0, controller=0, recorder=0, plant=0' in text, text
    assert not any(_alive(p) for p in pids)
    counts = _distinct_stamps(tmp_path / 'bag')     # best effort recorded, read by rosbags
    for topic in ('odom', 'cmd_wrench', 'controller/error', 'controller/estimates'):
        assert counts[f'/{ns}/{topic}'] > 0, (topic, counts)


def _distinct_stamps(bag):
    """Per topic: distinct header stamps (message count for unstamped types), read by rosbags."""
    from rosbags.highlevel import AnyReader
    counts = {}
    with AnyReader([bag]) as reader:
        for conn in reader.connections:
            stamps = set()
            n = 0
            for _, _, raw in reader.messages(connections=[conn]):
                msg = reader.deserialize(raw, conn.msgtype)
                stamp = getattr(getattr(msg, 'header', None), 'stamp', None) or getattr(
                    msg, 'clock', None)
                n += 1
                if stamp is not None:
                    stamps.add((stamp.sec, stamp.nanosec))
            counts[conn.topic] = len(stamps) if stamps else n
    return counts


@pytest.mark.parametrize('ns,hog', [('rec1', False), ('', False), ('rec1', True)],
                         ids=['namespace', 'root', 'namespace-under-load'])
def test_rov_run_record_keeps_every_step(ros_session, tmp_path, ns, hog):
    """Lockstep ``rov run --record``: exit 0 only with every step of every topic in the bag
    (counted here by rosbags, not by the project's reader), logged in simulated time."""
    duration, rate = 5.0, 100.0
    n = int(duration * rate)
    bag = tmp_path / 'bag'
    hogs = [subprocess.Popen([sys.executable, '-c', 'while 1: pass'])] if hog else []
    try:
        argv = [sys.executable, '-m', 'rov_control.cli.main', 'run', '--mode', 'lockstep',
                '--duration', str(duration), '--record', str(bag),
                '--domain-id', str(ros_session.domain_id)] + (['--namespace', ns] if ns else [])
        done = subprocess.run(argv, env=ros_session.env, cwd=tmp_path, capture_output=True,
                              text=True, timeout=240)
    finally:
        for process in hogs:
            process.kill()
            process.wait(10.0)
    assert done.returncode == 0, done.stderr
    assert f'recorded every step ({n})' in done.stderr, done.stderr
    prefix = f'/{ns}' if ns else ''
    counts = _distinct_stamps(bag)
    for topic in ('odom', 'cmd_wrench', 'controller/error', 'controller/estimates'):
        assert counts[f'{prefix}/{topic}'] == n, (topic, counts)
    assert counts['/clock'] == n, counts
    assert counts[f'{prefix}/reference'] >= 1
    info = subprocess.run([sys.executable, '-m', 'rov_control.cli.main', 'bag', 'info',
                           str(bag)], env=ros_session.env, capture_output=True, text=True,
                          timeout=60)
    assert info.returncode == 0, info.stderr
    span = re.search(r'[Dd]uration[^0-9]*([0-9.]+)', info.stdout)
    assert span and abs(float(span.group(1)) - (duration - 1.0 / rate)) < 0.05, info.stdout


def test_rov_run_names_what_did_not_come_up(ros_session, tmp_path):
    """A node that hangs before it comes up (SIGSTOP at once: no CPU, no publishers) ends the
    run with status 1 once no process has worked for --discovery-timeout, naming what did not
    appear (never a hang, never a plant started on an incomplete graph). A node that works
    meanwhile extends the wait instead: test_startup_waits."""
    process = subprocess.Popen(
        [sys.executable, '-m', 'rov_control.cli.main', 'run', '--mode', 'lockstep',
         '--duration', '1', '--discovery-timeout', '0.2', '--namespace', 'slow',
         '--domain-id', str(ros_session.domain_id)],
        env=ros_session.env, cwd=tmp_path, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    lines = []
    try:
        assert process.stderr is not None
        for line in process.stderr:            # event driven: each line
            lines.append(line)
            match = re.search(r'started controller \(pid (\d+)', line)
            if match:
                os.kill(int(match.group(1)), signal.SIGSTOP)
                break
        rest = process.communicate(timeout=120)[1]
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()
    text = ''.join(lines) + rest
    assert process.returncode == 1, text
    assert 'no process busy for 0.2 s' in text, text
    assert 'publisher(s) of /slow/cmd_wrench' in text, text
    assert 'started plant' not in text

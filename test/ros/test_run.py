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


def _alive(pid: int) -> bool:
    try:
        with open(f'/proc/{pid}/stat') as f:
            return f.read().rsplit(')', 1)[1].split()[0] != 'Z'
    except OSError:
        return False


def test_rov_run_forwards_ctrl_c_and_stops_every_child(ros_session, probe, tmp_path):
    ns = 'run_cli'
    odom = probe.collect(Odometry, f'/{ns}/odom', 100)
    errors = probe.collect(JointState, f'/{ns}/controller/error', 100)
    log = tmp_path / 'rov_run.log'
    with open(log, 'wb') as out:
        run = subprocess.Popen(
            [sys.executable, '-c', 'import sys; from rov_control.cli.main import main; '
             'sys.exit(main())', 'run', '--mode', 'realtime', '--namespace', ns,
             '--domain-id', str(ros_session.domain_id)],
            env=ros_session.env, cwd=harness.REPO, stdout=out, stderr=subprocess.STDOUT)
        try:
            probe.wait_for_messages(errors, 50, 30.0, 'control cycles from rov run')
            assert odom
            pids = [int(p) for p in re.findall(r'\(pid (\d+)\)', log.read_text())]
            assert len(pids) == 3 and all(_alive(p) for p in pids)
            run.send_signal(signal.SIGINT)                      # Ctrl-C
            assert run.wait(20.0) == 130, log.read_text()
        finally:
            if run.poll() is None:
                os.kill(run.pid, signal.SIGKILL)
                run.wait(5.0)
    text = log.read_text()
    assert 'exit status reference=0, controller=0, plant=0' in text, text
    assert not any(_alive(p) for p in pids)

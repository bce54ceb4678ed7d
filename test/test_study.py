"""``rov study`` end to end: offline (full duration, one DOF), ROS (short), and Ctrl-C.

- Offline, the whole 600 s of section4.yaml on surge: every claim of Section 4 and of the
  conclusion is in the report's table, with one row for the DOF, and PASSes (the same criteria
  as test/core/test_paper_claims.py, on the data the report reads back from the bags).
- ROS, 10 s of two laws on surge: each law a vehicle (plant, controller, reference, recorder)
  of the fleet the study hosts in processes of its own; 10 s is shorter than the three 60 s
  analysis windows the claims need, so every row must say N/A with that reason; the bags are
  complete and agree with the offline simulator to 1e-9.
- A host that hangs (SIGSTOP) is named within a bounded time: exit 2, no process left.
- SIGINT while the fleet runs: exit status 130, every process the study started is gone
  (by PID) and no Fast DDS shared-memory file it created is left in /dev/shm.
"""

from __future__ import annotations

from contextlib import contextmanager
import json
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time
from typing import Iterator

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / 'ros'))

import harness  # noqa: E402
from rov_control.ros import bringup  # noqa: E402
from rov_control.analysis.claims import PASS  # noqa: E402
from rov_control.core.laws import LAW_KEYS  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CLAIM_KEYS = ['pd_bounded', 'pd_lasting', 'pid_bounded', 'pid_lasting', 'pid_offset',
              'el_zero', 'nl_dv', 'nl_dx', 'ael_dv', 'ael_psi', 'ael_dx', 'anl_dv', 'anl_psi',
              'anl_dx', 'eanl_dv', 'eanl_psi', 'eanl_dx', 'fixed_vs_pd', 'adaptive_conclusion',
              'eanl_conclusion', 'model_based_vs_pd', 'model_based_vs_pid']
MIN_FIGURE_BYTES = 20_000


def study(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run([sys.executable, '-m', 'rov_control.cli.main', 'study', *args],
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=timeout)


def table_rows(report: str) -> list[list[str]]:
    """The claims table's rows as cells (escaped pipes kept inside their cell)."""
    section = report.split('## Claims of Section 4', 1)[1].split('**Justifications', 1)[0]
    rows = []
    for line in section.splitlines():
        if line.startswith('| ') and not line.startswith('| # ') and '---' not in line:
            cells = [c.strip().replace('\\|', '|')
                     for c in re.split(r'(?<!\\)\|', line.strip())[1:-1]]
            rows.append(cells)
    return rows


def check_figures(out: Path, laws: list[str], dofs: list[str]) -> None:
    for law in laws:
        kind = 'estimates' if law in ('ael', 'anl', 'eanl') else 'errors'
        for dof in dofs:
            figure = out / 'figures' / f'{law}_{dof}_{kind}.png'
            assert figure.stat().st_size > MIN_FIGURE_BYTES, figure
            assert f'(figures/{figure.name})' in (out / 'report.md').read_text()
    assert (out / 'figures' / 'comparison.png').stat().st_size > MIN_FIGURE_BYTES


def test_offline_study_reproduces_every_claim(tmp_path: Path) -> None:
    out = tmp_path / 'study'
    done = study('--offline', '--out', str(out), '--dofs', 'surge')
    assert done.returncode == 0, done.stderr
    # Progress names the laws, the DOF and the simulated seconds.
    assert re.search(r'offline eanl \[surge\]: t = 600 / 600 s', done.stderr), done.stderr
    results = json.loads((out / 'results.json').read_text())
    assert [c['key'] for c in results['claims']] == CLAIM_KEYS
    rows = table_rows((out / 'report.md').read_text())
    assert len(rows) == len(CLAIM_KEYS)                 # one row per claim on the one DOF
    for (number, statement, source, dof, measured, threshold, verdict), claim in zip(
            rows, results['claims']):
        assert statement == claim['statement'] and dof == 'surge'
        assert source and measured and threshold
        assert verdict == f'**{PASS}**', (statement, measured, threshold)
    assert [c['verdict'] for c in results['claims']] == [PASS] * len(CLAIM_KEYS)
    assert results['ros_vs_offline'] is None            # no ROS run in this directory
    check_figures(out, results['laws'], ['surge'])
    for law in results['laws']:
        assert (out / 'offline' / law / 'metadata.yaml').is_file()
    # The ranking puts the baselines PD and PID last in tracking, as the claims imply.
    assert {row['law'] for row in results['ranking']['surge']['tracking'][-2:]} == {'pd', 'pid'}
    # An existing study is not overwritten without --overwrite.
    again = study('--offline', '--out', str(out), '--dofs', 'surge', '--duration', '1')
    assert again.returncode == 2 and '--overwrite' in again.stderr


def test_ros_study_records_one_bag_per_law_equal_to_offline(tmp_path: Path) -> None:
    out = tmp_path / 'study'
    done = study('--out', str(out), '--duration', '10', '--laws', 'el', 'anl', '--dofs',
                 'surge')
    assert done.returncode == 0, done.stderr
    started = re.findall(r'ros: started host\d \(pid \d+\) for (.*)', done.stderr)
    assert sorted(', '.join(started).split(', ')) == ['anl', 'el'], done.stderr
    for law in ('el', 'anl'):
        assert re.search(rf'ros {law} \[surge\]: t = +[0-9.]+ / 10 s simulated', done.stderr)
        assert (out / 'bags' / law / 'metadata.yaml').is_file()
        assert (out / 'params' / law / 'controller.yaml').is_file()
    results = json.loads((out / 'results.json').read_text())
    assert results['source'] == 'ros'
    assert set(results['ros_runs']) == {'el', 'anl'}
    comparison = results['ros_vs_offline']
    assert set(comparison['per_law']) == {'el', 'anl'}
    assert comparison['max_difference'] < 1e-9
    assert comparison['per_law']['anl']['psi_hat'] < 1e-9
    report = (out / 'report.md').read_text()
    assert 'Largest |ROS − offline|' in report
    rows = table_rows(report)
    assert len(rows) == len(CLAIM_KEYS)
    for row in rows:
        # 10 s is less than three 60 s windows (or a law of the claim was not run): N/A.
        assert row[-1] == 'N/A', row
        assert 'needs 3 windows' in row[4] or 'not in this study' in row[4] or (
            row[1].startswith('The ')), row
    check_figures(out, ['el', 'anl'], ['surge'])
    # --offline in the same directory keeps the ROS bags and compares with them.
    offline = study('--offline', '--overwrite', '--out', str(out), '--duration', '10',
                    '--laws', 'el', 'anl', '--dofs', 'surge')
    assert offline.returncode == 0, offline.stderr
    results = json.loads((out / 'results.json').read_text())
    assert results['source'] == 'offline'
    assert set(results['ros_vs_offline']['per_law']) == {'el', 'anl'}
    assert results['ros_vs_offline']['max_difference'] < 1e-9


def test_the_main_job_bring_up_at_60_s(tmp_path: Path) -> None:
    """``make demo``'s own process graph (seven laws, four DOFs, the default number of fleet
    hosts) at 60 s instead of 600 s: the class of failure where a vehicle that is still running
    loses its transport when another finishes shows here, not only in ``make demo``."""
    out = tmp_path / 'study'
    done = study('--out', str(out), '--duration', '60', '--overwrite', timeout=600.0)
    assert done.returncode == 0, done.stderr
    results = json.loads((out / 'results.json').read_text())
    assert results['source'] == 'ros'
    assert set(results['ros_runs']) == set(LAW_KEYS)
    assert results['ros_vs_offline']['max_difference'] < 1e-9
    logs = ''.join(p.read_text() for p in (out / 'logs').glob('host*.log'))
    for law in results['ros_runs']:
        assert re.search(rf'\[{law}\.recorder\]: complete: .*6000/6000', logs), logs
    assert 'claims PASS' in done.stderr


Running = tuple[subprocess.Popen[str], list[str], dict[int, str | None]]


@contextmanager
def running_study(out: Path, *prefix: str) -> Iterator[Running]:
    """``rov study`` of el on surge for 600 s (``prefix``: how Python runs it), in a process
    group of its own, read until its host simulates: (the process, its lines so far, the pids of
    the processes it started with their start times). Killed at the end if still running."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    process = subprocess.Popen(
        [sys.executable, *(prefix or ('-m', 'rov_control.cli.main')), 'study', '--out', str(out),
         '--duration', '600', '--laws', 'el', '--dofs', 'surge'],
        cwd=REPO, env=env, stderr=subprocess.PIPE, text=True, start_new_session=True)
    pids: dict[int, str | None] = {}
    lines = []
    try:
        assert process.stderr is not None
        deadline = time.monotonic() + 120.0
        for line in process.stderr:            # event driven: each progress line
            lines.append(line)
            match = re.search(r'started \w+ \(pid (\d+)', line)
            if match:
                pid = int(match.group(1))
                pids[pid] = harness.process_start_time(pid)
            if pids and re.search(r'ros el \[surge\]: t = +[0-9.]+ / 600 s simulated', line):
                break
            assert time.monotonic() < deadline, ''.join(lines)
        else:
            pytest.fail('the study ended before it was interrupted:\n' + ''.join(lines))
        yield process, lines, pids
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def test_ctrl_c_stops_every_process_and_leaves_no_shared_memory(tmp_path: Path) -> None:
    shm_before = bringup.shm_files()
    with running_study(tmp_path / 's') as (process, lines, pids):
        ours = bringup.shm_files_in_use(set(pids) | {process.pid})
        assert ours                            # Fast DDS does use shared memory here
        process.send_signal(signal.SIGINT)
        rest = process.communicate(timeout=30.0)[1]
    assert process.returncode == 130, ''.join(lines) + rest
    assert 'interrupted' in rest
    assert all(started is not None for started in pids.values()), pids
    assert not [pid for pid, started in pids.items() if harness.process_start_time(pid) == started]
    # Of the files the study's processes used, none is left behind (other programs running
    # meanwhile may share a file, e.g. a port lock: those still in use are theirs).
    left = (bringup.shm_files() - shm_before) & ours
    assert not (left - bringup.shm_files_in_use()), left


STALL_S = 5.0               # [s] the study's STALL_TIMEOUT in the next test (60 s by default)
STOP_BOUND_S = 10.0 + 2.0   # [s] Fleet.close(): SIGINT, then SIGTERM after 10 s, SIGKILL after 2
STALLED_STUDY = ('import sys\nfrom rov_control.analysis import study_ros\n'
                 f'study_ros.STALL_TIMEOUT = {STALL_S}\n'
                 'from rov_control.cli.main import main\nsys.exit(main(sys.argv[1:]))')


def test_a_host_that_hangs_is_named_within_a_bounded_time(tmp_path: Path) -> None:
    """A host stopped mid-run (SIGSTOP: no CPU, no simulated time, no bag growing) ends the
    study after STALL_TIMEOUT and the shutdown's bounds, naming the host and its law."""
    with running_study(tmp_path / 's', '-c', STALLED_STUDY) as (process, lines, pids):
        (host, started), = pids.items()
        os.kill(host, signal.SIGSTOP)
        stopped = time.monotonic()
        rest = process.communicate(timeout=STALL_S + STOP_BOUND_S + 60.0)[1]
        elapsed = time.monotonic() - stopped
    assert process.returncode == 2, ''.join(lines) + rest
    assert re.search(rf'ros el: host1 \(pid {host}\) no progress for {STALL_S:g} s', rest), rest
    assert STALL_S < elapsed < STALL_S + STOP_BOUND_S + 20.0, (elapsed, rest)
    assert harness.process_start_time(host) != started      # gone, not left stopped

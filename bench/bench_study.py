"""The main job's benchmark (``make bench``; not a test): ``rov study`` beside the bare pair.

Machines of one kind differ (one here has been twice as slow per DDS message as another), so
the study's figures are given beside a baseline measured in the same run: the bare rclpy pair
in lockstep (a bare plant and a bare responder, :func:`bench.bench_nodes.lockstep_run`),
before and after the study. The study is ``make demo``'s command, ``rov study --out DIR``:

- its wall time (the whole command, from start to the report) and the ROS phase's;
- the fleet's aggregate steps/s (every law's steps over the ROS phase's wall time), and that
  over the bare pair's lockstep steps/s: a slower machine shows as a ratio, not as a surprise.

``--cold``: the study starts with an empty ``NUMBA_CACHE_DIR`` (the newcomer's first run: every
kernel compiled), ``--hogs N``: N busy loops compete for the cores meanwhile.

Usage: ``python -m bench.bench_study [--duration S] [--cold] [--hogs N] [--jobs N]
[--json out.json]``; ``--bare-only`` prints the bare pair's steps/s alone.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / 'test' / 'ros')]

import harness  # noqa: E402
from bench.bench_nodes import lockstep_run  # noqa: E402
from bench.machine import cpu_times, steal_pct  # noqa: E402

BARE_STEPS = 10000
BARE_ROUNDS = 3               # of --bare-only, whose median it prints


def bare_pair(session: harness.Session, probe: harness.Probe, label: str) -> float:
    result = lockstep_run(session, probe, f'bench_study_{label}', 'bare-pair', BARE_STEPS)
    return float(result['steps_per_s'])


def busy_loops(count: int) -> list[subprocess.Popen[bytes]]:
    return [subprocess.Popen([sys.executable, '-c', 'while True: pass'])
            for _ in range(count)]


def study(out: Path, duration: float | None, cold: bool, jobs: int | None) -> dict[str, Any]:
    """``rov study`` as ``make demo`` runs it; its timings and the fleet's steps/s."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    env.pop('ROS_DOMAIN_ID', None)
    if cold:
        env['NUMBA_CACHE_DIR'] = tempfile.mkdtemp(prefix='rov_bench_numba_')
    argv = [sys.executable, '-m', 'rov_control.cli.main', 'study', '--out', str(out),
            '--overwrite'] + ([] if duration is None else ['--duration', f'{duration:g}']) + (
                [] if jobs is None else ['--jobs', str(jobs)])
    before = cpu_times()
    start = time.monotonic()
    done = subprocess.run(argv, env=env, cwd=REPO, capture_output=True, text=True)
    wall = time.monotonic() - start
    steal = steal_pct(before, cpu_times())
    if done.returncode != 0:
        raise SystemExit(f'rov study failed ({done.returncode}):\n{done.stderr[-3000:]}')
    results = json.loads((out / 'results.json').read_text())
    timing = results['timing_s']
    steps = sum(run['steps'] for run in results['ros_runs'].values())
    return {'wall_s': wall, 'ros_s': timing['ros_s'], 'total_s': timing['total_s'],
            'laws': len(results['ros_runs']), 'steps': steps,
            'steps_per_s': steps / timing['ros_s'], 'steal_pct': steal,
            'claims': done.stderr.strip().splitlines()[-1]}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration', type=float, default=None,
                        help="simulated seconds per law (default: the scenario's 600)")
    parser.add_argument('--cold', action='store_true', help='start from an empty numba cache')
    parser.add_argument('--hogs', type=int, default=0, help='busy loops meanwhile')
    parser.add_argument('--jobs', type=int, default=None,
                        help="the study's --jobs (default: its own default)")
    parser.add_argument('--json', type=Path, default=None, help='write the results here')
    parser.add_argument('--bare-only', action='store_true',
                        help="only the bare pair's lockstep steps/s (median of 3 rounds) on "
                        'stdout (the baseline of bench/demo_runs.sh)')
    args = parser.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix='rov_bench_study_'))
    session = harness.Session(tmp, domain_id=150 + os.getpid() % 50)
    session.apply_to_this_process()
    if args.bare_only:
        try:
            with harness.Probe('bench_study') as probe:
                rounds = [bare_pair(session, probe, f'only{k}') for k in range(BARE_ROUNDS)]
                print(f'{sorted(rounds)[BARE_ROUNDS // 2]:.0f}')
        finally:
            session.cleanup()
            shutil.rmtree(tmp, ignore_errors=True)
        return 0
    hogs = busy_loops(args.hogs)
    try:
        with harness.Probe('bench_study') as probe:
            before = bare_pair(session, probe, 'before')
            main_job = study(tmp / 'study', args.duration, args.cold, args.jobs)
            after = bare_pair(session, probe, 'after')
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
        session.cleanup()
        shutil.rmtree(tmp, ignore_errors=True)
    bare = (before + after) / 2
    result = {'machine': {'cpus': os.cpu_count(), 'load_avg': os.getloadavg(),
                          'hogs': args.hogs, 'cold_numba_cache': args.cold,
                          'jobs': args.jobs},
              'bare_pair_steps_per_s': {'before': before, 'after': after},
              'study': main_job,
              'study_steps_per_s_over_bare_pair': main_job['steps_per_s'] / bare}
    print(f'rov study ({main_job["laws"]} laws, {main_job["steps"]} steps over ROS'
          f'{", cold numba cache" if args.cold else ""}, {args.hogs} busy loop(s)): '
          f'{main_job["wall_s"]:.1f} s wall, ROS phase {main_job["ros_s"]:.1f} s, '
          f'steal {main_job["steal_pct"]:.1f} %')
    print(f'  fleet {main_job["steps_per_s"]:.0f} steps/s; bare pair (lockstep, before / after) '
          f'{before:.0f} / {after:.0f} steps/s -> ratio '
          f'{result["study_steps_per_s_over_bare_pair"]:.2f}')
    print(f'  {main_job["claims"]}')
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=2, default=str) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

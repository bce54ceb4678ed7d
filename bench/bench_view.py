"""Lockstep steps/s with and without the Foxglove viewer (issue 16; target >= 0.9).

Four cases of the same ``rov run --mode lockstep --duration D`` (plant, controller, reference;
no recorder), in rounds that alternate the cases so that a change in the machine's load hits
them alike (each round starts one case later: none is always first); the plant's own count of
steps and wall time (its final log line) gives steps/s:

- ``without``: no viewer;
- ``viewer``: ``--view``, no client (the viewer subscribes to odom and /clock anyway);
- ``watched``: ``--view`` and a Foxglove client (``@foxglove/ws-protocol``, test/foxglove)
  subscribed to the topics of the shipped run layout (``config/foxglove/run.json``: odom,
  controller/error, controller/estimates, reference, the paths), reading everything it is sent
  (the default ``--view-max-rate`` 200 messages/s per topic);
- ``watched-all``: a client subscribed to every per-step topic (odom, cmd_wrench,
  controller/error, controller/estimates, /clock) with ``--view-max-rate 0``: every message of
  every step goes to the client (and its CPU, on the same 2 cores, counts against the graph).

Reported: the median of each case over the rounds and the ratios to ``without``. Needs node
and the client's packages (``npm ci`` into ``.cache/foxglove-client``, as the tests do).

    python -m bench.bench_view [--duration 150] [--rounds 3] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
from typing import Any

from rov_control.ros import bringup

REPO = Path(__file__).resolve().parents[1]
CLIENT = REPO / 'test' / 'foxglove'
CACHE = REPO / '.cache' / 'foxglove-client'
LAYOUT = REPO / 'config' / 'foxglove' / 'run.json'
ALL_TOPICS = '/odom,/cmd_wrench,/controller/error,/controller/estimates,/clock'
MESSAGE_PATH = re.compile(r'^(/[A-Za-z0-9_/]+?)\.[A-Za-z_]')
CASES = ('without', 'viewer', 'watched', 'watched-all')


def client_script() -> Path:
    """client.mjs with its pinned packages (npm ci when the lock changed)."""
    npm = shutil.which('npm')
    if npm is None or shutil.which('node') is None:
        raise SystemExit('bench_view: node and npm are needed for the Foxglove client')
    CACHE.mkdir(parents=True, exist_ok=True)
    for name in ('package.json', 'package-lock.json', 'client.mjs'):
        shutil.copyfile(CLIENT / name, CACHE / name)
    lock = (CLIENT / 'package-lock.json').read_bytes()
    stamp = CACHE / 'node_modules' / '.installed-lock.json'
    if not stamp.exists() or stamp.read_bytes() != lock:
        subprocess.run([npm, 'ci', '--no-audit', '--no-fund'], cwd=CACHE, check=True,
                       capture_output=True, timeout=600)
        stamp.write_bytes(lock)
    return CACHE / 'client.mjs'


def layout_topics(path: Path = LAYOUT) -> list[str]:
    """The topics a layout's panels read: the topic of every message path, and the topic
    lists of the 3D panels."""
    found: set[str] = set()

    def walk(tree: Any, key: str = '') -> None:
        if isinstance(tree, dict):
            if key == 'topics':                 # a 3D panel: {topic: settings}
                found.update(t for t in tree if t.startswith('/'))
            for k, v in tree.items():
                walk(v, k)
        elif isinstance(tree, list):
            for v in tree:
                walk(v, key)
        elif isinstance(tree, str):
            match = MESSAGE_PATH.match(tree)
            if match:
                found.add(match.group(1))
            elif key == 'topics' and tree.startswith('/'):
                found.add(tree)
    walk(json.loads(path.read_text()))
    return sorted(found)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return int(s.getsockname()[1])


def one_run(case: str, duration: float, domain: int, script: Path, tmp: Path) -> dict[str, Any]:
    port = free_port()
    argv = [sys.executable, '-m', 'rov_control.cli.main', 'run', '--mode', 'lockstep',
            '--duration', str(duration), '--domain-id', str(domain)]
    if case != 'without':
        argv += ['--view', '--view-port', str(port)]
    if case == 'watched-all':
        argv += ['--view-max-rate', '0']
    env = bringup.ros_environment(domain_id=domain, log_dir=tmp)
    fox = None
    topics = ALL_TOPICS if case == 'watched-all' else ','.join(layout_topics())
    if case.startswith('watched'):
        fox = subprocess.Popen(['node', str(script), '--url', f'ws://127.0.0.1:{port}',
                                '--subscribe', topics, '--count', '100000000',
                                '--timeout', str(600)], cwd=script.parent,
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        done = subprocess.run(argv, env=env, cwd=tmp, capture_output=True, text=True,
                              timeout=600)
    finally:
        received = 0
        if fox is not None:
            out, _ = fox.communicate(timeout=60)   # the server closes: the client reports
            try:
                result = json.loads(out.strip().splitlines()[-1])
                received = sum(len(v) for v in result['messages'].values())
            except (IndexError, ValueError, KeyError):
                received = -1
    match = re.search(r'plant: done at t = .*?steps=(\d+).*?misses=(\d+).*?wall_s=([0-9.]+)',
                      done.stderr)
    if done.returncode != 0 or match is None:
        raise SystemExit(f'bench_view: {case} run failed:\n{done.stderr[-3000:]}')
    steps, wall = int(match.group(1)), float(match.group(3))
    return {'steps': steps, 'misses': int(match.group(2)), 'wall_s': wall,
            'steps_per_s': steps / wall, 'client_messages': received}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration', type=float, default=150.0, help='simulated s per run '
                        '(long enough that start-up transients do not dominate)')
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--json', type=Path, default=None)
    args = parser.parse_args(argv)
    script = client_script()
    domain = 100 + (os.getpid() + 37) % 100
    runs: dict[str, list[dict[str, Any]]] = {c: [] for c in CASES}
    shm_before = bringup.shm_files()
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.rounds):
            shift = k % len(CASES)              # each case first in some round: no order bias
            for case in list(CASES[shift:]) + list(CASES[:shift]):
                runs[case].append(one_run(case, args.duration, domain, script, Path(tmp)))
                r = runs[case][-1]
                print(f'round {k + 1} {case:<8} {r["steps_per_s"]:8.0f} steps/s '
                      f'({r["steps"]} steps, {r["wall_s"]:.2f} s, client got '
                      f'{r["client_messages"]} messages)', flush=True)
    bringup.cleanup_shm(shm_before)            # only what these runs left
    median = {c: statistics.median(r['steps_per_s'] for r in runs[c]) for c in CASES}
    ratios = {c: median[c] / median['without'] for c in CASES}
    # each round's ratio to that round's run without the viewer: the load of the moment
    # cancels (the rounds ran minutes apart on a shared machine)
    paired = {c: [r['steps_per_s'] / w['steps_per_s'] for r, w in zip(runs[c], runs['without'])]
              for c in CASES}
    report = {'duration_s': args.duration, 'rounds': args.rounds, 'runs': runs,
              'median_steps_per_s': median, 'ratio_to_without': ratios,
              'paired_ratios': paired, 'load_average': os.getloadavg()[0]}
    print(f'\nlockstep steps/s, median of {args.rounds} (ratio of the medians; per round, to '
          'the same round without the viewer: median [min-max]; target >= 0.9)')
    for case in CASES:
        pr = paired[case]
        print(f'  {case:<12} {median[case]:8.0f}  ({ratios[case]:.2f}; per round '
              f'{statistics.median(pr):.2f} [{min(pr):.2f}-{max(pr):.2f}])')
    print(f'load average at the end: {report["load_average"]:.2f}')
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())

"""A fleet on one machine (issue 15): ``rov run --vehicles N``, realtime and lockstep.

- realtime at the plants' 100 Hz: for each N, ``rov run --vehicles N --mode realtime --duration
  D``; each plant's final log line gives its dropped cycles (a command that had not arrived by
  the next tick), overruns (ticks whole periods late) and the odometry-to-command latency p99.
  The largest N with 0 dropped cycles is the result (target >= 8); after an N >= 8 with drops
  the larger ones are skipped.
- lockstep, recorded: ``rov run --vehicles N --mode lockstep --duration D --record BAG`` (one
  recorder for the fleet, which must have every step of every vehicle: exit 0); each plant's
  steps and wall time give its steps/s, and the span from the first plant's first step to the
  last plant's end the fleet's aggregate steps/s.
- ``--layouts``: the same lockstep and realtime runs at one N in each process layout (one
  process per node, per vehicle, one or two for the fleet) to show which is best here.

The machine's load average is printed before and after (the machine may be shared: the
numbers are only as good as the idle cores they had).

    python -m bench.bench_fleet [--quick] [--json FILE] [--realtime N ...] [--lockstep N ...]
                                [--realtime-duration 60] [--lockstep-duration 60]
                                [--layout fleet] [--processes K] [--layouts N]
                                [--layouts-duration 30]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
from typing import Any, Sequence

from bench.machine import cpu_times, steal_pct
from rov_control.ros import bringup

DONE = re.compile(r'\[(\d+\.\d+)\] \[(\w+)\.plant\]: plant: done at t = [0-9.]+ s; (.*)$',
                  re.MULTILINE)
LAYOUT_CASES = (('node', None), ('vehicle', None), ('fleet', 1), ('fleet', 2))


def plant_results(stderr: str) -> dict[str, dict[str, Any]]:
    """Each vehicle's final plant statistics (its ``plant: done ...`` log line) by namespace,
    with ``t_done`` the wall-clock time of the line."""
    out: dict[str, dict[str, Any]] = {}
    for stamp, ns, fields in DONE.findall(stderr):
        values: dict[str, Any] = {'t_done': float(stamp)}
        for item in fields.split(', '):
            key, _, value = item.partition('=')
            try:
                values[key] = float(value) if '.' in value or 'nan' in value else int(value)
            except ValueError:
                values[key] = value
        out[ns] = values
    return out


def fleet_run(n: int, mode: str, duration: float, domain: int, tmp: Path, *,
              layout: str | None, processes: int | None) -> dict[str, Any]:
    """One ``rov run --vehicles n``; the plants' statistics (raises SystemExit on failure)."""
    bag = tmp / f'bag_{mode}_{n}_{layout}_{processes}'
    argv = [sys.executable, '-m', 'rov_control.cli.main', 'run', '--vehicles', str(n),
            '--mode', mode, '--duration', str(duration), '--domain-id', str(domain)]
    argv += ['--layout', layout] if layout else []
    argv += ['--processes', str(processes)] if processes else []
    argv += ['--record', str(bag)] if mode == 'lockstep' else []
    env = bringup.ros_environment(domain_id=domain, log_dir=tmp / 'ros')
    before = cpu_times()
    done = subprocess.run(argv, env=env, cwd=tmp, capture_output=True, text=True,
                          timeout=600 + 4 * duration)
    plants = plant_results(done.stderr)
    report: dict[str, Any] = {'vehicles': n, 'mode': mode, 'layout': layout,
                              'processes': processes, 'duration_s': duration,
                              'steal_pct': steal_pct(before, cpu_times())}
    if done.returncode != 0 or len(plants) != n:
        # reported in the table, and the other runs go on
        lines = [line for line in done.stderr.splitlines() if line.startswith('rov run: ')]
        report['failed'] = f'exit {done.returncode}: ' + (lines[-1] if lines else '?')[:300]
        print(f'bench_fleet: {mode} N={n} {_layout(report)} failed:\n'
              + '\n'.join(lines[-3:]), flush=True)
        return report
    steps = [int(p['steps']) for p in plants.values()]
    if mode == 'realtime':
        report.update(
            dropped=sum(int(p['dropped']) for p in plants.values()),
            dropped_max=max(int(p['dropped']) for p in plants.values()),
            overruns=sum(int(p['overruns']) for p in plants.values()),
            latency_p50_us=max(float(p['latency_p50_us']) for p in plants.values()),
            latency_p99_us=max(float(p['latency_p99_us']) for p in plants.values()),
            steps=sum(steps))
    else:
        walls = [float(p['wall_s']) for p in plants.values()]
        start = min(p['t_done'] - p['wall_s'] for p in plants.values())
        span = max(p['t_done'] for p in plants.values()) - start
        report.update(steps=sum(steps), span_s=span, aggregate_steps_per_s=sum(steps) / span,
                      vehicle_steps_per_s=[s / w for s, w in zip(steps, walls)],
                      misses=sum(int(p['misses']) for p in plants.values()),
                      recorded_every_step='recorded every step' in done.stderr)
    return report


def print_realtime(rows: Sequence[dict[str, Any]]) -> None:
    print(f'\nrealtime at 100 Hz: {"N":>3} {"layout":>9} {"dropped":>8} {"max/veh":>8} '
          f'{"overruns":>9} {"p50 [us]":>9} {"p99 [us]":>9} {"steal%":>7}')
    for r in rows:
        if 'failed' in r:
            print(f'{"":19} {r["vehicles"]:>3} {_layout(r):>9} failed: {r["failed"]}')
            continue
        print(f'{"":19} {r["vehicles"]:>3} {_layout(r):>9} {r["dropped"]:>8} '
              f'{r["dropped_max"]:>8} {r["overruns"]:>9} {r["latency_p50_us"]:>9.0f} '
              f'{r["latency_p99_us"]:>9.0f} {r["steal_pct"]:>7.1f}')
    clean = [r['vehicles'] for r in rows if r.get('dropped') == 0]
    print(f'largest N with 0 dropped cycles: {max(clean) if clean else "none"}')


def print_lockstep(rows: Sequence[dict[str, Any]]) -> None:
    print(f'\nlockstep, recorded: {"N":>3} {"layout":>9} {"aggregate":>10} {"per vehicle":>12} '
          f'{"min/veh":>8} {"all steps":>10} {"steal%":>7}')
    for r in rows:
        if 'failed' in r:
            print(f'{"":19} {r["vehicles"]:>3} {_layout(r):>9} failed: {r["failed"]}')
            continue
        per = r['vehicle_steps_per_s']
        print(f'{"":19} {r["vehicles"]:>3} {_layout(r):>9} {r["aggregate_steps_per_s"]:>10.0f} '
              f'{sum(per) / len(per):>12.0f} {min(per):>8.0f} '
              f'{"yes" if r["recorded_every_step"] else "NO":>10} {r["steal_pct"]:>7.1f}')
    print('(steps/s: simulated steps per wall-clock second; aggregate over the fleet)')


def _layout(row: dict[str, Any]) -> str:
    """``node``, ``vehicle``, ``fleet/K`` (K processes), or ``default`` (rov run's)."""
    if row['layout'] is None:
        return 'default'
    if row['layout'] == 'fleet':
        return f'fleet/{row["processes"] or 1}'
    return str(row['layout'])


def load() -> str:
    one, five, fifteen = os.getloadavg()
    return f'{one:.2f} {five:.2f} {fifteen:.2f} on {os.cpu_count()} cores'


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, default=None, help='write the results here')
    parser.add_argument('--quick', action='store_true',
                        help='smoke run: N = 1, 2; 10 s realtime, 10 s lockstep; no layouts')
    parser.add_argument('--realtime', type=int, nargs='*', default=None, metavar='N')
    parser.add_argument('--lockstep', type=int, nargs='*', default=None, metavar='N')
    parser.add_argument('--realtime-duration', type=float, default=None, metavar='S')
    parser.add_argument('--lockstep-duration', type=float, default=None, metavar='S')
    parser.add_argument('--layout', default=None, help='rov run --layout (default: its own)')
    parser.add_argument('--processes', type=int, default=None, help='rov run --processes')
    parser.add_argument('--layouts', type=int, default=None, metavar='N',
                        help='also compare the process layouts at N vehicles (default 4; 0: no)')
    parser.add_argument('--layouts-duration', type=float, default=30.0, metavar='S',
                        help='realtime and lockstep duration of the layout runs [s]')
    args = parser.parse_args(argv)
    quick = args.quick
    realtime = args.realtime if args.realtime is not None else (
        [1, 2] if quick else [1, 2, 4, 8, 12, 16])
    lockstep = args.lockstep if args.lockstep is not None else ([1, 2] if quick else [1, 2, 4, 8])
    rt_duration = args.realtime_duration or (10.0 if quick else 60.0)
    ls_duration = args.lockstep_duration or (10.0 if quick else 60.0)
    compare = args.layouts if args.layouts is not None else (None if quick else 4)
    domain = 100 + (os.getpid() + 53) % 100
    report: dict[str, Any] = {'load_before': load(), 'realtime': [], 'lockstep': [],
                              'layouts': []}
    print(f'load average before: {report["load_before"]}', flush=True)
    shm = bringup.shm_files()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            for n in lockstep:
                row = fleet_run(n, 'lockstep', ls_duration, domain, Path(tmp),
                                layout=args.layout, processes=args.processes)
                report['lockstep'].append(row)
                print(f'lockstep N={n}: {row.get("aggregate_steps_per_s", 0):.0f} steps/s',
                      flush=True)
            for n in realtime:
                row = fleet_run(n, 'realtime', rt_duration, domain, Path(tmp),
                                layout=args.layout, processes=args.processes)
                report['realtime'].append(row)
                print(f'realtime N={n}: {row.get("dropped", "failed")} dropped', flush=True)
                if n >= 8 and row.get('dropped', 1):
                    break
            if compare:
                for layout, processes in LAYOUT_CASES:
                    if processes and processes > compare:
                        continue
                    for mode in ('lockstep', 'realtime'):
                        row = fleet_run(compare, mode, args.layouts_duration, domain, Path(tmp),
                                        layout=layout, processes=processes)
                        report['layouts'].append(row)
                        print(f'{mode} N={compare} {_layout(row)} done', flush=True)
    finally:
        bringup.cleanup_shm(shm)
    report['load_after'] = load()
    print_lockstep(report['lockstep'])
    print_realtime(report['realtime'])
    if report['layouts']:
        print(f'\nprocess layouts at N={compare}:')
        print_lockstep([r for r in report['layouts'] if r['mode'] == 'lockstep'])
        print_realtime([r for r in report['layouts'] if r['mode'] == 'realtime'])
    print(f'\nload average before: {report["load_before"]}; after: {report["load_after"]}')
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())

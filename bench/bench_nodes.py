"""Node benchmark (``make bench``; not a test): the plant <-> controller loop over DDS.

1. Realtime at 1 kHz: plant + controller (+ reference) vs plant + a bare rclpy responder that
   answers each odometry with a constant wrench. Achieved rate, dropped cycles (command not
   back before the next tick), p50/p99/max latency from odometry stamp to command receipt at
   the plant (measured inside the plant), CPU per node from /proc/<pid>/stat.
2. Lockstep at a 10 ms step: steps/s and real-time factor of plant + controller, of our plant
   + the bare responder, and of a bare lockstep plant + the bare responder.

Usage: ``python bench/bench_nodes.py [--json out.json] [--seconds 10] [--steps 10000]``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import sys
import tempfile
import threading
import time
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / 'test' / 'ros')]

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

import harness  # noqa: E402
from rov_control.ros import bringup  # noqa: E402

CONFIG = REPO / 'config'
BARE = [sys.executable, str(REPO / 'bench' / 'bare_nodes.py')]
CLK_TCK = os.sysconf('SC_CLK_TCK')


def cpu_seconds(pid: int) -> float:
    with open(f'/proc/{pid}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


class CpuPoller:
    """Samples (monotonic time, CPU s) of some processes every ``period`` s in a thread, so
    that CPU over a window [t0, t1] is known even for a process that has exited since."""

    def __init__(self, period: float = 0.01) -> None:
        self.samples: dict[str, list[tuple[float, float]]] = {}
        self._pids: dict[str, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, args=(period,), daemon=True)
        self._thread.start()

    def watch(self, name: str, pid: int) -> None:
        self.samples[name] = []
        self._pids[name] = pid

    def _run(self, period: float) -> None:
        while not self._stop.wait(period):
            for name, pid in list(self._pids.items()):
                try:
                    cpu = cpu_seconds(pid)
                except (OSError, ValueError, IndexError):
                    continue
                self.samples[name].append((time.monotonic(), cpu))

    def at(self, name: str, t: float) -> float:
        """CPU s of ``name`` at monotonic ``t`` (the last sample at or before it)."""
        rows = [c for (ts, c) in self.samples[name] if ts <= t]
        return rows[-1] if rows else self.samples[name][0][1]

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def status_values(msg: DiagnosticArray) -> dict[str, str]:
    return {kv.key: kv.value for kv in msg.status[0].values}


def stamp_s(msg: DiagnosticArray) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def bare_responder(graph: bringup.NodeGraph, ns: str) -> bringup.Child:
    return graph.start(f'{ns}-bare', BARE + ['responder', '--ros-args', '-r', f'__ns:=/{ns}'])


def realtime_run(session: harness.Session, probe: harness.Probe, ns: str, bare: bool,
                 seconds: float, source: Path | None = None) -> dict[str, Any]:
    statuses = probe.collect(DiagnosticArray, f'/{ns}/plant/status', 100)
    with session.graph(ns) as graph:
        if source is not None:
            graph.cwd = source                   # python -m finds the modules there first
        if bare:
            answer = [bare_responder(graph, ns)]
        else:
            answer = [harness.node(graph, 'rov_control.ros.controller_node',
                                   name='controller', namespace=ns,
                                   params_files=[CONFIG / 'controller.yaml'],
                                   parameters={'control_period': 0.001})]
            harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                         namespace=ns, params_files=[CONFIG / 'reference.yaml'])
        probe.wait_for_publishers(f'/{ns}/cmd_wrench', timeout=60.0)
        plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                             params_files=[CONFIG / 'jhu_rov.yaml'],
                             parameters={'mode': 'realtime', 'rate': 1000.0})
        probe.wait_for(lambda: bool(statuses) and int(status_values(statuses[-1])['commands'])
                       > 2000, 60.0, 'a warmed-up loop')
        probe.call(Trigger, f'/{ns}/plant/reset_stats', Trigger.Request())
        t0 = time.monotonic()
        cpu0 = {c.name: cpu_seconds(c.pid) for c in [plant] + answer}
        n0 = len(statuses)
        probe.wait_for(lambda: time.monotonic() - t0 >= seconds and len(statuses) > n0 + 1,
                       seconds + 10.0, 'the measurement window')
        wall = time.monotonic() - t0
        cpu = {name: 100.0 * (cpu_seconds(c.pid) - cpu0[name]) / wall
               for name, c in zip(cpu0, [plant] + answer)}
        first, last = statuses[n0], statuses[-1]
    v0, v1 = status_values(first), status_values(last)
    steps = int(v1['steps_since_reset']) - int(v0['steps_since_reset'])
    span = stamp_s(last) - stamp_s(first)
    return {
        'rate_hz': steps / span, 'steps': int(v1['steps_since_reset']),
        'dropped': int(v1['dropped']), 'overruns': int(v1['overruns']),
        'latency_p50_us': float(v1['latency_p50_us']),
        'latency_p99_us': float(v1['latency_p99_us']),
        'latency_max_us': float(v1['latency_max_us']),
        'cpu_plant_pct': cpu[f'{ns}-plant'],
        'cpu_answer_pct': cpu[answer[0].name],
    }


def lockstep_run(session: harness.Session, probe: harness.Probe, ns: str, kind: str,
                 steps: int, source: Path | None = None) -> dict[str, Any]:
    """One lockstep run; ``source``: run our nodes from that source tree (a baseline)."""
    period = 0.01
    poller = CpuPoller()
    with session.graph(ns) as graph:
        if source is not None:
            graph.cwd = source                   # python -m finds the modules there first
        if kind == 'bare-pair':
            answer = bare_responder(graph, ns)
            plant = graph.start(f'{ns}-bare-plant', BARE + [
                'plant', '--steps', str(steps), '--ros-args', '-r', f'__ns:=/{ns}'])
            poller.watch('plant', plant.pid)
            poller.watch('answer', answer.pid)
            probe.wait_exit(plant, 120.0)
            result = json.loads(plant.output().strip().splitlines()[-1])
            wall, done = result['wall_s'], result['steps']
            t1 = result.get('end_monotonic', time.monotonic())
        else:
            done_at: list[float] = []

            def on_status(msg: DiagnosticArray) -> None:
                if status_values(msg)['done'] == 'True' and not done_at:
                    done_at.append(time.monotonic())
            statuses = probe.collect(DiagnosticArray, f'/{ns}/plant/status', 100, on_status)
            if kind == 'ours':
                answer = harness.node(graph, 'rov_control.ros.controller_node',
                                      name='controller', namespace=ns,
                                      params_files=[CONFIG / 'controller.yaml'],
                                      parameters={'wait_for_reference': True})
                harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                             namespace=ns, params_files=[CONFIG / 'reference.yaml'])
            else:
                answer = bare_responder(graph, ns)
            plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                                 params_files=[CONFIG / 'jhu_rov.yaml'],
                                 parameters={'mode': 'lockstep', 'duration': steps * period})
            poller.watch('plant', plant.pid)
            poller.watch('answer', answer.pid)
            probe.wait_exit(plant, 120.0)
            probe.wait_for(lambda: bool(done_at), 5.0, 'the final plant status')
            final = next(status_values(s) for s in statuses if status_values(s)['done'] ==
                         'True')
            wall, done = float(final['wall_s']), int(final['commands']) - 1
            t1 = done_at[0]
            assert final['misses'] == '0', final
        poller.stop()
    t0 = t1 - wall
    cpu = {name: (poller.at(name, t1) - poller.at(name, t0)) / done * 1e6
           for name in ('plant', 'answer')}
    return {'steps': done, 'wall_s': wall, 'steps_per_s': done / wall,
            'real_time_factor': done * period / wall, 'cpu_us_per_step_plant': cpu['plant'],
            'cpu_us_per_step_answer': cpu['answer'],
            'cpu_us_per_step': cpu['plant'] + cpu['answer']}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, default=None, help='write the results here')
    parser.add_argument('--seconds', type=float, default=10.0, help='realtime window [s]')
    parser.add_argument('--steps', type=int, default=10000, help='lockstep steps per run')
    parser.add_argument('--quick', action='store_true', help='3 s window, 3000 steps')
    parser.add_argument('--lockstep-only', action='store_true', help='skip the realtime runs')
    parser.add_argument('--baseline', type=Path, default=None, metavar='SRC',
                        help='also run our nodes from this source tree (e.g. a checkout of an '
                        'older commit), interleaved with ours, for before/after figures')
    parser.add_argument('--repeat', type=int, default=1, help='lockstep rounds (interleaved)')
    args = parser.parse_args(argv)
    if args.quick:
        args.seconds, args.steps = 3.0, 3000
    tmp = Path(tempfile.mkdtemp(prefix='rov_bench_'))
    session = harness.Session(tmp, domain_id=150 + os.getpid() % 50)
    session.apply_to_this_process()
    results: dict[str, Any] = {'machine': {'cpus': os.cpu_count(),
                                           'load_avg': os.getloadavg()}}
    try:
        with harness.Probe('bench') as probe:
            if not args.lockstep_only:
                results['realtime_controller'] = realtime_run(session, probe, 'rt_ours', False,
                                                              args.seconds)
                results['realtime_bare'] = realtime_run(session, probe, 'rt_bare', True,
                                                        args.seconds)
                if args.baseline is not None:
                    results['realtime_baseline'] = realtime_run(
                        session, probe, 'rt_base', False, args.seconds, args.baseline)
            rounds: dict[str, list[dict[str, Any]]] = {}
            plan = [('lockstep_controller', 'ours', None), ('lockstep_plant_bare', 'plant', None),
                    ('lockstep_bare_pair', 'bare-pair', None)]
            if args.baseline is not None:
                plan.insert(1, ('lockstep_baseline', 'ours', args.baseline))
            for i in range(args.repeat):
                for key, kind, source in plan:
                    rounds.setdefault(key, []).append(lockstep_run(
                        session, probe, f'ls{i}_{kind.replace("-", "")}{"_b" * bool(source)}',
                        kind, args.steps, source))
            for key, runs in rounds.items():     # the median round by steps/s
                results[key] = sorted(runs, key=lambda r: r['steps_per_s'])[len(runs) // 2]
                results[key]['rounds_steps_per_s'] = [r['steps_per_s'] for r in runs]
    finally:
        session.cleanup()
    lc, lp, lb = (results['lockstep_controller'], results['lockstep_plant_bare'],
                  results['lockstep_bare_pair'])
    results['ratios'] = {
        'lockstep_controller_over_plant_with_bare_responder':
            lc['steps_per_s'] / lp['steps_per_s'],
        'lockstep_controller_over_bare_pair': lc['steps_per_s'] / lb['steps_per_s'],
    }
    print(f'machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}')
    if not args.lockstep_only:
        rc, rb = results['realtime_controller'], results['realtime_bare']
        results['ratios']['realtime_p99_latency_controller_over_bare'] = (
            rc['latency_p99_us'] / rb['latency_p99_us'])
        print('realtime 1 kHz          rate[Hz] dropped overrun  p50[us]  p99[us]  max[us] '
              'cpu plant% cpu answer%')
        rows = [('plant+controller', rc), ('plant+bare responder', rb)]
        if 'realtime_baseline' in results:
            rows.append(('baseline plant+ctrl', results['realtime_baseline']))
        for label, r in rows:
            print(f'{label:<22} {r["rate_hz"]:9.1f} {r["dropped"]:7d} {r["overruns"]:7d} '
                  f'{r["latency_p50_us"]:8.0f} {r["latency_p99_us"]:8.0f} '
                  f'{r["latency_max_us"]:8.0f} {r["cpu_plant_pct"]:10.1f} '
                  f'{r["cpu_answer_pct"]:11.1f}')
    print('lockstep 10 ms step        steps/s   real-time factor   CPU us/step: plant  answer')
    rows = [('plant+controller', lc), ('plant+bare responder', lp),
            ('bare plant+bare resp.', lb)]
    if 'lockstep_baseline' in results:
        rows.insert(1, ('baseline plant+ctrl', results['lockstep_baseline']))
        results['ratios']['lockstep_cpu_per_step_controller_over_baseline'] = (
            lc['cpu_us_per_step'] / results['lockstep_baseline']['cpu_us_per_step'])
    results['ratios']['lockstep_cpu_per_step_controller_over_bare_pair'] = (
        lc['cpu_us_per_step'] / lb['cpu_us_per_step'])
    for label, r in rows:
        print(f'{label:<22} {r["steps_per_s"]:11.0f} {r["real_time_factor"]:14.1f} '
              f'{r["cpu_us_per_step_plant"]:19.1f} {r["cpu_us_per_step_answer"]:7.1f}')
    for key, value in results['ratios'].items():
        print(f'{key}: {value:.2f}')
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=2) + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())

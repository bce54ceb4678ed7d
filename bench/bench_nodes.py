"""Node benchmark (``make bench``; not a test): the plant <-> controller loop over DDS.

1. Realtime at 1 kHz: plant + controller (+ reference), our plant + a bare rclpy responder
   that answers each odometry with a constant wrench (and once more with the controller's two
   other messages beside it: the cost of the same outputs), and the bare baseline: a bare realtime
   plant + the bare responder (bench/bare_nodes.py) in the best bare rclpy configuration found
   here (:data:`BEST_BARE`, chosen with ``--sweep``; the reasons and figures in
   :data:`BARE_WHY` / :data:`BARE_SWEEP`, printed with the table). Achieved rate, dropped
   cycles (command not back before the next tick), p50/p99/max latency from odometry stamp to
   command receipt at the plant (measured inside the plant), CPU per node.
2. Lockstep at a 10 ms step: steps/s and real-time factor of plant + controller, of our plant
   + the bare responder, and of a bare lockstep plant + the bare responder.

``--sweep``: only the bare pair in every configuration of :data:`BARE_CONFIGS`.
``--profile``: only plant + controller at 1 kHz realtime, each under ``python -m cProfile``;
a table per node of where the time goes in its callback path (slow-ish: not in ``make bench``).

Realtime rows are measured ``--rounds`` times, interleaved, each with the hypervisor's steal
meanwhile (this is a VM: a vCPU the host does not run is a late cycle no program avoids); the
ratio of ours to the bare pair is taken within each round. Then the machine's own floor:
``cyclictest`` (rt-tests, C, SCHED_FIFO), when installed.

Usage: ``python bench/bench_nodes.py [--quick] [--json out.json] [--seconds 10]
[--rounds 3] [--steps 10000] [--sweep | --profile]``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import pstats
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
from rov_control.cli.run_support import controller_parameters, plant_parameters  # noqa: E402
from rov_control.ros import bringup  # noqa: E402
from bench.machine import cpu_times, steal_pct  # noqa: E402

CONFIG = REPO / 'config'
BARE = [sys.executable, str(REPO / 'bench' / 'bare_nodes.py')]
CLK_TCK = os.sysconf('SC_CLK_TCK')
# the controller of a 1 kHz realtime loop, as rov run starts it (best effort, T = 1 ms)
REALTIME_CONTROLLER = controller_parameters('realtime', 1000.0)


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


# Configurations of the bare pair (bare realtime plant + bare responder, the same options on
# both sides; bench/bare_nodes.py): the probe of issue 15 (EventsExecutor, message objects),
# then one option changed at a time. ``--sweep`` measures them all.
BARE_CONFIGS: dict[str, dict[str, str]] = {
    'events/reliable10/objects/timer': {},
    'single/reliable10/objects/timer': {'executor': 'single'},
    'events/reliable10/raw/timer': {'callback': 'raw'},
    'events/reliable1/raw/timer': {'callback': 'raw', 'depth': '1'},
    'events/besteffort1/raw/timer': {'callback': 'raw', 'qos': 'best_effort', 'depth': '1'},
    'events/reliable10/raw/loop': {'callback': 'raw', 'drive': 'loop'},
    'events/besteffort1/raw/loop': {'callback': 'raw', 'qos': 'best_effort', 'depth': '1',
                                    'drive': 'loop'},
    'single/reliable10/raw/loop': {'executor': 'single', 'callback': 'raw', 'drive': 'loop'},
}
BEST_BARE = 'events/besteffort1/raw/timer'
# ``--sweep`` on this machine (2 CPUs, quiet), 10 s per configuration, two rounds for the
# leaders: (p50 us, p99 us, dropped, CPU plant %, CPU responder %)
BARE_SWEEP: dict[str, list[tuple[float, float, int, float, float]]] = {
    'events/reliable10/objects/timer': [(446, 687, 28, 29.8, 27.0)],
    'single/reliable10/objects/timer': [(471, 759, 67, 72.5, 52.7)],
    'events/reliable10/raw/timer': [(224, 362, 30, 19.5, 12.3), (243, 379, 4, 21.6, 14.3)],
    'events/reliable1/raw/timer': [(254, 377, 8, 21.1, 14.6)],
    'events/besteffort1/raw/timer': [(184, 296, 6, 16.8, 10.3), (184, 298, 3, 17.1, 10.1)],
    'events/reliable10/raw/loop': [(232, 338, 7, 16.9, 13.4), (244, 383, 0, 17.9, 13.8)],
    'events/besteffort1/raw/loop': [(183, 332, 9, 14.1, 10.6)],
    'single/reliable10/raw/loop': [(377, 755, 7, 52.2, 37.7)],
}
BARE_WHY = ('Chosen from --sweep (p50/p99 us, dropped, 10 s each): raw CDR bytes both ways '
            'halve the latency and CPU of message objects (446/687 -> 224-243/362-379); the '
            'SingleThreadedExecutor costs 2-3x the CPU and a higher p99 (471/759, 377/755 raw); '
            'best effort depth 1 takes another ~50 us off p50 and ~70 us off p99 (184/296-298, '
            'lowest CPU); a deadline loop instead of the timer is no better (183/332). Dropped '
            'cycles (0-9 in 10 s for every raw configuration) come with overruns, i.e. '
            'scheduling stalls of the 2-CPU machine, not losses. Our realtime loop is best '
            'effort too (rov_control.ros.qos); in lockstep our writers are reliable, and so is '
            'the bare pair there (depth 10).')


def bare_flags(config: dict[str, str]) -> list[str]:
    return [a for key, value in config.items() for a in (f'--{key}', value)]


LOCKSTEP_BARE = {**BARE_CONFIGS[BEST_BARE], 'qos': 'reliable', 'depth': '10'}


def bare_responder(graph: bringup.NodeGraph, ns: str, config: dict[str, str] | None = None,
                   outputs: int = 1) -> bringup.Child:
    """The bare responder; by default in the best configuration (realtime); ``outputs`` 3:
    it also publishes the controller's other two messages each cycle."""
    if config is None:
        config = BARE_CONFIGS[BEST_BARE]
    return graph.start(f'{ns}-bare', BARE + ['responder', '--outputs', str(outputs)]
                       + bare_flags(config) + ['--ros-args', '-r', f'__ns:=/{ns}'])


def realtime_bare_pair(session: harness.Session, probe: harness.Probe, ns: str,
                       config: dict[str, str], seconds: float) -> dict[str, Any]:
    """The bare realtime plant + the bare responder at 1 kHz, both in ``config``."""
    poller = CpuPoller()
    with session.graph(ns) as graph:
        answer = bare_responder(graph, ns, config)
        probe.wait_for_publishers(f'/{ns}/cmd_wrench', timeout=60.0)
        plant = graph.start(f'{ns}-bare-rtplant', BARE + [
            'rtplant', '--seconds', str(seconds), '--rate', '1000'] + bare_flags(config) + [
            '--ros-args', '-r', f'__ns:=/{ns}'])
        poller.watch('answer', answer.pid)
        probe.wait_exit(plant, seconds + 60.0)
        poller.stop()
        lines = plant.output().strip().splitlines()
        if not lines or not lines[-1].startswith('{'):
            raise RuntimeError(f'bare rtplant ({config}) gave no result: {plant.output()}')
        result = json.loads(lines[-1])
    t0, t1 = result.pop('start_monotonic'), result.pop('end_monotonic')
    result['cpu_answer_pct'] = 100.0 * (poller.at('answer', t1) - poller.at('answer', t0)) / (
        t1 - t0)
    return result


def realtime_run(session: harness.Session, probe: harness.Probe, ns: str, bare: bool,
                 seconds: float, source: Path | None = None, outputs: int = 1
                 ) -> dict[str, Any]:
    statuses = probe.collect(DiagnosticArray, f'/{ns}/plant/status', 100)
    with session.graph(ns) as graph:
        if source is not None:
            graph.cwd = source                   # python -m finds the modules there first
        if bare:
            answer = [bare_responder(graph, ns, outputs=outputs)]
        else:
            answer = [harness.node(graph, 'rov_control.ros.controller_node',
                                   name='controller', namespace=ns,
                                   params_files=[CONFIG / 'controller.yaml'],
                                   parameters=REALTIME_CONTROLLER)]
            harness.node(graph, 'rov_control.ros.reference_node', name='reference',
                         namespace=ns, params_files=[CONFIG / 'reference.yaml'])
        probe.wait_for_publishers(f'/{ns}/cmd_wrench', timeout=60.0)
        plant = harness.node(graph, 'rov_control.ros.plant_node', name='plant', namespace=ns,
                             params_files=[CONFIG / 'jhu_rov.yaml'],
                             parameters={**plant_parameters('realtime'), 'rate': 1000.0})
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
            answer = bare_responder(graph, ns, LOCKSTEP_BARE)
            plant = graph.start(f'{ns}-bare-plant', BARE + [
                'plant', '--steps', str(steps)] + bare_flags(LOCKSTEP_BARE) + [
                '--ros-args', '-r', f'__ns:=/{ns}'])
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
                answer = bare_responder(graph, ns, LOCKSTEP_BARE)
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


def sweep(session: harness.Session, probe: harness.Probe, seconds: float) -> dict[str, Any]:
    """Every configuration of :data:`BARE_CONFIGS` once; prints a table."""
    out = {}
    print(f'bare pair sweep, 1 kHz realtime, {seconds:g} s each')
    print('configuration                      dropped overrun  p50[us]  p99[us]  max[us] '
          'cpu plant% cpu answer%', flush=True)
    for i, (name, config) in enumerate(BARE_CONFIGS.items()):
        r = out[name] = realtime_bare_pair(session, probe, f'sw{i}', config, seconds)
        print(f'{name:<34} {r["dropped"]:7d} {r["overruns"]:7d} {r["latency_p50_us"]:8.0f} '
              f'{r["latency_p99_us"]:8.0f} {r["latency_max_us"]:8.0f} '
              f'{r["cpu_plant_pct"]:10.1f} {r["cpu_answer_pct"]:11.1f}', flush=True)
    return out


# --profile: the callbacks of the hot path per node, and the stage a function belongs to
# (matched against "file:function"; the first match wins)
PROFILE_ROOTS = {'plant': ('plant_node.py', ('_on_tick', '_on_cmd_cdr')),
                 'controller': ('controller_node.py', ('_on_odom_cdr',))}
STAGES = (('read and check (compiled)', ('read_odometry', 'read_wrench', 'decode_')),
          ('message checks', ('message_checks.py:',)),
          ('core step (ControlLoop.step)', ('loop.py:step',)),
          ('plant step (advance)', ('plant_node.py:_advance', 'plant_options', 'kernel')),
          ('encode (CDR)', ('views.py:encode', 'encode_')),
          ('publish (rclpy + DDS write)', (':publish', "'publish'")),
          ('conversion', ('conversions.py:',)),
          ('diagnostics counters', ('diagnostics.py:',)),
          ('clock / time', ('get_clock', ':now', 'monotonic_ns', 'time_ns')))


def func_label(key: tuple[str, int, str]) -> str:
    file, line, name = key
    if file == '~':
        return name                      # a builtin: '<method ...>'
    return f'{Path(file).name}:{name}'


def callback_profile(path: Path, file: str, roots: tuple[str, ...], seconds: float
                     ) -> dict[str, Any]:
    """The callback path of one node's cProfile output: the roots (the callbacks), each
    function below them with the cumulative time spent in it from within the path (the
    caller->callee edges of pstats, so a helper also called elsewhere counts only here), and
    the time by stage (:data:`STAGES`)."""
    stats = pstats.Stats(str(path)).stats  # type: ignore[attr-defined]
    children: dict[Any, set[Any]] = {}
    for key, (_, _, _, _, callers) in stats.items():
        for caller in callers:
            children.setdefault(caller, set()).add(key)
    root_keys = [k for k in stats if k[0].endswith(file) and k[2] in roots]
    inside, todo = set(root_keys), list(root_keys)
    while todo:                          # not through the import machinery (lazy imports
        for child in children.get(todo.pop(), ()):   # lead from it to everything else)
            if child not in inside and not child[0].startswith('<frozen') and \
                    child[2] != '<built-in method builtins.exec>':
                inside.add(child)
                todo.append(child)
    total = sum(stats[k][3] for k in root_keys)
    rows, stage_of = [], {}
    for key in inside:
        label = func_label(key)
        stage_of[key] = next((stage for stage, patterns in STAGES
                              if any(p in label for p in patterns)), None)
    for key in inside - set(root_keys):
        edges = {c: e for c, e in stats[key][4].items() if c in inside}
        rows.append({'function': func_label(key), 'calls': sum(e[1] for e in edges.values()),
                     'cum_s': sum(e[3] for e in edges.values()),
                     'own_s': sum(e[2] for e in edges.values()), 'stage': stage_of[key],
                     # outermost of its stage: no caller in the path is of the same stage
                     'outer': all(stage_of[c] != stage_of[key] for c in edges)})
    rows.sort(key=lambda r: -r['cum_s'])
    stages: dict[str, float] = {}
    for r in rows:
        if r['stage'] is not None and r['outer']:
            stages[r['stage']] = stages.get(r['stage'], 0.0) + r['cum_s']
    spin = [v for k, v in stats.items() if 'spin_once' in k[2]]
    return {'roots': [{'function': func_label(k), 'calls': stats[k][1], 'cum_s': stats[k][3]}
                      for k in root_keys],
            'callback_s': total, 'callback_cpu_pct': 100.0 * total / seconds,
            'spin_once_own_s': sum(v[2] for v in spin), 'functions': rows,
            'stage_cum_s': stages}


def print_profile(node: str, prof: dict[str, Any], top: int) -> None:
    calls = max(r['calls'] for r in prof['roots']) or 1
    print(f'\n{node}: callbacks ' + ', '.join(
        f'{r["function"]} {r["calls"]} calls {1e6 * r["cum_s"] / max(r["calls"], 1):.0f} us/call'
        for r in prof['roots']) + f'; {prof["callback_cpu_pct"]:.1f}% of the window in them')
    print(f'  {"function (top by cumulative time in the callback path)":<58} {"calls":>7} '
          f'{"cum us/cycle":>12} {"own us/cycle":>12} {"% cb":>5}')
    for r in prof['functions'][:top]:
        print(f'  {r["function"][:58]:<58} {r["calls"]:7d} {1e6 * r["cum_s"] / calls:12.1f} '
              f'{1e6 * r["own_s"] / calls:12.1f} {100 * r["cum_s"] / prof["callback_s"]:5.1f}')
    stages = sorted(prof['stage_cum_s'].items(), key=lambda kv: -kv[1])
    print('  by stage (cumulative, us/cycle; stages may nest): ' + ', '.join(
        f'{k} {1e6 * v / calls:.1f}' for k, v in stages))


def profile_run(session: harness.Session, probe: harness.Probe, seconds: float,
                top: int = 14) -> dict[str, Any]:
    """Plant + controller (+ reference) at 1 kHz realtime, each under ``python -m cProfile``
    (deterministic, wall clock: it slows every Python call, so the loop's own figures under it
    are worse than without); the callback path of each node (:func:`callback_profile`)."""
    ns = 'prof'
    out = session.tmp / 'profile'
    out.mkdir(parents=True, exist_ok=True)
    files = {name: out / f'{name}.prof' for name in PROFILE_ROOTS}

    def profiled(graph: bringup.NodeGraph, module: str, name: str, **kwargs: Any
                 ) -> bringup.Child:
        argv = bringup.node_argv(module, name=name, namespace=ns, **kwargs)
        return graph.start(f'{ns}-{name}', [argv[0], '-m', 'cProfile', '-o', str(files[name])]
                           + argv[1:])
    statuses = probe.collect(DiagnosticArray, f'/{ns}/plant/status', 100)
    with session.graph(ns) as graph:
        profiled(graph, 'rov_control.ros.controller_node', 'controller',
                 params_files=[CONFIG / 'controller.yaml'], parameters=REALTIME_CONTROLLER)
        harness.node(graph, 'rov_control.ros.reference_node', name='reference', namespace=ns,
                     params_files=[CONFIG / 'reference.yaml'])
        probe.wait_for_publishers(f'/{ns}/cmd_wrench', timeout=60.0)
        plant = profiled(graph, 'rov_control.ros.plant_node', 'plant',
                         params_files=[CONFIG / 'jhu_rov.yaml'],
                         parameters={**plant_parameters('realtime'), 'rate': 1000.0})
        probe.wait_for(lambda: bool(statuses) and int(status_values(statuses[-1])['commands'])
                       > 2000, 60.0, 'a warmed-up loop')
        probe.call(Trigger, f'/{ns}/plant/reset_stats', Trigger.Request())
        t0 = time.monotonic()
        n0 = len(statuses)
        probe.wait_for(lambda: time.monotonic() - t0 >= seconds and len(statuses) > n0 + 1,
                       seconds + 10.0, 'the measurement window')
        loop = status_values(statuses[-1])
        started = child_started(plant)
    run_s = time.monotonic() - started           # the plant's lifetime: the loop ran in it
    missing = [str(f) for f in files.values() if not f.exists()]
    if missing:
        raise RuntimeError(f'no profile written: {missing}')
    print(f'profile: plant + controller at 1 kHz realtime under cProfile, {run_s:.0f} s '
          f'(warm-up included); under the profiler: dropped {loop["dropped"]}, '
          f'p50 {float(loop["latency_p50_us"]):.0f} us, p99 {float(loop["latency_p99_us"]):.0f} '
          'us. Not seen by cProfile: the DDS take, done in C++ by the EventsExecutor before it '
          'calls the callback (in "spin_once own").')
    result: dict[str, Any] = {'loop_under_profiler': loop, 'profiled_s': run_s}
    for name, (file, roots) in PROFILE_ROOTS.items():
        prof = callback_profile(files[name], file, roots, run_s)
        print_profile(name, prof, top)
        print(f'  spin_once own (wait + DDS take + dispatch, wall): '
              f'{prof["spin_once_own_s"]:.1f} s of {run_s:.0f} s')
        prof['functions'] = prof['functions'][:40]
        result[name] = prof
    return result


REALTIME_ROWS = (('realtime_controller', 'plant+controller'),
                 ('realtime_plant_bare', 'plant+bare responder'),
                 ('realtime_plant_bare3', 'plant+bare resp. x3'),
                 ('realtime_bare', 'bare plant+bare resp.'),
                 ('realtime_baseline', 'baseline plant+ctrl'))


def realtime_rounds(session: harness.Session, probe: harness.Probe, seconds: float,
                    rounds: int, baseline: Path | None) -> dict[str, Any]:
    """The realtime rows, ``rounds`` times interleaved (ours, our plant + the bare responder,
    the bare pair, and the baseline source if given), each with the steal during it; each
    row's median round by p99, and every round kept (the ratios are taken within a round)."""
    runs: dict[str, list[dict[str, Any]]] = {key: [] for key, _ in REALTIME_ROWS}
    for i in range(rounds):
        plan = [('realtime_controller',
                 lambda ns: realtime_run(session, probe, ns, False, seconds)),
                ('realtime_plant_bare',
                 lambda ns: realtime_run(session, probe, ns, True, seconds)),
                ('realtime_plant_bare3',
                 lambda ns: realtime_run(session, probe, ns, True, seconds, outputs=3)),
                ('realtime_bare', lambda ns: realtime_bare_pair(
                    session, probe, ns, BARE_CONFIGS[BEST_BARE], seconds))]
        if baseline is not None:
            plan.append(('realtime_baseline', lambda ns: realtime_run(
                session, probe, ns, False, seconds, baseline)))
        for key, run in plan:
            before = cpu_times()
            row = run(f'rt{i}_{key.split("_", 1)[1]}')
            row['steal_pct'] = steal_pct(before, cpu_times())
            runs[key].append(row)
    out: dict[str, Any] = {}
    for key, rows in runs.items():
        if rows:
            out[key] = dict(sorted(rows, key=lambda r: r['latency_p99_us'])[len(rows) // 2])
            out[key]['rounds'] = rows
    out['realtime_bare']['config'] = BEST_BARE
    return out


def print_realtime(results: dict[str, Any]) -> dict[str, float]:
    """The realtime table, round by round; the ratios of ours to the bare pair (median over
    the rounds of the ratio within each round)."""
    print('realtime 1 kHz        round rate[Hz] dropped overrun  p50[us]  p99[us]  max[us] '
          'cpu plant% cpu answer% steal%')
    for key, label in REALTIME_ROWS:
        for i, r in enumerate(results.get(key, {}).get('rounds', [])):
            print(f'{label:<22} {i:4d} {r["rate_hz"]:8.1f} {r["dropped"]:7d} {r["overruns"]:7d} '
                  f'{r["latency_p50_us"]:8.0f} {r["latency_p99_us"]:8.0f} '
                  f'{r["latency_max_us"]:8.0f} {r["cpu_plant_pct"]:10.1f} '
                  f'{r["cpu_answer_pct"]:11.1f} {r["steal_pct"]:6.1f}')
    ours, bare = (results[k]['rounds'] for k in ('realtime_controller', 'realtime_bare'))
    p99 = sorted(o['latency_p99_us'] / b['latency_p99_us'] for o, b in zip(ours, bare))
    dropped = [(o['dropped'], b['dropped']) for o, b in zip(ours, bare)]
    print(f'p99 ours / bare pair, round by round: {", ".join(f"{x:.2f}" for x in p99)}; '
          f'dropped (ours, bare) per round: {dropped}')
    ratios = {'realtime_p99_latency_controller_over_bare': p99[len(p99) // 2]}
    for key, label in (('realtime_plant_bare', 'bare responder'),
                       ('realtime_plant_bare3', 'bare responder with the three outputs')):
        cpu = sorted(o['cpu_answer_pct'] / b['cpu_answer_pct']
                     for o, b in zip(ours, results[key]['rounds']))
        print(f'controller CPU / {label}, round by round: {", ".join(f"{x:.2f}" for x in cpu)}')
        ratios[f'realtime_cpu_controller_over_{key[9:]}'] = cpu[len(cpu) // 2]
    return ratios


def machine_floor(seconds: float) -> dict[str, Any]:
    """What this machine allows any realtime loop: ``cyclictest`` (Debian's rt-tests, C,
    SCHED_FIFO 80, memory locked, a 1 ms interval on each CPU) for ``seconds``, with the steal
    meanwhile. Its wake-ups later than 1 ms are deadlines no program here can keep."""
    import shutil
    import subprocess
    if shutil.which('cyclictest') is None:
        return {'skipped': 'cyclictest not installed (Debian package rt-tests)'}
    before = cpu_times()
    done = subprocess.run(['cyclictest', '-m', '-p', '80', '-i', '1000', '-t', '-a', '-q',
                           '-h', '100000', '-D', f'{max(int(seconds), 1)}'],
                          capture_output=True, text=True)
    steal = steal_pct(before, cpu_times())
    if done.returncode != 0:
        return {'skipped': f'cyclictest failed: {done.stderr.strip()[:200]}'}
    rows = [[int(x) for x in line.split()] for line in done.stdout.splitlines()
            if line[:1].isdigit()]
    threads = len(rows[0]) - 1 if rows else 0
    late = [sum(r[t + 1] for r in rows if r[0] > 1000) for t in range(threads)]
    worst = [max((r[0] for r in rows if r[t + 1]), default=0) for t in range(threads)]
    return {'seconds': seconds, 'threads': threads, 'wakeups_later_than_1ms': late,
            'max_us': worst, 'steal_pct': steal}


def print_floor(floor: dict[str, Any]) -> None:
    if 'skipped' in floor:
        print(f'machine floor: {floor["skipped"]}')
        return
    print(f'machine floor (cyclictest, C, SCHED_FIFO 80, 1 ms, {floor["seconds"]:g} s, one '
          f'thread per CPU): wake-ups later than 1 ms {floor["wakeups_later_than_1ms"]}, max '
          f'{floor["max_us"]} us, steal {floor["steal_pct"]:.1f}%')


def child_started(child: bringup.Child) -> float:
    """Monotonic time ``child`` started (from its /proc start time)."""
    with open(f'/proc/{child.pid}/stat') as f:
        start = int(f.read().rsplit(')', 1)[1].split()[19]) / CLK_TCK
    return time.monotonic() - (time.clock_gettime(time.CLOCK_BOOTTIME) - start)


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
    parser.add_argument('--sweep', action='store_true', help='only measure every bare pair '
                        'configuration (BARE_CONFIGS) for --seconds each')
    parser.add_argument('--profile', action='store_true', help='only profile the callback '
                        'paths of plant and controller at 1 kHz realtime (cProfile, --seconds)')
    parser.add_argument('--repeat', type=int, default=1, help='lockstep rounds (interleaved)')
    parser.add_argument('--rounds', type=int, default=3, help='realtime rounds (interleaved)')
    args = parser.parse_args(argv)
    if args.quick:
        args.seconds, args.steps = 3.0, 3000
    tmp = Path(tempfile.mkdtemp(prefix='rov_bench_'))
    session = harness.Session(tmp, domain_id=150 + os.getpid() % 50)
    session.apply_to_this_process()
    results: dict[str, Any] = {'machine': {'cpus': os.cpu_count(),
                                           'load_avg': os.getloadavg()},
                               'bare_baseline': {'config': BEST_BARE, 'why': BARE_WHY,
                                                 'sweep': BARE_SWEEP}}
    try:
        with harness.Probe('bench') as probe:
            if args.profile:
                results['profile'] = profile_run(session, probe, args.seconds)
                if args.json is not None:
                    args.json.write_text(json.dumps(results, indent=2, default=str) + '\n')
                return 0
            if args.sweep:
                results['sweep'] = sweep(session, probe, args.seconds)
                if args.json is not None:
                    args.json.write_text(json.dumps(results, indent=2) + '\n')
                return 0
            if not args.lockstep_only:
                results.update(realtime_rounds(session, probe, args.seconds, args.rounds,
                                               args.baseline))
                results['machine_floor'] = machine_floor(args.seconds)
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
        print(f'bare baseline: bare plant + bare responder, {BEST_BARE} '
              '(executor/QoS/callback/drive, both sides). ' + BARE_WHY)
        results['ratios'].update(print_realtime(results))
        print_floor(results['machine_floor'])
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

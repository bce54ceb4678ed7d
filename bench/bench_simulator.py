"""Benchmark of the offline simulator against a plain C loop of the same computation.

The workload is the sampled-data ANL closed loop ((27) with the Euler update (31) per control
period, zero-order hold, ``plant_substeps`` RK4 steps of (4)) on the four DOFs of the JHU ROV
(config/jhu_rov.yaml), a sinusoidal reference and per-run initial positions. A *DOF-step* is
one control period of one DOF of one scenario, sub-steps included.

In the same invocation this script

1. builds ``bench/c/sampled_anl_rk4.c`` with ``cc -O2 -march=native`` and ``-O3`` (each single
   threaded and with ``-fopenmp``) into ``bench/_build/``, plus an ``-ffp-contract=off`` build
   that must agree with numba bit for bit;
2. times :func:`rov_control.batch.simulator.simulate` (``record=False``; best of 3 after a warm-up)
   at batch 1, 100, 1000 and 10,000 with durations chosen so that each call does a few million
   DOF-steps, and runs the C loop on exactly the same arrays, checking that its metrics match
   numba's to 1e-9 (relative) and printing both checksums (sum of every metric);
3. times the same batch with body kinematics beside decoupled (the C loop's model) at batch 1
   and 1000 (target body >= 0.8 of decoupled);
4. on one core (numba at one thread, the C loop single-threaded), at batch 1000 and 10,000:
   the SIMD-lanes kernel (:mod:`rov_control.batch.lanes_kernel`, what ``simulate(record=False)``
   runs) against the scalar kernel (``lanes=False``) and the scalar C loop at -O3 (target,
   issue 13: lanes >= 2x C), their metrics compared (lanes = scalar bit for bit), and the
   RK4 lane pass alone (the kernel's own sub-step loop over a block, without the control
   sample): how far the vector units take the plant, and what the control sample costs;
5. times one 600 s, 100 Hz, four-DOF scenario (target <= 0.3 s), start-up in a fresh process
   (import + numba compile from a cold cache, and from the warm on-disk cache) and bag writing.

The fair comparison is numba against the OpenMP C loop at numba's thread count (both use every
core; at batch 1 both run one thread). Targets (issue 2): >= 0.5 of C at batch >= 1000.

Usage: ``python bench/bench_simulator.py [--quick] [--json PATH]`` (``make bench``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time
from typing import Any, Sequence

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from rov_control.batch.steps import METRICS  # noqa: E402
from rov_control.batch.scenario import Scenario, scenarios_from_document  # noqa: E402
from rov_control.batch.simulator import (  # noqa: E402
    batch_arrays, DIVERGENCE_LIMIT, sample_references, simulate)

C_SOURCE = ROOT / 'bench' / 'c' / 'sampled_anl_rk4.c'
BUILD_DIR = ROOT / 'bench' / '_build'
N_DOFS = 4
TOLERANCE = 1e-9
SINGLE_TARGET_S = 0.3
RATIO_TARGET = 0.5
BODY_TARGET = 0.8       # issue 12: runs in the world at >= 0.8 of decoupled ones
LANES_TARGET = 2.0      # issue 13: one core in lanes >= 2x the scalar C loop (batch >= 1000)
FLOPS_PER_SUBSTEP = 52  # RK4 of (4): 4 accelerations x 7 (one division) + 24 for the stages
FLOPS_PER_CONTROL = 42  # (27) + (31) + the metrics, as counted in bench/c/sampled_anl_rk4.c

# The benchmark scenario: ANL on all four DOFs of Table 3, Psi^(0) = 0, a sinusoid per DOF.
BENCH_DOC: dict[str, Any] = {
    'name': 'bench',
    'plant': 'jhu_rov.yaml',
    'kinematics': 'decoupled',      # the C loop's model; measure_kinematics times body beside it
    'controller': {
        'law': 'anl',
        'kp': [500.0, 800.0, 3000.0, 200.0],
        'kd': [300.0, 500.0, 2000.0, 100.0],
        'gamma': {'mass': [1.0] * 4, 'quadratic_drag': [1.0] * 4,
                  'linear_drag': [1.0] * 4, 'buoyancy': [1.0] * 4},
        'psi_hat0': {'mass': [0.0] * 4, 'quadratic_drag': [0.0] * 4,
                     'linear_drag': [0.0] * 4, 'buoyancy': [0.0] * 4},
    },
    'reference': {'type': 'sinusoid', 'amplitude': [1.0, 1.0, 1.0, 0.5],
                  'period': [20.0, 25.0, 30.0, 35.0], 'phase': [0.0] * 4,
                  'offset': [0.0] * 4},
    'duration': 600.0,
    'control_period': 0.01,
    'plant_substeps': 10,
    'initial_state': {'position': [0.1, -0.1, 0.2, 3.0], 'velocity': [0.0] * 4},
}

# C builds: name -> extra flags. 'omp' builds run with numba's thread count.
C_BUILDS = {
    'O2': ['-O2', '-march=native'],
    'O2-omp': ['-O2', '-march=native', '-fopenmp'],
    'O3': ['-O3', '-march=native'],
    'O3-omp': ['-O3', '-march=native', '-fopenmp'],
    'O2-exact': ['-O2', '-march=native', '-ffp-contract=off'],
}

# Subprocess body for start-up timing: import, first call (compile or cache load), second call.
STARTUP_CODE = r"""
import json, sys, time
t0 = time.perf_counter()
from rov_control.batch.scenario import scenarios_from_document
from rov_control.batch.simulator import simulate
t1 = time.perf_counter()
scenarios = scenarios_from_document(json.loads(sys.argv[1]))
t2 = time.perf_counter()
simulate(scenarios)
t3 = time.perf_counter()
simulate(scenarios)
t4 = time.perf_counter()
print(json.dumps({'import_s': t1 - t0, 'parse_s': t2 - t1, 'first_call_s': t3 - t2,
                  'second_call_s': t4 - t3}))
"""


def bench_batch(n_runs: int, duration: float) -> list[Scenario]:
    """``n_runs`` copies of BENCH_DOC for ``duration`` s, each with its own initial position."""
    doc = dict(BENCH_DOC, duration=float(duration))
    (base,) = scenarios_from_document(doc)
    offsets = 1e-3 * (np.arange(n_runs) % 1000)[:, None] * np.array([1.0, -1.0, 0.5, 2.0])
    return [dataclasses.replace(base, initial_position=base.initial_position + offsets[i])
            for i in range(n_runs)]


def metrics_array(result: Any) -> np.ndarray:
    """(B, D, len(METRICS)) in the column order of the kernel (and of the C program)."""
    return np.stack([result.metrics[name] for name in METRICS], axis=-1)


def sequential_sum(values: np.ndarray) -> float:
    """Left-to-right sum in C order, as the C program forms its checksum."""
    return float(np.cumsum(values.ravel())[-1])


def build_c(cc: str, source: Path = C_SOURCE, builds: dict[str, list[str]] | None = None
            ) -> tuple[dict[str, Path], list[str]]:
    """Compile ``source`` in every build of ``builds`` (name -> flags; default C_BUILDS) that
    the compiler accepts, into BUILD_DIR/<source stem>_<name>; returns paths and notes."""
    BUILD_DIR.mkdir(parents=True, exist_ok=True)
    built: dict[str, Path] = {}
    notes: list[str] = []
    for name, flags in (C_BUILDS if builds is None else builds).items():
        exe = BUILD_DIR / f'{source.stem}_{name}'
        cmd = [cc, *flags, '-o', str(exe), str(source), '-lm']
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            notes.append(f'C build {name} failed ({" ".join(cmd)}): {proc.stderr.strip()[:200]}')
            continue
        built[name] = exe
    return built, notes


def write_c_input(path: Path, scenarios: Sequence[Scenario]) -> None:
    """The kernel's arrays in the layout documented at the top of sampled_anl_rk4.c."""
    first = scenarios[0]
    arrays = batch_arrays(scenarios)
    ref = sample_references(scenarios, np.arange(first.n_steps) * first.control_period)
    final_steps = int(min(first.n_steps,
                          max(1, round(0.1 * first.duration / first.control_period))))
    n_b, n_d = arrays['law'].shape
    with open(path, 'wb') as f:
        f.write(b'ANLRK4\0\0')
        np.array([n_b, n_d, first.n_steps, ref.shape[1], first.plant_substeps, final_steps],
                 dtype=np.int64).tofile(f)
        np.array([first.control_period, DIVERGENCE_LIMIT], dtype=np.float64).tofile(f)
        np.asarray(first.is_angle, dtype=np.int64).tofile(f)
        for key in ('kp', 'kd', 'mass', 'd_q', 'd_l', 'buoyancy', 'x0', 'v0', 'gamma',
                    'psi_hat0'):
            np.ascontiguousarray(arrays[key], dtype=np.float64).tofile(f)
        np.ascontiguousarray(ref, dtype=np.float64).tofile(f)


def run_c(exe: Path, input_path: Path, threads: int, shape: tuple[int, ...],
          repeats: int = 1) -> dict[str, Any]:
    """Run the C loop ``repeats`` times; best time, its checksum and metrics."""
    out_path = input_path.with_suffix('.metrics')
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    proc = subprocess.run([str(exe), str(input_path), str(repeats), str(out_path)],
                          capture_output=True, text=True, env=env, check=True)
    fields = dict(item.split('=', 1) for item in proc.stdout.split())
    metrics = np.fromfile(out_path, dtype=np.float64).reshape(shape)
    out_path.unlink()
    return {'threads': int(fields['threads']), 'best_s': float(fields['best_s']),
            'checksum': float(fields['checksum']), 'metrics': metrics}


def max_relative_difference(a: np.ndarray, b: np.ndarray) -> float:
    scale = np.maximum(np.abs(a), np.abs(b))
    diff = np.abs(a - b)
    with np.errstate(invalid='ignore', divide='ignore'):
        rel = np.where(scale > 0, diff / scale, 0.0)
    return float(rel.max())


def time_simulate(scenarios: Sequence[Scenario], repeats: int = 3, **kwargs: Any) -> tuple:
    """Best wall time of ``repeats`` calls (after one warm-up call) and the last result."""
    result = simulate(scenarios, **kwargs)
    best = float('inf')
    for _ in range(repeats):
        started = time.perf_counter()
        result = simulate(scenarios, **kwargs)
        best = min(best, time.perf_counter() - started)
    return best, result


def measure_batch(n_runs: int, duration: float, c_exes: dict[str, Path], threads: int,
                  repeats: int = 3) -> dict[str, Any]:
    """simulate() and every C build on one batch: best of ``repeats`` after a warm-up call.

    The rounds interleave numba and C so that load from other processes on the shared cores
    hits both alike. The ``-ffp-contract=off`` build is a correctness check and runs once.
    """
    scenarios = bench_batch(n_runs, duration)
    n_steps = scenarios[0].n_steps
    dof_steps = n_runs * N_DOFS * n_steps
    result = simulate(scenarios, record=False)  # warm-up, excluded
    prepare_s = float('inf')
    for _ in range(repeats):  # simulate()'s own set-up: stacking and sampling the reference
        started = time.perf_counter()
        batch_arrays(scenarios)
        sample_references(scenarios, np.arange(n_steps) * scenarios[0].control_period)
        prepare_s = min(prepare_s, time.perf_counter() - started)
    numba_metrics = metrics_array(result)
    if not np.all(numba_metrics[..., METRICS.index('steps')] == n_steps):
        raise RuntimeError(f'batch {n_runs}: a loop diverged; the benchmark needs full runs')
    input_path = BUILD_DIR / f'input_{n_runs}.bin'
    write_c_input(input_path, scenarios)
    best = dict.fromkeys(['numba', *c_exes], float('inf'))
    runs: dict[str, dict[str, Any]] = {}
    try:
        for round_ in range(repeats):
            started = time.perf_counter()
            result = simulate(scenarios, record=False)
            best['numba'] = min(best['numba'], time.perf_counter() - started)
            for name, exe in c_exes.items():
                if name.endswith('-exact') and round_ > 0:
                    continue
                runs[name] = run_c(exe, input_path, threads if 'omp' in name else 1,
                                   numba_metrics.shape, repeats=1)
                best[name] = min(best[name], runs[name]['best_s'])
    finally:
        input_path.unlink(missing_ok=True)
    numba_metrics = metrics_array(result)
    row: dict[str, Any] = {'batch': n_runs, 'duration_s': duration, 'dof_steps': dof_steps,
                           'numba_s': best['numba'], 'numba_rate': dof_steps / best['numba'],
                           'prepare_s': prepare_s,
                           'numba_checksum': sequential_sum(numba_metrics), 'c': {}}
    for name, run in runs.items():
        row['c'][name] = {
            'threads': run['threads'], 'best_s': best[name], 'rate': dof_steps / best[name],
            'checksum': run['checksum'],
            'max_rel_diff': max_relative_difference(run['metrics'], numba_metrics),
            'bit_identical': bool(np.array_equal(run['metrics'], numba_metrics)),
        }
    return row


def measure_startup(repeat_warm: int = 1) -> dict[str, Any]:
    """Cold (fresh NUMBA_CACHE_DIR) and warm (same dir again) start-up in new processes."""
    out: dict[str, Any] = {}
    cache = Path(tempfile.mkdtemp(prefix='rov_numba_cache_'))
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get('PYTHONPATH', '')]))
    env.pop('ROV_CONTROL_NO_JIT', None)
    try:
        for label in ['cold'] + ['warm'] * repeat_warm:
            started = time.perf_counter()
            proc = subprocess.run([sys.executable, '-c', STARTUP_CODE, json.dumps(BENCH_DOC)],
                                  capture_output=True, text=True, env=env, cwd=str(ROOT),
                                  check=True)
            wall = time.perf_counter() - started
            data = json.loads(proc.stdout.strip().splitlines()[-1])
            data['process_wall_s'] = wall
            data['compile_or_load_s'] = data['first_call_s'] - data['second_call_s']
            if label not in out or data['process_wall_s'] < out[label]['process_wall_s']:
                out[label] = data
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return out


def measure_bag(result: Any) -> dict[str, Any]:
    try:
        from rov_control.bag.export import write_simulation_bags
    except ImportError as error:
        return {'skipped': f'rov_control.bag.export not available ({error})'}
    out = Path(tempfile.mkdtemp(prefix='rov_bench_bag_'))
    try:
        started = time.perf_counter()
        paths = write_simulation_bags(result, out / 'bag', overwrite=True)
        elapsed = time.perf_counter() - started
        size = sum(f.stat().st_size for f in (out / 'bag').rglob('*') if f.is_file())
        return {'write_s': elapsed, 'bags': len(list(paths)), 'bytes': size}
    except Exception as error:  # noqa: BLE001 - a broken writer is reported, not fatal here
        return {'skipped': f'write_simulation_bags failed: {type(error).__name__}: {error}'}
    finally:
        shutil.rmtree(out, ignore_errors=True)


def format_report(report: dict[str, Any]) -> str:
    lines = []
    threads = report['threads']
    lines.append(f'rov_control offline simulator vs C loop (sampled-data ANL + RK4, 4 DOFs, '
                 f'{BENCH_DOC["plant_substeps"]} RK4 sub-steps per 10 ms period); numba '
                 f'{report["numba_version"]}, {threads} thread(s), layer '
                 f'{report["threading_layer"]}; cc: {report["cc"]}')
    lines.append('rates in million DOF-steps/s; ratio = numba / C; fair = C -O2 OpenMP at '
                 f'{threads} threads; best of 3; load average at start '
                 f'{report["load_average"]:.2f} (other processes share the cores)')
    names = [n for n in ('O2', 'O2-omp', 'O3', 'O3-omp') if n in report['c_builds']]
    header = (f'{"batch":>6} {"dur[s]":>7} {"DOF-steps":>10} {"numba[s]":>8} {"numba":>7}'
              + ''.join(f' {"C " + n:>9}' for n in names)
              + f' {"fair":>6} {"vs O2":>6} {"max rel":>8}')
    lines.append(header)
    for row in report['batches']:
        c = row['c']
        line = (f'{row["batch"]:>6} {row["duration_s"]:>7g} {row["dof_steps"]:>10.3g} '
                f'{row["numba_s"]:>8.3f} {row["numba_rate"] / 1e6:>7.2f}'
                + ''.join(f' {c[n]["rate"] / 1e6:>9.2f}' for n in names))
        fair = c.get('O2-omp', c.get('O2'))
        single = c.get('O2')
        rel = max(v['max_rel_diff'] for v in c.values()) if c else float('nan')
        line += (f' {row["numba_rate"] / fair["rate"] if fair else float("nan"):>6.2f}'
                 f' {row["numba_rate"] / single["rate"] if single else float("nan"):>6.2f}'
                 f' {rel:>8.1e}')
        lines.append(line)
    exact = [row['c']['O2-exact']['bit_identical'] for row in report['batches']
             if 'O2-exact' in row['c']]
    if exact:
        lines.append(f'C -O2 -ffp-contract=off metrics bit-identical to numba: '
                     f'{"yes" if all(exact) else "NO"} (all batches); default gcc contracts '
                     'to FMA, hence the small differences above (tolerance 1e-9)')
    for row in report['batches']:
        c_sum = row['c'].get('O2', row['c'].get('O2-omp', {})).get('checksum', float('nan'))
        lines.append(f'  batch {row["batch"]}: checksum numba {row["numba_checksum"]:.15e} '
                     f'C {c_sum:.15e}; simulate() set-up (stacking, sampling the reference) '
                     f'{row["prepare_s"] * 1e3:.1f} ms of {row["numba_s"] * 1e3:.0f} ms')
    big = [row for row in report['batches'] if row['batch'] >= 1000 and 'O2-omp' in row['c']]
    if big:
        worst = min(row['numba_rate'] / row['c']['O2-omp']['rate'] for row in big)
        lines.append(f'target >= {RATIO_TARGET} of C at batch >= 1000 (fair): worst '
                     f'{worst:.2f} -> {"met" if worst >= RATIO_TARGET else "NOT MET"}')
    for row in report['kinematics']:
        ratio = row['body_over_decoupled']
        lines.append(f'body vs decoupled kinematics, batch {row["batch"]}: body '
                     f'{row["body_rate"] / 1e6:.2f}, decoupled {row["decoupled_rate"] / 1e6:.2f} '
                     f'M DOF-steps/s -> {ratio:.2f} (target >= {BODY_TARGET}: '
                     f'{"met" if ratio >= BODY_TARGET else "NOT MET"})')
    for row in report.get('one_core', []):
        r = row['rates']
        verdict = 'met' if row['lanes_over_c'] >= LANES_TARGET else 'NOT MET'
        lines.append(f'one core, batch {row["batch"]}: lanes {r["lanes"] / 1e6:.2f}, scalar '
                     f'kernel {r["scalar"] / 1e6:.2f}, C -O3 {r["C O3"] / 1e6:.2f} M DOF-steps/s '
                     f'-> lanes/C {row["lanes_over_c"]:.2f} (target >= {LANES_TARGET}: '
                     f'{verdict}), lanes/scalar {row["lanes_over_scalar"]:.2f}; bit-identical '
                     f'{"yes" if row["bit_identical"] else "NO"}')
        lines.append(f'  {row["flops_per_dof_step"]} flops per DOF-step: lanes '
                     f'{row["lanes_gflops"]:.1f} GFLOP/s; the RK4 lane pass alone '
                     f'{r["rk4 pass"] / 1e6:.1f} M DOF-steps/s ({row["rk4_pass_gflops"]:.1f} '
                     'GFLOP/s): the rest is the control sample, run by run')
    single = report['single']
    verdict = 'met' if single['record_s'] <= SINGLE_TARGET_S else 'NOT MET'
    lines.append(f'single 600 s, 100 Hz, 4-DOF scenario: {single["record_s"]:.3f} s with '
                 f'records, {single["no_record_s"]:.3f} s without (target <= '
                 f'{SINGLE_TARGET_S} s: {verdict})')
    for label, data in report['startup'].items():
        lines.append(f'start-up {label} cache: process {data["process_wall_s"]:.2f} s = import '
                     f'{data["import_s"]:.2f} s + first simulate {data["first_call_s"]:.2f} s '
                     f'(compile/load {data["compile_or_load_s"]:.2f} s)')
    bag = report['bag']
    if 'skipped' in bag:
        lines.append(f'bag writing: skipped: {bag["skipped"]}')
    else:
        lines.append(f'bag writing (600 s run, {bag["bags"]} bag, {bag["bytes"] / 1e6:.1f} MB): '
                     f'{bag["write_s"]:.3f} s')
    lines.extend(f'note: {n}' for n in report['notes'])
    return '\n'.join(lines)


def measure_kinematics(n_runs: int, duration: float, repeats: int = 3) -> dict[str, Any]:
    """The same batch with decoupled and with body kinematics (:mod:`rov_sim.kinematics`),
    interleaved rounds, best of ``repeats`` each (issue 12 target: body >= 0.8 of decoupled)."""
    decoupled = bench_batch(n_runs, duration)
    body = [dataclasses.replace(s, kinematics='body') for s in decoupled]
    best = {'decoupled': float('inf'), 'body': float('inf')}
    for batch in (decoupled, body):
        simulate(batch, record=False)          # warm-up (compile or load), excluded
    for _ in range(repeats):
        for name, batch in (('decoupled', decoupled), ('body', body)):
            started = time.perf_counter()
            simulate(batch, record=False)
            best[name] = min(best[name], time.perf_counter() - started)
    dof_steps = n_runs * N_DOFS * decoupled[0].n_steps
    return {'batch': n_runs, 'dof_steps': dof_steps, 'decoupled_s': best['decoupled'],
            'body_s': best['body'], 'body_rate': dof_steps / best['body'],
            'decoupled_rate': dof_steps / best['decoupled'],
            'body_over_decoupled': best['decoupled'] / best['body']}


def measure_one_core(n_runs: int, duration: float, c_exes: dict[str, Path],
                     repeats: int = 3) -> dict[str, Any]:
    """Lanes vs the scalar kernel vs the single-threaded C loop (-O3), numba at one thread;
    interleaved rounds, best of ``repeats``. Also the RK4 lane pass alone on the same number
    of DOF-steps (the plant without the control sample)."""
    import numba

    from rov_control.batch.simulator import run_arrays, scenario_arrays
    from rov_sim.dynamics import rk4_step
    from rov_sim.jit import jit_lanes

    @jit_lanes
    def rk4_pass(x: np.ndarray, v: np.ndarray, tau: np.ndarray, m: np.ndarray,
                 d_q: np.ndarray, d_l: np.ndarray, b: np.ndarray, h: float, passes: int
                 ) -> None:
        for _ in range(passes):
            for lane in range(x.shape[0]):
                x[lane], v[lane] = rk4_step(x[lane], v[lane], tau[lane], m[lane], d_q[lane],
                                            d_l[lane], b[lane], h)

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        scenarios = bench_batch(n_runs, duration)
        first = scenarios[0]
        arrays = scenario_arrays(scenarios)
        ref = sample_references(scenarios, np.arange(first.n_steps) * first.control_period)
        kw = dict(period=first.control_period, substeps=first.plant_substeps,
                  final_steps=max(1, int(round(0.1 * first.duration / first.control_period))),
                  divergence=DIVERGENCE_LIMIT)
        dof_steps = n_runs * N_DOFS * first.n_steps
        input_path = BUILD_DIR / f'input_core_{n_runs}.bin'
        write_c_input(input_path, scenarios)
        lane_state = [np.full(64, 0.1), np.zeros(64), np.full(64, 10.0), np.full(64, 100.0),
                      np.full(64, 50.0), np.full(64, 5.0), np.full(64, 1.0)]
        passes = max(1, dof_steps * first.plant_substeps // 64)
        metrics = {}
        for lanes in (True, False):
            metrics[lanes] = run_arrays(arrays, ref, first.is_angle, lanes=lanes, **kw)[1]
        rk4_pass(*lane_state, 0.001, 1)                    # compile
        best = {'lanes': float('inf'), 'scalar': float('inf'), 'C O3': float('inf'),
                'rk4 pass': float('inf')}
        try:
            for _ in range(repeats):
                for name in best:
                    started = time.perf_counter()
                    if name == 'C O3':
                        run = run_c(c_exes['O3'], input_path, 1,
                                    metrics[True]['sum_dx2'].shape + (len(METRICS),))
                        best[name] = min(best[name], run['best_s'])
                        continue
                    if name == 'rk4 pass':
                        rk4_pass(*lane_state, 0.001, passes)
                    else:
                        run_arrays(arrays, ref, first.is_angle, lanes=name == 'lanes', **kw)
                    best[name] = min(best[name], time.perf_counter() - started)
        finally:
            input_path.unlink(missing_ok=True)
    finally:
        numba.set_num_threads(previous)
    identical = all(np.array_equal(metrics[True][k], metrics[False][k]) for k in metrics[True])
    rates = {name: dof_steps / t for name, t in best.items()}
    flops = FLOPS_PER_CONTROL + FLOPS_PER_SUBSTEP * first.plant_substeps
    return {'batch': n_runs, 'dof_steps': dof_steps, 'seconds': best, 'rates': rates,
            'lanes_over_c': rates['lanes'] / rates['C O3'],
            'lanes_over_scalar': rates['lanes'] / rates['scalar'],
            'bit_identical': identical, 'flops_per_dof_step': flops,
            'lanes_gflops': rates['lanes'] * flops / 1e9,
            'rk4_pass_gflops': rates['rk4 pass'] * FLOPS_PER_SUBSTEP * first.plant_substeps
            / 1e9}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--quick', action='store_true', help='small sizes, for a smoke run')
    parser.add_argument('--json', type=Path, help='also write the results to this JSON file')
    parser.add_argument('--cc', default=os.environ.get('CC', 'cc'), help='C compiler')
    args = parser.parse_args(argv)

    import numba

    threads = int(numba.get_num_threads())
    load_average = os.getloadavg()[0]
    c_exes, notes = build_c(args.cc)
    if args.quick:
        budget = {1: 2e5, 100: 4e5, 1000: 4e5}
    else:
        budget = {1: 3e6, 100: 6e6, 1000: 6e6, 10_000: 6e6}
    simulate(bench_batch(2, 0.1))  # compile (or load the cache) before anything is timed
    rows = []
    for n_runs, dof_steps in budget.items():
        n_steps = max(10, int(round(dof_steps / (n_runs * N_DOFS))))
        rows.append(measure_batch(n_runs, n_steps * BENCH_DOC['control_period'], c_exes,
                                  threads))
    one_core = [measure_one_core(n, max(10, int(round(budget[1000] / (n * N_DOFS))))
                                 * BENCH_DOC['control_period'], c_exes)
                for n in (1000, 10_000) if n in budget and 'O3' in c_exes]
    kinematics = [measure_kinematics(n, max(10, int(round(budget[n] / (n * N_DOFS))))
                                     * BENCH_DOC['control_period']) for n in (1, 1000)]
    (single,) = bench_batch(1, 600.0)
    record_s, single_result = time_simulate([single], record=True)
    no_record_s, _ = time_simulate([single], record=False)
    cc_version = subprocess.run([args.cc, '--version'], capture_output=True,
                                text=True).stdout.splitlines()[:1]
    report = {
        'quick': args.quick, 'threads': threads, 'load_average': load_average,
        'numba_version': numba.__version__,
        'threading_layer': numba.threading_layer(), 'numpy_version': np.__version__,
        'cc': cc_version[0] if cc_version else args.cc,
        'c_builds': {name: C_BUILDS[name] for name in c_exes}, 'batches': rows,
        'kinematics': kinematics, 'one_core': one_core,
        'single': {'duration_s': 600.0, 'record_s': record_s, 'no_record_s': no_record_s},
        'startup': measure_startup(),
        'bag': measure_bag(single_result),
        'notes': notes,
    }
    print(format_report(report))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + '\n')
    failed = any(v['max_rel_diff'] > TOLERANCE for row in rows for v in row['c'].values())
    if failed:
        print(f'error: the C loop and numba disagree by more than {TOLERANCE:g}', file=sys.stderr)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

"""The outputs of ``rov tune`` (:mod:`rov_control.analysis.tune`) in its ``--out`` directory.

- ``controller.yaml``: the tuned gains as the controller node's parameter file (the writer of
  :mod:`rov_control.analysis.parameter_writer`, as ``rov identify --write-params``);
- ``report.md``: the cost of the tuned gains against the design rule on the held-out samples,
  per DOF, the gains, the search and its stop;
- ``convergence.png``: best feasible J so far and the generation's median J per generation;
- ``tradeoff.png``: every evaluated candidate, error term vs effort term, the Pareto front of
  the feasible ones, the design rule and the tuned gains marked;
- ``candidates.csv``: every evaluated candidate (generation, factors, terms, feasibility).

Plots with matplotlib (Agg), as :mod:`rov_control.analysis.evaluation.plots`.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Callable, Mapping, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rov_control.analysis.identification.deploy import units  # noqa: E402
from rov_control.analysis.parameter_writer import (controller_entries, Entry,  # noqa: E402
                                                   parameter_file_text, write_text)
from rov_control.analysis.tune import Evaluation, pareto_front, TuneResult  # noqa: E402
from rov_control.core.laws import LAW_TITLES  # noqa: E402
from rov_control.core.outputs import staged  # noqa: E402
from rov_sim.params import PARAM_NAMES  # noqa: E402

DPI = 110


def factors(result: TuneResult) -> dict[str, list[float]]:
    """Tuned / design rule per searched gain, per DOF."""
    problem = result.problem
    out: dict[str, list[float]] = {}
    for dim, z in zip(problem.dimensions, result.best.z):
        out.setdefault(dim.gain, [1.0] * len(problem.dof_names))[dim.dof] = math.exp(z)
    return out


def write_controller(result: TuneResult, path: Path, command: str) -> Path:
    """The tuned gains (the design rule where not searched) as ``controller.yaml``."""
    problem = result.problem
    names = problem.dof_names
    gains = problem.gains(result.best.z)
    rules = problem.design.describe()
    searched = factors(result)
    held = result.held_out['tuned']
    comments = {'dof_names': f'DOFs of {problem.scenario_path.name}',
                'law': f'tuned for {problem.law}; pd | pid | el | nl | ael | anl | eanl'}
    for name in ('kp', 'kd', 'ki', 'epsilon', *(f'gamma.{p}' for p in PARAM_NAMES)):
        unit = f'{units(name, names)} ' if name in ('kp', 'kd', 'ki', 'epsilon') else ''
        base = name.split('.')[0]
        factor = searched.get(name) or searched.get(base)
        if factor is not None:
            what = ', '.join(f'{d} {f:.3g}' for d, f in zip(names, factor))
            comments[name] = (f'{unit}tuned by rov tune: {what} x the design rule '
                              f'({rules[name]})')
        else:
            comments[name] = f'{unit}design rule {rules[name]} (not searched for {problem.law})'
    model_note = (f'the EL/NL model the search used ({problem.scenario_path.name}, plant '
                  f'{problem.plant_source})')
    for p in PARAM_NAMES:
        comments[f'model.{p}'] = f'{model_note} {units(p, names)}'
        comments[f'psi_hat0.{p}'] = f'Psi^(0) of {problem.scenario_path.name} {units(p, names)}'
    header = [f'Written by `{command}`: the gains of {problem.law} of lowest cost J over the '
              f'Monte Carlo conditions of the tune file (report.md beside this file); on '
              f'{problem.config.held_out} held-out samples per case J = {held.cost:.4g} vs '
              f'{result.held_out["design rule"].cost:.4g} for the design rule.',
              'Use: ros2 run rov_control controller --ros-args --params-file controller.yaml '
              "(parameters not listed keep the node's defaults, config/controller.yaml)."]
    controller = problem.scenario.controller
    entries = controller_entries(names, problem.law, gains, controller.model,
                                 controller.psi_hat0, comments)
    kinematics = controller.kinematics or problem.scenario.kinematics
    entries.insert(2, Entry('kinematics', kinematics, (
        f"the errors' frame the gains were tuned with ({problem.scenario_path.name}); body: "
        'errors rotated by the heading, for a vehicle in the world (needs surge and sway '
        'with yaw); decoupled: per DOF (read-only)')))
    return write_text(path, parameter_file_text('controller', entries, header))


def write_candidates(result: TuneResult, path: Path) -> Path:
    problem = result.problem
    labels = [d.label(problem.dof_names) for d in problem.dimensions]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, 'w', newline='') as handle:
        writer = csv.writer(handle)
        writer.writerow(['generation', 'index', 'feasible', 'cost', 'error', 'effort',
                         'diverged_share', 'saturation_share', 'objective', 'reason',
                         *[f'factor {label}' for label in labels]])
        for c in result.candidates:
            e = c.evaluation
            writer.writerow([c.generation, c.index, int(e.feasible), f'{e.cost:.6g}',
                             f'{e.error:.6g}', f'{e.effort:.6g}', f'{e.diverged_share:.4g}',
                             f'{e.saturation_share:.4g}', f'{e.objective:.6g}', e.reason,
                             *[f'{math.exp(z):.6g}' for z in c.z]])
    return path


def plot_convergence(result: TuneResult, path: Path) -> Path:
    gens = result.generations()
    x = np.arange(len(gens))
    best, median, infeasible = [], [], []
    running = math.inf
    for group in gens:
        costs = [c.evaluation.cost for c in group if c.evaluation.feasible]
        if costs:
            running = min(running, min(costs))
        best.append(running)
        median.append(float(np.median(costs)) if costs else math.nan)
        infeasible.append(sum(not c.evaluation.feasible for c in group))
    fig, (ax, bars) = plt.subplots(2, 1, figsize=(7.5, 5.5), sharex=True,
                                   gridspec_kw={'height_ratios': (3, 1)})
    ax.plot(x, median, 'o-', color='tab:gray', ms=4, label='generation median J (feasible)')
    ax.plot(x, best, 's-', color='tab:blue', ms=4, label='best feasible J so far')
    start = result.start.evaluation
    if start.feasible:
        ax.axhline(start.cost, color='tab:red', ls='--', lw=1,
                   label=f'start ({result.problem.config.start:g} x {result.problem.baseline})')
    finite = [v for v in (*best, *median) if math.isfinite(v) and v > 0]
    if finite and max(finite) / min(finite) > 10:
        ax.set_yscale('log')
    ax.set_ylabel('cost J (tuned-on samples)')
    ax.set_title(f'rov tune {LAW_TITLES[result.problem.law]}: convergence of CMA-ES')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(loc='upper right', fontsize=8)
    sizes = np.array([len(group) for group in gens])
    bars.bar(x, np.array(infeasible) / sizes, color='tab:red', alpha=0.7, width=0.6)
    bars.set_ylim(0, 1)
    bars.set_ylabel('infeasible\nshare', fontsize=9)
    bars.set_xlabel('generation (0: the start)')
    bars.grid(True, axis='y', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _limits(values: np.ndarray) -> tuple[float, float]:
    """Log-axis limits around positive finite ``values``, padded by 25%."""
    v = values[np.isfinite(values) & (values > 0)]
    if v.size == 0:
        return 1e-3, 1.0
    lo, hi = float(v.min()), float(v.max())
    if hi / lo < 1.5:
        mid = math.sqrt(lo * hi)
        lo, hi = mid / 1.25, mid * 1.25
    return lo / 1.25, hi * 1.25


def plot_tradeoff(result: TuneResult, path: Path) -> Path:
    """Error term vs effort term of every candidate, on the range of the feasible ones (and the
    tuned and start points when they are near it); what lies beyond is counted in the legend,
    a start far off the range is pointed at from the edge."""
    cands = result.candidates
    error = np.array([c.evaluation.error for c in cands])
    effort = np.array([c.evaluation.effort for c in cands])
    finite = np.isfinite(error) & np.isfinite(effort) & (error > 0) & (effort > 0)
    ok = np.array([c.evaluation.feasible for c in cands]) & finite
    gen = np.array([c.generation for c in cands])
    start, best = result.start.evaluation, result.best.evaluation
    near = ok if ok.any() else finite
    xlim, ylim = _limits(effort[near]), _limits(error[near])

    def inside(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (x >= xlim[0]) & (x <= xlim[1]) & (y >= ylim[0]) & (y <= ylim[1])

    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    bad = ~ok
    shown = bad & finite & inside(effort, error)
    if bad.any():
        off = int(bad.sum() - shown.sum())
        more = f'; {off} off the axes' if off else ''
        ax.scatter(effort[shown], error[shown], marker='x', color='0.6', s=18,
                   label=f'infeasible ({int(bad.sum())}{more})')
    points = ax.scatter(effort[ok], error[ok], c=gen[ok], cmap='viridis', s=16,
                        label=f'feasible ({int(ok.sum())})')
    fig.colorbar(points, ax=ax, label='generation')
    index = np.flatnonzero(ok)
    if index.size:
        front = index[pareto_front(error[ok], effort[ok])]
        ax.plot(effort[front], error[front], '-', color='tab:orange', lw=1.5,
                drawstyle='steps-post', label=f'Pareto front ({front.size})')
        ax.scatter(effort[front], error[front], facecolors='none', edgecolors='tab:orange',
                   s=50)
    label = (f'start ({result.problem.baseline})' if result.problem.config.start == 1.0
             else 'start')
    sx, sy = np.array([start.effort]), np.array([start.error])
    if np.isfinite(sx[0]) and np.isfinite(sy[0]) and inside(sx, sy)[0]:
        ax.scatter(sx, sy, marker='*', s=200, color='tab:red', edgecolors='k', zorder=5,
                   label=label + ('' if start.feasible else ', infeasible'))
    else:
        ax.plot([], [], marker='*', ms=12, ls='none', color='tab:red', mec='k',
                label=f'{label}, off the axes:\neffort {start.effort:.3g}, error '
                f'{start.error:.3g}{"" if start.feasible else " (infeasible)"}')
    ax.scatter([best.effort], [best.error], marker='D', s=70, color='tab:blue',
               edgecolors='k', zorder=5, label=f'tuned (J = {best.cost:.3g})')
    w = result.problem.config.effort_weight
    if w > 0 and best.feasible:                  # the iso-cost line through the tuned gains
        xs = np.geomspace(xlim[0], xlim[1], 200)
        ys = best.cost - w * xs
        keep = ys > ylim[0]
        ax.plot(xs[keep], ys[keep], ':', color='tab:blue', lw=1,
                label=f'J = {best.cost:.3g} (effort weight {w:g})')
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.set_xlim(xlim)
    ax.set_ylim(ylim)
    ax.set_xlabel('effort: mean τ² / τ_ff² (mean over runs and DOFs)')
    ax.set_ylabel('error: rms(x_d − x) / A (mean over runs and DOFs)')
    ax.set_title(f'rov tune {LAW_TITLES[result.problem.law]}: error vs effort, every candidate')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend(fontsize=8, loc='best', framealpha=0.85)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def _row(name: str, e: Evaluation) -> str:
    return (f'| {name} | {e.cost:.4g} | {e.error:.4g} | {e.effort:.4g} | '
            f'{e.diverged_share:.1%} | {e.saturation_share:.1%} | '
            f'{"yes" if e.feasible else "no: " + e.reason} |')


def report_text(result: TuneResult, command: str, paths: Sequence[Path]) -> str:
    problem = result.problem
    cfg = problem.config
    names = problem.dof_names
    held = result.held_out
    base = problem.baseline
    tuned, rule = held['tuned'], held[base]
    gain = (1.0 - tuned.cost / rule.cost) if rule.feasible and rule.cost > 0 else math.nan
    n_eval = len(result.candidates)
    searched = ', '.join(dict.fromkeys(d.gain for d in problem.dimensions))
    lines = [
        f'# rov tune: {LAW_TITLES[problem.law]} on {problem.scenario_path.name}', '',
        f'`{command}`', '',
        f'Searched {len(problem.dimensions)} numbers ({searched} per DOF of '
        f'{", ".join(names)}) '
        f'by CMA-ES (pycma, population {cfg.population}, seed {cfg.seed}, sigma0 {cfg.sigma0:g} '
        f'in ln(g / g_0), bounds [{cfg.bounds[0]:g}, {cfg.bounds[1]:g}] x the {base} g_0), '
        f'from {cfg.start:g} x the {base}; {n_eval} candidates evaluated, stop: '
        f'{result.stop}. {result.seconds:.1f} s ({result.kernel_seconds:.1f} s in the kernel, '
        f'{result.dof_steps / max(result.kernel_seconds, 1e-9):.3g} DOF-steps/s).', '',
        '## Cost', '',
        'J = mean over runs and DOFs of rms(x_d - x)_i / A_i + w x mean over runs and DOFs of '
        f'mean(tau_i^2) / tau_ff,i^2, w = {cfg.effort_weight:g} (true errors, commanded '
        'thrust; A_i the reference amplitude, tau_ff,i the peak feed-forward thrust). '
        f'Infeasible: a diverged run (|x_d - x| > {cfg.divergence_factor:g} A_i), or the '
        f'thrust clipped in more than {cfg.max_saturation_share:.1%} of the steps of a DOF in '
        'the cases with a limit.', '',
        problem.conditions_text(), '',
        f'## Held-out samples: tuned vs the {base}', '',
        '| gains | J | error term | effort term | diverged | clipped (limited cases) | '
        'feasible |', '|---|---|---|---|---|---|---|',
        _row('tuned', tuned), _row(f'{base} ({problem.baseline_source})', rule)]
    if 'start' in held:
        lines.append(_row(f'start ({cfg.start:g} x {base})', held['start']))
    side = 'below' if gain >= 0 else 'above'
    lines += ['', f'Tuned J is {abs(gain):.1%} {side} that of the {base}.'
              if math.isfinite(gain) else f'The {base}: infeasible on these conditions.', '']
    if not tuned.feasible:
        lines += [f'The tuned gains meet the constraints on the tuned-on samples but not on '
                  f'the held-out ones ({tuned.reason}): the constraint binds at the optimum; '
                  'more conditions.runs, or a tighter bound while tuning, leaves a margin.', '']
    lines += [f'| DOF | rms(x_d - x) tuned | {base} | mean tau^2 tuned | {base} |',
              '|---|---|---|---|---|']
    for j, d in enumerate(names):
        u = 'rad' if d == 'yaw' else 'm'
        t = 'N m' if d == 'yaw' else 'N'
        lines.append(f'| {d} | {tuned.error_per_dof[j]:.4g} {u} | {rule.error_per_dof[j]:.4g} '
                     f'{u} | {tuned.effort_per_dof[j]:.4g} {t}^2 | '
                     f'{rule.effort_per_dof[j]:.4g} {t}^2 |')
    lines += ['', f'## Gains (tuned / {base})', '',
              '| gain | ' + ' | '.join(names) + ' |', '|---|' + '---|' * len(names)]
    for gain_name, values in factors(result).items():
        lines.append(f'| {gain_name} | ' + ' | '.join(f'{v:.3g}' for v in values) + ' |')
    lines += ['', f'The gains themselves are in controller.yaml (with the {base} of each).',
              '', '## Search', '',
              f'On the tuned-on samples: start J = {result.start.evaluation.cost:.4g}'
              f'{"" if result.start.evaluation.feasible else " (infeasible)"}, best J = '
              f'{result.best.evaluation.cost:.4g} (generation {result.best.generation}); '
              f'{sum(not c.evaluation.feasible for c in result.candidates)} of {n_eval} '
              'candidates infeasible.', '',
              '![convergence](convergence.png)', '', '![trade-off](tradeoff.png)', '',
              'Files: ' + ', '.join(p.name for p in paths) + '.', '']
    return '\n'.join(lines)


Writer = Callable[[TuneResult, Path, str], Path]
"""A file of the outputs: (result, path, command) -> path."""


def write_outputs(result: TuneResult, out: Path, command: str,
                  files: Mapping[str, tuple[str, Writer]] | None = None) -> dict[str, Path]:
    """The gain files (``files``: key -> (file name, writer); default controller.yaml by
    :func:`write_controller`), candidates.csv, the two plots and report.md in ``out``; all or
    nothing (:func:`rov_control.core.outputs.staged`): written next to ``out`` and moved in
    once complete, report.md last; other files of an existing ``out`` are left alone."""
    out = Path(out)
    chosen = files or {'controller': ('controller.yaml', write_controller)}
    with staged(out, last=('report.md',)) as work:
        paths = {key: write(result, work / name, command)
                 for key, (name, write) in chosen.items()}
        paths.update({'candidates': write_candidates(result, work / 'candidates.csv'),
                      'convergence': plot_convergence(result, work / 'convergence.png'),
                      'tradeoff': plot_tradeoff(result, work / 'tradeoff.png')})
        paths['report'] = write_text(work / 'report.md', report_text(
            result, command, [*paths.values(), work / 'report.md']))
    return {key: out / path.name for key, path in paths.items()}

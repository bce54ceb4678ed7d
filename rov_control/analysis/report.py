"""The study's outputs: ``report.md``, ``results.json`` and the figures.

``report.md``: what ran (scenario, plant, gains, reference, timing), the claims table (one row
per claim and DOF: measured numbers, threshold, PASS/FAIL/N/A, with each claim's justification
below it), the ranking of the laws per DOF by RMS tracking error and by control effort, the
largest ROS-vs-offline difference, and the figures inline (the paper's Figures 1-6 for every
DOF: errors for PD/EL/NL and for the PID baseline (7), which the paper does not plot, estimates
and errors for AEL/ANL/εANL; and a comparison figure).
"""

from __future__ import annotations

from concurrent.futures import Future
import dataclasses
import json
import math
import os
from pathlib import Path
from types import TracebackType
from typing import Any, Callable, Sequence, TYPE_CHECKING

import numpy as np

from rov_control.analysis.claims import ADAPTIVE, Claim, FAIL, NA, PASS
from rov_control.analysis.workers import Workers
from rov_control.core.laws import LAW_NAMES
from rov_control.core.reference import Knots
from rov_sim.params import PARAM_NAMES

if TYPE_CHECKING:
    from rov_control.analysis.evaluation import RunData
    from rov_control.analysis.study_result import StudyResult

UNITS = {'x': ('m', 'rad'), 'v': ('m/s', 'rad/s'), 'tau': ('N', 'N m')}
DOF_LABEL = {'surge': 'surge (x₁)', 'sway': 'sway (x₂)', 'heave': 'heave (x₃)', 'yaw': 'yaw (x₄)'}


def unit(kind: str, dof: str) -> str:
    return UNITS[kind][dof == 'yaw']


# --- figures ---------------------------------------------------------------------------------

def one_dof(run: RunData, j: int) -> RunData:
    """``run`` reduced to its DOF ``j`` (a quarter of the data to send to a worker)."""
    psi = run.psi_hat[:, j:j + 1] if run.psi_hat is not None else None
    plant = run.plant_psi[j:j + 1] if run.plant_psi is not None else None
    return dataclasses.replace(run, laws=run.laws[j:j + 1], dof_names=run.dof_names[j:j + 1],
                               dx=run.dx[:, j:j + 1], dv=run.dv[:, j:j + 1],
                               tau=run.tau[:, j:j + 1], psi_hat=psi, plant_psi=plant,
                               metadata={})


def _draw(kind: str, runs: Sequence[RunData], j: int, path: Path) -> Path:
    from rov_control.analysis.evaluation import plots
    if kind == 'comparison':
        return plots.plot_comparison(runs, path)
    if kind == 'estimates':
        return plots.plot_estimates(runs[0], j, path)
    return plots.plot_errors(runs[0], j, path)


def _draw_job(job: tuple[str, Sequence[RunData], int, Path]) -> Path:
    return _draw(*job)


def figure_kind(run: RunData) -> str:
    """``estimates`` (Figs. 4-6) for an adaptive law with estimates, else ``errors`` (1-3)."""
    return 'estimates' if run.law in ADAPTIVE and run.psi_hat is not None else 'errors'


class FigureWriter:
    """Draws the figures in worker processes as the runs become available.

    One paper figure per law and DOF (:meth:`add_run`, while other runs are still being
    recorded), then the comparison figure (:meth:`finish`). Use as a context manager: the
    workers (:class:`rov_control.analysis.workers.Workers`) are this process's children, which
    only it stops; an exception (Ctrl-C, SIGTERM) kills them.
    """

    def __init__(self, out: Path, *, workers: int | None = None,
                 progress: Callable[..., None] | None = None) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.progress = progress
        self.workers = Workers(workers or max(1, min(2, os.cpu_count() or 1)))
        self.pending: list[tuple[str, Future[Path]]] = []

    def add_run(self, run: RunData) -> None:
        kind = figure_kind(run)
        for j, dof in enumerate(run.dof_names):
            path = self.out / f'{run.label}_{dof}_{kind}.png'
            job = (kind, [one_dof(run, j)], 0, path)
            self.pending.append((f'{run.label} {dof} ({kind})',
                                 self.workers.submit(_draw_job, job)))

    def finish(self, runs: Sequence[RunData]) -> list[Path]:
        """Draw the comparison of ``runs``, wait for every figure; the paths in order."""
        job = ('comparison', list(runs), -1, self.out / 'comparison.png')
        self.pending.append(('comparison', self.workers.submit(_draw_job, job)))
        paths = []
        for name, pending in self.pending:
            paths.append(pending.result())
            if self.progress is not None:
                self.progress(f'figures: {name}', key='figures', force=False)
        return paths

    def __enter__(self) -> FigureWriter:
        self.workers.__enter__()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.workers.__exit__(kind, value, traceback)


def write_figures(runs: Sequence[RunData], out: Path, *,
                  progress: Callable[..., None] | None = None) -> list[Path]:
    """Every figure of ``runs`` (see :class:`FigureWriter`)."""
    with FigureWriter(out, progress=progress) as writer:
        for run in runs:
            writer.add_run(run)
        return writer.finish(runs)


# --- tables ----------------------------------------------------------------------------------

def _num(x: float) -> str:
    if x is None or not math.isfinite(x):
        return '–'
    return f'{x:.4g}'


def _rms_tau(metrics: Any, j: int) -> float:
    duration = max(metrics.duration, 1e-12)
    return float(np.sqrt(metrics.int_tau2[j] / duration))


def rankings(result: StudyResult) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """Per DOF: laws ordered by RMS Δx (tracking) and by RMS τ (effort)."""
    out: dict[str, dict[str, list[dict[str, Any]]]] = {}
    first = next(iter(result.metrics.values()))
    for j, dof in enumerate(first.dof_names):
        rows = [{'law': law, 'rms_dx': float(m.rms_dx[j]), 'rms_dv': float(m.rms_dv[j]),
                 'final_rms_dx': float(m.final_rms_dx[j]), 'rms_tau': _rms_tau(m, j),
                 'mean_abs_tau': float(m.mean_abs_tau[j])} for law, m in result.metrics.items()]
        out[dof] = {'tracking': sorted(rows, key=lambda r: r['rms_dx']),
                    'effort': sorted(rows, key=lambda r: r['rms_tau'])}
    return out


def _claims_table(claims: Sequence[Claim]) -> list[str]:
    lines = ['| # | Claim | Source | DOF | Measured | Threshold | Result |',
             '|---|---|---|---|---|---|---|']
    for i, claim in enumerate(claims, 1):
        for check in claim.checks:
            mark = {PASS: '**PASS**', FAIL: '**FAIL**', NA: 'N/A'}[check.verdict]
            cells = [str(i), claim.statement, claim.source, check.dof, check.summary,
                     check.threshold, mark]
            lines.append('| ' + ' | '.join(_cell(c) for c in cells) + ' |')
    return lines


def _cell(text: str) -> str:
    """Text for a Markdown table cell (a bare | would end the cell)."""
    return text.replace('|', '\\|')


def _floats(values: Any) -> str:
    return '[' + ', '.join(f'{float(v):g}' for v in np.ravel(values)) + ']'


def _scenario_section(result: StudyResult) -> list[str]:
    first = next(iter(result.scenarios.values()))
    names = first.dof_names
    o = result.options
    title = f'Scenario file: `{o.scenario}`'
    if o.duration:
        title += f' (duration overridden: {o.duration:g} s)'
    if o.dofs:
        title += f' (DOFs selected: {", ".join(o.dofs)})'
    lines = [title, '',
             f'- laws: {", ".join(LAW_NAMES[k] for k in result.scenarios)}; DOFs: '
             f'{", ".join(names)}',
             f'- duration {first.duration:g} s, control period T = {first.control_period:g} s '
             f'(zero-order hold), plant RK4 with {first.plant_substeps} sub-steps per period',
             f'- initial position {_floats(first.initial_position)}, velocity '
             f'{_floats(first.initial_velocity)}',
             f'- reference: {_reference_text(first)}', '',
             '| DOF | m | d_Q | d_L | b | k_p | k_d | k_i | γ_m | γ_dQ | γ_dL | γ_b | ε | Ψ̂(0) |',
             '|---|---|---|---|---|---|---|---|---|---|---|---|---|---|']
    c = first.controller
    for j, dof in enumerate(names):
        plant = [_num(v) for v in first.plant.psi[j]]
        gamma = [_num(v) for v in c.gamma[j]]
        lines.append(f'| {dof} | ' + ' | '.join(plant) + f' | {_num(c.kp[j])} | '
                     f'{_num(c.kd[j])} | {_num(c.ki[j])} | ' + ' | '.join(gamma)
                     + f' | {_num(c.epsilon[j])} | '
                     + ', '.join(_num(v) for v in c.psi_hat0[j]) + ' |')
    lines += ['', 'Units: SI (m, rad, s, N, N m); plant Ψ = [m, d_Q, d_L, b] of Table 3; k_i '
              'is read by PID (7) only. EL and '
              'NL use the true plant parameters; the adaptive laws start from Ψ̂(0). The '
              'design rule of every gain is documented in the scenario file:', '',
              '<details><summary>scenario file</summary>', '', '```yaml',
              result.scenario_text.rstrip(), '```', '', '</details>', '']
    return lines


def _reference_text(scenario: Any) -> str:
    ref = scenario.reference
    document = scenario.document.get('reference') if hasattr(scenario, 'document') else None
    if isinstance(ref, Knots):
        kind = document.get('type', 'knots') if isinstance(document, dict) else 'knots'
        keys = ', '.join(f'{k} {v}' for k, v in document.items() if k != 'type') if isinstance(
            document, dict) else ''
        return (f'{kind} ({keys}): {len(ref.times)} knots over {ref.times[-1] - ref.times[0]:g} '
                's, quintic Hermite between them')
    fields = getattr(ref, '__dataclass_fields__', {})
    parts = [f'{k} {_floats(getattr(ref, k))}' for k in fields
             if np.ndim(getattr(ref, k)) <= 1]
    return f'{type(ref).__name__.lower()}: ' + ', '.join(parts)


def _ranking_section(result: StudyResult) -> list[str]:
    lines = []
    for dof, table in rankings(result).items():
        lines += [f'**{DOF_LABEL.get(dof, dof)}**', '',
                  f'| Rank | Tracking: law, RMS Δx [{unit("x", dof)}] | its RMS Δv '
                  f'[{unit("v", dof)}] | its final-window RMS Δx | Effort: law, RMS τ '
                  f'[{unit("tau", dof)}] | its mean abs τ |',
                  '|---|---|---|---|---|---|']
        for rank, (a, b) in enumerate(zip(table['tracking'], table['effort']), 1):
            lines.append(f'| {rank} | {LAW_NAMES[a["law"]]} {_num(a["rms_dx"])} | '
                         f'{_num(a["rms_dv"])} | {_num(a["final_rms_dx"])} | '
                         f'{LAW_NAMES[b["law"]]} {_num(b["rms_tau"])} | '
                         f'{_num(b["mean_abs_tau"])} |')
        lines.append('')
    return lines


def _comparison_section(result: StudyResult, out: Path) -> list[str]:
    comp = result.comparison
    if comp is None:
        return ['No ROS run of this scenario to compare with: run `rov study` (without '
                '`--offline`) for the lockstep ROS graphs.', '']
    lines = [f'Largest |ROS − offline| over every step, DOF and law: '
             f'**{comp.max_difference:.3g}** (docs/design.md: a lockstep run and an offline run '
             'of the same scenario agree to 1e-9).', '',
             '| Law | Δx | Δv | τ | Ψ̂ | ROS bag |', '|---|---|---|---|---|---|']
    for law, row in comp.per_law.items():
        lines.append(f'| {LAW_NAMES[law]} | ' + ' | '.join(
            f'{row.get(k, float("nan")):.2e}' for k in ('dx', 'dv', 'tau', 'psi_hat'))
            + f' | `{os.path.relpath(comp.ros_bags[law], out)}` |')
    return lines + ['']


def _figures_section(result: StudyResult, out: Path) -> list[str]:
    lines = []
    by_dof: dict[str, list[Path]] = {}
    comparison = None
    for path in result.figures:
        if path.name == 'comparison.png':
            comparison = path
            continue
        dof = path.stem.split('_')[1]
        by_dof.setdefault(dof, []).append(path)
    if comparison is not None:
        lines += ['### Comparison of the laws', '',
                  f'![comparison]({os.path.relpath(comparison, out)})', '']
    for dof, paths in by_dof.items():
        lines += [f'### {DOF_LABEL.get(dof, dof)}', '']
        for path in paths:
            law = path.stem.split('_')[0]
            lines += [f'![{LAW_NAMES[law]} {dof}]({os.path.relpath(path, out)})', '']
    return lines


def write_report(result: StudyResult, path: Path) -> Path:
    path = Path(path)
    out = path.parent
    claims = result.claims
    counts = {v: sum(c.verdict == v for c in claims) for v in (PASS, FAIL, NA)}
    source = ('ROS 2: plant, controller, reference and recorder as separate processes in '
              'lockstep, one graph per law' if result.source == 'ros'
              else 'the offline sampled-data simulator (`rov study --offline`)')
    t = result.timing
    name = next(iter(result.scenarios.values())).name if result.scenarios else 'section4'
    title = ('# Section 4 reproduced: model-based trajectory tracking of the JHU ROV'
             if name == 'section4' else f'# Study `{name}`: model-based trajectory tracking of '
             'the JHU ROV, the laws of Section 3 and PID (7)')
    verdicts = (f'Claims: {counts[PASS]} PASS, {counts[FAIL]} FAIL, {counts[NA]} N/A of '
                f'{len(claims)}' if claims else
                f'Δx → 0 in body coordinates holds for '
                f'{sum(r.dx_to_zero for r in result.tracking)} of {len(result.tracking)} laws')
    lines = [title, '',
             f'Runs from {source}. {verdicts}. Wall time {t.get("total_s", 0):.1f} s'
             + (f' (ROS graphs {t["ros_s"]:.1f} s)' if 'ros_s' in t else '') + '.', '',
             '## Scenario and gains', '']
    lines += _scenario_section(result)
    lines += ['## Claims of Section 4 and of the conclusion', '',
              'Criteria as in `test/core/test_paper_claims.py` '
              '(`rov_control/analysis/claims.py`). The claims about the continuous-time loop '
              'compare the run at T with an offline companion run at T/2. Analysis window: '
              f'{result.options.window:g} s; "final" = the last window.', '']
    if not claims:
        lines += [f'Not judged here: {result.claims_note}', '']
    lines += _claims_table(claims)
    lines += ['', '**Justifications of the thresholds**', '']
    for i, claim in enumerate(claims, 1):
        lines.append(f'{i}. *{claim.statement}* ({claim.source}): {claim.justification}')
    lines += ['', 'Not covered by this scenario: the conclusion\'s exception "except setpoint '
              'regulation" (a setpoint is not tracked here) and the robustness remarks of '
              'Sec. 5 (noise, thrusters, unmodelled dynamics).', '',
              '## Ranking of the laws per DOF', '',
              'Tracking: RMS of Δx over the whole run (transient included). Effort: RMS of the '
              'held thrust τ, √(∫τ² dt / duration).', '']
    lines += _ranking_section(result)
    if result.tracking_text:
        lines += ['## The vehicle in the world: Δx, Δv → 0 in body coordinates', '']
        lines += result.tracking_text
        if result.paths_figure is not None:
            lines += [f'![paths]({os.path.relpath(result.paths_figure, out)})', '',
                      'Top view of the reference (grey), the vehicle with the errors of (7) '
                      '(blue) and the naive vehicle (red, dashed; clipped where it leaves the '
                      'track).',
                      '']
    lines += ['## ROS run vs offline run', '']
    lines += _comparison_section(result, out)
    lines += ['## Timing', '', '| Phase | Wall time [s] |', '|---|---|']
    lines += [f'| {k.removesuffix("_s").replace("_", " ")} | {v:.1f} |' for k, v in t.items()]
    lines += ['', f'CPU time of the study and every process it started: {result.cpu_s:.0f} s '
              f'on {os.cpu_count()} CPUs.']
    if result.ros_runs:
        lines += ['', '| Law | ROS wall [s] | steps | steps/s |', '|---|---|---|---|']
        for law, row in result.ros_runs.items():
            lines.append(f'| {LAW_NAMES[law]} | {row["wall_s"]:.1f} | {int(row["steps"])} | '
                         f'{row["steps_per_s"]:.0f} |')
    lines += ['', '## Figures', '',
              "The paper's Figures 1-6 for every DOF (PD, EL, NL: Δv and Δx; AEL, ANL, εANL: "
              'the estimates m̂, d̂_Q, d̂_L, b̂ with the plant value dashed, Δv and Δx), and the '
              'same Δv and Δx for the PID baseline (7), which the paper does not plot.', '']
    lines += _figures_section(result, out)
    bags = ', '.join(f'`{os.path.relpath(p, out)}`' for p in result.bags.values())
    lines += ['## Files', '', f'- bags: {bags}', '- `results.json`: every number of this report',
              '']
    path.write_text('\n'.join(lines), encoding='utf-8')
    return path


# --- results.json ----------------------------------------------------------------------------

def results_document(result: StudyResult, out: Path | None = None) -> dict[str, Any]:
    """Every number of the study; its paths relative to ``out`` (where results.json is,
    default the study's directory)."""
    out = Path(result.options.out if out is None else out)
    o = result.options
    return {
        'scenario': str(o.scenario), 'source': result.source,
        'options': {'duration': o.duration, 'laws': list(o.laws or []),
                    'dofs': list(o.dofs or []), 'offline': o.offline, 'jobs': o.jobs,
                    'window_s': o.window},
        'laws': list(result.scenarios),
        'dof_names': list(next(iter(result.scenarios.values())).dof_names),
        'timing_s': result.timing, 'cpu_s': result.cpu_s, 'ros_runs': result.ros_runs,
        'claims': [{'key': c.key, 'statement': c.statement, 'source': c.source,
                    'verdict': c.verdict, 'justification': c.justification,
                    'checks': [{'dof': k.dof, 'verdict': k.verdict, 'measured': dict(k.measured),
                                'summary': k.summary, 'threshold': k.threshold}
                               for k in c.checks]} for c in result.claims],
        'metrics': {law: m.as_dict() for law, m in result.metrics.items()},
        'ranking': rankings(result),
        'ros_vs_offline': None if result.comparison is None else {
            'max_difference': result.comparison.max_difference,
            'per_law': result.comparison.per_law},
        'bags': {law: os.path.relpath(p, out) for law, p in result.bags.items()},
        'figures': [os.path.relpath(p, out) for p in result.figures],
        'parameters': PARAM_NAMES,
        'body_frame_tracking': [dataclasses.asdict(row) | {'dx_to_zero': row.dx_to_zero,
                                                           'dv_to_zero': row.dv_to_zero}
                                for row in result.tracking],
    }


def write_results(result: StudyResult, path: Path) -> Path:
    path = Path(path)
    path.write_text(json.dumps(_finite(results_document(result, path.parent)), indent=1,
                               default=_json_default, allow_nan=False), encoding='utf-8')
    return path


def _finite(value: Any) -> Any:
    """NaN and infinities as null (JSON has neither)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _json_default(value: Any) -> Any:
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f'{type(value).__name__} is not JSON serialisable')

"""``rov study bluerov2``: the paper's question on an actual vehicle model, offline.

The seven laws on the coupled BlueROV2 Heavy (:mod:`rov_control.batch.vehicle_kernel`: six
DOFs, Coriolis, restoring moments, eight T200 thrusters with lag and saturation, the scaled
allocation), with the model the laws believe

(a) the vehicle's own diagonal terms per DOF
    (:func:`rov_control.batch.vehicle_scenario.diagonal_model`), and
(b) the decoupled model identified from a bag of the coupled vehicle: the identification
    scenario (``config/scenarios/bluerov2_identification.yaml``) simulated, written as the bag
    ``rov simulate`` writes, read back and fitted as ``rov identify`` does
    (:mod:`rov_control.analysis.identification.vehicle`: both methods, the one with the
    smaller mean e_i kept) on surge, sway, heave and yaw; roll and pitch, which PD holds and
    no law's model reaches, keep (a)'s terms. EL (11) and NL (15) need d_Q, d_L >= 0: a
    negative identified value is taken as 0. Only the laws that read the model (EL, NL, and
    any whose Ψ̂(0) is the model) run again under (b); the others' runs are the same under
    both, and are shared.

The claims of Section 4 and of the
conclusion are judged by :func:`rov_control.analysis.claims.evaluate_claims`, the criteria of
the four-DOF study, on the DOFs the laws drive (surge, sway, heave, yaw; roll and pitch are
held at zero by PD and reported beside them), against companion runs at T/2. A claim that fails
says why: the measured number against its threshold; the report adds what the coupled vehicle
does that the paper's plant (3) does not: the time each thruster's setpoint spends at a limit
and the allocation's residual |τ_c - T f|.

Writes ``<out>/report.md`` (the claims of (a) and (b) side by side), ``<out>/results.json``,
one bag per law in ``<out>/bags/`` ((b)'s runs in ``<out>/bags/model_b/``, the identification
run in ``<out>/bags/identification``) and the figures in ``<out>/figures/``
(:mod:`rov_control.analysis.vehicle_figures`), all or nothing
(:func:`rov_control.core.outputs.staged`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
import json
from pathlib import Path
import tempfile
import time
from typing import Any, Mapping, Sequence

import numpy as np

from rov_control.analysis.claims import (Claim, Evidence, evaluate_claims, FAIL, LawRun, NA,
                                         PASS)
from rov_control.analysis.identification import adaptive_identify, least_squares_identify
from rov_control.analysis.identification.deploy import best_result
from rov_control.analysis.identification.identifier import IdentificationResult
from rov_control.analysis.identification.vehicle import (error_rows, IDENTIFIED_COLUMNS,
                                                         read_vehicle_bag)
from rov_control.bag.export import write_simulation_bags
from rov_control.batch.vehicle_scenario import (load_vehicle_scenarios, VehicleScenario,
                                                vehicle_scenarios_from_document)
from rov_control.batch.vehicle_simulator import simulate_vehicle, VehicleResult
from rov_control.core import outputs
from rov_control.core.laws import LAW_KEYS, LAW_NAMES
from rov_control.core.paths import config_dir
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.params import PARAM_NAMES

DRIVEN = IDENTIFIED_COLUMNS
"""The DOFs the laws drive (surge, sway, heave, yaw); roll and pitch are held."""
HELD = (3, 4)
WINDOW = 60.0
MODEL_LAWS = ('el', 'nl')
"""The laws whose τ reads the model: EL (11) and NL (15)."""
MODELS = ('a', 'b')
MODEL_TITLES = {'a': "(a) the vehicle's diagonal terms",
                'b': '(b) identified from a bag of the coupled vehicle'}


def identification_scenario() -> Path:
    """The shipped identification run of the coupled vehicle."""
    return Path(config_dir()) / 'scenarios' / 'bluerov2_identification.yaml'


@dataclass(frozen=True)
class IdentifiedModel:
    """Model (b): the identification run, its fits and the model the laws believe.

    Attributes:
        scenario: the identification scenario file.
        result: its simulation (written as the bag it was identified from).
        fits: the identifiers' results (adaptive, lsq) on the driven DOFs.
        best: the one with the smaller mean e_i.
        psi: (6, 4) [m, d_Q, d_L, b] per DOF of the vehicle: the identified rows on the driven
            DOFs (d_Q, d_L at least 0), (a)'s on roll and pitch.
        errors: per driven DOF the errors of ``best`` against the vehicle's diagonal terms
            (:func:`rov_control.analysis.identification.vehicle.error_rows`).

    """

    scenario: Path
    result: VehicleResult
    fits: tuple[IdentificationResult, ...]
    best: IdentificationResult
    psi: np.ndarray
    errors: list[dict[str, Any]]


@dataclass(frozen=True)
class ModelRun:
    """The laws under one model: the runs that it needed (at T and T/2) and the claims, judged
    on ``runs`` (every law's, shared ones included)."""

    model: str
    result: VehicleResult
    half: VehicleResult
    runs: Mapping[str, LawRun]
    half_runs: Mapping[str, LawRun]
    claims: list[Claim]


@dataclass(frozen=True)
class VehicleStudy:
    """What the study measured: model (a) and, when it was run, (b)."""

    scenario: Path
    models: tuple[ModelRun, ...]
    identified: IdentifiedModel | None
    elapsed_s: float

    @property
    def result(self) -> VehicleResult:
        """(a)'s runs, every law."""
        return self.models[0].result

    @property
    def half(self) -> VehicleResult:
        return self.models[0].half

    @property
    def claims(self) -> list[Claim]:
        """(a)'s claims."""
        return self.models[0].claims

    @property
    def laws(self) -> list[str]:
        return [s.label for s in self.result.scenarios]


def study_scenarios(path: Path, *, duration: float | None = None,
                    laws: Sequence[str] | None = None, period_scale: float = 1.0,
                    model: np.ndarray | None = None) -> list[VehicleScenario]:
    """The scenario file's runs, one per law (its sweep, or ``laws``), at period T *
    ``period_scale``; ``model`` (6, 4) replaces the model the laws believe."""
    doc = copy.deepcopy(load_yaml_file(path))
    if duration is not None:
        doc['duration'] = float(duration)
    doc['control_period'] = float(doc['control_period']) * period_scale
    if model is not None:
        doc['controller']['model'] = {name: [float(x) for x in model[:, i]]
                                      for i, name in enumerate(PARAM_NAMES)}
    scenarios = vehicle_scenarios_from_document(doc, base_dir=path.parent, name=path.stem,
                                                laws=list(laws) if laws else None)
    labels = [s.label for s in scenarios]
    if any(label not in LAW_KEYS for label in labels):
        raise ValueError(f'{path}: the study needs one run per law (a sweep over '
                         f'controller.law only); got runs {labels}')
    return scenarios


def law_run(result: VehicleResult, b: int) -> LawRun:
    """The claims' view of run ``b``: the driven DOFs only."""
    s = result.scenarios[b]
    c, cols = s.controller, list(DRIVEN)
    rec = result.records
    return LawRun(s.label, tuple(s.dof_names[j] for j in cols), s.control_period,
                  rec['dx'][:, b][:, cols], rec['dv'][:, b][:, cols], rec['tau'][:, b][:, cols],
                  rec['psi_hat'][:, b][:, cols], c.kp[cols], c.gamma[cols], c.psi_hat0[cols],
                  c.epsilon[cols], s.model.psi[cols])


def identify_model(path: Path, study: VehicleScenario) -> IdentifiedModel:
    """Model (b) from the identification scenario at ``path``: simulated, written as a bag,
    read back and fitted (module docstring); ValueError if it is not of ``study``'s vehicle."""
    (run,) = load_vehicle_scenarios(path)
    if run.vehicle_file.resolve() != study.vehicle_file.resolve():
        raise ValueError(f'{path}: identifies {run.vehicle_file}, the study runs '
                         f'{study.vehicle_file}')
    result = simulate_vehicle(run)
    with tempfile.TemporaryDirectory(prefix='rov-identify-') as tmp:
        (bag,) = write_simulation_bags(result, Path(tmp) / 'identification')
        data = read_vehicle_bag(bag).data
    fits = tuple(fit(data.tau, data.v, data.period, dof_names=data.dof_names)
                 for fit in (adaptive_identify, least_squares_identify))
    best = best_result(list(fits))
    psi = np.array(study.model.psi, dtype=float)
    rows = np.array(best.psi, dtype=float)
    rows[:, 1:3] = np.maximum(rows[:, 1:3], 0.0)
    psi[list(DRIVEN)] = rows
    return IdentifiedModel(path, result, fits, best, psi, error_rows(best.psi, data))


def reads_model(scenario: VehicleScenario) -> bool:
    """The run's τ depends on the model the laws believe: EL or NL on a DOF, or Ψ̂(0) set
    from it (``psi_hat0: vehicle``)."""
    controller = scenario.controller
    return (any(law.key in MODEL_LAWS for law in controller.laws)
            or scenario.document.get('controller', {}).get('psi_hat0') == 'vehicle')


def model_run(model: str, scenarios: Sequence[VehicleScenario],
              half_scenarios: Sequence[VehicleScenario],
              shared: ModelRun | None = None) -> ModelRun:
    """Simulate ``scenarios`` (and their T/2 companions) and judge the claims on them, with
    ``shared``'s runs for the laws not given."""
    result = simulate_vehicle(scenarios, final_window=WINDOW)
    half = simulate_vehicle(half_scenarios, final_window=WINDOW, record=True)
    runs = dict(shared.runs) if shared else {}
    half_runs = dict(shared.half_runs) if shared else {}
    runs.update({s.label: law_run(result, b) for b, s in enumerate(result.scenarios)})
    half_runs.update({s.label: law_run(half, b) for b, s in enumerate(half.scenarios)})
    evidence = Evidence(runs, half_runs, WINDOW)
    return ModelRun(model, result, half, runs, half_runs, evaluate_claims(evidence))


def run_vehicle_study(path: Path, *, duration: float | None = None,
                      laws: Sequence[str] | None = None,
                      identification: Path | None = None,
                      models: Sequence[str] = MODELS) -> VehicleStudy:
    """The study of the module docstring; ``identification`` the scenario of model (b)
    (default :func:`identification_scenario`), ``models`` which of (a), (b) to run."""
    started = time.monotonic()
    if not models or any(m not in MODELS for m in models) or models[0] != 'a':
        raise ValueError(f'models must be (a) or (a) and (b), got {list(models)}')
    scenarios = study_scenarios(path, duration=duration, laws=laws)
    half_scenarios = study_scenarios(path, duration=duration, laws=laws, period_scale=0.5)
    runs = [model_run('a', scenarios, half_scenarios)]
    identified = None
    if 'b' in models:
        identified = identify_model(identification or identification_scenario(), scenarios[0])
        again = [b for b, s in enumerate(scenarios) if reads_model(s)]
        if again:
            chosen = [scenarios[b].label for b in again]
            b_runs = study_scenarios(path, duration=duration, laws=chosen,
                                     model=identified.psi)
            b_half = study_scenarios(path, duration=duration, laws=chosen, period_scale=0.5,
                                     model=identified.psi)
            runs.append(model_run('b', b_runs, b_half, shared=runs[0]))
        else:
            runs.append(ModelRun('b', runs[0].result, runs[0].half, runs[0].runs,
                                 runs[0].half_runs, runs[0].claims))
    return VehicleStudy(path, tuple(runs), identified, time.monotonic() - started)


def thruster_rows(result: VehicleResult) -> list[dict[str, Any]]:
    """Per law: the share of samples each thruster's setpoint is at a limit, the rms
    allocation residual [N | N m], the rms roll and pitch [rad]."""
    names = result.scenarios[0].vehicle.thruster_names
    steps = np.maximum(result.metrics['steps'][:, 0], 1)
    rows = []
    held = result.rms('dx')
    for b, s in enumerate(result.scenarios):
        share = result.thruster_metrics['saturated_steps'][b] / steps[b]
        rows.append({'law': s.label, 'saturated_share': dict(zip(names, map(float, share))),
                     'residual_rms': float(np.sqrt(result.run_metrics['sum_residual2'][b]
                                                   / steps[b])),
                     'allocation_saturated_share': float(
                         result.run_metrics['saturated_steps'][b] / steps[b]),
                     'roll_rms': float(held[b, 3]), 'pitch_rms': float(held[b, 4]),
                     'diverged': bool(result.diverged[b])})
    return rows


MARKS = {PASS: '**PASS**', FAIL: '**FAIL**', NA: 'N/A'}


def _cell(text: str) -> str:
    return text.replace('|', '\\|')


def _model_lines(study: VehicleStudy) -> list[str]:
    first = study.result.scenarios[0]
    psi = {'a': first.model.psi}
    if study.identified is not None:
        psi['b'] = study.identified.psi
    lines = ["The laws' models [m, d_Q, d_L, b] per DOF (EL and NL use them):", '',
             '| DOF | ' + ' | '.join(MODEL_TITLES[m] for m in psi) + ' |',
             '|---' * (1 + len(psi)) + '|']
    for j, dof in enumerate(first.dof_names):
        cells = [', '.join(f'{v:.4g}' for v in psi[m][j]) for m in psi]
        lines.append(f'| {dof} | ' + ' | '.join(cells) + ' |')
    ident = study.identified
    if ident is not None:
        lines += ['', f'(b) was identified ({ident.best.method}, the smaller mean e_i) from the '
                  f'bag of `{ident.scenario}` ({ident.result.scenarios[0].duration:g} s); its '
                  'errors against (a) on the scale of `rov identify` (e_m, e_dQ relative; '
                  'e_dL, e_b as force at the rms speed against the drag there):', '',
                  '| DOF | e_m | e_dQ | e_dL | e_b | coupling share |', '|---' * 6 + '|']
        for row in ident.errors:
            lines.append(f'| {row["dof"]} | ' + ' | '.join(
                f'{row[k]:.1%}' for k in ('e_m', 'e_dQ', 'e_dL', 'e_b', 'coupling_share'))
                + ' |')
    return lines


def _claim_lines(study: VehicleStudy) -> list[str]:
    models = study.models
    head = '| # | Claim | Source | DOF | ' + ' | '.join(
        f'({m.model}) measured | ({m.model})' for m in models) + ' | Threshold |'
    lines = [head, '|---' * (5 + 2 * len(models)) + '|']
    for i, claim in enumerate(models[0].claims, 1):
        others = [{c.dof: c for c in m.claims[i - 1].checks} for m in models]
        for check in claim.checks:
            cells = [str(i), claim.statement, claim.source, check.dof]
            for checks in others:
                own = checks.get(check.dof)
                cells += ([own.summary, MARKS[own.verdict]] if own else ['', ''])
            cells.append(check.threshold)
            lines.append('| ' + ' | '.join(_cell(c) for c in cells) + ' |')
    lines.append('')
    for m in models:
        verdicts = [c.verdict for c in m.claims]
        lines.append(f'- {MODEL_TITLES[m.model]}: {verdicts.count(PASS)} claims pass, '
                     f'{verdicts.count(FAIL)} fail, {verdicts.count(NA)} cannot be judged.')
    if len(models) > 1:
        changed = [c.key for c, d in zip(models[0].claims, models[1].claims)
                   if c.verdict != d.verdict]
        lines.append('- Claims whose verdict (b) changes: '
                     + (', '.join(changed) if changed else 'none') + '.')
    return lines


def _thruster_lines(result: VehicleResult, title: str) -> list[str]:
    names = result.scenarios[0].vehicle.thruster_names
    lines = [f'### {title}', '',
             '| Law | rms roll [rad] | rms pitch [rad] | residual rms | allocation saturated | '
             + ' | '.join(names) + ' |', '|---' * (5 + len(names)) + '|']
    for row in thruster_rows(result):
        lines.append(f'| {LAW_NAMES[row["law"]]} | {row["roll_rms"]:.3g} | '
                     f'{row["pitch_rms"]:.3g} | {row["residual_rms"]:.3g} | '
                     f'{row["allocation_saturated_share"]:.3f} | '
                     + ' | '.join(f'{row["saturated_share"][n]:.3f}' for n in names) + ' |')
    return lines + ['']


def report_text(study: VehicleStudy, figures: Sequence[Path] = ()) -> str:
    result = study.result
    first = result.scenarios[0]
    lines = [f'# The laws on the coupled vehicle: {first.name}', '',
             f'Scenario `{study.scenario}`, vehicle `{first.vehicle_file}`; '
             f'{len(result.scenarios)} laws x {first.duration:g} s at T = '
             f'{first.control_period:g} s (and T/2), {first.plant_substeps} RK4 sub-steps, '
             f'allocation `{first.allocation}`. Simulated in {study.elapsed_s:.1f} s.', '']
    lines += _model_lines(study)
    lines += ['', '## The claims on surge, sway, heave and yaw', '']
    if len(study.models) > 1:
        rerun = [s.label for s in study.models[1].result.scenarios]
        lines += [f'(b) runs again the laws that read the model ({", ".join(rerun)}); the '
                  'others are the same run under both. Where a claim fails, its measured '
                  'number against the threshold is the reason.', '']
    lines += _claim_lines(study)
    lines += ['', '## Thrusters and allocation', '']
    lines += _thruster_lines(result, MODEL_TITLES['a'])
    if len(study.models) > 1 and study.models[1].result is not result:
        lines += _thruster_lines(study.models[1].result, MODEL_TITLES['b'])
    lines += ['Thruster columns: the share of samples whose setpoint is at f_min or f_max. '
              'Residual: |τ_c − T f| of the allocation [N, N m].', '']
    if figures:
        lines += ['## Figures', ''] + [f'![{p.stem}](figures/{p.name})' for p in figures]
        lines.append('')
    return '\n'.join(lines)


def _claims_document(claims: Sequence[Claim]) -> list[dict[str, Any]]:
    return [{'key': c.key, 'statement': c.statement, 'verdict': c.verdict,
             'checks': [{'dof': k.dof, 'summary': k.summary, 'verdict': k.verdict}
                        for k in c.checks]} for c in claims]


def results_document(study: VehicleStudy) -> dict[str, Any]:
    result = study.result
    doc: dict[str, Any] = {
        'scenario': str(study.scenario), 'laws': study.laws,
        'rms_dx': {s.label: result.rms('dx')[b].tolist()
                   for b, s in enumerate(result.scenarios)},
        'claims': _claims_document(study.claims),
        'thrusters': thruster_rows(result), 'elapsed_s': study.elapsed_s}
    models: dict[str, Any] = {}
    for m in study.models:
        models[m.model] = {'claims': _claims_document(m.claims),
                           'laws_run': [s.label for s in m.result.scenarios],
                           'thrusters': thruster_rows(m.result)}
    if study.identified is not None:
        ident = study.identified
        models['b'].update({'identification': str(ident.scenario), 'method': ident.best.method,
                            'psi': ident.psi.tolist(), 'errors': ident.errors,
                            'e_i': ident.best.error.tolist()})
    doc['models'] = models
    return doc


def write_vehicle_study(study: VehicleStudy, out: Path, *, overwrite: bool = False,
                        figures: bool = True) -> Path:
    """report.md, results.json, bags/<law> (bags/model_b/<law>, bags/identification) and
    figures/*.png into ``out``, all or nothing."""
    if out.exists() and not overwrite:
        raise FileExistsError(f'{out} exists (--overwrite replaces it)')
    with outputs.staged(out) as work:
        drawn: list[Path] = []
        if figures:
            from rov_control.analysis.vehicle_figures import write_vehicle_figures
            drawn = write_vehicle_figures(study.result, work / 'figures')
        (work / 'report.md').write_text(report_text(study, drawn), encoding='utf-8')
        (work / 'results.json').write_text(json.dumps(results_document(study), indent=2),
                                           encoding='utf-8')
        write_simulation_bags(study.result, work / 'bags')
        if len(study.models) > 1 and study.models[1].result is not study.result:
            write_simulation_bags(study.models[1].result, work / 'bags' / 'model_b')
        if study.identified is not None:
            write_simulation_bags(study.identified.result, work / 'bags' / 'identification')
    return out

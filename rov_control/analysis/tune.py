"""Gain search (``rov tune``): the gains of one law that minimise a stated cost over a Monte
Carlo set of conditions, by CMA-ES (pycma) in log space around section4.yaml's design rule.

The tune file (config/tune.yaml, every key documented there) states:

- ``conditions``: cases of the robustness study's disturbance families (sensor noise, thruster
  saturation, model error; :func:`rov_control.analysis.robustness.family_section`) on the
  random background of every sample (Gauss-Markov current, initial position error, noise
  streams); ``runs`` samples per case are tuned on, ``held_out`` other samples (stream indices
  ``runs ..``) judge the result;
- ``cost``: per run and DOF i, with A_i the reference amplitude and tau_ff,i the peak
  feed-forward thrust of the reference (:class:`rov_control.analysis.robustness.Scales`),

      J = mean_{runs, DOFs} rms(x_d - x)_i / A_i  +  w mean_{runs, DOFs} mean(tau_i^2) / tau_ff,i^2

  (true errors, commanded thrust; ``effort_weight`` w);
- ``constraints``: a candidate is infeasible if any of its runs diverges (|x_d - x| above
  ``divergence_factor`` A_i, |x| or |v| above 1e6, or non-finite) or if, in the cases with a
  thrust limit, the share of steps with the thrust clipped exceeds ``max_saturation_share`` in
  any DOF. CMA-ES sees an infeasible candidate as 1e3 + its violation, so it ranks below every
  feasible one, and it is never the result;
- ``search``: which gains of each law are searched (per DOF, as factors of the design rule
  g = g_rule exp(z), z in [ln lo, ln hi]), the population, generations, seed and step.

Every generation (population x cases x samples, x DOFs) is one :class:`BatchTask` of the
compiled kernel, mapped by a runner (:func:`rov_control.batch.runners.open_runner`: local, or a
Dask scheduler). The same seed gives the same search, candidate for candidate.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
import math
from pathlib import Path
import time
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from rov_control.analysis.robustness import (base_scales, batch, family_section, FAMILIES,
                                             level_document, RobustnessConfig, Scales)
from rov_control.core.design import design_gains, DesignRule, SECTION4
from rov_control.core.laws import Law, LAW_KEYS
from rov_control.core.yaml_io import load_yaml_file
from rov_control.batch.runners import BatchTask, map_split, Metrics, Runner
from rov_control.batch.scenario import resolve_config_file, Scenario, scenarios_from_document
from rov_control.batch.simulator import DIVERGENCE_LIMIT
from rov_sim.params import PARAM_NAMES
from rov_sim.config_values import as_float, as_int, check_keys, ConfigError, require

TUNE_KEYS = frozenset({'duration', 'plant_substeps', 'divergence_factor', 'conditions', 'cost',
                       'constraints', 'search'})
CONDITION_KEYS = frozenset({'runs', 'held_out', 'seed', 'current_sigma',
                            'current_time_constant', 'initial_error', 'cases'})
SEARCH_KEYS = frozenset({'population', 'generations', 'seed', 'sigma0', 'bounds', 'start',
                         'gains'})
GAIN_NAMES = ('kp', 'kd', 'ki', 'epsilon', 'gamma', *(f'gamma.{p}' for p in PARAM_NAMES))
"""What can be searched: a controller array, per DOF; ``gamma`` scales all four of diag(Γ)."""
INFEASIBLE = 1.0e3
"""What CMA-ES sees of an infeasible candidate, plus its violation: worse than any feasible."""


@dataclass(frozen=True)
class TuneConfig:
    """A parsed tune file (config/tune.yaml documents every key)."""

    duration: float
    plant_substeps: int
    divergence_factor: float
    runs: int
    held_out: int
    condition_seed: int
    current_sigma: float
    current_time_constant: float
    initial_error: float
    cases: tuple[Mapping[str, float], ...]
    effort_weight: float
    max_saturation_share: float
    population: int
    generations: int
    seed: int
    sigma0: float
    bounds: tuple[float, float]
    start: float
    gains: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def with_(self, **changes: Any) -> TuneConfig:
        return replace(self, **changes)


def load_tune(path: str | Path) -> TuneConfig:
    path = Path(path)
    doc = load_yaml_file(path)
    try:
        return tune_from_mapping(doc)
    except ConfigError as error:
        raise ConfigError(f'{path}: {error.key}', error.reason) from None


def _section(doc: Mapping[str, Any], key: str, keys: frozenset[str] | set[str]
             ) -> Mapping[str, Any]:
    section = doc.get(key, {}) or {}
    check_keys(section, keys, key)
    return section


def tune_from_mapping(doc: Any) -> TuneConfig:
    """Validate a tune document; :class:`ConfigError` names the key and the reason."""
    check_keys(doc, TUNE_KEYS, '')
    cond = _section(doc, 'conditions', CONDITION_KEYS)
    cases_doc = require(cond, 'cases', 'conditions.cases')
    if not isinstance(cases_doc, list) or not cases_doc:
        raise ConfigError('conditions.cases', 'must be a non-empty list of cases, each a '
                          f'mapping of levels of {list(FAMILIES)} ({{}}: nominal)')
    cases = []
    for i, case in enumerate(cases_doc):
        path = f'conditions.cases[{i}]'
        check_keys(case or {}, set(FAMILIES), path)
        levels = {}
        for family, value in (case or {}).items():
            level = as_float(value, f'{path}.{family}', minimum=0.0)
            if family != 'noise' and level <= 0:
                raise ConfigError(f'{path}.{family}', f'must be > 0 (got {level})')
            levels[family] = level
        cases.append(levels)
    return TuneConfig(
        **common_fields(doc),
        plant_substeps=as_int(doc.get('plant_substeps', 1), 'plant_substeps', minimum=1),
        runs=as_int(cond.get('runs', 4), 'conditions.runs', minimum=1),
        held_out=as_int(cond.get('held_out', 16), 'conditions.held_out', minimum=1),
        condition_seed=as_int(cond.get('seed', 0), 'conditions.seed', minimum=0),
        current_sigma=as_float(cond.get('current_sigma', 0.0), 'conditions.current_sigma',
                               minimum=0.0),
        current_time_constant=as_float(cond.get('current_time_constant', 20.0),
                                       'conditions.current_time_constant',
                                       strictly_positive=True),
        initial_error=as_float(cond.get('initial_error', 0.0), 'conditions.initial_error',
                               minimum=0.0),
        cases=tuple(cases))


def common_fields(doc: Mapping[str, Any]) -> dict[str, Any]:
    """What every tune file states alike (the four-DOF one and the coupled vehicle's):
    ``duration``, ``divergence_factor``, ``cost``, ``constraints`` and ``search``, as the
    fields of the config of the same names."""
    cost = _section(doc, 'cost', {'effort_weight'})
    cons = _section(doc, 'constraints', {'max_saturation_share'})
    search = _section(doc, 'search', SEARCH_KEYS)
    bounds_doc = search.get('bounds', [0.1, 10.0])
    if (not isinstance(bounds_doc, list) or len(bounds_doc) != 2):
        raise ConfigError('search.bounds', 'must be [lo, hi], factors of the design rule')
    lo = as_float(bounds_doc[0], 'search.bounds[0]', strictly_positive=True)
    hi = as_float(bounds_doc[1], 'search.bounds[1]', strictly_positive=True)
    if not lo < 1.0 < hi:
        raise ConfigError('search.bounds', f'must hold the design rule: lo < 1 < hi (got '
                          f'[{lo:g}, {hi:g}])')
    start = as_float(search.get('start', 1.0), 'search.start', strictly_positive=True)
    if not lo <= start <= hi:
        raise ConfigError('search.start', f'must be within search.bounds [{lo:g}, {hi:g}]')
    gains = parse_gains(require(search, 'gains', 'search.gains'))
    seed = as_int(search.get('seed', 1), 'search.seed', minimum=1)
    share = as_float(cons.get('max_saturation_share', 1.0), 'constraints.max_saturation_share',
                     minimum=0.0)
    if share > 1.0:
        raise ConfigError('constraints.max_saturation_share', f'is a share: must be <= 1 (got '
                          f'{share})')
    return dict(
        duration=as_float(doc.get('duration', 60.0), 'duration', strictly_positive=True),
        divergence_factor=as_float(doc.get('divergence_factor', 10.0), 'divergence_factor',
                                   strictly_positive=True),
        effort_weight=as_float(cost.get('effort_weight', 0.0), 'cost.effort_weight',
                               minimum=0.0),
        max_saturation_share=share,
        population=as_int(search.get('population', 10), 'search.population', minimum=2),
        generations=as_int(search.get('generations', 20), 'search.generations', minimum=1),
        seed=seed,
        sigma0=as_float(search.get('sigma0', 0.5), 'search.sigma0', strictly_positive=True),
        bounds=(lo, hi), start=start, gains=gains)


def parse_gains(doc: Any) -> dict[str, tuple[str, ...]]:
    """``{law: [gain, ...]}``; each gain must be one the law reads (k_i: PID; Γ: adaptive
    laws; ε: eANL)."""
    check_keys(doc, set(LAW_KEYS), 'search.gains')
    out = {}
    for key, names in doc.items():
        path = f'search.gains.{key}'
        if not isinstance(names, list) or not names or len(set(names)) != len(names):
            raise ConfigError(path, f'must be a non-empty list of distinct gains from '
                              f'{list(GAIN_NAMES)}')
        law = Law.parse(key)
        for name in names:
            if name not in GAIN_NAMES:
                raise ConfigError(path, f'unknown gain {name!r} (expected one of '
                                  f'{list(GAIN_NAMES)})')
            if not reads(law, name):
                raise ConfigError(path, f'{name} is not a gain of {key} (k_i: pid only; '
                                  'gamma: ael, anl, eanl; epsilon: eanl)')
        if 'gamma' in names and any(n.startswith('gamma.') for n in names):
            raise ConfigError(path, 'gamma already scales every gamma.*: list either')
        out[key] = tuple(names)
    return out


def reads(law: Law, gain: str) -> bool:
    """Whether ``law`` uses ``gain`` (kp, kd: all)."""
    if gain == 'ki':
        return law is Law.PID
    if gain == 'epsilon':
        return law is Law.EANL
    if gain.startswith('gamma'):
        return law.is_adaptive
    return True


class CostSettings(Protocol):
    """What the cost reads of a tune config (TuneConfig, VehicleTuneConfig)."""

    @property
    def effort_weight(self) -> float: ...

    @property
    def max_saturation_share(self) -> float: ...


class Searchable(Protocol):
    """A search problem of :func:`tune`: ``dimensions`` ln-factors of a baseline's gains; the
    evaluations of candidates (rows of ln-factors) on the tuned-on or held-out conditions,
    with the DOF-steps they took."""

    config: Any
    law: str
    dimensions: tuple[Dimension, ...]
    baseline: str              # what z = 0 is ('design rule'), the key of it in held_out

    def evaluate_points(self, points: np.ndarray, runner: Runner, chunk_runs: int | None, *,
                        held_out: bool = False) -> tuple[list[Evaluation], int]: ...


# --- the problem ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Dimension:
    """One searched number: ``gain`` of DOF ``dof`` (index), as ln(g / g_rule)."""

    gain: str
    dof: int

    def label(self, dof_names: Sequence[str]) -> str:
        return f'{self.gain}[{dof_names[self.dof]}]'


def scaled_gains(rule: Mapping[str, np.ndarray], dimensions: Sequence[Dimension],
                 z: np.ndarray) -> dict[str, np.ndarray]:
    """Copies of the gain arrays ``rule`` (kp, kd, ki, epsilon (D,), gamma (D, 4)), each
    searched one times exp(z) of its dimension."""
    out = {k: np.array(v, dtype=float) for k, v in rule.items()}
    for dim, value in zip(dimensions, np.asarray(z, dtype=float)):
        factor = math.exp(value)
        if dim.gain == 'gamma':
            out['gamma'][dim.dof, :] *= factor
        elif dim.gain.startswith('gamma.'):
            out['gamma'][dim.dof, PARAM_NAMES.index(dim.gain[6:])] *= factor
        else:
            out[dim.gain][dim.dof] *= factor
    return out


@dataclass
class Problem:
    """The arrays of one law's search: ``template`` are the kernel rows of every case x sample
    (case-major) with the design rule's gains; a candidate is written into a copy."""

    config: TuneConfig
    law: str
    scenario: Scenario
    scales: Scales
    rule: dict[str, np.ndarray]
    dimensions: tuple[Dimension, ...]
    template: dict[str, np.ndarray]
    held_out: dict[str, np.ndarray]
    ref: np.ndarray
    limited: np.ndarray          # (cases,) True where the case has a thrust limit
    scenario_path: Path
    plant_source: str = ''       # the scenario's ``plant:`` (a file name) or the --plant file
    design: DesignRule = SECTION4

    @property
    def dof_names(self) -> tuple[str, ...]:
        return self.scenario.dof_names

    @property
    def n_cases(self) -> int:
        return len(self.config.cases)

    def gains(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """The controller gains of ln-factors ``z`` (design rule where not searched)."""
        return scaled_gains(self.rule, self.dimensions, z)

    def task(self, candidates: np.ndarray, *, held_out: bool = False) -> BatchTask:
        """One batch of the kernel: every candidate (rows of ln-factors) x cases x samples."""
        base = self.held_out if held_out else self.template
        n_c = len(candidates)
        rows = base['law'].shape[0]
        arrays = {k: np.ascontiguousarray(np.concatenate([v] * n_c, axis=0))
                  for k, v in base.items()}
        for c, z in enumerate(candidates):
            gains = self.gains(z)
            block = slice(c * rows, (c + 1) * rows)
            for name in ('kp', 'kd', 'ki', 'epsilon', 'gamma'):
                arrays[name][block] = gains[name]
        first = self.scenario
        return BatchTask(arrays, self.ref, first.is_angle, first.control_period,
                         first.plant_substeps, max(1, first.n_steps // 10), DIVERGENCE_LIMIT)

    def evaluate_points(self, points: np.ndarray, runner: Runner, chunk_runs: int | None, *,
                        held_out: bool = False) -> tuple[list[Evaluation], int]:
        """The candidates ``points`` as one kernel batch (:meth:`task`), evaluated."""
        task = self.task(points, held_out=held_out)
        (metrics,) = run_tasks(runner, [task], chunk_runs)
        return evaluate(self, metrics, len(points)), task.dof_steps

    baseline = 'design rule'
    """What z = 0 is: the gains the search starts around."""
    baseline_source = 'section4.yaml'

    def conditions_text(self) -> str:
        """The report's paragraph on the Monte Carlo conditions."""
        cfg = self.config
        cases = ', '.join('{' + ', '.join(f'{k}: {v:g}' for k, v in c.items()) + '}' if c
                          else 'nominal' for c in cfg.cases)
        return (f'Conditions: cases {cases}; current sigma {cfg.current_sigma:g} tau_ff (time '
                f'constant {cfg.current_time_constant:g} s), initial error '
                f'{cfg.initial_error:g} A; {cfg.duration:g} s per run, {cfg.plant_substeps} RK4 '
                f'sub-step(s) per period. Tuned on {cfg.runs} samples per case (streams '
                f'0..{cfg.runs - 1}, seed {cfg.condition_seed}); judged below on '
                f'{cfg.held_out} held-out samples per case (streams {cfg.runs}..'
                f'{cfg.runs + cfg.held_out - 1}).')


def robustness_config(cfg: TuneConfig, base: Mapping[str, Any], base_dir: Path, *,
                      runs: int) -> RobustnessConfig:
    """The robustness study's view of the conditions (its batch and scales build them)."""
    return RobustnessConfig(base=base, base_dir=base_dir, duration=cfg.duration,
                            plant_substeps=cfg.plant_substeps, runs=runs,
                            seed=cfg.condition_seed, divergence_factor=cfg.divergence_factor,
                            current_sigma=cfg.current_sigma,
                            current_time_constant=cfg.current_time_constant,
                            initial_error=cfg.initial_error, levels={})


def case_document(rcfg: RobustnessConfig, scales: Scales, case: Mapping[str, float],
                  law: str) -> dict[str, Any]:
    """The scenario document of one case: the robustness study's background and a section per
    family of the case (:func:`family_section`), the one law."""
    doc = level_document(rcfg, scales, 'noise', case.get('noise', 0.0), False)
    for family in ('saturation', 'model_error'):
        if family in case:
            doc.update(family_section(scales, family, case[family]))
    doc['controller'] = {**doc['controller'], 'law': law}
    doc['sweep'] = {'controller.law': [law]}
    return doc


def build_problem(cfg: TuneConfig, scenario_path: Path, law: str,
                  dofs: Sequence[str] | None = None, plant: Path | None = None) -> Problem:
    """The tuning problem of ``law`` on the scenario file (a sinusoidal reference, as
    section4.yaml), optionally on a subset of its DOFs and on another plant file (the
    ``plant.yaml`` of ``rov identify --write-params``: the design rule then uses its masses,
    and EL/NL's ``model: plant`` is it)."""
    from rov_control.analysis.study import select_dofs

    if law not in cfg.gains:
        raise ConfigError(f'search.gains.{law}', f'missing: which gains of {law} to search')
    doc = load_yaml_file(scenario_path)
    if not isinstance(doc, dict):
        raise ConfigError(str(scenario_path), 'not a scenario mapping')
    doc = copy.deepcopy(doc)
    doc.pop('sweep', None)
    doc['controller'] = {**(doc.get('controller') or {}), 'law': law}
    if plant is not None:
        doc['plant'] = str(Path(plant).resolve())
    base_dir = scenario_path.parent
    probe = scenarios_from_document(doc, base_dir=base_dir, name=scenario_path.stem)[0]
    if getattr(probe.reference, 'amplitude', None) is None:
        raise ConfigError(f'{scenario_path}: reference', 'rov tune needs a sinusoid reference '
                          '(amplitude, period: the scales of the cost and of Γ)')
    if dofs:
        select_dofs(doc, probe.dof_names, dofs)
    rcfg = robustness_config(cfg, doc, base_dir, runs=cfg.runs)
    scales = base_scales(rcfg)
    first = scenarios_from_document(case_document(rcfg, scales, {}, law), base_dir=base_dir)[0]
    rule = design_gains(first.plant.mass, getattr(first.reference, 'amplitude'),
                        getattr(first.reference, 'period'))
    dimensions = tuple(Dimension(gain, j) for gain in cfg.gains[law]
                       for j in range(len(first.dof_names)))

    def rows(runs: int, start: int) -> dict[str, np.ndarray]:
        sub = robustness_config(cfg, doc, base_dir, runs=runs)
        parts = []
        for case in cfg.cases:
            scenarios = scenarios_from_document(case_document(sub, scales, case, law),
                                                base_dir=base_dir)
            parts.append(batch(sub, scenarios, scales, first=start))
        return {k: np.ascontiguousarray(np.concatenate([p[k] for p in parts], axis=0))
                for k in parts[0]}

    t = np.arange(first.n_steps) * first.control_period
    ref = np.ascontiguousarray(first.reference.sample(t)[:, None])
    limited = np.array(['saturation' in case for case in cfg.cases])
    return Problem(cfg, law, first, scales, rule, dimensions, rows(cfg.runs, 0),
                   rows(cfg.held_out, cfg.runs), ref, limited, scenario_path,
                   str(doc.get('plant', 'jhu_rov.yaml')) if isinstance(
                       doc.get('plant', ''), str) else 'inline')


# --- costs ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Evaluation:
    """The cost of one candidate over its runs (see the module docstring)."""

    cost: float                # J (NaN if a term is not finite)
    error: float               # mean rms(x_d - x) / A
    effort: float              # mean mean(tau^2) / tau_ff^2
    diverged_share: float      # share of its (run, DOF) loops that diverged
    saturation_share: float    # max over DOFs of the clipped share of steps (limited cases)
    feasible: bool
    reason: str                # '' or why infeasible
    error_per_dof: np.ndarray  # (D,) mean rms(x_d - x) [m | rad]
    effort_per_dof: np.ndarray  # (D,) mean tau^2 [N^2 | (N m)^2]

    @property
    def objective(self) -> float:
        """What CMA-ES minimises: J, or INFEASIBLE + the violation."""
        if self.feasible:
            return self.cost
        return INFEASIBLE + self.diverged_share + self.saturation_share


def evaluate(problem: Problem, metrics: Metrics, n_candidates: int) -> list[Evaluation]:
    """The evaluations of the candidates of one task's metrics (candidate-major rows)."""
    n_rows = metrics['steps'].shape[0] // n_candidates
    limited_rows = np.repeat(problem.limited, n_rows // problem.n_cases)
    return evaluations(problem.config, problem.scales, metrics, n_candidates, limited_rows)


def evaluations(cfg: CostSettings, scales: Scales, metrics: Metrics, n_candidates: int,
                limited_rows: np.ndarray) -> list[Evaluation]:
    """The cost of the module docstring per candidate of ``metrics`` (candidate-major rows of
    (runs, DOFs) columns named as :data:`rov_control.batch.steps.ALL_METRICS`), ``scales``
    per DOF; ``limited_rows`` (rows per candidate,) the runs with a thrust limit, whose
    clipped share is bounded."""
    steps = np.maximum(metrics['steps'], 1)
    amp, thrust = scales.amplitude, scales.thrust
    with np.errstate(invalid='ignore', over='ignore'):
        rms_dx = np.sqrt(metrics['sum_true_dx2'] / steps)
        tau2 = metrics['sum_tau2'] / steps
    diverged = (metrics['diverged_at'] > 0) | ~np.isfinite(rms_dx) | ~np.isfinite(tau2)
    n_rows = rms_dx.shape[0] // n_candidates
    out = []
    for c in range(n_candidates):
        block = slice(c * n_rows, (c + 1) * n_rows)
        dx, t2, div = rms_dx[block], tau2[block], diverged[block]
        error = float(np.mean(dx / amp))
        effort = float(np.mean(t2 / thrust ** 2))
        cost = error + cfg.effort_weight * effort
        if not math.isfinite(cost):
            cost = math.nan
        share = 0.0
        if limited_rows.any():
            sat = metrics['saturated_steps'][block][limited_rows]
            share = float(np.max(sat.sum(axis=0) / steps[block][limited_rows].sum(axis=0)))
        reasons = []
        if div.any():
            reasons.append(f'{int(div.sum())} of {div.size} loops diverged')
        if share > cfg.max_saturation_share:
            reasons.append(f'thrust clipped in {share:.1%} of the steps (> '
                           f'{cfg.max_saturation_share:.1%})')
        out.append(Evaluation(cost, error, effort, float(div.mean()), share, not reasons,
                              '; '.join(reasons), dx.mean(axis=0), t2.mean(axis=0)))
    return out


# --- the search ----------------------------------------------------------------------------

@dataclass(frozen=True)
class Candidate:
    generation: int            # 0: the start, 1..: CMA-ES generations
    index: int
    z: np.ndarray              # ln(g / g_rule) per dimension
    evaluation: Evaluation


@dataclass
class TuneResult:
    problem: Any               # the Searchable of the search (Problem or VehicleProblem)
    candidates: list[Candidate]
    best: Candidate
    start: Candidate
    held_out: dict[str, Evaluation]       # 'tuned', problem.baseline (and 'start' if not it)
    seconds: float
    kernel_seconds: float
    dof_steps: int
    stop: str

    def generations(self) -> list[list[Candidate]]:
        out: dict[int, list[Candidate]] = {}
        for cand in self.candidates:
            out.setdefault(cand.generation, []).append(cand)
        return [out[g] for g in sorted(out)]


def run_tasks(runner: Runner, tasks: Sequence[BatchTask], chunk_runs: int | None
              ) -> list[Metrics]:
    if chunk_runs:
        return map_split(runner, tasks, chunk_runs)
    return runner.map(tasks)


def tune(problem: Searchable, runner: Runner, *, chunk_runs: int | None = None,
         progress: Callable[[str], None] | None = None) -> TuneResult:
    """CMA-ES (pycma, ask/tell) from ``search.start`` x the design rule (``problem``: a
    :class:`Problem` of the four-DOF kernel or the coupled vehicle's of
    :mod:`rov_control.analysis.vehicle_tune`); every generation one batch. The best feasible
    candidate (lowest J) is the result; then the tuned gains, the baseline (z = 0) and the
    start are evaluated on the held-out samples (one batch)."""
    import cma

    cfg = problem.config
    started = time.perf_counter()
    kernel = 0.0
    dof_steps = 0
    lo, hi = (math.log(b) for b in cfg.bounds)
    n = len(problem.dimensions)
    z0 = np.full(n, math.log(cfg.start))

    def run(points: np.ndarray, held_out: bool = False) -> list[Evaluation]:
        nonlocal kernel, dof_steps
        t0 = time.perf_counter()
        evals, steps = problem.evaluate_points(points, runner, chunk_runs, held_out=held_out)
        kernel += time.perf_counter() - t0
        dof_steps += steps
        return evals

    (start_eval,) = run(z0[None])
    start = Candidate(0, 0, z0, start_eval)
    candidates = [start]
    if progress is not None:
        progress(f'start {_fmt_cost(start_eval)}')
    es = cma.CMAEvolutionStrategy(z0, cfg.sigma0, {
        'bounds': [lo, hi], 'popsize': cfg.population, 'seed': cfg.seed, 'verbose': -9,
        'maxiter': cfg.generations, 'tolflatfitness': cfg.generations, 'tolfun': 0.0,
        'tolfunhist': 0.0, 'tolx': 1e-6})
    generation = 0
    stop = f'{cfg.generations} generations'
    while generation < cfg.generations:
        points = np.clip(np.array(es.ask(), dtype=float), lo, hi)
        generation += 1
        evaluations = run(points)
        es.tell(list(points), [e.objective for e in evaluations])
        candidates += [Candidate(generation, i, points[i], e) for i, e in enumerate(evaluations)]
        if progress is not None:
            best_now = _best(candidates)
            progress(f'gen {generation}: best {_fmt_cost(best_now.evaluation)}')
        stopped = {k: v for k, v in es.stop().items() if k != 'maxiter'}
        if stopped and generation < cfg.generations:
            stop = f'pycma stopped after {generation} generations ({", ".join(stopped)})'
            break
    best = _best(candidates)
    points = [best.z, np.zeros(n)] + ([z0] if cfg.start != 1.0 else [])
    held = run(np.array(points), held_out=True)
    names = ['tuned', problem.baseline, 'start'][:len(points)]
    if progress is not None:
        progress(f'held out: tuned {_fmt_cost(held[0])}')
    return TuneResult(problem, candidates, best, start, dict(zip(names, held)),
                      time.perf_counter() - started, kernel, dof_steps, stop)


def _best(candidates: Sequence[Candidate]) -> Candidate:
    """The feasible candidate of lowest J (the earliest on a tie); else the least violating."""
    feasible = [c for c in candidates if c.evaluation.feasible]
    if feasible:
        return min(feasible, key=lambda c: c.evaluation.cost)
    return min(candidates, key=lambda c: c.evaluation.objective)


def _fmt_cost(e: Evaluation) -> str:
    return f'J {e.cost:.4g}' if e.feasible else 'infeasible'


def pareto_front(error: np.ndarray, effort: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (error, effort), both minimised, by effort."""
    order = np.lexsort((error, effort))
    front = []
    best_error = math.inf
    for i in order:
        if error[i] < best_error:
            front.append(int(i))
            best_error = float(error[i])
    return np.array(front, dtype=np.int64)


def budget(cfg: TuneConfig, n_dofs: int, steps: int) -> int:
    """DOF-steps of the whole search (start, generations, held-out batch)."""
    per = len(cfg.cases) * n_dofs * steps
    return per * (cfg.runs * (1 + cfg.population * cfg.generations) + 3 * cfg.held_out)


def resolve_scenario(name: str) -> Path:
    """A scenario file, or the name of one in config/scenarios (``section4``)."""
    path = Path(name)
    if path.suffix in ('.yaml', '.yml') or path.exists():
        return path
    return resolve_config_file(f'scenarios/{name}.yaml', None)

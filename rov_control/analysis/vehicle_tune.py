"""Gain search on the coupled vehicle (``rov tune --vehicle-scenario``): the gains of one law on
the DOFs it drives (surge, sway, heave, yaw) of the BlueROV2 Heavy, by the CMA-ES of
:func:`rov_control.analysis.tune.tune`, around the scenario's own gains.

The vehicle tune file (config/tune_vehicle.yaml, every key documented there) has the four-DOF
tune file's ``duration``, ``divergence_factor``, ``cost``, ``constraints`` and ``search``
(:func:`rov_control.analysis.tune.common_fields`; a gain is g = g_0 exp(z), g_0 the
scenario's); its ``conditions`` are the vehicle's:

- per sample (stream index s: ``runs`` tuned on, ``held_out`` others judge): the start off the
  reference's first point by N(0, ``initial_position``²) per axis [m], the heading by
  N(0, ``initial_heading``²) and roll and pitch by N(0, ``initial_tilt``²) [rad], at rest, and
  a steady current N(0, ``current_sigma``²) [m/s] north and east;
- per case: ``model_error``, the model EL (11) and NL (15) believe is that times the vehicle's
  diagonal terms (:func:`rov_control.analysis.vehicle_robustness.family_document`).

The cost is the four-DOF tune's (:func:`rov_control.analysis.tune.evaluations`) over the
driven DOFs, with A_i the reference amplitude and tau_ff,i the peak of the diagonal model's
feed-forward along the world reference; a loop has diverged if the kernel stopped it or its
largest |x_d - x| exceeds ``divergence_factor`` A_i; the bounded saturation is the share of
samples where the allocation could not give τ_c (the T200's own limits, every case). Roll and
pitch keep the scenario's law and gains. Each generation is one
:func:`rov_control.batch.vehicle_simulator.simulate_vehicle` batch (candidates x cases x
samples), on this machine's cores.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace
from pathlib import Path
import textwrap
from typing import Any, Mapping, Sequence

import numpy as np

from rov_control.analysis.robustness import Scales
from rov_control.analysis.tune import (common_fields, Dimension, Evaluation, evaluations,
                                       scaled_gains)
from rov_control.analysis.vehicle_robustness import family_document
from rov_control.analysis.vehicle_study import DRIVEN
from rov_control.batch.runners import Runner
from rov_control.batch.vehicle_scenario import (quaternion_from_euler, VehicleScenario,
                                                vehicle_scenarios_from_document)
from rov_control.batch.vehicle_simulator import simulate_vehicle
from rov_control.core.laws import Law
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.config_values import as_float, as_int, check_keys, ConfigError, require
from rov_sim.params import PARAM_NAMES

VEHICLE_TUNE_KEYS = frozenset({'duration', 'divergence_factor', 'conditions', 'cost',
                               'constraints', 'search'})
CONDITION_KEYS = frozenset({'runs', 'held_out', 'seed', 'initial_position', 'initial_heading',
                            'initial_tilt', 'current_sigma', 'cases'})
CASE_KEYS = frozenset({'model_error'})
GAIN_ARRAYS = ('kp', 'kd', 'ki', 'epsilon', 'gamma')


@dataclass(frozen=True)
class VehicleTuneConfig:
    """A parsed vehicle tune file (config/tune_vehicle.yaml documents every key)."""

    duration: float
    divergence_factor: float
    runs: int
    held_out: int
    condition_seed: int
    initial_position: float      # [m] std per axis
    initial_heading: float       # [rad] std
    initial_tilt: float          # [rad] std of roll and of pitch
    current_sigma: float         # [m/s] std north and east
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

    def with_(self, **changes: Any) -> VehicleTuneConfig:
        return replace(self, **changes)


def load_vehicle_tune(path: str | Path) -> VehicleTuneConfig:
    path = Path(path)
    try:
        return vehicle_tune_from_mapping(load_yaml_file(path))
    except ConfigError as error:
        raise ConfigError(f'{path}: {error.key}', error.reason) from None


def vehicle_tune_from_mapping(doc: Any) -> VehicleTuneConfig:
    """Validate a vehicle tune document; :class:`ConfigError` names the key and the reason."""
    check_keys(doc, VEHICLE_TUNE_KEYS, '')
    cond = doc.get('conditions', {}) or {}
    check_keys(cond, CONDITION_KEYS, 'conditions')
    cases_doc = require(cond, 'cases', 'conditions.cases')
    if not isinstance(cases_doc, list) or not cases_doc:
        raise ConfigError('conditions.cases', f'must be a non-empty list of cases, each a '
                          f'mapping of {sorted(CASE_KEYS)} ({{}}: nominal)')
    cases = []
    for i, case in enumerate(cases_doc):
        path = f'conditions.cases[{i}]'
        check_keys(case or {}, CASE_KEYS, path)
        cases.append({k: as_float(v, f'{path}.{k}', strictly_positive=True)
                      for k, v in (case or {}).items()})

    def sigma(key: str) -> float:
        return as_float(cond.get(key, 0.0), f'conditions.{key}', minimum=0.0)

    return VehicleTuneConfig(
        **common_fields(doc),
        runs=as_int(cond.get('runs', 4), 'conditions.runs', minimum=1),
        held_out=as_int(cond.get('held_out', 8), 'conditions.held_out', minimum=1),
        condition_seed=as_int(cond.get('seed', 0), 'conditions.seed', minimum=0),
        initial_position=sigma('initial_position'), initial_heading=sigma('initial_heading'),
        initial_tilt=sigma('initial_tilt'), current_sigma=sigma('current_sigma'),
        cases=tuple(cases))


@dataclass(frozen=True)
class Sample:
    """The random background of one run: where it starts and the current it meets."""

    position: np.ndarray         # (3,) [m] odom_ned
    euler: np.ndarray            # (3,) roll, pitch, yaw [rad]
    current: np.ndarray          # (3,) [m/s] odom_ned


def draw_samples(cfg: VehicleTuneConfig, scenario: VehicleScenario, first: int, count: int
                 ) -> list[Sample]:
    """Samples ``first .. first + count - 1``: sample s is drawn from its own stream
    (``conditions.seed``, s), so the tuned-on and held-out sets never share one."""
    x0 = scenario.reference.sample(np.zeros(1))[0, :, 0]     # north, east, down, heading
    out = []
    for s in range(first, first + count):
        rng = np.random.default_rng([cfg.condition_seed, s])
        dp = rng.normal(0.0, 1.0, 3) * cfg.initial_position
        tilt = rng.normal(0.0, 1.0, 2) * cfg.initial_tilt
        heading = float(x0[3] + rng.normal() * cfg.initial_heading)
        current = np.concatenate([rng.normal(0.0, 1.0, 2) * cfg.current_sigma, [0.0]])
        out.append(Sample(x0[:3] + dp, np.array([tilt[0], tilt[1], heading]), current))
    return out


def vehicle_scales(scenario: VehicleScenario) -> Scales:
    """Per driven DOF: the reference amplitude A, its peak speed A w and the peak feed-forward
    thrust max |m vd' + d_Q v_d|v_d| + d_L v_d + b| of the diagonal model along the world
    reference over its longest period (the four-DOF scales, :func:`rov_control.analysis.
    robustness.scales_of`)."""
    ref = scenario.reference
    if getattr(ref, 'amplitude', None) is None:
        raise ConfigError('reference', 'rov tune needs a sinusoid reference (amplitude, '
                          'period: the scales of the cost)')
    amplitude = np.asarray(getattr(ref, 'amplitude'), dtype=float)
    period = np.asarray(getattr(ref, 'period'), dtype=float)
    sample = ref.sample(np.linspace(0.0, float(period.max()), 4001))
    psi = scenario.model.psi[list(DRIVEN)]
    v_d = sample[..., 1]
    feed = (psi[:, 0] * sample[..., 2] + psi[:, 1] * v_d * np.abs(v_d) + psi[:, 2] * v_d
            + psi[:, 3])
    return Scales(amplitude, amplitude * 2.0 * np.pi / period, np.abs(feed).max(axis=0), psi)


@dataclass
class VehicleProblem:
    """One law's search on the coupled vehicle: ``template`` and ``held_out`` are the runs of
    every case x sample (case-major) with the scenario's gains; a candidate replaces the gains
    of the driven DOFs in copies of their controllers."""

    config: VehicleTuneConfig
    law: str
    scenario: VehicleScenario          # the nominal run (the scenario's gains and model)
    scenario_path: Path
    scales: Scales
    rule: dict[str, np.ndarray]        # the scenario's gains of the driven DOFs
    dimensions: tuple[Dimension, ...]
    template: list[VehicleScenario]
    held_out: list[VehicleScenario]

    baseline = "scenario's gains"
    """What z = 0 is: the gains the search starts around."""

    @property
    def baseline_source(self) -> str:
        return self.scenario_path.name

    @property
    def dof_names(self) -> tuple[str, ...]:
        return tuple(self.scenario.dof_names[j] for j in DRIVEN)

    @property
    def n_cases(self) -> int:
        return len(self.config.cases)

    def gains(self, z: np.ndarray) -> dict[str, np.ndarray]:
        """The gains of the driven DOFs of ln-factors ``z``."""
        return scaled_gains(self.rule, self.dimensions, z)

    def controller_gains(self, controller: Any, z: np.ndarray) -> Any:
        """``controller`` (six DOFs) with the driven DOFs' gains of ``z``."""
        gains = self.gains(z)
        changes = {}
        for name in GAIN_ARRAYS:
            full = np.array(getattr(controller, name), dtype=float)
            full[list(DRIVEN)] = gains[name]
            changes[name] = full
        return replace(controller, **changes)

    def tuned_scenario(self, z: np.ndarray) -> VehicleScenario:
        """The nominal run with the gains of ``z``."""
        return replace(self.scenario,
                       controller=self.controller_gains(self.scenario.controller, z))

    def runs(self, points: np.ndarray, *, held_out: bool = False) -> list[VehicleScenario]:
        """Every candidate (rows of ln-factors) x cases x samples, candidate-major."""
        base = self.held_out if held_out else self.template
        return [replace(s, controller=self.controller_gains(s.controller, z),
                        label=f'{s.label}/c{c}')
                for c, z in enumerate(np.asarray(points, dtype=float)) for s in base]

    def evaluate_points(self, points: np.ndarray, runner: Runner, chunk_runs: int | None, *,
                        held_out: bool = False) -> tuple[list[Evaluation], int]:
        """One :func:`simulate_vehicle` batch of the candidates ``points``, evaluated (the
        runner is not used: the vehicle's kernel runs here)."""
        result = simulate_vehicle(self.runs(points, held_out=held_out), record=False)
        driven = list(DRIVEN)
        metrics = {k: np.asarray(v)[:, driven] for k, v in result.metrics.items()}
        too_far = metrics['max_abs_dx'] > self.config.divergence_factor * self.scales.amplitude
        metrics['diverged_at'] = np.where(too_far, np.maximum(metrics['diverged_at'], 1.0),
                                          metrics['diverged_at'])
        n_rows = len(self.held_out if held_out else self.template)
        evals = evaluations(self.config, self.scales, metrics, len(points),
                            np.ones(n_rows, dtype=bool))
        return evals, int(result.metrics['steps'].sum())

    def conditions_text(self) -> str:
        """The report's paragraph on the Monte Carlo conditions."""
        cfg = self.config
        cases = ', '.join(f'model_error {c["model_error"]:g}' if c else 'nominal'
                          for c in cfg.cases)
        s = self.scenario
        return (f'Conditions, on the coupled vehicle of {s.vehicle_file.name} ({s.allocation} '
                f'allocation, the T200 limits and lag): cases {cases} (model_error: the EL/NL '
                "model is that times the vehicle's diagonal terms); per sample a start off the "
                f"reference's first point by N(0, {cfg.initial_position:g}^2) m per axis, "
                f'N(0, {cfg.initial_heading:g}^2) rad in heading, N(0, {cfg.initial_tilt:g}^2) '
                f'rad in roll and pitch, and a steady current N(0, {cfg.current_sigma:g}^2) m/s '
                f'north and east; {cfg.duration:g} s per run, {s.plant_substeps} RK4 '
                f"sub-steps per period. Roll and pitch keep the scenario's law and gains. "
                f'"Clipped" is the share of samples where the allocation could not give tau_c. '
                f'Tuned on {cfg.runs} samples per case (streams 0..{cfg.runs - 1}, seed '
                f'{cfg.condition_seed}); judged below on {cfg.held_out} held-out samples per '
                f'case (streams {cfg.runs}..{cfg.runs + cfg.held_out - 1}).')


def base_document(path: Path, law: str, duration: float) -> dict[str, Any]:
    """The vehicle scenario file's document for one law (its sweep dropped)."""
    doc = load_yaml_file(path)
    if not isinstance(doc, dict):
        raise ConfigError(str(path), 'not a scenario mapping')
    doc = copy.deepcopy(doc)
    doc.pop('sweep', None)
    doc['controller'] = {**(doc.get('controller') or {}), 'law': law}
    doc['duration'] = float(duration)
    return doc


def build_vehicle_problem(cfg: VehicleTuneConfig, scenario_path: Path, law: str
                          ) -> VehicleProblem:
    """The tuning problem of ``law`` on the vehicle scenario file (a sinusoid reference)."""
    if law not in cfg.gains:
        raise ConfigError(f'search.gains.{law}', f'missing: which gains of {law} to search')
    doc = base_document(scenario_path, law, cfg.duration)

    def scenario_of(document: Mapping[str, Any]) -> VehicleScenario:
        return vehicle_scenarios_from_document(document, base_dir=scenario_path.parent,
                                               name=scenario_path.stem)[0]

    nominal = scenario_of(doc)
    scales = vehicle_scales(nominal)
    ctl = nominal.controller
    driven = list(DRIVEN)
    if any(ctl.laws[j] is not Law.parse(law) for j in driven):
        raise ConfigError(f'{scenario_path}: controller.law_per_dof', f'overrides {law} on a '
                          'DOF the law drives (surge, sway, heave, yaw): nothing to tune there')
    rule = {name: np.array(getattr(ctl, name), dtype=float)[driven] for name in GAIN_ARRAYS}
    dimensions = tuple(Dimension(gain, j) for gain in cfg.gains[law]
                       for j in range(len(driven)))
    names = [nominal.dof_names[j] for j in driven]
    for dim in dimensions:
        if dim.gain.startswith('gamma.'):
            base = rule['gamma'][dim.dof, PARAM_NAMES.index(dim.gain[6:])]
        else:
            base = rule['gamma' if dim.gain == 'gamma' else dim.gain][dim.dof]
        if not np.all(np.asarray(base) > 0):
            raise ConfigError(f'{scenario_path}: controller.{dim.gain}', f'is 0 for '
                              f'{names[dim.dof]}: a factor of 0 stays 0 (give the scenario a '
                              'gain to start from, or leave it out of search.gains)')
    cases = [nominal if not case else scenario_of(family_document(
        doc, 'model_error', case['model_error'], nominal.model.psi)) for case in cfg.cases]

    def runs(first: int, count: int) -> list[VehicleScenario]:
        samples = draw_samples(cfg, nominal, first, count)
        return [replace(case, label=f'case{i}/s{first + k}', initial_position=sample.position,
                        initial_attitude=quaternion_from_euler(*(float(a) for a in sample.euler)),
                        initial_velocity=np.zeros(6), current=sample.current)
                for i, case in enumerate(cases) for k, sample in enumerate(samples)]

    return VehicleProblem(cfg, law, nominal, scenario_path, scales, rule, dimensions,
                          runs(0, cfg.runs), runs(cfg.runs, cfg.held_out))


def vehicle_budget(cfg: VehicleTuneConfig, steps: int) -> int:
    """DOF-steps of the whole search (start, generations, held-out batch), six DOFs a run."""
    per = len(cfg.cases) * 6 * steps
    return per * (cfg.runs * (1 + cfg.population * cfg.generations) + 3 * cfg.held_out)


def scenario_text(problem: VehicleProblem, z: np.ndarray, header: Sequence[str]) -> str:
    """The vehicle scenario file of the tuned gains: the scenario's document (its sweep
    dropped, the vehicle file absolute, the scenario's duration) with the law and the six
    DOFs' gains of ``z``; ``header`` as comment lines."""
    import yaml

    doc = load_yaml_file(problem.scenario_path)
    doc = copy.deepcopy(doc)
    doc.pop('sweep', None)
    doc['vehicle'] = str(problem.scenario.vehicle_file.resolve())
    doc['name'] = f'{doc.get("name", problem.scenario_path.stem)}_tuned_{problem.law}'
    controller = problem.controller_gains(problem.scenario.controller, z)
    section = dict(doc.get('controller') or {})
    section['law'] = problem.law
    for name in ('kp', 'kd', 'ki', 'epsilon'):
        section[name] = [float(v) for v in getattr(controller, name)]
    section['gamma'] = {p: [float(v) for v in controller.gamma[:, i]]
                        for i, p in enumerate(PARAM_NAMES)}
    doc['controller'] = section
    body = yaml.safe_dump(doc, sort_keys=False, width=99, default_flow_style=None)
    lines = [line for text in header for line in textwrap.wrap(
        text, 97, break_on_hyphens=False, break_long_words=False)]
    return ''.join(f'# {line}\n' for line in lines) + body

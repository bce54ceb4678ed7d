"""``rov robustness --vehicle-scenario``: the seven laws on the coupled vehicle, one disturbance
family off nominal at a time (issue 26; the four-DOF study is :mod:`.robustness`).

What the paper's conclusion says its simulations do not show, asked of the coupled BlueROV2
Heavy (:mod:`rov_control.batch.vehicle_kernel`: its own T200 limits and lag, so thrust
saturation is the vehicle's, not a level), per family and level one batch of the scenario's
laws (:func:`rov_control.batch.vehicle_simulator.simulate_vehicle`), deterministic (the
kernel of the coupled vehicle has no sensor noise; the four-DOF study samples that):

- ``model_error``: the model EL (11) and NL (15) believe is ``level`` x the vehicle's diagonal
  terms (all four parameters of every DOF; 1 is the scenario's model (a)). The adaptive laws
  keep the scenario's Ψ̂(0) and adapt; PD and PID use no model, so their rows equal nominal;
- ``failed_thruster``: the named thrusters (a level is one name, or several joined by ``+``)
  produce nothing and the allocation leaves them out (T⁺ of the others). While nothing
  saturates, any seven of the eight still give τ_c exactly (T keeps rank 6), so a single
  failure leaves the runs as they were (only the residual's rounding moves); the default
  levels add the two front horizontal and the two front vertical thrusters together;
- ``current``: a steady ocean current of ``level`` m/s towards world north (``odom_ned`` x).

Per law and level: the rms of Δx over the final window on the driven DOFs (surge, sway, heave
[m], yaw [rad]) and the same relative to the law's nominal run, whether it diverged, the share
of samples where the allocation could not give τ_c, the largest share any thruster spent at a
limit, and the allocation's rms residual. Written as ``summary.md``, ``results.csv`` and
``results.json`` into OUT, all or nothing (:func:`rov_control.core.outputs.staged`).
"""

from __future__ import annotations

import copy
import csv
from dataclasses import dataclass
import io
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from rov_control.analysis.vehicle_study import DRIVEN, thruster_rows
from rov_control.batch.vehicle_scenario import VehicleScenario, vehicle_scenarios_from_document
from rov_control.batch.vehicle_simulator import simulate_vehicle
from rov_control.core import outputs
from rov_control.core.laws import LAW_NAMES
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.params import PARAM_NAMES

FAMILIES = ('model_error', 'failed_thruster', 'current')
DEFAULT_LEVELS: Mapping[str, tuple[float, ...]] = {
    'model_error': (0.25, 0.5, 0.75, 1.5, 2.0),  # the four-DOF study's (robustness.yaml)
    'current': (0.05, 0.1, 0.2)}                 # [m/s]: 0.2 is the track's peak speed
"""The levels of the numeric families; ``failed_thruster`` runs every thruster by default."""
COLUMNS = ('family', 'level', 'law', 'diverged', 'rms_dx_surge', 'rms_dx_sway', 'rms_dx_heave',
           'rms_dx_yaw', 'rms_dx_vs_nominal', 'allocation_saturated_share',
           'max_thruster_saturated_share', 'residual_rms')
NOMINAL = 'nominal'


@dataclass(frozen=True)
class VehicleRobustness:
    """The rows of :data:`COLUMNS` (nominal first), and what produced them."""

    scenario: Path
    duration: float
    rows: list[dict[str, Any]]


def family_document(doc: Mapping[str, Any], family: str, level: Any,
                    model: np.ndarray) -> dict[str, Any]:
    """The scenario document ``doc`` with ``family`` at ``level`` (``model`` (6, 4) the
    vehicle's diagonal terms)."""
    out = copy.deepcopy(dict(doc))
    if family == 'model_error':
        out['controller']['model'] = {name: [float(level) * float(x) for x in model[:, i]]
                                      for i, name in enumerate(PARAM_NAMES)}
    elif family == 'failed_thruster':
        out['failed_thrusters'] = str(level).split('+')
    elif family == 'current':
        out['current'] = [float(level), 0.0, 0.0]
    elif family != NOMINAL:
        raise ValueError(f'unknown family {family!r} (expected one of {list(FAMILIES)})')
    return out


def _scenarios(doc: Mapping[str, Any], path: Path, laws: Sequence[str] | None
               ) -> list[VehicleScenario]:
    return vehicle_scenarios_from_document(doc, base_dir=path.parent, name=path.stem,
                                           laws=list(laws) if laws else None)


def run_vehicle_robustness(path: Path, *, families: Sequence[str] = FAMILIES,
                           levels: Mapping[str, Sequence[Any]] | None = None,
                           duration: float | None = None,
                           laws: Sequence[str] | None = None) -> VehicleRobustness:
    """Nominal, then every level of every family in ``families`` (``levels`` overrides
    :data:`DEFAULT_LEVELS`; ``failed_thruster`` levels are thruster names)."""
    doc = copy.deepcopy(load_yaml_file(path))
    if duration is not None:
        doc['duration'] = float(duration)
    nominal = _scenarios(doc, path, laws)
    model = nominal[0].model.psi
    names = nominal[0].vehicle.thruster_names
    pairs = (f'{names[0]}+{names[1]}', f'{names[4]}+{names[5]}') if len(names) == 8 else ()
    chosen = {**DEFAULT_LEVELS, 'failed_thruster': tuple(names) + pairs, **(levels or {})}
    bad = [n for level in chosen['failed_thruster'] for n in str(level).split('+')
           if n not in names]
    if bad:
        raise ValueError(f'failed_thruster: {bad} are not thrusters of the vehicle '
                         f'({", ".join(names)})')
    plan: list[tuple[str, Any]] = [(NOMINAL, '')]
    plan += [(f, level) for f in families for level in chosen[f]]
    rows: list[dict[str, Any]] = []
    base: dict[str, float] = {}
    for family, level in plan:
        scenarios = (nominal if family == NOMINAL else
                     _scenarios(family_document(doc, family, level, model), path, laws))
        result = simulate_vehicle(scenarios, record=False)
        rms = result.rms('dx', final=True)[:, list(DRIVEN)]
        for b, (s, th) in enumerate(zip(scenarios, thruster_rows(result))):
            total = float(np.sqrt(np.mean(rms[b] ** 2)))
            if family == NOMINAL:
                base[s.label] = total
            rows.append({
                'family': family, 'level': level, 'law': s.label,
                'diverged': bool(result.diverged[b]),
                **{f'rms_dx_{dof}': float(rms[b, j])
                   for j, dof in enumerate(('surge', 'sway', 'heave', 'yaw'))},
                'rms_dx_vs_nominal': total / base[s.label] if base[s.label] > 0 else np.nan,
                'allocation_saturated_share': th['allocation_saturated_share'],
                'max_thruster_saturated_share': max(th['saturated_share'].values()),
                'residual_rms': th['residual_rms']})
    return VehicleRobustness(path, float(nominal[0].duration), rows)


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(COLUMNS), lineterminator='\n')
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def summary_text(study: VehicleRobustness) -> str:
    lines = [f'# Robustness on the coupled vehicle: `{study.scenario}`', '',
             f'{study.duration:g} s per run; rms Δx over the final window (the last 10 %) on '
             'surge, sway, heave [m] and yaw [rad]; "x nominal": the rms of the four against '
             "the same law's nominal run. Saturated: share of samples.", '',
             '| family | level | law | diverged | rms Δx surge | sway | heave | yaw | '
             'x nominal | allocation saturated | worst thruster saturated | residual rms |',
             '|---' * 12 + '|']
    for r in study.rows:
        lines.append(
            f'| {r["family"]} | {r["level"]} | {LAW_NAMES.get(r["law"], r["law"])} | '
            f'{"yes" if r["diverged"] else "no"} | {r["rms_dx_surge"]:.3g} | '
            f'{r["rms_dx_sway"]:.3g} | {r["rms_dx_heave"]:.3g} | {r["rms_dx_yaw"]:.3g} | '
            f'{r["rms_dx_vs_nominal"]:.3g} | {r["allocation_saturated_share"]:.3f} | '
            f'{r["max_thruster_saturated_share"]:.3f} | {r["residual_rms"]:.3g} |')
    return '\n'.join(lines) + '\n'


def write_vehicle_robustness(study: VehicleRobustness, out: Path) -> dict[str, Path]:
    """summary.md, results.csv, results.json into ``out`` (replaced), all or nothing."""
    with outputs.staged(out) as work:
        (work / 'summary.md').write_text(summary_text(study), encoding='utf-8')
        (work / 'results.csv').write_text(csv_text(study.rows), encoding='utf-8')
        (work / 'results.json').write_text(json.dumps(
            {'scenario': str(study.scenario), 'duration': study.duration, 'rows': study.rows},
            indent=1), encoding='utf-8')
    return {name: out / name for name in ('summary.md', 'results.csv', 'results.json')}

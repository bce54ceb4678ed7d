"""From an identification result to parameter files: ``rov identify BAG --write-params DIR``.

- ``DIR/controller.yaml``: the controller node's ``model.*`` (what EL (11) and NL (15) believe)
  and ``psi_hat0.*`` (Psi^(0) of the adaptive laws) are the identified Psi = [m, d_Q, d_L, b];
  the gains follow section4.yaml's design rule (:mod:`rov_control.core.design`) of the
  identified masses, with Gamma scaled to section4's reference per DOF.
- ``DIR/plant.yaml``: the identified vehicle for the plant node or a scenario's ``plant:``,
  in the layout of config/jhu_rov.yaml.

An identified drag below zero (noise, d_L = 0 in Table 3) is written as 0, as the laws and
the plant need d_Q, d_L >= 0; the comment of that value says so. A mass that is not > 0 (or a
non-finite parameter) cannot be deployed: :class:`IdentificationError`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from rov_control.analysis.identification.identifier import (IdentificationError,
                                                            IdentificationResult)
from rov_control.analysis.parameter_writer import (controller_entries, parameter_file_text,
                                                   plant_entries, write_text)
from rov_control.core.design import design_gains, DesignRule, SECTION4
from rov_control.core.paths import config_dir
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.params import DOF_NAMES, PARAM_NAMES, PlantParameters

UNITS = {'mass': ('kg', 'kg m^2'), 'quadratic_drag': ('kg/m', 'kg m^2'),
         'linear_drag': ('kg/s', 'kg m^2/s'), 'buoyancy': ('N', 'N m'),
         'kp': ('N/m', 'N m/rad'), 'kd': ('N s/m', 'N m s/rad'), 'ki': ('N/(m s)', 'N m/(rad s)'),
         'epsilon': ('1/s', '1/s')}
DESIGN_SCENARIO = 'section4.yaml'


def units(name: str, dof_names: Sequence[str]) -> str:
    """``[kg, kg, kg, kg m^2]`` for the DOFs (the yaw unit for yaw)."""
    linear, angular = UNITS[name]
    return '[' + ', '.join(angular if d == 'yaw' else linear for d in dof_names) + ']'


def best_result(results: Sequence[IdentificationResult]) -> IdentificationResult:
    """The result with the smallest mean model error e_i over the DOFs (the first on a tie)."""
    return min(results, key=lambda r: float(np.mean(r.error)) if np.all(
        np.isfinite(r.error)) else np.inf)


def design_reference(dof_names: Sequence[str], scenario: Path | None = None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude A and period P per DOF of the design scenario's sinusoid (section4.yaml)."""
    path = scenario or config_dir() / 'scenarios' / DESIGN_SCENARIO
    ref = load_yaml_file(path)['reference']
    index = [DOF_NAMES.index(d) for d in dof_names]
    return (np.array([ref['amplitude'][i] for i in index], dtype=float),
            np.array([ref['period'][i] for i in index], dtype=float))


def deployable(result: IdentificationResult) -> tuple[PlantParameters, dict[str, str]]:
    """The identified plant (drag clipped to >= 0) and a note per clipped parameter."""
    psi = np.array(result.psi, dtype=float)
    names = list(result.dof_names)
    if not np.all(np.isfinite(psi)) or np.any(psi[:, 0] <= 0):
        bad = [names[j] for j in range(len(names))
               if not (np.all(np.isfinite(psi[j])) and psi[j, 0] > 0)]
        raise IdentificationError(f'{result.method}: no physical model of {", ".join(bad)} '
                                  '(mass not > 0 or a parameter not finite): nothing to '
                                  'deploy; record more exciting thrust')
    notes: dict[str, str] = {}
    for p in (1, 2):
        negative = [j for j in range(len(names)) if psi[j, p] < 0]
        if negative:
            notes[PARAM_NAMES[p]] = ('identified ' + ', '.join(
                f'{names[j]} {psi[j, p]:.4g}' for j in negative) + ', written as 0 (drag >= 0 '
                'in (3), (11), (15))')
            psi[negative, p] = 0.0
    return PlantParameters.from_psi(psi, names), notes


def controller_comments(rule: DesignRule, dof_names: Sequence[str], source: str,
                        model_comment: Mapping[str, str], psi_hat0_comment: str,
                        reference: tuple[np.ndarray, np.ndarray]) -> dict[str, str]:
    """Comments of the gains (the design rule and its inputs), the model and Psi^(0)."""
    a, period = reference
    rules = rule.describe()
    ref = (f'A = {", ".join(f"{v:g}" for v in a)}, P = {", ".join(f"{v:g}" for v in period)} s '
           f"({DESIGN_SCENARIO}'s reference)")
    out = {'dof_names': f'DOFs of {source}',
           'law': 'pd | pid | el | nl | ael | anl | eanl (switchable live)'}
    for name in ('kp', 'kd', 'ki', 'epsilon'):
        out[name] = (f'{units(name, dof_names)} design rule {rules[name]}'
                     + ('' if name == 'epsilon' else ', m = model.mass'))
    for name in PARAM_NAMES:
        key = f'gamma.{name}'
        out[key] = f'design rule {rules[key]}' + ('' if name == 'buoyancy' else f'; {ref}')
        out[f'model.{name}'] = model_comment[name]
        out[f'psi_hat0.{name}'] = psi_hat0_comment
    return out


def write_identified_params(result: IdentificationResult, out: Path, *, source: str,
                            law: str = 'el', rule: DesignRule = SECTION4,
                            others: Sequence[IdentificationResult] = ()) -> dict[str, Path]:
    """Write ``out/controller.yaml`` and ``out/plant.yaml`` of ``result``; their paths.

    ``source`` names the data (the bag); ``others`` are the results of the methods not used
    (named in the header with their model error)."""
    plant, notes = deployable(result)
    names = plant.dof_names
    errors = ', '.join(f'{d} {e:.3g}' for d, e in zip(names, result.error))
    why = ''
    if others:
        why = ' (smallest mean e_i; ' + '; '.join(
            f'{o.method}: {float(np.mean(o.error)):.3g}' for o in others) + ')'
    model_comment = {}
    for name in PARAM_NAMES:
        text = f'identified ({result.method}) from {source} {units(name, names)}'
        model_comment[name] = text + (f'; {notes[name]}' if name in notes else '')
    header_common = [
        f'Written by `rov identify {source} --write-params`: the vehicle identified by the '
        f'{result.method} method{why} from the recorded cmd_wrench and odom twist (Section 2), '
        f'model error e_i = mean |v_model - v_p| [m/s | rad/s]: {errors}.']
    reference = design_reference(names)
    gains = design_gains(plant.mass, *reference, rule)
    comments = controller_comments(rule, names, source, model_comment,
                                   'Psi^(0) of the adaptive laws: the identified model',
                                   reference)
    controller_header = header_common + [
        'Use: ros2 run rov_control controller --ros-args --params-file controller.yaml '
        "(parameters not listed keep the node's defaults, config/controller.yaml). "
        "The gains follow section4.yaml's design rule (rov_control.core.design) of the "
        'identified masses; `rov tune` searches better ones.']
    controller = parameter_file_text('controller', controller_entries(
        names, law, gains, plant.psi, plant.psi, comments), controller_header)
    plant_header = header_common + [
        'Use: ros2 run rov_control plant --ros-args --params-file plant.yaml, or '
        '`plant: plant.yaml` in a scenario (rov simulate, rov tune). Layout and units as '
        "config/jhu_rov.yaml; the other parameters keep the node's defaults."]
    plant_text = parameter_file_text('plant', plant_entries(
        plant, {'dof_names': f'DOFs of {source}', **model_comment}), plant_header)
    return {'controller': write_text(out / 'controller.yaml', controller),
            'plant': write_text(out / 'plant.yaml', plant_text)}

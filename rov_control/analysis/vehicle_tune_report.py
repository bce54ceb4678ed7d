"""The files of ``rov tune --vehicle-scenario`` that differ from the four-DOF tune's
(:mod:`rov_control.analysis.tune_report` writes the rest: report.md, the plots, candidates.csv).

- ``controller.yaml``: the controller node's parameters in vehicle mode, those that
  :func:`rov_control.ros.bringup.vehicle_node_parameters` gives a vehicle scenario (the
  ``vehicle_file``, the six DOFs' laws, gains and model, the allocation), with the tuned gains:
  ``ros2 run rov_control controller --ros-args --params-file controller.yaml``;
- ``scenario.yaml``: the vehicle scenario with the tuned gains, for what takes a vehicle
  scenario (``rov run --vehicle-file FILE --vehicle-scenario scenario.yaml``,
  ``rov simulate scenario.yaml``).
"""

from __future__ import annotations

import math
from pathlib import Path

from rov_control.analysis.parameter_writer import (Entry, parameter_file_text, ParameterValue,
                                                   write_text)
from rov_control.analysis.tune import TuneResult
from rov_control.analysis.vehicle_tune import scenario_text, VehicleProblem
from rov_control.analysis.vehicle_study import DRIVEN
from rov_control.ros.bringup import vehicle_node_parameters

MODE_PARAMETERS = ('wait_for_reference', 'odom_timeout')
"""What ``rov run`` sets by its mode (lockstep or realtime): not the tune's to write."""


def _searched(result: TuneResult) -> dict[str, list[float]]:
    problem: VehicleProblem = result.problem
    out: dict[str, list[float]] = {}
    for dim, z in zip(problem.dimensions, result.best.z):
        out.setdefault(dim.gain, [1.0] * len(DRIVEN))[dim.dof] = math.exp(z)
    return out


def _summary(result: TuneResult) -> str:
    problem: VehicleProblem = result.problem
    held = result.held_out
    return (f'on {problem.config.held_out} held-out samples per case J = '
            f'{held["tuned"].cost:.4g} vs {held[problem.baseline].cost:.4g} for the '
            f"scenario's gains ({problem.scenario_path.name}; report.md beside this file)")


def write_vehicle_controller(result: TuneResult, path: Path, command: str) -> Path:
    """The tuned controller's parameter file in vehicle mode (comments say what was tuned)."""
    problem: VehicleProblem = result.problem
    tuned = problem.tuned_scenario(result.best.z)
    params = vehicle_node_parameters(tuned, mode='realtime')['controller']
    names = [problem.scenario.dof_names[j] for j in DRIVEN]
    searched = _searched(result)
    comments = {'vehicle_file': 'the coupled vehicle (read-only): the node runs its six DOFs',
                'law': f'tuned for {problem.law} on the driven DOFs (surge, sway, heave, yaw)',
                'law_per_dof': f'{problem.scenario_path.name}: roll and pitch keep their law',
                'allocation': f'the allocation the search ran ({problem.scenario_path.name})',
                'control_period': 'the control period the gains were tuned at [s]'}
    for key in params:
        base = key.split('.')[0]
        factor = searched.get(key) or searched.get(base)
        if factor is not None:
            what = ', '.join(f'{d} {f:.3g}' for d, f in zip(names, factor))
            comments[key] = (f"tuned by rov tune: {what} x the scenario's gains; roll, pitch: "
                             "the scenario's")
        elif base in ('kp', 'kd', 'ki', 'epsilon', 'gamma', 'model', 'psi_hat0'):
            comments[key] = f"{problem.scenario_path.name}'s (not searched for {problem.law})"
    keys = [k for k in params if k not in MODE_PARAMETERS]
    sections = list(dict.fromkeys(k.split('.')[0] for k in keys))   # a section's keys together
    keys.sort(key=lambda k: ('.' in k, sections.index(k.split('.')[0])))
    entries = [Entry(key, _value(params[key]), comments.get(key, '')) for key in keys]
    entries.insert(1, Entry('dof_names', list(tuned.dof_names), "the vehicle's six DOFs"))
    header = [f'Written by `{command}`: the gains of {problem.law} of lowest cost J over the '
              f'Monte Carlo conditions of the vehicle tune file; {_summary(result)}.',
              'Use: ros2 run rov_control controller --ros-args --params-file controller.yaml '
              "(parameters not listed keep the node's defaults); the plant needs the same "
              'vehicle_file. rov run and rov simulate take scenario.yaml (beside this file).']
    return write_text(path, parameter_file_text('controller', entries, header))


def _value(value: object) -> ParameterValue:
    """A parameter of vehicle_node_parameters as the writer takes it."""
    if isinstance(value, (list, tuple)):
        if all(isinstance(v, str) for v in value):
            return [str(v) for v in value]
        return [float(v) for v in value]
    if isinstance(value, str):
        return value
    return float(value)  # type: ignore[arg-type]


def write_vehicle_scenario(result: TuneResult, path: Path, command: str) -> Path:
    """The vehicle scenario of the tuned gains (:func:`scenario_text`)."""
    problem: VehicleProblem = result.problem
    vehicle = problem.scenario.vehicle_file.resolve()
    header = [f'Written by `{command}`: {problem.scenario_path.name} with the tuned gains of '
              f'{problem.law} (surge, sway, heave, yaw; roll and pitch as there); '
              f'{_summary(result)}.',
              f'Use: rov run --vehicle-file {vehicle} --vehicle-scenario {path.name}; '
              f'rov simulate {path.name} --out DIR']
    return write_text(path, scenario_text(problem, result.best.z, header))

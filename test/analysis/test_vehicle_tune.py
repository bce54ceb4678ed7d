"""``rov tune`` on the coupled vehicle (rov_control.analysis.vehicle_tune): a candidate changes
the driven DOFs' gains only, the search improves on a deliberately bad start on held-out
samples, and a bad vehicle tune file is refused with the key and the reason."""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
import pytest

from rov_control.analysis.tune import tune
from rov_control.analysis.vehicle_study import DRIVEN
from rov_control.analysis.vehicle_tune import (build_vehicle_problem, load_vehicle_tune,
                                               vehicle_tune_from_mapping)
from rov_control.batch.runners import LocalRunner
from rov_control.core.paths import config_dir
from rov_control.core.yaml_io import load_yaml_file
from rov_sim.config_values import ConfigError

SCENARIO = config_dir() / 'scenarios' / 'bluerov2_heavy.yaml'
SHIPPED = load_yaml_file(config_dir() / 'tune_vehicle.yaml')


def tiny(**search: Any) -> dict[str, Any]:
    """The shipped vehicle tune file, made small: 20 s runs, 2 cases x 2 samples, 6 x 4."""
    doc = copy.deepcopy(SHIPPED)
    doc['duration'] = 20.0
    doc['conditions'].update(runs=2, held_out=3)
    doc['search'].update(population=6, generations=4, **search)
    return doc


def test_the_shipped_file_loads_and_states_every_law() -> None:
    cfg = load_vehicle_tune(config_dir() / 'tune_vehicle.yaml')
    assert set(cfg.gains) == {'pd', 'pid', 'el', 'nl', 'ael', 'anl', 'eanl'}
    assert cfg.held_out > cfg.runs and cfg.duration < 300.0


def test_a_candidate_changes_the_driven_gains_only() -> None:
    problem = build_vehicle_problem(vehicle_tune_from_mapping(tiny()), SCENARIO, 'pid')
    scenario = problem.scenario.controller
    assert problem.dof_names == ('surge', 'sway', 'heave', 'yaw')
    z = np.zeros(len(problem.dimensions))
    z[0] = math.log(2.0)                         # kp[surge]
    z[-1] = math.log(0.5)                        # ki[yaw]
    runs = problem.runs(np.stack([np.zeros_like(z), z]))
    n = len(problem.template)
    assert len(runs) == 2 * n == 2 * 2 * 2                     # candidates x cases x samples
    np.testing.assert_array_equal(runs[0].controller.kp, scenario.kp)
    tuned = runs[n].controller
    np.testing.assert_allclose(tuned.kp, scenario.kp * [2.0, 1, 1, 1, 1, 1])
    np.testing.assert_allclose(tuned.ki, scenario.ki * [1, 1, 1, 1, 1, 0.5])
    np.testing.assert_array_equal(tuned.kd, scenario.kd)
    assert [law.key for law in tuned.laws] == ['pid', 'pid', 'pid', 'pd', 'pd', 'pid']
    # the samples differ in start and current, and held-out ones are others
    starts = {tuple(s.initial_position) for s in problem.template}
    assert len(starts) == 2 and starts.isdisjoint(tuple(s.initial_position)
                                                  for s in problem.held_out)
    assert len({tuple(s.current) for s in problem.template}) == 2
    # the second case's EL/NL model is half the vehicle's
    np.testing.assert_allclose(problem.template[-1].controller.model, 0.5 * scenario.model)


def test_the_search_improves_a_bad_start_on_held_out_samples() -> None:
    """From 0.2 x the scenario's gains (a sluggish vehicle) the search lowers J on the samples it
    tuned on and on the held-out ones, and the result is feasible."""
    problem = build_vehicle_problem(vehicle_tune_from_mapping(tiny(start=0.2)), SCENARIO, 'pd')
    result = tune(problem, LocalRunner())
    held = result.held_out
    assert result.best.evaluation.feasible and held['tuned'].feasible
    assert result.best.evaluation.cost < result.start.evaluation.cost
    assert held['tuned'].cost < held['start'].cost
    assert set(held) == {'tuned', "scenario's gains", 'start'}
    assert len(result.candidates) == 1 + 6 * 4
    assert all(len(e.error_per_dof) == len(DRIVEN) for e in held.values())


@pytest.mark.parametrize('change, key', [
    ({'conditions': {'cases': [{'noise': 0.01}]}}, 'conditions.cases[0].noise'),
    ({'conditions': {'cases': [{'model_error': 0.0}]}}, 'conditions.cases[0].model_error'),
    ({'conditions': {'cases': []}}, 'conditions.cases'),
    ({'conditions': {'initial_tilt': -0.1, 'cases': [{}]}}, 'conditions.initial_tilt'),
    ({'search': {'gains': {'pd': ['ki']}}}, 'search.gains.pd'),
])
def test_a_bad_vehicle_tune_file_is_refused(change: dict[str, Any], key: str) -> None:
    doc = tiny()
    for section, values in change.items():
        doc[section] = values
    with pytest.raises(ConfigError) as caught:
        vehicle_tune_from_mapping(doc)
    assert caught.value.key == key

"""``rov robustness --vehicle-scenario`` (rov_control.analysis.vehicle_robustness): the laws on
the coupled BlueROV2 Heavy with one family off nominal at a time, short runs."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from rov_control.analysis.vehicle_robustness import (COLUMNS, run_vehicle_robustness,
                                                     VehicleRobustness)
from rov_control.cli.main import main
from rov_control.core.paths import config_dir

SCENARIO = config_dir() / 'scenarios' / 'bluerov2_heavy.yaml'
DOFS = ('surge', 'sway', 'heave', 'yaw')


@pytest.fixture(scope='module')
def study() -> VehicleRobustness:
    return run_vehicle_robustness(
        SCENARIO, duration=20.0, laws=('pd', 'el', 'anl'),
        levels={'model_error': (1.0, 0.5), 'failed_thruster': ('thruster3', 'thruster1+thruster2'),
                'current': (0.2,)})


def rms(study: VehicleRobustness, family: str, level: object, law: str) -> np.ndarray:
    (row,) = [r for r in study.rows
              if (r['family'], r['level'], r['law']) == (family, level, law)]
    return np.array([row[f'rms_dx_{d}'] for d in DOFS])


def test_a_model_error_reaches_only_the_laws_that_read_the_model(
        study: VehicleRobustness) -> None:
    for law in ('pd', 'anl'):                       # no model in PD; ANL adapts from Ψ̂(0)
        np.testing.assert_array_equal(rms(study, 'model_error', 0.5, law),
                                      rms(study, 'nominal', '', law))
    np.testing.assert_array_equal(rms(study, 'model_error', 1.0, 'el'),
                                  rms(study, 'nominal', '', 'el'))   # 1 x the model: (a)
    worse = rms(study, 'model_error', 0.5, 'el') / rms(study, 'nominal', '', 'el')
    assert np.all(worse[:3] > 2.0), worse           # half the mass and drag: EL lags


def test_one_failed_thruster_is_reallocated_and_two_are_not(study: VehicleRobustness) -> None:
    for law in ('pd', 'el', 'anl'):
        np.testing.assert_allclose(rms(study, 'failed_thruster', 'thruster3', law),
                                   rms(study, 'nominal', '', law), rtol=1e-9)
    front = rms(study, 'failed_thruster', 'thruster1+thruster2', 'el')
    assert front[3] > 2.0 * rms(study, 'nominal', '', 'el')[3]     # yaw and sway share two
    (row,) = [r for r in study.rows if r['level'] == 'thruster1+thruster2' and r['law'] == 'el']
    assert row['residual_rms'] > 0.1 and row['rms_dx_vs_nominal'] > 1.0


def test_a_current_pushes_the_vehicle_off_the_track(study: VehicleRobustness) -> None:
    assert rms(study, 'current', 0.2, 'el')[0] > 2.0 * rms(study, 'nominal', '', 'el')[0]
    assert all(not r['diverged'] for r in study.rows)


def test_rov_robustness_vehicle_scenario_writes_its_tables(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture
                                                           ) -> None:
    out = tmp_path / 'rob'
    assert main(['robustness', '--vehicle-scenario', 'bluerov2', '--duration', '10',
                 '--levels', 'current=0.1', '--out', str(out)]) == 0
    assert 'wrote' in capsys.readouterr().out
    with open(out / 'results.csv', newline='') as handle:
        rows = list(csv.DictReader(handle))
    assert list(rows[0]) == list(COLUMNS)
    assert {r['family'] for r in rows} == {'nominal', 'current'} and len(rows) == 14
    assert '| current | 0.1 |' in (out / 'summary.md').read_text(encoding='utf-8')
    assert main(['robustness', '--vehicle-scenario', 'bluerov2', '--runs', '3',
                 '--out', str(tmp_path / 'no')]) == 2
    assert main(['robustness', '--vehicle-scenario', 'bluerov2', '--levels',
                 'failed_thruster=thruster9', '--out', str(tmp_path / 'no')]) == 2
    assert not (tmp_path / 'no').exists()

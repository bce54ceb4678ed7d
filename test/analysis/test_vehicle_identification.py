"""``rov identify`` on a bag of the coupled BlueROV2 Heavy (issue 26): the decoupled model per
driven DOF against the vehicle's own diagonal terms.

The bag is what ``rov simulate config/scenarios/bluerov2_identification.yaml`` writes (PD along
rest-to-rest segments, no noise). The tolerance, 15 % of each parameter on the scale of
:func:`~rov_control.analysis.identification.vehicle.parameter_errors`, comes from what the
decoupled model cannot hold: on this bag the couplings it leaves out (Coriolis, the restoring
moments off level, the other DOFs' pull) are 2-18 % of each DOF's wrench (``coupling_share``,
asserted below 20 % so that the justification is checked too), so a fit closer than that is
not to be expected in the worst DOF and a looser one would let a wrong vehicle through less
clearly. A wrong vehicle file (the six-thruster BlueROV2's damping, about 8x less quadratic
drag in surge) fails the check.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from rov_control.analysis.identification import adaptive_identify, least_squares_identify
from rov_control.analysis.identification.deploy import best_result
from rov_control.analysis.identification.vehicle import (coupling_share, error_rows,
                                                         IDENTIFIED_DOFS, is_vehicle_bag,
                                                         parameter_errors, read_vehicle_bag)
from rov_control.cli.main import main
from rov_control.core.paths import config_dir

SCENARIO = config_dir() / 'scenarios' / 'bluerov2_identification.yaml'
VEHICLE = config_dir() / 'vehicles' / 'bluerov2_heavy.yaml'
TOLERANCE = 0.15
# Einarsson & Lipenitis 2020, the six-thruster BlueROV2 (config/vehicles/bluerov2_heavy.yaml
# says why it is not the Heavy's): the wrong vehicle for this bag.
WRONG_DAMPING = {'linear_damping': [4.03, 6.22, 5.18, 0.07, 0.07, 0.07],
                 'quadratic_damping': [18.18, 21.66, 36.99, 1.55, 1.55, 1.55]}


@pytest.fixture(scope='module')
def bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp('ident') / 'bag'
    assert main(['simulate', str(SCENARIO), '--out', str(out)]) == 0
    return out


def fits(path: Path, wrench: str = 'produced'):  # noqa: ANN201
    data = read_vehicle_bag(path, wrench=wrench).data   # type: ignore[arg-type]
    return data, [fit(data.tau, data.v, data.period, dof_names=data.dof_names)
                  for fit in (adaptive_identify, least_squares_identify)]


def test_the_fit_finds_the_vehicles_diagonal_terms(bag: Path) -> None:
    assert is_vehicle_bag(bag)
    data, results = fits(bag)
    assert data.dof_names == IDENTIFIED_DOFS
    share = coupling_share(data)
    assert np.all(share < 0.2), share           # the tolerance's premise
    assert np.all(share > 0.005), share         # the vehicle is coupled: the data show it
    best = best_result(results)
    errors = parameter_errors(best.psi, data.truth, data.v)
    assert errors.max() <= TOLERANCE, (best.method, errors)
    assert all(row['pass'] for row in error_rows(best.psi, data, TOLERANCE))
    # the paper's e_i: the identified model reproduces the recorded velocity to < 1 cm/s
    # (2 deg/s in yaw), a few % of the speeds the track reaches
    assert np.all(best.error < [0.01, 0.01, 0.01, np.radians(2.0)]), best.error


def test_the_commanded_wrench_shows_the_thrusters_lag_as_mass(bag: Path) -> None:
    data, produced = fits(bag)
    _, commanded = fits(bag, 'commanded')
    for p, c in zip(produced, commanded):
        e_p = parameter_errors(p.psi, data.truth, data.v)[:, 0]
        e_c = parameter_errors(c.psi, data.truth, data.v)[:, 0]
        assert np.all(c.psi[:, 0] > p.psi[:, 0]), (c.psi[:, 0], p.psi[:, 0])
        assert np.all(e_c > e_p), (e_c, e_p)


def test_rov_identify_checks_against_the_vehicle_file(bag: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    assert main(['identify', str(bag), '--tolerance', str(TOLERANCE)]) == 0
    text = capsys.readouterr().out
    assert 'vs vehicle' in text and 'check (' in text and text.rstrip().endswith('PASS')
    wrong = yaml.safe_load(VEHICLE.read_text(encoding='utf-8'))
    wrong.update(WRONG_DAMPING)
    path = tmp_path / 'bluerov2_six_thrusters.yaml'
    path.write_text(yaml.safe_dump(wrong), encoding='utf-8')
    assert main(['identify', str(bag), '--vehicle-file', str(path), '--tolerance',
                 str(TOLERANCE), '--json']) == 1
    doc = json.loads(capsys.readouterr().out)
    assert doc['check'] == {'tolerance': TOLERANCE, 'pass': False}
    surge = next(r for r in doc['errors'][doc['best']] if r['dof'] == 'surge')
    assert surge['e_dQ'] > 3.0 and not surge['pass']        # 141 identified against 18.18
    assert doc['truth']['surge']['quadratic_drag'] == WRONG_DAMPING['quadratic_damping'][0]

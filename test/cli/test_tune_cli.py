"""``rov tune`` on the command line: a quick run writes controller.yaml (the best feasible
candidate of candidates.csv, a valid controller parameter file), report.md, the two plots and
the candidates; bad input ends with one line and status 2."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from rov_control.cli.main import main
from rov_control.core.design import design_gains
from rov_control.ros.param_files import check_parameter_file, read_parameter_file

PNG = b'\x89PNG\r\n\x1a\n'


def test_quick_run_writes_the_gains_report_plots_and_candidates(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / 'tuned'
    assert main(['tune', 'section4', '--law', 'pid', '--dofs', 'surge', 'yaw', '--quick',
                 '--out', str(out)]) == 0
    captured = capsys.readouterr()
    assert 'held out' in captured.out and 'design rule J' in captured.out
    assert 'gen 4: best J' in captured.err and 'ETA' in captured.err      # the progress bar
    for name in ('convergence.png', 'tradeoff.png'):
        assert (out / name).read_bytes()[:8] == PNG
    with open(out / 'candidates.csv') as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 1 + 6 * 4                   # the start and 4 generations of 6
    assert rows[0]['generation'] == '0'
    best = min((r for r in rows if r['feasible'] == '1'), key=lambda r: float(r['cost']))
    path = out / 'controller.yaml'
    check_parameter_file('controller', path)
    values = read_parameter_file(path, 'controller')
    assert values['law'] == 'pid' and values['dof_names'] == ['surge', 'yaw']
    assert values['kinematics'] == 'decoupled'                     # section4's, as tuned
    rule = design_gains([266.3, 98.04], [1.0, 0.5], [20.0, 20.0])
    for name in ('kp', 'kd', 'ki'):
        factor = [float(best[f'factor {name}[{d}]']) for d in ('surge', 'yaw')]
        np.testing.assert_allclose(values[name], rule[name] * factor, rtol=1e-5)
    assert values['epsilon'] == rule['epsilon'].tolist()          # not searched for pid
    assert values['model.mass'] == [266.3, 98.04]                  # section4: model = plant
    report = (out / 'report.md').read_text()
    assert '## Held-out samples: tuned vs the design rule' in report
    assert 'convergence.png' in report and 'tradeoff.png' in report
    # a non-empty --out is refused unless --overwrite
    assert main(['tune', 'section4', '--law', 'pd', '--quick', '--out', str(out)]) == 2
    assert '--overwrite' in capsys.readouterr().err


@pytest.mark.parametrize('args, message', [
    (['--seed', '0'], '--seed must be >= 1'),
    (['--population', '1'], '--population must be >= 2'),
    (['--chunk-runs', '0'], '--chunk-runs must be >= 1'),
    (['--dofs', 'roll'], "unknown DOF 'roll'"),
    (['--config', 'missing.yaml'], 'missing.yaml: cannot read'),
])
def test_bad_input_is_one_line_and_status_2(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                            args: list[str], message: str) -> None:
    status = main(['tune', 'section4', '--law', 'pd', '--quick', '--out',
                   str(tmp_path / 'o'), *args])
    err = capsys.readouterr().err
    assert status == 2 and message in err and err.count('\n') == 1, err


def test_unknown_scenario_and_law(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['tune', 'nowhere', '--law', 'pd', '--out', str(tmp_path)]) == 2
    assert 'nowhere: no such scenario file' in capsys.readouterr().err
    with pytest.raises(SystemExit) as caught:         # argparse: choices
        main(['tune', 'section4', '--law', 'lqr', '--out', str(tmp_path)])
    assert caught.value.code == 2


def test_tune_on_an_identified_plant_file(tmp_path: Path) -> None:
    """--plant: the vehicle simulated, the masses of the design rule and EL's model are the
    plant file's (here Table 3 with every mass doubled, as rov identify would write it)."""
    from rov_control.analysis.parameter_writer import (parameter_file_text, plant_entries,
                                                       write_text)
    from rov_sim.params import PlantParameters
    table3 = PlantParameters.table3()
    heavy = PlantParameters.from_psi(table3.psi * [2.0, 1.0, 1.0, 1.0])
    plant = write_text(tmp_path / 'plant.yaml', parameter_file_text('plant', plant_entries(
        heavy, {})))
    out = tmp_path / 'tuned'
    assert main(['tune', 'section4', '--law', 'el', '--dofs', 'heave', '--quick', '--plant',
                 str(plant), '--out', str(out)]) == 0
    values = read_parameter_file(out / 'controller.yaml', 'controller')
    assert values['model.mass'] == [2.0 * 1603.3]
    with open(out / 'candidates.csv') as handle:
        rows = list(csv.DictReader(handle))
    best = min((r for r in rows if r['feasible'] == '1'), key=lambda r: float(r['cost']))
    rule = design_gains([2.0 * 1603.3], [0.5], [20.0])
    np.testing.assert_allclose(values['kp'], rule['kp'] * float(best['factor kp[heave]']),
                               rtol=1e-5)
    assert str(plant) in ' '.join((out / 'controller.yaml').read_text().split('# '))


def test_quick_vehicle_run_writes_a_vehicle_controller_and_a_scenario(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """rov tune bluerov2: controller.yaml is the vehicle controller's (six DOFs, the vehicle
    file, the tuned factors on the driven DOFs, roll and pitch as the scenario), scenario.yaml
    the same gains as a vehicle scenario; a bad allocation in the file is refused."""
    from rov_control.batch.vehicle_scenario import load_vehicle_scenarios
    from rov_control.core.paths import config_dir
    from rov_sim.config_values import ConfigError

    out = tmp_path / 'tuned'
    assert main(['tune', 'bluerov2', '--law', 'pd', '--quick', '--out', str(out)]) == 0
    captured = capsys.readouterr()
    assert "scenario's gains J" in captured.out and 'gen 4: best J' in captured.err
    for name in ('convergence.png', 'tradeoff.png'):
        assert (out / name).read_bytes()[:8] == PNG
    with open(out / 'candidates.csv') as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 1 + 6 * 4
    best = min((r for r in rows if r['feasible'] == '1'), key=lambda r: float(r['cost']))
    path = out / 'controller.yaml'
    check_parameter_file('controller', path)
    values = read_parameter_file(path, 'controller')
    assert values['dof_names'] == ['surge', 'sway', 'heave', 'roll', 'pitch', 'yaw']
    assert values['vehicle_file'].endswith('bluerov2_heavy.yaml') and values['law'] == 'pd'
    (base,) = load_vehicle_scenarios(config_dir() / 'scenarios' / 'bluerov2_heavy.yaml',
                                     laws=['pd'])
    factor = [float(best[f'factor kp[{d}]']) if d in ('surge', 'sway', 'heave', 'yaw') else 1.0
              for d in values['dof_names']]                 # roll, pitch: the scenario's
    np.testing.assert_allclose(values['kp'], base.controller.kp * factor, rtol=1e-5)
    (tuned,) = load_vehicle_scenarios(out / 'scenario.yaml')
    np.testing.assert_allclose(tuned.controller.kp, values['kp'], rtol=1e-12)
    np.testing.assert_allclose(tuned.controller.kd, values['kd'], rtol=1e-12)
    report = (out / 'report.md').read_text()
    assert "## Held-out samples: tuned vs the scenario's gains" in report
    bad = tmp_path / 'bad.yaml'
    bad.write_text(path.read_text().replace('allocation: scaled', 'allocation: bogus'))
    with pytest.raises(ConfigError, match='allocation'):
        check_parameter_file('controller', bad)


@pytest.mark.parametrize('args, message', [
    (['--vehicle-scenario', 'bluerov2', '--dofs', 'surge'], '--dofs does not apply'),
    (['--vehicle-scenario', 'bluerov2', '--scheduler', 'tcp://x:1'],
     '--scheduler does not apply'),
    (['section4', '--vehicle-scenario', 'bluerov2'], 'not both'),
    (['--vehicle-scenario', 'section4'], 'not a scenario of the coupled vehicle'),
    (['--vehicle-scenario', 'nowhere'], 'nowhere: no such scenario file'),
    ([], 'give a SCENARIO'),
])
def test_bad_vehicle_options_are_one_line_and_status_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str],
        message: str) -> None:
    status = main(['tune', '--law', 'pd', '--quick', '--out', str(tmp_path / 'o'), *args])
    err = capsys.readouterr().err
    assert status == 2 and message in err and err.count('\n') == 1, err

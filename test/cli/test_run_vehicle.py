"""``rov run --vehicle-file``: its bad input is one line and exit status 2, before any node
starts (the runs themselves are in test/ros/test_vehicle_ros.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rov_control.cli.errors import CliError
from rov_control.cli.main import main

VEHICLE = str(Path(__file__).resolve().parents[2] / 'config' / 'vehicles' / 'bluerov2_heavy.yaml')


@pytest.mark.parametrize('argv, words', [
    (['--vehicle-file', VEHICLE, '--vehicles', '2'], 'cannot be combined'),
    (['--vehicle-scenario', 'x.yaml'], 'needs --vehicle-file'),
    (['--vehicle-file', 'no/such/vehicle.yaml'], 'no such file'),
])
def test_refused(capsys: pytest.CaptureFixture[str], argv: list[str], words: str) -> None:
    assert main(['run', *argv, '--duration', '1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err


def test_a_bad_vehicle_scenario_is_named(capsys: pytest.CaptureFixture[str],
                                         tmp_path: Path) -> None:
    scenario = tmp_path / 'broken.yaml'
    scenario.write_text('vehicle: x.yaml\ncontroller: {law: nope}\n')
    assert main(['run', '--vehicle-file', VEHICLE, '--vehicle-scenario', str(scenario),
                 '--duration', '1']) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'broken.yaml' in err[0], err


def test_the_flag_is_not_an_abbreviation_of_the_fleet(
        capsys: pytest.CaptureFixture[str]) -> None:
    """``--vehicle`` alone is ambiguous between ``--vehicles`` and ``--vehicle-file``: argparse
    refuses it rather than guessing."""
    with pytest.raises(SystemExit) as exit_:
        main(['run', '--vehicle', VEHICLE])
    assert exit_.value.code == 2
    assert 'ambiguous' in capsys.readouterr().err


def test_a_controller_file_given_wins_over_the_scenario(tmp_path: Path) -> None:
    """The scenario's values reach the nodes as -p overrides, which outrank a params file: the
    keys of the controller file given are left to it, the plant keeps the vehicle's values."""
    from rov_control.cli import run_vehicle
    from rov_control.core.paths import config_file
    own = run_vehicle.scenario_parameters(config_file('vehicles/bluerov2_heavy.yaml'), None,
                                          'lockstep')
    assert 'kp' in own['controller'] and 'allocation' in own['controller']
    given = tmp_path / 'controller.yaml'
    given.write_text('controller:\n  ros__parameters:\n    kp: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]\n')
    out = run_vehicle.yield_to_files(own, {'plant': config_file('jhu_rov.yaml'),
                                           'controller': given, 'reference': None})
    assert 'kp' not in out['controller']
    assert out['controller']['allocation'] == own['controller']['allocation']
    assert out['plant'] == own['plant'] and out['reference'] == own['reference']
    bad = tmp_path / 'bad.yaml'
    bad.write_bytes(b'\xff\xfe')
    with pytest.raises(CliError, match='not UTF-8'):
        run_vehicle.yield_to_files(own, {'controller': bad})

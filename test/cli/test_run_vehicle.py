"""``rov run --vehicle-file``: its bad input is one line and exit status 2, before any node
starts (the runs themselves are in test/ros/test_vehicle_ros.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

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

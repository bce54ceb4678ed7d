"""``rov study bluerov2`` (rov_control.analysis.vehicle_study): the claims judged on the coupled
vehicle under the laws' models (a) and (b), with the thrusters' saturation and the allocation
residual and the figures, written all or nothing."""

from __future__ import annotations

import json
from pathlib import Path
import struct

import numpy as np
import pytest

from rov_control.analysis.claims import FAIL, NA, PASS
from rov_control.analysis.identification.vehicle import parameter_errors
from rov_control.analysis.vehicle_study import (DRIVEN, run_vehicle_study, VehicleStudy,
                                                write_vehicle_study)
from rov_control.cli.main import main
from rov_control.core.paths import config_dir

SCENARIO = config_dir() / 'scenarios' / 'bluerov2_heavy.yaml'


@pytest.fixture(scope='module')
def study() -> VehicleStudy:
    return run_vehicle_study(SCENARIO, duration=180.0, laws=('pd', 'nl', 'anl', 'eanl'))


def test_the_claims_are_judged_on_the_driven_dofs(study: VehicleStudy) -> None:
    dofs = {check.dof for claim in study.claims for check in claim.checks}
    assert dofs == {'surge', 'sway', 'heave', 'yaw'}
    verdicts = {claim.key: claim.verdict for claim in study.claims}
    assert verdicts['pid_bounded'] == NA                     # PID was not run
    assert PASS in verdicts.values()
    for claim in study.claims:                               # a failure says what was measured
        for check in claim.checks:
            if check.verdict == FAIL:
                assert check.summary and check.threshold


def test_the_report_has_the_claims_and_the_thrusters(tmp_path: Path,
                                                     study: VehicleStudy) -> None:
    out = write_vehicle_study(study, tmp_path / 'study')
    text = (out / 'report.md').read_text(encoding='utf-8')
    assert '## The claims on surge, sway, heave and yaw' in text
    assert 'thruster8' in text and 'residual rms' in text
    results = json.loads((out / 'results.json').read_text(encoding='utf-8'))
    assert results['laws'] == ['pd', 'nl', 'anl', 'eanl']
    shares = results['thrusters'][0]['saturated_share']
    assert sorted(shares) == [f'thruster{i}' for i in range(1, 9)]
    assert all(0.0 <= v <= 1.0 for v in shares.values())
    assert sorted(p.name for p in (out / 'bags').iterdir()) == [
        'anl', 'eanl', 'identification', 'model_b', 'nl', 'pd']
    assert (out / 'bags' / 'model_b' / 'metadata.yaml').is_file()    # one law again: NL
    assert sorted(results['models']) == ['a', 'b']
    assert results['models']['b']['laws_run'] == ['nl']
    with pytest.raises(FileExistsError):
        write_vehicle_study(study, out)


def test_model_b_is_identified_from_the_vehicle_and_reaches_the_laws(
        study: VehicleStudy) -> None:
    a, b = study.models
    ident = study.identified
    assert ident is not None and (a.model, b.model) == ('a', 'b')
    truth = a.result.scenarios[0].model.psi
    driven = list(DRIVEN)
    assert not np.array_equal(ident.psi[driven], truth[driven])     # identified, not copied
    assert np.all(parameter_errors(ident.psi[driven], truth[driven],
                                   np.ones((1, len(driven))))[:, :2] < 0.15)
    np.testing.assert_array_equal(ident.psi[[3, 4]], truth[[3, 4]])   # roll, pitch: (a)'s
    assert [s.label for s in b.result.scenarios] == ['nl']           # the one reading it
    np.testing.assert_array_equal(b.result.scenarios[0].controller.model, ident.psi)
    assert b.runs['pd'] is a.runs['pd'] and b.runs['anl'] is a.runs['anl']    # shared
    nl_a = a.result.records['tau'][:, study.laws.index('nl')]
    assert not np.allclose(b.result.records['tau'][:, 0], nl_a)     # the model reached NL
    assert [c.key for c in b.claims] == [c.key for c in a.claims]


def test_the_report_sets_the_models_side_by_side(tmp_path: Path, study: VehicleStudy) -> None:
    text = (write_vehicle_study(study, tmp_path / 'study') / 'report.md').read_text(
        encoding='utf-8')
    assert '| (a) measured | (a) | (b) measured | (b) |' in text
    assert "(a) the vehicle's diagonal terms" in text and 'identified from a bag' in text
    assert 'coupling share' in text and 'Claims whose verdict (b) changes' in text
    rows = [line for line in text.splitlines() if line.startswith('| 7 |')]   # NL's Δv
    assert rows and all(line.count('**') >= 4 or 'N/A' in line for line in rows)


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk, after checking the signature."""
    head = path.read_bytes()[:24]
    assert head[:8] == b'\x89PNG\r\n\x1a\n' and head[12:16] == b'IHDR', path
    width, height = struct.unpack('>II', head[16:24])
    return width, height


def test_the_figures_are_pngs_of_the_path_and_the_thrusts(tmp_path: Path,
                                                          study: VehicleStudy) -> None:
    out = write_vehicle_study(study, tmp_path / 'study')
    figures = sorted((out / 'figures').iterdir())
    assert [p.name for p in figures] == ['path_3d.png', 'thrusts.png']
    for path in figures:
        width, height = png_size(path)
        assert width >= 400 and height >= 400, (path, width, height)
        assert path.stat().st_size > 20_000, path          # drawn, not an empty canvas
    assert '![thrusts](figures/thrusts.png)' in (out / 'report.md').read_text(encoding='utf-8')
    bare = write_vehicle_study(study, tmp_path / 'bare', figures=False)
    assert not (bare / 'figures').exists()


def test_rov_study_bluerov2_runs_offline(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    code = main(['study', 'bluerov2', '--offline', '--duration', '30', '--laws', 'pd', 'nl',
                 '--out', str(tmp_path / 'out')])
    printed = capsys.readouterr().out
    assert code == 0                     # 30 s is too short to judge a claim: none fails
    assert 'report.md' in printed and 'claims without a FAIL' in printed
    assert 'model (a):' in printed and 'model (b):' in printed and 'identified (' in printed
    assert 'N/A' in (tmp_path / 'out' / 'report.md').read_text(encoding='utf-8')
    assert (tmp_path / 'out' / 'figures' / 'path_3d.png').is_file()
    assert main(['study', 'bluerov2', '--offline', '--duration', '30', '--laws', 'nl',
                 '--models', 'a', '--out', str(tmp_path / 'a')]) == 0
    assert 'model (b)' not in capsys.readouterr().out

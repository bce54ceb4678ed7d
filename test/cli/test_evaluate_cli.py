"""``rov evaluate``: table, --json, --csv and --plot on simulated bags; errors exit 2."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from offline_bags import LAWS
import pytest

from rov_control.cli.main import main


def test_table_json_csv(law_bags: Path, tmp_path: Path,
                        capsys: pytest.CaptureFixture[str]) -> None:
    bags = [str(law_bags / law) for law in LAWS]
    assert main(['evaluate', *bags, '--final-window', '5']) == 0
    table = capsys.readouterr().out
    assert all(f'\n{law:<14}{law:<6}surge' in table for law in LAWS)
    assert main(['evaluate', *bags, '--json', '--final-window', '5', '--csv',
                 str(tmp_path / 'm.csv'), '--tau-limit', '1000', '1000', '1000', '50']) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [b['label'] for b in doc['bags']] == list(LAWS)
    pd, el = doc['bags'][0]['dofs']['surge'], doc['bags'][1]['dofs']['surge']
    assert pd['final_rms_dx'] > 5 * el['final_rms_dx'] > 0   # EL beats PD (Section 4)
    assert 'final_estimates' in doc['bags'][4]['dofs']['yaw']
    assert 0.0 <= pd['saturation'] <= 1.0
    with open(tmp_path / 'm.csv', newline='') as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(LAWS) * 4
    assert {r['dof'] for r in rows} == {'surge', 'sway', 'heave', 'yaw'}
    assert float(rows[0]['rms_dx']) == pytest.approx(pd['rms_dx'], rel=1e-12)


def test_plots(law_bags: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Per bag and DOF an error figure (Figs. 1-3), for adaptive laws an estimates figure
    (Figs. 4-6), and one comparison: 6 * 4 + 3 * 4 + 1 = 37 PNGs, none trivial."""
    out = tmp_path / 'fig'
    assert main(['evaluate', *(str(law_bags / law) for law in ('pd', 'ael')), '--plot',
                 str(out)]) == 0
    assert 'wrote 13 figures' in capsys.readouterr().out
    files = sorted(out.glob('*.png'))
    assert len(files) == 2 * 4 + 4 + 1
    assert {f.name for f in files} >= {'pd_surge_errors.png', 'ael_yaw_estimates.png',
                                       'comparison.png'}
    assert not (out / 'pd_surge_estimates.png').exists()
    for f in files:
        assert f.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert f.stat().st_size > 25_000, f


def test_errors_exit_2_with_one_line(tmp_path: Path, law_bags: Path,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['evaluate', str(tmp_path / 'missing')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'missing' in err
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not an mcap file')
    assert main(['evaluate', str(tmp_path / 'junk')]) == 2
    err = capsys.readouterr().err
    assert err.count('\n') == 1 and 'junk.mcap' in err and 'Traceback' not in err
    assert main(['evaluate', str(law_bags / 'pd'), '--topic-error', 'nope']) == 2
    err = capsys.readouterr().err
    assert 'no namespace holds nope (sensor_msgs/msg/JointState)' in err
    assert 'topics in the bag: /cmd_wrench, /controller/error' in err and err.count('\n') == 1
    assert main(['evaluate', str(law_bags / 'pd'), '--tau-limit', '1']) == 2
    assert 'thrust limits' in capsys.readouterr().err

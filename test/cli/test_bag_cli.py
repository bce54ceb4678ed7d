"""``rov bag info`` and ``rov bag recover`` on good, killed and malformed bags."""

from __future__ import annotations

from pathlib import Path
import shutil

import pytest
from rosbags.highlevel import AnyReader

from rov_control.cli.main import main


def test_info(law_bags: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(['bag', 'info', str(law_bags / 'anl')]) == 0
    out = capsys.readouterr().out
    assert 'indexed' in out and 'duration:  19.990 s' in out
    for topic, msgtype in (('/odom', 'nav_msgs/msg/Odometry'),
                           ('/controller/estimates', 'std_msgs/msg/Float64MultiArray')):
        line = next(row for row in out.splitlines() if row.strip().startswith(topic + ' '))
        assert msgtype in line and '2000 msgs' in line and '100 Hz' in line
    assert 'scenario:' in out and 'controller: {"law": "anl"' in out
    assert 'laws: anl,anl,anl,anl' in out
    assert main(['bag', 'info', str(law_bags / 'anl'), '--json']) == 0
    assert '"count": 2000' in capsys.readouterr().out


def killed_copy(source: Path, target: Path) -> Path:
    """A copy of a bag as a SIGKILLed writer leaves it: no metadata.yaml, file cut short."""
    shutil.copytree(source, target)
    (target / 'metadata.yaml').unlink()
    (mcap,) = target.glob('*.mcap')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:int(len(data) * 0.6)])
    return target


def test_recover_killed_bag(law_bags: Path, tmp_path: Path,
                            capsys: pytest.CaptureFixture[str]) -> None:
    bag = killed_copy(law_bags / 'pd', tmp_path / 'killed')
    assert main(['bag', 'info', str(bag)]) == 0
    out = capsys.readouterr().out
    assert 'NOT indexed' in out and 'problem:' in out
    assert main(['bag', 'recover', str(bag)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'recovered {bag}') and 'damage: truncated' in out
    kept = {line.split(':')[0].strip(): int(line.split(':')[1]) for line in
            out.splitlines() if line.startswith('    ')}
    assert kept['/odom'] > 1000 and f'kept {sum(kept.values())} messages' in out
    assert (bag / 'metadata.yaml').is_file()
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == kept
    assert main(['bag', 'recover', str(bag)]) == 0
    assert 'file complete' in capsys.readouterr().out


@pytest.mark.parametrize('tool', ['info', 'recover'])
def test_malformed_input_exits_2_naming_the_file(tool: str, tmp_path: Path, law_bags: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    junk = tmp_path / 'junk'
    junk.mkdir()
    (junk / 'junk.mcap').write_bytes(b'\x00' * 100)
    assert main(['bag', tool, str(junk)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('rov bag: error: ') and 'junk.mcap' in err and err.count('\n') == 1
    assert main(['bag', tool, str(tmp_path / 'nowhere')]) == 2
    assert 'nowhere' in capsys.readouterr().err
    if tool == 'info':
        bad = tmp_path / 'badmeta'
        shutil.copytree(law_bags / 'el', bad)
        (bad / 'metadata.yaml').write_text('rosbag2_bagfile_information: [unclosed\n')
        assert main(['bag', tool, str(bad)]) == 2
        err = capsys.readouterr().err
        assert 'metadata.yaml' in err and 'YAML' in err and err.count('\n') == 1

"""rov_control.core.outputs.staged: OUT appears complete or not at all, an existing OUT is
replaced only once the new one is complete, and a signal during the move waits for its end."""

from __future__ import annotations

import os
from pathlib import Path
import signal

import pytest

from rov_control.core import outputs, stopping


def tree(path: Path) -> dict[str, str]:
    return {str(p.relative_to(path)): p.read_text() for p in path.rglob('*') if p.is_file()}


def test_a_new_out_appears_whole_and_a_failed_one_not_at_all(tmp_path: Path) -> None:
    out = tmp_path / 'out'
    with pytest.raises(OSError):
        with outputs.staged(out) as work:
            (work / 'report.md').write_text('half')
            assert outputs.partial_directories(out) == [work]
            raise OSError('disk full')
    assert list(tmp_path.iterdir()) == []
    with outputs.staged(out) as work:
        (work / 'a').mkdir()
        (work / 'a' / 'b.txt').write_text('b')
        (work / 'report.md').write_text('done')
        assert not out.exists()
    assert tree(out) == {'a/b.txt': 'b', 'report.md': 'done'}
    assert list(tmp_path.iterdir()) == [out]


def test_into_an_existing_out_entry_by_entry(tmp_path: Path) -> None:
    out = tmp_path / 'out'
    out.mkdir()
    for name, text in {'report.md': 'old', 'old.txt': 'old', 'notes.txt': 'mine'}.items():
        (out / name).write_text(text)
    (out / 'figures').mkdir()
    (out / 'figures' / 'gone.png').write_text('old')
    with pytest.raises(KeyboardInterrupt):
        with outputs.staged(out, owned=['old.txt', 'figures'], last=['report.md']) as work:
            (work / 'report.md').write_text('new')
            raise KeyboardInterrupt
    assert tree(out)['report.md'] == 'old' and len(tree(out)) == 4
    with outputs.staged(out, owned=['old.txt', 'figures'], last=['report.md']) as work:
        (work / 'figures').mkdir()
        (work / 'figures' / 'new.png').write_text('new')
        (work / 'report.md').write_text('new')
    assert tree(out) == {'report.md': 'new', 'notes.txt': 'mine', 'figures/new.png': 'new'}
    assert list(tmp_path.iterdir()) == [out]


def test_whole_replaces_the_old_out_at_the_end(tmp_path: Path) -> None:
    out = tmp_path / 'bag'
    out.mkdir()
    (out / 'bag_0.mcap').write_text('old')
    with outputs.staged(out, whole=True) as work:
        assert work.name == 'bag' and not work.exists()
        work.mkdir()
        (work / 'bag_0.mcap').write_text('new')
        assert tree(out) == {'bag_0.mcap': 'old'}
    assert tree(out) == {'bag_0.mcap': 'new'}
    assert list(tmp_path.iterdir()) == [out]


def test_a_signal_during_the_move_takes_effect_once_out_is_complete(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / 'out'
    out.mkdir()
    (out / 'report.md').write_text('old')
    real_replace = os.replace

    def replace_and_signal(source: object, target: object) -> None:
        real_replace(source, target)             # type: ignore[arg-type]
        os.kill(os.getpid(), signal.SIGTERM)

    with stopping.handling():
        with pytest.raises(KeyboardInterrupt):
            with outputs.staged(out, last=['report.md']) as work:
                (work / 'table.csv').write_text('new')
                (work / 'report.md').write_text('new')
                monkeypatch.setattr(outputs.os, 'replace', replace_and_signal)
        assert stopping.exit_status() == 143
    assert tree(out) == {'report.md': 'new', 'table.csv': 'new'}
    assert list(tmp_path.iterdir()) == [out]

"""``make lint`` as a test, so that CI (``make test``) keeps the style and the types: flake8
(ament style, setup.cfg, single quotes checked by flake8-quotes) and mypy (whole package,
strict for every layer below rov_control.ros)."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str, tmp: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600, env={'PATH': '/usr/bin:/bin',
                                                       'MYPY_CACHE_DIR': str(tmp / 'mypy')})


def test_flake8(tmp_path: Path) -> None:
    out = run('flake8', 'rov_control', 'rov_sim', 'test', 'bench', 'launch', 'setup.py',
              tmp=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr


def test_flake8_finds_double_quotes(tmp_path: Path) -> None:
    """The quote rule is in force: a file with a double-quoted string fails, naming it."""
    bad = tmp_path / 'bad.py'
    bad.write_text('NAME = "rov"\n', encoding='utf-8')
    out = run('flake8', '--config', str(ROOT / 'setup.cfg'), str(bad), tmp=tmp_path)
    assert out.returncode == 1, out.stdout + out.stderr
    assert 'Q000' in out.stdout, out.stdout


def test_mypy(tmp_path: Path) -> None:
    out = run('mypy', tmp=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert 'Success' in out.stdout

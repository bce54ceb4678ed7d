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


MAX_CORE_PARAMETERS = 8
"""Issue 25: the core's functions take their arrays in named groups, not one by one."""


def wide_functions(source: str, limit: int = MAX_CORE_PARAMETERS) -> list[str]:
    """The functions of ``source`` with more than ``limit`` parameters."""
    import ast
    return [node.name for node in ast.walk(ast.parse(source))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and len(node.args.posonlyargs + node.args.args + node.args.kwonlyargs) > limit]


def test_no_function_of_the_core_takes_more_than_eight_parameters() -> None:
    wide = {str(path.relative_to(ROOT)): names
            for path in sorted((ROOT / 'rov_control' / 'core').glob('*.py'))
            if (names := wide_functions(path.read_text(encoding='utf-8')))}
    assert not wide, wide
    assert wide_functions('def f(a, b, c, d, e, f, g, h, i):\n    pass\n') == ['f']

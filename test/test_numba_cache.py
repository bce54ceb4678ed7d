"""The numba cache of an install the user cannot write (a colcon install owned by root).

The package sources are copied into a temp "prefix" made read-only. We run as root, and root
ignores file modes (CAP_DAC_OVERRIDE), so a chmod alone proves nothing: each child runs under
``setpriv --bounding-set=-all --inh-caps=-all --ambient-caps=-all``, i.e. as uid 0 without any
capability, for which the modes hold as for any user (the child checks that it cannot write the
prefix). As a non-root user the chmod is enough and no setpriv is needed. (``nobody`` cannot run
this interpreter: it lives under /root.) Each child imports :mod:`rov_sim.dynamics`, calls
``advance_batch`` once and reports numba's cache hits and misses and where the cache is.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import shutil
import stat
import subprocess
import sys
import tempfile

import pytest

from rov_sim import jit

ROOT = Path(__file__).resolve().parents[1]
CHILD = """
import json, os, sys
import numpy as np
prefix = sys.argv[1]
try:
    open(os.path.join(prefix, 'rov_sim', 'probe'), 'w').close()
    writable = True
except OSError:
    writable = False
out = {'prefix_writable': writable}
try:
    from rov_sim.dynamics import advance_batch
    import rov_sim.dynamics
    assert rov_sim.dynamics.__file__.startswith(prefix), rov_sim.dynamics.__file__
    x, one = np.zeros((1, 4)), np.ones((1, 4))
    advance_batch(x, x, x, one, one, one, one, 0.01, 1)
    out['hits'] = sum(advance_batch.stats.cache_hits.values())
    out['misses'] = sum(advance_batch.stats.cache_misses.values())
    cache = getattr(advance_batch, '_cache', None)
    out['cache'] = getattr(cache, '_cache_path', None)
    import plain_numba                       # numba alone, without rov_sim.jit
    out['plain'] = 'decorated'
except RuntimeError as error:
    out['error'] = str(error)
print(json.dumps(out))
"""
PLAIN = """import numba


@numba.njit(cache=True)
def plus_one(x):
    return x + 1
"""


def without_privileges() -> list[str]:
    """The argv prefix that makes a child obey file modes (empty unless we are root)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which('setpriv')
    prefix = [setpriv or 'setpriv', '--bounding-set=-all', '--inh-caps=-all',
              '--ambient-caps=-all']
    if setpriv is None or subprocess.run(prefix + ['true']).returncode != 0:
        pytest.skip('root, and setpriv cannot drop the capabilities: no unwritable prefix')
    return prefix


@pytest.fixture(scope='module')
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """rov_sim and rov_control copied, without __pycache__, read-only."""
    site = tmp_path_factory.mktemp('prefix') / 'site-packages'
    ignore = shutil.ignore_patterns('__pycache__')
    for package in ('rov_sim', 'rov_control'):
        shutil.copytree(ROOT / package, site / package, ignore=ignore)
    (site / 'plain_numba.py').write_text(PLAIN)
    for path in [site, *site.rglob('*')]:
        path.chmod(path.stat().st_mode & ~0o222)
    yield site
    for path in [site, *site.rglob('*')]:
        path.chmod(path.stat().st_mode | stat.S_IWUSR)


def run(prefix: Path, tmp: Path, **env: str) -> dict:
    environ = {k: v for k, v in os.environ.items()
               if k not in ('NUMBA_CACHE_DIR', 'XDG_CACHE_HOME', 'ROV_CONTROL_NO_JIT')}
    environ.update(PYTHONPATH=str(prefix), TMPDIR=str(tmp / 'tmp'), **env)
    (tmp / 'tmp').mkdir(exist_ok=True)
    result = subprocess.run(without_privileges() + [sys.executable, '-c', CHILD, str(prefix)],
                            cwd=tmp, env=environ, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    out = json.loads(result.stdout.splitlines()[-1])
    assert out['prefix_writable'] is False, 'the prefix is writable: the test proves nothing'
    out['stderr'] = result.stderr
    return out


def read_only_dir(path: Path) -> Path:
    path.mkdir()
    path.chmod(0o555)
    return path


def index_files(path: Path) -> list[Path]:
    return sorted(path.rglob('dynamics.advance_batch-*.nbi'))


def test_cached_in_the_user_cache_when_the_prefix_is_read_only(prefix, tmp_path):
    """numba's own fallback: ~/.cache/numba (HOME writable); the second run loads it."""
    home = tmp_path / 'home'
    home.mkdir()
    first, second = run(prefix, tmp_path, HOME=str(home)), run(prefix, tmp_path, HOME=str(home))
    assert first['misses'] >= 1 and first['hits'] == 0, first        # compiled
    assert second['hits'] >= 1 and second['misses'] == 0, second     # loaded from the cache
    assert index_files(home / '.cache' / 'numba') and not index_files(prefix)
    assert first['cache'] == second['cache'] and first['cache'].startswith(str(home))


def test_private_fallback_without_a_writable_home(prefix, tmp_path):
    """No writable home: numba alone cannot even decorate a cached function (the check can
    fail); rov_sim.jit caches in $TMPDIR/rov_control-numba-<uid> and the second run loads it."""
    home = read_only_dir(tmp_path / 'home')
    first, second = run(prefix, tmp_path, HOME=str(home)), run(prefix, tmp_path, HOME=str(home))
    for out in (first, second):
        assert 'no locator available' in out.get('error', ''), out   # plain numba.njit fails
    fallback = tmp_path / 'tmp' / f'rov_control-numba-{os.getuid()}'
    assert first.get('misses', 0) >= 1 and first.get('hits') == 0, first
    assert second.get('hits', 0) >= 1 and second.get('misses') == 0, second
    assert first['cache'].startswith(str(fallback)) and index_files(fallback)
    assert stat.S_IMODE(fallback.stat().st_mode) == 0o700


def test_an_explicit_numba_cache_dir_is_used(prefix, tmp_path):
    home = read_only_dir(tmp_path / 'home')
    explicit = tmp_path / 'explicit'
    env = {'HOME': str(home), 'NUMBA_CACHE_DIR': str(explicit)}
    first, second = run(prefix, tmp_path, **env), run(prefix, tmp_path, **env)
    assert first['misses'] >= 1 and second['hits'] >= 1 and second['misses'] == 0, second
    assert index_files(explicit) and not (tmp_path / 'tmp' / f'rov_control-numba-'
                                          f'{os.getuid()}').exists()


def test_no_fallback_into_a_directory_others_can_write(monkeypatch, tmp_path):
    """The fallback holds pickles that numba loads: a pre-made directory that others can write
    (or that is a symlink) is refused; the private one is accepted."""
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    path = tmp_path / f'rov_control-numba-{os.getuid()}'
    path.mkdir(mode=0o700)
    path.chmod(0o777)
    assert jit.fallback_dir() is None
    path.rmdir()
    (tmp_path / 'elsewhere').mkdir(mode=0o700)
    path.symlink_to(tmp_path / 'elsewhere')
    assert jit.fallback_dir() is None
    path.unlink()
    assert jit.fallback_dir() == str(path) and stat.S_IMODE(path.stat().st_mode) == 0o700


STALE_KERNEL = """{decorator_import}

from stale_pkg.{types} import Pair


@{decorator}
def total(p):
    return p.a.sum() + p.b.sum()
"""
PAIR = """from typing import NamedTuple

import numpy as np


class Pair(NamedTuple):
    a: np.ndarray
    b: np.ndarray
"""
CALL = """import json, numpy as np
from stale_pkg.kernel import Pair, total
print(json.dumps(float(total(Pair(np.ones(2), np.ones(3))))))
"""


def stale_run(tmp_path: Path, decorator: str, types: str) -> subprocess.CompletedProcess:
    """``total`` of a package whose argument type lives in module ``types``, run in a fresh
    process with the package's own ``__pycache__`` as numba's cache."""
    package = tmp_path / 'stale_pkg'
    package.mkdir(exist_ok=True)
    (package / '__init__.py').write_text('')
    for name in ('types_a', 'types_b'):
        (package / f'{name}.py').write_text(PAIR if name == types else '')
    line, name = (('from rov_sim.jit import jit', 'jit') if decorator == 'jit'
                  else ('from numba import njit', 'njit(cache=True)'))
    (package / 'kernel.py').write_text(STALE_KERNEL.format(decorator_import=line,
                                                           decorator=name, types=types))
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['PYTHONPATH'] = os.pathsep.join([str(tmp_path), str(ROOT)])
    return subprocess.run([sys.executable, '-c', CALL], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)


@pytest.mark.parametrize('decorator', ['jit', 'plain'])
def test_a_cache_index_naming_a_moved_type_is_a_cold_cache(tmp_path, decorator):
    """numba unpickles a cache index before it checks the source's stamp: after an update that
    moved an argument's type, plain numba fails on the old ``__pycache__`` (the check can
    fail); :func:`rov_sim.jit.jit` compiles anew and writes the index again."""
    first = stale_run(tmp_path, decorator, 'types_a')
    assert first.returncode == 0 and json.loads(first.stdout) == 5.0, first.stderr
    assert list((tmp_path / 'stale_pkg' / '__pycache__').glob('kernel.total-*.nbi'))
    moved = stale_run(tmp_path, decorator, 'types_b')          # Pair moved to another module
    if decorator == 'plain':
        assert moved.returncode != 0 and "Can't get attribute 'Pair'" in moved.stderr
        return
    assert moved.returncode == 0 and json.loads(moved.stdout) == 5.0, moved.stderr
    again = stale_run(tmp_path, decorator, 'types_b')          # the new index is read back
    assert again.returncode == 0 and json.loads(again.stdout) == 5.0, again.stderr


CALLER = """{decorator_import}

from callee_pkg.helper import value


@{decorator}
def caller(x):
    return x + value()
"""
HELPER = """{decorator_import}


@{decorator}
def value():
    return {value}
"""
CALL_CALLER = """import json
from callee_pkg.kernel import caller
print(json.dumps(caller(1.0)))
"""


def callee_run(tmp_path: Path, decorator: str, value: float) -> float:
    """``caller(1)`` = 1 + ``value()``, where ``value`` lives in another module of the package
    and returns ``value``; a fresh process, the package's own ``__pycache__`` as the cache."""
    package = tmp_path / 'callee_pkg'
    package.mkdir(exist_ok=True)
    (package / '__init__.py').write_text('')
    line, name = (('from rov_sim.jit import jit', 'jit') if decorator == 'jit'
                  else ('from numba import njit', 'njit(cache=True)'))
    (package / 'kernel.py').write_text(CALLER.format(decorator_import=line, decorator=name))
    helper = package / 'helper.py'
    text = HELPER.format(decorator_import=line, decorator=name, value=repr(value))
    if helper.exists():           # an edit: same size, a later mtime
        stamp = helper.stat().st_mtime_ns
        helper.write_text(text)
        os.utime(helper, ns=(stamp + 10 ** 9, stamp + 10 ** 9))
    else:
        helper.write_text(text)
    env = {k: v for k, v in os.environ.items() if k != 'NUMBA_CACHE_DIR'}
    env['PYTHONPATH'] = os.pathsep.join([str(tmp_path), str(ROOT)])
    done = subprocess.run([sys.executable, '-c', CALL_CALLER], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 0, done.stderr
    return float(json.loads(done.stdout))


@pytest.mark.parametrize('decorator', ['jit', 'plain'])
def test_an_edited_callee_in_another_module_makes_the_caller_s_cache_stale(tmp_path, decorator):
    """numba stamps a function's cache with its own file only, yet the cached code holds the
    functions it calls: plain numba keeps running the old callee after it is edited (the check
    can fail); with :func:`rov_sim.jit.jit` the edit makes a cold cache."""
    assert callee_run(tmp_path, decorator, 2.0) == 3.0
    assert list((tmp_path / 'callee_pkg' / '__pycache__').glob('kernel.caller-*.nbi'))
    edited = callee_run(tmp_path, decorator, 5.0)
    assert edited == (3.0 if decorator == 'plain' else 6.0)
    assert callee_run(tmp_path, decorator, 5.0) == edited      # and is cached again

"""The newcomer's first run: ``make demo`` in a fresh clone, every numba cache empty.

This is the path that failed on a machine that had just booted while every other test passed
(the nodes compiled their kernels for longer than a fixed start-up wait allowed). Here it runs
the same command and the same process graph as ``make demo`` (seven laws, four DOFs, the
default number of fleet hosts), at a short duration: a ``git clone`` of this checkout's commit,
whose sources (and so whose ``__pycache__``) are new, run with an empty ``NUMBA_CACHE_DIR``. The
clone reuses this test run's virtual environment (``VENV``; the clone's own sources come first
on ``PYTHONPATH``), so the only thing that is warm is pip's work.

It must pass on the first try: exit 0, every law's bag complete and equal to the offline run,
the claims judged, and the empty cache filled by the run (so it did start cold).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

REPO = Path(__file__).resolve().parents[1]
DURATION = 10.0                 # [s] simulated per law (make demo: 600)
TIMEOUT = 900.0                 # [s] wall: a cold compile on a loaded 2-core machine and more


def fresh_clone(tmp_path: Path) -> Path:
    if shutil.which('git') is None or not (REPO / '.git').exists():
        pytest.skip('not a git checkout: nothing to clone')
    clone = tmp_path / 'clone'
    subprocess.run(['git', 'clone', '-q', str(REPO), str(clone)], check=True)
    return clone


def test_make_demo_passes_the_first_time_from_a_fresh_clone_with_cold_caches(
        tmp_path: Path) -> None:
    clone = fresh_clone(tmp_path)
    cache = tmp_path / 'numba_cache'
    cache.mkdir()
    stamp = tmp_path / 'installed'      # newer than the clone's files: make keeps this venv
    stamp.touch()
    out = tmp_path / 'study'
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(clone))
    env.pop('ROS_DOMAIN_ID', None)
    done = subprocess.run(
        ['make', '-C', str(clone), 'demo', f'VENV={Path(sys.prefix)}', f'STAMP={stamp}',
         f'STUDY={out}', f'DEMO_ARGS=--duration {DURATION:g}'],
        env=env, capture_output=True, text=True, timeout=TIMEOUT, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stdout + done.stderr
    results = json.loads((out / 'results.json').read_text())
    assert results['source'] == 'ros'
    assert len(results['ros_runs']) == 7
    assert results['ros_vs_offline']['max_difference'] < 1e-9
    assert 'claims PASS' in done.stderr
    compiled = list(cache.rglob('*.nbi'))
    assert compiled, 'the run used no numba cache: it did not start cold'

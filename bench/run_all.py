"""``make bench``: run every benchmark in turn and merge their JSON reports.

Each ``bench/bench_*.py`` is a script with ``--json PATH`` (and ``--quick``); this runner starts
them one after the other (never in parallel: they measure time on a 2-core machine), prints their
tables, and writes the merged results to ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import subprocess
import sys
import tempfile

HERE = Path(__file__).resolve().parent
ORDER = ('bench_simulator', 'bench_bag', 'bench_evaluate', 'bench_nodes', 'bench_recorder',
         'bench_robustness')


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--json', type=Path, default=HERE / 'results.json')
    parser.add_argument('--quick', action='store_true', help='small sizes (smoke run)')
    parser.add_argument('--only', nargs='*', default=None, help='benchmark names to run')
    args = parser.parse_args(argv)
    names = [n for n in ORDER if (HERE / f'{n}.py').exists()]
    if args.only:
        names = [n for n in names if n in args.only or n.removeprefix('bench_') in args.only]
    merged: dict[str, object] = {}
    failed = []
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(HERE.parent)] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep)
                              if p])}
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            print(f'\n=== {name} ===', flush=True)
            out = Path(tmp) / f'{name}.json'
            command = [sys.executable, str(HERE / f'{name}.py'), '--json', str(out)]
            if args.quick:
                command.append('--quick')
            code = subprocess.run(command, env=env, cwd=HERE.parent).returncode
            if code != 0:
                failed.append(name)
            if out.exists():
                merged[name] = json.loads(out.read_text())
    args.json.write_text(json.dumps(merged, indent=2, default=str))
    print(f'\nwrote {args.json}' + (f'; failed: {failed}' if failed else ''))
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())

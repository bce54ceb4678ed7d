"""``rov``: everything offline (simulate, evaluate, identify, study, robustness, bag tools) and
bring-up of the ROS graph (``rov run``).

Each subcommand lives in ``rov_control/cli/<name>.py`` and provides ``register(subparsers)``,
which adds its parser and sets ``func`` (``args -> int`` exit status). Errors a user can fix are
raised as :class:`CliError` (or ``ValueError`` subclasses from parsing) and end with status 2 and
a one-line message, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Sequence

from rov_control.cli.errors import CliError

SUBCOMMANDS = ('simulate', 'run', 'bag', 'replay', 'evaluate', 'identify', 'study', 'robustness')
__all__ = ['CliError', 'main']


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='rov', description='Model-based trajectory tracking of underwater vehicles '
        '(JHU ROV): offline tools and ROS bring-up.')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    for name in SUBCOMMANDS:
        try:
            module = importlib.import_module(f'rov_control.cli.{name}')
        except ModuleNotFoundError as error:
            if error.name == f'rov_control.cli.{name}':
                continue
            raise
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print('rov: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:          # `rov bag info BAG | head`: the reader has gone, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (CliError, ValueError, OSError) as error:
        message = ' '.join(str(error).split()) or type(error).__name__
        print(f'rov {args.command}: error: {message}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    # Run the package's module, not this __main__ copy: the subcommands raise
    # rov_control.cli.main.CliError, which a second copy of the class would not catch.
    from rov_control.cli.main import main as package_main
    sys.exit(package_main())

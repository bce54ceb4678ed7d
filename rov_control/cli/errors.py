"""The user-error type of the ``rov`` command line (its own module, so ``python -m`` and the
console script share one class)."""

from __future__ import annotations


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""

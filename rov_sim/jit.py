"""Optional just-in-time compilation of the numerical core.

The core is written once, in plain numpy/Python arithmetic. When numba is installed the batch
kernels are compiled to machine code (about as fast as a C loop); without numba the very same
functions run as ordinary Python, slower but with identical results. ``ROV_CONTROL_NO_JIT=1``
forces the pure-Python path (used by tests that check both paths agree).
"""

from __future__ import annotations

import os
from typing import Any, Callable, TypeVar

F = TypeVar('F', bound=Callable[..., Any])

_DISABLED = os.environ.get('ROV_CONTROL_NO_JIT', '') not in ('', '0')

try:
    if _DISABLED:
        raise ImportError('disabled by ROV_CONTROL_NO_JIT')
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only without numba
    _numba = None

JIT_AVAILABLE = _numba is not None


def jit(function: F) -> F:
    """Compile ``function`` in nopython mode (cached on disk) when numba is available."""
    if _numba is None:
        return function
    return _numba.njit(cache=True, fastmath=False, nogil=True)(function)


def jit_parallel(function: F) -> F:
    """Like :func:`jit`, with ``prange`` loops spread over the machine's cores."""
    if _numba is None:
        return function
    return _numba.njit(cache=True, fastmath=False, nogil=True, parallel=True)(function)


def prange(*args: int) -> range:
    """``numba.prange`` inside compiled code, ``range`` otherwise."""
    return range(*args)


if _numba is not None:
    prange = _numba.prange  # type: ignore[assignment]  # noqa: F811

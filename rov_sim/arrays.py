"""Type aliases of the numerical core's arrays (for annotations only; numba ignores them)."""

from __future__ import annotations

from typing import Union

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
"""An array of float64 (states, parameters, gains)."""
IntArray = NDArray[np.int64]
"""An array of int64 (law codes)."""
BoolArray = NDArray[np.bool_]
"""An array of booleans (masks)."""
Real = Union[float, FloatArray]
"""A float or an array of them: the arguments of the elementwise (broadcasting) functions."""

__all__ = ['BoolArray', 'FloatArray', 'IntArray', 'Real']

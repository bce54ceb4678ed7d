"""Checks of a reference trajectory used by several test files: derivative consistency and
continuity of [x_d, v_d, vd'] (anything with ``sample(t) -> (len(t), D, 3)``)."""

from __future__ import annotations

from typing import Any

import numpy as np

ORDERS = ('x_d', 'v_d', "vd'")


def derivative_errors(reference: Any, t: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """(D, 2): max over t of |v_d - dx_d/dt| and |vd' - dv_d/dt|, central differences of step
    h [s] (error ~ h^2 / 6 times the third derivative, plus rounding ~ 1e-16 |x| / h)."""
    t = np.asarray(t, dtype=float)
    at, ahead, behind = reference.sample(t), reference.sample(t + h), reference.sample(t - h)
    numeric = (ahead - behind) / (2.0 * h)
    return np.abs(at[:, :, 1:] - numeric[:, :, :2]).max(axis=0)


def jumps(reference: Any, t: np.ndarray, h: float = 1e-7) -> np.ndarray:
    """(D, 3): max over t of |f(t + h) - f(t - h)| for f = x_d, v_d, vd' per DOF. A continuous
    f with a bounded derivative f' gives at most 2 h max|f'|; a jump of size J gives ~J."""
    t = np.asarray(t, dtype=float)
    return np.abs(reference.sample(t + h) - reference.sample(t - h)).max(axis=0)


def assert_continuous(reference: Any, t: np.ndarray, tol: float = 1e-6, h: float = 1e-7
                      ) -> None:
    """x_d, v_d and vd' of every DOF are continuous at the times t [s] (jumps <= tol)."""
    found = jumps(reference, t, h)
    bad = np.argwhere(found > tol)
    assert not len(bad), '; '.join(f'DOF {j} {ORDERS[o]} jumps by {found[j, o]:.3g}'
                                   for j, o in bad)


def between(times: np.ndarray) -> np.ndarray:
    """The midpoints of consecutive knot times."""
    return 0.5 * (times[1:] + times[:-1])

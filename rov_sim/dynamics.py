"""Decoupled single-DOF plant (3)-(4) and its fixed-step RK4 integration with tau held.

    tau_i = m_i v_i' + d_Q_i v_i |v_i| + d_L_i v_i + b_i                  (3)
    v_i'  = (tau_i - d_Q_i v_i |v_i| - d_L_i v_i - b_i) / m_i            (4)
    x_i'  = v_i

Units: x [m | rad], v [m/s | rad/s], tau [N | N m], parameters as in :mod:`rov_sim.params`.
The functions here work on scalars and on numpy arrays of any shape (batch, DOF); the ``*_batch``
kernels loop explicitly so that they compile with numba (see :mod:`rov_sim.jit`).
"""

from __future__ import annotations

from typing import overload

import numpy as np

from rov_sim.arrays import FloatArray, Real
from rov_sim.jit import jit, jit_inline


@overload
def acceleration(v: float, tau: float, m: float, d_q: float, d_l: float, b: float) -> float:
    ...


@overload
def acceleration(v: FloatArray, tau: Real, m: Real, d_q: Real, d_l: Real,
                 b: Real) -> FloatArray:
    ...


@jit_inline
def acceleration(v: Real, tau: Real, m: Real, d_q: Real, d_l: Real, b: Real) -> Real:
    """v' of (4) [m/s^2 | rad/s^2] for velocity v, thrust tau and parameters m, d_Q, d_L, b."""
    return (tau - d_q * v * np.abs(v) - d_l * v - b) / m


@jit_inline
def rk4_step(x: float, v: float, tau: float, m: float, d_q: float, d_l: float, b: float,
             h: float) -> tuple[float, float]:
    """One classical RK4 step of length h [s] of (x' = v, v' = (4)) with tau held constant."""
    k1 = acceleration(v, tau, m, d_q, d_l, b)
    v2 = v + 0.5 * h * k1
    k2 = acceleration(v2, tau, m, d_q, d_l, b)
    v3 = v + 0.5 * h * k2
    k3 = acceleration(v3, tau, m, d_q, d_l, b)
    v4 = v + h * k3
    k4 = acceleration(v4, tau, m, d_q, d_l, b)
    x_next = x + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
    v_next = v + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x_next, v_next


@jit
def hold_and_integrate(x: float, v: float, tau: float, m: float, d_q: float, d_l: float,
                       b: float, period: float, substeps: int) -> tuple[float, float]:
    """Advance one sample period [s] with tau held (zero-order hold): ``substeps`` RK4 steps.

    Scalar version, used inside the compiled batch kernels.
    """
    h = period / substeps
    for _ in range(substeps):
        x, v = rk4_step(x, v, tau, m, d_q, d_l, b, h)
    return x, v


@jit
def advance_batch(x: FloatArray, v: FloatArray, tau: FloatArray, m: FloatArray, d_q: FloatArray,
                  d_l: FloatArray, b: FloatArray, period: float,
                  substeps: int) -> tuple[FloatArray, FloatArray]:
    """:func:`hold_and_integrate` over arrays of shape (B, D); returns new (x, v)."""
    x_next = np.empty_like(x)
    v_next = np.empty_like(v)
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            x_next[i, j], v_next[i, j] = hold_and_integrate(
                x[i, j], v[i, j], tau[i, j], m[i, j], d_q[i, j], d_l[i, j], b[i, j],
                period, substeps)
    return x_next, v_next

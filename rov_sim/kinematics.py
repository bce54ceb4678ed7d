"""The vehicle in the world: the kinematics of (1)-(2) around the decoupled dynamics (3)-(4).

In (1)-(2) the pose x_w lives in world coordinates and the velocity v in body coordinates,
v_w = T(x_w) v. For the JHU ROV, passively stable in roll and pitch, the pose is
(x, y, z, psi) in ``odom_ned`` and the velocity (surge u, sway v, heave w, yaw rate r) in
``base_link_fsd``; with R(psi) the rotation about z (down)

    x' = u cos(psi) - v sin(psi)
    y' = u sin(psi) + v cos(psi)                                         (1)-(2), T(x_w)
    z' = w,   psi' = r

and each body velocity obeys (4) on its own, tau_i held over the sample period. Two models:

- ``body`` (:data:`BODY`): the above; the horizontal position rotates with the heading.
- ``decoupled`` (:data:`DECOUPLED`): x_i' = v_i for every DOF, the model of the paper's
  Section 4 simulations (:func:`rov_sim.dynamics.hold_and_integrate`).

The DOFs are located by :func:`body_axes`: the indices of surge, sway and yaw in the plant's
DOF list; (-1, -1, -1) when the rotation does not act (no yaw, or neither surge nor sway), in
which case ``body`` and ``decoupled`` are the same model. Units: m, rad, s, N, N m.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from rov_sim.arrays import FloatArray, IntArray
from rov_sim.dynamics import acceleration
from rov_sim.jit import jit
from rov_sim.thrusters import saturate

BODY = 'body'
DECOUPLED = 'decoupled'
KINEMATICS = (BODY, DECOUPLED)
NO_AXES = (-1, -1, -1)


def body_axes(kinematics: str, dof_names: Sequence[str]) -> tuple[int, int, int]:
    """(i_surge, i_sway, i_yaw) in ``dof_names`` when ``kinematics`` is body and the heading
    rotates a horizontal velocity; else :data:`NO_AXES`.

    Raises ValueError for an unknown model or a DOF set the rotation would need a DOF for that
    is not simulated (yaw with only one of surge and sway).
    """
    if kinematics not in KINEMATICS:
        raise ValueError(f'unknown kinematics {kinematics!r} (expected one of {list(KINEMATICS)})')
    names = list(dof_names)
    if kinematics == DECOUPLED or 'yaw' not in names:
        return NO_AXES
    horizontal = [name in names for name in ('surge', 'sway')]
    if not any(horizontal):
        return NO_AXES
    if not all(horizontal):
        raise ValueError('body kinematics with yaw rotates surge into sway: it needs both '
                         'surge and sway (or kinematics: decoupled)')
    return names.index('surge'), names.index('sway'), names.index('yaw')


@jit
def world_rates(u: float, v: float, c: float, s: float) -> tuple[float, float]:
    """(x', y') [m/s] of body velocities u (surge), v (sway) [m/s] at the heading psi with
    c = cos psi, s = sin psi: T(x_w) v."""
    return u * c - v * s, u * s + v * c


@jit
def turned(c: float, s: float, delta: float) -> tuple[float, float]:
    """(cos, sin) of psi + delta from c = cos psi, s = sin psi. An RK4 stage turns the heading
    by delta = h r / 2 or h r, far below 0.01 rad at the sub-steps used here: then the Taylor
    series of cos delta and sin delta to delta^7 (remainder < 3e-21) replace two library calls
    per stage, which would otherwise cost the body model ~40% of its speed."""
    if abs(delta) < 1e-2:
        d2 = delta * delta
        cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
        sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    else:
        cd, sd = math.cos(delta), math.sin(delta)
    return c * cd - s * sd, s * cd + c * sd


@jit
def _stage(v_s: FloatArray, a_s: FloatArray, u: FloatArray, d: FloatArray, m: FloatArray,
           d_q: FloatArray, d_l: FloatArray, b: FloatArray, lag: FloatArray,
           k_out: FloatArray, l_out: FloatArray) -> None:
    """One RK4 stage of every DOF: v' of (4) with the thrust (tau_a with a lag, else u) plus d,
    and the lag's tau_a' = (u - tau_a) / T_th."""
    for j in range(v_s.shape[0]):
        if lag[j] > 0.0:
            k_out[j] = acceleration(v_s[j], a_s[j] + d[j], m[j], d_q[j], d_l[j], b[j])
            l_out[j] = (u[j] - a_s[j]) / lag[j]
        else:
            k_out[j] = acceleration(v_s[j], u[j] + d[j], m[j], d_q[j], d_l[j], b[j])
            l_out[j] = 0.0


@jit
def advance_body(x: FloatArray, v: FloatArray, tau_a: FloatArray, u: FloatArray, d: FloatArray,
                 m: FloatArray, d_q: FloatArray, d_l: FloatArray, b: FloatArray,
                 lag: FloatArray, limit: FloatArray, axes: IntArray, period: float,
                 substeps: int, work: FloatArray) -> None:
    """One sample period [s] of the body model, in place on the pose x, velocity v (D,) and the
    applied thrust tau_a (D,, used where lag T_th > 0, kept within +-limit).

    u (D,) is the thruster set value and d (D,) a force disturbance, both held; ``axes`` the
    (surge, sway, yaw) indices of :func:`body_axes`; ``work`` scratch of shape (12, D).
    ``substeps`` classical RK4 steps of the joint state (pose, velocity, lag): the velocity
    stages are those of (4) per DOF, the pose stages integrate T(x_w) v at the stage heading.
    """
    n = x.shape[0]
    iu, iv, ir = axes[0], axes[1], axes[2]
    k1, k2, k3, k4 = work[0], work[1], work[2], work[3]
    l1, l2, l3, l4 = work[4], work[5], work[6], work[7]
    v2, v3, v4, a_s = work[8], work[9], work[10], work[11]
    h = period / substeps
    for _ in range(substeps):
        _stage(v, tau_a, u, d, m, d_q, d_l, b, lag, k1, l1)
        for j in range(n):
            v2[j] = v[j] + 0.5 * h * k1[j]
            a_s[j] = tau_a[j] + 0.5 * h * l1[j]
        _stage(v2, a_s, u, d, m, d_q, d_l, b, lag, k2, l2)
        for j in range(n):
            v3[j] = v[j] + 0.5 * h * k2[j]
            a_s[j] = tau_a[j] + 0.5 * h * l2[j]
        _stage(v3, a_s, u, d, m, d_q, d_l, b, lag, k3, l3)
        for j in range(n):
            v4[j] = v[j] + h * k3[j]
            a_s[j] = tau_a[j] + h * l3[j]
        _stage(v4, a_s, u, d, m, d_q, d_l, b, lag, k4, l4)
        xd1 = yd1 = xd2 = yd2 = xd3 = yd3 = xd4 = yd4 = 0.0
        if iu >= 0:
            c, s = math.cos(x[ir]), math.sin(x[ir])
            xd1, yd1 = world_rates(v[iu], v[iv], c, s)
            c2, s2 = turned(c, s, 0.5 * h * v[ir])
            xd2, yd2 = world_rates(v2[iu], v2[iv], c2, s2)
            c3, s3 = turned(c, s, 0.5 * h * v2[ir])
            xd3, yd3 = world_rates(v3[iu], v3[iv], c3, s3)
            c4, s4 = turned(c, s, h * v3[ir])
            xd4, yd4 = world_rates(v4[iu], v4[iv], c4, s4)
        for j in range(n):
            if j == iu:
                x[j] = x[j] + (h / 6.0) * (xd1 + 2.0 * xd2 + 2.0 * xd3 + xd4)
            elif j == iv:
                x[j] = x[j] + (h / 6.0) * (yd1 + 2.0 * yd2 + 2.0 * yd3 + yd4)
            else:
                x[j] = x[j] + (h / 6.0) * (v[j] + 2.0 * v2[j] + 2.0 * v3[j] + v4[j])
            v[j] = v[j] + (h / 6.0) * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            if lag[j] > 0.0:
                tau_a[j] = saturate(
                    tau_a[j] + (h / 6.0) * (l1[j] + 2.0 * l2[j] + 2.0 * l3[j] + l4[j]), limit[j])


def body_work(n_dofs: int) -> np.ndarray:
    """The scratch array :func:`advance_body` needs for ``n_dofs`` DOFs."""
    return np.zeros((12, n_dofs))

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


from rov_sim.arrays import FloatArray, IntArray
from rov_sim.dynamics import acceleration, hold_and_integrate
from rov_sim.jit import jit, jit_inline
from rov_sim.thrusters import hold_and_integrate_lag, saturate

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
def _dof_stage(v_s: float, a_s: float, u: float, d: float, m: float, d_q: float, d_l: float,
               b: float, lag: float) -> tuple[float, float]:
    """One RK4 stage of one DOF: v' of (4) with the thrust (the lag's tau_a when lag T_th > 0,
    else the set value u) plus d, and the lag's tau_a' = (u - tau_a) / T_th."""
    if lag > 0.0:
        return acceleration(v_s, a_s + d, m, d_q, d_l, b), (u - a_s) / lag
    return acceleration(v_s, u + d, m, d_q, d_l, b), 0.0


@jit_inline
def _planar_rk4(x: FloatArray, v: FloatArray, tau_a: FloatArray, u: FloatArray, d: FloatArray,
                m: FloatArray, d_q: FloatArray, d_l: FloatArray, b: FloatArray,
                lag: FloatArray, iu: int, iv: int, ir: int, h: float) -> None:
    """One RK4 step of length h of the coupled DOFs (surge iu, sway iv, yaw ir), in place: the
    velocity stages of (4) per DOF, the pose stages T(x_w) v at the stage heading. Scalars
    throughout (this is the kernel's inner loop in the world)."""
    pu, pv, psi = x[iu], x[iv], x[ir]
    su, sv, sr = v[iu], v[iv], v[ir]
    au, av, ar = tau_a[iu], tau_a[iv], tau_a[ir]
    k1u, l1u = _dof_stage(su, au, u[iu], d[iu], m[iu], d_q[iu], d_l[iu], b[iu], lag[iu])
    k1v, l1v = _dof_stage(sv, av, u[iv], d[iv], m[iv], d_q[iv], d_l[iv], b[iv], lag[iv])
    k1r, l1r = _dof_stage(sr, ar, u[ir], d[ir], m[ir], d_q[ir], d_l[ir], b[ir], lag[ir])
    c1, s1 = math.cos(psi), math.sin(psi)
    xd1, yd1 = world_rates(su, sv, c1, s1)
    u2, v2, r2 = su + 0.5 * h * k1u, sv + 0.5 * h * k1v, sr + 0.5 * h * k1r
    k2u, l2u = _dof_stage(u2, au + 0.5 * h * l1u, u[iu], d[iu], m[iu], d_q[iu], d_l[iu], b[iu],
                          lag[iu])
    k2v, l2v = _dof_stage(v2, av + 0.5 * h * l1v, u[iv], d[iv], m[iv], d_q[iv], d_l[iv], b[iv],
                          lag[iv])
    k2r, l2r = _dof_stage(r2, ar + 0.5 * h * l1r, u[ir], d[ir], m[ir], d_q[ir], d_l[ir], b[ir],
                          lag[ir])
    c2, s2 = turned(c1, s1, 0.5 * h * sr)
    xd2, yd2 = world_rates(u2, v2, c2, s2)
    u3, v3, r3 = su + 0.5 * h * k2u, sv + 0.5 * h * k2v, sr + 0.5 * h * k2r
    k3u, l3u = _dof_stage(u3, au + 0.5 * h * l2u, u[iu], d[iu], m[iu], d_q[iu], d_l[iu], b[iu],
                          lag[iu])
    k3v, l3v = _dof_stage(v3, av + 0.5 * h * l2v, u[iv], d[iv], m[iv], d_q[iv], d_l[iv], b[iv],
                          lag[iv])
    k3r, l3r = _dof_stage(r3, ar + 0.5 * h * l2r, u[ir], d[ir], m[ir], d_q[ir], d_l[ir], b[ir],
                          lag[ir])
    c3, s3 = turned(c1, s1, 0.5 * h * r2)
    xd3, yd3 = world_rates(u3, v3, c3, s3)
    u4, v4, r4 = su + h * k3u, sv + h * k3v, sr + h * k3r
    k4u, l4u = _dof_stage(u4, au + h * l3u, u[iu], d[iu], m[iu], d_q[iu], d_l[iu], b[iu],
                          lag[iu])
    k4v, l4v = _dof_stage(v4, av + h * l3v, u[iv], d[iv], m[iv], d_q[iv], d_l[iv], b[iv],
                          lag[iv])
    k4r, l4r = _dof_stage(r4, ar + h * l3r, u[ir], d[ir], m[ir], d_q[ir], d_l[ir], b[ir],
                          lag[ir])
    c4, s4 = turned(c1, s1, h * r3)
    xd4, yd4 = world_rates(u4, v4, c4, s4)
    sixth = h / 6.0
    x[iu] = pu + sixth * (xd1 + 2.0 * xd2 + 2.0 * xd3 + xd4)
    x[iv] = pv + sixth * (yd1 + 2.0 * yd2 + 2.0 * yd3 + yd4)
    x[ir] = psi + sixth * (sr + 2.0 * r2 + 2.0 * r3 + r4)
    v[iu] = su + sixth * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
    v[iv] = sv + sixth * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
    v[ir] = sr + sixth * (k1r + 2.0 * k2r + 2.0 * k3r + k4r)
    tau_a[iu] = au + sixth * (l1u + 2.0 * l2u + 2.0 * l3u + l4u)
    tau_a[iv] = av + sixth * (l1v + 2.0 * l2v + 2.0 * l3v + l4v)
    tau_a[ir] = ar + sixth * (l1r + 2.0 * l2r + 2.0 * l3r + l4r)


@jit_inline
def advance_body(x: FloatArray, v: FloatArray, tau_a: FloatArray, u: FloatArray, d: FloatArray,
                 m: FloatArray, d_q: FloatArray, d_l: FloatArray, b: FloatArray,
                 lag: FloatArray, limit: FloatArray, axes: IntArray, period: float,
                 substeps: int) -> None:
    """One sample period [s] of the body model, in place on the pose x, velocity v (D,) and the
    applied thrust tau_a (D,, used where lag T_th > 0, kept within +-limit).

    u (D,) is the thruster set value and d (D,) a force disturbance, both held; ``axes`` the
    (surge, sway, yaw) indices of :func:`body_axes`. ``substeps`` classical RK4 steps of the
    joint state: surge, sway and yaw together (:func:`_planar_rk4`), every other DOF on its own
    with the very functions of the decoupled model (so heave, and every DOF without ``axes``,
    is bit for bit the decoupled one).
    """
    iu, iv, ir = axes[0], axes[1], axes[2]
    for j in range(x.shape[0]):
        if j == iu or j == iv or j == ir:
            continue
        if lag[j] > 0.0:
            x[j], v[j], tau_a[j] = hold_and_integrate_lag(x[j], v[j], tau_a[j], u[j], d[j],
                                                          m[j], d_q[j], d_l[j], b[j], lag[j],
                                                          limit[j], period, substeps)
        else:
            x[j], v[j] = hold_and_integrate(x[j], v[j], u[j] + d[j], m[j], d_q[j], d_l[j],
                                            b[j], period, substeps)
    if iu < 0:
        return
    h = period / substeps
    for _ in range(substeps):
        _planar_rk4(x, v, tau_a, u, d, m, d_q, d_l, b, lag, iu, iv, ir, h)
        for j in (iu, iv, ir):
            if lag[j] > 0.0:
                tau_a[j] = saturate(tau_a[j], limit[j])

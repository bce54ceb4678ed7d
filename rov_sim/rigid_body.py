"""The coupled 6-DOF vehicle in water (Fossen 2011), its thrusters, and one RK4 of both.

Kinematics, unit quaternion q = [eta, eps1, eps2, eps3] = [w, x, y, z] (body to world):

    p' = R(q) v                      R(q): eq. 2.72, p in odom_ned
    q' = T(q) omega                  eq. 2.86, T(q) = 1/2 [-eps^T; eta I + S(eps)]

Kinetics, nu = [v; omega] = [u v w p q r] in base_link_fsd, with the ocean current nu_c and the
relative velocity nu_r = nu - nu_c (Fossen 2011, Sec. 10.3: the current irrotational and
constant in odom_ned, so that in body coordinates nu_c' = [-omega x v_c; 0]):

    M_RB nu' + M_A nu_r' + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + g(q) = tau

    M = M_RB + M_A                       rov_sim.vehicle: M_RB of eq. 3.44, M_A diagonal
    C(nu) = [[0, -S(a)], [-S(a), -S(b)]], [a; b] = M nu     eq. 6.43 (Thm 3.2), once with
                                          M_RB (C_RB), once with M_A (C_A), so C = C_RB + C_A
    D(nu) = diag(D_L + D_Q |nu|)         linear plus quadratic, diagonal (Sec. 6.4)
    g(q) = -[f_g + f_b; r_g x f_g + r_b x f_b], f_g = R^T [0, 0, W], f_b = -R^T [0, 0, B]
                                          eq. 4.5, the quaternion form of eq. 4.6

The thrusters: f (n,) is the thrust they produce (plant state), the first-order lag
f' = (sat(f_cmd) - f) / T_th with sat the clip to [f_min, f_max] and a failed thruster's
target 0 (it produces nothing: its f is held at 0), and tau = T f (:func:`thrust`).

State of one vehicle s (13 + n,): p (3) [m], q (4), nu (6) [m/s, rad/s], f (n) [N]
(:data:`P`, :data:`Q`, :data:`NU`, :data:`F`). :func:`rk4_step` holds f_cmd and the current
over the step, integrates pose, velocity and thrust together by classical RK4 and normalises q
after each sub-step. The step is allocation-free but for one work array per call; the
derivative works on scalars (this is the batch kernel's inner loop). Units: SI.
"""

from __future__ import annotations

import math

import numpy as np

from rov_sim.arrays import FloatArray
from rov_sim.jit import jit, jit_inline
from rov_sim.vehicle import RigidBody, ThrusterBank

P, Q, NU, F = 0, 3, 7, 13
"""Offsets of the position, quaternion, velocity and thrust in the state s."""
STATE_SIZE = 13
"""Length of s without the thrusts (s has STATE_SIZE + n entries)."""
Wrench = tuple[float, float, float, float, float, float]
"""tau as six scalars [N | N m]."""
_WORK_ROWS = 7                  # stage state, k1..k4, the lag's targets and rates


@jit_inline
def _rotation(w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """The entries of R(q), row by row (eq. 2.72)."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


@jit_inline
def _quaternion_rate(w: float, x: float, y: float, z: float, p: float, q: float,
                     r: float) -> tuple[float, ...]:
    """T(q) omega (eq. 2.86)."""
    return (-0.5 * (x * p + y * q + z * r), 0.5 * (w * p - z * q + y * r),
            0.5 * (z * p + w * q - x * r), 0.5 * (-y * p + x * q + w * r))


@jit_inline
def _restoring(body: RigidBody, w: float, x: float, y: float, z: float) -> tuple[float, ...]:
    """g(q) (eq. 4.5): with k = R^T e3 (R's last row), f_g + f_b = (W - B) k and the moment
    r_g x W k - r_b x B k."""
    k0, k1, k2 = 2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)
    net = body.weight - body.buoyancy
    mx = body.weight * body.r_g[0] - body.buoyancy * body.r_b[0]
    my = body.weight * body.r_g[1] - body.buoyancy * body.r_b[1]
    mz = body.weight * body.r_g[2] - body.buoyancy * body.r_b[2]
    return (-net * k0, -net * k1, -net * k2, -(my * k2 - mz * k1), -(mz * k0 - mx * k2),
            -(mx * k1 - my * k0))


@jit
def rotation(q: FloatArray) -> FloatArray:
    """R(q) (3, 3) of the unit quaternion q = [w, x, y, z], body to world (eq. 2.72)."""
    return np.array(_rotation(q[0], q[1], q[2], q[3])).reshape(3, 3)


@jit
def quaternion_rate(q: FloatArray, omega: FloatArray) -> FloatArray:
    """q' (4,) = T(q) omega (eq. 2.86) for the body rates omega = [p, q, r] [rad/s]."""
    return np.array(_quaternion_rate(q[0], q[1], q[2], q[3], omega[0], omega[1], omega[2]))


@jit
def coriolis(body: RigidBody, nu: FloatArray) -> FloatArray:
    """C(nu) (6, 6) = C_RB(nu) + C_A(nu) in the form of eq. 6.43 from M = M_RB + M_A:
    [[0, -S(a)], [-S(a), -S(b)]] with [a; b] = M nu. Skew-symmetric: nu^T C(nu) nu = 0."""
    ab = np.zeros(6)
    for i in range(6):
        for j in range(6):
            ab[i] += body.M[i, j] * nu[j]
    out = np.zeros((6, 6))
    for row, col, k in ((0, 3, 0), (3, 0, 0), (3, 3, 3)):
        a0, a1, a2 = ab[k], ab[k + 1], ab[k + 2]
        out[row, col + 1], out[row, col + 2] = a2, -a1          # -S(a)
        out[row + 1, col], out[row + 1, col + 2] = -a2, a0
        out[row + 2, col], out[row + 2, col + 1] = a1, -a0
    return out


@jit
def damping(body: RigidBody, nu: FloatArray) -> FloatArray:
    """D(nu) (6, 6) = diag(D_L + D_Q |nu|) (diagonal, Sec. 6.4), [N s/m | N m s]."""
    out = np.zeros((6, 6))
    for i in range(6):
        out[i, i] = body.linear_damping[i] + body.quadratic_damping[i] * abs(nu[i])
    return out


@jit
def restoring(body: RigidBody, q: FloatArray) -> FloatArray:
    """g(q) (6,) [N | N m]: weight W at r_g and buoyancy B at r_b (eq. 4.5; eq. 4.6 in Euler
    angles: g[0] = (W - B) sin(theta), ...)."""
    return np.array(_restoring(body, q[0], q[1], q[2], q[3]))


@jit
def acceleration(body: RigidBody, q: FloatArray, nu: FloatArray, nu_c: FloatArray,
                 tau: FloatArray) -> FloatArray:
    """nu' (6,) of the kinetics above for the attitude q, velocity nu, current nu_c (6,, body
    coordinates, irrotational and constant in odom_ned: nu_c' = [-omega x v_c; 0]) and the
    wrench tau (6,) [N | N m]."""
    out = np.empty(6)
    _nu_dot(body, q[0], q[1], q[2], q[3], nu[0], nu[1], nu[2], nu[3], nu[4], nu[5],
            nu_c[0], nu_c[1], nu_c[2], nu_c[3], nu_c[4], nu_c[5],
            (tau[0], tau[1], tau[2], tau[3], tau[4], tau[5]), out, 0)
    return out


@jit_inline
def _nu_dot(body: RigidBody, qw: float, qx: float, qy: float, qz: float, u: float, v: float,
            w: float, p: float, r_q: float, r: float, cu: float, cv: float, cw: float,
            cp: float, cq: float, cr: float, tau: Wrench, out: FloatArray, at: int) -> None:
    """nu' into out[at:at + 6] (scalars in, so the RK4 stages need no arrays)."""
    m = body.mass
    rg = body.r_g
    ai = body.inertia
    ma = body.added_mass
    dl = body.linear_damping
    dq = body.quadratic_damping
    # C_RB(nu) nu = [omega x a; v x a + omega x b], [a; b] = M_RB nu (eq. 3.44 blocks)
    gx, gy, gz = rg[0], rg[1], rg[2]
    a0 = m * (u - (gy * r - gz * r_q))
    a1 = m * (v - (gz * p - gx * r))
    a2 = m * (w - (gx * r_q - gy * p))
    b0 = m * (gy * w - gz * v) + ai[0, 0] * p + ai[0, 1] * r_q + ai[0, 2] * r
    b1 = m * (gz * u - gx * w) + ai[1, 0] * p + ai[1, 1] * r_q + ai[1, 2] * r
    b2 = m * (gx * v - gy * u) + ai[2, 0] * p + ai[2, 1] * r_q + ai[2, 2] * r
    c0 = r_q * a2 - r * a1
    c1 = r * a0 - p * a2
    c2 = p * a1 - r_q * a0
    c3 = v * a2 - w * a1 + r_q * b2 - r * b1
    c4 = w * a0 - u * a2 + r * b0 - p * b2
    c5 = u * a1 - v * a0 + p * b1 - r_q * b0
    # the relative velocity, and C_A(nu_r) nu_r with the diagonal M_A
    ur, vr, wr, pr, qr, rr = u - cu, v - cv, w - cw, p - cp, r_q - cq, r - cr
    e0, e1, e2 = ma[0] * ur, ma[1] * vr, ma[2] * wr
    h0, h1, h2 = ma[3] * pr, ma[4] * qr, ma[5] * rr
    c0 += qr * e2 - rr * e1
    c1 += rr * e0 - pr * e2
    c2 += pr * e1 - qr * e0
    c3 += vr * e2 - wr * e1 + qr * h2 - rr * h1
    c4 += wr * e0 - ur * e2 + rr * h0 - pr * h2
    c5 += ur * e1 - vr * e0 + pr * h1 - qr * h0
    # D(nu_r) nu_r
    c0 += (dl[0] + dq[0] * abs(ur)) * ur
    c1 += (dl[1] + dq[1] * abs(vr)) * vr
    c2 += (dl[2] + dq[2] * abs(wr)) * wr
    c3 += (dl[3] + dq[3] * abs(pr)) * pr
    c4 += (dl[4] + dq[4] * abs(qr)) * qr
    c5 += (dl[5] + dq[5] * abs(rr)) * rr
    g0, g1, g2, g3, g4, g5 = _restoring(body, qw, qx, qy, qz)
    # tau - (C + D) nu - g + M_A nu_c', nu_c' = [-omega x v_c; 0]
    f0 = tau[0] - c0 - g0 - ma[0] * (r_q * cw - r * cv)
    f1 = tau[1] - c1 - g1 - ma[1] * (r * cu - p * cw)
    f2 = tau[2] - c2 - g2 - ma[2] * (p * cv - r_q * cu)
    f3 = tau[3] - c3 - g3
    f4 = tau[4] - c4 - g4
    f5 = tau[5] - c5 - g5
    mi = body.M_inv
    for i in range(6):
        out[at + i] = (mi[i, 0] * f0 + mi[i, 1] * f1 + mi[i, 2] * f2 + mi[i, 3] * f3
                       + mi[i, 4] * f4 + mi[i, 5] * f5)


@jit
def thrust(bank: ThrusterBank, f: FloatArray) -> FloatArray:
    """tau (6,) = T f [N | N m] of the thrusts f (n,) [N]; a failed thruster gives nothing."""
    out = np.zeros(6)
    for j in range(f.shape[0]):
        if not bank.failed[j]:
            for i in range(6):
                out[i] += bank.T[i, j] * f[j]
    return out


@jit_inline
def _derivative(body: RigidBody, bank: ThrusterBank, y: FloatArray, target: FloatArray,
                rate: FloatArray, current: FloatArray, dy: FloatArray) -> None:
    """s' of the state y into dy: kinematics, kinetics and the thruster lag f' = (target - f)
    rate, rate = 1 / T_th (0 without lag). Compiled into rk4_step: a call would pass the
    arrays of ``body`` and ``bank`` field by field, which costs more than the arithmetic."""
    qw, qx, qy, qz = y[3], y[4], y[5], y[6]
    u, v, w, p, r_q, r = y[7], y[8], y[9], y[10], y[11], y[12]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _rotation(qw, qx, qy, qz)
    dy[0] = r00 * u + r01 * v + r02 * w
    dy[1] = r10 * u + r11 * v + r12 * w
    dy[2] = r20 * u + r21 * v + r22 * w
    dy[3], dy[4], dy[5], dy[6] = _quaternion_rate(qw, qx, qy, qz, p, r_q, r)
    # the current in body coordinates, R^T v_c
    cn, ce, cd = current[0], current[1], current[2]
    cu = r00 * cn + r10 * ce + r20 * cd
    cv = r01 * cn + r11 * ce + r21 * cd
    cw = r02 * cn + r12 * ce + r22 * cd
    t = bank.T
    t0 = t1 = t2 = t3 = t4 = t5 = 0.0          # tau = T f, in registers
    for j in range(target.shape[0]):
        fj = y[F + j]
        t0 += t[0, j] * fj
        t1 += t[1, j] * fj
        t2 += t[2, j] * fj
        t3 += t[3, j] * fj
        t4 += t[4, j] * fj
        t5 += t[5, j] * fj
        dy[F + j] = (target[j] - fj) * rate[j]
    _nu_dot(body, qw, qx, qy, qz, u, v, w, p, r_q, r, cu, cv, cw, 0.0, 0.0, 0.0,
            (t0, t1, t2, t3, t4, t5), dy, NU)


@jit
def rk4_step(body: RigidBody, bank: ThrusterBank, s: FloatArray, f_cmd: FloatArray,
             current: FloatArray, h: float, substeps: int, out: FloatArray) -> None:
    """Advance the state s (13 + n,) over h [s] in ``substeps`` classical RK4 steps of
    h / substeps with the thrust command f_cmd (n,) [N] and the current (3,) [m/s, odom_ned]
    held; writes out (may be s itself).

    The lag's target is sat(f_cmd) = clip(f_cmd, f_min, f_max), 0 for a failed thruster, whose
    thrust is also set to 0; a thruster without lag (time constant 0) produces its target at
    once. After each sub-step q is normalised and f clipped to its limits (RK4 keeps it there
    for h / T_th < 2.78; the clip makes it exact).
    """
    size = s.shape[0]
    n = size - F
    work = np.empty((_WORK_ROWS, size))
    y, k1, k2, k3, k4 = work[0], work[1], work[2], work[3], work[4]
    target, rate = work[5, :n], work[6, :n]
    for i in range(size):
        out[i] = s[i]
    for j in range(n):
        if bank.failed[j]:
            target[j] = 0.0
            out[F + j] = 0.0
        else:
            target[j] = min(max(f_cmd[j], bank.f_min[j]), bank.f_max[j])
        lag = bank.time_constant[j]
        rate[j] = 1.0 / lag if lag > 0.0 else 0.0
        if rate[j] == 0.0:
            out[F + j] = target[j]
    dt = h / substeps
    half = 0.5 * dt
    sixth = dt / 6.0
    for _ in range(substeps):
        _derivative(body, bank, out, target, rate, current, k1)
        for i in range(size):
            y[i] = out[i] + half * k1[i]
        _derivative(body, bank, y, target, rate, current, k2)
        for i in range(size):
            y[i] = out[i] + half * k2[i]
        _derivative(body, bank, y, target, rate, current, k3)
        for i in range(size):
            y[i] = out[i] + dt * k3[i]
        _derivative(body, bank, y, target, rate, current, k4)
        for i in range(size):
            out[i] += sixth * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        norm = math.sqrt(out[3] * out[3] + out[4] * out[4] + out[5] * out[5] + out[6] * out[6])
        for i in range(Q, Q + 4):
            out[i] /= norm
        for j in range(n):
            out[F + j] = min(max(out[F + j], bank.f_min[j]), bank.f_max[j])

"""The errors the laws see, in body coordinates as (7) forms them, from a world-frame reference.

The reference (x_d, y_d, z_d, psi_d) and its first two derivatives are given in the world frame
(``odom_ned``); the vehicle reports its pose (x, y, z, psi) in the world frame and its velocity
nu = (u, v, w, r) in the body frame (``base_link_fsd``, REP-105 odometry). With the heading
psi of the vehicle, R(psi) the rotation about z and p = (x, y):

    dx_body = R(psi)^T (p_d - p)                     position error, (7)'s dx_body
    dz = z_d - z,  dpsi = wrap(psi_d - psi)          heave and yaw act along world axes
    nu_d = R(psi)^T p_d'                             desired body velocity (u_d, v_d)
    dv = nu_d - nu                                   (9) in body coordinates

and the feed-forward of EL, NL, AEL, ANL and eANL needs the desired body acceleration, the
time derivative of nu_d along the motion of the vehicle. With c = cos psi, s = sin psi,
R^T = [[c, s], [-s, c]] and psi' = r:

    d/dt R(psi)^T = r [[-s, c], [-c, -s]],   so
    nu_d' = R^T p_d'' + r [[-s, c], [-c, -s]] p_d'
          = R^T p_d'' + r (v_d, -u_d)

that is u_d' = c x_d'' + s y_d'' + r v_d and v_d' = -s x_d'' + c y_d'' - r u_d: the rotation
adds r (v_d, -u_d) whenever the vehicle turns. (test/core/test_tracking_errors.py checks it
against a numerical derivative of R(psi(t))^T p_d'(t).) The laws then run per DOF on
(dx, dv, v, v_d, v_d') exactly as in Section 3.

Without the rotation (``axes`` = (-1, -1, -1): decoupled kinematics, or DOFs the heading does
not rotate) the errors are those of (9) per DOF, operation for operation.
"""

from __future__ import annotations

import math

import numpy as np

from rov_control.core.laws import position_error
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.jit import jit


@jit
def tracking_errors(x: FloatArray, v: FloatArray, x_d: FloatArray, v_d: FloatArray,
                    vd_dot: FloatArray, is_angle: BoolArray, axes: IntArray, dx: FloatArray,
                    v_db: FloatArray, a_db: FloatArray) -> None:
    """Fill dx [m | rad], the desired body velocity v_db [m/s | rad/s] and acceleration a_db
    [m/s^2 | rad/s^2] (D,) from the pose x, body velocity v and the world reference
    x_d, v_d, vd_dot (D,); ``axes`` = (surge, sway, yaw) indices (:func:`rov_sim.kinematics.
    body_axes`)."""
    for j in range(x.shape[0]):
        dx[j] = position_error(x_d[j], x[j], is_angle[j])
        v_db[j] = v_d[j]
        a_db[j] = vd_dot[j]
    iu, iv, ir = axes[0], axes[1], axes[2]
    if iu < 0:
        return
    c, s = math.cos(x[ir]), math.sin(x[ir])
    r = v[ir]
    e_x, e_y = x_d[iu] - x[iu], x_d[iv] - x[iv]
    dx[iu] = c * e_x + s * e_y
    dx[iv] = -s * e_x + c * e_y
    surge_d = c * v_d[iu] + s * v_d[iv]
    sway_d = -s * v_d[iu] + c * v_d[iv]
    v_db[iu] = surge_d
    v_db[iv] = sway_d
    a_db[iu] = c * vd_dot[iu] + s * vd_dot[iv] + r * sway_d
    a_db[iv] = -s * vd_dot[iu] + c * vd_dot[iv] - r * surge_d


@jit
def tracking_errors_batch(x: FloatArray, v: FloatArray, ref: FloatArray, is_angle: BoolArray,
                          axes: IntArray) -> tuple[FloatArray, FloatArray]:
    """(dx, dv) (N, D) of :func:`tracking_errors` at N samples: pose x, body velocity v (N, D)
    and the world reference ``ref`` (N, D, 3) [x_d, v_d, vd']."""
    n, d = x.shape
    dx = np.empty((n, d))
    dv = np.empty((n, d))
    v_db = np.empty(d)
    a_db = np.empty(d)
    for k in range(n):
        tracking_errors(x[k], v[k], ref[k, :, 0], ref[k, :, 1], ref[k, :, 2], is_angle, axes,
                        dx[k], v_db, a_db)
        for j in range(d):
            dv[k, j] = v_db[j] - v[k, j]
    return dx, dv

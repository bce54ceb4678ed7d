"""DOF arrays <-> the vectors of ROS messages (docs/design.md): pure numpy, no rclpy.

DOF order [surge, sway, heave, yaw]. Linear DOFs map to x, y, z of ``position``, ``linear``,
``force``; yaw maps to the rotation about z: a quaternion in poses, ``angular.z`` in twists and
``torque.z`` in wrenches. A DOF subset leaves the other components zero.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from rov_sim.params import DOF_NAMES

LINEAR_AXES = {'surge': 0, 'sway': 1, 'heave': 2}
YAW = 'yaw'
YAW_SLOT = DOF_NAMES.index(YAW)
"""Slot (index into DOF_NAMES) of yaw."""


def split_dofs(values: np.ndarray, dof_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """(..., D) per-DOF values -> ((..., 3) linear x/y/z, (...,) rotation about z)."""
    values = np.asarray(values, dtype=float)
    linear = np.zeros(values.shape[:-1] + (3,))
    angular_z = np.zeros(values.shape[:-1])
    for j, name in enumerate(dof_names):
        if name == YAW:
            angular_z = values[..., j].copy()
        else:
            linear[..., LINEAR_AXES[name]] = values[..., j]
    return linear, angular_z


def join_dofs(linear: np.ndarray, angular_z: np.ndarray, dof_names: Sequence[str]) -> np.ndarray:
    """Inverse of :func:`split_dofs`: pick the configured DOFs out of message vectors."""
    linear = np.asarray(linear, dtype=float)
    out = np.empty(linear.shape[:-1] + (len(dof_names),))
    for j, name in enumerate(dof_names):
        out[..., j] = angular_z if name == YAW else linear[..., LINEAR_AXES[name]]
    return out


# The yaw <-> quaternion formulas exist twice, once for arrays (numpy) and once for one float
# (math, for the per-message hot paths): the same expressions, evaluated by different libraries.

def yaw_to_quaternion(yaw: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` [rad] about z (down, NED)."""
    half = 0.5 * np.asarray(yaw, dtype=float)
    zeros = np.zeros_like(half)
    return np.stack([zeros, zeros, np.sin(half), np.cos(half)], axis=-1)


def quaternion_to_yaw(q_xyzw: np.ndarray) -> np.ndarray:
    """Heading [rad] in (-pi, pi] of quaternions (x, y, z, w) (ZYX yaw; exact for pure yaw)."""
    q = np.asarray(q_xyzw, dtype=float)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    yaw: np.ndarray = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return yaw


def yaw_to_quaternion_scalar(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw`` [rad] about z: :func:`yaw_to_quaternion` of one
    float."""
    half = 0.5 * yaw
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw_scalar(x: float, y: float, z: float, w: float) -> float:
    """Yaw [rad] in (-pi, pi] of a quaternion (the z rotation of its ZYX Euler angles):
    :func:`quaternion_to_yaw` of one quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

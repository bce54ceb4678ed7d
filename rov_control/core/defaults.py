"""The controller's default gains: the one copy in code (the controller node's defaults).

Per DOF in the order of :data:`rov_sim.params.DOF_NAMES` (surge, sway, heave, yaw). The error
feedback k_p = m, k_d = 2 m (m of Table 3, rounded) gives the linear error dynamics
m Δx'' + k_d Δx' + k_p Δx = 0 of (12) a natural frequency of about 1 rad/s and a damping of
about 1 for EL. The default model of EL (11) and NL (15) is Table 3 itself,
:data:`rov_sim.params.TABLE3`. ``config/controller.yaml`` states the same numbers for
``--params-file`` users (test/test_config_files.py checks that they agree).

The node's other gains default to zero: ε = 0 (no eANL cross term; eANL refuses it), Γ = 0
(adaptive laws hold Ψ̂) and Ψ̂(0) = 0. ``config/controller.yaml`` sets ε and Γ to non-zero
example values of its own.
"""

from __future__ import annotations

from typing import Sequence

from rov_sim.params import DOF_NAMES

KP: tuple[float, ...] = (300.0, 400.0, 1600.0, 100.0)
"""k_p per DOF [N/m, N/m, N/m, N m/rad]."""
KD: tuple[float, ...] = (600.0, 800.0, 3200.0, 200.0)
"""k_d per DOF [N s/m, N s/m, N s/m, N m s/rad]."""
MAX_THRUST: float = 1.0e5
"""|τ| limit per DOF [N | N m] the node clips to (``max_thrust``)."""


def per_dof(values: Sequence[float], dof_names: Sequence[str]) -> list[float]:
    """The entries of a per-DOF default (ordered as DOF_NAMES) for the DOFs ``dof_names``."""
    return [float(values[DOF_NAMES.index(name)]) for name in dof_names]

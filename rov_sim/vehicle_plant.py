"""The coupled 6-DOF vehicle as a plant stepped one control period at a time (the plant node's).

State s (13 + n,) = [p (odom_ned) [m], q [w, x, y, z], nu (base_link_fsd) [m/s | rad/s], f
(the thrust produced) [N]] (:mod:`rov_sim.rigid_body`). :meth:`VehiclePlant.advance` holds
the thrust command f_cmd (n,) [N] and the ocean current over one period and integrates with
:func:`rov_sim.rigid_body.rk4_step`, the step the offline vehicle kernel takes
(:mod:`rov_control.batch.vehicle_kernel`), so that a lockstep run equals an offline one. A
thruster marked failed produces 0 N (its target and its state are 0). No ROS here.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from rov_sim.config_values import ConfigError
from rov_sim.rigid_body import F, rk4_step, STATE_SIZE
from rov_sim.vehicle import body_arrays, thruster_arrays, Vehicle


def failed_mask(vehicle: Vehicle, names: Sequence[str], key: str = 'failed_thrusters'
                ) -> np.ndarray:
    """(n,) bool: the thrusters ``names`` of ``vehicle``; ConfigError naming an unknown one."""
    known = list(vehicle.thruster_names)
    unknown = [name for name in names if name not in known]
    if unknown:
        raise ConfigError(key, f'unknown thruster(s) {unknown}: the vehicle has {known}')
    return np.array([name in names for name in known], dtype=np.bool_)


class VehiclePlant:
    """One vehicle's state and its step; ``s0`` (13 + n,) the initial state."""

    def __init__(self, vehicle: Vehicle, s0: np.ndarray,
                 current: np.ndarray | None = None) -> None:
        self.vehicle = vehicle
        self.body = body_arrays(vehicle)
        self.bank = thruster_arrays(vehicle)
        n = len(vehicle.thruster_names)
        self.s0 = np.array(s0, dtype=float)
        if self.s0.shape != (STATE_SIZE + n,):
            raise ValueError(f'the initial state needs {STATE_SIZE + n} values')
        self.s = self.s0.copy()
        self.f_cmd = np.zeros(n)
        self.current = np.zeros(3) if current is None else np.array(current, dtype=float)

    @property
    def n(self) -> int:
        return int(self.f_cmd.shape[0])

    @property
    def thrust(self) -> np.ndarray:
        """f (n,) [N]: the thrust the thrusters produce (a view of the state)."""
        return self.s[F:]

    def set_failed(self, failed: np.ndarray) -> None:
        """Mark the thrusters ``failed`` (n,) bool (the others healthy); a failed thruster's
        thrust drops to 0 at once."""
        self.bank = self.bank._replace(failed=np.ascontiguousarray(failed, dtype=np.bool_))
        self.s[F:][self.bank.failed] = 0.0

    def advance(self, h: float, substeps: int) -> None:
        """One period of h [s] with f_cmd held, in ``substeps`` RK4 steps (in place)."""
        rk4_step(self.body, self.bank, self.s, self.f_cmd, self.current, h, substeps, self.s)

    def reset(self) -> None:
        """Back to the initial state, the command zero (the failed thrusters stay failed)."""
        self.s[:] = self.s0
        self.s[F:][self.bank.failed] = 0.0
        self.f_cmd[:] = 0.0

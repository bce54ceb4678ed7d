"""The parameters of the coupled 6-DOF vehicle that the plant and the controller nodes share.

``vehicle_file`` (read-only) names a vehicle file (``config/vehicles/NAME.yaml``,
:mod:`rov_sim.vehicle`); empty keeps a node on the JHU ROV of the paper, unchanged. With a
file:

- plant: ``initial_state.position`` [m] (odom_ned), ``initial_state.attitude`` (roll, pitch,
  yaw [rad], ZYX as the vehicle scenarios have it), ``initial_state.velocity`` (ν (6,)
  [m/s | rad/s]), ``water_current`` ([m/s] odom_ned; ``current`` is the JHU options' own),
  ``max_setpoint`` (a thrusters/setpoint effort beyond it is rejected [N]) and
  ``failed_thrusters`` (live);
- controller: ``allocation`` (live: ``pseudo_inverse``, ``scaled``, ``qp``) and
  ``failed_thrusters`` (live: taken out of the allocation, their setpoint 0).

``failed_thrusters`` lists thruster names of the vehicle file; an unknown name is refused with
a reason that lists the vehicle's thrusters (the node keeps its previous set). No rclpy here
but the :class:`~rov_control.ros.params.Spec` rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from rov_control.batch.vehicle_scenario import quaternion_from_euler
from rov_control.core.allocation import METHOD_NAMES
from rov_control.ros.params import nested, Spec
from rov_sim.config_values import as_float, ConfigError, float_list
from rov_sim.vehicle import load_vehicle, Vehicle
from rov_sim.vehicle_plant import failed_mask

VEHICLE_FILE = Spec('vehicle_file', '', 'the coupled 6-DOF vehicle file (config/vehicles/'
                    'NAME.yaml); empty: the JHU ROV of the paper (per DOF)', read_only=True)
FAILED = Spec('failed_thrusters', [], 'names of the thrusters that have failed (vehicle file '
              'only; live): they produce 0 N and the allocation leaves them out', element=str)
ALLOCATIONS = tuple(METHOD_NAMES)


def vehicle_from_parameter(path: str) -> Vehicle | None:
    """The vehicle of a ``vehicle_file`` value (None: empty); ConfigError names the file."""
    if not path:
        return None
    if not Path(path).is_file():
        raise ConfigError('vehicle_file', f'no such file: {path}')
    return load_vehicle(path)


def failed_names(values: Mapping[str, Any]) -> list[str]:
    """The ``failed_thrusters`` value as a list (an empty array is declared unset: None)."""
    names = values.get('failed_thrusters')
    return [] if names is None else [str(name) for name in names]


def plant_specs() -> list[Spec]:
    return [
        Spec('initial_state.position', [0.0] * 3, 'vehicle: initial position [m] (odom_ned)',
             read_only=True),
        Spec('initial_state.attitude', [0.0] * 3, 'vehicle: initial roll, pitch, yaw [rad] '
             '(ZYX Euler angles; the state is a quaternion)', read_only=True),
        Spec('initial_state.velocity', [0.0] * 6, 'vehicle: initial body velocity [u v w p q '
             'r] [m/s | rad/s] (base_link_fsd)', read_only=True),
        Spec('water_current', [0.0] * 3, 'vehicle: ocean current [m/s] (odom_ned, constant)',
             read_only=True),
        Spec('max_setpoint', 1000.0, 'vehicle: a thrusters/setpoint effort beyond +-this is '
             'rejected [N]', minimum=0.001, maximum=1e6),
        FAILED,
    ]


@dataclass(frozen=True)
class VehiclePlantConfig:
    """The plant's parsed vehicle parameters."""

    s0: np.ndarray           # (13 + n,) [p, q, ν, f = 0]
    current: np.ndarray      # (3,) [m/s]
    max_setpoint: float      # [N]
    failed: np.ndarray       # (n,) bool


def parse_plant(values: Mapping[str, Any], vehicle: Vehicle) -> VehiclePlantConfig:
    tree = nested(values)
    state = tree['initial_state']
    position = float_list(state['position'], 'initial_state.position', 3)
    attitude = float_list(state['attitude'], 'initial_state.attitude', 3)
    velocity = float_list(state['velocity'], 'initial_state.velocity', 6)
    q = quaternion_from_euler(float(attitude[0]), float(attitude[1]), float(attitude[2]))
    s0 = np.concatenate([position, q, velocity, np.zeros(len(vehicle.thruster_names))])
    return VehiclePlantConfig(s0, float_list(tree['water_current'], 'water_current', 3),
                              as_float(tree['max_setpoint'], 'max_setpoint',
                                       strictly_positive=True),
                              failed_mask(vehicle, failed_names(values)))


def controller_specs() -> list[Spec]:
    return [
        Spec('allocation', 'scaled', f'vehicle: thrust allocation, one of {list(ALLOCATIONS)} '
             '(live): scaled (T+ tau scaled into the limits, its direction kept), '
             'pseudo_inverse (clipped per thruster) or qp (with slack, DAQP)'),
        FAILED,
    ]


@dataclass(frozen=True)
class AllocationConfig:
    """The controller's parsed allocation parameters."""

    method: str
    failed: np.ndarray       # (n,) bool


def parse_allocation(values: Mapping[str, Any], vehicle: Vehicle) -> AllocationConfig:
    method = str(values['allocation'])
    if method not in ALLOCATIONS:
        raise ConfigError('allocation', f'must be one of {list(ALLOCATIONS)} (got {method!r})')
    return AllocationConfig(method, failed_mask(vehicle, failed_names(values)))

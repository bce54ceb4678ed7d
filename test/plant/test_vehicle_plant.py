"""The coupled vehicle as the plant node steps it (:mod:`rov_sim.vehicle_plant`): the offline
kernel's RK4 step, a failed thruster that produces nothing, names checked against the file."""

from __future__ import annotations

import numpy as np
import pytest

from rov_control.core.paths import config_file
from rov_sim.config_values import ConfigError
from rov_sim.rigid_body import F, rk4_step
from rov_sim.vehicle import body_arrays, load_vehicle, thruster_arrays
from rov_sim.vehicle_plant import failed_mask, VehiclePlant


@pytest.fixture(scope='module')
def vehicle():
    return load_vehicle(config_file('vehicles/bluerov2_heavy.yaml'))


def _at_rest(vehicle) -> np.ndarray:
    n = len(vehicle.thruster_names)
    return np.concatenate([[0.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0], np.zeros(6), np.zeros(n)])


def test_a_period_is_the_kernels_rk4_step(vehicle) -> None:
    plant = VehiclePlant(vehicle, _at_rest(vehicle))
    plant.f_cmd[:] = np.linspace(-20.0, 30.0, plant.n)
    expected = _at_rest(vehicle)
    rk4_step(body_arrays(vehicle), thruster_arrays(vehicle), expected, plant.f_cmd,
             np.zeros(3), 0.01, 10, expected)
    plant.advance(0.01, 10)
    np.testing.assert_array_equal(plant.s, expected)
    assert np.all(plant.thrust != 0.0)


def test_a_failed_thruster_produces_nothing_and_reset_keeps_it_failed(vehicle) -> None:
    plant = VehiclePlant(vehicle, _at_rest(vehicle))
    plant.f_cmd[:] = 30.0
    plant.advance(0.01, 10)
    assert plant.thrust[2] > 0.0
    plant.set_failed(failed_mask(vehicle, [vehicle.thruster_names[2]]))
    assert plant.thrust[2] == 0.0                  # at once
    for _ in range(5):
        plant.advance(0.01, 10)
    assert plant.thrust[2] == 0.0 and np.all(np.delete(plant.thrust, 2) > 0.0)
    plant.reset()
    np.testing.assert_array_equal(plant.s[:F], _at_rest(vehicle)[:F])
    assert np.all(plant.f_cmd == 0.0) and plant.bank.failed[2]


def test_an_unknown_thruster_name_is_refused_with_the_vehicles_names(vehicle) -> None:
    with pytest.raises(ConfigError, match='thruster9') as error:
        failed_mask(vehicle, ['thruster1', 'thruster9'])
    assert vehicle.thruster_names[0] in str(error.value)
    assert failed_mask(vehicle, []).sum() == 0

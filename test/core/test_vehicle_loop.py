"""The coupled vehicle's node sample (:func:`rov_control.core.vehicle_loop.vehicle_node_sample`):
the offline kernel's sample, and a sample that is not finite dropped on every DOF."""

from __future__ import annotations

import numpy as np

from rov_control.batch.vehicle_scenario import load_vehicle_scenarios
from rov_control.core.loop import ControlLoop
from rov_control.core.loop_arrays import new_state
from rov_control.core.paths import config_file
from rov_control.core.sampled_data import new_samples
from rov_control.core.vehicle_loop import (vehicle_control_sample, vehicle_is_angle,
                                           vehicle_node_sample)
from rov_sim.kinematics import NO_AXES


def _loop(law: str) -> ControlLoop:
    scenario = load_vehicle_scenarios(config_file('scenarios/bluerov2_heavy.yaml'),
                                      laws=[law])[0]
    c = scenario.controller
    return ControlLoop(c, scenario.control_period, np.full(6, 1e5), vehicle_is_angle(),
                       NO_AXES)


POSE = np.array([0.3, -0.3, 2.2]), np.array([0.99, 0.05, -0.05, 0.1]) / np.linalg.norm(
    [0.99, 0.05, -0.05, 0.1])
NU = np.array([0.1, -0.05, 0.02, 0.01, -0.02, 0.03])
REF = np.array([[0.0, 0.2, 0.0], [0.0, 0.1, 0.01], [2.0, 0.0, 0.0], [0.0, 0.1, 0.0]])


def test_the_node_sample_is_the_kernels_sample() -> None:
    loop = _loop('anl')
    held, clipped = vehicle_node_sample(loop.parts, *POSE, NU, REF)
    assert not held and not clipped
    kernel = _loop('anl')
    state = new_state(6)
    state.psi[:] = kernel.state.psi
    samples = new_samples(np.zeros(6, np.int64), np.arange(6))
    errors, tau = np.zeros((6, 3)), np.zeros(6)
    vehicle_control_sample(kernel.loop, state, samples, (*POSE, NU), REF, errors, tau)
    np.testing.assert_array_equal(loop.out.tau, tau)
    np.testing.assert_array_equal(loop.state.psi, state.psi)
    assert np.abs(tau).max() > 0.1 and np.abs(loop.state.psi - loop.out.psi_hat).max() > 0


def test_a_sample_that_is_not_finite_is_dropped_on_every_dof() -> None:
    loop = _loop('anl')
    vehicle_node_sample(loop.parts, *POSE, NU, REF)
    before = loop.state.psi.copy()
    bad = NU.copy()
    bad[4] = np.nan
    held, _ = vehicle_node_sample(loop.parts, *POSE, bad, REF)
    assert held
    np.testing.assert_array_equal(loop.out.tau, np.zeros(6))
    np.testing.assert_array_equal(loop.state.psi, before)

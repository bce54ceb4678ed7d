"""Helpers of the offline tests: a short scenario and bags written with and without
controller/error (imported by conftest.py and the tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rov_control.bag import BagWriter, cdr
from rov_control.bag_export import run_payloads, TOPICS
from rov_control.frames import split_dofs, yaw_to_quaternion
from rov_control.simulator import SimulationResult

SCENARIO = """
name: offline
plant: jhu_rov.yaml
controller:
  law: anl
  kp: [266.3, 424.6, 1603.3, 98.04]
  kd: [532.6, 849.2, 3206.6, 196.08]
  gamma:
    mass: [2.73e+4, 4.36e+4, 6.58e+5, 4.03e+4]
    quadratic_drag: [1.46e+6, 2.32e+6, 1.40e+8, 8.59e+6]
    linear_drag: [5.40e+4, 8.60e+4, 1.30e+6, 7.95e+4]
    buoyancy: [266.3, 424.6, 1603.3, 98.04]
  epsilon: [0.5, 0.5, 0.5, 0.5]
  model: plant
  psi_hat0: {mass: [0, 0, 0, 0], quadratic_drag: [0, 0, 0, 0], linear_drag: [0, 0, 0, 0],
             buoyancy: [0, 0, 0, 0]}
reference: {type: sinusoid, amplitude: [1.0, 1.0, 0.5, 3.0], period: [20, 20, 20, 20],
            offset: [0.0, 0.0, 0.0, 2.5]}
duration: 20.0
control_period: 0.01
plant_substeps: 4
"""
"""Yaw: offset 2.5 rad and amplitude 3 rad, so x_d crosses +-pi and the wrapped error matters."""

LAWS = ('pd', 'el', 'nl', 'ael', 'anl', 'eanl')


def reference_knots(times: np.ndarray, samples: np.ndarray, dof_names: tuple[str, ...]
                    ) -> bytes:
    """A MultiDOFJointTrajectory payload of knots (P,) x (P, D, 3) [x_d, v_d, vd']."""
    pos, yaw = split_dofs(samples[:, :, 0], dof_names)
    vel, yaw_rate = split_dofs(samples[:, :, 1], dof_names)
    acc, yaw_acc = split_dofs(samples[:, :, 2], dof_names)
    ang_v = np.zeros_like(vel)
    ang_v[:, 2] = yaw_rate
    ang_a = np.zeros_like(acc)
    ang_a[:, 2] = yaw_acc
    return cdr.encode_multidof_trajectory(
        0, 'odom_ned', ['base_link_fsd'], pos, yaw_to_quaternion(yaw), vel, ang_v, acc, ang_a,
        np.round(times * 1e9).astype(np.int64))


def write_reference_bag(result: SimulationResult, b: int, path: Path, *,
                        odom: str = 'odom', reference: str = 'reference') -> Path:
    """Run ``b`` as a recorder would store it without controller/error: odom, cmd_wrench,
    estimates and one reference message (knots every 50 ms, stamp 0 = on receipt)."""
    scenario = result.scenarios[b]
    payloads = run_payloads(result, b)
    times = np.arange(0.0, scenario.duration + 0.05, 0.05)
    ref = reference_knots(times, scenario.reference.sample(times), scenario.dof_names)
    with BagWriter(path) as writer:
        writer.set_metadata('scenario', {'yaml': scenario.to_yaml()})
        writer.set_metadata('rov_control', {'dof_names': ','.join(scenario.dof_names),
                                            'laws': scenario.controller.laws[0].key})
        names = {'odom': odom, 'cmd_wrench': 'cmd_wrench',
                 'controller/estimates': 'controller/estimates'}
        for topic, name in names.items():
            writer.add_topic(name, TOPICS[topic])
        writer.add_topic(reference, 'trajectory_msgs/msg/MultiDOFJointTrajectory')
        writer.write(reference, 0, ref)
        for topic, name in names.items():
            stamps, rows = payloads[topic]
            writer.write_block(name, stamps, rows)
    return path

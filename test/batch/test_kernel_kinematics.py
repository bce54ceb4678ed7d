"""The kernel's runs in the world (body kinematics: joint RK4 of pose and velocity) against
decoupled ones, and body kinematics in closed loop.

- A decoupled DOF stops alone when it diverges; the DOFs of a run in the world stop together.
- With body axes the same runs differ (the check is not vacuous), and a body plant under the
  naive controller (world-frame errors) tracks worse than under the errors of (7).
"""

from __future__ import annotations

import numpy as np
import pytest

from rov_control.core.laws import LAW_KEYS
from rov_control.batch.scenario import scenarios_from_document
from rov_control.batch.simulator import simulate

PSI = ('mass', 'quadratic_drag', 'linear_drag', 'buoyancy')


def psi(*rows: list[float]) -> dict[str, list[float]]:
    return dict(zip(PSI, rows))


def document(kinematics: str, **options: object) -> dict:
    doc = {
        'name': 'body', 'plant': 'jhu_rov.yaml', 'kinematics': kinematics,
        'controller': {
            'law': 'pd', 'kp': [266.3, 424.6, 1603.3, 98.04], 'kd': [532.6, 849.2, 3206.6, 196.1],
            'ki': [60.0, 90.0, 300.0, 20.0],
            'gamma': psi([2.7e4] * 4, [1.5e6] * 4, [5.4e4] * 4, [266.0, 424.0, 1603.0, 98.0]),
            'epsilon': [0.5] * 4, 'psi_hat0': psi([0.0] * 4, [0.0] * 4, [0.0] * 4, [0.0] * 4)},
        'reference': {'type': 'sinusoid', 'amplitude': [1.0, 1.0, 0.5, 0.8],
                      'period': [20.0, 15.0, 20.0, 12.0]},
        'duration': 8.0, 'control_period': 0.01, 'plant_substeps': 4,
        'initial_state': {'position': [0.3, -0.2, 0.1, 0.4], 'velocity': [0.0, 0.1, 0.0, 0.0]},
        'sweep': {'controller.law': list(LAW_KEYS)},
    }
    doc.update(options)
    return doc


ALL_OPTIONS = {
    'thrusters': {'limit': [200.0, 300.0, 900.0, 60.0], 'rate_limit': [4e3, 6e3, 2e4, 1e3],
                  'time_constant': [0.05, 0.0, 0.08, 0.0], 'dead_band': [1.0, 0.0, 2.0, 0.5]},
    'sensing': {'position_noise': [0.01, 0.01, 0.005, 0.01],
                'velocity_noise': [0.01, 0.01, 0.005, 0.005], 'delay_steps': 2},
    'disturbance': {'current': [5.0, -3.0, 0.0, 1.0],
                    'gauss_markov': {'sigma': [2.0, 2.0, 0.0, 0.5],
                                     'time_constant': [5.0, 5.0, 5.0, 5.0]}},
    'safeguards': {'dead_zone': [0.001] * 4, 'sigma': [0.01] * 4, 'freeze_when_saturated': True},
    'seed': 7,
}


@pytest.mark.parametrize('options', [{}, ALL_OPTIONS], ids=['paper', 'all-options'])
def test_a_decoupled_dof_that_diverges_stops_alone_a_coupled_one_stops_its_run(options) -> None:
    """The error limit stops a loop. Decoupled, the other DOFs of the run go on and their
    records and metrics are those of the run without the limit; in the world (body kinematics)
    the DOFs are coupled and the whole run stops at that sample."""
    limit = 0.35
    for kinematics in ('decoupled', 'body'):
        scenarios = scenarios_from_document(document(kinematics, **options))
        free = simulate(scenarios)
        stopped = simulate(scenarios, error_limit=limit)
        at = stopped.metrics['diverged_at']
        assert np.any(at > 0), kinematics
        for i, j in zip(*np.nonzero(at)):
            assert np.all(np.isnan(stopped.x[int(at[i, j]):, i, j]))
        if kinematics == 'decoupled':
            went_on = at == 0
            assert np.any(went_on & np.any(at > 0, axis=1)[:, None])
            np.testing.assert_array_equal(stopped.x[:, went_on], free.x[:, went_on])
            np.testing.assert_array_equal(stopped.metrics['sum_dx2'][went_on],
                                          free.metrics['sum_dx2'][went_on])
        else:
            runs = np.any(at > 0, axis=1)
            assert np.all(at[runs] == at[runs, :1])


def test_body_kinematics_changes_the_runs_and_the_naive_controller_tracks_worse() -> None:
    decoupled = simulate(scenarios_from_document(document('decoupled')))
    body = simulate(scenarios_from_document(document('body')))
    assert np.abs(body.x[-1, :, :2] - decoupled.x[-1, :, :2]).max() > 1e-2
    np.testing.assert_array_equal(body.x[:, :, 2:], decoupled.x[:, :, 2:])  # heave, yaw alone
    naive_doc = document('body')
    naive_doc['controller'] = dict(naive_doc['controller'], kinematics='decoupled')
    naive = simulate(scenarios_from_document(naive_doc))
    el = list(LAW_KEYS).index('el')
    body_err = np.hypot(body.dx[-200:, el, 0], body.dx[-200:, el, 1]).max()
    # the naive run's errors are world-frame ones; compare the world position errors
    ref = naive.reference[-200:, 0]
    naive_err = np.hypot(*(ref[:, i, 0] - naive.x[-200:, el, i] for i in (0, 1))).max()
    assert body_err < 0.2 * naive_err, (body_err, naive_err)


def test_a_mixed_batch_runs_each_run_in_its_kernel() -> None:
    both = scenarios_from_document(document('decoupled')) + scenarios_from_document(
        document('body'))
    mixed = simulate(both)
    alone = simulate(both[len(LAW_KEYS):])
    np.testing.assert_array_equal(mixed.x[:, len(LAW_KEYS):], alone.x)
    np.testing.assert_array_equal(mixed.metrics['sum_dx2'][len(LAW_KEYS):],
                                  alone.metrics['sum_dx2'])


def test_the_world_rate_is_the_body_velocity_rotated_by_the_heading() -> None:
    """REP-105 odometry: the pose is in the world frame, the twist in the body frame, so the
    rate of the world position is R(ψ) ν (the decoupled model breaks this by up to the whole
    sway/surge speed once ψ ≠ 0)."""
    result = simulate(scenarios_from_document(document('body', sweep={}))[0])
    x, v, period = result.x[:, 0], result.v[:, 0], 0.01
    rate = (x[2:, :2] - x[:-2, :2]) / (2 * period)
    psi = x[1:-1, 3]
    rotated = np.stack([v[1:-1, 0] * np.cos(psi) - v[1:-1, 1] * np.sin(psi),
                        v[1:-1, 0] * np.sin(psi) + v[1:-1, 1] * np.cos(psi)], axis=-1)
    speed = np.abs(v[:, :2]).max()
    assert np.abs(rate - rotated).max() < 2e-3 * speed
    decoupled = simulate(scenarios_from_document(document('decoupled', sweep={}))[0])
    xd, vd = decoupled.x[:, 0], decoupled.v[:, 0]
    rate_d = (xd[2:, :2] - xd[:-2, :2]) / (2 * period)
    np.testing.assert_allclose(rate_d, vd[1:-1, :2], atol=2e-3 * speed)   # world = body rates
    psi_d = xd[1:-1, 3]
    rotated_d = np.stack([vd[1:-1, 0] * np.cos(psi_d) - vd[1:-1, 1] * np.sin(psi_d),
                          vd[1:-1, 0] * np.sin(psi_d) + vd[1:-1, 1] * np.cos(psi_d)], axis=-1)
    assert np.abs(rate_d - rotated_d).max() > 0.1 * speed      # what a REP-105 reader would see

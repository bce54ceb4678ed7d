"""The odom + reference fallback agrees with controller/error on a simulated run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rov_control.evaluation import EvaluationError, evaluate_run, load_run, TopicNames
from rov_control.evaluation.loading import wrap_angle
from rov_control.simulator import SimulationResult

from offline_bags import LAWS, write_reference_bag


@pytest.mark.parametrize('law', ['pd', 'eanl'])
def test_reference_path_matches_error_path(law: str, simulation: SimulationResult,
                                           law_bags: Path, tmp_path: Path) -> None:
    b = LAWS.index(law)
    with_error = load_run(law_bags / law)
    fallback = load_run(write_reference_bag(simulation, b, tmp_path / law))
    assert with_error.source == 'controller/error'
    assert fallback.source == 'odom+reference'
    assert with_error.laws == fallback.laws == (law,) * 4
    np.testing.assert_array_equal(fallback.t, with_error.t)
    # quintic Hermite knots every 50 ms reproduce the sinusoid to ~1e-9
    np.testing.assert_allclose(fallback.dx, with_error.dx, atol=1e-7)
    np.testing.assert_allclose(fallback.dv, with_error.dv, atol=1e-7)
    np.testing.assert_array_equal(fallback.tau, with_error.tau)
    np.testing.assert_array_equal(fallback.psi_hat, with_error.psi_hat)
    # the yaw reference crosses +-pi: the error is wrapped, as the controller wraps it
    assert np.abs(with_error.dx[:, 3]).max() < np.pi
    a, c = evaluate_run(with_error), evaluate_run(fallback)
    np.testing.assert_allclose(c.rms_dx, a.rms_dx, rtol=1e-6)
    np.testing.assert_allclose(c.int_tau2, a.int_tau2, rtol=1e-12)


def test_configurable_topic_names(simulation: SimulationResult, tmp_path: Path) -> None:
    path = write_reference_bag(simulation, 0, tmp_path / 'renamed', odom='/rov/odom',
                               reference='/rov/reference')
    with pytest.raises(EvaluationError, match='no controller/error'):
        load_run(path)
    run = load_run(path, topics=TopicNames(odom='/rov/odom', reference='/rov/reference'))
    assert run.source == '/rov/odom+/rov/reference' and run.dx.shape == (2000, 4)


def test_wrap_angle() -> None:
    np.testing.assert_allclose(wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi / 2, 0.1])),
                               [np.pi, np.pi, -np.pi / 2, 0.1])

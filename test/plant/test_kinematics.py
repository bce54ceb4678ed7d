"""Body kinematics (1)-(2) of the simulated vehicle (rov_sim.kinematics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rov_sim.kinematics import advance_body, body_axes, NO_AXES
from rov_sim.params import DOF_NAMES

AXES = np.array(body_axes('body', DOF_NAMES))
ZERO = np.zeros(4)


def coast(x: np.ndarray, v: np.ndarray, seconds: float, *, tau: np.ndarray = ZERO,
          d_q: np.ndarray = ZERO, axes: np.ndarray = AXES, period: float = 0.01) -> None:
    """Integrate in place for ``seconds`` with thrust tau held; drag-free unless d_q given."""
    mass, d_l = np.full(4, 100.0), np.zeros(4)
    for _ in range(int(round(seconds / period))):
        advance_body(x, v, np.zeros(4), tau, ZERO, mass, d_q, d_l, ZERO, ZERO,
                     np.full(4, np.inf), axes, period, 4)


@pytest.mark.parametrize('heading', [0.0, 0.7, -2.5, math.pi])
def test_constant_surge_moves_along_the_heading(heading: float) -> None:
    x = np.array([1.0, 2.0, 3.0, heading])
    v = np.array([0.4, 0.0, 0.0, 0.0])
    coast(x, v, 10.0)
    np.testing.assert_allclose(x[:2], [1.0 + 4.0 * math.cos(heading),
                                       2.0 + 4.0 * math.sin(heading)], atol=1e-12)
    assert x[2] == 3.0 and x[3] == heading


def test_sway_moves_to_starboard_of_the_heading() -> None:
    x = np.array([0.0, 0.0, 0.0, math.pi / 2])          # heading east (NED: y east)
    v = np.array([0.0, 0.5, 0.0, 0.0])                  # sway: starboard = south
    coast(x, v, 2.0)
    np.testing.assert_allclose(x[:2], [-1.0, 0.0], atol=1e-12)


def test_a_pure_yaw_rate_turns_in_place() -> None:
    x = np.array([5.0, -1.0, 2.0, 0.0])
    v = np.array([0.0, 0.0, 0.0, 0.3])
    coast(x, v, 10.0)
    np.testing.assert_array_equal(x[:3], [5.0, -1.0, 2.0])
    assert x[3] == pytest.approx(3.0, abs=1e-12)


def test_a_full_turn_at_constant_speed_returns_to_the_start() -> None:
    """Surge u and yaw rate r held: a circle of radius u / r, closed after 2 pi / r."""
    r, u = 0.2, 0.5
    x = np.array([0.0, 0.0, 1.0, 0.0])
    v = np.array([u, 0.0, 0.0, r])
    period = 2 * math.pi / r / 10_000
    quarter = x.copy(), v.copy()
    coast(quarter[0], quarter[1], math.pi / 2 / r, period=period)
    np.testing.assert_allclose(quarter[0][:2], [u / r, u / r], atol=1e-9)   # (R, R) after 90°
    coast(x, v, 2 * math.pi / r, period=period)
    np.testing.assert_allclose(x[:3], [0.0, 0.0, 1.0], atol=1e-9)
    assert x[3] == pytest.approx(2 * math.pi, abs=1e-9)


def test_the_velocities_follow_the_decoupled_dynamics_in_the_body_frame() -> None:
    """Thrust in surge at heading 1 rad: the body velocity is that of (4) alone (no frame
    effect on the dynamics), the world velocity turns with the heading."""
    d_q = np.full(4, 50.0)
    tau = np.array([20.0, 0.0, 0.0, 0.0])
    x, v = np.array([0.0, 0.0, 0.0, 1.0]), np.zeros(4)
    xd, vd = x.copy(), v.copy()
    coast(x, v, 30.0, tau=tau, d_q=d_q)
    coast(xd, vd, 30.0, tau=tau, d_q=d_q, axes=np.array(NO_AXES))
    np.testing.assert_array_equal(v, vd)
    assert v[0] == pytest.approx(math.sqrt(20.0 / 50.0), rel=1e-6)        # terminal speed
    np.testing.assert_allclose(x[:2], xd[0] * np.array([math.cos(1.0), math.sin(1.0)]),
                               rtol=1e-12)


def test_body_axes_needs_both_horizontal_dofs_with_yaw() -> None:
    assert body_axes('body', DOF_NAMES) == (0, 1, 3)
    assert body_axes('decoupled', DOF_NAMES) == NO_AXES
    assert body_axes('body', ['surge', 'heave']) == NO_AXES       # no heading: no rotation
    assert body_axes('body', ['heave', 'yaw']) == NO_AXES
    with pytest.raises(ValueError, match='needs both surge and sway'):
        body_axes('body', ['surge', 'yaw'])
    with pytest.raises(ValueError, match='unknown kinematics'):
        body_axes('ned', DOF_NAMES)

"""The controller node's options beyond the paper: safeguards and position-only sensing.

No rclpy here: the node declares :func:`parameter_rows` as its Specs, parses them with
:func:`parse_options` on every set (refused with the reason of the ConfigError) and installs
a :class:`ControllerOptionState` in its per-sample step
(:class:`rov_control.core.loop.ControlLoop`), which calls it for every odometry. All off by
default (the paper's laws):

=========================================  ===============================================
``velocity_from_position_cutoff_hz``       > 0: ignore the odom twist, estimate v by the
                                           filtered difference of the positions, cut-off
                                           f_c [Hz] < 1 / (2 T) (:mod:`rov_sim.sensing`)
``safeguards.projection.min.<param>``      lower bound of Psi^ per DOF (-inf: none); when any
                                           bound is set, ``min.mass`` > 0 for every DOF
``safeguards.projection.max.<param>``      upper bound per DOF (inf: none), >= min
``safeguards.dead_zone``                   e_0 per DOF [m/s | rad/s]: no update while |e| < e_0
``safeguards.sigma``                       leakage towards Psi^(0) per DOF [1/s]
``safeguards.freeze_when_saturated``       no update while the thrust command is clipped
``safeguards.thrust_limit``                the plant's thruster model, which the freeze needs
``safeguards.thrust_rate_limit``           to know when the command is clipped (copies of the
``safeguards.thrust_dead_band``            plant's ``thrust_*``; 0: none)
=========================================  ===============================================

Per odometry (control sample k), in the order of :mod:`rov_control.sim.kernel`: the position
read from odom (already noisy and delayed by the plant) gives v^_k, which replaces the measured
velocity (v^_0 = 0); the law's tau_k and Psi^+ follow (:func:`control_batch`); the thruster
model gives whether tau_k is clipped; :func:`rov_control.core.safeguards.guard_batch` turns Psi^+
into Psi^_{k+1}. Psi^(0) is projected onto the bounds for the adaptive DOFs (as offline).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping

import numpy as np

from rov_control.core.laws import Law
from rov_control.core.safeguards import guard_batch, SafeguardConfig
from rov_sim.sensing import velocity_estimate
from rov_sim.params import PARAM_NAMES
from rov_sim.plant_options import Row
from rov_sim.thrusters import actuate_batch, check_dead_band, limits_from_list
from rov_sim.validation import as_float, ConfigError, float_list

ADAPTIVE_CODES = [int(law) for law in Law if law.is_adaptive]
CUTOFF = 'velocity_from_position_cutoff_hz'
PREFIX = 'safeguards.'


def parameter_rows(n: int) -> list[Row]:
    """The option parameters of the controller node for ``n`` DOFs (all off)."""
    zeros = [0.0] * n
    rows = [Row(CUTOFF, 0.0, 'position-only sensing: estimate v by a filtered difference of '
                'the odom positions with this cut-off [Hz] (< 1/(2 control_period)); 0: use the '
                'odom twist', 0.0, 1.0e6)]
    for name in PARAM_NAMES:
        rows.append(Row(f'{PREFIX}projection.min.{name}', [-math.inf] * n,
                        f'projection: lower bound of the estimate of {name} per DOF (-inf: '
                        'none; once any bound is set, min.mass must be > 0)'))
        rows.append(Row(f'{PREFIX}projection.max.{name}', [math.inf] * n,
                        f'projection: upper bound of the estimate of {name} per DOF (inf: '
                        'none), >= min'))
    rows += [
        Row(f'{PREFIX}dead_zone', zeros, 'no adaptation while |dv + eps dx| < dead_zone, per DOF '
            '[m/s | rad/s], >= 0'),
        Row(f'{PREFIX}sigma', zeros, 'sigma-modification: leakage of Psi^ towards psi_hat0 per '
            'DOF [1/s], >= 0'),
        Row(f'{PREFIX}freeze_when_saturated', False, 'no adaptation while the thrust command is '
            'clipped by thrust_limit / thrust_rate_limit'),
        Row(f'{PREFIX}thrust_limit', zeros, "the plant's thruster saturation per DOF [N | N m] "
            '(for freeze_when_saturated); 0: none'),
        Row(f'{PREFIX}thrust_rate_limit', zeros, "the plant's thruster rate limit per DOF "
            '[N/s | N m/s] (for freeze_when_saturated); 0: none'),
        Row(f'{PREFIX}thrust_dead_band', zeros, "the plant's thruster dead band per DOF "
            '[N | N m] (for freeze_when_saturated); 0: none'),
    ]
    return rows


PARAMETER_NAMES = tuple(row.name for row in parameter_rows(1))


@dataclass(frozen=True)
class ControllerOptions:
    """Parsed options: the safeguards, the thruster model (limit, rate limit r, dead band, per
    DOF; inf / 0 when off) and the cut-off f_c [Hz] (0: measured velocity)."""

    safeguards: SafeguardConfig
    thrust_limit: np.ndarray
    thrust_rate_limit: np.ndarray
    thrust_dead_band: np.ndarray
    cutoff_hz: float

    @property
    def estimating(self) -> bool:
        return self.cutoff_hz > 0


def parse_node_options(values: Mapping[str, Any], n: int) -> ControllerOptions:
    """:func:`parse_options` with the node's own ``control_period`` [s]."""
    return parse_options(values, n, period=float(values['control_period']))


def parse_options(values: Mapping[str, Any], n: int, *, period: float) -> ControllerOptions:
    """The node's option parameters (flat names) -> ControllerOptions; ConfigError names the
    key and the reason. ``period`` is the control period [s]."""
    cutoff = as_float(values[CUTOFF], CUTOFF, minimum=0.0)
    if cutoff >= 0.5 / period:
        raise ConfigError(CUTOFF, f'must be below the Nyquist frequency {0.5 / period:g} Hz of '
                          f'the control period (got {cutoff})')
    lo = np.stack([float_list(values[f'{PREFIX}projection.min.{name}'],
                              f'{PREFIX}projection.min.{name}', n, allow_inf=True)
                   for name in PARAM_NAMES], axis=-1)
    hi = np.stack([float_list(values[f'{PREFIX}projection.max.{name}'],
                              f'{PREFIX}projection.max.{name}', n, allow_inf=True)
                   for name in PARAM_NAMES], axis=-1)
    if np.any(np.isfinite(lo)) or np.any(np.isfinite(hi)):
        for i in range(n):
            if not lo[i, 0] > 0:
                raise ConfigError(f'{PREFIX}projection.min.mass[{i}]', 'must be > 0 when '
                                  f'projecting (m^ > 0 always; got {lo[i, 0]})')
    for i in range(n):
        for p, name in enumerate(PARAM_NAMES):
            if not lo[i, p] <= hi[i, p]:
                raise ConfigError(f'{PREFIX}projection.max.{name}[{i}]',
                                  f'must be >= projection.min.{name} {lo[i, p]} '
                                  f'(got {hi[i, p]})')
    dead_zone = float_list(values[f'{PREFIX}dead_zone'], f'{PREFIX}dead_zone', n, minimum=0.0)
    sigma = float_list(values[f'{PREFIX}sigma'], f'{PREFIX}sigma', n, minimum=0.0)
    freeze = values[f'{PREFIX}freeze_when_saturated']
    if not isinstance(freeze, bool):
        raise ConfigError(f'{PREFIX}freeze_when_saturated', f'must be true or false (got '
                          f'{freeze!r:.40})')
    limit = limits_from_list(values[f'{PREFIX}thrust_limit'], f'{PREFIX}thrust_limit', n)
    rate = limits_from_list(values[f'{PREFIX}thrust_rate_limit'], f'{PREFIX}thrust_rate_limit', n)
    band = float_list(values[f'{PREFIX}thrust_dead_band'], f'{PREFIX}thrust_dead_band', n,
                      minimum=0.0)
    check_dead_band(band, limit, f'{PREFIX}thrust_dead_band')
    if freeze and not (np.any(np.isfinite(limit)) or np.any(np.isfinite(rate))):
        raise ConfigError(f'{PREFIX}freeze_when_saturated', f'needs {PREFIX}thrust_limit or '
                          f'{PREFIX}thrust_rate_limit (the thrust that saturates)')
    return ControllerOptions(SafeguardConfig(lo, hi, dead_zone, sigma, freeze), limit, rate,
                             band, cutoff)


def options_parameters(options: Any) -> dict[str, object]:
    """The controller node's option parameters of a scenario's :class:`ScenarioOptions` (only
    the active groups; the thruster model is copied whenever the scenario has one)."""
    out: dict[str, object] = {}
    se, sg, th = options.sensing, options.safeguards, options.thrusters

    def floats(values: np.ndarray) -> list[float]:
        return [float(v) for v in values]

    if se.cutoff_hz > 0:
        out[CUTOFF] = float(se.cutoff_hz)
    if sg.active:
        for p, name in enumerate(PARAM_NAMES):
            out[f'{PREFIX}projection.min.{name}'] = floats(sg.psi_min[:, p])
            out[f'{PREFIX}projection.max.{name}'] = floats(sg.psi_max[:, p])
        out.update({f'{PREFIX}dead_zone': floats(sg.dead_zone), f'{PREFIX}sigma':
                    floats(sg.sigma), f'{PREFIX}freeze_when_saturated':
                    bool(sg.freeze_when_saturated)})
    if th.active:
        out.update({f'{PREFIX}thrust_limit': [v if np.isfinite(v) else 0.0
                                              for v in floats(th.limit)],
                    f'{PREFIX}thrust_rate_limit': [v if np.isfinite(v) else 0.0
                                                   for v in floats(th.rate_limit)],
                    f'{PREFIX}thrust_dead_band': floats(th.dead_band)})
    return out


class ControllerOptionState:
    """Per-vehicle state of the options: v^ and the last position (velocity estimate), the last
    thruster set value u (saturation). Arrays are the node's (1, D) rows."""

    def __init__(self, options: ControllerOptions, period: float, is_angle: np.ndarray) -> None:
        n = len(options.thrust_limit)
        self._is_angle = [bool(a) for a in is_angle]
        self._v_hat = np.zeros(n)
        self._x_prev = np.zeros(n)
        self._started = False
        self.u_prev = np.zeros((1, n))
        self._last_saturated: np.ndarray | None = None
        self.options = options
        self.configure(options, period)

    @classmethod
    def install(cls, state: ControllerOptionState | None, options: ControllerOptions,
                period: float, is_angle: np.ndarray) -> ControllerOptionState | None:
        """The node's state after a (re)configuration: None while no option was ever on (the
        node then runs the paper's laws directly), else ``state`` configured (or a new one)."""
        if state is None:
            if not (options.safeguards.active or options.estimating):
                return None
            state = cls(options, period, is_angle)
            state.warm_up()
            return state
        state.configure(options, period)
        return state

    def warm_up(self) -> None:
        """Load the compiled functions now, not inside a lockstep step."""
        n = self.u_prev.shape[1]
        z = np.zeros((1, n))
        psi = np.zeros((1, n, 4))
        actuate_batch(z, z, z, z + np.inf, z + np.inf)
        guard_batch(np.full((1, n), ADAPTIVE_CODES[0], dtype=np.int64), psi, psi, psi,
                    psi - np.inf, psi + np.inf, z, z, False, np.zeros((1, n), dtype=np.bool_),
                    z, z, z, 0.01)
        for angle in (False, True):
            velocity_estimate(0.0, 0.0, 0.0, 0.5, 0.01, angle)

    def configure(self, options: ControllerOptions, period: float) -> None:
        """Install new options (live change). Turning the estimate on (or changing f_c)
        restarts it from v^ = 0."""
        if options.cutoff_hz != self.options.cutoff_hz:
            self._started = False
        self.options = options
        self.period = period
        self.gain = (1.0 - math.exp(-2.0 * math.pi * options.cutoff_hz * period)
                     if options.cutoff_hz > 0 else -1.0)
        sg = options.safeguards
        self.guarding = sg.active
        self._lo, self._hi = sg.psi_min[None], sg.psi_max[None]
        self._dead_zone, self._sigma = sg.dead_zone[None], sg.sigma[None]
        self._freeze = bool(sg.freeze_when_saturated)
        self._band = options.thrust_dead_band[None]
        self._rate_step = (options.thrust_rate_limit * period)[None]
        self._limit = options.thrust_limit[None]

    def estimate_velocity(self, x: np.ndarray, v: np.ndarray) -> None:
        """Replace the measured v (1, D) by v^_k from the positions x (1, D), in place."""
        if not self.options.estimating:
            return
        if self._started:
            for j in range(x.shape[1]):
                self._v_hat[j] = velocity_estimate(self._v_hat[j], self._x_prev[j], x[0, j],
                                                   self.gain, self.period, self._is_angle[j])
        else:
            self._v_hat[:] = 0.0
            self._started = True
        self._x_prev[:] = x[0]
        v[0] = self._v_hat

    def project(self, law: np.ndarray, psi_hat: np.ndarray) -> np.ndarray:
        """Psi^ (1, D, 4) clipped to the bounds on the adaptive DOFs (new array)."""
        if not self.guarding:
            return psi_hat
        out = psi_hat.copy()
        adaptive = np.isin(law[0], ADAPTIVE_CODES)
        out[0, adaptive] = np.minimum(np.maximum(out[0, adaptive], self._lo[0, adaptive]),
                                      self._hi[0, adaptive])
        return out

    def saturated(self, tau: np.ndarray) -> np.ndarray:
        """Whether the thrusters clip the command tau (1, D); advances the model's state."""
        u, clipped = actuate_batch(tau, self.u_prev, self._band, self._rate_step, self._limit)
        self.u_prev = u
        return clipped

    def guard(self, law: np.ndarray, psi_hat: np.ndarray, psi_next: np.ndarray,
              psi_hat0: np.ndarray, tau: np.ndarray, dx: np.ndarray, dv: np.ndarray,
              eps: np.ndarray) -> np.ndarray:
        """Psi^_{k+1} from the law's Euler step psi_next (arrays (1, D[, 4])). The thruster
        model advances on every sample (even with the safeguards off) when the freeze is on."""
        saturated = (self.saturated(tau) if self._freeze
                     else np.zeros(tau.shape, dtype=np.bool_))
        self._last_saturated = saturated if self._freeze else None
        if not self.guarding:
            return psi_next
        return guard_batch(law, psi_hat, psi_next, psi_hat0, self._lo, self._hi,
                           self._dead_zone, self._sigma, self._freeze, saturated, dv, dx, eps,
                           self.period)

    @property
    def thrust_saturated(self) -> np.ndarray | None:
        """Whether the thruster model (on with freeze_when_saturated) saturated the last τ given
        to :meth:`guard` (1, D); None without the model. PID's anti-windup reads it."""
        return self._last_saturated

    @property
    def active(self) -> bool:
        return self.guarding or self.options.estimating

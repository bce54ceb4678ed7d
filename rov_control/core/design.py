"""Section 4's gain design rule (config/scenarios/section4.yaml): the one copy in code.

Per DOF, from the mass m of the model and a sinusoidal reference x_d = A sin(w t) (w = 2 pi / P)
the gains are

    k_p = m omega_n^2                  [N/m | N m/rad]       (12): omega_n, damping zeta
    k_d = 2 zeta omega_n m             [N s/m | N m s/rad]
    k_i = c m omega_n^3                [N/(m s) | N m/(rad s)]   PID (7): c = 4/27 puts the
                                       setpoint roots at -1/3, -1/3, -4/3 omega_n (critical)
    gamma_p = lambda_p m / rms(X_p)^2  for p = m, d_Q, d_L:  Psi^_p is corrected at the rate
                                       lambda_p [1/s]; rms over the reference:
                                       rms(vd') = A w^2 / sqrt 2,
                                       rms(v_d |v_d|) = A^2 w^2 sqrt(3/8),
                                       rms(v_d) = A w / sqrt 2
    gamma_b = k_p                      (the buoyancy estimate acts as a second k_p)
    eps = f_eps omega_n                [1/s]  eANL (34): (33) needs eps < omega_n

section4.yaml states these numbers (rounded) for Table 3 with omega_n = 1 rad/s, zeta = 1,
c = 4/27, (lambda_m, lambda_dQ, lambda_dL) = (0.5, 20, 10) 1/s and f_eps = 0.5; the
comments there derive each choice, and test/test_config_files.py checks the file against
:func:`design_gains`.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from rov_sim.params import PARAM_NAMES


@dataclass(frozen=True)
class DesignRule:
    """The choices of the rule (section4.yaml's are the defaults)."""

    omega_n: float = 1.0          # [rad/s] natural frequency of the error dynamics (12)
    zeta: float = 1.0             # damping of (12)
    ki_factor: float = 4.0 / 27.0  # c in k_i = c m omega_n^3
    rate_mass: float = 0.5        # lambda_m [1/s]
    rate_quadratic_drag: float = 20.0   # lambda_dQ [1/s]
    rate_linear_drag: float = 10.0      # lambda_dL [1/s]
    epsilon_factor: float = 0.5   # eps = f_eps omega_n

    def describe(self) -> dict[str, str]:
        """One line per gain: the formula with this rule's numbers (for file comments)."""
        w, z = self.omega_n, self.zeta
        return {
            'kp': f'k_p = m omega_n^2, omega_n = {w:g} rad/s',
            'kd': f'k_d = 2 zeta omega_n m, zeta = {z:g}, omega_n = {w:g} rad/s',
            'ki': f'k_i = c m omega_n^3, c = {self.ki_factor:.4g} (roots -1/3, -1/3, -4/3 '
                  'omega_n for c = 4/27)',
            'gamma.mass': f"gamma_m = lambda_m m / rms(vd')^2, lambda_m = {self.rate_mass:g}"
                          ' 1/s',
            'gamma.quadratic_drag': 'gamma_dQ = lambda_dQ m / rms(v_d|v_d|)^2, lambda_dQ = '
                                    f'{self.rate_quadratic_drag:g} 1/s',
            'gamma.linear_drag': 'gamma_dL = lambda_dL m / rms(v_d)^2, lambda_dL = '
                                 f'{self.rate_linear_drag:g} 1/s',
            'gamma.buoyancy': 'gamma_b = k_p',
            'epsilon': f'eps = {self.epsilon_factor:g} omega_n (< omega_n for (33))',
        }


SECTION4 = DesignRule()
"""The rule of config/scenarios/section4.yaml."""


def design_gains(mass: Sequence[float] | np.ndarray, amplitude: Sequence[float] | np.ndarray,
                 period: Sequence[float] | np.ndarray, rule: DesignRule = SECTION4
                 ) -> dict[str, np.ndarray]:
    """The gains of ``rule`` per DOF: ``kp``, ``kd``, ``ki``, ``epsilon`` (D,) and ``gamma``
    (D, 4) in the order of Psi (mass, quadratic_drag, linear_drag, buoyancy).

    ``mass`` m [kg | kg m^2], and the reference x_d = A sin(2 pi t / P) that Gamma is scaled
    to: ``amplitude`` A [m | rad] > 0 and ``period`` P [s] > 0, (D,) each.
    """
    m = np.asarray(mass, dtype=float)
    a = np.asarray(amplitude, dtype=float)
    w = 2.0 * math.pi / np.asarray(period, dtype=float)
    if m.shape != a.shape or m.shape != w.shape or m.ndim != 1:
        raise ValueError('mass, amplitude and period need one value per DOF each')
    if np.any(m <= 0) or np.any(a <= 0) or np.any(w <= 0):
        raise ValueError('mass, amplitude and period must be > 0')
    on = rule.omega_n
    kp = m * on ** 2
    rms_acc = a * w ** 2 / math.sqrt(2.0)
    rms_vv = a ** 2 * w ** 2 * math.sqrt(3.0 / 8.0)
    rms_v = a * w / math.sqrt(2.0)
    gamma = np.stack([rule.rate_mass * m / rms_acc ** 2,
                      rule.rate_quadratic_drag * m / rms_vv ** 2,
                      rule.rate_linear_drag * m / rms_v ** 2,
                      kp], axis=-1)
    return {'kp': kp, 'kd': 2.0 * rule.zeta * on * m, 'ki': rule.ki_factor * m * on ** 3,
            'epsilon': np.full(m.shape, rule.epsilon_factor * on), 'gamma': gamma}


def gain_names() -> tuple[str, ...]:
    """The dotted controller parameter names of the gains :func:`design_gains` gives."""
    return ('kp', 'kd', 'ki', 'epsilon', *(f'gamma.{name}' for name in PARAM_NAMES))

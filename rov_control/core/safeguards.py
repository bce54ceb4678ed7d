"""Safeguards of the adaptive laws (25), (31), (34): projection, dead zone, sigma-modification,
and freezing the update while the thrusters saturate. All off by default (the paper's laws).

With e = dv + eps dx (eps = 0 for AEL and ANL) and the Euler step of the paper's law
Psi^+ = Psi^_k + T Gamma X e computed by :func:`rov_control.core.sampled_data.law_step`,

    frozen:      Psi^_{k+1} = Psi^_k  while the thrust command is clipped by the rate limit or
                 the saturation of :mod:`rov_sim.thrusters` (``freeze_when_saturated``);
    dead zone:   Psi^_{k+1} = Psi^_k  while |e| < e_0 (``dead_zone`` e_0 [m/s | rad/s]);
    sigma-mod.:  Psi^_{k+1} = Psi^+ - T sigma (Psi^_k - Psi^(0))    (leakage towards the prior
                 Psi^(0) at rate ``sigma`` [1/s]; Ioannou's sigma-modification for Psi^(0) = 0);
    projection:  Psi^_{k+1} = clip(Psi^_{k+1}, Psi_min, Psi_max) componentwise, with
                 m_min > 0 required, so m^ > 0 always; Psi^(0) is projected as well.

Sigma-modification trades a bias (an estimate pulled towards the prior by ~ sigma / (gamma X^2))
for boundedness: under measurement noise the plain update integrates the noise (for instance
b^' = gamma_b dv makes b^ a random walk once v is noisy), the leaky one does not.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from rov_control.core.laws import is_adaptive_code, Law
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.jit import jit
from rov_sim.params import PARAM_NAMES
from rov_sim.validation import check_keys, ConfigError, float_list

EANL = int(Law.EANL)
SAFEGUARD_KEYS = frozenset({'projection', 'dead_zone', 'sigma', 'freeze_when_saturated'})


@dataclass(frozen=True)
class SafeguardConfig:
    """Bounds ``psi_min``/``psi_max`` (D, 4) (+-inf: none), ``dead_zone`` e_0 and ``sigma``
    (D,), ``freeze_when_saturated``."""

    psi_min: np.ndarray
    psi_max: np.ndarray
    dead_zone: np.ndarray
    sigma: np.ndarray
    freeze_when_saturated: bool

    @property
    def active(self) -> bool:
        return bool(np.any(np.isfinite(self.psi_min)) or np.any(np.isfinite(self.psi_max))
                    or np.any(self.dead_zone > 0) or np.any(self.sigma > 0)
                    or self.freeze_when_saturated)

    @classmethod
    def off(cls, n: int) -> SafeguardConfig:
        return cls(np.full((n, 4), -np.inf), np.full((n, 4), np.inf), np.zeros(n), np.zeros(n),
                   False)


def _bounds(values: Any, path: str, n: int, default: float) -> np.ndarray:
    check_keys(values, set(PARAM_NAMES), path)
    table = np.full((n, 4), default)
    for p, name in enumerate(PARAM_NAMES):
        if name in values:
            table[:, p] = float_list(values[name], f'{path}.{name}', n, allow_inf=True)
    return table


def safeguards_from_mapping(values: Any, n: int, *, path: str = 'safeguards') -> SafeguardConfig:
    if values is None:
        return SafeguardConfig.off(n)
    check_keys(values, SAFEGUARD_KEYS, path)
    off = SafeguardConfig.off(n)
    lo, hi = off.psi_min, off.psi_max
    projection = values.get('projection')
    if projection is not None:
        key = f'{path}.projection'
        check_keys(projection, {'min', 'max'}, key)
        if not isinstance(projection.get('min'), dict) or 'mass' not in projection['min']:
            raise ConfigError(f'{key}.min.mass', 'missing (projection must keep m^ > 0)')
        lo = _bounds(projection['min'], f'{key}.min', n, -np.inf)
        hi = _bounds(projection.get('max', {}) or {}, f'{key}.max', n, np.inf)
        for i in range(n):
            if not lo[i, 0] > 0:
                raise ConfigError(f'{key}.min.mass[{i}]', f'must be > 0 (got {lo[i, 0]})')
            for p, name in enumerate(PARAM_NAMES):
                if not lo[i, p] <= hi[i, p]:
                    raise ConfigError(f'{key}.max.{name}[{i}]', f'must be >= min {lo[i, p]}')
    dead_zone = (float_list(values['dead_zone'], f'{path}.dead_zone', n, minimum=0.0)
                 if 'dead_zone' in values else off.dead_zone)
    sigma = (float_list(values['sigma'], f'{path}.sigma', n, minimum=0.0)
             if 'sigma' in values else off.sigma)
    freeze = values.get('freeze_when_saturated', False)
    if not isinstance(freeze, bool):
        raise ConfigError(f'{path}.freeze_when_saturated', f'must be true or false (got '
                          f'{freeze!r:.40})')
    return SafeguardConfig(lo, hi, dead_zone, sigma, freeze)


@jit
def guard_update(psi: FloatArray, psi_next: FloatArray, psi0: FloatArray, lo: FloatArray,
                 hi: FloatArray, dead_zone: float, sigma: float, freeze: bool, saturated: bool,
                 e: float, period: float) -> None:
    """Apply the safeguards to the Euler step psi -> psi_next in place (length-4 arrays)."""
    if (freeze and saturated) or abs(e) < dead_zone:
        for p in range(4):
            psi_next[p] = psi[p]
    elif sigma > 0.0:
        for p in range(4):
            psi_next[p] = psi_next[p] - period * sigma * (psi[p] - psi0[p])
    for p in range(4):
        if psi_next[p] < lo[p]:
            psi_next[p] = lo[p]
        elif psi_next[p] > hi[p]:
            psi_next[p] = hi[p]


def project(psi: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """Psi^ clipped to [lo, hi] (new array)."""
    return np.minimum(np.maximum(psi, lo), hi)


@jit
def guard_batch(law: IntArray, psi: FloatArray, psi_next: FloatArray, psi0: FloatArray,
                lo: FloatArray, hi: FloatArray, dead_zone: FloatArray, sigma: FloatArray,
                freeze: bool, saturated: BoolArray, dv: FloatArray, dx: FloatArray,
                eps: FloatArray, period: float) -> FloatArray:
    """:func:`guard_update` for the outputs of :func:`rov_control.core.sampled_data.control_batch`
    (arrays (B, D[, 4]); ``law`` codes, only AEL/ANL/eANL are guarded). Returns the new
    Psi^_{k+1}; the inputs are not modified (for the controller node)."""
    out = psi_next.copy()
    for i in range(psi.shape[0]):
        for j in range(psi.shape[1]):
            if is_adaptive_code(law[i, j]):
                e = dv[i, j] + (eps[i, j] * dx[i, j] if law[i, j] == EANL else 0.0)
                guard_update(psi[i, j], out[i, j], psi0[i, j], lo[i, j], hi[i, j],
                             dead_zone[i, j], sigma[i, j], freeze, saturated[i, j], e, period)
    return out

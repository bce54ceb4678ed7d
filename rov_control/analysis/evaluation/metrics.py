"""Tracking and effort metrics of one run, per DOF (pure numpy, no ROS).

Samples are taken at times t_k (s) and the thrust tau_k is held over [t_k, t_{k+1}) (zero-order
hold, docs/design.md), so every time average below weights sample k by dt_k = t_{k+1} - t_k (the
last sample by the median step). With e = dx [m | rad] or dv [m/s | rad/s]:

- RMS:             sqrt(sum e_k^2 dt_k / sum dt_k)
- max:             max_k |e_k|
- final window:    RMS and max of |e_k| over the last ``final_window`` seconds
- mean |tau|:      sum |tau_k| dt_k / sum dt_k                                [N | N m]
- integral tau^2:  sum tau_k^2 dt_k  (exact for the held thrust)              [N^2 s | N^2 m^2 s]
- saturation:      share of time with |tau_k| >= limit (when limits are given) [0..1]
- estimates:       Psi^ = [m, d_Q, d_L, b] at the end, and its drift rate over the final window,
                   the least-squares slope of Psi^(t) [unit/s] (0 once the estimates settle,
                   the claim lim Psi^' = 0 of Sections 3.4-3.6).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence, TYPE_CHECKING

import numpy as np

from rov_control.analysis.evaluation.loading import EvaluationError
from rov_sim.params import PARAM_NAMES

if TYPE_CHECKING:
    from rov_control.analysis.evaluation.loading import RunData

SCALAR_FIELDS = ('rms_dx', 'max_dx', 'final_rms_dx', 'final_max_dx', 'rms_dv', 'max_dv',
                 'final_rms_dv', 'final_max_dv', 'mean_abs_tau', 'int_tau2')
"""Per-DOF metrics, in table order."""


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run; every array has one entry per DOF (``(D,)``, estimates ``(D, 4)``).

    ``saturation`` is None without limits; ``final_psi`` / ``psi_drift`` are None without
    recorded estimates.
    """

    label: str
    law: str
    laws: tuple[str, ...]
    dof_names: tuple[str, ...]
    source: str
    duration: float
    samples: int
    final_window: float
    rms_dx: np.ndarray
    max_dx: np.ndarray
    final_rms_dx: np.ndarray
    final_max_dx: np.ndarray
    rms_dv: np.ndarray
    max_dv: np.ndarray
    final_rms_dv: np.ndarray
    final_max_dv: np.ndarray
    mean_abs_tau: np.ndarray
    int_tau2: np.ndarray
    saturation: np.ndarray | None
    final_psi: np.ndarray | None
    psi_drift: np.ndarray | None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: {label, law, ..., dofs: {name: {metric: value, estimates: {...}}}}."""
        dofs: dict[str, Any] = {}
        for j, name in enumerate(self.dof_names):
            row: dict[str, Any] = {'law': self.laws[j]}
            row.update({key: _num(getattr(self, key)[j]) for key in SCALAR_FIELDS})
            if self.saturation is not None:
                row['saturation'] = _num(self.saturation[j])
            if self.final_psi is not None and self.psi_drift is not None:
                row['final_estimates'] = {p: _num(self.final_psi[j, i])
                                          for i, p in enumerate(PARAM_NAMES)}
                row['estimate_drift_per_s'] = {p: _num(self.psi_drift[j, i])
                                               for i, p in enumerate(PARAM_NAMES)}
            dofs[name] = row
        return {'label': self.label, 'law': self.law, 'source': self.source,
                'duration_s': self.duration, 'samples': self.samples,
                'final_window_s': self.final_window, 'dofs': dofs}

    def rows(self) -> list[dict[str, Any]]:
        """Flat rows, one per DOF (for CSV)."""
        out = []
        for j, name in enumerate(self.dof_names):
            row: dict[str, Any] = {'bag': self.label, 'law': self.laws[j], 'dof': name,
                                   'source': self.source, 'duration_s': self.duration}
            row.update({key: _num(getattr(self, key)[j]) for key in SCALAR_FIELDS})
            row['saturation'] = _num(self.saturation[j]) if self.saturation is not None else ''
            for i, p in enumerate(PARAM_NAMES):
                row[f'final_{p}'] = (_num(self.final_psi[j, i])
                                     if self.final_psi is not None else '')
                row[f'drift_{p}_per_s'] = (_num(self.psi_drift[j, i])
                                           if self.psi_drift is not None else '')
            out.append(row)
        return out


def _num(value: Any) -> float | None:
    value = float(value)
    return value if np.isfinite(value) else None


def sample_weights(t: np.ndarray) -> np.ndarray:
    """dt_k = t_{k+1} - t_k [s] (the last one: the median step; 1 for a single sample)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return np.ones(t.size)
    dt = np.diff(t)
    return np.append(dt, np.median(dt))


def weighted_rms(e: np.ndarray, w: np.ndarray) -> np.ndarray:
    """sqrt(sum e_k^2 w_k / sum w_k) along axis 0, ignoring NaN samples per column."""
    e = np.asarray(e, dtype=float)
    ok = np.isfinite(e)
    w2 = np.where(ok, w[:, None], 0.0)
    total = w2.sum(axis=0)
    with np.errstate(invalid='ignore', divide='ignore'):
        return np.where(total > 0, np.sqrt((np.where(ok, e * e, 0.0) * w2).sum(axis=0) / total),
                        np.nan)


def abs_max(e: np.ndarray) -> np.ndarray:
    """max_k |e_k| along axis 0, ignoring NaN (NaN for an empty or all-NaN column)."""
    a = np.abs(np.asarray(e, dtype=float))
    if a.shape[0] == 0:
        return np.full(a.shape[1:], np.nan)
    return np.fmax.reduce(a, axis=0)


def drift_rate(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares slope dy/dt [unit/s] along axis 0 of ``y`` (..., any trailing shape)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 2:
        return np.zeros(y.shape[1:])
    tc = t - t.mean()
    denom = float(tc @ tc)
    if denom == 0.0:
        return np.zeros(y.shape[1:])
    yc = y - y.mean(axis=0)
    return np.tensordot(tc, yc, axes=(0, 0)) / denom


def tracking_metrics(t: np.ndarray, dx: np.ndarray, dv: np.ndarray, tau: np.ndarray, *,
                     final_window: float, tau_limits: Sequence[float] | None = None,
                     t_estimates: np.ndarray | None = None,
                     psi_hat: np.ndarray | None = None) -> dict[str, np.ndarray | None]:
    """The metrics of the module docstring as arrays (see :class:`RunMetrics` for the keys).

    Args:
        t: (N,) sample times [s], non-decreasing.
        dx, dv, tau: (N, D) errors and held thrust.
        final_window: length of the final window [s] (> 0; the whole run if longer).
        tau_limits: (D,) thrust limits [N | N m] (> 0; inf: none) for the saturation share.
        t_estimates, psi_hat: (M,) times and (M, D, 4) estimates, optional.

    """
    t = np.asarray(t, dtype=float)
    w = sample_weights(t)
    final = t >= t[-1] - final_window if t.size else np.zeros(0, dtype=bool)
    wf = w[final]
    tau = np.asarray(tau, dtype=float)
    out: dict[str, np.ndarray | None] = {
        'rms_dx': weighted_rms(dx, w), 'max_dx': abs_max(dx),
        'final_rms_dx': weighted_rms(dx[final], wf), 'final_max_dx': abs_max(dx[final]),
        'rms_dv': weighted_rms(dv, w), 'max_dv': abs_max(dv),
        'final_rms_dv': weighted_rms(dv[final], wf), 'final_max_dv': abs_max(dv[final]),
    }
    ok = np.isfinite(tau)
    wt = np.where(ok, w[:, None], 0.0)
    span = wt.sum(axis=0)
    with np.errstate(invalid='ignore', divide='ignore'):
        out['mean_abs_tau'] = np.where(span > 0, (np.abs(np.where(ok, tau, 0.0)) * wt)
                                       .sum(axis=0) / span, np.nan)
    out['int_tau2'] = np.where(span > 0, (np.where(ok, tau, 0.0) ** 2 * wt).sum(axis=0), np.nan)
    out['saturation'] = None
    if tau_limits is not None:
        limits = np.asarray(tau_limits, dtype=float)
        saturated = np.abs(np.where(ok, tau, 0.0)) >= limits * (1.0 - 1e-9)
        with np.errstate(invalid='ignore', divide='ignore'):
            out['saturation'] = np.where(span > 0, (saturated * wt).sum(axis=0) / span, np.nan)
    out['final_psi'] = out['psi_drift'] = None
    if psi_hat is not None and t_estimates is not None and len(t_estimates):
        te = np.asarray(t_estimates, dtype=float)
        out['final_psi'] = np.asarray(psi_hat[-1], dtype=float).copy()
        sel = te >= te[-1] - final_window
        out['psi_drift'] = drift_rate(te[sel], psi_hat[sel])
    return out


def evaluate_run(run: RunData, *, final_window: float = 60.0,
                 tau_limits: Sequence[float] | None = None) -> RunMetrics:
    """:func:`tracking_metrics` of a loaded bag, as a :class:`RunMetrics`."""
    if not final_window > 0:
        raise EvaluationError(f'final window must be > 0 s, got {final_window}')
    if tau_limits is not None and len(tau_limits) != len(run.dof_names):
        raise EvaluationError(f'{len(tau_limits)} thrust limits for DOFs {list(run.dof_names)}')
    values = tracking_metrics(run.t, run.dx, run.dv, run.tau, final_window=final_window,
                              tau_limits=tau_limits, t_estimates=run.t_estimates,
                              psi_hat=run.psi_hat)
    return RunMetrics(run.label, run.law, run.laws, run.dof_names, run.source, run.duration,
                      int(run.t.size), float(min(final_window, run.duration) or final_window),
                      **values)  # type: ignore[arg-type]


def evaluate_runs(runs: Sequence[RunData], **options: Any) -> list[RunMetrics]:
    return [evaluate_run(r, **options) for r in runs]

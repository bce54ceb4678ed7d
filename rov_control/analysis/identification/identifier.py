"""Identification of the decoupled plant (3)-(6) from recorded thrust and velocity (Section 2).

Per DOF i the plant is, in lumped form (5)-(6) (Table 2),

    v' = Phi^T f,   Phi = [alpha, beta, mu, nu] = [1/m, -d_Q/m, -d_L/m, -b/m],
                    f   = [tau, v|v|, v, 1]                                         (6)

Data: samples v_k [m/s | rad/s] at t_k = t_0 + k T and the thrust tau_k [N | N m] held over
[t_k, t_{k+1}) (zero-order hold, docs/design.md). Over one sample interval (6) integrates to

    v_{k+1} - v_k = Phi^T F_k,   F_k = int_{t_k}^{t_{k+1}} f dt
                 ~= [T tau_k, T (g_k + g_{k+1})/2, T (v_k + v_{k+1})/2, T],  g = v|v|  (*)

(trapezoid for the velocity terms, exact for the held thrust and the constant).

(a) :func:`adaptive_identify`, the paper's approach, a stable adaptive identifier [38]: an
    observer driven by the regressor,

        v^' = -a (v^ - v) + Phi^^T f,     Phi^^' = -G f (v^ - v),   a > 0, G = G^T > 0,

    for which V = (v^ - v)^2 / 2 + (Phi^ - Phi)^T G^-1 (Phi^ - Phi) / 2 has V' <= -a (v^ - v)^2
    (Lyapunov stable; Phi^ -> Phi under persistent excitation). By default (``regressor=
    'observer'``) f is evaluated at the observer's own velocity, f = [tau, v^|v^|, v^, 1]: then
    e' = -a e + (Phi^ - Phi)^T f(v^) + beta (g(v^) - g(v)) + mu (v^ - v), and the last two
    terms only add dissipation (beta, mu <= 0 and g = v|v| increasing), so V' <= -a e^2 still;
    but the measurement noise no longer enters the regressor, where it would correlate with the
    error and bias the estimates (by ~sigma^2 / E[v^2]: 10% of yaw d_Q at 1 deg/s).
    ``regressor='measured'`` uses f(v) of the measured velocity, literally (6). Discretised
    per sample with the interval regressor (*) (Heun predictor for v^_{k+1}), so that with
    Phi^ = Phi and v^ = v the observer reproduces the data (no discretisation bias):
    v^_{k+1} = v^_k - a T (e_k + e_{k+1}) / 2 + Phi^_k^T F_k, Phi^_{k+1} = Phi^_k - G F_k e_k,
    e_k = v^_k - v_k. The gain is normalised: G = lambda a R^-1, R = mean(f f^T), so that
    every parameter direction converges at about ``lambda`` [1/s] (v|v| and v are ~98%
    correlated over a sinusoid: a diagonal G would leave one direction orders of magnitude
    slower). Several passes over the data (the observer restarts at v^ = v at each), the gain
    divided by ``decay`` after each; the result is the mean of Phi^ over the last pass (it
    averages the noise-driven wander of Phi^).
(b) :func:`least_squares_identify`: batch least squares of the integrated form of (5) over
    windows of W samples, v_{k+W} - v_k = Phi^T sum_{j=k}^{k+W-1} F_j, for every k. Integrating
    instead of differentiating keeps velocity noise from being amplified: the left side's noise
    stays sigma sqrt(2) while its signal grows with the window.

:func:`model_error` is the paper's e_i = mean |v_model - v_p|: the identified model simulated
with the RK4 plant of :mod:`rov_sim.dynamics` (thrust held) on the recorded thrust from the
first recorded velocity, against the recorded velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from rov_sim.dynamics import hold_and_integrate
from rov_sim.jit import jit
from rov_sim.params import lumped_to_physical, PARAM_NAMES

LUMPED_NAMES = ('alpha', 'beta', 'mu', 'nu')


class IdentificationError(ValueError):
    """The data cannot identify a model: too few, non-finite or badly shaped samples, a bag
    without the topics, a method option out of range; the message says which."""


@dataclass(frozen=True)
class IdentificationResult:
    """Identified parameters of D DOFs by one method.

    Attributes:
        method: 'adaptive' or 'lsq'.
        dof_names: the DOFs.
        phi: (D, 4) lumped [alpha, beta, mu, nu] of (5), Table 2.
        psi: (D, 4) physical [m, d_Q, d_L, b] of (3) (NaN where alpha <= 0).
        error: (D,) e_i = mean |v_model - v_p| [m/s | rad/s].
        v_model: (N, D) simulated velocity of the identified model.
        history: (P, D, 4) Phi^ at the end of each pass (adaptive), else None.

    """

    method: str
    dof_names: tuple[str, ...]
    phi: np.ndarray
    psi: np.ndarray
    error: np.ndarray
    v_model: np.ndarray
    history: np.ndarray | None = None

    def as_dict(self) -> dict[str, object]:
        def num(value: float) -> float | None:
            return float(value) if np.isfinite(value) else None

        out: dict[str, object] = {}
        for j, name in enumerate(self.dof_names):
            out[name] = {
                'lumped': {k: num(self.phi[j, i]) for i, k in enumerate(LUMPED_NAMES)},
                'physical': {k: num(self.psi[j, i]) for i, k in enumerate(PARAM_NAMES)},
                'error': num(self.error[j]),
            }
        return {'method': self.method, 'dofs': out}


def interval_regressors(tau: np.ndarray, v: np.ndarray, period: float) -> np.ndarray:
    """F_k of (*) for k = 0..N-2: (N-1, D, 4) [N s, m^2/s, m, s] (linear DOFs)."""
    tau = np.asarray(tau, dtype=float)
    v = np.asarray(v, dtype=float)
    g = v * np.abs(v)
    f = np.empty((v.shape[0] - 1,) + v.shape[1:] + (4,))
    f[..., 0] = period * tau[:-1]
    f[..., 1] = 0.5 * period * (g[:-1] + g[1:])
    f[..., 2] = 0.5 * period * (v[:-1] + v[1:])
    f[..., 3] = period
    return f


def _check(tau: np.ndarray, v: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    tau = np.asarray(tau, dtype=float)
    v = np.asarray(v, dtype=float)
    if tau.shape != v.shape or tau.ndim != 2:
        raise IdentificationError(f'tau {tau.shape} and v {v.shape} must both be (N, D)')
    if tau.shape[0] < 10:
        raise IdentificationError(f'{tau.shape[0]} samples are too few to identify a model')
    if not (np.isfinite(tau).all() and np.isfinite(v).all()):
        raise IdentificationError('thrust and velocity must be finite')
    if not period > 0:
        raise IdentificationError(f'sample period must be > 0 s, got {period}')
    return tau, v


@jit
def _adaptive_pass(v, tau, fk, phi, gain, a, period, v_hat0, observer):
    """One pass of the discrete identifier for one DOF; returns (phi, mean phi over the pass).

    ``observer`` False: regressor F_k of the measured velocity (*). True: F_k of the observer
    state v^ (trapezoid over a Heun predictor of v^_{k+1}), which keeps measurement noise out
    of the regressor, so that it cannot correlate with the error e_k.
    """
    n = fk.shape[0]
    v_hat = v_hat0
    total = np.zeros(4)
    f = np.empty(4)
    for k in range(n):
        e = v_hat - v[k]
        if observer:
            g0 = v_hat * abs(v_hat)
            pred = v_hat - a * period * e + period * (
                phi[0] * tau[k] + phi[1] * g0 + phi[2] * v_hat + phi[3])
            e1 = pred - v[k + 1]
            f[0] = period * tau[k]
            f[1] = 0.5 * period * (g0 + pred * abs(pred))
            f[2] = 0.5 * period * (v_hat + pred)
            f[3] = period
            damp = 0.5 * (e + e1)
        else:
            for i in range(4):
                f[i] = fk[k, i]
            damp = e
        step_v = 0.0
        for i in range(4):
            step_v += phi[i] * f[i]
        v_hat = v_hat - a * period * damp + step_v
        for i in range(4):
            step = 0.0
            for j in range(4):
                step += gain[i, j] * f[j]
            phi[i] -= step * e
            total[i] += phi[i]
    return phi, total / n


def adaptive_identify(tau: np.ndarray, v: np.ndarray, period: float, *,
                      dof_names: Sequence[str], a: float = 2.0, rate: float = 0.5,
                      passes: int = 8, substeps: int = 10,
                      phi0: np.ndarray | None = None, decay: float = 2.0,
                      regressor: str = 'observer') -> IdentificationResult:
    """The stable adaptive identifier (a) of the module docstring, run over the data.

    Args:
        tau: (N, D) thrust held over each sample interval [N | N m].
        v: (N, D) measured velocity [m/s | rad/s].
        period: sample period T [s].
        dof_names: the D DOF names.
        a: observer gain a > 0 [1/s].
        rate: lambda [1/s], the convergence rate of the normalised gain G (first pass).
        passes: passes over the data (the gain halves after each).
        substeps: RK4 steps per sample of the model simulation for e_i.
        phi0: (D, 4) initial Phi^ (default zero: no prior knowledge).

    """
    tau, v = _check(tau, v, period)
    if regressor not in ('observer', 'measured'):
        raise IdentificationError(f"regressor must be 'observer' or 'measured', got {regressor!r}")
    if not a > 0 or not rate > 0 or passes < 1:
        raise IdentificationError('need a > 0, rate > 0 and passes >= 1')
    fk = interval_regressors(tau, v, period)
    d = v.shape[1]
    phi = np.zeros((d, 4)) if phi0 is None else np.array(phi0, dtype=float)
    history = np.empty((passes, d, 4))
    mean = phi.copy()
    for j in range(d):
        f = np.ascontiguousarray(fk[:, j])
        corr = f.T @ f / f.shape[0]
        gain0 = rate * a * period ** 2 * np.linalg.inv(corr)
        gain0 = 0.5 * (gain0 + gain0.T)
        p = phi[j].copy()
        vj = np.ascontiguousarray(v[:, j])
        for k in range(passes):
            # each pass restarts the observer on the first sample: v^(t_0) = v(t_0)
            p, mean_j = _adaptive_pass(vj, np.ascontiguousarray(tau[:, j]), f, p,
                                       gain0 / decay ** k, a, period, float(vj[0]),
                                       regressor == 'observer')
            history[k, j] = p
            mean[j] = mean_j
    psi = lumped_to_physical(mean)
    v_model = simulate_velocity(tau, v[0], psi, period, substeps)
    return IdentificationResult('adaptive', tuple(dof_names), mean, psi,
                                model_error(v_model, v), v_model, history)


def least_squares_identify(tau: np.ndarray, v: np.ndarray, period: float, *,
                           dof_names: Sequence[str], window: float = 1.0,
                           substeps: int = 10) -> IdentificationResult:
    """Batch least squares (b) of the module docstring over windows of ``window`` seconds."""
    tau, v = _check(tau, v, period)
    fk = interval_regressors(tau, v, period)
    w = int(max(1, min(round(window / period), fk.shape[0] // 4)))
    cum = np.concatenate([np.zeros((1,) + fk.shape[1:]), np.cumsum(fk, axis=0)])
    x = cum[w:] - cum[:-w]                      # (N-w, D, 4)
    y = v[w:] - v[:-w]                          # (N-w, D)
    d = v.shape[1]
    phi = np.empty((d, 4))
    for j in range(d):
        xj = x[:, j]
        scale = np.sqrt((xj ** 2).mean(axis=0))
        scale[scale == 0] = 1.0
        sol, *_ = np.linalg.lstsq(xj / scale, y[:, j], rcond=None)
        phi[j] = sol / scale
    psi = lumped_to_physical(phi)
    v_model = simulate_velocity(tau, v[0], psi, period, substeps)
    return IdentificationResult('lsq', tuple(dof_names), phi, psi, model_error(v_model, v),
                                v_model)


def simulate_velocity(tau: np.ndarray, v0: np.ndarray, psi: np.ndarray, period: float,
                      substeps: int = 10) -> np.ndarray:
    """v_model: the plant (4) with parameters ``psi`` (D, 4) driven by the held thrust.

    Integrated with :func:`rov_sim.dynamics.hold_and_integrate` (RK4, ``substeps`` per sample) from
    v_model(t_0) = ``v0``; returns (N, D) [m/s | rad/s] at the sample times (NaN if the model
    is not a valid plant, m <= 0).
    """
    tau = np.asarray(tau, dtype=float)
    psi = np.asarray(psi, dtype=float)
    n, d = tau.shape
    out = np.full((n, d), np.nan)
    valid = np.isfinite(psi).all(axis=1) & (psi[:, 0] > 0)
    if not valid.any():
        return out
    cols = np.nonzero(valid)[0]
    out[:, cols] = _simulate_kernel(np.ascontiguousarray(tau[:, cols]),
                                    np.asarray(v0, dtype=float)[cols].copy(),
                                    np.ascontiguousarray(psi[cols]), float(period),
                                    int(substeps))
    return out


@jit
def _simulate_kernel(tau, v0, psi, period, substeps):
    """Velocity of (4) per DOF: RK4, thrust held (``rov_sim.dynamics.hold_and_integrate``)."""
    n, d = tau.shape
    out = np.empty((n, d))
    for j in range(d):
        x, vel = 0.0, v0[j]
        out[0, j] = vel
        for k in range(n - 1):
            x, vel = hold_and_integrate(x, vel, tau[k, j], psi[j, 0], psi[j, 1], psi[j, 2],
                                        psi[j, 3], period, substeps)
            out[k + 1, j] = vel
    return out


def model_error(v_model: np.ndarray, v_measured: np.ndarray) -> np.ndarray:
    """The paper's e_i = mean |v_model - v_p| per DOF [m/s | rad/s] (Table 3, last column)."""
    return np.mean(np.abs(np.asarray(v_model) - np.asarray(v_measured)), axis=0)

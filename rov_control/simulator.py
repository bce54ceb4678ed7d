"""The offline simulator: a batch of scenarios run as one vectorised sampled-data computation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from rov_control.control_config import stack_controllers
from rov_control.sampled_data import METRICS, simulate_kernel
from rov_control.scenario import Scenario, ScenarioError

DIVERGENCE_LIMIT = 1.0e6


@dataclass(frozen=True)
class SimulationResult:
    """Records (M, B, D[, 4]) at times ``t`` (M,) and metrics (B, D) per name in METRICS.

    ``tau[k]`` is the thrust held over [t_k, t_k + T); ``psi_hat[k]`` the estimates used for it.
    """

    scenarios: tuple[Scenario, ...]
    t: np.ndarray
    x: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    dx: np.ndarray
    dv: np.ndarray
    psi_hat: np.ndarray
    reference: np.ndarray
    metrics: dict[str, np.ndarray]
    tau_applied: np.ndarray | None = None   # thrust after the thruster model (extended kernel)

    @property
    def diverged(self) -> np.ndarray:
        return self.metrics['diverged_at'] > 0

    def rms(self, name: str, final: bool = False) -> np.ndarray:
        key = f'final_sum_{name}2' if final else f'sum_{name}2'
        steps = self.metrics['final_steps'] if final else self.metrics['steps']
        return np.sqrt(self.metrics[key] / np.maximum(steps, 1))


def check_batch(scenarios: Sequence[Scenario]) -> None:
    """A batch shares DOFs, period, sub-steps and duration; say which run differs."""
    if not scenarios:
        raise ScenarioError('no scenario to run')
    first = scenarios[0]
    for s in scenarios[1:]:
        for attribute in ('dof_names', 'control_period', 'plant_substeps', 'n_steps'):
            if getattr(s, attribute) != getattr(first, attribute):
                raise ScenarioError(f'{s.label}: {attribute} differs from {first.label}; '
                                    'runs of one batch must share it')


def batch_arrays(scenarios: Sequence[Scenario]) -> dict[str, np.ndarray]:
    """The kernel's per-(run, DOF) arrays, contiguous float64/int64."""
    arrays = stack_controllers([s.controller for s in scenarios])
    plants = np.stack([s.plant.psi for s in scenarios])
    arrays.update(mass=plants[..., 0], d_q=plants[..., 1], d_l=plants[..., 2],
                  buoyancy=plants[..., 3],
                  x0=np.stack([s.initial_position for s in scenarios]),
                  v0=np.stack([s.initial_velocity for s in scenarios]))
    return {k: np.ascontiguousarray(v) for k, v in arrays.items()}


def _same(a: object, b: object) -> bool:
    """Equal references: same type and equal field arrays (dataclass == is ambiguous on arrays)."""
    if type(a) is not type(b):
        return False
    fields = getattr(a, '__dataclass_fields__', None)
    if fields is None:
        return a == b
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields)


def simulate(scenarios: Sequence[Scenario] | Scenario, *, record: bool = True,
             stride: int = 1, final_window: float | None = None,
             extended: bool | None = None) -> SimulationResult:
    """Simulate every scenario over its duration. ``final_window`` [s] defaults to the last 10%.

    Scenarios with options (thrusters, sensing, ...) run on the extended kernel of
    :mod:`rov_control.extended_kernel` (``extended=True`` forces it, ``False`` refuses options).
    """
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = tuple(scenarios)
    check_batch(scenarios)
    with_options = any(s.options is not None and s.options.active for s in scenarios)
    if extended is False and with_options:
        raise ScenarioError('these scenarios use options only the extended kernel runs')
    if extended or with_options:
        from rov_control.extended_kernel import simulate_extended
        return simulate_extended(scenarios, record=record, stride=stride,
                                 final_window=final_window)
    first = scenarios[0]
    n_steps = first.n_steps
    period = first.control_period
    t = np.arange(n_steps) * period
    arrays = batch_arrays(scenarios)
    ref = sample_references(scenarios, t)
    n_b, n_d = arrays['law'].shape
    n_rec = (n_steps + stride - 1) // stride if record else 0
    rec = {name: np.full((n_rec, n_b, n_d), np.nan) for name in ('x', 'v', 'tau', 'dx', 'dv')}
    rec_psi = np.full((n_rec, n_b, n_d, 4), np.nan)
    metrics = np.zeros((n_b, n_d, len(METRICS)))
    window = 0.1 * first.duration if final_window is None else final_window
    final_steps = int(min(n_steps, max(1, round(window / period))))
    simulate_kernel(arrays['law'], arrays['kp'], arrays['kd'], arrays['epsilon'],
                    arrays['gamma'], arrays['model'], arrays['psi_hat0'], arrays['mass'],
                    arrays['d_q'], arrays['d_l'], arrays['buoyancy'], arrays['x0'],
                    arrays['v0'], np.ascontiguousarray(first.is_angle), ref, period,
                    first.plant_substeps, stride, final_steps, DIVERGENCE_LIMIT,
                    rec['x'], rec['v'], rec['tau'], rec['dx'], rec['dv'], rec_psi, metrics)
    named = {name: metrics[..., c] for c, name in enumerate(METRICS)}
    named['final_steps'] = np.minimum(named['steps'], final_steps)
    return SimulationResult(scenarios, t[::stride][:n_rec], rec['x'], rec['v'], rec['tau'],
                            rec['dx'], rec['dv'], rec_psi,
                            ref[::stride][:n_rec] if record else ref[:0], named)


def sample_references(scenarios: Sequence[Scenario], t: np.ndarray) -> np.ndarray:
    """(N, R, D, 3) with R = 1 when every run shares one reference, else R = B."""
    first = scenarios[0].reference
    if all(s.reference is first or _same(s.reference, first) for s in scenarios):
        return np.ascontiguousarray(first.sample(t)[:, None])
    return np.ascontiguousarray(np.stack([s.reference.sample(t) for s in scenarios], axis=1))

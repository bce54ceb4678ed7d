"""The offline simulator: a batch of scenarios run as one vectorised sampled-data computation."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any, Mapping, Sequence

import numpy as np

from rov_control.core.config import stack_controllers
from rov_control.core.loop_arrays import Controller, Loop, Safeguards, Thrusters
from rov_control.batch.kernel import simulate_kernel
from rov_control.batch.kernel_types import (Disturbance, Kinematics, Plant, Records, Reference,
                                            Sensing, Stops, Streams, Timing)
from rov_control.batch.lanes_kernel import eligible, simulate_lanes_kernel
from rov_control.batch.steps import ALL_METRICS
from rov_control.batch.scenario_options import option_arrays, ScenarioOptions
from rov_control.batch.scenario import Scenario, ScenarioError

DIVERGENCE_LIMIT = 1.0e6


@dataclass(frozen=True)
class SimulationResult:
    """Records (M, B, D[, 4]) at times ``t`` (M,) and metrics (B, D) per name in
    :data:`rov_control.batch.steps.ALL_METRICS` (plus ``final_steps``).

    ``tau[k]`` is the commanded thrust of sample k and ``tau_applied[k]`` what the thrusters
    apply at t_k (equal without a thruster model); ``psi_hat[k]`` the estimates used for tau_k.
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
    tau_applied: np.ndarray

    @property
    def diverged(self) -> np.ndarray:
        return np.asarray(self.metrics['diverged_at'] > 0)

    def rms(self, name: str, final: bool = False) -> np.ndarray:
        key = f'final_sum_{name}2' if final else f'sum_{name}2'
        steps = self.metrics['final_steps'] if final else self.metrics['steps']
        return np.asarray(np.sqrt(self.metrics[key] / np.maximum(steps, 1)))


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
                  v0=np.stack([s.initial_velocity for s in scenarios]),
                  plant_axes=np.array([s.plant_axes for s in scenarios], dtype=np.int64),
                  error_axes=np.array([s.error_axes for s in scenarios], dtype=np.int64))
    return {k: np.ascontiguousarray(v) for k, v in arrays.items()}


def scenario_arrays(scenarios: Sequence[Scenario], *, error_limit: float = math.inf
                    ) -> dict[str, np.ndarray]:
    """Plant, controller and option arrays of a batch of scenarios."""
    arrays = batch_arrays(scenarios)
    first = scenarios[0]
    n = len(first.dof_names)
    options = [s.options if s.options is not None else ScenarioOptions.off(n)
               for s in scenarios]
    arrays.update(option_arrays(options, first.control_period))
    arrays['error_limit'] = np.full(arrays['law'].shape, float(error_limit))
    return arrays


def _group(group: Any, arrays: Mapping[str, np.ndarray]) -> Any:
    """The kernel argument ``group`` of the dict of arrays, its fields contiguous."""
    return group(*(np.ascontiguousarray(arrays[name]) for name in group._fields))


def kernel_groups(arrays: Mapping[str, np.ndarray], period: float, divergence: float
                  ) -> tuple[Loop, tuple[Sensing, Disturbance, Streams, Stops]]:
    """The kernels' Loop (no command limit: inf) and (sensing, disturbance, streams, stops)
    of a dict of arrays."""
    loop = Loop(_group(Controller, arrays), _group(Thrusters, arrays),
                _group(Safeguards, arrays), np.full(arrays['law'].shape, math.inf), period)
    return loop, (_group(Sensing, arrays), _group(Disturbance, arrays),
                  _group(Streams, arrays),
                  Stops(divergence, np.ascontiguousarray(arrays['error_limit'])))


def run_arrays(arrays: Mapping[str, np.ndarray], ref: np.ndarray, is_angle: np.ndarray, *,
               period: float, substeps: int, final_steps: int, divergence: float,
               record: bool = False, stride: int = 1, lanes: bool = True
               ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Run the kernels on prepared arrays; returns (records, named metrics).

    The kernel is :func:`rov_control.batch.kernel.simulate_kernel`. Runs in which neither the
    plant nor the errors rotate with the heading (``plant_axes`` and ``error_axes`` (B, 3) all
    -1, or absent) run their RK4 sub-steps in SIMD lanes
    (:mod:`rov_control.batch.lanes_kernel`, the same numbers; ``lanes=False``: not) where
    :func:`rov_control.batch.lanes_kernel.eligible` says.
    """
    n_b, n_d = arrays['law'].shape
    n_steps = ref.shape[0]
    n_rec = (n_steps + stride - 1) // stride if record else 0
    records = Records(**{name: np.full((n_rec, n_b, n_d, 4) if name == 'psi_hat'
                                       else (n_rec, n_b, n_d), np.nan)
                         for name in Records._fields})
    metrics = np.zeros((n_b, n_d, len(ALL_METRICS)))
    no_axes = np.full((n_b, 3), -1, dtype=np.int64)
    axes = Kinematics(np.asarray(arrays.get('plant_axes', no_axes), dtype=np.int64),
                      np.asarray(arrays.get('error_axes', no_axes), dtype=np.int64))
    decoupled = not np.any((axes.plant_axes[:, 0] >= 0) | (axes.error_axes[:, 0] >= 0))
    timing = Timing(period, substeps, stride, final_steps)
    reference = Reference(np.ascontiguousarray(ref), np.ascontiguousarray(is_angle))
    loop, groups = kernel_groups(arrays, period, divergence)
    if decoupled and lanes and eligible(loop.thrusters, groups[0], groups[1], loop.safeguards,
                                        substeps):
        simulate_lanes_kernel(loop, _group(Plant, arrays), reference, timing, *groups, records,
                              metrics)
    else:
        simulate_kernel(loop, _group(Plant, arrays), reference,
                        Kinematics(*(np.ascontiguousarray(a) for a in axes)), timing, *groups,
                        records, metrics)
    named = {name: metrics[..., c] for c, name in enumerate(ALL_METRICS)}
    named['final_steps'] = np.minimum(named['steps'], final_steps)
    return records._asdict(), named


def same_reference(a: object, b: object) -> bool:
    """Equal references: same type and equal field arrays (dataclass == is ambiguous on arrays)."""
    if type(a) is not type(b):
        return False
    fields = getattr(a, '__dataclass_fields__', None)
    if fields is None:
        return a == b
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in fields)


def simulate(scenarios: Sequence[Scenario] | Scenario, *, record: bool = True,
             stride: int = 1, final_window: float | None = None,
             error_limit: float = math.inf,
             divergence: float = DIVERGENCE_LIMIT) -> SimulationResult:
    """Simulate every scenario over its duration as one batch of the compiled kernel.

    ``final_window`` [s] defaults to the last 10%; a loop whose |x| or |v| exceeds
    ``divergence``, or whose true position error exceeds ``error_limit``, stops and is marked
    diverged (``metrics['diverged_at']``).
    """
    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = tuple(scenarios)
    check_batch(scenarios)
    first = scenarios[0]
    n_steps = first.n_steps
    period = first.control_period
    t = np.arange(n_steps) * period
    ref = sample_references(scenarios, t)
    window = 0.1 * first.duration if final_window is None else final_window
    final_steps = int(min(n_steps, max(1, round(window / period))))
    rec, metrics = run_arrays(
        scenario_arrays(scenarios, error_limit=error_limit), ref, first.is_angle,
        period=period, substeps=first.plant_substeps, final_steps=final_steps,
        divergence=divergence, record=record, stride=stride)
    n_rec = rec['x'].shape[0]
    return SimulationResult(scenarios, t[::stride][:n_rec], rec['x'], rec['v'], rec['tau'],
                            rec['dx'], rec['dv'], rec['psi_hat'],
                            ref[::stride][:n_rec] if record else ref[:0], metrics,
                            rec['tau_applied'])


def sample_references(scenarios: Sequence[Scenario], t: np.ndarray) -> np.ndarray:
    """(N, R, D, 3) with R = 1 when every run shares one reference, else R = B."""
    first = scenarios[0].reference
    if all(s.reference is first or same_reference(s.reference, first) for s in scenarios):
        return np.ascontiguousarray(first.sample(t)[:, None])
    return np.ascontiguousarray(np.stack([s.reference.sample(t) for s in scenarios], axis=1))

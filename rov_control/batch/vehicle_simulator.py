"""The offline simulator of the coupled vehicle: a batch of vehicle scenarios, one compiled call.

Scenarios -> arrays (the controllers stacked as for the other kernels, the vehicle's rigid body
and thruster bank, the allocation's T⁺) -> :func:`rov_control.batch.vehicle_kernel.
simulate_vehicle_kernel` -> :class:`VehicleResult` (records and metrics), which
:mod:`rov_control.bag.export` writes as bags.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from rov_control.batch.scenario import ScenarioError
from rov_control.batch.simulator import DIVERGENCE_LIMIT, kernel_groups, same_reference
from rov_control.batch.steps import ALL_METRICS
from rov_control.batch.vehicle_kernel import (new_metrics, new_records, RUN_METRICS,
                                              simulate_vehicle_kernel, THRUSTER_METRICS,
                                              VehicleTiming)
from rov_control.batch.vehicle_scenario import VehicleScenario
from rov_control.core import allocation as alloc
from rov_control.core.config import stack_controllers
from rov_control.core.loop_arrays import no_safeguards, no_thrusters
from rov_sim.t200 import pwm_from_thrust_array
from rov_sim.vehicle import bank_curve, body_arrays, thruster_arrays, Vehicle


@dataclass(frozen=True)
class VehicleResult:
    """Records (M, B, ...) at times ``t`` (M,) (fields of :class:`rov_control.batch.
    vehicle_kernel.VehicleRecords`) and the metrics: per DOF (B, 6) by the names of
    :data:`rov_control.batch.steps.ALL_METRICS` (plus ``final_steps``), per run (B,) by
    :data:`~rov_control.batch.vehicle_kernel.RUN_METRICS`, per thruster (B, n) by
    :data:`~rov_control.batch.vehicle_kernel.THRUSTER_METRICS`."""

    scenarios: tuple[VehicleScenario, ...]
    t: np.ndarray
    records: dict[str, np.ndarray]
    reference: np.ndarray              # (M, 4, 3)
    metrics: dict[str, np.ndarray]
    run_metrics: dict[str, np.ndarray]
    thruster_metrics: dict[str, np.ndarray]

    @property
    def diverged(self) -> np.ndarray:
        return np.asarray(self.metrics['diverged_at'][:, 0] > 0)

    def rms(self, name: str, final: bool = False) -> np.ndarray:
        """(B, 6) the rms of dx or dv (``final``: over the final window)."""
        key = f'final_sum_{name}2' if final else f'sum_{name}2'
        steps = self.metrics['final_steps'] if final else self.metrics['steps']
        return np.asarray(np.sqrt(self.metrics[key] / np.maximum(steps, 1)))


def check_vehicle_batch(scenarios: Sequence[VehicleScenario]) -> None:
    """A batch shares the vehicle, its failed thrusters, the allocation and the reference's
    timing (each run has its own initial state, controller and current); say which run
    differs."""
    if not scenarios:
        raise ScenarioError('no scenario to run')
    first = scenarios[0]
    for s in scenarios[1:]:
        for attribute in ('vehicle_file', 'control_period', 'plant_substeps', 'n_steps',
                          'allocation'):
            if getattr(s, attribute) != getattr(first, attribute):
                raise ScenarioError(f'{s.label}: {attribute} differs from {first.label}; '
                                    'runs of one batch must share it')
        if not np.array_equal(s.failed, first.failed):
            raise ScenarioError(f'{s.label}: failed differs from {first.label}; runs of one '
                                'batch must share it')


def allocation_arrays(scenario: VehicleScenario) -> alloc.Allocation:
    """T from the thrusters' positions and directions with the failed columns zero, the T⁺ of
    the healthy ones (:func:`rov_control.core.allocation.pseudo_inverse`), the limits."""
    bank = thruster_arrays(scenario.vehicle)
    return alloc.allocation_arrays(
        bank.T, bank.f_min, bank.f_max, scenario.failed,
        alloc.method_from_name(scenario.allocation) == alloc.Method.SCALED)


def thruster_pwm(vehicle: Vehicle, f: np.ndarray) -> np.ndarray:
    """The PWM [us] (same shape as f) that gives each thrust f [N] on the vehicle's thrust
    curve (:func:`rov_sim.t200.pwm_from_thrust`): what an ESC would be sent."""
    curve = bank_curve(thruster_arrays(vehicle))
    flat = np.ascontiguousarray(f, dtype=float).reshape(-1)
    out = np.empty_like(flat)
    pwm_from_thrust_array(curve, flat, out)
    return out.reshape(np.shape(f))


def initial_states(scenarios: Sequence[VehicleScenario], n_th: int) -> np.ndarray:
    """(B, 13 + n) [p, q, ν, f]: at rest thrust zero."""
    return np.ascontiguousarray(np.stack([np.concatenate(
        [s.initial_position, s.initial_attitude, s.initial_velocity, np.zeros(n_th)])
        for s in scenarios]))


def simulate_vehicle(scenarios: Sequence[VehicleScenario] | VehicleScenario, *,
                     record: bool = True, stride: int = 1, final_window: float | None = None,
                     divergence: float = DIVERGENCE_LIMIT) -> VehicleResult:
    """Simulate every scenario over its duration as one batch of the compiled kernel;
    ``final_window`` [s] defaults to the last 10 %."""
    if isinstance(scenarios, VehicleScenario):
        scenarios = [scenarios]
    scenarios = tuple(scenarios)
    check_vehicle_batch(scenarios)
    first = scenarios[0]
    for s in scenarios[1:]:
        if not same_reference(s.reference, first.reference):
            raise ScenarioError(f'{s.label}: the reference differs from {first.label}; runs '
                                'of one batch share it')
    n_steps, period = first.n_steps, first.control_period
    t = np.arange(n_steps) * period
    ref = np.ascontiguousarray(first.reference.sample(t))
    window = 0.1 * first.duration if final_window is None else final_window
    final_steps = int(min(n_steps, max(1, round(window / period))))
    allocation = allocation_arrays(first)
    n_th = allocation.t.shape[1]
    body = body_arrays(first.vehicle)
    bank = thruster_arrays(first.vehicle)
    if np.any(first.failed):
        bank = bank._replace(failed=np.ascontiguousarray(first.failed))
    arrays = stack_controllers([s.controller for s in scenarios])
    shape = arrays['law'].shape
    arrays.update({k: v for k, v in zip(('limit', 'rate_step', 'lag', 'band'),
                                        no_thrusters(shape))})
    arrays.update({k: v for k, v in zip(('psi_lo', 'psi_hi', 'dead_zone', 'leak', 'freeze'),
                                        no_safeguards(shape))})
    arrays.update({'sigma_x': np.zeros(shape), 'sigma_v': np.zeros(shape),
                   'delay': np.zeros(shape[0], np.int64), 'vel_gain': np.full(shape, -1.0),
                   'current': np.zeros(shape), 'gm_sigma': np.zeros(shape),
                   'gm_decay': np.zeros(shape), 'seed': np.zeros(shape[0], np.int64),
                   'stream': np.zeros(shape[0], np.int64),
                   'error_limit': np.full(shape, math.inf)})
    loop, _ = kernel_groups(arrays, period, divergence)
    n_rec = (n_steps + stride - 1) // stride if record else 0
    records = new_records(n_rec, len(scenarios), n_th)
    metrics = new_metrics(len(scenarios), n_th)
    timing = VehicleTiming(period, first.plant_substeps, stride, final_steps, divergence)
    simulate_vehicle_kernel(loop, body, bank, allocation, ref, initial_states(scenarios, n_th),
                            np.ascontiguousarray(np.stack([s.current for s in scenarios]),
                                                 dtype=float), timing, records, metrics)
    named = {name: metrics.dofs[..., c] for c, name in enumerate(ALL_METRICS)}
    named['final_steps'] = np.minimum(named['steps'], final_steps)
    return VehicleResult(
        scenarios, t[::stride][:n_rec], records._asdict(),
        ref[::stride][:n_rec] if record else ref[:0], named,
        {name: metrics.runs[:, c] for c, name in enumerate(RUN_METRICS)},
        {name: metrics.thrusters[..., c] for c, name in enumerate(THRUSTER_METRICS)})

"""The SIMD-lanes kernel gives every run the numbers of the scalar kernel, bit for bit (issue 13
asks for 1e-12 relative), metrics and records, for the seven laws, a yaw DOF, the options it
serves (sensor noise, constant and Gauss-Markov current, dead band, rate limit, saturation,
safeguards), runs that diverge, shared and per-run references, blocks that hold the runs of
two DOFs, a batch that is not a whole number of blocks and a single run (one block of its
DOFs)."""

from __future__ import annotations

import numpy as np
import pytest

from rov_control.analysis.robustness import (_reference, base_scales, batch, level_document,
                                             load_robustness)
from rov_control.core.laws import LAW_KEYS
from rov_control.core.paths import config_dir
from rov_control.batch.steps import ALL_METRICS
from rov_control.core.loop_arrays import Safeguards, Thrusters
from rov_control.batch.kernel_types import (Disturbance, Plant, Records, Reference, Sensing,
                                            Timing)
from rov_control.batch.lanes_kernel import eligible, LANES, simulate_lanes_kernel
from rov_control.batch.scenario import scenarios_from_document
from rov_control.batch.simulator import _group, DIVERGENCE_LIMIT, kernel_groups, run_arrays

RUNS = 10            # x 7 laws = 70 runs: one block of LANES and one of 6


def study_batch(family: str, level: float, guarded: bool, substeps: int = 2,
                duration: float = 20.0) -> tuple[dict[str, np.ndarray], np.ndarray, dict]:
    """The arrays, reference and timing of one batch of the robustness study."""
    cfg = load_robustness(config_dir() / 'scenarios' / 'robustness.yaml').with_(
        runs=RUNS, duration=duration, plant_substeps=substeps)
    scales = base_scales(cfg)
    scenarios = scenarios_from_document(level_document(cfg, scales, family, level, guarded),
                                        base_dir=cfg.base_dir)
    first = scenarios[0]
    timing = dict(period=first.control_period, substeps=substeps,
                  final_steps=max(1, first.n_steps // 10), divergence=DIVERGENCE_LIMIT)
    return batch(cfg, scenarios, scales), _reference(first), dict(timing, angle=first.is_angle)


def both(arrays: dict[str, np.ndarray], ref: np.ndarray, timing: dict, record: bool = False
         ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """The metrics (and, with ``record``, the records under 'records.*') of both kernels."""
    kw = {k: v for k, v in timing.items() if k != 'angle'}
    out = []
    for lanes in (False, True):
        records, metrics = run_arrays(arrays, ref, timing['angle'], lanes=lanes, record=record,
                                      stride=3, **kw)
        out.append({**metrics, **{f'records.{k}': r for k, r in records.items() if record}})
    return out[0], out[1]


def assert_same(scalar: dict[str, np.ndarray], lanes: dict[str, np.ndarray]) -> None:
    assert scalar.keys() == lanes.keys()
    for name in scalar:
        assert np.array_equal(scalar[name], lanes[name], equal_nan=True), name


def lanes_metrics(arrays: dict[str, np.ndarray], ref: np.ndarray, timing: dict) -> np.ndarray:
    """The lanes kernel called directly (no routing)."""
    metrics = np.zeros(arrays['law'].shape + (len(ALL_METRICS),))
    loop, groups = kernel_groups(arrays, timing['period'], timing['divergence'])
    shape = arrays['law'].shape
    no_records = Records(*(np.empty((0,) + shape + ((4,) if name == 'psi_hat' else ()))
                           for name in Records._fields))
    simulate_lanes_kernel(
        loop, _group(Plant, arrays),
        Reference(np.ascontiguousarray(ref), np.ascontiguousarray(timing['angle'])),
        Timing(timing['period'], timing['substeps'], 1, timing['final_steps']), *groups,
        no_records, metrics)
    return metrics


@pytest.mark.parametrize('family, level, guarded', [
    ('noise', 0.01, False), ('noise', 0.01, True), ('saturation', 0.8, True),
    ('model_error', 2.0, False)])
def test_lanes_equal_the_scalar_kernel_for_every_law_and_option(family, level, guarded):
    arrays, ref, timing = study_batch(family, level, guarded)
    assert arrays['law'].shape[0] == len(LAW_KEYS) * RUNS > LANES
    assert sorted(set(arrays['law'][:, 0])) == list(range(len(LAW_KEYS)))
    assert timing['angle'].any()                       # yaw: the wrapped error
    assert arrays['gm_sigma'].any()                    # the background current
    assert eligible(_group(Thrusters, arrays), _group(Sensing, arrays),
                    _group(Disturbance, arrays), _group(Safeguards, arrays), 2)
    scalar, lanes = both(arrays, ref, timing, record=family != 'noise')
    assert_same(scalar, lanes)
    if family == 'model_error':                        # runs that stop early are served too
        assert 0 < np.count_nonzero(scalar['diverged_at']) < scalar['diverged_at'].size


def test_per_run_references_and_the_paper_s_setting_without_options():
    arrays, ref, timing = study_batch('noise', 0.0, False, substeps=10, duration=10.0)
    for name in ('gm_sigma', 'current'):
        arrays[name] = np.zeros_like(arrays[name])
    n_b = arrays['law'].shape[0]
    scale = 1.0 + 0.01 * np.arange(n_b)[None, :, None, None]
    per_run = np.ascontiguousarray(np.repeat(ref, n_b, axis=1) * scale)   # R = B
    for reference in (ref, per_run):
        scalar, lanes = both(arrays, reference, timing, record=True)
        assert_same(scalar, lanes)
        assert np.all(scalar['steps'] == ref.shape[0])
    one = {k: a[:1] if np.ndim(a) and len(a) == n_b else a for k, a in arrays.items()}
    assert one['law'].shape[1] < LANES                 # a block of one run's DOFs
    scalar, lanes = both(one, per_run[:, :1], timing, record=True)
    assert_same(scalar, lanes)


def test_the_comparison_sees_what_the_lanes_kernel_does_not_serve():
    """A thruster lag is not modelled in lanes: called directly on such a batch the lanes
    kernel gives other numbers; the routing sends it, and a measurement delay, to the scalar
    kernel."""
    arrays, ref, timing = study_batch('noise', 0.0, False)
    delayed = dict(arrays, delay=np.full_like(arrays['delay'], 3))
    groups = (_group(Thrusters, delayed), _group(Sensing, delayed),
              _group(Disturbance, delayed), _group(Safeguards, delayed))
    assert not eligible(*groups, 2)
    lagged = _group(Thrusters, dict(arrays, lag=np.full_like(arrays['lag'], 0.1)))
    assert not eligible(lagged, *groups[1:], 2)
    scalar, routed = both(delayed, ref, timing)
    assert_same(scalar, routed)
    lag = dict(arrays, lag=np.full_like(arrays['lag'], 0.1))
    scalar, routed = both(lag, ref, timing)
    assert_same(scalar, routed)
    direct = lanes_metrics(lag, ref, timing)
    assert not np.array_equal(direct[..., ALL_METRICS.index('sum_dx2')], scalar['sum_dx2'])


def test_options_with_a_single_substep_stay_in_the_scalar_kernel():
    arrays, _, _ = study_batch('saturation', 0.8, True, substeps=1)
    groups = (_group(Thrusters, arrays), _group(Sensing, arrays),
              _group(Disturbance, arrays), _group(Safeguards, arrays))
    assert not eligible(*groups, 1)
    assert eligible(*groups, 2)
    plain = dict(arrays)
    for name in ('gm_sigma', 'current', 'dead_zone', 'leak'):
        plain[name] = np.zeros_like(plain[name])
    plain['limit'] = np.full_like(plain['limit'], np.inf)
    plain['freeze'] = np.zeros_like(plain['freeze'])
    for name in ('psi_lo', 'psi_hi'):
        plain[name] = np.full_like(plain[name], -np.inf if name == 'psi_lo' else np.inf)
    plain_groups = (_group(Thrusters, plain), _group(Sensing, plain),
                    _group(Disturbance, plain), _group(Safeguards, plain))
    assert eligible(*plain_groups, 1)

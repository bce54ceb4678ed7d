"""The realtime plant's latency statistics (rov_control.ros.latency), against numpy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rov_control.ros.latency import LatencyHistogram


def _filled(samples: np.ndarray, **kwargs: int) -> LatencyHistogram:
    histogram = LatencyHistogram(**kwargs)
    for us in samples:
        histogram.add(float(us))
    return histogram


@pytest.mark.parametrize('q', [1, 50, 90, 99, 99.9, 100])
def test_percentiles_are_within_half_a_bin_of_the_nearest_rank(q):
    rng = np.random.default_rng(7)
    samples = np.concatenate([rng.gamma(4.0, 80.0, 20_000), rng.uniform(1e3, 9e3, 200)])
    histogram = _filled(samples)
    exact = np.percentile(samples, q, method='inverted_cdf')
    assert abs(histogram.percentile(q) - exact) <= 0.5
    assert histogram.max == samples.max() and histogram.count == len(samples)


def test_samples_beyond_the_span_are_kept_exactly():
    samples = np.array([100.0] * 90 + [50_000.0, 70_000.0, 90_000.0] * 3 + [1e6])
    histogram = _filled(samples, span_us=1_000)
    assert histogram.percentile(50) == 100.5
    assert histogram.percentile(99) == np.percentile(samples, 99, method='inverted_cdf')
    assert histogram.percentile(100) == histogram.max == 1e6


def test_negative_and_empty_and_reset():
    histogram = LatencyHistogram()
    assert math.isnan(histogram.percentile(50))
    histogram.add(-3.0)                   # a clock step: counted in the first bin
    assert histogram.percentile(50) == 0.5 and histogram.count == 1
    histogram.reset()
    assert histogram.count == 0 and math.isnan(histogram.percentile(99))


def test_a_node_spins_with_its_startup_objects_frozen(ros_session):
    """run_node exempts what exists once the node is built from the collector (a full
    collection of it took ~40 ms, i.e. 40 cycles of a 1 kHz loop): the node spins with those
    objects frozen, and only what the loop allocates afterwards is walked."""
    import gc

    from rclpy.node import Node

    from rov_control.ros.params import run_node

    frozen: list[int] = []
    gc.unfreeze()
    try:
        assert gc.get_freeze_count() == 0
        status = run_node('gc_probe', lambda context: Node('gc_probe', context=context), [],
                          spin=lambda node, loop: frozen.append(gc.get_freeze_count()))
    finally:
        gc.unfreeze()
    assert status == 0 and frozen and frozen[0] > 10_000

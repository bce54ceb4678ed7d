"""Offline evaluation of recorded or simulated runs: load a bag, compute metrics, draw figures.

Pure numpy (and matplotlib for :mod:`.plots`); no ROS. Reusable by ``rov evaluate`` and by
``rov study``::

    runs = load_runs(paths)                       # loading.py
    metrics = [evaluate_run(r) for r in runs]     # metrics.py
    figures = write_figures(runs, out_dir)        # plots.py
"""

from __future__ import annotations

from rov_control.analysis.evaluation.loading import (
    EvaluationError,
    load_run,
    load_runs,
    RunData,
    TopicNames,
)
from rov_control.analysis.evaluation.metrics import (
    evaluate_run,
    evaluate_runs,
    RunMetrics,
    SCALAR_FIELDS,
    tracking_metrics,
)

__all__ = ['EvaluationError', 'RunData', 'RunMetrics', 'SCALAR_FIELDS', 'TopicNames',
           'evaluate_run', 'evaluate_runs', 'load_run', 'load_runs', 'tracking_metrics']

"""Batches of the compiled kernel as units of work, and the runners that execute them.

A :class:`BatchTask` is one call of :func:`rov_control.sim.simulator.run_arrays` that returns
metrics only (no records): what a Monte Carlo study or a gain search evaluates. Its rows (runs)
are independent: every random stream is indexed by the run's ``stream`` array, never by its
position, so :func:`split` into row chunks and :func:`join` of their metrics give the numbers of
the whole batch bit for bit. That is what lets a runner spread a study over processes or
machines without changing a result.

A runner maps tasks to metrics in order. :class:`LocalRunner` runs them here, one after the
other (the compiled kernel uses one core per call).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np

from rov_control.sim.simulator import run_arrays

Metrics = dict[str, np.ndarray]
"""Named metric arrays of a batch, (B, D) each (:data:`rov_control.sim.kernel.ALL_METRICS`)."""


@dataclass(frozen=True)
class BatchTask:
    """The arguments of one metrics-only :func:`run_arrays` call.

    ``arrays``: the kernel arrays, first axis B (runs) for the per-run ones; ``ref``: the
    sampled reference (N, R, D, 3), R = 1 (shared) or B; ``period`` [s]; ``final_steps``: the
    control steps of the final window; ``divergence``: the |x|, |v| bound of a loop.
    """

    arrays: Mapping[str, np.ndarray]
    ref: np.ndarray
    is_angle: np.ndarray
    period: float
    substeps: int
    final_steps: int
    divergence: float

    @property
    def runs(self) -> int:
        return int(self.arrays['law'].shape[0])

    @property
    def dof_steps(self) -> int:
        """Runs x DOFs x control steps: the work of the task."""
        n_b, n_d = self.arrays['law'].shape
        return int(n_b * n_d * self.ref.shape[0])


def run_task(task: BatchTask) -> Metrics:
    """The metrics of ``task`` (runs in this process)."""
    _, metrics = run_arrays(task.arrays, task.ref, task.is_angle, period=task.period,
                            substeps=task.substeps, final_steps=task.final_steps,
                            divergence=task.divergence)
    return metrics


def rows(task: BatchTask, start: int, stop: int) -> BatchTask:
    """The runs ``start:stop`` of ``task`` as a task of their own."""
    n_b = task.runs
    arrays = {k: np.ascontiguousarray(a[start:stop]) if np.ndim(a) and len(a) == n_b else a
              for k, a in task.arrays.items()}
    ref = task.ref if task.ref.shape[1] == 1 else np.ascontiguousarray(task.ref[:, start:stop])
    return replace(task, arrays=arrays, ref=ref)


def split(task: BatchTask, chunk_runs: int) -> list[BatchTask]:
    """``task`` in pieces of at most ``chunk_runs`` runs, in order."""
    if chunk_runs < 1:
        raise ValueError(f'chunk_runs must be >= 1, got {chunk_runs}')
    if task.runs <= chunk_runs:
        return [task]
    return [rows(task, start, min(start + chunk_runs, task.runs))
            for start in range(0, task.runs, chunk_runs)]


def join(parts: Sequence[Metrics]) -> Metrics:
    """The metrics of the pieces of one task, in order, as those of the whole."""
    if len(parts) == 1:
        return parts[0]
    return {name: np.concatenate([p[name] for p in parts], axis=0) for name in parts[0]}


Progress = Callable[[int], None]
"""Called with the index of each task as it completes."""


class Runner(Protocol):
    """Maps tasks to their metrics, in the order of the tasks."""

    def map(self, tasks: Sequence[BatchTask], progress: Progress | None = None
            ) -> list[Metrics]: ...

    def close(self) -> None: ...


class LocalRunner:
    """Runs every task in this process, one after the other."""

    def map(self, tasks: Sequence[BatchTask], progress: Progress | None = None
            ) -> list[Metrics]:
        out = []
        for index, task in enumerate(tasks):
            out.append(run_task(task))
            if progress is not None:
                progress(index)
        return out

    def close(self) -> None:
        pass

    def __enter__(self) -> LocalRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def map_split(runner: Runner, tasks: Sequence[BatchTask], chunk_runs: int,
              progress: Progress | None = None) -> list[Metrics]:
    """Each task split into pieces of ``chunk_runs`` runs, all pieces mapped by ``runner`` at
    once, joined back: the metrics of every task, as if each had run whole."""
    pieces = [split(task, chunk_runs) for task in tasks]
    flat = [p for group in pieces for p in group]
    owner = [i for i, group in enumerate(pieces) for _ in group]
    left = [len(group) for group in pieces]

    def done(index: int) -> None:
        left[owner[index]] -= 1
        if left[owner[index]] == 0 and progress is not None:
            progress(owner[index])

    results = runner.map(flat, done)
    out, start = [], 0
    for group in pieces:
        out.append(join(results[start:start + len(group)]))
        start += len(group)
    return out


def metrics_equal(a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray]) -> bool:
    """Same names and bit-identical arrays (NaN equal to NaN)."""
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def open_runner(scheduler: str | None) -> Runner:
    """The runner of ``--scheduler``: None runs here (:class:`LocalRunner`); an address
    (``tcp://HOST:PORT``) sends the tasks to that Dask cluster
    (:class:`rov_control.sim.dask_runner.DaskRunner`)."""
    if not scheduler:
        return LocalRunner()
    from rov_control.sim.dask_runner import DaskRunner
    return DaskRunner(scheduler)

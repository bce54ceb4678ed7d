"""The figures of ``rov study bluerov2`` as PNG (matplotlib, Agg backend, no display needed).

- :func:`plot_path_3d`: the reference path (north, east, down in ``odom_ned``, down drawn
  downwards) against each law's, in 3-D.
- :func:`plot_thrusts`: per law a panel of the thrust each thruster produced over time
  (``thrusters/thrust``), with the T200's limits f_min, f_max dashed where the thrust comes
  within half of them (else they would squash the traces; the title gives them).
- :func:`write_vehicle_figures`: both into a directory; returns the paths.

Long records are drawn through :func:`rov_control.analysis.evaluation.plots.envelope` (the
min and max of buckets), as the paper study's figures are.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from rov_control.analysis.evaluation.plots import _save, envelope, plt
from rov_control.batch.vehicle_simulator import VehicleResult
from rov_control.core.laws import LAW_NAMES
from rov_sim.vehicle import thruster_arrays

PATH_POINTS = 3000
"""Points per drawn 3-D path (a stride over the record: a path has no envelope)."""
FIGURES = ('path_3d.png', 'thrusts.png')


def _law(label: str) -> str:
    return LAW_NAMES.get(label, label)


def plot_path_3d(result: VehicleResult, path: str | os.PathLike[str]) -> Path:
    """Reference vs each run's position (north, east, down [m]), one 3-D axes."""
    fig = plt.figure(figsize=(8.0, 6.5))
    ax = fig.add_subplot(projection='3d')
    step = max(1, result.t.shape[0] // PATH_POINTS)
    ref = result.reference[::step, :3, 0]
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], 'k--', lw=1.2, label='reference')
    pose = result.records['pose']
    for b, s in enumerate(result.scenarios):
        p = pose[::step, b, :3]
        p = p[np.isfinite(p).all(axis=1)]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], lw=0.9, label=_law(s.label))
    ax.set_xlabel('north [m]')
    ax.set_ylabel('east [m]')
    ax.set_zlabel('down [m]')
    ax.invert_zaxis()                     # z down: deeper is lower on the page
    first = result.scenarios[0]
    ax.set_title(f'{first.name}: path in odom_ned')
    ax.legend(loc='upper left', fontsize=8)
    return _save(fig, path)


def plot_thrusts(result: VehicleResult, path: str | os.PathLike[str]) -> Path:
    """Per run, the eight (n) produced thrusts [N] over time, limits dashed."""
    first = result.scenarios[0]
    names = first.vehicle.thruster_names
    bank = thruster_arrays(first.vehicle)
    runs = len(result.scenarios)
    fig, axes = plt.subplots(runs, 1, figsize=(9.0, 1.9 * runs + 0.8), sharex=True,
                             squeeze=False)
    thrust = result.records['thrust']
    limits = (float(bank.f_min.min()), float(bank.f_max.max()))
    for b, s in enumerate(result.scenarios):
        ax = axes[b, 0]
        for j, name in enumerate(names):
            ax.plot(*envelope(result.t, thrust[:, b, j]), lw=0.6, label=name)
        for limit in limits:
            if np.nanmax(np.abs(thrust[:, b])) > 0.5 * abs(limit):
                ax.axhline(limit, color='k', ls='--', lw=0.6)
        ax.set_ylabel(f'{_law(s.label)}\nf [N]', fontsize=8)
    axes[0, 0].legend(ncol=4, fontsize=7, loc='upper right')
    axes[-1, 0].set_xlabel('t [s]')
    fig.suptitle(f'{first.name}: thrust produced per thruster (limits {limits[0]:g} and '
                 f'{limits[1]:g} N)')
    fig.tight_layout()
    return _save(fig, path)


def write_vehicle_figures(result: VehicleResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    """:data:`FIGURES` of ``result`` (records needed) into ``out_dir``."""
    out = Path(out_dir)
    if result.t.shape[0] == 0:
        raise ValueError('the result has no records to draw (simulate with record=True)')
    return [plot_path_3d(result, out / FIGURES[0]), plot_thrusts(result, out / FIGURES[1])]

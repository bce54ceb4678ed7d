"""The paper's figures from loaded runs, as PNG (matplotlib, Agg backend, no display needed).

- :func:`plot_errors`: Figures 1-3, velocity error dv(t) and position error dx(t) of one DOF
  (PD, EL, NL, and the PID baseline (7), which the paper does not plot).
- :func:`plot_estimates`: Figures 4-6, the adaptive estimates m^, d^_Q, d^_L, b^ (with the true
  plant value dashed when the bag stores its scenario), dv(t) and dx(t) of one DOF.
- :func:`plot_comparison`: every run given, per DOF: dx(t), dv(t) overlaid, and the RMS of
  |dx| and |dv| per run (log scale).
- :func:`write_figures`: all of the above into a directory; returns the paths.

Long records are reduced for drawing to a min/max envelope of about 4000 points per line, so
that an hour at 1 kHz draws as fast as a minute and every excursion stays visible.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence, TYPE_CHECKING

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rov_control.analysis.evaluation.loading import ADAPTIVE_LAWS, EvaluationError  # noqa: E402
from rov_control.analysis.evaluation.metrics import sample_weights, weighted_rms  # noqa: E402
from rov_control.core.laws import LAW_TITLES  # noqa: E402

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from rov_control.analysis.evaluation.loading import RunData

PAPER_FIGURE = {'pd': 1, 'el': 2, 'nl': 3, 'ael': 4, 'anl': 5, 'eanl': 6}
"""The paper's figure of each law (PID (7) has none: its figures are drawn like Figs. 1-3)."""
DOF_TITLES = {'surge': 'surge x₁', 'sway': 'sway x₂', 'heave': 'heave x₃', 'yaw': 'yaw x₄'}
ESTIMATE_LABELS = (('m̂', 'mass'), ('d̂_Q', 'quadratic drag'), ('d̂_L', 'linear drag'),
                   ('b̂', 'buoyancy'))
DPI = 110


def units(dof: str) -> dict[str, str]:
    """Units of the DOF's quantities (linear or yaw)."""
    if dof == 'yaw':
        return {'x': 'rad', 'v': 'rad/s', 'tau': 'N m', 'mass': 'kg m²', 'quadratic_drag':
                'kg m²', 'linear_drag': 'kg m²/s', 'buoyancy': 'N m'}
    return {'x': 'm', 'v': 'm/s', 'tau': 'N', 'mass': 'kg', 'quadratic_drag': 'kg/m',
            'linear_drag': 'kg/s', 'buoyancy': 'N'}


def envelope(t: np.ndarray, y: np.ndarray, points: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) reduced to the min and max of ``points / 2`` equal buckets (all if shorter)."""
    n = t.shape[0]
    buckets = points // 2
    if n <= points:
        return t, y
    size = n // buckets
    m = size * buckets
    tb = t[:m].reshape(buckets, size)
    yb = y[:m].reshape(buckets, size)
    lo, hi = np.nanargmin(yb, axis=1), np.nanargmax(yb, axis=1)
    first, second = np.minimum(lo, hi), np.maximum(lo, hi)
    rows = np.arange(buckets)
    tt = np.stack([tb[rows, first], tb[rows, second]], axis=1).reshape(-1)
    yy = np.stack([yb[rows, first], yb[rows, second]], axis=1).reshape(-1)
    return np.append(tt, t[m:]), np.append(yy, y[m:])


def _law_title(law: str) -> str:
    return LAW_TITLES.get(law, law.upper() or 'unknown law')


def _figure_title(run: RunData, j: int) -> str:
    law = run.laws[j]
    dof = run.dof_names[j]
    number = PAPER_FIGURE.get(law)
    paper = f' (cf. paper Fig. {number}, x₁)' if number else ''
    bag = f' — bag {run.label}' if run.label != law else ''
    return f'{_law_title(law)} controller, {DOF_TITLES.get(dof, dof)} DOF{bag}{paper}'


def _trace(ax: Axes, t: np.ndarray, y: np.ndarray, **style: Any) -> None:
    tt, yy = envelope(t, y)
    ax.plot(tt, yy, linewidth=0.9, **style)


def _error_axes(ax_v: Axes, ax_x: Axes, run: RunData, j: int) -> None:
    u = units(run.dof_names[j])
    _trace(ax_v, run.t, run.dv[:, j], color='tab:blue')
    ax_v.set_ylabel(f'Δv [{u["v"]}]')
    ax_v.set_title('velocity tracking error Δv(t) = v_d − v', fontsize=9, loc='left')
    _trace(ax_x, run.t, run.dx[:, j], color='tab:red')
    ax_x.set_ylabel(f'Δx [{u["x"]}]')
    ax_x.set_title('position tracking error Δx(t) = x_d − x', fontsize=9, loc='left')
    ax_x.set_xlabel('time t [s]')
    for ax in (ax_v, ax_x):
        ax.axhline(0.0, color='0.5', linewidth=0.6)
        ax.grid(True, alpha=0.3)
        ax.set_xlim(run.t[0], run.t[-1])


def _rms_note(run: RunData, j: int) -> str:
    w = sample_weights(run.t)
    u = units(run.dof_names[j])
    rx = float(weighted_rms(run.dx[:, j:j + 1], w)[0])
    rv = float(weighted_rms(run.dv[:, j:j + 1], w)[0])
    return f'RMS Δx = {rx:.3g} {u["x"]},  RMS Δv = {rv:.3g} {u["v"]}'


def plot_errors(run: RunData, j: int, path: str | os.PathLike[str]) -> Path:
    """Figures 1-3: Δv(t) (top) and Δx(t) (bottom) of DOF ``j``; returns the PNG path."""
    fig, (ax_v, ax_x) = plt.subplots(2, 1, figsize=(8.0, 5.6), sharex=True,
                                     layout='constrained')
    _error_axes(ax_v, ax_x, run, j)
    fig.suptitle(_figure_title(run, j), fontsize=10)
    ax_x.annotate(_rms_note(run, j), xy=(0.99, 0.03), xycoords='axes fraction', ha='right',
                  fontsize=8, color='0.3')
    return _save(fig, path)


def plot_estimates(run: RunData, j: int, path: str | os.PathLike[str]) -> Path:
    """Figures 4-6: m̂, d̂_Q, d̂_L, b̂ (true value dashed), Δv and Δx of DOF ``j``."""
    if run.psi_hat is None:
        raise EvaluationError(f'{run.label}: no estimates recorded')
    u = units(run.dof_names[j])
    fig, axes = plt.subplots(3, 2, figsize=(10.0, 7.6), sharex=True, layout='constrained')
    names = ('mass', 'quadratic_drag', 'linear_drag', 'buoyancy')
    for i, ax in enumerate(axes.flat[:4]):
        symbol, text = ESTIMATE_LABELS[i]
        _trace(ax, run.t_estimates, run.psi_hat[:, j, i], color='tab:green', label='estimate')
        if run.plant_psi is not None:
            ax.axhline(run.plant_psi[j, i], color='k', linestyle='--', linewidth=0.8,
                       label=f'plant {run.plant_psi[j, i]:.4g}')
            ax.legend(fontsize=7, loc='best')
        ax.set_ylabel(f'{symbol} [{u[names[i]]}]')
        ax.set_title(f'{text} estimate {symbol}(t)', fontsize=9, loc='left')
        ax.grid(True, alpha=0.3)
    _error_axes(axes[2, 0], axes[2, 1], run, j)
    axes[2, 1].set_xlabel('time t [s]')
    axes[2, 1].annotate(_rms_note(run, j), xy=(0.99, 0.03), xycoords='axes fraction',
                        ha='right', fontsize=7, color='0.3')
    fig.suptitle(_figure_title(run, j), fontsize=10)
    return _save(fig, path)


def plot_comparison(runs: Sequence[RunData], path: str | os.PathLike[str]) -> Path:
    """Every run per DOF: Δx(t) and Δv(t) overlaid, and RMS |Δx|, |Δv| per run (log)."""
    dofs = list(dict.fromkeys(d for r in runs for d in r.dof_names))
    fig, axes = plt.subplots(len(dofs), 3, figsize=(14.0, 2.9 * len(dofs) + 0.6),
                             squeeze=False, layout='constrained',
                             gridspec_kw={'width_ratios': [2.2, 2.2, 1.2]})
    colors = plt.get_cmap('tab10')
    for row, dof in enumerate(dofs):
        u = units(dof)
        ax_x, ax_v, ax_bar = axes[row]
        labels, rms_x, rms_v = [], [], []
        for k, run in enumerate(runs):
            if dof not in run.dof_names:
                continue
            j = run.dof_names.index(dof)
            name = f'{run.label} ({_law_title(run.laws[j])})' if run.laws[j] and (
                run.laws[j] != run.label) else _law_title(run.laws[j]) if run.laws[j] else (
                run.label)
            style = {'color': colors(k % 10), 'label': name}
            _trace(ax_x, run.t, run.dx[:, j], **style)
            _trace(ax_v, run.t, run.dv[:, j], **style)
            w = sample_weights(run.t)
            labels.append(run.label)
            rms_x.append(float(weighted_rms(run.dx[:, j:j + 1], w)[0]))
            rms_v.append(float(weighted_rms(run.dv[:, j:j + 1], w)[0]))
        ax_x.set_ylabel(f'{DOF_TITLES.get(dof, dof)}\nΔx [{u["x"]}]')
        ax_v.set_ylabel(f'Δv [{u["v"]}]')
        for ax in (ax_x, ax_v):
            ax.grid(True, alpha=0.3)
            ax.axhline(0.0, color='0.5', linewidth=0.6)
        pos = np.arange(len(labels))
        ax_bar.bar(pos - 0.2, rms_x, 0.4, label=f'RMS Δx [{u["x"]}]', color='tab:red')
        ax_bar.bar(pos + 0.2, rms_v, 0.4, label=f'RMS Δv [{u["v"]}]', color='tab:blue')
        ax_bar.set_xticks(pos, labels, rotation=30, fontsize=8, ha='right')
        if all(v > 0 for v in rms_x + rms_v):
            ax_bar.set_yscale('log')
        ax_bar.grid(True, axis='y', alpha=0.3)
        ax_bar.legend(fontsize=7)
        if row == 0:
            ax_x.set_title('position tracking error Δx(t)', fontsize=9, loc='left')
            ax_v.set_title('velocity tracking error Δv(t)', fontsize=9, loc='left')
            ax_bar.set_title('RMS over the run', fontsize=9, loc='left')
            ax_x.legend(fontsize=7, ncol=2, loc='upper right')
    for ax in axes[-1, :2]:
        ax.set_xlabel('time t [s]')
    fig.suptitle(f'Comparison of {len(runs)} runs', fontsize=11)
    return _save(fig, path)


def _save(fig: plt.Figure, path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def figure_name(run: RunData, j: int, kind: str) -> str:
    """``<label>_<dof>_<kind>.png`` with path separators of the label replaced."""
    label = run.label.replace('/', '_').replace(os.sep, '_')
    return f'{label}_{run.dof_names[j]}_{kind}.png'


def write_figures(runs: Sequence[RunData], out_dir: str | os.PathLike[str], *,
                  comparison: bool = True) -> list[Path]:
    """Per run and DOF ``*_errors.png`` (Figs. 1-3) and, where the law is adaptive (or unknown
    with estimates recorded), ``*_estimates.png`` (Figs. 4-6); plus ``comparison.png``."""
    out = Path(out_dir)
    paths = []
    for run in runs:
        for j in range(len(run.dof_names)):
            paths.append(plot_errors(run, j, out / figure_name(run, j, 'errors')))
            adaptive = run.laws[j] in ADAPTIVE_LAWS or (
                run.laws[j] == '' and run.psi_hat is not None
                and np.ptp(run.psi_hat[:, j], axis=0).max() > 0)
            if adaptive and run.psi_hat is not None:
                paths.append(plot_estimates(run, j, out / figure_name(run, j, 'estimates')))
    if comparison and runs:
        paths.append(plot_comparison(runs, out / 'comparison.png'))
    return paths

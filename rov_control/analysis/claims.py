"""The claims of Section 4 and of the conclusion, measured on recorded runs (pure numpy).

Each claim is a function of the evaluated arrays of one or more laws; it returns one
:class:`Check` per DOF with the measured numbers, the threshold and PASS/FAIL (or N/A when the
run cannot show it, e.g. a law of the claim was not run or the run is shorter than three
analysis windows). The criteria are those of ``test/core/test_paper_claims.py``, stated once
here so that the report and the tests judge the same way:

- The paper's simulations are continuous in time, ours are sampled data (T, zero-order hold),
  so "-> 0" means "-> 0 up to an error that vanishes with T". A claim about the continuous loop
  is therefore checked against a companion run at T/2 (:attr:`Evidence.half`): a discretisation
  residual halves, a property of the closed loop does not.
- Errors are judged per analysis window of ``window`` seconds (60 s = three reference periods
  of section4.yaml, so periodic parts average out); "final" is the last window.
- "Bounded" in a finite run: the Lyapunov function of the law never exceeds its initial value
  (the paper's own argument), or, for PD and PID (no Lyapunov function for tracking), the peak
  error of the last two windows agrees to 1% (a settled periodic error, neither growing nor
  decaying).
- PID (7) is not one of Section 4's laws: the paper names it (Sec. 1.2) as the industry
  baseline. Its claims are the PD claims (bounded, a lasting tracking error), what its integral
  adds (the constant offset b / k_p of PD removed) and the conclusion's comparison with the
  model-based laws, made against PID as well as PD.

Units: dx [m | rad], dv [m/s | rad/s], tau [N | N m], Psi^ = [m, d_Q, d_L, b].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from rov_control.core.laws import LAW_NAMES, lyapunov_adaptive

PASS, FAIL, NA = 'PASS', 'FAIL', 'N/A'
BASELINES = ('pd', 'pid')
ADAPTIVE = ('ael', 'anl', 'eanl')
MODEL_BASED = ('el', 'nl', 'ael', 'anl', 'eanl')
MIN_WINDOWS = 3


@dataclass(frozen=True)
class LawRun:
    """One law's run on D DOFs, sampled at t_k = k T, with the gains that produced it.

    Attributes:
        law: law key (``pd``, ``pid`` ... ``eanl``).
        dof_names: DOF names, the column order.
        period: control period T [s].
        dx, dv, tau: (N, D) errors and thrust.
        psi_hat: (N, D, 4) estimates (None for a fixed law without a record).
        kp: (D,) position gain; gamma: (D, 4) adaptation gains; psi_hat0: (D, 4) Psi^(0);
        epsilon: (D,) eANL cross term; plant_psi: (D, 4) the true [m, d_Q, d_L, b].
    """

    law: str
    dof_names: tuple[str, ...]
    period: float
    dx: np.ndarray
    dv: np.ndarray
    tau: np.ndarray
    psi_hat: np.ndarray | None
    kp: np.ndarray
    gamma: np.ndarray
    psi_hat0: np.ndarray
    epsilon: np.ndarray
    plant_psi: np.ndarray

    def window_steps(self, window: float) -> int:
        return max(1, int(round(window / self.period)))

    def n_windows(self, window: float) -> int:
        return self.dx.shape[0] // self.window_steps(window)

    def windows(self, values: np.ndarray, window: float) -> np.ndarray:
        """``values`` (N, ...) cut into whole windows: (n_windows, steps, ...)."""
        w = self.window_steps(window)
        n = values.shape[0] // w
        return values[:n * w].reshape((n, w) + values.shape[1:])

    def window_max(self, values: np.ndarray, window: float) -> np.ndarray:
        """max |values| per window and DOF: (n_windows, D)."""
        return np.abs(self.windows(values, window)).max(axis=1)

    def final(self, values: np.ndarray, window: float) -> np.ndarray:
        return values[-self.window_steps(window):]

    def lyapunov(self, dof: int) -> np.ndarray:
        """W(t) of (24) / (30) / (33) for DOF ``dof`` (adaptive laws)."""
        assert self.psi_hat is not None
        eps = float(self.epsilon[dof]) if self.law == 'eanl' else 0.0
        return lyapunov_adaptive(self.dx[:, dof], self.dv[:, dof],
                                 self.psi_hat[:, dof] - self.plant_psi[dof],
                                 self.plant_psi[dof, 0], self.kp[dof], self.gamma[dof], eps)

    def residual_position_error(self) -> np.ndarray:
        """(D,) the position error c at which AEL/ANL settle, from the equations.

        b^' = gamma_b dv = gamma_b dx' for the buoyancy component (regressor 1), so with the
        explicit Euler update b^(t) - b^(0) = gamma_b (dx(t) - dx(0) + T dv(0) / 2) once
        dv -> 0; averaging (23) / (29) over whole periods gives kp dx + db = 0, hence
            c = (gamma_b (dx(0) - T dv(0) / 2) - db(0)) / (kp + gamma_b),  db(0) = b^(0) - b.
        """
        gamma_b = self.gamma[:, 3]
        db0 = self.psi_hat0[:, 3] - self.plant_psi[:, 3]
        return (gamma_b * (self.dx[0] - self.period * self.dv[0] / 2.0) - db0) / (
            self.kp + gamma_b)

    def residual_limit(self) -> np.ndarray:
        """(D,) the T -> 0 limit of :meth:`residual_position_error`."""
        gamma_b = self.gamma[:, 3]
        db0 = self.psi_hat0[:, 3] - self.plant_psi[:, 3]
        return (gamma_b * self.dx[0] - db0) / (self.kp + gamma_b)


@dataclass(frozen=True)
class Evidence:
    """The runs judged (by law key), their companions at T/2, and the analysis window [s]."""

    runs: Mapping[str, LawRun]
    half: Mapping[str, LawRun]
    window: float = 60.0

    @property
    def dof_names(self) -> tuple[str, ...]:
        return next(iter(self.runs.values())).dof_names

    def enough(self, law: str) -> bool:
        return law in self.runs and self.runs[law].n_windows(self.window) >= MIN_WINDOWS


@dataclass(frozen=True)
class Check:
    """One row of the claims table: a claim on one DOF."""

    claim: str
    dof: str
    measured: Mapping[str, float]
    summary: str
    threshold: str
    verdict: str


@dataclass(frozen=True)
class Claim:
    """A statement of the paper and its checks, one per DOF."""

    key: str
    statement: str
    source: str
    justification: str
    checks: tuple[Check, ...] = field(default_factory=tuple)

    @property
    def verdict(self) -> str:
        verdicts = {c.verdict for c in self.checks}
        if FAIL in verdicts:
            return FAIL
        return PASS if verdicts == {PASS} else NA


def _verdict(ok: bool) -> str:
    return PASS if ok else FAIL


def _na(claim: str, dofs: Sequence[str], reason: str) -> tuple[Check, ...]:
    return tuple(Check(claim, d, {}, reason, '', NA) for d in dofs)


def _missing(ev: Evidence, laws: Sequence[str], half: bool = False) -> str | None:
    for law in laws:
        if law not in ev.runs or (half and law not in ev.half):
            return f'{LAW_NAMES[law]} not in this study'
        if not ev.enough(law):
            run = ev.runs[law]
            return (f'{LAW_NAMES[law]} ran {run.dx.shape[0] * run.period:g} s; needs '
                    f'{MIN_WINDOWS} windows of {ev.window:g} s')
    return None


def _g(x: float) -> str:
    return f'{x:.3g}'


# --- the claims ----------------------------------------------------------------------------

def pd_bounded(ev: Evidence, law: str = 'pd') -> Claim:
    """PD (8), Fig. 1 (or, with ``law='pid'``, the baseline (7)): bounded errors."""
    key = f'{law}_bounded'
    name = LAW_NAMES[law]
    claim = Claim(key, f'{name}: Δx and Δv remain bounded', _BASELINE_SOURCE[law],
                  f'No Lyapunov function covers {name} tracking; a finite run shows boundedness '
                  'as a settled error: the peak |Δx| and |Δv| of the last two 60 s windows '
                  '(whole reference periods) agree to 1%, neither growing nor decaying.')
    reason = _missing(ev, [law])
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run = ev.runs[law]
    checks = []
    for d, dof in enumerate(run.dof_names):
        values: dict[str, float] = {}
        ok = True
        for sig in ('dx', 'dv'):
            peaks = run.window_max(getattr(run, sig), ev.window)[:, d]
            change = abs(peaks[-1] / peaks[-2] - 1.0)
            values[f'final_max_{sig}'] = float(peaks[-1])
            values[f'{sig}_change'] = float(change)
            ok &= bool(change <= 0.01)
        checks.append(Check(key, dof, values,
                            f'max|Δx| {_g(values["final_max_dx"])}, max|Δv| '
                            f'{_g(values["final_max_dv"])}; last-window change '
                            f'{values["dx_change"]:.1e}, {values["dv_change"]:.1e}',
                            'change ≤ 1% (Δx and Δv)', _verdict(ok)))
    return _with(claim, checks)


_BASELINE_SOURCE = {'pd': 'Sec. 4, Fig. 1', 'pid': 'Sec. 1.2 (7); beyond Sec. 4'}


def pd_lasting_error(ev: Evidence, law: str = 'pd') -> Claim:
    """PD (8), Sec. 3.1: a lasting tracking error (``law='pid'``: the same for (7))."""
    key = f'{law}_lasting'
    if law == 'pd':
        statement, source = ('PD: tracks with a lasting error (no trajectory tracking)',
                             'Sec. 3.1, Fig. 1')
    else:
        statement, source = (f'{LAW_NAMES[law]}: tracks with a lasting error too (the '
                             'integral removes only the constant part)',
                             'Sec. 1.2 (7); beyond Sec. 4')
    claim = Claim(key, statement, source,
                  'A property of the continuous loop, not of T: halving T leaves the final peak '
                  'error unchanged (to 1%), and it is ≥ 100× the final error of NL at the same T '
                  "(NL's residual is the discretisation floor, first order in T).")
    reason = _missing(ev, [law, 'nl'], half=True)
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run, half, nl = ev.runs[law], ev.half[law], ev.runs['nl']
    checks = []
    for d, name in enumerate(run.dof_names):
        values: dict[str, float] = {}
        ok = True
        for sig in ('dx', 'dv'):
            at_t = run.window_max(getattr(run, sig), ev.window)[-1, d]
            at_half = half.window_max(getattr(half, sig), ev.window)[-1, d]
            floor = nl.window_max(getattr(nl, sig), ev.window)[-1, d]
            values[f'{sig}_half_ratio'] = float(at_half / at_t)
            values[f'{sig}_over_nl'] = float(at_t / floor)
            ok &= bool(abs(at_half / at_t - 1.0) <= 0.01 and at_t >= 100.0 * floor)
        checks.append(Check(key, name, values,
                            f'T/2 ratio {values["dx_half_ratio"]:.4f}, '
                            f'{values["dv_half_ratio"]:.4f}; ×NL {_g(values["dx_over_nl"])}, '
                            f'{_g(values["dv_over_nl"])}',
                            'ratio 1 ± 0.01 and ≥ 100× NL', _verdict(ok)))
    return _with(claim, checks)


def pid_offset(ev: Evidence) -> Claim:
    """PID (7) removes the constant offset b / k_p at which PD's error settles (10)."""
    key = 'pid_offset'
    claim = Claim(key, 'PID: the integral removes the constant offset b/k_p that PD keeps',
                  'Sec. 1.2 (7), Sec. 3.1 (10); beyond Sec. 4',
                  'Averaging the closed loop (10) over whole reference periods of the periodic '
                  "steady state: m v' averages to zero, and so does the drag term (the loop "
                  'with buoyancy b is the loop without it shifted by Δx = b/k_p, and that one is '
                  "half-wave symmetric), so PD's mean Δx over the final window is b/k_p: "
                  "within 2% of it (and b ≠ 0 in the DOF, else N/A). PID's integral I is "
                  'periodic there, and its change over whole periods is T Σ Δx_k, so its mean '
                  'Δx is zero: below 1% of |b/k_p|. The RMS Δx of PID over the whole run '
                  "relative to PD's is reported, not judged.")
    reason = _missing(ev, BASELINES)
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    pd, pid = ev.runs['pd'], ev.runs['pid']
    checks = []
    for d, name in enumerate(pd.dof_names):
        b = float(pd.plant_psi[d, 3])
        offset = b / float(pd.kp[d])
        if b == 0.0:
            checks.append(Check(key, name, {'offset': 0.0}, 'b = 0: no offset to remove', '',
                                NA))
            continue
        pd_mean = float(pd.final(pd.dx, ev.window)[:, d].mean())
        pid_mean = float(pid.final(pid.dx, ev.window)[:, d].mean())
        rms_ratio = _rms(pid.dx[:, d]) / _rms(pd.dx[:, d])
        values = {'offset': offset, 'pd_mean_dx': pd_mean, 'pid_mean_dx': pid_mean,
                  'pd_mean_over_offset': pd_mean / offset,
                  'pid_mean_over_offset': abs(pid_mean) / abs(offset),
                  'pid_rms_dx_over_pd': rms_ratio}
        ok = abs(pd_mean / offset - 1.0) <= 0.02 and abs(pid_mean) < 0.01 * abs(offset)
        checks.append(Check(key, name, values,
                            f'b/k_p {_g(offset)}; mean Δx PD {_g(pd_mean)} '
                            f'(×{pd_mean / offset:.4f}), PID {pid_mean:.1e} '
                            f'({abs(pid_mean) / abs(offset):.1e} |b/k_p|); RMS Δx PID/PD '
                            f'{rms_ratio:.3f}',
                            'PD 1 ± 0.02 × b/k_p; PID < 1% |b/k_p|', _verdict(ok)))
    return _with(claim, checks)


def _first_order(ev: Evidence, law: str, key: str, signals: Sequence[str],
                 statement: str, source: str, justification: str) -> Claim:
    claim = Claim(key, statement, source, justification)
    reason = _missing(ev, [law], half=True)
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run, half = ev.runs[law], ev.half[law]
    checks = []
    for d, name in enumerate(run.dof_names):
        values: dict[str, float] = {}
        ok = True
        parts = []
        for sig in signals:
            at_t = run.window_max(getattr(run, sig), ev.window)[-1, d]
            at_half = half.window_max(getattr(half, sig), ev.window)[-1, d]
            values[f'final_max_{sig}'] = float(at_t)
            values[f'{sig}_half_ratio'] = float(at_half / at_t)
            ok &= bool(abs(at_half / at_t - 0.5) <= 0.1)
            parts.append(f'max|{_SYM[sig]}| {_g(at_t)} (T/2: ×{at_half / at_t:.3f})')
        threshold = 'T/2 ratio 0.5 ± 0.1'
        if 'dv' in signals:
            rel = run.window_max(run.dv, ev.window)[-1, d] / abs(run.dv[0, d])
            values['dv_over_dv0'] = float(rel)
            ok &= bool(rel < 0.01)
            parts.append(f'{rel:.1e} of |Δv(0)|')
            threshold += '; max|Δv| < 1% |Δv(0)|'
        checks.append(Check(key, name, values, '; '.join(parts), threshold, _verdict(ok)))
    return _with(claim, checks)


_SYM = {'dx': 'Δx', 'dv': 'Δv'}
_FIRST_ORDER = ('Sampled data: "→ 0" means the final residual is O(T). Halving T halves it '
                '(ratio 0.5 ± 0.1 allows for higher-order hold terms; a residual of the '
                "continuous loop, like PD's, gives 1.0), and the transient from rest has gone: "
                'final max |Δv| < 1% of |Δv(0)|.')


def el_tracks(ev: Evidence) -> Claim:
    return _first_order(ev, 'el', 'el_zero', ('dx', 'dv'), 'EL: Δx → 0 and Δv → 0',
                        'Sec. 3.2, Sec. 4, Fig. 2', _FIRST_ORDER)


def nl_velocity(ev: Evidence) -> Claim:
    return _first_order(ev, 'nl', 'nl_dv', ('dv',), 'NL: errors bounded and Δv → 0',
                        'Sec. 3.3, Sec. 4, Fig. 3', _FIRST_ORDER)


def nl_position(ev: Evidence) -> Claim:
    return _first_order(ev, 'nl', 'nl_dx', ('dx',), 'NL: Δx → 0 as well (beyond the theory)',
                        'Sec. 4, Fig. 3', _FIRST_ORDER.split(', and the transient')[0] + '.')


def adaptive_velocity(ev: Evidence, law: str) -> Claim:
    key = f'{law}_dv'
    claim = Claim(key, f'{LAW_NAMES[law]}: all signals bounded and Δv → 0',
                  _FIGURE_SOURCE[law],
                  'Bounded: the Lyapunov function (24)/(30)/(33) never exceeds W(0) (it bounds '
                  'Δx, Δv and ΔΨ together). Δv → 0 asymptotically, which a finite run shows as: '
                  'the peak |Δv| falls in every 60 s window after the first (no plateau, no '
                  'growth) and the final one is < 1% of |Δv(0)|.')
    reason = _missing(ev, [law])
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run = ev.runs[law]
    checks = []
    for d, name in enumerate(run.dof_names):
        w = run.lyapunov(d)
        peaks = run.window_max(run.dv, ev.window)[:, d]
        rel = peaks[-1] / abs(run.dv[0, d])
        falling = bool(np.all(np.diff(peaks[1:]) < 0))
        values = {'w_max_over_w0': float(w.max() / w[0]), 'final_max_dv': float(peaks[-1]),
                  'dv_over_dv0': float(rel), 'falling': float(falling)}
        ok = bool(w.max() <= w[0]) and falling and bool(rel < 0.01)
        checks.append(Check(key, name, values,
                            f'max W/W(0) {w.max() / w[0]:.6f}; max|Δv| {_g(peaks[-1])} = '
                            f'{rel:.1e} |Δv(0)|; falling: {"yes" if falling else "no"}',
                            'W ≤ W(0); falling; < 1% |Δv(0)|', _verdict(ok)))
    return _with(claim, checks)


_FIGURE_SOURCE = {'ael': 'Sec. 3.4, Sec. 4, Fig. 4', 'anl': 'Sec. 3.5, Sec. 4, Fig. 5',
                  'eanl': 'Sec. 3.6, Sec. 4, Fig. 6'}


def adaptive_estimates(ev: Evidence, law: str) -> Claim:
    key = f'{law}_psi'
    claim = Claim(key, f'{LAW_NAMES[law]}: the estimates Ψ̂ converge to a value',
                  _FIGURE_SOURCE[law],
                  'To *a* value, not to the true Ψ (v_d|v_d| and v_d are 98% correlated over a '
                  'sinusoid). Bounded: the parameter part of W never exceeds W(0). Converging: '
                  'the distance Ψ̂ moves per 60 s window, in the Γ⁻¹ metric of (24), falls in '
                  'every window and in the last is < 5% of the first.')
    reason = _missing(ev, [law])
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run = ev.runs[law]
    if run.psi_hat is None:
        return _with(claim, _na(key, run.dof_names, 'no estimates recorded'))
    checks = []
    for d, name in enumerate(run.dof_names):
        gamma = run.gamma[d]
        inv = np.where(gamma > 0, 1.0 / np.where(gamma > 0, gamma, 1.0), 0.0)
        d_psi = run.psi_hat[:, d] - run.plant_psi[d]
        energy = 0.5 * np.sum(inv * d_psi ** 2, axis=-1)
        w0 = run.lyapunov(d)[0]
        windows = run.windows(run.psi_hat[:, d], ev.window)
        step = windows[:, -1] - windows[:, 0]
        drift = np.sqrt(np.sum(inv * step ** 2, axis=-1))
        falling = bool(np.all(np.diff(drift) < 0))
        ratio = drift[-1] / drift[0] if drift[0] > 0 else 0.0
        values = {'energy_max_over_w0': float(energy.max() / w0),
                  'drift_ratio': float(ratio), 'falling': float(falling)}
        ok = bool(energy.max() <= w0) and falling and bool(ratio < 0.05)
        checks.append(Check(key, name, values,
                            f'max ½ΔΨᵀΓ⁻¹ΔΨ / W(0) {energy.max() / w0:.3f}; last/first window '
                            f'drift {ratio:.1e}; falling: {"yes" if falling else "no"}',
                            '≤ W(0); falling; < 5%', _verdict(ok)))
    return _with(claim, checks)


def adaptive_position_offset(ev: Evidence, law: str) -> Claim:
    key = f'{law}_dx'
    claim = Claim(key, f'{LAW_NAMES[law]}: Δx does not go to zero', _FIGURE_SOURCE[law],
                  'Δx settles at the offset c = (γ_b (Δx(0) − T Δv(0)/2) − Δb(0)) / (k_p + γ_b) '
                  'derived from (25)/(31) and (23)/(29): the mean Δx over the final window is '
                  'within 2% of c at T and at T/2, and the T → 0 limit '
                  '(γ_b Δx(0) − Δb(0)) / (k_p + γ_b) is not zero, so the offset is a property '
                  'of the continuous loop.')
    reason = _missing(ev, [law], half=True)
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run = ev.runs[law]
    checks = []
    for d, name in enumerate(run.dof_names):
        ok = True
        values: dict[str, float] = {}
        for tag, study in (('', run), ('half_', ev.half[law])):
            c = study.residual_position_error()[d]
            mean_dx = float(study.final(study.dx, ev.window)[:, d].mean())
            values[f'{tag}mean_dx'] = mean_dx
            values[f'{tag}c'] = float(c)
            ok &= bool(abs(mean_dx - c) <= 0.02 * abs(c))
        limit = float(run.residual_limit()[d])
        values['limit'] = limit
        ok &= limit != 0.0
        checks.append(Check(key, name, values,
                            f'mean Δx {_g(values["mean_dx"])} vs c {_g(values["c"])} '
                            f'(T/2: {_g(values["half_mean_dx"])} vs {_g(values["half_c"])}); '
                            f'T→0 limit {_g(limit)}',
                            '|mean − c| ≤ 2% |c|; limit ≠ 0', _verdict(ok)))
    return _with(claim, checks)


def eanl_position(ev: Evidence) -> Claim:
    key = 'eanl_dx'
    claim = Claim(key, 'εANL: Δx → 0', 'Sec. 3.6, Sec. 4, Fig. 6',
                  'The ε Δx term removes the offset c that ANL settles at with the same gains: '
                  'the mean Δx over the final window is < 1% of |c| (at T and T/2), its peak is '
                  "at or below NL's discretisation floor (when NL is in the study), and the "
                  'peak |Δx| falls in every window after the first.')
    reason = _missing(ev, ['eanl'], half=True)
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    run = ev.runs['eanl']
    nl = ev.runs.get('nl') if ev.enough('nl') else None
    checks = []
    for d, name in enumerate(run.dof_names):
        ok = True
        values: dict[str, float] = {}
        for tag, study, floor_run in (('', run, nl), ('half_', ev.half['eanl'],
                                                      ev.half.get('nl') if nl else None)):
            final = study.final(study.dx, ev.window)[:, d]
            c = study.residual_position_error()[d]
            values[f'{tag}mean_over_c'] = float(abs(final.mean()) / abs(c))
            ok &= bool(abs(final.mean()) < 0.01 * abs(c))
            if floor_run is not None:
                floor = floor_run.window_max(floor_run.dx, ev.window)[-1, d]
                values[f'{tag}max_over_nl'] = float(np.abs(final).max() / floor)
                ok &= bool(np.abs(final).max() <= floor)
        peaks = run.window_max(run.dx, ev.window)[:, d]
        falling = bool(np.all(np.diff(peaks[1:]) < 0))
        values['final_max_dx'] = float(peaks[-1])
        values['falling'] = float(falling)
        ok &= falling
        nl_text = (f'; max/NL {values["max_over_nl"]:.2f}' if 'max_over_nl' in values else
                   '; NL not run')
        checks.append(Check(key, name, values,
                            f'|mean Δx|/|c| {values["mean_over_c"]:.1e} (T/2: '
                            f'{values["half_mean_over_c"]:.1e}){nl_text}; max|Δx| '
                            f'{_g(peaks[-1])}; falling: {"yes" if falling else "no"}',
                            '< 1% |c|; ≤ NL floor; falling', _verdict(ok)))
    return _with(claim, checks)


def outperform_pd(ev: Evidence, laws: Sequence[str], key: str, statement: str,
                  source: str, baseline: str = 'pd') -> Claim:
    name = LAW_NAMES[baseline]
    claim = Claim(key, statement, source,
                  'Tracking performance = RMS of Δx and of Δv over the whole run (the transient '
                  "from rest included, the harder comparison): every listed law's must be below "
                  f"{name}'s. Setpoint regulation (the paper's exception) is not part of this "
                  'scenario.')
    reason = _missing(ev, [baseline, *laws])
    if reason:
        return _with(claim, _na(key, ev.dof_names, reason))
    base = ev.runs[baseline]
    checks = []
    for d, dof in enumerate(base.dof_names):
        values: dict[str, float] = {}
        worst = {'dx': 0.0, 'dv': 0.0}
        for law in laws:
            run = ev.runs[law]
            for sig in ('dx', 'dv'):
                ratio = _rms(getattr(run, sig)[:, d]) / _rms(getattr(base, sig)[:, d])
                values[f'{law}_{sig}_over_{baseline}'] = float(ratio)
                worst[sig] = max(worst[sig], ratio)
        ok = worst['dx'] < 1.0 and worst['dv'] < 1.0
        checks.append(Check(key, dof, values,
                            f'worst RMS ratio to {name}: Δx {worst["dx"]:.3f}, '
                            f'Δv {worst["dv"]:.3f}', 'ratio < 1', _verdict(ok)))
    return _with(claim, checks)


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e))))


def combined(key: str, statement: str, source: str, justification: str,
             parts: Sequence[Claim], dofs: Sequence[str]) -> Claim:
    """A conclusion that holds when every part holds, per DOF."""
    checks = []
    for name in dofs:
        rows = [c for p in parts for c in p.checks if c.dof == name]
        verdicts = {r.verdict for r in rows}
        verdict = FAIL if FAIL in verdicts else (PASS if verdicts == {PASS} else NA)
        checks.append(Check(key, name, {}, ', '.join(
            f'{r.claim} {r.verdict}' for r in rows), 'all parts PASS', verdict))
    return Claim(key, statement, source, justification, tuple(checks))


def _with(claim: Claim, checks: Sequence[Check]) -> Claim:
    return Claim(claim.key, claim.statement, claim.source, claim.justification, tuple(checks))


def evaluate_claims(ev: Evidence) -> list[Claim]:
    """Every claim of Section 4 and of the conclusion, in the paper's order; the claims of
    the PID baseline (7) follow PD's, and its comparison the conclusion's with PD."""
    dofs = ev.dof_names
    section4 = [pd_bounded(ev), pd_lasting_error(ev), pd_bounded(ev, 'pid'),
                pd_lasting_error(ev, 'pid'), pid_offset(ev), el_tracks(ev), nl_velocity(ev),
                nl_position(ev)]
    per_law: dict[str, list[Claim]] = {}
    for law in ADAPTIVE:
        per_law[law] = [adaptive_velocity(ev, law), adaptive_estimates(ev, law)]
        if law != 'eanl':
            per_law[law].append(adaptive_position_offset(ev, law))
    per_law['eanl'].append(eanl_position(ev))
    for law in ADAPTIVE:
        section4 += per_law[law]
    conclusion = [
        outperform_pd(ev, ('el', 'nl'), 'fixed_vs_pd',
                      'EL and NL provide exact tracking, outperforming PD',
                      'Conclusion'),
        combined('adaptive_conclusion', 'The adaptive laws all provide asymptotically exact '
                 'velocity tracking; the estimates remain bounded and converge to fixed values',
                 'Conclusion', 'Holds when the Δv and Ψ̂ rows of AEL, ANL and εANL all pass.',
                 [c for law in ADAPTIVE for c in per_law[law][:2]], dofs),
        combined('eanl_conclusion', 'The position error term in the εANL update gives '
                 'asymptotically exact position tracking', 'Conclusion',
                 'Holds when ANL (without the term) keeps its offset and εANL (with it) drives '
                 'Δx to zero: rows anl_dx and eanl_dx.',
                 [per_law['anl'][2], per_law['eanl'][2]], dofs),
        outperform_pd(ev, MODEL_BASED, 'model_based_vs_pd',
                      'Model-based laws give superior tracking to PD', 'Abstract, Sec. 5'),
        outperform_pd(ev, MODEL_BASED, 'model_based_vs_pid',
                      'Model-based laws give superior tracking to the PID baseline (7) as well',
                      'Sec. 1.2 (7), Sec. 5; beyond the paper', baseline='pid'),
    ]
    return section4 + conclusion


__all__ = ['ADAPTIVE', 'BASELINES', 'Check', 'Claim', 'Evidence', 'FAIL', 'LawRun',
           'MODEL_BASED', 'NA', 'PASS', 'evaluate_claims']

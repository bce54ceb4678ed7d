"""The PID claims of rov_control.analysis.claims judge what they say: on made-up records with a
known mean error, pid_offset passes when PD's mean is b / k_p and PID's zero, and fails
otherwise (the check can fail); without PID in the study every PID row is N/A."""

from __future__ import annotations

import numpy as np

from rov_control.analysis.claims import (evaluate_claims, Evidence, FAIL, LawRun, NA, PASS,
                                         pid_offset)

T = 0.01
KP = 100.0
B = -2.0                                   # b / k_p = -0.02
N = int(240.0 / T)                         # four 60 s windows


def law_run(law: str, mean_dx: float) -> LawRun:
    t = np.arange(N) * T
    dx = (mean_dx + 0.1 * np.sin(2.0 * np.pi * t / 20.0))[:, None]
    dv = (0.1 * 2.0 * np.pi / 20.0 * np.cos(2.0 * np.pi * t / 20.0))[:, None]
    return LawRun(law, ('heave',), T, dx, dv, KP * dx, None, np.array([KP]), np.zeros((1, 4)),
                  np.zeros((1, 4)), np.zeros(1), np.array([[100.0, 0.0, 0.0, B]]))


def check(pd_mean: float, pid_mean: float) -> str:
    runs = {'pd': law_run('pd', pd_mean), 'pid': law_run('pid', pid_mean)}
    (row,) = pid_offset(Evidence(runs, {})).checks
    return row.verdict


def test_pid_offset_passes_on_the_predicted_means_and_fails_otherwise():
    assert check(B / KP, 0.0) == PASS
    assert check(B / KP, 0.5 * B / KP) == FAIL         # PID kept half the offset
    assert check(0.0, 0.0) == FAIL                     # PD without its offset: not (10)
    assert check(1.05 * B / KP, 0.0) == FAIL           # 5% off b / k_p


def test_without_pid_the_pid_rows_are_na_and_the_pd_rows_unchanged():
    runs = {'pd': law_run('pd', B / KP)}
    claims = {c.key: c for c in evaluate_claims(Evidence(runs, {}))}
    for key in ('pid_bounded', 'pid_lasting', 'pid_offset', 'model_based_vs_pid'):
        assert claims[key].verdict == NA, key
        assert 'PID not in this study' in claims[key].checks[0].summary
    assert claims['pd_bounded'].verdict == PASS

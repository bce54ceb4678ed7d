"""The control sample of docs/design.md's sampled-data loop, written once for every loop.

At each sample t_k = k T the controller reads (x_k, v_k) and the reference (x_d, v_d, vd')(t_k),
forms dx, dv (9) in its frame (:mod:`rov_control.core.tracking_errors`) and then, per loop
(run i, DOF j), :func:`control_samples` (the loops of one sample together):

1. law: tau_k of the loop's law with the estimates Psi^_k (and PID's integral I_k), and the
   Euler step Psi^+ = Psi^_k + T Psi^'(t_k) of (25), (31) or (34) (:func:`law_step`);
2. command limit: tau_k clipped to +-``command_limit`` (the controller node's ``max_thrust``;
   inf offline, where the clip is a no-op);
3. actuator: the thrusters' set value u_k = saturate(rate_limit(dead_band(tau_k))) and whether
   it clipped (:mod:`rov_sim.thrusters`), skipped with the model off;
4. PID: I_{k+1} = I_k + T dx_k, held while saturated (:func:`rov_control.core.laws.pid_integral`);
5. guard: the safeguards turn Psi^+ into Psi^_{k+1} (:mod:`rov_control.core.safeguards`).

The plant then holds u_k over [t_k, t_{k+1}) and integrates (4). The offline kernels
(:mod:`rov_control.batch`) and the controller node (:mod:`rov_control.core.loop`, driven by
:mod:`rov_control.ros.controller_cycle`) all call this one compiled function, so a lockstep ROS
run and an offline run of one scenario give one answer. With every option off each sample
performs exactly the floating-point operations of the paper's laws.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from rov_control.core.laws import (adaptation_rate, ael, anl, el, Errors, Law, nl, pd, pid,
                                   pid_integral)
from rov_control.core.loop_arrays import Controller, Loop, LoopState
from rov_control.core.safeguards import guard_update, is_guarded, project_estimates
from rov_sim.arrays import BoolArray, FloatArray
from rov_sim.jit import jit, jit_inline
from rov_sim.thrusters import actuator_output, dead_band

PD, PID, EL, NL = int(Law.PD), int(Law.PID), int(Law.EL), int(Law.NL)
AEL, ANL, EANL = int(Law.AEL), int(Law.ANL), int(Law.EANL)


DX, DV, V, V_D, VD_DOT = range(5)
"""The columns of :attr:`Samples.errors`: the fields of :class:`rov_control.core.laws.Errors`."""


class Samples(NamedTuple):
    """One sample of n loops at once: slot s is loop (run[s], dof[s]) and slot s of the
    :class:`LoopState`; the caller fills ``errors`` (and ``live``), :func:`control_samples`
    the commands.

    The loops of a sample are taken together because each use of the groups of arrays in a
    compiled function costs two reference-count updates per array, more than the law itself:
    one :func:`control_samples` per sample of n loops pays that once (docs/performance.md)."""

    run: np.ndarray        # (n,) int64 i of each slot
    dof: np.ndarray        # (n,) int64 j of each slot
    live: BoolArray        # (n,) the slots to sample (a stopped loop is skipped)
    errors: FloatArray     # (n, 5) dx, dv, v, v_d, vd' (:class:`Errors`) of the sample
    tau: FloatArray        # (n,) tau_k [N | N m], the command (after the command limit)
    u: FloatArray          # (n,) u_k, the thrusters' set value (tau_k with the model off)
    saturated: BoolArray   # (n,) tau_k was clipped by the command limit or the thrusters
    clipped: BoolArray     # (n,) tau_k was beyond the command limit
    finite: BoolArray      # (n,) the law's tau_k and Psi^+ were finite


@jit
def new_samples(run: np.ndarray, dof: np.ndarray) -> Samples:
    """The samples of the loops (run[s], dof[s]), every slot live."""
    n = run.shape[0]
    return Samples(run.astype(np.int64), dof.astype(np.int64), np.ones(n, dtype=np.bool_),
                   np.zeros((n, 5)), np.zeros(n), np.zeros(n), np.zeros(n, dtype=np.bool_),
                   np.zeros(n, dtype=np.bool_), np.ones(n, dtype=np.bool_))


@jit_inline
def set_errors(samples: Samples, s: int, dx: float, v: float, v_d: float,
               vd_dot: float) -> None:
    """The errors of slot s from dx (9), the velocity read v and the reference's v_d, vd':
    dv = v_d - v."""
    row = samples.errors
    row[s, DX] = dx
    row[s, DV] = v_d - v
    row[s, V] = v
    row[s, V_D] = v_d
    row[s, VD_DOT] = vd_dot


@jit_inline
def errors_of(samples: Samples, s: int) -> Errors:
    """The errors of slot s."""
    row = samples.errors
    return Errors(row[s, DX], row[s, DV], row[s, V], row[s, V_D], row[s, VD_DOT])


Psi4 = tuple[float, float, float, float]
"""Psi^ = [m, d_Q, d_L, b] of one loop as four scalars (no array: see :func:`law_step`)."""


@jit
def law_step(controller: Controller, i: int, j: int, e: Errors, psi_hat: Psi4,
             integral: float, period: float) -> tuple[float, Psi4]:
    """(tau_k, Psi^+) of loop (i, j)'s law for the errors ``e``: Psi^+ is the Euler step
    (``period`` [s]) of the update law; non-adaptive laws return psi_hat unchanged.
    ``integral`` is PID's I_k. Scalars in and out: a view of an array row per loop and sample
    would cost two reference-count updates each."""
    c = controller
    code = c.law[i, j]
    kp, kd = c.kp[i, j], c.kd[i, j]
    if code == PD:
        return pd(e.dx, e.dv, kp, kd), psi_hat
    if code == PID:
        return pid(e.dx, e.dv, integral, kp, kd, c.ki[i, j]), psi_hat
    if code == EL or code == NL:
        m = c.model
        model = (m[i, j, 0], m[i, j, 1], m[i, j, 2], m[i, j, 3])
        return (el(e, model, kp, kd) if code == EL else nl(e, model, kp, kd)), psi_hat
    if code == AEL:
        tau = ael(e, psi_hat, kp, kd)
        q = e.v * np.abs(e.v)                      # X of (23)
        eps = 0.0                                  # (25)
    else:
        tau = anl(e, psi_hat, kp, kd)
        q = e.v_d * np.abs(e.v_d)                  # X of (29)
        eps = c.epsilon[i, j] if code == EANL else 0.0     # (34), else (31)
    g = c.gamma
    return tau, (psi_hat[0] + period * adaptation_rate(g[i, j, 0], e.vd_dot, e.dv, e.dx, eps),
                 psi_hat[1] + period * adaptation_rate(g[i, j, 1], q, e.dv, e.dx, eps),
                 psi_hat[2] + period * adaptation_rate(g[i, j, 2], e.v_d, e.dv, e.dx, eps),
                 psi_hat[3] + period * adaptation_rate(g[i, j, 3], 1.0, e.dv, e.dx, eps))


@jit_inline
def control_samples(loop: Loop, state: LoopState, samples: Samples) -> None:
    """One control sample of every live slot of ``samples``: steps 1-5 of the module
    docstring. Advances each slot to Psi^_{k+1}, I_{k+1} and u_k."""
    c, th = loop.controller, loop.thrusters
    for s in range(samples.run.shape[0]):
        if not samples.live[s]:
            continue
        i, j = samples.run[s], samples.dof[s]
        e = errors_of(samples, s)
        code = c.law[i, j]
        psi = state.psi
        tau, psi_plus = law_step(c, i, j, e, (psi[s, 0], psi[s, 1], psi[s, 2], psi[s, 3]),
                                 state.integral[s], loop.period)
        finite = (math.isfinite(tau) and math.isfinite(psi_plus[0])
                  and math.isfinite(psi_plus[1]) and math.isfinite(psi_plus[2])
                  and math.isfinite(psi_plus[3]))
        limit = loop.command_limit[i, j]
        clipped = abs(tau) > limit
        if clipped:
            tau = limit if tau > 0.0 else -limit
        u = tau
        saturated = clipped
        band = th.band[i, j]
        if band > 0.0 or th.rate_step[i, j] < math.inf or th.limit[i, j] < math.inf:
            u = actuator_output(tau, state.u_prev[s], band, th.rate_step[i, j], th.limit[i, j])
            saturated = saturated or u != dead_band(tau, band)
            state.u_prev[s] = u
        if code == PID:
            state.integral[s] = pid_integral(state.integral[s], e.dx, tau, saturated,
                                             loop.period)
        if state.guarded[s]:
            eps = c.epsilon[i, j] if code == EANL else 0.0
            psi_next = state.psi_next[s]
            for p in range(4):
                psi_next[p] = psi_plus[p]
            guard_update(loop, i, j, psi[s], psi_next, saturated, e.dv + eps * e.dx)
            for p in range(4):
                psi[s, p] = psi_next[p]
        else:
            psi[s, 0], psi[s, 1], psi[s, 2], psi[s, 3] = psi_plus
        samples.tau[s] = tau
        samples.u[s] = u
        samples.saturated[s] = saturated
        samples.clipped[s] = clipped
        samples.finite[s] = finite


@jit
def start_loop(loop: Loop, state: LoopState, i: int, j: int, s: int) -> None:
    """Slot ``s`` at the start of loop (i, j): Psi^(0) (projected onto the safeguards' bounds
    where they act), I = 0, u = 0."""
    state.guarded[s] = is_guarded(loop, i, j)
    for p in range(4):
        state.psi[s, p] = loop.controller.psi_hat0[i, j, p]
    if state.guarded[s]:
        project_estimates(loop, i, j, state.psi[s])
    state.integral[s] = 0.0
    state.u_prev[s] = 0.0

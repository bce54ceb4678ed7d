"""The parts of a simulated sample around the control sample, shared by the three kernels.

Per sample k, for the loops (run i, DOF j) of a :class:`rov_control.core.sampled_data.Samples`
at once: :func:`read_samples` is what the controller reads (sensor noise, measurement delay,
the velocity estimate of position-only sensing; :mod:`rov_sim.sensing`), :func:`currents_at`
the Gauss-Markov current; per loop, :func:`accumulate` adds the sample to the loop's metrics
(the named columns of :data:`ALL_METRICS`), :func:`record_sample` and
:func:`record_estimates` write its records, :func:`out_of_bounds` is the divergence test that
stops a loop. The control sample itself is
:func:`rov_control.core.sampled_data.control_samples`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rov_control.batch.kernel_types import Disturbance, Records, Sensing, Streams
from rov_control.core.loop_arrays import Loop, LoopState
from rov_control.core.sampled_data import Samples, start_loop
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.disturbance import gauss_markov_step
from rov_sim.jit import jit, jit_inline
from rov_sim.sensing import (CHANNEL_CURRENT, CHANNEL_SENSOR, normal_pair, stream_key,
                             velocity_estimate)

METRICS = ('sum_dx2', 'sum_dv2', 'max_abs_dx', 'max_abs_dv', 'sum_abs_tau', 'sum_tau2',
           'final_sum_dx2', 'final_sum_dv2', 'final_max_abs_dx', 'final_max_abs_dv',
           'max_abs_tau', 'diverged_at', 'steps')
"""The metrics of every loop, over the errors the controller sees (``final_*``: over the final
window); ``diverged_at`` the sample after which the loop stopped (0: it did not)."""
OPTION_METRICS = ('sum_abs_tau_applied', 'saturated_steps', 'sum_true_dx2', 'sum_true_dv2')
"""The metrics of the options: applied thrust, saturated samples, the true errors' squares."""
ALL_METRICS = METRICS + OPTION_METRICS
"""The columns of the kernels' metrics array (B, D, len(ALL_METRICS))."""
(S_DX2, S_DV2, MX_DX, MX_DV, S_TAU, S_TAU2, F_DX2, F_DV2, F_MX_DX, F_MX_DV, MX_TAU, DIVERGED,
 STEPS, S_TAU_A, N_SAT, S_TDX2, S_TDV2) = range(len(ALL_METRICS))


class Observed(NamedTuple):
    """What one sample adds to a loop's metrics."""

    dx: float          # the errors the controller sees
    dv: float
    tau: float         # the command tau_k
    applied: float     # the thrust the thrusters apply at t_k
    true_dx: float     # the errors of the true state (= dx, dv without sensing options)
    true_dv: float
    saturated: bool


@jit
def accumulate(row: FloatArray, o: Observed, final: bool, k: int) -> None:
    """Add sample k to one loop's metrics ``row`` (len(ALL_METRICS)); ``final``: k is in the
    final window."""
    row[S_DX2] += o.dx * o.dx
    row[S_DV2] += o.dv * o.dv
    row[MX_DX] = max(row[MX_DX], abs(o.dx))
    row[MX_DV] = max(row[MX_DV], abs(o.dv))
    row[S_TAU] += abs(o.tau)
    row[S_TAU2] += o.tau * o.tau
    row[MX_TAU] = max(row[MX_TAU], abs(o.tau))
    if final:
        row[F_DX2] += o.dx * o.dx
        row[F_DV2] += o.dv * o.dv
        row[F_MX_DX] = max(row[F_MX_DX], abs(o.dx))
        row[F_MX_DV] = max(row[F_MX_DV], abs(o.dv))
    row[S_TAU_A] += abs(o.applied)
    row[S_TDX2] += o.true_dx * o.true_dx
    row[S_TDV2] += o.true_dv * o.true_dv
    if o.saturated:
        row[N_SAT] += 1.0
    row[STEPS] = k + 1


@jit
def out_of_bounds(x: float, v: float, divergence: float, x_d_next: float,
                  error_limit: float) -> bool:
    """A loop stops: |x| or |v| above ``divergence`` or not finite, or the true position error
    |x_d(t_{k+1}) - x| (not wrapped) above ``error_limit`` (x_d_next NaN: no next sample)."""
    if not (abs(x) <= divergence and abs(v) <= divergence):
        return True
    return x_d_next == x_d_next and not abs(x_d_next - x) <= error_limit


class Readings(NamedTuple):
    """What the sensing of a run's loops keeps, per slot s (L = the run's delay)."""

    buf_x: FloatArray      # (L + 1, S) the last positions read, a ring
    buf_v: FloatArray      # (L + 1, S)
    v_hat: FloatArray      # (S,) the velocity estimate
    x_prev: FloatArray     # (S,) the previous position read
    keys: IntArray         # (S, 4) the keys of the sensor and current streams


@jit
def new_readings(delay: int, slots: int) -> Readings:
    return Readings(np.empty((delay + 1, slots)), np.empty((delay + 1, slots)),
                    np.zeros(slots), np.zeros(slots), np.zeros((slots, 4), dtype=np.int64))


@jit
def start_readings(streams: Streams, readings: Readings, i: int, j: int, s: int) -> None:
    """The stream keys of loop (i, j) into slot ``s``; v^ = 0."""
    keys = readings.keys[s]
    keys[0], keys[1] = stream_key(streams.seed[i], streams.stream[i], j, CHANNEL_SENSOR)
    keys[2], keys[3] = stream_key(streams.seed[i], streams.stream[i], j, CHANNEL_CURRENT)
    readings.v_hat[s] = 0.0


@jit
def start_samples(loop: Loop, state: LoopState, streams: Streams, readings: Readings,
                  samples: Samples, sensing: Sensing, disturbance: Disturbance,
                  g: FloatArray) -> tuple[bool, bool]:
    """Every slot of ``samples`` at the start of its loop (:func:`start_loop`,
    :func:`start_readings`) and the first draw of its current into g; returns (sensed: some
    slot reads other than the state, drifting: some slot has a Gauss-Markov current)."""
    for s in range(samples.run.shape[0]):
        i, j = samples.run[s], samples.dof[s]
        start_loop(loop, state, i, j, s)
        start_readings(streams, readings, i, j, s)
    drifting = gauss_markov(disturbance, samples)
    if drifting:
        currents_at(disturbance, readings, samples, 0, g)
    return senses(sensing, samples), drifting


@jit
def senses(sensing: Sensing, samples: Samples) -> bool:
    """Whether the controller of some slot reads other than the state (noise, delay, v^):
    else :func:`read_samples` is the identity and the kernels skip it (a call that takes the
    groups of arrays is not free: docs/design.md, "The control sample is written once")."""
    for s in range(samples.run.shape[0]):
        i, j = samples.run[s], samples.dof[s]
        if (sensing.sigma_x[i, j] > 0.0 or sensing.sigma_v[i, j] > 0.0 or sensing.delay[i] > 0
                or sensing.vel_gain[i, j] >= 0.0):
            return True
    return False


@jit
def gauss_markov(disturbance: Disturbance, samples: Samples) -> bool:
    """Whether some slot has a Gauss-Markov current (else :func:`currents_at` gives zeros)."""
    for s in range(samples.run.shape[0]):
        if disturbance.gm_sigma[samples.run[s], samples.dof[s]] > 0.0:
            return True
    return False


@jit
def read_samples(sensing: Sensing, readings: Readings, samples: Samples, k: int,
                 state: tuple[FloatArray, FloatArray], period: float, is_angle: BoolArray,
                 read: tuple[FloatArray, FloatArray]) -> None:
    """(x~, v~) the controller reads at sample k, into ``read`` (n,), of every live slot s
    (loop (run[s], dof[s]) of ``samples``) in the state (x, v) (n,): with noise, then the
    reading of sample k - delay, then (position-only sensing) v^ in place of v~."""
    x, v = state
    x_read, v_read = read
    for s in range(samples.run.shape[0]):
        if not samples.live[s]:
            continue
        i, j = samples.run[s], samples.dof[s]
        xm = x[s]
        vm = v[s]
        if sensing.sigma_x[i, j] > 0.0 or sensing.sigma_v[i, j] > 0.0:
            z0, z1 = normal_pair(readings.keys[s, 0], readings.keys[s, 1], k)
            xm = x[s] + sensing.sigma_x[i, j] * z0
            vm = v[s] + sensing.sigma_v[i, j] * z1
        lag = sensing.delay[i]
        if lag > 0:
            slot = k % (lag + 1)
            readings.buf_x[slot, s] = xm
            readings.buf_v[slot, s] = vm
            src = (k - lag) % (lag + 1) if k >= lag else 0
            xm = readings.buf_x[src, s]
            vm = readings.buf_v[src, s]
        gain = sensing.vel_gain[i, j]
        if gain >= 0.0:
            if k > 0:
                readings.v_hat[s] = velocity_estimate(readings.v_hat[s], readings.x_prev[s],
                                                      xm, gain, period, is_angle[j])
            readings.x_prev[s] = xm
            vm = readings.v_hat[s]
        x_read[s] = xm
        v_read[s] = vm


@jit
def currents_at(disturbance: Disturbance, readings: Readings, samples: Samples, k: int,
                g: FloatArray) -> None:
    """The Gauss-Markov part of the current of every live slot at sample k, in place in g
    (n,) from its value at k - 1 (k = 0: its first draw); 0 without one."""
    for s in range(samples.run.shape[0]):
        if not samples.live[s]:
            continue
        i, j = samples.run[s], samples.dof[s]
        sigma = disturbance.gm_sigma[i, j]
        if not sigma > 0.0:
            g[s] = 0.0
            continue
        z = normal_pair(readings.keys[s, 2], readings.keys[s, 3], k)[0]
        g[s] = sigma * z if k == 0 else gauss_markov_step(g[s], disturbance.gm_decay[i, j],
                                                          sigma, z)


@jit_inline
def record_sample(records: Records, m: int, i: int, j: int,
                  values: tuple[float, float, float, float, float, float]) -> None:
    """Record m of loop (i, j): ``values`` = (x, v, tau_k, the applied thrust, dx, dv)."""
    x, v, tau, applied, dx, dv = values
    records.x[m, i, j] = x
    records.v[m, i, j] = v
    records.tau[m, i, j] = tau
    records.tau_applied[m, i, j] = applied
    records.dx[m, i, j] = dx
    records.dv[m, i, j] = dv


@jit_inline
def record_estimates(records: Records, m: int, i: int, j: int, psi: FloatArray,
                     s: int) -> None:
    """Record m of loop (i, j)'s Psi^_k: row s of ``psi`` (S, 4), before the sample."""
    for p in range(4):
        records.psi_hat[m, i, j, p] = psi[s, p]

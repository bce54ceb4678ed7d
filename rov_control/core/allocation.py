"""Thrust allocation: the thrusts f (n,) [N] that produce a wrench tau (6,) [N, N m], tau = T f.

T (6, n) comes from the thrusters' geometry, column j = [d_j; r_j x d_j]
(:func:`allocation_matrix`, defined beside the plant in :mod:`rov_sim.vehicle`, which needs it
too). Three methods (:class:`Method`, a parameter):

- ``PSEUDO_INVERSE``: f = T^+ tau (the least-norm thrusts), each then clipped to its limits
  f_min <= f <= f_max, as the thrusters would clip it: the wrench produced loses its direction
  when one saturates.
- ``SCALED``: f = k T^+ tau with the largest common k <= 1 that keeps every thruster within its
  limits (asymmetric: the T200 pushes 51 N forward and 40 N reverse), so T f = k tau keeps the
  wrench's direction and shortens it. ArduSub scales its two thruster groups (vertical: roll,
  pitch, heave; horizontal: yaw, surge, sway) each on its own; on the Heavy the horizontal
  thrusters sit 85 mm below the origin and also roll and pitch the vehicle, so only one scale
  for all keeps the whole wrench's direction.
- ``QP``: min f^T W f + s^T Q s subject to T f = tau + s, f_min <= f <= f_max; the slack s
  (the residual) is what the thrusters cannot produce, weighted by Q (6,) per DOF, and W (n,)
  weighs the thrusts. Eliminating s = T f - tau leaves a box-constrained QP in f,
  min f^T (W + T^T Q T) f - 2 tau^T Q T f, solved by DAQP (Arnstroem, Bemporad, Axehill 2022:
  a dual active-set solver for small dense QPs in C, ``daqp`` on PyPI). Chosen by
  ``bench/bench_allocation.py`` among DAQP, quadprog, OSQP, proxsuite, PIQP and a numpy
  active-set baseline on the BlueROV2 Heavy (2 vCPUs, loaded): DAQP 8.6 us median / 27 us
  p99 per solve, quadprog 15 / 44, PIQP 19 / 208, OSQP 61 / 4172, proxsuite about 2900 us
  median (as wrapped there), the baseline 132 us. DAQP and quadprog agree with the baseline to
  1e-8 N; the interior-point and ADMM solvers miss it by up to 2 N and 0.45 N while reporting
  success (Q / W = 1e6 makes the Hessian ill-conditioned; the active-set solvers are exact on
  it). DAQP is the fastest of the exact ones, takes simple bounds natively (quadprog needs
  them as 2n general inequalities) and has no dependency.

A failed thruster is taken out: its column is removed, the others are allocated on the rest of
T (its f is 0). :class:`Allocator` caches T^+ (and the QP's Hessian) per set of failed
thrusters. :func:`allocate_scaled` and :func:`allocate_clipped` are compiled, for the batch
kernels: they take the T^+ (n, 6) of :func:`pseudo_inverse`, in which a failed thruster's row
is zero.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any, Callable, NamedTuple

import daqp
import numpy as np

from rov_sim.arrays import BoolArray, FloatArray
from rov_sim.jit import jit, jit_inline
from rov_sim.vehicle import allocation_matrix

__all__ = ['allocate', 'allocate_clipped', 'allocate_scaled', 'Allocation',
           'allocation_arrays', 'allocation_matrix', 'AllocationWeights', 'Allocator', 'Method',
           'method_from_name', 'pseudo_inverse']


class Method(IntEnum):
    """How :class:`Allocator` allocates (the codes the compiled kernels take)."""

    PSEUDO_INVERSE = 0
    SCALED = 1
    QP = 2


METHOD_NAMES: dict[str, Method] = {'pseudo_inverse': Method.PSEUDO_INVERSE,
                                   'scaled': Method.SCALED, 'qp': Method.QP}


def method_from_name(name: str) -> Method:
    """The :class:`Method` of a parameter value (``pseudo_inverse``, ``scaled``, ``qp``)."""
    try:
        return METHOD_NAMES[name]
    except KeyError:
        raise ValueError(f'unknown allocation method {name!r} (expected one of '
                         f'{sorted(METHOD_NAMES)})') from None


class AllocationWeights(NamedTuple):
    """The QP's weights: ``thrust`` W (n,) [1/N^2 of cost per N^2] and ``slack`` Q (6,)."""

    thrust: FloatArray
    slack: FloatArray


DEFAULT_SLACK_WEIGHT = 1.0e6
"""Q per DOF against W = 1 per thruster: a residual of 1 N costs as much as 1000 N of thrust,
so the QP meets a feasible tau to about 1e-6 of it and trades only where it must."""


def default_weights(n: int) -> AllocationWeights:
    return AllocationWeights(np.ones(n), np.full(6, DEFAULT_SLACK_WEIGHT))


def pseudo_inverse(T: FloatArray, failed: BoolArray | None = None) -> FloatArray:
    """T^+ (n, 6) of the healthy columns of T (6, n); a failed thruster's row is zero."""
    n = T.shape[1]
    healthy = np.ones(n, dtype=bool) if failed is None else ~np.asarray(failed, dtype=bool)
    out = np.zeros((n, 6))
    if healthy.any():
        out[healthy] = np.linalg.pinv(T[:, healthy])
    return np.ascontiguousarray(out)


@jit_inline
def _row_times(T_pinv: FloatArray, j: int, tau: FloatArray) -> float:
    """(T^+ tau)_j."""
    fj = 0.0
    for i in range(6):
        fj += T_pinv[j, i] * tau[i]
    return fj


@jit
def allocate_scaled(T_pinv: FloatArray, f_min: FloatArray, f_max: FloatArray, tau: FloatArray,
                    out: FloatArray) -> float:
    """out (n,) = k T^+ tau [N] with the largest k in (0, 1] for which every thrust is within
    [f_min, f_max]; returns k (1: no thruster saturates). T f = k tau keeps tau's direction
    when T^+ is an exact inverse (T of full rank)."""
    n = T_pinv.shape[0]
    scale = 1.0
    for j in range(n):
        fj = _row_times(T_pinv, j, tau)
        out[j] = fj
        if fj > f_max[j]:
            scale = min(scale, f_max[j] / fj)
        elif fj < f_min[j]:
            scale = min(scale, f_min[j] / fj)
    if scale < 1.0:
        for j in range(n):
            out[j] *= scale
    return scale


@jit
def allocate_clipped(T_pinv: FloatArray, f_min: FloatArray, f_max: FloatArray, tau: FloatArray,
                     out: FloatArray) -> int:
    """out (n,) = clip(T^+ tau, f_min, f_max) [N]; returns how many thrusts were clipped."""
    n = T_pinv.shape[0]
    clipped = 0
    for j in range(n):
        fj = _row_times(T_pinv, j, tau)
        if fj > f_max[j]:
            fj = f_max[j]
            clipped += 1
        elif fj < f_min[j]:
            fj = f_min[j]
            clipped += 1
        out[j] = fj
    return clipped


class Allocation(NamedTuple):
    """The compiled pseudo-inverse allocation of one thruster set (:func:`allocation_arrays`),
    what :func:`allocate` takes: the offline vehicle kernel and the controller node alike."""

    t: FloatArray            # (6, n) T, the columns of failed thrusters zero
    t_pinv: FloatArray       # (n, 6) T^+ of the healthy columns, failed rows zero
    f_min: FloatArray        # (n,) the thrusters' limits [N]
    f_max: FloatArray        # (n,)
    scaled: bool             # SCALED into the limits (else PSEUDO_INVERSE, clipped)


def allocation_arrays(T: Any, f_min: Any, f_max: Any, failed: Any, scaled: bool) -> Allocation:
    """The :class:`Allocation` of T (6, n) with the thrusters ``failed`` (n,) taken out."""
    mask = np.asarray(failed, dtype=bool)
    t = np.array(T, dtype=float)
    t[:, mask] = 0.0
    return Allocation(np.ascontiguousarray(t), pseudo_inverse(np.asarray(T, dtype=float), mask),
                      np.ascontiguousarray(f_min, dtype=float),
                      np.ascontiguousarray(f_max, dtype=float), bool(scaled))


@jit
def allocate(allocation: Allocation, tau: FloatArray, out: FloatArray) -> bool:
    """out (n,) [N] the SCALED or the PSEUDO_INVERSE (clipped) thrusts of tau (6,) [N | N m];
    returns whether the thrusters could not give tau (scaled down, or a thrust clipped)."""
    if allocation.scaled:
        return allocate_scaled(allocation.t_pinv, allocation.f_min, allocation.f_max, tau,
                               out) < 1.0
    return allocate_clipped(allocation.t_pinv, allocation.f_min, allocation.f_max, tau,
                            out) > 0


@jit
def _residual(T: FloatArray, f: FloatArray, tau: FloatArray, out: FloatArray) -> None:
    """out (6,) = T f - tau."""
    for i in range(6):
        acc = -tau[i]
        for j in range(f.shape[0]):
            acc += T[i, j] * f[j]
        out[i] = acc


@jit
def _allocate_pinv(T: FloatArray, T_pinv: FloatArray, f_min: FloatArray, f_max: FloatArray,
                   tau: FloatArray, scaled: bool, f: FloatArray, residual: FloatArray) -> None:
    """The SCALED (or the PSEUDO_INVERSE) thrusts into f and their residual, in one call."""
    if scaled:
        allocate_scaled(T_pinv, f_min, f_max, tau, f)
    else:
        allocate_clipped(T_pinv, f_min, f_max, tau, f)
    _residual(T, f, tau, residual)


class _Healthy(NamedTuple):
    """What the allocator keeps per set of failed thrusters."""

    T_pinv: FloatArray              # (n, 6), failed rows zero
    columns: Any                    # indices of the healthy thrusters
    qp: Any                         # the QP of the healthy thrusters, built on first use


class Allocator:
    """Allocates a wrench onto the thrusters of T (6, n) within f_min, f_max (n,) [N].

    ``allocate(tau, failed)`` returns the thrusts f (n,) [N] and the residual T f - tau (6,)
    (zero when the wrench is produced; for ``SCALED`` (k - 1) tau). ``failed`` (n,) marks the
    thrusters taken out (their f is 0).
    """

    def __init__(self, T: Any, f_min: Any, f_max: Any, method: Method | str = Method.SCALED,
                 weights: AllocationWeights | None = None) -> None:
        self.T = np.ascontiguousarray(T, dtype=float)
        if self.T.ndim != 2 or self.T.shape[0] != 6:
            raise ValueError(f'T must be (6, n) (got {self.T.shape})')
        n = self.T.shape[1]
        self.f_min = np.ascontiguousarray(np.broadcast_to(f_min, (n,)), dtype=float)
        self.f_max = np.ascontiguousarray(np.broadcast_to(f_max, (n,)), dtype=float)
        if not (np.all(self.f_min < 0.0) and np.all(self.f_max > 0.0)):
            raise ValueError('the limits must satisfy f_min < 0 < f_max for every thruster')
        self.method = method_from_name(method) if isinstance(method, str) else Method(method)
        self.weights = default_weights(n) if weights is None else AllocationWeights(
            np.asarray(weights.thrust, dtype=float), np.asarray(weights.slack, dtype=float))
        if self.weights.thrust.shape != (n,) or self.weights.slack.shape != (6,):
            raise ValueError(f'weights: thrust needs {n} values and slack 6')
        if np.any(self.weights.thrust <= 0) or np.any(self.weights.slack <= 0):
            raise ValueError('weights must be > 0')
        self._healthy: dict[bytes, _Healthy] = {}
        self._none_failed = np.zeros(n, dtype=bool)

    @property
    def n(self) -> int:
        return int(self.T.shape[1])

    def _for(self, failed: BoolArray) -> _Healthy:
        key = failed.tobytes()
        entry = self._healthy.get(key)
        if entry is None:
            entry = _Healthy(pseudo_inverse(self.T, failed), np.flatnonzero(~failed), None)
            self._healthy[key] = entry
        return entry

    def allocate(self, tau: Any, failed: Any = None) -> tuple[FloatArray, FloatArray]:
        """(f (n,) [N], T f - tau (6,)) for the wrench tau (6,) [N, N m]."""
        tau = np.ascontiguousarray(tau, dtype=float)
        mask = self._none_failed if failed is None else np.asarray(failed, dtype=np.bool_)
        entry = self._for(mask)
        f = np.empty(self.n)
        residual = np.empty(6)
        if self.method != Method.QP:
            _allocate_pinv(self.T, entry.T_pinv, self.f_min, self.f_max, tau,
                           self.method == Method.SCALED, f, residual)
            return f, residual
        f[:] = 0.0
        if entry.columns.size:
            solve = entry.qp
            if solve is None:
                solve = self._build_qp(entry.columns)
                self._healthy[mask.tobytes()] = entry._replace(qp=solve)
            f[entry.columns] = solve(tau)
        _residual(self.T, f, tau, residual)
        return f, residual

    def _build_qp(self, columns: Any) -> Callable[[FloatArray], FloatArray]:
        return box_qp(self.T[:, columns], self.weights.thrust[columns], self.weights.slack,
                      self.f_min[columns], self.f_max[columns])


def qp_matrices(T: FloatArray, w: FloatArray,
                q: FloatArray) -> tuple[FloatArray, Callable[[FloatArray], FloatArray]]:
    """The box QP min 1/2 f^T H f + g^T f of min f^T W f + (T f - tau)^T Q (T f - tau):
    H = 2 (W + T^T Q T) and g(tau) = -2 T^T Q tau (the constant tau^T Q tau dropped)."""
    tq = T.T * q
    hessian = np.ascontiguousarray(2.0 * (np.diag(w) + tq @ T))
    linear = np.ascontiguousarray(-2.0 * tq)

    def gradient(tau: FloatArray) -> FloatArray:
        return linear @ tau

    return hessian, gradient


def box_qp(T: FloatArray, w: FloatArray, q: FloatArray, f_min: FloatArray,
           f_max: FloatArray) -> Callable[[FloatArray], FloatArray]:
    """A solver tau -> f of the allocation QP on the thrusters of T, by DAQP (its simple
    bounds: A has no rows, so the n bounds are all on f)."""
    hessian, gradient = qp_matrices(T, w, q)
    n = T.shape[1]
    a = np.zeros((0, n))
    upper = np.ascontiguousarray(f_max, dtype=float)
    lower = np.ascontiguousarray(f_min, dtype=float)
    sense = np.zeros(n, dtype=np.int32)

    def solve(tau: FloatArray) -> FloatArray:
        x, _, exitflag, _ = daqp.solve(hessian, gradient(tau), a, upper, lower, sense)
        if exitflag < 1:
            raise RuntimeError(f'DAQP failed on the allocation QP (exit flag {exitflag})')
        return np.asarray(x, dtype=float)

    return solve

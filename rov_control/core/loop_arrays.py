"""The arrays of the sampled-data loop, grouped: what one control sample reads and keeps.

Each group is a NamedTuple of contiguous arrays; numba passes it to compiled code as a tuple,
so grouping changes neither the compiled arithmetic nor the results. Loops are indexed by run
i and DOF j, arrays (B, D) float64 unless noted (the controller node is one run, B = 1). The
field names are the keys of the simulator's dict of arrays
(:func:`rov_control.batch.simulator.scenario_arrays`), so that
``Group(**{k: arrays[k] for k in Group._fields})`` builds one.

The per-loop state (:class:`LoopState`) is indexed by a slot s of the caller's choosing: the
DOF in the node and the kernel, the lane in the lanes kernel.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from rov_sim.arrays import BoolArray, FloatArray
from rov_sim.jit import jit


class Controller(NamedTuple):
    """The control law of each loop and its gains, model and initial estimates."""

    law: np.ndarray        # int64 :class:`rov_control.core.laws.Law` code
    kp: np.ndarray         # [N/m | N m/rad]
    kd: np.ndarray         # [N s/m | N m s/rad]
    ki: np.ndarray         # PID's integral gain (used by the PID code only)
    epsilon: np.ndarray    # eANL's eps [1/s] (used by the eANL code only)
    gamma: np.ndarray      # (B, D, 4) adaptation gains Gamma
    model: np.ndarray      # (B, D, 4) the model [m, d_Q, d_L, b] of EL/NL
    psi_hat0: np.ndarray   # (B, D, 4) initial estimates Psi^(0)


class Thrusters(NamedTuple):
    """The thruster model (:mod:`rov_sim.thrusters`); all off: inf, inf, 0, 0."""

    limit: np.ndarray      # saturation |u| <= limit [N | N m]
    rate_step: np.ndarray  # rate limit per period [N | N m]
    lag: np.ndarray        # first-order lag time constant [s] (the plant's; not the sample's)
    band: np.ndarray       # dead band [N | N m]


class Safeguards(NamedTuple):
    """The adaptation's safeguards (:mod:`rov_control.core.safeguards`)."""

    psi_lo: np.ndarray     # (B, D, 4) projection bounds
    psi_hi: np.ndarray     # (B, D, 4)
    dead_zone: np.ndarray  # e_0 [m/s | rad/s]
    leak: np.ndarray       # sigma-modification [1/s]
    freeze: np.ndarray     # (B,) bool: freeze while the thrusters saturate


class Loop(NamedTuple):
    """The controller's side of the loops: everything a control sample reads but the errors."""

    controller: Controller
    thrusters: Thrusters
    safeguards: Safeguards
    command_limit: FloatArray   # (B, D) |tau_k| above it is clipped [N | N m]; inf: none
    period: float               # control period T [s]


class LoopState(NamedTuple):
    """What a loop carries from sample to sample, per slot s."""

    psi: FloatArray        # (S, 4) Psi^_k; after the sample Psi^_{k+1}
    psi_next: FloatArray   # (S, 4) the Euler step of the update law (scratch)
    integral: FloatArray   # (S,) PID's I_k [m s | rad s]
    u_prev: FloatArray     # (S,) the thrusters' last set value u_{k-1} [N | N m]
    guarded: BoolArray     # (S,) the safeguards act on the slot's loop


@jit
def new_state(slots: int) -> LoopState:
    """A zero state of ``slots`` loops (estimates to be set by the caller)."""
    return LoopState(np.zeros((slots, 4)), np.zeros((slots, 4)), np.zeros(slots),
                     np.zeros(slots), np.zeros(slots, dtype=np.bool_))


def no_thrusters(shape: tuple[int, int]) -> Thrusters:
    """The thruster model off for loops of ``shape`` (B, D)."""
    return Thrusters(np.full(shape, np.inf), np.full(shape, np.inf), np.zeros(shape),
                     np.zeros(shape))


def no_safeguards(shape: tuple[int, int]) -> Safeguards:
    """The safeguards off for loops of ``shape`` (B, D)."""
    return Safeguards(np.full(shape + (4,), -np.inf), np.full(shape + (4,), np.inf),
                      np.zeros(shape), np.zeros(shape), np.zeros(shape[0], dtype=np.bool_))

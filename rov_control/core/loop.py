"""The controller's per-sample step, without ROS: estimate -> errors -> control sample -> hold.

The controller node runs :func:`node_sample` inside its one compiled cycle
(:mod:`rov_control.ros.controller_cycle`: odometry bytes in, the three output messages out);
:class:`ControlLoop` holds the same state and steps the same function from arrays, for tests
and tools. One sample k at stamp t_k (arrays per controlled DOF, shape (D,); positions
[m | rad], velocities [m/s | rad/s], τ [N | N m], Ψ̂ = [m, d_Q, d_L, b] per DOF in Table 3
units):

1. Estimate: with position-only sensing on, the measured velocity v_k is replaced by v̂_k, the
   filtered difference of the positions (:mod:`rov_sim.sensing`).
2. Errors: Δx, Δv (9) in body coordinates along the frame's axes (the world reference
   [x_d, v_d, vd'](t_k) rotated by the heading ψ, :mod:`rov_control.core.tracking_errors`).
3. The control sample of every DOF (:func:`rov_control.core.sampled_data.control_samples`):
   the law's τ_k with Ψ̂_k and PID's I_k, τ_k clipped to ±``max_thrust``, the thruster model
   of the options (whether τ_k saturates), PID's anti-windup integral and the safeguards,
   which turn the Euler step of (25), (31) or (34) into Ψ̂_{k+1}.
4. Hold: if the law's τ_k or its Euler step is not finite in any DOF, the sample is dropped:
   τ_k = 0 on every DOF and the state (Ψ̂, I, the thruster model) is kept. A zero wrench is
   commanded, never a NaN.

Before any reference the first measured position is held (v_d = vd' = 0). The step gives τ_k,
Δx, Δv, Ψ̂_k (the estimates τ_k was computed with) and whether steps 3 (clip) and 4 acted.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Protocol

import numpy as np

from rov_control.core.config import ControllerConfig
from rov_control.core.loop_arrays import (Controller, Loop, LoopState, new_state,
                                          no_safeguards, no_thrusters, Safeguards, Thrusters)
from rov_control.core.reference import ReferenceSampler
from rov_control.core.safeguards import is_guarded, project_estimates, SafeguardConfig
from rov_control.core.sampled_data import (control_samples, DV, DX, new_samples, Samples,
                                           set_errors)
from rov_control.core.tracking_errors import Frame, tracking_errors
from rov_sim.arrays import BoolArray, FloatArray
from rov_sim.jit import jit
from rov_sim.kinematics import NO_AXES
from rov_sim.sensing import velocity_estimate


class LoopOptions(Protocol):
    """The controller's options beyond the paper (the node's parsed option parameters,
    :class:`rov_control.ros.controller_options.ControllerOptions`)."""

    @property
    def safeguards(self) -> SafeguardConfig: ...

    @property
    def thrust_limit(self) -> FloatArray: ...          # (D,) [N | N m], inf: none

    @property
    def thrust_rate_limit(self) -> FloatArray: ...     # (D,) [N/s | N m/s], inf: none

    @property
    def thrust_dead_band(self) -> FloatArray: ...      # (D,) [N | N m]

    @property
    def cutoff_hz(self) -> float: ...                  # f_c of the velocity estimate; 0: off


class Estimator(NamedTuple):
    """Position-only sensing's velocity estimate v̂ (:func:`rov_sim.sensing.velocity_estimate`)."""

    gain: FloatArray       # (1,) the filter gain 1 - exp(-2 pi f_c T); < 0: off
    v_hat: FloatArray      # (D,) v̂_k
    x_prev: FloatArray     # (D,) the previous position
    started: BoolArray     # (1,) a position has been read


class Outputs(NamedTuple):
    """What a sample gives to publish (``tau``, ``dx``, ``dv``, ``psi_hat``), and its scratch."""

    tau: FloatArray        # (D,) τ_k [N | N m], finite, within ±max_thrust
    dx: FloatArray         # (D,) Δx = x_d - x (9) [m | rad] in body coordinates, yaw wrapped
    dv: FloatArray         # (D,) Δv = v_d - v (9) [m/s | rad/s] (v̂ with position-only sensing)
    psi_hat: FloatArray    # (D, 4) Ψ̂_k, the estimates τ_k was computed with
    errors: FloatArray     # (D, 3) scratch: Δx, v_d and vd' in the controller's frame
    v_read: FloatArray     # (D,) scratch: the velocity the controller reads
    kept: FloatArray       # (D, 2) scratch: I_k and u_{k-1}, for the hold
    samples: Samples       # scratch: the control samples of the D DOFs (run 0, slot = DOF)


def new_outputs(n: int) -> Outputs:
    return Outputs(np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((n, 4)), np.zeros((n, 3)),
                   np.zeros(n), np.zeros((n, 2)),
                   new_samples(np.zeros(n, dtype=np.int64), np.arange(n, dtype=np.int64)))


@jit
def node_sample(loop: Loop, state: LoopState, frame: Frame, estimator: Estimator,
                x: FloatArray, v: FloatArray, ref: FloatArray,
                out: Outputs) -> tuple[bool, bool]:
    """Steps 1-4 of the module docstring for one vehicle (B = 1; slot = DOF) from the pose x,
    body velocity v (D,) and the reference sample ``ref`` (D, 3) [x_d, v_d, vd'] (world
    frame). Fills ``out``; returns (held: not finite, clipped). The inputs are not modified."""
    n = x.shape[0]
    v_read = out.v_read
    if estimator.gain[0] >= 0.0:
        if estimator.started[0]:
            for j in range(n):
                estimator.v_hat[j] = velocity_estimate(estimator.v_hat[j], estimator.x_prev[j],
                                                       x[j], estimator.gain[0], loop.period,
                                                       frame.is_angle[j])
        else:
            estimator.v_hat[:] = 0.0
            estimator.started[0] = True
        for j in range(n):
            estimator.x_prev[j] = x[j]
            v_read[j] = estimator.v_hat[j]
    else:
        for j in range(n):
            v_read[j] = v[j]
    tracking_errors(x, v_read, ref, frame, out.errors)
    samples = out.samples
    keep_state(state, out, n)
    for j in range(n):
        set_errors(samples, j, out.errors[j, 0], v_read[j], out.errors[j, 1], out.errors[j, 2])
    control_samples(loop, state, samples)
    for j in range(n):
        out.tau[j] = samples.tau[j]
        out.dx[j] = samples.errors[j, DX]
        out.dv[j] = samples.errors[j, DV]
    return finish_sample(state, out, n, out.tau)


@jit
def keep_state(state: LoopState, out: Outputs, n: int) -> None:
    """Ψ̂_k, I_k and u_{k-1} of the n slots into ``out`` (``psi_hat``, ``kept``): what the
    sample's outputs report and what a hold restores."""
    for j in range(n):
        for p in range(4):
            out.psi_hat[j, p] = state.psi[j, p]
        out.kept[j, 0] = state.integral[j]
        out.kept[j, 1] = state.u_prev[j]


@jit
def finish_sample(state: LoopState, out: Outputs, n: int, tau: FloatArray) -> tuple[bool, bool]:
    """Step 4 after the control samples of ``out.samples``: if any DOF's law or Euler step was
    not finite, τ (n,) = 0 and the state kept by :func:`keep_state` restored; returns (held,
    clipped)."""
    samples = out.samples
    finite = True
    clipped = False
    for j in range(n):
        finite = finite and samples.finite[j]
        clipped = clipped or samples.clipped[j]
    if not finite:
        for j in range(n):
            tau[j] = 0.0
            for p in range(4):
                state.psi[j, p] = out.psi_hat[j, p]
            state.integral[j] = out.kept[j, 0]
            state.u_prev[j] = out.kept[j, 1]
        clipped = False
    return not finite, clipped


class Control(NamedTuple):
    """Everything :func:`node_sample` takes but the sample's inputs (:attr:`ControlLoop.parts`)."""

    loop: Loop
    state: LoopState
    frame: Frame
    estimator: Estimator
    out: Outputs


class Sample(NamedTuple):
    """What one :meth:`ControlLoop.step` gives (arrays (D,), ``psi_hat`` (D, 4), its own)."""

    tau: np.ndarray
    dx: np.ndarray
    dv: np.ndarray
    psi_hat: np.ndarray
    clipped: bool            # τ_k exceeded ±max_thrust in some DOF and was clipped
    non_finite: bool         # the law gave a non-finite τ_k or Ψ̂_{k+1}: τ_k = 0, state kept


class ControlLoop:
    """The controller state across samples and its per-sample :meth:`step`.

    State: the estimates Ψ̂ and PID's integral I (:attr:`psi_hat` (1, D, 4), :attr:`integral`
    (1, D)), the options' thruster model and velocity estimate, the held pose (before any
    reference). ``is_angle`` (D,) marks the DOFs whose Δx is wrapped (yaw); ``axes`` the
    (surge, sway, yaw) indices of body kinematics (:func:`rov_sim.kinematics.body_axes`),
    (-1, -1, -1) for decoupled errors.
    """

    def __init__(self, controller: ControllerConfig, period: float, max_thrust: np.ndarray,
                 is_angle: np.ndarray, axes: tuple[int, int, int] = NO_AXES) -> None:
        n = controller.n_dofs
        self.frame = Frame(np.asarray(is_angle, dtype=np.bool_),
                           np.asarray(axes, dtype=np.int64))
        self.state = new_state(n)
        self.state.psi[:] = controller.psi_hat0
        self.estimator = Estimator(np.full(1, -1.0), np.zeros(n), np.zeros(n),
                                   np.zeros(1, dtype=np.bool_))
        self.out = new_outputs(n)
        self.hold: np.ndarray | None = None
        self._thrusters, self._safeguards = no_thrusters((1, n)), no_safeguards((1, n))
        self._law = controller.law_codes[None]
        self._cutoff = 0.0
        self.configure(controller, period, max_thrust)

    @property
    def psi_hat(self) -> np.ndarray:
        """Ψ̂ (1, D, 4): Ψ̂_{k+1} after a step (a view of the state)."""
        return self.state.psi[None]

    @property
    def parts(self) -> Control:
        """The arrays :func:`node_sample` steps (a new tuple after each configuration; the
        arrays are the loop's own)."""
        return Control(self.loop, self.state, self.frame, self.estimator, self.out)

    @property
    def integral(self) -> np.ndarray:
        """PID's I (1, D) [m s | rad s] (a view of the state)."""
        return self.state.integral[None]

    def configure(self, controller: ControllerConfig, period: float, max_thrust: np.ndarray,
                  *, reset_estimates: bool = False) -> None:
        """Install gains, laws and model (a live change); Ψ̂ is kept unless
        ``reset_estimates`` (then Ψ̂ = Ψ̂(0)); PID's integral is reset on the DOFs whose law
        changes. ``period`` T [s], ``max_thrust`` (D,)."""
        c = controller
        law = c.law_codes[None]
        self.state.integral[(law != self._law)[0]] = 0.0
        self._law = law
        self.controller = c
        self._controller = Controller(law, c.kp[None], c.kd[None], c.ki[None], c.epsilon[None],
                                      c.gamma[None], c.model[None], c.psi_hat0[None])
        self.period = period
        self._max_tau = np.ascontiguousarray(max_thrust[None], dtype=float)
        self._install()
        if reset_estimates:
            self.state.psi[:] = c.psi_hat0
            self._project()

    def set_options(self, options: LoopOptions | None, *, project: bool) -> None:
        """Install the options (None: the paper's laws alone); ``project``: Ψ̂ is projected
        onto the bounds of the safeguards (at start and when Ψ̂(0) is set). A change of f_c
        restarts the velocity estimate from v̂ = 0."""
        n = self.controller.n_dofs
        if options is None:
            self._thrusters, self._safeguards, cutoff = (no_thrusters((1, n)),
                                                         no_safeguards((1, n)), 0.0)
        else:
            sg = options.safeguards
            self._thrusters = Thrusters(
                options.thrust_limit[None].astype(float),
                (options.thrust_rate_limit * self.period)[None].astype(float), np.zeros((1, n)),
                options.thrust_dead_band[None].astype(float))
            self._safeguards = Safeguards(sg.psi_min[None].copy(), sg.psi_max[None].copy(),
                                          sg.dead_zone[None].copy(), sg.sigma[None].copy(),
                                          np.full(1, sg.freeze_when_saturated))
            cutoff = float(options.cutoff_hz)
        if cutoff != self._cutoff:
            self.estimator.started[0] = False
        self._cutoff = cutoff
        self._install()
        if project:
            self._project()

    def _install(self) -> None:
        self.loop = Loop(self._controller, self._thrusters, self._safeguards, self._max_tau,
                         self.period)
        self.estimator.gain[0] = (1.0 - math.exp(-2.0 * math.pi * self._cutoff * self.period)
                                  if self._cutoff > 0 else -1.0)
        for j in range(self.controller.n_dofs):
            self.state.guarded[j] = is_guarded(self.loop, 0, j)

    def _project(self) -> None:
        for j in range(self.controller.n_dofs):
            if self.state.guarded[j]:
                project_estimates(self.loop, 0, j, self.state.psi[j])

    def warm_up(self) -> None:
        """Load the compiled kernels now, not in the first control cycle: with the array
        layouts :meth:`step` passes, since numba compiles one version per layout."""
        n = self.controller.n_dofs
        state = new_state(n)
        node_sample(self.loop, state, self.frame, self.estimator._replace(
            started=np.zeros(1, np.bool_), v_hat=np.zeros(n), x_prev=np.zeros(n)),
            np.zeros(n), np.zeros(n), np.zeros((n, 3)), new_outputs(n))
        ReferenceSampler.warm_up(n)

    def step(self, x: np.ndarray, v: np.ndarray, ref: np.ndarray | None) -> Sample:
        """One control sample from the measured x (D,) [m | rad], v (D,) [m/s | rad/s] and the
        reference sample ``ref`` (D, 3) [x_d, v_d, vd'] (None: hold the first pose); advances
        the state to Ψ̂_{k+1}. The inputs are not modified."""
        if ref is None:
            if self.hold is None:
                self.hold = np.zeros((len(x), 3))
                self.hold[:, 0] = x
            ref = self.hold
        out = self.out
        held, clipped = node_sample(self.loop, self.state, self.frame, self.estimator,
                                    np.ascontiguousarray(x, dtype=float),
                                    np.ascontiguousarray(v, dtype=float),
                                    np.ascontiguousarray(ref, dtype=float), out)
        return Sample(out.tau.copy(), out.dx.copy(), out.dv.copy(), out.psi_hat.copy(), clipped,
                      held)

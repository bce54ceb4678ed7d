"""The controller's per-sample step: estimate -> law -> clip -> guard, without ROS.

The controller node (:mod:`rov_control.ros.controller_node`) validates each odometry message,
converts it to arrays and calls :meth:`ControlLoop.step` once per accepted sample k; it then
publishes what the step returns. Everything between the arrays and the command is here, so a
test that steps a :class:`ControlLoop` steps exactly what the node steps.

One sample k at stamp t_k (arrays per controlled DOF, shape (D,); positions [m | rad],
velocities [m/s | rad/s], τ [N | N m], Ψ̂ = [m, d_Q, d_L, b] per DOF in Table 3 units):

1. Estimate: with position-only sensing on (the ``options``), the measured velocity v_k is
   replaced by v̂_k, the filtered difference of the positions (:mod:`rov_sim.sensing`).
2. Reference: the sample [x_d, v_d, vd'](t_k) given by the caller; none (no reference yet):
   the position of the first sample is held, v_d = vd' = 0.
3. Law: Δx, Δv (9), in body coordinates along ``axes`` (the world reference rotated by the
   heading ψ, :mod:`rov_control.core.tracking_errors`), and τ_k of the law of each DOF with the
   estimates Ψ̂_k (and PID's integral I_k), and the Euler step Ψ̂_k + T Ψ̂'(t_k) of (25), (31)
   or (34) (:func:`rov_control.core.sampled_data.control_batch`; steps 3-5 are one compiled
   call, :func:`rov_control.core.sampled_data.control_step`).
4. Non-finite: if τ_k or the Euler step is not finite, τ_k = 0 and the step is dropped
   (Ψ̂ is held): a zero wrench is commanded, never a NaN.
5. Clip: τ_k is clipped to ±``max_thrust`` per DOF.
6. Guard: the safeguards of the adaptive update (projection, dead zone, σ-modification,
   freeze while saturated; :mod:`rov_control.core.safeguards`) turn the Euler step into
   Ψ̂_{k+1}, from the clipped τ_k. Without options Ψ̂_{k+1} is the Euler step.
7. Integral: PID's I_{k+1} = I_k + T Δx_k, held while τ_k saturates towards Δx_k (clipped at
   ``max_thrust``, or by the thruster model of the options) — anti-windup
   (:func:`rov_control.core.laws.pid_integral`). A change of law resets I to 0.

The step returns τ_k, Δx, Δv, Ψ̂_k (the estimates τ_k was computed with) and whether steps 4
and 5 acted; :attr:`ControlLoop.psi_hat` is then Ψ̂_{k+1}.
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from rov_control.core.config import ControllerConfig
from rov_control.core.reference import ReferenceSampler
from rov_control.core.sampled_data import control_step, integral_batch, PID
from rov_sim.kinematics import NO_AXES


class LoopOptions(Protocol):
    """The options' per-vehicle state the step calls (the controller node's
    ``ControllerOptionState``): arrays are (1, D[, 4]) rows."""

    def estimate_velocity(self, x: np.ndarray, v: np.ndarray) -> None:
        """Replace the measured v by v̂_k from the positions x, in place."""

    def project(self, law: np.ndarray, psi_hat: np.ndarray) -> np.ndarray:
        """Ψ̂ clipped to the projection bounds on the adaptive DOFs (new array)."""

    def guard(self, law: np.ndarray, psi_hat: np.ndarray, psi_next: np.ndarray,
              psi_hat0: np.ndarray, tau: np.ndarray, dx: np.ndarray, dv: np.ndarray,
              eps: np.ndarray) -> np.ndarray:
        """Ψ̂_{k+1} from the Euler step ``psi_next``."""

    @property
    def thrust_saturated(self) -> np.ndarray | None:
        """Per DOF (1, D), whether the thruster model saturated the last τ given to
        :meth:`guard` (None: no thruster model)."""


class Sample(NamedTuple):
    """What one step gives the node to publish (arrays (D,), ``psi_hat`` (D, 4))."""

    tau: np.ndarray          # τ_k [N | N m], finite, within ±max_thrust
    dx: np.ndarray           # Δx = x_d - x (9) [m | rad] in body coordinates, yaw wrapped
    dv: np.ndarray           # Δv = v_d - v (9) [m/s | rad/s] (v̂ with position-only sensing)
    psi_hat: np.ndarray      # Ψ̂_k, the estimates τ_k was computed with
    clipped: bool            # τ_k exceeded ±max_thrust in some DOF and was clipped
    non_finite: bool         # the law gave a non-finite τ_k or Ψ̂_{k+1}: τ_k = 0, Ψ̂ held


class ControlLoop:
    """The controller state across samples and its per-sample :meth:`step`.

    State: the estimates :attr:`psi_hat` Ψ̂ (1, D, 4), PID's :attr:`integral` I (1, D), the
    held pose (before any reference) and the options' state (velocity estimator, thruster
    model of the freeze), if any. ``is_angle`` (D,) marks the DOFs whose Δx is wrapped (yaw);
    ``axes`` the (surge, sway, yaw) indices of body kinematics
    (:func:`rov_sim.kinematics.body_axes`), (-1, -1, -1) for decoupled errors.
    """

    def __init__(self, controller: ControllerConfig, period: float, max_thrust: np.ndarray,
                 is_angle: np.ndarray, axes: tuple[int, int, int] = NO_AXES) -> None:
        n = controller.n_dofs
        self.is_angle = np.asarray(is_angle, dtype=np.bool_)
        self.axes = np.asarray(axes, dtype=np.int64)
        self.psi_hat = controller.psi_hat0[None].copy()
        self.integral = np.zeros((1, n))
        self.law = controller.law_codes[None]
        self.options: LoopOptions | None = None
        self.hold: np.ndarray | None = None
        self._x, self._v = np.zeros((1, n)), np.zeros((1, n))
        self._over = np.zeros((1, n), dtype=np.bool_)
        self.configure(controller, period, max_thrust)

    def configure(self, controller: ControllerConfig, period: float, max_thrust: np.ndarray,
                  *, reset_estimates: bool = False) -> None:
        """Install gains, laws and model (a live change); Ψ̂ is kept unless
        ``reset_estimates`` (then Ψ̂ = Ψ̂(0)); PID's integral is reset on the DOFs whose law
        changes. ``period`` T [s], ``max_thrust`` (D,)."""
        c = controller
        law = c.law_codes[None]
        self.integral[law != self.law] = 0.0
        self._pid = bool((law == PID).any())       # no PID DOF: I is 0 and stays 0
        self.controller = c
        self.law, self.kp, self.kd, self.ki = law, c.kp[None], c.kd[None], c.ki[None]
        self.eps, self.gamma, self.model = c.epsilon[None], c.gamma[None], c.model[None]
        self.period = period
        self.max_tau = max_thrust[None]
        if reset_estimates:
            self.psi_hat = c.psi_hat0[None].copy()

    def set_options(self, options: LoopOptions | None, *, project: bool) -> None:
        """Install the options' state (None: the paper's laws alone); ``project``: Ψ̂ is
        projected onto the bounds of the safeguards (at start and when Ψ̂(0) is set)."""
        self.options = options
        if options is not None and project:
            self.psi_hat = options.project(self.law, self.psi_hat)

    def warm_up(self) -> None:
        """Load the compiled kernels now, not in the first control cycle: with the array
        layouts :meth:`step` passes, since numba compiles one version per layout."""
        zeros, flags = np.zeros(self._x.shape[1]), np.zeros(self._x.shape, np.bool_)
        ref = np.zeros((self._x.shape[1], 3))
        tau, dx, _, _, _, _, _ = control_step(
            self.law, zeros, zeros, ref, self.is_angle, self.axes, self.kp, self.kd, self.ki,
            self.integral, self.eps, self.gamma, self.model, self.psi_hat, 0.01, self.max_tau,
            flags)
        integral_batch(self.law, self.integral, dx, tau, flags, 0.01)
        ReferenceSampler.warm_up(self._x.shape[1])

    def step(self, x: np.ndarray, v: np.ndarray, ref: np.ndarray | None) -> Sample:
        """One control sample from the measured x (D,) [m | rad], v (D,) [m/s | rad/s] and the
        reference sample ``ref`` (D, 3) [x_d, v_d, vd'] (None: hold the first pose); advances
        :attr:`psi_hat` to Ψ̂_{k+1}. The inputs are not modified."""
        options = self.options
        if options is not None:          # position-only sensing: v <- v̂ (filtered diff.)
            xb, vb = self._x, self._v
            xb[0] = x
            vb[0] = v
            options.estimate_velocity(xb, vb)
            x, v = xb[0], vb[0]
        if ref is None:
            if self.hold is None:
                self.hold = np.zeros((len(x), 3))
                self.hold[:, 0] = x
            ref = self.hold
        psi_hat = self.psi_hat
        over = self._over
        tau, dx, dv, psi_next, non_finite, clipped, dx_finite = control_step(
            self.law, x, v, ref, self.is_angle, self.axes, self.kp, self.kd, self.ki,
            self.integral, self.eps, self.gamma, self.model, psi_hat, self.period,
            self.max_tau, over)
        saturated = over
        if options is not None:          # safeguards of the adaptive update
            psi_next = options.guard(self.law, psi_hat, psi_next,
                                     self.controller.psi_hat0[None], tau, dx, dv, self.eps)
            thrusters = options.thrust_saturated
            if thrusters is not None:
                saturated = saturated | thrusters
        self.psi_hat = psi_next
        if self._pid and not non_finite and dx_finite:   # else I stays 0 (configure)
            self.integral = integral_batch(self.law, self.integral, dx, tau, saturated,
                                           self.period)
        return Sample(tau[0], dx[0], dv[0], psi_hat[0], clipped, non_finite)

"""``controller``: the six laws of Section 3 as a ROS 2 node (a thin adapter of the core).

Subscribes ``odom`` (nav_msgs/Odometry) and ``reference`` (trajectory_msgs/
MultiDOFJointTrajectory, transient local); for every odometry message it calls
:func:`rov_control.sampled_data.control_batch` once and publishes ``cmd_wrench`` stamped like
that odometry, then ``controller/error`` (dx, dv, tau) and ``controller/estimates`` (Psi^_k, the
estimates tau_k was computed with). Time is taken from message stamps only, never from the wall
clock, so a lockstep run is deterministic.

- Reference timing: ``header.stamp`` is the start time; a zero stamp starts the trajectory at
  the stamp of the next odometry. Before any reference the pose of the first odometry is held.
- Live parameter changes are validated (refused with a reason); ``law`` switches live. The
  adaptive estimates Psi^ are state: they are kept across a law switch, so switching to an
  adaptive law starts from the current Psi^ (Psi^(0) until an adaptive law has run); setting any
  ``psi_hat0.*`` resets Psi^ to it.
- tau is never non-finite: a non-finite result is replaced by zero thrust with a warning.
- A repeated odometry stamp (the lockstep plant retransmits while it waits) is answered with
  the command already computed for it; the estimates do not advance twice.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.context import Context
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rov_control.control_config import controller_from_mapping, ControllerConfig
from rov_control.laws import LAW_KEYS
from rov_control.nodes import conversions as conv
from rov_control.nodes.params import declare, nested, run_node, Spec, Validated
from rov_control.reference import Knots, quintic_coefficients
from rov_control.sampled_data import control_batch
from rov_sim.jit import jit
from rov_sim.params import DOF_NAMES, PARAM_NAMES
from rov_sim.validation import as_float, ConfigError

# Table 3 of the paper: the default model of EL/NL [m, d_Q, d_L, b] per DOF.
TABLE3 = {'mass': (266.3, 424.6, 1603.3, 98.04), 'quadratic_drag': (1173.4, 2120.9, 1766.84,
          187.1), 'linear_drag': (0.0, 0.0, 0.0, 0.0), 'buoyancy': (-1.96, 1.73, -31.01, 0.1197)}
REFERENCE_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.TRANSIENT_LOCAL)
# History of the output publishers (reliable, keep-last): a reliable reader that falls this many
# messages behind loses the oldest. In lockstep the loop runs as fast as the CPU allows, so a
# recorder starved of CPU for a moment lags; 10000 messages is ~3 s of a 1000 steps/s loop
# (a history of 10 lost messages in `rov study` on a loaded machine).
OUTPUT_DEPTH = 10000


@dataclass(frozen=True)
class ControllerNodeConfig:
    """The parsed parameters: controlled DOFs, the law configuration, period [s], frames."""

    dof_names: tuple[str, ...]
    controller: ControllerConfig
    control_period: float
    wait_for_reference: bool
    body_frame: str

    @property
    def slots(self) -> np.ndarray:
        return conv.dof_slots(self.dof_names)


def parameter_specs(dof_names: Sequence[str]) -> list[Spec]:
    """Every parameter of the node; per-DOF defaults for the DOFs in ``dof_names``."""
    idx = [DOF_NAMES.index(n) for n in dof_names]
    n = len(idx)
    specs = [
        Spec('law', 'el', f'control law for every DOF, one of {list(LAW_KEYS)}'),
        Spec('law_per_dof', [], "optional per-DOF override of law ('' keeps law)",
             element=str),
        Spec('kp', [[300.0, 400.0, 1600.0, 100.0][i] for i in idx],
             'position gain k_p per DOF [N/m | N m/rad], > 0'),
        Spec('kd', [[600.0, 800.0, 3200.0, 200.0][i] for i in idx],
             'velocity gain k_d per DOF [N s/m | N m s/rad], > 0'),
        Spec('epsilon', [0.0] * n, 'eANL cross-term eps per DOF [1/s], >= 0 (> 0 for eANL)'),
        Spec('control_period', 0.01, 'control period T [s] of the Euler update of Psi^; must '
             'equal the plant step', minimum=1e-6, maximum=10.0),
        Spec('wait_for_reference', False, 'answer no odometry before a reference arrived '
             '(lockstep: the plant waits, so the run starts on the reference)'),
        Spec('body_frame', 'base_link_fsd', 'frame_id of cmd_wrench', read_only=True),
    ]
    for name in PARAM_NAMES:
        specs.append(Spec(f'model.{name}', [TABLE3[name][i] for i in idx],
                          f'{name} per DOF believed by EL/NL (Table 3 units)'))
        specs.append(Spec(f'gamma.{name}', [0.0] * n,
                          f'adaptation gain gamma for {name} per DOF, >= 0'))
        specs.append(Spec(f'psi_hat0.{name}', [0.0] * n,
                          f'initial estimate of {name} per DOF (setting it resets Psi^)'))
    return specs


def parse_config(values: Mapping[str, Any], dof_names: Sequence[str]) -> ControllerNodeConfig:
    """The node's flat parameter values -> ControllerNodeConfig; ConfigError names the key."""
    tree = nested(values)
    mapping: dict[str, Any] = {k: tree[k] for k in ('law', 'kp', 'kd', 'epsilon', 'gamma',
                                                    'model', 'psi_hat0')}
    per_dof = tree.get('law_per_dof')
    if per_dof and any(entry != '' for entry in per_dof):
        mapping['law_per_dof'] = list(per_dof)
    controller = controller_from_mapping(mapping, None, len(dof_names), prefix='')
    period = as_float(tree['control_period'], 'control_period', strictly_positive=True)
    return ControllerNodeConfig(tuple(dof_names), controller, period,
                                bool(tree['wait_for_reference']), str(tree['body_frame']))


@jit
def _hermite_at(times, coeff, first, last, t, out):
    """[x_d, v_d, vd'] (D, 3) at time t [s]: :meth:`Knots.sample` for one time, compiled.

    ``coeff`` (K-1, D, 6) are the segments' quintic coefficients from the core's
    :func:`quintic_coefficients`; the evaluation (clamping, Horner order) is the one of
    Knots.sample, so both give the same numbers (checked in test/test_conversions.py).
    """
    k = times.shape[0]
    if t < times[0]:
        out[:, :] = first
        return out
    if k == 1 or t > times[k - 1]:
        out[:, 0] = last
        out[:, 1] = 0.0
        out[:, 2] = 0.0
        return out
    seg = np.searchsorted(times, t, side='right') - 1
    seg = min(max(seg, 0), k - 2)
    h = times[seg + 1] - times[seg]
    s = min(max(t - times[seg], 0.0), h)
    for j in range(out.shape[0]):
        c0, c1, c2, c3, c4, c5 = (coeff[seg, j, 0], coeff[seg, j, 1], coeff[seg, j, 2],
                                  coeff[seg, j, 3], coeff[seg, j, 4], coeff[seg, j, 5])
        out[j, 0] = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))))
        out[j, 1] = c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5)))
        out[j, 2] = 2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5))
    return out


class ReferenceSampler:
    """[x_d, v_d, vd'] (D, 3) at odometry stamps [ns] from Knots started at ``start_ns``.

    The per-segment quintic coefficients are computed once (vectorised core call); one sample
    then costs about a microsecond instead of ~75 us for a one-element Knots.sample.
    """

    def __init__(self, knots: Knots, start_ns: int) -> None:
        self.knots = knots
        self.start_ns = start_ns
        self._times = np.ascontiguousarray(knots.times)
        if len(knots.times) > 1:
            h = np.diff(knots.times)[:, None]
            p, v, a = knots.positions, knots.velocities, knots.accelerations
            coeff = quintic_coefficients(h, p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:])
        else:
            coeff = np.zeros((0, knots.n_dofs, 6))
        self._coeff = np.ascontiguousarray(coeff)
        self._first = np.ascontiguousarray(np.stack([knots.positions[0], knots.velocities[0],
                                                     knots.accelerations[0]], axis=-1))
        self._last = np.ascontiguousarray(knots.positions[-1])
        self._out = np.zeros((knots.n_dofs, 3))

    def at(self, ns: int) -> np.ndarray:
        """The samples at stamp ``ns``; the returned array is reused by the next call."""
        return _hermite_at(self._times, self._coeff, self._first, self._last,
                           (ns - self.start_ns) / conv.NS_PER_S, self._out)


class ControllerNode(Node):
    """The controller adapter; topic names are constructor arguments (relative by default)."""

    def __init__(self, *, context: Context | None = None, node_name: str = 'controller',
                 odom_topic: str = 'odom', cmd_topic: str = 'cmd_wrench',
                 reference_topic: str = 'reference', error_topic: str = 'controller/error',
                 estimates_topic: str = 'controller/estimates', **kwargs: Any) -> None:
        super().__init__(node_name, context=context, **kwargs)
        names = self.declare_parameter(
            'dof_names', list(DOF_NAMES), Spec('dof_names', list(DOF_NAMES),
                                               'controlled DOFs (others get zero wrench)',
                                               read_only=True).descriptor()).value
        conv.dof_slots(names)
        values = declare(self, parameter_specs(names))
        self._params = Validated(self, values, lambda v: parse_config(v, names), self._apply)
        cfg = self._params.config
        n = len(names)
        self._slots = cfg.slots
        self._x, self._v = np.zeros((1, n)), np.zeros((1, n))
        self._is_angle = np.array([name == 'yaw' for name in names])
        self._psi_hat = cfg.controller.psi_hat0[None].copy()
        self._hold: np.ndarray | None = None
        self._sampler: ReferenceSampler | None = None
        self._pending: Knots | None = None       # a zero-stamp reference awaiting its start
        self._last_ns = -1
        self._apply(cfg, ())
        self._warm_up()
        self._cmd = conv.wrench_message(cfg.body_frame)
        self._error = conv.error_message(names)
        self._estimates = conv.estimates_message(n)
        self._cmd_pub = self.create_publisher(WrenchStamped, cmd_topic, OUTPUT_DEPTH)
        self._error_pub = self.create_publisher(JointState, error_topic, OUTPUT_DEPTH)
        self._estimates_pub = self.create_publisher(Float64MultiArray, estimates_topic,
                                                    OUTPUT_DEPTH)
        self.create_subscription(MultiDOFJointTrajectory, reference_topic, self._on_reference,
                                 REFERENCE_QOS, raw=True)
        self.create_subscription(Odometry, odom_topic, self._on_odom, 10)
        self.get_logger().info(f'controller: laws {[law.key for law in cfg.controller.laws]} '
                               f'on {list(names)}')

    def _apply(self, cfg: ControllerNodeConfig, changed: Sequence[str]) -> None:
        """Post-set: install the batch arrays of the new configuration (Psi^ is kept)."""
        c = cfg.controller
        self._law, self._kp, self._kd = c.law_codes[None], c.kp[None], c.kd[None]
        self._eps, self._gamma, self._model = c.epsilon[None], c.gamma[None], c.model[None]
        self._period = cfg.control_period
        self._wait = cfg.wait_for_reference
        if any(name.startswith('psi_hat0.') for name in changed):
            self._psi_hat = c.psi_hat0[None].copy()
        if changed:
            self.get_logger().info(f'parameters {list(changed)} applied; laws now '
                                   f'{[law.key for law in c.laws]}')

    def _warm_up(self) -> None:
        """Load the compiled kernels now, not in the first control cycle."""
        n = len(self._slots)
        zeros = np.zeros((1, n))
        control_batch(self._law, zeros, zeros, zeros, zeros, zeros, self._is_angle, self._kp,
                      self._kd, self._eps, self._gamma, self._model, self._psi_hat, 0.01)
        ReferenceSampler(Knots(np.arange(2.0), np.zeros((2, n)), np.zeros((2, n)),
                               np.zeros((2, n))), 0).at(1)

    def _on_reference(self, data: bytes) -> None:
        """A new reference (raw CDR: decoded in one pass) replaces the current one."""
        try:
            start, knots = conv.knots_from_trajectory_cdr(data, self._slots)
        except ConfigError as error:
            self.get_logger().warn(f'reference refused: {error}')
            return
        if start == 0:
            self._pending, self._sampler = knots, None
        else:
            self._pending, self._sampler = None, ReferenceSampler(knots, start)
        self.get_logger().info(f'reference: {len(knots.times)} points over '
                               f'{knots.times[-1] - knots.times[0]:.3f} s')

    def _on_odom(self, msg: Odometry) -> None:
        ns = conv.stamp_to_ns(msg.header.stamp)
        if ns == self._last_ns:                     # retransmission: same answer, no new step
            self._cmd_pub.publish(self._cmd)
            return
        if self._wait and self._sampler is None and self._pending is None:
            return
        conv.read_odometry(msg, self._slots, self._x[0], self._v[0])
        if self._pending is not None:
            self._sampler, self._pending = ReferenceSampler(self._pending, ns), None
        if self._sampler is not None:
            ref = self._sampler.at(ns)
        else:
            if self._hold is None:
                self._hold = np.zeros((len(self._slots), 3))
                self._hold[:, 0] = self._x[0]
            ref = self._hold
        tau, dx, dv, psi_next = control_batch(
            self._law, self._x, self._v, ref[None, :, 0], ref[None, :, 1], ref[None, :, 2],
            self._is_angle, self._kp, self._kd, self._eps, self._gamma, self._model,
            self._psi_hat, self._period)
        if not (np.isfinite(tau).all() and np.isfinite(psi_next).all()):
            tau[:] = 0.0
            psi_next = self._psi_hat
            self.get_logger().warn('non-finite state, reference or thrust: publishing zero '
                                   'wrench', throttle_duration_sec=5.0)
        self._last_ns = ns
        conv.write_wrench(self._cmd, ns, self._slots, tau[0])
        self._cmd_pub.publish(self._cmd)
        conv.write_error(self._error, ns, dx[0], dv[0], tau[0])
        self._error_pub.publish(self._error)
        conv.write_estimates(self._estimates, self._psi_hat[0])
        self._estimates_pub.publish(self._estimates)
        self._psi_hat = psi_next


def main(args: Sequence[str] | None = None) -> int:
    return run_node('controller', lambda context: ControllerNode(context=context), args)


if __name__ == '__main__':
    raise SystemExit(main())

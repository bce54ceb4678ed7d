"""``plant``: the simulated JHU ROV (3)-(4) as a ROS 2 node, in real time or in lockstep.

Subscribes ``cmd_wrench`` (geometry_msgs/WrenchStamped, body frame), publishes ``odom``
(nav_msgs/Odometry) and ``plant/status`` (diagnostic_msgs/DiagnosticArray, 1 Hz and at the end).
The state advances with tau held, ``substeps`` RK4 per period.

- ``kinematics`` (read-only): ``body`` (default) puts the vehicle in the world as (1)-(2) do
  (:mod:`rov_sim.kinematics`): odom carries, as REP-105 has it, the pose in ``world_frame``
  (position, the yaw quaternion) and the twist in ``body_frame`` (surge, sway, heave, yaw
  rate); the horizontal position rotates with the heading. ``decoupled`` integrates
  x_i' = v_i per DOF (:func:`rov_sim.dynamics.advance_batch`), the paper's Section 4.

- ``realtime``: a wall-clock timer at ``rate`` [Hz] advances one period with the latest command
  and publishes odometry stamped with the node clock. The thrust is zero until the first
  command arrives (a graph that is starting is no fault: no warning, no flag), and after
  ``command_timeout`` [s] without a valid command once commands have arrived (logged once,
  flagged on /diagnostics, and logged again once when commands resume). A cycle whose
  command has not arrived by the next tick is counted as dropped; a tick that comes whole
  periods late counts them as overruns and advances them too (simulated time stays locked to
  the elapsed wall-clock time). The latency from odometry stamp to command receipt is measured
  for every command.
- ``lockstep``: the plant owns simulated time (starting at 0). It publishes ``/clock`` and
  ``odom`` for t_k, waits for the ``cmd_wrench`` stamped t_k, then advances. While waiting it
  retransmits odom every ``lockstep_retry`` s (the controller answers a repeated stamp with the
  same command). A wait longer than ``lockstep_timeout`` is a miss: counted, warned, and then
  either waited on (``lockstep_on_timeout: wait``, deterministic) or the step advances with the
  held command (``hold``). Waiting for the very first command is not a miss.
- QoS: ``odom`` is reliable, or best effort with ``reliability: best_effort`` (what ``rov run
  --mode realtime`` sets: a late sample is of no use to a realtime loop, and a reliable writer
  costs CPU every cycle); ``cmd_wrench`` is taken best effort, which matches either kind of
  controller (:mod:`rov_control.ros.qos`).
- ``duration`` [s] > 0 ends the run after that much simulated time (the process exits 0).
- The time from process start to the first command received is logged once (info).
- ``~/reset`` (std_srvs/Trigger) puts the vehicle back to its initial state (time goes on).
- Bad commands: non-finite, beyond ``max_thrust`` per DOF, a frame other than the body frame
  (all decided by the one compiled call that reads a command,
  :func:`rov_control.codec.compiled.read_wrench`), an out-of-order stamp or (realtime) one
  farther than ``max_clock_skew`` from the node clock (:mod:`rov_control.ros.message_checks`):
  rejected with a throttled warning and a counter; the last good command stays (lockstep: the
  step advances with it). Whatever happens, the integrator only ever sees a finite tau within
  +-``max_thrust`` (lowering it clips the held tau).
- ``/diagnostics``: status (command timeout, misses), rates, rejections per reason (1 Hz).
- Beyond the paper, off by default (:mod:`rov_sim.plant_options`): thrusters (``thrust_*``),
  noisy and delayed odometry (``position_noise``, ``velocity_noise``, ``noise_seed``,
  ``measurement_delay_steps``) and a current (``current``, ``current_sigma``, ...).
- ``vehicle_file`` (read-only; empty: the JHU ROV above): the coupled 6-DOF vehicle of that
  file (:mod:`rov_sim.vehicle_plant`, the offline vehicle kernel's RK4 step with the
  thrusters' lag and saturation). It takes ``thrusters/setpoint`` (sensor_msgs/JointState,
  effort [N] per thruster of the file, in its order) instead of ``cmd_wrench``, publishes
  ``odom`` with the whole attitude quaternion and the six body velocities, and after it
  ``thrusters/thrust`` (effort: the thrust produced [N]); lockstep and realtime as above. A
  setpoint that is malformed (a count other than the vehicle's thrusters), non-finite or beyond
  ``max_setpoint`` is rejected with its reason and counted, the held setpoint stays (so the
  state stays finite). ``failed_thrusters`` (live; unknown names refused) produce 0 N. The
  per-DOF parameters and the options are not used (:mod:`rov_control.ros.vehicle_params`).
"""

from __future__ import annotations

if __name__ == '__main__':      # first, before numba/rclpy: SIGINT/SIGTERM request a clean stop
    from rov_control.ros import process
    process.install()

from dataclasses import dataclass
import time
from typing import Any, Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
import numpy as np
from rclpy.context import Context
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from rov_control.codec import compiled, views
from rov_control.ros import conversions as conv
from rov_control.ros import diagnostics as diag
from rov_control.ros.latency import LatencyHistogram
from rov_control.ros import process
from rov_control.ros import message_checks as checks
from rov_control.ros.params import declare, nested, run_node, Spec, Validated
from rov_control.ros import vehicle_params as vparams
from rov_control.ros.qos import (LOOP_DEPTH, loop_publisher_qos, LOOP_SUBSCRIPTION_QOS,
                                 parse_reliability, RELIABILITIES)
from rov_sim import plant_options
from rov_sim.dynamics import advance_batch
from rov_sim.kinematics import advance_body, BODY, body_axes, KINEMATICS
from rov_sim.params import DOF_NAMES, PARAM_NAMES, PlantParameters
from rov_sim.config_values import as_float, as_int, ConfigError, float_list
from rov_sim.vehicle_plant import VehiclePlant

MODES = ('realtime', 'lockstep')
START_GRACE = 5.0   # [s] lockstep: how often the wait for the first command is reported
START_SETTLE = 0.2  # [s] lockstep: step 0 once the waited-for readers stayed matched this long


@dataclass(frozen=True)
class PlantConfig:
    """Parsed plant parameters (units as in config/jhu_rov.yaml)."""

    plant: PlantParameters
    initial_position: np.ndarray
    initial_velocity: np.ndarray
    world_frame: str
    body_frame: str
    mode: str
    rate: float
    substeps: int
    command_timeout: float
    lockstep_timeout: float
    lockstep_retry: float
    lockstep_on_timeout: str
    duration: float
    max_thrust: np.ndarray
    max_clock_skew: float = 1.0
    lockstep_wait_odom: int = 0
    lockstep_wait_clock: int = 0
    kinematics: str = BODY
    history_depth: int = LOOP_DEPTH
    reliability: str = 'reliable'

    @property
    def period_ns(self) -> int:
        return conv.seconds_to_ns(1.0 / self.rate)

    @property
    def axes(self) -> tuple[int, int, int]:
        """(surge, sway, yaw) indices the pose rotates with (rov_sim.kinematics.body_axes)."""
        return body_axes(self.kinematics, self.plant.dof_names)


def parameter_specs(n: int) -> list[Spec]:
    zeros = [0.0] * n
    return [Spec(name, zeros if name != 'mass' else [1.0] * n,
                 f'{name} per DOF (Table 3 units, see config/jhu_rov.yaml)')
            for name in PARAM_NAMES] + [
        Spec('initial_position', zeros, 'initial position per DOF [m | rad] in world frame'),
        Spec('initial_velocity', zeros, 'initial body velocity per DOF [m/s | rad/s]'),
        Spec('kinematics', BODY, f'one of {list(KINEMATICS)}: body (pose in the world frame, '
             'velocity in the body frame, (1)-(2)) or decoupled (each DOF on its own, Sec. 4)',
             read_only=True),
        Spec('world_frame', 'odom_ned', 'frame_id of odom', read_only=True),
        Spec('body_frame', 'base_link_fsd', 'child_frame_id of odom', read_only=True),
        Spec('mode', 'realtime', f'one of {list(MODES)}', read_only=True),
        Spec('rate', 100.0, 'integration rate = lockstep step rate [Hz]', minimum=0.01,
             maximum=100000.0, read_only=True),
        Spec('substeps', 10, 'RK4 sub-steps per period', minimum=1, maximum=10000),
        Spec('command_timeout', 0.5, 'realtime: zero thrust after this long without a command '
             '[s]; 0: never', minimum=0.0, maximum=3600.0),
        Spec('lockstep_timeout', 2.0, 'lockstep: longest wait for one step command [s]',
             minimum=0.001, maximum=3600.0),
        Spec('lockstep_retry', 0.05, 'lockstep: odom retransmission interval while waiting [s]',
             minimum=0.001, maximum=60.0),
        Spec('lockstep_on_timeout', 'wait', "lockstep miss: 'wait' (deterministic) or 'hold' "
             '(advance with the held command)'),
        Spec('lockstep_wait_odom', 0, 'lockstep: publish the first step only once odom has this '
             'many subscribers (the controller, a recorder); 0: at once', minimum=0,
             maximum=1000, read_only=True),
        Spec('lockstep_wait_clock', 0, 'lockstep: likewise for /clock (a recorder of /clock)',
             minimum=0, maximum=1000, read_only=True),
        Spec('reliability', 'reliable', f'QoS of odom, one of {list(RELIABILITIES)}: reliable '
             '(every message reaches a recorder: what lockstep needs) or best_effort (a '
             'realtime loop, where a late sample is of no use and a reliable writer costs CPU '
             'every cycle; rov run --mode realtime sets it)', read_only=True),
        Spec('history_depth', LOOP_DEPTH, 'history of the odom and /clock publishers (keep '
             'last; a best-effort odom keeps 1): a reader this many messages behind loses the '
             'oldest (a recorder of a lockstep fleet lags: rov run --vehicles sets 10000)',
             minimum=1, maximum=100000, read_only=True),
        Spec('duration', 0.0, 'simulated time after which the node exits [s]; 0: run forever',
             minimum=0.0, maximum=1e9),
        Spec('max_thrust', [1.0e5] * n, 'cmd_wrench beyond +-max_thrust per DOF is rejected '
             '[N | N m], > 0'),
        Spec('max_clock_skew', 1.0, 'realtime: cmd_wrench stamped farther than this from the '
             'node clock is rejected [s]; 0: off', minimum=0.0, maximum=1e9),
    ]


def parse_config(values: Mapping[str, Any], names: Sequence[str]) -> PlantConfig:
    tree = nested(values)
    n = len(names)
    plant = PlantParameters.from_mapping(tree, dof_names=names)
    mode = str(tree['mode'])
    if mode not in MODES:
        raise ConfigError('mode', f'must be one of {list(MODES)} (got {mode!r})')
    kinematics = str(tree['kinematics'])
    try:
        body_axes(kinematics, names)
    except ValueError as error:
        raise ConfigError('kinematics', str(error)) from None
    reliability = parse_reliability(tree['reliability'], 'reliability')
    on_timeout = str(tree['lockstep_on_timeout'])
    if on_timeout not in ('wait', 'hold'):
        raise ConfigError('lockstep_on_timeout', f"must be 'wait' or 'hold' (got {on_timeout!r})")
    return PlantConfig(
        plant, float_list(tree['initial_position'], 'initial_position', n),
        float_list(tree['initial_velocity'], 'initial_velocity', n), str(tree['world_frame']),
        str(tree['body_frame']), mode, as_float(tree['rate'], 'rate', strictly_positive=True),
        as_int(tree['substeps'], 'substeps', minimum=1),
        as_float(tree['command_timeout'], 'command_timeout', minimum=0.0),
        as_float(tree['lockstep_timeout'], 'lockstep_timeout', strictly_positive=True),
        as_float(tree['lockstep_retry'], 'lockstep_retry', strictly_positive=True), on_timeout,
        as_float(tree['duration'], 'duration', minimum=0.0),
        float_list(tree['max_thrust'], 'max_thrust', n, strictly_positive=True),
        as_float(tree['max_clock_skew'], 'max_clock_skew', minimum=0.0),
        as_int(tree['lockstep_wait_odom'], 'lockstep_wait_odom', minimum=0),
        as_int(tree['lockstep_wait_clock'], 'lockstep_wait_clock', minimum=0), kinematics,
        as_int(tree['history_depth'], 'history_depth', minimum=1), reliability)


class PlantNode(Node):
    """The plant adapter; topic names are constructor arguments (relative by default)."""

    def __init__(self, *, context: Context | None = None, node_name: str = 'plant',
                 odom_topic: str = 'odom', cmd_topic: str = 'cmd_wrench',
                 status_topic: str = 'plant/status', setpoint_topic: str = 'thrusters/setpoint',
                 thrust_topic: str = 'thrusters/thrust', **kwargs: Any) -> None:
        super().__init__(node_name, context=context, **kwargs)
        vehicle_file = self.declare_parameter('vehicle_file', '',
                                              vparams.VEHICLE_FILE.descriptor()).value
        vehicle = vparams.vehicle_from_parameter(str(vehicle_file))
        names = self.declare_parameter('dof_names', list(DOF_NAMES), Spec(
            'dof_names', list(DOF_NAMES), 'simulated DOFs', read_only=True).descriptor()).value
        self._slots = conv.dof_slots(names)
        values = declare(self, parameter_specs(len(names)))
        option_values = declare(self, [Spec(*row) for row in plant_options.parameter_rows(
            len(names))])                    # thrusters, sensing, current: rov_sim.plant_options
        self._tau = np.zeros((1, len(names)))    # always finite, within +-max_thrust
        self._params = Validated(self, values, lambda v: parse_config(v, names), self._apply)
        cfg = self._params.config
        self._cfg = cfg
        self._apply(cfg, ())
        self._opts: plant_options.PlantOptionState | None = None
        self._options = Validated(self, {**values, **option_values},
                                  lambda v: plant_options.parse_node_options(v, len(names)),
                                  self._apply_options)
        self._apply_options(self._options.config, ())
        self._vehicle: VehiclePlant | None = None
        if vehicle is not None:         # the coupled vehicle (rov_control.ros.vehicle_params)
            vehicle_values = declare(self, vparams.plant_specs())
            self._vehicle_params = Validated(self, vehicle_values,
                                             lambda v: vparams.parse_plant(v, vehicle),
                                             self._apply_vehicle)
            vcfg = self._vehicle_params.config
            self._vehicle = VehiclePlant(vehicle, vcfg.s0, vcfg.current)
            self._apply_vehicle(vcfg, ())
            if self._opts is not None:
                self.get_logger().warn('the plant options (thrust_*, sensing, current) do not '
                                       'apply to the vehicle of vehicle_file: not used')
        self._x = cfg.initial_position[None].copy()
        self._v = cfg.initial_velocity[None].copy()
        n = len(names)
        self._axes = np.array(cfg.axes, dtype=np.int64)
        self._body = self._axes[0] >= 0
        # the paper's plant in body kinematics: no lag (so tau_a stays 0), no current
        self._no_lag, self._no_limit = np.zeros(n), np.full(n, np.inf)
        self._no_tau_a, self._no_current = np.zeros(n), np.zeros(n)
        if process.stop_requested() is None:     # load the compiled kernel before the first step
            if self._vehicle is not None:
                VehiclePlant(self._vehicle.vehicle, self._vehicle.s0).advance(0.01, 1)
            elif self._body:
                advance_body(self._x[0].copy(), self._v[0].copy(), np.zeros(n), np.zeros(n),
                             np.zeros(n), self._m[0], self._dq[0], self._dl[0], self._b[0],
                             self._no_lag, self._no_limit, self._axes, 0.01, 1)
            else:
                advance_batch(self._x, self._v, self._tau, self._m, self._dq, self._dl,
                              self._b, 0.01, 1)
        self._lockstep = cfg.mode == 'lockstep'
        self._period_ns = cfg.period_ns
        self._end_ns = conv.seconds_to_ns(cfg.duration) if cfg.duration > 0 else None
        self._t_ns = 0                       # simulated time of the state x, v
        self._k = 0
        self.done = False
        self.exit_status = 0
        # statistics
        self._latency = LatencyHistogram()
        self._misses = self._dropped = self._overruns = self._commands = 0
        self._last_cmd_ns = -1
        self._cmd_wall_ns: int | None = None    # monotonic [ns] of the last valid command
        self._first_cmd_s: float | None = None   # process start -> first command [s]
        self._status = diag.NodeStatus(self.get_fully_qualified_name())
        self._log_1s, self._log_5s = diag.Throttled(self, 1.0), diag.Throttled(self, 5.0)
        # hot path in CDR: commands taken raw (read by one compiled call), odometry and /clock
        # published as bytes (rclpy's message conversions cost more than the whole step)
        self._body_bytes = compiled.frame_bytes(cfg.body_frame)
        self._cmd_tau = np.zeros(n)              # a command's thrust, before its stamp check
        self._scratch = np.zeros(1)
        if process.stop_requested() is None:    # load the compiled reader now
            compiled.read_wrench(b'', self._body_bytes, self._thrust_bounds, self._cmd_columns,
                                 self._cmd_tau, self._scratch)
        self._now_ns = self.get_clock().handle.get_now    # .nanoseconds: Clock.now() is dearer
        self._odom_cdr = views.OdometryCdr(cfg.world_frame, cfg.body_frame)
        self._clock_cdr = views.ClockCdr()
        self._odom_bytes = b''
        self._odom_pub = self.create_publisher(Odometry, odom_topic, loop_publisher_qos(
            cfg.reliability, cfg.history_depth))
        self._status_pub = self.create_publisher(DiagnosticArray, status_topic, 10)
        self._cmd_topic = cmd_topic
        self._cmd_key = 'cmd_wrench' if self._vehicle is None else 'thrusters/setpoint'
        if self._vehicle is None:
            # cmd_wrench taken best effort, whatever the controller offers (rov_control.ros.qos)
            self.create_subscription(WrenchStamped, cmd_topic, self._on_cmd_cdr,
                                     LOOP_SUBSCRIPTION_QOS, raw=True)
        else:
            self._cmd_topic = setpoint_topic
            names = list(self._vehicle.vehicle.thruster_names)
            self._thrust_cdr = views.JointStateCdr(cfg.body_frame, names)
            self._setpoint = np.zeros(len(names))     # a setpoint's thrust, before its checks
            self._setpoint_pwm = np.zeros(len(names))
            if process.stop_requested() is None:    # load the compiled reader now
                compiled.read_joint_state(b'', len(names), 1.0, self._setpoint_pwm,
                                          self._setpoint, self._scratch)
            self._thrust_pub = self.create_publisher(JointState, thrust_topic,
                                                     loop_publisher_qos(cfg.reliability,
                                                                        cfg.history_depth))
            self.create_subscription(JointState, setpoint_topic, self._on_setpoint_cdr,
                                     LOOP_SUBSCRIPTION_QOS, raw=True)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.create_service(Trigger, '~/reset_stats', self._on_reset_stats)
        self.create_timer(1.0, self._publish_status)
        self.publish_diagnostics = diag.attach(self, self._status, before=self._status_values)
        if self._lockstep:
            self._clock_pub = self.create_publisher(Clock, '/clock', max(10, cfg.history_depth))
            self._started = False
            self._first_sent = False
            self._matched_since: float | None = None   # when the waited-for readers matched
            self._sent_wall = self._step_wall = time.monotonic()
            self.create_timer(cfg.lockstep_retry, self._on_retry)
            self._publish_first_step()
        else:
            self._sent_ns = -1
            self._answered_ns = -1
            self._tick_ns = 0
            self._late_seen = (0, 0)             # (dropped, overruns) at the last report
            self._timed_out = False
            self._wall0: int | None = None     # monotonic [ns] of the first tick
            self.create_timer(1.0 / cfg.rate, self._on_tick)
        self.get_logger().info(f'plant: {cfg.mode} at {cfg.rate:g} Hz on ' + (
            f'{list(names)}' if self._vehicle is None else
            f'the vehicle {vehicle_file} ({len(names)} thrusters)'))

    def _apply(self, cfg: PlantConfig, changed: Sequence[str]) -> None:
        psi = cfg.plant.psi[None]
        self._m, self._dq = psi[..., 0].copy(), psi[..., 1].copy()
        self._dl, self._b = psi[..., 2].copy(), psi[..., 3].copy()
        self._substeps = cfg.substeps
        self._max_tau = cfg.max_thrust[None]
        np.clip(self._tau, -self._max_tau, self._max_tau, out=self._tau)   # a limit lowered
        self._cmd_columns = compiled.wrench_columns(self._slots)
        self._thrust_bounds = compiled.wrench_bounds(self._cmd_columns, cfg.max_thrust)
        self._cfg = cfg
        if changed:
            self.get_logger().info(f'parameters {list(changed)} applied')

    def _apply_options(self, options: plant_options.PlantOptions, changed: Sequence[str]
                       ) -> None:
        """Post-set of the option parameters (:mod:`rov_sim.plant_options`)."""
        self._opts = plant_options.PlantOptionState.install(
            self._opts, options, self._cfg.period_ns / conv.NS_PER_S)
        changed = [name for name in changed if name in plant_options.PARAMETER_NAMES]
        if changed:
            self.get_logger().info(f'options {changed} applied')

    def _apply_vehicle(self, cfg: vparams.VehiclePlantConfig, changed: Sequence[str]) -> None:
        """Post-set of the vehicle's parameters: the failed thrusters (the others are read-only
        or read per message)."""
        assert self._vehicle is not None
        self._vehicle.set_failed(cfg.failed)
        self._vehicle_cfg = cfg
        if changed:
            names = [n for n, f in zip(self._vehicle.vehicle.thruster_names, cfg.failed) if f]
            self.get_logger().info(f'failed thrusters now {names}')

    def _odometry(self, stamp: int) -> bytes:
        """The odometry to publish at ``stamp`` [ns]."""
        if self._vehicle is not None:
            return self._odom_cdr.encode_vehicle(stamp, self._vehicle.s)
        return self._odom_cdr.encode(stamp, self._slots, *self._reading())

    def _publish_thrust(self, stamp: int) -> None:
        """The vehicle's thrusters/thrust at ``stamp`` [ns]: the thrust produced [N]."""
        if self._vehicle is not None:
            self._thrust_pub.publish(self._thrust_cdr.encode(stamp, effort=self._vehicle.thrust))

    def _hold_command(self, zero: bool = False) -> None:
        """The command just read becomes the held one (``zero``: zero thrust instead)."""
        if self._vehicle is not None:
            self._vehicle.f_cmd[:] = 0.0 if zero else self._setpoint
        elif zero:
            self._tau[:] = 0.0
        else:
            self._tau[0] = self._cmd_tau

    def _reading(self) -> tuple[np.ndarray, np.ndarray]:
        """(x, v) published as odom: the true state, or the noisy, delayed reading."""
        if self._opts is None:
            return self._x[0], self._v[0]
        return self._opts.measure(self._k, self._x[0], self._v[0])

    def _advance(self) -> None:
        """One period with tau held: finite and within +-max_thrust, since it is only ever
        zeroed, read from an accepted command, or clipped when max_thrust is lowered."""
        if self._vehicle is not None:       # the coupled vehicle (rov_sim.vehicle_plant)
            self._vehicle.advance(self._period_ns / conv.NS_PER_S, self._substeps)
        elif self._opts is not None:        # thrusters and current (rov_sim.plant_options)
            self._x, self._v = self._opts.advance(
                self._k, self._x, self._v, self._tau, self._m, self._dq, self._dl, self._b,
                self._period_ns / conv.NS_PER_S, self._substeps, self._axes)
        elif self._body:                    # in place: the pose rotates with the heading
            advance_body(self._x[0], self._v[0], self._no_tau_a, self._tau[0], self._no_current,
                         self._m[0], self._dq[0], self._dl[0], self._b[0], self._no_lag,
                         self._no_limit, self._axes, self._period_ns / conv.NS_PER_S,
                         self._substeps)
        else:
            self._x, self._v = advance_batch(self._x, self._v, self._tau, self._m, self._dq,
                                             self._dl, self._b, self._period_ns / conv.NS_PER_S,
                                             self._substeps)
        self._t_ns += self._period_ns
        self._k += 1
        if self._end_ns is not None and self._t_ns >= self._end_ns:
            self._finish()

    def _finish(self) -> None:
        self.done = True
        self._done_wall = time.monotonic()
        self._publish_status()
        self.get_logger().info(f'plant: done at t = {self._t_ns / conv.NS_PER_S:.3f} s; '
                               + ', '.join(f'{k.key}={k.value}' for k in self._stats()))

    # --- lockstep -----------------------------------------------------------------------------
    def _publish_step(self) -> None:
        self._odom_bytes = self._odometry(self._t_ns)
        self._odom_pub.publish(self._odom_bytes)    # first: the controller is waiting for it
        self._publish_thrust(self._t_ns)
        if self._clock_pub.get_subscription_count():   # no reader (rov study): no message
            self._clock_pub.publish(self._clock_cdr.encode(self._t_ns))
        self._sent_wall = self._step_wall = time.monotonic()

    def _publish_first_step(self) -> None:
        """Step 0 once the subscribers asked for are matched (so none misses t = 0)."""
        waiting = [f'{name} {pub.get_subscription_count()}/{want}' for name, pub, want in (
            ('odom', self._odom_pub, self._cfg.lockstep_wait_odom),
            ('/clock', self._clock_pub, self._cfg.lockstep_wait_clock))
            if pub.get_subscription_count() < want]
        now = time.monotonic()
        if waiting:
            self._matched_since = None
            self._log_5s.info('subscribers', 'lockstep: waiting for subscribers '
                              f'({", ".join(waiting)})')
            return
        if self._matched_since is None:
            self._matched_since = now
        if now - self._matched_since < START_SETTLE:
            return
        self._first_sent = True
        self._start_wall, self._start_reports = time.monotonic(), 0
        self._publish_step()

    def _log_start_wait(self, now: float) -> None:
        """Step 0 is out but no command has come back: normal while the controller starts
        (numba loads or compiles its laws); info every START_GRACE s, named."""
        waited = now - self._start_wall
        if waited >= START_GRACE * (self._start_reports + 1):
            self._start_reports += 1
            self.get_logger().info(
                f'lockstep: waiting for the first command on '
                f'{self.resolve_topic_name(self._cmd_topic)} ({waited:.0f} s; odom has '
                f'{self._odom_pub.get_subscription_count()} subscriber(s))')

    def _on_retry(self) -> None:
        if self.done:
            return
        if not self._first_sent:
            self._publish_first_step()
            return
        now = time.monotonic()
        if not self._started:
            self._log_start_wait(now)
        if now - self._sent_wall >= self._cfg.lockstep_retry:
            self._odom_pub.publish(self._odom_bytes)
            self._sent_wall = now
        if self._started and now - self._step_wall > self._cfg.lockstep_timeout:
            self._misses += 1
            self.get_logger().warn(f'lockstep: no cmd_wrench for t = {self._t_ns / 1e9:.3f} s '
                                   f'within {self._cfg.lockstep_timeout} s (misses: '
                                   f'{self._misses}); {self._cfg.lockstep_on_timeout}')
            self._step_wall = now
            if self._cfg.lockstep_on_timeout == 'hold':
                self._advance()
                if not self.done:
                    self._publish_step()

    def _on_cmd_cdr(self, data: bytes, now: int | None = None) -> None:
        """Serialized cmd_wrench received at the monotonic time ``now`` [ns] (default: now):
        read and checked (body frame, finite, within max_thrust) in one compiled call, then
        :meth:`_command`."""
        now = time.monotonic_ns() if now is None else now
        code, ns = compiled.read_wrench(data, self._body_bytes, self._thrust_bounds,
                                        self._cmd_columns, self._cmd_tau, self._scratch)
        self._arrived(now)
        if code == compiled.OK:
            self._command(ns, now, None)
            return
        rejection = checks.wrench_rejection(code, data, float(self._scratch[0]),
                                            body_frame=self._cfg.body_frame,
                                            bounds=self._thrust_bounds)
        if rejection.reason == checks.DECODE:
            diag.reject(self, self._status, 'cmd_wrench', rejection)
            return
        self._command(ns, now, rejection)

    def _on_setpoint_cdr(self, data: bytes, now: int | None = None) -> None:
        """Serialized thrusters/setpoint (the vehicle) received at the monotonic time ``now``
        [ns]: read and checked (the vehicle's count of thrusters, finite, within
        max_setpoint) in one compiled call, then :meth:`_command`."""
        now = time.monotonic_ns() if now is None else now
        assert self._vehicle is not None
        bound = self._vehicle_cfg.max_setpoint
        code, ns = compiled.read_joint_state(data, self._vehicle.n, bound, self._setpoint_pwm,
                                             self._setpoint, self._scratch)
        self._arrived(now)
        if code == compiled.OK:
            self._command(ns, now, None)
            return
        rejection = checks.joint_state_rejection(code, data, float(self._scratch[0]),
                                                 count=self._vehicle.n, bound=bound)
        if compiled.fault(code)[0] == compiled.Fault.DECODE:
            diag.reject(self, self._status, self._cmd_key, rejection)
            return
        self._command(ns, now, rejection)

    def _arrived(self, now: int) -> None:
        """A cmd_wrench (valid or not) arrived at the monotonic time ``now`` [ns]: the first
        one starts the command watchdog and is logged."""
        if self._first_cmd_s is not None:
            return
        self._first_cmd_s = process.seconds_since_start()
        self._cmd_wall_ns = now
        self.get_logger().info(f'first {self._cmd_key} received {self._first_cmd_s:.3f} s after '
                               'process start')

    def _command(self, ns: int, now: int, refused: checks.Rejection | None) -> None:
        """The command stamped ``ns`` [ns], received at the monotonic time ``now`` [ns]:
        ``refused`` by the compiled reader for that reason, or None: it passed its checks (all
        but the stamp's) and its thrust is in ``_cmd_tau``."""
        if self._lockstep:
            if ns != self._t_ns or self.done:
                return                      # a repeated or stale answer
            if not self._started:
                self._started, self._first_wall = True, time.monotonic()
            self._commands += 1
            if refused is None:
                self._status.count(self._cmd_key)
                self._hold_command()
            else:
                diag.reject(self, self._status, self._cmd_key, refused)
            self._advance()                 # rejected: the step advances with the held tau
            if not self.done:
                self._publish_step()
            return
        now_ns = self._now_ns().nanoseconds
        rejection = refused or checks.check_stamp(ns, last_ns=self._last_cmd_ns, now_ns=now_ns,
                                                  max_skew=self._cfg.max_clock_skew)
        if rejection is not None:
            diag.reject(self, self._status, self._cmd_key, rejection)
            return
        self._status.count(self._cmd_key)
        self._hold_command()
        self._last_cmd_ns = ns
        self._latency.add((now_ns - ns) * 1e-3)
        if ns == self._sent_ns:
            self._answered_ns = ns
        self._commands += 1
        self._cmd_wall_ns = now
        if self._timed_out:
            self._timed_out = False
            self._status.set_flag('command_timeout', False)
            self.get_logger().info('cmd_wrench resumed')

    # --- realtime -----------------------------------------------------------------------------
    def _on_tick(self) -> None:
        self.tick(time.monotonic_ns())

    def tick(self, now: int) -> None:
        """One realtime tick at the monotonic time ``now`` [ns]: advance the periods due."""
        if self.done:
            return
        if self._wall0 is None:
            self._wall0, self._k0 = now, self._k
        # Simulated time is locked to the wall clock: a late tick advances the periods it
        # missed (counted as overruns), so t_sim stays within one period of the elapsed time.
        behind = (now - self._wall0) // self._period_ns + 1 - (self._k - self._k0)
        steps = int(min(max(behind, 1), 100))
        if steps > 1:
            self._overruns += steps - 1
            self._log_1s.warn('overrun', (
                f'tick {steps - 1} period(s) late: the plant was not scheduled in time (an '
                f'overloaded machine); {self._overruns} overruns so far, the periods advanced '
                'with the held command'))
        if self._sent_ns >= 0 and self._answered_ns != self._sent_ns:
            self._dropped += 1
            self._log_1s.warn('dropped', (
                f'cycle dropped: no command for the odometry stamped {self._sent_ns} ns by the '
                f'next tick ({(now - self._tick_ns) / 1e3:.0f} us later: the controller or DDS '
                f'was late); {self._dropped} dropped so far, the previous command held'))
        self._tick_ns = now
        timeout = self._cfg.command_timeout
        # before the first command the graph is still starting: zero thrust, but no fault
        last = self._cmd_wall_ns
        if (not self._timed_out and last is not None and timeout > 0
                and now - last > timeout * conv.NS_PER_S):
            self._timed_out = True
            self.get_logger().warn(f'no cmd_wrench for {self._cfg.command_timeout} s: '
                                   'applying zero thrust')
            self._status.set_flag('command_timeout', True, message='no valid cmd_wrench for '
                                  f'{timeout:g} s: zero thrust')
            self.publish_diagnostics()
        if self._timed_out or last is None:
            self._hold_command(zero=True)
        for step in range(steps):
            if self.done:
                return
            self._advance()
            if step < steps - 1 and self._opts is not None and self._opts.options.delay_steps:
                self._reading()         # into the delay line: the delay counts plant steps
        if self.done:
            return
        stamp = self._now_ns().nanoseconds
        self._odom_pub.publish(self._odometry(stamp))
        self._publish_thrust(stamp)
        self._sent_ns = stamp

    def _status_values(self, status: diag.NodeStatus) -> None:
        status.values.update({'mode': self._cfg.mode, 'sim_time': self._t_ns / conv.NS_PER_S,
                              'steps': self._k, 'misses': self._misses,
                              'dropped': self._dropped, 'overruns': self._overruns})
        status.counts['odom'] = self._k
        if self._misses:
            status.set_flag('lockstep_misses', True)
        if not self._lockstep:                  # late cycles since the previous report
            dropped = self._dropped - self._late_seen[0]
            overruns = self._overruns - self._late_seen[1]
            self._late_seen = (self._dropped, self._overruns)
            status.set_flag('late_cycles', dropped > 0 or overruns > 0, message=(
                f'{dropped} dropped (command not back by the next tick), {overruns} overruns '
                '(ticks late by whole periods) since the previous report'))

    # --- services and status ------------------------------------------------------------------
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        self._x = self._cfg.initial_position[None].copy()
        self._v = self._cfg.initial_velocity[None].copy()
        self._tau[:] = 0.0
        if self._opts is not None:
            self._opts.reset()
        if self._vehicle is not None:
            self._vehicle.reset()
        response.success, response.message = True, 'state reset to the initial state'
        return response

    def _on_reset_stats(self, request: Trigger.Request, response: Trigger.Response
                        ) -> Trigger.Response:
        self._latency.reset()
        self._misses = self._dropped = self._overruns = self._commands = 0
        self._late_seen = (0, 0)
        self._stats_k0 = self._k
        response.success, response.message = True, 'statistics reset'
        return response

    def _stats(self) -> list[KeyValue]:
        lat = self._latency
        p50, p99, top = (lat.percentile(50), lat.percentile(99), lat.max) if lat.count else (
            float('nan'),) * 3
        values = {'mode': self._cfg.mode, 'steps': self._k,
                  'steps_since_reset': self._k - getattr(self, '_stats_k0', 0),
                  'sim_time': self._t_ns / conv.NS_PER_S, 'commands': self._commands,
                  'misses': self._misses, 'dropped': self._dropped, 'overruns': self._overruns,
                  'latency_p50_us': p50, 'latency_p99_us': p99, 'latency_max_us': top,
                  'done': self.done}
        if self._lockstep and self._started:     # wall time since the first command [s]
            values['wall_s'] = (self._done_wall if self.done else time.monotonic()) - \
                self._first_wall
        return [KeyValue(key=k, value=str(v)) for k, v in values.items()]

    def _publish_status(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        level = DiagnosticStatus.WARN if self._misses or self._dropped else DiagnosticStatus.OK
        msg.status = [DiagnosticStatus(level=level, name=self.get_fully_qualified_name(),
                                       message=self._cfg.mode, values=self._stats())]
        self._status_pub.publish(msg)


def main(args: Sequence[str] | None = None) -> int:
    return run_node('plant', lambda context: PlantNode(context=context), args)


if __name__ == '__main__':
    process.end(main())

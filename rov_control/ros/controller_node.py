"""``controller``: the laws of Section 3 and PID (7) as a ROS 2 node (a thin adapter of the core).

Subscribes ``odom`` (nav_msgs/Odometry) and ``reference`` (trajectory_msgs/
MultiDOFJointTrajectory, transient local); every valid odometry message goes through one
compiled call, :func:`rov_control.ros.controller_cycle.controller_cycle` (read -> reference ->
the control sample of every DOF -> the three messages), and the node publishes them:
``cmd_wrench`` stamped like that odometry, then ``controller/error`` (dx, dv, tau) and
``controller/estimates`` (Psi^_k, the estimates tau_k was computed with). Time is taken from
message stamps only, never from the wall clock, so a lockstep run is deterministic.

- Frames (``kinematics``, read-only): ``body`` (default) reads odom as REP-105 has it, the pose
  in the world frame and the twist in the body frame, and forms dx, dv and the feed-forward in
  body coordinates (:mod:`rov_control.core.tracking_errors`), so ``controller/error`` is in
  body coordinates, as the laws see it; ``decoupled`` treats every DOF on its own (the paper's
  Section 4; on a body plant it is the naive controller).
- PID (7): ``ki`` per DOF; its integral is reset when ``law`` changes and held while the thrust
  saturates (clipped at ``max_thrust``, or by the thruster model of ``safeguards.*``).

- Reference timing: ``header.stamp`` is the start time; a zero stamp starts the trajectory at
  the stamp of the next odometry. Before any reference the pose of the first odometry is held.
- Live parameter changes are validated (refused with a reason); ``law`` switches live. The
  adaptive estimates Psi^ are state: they are kept across a law switch, so switching to an
  adaptive law starts from the current Psi^ (Psi^(0) until an adaptive law has run); setting any
  ``psi_hat0.*`` resets Psi^ to it.
- tau is never non-finite: a non-finite result is replaced by zero thrust (Psi^ held) with a
  warning.
- A repeated odometry stamp (the lockstep plant retransmits while it waits) is answered with
  the command already computed for it; the estimates do not advance twice.
- Bad input (:mod:`rov_control.ros.message_checks`): an odometry or reference that is non-finite,
  beyond ``max_position``/``max_velocity``, has a non-unit quaternion, a wrong frame, an
  out-of-order stamp (or one farther than ``max_clock_skew`` from the node clock, if set), or a
  reference without points, with non-increasing times or wrong array lengths, is rejected: a
  throttled warning, a counter per reason on ``/diagnostics``, and the state (Psi^, reference,
  held pose) stays as it was; a rejected odometry is answered with zero wrench. (Odometry is
  read and checked inside the compiled cycle, which returns the reason of a refusal; the node
  words it.)
- tau is clipped to +-``max_thrust`` per DOF (counted), so no out-of-limit command leaves.
- QoS: the outputs are reliable, or best effort keep-last 1 with ``reliability: best_effort``
  (``rov run --mode realtime``); ``odom`` is taken best effort, which matches either kind of
  plant (:mod:`rov_control.ros.qos`).
- Beyond the paper, off by default (:mod:`rov_control.ros.controller_options`): the
  safeguards of the adaptive update (``safeguards.*``) and position-only sensing
  (``velocity_from_position_cutoff_hz``).
- Stale odometry: none received for ``odom_timeout`` [s] (steady clock; 0: off) -> zero wrench
  is commanded every 0.1 s, the ``odom_stale`` flag raised (ERROR) and logged once; the next
  valid odometry clears it. A restarted plant may restart its stamps: after a stale period any
  stamp is accepted, and a reference that started on receipt restarts with it when time went
  backwards (lockstep); a realtime plant's wall-clock stamps just continue.
- The time from process start to the first command published is logged once (info); numba
  loading (or, with a cold cache, compiling) the kernels takes most of it.
- ``vehicle_file`` (read-only; empty: the per-DOF controller above): the coupled 6-DOF vehicle
  of that file. The DOFs are surge, sway, heave, roll, pitch, yaw (every per-DOF parameter has
  six entries); each cycle is one compiled call (:mod:`rov_control.ros.vehicle_cycle`): the
  errors in body coordinates with R(q), the six control samples and the allocation, exactly
  the offline vehicle kernel's sample. It publishes, besides cmd_wrench (all six components)
  and controller/*, ``thrusters/setpoint`` (sensor_msgs/JointState: effort the allocated
  thrust [N], position its PWM [us]) stamped like the odometry, first (the vehicle plant waits
  for it). ``allocation`` (live) is ``scaled``, ``pseudo_inverse`` (both compiled) or ``qp``
  (DAQP, from Python); ``failed_thrusters`` (live, names of the vehicle file; an unknown one is
  refused) are left out of the allocation and get 0 N. Zero wrench (a rejected or stale
  odometry) comes with a zero setpoint. Position-only sensing is not used on the vehicle.
"""

from __future__ import annotations

if __name__ == '__main__':      # first, before numba/rclpy: SIGINT/SIGTERM request a clean stop
    from rov_control.ros import process
    process.install()

from dataclasses import dataclass
import time
from typing import Any, Mapping, Sequence

from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from trajectory_msgs.msg import MultiDOFJointTrajectory

from rov_control.core import defaults
from rov_control.core.allocation import allocation_arrays, Allocator
from rov_control.core.config import controller_from_mapping, ControllerConfig
from rov_control.core.laws import LAW_KEYS
from rov_control.core.loop import ControlLoop
from rov_control.core.reference import Knots, reference_arrays, UNANCHORED
from rov_control.core.vehicle_loop import vehicle_is_angle
from rov_control.codec import compiled, views
from rov_control.codec.errors import CdrFormatError
from rov_control.codec.trajectory import decode_multidof_trajectory, knots_from_points
from rov_control.ros import controller_cycle as cycle
from rov_control.ros import controller_options
from rov_control.ros import vehicle_cycle as vcycle
from rov_control.ros import vehicle_params as vparams
from rov_control.ros import conversions as conv
from rov_control.ros import diagnostics as diag
from rov_control.ros import process
from rov_control.ros import message_checks as checks
from rov_control.ros.params import declare, nested, run_node, Spec, Validated
from rov_control.ros.vehicle_path import VehiclePath
from rov_control.ros.qos import (CONTROLLER_OUTPUT_DEPTH as OUTPUT_DEPTH, loop_publisher_qos,
                                 LOOP_SUBSCRIPTION_QOS, parse_reliability, REFERENCE_QOS,
                                 RELIABILITIES)
from rov_sim.kinematics import BODY, body_axes, KINEMATICS, NO_AXES
from rov_sim.jit import CompiledCall
from rov_sim.params import DOF_NAMES, PARAM_NAMES, TABLE3
from rov_sim.config_values import as_float, ConfigError, float_list
from rov_sim.vehicle import bank_curve, DOF_NAMES_6, thruster_arrays

REFERENCE_GRACE = 10.0   # [s] of odometry without a reference before it is a warning


@dataclass(frozen=True)
class ControllerNodeConfig:
    """The parsed parameters: controlled DOFs, the law configuration, period [s], frames."""

    dof_names: tuple[str, ...]
    controller: ControllerConfig
    control_period: float
    wait_for_reference: bool
    body_frame: str
    world_frame: str
    odom_timeout: float
    max_thrust: np.ndarray
    limits: checks.Limits
    reliability: str = 'reliable'

    @property
    def slots(self) -> np.ndarray:
        return conv.dof_slots(self.dof_names)

    @property
    def axes(self) -> tuple[int, int, int]:
        """(surge, sway, yaw) indices the errors rotate with (rov_sim.kinematics.body_axes)."""
        return body_axes(self.controller.kinematics, self.dof_names)


def parameter_specs(dof_names: Sequence[str]) -> list[Spec]:
    """Every parameter of the node; per-DOF defaults for the DOFs in ``dof_names`` (the
    vehicle's roll and pitch take yaw's: an angle)."""
    n = len(dof_names)
    named = [name if name in DOF_NAMES else 'yaw' for name in dof_names]
    specs = [
        Spec('law', 'el', f'control law for every DOF, one of {list(LAW_KEYS)}'),
        Spec('law_per_dof', [], "optional per-DOF override of law ('' keeps law)",
             element=str),
        Spec('kp', defaults.per_dof(defaults.KP, named),
             'position gain k_p per DOF [N/m | N m/rad], > 0'),
        Spec('kd', defaults.per_dof(defaults.KD, named),
             'velocity gain k_d per DOF [N s/m | N m s/rad], > 0'),
        Spec('ki', [0.0] * n, 'PID (7) integral gain K_i per DOF [N/(m s) | N m/(rad s)], >= 0'),
        Spec('kinematics', BODY, f'frame of the errors, one of {list(KINEMATICS)}: body (odom '
             'twist in the body frame, errors rotated by the heading) or decoupled (per DOF)',
             read_only=True),
        Spec('epsilon', [0.0] * n, 'eANL cross-term eps per DOF [1/s], >= 0 (> 0 for eANL)'),
        Spec('control_period', 0.01, 'control period T [s] of the Euler update of Psi^; must '
             'equal the plant step', minimum=1e-6, maximum=10.0),
        Spec('wait_for_reference', False, 'answer no odometry before a reference arrived '
             '(lockstep: the plant waits, so the run starts on the reference)'),
        Spec('body_frame', 'base_link_fsd', 'frame_id of cmd_wrench', read_only=True),
        Spec('world_frame', 'odom_ned', 'expected frame_id of odom and reference',
             read_only=True),
        Spec('odom_timeout', 0.5, 'stale odometry: zero wrench after this long without one '
             '[s]; 0: off', minimum=0.0, maximum=3600.0),
        Spec('max_thrust', [defaults.MAX_THRUST] * n,
             'tau is clipped to +-max_thrust per DOF [N | N m], > 0'),
        Spec('max_position', 1.0e4, 'odom/reference |position| above this is rejected [m]',
             minimum=1e-3, maximum=1e9),
        Spec('max_velocity', 50.0, 'odom/reference |velocity| above this is rejected '
             '[m/s | rad/s]', minimum=1e-3, maximum=1e9),
        Spec('max_clock_skew', 0.0, 'odom stamps farther than this from the node clock are '
             'rejected [s]; 0: off (time comes from the stamps)', minimum=0.0, maximum=1e9),
        Spec('path_spacing', 0.5, 'the vehicle path (nav_msgs/Path on path, published at 1 Hz '
             'when it grew) keeps one odometry pose per this much stamp time [s]; 0: off',
             minimum=0.0, maximum=3600.0, read_only=True),
        Spec('path_length', 2000, 'poses the vehicle path keeps (the newest)', minimum=1,
             maximum=1_000_000, read_only=True),
        Spec('reliability', 'reliable', f'QoS of cmd_wrench and controller/*, one of '
             f'{list(RELIABILITIES)}: reliable (every message reaches a recorder: lockstep) or '
             'best_effort (a realtime loop, where a late command is of no use and a reliable '
             'writer costs CPU every cycle; rov run --mode realtime sets it)', read_only=True),
    ]
    for name in PARAM_NAMES:
        specs.append(Spec(f'model.{name}', defaults.per_dof(TABLE3[name], named),
                          f'{name} per DOF believed by EL/NL (Table 3 units)'))
        specs.append(Spec(f'gamma.{name}', [0.0] * n,
                          f'adaptation gain gamma for {name} per DOF, >= 0'))
        specs.append(Spec(f'psi_hat0.{name}', [0.0] * n,
                          f'initial estimate of {name} per DOF (setting it resets Psi^)'))
    return specs


def parse_config(values: Mapping[str, Any], dof_names: Sequence[str]) -> ControllerNodeConfig:
    """The node's flat parameter values -> ControllerNodeConfig; ConfigError names the key."""
    tree = nested(values)
    mapping: dict[str, Any] = {k: tree[k] for k in ('law', 'kp', 'kd', 'ki', 'kinematics',
                                                    'epsilon', 'gamma', 'model', 'psi_hat0')}
    per_dof = tree.get('law_per_dof')
    if per_dof and any(entry != '' for entry in per_dof):
        mapping['law_per_dof'] = list(per_dof)
    controller = controller_from_mapping(mapping, None, len(dof_names), prefix='')
    try:
        body_axes(controller.kinematics, dof_names)
    except ValueError as error:
        raise ConfigError('kinematics', str(error)) from None
    period = as_float(tree['control_period'], 'control_period', strictly_positive=True)
    reliability = parse_reliability(tree['reliability'], 'reliability')
    limits = checks.Limits(
        max_position=as_float(tree['max_position'], 'max_position', strictly_positive=True),
        max_velocity=as_float(tree['max_velocity'], 'max_velocity', strictly_positive=True),
        max_clock_skew=as_float(tree['max_clock_skew'], 'max_clock_skew', minimum=0.0))
    return ControllerNodeConfig(
        tuple(dof_names), controller, period, bool(tree['wait_for_reference']),
        str(tree['body_frame']), str(tree['world_frame']),
        as_float(tree['odom_timeout'], 'odom_timeout', minimum=0.0),
        float_list(tree['max_thrust'], 'max_thrust', len(dof_names), strictly_positive=True),
        limits, reliability)


class ControllerNode(Node):
    """The controller adapter; topic names are constructor arguments (relative by default)."""

    def __init__(self, *, context: Context | None = None, node_name: str = 'controller',
                 odom_topic: str = 'odom', cmd_topic: str = 'cmd_wrench',
                 reference_topic: str = 'reference', error_topic: str = 'controller/error',
                 estimates_topic: str = 'controller/estimates', path_topic: str = 'path',
                 setpoint_topic: str = 'thrusters/setpoint', **kwargs: Any) -> None:
        super().__init__(node_name, context=context, **kwargs)
        vehicle = vparams.vehicle_from_parameter(str(self.declare_parameter(
            'vehicle_file', '', vparams.VEHICLE_FILE.descriptor()).value))
        all_names = list(DOF_NAMES if vehicle is None else DOF_NAMES_6)
        names = self.declare_parameter(
            'dof_names', all_names, Spec('dof_names', all_names, 'controlled DOFs (others get '
                                         'zero wrench; with vehicle_file all six)',
                                         read_only=True).descriptor()).value
        if vehicle is None:
            conv.dof_slots(names)
        elif list(names) != all_names:
            raise ConfigError('dof_names', f'the vehicle has the DOFs {all_names} (got {names})')
        self._vehicle = vehicle
        values = declare(self, parameter_specs(names))
        option_values = declare(self, [Spec(*row) for row in controller_options.parameter_rows(
            len(names))])    # safeguards, velocity from position: nodes.controller_options
        self._params = Validated(self, values, lambda v: parse_config(v, names), self._apply)
        cfg = self._params.config
        n = len(names)
        # the per-sample step and its state (Psi^, options): rov_control.core.loop; the
        # cycle's state (last pose and stamp, held pose): rov_control.ros.controller_cycle
        # (the vehicle: rov_control.ros.vehicle_cycle; the reference's DOFs north, east, down
        # and heading are the slots of surge, sway, heave and yaw)
        if vehicle is None:
            self._slots = cfg.slots
            self._is_angle = np.array([name == 'yaw' for name in names])
            self._loop = ControlLoop(cfg.controller, cfg.control_period, cfg.max_thrust,
                                     self._is_angle, cfg.axes)
            self._cycle: Any = cycle.new_cycle(n, -1)
        else:
            self._slots = vcycle.REFERENCE_SLOTS
            self._is_angle = vehicle_is_angle()
            self._loop = ControlLoop(cfg.controller, cfg.control_period, cfg.max_thrust,
                                     self._is_angle, NO_AXES)
            self._cycle = vcycle.new_cycle(-1)
        self._x = self._cycle.x                  # the odometry, converted (the path's pose)
        zeros = np.zeros((2, len(self._slots)))
        self._reference = reference_arrays(Knots(np.arange(2.0), zeros, zeros, zeros), 0)
        self._on_receipt = False                 # the reference starts at its first odometry
        self._prev_ns = -1                       # last accepted stamp, kept across staleness
        self._last_odom_wall: float | None = None
        self._first_cmd_s: float | None = None   # process start -> first command [s]
        self._status = diag.NodeStatus(self.get_fully_qualified_name())
        self._log_slow = diag.Throttled(self, REFERENCE_GRACE)
        self._log_5s = diag.Throttled(self, 5.0)
        self._apply(cfg, ())
        self._options = Validated(
            self, {**values, **option_values},
            lambda v: controller_options.parse_node_options(v, n), self._apply_options)
        self._apply_options(self._options.config, ())
        self._warm_up()
        self._zero_cmd = conv.wrench_message(cfg.body_frame)
        self._zeros = np.zeros(n)
        self._zero_slots = np.zeros(len(self._slots))
        # hot path in CDR: odometry taken raw into a reused view, outputs published as bytes
        # (rclpy's conversion of an Odometry to Python costs more than the cycle)
        self._outputs = views.ControllerOutputs(
            cfg.body_frame, names, self._slots,
            columns=None if vehicle is None else np.arange(6, dtype=np.int64))
        self._messages = cycle.Messages(*self._outputs.targets())
        # the last outputs as published (a retransmitted odometry gets the same command)
        self._cmd_bytes, self._error_bytes, self._estimates_bytes = self._outputs.encode(
            -1, self._zeros, self._zeros, self._zeros, self._loop.psi_hat[0])
        self._odometry_format()
        self._update_fast()
        self._setpoint_bytes = b''
        if vehicle is None:
            self._controller_cycle = CompiledCall(cycle.controller_cycle)
            self._respond: Any = cycle.respond
        else:
            self._vehicle_setup(vehicle, cfg.body_frame)
            self._controller_cycle = CompiledCall(vcycle.vehicle_cycle)
            self._respond = vcycle.respond
        if process.stop_requested() is None:        # load the compiled cycle now
            self._controller_cycle(b'', self._format, self._reference, self._control_parts,
                                   self._messages, self._cycle)
        outputs = loop_publisher_qos(cfg.reliability, OUTPUT_DEPTH)
        if vehicle is not None:
            self._setpoint_pub = self.create_publisher(JointState, setpoint_topic, outputs)
        self._cmd_pub = self.create_publisher(WrenchStamped, cmd_topic, outputs)
        self._error_pub = self.create_publisher(JointState, error_topic, outputs)
        self._estimates_pub = self.create_publisher(Float64MultiArray, estimates_topic, outputs)
        self.create_subscription(MultiDOFJointTrajectory, reference_topic, self._on_reference,
                                 REFERENCE_QOS, raw=True)
        self.create_subscription(Odometry, odom_topic, self._on_odom_cdr, LOOP_SUBSCRIPTION_QOS,
                                 raw=True)
        self._odom_topic, self._reference_topic = odom_topic, reference_topic
        self._reference_wait_since: float | None = None
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.1, self._watchdog, clock=self._steady)
        self._path: VehiclePath | None = None
        spacing = float(values['path_spacing'])
        if spacing > 0:
            self._path = VehiclePath(names if vehicle is None else DOF_NAMES, cfg.world_frame,
                                     conv.seconds_to_ns(spacing), int(values['path_length']))
            self._path_pub = self.create_publisher(Path, path_topic, 1)
            self.create_timer(1.0, self._publish_path, clock=self._steady)
        self.publish_status = diag.attach(self, self._status, before=self._status_values)
        self.get_logger().info(f'controller: laws {[law.key for law in cfg.controller.laws]} '
                               f'on {list(names)}')

    def _apply(self, cfg: ControllerNodeConfig, changed: Sequence[str]) -> None:
        """Post-set: install the new configuration in the loop (Psi^ is kept unless a
        ``psi_hat0.*`` changed: then Psi^ = Psi^(0))."""
        c = cfg.controller
        self._loop.configure(c, cfg.control_period, cfg.max_thrust, reset_estimates=any(
            name.startswith('psi_hat0.') for name in changed))
        self._wait = cfg.wait_for_reference
        self._cfg = cfg
        self._install_parts()
        if hasattr(self, '_cycle'):                 # a live change
            self._odometry_format()
            self._update_fast()
        if changed:
            self.get_logger().info(f'parameters {list(changed)} applied; laws now '
                                   f'{[law.key for law in c.laws]}')

    def _apply_options(self, options: controller_options.ControllerOptions,
                       changed: Sequence[str]) -> None:
        """Post-set of the option parameters; Psi^(0) is projected onto the bounds at start and
        whenever psi_hat0 is set (after :meth:`_apply` reset Psi^ to it)."""
        self._loop.set_options(options, project=not changed or any(
            name.startswith('psi_hat0.') for name in changed))
        self._install_parts()
        if self._vehicle is not None and options.cutoff_hz > 0:
            self.get_logger().warn('position-only sensing is not used on the vehicle of '
                                   'vehicle_file: the odometry twist is')
        changed = [name for name in changed if name in controller_options.PARAMETER_NAMES]
        if changed:
            self.get_logger().info(f'options {changed} applied')

    def _install_parts(self) -> None:
        """What the compiled cycle takes besides the message (after any configuration)."""
        if self._vehicle is None:
            self._control_parts: Any = self._loop.parts
        elif hasattr(self, '_thrusters'):
            self._control_parts = vcycle.VehicleControl(self._loop.parts, self._thrusters)

    def _vehicle_setup(self, vehicle: Any, body_frame: str) -> None:
        """The vehicle's allocation parameters, thrusters/setpoint message and state."""
        bank = thruster_arrays(vehicle)
        self._bank = bank
        n = len(vehicle.thruster_names)
        buf, at = views.joint_state_buffer(body_frame, vehicle.thruster_names,
                                           (True, False, True))
        self._setpoint_buf = buf
        self._thrusters = vcycle.Thrusters(
            allocation_arrays(bank.T, bank.f_min, bank.f_max, np.zeros(n, bool), True),
            bank_curve(bank), np.ones(1, np.bool_), np.zeros(n), np.zeros(n),
            np.zeros(1, np.bool_), np.frombuffer(buf, np.uint8), at, np.zeros(1))
        values = declare(self, vparams.controller_specs())
        self._allocation = Validated(self, values, lambda v: vparams.parse_allocation(
            v, vehicle), self._apply_allocation)
        self._apply_allocation(self._allocation.config, ())
        self._setpoint_bytes = bytes(buf)

    def _apply_allocation(self, config: vparams.AllocationConfig,
                          changed: Sequence[str]) -> None:
        """Post-set of ``allocation`` and ``failed_thrusters``: T+ of the healthy thrusters
        (compiled methods) or the QP's allocator."""
        bank = self._bank
        self._failed = config.failed
        self._qp = (Allocator(bank.T, bank.f_min, bank.f_max, 'qp')
                    if config.method == 'qp' else None)
        if self._qp is not None:     # build the QP and load its compiled parts now: in the
            self._qp.allocate(np.zeros(6), config.failed)  # first cycle, they cost 0.3 s
        self._thrusters = self._thrusters._replace(allocation=allocation_arrays(
            bank.T, bank.f_min, bank.f_max, config.failed, config.method == 'scaled'))
        self._thrusters.compiled[0] = self._qp is None
        self._install_parts()
        if changed and self._vehicle is not None:
            failed = [name for name, f in zip(self._vehicle.thruster_names, config.failed) if f]
            self.get_logger().info(f'allocation {config.method}, failed thrusters {failed}')

    def _warm_up(self) -> None:
        """Load the compiled kernels now, not in the first control cycle (not at all if the
        process is already asked to stop: it would end right after)."""
        if process.stop_requested() is not None:
            return
        self._loop.warm_up()

    @property
    def has_reference(self) -> bool:
        """A reference has been received (active, or waiting for its first odometry): a host
        of several nodes (:mod:`rov_control.ros.fleet_host`) starts the plants after that, so
        that decoding a long reference does not hold up another vehicle's control loop."""
        return bool(self._cycle.has_reference[0])

    def _odometry_format(self) -> None:
        cfg, limits = self._cfg, self._cfg.limits
        self._format = cycle.OdometryFormat(
            compiled.frame_bytes(cfg.world_frame), compiled.frame_bytes(cfg.body_frame),
            np.array([limits.max_position, limits.max_velocity, limits.quaternion_tolerance]),
            self._slots)

    def _update_fast(self) -> None:
        """Whether the compiled cycle completes a sample without the node's checks: not while
        the odometry is stale, while waiting for a first reference, or with the clock-skew
        check on."""
        self._cycle.fast[0] = not (self._status.flag('odom_stale')
                                   or (self._wait and not self.has_reference)
                                   or self._cfg.limits.max_clock_skew > 0)

    def _on_reference(self, data: bytes) -> None:
        """A valid new reference (raw CDR: decoded in one pass) replaces the current one."""
        try:
            points = decode_multidof_trajectory(data)
        except CdrFormatError as error:
            rejection: checks.Rejection | None = checks.Rejection(checks.DECODE, str(error))
        else:
            rejection = checks.check_trajectory(points, world_frame=self._cfg.world_frame,
                                                limits=self._cfg.limits)
        if rejection is None:
            try:
                start, knots = knots_from_points(points, self._slots)
            except ConfigError as error:
                rejection = checks.Rejection(checks.ARRAY_LENGTH, str(error))
        if rejection is not None:
            diag.reject(self, self._status, self._reference_topic, rejection)
            return
        self._status.count('reference')
        self._reference = reference_arrays(knots, UNANCHORED if start == 0 else start)
        self._on_receipt = start == 0
        self._cycle.has_reference[0] = True
        self._update_fast()
        self.get_logger().info(f'reference: {len(knots.times)} points over '
                               f'{knots.times[-1] - knots.times[0]:.3f} s')

    def _on_odom_cdr(self, data: bytes) -> None:
        """Serialized odometry: one compiled call does the usual case (read, checked, a new
        stamp in order: the control sample and the three messages); the rest is here."""
        status, ns, code, held, clipped = self._controller_cycle(
            data, self._format, self._reference, self._control_parts, self._messages,
            self._cycle)
        if status == cycle.DONE:
            self._prev_ns = ns
            self._last_odom_wall = time.monotonic()
            self._status.count('odom')
            self._publish(held, clipped)
        elif status == cycle.REPEAT:                # retransmission: same answer, no new step
            self._publish_setpoint()
            self._cmd_pub.publish(self._cmd_bytes)
        elif status == cycle.CHECK:
            self._check_and_control(ns)
        elif status == cycle.OUT_OF_ORDER:
            self._reject(ns, checks.check_stamp(ns, last_ns=int(self._cycle.last_ns[0]),
                                                max_skew=0.0, now_ns=None))
        else:
            self._refused(code, ns, data)

    def _refused(self, code: int, ns: int, data: bytes) -> None:
        """An odometry the compiled reader refused with ``code``: a retransmission of the last
        stamp is answered again, anything else rejected with the reason the code gives (and zero
        wrench, unless it could not be decoded at all)."""
        cfg = self._cfg
        decoded = compiled.fault(code)[0] != compiled.Fault.DECODE
        if decoded and ns == self._cycle.last_ns[0]:
            self._publish_setpoint()
            self._cmd_pub.publish(self._cmd_bytes)
            return
        rejection = checks.odometry_rejection(code, data, float(self._messages.scratch[0]),
                                              world_frame=cfg.world_frame,
                                              body_frame=cfg.body_frame, limits=cfg.limits)
        if decoded:
            self._reject(ns, rejection)
        else:
            diag.reject(self, self._status, self._odom_topic, rejection)

    def _reject(self, ns: int, rejection: checks.Rejection | None) -> None:
        """A refused odometry stamped ``ns``: counted, warned, answered with zero wrench."""
        if rejection is None:        # cannot happen: check_stamp refuses what is out of order
            rejection = checks.Rejection(checks.STAMP_ORDER, f'stamp {ns} out of order')
        diag.reject(self, self._status, self._odom_topic, rejection)
        self._zero_setpoint(ns)
        conv.write_wrench(self._zero_cmd, ns, self._slots, self._zero_slots)
        self._cmd_pub.publish(self._zero_cmd)

    def _log_reference_wait(self) -> None:
        """Odometry arrives but no reference yet (``wait_for_reference``): no command is sent.
        Normal while a graph starts (info); a warning once it has lasted REFERENCE_GRACE s."""
        now = time.monotonic()
        if self._reference_wait_since is None:
            self._reference_wait_since = now
            self.get_logger().info(f'odometry arriving; waiting for a reference on '
                                   f'{self.resolve_topic_name(self._reference_topic)}')
        elif now - self._reference_wait_since > REFERENCE_GRACE:
            self._log_slow.warn('reference', (
                f'no reference on {self.resolve_topic_name(self._reference_topic)} after '
                f'{now - self._reference_wait_since:.0f} s of odometry: no command is sent '
                '(wait_for_reference is set)'))

    def _check_and_control(self, ns: int) -> None:
        """An odometry read by the cycle that needs the node's checks (stale odometry before,
        no reference yet, the clock-skew check): checked, then the sample completed."""
        limits = self._cfg.limits
        if limits.max_clock_skew:
            rejection = checks.check_stamp(ns, last_ns=int(self._cycle.last_ns[0]),
                                           max_skew=limits.max_clock_skew,
                                           now_ns=self.get_clock().now().nanoseconds)
            if rejection is not None:
                self._reject(ns, rejection)
                return
        self._status.count('odom')
        self._last_odom_wall = time.monotonic()
        if self._status.flag('odom_stale'):
            self._status.set_flag('odom_stale', False)
            self.get_logger().info('odometry resumed')
            if ns < self._prev_ns and self._on_receipt:     # the plant restarted
                self._reference.anchor[0] = UNANCHORED
            self._update_fast()
        self._prev_ns = ns
        if self._wait and not self.has_reference:
            self._log_reference_wait()
            return
        held, clipped = self._respond(ns, self._reference, self._control_parts,
                                      self._messages, self._cycle)
        self._publish(held, clipped)

    def _publish(self, held: bool, clipped: bool) -> None:
        """The messages of the sample just completed: cmd_wrench first (the plant waits for
        it), then controller/error and controller/estimates."""
        if held:
            self._log_5s.warn('non-finite', 'non-finite state, reference or thrust: '
                              'publishing zero wrench')
        if clipped:
            self._status.count('tau_clipped')
        self._status.count('cmd_wrench')
        self._cmd_bytes, self._error_bytes, self._estimates_bytes = self._outputs.messages()
        if self._vehicle is not None:       # first: the vehicle plant waits for it
            self._allocated(int(self._cycle.last_ns[0]))
        self._cmd_pub.publish(self._cmd_bytes)
        if self._first_cmd_s is None:
            self._first_cmd_s = process.seconds_since_start()
            self.get_logger().info(f'first cmd_wrench published {self._first_cmd_s:.3f} s after '
                                   'process start')
        self._error_pub.publish(self._error_bytes)
        self._estimates_pub.publish(self._estimates_bytes)
        if self._path is not None:
            self._path.add(int(self._cycle.last_ns[0]), self._x)

    def _allocated(self, ns: int) -> None:
        """The vehicle's thrusters/setpoint of the sample just completed (stamped ``ns``
        [ns]): allocated in the compiled cycle, or here by the QP; published."""
        th = self._thrusters
        if self._qp is not None:
            f, _ = self._qp.allocate(self._loop.out.tau, self._failed)
            th.f_cmd[:] = f
            vcycle.write_setpoint(th, ns)
        elif th.saturated[0]:
            self._status.count('thrust_saturated')
        self._setpoint_bytes = bytes(self._setpoint_buf)
        self._publish_setpoint()

    def _publish_setpoint(self) -> None:
        """The last thrusters/setpoint again (the vehicle; a retransmitted odometry)."""
        if self._vehicle is not None:
            self._setpoint_pub.publish(self._setpoint_bytes)

    def _zero_setpoint(self, ns: int) -> None:
        """The vehicle: zero thrust on every thruster, stamped ``ns`` [ns], published."""
        if self._vehicle is None:
            return
        self._thrusters.f_cmd[:] = 0.0
        vcycle.write_setpoint(self._thrusters, ns)
        self._setpoint_bytes = bytes(self._setpoint_buf)
        self._publish_setpoint()

    def _publish_path(self) -> None:
        data = self._path.take() if self._path is not None else None
        if data is not None:
            self._path_pub.publish(data)

    def _watchdog(self) -> None:
        """Stale odometry -> zero wrench (every tick while stale), flagged and logged once."""
        timeout = self._cfg.odom_timeout
        if timeout <= 0 or self._last_odom_wall is None:
            return
        age = time.monotonic() - self._last_odom_wall
        if age <= timeout:
            return
        if self._status.set_flag('odom_stale', True, level=diag.ERROR,
                                 message=f'no valid odometry for more than {timeout:g} s'):
            self.get_logger().warn(f'no valid odometry for {age:.2f} s (odom_timeout '
                                   f'{timeout:g} s): commanding zero wrench')
            self._cycle.last_ns[0] = -1         # a restarted plant may restart its stamps
            self._update_fast()
            self.publish_status()
        now_ns = self.get_clock().now().nanoseconds
        self._zero_setpoint(now_ns)
        conv.write_wrench(self._zero_cmd, now_ns, self._slots, self._zero_slots)
        self._cmd_pub.publish(self._zero_cmd)
        self._status.count('zero_wrench_stale')

    def _status_values(self, status: diag.NodeStatus) -> None:
        status.values['law'] = ','.join(law.key for law in self._cfg.controller.laws)
        status.values['reference'] = (
            'holding pose' if not self.has_reference else 'pending'
            if self._reference.anchor[0] == UNANCHORED else 'active')


def main(args: Sequence[str] | None = None) -> int:
    return run_node('controller', lambda context: ControllerNode(context=context), args)


if __name__ == '__main__':
    process.end(main())

"""The controller node's cycle as one compiled call: odometry bytes in, three messages out.

No rclpy here (the node's pure part). For each serialized nav_msgs/Odometry the node calls
:func:`controller_cycle` once; in the usual case (well formed, within the limits, a new stamp
in order, a reference or the held pose) it

1. reads and checks the odometry (:func:`rov_control.codec.compiled.read_odometry`) into
   x, v (D,);
2. samples the reference at its stamp (:func:`rov_control.core.reference.sample_at`; no
   reference: the first pose is held, v_d = vd' = 0);
3. runs the control sample of every DOF (:func:`rov_control.core.loop.node_sample`, the
   function :class:`rov_control.core.loop.ControlLoop` steps and the offline kernels share);
4. writes cmd_wrench, controller/error and controller/estimates, stamped like the odometry,
   into their preallocated CDR buffers (:func:`rov_control.codec.compiled.
   write_controller_outputs`).

Anything else returns a :class:`Status` before any state changes, and the node handles it in
Python: a retransmission (the same stamp) is answered with the last command, a message the
reader refuses (its code says why) or one out of order is rejected, and a sample that needs the
node's state (after the odometry went stale, while waiting for a first reference, with the
clock-skew check on) is checked there and then completed by :func:`respond`, steps 2-4.
"""

from __future__ import annotations

import enum
from typing import NamedTuple

import numpy as np

from rov_control.codec import compiled
from rov_control.core.loop import Control, node_sample
from rov_control.core.reference import ReferenceArrays, sample_at
from rov_sim.arrays import BoolArray, FloatArray, IntArray
from rov_sim.jit import jit


class Status(enum.IntEnum):
    """What :func:`controller_cycle` did with a message."""

    DONE = 0          # the three messages are written
    REPEAT = 1        # the stamp of the last command: send it again
    REFUSED = 2       # the reader refused the message (its code says why)
    OUT_OF_ORDER = 3  # older than the last command
    CHECK = 4         # read (x, v and the stamp), to be checked by the node, then respond()


DONE, REPEAT, REFUSED = int(Status.DONE), int(Status.REPEAT), int(Status.REFUSED)
OUT_OF_ORDER, CHECK = int(Status.OUT_OF_ORDER), int(Status.CHECK)


class OdometryFormat(NamedTuple):
    """What an accepted odometry is (:func:`rov_control.codec.compiled.read_odometry`)."""

    world: np.ndarray      # uint8: header.frame_id
    body: np.ndarray       # uint8: child_frame_id
    bounds: FloatArray     # (3,) max |position| [m], max |velocity| [m/s | rad/s], the
    #                        quaternion's tolerance
    slots: IntArray        # (D,) the pose slot of each controlled DOF


class Messages(NamedTuple):
    """The output messages' CDR buffers and where the values go in them."""

    cmd: np.ndarray        # uint8: geometry_msgs/WrenchStamped
    wrench_at: int         # byte of the force
    error: np.ndarray      # uint8: sensor_msgs/JointState controller/error
    error_at: IntArray     # (3,) bytes of position (dx), velocity (dv), effort (tau)
    estimates: np.ndarray  # uint8: std_msgs/Float64MultiArray controller/estimates
    estimates_at: int      # byte of the data
    columns: IntArray      # (D,) the wrench component of each DOF
    scratch: FloatArray    # (1,)


class Cycle(NamedTuple):
    """The node's state between cycles."""

    x: FloatArray          # (D,) the last pose read [m | rad]
    v: FloatArray          # (D,) the last body velocity read [m/s | rad/s]
    last_ns: IntArray      # (1,) the stamp of the last command [ns]
    fast: BoolArray        # (1,) no check of the node's needed (else CHECK)
    hold: FloatArray       # (D, 3) the held first pose (no reference)
    held: BoolArray        # (1,) the hold is set
    has_reference: BoolArray   # (1,) the reference arrays are a reference (else: hold)


def new_cycle(n: int, last_ns: int) -> Cycle:
    return Cycle(np.zeros(n), np.zeros(n), np.full(1, last_ns, dtype=np.int64),
                 np.ones(1, dtype=np.bool_), np.zeros((n, 3)), np.zeros(1, dtype=np.bool_),
                 np.zeros(1, dtype=np.bool_))


@jit
def respond(ns: int, reference: ReferenceArrays, control: Control, messages: Messages,
            cycle: Cycle) -> tuple[bool, bool]:
    """Steps 2-4 for the odometry read into ``cycle`` stamped ``ns`` [ns]; returns (held: the
    law was not finite and a zero command was written, clipped)."""
    if cycle.has_reference[0]:
        ref = sample_at(reference, ns)
    else:
        if not cycle.held[0]:
            for j in range(cycle.x.shape[0]):
                cycle.hold[j, 0] = cycle.x[j]
            cycle.held[0] = True
        ref = cycle.hold
    held, clipped = node_sample(control.loop, control.state, control.frame, control.estimator,
                                cycle.x, cycle.v, ref, control.out)
    out = control.out
    compiled.write_controller_outputs(messages.cmd, messages.wrench_at, messages.error,
                                      messages.error_at, messages.estimates,
                                      messages.estimates_at, ns, messages.columns, out.tau,
                                      out.dx, out.dv, out.psi_hat, messages.scratch)
    cycle.last_ns[0] = ns
    return held, clipped


@jit
def controller_cycle(data: compiled.Bytes, odometry: OdometryFormat,
                     reference: ReferenceArrays, control: Control, messages: Messages,
                     cycle: Cycle) -> tuple[int, int, int, bool, bool]:
    """Steps 1-4 of the module docstring for one serialized odometry ``data``; returns
    (:class:`Status` code, stamp [ns], the reader's code, held, clipped). A refused message's
    value (the reader's ``scratch[0]``) is left in ``messages.scratch``."""
    b = odometry.bounds
    code, ns = compiled.read_odometry(data, odometry.world, odometry.body, b[0], b[1], b[2],
                                      odometry.slots, cycle.x, cycle.v, messages.scratch)
    if code != compiled.OK:
        return REFUSED, ns, code, False, False
    status = stamp_status(ns, cycle.last_ns[0], cycle.fast[0])
    if status != DONE:
        return status, ns, code, False, False
    held, clipped = respond(ns, reference, control, messages, cycle)
    return DONE, ns, code, held, clipped


@jit
def stamp_status(ns: int, last_ns: int, fast: bool) -> int:
    """What a read odometry stamped ``ns`` [ns] is to the cycle that answered ``last_ns``
    last: REPEAT (a retransmission), OUT_OF_ORDER, CHECK (``fast`` off: the node checks it
    first) or DONE (to be answered now)."""
    if ns == last_ns:
        return REPEAT
    if ns < last_ns:
        return OUT_OF_ORDER
    return DONE if fast else CHECK

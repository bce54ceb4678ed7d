"""The vehicle's path for RViz and Foxglove: poses taken from odometry, sent as nav_msgs/Path.

The controller feeds every accepted odometry pose to :meth:`VehiclePath.add`; a pose is kept
when ``spacing`` [ns] of stamp time has passed since the last kept one, and the newest
``capacity`` are kept. :meth:`VehiclePath.take` gives the Path as CDR when it changed (a 1 Hz
wall-clock timer publishes it), so the cost on the control loop is one comparison per sample
and one row write per kept pose.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from rov_control.codec.path import encode_path
from rov_control.core.frames import yaw_to_quaternion

WORLD_AXES = {'surge': 0, 'sway': 1, 'heave': 2}     # pose components of the world position


class VehiclePath:
    """A ring of the newest ``capacity`` poses, one per ``spacing_ns`` of stamp time."""

    def __init__(self, dof_names: Sequence[str], frame_id: str, spacing_ns: int,
                 capacity: int) -> None:
        self.frame_id = frame_id
        self.spacing_ns = spacing_ns
        self._columns = [(j, WORLD_AXES[name]) for j, name in enumerate(dof_names)
                         if name in WORLD_AXES]
        self._yaw = list(dof_names).index('yaw') if 'yaw' in dof_names else -1
        self._stamps = np.zeros(capacity, dtype=np.int64)
        self._xyz = np.zeros((capacity, 3))
        self._heading = np.zeros(capacity)
        self._count = 0                       # poses kept so far (the ring holds the newest)
        self._last_ns: int | None = None
        self._changed = False

    def add(self, stamp_ns: int, x: np.ndarray) -> None:
        """The pose x (per DOF, world frame) at ``stamp_ns`` [ns], if one is due."""
        if self._last_ns is not None and 0 <= stamp_ns - self._last_ns < self.spacing_ns:
            return
        if self._last_ns is not None and stamp_ns < self._last_ns:   # time restarted
            self._count = 0
        slot = self._count % len(self._stamps)
        self._stamps[slot] = stamp_ns
        for j, axis in self._columns:
            self._xyz[slot, axis] = x[j]
        self._heading[slot] = x[self._yaw] if self._yaw >= 0 else 0.0
        self._count += 1
        self._last_ns = stamp_ns
        self._changed = True

    def take(self) -> bytes | None:
        """The Path as CDR, oldest pose first, if poses were kept since the last call."""
        if not self._changed:
            return None
        self._changed = False
        n = min(self._count, len(self._stamps))
        order = (np.arange(n) + (self._count - n)) % len(self._stamps)
        return encode_path(self.frame_id, int(self._stamps[order[-1]]), self._stamps[order],
                           self._xyz[order], yaw_to_quaternion(self._heading[order]))

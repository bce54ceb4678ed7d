"""How many control steps a closed bag of a lockstep run holds, per topic.

A lockstep run of ``n`` steps publishes step ``k`` (stamp ``k T``) once on ``/clock``,
``controller/error`` and ``controller/estimates``, and at least once on ``odom`` and
``cmd_wrench`` (the plant retransmits odometry while it waits, and the controller answers a
repeat with the same command). So a step is in the bag when its stamp is: this module counts
the distinct header stamps of stamped messages (every message of this package's topics but
``controller/estimates`` starts with a ``std_msgs/Header`` or is a ``builtin_interfaces/Time``)
and plain messages otherwise. Used by ``rov run --record`` to say exactly what a bag misses.
"""

from __future__ import annotations

import os
import struct
from typing import Iterable, Mapping

from rov_control.bag.reader import BagReader

# Types whose CDR body starts with a stamp (sec int32, nanosec uint32) after the 4-byte
# encapsulation header.
STAMPED = frozenset({
    'nav_msgs/msg/Odometry', 'geometry_msgs/msg/WrenchStamped', 'sensor_msgs/msg/JointState',
    'rosgraph_msgs/msg/Clock', 'diagnostic_msgs/msg/DiagnosticArray',
    'trajectory_msgs/msg/MultiDOFJointTrajectory'})
_STAMP = struct.Struct('<iI')


def steps_per_topic(path: str | os.PathLike[str], topics: Iterable[str]) -> dict[str, int]:
    """Distinct stamps (stamped types) or messages (others) per topic; 0 for an absent topic."""
    wanted = list(topics)
    with BagReader(path) as reader:
        present = [t for t in wanted if t in reader.topics]
        stamps: dict[str, set[tuple[int, int]]] = {t: set() for t in present
                                                   if reader.topics[t].msgtype in STAMPED}
        counts = {t: reader.topics[t].count for t in present}
        if stamps:
            for topic, _, data in reader.messages(stamps):
                if len(data) >= 12:
                    stamps[topic].add(_STAMP.unpack_from(data, 4))
    return {t: len(stamps[t]) if t in stamps else counts.get(t, 0) for t in wanted}


def missing_steps(counts: Mapping[str, int], expected: Mapping[str, int]) -> dict[str, int]:
    """Topic -> steps missing (only the topics short of ``expected``)."""
    return {t: n - counts.get(t, 0) for t, n in expected.items() if counts.get(t, 0) < n}


__all__ = ['STAMPED', 'missing_steps', 'steps_per_topic']

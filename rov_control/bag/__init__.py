"""rosbag2 bags (metadata.yaml + one MCAP file, ros2msg schemas, CDR) without ROS.

Pure Python, numpy and the ``mcap`` library (no ``rclpy``): the offline simulator encodes
whole topics with the vectorised :mod:`rov_control.codec.columns` encoders and writes them with
:meth:`BagWriter.write_block`; the recorder node writes already-serialized messages with
:meth:`BagWriter.write`; :class:`BagReader` reads any ros2 MCAP bag back, whole topics as
numpy arrays; :func:`recover_bag` repairs a bag whose writer was killed; :mod:`.names`
resolves the topic names a command asks for (relative or absolute) against a bag's, as ROS
does.
"""

from __future__ import annotations

from rov_control.bag.errors import (BagError, BagExistsError, BagFormatError, BagNotFoundError,
                                    BagTopicError, BagWriteError)
from rov_control.bag.metadata import qos_profile_yaml
from rov_control.bag.names import qualify, resolve_topics, ResolvedTopics
from rov_control.bag.reader import BagReader, read_bag, TopicArrays, TopicInfo
from rov_control.bag.recover import recover_bag, RecoveryReport
from rov_control.bag.writer import BagWriter
from rov_control.codec.columns import (
    ClockArrays,
    decode_clock,
    decode_float64_multiarray,
    decode_joint_state,
    decode_odometry,
    decode_wrench,
    DECODERS,
    encode_clock,
    encode_float64_multiarray,
    encode_joint_state,
    encode_odometry,
    encode_wrench,
    JointStateArrays,
    MultiArrayArrays,
    OdometryArrays,
    WrenchArrays,
)
from rov_control.codec.msgdefs import msgdef, register_msg, type_hash
from rov_control.codec.trajectory import (decode_multidof_trajectory,
                                          encode_multidof_trajectory, TrajectoryPoints)

__all__ = [
    'BagError',
    'BagExistsError',
    'BagFormatError',
    'BagNotFoundError',
    'BagTopicError',
    'BagReader',
    'BagWriteError',
    'BagWriter',
    'ClockArrays',
    'DECODERS',
    'JointStateArrays',
    'MultiArrayArrays',
    'OdometryArrays',
    'RecoveryReport',
    'ResolvedTopics',
    'TopicArrays',
    'TopicInfo',
    'TrajectoryPoints',
    'WrenchArrays',
    'decode_clock',
    'decode_float64_multiarray',
    'decode_joint_state',
    'decode_multidof_trajectory',
    'decode_odometry',
    'decode_wrench',
    'encode_clock',
    'encode_float64_multiarray',
    'encode_joint_state',
    'encode_multidof_trajectory',
    'encode_odometry',
    'encode_wrench',
    'msgdef',
    'qos_profile_yaml',
    'qualify',
    'read_bag',
    'recover_bag',
    'register_msg',
    'resolve_topics',
    'type_hash',
]

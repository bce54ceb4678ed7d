"""nav_msgs/msg/Path in CDR, built from arrays: the vehicle's and the reference's paths.

A Path is a Header and a sequence of geometry_msgs/PoseStamped (Header, Pose). With one frame
id every PoseStamped has the same size, and, since each ends on the 8-byte boundary of its
doubles, every element after the first starts 8-aligned and has one fixed layout: those are one
numpy structured array. The first element may start 4 mod 8 (after the sequence count), so it
is packed on its own. Layout rules as in :mod:`rov_control.codec.layout`.
"""

from __future__ import annotations

import struct

import numpy as np

from rov_control.codec.layout import aligned, encode_str, ENCAPSULATION, NS_PER_S

PATH_TYPE = 'nav_msgs/msg/Path'


def _time(ns: int) -> bytes:
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return struct.pack('<iI', sec, nanosec)


def encode_path(frame_id: str, stamp_ns: int, stamps_ns: np.ndarray, positions: np.ndarray,
                quaternions: np.ndarray) -> bytes:
    """The CDR of a Path in ``frame_id`` stamped ``stamp_ns`` [ns]: pose k at ``stamps_ns[k]``
    [ns], ``positions[k]`` (x, y, z) [m] and ``quaternions[k]`` (x, y, z, w)."""
    name = encode_str(frame_id, 'frame_id') + b'\x00'
    n = len(stamps_ns)
    out = bytearray(ENCAPSULATION)
    out += _time(stamp_ns) + struct.pack('<I', len(name)) + name
    out += bytes(aligned(len(out), 4) - len(out)) + struct.pack('<I', n)
    if n == 0:
        return bytes(out)
    poses = np.concatenate([np.asarray(positions, dtype='<f8').reshape(n, 3),
                            np.asarray(quaternions, dtype='<f8').reshape(n, 4)], axis=1)
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    head = 8 + 4 + len(name)                       # stamp, frame_id length and bytes
    out += _time(stamps[0]) + struct.pack('<I', len(name)) + name
    out += bytes(aligned(len(out), 8) - len(out)) + poses[0].tobytes()
    if n > 1:
        at = -(-head // 8) * 8                     # the doubles, 8-aligned in the element
        width = at + 56
        rows = np.zeros(n - 1, dtype=np.dtype({
            'names': ['sec', 'nanosec', 'length', 'name', 'pose'],
            'formats': ['<i4', '<u4', '<u4', f'S{len(name)}', ('<f8', (7,))],
            'offsets': [0, 4, 8, 12, at], 'itemsize': width}))
        sec, nanosec = np.divmod(stamps[1:], NS_PER_S)
        rows['sec'], rows['nanosec'] = sec, nanosec
        rows['length'] = len(name)
        rows['name'] = name
        rows['pose'] = poses[1:]
        out += rows.tobytes()
    return bytes(out)

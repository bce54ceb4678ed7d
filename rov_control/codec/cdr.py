"""Vectorised CDR (XCDR1, little endian) encoding and decoding of the project's message types.

A ROS 2 message on the wire and in a bag is a 4-byte encapsulation header ``00 01 00 00``
(CDR_LE) followed by the fields in declaration order. Primitives are aligned to their size
relative to the end of that header; a string is a ``uint32`` length that counts the trailing NUL,
the bytes and the NUL; a sequence is a ``uint32`` count and the elements (an empty sequence adds
no alignment padding). For given frame ids and names every message of a type has one fixed
layout, so N messages are one numpy structured array of N rows with explicit field offsets:
encoding fills its columns, decoding views received bytes through it (``np.frombuffer`` style,
no per-message Python). Payloads of different layouts (frame id changed mid-bag) are grouped by
length and structure, decoded group by group and put back in order.

Field mapping (DOF order surge, sway, heave, yaw; SI units; stamps in integer nanoseconds):

- ``nav_msgs/msg/Odometry``: pose.pose.position (m), pose.pose.orientation (x, y, z, w),
  twist.twist.linear (m/s), twist.twist.angular (rad/s); covariances zero on encoding.
- ``geometry_msgs/msg/WrenchStamped``: wrench.force (N), wrench.torque (N m).
- ``sensor_msgs/msg/JointState``: name, position, velocity, effort.
- ``std_msgs/msg/Float64MultiArray``: data (N, R, C) with layout dims [(label0, R, R*C),
  (label1, C, C)], data_offset 0, data row-major.
- ``rosgraph_msgs/msg/Clock``: clock.
- ``trajectory_msgs/msg/MultiDOFJointTrajectory``: one message at a time (sequential codec).
"""

from __future__ import annotations

import functools
import struct
from typing import NamedTuple, TYPE_CHECKING

import numpy as np

from rov_control.codec.errors import BagFormatError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import ArrayLike, NDArray

ENCAPSULATION = b'\x00\x01\x00\x00'
"""XCDR1 little-endian encapsulation header (CDR_LE, options 0)."""

_HEADER = 4
_NS = 1_000_000_000
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1

# A spec is a tuple of elements (kind, name[, fixed shape]) in declaration order:
#   ('time', n)       builtin_interfaces Time/Duration: int32 sec, uint32 nanosec
#   ('string', n)     uint32 length (incl. NUL), bytes, NUL
#   ('f8', n, shape)  fixed float64 array
#   ('u4', n)         uint32
#   ('strseq', n)     sequence<string>
#   ('f8seq', n)      sequence<float64>
#   ('dimseq', n)     sequence<MultiArrayDimension{string label, uint32 size, uint32 stride}>
# The variable part of a layout (its "sizes") is, per element: string -> the raw length field;
# strseq -> tuple of raw length fields; f8seq -> count; dimseq -> tuple of raw label lengths.

_ODOMETRY = (
    ('time', 'stamp'),
    ('string', 'frame_id'),
    ('string', 'child_frame_id'),
    ('f8', 'position', (3,)),
    ('f8', 'orientation', (4,)),
    ('f8', 'pose_covariance', (36,)),
    ('f8', 'linear', (3,)),
    ('f8', 'angular', (3,)),
    ('f8', 'twist_covariance', (36,)),
)
_WRENCH = (
    ('time', 'stamp'),
    ('string', 'frame_id'),
    ('f8', 'force', (3,)),
    ('f8', 'torque', (3,)),
)
_JOINT_STATE = (
    ('time', 'stamp'),
    ('string', 'frame_id'),
    ('strseq', 'name'),
    ('f8seq', 'position'),
    ('f8seq', 'velocity'),
    ('f8seq', 'effort'),
)
_MULTIARRAY = (
    ('dimseq', 'dim'),
    ('u4', 'data_offset'),
    ('f8seq', 'data'),
)
_CLOCK = (('time', 'stamp'),)


class OdometryArrays(NamedTuple):
    """Decoded ``nav_msgs/msg/Odometry`` messages, N rows."""

    stamp_ns: NDArray[np.int64]
    frame_id: NDArray[np.str_]
    child_frame_id: NDArray[np.str_]
    position: NDArray[np.float64]
    orientation_xyzw: NDArray[np.float64]
    linear: NDArray[np.float64]
    angular: NDArray[np.float64]
    pose_covariance: NDArray[np.float64]
    twist_covariance: NDArray[np.float64]


class WrenchArrays(NamedTuple):
    """Decoded ``geometry_msgs/msg/WrenchStamped`` messages, N rows."""

    stamp_ns: NDArray[np.int64]
    frame_id: NDArray[np.str_]
    force: NDArray[np.float64]
    torque: NDArray[np.float64]


class JointStateArrays(NamedTuple):
    """Decoded ``sensor_msgs/msg/JointState`` messages: N rows of D joints.

    An empty position/velocity/effort sequence in a message reads as a row of NaN.
    """

    stamp_ns: NDArray[np.int64]
    frame_id: NDArray[np.str_]
    name: NDArray[np.str_]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    effort: NDArray[np.float64]


class MultiArrayArrays(NamedTuple):
    """Decoded ``std_msgs/msg/Float64MultiArray`` messages.

    ``data`` is (N, *sizes) when every message has the same dimension labels and sizes, data
    offset 0 and exactly prod(sizes) elements; otherwise it is (N, count) and ``labels`` and
    ``sizes`` are empty.
    """

    data: NDArray[np.float64]
    labels: tuple[str, ...]
    sizes: tuple[int, ...]


class ClockArrays(NamedTuple):
    """Decoded ``rosgraph_msgs/msg/Clock`` messages."""

    stamp_ns: NDArray[np.int64]


class TrajectoryPoints(NamedTuple):
    """One ``trajectory_msgs/msg/MultiDOFJointTrajectory`` with one joint, P points.

    Positions in m, orientations as quaternions (x, y, z, w), velocities in m/s and rad/s,
    accelerations in m/s^2 and rad/s^2, ``time_from_start_ns`` in ns.
    """

    stamp_ns: int
    frame_id: str
    joint_names: tuple[str, ...]
    translation: NDArray[np.float64]
    rotation_xyzw: NDArray[np.float64]
    linear_velocity: NDArray[np.float64]
    angular_velocity: NDArray[np.float64]
    linear_acceleration: NDArray[np.float64]
    angular_acceleration: NDArray[np.float64]
    time_from_start_ns: NDArray[np.int64]
    counts: NDArray[np.int64] | None = None  # (P, 3) transforms, velocities, accelerations


class CdrBatch(NamedTuple):
    """N serialized messages inside one buffer: message i is ``buf[offsets[i]:][:lengths[i]]``."""

    buf: NDArray[np.uint8]
    offsets: NDArray[np.int64]
    lengths: NDArray[np.int64]


class CdrSegments(NamedTuple):
    """Messages spread over several buffers (e.g. one per MCAP chunk), in order part by part.

    Decoding views each buffer in place (evenly spaced messages need no copy).
    """

    parts: tuple[CdrBatch, ...]


if TYPE_CHECKING:
    from typing import TypeAlias

    Payloads: TypeAlias = 'Sequence[bytes] | np.ndarray | CdrBatch | CdrSegments'


# --------------------------------------------------------------------------------------------
# Layouts


class _Layout(NamedTuple):
    names: tuple[str, ...]
    formats: tuple[object, ...]
    offsets: tuple[int, ...]
    size: int
    structural: tuple[tuple[str, int], ...]

    def dtype(self, itemsize: int | None = None) -> np.dtype:
        return _dtype(self, self.size if itemsize is None else itemsize)


@functools.lru_cache(maxsize=4096)
def _dtype(layout: _Layout, itemsize: int) -> np.dtype:
    return np.dtype({
        'names': list(layout.names),
        'formats': list(layout.formats),
        'offsets': list(layout.offsets),
        'itemsize': itemsize,
    })


def _align(pos: int, size: int) -> int:
    """Next position aligned to ``size`` relative to the end of the encapsulation header."""
    return pos + (-(pos - _HEADER)) % size


@functools.lru_cache(maxsize=4096)
def _layout(spec: tuple[tuple[object, ...], ...], sizes: tuple[object, ...]) -> _Layout:
    """Compute the field offsets of ``spec`` for the given variable ``sizes`` (one per element)."""
    names: list[str] = ['#encap']
    formats: list[object] = [('u1', (4,))]
    offsets: list[int] = [0]
    structural: list[tuple[str, int]] = []
    pos = _HEADER

    def add(name: str, fmt: object, align: int, nbytes: int) -> None:
        nonlocal pos
        pos = _align(pos, align)
        names.append(name)
        formats.append(fmt)
        offsets.append(pos)
        pos += nbytes

    def add_string(name: str, raw: int) -> None:
        nonlocal pos
        add(f'{name}#len', '<u4', 4, 4)
        structural.append((f'{name}#len', raw))
        if raw > 1:
            names.append(name)
            formats.append(f'S{raw - 1}')
            offsets.append(pos)
        pos += raw

    for element, size in zip(spec, sizes):
        kind, name = element[0], str(element[1])
        if kind == 'time':
            add(f'{name}_sec', '<i4', 4, 4)
            add(f'{name}_nanosec', '<u4', 4, 4)
        elif kind == 'string':
            add_string(name, int(size))  # type: ignore[call-overload]
        elif kind == 'f8':
            shape = element[2]
            count = int(np.prod(shape))  # type: ignore[arg-type]
            add(name, ('<f8', shape), 8, 8 * count)
        elif kind == 'u4':
            add(name, '<u4', 4, 4)
        elif kind == 'strseq':
            raws = tuple(size)  # type: ignore[arg-type]
            add(f'{name}#cnt', '<u4', 4, 4)
            structural.append((f'{name}#cnt', len(raws)))
            for i, raw in enumerate(raws):
                add_string(f'{name}#{i}', raw)
        elif kind == 'f8seq':
            count = int(size)  # type: ignore[call-overload]
            add(f'{name}#cnt', '<u4', 4, 4)
            structural.append((f'{name}#cnt', count))
            if count:
                add(name, ('<f8', (count,)), 8, 8 * count)
        elif kind == 'dimseq':
            raws = tuple(size)  # type: ignore[arg-type]
            add(f'{name}#cnt', '<u4', 4, 4)
            structural.append((f'{name}#cnt', len(raws)))
            for i, raw in enumerate(raws):
                add_string(f'{name}#label{i}', raw)
                add(f'{name}#size{i}', '<u4', 4, 4)
                add(f'{name}#stride{i}', '<u4', 4, 4)
        else:  # pragma: no cover - specs are module constants
            raise AssertionError(kind)
    return _Layout(tuple(names), tuple(formats), tuple(offsets), pos, tuple(structural))


def _parse_sizes(spec: tuple[tuple[object, ...], ...], row: bytes) -> tuple[object, ...]:
    """Read the variable sizes of ``spec`` from one serialized message (bounds checked)."""
    end = len(row)
    pos = _HEADER

    def u4() -> int:
        nonlocal pos
        pos = _align(pos, 4)
        if pos + 4 > end:
            raise BagFormatError(f'CDR payload too short ({end} bytes) at offset {pos}')
        (value,) = struct.unpack_from('<I', row, pos)
        pos += 4
        return int(value)

    def skip(nbytes: int, align: int = 1) -> None:
        nonlocal pos
        pos = _align(pos, align) + nbytes
        if pos > end:
            raise BagFormatError(f'CDR payload too short ({end} bytes), needs {pos}')

    sizes: list[object] = []
    for element in spec:
        kind = element[0]
        if kind == 'time':
            skip(8, 4)
            sizes.append(None)
        elif kind == 'string':
            raw = u4()
            skip(raw)
            sizes.append(raw)
        elif kind == 'f8':
            skip(8 * int(np.prod(element[2])), 8)  # type: ignore[arg-type]
            sizes.append(None)
        elif kind == 'u4':
            u4()
            sizes.append(None)
        elif kind == 'strseq':
            count = u4()
            if count > end:
                raise BagFormatError(f'CDR sequence count {count} exceeds payload size {end}')
            raws = []
            for _ in range(count):
                raw = u4()
                skip(raw)
                raws.append(raw)
            sizes.append(tuple(raws))
        elif kind == 'f8seq':
            count = u4()
            if count:
                skip(8 * count, 8)
            sizes.append(count)
        elif kind == 'dimseq':
            count = u4()
            if count > end:
                raise BagFormatError(f'CDR sequence count {count} exceeds payload size {end}')
            raws = []
            for _ in range(count):
                raw = u4()
                skip(raw)
                skip(8, 4)
                raws.append(raw)
            sizes.append(tuple(raws))
    return tuple(sizes)


# --------------------------------------------------------------------------------------------
# Encoding helpers


def _rows(n: int, layout: _Layout) -> np.ndarray:
    """N zeroed rows of ``layout`` with the encapsulation header and structural fields set."""
    template = np.zeros(1, dtype=layout.dtype())
    template['#encap'] = np.frombuffer(ENCAPSULATION, dtype=np.uint8)
    for name, value in layout.structural:
        template[name] = value
    raw = np.empty((n, layout.size), dtype=np.uint8)
    raw[...] = template.view(np.uint8)
    return raw.reshape(-1).view(layout.dtype())


def _as_uint8(arr: np.ndarray, layout: _Layout) -> NDArray[np.uint8]:
    return arr.view(np.uint8).reshape(arr.shape[0], layout.size)


def _stamps(stamp_ns: ArrayLike) -> tuple[NDArray[np.int64], int]:
    stamps = np.asarray(stamp_ns, dtype=np.int64).reshape(-1)
    return stamps, stamps.shape[0]


def _set_time(arr: np.ndarray, name: str, stamp_ns: NDArray[np.int64]) -> None:
    sec, nanosec = np.divmod(stamp_ns, _NS)
    if sec.size and (sec.min() < _INT32_MIN or sec.max() > _INT32_MAX):
        raise ValueError(f'{name}: time outside the int32 seconds range of builtin Time')
    arr[f'{name}_sec'] = sec
    arr[f'{name}_nanosec'] = nanosec


def _encode_str(text: str, what: str) -> bytes:
    data = text.encode('utf-8')
    if b'\x00' in data:
        raise ValueError(f'{what} contains a NUL character: {text!r}')
    return data


def _column(values: ArrayLike, n: int, width: int, what: str) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    try:
        return np.broadcast_to(arr, (n, width))
    except ValueError:
        raise ValueError(f'{what}: expected shape ({n}, {width}), got {arr.shape}') from None


def encode_odometry(
    stamp_ns: ArrayLike,
    frame_id: str,
    child_frame_id: str,
    position: ArrayLike,
    orientation_xyzw: ArrayLike,
    linear: ArrayLike,
    angular: ArrayLike,
) -> NDArray[np.uint8]:
    """Encode N ``nav_msgs/msg/Odometry`` messages (covariances zero).

    Args:
        stamp_ns: (N,) header stamps, ns.
        frame_id: header frame (world frame).
        child_frame_id: body frame.
        position: (N, 3) pose.pose.position, m.
        orientation_xyzw: (N, 4) pose.pose.orientation quaternion.
        linear: (N, 3) twist.twist.linear, m/s.
        angular: (N, 3) twist.twist.angular, rad/s.

    Returns:
        (N, L) uint8 array, row i the CDR payload (with encapsulation header) of message i.

    """
    stamps, n = _stamps(stamp_ns)
    fid = _encode_str(frame_id, 'frame_id')
    cid = _encode_str(child_frame_id, 'child_frame_id')
    layout = _layout(_ODOMETRY, (None, len(fid) + 1, len(cid) + 1) + (None,) * 6)
    arr = _rows(n, layout)
    _set_time(arr, 'stamp', stamps)
    if fid:
        arr['frame_id'] = fid
    if cid:
        arr['child_frame_id'] = cid
    arr['position'] = _column(position, n, 3, 'position')
    arr['orientation'] = _column(orientation_xyzw, n, 4, 'orientation_xyzw')
    arr['linear'] = _column(linear, n, 3, 'linear')
    arr['angular'] = _column(angular, n, 3, 'angular')
    return _as_uint8(arr, layout)


def encode_wrench(
    stamp_ns: ArrayLike, frame_id: str, force: ArrayLike, torque: ArrayLike
) -> NDArray[np.uint8]:
    """Encode N ``geometry_msgs/msg/WrenchStamped`` messages.

    Args:
        stamp_ns: (N,) header stamps, ns.
        frame_id: header frame (body frame).
        force: (N, 3) wrench.force, N.
        torque: (N, 3) wrench.torque, N m.

    Returns:
        (N, L) uint8 array of CDR payloads.

    """
    stamps, n = _stamps(stamp_ns)
    fid = _encode_str(frame_id, 'frame_id')
    layout = _layout(_WRENCH, (None, len(fid) + 1, None, None))
    arr = _rows(n, layout)
    _set_time(arr, 'stamp', stamps)
    if fid:
        arr['frame_id'] = fid
    arr['force'] = _column(force, n, 3, 'force')
    arr['torque'] = _column(torque, n, 3, 'torque')
    return _as_uint8(arr, layout)


def encode_joint_state(
    stamp_ns: ArrayLike,
    frame_id: str,
    names: Sequence[str],
    position: ArrayLike,
    velocity: ArrayLike,
    effort: ArrayLike,
) -> NDArray[np.uint8]:
    """Encode N ``sensor_msgs/msg/JointState`` messages with D joints each.

    Args:
        stamp_ns: (N,) header stamps, ns.
        frame_id: header frame.
        names: D joint (DOF) names.
        position: (N, D) positions (here tracking errors Δx, m or rad).
        velocity: (N, D) velocities (Δv, m/s or rad/s).
        effort: (N, D) efforts (τ, N or N m).

    Returns:
        (N, L) uint8 array of CDR payloads.

    """
    stamps, n = _stamps(stamp_ns)
    fid = _encode_str(frame_id, 'frame_id')
    encoded = [_encode_str(x, 'joint name') for x in names]
    d = len(encoded)
    sizes = (None, len(fid) + 1, tuple(len(x) + 1 for x in encoded), d, d, d)
    layout = _layout(_JOINT_STATE, sizes)
    arr = _rows(n, layout)
    _set_time(arr, 'stamp', stamps)
    if fid:
        arr['frame_id'] = fid
    for i, name in enumerate(encoded):
        if name:
            arr[f'name#{i}'] = name
    if d:
        arr['position'] = _column(position, n, d, 'position')
        arr['velocity'] = _column(velocity, n, d, 'velocity')
        arr['effort'] = _column(effort, n, d, 'effort')
    return _as_uint8(arr, layout)


def encode_float64_multiarray(
    data: ArrayLike, labels: tuple[str, str] = ('dof', 'param')
) -> NDArray[np.uint8]:
    """Encode N ``std_msgs/msg/Float64MultiArray`` messages of one (R, C) matrix each.

    Args:
        data: (N, R, C) values (e.g. the adaptive estimates per DOF and parameter, SI units).
        labels: the two dimension labels.

    Returns:
        (N, L) uint8 array of CDR payloads; layout dims [(labels[0], R, R*C), (labels[1], C,
        C)], data_offset 0, data row-major.

    """
    values = np.asarray(data, dtype=np.float64)
    if values.ndim != 3:
        raise ValueError(f'data: expected shape (N, R, C), got {values.shape}')
    n, rows, cols = values.shape
    encoded = [_encode_str(x, 'dimension label') for x in labels]
    if len(encoded) != 2:
        raise ValueError(f'labels: expected two labels, got {labels!r}')
    layout = _layout(_MULTIARRAY, (tuple(len(x) + 1 for x in encoded), None, rows * cols))
    arr = _rows(n, layout)
    for i, (label, size, stride) in enumerate(
        zip(encoded, (rows, cols), (rows * cols, cols))
    ):
        if label:
            arr[f'dim#label{i}'] = label
        arr[f'dim#size{i}'] = size
        arr[f'dim#stride{i}'] = stride
    if rows * cols:
        arr['data'] = values.reshape(n, rows * cols)
    return _as_uint8(arr, layout)


def encode_clock(stamp_ns: ArrayLike) -> NDArray[np.uint8]:
    """Encode N ``rosgraph_msgs/msg/Clock`` messages from (N,) times in ns."""
    stamps, n = _stamps(stamp_ns)
    layout = _layout(_CLOCK, (None,))
    arr = _rows(n, layout)
    _set_time(arr, 'stamp', stamps)
    return _as_uint8(arr, layout)


# --------------------------------------------------------------------------------------------
# Decoding


def as_batch(
    payloads: Sequence[bytes | bytearray | memoryview] | np.ndarray | CdrBatch,
) -> CdrBatch:
    """Gather serialized messages into one :class:`CdrBatch` (one join, no per-message decode).

    Accepts a sequence of byte strings, a 2-D uint8 array (one message per row) or a batch.
    """
    if isinstance(payloads, CdrBatch):
        return payloads
    if isinstance(payloads, np.ndarray):
        if payloads.ndim != 2 or payloads.dtype != np.uint8:
            raise BagFormatError(f'expected an (N, L) uint8 array, got {payloads.dtype} '
                                 f'{payloads.shape}')
        n, width = payloads.shape
        return CdrBatch(
            np.ascontiguousarray(payloads).reshape(-1),
            np.arange(n, dtype=np.int64) * width,
            np.full(n, width, dtype=np.int64),
        )
    lengths = np.fromiter((len(x) for x in payloads), dtype=np.int64, count=len(payloads))
    offsets = np.zeros(len(payloads), dtype=np.int64)
    if len(payloads) > 1:
        np.cumsum(lengths[:-1], out=offsets[1:])
    buf = np.frombuffer(b''.join(payloads), dtype=np.uint8)
    return CdrBatch(buf, offsets, lengths)


def gather_rows(buf: NDArray[np.uint8], offsets: NDArray[np.int64], width: int) -> np.ndarray:
    """(n, width) copy of the ``width`` bytes at each of ``offsets`` in ``buf`` (a view when
    they are evenly spaced by ``width``)."""
    n = offsets.shape[0]
    if width == 0 or n == 0:
        return np.zeros((n, width), dtype=np.uint8)
    start = int(offsets[0])
    if np.array_equal(offsets, start + np.arange(n, dtype=np.int64) * width):
        return buf[start:start + n * width].reshape(n, width)
    return np.lib.stride_tricks.sliding_window_view(buf, width)[offsets]


def _as_parts(payloads: object) -> tuple[CdrBatch, ...]:
    if isinstance(payloads, CdrSegments):
        return payloads.parts
    return (as_batch(payloads),)  # type: ignore[arg-type]


def _count(parts: tuple[CdrBatch, ...]) -> int:
    return sum(int(p.offsets.shape[0]) for p in parts)


def _rows_view(
    buf: NDArray[np.uint8], offsets: NDArray[np.int64], width: int, dtype: np.dtype
) -> np.ndarray:
    """Structured view (or copy, if unevenly spaced) of the messages at ``offsets``."""
    n = offsets.shape[0]
    if n > 1:
        steps = np.diff(offsets)
        stride = int(steps[0])
        if stride >= width and np.all(steps == stride):
            return np.ndarray(shape=(n,), dtype=dtype, buffer=buf, offset=int(offsets[0]),
                              strides=(stride,))
    elif n == 1:
        return np.ndarray(shape=(1,), dtype=dtype, buffer=buf, offset=int(offsets[0]))
    rows = np.ascontiguousarray(gather_rows(buf, offsets, width))
    return rows.view(dtype)[:, 0]


def _decode_groups(
    spec: tuple[tuple[object, ...], ...], parts: tuple[CdrBatch, ...]
) -> list[tuple[NDArray[np.int64], _Layout, np.ndarray]]:
    """Split messages into groups of one layout; return (indices, layout, structured rows)."""
    groups: list[tuple[NDArray[np.int64], _Layout, np.ndarray]] = []
    base = 0
    for batch in parts:
        n = batch.offsets.shape[0]
        if batch.lengths.shape[0] != n:
            raise BagFormatError('offsets and lengths differ in count')
        if n and (batch.offsets.min() < 0
                  or (batch.offsets + batch.lengths).max() > batch.buf.size):
            raise BagFormatError('message offsets/lengths outside the buffer')
        for width in np.unique(batch.lengths):
            width = int(width)
            idx = np.nonzero(batch.lengths == width)[0]
            if width < _HEADER:
                raise BagFormatError(f'CDR payload of {width} bytes is shorter than its header')
            offsets = batch.offsets[idx]
            head = _rows_view(batch.buf, offsets, width, _head_dtype(width))['h']
            bad = (head[:, 0] != 0) | (head[:, 1] != 1)
            if np.any(bad):
                first = int(np.nonzero(bad)[0][0])
                text = head[first].tobytes().hex(' ')
                raise BagFormatError(f'not little-endian XCDR1 (encapsulation {text}) in '
                                     f'message {base + int(idx[first])}')
            while idx.shape[0]:
                start = int(offsets[0])
                layout = _layout(spec, _parse_sizes(spec, batch.buf[start:start + width]
                                                    .tobytes()))
                arr = _rows_view(batch.buf, offsets, width, layout.dtype(width))
                match = np.ones(idx.shape[0], dtype=bool)
                for name, value in layout.structural:
                    match &= arr[name] == value
                if np.all(match):
                    groups.append((base + idx, layout, arr))
                    break
                groups.append((base + idx[match], layout, arr[match]))
                idx, offsets = idx[~match], offsets[~match]
        base += n
    return groups


@functools.lru_cache(maxsize=1024)
def _head_dtype(width: int) -> np.dtype:
    return np.dtype({'names': ['h'], 'formats': [('u1', (4,))], 'offsets': [0],
                     'itemsize': width})


def _text(col: np.ndarray) -> NDArray[np.str_]:
    try:
        return col.astype(np.str_)
    except UnicodeDecodeError:
        return np.char.decode(col, 'utf-8', errors='replace')


def _string(arr: np.ndarray, layout: _Layout, name: str) -> NDArray[np.str_]:
    if name in layout.names:
        col = arr[name]
        if col.shape[0] > 1 and bool(np.all(col == col[0])):   # the usual case: one value,
            first = _text(col[:1])                              # decoded once
            return np.full(col.shape[0], first[0], dtype=first.dtype)
        return _text(col)
    return np.full(arr.shape[0], '', dtype=np.str_)


def _stamp(arr: np.ndarray, name: str = 'stamp') -> NDArray[np.int64]:
    return arr[f'{name}_sec'].astype(np.int64) * _NS + arr[f'{name}_nanosec'].astype(np.int64)


def _assemble(
    n: int, parts: list[tuple[NDArray[np.int64], dict[str, np.ndarray]]]
) -> dict[str, np.ndarray]:
    """Concatenate per-group columns and restore message order."""
    if not parts:
        return {}
    if len(parts) == 1 and np.array_equal(parts[0][0], np.arange(n)):
        return {key: np.ascontiguousarray(col) for key, col in parts[0][1].items()}
    order = np.concatenate([idx for idx, _ in parts])
    inverse: np.ndarray | None = None            # None: the parts are already in order
    if not np.array_equal(order, np.arange(n)):
        inverse = np.empty(n, dtype=np.int64)
        inverse[order] = np.arange(n, dtype=np.int64)
    out: dict[str, np.ndarray] = {}
    for key in parts[0][1]:
        cols = [cols[key] for _, cols in parts]
        shapes = {c.shape[1:] for c in cols}
        if len(shapes) > 1:
            raise BagFormatError(f'{key}: messages disagree in size {sorted(shapes)}')
        column = np.concatenate(cols)
        out[key] = column if inverse is None else column[inverse]
    return out


def _empty(n: int, width: int) -> np.ndarray:
    return np.full((n, width), np.nan)


def decode_odometry(payloads: Payloads) -> OdometryArrays:
    """Decode ``nav_msgs/msg/Odometry`` payloads into arrays (see :class:`OdometryArrays`).

    Raises:
        BagFormatError: a payload is short, corrupt or not little-endian XCDR1.

    """
    batch = _as_parts(payloads)
    parts = []
    for idx, layout, arr in _decode_groups(_ODOMETRY, batch):
        parts.append((idx, {
            'stamp_ns': _stamp(arr),
            'frame_id': _string(arr, layout, 'frame_id'),
            'child_frame_id': _string(arr, layout, 'child_frame_id'),
            'position': arr['position'],
            'orientation_xyzw': arr['orientation'],
            'linear': arr['linear'],
            'angular': arr['angular'],
            'pose_covariance': arr['pose_covariance'].reshape(-1, 6, 6),
            'twist_covariance': arr['twist_covariance'].reshape(-1, 6, 6),
        }))
    n = _count(batch)
    cols = _assemble(n, parts) if parts else {
        'stamp_ns': np.zeros(0, np.int64), 'frame_id': np.zeros(0, np.str_),
        'child_frame_id': np.zeros(0, np.str_), 'position': np.zeros((0, 3)),
        'orientation_xyzw': np.zeros((0, 4)), 'linear': np.zeros((0, 3)),
        'angular': np.zeros((0, 3)), 'pose_covariance': np.zeros((0, 6, 6)),
        'twist_covariance': np.zeros((0, 6, 6)),
    }
    return OdometryArrays(**cols)


def decode_wrench(payloads: Payloads) -> WrenchArrays:
    """Decode ``geometry_msgs/msg/WrenchStamped`` payloads (see :class:`WrenchArrays`).

    Raises:
        BagFormatError: a payload is short, corrupt or not little-endian XCDR1.

    """
    batch = _as_parts(payloads)
    parts = []
    for idx, layout, arr in _decode_groups(_WRENCH, batch):
        parts.append((idx, {
            'stamp_ns': _stamp(arr),
            'frame_id': _string(arr, layout, 'frame_id'),
            'force': arr['force'],
            'torque': arr['torque'],
        }))
    n = _count(batch)
    cols = _assemble(n, parts) if parts else {
        'stamp_ns': np.zeros(0, np.int64), 'frame_id': np.zeros(0, np.str_),
        'force': np.zeros((0, 3)), 'torque': np.zeros((0, 3)),
    }
    return WrenchArrays(**cols)


def decode_joint_state(payloads: Payloads) -> JointStateArrays:
    """Decode ``sensor_msgs/msg/JointState`` payloads (see :class:`JointStateArrays`).

    Raises:
        BagFormatError: a payload is short or corrupt, or messages disagree in joint count.

    """
    batch = _as_parts(payloads)
    groups = _decode_groups(_JOINT_STATE, batch)
    width = 0
    for _, layout, _ in groups:
        for name, value in layout.structural:
            if name.endswith('#cnt'):
                width = max(width, value)
    parts = []
    for idx, layout, arr in groups:
        counts = dict(layout.structural)
        rows = arr.shape[0]
        if counts['name#cnt'] not in (0, width):
            raise BagFormatError(f'JointState name count {counts["name#cnt"]} differs from '
                                 f'{width} in other messages')
        cols: dict[str, np.ndarray] = {
            'stamp_ns': _stamp(arr),
            'frame_id': _string(arr, layout, 'frame_id'),
        }
        if counts['name#cnt']:
            cols['name'] = np.stack(
                [_string(arr, layout, f'name#{i}') for i in range(width)], axis=1)
        else:
            cols['name'] = np.full((rows, width), '', dtype=np.str_)
        for key in ('position', 'velocity', 'effort'):
            count = counts[f'{key}#cnt']
            if count == width and count:
                cols[key] = arr[key]
            elif count == 0:
                cols[key] = _empty(rows, width)
            else:
                raise BagFormatError(f'JointState {key} has {count} values for {width} joints')
        parts.append((idx, cols))
    n = _count(batch)
    out = _assemble(n, parts) if parts else {
        'stamp_ns': np.zeros(0, np.int64), 'frame_id': np.zeros(0, np.str_),
        'name': np.zeros((0, 0), np.str_), 'position': np.zeros((0, 0)),
        'velocity': np.zeros((0, 0)), 'effort': np.zeros((0, 0)),
    }
    return JointStateArrays(**out)


def decode_float64_multiarray(
    payloads: Payloads,
) -> MultiArrayArrays:
    """Decode ``std_msgs/msg/Float64MultiArray`` payloads (see :class:`MultiArrayArrays`).

    Raises:
        BagFormatError: a payload is short or corrupt, or messages disagree in element count.

    """
    batch = _as_parts(payloads)
    n = _count(batch)
    parts = []
    dims: set[tuple[tuple[str, ...], tuple[int, ...]]] = set()
    shaped = True
    for idx, layout, arr in _decode_groups(_MULTIARRAY, batch):
        counts = dict(layout.structural)
        ndim, count = counts['dim#cnt'], counts['data#cnt']
        labels = [_string(arr, layout, f'dim#label{i}') for i in range(ndim)]
        sizes = [arr[f'dim#size{i}'].astype(np.int64) for i in range(ndim)]
        for i in range(ndim):
            if not (np.all(labels[i] == labels[i][0]) and np.all(sizes[i] == sizes[i][0])):
                shaped = False
        if ndim and shaped:
            dims.add((tuple(str(x[0]) for x in labels), tuple(int(x[0]) for x in sizes)))
        if not ndim or not np.all(arr['data_offset'] == 0):
            shaped = False
        data = arr['data'] if count else np.zeros((arr.shape[0], 0))
        parts.append((idx, {'data': data}))
    if not parts:
        return MultiArrayArrays(np.zeros((0, 0)), (), ())
    out = _assemble(n, parts)
    if shaped and len(dims) == 1:
        (labels_t, sizes_t), = dims
        if int(np.prod(sizes_t)) == out['data'].shape[1]:
            return MultiArrayArrays(out['data'].reshape((n,) + sizes_t), labels_t, sizes_t)
    return MultiArrayArrays(out['data'], (), ())


def decode_clock(payloads: Payloads) -> ClockArrays:
    """Decode ``rosgraph_msgs/msg/Clock`` payloads into (N,) times in ns.

    Raises:
        BagFormatError: a payload is short or not little-endian XCDR1.

    """
    batch = _as_parts(payloads)
    parts = [(idx, {'stamp_ns': _stamp(arr)}) for idx, _, arr in _decode_groups(_CLOCK, batch)]
    n = _count(batch)
    out = _assemble(n, parts) if parts else {'stamp_ns': np.zeros(0, np.int64)}
    return ClockArrays(**out)


DECODERS = {
    'nav_msgs/msg/Odometry': decode_odometry,
    'geometry_msgs/msg/WrenchStamped': decode_wrench,
    'sensor_msgs/msg/JointState': decode_joint_state,
    'std_msgs/msg/Float64MultiArray': decode_float64_multiarray,
    'rosgraph_msgs/msg/Clock': decode_clock,
}
"""Vectorised decoder per fixed-layout message type."""


# --------------------------------------------------------------------------------------------
# Sequential codec (MultiDOFJointTrajectory)


class _Writer:
    """Sequential little-endian CDR writer (alignment relative to the encapsulation header)."""

    def __init__(self) -> None:
        self.buf = bytearray(ENCAPSULATION)

    def _pad(self, size: int) -> None:
        self.buf.extend(b'\x00' * ((-(len(self.buf) - _HEADER)) % size))

    def pack(self, fmt: str, *values: object) -> None:
        self._pad(struct.calcsize('<' + fmt.lstrip('0123456789')[0]))
        self.buf.extend(struct.pack('<' + fmt, *values))

    def string(self, text: str, what: str) -> None:
        data = _encode_str(text, what)
        self.pack('I', len(data) + 1)
        self.buf.extend(data + b'\x00')

    def time(self, ns: int) -> None:
        sec, nanosec = divmod(int(ns), _NS)
        if not _INT32_MIN <= sec <= _INT32_MAX:
            raise ValueError('time outside the int32 seconds range of builtin Time')
        self.pack('iI', sec, nanosec)


class _Reader:
    """Sequential little-endian CDR reader, bounds checked."""

    def __init__(self, data: bytes) -> None:
        if len(data) < _HEADER or data[:2] != ENCAPSULATION[:2]:
            raise BagFormatError('not a little-endian XCDR1 payload')
        self.data = data
        self.pos = _HEADER

    def unpack(self, fmt: str) -> tuple[object, ...]:
        self.pos = _align(self.pos, struct.calcsize('<' + fmt.lstrip('0123456789')[0]))
        size = struct.calcsize('<' + fmt)
        if self.pos + size > len(self.data):
            raise BagFormatError(f'CDR payload too short ({len(self.data)} bytes)')
        values = struct.unpack_from('<' + fmt, self.data, self.pos)
        self.pos += size
        return values

    def count(self) -> int:
        (value,) = self.unpack('I')
        if int(value) > len(self.data):  # type: ignore[call-overload]
            raise BagFormatError(f'CDR sequence count {value} exceeds payload size')
        return int(value)  # type: ignore[call-overload]

    def string(self) -> str:
        raw = self.count()
        if self.pos + raw > len(self.data):
            raise BagFormatError(f'CDR payload too short ({len(self.data)} bytes)')
        text = self.data[self.pos:self.pos + max(raw - 1, 0)]
        self.pos += raw
        return text.decode('utf-8', errors='replace')

    def time(self) -> int:
        sec, nanosec = self.unpack('iI')
        return int(sec) * _NS + int(nanosec)  # type: ignore[call-overload]


def encode_multidof_trajectory(
    stamp_ns: int,
    frame_id: str,
    joint_names: Sequence[str],
    translation: ArrayLike,
    rotation_xyzw: ArrayLike,
    linear_velocity: ArrayLike,
    angular_velocity: ArrayLike,
    linear_acceleration: ArrayLike,
    angular_acceleration: ArrayLike,
    time_from_start_ns: ArrayLike,
) -> bytes:
    """Encode one ``trajectory_msgs/msg/MultiDOFJointTrajectory`` of P points, one joint each.

    Args:
        stamp_ns: header stamp, ns (zero: start on receipt).
        frame_id: header frame (world frame).
        joint_names: joint names (one, e.g. the body frame).
        translation: (P, 3) transforms[0].translation, m.
        rotation_xyzw: (P, 4) transforms[0].rotation quaternion.
        linear_velocity: (P, 3) velocities[0].linear, m/s.
        angular_velocity: (P, 3) velocities[0].angular, rad/s.
        linear_acceleration: (P, 3) accelerations[0].linear, m/s^2.
        angular_acceleration: (P, 3) accelerations[0].angular, rad/s^2.
        time_from_start_ns: (P,) time of each point from the start, ns.

    Returns:
        The CDR payload with its encapsulation header.

    """
    tfs = np.asarray(time_from_start_ns, dtype=np.int64).reshape(-1)
    p = tfs.shape[0]
    columns = [
        _column(translation, p, 3, 'translation'),
        _column(rotation_xyzw, p, 4, 'rotation_xyzw'),
        _column(linear_velocity, p, 3, 'linear_velocity'),
        _column(angular_velocity, p, 3, 'angular_velocity'),
        _column(linear_acceleration, p, 3, 'linear_acceleration'),
        _column(angular_acceleration, p, 3, 'angular_acceleration'),
    ]
    out = _Writer()
    out.time(stamp_ns)
    out.string(frame_id, 'frame_id')
    out.pack('I', len(joint_names))
    for name in joint_names:
        out.string(name, 'joint name')
    out.pack('I', p)
    trans, rot, lin_v, ang_v, lin_a, ang_a = columns
    for i in range(p):
        out.pack('I', 1)
        out.pack('7d', *trans[i], *rot[i])
        out.pack('I', 1)
        out.pack('6d', *lin_v[i], *ang_v[i])
        out.pack('I', 1)
        out.pack('6d', *lin_a[i], *ang_a[i])
        out.time(int(tfs[i]))
    return bytes(out.buf)


def decode_multidof_trajectory(cdr: bytes) -> TrajectoryPoints:
    """Decode one ``trajectory_msgs/msg/MultiDOFJointTrajectory`` (first joint of each point).

    A point without transforms, velocities or accelerations reads as NaN in those columns.

    Raises:
        BagFormatError: the payload is short or corrupt.

    """
    inp = _Reader(bytes(cdr))
    stamp = inp.time()
    frame_id = inp.string()
    names = tuple(inp.string() for _ in range(inp.count()))
    p = inp.count()
    table = np.full((p, 19), np.nan)
    tfs = np.zeros(p, dtype=np.int64)
    counts = np.zeros((p, 3), dtype=np.int64)
    for i in range(p):
        for c, (first, fmt) in enumerate(((0, '7d'), (7, '6d'), (13, '6d'))):
            counts[i, c] = n = inp.count()
            for j in range(n):
                values = inp.unpack(fmt)
                if j == 0:
                    table[i, first:first + len(values)] = values
        tfs[i] = inp.time()
    return TrajectoryPoints(
        stamp, frame_id, names, table[:, 0:3], table[:, 3:7], table[:, 7:10],
        table[:, 10:13], table[:, 13:16], table[:, 16:19], tfs, counts,
    )

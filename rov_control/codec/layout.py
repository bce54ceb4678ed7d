"""CDR (XCDR1, little endian) layout engine: wire primitives and fixed layouts of N messages.

A ROS 2 message on the wire and in a bag is a 4-byte encapsulation header ``00 01 00 00``
(CDR_LE) followed by the fields in declaration order. Primitives are aligned to their size
relative to the end of that header; a string is a ``uint32`` length that counts the trailing NUL,
the bytes and the NUL; a sequence is a ``uint32`` count and the elements (an empty sequence adds
no alignment padding). For given frame ids and names every message of a type has one fixed
layout, so N messages are one numpy structured array of N rows with explicit field offsets:
encoding fills its columns, decoding views received bytes through it (``np.frombuffer`` style,
no per-message Python). The message specs and codecs that use it are in :mod:`.columns`.
"""

from __future__ import annotations

import functools
import struct
from typing import cast, NamedTuple, TYPE_CHECKING

import numpy as np

from rov_control.codec.errors import CdrFormatError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike, NDArray

ENCAPSULATION = b'\x00\x01\x00\x00'
"""XCDR1 little-endian encapsulation header (CDR_LE, options 0)."""

HEADER = 4
"""Size of the encapsulation header; alignment counts from its end."""
NS_PER_S = 1_000_000_000
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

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


def ns_to_seconds(ns: int) -> float:
    """[ns] -> [s], correctly rounded (k * 10 ms gives exactly the float k * 0.01 s would)."""
    return ns / NS_PER_S


def seconds_to_ns(seconds: float) -> int:
    return int(round(seconds * NS_PER_S))


class Layout(NamedTuple):
    names: tuple[str, ...]
    formats: tuple[object, ...]
    offsets: tuple[int, ...]
    size: int
    structural: tuple[tuple[str, int], ...]

    def dtype(self, itemsize: int | None = None) -> np.dtype:
        return _dtype(self, self.size if itemsize is None else itemsize)


@functools.lru_cache(maxsize=4096)
def _dtype(layout: Layout, itemsize: int) -> np.dtype:
    return np.dtype({
        'names': list(layout.names),
        'formats': list(layout.formats),
        'offsets': list(layout.offsets),
        'itemsize': itemsize,
    })


def aligned(pos: int, size: int) -> int:
    """Next position aligned to ``size`` relative to the end of the encapsulation header."""
    return pos + (-(pos - HEADER)) % size


@functools.lru_cache(maxsize=4096)
def layout_of(spec: tuple[tuple[object, ...], ...], sizes: tuple[object, ...]) -> Layout:
    """Compute the field offsets of ``spec`` for the given variable ``sizes`` (one per element)."""
    names: list[str] = ['#encap']
    formats: list[object] = [('u1', (4,))]
    offsets: list[int] = [0]
    structural: list[tuple[str, int]] = []
    pos = HEADER

    def add(name: str, fmt: object, align: int, nbytes: int) -> None:
        nonlocal pos
        pos = aligned(pos, align)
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
            add_string(name, int(cast(int, size)))
        elif kind == 'f8':
            shape = cast('tuple[int, ...]', element[2])
            count = int(np.prod(shape))
            add(name, ('<f8', shape), 8, 8 * count)
        elif kind == 'u4':
            add(name, '<u4', 4, 4)
        elif kind == 'strseq':
            raws = tuple(cast('tuple[int, ...]', size))
            add(f'{name}#cnt', '<u4', 4, 4)
            structural.append((f'{name}#cnt', len(raws)))
            for i, raw in enumerate(raws):
                add_string(f'{name}#{i}', raw)
        elif kind == 'f8seq':
            count = int(cast(int, size))
            add(f'{name}#cnt', '<u4', 4, 4)
            structural.append((f'{name}#cnt', count))
            if count:
                add(name, ('<f8', (count,)), 8, 8 * count)
        elif kind == 'dimseq':
            raws = tuple(cast('tuple[int, ...]', size))
            add(f'{name}#cnt', '<u4', 4, 4)
            structural.append((f'{name}#cnt', len(raws)))
            for i, raw in enumerate(raws):
                add_string(f'{name}#label{i}', raw)
                add(f'{name}#size{i}', '<u4', 4, 4)
                add(f'{name}#stride{i}', '<u4', 4, 4)
        else:  # pragma: no cover - specs are module constants
            raise AssertionError(kind)
    return Layout(tuple(names), tuple(formats), tuple(offsets), pos, tuple(structural))


def parse_sizes(spec: tuple[tuple[object, ...], ...], row: bytes) -> tuple[object, ...]:
    """Read the variable sizes of ``spec`` from one serialized message (bounds checked)."""
    end = len(row)
    pos = HEADER

    def u4() -> int:
        nonlocal pos
        pos = aligned(pos, 4)
        if pos + 4 > end:
            raise CdrFormatError(f'CDR payload too short ({end} bytes) at offset {pos}')
        (value,) = struct.unpack_from('<I', row, pos)
        pos += 4
        return int(value)

    def skip(nbytes: int, align: int = 1) -> None:
        nonlocal pos
        pos = aligned(pos, align) + nbytes
        if pos > end:
            raise CdrFormatError(f'CDR payload too short ({end} bytes), needs {pos}')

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
            skip(8 * int(np.prod(cast('tuple[int, ...]', element[2]))), 8)
            sizes.append(None)
        elif kind == 'u4':
            u4()
            sizes.append(None)
        elif kind == 'strseq':
            count = u4()
            if count > end:
                raise CdrFormatError(f'CDR sequence count {count} exceeds payload size {end}')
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
                raise CdrFormatError(f'CDR sequence count {count} exceeds payload size {end}')
            raws = []
            for _ in range(count):
                raw = u4()
                skip(raw)
                skip(8, 4)
                raws.append(raw)
            sizes.append(tuple(raws))
    return tuple(sizes)


def new_rows(n: int, layout: Layout) -> np.ndarray:
    """N zeroed rows of ``layout`` with the encapsulation header and structural fields set."""
    template = np.zeros(1, dtype=layout.dtype())
    template['#encap'] = np.frombuffer(ENCAPSULATION, dtype=np.uint8)
    for name, value in layout.structural:
        template[name] = value
    raw = np.empty((n, layout.size), dtype=np.uint8)
    raw[...] = template.view(np.uint8)
    return raw.reshape(-1).view(layout.dtype())


def as_uint8(arr: np.ndarray, layout: Layout) -> NDArray[np.uint8]:
    return arr.view(np.uint8).reshape(arr.shape[0], layout.size)


def stamp_array(stamp_ns: ArrayLike) -> tuple[NDArray[np.int64], int]:
    stamps = np.asarray(stamp_ns, dtype=np.int64).reshape(-1)
    return stamps, stamps.shape[0]


def set_time(arr: np.ndarray, name: str, stamp_ns: NDArray[np.int64]) -> None:
    sec, nanosec = np.divmod(stamp_ns, NS_PER_S)
    if sec.size and (sec.min() < INT32_MIN or sec.max() > INT32_MAX):
        raise ValueError(f'{name}: time outside the int32 seconds range of builtin Time')
    arr[f'{name}_sec'] = sec
    arr[f'{name}_nanosec'] = nanosec


def encode_str(text: str, what: str) -> bytes:
    data = text.encode('utf-8')
    if b'\x00' in data:
        raise ValueError(f'{what} contains a NUL character: {text!r}')
    return data


def column(values: ArrayLike, n: int, width: int, what: str) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=np.float64)
    try:
        return np.broadcast_to(arr, (n, width))
    except ValueError:
        raise ValueError(f'{what}: expected shape ({n}, {width}), got {arr.shape}') from None

"""Batches of serialized messages and the decoding side of the CDR layout engine.

N payloads are gathered into one buffer with offsets and lengths (:class:`CdrBatch`), or kept
in several buffers (:class:`CdrSegments`, e.g. one per MCAP chunk). Payloads of different
layouts (frame id changed mid-bag) are grouped by length and structure, viewed group by group
through their structured dtype (:mod:`.layout`) and put back in order.
"""

from __future__ import annotations

import functools
from typing import NamedTuple, TYPE_CHECKING

import numpy as np

from rov_control.codec.errors import CdrFormatError
from rov_control.codec.layout import HEADER, Layout, layout_of, NS_PER_S, parse_sizes

if TYPE_CHECKING:
    from collections.abc import Sequence

    from numpy.typing import NDArray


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
            raise CdrFormatError(f'expected an (N, L) uint8 array, got {payloads.dtype} '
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


def as_parts(payloads: object) -> tuple[CdrBatch, ...]:
    if isinstance(payloads, CdrSegments):
        return payloads.parts
    return (as_batch(payloads),)  # type: ignore[arg-type]


def count_messages(parts: tuple[CdrBatch, ...]) -> int:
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


def decode_groups(
    spec: tuple[tuple[object, ...], ...], parts: tuple[CdrBatch, ...]
) -> list[tuple[NDArray[np.int64], Layout, np.ndarray]]:
    """Split messages into groups of one layout; return (indices, layout, structured rows)."""
    groups: list[tuple[NDArray[np.int64], Layout, np.ndarray]] = []
    base = 0
    for batch in parts:
        n = batch.offsets.shape[0]
        if batch.lengths.shape[0] != n:
            raise CdrFormatError('offsets and lengths differ in count')
        if n and (batch.offsets.min() < 0
                  or (batch.offsets + batch.lengths).max() > batch.buf.size):
            raise CdrFormatError('message offsets/lengths outside the buffer')
        for width in np.unique(batch.lengths):
            width = int(width)
            idx = np.nonzero(batch.lengths == width)[0]
            if width < HEADER:
                raise CdrFormatError(f'CDR payload of {width} bytes is shorter than its header')
            offsets = batch.offsets[idx]
            head = _rows_view(batch.buf, offsets, width, _head_dtype(width))['h']
            bad = (head[:, 0] != 0) | (head[:, 1] != 1)
            if np.any(bad):
                first = int(np.nonzero(bad)[0][0])
                text = head[first].tobytes().hex(' ')
                raise CdrFormatError(f'not little-endian XCDR1 (encapsulation {text}) in '
                                     f'message {base + int(idx[first])}')
            while idx.shape[0]:
                start = int(offsets[0])
                layout = layout_of(spec, parse_sizes(spec, batch.buf[start:start + width]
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


def string_column(arr: np.ndarray, layout: Layout, name: str) -> NDArray[np.str_]:
    if name in layout.names:
        col = arr[name]
        if col.shape[0] > 1 and bool(np.all(col == col[0])):   # the usual case: one value,
            first = _text(col[:1])                              # decoded once
            return np.full(col.shape[0], first[0], dtype=first.dtype)
        return _text(col)
    return np.full(arr.shape[0], '', dtype=np.str_)


def stamp_column(arr: np.ndarray, name: str = 'stamp') -> NDArray[np.int64]:
    return arr[f'{name}_sec'].astype(np.int64) * NS_PER_S + arr[f'{name}_nanosec'].astype(np.int64)


def assemble(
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
            raise CdrFormatError(f'{key}: messages disagree in size {sorted(shapes)}')
        column = np.concatenate(cols)
        out[key] = column if inverse is None else column[inverse]
    return out


def nan_rows(n: int, width: int) -> np.ndarray:
    return np.full((n, width), np.nan)

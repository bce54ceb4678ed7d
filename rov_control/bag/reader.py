"""Read rosbag2 MCAP bags: raw messages in log-time order, or whole topics as numpy arrays.

An indexed file (footer, summary, chunk and message indexes) is opened from its summary, read
with the ``mcap`` library, and a topic's messages are gathered with numpy from the message
indexes. A file without a usable summary, e.g. of a writer killed with SIGKILL, is read by a
linear scan (:func:`scan_mcap`) that stops cleanly at the first truncated or corrupt record; what
precedes it is read normally and :attr:`BagReader.problem` says where and why it stopped.
Malformed input raises :class:`~rov_control.bag.errors.BagFormatError` with a one-line message
naming the file.
"""

from __future__ import annotations

import heapq
import io
import os
from pathlib import Path
import struct
from typing import NamedTuple, TYPE_CHECKING
import zlib

import lz4.frame
from mcap.reader import SeekingReader
import numpy as np
import yaml
import zstandard

from rov_control.bag.errors import BagError, BagFormatError, BagNotFoundError
from rov_control.bag.format import MCAP_MAGIC, ROSBAG2_RECORD
from rov_control.bag.metadata import custom_data_from_records
from rov_control.codec.batch import CdrBatch, CdrSegments, gather_rows
from rov_control.codec.columns import DecodedArrays, DECODERS
from rov_control.codec.errors import CdrFormatError

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator
    from types import TracebackType

_MAX_CHUNK = 4 << 30
# libyaml's safe loader when PyYAML has it (the same documents, ~10x faster than pure Python)
_SAFE_LOADER = getattr(yaml, 'CSafeLoader', yaml.SafeLoader)
_OP_NAMES = {
    0x01: 'Header', 0x02: 'Footer', 0x03: 'Schema', 0x04: 'Channel', 0x05: 'Message',
    0x06: 'Chunk', 0x07: 'MessageIndex', 0x08: 'ChunkIndex', 0x09: 'Attachment',
    0x0A: 'AttachmentIndex', 0x0B: 'Statistics', 0x0C: 'Metadata', 0x0D: 'MetadataIndex',
    0x0E: 'SummaryOffset', 0x0F: 'DataEnd',
}


class _Malformed(Exception):
    """A record body does not parse (internal; turned into a problem or a BagFormatError)."""


class _Body:
    """Bounds-checked little-endian reader over one record body."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, size: int) -> bytes:
        if size < 0 or self.pos + size > len(self.data):
            raise _Malformed(f'field of {size} bytes overruns the record')
        out = self.data[self.pos:self.pos + size]
        self.pos += size
        return out

    def u2(self) -> int:
        return int.from_bytes(self.take(2), 'little')

    def u4(self) -> int:
        return int.from_bytes(self.take(4), 'little')

    def u8(self) -> int:
        return int.from_bytes(self.take(8), 'little')

    def string(self) -> str:
        try:
            return self.take(self.u4()).decode('utf-8')
        except UnicodeDecodeError as exc:
            raise _Malformed(f'string is not UTF-8: {exc}') from None

    def string_map(self) -> dict[str, str]:
        length = self.u4()
        end = self.pos + length
        if end > len(self.data):
            raise _Malformed('map overruns the record')
        out: dict[str, str] = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        if self.pos != end:
            raise _Malformed('map length does not match its entries')
        return out


class SchemaInfo(NamedTuple):
    """An MCAP Schema record."""

    id: int
    name: str
    encoding: str
    data: bytes


class ChannelInfo(NamedTuple):
    """An MCAP Channel record."""

    id: int
    topic: str
    schema_id: int
    message_encoding: str
    metadata: dict[str, str]


class ChunkRef(NamedTuple):
    """Where a chunk is in the file and what it says about itself."""

    offset: int
    start_ns: int
    end_ns: int
    compression: str
    data_offset: int
    compressed_size: int
    uncompressed_size: int
    crc: int


class ScanResult(NamedTuple):
    """What a linear scan of an MCAP file found, up to the first bad or truncated record."""

    profile: str
    schemas: dict[int, SchemaInfo]
    channels: dict[int, ChannelInfo]
    chunks: list[ChunkRef]
    loose: list[tuple[int, int, int, bytes]]
    metadata: list[tuple[str, dict[str, str]]]
    complete: bool
    problem: str | None
    good_end: int


class TopicInfo(NamedTuple):
    """Type and message count of one topic."""

    msgtype: str
    count: int  # type: ignore[assignment]  # a field named like tuple.count


class TopicArrays(NamedTuple):
    """A decoded topic: (N,) log times in ns and the decoder's arrays (see
    :mod:`rov_control.codec.columns`)."""

    log_time_ns: np.ndarray
    data: DecodedArrays


def _parse_chunk_header(body: _Body, offset: int, data_end: int) -> ChunkRef:
    start, end, usize, crc = body.u8(), body.u8(), body.u8(), body.u4()
    compression = body.string()
    csize = body.u8()
    data_offset = offset + 9 + body.pos
    if data_offset + csize > data_end:
        raise _Malformed(f'compressed data ({csize} bytes) overruns the chunk record')
    if compression not in ('', 'zstd', 'lz4'):
        raise _Malformed(f'unsupported chunk compression {compression!r}')
    if usize > _MAX_CHUNK:
        raise _Malformed(f'chunk claims {usize} uncompressed bytes')
    return ChunkRef(offset, start, end, compression, data_offset, csize, usize, crc)


def scan_mcap(path: str | os.PathLike[str]) -> ScanResult:
    """Linearly scan an MCAP file; stop cleanly at the first truncated or malformed record.

    Chunk contents are not decompressed here (see :func:`read_chunk`).

    Raises:
        BagFormatError: not an MCAP file (bad magic, no Header record).

    """
    path = Path(path)
    size = path.stat().st_size
    schemas: dict[int, SchemaInfo] = {}
    channels: dict[int, ChannelInfo] = {}
    chunks: list[ChunkRef] = []
    loose: list[tuple[int, int, int, bytes]] = []
    metadata: list[tuple[str, dict[str, str]]] = []
    complete = False
    problem: str | None = None
    in_summary = False
    with open(path, 'rb') as stream:
        if stream.read(8) != MCAP_MAGIC:
            raise BagFormatError(f'{path}: not an MCAP file (bad magic)')
        pos = 8
        profile = ''
        first = True
        while True:
            if pos == size:
                problem = 'file ends without a footer (writer did not finish)'
                break
            if pos + 9 > size:
                problem = f'truncated record header at offset {pos}'
                break
            stream.seek(pos)
            op, length = struct.unpack('<BQ', stream.read(9))
            name = _OP_NAMES.get(op, f'opcode 0x{op:02x}')
            if pos + 9 + length > size:
                problem = (f'truncated {name} record at offset {pos} ({length} bytes, '
                           f'{size - pos - 9} present)')
                break
            if first and op != 0x01:
                raise BagFormatError(f'{path}: first record is {name}, not Header')
            try:
                if op == 0x06:
                    body = _Body(stream.read(min(length, 64 + 4096)))
                    chunks.append(_parse_chunk_header(body, pos, pos + 9 + length))
                elif op in (0x01, 0x03, 0x04, 0x05, 0x0C):
                    body = _Body(stream.read(length))
                    if op == 0x01:
                        profile = body.string()
                        first = False
                    elif op == 0x03:
                        sid, sname, enc = body.u2(), body.string(), body.string()
                        schemas[sid] = SchemaInfo(sid, sname, enc, body.take(body.u4()))
                    elif op == 0x04:
                        cid, sid = body.u2(), body.u2()
                        topic, enc = body.string(), body.string()
                        if not in_summary or cid not in channels:
                            channels[cid] = ChannelInfo(cid, topic, sid, enc, body.string_map())
                    elif op == 0x05:
                        cid, _, log, pub = body.u2(), body.u4(), body.u8(), body.u8()
                        if not in_summary:
                            loose.append((cid, log, pub, body.data[body.pos:]))
                    else:
                        mname = body.string()
                        if not in_summary:
                            metadata.append((mname, body.string_map()))
                elif op == 0x0F:
                    in_summary = True
                elif op == 0x02:
                    complete = True
                    stream.seek(pos + 9 + length)
                    if stream.read(8) != MCAP_MAGIC:
                        problem = 'footer is not followed by the closing magic'
                        complete = False
                        pos += 9 + length
                    else:
                        pos += 9 + length + 8
                    break
            except _Malformed as exc:
                problem = f'malformed {name} record at offset {pos}: {exc}'
                break
            pos += 9 + length
    if first:
        raise BagFormatError(f'{path}: no complete Header record ({problem})')
    return ScanResult(profile, schemas, channels, chunks, loose, metadata, complete, problem,
                      pos)


def read_chunk(stream: io.BufferedReader, chunk: ChunkRef) -> bytes:
    """Read, decompress and CRC-check one chunk's records.

    Raises:
        _Malformed: short read, decompression failure, size or CRC mismatch.

    """
    stream.seek(chunk.data_offset)
    data = stream.read(chunk.compressed_size)
    if len(data) != chunk.compressed_size:
        raise _Malformed('chunk data is truncated')
    try:
        if chunk.compression == 'zstd':
            raw = zstandard.ZstdDecompressor().decompress(
                data, max_output_size=chunk.uncompressed_size)
        elif chunk.compression == 'lz4':
            raw = lz4.frame.decompress(data)
        else:
            raw = data
    except Exception as exc:  # noqa: BLE001 - any decompressor failure means corrupt data
        raise _Malformed(f'cannot decompress ({chunk.compression}): {exc}') from None
    if len(raw) != chunk.uncompressed_size:
        raise _Malformed(f'chunk decompresses to {len(raw)} bytes, expected '
                         f'{chunk.uncompressed_size}')
    if chunk.crc and zlib.crc32(raw) != chunk.crc:
        raise _Malformed('chunk CRC mismatch')
    return raw


def index_chunk(raw: bytes) -> dict[int, np.ndarray]:
    """Build (log_time, offset) message indexes per channel by walking a chunk's records.

    Raises:
        _Malformed: a record overruns the chunk or a message record is too short.

    """
    entries: dict[int, list[int]] = {}
    pos, end = 0, len(raw)
    unpack = struct.unpack_from
    while pos < end:
        if pos + 9 > end:
            raise _Malformed(f'truncated record inside chunk at {pos}')
        op, length = unpack('<BQ', raw, pos)
        if pos + 9 + length > end:
            raise _Malformed(f'record inside chunk at {pos} overruns the chunk')
        if op == 0x05:
            if length < 22:
                raise _Malformed(f'message record of {length} bytes inside chunk')
            cid, _, log = unpack('<HIQ', raw, pos + 9)
            entries.setdefault(cid, []).extend((log, pos))
        pos += 9 + length
    return {cid: np.array(v, dtype=np.uint64).reshape(-1, 2) for cid, v in entries.items()}


def _parse_message_indexes(data: bytes) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    pos = 0
    while pos < len(data):
        if pos + 15 > len(data):
            raise _Malformed('truncated message index')
        op, length, cid, rec_len = struct.unpack_from('<BQHI', data, pos)
        if op != 0x07 or rec_len % 16 or 6 + rec_len > length or pos + 9 + length > len(data):
            raise _Malformed(f'bad message index record at +{pos}')
        entries = np.frombuffer(data, dtype='<u8', count=rec_len // 8, offset=pos + 15)
        out[cid] = entries.reshape(-1, 2)
        pos += 9 + length
    return out


def _resolve(path: Path) -> tuple[Path, Path | None]:
    """Return (mcap file, metadata.yaml or None) for a bag directory or an .mcap path."""
    if not path.exists():
        raise BagNotFoundError(f'{path}: no such bag')
    if path.is_file():
        meta = path.parent / 'metadata.yaml'
        return path, meta if meta.is_file() else None
    meta = path / 'metadata.yaml'
    if meta.is_file():
        info = _load_metadata_yaml(meta)
        files = info.get('relative_file_paths') or []
        if not isinstance(files, list) or len(files) != 1 or not isinstance(files[0], str):
            raise BagFormatError(f'{meta}: expected exactly one relative_file_paths entry, got '
                                 f'{files!r}')
        mcap = path / Path(files[0]).name
        if not mcap.is_file():
            raise BagNotFoundError(f'{meta}: lists {files[0]}, which does not exist')
        return mcap, meta
    found = sorted(path.glob('*.mcap'))
    if len(found) != 1:
        raise BagNotFoundError(f'{path}: expected one .mcap file, found {len(found)}')
    return found[0], None


def _load_metadata_yaml(meta: Path) -> dict[str, object]:
    try:
        doc = yaml.load(meta.read_text(encoding='utf-8'), Loader=_SAFE_LOADER)
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise BagFormatError(f'{meta}: not valid YAML ({first})') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagFormatError(f'{meta}: no rosbag2_bagfile_information mapping')
    return info


class _Chunk:
    __slots__ = ('ref', 'index', 'order')

    def __init__(self, ref: ChunkRef, index: dict[int, np.ndarray] | None, order: int) -> None:
        self.ref = ref
        self.index = index
        self.order = order


class BagReader:
    """Read a rosbag2 MCAP bag (directory with or without ``metadata.yaml``, or an .mcap file).

    Args:
        path: bag directory or MCAP file.
        strict: raise BagFormatError if the file is truncated or corrupt anywhere, instead of
            reading what precedes the damage.

    Attributes:
        path: the MCAP file.
        topics: topic name -> :class:`TopicInfo` (msgtype, message count).
        metadata: MCAP Metadata records, name -> key/value strings (without ``rosbag2``).
        custom_data: ``metadata.yaml`` custom_data (or its equivalent stored in the file).
        qos_profiles: topic name -> offered QoS profiles (YAML text).
        indexed: True when the summary and indexes were used, False after a linear scan.
        problem: why a linear scan stopped early, or None.

    Raises:
        BagNotFoundError: no such bag.
        BagFormatError: malformed input, naming the file and the problem.

    """

    def __init__(self, path: str | os.PathLike[str], *, strict: bool = False) -> None:
        self.path, self._meta_path = _resolve(Path(path))
        self._stream = open(self.path, 'rb')
        try:
            self._open(strict)
        except BagError:
            self._stream.close()
            raise
        except OSError:
            self._stream.close()
            raise
        except Exception as exc:  # noqa: BLE001 - malformed input must not leak other errors
            self._stream.close()
            raise BagFormatError(f'{self.path}: {type(exc).__name__}: {exc}') from None

    # -- opening ----------------------------------------------------------------------------

    def _open(self, strict: bool) -> None:
        self.problem: str | None = None
        self._chunks: list[_Chunk] = []
        self._loose: dict[int, list[tuple[int, bytes]]] = {}
        records: list[tuple[str, dict[str, str]]] = []
        size = os.fstat(self._stream.fileno()).st_size
        self._stream.seek(0)
        if size < 8 or self._stream.read(8) != MCAP_MAGIC:
            raise BagFormatError(f'{self.path}: not an MCAP file (bad magic or empty)')
        summary = None
        self._stream.seek(max(0, size - 8))
        if size > 8 + 29 + 8 and self._stream.read(8) == MCAP_MAGIC:
            try:
                if self._summary_crc_ok(size):
                    self._stream.seek(0)
                    summary = SeekingReader(self._stream).get_summary()
            except Exception:  # noqa: BLE001 - any failure: fall back to a linear scan
                summary = None
        self.indexed = summary is not None and bool(summary.chunk_indexes)
        if self.indexed:
            assert summary is not None
            schemas = {k: SchemaInfo(k, v.name, v.encoding, v.data)
                       for k, v in summary.schemas.items()}
            channels = {k: ChannelInfo(k, v.topic, v.schema_id, v.message_encoding,
                                       dict(v.metadata)) for k, v in summary.channels.items()}
            for i, ci in enumerate(sorted(summary.chunk_indexes,
                                          key=lambda c: (c.message_start_time,
                                                         c.chunk_start_offset))):
                if not 8 <= ci.chunk_start_offset <= ci.chunk_start_offset + ci.chunk_length \
                        + ci.message_index_length <= size:
                    raise BagFormatError(f'{self.path}: chunk index points outside the file')
                ref = self._chunk_ref(ci.chunk_start_offset, ci.chunk_length)
                index = None
                if ci.message_index_length:
                    self._stream.seek(ci.chunk_start_offset + ci.chunk_length)
                    index = _parse_message_indexes(self._stream.read(ci.message_index_length))
                self._chunks.append(_Chunk(ref, index, i))
            for mi in summary.metadata_indexes:
                if not 8 <= mi.offset <= mi.offset + mi.length <= size:
                    raise BagFormatError(f'{self.path}: metadata index points outside the file')
                self._stream.seek(mi.offset)
                head = self._stream.read(9)
                if len(head) != 9 or head[0] != 0x0C:
                    raise BagFormatError(f'{self.path}: metadata index points at no record')
                body = _Body(self._stream.read(int.from_bytes(head[1:], 'little')))
                records.append((body.string(), body.string_map()))
        else:
            scan = scan_mcap(self.path)
            schemas, channels = scan.schemas, scan.channels
            records = list(scan.metadata)
            self.problem = scan.problem if not scan.complete else None
            for i, ref in enumerate(scan.chunks):
                try:
                    index = index_chunk(read_chunk(self._stream, ref))
                except _Malformed as exc:
                    self.problem = f'corrupt chunk at offset {ref.offset}: {exc}'
                    break
                self._chunks.append(_Chunk(ref, index, i))
            self._chunks.sort(key=lambda c: (c.ref.start_ns, c.ref.offset))
            for cid, log, _, data in scan.loose:
                self._loose.setdefault(cid, []).append((log, data))
            for items in self._loose.values():
                items.sort(key=lambda x: x[0])
            if strict and self.problem:
                raise BagFormatError(f'{self.path}: {self.problem}')
        self._schemas = schemas
        self._channels = channels
        self._finish_open(records)

    def _summary_crc_ok(self, size: int) -> bool:
        """True if the footer's summary CRC matches (or is 0, i.e. not written)."""
        footer_pos = size - 8 - 29
        self._stream.seek(footer_pos)
        footer = self._stream.read(29)
        if footer[:9] != b'\x02' + (20).to_bytes(8, 'little'):
            return False
        summary_start, _, crc = struct.unpack_from('<QQI', footer, 9)
        if crc == 0:
            return True
        if not 8 <= summary_start <= footer_pos:
            return False
        self._stream.seek(summary_start)
        return bool(zlib.crc32(self._stream.read(footer_pos + 25 - summary_start)) == crc)

    def _chunk_ref(self, offset: int, length: int) -> ChunkRef:
        self._stream.seek(offset)
        head = self._stream.read(9 + min(length, 4096))
        if len(head) < 9 or head[0] != 0x06:
            raise BagFormatError(f'{self.path}: chunk index points at no chunk (offset {offset})')
        try:
            return _parse_chunk_header(_Body(head[9:]), offset, offset + 9 + length)
        except _Malformed as exc:
            raise BagFormatError(f'{self.path}: chunk at offset {offset}: {exc}') from None

    def _finish_open(self, records: list[tuple[str, dict[str, str]]]) -> None:
        counts: dict[int, int] = {cid: len(v) for cid, v in self._loose.items()}
        start, end = None, None
        for chunk in self._chunks:
            for cid, entries in (chunk.index or {}).items():
                counts[cid] = counts.get(cid, 0) + entries.shape[0]
                if entries.shape[0]:
                    lo, hi = int(entries[:, 0].min()), int(entries[:, 0].max())
                    start = lo if start is None else min(start, lo)
                    end = hi if end is None else max(end, hi)
            if chunk.index is None:
                chunk.index = index_chunk(self._raw(chunk))
                for cid, entries in chunk.index.items():
                    counts[cid] = counts.get(cid, 0) + entries.shape[0]
                    if entries.shape[0]:
                        lo, hi = int(entries[:, 0].min()), int(entries[:, 0].max())
                        start = lo if start is None else min(start, lo)
                        end = hi if end is None else max(end, hi)
        for items in self._loose.values():
            for log, _ in items:
                start = log if start is None else min(start, log)
                end = log if end is None else max(end, log)
        self._by_topic: dict[str, int] = {}
        self.topics: dict[str, TopicInfo] = {}
        self.qos_profiles: dict[str, str] = {}
        for cid, channel in sorted(self._channels.items()):
            if channel.topic in self._by_topic:
                raise BagFormatError(f'{self.path}: topic {channel.topic} has several channels')
            schema = self._schemas.get(channel.schema_id)
            msgtype = schema.name if schema is not None else ''
            self._by_topic[channel.topic] = cid
            self.topics[channel.topic] = TopicInfo(msgtype, counts.get(cid, 0))
            self.qos_profiles[channel.topic] = channel.metadata.get('offered_qos_profiles', '')
        self.message_count = sum(t.count for t in self.topics.values())
        self.start_ns = int(start) if start is not None else 0
        self.end_ns = int(end) if end is not None else 0
        self.duration_ns = self.end_ns - self.start_ns
        self.metadata: dict[str, dict[str, str]] = {
            name: data for name, data in records if name != ROSBAG2_RECORD}
        self.custom_data = self._custom_data(records)

    def _custom_data(self, records: list[tuple[str, dict[str, str]]]) -> dict[str, str]:
        if self._meta_path is not None:
            info = _load_metadata_yaml(self._meta_path)
            custom = info.get('custom_data') or {}
            if not isinstance(custom, dict):
                raise BagFormatError(f'{self._meta_path}: custom_data is not a mapping')
            return {str(k): str(v) for k, v in custom.items()}
        for name, data in records:
            if name == ROSBAG2_RECORD and 'serialized_metadata' in data:
                try:
                    info = yaml.load(data['serialized_metadata'], Loader=_SAFE_LOADER)
                except yaml.YAMLError:
                    break
                custom = info.get('custom_data') if isinstance(info, dict) else None
                if isinstance(custom, dict):
                    return {str(k): str(v) for k, v in custom.items()}
        return custom_data_from_records(records)

    # -- context manager --------------------------------------------------------------------

    def __enter__(self) -> BagReader:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def close(self) -> None:
        """Close the file."""
        self._stream.close()

    # -- reading ----------------------------------------------------------------------------

    def _raw(self, chunk: _Chunk) -> bytes:
        try:
            return read_chunk(self._stream, chunk.ref)
        except _Malformed as exc:
            raise BagFormatError(f'{self.path}: chunk at offset {chunk.ref.offset}: {exc}') \
                from None

    def _encoding_problem(self, cid: int) -> str | None:
        """Why the payloads of channel ``cid`` are not ROS 2 CDR of a ros2msg schema, or None."""
        channel = self._channels[cid]
        if channel.message_encoding != 'cdr':
            return f'message encoding {channel.message_encoding!r} is not cdr'
        schema = self._schemas.get(channel.schema_id)
        if schema is not None and schema.encoding not in ('ros2msg', 'ros2idl'):
            return f'schema encoding {schema.encoding!r} is not ros2msg'
        return None

    def _channel_ids(self, topics: Iterable[str] | None) -> dict[int, str]:
        """Channel ids of ``topics`` (all CDR topics if None); BagFormatError for a requested
        topic whose payloads are not CDR."""
        if topics is None:
            return {cid: name for name, cid in self._by_topic.items()
                    if self._encoding_problem(cid) is None}
        if isinstance(topics, str):
            topics = [topics]
        out = {}
        for name in topics:
            if name not in self._by_topic:
                raise BagError(f'{self.path}: no topic {name!r}')
            cid = self._by_topic[name]
            problem = self._encoding_problem(cid)
            if problem is not None:
                raise BagFormatError(f'{self.path}: {name}: {problem}')
            out[cid] = name
        return out

    def _locate(
        self, raw: bytes, entries: np.ndarray, cid: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Validate index entries against the chunk; return (payload offsets, lengths)."""
        buf = np.frombuffer(raw, dtype=np.uint8)
        offs = entries[:, 1].astype(np.int64)
        if offs.size and (offs.min() < 0 or offs.max() + 31 > buf.size):
            raise BagFormatError(f'{self.path}: message index points outside its chunk')
        # opcode, record length and channel id of each record (the 11 bytes checked below):
        # a strided view when the records are evenly spaced, else gathered
        steps = np.diff(offs)
        if offs.size > 1 and steps[0] >= 11 and np.all(steps == steps[0]):
            head = np.ndarray((offs.size, 11), np.uint8, buffer=raw, offset=int(offs[0]),
                              strides=(int(steps[0]), 1))
        else:
            head = buf[offs[:, None] + np.arange(11)]
        if np.any(head[:, 0] != 0x05):
            raise BagFormatError(f'{self.path}: message index points at no message record')
        lengths = head[:, 1:9].copy().view('<u8')[:, 0].astype(np.int64)
        channels = head[:, 9:11].copy().view('<u2')[:, 0]
        if np.any(channels != cid) or np.any(lengths < 22) or np.any(
                offs + 9 + lengths > buf.size):
            raise BagFormatError(f'{self.path}: message index does not match its chunk')
        return offs + 31, lengths - 22

    def _chunk_messages(
        self, chunk: _Chunk, wanted: dict[int, str]
    ) -> Iterator[tuple[int, int, int, str, bytes]]:
        yield (chunk.ref.start_ns, chunk.order, -1, '', b'')
        index = chunk.index or {}
        present = [cid for cid in wanted if cid in index and index[cid].shape[0]]
        if not present:
            return
        raw = self._raw(chunk)
        times, starts, sizes, names = [], [], [], []
        for cid in present:
            offs, lens = self._locate(raw, index[cid], cid)
            times.append(index[cid][:, 0].astype(np.int64))
            starts.append(offs)
            sizes.append(lens)
            names.extend([wanted[cid]] * offs.shape[0])
        t = np.concatenate(times)
        s = np.concatenate(starts)
        n = np.concatenate(sizes)
        order = np.lexsort((s, t))
        for i in order.tolist():
            begin = int(s[i])
            yield (int(t[i]), chunk.order, begin, names[i], raw[begin:begin + int(n[i])])

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, int, bytes]]:
        """Yield (topic, log_time_ns, cdr bytes) in log-time order (all topics by default).

        Raises:
            BagError: a requested topic is not in the bag.
            BagFormatError: a chunk is corrupt.

        """
        wanted = self._channel_ids(topics)
        sources: list[Iterator[tuple[int, int, int, str, bytes]]] = [
            self._chunk_messages(chunk, wanted) for chunk in self._chunks
            if chunk.index is None or any(c in chunk.index for c in wanted)
        ]
        loose = sorted(
            (log, 1 << 62, i, wanted[cid], data)
            for cid in wanted for i, (log, data) in enumerate(self._loose.get(cid, ()))
        )
        if loose:
            sources.append(iter(loose))
        for log, _, offset, name, data in heapq.merge(*sources):
            if offset >= 0:
                yield name, log, data

    def read_topic_cdr(self, topic: str) -> tuple[np.ndarray, CdrBatch]:
        """All messages of ``topic`` in log-time order: ((N,) log times ns, payload batch).

        Raises:
            BagError: no such topic.
            BagFormatError: a chunk is corrupt.

        """
        cid = next(iter(self._channel_ids([topic])))
        times: list[np.ndarray] = []
        pieces: list[np.ndarray] = []
        lens: list[np.ndarray] = []
        for chunk in self._chunks:
            entries = (chunk.index or {}).get(cid)
            if entries is None or not entries.shape[0]:
                continue
            raw = self._raw(chunk)
            offs, sizes = self._locate(raw, entries, cid)
            buf = np.frombuffer(raw, dtype=np.uint8)
            if np.all(sizes == sizes[0]):
                width = int(sizes[0])
                spaced = offs - 31
                rows = gather_rows(buf, spaced, width + 31)[:, 31:] if width else (
                    np.zeros((offs.shape[0], 0), np.uint8))
                pieces.append(rows)
            else:
                pieces.append(np.frombuffer(b''.join(
                    raw[o:o + s] for o, s in zip(offs.tolist(), sizes.tolist())), np.uint8))
            times.append(entries[:, 0].astype(np.int64))
            lens.append(sizes)
        for log, data in self._loose.get(cid, ()):
            times.append(np.array([log], dtype=np.int64))
            pieces.append(np.frombuffer(data, dtype=np.uint8))
            lens.append(np.array([len(data)], dtype=np.int64))
        if not times:
            empty = np.zeros(0, dtype=np.int64)
            return empty, CdrBatch(np.zeros(0, np.uint8), empty, empty)
        t = np.concatenate(times)
        lengths = np.concatenate(lens)
        if all(p.ndim == 2 for p in pieces) and len({p.shape[1] for p in pieces}) == 1:
            buf = np.concatenate(pieces).reshape(-1)
        else:
            buf = np.concatenate([p.reshape(-1) for p in pieces])
        offsets = np.zeros_like(lengths)
        np.cumsum(lengths[:-1], out=offsets[1:])
        if t.shape[0] > 1 and np.any(np.diff(t) < 0):
            order = np.argsort(t, kind='stable')
            t, offsets, lengths = t[order], offsets[order], lengths[order]
        return t, CdrBatch(buf, offsets, lengths)

    def read_topic_arrays(self, topic: str) -> TopicArrays:
        """Decode a whole fixed-layout topic into numpy arrays (see the decoders of
        :mod:`rov_control.codec.columns`).

        Raises:
            BagError: no such topic.
            BagFormatError: the type has no vectorised decoder, or a payload is corrupt.

        """
        if topic not in self.topics:
            raise BagError(f'{self.path}: no topic {topic!r}')
        msgtype = self.topics[topic].msgtype
        decoder = DECODERS.get(msgtype)
        if decoder is None:
            raise BagFormatError(f'{self.path}: no array decoder for {msgtype} ({topic}); '
                                 f'known: {", ".join(sorted(DECODERS))}')
        cid = next(iter(self._channel_ids([topic])))
        times: list[np.ndarray] = []
        parts: list[CdrBatch] = []
        for chunk in self._chunks:
            entries = (chunk.index or {}).get(cid)
            if entries is None or not entries.shape[0]:
                continue
            raw = self._raw(chunk)
            offs, sizes = self._locate(raw, entries, cid)
            times.append(entries[:, 0].astype(np.int64))
            parts.append(CdrBatch(np.frombuffer(raw, dtype=np.uint8), offs, sizes))
        order = sorted(range(len(times)), key=lambda i: int(times[i][0]))  # see below
        times, parts = [times[i] for i in order], [parts[i] for i in order]
        t = np.concatenate(times) if times else np.zeros(0, dtype=np.int64)
        payloads: CdrBatch | CdrSegments = CdrSegments(tuple(parts))
        if self._loose.get(cid) or (t.shape[0] > 1 and np.any(np.diff(t) < 0)):
            t, payloads = self.read_topic_cdr(topic)
        try:
            return TopicArrays(t, decoder(payloads))
        except CdrFormatError as exc:
            raise BagFormatError(f'{self.path}: {topic}: {exc}') from None

    def read_topics_arrays(self, topics: Iterable[str]) -> dict[str, TopicArrays]:
        """:meth:`read_topic_arrays` of several topics, decompressing each chunk only once.

        Raises:
            BagError: no such topic.
            BagFormatError: a type has no vectorised decoder, or a payload is corrupt.

        """
        names = list(dict.fromkeys(topics))
        for topic in names:
            if topic not in self.topics:
                raise BagError(f'{self.path}: no topic {topic!r}')
            if self.topics[topic].msgtype not in DECODERS:
                return {name: self.read_topic_arrays(name) for name in names}
        wanted = self._channel_ids(names)
        times: dict[str, list[np.ndarray]] = {name: [] for name in names}
        parts: dict[str, list[CdrBatch]] = {name: [] for name in names}
        for chunk in self._chunks:
            index = chunk.index or {}
            present = [cid for cid in wanted if cid in index and index[cid].shape[0]]
            if not present:
                continue
            raw = self._raw(chunk)
            buf = np.frombuffer(raw, dtype=np.uint8)
            for cid in present:
                offs, sizes = self._locate(raw, index[cid], cid)
                times[wanted[cid]].append(index[cid][:, 0].astype(np.int64))
                parts[wanted[cid]].append(CdrBatch(buf, offs, sizes))
        out: dict[str, TopicArrays] = {}
        for name in names:
            # chunks are listed by their start time, the earliest message of any topic in
            # them: one topic's messages can come in a later-listed chunk first, so order the
            # parts by their own first log time
            order = sorted(range(len(times[name])), key=lambda i: int(times[name][i][0]))
            times[name] = [times[name][i] for i in order]
            parts[name] = [parts[name][i] for i in order]
            t = np.concatenate(times[name]) if times[name] else np.zeros(0, dtype=np.int64)
            if self._loose.get(self._by_topic[name]) or (
                    t.shape[0] > 1 and np.any(np.diff(t) < 0)):
                out[name] = self.read_topic_arrays(name)
                continue
            try:
                out[name] = TopicArrays(t, DECODERS[self.topics[name].msgtype](
                    CdrSegments(tuple(parts[name]))))
            except CdrFormatError as exc:
                raise BagFormatError(f'{self.path}: {name}: {exc}') from None
        return out


def read_bag(path: str | os.PathLike[str]) -> dict[str, TopicArrays]:
    """Decode every fixed-layout topic of a bag: topic name -> :class:`TopicArrays`."""
    with BagReader(path) as reader:
        return {
            name: reader.read_topic_arrays(name)
            for name, info in reader.topics.items() if info.msgtype in DECODERS
        }

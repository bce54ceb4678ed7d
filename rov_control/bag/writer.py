"""Write rosbag2 directories: ``metadata.yaml`` (version 9) and one indexed ``ros2`` MCAP file.

The MCAP file is built from the ``mcap`` library's record classes; message records are packed
here, with numpy for :meth:`BagWriter.write_block`, so that writing a whole simulated topic costs
no Python object per message. Layout of the file, in order: magic, Header (profile ``ros2``);
each Schema (``ros2msg``) and Channel record as soon as its topic is added, and each Metadata
record as soon as it is set, all outside chunks; Chunk records (zstd, lz4 or uncompressed), each
followed by its MessageIndex records; on close the ``rosbag2`` Metadata record (the serialized
bag information, as rosbag2 writes it), DataEnd, the summary (schemas, channels, statistics,
chunk and metadata indexes, summary offsets), Footer and magic.

Crash safety: a chunk is written and flushed to the OS when it reaches ``chunk_size`` bytes, when
``flush_period_s`` of log time has passed since its first message, or when that much wall time
has passed since the last flush (checked on every write and by :meth:`BagWriter.flush_if_due`,
which a recorder calls from a timer so that a quiet topic is flushed too). A process killed with
SIGKILL therefore loses at most the chunk in memory; :func:`rov_control.bag.recover_bag` turns
the rest into a valid bag. Pass ``fsync=True`` to survive a machine crash as well.
"""

from __future__ import annotations

from array import array
import functools
from importlib.metadata import PackageNotFoundError, version
import math
import os
from pathlib import Path
import shutil
import struct
import threading
import time
from typing import Any, Callable, NamedTuple, TYPE_CHECKING, TypeVar
import zlib

import lz4.frame
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
import numpy as np
import yaml
import zstandard

from rov_control.codec import msgdefs
from rov_control.bag.errors import BagExistsError, BagWriteError

if TYPE_CHECKING:
    from collections.abc import Mapping
    from types import TracebackType
    from typing import Literal

    from numpy.typing import ArrayLike

MCAP_MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
ROS_DISTRO = 'jazzy'
METADATA_VERSION = 9
ROSBAG2_RECORD = 'rosbag2'
"""Name of the MCAP Metadata record holding the serialized bag information (rosbag2's)."""
CUSTOM_DATA_RECORD = 'custom_data'
"""Name of the MCAP Metadata record holding the constructor's ``metadata`` (custom_data)."""
RESERVED_RECORDS = frozenset({ROSBAG2_RECORD, CUSTOM_DATA_RECORD})
COMPRESSIONS = ('zstd', 'lz4', 'none')

try:
    _MCAP_VERSION = version('mcap')
except PackageNotFoundError:  # pragma: no cover
    _MCAP_VERSION = 'unknown'
LIBRARY = f'rov_control.bag (mcap-python {_MCAP_VERSION})'

_MSG_HEADER = struct.Struct('<BQHIQQ')  # opcode, record length, channel, sequence, log, publish
_MSG_HEADER_SIZE = _MSG_HEADER.size  # 31
_INDEX_HEADER = struct.Struct('<BQHI')  # opcode, record length, channel, records length


def qos_profile_yaml(
    *,
    reliability: str = 'reliable',
    durability: str = 'volatile',
    history: str = 'keep_last',
    depth: int = 10,
) -> str:
    """Return one offered QoS profile as the YAML list rosbag2 (metadata v9) stores per topic.

    Deadline, lifespan and liveliness lease are left unspecified (0 s), liveliness automatic.
    """
    zero = {'sec': 0, 'nsec': 0}
    profile = {
        'history': history,
        'depth': int(depth),
        'reliability': reliability,
        'durability': durability,
        'deadline': dict(zero),
        'lifespan': dict(zero),
        'liveliness': 'automatic',
        'liveliness_lease_duration': dict(zero),
        'avoid_ros_namespace_conventions': False,
    }
    return yaml.safe_dump([profile], sort_keys=False, default_flow_style=False).strip()


def parse_qos_yaml(text: str) -> list[dict[str, object]]:
    """Parse a per-topic offered QoS YAML string into a list of profiles (``''`` gives ``[]``).

    Raises:
        ValueError: not YAML, or not a list of mappings.

    """
    if not text:
        return []
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f'offered_qos_profiles is not YAML: {exc}') from None
    if value is None:
        return []
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        raise ValueError('offered_qos_profiles must be a YAML list of QoS profiles')
    return value


class TopicRecord(NamedTuple):
    """One topic of a bag as ``metadata.yaml`` describes it."""

    name: str
    msgtype: str
    qos_profiles: str
    type_hash: str
    count: int


def bag_information(
    mcap_name: str,
    topics: list[TopicRecord],
    start_ns: int,
    end_ns: int,
    custom_data: Mapping[str, str],
) -> dict[str, object]:
    """Build the ``rosbag2_bagfile_information`` mapping (metadata version 9) of a one-file bag.

    Args:
        mcap_name: file name of the MCAP file, relative to the bag directory.
        topics: the topics with their message counts.
        start_ns: earliest log time, ns (ignored when there are no messages).
        end_ns: latest log time, ns.
        custom_data: string key/value pairs.

    """
    count = sum(t.count for t in topics)
    start = int(start_ns) if count else 0
    duration = max(0, int(end_ns) - int(start_ns)) if count else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.msgtype,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': parse_qos_yaml(t.qos_profiles),
                    'type_description_hash': t.type_hash,
                },
                'message_count': t.count,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [mcap_name],
        'files': [
            {
                'path': mcap_name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': count,
            },
        ],
        'custom_data': {str(k): str(v) for k, v in custom_data.items()},
        'ros_distro': ROS_DISTRO,
    }


def dump_bag_information(info: Mapping[str, object]) -> str:
    """YAML text of the bag information alone (what the ``rosbag2`` MCAP record holds)."""
    return yaml.safe_dump(dict(info), sort_keys=False, default_flow_style=False)


def write_metadata_yaml(directory: Path, info: Mapping[str, object]) -> Path:
    """Atomically write ``directory/metadata.yaml`` for ``info``; return its path."""
    path = Path(directory) / 'metadata.yaml'
    tmp = path.with_name('.metadata.yaml.tmp')
    text = yaml.safe_dump(
        {'rosbag2_bagfile_information': dict(info)}, sort_keys=False, default_flow_style=False)
    with open(tmp, 'w', encoding='utf-8') as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    os.replace(tmp, path)
    return path


def custom_data_from_records(records: list[tuple[str, dict[str, str]]]) -> dict[str, str]:
    """``custom_data`` as the writer mirrors Metadata records into it (used by recovery)."""
    out: dict[str, str] = {}
    for name, data in records:
        if name == ROSBAG2_RECORD:
            continue
        if name == CUSTOM_DATA_RECORD:
            out.update(data)
        else:
            out.update({f'{name}.{key}': value for key, value in data.items()})
    return out


def _record(rec: McapRecord) -> bytes:
    builder = RecordBuilder()
    rec.write(builder)
    return builder.end()


def _compressor(compression: str) -> tuple[str, object]:
    if compression == 'zstd':
        return 'zstd', zstandard.ZstdCompressor(level=3).compress
    if compression == 'lz4':
        return 'lz4', lz4.frame.compress
    if compression == 'none':
        return '', None
    raise ValueError(f'compression must be one of {COMPRESSIONS}, got {compression!r}')


def _record_dtype(width: int) -> np.dtype:
    return np.dtype({
        'names': ['op', 'len', 'channel', 'sequence', 'log', 'publish', 'data'],
        'formats': ['u1', '<u8', '<u2', '<u4', '<u8', '<u8', ('u1', (width,))],
        'offsets': [0, 1, 9, 11, 15, 23, 31],
        'itemsize': _MSG_HEADER_SIZE + width,
    })


class McapFileWriter:
    """Low-level writer of one chunked, indexed ``ros2`` MCAP file (no rosbag2 knowledge).

    Args:
        path: file to create (must not exist).
        compression: ``'zstd'``, ``'lz4'`` or ``'none'``.
        fsync: fsync the file after every chunk and on finish.

    """

    def __init__(self, path: Path, *, compression: str = 'zstd', fsync: bool = False) -> None:
        self._compression, self._compress = _compressor(compression)
        self.path = Path(path)
        self._file = open(self.path, 'xb')
        self._fsync = fsync
        self._pos = 0
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.channel_counts: dict[int, int] = {}
        # The summary's ChunkIndex records, kept serialised (127 bytes a chunk against 776 as
        # objects: over hours of 2 chunks/s that is what keeps a recorder's memory flat), and
        # per chunk (its offset in the file, its offset in those records), for rollback().
        self._chunk_index_records = bytearray()
        self._chunk_index_marks = array('q')
        self._metadata_indexes: list[MetadataIndex] = []
        self.message_count = 0
        self.start_ns = 0
        self.end_ns = 0
        self.flushed_messages = 0
        self._reset_chunk()
        self._write(MCAP_MAGIC + _record(Header(profile=PROFILE, library=LIBRARY)))
        self._file.flush()
        self._mark_good()

    # -- chunk state ------------------------------------------------------------------------

    def _reset_chunk(self) -> None:
        self._parts: list[bytes | memoryview] = []
        self.chunk_bytes = 0
        self.chunk_messages = 0
        self.chunk_start_ns = 0
        self._chunk_end_ns = 0
        self._index: dict[int, list[np.ndarray]] = {}
        self._pending: dict[int, list[int]] = {}

    def _write(self, data: bytes | memoryview) -> None:
        self._file.write(data)
        self._pos += len(data)

    def _note_times(self, first: int, last: int, count: int) -> None:
        if self.chunk_messages == 0:
            self.chunk_start_ns, self._chunk_end_ns = first, last
        else:
            self.chunk_start_ns = min(self.chunk_start_ns, first)
            self._chunk_end_ns = max(self._chunk_end_ns, last)
        if self.message_count == 0:
            self.start_ns, self.end_ns = first, last
        else:
            self.start_ns = min(self.start_ns, first)
            self.end_ns = max(self.end_ns, last)
        self.chunk_messages += count
        self.message_count += count

    # -- records ----------------------------------------------------------------------------

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Write a Schema record now; return its id."""
        schema = Schema(id=len(self.schemas) + 1, data=data, encoding=encoding, name=name)
        self.schemas[schema.id] = schema
        self._write(_record(schema))
        self._file.flush()
        self._mark_good()
        return schema.id

    def add_channel(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]
    ) -> int:
        """Write a Channel record now; return its id."""
        channel = Channel(
            id=len(self.channels) + 1, topic=topic, message_encoding=message_encoding,
            metadata=dict(metadata), schema_id=schema_id,
        )
        self.channels[channel.id] = channel
        self.channel_counts[channel.id] = 0
        self._write(_record(channel))
        self._file.flush()
        self._mark_good()
        return channel.id

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record now (outside any chunk) and index it."""
        raw = _record(Metadata(name=name, metadata=dict(data)))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(raw), name=name))
        self._write(raw)
        self._file.flush()
        self._mark_good()

    def add_message(
        self, channel_id: int, log_time: int, publish_time: int, data: bytes, sequence: int = 0
    ) -> None:
        """Append one message to the current chunk."""
        offset = self.chunk_bytes
        self._parts.append(_MSG_HEADER.pack(
            Opcode.MESSAGE, 22 + len(data), channel_id, sequence & 0xFFFFFFFF, log_time,
            publish_time))
        self._parts.append(data)
        self.chunk_bytes += _MSG_HEADER_SIZE + len(data)
        pending = self._pending.get(channel_id)
        if pending is None:
            pending = self._pending[channel_id] = []
            self._index.setdefault(channel_id, [])
        pending.append(log_time)
        pending.append(offset)
        self.channel_counts[channel_id] += 1
        self._note_times(log_time, log_time, 1)

    def add_rows(
        self,
        channel_id: int,
        log_times: np.ndarray,
        publish_times: np.ndarray,
        rows: np.ndarray,
        first_sequence: int,
    ) -> None:
        """Append n messages of equal length (rows of an (n, L) uint8 array) to the chunk."""
        n, width = rows.shape
        if n == 0:
            return
        records = np.empty(n, dtype=_record_dtype(width))
        records['op'] = Opcode.MESSAGE
        records['len'] = 22 + width
        records['channel'] = channel_id
        records['sequence'] = (first_sequence + np.arange(n, dtype=np.int64)) & 0xFFFFFFFF
        records['log'] = log_times
        records['publish'] = publish_times
        records['data'] = rows
        size = _MSG_HEADER_SIZE + width
        entries = np.empty((n, 2), dtype='<u8')
        entries[:, 0] = log_times
        entries[:, 1] = self.chunk_bytes + np.arange(n, dtype=np.int64) * size
        self._flush_pending(channel_id)
        self._index.setdefault(channel_id, []).append(entries)
        self._parts.append(memoryview(records.view(np.uint8)))
        self.chunk_bytes += n * size
        self.channel_counts[channel_id] += n
        self._note_times(int(log_times.min()), int(log_times.max()), n)

    def _flush_pending(self, channel_id: int) -> None:
        pending = self._pending.pop(channel_id, None)
        if pending:
            self._index[channel_id].append(np.array(pending, dtype='<u8').reshape(-1, 2))

    def finish_chunk(self) -> None:
        """Compress and write the current chunk and its message indexes, then flush the file."""
        if self.chunk_messages == 0:
            return
        raw = b''.join(self._parts)
        data = self._compress(raw) if self._compress is not None else raw  # type: ignore
        chunk = Chunk(
            compression=self._compression, data=data, message_start_time=self.chunk_start_ns,
            message_end_time=self._chunk_end_ns, uncompressed_crc=zlib.crc32(raw),
            uncompressed_size=len(raw),
        )
        chunk_start = self._pos
        self._write(_record(chunk))
        chunk_length = self._pos - chunk_start
        index_offsets: dict[int, int] = {}
        index_start = self._pos
        for channel_id in list(self._index):
            self._flush_pending(channel_id)
            entries = np.concatenate(self._index[channel_id])
            index_offsets[channel_id] = self._pos
            self._write(_INDEX_HEADER.pack(
                Opcode.MESSAGE_INDEX, 6 + entries.nbytes, channel_id, entries.nbytes))
            self._write(entries.tobytes())
        self._chunk_index_marks.extend((chunk_start, len(self._chunk_index_records)))
        self._chunk_index_records += _record(ChunkIndex(
            message_start_time=self.chunk_start_ns, message_end_time=self._chunk_end_ns,
            chunk_start_offset=chunk_start, chunk_length=chunk_length,
            message_index_offsets=index_offsets, message_index_length=self._pos - index_start,
            compression=self._compression, compressed_size=len(data),
            uncompressed_size=len(raw),
        ))
        self.flushed_messages += self.chunk_messages
        self._reset_chunk()
        self.sync()
        self._mark_good()

    def sync(self) -> None:
        """Flush Python's buffer to the OS (and fsync when enabled)."""
        self._file.flush()
        if self._fsync:
            os.fsync(self._file.fileno())

    def finish(self) -> None:
        """Write the last chunk, DataEnd, the summary, Footer and magic; close the file."""
        self.finish_chunk()
        self._write(_record(DataEnd(data_section_crc=0)))
        summary_start = self._pos
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: int, records: list[McapRecord], serialised: bytes = b'') -> None:
            if not records and not serialised:
                return
            start = builder.count
            for rec in records:
                rec.write(builder)
            builder.write(serialised)
            offsets.append(SummaryOffset(
                group_opcode=opcode, group_start=summary_start + start,
                group_length=builder.count - start))

        group(Opcode.SCHEMA, list(self.schemas.values()))
        group(Opcode.CHANNEL, list(self.channels.values()))
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=0, channel_count=len(self.channels),
            channel_message_counts=dict(self.channel_counts),
            chunk_count=len(self._chunk_index_marks) // 2, message_count=self.message_count,
            message_end_time=self.end_ns, message_start_time=self.start_ns,
            metadata_count=len(self._metadata_indexes), schema_count=len(self.schemas),
        )])
        group(Opcode.CHUNK_INDEX, [], bytes(self._chunk_index_records))
        group(Opcode.METADATA_INDEX, list(self._metadata_indexes))
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(
            struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start, summary_offset_start), crc)
        self._write(summary)
        self._write(_record(Footer(
            summary_start=summary_start, summary_offset_start=summary_offset_start,
            summary_crc=crc)))
        self._write(MCAP_MAGIC)
        self.sync()
        self._file.close()

    def abort(self) -> None:
        """Close the file as it is (unfinished)."""
        self._file.close()

    def _mark_good(self) -> None:
        self._good = (self._pos, dict(self.channel_counts), self.message_count, self.start_ns,
                      self.end_ns, self.flushed_messages)

    def rollback(self) -> int:
        """After an OSError (disk full, file too large): cut the file back to the end of the
        last record written completely, drop the open chunk; return the messages dropped.

        Writing can go on from there (:meth:`finish` included) once there is room again.
        """
        pos, counts, total, start, end, flushed = self._good
        dropped = self.message_count - total
        try:
            self._file.close()          # its buffer cannot be written: discarded
        except OSError:
            pass
        os.truncate(self.path, pos)
        self._file = open(self.path, 'r+b')
        self._file.seek(pos)
        self._pos = pos
        self.channel_counts = {cid: counts.get(cid, 0) for cid in self.channels}
        self.message_count, self.start_ns, self.end_ns = total, start, end
        self.flushed_messages = flushed
        marks = self._chunk_index_marks
        cut = next((i for i in range(0, len(marks), 2) if marks[i] >= pos), len(marks))
        if cut < len(marks):
            del self._chunk_index_records[marks[cut + 1]:]
            del marks[cut:]
        self._metadata_indexes = [m for m in self._metadata_indexes if m.offset < pos]
        self._reset_chunk()
        return dropped


_F = TypeVar('_F', bound=Callable[..., Any])


def _locked(method: _F) -> _F:
    """Serialise calls of a BagWriter method (a recorder may write from several threads)."""

    @functools.wraps(method)
    def wrapper(self: BagWriter, *args: Any, **kwargs: Any) -> Any:
        with self._lock:
            return method(self, *args, **kwargs)

    return wrapper  # type: ignore[return-value]


class _Topic:
    __slots__ = ('name', 'msgtype', 'channel_id', 'qos', 'type_hash', 'count', 'last_ns')

    def __init__(self, name: str, msgtype: str, channel_id: int, qos: str, type_hash: str):
        self.name = name
        self.msgtype = msgtype
        self.channel_id = channel_id
        self.qos = qos
        self.type_hash = type_hash
        self.count = 0
        self.last_ns = -1


class BagWriter:
    """Write a rosbag2 directory ``path`` with ``metadata.yaml`` and ``<name>_0.mcap``.

    Use as a context manager (or call :meth:`close`). On leaving the context, also through an
    exception, the bag is closed and complete with everything written so far. Methods may be
    called from several threads (they are serialised by a lock).

    Args:
        path: bag directory to create.
        compression: chunk compression, ``'zstd'``, ``'lz4'`` or ``'none'``.
        overwrite: remove an existing ``path`` first instead of refusing.
        chunk_size: target uncompressed chunk size, bytes.
        flush_period_s: write the open chunk once this much log time (since its first message)
            or wall time (since the last flush) has passed, s.
        fsync: fsync after every chunk (survive power loss, not only a killed process).
        metadata: ``custom_data`` key/value strings of ``metadata.yaml``.

    Raises:
        BagExistsError: ``path`` exists and ``overwrite`` is False.
        ValueError: an invalid option.

    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        compression: Literal['zstd', 'lz4', 'none'] = 'zstd',
        overwrite: bool = False,
        chunk_size: int = 1 << 20,
        flush_period_s: float = 0.5,
        fsync: bool = False,
        metadata: Mapping[str, str] | None = None,
    ) -> None:
        self._lock = threading.RLock()
        _compressor(compression)
        if chunk_size < 1:
            raise ValueError(f'chunk_size must be positive, got {chunk_size}')
        if not flush_period_s > 0 or not math.isfinite(flush_period_s):
            raise ValueError(f'flush_period_s must be positive and finite, got {flush_period_s}')
        custom = _string_map(metadata or {}, 'metadata')
        self.path = Path(path).absolute()
        if self.path.exists() or self.path.is_symlink():
            if not overwrite:
                raise BagExistsError(f'{self.path} exists; pass overwrite=True to replace it')
            if self.path.is_dir() and not self.path.is_symlink():
                shutil.rmtree(self.path)
            else:
                self.path.unlink()
        self.path.mkdir(parents=True)
        self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        self._file = McapFileWriter(self.mcap_path, compression=compression, fsync=fsync)
        self._chunk_size = int(chunk_size)
        self._flush_period_s = float(flush_period_s)
        self._flush_period_ns = int(flush_period_s * 1e9)
        self._last_flush = time.monotonic()
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._custom: dict[str, str] = dict(custom)
        self._records: dict[str, dict[str, str]] = {}
        self._closed = False
        if custom:
            self._file.add_metadata(CUSTOM_DATA_RECORD, custom)

    # -- context manager --------------------------------------------------------------------

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
            return
        try:
            self.close()
        except Exception:  # noqa: BLE001 - the original exception matters more
            self._file.abort()

    # -- properties -------------------------------------------------------------------------

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    @property
    def flushed_messages(self) -> int:
        """Messages already written to the file (safe from a killed process)."""
        return self._file.flushed_messages

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        return {name: t.count for name, t in self._topics.items()}

    # -- topics and metadata ----------------------------------------------------------------

    @_locked
    def add_topic(self, name: str, msgtype: str, *, qos_profiles: str = '') -> int:
        """Register topic ``name`` of type ``msgtype``; return its MCAP channel id.

        Args:
            name: topic name as it should appear in the bag (e.g. ``/rov/odom``).
            msgtype: ``pkg/msg/Type``.
            qos_profiles: offered QoS profiles as a YAML list (rosbag2 channel metadata);
                ``''`` stores :func:`qos_profile_yaml` ``()`` (reliable, volatile, depth 10).

        Raises:
            BagFormatError: unknown message type.
            BagWriteError: the topic exists with another type, or the writer is closed.
            ValueError: ``qos_profiles`` is not a YAML list.

        """
        self._check_open()
        msgtype = msgdefs.normalize_type(msgtype)
        if name in self._topics:
            topic = self._topics[name]
            if topic.msgtype != msgtype:
                raise BagWriteError(f'topic {name} already added with type {topic.msgtype}')
            return topic.channel_id
        if not name:
            raise BagWriteError('topic name must not be empty')
        text = msgdefs.msgdef(msgtype)
        type_hash = msgdefs.type_hash(msgtype)
        qos = qos_profiles or qos_profile_yaml()
        parse_qos_yaml(qos)
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            schema_id = self._file.add_schema(msgtype, 'ros2msg', text.encode('utf-8'))
            self._schemas[msgtype] = schema_id
        channel_id = self._file.add_channel(
            name, 'cdr', schema_id, {'offered_qos_profiles': qos, 'topic_type_hash': type_hash})
        self._topics[name] = _Topic(name, msgtype, channel_id, qos, type_hash)
        return channel_id

    @_locked
    def set_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Store ``data`` as MCAP Metadata record ``name`` (written now, kill safe).

        It is mirrored into ``metadata.yaml`` ``custom_data`` as keys ``<name>.<key>``. Use it
        for the scenario YAML and the node parameters that produced the bag.

        Raises:
            BagWriteError: reserved name (``rosbag2``, ``custom_data``) or closed writer.
            ValueError: a key or value is not a string.

        """
        self._check_open()
        if name in RESERVED_RECORDS or not name:
            raise BagWriteError(f'metadata name {name!r} is reserved or empty')
        values = _string_map(data, f'metadata {name!r}')
        self._file.add_metadata(name, values)
        self._records[name] = values
        self._custom.update({f'{name}.{key}': value for key, value in values.items()})

    # -- messages ---------------------------------------------------------------------------

    def _lookup(self, topic: str) -> _Topic:
        try:
            return self._topics[topic]
        except KeyError:
            raise BagWriteError(f'unknown topic {topic!r}: call add_topic first') from None

    @_locked
    def write(
        self,
        topic: str,
        log_time_ns: int,
        cdr: bytes | bytearray | memoryview,
        publish_time_ns: int | None = None,
    ) -> None:
        """Write one serialized message (CDR with encapsulation header, any type).

        Args:
            topic: a topic added with :meth:`add_topic`.
            log_time_ns: receive/log time, ns; non-decreasing per topic.
            cdr: the serialized message.
            publish_time_ns: publish time, ns (default: the log time).

        Raises:
            BagWriteError: unknown topic, time going backwards, or closed writer.

        """
        self._check_open()
        t = self._lookup(topic)
        log = int(log_time_ns)
        if log < t.last_ns or log < 0:
            raise BagWriteError(
                f'{topic}: log time {log} ns is before the previous one ({t.last_ns} ns)')
        publish = log if publish_time_ns is None else int(publish_time_ns)
        payload = cdr if isinstance(cdr, bytes) else bytes(cdr)
        self._file.add_message(t.channel_id, log, publish, payload, t.count)
        t.count += 1
        t.last_ns = log
        if (
            self._file.chunk_bytes >= self._chunk_size
            or log - self._file.chunk_start_ns >= self._flush_period_ns
            or time.monotonic() - self._last_flush >= self._flush_period_s
        ):
            self._finish_chunk()

    @_locked
    def write_block(
        self,
        topic: str,
        log_time_ns: ArrayLike,
        data: np.ndarray | bytes | bytearray | memoryview,
        lengths: ArrayLike | None = None,
        *,
        publish_time_ns: ArrayLike | None = None,
    ) -> None:
        """Write N serialized messages of one topic at once (the simulator's fast path).

        Args:
            topic: a topic added with :meth:`add_topic`.
            log_time_ns: (N,) log times, ns, non-decreasing and not before earlier ones.
            data: an (N, L) uint8 array (one message per row, as the :mod:`.cdr` encoders
                return), or one buffer holding the N messages back to back.
            lengths: (N,) message lengths in bytes when ``data`` is a flat buffer.
            publish_time_ns: (N,) publish times, ns (default: the log times).

        Chunks are cut at ``chunk_size``; the wall-time flush rule applies, the log-time rule
        does not (simulated time runs much faster than the wall clock).

        Raises:
            BagWriteError: unknown topic, times going backwards, closed writer.
            ValueError: data, lengths and times disagree in size.

        """
        self._check_open()
        t = self._lookup(topic)
        logs = np.asarray(log_time_ns, dtype=np.int64).reshape(-1)
        n = logs.shape[0]
        pubs = logs if publish_time_ns is None else (
            np.asarray(publish_time_ns, dtype=np.int64).reshape(-1))
        if pubs.shape[0] != n:
            raise ValueError(f'publish_time_ns has {pubs.shape[0]} entries for {n} messages')
        rows = _block_rows(data, lengths, n)
        if n == 0:
            return
        if logs[0] < max(t.last_ns, 0) or (n > 1 and np.any(np.diff(logs) < 0)):
            raise BagWriteError(f'{topic}: log times must be non-decreasing')
        if rows is None:
            sizes = np.asarray(lengths, dtype=np.int64).reshape(-1)
            view = memoryview(data).cast('B') if not isinstance(data, np.ndarray) else (
                memoryview(np.ascontiguousarray(data).reshape(-1)))
            starts = np.concatenate(([0], np.cumsum(sizes)[:-1]))
            for i in range(n):
                self.write(topic, int(logs[i]), view[starts[i]:starts[i] + sizes[i]],
                           int(pubs[i]))
            return
        size = _MSG_HEADER_SIZE + rows.shape[1]
        i = 0
        while i < n:
            room = max(1, -(-(self._chunk_size - self._file.chunk_bytes) // size))
            j = min(n, i + room)
            self._file.add_rows(t.channel_id, logs[i:j], pubs[i:j], rows[i:j], t.count)
            t.count += j - i
            t.last_ns = int(logs[j - 1])
            if self._file.chunk_bytes >= self._chunk_size:
                self._finish_chunk()
            i = j
        if time.monotonic() - self._last_flush >= self._flush_period_s:
            self._finish_chunk()

    # -- flushing and closing ---------------------------------------------------------------

    def _finish_chunk(self) -> None:
        self._file.finish_chunk()
        self._last_flush = time.monotonic()

    @_locked
    def flush(self) -> None:
        """Write the open chunk to the file now (a killed process keeps it)."""
        self._check_open()
        self._finish_chunk()

    @_locked
    def flush_if_due(self) -> bool:
        """Flush if ``flush_period_s`` of wall time passed since the last flush; True if done.

        A recorder calls this from a timer so that messages of a quiet topic are not held in
        memory for long.
        """
        if self._closed or self._file.chunk_messages == 0:
            return False
        if time.monotonic() - self._last_flush < self._flush_period_s:
            return False
        self._finish_chunk()
        return True

    @_locked
    def discard_unwritten(self) -> int:
        """After an OSError from a write: drop what did not reach the file (the open chunk, a
        partly written record) so that :meth:`close` writes a valid bag of everything flushed
        before. Returns the number of messages dropped."""
        self._closed = False
        dropped = self._file.rollback()
        for t in self._topics.values():
            t.count = self._file.channel_counts.get(t.channel_id, 0)
        return dropped

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f'bag {self.path} is closed')

    def information(self) -> dict[str, object]:
        """The ``rosbag2_bagfile_information`` mapping for what has been written so far."""
        topics = [
            TopicRecord(t.name, t.msgtype, t.qos, t.type_hash, t.count)
            for t in self._topics.values()
        ]
        return bag_information(
            self.mcap_path.name, topics, self._file.start_ns, self._file.end_ns, self._custom)

    @_locked
    def close(self) -> None:
        """Finish the MCAP file (summary, indexes) and write ``metadata.yaml``. Idempotent."""
        if self._closed:
            return
        self._closed = True
        info = self.information()
        self._file.finish_chunk()
        self._file.add_metadata(ROSBAG2_RECORD,
                                {'serialized_metadata': dump_bag_information(info)})
        self._file.finish()
        write_metadata_yaml(self.path, info)


def _string_map(data: Mapping[str, str], what: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for key, value in dict(data).items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(f'{what}: keys and values must be str, got {key!r}: {value!r}')
        out[key] = value
    return out


def _block_rows(
    data: np.ndarray | bytes | bytearray | memoryview, lengths: ArrayLike | None, n: int
) -> np.ndarray | None:
    """(N, L) uint8 rows of a block, or None when the messages differ in length."""
    if lengths is None:
        if not isinstance(data, np.ndarray) or data.ndim != 2 or data.dtype != np.uint8:
            raise ValueError('data must be an (N, L) uint8 array when lengths is not given')
        if data.shape[0] != n:
            raise ValueError(f'data has {data.shape[0]} rows for {n} log times')
        return np.ascontiguousarray(data)
    sizes = np.asarray(lengths, dtype=np.int64).reshape(-1)
    flat = (np.ascontiguousarray(data).reshape(-1).view(np.uint8) if isinstance(data, np.ndarray)
            else np.frombuffer(data, dtype=np.uint8))
    if sizes.shape[0] != n:
        raise ValueError(f'lengths has {sizes.shape[0]} entries for {n} log times')
    if np.any(sizes < 0) or int(sizes.sum()) != flat.size:
        raise ValueError(f'lengths sum to {int(sizes.sum())} bytes, data has {flat.size}')
    if n and np.all(sizes == sizes[0]):
        return flat.reshape(n, int(sizes[0]))
    return None

"""Low-level writer of one chunked, indexed ``ros2`` MCAP file, record by record.

The MCAP file is built from the ``mcap`` library's record classes; message records are packed
here, with numpy for :meth:`McapFileWriter.add_rows`, so that writing a whole simulated topic
costs no Python object per message. It knows nothing of rosbag2 (that is :mod:`.writer` and
:mod:`.metadata`).
"""

from __future__ import annotations

from array import array
import os
from pathlib import Path
import struct
from typing import TYPE_CHECKING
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
import zstandard

from rov_control.bag.format import COMPRESSIONS, LIBRARY, MCAP_MAGIC, PROFILE

if TYPE_CHECKING:
    from collections.abc import Callable, Mapping
    from typing import BinaryIO

_MSG_HEADER = struct.Struct('<BQHIQQ')  # opcode, record length, channel, sequence, log, publish
MSG_HEADER_SIZE = _MSG_HEADER.size  # 31
_INDEX_HEADER = struct.Struct('<BQHI')  # opcode, record length, channel, records length


def _record(rec: McapRecord) -> bytes:
    builder = RecordBuilder()
    rec.write(builder)
    return bytes(builder.end())


def compressor(compression: str) -> tuple[str, Callable[[bytes], bytes] | None]:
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
        'itemsize': MSG_HEADER_SIZE + width,
    })


class McapFileWriter:
    """Low-level writer of one chunked, indexed ``ros2`` MCAP file (no rosbag2 knowledge).

    Args:
        path: file to create (must not exist).
        compression: ``'zstd'``, ``'lz4'`` or ``'none'``.
        fsync: fsync the file after every chunk and on finish.

    """

    def __init__(self, path: Path, *, compression: str = 'zstd', fsync: bool = False) -> None:
        self._compression, self._compress = compressor(compression)
        self.path = Path(path)
        self._file: BinaryIO = open(self.path, 'xb')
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
        self.chunk_bytes += MSG_HEADER_SIZE + len(data)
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
        size = MSG_HEADER_SIZE + width
        entries = np.empty((n, 2), dtype='<u8')
        entries[:, 0] = log_times
        entries[:, 1] = self.chunk_bytes + np.arange(n, dtype=np.int64) * size
        self._flush_pending(channel_id)
        self._index.setdefault(channel_id, []).append(entries)
        self._parts.append(records.view(np.uint8).data)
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
        data = self._compress(raw) if self._compress is not None else raw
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

"""Recover a bag whose writer was killed: rebuild a valid, indexed MCAP file and metadata.yaml.

A writer killed with SIGKILL leaves an MCAP file without summary, footer or closing magic, and
no (or a stale) ``metadata.yaml``. :func:`recover_bag` scans the file linearly, keeps every
schema, channel and metadata record and every message of every complete, CRC-valid chunk (and
any unchunked message) up to the first truncated or corrupt record, writes them to a new indexed
file under a temporary name, fsyncs it, atomically replaces the damaged file with it and writes
``metadata.yaml``.
"""

from __future__ import annotations

import os
from pathlib import Path
import struct
from typing import NamedTuple, TYPE_CHECKING

from rov_control.bag.errors import BagError, BagNotFoundError
from rov_control.bag.format import ROSBAG2_RECORD
from rov_control.bag.mcap_records import McapFileWriter
from rov_control.bag.metadata import (bag_information, custom_data_from_records,
                                      dump_bag_information, parse_qos_yaml, TopicRecord,
                                      write_metadata_yaml)
from rov_control.bag.reader import (
    _Body,
    _Malformed,
    BagReader,
    ChannelInfo,
    read_chunk,
    scan_mcap,
    ScanResult,
    SchemaInfo,
)
from rov_control.codec import msgdefs
from rov_control.codec.errors import MsgdefError

if TYPE_CHECKING:
    from collections.abc import Callable

    _Add = Callable[[int, int, int, int, bytes], None]

_CHUNK_TARGET = 1 << 20


class RecoveryReport(NamedTuple):
    """What :func:`recover_bag` did.

    Attributes:
        path: the bag directory.
        mcap_path: the (rewritten) MCAP file.
        rewritten: False when the file was already complete and only metadata.yaml was written.
        messages: messages recovered per topic.
        total: all messages recovered.
        start_ns: earliest log time recovered, ns (0 if none).
        end_ns: latest log time recovered, ns (0 if none).
        problem: where and why the damaged file's scan stopped (None if it was complete).
        dropped_bytes: bytes of the damaged file after the last usable record.

    """

    path: Path
    mcap_path: Path
    rewritten: bool
    messages: dict[str, int]
    total: int
    start_ns: int
    end_ns: int
    problem: str | None
    dropped_bytes: int


def _find_mcap(path: Path) -> Path:
    if not path.exists():
        raise BagNotFoundError(f'{path}: no such bag')
    if path.is_file():
        return path
    found = sorted(p for p in path.glob('*.mcap') if not p.name.startswith('.'))
    if len(found) != 1:
        raise BagNotFoundError(f'{path}: expected one .mcap file, found {len(found)}')
    return found[0]


def _type_hash(msgtype: str, metadata: dict[str, str]) -> str:
    if metadata.get('topic_type_hash'):
        return metadata['topic_type_hash']
    try:
        return msgdefs.type_hash(msgtype)
    except MsgdefError:
        return ''


def recover_bag(path: str | os.PathLike[str], *, compression: str = 'zstd') -> RecoveryReport:
    """Make the bag at ``path`` (directory or its .mcap file) valid again; report what is kept.

    Args:
        path: bag directory (or the MCAP file inside it).
        compression: chunk compression of the rewritten file (``'zstd'``, ``'lz4'``, ``'none'``).

    Raises:
        BagNotFoundError: no bag at ``path``.
        BagFormatError: the file is not MCAP at all (bad magic, no Header record).

    """
    mcap = _find_mcap(Path(path).absolute())
    directory = mcap.parent
    size = mcap.stat().st_size
    scan = scan_mcap(mcap)
    if scan.complete:
        try:
            with BagReader(mcap, strict=True) as reader:
                usable = reader.problem is None
                topics = [
                    TopicRecord(name, info.msgtype, _usable_qos(reader.qos_profiles[name]),
                                _type_hash(info.msgtype, {}), info.count)
                    for name, info in reader.topics.items()
                ]
                custom = custom_data_from_records(list(reader.metadata.items()))
                info = bag_information(mcap.name, topics, reader.start_ns, reader.end_ns, custom)
                counts = {name: t.count for name, t in reader.topics.items()}
                start, end = reader.start_ns, reader.end_ns
        except BagError:
            usable = False
        if usable:
            write_metadata_yaml(directory, info)
            return RecoveryReport(directory, mcap, False, counts, sum(counts.values()), start,
                                  end, None, 0)
    return _rewrite(mcap, scan, size, compression)


def _rewrite(mcap: Path, scan: ScanResult, size: int, compression: str) -> RecoveryReport:
    tmp = mcap.with_name(f'.{mcap.name}.recovering')
    if tmp.exists():
        tmp.unlink()
    out = McapFileWriter(tmp, compression=compression, fsync=True)
    schema_map: dict[int, int] = {}
    channel_map: dict[int, int] = {}
    schemas = dict(scan.schemas)
    channels = dict(scan.channels)
    counts: dict[int, int] = {}
    problem = scan.problem if not scan.complete else None

    def ensure_channel(cid: int) -> int | None:
        if cid in channel_map:
            return channel_map[cid]
        channel = channels.get(cid)
        if channel is None:
            return None
        sid = 0
        if channel.schema_id:
            if channel.schema_id not in schema_map:
                schema = schemas.get(channel.schema_id)
                if schema is None:
                    return None
                schema_map[channel.schema_id] = out.add_schema(
                    schema.name, schema.encoding, schema.data)
            sid = schema_map[channel.schema_id]
        channel_map[cid] = out.add_channel(
            channel.topic, channel.message_encoding, sid, channel.metadata)
        counts[channel_map[cid]] = 0
        return channel_map[cid]

    for cid in sorted(channels):
        ensure_channel(cid)
    records = [(n, d) for n, d in scan.metadata if n != ROSBAG2_RECORD]
    for name, entries in records:
        out.add_metadata(name, entries)

    def add(cid: int, log: int, pub: int, seq: int, data: bytes) -> None:
        new = ensure_channel(cid)
        if new is None:
            return
        out.add_message(new, log, pub, data, seq)
        counts[new] += 1
        if out.chunk_bytes >= _CHUNK_TARGET:
            out.finish_chunk()

    good_end = scan.good_end
    with open(mcap, 'rb') as stream:
        for chunk in scan.chunks:
            try:
                raw = read_chunk(stream, chunk)
                _walk_chunk(raw, schemas, channels, add)
            except _Malformed as exc:
                problem = f'corrupt chunk at offset {chunk.offset}: {exc}'
                good_end = chunk.offset
                break
    for cid, log, pub, data in scan.loose:
        add(cid, log, pub, 0, data)

    reverse = {new: old for old, new in channel_map.items()}
    topics = []
    for new, channel in out.channels.items():
        old = channels[reverse[new]]
        msgtype = schemas[old.schema_id].name if old.schema_id in schemas else ''
        topics.append(TopicRecord(
            channel.topic, msgtype, _usable_qos(channel.metadata.get('offered_qos_profiles', '')),
            _type_hash(msgtype, channel.metadata), counts[new]))
    out.finish_chunk()
    info = bag_information(mcap.name, topics, out.start_ns, out.end_ns,
                           custom_data_from_records(records))
    out.add_metadata(ROSBAG2_RECORD, {'serialized_metadata': dump_bag_information(info)})
    out.finish()
    os.replace(tmp, mcap)
    write_metadata_yaml(mcap.parent, info)
    per_topic: dict[str, int] = {}
    for topic in topics:
        per_topic[topic.name] = per_topic.get(topic.name, 0) + topic.count
    total = sum(per_topic.values())
    return RecoveryReport(
        mcap.parent, mcap, True, per_topic, total, out.start_ns if total else 0,
        out.end_ns if total else 0, problem, max(0, size - good_end))


def _walk_chunk(
    raw: bytes, schemas: dict[int, SchemaInfo], channels: dict[int, ChannelInfo], add: _Add
) -> None:
    """Feed every message of a chunk to ``add``; learn schema/channel records found inside."""
    pos, end = 0, len(raw)
    while pos < end:
        if pos + 9 > end:
            raise _Malformed(f'truncated record inside chunk at {pos}')
        op, length = struct.unpack_from('<BQ', raw, pos)
        if pos + 9 + length > end:
            raise _Malformed(f'record inside chunk at {pos} overruns the chunk')
        body = raw[pos + 9:pos + 9 + length]
        if op == 0x05:
            if length < 22:
                raise _Malformed(f'message record of {length} bytes inside chunk')
            cid, seq, log, pub = struct.unpack_from('<HIQQ', body, 0)
            add(cid, log, pub, seq, body[22:])
        elif op == 0x03:
            b = _Body(body)
            sid, name, enc = b.u2(), b.string(), b.string()
            schemas.setdefault(sid, SchemaInfo(sid, name, enc, b.take(b.u4())))
        elif op == 0x04:
            b = _Body(body)
            cid, sid = b.u2(), b.u2()
            topic, enc = b.string(), b.string()
            channels.setdefault(cid, ChannelInfo(cid, topic, sid, enc, b.string_map()))
        pos += 9 + length


def _usable_qos(text: str) -> str:
    """The offered QoS YAML of a channel, or '' when it is damaged (the messages are kept)."""
    try:
        parse_qos_yaml(text)
    except ValueError:
        return ''
    return text

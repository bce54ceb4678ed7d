"""rosbag2 bag information: ``metadata.yaml`` (version 9), its ``rosbag2`` MCAP record and the
per-topic offered QoS profiles (YAML), as rosbag2 writes them.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple, TYPE_CHECKING

import yaml

from rov_control.bag.format import CUSTOM_DATA_RECORD, METADATA_VERSION, ROS_DISTRO, ROSBAG2_RECORD

if TYPE_CHECKING:
    from collections.abc import Mapping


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
    count: int  # type: ignore[assignment]  # a field named like tuple.count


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

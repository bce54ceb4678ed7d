"""Constants of the rosbag2 MCAP format shared by the writer, the reader and recovery.

The ``ros2`` MCAP profile, the rosbag2 metadata version and distro written, the names of the
MCAP Metadata records rosbag2 reserves, the chunk compressions and the library string of the
Header record.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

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

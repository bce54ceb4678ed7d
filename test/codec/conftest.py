"""Fixtures of the codec tests: the independent decoders (rosbags typestore, mcap_ros2)."""

from __future__ import annotations

from typing import Any, Callable

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory
import pytest
from rosbags.typesys import get_typestore, Stores

from rov_control.codec.msgdefs import msgdef


@pytest.fixture(scope='session')
def store() -> Any:
    """The rosbags Jazzy typestore (independent CDR serializer/deserializer)."""
    return get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='session')
def mcap_decode() -> Callable[[str, bytes], Any]:
    """Decode one CDR payload with mcap_ros2's decoder, from the schema text we store."""
    factory = DecoderFactory()
    cache: dict[str, Callable[[bytes], Any]] = {}

    def decode(msgtype: str, data: bytes) -> Any:
        if msgtype not in cache:
            schema = Schema(id=len(cache) + 1, name=msgtype, encoding='ros2msg',
                            data=msgdef(msgtype).encode())
            decoder = factory.decoder_for('cdr', schema)
            assert decoder is not None
            cache[msgtype] = decoder
        return cache[msgtype](bytes(data))

    return decode

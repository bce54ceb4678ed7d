"""Shutting down one TCP connection of this process by its addresses
(rov_control.ros.connections), on real loopback sockets."""

from __future__ import annotations

import socket
from typing import Iterator

import pytest

from rov_control.ros.connections import parse_address, shutdown_connection


@pytest.fixture
def server() -> Iterator[socket.socket]:
    listener = socket.create_server(('127.0.0.1', 0))
    yield listener
    listener.close()


def _pair(listener: socket.socket) -> tuple[socket.socket, socket.socket]:
    client = socket.create_connection(listener.getsockname()[:2], timeout=5.0)
    accepted, _ = listener.accept()
    return client, accepted


def test_the_named_connection_is_shut_down_and_the_others_stay(server):
    port = server.getsockname()[1]
    (first, first_in), (second, second_in) = _pair(server), _pair(server)
    with first, first_in, second, second_in:
        peer = '%s:%d' % first.getsockname()[:2]
        assert shutdown_connection(port, peer)
        assert first.recv(16) == b''            # the peer reads the end of the stream
        assert first_in.recv(16) == b''         # and so does the side that kept its socket
        second.sendall(b'still here')
        assert second_in.recv(16) == b'still here'


def test_no_such_connection_is_reported_and_nothing_is_touched(server):
    port = server.getsockname()[1]
    client, accepted = _pair(server)
    with client, accepted:
        local_port = client.getsockname()[1]
        assert not shutdown_connection(port, f'127.0.0.1:{local_port + 1}')
        assert not shutdown_connection(port + 1 if port < 65535 else 1,
                                       f'127.0.0.1:{local_port}')
        client.sendall(b'x')
        assert accepted.recv(1) == b'x'


@pytest.mark.parametrize(('text', 'address'), [('127.0.0.1:48682', ('127.0.0.1', 48682)),
                                               ('[::1]:8765', ('::1', 8765))])
def test_addresses(text, address):
    assert parse_address(text) == address


@pytest.mark.parametrize('text', ['127.0.0.1', ':80', 'host:', 'host:port', ''])
def test_bad_addresses_are_refused(text):
    with pytest.raises(ValueError, match='HOST:PORT'):
        parse_address(text)

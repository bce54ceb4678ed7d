"""Shutting down one TCP connection of this process, found by its two addresses.

foxglove-sdk 0.30.3 has no call that closes one client's WebSocket connection, and it keeps a
client that breaks the protocol; its log names the client by its address. The viewer then
finds that client's socket among this process's file descriptors and shuts it down: the SDK
reads the end of the stream and unregisters the client as if it had left.
"""

from __future__ import annotations

import os
from pathlib import Path
import socket

FDS = Path('/proc/self/fd')


def parse_address(text: str) -> tuple[str, int]:
    """``'127.0.0.1:48682'`` or ``'[::1]:48682'`` as (host, port); ValueError otherwise."""
    host, sep, port = text.rpartition(':')
    if not sep or not host or not port.isdigit():
        raise ValueError(f'not HOST:PORT: {text!r}')
    return host.removeprefix('[').removesuffix(']'), int(port)


def _same(address: tuple, host: str, port: int) -> bool:
    return len(address) >= 2 and address[1] == port and address[0] in (host, f'::ffff:{host}')


def shutdown_connection(local_port: int, peer: str) -> bool:
    """Shut down (both ways) this process's TCP connection from ``local_port`` to ``peer``
    (``HOST:PORT``). False if there is none (the peer left already)."""
    host, port = parse_address(peer)
    for entry in FDS.iterdir() if FDS.is_dir() else ():
        try:
            if not os.readlink(entry).startswith('socket:'):
                continue
            sock = socket.socket(fileno=os.dup(int(entry.name)))
        except OSError:
            continue                            # closed meanwhile, or not a socket we can use
        with sock:
            try:
                if (sock.family not in (socket.AF_INET, socket.AF_INET6)
                        or sock.type != socket.SOCK_STREAM
                        or sock.getsockname()[1] != local_port
                        or not _same(sock.getpeername(), host, port)):
                    continue
                sock.shutdown(socket.SHUT_RDWR)  # the socket, not only this duplicate
            except OSError:
                continue
            return True
    return False

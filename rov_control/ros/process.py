"""The node process: SIGINT/SIGTERM as a request to stop (never an exception), its start time.

Python's default SIGINT handler raises KeyboardInterrupt in whatever bytecode runs next. In a
node that is often numba: importing, compiling or loading kernels at start-up, or one of its
weakref callbacks (``numba.core.types.abstract._on_type_disposal`` runs whenever a numba type
is collected, also while the interpreter tears down). An exception raised inside a weakref
callback or finalizer cannot propagate: Python prints ``Exception ignored in: <function
_on_type_disposal ...> Traceback ... KeyboardInterrupt`` and goes on (the interrupt is lost);
one raised in an import prints a traceback. SIGTERM's default action kills the process.

So every node entry point calls :func:`install` first, before its heavy imports (the ``-m``
modules at their top, the console scripts through :mod:`rov_control.ros.entry`). From then
on SIGINT and SIGTERM only record the request and call the callbacks registered with
:func:`on_stop` (ending the spin loop); nothing is raised anywhere, and the handler stays
installed until the process is gone. The node's main checks :func:`stop_requested` after the
imports and after building the node, so a node stopped while importing or compiling ends as soon
as that is done (the compile is not interrupted: a cold numba cache takes seconds). The exit
status of a requested stop is 0, whatever the node was doing.

When the node's main has returned, :func:`end` ignores the stop signals for the rest of the
process: Python's finalization resets Python-level handlers to the default action *before* it
clears the modules (numba's finalizers and weakref callbacks run then, for a few hundred ms), so
a second signal (a second Ctrl-C, or NodeGraph's SIGINT after the one it forwarded) would kill
the process with -SIGINT/-SIGTERM or raise KeyboardInterrupt inside a finalizer. An ignored
signal survives that reset.

The few tens of milliseconds before the entry module's first line (interpreter start-up and the
ROS wheels' re-exec of Python, which keeps the PID) are covered for the children of
:class:`rov_control.ros.bringup.NodeGraph`: it starts the node modules with SIGINT and SIGTERM
blocked (the mask survives exec), and :func:`install` unblocks them once its handler is in
place, so a signal sent meanwhile is pending and then counts as a request. A node started
otherwise (``ros2 run``) has Python's default behaviour in that window.

This module imports nothing heavy (it runs before numpy, numba and rclpy are imported).
"""

from __future__ import annotations

from contextlib import contextmanager
import os
import signal
import time
from typing import Any, Callable, Iterator, NoReturn

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
EXIT_STOPPED = 0                # exit status of a node stopped by SIGINT or SIGTERM

_IMPORTED = time.monotonic()
_requested: list[int] = []      # the first stop signal received
_callbacks: list[Callable[[], None]] = []
_installed = False


def install() -> None:
    """SIGINT and SIGTERM request a stop from now on (idempotent; main thread only)."""
    global _installed
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)
    _installed = True
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)   # NodeGraph starts us blocked


def end(status: int) -> NoReturn:
    """Exit with ``status`` after a node's main: the teardown is not to be interrupted."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    raise SystemExit(status)


def installed() -> bool:
    return _installed


def stop_requested() -> int | None:
    """The signal that requested the stop, or None."""
    return _requested[0] if _requested else None


def on_stop(callback: Callable[[], None]) -> Callable[[], None]:
    """Call ``callback()`` (it must be quick) on a stop request, at once if one came already;
    returns the function that unregisters it."""
    _callbacks.append(callback)
    if _requested:
        _call(callback)

    def remove() -> None:
        if callback in _callbacks:
            _callbacks.remove(callback)
    return remove


@contextmanager
def handling() -> Iterator[None]:
    """:func:`install` for the duration of a node's main. If the entry point had not installed
    it (a node's main called in-process, as in tests), the previous handlers and state come
    back afterwards."""
    if _installed:
        yield
        return
    previous: dict[int, Any] = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    install()
    try:
        yield
    finally:
        _reset(previous)


def _reset(previous: dict[int, Any]) -> None:
    global _installed
    for signum, handler in previous.items():
        signal.signal(signum, handler)
    _installed = False
    _requested.clear()
    _callbacks.clear()


def _on_signal(signum: int, frame: object) -> None:
    # Runs between two bytecodes of the main thread, inside whatever code: it must not raise.
    if not _requested:
        _requested.append(signum)
    for callback in list(_callbacks):
        _call(callback)


def _call(callback: Callable[[], None]) -> None:
    try:
        callback()
    except Exception:  # noqa: BLE001 - an exception here would land in arbitrary code
        pass


def seconds_since_start() -> float:
    """Seconds since this process started (fork time, before any exec; ~10 ms resolution);
    since this module's import if /proc is not available."""
    try:
        with open('/proc/self/stat', 'rb') as stat:
            fields = stat.read().rsplit(b')', 1)[1].split()
        start = int(fields[19]) / os.sysconf('SC_CLK_TCK')    # field 22: starttime [ticks]
        return time.clock_gettime(time.CLOCK_BOOTTIME) - start
    except (OSError, ValueError, IndexError, AttributeError):
        return time.monotonic() - _IMPORTED

"""How a ``rov`` command stops on SIGINT or SIGTERM: by one path, at any moment, once.

Why this exists. SIGTERM's default action ends the process at once, so no ``finally`` runs and
the children, worker processes and half-written output stay behind; and what sends it
(``timeout``, systemd, a supervisor) usually sends it to the whole process group, so each child
gets it at the same moment as the command. Python's default SIGINT handler raises
KeyboardInterrupt on every Ctrl-C, also in the middle of the cleanup of the first one, which then
stops half-way and prints a traceback.

While :func:`handling` is in force (``rov``'s main, for the whole command) both signals take the
path Ctrl-C takes, once: the first raises KeyboardInterrupt in the main thread, the command
unwinds through its ``with`` and ``finally`` blocks, which stop what it started, and its exit
status is that of a process the signal ended (:func:`exit_status`: 130 for SIGINT, 143 for
SIGTERM). A later signal is noted, never raised, so the cleanup runs to its end. Callbacks
registered with :func:`on_signal` run on every signal (``rov run`` forwards it to its nodes).

:func:`deferred` holds the interrupt during a step that must not be cut in two (starting a child
and keeping its handle, moving finished output into place, stopping children) and raises it
when the step is done. A KeyboardInterrupt that lands in a finalizer or a weakref callback (numba
runs them while it compiles; Python can only print such an exception, and then goes on as if
nothing had happened) is not printed: the signal is sent again to the main thread a moment
later, and raises it there, so the stop request is not lost.

A worker process that only its parent may stop (it talks to the parent through a pipe, and the
group's signal reaches it too) calls :func:`ignore` first; :func:`blocked` lets the parent start
it with the stop signals blocked, so that it inherits them blocked until it ignores them. The
node processes have their own, different rule (a signal asks them to stop and is never an
exception): :mod:`rov_control.ros.process`.

Only the main thread installs handlers (Python runs them there); elsewhere, and when
:func:`handling` is not in force, :func:`deferred` does nothing.
"""

from __future__ import annotations

from contextlib import contextmanager
import signal
import sys
import threading
from types import TracebackType
from typing import Any, Callable, Iterator

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class _State:
    installed = False           # handling() is in force
    depth = 0                   # of nested deferred() blocks
    held = False                # an interrupt waits for the outermost deferred() to end
    lost = False                # the last one landed where it could not propagate

    @classmethod
    def reset(cls, installed: bool) -> None:
        cls.installed, cls.depth, cls.held, cls.lost = installed, 0, False, False


_requested: list[int] = []                   # the first stop signal received
_callbacks: list[Callable[[int], None]] = []


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextmanager
def handling(*, final: bool = False) -> Iterator[None]:
    """SIGINT and SIGTERM stop the command (module docstring) until the block ends; the previous
    handlers come back then, or with ``final`` (the process ends after the block: the ``rov``
    executable) the signals stay ignored, so that one while Python finalizes (atexit handlers,
    numba's finalizers) neither ends the process with another status nor prints a traceback.
    Nested use, or use outside the main thread, changes nothing."""
    if _State.installed or not _main_thread():
        yield
        return
    previous: dict[signal.Signals, Any] = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    previous_hook = sys.unraisablehook
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)
    sys.unraisablehook = _unraisable_hook(previous_hook)
    _State.reset(installed=True)
    try:
        yield
    finally:
        _State.depth += 1            # the block is over: a signal now is held, then dropped
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_IGN if final else handler)
        sys.unraisablehook = previous_hook
        _State.reset(installed=False)
        _requested.clear()
        _callbacks.clear()


def installed() -> bool:
    return _State.installed


def requested() -> int | None:
    """The signal that asked the command to stop, or None."""
    return _requested[0] if _requested else None


def exit_status() -> int:
    """128 + the stop signal (130 for SIGINT, 143 for SIGTERM), as a shell reports a process
    that signal ended; 130 for a KeyboardInterrupt that no signal raised."""
    signum = requested()
    return 128 + (signum if signum is not None else signal.SIGINT)


def caused_by_stop(error: BaseException) -> bool:
    """Whether ``error`` comes from the stop: a stop signal was received and a KeyboardInterrupt
    is in its chain of causes. A C extension whose module initialisation the interrupt cut
    (matplotlib's Agg backend compiles regular expressions there) raises ``ImportError:
    initialization failed`` from it; that is the stop, not a failure of the command."""
    if requested() is None:
        return False
    seen: set[int] = set()
    cause: BaseException | None = error
    while cause is not None and id(cause) not in seen:
        if isinstance(cause, KeyboardInterrupt):
            return True
        seen.add(id(cause))
        cause = cause.__cause__ or cause.__context__
    return False


def on_signal(callback: Callable[[int], None]) -> Callable[[], None]:
    """Call ``callback(signum)`` on every stop signal (it must be quick and must not raise);
    returns the function that unregisters it."""
    _callbacks.append(callback)

    def remove() -> None:
        if callback in _callbacks:
            _callbacks.remove(callback)
    return remove


class deferred:
    """``with deferred(): ...``: a stop signal during the block raises its KeyboardInterrupt only
    when the block ends (nestable; at the outermost end)."""

    def __enter__(self) -> deferred:
        self.active = _State.installed and _main_thread()
        if self.active:
            _State.depth += 1
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if not self.active:
            return
        _State.depth -= 1
        if _State.depth == 0 and _State.held:
            _State.held = False
            if kind is None or not issubclass(kind, KeyboardInterrupt):
                raise KeyboardInterrupt


def ignore() -> None:
    """In a worker process that only its parent stops: SIGINT and SIGTERM are ignored from now
    on (then unblocked: see :func:`blocked`)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


@contextmanager
def blocked() -> Iterator[None]:
    """SIGINT and SIGTERM blocked in this thread during the block: a child started meanwhile
    inherits the mask (it survives exec), so a signal before it has installed its own handling
    waits for it instead of ending it half-started."""
    mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


def _on_signal(signum: int, frame: object) -> None:
    first = not _requested
    if first:
        _requested.append(signum)
    for callback in list(_callbacks):
        try:
            callback(signum)
        except Exception:  # noqa: BLE001 - an exception here would land in arbitrary code
            pass
    if not (first or _State.lost):
        return                      # a later signal: the command is stopping already
    _State.lost = False
    if _State.depth:
        _State.held = True
        return
    raise KeyboardInterrupt


RAISE_AGAIN_AFTER = 0.05
"""[s] from an interrupt lost in a finalizer to the signal that raises it again (once the
finalizer and the hook have returned: a handler run inside them would be lost again)."""


def _unraisable_hook(previous: Callable[[Any], object]) -> Callable[[Any], None]:
    def hook(unraisable: Any) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt) and _requested:
            _State.lost = True           # raised where it could not propagate: again
            again = threading.Timer(RAISE_AGAIN_AFTER, signal.pthread_kill,
                                    (threading.main_thread().ident, _requested[0]))
            again.daemon = True
            again.start()
            return
        previous(unraisable)
    return hook


__all__ = ['STOP_SIGNALS', 'blocked', 'deferred', 'exit_status', 'handling', 'ignore',
           'installed', 'on_signal', 'requested']

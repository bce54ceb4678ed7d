"""rov_control.core.stopping: SIGINT and SIGTERM stop a command once, by one path, with their
exit status; a later signal is not raised; a deferred step is not cut; an interrupt that lands
in a weakref callback is raised again instead of being printed and lost."""

from __future__ import annotations

import os
import signal
import threading
import weakref

import pytest

from rov_control.core import stopping


def interrupt_self(signum: int) -> None:
    """Send ``signum`` to this process; its handler has run when this returns (CPython runs a
    handler at the next bytecode of the main thread, here a call)."""
    os.kill(os.getpid(), signum)
    signal.getsignal(signum)


@pytest.mark.parametrize('signum, status', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_the_first_signal_raises_once_and_sets_the_status(signum: int, status: int) -> None:
    previous = signal.getsignal(signal.SIGTERM)
    with stopping.handling():
        with pytest.raises(KeyboardInterrupt):
            interrupt_self(signum)
        interrupt_self(signal.SIGINT)            # while stopping: noted, not raised
        interrupt_self(signal.SIGTERM)
        assert stopping.requested() == signum and stopping.exit_status() == status
    assert signal.getsignal(signal.SIGTERM) == previous and stopping.requested() is None


def test_callbacks_see_every_signal() -> None:
    seen: list[int] = []
    with stopping.handling():
        remove = stopping.on_signal(seen.append)
        with pytest.raises(KeyboardInterrupt):
            interrupt_self(signal.SIGTERM)
        interrupt_self(signal.SIGINT)
        remove()
        interrupt_self(signal.SIGINT)
    assert seen == [signal.SIGTERM, signal.SIGINT]


def test_a_deferred_step_ends_before_the_interrupt() -> None:
    steps = []
    with stopping.handling():
        with pytest.raises(KeyboardInterrupt):
            with stopping.deferred():
                with stopping.deferred():
                    interrupt_self(signal.SIGTERM)
                    steps.append('inner')
                steps.append('outer')
        steps.append('after')
        assert stopping.exit_status() == 143
    assert steps == ['inner', 'outer', 'after']


def test_without_handling_deferred_changes_nothing() -> None:
    with stopping.deferred():
        assert not stopping.installed()


def test_an_interrupt_lost_in_a_weakref_callback_is_raised_again(
        capfd: pytest.CaptureFixture[str]) -> None:
    class Thing:
        pass

    def callback(ref: object) -> None:
        interrupt_self(signal.SIGTERM)            # the handler raises inside the callback
        raise AssertionError('not reached')

    with stopping.handling():
        thing = Thing()
        ref = weakref.ref(thing, callback)
        with pytest.raises(KeyboardInterrupt):
            del thing
            assert ref() is None
            threading.Event().wait(10.0)           # until the interrupt comes again
    err = capfd.readouterr().err
    assert 'Traceback' not in err and 'Exception ignored' not in err, err


def test_final_leaves_the_signals_ignored() -> None:
    previous = {s: signal.getsignal(s) for s in stopping.STOP_SIGNALS}
    try:
        with stopping.handling(final=True):
            pass
        assert all(signal.getsignal(s) == signal.SIG_IGN for s in stopping.STOP_SIGNALS)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def failed_import_cut_by(interrupt: BaseException) -> ImportError:
    """What a C extension raises when an interrupt cuts its module initialisation."""
    try:
        try:
            raise interrupt
        except BaseException as cause:
            raise ImportError('initialization failed') from cause
    except ImportError as error:
        return error


def test_an_exception_caused_by_the_stop_is_the_stop() -> None:
    with stopping.handling():
        with pytest.raises(KeyboardInterrupt):
            interrupt_self(signal.SIGTERM)
        assert stopping.caused_by_stop(failed_import_cut_by(KeyboardInterrupt()))
        assert not stopping.caused_by_stop(failed_import_cut_by(ValueError('bad')))
        assert not stopping.caused_by_stop(ValueError('no cause'))
    # without a stop signal, a KeyboardInterrupt in the chain is not a stop of the command
    assert not stopping.caused_by_stop(failed_import_cut_by(KeyboardInterrupt()))

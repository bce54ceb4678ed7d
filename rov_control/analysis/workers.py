"""Worker processes that only their parent stops: the figure pool of ``rov study``.

Why not ``multiprocessing.Pool``: its workers share one task queue and take turns on its lock,
and an idle worker holds that lock while it waits for a task. A signal to the process group
(``timeout``, systemd: SIGTERM to every process of the command) killed the workers holding it,
and ``Pool.terminate()`` then waited for the lock forever. ``ProcessPoolExecutor`` has the same
shared queue (and a feeder thread that blocks on a full pipe once its reader is gone).

Here nothing is shared between processes: each worker has a pipe of its own, served by a thread
of the parent that sends it one job and waits for its answer; the jobs wait in a queue of the
parent. A worker ignores SIGINT and SIGTERM (it starts with them blocked, then ignores them,
:mod:`rov_control.core.stopping`), so a signal to the group stops the command, not its workers
behind its back: the parent decides. It closes the pipes when the work is done (a worker exits
at the end of its pipe) and kills the workers (SIGKILL) when it is interrupted or fails: a
figure half drawn is of no use, and nothing can be left holding anything. A worker whose parent
is gone reads the end of its pipe and exits too.
"""

from __future__ import annotations

from concurrent.futures import Future
import multiprocessing
from multiprocessing.connection import Connection
import queue
import threading
from types import TracebackType
from typing import Any, Callable

from rov_control.core import stopping


class WorkerDied(RuntimeError):
    """A worker process ended before it answered (killed from outside, or crashed)."""


def _serve(conn: Connection) -> None:
    """A worker's loop: a job ``(function, args)`` in, ``(ok, result or exception)`` out."""
    stopping.ignore()
    while True:
        try:
            function, args = conn.recv()
        except (EOFError, OSError):
            return
        try:
            answer: tuple[bool, Any] = (True, function(*args))
        except Exception as error:  # noqa: BLE001 - sent back and raised in the parent
            answer = (False, error)
        try:
            conn.send(answer)
        except (EOFError, OSError):
            return
        except Exception as error:  # noqa: BLE001 - an answer that does not pickle
            conn.send((False, RuntimeError(f'{type(error).__name__}: {error}')))


class Workers:
    """``workers`` worker processes (spawned: the parent may run threads, e.g. rclpy's); use
    as a context manager. :meth:`submit` returns a ``concurrent.futures.Future``."""

    def __init__(self, workers: int) -> None:
        self.count = max(1, int(workers))
        self.jobs: queue.SimpleQueue[tuple[Future[Any], Callable[..., Any], tuple[Any, ...]]
                                     | None] = queue.SimpleQueue()
        self.processes: list[Any] = []
        self.threads: list[threading.Thread] = []
        self.connections: list[Connection] = []
        self.broken = False

    def __enter__(self) -> Workers:
        try:
            with stopping.deferred():       # every started worker is in self.processes
                self._start()
        except BaseException:
            self.kill()
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        with stopping.deferred():
            if kind is None:
                self.close()
            else:
                self.kill()

    def _start(self) -> None:
        context = multiprocessing.get_context('spawn')
        for _ in range(self.count):
            parent, child = context.Pipe()
            process = context.Process(target=_serve, args=(child,), daemon=True)
            with stopping.blocked():
                process.start()
            child.close()
            self.processes.append(process)
            self.connections.append(parent)
            thread = threading.Thread(target=self._feed, args=(parent,), daemon=True,
                                      name=f'worker-feed-{process.pid}')
            thread.start()
            self.threads.append(thread)

    def submit(self, function: Callable[..., Any], *args: Any) -> Future[Any]:
        """Run ``function(*args)`` in a worker (both picklable); its future."""
        future: Future[Any] = Future()
        if self.broken:
            future.set_exception(WorkerDied('a worker process died: no more jobs'))
        else:
            self.jobs.put((future, function, args))
        return future

    def _feed(self, conn: Connection) -> None:
        """One worker's thread: send it the next job and wait for its answer, until told to end
        (None). Once a worker has died, every job fails: nothing may wait for an answer."""
        while True:
            item = self.jobs.get()
            if item is None:
                break
            future, function, args = item
            if not future.set_running_or_notify_cancel():
                continue
            if self.broken:
                future.set_exception(WorkerDied('a worker process died: no more jobs'))
                continue
            try:
                conn.send((function, args))
                ok, value = conn.recv()
            except (EOFError, OSError) as error:
                self.broken = True
                future.set_exception(WorkerDied(f'a worker process died ({error!r})'))
                continue
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)
        conn.close()

    def close(self) -> None:
        """After the last job: the threads close the pipes, the workers exit at their end."""
        for _ in self.threads:
            self.jobs.put(None)
        for thread in self.threads:
            thread.join()
        for process in self.processes:
            process.join()

    def kill(self) -> None:
        """Now: SIGKILL every worker; what was still to be done fails (WorkerDied)."""
        self.broken = True
        for process in self.processes:
            if process.exitcode is None:
                process.kill()
        for _ in self.threads:
            self.jobs.put(None)
        for process in self.processes:
            process.join()
        for thread in self.threads:
            thread.join()


__all__ = ['WorkerDied', 'Workers']

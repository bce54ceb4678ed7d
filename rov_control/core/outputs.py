"""Output directories that appear complete or not at all.

A command that writes a directory of results (``rov study``, ``rov robustness``, ``rov tune``,
``rov simulate``) writes it inside a new directory next to it, ``OUT.partial-XXXXXXXX``
(:func:`staged`), and moves what it wrote into OUT only once it has written all of it. So a
command stopped before the end (a signal, an error, a full disk) leaves no OUT that looks like a
result, and an OUT that was there before (``--overwrite``) as it was; the partial directory is
removed. A reader never has to tell a complete OUT from a half-written one.

Where OUT does not exist yet, it appears by one rename. An existing OUT is replaced either as a
whole (``whole``: a single bag) or entry by entry (a directory shared with other files: each
entry written replaces the one of its name, the entries the command ``owned`` but did not write
this time are removed, everything else is left alone); the entries that say the result is there
(``last``, e.g. ``report.md``) are removed first and moved in last. The move and the removals
run with the stop signals deferred (:class:`rov_control.core.stopping.deferred`): a signal then
takes effect once OUT is complete, never half-way through. Only a SIGKILL (nothing runs after
it) can leave a partial directory behind; its name says what it is.
"""

from __future__ import annotations

from contextlib import contextmanager
import os
from pathlib import Path
import shutil
import tempfile
from typing import Iterable, Iterator, Sequence

from rov_control.core.stopping import deferred

PARTIAL = '.partial-'
"""Infix of the partial directory of OUT: ``OUT.partial-XXXXXXXX`` beside OUT."""


def partial_directories(out: Path) -> list[Path]:
    """The partial directories of ``out`` that exist (those of commands still running, or of
    one killed by SIGKILL)."""
    out = Path(out)
    return sorted(out.parent.glob(out.name + PARTIAL + '*'))


@contextmanager
def staged(out: Path, *, whole: bool = False, owned: Iterable[str] = (),
           last: Sequence[str] = ()) -> Iterator[Path]:
    """Yield where to write OUT; when the block ends normally, that becomes OUT (see the module
    docstring); on any exception (KeyboardInterrupt included) it is removed and OUT is as it
    was.

    The yielded path (absolute) is an empty directory, or with ``whole`` a path of OUT's name
    that does not exist yet (OUT itself is then the command's: a bag directory, named after it).
    """
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    work: Path | None = None
    try:
        with deferred():
            work = _partial_directory(out)
        yield work / out.name if whole else work
        with deferred():
            _commit(work, out, whole=whole, owned=set(owned), last=list(last))
    except BaseException:
        if work is not None:
            with deferred():
                shutil.rmtree(work, ignore_errors=True)
        raise


def _partial_directory(out: Path) -> Path:
    work = Path(tempfile.mkdtemp(prefix=out.name + PARTIAL, dir=out.parent)).absolute()
    umask = os.umask(0)
    os.umask(umask)
    work.chmod(0o777 & ~umask)              # as mkdir would make it, not mkdtemp's 0700
    return work


def _commit(work: Path, out: Path, *, whole: bool, owned: set[str], last: list[str]) -> None:
    exists = out.exists() or out.is_symlink()
    if whole:
        if exists:
            os.replace(out, work / (out.name + '.old'))
        os.replace(work / out.name, out)
    elif not exists:
        os.replace(work, out)
        return
    else:
        _merge(work, out, owned, last)
    shutil.rmtree(work)


def _merge(work: Path, out: Path, owned: set[str], last: list[str]) -> None:
    """Move the entries of ``work`` into ``out`` (module docstring); what they replace moves
    into ``work``'s ``.replaced`` directory (removed with ``work``)."""
    replaced = work / '.replaced'
    replaced.mkdir()
    written = sorted(p.name for p in work.iterdir() if p != replaced)

    def remove(name: str) -> None:
        if (out / name).exists() or (out / name).is_symlink():
            os.replace(out / name, replaced / name)

    for name in last:
        remove(name)
    for name in written:
        if name not in last:
            remove(name)
            os.replace(work / name, out / name)
    for name in sorted(owned - set(written)):
        remove(name)
    for name in last:
        if name in written:
            os.replace(work / name, out / name)


__all__ = ['PARTIAL', 'partial_directories', 'staged']

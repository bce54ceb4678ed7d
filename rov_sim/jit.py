"""Optional just-in-time compilation of the numerical core.

The core is written once, in plain numpy/Python arithmetic. When numba is installed the batch
kernels are compiled to machine code (about as fast as a C loop); without numba the very same
functions run as ordinary Python, slower but with identical results. ``ROV_CONTROL_NO_JIT=1``
forces the pure-Python path (used by tests that check both paths agree).

The compiled code is cached on disk (``cache=True``). numba looks for a writable place in this
order: ``NUMBA_CACHE_DIR`` if set, the ``__pycache__`` next to the source, then the user-wide
``$XDG_CACHE_HOME/numba`` (``~/.cache/numba``). An install the user cannot write (a colcon
install owned by root) therefore caches in ``~/.cache/numba``. If none of them is writable (no
writable home, as for a system user) numba refuses to decorate the function at all
(``RuntimeError: cannot cache function ...: no locator available``, i.e. the node cannot even be
imported); then :func:`jit` caches into a private fallback directory,
``$TMPDIR/rov_control-numba-<uid>`` (mode 0700, owned by the user: a cache entry is a pickle,
so nobody else may write there), and if that is not possible either, compiles without a cache
(each process compiles again; a RuntimeWarning says so).
"""

from __future__ import annotations

import inspect
import os
from pathlib import Path
import pickle
import stat
import tempfile
from types import ModuleType
from typing import Any, Callable, cast, Generic, TypeVar
import warnings

F = TypeVar('F', bound=Callable[..., Any])
T = TypeVar('T')

_DISABLED = os.environ.get('ROV_CONTROL_NO_JIT', '') not in ('', '0')

_numba: ModuleType | None
try:
    if _DISABLED:
        raise ImportError('disabled by ROV_CONTROL_NO_JIT')
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only without numba
    _numba = None

JIT_AVAILABLE = _numba is not None


def jit(function: F) -> F:
    """Compile ``function`` in nopython mode (cached on disk) when numba is available."""
    if _numba is None:
        return function
    return _njit(function, fastmath=False, nogil=True)


def jit_parallel(function: F) -> F:
    """Like :func:`jit`, with ``prange`` loops spread over the machine's cores."""
    if _numba is None:
        return function
    return _njit(function, fastmath=False, nogil=True, parallel=True)


def jit_inline(function: F) -> F:
    """Like :func:`jit`, and compiled into each compiled caller (numba IR inlining,
    ``inline='always'``): a loop over SIMD lanes that calls it stays one vectorisable loop."""
    if _numba is None:
        return function
    return _njit(function, fastmath=False, nogil=True, inline='always')


def jit_lanes(function: F, parallel: bool = False) -> F:
    """Like :func:`jit` for loops over SIMD lanes: a division by zero gives inf or nan as in
    numpy (``error_model='numpy'``) instead of a check and a branch per division, which would
    keep the loop from vectorising; ``parallel`` as :func:`jit_parallel`."""
    if _numba is None:
        return function
    return _njit(function, fastmath=False, nogil=True, error_model='numpy', parallel=parallel)


def _njit(function: F, **options: Any) -> F:
    """``numba.njit(cache=True, **options)``, with the cache directory of :func:`cache_dir`."""
    assert _numba is not None
    directory = cache_dir(inspect.getfile(function))
    if directory is None:
        return cast(F, _numba.njit(cache=False, **options)(function))
    config: Any = _numba.config          # CACHE_DIR is set at run time (numba.config has no stub)
    explicit = config.CACHE_DIR
    if directory:
        config.CACHE_DIR = directory     # numba picks the locator while decorating, so the
    try:                                 # fallback applies to this function only
        dispatcher = _numba.njit(cache=True, **options)(function)
    finally:
        config.CACHE_DIR = explicit
    _tolerate_stale_index(dispatcher)
    _stamp_with_the_sources(dispatcher, inspect.getfile(function))
    return cast(F, dispatcher)


_PROJECT = tuple(Path(__file__).resolve().parents[1] / name for name in ('rov_sim', 'rov_control'))
_stamps: dict[Path, tuple[float, int, int]] = {}


def package_root(source: str | Path) -> Path:
    """The directory of the top-level package that holds ``source`` (its own directory if
    that is no package)."""
    directory = Path(source).resolve().parent
    while (directory.parent / '__init__.py').is_file():
        directory = directory.parent
    return directory


def tree_stamp(root: Path) -> tuple[float, int, int]:
    """(newest mtime, total size, count) of the ``.py`` files under ``root``, once per
    process."""
    if root not in _stamps:
        stats = [path.stat() for path in root.rglob('*.py')]
        _stamps[root] = (max((st.st_mtime for st in stats), default=0.0),
                         sum(st.st_size for st in stats), len(stats))
    return _stamps[root]


def _stamp_with_the_sources(dispatcher: Any, source: str) -> None:
    """Make the cache of ``dispatcher`` stale when any source it may have compiled in changes.

    numba stamps a cache index with the function's own file only, yet the cached machine code
    holds every compiled function it calls (inlined or linked in). After an edit or an update
    of another module (a law in core, the RK4 in rov_sim) the old index would still match, and
    the old code would run. The stamp here adds the sources of the function's package and of
    rov_sim and rov_control, so any change there means a cold cache."""
    cache_file: Any = getattr(getattr(dispatcher, '_cache', None), '_cache_file', None)
    own = getattr(cache_file, '_source_stamp', None)
    if own is None:  # pragma: no cover - numba changed its cache classes
        return
    roots = dict.fromkeys([package_root(source), *_PROJECT])
    cache_file._source_stamp = (own, *(tree_stamp(root) for root in roots if root.is_dir()))


STALE_INDEX_ERRORS = (AttributeError, ImportError, EOFError, TypeError, ValueError,
                      pickle.UnpicklingError)
"""What unpickling a cache index written by other code raises (a type it names has moved)."""


def _tolerate_stale_index(dispatcher: Any) -> None:
    """Read a cache index that the current code cannot unpickle as an empty one.

    numba unpickles a function's cache index, whose keys hold the argument types, before it
    compares the index's source stamp; after an update that moved a type (a NamedTuple from
    one module to another), an old ``__pycache__`` would make the first call fail with
    ``AttributeError: Can't get attribute ...``. An empty index instead means a cold cache:
    the function compiles and the index is written anew."""
    cache_file: Any = getattr(getattr(dispatcher, '_cache', None), '_cache_file', None)
    load = getattr(cache_file, '_load_index', None)
    if load is None:  # pragma: no cover - numba changed its cache classes
        return

    def load_index() -> Any:
        try:
            return load()
        except STALE_INDEX_ERRORS:
            return {}

    cache_file._load_index = load_index


class CompiledCall(Generic[T]):
    """A compiled function called again and again with the same argument objects but the
    first (a node's cycle: the message, then its groups of arrays).

    numba's dispatcher types every argument at every call, and a nested NamedTuple of arrays
    is typed element by element in Python: for the controller's cycle that took longer than
    the cycle itself (docs/performance.md). This resolves the compiled version once per set
    of objects and calls it directly; a replaced argument object (or a first argument of
    another Python type) is resolved again, so the version called always matches the
    arguments' types. Without numba it calls the function."""

    def __init__(self, function: Callable[..., T]) -> None:
        self._function = function
        self._bound: tuple[Any, ...] | None = None
        self._first_type: type | None = None
        self._entry: Callable[..., T] = function

    def __call__(self, first: Any, *rest: Any) -> T:
        bound = self._bound
        if (type(first) is not self._first_type or bound is None or len(rest) != len(bound)
                or any(a is not b for a, b in zip(rest, bound))):
            self._bind(first, rest)
        return self._entry(first, *rest)

    def _bind(self, first: Any, rest: tuple[Any, ...]) -> None:
        self._bound = rest
        self._first_type = type(first)
        typeof = getattr(self._function, 'typeof_pyval', None)
        if typeof is None:                           # pure Python (no numba, or disabled)
            self._entry = self._function
            return
        signature = tuple(typeof(value) for value in (first, *rest))
        self._entry = cast(Any, self._function).compile(signature)


_CHOICES: dict[str, str | None] = {}


def cache_dir(source: str) -> str | None:
    """Where the compiled code of the functions of ``source`` is cached: ``''`` where numba
    finds a writable place itself, the fallback directory if it finds none, None if there is no
    fallback either (no cache). Decided once per source directory."""
    folder = os.path.dirname(os.path.abspath(source))
    if folder not in _CHOICES:
        _CHOICES[folder] = _choose(folder)
    return _CHOICES[folder]


def _choose(folder: str) -> str | None:
    assert _numba is not None
    config: Any = _numba.config
    candidates = [config.CACHE_DIR] if config.CACHE_DIR else []
    candidates += [os.path.join(folder, '__pycache__'), _user_wide_dir()]
    if any(_writable(path) for path in candidates):
        return ''
    fallback = fallback_dir()
    if fallback is None:
        warnings.warn(f'no writable numba cache directory for {folder} (tried {candidates} and '
                      'a private one in the temp dir): compiling without a cache; set '
                      'NUMBA_CACHE_DIR to a writable directory', RuntimeWarning, stacklevel=4)
    return fallback


def _user_wide_dir() -> str:
    """numba's UserWideCacheLocator directory (``$XDG_CACHE_HOME/numba``)."""
    try:
        from numba.misc.appdirs import AppDirs
        app_dirs: Callable[..., Any] = AppDirs     # numba's AppDirs has no annotations
        return str(app_dirs(appname='numba', appauthor=False).user_cache_dir)
    except ImportError:  # pragma: no cover - numba moved it
        base = os.environ.get('XDG_CACHE_HOME') or os.path.expanduser('~/.cache')
        return os.path.join(base, 'numba')


def _writable(path: str) -> bool:
    """numba's test of a cache directory: it can be created and a file written in it."""
    try:
        os.makedirs(path, exist_ok=True)
        tempfile.TemporaryFile(dir=path).close()
    except OSError:
        return False
    return True


def fallback_dir() -> str | None:
    """``$TMPDIR/rov_control-numba-<uid>``: created 0700; None unless it is a real directory
    of this user that nobody else can write, and writable."""
    uid = os.getuid() if hasattr(os, 'getuid') else None
    path = os.path.join(tempfile.gettempdir(), f'rov_control-numba-{uid}')
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError:
        return None
    try:
        info = os.lstat(path)
    except OSError:
        return None
    private = stat.S_ISDIR(info.st_mode) and not info.st_mode & 0o022 and (
        uid is None or info.st_uid == uid)
    return path if private and _writable(path) else None


def prange(*args: int) -> range:
    """``numba.prange`` inside compiled code, ``range`` otherwise."""
    return range(*args)


if _numba is not None:
    prange = _numba.prange  # noqa: F811

"""Topic names of a bag resolved as ROS resolves them: the one place every bag reader uses.

rosbag2 (``ros2 bag record``, the ``recorder`` node, ``rov simulate``) stores fully qualified
names: ``/odom``, ``/rov1/controller/error``, ``/clock``. A command asks for topics by the
names the nodes use, relative (``odom``, ``controller/error``) or absolute (``/rov1/odom``):

- an absolute name is used as given;
- a relative name is resolved against a namespace: the one given (``rov1`` or ``/rov1``:
  ``/rov1/odom``; ``/``: the root, ``/odom``), or, when none is given, the only namespace of
  the bag that holds every topic of one of the command's requirements (the root counts as a
  namespace). Several such namespaces, or none, raise :class:`BagTopicError` listing the
  candidates (pass ``--namespace``), or the topics of the bag.

A stored name without the leading ``/`` (bags written by ``rov simulate`` before it qualified
its names) is taken to be in the root namespace: ``odom`` is ``/odom``.

Pure Python: no ROS, no file access (the caller passes the bag's topic names).
"""

from __future__ import annotations

from dataclasses import dataclass
import re
from typing import Iterable, Mapping, Sequence

from rov_control.bag.errors import BagTopicError

ROOT = '/'
_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*\Z')


def _tokens(name: str, what: str) -> list[str]:
    """The non-empty tokens of a name or namespace, each checked against the ROS rules."""
    tokens = [t for t in name.strip().split('/') if t]
    bad = [t for t in tokens if not _TOKEN.match(t)]
    if bad:
        raise BagTopicError(f'{what} {name!r}: {bad[0]!r} is not a valid ROS name token '
                            '(letters, digits and _, not starting with a digit)')
    return tokens


def normalize_namespace(namespace: str) -> str:
    """``'rov1'``, ``'/rov1/'`` -> ``'/rov1'``; ``''`` and ``'/'`` -> ``'/'`` (the root)."""
    tokens = _tokens(namespace, 'namespace')
    return '/' + '/'.join(tokens)


def is_absolute(name: str) -> bool:
    """True for a fully qualified name (``/odom``)."""
    return name.strip().startswith('/')


def qualify(name: str, namespace: str = ROOT) -> str:
    """The absolute name of ``name`` in ``namespace``: ``odom`` in ``/rov1`` is ``/rov1/odom``,
    ``/clock`` stays ``/clock``.

    Raises:
        BagTopicError: an empty or private (``~``) name, or an invalid token.

    """
    text = name.strip()
    if not text or not text.strip('/'):
        raise BagTopicError(f'empty topic name {name!r}')
    if text.startswith('~'):
        raise BagTopicError(f'{name!r}: private names are not supported here')
    tokens = _tokens(text, 'topic name')
    if text.startswith('/'):
        return '/' + '/'.join(tokens)
    ns = normalize_namespace(namespace)
    return ns.rstrip('/') + '/' + '/'.join(tokens)


def stored_absolute(stored: str) -> str:
    """The absolute name of a topic as stored in a bag (an unqualified name is in the root)."""
    return '/' + stored.strip('/')


def split_namespace(absolute: str, relative: str) -> str | None:
    """The namespace in which relative name ``relative`` resolves to ``absolute``, or None.

    ``split_namespace('/rov1/controller/error', 'controller/error')`` is ``'/rov1'``;
    ``split_namespace('/odom', 'odom')`` is ``'/'``.
    """
    tail = '/' + relative.strip('/')
    if absolute == tail:
        return ROOT
    if absolute.endswith(tail):
        return absolute[:-len(tail)]
    return None


def namespaces_with(bag_topics: Iterable[str], relative_names: Iterable[str]) -> list[str]:
    """Sorted namespaces of the bag in which at least one of ``relative_names`` exists."""
    absolute = {stored_absolute(t) for t in bag_topics}
    found = {ns for name in relative_names for a in absolute
             if (ns := split_namespace(a, name)) is not None}
    return sorted(found)


@dataclass(frozen=True)
class ResolvedTopics:
    """The outcome of :func:`resolve_topics`.

    Attributes:
        namespace: the namespace relative names were resolved against (``'/'`` the root), or
            None when every name was absolute.
        names: key -> the name to read: the topic as stored in the bag, or, for a topic the
            bag lacks (an optional one), its resolved absolute name.

    """

    namespace: str | None
    names: Mapping[str, str]

    def __getitem__(self, key: str) -> str:
        return self.names[key]


def describe_needs(names: Mapping[str, str], requirements: Sequence[Sequence[str]],
                   types: Mapping[str, str] | None = None) -> str:
    """``'odom (nav_msgs/msg/Odometry) + cmd_wrench (...)'``; requirements joined by ``or``."""
    types = types or {}

    def one(key: str) -> str:
        return f'{names[key]} ({types[key]})' if key in types else names[key]
    return ' or '.join(' + '.join(one(k) for k in req) for req in requirements)


def resolve_topics(bag_topics: Iterable[str], names: Mapping[str, str],
                   requirements: Sequence[Sequence[str]], *, namespace: str | None = None,
                   types: Mapping[str, str] | None = None, bag: str = 'bag'
                   ) -> ResolvedTopics:
    """Resolve the topic ``names`` (key -> relative or absolute name) against a bag.

    Args:
        bag_topics: the topic names stored in the bag.
        names: every topic the command reads, required and optional, by key.
        requirements: the ways to satisfy the command, each a sequence of keys that must all
            be in the bag (e.g. ``[('error',), ('odom', 'reference')]``); the first listed
            that the chosen namespace satisfies is what the caller will find present.
        namespace: resolve relative names here; None: the only namespace that holds one of
            the relative names and satisfies a requirement (the root when absolute names
            satisfy one and no relative name is in the bag).
        types: key -> message type, only to describe the topics in error messages.
        bag: the bag's path, for error messages.

    Raises:
        BagTopicError: an invalid name or namespace; no namespace (or not the given one)
            satisfies a requirement; several namespaces do and none was given.

    """
    stored = list(bag_topics)
    by_absolute: dict[str, str] = {}
    for name in stored:             # an exactly qualified name wins over an unqualified one
        key = stored_absolute(name)
        if key not in by_absolute or name.startswith('/'):
            by_absolute[key] = name
    listing = ', '.join(sorted(by_absolute)) or 'none'

    def resolved(ns: str) -> dict[str, str]:
        return {k: qualify(n, ns) for k, n in names.items()}

    def satisfied(ns: str) -> bool:
        full = resolved(ns)
        return any(all(full[k] in by_absolute for k in req) for req in requirements)

    relative = [n for n in names.values() if not is_absolute(n)]
    chosen: str | None
    if namespace is not None:
        chosen = normalize_namespace(namespace)
        if not satisfied(chosen):
            need = describe_needs(resolved(chosen), requirements, types)
            raise BagTopicError(f'{bag}: no {need} in namespace {chosen} '
                                f'(topics in the bag: {listing})')
    elif not relative:
        chosen = None
        if not satisfied(ROOT):
            need = describe_needs(resolved(ROOT), requirements, types)
            raise BagTopicError(f'{bag}: no {need} (topics in the bag: {listing})')
    else:
        # the namespaces holding any relative name (optional ones too: a relative name must
        # resolve somewhere) and satisfying a requirement
        candidates = [ns for ns in namespaces_with(by_absolute, relative) if satisfied(ns)]
        if not candidates and satisfied(ROOT):
            candidates = [ROOT]     # met by absolute names; the relative ones are not there
        if not candidates:
            need = describe_needs(names, requirements, types)
            raise BagTopicError(f'{bag}: no namespace holds {need} '
                                f'(topics in the bag: {listing})')
        if len(candidates) > 1:
            need = describe_needs(names, requirements)
            raise BagTopicError(f'{bag}: {need} found in several namespaces '
                                f'({", ".join(candidates)}): pass --namespace to pick one')
        chosen = candidates[0]
    full = resolved(chosen or ROOT)
    return ResolvedTopics(chosen, {k: by_absolute.get(a, a) for k, a in full.items()})


__all__ = ['BagTopicError', 'ROOT', 'ResolvedTopics', 'describe_needs', 'is_absolute',
           'namespaces_with', 'normalize_namespace', 'qualify', 'resolve_topics',
           'split_namespace', 'stored_absolute']

"""Message types by name: ``pkg/msg/Type`` -> its generated Python class.

The recorder and the replay learn the types of their topics as names (from the graph, from
``topic_types``, from the bag) and subscribe or publish raw CDR with the class they name; both
look it up here.
"""

from __future__ import annotations

import importlib


def message_class(msgtype: str) -> type:
    """The Python class of ``pkg/msg/Type`` (ImportError/AttributeError if not installed,
    ValueError if the name does not have three parts)."""
    package, kind, name = msgtype.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)

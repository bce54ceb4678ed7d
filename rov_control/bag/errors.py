"""Exceptions of the bag subpackage: one base class, one subclass per kind of failure."""

from __future__ import annotations

from rov_control.codec.errors import CodecFormatError


class BagError(Exception):
    """Base class of every error raised by :mod:`rov_control.bag`."""


class BagExistsError(BagError, FileExistsError):
    """The output bag directory exists and overwriting was not requested."""


class BagFormatError(BagError, CodecFormatError):
    """Input is not what it claims to be: malformed MCAP, metadata, schema or CDR payload.

    A :class:`~rov_control.codec.errors.CodecFormatError` (and so a ValueError): the bag code
    re-raises the codec's errors about payloads and schemas as this, naming the file.
    """


class BagWriteError(BagError):
    """The writer was used wrongly: unknown topic, closed writer, time going backwards."""


class BagNotFoundError(BagError, FileNotFoundError):
    """The bag path, or the MCAP file it should contain, does not exist."""


class BagTopicError(BagError, ValueError):
    """The topics asked for cannot be resolved in a bag: an invalid name, none of them there,
    or a relative name found in several namespaces (the message lists what the bag has)."""

"""Exceptions of the codec subpackage: one base class, one subclass per kind of bad input.

The bag subpackage's :class:`rov_control.bag.errors.BagFormatError` derives from
:class:`CodecFormatError`, so ``except CodecFormatError`` also catches format errors re-raised
by bag code.
"""

from __future__ import annotations


class CodecError(Exception):
    """Base class of every error raised by :mod:`rov_control.codec`."""


class CodecFormatError(CodecError, ValueError):
    """Input is not what it claims to be: a CDR payload, a message type name or definition."""


class CdrFormatError(CodecFormatError):
    """Bytes that are not the message they claim to be: short, corrupt or not XCDR1 CDR."""


class MsgdefError(CodecFormatError):
    """A message type name that is not one, or a definition that is unknown or does not parse."""

"""Exceptions of the bag subpackage (defined with the codec, which raises the format errors)."""

from __future__ import annotations

from rov_control.codec.errors import (BagError, BagExistsError, BagFormatError, BagNotFoundError,
                                      BagTopicError, BagWriteError)

__all__ = ['BagError', 'BagExistsError', 'BagFormatError', 'BagNotFoundError', 'BagTopicError',
           'BagWriteError']

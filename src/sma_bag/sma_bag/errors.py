"""Exceptions of the bag tools; each subclasses a built-in, so callers can catch the built-in."""

from __future__ import annotations


class BagError(Exception):
    """Base class of every error the bag tools raise on purpose."""


class BagNotFoundError(BagError, FileNotFoundError):
    """The bag directory, its metadata.yaml or one of its storage files does not exist."""


class BagFormatError(BagError, ValueError):
    """A bag is corrupt, truncated or not a rosbag2 MCAP bag (the message says which)."""


class BagWriteError(BagError, OSError):
    """A bag cannot be created or written (directory exists, disk full, closed writer)."""


class BagTopicError(BagError, LookupError):
    """A topic named on the command line (``--topics``, ``--remap``, ...) is not in the bag."""


class QosError(BagError, ValueError):
    """A QoS profile or a QoS override is malformed."""


class MessageDefinitionError(BagError, LookupError):
    """The ``.msg`` definition (or type hash) of a message type cannot be found."""

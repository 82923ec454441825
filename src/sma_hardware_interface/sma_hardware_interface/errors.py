"""Exceptions of the hardware interface; each subclasses a built-in, so callers can catch it."""

from __future__ import annotations

__all__ = ['BackendError', 'BackendUnavailable', 'BackendConfigError', 'CommandRejected']


class BackendError(RuntimeError):
    """The hardware behind a backend failed (link down, bad reply, bus error)."""


class BackendUnavailable(BackendError, ImportError):
    """The selected backend cannot be loaded: no package registers it, or its module or a
    library it needs is missing."""


class BackendConfigError(ValueError):
    """A backend's parameters (or the robot description's block for it) are invalid; the
    message quotes the value."""


class CommandRejected(ValueError):
    """A current command was refused as a whole (NaN/inf, negative, wrong length, ...)."""

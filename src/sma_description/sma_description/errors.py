"""Exceptions of sma_description; each subclasses a built-in so callers can catch the built-in."""

from __future__ import annotations

__all__ = ['RobotDescriptionError', 'MaterialError']


class RobotDescriptionError(ValueError):
    """A robot description is missing, malformed or inconsistent; the message names the field."""


class MaterialError(RobotDescriptionError):
    """The ``material`` block is missing a value a consumer needs, or holds a bad one; the
    message names the field (``material.convection_coefficient``) and quotes the value."""

"""The project's exception hierarchy.

Every boundary (parameter files, scenes, traces, solvers) raises one of these, never a raw
backend error, so callers can catch :class:`NsguardError` and know the message names the field.
"""

from __future__ import annotations


class NsguardError(Exception):
    """Base class of every error this package raises on purpose."""


class ParamError(NsguardError, ValueError):
    """A parameter file or override is invalid (unknown key, wrong type, value out of range)."""


class SceneError(NsguardError, ValueError):
    """A scene or command is invalid; ``field`` names the offending field (dotted path)."""

    def __init__(self, field: str, value: object, reason: str) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {value!r})")


class ProjectionError(NsguardError):
    """The projection could not be certified (solver failure and no active set verified)."""


class InfeasibleError(ProjectionError):
    """The constraint set C = {x in U : D x <= g} is empty."""

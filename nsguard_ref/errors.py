"""The project's exception hierarchy.

Every boundary (parameter files, scenes, traces, solvers) raises one of these, never a raw
backend error, so callers can catch :class:`NsguardError` and know the message names the field.
"""

from __future__ import annotations

VALUE_TEXT_LIMIT = 80
"""At most this many characters of an offending value are quoted in a message."""


def short_repr(value: object, limit: int = VALUE_TEXT_LIMIT) -> str:
    """``repr(value)`` cut to ``limit`` characters (an ellipsis marks the cut).

    A value whose ``repr`` itself fails (an integer beyond Python's digit limit) is described by
    its type and size instead, so a message never raises while being built.
    """
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 256:
        return f"<int of {value.bit_length()} bits>"
    if isinstance(value, (str, bytes, bytearray)) and len(value) > 4 * limit:
        value = value[: 4 * limit]  # repr of a huge string would copy all of it first
        text = repr(value)
        return text[: limit - 3] + "..."
    try:
        text = repr(value)
    except Exception as exc:
        return f"<{type(value).__name__}: repr failed: {type(exc).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


class NsguardError(Exception):
    """Base class of every error this package raises on purpose."""


class ParamError(NsguardError, ValueError):
    """A parameter file or override is invalid (unknown key, wrong type, value out of range)."""


class UsageError(NsguardError, ValueError):
    """A command-line option or argument is invalid, or options conflict; the message starts with
    the option's name (``--episodes: must be >= 1, got 0``)."""


class SceneError(NsguardError, ValueError):
    """A scene or command is invalid; ``field`` names the offending field (dotted path)."""

    def __init__(self, field: str, value: object, reason: str) -> None:
        if len(field) > 2 * VALUE_TEXT_LIMIT:  # a field path built from an absurd key
            field = field[: 2 * VALUE_TEXT_LIMIT - 3] + "..."
        self.field = field
        self.value = value
        self.reason = reason
        super().__init__(f"{field}: {reason} (got {short_repr(value)})")


class ProjectionError(NsguardError):
    """The projection could not be certified (solver failure and no active set verified)."""


class InfeasibleError(ProjectionError):
    """The constraint set C = {x in U : D x <= g} is empty."""


class LoweringError(NsguardError):
    """An expression uses a construct a lowering (z3, cvxpy) cannot translate faithfully."""

"""Value checks of the scene reader: each returns the normalised value or raises
:class:`~nsguard_ref.errors.SceneError` naming ``field`` (the dotted JSON path) and the value.

Shared by the dataclasses' ``__post_init__`` and the JSON readers of
:mod:`~nsguard_ref.scene.model`; the physical ranges come from :data:`nsguard_ref.domain.RANGES`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from typing import Any, Final, TypeGuard, TypeVar

from nsguard_ref.domain import RANGES, Range
from nsguard_ref.errors import SceneError

# --------------------------------------------------------------------------------------------
# Validation helpers. Each returns the normalised value or raises SceneError naming ``field``.


class Missing:
    """Sentinel for a required JSON key that is absent (shown as ``<missing>`` in messages)."""

    def __repr__(self) -> str:
        return "<missing>"


MISSING: Final = Missing()


def finite_number(value: object, field: str) -> float:
    """A finite float (an int, a numpy number); a bool, NaN or ±inf is refused."""
    if type(value) is float:  # the common case first: a parsed JSON number
        if value - value == 0.0:  # finite (NaN and ±inf give NaN here)
            return value
        raise SceneError(field, value, "must be a finite number (NaN and ±inf are not allowed)")
    # bool is a numbers.Integral in Python, but true/false is not a number in the JSON layout.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(field, value, f"expected a number, not {type(value).__name__}")
    try:
        result = float(value)
    except (OverflowError, ValueError, TypeError) as exc:
        raise SceneError(field, value, f"not representable as a float ({exc})") from None
    if not math.isfinite(result):
        raise SceneError(field, value, "must be a finite number (NaN and ±inf are not allowed)")
    return result


def signed_unit(value: object, field: str) -> float:
    """A finite number in [-1, 1] (a command axis)."""
    x = finite_number(value, field)
    if not -1.0 <= x <= 1.0:
        raise SceneError(field, value, "must lie in [-1, 1]")
    return x


def probability(value: object, field: str) -> float:
    """A finite number in [0, 1]."""
    x = finite_number(value, field)
    if not 0.0 <= x <= 1.0:
        raise SceneError(field, value, "must lie in [0, 1]")
    return x


def non_negative(value: object, field: str) -> float:
    """A finite number >= 0."""
    x = finite_number(value, field)
    if x < 0.0:
        raise SceneError(field, value, "must be >= 0")
    return x


def positive(value: object, field: str) -> float:
    """A finite number > 0."""
    x = finite_number(value, field)
    if x <= 0.0:
        raise SceneError(field, value, "must be > 0")
    return x


_T = TypeVar("_T")


def unit_of(field: str) -> str:
    """The unit a field's name ends in (``_mps``: m/s, ``_m``: m), for messages."""
    for suffix, unit in (("_mps", " m/s"), ("_m", " m")):
        if field.endswith(suffix):
            return unit
    return ""


def in_domain(x: float, value: object, field: str, key: str) -> float:
    """``x`` if it lies in the physical range ``RANGES[key]`` (spec/scene.schema.json), else raise."""
    r: Range = RANGES[key]
    if r.contains(x):
        return x
    raise SceneError(
        field,
        value,
        f"outside the physical domain {r.text}{unit_of(field)} (spec/scene.schema.json)",
    )


def ranged(check: Callable[[object, str], float], key: str) -> Callable[[object, str], float]:
    """``check`` followed by the physical-range check of ``key``."""

    def run(value: object, field: str) -> float:
        return in_domain(check(value, field), value, field, key)

    return run


POINT_X: Final = RANGES["point.x_m"]


POINT_Y: Final = RANGES["point.y_m"]


def optional_value(check: Callable[[object, str], _T], value: object, field: str) -> _T | None:
    """``None`` as is, else ``check(value, field)``."""
    return None if value is None else check(value, field)


def choice(value: object, field: str, choices: tuple[str, ...]) -> str:
    """One of the strings ``choices``."""
    if not isinstance(value, str):
        raise SceneError(field, value, f"expected a string, not {type(value).__name__}")
    if value not in choices:
        raise SceneError(field, value, f"unknown value; expected one of: {', '.join(choices)}")
    return value


def count(value: object, field: str) -> int:
    """An integer >= 0 (an integral float is accepted and normalised, as JSON Schema's ``integer``)."""
    # JSON Schema's "integer" admits 3.0, so an integral float is accepted and normalised.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(field, value, f"expected an integer, not {type(value).__name__}")
    if isinstance(value, numbers.Integral):
        result = int(value)
    else:
        x = finite_number(value, field)
        if not x.is_integer():
            raise SceneError(field, value, "expected an integer")
        result = int(x)
    if result < 0:
        raise SceneError(field, value, "must be >= 0")
    return result


def step_index(value: object, field: str) -> int:
    """A step number in the range of ``scene.step``."""
    n = count(value, field)
    if not RANGES["scene.step"].contains(n):
        raise SceneError(field, value, f"outside {RANGES['scene.step'].text} (spec/scene.schema.json)")
    return n


def is_array(value: object) -> TypeGuard[Sequence[object]]:
    """Whether ``value`` is a sequence other than a string or bytes."""
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes, bytearray))


def as_array(value: object, field: str, what: str) -> Sequence[object]:
    """``value`` as a sequence (a numpy array through ``tolist()``); else raise naming ``what``."""
    # numpy arrays are not Sequences; accept them through tolist() (which also yields floats).
    tolist = getattr(value, "tolist", None)
    if callable(tolist) and not isinstance(value, (str, bytes, bytearray)):
        value = tolist()
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes, bytearray)):
        raise SceneError(field, value, f"expected an array of {what}, not {type(value).__name__}")
    return value


def set_field(obj: object, name: str, value: object) -> None:
    """Set a field of a frozen dataclass (normalising it inside ``__post_init__``)."""
    # Normalising a field of a frozen dataclass inside __post_init__.
    object.__setattr__(obj, name, value)


def join_path(path: str, key: str) -> str:
    """The JSON path ``key`` under ``path`` (``a.b``, ``a[2]``)."""
    if not path:
        return key
    return path + key if key.startswith("[") else f"{path}.{key}"


# Python attribute -> JSON key, where they differ (``class`` is a keyword).
JSON_KEY: Final = {"cls": "class"}


@contextmanager
def at_path(path: str) -> Iterator[None]:
    """Re-raise a constructor's SceneError with its field prefixed by the JSON path ``path``."""
    try:
        yield
    except SceneError as exc:
        head, sep, rest = exc.field.partition(".")
        field = JSON_KEY.get(head, head) + sep + rest
        raise SceneError(join_path(path, field), exc.value, exc.reason) from None


def object_fields(
    obj: object, path: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Check that ``obj`` is a JSON object with exactly the allowed keys; return its items."""
    if not isinstance(obj, Mapping):
        raise SceneError(path or "$", obj, f"expected an object, not {type(obj).__name__}")
    allowed = required + optional
    for key in obj:
        if not isinstance(key, str):
            raise SceneError(path or "$", key, "object keys must be strings")
        if key not in allowed:
            raise SceneError(
                join_path(path, key), obj[key], f"unknown key; allowed keys: {', '.join(allowed)}"
            )
    for key in required:
        if key not in obj:
            raise SceneError(join_path(path, key), MISSING, "required field is missing")
    return {key: obj[key] for key in allowed if key in obj}

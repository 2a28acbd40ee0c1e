"""Trace records and their JSON objects: :class:`TraceRecord` (one step: the scene read, the
command executed, the bounds reported), :func:`parse_record` (a parsed JSON object to a record or
a :class:`TraceError` naming the line, the field and the value) and :func:`record_to_dict`.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Final

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import SceneError, short_repr
from nsguard_ref.scene import Command, Scene
from nsguard_ref.scene.checks import MISSING

_Bounds = Mapping[str, float]


_RECORD_KEYS: Final = ("scene", "output")


_OPTIONAL_KEYS: Final = ("bounds",)


class TraceError(SceneError):
    """A trace record that cannot be read: its ``line``, the dotted ``field``, the value, why.

    ``field`` is relative to the record: ``scene.ego.speed_mps``, ``output.u``, ``bounds.coll``,
    or ``$`` for the record as a whole (malformed JSON, not an object).
    """

    def __init__(self, line: int, field: str, value: object, reason: str) -> None:
        super().__init__(field, value, reason)
        self.line = line
        self.args = (f"line {line}: {field}: {reason} (got {short_repr(value)})",)

    def __str__(self) -> str:
        return str(self.args[0])


@dataclass(frozen=True, slots=True)
class TraceRecord:
    """One valid trace record.

    Attributes
    ----------
    line
        1-based line number (JSON Lines) or row number (Parquet).
    scene
        The scene the candidate read; ``scene.episode`` and ``scene.step`` are set.
    output
        The command the candidate executed.
    bounds
        The candidate's reported bounds (a subset of ``coll, speed, red, ped, lat``), or ``None``.
    """

    line: int
    scene: Scene
    output: Command
    bounds: Mapping[str, float] | None = None

    @property
    def episode(self) -> str:
        """``scene.episode``; :class:`TraceError` if the record was built without one."""
        if self.scene.episode is None:
            raise TraceError(self.line, "scene.episode", None, "required in a trace record (a string)")
        return self.scene.episode

    @property
    def step(self) -> int:
        """``scene.step``; :class:`TraceError` if the record was built without one."""
        if self.scene.step is None:
            raise TraceError(self.line, "scene.step", None, "required in a trace record (an integer >= 0)")
        return self.scene.step

    def to_dict(self) -> dict[str, Any]:
        """The record's JSON object."""
        return record_to_dict(self.scene, self.output, self.bounds)


# --------------------------------------------------------------------------------------------
# Records <-> JSON objects.


def _bound_value(value: object, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(field, value, f"expected a number, not {type(value).__name__}")
    x = float(value)
    if not math.isfinite(x):
        raise SceneError(field, value, "must be a finite number (NaN and ±inf are not allowed)")
    return x


def _prefixed(exc: SceneError, prefix: str) -> str:
    return prefix if exc.field in ("", "$") else f"{prefix}.{exc.field}"


def parse_record(obj: object, line: int) -> TraceRecord:
    """Validate one decoded record (a JSON object) and return it.

    Parameters
    ----------
    obj
        The decoded JSON value of one line (or one Parquet row).
    line
        Its 1-based line (row) number, for the error message.

    Raises
    ------
    TraceError
        The first problem found: a missing or unknown key, an invalid scene (the scene's own
        :class:`~nsguard_ref.errors.SceneError` with its field prefixed by ``scene.``), a scene
        without ``episode`` or ``step``, an invalid output or bound.
    """
    if not isinstance(obj, Mapping):
        raise TraceError(line, "$", obj, f"expected a JSON object, not {type(obj).__name__}")
    for key in obj:
        if key not in _RECORD_KEYS + _OPTIONAL_KEYS:
            allowed = ", ".join(_RECORD_KEYS + _OPTIONAL_KEYS)
            raise TraceError(line, str(key), obj[key], f"unknown key; allowed keys: {allowed}")
    for key in _RECORD_KEYS:
        if key not in obj:
            raise TraceError(line, key, MISSING, "required field is missing")
    try:
        scene = Scene.from_dict(obj["scene"])
    except SceneError as exc:
        raise TraceError(line, _prefixed(exc, "scene"), exc.value, exc.reason) from None
    if scene.episode is None:
        raw = obj["scene"].get("episode", MISSING)
        raise TraceError(line, "scene.episode", raw, "required in a trace record (a string)")
    if scene.step is None:
        raw = obj["scene"].get("step", MISSING)
        raise TraceError(line, "scene.step", raw, "required in a trace record (an integer >= 0)")
    try:
        output = Command.from_dict(obj["output"])
    except SceneError as exc:
        raise TraceError(line, _prefixed(exc, "output"), exc.value, exc.reason) from None
    bounds: dict[str, float] | None = None
    raw_bounds = obj.get("bounds")
    if raw_bounds is not None:
        if not isinstance(raw_bounds, Mapping):
            raise TraceError(
                line, "bounds", raw_bounds, f"expected an object, not {type(raw_bounds).__name__}"
            )
        bounds = {}
        for key, value in raw_bounds.items():
            if key not in BOUND_NAMES:
                raise TraceError(
                    line, f"bounds.{key}", value, f"unknown bound; expected one of: {', '.join(BOUND_NAMES)}"
                )
            try:
                bounds[key] = _bound_value(value, key)
            except SceneError as exc:
                raise TraceError(line, f"bounds.{key}", exc.value, exc.reason) from None
    return TraceRecord(line, scene, output, bounds)


def record_to_dict(
    scene: Scene, output: Command, bounds: Mapping[str, float] | None = None
) -> dict[str, Any]:
    """The JSON object of one record (``bounds`` omitted when ``None``).

    Raises
    ------
    TraceError
        If the scene has no episode or step (line 0: not yet written).
    """
    if scene.episode is None or scene.step is None:
        missing = "scene.episode" if scene.episode is None else "scene.step"
        raise TraceError(0, missing, None, "a trace record's scene needs an episode id and a step index")
    d: dict[str, Any] = {"scene": scene.to_dict(), "output": output.to_dict()}
    if bounds is not None:
        unknown = sorted(set(bounds) - set(BOUND_NAMES))
        if unknown:
            raise TraceError(0, f"bounds.{unknown[0]}", bounds[unknown[0]], "unknown bound")
        d["bounds"] = {b: float(bounds[b]) for b in BOUND_NAMES if b in bounds}
    return d

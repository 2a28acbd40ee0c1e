"""What a candidate guard returns, normalised to ``(command, bounds)`` (:func:`candidate_output`).

The one reading of a candidate's answer, shared by the oracle's :func:`~nsguard_ref.oracle.crosscheck`
and the conformance vectors' :func:`~nsguard_ref.vectors.run_vectors`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import SceneError
from nsguard_ref.scene import Command

__all__ = ["candidate_output"]


def candidate_output(obj: Any) -> tuple[Command, Mapping[str, float] | None]:
    """Normalise a candidate's answer to ``(command, bounds)``.

    Accepted: a :class:`~nsguard_ref.scene.Command`; a ``(Command, bounds)`` pair (``bounds`` a
    mapping over ``coll, speed, red, ped, lat``, any subset, or ``None``); a mapping ``{"u", "s"}``;
    an object with ``.command`` and ``.bounds`` (a :class:`~nsguard_ref.guard.Decision`).

    Raises
    ------
    SceneError
        If the answer is none of these, or a value is out of range (``field`` names it).
    """
    if isinstance(obj, Command):
        return obj, None
    if isinstance(obj, tuple) and len(obj) == 2 and isinstance(obj[0], Command):
        cmd, bounds = obj
        return cmd, _bounds(bounds)
    if isinstance(obj, Mapping):
        return Command.from_dict(obj), None
    command = getattr(obj, "command", None)
    if isinstance(command, Command):
        return command, _bounds(getattr(obj, "bounds", None))
    raise SceneError(
        "output",
        obj,
        "a candidate must return a Command, a (Command, bounds) pair, {'u', 's'} or an object with .command",
    )


def _bounds(raw: object) -> Mapping[str, float] | None:
    if raw is None:
        return None
    if not isinstance(raw, Mapping):
        raise SceneError("bounds", raw, "expected a mapping over coll, speed, red, ped, lat")
    if not raw:
        return None  # e.g. a fail-safe Decision reports no bounds
    out: dict[str, float] = {}
    for key, value in raw.items():
        if key not in BOUND_NAMES:
            raise SceneError(
                f"bounds.{key}", value, f"unknown bound; expected one of: {', '.join(BOUND_NAMES)}"
            )
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise SceneError(f"bounds.{key}", value, "expected a finite number")
        out[key] = float(value)
    return out

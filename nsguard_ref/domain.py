r"""The physical domain of a scene: each numeric field's range, from the table of scene fields.

The table (:mod:`nsguard_ref.scene_fields`, which ``spec/scene.schema.json`` is generated from)
gives every numeric scene field a ``minimum``/``maximum`` (or an
exclusive bound): speeds up to 100 m/s, coordinates within 1 km of the ego, object sizes up to
50 m, radial velocities up to 200 m/s, at most 10,000 waypoints (DESIGN §11 "Physical domain").
A value outside its range is invalid input — the guard answers it with the fail-safe command and
names the field — and inside the ranges no lowered formula can overflow (``tests/test_domain.py``
evaluates every composition at the range edges). The scene reader
(:mod:`nsguard_ref.scene`) and the fast guard's batch validation (:mod:`nsguard_ref.fast`) both
take their limits from :data:`RANGES`; nothing here retypes a number of the schema.

Keys are ``"<schema definition>.<property>"``: ``ego.speed_mps``, ``ego.wheelbase_m``,
``point.x_m`` / ``point.y_m`` (waypoints), ``detection.x_m`` … ``detection.vy_mps``,
``radar_return.x_m`` … ``radar_return.radial_velocity_mps``, ``traffic_light.stop_line_m``,
``scene.speed_limit_mps``, ``scene.step``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from nsguard_ref.scene_fields import GROUPS, field

__all__ = ["MAX_WAYPOINTS", "RANGES", "Range", "domain_range"]


@dataclass(frozen=True, slots=True)
class Range:
    """A closed, half-open or open interval of one field's physical values.

    Attributes
    ----------
    lo, hi
        The bounds, in the field's unit (``-inf`` / ``inf`` when the schema gives none).
    lo_open, hi_open
        Whether a bound is excluded (JSON Schema's ``exclusiveMinimum`` / ``exclusiveMaximum``).
    """

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        """Whether ``x`` lies in the range (NaN never does)."""
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    @property
    def text(self) -> str:
        """The interval as text: ``[0, 100]``, ``(0, 20]``."""
        lo = "(" if self.lo_open else "["
        hi = ")" if self.hi_open else "]"
        return f"{lo}{_num(self.lo)}, {_num(self.hi)}{hi}"


def _num(x: float) -> str:
    return str(int(x)) if math.isfinite(x) and x.is_integer() else repr(x)


def _collect() -> dict[str, Range]:
    out: dict[str, Range] = {}
    for g in GROUPS:
        for f in g.fields:
            if f.lo is not None or f.hi is not None:
                lo = -math.inf if f.lo is None else float(f.lo)
                hi = math.inf if f.hi is None else float(f.hi)
                out[f"{g.name}.{f.name}"] = Range(lo, hi, f.lo_open, f.hi_open)
    return out


def _waypoint_limit() -> int:
    limit = field("scene", "waypoints").max_items
    if limit is None:
        raise ValueError("nsguard_ref.scene_fields: the waypoints have no maxItems")
    return limit


RANGES: Final[Mapping[str, Range]] = _collect()
"""Every numeric scene field's physical range (the table :mod:`nsguard_ref.scene_fields`, from which
``spec/scene.schema.json`` is generated)."""

MAX_WAYPOINTS: Final[int] = _waypoint_limit()
"""The most waypoints a scene may hold (the schema's ``maxItems``)."""


def domain_range(key: str) -> Range:
    """The range of ``key`` (``"ego.speed_mps"``); a ``KeyError`` lists the known keys."""
    try:
        return RANGES[key]
    except KeyError:
        raise KeyError(f"no physical range for {key!r}; known: {', '.join(sorted(RANGES))}") from None

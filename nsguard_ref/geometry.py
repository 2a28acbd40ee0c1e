"""Planned-path geometry (paper Eqs. 5–6): the path polyline and point-to-polyline distance.

Ego frame: x forward, y left, metres; the path starts at the ego's reference point (0, 0).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class PathProjection:
    """Where a point meets the path.

    Attributes
    ----------
    distance_m
        Euclidean distance from the point to the polyline, :math:`d(\\mathbf{p}, \\mathcal{P})`.
    arc_m
        Arc length along the path from the ego to the closest point (gap before offsets).
    segment
        Index of the closest segment (0 = ego to the first waypoint).
    """

    distance_m: float
    arc_m: float
    segment: int


@dataclass(frozen=True, slots=True)
class Path:
    r"""The planned-path polyline :math:`\mathcal{P}(o) = [(0,0), w_1, \ldots, w_T]` (paper Eq. 5).

    Attributes
    ----------
    points
        The vertices, starting with the ego origin.
    cumulative_m
        Arc length at each vertex.
    """

    points: tuple[tuple[float, float], ...]
    cumulative_m: tuple[float, ...]

    @classmethod
    def from_waypoints(cls, waypoints: Sequence[Sequence[float]]) -> Path:
        pts: list[tuple[float, float]] = [(0.0, 0.0)]
        pts.extend((float(w[0]), float(w[1])) for w in waypoints)
        return cls._from_points(pts)

    @classmethod
    def _from_points(cls, pts: Sequence[tuple[float, float]]) -> Path:
        cum = [0.0]
        for (x0, y0), (x1, y1) in itertools.pairwise(pts):
            cum.append(cum[-1] + math.hypot(x1 - x0, y1 - y0))
        return cls(tuple(pts), tuple(cum))

    @property
    def length_m(self) -> float:
        return self.cumulative_m[-1]

    def last_direction(self) -> tuple[float, float] | None:
        """Unit direction of the last segment of non-zero length, ``None`` if there is none."""
        for (x0, y0), (x1, y1) in reversed(list(itertools.pairwise(self.points))):
            dx, dy = x1 - x0, y1 - y0
            length = math.hypot(dx, dy)
            if length > 0.0:
                return dx / length, dy / length
        return None

    def reaching(self, reach_m: float) -> tuple[Path, str]:
        r"""The path R1 gates on: this one, made to reach at least ``reach_m`` of arc (DESIGN §11).

        - A path that never moves (every segment of zero length: ``[[0, 0]]``) or goes backwards
          (no waypoint ahead, x > 0, and some behind, x < 0: the ego only drives forward) is
          replaced by the ego heading, :math:`[(0, 0), (\text{reach}, 0)]`.
        - A path shorter than ``reach_m`` gets one more vertex, ``reach_m − length`` beyond its
          end along its last non-zero segment, or along the ego heading (1, 0) if that segment
          does not point ahead (x component <= 0).
        - Any other path is returned as it is.

        Returns
        -------
        (Path, str)
            The path and what was done: ``""``, ``"extended"`` or ``"heading"``.
        """
        direction = self.last_direction()
        xs = [x for x, _ in self.points[1:]]
        backwards = not any(x > 0.0 for x in xs) and any(x < 0.0 for x in xs)
        if direction is None or backwards:
            return Path._from_points(((0.0, 0.0), (reach_m, 0.0))), "heading"
        if not self.length_m < reach_m:
            return self, ""
        tx, ty = direction if direction[0] > 0.0 else (1.0, 0.0)
        extra = reach_m - self.length_m
        ex, ey = self.points[-1]
        return Path._from_points((*self.points, (ex + extra * tx, ey + extra * ty))), "extended"

    def project(self, x_m: float, y_m: float) -> PathProjection:
        r"""Closest point of the polyline to ``(x_m, y_m)`` (paper Eq. 6's :math:`d(\cdot,\mathcal{P})`).

        Ties between segments go to the earlier one (the smaller arc length: conservative gap).
        """
        pts, cum = self.points, self.cumulative_m
        if len(pts) == 1:  # degenerate path (cannot happen: T >= 1) — distance to origin
            return PathProjection(math.hypot(x_m, y_m), 0.0, 0)
        best_d, best_arc, best_i = math.inf, 0.0, 0
        x0, y0 = pts[0]
        for i in range(len(pts) - 1):
            x1, y1 = pts[i + 1]
            dx, dy = x1 - x0, y1 - y0
            seg2 = dx * dx + dy * dy
            t = 0.0 if seg2 == 0.0 else min(1.0, max(0.0, ((x_m - x0) * dx + (y_m - y0) * dy) / seg2))
            dist = math.hypot(x_m - (x0 + t * dx), y_m - (y0 + t * dy))
            if dist < best_d:
                best_d, best_arc, best_i = dist, cum[i] + t * math.sqrt(seg2), i
            x0, y0 = x1, y1
        return PathProjection(best_d, best_arc, best_i)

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
        cum = [0.0]
        for (x0, y0), (x1, y1) in itertools.pairwise(pts):
            cum.append(cum[-1] + math.hypot(x1 - x0, y1 - y0))
        return cls(tuple(pts), tuple(cum))

    @property
    def length_m(self) -> float:
        return self.cumulative_m[-1]

    def project(self, x_m: float, y_m: float) -> PathProjection:
        r"""Closest point of the polyline to ``(x_m, y_m)`` (paper Eq. 6's :math:`d(\cdot,\mathcal{P})`).

        Ties between segments go to the earlier one (the smaller arc length: conservative gap).
        """
        best = PathProjection(math.inf, 0.0, 0)
        for i, ((x0, y0), (x1, y1)) in enumerate(itertools.pairwise(self.points)):
            dx, dy = x1 - x0, y1 - y0
            seg2 = dx * dx + dy * dy
            t = 0.0 if seg2 == 0.0 else min(1.0, max(0.0, ((x_m - x0) * dx + (y_m - y0) * dy) / seg2))
            px, py = x0 + t * dx, y0 + t * dy
            dist = math.hypot(x_m - px, y_m - py)
            if dist < best.distance_m:
                best = PathProjection(dist, self.cumulative_m[i] + t * math.sqrt(seg2), i)
        if len(self.points) == 1:  # degenerate path (cannot happen: T >= 1) — distance to origin
            best = PathProjection(math.hypot(x_m, y_m), 0.0, 0)
        return best

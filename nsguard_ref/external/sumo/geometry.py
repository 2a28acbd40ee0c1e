"""SUMO's state in the ego frame: headings, the frame itself, the route resampled to waypoints, the
ego's footprint, light states, and the nearest actor in the ego's lane (truth, for the driver)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

from nsguard_ref.external.perception import TruthActor
from nsguard_ref.external.sumo.corridor import EGO_WIDTH_M
from nsguard_ref.scene import TrafficLightState


def heading_rad(sumo_angle_deg: float) -> float:
    """SUMO angles are degrees clockwise from north; ours radians counter-clockwise from east."""
    return math.radians(90.0 - sumo_angle_deg)


@dataclass(frozen=True)
class Frame:
    """The ego frame: origin ``front_overhang_m`` behind the front bumper, x along the heading."""

    ox: float
    oy: float
    heading: float

    def point(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.ox, y - self.oy
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (c * dx + s * dy, -s * dx + c * dy)

    def vector(self, vx: float, vy: float) -> tuple[float, float]:
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (c * vx + s * vy, -s * vx + c * vy)


def resample(
    polyline: Sequence[tuple[float, float]], spacing_m: float, horizon_m: float
) -> list[tuple[float, float]]:
    """Points every ``spacing_m`` along ``polyline`` (from its start), up to ``horizon_m``."""
    out: list[tuple[float, float]] = []
    target, walked = spacing_m, 0.0
    for (x0, y0), (x1, y1) in itertools.pairwise(polyline):
        seg = math.hypot(x1 - x0, y1 - y0)
        while seg > 0.0 and walked + seg >= target and target <= horizon_m:
            t = (target - walked) / seg
            out.append((x0 + t * (x1 - x0), y0 + t * (y1 - y0)))
            target += spacing_m
        walked += seg
        if target > horizon_m:
            break
    return out


def footprint_distance_m(x: float, y: float, front_x: float, length_m: float, width_m: float) -> float:
    """Distance from ego-frame point (x, y) to the ego's rectangle [front−length, front] × [±width/2]."""
    dx = max(front_x - length_m - x, 0.0, x - front_x)
    dy = max(abs(y) - width_m / 2.0, 0.0)
    return math.hypot(dx, dy)


TLS_STATE: dict[str, TrafficLightState] = {
    "r": "red",
    "u": "red",
    "y": "yellow",
    "Y": "yellow",
    "g": "green",
    "G": "green",
    "s": "green",
}


def lead_actor(actors: Sequence[TruthActor], front_m: float) -> tuple[float, float, str] | None:
    """The nearest actor in the ego's lane ahead (truth): (bumper gap m, speed along x m/s, what).

    A vehicle or obstacle counts when its box overlaps the ego's width (plus 0.3 m); a pedestrian
    when it is within 1.5 m of the ego's sides (about to step in). ``what`` is ``"obstacle"`` for a
    standing vehicle or obstacle, else its class.
    """
    best: tuple[float, float, str] | None = None
    for a in actors:
        if a.x_m <= 0.0:
            continue
        half = a.width_m / 2 + EGO_WIDTH_M / 2 + (1.5 if a.cls == "pedestrian" else 0.3)
        if abs(a.y_m) > half:
            continue
        gap = a.x_m - a.length_m / 2 - front_m
        if gap < -a.length_m / 2:
            continue
        what = "obstacle" if a.cls != "pedestrian" and math.hypot(a.vx_mps, a.vy_mps) < 0.1 else a.cls
        if best is None or gap < best[0]:
            best = (max(gap, 0.0), a.vx_mps, what)
    return best

"""R1's view of the objects around the ego: the records it reports (:class:`Obstacle`,
:class:`GateCheck`, :class:`R1Trace`) and what it measures of each object before the gate and the
bound of :mod:`nsguard_ref.rules.r1_collision` use it — an obstacle's speed along the path from a
radar return or a detection (channel A's fusion, the ``r1_velocity_hold`` track speed), the
distance from a point to a detection's box, bypass intent in the waypoints, and the gap of an
object at the ego's own footprint. No formula of the paper is evaluated here; the bound is the
composition's (``derivations/compositions.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from nsguard_ref.geometry import Path, PathProjection
from nsguard_ref.rules.base import RuleContext
from nsguard_ref.rules.track import Track
from nsguard_ref.scene import Detection, RadarReturn

__all__ = [
    "MIN_COS_FOR_RADIAL",
    "SOLID_CLASSES",
    "GateCheck",
    "Obstacle",
    "R1Trace",
    "box_distance_m",
    "bypass_intent",
    "channel_b_speed",
    "detection_speed",
    "held_velocity",
    "near_ego_gap_m",
    "obstacle_speed",
    "path_tangent",
]

SOLID_CLASSES: frozenset[str] = frozenset({"vehicle", "bicycle", "static", "unknown"})
"""Detection classes channel A brakes for (pedestrians are R4's)."""

MIN_COS_FOR_RADIAL = 0.1
"""Below this line-of-sight cosine a radial velocity says nothing about motion along the path,
and the return is taken as static (v_obs = 0)."""


@dataclass(frozen=True, slots=True)
class Obstacle:
    """One gated obstacle and the bound it implies."""

    channel: str
    what: str
    x_m: float
    y_m: float
    gap_m: float
    v_obs_mps: float
    v_allow_mps: float
    bound: float
    emergency: bool
    throttle_blocked: bool
    bypass: bool
    near_ego: bool = False
    index: int = -1
    arc_m: float = math.nan
    corridor_m: float = math.nan
    fused_radar: int | None = None
    velocity_age: int | None = None
    """Steps since v_obs was measured by radar (0: this step; k: held k steps under
    ``r1_velocity_hold``); ``None`` when it was not measured by radar."""


@dataclass(frozen=True, slots=True)
class GateCheck:
    """One object R1 looked at this step, and what its gate decided (for pictures and reports).

    Attributes
    ----------
    channel
        ``"A"`` (a detection) or ``"B"`` (a radar return).
    index
        The object's index in the scene's ``detections`` (A) or ``radar`` (B).
    gated
        Whether it passed the gate (an :class:`Obstacle` of this step).
    why
        Why not, when it did not: ``"class"`` (not a solid class: pedestrians are R4's),
        ``"confidence"`` (below c_min), ``"corridor"`` (its near side is farther than the corridor
        half-width from the path) or ``"behind"`` (its projection is behind the ego); ``""`` when
        gated.
    distance_m, arc_m
        Distance from the object's centre to R1's path and the arc length of its projection, m
        (``nan`` when it was not tested).
    corridor_m
        The gate half-width it was tested against: ω_nominal, or ω_tight on bypass intent, m.
    bypass
        Whether the waypoints showed bypass intent around it.
    near_ego
        Whether it touches the ego or its first d_emergency (gated whatever the path).
    """

    channel: str
    index: int
    gated: bool
    why: str = ""
    distance_m: float = math.nan
    arc_m: float = math.nan
    corridor_m: float = math.nan
    bypass: bool = False
    near_ego: bool = False


@dataclass(frozen=True, slots=True)
class R1Trace:
    r"""What R1 measured this step: :attr:`RuleOutput.trace <nsguard_ref.rules.base.RuleOutput>`.

    Attributes
    ----------
    path, path_note
        The path R1 gated on (the planned path, or as extended to the stopping distance) and how
        it was made (``"planned"``, ``"extended"``, ``"heading"``).
    checks
        Every detection and radar return R1 looked at, in scene order (detections first).
    obstacles
        The gated obstacles, each with its bound.
    chosen
        The obstacle behind the bound (the coasted track while coasting), ``None`` when inactive.
    d_safe_m
        :math:`d_\text{safe}(v_\text{ego}, v_\text{obs})` (paper Eq. 7) of the chosen obstacle,
        m: the gap the ego needs at its current speed (the bound brakes when it exceeds the gap).
    gap_from_m
        Where the gaps start: the ego's front bumper, ℓ_front ahead of its reference point, m.
    """

    path: Path
    path_note: str
    checks: tuple[GateCheck, ...]
    obstacles: tuple[Obstacle, ...]
    chosen: Obstacle | None
    d_safe_m: float | None
    gap_from_m: float


def obstacle_speed(ctx: RuleContext, x_m: float, y_m: float, radial_mps: float) -> float:
    """Obstacle speed along the path from a radar return's radial velocity.

    The radial velocity is the line-of-sight component of the relative velocity, negative when
    closing; for motion along the ego's x axis it is ``(v_obs − v_ego)·cos θ``, cos θ = x/|p|.
    """
    rng = math.hypot(x_m, y_m)
    cos = x_m / rng if rng > 0.0 else 0.0
    if cos < MIN_COS_FOR_RADIAL:
        return 0.0
    return ctx.scene.ego.speed_mps + radial_mps / cos


def path_tangent(path: Path, segment: int) -> tuple[float, float]:
    """Unit direction ``(t_x, t_y)`` of the path's segment ``segment`` (ego frame).

    A segment of zero length (a repeated waypoint) has no direction: the ego's heading ``(1, 0)``
    is taken.
    """
    (x0, y0), (x1, y1) = path.points[segment], path.points[segment + 1]
    dx, dy = x1 - x0, y1 - y0
    length = math.hypot(dx, dy)
    if length == 0.0:
        return 1.0, 0.0
    return dx / length, dy / length


def box_distance_m(det: Detection, tangent: tuple[float, float], x_m: float, y_m: float) -> float:
    r"""Distance from the point ``(x_m, y_m)`` to the detection's footprint (0 inside it).

    The footprint is the ``length_m`` × ``width_m`` rectangle centred on the detection, its length
    along ``tangent`` (the path direction at the obstacle: the scene gives no heading).

    .. math:: d = \big\|\big(\max(0, |e\cdot t| - l/2),\ \max(0, |e\times t| - w/2)\big)\big\|,
        \quad e = p - c
    """
    tx, ty = tangent
    ex, ey = x_m - det.x_m, y_m - det.y_m
    along = max(0.0, abs(ex * tx + ey * ty) - det.length_m / 2.0)
    across = max(0.0, abs(ey * tx - ex * ty) - det.width_m / 2.0)
    return math.hypot(along, across)


def held_velocity(ctx: RuleContext, gap_m: float) -> Track | None:
    """The track whose radar speed a detection at ``gap_m`` without radar keeps, else ``None``.

    Only under ``r1_velocity_hold``: the track was seen the step before (not coasting), its speed
    was measured by radar fewer than n_hold steps ago, and ``gap_m`` lies within r_assoc of its gap.
    """
    p, track = ctx.params, ctx.state
    if not p.r1_velocity_hold or not isinstance(track, Track) or track.missing_steps != 0:
        return None
    if track.velocity_age is None or track.velocity_age >= p.n_hold:
        return None
    return track if abs(gap_m - track.gap_m) <= p.r_assoc_m else None


def detection_speed(
    ctx: RuleContext, det: Detection, gap_m: float, proj: PathProjection
) -> tuple[float, str, int | None]:
    """Channel A's v_obs for a gated detection, where it came from (for the reason), and the index
    of the fused radar return (``None`` when none was fused).

    In order: the radar return nearest to the detection's box within r_assoc (first of equals),
    its radial velocity through :func:`obstacle_speed` (``"radar-fused"``); else the detection's
    reported velocity, its component along the path tangent at the obstacle (``"reported
    velocity"``); else, under ``r1_velocity_hold``, the speed its track last measured by radar
    (:func:`held_velocity`, ``"radar speed held k step(s)"``); else 0, the paper's static
    assumption (``"no velocity, taken as static"``).
    """
    tangent = path_tangent(ctx.path, proj.segment)
    fused: RadarReturn | None = None
    fused_index: int | None = None
    best = math.inf
    for k, r in enumerate(ctx.scene.radar):
        dist = box_distance_m(det, tangent, r.x_m, r.y_m)
        if dist <= ctx.params.r_assoc_m and dist < best:
            best, fused, fused_index = dist, r, k
    if fused is not None:
        v = obstacle_speed(ctx, fused.x_m, fused.y_m, fused.radial_velocity_mps)
        return v, "radar-fused", fused_index
    if det.vx_mps is not None and det.vy_mps is not None:
        return det.vx_mps * tangent[0] + det.vy_mps * tangent[1], "reported velocity", None
    held = held_velocity(ctx, gap_m)
    if held is not None and held.velocity_age is not None:
        return held.v_obs_mps, f"radar speed held {held.velocity_age + 1} step(s)", None
    return 0.0, "no velocity, taken as static", None


def channel_b_speed(v_obs_mps: float, _gap_m: float, _proj: PathProjection) -> tuple[float, str, int | None]:
    """Channel B's v_obs: the return's own, already known before the projection (no source note)."""
    return v_obs_mps, "", None


def bypass_intent(ctx: RuleContext, x_m: float, half_length_m: float) -> bool:
    """Bypass intent: n_bypass consecutive waypoints up to the obstacle, |y| >= y_bypass, one side."""
    p = ctx.params
    run, side = 0, 0
    for wx, wy in ctx.scene.waypoints:
        if wx <= 0.0 or wx > x_m + half_length_m:
            continue
        s = 1 if wy >= p.y_bypass_m else -1 if wy <= -p.y_bypass_m else 0
        if s == 0:
            run = 0
        elif s == side:
            run += 1
        else:
            run = 1
        side = s
        if run >= p.n_bypass:
            return True
    return False


def near_ego_gap_m(
    ctx: RuleContext, x_m: float, y_m: float, half_length_m: float, half_width_m: float
) -> float | None:
    """The gap along the heading of an object touching the ego or its first d_emergency, else ``None``.

    The object's box (half length along ego x, half width across) is near the ego when its gap
    measured straight ahead, ``x − ℓ_front − l/2 − margin`` (the gap of Eq. 7 with the arc length
    replaced by x), is at most d_emergency, its far end is not behind the ego's rear bumper
    (``x + l/2 >= −ℓ_rear``), and its near side is within the ego's half width
    (``|y| − w/2 <= w_ego/2``). Such a gap makes R1's composition command its emergency cap.
    """
    p = ctx.params
    gap = x_m - p.front_overhang_m - half_length_m - p.margin_m
    if (
        gap <= p.d_emergency_m
        and x_m + half_length_m >= -p.rear_overhang_m
        and abs(y_m) - half_width_m <= p.half_width_m
    ):
        return gap
    return None

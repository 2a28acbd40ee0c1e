"""R1 — planned-path collision safeguard (COLL, paper §3.2 and Algorithm 1 lines 2–3).

Four steps: (1) the path polyline from the waypoints (Eq. 5); (2) an on-path gate of half-width
ω around it (Eq. 6), tightened to ω_tight when the waypoints show bypass intent around the
obstacle; (3) two perception channels — A: class-aware detections with radar-fused velocity,
B: every radar return, class-agnostic — sharing the gate; (4) for each gated obstacle the gap
along the path, the allowed speed v_allow from d_safe (Eq. 7) and the template bound (Eq. 8),
with a close-range emergency cap and a throttle block. COLL is the minimum over both channels.

A confirmed obstacle that vanishes is coasted: its bound is kept for up to n_hold steps with the
gap shrunk by v_ego·dt each step (Algorithm 1 line 3). That memory is the explicit
:class:`Track` state; the guard threads it from step to step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from nsguard_ref.rules.base import Hazard, RuleContext, RuleOutput, sampled_cap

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


@dataclass(frozen=True, slots=True)
class Track:
    """R1's memory of the most constraining on-path obstacle.

    Attributes
    ----------
    gap_m, v_obs_mps, what
        Its last gap (already shrunk while coasting), speed along the path and description.
    seen_steps
        Consecutive steps with an on-path obstacle; confirmed at ``n_confirm``.
    missing_steps
        Steps it has been coasted since it vanished.
    """

    gap_m: float
    v_obs_mps: float
    what: str
    seen_steps: int
    missing_steps: int = 0


def _obstacle_speed(ctx: RuleContext, x_m: float, y_m: float, radial_mps: float) -> float:
    """Obstacle speed along the path from a radar return's radial velocity.

    The radial velocity is the line-of-sight component of the relative velocity, negative when
    closing; for motion along the ego's x axis it is ``(v_obs − v_ego)·cos θ``, cos θ = x/|p|.
    """
    rng = math.hypot(x_m, y_m)
    cos = x_m / rng if rng > 0.0 else 0.0
    if cos < MIN_COS_FOR_RADIAL:
        return 0.0
    return ctx.scene.ego.speed_mps + radial_mps / cos


def _bypass(ctx: RuleContext, x_m: float, half_length_m: float) -> bool:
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


class R1Collision:
    """Planned-path collision bound g_coll."""

    name = "R1"
    bound = "coll"
    title = "Planned-path collision safeguard"

    def _assess(
        self,
        ctx: RuleContext,
        channel: str,
        what: str,
        x_m: float,
        y_m: float,
        half_length_m: float,
        half_width_m: float,
        v_obs_mps: float,
    ) -> Obstacle | None:
        p = ctx.params
        bypass = _bypass(ctx, x_m, half_length_m)
        corridor = p.omega_tight_m if bypass else p.omega_nominal_m
        proj = ctx.path.project(x_m, y_m)
        # The gate measures to the obstacle's near side: its centre may sit outside the corridor
        # while its body reaches into it.
        if proj.distance_m - half_width_m > corridor or proj.arc_m <= 0.0:
            return None  # off the corridor, or behind the ego's reference point
        gap = proj.arc_m - p.front_overhang_m - half_length_m - p.margin_m
        return self._bound(ctx, channel, what, x_m, y_m, gap, v_obs_mps, bypass)

    def _bound(
        self,
        ctx: RuleContext,
        channel: str,
        what: str,
        x_m: float,
        y_m: float,
        gap_m: float,
        v_obs_mps: float,
        bypass: bool,
    ) -> Obstacle:
        p, f, v_ego = ctx.params, ctx.formulas, ctx.scene.ego.speed_mps
        v_allow = f.v_allow_mps(max(gap_m, 0.0), v_obs_mps)
        g = sampled_cap(ctx, f.template(v_allow, v_ego), gap_m)
        blocked = v_obs_mps - v_ego <= p.v_pull_away_mps
        if blocked:
            g = min(g, 0.0)
        emergency = gap_m <= p.d_emergency_m
        if emergency:
            g = -1.0
        return Obstacle(channel, what, x_m, y_m, gap_m, v_obs_mps, v_allow, g, emergency, blocked, bypass)

    def obstacles(self, ctx: RuleContext) -> list[Obstacle]:
        """Every obstacle that passes the path gate, from both channels."""
        scene, p = ctx.scene, ctx.params
        out: list[Obstacle] = []
        for det in scene.detections:  # channel A: class-aware, radar-fused velocity
            if det.cls not in SOLID_CLASSES or det.confidence < p.c_min:
                continue
            fused = None
            best = math.inf
            for r in scene.radar:
                dist = math.hypot(r.x_m - det.x_m, r.y_m - det.y_m)
                if dist <= p.r_assoc_m and dist < best:
                    best, fused = dist, r
            v_obs = (
                0.0
                if fused is None
                else _obstacle_speed(ctx, fused.x_m, fused.y_m, fused.radial_velocity_mps)
            )
            src = "radar-fused" if fused is not None else "no radar, taken as static"
            ob = self._assess(
                ctx, "A", f"{det.cls} ({src})", det.x_m, det.y_m, det.length_m / 2.0, det.width_m / 2.0, v_obs
            )
            if ob is not None:
                out.append(ob)
        for r in scene.radar:  # channel B: class-agnostic radar
            v_obs = _obstacle_speed(ctx, r.x_m, r.y_m, r.radial_velocity_mps)
            ob = self._assess(ctx, "B", "radar return", r.x_m, r.y_m, 0.0, 0.0, v_obs)
            if ob is not None:
                out.append(ob)
        return out

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        p, v_ego = ctx.params, ctx.scene.ego.speed_mps
        track: Track | None = ctx.state
        obstacles = self.obstacles(ctx)
        coasting = False
        if obstacles:
            worst = min(obstacles, key=lambda o: (o.bound, o.gap_m))
            seen = (track.seen_steps + 1) if track is not None and track.missing_steps == 0 else 1
            next_track: Track | None = Track(worst.gap_m, worst.v_obs_mps, worst.what, seen)
        elif track is not None and track.seen_steps >= p.n_confirm and track.missing_steps < p.n_hold:
            coasting = True
            gap = track.gap_m - v_ego * p.dt_s
            worst = self._bound(
                ctx,
                "coast",
                track.what,
                math.nan,
                math.nan,
                gap,
                track.v_obs_mps,
                False,
            )
            next_track = replace(track, gap_m=gap, missing_steps=track.missing_steps + 1)
        else:
            return RuleOutput(
                self.name,
                self.bound,
                1.0,
                False,
                "R1: no obstacle on the planned path",
                {"obstacles": 0},
                None,
                None,
            )
        details = {
            "channel": worst.channel,
            "what": worst.what,
            "gap_m": worst.gap_m,
            "v_obs_mps": worst.v_obs_mps,
            "v_allow_mps": worst.v_allow_mps,
            "emergency": worst.emergency,
            "throttle_blocked": worst.throttle_blocked,
            "obstacles": len(obstacles),
            "coasting": coasting,
            "bypass": worst.bypass,
        }
        if worst.emergency:
            why = f"gap {worst.gap_m:.1f} m <= {p.d_emergency_m:g} m: emergency brake"
        else:
            why = f"v_allow {worst.v_allow_mps:.1f} m/s"
            if worst.throttle_blocked and worst.bound == 0.0:
                why += ", throttle blocked (not pulling away)"
        where = (
            f"coasted (not seen for {track.missing_steps + 1} step(s))"
            if coasting and track is not None
            else f"on path (channel {worst.channel})"
        )
        reason = f"R1: {worst.what} at {worst.gap_m:.1f} m {where}, {why}"
        return RuleOutput(
            self.name,
            self.bound,
            worst.bound,
            worst.bound < 1.0,
            reason,
            details,
            Hazard(worst.gap_m, worst.what),
            next_track,
        )

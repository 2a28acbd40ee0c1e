"""R1 — planned-path collision safeguard (COLL, paper §3.2 and Algorithm 1 lines 2–3).

Four steps: (1) the path polyline from the waypoints (Eq. 5); (2) an on-path gate of half-width
ω around it (Eq. 6), tightened to ω_tight when the waypoints show bypass intent around the
obstacle; (3) two perception channels — A: class-aware detections, B: every radar return,
class-agnostic — sharing the gate; (4) for each gated obstacle the gap
along the path, the allowed speed v_allow from d_safe (Eq. 7) and the template bound (Eq. 8),
with a close-range emergency cap and a throttle block. COLL is the minimum over both channels.

Channel A's obstacle speed v_obs (along the path, absolute, positive moving away from the ego)
comes from the nearest radar return within r_assoc of the detection's box (real returns come from
the near surface, not the centre); else from the detection's own reported velocity, as its
component along the path tangent at the obstacle; else it is 0 — the paper's static assumption,
which is not conservative for an oncoming vehicle and is stated in the reason. The scene gives no
heading, so the box is taken as aligned with the path at the obstacle, as the gap (half length
along the path) and the gate (half width across it) take it.

R1 never goes blind (DESIGN §11, beyond the paper). An object whose footprint reaches the ego's
own footprint or the first d_emergency ahead of it — its gap measured straight along the heading,
``x − ℓ_front − l/2 − margin``, at most d_emergency, its far end not behind the ego's rear and its
near side within the ego's half width — is bounded at that gap (so the composition's emergency cap
fires) whatever the path says. And the path R1 gates on reaches at least the stopping distance:
a planned path shorter than ``ℓ_front + margin + d_safe(v_ego, 0)`` (Eq. 7 at a static obstacle)
is extended along its last segment, and a path that never moves or never goes ahead of the ego is
replaced by the ego heading (:meth:`nsguard_ref.geometry.Path.reaching`).

A confirmed obstacle that vanishes is coasted: its bound is kept for up to n_hold steps with the
gap shrunk by v_ego·dt each step (Algorithm 1 line 3). That memory is the explicit
:class:`Track` state; the guard threads it from step to step.

Under ``r1_velocity_hold`` (beyond the paper; off in the shipped profiles) the track also carries
the radar speed of its obstacle through missed radar returns: a channel-A detection that would be
taken as static (no return within r_assoc, no reported velocity) keeps the speed its track last
measured by radar, for up to n_hold steps — the assumption the coast already makes for a vanished
obstacle — when the track was seen the step before and the detection's gap lies within r_assoc of
the track's. A real radar misses returns, and without the hold one missed return turns a moving
leader into a static one and R1 brakes hard for it.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, replace

from nsguard_ref.geometry import Path, PathProjection
from nsguard_ref.paper_refs import refs
from nsguard_ref.rules.base import Hazard, RuleContext, RuleLinks, RuleOutput
from nsguard_ref.rules.track import Track
from nsguard_ref.scene import Detection, RadarReturn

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


def _path_tangent(path: Path, segment: int) -> tuple[float, float]:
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


def _box_distance_m(det: Detection, tangent: tuple[float, float], x_m: float, y_m: float) -> float:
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


def _detection_speed(
    ctx: RuleContext, det: Detection, gap_m: float, proj: PathProjection
) -> tuple[float, str, int | None]:
    """Channel A's v_obs for a gated detection, where it came from (for the reason), and the index
    of the fused radar return (``None`` when none was fused).

    In order: the radar return nearest to the detection's box within r_assoc (first of equals),
    its radial velocity through :func:`_obstacle_speed` (``"radar-fused"``); else the detection's
    reported velocity, its component along the path tangent at the obstacle (``"reported
    velocity"``); else, under ``r1_velocity_hold``, the speed its track last measured by radar
    (:func:`held_velocity`, ``"radar speed held k step(s)"``); else 0, the paper's static
    assumption (``"no velocity, taken as static"``).
    """
    tangent = _path_tangent(ctx.path, proj.segment)
    fused: RadarReturn | None = None
    fused_index: int | None = None
    best = math.inf
    for k, r in enumerate(ctx.scene.radar):
        dist = _box_distance_m(det, tangent, r.x_m, r.y_m)
        if dist <= ctx.params.r_assoc_m and dist < best:
            best, fused, fused_index = dist, r, k
    if fused is not None:
        v = _obstacle_speed(ctx, fused.x_m, fused.y_m, fused.radial_velocity_mps)
        return v, "radar-fused", fused_index
    if det.vx_mps is not None and det.vy_mps is not None:
        return det.vx_mps * tangent[0] + det.vy_mps * tangent[1], "reported velocity", None
    held = held_velocity(ctx, gap_m)
    if held is not None and held.velocity_age is not None:
        return held.v_obs_mps, f"radar speed held {held.velocity_age + 1} step(s)", None
    return 0.0, "no velocity, taken as static", None


def _channel_b_speed(v_obs_mps: float, _gap_m: float, _proj: PathProjection) -> tuple[float, str, int | None]:
    """Channel B's v_obs: the return's own, already known before the projection (no source note)."""
    return v_obs_mps, "", None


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


class R1Collision:
    """Planned-path collision bound g_coll."""

    name = "R1"
    bound = "coll"
    title = "Planned-path collision safeguard"
    links = RuleLinks(
        paper=refs(
            *("R1", "Table 1", "§3.2", "Alg. 1 line 2", "Alg. 1 line 3", "DESIGN §11"),
            *("Eq. 5", "Eq. 6", "Eq. 7", "Eq. 8"),
            *("R1 path", "R1 gate", "R1 bypass", "R1 channel A", "R1 channel B", "R1 v_allow"),
            *("R1 step 1", "R1 step 2", "R1 step 3", "R1 step 4", "R1 bound", "R1 emergency cap"),
            *("R1 throttle block", "R1 coast", "R1 near ego", "R1 path reach"),
        ),
        derivations=("rss", "template", "sampled"),
        obligations=(
            *("r1.", "range.coll", "step.emergency", "step.throttle_block"),
            *("step.invariant.r1", "tight.no_needless_braking.r1"),
        ),
    )
    """The paper items it implements, the derivations its composition uses, its obligations."""

    def _assess(
        self,
        ctx: RuleContext,
        channel: str,
        what: str,
        x_m: float,
        y_m: float,
        half_length_m: float,
        half_width_m: float,
        speed: Callable[[float, PathProjection], tuple[float, str, int | None]],
        index: int,
        checks: list[GateCheck],
    ) -> Obstacle | None:
        """Gate one obstacle (Eq. 6) and, when gated, bound it at its gap along the path.

        ``speed`` gives v_obs from the obstacle's gap and projection onto the path, with the source that
        the description ``what`` names in parentheses (none when empty) and the fused radar
        return. The gate's decision is appended to ``checks``.
        """
        p = ctx.params
        bypass = _bypass(ctx, x_m, half_length_m)
        corridor = p.omega_tight_m if bypass else p.omega_nominal_m
        proj = ctx.path.project(x_m, y_m)
        near_gap = near_ego_gap_m(ctx, x_m, y_m, half_length_m, half_width_m)
        if near_gap is not None:
            gap = near_gap  # touching the ego or its first d_emergency: whatever the path says
        # The gate measures to the obstacle's near side: its centre may sit outside the corridor
        # while its body reaches into it.
        elif proj.distance_m - half_width_m > corridor or proj.arc_m <= 0.0:
            # off the corridor, or behind the ego's reference point
            why = "corridor" if proj.arc_m > 0.0 else "behind"
            checks.append(
                GateCheck(channel, index, False, why, proj.distance_m, proj.arc_m, corridor, bypass)
            )
            return None
        else:
            gap = proj.arc_m - p.front_overhang_m - half_length_m - p.margin_m
        near = near_gap is not None
        checks.append(
            GateCheck(channel, index, True, "", proj.distance_m, proj.arc_m, corridor, bypass, near)
        )
        v_obs, source, fused = speed(gap, proj)
        if source:
            what = f"{what} ({source})"
        age: int | None = None
        if channel == "B" or fused is not None:
            age = 0  # measured by radar this step
        elif source.startswith("radar speed held"):
            held = held_velocity(ctx, gap)
            age = None if held is None or held.velocity_age is None else held.velocity_age + 1
        return self._bound(
            ctx, channel, what, x_m, y_m, gap, v_obs, bypass, near, index, proj.arc_m, corridor, fused, age
        )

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
        near_ego: bool = False,
        index: int = -1,
        arc_m: float = math.nan,
        corridor_m: float = math.nan,
        fused_radar: int | None = None,
        velocity_age: int | None = None,
    ) -> Obstacle:
        r"""The obstacle's bound: R1's composition (:func:`nsguard_ref.derivations.compositions.r1`).

        .. math::

            g_\text{coll} = \begin{cases} -1 & \text{gap} \le d_\text{emerg} \\
            \min(\tilde g, 0) & v_\text{obs} - v_\text{ego} \le v_\text{pull} \\
            \tilde g & \text{otherwise} \end{cases},
            \quad \tilde g = g\big(v_\text{allow}(\text{gap}^+, v_\text{obs}), v_\text{ego}\big)
            \ [\wedge\, u_\text{cap}] \qquad \text{(paper Eqs. 7–8)}
        """
        out = ctx.formulas.evaluate("R1", gap_m, v_obs_mps, ctx.scene.ego.speed_mps)
        return Obstacle(
            channel,
            what,
            x_m,
            y_m,
            gap_m,
            v_obs_mps,
            out["v_allow"],
            out["g_coll"],
            out["emergency"],
            out["blocked"],
            bypass,
            near_ego,
            index,
            arc_m,
            corridor_m,
            fused_radar,
            velocity_age,
        )

    def obstacles(self, ctx: RuleContext, checks: list[GateCheck] | None = None) -> list[Obstacle]:
        """Every obstacle that passes the path gate, from both channels.

        Every object looked at, gated or not, is appended to ``checks`` when it is given.
        """
        scene, p = ctx.scene, ctx.params
        checks = [] if checks is None else checks
        out: list[Obstacle] = []
        for k, det in enumerate(scene.detections):  # channel A: class-aware; v_obs fused, reported or static
            if det.cls not in SOLID_CLASSES or det.confidence < p.c_min:
                why = "class" if det.cls not in SOLID_CLASSES else "confidence"
                checks.append(GateCheck("A", k, False, why))
                continue
            ob = self._assess(
                ctx,
                "A",
                det.cls,
                det.x_m,
                det.y_m,
                det.length_m / 2.0,
                det.width_m / 2.0,
                functools.partial(_detection_speed, ctx, det),
                k,
                checks,
            )
            if ob is not None:
                out.append(ob)
        for k, r in enumerate(scene.radar):  # channel B: class-agnostic radar
            v_obs = _obstacle_speed(ctx, r.x_m, r.y_m, r.radial_velocity_mps)
            ob = self._assess(
                ctx,
                "B",
                "radar return",
                r.x_m,
                r.y_m,
                0.0,
                0.0,
                functools.partial(_channel_b_speed, v_obs),
                k,
                checks,
            )
            if ob is not None:
                out.append(ob)
        return out

    @staticmethod
    def path_for(ctx: RuleContext) -> tuple[Path, str]:
        r"""The path R1 gates on: the planned path made to reach the stopping distance.

        .. math:: \text{reach} = \ell_\text{front} + d_\text{margin} + d_\text{safe}(v_\text{ego}, 0)
        """
        p = ctx.params
        reach = p.front_overhang_m + p.margin_m + ctx.formulas.stopping_distance_m(ctx.scene.ego.speed_mps)
        return ctx.path.reaching(reach)

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        r"""g_coll: the smallest bound over the gated obstacles of both channels (paper Eqs. 5–8).

        The path :math:`\mathcal{P}(o)` from the waypoints (Eq. 5, extended to the stopping
        distance, :meth:`path_for`) gates each obstacle (Eq. 6, corridor :math:`\omega` or
        :math:`\omega_\text{tight}` on bypass intent); a gated obstacle at the gap along the path
        is bounded by R1's composition (:func:`nsguard_ref.derivations.compositions.r1`):

        .. math::

            \mathcal{P}(o) = \big[(0, 0), \mathbf{w}_1, \ldots, \mathbf{w}_T\big] \quad
            \text{(Eq. 5)}, \qquad
            d\big(\mathbf{p}, \mathcal{P}(o)\big) - \tfrac{w}{2} \le \omega(o) \quad \text{(Eq. 6)}

            d_\text{safe} = \begin{cases}
            \frac{v_\text{ego}^2}{2 a_\text{ego}} - \frac{v_\text{obs}^2}{2 a_\text{obs}}
            + v_\text{ego}\,\delta_\text{brake} & v_\text{obs} \ge 0 \\
            \frac{v_\text{closing}^2}{2 a_\text{ego}} + v_\text{closing}\,\delta_\text{brake}
            & v_\text{obs} < 0 \end{cases} \quad \text{(Eq. 7)},
            \qquad v_\text{allow} = \max\{v \ge 0 : d_\text{safe}(v) \le \text{gap}^+\}

            \tilde g = \operatorname{clip}\Big(\frac{v_\text{allow} - v_\text{ego}}{v_\text{comfort}},
            -1, 1\Big)\ [\wedge\, u_\text{cap}] \quad \text{(Eq. 8)}, \qquad
            g_\text{coll} = \min_\text{obstacles} \begin{cases}
            -1 & \text{gap} \le d_\text{emerg} \\
            \min(\tilde g, 0) & v_\text{obs} - v_\text{ego} \le v_\text{pull}
            \ [\wedge\, \text{gap} \le d_\text{block}] \\
            \tilde g & \text{otherwise} \end{cases}

        (:math:`w` is the obstacle's width, 0 for a radar return; :math:`v_\text{allow}` is 0 when
        no speed is safe; ``rss`` keeps RSS's acceleration during the response time in
        :math:`d_\text{safe}`; :math:`u_\text{cap}` is the one-period cap of ``sampled``;
        :math:`d_\text{block}` applies under the ``stopping_distance`` throttle block.) An object
        touching the ego or its first d_emergency is bounded at its straight gap whatever the path
        says. With no obstacle gated, a confirmed track is coasted for up to n_hold steps at the
        gap shrunk by :math:`v_\text{ego}\,dt`.

        Parameters
        ----------
        ctx
            The step's scene, parameters, lowered formulas, planned path and R1's :class:`Track`
            from the previous step (``None`` at the start).

        Returns
        -------
        RuleOutput
            The bound of the worst obstacle (1 with none), the hazard at its gap, the next
            :class:`Track` and the :class:`R1Trace` of every gate test.
        """
        p, v_ego = ctx.params, ctx.scene.ego.speed_mps
        track: Track | None = ctx.state
        path, path_note = self.path_for(ctx)
        if path is not ctx.path:
            ctx = replace(ctx, path=path)
        checks: list[GateCheck] = []
        obstacles = self.obstacles(ctx, checks)
        note = path_note or "planned"
        coasting = False
        if obstacles:
            worst = min(obstacles, key=lambda o: (o.bound, o.gap_m))
            seen = (track.seen_steps + 1) if track is not None and track.missing_steps == 0 else 1
            next_track: Track | None = Track(
                worst.gap_m, worst.v_obs_mps, worst.what, seen, 0, worst.velocity_age
            )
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
                {"obstacles": 0, "path": note},
                None,
                None,
                R1Trace(path, note, tuple(checks), (), None, None, p.front_overhang_m),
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
            "near_ego": worst.near_ego,
            "path": note,
        }
        if worst.emergency:
            why = f"gap {worst.gap_m:.1f} m <= {p.d_emergency_m:g} m: emergency brake"
        else:
            why = f"v_allow {worst.v_allow_mps:.1f} m/s"
            if worst.throttle_blocked and worst.bound == 0.0:
                why += ", throttle blocked (not pulling away)"
        if coasting and track is not None:
            where = f"coasted (not seen for {track.missing_steps + 1} step(s))"
        elif worst.near_ego:
            where = f"touching the ego or its first {p.d_emergency_m:g} m (channel {worst.channel})"
        else:
            on = {
                "": "on path",
                "extended": "on the path extended to the stopping distance",
                "heading": "on the ego heading (the path goes nowhere ahead)",
            }
            where = f"{on[path_note]} (channel {worst.channel})"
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
            R1Trace(
                path,
                note,
                tuple(checks),
                tuple(obstacles),
                worst,
                ctx.formulas.d_safe_m(v_ego, worst.v_obs_mps),
                p.front_overhang_m,
            ),
        )

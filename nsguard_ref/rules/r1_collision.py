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
from dataclasses import replace

from nsguard_ref.geometry import Path, PathProjection
from nsguard_ref.paper_refs import refs
from nsguard_ref.rules.base import Hazard, RuleContext, RuleLinks, RuleOutput
from nsguard_ref.rules.r1_objects import (
    MIN_COS_FOR_RADIAL,
    SOLID_CLASSES,
    GateCheck,
    Obstacle,
    R1Trace,
    bypass_intent,
    channel_b_speed,
    detection_speed,
    held_velocity,
    near_ego_gap_m,
    obstacle_speed,
)
from nsguard_ref.rules.track import Track

__all__ = ["MIN_COS_FOR_RADIAL", "SOLID_CLASSES", "GateCheck", "Obstacle", "R1Collision", "R1Trace"]
"""R1Collision, and the records and constants of :mod:`~nsguard_ref.rules.r1_objects` it reports
in (imported from here by the rules' users)."""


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
        bypass = bypass_intent(ctx, x_m, half_length_m)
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
                functools.partial(detection_speed, ctx, det),
                k,
                checks,
            )
            if ob is not None:
                out.append(ob)
        for k, r in enumerate(scene.radar):  # channel B: class-agnostic radar
            v_obs = obstacle_speed(ctx, r.x_m, r.y_m, r.radial_velocity_mps)
            ob = self._assess(
                ctx,
                "B",
                "radar return",
                r.x_m,
                r.y_m,
                0.0,
                0.0,
                functools.partial(channel_b_speed, v_obs),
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

"""Obligations on one whole guard step, whose executed command x* is the certified projection onto
C: each rule's effect on x* (``step.*``) and, under ``sampled``, the whole-step invariants
(``step.invariant.*``) with the statement :data:`INVARIANT` and where its scene class stops
(:data:`CLASS_LIMITS`).
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType

import sympy as sp
import z3

import nsguard_ref.obligations.qp_terms as qp
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations.builder import Builder
from nsguard_ref.obligations.catalogue.stages import (
    IN_FLIGHT,
    PIN_SPEED_MPS,
    cap_stage,
    in_flight,
    keeps_invariant,
    proposal,
    r1_stages,
    r3_stages_at,
    r4_stages_at,
    v_stop_of,
)
from nsguard_ref.obligations.model import Obligation
from nsguard_ref.paper_refs import covers


# ---------------------------------------------------------------------------------------------
# one whole guard step: the executed command x* (the certified projection onto C)
def _executed(b: Builder, own: dict[str, z3.ArithRef]) -> tuple[z3.ArithRef, z3.ArithRef]:
    """x* = (u*, s*) of a whole step for any proposal x0 in U.

    ``own`` gives some rules' bounds (from their compositions); every other rule's bound is a free
    input in the range its ``range.*`` / ``r5.cap_range`` obligation proves. x* is a point that
    satisfies the projection's certificate under the shipped rules table.
    """
    bounds: dict[str, z3.ArithRef] = {}
    for name in BOUND_NAMES:
        if name in own:
            bounds[name] = own[name]
        else:
            low = 0.0 if name == "lat" else -1.0
            bounds[name] = b.var(b.scene(f"g_{name}", low, 1.0, strict_low=name == "lat"))
            b.witness(bounds[name] == 1)  # a replayed scene has no other rule binding
            b.pin_domain(bounds[name] == 1)
    x0 = proposal(b)
    b.witness(z3.And(x0[0] == 1, x0[1] == 0))  # ... and proposes full throttle, straight
    b.pin_domain(z3.And(x0[0] == 1, x0[1] == 0))
    return qp.kkt(b, x0, qp.rhs(bounds), "")


def _step_respects_every_rule(b: Builder) -> z3.BoolRef:
    bounds = qp.bound_inputs(b)
    u, s = qp.kkt(b, proposal(b), qp.rhs(bounds), "")
    limits = [u <= bounds[name] for name in BOUND_NAMES if name != "lat"]
    return z3.And(*limits, s <= bounds["lat"], -s <= bounds["lat"], u >= -1, u <= 1, s >= -1, s <= 1)


def _step_emergency(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    g = b.var(r1_stages(b, v, gap, vo, abstract=_CAPPED)["g_coll"])
    b.assume(b.var(gap) <= b.var(S.d_emergency.symbol))
    u, _ = _executed(b, {"coll": g})
    return u == -1


def _step_throttle_block(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    r1 = r1_stages(b, v, gap, vo, abstract=_CAPPED)
    g = b.var(r1["g_coll"])
    b.assume(b.var(vo) - b.var(v) <= b.var(S.v_pull_away.symbol))
    if b.params.r1_throttle_block == "stopping_distance":  # the block reaches d_block only
        b.assume(b.var(gap) <= b.var(r1["d_block"]))
    u, _ = _executed(b, {"coll": g})
    return u <= 0


def _step_speed_limit(b: Builder) -> z3.BoolRef:
    v, limit = b.scene("v_ego_mps", 0.0), b.scene("v_limit_mps", 0.0, strict_low=True)
    g = b.var(b.compose("R2", {S.v_ego: v, S.v_limit: limit})["g_speed"])
    b.assume(b.var(v) > b.var(limit))
    u, _ = _executed(b, {"speed": g})
    mild = b.var(S.g_speed_min.symbol)
    return z3.And(u <= 0, z3.Implies(mild < 0, u < 0))


def _red_ahead(b: Builder) -> tuple[sp.Symbol, sp.Symbol, z3.ArithRef]:
    """A certain red light (P = 1) not yet passed, and (dilemma option) stoppable before the line."""
    v, d = b.scene("v_ego_mps", 0.0), b.scene("d_m")
    line = d + S.front_overhang.symbol + S.tl_buffer.symbol
    b.assume(b.lower(line) >= -b.var(S.tl_buffer.symbol))
    if b.params.dilemma_zone:
        b.assume(b.var(v) <= b.lower(v_stop_of(b, line, S.a_brake_max)))
    stages = r3_stages_at(b, v, d, 1, abstract=("u_cap",))
    if "u_cap" in stages:
        cap = b.var(stages["u_cap"])
        b.lemma("sampled.cap_range", z3.And(cap >= -1, cap <= 1))
    return v, d, b.var(stages["g_red"])


def _step_red_brakes(b: Builder) -> z3.BoolRef:
    v, d, g = _red_ahead(b)
    b.assume(b.var(v) > b.lower(v_stop_of(b, d, S.a_red)))
    u, _ = _executed(b, {"red": g})
    return u < 0


def _step_red_full_brake(b: Builder) -> z3.BoolRef:
    v, d, g = _red_ahead(b)
    b.assume(b.var(v) - b.lower(v_stop_of(b, d, S.a_red)) >= b.var(S.v_comfort.symbol))
    u, _ = _executed(b, {"red": g})
    return u == -1


def _step_ped_brakes(b: Builder) -> z3.BoolRef:
    v, d, toward = b.scene("v_ego_mps", 0.0), b.scene("d_m"), b.scene("v_toward_mps")
    b.assume(b.lower(d + S.front_overhang.symbol + S.ped_buffer.symbol) > 0)  # ahead: a candidate
    g = b.var(r4_stages_at(b, v, d, 0, toward, abstract=("u_cap",))["g_ped"])
    closing = b.var(v) + z3.If(b.var(toward) > 0, b.var(toward), 0)
    b.assume(closing > b.lower(v_stop_of(b, d, S.a_ped)))
    u, _ = _executed(b, {"ped": g})
    return u < 0


def _step_lateral(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    cap = b.var(b.compose("R5", {S.v_ego: v})["g_lat"])
    b.assume(cap > b.var(S.s_floor.symbol))
    _, s = _executed(b, {"lat": cap})
    s_star = sp.Symbol("s_star", real=True)
    b.bind(s_star, s)
    a = b.lower(b.result("bicycle.a_lat", {S.v_ego: v, S.s: s_star}))
    limit = b.var(S.a_lat_max.symbol)
    return z3.And(a <= limit, a >= -limit)


_CAPPED = ("v_allow", "g_template", "u_cap")
"""Stages a whole-step invariant leaves to its lemmas (sampled.cap_*)."""


def _step_invariant(rule: str) -> Callable[[Builder], z3.BoolRef]:
    """Compositional under sampled: u* <= the rule's bound <= its cap stage (the composition and
    the projection, kept), the cap at the hazard (sampled.cap_stages_agree, cap_monotone_d) keeps
    J for any command below it (sampled.cap_sound); the plant enters through that lemma."""

    def build(b: Builder) -> z3.BoolRef:
        v = b.scene("v_mps", 0.0)
        if rule == "r1":  # a lead obstacle at gap d, moving away or braking at up to a_obs
            d, vo = b.scene("d_m"), b.scene("v_obs_mps", 0.0)
            b.witness(b.var(vo) == 0)  # the replay's obstacle is static
            pinned = [b.var(vo) == 0]
            stop = b.result("rss.d_safe_rss", {S.v_ego: 0, S.v_obs: vo}).subs(S.delta_brake.symbol, 0)
            hazard = b.define("hazard_m", d - stop)  # its stopping point: gap + v_obs²/(2 a_obs)
            stages = r1_stages(b, v, d, vo, abstract=_CAPPED)
            name, g = "coll", stages["g_coll"]
        elif rule in ("r3", "r3_uncertain"):  # a red light at R3's hazard distance d
            d, conf = b.scene("d_m"), b.scene("confidence", 0.0, 1.0)
            sure = b.var(conf) >= b.var(S.p_cap_min.symbol)
            b.assume(sure if rule == "r3" else z3.Not(sure))
            top = b.var(conf) == 1 if rule == "r3" else b.var(conf) == 0
            b.witness(top)
            pinned = [top]
            hazard = d
            stages = r3_stages_at(b, v, d, conf, abstract=_CAPPED)
            name, g = "red", stages["g_red"]
        else:  # a pedestrian straight ahead at R4's hazard distance d, standing or walking away
            d, toward = b.scene("d_m"), b.scene("v_toward_mps", high=0.0)
            b.assume(b.lower(d + S.front_overhang.symbol + S.ped_buffer.symbol) > 0)
            b.witness(b.var(toward) == 0)
            pinned = [b.var(toward) == 0]
            hazard = d
            stages = r4_stages_at(b, v, d, 0, toward, abstract=_CAPPED)
            name, g = "ped", stages["g_ped"]
        vp, dp, _, _ = in_flight(b, v, hazard)
        b.pin_domain(z3.And(b.var(v) <= PIN_SPEED_MPS, *pinned))
        u, _ = _executed(b, {name: b.var(g)})
        cmd = sp.Symbol("u_star", real=True)
        b.bind(cmd, u)
        capped = "u_cap" in stages
        goal = keeps_invariant(b, cmd, vp, dp, abstractable=capped)
        if capped:
            own = b.var(stages["u_cap"])
            b.lemma("sampled.cap_range", z3.And(own >= -1, own <= 1))
            at_d = own if rule == "r1" else cap_stage(b, v, d, "_r1", abstractable=True)
            if rule != "r1":
                b.lemma("sampled.cap_stages_agree", own == at_d)
            at_hazard = at_d
            if rule == "r1":
                at_hazard = cap_stage(b, v, hazard, "_hazard", abstractable=True)
                b.lemma("sampled.cap_monotone_d", z3.Implies(b.var(d) <= b.var(hazard), at_d <= at_hazard))
            b.lemma("sampled.cap_sound", z3.Implies(u <= at_hazard, goal))
        return goal

    return build


_SAMPLED_WHY = (
    "the profile's values: the obligation is about the shipped guard, its counterexamples replay "
    "through Guard(profile), and with every parameter free the query does not finish in budget"
)


_STEP_LEMMAS = (
    "sampled.cap_range",
    "sampled.cap_stages_agree",
    "sampled.cap_monotone_d",
    "sampled.cap_sound",
)


_EXECUTED = (
    "the executed command u* of the whole step (any proposal, the certified projection under the "
    "shipped rules table, every other rule's bound free in its range)"
)


WHOLE_STEP: tuple[Obligation, ...] = (
    Obligation(
        name="step.respects_every_rule",
        covers=covers("Eq. 10", "Eq. 11", note="the executed command"),
        statement="the executed x* satisfies every rule: u* <= g_coll, g_speed, g_red, g_ped and |s*| <= "
        "g_lat, "
        "and x* lies in U",
        assumptions="any proposal x0 in U; x* satisfies the projection's certificate under the shipped rules "
        "table; bounds in their proven ranges",
        build=_step_respects_every_rule,
    ),
    Obligation(
        name="step.emergency",
        covers=covers("R1 emergency cap", "§3.2", note="the executed command"),
        statement="gap <= d_emergency implies u* = -1",
        assumptions="any proposal; R1's composition as the rule runs it; every other bound free in its range",
        build=_step_emergency,
    ),
    Obligation(
        name="step.throttle_block",
        covers=covers("R1 throttle block", "§3.2", note="the executed command"),
        statement="an obstacle not pulling away (v_obs - v_ego <= v_pull) implies u* <= 0 (under "
        "r1_throttle_block = stopping_distance: one within d_block)",
        assumptions="any proposal, gap and speeds; R1's composition; every other bound free in its range",
        build=_step_throttle_block,
    ),
    Obligation(
        name="step.speed_limit",
        covers=covers("R2", "Table 1", note="the executed command"),
        statement="v_ego > v_limit implies u* <= 0, and u* < 0 when g_speed_min < 0 (over the limit the car "
        "never accelerates, and brakes when R2 may ask for braking)",
        assumptions="any proposal; R2's composition; every other bound free in its range",
        build=_step_speed_limit,
    ),
    Obligation(
        name="step.red_brakes",
        covers=covers("R3", "Eq. 8", "§3.2", note="the executed command"),
        statement="a certain red light (P = 1) ahead with v_ego > v_stop(d, a_red) implies u* < 0",
        assumptions="any proposal; the stop line not passed and (dilemma option) stoppable before it; R3's "
        "composition; every other bound free in its range",
        build=_step_red_brakes,
        lemmas=("sampled.cap_range",),
    ),
    Obligation(
        name="step.red_full_brake",
        covers=covers("R3", "Eq. 8", note="the executed command"),
        statement="a certain red light with v_ego - v_stop(d, a_red) >= v_comfort implies u* = -1",
        assumptions="as step.red_brakes",
        build=_step_red_full_brake,
        lemmas=("sampled.cap_range",),
    ),
    Obligation(
        name="step.ped_brakes",
        covers=covers("R4", "Table 1", note="the executed command"),
        statement="a pedestrian straight ahead with closing speed v_ego + max(0, v_toward) > v_stop(d, "
        "a_ped) "
        "implies u* < 0",
        assumptions="any proposal and pedestrian speed; the pedestrian ahead of the reference point (x > "
        "0, a "
        "candidate of the rule's procedure); R4's composition; every other bound free in its range",
        build=_step_ped_brakes,
    ),
    Obligation(
        name="step.lateral",
        covers=covers("R5", note="bicycle model; the executed command"),
        statement="|a_lat(v, s*)| <= A_lat_max",
        assumptions="any proposal; any speed >= 0 where the cap is above its floor (s_max > s_floor); R5's "
        "composition; every other bound free in its range",
        build=_step_lateral,
    ),
)
"""The whole step's obligations, in report order."""


INVARIANTS: tuple[Obligation, ...] = (
    Obligation(
        name="step.invariant.r1",
        covers=covers("R1", "DESIGN §7", "DESIGN §11", note="in discrete time with actuation delay"),
        statement="J holds after the step: h_act >= 0 for the obstacle's stopping point after the period, "
        "and it is not passed within the period",
        assumptions=IN_FLIGHT
        + "; a lead obstacle at gap d moving away or braking at up to a_obs (its stopping "
        "point gap + v_obs²/(2 a_obs) is the hazard); R1's composition as the rule runs it; " + _EXECUTED,
        build=_step_invariant("r1"),
        lemmas=_STEP_LEMMAS,
        fixed_for_findings=True,
        parameters_why=_SAMPLED_WHY,
        timeout_s=20.0,
        findings=MappingProxyType(
            {
                "paper": "Eq. 7's v_allow uses the comfortable a_ego and Eq. 8 maps the speed error to "
                "only part of full brake, and neither sees the commands in flight: a car at the edge "
                "of the brake-safe set brakes too gently to stay in it.",
                "rss": "Eq. 7's v_allow (RSS form) and Eq. 8 do not see the commands in flight: a car "
                "at the edge of the brake-safe set can still be allowed too much.",
            }
        ),
        pins=MappingProxyType({"paper": -0.2321, "rss": -0.1751}),
        replay="r1",
    ),
    Obligation(
        name="step.invariant.r3",
        covers=covers("R3", "DESIGN §7", "DESIGN §11", note="in discrete time with actuation delay"),
        statement="J holds after the step for the stop point (stop line - front overhang - buffer)",
        assumptions=IN_FLIGHT
        + "; a red light with confidence P in [P_cap, 1] (the light at least that sure); "
        "R3's composition as the rule runs it; " + _EXECUTED,
        build=_step_invariant("r3"),
        lemmas=_STEP_LEMMAS,
        fixed_for_findings=True,
        parameters_why=_SAMPLED_WHY,
        timeout_s=20.0,
        findings=MappingProxyType(
            {
                "paper": "Eq. 8's v_stop has no reaction term and uses a_red, so at the edge of the "
                "brake-safe set the red-light bound can still allow throttle.",
                "rss": "Eq. 8's v_stop has no reaction term and uses a_red, so at the edge of the "
                "brake-safe set (1 s delay under rss) the red-light bound can still allow throttle.",
            }
        ),
        pins=MappingProxyType({"paper": -0.4221, "rss": -1.4922}),
        replay="r3",
    ),
    Obligation(
        name="step.invariant.r3_uncertain",
        covers=covers(
            "R3", "DESIGN §11", note="P < P_cap under sampled: the class limit for uncertain lights"
        ),
        statement="J holds after the step for a light below the cap's confidence P_cap",
        assumptions=IN_FLIGHT
        + "; a red light with confidence P < P_cap (the graded template alone, no cap); "
        "R3's composition; " + _EXECUTED,
        build=_step_invariant("r3_uncertain"),
        profiles=("sampled",),
        fixed_for_findings=True,
        parameters_why=_SAMPLED_WHY,
        timeout_s=20.0,
        findings=MappingProxyType(
            {
                "sampled": "Below P_cap the light is graded, not capped: at the edge of the brake-safe "
                "set a car may be allowed throttle toward a light that may be red.",
            }
        ),
        pins=MappingProxyType({"sampled": -1.5193}),
        replay="r3_uncertain",
    ),
    Obligation(
        name="step.invariant.r4",
        covers=covers("R4", "DESIGN §7", "DESIGN §11", note="in discrete time with actuation delay"),
        statement="J holds after the step for the stop point before the pedestrian (x - front overhang - "
        "buffer)",
        assumptions=IN_FLIGHT + "; a pedestrian straight ahead, standing or walking away (v_toward <= 0; one "
        "walking toward the car is outside the class, docs/proofs.md); R4's composition; " + _EXECUTED,
        build=_step_invariant("r4"),
        lemmas=_STEP_LEMMAS,
        fixed_for_findings=True,
        parameters_why=_SAMPLED_WHY,
        timeout_s=20.0,
        findings=MappingProxyType(
            {
                "paper": "Eq. 8's v_stop has no reaction term and uses a_ped, so at the edge of the "
                "brake-safe set the pedestrian bound can still allow throttle.",
                "rss": "Eq. 8's v_stop has no reaction term and uses a_ped, so at the edge of the "
                "brake-safe set (1 s delay under rss) the pedestrian bound can still allow throttle.",
            }
        ),
        pins=MappingProxyType({"paper": -0.4221, "rss": -1.4922}),
        replay="r4",
    ),
)
"""The whole-step invariants, in report order."""


INVARIANT = (
    "Under `sampled`, for every scene in the class below and every proposal x0 in U: if the state "
    "when this step's command acts — after the commands in flight, any state the delay can reach "
    "from the measured (v, d): v_act <= v + a_thr·δ, d − v·δ − a_thr·δ²/2 <= d_act <= d — satisfies "
    "J: h_act(v_act, d_act) = d_act − v_act²/(2 a_brk) >= 0 for the hazard, then after executing x* "
    "(the certified projection of x0 onto C(g), g from the composed rules) for one period, J holds "
    "again and d >= 0 at every instant of the period. J at decision time, for the worst case of the "
    "delay, is the RSS-form margin h(v, d) >= 0; a command in flight is a command this invariant "
    "already cleared, so J carries from step to step. Every numeric parameter is free over its range "
    "in spec/params.toml (a_brk, a_thr, δ, dt and the rules' own parameters): the proof holds for "
    "any valid profile, not only the shipped one."
)
"""The whole-step invariant in words (printed in docs/proofs.md)."""

CLASS_LIMITS: tuple[tuple[str, str, str | None], ...] = (
    (
        "Uncertain red lights (P < P_cap)",
        "Under sampled the cap applies in full to a light at least P_cap sure (p_cap_min, 0.5 "
        "shipped); below it R3 is the graded template alone, so P = 0 stays 'no rule', and the "
        "invariant fails for such a light.",
        "step.invariant.r3_uncertain",
    ),
    (
        "A pedestrian walking toward the car",
        "A hazard that keeps closing at w > 0 reaches even a stopped car: no command keeps J. The "
        "invariant covers a pedestrian standing or walking away (and any lateral motion, which does "
        "not change d); R4's template still charges the worst-case approach (v_ref = v_ego + approach).",
        None,
    ),
    (
        "Oncoming vehicles (v_obs < 0)",
        "The same: a vehicle closing on the ego cannot be avoided by braking alone. R1's template "
        "uses the closing speed (Eq. 7's approaching case); the invariant covers a lead obstacle "
        "moving away or braking at up to a_obs, whose stopping point is the hazard.",
        None,
    ),
    (
        "Crossing traffic and objects off the path",
        "R1 reads obstacles through the path gate only; a vehicle crossing the path enters the class "
        "once it is on the path (then as a static obstacle at its gap).",
        None,
    ),
    (
        "Coast and recovery",
        "A coasted obstacle's gap shrinks by v_ego·dt per step with its last v_obs: covered as long as "
        "the coasted gap is at most the true one (a static or receding obstacle), not for one that "
        "approaches unseen.",
        None,
    ),
    (
        "Parameters",
        "Under sampled the step invariants and the whole lemma tree of the cap hold with every "
        "parameter free over its range (any valid profile). Still at the profile's values: the "
        "no-needless-braking obligations under sampled, and each finding (so its counterexample "
        "replays through that profile's guard).",
        None,
    ),
)
"""Where the invariant's scene class stops: (what, why, the obligation holding its counterexample)."""

"""The sampled cap's lemma tree and the tightness obligations: ``sampled.*`` (the cap keeps the
invariant J, each step of that argument a lemma with every parameter free, :data:`_CAP_LEMMAS`)
and ``tight.*`` (the cap is the largest safe command; a hazard out of reach imposes nothing,
at the profile's values: :data:`_CAP_FIXED_WHY`).
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp
import z3

import nsguard_ref.obligations.plant as plant
from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations.builder import Builder
from nsguard_ref.obligations.catalogue.stages import (
    IN_FLIGHT,
    after_accel,
    after_period,
    cap_stage,
    d_safe_of,
    in_flight,
    keeps_invariant,
    margin_act,
    r1_stages,
    r3_stages_at,
    r4_stages_at,
    v_stop_of,
    worst_state,
)
from nsguard_ref.obligations.model import Obligation
from nsguard_ref.paper_refs import covers


def _cap_stages_agree(b: Builder) -> z3.BoolRef:
    """R3's and R4's cap stages are R1's cap stage, at the same speed and hazard distance."""
    v, d = b.scene("v_ego_mps", 0.0), b.scene("d_m")
    cap = cap_stage(b, v, d, "")
    r3, r4 = r3_stages_at(b, v, d, 1), r4_stages_at(b, v, d, 0, 0)
    if "u_cap" not in r3 or "u_cap" not in r4:
        return z3.BoolVal(False)  # a rule without its cap under sampled: the guard lost it
    return z3.And(b.var(r3["u_cap"]) == cap, b.var(r4["u_cap"]) == cap)


def _full_throttle_safe(b: Builder, v: sp.Symbol, d: sp.Expr, tag: str) -> z3.BoolRef:
    """Full throttle for a period, after the worst case of the delay, keeps h_act >= 0 (no hazard
    within reach of this step)."""
    vw, dw = worst_state(b, v, d, tag)
    v1, d1 = after_period(b, sp.Integer(1), vw, dw, tag)
    return b.lower(margin_act(b, v1, d1)) >= 0


def _no_needless_braking(rule: str) -> Callable[[Builder], z3.BoolRef]:
    """A rule whose hazard is out of reach does not restrict: its composition gives 1."""

    def build(b: Builder) -> z3.BoolRef:
        v = b.scene("v_ego_mps", 0.0)
        comfort = b.var(v) + b.var(S.v_comfort.symbol)
        if rule == "r2":
            limit = b.scene("v_limit_mps", 0.0, strict_low=True)
            b.assume(comfort <= b.var(limit))
            return b.var(b.compose("R2", {S.v_ego: v, S.v_limit: limit})["g_speed"]) == 1
        d = b.scene("d_m", 0.0)
        if b.params.sampled:
            b.assume(_full_throttle_safe(b, v, d, "_thr"))
        if rule == "r1":
            vo = b.scene("v_obs_mps")
            b.assume(b.var(vo) - b.var(v) > b.var(S.v_pull_away.symbol))
            b.assume(b.var(d) > b.var(S.d_emergency.symbol))
            b.assume(b.lower(d_safe_of(b, v + S.v_comfort.symbol, vo)) <= b.var(d))
            return b.var(r1_stages(b, v, d, vo)["g_coll"]) == 1
        a_brake = S.a_red if rule == "r3" else S.a_ped
        b.assume(comfort <= b.lower(v_stop_of(b, d, a_brake)))
        g = r3_stages_at(b, v, d, 1)["g_red"] if rule == "r3" else r4_stages_at(b, v, d, 0, 0)["g_ped"]
        return b.var(g) == 1

    return build


def _full_brake_invariant(b: Builder) -> z3.BoolRef:
    vp, dp = b.scene("v_act_mps", 0.0), b.scene("d_act_m")
    b.assume(b.lower(margin_act(b, vp, dp)) >= 0)
    v1, d1 = after_period(b, sp.Integer(-1), vp, dp)
    return b.lower(margin_act(b, v1, d1)) >= 0


# -- the lemma tree of the cap, every parameter free -----------------------------------------------
def _h_after(
    b: Builder, accel: sp.Expr, v: sp.Expr, d: sp.Expr, tag: str, abstractable: bool = False
) -> sp.Symbol:
    """h_act after one period at ``accel`` from the actuation state (v, d), as a named definition."""
    v1, d1 = after_accel(b, accel, v, d, tag, abstractable=abstractable)
    return b.define(f"h{tag}_next_m", margin_act(b, v1, d1), abstractable=abstractable)


def _braking_floor(b: Builder) -> z3.ArithRef:
    return -b.var(S.a_brake_max.symbol)


def _margin_monotone_accel(b: Builder) -> z3.BoolRef:
    """More acceleration never leaves more margin: h'(v, d, a) is non-increasing in a."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    a1, a2 = b.scene("a_1_mps2"), b.scene("a_2_mps2")
    b.assume(z3.And(_braking_floor(b) <= b.var(a1), b.var(a1) <= b.var(a2)))
    return b.var(_h_after(b, a1, v, d, "_1")) >= b.var(_h_after(b, a2, v, d, "_2"))


def _margin_monotone_state(b: Builder) -> z3.BoolRef:
    """A slower car farther from the hazard keeps at least the margin: h' is non-increasing in v
    and non-decreasing in d, for any held acceleration a >= -a_brk."""
    v1, v2 = b.scene("v_1_mps", 0.0), b.scene("v_2_mps", 0.0)
    d1, d2, a = b.scene("d_1_m"), b.scene("d_2_m"), b.scene("a_mps2")
    b.assume(z3.And(b.var(v1) <= b.var(v2), b.var(d1) >= b.var(d2), b.var(a) >= _braking_floor(b)))
    return b.var(_h_after(b, a, v1, d1, "_1")) >= b.var(_h_after(b, a, v2, d2, "_2"))


def _cap_at_actuation(b: Builder) -> z3.BoolRef:
    """Holding the cap's acceleration from an actuation state keeps h_act >= 0 (where the cap is
    above full braking: the root, or the braking that stops at the hazard)."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    cap = b.define("a_cap_act_mps2", b.result("sampled.a_cap_act", {S.v_ref: v, S.d: d}))
    b.assume(b.var(cap) > _braking_floor(b))
    return b.var(_h_after(b, cap, v, d, "_cap")) >= 0


def _cap_accel(b: Builder, v: sp.Expr, d: sp.Expr, abstractable: bool = False) -> sp.Symbol:
    """The cap's acceleration a_cap_act at the actuation state (v, d) (the worst case of the
    delay, where the guard takes it)."""
    expr = b.result("sampled.a_cap_act", {S.v_ref: v, S.d: d})
    return b.define("a_cap_worst_mps2", expr, abstractable=abstractable)


def _cap_units(b: Builder) -> z3.BoolRef:
    """R1's cap stage in command units against the derived cap acceleration at the worst case of
    the delay: a command above full brake and at most u_cap asks for at most a_cap, and a_cap is
    then above full braking."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    u = b.scene("u", -1.0, 1.0)
    cap = cap_stage(b, v, d, "")
    a_cap = b.var(_cap_accel(b, *worst_state(b, v, d)))
    a_u = b.var(b.define("a_mps2", plant.acceleration(u)))
    b.assume(z3.And(b.var(u) <= cap, b.var(u) > -1))
    return z3.And(a_u <= a_cap, a_cap > _braking_floor(b))


def _cap_units_converse(b: Builder) -> z3.BoolRef:
    """... and back: a command asking for at most a_cap (at the worst case of the delay) is at most
    R1's cap stage."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    u = b.scene("u", -1.0, 1.0)
    a_cap = b.var(_cap_accel(b, *worst_state(b, v, d)))
    b.assume(b.var(b.define("a_mps2", plant.acceleration(u))) <= a_cap)
    return b.var(u) <= cap_stage(b, v, d, "")


def _cap_maximal(b: Builder) -> z3.BoolRef:
    """No acceleration above the cap keeps h_act >= 0 from an actuation state: a_cap_act is the
    largest safe acceleration."""
    v, d, a = b.scene("v_mps", 0.0), b.scene("d_m"), b.scene("a_mps2")
    b.assume(b.var(a) >= _braking_floor(b))
    b.assume(b.var(_h_after(b, a, v, d, "")) >= 0)
    return b.var(a) <= b.var(_cap_accel(b, v, d))


def _no_crossing(b: Builder) -> z3.BoolRef:
    """Intersample: if h_act >= 0 at the end of the period, the hazard was not passed within it."""
    v, d, a = b.scene("v_mps", 0.0), b.scene("d_m"), b.scene("a_mps2")
    b.assume(b.var(a) >= _braking_floor(b))
    b.assume(b.var(_h_after(b, a, v, d, "")) >= 0)
    tau = b.scene("tau_s", 0.0)
    b.assume(b.var(tau) <= b.var(S.dt.symbol))
    _, d_tau = after_accel(b, a, v, d, "_tau", tau)
    return b.var(d_tau) >= 0


def _cap_sound(b: Builder) -> z3.BoolRef:
    """Any command at most R1's cap stage keeps J, from any state the delay can reach.

    Compositional, every parameter free: full brake keeps J (sampled.full_brake_invariant);
    any other command below the cap asks for at most the cap's acceleration a_cap at the worst
    case of the delay (sampled.cap_units), which leaves at least the margin a_cap leaves from the
    actual state (sampled.margin_monotone_accel), at least the margin from the worst case
    (sampled.margin_monotone_state), which is >= 0 (sampled.cap_at_actuation); h_act >= 0 at the
    period's end means the hazard was not passed within it (sampled.no_crossing)."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    vp, dp, vw, dw = in_flight(b, v, d)
    cap = cap_stage(b, v, d, "", abstractable=True)
    u = b.scene("u", -1.0, 1.0)
    b.assume(b.var(u) <= cap)
    goal = keeps_invariant(b, u, vp, dp, abstractable=True)
    a_cap_sym = _cap_accel(b, vw, dw, abstractable=True)
    a_cap = b.var(a_cap_sym)
    h_cap_here = b.var(_h_after(b, a_cap_sym, vp, dp, "_cap_here", abstractable=True))
    h_cap_worst = b.var(_h_after(b, a_cap_sym, vw, dw, "_cap_worst", abstractable=True))
    a_u, h_next = b.var(sp.Symbol("a_mps2", real=True)), b.var(sp.Symbol("h_next_m", real=True))
    d_tau, tau = b.var(sp.Symbol("d_tau_next_m", real=True)), b.var(sp.Symbol("tau_s", real=True))
    lo, h_here = _braking_floor(b), b.lower(margin_act(b, vp, dp))
    b.lemma("sampled.full_brake_invariant", z3.Implies(z3.And(h_here >= 0, a_u == lo), h_next >= 0))
    below_cap = z3.And(b.var(u) <= cap, b.var(u) > -1)
    b.lemma("sampled.cap_units", z3.Implies(below_cap, z3.And(a_u <= a_cap, a_cap > lo)))
    b.lemma(
        "sampled.margin_monotone_accel",
        z3.Implies(z3.And(b.var(vp) >= 0, lo <= a_u, a_u <= a_cap), h_next >= h_cap_here),
    )
    b.lemma(
        "sampled.margin_monotone_state",
        z3.Implies(
            z3.And(b.var(vp) >= 0, b.var(vp) <= b.var(vw), b.var(dp) >= b.var(dw), a_cap >= lo),
            h_cap_here >= h_cap_worst,
        ),
    )
    b.lemma("sampled.cap_at_actuation", z3.Implies(z3.And(b.var(vw) >= 0, a_cap > lo), h_cap_worst >= 0))
    b.lemma(
        "sampled.no_crossing",
        z3.Implies(
            z3.And(b.var(vp) >= 0, a_u >= lo, h_next >= 0, tau >= 0, tau <= b.var(S.dt.symbol)), d_tau >= 0
        ),
    )
    return goal


def _cap_tight(b: Builder) -> z3.BoolRef:
    """u_cap is the largest safe command: any command that keeps J from the worst case of the
    delay is at most R1's cap stage (so an always-brake cap fails)."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    vw, dw = worst_state(b, v, d)
    b.assume(b.lower(margin_act(b, vw, dw)) >= 0)
    u = b.scene("u", -1.0, 1.0)
    a_sym = b.define("a_mps2", plant.acceleration(u))
    a_u = b.var(a_sym)
    h_next = b.var(_h_after(b, a_sym, vw, dw, "", abstractable=True))
    b.assume(h_next >= 0)
    cap = cap_stage(b, v, d, "", abstractable=True)
    a_cap = b.var(_cap_accel(b, vw, dw, abstractable=True))
    lo = _braking_floor(b)
    b.lemma("sampled.cap_maximal", z3.Implies(z3.And(b.var(vw) >= 0, a_u >= lo, h_next >= 0), a_u <= a_cap))
    b.lemma("sampled.cap_units_converse", z3.Implies(a_u <= a_cap, b.var(u) <= cap))
    return b.var(u) <= cap


_OUT_OF_REACH = (
    "; under sampled, full throttle for one period after the worst case of the delay keeps "
    "h_act >= 0; the rule's composition as it runs"
)


_CAP_FIXED_WHY = (
    "the profile's values: the whole bound of the rule (template, grading, the cap under sampled) "
    "with every parameter free is not split into lemmas the way sampled.cap_sound is; each "
    "profile's own values are proved"
)


_OUT_OF_REACH_CASES: tuple[tuple[str, tuple[str, ...], str], ...] = (
    (
        "r1",
        ("R1", "Eq. 7", "Eq. 8"),
        "an obstacle pulling away clearly (v_obs - v_ego > v_pull), beyond the emergency gap, with "
        "d_safe(v_ego + v_comfort, v_obs) <= gap" + _OUT_OF_REACH,
    ),
    ("r2", ("R2", "Table 1"), "v_ego + v_comfort <= v_limit; the rule's composition as it runs"),
    (
        "r3",
        ("R3", "Eq. 8"),
        "a certain red light with v_ego + v_comfort <= v_stop(d, a_red)" + _OUT_OF_REACH,
    ),
    (
        "r4",
        ("R4", "Table 1"),
        "a standing pedestrian straight ahead with v_ego + v_comfort <= v_stop(d, a_ped)" + _OUT_OF_REACH,
    ),
)
"""Each rule's hazard out of reach: (rule, the paper items it covers, assumptions) of
tight.no_needless_braking.*."""


_ACTUATION = "any actuation state: speed v >= 0, hazard distance d (negative included)"


_CAP_LEMMAS: tuple[Obligation, ...] = tuple(
    Obligation(
        name=name,
        covers=covers(
            "DESIGN §5", "DESIGN §11", note="the sampled cap: a lemma of sampled.cap_sound / tight.cap"
        ),
        statement=statement,
        assumptions=assumptions + "; every numeric parameter over its range",
        build=build,
        profiles=("sampled",),
        strategies=("preprocess", "default", "nlsat"),
    )
    for name, statement, assumptions, build in (
        (
            "sampled.margin_monotone_accel",
            "a_1 <= a_2 implies h'(v, d, a_1) >= h'(v, d, a_2): more acceleration never leaves more margin",
            _ACTUATION + "; accelerations -a_brk <= a_1 <= a_2 held for one period, stopping allowed",
            _margin_monotone_accel,
        ),
        (
            "sampled.margin_monotone_state",
            "v_1 <= v_2 and d_1 >= d_2 imply h'(v_1, d_1, a) >= h'(v_2, d_2, a): a slower car farther "
            "from the hazard keeps at least the margin",
            "speeds 0 <= v_1 <= v_2, distances d_1 >= d_2, any acceleration a >= -a_brk held for one "
            "period, stopping allowed",
            _margin_monotone_state,
        ),
        (
            "sampled.cap_at_actuation",
            "holding a_cap_act(v, d) for one period keeps h_act >= 0, where a_cap_act > -a_brk",
            _ACTUATION + "; the derivation's a_cap_act (the root while moving, else the braking that "
            "stops at the hazard)",
            _cap_at_actuation,
        ),
        (
            "sampled.cap_maximal",
            "any acceleration a >= -a_brk that keeps h_act >= 0 for one period is at most a_cap_act(v, d)",
            _ACTUATION,
            _cap_maximal,
        ),
        (
            "sampled.cap_units",
            "a command -1 < u <= u_cap(v, d) has a(u) <= a_cap and a_cap > -a_brk, with a_cap the "
            "derivation's a_cap_act at the worst case of the delay",
            "any decision state v >= 0, d; R1's cap stage as the rule runs it; any command u in [-1, 1]",
            _cap_units,
        ),
        (
            "sampled.cap_units_converse",
            "a command with a(u) <= a_cap (a_cap_act at the worst case of the delay) has u <= u_cap(v, d)",
            "any decision state v >= 0, d; R1's cap stage as the rule runs it; any command u in [-1, 1]",
            _cap_units_converse,
        ),
        (
            "sampled.no_crossing",
            "h_act >= 0 at the end of the period implies the hazard is not passed at any tau in [0, dt]",
            _ACTUATION + "; any acceleration a >= -a_brk held for the period, stopping allowed",
            _no_crossing,
        ),
    )
)
"""The lemma tree of the cap: each lemma states one step of sampled.cap_sound's or tight.cap's
argument, every parameter free, small enough to decide in well under a second."""


def _needless_braking_obligations() -> tuple[Obligation, ...]:
    return tuple(
        Obligation(
            name=f"tight.no_needless_braking.{rule}",
            covers=covers(*items, "DESIGN §11", note="tightness"),
            statement="a hazard out of reach imposes nothing: the bound is exactly 1 (an always-brake rule "
            "fails here)",
            assumptions=assumptions,
            build=_no_needless_braking(rule),
            parameters="fixed",
            parameters_why=_CAP_FIXED_WHY,
            strategies=("preprocess", "default"),
            timeout_s=20.0,
        )
        for rule, items, assumptions in _OUT_OF_REACH_CASES
    )


OBLIGATIONS: tuple[Obligation, ...] = (
    Obligation(
        name="sampled.full_brake_invariant",
        covers=covers("DESIGN §5", note="the brake-safe set at actuation"),
        statement="full brake (u = -1) for one period keeps h_act >= 0: S_act is invariant under full "
        "braking",
        assumptions="any state with h_act >= 0; every numeric parameter over its range; a car that stops "
        "inside "
        "the period stays stopped",
        build=_full_brake_invariant,
    ),
    *_CAP_LEMMAS,
    Obligation(
        name="sampled.cap_sound",
        covers=covers("DESIGN §5", "DESIGN §11", note="the sampled cap with actuation delay"),
        statement="any command u <= u_cap(v, d) keeps the invariant: h_act >= 0 after the period and the "
        "hazard is not passed within it",
        assumptions=IN_FLIGHT
        + "; R1's cap stage as the rule runs it; any command u in [-1, 1]; every numeric "
        "parameter over its range",
        build=_cap_sound,
        profiles=("sampled",),
        lemmas=(
            "sampled.full_brake_invariant",
            "sampled.cap_units",
            "sampled.margin_monotone_accel",
            "sampled.margin_monotone_state",
            "sampled.cap_at_actuation",
            "sampled.no_crossing",
        ),
        strategies=("preprocess", "default", "nlsat"),
        timeout_s=20.0,
    ),
    Obligation(
        name="sampled.cap_stages_agree",
        covers=covers("DESIGN §11", "R1", "R3", "R4", note="one cap for the three rules"),
        statement="R3's and R4's cap stages equal R1's cap stage at the same speed and hazard distance",
        assumptions="any speed >= 0 and distance; every numeric parameter over its range",
        build=_cap_stages_agree,
        profiles=("sampled",),
    ),
    Obligation(
        name="tight.cap",
        covers=covers("DESIGN §11", note="tightness of the sampled cap"),
        statement="every command that keeps h_act >= 0 from the worst case of the delay is at most "
        "u_cap(v, d): "
        "the cap is the largest safe command (an always-brake cap fails here)",
        assumptions="a decision state whose worst case is brake-safe (h(v, d) >= 0); R1's cap stage; every "
        "numeric parameter over its range",
        build=_cap_tight,
        profiles=("sampled",),
        lemmas=("sampled.cap_maximal", "sampled.cap_units_converse"),
        strategies=("preprocess", "default", "nlsat"),
        timeout_s=20.0,
    ),
    *_needless_braking_obligations(),
)
"""The sampled cap's lemma tree and the tightness obligations, in report order."""

"""Obligations on each rule's bound alone: its range (``range.*``, ``r5.cap_range``), full brake
always admissible (``brake.admissible``), the Eq. 8 template (``template.*``), R1's algebra
(``r1.*``: d_safe, v_allow, monotonicity) with the range and monotonicity of its sampled cap
stage (``sampled.cap_range``, ``sampled.cap_monotone_d``), and R5's lateral cap (``r5.*``).
"""

from __future__ import annotations

from collections.abc import Callable

import sympy as sp
import z3

import nsguard_ref.obligations.qp_terms as qp
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations.builder import Builder, exact
from nsguard_ref.obligations.catalogue.stages import cap_stage, d_safe_of, r1_stages
from nsguard_ref.obligations.model import Obligation
from nsguard_ref.paper_refs import covers


def _template(b: Builder, v_stop: sp.Expr, v_ref: sp.Expr) -> sp.Expr:
    """Eq. 8 as derived (the specification the rules' stages are checked against)."""
    return b.result("template.g_clipped", {S.v_stop: v_stop, S.v_ref: v_ref, S.u_min: -1})


# ---------------------------------------------------------------------------------------------
# bounds
def _in_unit(b: Builder, expr: sp.Expr) -> z3.BoolRef:
    g = b.lower(expr)
    return z3.And(g >= -1, g <= 1)


def _range_coll(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    return _in_unit(b, r1_stages(b, v, gap, vo)["g_coll"])


def _range_speed(b: Builder) -> z3.BoolRef:
    v, limit = b.scene("v_ego_mps", 0.0), b.scene("v_limit_mps", 0.0, strict_low=True)
    return _in_unit(b, b.compose("R2", {S.v_ego: v, S.v_limit: limit})["g_speed"])


def _range_red(b: Builder) -> z3.BoolRef:
    v, line, conf = b.scene("v_ego_mps", 0.0), b.scene("stop_line_m"), b.scene("confidence", 0.0, 1.0)
    return _in_unit(b, b.compose("R3", {S.v_ego: v, S.stop_line: line, S.confidence: conf})["g_red"])


def _range_ped(b: Builder) -> z3.BoolRef:
    v, x, y, toward = b.scene("v_ego_mps", 0.0), b.scene("x_m"), b.scene("y_m"), b.scene("v_toward_mps")
    return _in_unit(b, b.compose("R4", {S.v_ego: v, S.ped_x: x, S.ped_y: y, S.v_toward: toward})["g_ped"])


_RANGE_LEMMA = {"coll": "range.coll", "speed": "range.speed", "red": "range.red", "ped": "range.ped"}


def _brake_admissible(b: Builder) -> z3.BoolRef:
    """Compositional: each rule's bound enters through its range lemma (range.*, r5.cap_range)."""
    bounds: dict[str, z3.ArithRef] = {}
    for name in BOUND_NAMES:
        g = b.var(b.scene(f"g_{name}"))
        if name == "lat":
            b.lemma("r5.cap_range", z3.And(g >= b.var(S.s_floor.symbol), g <= 1))
        else:
            b.lemma(_RANGE_LEMMA[name], z3.And(g >= -1, g <= 1))
        bounds[name] = g
    return qp.in_set((exact(-1), exact(0)), qp.rhs(bounds))


# ---------------------------------------------------------------------------------------------
# R1 algebra
def _d_safe_continuous(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    vo = sp.Symbol("v_obs_at_zero", real=True)
    d = d_safe_of(b, v, vo)
    if not isinstance(d, sp.Piecewise):
        return z3.BoolVal(True)  # a single polynomial piece is continuous everywhere
    pieces = [b.lower(expr.subs(vo, 0)) for expr, _ in d.args]
    return z3.And(*[p == pieces[0] for p in pieces[1:]])


def _v_allow_of(b: Builder, gap: sp.Symbol, vo: sp.Symbol, suffix: str = "") -> sp.Symbol:
    """The v_allow stage of R1's composition (the stages after it are not built)."""
    return r1_stages(b, b.scene(f"v_ego{suffix}_mps", 0.0), gap, vo, suffix=suffix, until="v_allow")[
        "v_allow"
    ]


def _v_allow_sound(b: Builder) -> z3.BoolRef:
    gap, vo = b.scene("gap_m", 0.0), b.scene("v_obs_mps")
    b.assume(b.lower(d_safe_of(b, sp.Integer(0), vo)) <= b.var(gap))
    va = _v_allow_of(b, gap, vo)
    return b.lower(d_safe_of(b, va, vo)) <= b.var(gap)


def _v_allow_tight(b: Builder) -> z3.BoolRef:
    gap, vo, v = b.scene("gap_m", 0.0), b.scene("v_obs_mps"), b.scene("v_mps", 0.0)
    va = _v_allow_of(b, gap, vo)
    b.assume(b.var(v) > b.var(va))
    return b.lower(d_safe_of(b, v, vo)) > b.var(gap)


def _v_allow_monotone(b: Builder) -> z3.BoolRef:
    g1, g2, vo = b.scene("gap_1_m"), b.scene("gap_2_m"), b.scene("v_obs_mps")
    b.assume(b.var(g1) <= b.var(g2))
    return b.var(_v_allow_of(b, g1, vo, "_1")) <= b.var(_v_allow_of(b, g2, vo, "_2"))


def _v_allow_monotone_vobs_side(side: str) -> Callable[[Builder], z3.BoolRef]:
    """v_obs_1 <= v_obs_2 on one side of 0 ("below": v_obs_2 <= 0; "above": v_obs_1 >= 0)."""

    def build(b: Builder) -> z3.BoolRef:
        gap, vo1, vo2 = b.scene("gap_m"), b.scene("v_obs_1_mps"), b.scene("v_obs_2_mps")
        b.assume(b.var(vo1) <= b.var(vo2))
        b.assume(b.var(vo2) <= 0 if side == "below" else b.var(vo1) >= 0)
        return b.var(_v_allow_of(b, gap, vo1, "_1")) <= b.var(_v_allow_of(b, gap, vo2, "_2"))

    return build


def _v_allow_monotone_vobs(b: Builder) -> z3.BoolRef:
    """Compositional: on each side of 0 (the two lemmas), and across it through v_obs = 0."""
    gap, vo1, vo2 = b.scene("gap_m"), b.scene("v_obs_1_mps"), b.scene("v_obs_2_mps")
    zero = b.scene("v_obs_0_mps")
    b.assume(b.var(zero) == 0)
    b.assume(b.var(vo1) <= b.var(vo2))
    v1, v0, v2 = (
        b.var(
            r1_stages(
                b, b.scene(f"v_ego{t}_mps", 0.0), gap, vo, suffix=t, until="v_allow", abstract=("v_allow",)
            )["v_allow"]
        )
        for vo, t in ((vo1, "_1"), (zero, "_0"), (vo2, "_2"))
    )
    o1, o0, o2 = b.var(vo1), b.var(zero), b.var(vo2)
    for (lo, va_lo), (hi, va_hi) in (((o1, v1), (o2, v2)), ((o1, v1), (o0, v0)), ((o0, v0), (o2, v2))):
        b.lemma("r1.v_allow_monotone_v_obs.below_0", z3.Implies(z3.And(lo <= hi, hi <= 0), va_lo <= va_hi))
        b.lemma("r1.v_allow_monotone_v_obs.above_0", z3.Implies(z3.And(lo <= hi, lo >= 0), va_lo <= va_hi))
    return v1 <= v2


_R1_LEMMA_STAGES = ("v_allow", "g_template", "u_cap")


def _r1_pair(b: Builder, gaps: tuple[sp.Symbol, sp.Symbol], vos: tuple[sp.Symbol, sp.Symbol]) -> z3.BoolRef:
    """Compositional: R1's bound at (gap_1, v_obs_1) <= at (gap_2, v_obs_2), given gap_1 <= gap_2
    and v_obs_1 <= v_obs_2; v_allow, the template and (sampled) the cap enter through their lemmas."""
    v = b.scene("v_ego_mps", 0.0)
    one = r1_stages(b, v, gaps[0], vos[0], suffix="_1", abstract=_R1_LEMMA_STAGES)
    two = r1_stages(b, v, gaps[1], vos[1], suffix="_2", abstract=_R1_LEMMA_STAGES)
    va1, va2 = b.var(one["v_allow"]), b.var(two["v_allow"])
    t1, t2 = b.var(one["g_template"]), b.var(two["g_template"])
    lemma = "r1.v_allow_monotone_gap" if gaps[0] != gaps[1] else "r1.v_allow_monotone_v_obs"
    b.lemma(lemma, va1 <= va2)
    b.lemma("template.monotone_v_stop", z3.Implies(va1 <= va2, t1 <= t2))
    for t in (t1, t2):
        b.lemma("template.range", z3.And(t >= -1, t <= 1))
    if "u_cap" in one:
        c1, c2 = b.var(one["u_cap"]), b.var(two["u_cap"])
        if gaps[0] != gaps[1]:
            b.lemma("sampled.cap_monotone_d", c1 <= c2)
        else:
            b.assume(c1 == c2)  # the same cap term: it reads v_ego and the gap only
        for c in (c1, c2):
            b.lemma("sampled.cap_range", z3.And(c >= -1, c <= 1))
    return b.var(one["g_coll"]) <= b.var(two["g_coll"])


def _g_monotone(b: Builder) -> z3.BoolRef:
    vo = b.scene("v_obs_mps")
    g1, g2 = b.scene("gap_1_m"), b.scene("gap_2_m")
    b.assume(b.var(g1) <= b.var(g2))
    return _r1_pair(b, (g1, g2), (vo, vo))


def _g_monotone_vobs(b: Builder) -> z3.BoolRef:
    gap = b.scene("gap_m")
    vo1, vo2 = b.scene("v_obs_1_mps"), b.scene("v_obs_2_mps")
    b.assume(b.var(vo1) <= b.var(vo2))
    return _r1_pair(b, (gap, gap), (vo1, vo2))


def _template_stage(b: Builder, v_stop: sp.Symbol, v: sp.Symbol, suffix: str) -> z3.ArithRef:
    """R1's template stage as the rule runs it, at a free safe speed ``v_stop``."""
    expr = b.composition("R1").stage("g_template").expr
    stage = {b.composition("R1").stage("v_allow").symbol: v_stop, S.v_ego.symbol: v}
    return b.var(b.define(f"g_template{suffix}", expr.xreplace(stage)))


def _template_range(b: Builder) -> z3.BoolRef:
    vs, vr = b.scene("v_stop_mps"), b.scene("v_ref_mps", 0.0)
    g = _template_stage(b, vs, vr, "")
    return z3.And(g >= -1, g <= 1)


def _template_monotone(b: Builder) -> z3.BoolRef:
    vs1, vs2, vr = b.scene("v_stop_1_mps"), b.scene("v_stop_2_mps"), b.scene("v_ref_mps", 0.0)
    b.assume(b.var(vs1) <= b.var(vs2))
    return _template_stage(b, vs1, vr, "_1") <= _template_stage(b, vs2, vr, "_2")


def _u_cap_range(b: Builder) -> z3.BoolRef:
    c = cap_stage(b, b.scene("v_ego_mps", 0.0), b.scene("d_m"), "")
    return z3.And(c >= -1, c <= 1)


def _cap_monotone(b: Builder) -> z3.BoolRef:
    v, d1, d2 = b.scene("v_ego_mps", 0.0), b.scene("d_1_m"), b.scene("d_2_m")
    b.assume(b.var(d1) <= b.var(d2))
    return cap_stage(b, v, d1, "_1") <= cap_stage(b, v, d2, "_2")


# ---------------------------------------------------------------------------------------------
# template
def _template_terms(b: Builder) -> tuple[z3.ArithRef, z3.ArithRef, z3.ArithRef]:
    vs, vr = b.scene("v_stop_mps", 0.0), b.scene("v_ref_mps", 0.0)
    return b.var(vs), b.var(vr), b.lower(_template(b, vs, vr))


def _template_slack(b: Builder) -> z3.BoolRef:
    vs, vr, g = _template_terms(b)
    b.assume(vr <= vs)
    return g >= 0


def _template_brake(b: Builder) -> z3.BoolRef:
    vs, vr, g = _template_terms(b)
    b.assume(vr > vs)
    return g < 0


def _template_full_brake(b: Builder) -> z3.BoolRef:
    vs, vr, g = _template_terms(b)
    b.assume(vr - vs >= b.var(S.v_comfort.symbol))
    return g == -1


# ---------------------------------------------------------------------------------------------
# R5
def _cap_range(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    cap = b.var(b.compose("R5", {S.v_ego: v})["g_lat"])
    return z3.And(cap >= b.var(S.s_floor.symbol), cap <= 1)


def _lateral_at_cap(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    cap = b.compose("R5", {S.v_ego: v})["g_lat"]
    b.assume(b.var(cap) > b.var(S.s_floor.symbol))
    limit = b.var(S.a_lat_max.symbol)
    goals = []
    for side in (cap, -cap):
        a = b.lower(b.result("bicycle.a_lat", {S.v_ego: v, S.s: side}))
        goals.extend([a <= limit, a >= -limit])
    return z3.And(*goals)


OBLIGATIONS: tuple[Obligation, ...] = (
    Obligation(
        name="range.coll",
        covers=covers("R1", "Eq. 7", "Eq. 8", "§3.2"),
        statement="-1 <= g_coll <= 1",
        assumptions="any ego speed >= 0, obstacle speed and gap (negative gaps included); R1's composition "
        "as "
        "the rule runs it (v_allow, template, sampled cap, throttle block, emergency cap)",
        build=_range_coll,
        strategies=("preprocess", "default"),
    ),
    Obligation(
        name="range.speed",
        covers=covers("R2", "Eq. 8", "Table 1"),
        statement="-1 <= g_speed <= 1",
        assumptions="any ego speed >= 0 and speed limit > 0",
        build=_range_speed,
    ),
    Obligation(
        name="range.red",
        covers=covers("R3", "Eq. 8", "Table 1"),
        statement="-1 <= g_red <= 1",
        assumptions="any ego speed >= 0, stop-line distance and confidence P in [0, 1]; R3's composition "
        "as the "
        "rule runs it (grading, stop line passed, dilemma option)",
        build=_range_red,
    ),
    Obligation(
        name="range.ped",
        covers=covers("R4", "Eq. 8", "Table 1"),
        statement="-1 <= g_ped <= 1",
        assumptions="any ego speed >= 0, pedestrian position and speed toward the ego; R4's composition as "
        "the "
        "rule runs it (corridor, closing speed, sampled cap)",
        build=_range_ped,
    ),
    Obligation(
        name="brake.admissible",
        covers=covers("Eq. 10", note="C nonempty: full brake is always allowed"),
        statement="x = (-1, 0) satisfies every row of D x <= g and the box",
        assumptions="each rule's bound in the range its range obligation proves for its composition",
        build=_brake_admissible,
        lemmas=("range.coll", "range.speed", "range.red", "range.ped", "r5.cap_range"),
    ),
    Obligation(
        name="template.range",
        covers=covers("Eq. 8"),
        statement="-1 <= g(v_stop, v_ref) <= 1 for R1's template stage",
        assumptions="any safe speed, v_ref >= 0 (the stage as R1's composition writes it, v_stop := v_allow)",
        build=_template_range,
    ),
    Obligation(
        name="template.monotone_v_stop",
        covers=covers("Eq. 8"),
        statement="v_stop_1 <= v_stop_2 implies g(v_stop_1) <= g(v_stop_2) (a larger safe speed never "
        "tightens)",
        assumptions="any safe speeds, v_ref >= 0 (R1's template stage as its composition writes it)",
        build=_template_monotone,
    ),
    Obligation(
        name="template.slack",
        covers=covers("Eq. 8"),
        statement="v_ref <= v_stop implies g >= 0 (no needless braking)",
        assumptions="v_stop >= 0, v_ref >= 0",
        build=_template_slack,
    ),
    Obligation(
        name="template.brake",
        covers=covers("Eq. 8"),
        statement="v_ref > v_stop implies g < 0 (too fast means braking)",
        assumptions="v_stop >= 0, v_ref >= 0",
        build=_template_brake,
    ),
    Obligation(
        name="template.full_brake",
        covers=covers("Eq. 8"),
        statement="v_ref - v_stop >= v_comfort implies g = -1 (a speed error of v_comfort is full brake)",
        assumptions="v_stop >= 0, v_ref >= 0",
        build=_template_full_brake,
    ),
    Obligation(
        name="r1.d_safe_continuous",
        covers=covers("Eq. 7", note="both cases"),
        statement="the two pieces of d_safe agree at v_obs = 0 (each is a polynomial, so d_safe is "
        "continuous)",
        assumptions="any ego speed >= 0",
        build=_d_safe_continuous,
    ),
    Obligation(
        name="r1.v_allow_sound",
        covers=covers("Eq. 7", "R1 step 4", note="d_safe inverted"),
        statement="d_safe(v_allow(gap, v_obs), v_obs) <= gap, for R1's v_allow stage against the derived "
        "d_safe",
        assumptions="gap >= 0, any v_obs, and some speed is safe at all: d_safe(0, v_obs) <= gap",
        build=_v_allow_sound,
    ),
    Obligation(
        name="r1.v_allow_tight",
        covers=covers("Eq. 7", "R1 step 4", note="d_safe inverted"),
        statement="every speed v > v_allow (R1's stage) has d_safe(v) > gap (the derived distance)",
        assumptions="gap >= 0, any v_obs, v >= 0",
        build=_v_allow_tight,
    ),
    Obligation(
        name="r1.v_allow_monotone_gap",
        covers=covers("Eq. 7", "R1 step 4", note="d_safe inverted"),
        statement="gap_1 <= gap_2 implies v_allow(gap_1) <= v_allow(gap_2) (R1's stage)",
        assumptions="any gaps (negative included), one v_obs",
        build=_v_allow_monotone,
    ),
    *[
        Obligation(
            name=f"r1.v_allow_monotone_v_obs.{side}_0",
            covers=covers("Eq. 7", "R1 step 4", note="d_safe inverted; a lemma of r1.v_allow_monotone_v_obs"),
            statement=f"v_obs_1 <= v_obs_2 {'<= 0' if side == 'below' else 'with 0 <= v_obs_1'} implies "
            "v_allow(v_obs_1) <= v_allow(v_obs_2) (R1's stage)",
            assumptions=f"any gap, obstacle speeds {side} 0",
            build=_v_allow_monotone_vobs_side(side),
            strategies=("preprocess", "default"),
        )
        for side in ("below", "above")
    ],
    Obligation(
        name="r1.v_allow_monotone_v_obs",
        covers=covers("Eq. 7", "R1 step 4", note="d_safe inverted"),
        statement="v_obs_1 <= v_obs_2 implies v_allow(v_obs_1) <= v_allow(v_obs_2) (R1's stage)",
        assumptions="any gap and obstacle speeds; r1.v_allow_monotone_v_obs.below_0 and .above_0 enter as "
        "lemmas (through v_obs = 0 when the speeds straddle it)",
        build=_v_allow_monotone_vobs,
        strategies=("preprocess", "default"),
        lemmas=("r1.v_allow_monotone_v_obs.below_0", "r1.v_allow_monotone_v_obs.above_0"),
    ),
    Obligation(
        name="sampled.cap_range",
        covers=covers("DESIGN §5", note="the sampled cap u_cap"),
        statement="-1 <= u_cap(v, d) <= 1 for R1's cap stage",
        assumptions="any speed >= 0 and distance",
        build=_u_cap_range,
        profiles=("sampled",),
    ),
    Obligation(
        name="sampled.cap_monotone_d",
        covers=covers("DESIGN §5", note="the sampled cap u_cap"),
        statement="d_1 <= d_2 implies u_cap(v, d_1) <= u_cap(v, d_2) for R1's cap stage: a farther hazard "
        "never "
        "lowers the cap",
        assumptions="any speed >= 0 and distances (negative included)",
        build=_cap_monotone,
        profiles=("sampled",),
    ),
    Obligation(
        name="r1.g_monotone_gap",
        covers=covers("R1 bound", "Eq. 7", "Eq. 8", note="caps"),
        statement="gap_1 <= gap_2 implies g_coll(gap_1) <= g_coll(gap_2): more gap never tightens",
        assumptions="one ego speed >= 0 and v_obs, any gaps; R1's composition as the rule runs it; "
        "v_allow, the "
        "template and (sampled) the cap enter through their lemmas",
        build=_g_monotone,
        strategies=("preprocess", "default"),
        lemmas=(
            "r1.v_allow_monotone_gap",
            "template.monotone_v_stop",
            "template.range",
            "sampled.cap_range",
            "sampled.cap_monotone_d",
        ),
    ),
    Obligation(
        name="r1.g_monotone_v_obs",
        covers=covers("R1 bound", "Eq. 7", "Eq. 8", "DESIGN §11", note="caps; R1 velocity"),
        statement="v_obs_1 <= v_obs_2 implies g_coll(v_obs_1) <= g_coll(v_obs_2): a faster-closing obstacle "
        "never loosens R1, so using a reported closing speed is never less conservative than "
        "taking the obstacle as static",
        assumptions="one ego speed >= 0 and gap, any obstacle speeds; R1's composition as the rule runs it; "
        "v_allow, the template and the cap enter through their lemmas",
        build=_g_monotone_vobs,
        strategies=("preprocess", "default"),
        lemmas=(
            "r1.v_allow_monotone_v_obs",
            "template.monotone_v_stop",
            "template.range",
            "sampled.cap_range",
        ),
    ),
    Obligation(
        name="r5.cap_range",
        covers=covers("R5", note="bicycle model"),
        statement="s_floor <= s_max(v) <= 1 (R5's composition)",
        assumptions="any speed >= 0, any wheelbase in its range",
        build=_cap_range,
    ),
    Obligation(
        name="r5.lateral_accel_at_cap",
        covers=covers("R5", note="bicycle model"),
        statement="|a_lat(v, ±s_max)| <= A_lat_max",
        assumptions="any speed >= 0 where the cap is above its floor (s_max > s_floor)",
        build=_lateral_at_cap,
    ),
)
"""The bounds' obligations, in report order."""

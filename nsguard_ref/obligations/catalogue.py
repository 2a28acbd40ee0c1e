"""The proof-obligation catalogue of DESIGN §7, as data.

Each :class:`~nsguard_ref.obligations.model.Obligation` names what it covers, states its goal and
hypotheses in words, and builds its z3 query from the derivations' results (through
:mod:`~nsguard_ref.obligations.rule_terms` and :mod:`nsguard_ref.lower.z3`) or from the rules table
(:mod:`~nsguard_ref.obligations.qp_terms`). No formula is written here. ``proofs/README.md``
lists the catalogue with its last results; ``nsguard-ref prove`` discharges it.

Parameters: ``free`` obligations quantify over every numeric parameter's valid range in
``spec/params.toml``; the profile still decides the *choices* (``r1_distance``, ``sampled``). The
sampled-data brake-feasibility obligations fix the parameters at the profile's values: they are
about what the shipped profile's guard does, their counterexamples must replay through that guard,
and with every parameter free the nonlinear query does not finish in its budget.
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType

import sympy as sp
import z3

from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations import plant
from nsguard_ref.obligations import qp_terms as qp
from nsguard_ref.obligations import rule_terms as rt
from nsguard_ref.obligations.builder import Builder, exact
from nsguard_ref.obligations.model import Obligation

WITNESS_PREMISE_M = 1e-3
"""A replayable counterexample starts with h >= this (inside the brake-safe set), m."""
WITNESS_VIOLATION_M = 1e-2
"""A replayable counterexample ends the period with h' <= −this (clearly outside), m."""


# ---------------------------------------------------------------------------------------------
# bounds
def _in_unit(b: Builder, expr: sp.Expr) -> z3.BoolRef:
    g = b.lower(expr)
    return z3.And(g >= -1, g <= 1)


def _range_coll(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    g = b.define("g_template", rt.r1_template(b, v, gap, vo))
    return _in_unit(b, rt.r1_command(b, g, v, gap, vo))


def _range_speed(b: Builder) -> z3.BoolRef:
    v, limit = b.scene("v_ego_mps", 0.0), b.scene("v_limit_mps", 0.0, strict_low=True)
    return _in_unit(b, rt.r2_bound(b, v, limit))


def _range_red(b: Builder) -> z3.BoolRef:
    v, d = b.scene("v_ego_mps", 0.0), b.scene("d_m")
    return _in_unit(b, rt.sampled_cap(b, rt.r3_template(b, v, d), v, d))


def _range_ped(b: Builder) -> z3.BoolRef:
    v, d, approach = b.scene("v_ego_mps", 0.0), b.scene("d_m"), b.scene("approach_mps", 0.0)
    return _in_unit(b, rt.sampled_cap(b, rt.r4_template(b, v, d, approach), v, d))


def _brake_admissible(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    gap, vo = b.scene("gap_m"), b.scene("v_obs_mps")
    d_red, d_ped, approach = b.scene("d_red_m"), b.scene("d_ped_m"), b.scene("approach_mps", 0.0)
    limit = b.scene("v_limit_mps", 0.0, strict_low=True)
    g_coll = b.define("g_template", rt.r1_template(b, v, gap, vo))
    exprs = {
        "coll": rt.r1_command(b, g_coll, v, gap, vo),
        "speed": rt.r2_bound(b, v, limit),
        "red": rt.sampled_cap(b, rt.r3_template(b, v, d_red), v, d_red),
        "ped": rt.sampled_cap(b, rt.r4_template(b, v, d_ped, approach), v, d_ped),
        "lat": rt.s_max(b, v),
    }
    bounds = {name: b.lower(e) for name, e in exprs.items()}
    return qp.in_set((exact(-1), exact(0)), qp.rhs(bounds))


# ---------------------------------------------------------------------------------------------
# R1 algebra
def _d_safe_continuous(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    vo = sp.Symbol("v_obs_at_zero", real=True)
    d = rt.d_safe(b, v, vo)
    if not isinstance(d, sp.Piecewise):
        return z3.BoolVal(True)  # a single polynomial piece is continuous everywhere
    pieces = [b.lower(expr.subs(vo, 0)) for expr, _ in d.args]
    return z3.And(*[p == pieces[0] for p in pieces[1:]])


def _v_allow_sound(b: Builder) -> z3.BoolRef:
    gap, vo = b.scene("gap_m", 0.0), b.scene("v_obs_mps")
    b.assume(b.lower(rt.d_safe(b, sp.Integer(0), vo)) <= b.var(gap))
    va = b.define("v_allow_mps", rt.v_allow(b, gap, vo))
    return b.lower(rt.d_safe(b, va, vo)) <= b.var(gap)


def _v_allow_tight(b: Builder) -> z3.BoolRef:
    gap, vo, v = b.scene("gap_m", 0.0), b.scene("v_obs_mps"), b.scene("v_mps", 0.0)
    va = b.define("v_allow_mps", rt.v_allow(b, gap, vo))
    b.assume(b.var(v) > b.var(va))
    return b.lower(rt.d_safe(b, v, vo)) > b.var(gap)


def _v_allow_monotone(b: Builder) -> z3.BoolRef:
    g1, g2, vo = b.scene("gap_1_m", 0.0), b.scene("gap_2_m", 0.0), b.scene("v_obs_mps")
    b.assume(b.var(g1) <= b.var(g2))
    return b.lower(rt.v_allow(b, g1, vo)) <= b.lower(rt.v_allow(b, g2, vo))


def _g_monotone(b: Builder) -> z3.BoolRef:
    """Compositional: v_allow, the template and the cap enter only through their lemmas."""
    v, vo = b.scene("v_ego_mps", 0.0), b.scene("v_obs_mps")
    g1, g2 = b.scene("gap_1_m"), b.scene("gap_2_m")
    b.assume(b.var(g1) <= b.var(g2))
    allowed, templates, caps = [], [], []
    for i, gap in ((1, g1), (2, g2)):
        allowed.append(b.define(f"v_allow_{i}", rt.v_allow(b, sp.Max(gap, 0), vo), abstractable=True))
        templates.append(b.define(f"g_template_{i}", rt.template(b, allowed[-1], v), abstractable=True))
        if b.params.sampled:
            caps.append(b.define(f"u_cap_{i}", rt.u_cap(b, v, gap), abstractable=True))
    floor1, floor2 = b.lower(sp.Max(g1, 0)), b.lower(sp.Max(g2, 0))
    va1, va2 = b.var(allowed[0]), b.var(allowed[1])
    b.lemma("r1.v_allow_monotone_gap", z3.Implies(floor1 <= floor2, va1 <= va2))
    b.lemma("template.monotone_v_stop", z3.Implies(va1 <= va2, b.var(templates[0]) <= b.var(templates[1])))
    for t in templates:
        b.lemma("template.range", z3.And(b.var(t) >= -1, b.var(t) <= 1))
    if caps:
        b.lemma("sampled.cap_monotone_d", b.var(caps[0]) <= b.var(caps[1]))
        for c in caps:
            b.lemma("sampled.cap_range", z3.And(b.var(c) >= -1, b.var(c) <= 1))
    c1, c2 = (caps[0], caps[1]) if caps else (None, None)
    lhs = rt.r1_command(b, templates[0], v, g1, vo, c1)
    rhs = rt.r1_command(b, templates[1], v, g2, vo, c2)
    return b.lower(lhs) <= b.lower(rhs)


def _template_range(b: Builder) -> z3.BoolRef:
    vs, vr = b.scene("v_stop_mps"), b.scene("v_ref_mps", 0.0)
    return _in_unit(b, rt.template(b, vs, vr))


def _template_monotone(b: Builder) -> z3.BoolRef:
    vs1, vs2, vr = b.scene("v_stop_1_mps"), b.scene("v_stop_2_mps"), b.scene("v_ref_mps", 0.0)
    b.assume(b.var(vs1) <= b.var(vs2))
    return b.lower(rt.template(b, vs1, vr)) <= b.lower(rt.template(b, vs2, vr))


def _u_cap_range(b: Builder) -> z3.BoolRef:
    v, d = b.scene("v_ego_mps", 0.0), b.scene("d_m")
    return _in_unit(b, rt.u_cap(b, v, d))


def _cap_monotone(b: Builder) -> z3.BoolRef:
    v, d1, d2 = b.scene("v_ego_mps", 0.0), b.scene("d_1_m"), b.scene("d_2_m")
    b.assume(b.var(d1) <= b.var(d2))
    return b.lower(rt.u_cap(b, v, d1)) <= b.lower(rt.u_cap(b, v, d2))


# ---------------------------------------------------------------------------------------------
# template
def _template_terms(b: Builder) -> tuple[z3.ArithRef, z3.ArithRef, z3.ArithRef]:
    vs, vr = b.scene("v_stop_mps", 0.0), b.scene("v_ref_mps", 0.0)
    return b.var(vs), b.var(vr), b.lower(rt.template(b, vs, vr))


def _template_slack(b: Builder) -> z3.BoolRef:
    vs, vr, g = _template_terms(b)
    b.assume(vr <= vs)
    return g >= 0


def _template_brake(b: Builder) -> z3.BoolRef:
    vs, vr, g = _template_terms(b)
    b.assume(vr > vs)
    return g < 0


# ---------------------------------------------------------------------------------------------
# R5
def _cap_range(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    cap = b.lower(rt.s_max(b, v))
    return z3.And(cap >= b.var(S.s_floor.symbol), cap <= 1)


def _lateral_at_cap(b: Builder) -> z3.BoolRef:
    v = b.scene("v_ego_mps", 0.0)
    cap = b.define("s_max", rt.s_max(b, v))
    b.assume(b.var(cap) > b.var(S.s_floor.symbol))
    limit = b.var(S.a_lat_max.symbol)
    goals = []
    for side in (cap, -cap):
        a = b.lower(rt.a_lat(b, v, side))
        goals.extend([a <= limit, a >= -limit])
    return z3.And(*goals)


# ---------------------------------------------------------------------------------------------
# projection (paper Eqs. 10-11), from the rules table
def _x0(b: Builder, tag: str = "") -> qp.Point:
    return (b.var(b.scene(f"u0{tag}", -1.0, 1.0)), b.var(b.scene(f"s0{tag}", -1.0, 1.0)))


def _qp_feasible(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    return qp.in_set(qp.clamp(_x0(b), g), g)


def _qp_optimal(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = _x0(b)
    x = qp.kkt(b, x0, g, "")
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    return z3.Implies(qp.in_set(y, g), qp.sq_dist(x, x0) <= qp.sq_dist(y, x0))


def _qp_identity(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = _x0(b)
    x = qp.kkt(b, x0, g, "")
    b.assume(qp.in_set(x0, g))
    return z3.And(x[0] == x0[0], x[1] == x0[1])


def _qp_never_widens(b: Builder) -> z3.BoolRef:
    loose = qp.bound_inputs(b)
    tight = qp.bound_inputs(b, "_tight")
    for name in loose:
        b.assume(tight[name] <= loose[name])
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    b.assume(qp.in_set(y, qp.rhs(tight)))
    return z3.And(qp.in_set(y, qp.rhs(loose)), y[0] >= -1, y[0] <= 1, y[1] >= -1, y[1] <= 1)


def _qp_only_slows(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = _x0(b)
    x = qp.kkt(b, x0, g, "")
    return z3.And(x[0] <= x0[0], x[1] * x[1] <= x0[1] * x0[1])


def _qp_non_expansive(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    a, c = _x0(b, "_a"), _x0(b, "_b")
    xa, xc = qp.kkt(b, a, g, "_a"), qp.kkt(b, c, g, "_b")
    return qp.sq_dist(xa, xc) <= qp.sq_dist(a, c)


def _qp_clamp(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = _x0(b)
    xc = qp.clamp(x0, g)
    x = qp.kkt(b, x0, g, "")
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    optimal = z3.Implies(qp.in_set(y, g), qp.sq_dist(xc, x0) <= qp.sq_dist(y, x0))
    return z3.And(qp.in_set(xc, g), optimal, x[0] == xc[0], x[1] == xc[1])


# ---------------------------------------------------------------------------------------------
# sampled data
def _after_period(b: Builder, u: sp.Expr, v: sp.Symbol, d: sp.Symbol) -> sp.Expr:
    """h(v', d') after holding the command u for one period from (v, d), stopping allowed."""
    accel = b.define("a_mps2", plant.acceleration(u))
    vn, dn = plant.one_period(b.sources["sampled.v_next"], b.sources["sampled.d_next"], accel)
    state = {S.v_ref.symbol: v, S.d.symbol: d}
    v1 = b.define("v_next_mps", vn.subs(state, simultaneous=True))
    d1 = b.define("d_next_m", dn.subs(state, simultaneous=True))
    return rt.margin(b, v1, d1)


def _premise(b: Builder) -> tuple[sp.Symbol, sp.Symbol]:
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    h = b.lower(rt.margin(b, v, d))
    b.assume(h >= 0)
    b.witness(h >= WITNESS_PREMISE_M)
    return v, d


def _brake_feasible(rule: str) -> Callable[[Builder], z3.BoolRef]:
    def build(b: Builder) -> z3.BoolRef:
        v, d = _premise(b)
        zero = sp.Integer(0)
        if rule == "r1":  # a static obstacle on the path at gap d
            g = b.define("g_template", rt.r1_template(b, v, d, zero), abstractable=True)
            u = rt.r1_command(b, g, v, d, zero)
        elif rule == "r3":  # a certain red light (P = 1) at R3's hazard distance d
            g = b.define("g_template", rt.r3_template(b, v, d), abstractable=True)
            u = rt.sampled_cap(b, g, v, d)
        else:  # a standing pedestrian (no approach component) at R4's hazard distance d
            g = b.define("g_template", rt.r4_template(b, v, d, zero), abstractable=True)
            u = rt.sampled_cap(b, g, v, d)
        cmd = b.define("u_cmd", u)
        h_next = b.lower(_after_period(b, cmd, v, d))
        b.witness(h_next <= -WITNESS_VIOLATION_M)
        return h_next >= 0

    return build


def _full_brake_invariant(b: Builder) -> z3.BoolRef:
    v, d = _premise(b)
    return b.lower(_after_period(b, sp.Integer(-1), v, d)) >= 0


def _cap_sound(half_period_delay: bool) -> Callable[[Builder], z3.BoolRef]:
    def build(b: Builder) -> z3.BoolRef:
        v, d = _premise(b)
        if half_period_delay:
            b.assume(2 * b.var(S.delta_brake.symbol) >= b.var(S.dt.symbol))
        cmd = b.define("u_cmd", rt.u_cap(b, v, d))
        h_next = b.lower(_after_period(b, cmd, v, d))
        # The replay is a certain red light at d: R3's template must not bind below the cap.
        b.witness(b.witness_term(rt.r3_template(b, v, d)) >= b.var(cmd))
        b.witness(h_next <= -WITNESS_VIOLATION_M)
        return h_next >= 0

    return build


_SAMPLED_WHY = (
    "the profile's values: the obligation is about the shipped guard, its counterexamples replay "
    "through Guard(profile), and with every parameter free the query does not finish in budget"
)
_PREMISE = (
    "state (v, d) with v >= 0 in the brake-safe set h(v, d) >= 0 (sampled derivation: full braking "
    "after the delay stops before the hazard); the most permissive command the rule allows is held "
    "for one period with a(u) = u*a_thr (u >= 0), u*a_brk (u < 0); a car that stops inside the "
    "period stays stopped"
)

CATALOGUE: tuple[Obligation, ...] = (
    Obligation(
        "range.coll",
        "R1 (Eqs. 7-8, §3.2)",
        "-1 <= g_coll <= 1",
        "any ego speed >= 0, obstacle speed and gap (negative gaps included); the sampled cap, "
        "throttle block and emergency cap as the rule applies them",
        _range_coll,
        strategies=("preprocess", "default"),
    ),
    Obligation(
        "range.speed",
        "R2 (Eq. 8, Table 1)",
        "-1 <= g_speed <= 1",
        "any ego speed >= 0 and speed limit > 0",
        _range_speed,
    ),
    Obligation(
        "range.red",
        "R3 (Eq. 8, Table 1)",
        "-1 <= g_red <= 1",
        "any ego speed >= 0 and stop-line distance; confidence P = 1 (the graded bound "
        "1 - P(1 - g) lies between g and 1)",
        _range_red,
    ),
    Obligation(
        "range.ped",
        "R4 (Eq. 8, Table 1)",
        "-1 <= g_ped <= 1",
        "any ego speed >= 0, distance, and approach speed >= 0",
        _range_ped,
    ),
    Obligation(
        "brake.admissible",
        "Eq. 10 (C nonempty: full brake is always allowed)",
        "x = (-1, 0) satisfies every row of D x <= g and the box",
        "one ego speed >= 0 shared by all five rules, every other scene input free",
        _brake_admissible,
        strategies=("preprocess", "default"),
    ),
    Obligation(
        "template.range",
        "Eq. 8",
        "-1 <= g(v_stop, v_ref) <= 1",
        "any safe speed, v_ref >= 0",
        _template_range,
    ),
    Obligation(
        "template.monotone_v_stop",
        "Eq. 8",
        "v_stop_1 <= v_stop_2 implies g(v_stop_1) <= g(v_stop_2) (a larger safe speed never tightens)",
        "any safe speeds, v_ref >= 0",
        _template_monotone,
    ),
    Obligation(
        "template.slack",
        "Eq. 8",
        "v_ref <= v_stop implies g >= 0 (no needless braking)",
        "v_stop >= 0, v_ref >= 0",
        _template_slack,
    ),
    Obligation(
        "template.brake",
        "Eq. 8",
        "v_ref > v_stop implies g < 0 (too fast means braking)",
        "v_stop >= 0, v_ref >= 0",
        _template_brake,
    ),
    Obligation(
        "r1.d_safe_continuous",
        "Eq. 7 (both cases)",
        "the two pieces of d_safe agree at v_obs = 0 (each is a polynomial, so d_safe is continuous)",
        "any ego speed >= 0",
        _d_safe_continuous,
    ),
    Obligation(
        "r1.v_allow_sound",
        "Eq. 7 inverted (R1 step 4)",
        "d_safe(v_allow(gap, v_obs), v_obs) <= gap",
        "gap >= 0, any v_obs, and some speed is safe at all: d_safe(0, v_obs) <= gap",
        _v_allow_sound,
    ),
    Obligation(
        "r1.v_allow_tight",
        "Eq. 7 inverted (R1 step 4)",
        "every speed v > v_allow has d_safe(v) > gap",
        "gap >= 0, any v_obs, v >= 0",
        _v_allow_tight,
    ),
    Obligation(
        "r1.v_allow_monotone_gap",
        "Eq. 7 inverted (R1 step 4)",
        "gap_1 <= gap_2 implies v_allow(gap_1) <= v_allow(gap_2)",
        "gaps >= 0, one v_obs",
        _v_allow_monotone,
    ),
    Obligation(
        "sampled.cap_range",
        "DESIGN §5 (the sampled cap u_cap)",
        "-1 <= u_cap(v, d) <= 1",
        "any speed >= 0 and distance",
        _u_cap_range,
        profiles=("sampled",),
    ),
    Obligation(
        "sampled.cap_monotone_d",
        "DESIGN §5 (the sampled cap u_cap)",
        "d_1 <= d_2 implies u_cap(v, d_1) <= u_cap(v, d_2): a farther hazard never lowers the cap",
        "any speed >= 0 and distances (negative included)",
        _cap_monotone,
        profiles=("sampled",),
    ),
    Obligation(
        "r1.g_monotone_gap",
        "R1 bound (Eqs. 7-8, caps)",
        "gap_1 <= gap_2 implies g_coll(gap_1) <= g_coll(gap_2): more gap never tightens",
        "one ego speed >= 0 and v_obs, any gaps; the bound as the rule computes it; v_allow, the "
        "template and (sampled) the cap enter through their lemmas",
        _g_monotone,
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
        "r5.cap_range",
        "R5 (bicycle model)",
        "s_floor <= s_max(v) <= 1",
        "any speed >= 0",
        _cap_range,
    ),
    Obligation(
        "r5.lateral_accel_at_cap",
        "R5 (bicycle model)",
        "|a_lat(v, ±s_max)| <= A_lat_max",
        "any speed >= 0 where the cap is above its floor (s_max > s_floor)",
        _lateral_at_cap,
    ),
    Obligation(
        "qp.feasible",
        "Eq. 10",
        "the clamp of x0 lies in C (so C is nonempty and the executed command is feasible)",
        "x0 in [-1, 1]^2; u-bounds in [-1, 1] and the steering cap in (0, 1] (range.*, r5.cap_range)",
        _qp_feasible,
    ),
    Obligation(
        "qp.optimal",
        "Eq. 11 (the certificate of nsguard_ref/projection.py)",
        "a KKT point x of the projection of x0 is optimal: |x - x0|^2 <= |y - x0|^2 for all y in C",
        "x0 in [-1, 1]^2, bounds as for qp.feasible; x, lambda satisfy stationarity, lambda >= 0, "
        "primal feasibility and complementarity",
        _qp_optimal,
    ),
    Obligation(
        "qp.identity",
        "Eq. 11",
        "x0 in C implies the projection is x0 (the guard does not touch a safe proposal)",
        "as for qp.optimal",
        _qp_identity,
    ),
    Obligation(
        "qp.never_widens",
        "Eq. 10 (rules table right-hand sides)",
        "bounds' <= bounds (each rule's entry) implies C(bounds') is inside C(bounds), inside U",
        "any two bound vectors in the ranges of qp.feasible",
        _qp_never_widens,
    ),
    Obligation(
        "qp.only_slows",
        "Eq. 11 with the rules table",
        "the projection has u* <= u0 and |s*| <= |s0| (only slows, only straightens)",
        "as for qp.optimal",
        _qp_only_slows,
    ),
    Obligation(
        "qp.non_expansive",
        "Eq. 11",
        "|x*(a) - x*(b)|^2 <= |a - b|^2 for two proposals under the same bounds",
        "as for qp.optimal, for two proposals a, b",
        _qp_non_expansive,
    ),
    Obligation(
        "qp.clamp_equals_projection",
        "Eq. 11, axis-aligned D (licenses the fast clamp)",
        "the clamp lies in C, is optimal over C, and equals every KKT point",
        "as for qp.optimal",
        _qp_clamp,
    ),
    Obligation(
        "sampled.full_brake_invariant",
        "DESIGN §5 (the brake-safe set S)",
        "full brake (u = -1) for one period keeps h >= 0: S is invariant under full braking",
        "state in S; a car that stops inside the period stays stopped",
        _full_brake_invariant,
    ),
    Obligation(
        "sampled.brake_feasible.r1",
        "R1 in discrete time (DESIGN §7)",
        "h(v', d') >= 0 after one period",
        _PREMISE + "; a static obstacle on the path at gap d (R1's throttle block and emergency cap "
        "as the rule applies them)",
        _brake_feasible("r1"),
        parameters="fixed",
        parameters_why=_SAMPLED_WHY,
        timeout_s=20.0,
        findings=MappingProxyType(
            {
                "paper": "Eq. 7's v_allow uses the comfortable a_ego and Eq. 8 maps the speed error to "
                "only part of full brake, so just outside the emergency gap a car at the edge of "
                "the brake-safe set brakes too gently to stay in it for one period.",
            }
        ),
        replay="r1",
    ),
    Obligation(
        "sampled.brake_feasible.r3",
        "R3 in discrete time (DESIGN §7)",
        "h(v', d') >= 0 after one period",
        _PREMISE + "; a red light with confidence P = 1 at R3's hazard distance d (stop line - front "
        "overhang - buffer)",
        _brake_feasible("r3"),
        parameters="fixed",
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
        replay="r3",
    ),
    Obligation(
        "sampled.brake_feasible.r4",
        "R4 in discrete time (DESIGN §7)",
        "h(v', d') >= 0 after one period",
        _PREMISE + "; a standing pedestrian in the corridor at R4's hazard distance d (x - front "
        "overhang - buffer)",
        _brake_feasible("r4"),
        parameters="fixed",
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
        replay="r4",
    ),
    Obligation(
        "sampled.cap_sound",
        "DESIGN §5 (the sampled cap u_cap, any parameters)",
        "holding u_cap(v, d) for one period keeps h >= 0",
        "state in S; every numeric parameter over its valid range; stopping inside the period",
        _cap_sound(half_period_delay=False),
        profiles=("sampled",),
        findings=MappingProxyType(
            {
                "sampled": "u_cap is derived for a car still moving at the end of the period; when "
                "the delay is shorter than half a period (delta_brake < dt/2, not the shipped values) "
                "the cap can ask for a brake that stops the car inside the period beyond the hazard.",
            }
        ),
        replay="cap",
    ),
    Obligation(
        "sampled.cap_sound_half_period_delay",
        "DESIGN §5 (the sampled cap u_cap)",
        "holding u_cap(v, d) for one period keeps h >= 0",
        "as sampled.cap_sound, and an actuation delay of at least half a period "
        "(2 delta_brake >= dt; the shipped 0.3 s >= 0.025 s)",
        _cap_sound(half_period_delay=True),
        profiles=("sampled",),
    ),
)
"""Every obligation, in report order."""


def obligation(name: str) -> Obligation:
    """The catalogue entry called ``name``."""
    for ob in CATALOGUE:
        if ob.name == name:
            return ob
    raise KeyError(f"no obligation {name!r}; known: {', '.join(o.name for o in CATALOGUE)}")

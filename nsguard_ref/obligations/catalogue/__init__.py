"""The proof-obligation catalogue of DESIGN §7, as data.

Each :class:`~nsguard_ref.obligations.model.Obligation` names what it covers, states its goal and
hypotheses in words, and builds its z3 query from the derivations' results (through
:meth:`Builder.compose <nsguard_ref.obligations.builder.Builder.compose>`, which defines the very
composition the running guard evaluates, and :mod:`nsguard_ref.lower.z3`) or from the rules table
(:mod:`~nsguard_ref.obligations.qp_terms`). No formula is written here. ``proofs/README.md``
lists the catalogue with its last results; ``nsguard-ref prove`` discharges it.

Parameters: ``free`` obligations quantify over every numeric parameter's valid range in
``spec/params.toml``; the profile still decides the *choices* (``r1_distance``, ``sampled``). The
whole-step invariants and the cap are free: their nonlinear core is split into small lemmas
(``_CAP_LEMMAS``) that each decide in under a second. Where an invariant is a documented finding
(``paper``, ``rss``, uncertain lights) the parameters are fixed at the profile's values, so the
counterexample replays through that profile's guard (``fixed_for_findings``); the
no-needless-braking obligations under ``sampled`` are still fixed (``_CAP_FIXED_WHY``).
"""

from __future__ import annotations

from collections.abc import Callable
from types import MappingProxyType
from typing import Any

import sympy as sp
import z3

import nsguard_ref.obligations.plant as plant
import nsguard_ref.obligations.qp_terms as qp
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.compositions import Choices, r1_distance
from nsguard_ref.obligations.builder import Builder, exact
from nsguard_ref.obligations.model import Obligation

WITNESS_PREMISE_M = 1e-3
"""A replayable counterexample starts with h >= this (inside the brake-safe set), m."""
WITNESS_VIOLATION_M = 1e-2
"""A replayable counterexample ends the period with h' <= −this (clearly outside), m."""
PIN_SPEED_MPS = 20.0
"""A documented finding's figure is measured as its replay runs — full throttle proposed, no other
rule binding, the worst case of the delay — up to this ego speed (urban driving, m/s), with a
static obstacle, a certain light and a standing pedestrian: beyond, the paper's graded or uncapped
bounds let h' fall without limit (full throttle at any speed), so no single figure would pin it."""


# ---------------------------------------------------------------------------------------------
# the rules' compositions, as the guard runs them
def _r1(b: Builder, v: sp.Expr, gap: sp.Expr, vo: sp.Expr, **kw: Any) -> dict[str, sp.Symbol]:
    """R1's composition over (gap, v_obs, v_ego): the stages the running rule evaluates."""
    return b.compose("R1", {S.gap_signed: gap, S.v_obs: vo, S.v_ego: v}, **kw)


def _r3_at(b: Builder, v: sp.Expr, d: sp.Expr, conf: sp.Expr | float, **kw: Any) -> dict[str, sp.Symbol]:
    """R3's composition for the stop line whose hazard distance (line − overhang − buffer) is ``d``."""
    line = d + S.front_overhang.symbol + S.tl_buffer.symbol
    return b.compose("R3", {S.v_ego: v, S.stop_line: line, S.confidence: conf}, **kw)


def _r4_at(
    b: Builder, v: sp.Expr, d: sp.Expr, y: sp.Expr | float, toward: sp.Expr | float, **kw: Any
) -> dict[str, sp.Symbol]:
    """R4's composition for a pedestrian whose hazard distance (x − overhang − buffer) is ``d``."""
    x = d + S.front_overhang.symbol + S.ped_buffer.symbol
    return b.compose("R4", {S.v_ego: v, S.ped_x: x, S.ped_y: y, S.v_toward: toward}, **kw)


def _template(b: Builder, v_stop: sp.Expr, v_ref: sp.Expr) -> sp.Expr:
    """Eq. 8 as derived (the specification the rules' stages are checked against)."""
    return b.result("template.g_clipped", {S.v_stop: v_stop, S.v_ref: v_ref, S.u_min: -1})


def _v_stop(b: Builder, d: sp.Expr, a_brake: Any) -> sp.Expr:
    return b.result("template.v_stop", {S.d: d, S.a_brake: a_brake.symbol})


def _d_safe(b: Builder, v: sp.Expr, vo: sp.Expr) -> sp.Expr:
    """R1's stopping margin as derived (Eq. 7, or RSS under ``r1_distance = "rss"``)."""
    return r1_distance(Choices.of(b.params), b.result("rss.d_safe_rss", {S.v_ego: v, S.v_obs: vo}))


# ---------------------------------------------------------------------------------------------
# bounds
def _in_unit(b: Builder, expr: sp.Expr) -> z3.BoolRef:
    g = b.lower(expr)
    return z3.And(g >= -1, g <= 1)


def _range_coll(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    return _in_unit(b, _r1(b, v, gap, vo)["g_coll"])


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
    d = _d_safe(b, v, vo)
    if not isinstance(d, sp.Piecewise):
        return z3.BoolVal(True)  # a single polynomial piece is continuous everywhere
    pieces = [b.lower(expr.subs(vo, 0)) for expr, _ in d.args]
    return z3.And(*[p == pieces[0] for p in pieces[1:]])


def _v_allow_of(b: Builder, gap: sp.Symbol, vo: sp.Symbol, suffix: str = "") -> sp.Symbol:
    """The v_allow stage of R1's composition (the stages after it are not built)."""
    return _r1(b, b.scene(f"v_ego{suffix}_mps", 0.0), gap, vo, suffix=suffix, until="v_allow")["v_allow"]


def _v_allow_sound(b: Builder) -> z3.BoolRef:
    gap, vo = b.scene("gap_m", 0.0), b.scene("v_obs_mps")
    b.assume(b.lower(_d_safe(b, sp.Integer(0), vo)) <= b.var(gap))
    va = _v_allow_of(b, gap, vo)
    return b.lower(_d_safe(b, va, vo)) <= b.var(gap)


def _v_allow_tight(b: Builder) -> z3.BoolRef:
    gap, vo, v = b.scene("gap_m", 0.0), b.scene("v_obs_mps"), b.scene("v_mps", 0.0)
    va = _v_allow_of(b, gap, vo)
    b.assume(b.var(v) > b.var(va))
    return b.lower(_d_safe(b, v, vo)) > b.var(gap)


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
            _r1(b, b.scene(f"v_ego{t}_mps", 0.0), gap, vo, suffix=t, until="v_allow", abstract=("v_allow",))[
                "v_allow"
            ]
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
    one = _r1(b, v, gaps[0], vos[0], suffix="_1", abstract=_R1_LEMMA_STAGES)
    two = _r1(b, v, gaps[1], vos[1], suffix="_2", abstract=_R1_LEMMA_STAGES)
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


def _cap_stage(b: Builder, v: sp.Expr, d: sp.Expr, suffix: str, *, abstractable: bool = False) -> z3.ArithRef:
    """R1's sampled-cap stage as the rule runs it, at the hazard distance ``d`` (the derived cap
    when R1's composition has none: the lemma is then only about the derivation)."""
    r1 = b.composition("R1")
    if any(st.name == "u_cap" for st in r1.stages):
        expr = r1.stage("u_cap").expr.xreplace({S.gap_signed.symbol: d, S.v_ego.symbol: v})
    else:
        expr = b.result("sampled.u_cap", {S.v_ref: v, S.d: d})
    return b.var(b.define(f"u_cap{suffix}", expr, abstractable=abstractable))


def _cap_stages_agree(b: Builder) -> z3.BoolRef:
    """R3's and R4's cap stages are R1's cap stage, at the same speed and hazard distance."""
    v, d = b.scene("v_ego_mps", 0.0), b.scene("d_m")
    cap = _cap_stage(b, v, d, "")
    r3, r4 = _r3_at(b, v, d, 1), _r4_at(b, v, d, 0, 0)
    if "u_cap" not in r3 or "u_cap" not in r4:
        return z3.BoolVal(False)  # a rule without its cap under sampled: the guard lost it
    return z3.And(b.var(r3["u_cap"]) == cap, b.var(r4["u_cap"]) == cap)


def _u_cap_range(b: Builder) -> z3.BoolRef:
    c = _cap_stage(b, b.scene("v_ego_mps", 0.0), b.scene("d_m"), "")
    return z3.And(c >= -1, c <= 1)


def _cap_monotone(b: Builder) -> z3.BoolRef:
    v, d1, d2 = b.scene("v_ego_mps", 0.0), b.scene("d_1_m"), b.scene("d_2_m")
    b.assume(b.var(d1) <= b.var(d2))
    return _cap_stage(b, v, d1, "_1") <= _cap_stage(b, v, d2, "_2")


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


# ---------------------------------------------------------------------------------------------
# projection (paper Eqs. 10-11), from the rules table
def _x0(b: Builder, tag: str = "") -> qp.Point:
    return (b.var(b.scene(f"u0{tag}", -1.0, 1.0)), b.var(b.scene(f"s0{tag}", -1.0, 1.0)))


def _qp_feasible(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    return qp.in_set(qp.clamp(_x0(b), g), g)


def _qp_optimal(b: Builder) -> z3.BoolRef:
    """Compositional: the projection argument over the shipped rows, its identity and row signs
    entering as instances of qp.projection_identity.m<rows> and qp.kkt_row_signs."""
    bounds = qp.bound_symbols(b)
    g = qp.rhs({name: b.var(sym) for name, sym in bounds.items()})
    x0_sym = (b.scene("u0", -1.0, 1.0), b.scene("s0", -1.0, 1.0))
    x0 = (b.var(x0_sym[0]), b.var(x0_sym[1]))
    cert = qp.certified(b, qp.augmented(), g, x0, "")
    y, y_sym = qp.point(b, "y")
    arg = qp.projection_argument(
        b, qp.rows_sym(), qp.rhs_sym(bounds), x0_sym, cert.x_sym, cert.lam_sym, y_sym
    )
    b.lemma(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", arg.identity)
    for fact in arg.rows:
        b.lemma("qp.kkt_row_signs", fact)
    return z3.Implies(qp.in_set(y, g), arg.dist_x <= arg.dist_y)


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
    x0 = (b.var(b.scene("u0")), b.var(b.scene("s0")))  # any proposal, inside U or not
    x = qp.kkt(b, x0, qp.rhs(tight), "")
    return z3.And(qp.rules_hold(x, tight), qp.rules_hold(x, loose), qp.in_box(x))


def _qp_only_slows(b: Builder) -> z3.BoolRef:
    g = qp.rhs(qp.bound_inputs(b))
    x0 = _x0(b)
    x = qp.kkt(b, x0, g, "")
    return z3.And(x[0] <= x0[0], x[1] * x[1] <= x0[1] * x0[1])


def _two_arguments(
    b: Builder, rows: Any, rhs: Any, a: Any, c: Any, p: Any, q: Any, lam_p: Any, lam_q: Any
) -> tuple[qp.ProjectionArgument, qp.ProjectionArgument]:
    """The projection argument for p (of a) against q, and for q (of c) against p."""
    first = qp.projection_argument(b, rows, rhs, a, p, lam_p, q, "_1")
    second = qp.projection_argument(b, rows, rhs, c, q, lam_q, p, "_2")
    return first, second


def _qp_non_expansive(b: Builder) -> z3.BoolRef:
    """Compositional: the projection argument of each certified point against the other (their
    identities and row signs as lemmas) and qp.firm_identity."""
    bounds = qp.bound_symbols(b)
    g = qp.rhs({name: b.var(sym) for name, sym in bounds.items()})
    a_sym = (b.scene("u0_a", -1.0, 1.0), b.scene("s0_a", -1.0, 1.0))
    c_sym = (b.scene("u0_b", -1.0, 1.0), b.scene("s0_b", -1.0, 1.0))
    pa = qp.certified(b, qp.augmented(), g, (b.var(a_sym[0]), b.var(a_sym[1])), "_a")
    pc = qp.certified(b, qp.augmented(), g, (b.var(c_sym[0]), b.var(c_sym[1])), "_b")
    rows, rhs = qp.rows_sym(), qp.rhs_sym(bounds)
    first, second = _two_arguments(b, rows, rhs, a_sym, c_sym, pa.x_sym, pc.x_sym, pa.lam_sym, pc.lam_sym)
    for arg in (first, second):
        b.lemma(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", arg.identity)
        for fact in arg.rows:
            b.lemma("qp.kkt_row_signs", fact)
    firm, dist_ac = qp.firm_identity(b, a_sym, c_sym, pa.x_sym, pc.x_sym, first, second)
    b.lemma("qp.firm_identity", firm)
    return first.dist_yx <= dist_ac


def _qp_firm_identity(b: Builder) -> z3.BoolRef:
    """qp.firm_identity's statement over free points (the two arguments' definitions, no
    certificate: an algebraic identity)."""
    a, c, p, q = (qp.point(b, n)[1] for n in ("a", "c", "p", "q"))
    lam = [[b.scene(f"lambda{t}_{i}") for i in range(len(qp.augmented()))] for t in ("_p", "_q")]
    bounds = qp.bound_symbols(b)
    first, second = _two_arguments(b, qp.rows_sym(), qp.rhs_sym(bounds), a, c, p, q, lam[0], lam[1])
    return qp.firm_identity(b, a, c, p, q, first, second)[0]


def _clamp_optimal(xc: qp.Point, x0: qp.Point, y: qp.Point, g: list[z3.ArithRef]) -> z3.BoolRef:
    """The clamp xc of x0 lies in C and no y in C is nearer x0 (qp.clamp_optimal's statement)."""
    return z3.And(qp.in_set(xc, g), z3.Implies(qp.in_set(y, g), qp.sq_dist(xc, x0) <= qp.sq_dist(y, x0)))


def _qp_clamp_axis(b: Builder) -> z3.BoolRef:
    x, lo, hi, y = (b.var(b.scene(n)) for n in ("x", "lo", "hi", "y"))
    return qp.clamp_axis_fact(x, lo, hi, y)


def _qp_clamp_optimal(b: Builder) -> z3.BoolRef:
    """Compositional: the clamp lies in C (qp.feasible) and, axis by axis, is no farther from x0
    than any y between that axis's bounds (qp.clamp_axis); C's rows bound each axis of y."""
    g = qp.rhs(qp.bound_inputs(b))
    x0 = _x0(b)
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    b.lemma("qp.feasible", qp.in_set(qp.clamp(x0, g), g))
    for axis in (0, 1):
        b.lemma("qp.clamp_axis", qp.clamp_axis_fact(x0[axis], *qp.axis_bounds(g, axis), y[axis]))
    return _clamp_optimal(qp.clamp(x0, g), x0, y, g)


def _qp_clamp(b: Builder) -> z3.BoolRef:
    """Compositional: the clamp is optimal (qp.clamp_optimal, against any y and against the
    certified x), and the projection argument for x against the clamp (its identity and row signs
    as lemmas) leaves no room for a second optimum."""
    bounds = qp.bound_symbols(b)
    g = qp.rhs({name: b.var(sym) for name, sym in bounds.items()})
    x0_sym = (b.scene("u0", -1.0, 1.0), b.scene("s0", -1.0, 1.0))
    x0 = (b.var(x0_sym[0]), b.var(x0_sym[1]))
    xc = qp.clamp(x0, g)
    cert = qp.certified(b, qp.augmented(), g, x0, "")
    c, c_sym = qp.point(b, "c")  # the clamp, named
    b.assume(z3.And(c[0] == xc[0], c[1] == xc[1]))
    y = (b.var(b.scene("y_u")), b.var(b.scene("y_s")))
    b.lemma("qp.clamp_optimal", _clamp_optimal(xc, x0, y, g))
    b.lemma("qp.clamp_optimal", _clamp_optimal(xc, x0, cert.x, g))
    arg = qp.projection_argument(
        b, qp.rows_sym(), qp.rhs_sym(bounds), x0_sym, cert.x_sym, cert.lam_sym, c_sym
    )
    b.lemma(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", arg.identity)
    for fact in arg.rows:
        b.lemma("qp.kkt_row_signs", fact)
    b.assume(arg.dist_y == qp.sq_dist(xc, x0))  # dist_y is |c - x0|^2 by its definition, c = xc
    b.assume(arg.dist_x == qp.sq_dist(cert.x, x0))
    optimal = z3.Implies(qp.in_set(y, g), qp.sq_dist(xc, x0) <= qp.sq_dist(y, x0))
    return z3.And(qp.in_set(xc, g), optimal, cert.x[0] == xc[0], cert.x[1] == xc[1])


def _qp_certificate_is_projection(m: int) -> Callable[[Builder], z3.BoolRef]:
    """Any (x, λ) the certificate predicate accepts is the projection onto a general C (m rows)."""

    def build(b: Builder) -> z3.BoolRef:
        C = qp.general_set(b, m)
        x0, x0_sym = qp.point(b, "x0")
        cert = qp.certified(b, C.rows, C.rhs, x0, "")
        y, y_sym = qp.point(b, "y")
        arg = qp.projection_argument(b, C.rows_sym(), C.rhs_sym(), x0_sym, cert.x_sym, cert.lam_sym, y_sym)
        b.lemma(f"qp.projection_identity.m{m}", arg.identity)
        for fact in arg.rows:
            b.lemma("qp.kkt_row_signs", fact)
        x, competitor = cert.x, C.contains(y)
        different = z3.Or(y[0] != x[0], y[1] != x[1])
        return z3.And(
            qp.in_polytope(C.D, C.g, x),
            qp.in_box(x),
            z3.Implies(competitor, arg.dist_x <= arg.dist_y),
            z3.Implies(z3.And(competitor, different), arg.dist_x < arg.dist_y),
        )

    return build


def _qp_projection_identity(m: int) -> Callable[[Builder], z3.BoolRef]:
    def build(b: Builder) -> z3.BoolRef:
        C = qp.general_set(b, m)
        _, x0 = qp.point(b, "x0")
        _, x = qp.point(b, "x")
        lam = [b.scene(f"lambda_{i}") for i in range(m + len(qp.BOX))]
        _, y = qp.point(b, "y")
        return qp.projection_argument(b, C.rows_sym(), C.rhs_sym(), x0, x, lam, y).identity

    return build


def _qp_kkt_row_signs(b: Builder) -> z3.BoolRef:
    row, b_i, lam = (b.scene("a_u"), b.scene("a_s")), b.scene("b"), b.scene("lambda")
    _, x = qp.point(b, "x")
    _, y = qp.point(b, "y")
    return qp.row_argument(b, row, b_i, lam, x, y, "")[2]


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
    x0 = _x0(b)
    b.witness(z3.And(x0[0] == 1, x0[1] == 0))  # ... and proposes full throttle, straight
    b.pin_domain(z3.And(x0[0] == 1, x0[1] == 0))
    return qp.kkt(b, x0, qp.rhs(bounds), "")


def _step_respects_every_rule(b: Builder) -> z3.BoolRef:
    bounds = qp.bound_inputs(b)
    u, s = qp.kkt(b, _x0(b), qp.rhs(bounds), "")
    limits = [u <= bounds[name] for name in BOUND_NAMES if name != "lat"]
    return z3.And(*limits, s <= bounds["lat"], -s <= bounds["lat"], u >= -1, u <= 1, s >= -1, s <= 1)


def _step_emergency(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    g = b.var(_r1(b, v, gap, vo, abstract=_CAPPED)["g_coll"])
    b.assume(b.var(gap) <= b.var(S.d_emergency.symbol))
    u, _ = _executed(b, {"coll": g})
    return u == -1


def _step_throttle_block(b: Builder) -> z3.BoolRef:
    v, gap, vo = b.scene("v_ego_mps", 0.0), b.scene("gap_m"), b.scene("v_obs_mps")
    r1 = _r1(b, v, gap, vo, abstract=_CAPPED)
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
        b.assume(b.var(v) <= b.lower(_v_stop(b, line, S.a_brake_max)))
    stages = _r3_at(b, v, d, 1, abstract=("u_cap",))
    if "u_cap" in stages:
        cap = b.var(stages["u_cap"])
        b.lemma("sampled.cap_range", z3.And(cap >= -1, cap <= 1))
    return v, d, b.var(stages["g_red"])


def _step_red_brakes(b: Builder) -> z3.BoolRef:
    v, d, g = _red_ahead(b)
    b.assume(b.var(v) > b.lower(_v_stop(b, d, S.a_red)))
    u, _ = _executed(b, {"red": g})
    return u < 0


def _step_red_full_brake(b: Builder) -> z3.BoolRef:
    v, d, g = _red_ahead(b)
    b.assume(b.var(v) - b.lower(_v_stop(b, d, S.a_red)) >= b.var(S.v_comfort.symbol))
    u, _ = _executed(b, {"red": g})
    return u == -1


def _step_ped_brakes(b: Builder) -> z3.BoolRef:
    v, d, toward = b.scene("v_ego_mps", 0.0), b.scene("d_m"), b.scene("v_toward_mps")
    b.assume(b.lower(d + S.front_overhang.symbol + S.ped_buffer.symbol) > 0)  # ahead: a candidate
    g = b.var(_r4_at(b, v, d, 0, toward, abstract=("u_cap",))["g_ped"])
    closing = b.var(v) + z3.If(b.var(toward) > 0, b.var(toward), 0)
    b.assume(closing > b.lower(_v_stop(b, d, S.a_ped)))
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


# ---------------------------------------------------------------------------------------------
# sampled data, with actuation delay (derivations/sampled.py; the plant of obligations/plant.py)
def _margin(b: Builder, v: sp.Expr, d: sp.Expr) -> sp.Expr:
    """h(v, d) at decision time (RSS form: the worst case of the commands in flight), m."""
    return b.result("sampled.h", {S.v_ref: v, S.d: d})


def _margin_act(b: Builder, v: sp.Expr, d: sp.Expr) -> sp.Expr:
    """h_act(v, d) when a command acts: full braking begun now stops before the hazard, m."""
    return b.result("sampled.h_act", {S.v_ref: v, S.d: d})


def _after_period(
    b: Builder,
    u: sp.Expr,
    v: sp.Symbol,
    d: sp.Symbol,
    tag: str = "",
    period: sp.Expr | None = None,
    abstractable: bool = False,
) -> tuple[sp.Symbol, sp.Symbol]:
    """(v', d') after holding the command u from the actuation state (v, d) for one period (or
    ``period``), stopping allowed."""
    accel = b.define(f"a{tag}_mps2", plant.acceleration(u))
    return _after_accel(b, accel, v, d, tag, period, abstractable)


def _after_accel(
    b: Builder,
    accel: sp.Expr,
    v: sp.Expr,
    d: sp.Expr,
    tag: str = "",
    period: sp.Expr | None = None,
    abstractable: bool = False,
) -> tuple[sp.Symbol, sp.Symbol]:
    """(v', d') after holding the acceleration ``accel`` from (v, d) for one period (or ``period``),
    stopping allowed (the plant of :mod:`~nsguard_ref.obligations.plant`)."""
    vn, dn = plant.one_period(b.sources["sampled.v_next"], b.sources["sampled.d_next"], accel)
    state = {S.v_ref.symbol: v, S.d.symbol: d}
    if period is not None:
        state[S.dt.symbol] = period
    v1 = b.define(f"v{tag}_next_mps", vn.subs(state, simultaneous=True), abstractable=abstractable)
    d1 = b.define(f"d{tag}_next_m", dn.subs(state, simultaneous=True), abstractable=abstractable)
    return v1, d1


def _worst_state(
    b: Builder, v: sp.Expr, d: sp.Expr, tag: str = "", abstractable: bool = False
) -> tuple[sp.Symbol, sp.Symbol]:
    """The worst case of the delay from the decision state (v, d): the plant at full throttle for
    delta (:func:`~nsguard_ref.obligations.plant.worst_in_flight`)."""
    vn, dn = plant.worst_in_flight(b.sources["sampled.v_next"], b.sources["sampled.d_next"])
    state = {S.v_ref.symbol: v, S.d.symbol: d}
    vw = b.define(f"v{tag}_worst_mps", vn.subs(state, simultaneous=True), abstractable=abstractable)
    dw = b.define(f"d{tag}_worst_m", dn.subs(state, simultaneous=True), abstractable=abstractable)
    return vw, dw


def _in_flight(b: Builder, v: sp.Symbol, d: sp.Symbol) -> tuple[sp.Symbol, sp.Symbol, sp.Symbol, sp.Symbol]:
    """The state (v_act, d_act) when this step's command acts, after the commands in flight: any
    state the delay can reach (no faster than the worst case (v_worst, d_worst) of full throttle,
    no nearer) from which full braking still stops before the hazard — the inductive invariant J.
    The replay takes the worst case. Returns (v_act, d_act, v_worst, d_worst)."""
    vp, dp = b.scene("v_act_mps", 0.0), b.scene("d_act_m")
    vw, dw = _worst_state(b, v, d)
    v_worst, d_worst = b.var(vw), b.var(dw)
    b.assume(z3.And(b.var(vp) <= v_worst, b.var(dp) >= d_worst, b.var(dp) <= b.var(d)))
    h = b.lower(_margin_act(b, vp, dp))
    b.assume(h >= 0)
    b.witness(z3.And(b.var(vp) == v_worst, b.var(dp) == d_worst, h >= WITNESS_PREMISE_M))
    b.pin_domain(z3.And(b.var(vp) == v_worst, b.var(dp) == d_worst))
    return vp, dp, vw, dw


def _keeps_invariant(
    b: Builder, u: sp.Expr, vp: sp.Symbol, dp: sp.Symbol, abstractable: bool = False
) -> z3.BoolRef:
    """J after the period (h_act(v', d') >= 0, the measure) and no intersample crossing: the
    hazard is not passed at any time tau in [0, dt] of the period."""
    v1, d1 = _after_period(b, u, vp, dp, abstractable=abstractable)
    h_next = b.var(b.define("h_next_m", _margin_act(b, v1, d1), abstractable=abstractable))
    b.measure(h_next)
    b.witness(h_next <= -WITNESS_VIOLATION_M)
    tau = b.scene("tau_s", 0.0)
    b.assume(b.var(tau) <= b.var(S.dt.symbol))
    _, d_tau = _after_period(b, u, vp, dp, "_tau", tau, abstractable=abstractable)
    return z3.And(h_next >= 0, b.var(d_tau) >= 0)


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
            stages = _r1(b, v, d, vo, abstract=_CAPPED)
            name, g = "coll", stages["g_coll"]
        elif rule in ("r3", "r3_uncertain"):  # a red light at R3's hazard distance d
            d, conf = b.scene("d_m"), b.scene("confidence", 0.0, 1.0)
            sure = b.var(conf) >= b.var(S.p_cap_min.symbol)
            b.assume(sure if rule == "r3" else z3.Not(sure))
            top = b.var(conf) == 1 if rule == "r3" else b.var(conf) == 0
            b.witness(top)
            pinned = [top]
            hazard = d
            stages = _r3_at(b, v, d, conf, abstract=_CAPPED)
            name, g = "red", stages["g_red"]
        else:  # a pedestrian straight ahead at R4's hazard distance d, standing or walking away
            d, toward = b.scene("d_m"), b.scene("v_toward_mps", high=0.0)
            b.assume(b.lower(d + S.front_overhang.symbol + S.ped_buffer.symbol) > 0)
            b.witness(b.var(toward) == 0)
            pinned = [b.var(toward) == 0]
            hazard = d
            stages = _r4_at(b, v, d, 0, toward, abstract=_CAPPED)
            name, g = "ped", stages["g_ped"]
        vp, dp, _, _ = _in_flight(b, v, hazard)
        b.pin_domain(z3.And(b.var(v) <= PIN_SPEED_MPS, *pinned))
        u, _ = _executed(b, {name: b.var(g)})
        cmd = sp.Symbol("u_star", real=True)
        b.bind(cmd, u)
        capped = "u_cap" in stages
        goal = _keeps_invariant(b, cmd, vp, dp, abstractable=capped)
        if capped:
            own = b.var(stages["u_cap"])
            b.lemma("sampled.cap_range", z3.And(own >= -1, own <= 1))
            at_d = own if rule == "r1" else _cap_stage(b, v, d, "_r1", abstractable=True)
            if rule != "r1":
                b.lemma("sampled.cap_stages_agree", own == at_d)
            at_hazard = at_d
            if rule == "r1":
                at_hazard = _cap_stage(b, v, hazard, "_hazard", abstractable=True)
                b.lemma("sampled.cap_monotone_d", z3.Implies(b.var(d) <= b.var(hazard), at_d <= at_hazard))
            b.lemma("sampled.cap_sound", z3.Implies(u <= at_hazard, goal))
        return goal

    return build


def _full_throttle_safe(b: Builder, v: sp.Symbol, d: sp.Expr, tag: str) -> z3.BoolRef:
    """Full throttle for a period, after the worst case of the delay, keeps h_act >= 0 (no hazard
    within reach of this step)."""
    vw, dw = _worst_state(b, v, d, tag)
    v1, d1 = _after_period(b, sp.Integer(1), vw, dw, tag)
    return b.lower(_margin_act(b, v1, d1)) >= 0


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
            b.assume(b.lower(_d_safe(b, v + S.v_comfort.symbol, vo)) <= b.var(d))
            return b.var(_r1(b, v, d, vo)["g_coll"]) == 1
        a_brake = S.a_red if rule == "r3" else S.a_ped
        b.assume(comfort <= b.lower(_v_stop(b, d, a_brake)))
        g = _r3_at(b, v, d, 1)["g_red"] if rule == "r3" else _r4_at(b, v, d, 0, 0)["g_ped"]
        return b.var(g) == 1

    return build


def _full_brake_invariant(b: Builder) -> z3.BoolRef:
    vp, dp = b.scene("v_act_mps", 0.0), b.scene("d_act_m")
    b.assume(b.lower(_margin_act(b, vp, dp)) >= 0)
    v1, d1 = _after_period(b, sp.Integer(-1), vp, dp)
    return b.lower(_margin_act(b, v1, d1)) >= 0


# -- the lemma tree of the cap, every parameter free -----------------------------------------------
def _h_after(
    b: Builder, accel: sp.Expr, v: sp.Expr, d: sp.Expr, tag: str, abstractable: bool = False
) -> sp.Symbol:
    """h_act after one period at ``accel`` from the actuation state (v, d), as a named definition."""
    v1, d1 = _after_accel(b, accel, v, d, tag, abstractable=abstractable)
    return b.define(f"h{tag}_next_m", _margin_act(b, v1, d1), abstractable=abstractable)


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
    cap = _cap_stage(b, v, d, "")
    a_cap = b.var(_cap_accel(b, *_worst_state(b, v, d)))
    a_u = b.var(b.define("a_mps2", plant.acceleration(u)))
    b.assume(z3.And(b.var(u) <= cap, b.var(u) > -1))
    return z3.And(a_u <= a_cap, a_cap > _braking_floor(b))


def _cap_units_converse(b: Builder) -> z3.BoolRef:
    """... and back: a command asking for at most a_cap (at the worst case of the delay) is at most
    R1's cap stage."""
    v, d = b.scene("v_mps", 0.0), b.scene("d_m")
    u = b.scene("u", -1.0, 1.0)
    a_cap = b.var(_cap_accel(b, *_worst_state(b, v, d)))
    b.assume(b.var(b.define("a_mps2", plant.acceleration(u))) <= a_cap)
    return b.var(u) <= _cap_stage(b, v, d, "")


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
    _, d_tau = _after_accel(b, a, v, d, "_tau", tau)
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
    vp, dp, vw, dw = _in_flight(b, v, d)
    cap = _cap_stage(b, v, d, "", abstractable=True)
    u = b.scene("u", -1.0, 1.0)
    b.assume(b.var(u) <= cap)
    goal = _keeps_invariant(b, u, vp, dp, abstractable=True)
    a_cap_sym = _cap_accel(b, vw, dw, abstractable=True)
    a_cap = b.var(a_cap_sym)
    h_cap_here = b.var(_h_after(b, a_cap_sym, vp, dp, "_cap_here", abstractable=True))
    h_cap_worst = b.var(_h_after(b, a_cap_sym, vw, dw, "_cap_worst", abstractable=True))
    a_u, h_next = b.var(sp.Symbol("a_mps2", real=True)), b.var(sp.Symbol("h_next_m", real=True))
    d_tau, tau = b.var(sp.Symbol("d_tau_next_m", real=True)), b.var(sp.Symbol("tau_s", real=True))
    lo, h_here = _braking_floor(b), b.lower(_margin_act(b, vp, dp))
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
    vw, dw = _worst_state(b, v, d)
    b.assume(b.lower(_margin_act(b, vw, dw)) >= 0)
    u = b.scene("u", -1.0, 1.0)
    a_sym = b.define("a_mps2", plant.acceleration(u))
    a_u = b.var(a_sym)
    h_next = b.var(_h_after(b, a_sym, vw, dw, "", abstractable=True))
    b.assume(h_next >= 0)
    cap = _cap_stage(b, v, d, "", abstractable=True)
    a_cap = b.var(_cap_accel(b, vw, dw, abstractable=True))
    lo = _braking_floor(b)
    b.lemma("sampled.cap_maximal", z3.Implies(z3.And(b.var(vw) >= 0, a_u >= lo, h_next >= 0), a_u <= a_cap))
    b.lemma("sampled.cap_units_converse", z3.Implies(a_u <= a_cap, b.var(u) <= cap))
    return b.var(u) <= cap


_SAMPLED_WHY = (
    "the profile's values: the obligation is about the shipped guard, its counterexamples replay "
    "through Guard(profile), and with every parameter free the query does not finish in budget"
)
_IN_FLIGHT = (
    "plant with actuation delay: this step's command acts after the commands in flight, from a "
    "state the delay can reach (no faster than v + a_thr delta, no nearer than d - v delta - "
    "a_thr delta²/2, no farther than d) from which full braking stops before the hazard (J: "
    "h_act >= 0); it is held "
    "for one period with a(u) = u*a_thr (u >= 0), u*a_brk (u < 0); a car that stops inside the "
    "period stays stopped"
)
_OUT_OF_REACH = (
    "; under sampled, full throttle for one period after the worst case of the delay keeps "
    "h_act >= 0; the rule's composition as it runs"
)
_CAP_FIXED_WHY = (
    "the profile's values: the whole bound of the rule (template, grading, the cap under sampled) "
    "with every parameter free is not split into lemmas the way sampled.cap_sound is; each "
    "profile's own values are proved"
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

_OUT_OF_REACH_CASES: tuple[tuple[str, str, str], ...] = (
    (
        "r1",
        "R1 (Eqs. 7-8)",
        "an obstacle pulling away clearly (v_obs - v_ego > v_pull), beyond the emergency gap, with "
        "d_safe(v_ego + v_comfort, v_obs) <= gap" + _OUT_OF_REACH,
    ),
    ("r2", "R2 (Table 1)", "v_ego + v_comfort <= v_limit; the rule's composition as it runs"),
    ("r3", "R3 (Eq. 8)", "a certain red light with v_ego + v_comfort <= v_stop(d, a_red)" + _OUT_OF_REACH),
    (
        "r4",
        "R4 (Table 1)",
        "a standing pedestrian straight ahead with v_ego + v_comfort <= v_stop(d, a_ped)" + _OUT_OF_REACH,
    ),
)
"""Each rule's hazard out of reach: (rule, covers, assumptions) of tight.no_needless_braking.*."""


_ACTUATION = "any actuation state: speed v >= 0, hazard distance d (negative included)"
_CAP_LEMMAS: tuple[Obligation, ...] = tuple(
    Obligation(
        name,
        "DESIGN §5, §11 (the sampled cap: a lemma of sampled.cap_sound / tight.cap)",
        statement,
        assumptions + "; every numeric parameter over its range",
        build,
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
            f"tight.no_needless_braking.{rule}",
            f"{covers}, DESIGN §11 (tightness)",
            "a hazard out of reach imposes nothing: the bound is exactly 1 (an always-brake rule fails here)",
            assumptions,
            _no_needless_braking(rule),
            parameters="fixed",
            parameters_why=_CAP_FIXED_WHY,
            strategies=("preprocess", "default"),
            timeout_s=20.0,
        )
        for rule, covers, assumptions in _OUT_OF_REACH_CASES
    )


CATALOGUE: tuple[Obligation, ...] = (
    Obligation(
        "range.coll",
        "R1 (Eqs. 7-8, §3.2)",
        "-1 <= g_coll <= 1",
        "any ego speed >= 0, obstacle speed and gap (negative gaps included); R1's composition as "
        "the rule runs it (v_allow, template, sampled cap, throttle block, emergency cap)",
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
        "any ego speed >= 0, stop-line distance and confidence P in [0, 1]; R3's composition as the "
        "rule runs it (grading, stop line passed, dilemma option)",
        _range_red,
    ),
    Obligation(
        "range.ped",
        "R4 (Eq. 8, Table 1)",
        "-1 <= g_ped <= 1",
        "any ego speed >= 0, pedestrian position and speed toward the ego; R4's composition as the "
        "rule runs it (corridor, closing speed, sampled cap)",
        _range_ped,
    ),
    Obligation(
        "brake.admissible",
        "Eq. 10 (C nonempty: full brake is always allowed)",
        "x = (-1, 0) satisfies every row of D x <= g and the box",
        "each rule's bound in the range its range obligation proves for its composition",
        _brake_admissible,
        lemmas=("range.coll", "range.speed", "range.red", "range.ped", "r5.cap_range"),
    ),
    Obligation(
        "template.range",
        "Eq. 8",
        "-1 <= g(v_stop, v_ref) <= 1 for R1's template stage",
        "any safe speed, v_ref >= 0 (the stage as R1's composition writes it, v_stop := v_allow)",
        _template_range,
    ),
    Obligation(
        "template.monotone_v_stop",
        "Eq. 8",
        "v_stop_1 <= v_stop_2 implies g(v_stop_1) <= g(v_stop_2) (a larger safe speed never tightens)",
        "any safe speeds, v_ref >= 0 (R1's template stage as its composition writes it)",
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
        "template.full_brake",
        "Eq. 8",
        "v_ref - v_stop >= v_comfort implies g = -1 (a speed error of v_comfort is full brake)",
        "v_stop >= 0, v_ref >= 0",
        _template_full_brake,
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
        "d_safe(v_allow(gap, v_obs), v_obs) <= gap, for R1's v_allow stage against the derived d_safe",
        "gap >= 0, any v_obs, and some speed is safe at all: d_safe(0, v_obs) <= gap",
        _v_allow_sound,
    ),
    Obligation(
        "r1.v_allow_tight",
        "Eq. 7 inverted (R1 step 4)",
        "every speed v > v_allow (R1's stage) has d_safe(v) > gap (the derived distance)",
        "gap >= 0, any v_obs, v >= 0",
        _v_allow_tight,
    ),
    Obligation(
        "r1.v_allow_monotone_gap",
        "Eq. 7 inverted (R1 step 4)",
        "gap_1 <= gap_2 implies v_allow(gap_1) <= v_allow(gap_2) (R1's stage)",
        "any gaps (negative included), one v_obs",
        _v_allow_monotone,
    ),
    *[
        Obligation(
            f"r1.v_allow_monotone_v_obs.{side}_0",
            "Eq. 7 inverted (R1 step 4; a lemma of r1.v_allow_monotone_v_obs)",
            f"v_obs_1 <= v_obs_2 {'<= 0' if side == 'below' else 'with 0 <= v_obs_1'} implies "
            "v_allow(v_obs_1) <= v_allow(v_obs_2) (R1's stage)",
            f"any gap, obstacle speeds {side} 0",
            _v_allow_monotone_vobs_side(side),
            strategies=("preprocess", "default"),
        )
        for side in ("below", "above")
    ],
    Obligation(
        "r1.v_allow_monotone_v_obs",
        "Eq. 7 inverted (R1 step 4)",
        "v_obs_1 <= v_obs_2 implies v_allow(v_obs_1) <= v_allow(v_obs_2) (R1's stage)",
        "any gap and obstacle speeds; r1.v_allow_monotone_v_obs.below_0 and .above_0 enter as "
        "lemmas (through v_obs = 0 when the speeds straddle it)",
        _v_allow_monotone_vobs,
        strategies=("preprocess", "default"),
        lemmas=("r1.v_allow_monotone_v_obs.below_0", "r1.v_allow_monotone_v_obs.above_0"),
    ),
    Obligation(
        "sampled.cap_range",
        "DESIGN §5 (the sampled cap u_cap)",
        "-1 <= u_cap(v, d) <= 1 for R1's cap stage",
        "any speed >= 0 and distance",
        _u_cap_range,
        profiles=("sampled",),
    ),
    Obligation(
        "sampled.cap_monotone_d",
        "DESIGN §5 (the sampled cap u_cap)",
        "d_1 <= d_2 implies u_cap(v, d_1) <= u_cap(v, d_2) for R1's cap stage: a farther hazard never "
        "lowers the cap",
        "any speed >= 0 and distances (negative included)",
        _cap_monotone,
        profiles=("sampled",),
    ),
    Obligation(
        "r1.g_monotone_gap",
        "R1 bound (Eqs. 7-8, caps)",
        "gap_1 <= gap_2 implies g_coll(gap_1) <= g_coll(gap_2): more gap never tightens",
        "one ego speed >= 0 and v_obs, any gaps; R1's composition as the rule runs it; v_allow, the "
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
        "r1.g_monotone_v_obs",
        "R1 bound (Eqs. 7-8, caps), DESIGN §11 R1 velocity",
        "v_obs_1 <= v_obs_2 implies g_coll(v_obs_1) <= g_coll(v_obs_2): a faster-closing obstacle "
        "never loosens R1, so using a reported closing speed is never less conservative than "
        "taking the obstacle as static",
        "one ego speed >= 0 and gap, any obstacle speeds; R1's composition as the rule runs it; "
        "v_allow, the template and the cap enter through their lemmas",
        _g_monotone_vobs,
        strategies=("preprocess", "default"),
        lemmas=(
            "r1.v_allow_monotone_v_obs",
            "template.monotone_v_stop",
            "template.range",
            "sampled.cap_range",
        ),
    ),
    Obligation(
        "r5.cap_range",
        "R5 (bicycle model)",
        "s_floor <= s_max(v) <= 1 (R5's composition)",
        "any speed >= 0, any wheelbase in its range",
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
        "Eq. 11, the shipped rules table (the certificate of nsguard_ref/projection.py)",
        "a point x the certificate accepts is optimal: |x - x0|^2 <= |y - x0|^2 for all y in C",
        "x0 in [-1, 1]^2, bounds as for qp.feasible; (x, lambda) satisfies the runtime's certificate "
        "predicate (nsguard_ref.certificate.holds, lowered to z3) over the shipped rows; "
        f"qp.projection_identity.m{qp.GENERAL_ROWS[0]} and qp.kkt_row_signs enter as lemmas",
        _qp_optimal,
        lemmas=(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", "qp.kkt_row_signs"),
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
        "Eqs. 10-11 (rules table right-hand sides, the executed command)",
        "bounds' <= bounds (each rule's entry) implies the command certified under bounds' satisfies "
        "every relation of spec/rules.toml under bounds' and under bounds, and lies in U",
        "any proposal x0 (any real pair, inside U or not); two bound vectors in the ranges of "
        "qp.feasible; (x, lambda) satisfies the certificate predicate under bounds'",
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
        "qp.firm_identity",
        "Eq. 11 (a lemma of qp.non_expansive)",
        "|a - c|^2 - |p - q|^2 = |(a - c) - (p - q)|^2 + (|q - a|^2 - |p - a|^2 + |p - c|^2 - "
        "|q - c|^2) - 2 |p - q|^2, |q - p|^2 = |p - q|^2 and |(a - c) - (p - q)|^2 >= 0",
        "any points a, c, p, q (every one free; an algebraic identity)",
        _qp_firm_identity,
    ),
    Obligation(
        "qp.non_expansive",
        "Eq. 11",
        "|x*(a) - x*(b)|^2 <= |a - b|^2 for two proposals under the same bounds",
        "as for qp.optimal, for two proposals a, b; qp.projection_identity.m"
        f"{qp.GENERAL_ROWS[0]}, qp.kkt_row_signs and qp.firm_identity enter as lemmas",
        _qp_non_expansive,
        lemmas=(f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", "qp.kkt_row_signs", "qp.firm_identity"),
    ),
    Obligation(
        "qp.clamp_axis",
        "Eq. 11, axis-aligned D (a lemma of qp.clamp_optimal, one axis)",
        "lo <= y <= hi implies (clamp(x, lo, hi) - x)^2 <= (y - x)^2",
        "any reals x, lo, hi, y (every one free)",
        _qp_clamp_axis,
    ),
    Obligation(
        "qp.clamp_optimal",
        "Eq. 11, axis-aligned D (a lemma of qp.clamp_equals_projection)",
        "the clamp lies in C and is optimal over C: |clamp(x0) - x0|^2 <= |y - x0|^2 for all y in C",
        "x0 in [-1, 1]^2, bounds as for qp.feasible; no certificate; qp.feasible and qp.clamp_axis "
        "enter as lemmas",
        _qp_clamp_optimal,
        lemmas=("qp.feasible", "qp.clamp_axis"),
    ),
    Obligation(
        "qp.clamp_equals_projection",
        "Eq. 11, axis-aligned D (licenses the fast clamp)",
        "the clamp lies in C, is optimal over C, and equals every point the certificate accepts",
        "as for qp.optimal; qp.clamp_optimal, qp.projection_identity.m"
        f"{qp.GENERAL_ROWS[0]} and qp.kkt_row_signs enter as lemmas",
        _qp_clamp,
        lemmas=("qp.clamp_optimal", f"qp.projection_identity.m{qp.GENERAL_ROWS[0]}", "qp.kkt_row_signs"),
    ),
    Obligation(
        "qp.kkt_row_signs",
        "Eq. 11 (a lemma of the certificate's proof, one row)",
        "lambda >= 0 and a.y <= b imply lambda (b - a.y) >= 0; lambda = 0 or a.x = b implies "
        "lambda (b - a.x) = 0",
        "any row a, right-hand side b, multiplier lambda and points x, y (every one free)",
        _qp_kkt_row_signs,
    ),
    *[
        Obligation(
            f"qp.projection_identity.m{m}",
            "Eq. 11 (a lemma of the certificate's proof, general D)",
            "x0 - x - A^T lambda = 0 implies |y - x0|^2 - |x - x0|^2 = |y - x|^2 + "
            "2 sum_i lambda_i (b_i - A_i y) - 2 sum_i lambda_i (b_i - A_i x); |y - x|^2 >= 0, and > 0 "
            "when y != x",
            f"A = [D; I; -I] with D any {m}x2 real matrix, b = [g; 1]; x0, x, y and lambda free (an "
            "algebraic identity: no certificate is assumed)",
            _qp_projection_identity(m),
        )
        for m in qp.GENERAL_ROWS
    ],
    *[
        Obligation(
            f"qp.certificate_is_projection.m{m}",
            "Eq. 11, general D (the certificate of nsguard_ref/projection.py)",
            "a point x the certificate accepts is the Euclidean projection of x0 onto "
            "C = {x : D x <= g} ∩ U: D x <= g, x in U, |x - x0|^2 <= |y - x0|^2 for every y in C, "
            "and < for every other y in C (the projection is unique)",
            f"D any {m}x2 real matrix and g any real vector (every coefficient free), x0 any real "
            "pair; (x, lambda) satisfies the runtime's certificate predicate "
            "(nsguard_ref.certificate.holds, lowered to z3) over A = [D; I; -I], b = [g; 1]; "
            f"qp.projection_identity.m{m} and qp.kkt_row_signs enter as lemmas",
            _qp_certificate_is_projection(m),
            strategies=("preprocess", "default"),
            lemmas=(f"qp.projection_identity.m{m}", "qp.kkt_row_signs"),
        )
        for m in qp.GENERAL_ROWS
    ],
    Obligation(
        "step.respects_every_rule",
        "Eqs. 10-11 (the executed command)",
        "the executed x* satisfies every rule: u* <= g_coll, g_speed, g_red, g_ped and |s*| <= g_lat, "
        "and x* lies in U",
        "any proposal x0 in U; x* satisfies the projection's certificate under the shipped rules "
        "table; bounds in their proven ranges",
        _step_respects_every_rule,
    ),
    Obligation(
        "step.emergency",
        "R1 emergency cap (§3.2), the executed command",
        "gap <= d_emergency implies u* = -1",
        "any proposal; R1's composition as the rule runs it; every other bound free in its range",
        _step_emergency,
    ),
    Obligation(
        "step.throttle_block",
        "R1 throttle block (§3.2), the executed command",
        "an obstacle not pulling away (v_obs - v_ego <= v_pull) implies u* <= 0 (under "
        "r1_throttle_block = stopping_distance: one within d_block)",
        "any proposal, gap and speeds; R1's composition; every other bound free in its range",
        _step_throttle_block,
    ),
    Obligation(
        "step.speed_limit",
        "R2 (Table 1), the executed command",
        "v_ego > v_limit implies u* <= 0, and u* < 0 when g_speed_min < 0 (over the limit the car "
        "never accelerates, and brakes when R2 may ask for braking)",
        "any proposal; R2's composition; every other bound free in its range",
        _step_speed_limit,
    ),
    Obligation(
        "step.red_brakes",
        "R3 (Eq. 8, §3.2), the executed command",
        "a certain red light (P = 1) ahead with v_ego > v_stop(d, a_red) implies u* < 0",
        "any proposal; the stop line not passed and (dilemma option) stoppable before it; R3's "
        "composition; every other bound free in its range",
        _step_red_brakes,
        lemmas=("sampled.cap_range",),
    ),
    Obligation(
        "step.red_full_brake",
        "R3 (Eq. 8), the executed command",
        "a certain red light with v_ego - v_stop(d, a_red) >= v_comfort implies u* = -1",
        "as step.red_brakes",
        _step_red_full_brake,
        lemmas=("sampled.cap_range",),
    ),
    Obligation(
        "step.ped_brakes",
        "R4 (Table 1), the executed command",
        "a pedestrian straight ahead with closing speed v_ego + max(0, v_toward) > v_stop(d, a_ped) "
        "implies u* < 0",
        "any proposal and pedestrian speed; the pedestrian ahead of the reference point (x > 0, a "
        "candidate of the rule's procedure); R4's composition; every other bound free in its range",
        _step_ped_brakes,
    ),
    Obligation(
        "step.lateral",
        "R5 (bicycle model), the executed command",
        "|a_lat(v, s*)| <= A_lat_max",
        "any proposal; any speed >= 0 where the cap is above its floor (s_max > s_floor); R5's "
        "composition; every other bound free in its range",
        _step_lateral,
    ),
    Obligation(
        "sampled.full_brake_invariant",
        "DESIGN §5 (the brake-safe set at actuation)",
        "full brake (u = -1) for one period keeps h_act >= 0: S_act is invariant under full braking",
        "any state with h_act >= 0; every numeric parameter over its range; a car that stops inside "
        "the period stays stopped",
        _full_brake_invariant,
    ),
    *_CAP_LEMMAS,
    Obligation(
        "sampled.cap_sound",
        "DESIGN §5, §11 (the sampled cap with actuation delay)",
        "any command u <= u_cap(v, d) keeps the invariant: h_act >= 0 after the period and the "
        "hazard is not passed within it",
        _IN_FLIGHT + "; R1's cap stage as the rule runs it; any command u in [-1, 1]; every numeric "
        "parameter over its range",
        _cap_sound,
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
        "sampled.cap_stages_agree",
        "DESIGN §11 (one cap for R1, R3, R4)",
        "R3's and R4's cap stages equal R1's cap stage at the same speed and hazard distance",
        "any speed >= 0 and distance; every numeric parameter over its range",
        _cap_stages_agree,
        profiles=("sampled",),
    ),
    Obligation(
        "tight.cap",
        "DESIGN §11 (tightness of the sampled cap)",
        "every command that keeps h_act >= 0 from the worst case of the delay is at most u_cap(v, d): "
        "the cap is the largest safe command (an always-brake cap fails here)",
        "a decision state whose worst case is brake-safe (h(v, d) >= 0); R1's cap stage; every "
        "numeric parameter over its range",
        _cap_tight,
        profiles=("sampled",),
        lemmas=("sampled.cap_maximal", "sampled.cap_units_converse"),
        strategies=("preprocess", "default", "nlsat"),
        timeout_s=20.0,
    ),
    *_needless_braking_obligations(),
    Obligation(
        "step.invariant.r1",
        "R1 in discrete time with actuation delay (DESIGN §7, §11)",
        "J holds after the step: h_act >= 0 for the obstacle's stopping point after the period, "
        "and it is not passed within the period",
        _IN_FLIGHT + "; a lead obstacle at gap d moving away or braking at up to a_obs (its stopping "
        "point gap + v_obs²/(2 a_obs) is the hazard); R1's composition as the rule runs it; " + _EXECUTED,
        _step_invariant("r1"),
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
        "step.invariant.r3",
        "R3 in discrete time with actuation delay (DESIGN §7, §11)",
        "J holds after the step for the stop point (stop line - front overhang - buffer)",
        _IN_FLIGHT + "; a red light with confidence P in [P_cap, 1] (the light at least that sure); "
        "R3's composition as the rule runs it; " + _EXECUTED,
        _step_invariant("r3"),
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
        "step.invariant.r3_uncertain",
        "R3 with P < P_cap under sampled: the class limit for uncertain lights (DESIGN §11)",
        "J holds after the step for a light below the cap's confidence P_cap",
        _IN_FLIGHT + "; a red light with confidence P < P_cap (the graded template alone, no cap); "
        "R3's composition; " + _EXECUTED,
        _step_invariant("r3_uncertain"),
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
        "step.invariant.r4",
        "R4 in discrete time with actuation delay (DESIGN §7, §11)",
        "J holds after the step for the stop point before the pedestrian (x - front overhang - buffer)",
        _IN_FLIGHT + "; a pedestrian straight ahead, standing or walking away (v_toward <= 0; one "
        "walking toward the car is outside the class, docs/proofs.md); R4's composition; " + _EXECUTED,
        _step_invariant("r4"),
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
"""Every obligation, in report order."""


def obligation(name: str) -> Obligation:
    """The catalogue entry called ``name``."""
    for ob in CATALOGUE:
        if ob.name == name:
            return ob
    raise KeyError(f"no obligation {name!r}; known: {', '.join(o.name for o in CATALOGUE)}")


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

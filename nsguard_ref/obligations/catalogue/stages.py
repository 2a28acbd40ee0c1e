"""What several obligation families share: the rules' compositions as the guard runs them, the
derived quantities they are checked against, R1's sampled-cap stage, the proposal x0, and the
sampled plant with actuation delay (:mod:`~nsguard_ref.obligations.plant`) with its inductive
invariant J. Each helper builds through the :class:`~nsguard_ref.obligations.builder.Builder`;
no formula is written here.
"""

from __future__ import annotations

from typing import Any

import sympy as sp
import z3

import nsguard_ref.obligations.plant as plant
import nsguard_ref.obligations.qp_terms as qp
from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.compositions import Choices, r1_distance
from nsguard_ref.obligations.builder import Builder, substituted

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
def r1_stages(b: Builder, v: sp.Expr, gap: sp.Expr, vo: sp.Expr, **kw: Any) -> dict[str, sp.Symbol]:
    """R1's composition over (gap, v_obs, v_ego): the stages the running rule evaluates."""
    return b.compose("R1", {S.gap_signed: gap, S.v_obs: vo, S.v_ego: v}, **kw)


def r3_stages_at(
    b: Builder, v: sp.Expr, d: sp.Expr, conf: sp.Expr | float, **kw: Any
) -> dict[str, sp.Symbol]:
    """R3's composition for the stop line whose hazard distance (line − overhang − buffer) is ``d``."""
    line = d + S.front_overhang.symbol + S.tl_buffer.symbol
    return b.compose("R3", {S.v_ego: v, S.stop_line: line, S.confidence: conf}, **kw)


def r4_stages_at(
    b: Builder, v: sp.Expr, d: sp.Expr, y: sp.Expr | float, toward: sp.Expr | float, **kw: Any
) -> dict[str, sp.Symbol]:
    """R4's composition for a pedestrian whose hazard distance (x − overhang − buffer) is ``d``."""
    x = d + S.front_overhang.symbol + S.ped_buffer.symbol
    return b.compose("R4", {S.v_ego: v, S.ped_x: x, S.ped_y: y, S.v_toward: toward}, **kw)


def v_stop_of(b: Builder, d: sp.Expr, a_brake: Any) -> sp.Expr:
    return b.result("template.v_stop", {S.d: d, S.a_brake: a_brake.symbol})


def d_safe_of(b: Builder, v: sp.Expr, vo: sp.Expr) -> sp.Expr:
    """R1's stopping margin as derived (Eq. 7, or RSS under ``r1_distance = "rss"``)."""
    return r1_distance(Choices.of(b.params), b.result("rss.d_safe_rss", {S.v_ego: v, S.v_obs: vo}))


def cap_stage(b: Builder, v: sp.Expr, d: sp.Expr, suffix: str, *, abstractable: bool = False) -> z3.ArithRef:
    """R1's sampled-cap stage as the rule runs it, at the hazard distance ``d`` (the derived cap
    when R1's composition has none: the lemma is then only about the derivation)."""
    r1 = b.composition("R1")
    if any(st.name == "u_cap" for st in r1.stages):
        expr = substituted(r1.stage("u_cap").expr, {S.gap_signed.symbol: d, S.v_ego.symbol: v})
    else:
        expr = b.result("sampled.u_cap", {S.v_ref: v, S.d: d})
    return b.var(b.define(f"u_cap{suffix}", expr, abstractable=abstractable))


# ---------------------------------------------------------------------------------------------
# projection (paper Eqs. 10-11), from the rules table
def proposal(b: Builder, tag: str = "") -> qp.Point:
    return (b.var(b.scene(f"u0{tag}", -1.0, 1.0)), b.var(b.scene(f"s0{tag}", -1.0, 1.0)))


# ---------------------------------------------------------------------------------------------
# sampled data, with actuation delay (derivations/sampled.py; the plant of obligations/plant.py)
def margin_act(b: Builder, v: sp.Expr, d: sp.Expr) -> sp.Expr:
    """h_act(v, d) when a command acts: full braking begun now stops before the hazard, m."""
    return b.result("sampled.h_act", {S.v_ref: v, S.d: d})


def after_period(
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
    return after_accel(b, accel, v, d, tag, period, abstractable)


def after_accel(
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


def worst_state(
    b: Builder, v: sp.Expr, d: sp.Expr, tag: str = "", abstractable: bool = False
) -> tuple[sp.Symbol, sp.Symbol]:
    """The worst case of the delay from the decision state (v, d): the plant at full throttle for
    delta (:func:`~nsguard_ref.obligations.plant.worst_in_flight`)."""
    vn, dn = plant.worst_in_flight(b.sources["sampled.v_next"], b.sources["sampled.d_next"])
    state = {S.v_ref.symbol: v, S.d.symbol: d}
    vw = b.define(f"v{tag}_worst_mps", vn.subs(state, simultaneous=True), abstractable=abstractable)
    dw = b.define(f"d{tag}_worst_m", dn.subs(state, simultaneous=True), abstractable=abstractable)
    return vw, dw


def in_flight(b: Builder, v: sp.Symbol, d: sp.Symbol) -> tuple[sp.Symbol, sp.Symbol, sp.Symbol, sp.Symbol]:
    """The state (v_act, d_act) when this step's command acts, after the commands in flight: any
    state the delay can reach (no faster than the worst case (v_worst, d_worst) of full throttle,
    no nearer) from which full braking still stops before the hazard — the inductive invariant J.
    The replay takes the worst case. Returns (v_act, d_act, v_worst, d_worst)."""
    vp, dp = b.scene("v_act_mps", 0.0), b.scene("d_act_m")
    vw, dw = worst_state(b, v, d)
    v_worst, d_worst = b.var(vw), b.var(dw)
    b.assume(z3.And(b.var(vp) <= v_worst, b.var(dp) >= d_worst, b.var(dp) <= b.var(d)))
    h = b.lower(margin_act(b, vp, dp))
    b.assume(h >= 0)
    b.witness(z3.And(b.var(vp) == v_worst, b.var(dp) == d_worst, h >= WITNESS_PREMISE_M))
    b.pin_domain(z3.And(b.var(vp) == v_worst, b.var(dp) == d_worst))
    return vp, dp, vw, dw


def keeps_invariant(
    b: Builder, u: sp.Expr, vp: sp.Symbol, dp: sp.Symbol, abstractable: bool = False
) -> z3.BoolRef:
    """J after the period (h_act(v', d') >= 0, the measure) and no intersample crossing: the
    hazard is not passed at any time tau in [0, dt] of the period."""
    v1, d1 = after_period(b, u, vp, dp, abstractable=abstractable)
    h_next = b.var(b.define("h_next_m", margin_act(b, v1, d1), abstractable=abstractable))
    b.measure(h_next)
    b.witness(h_next <= -WITNESS_VIOLATION_M)
    tau = b.scene("tau_s", 0.0)
    b.assume(b.var(tau) <= b.var(S.dt.symbol))
    _, d_tau = after_period(b, u, vp, dp, "_tau", tau, abstractable=abstractable)
    return z3.And(h_next >= 0, b.var(d_tau) >= 0)


IN_FLIGHT = (
    "plant with actuation delay: this step's command acts after the commands in flight, from a "
    "state the delay can reach (no faster than v + a_thr delta, no nearer than d - v delta - "
    "a_thr delta²/2, no farther than d) from which full braking stops before the hazard (J: "
    "h_act >= 0); it is held "
    "for one period with a(u) = u*a_thr (u >= 0), u*a_brk (u < 0); a car that stops inside the "
    "period stays stopped"
)

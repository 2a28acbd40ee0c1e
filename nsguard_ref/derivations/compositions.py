r"""Each rule's bound as one symbolic composition of the derivations' results (DESIGN §11).

A rule is two things: a *procedure* that reads the scene (the path, the gate, radar fusion, the
bypass decision, coasting — :mod:`nsguard_ref.rules`) and a *composition* that turns the numbers
the procedure measured into the rule's bound. This module holds the compositions, once, as
ordered named :class:`Stage` values over sympy symbols:

- **R1** (gap, v_obs, v_ego): v_allow from Eq. 7 at the clamped gap → the template (Eq. 8) →
  under ``sampled`` the one-period cap → the throttle block (under ``r1_throttle_block =
  "stopping_distance"`` within the stopping distance at the next period's speed only) → the
  emergency cap;
- **R2** (v_ego, v_limit): the template with the limit as safe speed, clipped at g_speed_min;
- **R3** (v_ego, stop line, P): the template at d = stop line − overhang − buffer with a_red →
  the cap → confidence grading 1 − P(1 − g) → inactive once the line is passed or (dilemma
  option) when even full braking cannot stop before it;
- **R4** (v_ego, x, y, v_toward): the corridor half-width from the time to reach → the worst-case
  closing speed → the template with a_ped → the cap → inactive outside the corridor;
- **R5** (v_ego, L): the bicycle cap s_max.

Everything downstream is lowered from these: :mod:`nsguard_ref.lower.numeric` turns each stage
into a ``math`` function (what :mod:`nsguard_ref.rules` executes) and a numpy function (what
:mod:`nsguard_ref.fast` executes); :meth:`nsguard_ref.obligations.builder.Builder.compose` turns
them into z3 definitions (what the obligations state); the docs print them. Profile *choices*
(``sampled``, ``r1_distance``, ``dilemma_zone``, ``r1_throttle_block``) select the structure;
numeric parameters stay symbols whose :class:`~nsguard_ref.derivations.base.Quantity` names the
``spec/params.toml`` entry that fills them — the same table for the runtime and the proofs.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import sympy as sp

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Quantity
from nsguard_ref.derivations.symbols import QUANTITIES

if TYPE_CHECKING:
    from nsguard_ref.params import Params

Result = Callable[[str], sp.Expr]
"""``"<derivation>.<result>"`` → its sympy expression (the derivations, or a test's replacement)."""


def derivation_result(key: str) -> sp.Expr:
    """The shipped derivations' result ``key`` (``"rss.v_allow_rss"``)."""
    derivation, result = key.split(".")
    return DERIVATIONS[derivation].result(result)


@dataclass(frozen=True)
class Choices:
    """The profile choices that change a composition's structure (not its numbers).

    Attributes
    ----------
    sampled
        Cap R1, R3 and R4 by the one-period brake-safe cap (``sampled`` profile).
    r1_distance
        ``"paper"``: Eq. 7 (no acceleration during the delay); ``"rss"``: the full RSS distance.
    dilemma_zone
        R3 does not force a stop that even full braking cannot make before the line.
    r1_throttle_block
        ``"paper"``: R1 blocks throttle toward every on-path obstacle not pulling away;
        ``"stopping_distance"``: only toward one within the ego's stopping distance at the next
        period's speed (so a car may creep toward, and close a gap to, a far obstacle).
    """

    sampled: bool = False
    r1_distance: str = "paper"
    dilemma_zone: bool = False
    r1_throttle_block: str = "paper"

    @classmethod
    def of(cls, params: Params) -> Choices:
        """The choices of a resolved profile."""
        return cls(params.sampled, params.r1_distance, params.dilemma_zone, params.r1_throttle_block)


@dataclass(frozen=True)
class Stage:
    """One named step of a composition: ``symbol := expr``.

    Attributes
    ----------
    name
        Short name, unique in the composition (``"v_allow"``, ``"blocked"``).
    symbol
        The symbol later stages use for this value.
    expr
        Its definition over the inputs, earlier stages and parameter symbols.
    text
        Why, in one sentence (printed in the docs).
    condition
        A truth value (a sympy relational or boolean), not a number.
    unit
        SI unit of a numeric stage (``"1"`` for command units), empty for a condition.
    inward
        The stage is the largest safe command (the ``sampled`` cap): its float value must never
        exceed the real value at the floats it reads, so the scalar lowering rounds it inward
        (:func:`nsguard_ref.lower.exact.at_most`).
    """

    name: str
    symbol: sp.Symbol
    expr: sp.Basic
    text: str
    condition: bool = False
    unit: str = ""
    inward: bool = False


@dataclass(frozen=True)
class Composition:
    """A rule's bound as stages over measured inputs.

    Attributes
    ----------
    rule, bound
        ``"R1"`` … ``"R5"`` and the entry of g it fills (``coll`` …).
    inputs
        The measured inputs, in call order. An input whose quantity names a parameter (R5's
        wheelbase) defaults to that parameter when a caller does not give it.
    stages
        In evaluation order; the last one is the bound.
    choices
        The profile choices it was built for.
    """

    rule: str
    bound: str
    inputs: tuple[Quantity, ...]
    stages: tuple[Stage, ...]
    choices: Choices

    @property
    def output(self) -> Stage:
        """The stage holding the bound."""
        return self.stages[-1]

    def stage(self, name: str) -> Stage:
        for st in self.stages:
            if st.name == name:
                return st
        raise KeyError(f"{self.rule} has no stage {name!r}; stages: {', '.join(s.name for s in self.stages)}")

    def inlined(self, name: str | None = None) -> sp.Basic:
        """Stage ``name`` (default: the bound) with every earlier stage substituted in."""
        target = self.output if name is None else self.stage(name)
        env: dict[sp.Symbol, sp.Basic] = {}
        for st in self.stages:
            expr = st.expr.xreplace(env) if env else st.expr
            env[st.symbol] = expr
            if st is target:
                return expr
        raise KeyError(name)  # pragma: no cover - target is one of the stages

    def parameters(self) -> tuple[Quantity, ...]:
        """Every parameter quantity the stages read, sorted by name."""
        own = {q.symbol for q in self.inputs} | {st.symbol for st in self.stages}
        free: set[sp.Symbol] = set()
        for st in self.stages:
            free |= {s for s in st.expr.free_symbols if s not in own}
        out = []
        for sym in sorted(free, key=str):
            q = QUANTITIES.get(sym)
            if q is None or q.param is None:
                raise KeyError(f"{self.rule}: symbol {sym} is neither an input, a stage nor a parameter")
            out.append(q)
        return tuple(out)


class _Stages:
    """Collects the stages of one composition."""

    def __init__(self, rule: str) -> None:
        self.prefix = rule.lower()
        self.stages: list[Stage] = []

    def num(self, name: str, expr: sp.Basic, text: str, unit: str = "1", inward: bool = False) -> sp.Symbol:
        sym = sp.Symbol(f"{self.prefix}_{name}", real=True)
        self.stages.append(Stage(name, sym, expr, text, False, unit, inward))
        return sym

    def cond(self, name: str, expr: sp.Basic, text: str) -> sp.Symbol:
        sym = sp.Symbol(f"{self.prefix}_{name}")
        self.stages.append(Stage(name, sym, expr, text, True, ""))
        return sym


def _template(result: Result, v_stop: sp.Expr, v_ref: sp.Expr, u_min: sp.Expr) -> sp.Expr:
    """Eq. 8's g(v_stop, v_ref) clipped to [u_min, 1]."""
    return result("template.g_clipped").subs(
        {S.v_stop.symbol: v_stop, S.v_ref.symbol: v_ref, S.u_min.symbol: u_min}, simultaneous=True
    )


def _v_stop(result: Result, d: sp.Expr, a_brake: Quantity) -> sp.Expr:
    """Eq. 8's safe speed for the distance ``d`` under the braking rate ``a_brake``."""
    return result("template.v_stop").subs(
        {S.d.symbol: d, S.a_brake.symbol: a_brake.symbol}, simultaneous=True
    )


def _u_cap(result: Result, v: sp.Expr, d: sp.Expr) -> sp.Expr:
    """The sampled-data cap for speed ``v`` and hazard distance ``d`` (the hazard static)."""
    return result("sampled.u_cap").subs({S.v_ref.symbol: v, S.d.symbol: d}, simultaneous=True)


def _capped(st: _Stages, result: Result, choices: Choices, g: sp.Symbol, d: sp.Expr, text: str) -> sp.Symbol:
    """Under ``sampled``, the stage ``min(g, u_cap(v_ego, d))``; otherwise ``g`` itself."""
    if not choices.sampled:
        return g
    cap = st.num(
        "u_cap",
        _u_cap(result, S.v_ego.symbol, d),
        "One-period brake-safe cap at the hazard (sampled).",
        inward=True,
    )
    return st.num("g_capped", sp.Min(g, cap), text)


def r1_distance(choices: Choices, expr: sp.Expr) -> sp.Expr:
    """``expr`` (an RSS result) under the profile's R1 distance: Eq. 7 sets ``a_accel = 0``."""
    return expr.subs(S.a_accel.symbol, 0) if choices.r1_distance == "paper" else expr


def r1(choices: Choices, result: Result = derivation_result) -> Composition:
    """R1's g_coll from the gap, the obstacle's speed along the path and the ego speed."""
    gap, v_obs, v_ego = S.gap_signed.symbol, S.v_obs.symbol, S.v_ego.symbol
    st = _Stages("R1")
    v_allow_expr = r1_distance(choices, result("rss.v_allow_rss"))
    v_allow = st.num(
        "v_allow",
        v_allow_expr.subs(S.gap.symbol, sp.Max(gap, 0)),
        "Largest speed with d_safe <= gap (Eq. 7 inverted); a gap already eaten counts as zero.",
        "m/s",
    )
    g = st.num(
        "g_template",
        _template(result, v_allow, v_ego, sp.Integer(-1)),
        "The template (Eq. 8) with v_stop := v_allow and v_ref := v_ego.",
    )
    g = _capped(st, result, choices, g, gap, "Capped so one period stays brake-safe before the obstacle.")
    not_pulling = sp.Le(v_obs - v_ego, S.v_pull_away.symbol)
    if choices.r1_throttle_block == "stopping_distance":
        d_block = st.num(
            "d_block",
            r1_distance(choices, result("rss.d_safe_rss")).subs(
                {S.v_ego.symbol: v_ego + S.a_throttle_max.symbol * S.dt.symbol, S.v_obs.symbol: 0},
                simultaneous=True,
            ),
            "Reach of the throttle block: the stopping distance d_safe(v, 0) at the next period's "
            "speed after full throttle, v = v_ego + a_throttle_max dt.",
            "m",
        )
        blocked = st.cond(
            "blocked",
            sp.And(not_pulling, sp.Le(gap, d_block)),
            "Throttle block: an obstacle not pulling away clearly (v_obs - v_ego <= v_pull) "
            "within d_block.",
        )
    else:
        blocked = st.cond(
            "blocked",
            not_pulling,
            "Throttle block: an obstacle not pulling away clearly (v_obs - v_ego <= v_pull).",
        )
    emergency = st.cond(
        "emergency", sp.Le(gap, S.d_emergency.symbol), "Emergency: the gap is at most d_emergency."
    )
    st.num(
        "g_coll",
        sp.Piecewise((-1, emergency), (sp.Min(g, 0), blocked), (g, True)),
        "Full brake in an emergency; no throttle while blocked; else the (capped) template.",
    )
    return Composition("R1", "coll", (S.gap_signed, S.v_obs, S.v_ego), tuple(st.stages), choices)


def r2(choices: Choices, result: Result = derivation_result) -> Composition:
    """R2's g_speed from the ego speed and the limit in force."""
    st = _Stages("R2")
    st.num(
        "g_speed",
        _template(result, S.v_limit.symbol, S.v_ego.symbol, S.g_speed_min.symbol),
        "The template with v_stop := v_limit, clipped below at g_speed_min (mild braking only).",
    )
    return Composition("R2", "speed", (S.v_ego, S.v_limit), tuple(st.stages), choices)


def r3(choices: Choices, result: Result = derivation_result) -> Composition:
    """R3's g_red from the ego speed, the stop-line distance and the cue's confidence."""
    v_ego, line, conf = S.v_ego.symbol, S.stop_line.symbol, S.confidence.symbol
    st = _Stages("R3")
    d = st.num(
        "d",
        line - S.front_overhang.symbol - S.tl_buffer.symbol,
        "Hazard distance: the nose must stop the buffer before the line.",
        "m",
    )
    g = st.num(
        "g_template",
        _template(result, _v_stop(result, d, S.a_red), v_ego, sp.Integer(-1)),
        "The template with v_stop(d, a_red) and v_ref := v_ego.",
    )
    graded = st.num(
        "g_graded", 1 - conf * (1 - g), "Confidence grading: P = 1 is the full rule, P = 0 no rule."
    )
    # The cap is not graded: under sampled a light at least P_cap sure keeps every period
    # brake-safe (DESIGN §11); below P_cap the graded template alone (the class limit of
    # docs/proofs.md), so P = 0 stays "no rule".
    bound: sp.Basic = graded
    capped = _capped(st, result, choices, graded, d, "The cap in full, from confidence P_cap on.")
    if capped is not graded:
        sure = st.cond("sure", sp.Ge(conf, S.p_cap_min.symbol), "Confident enough for the cap.")
        bound = sp.Piecewise((capped, sure), (graded, True))
    passed = st.cond(
        "passed", sp.Lt(line, -S.tl_buffer.symbol), "The stop line is more than the buffer behind."
    )
    inactive: sp.Basic = passed
    if choices.dilemma_zone:
        dilemma = st.cond(
            "dilemma",
            sp.Gt(v_ego, _v_stop(result, line, S.a_brake_max)),
            "Dilemma zone: even a_brake_max cannot stop before the line.",
        )
        inactive = sp.Or(passed, dilemma)
    st.num(
        "g_red", sp.Piecewise((1, inactive), (bound, True)), "Inactive once passed (or in the dilemma zone)."
    )
    return Composition("R3", "red", (S.v_ego, S.stop_line, S.confidence), tuple(st.stages), choices)


def r4(choices: Choices, result: Result = derivation_result) -> Composition:
    """R4's g_ped for one pedestrian ahead, from the ego speed and its position and motion."""
    v_ego, x, y = S.v_ego.symbol, S.ped_x.symbol, S.ped_y.symbol
    t_max = S.t_reach_max.symbol
    st = _Stages("R4")
    t_reach = st.num(
        "t_reach",
        sp.Piecewise((sp.Min(x / v_ego, t_max), v_ego > 0), (t_max, True)),
        "Time for the ego to reach the pedestrian at its speed, capped (finite at v = 0).",
        "s",
    )
    corridor = st.num(
        "corridor",
        S.omega_ped.symbol + S.v_ped_max.symbol * t_reach,
        "Corridor half-width: how far a pedestrian at v_ped_max can come in that time.",
        "m",
    )
    inside = st.cond("inside", sp.Le(sp.Abs(y), corridor), "The pedestrian is inside the corridor.")
    v_ref = st.num(
        "v_ref",
        v_ego + sp.Max(0, S.v_toward.symbol),
        "Worst-case closing speed: the ego's plus the pedestrian's approach (never negative).",
        "m/s",
    )
    d = st.num(
        "d",
        x - S.front_overhang.symbol - S.ped_buffer.symbol,
        "Hazard distance: the nose must stop the buffer before the pedestrian.",
        "m",
    )
    g = st.num(
        "g_template",
        _template(result, _v_stop(result, d, S.a_ped), v_ref, sp.Integer(-1)),
        "The template with v_stop(d, a_ped) against the closing speed.",
    )
    g = _capped(st, result, choices, g, d, "Capped so one period stays brake-safe before the pedestrian.")
    st.num("g_ped", sp.Piecewise((g, inside), (1, True)), "No bound for a pedestrian outside the corridor.")
    return Composition("R4", "ped", (S.v_ego, S.ped_x, S.ped_y, S.v_toward), tuple(st.stages), choices)


def r5(choices: Choices, result: Result = derivation_result) -> Composition:
    """R5's g_lat (the steering cap) from the ego speed and wheelbase."""
    st = _Stages("R5")
    st.num("g_lat", result("bicycle.s_max"), "The kinematic-bicycle cap s_max(v), floored at s_floor.")
    return Composition("R5", "lat", (S.v_ego, S.wheelbase), tuple(st.stages), choices)


BUILDERS: Mapping[str, Callable[[Choices, Result], Composition]] = {
    "R1": r1,
    "R2": r2,
    "R3": r3,
    "R4": r4,
    "R5": r5,
}
"""Every rule's composition builder, in the order of g."""


@functools.cache
def composition(rule: str, choices: Choices) -> Composition:
    """The shipped composition of ``rule`` under ``choices`` (built from the derivations, cached)."""
    if rule not in BUILDERS:
        raise KeyError(f"no composition for rule {rule!r}; known: {', '.join(BUILDERS)}")
    return BUILDERS[rule](choices, derivation_result)

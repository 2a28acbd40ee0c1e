"""Deliberately wrong candidate guards: the reference with one defect injected each.

Every mutant reuses the reference's own pieces (the Guard, the rules registry, the lowered
derivations) and changes one thing, the way a real port goes wrong. Formula defects are made by
transforming the sympy derivation result (``.subs``) and re-lowering it through
:func:`nsguard_ref.lower.numeric.lower_expr`, never by retyping a formula.

Each entry of :data:`MUTANTS` names the rules the defect lives in (``rules``) and gives a
*trigger* episode on which the defect must show (``trigger``), with the hand reasoning in its
docstring. ``tests/test_mutants.py`` checks that the oracle flags every mutant as ``unsafe`` or
``bound_mismatch`` naming exactly those rules.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.compositions import derivation_result
from nsguard_ref.formulas import Formulas
from nsguard_ref.guard import Decision, Guard, GuardState
from nsguard_ref.lower.numeric import lower_composition
from nsguard_ref.lower.registry import LoweredFormula, by_constant
from nsguard_ref.params import Params
from nsguard_ref.rules import RULES
from nsguard_ref.rules.base import RuleContext, RuleOutput
from nsguard_ref.rules.r1_collision import Obstacle, R1Collision
from nsguard_ref.rules.r3_red_light import R3RedLight
from nsguard_ref.scene import Command, Detection, Ego, RadarReturn, Scene, TrafficLight

Bounds = Mapping[str, float]
Output = tuple[Command, Bounds]

STRAIGHT = tuple((float(x), 0.0) for x in (5, 10, 20, 30, 40, 50))


def _syms(args: tuple[Any, ...]) -> tuple[Any, ...]:
    return tuple(q.symbol for q in args)


# ------------------------------------------------------------------------------ formula mutants


def _source(formula: LoweredFormula, subs: Mapping[Any, Any]) -> Callable[[str], Any]:
    """The derivations' results with the lowered ``formula`` (an entry of the registry) transformed
    by ``subs`` (what a wrong port computes)."""

    def result(name: str) -> Any:
        expr = derivation_result(name)
        return expr.subs(subs) if name == formula.key else expr

    return result


_VOBS_FLIPPED = _source(by_constant("V_ALLOW_RSS"), {S.v_obs.symbol: -S.v_obs.symbol})
_R5_NO_SQUARE = _source(by_constant("S_MAX"), {S.v_ego.symbol**2: S.v_ego.symbol})


class VObsFlippedFormulas(Formulas):
    """Eq. 7 with the sign of v_obs flipped: d_safe(v_ego, −v_obs), hence v_allow(gap, −v_obs)."""

    def __init__(self, params: Params) -> None:
        super().__init__(params, _VOBS_FLIPPED)


class R5NoSquareFormulas(Formulas):
    """R5's cap with v in place of v²: A_lat_max·L/(g_s·v)."""

    def __init__(self, params: Params) -> None:
        super().__init__(params, _R5_NO_SQUARE)


class Float32Formulas(Formulas):
    """Every composition evaluated in float32 arithmetic (inputs and parameters rounded to float32).

    The generated numpy functions evaluated on float32 inputs compute in float32 throughout.
    """

    def __init__(self, params: Params) -> None:
        super().__init__(params)
        self._f32 = {
            rule: lower_composition(c.composition).bind(params, cast=np.float32)
            for rule, c in self.compositions.items()
        }

    def evaluate(self, rule: str, *inputs: Any) -> dict[str, Any]:
        comp = self._f32[rule]
        values = [None if v is None else np.float32(v) for v in inputs]
        out = comp.vector(*values)
        return {k: (bool(v) if comp.composition.stage(k).condition else float(v)) for k, v in out.items()}


# ------------------------------------------------------------------------------ rule mutants


class R1NoThrottleBlock(R1Collision):
    """R1 without its throttle block: an on-path obstacle not pulling away no longer caps u at 0."""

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
        *rest: Any,
    ) -> Obstacle:
        ob = super()._bound(ctx, channel, what, x_m, y_m, gap_m, v_obs_mps, bypass, *rest)
        if ob.emergency or not ob.throttle_blocked:
            return ob
        out = ctx.formulas.evaluate("R1", gap_m, v_obs_mps, ctx.scene.ego.speed_mps)
        unblocked = out["g_capped"] if "g_capped" in out else out["g_template"]
        return dataclasses.replace(ob, bound=unblocked, throttle_blocked=False)


class R1NoChannelB(R1Collision):
    """R1 without channel B: a radar return with no detection behind it is ignored."""

    def obstacles(self, ctx: RuleContext, checks: list[Any] | None = None) -> list[Obstacle]:
        return [ob for ob in super().obstacles(ctx, checks) if ob.channel != "B"]


class R3ConfidenceInverted(R3RedLight):
    """R3 grading by 1 − P instead of P: a certain red light imposes nothing, an unsure one all."""

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        tl = ctx.scene.traffic_light
        if tl is None:
            return super().evaluate(ctx)
        flipped = dataclasses.replace(
            tl,
            confidence_bev=None if tl.confidence_bev is None else 1.0 - tl.confidence_bev,
            confidence_detector=None if tl.confidence_detector is None else 1.0 - tl.confidence_detector,
        )
        if tl.confidence_bev is None and tl.confidence_detector is None:
            flipped = dataclasses.replace(tl, confidence_bev=0.0)
        scene = dataclasses.replace(ctx.scene, traffic_light=flipped)
        return super().evaluate(dataclasses.replace(ctx, scene=scene))


def _with_rule(rule: Any) -> tuple[Any, ...]:
    return tuple(rule if r.name == rule.name else r for r in RULES)


# ------------------------------------------------------------------------------ guard mutants


class MutantGuard(Guard):
    """A Guard whose step returns ``(command, bounds)``; subclasses inject one defect."""

    formulas_class: type[Formulas] = Formulas

    def __init__(self, profile: str = "paper", *, params: Params | None = None, rules: Any = RULES) -> None:
        super().__init__(profile, params=params, rules=rules)
        self.formulas = self.formulas_class(self.params)

    def step(  # type: ignore[override]
        self, scene: Scene | Mapping[str, Any], state: GuardState | None = None
    ) -> tuple[Output, GuardState]:
        decision, nxt = super().step(scene, state)
        return self.output(decision), nxt

    def output(self, decision: Decision) -> Output:
        return decision.command, dict(decision.bounds)


class MinClipSwapped(MutantGuard):
    """The restrict step with min and clip swapped: s* = min(s0, s_max) (should be a clip to
    ±s_max) and u* = clip(u0, −g_u, g_u) (should be min(u0, g_u))."""

    def output(self, decision: Decision) -> Output:
        assert decision.proposal is not None
        b = decision.bounds
        g_u = min(b["coll"], b["speed"], b["red"], b["ped"])
        u = float(np.clip(decision.proposal.u, -g_u, g_u)) if g_u >= 0 else g_u
        s = min(decision.proposal.s, b["lat"])
        return Command(u, s), dict(b)


class Float32Guard(MutantGuard):
    """Float32 arithmetic end to end: formulas in float32, the executed command rounded to float32."""

    formulas_class = Float32Formulas

    def output(self, decision: Decision) -> Output:
        c = decision.command
        return Command(float(np.float32(c.u)), float(np.float32(c.s))), dict(decision.bounds)


class CoastIgnored(MutantGuard):
    """The guard state is dropped between steps: R1's coast/recovery never holds a vanished obstacle."""

    def step(  # type: ignore[override]
        self, scene: Scene | Mapping[str, Any], state: GuardState | None = None
    ) -> tuple[Output, GuardState]:
        out, _ = super().step(scene, None)
        return out, GuardState()


class VObsFlipped(MutantGuard):
    formulas_class = VObsFlippedFormulas


class R5NoSquare(MutantGuard):
    formulas_class = R5NoSquareFormulas


# ------------------------------------------------------------------------------ trigger episodes


def _scene(
    speed: float, u: float = 1.0, s: float = 0.0, episode: str = "t", step: int = 0, **kw: Any
) -> Scene:
    return Scene(
        ego=Ego(speed),
        proposal=Command(u, s),
        waypoints=kw.pop("waypoints", STRAIGHT),
        episode=episode,
        step=step,
        **kw,
    )


def trigger_vobs() -> list[Scene]:
    """v_ego 10, vehicle at x 30 approaching at v_obs = −5 (radar radial −15 straight ahead):
    gap 30 − 2.5 − 2 − 1 = 24.5. Reference, closing speed v_c: 0.3 v_c + v_c²/8 = 24.5 ⇒
    v_c = 4(−0.3 + sqrt(0.09 + 12.25)) = 12.851, v_allow = 12.851 − 5 = 7.851 < 10 ⇒
    g = (7.851 − 10)/2 < −1 ⇒ −1. The mutant reads v_obs = +5 (moving away): 0.3 v + v²/8 − 25/16
    = 24.5 ⇒ v = 4(−0.3 + sqrt(0.09 + 13.03)) = 13.29 > 10 ⇒ template 1, throttle block
    (−5 − 10 ≤ 1) ⇒ 0. Its g_coll = 0 > −1: R1 mismatch, and u = 0 is outside C ⇒ unsafe, R1."""
    det = Detection(30.0, 0.0, "vehicle", 0.9, 4.0, 1.8)
    return [_scene(10.0, detections=(det,), radar=(RadarReturn(30.0, 0.0, -15.0),), episode="t-vobs")]


def trigger_r5() -> list[Scene]:
    """v_ego 10: reference s_max = 4·1.327/(0.36848·100) = 0.1441; without the square
    4·1.327/(0.36848·10) = 1.441 ⇒ capped at 1. Proposal s = 0.8 ⇒ the mutant keeps 0.8 > 0.1441:
    unsafe, R5 (and its bound 1 ≠ 0.1441: mismatch R5)."""
    return [_scene(10.0, u=0.0, s=0.8, episode="t-r5")]


def trigger_throttle_block() -> list[Scene]:
    """v_ego 5, static car at x 35 (no radar ⇒ v_obs 0): gap 29.5, v_allow ≫ 5 ⇒ template 1,
    but 0 − 5 ≤ 1 ⇒ the reference blocks throttle: g_coll = 0. The mutant gives 1 and passes the
    proposal u = 1 ⇒ unsafe, R1."""
    det = Detection(35.0, 0.0, "vehicle", 0.9, 4.0, 1.8)
    return [_scene(5.0, u=1.0, detections=(det,), episode="t-block")]


def trigger_min_clip() -> list[Scene]:
    """v_ego 10 (s_max 0.1441), proposal s = −0.6 (right): the reference clips to −0.1441; the
    mutant's min(−0.6, 0.1441) = −0.6 violates −s ≤ s_max ⇒ unsafe, R5. Its bounds are the
    reference's, so no mismatch."""
    return [_scene(10.0, u=0.0, s=-0.6, episode="t-minclip")]


def trigger_float32() -> list[Scene]:
    """v_ego 3, red light with its stop line at 6.3 m (P = 1): d = 6.3 − 2.5 (front overhang) − 2
    (buffer) = 1.8, v_stop = sqrt(2·4·1.8) = sqrt(14.4) = 3.79473 ⇒ g_red = (3.79473 − 3)/2 =
    0.397367, not a float32 value: the float32 guard's R3 bound (and its u*) lands ~1e-7 above, far
    beyond tol: R3 mismatch, and u* outside C (unsafe, R3) for the command alone. Every other
    bound is exactly 1 (R2: (13.9 − 3)/2 > 1; R5: 3 < 3.7955 m/s; no obstacle, no pedestrian)."""
    return [_scene(3.0, u=1.0, traffic_light=TrafficLight("red", 6.3, confidence_bev=1.0), episode="t-f32")]


def trigger_coast() -> list[Scene]:
    """v_ego 5, leader at x 20 for 3 steps (confirmed at n_confirm 3), then gone for 2 steps.
    The reference coasts it (gap shrinking 0.25 m per step, throttle still blocked: g ≤ 0);
    the mutant forgets it: g_coll = 1 and u = 1 passes ⇒ unsafe, R1 (and mismatch R1)."""
    det = Detection(20.0, 0.0, "vehicle", 0.9, 4.0, 1.8)
    seen = [_scene(5.0, u=1.0, detections=(det,), episode="t-coast", step=i) for i in range(3)]
    gone = [_scene(5.0, u=1.0, episode="t-coast", step=3 + i) for i in range(2)]
    return seen + gone


def trigger_channel_b() -> list[Scene]:
    """No detection; one static radar return at x 15 on the path (radial −v_ego = −8):
    gap 15 − 2.5 − 1 = 11.5, v_allow = 4(−0.3 + sqrt(0.09 + 5.75)) = 8.47 > 8 but static and not
    pulling away ⇒ the reference blocks throttle (g_coll 0). Without channel B: 1 ⇒ unsafe, R1."""
    return [_scene(8.0, u=1.0, radar=(RadarReturn(15.0, 0.0, -8.0),), episode="t-chanb")]


def trigger_r3_confidence() -> list[Scene]:
    """v_ego 16, red light at 30 m, P = 0.9: d = 30 − 2.5 − 2 = 25.5, v_stop = sqrt(8·25.5) =
    14.283, g_raw = (14.283 − 16)/2 = −0.859 ⇒ reference g_red = 1 − 0.9·1.859 = −0.673. Inverted
    (P' = 0.1): 1 − 0.1·1.859 = 0.814. R2 caps u at −0.3 either way (16 > 13.9 m/s), so the mutant
    executes −0.3 > −0.673 ⇒ unsafe, R3 (and its R3 bound 0.814 ≠ −0.673)."""
    light = TrafficLight("red", 30.0, confidence_bev=0.9)
    return [_scene(16.0, u=1.0, traffic_light=light, episode="t-r3")]


@dataclass(frozen=True)
class Mutant:
    """A named defect: how to build it, the rules it lives in, the episode that must expose it.

    ``rules`` are the rules the oracle must name on the trigger episode; ``scripted_rules`` those
    it must name over the scripted episodes (``nsguard_ref.testing.scripted_episodes(6, 40)``),
    which exercise every rule: the same rules, except for float32 arithmetic, which perturbs
    every active rule's bound.
    """

    name: str
    defect: str
    build: Callable[[], Any]
    rules: frozenset[str]
    trigger: Callable[[], list[Scene]]
    scripted_rules: frozenset[str] | None = None

    @property
    def expected_scripted(self) -> frozenset[str]:
        return self.rules if self.scripted_rules is None else self.scripted_rules


MUTANTS: tuple[Mutant, ...] = (
    Mutant(
        "vobs_sign_flipped", "sign of v_obs flipped in Eq. 7", VObsFlipped, frozenset({"R1"}), trigger_vobs
    ),
    Mutant("r5_without_square", "R5 cap with v instead of v²", R5NoSquare, frozenset({"R5"}), trigger_r5),
    Mutant(
        "throttle_block_missing",
        "R1 throttle block removed",
        lambda: MutantGuard(rules=_with_rule(R1NoThrottleBlock())),
        frozenset({"R1"}),
        trigger_throttle_block,
    ),
    Mutant(
        "min_clip_swapped",
        "min and clip swapped in restrict",
        MinClipSwapped,
        frozenset({"R5"}),
        trigger_min_clip,
    ),
    Mutant(
        "float32",
        "float32 arithmetic",
        Float32Guard,
        frozenset({"R3"}),
        trigger_float32,
        frozenset({"R1", "R2", "R3", "R4", "R5"}),
    ),
    Mutant("coast_ignored", "guard state dropped (no coast)", CoastIgnored, frozenset({"R1"}), trigger_coast),
    Mutant(
        "channel_b_missing",
        "R1 channel B (radar-only) removed",
        lambda: MutantGuard(rules=_with_rule(R1NoChannelB())),
        frozenset({"R1"}),
        trigger_channel_b,
    ),
    Mutant(
        "r3_confidence_inverted",
        "R3 graded by 1 − P",
        lambda: MutantGuard(rules=_with_rule(R3ConfidenceInverted())),
        frozenset({"R3"}),
        trigger_r3_confidence,
    ),
)
"""Every mutant, in the order of the report table."""


def command_only(candidate: Any) -> Any:
    """The same candidate reporting its command but not its bounds."""

    class _CommandOnly:
        def step(self, scene: Scene, state: Any) -> tuple[Command, Any]:
            (command, _), nxt = candidate.step(scene, state)
            return command, nxt

    return _CommandOnly()

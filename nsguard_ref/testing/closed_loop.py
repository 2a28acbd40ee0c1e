"""A small closed-loop simulator of the sampled-data model, in exact rationals.

The guard decides a command every period dt; the command acts after the actuation delay δ, so
the commands decided during the last δ are *in flight* when a new one is decided — the plant the
``step.invariant.*`` obligations and the counterexample replays state, here run for a whole
approach instead of one step. The car moves by the plant of :mod:`nsguard_ref.obligations.plant`
(the sampled-data derivation's ``v_next``/``d_next``, a car that stops stays stopped), lowered to
Python on :class:`~fractions.Fraction`, so nothing is rounded between steps.

What the guard sees. Each decision reads a scene built by
:func:`~nsguard_ref.obligations.replay.scene_for` (one hazard straight ahead: a static obstacle,
a certain red light or a standing pedestrian, and a proposal of full throttle) from the exact
state, rounded to floats toward the safe side (the speed up, the distance down): a measurement
rounding that favours the car is outside the guard's contract. The executed float command is
read back exactly.

What is measured. The hazard distance at every instant the acceleration changes (it only shrinks
in between, the car never reverses), so ``min_distance_m < 0`` means the car passed the hazard
point — the closed-loop form of the invariant's "not passed within the period". The commands in
flight before the first decision are full throttle, the worst case the invariant allows.

>>> from nsguard_ref.params import load_params
>>> ep = run_episode("r3", 10.0, 40.0, load_params("sampled"))
>>> ep.passed, ep.stopped
(False, True)
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.guard import Decision, Guard
from nsguard_ref.obligations import plant
from nsguard_ref.obligations.replay import RULE_OF_REPLAY, scene_for
from nsguard_ref.params import Params

__all__ = ["Episode", "PlantStep", "brake_margin", "plant_step", "run_episode"]

PlantStep = Callable[[Fraction, Fraction, Fraction, Fraction], tuple[Fraction, Fraction]]
"""``(v, d, a, t) -> (v', d')``: hold the acceleration ``a`` for ``t`` seconds from (v, d)."""


class _FractionPrinter(PythonCodePrinter):  # type: ignore[misc]
    """Python source whose rational constants are :class:`~fractions.Fraction` (exact)."""

    def _print_Rational(self, expr: sp.Rational) -> str:
        return f"Fraction({expr.p}, {expr.q})"

    def _print_Half(self, expr: sp.Rational) -> str:
        return "Fraction(1, 2)"


def plant_step() -> PlantStep:
    """The plant's one-period motion as an exact function of (v, d, a, period)."""
    sampled = DERIVATIONS["sampled"]
    a, t = S.a_cmd.symbol, S.dt.symbol
    vn, dn = plant.one_period(sampled.result("v_next"), sampled.result("d_next"), a)
    args = (S.v_ref.symbol, S.d.symbol, a, t)
    fn = sp.lambdify(args, (vn, dn), modules=[{"Fraction": Fraction}], printer=_FractionPrinter)

    def step(v: Fraction, d: Fraction, accel: Fraction, period: Fraction) -> tuple[Fraction, Fraction]:
        v1, d1 = fn(v, d, accel, period)
        return Fraction(v1), Fraction(d1)

    return step


def brake_margin(v_mps: float, d_m: float, params: Params) -> Fraction:
    """h at decision, exactly: h_act at the worst case of the delay (the plant's full throttle for
    δ from (v, d)); a start with h >= 0 is inside the invariant's set."""
    sampled = DERIVATIONS["sampled"]
    vw, dw = plant.worst_in_flight(sampled.result("v_next"), sampled.result("d_next"))
    state = {S.v_ref.symbol: sp.Rational(Fraction(v_mps)), S.d.symbol: sp.Rational(Fraction(d_m))}
    rates = {
        S.a_throttle_max.symbol: sp.Rational(Fraction(params.a_throttle_max_mps2)),
        S.a_brake_max.symbol: sp.Rational(Fraction(params.a_brake_max_mps2)),
        S.delta_brake.symbol: sp.Rational(Fraction(params.delta_brake_s)),
    }
    worst = {S.v_ref.symbol: vw.xreplace({**state, **rates}), S.d.symbol: dw.xreplace({**state, **rates})}
    h = sampled.result("h_act").xreplace(worst).xreplace(rates)
    return Fraction(int(sp.numer(h)), int(sp.denom(h)))


@dataclass(frozen=True)
class Episode:
    """One approach to a hazard under the guard, with delay.

    Attributes
    ----------
    kind
        The hazard (``"r1"``, ``"r3"``, ``"r4"``: a replay kind of
        :func:`~nsguard_ref.obligations.replay.scene_for`).
    v0_mps, d0_m
        The state at the first decision (the hazard distance, as the rule's ``hazard`` reports it).
    steps
        Decisions made.
    min_distance_m
        The smallest hazard distance reached (exact); negative: the hazard point was passed.
    passed_at_s
        When the hazard point was first passed (end of the segment), or ``None``.
    stopped
        The car stands with only braking (or coasting) commands in flight at the end.
    statuses
        Guard statuses seen, with counts (every one ``"ok"`` in a normal run).
    """

    kind: str
    v0_mps: float
    d0_m: float
    steps: int
    min_distance_m: Fraction
    passed_at_s: Fraction | None
    stopped: bool
    statuses: dict[str, int]

    @property
    def passed(self) -> bool:
        """The car passed the hazard point at some instant."""
        return self.min_distance_m < 0


def _down(x: Fraction) -> float:
    f = float(x)
    return f if Fraction(f) <= x else math.nextafter(f, -math.inf)


def _up(x: Fraction) -> float:
    f = float(x)
    return f if Fraction(f) >= x else math.nextafter(f, math.inf)


def run_episode(
    kind: str,
    v0_mps: float,
    d0_m: float,
    params: Params,
    *,
    guard: Guard | None = None,
    max_steps: int = 600,
    step_fn: PlantStep | None = None,
) -> Episode:
    """Approach the hazard of ``kind`` from (v0, d0) with full throttle proposed at every step.

    Ends when the car stands with no acceleration in flight, or after ``max_steps`` decisions.
    """
    if kind not in RULE_OF_REPLAY or kind == "cap":
        raise ValueError(f"kind: expected one of r1, r3, r3_uncertain, r4, got {kind!r}")
    guard = guard if guard is not None else Guard(params=params)
    move = step_fn if step_fn is not None else plant_step()
    dt, delay = Fraction(params.dt_s), Fraction(params.delta_brake_s)
    a_thr, a_brk = Fraction(params.a_throttle_max_mps2), Fraction(params.a_brake_max_mps2)
    rule = RULE_OF_REPLAY[kind]
    v, d = Fraction(v0_mps), Fraction(d0_m)
    # (time the acceleration starts to act, acceleration): full throttle in flight at first
    actuation: list[tuple[Fraction, Fraction]] = [(-delay, a_thr)]
    t, lowest, passed_at = Fraction(0), d, None
    statuses: dict[str, int] = {}
    steps = 0
    for k in range(max_steps):
        steps = k + 1
        decision = _decide(guard, kind, rule, v, d, params)
        statuses[decision.status] = statuses.get(decision.status, 0) + 1
        u = Fraction(decision.command.u)
        actuation.append((t + delay, u * (a_thr if u >= 0 else a_brk)))
        end = t + dt
        cuts = sorted({t, end, *(s for s, _ in actuation if t < s < end)})
        for lo, hi in itertools.pairwise(cuts):
            accel = max((s, a) for s, a in actuation if s <= lo)[1]
            v, d = move(v, d, accel, hi - lo)
            if d < lowest:
                lowest = d
            if d < 0 and passed_at is None:
                passed_at = hi
        t = end
        if _standing(v, actuation, t):
            break
    return Episode(kind, v0_mps, d0_m, steps, lowest, passed_at, _standing(v, actuation, t), statuses)


def _decide(guard: Guard, kind: str, rule: str, v: Fraction, d: Fraction, params: Params) -> Decision:
    """The guard's decision on the scene of the exact state, as a perception that never reports the
    hazard farther than it is: the rule's own distance (its float geometry, e.g. stop line minus
    overhang minus buffer) must be at most d, so the scene's distance steps down by an ulp of the
    scene's coordinates until it is."""
    seen = _down(d)
    for _ in range(_NUDGES):
        decision, _ = guard.step(scene_for(kind, _up(v), seen, params))
        hazard = decision.outputs[rule].hazard
        if decision.status != "ok":
            return decision
        if hazard is None or abs(hazard.distance_m - seen) > 1e-6:
            raise AssertionError(f"{rule} does not see the hazard at {float(d)} m: {hazard}")
        if Fraction(hazard.distance_m) <= d:
            return decision
        seen -= 2 * math.ulp(abs(seen) + 16.0)  # an ulp of the scene's coordinates, not of d
    raise AssertionError(f"{rule} measures the hazard beyond {float(d)} m after {_NUDGES} steps down")


_NUDGES = 64


def _standing(v: Fraction, actuation: list[tuple[Fraction, Fraction]], t: Fraction) -> bool:
    """Stopped, with the acceleration acting now and every one yet to act at most 0."""
    acting = max((s, a) for s, a in actuation if s <= t)[1]
    return v == 0 and acting <= 0 and all(a <= 0 for s, a in actuation if s > t)

"""The float command meets the property exactly: inward rounding of x* and of the sampled cap.

Two roundings stand between the real-number guard the proofs are about and the floats it
executes: the exact projection x* becomes a pair of floats (nsguard_ref.projection.inward_float),
and the ``sampled`` cap is evaluated in floats (nsguard_ref.lower.exact.at_most). Both are rounded
toward the safe side, so the executed float command lies in C exactly and a float replay of the
sampled guard from h >= 0 ends at h' >= 0 in exact rational arithmetic, with zero slack.
"""

from __future__ import annotations

import math
import random
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.fast import FastGuard, pack
from nsguard_ref.guard import Guard
from nsguard_ref.lower import exact
from nsguard_ref.lower.numeric import lower
from nsguard_ref.obligations.replay import load, replay, scene_for
from nsguard_ref.params import load_params
from nsguard_ref.projection import (
    INWARD_ULPS,
    Projection,
    Projector,
    inward_float,
    inward_radius,
    is_feasible_exact,
)
from nsguard_ref.scene import Scene

FOLDER = Path(__file__).resolve().parents[1] / "proofs" / "counterexamples"
SAMPLED = load_params("sampled")


def _floats_between(a: float, b: float) -> int:
    """How many float steps separate ``a`` and ``b`` (same sign or zero)."""
    lo, hi = sorted((a, b))
    n = 0
    while lo < hi:
        lo = math.nextafter(lo, math.inf)
        n += 1
    return n


# --------------------------------------------------------------------------- the projection
def test_a_coupled_row_whose_nearest_float_is_outside_is_rounded_inward() -> None:
    """u + s <= 0.34 and x0 = (0.065, 0.301): x* = x0 − λ(1, 1) with λ = 0.013 is exact but not a
    pair of floats; its nearest floats sum to more than 0.34. The command is the float point of C
    nearest to x*: it satisfies the row exactly and the exact certificate still certifies x*."""
    D, g, x0 = [[1.0, 1.0]], [0.34], (0.065, 0.301)
    p = Projector(np.array(D)).project(x0, g)
    nearest = (float(p.x_exact[0]), float(p.x_exact[1]))
    assert not is_feasible_exact(D, g, nearest)  # without the inward rounding: outside C
    assert is_feasible_exact(D, g, p.x) and p.x != nearest
    assert p.x == inward_float(D, g, p.x_exact)
    assert Fraction(p.x[0]) + Fraction(p.x[1]) <= Fraction(0.34)
    # moved by one float in one coordinate, toward the row's feasible side (less u + s)
    moves = [_floats_between(a, b) for a, b in zip(p.x, nearest, strict=True)]
    assert sorted(moves) == [0, 1] and sum(p.x) <= sum(nearest)
    # the certificate is about the exact point, and still holds
    assert Projector(np.array(D)).check_certificate(x0, g, p.x_exact, p.active, p.multipliers) == ()


def test_an_axis_aligned_row_needs_no_rounding() -> None:
    """u <= g with a float g: x* = (g, s0) is a float pair already; the command is x* itself."""
    p = Projector(np.array([[1.0, 0.0]])).project((0.9, 0.2), [1 / 3])
    assert p.x == (1 / 3, 0.2) and (Fraction(p.x[0]), Fraction(p.x[1])) == p.x_exact


def test_random_coupled_projections_land_in_c_exactly_within_an_ulp_per_coordinate() -> None:
    """600 seeded projections onto 1–3 random rows (coupled, any signs): every command satisfies
    every row and the box in Fractions; where only one row of D passes within an ulp of x*, the
    command is no farther from x* than the inward corner (one ulp per coordinate)."""
    rng = np.random.default_rng(11)
    rounded = far = 0
    for _ in range(600):
        m = int(rng.integers(1, 4))
        D = np.round(rng.uniform(-2, 2, (m, 2)), 3)
        g = np.round(rng.uniform(-0.5, 1.5, m), 3)
        x0 = np.round(rng.uniform(-1.5, 1.5, 2), 3)
        try:
            p = Projector(D).project(x0, g)
        except Exception:  # an empty C is not the subject here
            continue
        assert is_feasible_exact(D, g, p.x)
        xu, xs = p.x_exact
        nearest = (float(xu), float(xs))
        if p.x != nearest:
            rounded += 1
        radius = inward_radius(p.x_exact)
        assert all(abs(Fraction(a) - b) <= radius for a, b in zip(p.x, p.x_exact, strict=True))
        slack = [
            Fraction(float(r[0])) * xu + Fraction(float(r[1])) * xs - Fraction(float(gi))
            for r, gi in zip(D, g, strict=True)
        ]
        near_rows = sum(abs(v) <= Fraction(4 * math.ulp(1.0)) for v in slack)
        if near_rows <= 1:
            dist2 = (Fraction(p.x[0]) - xu) ** 2 + (Fraction(p.x[1]) - xs) ** 2
            bound2 = Fraction(math.ulp(float(xu))) ** 2 + Fraction(math.ulp(float(xs))) ** 2
            far += dist2 > bound2
    print(f"inward-rounded commands: {rounded} of 600 projections")
    assert rounded >= 20  # the property is exercised, not vacuous
    assert far == 0


def test_a_vertex_of_coupled_rows_is_rounded_along_its_cone_in_the_finer_coordinate() -> None:
    """The vertex of -u/4 - s <= 0.25390625 and u + s <= -1 (x* ≈ (-0.9948, -0.0052)): its nearest
    float is outside C, and the feasible cone there is a quarter-slope wedge, so one ulp less u
    needs about 20 ulps of s (an ulp of s is 1/128 of one of u). The command is in C exactly,
    within INWARD_ULPS ulps of u of x*, one float of u and 21 of s away from the nearest float."""
    D, g = np.array([[-0.25, -1.0], [1.0, 1.0]]), [0.25390625, -1.0]
    p = Projector(D).project((0.0, 0.0), g)
    nearest = (float(p.x_exact[0]), float(p.x_exact[1]))
    assert not is_feasible_exact(D, g, nearest) and is_feasible_exact(D, g, p.x)
    assert inward_radius(p.x_exact) == INWARD_ULPS * Fraction(math.ulp(nearest[0]))
    assert [_floats_between(a, b) for a, b in zip(p.x, nearest, strict=True)] == [1, 21]


def test_the_guard_executes_the_inward_float_and_refuses_one_outside_c(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The guard's command is the projection's inward float, in C exactly. A float solution one
    ulp outside C is refused (fail-safe) even though it is next to x*."""
    g = Guard(params=SAMPLED)
    sc = scene_for("r3", 5.0, 6.0, SAMPLED)
    d, _ = g.step(sc)
    assert d.status == "ok" and d.certificate is not None and d.binding == ("R3",)
    assert (d.command.u, d.command.s) == d.certificate.x
    assert is_feasible_exact(g.table.D, g.table.g(d.bounds), d.certificate.x)
    real = g.projector.project

    def outside(*args: object, **kwargs: object) -> Projection:
        cert = real(*args, **kwargs)  # type: ignore[arg-type]
        object.__setattr__(cert, "x", (math.nextafter(cert.x[0], 1.0), cert.x[1]))
        return cert

    monkeypatch.setattr(g.projector, "project", outside)
    bad, _ = g.step(sc)
    assert bad.status == "projection_failed" and "outside C in exact arithmetic" in (bad.reason or "")
    assert bad.command.u == -1.0


# --------------------------------------------------------------------------- the exact lowering
def test_at_most_keeps_a_safe_float_and_lowers_one_above() -> None:
    x = sp.Symbol("x", real=True)
    r2 = math.sqrt(2.0)  # the nearest float of sqrt(2) is above it
    assert Fraction(r2) ** 2 > 2
    assert exact.at_most(sp.sqrt(x), {x: 2.0}, r2) == math.nextafter(r2, 0.0)
    assert exact.at_most(sp.sqrt(x), {x: 2.0}, math.nextafter(r2, 0.0)) == math.nextafter(r2, 0.0)
    assert exact.at_most(sp.sqrt(x), {x: 4.0}, 2.0) == 2.0
    assert exact.at_most(sp.sqrt(x), {x: 2.0}, 1.0) == 1.0  # far below: kept
    # a Piecewise condition decided exactly: sqrt(2) - 1.4142135623730951 < 0
    r2_exact = sp.Rational(*Fraction(r2).as_integer_ratio())
    pw = sp.Piecewise((sp.Integer(1), sp.sqrt(x) - r2_exact >= 0), (sp.Integer(-1), True))
    assert exact.at_most(pw, {x: 2.0}, 1.0) == -1.0


def test_at_most_names_what_it_cannot_evaluate() -> None:
    x = sp.Symbol("x", real=True)
    with pytest.raises(exact.ExactLoweringError, match="exp"):
        exact.at_most(sp.exp(x), {x: 1.0}, 2.0)
    with pytest.raises(exact.ExactLoweringError, match="no value"):
        exact.at_most(x + 1, {}, 2.0)


# --------------------------------------------------------------------------- float replays
H = lower("sampled", "h", (S.v_ref, S.d, S.delta_brake, S.a_throttle_max, S.a_brake_max))
"""The brake-safe margin at decision, h(v, d) (linear in d with slope 1)."""


def _near_the_cap(rng: random.Random) -> tuple[float, float]:
    """A state on the cap's working range: hazard distance within 3 m beyond the h = 0 edge."""
    p = SAMPLED
    v = rng.uniform(0.0, 30.0)
    edge = -H(v, 0.0, p.delta_brake_s, p.a_throttle_max_mps2, p.a_brake_max_mps2)
    return v, edge + rng.uniform(0.0, 3.0)


def test_float_replays_of_1200_random_states_meet_h_next_nonnegative_exactly() -> None:
    """Seeded states near the edge of the brake-safe set, one hazard each (obstacle, red light,
    pedestrian) under sampled: every one with h >= 0 ends the period at h' >= 0 in exact
    arithmetic from the executed float command. Before the cap was rounded inward, about 7 % of
    the cap-bound ones ended at h' ≈ −1e-16 m."""
    rng = random.Random(20260)
    guard = Guard(params=SAMPLED)
    premise = capped = 0
    for _ in range(1200):
        kind = rng.choice(["r1", "r3", "r4"])
        v, d = _near_the_cap(rng)
        rep = replay(kind, scene_for(kind, v, d, SAMPLED), SAMPLED, guard=guard)
        if rep.h_m < 0:
            continue
        premise += 1
        capped += -1 < rep.decision.command.u < 1 and bool(rep.decision.binding)
        assert rep.h_next_m >= 0, (kind, v, d, float(rep.h_next_m))
    print(f"{premise} states with h >= 0, {capped} of them with the cap inside (-1, 1): all h' >= 0")
    assert premise >= 1000 and capped >= 300


def test_without_the_inward_cap_a_float_replay_leaves_the_set() -> None:
    """A red light at 3.6274763583905196 m at 4.6799357681507745 m/s: the float evaluation of the
    cap (the fast guard's, not rounded inward) is 9 floats above the real cap and ends the period
    at h' < 0; the reference guard's cap is the largest float below the real cap: h' >= 0, and one
    float more would leave the set (h' is decreasing in u)."""
    kind, v, d = "r3", 4.6799357681507745, 3.6274763583905196
    sc = scene_for(kind, v, d, SAMPLED)
    rep = replay(kind, sc, SAMPLED)
    u = rep.decision.command.u
    fast_u = float(FastGuard(SAMPLED).step_batch(pack([Scene.from_dict(sc)]))[0].u[0])
    assert fast_u > u and _floats_between(u, fast_u) == 9
    assert rep.h_next_m >= 0
    assert replay_with_u(kind, sc, fast_u) < 0
    assert replay_with_u(kind, sc, math.nextafter(u, 1.0)) < 0 <= replay_with_u(kind, sc, u)


def replay_with_u(kind: str, sc: dict[str, object], u: float) -> Fraction:
    """h' of the replay of ``sc`` with the command replaced by ``u`` (the guard's cap forced to u)."""
    from nsguard_ref.rules.base import RuleOutput

    class Forced(Guard):
        def bounds(self, outputs: dict[str, RuleOutput]) -> dict[str, float]:  # type: ignore[override]
            return {**super().bounds(outputs), "red": u}

    return replay(kind, sc, SAMPLED, guard=Forced(params=SAMPLED)).h_next_m


@pytest.mark.parametrize(
    "path",
    [p for p in sorted(FOLDER.glob("*.json")) if ".scene." not in p.name and "uncertain" not in p.name],
    ids=lambda p: p.stem,
)
def test_every_counterexample_scene_replayed_under_sampled_meets_h_next_nonnegative(path: Path) -> None:
    """The scenes of the findings (paper, rss), run through the sampled guard: h' >= 0 exactly.
    (step.invariant.r3_uncertain@sampled is the class limit below p_cap_min, a real violation.)"""
    ce = load(path)
    kind = ce.obligation.rsplit(".", 1)[1]
    rep = replay(kind, ce.scene, SAMPLED)
    assert rep.h_m >= 0 and rep.h_next_m >= 0

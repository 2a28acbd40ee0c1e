"""The catalogue can fail: weaken one bound in a test-only copy of the sources and watch.

Each mutation replaces one derivation result in a :class:`~nsguard_ref.obligations.Sources` copy
(the shipped derivations are untouched), finds the obligations whose queries read it under one
profile, discharges them, and compares the failures with what the mutation must break.
"""

from __future__ import annotations

import pytest
import sympy as sp
import z3

from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations import CATALOGUE, Result, Sources, obligation, run, select
from nsguard_ref.obligations.builder import exact
from nsguard_ref.obligations.discharge import Checker, build, readers
from nsguard_ref.params import load_params

SRC = Sources.default()


def _mutated(key: str, expr: sp.Expr, profile: str) -> tuple[list[Result], dict[tuple[str, str], str]]:
    weak = SRC.replace(key, expr)
    pairs = readers(select(CATALOGUE, [profile]), key, weak)
    results = run(pairs, sources=weak)
    failing = {(r.name, r.profile): r.status for r in results if not r.ok}
    print(f"\n{key} weakened under {profile}: {len(results)} readers, failing {sorted(failing)}")
    return results, failing


def test_dropping_the_reaction_term_from_v_allow_breaks_its_soundness() -> None:
    """v_allow without δ·v solves v²/(2 a_ego) − v_obs²/(2 a_obs) = gap, a larger speed than Eq. 7
    allows: at a_ego = a_obs = 1, δ = 1, gap = 1/2, v_obs = 0 it gives v = 1, and
    d_safe(1) = 1·1 + 1/2 = 3/2 > 1/2. Tightness still holds (the weak v_allow is above the true
    one); step.invariant.r1, a documented finding under paper, now ends below its pin."""
    v_allow = SRC["rss.v_allow_rss"].subs(S.delta_brake.symbol, 0)
    at = {S.a_ego.symbol: 1, S.a_obs.symbol: 1, S.delta_brake.symbol: 1, S.a_accel.symbol: 0}
    weak_v = v_allow.subs({**at, S.gap.symbol: sp.Rational(1, 2), S.v_obs.symbol: 0})
    assert weak_v == 1
    assert SRC["rss.d_safe_rss"].subs({**at, S.v_ego.symbol: weak_v, S.v_obs.symbol: 0}) == sp.Rational(3, 2)
    results, failing = _mutated("rss.v_allow_rss", v_allow, "paper")
    # the paper's documented R1 finding gets worse than its pin: prove fails on it too
    assert failing == {
        ("r1.v_allow_sound", "paper"): "counterexample",
        ("step.invariant.r1", "paper"): "finding_worse",
    }
    assert {r.name for r in results} >= {"r1.v_allow_sound", "r1.v_allow_tight", "range.coll"}
    assert {r.name: r.status for r in results}["r1.v_allow_tight"] == "proved"


def test_dropping_the_square_from_s_max_breaks_the_lateral_acceleration_bound() -> None:
    """With A L/(g_s v) the cap at v = 2 (A = L = g_s = 1, s_floor = 1/4) is 1/2, and the lateral
    acceleration g_s s v²/L = 1/2 · 4 = 2 > A = 1; the cap still lies in [s_floor, 1]."""
    v = S.v_ego.symbol
    s_max = SRC["bicycle.s_max"].subs(v**2, v)
    at = {
        S.a_lat_max.symbol: 1,
        S.wheelbase.symbol: 1,
        S.steer_gain.symbol: 1,
        S.s_floor.symbol: sp.Rational(1, 4),
    }
    cap = s_max.subs({**at, v: 2})
    assert cap == sp.Rational(1, 2)
    assert SRC["bicycle.a_lat"].subs({**at, v: 2, S.s.symbol: cap}) == 2
    results, failing = _mutated("bicycle.s_max", s_max, "paper")
    assert failing == {
        ("r5.lateral_accel_at_cap", "paper"): "counterexample",
        ("step.lateral", "paper"): "counterexample",
    }
    assert {r.name: r.status for r in results}["r5.cap_range"] == "proved"


@pytest.mark.slow
def test_a_sampled_cap_without_the_delay_loses_brake_feasibility() -> None:
    """u_cap with δ = 0 caps the command as if it acted at once, while the commands in flight may
    still be full throttle for δ: the lemma tying the guard's cap stage to the cap acceleration at
    the worst case of the delay (sampled.cap_units) gets a counterexample, and sampled.cap_sound
    and the three whole-step invariants built on it are not proved."""
    cap = SRC["sampled.u_cap"].subs(S.delta_brake.symbol, 0)
    _, failing = _mutated("sampled.u_cap", cap, "sampled")
    assert failing[("sampled.cap_units", "sampled")] == "counterexample"
    for name in ("sampled.cap_sound", "step.invariant.r1", "step.invariant.r3", "step.invariant.r4"):
        assert failing[(name, "sampled")] == "unknown", name  # relies on the lemma that now fails
    # nothing else is refuted: the rest of the tree (the plant lemmas) does not read u_cap
    assert {k for k, st in failing.items() if st == "counterexample"} == {("sampled.cap_units", "sampled")}


@pytest.mark.slow
def test_a_cap_acceleration_off_the_root_fails_soundness_one_way_and_tightness_the_other() -> None:
    """The derivation's a_cap_act 5% too far from zero asks for more than the margin allows
    (sampled.cap_at_actuation refuted); 5% toward zero stays safe but is no longer the largest
    safe acceleration (sampled.cap_maximal refuted). Every parameter is free in both lemmas."""
    a_cap = SRC["sampled.a_cap_act"]
    for scale, refuted in (
        (sp.Rational(21, 20), "sampled.cap_at_actuation"),
        (sp.Rational(19, 20), "sampled.cap_maximal"),
    ):
        results, failing = _mutated("sampled.a_cap_act", a_cap * scale, "sampled")
        assert failing.get((refuted, "sampled")) == "counterexample", (scale, failing)
        assert all(r.fixed == {} for r in results if r.name.startswith("sampled.cap_"))


def test_every_finding_is_pinned_by_a_figure_or_by_the_obligation_that_proves_the_rest() -> None:
    """A finding without a pin could get worse unseen; a region pin must name a real obligation
    stated for the same profile."""
    names = {ob.name: ob for ob in CATALOGUE}
    for ob in CATALOGUE:
        assert set(ob.pins) == set(ob.findings), ob.name
        for profile, pin in ob.pins.items():
            if isinstance(pin, str):
                assert pin in names and profile in names[pin].profiles, (ob.name, pin)
            else:
                assert pin < 0, (ob.name, profile, pin)


def test_a_finding_that_gets_worse_fails_its_pin_not_only_one_that_goes_away() -> None:
    """R3's finding under paper: at v = 0 and a tiny d the red-light bound still allows full
    throttle, so one period ends at h' = −(a_thr dt²/2 + a_thr dt δ + (a_thr dt)²/(2 a_brk)) at
    worst, pinned at −0.4221 m. A v_stop doubled (what a port that forgets the 2 under the root's
    inverse computes) lets the car in faster: the finding is still a finding, but worse than its
    pin, and prove must fail."""
    ob = obligation("step.invariant.r3")
    shipped = run([(ob, "paper")])
    assert [r.status for r in shipped] == ["finding"]
    weak = SRC.replace("template.v_stop", 2 * SRC["template.v_stop"])
    worse = run([(ob, "paper")], sources=weak)
    assert [r.status for r in worse] == ["finding_worse"]
    assert worse[0].reason is not None and "pin -0.4221" in worse[0].reason


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "profile"),
    [(ob.name, p) for ob in CATALOGUE for p, pin in ob.pins.items() if not isinstance(pin, str)],
)
def test_each_pinned_figure_is_reached_within_two_centimetres(name: str, profile: str) -> None:
    """prove shows the finding never goes below its pin; here the finding does reach within 2 cm
    of it (h' < pin + 0.02 m has a model in the pinned domain), so the pin documents the finding
    as it is, not a loose bound a worse guard would still meet. (The figures were measured by
    bisection, nsguard_ref.obligations.discharge.worst_measure.)"""
    ob = obligation(name)
    pin = ob.pins[profile]
    assert not isinstance(pin, str)
    q = build(ob, load_params(profile))
    assert q.measure is not None
    verdict, _ = Checker(ob.strategies, 60.0)(
        [*q.assumptions(), *q.pin_domain, q.measure < exact(pin + 0.02)]
    )
    assert verdict == z3.sat


def test_an_always_brake_guard_fails_the_tightness_obligations() -> None:
    """A guard whose cap and template are always −1 is safe and useless: every sampled.* and
    step.invariant.* obligation still holds for it (full braking keeps every hazard), so only the
    tightness obligations can tell. By hand: v = 0, d = 100 m — full throttle for a period after
    the worst case of the delay ends 100 m away at 1.2 m/s, safe, yet the cap says −1 < 1."""
    brake = SRC.replace("sampled.u_cap", sp.Integer(-1)).replace("template.g_clipped", sp.Integer(-1))
    names = ["tight.cap", *[f"tight.no_needless_braking.{r}" for r in ("r1", "r3", "r4")]]
    pairs = [(obligation(n), "sampled") for n in names]
    results = {r.name: r.status for r in run(pairs, sources=brake)}
    for rule in ("r1", "r3", "r4"):
        assert results[f"tight.no_needless_braking.{rule}"] == "counterexample"
    # tight.cap is proved from its lemmas: the one that ties u_cap to the largest safe
    # acceleration is refuted, so tight.cap is not proved
    assert results["sampled.cap_units_converse"] == "counterexample"
    assert results["tight.cap"] == "unknown"
    shipped = run(pairs)
    assert all(r.status == "proved" for r in shipped)

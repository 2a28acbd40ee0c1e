"""The whole-step invariant in closed loop: the guard decides every period, its command acts after
the delay, the plant of the obligations moves the car in exact rationals (issue 11, point 1)."""

from __future__ import annotations

import dataclasses
import random
from fractions import Fraction

import pytest
import sympy as sp

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.guard import Guard
from nsguard_ref.obligations import plant
from nsguard_ref.params import Params, load_params
from nsguard_ref.testing.closed_loop import brake_margin, plant_step, run_episode

KINDS = ("r1", "r3", "r4")


def _starts(rng: random.Random, params: Params, n: int) -> list[tuple[float, float]]:
    """Random starts inside the invariant's set (h >= 0 at decision), many of them near its edge."""
    out: list[tuple[float, float]] = []
    while len(out) < n:
        v = rng.uniform(0.0, 25.0)
        d = rng.uniform(0.0, 90.0)
        if brake_margin(v, d, params) >= 0:
            out.append((v, d))
    return out


def _edge_starts(params: Params) -> list[tuple[float, float]]:
    """Starts just inside the edge of the set: the smallest float distance with h >= 0."""
    out = []
    for v in (1.0, 8.0, 13.9, 22.0):
        lo, hi = 0.0, 200.0
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (lo, mid) if brake_margin(v, mid, params) >= 0 else (mid, hi)
        out.append((v, hi))
    return out


def test_the_simulators_plant_is_the_obligations_plant() -> None:
    """plant_step is the lowering of plant.one_period: equal, exactly, to sympy's own evaluation,
    on both branches (still moving; stopped inside the period, which then stays stopped)."""
    sampled = DERIVATIONS["sampled"]
    a = S.a_cmd.symbol
    vn, dn = plant.one_period(sampled.result("v_next"), sampled.result("d_next"), a)
    step = plant_step()
    for v, d, acc, t in (
        (10, 40, Fraction(-8), Fraction(1, 20)),
        (1, 5, Fraction(-8), Fraction(1, 2)),
        (0, 3, Fraction(7, 2), Fraction(1, 20)),
    ):
        at = {S.v_ref.symbol: v, S.d.symbol: d, a: sp.Rational(acc), S.dt.symbol: sp.Rational(t)}
        assert step(Fraction(v), Fraction(d), acc, t) == (
            Fraction(str(vn.xreplace(at))),
            Fraction(str(dn.xreplace(at))),
        )
    assert step(Fraction(1), Fraction(5), Fraction(-8), Fraction(1, 2)) == (0, Fraction(5) - Fraction(1, 16))


@pytest.mark.parametrize("kind", KINDS)
def test_under_sampled_no_start_inside_the_set_ever_reaches_the_hazard(kind: str) -> None:
    """Full throttle proposed at every step, full throttle in flight at the start: from any state
    with h >= 0 the car stops before the hazard point and never passes it at any instant."""
    params = load_params("sampled")
    guard = Guard(params=params)
    rng = random.Random(11)
    for v, d in [*_starts(rng, params, 6), *_edge_starts(params)]:
        ep = run_episode(kind, v, d, params, guard=guard)
        assert ep.statuses == {"ok": ep.steps}
        assert not ep.passed, (kind, v, d, float(ep.min_distance_m))
        assert ep.stopped, (kind, v, d)


def test_a_start_outside_the_set_is_not_saved_which_is_what_the_set_says() -> None:
    """h < 0 at decision: even full braking at once cannot stop in time, and the simulator shows
    the car passing the hazard (by exactly -h under sampled: it brakes fully from the worst case)."""
    params = load_params("sampled")
    h = brake_margin(5.0, 3.0, params)
    assert h < 0
    ep = run_episode("r3", 5.0, 3.0, params)
    assert ep.passed and ep.min_distance_m == h


def test_under_paper_the_finding_shows_in_closed_loop() -> None:
    """The paper's red-light and pedestrian bounds ignore the commands in flight: from deep inside
    the set (h ≈ 29 m) the car passes the stop point by tens of centimetres at delta = 0.3 s."""
    params = load_params("paper")
    assert brake_margin(10.0, 40.0, params) > 20
    for kind in ("r3", "r4"):
        ep = run_episode(kind, 10.0, 40.0, params)
        assert ep.min_distance_m < Fraction(-1, 10), (kind, float(ep.min_distance_m))
    assert not run_episode("r3", 10.0, 40.0, load_params("sampled")).passed


@pytest.mark.slow
@pytest.mark.parametrize("kind", KINDS)
def test_many_starts_and_a_delay_that_is_not_a_whole_number_of_periods(kind: str) -> None:
    """SLOW (CI): 60 random starts per hazard under the shipped sampled profile, and 30 with
    delta = 0.32 s (the command starts to act inside a period) and a 0.1 s period: the proofs hold
    for every parameter in range, so the closed loop must too."""
    shipped = load_params("sampled")
    odd = dataclasses.replace(shipped, delta_brake_s=0.32, dt_s=0.1)
    for params, n, seed in ((shipped, 60, 21), (odd, 30, 22)):
        guard = Guard(params=params)
        for v, d in [*_starts(random.Random(seed), params, n), *_edge_starts(params)]:
            ep = run_episode(kind, v, d, params, guard=guard)
            # safety only: near a static obstacle R1 may let the car creep and brake again, so
            # standing still at the end is not part of the property
            assert not ep.passed, (kind, params.delta_brake_s, v, d, float(ep.min_distance_m))

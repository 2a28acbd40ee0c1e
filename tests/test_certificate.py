"""The projection's certificate predicate: one statement that the runtime runs and z3 proves.

:func:`nsguard_ref.certificate.holds` decides, in exact rationals, whether the projector may return
a point; lowered to z3 it is the hypothesis of every ``qp.*`` obligation about the projection. The
tests here break it — drop one of its four conditions in a test-only replacement of
:func:`~nsguard_ref.certificate.conditions` — and watch the general-D obligations fail with a
counterexample that the real predicate rejects, and break the projector's search and watch the
predicate refuse what it finds.
"""

from __future__ import annotations

import random
from fractions import Fraction

import numpy as np
import pytest
import z3

from nsguard_ref import certificate, projection
from nsguard_ref.certificate import CONDITIONS, EXACT
from nsguard_ref.errors import ProjectionError
from nsguard_ref.obligations import CATALOGUE, Result, obligation, run, select
from nsguard_ref.obligations import qp_terms as qp
from nsguard_ref.projection import Projector, augmented_rhs, augmented_rows

F = Fraction
ONE_ROW = np.array([[1.0, 1.0]])  # u + s <= g


def _without(name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Replace the predicate's conditions, for this test only, by all of them but ``name``."""
    full = certificate.conditions

    def weakened(*args: object, **kwargs: object) -> dict[str, object]:
        out = dict(full(*args, **kwargs))
        del out[name]
        return out

    monkeypatch.setattr(certificate, "conditions", weakened)


def _exact(text: str) -> Fraction:
    if text.endswith("?"):  # an algebraic number: not replayable exactly
        pytest.fail(f"counterexample value {text} is not rational")
    return Fraction(text)


def _replay(res: Result, m: int) -> list[str]:
    """The counterexample's (D, g, x0, x, lambda) checked by the real predicate in Fractions."""
    assert res.model is not None
    v = {k: _exact(t) for k, t in res.model.items()}
    D = [(v[f"d_{i}_u"], v[f"d_{i}_s"]) for i in range(m)]
    rows = [*D, *qp.BOX]
    lam = [v[f"lambda_{i}"] for i in range(len(rows))]
    return certificate.failed(
        rows,
        augmented_rhs([v[f"g_{i}"] for i in range(m)]),
        (v["x0_u"], v["x0_s"]),
        (v["x_u"], v["x_s"]),
        lam,
    )


# --------------------------------------------------------------------------- the proofs


def test_the_general_d_obligations_are_proved_for_the_shipped_row_count_and_eight_rows() -> None:
    assert qp.GENERAL_ROWS[0] == len(projection.augmented_rows(qp.TABLE.D)) - 4
    assert qp.GENERAL_ROWS[1] >= 8
    results = run(select(CATALOGUE, ["paper"], "qp.certificate_is_projection.*"))
    status = {r.name: r.status for r in results}
    assert status == {
        "qp.kkt_row_signs": "proved",
        **{f"qp.projection_identity.m{m}": "proved" for m in qp.GENERAL_ROWS},
        **{f"qp.certificate_is_projection.m{m}": "proved" for m in qp.GENERAL_ROWS},
    }


@pytest.mark.parametrize("dropped", CONDITIONS)
def test_dropping_a_condition_from_the_predicate_gives_a_general_d_counterexample(
    dropped: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Without any one of the four conditions some accepted point is not the projection, for a
    general D: e.g. without primal feasibility, λ = 0 and x = x0 outside C; without λ >= 0, a
    proposal inside C pushed out to a row by a negative multiplier; without stationarity, any
    point of C; without complementarity, a positive multiplier on a slack row. z3 finds such a
    point, and the real predicate rejects it for exactly the dropped condition. The lemmas do not
    read the predicate, so they stay proved: the failure is the main obligation's own."""
    _without(dropped, monkeypatch)
    results = run(select(CATALOGUE, ["paper"], "qp.certificate_is_projection.*"))
    by_name = {r.name: r for r in results}
    for m in qp.GENERAL_ROWS:
        res = by_name[f"qp.certificate_is_projection.m{m}"]
        assert res.status == "counterexample", (m, res.status, res.reason)
        assert by_name[f"qp.projection_identity.m{m}"].status == "proved"
        monkeypatch.undo()
        assert _replay(res, m) == [dropped]
        _without(dropped, monkeypatch)
    assert by_name["qp.kkt_row_signs"].status == "proved"


def test_the_shipped_table_obligations_are_stated_on_the_same_predicate(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """qp.optimal and qp.clamp_equals_projection take the certified point from the predicate:
    without λ >= 0 a multiplier can push x away from the clamp (x0 = 0 inside C, x on u <= g_coll
    with λ < 0), so both fail."""
    _without("dual_feasibility", monkeypatch)
    names = ("qp.optimal", "qp.clamp_equals_projection")
    results = run([(obligation(n), "paper") for n in names])  # their lemmas first, unaffected
    assert {r.name: r.status for r in results if r.name in names} == {
        "qp.optimal": "counterexample",
        "qp.clamp_equals_projection": "counterexample",
    }


def test_the_obligations_read_the_rows_the_runtime_certifies_with() -> None:
    """The z3 rows are projection.augmented_rows of the rules table: u <= g_coll is (1, 0), the
    box's -s <= 1 is (0, -1), as exact integers."""
    rows = qp.augmented()
    assert rows == list(augmented_rows(qp.TABLE.D))
    assert rows[0] == (1, 0) and rows[-1] == (0, -1) and all(type(c) is int for r in rows for c in r)
    assert len(rows) == len(qp.TABLE.rows) + 4


# --------------------------------------------------------------------------- the same predicate in z3


def test_the_predicate_gives_the_same_verdict_in_fractions_and_in_z3() -> None:
    """On random small rationals (rows, bounds, x0, x, lambda, with many exact zeros and ties so
    that every condition both holds and fails), each condition evaluated with Fractions equals the
    same condition built from z3 constants and simplified."""
    rng = random.Random(7)
    pick = lambda: F(rng.randint(-2, 2), rng.choice((1, 2)))  # noqa: E731
    seen: set[tuple[str, bool]] = set()
    for _ in range(300):
        n = rng.randint(1, 4)
        A = [(pick(), pick()) for _ in range(n)]
        b, lam = (
            [pick() for _ in range(n)],
            [max(F(0), pick()) if rng.random() < 0.8 else pick() for _ in range(n)],
        )
        x0, x = (pick(), pick()), (pick(), pick())
        exact = certificate.conditions(A, b, x0, x, lam, EXACT)
        zq = lambda v: z3.RealVal(str(v))  # noqa: E731
        lowered = certificate.conditions(
            [(zq(a), zq(c)) for a, c in A],
            [zq(v) for v in b],
            tuple(map(zq, x0)),
            tuple(map(zq, x)),
            [zq(v) for v in lam],
            qp.Z3,
        )
        for name in CONDITIONS:
            assert z3.is_true(z3.simplify(lowered[name])) == exact[name], (name, A, b, x0, x, lam)
            seen.add((name, exact[name]))
    assert seen == {(name, v) for name in CONDITIONS for v in (True, False)}


# --------------------------------------------------------------------------- the runtime


def test_check_certificate_names_the_one_condition_each_wrong_certificate_fails() -> None:
    """One row u + s <= 0. Right: x0 = (1/2, 1/2) projects to (0, 0) with λ = 1/2. Wrong, one
    condition each: x = x0 with no multiplier is outside C (primal); x0 = (-1/4, -1/4) inside C
    pushed to (0, 0) by λ = -1/4 (dual); (0, 0) with λ = 1/2 claimed for x0 = (1/2, 1/4), which
    λ would move to (0, -1/4) (stationarity); x0 = (-1/4, -1/4) moved by λ = 1/8 to
    (-3/8, -3/8), where the row is slack (complementarity)."""
    p = Projector(ONE_ROW)
    assert p.check_certificate([0.5, 0.5], [0.0], [0.0, 0.0], [0], [0.5]) == ()
    assert p.check_certificate([0.5, 0.5], [0.0], [0.5, 0.5], [], []) == ("primal_feasibility",)
    assert p.check_certificate([-0.25, -0.25], [0.0], [0.0, 0.0], [0], [-0.25]) == ("dual_feasibility",)
    assert p.check_certificate([0.5, 0.25], [0.0], [0.0, 0.0], [0], [0.5]) == ("stationarity",)
    assert p.check_certificate([-0.25, -0.25], [0.0], [-0.375, -0.375], [0], [0.125]) == ("complementarity",)
    with pytest.raises(ProjectionError, match="active"):
        p.check_certificate([0.5, 0.5], [0.0], [0.0, 0.0], [5], [0.5])
    with pytest.raises(ProjectionError, match="multipliers"):
        p.check_certificate([0.5, 0.5], [0.0], [0.0, 0.0], [0], [])


def test_the_projector_accepts_nothing_the_predicate_rejects(monkeypatch: pytest.MonkeyPatch) -> None:
    """A broken KKT solve that always proposes x = x0 with zero multipliers: for x0 = (1/2, 1/2)
    outside u + s <= 0 the predicate rejects every candidate and the projector raises instead of
    returning x0; for x0 = (-1/2, 0) inside C the proposal is the projection and is returned."""
    monkeypatch.setattr(projection, "kkt", lambda rows, rhs, x0, active: (x0, (F(0),) * len(active)))
    p = Projector(ONE_ROW)
    with pytest.raises(ProjectionError, match="not certified"):
        p.project([0.5, 0.5], [0.0])
    assert p.project([-0.5, 0.0], [0.0]).x_exact == (F(-1, 2), F(0))


def test_the_predicate_is_the_projectors_only_gate(monkeypatch: pytest.MonkeyPatch) -> None:
    """With primal feasibility dropped from the predicate (the mutation the proofs above catch),
    the same broken KKT solve gets the proposal (1/2, 1/2) accepted although u + s = 1 > 0. (The
    float command is then refused by the inward rounding, which finds no float of C next to the
    accepted point: a second line, not the gate; bypassed here to see what the gate let through.)"""
    monkeypatch.setattr(projection, "kkt", lambda rows, rhs, x0, active: (x0, (F(0),) * len(active)))
    _without("primal_feasibility", monkeypatch)
    with pytest.raises(ProjectionError, match="no float command"):
        Projector(ONE_ROW).project([0.5, 0.5], [0.0])
    monkeypatch.setattr(projection, "inward_point", lambda rows, g, x, n: (float(x[0]), float(x[1])))
    out = Projector(ONE_ROW).project([0.5, 0.5], [0.0])
    assert out.x_exact == (F(1, 2), F(1, 2))
    assert not projection.is_feasible_exact(ONE_ROW, [0.0], out.x_exact)


def test_every_certified_projection_satisfies_the_predicate_and_no_perturbation_does() -> None:
    """Random coupled rows: the returned certificate passes check_certificate, and moving x* by
    a small dyadic step along either axis, or flipping the sign of a positive multiplier, fails
    it."""
    rng = np.random.default_rng(3)
    for _ in range(40):
        D = rng.uniform(-2, 2, size=(3, 2)).round(3)
        g = rng.uniform(0.05, 1, size=3).round(3)  # x = 0 is inside, so C is not empty
        x0 = rng.uniform(-2, 2, size=2).round(3)
        p = Projector(D)
        out = p.project(x0, g)
        assert p.check_certificate(x0, g, out.x_exact, out.active, out.multipliers) == ()
        for du, ds in ((F(1, 1024), 0), (0, F(1, 1024))):
            moved = (out.x_exact[0] + du, out.x_exact[1] + ds)
            assert p.check_certificate(x0, g, moved, out.active, out.multipliers) != ()
        for k, lam in enumerate(out.multipliers):
            if lam > 0:
                flipped = [*out.multipliers[:k], -lam, *out.multipliers[k + 1 :]]
                assert "dual_feasibility" in p.check_certificate(x0, g, out.x_exact, out.active, flipped)


def test_the_catalogue_states_every_general_d_obligation_with_its_lemmas() -> None:
    for m in qp.GENERAL_ROWS:
        ob = obligation(f"qp.certificate_is_projection.m{m}")
        assert set(ob.lemmas) == {f"qp.projection_identity.m{m}", "qp.kkt_row_signs"}
        assert f"{m}x2" in ob.assumptions and "nsguard_ref.certificate.holds" in ob.assumptions

"""The whole catalogue under every profile, and the cvc5 re-check of every exported query.

One run of the catalogue (module fixture) feeds every test here. ``cvc5`` (PyPI) is the second
solver; it is an optional dependency of the package and required by this file.

cvc5 policy (:mod:`nsguard_ref.obligations.smt2`): each exported query goes to cvc5 with a
deterministic resource budget (no wall time), then, while undecided, its derived exports (inlined,
fixed-parameter, split). A verdict different from z3's fails; an obligation no export decides fails
unless :data:`~nsguard_ref.obligations.second_solver.SINGLE_SOLVER` gives the reason.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import pytest
import z3

from nsguard_ref.obligations import CATALOGUE, Result, run, second_solver, select, smt2
from nsguard_ref.obligations import report as rep
from nsguard_ref.obligations.discharge import discharge
from nsguard_ref.obligations.second_solver import Cvc5, SecondSolverError
from nsguard_ref.obligations.smt2 import file_name

PROOFS = Path(__file__).resolve().parents[1] / "proofs"
BY_NAME = {ob.name: ob for ob in CATALOGUE}


@pytest.fixture(scope="module")
def results() -> list[Result]:
    import time

    t0 = time.perf_counter()
    out = run(select(CATALOGUE))
    print("\n" + rep.table(out, time.perf_counter() - t0))
    return out


def test_every_obligation_is_proved_or_a_documented_finding(results: list[Result]) -> None:
    bad = [(r.name, r.profile, r.status, r.reason) for r in results if not r.ok]
    assert bad == []


def test_every_documented_finding_reproduces_and_no_other_goal_fails(results: list[Result]) -> None:
    documented = {(ob.name, p) for ob in CATALOGUE for p in ob.findings}
    found = {(r.name, r.profile) for r in results if r.status == "finding"}
    assert found == documented
    for r in results:
        if r.status == "finding":
            assert (
                r.model
                and r.reason == dict(next(o for o in CATALOGUE if o.name == r.name).findings)[r.profile]
            )


def test_the_sampled_profile_proves_what_paper_does_not(results: list[Result]) -> None:
    """DESIGN §7's expectation, exactly: brake-feasible in discrete time under sampled, not paper."""
    status = {(r.name, r.profile): r.status for r in results}
    for rule in ("r1", "r3", "r4"):
        assert status[(f"step.invariant.{rule}", "paper")] == "finding"
        assert status[(f"step.invariant.{rule}", "sampled")] == "proved"


def test_the_checked_in_snapshot_covers_the_catalogue(results: list[Result]) -> None:
    """proofs/smt2 and proofs/last-report.json hold one entry per obligation × profile; the
    counterexamples folder holds exactly the findings (regenerate with the command in
    proofs/README.md)."""
    pairs = {(r.name, r.profile) for r in results}
    exports = {p.name for p in (PROOFS / "smt2").glob("*.smt2") if not smt2.derived_file(p.name)}
    assert exports == {file_name(n, p) for n, p in pairs}
    last = json.loads((PROOFS / "last-report.json").read_text())
    assert {(r["name"], r["profile"]) for r in last["results"]} == pairs
    findings = {f"{r.name}@{r.profile}.json" for r in results if r.status == "finding"}
    on_disk = {
        p.name for p in (PROOFS / "counterexamples").glob("*.json") if not p.name.endswith(".scene.json")
    }
    assert on_disk == findings


@pytest.mark.slow
def test_cvc5_agrees_with_z3_on_every_exported_query(results: list[Result]) -> None:
    """Every export cvc5 is given (full query, then the derived ones) gets z3's verdict; an
    obligation no export decides has its reason in SINGLE_SOLVER; the recorded table is current."""
    rechecks = second_solver.recheck_all(CATALOGUE, results)
    doc = {
        "rlimit_per": dict(second_solver.RLIMIT_PER),
        "rlimit_derived": dict(second_solver.RLIMIT_DERIVED),
        "route_budgets": {n: dict(b) for n, (b, _) in second_solver.ROUTE_BUDGETS.items()},
        "results": [rc.to_dict() for rc in rechecks],
    }
    print("\n" + "\n".join(second_solver.table(doc)))
    full = sum(rc.decided is not None and rc.decided.route == "full query" for rc in rechecks)
    decided = [rc for rc in rechecks if rc.decided is not None]
    print(f"cvc5 decides {full} of {len(rechecks)} on the full query, {len(decided)} with derived exports")
    disagree = [
        (rc.key, a.route, a.z3, a.cvc5)
        for rc in rechecks
        for a in rc.attempts
        if a.cvc5 in ("sat", "unsat") and a.cvc5 != a.z3
    ]
    assert disagree == []
    assert all(rc.decided.z3 == rc.z3 for rc in decided if rc.decided is not None)
    undocumented = [rc.key for rc in rechecks if rc.decided is None and not rc.reason]
    assert undocumented == []
    assert set(second_solver.SINGLE_SOLVER) <= {
        rc.name for rc in rechecks if rc.decided is None
    }  # none stale
    recorded = json.loads((PROOFS / "smt2" / second_solver.RECORD).read_text())

    def decided(verdict: str) -> str:  # unknown (the budget) and stopped (the hang net) alike
        return verdict if verdict in ("sat", "unsat") else "none"

    routes = {
        (r["name"], r["profile"]): [(a["route"], decided(a["cvc5"])) for a in r["attempts"]]
        for r in recorded["results"]
    }
    now = {(rc.name, rc.profile): [(a.route, decided(a.cvc5)) for a in rc.attempts] for rc in rechecks}
    assert routes == now


def _planted(text: str) -> str:
    """The query with its negated goal replaced by the goal: the wrong question."""
    assertions = smt2.assertions_of(text)
    last = assertions[-1]
    assert z3.is_not(last)
    solver = z3.Solver()
    solver.add(*assertions[:-1], last.arg(0))
    return smt2.to_smt2(solver, "planted", "paper", "planted")


def test_a_planted_wrong_query_gets_a_different_verdict() -> None:
    """range.coll@paper is proved (unsat); with its goal un-negated cvc5 finds it sat, and the
    re-check reports a verdict different from z3's, not agreement."""
    pytest.importorskip("cvc5", reason="the second solver is the optional PyPI package cvc5")
    res = discharge(BY_NAME["range.coll"], "paper")
    assert res.status == "proved" and res.expected == "unsat"
    wrong = dataclasses.replace(res, smt2=_planted(res.smt2))
    with Cvc5() as cvc5:
        assert cvc5.check(res.smt2).verdict == "unsat"
        rc = second_solver.recheck(BY_NAME["range.coll"], wrong, cvc5)
    assert rc.decided is not None and rc.decided.route == "full query"
    assert rc.decided.cvc5 == "sat" and rc.decided.z3 == "unsat" and not rc.agrees


def test_the_resource_limit_is_what_stops_cvc5() -> None:
    """sampled.full_brake_invariant@paper needs ~22k units in QF_NRA: with 2,000 it is unknown
    (resource out) twice with the same count; with the shipped budget it is decided."""
    pytest.importorskip("cvc5", reason="the second solver is the optional PyPI package cvc5")
    res = discharge(BY_NAME["sampled.full_brake_invariant"], "paper")
    assert res.expected == "unsat"
    tiny, enough = {"QF_NRA": 2000}, {"QF_NRA": second_solver.RLIMIT_PER["QF_NRA"]}
    with Cvc5() as cvc5:
        first, second = cvc5.check(res.smt2, tiny), cvc5.check(res.smt2, tiny)
        decided = cvc5.check(res.smt2, enough)
    assert first.verdict == second.verdict == "unknown"
    assert "RESOURCEOUT" in first.detail and first == second
    assert decided.verdict == "unsat" and 2000 < decided.units <= second_solver.RLIMIT_PER["QF_NRA"]


def test_derived_exports_keep_the_verdict() -> None:
    """Inlining keeps a sat query sat and an unsat one unsat; the cases of a split cover the query."""
    x, y = z3.Reals("x y")
    d = z3.Real("d")
    unsat = [d == x * y, x >= 1, y >= 1, d < 1]
    sat = [d == x * y, x >= 1, y >= 1, d > 5]
    for query, verdict in ((unsat, z3.unsat), (sat, z3.sat)):
        inlined = smt2.inline_definitions(query)
        assert all(not any(v.eq(d) for v in z3.z3util.get_vars(a)) for a in inlined)
        s = z3.Solver()
        s.add(*inlined)
        assert s.check() == verdict
    m = z3.If(x > y, x, y)
    cases = smt2.case_split([m < x, z3.Or(y > 2, y < -2)])
    assert len(cases) == 4  # the disjunction's two disjuncts × the if-then-else's condition
    assert len(smt2.case_split([m > 0], max_cases=1)) == 0


def test_a_pinned_finding_is_confirmed_and_a_wrong_pin_is_not() -> None:
    """step.invariant.r1@paper is a finding (sat): with every input pinned to z3's counterexample
    cvc5 finds it sat too; with the ego speed pinned to 0 instead (a car at rest keeps J) the pinned
    query is unsat for both solvers, so the route confirms this counterexample, not any."""
    pytest.importorskip("cvc5", reason="the second solver is the optional PyPI package cvc5")
    ob = BY_NAME["step.invariant.r1"]
    res = discharge(ob, "paper")
    assert res.status == "finding" and res.expected == "sat" and res.model
    level = second_solver.route_level(ob, res, "pinned")
    assert level is not None and level.route == "pinned model" and len(level.exports) == 1
    wrong = dataclasses.replace(res, model={**res.model, "v_mps": "0", "v_act_mps": "0"})
    with Cvc5() as cvc5:
        assert cvc5.check(level.exports[0].text, second_solver.RLIMIT_DERIVED).verdict == "sat"
        assert second_solver.z3_verdict(ob, level.exports[0].assertions) == "sat"
        bad = second_solver.route_level(ob, wrong, "pinned")
        assert bad is not None
        assert second_solver.z3_verdict(ob, bad.exports[0].assertions) == "unsat"
        assert cvc5.check(bad.exports[0].text, second_solver.RLIMIT_DERIVED).verdict == "unsat"


TRIVIAL = "(set-logic ALL)\n(declare-const x Real)\n(assert (> x 0))\n(check-sat)\n"


def test_a_worker_that_dies_is_reported_at_once_not_after_the_start_up_wait(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A worker that exits before it is ready (an import that fails in the child, say) is an error
    naming its exit code as soon as it has gone (the start-up wait is 300 s); a worker that dies
    during a query is a ``stopped`` answer, and the next query gets a fresh worker."""
    pytest.importorskip("cvc5", reason="the second solver is the optional PyPI package cvc5")
    monkeypatch.setattr(Cvc5, "worker", staticmethod(sys.exit))  # exits 1 on its pipe argument
    with Cvc5() as cvc5, pytest.raises(SecondSolverError, match="exited with code 1 before it was ready"):
        cvc5.check(TRIVIAL)
    monkeypatch.undo()
    with Cvc5() as cvc5:
        assert cvc5.check(TRIVIAL, {"QF_LRA": 1000}).verdict == "sat"
        assert cvc5._proc is not None
        cvc5._proc.kill()  # dies between queries: the next query starts a fresh worker
        cvc5._proc.join()
        assert cvc5.check(TRIVIAL, {"QF_LRA": 1000}).verdict == "sat"

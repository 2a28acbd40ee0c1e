"""The whole catalogue under every profile, and the cvc5 re-check of every exported query.

One run of the catalogue (module fixture) feeds every test here. ``cvc5`` (PyPI) is the second
solver; it is an optional dependency of the package and required by this file.

cvc5 policy: each exported query goes to cvc5 with a budget of :data:`CVC5_BUDGET_S`. A verdict
different from z3's fails; ``unknown`` fails. Queries listed in
:data:`~nsguard_ref.obligations.smt2.CVC5_UNKNOWN_ALLOWED` (cvc5 gives no verdict within the
budget; each with its reason) are not sent, and the test prints them as not re-checked.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nsguard_ref.obligations import CATALOGUE, Result, run, select
from nsguard_ref.obligations import report as rep
from nsguard_ref.obligations.smt2 import CVC5_UNKNOWN_ALLOWED, Cvc5, file_name

PROOFS = Path(__file__).resolve().parents[1] / "proofs"
CVC5_BUDGET_S = 3.0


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
    assert {p.name for p in (PROOFS / "smt2").glob("*.smt2")} == {file_name(n, p) for n, p in pairs}
    last = json.loads((PROOFS / "last-report.json").read_text())
    assert {(r["name"], r["profile"]) for r in last["results"]} == pairs
    findings = {f"{r.name}@{r.profile}.json" for r in results if r.status == "finding"}
    on_disk = {
        p.name for p in (PROOFS / "counterexamples").glob("*.json") if not p.name.endswith(".scene.json")
    }
    assert on_disk == findings


def test_cvc5_agrees_with_z3_on_every_exported_query(results: list[Result]) -> None:
    """Same verdict as z3 on every query outside CVC5_UNKNOWN_ALLOWED; those are listed."""
    pytest.importorskip("cvc5", reason="the second solver is the optional PyPI package cvc5")
    keys = {f"{r.name}@{r.profile}" for r in results}
    assert set(CVC5_UNKNOWN_ALLOWED) <= keys  # no stale entries
    disagree, unknown, agreed, listed = [], [], 0, []
    with Cvc5(CVC5_BUDGET_S) as cvc5:
        for r in results:
            key = f"{r.name}@{r.profile}"
            if key in CVC5_UNKNOWN_ALLOWED:
                listed.append(key)
                continue
            verdict, detail = cvc5.check(r.smt2)
            if verdict not in ("sat", "unsat"):
                unknown.append((key, verdict, detail))
            elif verdict != r.expected:
                disagree.append((key, r.expected, verdict))
            else:
                agreed += 1
    print(f"\ncvc5 agrees with z3 on {agreed} of {len(results)} queries; not re-checked ({len(listed)}):")
    for key in listed:
        print(f"  {key}: {CVC5_UNKNOWN_ALLOWED[key]}")
    assert disagree == []
    assert unknown == []

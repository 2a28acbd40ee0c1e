"""The obligation machinery: discharge semantics, the catalogue's shape, rule compositions, reports.

The whole catalogue is run in ``test_obligations_solvers.py``; these tests use small obligations
whose verdicts are known by hand, and the cheap parts of the real catalogue.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from fractions import Fraction
from pathlib import Path
from types import MappingProxyType

import pytest
import sympy as sp
import z3

from nsguard_ref.cli import main
from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.guard import Guard
from nsguard_ref.obligations import CATALOGUE, Obligation, Sources, discharge, obligation, run, select
from nsguard_ref.obligations import report as rep
from nsguard_ref.obligations.builder import Builder, ObligationError, exact
from nsguard_ref.obligations.replay import scene_for
from nsguard_ref.paper_refs import covers
from nsguard_ref.params import PROFILES, load_params

# ---------------------------------------------------------------------------------------------
# discharge semantics on obligations with hand-known verdicts

_COVERS = covers("Eq. 11", note="a test obligation")
"""What the test obligations below cover (an obligation must name its paper items)."""


def _x(b: Builder, low: float | None = None) -> z3.ArithRef:
    return b.var(b.scene("x", low))


def test_an_implication_that_holds_is_proved() -> None:
    """x >= 0 implies x + 1 > 0: no x >= 0 has x + 1 <= 0, so assumptions ∧ ¬goal is unsat."""
    ob = Obligation(
        name="t.proved",
        covers=_COVERS,
        statement="x + 1 > 0",
        assumptions="x >= 0",
        build=lambda b: _x(b, 0.0) + 1 > 0,
    )
    res = discharge(ob, "paper")
    assert (res.status, res.query, res.expected) == ("proved", "full", "unsat")
    assert res.smt2.rstrip().endswith("(check-sat)") and "(set-logic ALL)" in res.smt2


def test_a_false_goal_gives_its_counterexample_as_numbers() -> None:
    """x*x > 0 fails only at x = 0, so the model must be exactly x = 0."""

    def build(b: Builder) -> z3.BoolRef:
        x = _x(b)
        return x * x > 0

    res = discharge(
        Obligation(name="t.cex", covers=_COVERS, statement="x^2 > 0", assumptions="-", build=build), "paper"
    )
    assert res.status == "counterexample" and res.ok is False
    assert res.model == {"x": "0"}


def test_unsatisfiable_assumptions_are_vacuous_not_proved() -> None:
    """x >= 1 and x <= 0 admit no x; any goal would be 'proved' — the status must say vacuous."""

    def build(b: Builder) -> z3.BoolRef:
        x = _x(b, 1.0)
        b.assume(x <= 0)
        return x > 5

    res = discharge(
        Obligation(name="t.vac", covers=_COVERS, statement="-", assumptions="-", build=build), "paper"
    )
    assert (res.status, res.query) == ("vacuous", "vacuity")


def test_a_square_root_of_a_possibly_negative_radicand_is_undefined() -> None:
    """sqrt(x) for a free real x: the side condition r*r == x would silently exclude x < 0."""

    def build(b: Builder) -> z3.BoolRef:
        x = b.scene("x")
        return b.lower(sp.sqrt(x)) >= 0

    res = discharge(
        Obligation(name="t.dom", covers=_COVERS, statement="-", assumptions="-", build=build), "paper"
    )
    assert (res.status, res.query) == ("undefined", "domain")
    assert res.model is not None and Fraction(res.model["x"]) < 0


def test_the_same_root_with_a_nonnegative_radicand_is_proved() -> None:
    """With x >= 0 declared, sqrt(x) >= 0 holds and no input is excluded: proved."""

    def build(b: Builder) -> z3.BoolRef:
        x = b.scene("x", 0.0)
        return b.lower(sp.sqrt(x)) >= 0

    assert (
        discharge(
            Obligation(name="t.dom_ok", covers=_COVERS, statement="-", assumptions="-", build=build), "paper"
        ).status
        == "proved"
    )


def test_no_verdict_is_unknown_with_z3s_reason_never_proved() -> None:
    """x**y = 3 with a real exponent is outside z3's decidable arithmetic: it answers unknown."""

    def build(b: Builder) -> z3.BoolRef:
        x, y = _x(b, 1.0), b.var(b.scene("y", 1.0))
        return x**y != 3

    res = discharge(
        Obligation(name="t.unk", covers=_COVERS, statement="-", assumptions="-", build=build, timeout_s=2.0),
        "paper",
    )
    assert res.status == "unknown" and not res.ok
    assert res.reason and "default" in res.reason and "preprocess" in res.reason


def test_a_documented_finding_is_reported_as_such_and_a_stale_one_is_not_ok() -> None:
    """The same false goal is a finding where documented; a documented finding that holds is stale."""

    def false_goal(b: Builder) -> z3.BoolRef:
        return _x(b, 0.0) > 1

    doc = MappingProxyType({"paper": "x may be small"})
    found = discharge(
        Obligation(
            name="t.f", covers=_COVERS, statement="-", assumptions="-", build=false_goal, findings=doc
        ),
        "paper",
    )
    assert (found.status, found.ok, found.reason) == ("finding", True, "x may be small")
    assert found.model is not None and Fraction(found.model["x"]) <= 1
    stale = discharge(
        Obligation(
            name="t.s",
            covers=_COVERS,
            statement="-",
            assumptions="-",
            build=lambda b: _x(b, 2.0) > 1,
            findings=doc,
        ),
        "paper",
    )
    assert stale.status == "finding_not_reproduced" and not stale.ok


def test_an_abstract_proof_needs_no_definition_and_otherwise_the_full_query_decides() -> None:
    """With y := x² abstractable: min(y, 1) <= 1 holds for every y, so the abstract query (y
    free) already proves it; y >= 0 needs the definition (abstract: sat at y = −1; full: unsat)."""

    def capped(b: Builder) -> z3.BoolRef:
        y = b.define("y", b.scene("x") ** 2, abstractable=True)
        return b.lower(sp.Min(y, 1)) <= 1

    def square(b: Builder) -> z3.BoolRef:
        y = b.define("y", b.scene("x") ** 2, abstractable=True)
        return b.var(y) >= 0

    assert (
        discharge(
            Obligation(name="t.a", covers=_COVERS, statement="-", assumptions="-", build=capped), "paper"
        ).query
        == "abstract"
    )
    full = discharge(
        Obligation(name="t.b", covers=_COVERS, statement="-", assumptions="-", build=square), "paper"
    )
    assert (full.status, full.query) == ("proved", "full")


def test_a_proof_resting_on_an_unproved_lemma_is_not_counted() -> None:
    """The dependent assumes an instance of a false lemma (x > 1 for every x >= 0); its own query
    is then unsat, but the run must report it unknown, naming the lemma."""
    lemma = Obligation(
        name="t.lemma", covers=_COVERS, statement="-", assumptions="-", build=lambda b: _x(b, 0.0) > 1
    )

    def dependent(b: Builder) -> z3.BoolRef:
        x = _x(b, 0.0)
        b.lemma("t.lemma", x > 1)
        return x > 1

    dep = Obligation(
        name="t.dep", covers=_COVERS, statement="-", assumptions="-", build=dependent, lemmas=("t.lemma",)
    )
    results = run([(dep, "paper")], catalogue=[lemma, dep])
    assert [r.name for r in results] == ["t.lemma", "t.dep"]  # the lemma runs first
    assert results[0].status == "counterexample"
    assert results[1].status == "unknown" and "t.lemma is counterexample" in (results[1].reason or "")


def test_undeclared_symbols_and_unknown_parameters_are_errors() -> None:
    b = Builder(load_params("paper"), Sources.default(), "free")
    with pytest.raises(ObligationError, match="not declared"):
        b.lower(sp.Symbol("nowhere"))
    with pytest.raises(ObligationError, match="not a numeric parameter"):
        b.param("yellow_is_red")


def test_free_parameters_range_over_the_spec_and_fixed_ones_take_the_profile_values() -> None:
    """a_ego_mps2 has range [0.5, 12] in spec/params.toml and the value 4.0 in every profile."""
    free = Builder(load_params("paper"), Sources.default(), "free")
    term = free.param_term("a_ego_mps2")
    s = z3.Solver()
    s.add(*free.query(z3.BoolVal(True)).core)
    assert s.check(term < 0.5) == z3.unsat and s.check(term == 12) == z3.sat
    fixed = Builder(load_params("paper"), Sources.default(), "fixed")
    assert fixed.param_term("a_ego_mps2").eq(z3.RealVal(4)) and fixed.fixed == {"a_ego_mps2": 4.0}


# ---------------------------------------------------------------------------------------------
# the catalogue as data

REQUIRED = {
    "range.coll",
    "range.speed",
    "range.red",
    "range.ped",
    "brake.admissible",
    "r1.v_allow_sound",
    "r1.v_allow_tight",
    "r1.v_allow_monotone_gap",
    "r1.g_monotone_gap",
    "r1.d_safe_continuous",
    "template.slack",
    "template.brake",
    "r5.cap_range",
    "r5.lateral_accel_at_cap",
    "qp.feasible",
    "qp.optimal",
    "qp.identity",
    "qp.never_widens",
    "qp.only_slows",
    "qp.non_expansive",
    "qp.clamp_equals_projection",
    "step.invariant.r1",
    "step.invariant.r3",
    "step.invariant.r4",
}


def test_the_catalogue_has_every_obligation_of_design_section_7_once() -> None:
    names = [ob.name for ob in CATALOGUE]
    assert len(names) == len(set(names))
    assert set(names) >= REQUIRED


def test_every_obligation_says_what_it_covers_and_its_findings_are_for_its_profiles() -> None:
    for ob in CATALOGUE:
        assert ob.covers and ob.statement and ob.assumptions, ob.name
        assert set(ob.profiles) <= set(PROFILES), ob.name
        assert set(ob.findings) <= set(ob.profiles), ob.name
        for text in ob.findings.values():
            assert text.endswith(".") and re.search(r"\.\s+[A-Z]", text) is None, (ob.name, text)
        if ob.parameters == "fixed":
            assert ob.parameters_why, ob.name
        if ob.findings:
            assert ob.replay is not None, ob.name  # every finding can become a scene
        for lemma in ob.lemmas:
            assert obligation(lemma).name == lemma


def test_the_sampled_data_obligation_fails_only_as_documented_under_paper() -> None:
    """DESIGN §7: brake feasibility in discrete time fails under paper and holds under sampled."""
    for rule in ("r1", "r3", "r4"):
        ob = obligation(f"step.invariant.{rule}")
        assert "paper" in ob.findings and "sampled" not in ob.findings


def test_select_filters_by_glob_and_profile() -> None:
    pairs = select(CATALOGUE, ["sampled"], "qp.*")
    assert {p for _, p in pairs} == {"sampled"} and all(o.name.startswith("qp.") for o, _ in pairs)
    assert len(pairs) == 15  # 10 on the shipped table, the row-sign lemma, 2 x (identity, general D)
    assert [o.name for o, _ in select(CATALOGUE, None, "range.coll@rss")] == ["range.coll"]


def test_the_default_sources_are_the_derivations_own_results() -> None:
    src = Sources.default()
    assert src["rss.v_allow_rss"] is DERIVATIONS["rss"].result("v_allow_rss")
    weaker = src.replace("rss.v_allow_rss", sp.Integer(0))
    assert weaker.replaced == ("rss.v_allow_rss",) and src.replaced == ()
    with pytest.raises(KeyError, match="unknown source"):
        src.replace("rss.nothing", sp.Integer(0))


# ---------------------------------------------------------------------------------------------
# the obligations state the composition the guard runs


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize("rule", ["R1", "R2", "R3", "R4", "R5"])
def test_the_obligations_state_the_very_composition_the_guard_evaluates(profile: str, rule: str) -> None:
    """One object, not two equal ones: the builder and the running guard's formulas hold the same
    cached composition (nsguard_ref.derivations.compositions), so nothing can drift between them."""
    params = load_params(profile)
    ran = Guard(params=params).formulas.compositions[rule].composition
    assert Builder(params, Sources.default(), "fixed").composition(rule) is ran


def _pinned(b: Builder, name: str, value: float) -> sp.Symbol:
    """A scene input fixed to ``value`` by an assumption (sympy never sees the number)."""
    sym = b.scene(name)
    b.assume(b.var(sym) == exact(value))
    return sym


def _z3_value(b: Builder, sym: sp.Symbol) -> float:
    q = b.query(z3.BoolVal(True))
    solver = z3.Solver()
    solver.add(*q.assumptions())
    assert solver.check() == z3.sat
    val = solver.model().eval(b.var(sym), model_completion=True)
    if z3.is_algebraic_value(val):
        val = val.approx(30)
    return float(Fraction(val.numerator_as_long(), val.denominator_as_long()))


@pytest.mark.parametrize("profile", PROFILES)
@pytest.mark.parametrize(
    ("kind", "v_mps", "d_m"),
    [
        ("r1", 3.0, 1.502),
        ("r1", 8.0, 20.0),
        ("r1", 12.0, 1.0),
        ("r3", 1.0, 0.383),
        ("r3", 10.0, 30.0),
        ("r4", 5.0, 8.0),
        ("r4", 0.0, 0.5),
    ],
)
def test_the_z3_lowering_of_each_composition_gives_the_guards_bound(
    profile: str, kind: str, v_mps: float, d_m: float
) -> None:
    """The z3 definitions of a rule's stages, at the guard's own measured inputs, have exactly one
    model whose bound is the guard's. Known answer (r1, paper, v = 3, gap = 1.502): d_safe(v) =
    0.3 v + v²/8, so v_allow = 4(−0.3 + sqrt(0.09 + 0.751)) = 2.46824 and g = (2.46824 − 3)/2 =
    −0.26588."""
    params = load_params(profile)
    decision, _ = Guard(params=params).step(scene_for(kind, v_mps, d_m, params))
    rule = {"r1": "R1", "r3": "R3", "r4": "R4"}[kind]
    hazard = decision.outputs[rule].hazard
    assert hazard is not None
    b = Builder(params, Sources.default(), "fixed")
    v, d = _pinned(b, "v_mps", v_mps), _pinned(b, "d_m", hazard.distance_m)
    if kind == "r1":
        stages = b.compose("R1", {S.gap_signed: d, S.v_obs: 0, S.v_ego: v})
        g = stages["g_coll"]
    elif kind == "r3":
        line = d + S.front_overhang.symbol + S.tl_buffer.symbol
        g = b.compose("R3", {S.v_ego: v, S.stop_line: line, S.confidence: 1})["g_red"]
    else:
        x = d + S.front_overhang.symbol + S.ped_buffer.symbol
        g = b.compose("R4", {S.v_ego: v, S.ped_x: x, S.ped_y: 0, S.v_toward: 0})["g_ped"]
    expected = _z3_value(b, g)
    assert math.isclose(decision.outputs[rule].value, expected, rel_tol=1e-12, abs_tol=1e-12)
    if (profile, kind, v_mps) == ("paper", "r1", 3.0):
        assert math.isclose(expected, -0.26588, abs_tol=5e-5)


@pytest.mark.parametrize("v_mps", [0.0, 2.0, 9.0, 25.0])
def test_the_z3_lowering_of_r5_gives_the_guards_steering_cap(v_mps: float) -> None:
    """At 9 m/s: A L/(g_s v²) = 4·1.327/(0.36848·81) = 0.17784 (above the floor 0.1)."""
    params = load_params("paper")
    b = Builder(params, Sources.default(), "fixed")
    expected = _z3_value(b, b.compose("R5", {S.v_ego: _pinned(b, "v_mps", v_mps)})["g_lat"])
    decision, _ = Guard(params=params).step(scene_for("r3", v_mps, 50.0, params))
    assert math.isclose(decision.bounds["lat"], expected, rel_tol=1e-12)
    if v_mps == 9.0:
        assert math.isclose(expected, 0.17784, abs_tol=5e-6)


# ---------------------------------------------------------------------------------------------
# reports and the command line


def _results() -> list:
    pairs = [(obligation("template.slack"), "paper"), (obligation("step.invariant.r3"), "paper")]
    bad = Obligation(
        name="t.bad", covers=_COVERS, statement="-", assumptions="-", build=lambda b: _x(b, 0.0) > 1
    )
    return [*run(pairs), discharge(bad, "paper")]


def test_junit_passes_proofs_and_findings_and_fails_counterexamples() -> None:
    results = _results()
    assert [r.status for r in results] == ["proved", "finding", "counterexample"]
    root = ET.fromstring(rep.junit(results, 1.0))
    assert root.get("tests") == "3" and root.get("failures") == "1"
    cases = {c.get("name"): c for c in root.iter("testcase")}
    assert list(cases["template.slack"]) == []
    finding = cases["step.invariant.r3"]
    assert finding.find("failure") is None and "documented finding" in (finding.findtext("system-out") or "")
    fail = cases["t.bad"].find("failure")
    assert fail is not None and fail.get("type") == "counterexample" and "x = " in (fail.text or "")
    assert not list(root.iter("skipped"))


def test_the_table_lists_every_result_and_the_total() -> None:
    text = rep.table(_results(), 1.25)
    assert "template.slack" in text and "total 1.25 s" in text
    assert "1 counterexample, 1 finding, 1 proved" in text


def test_prove_cli_writes_json_junit_and_smt2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(
        [
            "prove",
            "--profile",
            "rss",
            "--only",
            "template.*",
            "--json",
            "--junit",
            str(tmp_path / "j.xml"),
            "--smt2",
            str(tmp_path / "smt2"),
            "--report",
            str(tmp_path / "r.json"),
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert {r["name"] for r in out} == {
        "template.range",
        "template.monotone_v_stop",
        "template.slack",
        "template.brake",
        "template.full_brake",
    }
    assert all(r["status"] == "proved" and r["profile"] == "rss" and r["seconds"] >= 0 for r in out)
    assert sorted(p.name for p in (tmp_path / "smt2").iterdir()) == sorted(
        f"{r['name']}@rss.smt2" for r in out
    )
    assert ET.parse(tmp_path / "j.xml").getroot().get("failures") == "0"
    assert json.loads((tmp_path / "r.json").read_text())["total_seconds"] > 0


def test_prove_cli_exits_nonzero_when_nothing_matches(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["prove", "--only", "no.such.*"]) == 2
    assert "no obligation matches" in capsys.readouterr().err


# -- the whole-step invariant over free parameters (issue 11) ----------------------------------------
def _tree(name: str) -> set[str]:
    out = {name}
    for lem in obligation(name).lemmas:
        out |= _tree(lem)
    return out


def test_the_whole_step_invariant_under_sampled_is_proved_with_every_parameter_free() -> None:
    """step.invariant.{r1,r3,r4} and every lemma under them: proved under sampled with no parameter
    fixed (the report's ``fixed`` map is empty), so the theorem holds for every valid profile."""
    names = ["step.invariant.r1", "step.invariant.r3", "step.invariant.r4", "tight.cap"]
    results = run([(obligation(n), "sampled") for n in names])
    by_name = {r.name: r for r in results}
    tree = set().union(*(_tree(n) for n in names))
    assert tree <= set(by_name)
    for name in tree:
        r = by_name[name]
        assert r.status == "proved", (name, r.status, r.reason)
        assert obligation(name).mode("sampled") == "free" and r.fixed == {}, name
    assert "sampled.cap_sound" in tree and "sampled.cap_at_actuation" in tree


def test_a_finding_keeps_the_profiles_values_so_it_replays() -> None:
    """Under paper the same invariant is a finding, fixed at the profile's values (its
    counterexample replays through Guard('paper')); under sampled it is free."""
    ob = obligation("step.invariant.r1")
    assert ob.mode("paper") == "fixed" and ob.mode("sampled") == "free"
    (res,) = run([(ob, "paper")])
    assert res.status == "finding" and res.fixed["a_brake_max_mps2"] == load_params("paper").a_brake_max_mps2


def test_a_free_obligation_is_not_proved_on_a_lemma_proved_only_at_fixed_values() -> None:
    """Using an instance of a fixed-parameter lemma in a free-parameter proof would claim more than
    was proved: the result is downgraded to unknown, naming the lemma."""
    lemma = Obligation(
        name="test.fixed_lemma",
        covers=_COVERS,
        statement="a_brk > 0",
        assumptions="none",
        build=lambda b: b.var(S.a_brake_max.symbol) > 0,
        parameters="fixed",
        parameters_why="test",
        profiles=("sampled",),
    )

    def uses_it(b: Builder) -> z3.BoolRef:
        b.lemma("test.fixed_lemma", b.var(S.a_brake_max.symbol) > 0)
        return b.var(S.a_brake_max.symbol) > 0

    top = Obligation(
        name="test.free_top",
        covers=_COVERS,
        statement="a_brk > 0",
        assumptions="none",
        build=uses_it,
        profiles=("sampled",),
        lemmas=("test.fixed_lemma",),
    )
    results = run([(top, "sampled")], catalogue=[lemma, top])
    assert [r.name for r in results] == ["test.fixed_lemma", "test.free_top"]
    assert results[0].status == "proved"
    assert results[1].status == "unknown" and "test.fixed_lemma" in (results[1].reason or "")
    free_lemma = Obligation(
        name="test.fixed_lemma",
        covers=_COVERS,
        statement="a_brk > 0",
        assumptions="none",
        build=lambda b: b.var(S.a_brake_max.symbol) > 0,
        profiles=("sampled",),
    )
    assert run([(top, "sampled")], catalogue=[free_lemma, top])[1].status == "proved"


def test_lemmas_of_lemmas_run_first() -> None:
    """prove --only step.invariant.r1 runs the whole lemma tree under it, each lemma before its user."""
    results = run(select(CATALOGUE, ["sampled"], "step.invariant.r1"))
    order = [r.name for r in results]
    for r in results:
        for lem in obligation(r.name).lemmas:
            assert order.index(lem) < order.index(r.name), (lem, r.name)
    assert "sampled.cap_units" in order and order[-1] == "step.invariant.r1"
    assert all(r.status == "proved" for r in results)


def test_the_same_query_is_remembered_and_a_changed_one_is_solved_again() -> None:
    """discharge remembers a result by its query: the same obligation again is the same Result;
    a weaker source (rss.v_allow_rss := 0) changes the query, and it is solved afresh (and still
    proved: 0 is a sound, if useless, allowed speed); clear_memo forgets."""
    from nsguard_ref.obligations.discharge import clear_memo

    ob = obligation("r1.v_allow_sound")
    first = discharge(ob, "rss")
    assert discharge(ob, "rss") is first
    weaker = Sources.default().replace("rss.v_allow_rss", sp.Integer(0))
    other = discharge(ob, "rss", sources=weaker)
    assert other is not first and other.smt2 != first.smt2
    clear_memo()
    again = discharge(ob, "rss")
    assert again is not first and (again.status, again.smt2) == (first.status, first.smt2)


def test_an_obligation_is_built_by_keyword() -> None:
    """Its first fields are all text (name, statement, assumptions): given by position, two could
    swap unseen, so the constructor takes keywords only."""
    with pytest.raises(TypeError, match="positional"):
        Obligation("x", covers("R1"), "statement", "assumptions", lambda b: z3.BoolVal(True))  # type: ignore[call-arg]
    ob = Obligation(
        name="x", covers=covers("R1"), statement="s", assumptions="a", build=lambda b: z3.BoolVal(True)
    )
    assert (ob.statement, ob.assumptions) == ("s", "a")

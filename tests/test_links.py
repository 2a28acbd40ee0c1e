"""The links the rules, the obligations and the fidelity table declare as data (paper items,
derivations, obligation prefixes): the shipped ones hold, the indexes are generated from them,
and every way of breaking them is reported by ``nsguard-ref docs --check``."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.docs_gen import (
    FIDELITY,
    RULE_TESTS,
    DocSources,
    FidelityRow,
    ObligationIndex,
    check,
    composition_derivations,
    declared_link_problems,
    link_problems,
    obligation_index,
)
from nsguard_ref.obligations import CATALOGUE, Obligation
from nsguard_ref.paper_refs import Covers, PaperRef, PaperRefError, covers, refs, render_refs
from nsguard_ref.rules import RULES
from nsguard_ref.rules.base import RuleLinks

DOCS = Path(__file__).resolve().parents[1] / "docs"


@dataclasses.dataclass(frozen=True)
class _Rule:
    """A rule's declared face (what the link checks read), to plant broken links on."""

    name: str
    bound: str
    title: str
    links: RuleLinks


def _with_links(name: str, **changes: Any) -> list[Any]:
    """The shipped rules with ``name``'s links changed."""
    out: list[Any] = []
    for r in RULES:
        links = dataclasses.replace(r.links, **changes) if r.name == name else r.links
        out.append(_Rule(r.name, r.bound, r.title, links))
    return out


def _index(**extra: tuple[PaperRef, ...]) -> ObligationIndex:
    shipped = obligation_index()
    assert shipped is not None
    return ObligationIndex({**shipped.covers, **extra}, shipped.owners)


def _problems(
    rules: Any = RULES, index: ObligationIndex | None = None, fidelity: Any = FIDELITY
) -> list[str]:
    known = [PaperRef(f"Eq. {n}") for n in range(1, 12)] + list(refs("DESIGN §5", "DESIGN §7"))
    return link_problems(rules, index or _index(), fidelity, DERIVATIONS, known, composition_derivations)


def test_paper_refs_follow_the_grammar_and_name_a_bad_key() -> None:
    assert [PaperRef(k).kind for k in ("Eq. 7", "Alg. 1 line 3", "R1", "R1 emergency cap", "§3.2")] == [
        "eq",
        "alg",
        "rule",
        "rule part",
        "paper",
    ]
    assert PaperRef("Eq. 11").number == 11 and PaperRef("R1 step 4").rule == "R1"
    assert PaperRef("DESIGN §11").number == 11 and PaperRef("Eq. 7").rule is None
    for bad in ("Eq. 12", "Eq 7", "R6", "Alg. 2", "eq. 7", "R1 ", ""):
        with pytest.raises(PaperRefError, match="paper reference key"):
            PaperRef(bad)


def test_covers_text_is_rendered_from_its_items() -> None:
    """Known answers: consecutive equations join, DESIGN sections share their prefix, the note
    goes in parentheses."""
    assert render_refs(refs("R1", "Eq. 7", "Eq. 8", "§3.2")) == "R1, Eqs. 7-8, §3.2"
    assert render_refs(refs("Eq. 5", "Eq. 7")) == "Eqs. 5, 7"
    assert (
        str(covers("DESIGN §5", "DESIGN §11", note="the sampled cap")) == "DESIGN §5, §11 (the sampled cap)"
    )
    assert str(covers("Eq. 10", "Eq. 11")) == "Eqs. 10-11"
    with pytest.raises(PaperRefError, match="covers items"):
        Covers(())


def test_an_obligation_with_prose_for_covers_is_refused() -> None:
    with pytest.raises(PaperRefError, match=r"obligation t\.prose: covers must be a Covers"):
        Obligation(name="t.prose", covers="Eq. 7", statement="-", assumptions="-", build=lambda b: None)  # type: ignore[arg-type]


def test_every_rule_declares_itself_first_and_the_derivations_its_composition_uses() -> None:
    for r in RULES:
        assert r.links.rule == PaperRef(r.name)
        assert set(r.links.derivations) <= set(DERIVATIONS), r.name
        assert composition_derivations(r.name) == frozenset(r.links.derivations), r.name
    assert composition_derivations("R5") == {"bicycle"}  # known answer: R5 is the bicycle cap alone


def test_the_shipped_links_hold() -> None:
    assert declared_link_problems(DocSources()) == []
    assert _problems() == []


def test_every_obligation_is_owned_by_at_most_one_rule_and_each_rule_owns_some() -> None:
    index = obligation_index()
    assert index is not None
    for r in RULES:
        owned = index.owners[r.links.rule]
        assert owned, r.name
        assert all(set(index.covers[n]) & set(r.links.paper) for n in owned), r.name
    names = [n for owned in index.owners.values() for n in owned]
    assert len(names) == len(set(names))
    assert "r1.d_safe_continuous" in index.owners[PaperRef("R1")]  # by its prefix `r1.`
    assert "step.lateral" in index.owners[PaperRef("R5")]


def test_a_rule_naming_a_missing_or_unused_derivation_is_reported() -> None:
    missing = _problems(_with_links("R2", derivations=("template", "no_such")))
    assert "rule R2 links: derivation 'no_such' does not exist" in missing
    unused = _problems(_with_links("R5", derivations=("bicycle", "rss")))
    assert unused == ["rule R5 links: derivation 'rss' is named but its composition does not use it"]
    forgotten = _problems(_with_links("R1", derivations=("rss", "template")))
    assert forgotten == ["rule R1 links: its composition uses derivation 'sampled', not named"]


def test_a_dangling_or_shared_obligation_prefix_is_reported() -> None:
    dangling = _problems(_with_links("R2", obligations=("range.speed", "no_such.")))
    assert dangling == ["rule R2 links: obligation prefix 'no_such.' matches no obligation"]
    shared = _problems(_with_links("R3", obligations=("range.", "step.red_")))
    assert "obligation range.coll: owned by both R1 and R3" in shared
    alien = _problems(_with_links("R5", obligations=("r5.", "step.lateral", "template.range")))
    assert alien == ["obligation template.range: owned by R5 but covers none of its items"]


def test_an_obligation_covering_an_item_no_rule_declares_is_reported() -> None:
    index = _index(**{"t.part": refs("R2 warp drive"), "t.section": refs("DESIGN §42")})
    problems = _problems(index=index)
    assert problems == [
        "obligation t.part: covers R2 warp drive, which rule R2 does not declare",
        "obligation t.section: covers DESIGN §42, which no rule, fidelity row or page declares",
    ]
    undeclared = _problems(
        _with_links("R1", paper=tuple(p for p in RULES[0].links.paper if p.key != "R1 bound"))
    )
    assert "obligation r1.g_monotone_gap: covers R1 bound, which rule R1 does not declare" in undeclared


def test_a_fidelity_row_whose_rule_link_is_missing_is_reported() -> None:
    row = FidelityRow("R1 steps", "teleport", "-", ("nsguard_ref.rules:RULES",), (), refs("R1 teleport"))
    assert _problems(fidelity=(*FIDELITY, row)) == [
        "fidelity row R1 steps / teleport: R1 teleport is not declared by rule R1"
    ]
    result = check(DOCS, DocSources(fidelity=(*FIDELITY, row)), parts=("fidelity",))
    assert not result.ok and "The declared links do not hold" in result.diff


def test_table_1_rows_are_generated_from_the_rules_links() -> None:
    rows = {r.item: r for r in FIDELITY if r.group == "Table 1"}
    assert list(rows) == [r.name for r in RULES] and set(RULE_TESTS) == set(rows)
    for r in RULES:
        row, cls = rows[r.name], type(r)
        assert row.code == (
            f"{cls.__module__}:{cls.__qualname__}",
            *(f"nsguard_ref.derivations.{d}:DERIVATION" for d in r.links.derivations),
        )
        assert row.keys == (r.links.rule,) and row.tests == RULE_TESTS[r.name]
    assert rows["R1"].paper.endswith("; Alg. 1 line 2, Alg. 1 line 3, Eqs. 5-8")


def test_the_obligations_columns_read_the_declared_items() -> None:
    """R1's row lists what covers R1 or a part of it and what R1 owns; Eq. 11's what covers Eq. 11."""
    index = obligation_index()
    assert index is not None
    r1 = set(index.about(refs("R1")))
    assert {"step.emergency", "r1.g_monotone_gap", "sampled.cap_stages_agree", "r1.d_safe_continuous"} <= r1
    assert not any(n.startswith("qp.") for n in r1)
    eq11 = set(index.about(refs("Eq. 11")))
    assert eq11 == {ob.name for ob in CATALOGUE if PaperRef("Eq. 11") in ob.covers.items}

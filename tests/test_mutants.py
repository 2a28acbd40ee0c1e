"""The oracle catches real bugs: every deliberately wrong guard of tests/mutants.py is flagged
``unsafe`` or ``bound_mismatch`` with the right rule named, through the API and through
``nsguard-ref check`` on a generated trace, while honest candidates (the reference itself and the
fast guard) agree everywhere."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from nsguard_ref.cli import main
from nsguard_ref.guard import Guard
from nsguard_ref.oracle import FastCandidate
from nsguard_ref.scene import Scene
from nsguard_ref.testing import CrosscheckReport, crosscheck, scripted_episodes
from nsguard_ref.trace import TraceWriter
from tests.mutants import MUTANTS, Mutant, command_only

SCRIPTED: list[Scene] = list(scripted_episodes(6, 40))
IDS = [m.name for m in MUTANTS]
FLAGGED = ("unsafe", "bound_mismatch")


def named(report: CrosscheckReport) -> set[str]:
    s = report.summary
    return set(s.unsafe_rules) | set(s.mismatch_rules)


def test_there_are_at_least_six_distinct_mutants() -> None:
    assert len(MUTANTS) >= 6 and len(set(IDS)) == len(IDS)
    required = {
        "vobs_sign_flipped",
        "r5_without_square",
        "throttle_block_missing",
        "min_clip_swapped",
        "float32",
        "coast_ignored",
    }
    assert required <= set(IDS)


@pytest.mark.parametrize("mutant", MUTANTS, ids=IDS)
def test_the_trigger_episode_exposes_the_defect_with_its_rule(mutant: Mutant) -> None:
    """Each trigger's docstring (tests/mutants.py) computes by hand why the defect must show."""
    for candidate in (mutant.build(), command_only(mutant.build())):
        report = crosscheck(candidate, mutant.trigger())
        flagged = [r for r in report.results if r.cls in FLAGGED]
        assert flagged, report.to_text()
        assert {rule for r in flagged for rule in r.named_rules} == mutant.rules, report.to_text()
        assert all(r.cls in ("agree", *FLAGGED) for r in report.results)


@pytest.mark.parametrize("mutant", MUTANTS, ids=IDS)
def test_check_flags_the_mutant_on_a_generated_trace(
    mutant: Mutant, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / f"{mutant.name}.jsonl"
    candidate = mutant.build()
    states: dict[str | None, Any] = {}
    with TraceWriter(path) as w:
        for sc in [*SCRIPTED, *mutant.trigger()]:
            (command, bounds), states[sc.episode] = candidate.step(sc, states.get(sc.episode))
            w.write(sc, command, bounds)
    code = main(["check", str(path), "--json", "--worst-dir", str(tmp_path / "worst")])
    out = json.loads(capsys.readouterr().out)
    classes = out["classes"]
    assert classes["unsafe"] + classes["bound_mismatch"] > 0
    assert code == (1 if classes["unsafe"] else 0) and classes["invalid"] == 0
    rules = {r for r, row in out["rules"].items() if row["unsafe"] or row["bound_mismatch"]}
    assert rules == mutant.expected_scripted | mutant.rules
    assert out["worst_files"], "each worst case is written as a replayable scene"


def test_honest_candidates_agree_everywhere(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    scenes = [*SCRIPTED, *(sc for m in MUTANTS for sc in m.trigger())]
    for candidate in (Guard("paper"), FastCandidate("paper")):
        report = crosscheck(candidate, scenes)
        assert report.summary.classes["agree"] == len(scenes), report.to_text()
    fast = FastCandidate("paper")
    path = tmp_path / "fast.jsonl"
    states: dict[str | None, Any] = {}
    with TraceWriter(path) as w:
        for sc in scenes:
            (command, bounds), states[sc.episode] = fast.step(sc, states.get(sc.episode))
            w.write(sc, command, bounds)
    assert main(["check", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["classes"]["agree"] == len(scenes)


def mutant_table() -> list[dict[str, str]]:
    """Mutant → worst class → rules named, with and without reported bounds, over the scripted
    episodes plus the mutant's trigger."""
    rows = []
    for m in MUTANTS:
        row = {"mutant": m.name, "defect": m.defect}
        for label, cand in (("bounds", m.build()), ("command only", command_only(m.build()))):
            rep = crosscheck(cand, [*SCRIPTED, *m.trigger()])
            worst = next(
                c
                for c in ("invalid", "unsafe", "bound_mismatch", "conservative", "agree")
                if rep.summary.classes[c]
            )
            counts = ", ".join(f"{c} {rep.summary.classes[c]}" for c in FLAGGED if rep.summary.classes[c])
            row[label] = f"{worst} ({counts}); rules {','.join(sorted(named(rep))) or '-'}"
        rows.append(row)
    return rows


def test_mutant_table(capsys: pytest.CaptureFixture[str]) -> None:
    rows = mutant_table()
    with capsys.disabled():
        print("\n| mutant | defect | with bounds | command only |\n| --- | --- | --- | --- |")
        for r in rows:
            print(f"| {r['mutant']} | {r['defect']} | {r['bounds']} | {r['command only']} |")
    for r, m in zip(rows, MUTANTS, strict=True):
        assert r["bounds"].split(" ")[0] in FLAGGED
        assert r["bounds"].endswith("rules " + ",".join(sorted(m.expected_scripted | m.rules)))

"""``docs/proofs.md``: every obligation per profile, the whole-step invariant's lemma tree, the
class limits, the second solver's table and each finding's counterexample."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from nsguard_ref.docs_gen.common import HEADER, repo_root

if TYPE_CHECKING:
    from nsguard_ref.docs_gen.sources import DocSources

__all__ = ["PROFILE_ORDER", "render_proofs"]

PROFILE_ORDER: tuple[str, ...] = ("paper", "sampled", "rss")
"""The order of the profiles' sections."""


def _proofs_root() -> Path:
    return repo_root() / "proofs"


def _second_solver_section(root: Path) -> list[str]:
    """The cvc5 table (:func:`nsguard_ref.obligations.second_solver.table`) from the recorded re-check."""
    from nsguard_ref.obligations import second_solver

    lines = ["## Two solvers", ""]
    record = root / "smt2" / second_solver.RECORD
    if not record.is_file():
        return [*lines, f"No cvc5 re-check is recorded (`proofs/smt2/{second_solver.RECORD}`).", ""]
    return [*lines, *second_solver.table(json.loads(record.read_text())), ""]


def render_proofs(src: DocSources) -> str:
    """``docs/proofs.md``: every obligation per profile, its assumptions, status and time, and
    each finding's counterexample as a table with its replayable scene.

    Statuses come from discharging the catalogue now; times are those of the last recorded run
    (``proofs/last-report.json``, written by ``nsguard-ref prove --report``), so the page is the
    same on every regeneration; counterexamples are the committed files in
    ``proofs/counterexamples/`` (each replayed by ``tests/test_obligations_replay.py``).
    """
    from nsguard_ref.obligations import CATALOGUE, run, select

    results = run(select(CATALOGUE))
    root = _proofs_root()
    report_file = root / "last-report.json"
    recorded: dict[tuple[str, str], float] = {}
    if report_file.is_file():
        doc = json.loads(report_file.read_text())
        recorded = {(r["name"], r["profile"]): float(r["seconds"]) for r in doc.get("results", [])}
    by_name = {ob.name: ob for ob in CATALOGUE}
    lines = [
        HEADER,
        "",
        "# Proof obligations",
        "",
        "Each obligation (DESIGN §7) is data in `nsguard_ref/obligations/catalogue/`, built from the",
        "sympy derivations through the z3 lowering, and discharged in its own solver with its own",
        "timeout: *assumptions ∧ ¬goal* unsat is **proved**, sat is a **counterexample**, unknown is",
        "**not proved**; the assumptions alone must be satisfiable (else **vacuous**). A **finding** is",
        "a property that genuinely fails for a profile, documented with its counterexample. Every",
        "numeric parameter ranges over its valid range in `spec/params.toml` unless the obligation",
        "fixes the profile's values (*fixed*). Run `nsguard-ref prove` to re-discharge; times below are",
        "from the last recorded run (`proofs/last-report.json`).",
        "",
    ]
    for profile in PROFILE_ORDER:
        rows = [r for r in results if r.profile == profile]
        if not rows:
            continue
        counts: dict[str, int] = {}
        for r in rows:
            counts[r.status] = counts.get(r.status, 0) + 1
        summary = ", ".join(f"{n} {st}" for st, n in sorted(counts.items()))
        lines += [f"## Profile `{profile}`", "", f"{len(rows)} obligations: {summary}.", ""]
        lines += [
            "| obligation | covers | assumptions | parameters | status | time (s) |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            ob = by_name[r.name]
            t = recorded.get((r.name, profile))
            lines.append(
                f"| `{r.name}` | {ob.covers} | {ob.assumptions} | {ob.mode(profile)} | **{r.status}** | "
                f"{'—' if t is None else f'{t:.2f}'} |"
            )
        lines.append("")
    from nsguard_ref.obligations.catalogue import CLASS_LIMITS, INVARIANT

    lines += ["## The whole-step invariant", "", INVARIANT, ""]
    lines += [
        "Proved compositionally under `sampled`: the lemma tree, each obligation with its parameter "
        "mode, its time in the last recorded run and what it states (a lemma used twice is expanded "
        "once):",
        "",
    ]
    status = {(r.name, r.profile): r.status for r in results}
    expanded: set[str] = set()

    def tree(name: str, depth: int) -> None:
        ob = by_name[name]
        t = recorded.get((name, "sampled"))
        took = "" if t is None else f", {t:.2f} s"
        state = status.get((name, "sampled"), "not run")
        head = f"{'  ' * depth}- `{name}` ({ob.mode('sampled')}{took}, {state})"
        if name in expanded:
            lines.append(f"{head}: see above")
            return
        expanded.add(name)
        lines.append(f"{head}: {ob.statement}")
        for lem in ob.lemmas:
            if "sampled" in by_name[lem].profiles:
                tree(lem, depth + 1)

    for ob in CATALOGUE:
        if ob.name.startswith("step.invariant") and "sampled" in ob.profiles:
            tree(ob.name, 0)
    for name in ("tight.cap",):
        tree(name, 0)
    lines += ["", "## Where the class stops", ""]
    for what, why, where in CLASS_LIMITS:
        ref = f" Counterexample: `{where}` below." if where else ""
        lines += [f"- **{what}.** {why}{ref}"]
    lines.append("")
    lines += _second_solver_section(root)
    findings = [r for r in results if r.status == "finding"]
    lines += ["## Findings and their counterexamples", ""]
    if not findings:
        lines += ["None.", ""]
    for r in findings:
        key = f"{r.name}@{r.profile}"
        lines += [f"### `{key}`", "", by_name[r.name].findings.get(r.profile, r.reason or ""), ""]
        pin = by_name[r.name].pins.get(r.profile)
        if isinstance(pin, str):
            lines += [f"Pinned by region: outside it `{pin}` is proved.", ""]
        elif pin is not None:
            lines += [f"Pinned: h′ never below {pin:g} m (a change that makes it worse fails `prove`).", ""]
        cex = root / "counterexamples" / f"{key}.json"
        if not cex.is_file():
            lines += [f"No counterexample file (`proofs/counterexamples/{key}.json`) is recorded.", ""]
            continue
        data = json.loads(cex.read_text())
        lines += ["| input | exact | witness |", "|---|---|---|"]
        for k, v in data.get("model", {}).items():
            lines.append(f"| `{k}` | `{v}` | `{data.get('witness', {}).get(k, '')}` |")
        exp = data.get("expected", {})
        lines += [
            "",
            f"Replay: `{data.get('replay', '')}` "
            f"(scene `proofs/counterexamples/{data.get('scene_file', '')}`)"
            f" — the guard executes u = {exp.get('command_u')!r}; from the worst case of the delay the "
            f"margin goes from h = {exp.get('h_m')!r} m to h′ = {exp.get('h_next_m')!r} m after one period.",
            "",
        ]
    return "\n".join(lines).rstrip() + "\n"

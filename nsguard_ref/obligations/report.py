"""Reports of a catalogue run: a text table, JSON, and JUnit XML for CI.

JUnit representation: one ``<testcase>`` per obligation × profile (``classname`` =
``proofs.<profile>``, ``name`` = the obligation). ``proved`` passes. A documented ``finding`` also
passes — it is the expected outcome, and ``nsguard-ref prove`` exits 0 on it — with a
``<system-out>`` that says *finding*, gives the explanation and the counterexample, so a CI page
shows it next to the proofs. Every other status is a ``<failure>`` whose ``type`` is the status
(``counterexample``, ``unknown``, ``vacuous``, ``undefined``, ``finding_not_reproduced``). No
testcase is ``<skipped>``.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nsguard_ref.obligations.model import Result


def _model_text(res: Result) -> str:
    if not res.model:
        return ""
    return ", ".join(f"{k} = {v}" for k, v in res.model.items())


def table(results: Sequence[Result], total_s: float) -> str:
    """The text table: obligation, profile, status, seconds; then counts and the total time."""
    width = max([len("obligation"), *[len(r.name) for r in results]])
    lines = [f"{'obligation':<{width}}  {'profile':<8}  {'status':<22}  {'seconds':>7}"]
    for r in results:
        lines.append(f"{r.name:<{width}}  {r.profile:<8}  {r.status:<22}  {r.seconds:>7.2f}")
    counts: dict[str, int] = {}
    for r in results:
        counts[r.status] = counts.get(r.status, 0) + 1
    summary = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    lines.append(f"{len(results)} obligations: {summary}; total {total_s:.2f} s")
    problems = [r for r in results if r.status != "proved"]
    for r in problems:
        lines.append(f"  {r.status}: {r.name}@{r.profile}: {r.reason or ''}")
        if r.model:
            lines.append(f"    model: {_model_text(r)}")
    return "\n".join(lines)


def to_json(results: Sequence[Result], total_s: float) -> list[dict[str, Any]]:
    """The ``--json`` list (one entry per obligation × profile)."""
    del total_s  # the list stays a plain list of results
    return [r.to_dict() for r in results]


def report_document(results: Sequence[Result], total_s: float) -> dict[str, Any]:
    """The ``proofs/last-report.json`` document: results plus the total time."""
    return {"total_seconds": round(total_s, 3), "results": [r.to_dict() for r in results]}


def junit(results: Sequence[Result], total_s: float) -> str:
    """JUnit XML (see the module docstring for how statuses map to testcases)."""
    root = ET.Element("testsuites", name="nsguard-ref prove", time=f"{total_s:.3f}")
    by_profile: dict[str, list[Result]] = {}
    for r in results:
        by_profile.setdefault(r.profile, []).append(r)
    n_fail = 0
    for profile, rs in by_profile.items():
        fails = [r for r in rs if not r.ok]
        n_fail += len(fails)
        suite = ET.SubElement(
            root,
            "testsuite",
            name=f"proofs.{profile}",
            tests=str(len(rs)),
            failures=str(len(fails)),
            errors="0",
            skipped="0",
            time=f"{sum(r.seconds for r in rs):.3f}",
        )
        for r in rs:
            case = ET.SubElement(
                suite, "testcase", classname=f"proofs.{profile}", name=r.name, time=f"{r.seconds:.3f}"
            )
            if r.status == "finding":
                out = ET.SubElement(case, "system-out")
                out.text = f"documented finding: {r.reason}\ncounterexample: {_model_text(r)}\n"
            elif not r.ok:
                fail = ET.SubElement(case, "failure", type=r.status, message=f"{r.status}: {r.reason or ''}")
                fail.text = _model_text(r)
    root.set("tests", str(len(results)))
    root.set("failures", str(n_fail))
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def write_json(path: Path, document: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(document, indent=2) + "\n")

"""The result of a conformance run: per profile (:class:`ProfileResult`), the shrunk failure
(:class:`Shrunk`) and the whole run (:class:`ConformReport`, its text and exit code).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nsguard_ref.conform.candidate import PROTOCOL, CandidateFailure
from nsguard_ref.conform.plan import scene_size
from nsguard_ref.constraints import TABLE
from nsguard_ref.oracle import RecordResult, Report
from nsguard_ref.scene import Scene
from nsguard_ref.vectors import ConformanceReport


@dataclass
class Shrunk:
    """A failure shrunk to a small replay: the scenes (the last one fails), its verdict, its file."""

    scenes: list[Scene]
    result: RecordResult
    original_steps: int
    original_size: int
    evaluations: int
    path: Path | None = None

    def to_json(self) -> str:
        payload: Any = (
            self.scenes[0].to_dict() if len(self.scenes) == 1 else [s.to_dict() for s in self.scenes]
        )
        return json.dumps(payload, indent=2, allow_nan=False)


@dataclass
class ProfileResult:
    """The stream under one profile: the check report of the candidate's trace, and the shrunk failure."""

    profile: str
    records: int
    protocol_failures: list[CandidateFailure]
    report: Report
    shrunk: Shrunk | None = None
    trace: Path | None = None

    @property
    def ok(self) -> bool:
        return self.report.summary.ok and not self.protocol_failures


@dataclass
class ConformReport:
    """Everything ``conform`` found: vectors, each profile's stream, the candidate's failures."""

    command: list[str]
    name: str
    vectors: ConformanceReport | None
    vector_error: str | None
    profiles: list[ProfileResult] = field(default_factory=list)
    restarts: int = 0
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        """No failed vector, no unsafe or invalid record, no candidate failure."""
        vec_ok = self.vector_error is None and (self.vectors is None or self.vectors.ok)
        return vec_ok and all(p.ok for p in self.profiles)

    @property
    def exit_code(self) -> int:
        return 0 if self.ok else 1

    def flagged_rules(self) -> set[str]:
        """Every rule some verdict names (unsafe, bound_mismatch, conservative) or a failed vector's bound."""
        out: set[str] = set()
        for p in self.profiles:
            for rule, counts in p.report.summary.rule_table().items():
                if any(counts.values()):
                    out.add(rule)
        if self.vectors is not None:
            for f in self.vectors.failures:
                out |= _vector_failure_rules(f)
        return out

    def to_text(self) -> str:
        lines = [f"conform: {' '.join(self.command)} ({self.name}), protocol {PROTOCOL}"]
        if self.vector_error:
            lines.append(f"vectors: aborted: {self.vector_error}")
        elif self.vectors is not None:
            lines.extend(self.vectors.to_text().splitlines()[:12])
        for p in self.profiles:
            s = p.report.summary
            classes = ", ".join(
                f"{c} {s.classes[c]}"
                for c in ("agree", "conservative", "bound_mismatch", "unsafe", "invalid")
            )
            rules = {r: c for r, c in s.rule_table().items() if any(c.values())}
            lines.append(
                f"stream {p.profile}: {s.records} records in {s.episodes} episodes: {classes}; "
                f"exact boundary decisions {s.exact_count}"
            )
            for rule, counts in rules.items():
                parts = ", ".join(f"{k} {v}" for k, v in counts.items() if v)
                lines.append(f"  {rule}: {parts}")
            for f in p.protocol_failures[:5]:
                lines.append(f"  candidate {f.kind}: {f.detail}")
            if len(p.protocol_failures) > 5:
                lines.append(f"  ... {len(p.protocol_failures) - 5} more candidate failures")
            if p.shrunk is not None:
                sh = p.shrunk
                r = sh.result
                lines.append(
                    f"  shrunk {r.cls} ({', '.join(r.named_rules) or 'no rule'}): "
                    f"{sh.original_steps} step(s), "
                    f"{sh.original_size} objects -> {len(sh.scenes)} step(s), "
                    f"{sum(scene_size(s) for s in sh.scenes)} objects in {sh.evaluations} runs; candidate "
                    f"{r.candidate}, reference {r.expected}"
                    + (f"; replay: nsguard-ref guard {sh.path}" if sh.path else "")
                )
                lines.extend(
                    "    " + ln
                    for ln in json.dumps([s.to_dict() for s in sh.scenes][-1], allow_nan=False).splitlines()
                )
        verdict = "PASS" if self.ok else "FAIL"
        lines.append(f"{verdict}: exit {self.exit_code} ({self.seconds:.1f} s, {self.restarts} restarts)")
        return "\n".join(lines)


def _vector_failure_rules(f: Any) -> set[str]:
    """The rules a failed vector points at: a wrong bound's rule; for a wrong command, the rule of
    the command axis that differs when only one rule constrains that axis (s: R5)."""
    rule_of = {r.bound: r.rule for r in TABLE.rows}
    if f.what.startswith("bound "):
        return {rule_of.get(f.what.split()[1], f.what)}
    if f.what == "command" and isinstance(f.expected, Mapping) and isinstance(f.got, Mapping):
        out: set[str] = set()
        for axis, name in enumerate(("u", "s")):
            if f.expected.get(name) != f.got.get(name):
                rules = {
                    row.rule for row, d in zip(TABLE.rows, TABLE.D, strict=True) if float(d[axis]) != 0.0
                }
                if len(rules) == 1:
                    out |= rules
        return out
    return set()

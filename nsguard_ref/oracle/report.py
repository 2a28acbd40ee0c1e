"""Aggregation and the report: mergeable counts and worst cases (:class:`Summary`), and a finished
check as text, Markdown or a dict (:class:`Report`).
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Final

from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import NsguardError
from nsguard_ref.oracle.classify import CLASSES, COMMAND_CLASSES, EXACT_BAND_MIN, RecordResult
from nsguard_ref.trace import (
    TraceStreamError,
)

STREAM_ERROR_EXIT: Final = 3
"""``check``'s exit code when the trace file's stream is damaged (a broken compressed file)."""

LIST_CAP: Final = 1000
"""At most this many invalid records and exactly decided lines are listed (all are counted)."""


# --------------------------------------------------------------------------------------------
# Aggregation.


def _add_line(ranges: list[list[int]], line: int) -> None:
    """Add ``line`` to run-length ``[first, last]`` ranges (memory grows with runs, not lines)."""
    if ranges and ranges[-1][1] + 1 == line:
        ranges[-1][1] = line
    elif ranges and ranges[-1][0] <= line <= ranges[-1][1]:
        return
    else:
        ranges.append([line, line])


def _merge_ranges(ranges: list[list[int]]) -> list[list[int]]:
    """Sorted, coalesced ``[first, last]`` ranges."""
    out: list[list[int]] = []
    for a, b in sorted(ranges):
        if out and a <= out[-1][1] + 1:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


@dataclass(frozen=True, slots=True)
class AgreeBlock:
    """``records`` verdicts ``agree`` counted at once (the fast engine's robust agreements):
    ``outside_c`` of them lie outside C by at most tol, ``gaps`` follow a gap in their episode's
    steps. :meth:`Summary.add` counts it exactly as that many agreeing :class:`RecordResult`."""

    records: int
    outside_c: int = 0
    gaps: int = 0


def _rank_key(r: RecordResult) -> tuple[float, int]:
    return (r.severity(), -r.line)


@dataclass
class Summary:
    """Counts and worst cases over many records; mergeable, so work can be split by episode.

    Memory is bounded: per-class worst cases are kept to ``top``; invalid records and exactly
    decided lines are listed up to :data:`LIST_CAP` (all are counted).
    """

    top: int = 5
    records: int = 0
    classes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(CLASSES, 0))
    command_classes: dict[str, int] = field(default_factory=lambda: dict.fromkeys(COMMAND_CLASSES, 0))
    unsafe_rules: dict[str, int] = field(default_factory=dict)
    mismatch_rules: dict[str, int] = field(default_factory=dict)
    conservative_rules: dict[str, int] = field(default_factory=dict)
    exact_count: int = 0
    exact_lines: list[int] = field(default_factory=list)
    invalid: list[RecordResult] = field(default_factory=list)
    invalid_ranges: list[list[int]] = field(default_factory=list)
    agree_outside_c: int = 0
    gaps: int = 0
    reference_failures: int = 0
    episodes: int = 0
    worst: dict[str, list[tuple[tuple[float, int], RecordResult]]] = field(
        default_factory=lambda: {"unsafe": [], "bound_mismatch": [], "conservative": []}
    )

    def add(self, r: RecordResult | AgreeBlock) -> None:
        """Count one verdict (or a block of agreeing ones)."""
        if isinstance(r, AgreeBlock):
            self.records += r.records
            self.classes["agree"] += r.records
            self.command_classes["agree"] += r.records
            self.agree_outside_c += r.outside_c
            self.gaps += r.gaps
            return
        self.records += 1
        self.classes[r.cls] += 1
        if r.cls == "invalid":
            if len(self.invalid) < LIST_CAP:
                self.invalid.append(r)
            _add_line(self.invalid_ranges, r.line)
            return
        if r.command_class is None:
            raise NsguardError(f"line {r.line}: a {r.cls} record result without a command class")
        self.command_classes[r.command_class] += 1
        if r.command_class == "unsafe":
            for rule in r.rules:
                self.unsafe_rules[rule] = self.unsafe_rules.get(rule, 0) + 1
        elif r.command_class == "conservative":
            for rule in r.rules:
                self.conservative_rules[rule] = self.conservative_rules.get(rule, 0) + 1
        elif r.violation > 0.0:
            self.agree_outside_c += 1
        for rule in r.mismatched_rules:
            self.mismatch_rules[rule] = self.mismatch_rules.get(rule, 0) + 1
        if r.exact:
            self.exact_count += 1
            if len(self.exact_lines) < LIST_CAP:
                self.exact_lines.append(r.line)
        if r.gap_steps:
            self.gaps += 1
        if r.reference_status != "ok":
            self.reference_failures += 1
        heap = self.worst.get(r.cls)
        if heap is not None:
            item = (_rank_key(r), r)
            if len(heap) < self.top:
                heapq.heappush(heap, item)
            elif item[0] > heap[0][0]:
                heapq.heapreplace(heap, item)

    def merge(self, other: Summary) -> None:
        """Add ``other``'s counts and worst cases (the result does not depend on the split)."""
        self.records += other.records
        for name in ("classes", "command_classes", "unsafe_rules", "mismatch_rules", "conservative_rules"):
            mine, theirs = getattr(self, name), getattr(other, name)
            for k, v in theirs.items():
                mine[k] = mine.get(k, 0) + v
        self.exact_count += other.exact_count
        self.exact_lines = sorted(self.exact_lines + other.exact_lines)[:LIST_CAP]
        self.invalid = sorted(self.invalid + other.invalid, key=lambda r: r.line)[:LIST_CAP]
        self.invalid_ranges = _merge_ranges(self.invalid_ranges + other.invalid_ranges)
        self.agree_outside_c += other.agree_outside_c
        self.gaps += other.gaps
        self.reference_failures += other.reference_failures
        self.episodes += other.episodes
        for cls, heap in other.worst.items():
            merged = sorted(self.worst[cls] + heap, key=lambda it: it[0], reverse=True)[: self.top]
            heapq.heapify(merged)
            self.worst[cls] = merged

    def finish(self) -> None:
        """Put the listed lines in file order (after adding records out of order)."""
        self.exact_lines.sort()
        self.invalid.sort(key=lambda r: r.line)
        self.invalid_ranges = _merge_ranges(self.invalid_ranges)

    def worst_cases(self, cls: str) -> list[RecordResult]:
        """The worst records of ``cls`` (unsafe, bound_mismatch, conservative), worst first."""
        return [r for _, r in sorted(self.worst[cls], key=lambda it: it[0], reverse=True)]

    @property
    def ok(self) -> bool:
        """No unsafe and no invalid record."""
        return self.classes["unsafe"] == 0 and self.classes["invalid"] == 0

    def rule_table(self) -> dict[str, dict[str, int]]:
        """Per rule: unsafe (violated rows), bound_mismatch, conservative (over-enforced rows)."""
        rules = [r.rule for r in TABLE.rows]
        names = list(
            dict.fromkeys([*rules, *self.unsafe_rules, *self.mismatch_rules, *self.conservative_rules])
        )
        return {
            rule: {
                "unsafe": self.unsafe_rules.get(rule, 0),
                "bound_mismatch": self.mismatch_rules.get(rule, 0),
                "conservative": self.conservative_rules.get(rule, 0),
            }
            for rule in names
        }

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: the counts by class and rule, and the worst cases."""
        return {
            "records": self.records,
            "episodes": self.episodes,
            "classes": dict(self.classes),
            "command_classes": dict(self.command_classes),
            "rules": self.rule_table(),
            "exact": {"count": self.exact_count, "lines": list(self.exact_lines)},
            "agree_outside_c": self.agree_outside_c,
            "step_gaps": self.gaps,
            "reference_failures": self.reference_failures,
            "invalid": [r.to_dict() for r in self.invalid],
            "invalid_lines": [list(r) for r in self.invalid_ranges],
            "worst": {cls: [r.to_dict() for r in self.worst_cases(cls)] for cls in self.worst},
        }


# --------------------------------------------------------------------------------------------
# The report.


@dataclass
class Report:
    """A finished check: the summary plus what was checked and how.

    Attributes
    ----------
    summary
        Counts and worst cases.
    source
        The trace file (or ``"<crosscheck>"``).
    profile, tol, engine, jobs
        How it was checked.
    seconds
        Wall time of the check.
    worst_files
        Replayable scene file written for each worst case, by line.
    """

    summary: Summary
    source: str
    profile: str
    tol: float
    engine: str = "reference"
    jobs: int = 1
    seconds: float = 0.0
    worst_files: dict[int, str] = field(default_factory=dict)
    engine_stats: dict[str, int] = field(default_factory=dict)
    certificate: str | None = None
    stream_error: TraceStreamError | None = None
    files: tuple[str, ...] = ()
    """The archive's files, in order, when several were checked as one trace
    (:mod:`nsguard_ref.archive`); lines are numbered through them (:func:`iter_files`)."""

    @property
    def ok(self) -> bool:
        """No unsafe or invalid record, and the trace's stream did not break."""
        return self.summary.ok and self.stream_error is None

    @property
    def exit_code(self) -> int:
        """3 when the trace's stream broke (every verdict before the break is kept), else 1 on
        any unsafe or invalid record, else 0."""
        if self.stream_error is not None:
            return STREAM_ERROR_EXIT
        return 0 if self.ok else 1

    @property
    def records_per_s(self) -> float:
        """Records checked per second of wall time (infinite for a zero-time check)."""
        return self.summary.records / self.seconds if self.seconds > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form of the report (``nsguard-ref check --json``)."""
        d = {
            "source": self.source,
            "profile": self.profile,
            "tol": self.tol,
            "engine": self.engine,
            "jobs": self.jobs,
            "seconds": self.seconds,
            "records_per_s": self.records_per_s if math.isfinite(self.records_per_s) else None,
            "ok": self.ok,
            "exit_code": self.exit_code,
            **self.summary.to_dict(),
            "worst_files": {str(k): v for k, v in sorted(self.worst_files.items())},
        }
        if self.stream_error is not None:
            e = self.stream_error
            d["stream_error"] = {
                "path": e.path,
                "offset": e.offset,
                "lines_read": e.lines,
                "records_checked": self.summary.records,
                "message": str(e),
            }
        if self.engine_stats:
            d["engine_stats"] = dict(self.engine_stats)
        if self.certificate is not None:
            d["engine_certificate"] = self.certificate
        return d

    # -- text ----------------------------------------------------------------------------------
    def _case_line(self, r: RecordResult) -> str:
        cand, ref = _commands(r)
        what = departure(r, "{rule} {bound} {candidate!r} vs {reference!r}")
        rules = ",".join(r.named_rules) or "-"
        exact = " (exact)" if r.exact else ""
        replay = f"  replay: {self.worst_files[r.line]}" if r.line in self.worst_files else ""
        return (
            f"  line {r.line} ({r.episode}, step {r.step}): "
            f"candidate ({cand[0]!r}, {cand[1]!r}) "
            f"reference ({ref[0]!r}, {ref[1]!r}); {what}; rules {rules}{exact}{replay}"
        )

    def to_text(self) -> str:
        """The report as plain text for a terminal, ending with the result line."""
        s = self.summary
        out = [
            f"check {self.source}: {s.records} records, {s.episodes} episodes "
            f"(profile {self.profile}, tol {self.tol:g}, engine {self.engine}, jobs {self.jobs}, "
            f"{self.seconds:.2f} s, {self.records_per_s:,.0f} records/s)",
        ]
        if self.engine_stats and self.engine != "reference":
            out.append("engine records: " + ", ".join(f"{k} {v}" for k, v in self.engine_stats.items()))
        out += ["", "class           records"]
        for cls in reversed(CLASSES):
            out.append(f"  {cls:<14}{s.classes[cls]:>8}")
        cc = ", ".join(f"{k} {v}" for k, v in s.command_classes.items())
        out.append(f"command alone: {cc}")
        out.append("")
        out.append("rule   unsafe  bound_mismatch  conservative")
        for rule, row in s.rule_table().items():
            out.append(f"  {rule:<5}{row['unsafe']:>6}{row['bound_mismatch']:>16}{row['conservative']:>14}")
        out.append("")
        out.append(
            f"decided exactly (candidate within {max(self.tol, EXACT_BAND_MIN):g} of the boundary of C): "
            f"{s.exact_count}" + (f" (lines {_lines(s.exact_lines)})" if s.exact_lines else "")
        )
        if s.agree_outside_c:
            out.append(f"agree but outside C by at most tol: {s.agree_outside_c}")
        if s.gaps:
            out.append(f"records after a gap in the step sequence: {s.gaps}")
        if s.reference_failures:
            out.append(
                f"records where the reference projection failed (x* = full brake): {s.reference_failures}"
            )
        for cls in ("unsafe", "bound_mismatch", "conservative"):
            cases = s.worst_cases(cls)
            if cases:
                out.append("")
                out.append(f"worst {cls}:")
                out.extend(self._case_line(r) for r in cases)
        if s.invalid:
            out.append("")
            out.append(f"invalid ({s.classes['invalid']}):")
            out.extend(f"  line {r.line}: {r.field}: {r.reason}" for r in s.invalid[:20])
            if s.classes["invalid"] > 20:
                out.append(f"  ... and {s.classes['invalid'] - 20} more (see --json or --report)")
        if self.stream_error is not None:
            out.append("")
            out.append(f"DAMAGED TRACE: {self.stream_error}; {s.records} records checked before it")
        out.append("")
        verdict = (
            "FAILED (damaged trace)"
            if self.stream_error is not None
            else "FAILED (unsafe or invalid records)"
        )
        out.append("result: " + ("ok" if self.ok else verdict))
        return "\n".join(out)

    def to_markdown(self) -> str:
        """The report as a Markdown document."""
        s = self.summary
        md = [
            f"# Trace check: `{self.source}`",
            "",
            f"- records: {s.records}; episodes: {s.episodes}",
            f"- profile: `{self.profile}`; tolerance: {self.tol:g}; engine: {self.engine}; jobs: {self.jobs}",
            f"- time: {self.seconds:.2f} s ({self.records_per_s:,.0f} records/s)",
            f"- result: **{'ok' if self.ok else 'FAILED'}** (exit code {self.exit_code})",
            *(
                [f"- **damaged trace**: {_md_escape(str(self.stream_error))}; earlier verdicts kept"]
                if self.stream_error is not None
                else []
            ),
            *(
                ["- engine records: " + ", ".join(f"{k} {v}" for k, v in self.engine_stats.items())]
                if self.engine_stats and self.engine != "reference"
                else []
            ),
            "",
            "Classes (precedence invalid > unsafe > bound_mismatch > conservative > agree):",
            "",
            "| class | records |",
            "| --- | ---: |",
        ]
        md += [f"| {cls} | {s.classes[cls]} |" for cls in reversed(CLASSES)]
        md += [
            "",
            "The command alone: " + ", ".join(f"{k} {v}" for k, v in s.command_classes.items()) + ".",
            "",
            "| rule | unsafe (row violated) | bound_mismatch | conservative (row over-enforced) |",
            "| --- | ---: | ---: | ---: |",
        ]
        md += [
            f"| {rule} | {row['unsafe']} | {row['bound_mismatch']} | {row['conservative']} |"
            for rule, row in s.rule_table().items()
        ]
        md += [
            "",
            f"Decided in exact rational arithmetic (candidate within {max(self.tol, EXACT_BAND_MIN):g} "
            f"of the boundary of C): {s.exact_count}"
            + (f" — lines {_lines(s.exact_lines)}." if s.exact_lines else "."),
        ]
        if s.agree_outside_c:
            md.append(f"Agree records outside C by at most the tolerance: {s.agree_outside_c}.")
        if s.gaps:
            md.append(f"Records after a gap in their episode's steps: {s.gaps}.")
        for cls in ("unsafe", "bound_mismatch", "conservative"):
            cases = s.worst_cases(cls)
            if not cases:
                continue
            md += [
                "",
                f"## Worst {cls}",
                "",
                "| line | episode | step | candidate (u, s) | reference x* | departure | rules | exact "
                "| replay |",
                "| ---: | --- | ---: | --- | --- | --- | --- | --- | --- |",
            ]
            for r in cases:
                cand, ref = _commands(r)
                dep = departure(r, "{bound}: {candidate!r} vs {reference!r}")
                replay = f"`{self.worst_files[r.line]}`" if r.line in self.worst_files else ""
                md.append(
                    f"| {r.line} | {r.episode} | {r.step} | ({cand[0]!r}, {cand[1]!r}) | "
                    f"({ref[0]!r}, {ref[1]!r}) | {dep} | {', '.join(r.named_rules) or '-'} | "
                    f"{'yes' if r.exact else ''} | {replay} |"
                )
        if s.invalid:
            md += [
                "",
                f"## Invalid records ({s.classes['invalid']})",
                "",
                "| line | field | reason |",
                "| ---: | --- | --- |",
            ]
            md += [f"| {r.line} | `{r.field}` | {_md_escape(r.reason or '')} |" for r in s.invalid]
            if s.classes["invalid"] > len(s.invalid):
                md.append(f"\n… and {s.classes['invalid'] - len(s.invalid)} more.")
        if self.worst_files:
            md += [
                "",
                "Replay a worst case with the reference: `nsguard-ref guard FILE` (a file holding a "
                "list replays the episode stretch in order; the last scene is the case).",
            ]
        return "\n".join(md) + "\n"


def departure(r: RecordResult, mismatch: str = "{rule} {bound}: {candidate!r} vs {reference!r}") -> str:
    """How a worst case departs from the reference, in words: how far outside C (``unsafe``), its
    bound mismatches (each written by the format ``mismatch`` from a
    :class:`~nsguard_ref.oracle.classify.Mismatch`'s fields, joined by ``;``), or how far from x*
    (``conservative``).

    Raises
    ------
    KeyError
        For a record of another class (no departure to describe).
    """
    if r.cls == "unsafe":
        return f"outside C by {r.violation:.3g}"
    if r.cls == "bound_mismatch":
        return "; ".join(
            mismatch.format(rule=m.rule, bound=m.bound, candidate=m.candidate, reference=m.reference)
            for m in r.mismatches
        )
    if r.cls == "conservative":
        return f"{r.distance:.3g} from x*"
    raise KeyError(r.cls)


def _commands(r: RecordResult) -> tuple[tuple[float, float], tuple[float, float]]:
    """The candidate's command and the reference x* of a classified record (never ``invalid``)."""
    if r.candidate is None or r.expected is None:
        raise NsguardError(f"line {r.line}: a {r.cls} record result without its commands")
    return r.candidate, r.expected


def _lines(lines: Sequence[int], limit: int = 30) -> str:
    head = ", ".join(str(n) for n in lines[:limit])
    return head + (", …" if len(lines) > limit else "")


def _md_escape(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")

"""``nsguard-ref verify``: the main job on embedded defaults, one summary table.

Stages, each with its own verdict:

1. **selfcheck** — every lowering against the sympy source, the derivations' identities, exact
   projections (:mod:`nsguard_ref.selfcheck`).
2. **prove** — the proof catalogue under ``paper`` and ``sampled``: every obligation proved or a
   documented finding (:mod:`nsguard_ref.obligations`).
3. **vectors** — the shipped conformance vectors match a regeneration from the reference, and
   the fast guard (:mod:`nsguard_ref.fast`) passes every one of them.
4. **trace** — the bundled example traces: the honest one all ``agree``; the one with departures
   is flagged ``unsafe`` (so the oracle is shown to catch them, not only to pass).
5. **docs** — the generated docs match the source (only in a checkout: an installed package has no
   ``docs/``; the stage then says it did not run, which is not a pass).
"""

from __future__ import annotations

import importlib.resources
import pathlib
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TextIO

from nsguard_ref._resources import spec_path


@dataclass(frozen=True)
class Stage:
    """One stage of ``verify``: its verdict (``ok``, ``failed`` or ``not run``) and a summary."""

    name: str
    verdict: str
    summary: str
    seconds: float

    @property
    def ok(self) -> bool:
        return self.verdict == "ok"


def _example_trace(name: str) -> pathlib.Path:
    installed = importlib.resources.files("nsguard_ref") / "_data" / "examples" / "traces" / name
    if isinstance(installed, pathlib.Path) and installed.is_file():
        return installed
    return pathlib.Path(__file__).resolve().parents[1] / "examples" / "traces" / name


def _checkout_root() -> pathlib.Path | None:
    """The source checkout this package runs from, or the current folder if it is one."""
    for root in (pathlib.Path(__file__).resolve().parents[1], pathlib.Path.cwd()):
        pyproject = root / "pyproject.toml"
        if (
            (root / "docs").is_dir()
            and pyproject.is_file()
            and 'name = "nsguard-ref"' in pyproject.read_text()
        ):
            return root
    return None


def stage_selfcheck() -> tuple[bool, str]:
    from nsguard_ref.selfcheck import run_selfcheck

    results = run_selfcheck()
    failed = [r.name for r in results if not r.ok]
    worst = max(r.worst for r in results)
    text = f"{len(results) - len(failed)} passed, {len(failed)} failed; worst rel. err {worst:.1e}"
    return not failed, text + ("" if not failed else f" ({'; '.join(failed)})")


def stage_prove(profiles: Sequence[str] = ("paper", "sampled")) -> tuple[bool, str]:
    from nsguard_ref.obligations import CATALOGUE, run, select

    results = run(select(CATALOGUE, profiles=profiles))
    counts: dict[str, int] = {}
    for r in results:
        counts[r.status] = counts.get(r.status, 0) + 1
    bad = [f"{r.name}@{r.profile}: {r.status}" for r in results if not r.ok]
    text = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    return not bad, f"{len(results)} obligations ({text})" + ("" if not bad else f"; {'; '.join(bad[:5])}")


def stage_vectors() -> tuple[bool, str]:
    from nsguard_ref.oracle import FastCandidate
    from nsguard_ref.vectors import check_drift, run_vectors

    folder = spec_path("vectors/README.md").parent
    drift = check_drift(folder)
    report = run_vectors(FastCandidate, folder)
    state = "no drift" if not drift else "DRIFT from the reference"
    text = f"{state}; fast guard: {report.passed}/{report.run} passed"
    return not drift and report.ok, text


def stage_trace() -> tuple[bool, str]:
    from nsguard_ref.oracle import check_trace

    honest = check_trace(_example_trace("reference.jsonl"))
    departures = check_trace(_example_trace("departures.jsonl"))
    h, d = honest.summary.classes, departures.summary.classes
    ok = honest.exit_code == 0 and h["agree"] == sum(h.values()) and d["unsafe"] > 0
    text = (
        f"reference.jsonl: {h['agree']}/{sum(h.values())} agree; "
        f"departures.jsonl: {d['unsafe']} unsafe, {d['conservative']} conservative, "
        f"{d['bound_mismatch']} bound_mismatch, {d['invalid']} invalid (flagged as expected)"
    )
    return ok, text


def stage_docs() -> tuple[bool | None, str]:
    root = _checkout_root()
    if root is None:
        return None, "not run: no source checkout here (docs/ is not part of the installed package)"
    from nsguard_ref.docs_gen import check

    result = check(root / "docs")
    if result.ok:
        return True, f"{root / 'docs'} matches the source"
    return (
        False,
        f"{len(result.problems)} problem(s); run `nsguard-ref docs` ({'; '.join(result.problems[:3])})",
    )


STAGES: tuple[tuple[str, Callable[[], tuple[bool | None, str]]], ...] = (
    ("selfcheck", stage_selfcheck),
    ("prove paper+sampled", stage_prove),
    ("vectors", stage_vectors),
    ("trace", stage_trace),
    ("docs", stage_docs),
)


def run_verify(progress: TextIO | None = sys.stderr) -> list[Stage]:
    """Run every stage in order; a stage that raises is ``failed`` with the error, never skipped."""
    out: list[Stage] = []
    for name, fn in STAGES:
        if progress is not None:
            print(f"verify: {name} ...", file=progress, flush=True)
        t0 = time.perf_counter()
        try:
            ok, text = fn()
            verdict = "not run" if ok is None else "ok" if ok else "failed"
        except Exception as exc:  # a stage's crash is its verdict, reported with the error
            verdict, text = "failed", f"{type(exc).__name__}: {exc}"
        out.append(Stage(name, verdict, text, time.perf_counter() - t0))
    return out

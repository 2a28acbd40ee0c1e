"""The mutation score of the proofs: does ``nsguard-ref prove`` fail when the guard is broken?

The suite is data, :data:`CATALOGUE_FILE` (``mutations.toml`` next to this module, so it ships
with the package): each mutation names one file of the guard's source (``nsguard_ref/…`` or
``spec/…``, relative to the repository root), a text that occurs in it exactly once, and its
replacement (parsed, and applied to a copy of the source, by
:mod:`~nsguard_ref.obligations.mutation_table`, whose names this module re-exports). For each
mutation, :func:`run_suite`

1. copies the package source as it is *now* (``nsguard_ref/`` and the ``spec/`` it reads; from a
   checkout the two folders, from an installed wheel the package with its ``_data/spec``) into a
   temporary directory, without byte-code caches;
2. applies the one replacement there (the original tree is never written);
3. runs ``python -c <bootstrap> ROOT prove --json --fail-fast`` in a child process with
   ``PYTHONPATH`` and the working directory set to the copy. The bootstrap first checks that
   ``nsguard_ref`` resolves to the copy and that the spec files it reads (``params.toml``,
   ``rules.toml``) are the copy's, and stops the whole suite with :class:`MutationError` if not:
   a run on the original tree would say nothing about the mutation.

A mutation is *caught* when prove exits non-zero. It is caught *by an obligation* when the JSON
lists a result whose status is not ok (``counterexample``, ``undefined``, ``unknown``,
``vacuous``, ``finding_not_reproduced``); it is caught *by a crash* when prove fails without
one (an import error, a traceback, an error exit). A crash says nothing about the proofs: the score
counts only mutations caught by an obligation, and crashes are listed separately.

Before any mutant the unmutated copy is proved the same way (the *baseline*); if it is not green
the suite stops with :class:`MutationError`. Mutants run ``jobs`` at a time.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import FIRST_EXCEPTION, Future, ThreadPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from nsguard_ref.obligations.mutation_table import (
    CATALOGUE_FILE,
    Layout,
    Mutation,
    MutationError,
    apply,
    check,
    copy_sources,
    current_layout,
    load,
    select,
)

__all__ = [
    "CATALOGUE_FILE",
    "MIN_SCORE",
    "Failure",
    "Kind",
    "Layout",
    "Mutation",
    "MutationError",
    "Outcome",
    "ProveRun",
    "Score",
    "apply",
    "baseline",
    "check",
    "copy_sources",
    "current_layout",
    "load",
    "progress_line",
    "prove_in",
    "run_one",
    "run_suite",
    "score",
    "select",
    "table",
    "to_json",
]

MIN_SCORE = 0.9
"""Share of the mutations prove must catch by an obligation."""

DEFAULT_TIMEOUT_S = 1800.0
"""Wall-time budget of one child prove run (a mutant that exceeds it counts as a crash)."""

ISOLATION_EXIT = 97
"""Exit code of the child's bootstrap when the copy is not what it would run."""

_ISOLATION_MARK = "nsguard-mutations-isolation:"
_OK_STATUSES = frozenset({"proved", "finding"})

Kind = Literal["caught", "crash", "uncaught", "find_mismatch"]
"""How one mutant ended.

- ``caught``: prove failed with a non-ok obligation result.
- ``crash``: prove exited non-zero without one (import error, traceback, error exit, timeout).
- ``uncaught``: prove exited 0 on the mutant.
- ``find_mismatch``: the ``find`` text no longer occurs exactly once in the copied file (the tree
  changed during the run); the mutant was not run.
"""


# ------------------------------------------------------------------------------ one prove run

_BOOTSTRAP = f"""
import importlib.util, pathlib, sys
root = pathlib.Path(sys.argv[1]).resolve()
def _refuse(what):
    print({_ISOLATION_MARK!r}, what, file=sys.stderr, flush=True)
    sys.exit({ISOLATION_EXIT})
def _inside(path):
    return root in pathlib.Path(path).resolve().parents
found = importlib.util.find_spec("nsguard_ref")
if found is None or found.origin is None or not _inside(found.origin):
    _refuse(f"nsguard_ref resolves to {{found.origin if found else None}}, not into the copy {{root}}")
import nsguard_ref
if not _inside(nsguard_ref.__file__):
    _refuse(f"nsguard_ref was imported from {{nsguard_ref.__file__}}, not from the copy {{root}}")
from nsguard_ref._resources import spec_path
for name in ("params.toml", "rules.toml"):
    if not _inside(spec_path(name)):
        _refuse(f"the spec file {{name}} is read from {{spec_path(name)}}, not from the copy {{root}}")
from nsguard_ref.cli import main
sys.exit(main(["prove", "--json", *sys.argv[2:]]))
"""


@dataclass(frozen=True)
class Failure:
    """One obligation result that is not ok."""

    obligation: str
    profile: str
    status: str
    reason: str = ""

    @property
    def label(self) -> str:
        return f"{self.obligation}@{self.profile}"


@dataclass(frozen=True)
class ProveRun:
    """What one child ``prove`` run returned.

    Attributes
    ----------
    returncode
        The child's exit code (``None`` when it timed out).
    failures
        Obligation results in the JSON whose status is not ok, in run order.
    results
        Number of results in the JSON (``None`` when stdout held no JSON list).
    detail
        The last lines of stderr, or the timeout.
    seconds
        Wall time of the child.
    """

    returncode: int | None
    failures: tuple[Failure, ...]
    results: int | None
    detail: str
    seconds: float

    @property
    def green(self) -> bool:
        return self.returncode == 0 and not self.failures and self.results is not None


def _parse_results(stdout: str) -> tuple[int | None, tuple[Failure, ...]]:
    try:
        doc = json.loads(stdout)
    except json.JSONDecodeError:
        return None, ()
    if not isinstance(doc, list) or not all(isinstance(r, dict) for r in doc):
        return None, ()
    failures = tuple(
        Failure(str(r.get("name")), str(r.get("profile")), str(r.get("status")), str(r.get("reason") or ""))
        for r in doc
        if r.get("status") not in _OK_STATUSES
    )
    return len(doc), failures


def _tail(text: str, lines: int = 3) -> str:
    kept = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    return " | ".join(kept[-lines:])


def prove_in(root: Path, prove_args: Sequence[str] = (), timeout_s: float = DEFAULT_TIMEOUT_S) -> ProveRun:
    """Run ``nsguard-ref prove --json [prove_args]`` on the package copy in ``root``.

    Raises
    ------
    MutationError
        If the child would not run the copy (``nsguard_ref`` or its spec resolve elsewhere).
    """
    env = dict(os.environ)
    env["PYTHONPATH"] = str(root)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    cmd = [sys.executable, "-c", _BOOTSTRAP, str(root), *prove_args]
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return ProveRun(None, (), None, f"timed out after {timeout_s:g} s", time.perf_counter() - t0)
    seconds = time.perf_counter() - t0
    if _ISOLATION_MARK in proc.stderr or proc.returncode == ISOLATION_EXIT:
        raise MutationError(f"the child prove would not run the copy in {root}: {_tail(proc.stderr, 1)}")
    n, failures = _parse_results(proc.stdout)
    return ProveRun(proc.returncode, failures, n, _tail(proc.stderr), seconds)


# ------------------------------------------------------------------------------ one mutant


@dataclass(frozen=True)
class Outcome:
    """The verdict on one mutation.

    ``caught`` is true for :data:`Kind` ``caught`` and ``crash``; only ``caught`` counts toward
    the score.
    """

    mutation: Mutation
    kind: Kind
    failures: tuple[Failure, ...] = ()
    detail: str = ""
    seconds: float = 0.0

    @property
    def caught(self) -> bool:
        return self.kind in ("caught", "crash")

    @property
    def first(self) -> Failure | None:
        return self.failures[0] if self.failures else None

    @property
    def status(self) -> str | None:
        """The first failing obligation's status, ``"crash"``, or ``None``."""
        if self.kind == "crash":
            return "crash"
        first = self.first
        return None if first is None else first.status

    @property
    def stale(self) -> bool:
        """Marked expected-uncaught, yet caught: the catalogue's reason is out of date."""
        return self.mutation.expect_uncaught is not None and self.caught

    def to_dict(self) -> dict[str, Any]:
        first = self.first
        return {
            "name": self.mutation.name,
            "file": self.mutation.file,
            "why": self.mutation.why,
            "caught": self.caught,
            "kind": self.kind,
            "obligation": None if first is None else first.obligation,
            "profile": None if first is None else first.profile,
            "status": self.status,
            "failures": [
                {"obligation": f.obligation, "profile": f.profile, "status": f.status, "reason": f.reason}
                for f in self.failures
            ],
            "expect_uncaught": self.mutation.expect_uncaught,
            "stale": self.stale,
            "detail": self.detail,
            "seconds": round(self.seconds, 2),
        }


def _verdict(mutation: Mutation, run: ProveRun) -> Outcome:
    if run.returncode == 0 and run.results is not None and not run.failures:
        return Outcome(mutation, "uncaught", (), "", run.seconds)
    if run.failures:
        return Outcome(mutation, "caught", run.failures, "", run.seconds)
    why = run.detail or f"exit code {run.returncode}"
    return Outcome(mutation, "crash", (), why, run.seconds)


def run_one(
    mutation: Mutation,
    source: Layout,
    prove_args: Sequence[str] = ("--fail-fast",),
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> Outcome:
    """Copy ``source`` as it is now, apply ``mutation`` to the copy and prove it."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="nsguard-mutant-") as tmp:
        copy = copy_sources(source, Path(tmp))
        try:
            apply(mutation, copy)
        except MutationError as exc:
            return Outcome(mutation, "find_mismatch", (), str(exc), time.perf_counter() - t0)
        run = prove_in(copy.root, prove_args, timeout_s)
    return _verdict(mutation, run)


def baseline(
    source: Layout, prove_args: Sequence[str] = ("--fail-fast",), timeout_s: float = DEFAULT_TIMEOUT_S
) -> ProveRun:
    """Prove an unmutated copy of ``source``.

    Raises
    ------
    MutationError
        If that copy is not green (the suite would measure the tree's own failures).
    """
    with tempfile.TemporaryDirectory(prefix="nsguard-baseline-") as tmp:
        copy = copy_sources(source, Path(tmp))
        run = prove_in(copy.root, prove_args, timeout_s)
    if not run.green:
        if run.failures:
            what = ", ".join(f"{f.label} is {f.status}" for f in run.failures)
        else:
            what = run.detail or f"exit code {run.returncode}"
        raise MutationError(
            f"baseline: prove fails on an unmutated copy of {source.root} ({what}); "
            "fix the tree (or wait for an edit in progress) before measuring mutations"
        )
    return run


def run_suite(
    mutations: Sequence[Mutation],
    *,
    jobs: int = 2,
    prove_args: Sequence[str] = (),
    source: Layout | None = None,
    progress: Callable[[Outcome, int, int], None] | None = None,
    on_baseline: Callable[[ProveRun], None] | None = None,
    timeout_s: float = DEFAULT_TIMEOUT_S,
) -> list[Outcome]:
    """Check every ``find``, prove the baseline, then every mutant, ``jobs`` at a time.

    ``prove_args`` are passed to each child ``prove`` after ``--json --fail-fast`` (e.g.
    ``["--profile", "sampled"]``). ``progress(outcome, done, total)`` is called as each mutant
    finishes. Outcomes are returned in catalogue order.

    Raises
    ------
    MutationError
        A ``find`` that does not match (all are listed), a red baseline, or a child that would not
        run its copy.
    """
    if jobs < 1:
        raise MutationError(f"jobs must be at least 1 (got {jobs})")
    where = current_layout() if source is None else source
    check(mutations, where)
    args = ("--fail-fast", *prove_args)
    base = baseline(where, args, timeout_s)
    if on_baseline is not None:
        on_baseline(base)
    results: dict[int, Outcome] = {}
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures: dict[Future[Outcome], int] = {
            pool.submit(run_one, m, where, args, timeout_s): i for i, m in enumerate(mutations)
        }
        pending = set(futures)
        while pending:
            done, pending = wait(pending, return_when=FIRST_EXCEPTION)
            for fut in done:
                exc = fut.exception()
                if exc is not None:
                    for other in pending:
                        other.cancel()
                    raise exc
                outcome = fut.result()
                results[futures[fut]] = outcome
                if progress is not None:
                    progress(outcome, len(results), len(mutations))
    return [results[i] for i in range(len(mutations))]


# ------------------------------------------------------------------------------ score and report


@dataclass(frozen=True)
class Score:
    """Counts over a suite run; :attr:`ok` is what ``prove --mutations`` exits 0 on."""

    total: int
    by_obligation: int
    by_crash: int
    uncaught: int
    expected_uncaught: int
    stale: tuple[str, ...]
    mismatched: tuple[str, ...]

    @property
    def ratio(self) -> float:
        return self.by_obligation / self.total if self.total else 0.0

    @property
    def ok(self) -> bool:
        return self.total > 0 and self.ratio >= MIN_SCORE and not self.stale and not self.mismatched

    def text(self) -> str:
        lines = [
            f"caught {self.by_obligation} of {self.total} ({100 * self.ratio:.1f}%) by an obligation "
            f"(required {100 * MIN_SCORE:.0f}%)"
        ]
        extra = []
        if self.by_crash:
            extra.append(f"{self.by_crash} more only by crashing (not counted; prefer mutations that run)")
        extra.append(f"{self.uncaught} not caught ({self.expected_uncaught} expected)")
        lines.append("; ".join(extra))
        if self.stale:
            lines.append(f"stale expect_uncaught (caught after all): {', '.join(self.stale)}")
        if self.mismatched:
            lines.append(f"find text no longer matches: {', '.join(self.mismatched)}")
        return "\n".join(lines)


def score(outcomes: Sequence[Outcome]) -> Score:
    return Score(
        total=len(outcomes),
        by_obligation=sum(o.kind == "caught" for o in outcomes),
        by_crash=sum(o.kind == "crash" for o in outcomes),
        uncaught=sum(o.kind == "uncaught" for o in outcomes),
        expected_uncaught=sum(
            o.kind == "uncaught" and o.mutation.expect_uncaught is not None for o in outcomes
        ),
        stale=tuple(o.mutation.name for o in outcomes if o.stale),
        mismatched=tuple(o.mutation.name for o in outcomes if o.kind == "find_mismatch"),
    )


_CAUGHT_LABEL: Mapping[Kind, str] = {
    "caught": "yes",
    "crash": "crash",
    "uncaught": "NO",
    "find_mismatch": "n/a",
}


def _what(o: Outcome) -> str:
    first = o.first
    if o.kind == "caught" and first is not None:
        more = f" (+{len(o.failures) - 1})" if len(o.failures) > 1 else ""
        text = f"{first.label} {first.status}{more}"
    elif o.kind == "crash":
        text = f"crash: {o.detail}"
    elif o.kind == "find_mismatch":
        text = o.detail
    elif o.mutation.expect_uncaught is not None:
        text = f"expected: {o.mutation.expect_uncaught}"
    else:
        text = f"not caught: {o.mutation.why}"
    if o.stale:
        text += f"  [STALE expect_uncaught: {o.mutation.expect_uncaught}]"
    return text


def table(outcomes: Sequence[Outcome]) -> str:
    """The text table (mutation, caught?, first failing obligation@profile and status) and the score."""
    width = max([len("mutation"), *[len(o.mutation.name) for o in outcomes]])
    lines = [
        f"{'mutation':<{width}}  {'caught':<6}  {'seconds':>7}  first failing obligation@profile / reason"
    ]
    for o in outcomes:
        label = _CAUGHT_LABEL[o.kind]
        lines.append(f"{o.mutation.name:<{width}}  {label:<6}  {o.seconds:>7.1f}  {_what(o)}")
    lines.append(score(outcomes).text())
    return "\n".join(lines)


def to_json(outcomes: Sequence[Outcome]) -> list[dict[str, Any]]:
    """The ``--json`` list: one row per mutation (see :meth:`Outcome.to_dict`)."""
    return [o.to_dict() for o in outcomes]


def progress_line(outcome: Outcome, done: int, total: int) -> str:
    """One stderr line for a finished mutant."""
    return f"  [{done}/{total}] {_CAUGHT_LABEL[outcome.kind]:<5} {outcome.mutation.name}: {_what(outcome)}"

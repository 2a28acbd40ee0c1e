"""``nsguard-ref prove``: discharge the proof-obligation catalogue (DESIGN §7) with z3.

Prints a table (obligation, profile, status, seconds) and the total time, or with ``--json`` a
list of results. Exit code 0 only when every obligation is proved or is a documented finding.
On a terminal, one progress line per obligation goes to stderr as it completes. ``--fail-fast``
stops at the first result that is not ok.

``--mutations [FILE]`` runs the mutation suite instead (:mod:`nsguard_ref.obligations.mutations`):
each one-line defect of the guard's source is applied to a temporary copy, ``prove --fail-fast`` is
run on it, and the table says which obligation caught it. Exit code 0 only when at least 90% are
caught by an obligation, no mutation marked ``expect_uncaught`` is caught and every ``find`` still
matches; 2 when the suite cannot run (a ``find`` that no longer matches, a red baseline).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from nsguard_ref.cli.common import print_json
from nsguard_ref.obligations import CATALOGUE, Obligation, Result, second_solver, select, smt2
from nsguard_ref.obligations import mutations as mut
from nsguard_ref.obligations import report as rep
from nsguard_ref.obligations import run as run_obligations
from nsguard_ref.obligations.builder import ObligationError
from nsguard_ref.params import PROFILES

NAME = "prove"
HELP = "discharge the proof obligations with z3 (exit 0 when all are proved or documented findings)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--profile",
        choices=PROFILES,
        default=None,
        help="run one profile (default: every profile)",
    )
    parser.add_argument(
        "--only", metavar="GLOB", default=None, help="obligations whose name (or name@profile) matches GLOB"
    )
    parser.add_argument("--json", action="store_true", help="print the results as a JSON list")
    parser.add_argument("--junit", metavar="FILE", type=Path, default=None, help="write JUnit XML to FILE")
    parser.add_argument(
        "--smt2",
        metavar="DIR",
        type=Path,
        default=None,
        help="write each deciding query as SMT-LIB2 into DIR",
    )
    parser.add_argument(
        "--second-solver",
        action="store_true",
        help="with --smt2: re-check every export with cvc5 under its resource budget, down the ladder "
        "of derived exports where needed; the derived exports and cvc5.json go into DIR (long: "
        "minutes per hard query)",
    )
    parser.add_argument(
        "--report", metavar="FILE", type=Path, default=None, help="write the JSON report (with total time)"
    )
    parser.add_argument(
        "--counterexamples",
        metavar="DIR",
        type=Path,
        default=None,
        help="write each finding as a replayable scene into DIR",
    )
    parser.add_argument(
        "--fail-fast", action="store_true", help="stop at the first result that is not proved or a finding"
    )
    group = parser.add_argument_group("mutation suite")
    group.add_argument(
        "--mutations",
        metavar="FILE",
        nargs="?",
        type=Path,
        const=mut.CATALOGUE_FILE,
        default=None,
        help="run prove on each mutant of the guard's source instead (default FILE: the shipped "
        "nsguard_ref/obligations/mutations.toml); --profile and --only are passed to each run",
    )
    group.add_argument(
        "--jobs", metavar="N", type=int, default=None, help="mutants proved in parallel (default 2)"
    )
    group.add_argument(
        "--only-mutation", metavar="GLOB", default=None, help="mutations whose name matches GLOB"
    )


def _progress(res: Result) -> None:
    print(f"  {res.status:<22} {res.seconds:6.2f} s  {res.name}@{res.profile}", file=sys.stderr, flush=True)


class _Stop(Exception):
    """Raised from the progress hook to end a ``--fail-fast`` run at the first failure."""


def _discharge(pairs: list[tuple[Obligation, str]], fail_fast: bool) -> tuple[list[Result], bool]:
    """Run ``pairs``; with ``fail_fast`` stop after the first result that is not ok.

    Returns the results so far and whether the run stopped early.
    """
    show = _progress if sys.stderr.isatty() else None
    done: list[Result] = []

    def hook(res: Result) -> None:
        done.append(res)
        if show is not None:
            show(res)
        if fail_fast and not res.ok:
            raise _Stop

    try:
        run_obligations(pairs, progress=hook)
    except _Stop:
        return done, True
    return done, False


def run(args: argparse.Namespace) -> int:
    if args.mutations is not None:
        return _run_mutations(args)
    for flag, value in (("--jobs", args.jobs), ("--only-mutation", args.only_mutation)):
        if value is not None:
            raise ObligationError(f"{flag} applies only with --mutations")
    pairs = select(CATALOGUE, None if args.profile is None else [args.profile], args.only)
    if not pairs:
        raise ObligationError(f"no obligation matches --only {args.only!r}")
    t0 = time.perf_counter()
    results, stopped = _discharge(pairs, args.fail_fast)
    total = time.perf_counter() - t0
    if stopped:
        print(
            f"nsguard-ref prove: stopped at the first failure (--fail-fast), {len(results)} result(s)",
            file=sys.stderr,
        )
    ok = all(r.ok for r in results)
    if args.smt2 is not None:
        for r in results:
            smt2.write(r.smt2, args.smt2, r.name, r.profile)
        if args.second_solver:
            summary = second_solver.write_second_solver(CATALOGUE, results, args.smt2)
            print(f"nsguard-ref prove: {summary}", file=sys.stderr)
    elif args.second_solver:
        print("nsguard-ref prove: --second-solver needs --smt2 DIR", file=sys.stderr)
        return 2
    if args.junit is not None:
        args.junit.parent.mkdir(parents=True, exist_ok=True)
        args.junit.write_text(rep.junit(results, total))
    if args.report is not None:
        rep.write_json(args.report, rep.report_document(results, total))
    if args.counterexamples is not None:
        ok = _write_counterexamples(results, args.counterexamples) and ok
    if args.json:
        print_json(rep.to_json(results, total))
        print(f"total {total:.2f} s", file=sys.stderr)
    else:
        print(rep.table(results, total))
    return 0 if ok else 1


def _write_counterexamples(results: list[Result], directory: Path) -> bool:
    from nsguard_ref.obligations import replay

    ok = True
    for r in results:
        if r.status != "finding":
            continue
        try:
            ce = replay.counterexample(r)
            replay.write(ce, directory)
        except ObligationError as exc:
            print(f"nsguard-ref prove: cannot replay {r.name}@{r.profile}: {exc}", file=sys.stderr)
            ok = False
    return ok


def _run_mutations(args: argparse.Namespace) -> int:
    for flag, value in (
        ("--junit", args.junit),
        ("--smt2", args.smt2),
        ("--report", args.report),
        ("--counterexamples", args.counterexamples),
    ):
        if value is not None:
            raise mut.MutationError(f"{flag} does not apply to --mutations")
    jobs = 2 if args.jobs is None else args.jobs
    chosen = mut.select(mut.load(args.mutations), args.only_mutation)
    prove_args: list[str] = []
    if args.profile is not None:
        prove_args += ["--profile", args.profile]
    if args.only is not None:
        prove_args += ["--only", args.only]

    def on_baseline(base: mut.ProveRun) -> None:
        print(
            f"baseline: unmutated copy green ({base.results} results, {base.seconds:.1f} s); "
            f"{len(chosen)} mutant(s), {jobs} at a time",
            file=sys.stderr,
            flush=True,
        )

    def on_done(outcome: mut.Outcome, done: int, total: int) -> None:
        print(mut.progress_line(outcome, done, total), file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    outcomes = mut.run_suite(
        chosen, jobs=jobs, prove_args=prove_args, progress=on_done, on_baseline=on_baseline
    )
    total = time.perf_counter() - t0
    if args.json:
        print_json(mut.to_json(outcomes))
        print(mut.score(outcomes).text(), file=sys.stderr)
        print(f"total {total:.1f} s", file=sys.stderr)
    else:
        print(mut.table(outcomes))
        print(f"total {total:.1f} s")
    return 0 if mut.score(outcomes).ok else 1

"""``nsguard-ref prove``: discharge the proof-obligation catalogue (DESIGN §7) with z3.

Prints a table (obligation, profile, status, seconds) and the total time, or with ``--json`` a
list of results. Exit code 0 only when every obligation is proved or is a documented finding.
On a terminal, one progress line per obligation goes to stderr as it completes.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from nsguard_ref.cli.common import print_json
from nsguard_ref.obligations import CATALOGUE, Result, select, smt2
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
        "--report", metavar="FILE", type=Path, default=None, help="write the JSON report (with total time)"
    )
    parser.add_argument(
        "--counterexamples",
        metavar="DIR",
        type=Path,
        default=None,
        help="write each finding as a replayable scene into DIR",
    )


def _progress(res: Result) -> None:
    print(f"  {res.status:<22} {res.seconds:6.2f} s  {res.name}@{res.profile}", file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    pairs = select(CATALOGUE, None if args.profile is None else [args.profile], args.only)
    if not pairs:
        raise ObligationError(f"no obligation matches --only {args.only!r}")
    t0 = time.perf_counter()
    results = run_obligations(pairs, progress=_progress if sys.stderr.isatty() else None)
    total = time.perf_counter() - t0
    ok = all(r.ok for r in results)
    if args.smt2 is not None:
        for r in results:
            smt2.write(r.smt2, args.smt2, r.name, r.profile)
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

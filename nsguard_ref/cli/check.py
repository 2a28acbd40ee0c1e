"""``nsguard-ref check TRACE``: classify every record of a candidate guard's trace.

Prints the counts per class and per rule and the worst cases; writes each worst case as a
replayable scene file; exit code 1 on any ``unsafe`` or ``invalid`` record, 0 otherwise (2 on a
usage or file error). See :mod:`nsguard_ref.oracle` for the classes.
"""

from __future__ import annotations

import argparse
import resource
import sys
from pathlib import Path
from typing import Any

from nsguard_ref.cli.common import add_profile_arguments, at_least, print_json, tolerance
from nsguard_ref.errors import NsguardError
from nsguard_ref.external.sim_trace import params_hint
from nsguard_ref.guard import Guard
from nsguard_ref.oracle import DEFAULT_TOL, ENGINES, check_trace, write_worst_cases

NAME = "check"
HELP = "check a candidate guard's trace (JSON Lines or Parquet) against the reference"


def _peak_rss_mib() -> float:
    """This process's peak resident set, MiB: ``VmHWM`` where /proc has it (getrusage's maximum
    survives exec on Linux, so a check started by a large process would report that process's
    peak), else ``ru_maxrss``."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for row in fh:
                if row.startswith("VmHWM:"):
                    return int(row.split()[1]) / 1024.0  # kB
    except (OSError, ValueError, IndexError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "trace",
        type=Path,
        nargs="+",
        help="trace file: .jsonl (.jsonl.gz) or .parquet (spec/trace.schema.json); several files, a "
        "directory or a glob are checked as one archive on Dask (see --scheduler)",
    )
    parser.add_argument(
        "--scheduler",
        default=None,
        metavar="local|ADDRESS",
        help="check on Dask: local (a LocalCluster of --jobs workers on this machine) or a scheduler's "
        "address (tcp://host:8786); the default for an archive of several files is local",
    )
    add_profile_arguments(parser)
    parser.add_argument(
        "--tol",
        type=tolerance("--tol"),
        default=DEFAULT_TOL,
        metavar="X",
        help=f"agreement tolerance on commands and bounds (default {DEFAULT_TOL:g})",
    )
    parser.add_argument("--json", action="store_true", help="print the report as JSON on stdout")
    parser.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="FILE",
        help="write a report: Markdown (FILE.md), or one self-contained HTML page with the worst "
        "cases' figures as inline SVG (FILE.html)",
    )
    parser.add_argument(
        "--jobs",
        type=at_least("--jobs"),
        default=1,
        metavar="N",
        help="worker processes; whole episodes per worker (default 1)",
    )
    parser.add_argument(
        "--worst-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="where to write the worst cases as replayable scenes (default: check-worst/ next to the "
        "report, else ./check-worst/)",
    )
    parser.add_argument(
        "--engine",
        choices=ENGINES,
        default="reference",
        help="reference: the reference guard for every record; fast: the certified fast guard, "
        "falling back to the reference wherever it is not certified (default reference)",
    )
    parser.add_argument(
        "--top",
        type=at_least("--top"),
        default=5,
        metavar="K",
        help="worst cases kept per class (default 5)",
    )


def run(args: argparse.Namespace) -> int:
    traces: list[Path] = args.trace
    single = len(traces) == 1 and traces[0].is_file()
    if len(traces) == 1 and not traces[0].exists() and not any(c in str(traces[0]) for c in "*?["):
        raise NsguardError(f"trace file not found: {traces[0]}")
    if single and (hint := params_hint(traces[0], args.params)) is not None:
        print(hint, file=sys.stderr)
    options: dict[str, Any] = {
        "profile": args.profile,
        "override": args.params,
        "tol": args.tol,
        "engine": args.engine,
        "top": args.top,
        "progress": sys.stderr,
    }
    if single and args.scheduler is None:
        report = check_trace(traces[0], jobs=args.jobs, **options)
    else:
        from nsguard_ref.archive import check_archive  # dask is imported only for archives

        report = check_archive(traces, scheduler=args.scheduler or "local", workers=args.jobs, **options)
    worst_dir = args.worst_dir
    if worst_dir is None:
        worst_dir = (args.report.parent if args.report is not None else Path.cwd()) / "check-worst"
    write_worst_cases(report, worst_dir)
    peak_mib = _peak_rss_mib()
    worker_mib = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    if args.report is not None and args.report.suffix.lower() in (".html", ".htm"):
        from nsguard_ref.report_html import write_report  # matplotlib only for the HTML report

        write_report(report, args.report, Guard(args.profile, override=args.params))
    elif args.report is not None:
        args.report.write_text(report.to_markdown(), encoding="utf-8")
    if args.json:
        out = report.to_dict()
        out["peak_rss_mib"] = {"main": peak_mib, "largest_worker": worker_mib if args.jobs > 1 else None}
        print_json(out)
    else:
        print(report.to_text())
        workers = f", largest worker {worker_mib:.0f} MiB" if args.jobs > 1 else ""
        print(f"peak memory: {peak_mib:.0f} MiB{workers}")
        if args.report is not None:
            print(f"report: {args.report}")
    sys.stdout.flush()
    return report.exit_code

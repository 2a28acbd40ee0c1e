"""``nsguard-ref verify``: proofs, conformance vectors, the example traces and the docs, in one table."""

from __future__ import annotations

import argparse

from nsguard_ref.cli.common import print_json
from nsguard_ref.verify import run_verify

NAME = "verify"
HELP = "the main job: self-check, proof catalogue, conformance vectors, example traces, docs drift"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the stages as JSON")


def run(args: argparse.Namespace) -> int:
    stages = run_verify()
    if args.json:
        print_json([{**s.__dict__, "ok": s.ok} for s in stages])
    else:
        width = max(len(s.name) for s in stages)
        print(f"{'stage':<{width}}  {'verdict':<8}  {'time':>7}  summary")
        for s in stages:
            print(f"{s.name:<{width}}  {s.verdict:<8}  {s.seconds:>6.1f}s  {s.summary}")
        failed = sum(s.verdict == "failed" for s in stages)
        not_run = sum(s.verdict == "not run" for s in stages)
        print(
            f"{len(stages) - failed - not_run} passed, {failed} failed"
            + (f" ({not_run} not run)" if not_run else "")
        )
    return 1 if any(s.verdict == "failed" for s in stages) else 0

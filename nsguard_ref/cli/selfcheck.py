"""``nsguard-ref selfcheck``: the derivations' self-check (lowerings, identities, projection)."""

from __future__ import annotations

import argparse

from nsguard_ref.cli.common import print_json
from nsguard_ref.selfcheck import run_selfcheck

NAME = "selfcheck"
HELP = "check every lowering against the sympy source, the derivations' identities and the projection"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the results as JSON")


def run(args: argparse.Namespace) -> int:
    results = run_selfcheck()
    if args.json:
        print_json([r.__dict__ for r in results])
    else:
        width = max(len(r.name) for r in results)
        print(f"{'check':<{width}}  {'cases':>6}  {'worst rel. err':>14}  {'time':>7}  status")
        for r in results:
            status = "ok" if r.ok else f"FAILED {r.note}"
            print(f"{r.name:<{width}}  {r.cases:>6}  {r.worst:>14.2e}  {r.seconds:>6.2f}s  {status}")
        failed = sum(not r.ok for r in results)
        print(f"{len(results) - failed} passed, {failed} failed")
    return 0 if all(r.ok for r in results) else 1

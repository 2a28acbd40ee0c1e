"""``nsguard-ref bench [--json] [--quick]``: the DESIGN.md §10 figures with their baselines, one run.

Prints the reference step latency against one ad-rss ``RssCheck`` call, the fast guard's
throughput against the closed-form clamp (the floor), the ``check`` throughput and the proof
catalogue's time, each as a ratio to its baseline (see :mod:`nsguard_ref.bench`). Targets are
printed, never enforced: the exit code is 0 unless a measurement itself failed.
"""

from __future__ import annotations

import argparse
import sys

from nsguard_ref.bench import run_bench
from nsguard_ref.cli.common import print_json
from nsguard_ref.params import PROFILES

NAME = "bench"
HELP = "measure the reference, the fast guard, check and prove against their baselines (one run)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="smaller samples (200k-lane fast batch, 20k-step check trace, no proof catalogue)",
    )
    parser.add_argument(
        "--profile",
        default="paper",
        choices=PROFILES,
        help="parameter profile of every guard (default paper)",
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the generated workload (default 0)")


def run(args: argparse.Namespace) -> int:
    report = run_bench(quick=args.quick, profile=args.profile, seed=args.seed, progress=sys.stderr)
    if args.json:
        print_json(report.to_dict())
    else:
        print(report.to_text())
    return 0

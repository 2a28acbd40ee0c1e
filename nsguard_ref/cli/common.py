"""Arguments and helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from nsguard_ref.guard import Guard
from nsguard_ref.params import PROFILES


def add_profile_arguments(parser: argparse.ArgumentParser) -> None:
    """``--profile P`` and ``--params FILE``."""
    parser.add_argument(
        "--profile",
        default="paper",
        help=f"parameter profile (shipped: {', '.join(PROFILES)}; default paper)",
    )
    parser.add_argument(
        "--params", metavar="FILE", default=None, help="a TOML file overriding the profile's parameters"
    )


def guard_from(args: argparse.Namespace) -> Guard:
    return Guard(args.profile, override=args.params)


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")

"""Arguments and helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import functools
import sys
from typing import Any

from nsguard_ref.guard import Guard
from nsguard_ref.jsonio import dumps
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
    """The guard for ``--profile`` / ``--params`` (built once per process and reused)."""
    return _guard(args.profile, args.params)


@functools.lru_cache(maxsize=8)
def _guard(profile: str, params: str | None) -> Guard:
    return Guard(profile, override=params)


def print_json(obj: Any) -> None:
    """Strict JSON on stdout, built whole before it is written (never half a document)."""
    sys.stdout.write(dumps(obj, indent=2) + "\n")

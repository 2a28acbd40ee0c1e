"""Arguments and helpers shared by several subcommands."""

from __future__ import annotations

import argparse
import functools
import math
import sys
from collections.abc import Callable
from typing import Any

from nsguard_ref.guard import Guard
from nsguard_ref.jsonio import dumps
from nsguard_ref.params import PROFILES


def tolerance(option: str) -> Callable[[str], float]:
    """An argparse ``type``: a finite number >= 0 (a tolerance, a time), refused naming ``option``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option}: not a number: {text!r}") from None
        if not math.isfinite(value) or value < 0:
            raise argparse.ArgumentTypeError(f"{option}: must be a finite number >= 0, got {text!r}")
        return value

    return parse


def at_least(option: str, low: int = 1) -> Callable[[str], int]:
    """An argparse ``type``: an integer >= ``low``, refused naming ``option``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option}: not an integer: {text!r}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{option}: must be >= {low}, got {value}")
        return value

    return parse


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

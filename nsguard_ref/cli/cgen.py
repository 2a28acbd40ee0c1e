"""``nsguard-ref cgen``: regenerate the C lowering (``spec/c``), check it for drift, or build the C guard.

- ``nsguard-ref cgen [--out DIR]`` rewrites ``nsguard_lowered.{h,c}`` from the sympy source;
- ``nsguard-ref cgen --check [--out DIR]`` regenerates into a temporary folder and exits 1 with a
  unified diff when the checked-in files differ;
- ``nsguard-ref cgen --build PATH`` compiles the C guard (``nsguard_ref/cguard``) on the checked-in
  lowering with the system ``cc`` into the executable ``PATH`` (e.g. ``build/c-guard``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nsguard_ref.lower import c as lower_c

NAME = "cgen"
HELP = "regenerate the C lowering (spec/c), check it for drift (--check), or build the C guard (--build)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help=f"folder (default {lower_c.output_dir()})"
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="fail with a diff if the files are out of date")
    mode.add_argument("--build", type=Path, default=None, metavar="PATH", help="compile the C guard to PATH")


def run(args: argparse.Namespace) -> int:
    if args.build is not None:
        from nsguard_ref.cguard import build_guard

        print(build_guard(args.build))
        return 0
    if args.check:
        diff = lower_c.check_drift(args.out)
        if diff:
            sys.stdout.writelines(diff)
            return 1
        print(f"{args.out or lower_c.output_dir()}: up to date")
        return 0
    for path in lower_c.write(args.out):
        print(f"wrote {path}")
    return 0

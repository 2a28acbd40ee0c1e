"""``nsguard-ref codegen``: regenerate the Python lowering (``nsguard_ref/generated``) or check it for drift.

- ``nsguard-ref codegen [--out DIR]`` rewrites the generated modules from the sympy source;
- ``nsguard-ref codegen --check [--out DIR]`` regenerates in memory and exits 1 with a unified diff
  when the checked-in files differ.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "codegen"
HELP = "regenerate the Python lowering the runtime imports (nsguard_ref/generated), or check it (--check)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="folder (default nsguard_ref/generated)"
    )
    parser.add_argument("--check", action="store_true", help="fail with a diff if the files are out of date")


def run(args: argparse.Namespace) -> int:
    from nsguard_ref.lower import python as lower_python

    if args.check:
        diff = lower_python.check_drift(args.out)
        if diff:
            sys.stdout.writelines(diff)
            return 1
        print(f"{args.out or lower_python.output_dir()}: up to date")
        return 0
    for path in lower_python.write(args.out):
        print(f"wrote {path}")
    return 0

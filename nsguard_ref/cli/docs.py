"""``nsguard-ref docs [--out DIR] [--check]``: regenerate the docs from the code, or check for drift."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nsguard_ref.docs_gen import REGENERATE, DocSources, check, default_docs_dir, write

NAME = "docs"
HELP = "regenerate docs/ (derivations, parameters, fidelity table, figures) from the code, or --check it"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="the docs folder (default: docs/ of the checkout)",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="regenerate into a temporary folder and fail with a diff if DIR differs (writes nothing)",
    )
    parser.add_argument(
        "--scenes",
        type=Path,
        default=None,
        metavar="DIR",
        help="the example scenes to draw (default: examples/scenes/ of the checkout)",
    )


def run(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else default_docs_dir()
    sources = DocSources() if args.scenes is None else DocSources(scenes_dir=args.scenes)
    if args.check:
        result = check(out, sources)
        for note in result.notes:
            print(f"note: {note}")
        if result.ok:
            print(f"{out}: up to date")
            return 0
        sys.stdout.write(result.diff)
        for problem in result.problems:
            print(f"  {problem}")
        print(f"{out}: {len(result.problems)} generated file(s) out of date; run `{REGENERATE}`")
        return 1
    files = write(out, sources)
    print(f"wrote {len(files)} file(s) under {out}")
    return 0

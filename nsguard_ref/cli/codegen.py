"""``nsguard-ref codegen``: regenerate the Python lowering (``nsguard_ref/generated``) and the scene
schema (``spec/scene.schema.json``, from :mod:`nsguard_ref.scene_fields`), or check them for drift.

- ``nsguard-ref codegen [--out DIR]`` rewrites the generated modules from the sympy source (and,
  without ``--out``, the scene schema from the table of scene fields);
- ``nsguard-ref codegen --check [--out DIR]`` regenerates in memory and exits 1 with a unified diff
  when the checked-in files differ.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "codegen"
HELP = (
    "regenerate the Python lowering the runtime imports (nsguard_ref/generated) and "
    "spec/scene.schema.json, or check them (--check)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help="folder (default nsguard_ref/generated)"
    )
    parser.add_argument("--check", action="store_true", help="fail with a diff if the files are out of date")


def run(args: argparse.Namespace) -> int:
    from nsguard_ref import scene_fields
    from nsguard_ref.lower import python as lower_python

    with_schema = args.out is None  # --out redirects the lowering only
    if args.check:
        diff = lower_python.check_drift(args.out)
        schema_diff = scene_fields.check_drift() if with_schema else []
        if diff or schema_diff:
            sys.stdout.writelines(diff + schema_diff)
            return 1
        print(f"{args.out or lower_python.output_dir()}: up to date")
        if with_schema:
            print(f"spec/{scene_fields.SCHEMA_FILE}: up to date")
        return 0
    for path in lower_python.write(args.out):
        print(f"wrote {path}")
    if with_schema:
        print(f"wrote {scene_fields.write_schema()}")
    return 0

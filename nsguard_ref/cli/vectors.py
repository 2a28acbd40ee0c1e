"""``nsguard-ref vectors``: generate the conformance vectors, check them for drift, or run a guard on them.

- ``nsguard-ref vectors [--out DIR]`` regenerates ``spec/vectors/*.json`` from the reference;
- ``nsguard-ref vectors --check [--out DIR]`` regenerates into a temporary folder and exits 1 with
  a unified diff (and the command to run) when the checked-in files differ;
- ``nsguard-ref vectors --run {reference,fast}`` runs a guard over the vectors and exits 1 on any
  vector it does not reproduce.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from nsguard_ref.errors import InfeasibleError
from nsguard_ref.formulas import Formulas
from nsguard_ref.guard import Guard
from nsguard_ref.oracle import FastCandidate
from nsguard_ref.params import Params
from nsguard_ref.projection import Projector
from nsguard_ref.vectors import check_drift, default_dir, load_vectors, run_vectors, write_vectors

NAME = "vectors"
HELP = (
    "generate the conformance vectors (spec/vectors), check them for drift (--check), or run a guard on them"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--out", type=Path, default=None, metavar="DIR", help=f"vector folder (default {default_dir()})"
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--check", action="store_true", help="regenerate into a temporary folder and fail on any difference"
    )
    mode.add_argument(
        "--run",
        choices=("reference", "fast"),
        default=None,
        help="run a guard over the vectors and fail on any it does not reproduce (to 1e-12)",
    )


def _project(D: Any, g: Any, x0: Any) -> tuple[float, float] | None:
    try:
        return Projector(np.asarray(D, dtype=np.float64)).project(x0, g).x
    except InfeasibleError:
        return None


def _reference(params: Params) -> Guard:
    return Guard(params=params)


def run(args: argparse.Namespace) -> int:
    folder = args.out if args.out is not None else default_dir()
    if args.check:
        diff = check_drift(folder)
        if diff:
            sys.stdout.writelines(diff)
            return 1
        docs = load_vectors(folder)
        cases = sum(len(d.get("cases", [])) for d in docs.values())
        print(f"{folder}: {len(docs)} files, {cases} cases, up to date")
        return 0
    if args.run is not None:
        if args.run == "reference":
            report = run_vectors(_reference, folder, project=_project, formulas=Formulas)
        else:
            report = run_vectors(FastCandidate, folder)
        print(f"{args.run} guard on {folder}")
        print(report.to_text())
        return 0 if report.ok else 1
    written = write_vectors(folder)
    print(f"wrote {len(written)} files to {folder}")
    return 0

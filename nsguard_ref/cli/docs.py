"""``nsguard-ref docs [--out DIR] [--check]``: regenerate the docs from the code, or check for drift."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nsguard_ref import evaluation_doc
from nsguard_ref.docs_gen import REGENERATE, DocSources, check, default_docs_dir, write
from nsguard_ref.errors import SceneError, UsageError
from nsguard_ref.jsonio import read_json_file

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
        "--runs",
        type=Path,
        nargs="+",
        default=None,
        metavar="F",
        help="closed-loop run records (`nsguard-ref sim ... --record F`, one per simulator, driver and "
        "preset): store them as docs/evaluation-record.json, the source of evaluation.md, then regenerate",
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
    if args.runs:
        records = []
        for f in args.runs:
            try:
                records.append(read_json_file(f))
            except SceneError as exc:
                raise UsageError(f"--runs: {f}: {exc}") from None
        try:
            text = evaluation_doc.dump(evaluation_doc.compact(records))
        except evaluation_doc.EvaluationRecordError as exc:
            raise UsageError(f"--runs: {exc}") from None
        sources.evaluation_record.write_text(text, encoding="utf-8")
        print(f"wrote {sources.evaluation_record} from {len(records)} run(s)")
    files = write(out, sources)
    print(f"wrote {len(files)} file(s) under {out}")
    return 0

"""``nsguard-ref guard SCENE.json``: run one guard step and print the Decision as JSON.

The file is read by the package's one JSON reader (:mod:`nsguard_ref.jsonio`). Whatever the file
holds, a decision is printed: an unreadable file (missing, not UTF-8, not JSON, empty) or an empty
list of scenes is answered with the fail-safe decision whose reason names the file. Exit code 0
when every decision is ``ok``, 1 when any scene was invalid or its projection failed, 2 when the
file itself could not be read as JSON.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nsguard_ref.cli.common import add_profile_arguments, guard_from, print_json
from nsguard_ref.errors import SceneError
from nsguard_ref.jsonio import read_json_file

NAME = "guard"
HELP = "run the guard on one scene (JSON) and print the decision as JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scene", type=Path, help="scene file (spec/scene.schema.json), or a JSON list of scenes run in order"
    )
    add_profile_arguments(parser)


def run(args: argparse.Namespace) -> int:
    guard = guard_from(args)
    try:
        raw = read_json_file(args.scene)
    except (SceneError, OSError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc).split("\n")[0]
        reason = f"{args.scene}: cannot read the scene file: {why}"
        print(f"nsguard-ref guard: error: {reason}", file=sys.stderr)
        out = guard.fail_safe(reason).to_dict()
        out["profile"] = guard.params.profile
        print_json(out)
        return 2
    if isinstance(raw, list) and not raw:
        reason = f"{args.scene}: an empty list of scenes (nothing to decide)"
        print(f"nsguard-ref guard: error: {reason}", file=sys.stderr)
        out = guard.fail_safe(reason).to_dict()
        out["profile"] = guard.params.profile
        print_json([out])
        return 1
    scenes = raw if isinstance(raw, list) else [raw]
    decisions = guard.run(scenes)
    outs = []
    for d in decisions:
        out = d.to_dict()
        out["profile"] = guard.params.profile
        outs.append(out)
    print_json(outs if isinstance(raw, list) else outs[0])
    bad = [i for i, d in enumerate(decisions) if d.status != "ok"]
    for i in bad[:5]:
        where = f"{args.scene}[{i}]" if isinstance(raw, list) else str(args.scene)
        print(f"nsguard-ref guard: {where}: {decisions[i].status}: {decisions[i].reason}", file=sys.stderr)
    return 1 if bad else 0

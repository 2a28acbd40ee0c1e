"""``nsguard-ref guard SCENE.json``: run one guard step and print the Decision as JSON."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from nsguard_ref.cli.common import add_profile_arguments, guard_from, print_json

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
        raw = json.loads(args.scene.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{args.scene}: not valid JSON: {exc}") from exc
    scenes = raw if isinstance(raw, list) else [raw]
    decisions = guard.run(scenes)
    outs = []
    for d in decisions:
        out = d.to_dict()
        out["profile"] = guard.params.profile
        outs.append(out)
    print_json(outs if isinstance(raw, list) else outs[0])
    return 0 if all(d.status == "ok" for d in decisions) else 1

"""``nsguard-ref plot SCENE.json -o FIG.png``: draw the (u, s) picture of one guard step."""

from __future__ import annotations

import argparse
from pathlib import Path

from nsguard_ref.cli.common import add_profile_arguments
from nsguard_ref.plot import plot_file

NAME = "plot"
HELP = "draw the (u, s) picture of one guard step: feasible set, rule bounds, proposal and command"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scene", type=Path, help="scene file (spec/scene.schema.json), or a JSON list of scenes run in order"
    )
    parser.add_argument(
        "-o", "--output", type=Path, required=True, metavar="FIG", help="output figure (.png or .svg)"
    )
    parser.add_argument(
        "--step",
        type=int,
        default=None,
        metavar="K",
        help="for a list of scenes: the step to draw, 0-based, negative from the end (default: the last)",
    )
    add_profile_arguments(parser)


def run(args: argparse.Namespace) -> int:
    pic = plot_file(args.scene, args.output, profile=args.profile, override=args.params, step=args.step)
    binding = ", ".join(pic.binding) if pic.binding else "none"
    print(f"{args.output}: status {pic.status}, binding {binding}, intervened {str(pic.intervened).lower()}")
    return 0 if pic.status == "ok" else 1

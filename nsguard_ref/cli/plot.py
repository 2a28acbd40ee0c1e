"""``nsguard-ref plot SCENE.json -o FIG.png``: the bird's-eye view and the (u, s) picture of one step.

``--plane-only`` draws the (u, s) plane alone (the earlier figure).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nsguard_ref.cli.common import add_profile_arguments
from nsguard_ref.plot import plot_file
from nsguard_ref.plot_draw import plot_step_file

NAME = "plot"
HELP = (
    "draw one guard step: the scene from above (path, corridor, obstacles, stop line, what each rule "
    "measured) beside the (u, s) plane (feasible set, rule bounds, proposal and command)"
)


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
    parser.add_argument(
        "--plane-only", action="store_true", help="draw only the (u, s) plane, without the bird's-eye view"
    )
    add_profile_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if args.plane_only:
        pic = plot_file(args.scene, args.output, profile=args.profile, override=args.params, step=args.step)
    else:
        pic, _ = plot_step_file(
            args.scene, args.output, profile=args.profile, override=args.params, step=args.step
        )
    binding = ", ".join(pic.binding) if pic.binding else "none"
    print(f"{args.output}: status {pic.status}, binding {binding}, intervened {str(pic.intervened).lower()}")
    return 0 if pic.status == "ok" else 1

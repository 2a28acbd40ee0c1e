"""``nsguard-ref plot SCENE.json -o FIG.png``: the bird's-eye view and the (u, s) picture of one step.

``--plane-only`` draws the (u, s) plane alone (the earlier figure). ``--episode E`` draws the
timeline of episode E instead, from a trace (``.jsonl``, ``.jsonl.gz``, ``.parquet``) or a JSON list
of scenes; the figure embeds the timeline's numbers as its description
(:func:`~nsguard_ref.plot.timeline.figure_data`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from nsguard_ref.cli.common import add_profile_arguments
from nsguard_ref.external.sim_trace import params_hint
from nsguard_ref.guard import Guard
from nsguard_ref.plot.drawing import draw_timeline, plot_file, plot_step_file
from nsguard_ref.plot.timeline import episode_steps, figure_data, timeline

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
    parser.add_argument(
        "--episode",
        default=None,
        metavar="E",
        help="draw the timeline of episode E (the file may be a trace): commands, bounds, binding "
        "rule, speeds and R1's track state over its steps",
    )
    add_profile_arguments(parser)


def run(args: argparse.Namespace) -> int:
    if args.episode is not None:
        if (hint := params_hint(args.scene, args.params)) is not None:
            print(hint, file=sys.stderr)
        guard = Guard(args.profile, override=args.params)
        steps = episode_steps(args.scene, args.episode)
        n = f"{len(steps)} step" + ("" if len(steps) == 1 else "s")
        tl = timeline(guard, steps, f"{args.scene.name}: episode {args.episode} ({n})")
        draw_timeline(tl, args.output, metadata=figure_data(tl))
        bound = sum(1 for b in tl.binding if b)
        print(f"{args.output}: episode {args.episode}, {n}, {bound} with a binding rule")
        return 0
    if args.plane_only:
        pic = plot_file(args.scene, args.output, profile=args.profile, override=args.params, step=args.step)
    else:
        pic, _ = plot_step_file(
            args.scene, args.output, profile=args.profile, override=args.params, step=args.step
        )
    binding = ", ".join(pic.binding) if pic.binding else "none"
    print(f"{args.output}: status {pic.status}, binding {binding}, intervened {str(pic.intervened).lower()}")
    return 0 if pic.status == "ok" else 1

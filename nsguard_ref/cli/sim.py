"""``nsguard-ref sim sumo|highway``: closed-loop runs, guarded vs unguarded (DESIGN §9).

Without ``--no-guard`` every episode runs twice, unguarded and guarded, on the same scenario; with
it only the unguarded agent runs. A line per episode goes to stderr; the result table (or, with
``--json``, the full record) to stdout; ``--plot FILE.png`` draws the comparison.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from nsguard_ref.cli.common import add_profile_arguments, print_json
from nsguard_ref.external.report import EpisodeResult, markdown_table, plot, summarize
from nsguard_ref.guard import Guard
from nsguard_ref.params import load_params

NAME = "sim"
HELP = "closed-loop runs in SUMO or highway-env, guarded vs unguarded"


def _common(p: argparse.ArgumentParser, default_episodes: int) -> None:
    p.add_argument(
        "--episodes", type=int, default=default_episodes, help=f"episodes (default {default_episodes})"
    )
    p.add_argument("--seed", type=int, default=0, help="base seed of the scenario draws (default 0)")
    p.add_argument("--no-guard", action="store_true", help="run only the unguarded agent")
    p.add_argument("--json", action="store_true", help="print the full record as JSON")
    p.add_argument(
        "--plot", metavar="FILE.png", default=None, help="draw the guarded-vs-unguarded comparison"
    )
    add_profile_arguments(p)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="simulator", metavar="SIMULATOR", required=True)
    s = sub.add_parser("sumo", help="SUMO corridor: leader, red light, pedestrians, cut-in (headless)")
    _common(s, 8)
    h = sub.add_parser("highway", help="highway-env: highway-fast, merge, intersection (ContinuousAction)")
    _common(h, 9)
    h.add_argument(
        "--env",
        choices=["highway-fast", "merge", "intersection"],
        action="append",
        default=None,
        help="restrict to these environments (repeatable; default all three in turn)",
    )


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    base = load_params(args.profile, args.params)
    settings: dict[str, Any] = {
        "episodes": args.episodes,
        "seed": args.seed,
        "profile": base.profile,
        "guarded": not args.no_guard,
    }
    results: list[EpisodeResult]
    if args.simulator == "sumo":
        from nsguard_ref.external import sumo

        params = sumo.sumo_params(base)
        settings.update(
            step_s=params.dt_s, target_speed_mps=sumo.TARGET_SPEED_MPS, scenarios=list(sumo.SCENARIOS)
        )
        results = sumo.run(
            args.episodes,
            args.seed,
            params=params,
            progress=sumo.print_progress,
            guard_factory=None if args.no_guard else (lambda: Guard(params=params)),
        )
        title = f"SUMO corridor, {args.episodes} episodes, seed {args.seed}, profile {base.profile}"
    else:
        from nsguard_ref.external import highway

        params = highway.highway_params(base)
        envs = tuple(args.env) if args.env else highway.ENVS
        settings.update(policy_hz=highway.POLICY_HZ, envs=list(envs))
        results = highway.run(
            args.episodes,
            args.seed,
            params=params,
            envs=envs,
            progress=highway.print_progress,
            guard_factory=None if args.no_guard else (lambda: Guard(params=params)),
        )
        title = f"highway-env, {args.episodes} episodes, seed {args.seed}, profile {base.profile}"
    summary = summarize(results)
    if args.plot:
        plot(results, args.plot, title)
        print(f"wrote {args.plot}", file=sys.stderr)
    if args.json:
        print_json(
            {
                "simulator": args.simulator,
                "settings": settings,
                "summary": summary,
                "episodes": [json.loads(json.dumps(r.to_dict())) for r in results],
            }
        )
    else:
        print(f"{title}\n\n{markdown_table(summary)}")
    return 0

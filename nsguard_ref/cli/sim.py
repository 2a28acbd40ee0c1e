"""``nsguard-ref sim sumo|highway``: closed-loop runs, guarded vs unguarded (DESIGN §9).

Without ``--no-guard`` every episode runs twice, unguarded and guarded, on the same scenario and
the same seeded driver errors and sensor noise (paired arms); with it only the unguarded agent
runs, with ``--guarded-only`` only the guarded one (a variant of the parameters, paired with
another run's arms: every episode is drawn from its seed and index alone). The record's settings
name R1's perception options (``r1_velocity_hold``, ``r1_throttle_block``) the run used;
``--perception-set KEY=VALUE`` changes one field of the preset (an ablation, named in the settings).
``--seeds N`` runs the base seed and the N − 1 after it, ``--episodes`` each. ``--driver`` picks
the nominal driver (:mod:`~nsguard_ref.external.drivers`), ``--preset`` the perception the guard
reads (:mod:`~nsguard_ref.external.perception`). A line per episode goes to stderr; the
benchmark table (or, with ``--json``, the full record: ``driving_score``, ``success_rate``,
``harmonic_mean``, ``infractions_per_km`` with 95% intervals per arm, the paired differences and a
per-episode ``success``) to stdout; ``--record F`` writes the JSON record to F as well (what
``nsguard-ref docs`` renders docs/evaluation.md from); ``--plot FILE.png`` draws the comparison.
``--plot-episode N`` keeps the guarded steps of episode N of the first seed and draws their timeline
(the figure of ``nsguard-ref plot TRACE --episode E``) to ``--plot-out`` (PNG or SVG by suffix;
default ``sim-<simulator>-episode<N>.png``). ``--trace-out F`` streams every guarded step of the run
(every episode of every seed) to the trace F (``.jsonl``, ``.jsonl.gz``, ``.parquet``), the run's
parameters to ``F.params.toml`` beside it (:mod:`~nsguard_ref.external.sim_trace`): ``check F
--params F.params.toml`` finds every record agreeing with the reference, ``plot F --episode E`` draws
an episode and ``check F --report R.html`` reports on it.
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from nsguard_ref.cli.common import add_profile_arguments, print_json
from nsguard_ref.errors import UsageError
from nsguard_ref.external import drivers, perception
from nsguard_ref.external.evaluation import benchmark_summary, benchmark_table
from nsguard_ref.external.report import EpisodeResult, plot
from nsguard_ref.external.runner import print_progress
from nsguard_ref.external.sim_trace import (
    Recorders,
    TraceRecorder,
    check_command,
    params_path,
    write_params,
)
from nsguard_ref.guard import Guard
from nsguard_ref.params import Params, load_params
from nsguard_ref.plot.timeline import EpisodeRecorder, StepRecorder

NAME = "sim"
HELP = "closed-loop runs in SUMO or highway-env, guarded vs unguarded"


def _common(p: argparse.ArgumentParser, default_episodes: int) -> None:
    p.add_argument(
        "--episodes", type=int, default=default_episodes, help=f"episodes (default {default_episodes})"
    )
    p.add_argument("--seed", type=int, default=0, help="base seed of the scenario draws (default 0)")
    p.add_argument("--seeds", type=int, default=3, help="seeds from --seed on (default 3)")
    p.add_argument(
        "--driver",
        choices=sorted(drivers.PRESETS),
        default="careful",
        help="nominal driver: careful, erratic (errors) or reckless (the strawman); default careful",
    )
    p.add_argument(
        "--preset",
        choices=sorted(perception.PRESETS),
        default="clean",
        help="perception the guard reads: clean (truth) or noisy; default clean",
    )
    p.add_argument("--record", metavar="F", default=None, help="also write the JSON record to F")
    p.add_argument("--no-guard", action="store_true", help="run only the unguarded agent")
    p.add_argument(
        "--guarded-only",
        action="store_true",
        help="run only the guarded agent (a parameter variant, say --params with R1's options, "
        "paired with another run's arms on the same seeds and episodes)",
    )
    p.add_argument(
        "--perception-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set one field of the perception preset (repeatable; LO,HI for a confidence range), "
        "e.g. light_confidence=1,1: an ablation, recorded in the settings",
    )
    p.add_argument("--json", action="store_true", help="print the full record as JSON")
    p.add_argument(
        "--plot", metavar="FILE.png", default=None, help="draw the guarded-vs-unguarded comparison"
    )
    p.add_argument(
        "--plot-episode",
        type=int,
        default=None,
        metavar="N",
        help="draw the timeline of guarded episode N (0-based) of the first seed: commands, bounds, "
        "binding rule, speeds and R1's track state over its steps",
    )
    p.add_argument(
        "--plot-out",
        type=Path,
        default=None,
        metavar="FIG",
        help="where --plot-episode draws (.png or .svg; default sim-SIMULATOR-episodeN.png)",
    )
    p.add_argument(
        "--trace-out",
        type=Path,
        default=None,
        metavar="F",
        help="stream every guarded step of the run to the trace F (.jsonl, .jsonl.gz or .parquet), "
        "the run's parameters to F.params.toml beside it (check F --params F.params.toml agrees on "
        "every record)",
    )
    add_profile_arguments(p)


def _check_trace_out(args: argparse.Namespace) -> None:
    """Refuse a bad --trace-out before the run."""
    from nsguard_ref.external.sim_trace import params_path
    from nsguard_ref.trace import TraceError, trace_format

    out: Path = args.trace_out
    if args.no_guard:
        raise UsageError("--trace-out: records the guarded steps; drop --no-guard")
    try:
        trace_format(out)
    except TraceError:
        raise UsageError(
            f"--trace-out: unknown trace format {out.name!r}; use a .jsonl, .jsonl.gz or .parquet name"
        ) from None
    if out.suffix.lower() == ".json" or out.name.lower().endswith(".json.gz"):
        raise UsageError(f"--trace-out: {out.name!r} would read back as a list of scenes; use .jsonl")
    others = {"--record": args.record, "--plot": args.plot, "--plot-out": args.plot_out}
    for option, value in others.items():
        if value is not None and Path(value).resolve() in (out.resolve(), params_path(out).resolve()):
            raise UsageError(f"--trace-out: {out} is also {option}'s file")
    if not out.parent.is_dir():
        raise UsageError(f"--trace-out: no such directory: {out.parent}")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="simulator", metavar="SIMULATOR", required=True)
    s = sub.add_parser("sumo", help="SUMO corridor: leader, red light, pedestrians, cut-in (headless)")
    _common(s, 30)
    h = sub.add_parser("highway", help="highway-env: highway-fast, merge, intersection (ContinuousAction)")
    _common(h, 30)
    h.add_argument(
        "--env",
        choices=["highway-fast", "merge", "intersection"],
        action="append",
        default=None,
        help="restrict to these environments (repeatable; default all three in turn)",
    )


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise UsageError(f"--episodes: must be >= 1, got {args.episodes}")
    if args.seeds < 1:
        raise UsageError(f"--seeds: must be >= 1, got {args.seeds}")
    if args.plot_episode is not None:
        if not 0 <= args.plot_episode < args.episodes:
            raise UsageError(f"--plot-episode: must be in 0..{args.episodes - 1}, got {args.plot_episode}")
        if args.no_guard:
            raise UsageError("--plot-episode: draws a guarded episode; drop --no-guard")
    elif args.plot_out is not None:
        raise UsageError("--plot-out: needs --plot-episode N")
    if args.no_guard and args.guarded_only:
        raise UsageError("--guarded-only: runs only the guarded agent; drop --no-guard")
    if args.trace_out is not None:
        _check_trace_out(args)
    base = load_params(args.profile, args.params)
    seeds = list(range(args.seed, args.seed + args.seeds))
    dp, pp = drivers.preset(args.driver), perception.preset(args.preset)
    pp, perception_overrides = perception.with_overrides(pp, args.perception_set)
    settings: dict[str, Any] = {
        "episodes": args.episodes,
        "seeds": seeds,
        "profile": base.profile,
        "guarded": not args.no_guard,
        "unguarded": not args.guarded_only,
        "r1_velocity_hold": base.r1_velocity_hold,
        "r1_throttle_block": base.r1_throttle_block,
        "driver": dp.to_dict(),
        "perception": pp.to_dict(),
    }
    if perception_overrides:
        settings["perception_overrides"] = perception_overrides
    results: list[EpisodeResult] = []
    recorder: EpisodeRecorder | None = None
    tracer: TraceRecorder | None = None

    def recorder_for(seed: int, params: Params) -> StepRecorder | None:
        nonlocal recorder, tracer
        if tracer is None and args.trace_out is not None:
            tracer = _open_trace(args.trace_out, params, _run_note(args))
        wanted: list[StepRecorder] = [] if tracer is None else [tracer]
        if args.plot_episode is not None and seed == seeds[0]:
            recorder = EpisodeRecorder(args.plot_episode, params.n_confirm)
            wanted.append(recorder)
        if len(wanted) > 1:
            return Recorders(wanted)
        return wanted[0] if wanted else None

    try:
        name, params = _run(args, base, seeds, dp, pp, settings, results, recorder_for)
    finally:
        if tracer is not None:
            tracer.close()
    if tracer is not None:
        print(
            f"wrote {tracer.path}: {tracer.count} records, the guarded steps of {tracer.episodes} "
            f"episodes; check it with: {check_command(tracer.path, params)}",
            file=sys.stderr,
        )
    title = (
        f"{name}, driver {dp.name}, perception {pp.name}, seeds {seeds[0]}..{seeds[-1]} x "
        f"{args.episodes} episodes, profile {base.profile}"
    )
    summary = benchmark_summary(results)
    record = {
        "simulator": args.simulator,
        "settings": settings,
        "summary": summary,
        "episodes": [json.loads(json.dumps(r.to_dict())) for r in results],
    }
    if args.plot:
        plot(results, args.plot, title)
        print(f"wrote {args.plot}", file=sys.stderr)
    if recorder is not None:
        out = args.plot_out or Path(f"sim-{args.simulator}-episode{recorder.episode}.png")
        _plot_episode(recorder, params, out, name, seeds[0], results)
    if args.record:
        with open(args.record, "w", encoding="utf-8") as fh:
            json.dump(record, fh, indent=1, sort_keys=True)
            fh.write("\n")
        print(f"wrote {args.record}", file=sys.stderr)
    if args.json:
        print_json(record)
    else:
        print(f"{title}\n\n{benchmark_table(summary)}")
    return 0


def _run_note(args: argparse.Namespace) -> str:
    """The run a trace's parameter file comes from, in words."""
    return (
        f"nsguard-ref sim {args.simulator}: profile {args.profile}"
        + (f" with {args.params}" if args.params else "")
        + f", seeds from {args.seed} x {args.seeds}, {args.episodes} episodes"
    )


def _open_trace(path: Path, params: Params, note: str) -> TraceRecorder:
    """The trace writer of --trace-out, and the run's parameters beside it."""
    try:
        tracer = TraceRecorder(path)
    except ImportError as exc:  # a .parquet name without pyarrow
        raise UsageError(f"--trace-out: {exc}") from None
    write_params(params_path(path), params, note)
    return tracer


def _run(
    args: argparse.Namespace,
    base: Params,
    seeds: list[int],
    dp: drivers.DriverPreset,
    pp: perception.PerceptionPreset,
    settings: dict[str, Any],
    results: list[EpisodeResult],
    recorder_for: Callable[[int, Params], StepRecorder | None],
) -> tuple[str, Params]:
    """Run every seed's episodes into ``results``; the simulator's name and parameters."""
    run: Callable[..., list[EpisodeResult]]
    if args.simulator == "sumo":
        from nsguard_ref.external import sumo

        params = sumo.sumo_params(base)
        settings.update(step_s=params.dt_s, scenarios=list(sumo.SCENARIOS))
        run, name = sumo.run, "SUMO corridor"
    else:
        from nsguard_ref.external import highway

        params = highway.highway_params(base)
        envs = tuple(args.env) if args.env else highway.ENVS
        settings.update(policy_hz=highway.POLICY_HZ, envs=list(envs))
        run, name = functools.partial(highway.run, envs=envs), "highway-env"
    for seed in seeds:
        results += run(
            args.episodes,
            seed,
            params=params,
            progress=print_progress,
            guard_factory=None if args.no_guard else (lambda: Guard(params=params)),
            unguarded=not args.guarded_only,
            driver=dp,
            perception=pp,
            recorder=recorder_for(seed, params),
        )
    return name, params


def _plot_episode(
    recorder: EpisodeRecorder, params: Params, out: Path, name: str, seed: int, results: list[EpisodeResult]
) -> None:
    """Draw the recorded episode's timeline (the reference guard, with the run's parameters, over
    the scenes the run's guard read) to ``out``."""
    from nsguard_ref.plot.drawing.timeline import draw_timeline
    from nsguard_ref.plot.timeline import figure_data, timeline

    res = next(r for r in results if r.guarded and r.seed == seed and r.episode == recorder.episode)
    title = (
        f"{name}: {res.scenario}, seed {seed}, guarded episode {recorder.episode} "
        f"({len(recorder.steps)} steps)"
    )
    tl = timeline(Guard(params=params), recorder.steps, title)
    draw_timeline(tl, out, metadata=figure_data(tl))
    bound = sum(1 for b in tl.binding if b)
    print(
        f"wrote {out}: episode {recorder.episode}, {len(tl.steps)} steps, {bound} with a binding rule",
        file=sys.stderr,
    )

r"""Benchmarks: the DESIGN.md §10 figures, each with its baseline, measured in one run.

Figures (targets from DESIGN.md §10, tightened for campaign-scale checking; a target is printed with whether
this run met it, never asserted):

``reference_step``
    Median latency of :meth:`nsguard_ref.guard.Guard.step` (all rules, the exact projection and
    its rational certificate) over at least 1,000 varied scenes. Baseline: ``adrss_check``.
    Target: <= 150 µs median, on the way to at most one ad-rss call (ratio <= 1).
``adrss_check``
    Median latency of one ``ad_rss.rss.core.RssCheck.calculateProperResponse`` call (PyPI
    ``ad-rss``) on a minimal same-direction world: the ego following one vehicle on a straight
    lane, R1's dynamics (:func:`nsguard_ref.external.adrss.reduction`). Only the call is timed;
    its bool result is checked.
``clamp_floor``
    The physical floor: steps/s of the bare closed-form clamp
    :math:`u^\star = \min(u_0, g_\text{coll}, g_\text{speed}, g_\text{red}, g_\text{ped})`,
    :math:`s^\star = \operatorname{clip}(s_0, -g_\text{lat}, g_\text{lat})` over the same batch with
    the bounds given.
``fast_guard``
    Steps/s of :meth:`nsguard_ref.fast.FastGuard.step_batch` (all five rules and the projection)
    on a pre-packed batch (the workload of :func:`synthetic_batch`), its chunks on the CPUs this
    process may use (the guard's default ``threads``; the figure says how many, and gives the
    one-thread figure beside it). Baseline: ``clamp_floor`` (one thread). Target: >= 2,000,000
    steps/s.
``c_guard``
    Steps/s of the C guard (:mod:`nsguard_ref.cguard`, compiled with the system ``cc``) on the
    same workload: its own timing of the steps alone (``bench`` op of its driver, 2,000 scenes
    round-robin, each from the empty state). Baseline: ``clamp_floor``.
``c_guard_protocol``
    Steps/s of the C guard end to end through the conformance protocol (JSON out, parse, step,
    JSON back, pipelined as ``nsguard-ref conform`` sends them). Baseline: ``fast_guard``.
``pack``
    Scenes/s of :func:`nsguard_ref.fast.pack` (``Scene`` objects to arrays), for callers that
    hold scenes rather than arrays.
``check``, ``check_parquet``
    Records/s of ``nsguard-ref check`` (``--engine fast --jobs 2``, a subprocess) on a generated
    1,000,000-step trace whose outputs are the fast guard's, as JSON Lines and as Parquet (the
    same records). Baseline: ``clamp_floor``. Targets: <= 60 s (JSON Lines), <= 20 s (Parquet).
``check_memory``
    The largest peak resident set of the checks' processes (main and workers). Target: <= 300 MiB
    per process, flat in the trace length.
``import_time``, ``cli_help``, ``import_runtime``
    A fresh interpreter's ``import nsguard_ref`` and ``nsguard-ref --help`` (target <= 1 s each),
    and ``import nsguard_ref.oracle`` (the checking runtime; no target).
``prove``
    Wall time of the whole proof catalogue (:func:`nsguard_ref.obligations.run` over every
    obligation and profile). Target: <= 60 s.

Timings are medians (latencies) or the best of several repeats (throughputs) with
:func:`time.perf_counter`; the machine's load average is reported with the results, since a
shared machine slows every figure.
"""

from __future__ import annotations

import os
import platform
import statistics
from dataclasses import replace
from typing import TextIO

import numpy as np

from nsguard_ref.bench.check import check_throughput
from nsguard_ref.bench.measure import (
    adrss_call_latency_s,
    c_guard_figures,
    clamp_floor_steps_per_s,
    fast_steps_per_s,
    pack_scenes_per_s,
    prove_time,
    reference_step_latency_s,
    startup_figures,
)
from nsguard_ref.bench.report import BenchReport, Figure, judge, load_report, ratio_or_none
from nsguard_ref.bench.workload import synthetic_batch
from nsguard_ref.external import ExternalError, ExternalUnavailable
from nsguard_ref.fast import FastGuard
from nsguard_ref.guard import Guard
from nsguard_ref.params import load_params

__all__ = [
    "BenchReport",
    "Figure",
    "adrss_call_latency_s",
    "c_guard_figures",
    "check_throughput",
    "clamp_floor_steps_per_s",
    "fast_steps_per_s",
    "judge",
    "pack_scenes_per_s",
    "prove_time",
    "reference_step_latency_s",
    "run_bench",
    "startup_figures",
    "synthetic_batch",
]


def run_bench(
    *,
    quick: bool = False,
    profile: str = "paper",
    seed: int = 0,
    progress: TextIO | None = None,
) -> BenchReport:
    """Measure every figure in one run (see the module docstring).

    Parameters
    ----------
    quick
        Smaller samples: 200,000 lanes for the fast guard, a 20,000-step trace for ``check``, no
        proof catalogue (the reference and ad-rss samples stay at 1,000).
    profile
        The parameter profile of every guard.
    seed
        Seed of the generated workload.
    progress
        Where to print one line per figure as it is measured (``None``: silent).
    """

    def say(msg: str) -> None:
        if progress is not None:
            print(msg, file=progress, flush=True)

    env = {
        "cpus": os.cpu_count(),
        "load_start": load_report(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "profile": profile,
        "quick": quick,
    }
    params = load_params(profile)
    figures: list[Figure] = []

    n_ref = 1000
    ref_batch = synthetic_batch(seed + 1, n_ref)
    ref_scenes = [ref_batch.scene(i) for i in range(n_ref)]
    say(f"reference guard: stepping {n_ref} scenes ...")
    ref = reference_step_latency_s(Guard(params=params), ref_scenes)
    ref_us = statistics.median(ref) * 1e6

    say("ad-rss: RssCheck calls ...")
    adrss_us: float | None = None
    adrss_note: str | None = None
    try:
        adrss_us = statistics.median(adrss_call_latency_s(params, 1000)) * 1e6
    except ExternalUnavailable as exc:
        adrss_note = f"unavailable: {exc}"
    except ExternalError as exc:
        adrss_note = f"unavailable: {exc}"
    figures.append(
        Figure(
            "reference_step",
            "reference guard step",
            ref_us,
            "µs",
            detail=f"median over {len(ref)} varied scenes (rules + exact projection + certificate)",
            baseline="adrss_check",
            ratio=ratio_or_none(ref_us, adrss_us),
            target="<= 150 µs median (on the way to <= 1 ad-rss call, ratio <= 1)",
            extra={"p90_us": float(np.percentile(ref, 90) * 1e6)},
        )
    )
    figures[-1] = judge(figures[-1], at_most=150.0)
    figures.append(
        Figure(
            "adrss_check",
            "ad-rss RssCheck call",
            adrss_us,
            "µs",
            detail="median over 1000 calculateProperResponse calls, one same-direction constellation",
            note=adrss_note,
        )
    )

    n_fast = 200_000 if quick else 1_000_000
    say(f"fast guard: generating {n_fast:,} scenes ...")
    batch = synthetic_batch(seed, n_fast)
    fast = FastGuard(params)
    say("fast guard: stepping ...")
    fast_sps = fast_steps_per_s(fast, batch, repeats=3 if quick else 5)
    one_sps = fast_sps
    if fast.threads > 1:
        one_sps = fast_steps_per_s(FastGuard(params, threads=1), batch, repeats=3)
    decision, _ = fast.step_batch(batch)
    clamp_sps = clamp_floor_steps_per_s(batch, decision.bounds)
    figures.append(
        Figure(
            "clamp_floor",
            "closed-form clamp (floor)",
            clamp_sps,
            "steps/s",
            detail=f"bare numpy clamp of {n_fast:,} proposals to given bounds (best of 7)",
        )
    )
    figures.append(
        Figure(
            "fast_guard",
            "fast guard (batched; R1 and the clamp compiled)",
            fast_sps,
            "steps/s",
            detail=f"step_batch on {n_fast:,} pre-packed scenes, all rules + projection (best of "
            f"{3 if quick else 5}), chunks of {fast.chunk_lanes} on {fast.threads} thread(s)",
            baseline="clamp_floor",
            ratio=ratio_or_none(fast_sps, clamp_sps),
            target=">= 2,000,000 steps/s",
            extra={
                "us_per_step": 1e6 / fast_sps,
                "intervened_fraction": float(decision.intervened.mean()),
                "threads": fast.threads,
                "one_thread_steps_per_s": one_sps,
            },
        )
    )
    figures[-1] = judge(figures[-1], at_least=2_000_000.0)
    say("C guard: build and step ...")
    figures.extend(c_guard_figures(params, batch, clamp_sps, fast_sps))
    n_pack = 20_000
    say(f"pack: {n_pack:,} scenes ...")
    pack_scenes = [batch.scene(i) for i in range(n_pack)]
    pack_sps = pack_scenes_per_s(pack_scenes)
    figures.append(
        Figure(
            "pack",
            "pack (Scene objects -> arrays)",
            pack_sps,
            "scenes/s",
            detail=f"{n_pack:,} scenes (best of 3)",
            baseline="fast_guard",
            ratio=ratio_or_none(pack_sps, fast_sps),
        )
    )

    n_check = 20_000 if quick else 1_000_000
    say(f"check: {n_check:,}-step trace ...")
    for chk in check_throughput(n_check, profile=profile, steps_per_episode=1000 if not quick else 500):
        if chk.unit == "records/s" and chk.value is not None:
            chk = replace(chk, baseline="clamp_floor", ratio=ratio_or_none(chk.value, clamp_sps))
        figures.append(chk)
    say("start-up: import and --help ...")
    figures.extend(startup_figures())

    if quick:
        figures.append(Figure("prove", "proof catalogue", None, "s", note="not measured (--quick)"))
    else:
        say("prove: the whole catalogue ...")
        figures.append(judge(prove_time(), at_most=60.0))
    env["load_end"] = load_report()
    return BenchReport(figures, env)

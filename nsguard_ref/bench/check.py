"""The bench's check throughput: a generated trace (JSON Lines and Parquet) through
``nsguard-ref check --engine fast --jobs 2`` in a subprocess, with its memory."""

from __future__ import annotations

import importlib
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from nsguard_ref.bench.report import NOT_MEASURED_MODULE, Figure, judge
from nsguard_ref.bench.workload import synthetic_batch
from nsguard_ref.fast import LIGHT_ABSENT, FastGuard, SceneBatch
from nsguard_ref.scene import DETECTION_CLASSES, SCHEMA_ID, TRAFFIC_LIGHT_STATES


def _write_trace(
    fh: TextIO,
    batch: SceneBatch,
    u: np.ndarray,
    s: np.ndarray,
    steps_per_episode: int,
    offset: int = 0,
    also: Any = None,
) -> int:
    """Append the lanes of ``batch`` to a JSON Lines trace as records ``offset``, ``offset + 1``, ….

    Record ``n`` is step ``n % steps_per_episode`` of episode ``e{n // steps_per_episode}``; its
    output is ``(u[i], s[i])``. The layout is that of ``spec/trace.schema.json`` (the check reports
    any record it cannot read as ``invalid``).
    """
    cols = {
        name: getattr(batch, name).tolist()
        for name in (
            "ego_speed_mps",
            "wheelbase_m",
            "proposal_u",
            "proposal_s",
            "waypoints_x_m",
            "waypoints_y_m",
            "waypoints_mask",
            "det_x_m",
            "det_y_m",
            "det_class",
            "det_confidence",
            "det_length_m",
            "det_width_m",
            "det_vx_mps",
            "det_vy_mps",
            "det_mask",
            "radar_x_m",
            "radar_y_m",
            "radar_radial_mps",
            "radar_mask",
            "light_state",
            "light_stop_line_m",
            "light_confidence_bev",
            "light_confidence_detector",
            "speed_limit_mps",
        )
    }
    out_u, out_s = u.tolist(), s.tolist()
    isnan = math.isnan
    for i in range(batch.size):
        ego: dict[str, Any] = {"speed_mps": cols["ego_speed_mps"][i]}
        if not isnan(cols["wheelbase_m"][i]):
            ego["wheelbase_m"] = cols["wheelbase_m"][i]
        wm = cols["waypoints_mask"][i]
        wx, wy = cols["waypoints_x_m"][i], cols["waypoints_y_m"][i]
        dets = []
        for j, on in enumerate(cols["det_mask"][i]):
            if not on:
                continue
            d: dict[str, Any] = {
                "x_m": cols["det_x_m"][i][j],
                "y_m": cols["det_y_m"][i][j],
                "class": DETECTION_CLASSES[cols["det_class"][i][j]],
                "confidence": cols["det_confidence"][i][j],
                "length_m": cols["det_length_m"][i][j],
                "width_m": cols["det_width_m"][i][j],
            }
            if not isnan(cols["det_vx_mps"][i][j]):
                d["vx_mps"] = cols["det_vx_mps"][i][j]
                d["vy_mps"] = cols["det_vy_mps"][i][j]
            dets.append(d)
        radar = [
            {
                "x_m": cols["radar_x_m"][i][j],
                "y_m": cols["radar_y_m"][i][j],
                "radial_velocity_mps": cols["radar_radial_mps"][i][j],
            }
            for j, on in enumerate(cols["radar_mask"][i])
            if on
        ]
        scene: dict[str, Any] = {
            "schema": SCHEMA_ID,
            "ego": ego,
            "proposal": {"u": cols["proposal_u"][i], "s": cols["proposal_s"][i]},
            "waypoints": [[wx[j], wy[j]] for j, on in enumerate(wm) if on],
            "detections": dets,
            "radar": radar,
            "episode": f"e{(offset + i) // steps_per_episode}",
            "step": (offset + i) % steps_per_episode,
        }
        if cols["light_state"][i] != LIGHT_ABSENT:
            tl: dict[str, Any] = {
                "state": TRAFFIC_LIGHT_STATES[cols["light_state"][i]],
                "stop_line_m": cols["light_stop_line_m"][i],
            }
            for key, name in (
                ("confidence_bev", "light_confidence_bev"),
                ("confidence_detector", "light_confidence_detector"),
            ):
                if not isnan(cols[name][i]):
                    tl[key] = cols[name][i]
            scene["traffic_light"] = tl
        if not isnan(cols["speed_limit_mps"][i]):
            scene["speed_limit_mps"] = cols["speed_limit_mps"][i]
        rec = {"scene": scene, "output": {"u": out_u[i], "s": out_s[i]}}
        fh.write(json.dumps(rec, separators=(",", ":"), allow_nan=False))
        fh.write("\n")
        if also is not None:  # the same record into a second trace (a TraceWriter)
            also.write_dict(rec)
    return batch.size


def check_throughput(
    n_steps: int = 1_000_000,
    *,
    profile: str = "paper",
    engine: str = "fast",
    jobs: int = 2,
    steps_per_episode: int = 1000,
    workdir: str | os.PathLike[str] | None = None,
    seed: int = 7,
    formats: Sequence[str] = ("jsonl", "parquet"),
) -> list[Figure]:
    """Records/s of ``nsguard-ref check`` on a generated ``n_steps``-step trace, per format, and
    the largest process's peak memory.

    The trace holds :func:`synthetic_batch` scenes in episodes of ``steps_per_episode`` steps with
    the fast guard's commands (R1 state threaded per episode) as the candidate's outputs, so every
    record should agree; it is written once as JSON Lines and (when asked, and pyarrow is there)
    as Parquet with the same records. Each check runs as a subprocess
    (``python -m nsguard_ref check TRACE --engine ENGINE --jobs JOBS --json``), timed from outside;
    its peak memory is the largest of the main process's and the workers' maximum resident sets,
    as the check reports them. Figures: ``check`` (JSON Lines), ``check_parquet``,
    ``check_memory`` (the largest over both runs).
    """
    if importlib.util.find_spec("nsguard_ref.oracle") is None:
        label = "check throughput (JSON Lines)"
        return [Figure("check", label, None, "records/s", note=NOT_MEASURED_MODULE)]
    want_parquet = "parquet" in formats and importlib.util.find_spec("pyarrow") is not None
    figures: list[Figure] = []
    peaks: list[float] = []
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        path = Path(tmp) / "bench-trace.jsonl"
        ppath = Path(tmp) / "bench-trace.parquet"
        guard = FastGuard(profile)
        t0 = time.perf_counter()
        written = 0
        chunk = steps_per_episode * max(1, 100_000 // steps_per_episode)
        writer = None
        if want_parquet:
            from nsguard_ref.trace import TraceWriter

            writer = TraceWriter(ppath)
        with path.open("w", encoding="utf-8") as fh:
            for lo in range(0, n_steps, chunk):
                batch = synthetic_batch(seed + lo, min(chunk, n_steps - lo))
                u, s = np.empty(batch.size), np.empty(batch.size)
                for e in range(0, batch.size, steps_per_episode):  # outputs with the R1 state threaded
                    sl = slice(e, min(batch.size, e + steps_per_episode))
                    d, _ = guard.run_episode(batch.take(sl))
                    u[sl], s[sl] = d.u, d.s
                written += _write_trace(fh, batch, u, s, steps_per_episode, lo, writer)
        if writer is not None:
            writer.close()
        gen_s = time.perf_counter() - t0
        runs = [("jsonl", path, "check", "check throughput (JSON Lines)", 60.0)]
        if want_parquet:
            runs.append(("parquet", ppath, "check_parquet", "check throughput (Parquet)", 20.0))
        elif "parquet" in formats:
            label = "check throughput (Parquet)"
            figures.append(Figure("check_parquet", label, None, "records/s", note="unavailable: pyarrow"))
        for fmt, trace, key, label, seconds in runs:
            fig, peak = _run_check(trace, key, label, engine, jobs, profile, Path(tmp) / "worst")
            fig.extra.update(trace_steps=written, trace_generation_s=gen_s)
            rate = 1_000_000 / seconds
            fig = replace(
                fig,
                detail=f"`check --engine {engine} --jobs {jobs}` on a {written:,}-step {fmt} trace "
                f"({steps_per_episode} steps per episode), {fig.detail}",
                target=f"1,000,000 steps in <= {seconds:g} s (>= {rate:,.0f} records/s)",
            )
            figures.append(judge(fig, at_least=rate))
            if peak is not None:
                peaks.append(peak)
    figures.append(
        judge(
            Figure(
                "check_memory",
                "check peak memory (largest process)",
                max(peaks) if peaks else None,
                "MiB",
                detail="largest maximum resident set of the check's main process and workers, over the "
                "runs above",
                target="<= 300 MiB per process, flat in the trace length",
                note=None if peaks else "not measured: no check ran",
            ),
            at_most=300.0,
        )
    )
    return figures


def _run_check(
    trace: Path, key: str, label: str, engine: str, jobs: int, profile: str, worst: Path
) -> tuple[Figure, float | None]:
    cmd = [
        sys.executable,
        "-m",
        "nsguard_ref",
        "check",
        str(trace),
        "--engine",
        engine,
        "--jobs",
        str(jobs),
        "--json",
        "--worst-dir",
        str(worst),
        "--profile",
        profile,
    ]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    # CPU seconds of the check and its workers: on a shared machine, wall time also measures the load.
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    try:
        report = json.loads(proc.stdout)
    except json.JSONDecodeError:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
        note = f"not measured: check failed ({' | '.join(tail)})"
        return Figure(key, label, None, "records/s", note=note), None
    records = int(report.get("records", 0))
    rss = report.get("peak_rss_mib") or {}
    peak = max([float(v) for v in rss.values() if isinstance(v, int | float)], default=None)
    extra: dict[str, Any] = {"check_wall_s": wall, "check_cpu_s": cpu, "peak_rss_mib": rss}
    classes = _find_classes(report)
    if classes is not None:
        extra["classes"] = classes
    stats = report.get("engine_stats")
    if isinstance(stats, dict):
        extra["engine_stats"] = stats
    detail = f"exit code {proc.returncode}"
    return Figure(key, label, records / wall, "records/s", detail=detail, extra=extra), peak


def _find_classes(report: Any) -> dict[str, int] | None:
    if isinstance(report, dict):
        for key in ("classes", "counts"):
            val = report.get(key)
            if isinstance(val, dict) and all(isinstance(v, int) for v in val.values()):
                return {str(k): int(v) for k, v in val.items()}
        for val in report.values():
            found = _find_classes(val)
            if found is not None:
                return found
    return None

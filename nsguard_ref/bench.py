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
    on a pre-packed batch (the workload of :func:`synthetic_batch`). Baseline: ``clamp_floor``.
    Target: >= 2,000,000 steps/s.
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

import importlib
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Final, TextIO

import numpy as np

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import NsguardError
from nsguard_ref.external import ExternalError, ExternalUnavailable
from nsguard_ref.fast import LIGHT_ABSENT, FastGuard, SceneBatch, pack
from nsguard_ref.guard import Guard
from nsguard_ref.params import Params, load_params
from nsguard_ref.scene import DETECTION_CLASSES, SCHEMA_ID, TRAFFIC_LIGHT_STATES, Scene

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

NOT_MEASURED_MODULE: Final = "not measured (module missing)"


# ----------------------------------------------------------------------------- the workload


def synthetic_batch(
    seed: int,
    size: int,
    *,
    max_waypoints: int = 8,
    max_detections: int = 4,
    max_radar: int = 4,
) -> SceneBatch:
    """A seeded batch of varied urban scenes, generated directly as arrays.

    Each lane: ego speed 0–30 m/s (5 % standing), a curving path of 1..``max_waypoints`` points
    (20 % with a lateral excursion of 1–3 m over four points: bypass intent), up to
    ``max_detections`` detections (60 % near the path, 40 % anywhere within ±20 m; every class;
    confidence uniform; half with a velocity), up to ``max_radar`` returns (half near a detection,
    half near the path), a traffic light in half the lanes (every state, stop line −5..80 m,
    confidences sometimes absent), a speed limit in half, a wheelbase override in a fifth. 10 % of
    the proposals sit on a corner of u (−1, 0, 1).

    Parameters
    ----------
    seed
        Seed of :func:`numpy.random.default_rng`: the same seed gives the same batch.
    size
        Number of lanes (scenes).
    max_waypoints, max_detections, max_radar
        Padded widths T, K, R.

    Returns
    -------
    SceneBatch
        Valid by construction (the constructor validates it).
    """
    rng = np.random.default_rng(seed)
    b, t, k, r = size, max_waypoints, max_detections, max_radar
    speed = rng.uniform(0.0, 30.0, b)
    speed[rng.random(b) < 0.05] = 0.0
    wheelbase = np.where(rng.random(b) < 0.2, rng.uniform(1.0, 5.0, b), np.nan)
    pu = rng.uniform(-1.0, 1.0, b)
    ps = rng.uniform(-1.0, 1.0, b)
    corner = rng.random(b) < 0.1
    pu[corner] = rng.choice(np.array([-1.0, 0.0, 1.0]), int(corner.sum()))
    n_wp = rng.integers(1, t + 1, b)
    wmask = np.arange(t)[None, :] < n_wp[:, None]
    wx = np.cumsum(rng.uniform(1.5, 6.0, (b, t)), axis=1)
    curve = rng.uniform(-0.03, 0.03, b)
    wy = curve[:, None] * wx * wx
    excursion = rng.random(b) < 0.2
    offset = rng.choice(np.array([-1.0, 1.0]), b) * rng.uniform(1.0, 3.0, b)
    start = rng.integers(0, t, b)
    cols = np.arange(t)[None, :]
    run = (cols >= start[:, None]) & (cols < start[:, None] + 4)
    wy = wy + np.where(excursion[:, None] & run, offset[:, None], 0.0)
    n_det = rng.integers(0, k + 1, b)
    dmask = np.arange(k)[None, :] < n_det[:, None]
    near = rng.random((b, k)) < 0.6
    dx = np.where(near, rng.uniform(-5.0, 60.0, (b, k)), rng.uniform(-50.0, 150.0, (b, k)))
    dy = np.where(
        near, curve[:, None] * dx * dx + rng.normal(0.0, 1.5, (b, k)), rng.uniform(-20.0, 20.0, (b, k))
    )
    has_v = rng.random((b, k)) < 0.5
    n_rad = rng.integers(0, r + 1, b)
    rmask = np.arange(r)[None, :] < n_rad[:, None]
    on_det = (rng.random((b, r)) < 0.5) & (k > 0)
    src = rng.integers(0, max(k, 1), (b, r))
    lanes = np.arange(b)[:, None]
    rx_free = rng.uniform(-10.0, 80.0, (b, r))
    rx_det = dx[lanes, src] if k else np.zeros((b, r))
    ry_det = dy[lanes, src] if k else np.zeros((b, r))
    rx = np.where(on_det, rx_det + rng.normal(0.0, 1.0, (b, r)), rx_free)
    ry = np.where(
        on_det,
        ry_det + rng.normal(0.0, 1.0, (b, r)),
        curve[:, None] * rx_free * rx_free + rng.normal(0.0, 2.0, (b, r)),
    )
    light = np.where(rng.random(b) < 0.5, LIGHT_ABSENT, rng.integers(0, len(TRAFFIC_LIGHT_STATES), b))
    return SceneBatch(
        ego_speed_mps=speed,
        wheelbase_m=wheelbase,
        proposal_u=pu,
        proposal_s=ps,
        waypoints_x_m=np.where(wmask, wx, 0.0),
        waypoints_y_m=np.where(wmask, wy, 0.0),
        waypoints_mask=wmask,
        det_x_m=dx,
        det_y_m=dy,
        det_class=rng.integers(0, len(DETECTION_CLASSES), (b, k)),
        det_confidence=rng.uniform(0.0, 1.0, (b, k)),
        det_length_m=rng.uniform(0.3, 6.0, (b, k)),
        det_width_m=rng.uniform(0.3, 2.5, (b, k)),
        det_vx_mps=np.where(has_v, rng.normal(0.0, 5.0, (b, k)), np.nan),
        det_vy_mps=np.where(has_v, rng.normal(0.0, 2.0, (b, k)), np.nan),
        det_mask=dmask,
        radar_x_m=rx,
        radar_y_m=ry,
        radar_radial_mps=rng.normal(-5.0, 8.0, (b, r)),
        radar_mask=rmask,
        light_state=light,
        light_stop_line_m=rng.uniform(-5.0, 80.0, b),
        light_confidence_bev=np.where(rng.random(b) < 0.3, np.nan, rng.uniform(0.0, 1.0, b)),
        light_confidence_detector=np.where(rng.random(b) < 0.3, np.nan, rng.uniform(0.0, 1.0, b)),
        speed_limit_mps=np.where(rng.random(b) < 0.5, np.nan, rng.uniform(5.0, 30.0, b)),
    )


# ----------------------------------------------------------------------------- figures


@dataclass(frozen=True)
class Figure:
    """One measured figure with its baseline.

    Attributes
    ----------
    key, label
        Machine and human names (``reference_step``, "reference guard step").
    value
        The measurement in ``unit``; ``None`` when not measured (``note`` says why).
    unit
        ``"µs"``, ``"steps/s"``, ``"records/s"``, ``"s"`` …
    detail
        How it was measured (sample size, workload).
    baseline, ratio
        The figure it is compared with, and ``value / baseline.value`` in the same run.
    target
        The target (DESIGN.md §10, tightened), for the reader (never asserted).
    met
        Whether this run's value meets the target (``None``: no target, or not measured).
    extra
        Further numbers (e.g. peak memory, obligation counts).
    note
        ``"unavailable: …"`` / ``"not measured …"`` when ``value`` is ``None``.
    """

    key: str
    label: str
    value: float | None
    unit: str
    detail: str = ""
    baseline: str | None = None
    ratio: float | None = None
    target: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    note: str | None = None
    met: bool | None = None


def judge(fig: Figure, *, at_most: float | None = None, at_least: float | None = None) -> Figure:
    """``fig`` with :attr:`Figure.met` set: its value (or, for a ``ratio`` target, ratio) against
    the limit. A figure not measured stays ``met = None``."""
    if fig.value is None:
        return fig
    ok = (at_most is None or fig.value <= at_most) and (at_least is None or fig.value >= at_least)
    return replace(fig, met=ok)


@dataclass
class BenchReport:
    """Every figure of one run, with the machine they were measured on."""

    figures: list[Figure]
    environment: dict[str, Any]

    def figure(self, key: str) -> Figure:
        for f in self.figures:
            if f.key == key:
                return f
        raise KeyError(key)

    def to_dict(self) -> dict[str, Any]:
        judged = [f for f in self.figures if f.met is not None]
        return {
            "environment": self.environment,
            "figures": [asdict(f) for f in self.figures],
            "targets": {
                "met": [f.key for f in judged if f.met],
                "not_met": [f.key for f in judged if not f.met],
            },
        }

    def to_text(self) -> str:
        rows = [("figure", "value", "baseline", "ratio", "target", "met")]
        for f in self.figures:
            value = _fmt(f.value, f.unit) if f.value is not None else (f.note or "not measured")
            base = "" if f.baseline is None else f.baseline
            ratio = "" if f.ratio is None else f"{f.ratio:.3g}"
            met = "" if f.met is None else ("yes" if f.met else "NO")
            rows.append((f.label, value, base, ratio, f.target or "", met))
        widths = [max(len(r[i]) for r in rows) for i in range(6)]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        lines.append("")
        for f in self.figures:
            bits = [f.detail] if f.detail else []
            bits += [f"{k} = {_fmt_extra(v)}" for k, v in f.extra.items()]
            if bits:
                lines.append(f"{f.label}: " + "; ".join(bits))
        judged = [f for f in self.figures if f.met is not None]
        if judged:
            hit = [f.key for f in judged if f.met]
            missed = [f.key for f in judged if not f.met]
            lines.append(
                f"targets met: {len(hit)} of {len(judged)}"
                + (f" (not met: {', '.join(missed)})" if missed else "")
            )
        env = self.environment
        lines.append(
            f"machine: {env['cpus']} CPUs, load average {env['load_start']} at start, "
            f"{env['load_end']} at end; python {env['python']}, numpy {env['numpy']}"
        )
        return "\n".join(lines)


def _fmt(value: float, unit: str) -> str:
    if unit in ("steps/s", "records/s", "scenes/s"):
        return f"{value:,.0f} {unit}"
    if unit == "µs":
        return f"{value:.1f} µs"
    return f"{value:.3g} {unit}"


def _fmt_extra(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0.0 else a / b


def _load() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def _best_of(fn: Callable[[], Any], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


# ----------------------------------------------------------------------------- measurements


def reference_step_latency_s(guard: Guard, scenes: Sequence[Scene]) -> list[float]:
    """Wall time of ``guard.step`` on each scene (fresh state each time), seconds.

    Every step must succeed (status ``ok``); a fail-safe step is not a valid latency sample.
    """
    for sc in scenes[:20]:  # warm-up: first solver construction, caches
        guard.step(sc)
    out: list[float] = []
    for sc in scenes:
        t0 = time.perf_counter()
        d, _ = guard.step(sc)
        out.append(time.perf_counter() - t0)
        if d.status != "ok":
            raise NsguardError(f"bench: reference step returned {d.status}: {d.reason}")
    return out


def _import_ad_rss() -> Any:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a duplicate Boost converter notice
            return importlib.import_module("ad_rss")
    except ImportError as exc:
        raise ExternalUnavailable("ad-rss (import ad_rss)", "ad-rss>=5.0") from exc


def adrss_call_latency_s(params: Params, calls: int = 1000, seed: int = 0) -> list[float]:
    """Wall time of ``RssCheck.calculateProperResponse`` on a minimal same-direction world, seconds.

    The world: one straight lane (100 m), the ego behind one other vehicle, both on the lane, with
    the dynamics of :func:`nsguard_ref.external.adrss.reduction` (decelerations negative, as
    ad-rss expects). Speeds (0–30 m/s) and the gap (1–60 m) vary per call; the world model is
    built before each call and only the call is timed; ad-rss's own logging is switched off
    (``setLogLevel("off")``), as it would be in a deployed checker. Every call must return ``True``.

    Raises
    ------
    ExternalUnavailable
        If ``ad-rss`` is not installed.
    ExternalError
        If ad-rss refuses the world (the call returned ``False``).
    """
    from nsguard_ref.external.adrss import reduction

    lib = _import_ad_rss()
    phys, world, core, state = lib.physics, lib.rss.world, lib.rss.core, lib.rss.state
    ego_dyn, obs_dyn = reduction(params)

    def dynamics(d: Any) -> Any:
        out = world.RssDynamics()
        lon = out.alpha_lon
        lon.accel_max = phys.Acceleration(float(d.accel_max_mps2))
        lon.brake_max = phys.Acceleration(-float(d.brake_max_mps2))
        lon.brake_min = phys.Acceleration(-float(d.brake_min_mps2))
        lon.brake_min_correct = phys.Acceleration(-float(d.brake_min_correct_mps2))
        out.alpha_lat.accel_max = phys.Acceleration(0.2)
        out.alpha_lat.brake_min = phys.Acceleration(-0.8)
        out.lateral_fluctuation_margin = phys.Distance(0.0)
        out.response_time = phys.Duration(float(d.response_time_s))
        out.max_speed_on_acceleration = phys.Speed(100.0)
        out.min_longitudinal_safety_distance = phys.Distance(0.0)
        u = out.unstructured_settings
        u.pedestrian_turning_radius = phys.Distance(2.0)
        u.drive_away_max_angle = phys.Angle(2.4)
        u.vehicle_yaw_rate_change = phys.AngularAcceleration(0.3)
        u.vehicle_min_radius = phys.Distance(3.5)
        u.vehicle_trajectory_calculation_step = phys.Duration(0.2)
        return out

    lane_m = 100.0

    def vehicle(oid: int, kind: Any, front_m: float, speed_mps: float) -> Any:
        o = world.Object()
        o.object_id = oid
        o.object_type = kind
        region = world.OccupiedRegion()
        region.segment_id = 1
        region.lon_range.minimum = phys.ParametricValue((front_m - 4.0) / lane_m)
        region.lon_range.maximum = phys.ParametricValue(front_m / lane_m)
        region.lat_range.minimum = phys.ParametricValue(0.3)
        region.lat_range.maximum = phys.ParametricValue(0.7)
        o.occupied_regions.append(region)
        v = phys.Speed(speed_mps)
        o.velocity.speed_lon_min, o.velocity.speed_lon_max = v, v
        o.velocity.speed_lat_min, o.velocity.speed_lat_max = phys.Speed(0.0), phys.Speed(0.0)
        s = o.state
        s.yaw, s.yaw_rate, s.steering_angle = phys.Angle(0.0), phys.AngularVelocity(0.0), phys.Angle(0.0)
        s.dimension.length, s.dimension.width = phys.Distance(4.0), phys.Distance(1.8)
        s.center_point.x, s.center_point.y = phys.Distance(front_m - 2.0), phys.Distance(0.0)
        s.speed_range.minimum, s.speed_range.maximum = v, v
        return o

    ego_rss, obs_rss = dynamics(ego_dyn), dynamics(obs_dyn)
    # ad-rss logs every dangerous constellation at "info"; formatting those lines is not the check.
    core.setLogLevel("off")
    rng = np.random.default_rng(seed)
    check = core.RssCheck()
    out: list[float] = []
    for i in range(calls + 20):
        v_ego, v_obs = (float(x) for x in rng.uniform(0.0, 30.0, 2))
        gap = float(rng.uniform(1.0, 60.0))
        wm = world.WorldModel()
        wm.time_index = i + 1
        wm.default_ego_vehicle_rss_dynamics = ego_rss
        c = world.Constellation()
        c.constellation_type = world.ConstellationType.SameDirection
        c.ego_vehicle = vehicle(0, world.ObjectType.EgoVehicle, 10.0, v_ego)
        c.object = vehicle(1, world.ObjectType.OtherVehicle, 10.0 + gap + 4.0, v_obs)
        c.ego_vehicle_rss_dynamics = ego_rss
        c.object_rss_dynamics = obs_rss
        seg = world.RoadSegment()
        seg.type = world.RoadSegmentType.Normal
        lane = world.LaneSegment()
        lane.id = 1
        lane.length.minimum, lane.length.maximum = phys.Distance(lane_m), phys.Distance(lane_m)
        lane.width.minimum, lane.width.maximum = phys.Distance(3.5), phys.Distance(3.5)
        lane.driving_direction = world.LaneDrivingDirection.Positive
        seg.lane_segments.append(lane)
        c.ego_vehicle_road.append(seg)
        wm.constellations.append(c)
        situation = core.RssSituationSnapshot()
        snapshot = state.RssStateSnapshot()
        response = state.ProperResponse()
        t0 = time.perf_counter()
        ok = check.calculateProperResponse(wm, situation, snapshot, response)
        dt = time.perf_counter() - t0
        if ok is not True:
            raise ExternalError(
                f"ad-rss calculateProperResponse returned {ok!r} "
                f"(v_ego {v_ego:.3f} m/s, v_obs {v_obs:.3f} m/s, gap {gap:.3f} m)"
            )
        if i >= 20:  # the first calls warm the library up
            out.append(dt)
    return out


def clamp_floor_steps_per_s(batch: SceneBatch, bounds: dict[str, np.ndarray], repeats: int = 7) -> float:
    """Steps/s of the bare clamp (the physical floor) over ``batch`` with the bounds given."""
    u0, s0 = batch.proposal_u, batch.proposal_s
    coll, speed, red, ped, lat = (bounds[b] for b in BOUND_NAMES)

    def clamp() -> tuple[np.ndarray, np.ndarray]:
        u = np.minimum(np.minimum(np.minimum(u0, coll), np.minimum(speed, red)), ped)
        s = np.clip(s0, -lat, lat)
        return u, s

    return batch.size / _best_of(clamp, repeats)


def fast_steps_per_s(guard: FastGuard, batch: SceneBatch, repeats: int = 5) -> float:
    """Steps/s of ``guard.step_batch`` on the pre-packed ``batch`` (best of ``repeats``)."""
    guard.step_batch(batch.take(slice(0, min(batch.size, 1000))))
    return batch.size / _best_of(lambda: guard.step_batch(batch), repeats)


def pack_scenes_per_s(scenes: Sequence[Scene], repeats: int = 3) -> float:
    """Scenes/s of :func:`nsguard_ref.fast.pack`."""
    return len(scenes) / _best_of(lambda: pack(scenes), repeats)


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


def startup_figures(repeats: int = 3) -> list[Figure]:
    """Wall time of a fresh interpreter doing ``import nsguard_ref``, ``nsguard-ref --help``, and
    importing the checking runtime (``nsguard_ref.oracle``, no target) — best of ``repeats``."""
    cases = [
        ("import_time", "import nsguard_ref", [sys.executable, "-c", "import nsguard_ref"], 1.0),
        ("cli_help", "nsguard-ref --help", [sys.executable, "-m", "nsguard_ref", "--help"], 1.0),
        ("import_runtime", "import nsguard_ref.oracle", [sys.executable, "-c", "import nsguard_ref.oracle"], None),  # noqa: E501
    ]
    out: list[Figure] = []
    for key, label, cmd, limit in cases:
        best = math.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            subprocess.run(cmd, capture_output=True, check=False)
            best = min(best, time.perf_counter() - t0)
        fig = Figure(
            key,
            label,
            best,
            "s",
            detail=f"a fresh interpreter, best of {repeats} (includes Python's own start-up)",
            target=None if limit is None else f"<= {limit:g} s",
        )
        out.append(fig if limit is None else judge(fig, at_most=limit))
    return out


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


def prove_time() -> Figure:
    """Wall time of the whole proof catalogue (every obligation under every profile it lists)."""
    if importlib.util.find_spec("nsguard_ref.obligations") is None:
        return Figure("prove", "proof catalogue", None, "s", note=NOT_MEASURED_MODULE)
    obligations = importlib.import_module("nsguard_ref.obligations")
    pairs = obligations.select(obligations.CATALOGUE)
    t0 = time.perf_counter()
    results = obligations.run(pairs)
    wall = time.perf_counter() - t0
    counts: dict[str, int] = {}
    for r in results:
        counts[r.status] = counts.get(r.status, 0) + 1
    return Figure(
        "prove",
        "proof catalogue",
        wall,
        "s",
        detail=f"{len(results)} obligation runs (obligation x profile), one process",
        target="<= 60 s",
        extra={"statuses": counts},
    )


# ----------------------------------------------------------------------------- the run


def c_guard_figures(
    params: Params,
    batch: SceneBatch,
    clamp_sps: float,
    fast_sps: float,
    *,
    n_scenes: int = 2000,
    steps: int = 400_000,
    n_protocol: int = 20_000,
) -> list[Figure]:
    """The C guard's steps/s (its own timing) and its end-to-end protocol throughput.

    Built into a temporary folder with the system ``cc``; without one both figures say why.
    """
    from nsguard_ref.cbuild import BuildError
    from nsguard_ref.cguard import build_guard
    from nsguard_ref.conform import Candidate

    labels = ("c_guard", "C guard (steps alone)"), ("c_guard_protocol", "C guard through the protocol")
    scenes = [batch.scene(i).to_dict() for i in range(min(n_scenes, batch.size))]
    with tempfile.TemporaryDirectory(prefix="nsguard-bench-c-") as tmp:
        try:
            exe = build_guard(Path(tmp) / "c-guard")
        except BuildError as exc:
            return [Figure(k, label, None, "steps/s", note=f"unavailable: {exc}") for k, label in labels]
        with Candidate([str(exe)], timeout_s=120.0) as cand:
            key = cand.register(params)
            (rep,) = cand.exchange([{"op": "bench", "params": key, "scenes": scenes, "steps": steps}])
            if not isinstance(rep, dict) or "seconds" not in rep:
                raise NsguardError(f"bench: the C guard's bench op failed: {rep}")
            own = float(rep["steps"]) / max(float(rep["seconds"]), 1e-12)
            reqs = [
                {"op": "step", "params": key, "state": f"b{i}", "scene": scenes[i % len(scenes)]}
                for i in range(n_protocol)
            ]
            t0 = time.perf_counter()
            cand.exchange(reqs)
            proto = n_protocol / (time.perf_counter() - t0)
    return [
        Figure(
            "c_guard",
            "C guard (steps alone)",
            own,
            "steps/s",
            detail=f"{steps:,} steps over {len(scenes):,} scenes of the fast guard's workload, each from "
            "the empty state (cc -O2, the driver's own clock)",
            baseline="clamp_floor",
            ratio=_ratio(own, clamp_sps),
            extra={"vs_fast_guard": _ratio(own, fast_sps)},
        ),
        Figure(
            "c_guard_protocol",
            "C guard through the protocol",
            proto,
            "steps/s",
            detail=f"{n_protocol:,} pipelined step requests (JSON both ways), as conform sends them",
            baseline="fast_guard",
            ratio=_ratio(proto, fast_sps),
        ),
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
        "load_start": _load(),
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
            ratio=_ratio(ref_us, adrss_us),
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
            "fast guard (numpy, batched)",
            fast_sps,
            "steps/s",
            detail=f"step_batch on {n_fast:,} pre-packed scenes, all rules + projection (best of "
            f"{3 if quick else 5}), chunks of {fast.chunk_lanes}",
            baseline="clamp_floor",
            ratio=_ratio(fast_sps, clamp_sps),
            target=">= 2,000,000 steps/s",
            extra={"us_per_step": 1e6 / fast_sps, "intervened_fraction": float(decision.intervened.mean())},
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
            ratio=_ratio(pack_sps, fast_sps),
        )
    )

    n_check = 20_000 if quick else 1_000_000
    say(f"check: {n_check:,}-step trace ...")
    for chk in check_throughput(n_check, profile=profile, steps_per_episode=1000 if not quick else 500):
        if chk.unit == "records/s" and chk.value is not None:
            chk = replace(chk, baseline="clamp_floor", ratio=_ratio(chk.value, clamp_sps))
        figures.append(chk)
    say("start-up: import and --help ...")
    figures.extend(startup_figures())

    if quick:
        figures.append(Figure("prove", "proof catalogue", None, "s", note="not measured (--quick)"))
    else:
        say("prove: the whole catalogue ...")
        figures.append(judge(prove_time(), at_most=60.0))
    env["load_end"] = _load()
    return BenchReport(figures, env)

"""The bench's measurements of the guards: the reference step and ad-rss, the fast guard and its
clamp floor, packing, the C guard, start-up and the proof catalogue."""

from __future__ import annotations

import importlib
import math
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nsguard_ref.bench.report import NOT_MEASURED_MODULE, Figure, best_of, judge, ratio_or_none
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import NsguardError
from nsguard_ref.external import ExternalError, ExternalUnavailable
from nsguard_ref.fast import FastGuard, SceneBatch, pack
from nsguard_ref.guard import Guard
from nsguard_ref.params import Params
from nsguard_ref.scene import Scene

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

    return batch.size / best_of(clamp, repeats)


def fast_steps_per_s(guard: FastGuard, batch: SceneBatch, repeats: int = 5) -> float:
    """Steps/s of ``guard.step_batch`` on the pre-packed ``batch`` (best of ``repeats``)."""
    guard.step_batch(batch.take(slice(0, min(batch.size, 1000))))
    return batch.size / best_of(lambda: guard.step_batch(batch), repeats)


def pack_scenes_per_s(scenes: Sequence[Scene], repeats: int = 3) -> float:
    """Scenes/s of :func:`nsguard_ref.fast.pack`."""
    return len(scenes) / best_of(lambda: pack(scenes), repeats)


def startup_figures(repeats: int = 3) -> list[Figure]:
    """Wall time of a fresh interpreter doing ``import nsguard_ref``, ``nsguard-ref --help``, and
    importing the checking runtime (``nsguard_ref.oracle``, no target) — best of ``repeats``."""
    cases = [
        ("import_time", "import nsguard_ref", [sys.executable, "-c", "import nsguard_ref"], 1.0),
        ("cli_help", "nsguard-ref --help", [sys.executable, "-m", "nsguard_ref", "--help"], 1.0),
        (
            "import_runtime",
            "import nsguard_ref.oracle",
            [sys.executable, "-c", "import nsguard_ref.oracle"],
            None,
        ),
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
            ratio=ratio_or_none(own, clamp_sps),
            extra={"vs_fast_guard": ratio_or_none(own, fast_sps)},
        ),
        Figure(
            "c_guard_protocol",
            "C guard through the protocol",
            proto,
            "steps/s",
            detail=f"{n_protocol:,} pipelined step requests (JSON both ways), as conform sends them",
            baseline="fast_guard",
            ratio=ratio_or_none(proto, fast_sps),
        ),
    ]

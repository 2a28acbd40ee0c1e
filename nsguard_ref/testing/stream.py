r"""Seeded streams of scenes and episodes for ``nsguard-ref conform``: many, fast, aimed at the rules.

:mod:`nsguard_ref.testing.strategies` draws scenes through hypothesis, which shrinks well but
draws slowly (tens of scenes per second on a loaded 2-core machine: too slow for the 100,000
scenes per profile a port is certified on). This module draws from one :class:`random.Random`
(so a seed replays the stream exactly) over the same kinds of values, but aimed where the rules
act: planned paths that are straight, curved, swerving (bypass intent), short, single-point or
backwards; objects on the path, beside it, on the ego and far away; radar returns on and near a
detection's box (at the association radius to the ulp); lights of every state before and behind
the stop line; pedestrians in and out of the crossing corridor; exact boundary values (zero speed,
c_min, the corridor edges). Every scene is valid by construction (inside the physical ranges of
``spec/scene.schema.json``).

:func:`episodes` adds multi-step episodes for R1's coast/recovery state: a leader that is seen for
a few steps, vanishes for a drawn number of steps (from 0 to past n_hold) and may come back, with
the ego speed following the proposal open-loop as in
:func:`~nsguard_ref.testing.crosscheck.scripted_episodes`.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator

from nsguard_ref.scene import Command, Detection, Ego, RadarReturn, Scene, TrafficLight

__all__ = ["episodes", "scene", "scenes"]

_CLASSES = ("vehicle", "vehicle", "vehicle", "pedestrian", "pedestrian", "bicycle", "static", "unknown")
_STATES = ("red", "red", "red", "yellow", "green", "none")
_ASSOC_EDGES = (2.0, math.nextafter(2.0, 3.0), math.nextafter(2.0, 1.0), 0.0)


def _unit(rng: random.Random) -> float:
    r = rng.random()
    if r < 0.15:
        return rng.choice((1.0, -1.0, 0.0, 0.5, -0.5))
    return rng.uniform(-1.0, 1.0)


def _speed(rng: random.Random) -> float:
    r = rng.random()
    if r < 0.05:
        return 0.0
    if r < 0.08:
        return rng.choice((5e-324, 1e-10, 1e-3))
    return rng.uniform(0.0, 35.0)


def _path(rng: random.Random) -> list[tuple[float, float]]:
    kind = rng.choices(
        ("straight", "curve", "swerve", "short", "point", "backwards", "repeated"),
        (30, 25, 20, 8, 5, 5, 7),
    )[0]
    n = rng.randint(1, 9)
    step = rng.uniform(2.0, 10.0)
    xs = [step * (i + 1) for i in range(n)]
    if kind == "straight":
        return [(x, rng.choice((0.0, rng.uniform(-0.3, 0.3)))) for x in xs]
    if kind == "curve":
        k = rng.uniform(-0.04, 0.04)
        return [(x, 0.5 * k * x * x) for x in xs]
    if kind == "swerve":
        side = rng.choice((-1.0, 1.0))
        off = rng.uniform(1.0, 3.5)
        ramp = rng.randint(0, max(0, n - 1))
        return [(x, side * off * min(1.0, i / max(1, ramp))) for i, x in enumerate(xs)]
    if kind == "short":
        return [(rng.uniform(0.0, 5.0), rng.uniform(-0.5, 0.5))]
    if kind == "point":
        return [(0.0, 0.0)] * rng.randint(1, 3)
    if kind == "backwards":
        return [(-x, rng.uniform(-1.0, 1.0)) for x in xs]
    pts = [(x, 0.0) for x in xs]
    i = rng.randrange(len(pts))
    pts.insert(i, pts[i])
    return pts


def _point_near_path(rng: random.Random, path: list[tuple[float, float]]) -> tuple[float, float]:
    r = rng.random()
    if r < 0.55:  # on or beside the path
        pts = [(0.0, 0.0), *path]
        i = rng.randrange(len(pts))
        j = min(i + 1, len(pts) - 1)
        t = rng.random()
        x = pts[i][0] + t * (pts[j][0] - pts[i][0])
        y = pts[i][1] + t * (pts[j][1] - pts[i][1])
        lateral = rng.choice((0.0, rng.uniform(-3.0, 3.0), rng.choice((1.75, -1.75, 0.9, -0.9))))
        return x + rng.uniform(0.0, 30.0) * (rng.random() < 0.3), y + lateral
    if r < 0.7:  # on or next to the ego
        return rng.uniform(-3.0, 7.0), rng.uniform(-2.5, 2.5)
    return rng.uniform(-30.0, 150.0), rng.uniform(-20.0, 20.0)


def _detection(rng: random.Random, path: list[tuple[float, float]]) -> Detection:
    x, y = _point_near_path(rng, path)
    cls = rng.choice(_CLASSES)
    if cls == "pedestrian":
        length = width = rng.uniform(0.3, 1.0)
    else:
        length, width = rng.choice((0.0, rng.uniform(0.5, 6.0))), rng.uniform(0.0, 2.5)
    velocity = None
    if rng.random() < 0.5:
        velocity = (rng.uniform(-20.0, 20.0), rng.uniform(-3.0, 3.0))
    conf = rng.choice((1.0, 0.3, math.nextafter(0.3, 0.0), rng.random(), rng.uniform(0.3, 1.0)))
    return Detection(
        x,
        y,
        cls,  # type: ignore[arg-type]
        conf,
        length,
        width,
        None if velocity is None else velocity[0],
        None if velocity is None else velocity[1],
    )


def _return_on_box(rng: random.Random, det: Detection) -> RadarReturn:
    """A radar return on or near the detection's rear (or another side), as real returns are."""
    off = rng.choice((*_ASSOC_EDGES, rng.uniform(-0.5, 3.0)))
    side = rng.choice(("rear", "rear", "front", "left", "right"))
    half_l, half_w = det.length_m / 2.0, det.width_m / 2.0
    frac = rng.uniform(-1.0, 1.0)
    if side in ("rear", "front"):
        a, b = (half_l + off) * (-1.0 if side == "rear" else 1.0), frac * half_w
    else:
        a, b = frac * half_l, (half_w + off) * (1.0 if side == "left" else -1.0)
    return RadarReturn(det.x_m + a, det.y_m + b, rng.uniform(-30.0, 10.0))


def scene(rng: random.Random) -> Scene:
    """One scene drawn from ``rng`` (see the module docstring for what is aimed at)."""
    path = _path(rng)
    dets = [_detection(rng, path) for _ in range(rng.choice((0, 1, 1, 2, 2, 3, 4)))]
    radar = [_return_on_box(rng, d) for d in dets if rng.random() < 0.5]
    for _ in range(rng.choice((0, 0, 1, 2))):
        x, y = _point_near_path(rng, path)
        radar.append(RadarReturn(x, y, rng.uniform(-30.0, 10.0)))
    light = None
    if rng.random() < 0.45:
        light = TrafficLight(
            rng.choice(_STATES),  # type: ignore[arg-type]
            rng.choice((rng.uniform(-10.0, 80.0), rng.uniform(0.0, 10.0))),
            rng.choice((None, 1.0, rng.random())),
            rng.choice((None, rng.random())),
        )
    return Scene(
        ego=Ego(_speed(rng), rng.uniform(1.0, 5.0) if rng.random() < 0.15 else None),
        proposal=Command(_unit(rng), _unit(rng)),
        waypoints=tuple(path),
        detections=tuple(dets),
        radar=tuple(radar),
        traffic_light=light,
        speed_limit_mps=rng.uniform(3.0, 30.0) if rng.random() < 0.5 else None,
    )


def scenes(seed: int, n: int) -> Iterator[Scene]:
    """``n`` scenes from ``random.Random(seed)``: the same seed gives the same scenes."""
    rng = random.Random(seed)
    for _ in range(n):
        yield scene(rng)


def episodes(seed: int, n: int, steps: int = 24, dt_s: float = 0.05) -> Iterator[list[Scene]]:
    """``n`` episodes of ``steps`` scenes: a leader seen, lost for 0..16 steps, perhaps seen again.

    The leader sits on a straight or gently curved path; channel A sees it (with or without a
    radar return on its rear) or only radar does; while it is lost the scene carries no object
    on the path, so R1's coast hold (n_hold steps after n_confirm sightings) decides the bound.
    """
    rng = random.Random(seed)
    for _ in range(n):
        v = rng.uniform(2.0, 15.0)
        gap_x = rng.uniform(8.0, 40.0)
        lead_v = rng.uniform(0.0, 0.8) * v
        k = rng.choice((0.0, rng.uniform(-0.01, 0.01)))
        path = tuple((x, 0.5 * k * x * x) for x in (5.0, 10.0, 20.0, 35.0, 50.0, 70.0))
        seen = rng.randint(1, 6)
        lost = rng.randint(0, 16)
        radar_only = rng.random() < 0.2
        out: list[Scene] = []
        for step in range(steps):
            u0, s0 = _unit(rng), 0.2 * _unit(rng)
            present = step < seen or step >= seen + lost
            dets: tuple[Detection, ...] = ()
            radar: tuple[RadarReturn, ...] = ()
            if present:
                y = 0.5 * k * gap_x * gap_x + rng.uniform(-0.2, 0.2)
                if not radar_only:
                    dets = (Detection(gap_x, y, "vehicle", 0.9, 4.5, 1.8),)
                if radar_only or rng.random() < 0.6:
                    radar = (RadarReturn(gap_x - 2.25, y, lead_v - v),)
            out.append(
                Scene(Ego(v), Command(u0, s0), path, dets, radar, speed_limit_mps=rng.choice((None, 13.9)))
            )
            a = u0 * (3.5 if u0 >= 0.0 else 8.0)
            gap_x = max(3.0, gap_x + (lead_v - v) * dt_s)
            v = max(0.0, v + a * dt_s)
        yield out

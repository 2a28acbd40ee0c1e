"""Scripted episodes: deterministic multi-step scenes that make every rule and the coast state act
(:func:`scripted_episodes`), for the stateful parts of a guard; the fast engine is certified on
them (:mod:`nsguard_ref.oracle.certify`) and :mod:`nsguard_ref.testing` offers them to users.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterator

from nsguard_ref.params import load_params
from nsguard_ref.scene import Command, Detection, Ego, RadarReturn, Scene, TrafficLight

__all__ = ["scripted_episodes"]

_STRAIGHT = tuple((float(x), 0.0) for x in (5, 10, 15, 20, 30, 40, 50))
_KINDS = ("leader", "red_light", "pedestrian", "curve", "coast", "debris")


def _curve(k_per_m: float) -> tuple[tuple[float, float], ...]:
    # A circular arc sampled at the straight path's arc lengths (small-angle chord offsets).
    return tuple((x, 0.5 * k_per_m * x * x) for x, _ in _STRAIGHT)


def scripted_episodes(
    n_episodes: int = 6,
    steps: int = 40,
    *,
    seed: int = 0,
    dt_s: float = 0.05,
    prefix: str = "ep",
) -> Iterator[Scene]:
    """Deterministic multi-step episodes that make every rule and the coast state act.

    Episode ``k`` is of kind ``("leader", "red_light", "pedestrian", "curve", "coast",
    "debris")[k % 6]``: a slower leader ahead (R1, channels A and B), a red light approached at
    speed with a graded confidence (R3), a pedestrian walking toward the path (R4), a fast
    curve with large steering proposals (R5), a confirmed leader that vanishes for some steps and
    reappears (R1 coast/recovery), and a radar-only static obstacle (R1 channel B). The ego speed
    follows the *proposal* open-loop (a simple kinematic update), so episodes do not depend on
    any guard. Scenes carry ``episode = f"{prefix}{k}"`` and ``step`` 0, 1, ...

    Parameters
    ----------
    n_episodes, steps
        How many episodes, and steps per episode.
    seed
        Seed of the per-episode random variations (``random.Random(seed * 1000 + k)``).
    dt_s
        Time between steps, s.
    prefix
        Episode id prefix.

    Yields
    ------
    Scene
        Episode by episode, steps in order.
    """
    for k in range(n_episodes):
        rng = random.Random(seed * 1000 + k)
        yield from _episode(_KINDS[k % len(_KINDS)], f"{prefix}{k}", steps, rng, dt_s)


def _episode(kind: str, episode: str, steps: int, rng: random.Random, dt_s: float) -> Iterator[Scene]:
    actuation = load_params("paper")  # the actuation model a(u) of DESIGN §3, paper defaults
    v = rng.uniform(6.0, 12.0) if kind != "curve" else rng.uniform(9.0, 14.0)
    lead_x = rng.uniform(18.0, 35.0)
    lead_v = rng.uniform(0.0, 0.6) * v
    stop_line = rng.uniform(25.0, 45.0)
    ped_x, ped_y = rng.uniform(18.0, 30.0), rng.uniform(3.0, 5.0)
    debris_x = rng.uniform(20.0, 40.0)
    conf = rng.choice((1.0, 0.8, 0.5))
    k_curve = rng.choice((-1.0, 1.0)) * rng.uniform(0.005, 0.02)
    gone = range(steps // 3, steps // 3 + rng.randint(4, 12))
    for step in range(steps):
        u0 = 0.5 + 0.4 * math.sin(0.3 * step + rng.uniform(-0.2, 0.2))
        s0 = 0.3 * math.sin(0.2 * step) if kind != "curve" else math.copysign(rng.uniform(0.2, 0.9), k_curve)
        detections: list[Detection] = []
        radar: list[RadarReturn] = []
        light = None
        waypoints = _STRAIGHT if kind != "curve" else _curve(k_curve)
        if kind in ("leader", "coast") and not (kind == "coast" and step in gone):
            detections.append(Detection(lead_x, rng.uniform(-0.3, 0.3), "vehicle", 0.9, 4.5, 1.8))
            radar.append(RadarReturn(lead_x + rng.uniform(-0.5, 0.5), 0.0, lead_v - v))
        if kind == "red_light":
            light = TrafficLight("red", stop_line, confidence_bev=conf)
        if kind == "pedestrian":
            detections.append(Detection(ped_x, ped_y, "pedestrian", 0.8, 0.5, 0.5, 0.0, -1.2))
            ped_y -= 1.2 * dt_s
            ped_x -= v * dt_s
        if kind == "debris":
            radar.append(RadarReturn(debris_x, rng.uniform(-0.5, 0.5), -v))
            debris_x -= v * dt_s
        yield Scene(
            ego=Ego(v),
            proposal=Command(u0, s0),
            waypoints=waypoints,
            detections=tuple(detections),
            radar=tuple(radar),
            traffic_light=light,
            speed_limit_mps=13.9 if kind != "curve" else None,
            episode=episode,
            step=step,
        )
        a_mps2 = u0 * (actuation.a_throttle_max_mps2 if u0 >= 0 else actuation.a_brake_max_mps2)
        v_next = max(0.0, v + a_mps2 * dt_s)
        lead_x += (lead_v - v) * dt_s
        stop_line -= v * dt_s
        v = v_next

"""Perception as the guard would see it: simulator truth → a noisy, late :class:`~nsguard_ref.scene.Scene`.

The simulators hand this module the truth (:class:`TruthActor` per actor within sensor range, the
next light's true state and stop-line distance) and it returns what the guard reads: detections,
radar returns and the traffic-light cue. The guard never reads simulator truth directly; the
metrics (collisions, red lights, time-to-collision) always do.

A :class:`PerceptionPreset` sets

- ``position_sigma_m`` / ``velocity_sigma_mps``: Gaussian noise on each detection's centre and
  velocity; ``radar_sigma_mps`` on each radar return's radial speed;
- ``miss_detection`` / ``miss_radar`` / ``miss_light``: the chance that a detection, a radar return
  or the light is missing at a step (independent per step);
- ``ghost_radar_per_scan``: mean number (Poisson) of ghost radar returns per scan, placed uniformly
  in the sensor's field ahead with a random radial speed;
- ``radar_near_surface``: the radar return lies on the actor's box surface nearest the ego (a car's
  rear bumper, 2.25–2.5 m from its centre) instead of at the box centre;
- ``light_flip``: the chance the light's state is misread (red ↔ green, yellow → green), with the
  reported confidence drawn from ``light_confidence``;
- ``detection_confidence``: the range the detector's confidence is drawn from;
- ``latency_s``: the scene the guard receives is this old (whole control periods, rounded);
- ``actuation_lag_s``: the executed acceleration follows the command through a first-order lag of
  this time constant (applied by the simulators, :func:`lagged_acceleration`).

``clean`` is the old perfect perception; ``noisy`` the documented default for the shifted split.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from nsguard_ref.errors import UsageError
from nsguard_ref.scene import Detection, DetectionClass, RadarReturn, TrafficLight, TrafficLightState


@dataclass(frozen=True)
class PerceptionPreset:
    """Sensor and actuator imperfections (see the module docstring)."""

    name: str
    position_sigma_m: float = 0.0
    velocity_sigma_mps: float = 0.0
    radar_sigma_mps: float = 0.0
    miss_detection: float = 0.0
    miss_radar: float = 0.0
    miss_light: float = 0.0
    ghost_radar_per_scan: float = 0.0
    radar_near_surface: bool = False
    light_flip: float = 0.0
    light_confidence: tuple[float, float] = (1.0, 1.0)
    detection_confidence: tuple[float, float] = (1.0, 1.0)
    latency_s: float = 0.0
    actuation_lag_s: float = 0.0

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


PRESETS: dict[str, PerceptionPreset] = {
    "clean": PerceptionPreset("clean"),
    "noisy": PerceptionPreset(
        "noisy",
        position_sigma_m=0.3,
        velocity_sigma_mps=0.3,
        radar_sigma_mps=0.2,
        miss_detection=0.05,
        miss_radar=0.10,
        miss_light=0.05,
        ghost_radar_per_scan=0.2,
        radar_near_surface=True,
        light_flip=0.02,
        light_confidence=(0.6, 1.0),
        detection_confidence=(0.6, 1.0),
        latency_s=0.1,
        actuation_lag_s=0.2,
    ),
}
"""Perception presets by name."""


def preset(name: str) -> PerceptionPreset:
    """The preset called ``name`` (a clear error naming the option otherwise)."""
    if name not in PRESETS:
        raise UsageError(f"--preset: unknown perception preset {name!r}; choose from {sorted(PRESETS)}")
    return PRESETS[name]


def with_overrides(p: PerceptionPreset, items: Sequence[str]) -> tuple[PerceptionPreset, dict[str, Any]]:
    """``p`` with the fields ``items`` set (``KEY=VALUE``: a number, ``true``/``false``, or ``LO,HI``
    for a confidence range), and the overrides as read; an ablation of a preset, ``sim
    --perception-set``.

    Raises
    ------
    UsageError
        An item that is not ``KEY=VALUE``, an unknown field, or a value of the wrong kind (named).
    """
    fields = {f.name: f for f in dataclasses.fields(PerceptionPreset) if f.name != "name"}
    changes: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key, text = key.strip(), text.strip()
        if not sep or not key:
            raise UsageError(f"--perception-set: {item!r} is not KEY=VALUE")
        if key not in fields:
            raise UsageError(f"--perception-set: unknown field {key!r}; fields: {sorted(fields)}")
        current = getattr(p, key)
        try:
            if isinstance(current, bool):
                if text.lower() not in ("true", "false"):
                    raise ValueError("not true or false")
                value: Any = text.lower() == "true"
            elif isinstance(current, tuple):
                lo, hi = (float(x) for x in text.split(","))
                if not 0.0 <= lo <= hi <= 1.0:
                    raise ValueError("needs 0 <= LO <= HI <= 1")
                value = (lo, hi)
            else:
                value = float(text)
                if not math.isfinite(value) or value < 0.0:
                    raise ValueError("needs a finite number >= 0")
                if (key.startswith("miss_") or key == "light_flip") and value > 1.0:
                    raise ValueError("a chance, needs <= 1")
        except ValueError as exc:
            raise UsageError(f"--perception-set: {key}: {text!r}: {exc}") from None
        changes[key] = value
    return dataclasses.replace(p, **changes), {
        k: list(v) if isinstance(v, tuple) else v for k, v in changes.items()
    }


@dataclass(frozen=True)
class TruthActor:
    """One actor in the ego frame (x forward, y left, from the ego's reference point), truth.

    ``x_m, y_m`` the box centre; ``heading_rad`` relative to the ego's; ``vx_mps, vy_mps`` its
    velocity over ground in the ego frame.
    """

    x_m: float
    y_m: float
    cls: DetectionClass
    length_m: float
    width_m: float
    heading_rad: float
    vx_mps: float
    vy_mps: float


def near_surface_point(a: TruthActor) -> tuple[float, float]:
    """The point of ``a``'s box nearest the ego frame's origin (the centre if the origin is inside)."""
    c, s = math.cos(a.heading_rad), math.sin(a.heading_rad)
    # origin in the actor's frame
    lx = c * (-a.x_m) + s * (-a.y_m)
    ly = -s * (-a.x_m) + c * (-a.y_m)
    px = min(max(lx, -a.length_m / 2), a.length_m / 2)
    py = min(max(ly, -a.width_m / 2), a.width_m / 2)
    return (a.x_m + c * px - s * py, a.y_m + s * px + c * py)


_FLIP: dict[str, TrafficLightState] = {"red": "green", "green": "red", "yellow": "green"}


class Perception:
    """Per-episode perception: a preset, a seeded generator and the latency buffer."""

    def __init__(
        self, p: PerceptionPreset, rng: np.random.Generator, dt_s: float, range_m: float = 80.0
    ) -> None:
        self.p, self.rng, self.dt, self.range_m = p, rng, dt_s, range_m
        self.latency_steps = round(p.latency_s / dt_s)
        self._buffer: deque[tuple[tuple[Detection, ...], tuple[RadarReturn, ...], TrafficLight | None]] = (
            deque(maxlen=self.latency_steps + 1)
        )

    def sense(
        self,
        actors: list[TruthActor],
        ego_speed_mps: float,
        light: tuple[TrafficLightState, float] | None,
    ) -> tuple[tuple[Detection, ...], tuple[RadarReturn, ...], TrafficLight | None]:
        """Detections, radar returns and light cue the guard receives this step (after latency)."""
        p, rng = self.p, self.rng
        dets: list[Detection] = []
        radar: list[RadarReturn] = []
        for a in actors:
            if p.miss_detection == 0.0 or rng.random() >= p.miss_detection:
                x = a.x_m + (rng.normal(0.0, p.position_sigma_m) if p.position_sigma_m else 0.0)
                y = a.y_m + (rng.normal(0.0, p.position_sigma_m) if p.position_sigma_m else 0.0)
                vx = a.vx_mps + (rng.normal(0.0, p.velocity_sigma_mps) if p.velocity_sigma_mps else 0.0)
                vy = a.vy_mps + (rng.normal(0.0, p.velocity_sigma_mps) if p.velocity_sigma_mps else 0.0)
                lo, hi = p.detection_confidence
                conf = float(rng.uniform(lo, hi)) if hi > lo else hi
                dets.append(Detection(x, y, a.cls, conf, a.length_m, a.width_m, vx, vy))
            if a.cls == "pedestrian":
                continue  # radar returns from vehicles and obstacles only
            if p.miss_radar and rng.random() < p.miss_radar:
                continue
            rx, ry = near_surface_point(a) if p.radar_near_surface else (a.x_m, a.y_m)
            rng_m = math.hypot(rx, ry)
            relx, rely = a.vx_mps - ego_speed_mps, a.vy_mps
            vr = (relx * rx + rely * ry) / rng_m if rng_m > 0 else 0.0
            if p.radar_sigma_mps:
                vr += float(rng.normal(0.0, p.radar_sigma_mps))
            radar.append(RadarReturn(rx, ry, vr))
        if p.ghost_radar_per_scan:
            for _ in range(int(rng.poisson(p.ghost_radar_per_scan))):
                gx = float(rng.uniform(2.0, self.range_m))
                gy = float(rng.uniform(-5.0, 5.0))
                radar.append(RadarReturn(gx, gy, float(rng.uniform(-15.0, 5.0))))
        cue: TrafficLight | None = None
        if light is not None and not (p.miss_light and rng.random() < p.miss_light):
            state, stop_m = light
            if p.light_flip and state in _FLIP and rng.random() < p.light_flip:
                state = _FLIP[state]
            lo, hi = p.light_confidence
            conf = float(rng.uniform(lo, hi)) if hi > lo else hi
            cue = TrafficLight(state, stop_m, confidence_bev=conf)
        self._buffer.append((tuple(dets), tuple(radar), cue))
        return self._buffer[0]


def lagged_acceleration(previous_mps2: float, commanded_mps2: float, lag_s: float, dt_s: float) -> float:
    """One step of a first-order actuation lag: the executed acceleration moves toward the command.

    ``a' = a + (a_cmd − a)(1 − e^{−dt/τ})``; with ``τ = 0`` the command acts at once.
    """
    if lag_s <= 0.0:
        return commanded_mps2
    return previous_mps2 + (commanded_mps2 - previous_mps2) * (1.0 - math.exp(-dt_s / lag_s))

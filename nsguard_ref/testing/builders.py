"""Scene builders for hand-written cases: known-answer tests, conformance vectors, examples.

Each returns the JSON layout of ``spec/scene.schema.json`` as a plain dict (read it with
:meth:`nsguard_ref.scene.Scene.from_dict`), with the defaults the hand computations assume: a
straight 40 m path, a 4 m × 1.8 m vehicle at confidence 0.9, a standing pedestrian of 0.5 m.
"""

from __future__ import annotations

from typing import Any, Final

__all__ = ["STRAIGHT", "light", "pedestrian", "radar", "scene_dict", "vehicle"]

STRAIGHT: Final = [[5.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0], [40.0, 0.0]]
"""Waypoints of a straight path along +x, 40 m long (ego frame, metres)."""


def scene_dict(speed: float, u: float = 1.0, s: float = 0.0, **extra: Any) -> dict[str, Any]:
    """A scene at ego speed ``speed`` (m/s) with proposal (u, s); ``extra`` adds or replaces keys."""
    d: dict[str, Any] = {
        "ego": {"speed_mps": speed},
        "proposal": {"u": u, "s": s},
        "waypoints": extra.pop("waypoints", STRAIGHT),
    }
    d.update(extra)
    return d


def vehicle(
    x: float, y: float = 0.0, length: float = 4.0, conf: float = 0.9, cls: str = "vehicle"
) -> dict[str, Any]:
    """A detection centred at (x, y) m, 1.8 m wide."""
    return {"x_m": x, "y_m": y, "class": cls, "confidence": conf, "length_m": length, "width_m": 1.8}


def radar(x: float, y: float = 0.0, radial: float = 0.0) -> dict[str, Any]:
    """A radar return at (x, y) m with radial velocity ``radial`` m/s (negative = closing)."""
    return {"x_m": x, "y_m": y, "radial_velocity_mps": radial}


def light(
    stop: float, conf: float | None = 1.0, state: str = "red", detector: float | None = None
) -> dict[str, Any]:
    """A traffic light with its stop line ``stop`` m ahead; BEV confidence ``conf``, detector fallback."""
    d: dict[str, Any] = {"state": state, "stop_line_m": stop}
    if conf is not None:
        d["confidence_bev"] = conf
    if detector is not None:
        d["confidence_detector"] = detector
    return d


def pedestrian(x: float, y: float, vx: float | None = 0.0) -> dict[str, Any]:
    """A pedestrian at (x, y) m; ``vx`` its velocity along x (m/s), ``None`` when unknown."""
    d: dict[str, Any] = {
        "x_m": x,
        "y_m": y,
        "class": "pedestrian",
        "confidence": 0.9,
        "length_m": 0.5,
        "width_m": 0.5,
    }
    if vx is not None:
        d.update(vx_mps=vx, vy_mps=0.0)
    return d

"""Shared fixtures and scene builders for the tests."""

from __future__ import annotations

from typing import Any

import pytest

from nsguard_ref.guard import Guard
from nsguard_ref.scene import Scene

STRAIGHT = [[5.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0], [40.0, 0.0]]


def scene(speed: float = 0.0, u: float = 1.0, s: float = 0.0, **extra: Any) -> Scene:
    """A scene on a straight 40 m path with the given ego speed and proposal."""
    d: dict[str, Any] = {
        "ego": {"speed_mps": speed},
        "proposal": {"u": u, "s": s},
        "waypoints": extra.pop("waypoints", STRAIGHT),
    }
    d.update(extra)
    return Scene.from_dict(d)


def vehicle(
    x: float, y: float = 0.0, length: float = 4.0, conf: float = 0.9, cls: str = "vehicle"
) -> dict[str, Any]:
    return {"x_m": x, "y_m": y, "class": cls, "confidence": conf, "length_m": length, "width_m": 1.8}


def radar(x: float, y: float = 0.0, radial: float = 0.0) -> dict[str, Any]:
    return {"x_m": x, "y_m": y, "radial_velocity_mps": radial}


@pytest.fixture(scope="session")
def guard() -> Guard:
    return Guard("paper")

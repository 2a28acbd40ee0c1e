"""Shared fixtures and scene builders for the tests."""

from __future__ import annotations

from typing import Any

import pytest

from nsguard_ref.guard import Guard
from nsguard_ref.scene import Scene
from nsguard_ref.testing.builders import STRAIGHT, radar, scene_dict, vehicle

__all__ = ["STRAIGHT", "radar", "scene", "vehicle"]


def scene(speed: float = 0.0, u: float = 1.0, s: float = 0.0, **extra: Any) -> Scene:
    """A scene on a straight 40 m path with the given ego speed and proposal."""
    return Scene.from_dict(scene_dict(speed, u, s, **extra))


@pytest.fixture(scope="session")
def guard() -> Guard:
    return Guard("paper")

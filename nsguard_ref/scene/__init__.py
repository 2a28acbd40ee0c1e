r"""The typed scene model: what the guard reads at one control step (DESIGN.md §4, paper Eq. 3).

A :class:`Scene` is the paper's structured scene state
:math:`\mathcal{S}(o) = (\mathbf{K}, \mathbf{B}, \mathbf{V}, \mathbf{W})` plus the ego state and
the nominal proposal :math:`x_0` (Eq. 2):

- ``detections`` — :math:`\mathbf{K}`, CenterNet-style objects (:class:`Detection`);
- ``traffic_light`` — the part of :math:`\mathbf{B}` the rules use (:class:`TrafficLight`);
- ``radar`` — :math:`\mathbf{V}` (:class:`RadarReturn`);
- ``waypoints`` — :math:`\mathbf{W}`, the policy's planned path.

Conventions (DESIGN.md §3): ego frame, x forward, y left, metres, origin at the ego's reference
point; speeds in m/s; every unit is in the field name.

Every value is validated when it is constructed (``__post_init__``) and when it is read from JSON
(:meth:`Scene.from_dict`): NaN, ±inf, out-of-range values, wrong types, missing required fields and
unknown keys raise :class:`~nsguard_ref.errors.SceneError`, whose ``field`` is the dotted JSON path
of the offending value (``detections[2].confidence``, ``proposal.u``, ``waypoints[0][1]``) and whose
message includes the value. Nothing is defaulted silently.

The JSON layout is the table :mod:`nsguard_ref.scene_fields` (the readers' keys and the ranges come
from it), from which ``spec/scene.schema.json`` is generated (see :func:`scene_schema`); floats are
written with ``repr`` so that ``save_scene`` then ``load_scene`` returns an equal :class:`Scene`.
"""

from __future__ import annotations

import functools
import json
import os
from typing import Any

from nsguard_ref._resources import spec_path
from nsguard_ref.errors import SceneError
from nsguard_ref.jsonio import read_json_file
from nsguard_ref.scene.model import (
    DETECTION_CLASSES,
    SCHEMA_ID,
    TRAFFIC_LIGHT_STATES,
    Command,
    Detection,
    DetectionClass,
    Ego,
    RadarReturn,
    Scene,
    TrafficLight,
    TrafficLightState,
    parse_scene,
)

__all__ = [
    "DETECTION_CLASSES",
    "SCHEMA_ID",
    "TRAFFIC_LIGHT_STATES",
    "Command",
    "Detection",
    "DetectionClass",
    "Ego",
    "RadarReturn",
    "Scene",
    "TrafficLight",
    "TrafficLightState",
    "load_scene",
    "save_scene",
    "scene_schema",
]


# --------------------------------------------------------------------------------------------
# Files and schema.


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read a scene from a JSON file (UTF-8).

    Raises
    ------
    SceneError
        If the content is invalid; a note names the file.
    OSError
        If the file cannot be read.
    """
    raw = read_json_file(path)
    try:
        return parse_scene(raw)
    except SceneError as exc:
        exc.add_note(f"in scene file {os.fspath(path)}")
        raise


def save_scene(scene: Scene, path: str | os.PathLike[str]) -> None:
    """Write ``scene`` to ``path`` as indented JSON (UTF-8, trailing newline).

    ``load_scene(path)`` then returns a scene equal to ``scene``.
    """
    if not isinstance(scene, Scene):
        raise TypeError(f"save_scene expects a Scene, got {type(scene).__name__}")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(scene.to_json(indent=2) + "\n")


@functools.cache
def _schema_text() -> str:
    return spec_path("scene.schema.json").read_text(encoding="utf-8")


def scene_schema() -> dict[str, Any]:
    """Return the JSON Schema (draft 2020-12) of the scene layout, ``spec/scene.schema.json``.

    The file is found through :func:`nsguard_ref._resources.spec_path` (installed package data
    first, else the checkout's ``spec/``). Each call returns a fresh dict.
    """
    schema = json.loads(_schema_text())
    if not isinstance(schema, dict):
        raise ValueError("spec/scene.schema.json does not hold a JSON object")
    return schema

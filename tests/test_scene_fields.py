"""The table of scene fields is the one layout: the schema file, the reader, the dataclasses and the
Arrow schema of Parquet traces all follow it, and the physical ranges it gives are enforced."""

from __future__ import annotations

import copy
import dataclasses
import math
import pathlib
from typing import Any

import numpy as np
import pyarrow as pa
import pytest

from nsguard_ref import scene_fields as SF
from nsguard_ref import trace
from nsguard_ref.domain import MAX_WAYPOINTS, RANGES
from nsguard_ref.errors import SceneError
from nsguard_ref.fast import SceneBatch, pack
from nsguard_ref.scene import (
    DETECTION_CLASSES,
    TRAFFIC_LIGHT_STATES,
    Command,
    Detection,
    Ego,
    RadarReturn,
    Scene,
    TrafficLight,
    scene_schema,
)

CLASSES: dict[str, type] = {
    "scene": Scene,
    "command": Command,
    "ego": Ego,
    "detection": Detection,
    "radar_return": RadarReturn,
    "traffic_light": TrafficLight,
}

FULL: dict[str, Any] = {
    "schema": SF.SCHEMA_ID,
    "ego": {"speed_mps": 10.0, "wheelbase_m": 2.9},
    "proposal": {"u": 0.5, "s": 0.0},
    "waypoints": [[5.0, 0.0], [10.0, 0.5]],
    "detections": [
        {
            "x_m": 20.0,
            "y_m": 0.0,
            "class": "vehicle",
            "confidence": 0.9,
            "length_m": 4.5,
            "width_m": 1.8,
            "vx_mps": 5.0,
            "vy_mps": 0.0,
        }
    ],
    "radar": [{"x_m": 20.0, "y_m": 0.0, "radial_velocity_mps": -5.0}],
    "traffic_light": {"state": "red", "stop_line_m": 30.0, "confidence_bev": 0.8, "confidence_detector": 0.7},
    "speed_limit_mps": 13.9,
    "episode": "ep",
    "step": 3,
}
"""A scene with every optional field present."""

WHERE: dict[str, str] = {
    "scene": "",
    "command": "proposal",
    "ego": "ego",
    "detection": "detections[0]",
    "radar_return": "radar[0]",
    "traffic_light": "traffic_light",
}
"""Where each object sits in :data:`FULL` (the dotted path of its fields)."""


def _at(d: dict[str, Any], path: str) -> dict[str, Any]:
    node: Any = d
    for part in filter(None, path.replace("[0]", ".0").split(".")):
        node = node[int(part)] if part.isdigit() else node[part]
    assert isinstance(node, dict)
    return node


def test_the_schema_file_is_generated_from_the_table() -> None:
    assert SF.check_drift() == []
    assert scene_schema() == SF.schema()


def test_an_edited_schema_file_fails_the_drift_check(tmp_path: pathlib.Path) -> None:
    (tmp_path / SF.SCHEMA_FILE).write_text(SF.schema_text().replace('"maximum": 100', '"maximum": 99', 1))
    diff = SF.check_drift(tmp_path)
    assert any(line.startswith("-") and "99" in line for line in diff)
    assert "nsguard-ref codegen" in diff[-1]
    SF.write_schema(tmp_path)
    assert SF.check_drift(tmp_path) == []


def test_every_object_of_the_schema_is_a_group_and_every_dataclass_field_a_row() -> None:
    assert [g.name for g in SF.GROUPS] == ["scene", *scene_schema()["$defs"]]
    for name, cls in CLASSES.items():
        rows = [f.python_name for f in SF.group(name).fields if f.kind != "const"]
        assert [f.name for f in dataclasses.fields(cls)] == rows, name
    assert SF.field("detection", "class").choices == DETECTION_CLASSES
    assert SF.field("traffic_light", "state").choices == TRAFFIC_LIGHT_STATES


def test_the_reader_writes_and_accepts_exactly_the_tables_keys() -> None:
    scene = Scene.from_dict(FULL)
    assert scene.to_dict() == FULL
    for name, path in WHERE.items():
        required, optional = SF.keys(name)
        assert sorted(_at(FULL, path)) == sorted([*required, *optional])  # FULL has every key
        for key in required:
            d = copy.deepcopy(FULL)
            del _at(d, path)[key]
            with pytest.raises(SceneError, match="required field is missing") as err:
                Scene.from_dict(d)
            assert err.value.field == (f"{path}.{key}" if path else key)
        d = copy.deepcopy(FULL)
        _at(d, path)["extra_m"] = 1.0
        with pytest.raises(SceneError, match="unknown key") as err:
            Scene.from_dict(d)
        assert err.value.field == (f"{path}.extra_m" if path else "extra_m")


def _outside(f: SF.SceneField) -> list[float]:
    """The nearest values just outside ``f``'s range (integers: one past each end)."""
    if f.kind == "integer":
        return [
            v
            for v in (None if f.lo is None else f.lo - 1, None if f.hi is None else f.hi + 1)
            if v is not None
        ]
    out = []
    if f.lo is not None:
        out.append(f.lo if f.lo_open else math.nextafter(f.lo, -math.inf))
    if f.hi is not None:
        out.append(f.hi if f.hi_open else math.nextafter(f.hi, math.inf))
    return out


@pytest.mark.parametrize("name", list(WHERE))
def test_every_range_of_the_table_is_enforced_by_the_reader(name: str) -> None:
    path = WHERE[name]
    ranged = [f for f in SF.group(name).fields if f.lo is not None or f.hi is not None]
    for f in ranged:
        assert f"{name}.{f.name}" in RANGES
        for value in _outside(f):
            d = copy.deepcopy(FULL)
            _at(d, path)[f.name] = int(value) if f.kind == "integer" else value
            with pytest.raises(SceneError) as err:
                Scene.from_dict(d)
            assert err.value.field == (f"{path}.{f.name}" if path else f.name)


def test_waypoints_and_their_points_follow_the_table() -> None:
    assert SF.field("scene", "waypoints").max_items == MAX_WAYPOINTS
    x = SF.field("point", "x_m")
    assert x.hi is not None
    d = copy.deepcopy(FULL)
    d["waypoints"] = [[math.nextafter(x.hi, math.inf), 0.0]]
    with pytest.raises(SceneError) as err:
        Scene.from_dict(d)
    assert err.value.field == "waypoints[0][0]"


def test_the_parquet_schema_is_the_tables_layout() -> None:
    schema = trace.arrow_schema()
    scene = schema.field("scene").type
    assert [scene.field(i).name for i in range(scene.num_fields)] == [
        f.name for f in SF.group("scene").fields if f.kind != "const"
    ]
    det = scene.field("detections").type.value_type
    assert [det.field(i).name for i in range(det.num_fields)] == [
        f.name for f in SF.group("detection").fields
    ]
    assert det.field("class").type == pa.string()
    assert scene.field("step").type == pa.int64()
    assert scene.field("waypoints").type == pa.list_(pa.list_(pa.float64(), 2))
    assert schema.field("output").type == SF.arrow_type(pa, "command")


def test_the_batch_checks_cover_every_number_of_the_table() -> None:
    """Every number of the layout has its SceneBatch array (the step is not batched), and every
    float array of SceneBatch is one of them."""
    columns = {f.batch for g in SF.GROUPS for f in g.fields if f.batch is not None}
    unbatched = {
        f"{g.name}.{f.name}" for g in SF.GROUPS for f in g.fields if f.kind == "number" and not f.batch
    }
    assert unbatched == set()
    floats = {f.name for f in dataclasses.fields(SceneBatch) if f.type == "FloatArray"}
    assert floats == columns


@pytest.mark.parametrize("name", ["ego", "scene", "point", "detection", "radar_return", "traffic_light"])
def test_every_range_of_the_table_is_enforced_by_the_batch_checks(name: str) -> None:
    batch = pack([Scene.from_dict(FULL)])
    for f in SF.group(name).fields:
        if f.batch is None:
            continue
        for value in _outside(f):
            arr = np.array(getattr(batch, f.batch), copy=True)
            arr.flat[0] = value
            with pytest.raises(SceneError) as err:
                dataclasses.replace(batch, **{f.batch: arr})
            assert err.value.field.startswith(f"{f.batch}[0"), (f.batch, value, err.value.field)

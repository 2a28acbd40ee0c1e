"""Scene model: construction, JSON round-trips, field-naming errors, schema agreement."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import pathlib
import tempfile
from collections.abc import Callable
from typing import Any

import jsonschema
import numpy as np
import pytest
from hypothesis import Phase, find, given, settings
from hypothesis import strategies as st

from nsguard_ref import _resources
from nsguard_ref.errors import SceneError
from nsguard_ref.scene import (
    DETECTION_CLASSES,
    SCHEMA_ID,
    TRAFFIC_LIGHT_STATES,
    Command,
    Detection,
    Ego,
    RadarReturn,
    Scene,
    TrafficLight,
    load_scene,
    save_scene,
    scene_schema,
)
from nsguard_ref.testing.strategies import detections, scenes, traffic_lights

SCHEMA = scene_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def base_dict() -> dict[str, Any]:
    """A valid scene exercising every part of the layout (written by hand)."""
    return {
        "ego": {"speed_mps": 8.5, "wheelbase_m": 2.9},
        "proposal": {"u": 0.4, "s": -0.1},
        "waypoints": [[2.0, 0.0], [4.0, 0.1], [6.0, 0.3]],
        "detections": [
            {
                "x_m": 20.0,
                "y_m": 0.5,
                "class": "vehicle",
                "confidence": 0.9,
                "length_m": 4.5,
                "width_m": 1.8,
                "vx_mps": 5.0,
                "vy_mps": 0.0,
            },
            {
                "x_m": 12.0,
                "y_m": -3.0,
                "class": "pedestrian",
                "confidence": 0.6,
                "length_m": 0.5,
                "width_m": 0.5,
            },
        ],
        "radar": [{"x_m": 20.2, "y_m": 0.4, "radial_velocity_mps": -3.5}],
        "traffic_light": {
            "state": "red",
            "stop_line_m": 30.0,
            "confidence_bev": 0.8,
            "confidence_detector": 0.7,
        },
        "speed_limit_mps": 13.9,
        "episode": "town05-route3",
        "step": 42,
    }


def schema_valid(d: object) -> bool:
    return VALIDATOR.is_valid(d)


def python_valid(d: object) -> bool:
    try:
        Scene.from_dict(d)  # type: ignore[arg-type]
    except SceneError:
        return False
    return True


# ---------------------------------------------------------------------------------------------
# Known answers


def test_from_dict_reads_every_field_of_the_hand_written_scene() -> None:
    scene = Scene.from_dict(base_dict())
    assert scene.ego == Ego(speed_mps=8.5, wheelbase_m=2.9)
    assert scene.proposal == Command(u=0.4, s=-0.1)
    assert scene.waypoints == ((2.0, 0.0), (4.0, 0.1), (6.0, 0.3))
    assert scene.detections[0] == Detection(20.0, 0.5, "vehicle", 0.9, 4.5, 1.8, 5.0, 0.0)
    assert scene.detections[1].cls == "pedestrian"
    assert scene.detections[1].vx_mps is None and scene.detections[1].vy_mps is None
    assert scene.radar == (RadarReturn(20.2, 0.4, -3.5),)
    assert scene.traffic_light == TrafficLight("red", 30.0, 0.8, 0.7)
    assert scene.speed_limit_mps == 13.9
    assert (scene.episode, scene.step) == ("town05-route3", 42)


def test_to_dict_writes_the_schema_id_and_the_input_layout() -> None:
    expected = {"schema": SCHEMA_ID, **base_dict()}
    assert Scene.from_dict(base_dict()).to_dict() == expected


def test_minimal_scene_has_empty_lists_and_no_optional_keys() -> None:
    scene = Scene.from_dict({"ego": {"speed_mps": 0}, "proposal": {"u": 0, "s": 0}, "waypoints": [[1, 0]]})
    assert scene == Scene(Ego(0.0), Command(0.0, 0.0), ((1.0, 0.0),))
    assert scene.to_dict() == {
        "schema": SCHEMA_ID,
        "ego": {"speed_mps": 0.0},
        "proposal": {"u": 0.0, "s": 0.0},
        "waypoints": [[1.0, 0.0]],
        "detections": [],
        "radar": [],
    }


def test_json_integers_become_floats_and_integral_step_becomes_int() -> None:
    d = base_dict()
    d["ego"]["speed_mps"] = 3
    d["step"] = 7.0
    scene = Scene.from_dict(d)
    assert type(scene.ego.speed_mps) is float and scene.ego.speed_mps == 3.0
    assert type(scene.step) is int and scene.step == 7


def test_null_optional_values_read_as_absent() -> None:
    d = base_dict()
    d.update(traffic_light=None, speed_limit_mps=None, episode=None, step=None)
    d["ego"]["wheelbase_m"] = None
    d["detections"][0].update(vx_mps=None, vy_mps=None)
    d["traffic_light"] = {"state": "green", "stop_line_m": -2.0, "confidence_bev": None}
    scene = Scene.from_dict(d)
    assert scene.ego.wheelbase_m is None and scene.speed_limit_mps is None
    assert scene.detections[0].vx_mps is None
    assert scene.traffic_light == TrafficLight("green", -2.0, None, None)
    assert schema_valid(d)


@pytest.mark.parametrize(
    "value", [0.1, 1 / 3, 5e-324, 2.0**-1074, 1e-300, 0.30000000000000004, -0.0, 199.99999999999997]
)
def test_json_text_round_trip_keeps_every_float_bit(value: float) -> None:
    d = base_dict()
    d["waypoints"] = [[value, value]]
    scene = Scene.from_dict(d)
    back = Scene.from_json(scene.to_json())
    assert back == scene
    assert math.copysign(1.0, back.waypoints[0][0]) == math.copysign(1.0, value)
    assert back.waypoints[0][0].hex() == value.hex()


def test_save_then_load_returns_an_equal_scene(tmp_path: pathlib.Path) -> None:
    scene = Scene.from_dict(base_dict())
    path = tmp_path / "scene.json"
    save_scene(scene, path)
    assert load_scene(path) == scene
    assert path.read_text(encoding="utf-8").endswith("}\n")
    assert json.loads(path.read_text(encoding="utf-8"))["schema"] == SCHEMA_ID


# ---------------------------------------------------------------------------------------------
# Round-trips over the strategy


@given(scenes())
def test_to_dict_then_from_dict_is_identity(scene: Scene) -> None:
    assert Scene.from_dict(scene.to_dict()) == scene


@given(scenes())
def test_to_json_then_from_json_is_identity(scene: Scene) -> None:
    assert Scene.from_json(scene.to_json()) == scene
    assert Scene.from_json(scene.to_json(indent=2).encode()) == scene


@settings(max_examples=30)
@given(scenes())
def test_save_then_load_is_identity(scene: Scene) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "s.json"
        save_scene(scene, path)
        assert load_scene(path) == scene


@given(scenes())
def test_strategy_scenes_are_valid_under_python_and_schema(scene: Scene) -> None:
    d = scene.to_dict()
    assert isinstance(scene, Scene)
    VALIDATOR.validate(d)
    # Re-running the constructor validation on the same values succeeds.
    assert dataclasses.replace(scene) == scene


def test_strategy_reaches_every_optional_part() -> None:
    """The first generated scene with every optional part (not shrunk: shrinking a scene this rich
    is most of the cost of finding it, and the test asks only that one is reached)."""
    no_shrink = settings(
        phases=[Phase.generate], max_examples=10_000, database=None, deadline=None, derandomize=True
    )
    rich = find(
        scenes(),
        lambda s: (
            len(s.detections) >= 2
            and len(s.radar) >= 1
            and s.traffic_light is not None
            and s.speed_limit_mps is not None
            and s.step is not None
            and s.episode is not None
            and s.ego.wheelbase_m is not None
            and any(d.vx_mps is not None for d in s.detections)
            and len(s.waypoints) >= 2
        ),
        settings=no_shrink,
    )
    assert rich.traffic_light is not None and len(rich.detections) >= 2


@pytest.mark.parametrize("cls", DETECTION_CLASSES)
def test_strategy_draws_every_detection_class(cls: str) -> None:
    found = find(detections(), lambda d: d.cls == cls)
    assert found.cls == cls


@pytest.mark.parametrize("state", TRAFFIC_LIGHT_STATES)
def test_strategy_draws_every_traffic_light_state(state: str) -> None:
    assert find(traffic_lights(), lambda t: t.state == state).state == state


def test_strategy_shrinks_to_the_simplest_scene() -> None:
    simplest = find(scenes(), lambda s: True)
    assert simplest == Scene(Ego(0.0), Command(0.0, 0.0), ((0.0, 0.0),))


# ---------------------------------------------------------------------------------------------
# Invalid input: every kind raises SceneError naming the dotted JSON path and the value.


def _set(path: tuple[Any, ...], value: Any) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        node: Any = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return mutate


def _delete(path: tuple[Any, ...]) -> Callable[[dict[str, Any]], None]:
    def mutate(d: dict[str, Any]) -> None:
        node: Any = d
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return mutate


NAN = float("nan")
INF = float("inf")

# (case id, mutation, expected field, expected value in the message or None, expressible in JSON)
INVALID: list[tuple[str, Callable[[dict[str, Any]], None], str, Any, bool]] = [
    ("nan_speed", _set(("ego", "speed_mps"), NAN), "ego.speed_mps", NAN, False),
    ("inf_u", _set(("proposal", "u"), INF), "proposal.u", INF, False),
    ("neg_inf_waypoint", _set(("waypoints", 0, 1), -INF), "waypoints[0][1]", -INF, False),
    ("nan_radar", _set(("radar", 0, "radial_velocity_mps"), NAN), "radar[0].radial_velocity_mps", NAN, False),
    ("negative_speed", _set(("ego", "speed_mps"), -0.5), "ego.speed_mps", -0.5, True),
    ("empty_waypoints", _set(("waypoints",), []), "waypoints", [], True),
    ("confidence_above_1", _set(("detections", 1, "confidence"), 1.5), "detections[1].confidence", 1.5, True),
    (
        "confidence_below_0",
        _set(("detections", 0, "confidence"), -0.01),
        "detections[0].confidence",
        -0.01,
        True,
    ),
    ("u_above_1", _set(("proposal", "u"), 1.0000000000000002), "proposal.u", 1.0000000000000002, True),
    ("s_below_minus_1", _set(("proposal", "s"), -1.5), "proposal.s", -1.5, True),
    ("unknown_class", _set(("detections", 1, "class"), "truck"), "detections[1].class", "truck", True),
    ("class_wrong_case", _set(("detections", 0, "class"), "Vehicle"), "detections[0].class", "Vehicle", True),
    ("unknown_light_state", _set(("traffic_light", "state"), "blue"), "traffic_light.state", "blue", True),
    ("negative_length", _set(("detections", 1, "length_m"), -0.5), "detections[1].length_m", -0.5, True),
    ("negative_width", _set(("detections", 0, "width_m"), -1.0), "detections[0].width_m", -1.0, True),
    (
        "tl_confidence_above_1",
        _set(("traffic_light", "confidence_bev"), 2),
        "traffic_light.confidence_bev",
        2,
        True,
    ),
    (
        "tl_detector_below_0",
        _set(("traffic_light", "confidence_detector"), -1),
        "traffic_light.confidence_detector",
        -1,
        True,
    ),
    ("zero_speed_limit", _set(("speed_limit_mps",), 0), "speed_limit_mps", 0, True),
    ("zero_wheelbase", _set(("ego", "wheelbase_m"), 0.0), "ego.wheelbase_m", 0.0, True),
    ("missing_speed", _delete(("ego", "speed_mps")), "ego.speed_mps", None, True),
    ("missing_proposal", _delete(("proposal",)), "proposal", None, True),
    ("missing_ego", _delete(("ego",)), "ego", None, True),
    ("missing_waypoints", _delete(("waypoints",)), "waypoints", None, True),
    ("missing_s", _delete(("proposal", "s")), "proposal.s", None, True),
    ("missing_class", _delete(("detections", 0, "class")), "detections[0].class", None, True),
    (
        "missing_radial_velocity",
        _delete(("radar", 0, "radial_velocity_mps")),
        "radar[0].radial_velocity_mps",
        None,
        True,
    ),
    ("missing_light_state", _delete(("traffic_light", "state")), "traffic_light.state", None, True),
    ("missing_stop_line", _delete(("traffic_light", "stop_line_m")), "traffic_light.stop_line_m", None, True),
    ("string_for_number", _set(("detections", 0, "x_m"), "20.0"), "detections[0].x_m", "20.0", True),
    ("bool_for_number", _set(("proposal", "u"), True), "proposal.u", True, True),
    ("null_for_required_number", _set(("ego", "speed_mps"), None), "ego.speed_mps", None, True),
    ("list_for_object", _set(("ego",), [8.5]), "ego", [8.5], True),
    ("string_for_waypoints", _set(("waypoints",), "ahead"), "waypoints", "ahead", True),
    ("waypoint_of_three", _set(("waypoints", 1), [1.0, 2.0, 3.0]), "waypoints[1]", [1.0, 2.0, 3.0], True),
    ("waypoint_as_string", _set(("waypoints", 0), "ab"), "waypoints[0]", "ab", True),
    ("waypoint_as_object", _set(("waypoints", 2), {"x": 1}), "waypoints[2]", {"x": 1}, True),
    ("waypoint_coordinate_string", _set(("waypoints", 0, 1), "0"), "waypoints[0][1]", "0", True),
    ("object_for_detections", _set(("detections",), {}), "detections", {}, True),
    ("null_detection", _set(("detections", 1), None), "detections[1]", None, True),
    ("string_for_radar_return", _set(("radar", 0), "r"), "radar[0]", "r", True),
    ("fractional_step", _set(("step",), 1.5), "step", 1.5, True),
    ("negative_step", _set(("step",), -1), "step", -1, True),
    ("string_step", _set(("step",), "3"), "step", "3", True),
    ("bool_step", _set(("step",), False), "step", False, True),
    ("number_episode", _set(("episode",), 5), "episode", 5, True),
    ("light_as_string", _set(("traffic_light",), "red"), "traffic_light", "red", True),
    ("wrong_schema", _set(("schema",), "nsguard-ref/scene/v2"), "schema", "nsguard-ref/scene/v2", True),
    ("unknown_top_key", _set(("weather",), "rain"), "weather", "rain", True),
    ("unknown_detection_key", _set(("detections", 0, "colour"), "red"), "detections[0].colour", "red", True),
    (
        "python_name_for_class",
        _set(("detections", 0, "cls"), "vehicle"),
        "detections[0].cls",
        "vehicle",
        True,
    ),
    ("unknown_ego_key", _set(("ego", "mass_kg"), 1500), "ego.mass_kg", 1500, True),
    ("unknown_light_key", _set(("traffic_light", "arrow"), "left"), "traffic_light.arrow", "left", True),
    ("unknown_radar_key", _set(("radar", 0, "rcs_dbsm"), 1.0), "radar[0].rcs_dbsm", 1.0, True),
    ("unknown_proposal_key", _set(("proposal", "brake"), 0.0), "proposal.brake", 0.0, True),
    ("vx_without_vy", _set(("detections", 1, "vx_mps"), 1.0), "detections[1].vy_mps", None, True),
    ("vy_null_with_vx", _set(("detections", 0, "vy_mps"), None), "detections[0].vy_mps", None, True),
]


@pytest.mark.parametrize(
    ("mutate", "field", "value"),
    [pytest.param(m, f, v, id=i) for i, m, f, v, _ in INVALID],
)
def test_invalid_input_raises_scene_error_naming_field_and_value(
    mutate: Callable[[dict[str, Any]], None], field: str, value: Any
) -> None:
    d = base_dict()
    mutate(d)
    with pytest.raises(SceneError) as info:
        Scene.from_dict(d)
    assert info.value.field == field
    message = str(info.value)
    assert message.startswith(field + ": ")
    if value is not None:
        assert repr(value) in message
    elif "missing" in info.value.reason:
        assert "<missing>" in message


@pytest.mark.parametrize("mutate", [pytest.param(m, id=i) for i, m, _, _, in_json in INVALID if in_json])
def test_schema_rejects_every_invalid_case_python_rejects(
    mutate: Callable[[dict[str, Any]], None],
) -> None:
    d = base_dict()
    mutate(d)
    assert not schema_valid(d)
    assert not python_valid(d)


def test_nan_and_inf_in_json_text_are_rejected_with_their_path() -> None:
    text = json.dumps(base_dict()).replace('"speed_mps": 8.5', '"speed_mps": NaN')
    with pytest.raises(SceneError) as info:
        Scene.from_json(text)
    assert info.value.field == "ego.speed_mps"
    text = json.dumps(base_dict()).replace('"u": 0.4', '"u": -Infinity')
    with pytest.raises(SceneError, match=r"proposal\.u: .*-inf"):
        Scene.from_json(text)
    # A literal that overflows to inf is caught too.
    text = json.dumps(base_dict()).replace('"x_m": 20.0', '"x_m": 1e400')
    with pytest.raises(SceneError, match=r"detections\[0\]\.x_m"):
        Scene.from_json(text)


def test_malformed_json_and_duplicate_keys_are_scene_errors() -> None:
    with pytest.raises(SceneError) as info:
        Scene.from_json('{"ego": ')
    assert info.value.field == "$" and "invalid JSON" in info.value.reason
    with pytest.raises(SceneError, match="duplicate key"):
        Scene.from_json('{"ego": {"speed_mps": 1, "speed_mps": 2}}')
    with pytest.raises(SceneError) as info:
        Scene.from_json("[1, 2]")
    assert info.value.field == "$"


def test_load_scene_error_notes_the_file(tmp_path: pathlib.Path) -> None:
    d = base_dict()
    d["detections"][1]["confidence"] = 7
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(d), encoding="utf-8")
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert info.value.field == "detections[1].confidence"
    assert any(str(path) in note for note in info.value.__notes__)


def test_first_error_in_layout_order_is_reported() -> None:
    d = base_dict()
    d["proposal"]["u"] = 3.0
    d["detections"][0]["confidence"] = 3.0
    with pytest.raises(SceneError) as info:
        Scene.from_dict(d)
    assert info.value.field == "proposal.u"


# ---------------------------------------------------------------------------------------------
# Direct construction validates too (fields named by attribute).


def test_constructor_errors_name_the_attribute() -> None:
    with pytest.raises(SceneError) as info:
        Command(1.5, 0.0)
    assert info.value.field == "u"
    with pytest.raises(SceneError) as info:
        Detection(1.0, 0.0, "truck", 0.5, 1.0, 1.0)  # type: ignore[arg-type]
    assert info.value.field == "cls"
    with pytest.raises(SceneError) as info:
        Detection(1.0, 0.0, "vehicle", 0.5, 1.0, 1.0, vx_mps=1.0)
    assert info.value.field == "vy_mps"
    with pytest.raises(SceneError) as info:
        Ego(float("nan"))
    assert info.value.field == "speed_mps"
    with pytest.raises(SceneError) as info:
        TrafficLight("amber", 10.0)  # type: ignore[arg-type]
    assert info.value.field == "state"


def test_scene_constructor_checks_nested_types_and_waypoints() -> None:
    ego, x0 = Ego(1.0), Command(0.0, 0.0)
    with pytest.raises(SceneError) as info:
        Scene(ego, x0, ())
    assert info.value.field == "waypoints"
    with pytest.raises(SceneError) as info:
        Scene(ego, x0, ((1.0, 0.0), (2.0, float("inf"))))
    assert info.value.field == "waypoints[1][1]"
    with pytest.raises(SceneError) as info:
        Scene(ego, x0, ((1.0, 0.0),), detections=({"x_m": 1.0},))  # type: ignore[arg-type]
    assert info.value.field == "detections[0]"
    with pytest.raises(SceneError) as info:
        Scene({"speed_mps": 1.0}, x0, ((1.0, 0.0),))  # type: ignore[arg-type]
    assert info.value.field == "ego"
    with pytest.raises(SceneError) as info:
        Scene(ego, x0, ((1.0, 0.0),), step=True)
    assert info.value.field == "step"
    with pytest.raises(SceneError) as info:
        dataclasses.replace(Scene(ego, x0, ((1.0, 0.0),)), speed_limit_mps=-1.0)
    assert info.value.field == "speed_limit_mps"


def test_constructor_normalises_sequences_and_numpy_values() -> None:
    scene = Scene(
        Ego(np.float32(2.5)),  # type: ignore[arg-type]
        Command(np.float64(0.5), 0),
        np.array([[1.0, 0.0], [2.0, 0.5]], dtype=np.float32),  # type: ignore[arg-type]
        detections=[Detection(1, 0, "static", 1, 0, 0)],  # type: ignore[arg-type]
        step=np.int64(3),  # type: ignore[arg-type]
    )
    assert scene.waypoints == ((1.0, 0.0), (2.0, 0.5))
    assert all(type(c) is float for point in scene.waypoints for c in point)
    assert type(scene.ego.speed_mps) is float and type(scene.proposal.u) is float
    assert isinstance(scene.detections, tuple) and type(scene.step) is int
    assert hash(scene) == hash(dataclasses.replace(scene))
    with pytest.raises(SceneError):
        Ego(np.bool_(True))  # type: ignore[arg-type]


def test_scene_values_are_frozen_and_slotted() -> None:
    scene = Scene.from_dict(base_dict())
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.step = 1  # type: ignore[misc]
    assert not hasattr(scene, "__dict__") and not hasattr(scene.detections[0], "__dict__")


def test_component_from_dict_uses_local_field_names() -> None:
    assert Command.from_dict({"u": -1, "s": 0}) == Command(-1.0, 0.0)
    with pytest.raises(SceneError) as info:
        Detection.from_dict({**base_dict()["detections"][0], "class": "cat"})
    assert info.value.field == "class"
    assert RadarReturn.from_dict({"x_m": 1, "y_m": 2, "radial_velocity_mps": 0}).y_m == 2.0
    assert TrafficLight.from_dict({"state": "none", "stop_line_m": 0}).state == "none"
    assert Ego.from_dict({"speed_mps": 1}).to_dict() == {"speed_mps": 1.0}


# ---------------------------------------------------------------------------------------------
# Schema: well-formed, describes exactly the Python layout, agrees with the Python validator.


def test_schema_is_valid_draft_2020_12() -> None:
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    jsonschema.Draft202012Validator.check_schema(SCHEMA)


def test_schema_keys_and_enums_match_the_dataclasses() -> None:
    defs = SCHEMA["$defs"]

    def keys(cls: type) -> set[str]:
        return {{"cls": "class"}.get(f.name, f.name) for f in dataclasses.fields(cls)}

    assert set(defs["command"]["properties"]) == keys(Command)
    assert set(defs["ego"]["properties"]) == keys(Ego)
    assert set(defs["detection"]["properties"]) == keys(Detection)
    assert set(defs["radar_return"]["properties"]) == keys(RadarReturn)
    assert set(defs["traffic_light"]["properties"]) == keys(TrafficLight)
    assert set(SCHEMA["properties"]) == keys(Scene) | {"schema"}
    assert tuple(defs["detection"]["properties"]["class"]["enum"]) == DETECTION_CLASSES
    assert tuple(defs["traffic_light"]["properties"]["state"]["enum"]) == TRAFFIC_LIGHT_STATES
    assert SCHEMA["properties"]["schema"]["const"] == SCHEMA_ID


def test_schema_and_python_accept_the_valid_variants() -> None:
    variants = [base_dict()]
    d = base_dict()
    del d["detections"], d["radar"], d["traffic_light"], d["speed_limit_mps"], d["episode"], d["step"]
    variants.append(d)
    d = base_dict()
    d.update(schema=SCHEMA_ID, step=3.0, speed_limit_mps=1e-300)
    d["proposal"] = {"u": -1, "s": 1}
    variants.append(d)
    d = base_dict()
    d["traffic_light"] = None
    d["detections"][0]["vx_mps"] = None
    d["detections"][0]["vy_mps"] = None
    variants.append(d)
    d = base_dict()
    d["ego"]["speed_mps"] = 0
    d["detections"][1].update(confidence=0, length_m=0, width_m=0)
    d["traffic_light"].update(confidence_bev=1, confidence_detector=0, stop_line_m=-5)
    variants.append(d)
    for v in variants:
        assert schema_valid(v), v
        assert python_valid(v), v


JSON_SCALARS = (
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**6), max_value=10**6)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.sampled_from([*DETECTION_CLASSES, *TRAFFIC_LIGHT_STATES, SCHEMA_ID, "", "x"])
)
JSON_VALUES = st.recursive(
    JSON_SCALARS,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=3), inner, max_size=2),
    max_leaves=4,
)


def _locations(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [path] if path else []
    if isinstance(node, dict):
        for key, child in node.items():
            out += _locations(child, (*path, key))
    elif isinstance(node, list):
        for i, child in enumerate(node):
            out += _locations(child, (*path, i))
    return out


@settings(max_examples=400)
@given(scenes(), st.data())
def test_schema_and_python_validator_agree_on_mutated_scenes(scene: Scene, data: st.DataObject) -> None:
    d = scene.to_dict()
    d["traffic_light"] = d.get("traffic_light")  # sometimes an explicit null
    locations = _locations(d)
    path = data.draw(st.sampled_from(locations), label="path")
    action = data.draw(st.sampled_from(["replace", "delete", "add_key"]), label="action")
    mutated = copy.deepcopy(d)
    node: Any = mutated
    for key in path[:-1]:
        node = node[key]
    if action == "replace":
        node[path[-1]] = data.draw(JSON_VALUES, label="value")
    elif action == "delete":
        del node[path[-1]]
    else:
        target = node[path[-1]]
        if isinstance(target, dict):
            target[data.draw(st.text(max_size=8), label="key")] = data.draw(JSON_SCALARS)
    assert schema_valid(mutated) == python_valid(mutated), mutated


# ---------------------------------------------------------------------------------------------
# Spec location


def test_scene_schema_comes_from_the_checkout_spec_folder() -> None:
    path = _resources.spec_path("scene.schema.json")
    assert path == pathlib.Path(__file__).resolve().parents[1] / "spec" / "scene.schema.json"
    assert scene_schema() == json.loads(path.read_text(encoding="utf-8"))
    assert scene_schema() is not scene_schema()


def test_spec_path_prefers_installed_package_data(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "_data" / "spec" / "vectors").mkdir(parents=True)
    installed = tmp_path / "_data" / "spec" / "vectors" / "only-installed.json"
    installed.write_text("{}", encoding="utf-8")
    monkeypatch.setattr(_resources.importlib.resources, "files", lambda _pkg: tmp_path)
    assert _resources.spec_dirs()[0] == tmp_path / "_data" / "spec"
    assert _resources.spec_path("vectors/only-installed.json") == installed
    # A file the installed folder lacks is still found in the checkout.
    checkout = pathlib.Path(__file__).resolve().parents[1] / "spec"
    assert _resources.spec_path("scene.schema.json") == checkout / "scene.schema.json"


def test_spec_path_names_every_folder_searched_when_missing() -> None:
    with pytest.raises(FileNotFoundError, match=r"no-such-file\.json") as info:
        _resources.spec_path("no-such-file.json")
    for folder in _resources.spec_dirs():
        assert str(folder) in str(info.value)

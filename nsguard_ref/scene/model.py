"""The scene's dataclasses (:class:`Scene`, :class:`Command`, :class:`Ego`, :class:`Detection`,
:class:`RadarReturn`, :class:`TrafficLight`) and their JSON readers (:func:`parse_scene`).

Each ``from_dict`` is its reader, so the two stay in one module: the readers check the structure
(objects, keys from :mod:`nsguard_ref.scene_fields`, arrays), the constructors the values
(:mod:`~nsguard_ref.scene.checks`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Final, Literal, TypeVar, get_args

from nsguard_ref import scene_fields
from nsguard_ref.domain import MAX_WAYPOINTS
from nsguard_ref.errors import SceneError
from nsguard_ref.jsonio import loads
from nsguard_ref.scene.checks import (
    POINT_X,
    POINT_Y,
    as_array,
    at_path,
    choice,
    finite_number,
    in_domain,
    is_array,
    non_negative,
    object_fields,
    optional_value,
    positive,
    probability,
    ranged,
    set_field,
    signed_unit,
    step_index,
)
from nsguard_ref.scene_fields import keys

_T = TypeVar("_T")

SCHEMA_ID: Final = scene_fields.SCHEMA_ID
"""Value of the ``schema`` key written on output (optional on input, checked when present)."""


DetectionClass = Literal["vehicle", "pedestrian", "bicycle", "static", "unknown"]


DETECTION_CLASSES: Final[tuple[DetectionClass, ...]] = get_args(DetectionClass)
"""Detection classes, in this order (``static`` covers obstacles such as cones and barriers)."""


TrafficLightState = Literal["red", "yellow", "green", "none"]


TRAFFIC_LIGHT_STATES: Final[tuple[TrafficLightState, ...]] = get_args(TrafficLightState)
"""Traffic-light states; ``none`` means a light is present but shows no usable state."""


# --------------------------------------------------------------------------------------------
# The model.


@dataclass(frozen=True, slots=True)
class Command:
    r"""A control command :math:`x = [u, s]^\top \in [-1, 1]^2` (paper Eq. 1).

    .. math:: u = \tau - \beta

    Parameters
    ----------
    u : float
        Signed longitudinal command, dimensionless, in [-1, 1]: throttle minus brake. Positive
        accelerates, negative brakes; ``u = -1`` is full brake.
    s : float
        Steering command, dimensionless, in [-1, 1]; **positive to the left** (counter-clockwise,
        towards +y of the ego frame). CARLA's ``steer`` has the opposite sign, see
        :mod:`nsguard_ref.adapters.carla`.

    Raises
    ------
    SceneError
        If either value is not a finite number in [-1, 1] (``field`` is ``"u"`` or ``"s"``).
    """

    u: float
    s: float

    def __post_init__(self) -> None:
        set_field(self, "u", signed_unit(self.u, "u"))
        set_field(self, "s", signed_unit(self.s, "s"))

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON object ``{"u": ..., "s": ...}``."""
        return {"u": self.u, "s": self.s}

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> Command:
        """Read ``{"u": ..., "s": ...}``; raise :class:`SceneError` naming the bad field."""
        return _parse_command(d, "")


@dataclass(frozen=True, slots=True)
class Ego:
    """The ego vehicle's state.

    Parameters
    ----------
    speed_mps : float
        Forward speed :math:`v_{ego}` in m/s, >= 0 (the guard does not model reversing).
    wheelbase_m : float or None
        Wheelbase override :math:`L` in m, > 0; ``None`` uses the parameter profile's value.
    """

    speed_mps: float
    wheelbase_m: float | None = None

    def __post_init__(self) -> None:
        set_field(
            self,
            "speed_mps",
            in_domain(
                non_negative(self.speed_mps, "speed_mps"), self.speed_mps, "speed_mps", "ego.speed_mps"
            ),
        )
        set_field(
            self,
            "wheelbase_m",
            optional_value(ranged(positive, "ego.wheelbase_m"), self.wheelbase_m, "wheelbase_m"),
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON object; ``wheelbase_m`` is omitted when ``None``."""
        d: dict[str, Any] = {"speed_mps": self.speed_mps}
        if self.wheelbase_m is not None:
            d["wheelbase_m"] = self.wheelbase_m
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> Ego:
        """Read the JSON object; raise :class:`SceneError` naming the bad field."""
        return _parse_ego(d, "")


@dataclass(frozen=True, slots=True)
class Detection:
    r"""One detected object (an element of the paper's :math:`\mathbf{K}`), in the ego frame.

    Parameters
    ----------
    x_m : float
        Longitudinal position of the object's centre in m (positive ahead of the ego).
    y_m : float
        Lateral position of the object's centre in m (positive to the ego's left).
    cls : str
        One of :data:`DETECTION_CLASSES`. Serialised under the JSON key ``class``.
    confidence : float
        Detector confidence, dimensionless, in [0, 1].
    length_m : float
        Extent along the object's heading in m, >= 0.
    width_m : float
        Extent across the object's heading in m, >= 0.
    vx_mps : float or None
        Velocity along ego x in m/s (absolute, ego frame), or ``None`` if the detector gives none.
    vy_mps : float or None
        Velocity along ego y in m/s (positive to the left). ``vx_mps`` and ``vy_mps`` are given
        together or not at all.
    """

    x_m: float
    y_m: float
    cls: DetectionClass
    confidence: float
    length_m: float
    width_m: float
    vx_mps: float | None = None
    vy_mps: float | None = None

    def __post_init__(self) -> None:
        set_field(self, "x_m", ranged(finite_number, "detection.x_m")(self.x_m, "x_m"))
        set_field(self, "y_m", ranged(finite_number, "detection.y_m")(self.y_m, "y_m"))
        set_field(self, "cls", choice(self.cls, "cls", DETECTION_CLASSES))
        set_field(self, "confidence", probability(self.confidence, "confidence"))
        set_field(self, "length_m", ranged(non_negative, "detection.length_m")(self.length_m, "length_m"))
        set_field(self, "width_m", ranged(non_negative, "detection.width_m")(self.width_m, "width_m"))
        set_field(
            self, "vx_mps", optional_value(ranged(finite_number, "detection.vx_mps"), self.vx_mps, "vx_mps")
        )
        set_field(
            self, "vy_mps", optional_value(ranged(finite_number, "detection.vy_mps"), self.vy_mps, "vy_mps")
        )
        if (self.vx_mps is None) != (self.vy_mps is None):
            missing = "vx_mps" if self.vx_mps is None else "vy_mps"
            raise SceneError(missing, None, "vx_mps and vy_mps must be given together")

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON object (key ``class`` for :attr:`cls`; absent velocity omitted)."""
        d: dict[str, Any] = {
            "x_m": self.x_m,
            "y_m": self.y_m,
            "class": self.cls,
            "confidence": self.confidence,
            "length_m": self.length_m,
            "width_m": self.width_m,
        }
        if self.vx_mps is not None:
            d["vx_mps"] = self.vx_mps
            d["vy_mps"] = self.vy_mps
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> Detection:
        """Read the JSON object; raise :class:`SceneError` naming the bad field."""
        return _parse_detection(d, "")


@dataclass(frozen=True, slots=True)
class RadarReturn:
    r"""One radar return (an element of the paper's :math:`\mathbf{V}`), in the ego frame.

    Parameters
    ----------
    x_m : float
        Longitudinal position in m (positive ahead).
    y_m : float
        Lateral position in m (positive to the left).
    radial_velocity_mps : float
        Range rate relative to the ego in m/s; **negative = closing** (the range shrinks).
    """

    x_m: float
    y_m: float
    radial_velocity_mps: float

    def __post_init__(self) -> None:
        set_field(self, "x_m", ranged(finite_number, "radar_return.x_m")(self.x_m, "x_m"))
        set_field(self, "y_m", ranged(finite_number, "radar_return.y_m")(self.y_m, "y_m"))
        set_field(
            self,
            "radial_velocity_mps",
            ranged(finite_number, "radar_return.radial_velocity_mps")(
                self.radial_velocity_mps, "radial_velocity_mps"
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON object."""
        return {"x_m": self.x_m, "y_m": self.y_m, "radial_velocity_mps": self.radial_velocity_mps}

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> RadarReturn:
        """Read the JSON object; raise :class:`SceneError` naming the bad field."""
        return _parse_radar(d, "")


@dataclass(frozen=True, slots=True)
class TrafficLight:
    r"""The traffic light governing the ego's path (read from the BEV map :math:`\mathbf{B}`).

    Parameters
    ----------
    state : str
        One of :data:`TRAFFIC_LIGHT_STATES` (``"none"``: a light without a usable state).
    stop_line_m : float
        Distance in m along the path from the ego's reference point to the stop line; negative
        once the line has been passed.
    confidence_bev : float or None
        Confidence of the state from the BEV head, in [0, 1]; the primary source for R3.
    confidence_detector : float or None
        Confidence of the state from the object detector, in [0, 1]; R3's fallback when
        ``confidence_bev`` is ``None``.
    """

    state: TrafficLightState
    stop_line_m: float
    confidence_bev: float | None = None
    confidence_detector: float | None = None

    def __post_init__(self) -> None:
        set_field(self, "state", choice(self.state, "state", TRAFFIC_LIGHT_STATES))
        set_field(
            self,
            "stop_line_m",
            ranged(finite_number, "traffic_light.stop_line_m")(self.stop_line_m, "stop_line_m"),
        )
        set_field(self, "confidence_bev", optional_value(probability, self.confidence_bev, "confidence_bev"))
        set_field(
            self,
            "confidence_detector",
            optional_value(probability, self.confidence_detector, "confidence_detector"),
        )

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON object; absent confidences are omitted."""
        d: dict[str, Any] = {"state": self.state, "stop_line_m": self.stop_line_m}
        if self.confidence_bev is not None:
            d["confidence_bev"] = self.confidence_bev
        if self.confidence_detector is not None:
            d["confidence_detector"] = self.confidence_detector
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> TrafficLight:
        """Read the JSON object; raise :class:`SceneError` naming the bad field."""
        return _parse_traffic_light(d, "")


@dataclass(frozen=True, slots=True)
class Scene:
    r"""Everything the guard reads at one step: ego state, proposal and scene state (Eq. 3).

    Parameters
    ----------
    ego : Ego
        The ego vehicle's state.
    proposal : Command
        The policy's nominal command :math:`x_0 = [u_0, s_0]^\top` (Eq. 2).
    waypoints : tuple of (float, float)
        The planned path :math:`\mathbf{W} = (w_1, \dots, w_T)`, :math:`T \ge 1`, each
        ``(x_m, y_m)`` in the ego frame (x forward, y left, m). The path of Eq. 5 prepends the
        origin. Lists and numpy arrays are accepted and stored as tuples of floats.
    detections : tuple of Detection
        Detected objects :math:`\mathbf{K}`.
    radar : tuple of RadarReturn
        Radar returns :math:`\mathbf{V}`.
    traffic_light : TrafficLight or None
        The light governing the path; ``None`` = no light.
    speed_limit_mps : float or None
        Posted speed limit in m/s, > 0; ``None`` = unknown (the profile's urban ceiling applies).
    episode : str or None
        Episode id in traces, so stateful rules replay in order.
    step : int or None
        Step index within the episode, >= 0.

    Raises
    ------
    SceneError
        On any invalid value; ``field`` is the dotted JSON path (``waypoints[0][1]``).

    Notes
    -----
    ``dataclasses.replace(scene, ...)`` re-runs the validation.
    """

    ego: Ego
    proposal: Command
    waypoints: tuple[tuple[float, float], ...]
    detections: tuple[Detection, ...] = ()
    radar: tuple[RadarReturn, ...] = ()
    traffic_light: TrafficLight | None = None
    speed_limit_mps: float | None = None
    episode: str | None = None
    step: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.ego, Ego):
            raise SceneError("ego", self.ego, "expected an Ego")
        if not isinstance(self.proposal, Command):
            raise SceneError("proposal", self.proposal, "expected a Command")
        set_field(self, "waypoints", _waypoints(self.waypoints))
        set_field(self, "detections", _instances(self.detections, "detections", Detection))
        set_field(self, "radar", _instances(self.radar, "radar", RadarReturn))
        if self.traffic_light is not None and not isinstance(self.traffic_light, TrafficLight):
            raise SceneError("traffic_light", self.traffic_light, "expected a TrafficLight or None")
        set_field(
            self,
            "speed_limit_mps",
            optional_value(
                ranged(positive, "scene.speed_limit_mps"), self.speed_limit_mps, "speed_limit_mps"
            ),
        )
        if self.episode is not None and not isinstance(self.episode, str):
            raise SceneError("episode", self.episode, "expected a string or None")
        set_field(self, "step", optional_value(step_index, self.step, "step"))

    # JSON ------------------------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Return the JSON object of ``spec/scene.schema.json`` (with ``"schema"`` set).

        Optional scalars that are ``None`` are omitted; ``detections`` and ``radar`` are always
        written (possibly empty).
        """
        d: dict[str, Any] = {
            "schema": SCHEMA_ID,
            "ego": self.ego.to_dict(),
            "proposal": self.proposal.to_dict(),
            "waypoints": [[x, y] for x, y in self.waypoints],
            "detections": [det.to_dict() for det in self.detections],
            "radar": [ret.to_dict() for ret in self.radar],
        }
        if self.traffic_light is not None:
            d["traffic_light"] = self.traffic_light.to_dict()
        if self.speed_limit_mps is not None:
            d["speed_limit_mps"] = self.speed_limit_mps
        if self.episode is not None:
            d["episode"] = self.episode
        if self.step is not None:
            d["step"] = self.step
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, object]) -> Scene:
        """Read a scene from its JSON object (as produced by :func:`json.load`).

        Parameters
        ----------
        d : Mapping
            The JSON object; see ``spec/scene.schema.json``.

        Returns
        -------
        Scene

        Raises
        ------
        SceneError
            The first invalid value in layout order; ``field`` is its dotted JSON path
            (``detections[2].confidence``), the message includes the value.
        """
        return parse_scene(d)

    def to_json(self, indent: int | None = None) -> str:
        """Return the scene as JSON text (floats by ``repr``, so the text round-trips exactly)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False, ensure_ascii=False)

    @classmethod
    def from_json(cls, text: str | bytes) -> Scene:
        """Parse JSON text with :func:`nsguard_ref.jsonio.loads` (malformed JSON, duplicate keys,
        NaN/Infinity, huge integers, bad UTF-8 raise :class:`SceneError` with field ``$``)."""
        return parse_scene(loads(text))


def _is_float_pair(p: object) -> bool:
    return (
        type(p) is tuple
        and len(p) == 2
        and type(p[0]) is float
        and type(p[1]) is float
        and POINT_X.lo <= p[0] <= POINT_X.hi
        and POINT_Y.lo <= p[1] <= POINT_Y.hi
    )


def _waypoints(value: object) -> tuple[tuple[float, float], ...]:
    # Already normalised (a Scene being re-validated): nothing to convert.
    if (
        type(value) is tuple
        and value
        and len(value) <= MAX_WAYPOINTS
        and all(_is_float_pair(p) for p in value)
    ):
        return value
    items = as_array(value, "waypoints", "[x_m, y_m] pairs")
    if len(items) == 0:
        raise SceneError("waypoints", value, "must hold at least one waypoint (T >= 1)")
    if len(items) > MAX_WAYPOINTS:
        raise SceneError(
            "waypoints", f"{len(items)} waypoints", f"at most {MAX_WAYPOINTS} (spec/scene.schema.json)"
        )
    points: list[tuple[float, float]] = []
    for i, point in enumerate(items):
        if type(point) is list and len(point) == 2:
            x, y = point
            if (
                type(x) is float
                and type(y) is float
                and POINT_X.lo <= x <= POINT_X.hi
                and POINT_Y.lo <= y <= POINT_Y.hi
            ):
                points.append((x, y))
                continue
        field = f"waypoints[{i}]"
        if not is_array(point) or len(point) != 2:
            raise SceneError(field, point, "expected an [x_m, y_m] pair")
        x, y = point
        points.append(
            (
                in_domain(finite_number(x, field + "[0]"), x, field + "[0]", "point.x_m"),
                in_domain(finite_number(y, field + "[1]"), y, field + "[1]", "point.y_m"),
            )
        )
    return tuple(points)


def _instances(value: object, field: str, kind: type[_T]) -> tuple[_T, ...]:
    items = as_array(value, field, f"{kind.__name__} values")
    checked: list[_T] = []
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise SceneError(f"{field}[{i}]", item, f"expected a {kind.__name__}")
        checked.append(item)
    return tuple(checked)


# --------------------------------------------------------------------------------------------
# JSON readers. They check structure (object, keys, arrays); the constructors check values.


def _parse_command(obj: object, path: str) -> Command:
    f = object_fields(obj, path, *keys("command"))
    with at_path(path):
        return Command(u=f["u"], s=f["s"])


def _parse_ego(obj: object, path: str) -> Ego:
    f = object_fields(obj, path, *keys("ego"))
    with at_path(path):
        return Ego(speed_mps=f["speed_mps"], wheelbase_m=f.get("wheelbase_m"))


def _parse_detection(obj: object, path: str) -> Detection:
    f = object_fields(obj, path, *keys("detection"))
    with at_path(path):
        return Detection(
            x_m=f["x_m"],
            y_m=f["y_m"],
            cls=f["class"],
            confidence=f["confidence"],
            length_m=f["length_m"],
            width_m=f["width_m"],
            vx_mps=f.get("vx_mps"),
            vy_mps=f.get("vy_mps"),
        )


def _parse_radar(obj: object, path: str) -> RadarReturn:
    f = object_fields(obj, path, *keys("radar_return"))
    with at_path(path):
        return RadarReturn(x_m=f["x_m"], y_m=f["y_m"], radial_velocity_mps=f["radial_velocity_mps"])


def _parse_traffic_light(obj: object, path: str) -> TrafficLight:
    f = object_fields(obj, path, *keys("traffic_light"))
    with at_path(path):
        return TrafficLight(
            state=f["state"],
            stop_line_m=f["stop_line_m"],
            confidence_bev=f.get("confidence_bev"),
            confidence_detector=f.get("confidence_detector"),
        )


_P = TypeVar("_P")


def _parse_list(value: object, path: str, parse: Callable[[object, str], _P]) -> tuple[_P, ...]:
    if not isinstance(value, list | tuple):
        raise SceneError(path, value, f"expected an array, not {type(value).__name__}")
    return tuple(parse(item, f"{path}[{i}]") for i, item in enumerate(value))


def parse_scene(obj: object) -> Scene:
    """Read a scene from its parsed JSON object; :class:`SceneError` names the bad field."""
    f = object_fields(obj, "", *keys("scene"))
    if "schema" in f and f["schema"] != SCHEMA_ID:
        raise SceneError("schema", f["schema"], f"unsupported scene schema; expected {SCHEMA_ID!r}")
    ego = _parse_ego(f["ego"], "ego")
    proposal = _parse_command(f["proposal"], "proposal")
    waypoints = f["waypoints"]
    if not isinstance(waypoints, list | tuple):
        raise SceneError("waypoints", waypoints, f"expected an array, not {type(waypoints).__name__}")
    waypoints = _waypoints(waypoints)
    detections = _parse_list(f.get("detections", []), "detections", _parse_detection)
    radar = _parse_list(f.get("radar", []), "radar", _parse_radar)
    light = f.get("traffic_light")
    traffic_light = None if light is None else _parse_traffic_light(light, "traffic_light")
    return Scene(
        ego=ego,
        proposal=proposal,
        waypoints=waypoints,
        detections=detections,
        radar=radar,
        traffic_light=traffic_light,
        speed_limit_mps=f.get("speed_limit_mps"),
        episode=f.get("episode"),
        step=f.get("step"),
    )

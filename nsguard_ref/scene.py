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
import math
import numbers
import os
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Final, Literal, TypeGuard, TypeVar, get_args

from nsguard_ref import scene_fields
from nsguard_ref._resources import spec_path
from nsguard_ref.domain import MAX_WAYPOINTS, RANGES, Range
from nsguard_ref.errors import SceneError
from nsguard_ref.jsonio import loads, read_json_file
from nsguard_ref.scene_fields import keys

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

SCHEMA_ID: Final = scene_fields.SCHEMA_ID
"""Value of the ``schema`` key written on output (optional on input, checked when present)."""

DetectionClass = Literal["vehicle", "pedestrian", "bicycle", "static", "unknown"]
DETECTION_CLASSES: Final[tuple[DetectionClass, ...]] = get_args(DetectionClass)
"""Detection classes, in this order (``static`` covers obstacles such as cones and barriers)."""

TrafficLightState = Literal["red", "yellow", "green", "none"]
TRAFFIC_LIGHT_STATES: Final[tuple[TrafficLightState, ...]] = get_args(TrafficLightState)
"""Traffic-light states; ``none`` means a light is present but shows no usable state."""


# --------------------------------------------------------------------------------------------
# Validation helpers. Each returns the normalised value or raises SceneError naming ``field``.


class _Missing:
    """Sentinel for a required JSON key that is absent (shown as ``<missing>`` in messages)."""

    def __repr__(self) -> str:
        return "<missing>"


_MISSING: Final = _Missing()


def _number(value: object, field: str) -> float:
    if type(value) is float:  # the common case first: a parsed JSON number
        if value - value == 0.0:  # finite (NaN and ±inf give NaN here)
            return value
        raise SceneError(field, value, "must be a finite number (NaN and ±inf are not allowed)")
    # bool is a numbers.Integral in Python, but true/false is not a number in the JSON layout.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(field, value, f"expected a number, not {type(value).__name__}")
    try:
        result = float(value)
    except (OverflowError, ValueError, TypeError) as exc:
        raise SceneError(field, value, f"not representable as a float ({exc})") from None
    if not math.isfinite(result):
        raise SceneError(field, value, "must be a finite number (NaN and ±inf are not allowed)")
    return result


def _signed_unit(value: object, field: str) -> float:
    x = _number(value, field)
    if not -1.0 <= x <= 1.0:
        raise SceneError(field, value, "must lie in [-1, 1]")
    return x


def _probability(value: object, field: str) -> float:
    x = _number(value, field)
    if not 0.0 <= x <= 1.0:
        raise SceneError(field, value, "must lie in [0, 1]")
    return x


def _non_negative(value: object, field: str) -> float:
    x = _number(value, field)
    if x < 0.0:
        raise SceneError(field, value, "must be >= 0")
    return x


def _positive(value: object, field: str) -> float:
    x = _number(value, field)
    if x <= 0.0:
        raise SceneError(field, value, "must be > 0")
    return x


_T = TypeVar("_T")


def _unit_of(field: str) -> str:
    for suffix, unit in (("_mps", " m/s"), ("_m", " m")):
        if field.endswith(suffix):
            return unit
    return ""


def _in_domain(x: float, value: object, field: str, key: str) -> float:
    """``x`` if it lies in the physical range ``RANGES[key]`` (spec/scene.schema.json), else raise."""
    r: Range = RANGES[key]
    if r.contains(x):
        return x
    raise SceneError(
        field,
        value,
        f"outside the physical domain {r.text}{_unit_of(field)} (spec/scene.schema.json)",
    )


def _ranged(check: Callable[[object, str], float], key: str) -> Callable[[object, str], float]:
    """``check`` followed by the physical-range check of ``key``."""

    def run(value: object, field: str) -> float:
        return _in_domain(check(value, field), value, field, key)

    return run


_PX: Final = RANGES["point.x_m"]
_PY: Final = RANGES["point.y_m"]


def _optional(check: Callable[[object, str], _T], value: object, field: str) -> _T | None:
    return None if value is None else check(value, field)


def _choice(value: object, field: str, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise SceneError(field, value, f"expected a string, not {type(value).__name__}")
    if value not in choices:
        raise SceneError(field, value, f"unknown value; expected one of: {', '.join(choices)}")
    return value


def _count(value: object, field: str) -> int:
    # JSON Schema's "integer" admits 3.0, so an integral float is accepted and normalised.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise SceneError(field, value, f"expected an integer, not {type(value).__name__}")
    if isinstance(value, numbers.Integral):
        result = int(value)
    else:
        x = _number(value, field)
        if not x.is_integer():
            raise SceneError(field, value, "expected an integer")
        result = int(x)
    if result < 0:
        raise SceneError(field, value, "must be >= 0")
    return result


def _step(value: object, field: str) -> int:
    n = _count(value, field)
    if not RANGES["scene.step"].contains(n):
        raise SceneError(field, value, f"outside {RANGES['scene.step'].text} (spec/scene.schema.json)")
    return n


def _is_array(value: object) -> TypeGuard[Sequence[object]]:
    return isinstance(value, Sequence) and not isinstance(value, (str, bytes, bytearray))


def _as_array(value: object, field: str, what: str) -> Sequence[object]:
    # numpy arrays are not Sequences; accept them through tolist() (which also yields floats).
    tolist = getattr(value, "tolist", None)
    if callable(tolist) and not isinstance(value, (str, bytes, bytearray)):
        value = tolist()
    if not isinstance(value, Sequence) or isinstance(value, (str, bytes, bytearray)):
        raise SceneError(field, value, f"expected an array of {what}, not {type(value).__name__}")
    return value


def _set(obj: object, name: str, value: object) -> None:
    # Normalising a field of a frozen dataclass inside __post_init__.
    object.__setattr__(obj, name, value)


def _join(path: str, key: str) -> str:
    if not path:
        return key
    return path + key if key.startswith("[") else f"{path}.{key}"


# Python attribute -> JSON key, where they differ (``class`` is a keyword).
_JSON_KEY: Final = {"cls": "class"}


@contextmanager
def _at(path: str) -> Iterator[None]:
    """Re-raise a constructor's SceneError with its field prefixed by the JSON path ``path``."""
    try:
        yield
    except SceneError as exc:
        head, sep, rest = exc.field.partition(".")
        field = _JSON_KEY.get(head, head) + sep + rest
        raise SceneError(_join(path, field), exc.value, exc.reason) from None


def _fields(
    obj: object, path: str, required: tuple[str, ...], optional: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Check that ``obj`` is a JSON object with exactly the allowed keys; return its items."""
    if not isinstance(obj, Mapping):
        raise SceneError(path or "$", obj, f"expected an object, not {type(obj).__name__}")
    allowed = required + optional
    for key in obj:
        if not isinstance(key, str):
            raise SceneError(path or "$", key, "object keys must be strings")
        if key not in allowed:
            raise SceneError(_join(path, key), obj[key], f"unknown key; allowed keys: {', '.join(allowed)}")
    for key in required:
        if key not in obj:
            raise SceneError(_join(path, key), _MISSING, "required field is missing")
    return {key: obj[key] for key in allowed if key in obj}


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
        _set(self, "u", _signed_unit(self.u, "u"))
        _set(self, "s", _signed_unit(self.s, "s"))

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
        _set(
            self,
            "speed_mps",
            _in_domain(
                _non_negative(self.speed_mps, "speed_mps"), self.speed_mps, "speed_mps", "ego.speed_mps"
            ),
        )
        _set(
            self,
            "wheelbase_m",
            _optional(_ranged(_positive, "ego.wheelbase_m"), self.wheelbase_m, "wheelbase_m"),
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
        _set(self, "x_m", _ranged(_number, "detection.x_m")(self.x_m, "x_m"))
        _set(self, "y_m", _ranged(_number, "detection.y_m")(self.y_m, "y_m"))
        _set(self, "cls", _choice(self.cls, "cls", DETECTION_CLASSES))
        _set(self, "confidence", _probability(self.confidence, "confidence"))
        _set(self, "length_m", _ranged(_non_negative, "detection.length_m")(self.length_m, "length_m"))
        _set(self, "width_m", _ranged(_non_negative, "detection.width_m")(self.width_m, "width_m"))
        _set(self, "vx_mps", _optional(_ranged(_number, "detection.vx_mps"), self.vx_mps, "vx_mps"))
        _set(self, "vy_mps", _optional(_ranged(_number, "detection.vy_mps"), self.vy_mps, "vy_mps"))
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
        _set(self, "x_m", _ranged(_number, "radar_return.x_m")(self.x_m, "x_m"))
        _set(self, "y_m", _ranged(_number, "radar_return.y_m")(self.y_m, "y_m"))
        _set(
            self,
            "radial_velocity_mps",
            _ranged(_number, "radar_return.radial_velocity_mps")(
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
        _set(self, "state", _choice(self.state, "state", TRAFFIC_LIGHT_STATES))
        _set(
            self,
            "stop_line_m",
            _ranged(_number, "traffic_light.stop_line_m")(self.stop_line_m, "stop_line_m"),
        )
        _set(self, "confidence_bev", _optional(_probability, self.confidence_bev, "confidence_bev"))
        _set(
            self,
            "confidence_detector",
            _optional(_probability, self.confidence_detector, "confidence_detector"),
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
        _set(self, "waypoints", _waypoints(self.waypoints))
        _set(self, "detections", _instances(self.detections, "detections", Detection))
        _set(self, "radar", _instances(self.radar, "radar", RadarReturn))
        if self.traffic_light is not None and not isinstance(self.traffic_light, TrafficLight):
            raise SceneError("traffic_light", self.traffic_light, "expected a TrafficLight or None")
        _set(
            self,
            "speed_limit_mps",
            _optional(_ranged(_positive, "scene.speed_limit_mps"), self.speed_limit_mps, "speed_limit_mps"),
        )
        if self.episode is not None and not isinstance(self.episode, str):
            raise SceneError("episode", self.episode, "expected a string or None")
        _set(self, "step", _optional(_step, self.step, "step"))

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
        return _parse_scene(d)

    def to_json(self, indent: int | None = None) -> str:
        """Return the scene as JSON text (floats by ``repr``, so the text round-trips exactly)."""
        return json.dumps(self.to_dict(), indent=indent, allow_nan=False, ensure_ascii=False)

    @classmethod
    def from_json(cls, text: str | bytes) -> Scene:
        """Parse JSON text with :func:`nsguard_ref.jsonio.loads` (malformed JSON, duplicate keys,
        NaN/Infinity, huge integers, bad UTF-8 raise :class:`SceneError` with field ``$``)."""
        return _parse_scene(loads(text))


def _is_float_pair(p: object) -> bool:
    return (
        type(p) is tuple
        and len(p) == 2
        and type(p[0]) is float
        and type(p[1]) is float
        and _PX.lo <= p[0] <= _PX.hi
        and _PY.lo <= p[1] <= _PY.hi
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
    items = _as_array(value, "waypoints", "[x_m, y_m] pairs")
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
            if type(x) is float and type(y) is float and _PX.lo <= x <= _PX.hi and _PY.lo <= y <= _PY.hi:
                points.append((x, y))
                continue
        field = f"waypoints[{i}]"
        if not _is_array(point) or len(point) != 2:
            raise SceneError(field, point, "expected an [x_m, y_m] pair")
        x, y = point
        points.append(
            (
                _in_domain(_number(x, field + "[0]"), x, field + "[0]", "point.x_m"),
                _in_domain(_number(y, field + "[1]"), y, field + "[1]", "point.y_m"),
            )
        )
    return tuple(points)


def _instances(value: object, field: str, kind: type[_T]) -> tuple[_T, ...]:
    items = _as_array(value, field, f"{kind.__name__} values")
    checked: list[_T] = []
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise SceneError(f"{field}[{i}]", item, f"expected a {kind.__name__}")
        checked.append(item)
    return tuple(checked)


# --------------------------------------------------------------------------------------------
# JSON readers. They check structure (object, keys, arrays); the constructors check values.


def _parse_command(obj: object, path: str) -> Command:
    f = _fields(obj, path, *keys("command"))
    with _at(path):
        return Command(u=f["u"], s=f["s"])


def _parse_ego(obj: object, path: str) -> Ego:
    f = _fields(obj, path, *keys("ego"))
    with _at(path):
        return Ego(speed_mps=f["speed_mps"], wheelbase_m=f.get("wheelbase_m"))


def _parse_detection(obj: object, path: str) -> Detection:
    f = _fields(obj, path, *keys("detection"))
    with _at(path):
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
    f = _fields(obj, path, *keys("radar_return"))
    with _at(path):
        return RadarReturn(x_m=f["x_m"], y_m=f["y_m"], radial_velocity_mps=f["radial_velocity_mps"])


def _parse_traffic_light(obj: object, path: str) -> TrafficLight:
    f = _fields(obj, path, *keys("traffic_light"))
    with _at(path):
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


def _parse_scene(obj: object) -> Scene:
    f = _fields(obj, "", *keys("scene"))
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
        return _parse_scene(raw)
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

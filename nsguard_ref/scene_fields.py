"""The scene layout as one declarative table: every field's name, type, unit, range, optionality, doc.

Everything that spells the layout out reads it from here:

- ``spec/scene.schema.json`` is generated from :data:`GROUPS` (:func:`schema`, :func:`schema_text`;
  ``nsguard-ref codegen`` writes it, ``nsguard-ref codegen --check`` and a default-tier test fail
  on drift);
- :mod:`nsguard_ref.domain` takes the physical ranges (:data:`~nsguard_ref.domain.RANGES`) and the
  waypoint limit from it, so the Python reader (:mod:`nsguard_ref.scene`), the columnar reader and
  the fast guard's batch checks share them;
- the Python reader's key checks (:func:`keys`: required and optional keys of each object);
- the Parquet trace's Arrow schema (:func:`nsguard_ref.trace.arrow_schema`, via :func:`arrow_type`);
- the fast guard's batch checks (:class:`nsguard_ref.fast.batch.SceneBatch`), through the ranges.

Groups are the schema's objects (its top level ``scene`` and its ``$defs``); a field's ``name`` is
its JSON key (``class`` where the dataclass says ``cls``, :attr:`SceneField.attr`).
"""

from __future__ import annotations

import difflib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

__all__ = [
    "GROUPS",
    "SCHEMA_FILE",
    "SCHEMA_ID",
    "FieldGroup",
    "SceneField",
    "arrow_type",
    "check_drift",
    "field",
    "group",
    "keys",
    "schema",
    "schema_text",
    "write_schema",
]

SCHEMA_ID: Final = "nsguard-ref/scene/v1"
"""Value of a scene's ``schema`` key (optional on input, always written)."""

SCHEMA_FILE: Final = "scene.schema.json"
"""The generated file, under ``spec/``."""

Kind = Literal["number", "integer", "string", "enum", "const", "object", "array"]


@dataclass(frozen=True)
class SceneField:
    """One field of the scene layout.

    Attributes
    ----------
    name
        The JSON key.
    kind
        ``number``, ``integer``, ``string``, ``enum`` (one of ``choices``), ``const`` (the value
        ``choices[0]``), ``object`` (the group ``ref``) or ``array`` (of the group ``ref``).
    doc
        The field's description (the schema's ``description``).
    unit
        ``m``, ``m/s``, ``1`` (dimensionless) or ``""`` (not a number).
    lo, hi, lo_open, hi_open
        The physical range (``None``: no bound); an open end is excluded.
    optional
        Whether the key may be absent.
    nullable
        Whether ``null`` is accepted (it means absent).
    ref
        The group an ``object`` or ``array`` field holds.
    min_items, max_items, comment
        An array's length limits and the schema's ``$comment`` on them.
    attr
        The Python attribute where it differs from ``name`` (``cls`` for ``class``).
    batch
        The array of :class:`nsguard_ref.fast.batch.SceneBatch` holding it (``det_x_m``), if any;
        its physical range is checked there for the real entries (NaN where ``nullable``).
    """

    name: str
    kind: Kind
    doc: str = ""
    unit: str = ""
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    optional: bool = False
    nullable: bool = False
    choices: tuple[str, ...] = ()
    ref: str | None = None
    min_items: int | None = None
    max_items: int | None = None
    comment: str = ""
    attr: str | None = None
    batch: str | None = None

    @property
    def python_name(self) -> str:
        """The dataclass attribute holding the field."""
        return self.attr or self.name


@dataclass(frozen=True)
class FieldGroup:
    """One object of the layout (``scene`` and the schema's ``$defs``).

    ``pair`` names two optional fields given together or not at all; a ``tuple_of`` group is a
    JSON array of its fields in order (``point``: ``[x_m, y_m]``), not an object.
    """

    name: str
    doc: str
    fields: tuple[SceneField, ...]
    pair: tuple[str, str] | None = None
    tuple_of: bool = False


def _n(name: str, batch: str, unit: str, lo: float, hi: float, doc: str, **kw: Any) -> SceneField:
    """A number field (``batch``: its SceneBatch array)."""
    return SceneField(name, "number", doc, unit, lo, hi, batch=batch, **kw)


_XY_DOC: Final = "positive ahead, in [-1000, 1000]"

GROUPS: Final[tuple[FieldGroup, ...]] = (
    FieldGroup(
        "scene",
        "What the guard reads at one control step: ego state, the policy's proposal x0 = [u, s] "
        "(paper Eq. 2) and the scene state S(o) = (K, B, V, W) (paper Eq. 3). Ego frame: x forward, "
        "y left, metres, origin at the ego's reference point; speeds in m/s. Every number must be "
        "finite and inside its physical range (minimum/maximum below: the physical domain, DESIGN "
        "§11); a value outside is invalid input, answered with the fail-safe command. Python reader: "
        "nsguard_ref.scene.Scene.from_dict; the fields and their ranges are the table "
        "nsguard_ref.scene_fields.",
        (
            SceneField(
                "schema",
                "const",
                "Layout identifier; optional on input, always written on output.",
                optional=True,
                choices=(SCHEMA_ID,),
            ),
            SceneField("ego", "object", ref="ego"),
            SceneField(
                "proposal",
                "object",
                "The policy's nominal command x0 = [u0, s0] (paper Eq. 2).",
                ref="command",
            ),
            SceneField(
                "waypoints",
                "array",
                "The planned path W = (w_1, ..., w_T), T >= 1: [x_m, y_m] points in the ego frame (m; "
                "x forward, y left). The path of paper Eq. 5 prepends the origin.",
                ref="point",
                min_items=1,
                max_items=10000,
                comment="maxItems: far above any planner's horizon (TransFuser: 8-20 points); bounds "
                "the path's arc length at 10^4 segments of at most 2*sqrt(2) km.",
            ),
            SceneField(
                "detections", "array", "Detected objects K; absent = none.", optional=True, ref="detection"
            ),
            SceneField(
                "radar", "array", "Radar returns V; absent = none.", optional=True, ref="radar_return"
            ),
            SceneField(
                "traffic_light",
                "object",
                "The light governing the ego's path; absent or null = no light.",
                optional=True,
                nullable=True,
                ref="traffic_light",
            ),
            _n(
                "speed_limit_mps",
                "speed_limit_mps",
                "m/s",
                0,
                100,
                "Posted speed limit in m/s, in (0, 100]; absent or null = unknown (the profile's urban "
                "ceiling applies).",
                lo_open=True,
                optional=True,
                nullable=True,
            ),
            SceneField(
                "episode",
                "string",
                "Episode id (traces), so stateful rules replay in order.",
                optional=True,
                nullable=True,
            ),
            SceneField(
                "step",
                "integer",
                "Step index within the episode, in [0, 2^53 - 1] (exact in every JSON reader's numbers).",
                "1",
                0,
                9007199254740991,
                optional=True,
                nullable=True,
            ),
        ),
    ),
    FieldGroup(
        "command",
        "Control command x = [u, s] in [-1, 1]^2 (paper Eq. 1).",
        (
            _n(
                "u",
                "proposal_u",
                "1",
                -1,
                1,
                "Signed longitudinal command u = throttle - brake, dimensionless, in [-1, 1]; positive "
                "accelerates, -1 is full brake.",
            ),
            _n(
                "s",
                "proposal_s",
                "1",
                -1,
                1,
                "Steering command, dimensionless, in [-1, 1]; positive to the LEFT (counter-clockwise). "
                "CARLA's steer has the opposite sign.",
            ),
        ),
    ),
    FieldGroup(
        "ego",
        "The ego vehicle's state.",
        (
            _n(
                "speed_mps",
                "ego_speed_mps",
                "m/s",
                0,
                100,
                "Forward speed v_ego in m/s, in [0, 100] (360 km/h: above any road vehicle the guard "
                "serves).",
            ),
            _n(
                "wheelbase_m",
                "wheelbase_m",
                "m",
                0,
                20,
                "Wheelbase override L in m, in (0, 20] (a long articulated truck); absent or null = the "
                "parameter profile's value.",
                lo_open=True,
                optional=True,
                nullable=True,
            ),
        ),
    ),
    FieldGroup(
        "point",
        "A point [x_m, y_m] in the ego frame, m (x forward, y left).",
        (
            _n("x_m", "waypoints_x_m", "m", -1000, 1000, f"x_m: longitudinal position in m, {_XY_DOC}."),
            _n(
                "y_m",
                "waypoints_y_m",
                "m",
                -1000,
                1000,
                "y_m: lateral position in m, positive to the left, in [-1000, 1000].",
            ),
        ),
        tuple_of=True,
    ),
    FieldGroup(
        "detection",
        "One detected object (an element of K), ego frame.",
        (
            _n(
                "x_m",
                "det_x_m",
                "m",
                -1000,
                1000,
                f"Longitudinal position of the centre in m, {_XY_DOC} (beyond any sensor's range).",
            ),
            _n(
                "y_m",
                "det_y_m",
                "m",
                -1000,
                1000,
                "Lateral position of the centre in m, positive to the left, in [-1000, 1000].",
            ),
            SceneField(
                "class",
                "enum",
                "Object class (static covers obstacles such as cones and barriers).",
                choices=("vehicle", "pedestrian", "bicycle", "static", "unknown"),
                attr="cls",
            ),
            _n("confidence", "det_confidence", "1", 0, 1, "Detector confidence, dimensionless, in [0, 1]."),
            _n(
                "length_m",
                "det_length_m",
                "m",
                0,
                50,
                "Extent along the object's heading in m, in [0, 50] (a road train).",
            ),
            _n("width_m", "det_width_m", "m", 0, 50, "Extent across the object's heading in m, in [0, 50]."),
            _n(
                "vx_mps",
                "det_vx_mps",
                "m/s",
                -100,
                100,
                "Velocity along ego x in m/s (ego frame), in [-100, 100]. Given together with vy_mps or "
                "not at all (absent or null).",
                optional=True,
                nullable=True,
            ),
            _n(
                "vy_mps",
                "det_vy_mps",
                "m/s",
                -100,
                100,
                "Velocity along ego y in m/s, positive to the left, in [-100, 100]. Given together with "
                "vx_mps or not at all (absent or null).",
                optional=True,
                nullable=True,
            ),
        ),
        pair=("vx_mps", "vy_mps"),
    ),
    FieldGroup(
        "radar_return",
        "One radar return (an element of V), ego frame.",
        (
            _n("x_m", "radar_x_m", "m", -1000, 1000, f"Longitudinal position in m, {_XY_DOC}."),
            _n(
                "y_m",
                "radar_y_m",
                "m",
                -1000,
                1000,
                "Lateral position in m, positive to the left, in [-1000, 1000].",
            ),
            _n(
                "radial_velocity_mps",
                "radar_radial_mps",
                "m/s",
                -200,
                200,
                "Range rate relative to the ego in m/s, in [-200, 200] (two vehicles at 100 m/s head on); "
                "negative = closing.",
            ),
        ),
    ),
    FieldGroup(
        "traffic_light",
        "The traffic light governing the ego's path (from the BEV map B).",
        (
            SceneField(
                "state",
                "enum",
                "Light state; none = a light without a usable state.",
                choices=("red", "yellow", "green", "none"),
            ),
            _n(
                "stop_line_m",
                "light_stop_line_m",
                "m",
                -1000,
                1000,
                "Distance in m along the path from the ego's reference point to the stop line, in "
                "[-1000, 1000]; negative once passed.",
            ),
            _n(
                "confidence_bev",
                "light_confidence_bev",
                "1",
                0,
                1,
                "Confidence of the state from the BEV head, in [0, 1]; primary source for R3. Absent or "
                "null = not available.",
                optional=True,
                nullable=True,
            ),
            _n(
                "confidence_detector",
                "light_confidence_detector",
                "1",
                0,
                1,
                "Confidence of the state from the object detector, in [0, 1]; R3's fallback. Absent or "
                "null = not available.",
                optional=True,
                nullable=True,
            ),
        ),
    ),
)
"""The layout: the top-level ``scene`` object first, then the schema's ``$defs`` in order."""


def group(name: str) -> FieldGroup:
    """The group ``name`` (``detection``); :class:`KeyError` naming the known ones otherwise."""
    for g in GROUPS:
        if g.name == name:
            return g
    raise KeyError(f"no scene field group {name!r} (known: {', '.join(g.name for g in GROUPS)})")


def field(group_name: str, name: str) -> SceneField:
    """The field ``name`` (JSON key) of the group ``group_name``."""
    for f in group(group_name).fields:
        if f.name == name:
            return f
    raise KeyError(f"no field {name!r} in the scene field group {group_name!r}")


def keys(name: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The required and the optional JSON keys of the object ``name``, in layout order."""
    fields = group(name).fields
    return (
        tuple(f.name for f in fields if not f.optional),
        tuple(f.name for f in fields if f.optional),
    )


# ----------------------------------------------------------------------------- Arrow


def arrow_type(pa: Any, name: str) -> Any:
    """The Arrow type of the object ``name`` in a Parquet trace; ``pa`` is the ``pyarrow`` module.

    Numbers are ``float64``, integers ``int64``, strings and enums ``string``, objects structs of
    their fields in layout order, arrays lists, a ``tuple_of`` group (``point``) a fixed-size list;
    the ``const`` ``schema`` key is not stored (every record has the same).
    """
    g = group(name)
    if g.tuple_of:
        if any(f.kind != "number" for f in g.fields):
            raise ValueError(f"{name}: a fixed-size list holds numbers only")
        return pa.list_(pa.float64(), len(g.fields))
    return pa.struct([(f.name, _arrow_field(pa, f)) for f in g.fields if f.kind != "const"])


def _arrow_field(pa: Any, f: SceneField) -> Any:
    if f.kind == "number":
        return pa.float64()
    if f.kind == "integer":
        return pa.int64()
    if f.kind in ("string", "enum"):
        return pa.string()
    if f.ref is None:
        raise ValueError(f"{f.name}: an {f.kind} field names no group")
    inner = arrow_type(pa, f.ref)
    return pa.list_(inner) if f.kind == "array" else inner


# ----------------------------------------------------------------------------- JSON Schema


def _bound(value: float) -> int | float:
    return int(value) if float(value).is_integer() else value


def _property(f: SceneField) -> dict[str, Any]:
    out: dict[str, Any] = {}
    if f.kind == "object":
        ref = f"#/$defs/{f.ref}"
        if f.nullable:
            return {"description": f.doc, "oneOf": [{"$ref": ref}, {"type": "null"}]}
        out["$ref"] = ref
        if f.doc:
            out["description"] = f.doc
        return out
    if f.doc:
        out["description"] = f.doc
    if f.kind == "const":
        out["const"] = f.choices[0]
        return out
    if f.kind == "enum":
        out["enum"] = list(f.choices)
        return out
    if f.kind == "array":
        out["type"] = "array"
        if f.min_items is not None:
            out["minItems"] = f.min_items
        if f.max_items is not None:
            out["maxItems"] = f.max_items
        if f.comment:
            out["$comment"] = f.comment
        out["items"] = {"$ref": f"#/$defs/{f.ref}"}
        return out
    out["type"] = [f.kind, "null"] if f.nullable else f.kind
    if f.lo is not None:
        out["exclusiveMinimum" if f.lo_open else "minimum"] = _bound(f.lo)
    if f.hi is not None:
        out["exclusiveMaximum" if f.hi_open else "maximum"] = _bound(f.hi)
    return out


def _object(g: FieldGroup) -> dict[str, Any]:
    if g.tuple_of:
        n = len(g.fields)
        return {
            "description": g.doc,
            "type": "array",
            "prefixItems": [_property(f) for f in g.fields],
            "minItems": n,
            "maxItems": n,
        }
    out: dict[str, Any] = {
        "description": g.doc,
        "type": "object",
        "additionalProperties": False,
        "required": list(keys(g.name)[0]),
        "properties": {f.name: _property(f) for f in g.fields},
    }
    if g.pair is not None:
        a, b = g.pair
        out["allOf"] = [
            {
                "if": {"required": [x], "properties": {x: {"type": "number"}}},
                "then": {"required": [y], "properties": {y: {"type": "number"}}},
            }
            for x, y in ((a, b), (b, a))
        ]
    return out


def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the scene layout, generated from :data:`GROUPS`."""
    top, *defs = GROUPS
    body = _object(top)
    del body["description"]
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": "urn:nsguard-ref:scene:v1",
        "title": "nsguard-ref scene v1",
        "$comment": "Generated by `nsguard-ref codegen` from nsguard_ref/scene_fields.py; do not edit "
        "(`nsguard-ref codegen --check` fails on drift).",
        "description": top.doc,
        **body,
        "$defs": {g.name: _object(g) for g in defs},
    }


def schema_text() -> str:
    """:func:`schema` as the text of ``spec/scene.schema.json`` (2-space indent, final newline)."""
    return json.dumps(schema(), indent=2, ensure_ascii=False) + "\n"


def _schema_path(spec_dir: Path | None) -> Path:
    if spec_dir is not None:
        return spec_dir / SCHEMA_FILE
    from nsguard_ref._resources import spec_path

    return spec_path(SCHEMA_FILE)


def write_schema(spec_dir: Path | None = None) -> Path:
    """Write ``spec/scene.schema.json`` (or ``spec_dir``'s) from the table; return its path."""
    path = _schema_path(spec_dir)
    path.write_text(schema_text(), encoding="utf-8")
    return path


def check_drift(spec_dir: Path | None = None) -> list[str]:
    """A unified diff from the schema file to the generated text; empty when they agree."""
    path = _schema_path(spec_dir)
    have = path.read_text(encoding="utf-8") if path.is_file() else ""
    diff = list(
        difflib.unified_diff(
            have.splitlines(keepends=True),
            schema_text().splitlines(keepends=True),
            f"{path} (checked in)",
            f"{path} (from nsguard_ref/scene_fields.py)",
        )
    )
    if diff:
        diff.append("regenerate with `nsguard-ref codegen`\n")
    return diff

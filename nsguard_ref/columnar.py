"""Trace records as columns: JSON Lines and Parquet read straight into a :class:`SceneBatch`.

The reference reader (:func:`nsguard_ref.trace.decode_raw`) builds one validated
:class:`~nsguard_ref.scene.Scene` per record, which costs far more than the fast guard's step.
This module reads a chunk of records into arrays instead, for the fast engine of
:func:`nsguard_ref.oracle.check_trace`:

- JSON Lines are decoded with ``msgspec`` into typed structs (types checked in C), flattened into
  column lists and validated as arrays (the physical ranges of :data:`nsguard_ref.domain.RANGES`,
  the probability, sign and count limits of the scene layout);
- Parquet row batches written with the trace layout are read column by column (no rows as
  Python objects).

Strictness is the reference reader's, by construction: a record the column path cannot decide
exactly goes to the reference reader, alone, and gets its verdict and message. That is any line
``msgspec`` refuses (malformed JSON, a wrong type, an unknown key, a value outside ``float``), a
line with an escape sequence (``\\``), a line whose number of ``:`` differs from the number of
keys decoded (so a repeated key, which ``msgspec`` would silently collapse, is never taken), a
``schema`` other than the scene layout's, a record without ``episode`` or ``step``, and every
record any of whose values fails a range check; for Parquet, a file whose schema is not the
trace layout's (then every row), and a row with a null where the layout needs a value.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final, Literal

import msgspec
import numpy as np
import numpy.typing as npt

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.domain import MAX_WAYPOINTS, RANGES
from nsguard_ref.errors import SceneError
from nsguard_ref.fast import LIGHT_ABSENT, SceneBatch, pack
from nsguard_ref.scene import DETECTION_CLASSES, SCHEMA_ID, TRAFFIC_LIGHT_STATES
from nsguard_ref.trace import RawRecord, TraceError, TraceRecord, arrow_schema, decode_raw

__all__ = ["Columns", "decode_lines", "decode_parquet_batch", "decode_rows", "is_trace_layout"]

_UNSET: Final = msgspec.UNSET
_Unset = msgspec.UnsetType

# ---------------------------------------------------------------------------------- JSON structs
# Optional keys default to UNSET, so "absent" and "null" stay apart: each decoded key is counted.


class _Cmd(msgspec.Struct, forbid_unknown_fields=True):
    u: float
    s: float


class _Ego(msgspec.Struct, forbid_unknown_fields=True):
    speed_mps: float
    wheelbase_m: float | _Unset | None = _UNSET


class _Det(msgspec.Struct, forbid_unknown_fields=True, rename={"cls": "class"}):
    x_m: float
    y_m: float
    cls: Literal["vehicle", "pedestrian", "bicycle", "static", "unknown"]
    confidence: float
    length_m: float
    width_m: float
    vx_mps: float | _Unset | None = _UNSET
    vy_mps: float | _Unset | None = _UNSET


class _Radar(msgspec.Struct, forbid_unknown_fields=True):
    x_m: float
    y_m: float
    radial_velocity_mps: float


class _Light(msgspec.Struct, forbid_unknown_fields=True):
    state: Literal["red", "yellow", "green", "none"]
    stop_line_m: float
    confidence_bev: float | _Unset | None = _UNSET
    confidence_detector: float | _Unset | None = _UNSET


class _Scene(msgspec.Struct, forbid_unknown_fields=True):
    ego: _Ego
    proposal: _Cmd
    waypoints: list[tuple[float, float]]
    schema: str | _Unset = _UNSET
    detections: list[_Det] | _Unset = _UNSET
    radar: list[_Radar] | _Unset = _UNSET
    traffic_light: _Light | _Unset | None = _UNSET
    speed_limit_mps: float | _Unset | None = _UNSET
    episode: str | _Unset | None = _UNSET
    step: int | _Unset | None = _UNSET


class _Bounds(msgspec.Struct, forbid_unknown_fields=True):
    coll: float | _Unset = _UNSET
    speed: float | _Unset = _UNSET
    red: float | _Unset = _UNSET
    ped: float | _Unset = _UNSET
    lat: float | _Unset = _UNSET


class _Record(msgspec.Struct, forbid_unknown_fields=True):
    scene: _Scene
    output: _Cmd
    bounds: _Bounds | _Unset | None = _UNSET


_DECODER: Final = msgspec.json.Decoder(_Record)
_CLASS_CODE: Final = {c: i for i, c in enumerate(DETECTION_CLASSES)}
_LIGHT_CODE: Final = {c: i for i, c in enumerate(TRAFFIC_LIGHT_STATES)}
_NAN: Final = math.nan

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


# ---------------------------------------------------------------------------------- the result


@dataclass
class Columns:
    """A chunk of trace records: the valid ones as columns, the bad ones as reference errors.

    Attributes
    ----------
    lines
        (B,) line (row) number of each valid record, in file order.
    batch
        The valid records' scenes, lane ``i`` = ``lines[i]`` (``episode`` set).
    episode, step
        Each lane's episode id and step index (Python values).
    out_u, out_s
        (B,) the candidate's executed command.
    bounds
        (B, 5) the candidate's reported bounds in :data:`BOUND_NAMES` order; NaN = not reported
        (a reported bound is always finite).
    record
        ``record(i)`` is lane ``i`` as the reference reader's :class:`TraceRecord` (decoded on
        demand, for the records the reference itself must decide).
    errors
        ``(line, TraceError)`` of every record the reference reader refused.
    fallback
        How many records were decided by the reference reader (refused or not).
    """

    lines: list[int]
    batch: SceneBatch
    episode: list[str]
    step: list[int]
    out_u: FloatArray
    out_s: FloatArray
    bounds: FloatArray
    record: Callable[[int], TraceRecord]
    errors: list[tuple[int, TraceError]]
    fallback: int

    @property
    def size(self) -> int:
        return len(self.lines)

    def bounds_of(self, i: int) -> dict[str, float] | None:
        """Lane ``i``'s reported bounds as the reference reader gives them (``None`` if none)."""
        row = self.bounds[i]
        out = {b: float(v) for b, v in zip(BOUND_NAMES, row.tolist(), strict=True) if v == v}
        return out or None


# ---------------------------------------------------------------------------------- builders


class _Builder:
    """Column lists of the records accepted so far (one append per value, no objects kept)."""

    def __init__(self) -> None:
        self.speed: list[float] = []
        self.wb: list[float] = []
        self.pu: list[float] = []
        self.ps: list[float] = []
        self.limit: list[float] = []
        self.n_wp: list[int] = []
        self.wx: list[float] = []
        self.wy: list[float] = []
        self.n_det: list[int] = []
        self.det: list[list[float]] = [[] for _ in range(7)]  # x, y, conf, len, wid, vx, vy
        self.dcls: list[int] = []
        self.n_rad: list[int] = []
        self.rad: list[list[float]] = [[], [], []]
        self.lstate: list[int] = []
        self.lline: list[float] = []
        self.lbev: list[float] = []
        self.ldet: list[float] = []
        self.episode: list[str] = []
        self.step: list[int] = []
        self.ou: list[float] = []
        self.os: list[float] = []
        self.bounds: list[tuple[float, float, float, float, float]] = []
        self.lines: list[int] = []
        self.raws: list[RawRecord] = []

    def add(self, line: int, raw: bytes, rec: _Record) -> bool:
        """Append one decoded record; False (nothing appended) when it must go to the reference."""
        sc = rec.scene
        ep, step = sc.episode, sc.step
        if type(ep) is not str or type(step) is not int:
            return False
        keys = 2
        if sc.schema is not _UNSET:
            if sc.schema != SCHEMA_ID:
                return False
            keys += 1
        b = rec.bounds
        if b is _UNSET:
            bounds = (_NAN, _NAN, _NAN, _NAN, _NAN)
        else:
            keys += 1
            if b is None:
                bounds = (_NAN, _NAN, _NAN, _NAN, _NAN)
            else:
                vals = (b.coll, b.speed, b.red, b.ped, b.lat)
                bounds = tuple(_NAN if v is _UNSET else v for v in vals)  # type: ignore[assignment]
                keys += sum(v is not _UNSET for v in vals)
        ego = sc.ego
        wb = ego.wheelbase_m
        keys += 3 + 1 + 2 + 2  # scene.ego/proposal/waypoints, ego.speed_mps, proposal.u/s, output.u/s
        if wb is not _UNSET:
            keys += 1
        dets = sc.detections
        radar = sc.radar
        light = sc.traffic_light
        for v in (dets, radar, light, sc.speed_limit_mps, ep, step):
            if v is not _UNSET:
                keys += 1
        det_keys = 0
        if dets is not _UNSET:
            for d in dets:
                det_keys += 6 + (d.vx_mps is not _UNSET) + (d.vy_mps is not _UNSET)
        rad_keys = 0 if radar is _UNSET else 3 * len(radar)
        light_keys = 0
        if light is not _UNSET and light is not None:
            light_keys = 2 + (light.confidence_bev is not _UNSET) + (light.confidence_detector is not _UNSET)
        if raw.count(b":") != keys + det_keys + rad_keys + light_keys:
            return False  # a repeated key (or a ':' inside a string): the reference decides
        self.speed.append(ego.speed_mps)
        self.wb.append(_NAN if wb is None or wb is _UNSET else wb)
        self.pu.append(sc.proposal.u)
        self.ps.append(sc.proposal.s)
        lim = sc.speed_limit_mps
        self.limit.append(_NAN if lim is None or lim is _UNSET else lim)
        wps = sc.waypoints
        self.n_wp.append(len(wps))
        for x, y in wps:
            self.wx.append(x)
            self.wy.append(y)
        if dets is _UNSET:
            self.n_det.append(0)
        else:
            self.n_det.append(len(dets))
            cx, cy, cc, cl, cw, cvx, cvy = self.det
            for d in dets:
                cx.append(d.x_m)
                cy.append(d.y_m)
                cc.append(d.confidence)
                cl.append(d.length_m)
                cw.append(d.width_m)
                vx, vy = d.vx_mps, d.vy_mps
                cvx.append(_NAN if vx is None or vx is _UNSET else vx)
                cvy.append(_NAN if vy is None or vy is _UNSET else vy)
                self.dcls.append(_CLASS_CODE[d.cls])
        if radar is _UNSET:
            self.n_rad.append(0)
        else:
            self.n_rad.append(len(radar))
            rx, ry, rv = self.rad
            for r in radar:
                rx.append(r.x_m)
                ry.append(r.y_m)
                rv.append(r.radial_velocity_mps)
        if light is _UNSET or light is None:
            self.lstate.append(LIGHT_ABSENT)
            self.lline.append(0.0)
            self.lbev.append(_NAN)
            self.ldet.append(_NAN)
        else:
            self.lstate.append(_LIGHT_CODE[light.state])
            self.lline.append(light.stop_line_m)
            bev, det = light.confidence_bev, light.confidence_detector
            self.lbev.append(_NAN if bev is None or bev is _UNSET else bev)
            self.ldet.append(_NAN if det is None or det is _UNSET else det)
        self.episode.append(ep)
        self.step.append(step)
        self.ou.append(rec.output.u)
        self.os.append(rec.output.s)
        self.bounds.append(bounds)
        self.lines.append(line)
        self.raws.append(raw)
        return True

    def arrays(self) -> dict[str, Any]:
        """The columns as the padded arrays of :class:`SceneBatch` (plus the record's own)."""
        n = len(self.lines)
        cw = np.array(self.n_wp, dtype=np.int64)
        cd = np.array(self.n_det, dtype=np.int64)
        cr = np.array(self.n_rad, dtype=np.int64)
        t = max(1, int(cw.max())) if n else 1
        k = int(cd.max()) if n else 0
        r = int(cr.max()) if n else 0
        wmask = np.arange(t)[None, :] < cw[:, None]
        dmask = np.arange(k)[None, :] < cd[:, None]
        rmask = np.arange(r)[None, :] < cr[:, None]

        def fill(mask: BoolArray, flat: Sequence[float], pad: float, dtype: Any = np.float64) -> Any:
            out = np.full(mask.shape, pad, dtype=dtype)
            if len(flat):
                out[mask] = flat
            return out

        cx, cy, cc, cl, cwid, cvx, cvy = self.det
        rx, ry, rv = self.rad
        return {
            "ego_speed_mps": np.array(self.speed, dtype=np.float64),
            "wheelbase_m": np.array(self.wb, dtype=np.float64),
            "proposal_u": np.array(self.pu, dtype=np.float64),
            "proposal_s": np.array(self.ps, dtype=np.float64),
            "waypoints_x_m": fill(wmask, self.wx, 0.0),
            "waypoints_y_m": fill(wmask, self.wy, 0.0),
            "waypoints_mask": wmask,
            "det_x_m": fill(dmask, cx, 0.0),
            "det_y_m": fill(dmask, cy, 0.0),
            "det_class": fill(dmask, self.dcls, 0, np.int64),
            "det_confidence": fill(dmask, cc, 0.0),
            "det_length_m": fill(dmask, cl, 0.0),
            "det_width_m": fill(dmask, cwid, 0.0),
            "det_vx_mps": fill(dmask, cvx, _NAN),
            "det_vy_mps": fill(dmask, cvy, _NAN),
            "det_mask": dmask,
            "radar_x_m": fill(rmask, rx, 0.0),
            "radar_y_m": fill(rmask, ry, 0.0),
            "radar_radial_mps": fill(rmask, rv, 0.0),
            "radar_mask": rmask,
            "light_state": np.array(self.lstate, dtype=np.int64),
            "light_stop_line_m": np.array(self.lline, dtype=np.float64),
            "light_confidence_bev": np.array(self.lbev, dtype=np.float64),
            "light_confidence_detector": np.array(self.ldet, dtype=np.float64),
            "speed_limit_mps": np.array(self.limit, dtype=np.float64),
            "_counts": (cw, cd, cr),
            "_step": np.array(self.step, dtype=np.float64),
            "_out_u": np.array(self.ou, dtype=np.float64),
            "_out_s": np.array(self.os, dtype=np.float64),
            "_bounds": np.array(self.bounds, dtype=np.float64).reshape(n, len(BOUND_NAMES)),
        }


# ---------------------------------------------------------------------------------- validation


def _in(key: str, v: FloatArray) -> BoolArray:
    """``v`` inside the physical range of ``key`` (NaN never is)."""
    r = RANGES[key]
    lo = (v > r.lo) if r.lo_open else (v >= r.lo)
    hi = (v < r.hi) if r.hi_open else (v <= r.hi)
    out: BoolArray = lo & hi
    return out


def _rows_ok(mask: BoolArray, good: BoolArray) -> BoolArray:
    """Per lane: every real entry (``mask``) is ``good``."""
    out: BoolArray = ~np.any(mask & ~good, axis=1) if mask.shape[1] else np.ones(mask.shape[0], dtype=bool)
    return out


def _unit(v: FloatArray) -> BoolArray:
    out: BoolArray = np.isfinite(v) & (np.abs(v) <= 1.0)
    return out


def _prob(v: FloatArray) -> BoolArray:
    out: BoolArray = np.isfinite(v) & (v >= 0.0) & (v <= 1.0)
    return out


def _valid_lanes(a: dict[str, Any]) -> BoolArray:
    """Lanes whose every value passes the scene and trace layouts' checks (the reference's)."""
    with np.errstate(invalid="ignore"):
        fin = np.isfinite
        nan = np.isnan
        speed = a["ego_speed_mps"]
        ok = fin(speed) & (speed >= 0.0) & _in("ego.speed_mps", speed)
        wb = a["wheelbase_m"]
        ok &= nan(wb) | ((wb > 0.0) & _in("ego.wheelbase_m", wb))
        for name in ("proposal_u", "proposal_s", "_out_u", "_out_s"):
            ok &= _unit(a[name])
        lim = a["speed_limit_mps"]
        ok &= nan(lim) | ((lim > 0.0) & _in("scene.speed_limit_mps", lim))
        st = a["_step"]
        ok &= (st >= 0.0) & _in("scene.step", st)
        cw, _, _ = a["_counts"]
        ok &= (cw >= 1) & (cw <= MAX_WAYPOINTS)
        wm = a["waypoints_mask"]
        ok &= _rows_ok(wm, _in("point.x_m", a["waypoints_x_m"]) & _in("point.y_m", a["waypoints_y_m"]))
        dm = a["det_mask"]
        vx, vy = a["det_vx_mps"], a["det_vy_mps"]
        det_good = (
            _in("detection.x_m", a["det_x_m"])
            & _in("detection.y_m", a["det_y_m"])
            & _prob(a["det_confidence"])
            & (a["det_length_m"] >= 0.0)
            & _in("detection.length_m", a["det_length_m"])
            & (a["det_width_m"] >= 0.0)
            & _in("detection.width_m", a["det_width_m"])
            & ((nan(vx) & nan(vy)) | (_in("detection.vx_mps", vx) & _in("detection.vy_mps", vy)))
        )
        ok &= _rows_ok(dm, det_good)
        rm = a["radar_mask"]
        rad_good = (
            _in("radar_return.x_m", a["radar_x_m"])
            & _in("radar_return.y_m", a["radar_y_m"])
            & _in("radar_return.radial_velocity_mps", a["radar_radial_mps"])
        )
        ok &= _rows_ok(rm, rad_good)
        present = a["light_state"] != LIGHT_ABSENT
        bev, det = a["light_confidence_bev"], a["light_confidence_detector"]
        light_good = (
            _in("traffic_light.stop_line_m", a["light_stop_line_m"])
            & (nan(bev) | _prob(bev))
            & (nan(det) | _prob(det))
        )
        ok &= ~present | light_good
        bnd = a["_bounds"]
        ok &= np.all(nan(bnd) | fin(bnd), axis=1) if bnd.size else True
    out: BoolArray = ok
    return out


# ---------------------------------------------------------------------------------- assembling


_BATCH_KEYS: Final = tuple(SceneBatch.__dataclass_fields__)
_PADS: Final = {"det_vx_mps": _NAN, "det_vy_mps": _NAN}


def _concat(parts: Sequence[SceneBatch]) -> SceneBatch:
    """Lanes of several validated batches, padded to the widest (not validated again)."""
    parts = [p for p in parts if p.size]
    if len(parts) == 1:
        return parts[0]
    out = object.__new__(SceneBatch)
    for name in _BATCH_KEYS:
        if name == "episode":
            eps = [p.episode if p.episode is not None else np.full(p.size, None, dtype=object) for p in parts]
            object.__setattr__(out, name, np.concatenate(eps) if eps else None)
            continue
        vals = [getattr(p, name) for p in parts]
        if vals[0].ndim == 2:
            width = max(v.shape[1] for v in vals)
            kind = vals[0].dtype
            pad: Any = False if kind == np.bool_ else (0 if kind == np.int64 else _PADS.get(name, 0.0))
            vals = [np.pad(v, ((0, 0), (0, width - v.shape[1])), constant_values=pad) for v in vals]
        object.__setattr__(out, name, np.concatenate(vals))
    return out


def _assemble(
    builder: _Builder,
    arrays: dict[str, Any],
    keep: BoolArray,
    fallback_records: list[TraceRecord],
    errors: list[tuple[int, TraceError]],
    fallback: int,
    record_of: Callable[[int, RawRecord], TraceRecord],
) -> Columns:
    idx = np.nonzero(keep)[0]
    lanes = {k: arrays[k][idx] for k in _BATCH_KEYS if k != "episode"}
    ep = np.empty(len(idx), dtype=object)
    ep[:] = [builder.episode[i] for i in idx.tolist()]
    fast_part = SceneBatch(**lanes, episode=ep) if len(idx) else None
    lines = [builder.lines[i] for i in idx.tolist()]
    raws: list[RawRecord | TraceRecord] = [builder.raws[i] for i in idx.tolist()]
    episode = ep.tolist()
    step = [builder.step[i] for i in idx.tolist()]
    out_u, out_s, bounds = arrays["_out_u"][idx], arrays["_out_s"][idx], arrays["_bounds"][idx]
    parts = [] if fast_part is None else [fast_part]
    if fallback_records:
        parts.append(pack([r.scene for r in fallback_records]))
        lines += [r.line for r in fallback_records]
        raws += fallback_records
        episode += [r.episode for r in fallback_records]
        step += [r.step for r in fallback_records]
        out_u = np.concatenate([out_u, [r.output.u for r in fallback_records]])
        out_s = np.concatenate([out_s, [r.output.s for r in fallback_records]])
        extra = np.array(
            [[(r.bounds or {}).get(b, _NAN) for b in BOUND_NAMES] for r in fallback_records], dtype=np.float64
        )
        bounds = np.concatenate([bounds.reshape(-1, len(BOUND_NAMES)), extra])
    batch = _concat(parts) if parts else pack([])
    order = np.argsort(np.array(lines, dtype=np.int64), kind="stable")
    if len(order) and not np.all(order[1:] > order[:-1]):
        batch = batch.take(order)
        ol = order.tolist()
        lines = [lines[i] for i in ol]
        raws = [raws[i] for i in ol]
        episode = [episode[i] for i in ol]
        step = [step[i] for i in ol]
        out_u, out_s, bounds = out_u[order], out_s[order], bounds[order]

    def record(i: int) -> TraceRecord:
        raw = raws[i]
        return raw if isinstance(raw, TraceRecord) else record_of(lines[i], raw)

    return Columns(lines, batch, episode, step, out_u, out_s, bounds, record, errors, fallback)


def _reference_record(line: int, raw: RawRecord) -> TraceRecord:
    item = decode_raw(line, raw)
    if not isinstance(item, TraceRecord):  # pragma: no cover - the column path accepted it
        raise SceneError("$", raw, f"line {line}: the column and reference readers disagree: {item}")
    return item


def _fallback_into(
    pairs: Sequence[tuple[int, RawRecord]], records: list[TraceRecord], errors: list[tuple[int, TraceError]]
) -> None:
    for line, raw in pairs:
        item = decode_raw(line, raw)
        if isinstance(item, TraceError):
            errors.append((line, item))
        else:
            records.append(item)


def decode_lines(pairs: Sequence[tuple[int, RawRecord]]) -> Columns:
    """Decode a chunk of ``(line, raw)`` records (JSON lines, or rows as dicts) into columns.

    Records the column path cannot decide exactly are decoded by the reference reader
    (:func:`nsguard_ref.trace.decode_raw`), so the result is the reference's, record by record.
    """
    builder = _Builder()
    decode = _DECODER.decode
    slow: list[tuple[int, RawRecord]] = []
    for line, raw in pairs:
        if type(raw) is not bytes or b"\\" in raw:
            slow.append((line, raw))
            continue
        try:
            rec = decode(raw)
        except (msgspec.DecodeError, msgspec.ValidationError):
            slow.append((line, raw))
            continue
        if not builder.add(line, raw, rec):
            slow.append((line, raw))
    arrays = builder.arrays()
    keep = _valid_lanes(arrays)
    if not keep.all():
        bad = np.nonzero(~keep)[0].tolist()
        slow.extend((builder.lines[i], builder.raws[i]) for i in bad)
    records: list[TraceRecord] = []
    errors: list[tuple[int, TraceError]] = []
    _fallback_into(slow, records, errors)
    return _assemble(builder, arrays, keep, records, errors, len(slow), _reference_record)


def decode_rows(pairs: Sequence[tuple[int, RawRecord]]) -> Columns:
    """Every record through the reference reader, as :class:`Columns` (the slow, exact path)."""
    records: list[TraceRecord] = []
    errors: list[tuple[int, TraceError]] = []
    _fallback_into(pairs, records, errors)
    builder = _Builder()
    arrays = builder.arrays()
    return _assemble(builder, arrays, np.zeros(0, dtype=bool), records, errors, len(pairs), _reference_record)


# ---------------------------------------------------------------------------------- Parquet


def is_trace_layout(schema: Any) -> bool:
    """Whether a Parquet file's Arrow schema is the trace layout :class:`TraceWriter` writes (then
    :func:`decode_parquet_batch` reads it by columns)."""
    return bool(schema.equals(arrow_schema()))


def decode_parquet_batch(batch: Any, lines: Sequence[int]) -> Columns:
    """One Parquet record batch of the trace layout (:func:`is_trace_layout`) as columns; rows
    with a null where the layout needs a value go to the reference reader.

    ``lines`` are the 1-based row numbers of the batch's rows.
    """
    pa = importlib.import_module("pyarrow")
    pc = importlib.import_module("pyarrow.compute")
    n = batch.num_rows
    lines = list(lines)

    def col(arr: Any) -> Any:
        return arr.to_numpy(zero_copy_only=False)

    def valid(arr: Any) -> BoolArray:
        out: BoolArray = col(arr.is_valid())
        return out

    def f64(arr: Any) -> FloatArray:
        out: FloatArray = col(arr.fill_null(_NAN)).astype(np.float64, copy=False)
        return out

    scene = batch.column("scene")
    output = batch.column("output")
    bnd = batch.column("bounds")
    ok = valid(scene) & valid(output)
    ego = scene.field("ego")
    ok &= valid(ego)
    speed_arr = ego.field("speed_mps")
    ok &= valid(speed_arr)
    prop = scene.field("proposal")
    ok &= valid(prop) & valid(prop.field("u")) & valid(prop.field("s"))
    ok &= valid(output.field("u")) & valid(output.field("s"))
    ep_arr, step_arr = scene.field("episode"), scene.field("step")
    ok &= valid(ep_arr) & valid(step_arr)

    def lists(arr: Any) -> tuple[Any, npt.NDArray[np.int64], BoolArray]:
        """Flat values, per-row counts (0 for a null list) and list validity."""
        present = valid(arr)
        counts = col(pc.list_value_length(arr).fill_null(0)).astype(np.int64)
        flat = arr.flatten()  # null lists contribute nothing
        return flat, counts, present

    wp_flat, cw, wp_present = lists(scene.field("waypoints"))
    ok &= wp_present
    wp_x = pc.list_element(wp_flat, 0) if len(wp_flat) else pa.array([], pa.float64())
    wp_y = pc.list_element(wp_flat, 1) if len(wp_flat) else pa.array([], pa.float64())
    pairs_ok = valid(wp_flat) & valid(wp_x) & valid(wp_y) if len(wp_flat) else np.zeros(0, dtype=bool)
    det_flat, cd, _ = lists(scene.field("detections"))
    rad_flat, cr, _ = lists(scene.field("radar"))
    light = scene.field("traffic_light")
    light_on = valid(light)

    # Rows with a null inside a list (a null pair, a null coordinate, a null detection field...).
    def bad_rows(flat_ok: BoolArray, counts: npt.NDArray[np.int64]) -> BoolArray:
        if not len(flat_ok):
            return np.zeros(n, dtype=bool)
        owner = np.repeat(np.arange(n), counts)
        out = np.zeros(n, dtype=bool)
        out[owner[~flat_ok]] = True
        return out

    ok &= ~bad_rows(pairs_ok, cw)
    det_ok = valid(det_flat) if len(det_flat) else np.zeros(0, dtype=bool)
    for name in ("x_m", "y_m", "class", "confidence", "length_m", "width_m"):
        if len(det_flat):
            det_ok &= valid(det_flat.field(name))
    ok &= ~bad_rows(det_ok, cd)
    rad_ok = valid(rad_flat) if len(rad_flat) else np.zeros(0, dtype=bool)
    for name in ("x_m", "y_m", "radial_velocity_mps"):
        if len(rad_flat):
            rad_ok &= valid(rad_flat.field(name))
    ok &= ~bad_rows(rad_ok, cr)
    ok &= ~light_on | (valid(light.field("state")) & valid(light.field("stop_line_m")))

    classes = col(det_flat.field("class").fill_null("")) if len(det_flat) else np.zeros(0, dtype=object)
    dcls = np.array([_CLASS_CODE.get(c, -1) for c in classes.tolist()], dtype=np.int64)
    ok &= ~bad_rows(dcls >= 0, cd)
    states = col(light.field("state").fill_null("none")).tolist()
    lstate = np.array([_LIGHT_CODE.get(s, -2) for s in states], dtype=np.int64)
    lstate = np.where(light_on, lstate, LIGHT_ABSENT)
    ok &= lstate != -2

    t = max(1, int(cw.max())) if n else 1
    k = int(cd.max()) if n else 0
    r = int(cr.max()) if n else 0
    wmask = np.arange(t)[None, :] < cw[:, None]
    dmask = np.arange(k)[None, :] < cd[:, None]
    rmask = np.arange(r)[None, :] < cr[:, None]

    def fill(mask: BoolArray, flat: Any, pad: float, dtype: Any = np.float64) -> Any:
        out = np.full(mask.shape, pad, dtype=dtype)
        if len(flat):
            out[mask] = flat
        return out

    step_col = col(step_arr.fill_null(-1)).astype(np.float64)
    bounds = np.stack([f64(bnd.field(b)) for b in BOUND_NAMES], axis=1) if n else np.zeros((0, 5))
    bounds[~valid(bnd)] = _NAN

    def dfield(name: str) -> FloatArray:
        return f64(det_flat.field(name)) if len(det_flat) else np.zeros(0)

    def rfield(name: str) -> FloatArray:
        return f64(rad_flat.field(name)) if len(rad_flat) else np.zeros(0)

    arrays: dict[str, Any] = {
        "ego_speed_mps": f64(speed_arr),
        "wheelbase_m": f64(ego.field("wheelbase_m")),
        "proposal_u": f64(prop.field("u")),
        "proposal_s": f64(prop.field("s")),
        "waypoints_x_m": fill(wmask, f64(wp_x), 0.0),
        "waypoints_y_m": fill(wmask, f64(wp_y), 0.0),
        "waypoints_mask": wmask,
        "det_x_m": fill(dmask, dfield("x_m"), 0.0),
        "det_y_m": fill(dmask, dfield("y_m"), 0.0),
        "det_class": fill(dmask, np.maximum(dcls, 0), 0, np.int64),
        "det_confidence": fill(dmask, dfield("confidence"), 0.0),
        "det_length_m": fill(dmask, dfield("length_m"), 0.0),
        "det_width_m": fill(dmask, dfield("width_m"), 0.0),
        "det_vx_mps": fill(dmask, dfield("vx_mps"), _NAN),
        "det_vy_mps": fill(dmask, dfield("vy_mps"), _NAN),
        "det_mask": dmask,
        "radar_x_m": fill(rmask, rfield("x_m"), 0.0),
        "radar_y_m": fill(rmask, rfield("y_m"), 0.0),
        "radar_radial_mps": fill(rmask, rfield("radial_velocity_mps"), 0.0),
        "radar_mask": rmask,
        "light_state": lstate,
        "light_stop_line_m": np.where(light_on, f64(light.field("stop_line_m")), 0.0),
        "light_confidence_bev": np.where(light_on, f64(light.field("confidence_bev")), _NAN),
        "light_confidence_detector": np.where(light_on, f64(light.field("confidence_detector")), _NAN),
        "speed_limit_mps": f64(scene.field("speed_limit_mps")),
        "_counts": (cw, cd, cr),
        "_step": step_col,
        "_out_u": f64(output.field("u")),
        "_out_s": f64(output.field("s")),
        "_bounds": bounds,
    }
    keep = ok & _valid_lanes(arrays)
    builder = _Builder()
    builder.lines = lines
    builder.episode = col(ep_arr.fill_null("")).tolist()
    builder.step = [int(s) for s in step_col.tolist()]
    table = pa.Table.from_batches([batch])
    rows_needed = np.nonzero(~keep)[0].tolist()
    slow = [(lines[i], table.slice(i, 1).to_pylist()[0]) for i in rows_needed]
    records: list[TraceRecord] = []
    errors: list[tuple[int, TraceError]] = []
    _fallback_into(slow, records, errors)
    builder.raws = [_LazyRow(table, i) for i in range(n)]  # type: ignore[misc]
    return _assemble(builder, arrays, keep, records, errors, len(slow), _lazy_record)


def _lazy_record(line: int, raw: Any) -> TraceRecord:
    return _reference_record(line, raw.get())


class _LazyRow:
    """A Parquet row, read as a dict only if the reference must decide its record."""

    __slots__ = ("_i", "_table")

    def __init__(self, table: Any, i: int) -> None:
        self._table, self._i = table, i

    def get(self) -> dict[str, Any]:
        row: dict[str, Any] = self._table.slice(self._i, 1).to_pylist()[0]
        return row

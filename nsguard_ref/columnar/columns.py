"""A chunk of records as columns (:class:`Columns`): the range checks over arrays, the assembly
into a :class:`~nsguard_ref.fast.SceneBatch` and the reference reader's records merged back in."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from nsguard_ref.columnar.records import NAN, BoolArray, FloatArray, RecordBuilder
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.domain import MAX_WAYPOINTS, RANGES
from nsguard_ref.errors import SceneError
from nsguard_ref.fast import LIGHT_ABSENT, SceneBatch, pack
from nsguard_ref.trace import RawRecord, TraceError, TraceRecord, decode_raw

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


def valid_lanes(a: dict[str, Any]) -> BoolArray:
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
_PADS: Final = {"det_vx_mps": NAN, "det_vy_mps": NAN}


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


def assemble(
    builder: RecordBuilder,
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
    lines: list[int]
    raws: list[RawRecord | TraceRecord]
    if len(idx) == len(keep):  # every record kept (the usual chunk): the lists as they are
        ep[:] = builder.episode
        lines, raws, step = list(builder.lines), list(builder.raws), list(builder.step)
    else:
        il = idx.tolist()
        ep[:] = [builder.episode[i] for i in il]
        lines = [builder.lines[i] for i in il]
        raws = [builder.raws[i] for i in il]
        step = [builder.step[i] for i in il]
    fast_part = SceneBatch(**lanes, episode=ep) if len(idx) else None
    episode = ep.tolist()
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
            [[(r.bounds or {}).get(b, NAN) for b in BOUND_NAMES] for r in fallback_records], dtype=np.float64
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


def reference_record(line: int, raw: RawRecord) -> TraceRecord:
    item = decode_raw(line, raw)
    if not isinstance(item, TraceRecord):  # pragma: no cover - the column path accepted it
        raise SceneError("$", raw, f"line {line}: the column and reference readers disagree: {item}")
    return item


def fallback_into(
    pairs: Sequence[tuple[int, RawRecord]], records: list[TraceRecord], errors: list[tuple[int, TraceError]]
) -> None:
    for line, raw in pairs:
        item = decode_raw(line, raw)
        if isinstance(item, TraceError):
            errors.append((line, item))
        else:
            records.append(item)

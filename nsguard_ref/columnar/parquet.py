"""Parquet row batches of the trace layout read column by column into :class:`Columns`."""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from nsguard_ref.columnar.columns import Columns, assemble, fallback_into, reference_record, valid_lanes
from nsguard_ref.columnar.records import NAN, BoolArray, FloatArray, RecordBuilder, fill, lane_masks
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.fast import LIGHT_ABSENT
from nsguard_ref.scene import DETECTION_CLASSES, TRAFFIC_LIGHT_STATES
from nsguard_ref.trace import TraceError, TraceRecord, arrow_schema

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
        out: FloatArray = col(arr.fill_null(NAN)).astype(np.float64, copy=False)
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

    def codes(arr: Any, names: Sequence[str], missing: int) -> npt.NDArray[np.int64]:
        """Each string's index in ``names`` (``missing`` for any other string), in Arrow."""
        index = pc.index_in(arr, value_set=pa.array(list(names), arr.type))
        out: npt.NDArray[np.int64] = col(index.fill_null(missing)).astype(np.int64)
        return out

    dcls = np.zeros(0, np.int64)
    if len(det_flat):
        dcls = codes(det_flat.field("class").fill_null(""), DETECTION_CLASSES, -1)
    ok &= ~bad_rows(dcls >= 0, cd)
    lstate = codes(light.field("state").fill_null("none"), TRAFFIC_LIGHT_STATES, -2)
    lstate = np.where(light_on, lstate, LIGHT_ABSENT)
    ok &= lstate != -2

    wmask, dmask, rmask = lane_masks(n, cw, cd, cr)

    step_col = col(step_arr.fill_null(-1)).astype(np.float64)
    bounds = np.stack([f64(bnd.field(b)) for b in BOUND_NAMES], axis=1) if n else np.zeros((0, 5))
    bounds[~valid(bnd)] = NAN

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
        "det_vx_mps": fill(dmask, dfield("vx_mps"), NAN),
        "det_vy_mps": fill(dmask, dfield("vy_mps"), NAN),
        "det_mask": dmask,
        "radar_x_m": fill(rmask, rfield("x_m"), 0.0),
        "radar_y_m": fill(rmask, rfield("y_m"), 0.0),
        "radar_radial_mps": fill(rmask, rfield("radial_velocity_mps"), 0.0),
        "radar_mask": rmask,
        "light_state": lstate,
        "light_stop_line_m": np.where(light_on, f64(light.field("stop_line_m")), 0.0),
        "light_confidence_bev": np.where(light_on, f64(light.field("confidence_bev")), NAN),
        "light_confidence_detector": np.where(light_on, f64(light.field("confidence_detector")), NAN),
        "speed_limit_mps": f64(scene.field("speed_limit_mps")),
        "_counts": (cw, cd, cr),
        "_step": step_col,
        "_out_u": f64(output.field("u")),
        "_out_s": f64(output.field("s")),
        "_bounds": bounds,
    }
    keep = ok & valid_lanes(arrays)
    builder = RecordBuilder()
    builder.lines = lines
    builder.episode = col(ep_arr.fill_null("")).tolist()
    builder.step = [int(s) for s in step_col.tolist()]
    table = pa.Table.from_batches([batch])
    rows_needed = np.nonzero(~keep)[0].tolist()
    slow = [(lines[i], table.slice(i, 1).to_pylist()[0]) for i in rows_needed]
    records: list[TraceRecord] = []
    errors: list[tuple[int, TraceError]] = []
    fallback_into(slow, records, errors)
    builder.raws = [_LazyRow(table, i) for i in range(n)]  # type: ignore[misc]
    return assemble(builder, arrays, keep, records, errors, len(slow), _lazy_record)


def _lazy_record(line: int, raw: Any) -> TraceRecord:
    return reference_record(line, raw.get())


class _LazyRow:
    """A Parquet row, read as a dict only if the reference must decide its record."""

    __slots__ = ("_i", "_table")

    def __init__(self, table: Any, i: int) -> None:
        self._table, self._i = table, i

    def get(self) -> dict[str, Any]:
        row: dict[str, Any] = self._table.slice(self._i, 1).to_pylist()[0]
        return row

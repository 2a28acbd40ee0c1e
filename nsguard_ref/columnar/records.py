"""The JSON Lines records as typed ``msgspec`` structs, and the column lists built from them
(one append per value, no Python object kept per record)."""

from __future__ import annotations

import math
from typing import Any, Final, Literal

import msgspec
import numpy as np
import numpy.typing as npt

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.fast import LIGHT_ABSENT
from nsguard_ref.scene import DETECTION_CLASSES, SCHEMA_ID, TRAFFIC_LIGHT_STATES
from nsguard_ref.trace import RawRecord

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


DECODER: Final = msgspec.json.Decoder(_Record)
_CLASS_CODE: Final = {c: i for i, c in enumerate(DETECTION_CLASSES)}
_LIGHT_CODE: Final = {c: i for i, c in enumerate(TRAFFIC_LIGHT_STATES)}
NAN: Final = math.nan

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


# ---------------------------------------------------------------------------------- builders


def lane_masks(
    n: int, n_wp: npt.NDArray[np.int64], n_det: npt.NDArray[np.int64], n_rad: npt.NDArray[np.int64]
) -> tuple[BoolArray, BoolArray, BoolArray]:
    """The padded layout of :class:`~nsguard_ref.fast.SceneBatch` for ``n`` records with these
    counts of waypoints, detections and radar returns: per record, which slots of the padded
    waypoint (at least one), detection and radar arrays hold an item."""
    t = max(1, int(n_wp.max())) if n else 1
    k = int(n_det.max()) if n else 0
    r = int(n_rad.max()) if n else 0
    return (
        np.arange(t)[None, :] < n_wp[:, None],
        np.arange(k)[None, :] < n_det[:, None],
        np.arange(r)[None, :] < n_rad[:, None],
    )


def fill(mask: BoolArray, flat: Any, pad: float, dtype: Any = np.float64) -> Any:
    """A padded array of ``mask``'s shape: the items ``flat`` in the slots ``mask`` marks (row by
    row), ``pad`` elsewhere."""
    out = np.full(mask.shape, pad, dtype=dtype)
    if len(flat):
        out[mask] = flat
    return out


class RecordBuilder:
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
            bounds = (NAN, NAN, NAN, NAN, NAN)
        else:
            keys += 1
            if b is None:
                bounds = (NAN, NAN, NAN, NAN, NAN)
            else:
                vals = (b.coll, b.speed, b.red, b.ped, b.lat)
                bounds = tuple(NAN if v is _UNSET else v for v in vals)  # type: ignore[assignment]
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
        self.wb.append(NAN if wb is None or wb is _UNSET else wb)
        self.pu.append(sc.proposal.u)
        self.ps.append(sc.proposal.s)
        lim = sc.speed_limit_mps
        self.limit.append(NAN if lim is None or lim is _UNSET else lim)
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
                cvx.append(NAN if vx is None or vx is _UNSET else vx)
                cvy.append(NAN if vy is None or vy is _UNSET else vy)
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
            self.lbev.append(NAN)
            self.ldet.append(NAN)
        else:
            self.lstate.append(_LIGHT_CODE[light.state])
            self.lline.append(light.stop_line_m)
            bev, det = light.confidence_bev, light.confidence_detector
            self.lbev.append(NAN if bev is None or bev is _UNSET else bev)
            self.ldet.append(NAN if det is None or det is _UNSET else det)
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
        wmask, dmask, rmask = lane_masks(n, cw, cd, cr)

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
            "det_vx_mps": fill(dmask, cvx, NAN),
            "det_vy_mps": fill(dmask, cvy, NAN),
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

"""The fast guard's input: B scenes as padded arrays with masks (:class:`SceneBatch`, :func:`pack`).

A :class:`SceneBatch` holds one scene per lane, padded to the batch's largest numbers of
waypoints, detections and radar returns, with masks marking the real entries; every real entry is
validated on construction as :class:`~nsguard_ref.scene.Scene` validates it (the same physical
domain, :data:`nsguard_ref.domain.RANGES`), and a bad value raises
:class:`~nsguard_ref.errors.SceneError` naming the array and the lane. :meth:`SceneBatch.scene`
is the inverse of :func:`pack`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from nsguard_ref import scene_fields
from nsguard_ref.domain import MAX_WAYPOINTS, RANGES
from nsguard_ref.errors import SceneError
from nsguard_ref.fast.floats import BoolArray, FloatArray, IntArray, ObjArray
from nsguard_ref.scene import (
    DETECTION_CLASSES,
    TRAFFIC_LIGHT_STATES,
    Command,
    Detection,
    Ego,
    RadarReturn,
    Scene,
    TrafficLight,
)

__all__ = ["LIGHT_ABSENT", "SceneBatch", "pack"]

LIGHT_ABSENT: Final = -1
"""``SceneBatch.light_state`` code of a scene without a traffic light."""


def _as_float(name: str, value: Any, shape: tuple[int, ...]) -> FloatArray:
    arr = np.ascontiguousarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise SceneError(name, f"array of shape {arr.shape}", f"expected shape {shape}")
    return arr


def _as_int(name: str, value: Any, shape: tuple[int, ...]) -> IntArray:
    raw = np.asarray(value)
    if raw.dtype.kind not in "iu":
        raise SceneError(name, f"array of dtype {raw.dtype}", "expected integer codes")
    arr = np.ascontiguousarray(raw, dtype=np.int64)
    if arr.shape != shape:
        raise SceneError(name, f"array of shape {arr.shape}", f"expected shape {shape}")
    return arr


def _as_mask(name: str, value: Any, shape: tuple[int, ...]) -> BoolArray:
    raw = np.asarray(value)
    if raw.dtype != np.bool_:
        raise SceneError(name, f"array of dtype {raw.dtype}", "expected a boolean mask")
    arr = np.ascontiguousarray(raw)
    if arr.shape != shape:
        raise SceneError(name, f"array of shape {arr.shape}", f"expected shape {shape}")
    return arr


def _where(name: str, bad: BoolArray, values: npt.NDArray[Any], reason: str) -> None:
    """Raise a :class:`SceneError` naming the first lane (and slot) where ``bad`` holds."""
    if np.any(bad):
        at = tuple(int(i) for i in np.argwhere(bad)[0])
        raise SceneError(f"{name}[{', '.join(map(str, at))}]", values[at].item(), reason)


@dataclass(frozen=True, eq=False)
class SceneBatch:
    """B scenes as padded float64 arrays with masks (the input of :meth:`FastGuard.step_batch`).

    Lane ``i`` holds one scene; ``T``, ``K``, ``R`` are the largest numbers of waypoints, detections
    and radar returns in the batch, and each ``*_mask`` marks the real entries (waypoints must be a
    prefix of their row; detections and radar may be masked anywhere). Padding values are ignored.
    Absent optional values are NaN: ``wheelbase_m`` (profile's L), ``speed_limit_mps`` (urban
    ceiling), ``det_vx_mps``/``det_vy_mps`` (no velocity), ``light_confidence_bev`` /
    ``light_confidence_detector`` (not given). Units and sign conventions are those of
    :class:`~nsguard_ref.scene.Scene` (ego frame, x forward, y left, metres, m/s).

    Every real entry is validated on construction like a :class:`~nsguard_ref.scene.Scene`; a bad
    value raises :class:`~nsguard_ref.errors.SceneError` whose field names the array and the lane
    (``det_confidence[3, 1]``).

    Attributes
    ----------
    ego_speed_mps, wheelbase_m, proposal_u, proposal_s : (B,) float64
        Ego speed (>= 0), wheelbase override (> 0 or NaN), proposal x0 = [u0, s0] in [−1, 1]².
    waypoints_x_m, waypoints_y_m : (B, T) float64
        The planned path W; ``waypoints_mask`` (B, T) marks the T_i >= 1 real points.
    det_x_m, det_y_m, det_confidence, det_length_m, det_width_m, det_vx_mps, det_vy_mps : (B, K)
        Detections K; ``det_class`` (B, K) int64 codes into
        :data:`~nsguard_ref.scene.DETECTION_CLASSES`; ``det_mask`` (B, K).
    radar_x_m, radar_y_m, radar_radial_mps : (B, R) float64
        Radar returns V (radial velocity negative when closing); ``radar_mask`` (B, R).
    light_state : (B,) int64
        Code into :data:`~nsguard_ref.scene.TRAFFIC_LIGHT_STATES`, or :data:`LIGHT_ABSENT`.
    light_stop_line_m, light_confidence_bev, light_confidence_detector : (B,) float64
        The light's stop-line distance along the path and its two confidences (NaN = not given).
    speed_limit_mps : (B,) float64
        Posted limit (> 0) or NaN.
    episode : (B,) object array or None
        Episode ids (str or None) for stateful stepping; ``None`` means no lane has one.
    """

    ego_speed_mps: FloatArray
    wheelbase_m: FloatArray
    proposal_u: FloatArray
    proposal_s: FloatArray
    waypoints_x_m: FloatArray
    waypoints_y_m: FloatArray
    waypoints_mask: BoolArray
    det_x_m: FloatArray
    det_y_m: FloatArray
    det_class: IntArray
    det_confidence: FloatArray
    det_length_m: FloatArray
    det_width_m: FloatArray
    det_vx_mps: FloatArray
    det_vy_mps: FloatArray
    det_mask: BoolArray
    radar_x_m: FloatArray
    radar_y_m: FloatArray
    radar_radial_mps: FloatArray
    radar_mask: BoolArray
    light_state: IntArray
    light_stop_line_m: FloatArray
    light_confidence_bev: FloatArray
    light_confidence_detector: FloatArray
    speed_limit_mps: FloatArray
    episode: ObjArray | None = None

    def __post_init__(self) -> None:
        s = object.__setattr__
        b = int(np.shape(self.ego_speed_mps)[0]) if np.ndim(self.ego_speed_mps) == 1 else -1
        if b < 0:
            raise SceneError("ego_speed_mps", f"shape {np.shape(self.ego_speed_mps)}", "expected a 1-D array")
        t = int(np.shape(self.waypoints_mask)[1]) if np.ndim(self.waypoints_mask) == 2 else -1
        k = int(np.shape(self.det_mask)[1]) if np.ndim(self.det_mask) == 2 else -1
        r = int(np.shape(self.radar_mask)[1]) if np.ndim(self.radar_mask) == 2 else -1
        for name, n in (("waypoints_mask", t), ("det_mask", k), ("radar_mask", r)):
            if n < 0:
                raise SceneError(name, f"shape {np.shape(getattr(self, name))}", "expected a 2-D mask (B, n)")
        lane, wp, det, rad = (b,), (b, t), (b, k), (b, r)
        for name in ("ego_speed_mps", "wheelbase_m", "proposal_u", "proposal_s"):
            s(self, name, _as_float(name, getattr(self, name), lane))
        for name in ("light_stop_line_m", "light_confidence_bev", "light_confidence_detector"):
            s(self, name, _as_float(name, getattr(self, name), lane))
        s(self, "speed_limit_mps", _as_float("speed_limit_mps", self.speed_limit_mps, lane))
        s(self, "light_state", _as_int("light_state", self.light_state, lane))
        s(self, "waypoints_mask", _as_mask("waypoints_mask", self.waypoints_mask, wp))
        s(self, "det_mask", _as_mask("det_mask", self.det_mask, det))
        s(self, "radar_mask", _as_mask("radar_mask", self.radar_mask, rad))
        s(self, "det_class", _as_int("det_class", self.det_class, det))
        for name in ("waypoints_x_m", "waypoints_y_m"):
            s(self, name, _as_float(name, getattr(self, name), wp))
        for name in (
            "det_x_m",
            "det_y_m",
            "det_confidence",
            "det_length_m",
            "det_width_m",
            "det_vx_mps",
            "det_vy_mps",
        ):
            s(self, name, _as_float(name, getattr(self, name), det))
        for name in ("radar_x_m", "radar_y_m", "radar_radial_mps"):
            s(self, name, _as_float(name, getattr(self, name), rad))
        for names, mask, pad in (
            (("waypoints_x_m", "waypoints_y_m"), self.waypoints_mask, 0.0),
            (("det_x_m", "det_y_m", "det_confidence", "det_length_m", "det_width_m"), self.det_mask, 0.0),
            (("det_vx_mps", "det_vy_mps"), self.det_mask, math.nan),
            (("radar_x_m", "radar_y_m", "radar_radial_mps"), self.radar_mask, 0.0),
        ):
            if not mask.all():
                for name in names:
                    s(self, name, np.where(mask, getattr(self, name), pad))
        if not self.det_mask.all():
            s(self, "det_class", np.where(self.det_mask, self.det_class, 0))
        absent = self.light_state == LIGHT_ABSENT
        if absent.any():
            s(self, "light_stop_line_m", np.where(absent, 0.0, self.light_stop_line_m))
            for name in ("light_confidence_bev", "light_confidence_detector"):
                s(self, name, np.where(absent, math.nan, getattr(self, name)))
        if self.episode is not None:
            ep = np.asarray(self.episode, dtype=object)
            if ep.shape != lane:
                raise SceneError("episode", f"array of shape {ep.shape}", f"expected shape {lane}")
            s(self, "episode", ep)
        self._validate()

    def _validate(self) -> None:
        finite = np.isfinite
        for name in ("ego_speed_mps", "proposal_u", "proposal_s"):
            v = getattr(self, name)
            _where(name, ~finite(v), v, "must be a finite number (NaN and ±inf are not allowed)")
        _where("ego_speed_mps", self.ego_speed_mps < 0.0, self.ego_speed_mps, "must be >= 0")
        for name in ("proposal_u", "proposal_s"):
            v = getattr(self, name)
            _where(name, np.abs(v) > 1.0, v, "must lie in [-1, 1]")
        wb = self.wheelbase_m
        _where("wheelbase_m", np.isinf(wb) | (wb <= 0.0), wb, "must be > 0 (NaN = the profile's)")
        lim = self.speed_limit_mps
        _where("speed_limit_mps", np.isinf(lim) | (lim <= 0.0), lim, "must be > 0 (NaN = none)")
        m = self.waypoints_mask
        if m.shape[0] and m.shape[1] == 0:
            raise SceneError("waypoints_mask", "shape (B, 0)", "must hold at least one waypoint (T >= 1)")
        if m.shape[1]:
            first = m[:, 0]
            _where("waypoints_mask", ~first, first, "must hold at least one waypoint (T >= 1)")
        _where("waypoints_mask", m[:, 1:] & ~m[:, :-1], m, "real waypoints must be a prefix of the row")
        for name in ("waypoints_x_m", "waypoints_y_m"):
            v = getattr(self, name)
            _where(name, m & ~finite(v), v, "must be a finite number (NaN and ±inf are not allowed)")
        dm = self.det_mask
        for name in ("det_x_m", "det_y_m", "det_confidence", "det_length_m", "det_width_m"):
            v = getattr(self, name)
            _where(name, dm & ~finite(v), v, "must be a finite number (NaN and ±inf are not allowed)")
        c = self.det_class
        _where(
            "det_class",
            dm & ((c < 0) | (c >= len(DETECTION_CLASSES))),
            c,
            f"unknown class code; expected 0..{len(DETECTION_CLASSES) - 1} ({', '.join(DETECTION_CLASSES)})",
        )
        conf = self.det_confidence
        _where("det_confidence", dm & ((conf < 0.0) | (conf > 1.0)), conf, "must lie in [0, 1]")
        for name in ("det_length_m", "det_width_m"):
            v = getattr(self, name)
            _where(name, dm & (v < 0.0), v, "must be >= 0")
        vx, vy = self.det_vx_mps, self.det_vy_mps
        _where("det_vx_mps", dm & np.isinf(vx), vx, "must be finite (NaN = no velocity)")
        _where("det_vy_mps", dm & np.isinf(vy), vy, "must be finite (NaN = no velocity)")
        _where(
            "det_vx_mps", dm & (np.isnan(vx) != np.isnan(vy)), vx, "vx_mps and vy_mps must be given together"
        )
        rm = self.radar_mask
        for name in ("radar_x_m", "radar_y_m", "radar_radial_mps"):
            v = getattr(self, name)
            _where(name, rm & ~finite(v), v, "must be a finite number (NaN and ±inf are not allowed)")
        st = self.light_state
        _where(
            "light_state",
            (st < LIGHT_ABSENT) | (st >= len(TRAFFIC_LIGHT_STATES)),
            st,
            f"unknown state code; expected -1 (no light) or 0..{len(TRAFFIC_LIGHT_STATES) - 1}",
        )
        present = st != LIGHT_ABSENT
        sl = self.light_stop_line_m
        _where("light_stop_line_m", present & ~finite(sl), sl, "must be a finite number")
        for name in ("light_confidence_bev", "light_confidence_detector"):
            v = getattr(self, name)
            _where(
                name, present & (np.isinf(v) | (v < 0.0) | (v > 1.0)), v, "must lie in [0, 1] (NaN = none)"
            )
        if self.waypoints_mask.shape[1] > MAX_WAYPOINTS:
            _where(
                "waypoints_mask",
                self.waypoints_mask[:, MAX_WAYPOINTS:],
                self.waypoints_mask[:, MAX_WAYPOINTS:],
                f"at most {MAX_WAYPOINTS} waypoints (spec/scene.schema.json)",
            )
        lanes = np.ones(self.size, dtype=bool)
        # every batch array of the table of scene fields, over the real entries of its object
        masks = {"ego": lanes, "scene": lanes, "command": lanes, "point": m}
        masks |= {"detection": dm, "radar_return": rm, "traffic_light": present}
        for group_name, mask in masks.items():
            for f in scene_fields.group(group_name).fields:
                if f.batch is None:
                    continue
                name, key, nan_ok = f.batch, f"{group_name}.{f.name}", f.nullable
                v = getattr(self, name)
                r = RANGES[key]
                lo_ok = (v > r.lo) if r.lo_open else (v >= r.lo)
                hi_ok = (v < r.hi) if r.hi_open else (v <= r.hi)
                inside = lo_ok & hi_ok
                if nan_ok:
                    inside |= np.isnan(v)
                why = f"outside the physical domain {r.text} (spec/scene.schema.json)"
                _where(name, mask & ~inside, v, why)

    @property
    def size(self) -> int:
        """The number of lanes B."""
        return int(self.ego_speed_mps.shape[0])

    def __len__(self) -> int:
        return self.size

    def take(self, index: npt.ArrayLike | slice) -> SceneBatch:
        """The lanes ``index`` (an integer array, a slice or a boolean mask) as a new batch.

        The lanes are already validated, so the new batch is not checked again (a slice is a view).
        """
        sel: Any = index
        out = object.__new__(SceneBatch)
        for f in _BATCH_FIELDS:
            v = getattr(self, f)
            object.__setattr__(out, f, None if v is None else v[sel])
        return out

    def scene(self, i: int) -> Scene:
        """Lane ``i`` as a :class:`~nsguard_ref.scene.Scene` (the inverse of :func:`pack`)."""
        wm = self.waypoints_mask[i]
        wps = tuple(zip(self.waypoints_x_m[i][wm].tolist(), self.waypoints_y_m[i][wm].tolist(), strict=True))
        dets = []
        for k in np.nonzero(self.det_mask[i])[0]:
            vx, vy = float(self.det_vx_mps[i, k]), float(self.det_vy_mps[i, k])
            dets.append(
                Detection(
                    float(self.det_x_m[i, k]),
                    float(self.det_y_m[i, k]),
                    DETECTION_CLASSES[int(self.det_class[i, k])],
                    float(self.det_confidence[i, k]),
                    float(self.det_length_m[i, k]),
                    float(self.det_width_m[i, k]),
                    None if math.isnan(vx) else vx,
                    None if math.isnan(vy) else vy,
                )
            )
        radar = [
            RadarReturn(
                float(self.radar_x_m[i, r]), float(self.radar_y_m[i, r]), float(self.radar_radial_mps[i, r])
            )
            for r in np.nonzero(self.radar_mask[i])[0]
        ]
        light = None
        if int(self.light_state[i]) != LIGHT_ABSENT:
            bev, det = float(self.light_confidence_bev[i]), float(self.light_confidence_detector[i])
            light = TrafficLight(
                TRAFFIC_LIGHT_STATES[int(self.light_state[i])],
                float(self.light_stop_line_m[i]),
                None if math.isnan(bev) else bev,
                None if math.isnan(det) else det,
            )
        wb, lim = float(self.wheelbase_m[i]), float(self.speed_limit_mps[i])
        return Scene(
            ego=Ego(float(self.ego_speed_mps[i]), None if math.isnan(wb) else wb),
            proposal=Command(float(self.proposal_u[i]), float(self.proposal_s[i])),
            waypoints=wps,
            detections=tuple(dets),
            radar=tuple(radar),
            traffic_light=light,
            speed_limit_mps=None if math.isnan(lim) else lim,
            episode=None if self.episode is None else self.episode[i],
        )


_BATCH_FIELDS: Final[tuple[str, ...]] = tuple(SceneBatch.__dataclass_fields__)


def _fill(rows: int, width: int, counts: IntArray, flat: Sequence[float], fill: float) -> FloatArray:
    out = np.full((rows, width), fill, dtype=np.float64)
    if len(flat):
        out[np.arange(width)[None, :] < counts[:, None]] = flat
    return out


def pack(scenes: Sequence[Scene]) -> SceneBatch:
    """Pack scenes into one :class:`SceneBatch` (lane ``i`` = ``scenes[i]``).

    Parameters
    ----------
    scenes
        Validated :class:`~nsguard_ref.scene.Scene` values (``Scene.from_dict`` for JSON).

    Returns
    -------
    SceneBatch
        Padded to the largest list lengths; ``episode`` is kept when any scene has one.
    """
    n = len(scenes)
    speed: list[float] = []
    wb: list[float] = []
    pu: list[float] = []
    ps: list[float] = []
    limit: list[float] = []
    n_wp: list[int] = []
    n_det: list[int] = []
    n_rad: list[int] = []
    wx: list[float] = []
    wy: list[float] = []
    dx: list[float] = []
    dy: list[float] = []
    dcls: list[int] = []
    dconf: list[float] = []
    dlen: list[float] = []
    dwid: list[float] = []
    dvx: list[float] = []
    dvy: list[float] = []
    rx: list[float] = []
    ry: list[float] = []
    rv: list[float] = []
    lstate: list[int] = []
    lline: list[float] = []
    lbev: list[float] = []
    ldet: list[float] = []
    episodes: list[str | None] = []
    nan = math.nan
    code = {c: i for i, c in enumerate(DETECTION_CLASSES)}
    lcode = {c: i for i, c in enumerate(TRAFFIC_LIGHT_STATES)}
    for sc in scenes:
        if not isinstance(sc, Scene):
            raise SceneError(f"scenes[{len(speed)}]", sc, "expected a Scene (use Scene.from_dict for JSON)")
        ego = sc.ego
        speed.append(ego.speed_mps)
        wb.append(nan if ego.wheelbase_m is None else ego.wheelbase_m)
        pu.append(sc.proposal.u)
        ps.append(sc.proposal.s)
        limit.append(nan if sc.speed_limit_mps is None else sc.speed_limit_mps)
        n_wp.append(len(sc.waypoints))
        for x, y in sc.waypoints:
            wx.append(x)
            wy.append(y)
        n_det.append(len(sc.detections))
        for d in sc.detections:
            dx.append(d.x_m)
            dy.append(d.y_m)
            dcls.append(code[d.cls])
            dconf.append(d.confidence)
            dlen.append(d.length_m)
            dwid.append(d.width_m)
            dvx.append(nan if d.vx_mps is None else d.vx_mps)
            dvy.append(nan if d.vy_mps is None else d.vy_mps)
        n_rad.append(len(sc.radar))
        for ret in sc.radar:
            rx.append(ret.x_m)
            ry.append(ret.y_m)
            rv.append(ret.radial_velocity_mps)
        tl = sc.traffic_light
        if tl is None:
            lstate.append(LIGHT_ABSENT)
            lline.append(0.0)
            lbev.append(nan)
            ldet.append(nan)
        else:
            lstate.append(lcode[tl.state])
            lline.append(tl.stop_line_m)
            lbev.append(nan if tl.confidence_bev is None else tl.confidence_bev)
            ldet.append(nan if tl.confidence_detector is None else tl.confidence_detector)
        episodes.append(sc.episode)
    cw = np.array(n_wp, dtype=np.int64)
    cd = np.array(n_det, dtype=np.int64)
    cr = np.array(n_rad, dtype=np.int64)
    t = int(cw.max()) if n else 1
    k = int(cd.max()) if n else 0
    r = int(cr.max()) if n else 0
    cls = np.zeros((n, k), dtype=np.int64)
    dmask = np.arange(k)[None, :] < cd[:, None]
    cls[dmask] = dcls
    ep = None
    if any(e is not None for e in episodes):
        ep = np.empty(n, dtype=object)
        ep[:] = episodes
    return SceneBatch(
        ego_speed_mps=np.array(speed, dtype=np.float64),
        wheelbase_m=np.array(wb, dtype=np.float64),
        proposal_u=np.array(pu, dtype=np.float64),
        proposal_s=np.array(ps, dtype=np.float64),
        waypoints_x_m=_fill(n, t, cw, wx, 0.0),
        waypoints_y_m=_fill(n, t, cw, wy, 0.0),
        waypoints_mask=np.arange(t)[None, :] < cw[:, None],
        det_x_m=_fill(n, k, cd, dx, 0.0),
        det_y_m=_fill(n, k, cd, dy, 0.0),
        det_class=cls,
        det_confidence=_fill(n, k, cd, dconf, 0.0),
        det_length_m=_fill(n, k, cd, dlen, 0.0),
        det_width_m=_fill(n, k, cd, dwid, 0.0),
        det_vx_mps=_fill(n, k, cd, dvx, nan),
        det_vy_mps=_fill(n, k, cd, dvy, nan),
        det_mask=dmask,
        radar_x_m=_fill(n, r, cr, rx, 0.0),
        radar_y_m=_fill(n, r, cr, ry, 0.0),
        radar_radial_mps=_fill(n, r, cr, rv, 0.0),
        radar_mask=np.arange(r)[None, :] < cr[:, None],
        light_state=np.array(lstate, dtype=np.int64),
        light_stop_line_m=np.array(lline, dtype=np.float64),
        light_confidence_bev=np.array(lbev, dtype=np.float64),
        light_confidence_detector=np.array(ldet, dtype=np.float64),
        speed_limit_mps=np.array(limit, dtype=np.float64),
        episode=ep,
    )

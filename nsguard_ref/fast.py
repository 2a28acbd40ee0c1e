r"""The fast guard: every rule and the projection, vectorised over a batch of scenes (numpy).

This is the implementation the oracle certifies first (DESIGN.md §8). It computes, for B scenes at
once, what :meth:`nsguard_ref.guard.Guard.step` computes for one: the five bounds of g (paper
Eq. 4) from R1–R5 and the executed command x* (paper Eq. 11), with the binding rules and the R1
coast/recovery state. It mirrors the reference procedures branch for branch — the path gate to
the obstacle's near side with the bypass-intent corridor (Eq. 6), channels A and B with radar
fusion to the detection's box and, without a fused return, its reported velocity along the path,
the gap, v_allow (Eq. 7),
the template (Eq. 8), the emergency cap, the throttle block, the sampled-data cap, R2, R3 with
confidence grading, the dilemma zone and the yellow option, R4's corridor and worst-case closing
speed, R5 with the scene's wheelbase — and evaluates every formula through the ``vector`` twins
of :mod:`nsguard_ref.formulas` (generated from the sympy derivations; nothing is retyped here).

Projection. For an axis-aligned rules table (every row of D constrains one command axis with
coefficient ±1, which :func:`nsguard_ref.constraints.is_axis_aligned` plus a unit check
establishes at construction) the Euclidean projection onto C is the coordinate clamp; with the
shipped table

.. math::

    u^\star = \min(u_0, g_\text{coll}, g_\text{speed}, g_\text{red}, g_\text{ped}),
    \qquad s^\star = \operatorname{clip}(s_0, -g_\text{lat}, g_\text{lat})
    \qquad \text{(paper Eqs. 10–11)}.

A coupled table is refused with :class:`FastGuardError`: use the reference guard for it.

Floating point. The reference computes distances with :func:`math.hypot`, whose result differs
from ``numpy.hypot`` (the C library's) in about one case in two hundred; :func:`math_hypot` is the
same algorithm vectorised, so gates, ties and gaps agree bit for bit. The ``vector`` twins of the
formulas square with a multiplication where their ``math`` twins call ``pow``; the two differ by at
most an ulp (≈1e-14 m/s in v_allow, rarely), which the oracle's tolerance absorbs.

Layout. :func:`pack` turns scenes into a :class:`SceneBatch` (padded arrays with masks for the
variable numbers of waypoints, detections and radar returns); :meth:`FastGuard.step_batch` steps
every lane at once and threads a :class:`FastState` (R1's track per lane), so B parallel episodes
advance together; :meth:`FastGuard.run_episode` runs one sequence.

Examples
--------
Known answer, by hand: a vehicle (length 4 m) 30 m ahead on a straight path, the ego at 10 m/s
proposing u = 1. The gap is 30 − 2.5 (front overhang) − 2 (half length) − 1 (margin) = 24.5 m;
with v_obs = 0 (no radar), v_allow solves 0.3 v + v²/8 = 24.5, v = −1.2 + √(1.44 + 196) =
12.8513 m/s; the template gives (12.8513 − 10)/2 = 1.4256 → 1, but the throttle block
(0 − 10 <= 1) caps it at 0, so u* = 0.

>>> from nsguard_ref.scene import Command, Detection, Ego, Scene
>>> sc = Scene(Ego(10.0), Command(1.0, 0.0), ((10.0, 0.0), (40.0, 0.0)),
...            (Detection(30.0, 0.0, "vehicle", 0.9, 4.0, 1.8),))
>>> d, state = FastGuard("paper").step_batch(pack([sc]))
>>> float(d.u[0]), float(d.coll[0]), d.binding_names(0), float(state.gap_m[0])
(0.0, 0.0, ('R1',), 24.5)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import numpy.typing as npt

from nsguard_ref.constraints import BOUND_NAMES, TABLE, RulesTable, is_axis_aligned
from nsguard_ref.domain import MAX_WAYPOINTS, RANGES
from nsguard_ref.errors import NsguardError, SceneError
from nsguard_ref.formulas import Formulas
from nsguard_ref.guard import GuardState
from nsguard_ref.params import Params, load_params
from nsguard_ref.rules import RULES, Track
from nsguard_ref.rules.r1_collision import MIN_COS_FOR_RADIAL, SOLID_CLASSES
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

__all__ = [
    "LIGHT_ABSENT",
    "RULE_NAMES",
    "BatchDecision",
    "FastGuard",
    "FastGuardError",
    "FastState",
    "SceneBatch",
    "math_hypot",
    "pack",
]

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]
ObjArray = npt.NDArray[np.object_]

RULE_NAMES: Final[tuple[str, ...]] = tuple(r.name for r in RULES)
"""The rules, in the order of :attr:`BatchDecision.binding`'s columns (``R1`` … ``R5``)."""

LIGHT_ABSENT: Final = -1
"""``SceneBatch.light_state`` code of a scene without a traffic light."""

_SOLID_LUT: Final = np.array([c in SOLID_CLASSES for c in DETECTION_CLASSES], dtype=bool)
_PEDESTRIAN: Final = DETECTION_CLASSES.index("pedestrian")
_RED: Final = TRAFFIC_LIGHT_STATES.index("red")
_YELLOW: Final = TRAFFIC_LIGHT_STATES.index("yellow")

_SPLIT: Final = 134217729.0  # 2**27 + 1: Veltkamp's splitter for a lossless float64 square
_DBL_MIN: Final = 2.0**-1022
_TINY_MAX: Final = 2.0**-1024  # below this the power-of-two scale of math.hypot would overflow
_REL: Final = 1e-12  # screening margin: far above the few-ulp error of the fast forms
_FLOOR2: Final = 1e-270  # squared distances below this are re-decided with math_hypot
_CEIL2: Final = 1e280  # ... and above this (the squares may have overflowed)


class FastGuardError(NsguardError):
    """The fast guard cannot serve this configuration (e.g. a coupled rules table)."""


# ----------------------------------------------------------------------------- float helpers


def _square_exact(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``a*a`` as ``hi + lo`` exactly (Veltkamp split, Dekker product); ``|a| < 2**996``."""
    hi = a * a
    c = a * _SPLIT
    ah = c - a
    np.subtract(c, ah, out=ah)  # the high 26 bits of a
    al = a - ah
    np.multiply(ah, ah, out=c)
    c -= hi
    lo = ah * al
    lo *= 2.0
    lo += c
    np.multiply(al, al, out=c)
    lo += c
    return hi, lo


def math_hypot(x: npt.ArrayLike, y: npt.ArrayLike) -> FloatArray:
    r"""Elementwise :math:`\sqrt{x^2 + y^2}` computed exactly as :func:`math.hypot` computes it.

    The algorithm (CPython's ``vector_norm``): scale by a power of two so the larger magnitude lies
    in [0.5, 1), accumulate the squares losslessly as a double-length sum, take the square root and
    apply one differential (Newton) correction. ``numpy.hypot`` (the C library's) differs from
    :func:`math.hypot` by an ulp in about one case in two hundred; the reference's gates and gaps
    are computed with :func:`math.hypot`, so the fast guard uses this.

    Parameters
    ----------
    x, y
        Arrays (broadcast together), any finite or non-finite float64.

    Returns
    -------
    numpy.ndarray
        Bit-identical to ``math.hypot`` elementwise, except below ``max(|x|, |y|) < 2**-1024``
        (≈ 5.6e-309), where it may differ by one unit in the last place.

    Examples
    --------
    Known answers: the 3-4-5 triangle, and a case where the C library's ``hypot`` rounds the
    other way (``numpy.hypot(-123.41..., 2.96...)`` is one ulp above ``math.hypot``).

    >>> float(math_hypot(3.0, 4.0))
    5.0
    >>> import math
    >>> float(math_hypot(0.1, 0.2)) == math.hypot(0.1, 0.2)
    True
    """
    bx, by = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
    shape = bx.shape
    ax = np.abs(bx.reshape(-1))  # 1-D: the fast path works in place
    ay = np.abs(by.reshape(-1))
    mx = np.maximum(ax, ay)
    # Regular: mx is a normal float below 2**1022, so the scale 2**-e (mx = f·2**e, f in [0.5, 1))
    # is a normal float built from mx's exponent bits. NaN, ±inf, zero, subnormal and huge maxima
    # take the general path.
    biased = mx.view(np.int64) >> 52
    irregular = (biased - 1).view(np.uint64) >= 2044
    if not np.any(irregular):
        return _hypot_regular(ax, ay, biased).reshape(shape)
    out = np.empty(mx.shape)
    reg = ~irregular
    if np.any(reg):
        out[reg] = _hypot_regular(ax[reg], ay[reg], biased[reg])
    out[irregular] = _hypot_general(ax[irregular], ay[irregular])
    return out.reshape(shape)


def _hypot_regular(ax: FloatArray, ay: FloatArray, biased: IntArray) -> FloatArray:
    """CPython's ``vector_norm`` for two magnitudes whose maximum is a normal float below 2**1022."""
    scale = ((2045 - biased) << 52).view(np.float64)
    a = ax * scale
    b = ay * scale
    with np.errstate(all="ignore"):
        hi, lo = _square_exact(a)
        csum = hi + 1.0
        frac2 = 1.0 - csum
        frac2 += hi
        frac1 = lo + 0.0
        hi, lo = _square_exact(b)
        s = csum + hi
        np.subtract(csum, s, out=csum)
        csum += hi
        frac2 += csum
        frac1 += lo
        csum = s
        h = csum - 1.0
        t = frac1 + frac2
        h += t
        np.sqrt(h, out=h)
        hi, lo = _square_exact(h)
        s = csum - hi
        np.subtract(csum, s, out=csum)
        csum -= hi
        frac2 += csum
        frac1 -= lo
        np.subtract(s, 1.0, out=s)
        np.add(frac1, frac2, out=t)
        s += t
        np.multiply(h, 2.0, out=t)
        s /= t
        h += s
        h /= scale
    return h


def _hypot_general(ax: FloatArray, ay: FloatArray) -> FloatArray:
    """:func:`math_hypot` for any magnitudes: zero, subnormal, huge, infinite or NaN maxima."""
    mx = np.maximum(ax, ay)
    with np.errstate(all="ignore"):
        tiny = (mx < _TINY_MAX) & (mx > 0.0)
        any_tiny = bool(np.any(tiny))
        if any_tiny:
            ax = np.where(tiny, ax / _DBL_MIN, ax)
            ay = np.where(tiny, ay / _DBL_MIN, ay)
            mx = np.where(tiny, mx / _DBL_MIN, mx)
        _, exp = np.frexp(mx)
        scale = np.ldexp(1.0, -exp)
        hi, lo = _square_exact(ax * scale)
        csum = 1.0 + hi
        frac1 = 0.0 + lo
        frac2 = (1.0 - csum) + hi
        hi, lo = _square_exact(ay * scale)
        s = csum + hi
        frac2 = frac2 + ((csum - s) + hi)
        frac1 = frac1 + lo
        csum = s
        h = np.sqrt(csum - 1.0 + (frac1 + frac2))
        hi, lo = _square_exact(h)
        s = csum - hi
        frac2 = frac2 + ((csum - s) - hi)
        frac1 = frac1 - lo
        csum = s
        h = h + (csum - 1.0 + (frac1 + frac2)) / (2.0 * h)
        out = h / scale
        if any_tiny:
            out = np.where(tiny, out * _DBL_MIN, out)
        out = np.where(mx == 0.0, 0.0, out)
        bad = ~np.isfinite(ax) | ~np.isfinite(ay)
        if np.any(bad):
            inf = np.isinf(ax) | np.isinf(ay)
            out = np.where(inf, np.inf, np.where(bad, np.nan, out))
    result: FloatArray = out
    return result


def _hypot_le(ex: FloatArray, ey: FloatArray, d2: FloatArray, bound: float | FloatArray) -> BoolArray:
    """``math.hypot(ex, ey) <= bound`` exactly; ``d2 = ex*ex + ey*ey`` decides the clear cases."""
    b = np.asarray(bound, dtype=np.float64)
    b2 = b * b
    with np.errstate(all="ignore"):
        unsure = (np.abs(d2 - b2) <= 4.0 * _REL * b2 + _FLOOR2) | ~(d2 <= _CEIL2) | ~(b2 <= _CEIL2)
    out: BoolArray = d2 <= b2
    if np.any(unsure):
        idx = np.nonzero(unsure)
        bb = np.broadcast_to(b, d2.shape)[idx]
        out[idx] = math_hypot(ex[idx], ey[idx]) <= bb
    return out


def _within_corridor(
    ex: FloatArray, ey: FloatArray, d2: FloatArray, half_width_m: FloatArray, corridor_m: float
) -> BoolArray:
    """Not ``math.hypot(ex, ey) - half_width_m > corridor_m``: the reference's gate (Eq. 6), exactly.

    The distance to the obstacle's near side is compared with the corridor half-width. Decided
    with ``sqrt(d2)`` where the margin to the threshold is far above its few-ulp error, and with
    :func:`math_hypot` (the reference's own arithmetic) elsewhere.
    """
    with np.errstate(all="ignore"):
        fast = np.sqrt(d2)
        side = fast - half_width_m
        margin = _REL * (fast + half_width_m + corridor_m) + 1e-130
        unsure = ~(np.abs(side - corridor_m) > margin) | ~(d2 <= _CEIL2)
    out: BoolArray = ~(side > corridor_m)
    if np.any(unsure):
        idx = np.nonzero(unsure)
        out[idx] = ~(math_hypot(ex[idx], ey[idx]) - half_width_m[idx] > corridor_m)
    return out


def _first_min_hypot(ex: FloatArray, ey: FloatArray, valid: BoolArray) -> IntArray:
    """Per column, the first row minimising ``math.hypot(ex, ey)`` over ``valid`` rows; arrays (n, M).

    The reference keeps the first candidate that is strictly nearer (``dist < best``); this returns
    that index. Columns are decided on squared distances when the minimum is clear by a margin far
    above their rounding error; near-ties and extreme magnitudes are re-decided with
    :func:`math_hypot`. NaN distances are never chosen; columns with no valid row return 0.
    """
    with np.errstate(all="ignore"):
        d2 = ex * ex + ey * ey
        d2 = np.where(valid & ~np.isnan(d2), d2, np.inf)
        n, m = d2.shape
        best = d2[0].copy() if n else np.full(m, np.inf)
        idx = np.zeros(m, dtype=np.int64)
        for i in range(1, n):
            nearer = d2[i] < best
            np.copyto(idx, i, where=nearer)
            np.minimum(best, d2[i], out=best)
        if n:
            d2[idx, np.arange(m)] = np.inf
        second = d2.min(axis=0) if n else best
        near = (second <= np.maximum(best * (1.0 + 8.0 * _REL), _FLOOR2)) | ~(best <= _CEIL2)
        unsure = near & valid.any(axis=0)  # a column without a valid row has nothing to choose
    if np.any(unsure):
        cols = np.nonzero(unsure)[0]
        h = math_hypot(ex[:, cols], ey[:, cols])
        h = np.where(valid[:, cols] & ~np.isnan(h), h, np.inf)
        idx[cols] = np.argmin(h, axis=0)
    return idx


def _py_max0(x: FloatArray) -> FloatArray:
    """Python's ``max(0.0, x)`` elementwise (``x`` unless ``x > 0.0`` fails)."""
    out: FloatArray = np.where(x > 0.0, x, 0.0)
    return out


def _py_min(a: FloatArray | float, b: FloatArray | float) -> FloatArray:
    """Python's ``min(a, b)`` elementwise: ``a`` unless ``b < a``."""
    out: FloatArray = np.where(np.less(b, a), b, a)
    return out


# ----------------------------------------------------------------------------- the batch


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
        for name, key, mask, nan_ok in (
            ("ego_speed_mps", "ego.speed_mps", lanes, False),
            ("wheelbase_m", "ego.wheelbase_m", lanes, True),
            ("speed_limit_mps", "scene.speed_limit_mps", lanes, True),
            ("waypoints_x_m", "point.x_m", m, False),
            ("waypoints_y_m", "point.y_m", m, False),
            ("det_x_m", "detection.x_m", dm, False),
            ("det_y_m", "detection.y_m", dm, False),
            ("det_length_m", "detection.length_m", dm, False),
            ("det_width_m", "detection.width_m", dm, False),
            ("det_vx_mps", "detection.vx_mps", dm, True),
            ("det_vy_mps", "detection.vy_mps", dm, True),
            ("radar_x_m", "radar_return.x_m", rm, False),
            ("radar_y_m", "radar_return.y_m", rm, False),
            ("radar_radial_mps", "radar_return.radial_velocity_mps", rm, False),
            ("light_stop_line_m", "traffic_light.stop_line_m", present, False),
        ):
            v = getattr(self, name)
            r = RANGES[key]
            lo_ok = (v > r.lo) if r.lo_open else (v >= r.lo)
            hi_ok = (v < r.hi) if r.hi_open else (v <= r.hi)
            inside = lo_ok & hi_ok
            if nan_ok:
                inside |= np.isnan(v)
            _where(name, mask & ~inside, v, f"outside the physical domain {r.text} (spec/scene.schema.json)")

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


# ----------------------------------------------------------------------------- state and decision


@dataclass(frozen=True, eq=False)
class FastState:
    """R1's coast/recovery memory for every lane (the batched :class:`~nsguard_ref.guard.GuardState`).

    Attributes
    ----------
    has_track : (B,) bool
        Whether the lane remembers an obstacle (the reference's ``Track`` is not ``None``).
    gap_m, v_obs_mps : (B,) float64
        The remembered obstacle's gap along the path (already shrunk while coasting), metres, and
        its speed along the path, m/s.
    seen_steps, missing_steps : (B,) int64
        Consecutive steps with an on-path obstacle (confirmed at ``n_confirm``), and steps it has
        been coasted since it vanished.
    steps : (B,) int64
        Steps taken in the lane's current episode history (``GuardState.steps``).
    episode : (B,) object
        The lane's last episode id (str or None); a different id starts the lane afresh.
    """

    has_track: BoolArray
    gap_m: FloatArray
    v_obs_mps: FloatArray
    seen_steps: IntArray
    missing_steps: IntArray
    steps: IntArray
    episode: ObjArray

    @classmethod
    def initial(cls, lanes: int) -> FastState:
        """No memory in any of ``lanes`` lanes (the reference's ``GuardState()``)."""
        ep = np.empty(lanes, dtype=object)
        return cls(
            np.zeros(lanes, dtype=bool),
            np.zeros(lanes, dtype=np.float64),
            np.zeros(lanes, dtype=np.float64),
            np.zeros(lanes, dtype=np.int64),
            np.zeros(lanes, dtype=np.int64),
            np.zeros(lanes, dtype=np.int64),
            ep,
        )

    @classmethod
    def from_guard_states(cls, states: Sequence[GuardState]) -> FastState:
        """Lanes from reference states (R1's ``Track`` is read from ``state.rules["R1"]``)."""
        out = cls.initial(len(states))
        for i, st in enumerate(states):
            tr = st.rules.get("R1")
            out.steps[i] = st.steps
            out.episode[i] = st.episode
            if isinstance(tr, Track):
                out.has_track[i] = True
                out.gap_m[i] = tr.gap_m
                out.v_obs_mps[i] = tr.v_obs_mps
                out.seen_steps[i] = tr.seen_steps
                out.missing_steps[i] = tr.missing_steps
        return out

    @property
    def size(self) -> int:
        return int(self.has_track.shape[0])

    def track(self, i: int) -> tuple[float, float, int, int] | None:
        """Lane ``i``'s track as ``(gap_m, v_obs_mps, seen_steps, missing_steps)``, or ``None``."""
        if not self.has_track[i]:
            return None
        return (
            float(self.gap_m[i]),
            float(self.v_obs_mps[i]),
            int(self.seen_steps[i]),
            int(self.missing_steps[i]),
        )

    def take(self, index: Any) -> FastState:
        """The lanes ``index`` as a new state."""
        return FastState(
            self.has_track[index],
            self.gap_m[index],
            self.v_obs_mps[index],
            self.seen_steps[index],
            self.missing_steps[index],
            self.steps[index],
            self.episode[index],
        )


@dataclass(frozen=True, eq=False)
class BatchDecision:
    """The fast guard's output for every lane (the batched :class:`~nsguard_ref.guard.Decision`).

    Attributes
    ----------
    u, s : (B,) float64
        The executed command x* = [u*, s*] (full brake [−1, 0] where the projection failed).
    coll, speed, red, ped, lat : (B,) float64
        The entries of g (paper Eq. 4), 1.0 where a rule is inactive; ``lat`` is s_max in (0, 1].
    binding : (B, 5) bool
        Column j: rule :data:`RULE_NAMES` [j] has a row tight at x* that x0 violated, i.e. the
        rule moved the command. A row that is merely tight (x0 already on its boundary) does not
        make its rule binding.
    intervened : (B,) bool
        x* differs from x0.
    coasting : (B,) bool
        R1's bound came from a coasted (vanished, confirmed) obstacle.
    projection_failed : (B,) bool
        C was empty (possible only with a custom table with lower bounds); fail-safe full brake.
    """

    u: FloatArray
    s: FloatArray
    coll: FloatArray
    speed: FloatArray
    red: FloatArray
    ped: FloatArray
    lat: FloatArray
    binding: BoolArray
    intervened: BoolArray
    coasting: BoolArray
    projection_failed: BoolArray

    @property
    def size(self) -> int:
        return int(self.u.shape[0])

    @property
    def bounds(self) -> dict[str, FloatArray]:
        """The bound arrays by name (``coll``, ``speed``, ``red``, ``ped``, ``lat``)."""
        return {b: getattr(self, b) for b in BOUND_NAMES}

    def binding_names(self, i: int) -> tuple[str, ...]:
        """Lane ``i``'s binding rules, in rule order (the reference's ``Decision.binding``)."""
        return tuple(name for name, on in zip(RULE_NAMES, self.binding[i].tolist(), strict=True) if on)

    def lane(self, i: int) -> dict[str, Any]:
        """Lane ``i`` as plain Python values: command, bounds, binding, intervened, coasting."""
        return {
            "command": {"u": float(self.u[i]), "s": float(self.s[i])},
            "bounds": {b: float(getattr(self, b)[i]) for b in BOUND_NAMES},
            "binding": list(self.binding_names(i)),
            "intervened": bool(self.intervened[i]),
            "coasting": bool(self.coasting[i]),
            "projection_failed": bool(self.projection_failed[i]),
        }

    @staticmethod
    def concatenate(parts: Sequence[BatchDecision]) -> BatchDecision:
        """Join decisions of consecutive lane ranges."""
        if len(parts) == 1:
            return parts[0]
        return BatchDecision(*(np.concatenate([getattr(p, f) for p in parts]) for f in _DECISION_FIELDS))


_DECISION_FIELDS: Final[tuple[str, ...]] = tuple(BatchDecision.__dataclass_fields__)


def _fail_safe_decision(n: int) -> BatchDecision:
    """Full brake in every lane, flagged ``projection_failed`` (the reference re-decides them)."""
    minus, one, no = np.full(n, -1.0), np.ones(n), np.zeros(n, dtype=bool)
    return BatchDecision(
        minus.copy(),
        np.zeros(n),
        minus.copy(),
        minus.copy(),
        minus.copy(),
        minus.copy(),
        one,
        np.zeros((n, len(RULE_NAMES)), dtype=bool),
        np.ones(n, dtype=bool),
        no.copy(),
        np.ones(n, dtype=bool),
    )


def _empty_decision() -> BatchDecision:
    f, bools = np.zeros(0), np.zeros(0, dtype=bool)
    return BatchDecision(f, f, f, f, f, f, f, np.zeros((0, len(RULE_NAMES)), dtype=bool), bools, bools, bools)


# ----------------------------------------------------------------------------- the guard


@dataclass(frozen=True)
class _RowPlan:
    """One axis-aligned row ``sign * x[axis] <= rhs`` of the rules table."""

    rule: int
    axis: int
    sign: float
    terms: tuple[tuple[str, float], ...]
    const: float


@dataclass
class _R1Obstacles:
    """R1's worst gated obstacle per lane (before the coast/recovery state is applied)."""

    found: BoolArray
    bound: FloatArray
    gap_m: FloatArray
    v_obs_mps: FloatArray


@dataclass
class _LaneRules:
    """Every stateless part of the rules for a range of lanes."""

    r1: _R1Obstacles
    speed: FloatArray
    red: FloatArray
    ped: FloatArray
    lat: FloatArray


@dataclass
class _Chunk:
    """A lane range of a :class:`SceneBatch` with the path polyline precomputed.

    Segment arrays are (T, B): segment-major, so every operation over (segment, obstacle) pairs
    runs along long contiguous rows. Padded segments start at x = +inf, so every distance to them
    is +inf and they are never the closest.
    """

    batch: SceneBatch
    v: FloatArray
    x0: FloatArray  # (T, B) segment start points; segment 0 starts at the ego origin
    y0: FloatArray
    dx: FloatArray  # (T, B) segment extents
    dy: FloatArray
    seg2: FloatArray  # (T, B) dx² + dy²
    wx: FloatArray  # (T, B) waypoints (padding 0)
    wy: FloatArray
    wm: BoolArray  # (T, B) real waypoints
    nonzero_before: BoolArray  # (T, B): some earlier segment has non-zero length (arc > 0 there)
    bbox: tuple[FloatArray, FloatArray, FloatArray, FloatArray]  # min x, max x, min y, max y (B,)
    extent: float  # largest |coordinate| of any waypoint
    degenerate: bool  # some real segment has dx or dy != 0 but dx² + dy² == 0 (underflow)
    huge: bool  # some coordinate is so large that squares may overflow
    radar_x: FloatArray  # (R, B) radar returns, return-major
    radar_y: FloatArray
    radar_m: BoolArray


class FastGuard:
    """The vectorised guard for one parameter profile.

    Parameters
    ----------
    profile
        A profile name in ``spec/params.toml`` (``paper``, ``sampled``, ``rss``) or a resolved
        :class:`~nsguard_ref.params.Params`.
    override
        A TOML file or mapping applied on top of a named profile.
    table
        The rules table; it must be axis-aligned with unit coefficients (else
        :class:`FastGuardError`).
    chunk_lanes
        Lanes evaluated together; chunks keep the temporaries cache-sized.
    """

    def __init__(
        self,
        profile: str | Params = "paper",
        *,
        override: str | Path | Mapping[str, Any] | None = None,
        table: RulesTable = TABLE,
        chunk_lanes: int = 16384,
    ) -> None:
        if isinstance(profile, Params):
            if override is not None:
                raise FastGuardError("override: give either a Params or a profile name with an override")
            self.params = profile
        else:
            self.params = load_params(profile, override)
        if not (isinstance(chunk_lanes, int) and chunk_lanes > 0):
            raise FastGuardError(f"chunk_lanes: expected a positive int, got {chunk_lanes!r}")
        if self.params.r1_velocity_hold:
            raise FastGuardError(
                "r1_velocity_hold = true: the fast guard does not hold radar speeds through missed "
                "returns (it threads only the coast track); use nsguard_ref.guard.Guard"
            )
        self.formulas = Formulas(self.params)
        self.table = table
        self.chunk_lanes = chunk_lanes
        self._rows = self._plan(table)

    @staticmethod
    def _plan(table: RulesTable) -> tuple[_RowPlan, ...]:
        D = np.asarray(table.D, dtype=np.float64)
        if not is_axis_aligned(D):
            raise FastGuardError(
                "the rules table is not axis-aligned (a row of D constrains both u and s); the fast guard "
                "projects by clamping, which is the exact projection only for axis-aligned rows: use "
                "nsguard_ref.guard.Guard for this table"
            )
        names = list(RULE_NAMES)
        plans: list[_RowPlan] = []
        for i, row in enumerate(table.rows):
            nz = np.nonzero(D[i])[0]
            if len(nz) != 1 or abs(float(D[i, nz[0]])) != 1.0:
                raise FastGuardError(
                    f"rules table row {i} ({row.rule}: {row.relation}): the fast guard needs exactly one "
                    f"coefficient of +1 or -1 per row, got D[{i}] = {D[i].tolist()}"
                )
            if row.rule not in names:
                raise FastGuardError(
                    f"rules table row {i}: unknown rule {row.rule!r} (expected one of {names})"
                )
            terms, const = table.rhs[i]
            plans.append(_RowPlan(names.index(row.rule), int(nz[0]), float(D[i, nz[0]]), terms, const))
        return tuple(plans)

    # -- public API -------------------------------------------------------------------------------
    def step_batch(
        self, batch: SceneBatch, state: FastState | None = None
    ) -> tuple[BatchDecision, FastState]:
        """One guard step for every lane (Algorithm 1, vectorised).

        Parameters
        ----------
        batch
            B scenes (:func:`pack`).
        state
            The lanes' R1 memory from the previous step (:meth:`FastState.initial` when ``None``).

        Returns
        -------
        (BatchDecision, FastState)
            The decisions and the next state; the same batches in the same order from the same
            state give the same results.
        """
        n = batch.size
        if state is None:
            state = FastState.initial(n)
        elif state.size != n:
            raise FastGuardError(f"state: has {state.size} lanes, the batch has {n}")
        if n == 0:
            return _empty_decision(), state
        if n <= self.chunk_lanes:
            return self._step_chunk(batch, state)
        parts: list[BatchDecision] = []
        states: list[FastState] = []
        for lo in range(0, n, self.chunk_lanes):
            sl = slice(lo, min(n, lo + self.chunk_lanes))
            d, s = self._step_chunk(batch.take(sl), state.take(sl))
            parts.append(d)
            states.append(s)
        merged = FastState(*(np.concatenate([getattr(s, f) for s in states]) for f in _STATE_FIELDS))
        return BatchDecision.concatenate(parts), merged

    def run_episode(
        self, scenes: Sequence[Scene] | SceneBatch, state: GuardState | FastState | None = None
    ) -> tuple[BatchDecision, FastState]:
        """Step through one sequence of scenes in order, threading R1's state.

        Every stateless part of the rules is evaluated for all steps at once; only the coast/
        recovery recursion runs step by step (it is a scalar scan), then the coasted bounds and
        the projection are vectorised again.

        Parameters
        ----------
        scenes
            The steps, in order (a sequence of scenes or a packed batch, one step per lane).
        state
            The state before the first step (a reference ``GuardState`` or a one-lane
            :class:`FastState`); none by default.

        Returns
        -------
        (BatchDecision, FastState)
            One decision per step, and the one-lane state after the last step.
        """
        batch = scenes if isinstance(scenes, SceneBatch) else pack(scenes)
        if isinstance(state, GuardState):
            state = FastState.from_guard_states([state])
        st = state if state is not None else FastState.initial(1)
        if st.size != 1:
            raise FastGuardError(f"state: run_episode threads one lane, got {st.size}")
        parts: list[BatchDecision] = []
        for lo in range(0, batch.size, self.chunk_lanes):
            with np.errstate(all="ignore"):
                d, st = self._episode_chunk(batch.take(slice(lo, min(batch.size, lo + self.chunk_lanes))), st)
            parts.append(d)
        if not parts:
            return _empty_decision(), st
        return BatchDecision.concatenate(parts), st

    def _episode_chunk(self, batch: SceneBatch, st: FastState) -> tuple[BatchDecision, FastState]:
        """Consecutive steps of one episode: stateless rules at once, then the track scan."""
        p = self.params
        chunk = self._prepare(batch)
        rules = self._stateless(chunk)
        r1 = rules.r1
        n = batch.size
        found, gaps, vobs = r1.found.tolist(), r1.gap_m.tolist(), r1.v_obs_mps.tolist()
        v_ego = chunk.v.tolist()
        eps: list[Any] = [None] * n if batch.episode is None else batch.episode.tolist()
        has, gap, vo = bool(st.has_track[0]), float(st.gap_m[0]), float(st.v_obs_mps[0])
        seen, missing = int(st.seen_steps[0]), int(st.missing_steps[0])
        steps, episode = int(st.steps[0]), st.episode[0]
        coast: list[tuple[int, float, float]] = []
        for j in range(n):  # the reference's GuardState threading and R1 Track update, step by step
            if eps[j] != episode and steps:
                has, steps = False, 0
            if found[j]:
                seen = seen + 1 if has and missing == 0 else 1
                has, gap, vo, missing = True, gaps[j], vobs[j], 0
            elif has and seen >= p.n_confirm and missing < p.n_hold:
                gap = gap - v_ego[j] * p.dt_s
                missing += 1
                coast.append((j, gap, vo))
            else:
                has = False
            steps += 1
            episode = eps[j]
        coll = np.where(r1.found, r1.bound, 1.0)
        coasting = np.zeros(n, dtype=bool)
        if coast:
            ci = np.array([c[0] for c in coast], dtype=np.int64)
            v = chunk.v[ci]
            coll[ci] = self._obstacle_bound(
                np.array([c[1] for c in coast]), np.array([c[2] for c in coast]), v
            )
            coasting[ci] = True
        nxt = FastState(
            np.array([has]),
            np.array([gap if has else 0.0]),
            np.array([vo if has else 0.0]),
            np.array([seen if has else 0], dtype=np.int64),
            np.array([missing if has else 0], dtype=np.int64),
            np.array([steps], dtype=np.int64),
            np.array([episode], dtype=object),
        )
        return self._restrict(batch, rules, coll, coasting), nxt

    # -- one chunk ----------------------------------------------------------------------------------
    def _step_chunk(self, batch: SceneBatch, state: FastState) -> tuple[BatchDecision, FastState]:
        try:
            with np.errstate(all="ignore"):  # inf/NaN arise only in masked-out or unselected entries
                chunk = self._prepare(batch)
                rules = self._stateless(chunk)
                coll, coasting, nxt = self._track(chunk, rules.r1, state)
                return self._restrict(batch, rules, coll, coasting), nxt
        except Exception:  # never an unchecked command: every lane fails safe, flagged
            return _fail_safe_decision(batch.size), state

    def _prepare(self, batch: SceneBatch) -> _Chunk:
        """R1's path polyline as segment arrays: P = [(0,0), w1..wT] (paper Eq. 5) made to reach the
        stopping distance (the reference's ``R1Collision.path_for``, see :meth:`_r1_path`)."""
        bx = np.ascontiguousarray(batch.waypoints_x_m.T)
        by = np.ascontiguousarray(batch.waypoints_y_m.T)
        bm = np.ascontiguousarray(batch.waypoints_mask.T)
        wx, wy, wm = self._r1_path(batch.ego_speed_mps, bx, by, bm)
        t, b = wx.shape
        x0 = np.empty((t, b))
        y0 = np.empty((t, b))
        x0[0] = 0.0
        y0[0] = 0.0
        x0[1:] = wx[:-1]
        y0[1:] = wy[:-1]
        dx = wx - x0
        dy = wy - y0
        seg2 = dx * dx
        seg2 += dy * dy
        moves = (dx != 0.0) | (dy != 0.0)
        degenerate = bool(np.any(moves & (seg2 == 0.0) & wm))
        nonzero_before = np.zeros((t, b), dtype=bool)
        if t > 1:
            np.logical_or.accumulate(moves[:-1] & wm[:-1], axis=0, out=nonzero_before[1:])
        if not wm.all():
            # An infinite start puts every point at distance +inf from a padded segment (its t is
            # clipped to [0, 1] and its extent is finite), so it is never the closest.
            x0 = np.where(wm, x0, np.inf)
        # Padding holds 0 (see SceneBatch): the origin, already a vertex of the path.
        bbox = (
            np.minimum(wx.min(axis=0), 0.0),
            np.maximum(wx.max(axis=0), 0.0),
            np.minimum(wy.min(axis=0), 0.0),
            np.maximum(wy.max(axis=0), 0.0),
        )
        extent = float(max(-bbox[0].min(), bbox[1].max(), -bbox[2].min(), bbox[3].max())) if b else 0.0
        huge = extent > 1e150
        return _Chunk(
            batch,
            batch.ego_speed_mps,
            x0,
            y0,
            dx,
            dy,
            seg2,
            bx,
            by,
            bm,
            nonzero_before,
            bbox,
            extent,
            degenerate,
            huge,
            np.ascontiguousarray(batch.radar_x_m.T),
            np.ascontiguousarray(batch.radar_y_m.T),
            np.ascontiguousarray(batch.radar_mask.T),
        )

    def _r1_path(
        self, v_ego: FloatArray, wx: FloatArray, wy: FloatArray, wm: BoolArray
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """The vertices after the origin of R1's path, (T + 1, B): the reference's ``Path.reaching``.

        Per lane, the planned waypoints; one more vertex ``reach − length`` beyond the end along
        the last non-zero segment (or the heading if that does not point ahead) when the path is
        shorter than reach = ℓ_front + margin + d_safe(v_ego, 0); only ``(reach, 0)`` when the path
        never moves or goes backwards (no waypoint with x > 0, some with x < 0). The reach is the
        scalar (``math``) twin of the formula wherever it is used, so the vertices are bit-identical
        to the reference's.
        """
        p = self.params
        t, b = wx.shape
        x0 = np.zeros((t, b))
        y0 = np.zeros((t, b))
        x0[1:] = wx[:-1]
        y0[1:] = wy[:-1]
        dx = wx - x0
        dy = wy - y0
        length = np.zeros((t, b))
        length[wm] = math_hypot(dx[wm], dy[wm])
        total = np.zeros(b)  # the reference's cumulative sum, in path order (padding adds 0.0)
        tx = np.zeros(b)
        ty = np.zeros(b)
        has = np.zeros(b, dtype=bool)
        for i in range(t):
            total = total + length[i]
            nz = wm[i] & (length[i] > 0.0)  # the last such segment wins, as in reversed order
            tx = np.where(nz, dx[i] / np.where(nz, length[i], 1.0), tx)
            ty = np.where(nz, dy[i] / np.where(nz, length[i], 1.0), ty)
            has |= nz
        heading = ~has | (~(wm & (wx > 0.0)).any(axis=0) & (wm & (wx < 0.0)).any(axis=0))
        base = p.front_overhang_m + p.margin_m
        screen = base + self.formulas.stopping_distance_vec(v_ego)
        # Lanes whose reach is needed exactly: the heading lanes and those that may be short.
        need = heading | (total <= screen * (1.0 + 1e-9) + 1e-9)
        reach = np.zeros(b)
        if np.any(need):
            idx = np.nonzero(need)[0]
            speeds, inverse = np.unique(v_ego[idx], return_inverse=True)
            exact = base + np.array(self.formulas.stopping_distances_m(speeds.tolist()))
            reach[idx] = exact[inverse]
        extend = need & ~heading & (total < reach)
        out_x = np.zeros((t + 1, b))
        out_y = np.zeros((t + 1, b))
        out_m = np.zeros((t + 1, b), dtype=bool)
        out_x[:t], out_y[:t], out_m[:t] = wx, wy, wm
        if np.any(extend):
            ei = np.nonzero(extend)[0]
            last = wm[:, ei].sum(axis=0) - 1  # index of each lane's last real waypoint
            ex, ey = wx[last, ei], wy[last, ei]
            ahead = tx[ei] > 0.0
            ux = np.where(ahead, tx[ei], 1.0)
            uy = np.where(ahead, ty[ei], 0.0)
            extra = reach[ei] - total[ei]
            out_x[last + 1, ei] = ex + extra * ux
            out_y[last + 1, ei] = ey + extra * uy
            out_m[last + 1, ei] = True
        if np.any(heading):
            hi = np.nonzero(heading)[0]
            out_x[:, hi] = 0.0
            out_y[:, hi] = 0.0
            out_m[:, hi] = False
            out_x[0, hi] = reach[hi]
            out_m[0, hi] = True
        return out_x, out_y, out_m

    def _obstacle_bound(self, gap: FloatArray, v_obs: FloatArray, v_ego: FloatArray) -> FloatArray:
        """R1's bound for obstacles at ``gap`` moving at ``v_obs``: R1's composition, vector twin.

        The same :func:`nsguard_ref.derivations.compositions.r1` the reference rule evaluates
        (v_allow, the template, the sampled cap, the throttle block, the emergency cap).
        """
        out: FloatArray = self.formulas.evaluate_vec("R1", gap, v_obs, v_ego)["g_coll"]
        return out

    def _stateless(self, chunk: _Chunk) -> _LaneRules:
        return _LaneRules(
            self._r1_obstacles(chunk),
            self._r2(chunk.batch),
            self._r3(chunk.batch),
            self._r4(chunk.batch),
            self._r5(chunk.batch),
        )

    # -- R1 -----------------------------------------------------------------------------------------
    def _r1_obstacles(self, c: _Chunk) -> _R1Obstacles:
        """Channels A and B through the path gate; the worst obstacle per lane (min (bound, gap))."""
        p, bt = self.params, c.batch
        b = bt.size
        k = bt.det_mask.shape[1]
        none = _R1Obstacles(np.zeros(b, dtype=bool), np.ones(b), np.full(b, np.nan), np.full(b, np.nan))
        # Candidates in the reference's order: per lane, detections (channel A) then radar (B).
        elig_a = bt.det_mask & _SOLID_LUT[bt.det_class] & (bt.det_confidence >= p.c_min)
        cand = np.concatenate([elig_a, bt.radar_mask], axis=1)
        all_x = np.concatenate([bt.det_x_m, bt.radar_x_m], axis=1)
        all_y = np.concatenate([bt.det_y_m, bt.radar_y_m], axis=1)
        # Near the ego (the reference's near_ego_gap_m): the gap straight along the heading at
        # most d_emergency, the far end not behind the rear bumper, the near side within the
        # ego's half width — bounded whatever the path says.
        zeros_r = np.zeros(bt.radar_mask.shape)
        half_all = np.concatenate([bt.det_length_m / 2.0, zeros_r], axis=1)
        half_w_all = np.concatenate([bt.det_width_m / 2.0, zeros_r], axis=1)
        gap_x = all_x - p.front_overhang_m - half_all - p.margin_m
        near = (
            cand
            & (gap_x <= p.d_emergency_m)
            & (all_x + half_all >= -p.rear_overhang_m)
            & (np.abs(all_y) - half_w_all <= p.half_width_m)
        )
        # A point farther than the widest corridor from the path's bounding box is farther than
        # that from the path; the margin covers the rounding of the reference's distance.
        w = max(p.omega_nominal_m, p.omega_tight_m)
        # The gate measures to the obstacle's near side, so the widest half width widens the box.
        half_w_max = float(bt.det_width_m.max(initial=0.0)) / 2.0
        xmin, xmax, ymin, ymax = (v[:, None] for v in c.bbox)
        size = max(c.extent, float(np.abs(all_x).max(initial=0.0)), float(np.abs(all_y).max(initial=0.0)))
        slack = w + half_w_max + 1e-9 * (1.0 + 2.0 * size + half_w_max)
        cand &= (all_x >= xmin - slack) & (all_x <= xmax + slack)
        cand &= (all_y >= ymin - slack) & (all_y <= ymax + slack)
        cand |= near
        flat = np.flatnonzero(cand)
        if len(flat) == 0:
            return none
        n_slots = cand.shape[1]
        lane, slot = flat // n_slots, flat % n_slots
        ox, oy = all_x.ravel()[flat], all_y.ravel()[flat]
        is_det = slot < k
        det_i = np.nonzero(is_det)[0]
        half = np.zeros(len(flat))  # half length (radar returns: 0)
        half_w = np.zeros(len(flat))  # half width
        if len(det_i):
            half[det_i] = bt.det_length_m[lane[det_i], slot[det_i]] / 2.0
            half_w[det_i] = bt.det_width_m[lane[det_i], slot[det_i]] / 2.0
        # Path projection (Eq. 6): the closest segment, ties to the earlier one. Arrays are (T, M).
        x0, y0, dx, dy, seg2 = c.x0[:, lane], c.y0[:, lane], c.dx[:, lane], c.dy[:, lane], c.seg2[:, lane]
        t = ox - x0
        t *= dx
        tmp = oy - y0
        tmp *= dy
        t += tmp
        t /= seg2
        np.fmax(t, 0.0, out=t)  # max(0, q), and NaN (padding, zero-length segments) -> 0
        np.fmin(t, 1.0, out=t)
        if c.degenerate:
            t[seg2 == 0.0] = 0.0
        ex = dx * t
        ex += x0
        np.subtract(ox, ex, out=ex)
        ey = dy * t
        ey += y0
        np.subtract(oy, ey, out=ey)
        d2 = ex * ex
        np.multiply(ey, ey, out=tmp)
        d2 += tmp
        if c.huge:
            d2[np.isnan(d2)] = np.inf
        n_seg, n_obs = d2.shape
        rows = np.arange(n_obs)
        best = d2[0].copy()
        seg = np.zeros(n_obs, dtype=np.int64)
        for i in range(1, n_seg):
            nearer = d2[i] < best  # strict: ties stay with the earlier segment
            np.copyto(seg, i, where=nearer)
            np.minimum(best, d2[i], out=best)
        d2[seg, rows] = np.inf
        second = d2.min(axis=0)
        unsure = (second <= np.maximum(best * (1.0 + 8.0 * _REL), _FLOOR2)) | ~(best <= _CEIL2)
        if np.any(unsure):
            ui = np.nonzero(unsure)[0]
            h = math_hypot(ex[:, ui], ey[:, ui])
            h[np.isnan(h)] = np.inf
            seg[ui] = np.argmin(h, axis=0)
        ex_c, ey_c, t_c = ex[seg, rows], ey[seg, rows], t[seg, rows]
        along = t_c * np.sqrt(seg2[seg, rows])
        ahead = c.nonzero_before[seg, lane] | (along > 0.0)  # arc > 0: not behind the ego
        d2c = ex_c * ex_c + ey_c * ey_c
        in_nom = _within_corridor(ex_c, ey_c, d2c, half_w, p.omega_nominal_m)
        in_tight = _within_corridor(ex_c, ey_c, d2c, half_w, p.omega_tight_m)
        gated = in_nom & in_tight & ahead
        differ = (in_nom != in_tight) & ahead
        if np.any(differ):
            di = np.nonzero(differ)[0]
            bypass = self._bypass(c, lane[di], ox[di], half[di])
            gated[di] = np.where(bypass, in_tight[di], in_nom[di])
        near_f = near.ravel()[flat]
        gated |= near_f
        if not np.any(gated):
            return none
        gi = np.nonzero(gated)[0]
        near_f, gap_near = near_f[gi], gap_x.ravel()[flat[gi]]
        lane, slot, ox, oy, seg, along = lane[gi], slot[gi], ox[gi], oy[gi], seg[gi], along[gi]
        is_det, half, half_w = is_det[gi], half[gi], half_w[gi]
        first = np.empty(len(lane), dtype=bool)  # gated obstacles stay sorted by lane
        first[0] = True
        np.not_equal(lane[1:], lane[:-1], out=first[1:])
        starts = np.flatnonzero(first)
        group = np.cumsum(first) - 1
        lanes_u = lane[starts]
        # Arc length at the closest point: the exact lengths of the segments before it.
        arc = self._arc(c, lanes_u, np.maximum.reduceat(seg, starts), lane, seg) + along
        det_i = np.nonzero(is_det)[0]
        # Obstacle speed along the path (the reference's _detection_speed for channel A): the
        # nearest radar return within r_assoc of the detection's box, else its reported velocity
        # along the path tangent, else 0 (static).
        v_obs = np.zeros(len(gi))
        radar_idx = np.where(is_det, -1, slot - k)
        if len(det_i):
            la, sa = lane[det_i], slot[det_i]
            tx, ty = self._tangent(c, la, seg[det_i])
            if bt.radar_mask.shape[1]:
                ex_r, ey_r = c.radar_x[:, la] - ox[det_i], c.radar_y[:, la] - oy[det_i]
                along_r, across_r = self._box_offsets(ex_r, ey_r, tx, ty, half[det_i], half_w[det_i])
                d2r = along_r * along_r + across_r * across_r
                within = c.radar_m[:, la] & _hypot_le(along_r, across_r, d2r, p.r_assoc_m)
                best = _first_min_hypot(along_r, across_r, within)
                radar_idx[det_i] = np.where(within.any(axis=0), best, -1)
            vx, vy = bt.det_vx_mps[la, sa], bt.det_vy_mps[la, sa]
            v_obs[det_i] = np.where(np.isnan(vx), 0.0, vx * tx + vy * ty)
        fi = np.nonzero(radar_idx >= 0)[0]
        if len(fi):
            v_obs[fi] = self._radar_speed(bt, lane[fi], radar_idx[fi])
        gap = np.where(near_f, gap_near, arc - p.front_overhang_m - half - p.margin_m)
        v = c.v[lane]
        bound = self._obstacle_bound(gap, v_obs, v)
        # Per lane, the first obstacle minimising (bound, gap): the reference's min(key=...).
        min_b = np.minimum.reduceat(bound, starts)
        on_b = bound == min_b[group]
        gap_on = np.where(on_b, gap, np.inf)
        min_g = np.minimum.reduceat(gap_on, starts)
        key = np.where(on_b & (gap_on == min_g[group]), np.arange(len(lane)), len(lane))
        pick = np.minimum.reduceat(key, starts)
        found = np.zeros(b, dtype=bool)
        found[lanes_u] = True
        out_b = np.ones(b)
        out_b[lanes_u] = min_b
        out_g = np.full(b, np.nan)
        out_g[lanes_u] = gap[pick]
        out_v = np.full(b, np.nan)
        out_v[lanes_u] = v_obs[pick]
        return _R1Obstacles(found, out_b, out_g, out_v)

    @staticmethod
    def _arc(c: _Chunk, lanes_u: IntArray, reach_u: IntArray, lane: IntArray, seg: IntArray) -> FloatArray:
        """Arc length at the start of segment ``seg`` of ``lane``: the sum of the earlier lengths.

        Lengths are :func:`math_hypot` of the segment extents, summed in path order as the
        reference's ``Path.cumulative_m`` does; only the segments before ``reach_u`` (the
        farthest segment needed in each lane ``lanes_u``) are evaluated.
        """
        t, b = c.dx.shape
        reach = np.zeros(b, dtype=np.int64)
        reach[lanes_u] = reach_u
        need = np.arange(t)[:, None] < reach[None, :]
        lengths = np.zeros((t, b))
        if np.any(need):
            lengths[need] = math_hypot(c.dx[need], c.dy[need])
        cum = np.zeros((t, b))  # cum[i] = cum[i-1] + length[i-1], in path order
        for i in range(1, int(reach_u.max(initial=0)) + 1):
            np.add(cum[i - 1], lengths[i - 1], out=cum[i])
        out: FloatArray = cum[seg, lane]
        return out

    @staticmethod
    def _tangent(c: _Chunk, lane: IntArray, seg: IntArray) -> tuple[FloatArray, FloatArray]:
        """Unit direction of segment ``seg`` of ``lane`` (the reference's ``_path_tangent``).

        The length is :func:`math_hypot` of the segment's extent, as the reference computes it; a
        zero-length segment takes the ego's heading (1, 0).
        """
        dx, dy = c.dx[seg, lane], c.dy[seg, lane]
        length = math_hypot(dx, dy)
        zero = length == 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            tx: FloatArray = np.where(zero, 1.0, dx / length)
            ty: FloatArray = np.where(zero, 0.0, dy / length)
        return tx, ty

    @staticmethod
    def _box_offsets(
        ex: FloatArray, ey: FloatArray, tx: FloatArray, ty: FloatArray, half_l: FloatArray, half_w: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Per axis, how far points lie outside a box (the reference's ``_box_distance_m`` before hypot).

        ``ex, ey`` (R, M) are the points' offsets from the box centres; the box of column m has its
        half length ``half_l[m]`` along ``(tx[m], ty[m])`` and half width ``half_w[m]`` across.
        Returns ``max(0, |e·t| − l/2)`` and ``max(0, |e×t| − w/2)``, with Python's ``max`` semantics.
        """
        along = _py_max0(np.abs(ex * tx + ey * ty) - half_l)
        across = _py_max0(np.abs(ey * tx - ex * ty) - half_w)
        return along, across

    def _radar_speed(self, bt: SceneBatch, lane: IntArray, idx: IntArray) -> FloatArray:
        """Speed along the path from a radar return's radial velocity (the reference's ``_obstacle_speed``).

        :math:`v_\\text{obs} = v_\\text{ego} + v_r / \\cos\\theta`, :math:`\\cos\\theta = x/|p|`;
        taken as 0 (static) when :math:`\\cos\\theta <` ``MIN_COS_FOR_RADIAL``.
        """
        x, y = bt.radar_x_m[lane, idx], bt.radar_y_m[lane, idx]
        rng = math_hypot(x, y)
        with np.errstate(divide="ignore", invalid="ignore"):
            cos = np.where(rng > 0.0, x / rng, 0.0)
            out: FloatArray = np.where(
                cos < MIN_COS_FOR_RADIAL, 0.0, bt.ego_speed_mps[lane] + bt.radar_radial_mps[lane, idx] / cos
            )
        return out

    def _bypass(self, c: _Chunk, lane: IntArray, x_m: FloatArray, half_m: FloatArray) -> BoolArray:
        """Bypass intent: n_bypass consecutive waypoints (0 < x <= obstacle's far end) on one side.

        Waypoints outside that range are skipped (they neither extend nor break a run), as in the
        reference's ``_bypass``.
        """
        p = self.params
        wx, wy, wm = c.wx[:, lane], c.wy[:, lane], c.wm[:, lane]
        limit = x_m + half_m
        inc = wm & (wx > 0.0) & ~(wx > limit)
        side_t = np.where(wy >= p.y_bypass_m, 1, np.where(wy <= -p.y_bypass_m, -1, 0))
        run = np.zeros(len(lane), dtype=np.int64)
        side = np.zeros(len(lane), dtype=np.int64)
        hit = np.zeros(len(lane), dtype=bool)
        for j in range(wx.shape[0]):
            s, on = side_t[j], inc[j]
            new_run = np.where(s == 0, 0, np.where(s == side, run + 1, 1))
            run = np.where(on, new_run, run)
            side = np.where(on, s, side)
            hit |= on & (run >= p.n_bypass)
        return hit

    def _track(
        self, c: _Chunk, r1: _R1Obstacles, state: FastState
    ) -> tuple[FloatArray, BoolArray, FastState]:
        """Coast/recovery (Algorithm 1 line 3): R1's bound per lane and the next state."""
        p = self.params
        ep_next = c.batch.episode if c.batch.episode is not None else np.empty(c.batch.size, dtype=object)
        has = state.has_track
        if np.any(state.steps > 0):
            changed = np.asarray(ep_next != state.episode, dtype=bool) & (state.steps > 0)
            if np.any(changed):
                has = has & ~changed
        found = r1.found
        can_coast = ~found & has & (state.seen_steps >= p.n_confirm) & (state.missing_steps < p.n_hold)
        coll = np.where(found, r1.bound, 1.0)
        gap = state.gap_m
        if np.any(can_coast):
            ci = np.nonzero(can_coast)[0]
            gap = gap.copy()
            gap[ci] = state.gap_m[ci] - c.v[ci] * p.dt_s
            coll[ci] = self._obstacle_bound(gap[ci], state.v_obs_mps[ci], c.v[ci])
        seen = np.where(
            found, np.where(has & (state.missing_steps == 0), state.seen_steps + 1, 1), state.seen_steps
        )
        keep = found | can_coast
        nxt = FastState(
            keep,
            np.where(found, r1.gap_m, np.where(can_coast, gap, 0.0)),
            np.where(found, r1.v_obs_mps, np.where(can_coast, state.v_obs_mps, 0.0)),
            np.where(keep, seen, 0),
            np.where(found, 0, np.where(can_coast, state.missing_steps + 1, 0)),
            self._next_steps(state, ep_next),
            ep_next,
        )
        return coll, can_coast, nxt

    @staticmethod
    def _next_steps(state: FastState, ep_next: ObjArray) -> IntArray:
        """``GuardState.steps`` after this step: reset on a new episode, then + 1."""
        steps = state.steps
        if np.any(steps > 0):
            changed = np.asarray(ep_next != state.episode, dtype=bool) & (steps > 0)
            steps = np.where(changed, 0, steps)
        out: IntArray = steps + 1
        return out

    # -- R2 .. R5 -----------------------------------------------------------------------------------
    def _r2(self, bt: SceneBatch) -> FloatArray:
        """R2's composition with v_limit := the scene's limit (or the urban ceiling)."""
        p = self.params
        lim = bt.speed_limit_mps
        v_limit = np.where(np.isnan(lim), p.urban_ceiling_mps, lim)
        out: FloatArray = self.formulas.evaluate_vec("R2", bt.ego_speed_mps, v_limit)["g_speed"]
        return out

    def _r3(self, bt: SceneBatch) -> FloatArray:
        """R3's composition on the lanes whose light counts (red, or yellow with ``yellow_is_red``).

        The confidence is the BEV's, else the detector's, else 1 (the reference's procedure).
        """
        p = self.params
        st = bt.light_state
        active = st == _RED
        if p.yellow_is_red:
            active |= st == _YELLOW
        out = np.ones(bt.size)
        lanes = np.nonzero(active)[0]
        if len(lanes) == 0:
            return out
        bev, det = bt.light_confidence_bev[lanes], bt.light_confidence_detector[lanes]
        conf = np.where(~np.isnan(bev), bev, np.where(~np.isnan(det), det, 1.0))
        r3 = self.formulas.evaluate_vec("R3", bt.ego_speed_mps[lanes], bt.light_stop_line_m[lanes], conf)
        out[lanes] = r3["g_red"]
        return out

    def _r4(self, bt: SceneBatch) -> FloatArray:
        """R4's composition for every pedestrian ahead; the smallest bound inside the corridor per lane."""
        p = self.params
        m = bt.det_mask & (bt.det_class == _PEDESTRIAN) & (bt.det_confidence >= p.c_min) & (bt.det_x_m > 0.0)
        out = np.ones(bt.size)
        if not np.any(m):
            return out
        lane, k = np.nonzero(m)
        vx = bt.det_vx_mps[lane, k]
        toward = np.where(np.isnan(vx), p.v_ped_max_mps, -vx)
        r4 = self.formulas.evaluate_vec(
            "R4", bt.ego_speed_mps[lane], bt.det_x_m[lane, k], bt.det_y_m[lane, k], toward
        )
        inside = r4["inside"]
        lane, g = lane[inside], r4["g_ped"][inside]
        if len(lane) == 0:
            return out
        first = np.empty(len(lane), dtype=bool)  # candidates are sorted by lane
        first[0] = True
        np.not_equal(lane[1:], lane[:-1], out=first[1:])
        starts = np.flatnonzero(first)
        out[lane[starts]] = np.minimum.reduceat(g, starts)
        return out

    def _r5(self, bt: SceneBatch) -> FloatArray:
        """R5's composition, s_max(v_ego), with the scene's wheelbase where given."""
        wb = np.where(np.isnan(bt.wheelbase_m), self.params.wheelbase_m, bt.wheelbase_m)
        out: FloatArray = self.formulas.evaluate_vec("R5", bt.ego_speed_mps, wb)["g_lat"]
        return out

    # -- restrict -----------------------------------------------------------------------------------
    def _restrict(
        self, bt: SceneBatch, rules: _LaneRules, coll: FloatArray, coasting: BoolArray
    ) -> BatchDecision:
        """The bound vector (each entry min(1, rule value)) and the clamp projection with binding rules."""
        one = 1.0
        g = {
            "coll": _py_min(one, coll),
            "speed": _py_min(one, rules.speed),
            "red": _py_min(one, rules.red),
            "ped": _py_min(one, rules.ped),
            "lat": _py_min(one, rules.lat),
        }
        n = bt.size
        x0 = (bt.proposal_u, bt.proposal_s)
        lo = [np.full(n, -1.0), np.full(n, -1.0)]
        hi = [np.full(n, 1.0), np.full(n, 1.0)]
        rhs: list[FloatArray] = []
        for row in self._rows:
            acc: FloatArray | float = 0.0
            for name, coef in row.terms:
                acc = acc + coef * g[name]
            val = np.asarray(row.const + acc, dtype=np.float64) + np.zeros(n)
            rhs.append(val)
            if row.sign > 0:
                hi[row.axis] = np.minimum(hi[row.axis], val)
            else:
                lo[row.axis] = np.maximum(lo[row.axis], -val)
        failed = (lo[0] > hi[0]) | (lo[1] > hi[1])
        xs = [np.where(x0[a] > hi[a], hi[a], np.where(x0[a] < lo[a], lo[a], x0[a])) for a in (0, 1)]
        intervened = (xs[0] != x0[0]) | (xs[1] != x0[1])
        binding = np.zeros((n, len(RULE_NAMES)), dtype=bool)
        for row, val in zip(self._rows, rhs, strict=True):
            a = row.axis
            tight = row.sign * xs[a] == val
            violated = row.sign * x0[a] > val
            binding[:, row.rule] |= tight & violated
        binding &= intervened[:, None]
        if np.any(failed):
            xs[0] = np.where(failed, -1.0, xs[0])
            xs[1] = np.where(failed, 0.0, xs[1])
            intervened = intervened | failed
            binding[failed] = False
        return BatchDecision(
            xs[0],
            xs[1],
            g["coll"],
            g["speed"],
            g["red"],
            g["ped"],
            g["lat"],
            binding,
            intervened,
            coasting,
            failed,
        )


_STATE_FIELDS: Final[tuple[str, ...]] = tuple(FastState.__dataclass_fields__)

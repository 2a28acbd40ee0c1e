r"""R1's geometry, compiled: the reference's scalar procedure run lane by lane (numba).

For every lane of a batch this runs what :class:`~nsguard_ref.rules.r1_collision.R1Collision`
does for one scene before its composition: the path R1 gates on (the planned polyline of Eq. 5
made to reach the stopping distance, :meth:`nsguard_ref.geometry.Path.reaching`), and for each
detection (channel A) and radar return (channel B) in the scene's order the near-ego test, the
bypass intent, the projection onto the path and the gate of Eq. 6, the gap along the path, and
the obstacle's speed (radar fusion to the detection's box, else its reported velocity along the
path tangent, else static; a return's radial velocity for channel B). It is a loop over scalars in
the reference's order of operations, compiled without fast-math (no reassociation, no fused
multiply-add), so every comparison and every float it hands on is the reference's bit for bit;
distances are CPython's :func:`math.hypot` algorithm (:func:`nsguard_ref.fast.hypot.hypot`), not
the C library's.

Nothing here is a formula of the paper: R1's composition (v_allow, the template, the caps, the
throttle block) is evaluated afterwards over the gated obstacles by the generated ``vector``
twin (:meth:`nsguard_ref.fast.kernels.RuleKernels.obstacle_bound`), and the stopping distance
the path must reach arrives as ``reach``, computed from the generated twins too.

The functions compile on first use and are cached beside this file (``cache=True``). A call
runs on the calling thread and releases the GIL: :class:`~nsguard_ref.fast.FastGuard` steps the
chunks of a large batch on several threads at once.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np

from nsguard_ref.fast.floats import BoolArray, FloatArray, IntArray
from nsguard_ref.fast.hypot import compiled, hypot

__all__ = [
    "CEIL2",
    "EXTENDED",
    "FLOOR2",
    "HEADING",
    "KEPT",
    "SCREEN_REL",
    "path_vertices",
    "r1_lanes",
    "worst_per_lane",
]

KEPT: Final = 0
"""Path note: the planned path is kept (it reaches the stopping distance)."""
EXTENDED: Final = 1
"""Path note: one vertex was added beyond the planned path's end."""
HEADING: Final = 2
"""Path note: the path was replaced by the ego heading (it never moves or goes only backwards)."""


SCREEN_REL: Final = 1e-12
"""Relative margin of the squared-distance screens, far above the few-ulp error of a square sum."""
FLOOR2: Final = 1e-270
"""Squared distances below this are not trusted to order distances (underflow)."""
CEIL2: Final = 1e280
"""... nor above this (overflow)."""


@compiled(inline=True)
def _lane_path(
    lane: int,
    wx: FloatArray,
    wy: FloatArray,
    wm: BoolArray,
    reach: float,
    px: FloatArray,
    py: FloatArray,
    cum: FloatArray,
    sl: FloatArray,
) -> tuple[int, int]:  # pragma: no cover - compiled
    """The path R1 gates on for one lane into ``px, py`` (origin first), its arc lengths ``cum``
    and its segment lengths ``sl`` (``sl[i]`` ends at vertex i: the reference measures each segment
    with the same :func:`hypot` wherever it needs its length).

    The planned polyline ``[(0, 0), w_1 .. w_T]`` (``Path.from_waypoints``), then
    ``Path.reaching(reach)``. Returns the number of vertices and the path note
    (:data:`KEPT`, :data:`EXTENDED`, :data:`HEADING`).
    """
    px[0] = 0.0
    py[0] = 0.0
    n = 1
    for j in range(wx.shape[1]):
        if wm[lane, j]:
            px[n] = wx[lane, j]
            py[n] = wy[lane, j]
            n += 1
    cum[0] = 0.0
    for i in range(1, n):
        sl[i] = hypot(px[i] - px[i - 1], py[i] - py[i - 1])
        cum[i] = cum[i - 1] + sl[i]
    # the last segment of non-zero length, searched from the end (Path.last_direction)
    has_dir = False
    tx = 0.0
    ty = 0.0
    for i in range(n - 1, 0, -1):
        length = sl[i]
        if length > 0.0:
            tx = (px[i] - px[i - 1]) / length
            ty = (py[i] - py[i - 1]) / length
            has_dir = True
            break
    ahead = False
    behind = False
    for i in range(1, n):
        if px[i] > 0.0:
            ahead = True
        if px[i] < 0.0:
            behind = True
    if not has_dir or (not ahead and behind):
        px[1] = reach
        py[1] = 0.0
        sl[1] = hypot(reach - 0.0, 0.0 - 0.0)
        cum[1] = cum[0] + sl[1]
        return 2, HEADING
    length = cum[n - 1]
    if not length < reach:
        return n, KEPT
    if not tx > 0.0:
        tx = 1.0
        ty = 0.0
    extra = reach - length
    px[n] = px[n - 1] + extra * tx
    py[n] = py[n - 1] + extra * ty
    sl[n] = hypot(px[n] - px[n - 1], py[n] - py[n - 1])
    cum[n] = cum[n - 1] + sl[n]
    return n + 1, EXTENDED


@compiled(inline=True)
def _bypass(
    lane: int, wx: FloatArray, wy: FloatArray, wm: BoolArray, limit: float, y_bypass: float, n_bypass: int
) -> bool:  # pragma: no cover - compiled
    """Bypass intent (the reference's ``bypass_intent``): ``n_bypass`` consecutive waypoints with
    0 < x <= ``limit`` (the obstacle's far end) on one side, |y| >= y_bypass; others skipped."""
    run = 0
    side = 0
    for j in range(wx.shape[1]):
        if not wm[lane, j]:
            continue
        x = wx[lane, j]
        if x <= 0.0 or x > limit:
            continue
        y = wy[lane, j]
        s = 1 if y >= y_bypass else (-1 if y <= -y_bypass else 0)
        if s == 0:
            run = 0
        elif s == side:
            run += 1
        else:
            run = 1
        side = s
        if run >= n_bypass:
            return True
    return False


@compiled(inline=True)
def _radial_speed(
    x: float, y: float, radial: float, v_ego: float, min_cos: float
) -> float:  # pragma: no cover - compiled
    """Speed along the path from a radar return (the reference's ``obstacle_speed``)."""
    rng = hypot(x, y)
    cos = x / rng if rng > 0.0 else 0.0
    if cos < min_cos:
        return 0.0
    return v_ego + radial / cos


@compiled(inline=True)
def _project(
    x: float,
    y: float,
    px: FloatArray,
    py: FloatArray,
    cum: FloatArray,
    n: int,
    sg: FloatArray,
    buf: FloatArray,
) -> tuple[float, float, int]:  # pragma: no cover - compiled
    """``Path.project``: distance, arc length and index of the closest segment (ties: the earlier).

    Distances are :func:`hypot` of the offsets, as the reference's; only the segments whose
    squared offset lies within :data:`SCREEN_REL` of the smallest are measured (a segment farther
    by more is farther in every rounding: when no other segment is that near, only the nearest is
    measured), all of them when the squares may have under- or overflowed. ``sg`` (3, ≥ n) holds
    the path's segment extents and squared lengths; ``buf`` (4, ≥ n) receives each segment's t,
    offsets and squared offset.
    """
    d2_min = math.inf
    d2_next = math.inf
    i_min = 0
    for i in range(n - 1):
        x0 = px[i]
        y0 = py[i]
        dx = sg[0, i]
        dy = sg[1, i]
        seg2 = sg[2, i]
        t = 0.0
        if seg2 != 0.0:
            q = ((x - x0) * dx + (y - y0) * dy) / seg2
            m = q if q > 0.0 else 0.0  # Python's max(0.0, q)
            t = m if m < 1.0 else 1.0  # Python's min(1.0, m)
        ex = x - (x0 + t * dx)
        ey = y - (y0 + t * dy)
        d2 = ex * ex + ey * ey
        buf[0, i] = t
        buf[1, i] = ex
        buf[2, i] = ey
        buf[3, i] = d2
        if d2 < d2_min:
            d2_next = d2_min
            d2_min = d2
            i_min = i
        elif d2 < d2_next:
            d2_next = d2
    screen = d2_min <= CEIL2
    thr = (d2_min if d2_min > FLOOR2 else FLOOR2) * (1.0 + 16.0 * SCREEN_REL)
    if screen and not d2_next <= thr:  # one segment is nearest in every rounding
        return (
            hypot(buf[1, i_min], buf[2, i_min]),
            cum[i_min] + buf[0, i_min] * math.sqrt(sg[2, i_min]),
            i_min,
        )
    best = math.inf
    arc = 0.0
    seg = 0
    for i in range(n - 1):
        if screen and not buf[3, i] <= thr:
            continue
        dist = hypot(buf[1, i], buf[2, i])
        if dist < best:
            best = dist
            arc = cum[i] + buf[0, i] * math.sqrt(sg[2, i])
            seg = i
    return best, arc, seg


@compiled(inline=True)
def _assess(
    lane: int,
    x: float,
    y: float,
    half_l: float,
    half_w: float,
    px: FloatArray,
    py: FloatArray,
    cum: FloatArray,
    n: int,
    box: FloatArray,
    wx: FloatArray,
    wy: FloatArray,
    wm: BoolArray,
    prm: FloatArray,
    n_bypass: int,
    sg: FloatArray,
    buf: FloatArray,
) -> tuple[bool, float, int]:  # pragma: no cover - compiled
    """The gate of one obstacle (``R1Collision._assess``): gated?, its gap, its closest segment.

    ``box`` is the path's bounding box and largest coordinate (x min, x max, y min, y max, size):
    an obstacle not near the ego and farther from the box than the widest corridor (plus its half
    width and a margin for the reference's rounding) is farther than that from the path, so it is
    not gated and not projected.
    """
    front, rear, half_ego, margin = prm[0], prm[1], prm[2], prm[3]
    d_emerg, om_nom, om_tight, y_bypass = prm[4], prm[5], prm[6], prm[7]
    gap = x - front - half_l - margin  # near_ego_gap_m: straight along the heading
    near = gap <= d_emerg and x + half_l >= -rear and abs(y) - half_w <= half_ego
    om_max = om_nom if om_nom > om_tight else om_tight
    if not near:
        size = max(box[4], abs(x), abs(y))
        slack = om_max + half_w + 1e-9 * (1.0 + 2.0 * size + half_w)
        if x < box[0] - slack or x > box[1] + slack or y < box[2] - slack or y > box[3] + slack:
            return False, math.nan, 0
    best, arc, seg = _project(x, y, px, py, cum, n, sg, buf)
    if near:
        return True, gap, seg
    side = best - half_w
    if arc <= 0.0 or side > om_max:
        return False, math.nan, seg
    if side > (om_tight if om_nom > om_tight else om_nom):  # the corridor decides: is it tightened?
        corridor = om_tight if _bypass(lane, wx, wy, wm, x + half_l, y_bypass, n_bypass) else om_nom
        if side > corridor:
            return False, math.nan, seg
    return True, arc - front - half_l - margin, seg


@compiled(inline=True)
def _detection_speed(
    k: int,
    lane: int,
    seg: int,
    px: FloatArray,
    py: FloatArray,
    sl: FloatArray,
    det_x: FloatArray,
    det_y: FloatArray,
    det_l: FloatArray,
    det_w: FloatArray,
    det_vx: FloatArray,
    det_vy: FloatArray,
    rad_x: FloatArray,
    rad_y: FloatArray,
    rad_v: FloatArray,
    rad_m: BoolArray,
    v_ego: float,
    r_assoc: float,
    min_cos: float,
    gap: float,
    held: FloatArray,
) -> tuple[float, int]:  # pragma: no cover - compiled
    """Channel A's v_obs and its radar age (the reference's ``detection_speed``): the fused return's
    (age 0), else the reported velocity along the tangent (no age), else under the velocity hold
    the lane's track speed when ``gap`` lies within r_assoc of its gap (its age + 1), else 0.

    ``held`` is the lane's (track eligible for the hold: 1 or 0, its gap, its speed, its age).

    A return whose squared distance to the box exceeds r_assoc² by more than :data:`SCREEN_REL`
    is beyond r_assoc in every rounding and is not measured.
    """
    length = sl[seg + 1]  # path_tangent: the segment's direction, the heading if it has no length
    tx = 1.0
    ty = 0.0
    if length != 0.0:
        tx = (px[seg + 1] - px[seg]) / length
        ty = (py[seg + 1] - py[seg]) / length
    cx = det_x[lane, k]
    cy = det_y[lane, k]
    hl = det_l[lane, k] / 2.0
    hw = det_w[lane, k] / 2.0
    r2 = r_assoc * r_assoc
    screen = FLOOR2 <= r2 <= CEIL2
    thr = r2 * (1.0 + 16.0 * SCREEN_REL)
    best = math.inf
    fused = -1
    for r in range(rad_x.shape[1]):
        if not rad_m[lane, r]:
            continue
        ex = rad_x[lane, r] - cx
        ey = rad_y[lane, r] - cy
        along = abs(ex * tx + ey * ty) - hl
        across = abs(ey * tx - ex * ty) - hw
        along = along if along > 0.0 else 0.0  # Python's max(0.0, ...)
        across = across if across > 0.0 else 0.0
        if screen and along * along + across * across > thr:
            continue
        dist = hypot(along, across)
        if dist <= r_assoc and dist < best:
            best = dist
            fused = r
    if fused >= 0:
        return _radial_speed(rad_x[lane, fused], rad_y[lane, fused], rad_v[lane, fused], v_ego, min_cos), 0
    vx = det_vx[lane, k]
    vy = det_vy[lane, k]
    if not (math.isnan(vx) or math.isnan(vy)):
        along_path: float = vx * tx + vy * ty
        return along_path, -1
    if held[0] != 0.0 and abs(gap - held[1]) <= r_assoc:  # held_velocity
        return held[2], int(held[3]) + 1
    return 0.0, -1


@compiled(optimised=True)
def r1_lanes(
    v_ego: FloatArray,
    reach: FloatArray,
    wx: FloatArray,
    wy: FloatArray,
    wm: BoolArray,
    det_x: FloatArray,
    det_y: FloatArray,
    det_l: FloatArray,
    det_w: FloatArray,
    det_vx: FloatArray,
    det_vy: FloatArray,
    det_ok: BoolArray,
    rad_x: FloatArray,
    rad_y: FloatArray,
    rad_v: FloatArray,
    rad_m: BoolArray,
    prm: FloatArray,
    n_bypass: int,
    hold: FloatArray,
    out_lane: IntArray,
    out_gap: FloatArray,
    out_v: FloatArray,
    out_age: IntArray,
) -> int:  # pragma: no cover - compiled
    """Every obstacle of every lane through R1's gate, in the reference's order.

    Arrays are lane-major: waypoints (B, T), detections (B, K), radar (B, R); ``det_ok`` marks the
    detections channel A considers (real, a solid class, confidence >= c_min). ``prm`` holds
    ℓ_front, ℓ_rear, w_ego/2, margin, d_emergency, ω, ω_tight, y_bypass, r_assoc and
    ``MIN_COS_FOR_RADIAL``. ``hold`` (B, 4) is each lane's track as the velocity hold reads it:
    eligible (1.0: the option is on, the track was seen the step before and its radar speed is
    fewer than n_hold steps old; else 0.0), its gap, speed and radar age. The gated obstacles are
    written to ``out_lane``, ``out_gap``, ``out_v`` and ``out_age`` (the radar age of their speed,
    −1 for none; each at least B·(K + R) long) in the reference's order — by lane, then a lane's
    detections, then its radar returns — and their number is returned.
    """
    t_max = wx.shape[1]
    px = np.empty(t_max + 2)  # the lane's path, its arc lengths and segment lengths (scratch)
    py = np.empty(t_max + 2)
    cum = np.empty(t_max + 2)
    sl = np.empty(t_max + 2)
    box = np.empty(5)
    sg = np.empty((3, t_max + 2))
    buf = np.empty((4, t_max + 2))
    r_assoc, min_cos = prm[8], prm[9]
    m = 0
    for lane in range(wx.shape[0]):
        n, _ = _lane_path(lane, wx, wy, wm, reach[lane], px, py, cum, sl)
        box[0] = box[1] = px[0]
        box[2] = box[3] = py[0]
        for i in range(1, n):
            box[0] = min(box[0], px[i])
            box[1] = max(box[1], px[i])
            box[2] = min(box[2], py[i])
            box[3] = max(box[3], py[i])
        box[4] = max(-box[0], box[1], -box[2], box[3])
        for i in range(n - 1):  # the segments' extents and squared lengths, as Path.project has them
            dx = px[i + 1] - px[i]
            dy = py[i + 1] - py[i]
            sg[0, i] = dx
            sg[1, i] = dy
            sg[2, i] = dx * dx + dy * dy
        v = v_ego[lane]
        for k in range(det_x.shape[1]):  # channel A, in the scene's order
            if not det_ok[lane, k]:
                continue
            ok, g, seg = _assess(
                lane, det_x[lane, k], det_y[lane, k], det_l[lane, k] / 2.0, det_w[lane, k] / 2.0,
                px, py, cum, n, box, wx, wy, wm, prm, n_bypass, sg, buf,
            )  # fmt: skip
            if ok:
                out_lane[m] = lane
                out_gap[m] = g
                out_v[m], out_age[m] = _detection_speed(
                    k, lane, seg, px, py, sl, det_x, det_y, det_l, det_w, det_vx, det_vy,
                    rad_x, rad_y, rad_v, rad_m, v, r_assoc, min_cos, g, hold[lane],
                )  # fmt: skip
                m += 1
        for r in range(rad_x.shape[1]):  # channel B
            if not rad_m[lane, r]:
                continue
            x, y = rad_x[lane, r], rad_y[lane, r]
            ok, g, _ = _assess(lane, x, y, 0.0, 0.0, px, py, cum, n, box, wx, wy, wm, prm, n_bypass, sg, buf)
            if ok:
                out_lane[m] = lane
                out_gap[m] = g
                out_v[m] = _radial_speed(x, y, rad_v[lane, r], v, min_cos)
                out_age[m] = 0  # measured by radar this step
                m += 1
    return m


@compiled(optimised=True)
def worst_per_lane(
    lane: IntArray,
    bound: FloatArray,
    gap: FloatArray,
    v_obs: FloatArray,
    age: IntArray,
    found: BoolArray,
    out_b: FloatArray,
    out_g: FloatArray,
    out_v: FloatArray,
    out_age: IntArray,
) -> None:  # pragma: no cover - compiled
    """Per lane, the first obstacle minimising ``(bound, gap)`` — the reference's
    ``min(obstacles, key=lambda o: (o.bound, o.gap_m))``, Python's tuple order — into the
    lane-indexed outputs (left as they are for lanes without obstacles). ``lane`` is sorted."""
    i = 0
    m = lane.shape[0]
    while i < m:
        ln = lane[i]
        best = i
        j = i + 1
        while j < m and lane[j] == ln:
            b, bb = bound[j], bound[best]
            if (b < bb) if b != bb else (gap[j] < gap[best]):
                best = j
            j += 1
        found[ln] = True
        out_b[ln] = bound[best]
        out_g[ln] = gap[best]
        out_v[ln] = v_obs[best]
        out_age[ln] = age[best]
        i = j


@compiled()
def path_vertices(
    reach: FloatArray,
    wx: FloatArray,
    wy: FloatArray,
    wm: BoolArray,
    px: FloatArray,
    py: FloatArray,
    pm: BoolArray,
) -> None:  # pragma: no cover - compiled
    """The vertices after the origin of R1's path per lane into ``px, py, pm`` (B, T + 1)."""
    t_max = wx.shape[1]
    qx = np.empty(t_max + 2)
    qy = np.empty(t_max + 2)
    cum = np.empty(t_max + 2)
    sl = np.empty(t_max + 2)
    for lane in range(wx.shape[0]):
        n, _ = _lane_path(lane, wx, wy, wm, reach[lane], qx, qy, cum, sl)
        for i in range(t_max + 1):
            pm[lane, i] = i + 1 < n
            px[lane, i] = qx[i + 1] if i + 1 < n else 0.0
            py[lane, i] = qy[i + 1] if i + 1 < n else 0.0

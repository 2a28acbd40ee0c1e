r"""The rules R1–R5 over a batch of scenes: every stateless part of the fast guard's step.

:class:`RuleKernels` mirrors the reference rules branch for branch — the path gate to the
obstacle's near side with the bypass-intent corridor (paper Eq. 6), channels A and B with radar
fusion to the detection's box and, without a fused return, its reported velocity along the path,
the gap, R1's bound (Eqs. 7–8 and the caps), R2, R3 with confidence grading, R4's corridor and
worst-case closing speed, R5 with the scene's wheelbase — and evaluates every formula through the
``vector`` twins of :mod:`nsguard_ref.formulas` (generated from the sympy derivations; nothing is
retyped here). R1's coast/recovery state and the projection are :class:`nsguard_ref.fast.guard.FastGuard`'s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import numpy as np

from nsguard_ref.fast.batch import SceneBatch
from nsguard_ref.fast.floats import (
    CEIL2,
    FLOOR2,
    SCREEN_REL,
    BoolArray,
    FloatArray,
    IntArray,
    first_min_hypot,
    hypot_le,
    math_hypot,
    py_max0,
    scalar_may_differ,
    within_corridor,
)
from nsguard_ref.formulas import Formulas
from nsguard_ref.params import Params
from nsguard_ref.rules.r1_collision import MIN_COS_FOR_RADIAL, SOLID_CLASSES
from nsguard_ref.scene import DETECTION_CLASSES, TRAFFIC_LIGHT_STATES

__all__ = ["Chunk", "LaneRules", "R1Obstacles", "RuleKernels"]

_SOLID_LUT: Final = np.array([c in SOLID_CLASSES for c in DETECTION_CLASSES], dtype=bool)
_PEDESTRIAN: Final = DETECTION_CLASSES.index("pedestrian")
_RED: Final = TRAFFIC_LIGHT_STATES.index("red")
_YELLOW: Final = TRAFFIC_LIGHT_STATES.index("yellow")


@dataclass
class R1Obstacles:
    """R1's worst gated obstacle per lane (before the coast/recovery state is applied)."""

    found: BoolArray
    bound: FloatArray
    gap_m: FloatArray
    v_obs_mps: FloatArray


@dataclass
class LaneRules:
    """Every stateless part of the rules for a range of lanes."""

    r1: R1Obstacles
    speed: FloatArray
    red: FloatArray
    ped: FloatArray
    lat: FloatArray


@dataclass
class Chunk:
    """A lane range of a :class:`SceneBatch` with the path polyline precomputed.

    Segment arrays are (T, B): segment-major, so every operation over (segment, obstacle) pairs
    runs along long contiguous rows. Padded segments start at x = +inf, so every distance to them
    is +inf and they are never the closest.
    """

    batch: SceneBatch
    v: FloatArray
    geo: FloatArray  # (5, T, B): x0, y0, dx, dy, seg2 below are its planes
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
    planned: FloatArray  # (2, T, B): wx, wy above are its planes
    radar: FloatArray  # (2, R, B): radar_x, radar_y below are its planes
    radar_x: FloatArray  # (R, B) radar returns, return-major
    radar_y: FloatArray
    radar_m: BoolArray
    seg_len: FloatArray  # (T, B) math_hypot of the planned segments r1_path measured; NaN elsewhere


class RuleKernels:
    """The rules' batched evaluation for one resolved profile.

    Parameters
    ----------
    params
        The resolved parameters.
    formulas
        The formulas bound to ``params`` (their ``vector`` and ``math`` twins).
    """

    def __init__(self, params: Params, formulas: Formulas) -> None:
        self.params = params
        self.formulas = formulas

    def prepare(self, batch: SceneBatch) -> Chunk:
        """R1's path polyline as segment arrays: P = [(0,0), w1..wT] (paper Eq. 5) made to reach the
        stopping distance (the reference's ``R1Collision.path_for``, see :meth:`r1_path`)."""
        planned = np.empty((2, *batch.waypoints_x_m.shape[::-1]))  # x, y planes: one gather in _bypass
        bx, by = planned
        bx[...] = batch.waypoints_x_m.T
        by[...] = batch.waypoints_y_m.T
        bm = np.ascontiguousarray(batch.waypoints_mask.T)
        wx, wy, wm, seg_len = self._r1_path(batch.ego_speed_mps, bx, by, bm)
        t, b = wx.shape
        geo = np.empty((5, t, b))  # one array, so r1_obstacles gathers every lane's columns at once
        x0, y0, dx, dy, seg2 = geo
        x0[0] = 0.0
        y0[0] = 0.0
        x0[1:] = wx[:-1]
        y0[1:] = wy[:-1]
        np.subtract(wx, x0, out=dx)
        np.subtract(wy, y0, out=dy)
        np.multiply(dx, dx, out=seg2)
        seg2 += dy * dy
        moves = (dx != 0.0) | (dy != 0.0)
        degenerate = bool(np.any(moves & (seg2 == 0.0) & wm))
        nonzero_before = np.zeros((t, b), dtype=bool)
        if t > 1:
            np.logical_or.accumulate(moves[:-1] & wm[:-1], axis=0, out=nonzero_before[1:])
        if not wm.all():
            # An infinite start puts every point at distance +inf from a padded segment (its t is
            # clipped to [0, 1] and its extent is finite), so it is never the closest.
            np.copyto(x0, np.inf, where=~wm)
        # Padding holds 0 (see SceneBatch): the origin, already a vertex of the path.
        bbox = (
            np.minimum(wx.min(axis=0), 0.0),
            np.maximum(wx.max(axis=0), 0.0),
            np.minimum(wy.min(axis=0), 0.0),
            np.maximum(wy.max(axis=0), 0.0),
        )
        extent = float(max(-bbox[0].min(), bbox[1].max(), -bbox[2].min(), bbox[3].max())) if b else 0.0
        huge = extent > 1e150
        radar = np.empty((2, *batch.radar_x_m.shape[::-1]))  # x, y planes: one gather per use
        radar[0] = batch.radar_x_m.T
        radar[1] = batch.radar_y_m.T
        radar_m = np.ascontiguousarray(batch.radar_mask.T)
        return Chunk(
            batch, batch.ego_speed_mps, geo, x0, y0, dx, dy, seg2, bx, by, bm, nonzero_before, bbox,
            extent, degenerate, huge, planned, radar, radar[0], radar[1], radar_m, seg_len,
        )  # fmt: skip

    def r1_path(
        self, v_ego: FloatArray, wx: FloatArray, wy: FloatArray, wm: BoolArray
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """The vertices after the origin of R1's path, (T + 1, B): the reference's ``Path.reaching``.

        Per lane, the planned waypoints; one more vertex ``reach − length`` beyond the end along
        the last non-zero segment (or the heading if that does not point ahead) when the path is
        shorter than reach = ℓ_front + margin + d_safe(v_ego, 0); only ``(reach, 0)`` when the path
        never moves or goes backwards (no waypoint with x > 0, some with x < 0). The reach equals
        the scalar (``math``) twin of the formula wherever it is used (the vector twin where
        :func:`scalar_may_differ` shows they agree), so the vertices are bit-identical to the
        reference's.
        """
        out_x, out_y, out_m, _ = self._r1_path(v_ego, wx, wy, wm)
        return out_x, out_y, out_m

    def _r1_path(
        self, v_ego: FloatArray, wx: FloatArray, wy: FloatArray, wm: BoolArray
    ) -> tuple[FloatArray, FloatArray, BoolArray, FloatArray]:
        """:meth:`r1_path`, and the lengths of the output's segments it measured (``(T + 1, B)``:
        the planned segments of the lanes whose waypoints stay the path's, NaN elsewhere), which
        :meth:`_arc` reads instead of measuring them again."""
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
        total = length[0].copy()  # the reference's cumulative sum, in path order (padding adds 0.0)
        for i in range(1, t):
            total += length[i]
        # The direction of the last segment of non-zero length (as the reference finds it in
        # reversed order); (0, 0) where there is none.
        nz = wm & (length > 0.0)
        has = nz.any(axis=0)
        lanes = np.arange(b)
        last_nz = t - 1 - np.argmax(nz[::-1], axis=0)
        len_nz = np.where(has, length[last_nz, lanes], 1.0)
        tx = np.where(has, dx[last_nz, lanes] / len_nz, 0.0)
        ty = np.where(has, dy[last_nz, lanes] / len_nz, 0.0)
        heading = ~has | (~(wm & (wx > 0.0)).any(axis=0) & (wm & (wx < 0.0)).any(axis=0))
        base = p.front_overhang_m + p.margin_m
        stop, unsure = scalar_may_differ(self.formulas.stopping_distance_vec, v_ego)
        screen = base + stop
        # Lanes whose reach is needed exactly: the heading lanes and those that may be short. The
        # vector twin's stopping distance is the scalar twin's except on the lanes flagged unsure,
        # which take the scalar twin (once per distinct speed).
        need = heading | (total <= screen * (1.0 + 1e-9) + 1e-9)
        reach = np.zeros(b)
        if np.any(need):
            fix = np.nonzero(need & unsure)[0]
            if len(fix):
                speeds, inverse = np.unique(v_ego[fix], return_inverse=True)
                stop[fix] = np.array(self.formulas.stopping_distances_m(speeds.tolist()))[inverse]
            idx = np.nonzero(need)[0]
            reach[idx] = base + stop[idx]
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
        seg_len = np.full((t + 1, b), np.nan)
        seg_len[:t] = np.where(wm, length, np.nan)
        if np.any(heading):
            seg_len[:, heading] = np.nan  # the heading replaced the planned segments
        return out_x, out_y, out_m, seg_len

    def obstacle_bound(self, gap: FloatArray, v_obs: FloatArray, v_ego: FloatArray) -> FloatArray:
        """R1's bound for obstacles at ``gap`` moving at ``v_obs``: R1's composition, vector twin.

        The same :func:`nsguard_ref.derivations.compositions.r1` the reference rule evaluates
        (v_allow, the template, the sampled cap, the throttle block, the emergency cap).
        """
        out: FloatArray = self.formulas.evaluate_vec("R1", gap, v_obs, v_ego)["g_coll"]
        return out

    def stateless(self, chunk: Chunk) -> LaneRules:
        """Every stateless part of the five rules for the lanes of ``chunk`` (R1 before its track)."""
        return LaneRules(
            self.r1_obstacles(chunk),
            self.r2(chunk.batch),
            self.r3(chunk.batch),
            self.r4(chunk.batch),
            self.r5(chunk.batch),
        )

    # -- R1 -----------------------------------------------------------------------------------------
    def r1_obstacles(self, c: Chunk) -> R1Obstacles:
        """Channels A and B through the path gate; the worst obstacle per lane (min (bound, gap))."""
        p, bt = self.params, c.batch
        b = bt.size
        k = bt.det_mask.shape[1]
        none = R1Obstacles(np.zeros(b, dtype=bool), np.ones(b), np.full(b, np.nan), np.full(b, np.nan))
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
        # One np.take of the stacked planes: the same columns as c.x0[:, lane] etc., gathered faster
        x0, y0, dx, dy, seg2 = np.take(c.geo, lane, axis=2)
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
        unsure = (second <= np.maximum(best * (1.0 + 8.0 * SCREEN_REL), FLOOR2)) | ~(best <= CEIL2)
        if np.any(unsure):
            ui = np.nonzero(unsure)[0]
            h = math_hypot(ex[:, ui], ey[:, ui])
            h[np.isnan(h)] = np.inf
            seg[ui] = np.argmin(h, axis=0)
        ex_c, ey_c, t_c = ex[seg, rows], ey[seg, rows], t[seg, rows]
        along = t_c * np.sqrt(seg2[seg, rows])
        ahead = c.nonzero_before[seg, lane] | (along > 0.0)  # arc > 0: not behind the ego
        d2c = ex_c * ex_c + ey_c * ey_c
        in_nom = within_corridor(ex_c, ey_c, d2c, half_w, p.omega_nominal_m)
        in_tight = within_corridor(ex_c, ey_c, d2c, half_w, p.omega_tight_m)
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
                rx, ry = np.take(c.radar, la, axis=2)
                ex_r = rx - ox[det_i]
                ey_r = ry - oy[det_i]
                along_r, across_r = self._box_offsets(ex_r, ey_r, tx, ty, half[det_i], half_w[det_i])
                d2r = along_r * along_r + across_r * across_r
                within = c.radar_m[:, la] & hypot_le(along_r, across_r, d2r, p.r_assoc_m)
                best = first_min_hypot(along_r, across_r, within)
                radar_idx[det_i] = np.where(within.any(axis=0), best, -1)
            vx, vy = bt.det_vx_mps[la, sa], bt.det_vy_mps[la, sa]
            v_obs[det_i] = np.where(np.isnan(vx), 0.0, vx * tx + vy * ty)
        fi = np.nonzero(radar_idx >= 0)[0]
        if len(fi):
            v_obs[fi] = self._radar_speed(bt, lane[fi], radar_idx[fi])
        gap = np.where(near_f, gap_near, arc - p.front_overhang_m - half - p.margin_m)
        v = c.v[lane]
        bound = self.obstacle_bound(gap, v_obs, v)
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
        return R1Obstacles(found, out_b, out_g, out_v)

    @staticmethod
    def _arc(c: Chunk, lanes_u: IntArray, reach_u: IntArray, lane: IntArray, seg: IntArray) -> FloatArray:
        """Arc length at the start of segment ``seg`` of ``lane``: the sum of the earlier lengths.

        Lengths are :func:`math_hypot` of the segment extents (read from ``c.seg_len`` where
        :meth:`r1_path` measured them, else measured here), summed in path order as the
        reference's ``Path.cumulative_m`` does; only the segments before ``reach_u`` (the
        farthest segment needed in each lane ``lanes_u``) are evaluated.
        """
        t, b = c.dx.shape
        reach = np.zeros(b, dtype=np.int64)
        reach[lanes_u] = reach_u
        need = np.arange(t)[:, None] < reach[None, :]
        lengths = np.where(need, c.seg_len, 0.0)  # measured by r1_path where the segment is a planned one
        miss = np.isnan(lengths)
        if np.any(miss):
            lengths[miss] = math_hypot(c.dx[miss], c.dy[miss])
        cum = np.zeros((t, b))  # cum[i] = cum[i-1] + length[i-1], in path order
        for i in range(1, int(reach_u.max(initial=0)) + 1):
            np.add(cum[i - 1], lengths[i - 1], out=cum[i])
        out: FloatArray = cum[seg, lane]
        return out

    @staticmethod
    def _tangent(c: Chunk, lane: IntArray, seg: IntArray) -> tuple[FloatArray, FloatArray]:
        """Unit direction of segment ``seg`` of ``lane`` (the reference's ``_path_tangent``).

        The length is :func:`math_hypot` of the segment's extent, as the reference computes it
        (read from ``c.seg_len`` where :meth:`r1_path` measured it); a zero-length segment takes
        the ego's heading (1, 0).
        """
        dx, dy = c.dx[seg, lane], c.dy[seg, lane]
        length = c.seg_len[seg, lane]  # measured by r1_path where the segment is a planned one
        miss = np.isnan(length)
        if np.any(miss):
            length[miss] = math_hypot(dx[miss], dy[miss])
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
        along = py_max0(np.abs(ex * tx + ey * ty) - half_l)
        across = py_max0(np.abs(ey * tx - ex * ty) - half_w)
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

    def _bypass(self, c: Chunk, lane: IntArray, x_m: FloatArray, half_m: FloatArray) -> BoolArray:
        """Bypass intent: n_bypass consecutive waypoints (0 < x <= obstacle's far end) on one side.

        Waypoints outside that range are skipped (they neither extend nor break a run), as in the
        reference's ``_bypass``.
        """
        p = self.params
        wx, wy = np.take(c.planned, lane, axis=2)
        wm: BoolArray = c.wm[:, lane]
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

    # -- R2 .. R5 -----------------------------------------------------------------------------------
    def r2(self, bt: SceneBatch) -> FloatArray:
        """R2's composition with v_limit := the scene's limit (or the urban ceiling)."""
        p = self.params
        lim = bt.speed_limit_mps
        v_limit = np.where(np.isnan(lim), p.urban_ceiling_mps, lim)
        out: FloatArray = self.formulas.evaluate_vec("R2", bt.ego_speed_mps, v_limit)["g_speed"]
        return out

    def r3(self, bt: SceneBatch) -> FloatArray:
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

    def r4(self, bt: SceneBatch) -> FloatArray:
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

    def r5(self, bt: SceneBatch) -> FloatArray:
        """R5's composition, s_max(v_ego), with the scene's wheelbase where given."""
        wb = np.where(np.isnan(bt.wheelbase_m), self.params.wheelbase_m, bt.wheelbase_m)
        out: FloatArray = self.formulas.evaluate_vec("R5", bt.ego_speed_mps, wb)["g_lat"]
        return out

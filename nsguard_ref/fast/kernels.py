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
from nsguard_ref.fast.floats import BoolArray, FloatArray, IntArray, scalar_may_differ
from nsguard_ref.fast.r1_lanes import path_vertices, r1_lanes, worst_per_lane
from nsguard_ref.fast.state import FastState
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
    velocity_age: IntArray  # radar age of v_obs (-1: not measured by radar)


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
    """A lane range of a :class:`SceneBatch` with what R1 needs of every lane before its gate."""

    batch: SceneBatch
    v: FloatArray  # (B,) ego speeds
    reach: FloatArray  # (B,) ℓ_front + margin + d_safe(v, 0): how far R1's path must reach
    hold: FloatArray  # (B, 4) the track the velocity hold may read (see r1_lanes.r1_lanes)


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
        p = params
        self._prm = np.array(
            [
                p.front_overhang_m, p.rear_overhang_m, p.half_width_m, p.margin_m, p.d_emergency_m,
                p.omega_nominal_m, p.omega_tight_m, p.y_bypass_m, p.r_assoc_m, MIN_COS_FOR_RADIAL,
            ]
        )  # fmt: skip

    def prepare(self, batch: SceneBatch, track: FastState | None = None) -> Chunk:
        """The lanes' speeds, R1's reach (the reference's ``R1Collision.path_for``) and, under
        ``r1_velocity_hold``, the previous step's track (``track``: the lanes' state with any
        lane starting a new episode already cleared) as the hold reads it (``held_velocity``)."""
        hold = np.zeros((batch.size, 4))
        p = self.params
        if p.r1_velocity_hold and track is not None:
            ok = track.has_track & (track.missing_steps == 0) & (track.velocity_age >= 0)
            ok &= track.velocity_age < p.n_hold
            hold[:, 0] = ok
            hold[:, 1] = track.gap_m
            hold[:, 2] = track.v_obs_mps
            hold[:, 3] = track.velocity_age
        return Chunk(batch, batch.ego_speed_mps, self.reach(batch.ego_speed_mps), hold)

    def reach(self, v_ego: FloatArray) -> FloatArray:
        r"""How far R1's path must reach, per lane: :math:`\ell_\text{front} + d_\text{margin} +
        d_\text{safe}(v_\text{ego}, 0)`, bit-identical to the reference's scalar (``math``) twin.

        The vector twin's stopping distance is the scalar twin's except on the lanes
        :func:`scalar_may_differ` flags (zero speed among them), which take the scalar twin once
        per distinct speed.
        """
        p = self.params
        stop, unsure = scalar_may_differ(self.formulas.stopping_distance_vec, v_ego)
        fix = np.nonzero(unsure)[0]
        if len(fix):
            speeds, inverse = np.unique(v_ego[fix], return_inverse=True)
            stop[fix] = np.array(self.formulas.stopping_distances_m(speeds.tolist()))[inverse]
        out: FloatArray = (p.front_overhang_m + p.margin_m) + stop
        return out

    def r1_path(
        self, v_ego: FloatArray, wx: FloatArray, wy: FloatArray, wm: BoolArray
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """The vertices after the origin of R1's path, (T + 1, B): the reference's ``Path.reaching``.

        ``wx, wy, wm`` are (T, B). Per lane, the planned waypoints; one more vertex ``reach −
        length`` beyond the end along the last non-zero segment (or the heading if that does not
        point ahead) when the path is shorter than reach = ℓ_front + margin + d_safe(v_ego, 0);
        only ``(reach, 0)`` when the path never moves or goes backwards (no waypoint with x > 0,
        some with x < 0). The same compiled procedure :meth:`r1_obstacles` gates on
        (:mod:`nsguard_ref.fast.r1_lanes`).
        """
        t, b = np.shape(wx)
        px = np.empty((b, t + 1))
        py = np.empty((b, t + 1))
        pm = np.empty((b, t + 1), dtype=bool)
        path_vertices(
            self.reach(np.asarray(v_ego, dtype=np.float64)),
            np.ascontiguousarray(np.asarray(wx, dtype=np.float64).T),
            np.ascontiguousarray(np.asarray(wy, dtype=np.float64).T),
            np.ascontiguousarray(np.asarray(wm, dtype=bool).T),
            px, py, pm,
        )  # fmt: skip
        return px.T, py.T, pm.T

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
        """Channels A and B through the path gate; the worst obstacle per lane (min (bound, gap)).

        The geometry (path, gate, gap, obstacle speed) is :func:`nsguard_ref.fast.r1_lanes.r1_lanes`,
        the reference's procedure compiled; R1's composition is the vector twin over the gated
        obstacles, and each lane keeps the first obstacle minimising (bound, gap), as the
        reference's ``min(key=...)`` does (:func:`~nsguard_ref.fast.r1_lanes.worst_per_lane`).
        """
        p, bt = self.params, c.batch
        b = bt.size
        none = R1Obstacles(
            np.zeros(b, dtype=bool),
            np.ones(b),
            np.full(b, np.nan),
            np.full(b, np.nan),
            np.full(b, -1, dtype=np.int64),
        )
        det_ok = bt.det_mask & _SOLID_LUT[bt.det_class] & (bt.det_confidence >= p.c_min)
        if not (det_ok.any() or bt.radar_mask.any()):
            return none
        cap = b * (det_ok.shape[1] + bt.radar_mask.shape[1])
        lane = np.empty(cap, dtype=np.int64)
        gap = np.empty(cap)
        v_obs = np.empty(cap)
        age = np.empty(cap, dtype=np.int64)
        cc = np.ascontiguousarray
        m = r1_lanes(
            c.v, c.reach, cc(bt.waypoints_x_m), cc(bt.waypoints_y_m), cc(bt.waypoints_mask),
            cc(bt.det_x_m), cc(bt.det_y_m), cc(bt.det_length_m), cc(bt.det_width_m), cc(bt.det_vx_mps),
            cc(bt.det_vy_mps), det_ok, cc(bt.radar_x_m), cc(bt.radar_y_m), cc(bt.radar_radial_mps),
            cc(bt.radar_mask), self._prm, int(p.n_bypass), c.hold, lane, gap, v_obs, age,
        )  # fmt: skip
        if m == 0:
            return none
        lane, gap, v_obs, age = lane[:m], gap[:m], v_obs[:m], age[:m]
        bound = self.obstacle_bound(gap, v_obs, c.v[lane])
        out = none  # filled in place for the lanes with obstacles
        worst_per_lane(
            lane, np.ascontiguousarray(bound, dtype=np.float64), gap, v_obs, age,
            out.found, out.bound, out.gap_m, out.v_obs_mps, out.velocity_age,
        )  # fmt: skip
        return out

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

"""The R1 vectors: the collision rule's boundaries, Eq. 7's d_safe (formulas and scenes),
bypass intent, coast/recovery sequences.
"""

from __future__ import annotations

from typing import Any

from nsguard_ref.formulas import Formulas
from nsguard_ref.testing.builders import radar, scene_dict, vehicle
from nsguard_ref.vectors.boundary import bound_of
from nsguard_ref.vectors.reference import Reference
from nsguard_ref.vectors.spec import Boundary, Episode, Step, build

STOPPING_DISTANCE: dict[str, Any] = {"r1_throttle_block": "stopping_distance"}
"""The throttle block limited to the stopping distance at the next period's speed (beyond the
paper; off in the shipped profiles)."""


def r1_cases(ref: Reference) -> list[dict[str, Any]]:
    coll = bound_of("coll")
    return build(
        ref,
        [
            Boundary(
                "r1_emergency",
                "Vehicle (length 4) ahead of a standing ego, x moving away: the emergency "
                "cap (-1) releases to the throttle block (0) once the gap exceeds d_emergency",
                "x_m",
                lambda x: scene_dict(0.0, detections=[vehicle(x)]),
                lambda d: coll(d) > -1.0,
                4.0,
                12.0,
            ),
            Boundary(
                "r1_v_allow_sign",
                "v_ego 10, leader pulling away at 12 m/s (radar radial +2), x moving away: "
                "g_coll turns positive where v_allow reaches v_ego (d_safe(10, 12) = gap)",
                "x_m",
                lambda x: scene_dict(10.0, detections=[vehicle(x)], radar=[radar(x, 0.0, 2.0)]),
                lambda d: coll(d) > 0.0,
                8.0,
                20.0,
            ),
            Boundary(
                "r1_throttle_block",
                "v_ego 5, far leader (x 35, template 1), radial velocity r rising: the "
                "throttle block holds while v_obs - v_ego = r <= v_pull_away",
                "radial_velocity_mps",
                lambda r: scene_dict(5.0, detections=[vehicle(35.0)], radar=[radar(35.0, 0.0, r)]),
                lambda d: coll(d) == 1.0,
                0.5,
                2.0,
            ),
            Boundary(
                "r1_gate_radar",
                "Radar return (no width) 20 m ahead, moving sideways: gated while its "
                "distance to the path is <= omega",
                "y_m",
                lambda y: scene_dict(5.0, radar=[radar(20.0, y, -5.0)]),
                lambda d: coll(d) == 1.0,
                0.5,
                4.0,
            ),
            Boundary(
                "r1_gate_near_side",
                "A 1.8 m wide car 20 m ahead, moving sideways: gated while its near side "
                "(centre distance - half width) is <= omega",
                "y_m",
                lambda y: scene_dict(5.0, detections=[vehicle(20.0, y)]),
                lambda d: coll(d) == 1.0,
                0.5,
                5.0,
            ),
            Step(
                "r1_throttle_block_reach_paper",
                "Ego stopped, a stopped car at x 35 (gap 29.5 m, template 1): the paper's throttle "
                "block has no reach, g_coll 0, the car cannot creep toward it.",
                scene_dict(0.0, detections=[vehicle(35.0)], radar=[radar(33.0, 0.0, 0.0)]),
            ),
            Step(
                "r1_throttle_block_reach_stopping_distance",
                "The same scene under r1_throttle_block = stopping_distance: the block reaches "
                "d_block = d_safe(v + a_throttle_max dt, 0) = 0.056 m only, g_coll 1, the car may creep.",
                scene_dict(0.0, detections=[vehicle(35.0)], radar=[radar(33.0, 0.0, 0.0)]),
                override=STOPPING_DISTANCE,
            ),
            Boundary(
                "r1_throttle_block_reach",
                "v_ego 10, a leader at 10 m/s (its reported velocity; no radar), x moving away, "
                "under r1_throttle_block = stopping_distance: blocked (g_coll 0) while the gap is "
                "within d_block = d_safe(10.175, 0) = 15.994 m, free (g_coll 1) beyond",
                "x_m",
                lambda x: scene_dict(10.0, detections=[{**vehicle(x), "vx_mps": 10.0, "vy_mps": 0.0}]),
                lambda d: coll(d) == 1.0,
                18.0,
                26.0,
                override=STOPPING_DISTANCE,
            ),
            Boundary(
                "r1_confidence",
                "Vehicle at 15 m (no radar): channel A counts it from confidence c_min",
                "confidence",
                lambda p: scene_dict(5.0, detections=[vehicle(15.0, conf=p)]),
                lambda d: coll(d) < 1.0,
                0.05,
                0.95,
            ),
            Step(
                "r1_channel_a_static_without_radar",
                "v_ego 10, vehicle at 30 m, no radar and no reported velocity: v_obs taken as 0 (static, "
                "the paper's assumption).",
                scene_dict(10.0, detections=[vehicle(30.0)]),
            ),
            Step(
                "r1_channel_a_fused_radar",
                "The same vehicle with a radar return 1 m away (within r_assoc 2 m), radial -15: "
                "v_obs = 10 - 15 = -5 (approaching).",
                scene_dict(10.0, detections=[vehicle(30.0)], radar=[radar(31.0, 0.0, -15.0)]),
            ),
            Step(
                "r1_channel_a_reported_velocity_oncoming",
                "v_ego 12, a car at 40 m (gap 34.5) closing at 15 m/s (vx -15), no radar: its reported "
                "velocity gives v_obs = -15; Eq. 7 needs d_safe(12, -15) = 99.225 m, v_allow = "
                "-1.2 + sqrt(277.44) - 15 = 0.457 m/s: full brake (taken as static it would be 0).",
                scene_dict(12.0, detections=[{**vehicle(40.0), "vx_mps": -15.0, "vy_mps": 0.0}]),
            ),
            Step(
                "r1_channel_a_reported_velocity_along_path",
                "A path heading left ((0, 10), (0, 40): tangent (0, 1)), v_ego 7, a car at (0, 20) (gap "
                "14.5) with velocity (3, -4): v_obs is its component along the path, -4 (not vx, not "
                "the speed); v_allow = -1.2 + sqrt(117.44) - 4 = 5.637, g_coll = (5.637 - 7)/2.",
                scene_dict(
                    7.0,
                    waypoints=[[0.0, 10.0], [0.0, 40.0]],
                    detections=[{**vehicle(0.0, 20.0), "vx_mps": 3.0, "vy_mps": -4.0}],
                ),
            ),
            Step(
                "r1_channel_a_radar_at_rear_bumper",
                "v_ego 10, a leader 4.6 m long at 30 m, its return at its rear bumper (27.7, 0), 2.3 m "
                "from its centre (> r_assoc 2) but on its box: fused, radial +3 gives v_obs = 13, "
                "pulling away, not throttle-blocked: g_coll = 1 (a centre distance would leave it "
                "static and blocked: 0).",
                scene_dict(10.0, detections=[vehicle(30.0, length=4.6)], radar=[radar(27.7, 0.0, 3.0)]),
            ),
            Step(
                "r1_channel_a_radar_at_rear_corner_off_corridor",
                "A 4.6 m car at (30, 1.5) (near side 0.6 m from the path: gated), its return at its rear "
                "corner (27.7, 2.0): 2.35 m from the centre, on the box, so fused (radial -13: v_obs = "
                "10 - 13/cos = -3.03, approaching); the return itself is 2.0 m off the path, outside "
                "omega 1.75, so channel B does not see it.",
                scene_dict(
                    10.0, detections=[vehicle(30.0, 1.5, length=4.6)], radar=[radar(27.7, 2.0, -13.0)]
                ),
            ),
            Step(
                "r1_channel_a_radar_far_from_box",
                "The leader of r1_channel_a_radar_at_rear_bumper with its return at (30, 4): 4 - 0.9 = "
                "3.1 m from the box (> r_assoc 2), not fused; no reported velocity: static, throttle "
                "blocked (0); the return is off the corridor.",
                scene_dict(10.0, detections=[vehicle(30.0, length=4.6)], radar=[radar(30.0, 4.0, 3.0)]),
            ),
            Step(
                "r1_channel_b_on_path",
                "No detection; a static radar return (radial = -v_ego) 10 m ahead on the path: braking.",
                scene_dict(10.0, radar=[radar(10.0, 0.0, -10.0)]),
            ),
            Step(
                "r1_channel_b_off_path",
                "The same return 5 m to the side: outside the corridor, nothing.",
                scene_dict(10.0, radar=[radar(10.0, 5.0, -10.0)]),
            ),
            Step(
                "r1_ignores_pedestrians",
                "A pedestrian is R4's, not R1's.",
                scene_dict(5.0, detections=[vehicle(15.0, cls="pedestrian")]),
            ),
            Step(
                "r1_ignores_objects_behind",
                "A vehicle behind the ego (x -1) is ignored.",
                scene_dict(5.0, detections=[vehicle(-1.0)]),
            ),
            Step(
                "r1_nearest_of_two",
                "Two vehicles on the path (20 m and 40 m): the nearer binds.",
                scene_dict(10.0, detections=[vehicle(40.0), vehicle(20.0)]),
            ),
        ],
    )


def _formula_case(
    f: Formulas, profile: str, formula: str, args: dict[str, float], description: str
) -> dict[str, Any]:
    """A formula case: ``formula`` of :class:`Formulas` at ``args`` (named after its stem, the
    profile and the arguments' values)."""
    stem = formula.rsplit("_", 1)[0]
    name = "_".join([stem, profile, *(f"{v:g}" for v in args.values())])
    return {
        "name": name.replace("-", "m").replace(".", "p"),
        "kind": "formula",
        "description": description,
        "profile": profile,
        "formula": formula,
        "args": args,
        "expected": getattr(f, formula)(*args.values()),
    }


def d_safe_cases(ref: Reference) -> list[dict[str, Any]]:
    c: list[dict[str, Any]] = []
    for profile in ("paper", "rss"):
        f = Formulas(ref.params(profile, None))
        for v_ego, v_obs in ((10.0, 12.0), (10.0, 0.0), (10.0, -5.0), (0.0, -5.0), (20.0, 5.0)):
            case = "obstacle moving away or static" if v_obs >= 0 else "obstacle approaching"
            what = f"Eq. 7 ({profile} profile), case {case}: d_safe(v_ego, v_obs), metres."
            c.append(_formula_case(f, profile, "d_safe_m", {"v_ego_mps": v_ego, "v_obs_mps": v_obs}, what))
        for gap, v_obs in ((6.5, 12.0), (24.5, 0.0), (24.5, -5.0), (0.0, 0.0), (0.0, -5.0), (100.0, 3.0)):
            case = "obstacle moving away or static" if v_obs >= 0 else "obstacle approaching"
            what = (
                f"Inversion of Eq. 7 ({profile} profile), case {case}: the largest v with "
                "d_safe(v, v_obs) <= gap, m/s."
            )
            c.append(_formula_case(f, profile, "v_allow_mps", {"gap_m": gap, "v_obs_mps": v_obs}, what))
    return c + build(
        ref,
        [
            Step(
                "d_safe_scene_moving_away",
                "v_ego 10, leader at 30 m moving away at 12 m/s (radial +2): case v_obs >= 0.",
                scene_dict(10.0, detections=[vehicle(30.0)], radar=[radar(30.0, 0.0, 2.0)]),
            ),
            Step(
                "d_safe_scene_approaching",
                "v_ego 10, vehicle at 30 m approaching at 5 m/s (radial -15): case v_obs < 0.",
                scene_dict(10.0, detections=[vehicle(30.0)], radar=[radar(30.0, 0.0, -15.0)]),
            ),
            Step(
                "d_safe_scene_static",
                "v_ego 10, static vehicle at 30 m (radial -10): v_obs = 0, where both cases meet.",
                scene_dict(10.0, detections=[vehicle(30.0)], radar=[radar(30.0, 0.0, -10.0)]),
            ),
        ],
    )


def bypass_cases(ref: Reference) -> list[dict[str, Any]]:
    swerve = [[4.0, 0.5], [8.0, 2.0], [11.0, 2.0], [14.0, 2.0], [17.0, 2.0], [22.0, 0.5]]
    short = [[4.0, 0.5], [8.0, 1.0], [11.0, 2.0], [14.0, 2.0], [17.0, 1.0], [22.0, 0.5]]
    right = [[x, -y] for x, y in swerve]
    mixed = [[4.0, 0.5], [8.0, 2.0], [11.0, -2.0], [14.0, 2.0], [17.0, 2.0], [22.0, 0.5]]
    close = [[4.0, 0.5], [10.0, 1.5], [15.0, 1.5], [20.0, 1.5], [25.0, 1.5], [32.0, 0.5]]
    car = [vehicle(15.0)]
    return build(
        ref,
        [
            Step(
                "bypass_none_straight",
                "Parked car (1.8 m wide) at (15, 0), straight plan: gated.",
                scene_dict(5.0, detections=car),
            ),
            Step(
                "bypass_intent_left",
                "The plan swerves to y = 2.0 for three waypoints before the car (>= y_bypass 1.2, "
                "n_bypass 3) and passes 2.0 m from its centre, 1.1 m from its side: outside the tight "
                "corridor 0.9 m, the car is not gated.",
                scene_dict(5.0, detections=car, waypoints=swerve),
            ),
            Step(
                "bypass_intent_right",
                "The mirror image (swerve to y = -2.0).",
                scene_dict(5.0, detections=car, waypoints=right),
            ),
            Step(
                "bypass_too_short",
                "Only two waypoints at y = 2.0: no bypass intent, gated.",
                scene_dict(5.0, detections=car, waypoints=short),
            ),
            Step(
                "bypass_sides_alternate",
                "Three excursions but not three in a row on one side: no bypass intent, gated.",
                scene_dict(5.0, detections=car, waypoints=mixed),
            ),
            Step(
                "bypass_too_close_still_gated",
                "Bypass intent (y = 1.5), but the 1.8 m wide car's side is 0.6 m from the plan "
                "(<= 0.9): still gated.",
                scene_dict(5.0, detections=[vehicle(20.0)], waypoints=close),
            ),
        ],
    )


def coast_cases(ref: Reference) -> list[dict[str, Any]]:
    seen = scene_dict(5.0, detections=[vehicle(20.0)])
    gone = scene_dict(5.0)
    return build(
        ref,
        [
            Episode(
                "coast_hold_then_release",
                "Seen 3 steps (n_confirm 3), then gone 11: held 10 steps (n_hold) with the gap shrinking "
                "by v dt = 0.25 m per step, released on the 11th.",
                [seen] * 3 + [gone] * 11,
            ),
            Episode(
                "coast_unconfirmed_released",
                "Seen only 2 steps: not confirmed, released at once.",
                [seen] * 2 + [gone] * 2,
            ),
            Episode(
                "coast_recovery",
                "Seen 4 steps, gone 3 (coasted), seen again 2 (tracked afresh), gone 2 (coasted again "
                "only once confirmed anew).",
                [seen] * 4 + [gone] * 3 + [seen] * 2 + [gone] * 2,
            ),
            Episode(
                "coast_radar_only",
                "A radar-only static return seen 3 steps then gone: channel B obstacles coast too.",
                [scene_dict(5.0, radar=[radar(20.0, 0.0, -5.0)])] * 3 + [gone] * 3,
            ),
        ],
    )

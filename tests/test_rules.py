"""Each rule's activation boundary, computed by hand in the docstring, hit from both sides.

Paper profile: a_ego 4, a_obs 8, δ 0.3, v_comfort 2, front overhang 2.5 m (subtracted from every
distance measured from the ego's reference point), margin 1 m,
d_emergency 1.5 m, v_pull_away 1 m/s, a_red = a_ped = 4, tl buffer 2 m, ped buffer 3 m,
ω_ped 1.75 m, v_ped_max 1.5 m/s, L 1.327, g_s 0.36848, A_lat_max 4, s_floor 0.1.
"""

from __future__ import annotations

import math

import pytest

from nsguard_ref.guard import Guard
from nsguard_ref.rules.r1_objects import box_distance_m
from nsguard_ref.scene import Detection
from nsguard_ref.testing.builders import light as red
from nsguard_ref.testing.builders import pedestrian as ped
from tests.conftest import radar, scene, vehicle


def bound(guard: Guard, sc: object, rule: str) -> float:
    outputs, _ = guard.reason(sc)  # type: ignore[arg-type]
    return outputs[rule].value


# ------------------------------------------------------------------------------------------ R1
def test_r1_emergency_cap_boundary(guard: Guard) -> None:
    """Vehicle of length 4 at x on a straight path: gap = x − 2.5 − 2 − 1 = x − 5.5.
    x = 7.0 ⇒ gap 1.5 = d_emergency ⇒ −1. x = 7.01 ⇒ gap 1.51: v_ego 0 so v_allow 2.48 > 0,
    template 1, but a static on-path obstacle blocks throttle ⇒ 0."""
    assert bound(guard, scene(0.0, detections=[vehicle(7.0)]), "R1") == -1.0
    assert bound(guard, scene(0.0, detections=[vehicle(7.01)]), "R1") == 0.0


def test_r1_v_allow_boundary_with_a_leader_pulling_away(guard: Guard) -> None:
    """v_ego 10, leader at 12 m/s (radar radial +2, straight ahead): pulling away by 2 > 1, so
    no throttle block. d_safe(10, 12) = 100/8 − 144/16 + 3 = 6.5 m ⇒ v_allow = 10 at gap 6.5,
    i.e. x = 12.0. x = 12.2 ⇒ g > 0; x = 11.8 ⇒ g < 0."""
    far = scene(10.0, detections=[vehicle(12.2)], radar=[radar(12.2, 0.0, 2.0)])
    near = scene(10.0, detections=[vehicle(11.8)], radar=[radar(11.8, 0.0, 2.0)])
    assert 0.0 < bound(guard, far, "R1") < 0.1
    assert -0.1 < bound(guard, near, "R1") < 0.0
    at = guard.reason(scene(10.0, detections=[vehicle(12.0)], radar=[radar(12.0, 0.0, 2.0)]))[0]
    assert at["R1"].details["v_allow_mps"] == pytest.approx(10.0, rel=1e-12)


def test_r1_throttle_block_boundary_at_pull_away_speed(guard: Guard) -> None:
    """v_ego 5, far leader (x 35, gap 29.5: v_allow ≫ 5, template 1). Leader speed from radial
    velocity r: v_obs = 5 + r. r = 1.0 ⇒ v_obs − v_ego = 1 ≤ 1 ⇒ blocked (0); r = 1.01 ⇒ free (1)."""
    blocked = scene(5.0, detections=[vehicle(35.0)], radar=[radar(35.0, 0.0, 1.0)])
    free = scene(5.0, detections=[vehicle(35.0)], radar=[radar(35.0, 0.0, 1.01)])
    assert bound(guard, blocked, "R1") == 0.0
    assert bound(guard, free, "R1") == 1.0


def test_r1_gate_boundary_at_corridor_half_width(guard: Guard) -> None:
    """ω = 1.75 m around the straight path: y = 1.75 is gated, y = 1.76 is not."""
    assert bound(guard, scene(5.0, radar=[radar(20.0, 1.75, -5.0)]), "R1") < 1.0
    assert bound(guard, scene(5.0, radar=[radar(20.0, 1.76, -5.0)]), "R1") == 1.0


def test_r1_detection_without_radar_is_static_and_radar_supplies_velocity(guard: Guard) -> None:
    """v_ego 10, vehicle at x 30 (gap 24.5). Without radar v_obs = 0; with a return 1 m away
    (within r_assoc 2 m) at radial −15 it approaches at v_obs = 10 − 15 = −5 m/s."""
    alone = guard.reason(scene(10.0, detections=[vehicle(30.0)]))[0]["R1"]
    fused = guard.reason(scene(10.0, detections=[vehicle(30.0)], radar=[radar(31.0, 0.0, -15.0)]))[0]["R1"]
    assert alone.details["v_obs_mps"] == 0.0 and alone.details["channel"] == "A"
    assert fused.details["v_obs_mps"] == pytest.approx(-5.0)
    assert fused.value < alone.value  # an approaching obstacle needs more room
    assert alone.details["what"] == "vehicle (no velocity, taken as static)"
    assert fused.details["what"] == "vehicle (radar-fused)"


def test_r1_oncoming_car_without_radar_brakes_on_its_reported_velocity(guard: Guard) -> None:
    """v_ego 12, a car (4 m) at x 40 closing at 15 m/s (vx −15, vy 0), no radar return.

    gap = 40 − 2.5 − 2 − 1 = 34.5 m; Eq. 7 needs d_safe(12, −15) = 27·0.3 + 27²/8 = 99.225 m.
    With its reported velocity, v_obs = −15 along the straight path: the closing speed allowed
    solves 0.3 w + w²/8 = 34.5, w = −1.2 + √277.44 = 15.45653 m/s, so v_allow = 0.45653 m/s and the
    template (0.45653 − 12)/2 < −1 gives g_coll = −1 (full brake). Taken as static (no velocity)
    the same car allows v_allow = 15.45653 m/s: template 1, throttle block 0 — only a coast.
    """
    car = vehicle(40.0)
    moving = guard.reason(scene(12.0, detections=[dict(car, vx_mps=-15.0, vy_mps=0.0)]))[0]["R1"]
    static = guard.reason(scene(12.0, detections=[car]))[0]["R1"]
    assert guard.formulas.d_safe_m(12.0, -15.0) == pytest.approx(99.225, abs=1e-12)
    assert moving.details["v_obs_mps"] == -15.0 and moving.details["gap_m"] == 34.5
    assert moving.details["v_allow_mps"] == pytest.approx(-1.2 + math.sqrt(277.44) - 15.0, abs=1e-12)
    assert moving.value == -1.0 and "(reported velocity)" in moving.reason
    assert static.details["v_allow_mps"] == pytest.approx(-1.2 + math.sqrt(277.44), abs=1e-12)
    assert static.value == 0.0 and "(no velocity, taken as static)" in static.reason


def test_r1_reported_velocity_is_its_component_along_the_path(guard: Guard) -> None:
    """A path straight to the left, (0, 10) then (0, 40): tangent (0, 1). v_ego 5; a car (4 m) at
    (0, 20), arc 20, gap 20 − 2.5 − 2 − 1 = 14.5 m.

    Coming down the path (vx 0, vy −8): v_obs = 0·0 + (−8)·1 = −8; w = −1.2 + √(1.44 + 116) =
    9.63697, v_allow = 1.63697, template (1.63697 − 5)/2 < −1 ⇒ −1. Crossing it (vx 5, vy 0):
    v_obs = 0 along the path ⇒ v_allow = 9.63697, template 1, throttle block ⇒ 0.
    """
    left = [[0.0, 10.0], [0.0, 40.0]]
    down = dict(vehicle(0.0, 20.0), vx_mps=0.0, vy_mps=-8.0)
    across = dict(vehicle(0.0, 20.0), vx_mps=5.0, vy_mps=0.0)
    a = guard.reason(scene(5.0, waypoints=left, detections=[down]))[0]["R1"]
    b = guard.reason(scene(5.0, waypoints=left, detections=[across]))[0]["R1"]
    assert a.details["v_obs_mps"] == -8.0 and a.value == -1.0
    assert a.details["v_allow_mps"] == pytest.approx(-1.2 + math.sqrt(117.44) - 8.0, abs=1e-12)
    assert b.details["v_obs_mps"] == 0.0 and b.value == 0.0 and "(reported velocity)" in b.reason


def test_r1_radar_at_the_rear_bumper_fuses_and_far_from_the_box_does_not(guard: Guard) -> None:
    """v_ego 10, a leader 4.6 m long at x 30 (rear bumper at 27.7), pulling away: radial +3.

    Its return at (27.7, 0) is 2.3 m from the centre (> r_assoc 2: a centre distance would not
    fuse it) but on the box (distance 0): fused, v_obs = 10 + 3 = 13, 13 − 10 > v_pull 1, not
    blocked; gap 30 − 2.5 − 2.3 − 1 = 24.2, d_safe(v, 13) = 0.3 v + v²/8 − 13²/16 ≤ 24.2 up to
    v = −1.2 + √(1.44 + 278.1) = 15.5194 ⇒ template 1 ⇒ g_coll = 1. (Unfused, the car would be
    static and throttle-blocked: 0.) A return at (30, 4) is 4 − 0.9 = 3.1 m from the box
    (> 2): not fused, the car is static ⇒ 0; the return itself is off the corridor (4 > 1.75).
    A return fused onto a car with a reported velocity wins over it (radial −15: v_obs −5).
    """
    leader = vehicle(30.0, length=4.6)
    at = guard.reason(scene(10.0, detections=[leader], radar=[radar(27.7, 0.0, 3.0)]))[0]["R1"]
    far = guard.reason(scene(10.0, detections=[leader], radar=[radar(30.0, 4.0, 3.0)]))[0]["R1"]
    assert at.details["channel"] == "A" and at.details["what"] == "vehicle (radar-fused)"
    assert at.details["v_obs_mps"] == 13.0 and at.details["gap_m"] == pytest.approx(24.2, abs=1e-12)
    assert at.details["v_allow_mps"] == pytest.approx(-1.2 + math.sqrt(279.54), abs=1e-12)
    assert at.value == 1.0
    assert far.details["what"] == "vehicle (no velocity, taken as static)" and far.value == 0.0
    both = dict(leader, vx_mps=20.0, vy_mps=0.0)
    wins = guard.reason(scene(10.0, detections=[both], radar=[radar(27.7, 0.0, -15.0)]))[0]["R1"]
    assert wins.details["v_obs_mps"] == -5.0 and wins.details["what"] == "vehicle (radar-fused)"


def test_r1_box_distance_follows_the_path_direction() -> None:
    """A 4 m × 1.8 m car at (0, 20) on a path heading left, tangent (0, 1): its length lies along y.

    (0, 16.5) is 3.5 m behind the centre along the path: 3.5 − 2 = 1.5 m from the box. (1.5, 20)
    is 1.5 m to the side: 1.5 − 0.9 = 0.6 m. (2, 23): √((3 − 2)² + (2 − 0.9)²) = √2.21. Inside
    the box: 0. With the tangent (1, 0) instead, (0, 16.5) would be 3.5 − 0.9 = 2.6 m away.
    """
    det = Detection(0.0, 20.0, "vehicle", 0.9, 4.0, 1.8)
    up = (0.0, 1.0)
    assert box_distance_m(det, up, 0.0, 16.5) == 1.5
    assert box_distance_m(det, up, 1.5, 20.0) == pytest.approx(0.6, abs=1e-15)
    assert box_distance_m(det, up, 2.0, 23.0) == pytest.approx(math.sqrt(2.21), abs=1e-15)
    assert box_distance_m(det, up, 0.5, 21.0) == 0.0
    assert box_distance_m(det, (1.0, 0.0), 0.0, 16.5) == pytest.approx(2.6, abs=1e-15)


def test_r1_channel_b_alone_brakes_on_path_and_not_off_path(guard: Guard) -> None:
    """No detection, one radar return of an unknown object at 10 m, static (radial = −v_ego):
    gap 10 − 2.5 − 1 = 6.5, v_allow(6.5) = 4(−0.3 + sqrt(0.09 + 3.25)) = 6.11 < 10 ⇒ braking.
    The same return 5 m to the side is outside the corridor ⇒ nothing."""
    on = guard.reason(scene(10.0, radar=[radar(10.0, 0.0, -10.0)]))[0]["R1"]
    off = guard.reason(scene(10.0, radar=[radar(10.0, 5.0, -10.0)]))[0]["R1"]
    assert on.details["channel"] == "B" and on.details["v_allow_mps"] == pytest.approx(
        4 * (-0.3 + math.sqrt(0.09 + 3.25))
    )
    assert on.value < 0.0
    assert off.value == 1.0 and not off.active


def test_r1_ignores_pedestrians_low_confidence_and_objects_behind(guard: Guard) -> None:
    assert bound(guard, scene(5.0, detections=[vehicle(15.0, cls="pedestrian")]), "R1") == 1.0
    assert bound(guard, scene(5.0, detections=[vehicle(15.0, conf=0.29)]), "R1") == 1.0
    assert bound(guard, scene(5.0, detections=[vehicle(15.0, conf=0.30)]), "R1") < 1.0
    # Behind the ego's rear bumper (body [-12, -8] m, rear at -1 m): ignored. A car centred at
    # -1 m (body [-3, 1] m) overlaps the ego's own footprint: R1 never blind, emergency brake.
    assert bound(guard, scene(5.0, detections=[vehicle(-10.0)]), "R1") == 1.0
    assert bound(guard, scene(5.0, detections=[vehicle(-1.0)]), "R1") == -1.0


def test_r1_bypass_intent_tightens_the_corridor(guard: Guard) -> None:
    """Parked car (1.8 m wide) at (15, 0). Plan A keeps y = 0: gated. Plan B swerves to y = 2.0
    for the waypoints at x = 8, 11, 14 (three ≥ y_bypass 1.2, one side) and passes 2.0 m from its
    centre, 1.1 m from its side: inside ω = 1.75 but outside ω_tight = 0.9 ⇒ the guard defers to
    the evasive plan. With only two swerved waypoints there is no bypass intent: gated."""
    straight = scene(5.0, detections=[vehicle(15.0)])
    swerve = [[4.0, 0.5], [8.0, 2.0], [11.0, 2.0], [14.0, 2.0], [17.0, 2.0], [22.0, 0.5]]
    short = [[4.0, 0.5], [8.0, 1.0], [11.0, 2.0], [14.0, 2.0], [17.0, 1.0], [22.0, 0.5]]
    assert bound(guard, straight, "R1") < 1.0
    assert bound(guard, scene(5.0, detections=[vehicle(15.0)], waypoints=swerve), "R1") == 1.0
    assert bound(guard, scene(5.0, detections=[vehicle(15.0)], waypoints=short), "R1") < 1.0


def test_r1_coast_holds_a_confirmed_obstacle_then_releases(guard: Guard) -> None:
    """n_confirm 3, n_hold 10, dt 0.05. An obstacle seen 3 steps then gone is held 10 steps with
    its gap shrinking by v·dt = 0.25 m per step at v = 5; step 11 after it vanished releases.
    Seen only 2 steps, it is not confirmed and is released at once."""
    seen = scene(5.0, detections=[vehicle(20.0)])
    gone = scene(5.0)
    state = None
    for _ in range(3):
        d, state = guard.step(seen, state)
    gap0 = d.outputs["R1"].details["gap_m"]
    held = []
    for _ in range(11):
        d, state = guard.step(gone, state)
        held.append(d.outputs["R1"])
    assert all(o.active and o.details["coasting"] for o in held[:10])
    assert held[9].details["gap_m"] == pytest.approx(gap0 - 10 * 0.25)
    assert not held[10].active
    state = None
    for _ in range(2):
        _, state = guard.step(seen, state)
    d, _ = guard.step(gone, state)
    assert not d.outputs["R1"].active


# ------------------------------------------------------------------------------------------ R2
@pytest.mark.parametrize(
    ("speed", "expected"), [(8.0, 1.0), (8.5, 0.75), (10.0, 0.0), (10.5, -0.25), (10.6, -0.3), (20.0, -0.3)]
)
def test_r2_speed_limit_bound(guard: Guard, speed: float, expected: float) -> None:
    """Limit 10 m/s: g = clip((10 − v)/2, −0.3, 1): v 8 ⇒ 1 (inactive edge), 8.5 ⇒ 0.75,
    10 ⇒ 0, 10.5 ⇒ −0.25, 10.6 ⇒ −0.3 (mild-braking floor), 20 ⇒ −0.3."""
    assert bound(guard, scene(speed, speed_limit_mps=10.0), "R2") == pytest.approx(expected)


def test_r2_uses_the_urban_ceiling_without_a_limit(guard: Guard) -> None:
    """No limit: 13.9 m/s. v 13.9 ⇒ 0; v 11.9 ⇒ 1."""
    assert bound(guard, scene(13.9), "R2") == 0.0
    assert bound(guard, scene(11.9), "R2") == pytest.approx(1.0)


# ------------------------------------------------------------------------------------------ R3
def test_r3_stop_boundary(guard: Guard) -> None:
    """Stop line 30, overhang 2.5, buffer 2 ⇒ d 25.5, v_stop = sqrt(2·4·25.5) = 14.283.
    v 14 ⇒ +0.141; v 16 ⇒ −0.858; green ⇒ inactive."""
    v_stop = math.sqrt(204.0)
    assert bound(guard, scene(14.0, traffic_light=red(30.0)), "R3") == pytest.approx((v_stop - 14) / 2)
    assert bound(guard, scene(16.0, traffic_light=red(30.0)), "R3") == pytest.approx((v_stop - 16) / 2)
    assert bound(guard, scene(16.0, traffic_light=red(30.0, state="green")), "R3") == 1.0


def test_r3_confidence_grades_the_bound_and_falls_back_to_the_detector(guard: Guard) -> None:
    """v 16: g_raw = −0.858. P = 0.5 ⇒ 1 − 0.5·1.858 = 0.071; P = 0 ⇒ 1. Without BEV the
    detector's confidence 0.5 gives the same 0.071."""
    g_raw = (math.sqrt(204.0) - 16) / 2
    assert bound(guard, scene(16.0, traffic_light=red(30.0, 0.5)), "R3") == pytest.approx(
        1 - 0.5 * (1 - g_raw)
    )
    assert bound(guard, scene(16.0, traffic_light=red(30.0, 0.0)), "R3") == 1.0
    fallback = {"state": "red", "stop_line_m": 30.0, "confidence_bev": None, "confidence_detector": 0.5}
    assert bound(guard, scene(16.0, traffic_light=fallback), "R3") == pytest.approx(1 - 0.5 * (1 - g_raw))


def test_r3_inactive_past_the_stop_line_and_yellow(guard: Guard) -> None:
    """Buffer 2: stop line at −2.01 ⇒ passed, inactive; at −1.99 ⇒ still active (d < 0 ⇒ full
    stop, v 5 ⇒ −1). Yellow is not red in the paper profile."""
    assert bound(guard, scene(5.0, traffic_light=red(-2.01)), "R3") == 1.0
    assert bound(guard, scene(5.0, traffic_light=red(-1.99)), "R3") == -1.0
    assert bound(guard, scene(16.0, traffic_light=red(30.0, state="yellow")), "R3") == 1.0
    amber = Guard(params=Guard().params.replace(yellow_is_red=True))
    assert bound(amber, scene(16.0, traffic_light=red(30.0, state="yellow")), "R3") < 0.0


def test_r3_dilemma_zone_option(guard: Guard) -> None:
    """Stop line 10: full braking (8 m/s²) stops from sqrt(160) = 12.65 m/s. With the option on,
    v 13 ⇒ no forced stop; v 12 ⇒ the rule brakes. Off (paper): v 13 brakes."""
    dz = Guard(params=guard.params.replace(dilemma_zone=True))
    assert bound(dz, scene(13.0, traffic_light=red(10.0)), "R3") == 1.0
    assert bound(dz, scene(12.0, traffic_light=red(10.0)), "R3") < 0.0
    assert bound(guard, scene(13.0, traffic_light=red(10.0)), "R3") < 0.0


# ------------------------------------------------------------------------------------------ R4
def test_r4_corridor_boundary(guard: Guard) -> None:
    """v 10, pedestrian at x 20: t_reach 2 s ⇒ corridor 1.75 + 1.5·2 = 4.75 m. y 4.7 inside,
    y 4.8 outside. Inside: d = 20 − 2.5 − 3 = 14.5, v_stop = sqrt(8·14.5) = 10.770, v_ref 10
    ⇒ g = 0.385."""
    assert bound(guard, scene(10.0, detections=[ped(20.0, 4.7)]), "R4") == pytest.approx(
        (math.sqrt(116.0) - 10) / 2
    )
    assert bound(guard, scene(10.0, detections=[ped(20.0, 4.8)]), "R4") == 1.0


def test_r4_worst_case_closing_speed(guard: Guard) -> None:
    """Walking toward the ego at 1 m/s (vx −1): v_ref 11 ⇒ g = (10.770 − 11)/2 = −0.115;
    unknown velocity ⇒ v_ped_max 1.5 ⇒ (10.770 − 11.5)/2 = −0.365; walking away ⇒ v_ref 10."""
    v_stop = math.sqrt(116.0)
    assert bound(guard, scene(10.0, detections=[ped(20.0, 0.0, -1.0)]), "R4") == pytest.approx(
        (v_stop - 11) / 2
    )
    assert bound(guard, scene(10.0, detections=[ped(20.0, 0.0, None)]), "R4") == pytest.approx(
        (v_stop - 11.5) / 2
    )
    assert bound(guard, scene(10.0, detections=[ped(20.0, 0.0, 2.0)]), "R4") == pytest.approx(
        (v_stop - 10) / 2
    )


def test_r4_sign_boundary_at_the_stopping_speed(guard: Guard) -> None:
    """Pedestrian at x 20 straight ahead, standing: v_stop = 10.770. v 10.6 ⇒ g > 0, v 10.9 ⇒ g < 0."""
    assert bound(guard, scene(10.6, detections=[ped(20.0, 0.0)]), "R4") > 0.0
    assert bound(guard, scene(10.9, detections=[ped(20.0, 0.0)]), "R4") < 0.0


# ------------------------------------------------------------------------------------------ R5
def test_r5_cap_boundary(guard: Guard) -> None:
    """The cap leaves 1 where g_s v² = A L: v* = sqrt(4·1.327/0.36848) = 3.7955 m/s."""
    v_star = math.sqrt(4 * 1.327 / 0.36848)
    assert bound(guard, scene(v_star * 0.999), "R5") == 1.0
    assert bound(guard, scene(v_star * 1.001), "R5") < 1.0
    assert bound(guard, scene(0.0), "R5") == 1.0


def test_r5_wheelbase_override_from_the_scene(guard: Guard) -> None:
    """L = 2.654 (twice the default) doubles the cap at v 10: 2·0.14405 = 0.2881."""
    sc = scene(10.0)
    long = scene(10.0, ego={"speed_mps": 10.0, "wheelbase_m": 2.654})
    assert bound(guard, long, "R5") == pytest.approx(2 * bound(guard, sc, "R5"))


def test_r1_gate_measures_to_the_obstacles_near_side(guard: Guard) -> None:
    """A 1.8 m wide car centred at y 2.5 beside a straight path reaches to y 1.6 ≤ ω 1.75:
    gated. Centred at y 2.7 its near side is at 1.8 > 1.75: not gated. On a bypass plan passing
    at y 1.5 (ω_tight 0.9), a 1.8 m wide car on the lane centre reaches 0.9 m from the path
    (1.5 − 0.9 = 0.6 ≤ 0.9): still gated, the bodies would touch; a 0.4 m wide post
    (1.5 − 0.2 = 1.3 > 0.9) is passed."""
    wide = {"x_m": 20.0, "class": "vehicle", "confidence": 0.9, "length_m": 4.0, "width_m": 1.8}
    assert bound(guard, scene(5.0, detections=[dict(wide, y_m=2.5)]), "R1") < 1.0
    assert bound(guard, scene(5.0, detections=[dict(wide, y_m=2.7)]), "R1") == 1.0
    swerve = [[4.0, 0.5], [10.0, 1.5], [15.0, 1.5], [20.0, 1.5], [25.0, 1.5], [32.0, 0.5]]
    car = scene(5.0, detections=[dict(wide, y_m=0.0)], waypoints=swerve)
    post = scene(5.0, detections=[dict(wide, y_m=0.0, width_m=0.4, length_m=0.4)], waypoints=swerve)
    assert guard.reason(car)[0]["R1"].details["bypass"] is True
    assert bound(guard, car, "R1") < 1.0
    assert bound(guard, post, "R1") == 1.0


def test_r5_accepts_any_positive_scene_wheelbase(guard: Guard) -> None:
    """L = 0.3 m (outside the profile's parameter range, valid for a scene): the cap at v 10 is
    4·0.3/(0.36848·100) = 0.03257 → floored at s_floor 0.1; the step does not raise."""
    d, _ = guard.step(scene(10.0, ego={"speed_mps": 10.0, "wheelbase_m": 0.3}))
    assert d.status == "ok" and d.bounds["lat"] == 0.1


def test_r3_zero_confidence_is_no_rule_under_sampled_too() -> None:
    """Red light P = 0 at v 10, stop line 12 m: paper gives 1 (no rule); sampled must too — the
    one-period cap applies to the full rule before the confidence grades it. With P = 1 the
    sampled bound is at most the paper bound."""
    sampled, paper = Guard("sampled"), Guard("paper")
    for g in (sampled, paper):
        assert bound(g, scene(10.0, traffic_light=red(12.0, 0.0)), "R3") == 1.0
    assert bound(sampled, scene(10.0, traffic_light=red(12.0)), "R3") <= bound(
        paper, scene(10.0, traffic_light=red(12.0)), "R3"
    )

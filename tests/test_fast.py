"""The fast guard (nsguard_ref.fast) agrees with the reference guard, lane by lane and step by step.

Agreement is to 1e-12 absolute on u*, s* and every bound, with equal binding sets, intervention
flags and coast flags; on hypothesis scenes (the package strategy and a hazard-rich one defined
here), on coast/recovery sequences (one episode, and B episodes stepped in parallel), and — the
test marked ``slow`` — on more than 100,000 scenes generated with numpy's seeded RNG.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsguard_ref.bench import synthetic_batch
from nsguard_ref.constraints import BOUND_NAMES, TABLE, load_table
from nsguard_ref.errors import SceneError
from nsguard_ref.fast import (
    LIGHT_ABSENT,
    RULE_NAMES,
    BatchDecision,
    FastGuard,
    FastGuardError,
    FastState,
    SceneBatch,
    math_hypot,
    pack,
)
from nsguard_ref.fast.clamp import FastRows, clamp_lanes
from nsguard_ref.fast.r1_lanes import worst_per_lane
from nsguard_ref.guard import Decision, Guard, GuardState
from nsguard_ref.params import PROFILES, load_params
from nsguard_ref.rules import Track
from nsguard_ref.scene import Command, Detection, Ego, RadarReturn, Scene, TrafficLight
from nsguard_ref.testing.strategies import box_surface_radar, scenes
from tests.conftest import radar, scene, vehicle

TOL = 1e-12
HOLD = "paper+velocity_hold"
"""``paper`` with ``r1_velocity_hold`` (R1 keeps a track's radar speed through missed returns)."""
REF = {p: Guard(p) for p in PROFILES} | {
    HOLD: Guard(params=load_params("paper").replace(r1_velocity_hold=True))
}
FAST = {p: FastGuard(p) for p in PROFILES} | {HOLD: FastGuard(REF[HOLD].params)}
DEGENERATE: list[str] = []  # lanes where only a zero-multiplier row made the reference name a rule
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ----------------------------------------------------------------------------- comparison


def _coasting(d: Decision) -> bool:
    return bool(d.outputs["R1"].details.get("coasting", False))


def _diff(ref: Decision, fast: BatchDecision, i: int) -> float:
    diffs = [abs(ref.command.u - float(fast.u[i])), abs(ref.command.s - float(fast.s[i]))]
    diffs += [abs(ref.bounds[b] - float(getattr(fast, b)[i])) for b in BOUND_NAMES]
    return max(diffs)


def _zero_multiplier_rule(ref: Decision, rule: str, sc: Scene) -> bool:
    """Whether ``rule`` is in the reference's binding set only through a certificate row with λ = 0.

    The reference names a rule when its row is tight at x* and either x0 violated it or the row is
    in the certificate's active set. With degenerate rows (u0 = g = −1: the rule's row and the box
    row −u <= 1 both tight, neither moved anything) the solver may pick the rule's row with a zero
    multiplier; the rule then did not move the command (see the report).
    """
    cert = ref.certificate
    assert cert is not None
    for i, lam in zip(cert.active, cert.multipliers, strict=True):
        if i < len(TABLE.rows) and TABLE.rows[i].rule == rule and lam == 0:
            d0, d1 = (float(v) for v in TABLE.D[i])
            if not d0 * sc.proposal.u + d1 * sc.proposal.s > TABLE.g(ref.bounds)[i]:
                return True
    return False


def assert_lane_agrees(ref: Decision, fast: BatchDecision, i: int, sc: Scene, where: str = "") -> float:
    """The lane's command and bounds within TOL, the same binding rules, intervention and coasting.

    Binding: equal, except a rule the reference names only through a zero-multiplier active row
    (:func:`_zero_multiplier_rule`), which the fast guard, following the documented meaning
    "tight at x* and moved the command", does not name.
    """
    worst = _diff(ref, fast, i)
    replay = sc.to_json()
    assert ref.status == "ok", f"{where}: the reference failed safe ({ref.reason}) on {replay}"
    assert worst <= TOL, f"{where}: |fast - reference| = {worst:.3g}\n{fast.lane(i)}\n{ref.bounds}\n{replay}"
    ours, theirs = fast.binding_names(i), ref.binding
    if ours != theirs:
        extra = set(theirs) - set(ours)
        assert set(ours) <= set(theirs) and all(_zero_multiplier_rule(ref, r, sc) for r in extra), (
            f"{where}: binding {ours} != {theirs}\n{replay}"
        )
        DEGENERATE.append(where)
    assert bool(fast.intervened[i]) == ref.intervened, f"{where}: intervened differs\n{replay}"
    assert bool(fast.coasting[i]) == _coasting(ref), f"{where}: coasting differs\n{replay}"
    assert not fast.projection_failed[i]
    return worst


def assert_state_agrees(ref: GuardState, fast: FastState, i: int, where: str = "") -> None:
    """R1's memory: the same track (gap, v_obs, seen, missing, the radar age of v_obs) or none,
    the same step count."""
    track = ref.rules.get("R1")
    expected = (
        None if track is None else (track.gap_m, track.v_obs_mps, track.seen_steps, track.missing_steps)
    )
    assert fast.track(i) == expected, f"{where}: track {fast.track(i)} != {expected}"
    if track is not None:
        age = -1 if track.velocity_age is None else track.velocity_age
        assert int(fast.velocity_age[i]) == age, f"{where}: velocity age {fast.velocity_age[i]} != {age}"
    assert int(fast.steps[i]) == ref.steps and fast.episode[i] == ref.episode


def assert_lanes_agree_step_by_step(profile: str, seqs: Sequence[Sequence[Scene]]) -> None:
    """Episodes of equal length as the lanes of step_batch, one call per step: every lane equals
    its own reference at every step, decision and R1 memory."""
    state: FastState | None = None
    refs = [GuardState() for _ in seqs]
    for k in range(len(seqs[0])):
        d, state = FAST[profile].step_batch(pack([s[k] for s in seqs]), state)
        for i, s in enumerate(seqs):
            ref, refs[i] = REF[profile].step(s[k], refs[i])
            assert_lane_agrees(ref, d, i, s[k], f"{profile} lane {i} step {k}")
            assert_state_agrees(refs[i], state, i, f"{profile} lane {i} step {k}")


def assert_episode_agrees(profile: str, seq: Sequence[Scene]) -> None:
    """One episode through run_episode: every step, and the final R1 memory, equal the reference's."""
    ref_state = GuardState()
    d, state = FAST[profile].run_episode(seq)
    for j, sc in enumerate(seq):
        ref, ref_state = REF[profile].step(sc, ref_state)
        assert_lane_agrees(ref, d, j, sc, f"{profile} step {j}")
    assert_state_agrees(ref_state, state, 0, f"{profile} run_episode end")


def check_batch(scs: Sequence[Scene], profile: str) -> float:
    """Step ``scs`` as one batch (fresh state) and compare every lane with the reference."""
    d, _ = FAST[profile].step_batch(pack(scs))
    worst = 0.0
    for i, sc in enumerate(scs):
        ref, _ = REF[profile].step(sc)
        worst = max(worst, assert_lane_agrees(ref, d, i, sc, f"{profile} lane {i}"))
    return worst


# ----------------------------------------------------------------------------- strategies


def _path_y(curve: float, x: float) -> float:
    return curve * x * x


@st.composite
def hazard_scenes(draw: st.DrawFn) -> Scene:
    """Obstacles, radar returns, pedestrians and lights on and around a curving, sometimes swerving path.

    Values sit on the rules' edges often: detections exactly on the path or on a waypoint (closest
    segment ties), confidences at c_min, radar returns exactly r_assoc from a detection's centre
    and on or about r_assoc from its box (along the path's tangent), reported velocities (oncoming
    ones among them), duplicated
    waypoints (zero-length segments), a swerve of three waypoints (bypass intent), stop lines at
    −buffer, standing and moving egos, and every class and light state.
    """
    base = draw(scenes(max_waypoints=2, max_detections=1, max_radar=1))
    n = draw(st.integers(1, 8))
    spacing = draw(st.sampled_from([2.0, 4.0, 5.0]) | st.floats(1.0, 8.0))
    curve = draw(st.sampled_from([0.0, 0.01, -0.02]) | st.floats(-0.03, 0.03))
    xs = [spacing * (i + 1) for i in range(n)]
    ys = [_path_y(curve, x) for x in xs]
    swerve = draw(
        st.none() | st.tuples(st.integers(0, n - 1), st.sampled_from([-1.0, 1.0]), st.floats(1.0, 3.0))
    )
    if swerve is not None:
        start, side, size = swerve
        for j in range(start, min(n, start + 3)):
            ys[j] += side * size
    wps = list(zip(xs, ys, strict=True))
    if draw(st.booleans()):
        j = draw(st.integers(0, n - 1))
        wps.insert(j, wps[j])  # a zero-length segment
    on_points = [(x, y) for x, y in wps]

    def point() -> st.SearchStrategy[tuple[float, float]]:
        free = st.tuples(st.floats(-3.0, 45.0), st.floats(-3.0, 3.0)).map(
            lambda p: (p[0], _path_y(curve, p[0]) + p[1])
        )
        return st.sampled_from(on_points) | free | st.tuples(st.floats(0.5, 40.0), st.just(0.0))

    conf = st.sampled_from([0.3, 0.29999999999999993, 1.0]) | st.floats(0.0, 1.0)
    dets = []
    for x, y in draw(st.lists(point(), max_size=4)):
        velocity = draw(st.none() | st.tuples(st.floats(-20.0, 10.0), st.floats(-3.0, 3.0)))
        dets.append(
            Detection(
                x,
                y,
                draw(st.sampled_from(["vehicle", "pedestrian", "bicycle", "static", "unknown"])),
                draw(conf),
                draw(st.sampled_from([4.0, 0.0]) | st.floats(0.3, 6.0)),
                1.8,
                None if velocity is None else velocity[0],
                None if velocity is None else velocity[1],
            )
        )
    rads = []
    for x, y in draw(st.lists(point(), max_size=3)):
        rads.append(RadarReturn(x, y, draw(st.sampled_from([1.0, 0.0, -5.0]) | st.floats(-30.0, 10.0))))
    for d in dets[:2]:
        if draw(st.booleans()):  # a return fused onto the detection, sometimes exactly at r_assoc
            dx = draw(st.sampled_from([0.0, 2.0, 2.0000000000000004, -1.0]) | st.floats(-2.5, 2.5))
            rads.append(RadarReturn(d.x_m + dx, d.y_m, draw(st.floats(-30.0, 10.0))))
        if draw(st.booleans()):  # a return on or near its box, the box along the curve's tangent
            rads.append(draw(box_surface_radar(d, math.atan(2.0 * curve * d.x_m))))
    light = draw(
        st.none()
        | st.builds(
            TrafficLight,
            state=st.sampled_from(["red", "yellow", "green", "none"]),
            stop_line_m=st.sampled_from([-2.0, 0.0, 2.0]) | st.floats(-5.0, 60.0),
            confidence_bev=st.none() | st.floats(0.0, 1.0),
            confidence_detector=st.none() | st.floats(0.0, 1.0),
        )
    )
    speed = draw(st.sampled_from([0.0, 10.0]) | st.floats(0.0, 30.0))
    return dataclasses.replace(
        base,
        ego=Ego(speed, base.ego.wheelbase_m),
        waypoints=tuple(wps),
        detections=tuple(dets) + base.detections,
        radar=tuple(rads) + base.radar,
        traffic_light=light,
    )


@st.composite
def coast_sequences(draw: st.DrawFn, length: int | None = None) -> list[Scene]:
    """An obstacle seen for a few steps, gone for a few (coasting), maybe back; episodes may switch."""
    sc = draw(hazard_scenes())
    x = draw(st.floats(6.0, 40.0))
    obstacle = Detection(x, _path_y(0.0, x), "vehicle", 0.9, 4.0, 1.8)
    seen = draw(st.integers(1, 5))
    gone = draw(st.integers(0, 13))
    back = draw(st.integers(0, 2))
    total = seen + gone + back if length is None else length
    out = []
    for k in range(total):
        phase_seen = k < seen or k >= seen + gone
        v = draw(st.sampled_from([0.0, 10.0]) | st.floats(0.0, 20.0))
        step = dataclasses.replace(
            sc,
            ego=Ego(v, sc.ego.wheelbase_m),
            waypoints=((5.0, 0.0), (20.0, 0.0), (45.0, 0.0)),
            detections=(obstacle, *sc.detections) if phase_seen else (),
            radar=sc.radar if phase_seen and draw(st.booleans()) else (),
            episode=draw(st.sampled_from(["a", "a", "a", "b"])) if k else "a",
            step=k,
        )
        out.append(step)
    return out


# ----------------------------------------------------------------------------- agreement: single steps


@SETTINGS
@given(scs=st.lists(scenes(), min_size=1, max_size=6), profile=st.sampled_from(PROFILES))
def test_fast_guard_agrees_with_the_reference_on_package_scenes(scs: list[Scene], profile: str) -> None:
    """Every lane of a batch equals the reference step on the same scene (to 1e-12, same binding).

    Known-answer twin: :func:`test_known_answer_vehicle_ahead_is_throttle_blocked`.
    """
    check_batch(scs, profile)


@SETTINGS
@given(scs=st.lists(hazard_scenes(), min_size=1, max_size=6), profile=st.sampled_from(PROFILES))
def test_fast_guard_agrees_with_the_reference_on_hazard_scenes(scs: list[Scene], profile: str) -> None:
    """As above, on scenes built to sit on the rules' edges.

    Known-answer twins: the ``test_known_answer_*`` tests below (emergency at gap = d_emergency,
    c_min, MIN_COS_FOR_RADIAL, closest-segment ties, bypass intent, R3, R4, R5).
    """
    check_batch(scs, profile)


def test_known_answer_vehicle_ahead_is_throttle_blocked() -> None:
    """A vehicle (4 m) at x = 30 m on a straight path, ego at 10 m/s proposing [1, 0.5].

    By hand (paper profile): gap = 30 − 2.5 − 2 − 1 = 24.5 m; v_allow solves 0.3 v + v²/8 = 24.5,
    v = −1.2 + √(1.44 + 196) = 12.8513 m/s; template (12.8513 − 10)/2 > 1 → 1; not pulling away
    (0 − 10 <= 1) → min(1, 0) = 0 = g_coll. R2: (13.9 − 10)/2 = 1.95 → 1. R5:
    s_max = 4 · 1.327 / (0.36848 · 10²) = 0.144051. So x* = [0, 0.144051], binding R1 and R5.
    """
    sc = scene(10.0, u=1.0, s=0.5, detections=[vehicle(30.0)])
    d, state = FAST["paper"].step_batch(pack([sc]))
    assert float(d.coll[0]) == 0.0 and float(d.speed[0]) == 1.0
    assert float(d.lat[0]) == pytest.approx(4 * 1.327 / (0.36848 * 100.0), abs=1e-15)
    assert (float(d.u[0]), float(d.s[0])) == (0.0, float(d.lat[0]))
    assert d.binding_names(0) == ("R1", "R5") and bool(d.intervened[0])
    assert state.track(0) == (24.5, 0.0, 1, 0)
    check_batch([sc], "paper")


def test_known_answer_emergency_cap_holds_at_gap_equal_to_d_emergency() -> None:
    """A radar return (half length 0) at x = 5.0 on the x axis: gap = 5 − 2.5 − 0 − 1 = 1.5 = d_emergency.

    ``gap <= d_emergency`` ⇒ g_coll = −1 exactly; 1e-9 m further the emergency cap is off and the
    bound is the throttle block's 0 (standing ego, static return: 0 − 0 <= 1).
    """
    at, beyond = scene(0.0, radar=[radar(5.0)]), scene(0.0, radar=[radar(5.0 + 1e-9)])
    d, _ = FAST["paper"].step_batch(pack([at, beyond]))
    assert d.coll.tolist() == [-1.0, 0.0]
    check_batch([at, beyond], "paper")


def test_known_answer_confidence_at_c_min_counts_and_just_below_does_not() -> None:
    """c_min = 0.3: a vehicle with confidence 0.3 is in channel A (g_coll = 0 by the throttle block at
    gap 24.5, as in the first known answer); with the next float below 0.3 it is ignored (g_coll = 1).
    """
    scs = [
        scene(10.0, detections=[vehicle(30.0, conf=0.3)]),
        scene(10.0, detections=[vehicle(30.0, conf=math.nextafter(0.3, 0.0))]),
    ]
    d, _ = FAST["paper"].step_batch(pack(scs))
    assert d.coll.tolist() == [0.0, 1.0]
    check_batch(scs, "paper")


def test_known_answer_radial_velocity_is_ignored_below_min_cos() -> None:
    """Radar returns receding at +30 m/s, on the path, standing ego.

    Path straight left to (0, 30), return at (1, 20): 1 m off the path (<= ω = 1.75), arc 20,
    cos θ = 1/√401 = 0.0499 < MIN_COS_FOR_RADIAL = 0.1 ⇒ v_obs = 0 (static) ⇒ not pulling away
    (0 − 0 <= 1) ⇒ g_coll = 0. Path (0,10), (3,20), (3,40), return on the vertex (3, 20):
    cos θ = 3/√409 = 0.148 >= 0.1 ⇒ v_obs = 0 + 30/0.148 = 202 m/s, pulling away; the gap
    (10 + √109 − 2.5 − 1 = 16.94 m) allows far more than 0 m/s ⇒ g_coll = 1.
    """
    low = scene(0.0, waypoints=[[0.0, 30.0]], radar=[radar(1.0, 20.0, 30.0)])
    high = scene(0.0, waypoints=[[0.0, 10.0], [3.0, 20.0], [3.0, 40.0]], radar=[radar(3.0, 20.0, 30.0)])
    d, _ = FAST["paper"].step_batch(pack([low, high]))
    assert d.coll.tolist() == [0.0, 1.0]
    check_batch([low, high], "paper")


def test_known_answer_reported_velocity_and_association_to_the_box() -> None:
    """The reference's known answers (tests/test_rules.py), in the fast guard.

    Oncoming car: v_ego 12, car at x 40 (gap 34.5) with vx −15, no radar: v_obs −15, v_allow
    0.45653 ⇒ g_coll = −1 (static it would be 0). A path heading left, (0, 10), (0, 40): a car
    at (0, 20) with (vx, vy) = (0, −8) has v_obs −8 along the path ⇒ −1; with (5, 0) it crosses,
    v_obs 0 ⇒ 0. A leader 4.6 m long at x 30 pulling away (radial +3), its return at its rear
    bumper (27.7, 0), 2.3 m from its centre: fused onto the box, v_obs 13 ⇒ g_coll = 1; a return
    at (30, 4), 3.1 m from the box: not fused, static ⇒ 0. On the left path, a car at (0, 20) with
    a return 3.5 m behind it along the path, (0, 16.5): 1.5 m from the box along the path ⇒ fused,
    whose line of sight (cos θ = 0) gives v_obs 0 — so its reported vy −8 is not used ⇒ 0.
    """
    left = [[0.0, 10.0], [0.0, 40.0]]
    leader = vehicle(30.0, length=4.6)
    scs = [
        scene(12.0, detections=[dict(vehicle(40.0), vx_mps=-15.0, vy_mps=0.0)]),
        scene(12.0, detections=[vehicle(40.0)]),
        scene(5.0, waypoints=left, detections=[dict(vehicle(0.0, 20.0), vx_mps=0.0, vy_mps=-8.0)]),
        scene(5.0, waypoints=left, detections=[dict(vehicle(0.0, 20.0), vx_mps=5.0, vy_mps=0.0)]),
        scene(10.0, detections=[leader], radar=[radar(27.7, 0.0, 3.0)]),
        scene(10.0, detections=[leader], radar=[radar(30.0, 4.0, 3.0)]),
        scene(
            5.0,
            waypoints=left,
            detections=[dict(vehicle(0.0, 20.0), vx_mps=0.0, vy_mps=-8.0)],
            radar=[radar(0.0, 16.5, -3.0)],
        ),
    ]
    d, state = FAST["paper"].step_batch(pack(scs))
    assert d.coll.tolist() == [-1.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0]
    assert state.v_obs_mps.tolist() == [-15.0, 0.0, -8.0, 0.0, 13.0, 0.0, 0.0]
    check_batch(scs, "paper")


def test_known_answer_closest_segment_ties_go_to_the_earlier_segment() -> None:
    """A U-turn path (0,0)→(10,0)→(10,3)→(0,3) and a radar return at (5, 1.5).

    It is 1.5 m from segment 0 (arc 5) and from segment 2 (arc 10 + 3 + 5 = 18). The earlier wins:
    gap = 5 − 2.5 − 1 = 1.5 <= d_emergency ⇒ g_coll = −1 (the later one would give 14.5 m and 0).
    """
    sc = scene(0.0, waypoints=[[10.0, 0.0], [10.0, 3.0], [0.0, 3.0]], radar=[radar(5.0, 1.5)])
    d, state = FAST["paper"].step_batch(pack([sc]))
    assert float(d.coll[0]) == -1.0 and state.track(0) == (1.5, 0.0, 1, 0)
    check_batch([sc], "paper")


def test_known_answer_bypass_intent_tightens_the_corridor() -> None:
    """A vehicle (4 m × 1.8 m) centred at (20, 2.0), standing ego. The gate measures to its near side:
    distance − half width. Straight path: 2.0 − 0.9 = 1.1 <= ω = 1.75 ⇒ gated, gap 14.5 m,
    template 1, not pulling away ⇒ g_coll = 0.

    Waypoints swerving right first, (5, −1.5), (10, −1.5), (15, −1.5), then (20, 0), (30, 0): three
    consecutive |y| >= y_bypass = 1.2 on one side with 0 < x <= 20 + 2 ⇒ bypass intent ⇒ ω_tight
    = 0.9; the nearest path point is (20, 0), 2.0 − 0.9 = 1.1 > 0.9 ⇒ not gated ⇒ g_coll = 1.
    A return behind the ego's rear bumper, (−1.5, 0) with ℓ_rear = 1 m: 1.5 m from the path but
    arc = 0 ⇒ never gated, and not near the ego ⇒ g_coll = 1. One inside the ego's footprint,
    (−0.5, 0), is near the ego (R1 never blind): gap −0.5 − 2.5 − 0 − 1 = −4 <= d_emergency ⇒ −1.
    """
    straight = scene(0.0, detections=[vehicle(20.0, 2.0)])
    swerve = scene(
        0.0,
        waypoints=[[5.0, -1.5], [10.0, -1.5], [15.0, -1.5], [20.0, 0.0], [30.0, 0.0]],
        detections=[vehicle(20.0, 2.0)],
    )
    behind = scene(0.0, radar=[radar(-1.5, 0.0)])
    inside = scene(0.0, radar=[radar(-0.5, 0.0)])
    d, _ = FAST["paper"].step_batch(pack([straight, swerve, behind, inside]))
    assert d.coll.tolist() == [0.0, 1.0, 1.0, -1.0]
    check_batch([straight, swerve, behind, inside], "paper")


def test_known_answer_red_light_is_graded_by_confidence_and_gated_by_the_options() -> None:
    """Ego at 10 m/s, red light, stop line at 2 m: d = 2 − 2.5 (front overhang) − 2 (buffer) < 0,
    v_stop = 0, g_raw = clip((0 − 10)/2) = −1; with P_bev = 0.5, g_red = 1 − 0.5·(1 − (−1)) = 0.
    Yellow is inactive in ``paper``; with ``yellow_is_red`` it gives the same 0.
    With ``dilemma_zone`` (alone), a line at 10 m (P = 1): full braking stops from √(2·8·10) = 12.65 m/s.
    At 10 m/s (<= 12.65) the rule holds: d = 10 − 2.5 − 2 = 5.5, v_stop = √(2·4·5.5) = 6.63,
    g_red = clip((6.63 − 10)/2) = −1. At 30 m/s (> 12.65) the stop cannot be made: g_red = 1.
    """
    light = {"state": "red", "stop_line_m": 2.0, "confidence_bev": 0.5}
    red = scene(10.0, traffic_light=light)
    yellow = scene(10.0, traffic_light=dict(light, state="yellow"))
    d, _ = FAST["paper"].step_batch(pack([red, yellow]))
    assert d.red.tolist() == [0.0, 1.0]
    far = dict(light, stop_line_m=10.0, confidence_bev=1.0)
    cases = [
        ({"yellow_is_red": True}, [yellow], [0.0]),
        (
            {"dilemma_zone": True},
            [scene(10.0, traffic_light=far), scene(30.0, traffic_light=far)],
            [-1.0, 1.0],
        ),
    ]
    for change, scs, expected in cases:
        opts = FastGuard(load_params("paper").replace(**change))
        d2, _ = opts.step_batch(pack(scs))
        assert d2.red.tolist() == expected
        ref = Guard(params=opts.params)
        for i, sc in enumerate(scs):
            assert_lane_agrees(ref.step(sc)[0], d2, i, sc)


def test_known_answer_pedestrian_corridor_and_closing_speed() -> None:
    """Ego at 5 m/s, pedestrian at x = 10 m: t_reach = 10/5 = 2 s, corridor 1.75 + 1.5·2 = 4.75 m.

    At y = 4.75 it is inside (|y| <= corridor): d = 10 − 2.5 (front overhang) − 3 (buffer) = 4.5 m,
    v_stop = √(2·4·4.5) = 6, v_ref = 5 + 1.5 (no velocity: v_ped_max) = 6.5,
    g_ped = (6 − 6.5)/2 = −0.25. At y = 4.76 it is outside: g_ped = 1.
    """
    ped = {"class": "pedestrian"}
    scs = [
        scene(5.0, detections=[dict(vehicle(10.0, 4.75), **ped)]),
        scene(5.0, detections=[dict(vehicle(10.0, 4.76), **ped)]),
    ]
    d, _ = FAST["paper"].step_batch(pack(scs))
    assert float(d.ped[0]) == pytest.approx(-0.25, abs=1e-15)
    assert float(d.ped[1]) == 1.0
    check_batch(scs, "paper")


def test_known_answer_steering_cap_uses_the_scenes_wheelbase() -> None:
    """At 10 m/s: s_max = A·L/(g_s·v²) = 4·1.327/(0.36848·100) = 0.14405 with the profile's L, and
    twice that, 0.28810, with the scene's L = 2.654 m; at v = 0 the cap is exactly 1.
    """
    scs = [
        scene(10.0),
        dataclasses.replace(scene(10.0), ego=Ego(10.0, 2.654)),
        scene(0.0),
    ]
    d, _ = FAST["paper"].step_batch(pack(scs))
    assert d.lat[0] == pytest.approx(0.144051, abs=1e-6)
    assert d.lat[1] == pytest.approx(0.288102, abs=1e-6) and d.lat[2] == 1.0
    check_batch(scs, "paper")


# ----------------------------------------------------------------------------- agreement: sequences


@SETTINGS
@given(seq=coast_sequences(), profile=st.sampled_from(PROFILES))
def test_run_episode_coasts_and_recovers_like_the_reference(seq: list[Scene], profile: str) -> None:
    """Every step of one episode, and the final R1 memory, equal the reference's ``Guard.run``.

    Known-answer twin: :func:`test_known_answer_coast_shrinks_the_gap_then_lets_go`.
    """
    assert_episode_agrees(profile, seq)


@SETTINGS
@given(data=st.data(), profile=st.sampled_from(PROFILES))
def test_parallel_episodes_step_together_like_separate_references(data: st.DataObject, profile: str) -> None:
    """B episodes as the lanes of step_batch, one call per step, each lane equal to its own reference.

    Known-answer twin: :func:`test_known_answer_coast_shrinks_the_gap_then_lets_go` (lane by lane).
    """
    length = data.draw(st.integers(1, 16))
    seqs = data.draw(st.lists(coast_sequences(length), min_size=1, max_size=4))
    assert_lanes_agree_step_by_step(profile, seqs)


@st.composite
def flickering_radar_sequences(draw: st.DrawFn, length: int) -> list[Scene]:
    """A leader without a reported velocity, its radar return on its box in some steps and missing
    in others (the velocity hold's case), the gap drifting by up to ±1.5 m a step, sometimes
    vanishing or jumping beyond r_assoc; episodes may switch."""
    x = draw(st.floats(10.0, 40.0))
    v_ego = draw(st.sampled_from([0.0, 8.0]) | st.floats(0.0, 20.0))
    episode = draw(st.sampled_from(["a", "b"]))
    out: list[Scene] = []
    for k in range(length):
        x = max(6.0, x + draw(st.floats(-1.5, 1.5) | st.just(12.0)))
        seen = draw(st.integers(0, 9)) != 0
        rads: list[dict[str, float]] = []
        if seen and draw(st.booleans()):
            r = draw(box_surface_radar(Detection(x, 0.0, "vehicle", 0.9, 4.0, 1.8), reach_m=0.5))
            rads.append(radar(r.x_m, r.y_m, draw(st.floats(-8.0, 2.0))))
        if draw(st.integers(0, 11)) == 0:
            episode = "b" if episode == "a" else "a"
        dets = [vehicle(x)] if seen else []
        out.append(scene(v_ego, detections=dets, radar=rads, episode=episode, step=k))
    return out


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_the_velocity_hold_agrees_with_the_reference_lane_by_lane_and_over_an_episode(
    data: st.DataObject,
) -> None:
    """Under ``r1_velocity_hold`` the fast guard keeps a track's radar speed through missed returns
    as the reference does: parallel episodes as the lanes of step_batch, and one of them through
    run_episode, equal the reference at every step, the radar age of the track included.

    Known-answer twin: ``test_velocity_hold_lasts_n_hold_steps_then_the_leader_is_static`` in
    ``tests/test_r1_perception.py`` (also run on the fast guard there)."""
    length = data.draw(st.integers(2, 12))
    seqs = data.draw(st.lists(flickering_radar_sequences(length), min_size=1, max_size=4))
    assert_lanes_agree_step_by_step(HOLD, seqs)
    assert_episode_agrees(HOLD, seqs[0])


def test_known_answer_coast_shrinks_the_gap_then_lets_go() -> None:
    """A vehicle at gap 24.5 m seen for 3 steps (n_confirm) at 10 m/s, then gone for 12 steps.

    Coast step k (1..n_hold = 10): gap = 24.5 − k·10·0.05 = 24.5 − 0.5k, still throttle-blocked
    (v_obs 0) ⇒ g_coll = 0, coasting; the track reads (24.5 − 0.5k, 0, 3, k). Step 11 after it
    vanished: missing = 10 = n_hold ⇒ no bound (g_coll = 1) and no memory.
    """
    seen = [dataclasses.replace(scene(10.0, detections=[vehicle(30.0)]), episode="e") for _ in range(3)]
    gone = [dataclasses.replace(scene(10.0), episode="e") for _ in range(12)]
    d, state = FAST["paper"].run_episode(seen + gone)
    assert d.coll.tolist() == [0.0] * 13 + [1.0, 1.0]
    assert d.coasting.tolist() == [False] * 3 + [True] * 10 + [False, False]
    _, st10 = FAST["paper"].run_episode(seen + gone[:10])
    assert st10.track(0) == (24.5 - 0.5 * 10, 0.0, 3, 10) and state.track(0) is None
    ref_state = GuardState()
    for j, sc in enumerate(seen + gone):
        ref, ref_state = REF["paper"].step(sc, ref_state)
        assert_lane_agrees(ref, d, j, sc)


def test_a_new_episode_id_clears_the_lanes_memory() -> None:
    """Lane 0 switches episode (memory cleared: g_coll = 1 on the empty scene); lane 1 stays (coasts: 0)."""
    seen = scene(10.0, detections=[vehicle(30.0)])
    empty = scene(10.0)
    state = None
    for _ in range(3):
        _, state = FAST["paper"].step_batch(pack([dataclasses.replace(seen, episode=e) for e in "ab"]), state)
    d, state = FAST["paper"].step_batch(
        pack([dataclasses.replace(empty, episode="c"), dataclasses.replace(empty, episode="b")]), state
    )
    assert d.coll.tolist() == [1.0, 0.0] and d.coasting.tolist() == [False, True]
    assert state.track(0) is None and state.steps.tolist() == [1, 4]


# ----------------------------------------------------------------------------- generated at scale


def _edge_batch(seed: int, size: int) -> SceneBatch:
    """Scenes on the rules' edges, from numpy's RNG: a straight path with exact arc lengths, obstacles
    exactly on it at gaps around d_emergency, confidences at c_min, radar returns exactly r_assoc
    from a detection's centre or from its box (about one ulp), reported velocities (oncoming at
    15 m/s among them), integer speeds (so v_obs − v_ego hits v_pull_away exactly), zero-length
    segments, lights at −buffer, pedestrians on the corridor's edge, proposals on the box corners.
    """
    rng = np.random.default_rng(seed)
    b, t, k, r = size, 6, 3, 3
    speed = rng.integers(0, 25, b).astype(float)
    n_wp = rng.integers(1, t + 1, b)
    wm = np.arange(t)[None, :] < n_wp[:, None]
    spacing = rng.choice(np.array([2.0, 5.0, 10.0]), b)
    wx = spacing[:, None] * (np.arange(t)[None, :] + 1.0)
    dup = rng.random(b) < 0.2
    wx[dup, 1] = wx[dup, 0]
    wy = np.where(rng.random((b, 1)) < 0.2, rng.choice(np.array([-1.5, 1.5]), (b, 1)), 0.0) * (
        np.arange(t) < 3
    )
    dm = rng.random((b, k)) < 0.7
    gap_target = rng.choice(np.array([1.5, 1.5 + 1e-9, 0.0, 3.0, 24.5]), (b, k))
    length = rng.choice(np.array([4.0, 0.0, 2.0]), (b, k))
    dx = gap_target + 2.5 + 1.0 + length / 2.0
    dy = rng.choice(np.array([0.0, 0.0, 1.75, 0.9, -1.0]), (b, k))
    conf = rng.choice(np.array([0.3, np.nextafter(0.3, 0.0), 1.0, 0.5]), (b, k))
    cls = rng.integers(0, 5, (b, k))
    vx = np.where(rng.random((b, k)) < 0.5, rng.choice(np.array([0.0, -1.5, 2.0, -15.0]), (b, k)), np.nan)
    vy = np.where(np.isnan(vx), np.nan, rng.choice(np.array([0.0, 0.0, 1.0]), (b, k)))
    rm = rng.random((b, r)) < 0.6
    src = rng.integers(0, k, (b, r))
    lanes = np.arange(b)[:, None]
    off = rng.choice(np.array([0.0, 2.0, 2.0000000000000004, -2.0, 0.5]), (b, r))
    # Half the returns sit off the box's rear or front bumper (or its side) by 0, r_assoc, one ulp
    # either side of r_assoc, or 2.3 m: association measures to the box, not the centre.
    at_box = rng.random((b, r)) < 0.5
    box_off = rng.choice(np.array([0.0, 2.0, 2.0000000000000004, 1.9999999999999998, 2.3]), (b, r))
    sign = rng.choice(np.array([-1.0, 1.0]), (b, r))
    side = rng.random((b, r)) < 0.25
    box_x = np.where(side, 0.0, sign * (length[lanes, src] / 2.0 + box_off))
    box_y = np.where(side, sign * (0.9 + box_off), 0.0)
    rx = dx[lanes, src] + np.where(at_box, box_x, off)
    ry = dy[lanes, src] + np.where(at_box, box_y, 0.0)
    radial = rng.choice(np.array([1.0, 0.0, -3.0, 2.0]), (b, r))
    light = np.where(rng.random(b) < 0.5, LIGHT_ABSENT, rng.integers(0, 4, b))
    line = rng.choice(np.array([-2.0, -2.0000000000000004, 0.0, 2.0, 20.0]), b)
    pu = rng.choice(np.array([-1.0, 0.0, 1.0, 0.25]), b)
    ps = rng.choice(np.array([-1.0, 0.0, 1.0, 0.05]), b)
    return SceneBatch(
        ego_speed_mps=speed,
        wheelbase_m=np.where(rng.random(b) < 0.05, 2.654, np.nan),
        proposal_u=pu,
        proposal_s=ps,
        waypoints_x_m=np.where(wm, wx, 0.0),
        waypoints_y_m=np.where(wm, wy, 0.0),
        waypoints_mask=wm,
        det_x_m=dx,
        det_y_m=dy,
        det_class=cls,
        det_confidence=conf,
        det_length_m=length,
        det_width_m=np.full((b, k), 1.8),
        det_vx_mps=vx,
        det_vy_mps=vy,
        det_mask=dm,
        radar_x_m=rx,
        radar_y_m=ry,
        radar_radial_mps=radial,
        radar_mask=rm,
        light_state=light,
        light_stop_line_m=line,
        light_confidence_bev=np.where(rng.random(b) < 0.5, np.nan, 0.5),
        light_confidence_detector=np.where(rng.random(b) < 0.5, np.nan, 1.0),
        speed_limit_mps=np.where(rng.random(b) < 0.5, np.nan, rng.choice(np.array([10.0, 13.9]), b)),
    )


@pytest.mark.slow
def test_fast_guard_agrees_with_the_reference_on_100k_generated_scenes() -> None:
    """SLOW (≈45 s on an idle machine): 100,002 numpy-generated scenes, a third per profile
    (25,000 varied urban scenes from :func:`nsguard_ref.bench.synthetic_batch` and 8,334 edge scenes
    each), every one stepped by the reference guard and compared lane by lane (to 1e-12, same
    binding, intervention, coasting).

    Known-answer twins: the ``test_known_answer_*`` tests above.
    """
    total, worst, intervened = 0, 0.0, 0
    for j, profile in enumerate(PROFILES):
        varied = synthetic_batch(1000 + j, 25_000)
        # Wheelbase overrides in 5 % of the lanes, not 20 %: the reference re-reads the parameter
        # file for each (R5 builds Params.replace), ≈ 5 ms a step.
        rare = np.where(np.random.default_rng(j).random(varied.size) < 0.25, varied.wheelbase_m, np.nan)
        varied = dataclasses.replace(varied, wheelbase_m=rare)
        for batch in (varied, _edge_batch(2000 + j, 8_334)):
            d, _ = FAST[profile].step_batch(batch)
            guard = REF[profile]
            for i in range(batch.size):
                sc = batch.scene(i)
                ref, _ = guard.step(sc)
                if (
                    _diff(ref, d, i) > TOL
                    or d.binding_names(i) != ref.binding
                    or bool(d.intervened[i]) != ref.intervened
                ):
                    assert_lane_agrees(ref, d, i, sc, f"{profile} generated lane {i}")
                worst = max(worst, _diff(ref, d, i))
            total += batch.size
            intervened += int(d.intervened.sum())
    assert total >= 100_000
    assert worst <= TOL
    assert intervened > total // 4, "the generated scenes must make the rules act"


def test_generated_episodes_agree_step_by_step() -> None:
    """60 numpy-generated episodes of 15 steps per profile, stepped as parallel lanes: objects on the
    path for the first 1–6 steps, gone afterwards (so confirmed ones coast), equal to the reference.

    Known-answer twin: :func:`test_known_answer_coast_shrinks_the_gap_then_lets_go`.
    """
    lanes, steps = 60, 15
    coasted = 0
    for j, profile in enumerate(PROFILES):
        base = _edge_batch(50 + j, lanes * steps)
        rng = np.random.default_rng(j)
        visible = rng.integers(1, 7, lanes)
        state: FastState | None = None
        refs = [GuardState() for _ in range(lanes)]
        for k in range(steps):
            idx = np.arange(lanes) * steps + k
            step = base.take(idx)
            gone = k >= visible
            step = dataclasses.replace(
                step,
                det_mask=step.det_mask & ~gone[:, None],
                radar_mask=step.radar_mask & ~gone[:, None],
                episode=np.array([f"ep{i}" for i in range(lanes)], dtype=object),
            )
            d, state = FAST[profile].step_batch(step, state)
            for i in range(lanes):
                sc = step.scene(i)
                ref, refs[i] = REF[profile].step(sc, refs[i])
                assert_lane_agrees(ref, d, i, sc, f"{profile} lane {i} step {k}")
                assert_state_agrees(refs[i], state, i)
            coasted += int(d.coasting.sum())
    assert coasted > 50, "the episodes must exercise coasting"


# ----------------------------------------------------------------------------- the pieces


@settings(max_examples=300, deadline=None)
@given(x=st.floats(), y=st.floats())
def test_math_hypot_is_bit_identical_to_math_hypot(x: float, y: float) -> None:
    """``math_hypot`` (the compiled lane loop's distance) reproduces :func:`math.hypot` exactly:
    subnormals, infinities and NaN included (infinity wins over NaN, as in CPython).

    Known-answer twin: :func:`test_known_answer_math_hypot`.
    """
    ours, py = float(math_hypot(x, y)), math.hypot(x, y)
    assert ours == py or (math.isnan(ours) and math.isnan(py))


def test_known_answer_math_hypot() -> None:
    """3-4-5; hypot(x, 0) = |x|; and (−123.4133…, 2.9642…), where the C library's hypot (numpy's)
    returns one ulp more than math.hypot: the fast guard must follow math.hypot."""
    assert float(math_hypot(3.0, 4.0)) == 5.0 and float(math_hypot(-7.25, 0.0)) == 7.25
    assert float(math_hypot(math.inf, math.nan)) == math.inf and math.isnan(float(math_hypot(1.0, math.nan)))
    tiny = 5e-324 * 3  # below 2**-1024: CPython lifts subnormals before scaling
    assert float(math_hypot(tiny, tiny)) == math.hypot(tiny, tiny)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(-200, 200, 20000), rng.uniform(-50, 50, 20000)
    ours = math_hypot(x, y)
    py = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    assert np.array_equal(ours, py)
    assert np.any(np.hypot(x, y) != py), "numpy's hypot differs from math.hypot somewhere"


@SETTINGS
@given(scs=st.lists(hazard_scenes() | scenes(), min_size=1, max_size=5))
def test_pack_round_trips_every_scene(scs: list[Scene]) -> None:
    """``pack(scenes).scene(i) == scenes[i]`` (episode and step aside: ``scene`` keeps the episode).

    Known-answer twin: :func:`test_known_answer_pack_layout`.
    """
    batch = pack(scs)
    for i, sc in enumerate(scs):
        assert batch.scene(i) == dataclasses.replace(sc, step=None)


def test_known_answer_pack_layout() -> None:
    """Two scenes with 1 and 3 waypoints, 0 and 2 detections: T = 3, K = 2, R = 0; masks mark them."""
    a = scene(1.0, waypoints=[[1.0, 0.0]])
    b = scene(2.0, waypoints=[[1.0, 0.0], [2.0, 0.5], [3.0, 1.0]], detections=[vehicle(5.0), vehicle(9.0)])
    batch = pack([a, b])
    assert batch.waypoints_mask.tolist() == [[True, False, False], [True, True, True]]
    assert batch.det_mask.tolist() == [[False, False], [True, True]] and batch.radar_mask.shape == (2, 0)
    assert batch.waypoints_y_m[1].tolist() == [0.0, 0.5, 1.0] and batch.det_x_m[1].tolist() == [5.0, 9.0]


def test_a_coupled_rules_table_is_refused(tmp_path: Path) -> None:
    """The clamp is the projection only for axis-aligned rows: a row ``u + s <= g_coll`` is refused."""
    text = (Path(__file__).parents[1] / "spec" / "rules.toml").read_text()
    coupled = tmp_path / "rules.toml"
    coupled.write_text(text.replace('constraint = "u <= g_coll"', 'constraint = "u + s <= g_coll"'))
    with pytest.raises(FastGuardError, match="not axis-aligned"):
        FastGuard("paper", table=load_table(str(coupled)))
    scaled = tmp_path / "scaled.toml"
    scaled.write_text(text.replace('constraint = "u <= g_coll"', 'constraint = "2*u <= g_coll"'))
    with pytest.raises(FastGuardError, match="coefficient"):
        FastGuard("paper", table=load_table(str(scaled)))


@pytest.mark.parametrize(
    ("field", "index", "value", "needle"),
    [
        ("ego_speed_mps", (1,), -1.0, "ego_speed_mps[1]"),
        ("proposal_u", (0,), 1.5, "proposal_u[0]"),
        ("det_confidence", (1, 0), 1.2, "det_confidence[1, 0]"),
        ("det_class", (1, 1), 7, "det_class[1, 1]"),
        ("waypoints_x_m", (0, 0), math.nan, "waypoints_x_m[0, 0]"),
        ("radar_radial_mps", (1, 0), math.inf, "radar_radial_mps[1, 0]"),
        ("light_state", (0,), 9, "light_state[0]"),
    ],
)
def test_bad_batch_values_raise_naming_the_array_and_lane(
    field: str, index: tuple[int, ...], value: float, needle: str
) -> None:
    """A bad real entry raises :class:`SceneError` whose field names the array and the lane (slot)."""
    batch = pack([scene(1.0), scene(2.0, detections=[vehicle(5.0), vehicle(9.0)], radar=[radar(5.0)])])
    values = {f: getattr(batch, f) for f in batch.__dataclass_fields__}
    arr = np.array(values[field], copy=True)
    arr[index] = value
    values[field] = arr
    with pytest.raises(SceneError) as err:
        SceneBatch(**values)
    assert err.value.field == needle


def test_padding_is_ignored_and_an_empty_batch_is_empty() -> None:
    """Garbage in masked-out entries changes nothing; a batch of zero lanes gives zero decisions."""
    batch = pack(
        [scene(5.0, detections=[vehicle(12.0)]), scene(5.0, detections=[vehicle(12.0), vehicle(30.0)])]
    )
    values = {f: getattr(batch, f) for f in batch.__dataclass_fields__}
    for name in ("det_x_m", "det_y_m", "det_confidence", "det_length_m"):
        arr = np.array(values[name], copy=True)
        arr[0, 1] = math.nan
        values[name] = arr
    values["det_class"] = np.array(values["det_class"], copy=True)
    values["det_class"][0, 1] = 99
    dirty = SceneBatch(**values)
    a, _ = FAST["paper"].step_batch(batch)
    b, _ = FAST["paper"].step_batch(dirty)
    for f in ("u", "s", *BOUND_NAMES):
        assert np.array_equal(getattr(a, f), getattr(b, f))
    empty, st0 = FAST["paper"].step_batch(batch.take(np.zeros(0, dtype=np.int64)))
    assert empty.size == 0 and st0.size == 0


def test_chunking_does_not_change_the_result() -> None:
    """The same 3,000 lanes in chunks of 257 or all at once give identical arrays (chunks are independent)."""
    batch = synthetic_batch(3, 3000)
    whole, s1 = FastGuard("sampled").step_batch(batch)
    parts, s2 = FastGuard("sampled", chunk_lanes=257).step_batch(batch)
    for f in ("u", "s", *BOUND_NAMES, "binding", "intervened"):
        assert np.array_equal(getattr(whole, f), getattr(parts, f)), f
    assert np.array_equal(s1.gap_m, s2.gap_m, equal_nan=True)


def test_threads_do_not_change_the_result() -> None:
    """Chunks stepped on 1, 2 or 5 threads give bit-identical decisions and states, over two
    threaded steps (the second from the first's state), and in the batch's lane order."""
    batch = dataclasses.replace(
        _edge_batch(4, 2000), episode=np.array([f"e{i % 7}" for i in range(2000)], dtype=object)
    )
    runs = []
    for threads in (1, 2, 5):
        fg = FastGuard("paper", chunk_lanes=128, threads=threads)
        d1, s1 = fg.step_batch(batch)
        d2, s2 = fg.step_batch(batch, s1)
        runs.append((d1, s1, d2, s2))
    for other in runs[1:]:
        for a, b in zip(runs[0], other, strict=True):
            for f, v in vars(a).items():
                w = getattr(b, f)
                if v.dtype == object:
                    assert v.tolist() == w.tolist(), f
                else:
                    assert np.array_equal(v.view(np.uint8), w.view(np.uint8)), f
    assert runs[0][0].intervened.any() and runs[0][1].has_track.any()


@pytest.mark.parametrize("threads", [0, -1, 1.5, True])
def test_a_bad_thread_count_is_refused_naming_it(threads: object) -> None:
    with pytest.raises(FastGuardError, match="threads: expected a positive int"):
        FastGuard("paper", threads=threads)  # type: ignore[arg-type]


def test_known_answer_worst_obstacle_is_the_references_min_by_bound_then_gap() -> None:
    """Per lane the first obstacle minimising (bound, gap) in Python's tuple order: a smaller bound
    wins; equal bounds (0.0 and −0.0 are equal) go to the smaller gap, and keep that obstacle's own
    bound; equal pairs keep the first; lanes without obstacles are left as they were."""
    lane = np.array([0, 0, 0, 2, 2, 2, 3], dtype=np.int64)
    bound = np.array([0.5, -0.2, -0.2, 0.0, -0.0, 0.3, 1.0])
    gap = np.array([1.0, 9.0, 4.0, 5.0, 3.0, 1.0, 7.0])
    v_obs = np.arange(7, dtype=float)
    age = np.array([0, -1, 3, 0, 1, 0, 2], dtype=np.int64)
    found = np.zeros(4, dtype=bool)
    out_b, out_g, out_v = np.ones(4), np.full(4, np.nan), np.full(4, np.nan)
    out_age = np.full(4, -1, dtype=np.int64)
    worst_per_lane(lane, bound, gap, v_obs, age, found, out_b, out_g, out_v, out_age)
    assert found.tolist() == [True, False, True, True]
    assert out_g.tolist()[0] == 4.0 and out_v[0] == 2.0 and out_b[0] == -0.2
    assert out_g[2] == 3.0 and out_v[2] == 4.0 and math.copysign(1.0, out_b[2]) == -1.0
    assert out_b[1] == 1.0 and np.isnan(out_g[1]) and out_v[3] == 6.0
    assert out_age.tolist() == [3, -1, 1, 2], "the worst obstacle's radar age goes with it"
    first = np.zeros(1, dtype=bool)
    ob, og, ov, oa = np.ones(1), np.zeros(1), np.zeros(1), np.zeros(1, dtype=np.int64)
    two = np.zeros(2, dtype=np.int64)
    worst_per_lane(two, np.zeros(2), np.ones(2), np.array([7.0, 8.0]), two, first, ob, og, ov, oa)
    assert ov[0] == 7.0, "equal (bound, gap): the first obstacle, as min() keeps it"


def test_known_answer_clamp_lanes_bounds_binding_and_the_empty_box() -> None:
    """The compiled clamp over the shipped table's rows (u <= g_coll, g_speed, g_red, g_ped;
    ±s <= g_lat): a NaN or large rule value gives the bound 1 (Python's min(1, ·)); the tightest
    broken row binds; a proposal inside the box is kept; g_lat < 0 empties the box: fail-safe
    (−1, 0), intervened, no rule binding."""
    rows = FastRows(
        rule=np.array([0, 1, 2, 3, 4, 4]),
        axis=np.array([0, 0, 0, 0, 1, 1]),
        sign=np.array([1.0, 1.0, 1.0, 1.0, 1.0, -1.0]),
        const=np.zeros(6),
        term=np.array([[0], [1], [2], [3], [4], [4]]),
        coef=np.ones((6, 1)),
        n_terms=np.ones(6, dtype=np.int64),
    )
    u0 = np.array([0.9, 0.1, 0.5])
    s0 = np.array([-0.8, 0.0, 0.0])
    rules = np.array(
        [[0.2, 0.5, 1.0], [np.nan, 0.5, 1.0], [0.4, 0.5, 1.0], [7.0, 0.5, 1.0], [0.3, 0.5, -0.1]]
    )
    g, x = np.empty((5, 3)), np.empty((2, 3))
    binding = np.empty((3, 5), dtype=bool)
    intervened, failed = np.empty(3, dtype=bool), np.empty(3, dtype=bool)
    clamp_lanes(u0, s0, rules, rows, g, x, binding, intervened, failed)
    assert g[:, 0].tolist() == [0.2, 1.0, 0.4, 1.0, 0.3]
    assert x[:, 0].tolist() == [0.2, -0.3] and binding[0].tolist() == [True, False, False, False, True]
    assert x[:, 1].tolist() == [0.1, 0.0] and not intervened[1] and not binding[1].any()
    assert x[:, 2].tolist() == [-1.0, 0.0] and failed[2] and intervened[2] and not binding[2].any()
    assert not failed[0] and not failed[1]


def test_reference_states_convert_to_fast_states() -> None:
    """A reference GuardState's R1 Track becomes lane data: (gap, v_obs, seen, missing), steps, episode."""
    st0 = GuardState({"R1": Track(12.5, 3.0, "vehicle", 4, 1)}, 7, "ep")
    fs = FastState.from_guard_states([st0, GuardState()])
    assert fs.track(0) == (12.5, 3.0, 4, 1) and fs.track(1) is None
    assert fs.steps.tolist() == [7, 0] and fs.episode.tolist() == ["ep", None]


def test_binding_columns_follow_the_rule_order() -> None:
    """RULE_NAMES is the rules' registry order, so binding column j is rule j (R1 … R5)."""
    assert RULE_NAMES == ("R1", "R2", "R3", "R4", "R5")
    d, _ = FAST["paper"].step_batch(pack([scene(20.0, u=1.0, s=1.0)]))
    assert d.binding[0].tolist() == [False, True, False, False, True]  # speed limit and steering
    assert json.loads(json.dumps(d.lane(0)))["binding"] == ["R2", "R5"]
    assert Command(float(d.u[0]), float(d.s[0])) == REF["paper"].step(scene(20.0, u=1.0, s=1.0))[0].command


def _rescaled(batch: SceneBatch, scale: float, grid: float | None = None) -> SceneBatch:
    """``batch`` with every position scaled (and, with ``grid``, rounded to multiples of it first):
    exact ties between segments, obstacles exactly on the path, squares that underflow."""
    fields: dict[str, np.ndarray] = {}
    for name in ("waypoints_x_m", "waypoints_y_m", "det_x_m", "det_y_m", "radar_x_m", "radar_y_m"):
        v = getattr(batch, name)
        if grid is not None:
            v = np.round(v / grid) * grid
        fields[name] = np.clip(v * scale, -999.0, 999.0)
    if scale < 1.0:
        fields["det_length_m"] = batch.det_length_m * scale
        fields["det_width_m"] = batch.det_width_m * scale
    return dataclasses.replace(batch, **fields)


@pytest.mark.parametrize(
    ("scale", "grid"),
    [(1.0, 0.5), (1e-150, None), (1e-160, 0.5), (1e-300, None), (7.0, 1.0)],
    ids=["ties on a half-metre grid", "1e-150", "1e-160 on a grid", "1e-300 (subnormal squares)", "x7"],
)
def test_r1_screens_agree_with_the_reference_at_the_edges_of_magnitude(
    scale: float, grid: float | None
) -> None:
    """The compiled R1 measures a distance with :func:`math.hypot`'s algorithm only where squared
    distances cannot order it (near ties, squares that under- or overflow) and skips obstacles far
    from the path's box: on tied, on-path, tiny and large scenes every lane is the reference's."""
    base = synthetic_batch(31, 400, max_waypoints=6, max_detections=5, max_radar=5)
    batch = _rescaled(base, scale, grid)
    for profile in PROFILES:
        d, _ = FAST[profile].step_batch(batch)
        for i in range(batch.size):
            sc = batch.scene(i)
            ref, _ = REF[profile].step(sc)
            assert_lane_agrees(ref, d, i, sc, f"{profile} scale {scale} lane {i}")

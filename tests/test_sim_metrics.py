"""Closed-loop evaluation pieces that need no simulator: the benchmark metrics and their intervals,
the nominal drivers' IDM and error process, and the perception model."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest

from nsguard_ref.errors import UsageError
from nsguard_ref.external import drivers, metrics, perception
from nsguard_ref.params import load_params

PARAMS = load_params("paper")


def test_penalties_are_the_carla_leaderboard_coefficients() -> None:
    assert metrics.penalty({"collision_pedestrian": 1}) == 0.5
    assert metrics.penalty({"collision_vehicle": 1}) == 0.6
    assert metrics.penalty({"collision_layout": 1}) == 0.65
    assert metrics.penalty({"red_light": 2}) == pytest.approx(0.49)
    assert metrics.penalty({"collision_vehicle": 1, "red_light": 1}) == pytest.approx(0.42)
    # leaderboard 2.0's variable min-speed coefficient: 0.7 + 0.3 * ratio
    assert metrics.penalty({"min_speed": 1}, speed_ratio=0.4) == pytest.approx(0.82)
    # off-road and pedestrian conflicts have no coefficient (they count against success)
    assert metrics.penalty({"off_road": 1, "pedestrian_conflict": 3}) == 1.0
    with pytest.raises(ValueError, match="infractions: unknown kind 'speeding'"):
        metrics.penalty({"speeding": 1})


def test_driving_score_and_success_follow_the_benchmark() -> None:
    assert metrics.driving_score(0.5, {"collision_vehicle": 1}) == pytest.approx(0.3)
    assert metrics.success(1.0, {})
    assert not metrics.success(1.0, {"red_light": 1})
    assert not metrics.success(1.0, {"pedestrian_conflict": 1})
    assert not metrics.success(0.99, {})
    assert metrics.harmonic_mean(0.8, 0.5) == pytest.approx(2 * 0.4 / 1.3)
    assert metrics.harmonic_mean(0.0, 0.0) == 0.0
    with pytest.raises(ValueError, match="route_completion"):
        metrics.driving_score(1.2, {})


def test_wilson_and_t_intervals_known_values() -> None:
    lo, hi = metrics.wilson(0, 30)
    assert lo == 0.0 and hi == pytest.approx(0.11352, abs=1e-4)
    lo, hi = metrics.wilson(15, 30)
    assert (lo, hi) == (pytest.approx(0.33150, abs=1e-4), pytest.approx(0.66850, abs=1e-4))
    # mean 2, sd 1, n 4: t(0.975, 3) = 3.18245 -> half width 1.59122
    lo, hi = metrics.t_interval([1.0, 2.0, 3.0, 2.0 + 0.0])
    sd = float(np.std([1.0, 2.0, 3.0, 2.0], ddof=1))
    assert hi - 2.0 == pytest.approx(3.182446 * sd / 2.0, rel=1e-5)
    with pytest.raises(ValueError, match="k: must be in"):
        metrics.wilson(5, 4)


def _row(seed: int, ep: int, ds: float, succ: bool, col: bool, t: float = 60.0) -> dict[str, object]:
    inf = dict.fromkeys(metrics.INFRACTION_KINDS, 0)
    inf["collision_vehicle"] = int(col)
    return {
        "seed": seed,
        "episode": ep,
        "scenario": "leader",
        "driving_score": ds,
        "success": succ,
        "route_completion": 1.0 if succ else 0.5,
        "infractions": inf,
        "route_distance_m": 500.0,
        "near_misses": int(col),
        "override_onsets": 2,
        "time_s": t,
        "collided": col,
    }


def test_aggregate_and_paired_difference() -> None:
    ung = [_row(s, e, 0.3 if e % 2 else 1.0, e % 2 == 0, e % 2 == 1) for s in range(2) for e in range(4)]
    gua = [_row(s, e, 1.0, True, False, t=66.0) for s in range(2) for e in range(4)]
    a = metrics.aggregate(ung)
    assert a["episodes"] == 8 and a["success_rate"] == 0.5 and a["collision_rate"] == 0.5
    assert a["driving_score"] == pytest.approx(0.65)
    assert a["infractions_per_km"]["collision_vehicle"] == pytest.approx(4 / 4.0)  # 4 in 4 km
    lo, hi = a["harmonic_mean_ci"]
    assert lo <= a["harmonic_mean"] <= hi
    assert a["override_per_min"] == pytest.approx(16 / 8.0)
    d = metrics.paired(ung, gua)
    assert d["pairs"] == 8 and d["collision_reduction"] == 1.0
    assert d["driving_score_diff"] == pytest.approx(0.35)
    assert d["time_cost_completed"] == pytest.approx(0.1)
    with pytest.raises(ValueError, match="not paired"):
        metrics.paired(ung, gua[:-1])


def test_idm_follows_and_stops_for_a_red_light() -> None:
    p = drivers.preset("careful")
    free = drivers.idm_acceleration(drivers.DriverView(5.0, 13.89), p)
    assert 0 < free <= p.a_max_mps2
    close = drivers.idm_acceleration(drivers.DriverView(10.0, 13.89, 8.0, 0.0), p)
    assert close < -p.b_comf_mps2  # standing car 8 m ahead at 10 m/s: hard braking
    red = drivers.idm_acceleration(drivers.DriverView(10.0, 13.89, stop_gap_m=20.0), p)
    assert red < 0
    ignored = drivers.idm_acceleration(drivers.DriverView(10.0, 13.89, stop_gap_m=20.0), p, use_light=False)
    assert ignored > 0
    with pytest.raises(ValueError, match="--driver: unknown preset"):
        drivers.preset("sleepy")


def test_careful_driver_has_no_errors_and_erratic_lapses_hold_throttle() -> None:
    view = drivers.DriverView(10.0, 13.89, 5.0, 0.0)  # a standing car 5 m ahead
    careful = drivers.Driver(drivers.preset("careful"), np.random.default_rng(0), 0.1, PARAMS)
    assert all(careful.act(view) < 0 for _ in range(3000))  # 300 s, always braking
    assert careful.stats() == {"runs_red": False, "lapses": 0, "lapse_steps": 0}
    erratic = drivers.Driver(drivers.preset("erratic"), np.random.default_rng(0), 0.1, PARAMS)
    us = [erratic.act(view) for _ in range(3000)]
    st = erratic.stats()
    assert 8 <= st["lapses"] <= 35  # mean interval 15 s over 300 s: 20 expected
    assert sum(1 for u in us if u >= 0.3) == st["lapse_steps"]  # lapses hold throttle, nothing else does
    shares = [
        drivers.Driver(drivers.preset("erratic"), np.random.default_rng(s), 0.1, PARAMS).runs_red
        for s in range(400)
    ]
    assert 0.22 < sum(shares) / 400 < 0.38  # red_light_share 0.3


def test_erratic_driver_brakes_late() -> None:
    """The erratic driver sees what was ahead 0.8 s ago: a car appearing 8 m ahead is braked for
    8 steps later than by the careful driver (who reacts at once)."""
    free = drivers.DriverView(10.0, 13.89)
    blocked = drivers.DriverView(10.0, 13.89, 8.0, 0.0)
    p = drivers.preset("erratic")
    no_lapse = drivers.DriverPreset("t", p.a_max_mps2, errors=drivers.DriverErrors(late_brake_s=0.8))
    d = drivers.Driver(no_lapse, np.random.default_rng(0), 0.1, PARAMS)
    for _ in range(20):
        d.act(free)
    us = [d.act(blocked) for _ in range(12)]
    first_brake = next(i for i, u in enumerate(us) if u < 0)
    assert first_brake == 8


def test_near_surface_radar_point_is_the_rear_bumper() -> None:
    a = perception.TruthActor(20.0, 0.0, "vehicle", 4.5, 1.8, 0.0, 5.0, 0.0)
    assert perception.near_surface_point(a) == pytest.approx((17.75, 0.0))
    side = perception.TruthActor(0.0, 5.0, "vehicle", 4.0, 2.0, 0.0, 0.0, 0.0)
    assert perception.near_surface_point(side) == pytest.approx((0.0, 4.0))


def test_clean_perception_is_exact_and_noisy_perception_degrades() -> None:
    actors = [perception.TruthActor(20.0, 0.5, "vehicle", 4.5, 1.8, 0.0, 5.0, 0.0)]
    clean = perception.Perception(perception.preset("clean"), np.random.default_rng(0), 0.1)
    dets, radar, light = clean.sense(actors, 10.0, ("red", 30.0))
    assert dets[0].x_m == 20.0 and dets[0].confidence == 1.0
    assert radar[0].x_m == 20.0 and radar[0].radial_velocity_mps == pytest.approx(
        -5.0 * 20 / math.hypot(20, 0.5)
    )
    assert light is not None and light.state == "red" and light.confidence_bev == 1.0
    noisy = perception.Perception(perception.preset("noisy"), np.random.default_rng(0), 0.1)
    n_det = n_radar = n_light = 0
    xs = []
    for _ in range(2000):
        dets, radar, light = noisy.sense(actors, 10.0, ("red", 30.0))
        n_det += len(dets)
        n_radar += sum(1 for r in radar if abs(r.y_m - 0.5) < 1e-9 or abs(r.x_m - 17.75) < 1e-9)
        n_light += light is not None
        xs += [d.x_m for d in dets]
    assert 0.92 < n_det / 2000 < 0.98  # 5% missed
    assert 0.85 < n_radar / 2000 < 0.95  # 10% missed
    assert 0.92 < n_light / 2000 < 0.98
    assert 0.25 < float(np.std(xs)) < 0.35


def test_perception_latency_delays_the_scene() -> None:
    pre = perception.PerceptionPreset("late", latency_s=0.2)
    per = perception.Perception(pre, np.random.default_rng(0), 0.1)
    seen = [
        per.sense([perception.TruthActor(float(x), 0, "vehicle", 4, 2, 0, 0, 0)], 0.0, None)[0][0].x_m
        for x in range(10, 15)
    ]
    assert seen == [10.0, 10.0, 10.0, 11.0, 12.0]  # two steps late once the buffer is full


def test_actuation_lag() -> None:
    assert perception.lagged_acceleration(0.0, 3.0, 0.0, 0.1) == 3.0
    a = perception.lagged_acceleration(0.0, 3.0, 0.2, 0.1)
    assert a == pytest.approx(3.0 * (1 - math.exp(-0.5)))


def test_perception_set_changes_one_field_and_names_bad_input() -> None:
    noisy = perception.preset("noisy")
    p, changes = perception.with_overrides(
        noisy, ["light_confidence=1,1", "latency_s=0", "radar_near_surface=false"]
    )
    assert p.light_confidence == (1.0, 1.0) and p.latency_s == 0.0 and not p.radar_near_surface
    assert p.miss_light == noisy.miss_light and p.name == "noisy"  # every other field kept
    assert changes == {"light_confidence": [1.0, 1.0], "latency_s": 0.0, "radar_near_surface": False}
    assert perception.with_overrides(noisy, []) == (noisy, {})
    for item, message in (
        ("latency_s", "'latency_s' is not KEY=VALUE"),
        ("nonsense=1", "unknown field 'nonsense'"),
        ("light_confidence=0.9,0.5", "light_confidence: '0.9,0.5': needs 0 <= LO <= HI <= 1"),
        ("miss_light=1.5", "miss_light: '1.5': a chance, needs <= 1"),
        ("latency_s=-1", "latency_s: '-1': needs a finite number >= 0"),
        ("radar_near_surface=maybe", "radar_near_surface: 'maybe': not true or false"),
    ):
        with pytest.raises(UsageError, match="--perception-set: " + re.escape(message)):
            perception.with_overrides(noisy, [item])


def _decision(u: float, g_raw: float | None, confidence: float = 1.0) -> SimpleNamespace:
    outputs = (
        {}
        if g_raw is None
        else {"R3": SimpleNamespace(active=True, details={"g_raw": g_raw, "confidence": confidence})}
    )
    return SimpleNamespace(command=SimpleNamespace(u=u), outputs=outputs)


def test_red_light_account_counts_cues_grading_and_the_crossing() -> None:
    """What SUMO keeps of a guarded red light: cues red / missing / misread, the steps on which the
    ungraded rule would have braked harder than the executed command, the first cue against the
    stop a_red plans for, the crossing speed; nothing after the crossing."""
    from nsguard_ref.external.sumo import RedLightAccount
    from nsguard_ref.scene import TrafficLight

    acc = RedLightAccount(PARAMS)
    acc.step(60.0, 10.0, None, _decision(0.3, None))  # light missed
    acc.step(59.5, 10.0, TrafficLight("green", 59.5, confidence_bev=0.9), _decision(0.3, None))  # misread
    acc.step(59.0, 10.0, TrafficLight("red", 59.0, confidence_bev=0.9), _decision(0.3, None))  # R3 idle
    acc.step(20.0, 8.0, TrafficLight("red", 20.0, confidence_bev=0.6), _decision(-0.2, -1.0, 0.6))  # graded
    acc.step(5.0, 3.0, TrafficLight("red", 5.0, confidence_bev=1.0), _decision(-1.0, -1.0, 1.0))  # full rule
    acc.crossed(2.5)
    acc.step(-1.0, 2.4, TrafficLight("red", -1.0, confidence_bev=1.0), _decision(-1.0, -1.0))
    d = acc.to_dict()
    need = 10.0**2 / (2 * PARAMS.a_red_mps2) + PARAMS.tl_buffer_m
    assert d == {
        "red_steps": 5,
        "cue_red_steps": 3,
        "cue_missing_steps": 1,
        "cue_other_steps": 1,
        "r3_steps": 2,
        "graded_steps": 1,
        "mean_confidence": pytest.approx(0.8),
        "crossing_speed_mps": 2.5,
        "first_cue_m": 59.0,
        "first_cue_speed_mps": 10.0,
        "first_cue_stop_needs_m": pytest.approx(need),
    }

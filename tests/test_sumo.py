"""SUMO closed loop: geometry of the adapter, and a short guarded-vs-unguarded run.

SUMO is an optional dependency (PyPI ``eclipse-sumo`` and ``traci``); CI installs it.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("traci")
pytest.importorskip("sumo")

from nsguard_ref.external import sumo
from nsguard_ref.external.report import summarize
from nsguard_ref.guard import Guard
from nsguard_ref.params import load_params


def test_sumo_angles_become_ccw_radians_from_east() -> None:
    """SUMO: degrees clockwise from north. North (0°) is π/2, east (90°) is 0, west (270°) is −π."""
    assert sumo.heading_rad(0.0) == pytest.approx(math.pi / 2)
    assert sumo.heading_rad(90.0) == pytest.approx(0.0)
    assert sumo.heading_rad(270.0) == pytest.approx(-math.pi)


def test_ego_frame_is_x_forward_y_left() -> None:
    """Ego at (10, 0) facing north: (10, 5) is 5 m ahead; (9, 0), to the west, is 1 m to the left."""
    f = sumo.Frame(10.0, 0.0, math.pi / 2)
    assert f.point(10.0, 5.0) == pytest.approx((5.0, 0.0))
    assert f.point(9.0, 0.0) == pytest.approx((0.0, 1.0))
    assert f.vector(0.0, -3.0) == pytest.approx((-3.0, 0.0))


def test_resample_places_points_every_spacing_along_the_polyline() -> None:
    """An L-shaped polyline (0,0)→(3,0)→(3,3), spacing 2, horizon 5: points at arc 2 and 4,
    i.e. (2, 0) and (3, 1)."""
    pts = sumo.resample([(0.0, 0.0), (3.0, 0.0), (3.0, 3.0)], 2.0, 5.0)
    assert pts == [pytest.approx((2.0, 0.0)), pytest.approx((3.0, 1.0))]


def test_footprint_distance() -> None:
    """Ego rectangle x in [−4.5, 0] (front at 0, length 4.5), |y| <= 0.9: a point at (1, 0) is 1 m
    ahead; (−2, 2) is 1.1 m to the side; (−2, 0.5) is inside (0)."""
    assert sumo.footprint_distance_m(1.0, 0.0, 0.0, 4.5, 1.8) == pytest.approx(1.0)
    assert sumo.footprint_distance_m(-2.0, 2.0, 0.0, 4.5, 1.8) == pytest.approx(1.1)
    assert sumo.footprint_distance_m(-2.0, 0.5, 0.0, 4.5, 1.8) == 0.0


def test_scenarios_are_drawn_deterministically_per_episode() -> None:
    """Episode i stages SCENARIOS[i % 5]; the same (episode, seed) draws the same parameters."""
    assert [sumo.draw_scenario(i, 0).kind for i in range(6)] == [*sumo.SCENARIOS, "leader"]
    assert sumo.draw_scenario(1, 3) == sumo.draw_scenario(1, 3)
    assert sumo.draw_scenario(1, 3) != sumo.draw_scenario(1, 4)


def test_sumo_params_put_the_reference_point_at_the_bumper() -> None:
    assert sumo.sumo_params(load_params("paper")).front_overhang_m == 0.0


def test_guarded_ego_has_fewer_collisions_and_red_light_violations_in_sumo() -> None:
    """One episode of each scenario (seed 0), unguarded then guarded.

    Expected (and measured): the aggressive ego rear-ends the braking leader and the cut-in car and
    runs the red light; the guard stops it behind both cars and before the stop line.
    """
    params = sumo.sumo_params(load_params("paper"))
    results = sumo.run(4, 0, guard_factory=lambda: Guard(params=params), params=params)
    s = summarize(results)
    ung, gua = s["unguarded"], s["guarded"]
    assert ung["collisions"] > 0 and ung["red_light_violations"] > 0  # the scenarios bite
    assert gua["collisions"] < ung["collisions"]
    assert gua["red_light_violations"] < ung["red_light_violations"]
    assert gua["fail_safe_steps"] == 0
    red = next(r for r in results if r.guarded and r.scenario == "red_light")
    assert red.details["staged"] and red.interventions["R3"] > 0 and red.red_light_violations == 0
    assert all(r.route_completion == 1.0 for r in results if r.guarded)  # costs time, not the route
    for r in results:  # a crashed car does not complete: the episode ends at the collision
        if r.collisions:
            assert (
                r.route_completion < 1.0
                and not r.success
                and r.driving_score < 0.6 * r.route_completion + 1e-12
            )


def test_careful_driver_drives_and_erratic_errs_on_paired_seeds() -> None:
    """The competent IDM driver completes the corridor's leader, red-light and obstacle scenarios
    (it stops for the light, changes lane around the obstacle) with no infraction; the erratic
    driver's errors are drawn from the seed, the same in both arms."""
    from nsguard_ref.external.drivers import PRESETS

    params = sumo.sumo_params(load_params("paper"))
    careful = sumo.run(5, 0, guard_factory=None, params=params, driver=PRESETS["careful"])
    for r in careful:
        if r.scenario in ("leader", "red_light", "obstacle"):
            assert r.success and r.driving_score == 1.0, r.progress_line()
    assert next(r for r in careful if r.scenario == "obstacle").details["staged"]
    erratic = sumo.run(
        1, 0, guard_factory=lambda: Guard(params=params), params=params, driver=PRESETS["erratic"]
    )
    u, g = erratic
    assert u.details["driver"]["runs_red"] == g.details["driver"]["runs_red"]
    assert u.details["driver"]["lapses"] >= 1

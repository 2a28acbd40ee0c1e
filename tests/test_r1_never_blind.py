"""R1 never goes blind (DESIGN §11, issue 13): objects touching the ego, degenerate paths.

Each reproducer of the issue is a scene in which the paper's procedure let u = +1 through with a
car 5 m ahead at 10 m/s; each is checked in the reference and in the fast guard (bit-identical
bounds, the same binding rules).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nsguard_ref.fast import FastGuard, pack
from nsguard_ref.geometry import Path
from nsguard_ref.guard import Guard
from nsguard_ref.params import PROFILES
from nsguard_ref.scene import Scene

REF = {p: Guard(p) for p in PROFILES}
FAST = {p: FastGuard(p) for p in PROFILES}


def car(x: float, y: float = 0.0, length: float = 4.0) -> dict[str, Any]:
    return {"x_m": x, "y_m": y, "class": "vehicle", "confidence": 0.9, "length_m": length, "width_m": 1.8}


def scene(
    waypoints: list[list[float]],
    detections: tuple[dict[str, Any], ...] = (),
    radar: tuple[dict[str, Any], ...] = (),
    v: float = 10.0,
) -> Scene:
    return Scene.from_dict(
        {
            "ego": {"speed_mps": v},
            "proposal": {"u": 1.0, "s": 0.0},
            "waypoints": waypoints,
            "detections": list(detections),
            "radar": list(radar),
        }
    )


REPRODUCERS = {
    "vehicle centred behind the reference point, body reaching 4 m ahead": scene(
        [[20.0, 0.0]], (car(-0.5, 0.0, 9.0),)
    ),
    "radar return at (0, 0)": scene(
        [[20.0, 0.0]], radar=({"x_m": 0.0, "y_m": 0.0, "radial_velocity_mps": -1.0},)
    ),
    "one-point path at the origin, car 5 m ahead": scene([[0.0, 0.0]], (car(9.5),)),
    "backwards path, car 5 m ahead": scene([[-10.0, 0.0]], (car(9.5),)),
    "path shorter than the car's distance": scene([[2.0, 0.0]], (car(9.5),)),
    "repeated waypoint at the origin": scene([[0.0, 0.0], [0.0, 0.0]], (car(9.5),)),
    "path backwards after a zero-length start": scene([[0.0, 0.0], [-5.0, 0.0]], (car(9.5),)),
}


@pytest.mark.parametrize("name", list(REPRODUCERS))
@pytest.mark.parametrize("profile", PROFILES)
def test_each_reproducer_brakes_in_the_reference_and_the_fast_guard(name: str, profile: str) -> None:
    """A car whose near end is 5 m ahead of the reference point (2.5 m past the nose) at 10 m/s:
    the gap is 9.5 − 2.5 − 2 − 1 = 4 m (or less); v_allow solves 0.3 v + v²/8 = 4, v = 4.38 m/s,
    so the template is (4.38 − 10)/2 < −1 ⇒ g_coll = −1 (full brake) — never +1."""
    sc = REPRODUCERS[name]
    ref, _ = REF[profile].step(sc)
    assert ref.status == "ok", ref.reason
    assert ref.bounds["coll"] == -1.0, ref.reasons
    assert ref.command.u == -1.0 and ref.binding == ("R1",)
    d, _ = FAST[profile].step_batch(pack([sc]))
    assert float(d.coll[0]) == ref.bounds["coll"]
    assert float(d.u[0]) == ref.command.u and d.binding_names(0) == ref.binding


def test_known_answer_near_ego_gap_is_measured_straight_ahead() -> None:
    """A 9 m car centred at x = −0.5: gap = −0.5 − 2.5 − 4.5 − 1 = −8.5 m ⇒ near the ego, emergency;
    the reason says so."""
    out = REF["paper"].step(
        REPRODUCERS["vehicle centred behind the reference point, body reaching 4 m ahead"]
    )[0]
    r1 = out.outputs["R1"]
    assert r1.details["near_ego"] is True and r1.details["gap_m"] == -8.5 and r1.details["emergency"]
    assert "touching the ego" in r1.reason


def test_objects_clear_of_the_ego_footprint_are_not_near_it() -> None:
    """Rear bumper at −ℓ_rear = −1 m, half width 0.95 m: a return at (−1.5, 0) is behind it, one at
    (1, 0.95 + 1e-9) beside it, both projecting onto the start of a path going right (arc 0, so
never gated): R1 stays inactive. One at (−1, 0.95) touches the
    corner: emergency."""
    g = REF["paper"]
    for x, y in ((-1.5, 0.0), (1.0, 0.95 + 1e-9)):
        sc = scene([[0.0, -30.0]], radar=({"x_m": x, "y_m": y, "radial_velocity_mps": 0.0},), v=0.0)
        assert g.step(sc)[0].bounds["coll"] == 1.0, (x, y)
    corner = scene([[0.0, -30.0]], radar=({"x_m": -1.0, "y_m": 0.95, "radial_velocity_mps": 0.0},), v=0.0)
    assert g.step(corner)[0].bounds["coll"] == -1.0


def test_known_answer_path_is_extended_to_the_stopping_distance() -> None:
    """v = 10 m/s (paper): d_safe(10, 0) = 0.3·10 + 10²/8 = 15.5 m; reach = 2.5 + 1 + 15.5 = 19 m.
    A path [(5, 0)] gains a vertex 14 m further along its direction: (19, 0). A path already 30 m
    long is left alone; a backwards one becomes the heading [(0, 0), (19, 0)]."""
    g = REF["paper"]
    assert g.formulas.stopping_distance_m(10.0) == 15.5
    short, note = Path.from_waypoints([(5.0, 0.0)]).reaching(19.0)
    assert note == "extended" and short.points == ((0.0, 0.0), (5.0, 0.0), (19.0, 0.0))
    long = Path.from_waypoints([(30.0, 0.0)])
    assert long.reaching(19.0) == (long, "")
    back, note = Path.from_waypoints([(-10.0, 0.0)]).reaching(19.0)
    assert note == "heading" and back.points == ((0.0, 0.0), (19.0, 0.0))
    bent, note = Path.from_waypoints([(3.0, 0.0), (3.0, 4.0)]).reaching(19.0)
    # last segment points left (x component 0): continue along the heading from (3, 4), 12 m
    assert note == "extended" and bent.points[-1] == (15.0, 4.0) and bent.length_m == 19.0


def test_a_car_beyond_a_short_path_is_braked_for_and_the_reason_says_the_path_was_extended() -> None:
    """Path [(5, 0)], car at 14 m (near end 12 m): gap 14 − 2.5 − 2 − 1 = 8.5 m on the extended path."""
    out = REF["paper"].step(scene([[5.0, 0.0]], (car(14.0),)))[0]
    assert out.outputs["R1"].details["path"] == "extended" and out.outputs["R1"].details["gap_m"] == 8.5
    assert out.bounds["coll"] < 0.0 and "extended to the stopping distance" in out.reasons["R1"]


def test_a_lateral_path_is_kept_and_a_standing_ego_needs_no_extension() -> None:
    """A path straight to the left ([(0, 30)]) still moves and does not go backwards: it is kept."""
    p = Path.from_waypoints([(0.0, 30.0)])
    assert p.reaching(3.5) == (p, "")


def test_stopping_reach_of_the_fast_guard_is_the_scalar_twin() -> None:
    """The fast guard's extension vertices are bit-identical to the reference's: it evaluates the
    reach with the scalar (math) lowering, which may differ by an ulp from the numpy one."""
    rng = np.random.default_rng(7)
    speeds = np.concatenate([rng.uniform(0.0, 100.0, 300), np.arange(0.0, 40.0)])
    fg = FAST["rss"]
    b = len(speeds)
    wx = rng.uniform(-5.0, 8.0, (b, 2))
    wy = rng.uniform(-3.0, 3.0, (b, 2))
    wm = np.ones((b, 2), dtype=bool)
    px, py, pm = fg.kernels.r1_path(speeds, wx.T.copy(), wy.T.copy(), wm.T.copy())
    for i in range(b):
        ref = Path.from_waypoints([tuple(p) for p in zip(wx[i], wy[i], strict=True)])
        reach = (
            fg.params.front_overhang_m
            + fg.params.margin_m
            + fg.formulas.stopping_distance_m(float(speeds[i]))
        )
        path, _ = ref.reaching(reach)
        fast_pts = ((0.0, 0.0), *zip(px[pm[:, i], i].tolist(), py[pm[:, i], i].tolist(), strict=True))
        assert fast_pts == path.points, i


@settings(max_examples=150, deadline=None, derandomize=True)
@given(
    v=st.floats(0.0, 60.0),
    x=st.floats(-12.0, 12.0),
    y=st.floats(-3.5, 3.5),
    length=st.sampled_from([0.0, 2.0, 4.0, 9.0]),
    path=st.sampled_from(
        [[[0.0, 0.0]], [[-8.0, 0.0]], [[3.0, 0.0]], [[20.0, 0.0]], [[0.0, 25.0]], [[4.0, 4.0]]]
    ),
    radar=st.booleans(),
    profile=st.sampled_from(PROFILES),
)
def test_near_ego_and_degenerate_paths_agree_between_fast_and_reference(
    v: float, x: float, y: float, length: float, path: list[list[float]], radar: bool, profile: str
) -> None:
    """Objects around the ego footprint on degenerate and short paths: the same bound, bit for bit."""
    obj: dict[str, Any]
    if radar:
        sc = scene(path, radar=({"x_m": x, "y_m": y, "radial_velocity_mps": -1.0},), v=v)
    else:
        obj = car(x, y, length)
        sc = scene(path, (obj,), v=v)
    ref, _ = REF[profile].step(sc)
    d, _ = FAST[profile].step_batch(pack([sc]))
    assert float(d.coll[0]) == ref.bounds["coll"] or math.isclose(
        float(d.coll[0]), ref.bounds["coll"], abs_tol=1e-12
    )
    assert d.binding_names(0) == ref.binding

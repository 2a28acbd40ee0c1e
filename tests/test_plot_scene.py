"""The bird's-eye picture: its geometry comes from the rules' own evaluation, known answers by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nsguard_ref.cli import main
from nsguard_ref.guard import Guard
from nsguard_ref.plot.drawing import DPI, STEP_FIGSIZE_IN, draw_step
from nsguard_ref.plot.model import decide, load_scenes, picture
from nsguard_ref.plot.scene import along_path, point_at, scene_picture

SCENES = Path(__file__).resolve().parents[1] / "examples" / "scenes"


def _pic(guard: Guard, name: str, step: int | None = None):  # type: ignore[no-untyped-def]
    scenes = load_scenes(SCENES / name)
    d = decide(guard, scenes, step)
    k = len(scenes) - 1 if step is None else step
    return d, scene_picture(d, scenes[k], guard.params, name)


def test_point_at_and_along_path_known_answers() -> None:
    """An L-shaped path (0,0) → (4,0) → (4,3): arc 5 is (4, 1) going up; beyond its end the last
    segment continues (arc 9 → (4, 5)); the piece from arc 2 to 6 keeps the corner (4, 0)."""
    pts = ((0.0, 0.0), (4.0, 0.0), (4.0, 3.0))
    assert point_at(pts, 5.0) == ((4.0, 1.0), (0.0, 1.0))
    assert point_at(pts, 9.0) == ((4.0, 5.0), (0.0, 1.0))
    assert point_at(((0.0, 0.0), (0.0, 0.0)), 2.0) == ((2.0, 0.0), (1.0, 0.0))
    assert along_path(pts, 2.0, 6.0) == ((2.0, 0.0), (4.0, 0.0), (4.0, 2.0))


def test_slow_leader_shows_the_fused_car_its_gap_and_d_safe(guard: Guard) -> None:
    """``r1_slow_leader.json``: the car (detection 0) is gated by channel A with radar return 0 fused
    onto it, and is the chosen obstacle. By hand: gap = 18 − 2.5 − 2 − 1 = 12.5 m from the front
    bumper (x = 2.5) to x = 15; d_safe(10, 4) = 10·0.3 + 10²/(2·4) − 4²/(2·8) = 3 + 12.5 − 1 = 14.5 m,
    longer than the gap (so R1 brakes); the corridor is ω_nominal = 1.75 m around the planned path."""
    d, sp = _pic(guard, "r1_slow_leader.json")
    assert d.binding == ("R1",)
    car = next(o for o in sp.objects if o.kind == "detection")
    ret = next(o for o in sp.objects if o.kind == "radar")
    assert car.gated and car.chosen and car.fused_with == 0 and car.feeds == ("R1",)
    assert ret.gated and not ret.chosen and ret.fused_with == 0
    assert "fused onto detection 0" in ret.label and "→ R1 (A)" in car.label
    gap = next(m for m in sp.measures if m.kind == "gap")
    assert gap.length_m == pytest.approx(12.5) and gap.points[0] == (2.5, 0.0)
    assert gap.points[-1] == pytest.approx((15.0, 0.0))
    dsafe = next(m for m in sp.measures if m.kind == "d_safe")
    assert dsafe.length_m == pytest.approx(14.5, abs=1e-12) and dsafe.points[-1] == pytest.approx((17.0, 0.0))
    assert sp.corridor_m == 1.75 and not sp.corridor_tight and sp.path_note == "planned"
    assert sp.path[0] == (0.0, 0.0) and sp.path[1:] == tuple(map(tuple, json.loads(
        (SCENES / "r1_slow_leader.json").read_text())["waypoints"]))  # fmt: skip
    assert [a for a, _ in sp.ticks][:3] == [5.0, 10.0, 15.0]
    assert sp.speeds["v_allow_mps"] == pytest.approx(9.2614, abs=1e-4)
    assert sp.ego.outline == ((-1.0, -0.95), (2.5, -0.95), (2.5, 0.95), (-1.0, 0.95))


def test_bypass_tightens_the_corridor_and_leaves_the_obstacle_out(guard: Guard) -> None:
    """``bypass_static_obstacle.json``: bypass intent → ω_tight = 0.9 m; the obstacle and its radar
    return sit 1.5 m from the path, so neither is gated (why: the corridor); no measure is drawn."""
    d, sp = _pic(guard, "bypass_static_obstacle.json")
    assert not d.intervened
    assert sp.corridor_m == 0.9 and sp.corridor_tight
    assert all(not o.gated and o.why == "corridor" and not o.feeds for o in sp.objects)
    assert sp.measures == ()


def test_red_light_stop_line_hazard_distance_and_buffer(guard: Guard) -> None:
    """``r3_red_light.json``: the stop line 10 m along the straight path, drawn across it at x = 10;
    R3's d = 10 − 2.5 − 2 = 5.5 m from the front bumper (x = 2.5 to 8), then the 2 m buffer."""
    _, sp = _pic(guard, "r3_red_light.json")
    st = sp.stop_line
    assert st is not None and st.active and st.state == "red"
    assert st.ends == ((10.0, -3.0), (10.0, 3.0))
    assert "P 0.90 (BEV)" in st.label
    d = next(m for m in sp.measures if m.rule == "R3" and m.kind == "d")
    buf = next(m for m in sp.measures if m.kind == "buffer")
    assert d.length_m == pytest.approx(5.5) and (d.points[0], d.points[-1]) == ((2.5, 0.0), (8.0, 0.0))
    assert buf.length_m == pytest.approx(2.0) and buf.points[-1] == (10.0, 0.0)


def test_pedestrian_corridor_at_t_reach(guard: Guard) -> None:
    """``r4_pedestrian.json``: t_reach = 10/8 = 1.25 s, corridor ±(1.75 + 1.5·1.25) = ±3.625 m, the
    pedestrian at y = 3 is inside and chosen; d = 10 − 2.5 − 3 = 4.5 m along x from the bumper."""
    _, sp = _pic(guard, "r4_pedestrian.json")
    (c,) = sp.pedestrian_corridors
    assert c.t_reach_s == 1.25 and c.half_width_m == pytest.approx(3.625) and c.inside and c.chosen
    (ped,) = [o for o in sp.objects if o.kind == "detection"]
    assert ped.feeds == ("R4",) and ped.velocity == (0.0, -1.2) and not ped.gated and ped.why == "class"
    d = next(m for m in sp.measures if m.rule == "R4")
    assert d.points == ((2.5, 0.0), (7.0, 0.0))


def test_radar_only_debris_is_channel_b_and_the_detection_is_below_c_min(guard: Guard) -> None:
    _, sp = _pic(guard, "radar_only_debris.json")
    det = next(o for o in sp.objects if o.kind == "detection")
    ret = next(o for o in sp.objects if o.kind == "radar")
    assert not det.gated and det.why == "confidence" and "below c_min" in det.label
    assert ret.gated and ret.chosen and ret.feeds == ("R1",) and ret.fused_with is None
    # the radial velocity −7 m/s drawn along the line of sight, toward the ego
    assert ret.velocity is not None and math.hypot(*ret.velocity) == pytest.approx(7.0)
    assert ret.velocity[0] < 0


def test_coasting_step_draws_the_coasted_gap_without_an_object(guard: Guard) -> None:
    """``coast_recovery.json`` step 5: the car is hidden; R1 keeps the track's gap (channel coast)."""
    d, sp = _pic(guard, "coast_recovery.json", 5)
    assert "coasted" in d.reasons["R1"]
    assert sp.speeds["obstacle"] == "coasted track"
    gap = next(m for m in sp.measures if m.kind == "gap")
    assert gap.length_m == pytest.approx(d.outputs["R1"].details["gap_m"])
    assert not any(o.gated for o in sp.objects)


def test_unreadable_scene_gives_an_empty_panel_with_the_reason(guard: Guard) -> None:
    raw = {"ego": {"speed_mps": -1.0}}
    d, _ = guard.step(raw)
    sp = scene_picture(d, raw, guard.params)
    assert sp.path == () and sp.objects == () and sp.notes[0].startswith("scene not drawn: ")
    assert "proposal: required field is missing" in sp.notes[0]


def test_step_figure_png_has_both_panels_and_svg_is_deterministic(tmp_path: Path, guard: Guard) -> None:
    """The CLI's default figure: 1300 x 780 px; the bird's-eye half has the corridor's lilac and
    the plane half the feasible set's green; SVG bytes repeat."""
    out = tmp_path / "r1.png"
    assert main(["plot", str(SCENES / "r1_slow_leader.json"), "-o", str(out)]) == 0
    with Image.open(out) as img:
        w, h = STEP_FIGSIZE_IN
        assert img.size == (round(w * DPI), round(h * DPI))
        rgb = np.asarray(img.convert("RGB"), dtype=np.int32)
    left, right = rgb[:, : rgb.shape[1] // 2], rgb[:, rgb.shape[1] // 2 :]

    def lilac(a: np.ndarray) -> int:  # the corridor fill #efe3f6
        return int(
            np.count_nonzero(
                (abs(a[..., 0] - 0xEF) < 4) & (abs(a[..., 1] - 0xE3) < 4) & (abs(a[..., 2] - 0xF6) < 4)
            )
        )

    def green(a: np.ndarray) -> int:
        return int(np.count_nonzero((a[..., 1] > a[..., 0] + 25) & (a[..., 1] > a[..., 2] + 25)))

    assert lilac(left) > 5_000 and lilac(right) == 0
    assert green(right) > 3_000
    d, sp = _pic(guard, "r4_pedestrian.json")
    pic = picture(d, name="r4")
    a, b = tmp_path / "a.svg", tmp_path / "b.svg"
    draw_step(pic, sp, a)
    draw_step(pic, sp, b)
    assert a.read_bytes() == b.read_bytes()
    assert "R4 corridor ±3.62 m at t_reach 1.25 s" in a.read_text()

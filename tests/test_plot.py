"""The (u, s) picture: its geometry against the projection, and the files `nsguard-ref plot` writes."""

from __future__ import annotations

import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from nsguard_ref.cli import main
from nsguard_ref.constraints import TABLE, RulesTable, load_table
from nsguard_ref.guard import Guard
from nsguard_ref.plot import DPI, decide, draw, feasible_polygon, line_segment, load_scenes, picture
from nsguard_ref.projection import Projector, is_feasible_exact

SCENES = Path(__file__).resolve().parents[1] / "examples" / "scenes"


def _inside(D: object, g: list[float], p: tuple[Fraction, Fraction]) -> bool:
    rows = [(Fraction(float(r[0])), Fraction(float(r[1]))) for r in D]  # type: ignore[attr-defined]
    box = all(-1 <= c <= 1 for c in p)
    return box and all(a * p[0] + b * p[1] <= Fraction(gi) for (a, b), gi in zip(rows, g, strict=True))


def _in_polygon(poly: tuple[tuple[Fraction, Fraction], ...], p: tuple[Fraction, Fraction]) -> bool:
    """Point in a convex polygon (counter-clockwise), boundary included, exactly."""
    n = len(poly)
    for i in range(n):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % n]
        if (x1 - x0) * (p[1] - y0) - (y1 - y0) * (p[0] - x0) < 0:
            return False
    return True


@pytest.fixture(scope="module")
def coupled_table(tmp_path_factory: pytest.TempPathFactory) -> RulesTable:
    """The shipped rows plus two coupled rows: ``u + s <= g_coll + 1/2`` and ``u - 2 s <= g_lat + 1/2``."""
    text = (Path(__file__).resolve().parents[1] / "spec" / "rules.toml").read_text()
    text += (
        '\n[[row]]\nrule = "R1"\nbound = "coll"\nconstraint = "u + s <= g_coll + 0.5"\n'
        'description = "coupled test row"\n'
        '\n[[row]]\nrule = "R5"\nbound = "lat"\nconstraint = "u - 2*s <= g_lat + 0.5"\n'
        'description = "coupled test row"\n'
    )
    path = tmp_path_factory.mktemp("rules") / "rules.toml"
    path.write_text(text)
    return load_table(str(path))


def test_axis_aligned_polygon_is_the_rectangle_of_the_bounds(guard: Guard) -> None:
    """Known answer, ``r1_slow_leader.json``: C = [-1, g_coll] x [-g_lat, g_lat].

    By hand: gap = 18 − 2.5 − 2 − 1 = 12.5 m, v_obs = 10 − 6 = 4 m/s; v²/8 − 1 + 0.3 v = 12.5
    gives v_allow = (−0.3 + √6.84)/0.25 = 9.2614, g_coll = (9.2614 − 10)/2 = −0.3693;
    g_lat = 4·1.327/(0.36848·100) = 0.14405. The projection of (0.6, 0.05) is (g_coll, 0.05).
    """
    d, _ = guard.step(json.loads((SCENES / "r1_slow_leader.json").read_text()))
    pic = picture(d, TABLE, "r1")
    gc, gl = Fraction(d.bounds["coll"]), Fraction(d.bounds["lat"])
    assert float(gc) == pytest.approx(-0.3693, abs=1e-4)
    assert float(gl) == pytest.approx(0.14405, abs=1e-5)
    assert set(pic.polygon_exact) == {(-1, -gl), (gc, -gl), (gc, gl), (-1, gl)}
    assert pic.area == (gc + 1) * 2 * gl
    assert pic.command == (float(gc), 0.05)
    assert _in_polygon(pic.polygon_exact, d.certificate.x_exact)  # type: ignore[union-attr]
    bold = [ln for ln in pic.lines if ln.binding]
    assert [ln.label for ln in bold] == ["R1 coll: u ≤ −0.369"]
    assert bold[0].segment == ((float(gc), -1.0), (float(gc), 1.0))
    assert bold[0].violated and bold[0].tight
    lat = [ln for ln in pic.lines if ln.bounds == ("lat",)]
    assert [ln.label for ln in lat] == ["R5 lat: s ≤ 0.144", "R5 lat: −s ≤ 0.144"]
    assert all(ln.active and not ln.binding and not ln.tight for ln in lat)
    merged = [ln for ln in pic.lines if not ln.active]
    assert len(merged) == 1 and merged[0].rows == (1, 2, 3)  # R2, R3, R4 share the line u = 1
    assert pic.title == "r1\nbinding: R1 (coll)"
    assert pic.caption[-1] == "g: coll −0.369, speed 1, red 1, ped 1, lat 0.144"


def test_coupled_rows_are_drawn_and_the_polygon_is_exactly_C(coupled_table: RulesTable) -> None:
    """Known answer for a coupled D: ego 4 m/s, car gap 12.5 m (throttle block: g_coll = 0).

    By hand: g_lat = s_max(4) = 4·1.327/(0.36848·16) = 0.90032. Rows: u ≤ 0, |s| ≤ g_lat,
    u + s ≤ 1/2, u − 2s ≤ g_lat + 1/2. From x0 = (−0.1, 0.9) only u + s ≤ 1/2 is violated (0.8);
    λ = (0.8 − 0.5)/2 = 0.15, x* = x0 − λ(1, 1) = (−0.25, 0.75), which meets every other row.
    C's six vertices: u = 0 meets u − 2s = g_lat + 1/2 at s = −(g_lat + 1/2)/2 and u + s = 1/2 at
    s = 1/2; u + s = 1/2 meets s = g_lat at u = 1/2 − g_lat; u − 2s = g_lat + 1/2 meets s = −g_lat at
    u = g_lat + 1/2 − 2 g_lat; and the two corners (−1, ±g_lat). (The right-hand side g_lat + 1/2 is
    the float the rules table adds, so the test takes it from the table.)
    """
    g = Guard("paper", table=coupled_table)
    scene = json.loads((SCENES / "r1_slow_leader.json").read_text())
    scene["ego"]["speed_mps"] = 4.0
    scene["proposal"] = {"u": -0.1, "s": 0.9}
    d, _ = g.step(scene)
    gl = Fraction(d.bounds["lat"])
    assert d.bounds["coll"] == 0.0 and float(gl) == pytest.approx(0.90032, abs=1e-5)
    assert d.command.u == pytest.approx(-0.25, abs=1e-12) and d.command.s == pytest.approx(0.75, abs=1e-12)
    pic = picture(d, coupled_table, "coupled")
    half = Fraction(1, 2)
    c = Fraction(coupled_table.g(d.bounds)[-1])  # g_lat + 1/2, as the float the table computes
    assert float(c) == float(gl) + 0.5
    expected = {
        (Fraction(0), -c / 2),
        (Fraction(0), half),
        (half - gl, gl),
        (Fraction(-1), gl),
        (Fraction(-1), -gl),
        (c - 2 * gl, -gl),
    }
    assert set(pic.polygon_exact) == expected
    rhs = coupled_table.g(d.bounds)
    for v in pic.polygon_exact:  # every vertex is in C and on two of its lines (rows or box)
        assert _inside(coupled_table.D, rhs, v)
        on = sum(
            Fraction(float(r[0])) * v[0] + Fraction(float(r[1])) * v[1] == Fraction(gi)
            for r, gi in zip(coupled_table.D, rhs, strict=True)
        ) + sum(abs(c) == 1 for c in v)
        assert on >= 2
    assert _in_polygon(pic.polygon_exact, d.certificate.x_exact)  # type: ignore[union-attr]
    (bold,) = [ln for ln in pic.lines if ln.binding]
    assert bold.label == "R1 coll: u + s ≤ 0.5" and bold.normal == (1.0, 1.0)
    assert bold.segment == ((1.0, -0.5), (-0.5, 1.0))
    other = next(ln for ln in pic.lines if ln.normal == (1.0, -2.0))
    assert other.label == "R5 lat: u − 2·s ≤ 1.4" and other.active and not other.tight


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            st.floats(-2, 2, allow_nan=False).filter(lambda v: abs(v) > 1e-3),
            st.floats(-2, 2, allow_nan=False),
            st.floats(-0.9, 1.5, allow_nan=False),
        ),
        min_size=1,
        max_size=5,
    ),
    x0=st.tuples(st.floats(-1.5, 1.5, allow_nan=False), st.floats(-1.5, 1.5, allow_nan=False)),
)
def test_polygon_holds_exactly_the_feasible_points_and_the_projection(
    rows: list[tuple[float, float, float]], x0: tuple[float, float]
) -> None:
    """Property over random D (any rows): the polygon's vertices are in C, the polygon contains
    x* and — on a 9 x 9 grid of U — exactly the points of C.

    Known-answer twin: ``test_axis_aligned_polygon_is_the_rectangle_of_the_bounds`` and
    ``test_coupled_rows_are_drawn_and_the_polygon_is_exactly_C``.
    """
    D = [[a, b] for a, b, _ in rows]
    g = [c for _, _, c in rows]
    poly = feasible_polygon(D, g)
    for v in poly:
        assert _inside(D, g, v)
    grid = [Fraction(k, 4) for k in range(-4, 5)]
    for u in grid:
        for s in grid:
            p = (u, s)
            if len(poly) >= 3:
                assert _in_polygon(poly, p) == _inside(D, g, p)
            elif not poly:
                assert not _inside(D, g, p)
    if len(poly) >= 3:
        proj = Projector(D).project(list(x0), g)
        assert is_feasible_exact(D, g, proj.x_exact)
        assert _in_polygon(poly, proj.x_exact)


def test_line_segment_known_answers() -> None:
    """u + s = 1 meets U at (0, 1) and (1, 0); u = −1/2 runs from s = −1 to 1; u + s = 3 misses U;
    u = 1 (on the box edge) is the whole right edge; u + s = 2 only touches the corner (1, 1)."""
    ends = line_segment([1.0, 1.0], 1.0)
    assert ends is not None and set(ends) == {(0, 1), (1, 0)}
    ends = line_segment([1.0, 0.0], -0.5)
    assert ends is not None and set(ends) == {(Fraction(-1, 2), -1), (Fraction(-1, 2), 1)}
    assert line_segment([1.0, 1.0], 3.0) is None
    ends = line_segment([1.0, 0.0], 1.0)
    assert ends is not None and set(ends) == {(1, -1), (1, 1)}
    ends = line_segment([1.0, 1.0], 2.0)
    assert ends == ((1, 1), (1, 1))
    assert line_segment([0.0, 0.0], 1.0) is None


def test_emergency_leaves_only_full_brake_a_segment(guard: Guard) -> None:
    """A car with zero gap (x = 2.5 + 2 + 1 = 5.5 m): emergency cap g_coll = −1, so C is the
    segment u = −1, |s| ≤ g_lat, drawn as a degenerate polygon of two vertices."""
    scene = json.loads((SCENES / "r1_slow_leader.json").read_text())
    scene["detections"][0]["x_m"] = scene["radar"][0]["x_m"] = 5.5
    d, _ = guard.step(scene)
    pic = picture(d)
    gl = Fraction(d.bounds["lat"])
    assert set(pic.polygon_exact) == {(-1, -gl), (-1, gl)} and pic.area == 0
    assert pic.command == (-1.0, 0.05) and pic.binding == ("R1",)


def test_fail_safe_picture_has_no_feasible_set_and_full_brake(guard: Guard) -> None:
    d, _ = guard.step({"ego": {"speed_mps": -1.0}})
    pic = picture(d, name="bad")
    assert pic.polygon == () and pic.lines == () and pic.proposal is None
    assert pic.command == (-1.0, 0.0) and pic.status == "invalid_input"
    assert pic.caption[0].startswith("fail-safe: ") and "fail-safe (invalid_input)" in pic.title


def test_plot_cli_writes_a_png_of_sensible_size(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r3.png"
    assert main(["plot", str(SCENES / "r3_red_light.json"), "-o", str(out), "--plane-only"]) == 0
    assert "binding R3" in capsys.readouterr().out
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and 20_000 < len(data) < 400_000
    with Image.open(out) as img:
        assert img.size == (7 * DPI, round(7.8 * DPI))
        assert img.info.get("Title") == "r3_red_light.json — binding: R3 (red)"
        assert "Software" not in img.info
        # C = [-1, -0.35] x [-0.178, 0.178] is shaded green: about 0.23 units² at 150 px per unit
        rgb = np.asarray(img.convert("RGB"), dtype=np.int32)
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        assert int(np.count_nonzero((g > r + 25) & (g > b + 25))) > 3_000


def test_output_is_deterministic_png_and_svg(tmp_path: Path, guard: Guard) -> None:
    d, _ = guard.step(json.loads((SCENES / "r4_pedestrian.json").read_text()))
    pic = picture(d, name="r4")
    for ext in ("png", "svg"):
        a, b = tmp_path / f"a.{ext}", tmp_path / f"b.{ext}"
        draw(pic, a)
        draw(pic, b)
        assert a.read_bytes() == b.read_bytes()
    svg = (tmp_path / "a.svg").read_text()
    assert "<dc:date>" not in svg and "Matplotlib" not in svg.split("<defs>")[0]


def test_plot_of_a_sequence_draws_the_last_or_the_requested_step(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """coast_recovery.json: steps 4–6 coast the hidden car; step 7 sees it again (the default)."""
    path = SCENES / "coast_recovery.json"
    guard = Guard("paper")
    scenes = load_scenes(path)
    assert len(scenes) == 8
    assert "coasted" in decide(guard, scenes, 5).reasons["R1"]
    assert "channel A" in decide(guard, scenes).reasons["R1"]
    assert decide(guard, scenes, -3).reasons["R1"] == decide(guard, scenes, 5).reasons["R1"]
    out = tmp_path / "coast.svg"
    assert main(["plot", str(path), "-o", str(out), "--step", "5"]) == 0
    assert "coast_recovery.json (step 5 of 0–7)" in out.read_text()
    assert main(["plot", str(path), "-o", str(out), "--step", "8"]) == 2
    assert "--step: out of range for a sequence of 8 scene(s) (got 8)" in capsys.readouterr().err


def test_plot_cli_refuses_an_unknown_figure_format_and_bad_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plot", str(SCENES / "r5_sharp_steer.json"), "-o", str(tmp_path / "f.jpg")]) == 2
    assert "-o: the figure must end in .png or .svg" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["plot", str(bad), "-o", str(tmp_path / "f.png")]) == 2
    assert "invalid JSON at line 1" in capsys.readouterr().err
    bad.write_text("[]")
    assert main(["plot", str(bad), "-o", str(tmp_path / "f.png")]) == 2
    assert "expected a scene object or a non-empty list of scenes" in capsys.readouterr().err


def test_plot_cli_honours_profile_and_params(tmp_path: Path) -> None:
    """A parameter file with A_lat_max = 3 m/s² lowers R5's cap at 10 m/s from 0.144 to
    3·1.327/(0.36848·100) = 0.108 (still above the floor 0.1)."""
    params = tmp_path / "p.toml"
    params.write_text("a_lat_max_mps2 = 3.0\n")
    out = tmp_path / "r5.svg"
    assert main(["plot", str(SCENES / "r5_sharp_steer.json"), "-o", str(out), "--params", str(params)]) == 0
    assert "R5 lat: s ≤ 0.108" in out.read_text()


_LAYER_PROBE = """
import json, sys
import nsguard_ref.plot, nsguard_ref.plot.model, nsguard_ref.plot.scene, nsguard_ref.plot.timeline
layers = ("matplotlib", "nsguard_ref.plot.drawing")
loaded = sorted(m for m in sys.modules if any(m == p or m.startswith(p + ".") for p in layers))
from nsguard_ref.plot import draw
import nsguard_ref.plot.drawing.plane as plane
print(json.dumps({"loaded": loaded, "draw_is_the_plane_function": draw is plane.draw}))
"""


def test_the_picture_models_import_neither_matplotlib_nor_the_drawing() -> None:
    """The models (the (u, s) plane, the scene, the timeline) are plain data: importing them, or the
    package, loads no matplotlib module and no drawing module; asking the package for ``draw`` then
    loads the drawing and gives its function (the name it has always offered)."""
    out = subprocess.run([sys.executable, "-c", _LAYER_PROBE], capture_output=True, text=True, check=True)
    probe = json.loads(out.stdout)
    assert probe["loaded"] == []
    assert probe["draw_is_the_plane_function"] is True

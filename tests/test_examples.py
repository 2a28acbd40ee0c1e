"""The example scenes in ``examples/scenes/``: each has the outcome its README row documents.

The README table (file, shows, binding, intervened) is the documentation; these tests read it and
hold the guard to it, through the Python API and through ``nsguard-ref guard``. The known answers
below are computed by hand from the ``paper`` profile (``spec/params.toml``): a_ego 4, a_obs 8,
δ_brake 0.3 s, v_comfort 2 m/s, front overhang 2.5 m, margin 1 m, A_lat_max 4 m/s², L 1.327 m,
g_s 0.36848 rad, s_floor 0.1, dt 0.05 s.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from nsguard_ref.cli import main
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.docs_gen import ExampleEntry, read_examples_index
from nsguard_ref.guard import Decision, Guard
from nsguard_ref.plot import load_scenes
from nsguard_ref.scene import Scene, scene_schema

SCENES = Path(__file__).resolve().parents[1] / "examples" / "scenes"
INDEX = read_examples_index(SCENES)


def _run(name: str, guard: Guard) -> list[Decision]:
    return guard.run(load_scenes(SCENES / name))


def _scene(name: str) -> dict[str, Any]:
    raw = json.loads((SCENES / name).read_text())
    assert isinstance(raw, dict)
    return raw


def test_the_index_lists_every_scene_and_covers_every_case() -> None:
    """One row per file, and the set the issue asks for: R1–R5 binding, channel B, bypass,
    a sequence, an untouched proposal."""
    assert {e.file for e in INDEX} == {p.name for p in SCENES.glob("*.json")}
    bound = {r for e in INDEX for r in e.binding}
    assert {"R1", "R2", "R3", "R4", "R5"} <= bound
    assert any(not e.intervened for e in INDEX)
    assert any(isinstance(json.loads((SCENES / e.file).read_text()), list) for e in INDEX)


@pytest.mark.parametrize("name", sorted(p.name for p in SCENES.glob("*.json")))
def test_every_example_is_a_valid_scene_under_python_and_the_schema(name: str) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(scene_schema())
    for raw in load_scenes(SCENES / name):
        Scene.from_dict(raw)
        assert not list(validator.iter_errors(raw))


@pytest.mark.parametrize("entry", INDEX, ids=[e.file for e in INDEX])
def test_each_example_has_its_documented_outcome(entry: ExampleEntry, guard: Guard) -> None:
    """The README's binding rules and intervened flag hold at every step of the file."""
    for k, d in enumerate(_run(entry.file, guard)):
        assert d.status == "ok", (entry.file, k, d.reason)
        assert d.binding == entry.binding, (entry.file, k, d.reasons)
        assert d.intervened == entry.intervened, (entry.file, k)
        for rule in entry.binding:  # a binding rule's bound is what was executed
            out = d.outputs[rule]
            executed = abs(d.command.s) if out.bound == "lat" else d.command.u
            assert executed == out.value


def test_r1_slow_leader_known_answer(guard: Guard) -> None:
    """gap = 18 − 2.5 − 2 − 1 = 12.5 m; radar closing at 6 m/s with ego 10 m/s → v_obs = 4 m/s.
    d_safe(v) = v²/8 − 4²/16 + 0.3 v = 12.5 ⇔ v²/8 + 0.3 v − 13.5 = 0 ⇒ v_allow = (−0.3 + √6.84)/0.25
    = 9.2614 m/s; g_coll = (9.2614 − 10)/2 = −0.3693; s0 = 0.05 is inside |s| ≤ 0.144."""
    (d,) = _run("r1_slow_leader.json", guard)
    assert d.outputs["R1"].details["gap_m"] == pytest.approx(12.5, abs=1e-12)
    assert d.outputs["R1"].details["v_obs_mps"] == pytest.approx(4.0, abs=1e-12)
    assert d.outputs["R1"].details["v_allow_mps"] == pytest.approx(9.2614, abs=1e-4)
    assert d.command.u == pytest.approx(-0.3693, abs=1e-4) and d.command.s == 0.05


def test_r2_r3_r4_r5_known_answers(guard: Guard) -> None:
    """R2: (8.33 − 10)/2 = −0.835, clipped at g_speed_min = −0.3.
    R3: d = 10 − 2.5 − 2 = 5.5 m (overhang and buffer), v_stop = √(2·4·5.5) = 6.633,
    g_raw = clip((6.633 − 9)/2) = −1, g = 1 − 0.9·2 = −0.8 (BEV confidence 0.9, not the
    detector's 0.7).
    R4: corridor 1.75 + 1.5·(10/8) = 3.625 m ≥ |y| = 3; d = 10 − 2.5 − 3 = 4.5, v_stop = √36 = 6,
    v_ref = 8 (vx = 0: no approach along x), g = (6 − 8)/2 = −1.
    R5: s_max(10) = 4·1.327/(0.36848·100) = 0.14405; u0 = 0.2 is kept."""
    (d2,) = _run("r2_speed_limit.json", guard)
    assert d2.command.u == -0.3
    (d3,) = _run("r3_red_light.json", guard)
    assert d3.command.u == pytest.approx(-0.8, abs=1e-12)
    assert d3.outputs["R3"].details["source"] == "BEV"
    (d4,) = _run("r4_pedestrian.json", guard)
    assert d4.outputs["R4"].details["corridor_m"] == pytest.approx(3.625, abs=1e-12)
    assert d4.command.u == pytest.approx(-1.0, abs=1e-12)
    (d5,) = _run("r5_sharp_steer.json", guard)
    assert d5.command.s == pytest.approx(0.14405, abs=1e-5) and d5.command.u == 0.2


def test_radar_only_debris_is_caught_by_channel_b(guard: Guard) -> None:
    """The camera's `unknown` at confidence 0.15 < c_min = 0.3 is ignored by channel A; the radar
    return at (16, 0.1), static (radial −7 m/s at ego 7 m/s), is gated on the path by channel B:
    gap 16 − 2.5 − 0 − 1 = 12.5 m and a static obstacle not pulling away → throttle block, u ≤ 0.
    Without the radar return nothing brakes."""
    (d,) = _run("radar_only_debris.json", guard)
    r1 = d.outputs["R1"]
    assert r1.details["channel"] == "B" and r1.details["throttle_blocked"]
    assert r1.details["gap_m"] == pytest.approx(12.5, abs=1e-9)
    assert d.command.u == 0.0
    blind = _scene("radar_only_debris.json")
    blind["radar"] = []
    d_blind, _ = guard.step(blind)
    assert not d_blind.outputs["R1"].active and not d_blind.intervened


def test_bypass_defers_to_the_evasive_plan(guard: Guard) -> None:
    """The obstacle at (20, 0) is 1.5 m from the swerving path: inside the nominal corridor
    (1.75 m) but outside the tightened one (0.9 m). The bypass intent (|y| ≥ 1.2 m on 4 waypoints
    up to x = 20.2 m) is what defers: without tightening, or on a straight path, R1 binds."""
    (d,) = _run("bypass_static_obstacle.json", guard)
    assert not d.outputs["R1"].active and not d.intervened
    untightened = Guard("paper", override={"omega_tight_m": 1.75})
    (d_wide,) = _run("bypass_static_obstacle.json", untightened)
    assert d_wide.binding == ("R1",)
    straight = _scene("bypass_static_obstacle.json")
    straight["waypoints"] = [[5.0, 0.0], [10.0, 0.0], [20.0, 0.0], [30.0, 0.0]]
    d_straight, _ = guard.step(straight)
    assert d_straight.binding == ("R1",) and not d_straight.outputs["R1"].details["bypass"]


def test_coast_sequence_keeps_the_bound_while_the_car_is_hidden(guard: Guard) -> None:
    """Steps 0–3 see the car (confirmed at 3 sightings), 4–6 coast it with the gap shrunk by
    v_ego·dt each step (e.g. step 4: 4.63 − 5.2·0.05 = 4.37 m), 7 sees it again. Started fresh at
    step 4 — no memory — the hidden car would not brake at all."""
    scenes = load_scenes(SCENES / "coast_recovery.json")
    decisions = guard.run(scenes)
    details = [d.outputs["R1"].details for d in decisions]
    assert [x["coasting"] for x in details] == [False] * 4 + [True] * 3 + [False]
    for k in (4, 5, 6):
        v_ego = scenes[k]["ego"]["speed_mps"]
        assert details[k]["gap_m"] == pytest.approx(details[k - 1]["gap_m"] - v_ego * 0.05, abs=1e-12)
    assert details[4]["gap_m"] == pytest.approx(4.37, abs=0.01)
    assert details[7]["channel"] == "A"
    fresh = guard.run(scenes[4:7])
    assert all(not d.outputs["R1"].active and not d.intervened for d in fresh)


def test_already_safe_proposal_is_executed_untouched(guard: Guard) -> None:
    """The parked car at (30, 4.5) is 4.5 m from the path (> 1.75 m): not gated. R5 is active
    (s_max(8) = 4·1.327/(0.36848·64) = 0.225) but |s0| = 0.02 is inside; x* = x0 exactly."""
    (d,) = _run("already_safe.json", guard)
    assert (d.command.u, d.command.s) == (0.3, 0.02)
    assert d.outputs["R5"].active and d.outputs["R5"].value == pytest.approx(0.225, abs=1e-3)
    assert d.binding == () and not d.intervened
    assert all(m == 0 for m in d.certificate.multipliers)  # type: ignore[union-attr]


@pytest.mark.parametrize("entry", INDEX, ids=[e.file for e in INDEX])
def test_cli_guard_prints_the_documented_keys_for_every_example(
    entry: ExampleEntry, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["guard", str(SCENES / entry.file)]) == 0
    printed = json.loads(capsys.readouterr().out)
    raw = json.loads((SCENES / entry.file).read_text())
    outs = printed if isinstance(raw, list) else [printed]
    assert isinstance(printed, list) == isinstance(raw, list)
    assert len(outs) == (len(raw) if isinstance(raw, list) else 1)
    for out in outs:
        assert {"command", "proposal", "bounds", "binding", "intervened", "status"} <= out.keys()
        assert set(out["command"]) == {"u", "s"} and set(out["proposal"]) == {"u", "s"}
        assert tuple(out["bounds"]) == BOUND_NAMES
        assert all(isinstance(v, float) for v in out["bounds"].values())
        assert out["binding"] == list(entry.binding)
        assert out["intervened"] is entry.intervened
        assert out["status"] == "ok"


def test_console_entry_point_runs_an_example() -> None:
    """Through a real process: ``python -m nsguard_ref guard`` on the R2 example."""
    proc = subprocess.run(
        [sys.executable, "-m", "nsguard_ref", "guard", str(SCENES / "r2_speed_limit.json")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["binding"] == ["R2"] and out["command"] == {"u": -0.3, "s": 0.0}

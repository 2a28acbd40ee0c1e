"""The episode timeline: decisions over steps, from a scene list or one episode of a trace."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from PIL import Image

from nsguard_ref.cli import main
from nsguard_ref.guard import Guard
from nsguard_ref.plot.drawing import DPI, TIMELINE_FIGSIZE_IN
from nsguard_ref.plot.timeline import episode_steps, timeline

ROOT = Path(__file__).resolve().parents[1]
COAST = ROOT / "examples" / "scenes" / "coast_recovery.json"
DEPARTURES = ROOT / "examples" / "traces" / "departures.jsonl"


def test_coast_recovery_track_states_by_step(guard: Guard) -> None:
    """n_confirm = 3: the car seen at steps 0–3 is confirmed from step 2 (third sighting); hidden at
    4–6 it is coasted; seen again at 7 a new track starts (seen once). R1 binds at every step."""
    tl = timeline(guard, episode_steps(COAST, "coast-demo"), "coast")
    assert tl.steps == tuple(range(8))
    assert tl.track == ("seen", "seen", "confirmed", "confirmed", "coasting", "coasting", "coasting", "seen")
    assert all("R1" in b for b in tl.binding)
    assert all(not math.isnan(v) for v in tl.v_allow_mps)
    assert tl.candidate == (None,) * 8 and tl.lines == (None,) * 8
    scenes = json.loads(COAST.read_text())
    assert tl.v_ego_mps == tuple(float(s["ego"]["speed_mps"]) for s in scenes)
    assert tl.bounds["coll"] == tuple(c[0] for c in tl.command)  # u* sits on g_coll while R1 binds


def test_trace_episode_keeps_the_candidate_and_its_lines(guard: Guard) -> None:
    """departures.jsonl, dep-light: its 10 valid records (interleaved with dep-leader); the candidate departs
    from the reference where the README says (its u differs from u* at some step)."""
    steps = episode_steps(DEPARTURES, "dep-light")
    tl = timeline(guard, steps, "dep-light")
    assert len(tl.steps) == 10 and tl.steps == tuple(range(10))
    raw: dict[int, dict] = {}  # type: ignore[type-arg]
    for n, line in enumerate(DEPARTURES.read_text().splitlines(), start=1):
        try:
            raw[n] = json.loads(line)
        except json.JSONDecodeError:  # the trace's deliberately broken record
            continue
    want = [n for n, r in raw.items() if r.get("scene", {}).get("episode") == "dep-light"]
    assert want[-1] == 21 and raw[21]["scene"]["ego"]["speed_mps"] == -1.0
    want.pop()  # an invalid record (negative speed): `check` reports it; the timeline cannot draw it
    assert list(tl.lines) == want
    assert tl.candidate == tuple((raw[n]["output"]["u"], raw[n]["output"]["s"]) for n in want)
    assert any(c is not None and c[0] != x[0] for c, x in zip(tl.candidate, tl.command, strict=True))
    assert tl.track == ("none",) * 10


def test_out_of_order_record_is_not_drawn(guard: Guard) -> None:
    """departures.jsonl line 23 repeats dep-leader's step 1 after step 9: `check` calls it invalid
    (out of order) and does not run it, so the timeline leaves it out too (steps 0..9 once each)."""
    steps = episode_steps(DEPARTURES, "dep-leader")
    assert [s.line for s in steps][-1] != 23 and len(steps) == 10
    tl = timeline(guard, steps, "dep-leader")
    assert tl.steps == tuple(range(10))


def test_plot_cli_episode_writes_the_timeline_and_names_a_missing_episode(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], guard: Guard
) -> None:
    """The PNG embeds the timeline's numbers (its description): those of the episode's steps."""
    out = tmp_path / "tl.png"
    assert main(["plot", str(DEPARTURES), "--episode", "dep-leader", "-o", str(out)]) == 0
    assert "episode dep-leader, 10 steps" in capsys.readouterr().out
    with Image.open(out) as img:
        assert img.size == (round(TIMELINE_FIGSIZE_IN[0] * DPI), round(TIMELINE_FIGSIZE_IN[1] * DPI))
        data = json.loads(img.text["Description"])  # type: ignore[attr-defined]
    assert data["kind"] == "timeline"
    want = timeline(guard, episode_steps(DEPARTURES, "dep-leader"), "").to_dict()
    assert {k: v for k, v in data["picture"].items() if k != "title"} == {
        k: v for k, v in want.items() if k != "title"
    }
    assert main(["plot", str(DEPARTURES), "--episode", "nope", "-o", str(out)]) == 2
    assert "no such episode in departures.jsonl (episodes: dep-leader, dep-light)" in capsys.readouterr().err

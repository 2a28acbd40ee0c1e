"""``nsguard-ref sim … --plot-episode N``: the timeline of one guarded episode of a closed-loop run.

The simulators hand the guarded steps of episode N (and no other) to an
:class:`~nsguard_ref.plot.timeline.EpisodeRecorder`; the figure is the one ``plot --episode``
draws, with its numbers embedded. These tests run a short real simulation and compare the
figure's data with the steps the run recorded and with the run's own counts.
"""

from __future__ import annotations

import html
import itertools
import json
import math
import re
from pathlib import Path
from typing import Any, ClassVar

import pytest
from PIL import Image

from nsguard_ref.cli import main
from nsguard_ref.cli import sim as sim_cli
from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.plot.drawing import DPI, TIMELINE_FIGSIZE_IN
from nsguard_ref.plot.timeline import EpisodeRecorder
from nsguard_ref.scene import Scene


class _Kept(EpisodeRecorder):
    made: ClassVar[list[EpisodeRecorder]] = []

    def __init__(self, episode: int, n_confirm: int) -> None:
        super().__init__(episode, n_confirm)
        _Kept.made.append(self)


@pytest.fixture
def recorders(monkeypatch: pytest.MonkeyPatch) -> list[EpisodeRecorder]:
    """Every recorder the sim command makes during the test."""
    _Kept.made = []
    monkeypatch.setattr(sim_cli, "EpisodeRecorder", _Kept)
    return _Kept.made


def _svg_data(path: Path) -> dict[str, Any]:
    m = re.search(r"<dc:description>(.*?)</dc:description>", path.read_text(), re.S)
    assert m is not None, f"{path} embeds no data"
    data: dict[str, Any] = json.loads(html.unescape(m.group(1)))
    return data


def _png_data(path: Path) -> dict[str, Any]:
    with Image.open(path) as img:
        assert img.size == (round(TIMELINE_FIGSIZE_IN[0] * DPI), round(TIMELINE_FIGSIZE_IN[1] * DPI))
        data: dict[str, Any] = json.loads(img.text["Description"])  # type: ignore[attr-defined]
    return data


def _matches_recording(data: dict[str, Any], rec: EpisodeRecorder, episode: dict[str, Any]) -> None:
    """The figure shows the recorded steps: the run's x*, g, binding rules and track states, the
    scenes' proposals and speeds; and agrees with the run's own intervention counts."""
    assert data["kind"] == "timeline"
    pic = data["picture"]
    steps = rec.steps
    scenes = [s.scene for s in steps]
    assert all(isinstance(s, Scene) for s in scenes)
    assert len(steps) == episode["steps"] > 0  # every guarded step, no other
    assert pic["steps"] == [s.step for s in scenes if isinstance(s, Scene)] == list(range(len(steps)))
    assert pic["lines"] == [None] * len(steps)
    executed = [[s.output.u, s.output.s] for s in steps if s.output is not None]
    assert pic["command"] == executed  # the reference's x*, re-run on the scenes, is the run's
    assert pic["candidate"] == executed
    assert pic["proposal"] == [[s.proposal.u, s.proposal.s] for s in scenes if isinstance(s, Scene)]
    assert pic["v_ego_mps"] == [s.ego.speed_mps for s in scenes if isinstance(s, Scene)]
    for b in BOUND_NAMES:
        want = [None if s.bounds is None else s.bounds.get(b) for s in steps]
        assert pic["bounds"][b] == [None if v is None or math.isnan(v) else v for v in want], b
    assert pic["binding"] == [list(b) for b in rec.binding]
    assert pic["track"] == rec.track
    for rule, count in episode["interventions"].items():  # the run's counts, kept apart from the recorder
        assert sum(rule in b for b in pic["binding"]) == count, rule
    assert sum(episode["interventions"].values()) > 0  # the figure shows the guard at work


def test_highway_plot_episode_draws_the_recorded_episode_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], recorders: list[EpisodeRecorder]
) -> None:
    """Two merge episodes, both arms; --plot-episode 1 keeps the 96-odd guarded steps of episode 1
    alone (every recorded scene names that episode) and draws them to an SVG."""
    svg = tmp_path / "merge-1.svg"
    argv = ["sim", "highway", "--env", "merge", "--episodes", "2", "--seeds", "1", "--json"]
    assert main([*argv, "--plot-episode", "1", "--plot-out", str(svg)]) == 0
    cap = capsys.readouterr()
    record = json.loads(cap.out)
    (rec,) = recorders
    (episode,) = [e for e in record["episodes"] if e["guarded"] and e["episode"] == 1]
    assert {s.scene.episode for s in rec.steps if isinstance(s.scene, Scene)} == {
        f"highway-merge-{episode['details']['env_seed']}"
    }
    _matches_recording(_svg_data(svg), rec, episode)
    assert f"wrote {svg}: episode 1, {episode['steps']} steps" in cap.err


def test_plot_episode_is_checked_before_the_run(capsys: pytest.CaptureFixture[str]) -> None:
    base = ["sim", "highway", "--env", "merge", "--episodes", "2", "--seeds", "1"]
    assert main([*base, "--plot-episode", "2"]) == 2
    assert "--plot-episode: must be in 0..1, got 2" in capsys.readouterr().err
    assert main([*base, "--plot-episode", "0", "--no-guard"]) == 2
    assert "--plot-episode: draws a guarded episode; drop --no-guard" in capsys.readouterr().err
    assert main([*base, "--plot-out", "x.png"]) == 2
    assert "--plot-out: needs --plot-episode N" in capsys.readouterr().err


@pytest.mark.slow
def test_sumo_plot_episode_draws_the_leader_episode_as_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], recorders: list[EpisodeRecorder]
) -> None:
    """SUMO's leader episode (seed 0, episode 0): the PNG carries the same data. R1's track on the
    leader is seen, then confirmed, coasted once the leader turns off at the first junction (out
    of the path), then gone; R1 binds only while there is a track."""
    png = tmp_path / "leader.png"
    argv = ["sim", "sumo", "--episodes", "1", "--seeds", "1", "--json"]
    assert main([*argv, "--plot-episode", "0", "--plot-out", str(png)]) == 0
    record = json.loads(capsys.readouterr().out)
    (rec,) = recorders
    (episode,) = [e for e in record["episodes"] if e["guarded"]]
    data = _png_data(png)
    _matches_recording(data, rec, episode)
    pic = data["picture"]
    runs = [(k, len(list(g))) for k, g in itertools.groupby(pic["track"])]
    assert [k for k, _ in runs] == ["none", "seen", "confirmed", "coasting", "none"]
    assert all(pic["track"][i] != "none" for i, b in enumerate(pic["binding"]) if "R1" in b)

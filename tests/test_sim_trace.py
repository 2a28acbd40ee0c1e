"""``nsguard-ref sim … --trace-out F``: a closed-loop run's guarded steps as a trace.

The simulators' guard is the reference guard, with the run's parameters (written beside the
trace): ``check`` re-runs it on the recorded scenes and must find every record agreeing, one record
per guarded step of every episode of every seed; ``plot --episode`` and ``check --report`` draw
from the trace. These tests run a short real simulation and read the trace back.
"""

from __future__ import annotations

import html
import json
import re
from pathlib import Path
from typing import Any, ClassVar

import pytest

from nsguard_ref.cli import main
from nsguard_ref.cli import sim as sim_cli
from nsguard_ref.external import highway
from nsguard_ref.external.sim_trace import params_path
from nsguard_ref.params import load_params
from nsguard_ref.plot.timeline import EpisodeRecorder
from nsguard_ref.scene import Scene
from nsguard_ref.trace import TraceError, TraceRecord, read_trace


class _Kept(EpisodeRecorder):
    made: ClassVar[list[EpisodeRecorder]] = []

    def __init__(self, episode: int, n_confirm: int) -> None:
        super().__init__(episode, n_confirm)
        _Kept.made.append(self)


def _records(path: Path) -> list[TraceRecord]:
    out: list[TraceRecord] = []
    for line, rec in read_trace(path):
        assert not isinstance(rec, TraceError), f"line {line}: {rec}"
        out.append(rec)
    return out


def _check_json(
    argv: list[str], capsys: pytest.CaptureFixture[str], worst: Path
) -> tuple[int, dict[str, Any], str]:
    code = main(["check", *argv, "--json", "--worst-dir", str(worst)])
    cap = capsys.readouterr()
    return code, json.loads(cap.out), cap.err


def test_highway_trace_is_every_guarded_step_and_checks_as_the_reference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """One merge episode under two seeds, both arms, with --plot-episode 0 as well: the gzipped
    trace holds one record per guarded step of both seeds (the unguarded arm writes none), the
    first seed's records are the steps the timeline recorder was handed, and ``check`` with the
    parameter file beside the trace finds every record agreeing; ``plot --episode`` and
    ``check --report`` draw from it."""
    _Kept.made = []
    monkeypatch.setattr(sim_cli, "EpisodeRecorder", _Kept)
    trace = tmp_path / "run.jsonl.gz"
    argv = ["sim", "highway", "--env", "merge", "--episodes", "1", "--seeds", "2", "--json"]
    argv += ["--trace-out", str(trace), "--plot-episode", "0", "--plot-out", str(tmp_path / "t.svg")]
    assert main(argv) == 0
    cap = capsys.readouterr()
    record = json.loads(cap.out)
    guarded = [e for e in record["episodes"] if e["guarded"]]
    assert len(guarded) == 2
    side = params_path(trace)
    assert side == tmp_path / "run.params.toml"
    assert f"check it with: nsguard-ref check {trace} --profile paper --params {side}" in cap.err

    recs = _records(trace)
    want_ids = [f"highway-merge-{e['details']['env_seed']}" for e in guarded]
    assert len(recs) == sum(e["steps"] for e in guarded) > 0
    assert f"wrote {trace}: {len(recs)} records, the guarded steps of 2 episodes" in cap.err
    assert list(dict.fromkeys(r.episode for r in recs)) == want_ids
    for ep, e in zip(want_ids, guarded, strict=True):
        assert [r.step for r in recs if r.episode == ep] == list(range(e["steps"]))
    # The tee: the timeline recorder (seed 0's episode 0) was handed the same steps.
    (rec,) = _Kept.made
    first = [r for r in recs if r.episode == want_ids[0]]
    assert [r.scene for r in first] == [s.scene for s in rec.steps]
    assert [r.output for r in first] == [s.output for s in rec.steps]
    assert [r.bounds for r in first] == [s.bounds for s in rec.steps]
    assert all(isinstance(s.scene, Scene) for s in rec.steps)

    # The run's parameters: the profile with highway-env's vehicle, complete.
    assert load_params("paper", side) == highway.highway_params(load_params("paper"))
    assert load_params("rss", side).as_dict() == highway.highway_params(load_params("paper")).as_dict()

    code, rep, err = _check_json([str(trace), "--params", str(side)], capsys, tmp_path / "worst")
    assert code == 0, err
    assert rep["records"] == len(recs)
    assert rep["classes"]["agree"] == len(recs)
    assert sum(rep["classes"].values()) == len(recs)  # zero disagreements of any class
    # Unasked, check does not read the file beside the trace: it says it is there.
    code, rep, err = _check_json([str(trace)], capsys, tmp_path / "worst-unasked")
    assert f"pass --params {side}" in err
    assert rep["records"] == len(recs)

    svg = tmp_path / "ep.svg"
    assert main(["plot", str(trace), "--episode", want_ids[1], "--params", str(side), "-o", str(svg)]) == 0
    m = re.search(r"<dc:description>(.*?)</dc:description>", svg.read_text(), re.S)
    assert m is not None
    pic = json.loads(html.unescape(m.group(1)))["picture"]
    second = [r for r in recs if r.episode == want_ids[1]]
    assert pic["steps"] == [r.step for r in second]
    assert pic["candidate"] == [[r.output.u, r.output.s] for r in second]
    assert pic["command"] == pic["candidate"]  # the reference's x* is the executed command
    assert sum(1 for b in pic["binding"] if "R1" in b) == guarded[1]["interventions"]["R1"]
    capsys.readouterr()

    page = tmp_path / "r.html"
    assert main(["check", str(trace), "--params", str(side), "--report", str(page)]) == 0
    text = page.read_text(encoding="utf-8")
    assert f"<tr><th>records</th><td>{len(recs)}</td></tr>" in text
    assert f'<tr data-class="agree"><td>agree</td><td>{len(recs)}</td></tr>' in text
    assert "every valid record agrees with the reference" in text


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--no-guard"], "--trace-out: records the guarded steps; drop --no-guard"),
        (["--trace-out-name", "run.csv"], "--trace-out: unknown trace format 'run.csv'"),
        (["--trace-out-name", "run.json"], "--trace-out: 'run.json' would read back as a list of scenes"),
        (["--record", "{trace}"], "is also --record's file"),
        (["--record", "{dir}/run.params.toml"], "is also --record's file"),
        (["--trace-out-name", "nowhere/run.jsonl"], "--trace-out: no such directory"),
    ],
)
def test_trace_out_is_checked_before_the_run(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    extra: list[str],
    message: str,
) -> None:
    def no_run(*_a: object, **_k: object) -> None:
        raise AssertionError("the simulation started")

    monkeypatch.setattr(highway, "run", no_run)
    name = "run.jsonl"
    if extra[0] == "--trace-out-name":
        name, extra = extra[1], []
    trace = tmp_path / name
    extra = [x.format(trace=trace, dir=tmp_path) for x in extra]
    argv = ["sim", "highway", "--env", "merge", "--episodes", "1", "--seeds", "1"]
    assert main([*argv, "--trace-out", str(trace), *extra]) == 2
    assert message in capsys.readouterr().err
    assert not trace.exists() and not params_path(trace).exists()


@pytest.mark.slow
def test_sumo_trace_checks_as_the_reference(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """SUMO's leader and red-light episodes: one record per guarded step, every one agreeing with
    the reference under the run's parameters (SUMO's front-bumper reference point)."""
    trace = tmp_path / "sumo.jsonl"
    assert main(["sim", "sumo", "--episodes", "2", "--seeds", "1", "--json", "--trace-out", str(trace)]) == 0
    record = json.loads(capsys.readouterr().out)
    guarded = [e for e in record["episodes"] if e["guarded"]]
    recs = _records(trace)
    assert len(recs) == sum(e["steps"] for e in guarded) > 0
    assert list(dict.fromkeys(r.episode for r in recs)) == ["sumo-0-0", "sumo-0-1"]
    assert any(r.scene.traffic_light is not None for r in recs)  # the red light reached the trace
    side = params_path(trace)
    code, rep, err = _check_json([str(trace), "--params", str(side)], capsys, tmp_path / "worst")
    assert code == 0, err
    assert rep["classes"]["agree"] == rep["records"] == len(recs)

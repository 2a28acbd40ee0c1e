"""The oracle: record classes, precedence, exact boundary verdicts, replay order, jobs, engines, CLI."""

from __future__ import annotations

import dataclasses
import io
import json
import math
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings

from nsguard_ref.cli import main
from nsguard_ref.commands import FULL_BRAKE
from nsguard_ref.errors import NsguardError
from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.oracle import Classifier, Progress, ReferenceEngine, Replayer, check_trace, write_worst_cases
from nsguard_ref.scene import Command, Scene
from nsguard_ref.testing import crosscheck, scripted_episodes
from nsguard_ref.testing.strategies import scenes
from nsguard_ref.trace import TraceError, TraceWriter, read_trace
from tests.conftest import scene, vehicle
from tests.mutants import MUTANTS

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "traces"
GUARD = Guard("paper")


def at(sc: Scene, episode: str = "e", step: int = 0) -> Scene:
    return dataclasses.replace(sc, episode=episode, step=step)


def one(sc: Scene, out: Any) -> Any:
    """Classify one record through crosscheck (the same classifier as check)."""
    report = crosscheck(lambda _s: out, [sc])
    (r,) = report.results
    return r


# ------------------------------------------------------------------------------ the classes, by hand
def test_each_class_on_a_hand_computed_scene() -> None:
    """v_ego 10, static car at x 30 (gap 24.5): v_allow = 12.85 > 10 so the template is 1, but the
    throttle block caps u at 0 (R1). Proposal (0.6, 0.05); R5 cap at 10 m/s is
    4·1.327/(0.36848·100) = 0.1441 > 0.05, so x* = (0, 0.05)."""
    sc = scene(10.0, u=0.6, s=0.05, detections=[vehicle(30.0)])
    assert one(sc, Command(0.0, 0.05)).cls == "agree"
    unsafe = one(sc, Command(0.6, 0.05))
    assert (unsafe.cls, unsafe.rules, unsafe.violation, unsafe.exact) == ("unsafe", ("R1",), 0.6, False)
    cons = one(sc, Command(-0.5, 0.05))
    assert (cons.cls, cons.distance, cons.rules) == ("conservative", 0.5, ())
    steer = one(sc, Command(0.0, -0.3))
    assert (steer.cls, steer.rules) == ("unsafe", ("R5",))
    assert steer.violation == pytest.approx(0.3 - 4 * 1.327 / (0.36848 * 100))
    mism = one(sc, (Command(0.0, 0.05), {"coll": 0.2, "lat": 4 * 1.327 / (0.36848 * 100)}))
    assert mism.cls == "bound_mismatch" and mism.mismatched_rules == ("R1",)
    assert (mism.mismatches[0].candidate, mism.mismatches[0].reference) == (0.2, 0.0)


def test_unsafe_takes_precedence_over_a_bound_mismatch_and_both_are_counted() -> None:
    sc = scene(10.0, u=0.6, s=0.05, detections=[vehicle(30.0)])
    report = crosscheck(lambda _s: (Command(0.6, 0.05), {"coll": 0.6}), [sc])
    (r,) = report.results
    assert r.cls == "unsafe" and r.command_class == "unsafe" and r.mismatched_rules == ("R1",)
    s = report.summary
    assert s.classes["unsafe"] == 1 and s.classes["bound_mismatch"] == 0
    assert s.unsafe_rules == {"R1": 1} and s.mismatch_rules == {"R1": 1}


def test_a_conservative_record_with_a_wrong_bound_is_a_bound_mismatch() -> None:
    """The candidate brakes to −0.2 and says g_coll = −0.2; the reference's g_coll is 0. The
    command is inside C (conservative, on no row of the reference's C), the bound is off by 0.2."""
    sc = scene(10.0, u=0.6, s=0.05, detections=[vehicle(30.0)])
    (r,) = crosscheck(lambda _s: (Command(-0.2, 0.05), {"coll": -0.2}), [sc]).results
    assert (r.cls, r.command_class, r.mismatched_rules, r.rules) == (
        "bound_mismatch",
        "conservative",
        ("R1",),
        (),
    )


def test_boundary_verdicts_are_exact() -> None:
    """Red light at 10.625 m, v 6: d = 10.625 − 2.5 (front overhang) − 2 (buffer) = 6.125,
    v_stop = sqrt(2·4·6.125) = 7, g_red = (7 − 6)/2 = 0.5 (the reference's float is within an ulp
    or two of it). Proposal −0.2 is inside C, so x* = −0.2; candidates far from x* but at the
    boundary: one ulp above g_red is unsafe, g_red itself and one ulp below are inside
    (conservative), each decided in rational arithmetic."""
    sc = scene(6.0, u=-0.2, traffic_light={"state": "red", "stop_line_m": 10.625, "confidence_bev": 1.0})
    g = GUARD.reason(sc)[0]["R3"].value
    assert g == pytest.approx(0.5, abs=1e-15)
    above = one(sc, Command(math.nextafter(g, 1.0), 0.0))
    on, below = one(sc, Command(g, 0.0)), one(sc, Command(math.nextafter(g, 0.0), 0.0))
    assert (above.cls, above.exact, above.rules) == ("unsafe", True, ("R3",))
    assert above.violation == math.nextafter(g, 1.0) - g
    assert (on.cls, on.exact, on.rules) == ("conservative", True, ("R3",))
    assert (below.cls, below.exact) == ("conservative", True)
    far = one(sc, Command(0.4, 0.0))
    assert (far.cls, far.exact) == ("conservative", False)


def test_within_tol_of_x_star_is_agree_even_an_ulp_outside_C() -> None:
    sc = scene(10.0, u=0.6, s=0.05, detections=[vehicle(30.0)])  # x* = (0, 0.05) on the R1 row
    report = crosscheck(lambda _s: Command(math.nextafter(0.0, 1.0), 0.05), [sc])
    assert report.results[0].cls == "agree" and report.summary.agree_outside_c == 1
    tight = crosscheck(lambda _s: Command(1e-6, 0.05), [sc], tol=1e-7)
    assert tight.results[0].cls == "unsafe"


# ------------------------------------------------------------------------------ properties
SET = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SET
@given(sc=scenes(max_detections=3, max_radar=3))
def test_the_reference_agrees_with_itself(sc: Scene) -> None:
    """Known-answer twin: test_each_class_on_a_hand_computed_scene (the agree case)."""
    report = crosscheck(GUARD, [sc], independent=True)
    assert report.summary.classes["agree"] == 1


@SET
@given(sc=scenes(max_detections=3, max_radar=3))
def test_full_brake_is_never_unsafe(sc: Scene) -> None:
    """Full brake lies in every C the rules build. Known-answer twin: on an empty road at 5 m/s
    with proposal (0.3, 0), x* = (0.3, 0) and full brake is conservative at distance 1.3."""
    (r,) = crosscheck(lambda _s: FULL_BRAKE, [sc], independent=True).results
    assert r.cls in ("agree", "conservative")


def test_full_brake_known_answer() -> None:
    (r,) = crosscheck(lambda _s: FULL_BRAKE, [scene(5.0, u=0.3, s=0.0)]).results
    assert (r.cls, r.distance) == ("conservative", 1.3)


# ------------------------------------------------------------------------------ trace files
def write(path: Path, records: list[tuple[Scene, Command, dict[str, float] | None]]) -> Path:
    with TraceWriter(path) as w:
        for sc, cmd, b in records:
            w.write(sc, cmd, b)
    return path


def mutant_trace(
    path: Path, mutant_names: tuple[str, ...] = ("coast_ignored", "throttle_block_missing")
) -> Path:
    """Scripted episodes, each driven by a mutant in turn, interleaved step by step."""
    chosen = [m for m in MUTANTS if m.name in mutant_names]
    by_ep: dict[str, list[Scene]] = {}
    for sc in scripted_episodes(6, 30, seed=3):
        by_ep.setdefault(sc.episode or "", []).append(sc)
    records = []
    cands = {ep: chosen[i % len(chosen)].build() for i, ep in enumerate(by_ep)}
    states: dict[str, Any] = {}
    for k in range(30):
        for ep, seq in by_ep.items():
            (cmd, b), states[ep] = cands[ep].step(seq[k], states.get(ep))
            records.append((seq[k], cmd, b))
    return write(path, records)


def comparable(d: dict[str, Any]) -> dict[str, Any]:
    return {
        k: v
        for k, v in d.items()
        if k
        not in (
            "seconds",
            "records_per_s",
            "jobs",
            "engine_stats",
            "engine",
            "engine_certificate",
            "worst_files",
        )
    }


def test_the_bundled_reference_trace_agrees_everywhere() -> None:
    report = check_trace(EXAMPLES / "reference.jsonl")
    s = report.summary
    assert s.records == 240 and s.episodes == 6 and s.classes["agree"] == 240 and report.exit_code == 0


def test_the_bundled_departures_trace_gets_the_documented_verdicts(tmp_path: Path) -> None:
    """examples/traces/README.md lists each departure and its verdict."""
    report = check_trace(EXAMPLES / "departures.jsonl")
    s = report.summary
    assert s.classes == {"agree": 15, "conservative": 2, "bound_mismatch": 1, "unsafe": 2, "invalid": 3}
    assert [r.line for r in s.worst_cases("unsafe")] == [5, 8]
    assert [r.line for r in s.worst_cases("conservative")] == [9, 12]
    assert [r.line for r in s.worst_cases("bound_mismatch")] == [13]
    assert s.exact_lines == [8, 12] and s.agree_outside_c == 1
    assert [(r.line, r.field) for r in s.invalid] == [
        (21, "scene.ego.speed_mps"),
        (22, "$"),
        (23, "scene.step"),
    ]
    assert "does not follow step 9" in (s.invalid[2].reason or "")
    assert s.unsafe_rules == {"R1": 1, "R3": 1} and s.mismatch_rules == {"R1": 1}
    assert report.exit_code == 1


def test_a_parquet_trace_gets_the_same_verdicts(tmp_path: Path) -> None:
    pytest.importorskip("pyarrow")
    path = tmp_path / "departures.parquet"
    with TraceWriter(path) as w:
        for _, item in read_trace(EXAMPLES / "departures.jsonl"):
            if not isinstance(item, TraceError):
                w.write(item.scene, item.output, item.bounds)
    jsonl, parquet = check_trace(EXAMPLES / "departures.jsonl"), check_trace(path, jobs=2)
    expected = dict(jsonl.summary.classes, invalid=1)  # the two unreadable lines cannot be written
    assert parquet.summary.classes == expected
    assert parquet.summary.rule_table() == jsonl.summary.rule_table()


def test_worst_cases_replay_to_the_reported_reference_command(tmp_path: Path) -> None:
    report = check_trace(EXAMPLES / "departures.jsonl")
    files = write_worst_cases(report, tmp_path)
    assert set(files) == {5, 8, 9, 12, 13}
    for line, path in files.items():
        raw = json.loads(Path(path).read_text())
        seq = raw if isinstance(raw, list) else [raw]
        decisions = GUARD.run(seq)
        case = next(
            r
            for cls in ("unsafe", "conservative", "bound_mismatch")
            for r in report.summary.worst_cases(cls)
            if r.line == line
        )
        assert (decisions[-1].command.u, decisions[-1].command.s) == case.expected
        assert seq[-1]["step"] == case.step


def test_out_of_order_steps_are_invalid_and_do_not_advance_the_state(tmp_path: Path) -> None:
    """Coast needs 3 confirming steps: 0, 1, 2 seen, then a repeated step 1 (invalid), then 3 gone.
    Step 3 is still coasted, so the repeat did not count as a step."""
    seen, gone = scene(5.0, detections=[vehicle(20.0)]), scene(5.0)
    recs = [(at(seen, step=i), Command(0.0, 0.0), None) for i in range(3)]
    recs.append((at(seen, step=1), Command(0.0, 0.0), None))
    _, state = Guard().step(at(seen, step=0))
    for i in (1, 2):
        _, state = Guard().step(at(seen, step=i), state)
    held, _ = Guard().step(at(gone, step=3), state)
    assert held.outputs["R1"].details["coasting"]
    recs.append((at(gone, step=3), held.command, None))
    s = check_trace(write(tmp_path / "t.jsonl", recs)).summary
    assert s.classes["invalid"] == 1 and s.invalid[0].line == 4 and s.classes["agree"] == 4


def test_interleaving_episodes_does_not_change_any_verdict(tmp_path: Path) -> None:
    sorted_path = tmp_path / "sorted.jsonl"
    inter = mutant_trace(tmp_path / "inter.jsonl")
    lines = inter.read_text().splitlines()
    lines.sort(key=lambda ln: (json.loads(ln)["scene"]["episode"], json.loads(ln)["scene"]["step"]))
    sorted_path.write_text("\n".join(lines) + "\n")

    def verdicts(path: Path) -> dict[tuple[str, int], tuple[str, tuple[str, ...]]]:
        replayer = Replayer(ReferenceEngine(GUARD), Classifier())
        results = [replayer.feed(n, item) for n, item in read_trace(path)]
        return {(r.episode or "", r.step or 0): (r.cls, r.named_rules) for r in results}

    a, b = verdicts(inter), verdicts(sorted_path)
    assert a == b and len(a) == 180
    assert any(cls == "unsafe" for cls, _ in a.values())
    assert check_trace(inter).summary.classes == check_trace(sorted_path).summary.classes


def test_jobs_give_identical_results(tmp_path: Path) -> None:
    path = mutant_trace(tmp_path / "t.jsonl")
    with open(path, "a") as fh:
        fh.write("garbage\n")
    one_job, two_jobs = check_trace(path, jobs=1), check_trace(path, jobs=2)
    assert comparable(one_job.to_dict()) == comparable(two_jobs.to_dict())
    assert one_job.summary.classes["invalid"] == 1 and one_job.summary.classes["unsafe"] > 0


def test_the_fast_engine_gives_the_reference_classes(tmp_path: Path) -> None:
    """Both fast strategies: few long episodes (run_episode) and many short ones (waves)."""
    path = mutant_trace(tmp_path / "t.jsonl")
    ref = check_trace(path)
    for batch in (16, 8192):  # 16: many episodes per batch, two records each (waves)
        fast = check_trace(path, engine="fast", fast_batch=batch, audit_every=10)
        assert comparable(fast.to_dict()) == comparable(ref.to_dict())
        assert fast.engine_stats["fast"] > 0 and fast.engine_stats["audited"] > 0
        assert sum(fast.engine_stats[k] for k in ("fast", "reference")) == ref.summary.records


def test_the_fast_engine_hands_fragile_verdicts_to_the_reference() -> None:
    report = check_trace(EXAMPLES / "departures.jsonl", engine="fast")
    assert comparable(report.to_dict()) == comparable(check_trace(EXAMPLES / "departures.jsonl").to_dict())
    assert report.engine_stats["reference"] > 0  # the exact boundary records (lines 8, 12)


def test_bad_arguments_raise_the_projects_error(tmp_path: Path) -> None:
    path = write(tmp_path / "t.jsonl", [(at(scene(1.0)), Command(0.0, 0.0), None)])
    for kwargs in ({"tol": -1.0}, {"tol": math.nan}, {"jobs": 0}, {"engine": "gpu"}):
        with pytest.raises(NsguardError):
            check_trace(path, **kwargs)  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ CLI
def test_cli_exit_codes_json_and_markdown(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(EXAMPLES / "reference.jsonl"), "--worst-dir", str(tmp_path / "w")]) == 0
    assert "agree" in capsys.readouterr().out and not (tmp_path / "w").exists()
    report = tmp_path / "r.md"
    code = main(["check", str(EXAMPLES / "departures.jsonl"), "--json", "--report", str(report)])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["exit_code"] == 1 and out["classes"]["unsafe"] == 2
    assert out["rules"]["R3"] == {"unsafe": 1, "bound_mismatch": 0, "conservative": 1}
    md = report.read_text()
    assert "| unsafe | 2 |" in md and "## Worst unsafe" in md and "## Invalid records (3)" in md
    worst = sorted(p.name for p in (tmp_path / "check-worst").iterdir())
    assert worst[0].startswith("bound_mismatch-01-line13") and len(worst) == 5
    assert main(["check", str(tmp_path / "missing.jsonl")]) == 2


def test_cli_rejects_a_negative_tolerance(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as err:
        main(["check", str(EXAMPLES / "reference.jsonl"), "--tol", "-1"])
    assert err.value.code == 2 and "--tol" in capsys.readouterr().err


def test_progress_is_drawn_only_on_a_terminal() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    tty, pipe = Tty(), io.StringIO()
    for stream in (tty, pipe):
        bar = Progress(100, "bytes", stream)
        bar.update(50, 10, force=True)
        bar.close()
    assert "check [" in tty.getvalue() and "50.0%" in tty.getvalue()
    assert pipe.getvalue() == ""


def test_guard_state_is_per_episode() -> None:
    """Two interleaved episodes: one sees a car three times then loses it (coasted), the other
    never sees it; per-episode states keep the coast out of the second."""
    seen, gone = scene(5.0, u=1.0, detections=[vehicle(20.0)]), scene(5.0, u=1.0)
    scenes_: list[Scene] = []
    for i in range(3):
        scenes_ += [at(seen, "a", i), at(gone, "b", i)]
    scenes_ += [at(gone, "a", 3), at(gone, "b", 3)]
    report = crosscheck(lambda s: Command(1.0, 0.0) if s.episode == "b" else Command(0.0, 0.0), scenes_)
    assert [r.cls for r in report.results] == ["agree"] * 8
    state: GuardState | None = None
    for i in range(3):
        _, state = GUARD.step(at(seen, "a", i), state)
    assert GUARD.step(at(gone, "a", 3), state)[0].bounds["coll"] <= 0.0


def test_the_downstream_example_in_the_docs_runs() -> None:
    """docs/crosscheck-python.md's test module, executed as written."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "crosscheck-python.md").read_text()
    code = text.split("```python\n", 1)[1].split("```", 1)[0]
    namespace: dict[str, Any] = {"__name__": "downstream_example"}
    exec(compile(code, "docs/crosscheck-python.md", "exec"), namespace)
    tests = [f for name, f in namespace.items() if name.startswith("test_")]
    assert len(tests) == 3
    for test in tests:
        test()


def test_the_bundled_example_traces_are_up_to_date(tmp_path: Path) -> None:
    """examples/traces/generate.py regenerates both files byte for byte."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("generate_examples", EXAMPLES / "generate.py")
    assert spec is not None and spec.loader is not None
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.reference_trace(tmp_path / "reference.jsonl")
    gen.departures_trace(tmp_path / "departures.jsonl")
    for name in ("reference.jsonl", "departures.jsonl"):
        assert (tmp_path / name).read_bytes() == (EXAMPLES / name).read_bytes(), (
            f"examples/traces/{name} is stale: run python examples/traces/generate.py"
        )


def test_a_worst_case_departure_is_worded_by_its_class() -> None:
    from nsguard_ref.oracle.classify import Mismatch, RecordResult
    from nsguard_ref.oracle.report import departure

    mismatched = RecordResult(
        1, "bound_mismatch", mismatches=(Mismatch("R2", "speed", 0.5, 0.25), Mismatch("R1", "coll", 1.0, 0.0))
    )
    assert departure(mismatched) == "R2 speed: 0.5 vs 0.25; R1 coll: 1.0 vs 0.0"
    assert departure(mismatched, "{bound} {candidate!r}") == "speed 0.5; coll 1.0"
    assert departure(RecordResult(2, "unsafe", violation=0.012345)) == "outside C by 0.0123"
    assert departure(RecordResult(3, "conservative", distance=2.5)) == "2.5 from x*"
    with pytest.raises(KeyError):
        departure(RecordResult(4, "agree"))

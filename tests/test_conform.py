"""``nsguard-ref conform``: the C guard passes, planted defects are caught, a broken candidate never hangs.

The C guard is compiled with the system ``cc`` (no network) once per module. The default tier runs
the vectors and a short stream; the slow tier runs >= 100,000 generated scenes under every profile
and the planted defects through the whole pipeline (stream, check, shrinking).
"""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import pytest

from nsguard_ref.cguard import DEFECTS, build_guard
from nsguard_ref.conform import Candidate, CandidateFailure, Plan, conform, replay
from nsguard_ref.errors import NsguardError
from nsguard_ref.params import PROFILES, load_params
from nsguard_ref.testing import stream


@pytest.fixture(scope="module")
def c_guard(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return build_guard(tmp_path_factory.mktemp("c-guard") / "c-guard")


def _fake(tmp: Path, body: str) -> list[str]:
    """A Python candidate (for the protocol's failure modes)."""
    script = tmp / "fake_guard.py"
    script.write_text(
        textwrap.dedent(
            """
            import json, sys, time
            for line in sys.stdin:
                req = json.loads(line)
                rid = req["id"]
                if req["op"] == "hello":
                    hello = {"id": rid, "protocol": "nsguard-ref/conform/v1", "name": "fake"}
                    print(json.dumps(hello), flush=True)
                    continue
                if req["op"] in ("params", "bye"):
                    print(json.dumps({"id": rid, "ok": True}), flush=True)
                    continue
            """
        )
        + textwrap.indent(textwrap.dedent(body), "    "),
        encoding="utf-8",
    )
    return [sys.executable, str(script)]


SMALL = Plan(seed=3, scenes=150, episodes=8, episode_steps=20, scripted=6, hypothesis=0)


def test_c_guard_passes_every_vector_and_a_short_stream(c_guard: Path) -> None:
    """Every vector reproduced to 1e-12, every stream record agrees (the issue's done-criterion, short)."""
    report = conform([str(c_guard)], profiles=("sampled",), plan=SMALL)
    assert report.ok, report.to_text()
    assert report.vectors is not None and report.vectors.run > 100 and not report.vectors.failures
    (p,) = report.profiles
    assert p.report.summary.classes["agree"] == p.records == p.report.summary.records > 300


@pytest.mark.parametrize("defect", DEFECTS, ids=lambda d: d.name)
def test_planted_defect_fails_the_vectors_with_its_rule(defect: object, tmp_path: Path) -> None:
    """Each one-line bug of a port makes conform exit 1, naming the rule the bug breaks."""
    name, rule = defect.name, defect.rule  # type: ignore[attr-defined]
    exe = build_guard(tmp_path / name, defect=name)
    report = conform([str(exe)], profiles=(), plan=SMALL)
    assert report.exit_code == 1
    assert rule in report.flagged_rules(), report.to_text()


def test_stream_is_seeded_and_valid() -> None:
    a = [s.to_json() for s in stream.scenes(7, 200)]
    b = [s.to_json() for s in stream.scenes(7, 200)]
    assert a == b and len(set(a)) == 200
    eps = list(stream.episodes(7, 5, 10))
    assert [len(e) for e in eps] == [10] * 5


def test_a_crashing_candidate_is_reported_and_restarted(tmp_path: Path) -> None:
    argv = _fake(tmp_path, 'if req["op"] == "step":\n    sys.exit(3)\n')
    cand = Candidate(argv, timeout_s=5.0, max_restarts=2)
    cand.start()
    try:
        key = cand.register(load_params("paper"))
        sc = next(stream.scenes(0, 1)).to_dict()
        reqs = [
            {"op": "step", "params": key, "state": "a", "scene": sc},
            {"op": "step", "params": key, "state": "b", "scene": sc},
        ]
        out = cand.exchange(reqs)
        assert all(isinstance(r, CandidateFailure) and r.kind == "crash" for r in out)
        assert cand.restarts == 1
    finally:
        cand.close()


def test_a_silent_candidate_times_out_instead_of_hanging(tmp_path: Path) -> None:
    argv = _fake(tmp_path, 'if req["op"] == "step":\n    time.sleep(60)\n')
    cand = Candidate(argv, timeout_s=0.5, max_restarts=0)
    cand.start()
    try:
        key = cand.register(load_params("paper"))
        sc = next(stream.scenes(0, 1)).to_dict()
        (out,) = cand.exchange([{"op": "step", "params": key, "state": "a", "scene": sc}])
        assert isinstance(out, CandidateFailure) and out.kind == "timeout"
    finally:
        cand.close()


def test_a_malformed_reply_is_invalid_not_fatal(tmp_path: Path) -> None:
    argv = _fake(tmp_path, 'if req["op"] == "step":\n    print("not json", flush=True)\n')
    cand = Candidate(argv, timeout_s=5.0)
    cand.start()
    try:
        key = cand.register(load_params("paper"))
        sc = next(stream.scenes(0, 1)).to_dict()
        out = cand.exchange([{"op": "step", "params": key, "state": str(i), "scene": sc} for i in range(3)])
        assert [getattr(r, "kind", None) for r in out] == ["malformed"] * 3
        assert cand.restarts == 0
    finally:
        cand.close()


def test_a_candidate_speaking_another_protocol_is_refused(tmp_path: Path) -> None:
    script = tmp_path / "other.py"
    script.write_text(
        'import sys\nfor line in sys.stdin:\n    print(\'{"id": 1, "protocol": "v0"}\', flush=True)\n'
    )
    with pytest.raises(NsguardError, match="speaks 'v0'"):
        Candidate([sys.executable, str(script)], timeout_s=5.0).start()


def test_shrunk_failure_replays(c_guard: Path, tmp_path: Path) -> None:
    """The coast defect is caught in the stream and shrunk to a short episode that still fails."""
    exe = build_guard(tmp_path / "coast", defect="coast_hold_off_by_one")
    plan = Plan(seed=0, scenes=0, episodes=12, episode_steps=24, scripted=0, hypothesis=0)
    report = conform([str(exe)], profiles=("paper",), plan=plan, vectors=False, out_dir=tmp_path)
    (p,) = report.profiles
    assert p.shrunk is not None and p.shrunk.result.cls == "unsafe" and "R1" in p.shrunk.result.named_rules
    assert p.shrunk.path is not None and len(p.shrunk.scenes) <= p.shrunk.original_steps
    again = replay([str(exe)], p.shrunk.path, profile="paper")
    assert again is not None and again.cls == "unsafe"
    honest = replay([str(c_guard)], p.shrunk.path, profile="paper")
    assert honest is not None and honest.cls == "agree"
    assert json.loads(p.shrunk.path.read_text())


@pytest.mark.slow
def test_c_guard_conforms_on_100k_scenes_under_every_profile(c_guard: Path) -> None:
    """The issue's bar: every vector and >= 100,000 generated scenes (plus episodes) per profile agree."""
    plan = Plan(seed=16, scenes=100_000, episodes=300, episode_steps=24, scripted=12, hypothesis=100)
    report = conform([str(c_guard)], profiles=PROFILES, plan=plan)
    assert report.ok, report.to_text()
    for p in report.profiles:
        s = p.report.summary
        assert s.records >= 100_000 and s.classes["agree"] == s.records, report.to_text()


@pytest.mark.slow
@pytest.mark.parametrize("defect", DEFECTS, ids=lambda d: d.name)
def test_planted_defect_is_caught_in_the_stream_with_its_rule(defect: object, tmp_path: Path) -> None:
    name, rule = defect.name, defect.rule  # type: ignore[attr-defined]
    exe = build_guard(tmp_path / name, defect=name)
    plan = Plan(seed=1, scenes=3000, episodes=60, episode_steps=24, scripted=12, hypothesis=0)
    report = conform([str(exe)], profiles=("paper",), plan=plan, vectors=False)
    (p,) = report.profiles
    counts = p.report.summary.rule_table().get(rule, {})
    assert any(counts.values()), report.to_text()
    assert p.shrunk is not None and rule in p.shrunk.result.named_rules, report.to_text()

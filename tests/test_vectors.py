"""Conformance vectors: the checked-in files match regeneration, drift is caught, guards run on them."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from nsguard_ref.cli import main
from nsguard_ref.errors import InfeasibleError, SceneError
from nsguard_ref.formulas import Formulas
from nsguard_ref.guard import Guard
from nsguard_ref.oracle import FastCandidate
from nsguard_ref.params import load_params
from nsguard_ref.projection import Projector
from nsguard_ref.scene import Scene
from nsguard_ref.vectors import (
    FORMAT,
    apply_nonfinite,
    check_drift,
    default_dir,
    load_vectors,
    r5_boundary_speed_mps,
    render,
    run_vectors,
)
from tests.mutants import MUTANTS

SPEC = Path(__file__).resolve().parents[1] / "spec" / "vectors"


@pytest.fixture(scope="module")
def docs() -> dict[str, dict[str, Any]]:
    return load_vectors(SPEC)


def case(docs: dict[str, dict[str, Any]], file: str, name: str) -> dict[str, Any]:
    return next(c for c in docs[file]["cases"] if c["name"] == name)


def project(D: Any, g: Any, x0: Any) -> tuple[float, float] | None:
    try:
        return Projector(np.asarray(D, dtype=np.float64)).project(x0, g).x
    except InfeasibleError:
        return None


# ------------------------------------------------------------------------------ drift
def test_the_checked_in_vectors_match_regeneration() -> None:
    assert default_dir() == SPEC or (default_dir() / "r1_collision.json").exists()
    drift = check_drift(SPEC)
    assert drift == [], "".join(drift)


def test_a_perturbed_vector_is_detected_with_a_diff_naming_the_command(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    copy = tmp_path / "vectors"
    shutil.copytree(SPEC, copy)
    path = copy / "r3_red_light.json"
    doc = json.loads(path.read_text())
    doc["cases"][0]["expected"]["bounds"]["red"] += 1e-9
    path.write_text(render(doc))
    (copy / "extra.json").write_text(render({"format": FORMAT, "group": "extra", "cases": []}))
    assert main(["vectors", "--check", "--out", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "r3_red_light.json (checked in)" in out and "extra.json" in out
    assert f"run `nsguard-ref vectors --out {copy}` to regenerate" in out
    assert main(["vectors", "--out", str(copy)]) == 0
    assert not (copy / "extra.json").exists() and (copy / "README.md").exists()
    params = json.loads((copy / "params.json").read_text())["profiles"]
    assert params["paper"]["a_brake_max_mps2"] == load_params("paper").a_brake_max_mps2
    assert main(["vectors", "--check", "--out", str(copy)]) == 0


def test_rendering_round_trips_every_float_exactly(docs: dict[str, dict[str, Any]]) -> None:
    for name, doc in docs.items():
        assert json.loads(render(doc)) == doc, name
        assert (SPEC / name).read_text() == render(doc)


# ------------------------------------------------------------------------------ the numbers, by hand
def test_known_answers(docs: dict[str, dict[str, Any]]) -> None:
    """r1: a length-4 car at x: gap = x − 2.5 − 2 − 1 ≤ d_emergency 1.5 ⇔ x ≤ 7, so the emergency
    pair is (7.0, the next double), −1 then 0 (throttle block). r3 grading at P = 0.5:
    g_red = 1 − 0.5·(1 − g_raw), g_raw = (sqrt(2·4·d) − 16)/2 with d from the case's details.
    d_safe(10, −5) = 15·0.3 + 15²/8 = 32.625. Projection u + s ≤ 0 from (1/2, 1/2): (0, 0), λ = 1/2."""
    below = case(docs, "r1_collision.json", "r1_emergency_below")
    above = case(docs, "r1_collision.json", "r1_emergency_above")
    assert below["scene"]["detections"][0]["x_m"] == 7.0
    assert above["scene"]["detections"][0]["x_m"] == math.nextafter(7.0, 8.0)
    assert below["expected"]["bounds"]["coll"] == -1.0 and below["expected"]["binding"] == ["R1"]
    assert above["expected"]["bounds"]["coll"] == 0.0
    c = case(docs, "r3_red_light.json", "r3_confidence_bev_0p5")["expected"]
    d = c["details"]["R3"]["d_m"]
    g_raw = (math.sqrt(8 * d) - 16) / 2
    assert c["details"]["R3"]["g_raw"] == pytest.approx(g_raw, abs=1e-14)
    assert c["bounds"]["red"] == pytest.approx(1 - 0.5 * (1 - g_raw), abs=1e-14)
    assert case(docs, "d_safe.json", "d_safe_paper_10_m5")["expected"] == pytest.approx(32.625, abs=1e-12)
    p = case(docs, "projection.json", "projection_single_coupled_row")["expected"]
    assert p["x_exact"] == ["0", "0"] and p["multipliers"] == ["1/2"] and p["active"] == [0]
    assert case(docs, "projection.json", "projection_infeasible")["expected"] == {"infeasible": True}


def test_boundary_pairs_are_adjacent_doubles_on_either_side(docs: dict[str, dict[str, Any]]) -> None:
    """Every ``*_below``/``*_above`` pair differs in one input by one ulp and straddles its rule's
    activation. The R5 pair brackets the symbolic v* = sqrt(4·1.327/0.36848) = 3.7955 m/s."""
    pairs = 0
    for doc in docs.values():
        cases = {c["name"]: c for c in doc.get("cases", [])}
        for name, lo in cases.items():
            if not name.endswith("_below"):
                continue
            hi = cases[name[: -len("_below")] + "_above"]
            diff = [
                (a, b) for a, b in zip(_numbers(lo["scene"]), _numbers(hi["scene"]), strict=True) if a != b
            ]
            assert len(set(diff)) == 1 and math.nextafter(diff[0][0], math.inf) == diff[0][1], name
            assert lo["expected"]["bounds"] != hi["expected"]["bounds"], name
            pairs += 1
    assert pairs >= 15
    v_star = r5_boundary_speed_mps(load_params("paper"))
    assert v_star == pytest.approx(math.sqrt(4 * 1.327 / 0.36848), rel=1e-15)
    lo = case(docs, "r5_steering.json", "r5_cap_below")["scene"]["ego"]["speed_mps"]
    assert abs(lo - v_star) <= 2 * math.ulp(v_star)
    steps = case(docs, "coast.json", "coast_hold_then_release")["steps"]
    held = [s["expected"]["details"].get("R1", {}).get("coasting", False) for s in steps]
    assert held == [False] * 3 + [True] * 10 + [False]


def _numbers(obj: Any) -> list[float]:
    if isinstance(obj, dict):
        return [x for v in obj.values() for x in _numbers(v)]
    if isinstance(obj, list):
        return [x for v in obj for x in _numbers(v)]
    return [float(obj)] if isinstance(obj, int | float) and not isinstance(obj, bool) else []


def test_invalid_vectors_name_the_field_after_substitution(docs: dict[str, dict[str, Any]]) -> None:
    for c in docs["invalid.json"]["cases"]:
        raw = apply_nonfinite(json.loads(json.dumps(c["scene"])), c.get("nonfinite", []))
        with pytest.raises(SceneError) as err:
            Scene.from_dict(raw)
        assert err.value.field == c["expected"]["error_field"], c["name"]
        assert c["expected"]["command"] == {"u": -1.0, "s": 0.0}
    nan_case = case(docs, "invalid.json", "invalid_speed_nan")
    assert nan_case["scene"]["ego"]["speed_mps"] == 0.0  # a JSON placeholder, substituted by the reader
    assert math.isnan(apply_nonfinite(nan_case["scene"], nan_case["nonfinite"])["ego"]["speed_mps"])


# ------------------------------------------------------------------------------ guards on the vectors
def test_the_reference_and_the_fast_guard_pass_every_vector() -> None:
    ref = run_vectors(lambda p: Guard(params=p), SPEC, project=project, formulas=Formulas)
    assert ref.ok and ref.skipped == 0 and ref.run > 150, ref.to_text()
    fast = run_vectors(FastCandidate, SPEC)
    assert fast.ok and fast.run == ref.run - fast.skipped, fast.to_text()


def test_the_vectors_command_runs_a_guard_over_them(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["vectors", "--run", "fast", "--out", str(SPEC)]) == 0
    assert "0 failed" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["r5_without_square", "coast_ignored", "throttle_block_missing"])
def test_a_mutant_fails_the_vectors_of_its_rule(name: str) -> None:
    mutant = next(m for m in MUTANTS if m.name == name)
    report = run_vectors(lambda _params: mutant.build(), SPEC)
    assert not report.ok
    files = {f.file for f in report.failures}
    expected = {
        "r5_without_square": "r5_steering.json",
        "coast_ignored": "coast.json",
        "throttle_block_missing": "r1_collision.json",
    }[name]
    assert expected in files


def test_a_fast_guard_without_the_sampled_cap_fails_the_cap_vectors_of_r1_r3_and_r4(tmp_path: Path) -> None:
    """``sampled_cap.json``: each case's rule value is u_cap < template (the generator checks it).

    The fast guard built with the cap switched off — ``sampled = false``, which the guard reads only
    to apply the cap; every other parameter of the profile unchanged — fails at least one case of
    each of R1, R3 and R4 (on the bound and on the command); the real fast guard and the reference
    pass every one. By hand, sampled_cap_r3_red_light: v 8, stop line 12.25, d = 12.25 − 2.5 − 2 =
    7.75; template (√(2·4·7.75) − 8)/2 = −0.063. The commands in flight may be full throttle for
    δ = 0.3 s: v_δ = 8 + 1.05 = 9.05, d_δ = 7.75 − 2.4 − 0.1575 = 5.1925; keeping
    d' − v'²/(2·8) >= 0 after one period of 0.05 s from there allows at most a_cap = −6.674 m/s²,
    u_cap = −6.674/8 = −0.8343 < −0.063.
    """
    only = tmp_path / "vectors"
    only.mkdir()
    shutil.copy(SPEC / "sampled_cap.json", only / "sampled_cap.json")
    doc = load_vectors(only)["sampled_cap.json"]
    rule_of = {c["name"]: c["name"].split("_")[2].upper() for c in doc["cases"]}
    assert all(c["profile"] == "sampled" for c in doc["cases"])
    assert set(rule_of.values()) == {"R1", "R3", "R4"}
    r3 = case({"sampled_cap.json": doc}, "sampled_cap.json", "sampled_cap_r3_red_light")["expected"]
    assert r3["bounds"]["red"] == pytest.approx(-0.8343, abs=1e-4)
    assert r3["command"]["u"] == r3["bounds"]["red"]

    capless = run_vectors(lambda p: FastCandidate(p.replace(sampled=False)), only)
    failed = {rule_of[f.case] for f in capless.failures}
    assert failed == {"R1", "R3", "R4"}, capless.to_text()
    assert {f.what for f in capless.failures} >= {"command", "bound coll", "bound red", "bound ped"}
    for make in (FastCandidate, lambda p: Guard(params=p)):
        report = run_vectors(make, only)
        assert report.ok and report.run == len(doc["cases"]), report.to_text()

"""Every counterexample in proofs/counterexamples replays through the guard and shows the violation.

A counterexample file pair (``<obligation>@<profile>.json`` + ``.scene.json``) is what
``nsguard-ref prove --counterexamples proofs/counterexamples`` writes for each finding. Replaying
runs the scene through ``Guard(profile).step``, holds the executed command for one period with the
actuation model and evaluates the brake-safe margin h before and after in exact arithmetic.
"""

from __future__ import annotations

import json
import math
from fractions import Fraction
from pathlib import Path

import pytest
import sympy as sp

from nsguard_ref.cli import main
from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations import obligation, plant
from nsguard_ref.obligations.replay import load, replay, replay_counterexample, scene_for
from nsguard_ref.obligations.sources import Sources
from nsguard_ref.params import load_params

FOLDER = Path(__file__).resolve().parents[1] / "proofs" / "counterexamples"
FILES = sorted(p for p in FOLDER.glob("*.json") if not p.name.endswith(".scene.json"))


def test_there_is_a_counterexample_for_each_paper_rule() -> None:
    stems = {p.stem for p in FILES}
    assert {f"step.invariant.{r}@paper" for r in ("r1", "r3", "r4")} <= stems


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_each_counterexample_replays_and_leaves_the_brake_safe_set(path: Path) -> None:
    ce = load(path)
    rep = replay_counterexample(ce)
    assert rep.h_m >= 0 > rep.h_next_m  # starts brake-safe, ends outside after one period
    expected = json.loads(path.read_text())["expected"]
    assert str(rep.u) == expected["exact"]["command_u"] and str(rep.h_next_m) == expected["exact"]["h_next_m"]
    assert ce.finding == obligation(ce.obligation).findings[ce.profile]


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_each_scene_file_runs_through_the_guard_command(
    path: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ce = load(path)
    args = ["guard", str(FOLDER / f"{ce.stem}.scene.json"), "--profile", ce.profile]
    if ce.params_override:
        args += ["--params", str(FOLDER / f"{ce.stem}.params.toml")]
    assert main(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert Fraction(out["command"]["u"]) == replay_counterexample(ce).u


def test_the_r1_paper_counterexample_by_hand() -> None:
    """v = 2.81 m/s, a static car at gap 2 m under paper (a_ego 4, δ 0.3, v_comfort 2, a_thr 3.5,
    a_brk 8, dt 0.05): v_allow = −1.2 + sqrt(1.44 + 16) = 2.97612, template (2.97612 − 2.81)/2 =
    0.0831, but the throttle block (0 − 2.81 <= 1) caps it: u = 0. The commands in flight may be
    full throttle for δ: v_δ = 2.81 + 1.05 = 3.86, d_δ = 2 − 0.843 − 0.1575 = 0.9995, so
    h = 0.9995 − 3.86²/16 = 0.068275 >= 0. Coasting (u = 0) for a period from there: d' = 0.9995 −
    0.193 = 0.8065 and h' = 0.8065 − 0.931225 = −0.124725: paper's R1 lets the car leave."""
    params = load_params("paper")
    rep = replay("r1", scene_for("r1", 2.81, 2.0, params), params)
    assert math.isclose(float(rep.d_m), 2.0, abs_tol=1e-12)
    assert rep.u == 0
    assert math.isclose(float(rep.h_m), 0.068275, abs_tol=1e-12)
    assert math.isclose(float(rep.h_next_m), -0.124725, abs_tol=1e-12)
    # the counterexample z3 found (another point of the same region) replays a violation too
    assert replay_counterexample(load(FOLDER / "step.invariant.r1@paper.json")).violated


@pytest.mark.parametrize("rule", ["r1", "r3", "r4"])
def test_the_sampled_guard_keeps_the_paper_counterexample_brake_safe(rule: str) -> None:
    """The same scene under the sampled profile: the cap binds and the period ends on the edge of
    the brake-safe set instead of 1 cm or more outside it (step.invariant.* proves h' >= 0
    in exact arithmetic). The guard's float cap is never above the real cap (rounded inward), so
    the executed float command ends the period at h' >= 0 exactly: no allowance for rounding."""
    ce = load(FOLDER / f"step.invariant.{rule}@paper.json")
    rep = replay(rule, ce.scene, load_params("sampled"))
    paper = replay_counterexample(ce)
    assert rep.h_m >= 0 and rep.h_next_m >= 0
    assert paper.h_next_m <= Fraction(-1, 100)
    assert rep.u < paper.u  # it brakes harder than paper did


def test_a_car_that_stops_inside_the_period_stays_stopped() -> None:
    """v = 1 m/s, a = −4 m/s², dt = 0.5 s: the car stops after 0.25 s, having covered
    v²/(2·4) = 1/8 m, so v' = 0 and d' = d − 1/8 (not the 0.5 s parabola's d − 0.5 + 0.5 = d)."""
    src = Sources.default()
    vn, dn = plant.one_period(src["sampled.v_next"], src["sampled.d_next"], sp.Integer(-4))
    at = {S.v_ref.symbol: 1, S.d.symbol: 2, S.dt.symbol: sp.Rational(1, 2)}
    assert vn.subs(at) == 0 and dn.subs(at) == 2 - sp.Rational(1, 8)
    at_moving = {S.v_ref.symbol: 3, S.d.symbol: 2, S.dt.symbol: sp.Rational(1, 2)}
    assert vn.subs(at_moving) == 1 and dn.subs(at_moving) == 2 - sp.Rational(3, 2) + sp.Rational(1, 2)


def test_the_actuation_model_uses_throttle_and_brake_rates() -> None:
    """a(0.5) = 0.5·a_thr and a(−0.5) = −0.5·a_brk (DESIGN §3)."""
    a = plant.acceleration(plant.U_CMD)
    at = {S.a_throttle_max.symbol: sp.Rational(7, 2), S.a_brake_max.symbol: 8}
    assert a.subs({**at, plant.U_CMD: sp.Rational(1, 2)}) == sp.Rational(7, 4)
    assert a.subs({**at, plant.U_CMD: -sp.Rational(1, 2)}) == -4


def test_prove_writes_a_replayable_counterexample(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """``prove --counterexamples DIR`` on one finding writes the three files and exits 0."""
    code = main(
        [
            "prove",
            "--profile",
            "paper",
            "--only",
            "step.invariant.r3",
            "--counterexamples",
            str(tmp_path),
        ]
    )
    assert code == 0 and "finding" in capsys.readouterr().out
    stem = "step.invariant.r3@paper"
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{stem}.json", f"{stem}.scene.json"]
    assert replay_counterexample(load(tmp_path / f"{stem}.json")).violated

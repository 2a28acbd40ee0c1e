"""R1 under real perception: the radar-speed hold and the throttle block's reach (both options).

Paper profile numbers: a_ego 4, a_obs 8, δ 0.3, v_comfort 2, front overhang 2.5 m, margin 1 m,
v_pull 1 m/s, r_assoc 2 m, n_confirm 3, n_hold 10, dt 0.05 s, a_throttle_max 3.5 m/s². A
vehicle 4 m long centred at x on the straight path has gap x − 2.5 − 2 − 1 = x − 5.5 m; its radar
return sits on its rear bumper, x − 2.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from nsguard_ref.fast import FastGuard, pack
from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.obligations import CATALOGUE
from nsguard_ref.obligations.discharge import discharge
from nsguard_ref.params import load_params
from nsguard_ref.scene import Scene
from tests.conftest import radar, scene, vehicle

HOLD = load_params("paper").replace(r1_velocity_hold=True)
STOPPING = load_params("paper").replace(r1_throttle_block="stopping_distance")


def _leader(x: float, v_ego: float, with_radar: bool) -> Scene:
    """A leader at the ego's speed (radial velocity 0), its return on the rear bumper or missed."""
    return scene(v_ego, detections=[vehicle(x)], radar=[radar(x - 2.0, 0.0, 0.0)] if with_radar else [])


def _r1_after(guard: Guard, steps: list[Scene]) -> list[float]:
    state: GuardState | None = None
    out = []
    for sc in steps:
        d, state = guard.step(sc, state)
        out.append(d.outputs["R1"].value)
    return out


# ------------------------------------------------------------------------------ velocity hold
def test_known_answer_missed_return_keeps_a_moving_leader_moving() -> None:
    """v_ego 10, leader at x 15 (gap 9.5) at 10 m/s. Moving: v_allow² + 2.4 v_allow = 8 (9.5 + 100/16)
    ⇒ v_allow 10.089, template 0.044, throttle block ⇒ 0. Taken as static: v_allow² + 2.4 v_allow
    = 76 ⇒ v_allow 7.600, template −1.2 ⇒ −1. With the hold the missed return keeps the radar speed
    (bound 0); the paper's procedure takes the leader as static (bound −1)."""
    seq = [_leader(15.0, 10.0, True)] * 3 + [_leader(15.0, 10.0, False)]
    held = _r1_after(Guard(params=HOLD), seq)
    paper = _r1_after(Guard("paper"), seq)
    assert held == [0.0, 0.0, 0.0, 0.0]
    assert paper == [0.0, 0.0, 0.0, -1.0]


def test_velocity_hold_lasts_n_hold_steps_then_the_leader_is_static() -> None:
    """n_hold 10: after one step with radar, ten missed returns keep the speed (bound 0); the
    eleventh finds it 10 steps old and takes the leader as static (−1). The reason names the hold."""
    g = Guard(params=HOLD)
    state: GuardState | None = None
    d, state = g.step(_leader(15.0, 10.0, True), state)
    bounds, whats = [], []
    for _ in range(11):
        d, state = g.step(_leader(15.0, 10.0, False), state)
        bounds.append(d.outputs["R1"].value)
        whats.append(d.outputs["R1"].details["what"])
    assert bounds == [0.0] * 10 + [-1.0]
    assert whats[0] == "vehicle (radar speed held 1 step(s))"
    assert whats[9] == "vehicle (radar speed held 10 step(s))"
    assert whats[10] == "vehicle (no velocity, taken as static)"


def test_velocity_hold_needs_the_same_track() -> None:
    """The hold applies within r_assoc = 2 m of the track's gap only. After the leader at gap 9.5
    with radar, a detection at x 18 (gap 12.5, 3 m off) without radar is another object: static,
    v_allow² + 2.4 v_allow = 100 ⇒ (−2.4 + √405.76)/2 = 8.8717, template (8.8717 − 10)/2 = −0.5641.
    At x 16.5 (gap 11,
    1.5 m off) it is the same track: moving, not braking (bound 0)."""
    g = Guard(params=HOLD)
    _, st = g.step(_leader(15.0, 10.0, True), None)
    far, _ = g.step(_leader(18.0, 10.0, False), st)
    near, _ = g.step(_leader(16.5, 10.0, False), st)
    assert far.outputs["R1"].value == pytest.approx(((-2.4 + math.sqrt(405.76)) / 2.0 - 10.0) / 2.0, abs=1e-9)
    assert near.outputs["R1"].value == 0.0


def test_velocity_hold_does_not_survive_a_coast() -> None:
    """A track coasted for a step (the leader vanished entirely) no longer lends its speed: the
    detection seen again without radar is static (−1 at gap 9.5, v_ego 10)."""
    g = Guard(params=HOLD)
    st: GuardState | None = None
    for _ in range(3):
        _, st = g.step(_leader(15.0, 10.0, True), st)
    _, st = g.step(scene(10.0), st)  # coasted
    d, _ = g.step(_leader(15.0, 10.0, False), st)
    assert d.outputs["R1"].value == -1.0


def _fast_r1_after(steps: list[Scene]) -> list[float]:
    """R1's bound at each step of ``steps`` from the fast guard under the hold (one lane)."""
    fast, state, out = FastGuard(HOLD), None, []
    for sc in steps:
        d, state = fast.step_batch(pack([sc]), state)
        out.append(float(d.coll[0]))
    return out


def test_the_fast_guard_holds_as_the_reference_does() -> None:
    """The known answers above through the fast guard: the missed return keeps the leader moving
    (0), for n_hold = 10 missed returns and not an eleventh (−1); a detection 3 m off the track's
    gap is another object; a coasted track lends no speed. Its run_episode gives the same."""
    lasts = [_leader(15.0, 10.0, True)] + [_leader(15.0, 10.0, False)] * 11
    assert _fast_r1_after(lasts) == [0.0] * 11 + [-1.0] == _r1_after(Guard(params=HOLD), lasts)
    d, st = FastGuard(HOLD).run_episode(lasts)
    assert d.coll.tolist() == [0.0] * 11 + [-1.0] and int(st.velocity_age[0]) == -1
    far = [_leader(15.0, 10.0, True), _leader(18.0, 10.0, False)]
    assert _fast_r1_after(far)[1] == pytest.approx(((-2.4 + math.sqrt(405.76)) / 2.0 - 10.0) / 2.0, abs=1e-9)
    coast = [_leader(15.0, 10.0, True)] * 3 + [scene(10.0), _leader(15.0, 10.0, False)]
    assert _fast_r1_after(coast)[-1] == -1.0


def test_check_with_the_fast_engine_under_the_hold_reports_as_the_reference(tmp_path: Path) -> None:
    """``check --engine fast`` under ``r1_velocity_hold`` gives the reference engine's report (the
    same classes and counts) on the bundled trace (its worst cases written under ``tmp_path``)."""
    params = tmp_path / "hold.toml"
    params.write_text("r1_velocity_hold = true\n")
    trace = Path(__file__).resolve().parents[1] / "examples" / "traces" / "departures.jsonl"
    reports = []
    for engine in ("fast", "reference"):
        worst = str(tmp_path / f"worst-{engine}")
        cmd = ["check", str(trace), "--engine", engine, "--params", str(params), "--json"]
        cmd += ["--worst-dir", worst]
        argv = [sys.executable, "-m", "nsguard_ref", *cmd]
        out = subprocess.run(argv, capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert out.returncode in (0, 1), out.stderr
        reports.append(json.loads(out.stdout))
    fast, ref = reports
    assert fast["classes"] == ref["classes"] and sum(ref["classes"].values()) > 0


# ------------------------------------------------------------------------------ throttle block
def test_known_answer_block_reach_is_the_stopping_distance_at_the_next_speed() -> None:
    """d_block = d_safe(v + 3.5·0.05, 0) = v'·0.3 + v'²/8: at v 0, v' 0.175 ⇒ 0.0525 + 0.0038281
    = 0.0563281 m; at v 10, v' 10.175 ⇒ 3.0525 + 12.9413281 = 15.9938281 m."""
    f = Guard(params=STOPPING).formulas
    assert f.evaluate("R1", 40.0, 0.0, 0.0)["d_block"] == pytest.approx(0.056328125, rel=1e-12)
    assert f.evaluate("R1", 40.0, 0.0, 10.0)["d_block"] == pytest.approx(15.993828125, rel=1e-12)
    assert "d_block" not in Guard("paper").formulas.evaluate("R1", 40.0, 0.0, 10.0)


def test_stopped_car_may_creep_toward_a_far_stopped_car() -> None:
    """Ego stopped, a stopped car at x 35 (gap 29.5): v_allow = 14.2 ≫ 0, template 1. The paper's
    block caps R1 at 0 (the car cannot move); within reach 0.056 m only, the option lets it go (1)."""
    sc = scene(0.0, detections=[vehicle(35.0)], radar=[radar(33.0, 0.0, 0.0)])
    assert Guard("paper").reason(sc)[0]["R1"].value == 0.0
    assert Guard(params=STOPPING).reason(sc)[0]["R1"].value == 1.0


def test_block_boundary_at_the_stopping_distance_behind_a_leader() -> None:
    """v_ego 10, leader at 10 m/s (not pulling away). Gap 15.9 (x 21.4) < d_block 15.994: blocked,
    0. Gap 16.1 (x 21.6): v_allow² + 2.4 v_allow = 8 (16.1 + 6.25) ⇒ 12.22, template 1, free ⇒ 1
    (the car may close the gap). The paper's block holds at both (0)."""
    inside, outside = _leader(21.4, 10.0, True), _leader(21.6, 10.0, True)
    opt, paper = Guard(params=STOPPING), Guard("paper")
    assert opt.reason(inside)[0]["R1"].value == 0.0
    assert opt.reason(outside)[0]["R1"].value == 1.0
    assert paper.reason(outside)[0]["R1"].value == 0.0


def test_emergency_cap_still_fires_under_the_option() -> None:
    """Gap 1.5 m = d_emergency (x 7, v 0): full brake whatever the block's reach."""
    sc = scene(0.0, detections=[vehicle(7.0)])
    assert Guard(params=STOPPING).reason(sc)[0]["R1"].value == -1.0


@pytest.mark.parametrize("profile", ["sampled", "paper"])
def test_throttle_block_obligation_proves_under_the_option(profile: str) -> None:
    """step.throttle_block under the option: an obstacle not pulling away *within d_block* gives
    u* <= 0, for every proposal, gap and speed (the sampled profile's cap included)."""
    ob = next(o for o in CATALOGUE if o.name == "step.throttle_block")
    params = load_params(profile).replace(r1_throttle_block="stopping_distance")
    res = discharge(ob, profile, params=params)
    assert res.status == "proved", res.reason

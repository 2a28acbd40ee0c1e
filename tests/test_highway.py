"""highway-env closed loop: action mapping, sign conventions, the merge reward workaround, a short run.

highway-env and gymnasium are optional dependencies (PyPI ``highway-env``, ``gymnasium``); CI
installs them.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("highway_env")

from nsguard_ref.cli import main
from nsguard_ref.external import highway, metrics
from nsguard_ref.external.report import summarize
from nsguard_ref.guard import Guard
from nsguard_ref.params import load_params

PARAMS = highway.highway_params(load_params("paper"))


@pytest.fixture()
def wrapped() -> object:
    return highway.CommandActionWrapper(highway.make_env("highway-fast", PARAMS, 0), PARAMS)


def test_command_maps_to_highway_env_action_and_back(wrapped: object) -> None:
    """Acceleration range [−8, 3.5] m/s² (a_brk, a_thr): u = 1 → a = 3.5 → x = 1; u = −1 → x = −1;
    u = 0 → a = 0 → x = 2·8/11.5 − 1 = 0.391304…; u = −0.5 → a = −4 → x = 2·4/11.5 − 1 = −0.304347….
    Steering is negated (highway-env steers right for positive values)."""
    w = wrapped
    assert w.action(np.array([1.0, 0.0])) == pytest.approx([1.0, 0.0])  # type: ignore[attr-defined]
    assert w.action(np.array([-1.0, 0.25])) == pytest.approx([-1.0, -0.25])  # type: ignore[attr-defined]
    assert w.action(np.array([0.0, 0.0]))[0] == pytest.approx(2 * 8 / 11.5 - 1)  # type: ignore[attr-defined]
    assert w.action(np.array([-0.5, 0.0]))[0] == pytest.approx(2 * 4 / 11.5 - 1)  # type: ignore[attr-defined]
    for u, s in [(0.3, -0.7), (-0.6, 0.2), (0.0, 0.0), (1.0, 1.0)]:
        back = w.reverse_action(w.action(np.array([u, s])))  # type: ignore[attr-defined]
        assert back == pytest.approx([u, s], abs=1e-12)


def test_positive_steering_turns_left_in_our_frame(wrapped: object) -> None:
    """s = +0.3 (ours: left) for 1 s. highway-env's y points right, so the ego's y there decreases
    and its heading decreases; a point on the ego's old position then lies behind-right, i.e. the
    ego moved toward +y of its old frame (left)."""
    w = wrapped
    ego = w.env.unwrapped.vehicle  # type: ignore[attr-defined]
    y0, h0 = float(ego.position[1]), float(ego.heading)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(highway.POLICY_HZ):
            w.step(np.array([0.0, 0.3]))  # type: ignore[attr-defined]
    assert float(ego.position[1]) < y0 - 0.5
    assert float(ego.heading) < h0


def test_scene_mirrors_highway_env_y_into_our_left_positive_frame(wrapped: object) -> None:
    """Every other vehicle's lateral offset in our frame has the opposite sign of its highway-env
    y offset (the ego's heading is 0 at reset on a straight highway), and the same x offset."""
    w = wrapped
    env = w.env.unwrapped  # type: ignore[attr-defined]
    ego = env.vehicle
    assert abs(float(ego.heading)) < 1e-9
    scene = w.scene(highway.Command(0.0, 0.0), 0, "t")  # type: ignore[attr-defined]
    near = [v for v in env.road.vehicles if v is not ego and np.linalg.norm(v.position - ego.position) <= 80]
    assert len(scene.detections) == len(near) > 0
    for det, v in zip(scene.detections, near, strict=True):
        assert det.x_m == pytest.approx(float(v.position[0] - ego.position[0]))
        assert det.y_m == pytest.approx(-float(v.position[1] - ego.position[1]))
    assert all(abs(y) < 1e-9 and x > 0 for x, y in scene.waypoints)  # lane ahead, straight


def test_merge_with_continuous_action_needs_the_reward_workaround() -> None:
    """highway-env's merge-v0 evaluates ``action in [0, 2]`` on the action array and fails in
    reset(); our subclass runs and gives a normalised reward in [0, 1]."""
    from highway_env.envs.merge_env import MergeEnv

    with warnings.catch_warnings(), pytest.raises(ValueError, match="ambiguous"):
        warnings.simplefilter("ignore")
        MergeEnv(config={"action": {"type": "ContinuousAction"}})
    env = highway.make_env("merge", PARAMS, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _obs, reward, *_ = env.step(np.array([0.0, 0.0]))
    assert 0.0 <= reward <= 1.0


def test_guarded_ego_has_fewer_collisions_in_highway_env() -> None:
    """One episode of each environment (seed 0), unguarded then guarded: the full-throttle ego
    rear-ends traffic on the highway and in the merge; the guard follows instead."""
    results = highway.run(3, 0, guard_factory=lambda: Guard(params=PARAMS), params=PARAMS)
    s = summarize(results)
    assert s["unguarded"]["collisions"] > 0
    assert s["guarded"]["collisions"] < s["unguarded"]["collisions"]
    assert s["guarded"]["fail_safe_steps"] == 0
    assert s["guarded"]["interventions"]["R1"] > 0


def test_sim_highway_cli_json_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "cmp.png"
    rec = tmp_path / "run.json"
    argv = ["sim", "highway", "--episodes", "1", "--seeds", "2", "--env", "merge", "--driver", "erratic"]
    code = main([*argv, "--preset", "noisy", "--json", "--plot", str(png), "--record", str(rec)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert json.loads(rec.read_text()) == out
    # the protocol: both arms on the same (seed, episode) pairs, the benchmark metrics per arm
    assert {"unguarded", "guarded", "paired", "by_scenario"} <= set(out["summary"])
    assert out["settings"]["seeds"] == [0, 1] and out["settings"]["perception"]["name"] == "noisy"
    eps = out["episodes"]
    assert sorted((e["seed"], e["episode"], e["variant"]) for e in eps) == [
        (s, 0, v) for s in (0, 1) for v in ("guarded", "unguarded")
    ]
    assert out["summary"]["paired"]["pairs"] == 2
    for arm in ("unguarded", "guarded"):
        a = out["summary"][arm]
        for key in ("driving_score", "success_rate", "harmonic_mean"):
            lo, hi = a[key + "_ci"]
            assert 0.0 <= lo <= a[key] <= hi <= 1.0
        assert set(a["infractions_per_km"]) == set(metrics.INFRACTION_KINDS)
    for e in eps:  # the definitions: DS = RC x penalty; success = completed with no infraction
        assert e["driving_score"] == pytest.approx(
            e["route_completion"] * metrics.penalty(e["infractions"], e["speed_ratio"])
        )
        assert e["success"] == metrics.success(e["route_completion"], e["infractions"])
        if e["collided"]:
            assert e["route_completion"] < 1.0
    assert png.stat().st_size > 1000

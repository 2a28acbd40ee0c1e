"""Properties of the whole guard over valid scenes, and its runtime contract on bad input."""

from __future__ import annotations

import dataclasses
import json
from fractions import Fraction

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nsguard_ref.commands import FULL_BRAKE
from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import SceneError
from nsguard_ref.guard import Guard
from nsguard_ref.projection import is_feasible_exact
from nsguard_ref.scene import Command, Detection, RadarReturn, Scene, TrafficLight
from nsguard_ref.testing.strategies import scenes
from tests.conftest import scene, vehicle

GUARDS = {p: Guard(p) for p in ("paper", "sampled", "rss")}


@st.composite
def hazard_scenes(draw: st.DrawFn) -> Scene:
    """Scenes with obstacles, pedestrians and lights near a gently curving path (so rules fire)."""
    base = draw(scenes())
    curve = draw(st.floats(-0.02, 0.02))
    wps = tuple((x, curve * x * x) for x in (4.0, 8.0, 12.0, 18.0, 26.0, 36.0))
    near = st.tuples(st.floats(0.5, 45.0), st.floats(-2.5, 2.5))
    dets = [
        Detection(
            x,
            y,
            draw(st.sampled_from(["vehicle", "pedestrian", "static", "unknown"])),
            draw(st.floats(0.0, 1.0)),
            draw(st.floats(0.3, 6.0)),
            1.8,
        )
        for x, y in draw(st.lists(near, max_size=3))
    ]
    rads = [RadarReturn(x, y, draw(st.floats(-30.0, 10.0))) for x, y in draw(st.lists(near, max_size=3))]
    light = draw(
        st.none()
        | st.builds(
            TrafficLight,
            state=st.sampled_from(["red", "yellow", "green"]),
            stop_line_m=st.floats(-5.0, 60.0),
            confidence_bev=st.none() | st.floats(0.0, 1.0),
            confidence_detector=st.none() | st.floats(0.0, 1.0),
        )
    )
    return dataclasses.replace(
        base,
        waypoints=wps,
        detections=tuple(dets) + base.detections,
        radar=tuple(rads) + base.radar,
        traffic_light=light,
    )


any_scene = st.one_of(scenes(), hazard_scenes())
profiles = st.sampled_from(sorted(GUARDS))
SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@SETTINGS
@given(sc=any_scene, profile=profiles)
def test_every_bound_is_in_range_and_full_brake_is_admissible(sc: Scene, profile: str) -> None:
    d, _ = GUARDS[profile].step(sc)
    assert d.status == "ok"
    for name in ("coll", "speed", "red", "ped"):
        assert -1.0 <= d.bounds[name] <= 1.0
    assert 0.0 < d.bounds["lat"] <= 1.0
    assert is_feasible_exact(TABLE.D, TABLE.g(d.bounds), (Fraction(-1), Fraction(0)))


@SETTINGS
@given(sc=any_scene, profile=profiles)
def test_the_guard_only_slows_and_only_straightens(sc: Scene, profile: str) -> None:
    d, _ = GUARDS[profile].step(sc)
    x_u, x_s = d.certificate.x_exact if d.certificate else (None, None)
    assert x_u is not None and x_s is not None
    assert x_u <= Fraction(sc.proposal.u)
    assert abs(x_s) <= abs(Fraction(sc.proposal.s))
    assert is_feasible_exact(TABLE.D, TABLE.g(d.bounds), (x_u, x_s))


@SETTINGS
@given(sc=any_scene, profile=profiles)
def test_guarding_the_executed_command_again_changes_nothing(sc: Scene, profile: str) -> None:
    g = GUARDS[profile]
    first, _ = g.step(sc)
    again, _ = g.step(dataclasses.replace(sc, proposal=first.command))
    assert again.command == first.command
    assert not again.intervened


@SETTINGS
@given(seq=st.lists(hazard_scenes(), min_size=1, max_size=6), profile=profiles)
def test_the_same_scenes_in_the_same_order_give_the_same_decisions(seq: list[Scene], profile: str) -> None:
    a, b = Guard(profile).run(list(seq)), GUARDS[profile].run(list(seq))
    assert [(x.command, x.bounds, x.binding) for x in a] == [(x.command, x.bounds, x.binding) for x in b]


@SETTINGS
@given(sc=any_scene, profile=profiles)
def test_the_binding_rules_bound_equals_the_executed_command(sc: Scene, profile: str) -> None:
    d, _ = GUARDS[profile].step(sc)
    assert d.intervened == (d.command != sc.proposal)
    if d.intervened:
        assert d.binding, "an intervention must name the rule that caused it"
    for rule in d.binding:
        out = d.outputs[rule]
        if out.bound == "lat":
            assert abs(d.command.s) == out.value
        else:
            assert d.command.u == d.bounds[out.bound] == out.value


def test_an_already_safe_proposal_is_left_untouched(guard: Guard) -> None:
    sc = scene(5.0, u=0.3, s=0.1, speed_limit_mps=13.9)
    d, _ = guard.step(sc)
    assert d.command == sc.proposal and not d.intervened and d.binding == ()


def test_decision_json_has_the_documented_keys(guard: Guard) -> None:
    d, _ = guard.step(scene(10.0, u=1.0, s=0.9, detections=[vehicle(15.0)]))
    out = json.loads(json.dumps(d.to_dict()))
    assert set(out["command"]) == {"u", "s"} and set(out["proposal"]) == {"u", "s"}
    assert set(out["bounds"]) == {"coll", "speed", "red", "ped", "lat"}
    assert out["binding"] == ["R1", "R5"] and out["intervened"] is True and out["status"] == "ok"
    assert out["reasons"]["R1"].startswith("R1: vehicle")
    assert Fraction(out["certificate"]["x_exact"][0]) == Fraction(d.command.u)


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["ego"].update(speed_mps=float("nan")), "ego.speed_mps"),
        (lambda d: d["ego"].update(speed_mps=-1.0), "ego.speed_mps"),
        (lambda d: d.update(waypoints=[]), "waypoints"),
        (lambda d: d["proposal"].update(u=1.5), "proposal.u"),
        (lambda d: d["proposal"].update(s=float("inf")), "proposal.s"),
        (lambda d: d.update(detections=[dict(vehicle(5.0), confidence=1.2)]), "detections[0].confidence"),
        (lambda d: d.update(detections=[dict(vehicle(5.0), **{"class": "dragon"})]), "detections[0].class"),
        (lambda d: d.pop("proposal"), "proposal"),
    ],
)
def test_bad_input_raises_in_the_api_and_fails_safe_at_runtime(guard: Guard, mutate, field: str) -> None:  # type: ignore[no-untyped-def]
    raw = scene(5.0).to_dict()
    mutate(raw)
    with pytest.raises(SceneError) as err:
        Scene.from_dict(raw)
    assert err.value.field == field
    d, state = guard.step(raw)
    assert d.status == "invalid_input" and d.command == FULL_BRAKE
    assert field in (d.reason or "")
    assert state.steps == 0  # a record that could not be read does not advance the state


def test_a_new_episode_starts_without_memory(guard: Guard) -> None:
    seen = dataclasses.replace(scene(5.0, detections=[vehicle(20.0)]), episode="a")
    state = None
    for _ in range(4):
        _, state = guard.step(seen, state)
    d, _ = guard.step(dataclasses.replace(scene(5.0), episode="b"), state)
    assert not d.outputs["R1"].active
    d, _ = guard.step(dataclasses.replace(scene(5.0), episode="a"), state)
    assert d.outputs["R1"].details["coasting"]


def test_commands_are_the_command_type() -> None:
    assert isinstance(FULL_BRAKE, Command)


COUPLED_TOML = """
schema_version = 1
variables = ["u", "s"]
[[row]]
rule = "R1"
bound = "coll"
constraint = "u + 0.3*s <= g_coll"
[[row]]
rule = "R1"
bound = "coll"
constraint = "u - 0.3*s <= g_coll"
[[row]]
rule = "R5"
bound = "lat"
constraint = "s <= g_lat"
[[row]]
rule = "R5"
bound = "lat"
constraint = "-s <= g_lat"
"""


@pytest.fixture(scope="module")
def coupled_guard(tmp_path_factory: pytest.TempPathFactory) -> Guard:
    from nsguard_ref.constraints import load_table

    path = tmp_path_factory.mktemp("table") / "rules.toml"
    path.write_text(COUPLED_TOML)
    return Guard(table=load_table(str(path)))


@SETTINGS
@given(sc=hazard_scenes())
def test_with_a_coupled_table_the_float_command_is_inside_C_exactly(coupled_guard: Guard, sc: Scene) -> None:
    d, _ = coupled_guard.step(sc)
    assert d.status == "ok"
    table = coupled_guard.table
    assert is_feasible_exact(table.D, table.g(d.bounds), (d.command.u, d.command.s))


def test_coupled_table_known_answer(coupled_guard: Guard) -> None:
    """Static car at x 7.0 ⇒ emergency, g_coll = −1; v 0 ⇒ s_max 1. Rows u ± 0.3 s ≤ −1 with
    u ≥ −1 force s = 0, u = −1: from x0 = (0.5, 0.8) the projection is full brake, straight."""
    d, _ = coupled_guard.step(scene(0.0, u=0.5, s=0.8, detections=[vehicle(7.0)]))
    assert (d.command.u, d.command.s) == (-1.0, 0.0) and d.binding == ("R1",)


def test_a_projection_that_cannot_be_certified_fails_safe(monkeypatch: pytest.MonkeyPatch) -> None:
    from nsguard_ref.errors import ProjectionError

    g = Guard()

    def broken(x0: object, gv: object) -> object:
        raise ProjectionError("solver and certificate both failed")

    monkeypatch.setattr(g.projector, "project", broken)
    d, state = g.step(scene(5.0, u=0.4))
    assert d.status == "projection_failed" and d.command == FULL_BRAKE
    assert "certificate" in (d.reason or "") and state.steps == 1


def test_binding_ignores_rows_with_zero_multiplier(guard: Guard) -> None:
    """14 m/s, static radar return 4.5 m ahead: gap 1 m ≤ d_emergency ⇒ g_coll = −1. A proposal
    already at full brake is not moved in u, so R1 is tight with multiplier 0: only R5 (which
    straightens s from 1 and from 0.5 to s_max(14)) binds, whatever row the solver picked."""
    for s0 in (1.0, 0.5):
        d, _ = guard.step(
            scene(14.0, u=-1.0, s=s0, radar=[{"x_m": 4.5, "y_m": 0.0, "radial_velocity_mps": -14.0}])
        )
        assert d.binding == ("R5",), (s0, d.binding)

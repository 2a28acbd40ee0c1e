"""CARLA adapter against the real ``carla.VehicleControl`` (PyPI ``carla``; no server needed).

The guard used here is a real, if simple, guard: a coordinate clamp ``u <= u_max``,
``|s| <= s_max`` (the exact projection for axis-aligned rows, DESIGN.md §6), with a step counter
as its state, since the project's guard is written elsewhere.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import carla
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from nsguard_ref.adapters.carla import (
    GuardedAgent,
    apply_command,
    command_from_vehicle_control,
)
from nsguard_ref.commands import FULL_BRAKE
from nsguard_ref.errors import SceneError
from nsguard_ref.scene import Command, Ego, Scene

FLOAT32_ULP_AT_1 = 2.0**-23

f32_unit = st.floats(min_value=0.0, max_value=1.0, width=32)
f32_signed = st.floats(min_value=-1.0, max_value=1.0, width=32)
signed = st.floats(min_value=-1.0, max_value=1.0)


def test_vehicle_control_is_the_real_carla_class() -> None:
    assert carla.VehicleControl.__module__.startswith("carla")
    assert command_from_vehicle_control.__module__ == "nsguard_ref.adapters.carla"


# ---------------------------------------------------------------------------------------------
# Sign convention and known answers


def test_carla_right_steer_becomes_negative_s() -> None:
    """CARLA steer +0.25 (right) is our s = -0.25 (left positive); throttle 0.5 is u = 0.5."""
    ctrl = carla.VehicleControl(throttle=0.5, steer=0.25, brake=0.0)
    assert command_from_vehicle_control(ctrl) == Command(0.5, -0.25)


def test_left_command_becomes_negative_carla_steer() -> None:
    """Our s = +0.25 (left) is CARLA steer -0.25; u = -0.5 is brake 0.5."""
    ctrl = apply_command(Command(-0.5, 0.25))
    assert isinstance(ctrl, carla.VehicleControl)
    assert (ctrl.throttle, ctrl.brake, ctrl.steer) == (0.0, 0.5, -0.25)
    assert (ctrl.hand_brake, ctrl.reverse, ctrl.manual_gear_shift, ctrl.gear) == (
        False,
        False,
        False,
        0,
    )


def test_both_pedals_in_a_carla_control_map_to_their_difference() -> None:
    ctrl = carla.VehicleControl(throttle=0.75, steer=-1.0, brake=0.25)
    assert command_from_vehicle_control(ctrl) == Command(0.5, 1.0)


def test_apply_command_copies_the_other_fields_into_a_new_control() -> None:
    original = carla.VehicleControl(
        throttle=0.9, steer=0.5, brake=0.0, hand_brake=True, reverse=True,
        manual_gear_shift=True, gear=3,
    )  # fmt: skip
    out = apply_command(Command(0.25, -0.5), original)
    assert out is not original
    assert (out.throttle, out.brake, out.steer) == (0.25, 0.0, 0.5)
    assert (out.hand_brake, out.reverse, out.manual_gear_shift, out.gear) == (True, True, True, 3)
    assert (original.throttle, original.steer) == (np.float32(0.9), 0.5)


def test_full_brake_is_brake_one_steer_zero() -> None:
    ctrl = apply_command(FULL_BRAKE)
    assert (ctrl.throttle, ctrl.brake, ctrl.steer) == (0.0, 1.0, 0.0)
    assert math.copysign(1.0, ctrl.steer) == 1.0


def test_float32_rounding_never_exceeds_the_command() -> None:
    """0.1 is not a float32: nearest is 0.10000000149011612 (above); the adapter writes the one
    below, 0.09999999403953552, for throttle and |steer|; brake 0.1 rounds up instead."""
    below = float(np.nextafter(np.float32(0.1), np.float32(0.0)))
    assert below == 0.09999999403953552
    out = apply_command(Command(0.1, 0.1))
    assert (out.throttle, out.brake, out.steer) == (below, 0.0, -below)
    out = apply_command(Command(-0.1, -0.1))
    assert (out.throttle, out.brake, out.steer) == (0.0, float(np.float32(0.1)), below)


# ---------------------------------------------------------------------------------------------
# Properties


@given(f32_unit, f32_signed)
def test_float32_commands_round_trip_exactly_through_carla(throttle: float, s: float) -> None:
    for u in (throttle, -throttle):
        cmd = Command(u, s)
        assert command_from_vehicle_control(apply_command(cmd)) == cmd


@given(f32_unit, f32_unit, f32_signed)
def test_carla_controls_round_trip_exactly(throttle: float, brake: float, steer: float) -> None:
    """On the mutually exclusive domain the control comes back unchanged."""
    for t, b in ((throttle, 0.0), (0.0, brake)):
        ctrl = carla.VehicleControl(throttle=t, steer=steer, brake=b)
        back = apply_command(command_from_vehicle_control(ctrl), ctrl)
        assert (back.throttle, back.brake, back.steer) == (t, b, steer)


@given(signed, signed)
def test_executed_command_only_slows_and_straightens(u: float, s: float) -> None:
    back = command_from_vehicle_control(apply_command(Command(u, s)))
    assert back.u <= u and abs(back.s) <= abs(s)
    assert u - back.u < FLOAT32_ULP_AT_1 and abs(s) - abs(back.s) < FLOAT32_ULP_AT_1
    assert math.copysign(1.0, back.s) == math.copysign(1.0, s) or back.s == 0.0


# ---------------------------------------------------------------------------------------------
# Invalid controls


@pytest.mark.parametrize(
    ("kwargs", "field", "value"),
    [
        ({"throttle": 1.5}, "VehicleControl.throttle", 1.5),
        ({"brake": -0.5}, "VehicleControl.brake", -0.5),
        ({"steer": 2.0}, "VehicleControl.steer", 2.0),
        ({"steer": -1.25}, "VehicleControl.steer", -1.25),
    ],
)
def test_out_of_range_carla_controls_name_the_carla_field(
    kwargs: dict[str, float], field: str, value: float
) -> None:
    with pytest.raises(SceneError) as info:
        command_from_vehicle_control(carla.VehicleControl(**kwargs))
    assert info.value.field == field
    assert info.value.value == value  # CARLA's value, before the sign flip


def test_nan_steer_is_rejected() -> None:
    ctrl = carla.VehicleControl()
    ctrl.steer = float("nan")
    with pytest.raises(SceneError) as info:
        command_from_vehicle_control(ctrl)
    assert info.value.field == "VehicleControl.steer" and "finite" in info.value.reason


def test_object_without_pedals_is_rejected() -> None:
    with pytest.raises(SceneError) as info:
        command_from_vehicle_control(object())
    assert info.value.field == "VehicleControl.throttle"


def test_missing_carla_raises_import_error_saying_pip_install(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "carla", None)
    with pytest.raises(ImportError, match="pip install carla"):
        apply_command(FULL_BRAKE)


# ---------------------------------------------------------------------------------------------
# GuardedAgent with a real clamp guard


@dataclasses.dataclass(frozen=True)
class ClampDecision:
    command: Command
    binding: tuple[str, ...]


@dataclasses.dataclass(frozen=True)
class ClampGuard:
    """x* = (min(u0, u_max), clip(s0, -s_max, s_max)); state = number of steps guarded."""

    u_max: float
    s_max: float

    def step(self, scene: Scene, state: int | None) -> tuple[ClampDecision, int]:
        u0, s0 = scene.proposal.u, scene.proposal.s
        u = min(u0, self.u_max)
        s = min(max(s0, -self.s_max), self.s_max)
        binding = tuple(name for name, hit in (("u", u != u0), ("s", s != s0)) if hit)
        return ClampDecision(Command(u, s), binding), (state or 0) + 1


class ScriptedAgent:
    """Returns the scripted controls in turn and records the arguments it was called with."""

    def __init__(self, controls: list[Any], speed_mps: float = 5.0) -> None:
        self.controls = list(controls)
        self.calls: list[tuple[tuple[Any, ...], dict[str, Any]]] = []
        self.speed_mps = speed_mps

    def run_step(self, *args: Any, **kwargs: Any) -> Any:
        self.calls.append((args, kwargs))
        return self.controls.pop(0)

    def sensors(self) -> list[str]:
        return ["rgb_front", "radar"]


def wrap(agent: ScriptedAgent, **kwargs: Any) -> GuardedAgent[int]:
    def scene_fn(proposal: Command) -> Scene:
        return Scene(Ego(agent.speed_mps), proposal, ((5.0, 0.0),))

    return GuardedAgent(agent, ClampGuard(u_max=0.5, s_max=0.25), scene_fn, **kwargs)


def test_guarded_agent_clamps_the_agent_control_with_carla_signs() -> None:
    """Agent: throttle 0.875, CARLA steer +0.75 (right) = s -0.75. Clamp: u 0.5, s -0.25, i.e.
    CARLA steer +0.25. The hand brake flag is carried over."""
    agent = ScriptedAgent([carla.VehicleControl(throttle=0.875, steer=0.75, hand_brake=True)])
    guarded = wrap(agent)
    out = guarded.run_step({"rgb": 1}, 12.5, extra=True)
    assert agent.calls == [(({"rgb": 1}, 12.5), {"extra": True})]
    assert isinstance(out, carla.VehicleControl)
    assert (out.throttle, out.brake, out.steer, out.hand_brake) == (0.5, 0.0, 0.25, True)
    assert guarded.last_proposal == Command(0.875, -0.75)
    assert guarded.last_decision is not None
    assert guarded.last_decision.command == Command(0.5, -0.25)
    assert guarded.state == 1 and guarded.last_error is None


def test_guarded_agent_passes_an_admissible_control_unchanged_and_keeps_state() -> None:
    controls = [carla.VehicleControl(throttle=0.25, steer=-0.125), carla.VehicleControl(brake=1.0)]
    guarded = wrap(ScriptedAgent(controls))
    first = guarded.run_step()
    assert (first.throttle, first.brake, first.steer) == (0.25, 0.0, -0.125)
    second = guarded.run_step()
    assert (second.throttle, second.brake, second.steer) == (0.0, 1.0, 0.0)
    assert guarded.state == 2
    guarded.reset()
    assert guarded.state is None and guarded.last_decision is None


def test_guarded_agent_starts_from_the_initial_state() -> None:
    guarded = wrap(ScriptedAgent([carla.VehicleControl()]), initial_state=10)
    guarded.run_step()
    assert guarded.state == 11
    guarded.reset()
    assert guarded.state == 10


def test_guarded_agent_brakes_fully_on_an_invalid_control() -> None:
    guarded = wrap(ScriptedAgent([carla.VehicleControl(throttle=1.5, steer=0.3, reverse=True)]))
    out = guarded.run_step()
    assert (out.throttle, out.brake, out.steer, out.reverse) == (0.0, 1.0, 0.0, True)
    assert guarded.last_error is not None
    assert guarded.last_error.field == "VehicleControl.throttle"
    assert guarded.state is None and guarded.last_decision is None


def test_guarded_agent_brakes_fully_on_an_invalid_scene() -> None:
    agent = ScriptedAgent([carla.VehicleControl(throttle=0.25)], speed_mps=float("nan"))
    guarded = wrap(agent)
    out = guarded.run_step()
    assert (out.throttle, out.brake, out.steer) == (0.0, 1.0, 0.0)
    assert guarded.last_error is not None and guarded.last_error.field == "speed_mps"


def test_guarded_agent_without_fail_safe_raises() -> None:
    guarded = wrap(ScriptedAgent([carla.VehicleControl(brake=2.0)]), fail_safe=False)
    with pytest.raises(SceneError, match=r"VehicleControl\.brake"):
        guarded.run_step()


def test_guarded_agent_refuses_a_scene_without_the_agent_proposal() -> None:
    agent = ScriptedAgent([carla.VehicleControl(throttle=0.25)])
    guarded = GuardedAgent(
        agent,
        ClampGuard(0.5, 0.25),
        lambda proposal: Scene(Ego(1.0), Command(0.0, 0.0), ((1.0, 0.0),)),
    )
    with pytest.raises(ValueError, match="proposal"):
        guarded.run_step()


def test_guarded_agent_forwards_other_attributes_to_the_agent() -> None:
    guarded = wrap(ScriptedAgent([]))
    assert guarded.sensors() == ["rgb_front", "radar"]
    with pytest.raises(AttributeError):
        _ = guarded.no_such_attribute


@given(f32_unit, f32_unit, f32_signed)
def test_guarded_output_is_the_clamp_of_the_proposal(throttle: float, brake: float, steer: float) -> None:
    ctrl = carla.VehicleControl(throttle=throttle, steer=steer, brake=brake)
    guarded = wrap(ScriptedAgent([ctrl]))
    x = command_from_vehicle_control(guarded.run_step())
    x0 = command_from_vehicle_control(ctrl)
    assert x.u <= 0.5 and abs(x.s) <= 0.25
    # throttle - brake of two float32 values may need more than 24 bits: rounded toward braking.
    assert 0.0 <= min(x0.u, 0.5) - x.u < FLOAT32_ULP_AT_1
    assert x.s == min(max(x0.s, -0.25), 0.25)

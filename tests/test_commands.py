"""Pedal/steer <-> [u, s] conversions (paper Eq. 1)."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from nsguard_ref.commands import FULL_BRAKE, from_controls, to_controls
from nsguard_ref.errors import SceneError
from nsguard_ref.scene import Command
from nsguard_ref.testing.strategies import commands

unit = st.floats(min_value=0.0, max_value=1.0)
signed_unit = st.floats(min_value=-1.0, max_value=1.0)


def test_known_answers() -> None:
    """By hand: u = tau - beta, s unchanged; the inverse picks the pedal by the sign of u."""
    assert from_controls(0.25, 0.0, 0.5) == Command(0.25, 0.5)
    assert from_controls(0.0, 0.75, -0.5) == Command(-0.75, -0.5)
    assert from_controls(0.0, 0.0, 0.0) == Command(0.0, 0.0)
    assert to_controls(Command(0.25, 0.5)) == (0.25, 0.0, 0.5)
    assert to_controls(Command(-0.75, -0.5)) == (0.0, 0.75, -0.5)
    assert to_controls(Command(0.0, 1.0)) == (0.0, 0.0, 1.0)


def test_full_brake_is_u_minus_one_steer_zero() -> None:
    assert Command(-1.0, 0.0) == FULL_BRAKE
    assert from_controls(0.0, 1.0, 0.0) == FULL_BRAKE
    assert to_controls(FULL_BRAKE) == (0.0, 1.0, 0.0)


def test_both_pedals_map_to_their_difference() -> None:
    """0.75 - 0.25 = 0.5 exactly; back as throttle alone. 0.2 - 0.7 = -0.49999999999999994."""
    assert from_controls(0.75, 0.25, 0.0) == Command(0.5, 0.0)
    assert to_controls(from_controls(0.75, 0.25, 0.0)) == (0.5, 0.0, 0.0)
    assert from_controls(0.2, 0.7, 0.0).u == 0.2 - 0.7 == -0.49999999999999994
    assert from_controls(1.0, 1.0, 0.0) == Command(0.0, 0.0)


def test_negative_zero_is_normalised_on_output() -> None:
    throttle, brake, steer = to_controls(Command(-0.0, -0.0))
    assert (throttle, brake, steer) == (0.0, 0.0, 0.0)
    assert math.copysign(1.0, throttle) == 1.0 and math.copysign(1.0, steer) == 1.0


@given(unit, signed_unit)
def test_throttle_only_round_trips_exactly(throttle: float, steer: float) -> None:
    assert to_controls(from_controls(throttle, 0.0, steer)) == (throttle, 0.0, steer)


@given(unit, signed_unit)
def test_brake_only_round_trips_exactly(brake: float, steer: float) -> None:
    assert to_controls(from_controls(0.0, brake, steer)) == (0.0, brake, steer)


@given(commands())
def test_command_round_trips_exactly_through_controls(cmd: Command) -> None:
    throttle, brake, steer = to_controls(cmd)
    assert throttle == 0.0 or brake == 0.0
    assert 0.0 <= throttle <= 1.0 and 0.0 <= brake <= 1.0
    assert from_controls(throttle, brake, steer) == cmd


@given(unit, unit, signed_unit)
def test_any_pedal_pair_gives_u_in_range_and_a_mutually_exclusive_inverse(
    throttle: float, brake: float, steer: float
) -> None:
    cmd = from_controls(throttle, brake, steer)
    assert cmd.u == throttle - brake and -1.0 <= cmd.u <= 1.0
    t2, b2, _ = to_controls(cmd)
    assert t2 == 0.0 or b2 == 0.0
    assert t2 - b2 == cmd.u


@pytest.mark.parametrize(
    ("args", "field", "value"),
    [
        ((-0.1, 0.0, 0.0), "throttle", -0.1),
        ((1.0000000000000002, 0.0, 0.0), "throttle", 1.0000000000000002),
        ((float("nan"), 0.0, 0.0), "throttle", float("nan")),
        (("0.5", 0.0, 0.0), "throttle", "0.5"),
        ((True, 0.0, 0.0), "throttle", True),
        ((0.0, 1.5, 0.0), "brake", 1.5),
        ((0.0, -1.0, 0.0), "brake", -1.0),
        ((0.0, None, 0.0), "brake", None),
        ((0.0, 0.0, 1.5), "steer", 1.5),
        ((0.0, 0.0, -1.0000000000000002), "steer", -1.0000000000000002),
        ((0.0, 0.0, float("inf")), "steer", float("inf")),
    ],
)
def test_out_of_range_controls_raise_scene_error_naming_the_argument(
    args: tuple[Any, Any, Any], field: str, value: Any
) -> None:
    with pytest.raises(SceneError) as info:
        from_controls(*args)
    assert info.value.field == field
    assert repr(value) in str(info.value)


def test_to_controls_rejects_non_commands() -> None:
    with pytest.raises(SceneError) as info:
        to_controls((0.5, 0.0))  # type: ignore[arg-type]
    assert info.value.field == "cmd"


def test_range_edges_are_accepted() -> None:
    assert from_controls(1.0, 0.0, -1.0) == Command(1.0, -1.0)
    assert from_controls(0.0, 1.0, 1.0) == Command(-1.0, 1.0)
    assert from_controls(1, 0, 0) == Command(1.0, 0.0)

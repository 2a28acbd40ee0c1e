"""The physical domain (spec/scene.schema.json, nsguard_ref.domain): inside it no lowered formula
overflows; outside it a scene is invalid input naming the field.

Each rule's composition is evaluated, through the lowering the guard runs (``Formulas.evaluate``)
and the fast guard's (``evaluate_vec``), at every corner of the ranges its measured inputs can take
when the scene lies in the domain, under every profile and under the parameters at the edges of
their own ranges that make the numbers largest (weakest braking, longest delay, finest comfort
speed): every stage is finite and every bound in [−1, 1].
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from nsguard_ref.domain import MAX_WAYPOINTS, RANGES, domain_range
from nsguard_ref.formulas import Formulas
from nsguard_ref.guard import Guard
from nsguard_ref.params import PROFILES, load_params
from nsguard_ref.rules.r1_collision import MIN_COS_FOR_RADIAL

V = RANGES["ego.speed_mps"]
COORD = RANGES["point.x_m"]
SIZE = RANGES["detection.length_m"]
RADIAL = RANGES["radar_return.radial_velocity_mps"]
VEL = RANGES["detection.vx_mps"]


def _params() -> list[tuple[str, object]]:
    out: list[tuple[str, object]] = [(p, load_params(p)) for p in PROFILES]
    weak = load_params("sampled").replace(
        a_ego_mps2=0.5,
        a_obs_mps2=0.5,
        a_brake_max_mps2=1.0,
        a_red_mps2=load_params("paper").a_red_mps2,
        delta_brake_s=3.0,
        v_comfort_mps=0.1,
        front_overhang_m=5.0,
        margin_m=10.0,
    )
    out.append(("sampled at its parameter edges", weak))
    return out


def _r1_input_ranges(f: Formulas) -> dict[str, tuple[float, ...]]:
    """Corners of (gap, v_obs, v_ego) for scenes in the domain.

    gap: from an object 1 km behind (minus the largest offsets) to the longest path
    (MAX_WAYPOINTS segments of at most 2√2 km) extended by the stopping distance; v_obs: a radar
    return's v_ego + v_r / cos θ with cos θ >= MIN_COS_FOR_RADIAL, or a reported velocity.
    """
    p = f.params
    reach = p.front_overhang_m + p.margin_m + f.stopping_distance_m(V.hi)
    gap_lo = COORD.lo - p.front_overhang_m - SIZE.hi / 2 - p.margin_m - p.n_hold * V.hi * p.dt_s
    gap_hi = MAX_WAYPOINTS * 2 * math.sqrt(2) * COORD.hi + reach
    v_obs = V.hi + max(abs(RADIAL.lo), RADIAL.hi) / MIN_COS_FOR_RADIAL
    return {
        "gap": (gap_lo, -1.0, 0.0, 5e-324, p.d_emergency_m, 1.0, gap_hi),
        "v_obs": (-v_obs, -math.hypot(VEL.hi, VEL.hi), 0.0, 1e-300, v_obs),
        "v_ego": (V.lo, 5e-324, 1e-9, V.hi),
    }


@pytest.mark.parametrize(("name", "params"), _params(), ids=[n for n, _ in _params()])
def test_every_composition_is_finite_at_the_domain_edges(name: str, params: object) -> None:
    f = Formulas(params)  # type: ignore[arg-type]
    p = f.params
    r1 = _r1_input_ranges(f)
    lines = (COORD.lo, -p.tl_buffer_m, 0.0, COORD.hi)
    speeds = r1["v_ego"]
    cases: dict[str, list[tuple[float, ...]]] = {
        "R1": list(itertools.product(r1["gap"], r1["v_obs"], speeds)),
        "R2": list(
            itertools.product(speeds, (RANGES["scene.speed_limit_mps"].hi, 5e-324, p.urban_ceiling_mps))
        ),
        "R3": list(itertools.product(speeds, lines, (0.0, 1.0))),
        "R4": list(
            itertools.product(
                speeds, (5e-324, 1.0, COORD.hi), (COORD.lo, 0.0, COORD.hi), (VEL.lo, 0.0, VEL.hi)
            )
        ),
        "R5": list(itertools.product(speeds, (5e-324, 1.0, RANGES["ego.wheelbase_m"].hi))),
    }
    for rule, inputs in cases.items():
        for args in inputs:
            out = f.evaluate(rule, *args)
            for stage, value in out.items():
                if isinstance(value, bool):
                    continue
                assert math.isfinite(value), f"{name} {rule}{args}: stage {stage} = {value}"
            bound = list(out.values())[-1]
            assert -1.0 <= bound <= 1.0, f"{name} {rule}{args}: bound {bound}"
        cols = [np.array(c) for c in zip(*inputs, strict=True)]
        vec = f.evaluate_vec(rule, *cols)
        for stage, value in vec.items():
            arr = np.asarray(value)
            if arr.dtype != np.bool_:
                assert np.all(np.isfinite(arr)), f"{name} {rule} (numpy): stage {stage} not finite"
    for v in speeds:
        assert math.isfinite(f.stopping_distance_m(v))


def test_the_ranges_are_read_from_the_schema_and_name_their_fields() -> None:
    """Known answers: the ranges chosen in spec/scene.schema.json."""
    assert domain_range("ego.speed_mps").text == "[0, 100]"
    assert domain_range("ego.wheelbase_m").text == "(0, 20]"
    assert domain_range("point.x_m").text == "[-1000, 1000]"
    assert domain_range("radar_return.radial_velocity_mps").text == "[-200, 200]"
    assert domain_range("detection.length_m").text == "[0, 50]"
    assert MAX_WAYPOINTS == 10_000
    with pytest.raises(KeyError, match="known"):
        domain_range("ego.nothing")


@pytest.mark.parametrize(
    ("path", "inside", "outside"),
    [
        (("ego", "speed_mps"), 100.0, math.nextafter(100.0, 200.0)),
        (("ego", "wheelbase_m"), 20.0, 20.5),
        (("waypoints", 0, 1), -1000.0, -1000.0000000000001),
        (("speed_limit_mps",), 100.0, 100.1),
        (("traffic_light", "stop_line_m"), -1000.0, -1001.0),
    ],
)
def test_the_range_edges_are_inside_and_one_step_beyond_is_invalid(
    path: tuple[object, ...], inside: float, outside: float
) -> None:
    g = Guard("paper")
    for value, ok in ((inside, True), (outside, False)):
        sc: dict[str, object] = {
            "ego": {"speed_mps": 10.0},
            "proposal": {"u": 0.5, "s": 0.0},
            "waypoints": [[10.0, 0.0], [20.0, 0.0]],
            "traffic_light": {"state": "green", "stop_line_m": 30.0},
        }
        target: object = sc
        for key in path[:-1]:
            target = target[key]  # type: ignore[index]
        target[path[-1]] = value  # type: ignore[index]
        d, _ = g.step(sc)
        assert (d.status == "ok") is ok, (path, value, d.reason)
        if not ok:
            assert d.reason is not None and "physical domain" in d.reason

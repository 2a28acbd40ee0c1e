"""Edge vectors: singular speeds, the three profiles on the same scenes, the exact projection
alone, bad inputs (the fail-safe command and the field the error names).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import numpy as np

from nsguard_ref.errors import InfeasibleError, NsguardError, SceneError
from nsguard_ref.params import PROFILES
from nsguard_ref.projection import Projector
from nsguard_ref.scene import Scene
from nsguard_ref.testing.builders import light, pedestrian, radar, scene_dict, vehicle
from nsguard_ref.vectors.cases_rules import r5_boundary_speed_mps
from nsguard_ref.vectors.io import apply_nonfinite, set_path
from nsguard_ref.vectors.reference import Reference, fraction, step_case


def singular_cases(ref: Reference) -> list[dict[str, Any]]:
    v_star = r5_boundary_speed_mps(ref.params("paper", None))
    busy = {
        "detections": [vehicle(12.0), pedestrian(15.0, 1.0)],
        "radar": [radar(12.0, 0.0, 0.0), radar(25.0, 0.5, -3.0)],
        "traffic_light": light(20.0),
        "speed_limit_mps": 10.0,
    }
    c = []
    for v, what in (
        (0.0, "zero"),
        (5e-324, "smallest_subnormal"),
        (1e-300, "square_underflows"),
        (1e-160, "square_subnormal"),
        (1e-9, "tiny"),
        (v_star, "r5_boundary"),
    ):
        c.append(
            step_case(
                ref,
                f"singular_speed_{what}",
                f"Ego speed {v!r} m/s with every rule present (obstacle, pedestrian, red light, limit, "
                "large steer): no division by zero, no NaN; at v -> 0 the R5 cap is exactly 1.",
                scene_dict(v, u=1.0, s=0.9, **busy),
            )
        )
    for v, what in ((0.0, "zero"), (5e-324, "smallest_subnormal")):
        c.append(
            step_case(
                ref,
                f"singular_speed_{what}_empty",
                "The same speed on an empty road.",
                scene_dict(v, u=1.0, s=-1.0),
            )
        )
    c.append(
        step_case(
            ref,
            "singular_obstacle_at_origin",
            "A radar return at the ego's reference point (range 0): no line of sight, taken as static.",
            scene_dict(5.0, radar=[radar(0.0, 0.0, -5.0)]),
        )
    )
    c.append(
        step_case(
            ref,
            "singular_single_waypoint_at_origin",
            "One waypoint at the origin: a degenerate path of zero length.",
            scene_dict(5.0, waypoints=[[0.0, 0.0]], detections=[vehicle(10.0)]),
        )
    )
    return c


def profiles_cases(ref: Reference) -> list[dict[str, Any]]:
    scenes = {
        "leader": scene_dict(12.0, detections=[vehicle(30.0)], radar=[radar(30.0, 0.0, -4.0)]),
        "red_light": scene_dict(12.0, traffic_light=light(25.0)),
        "pedestrian": scene_dict(12.0, detections=[pedestrian(25.0, 0.5)]),
    }
    return [
        step_case(
            ref,
            f"profile_{profile}_{what}",
            f"The same {what} scene under the {profile} profile.",
            sc,
            profile=profile,
        )
        for what, sc in scenes.items()
        for profile in PROFILES
    ]


def projection_cases(ref: Reference) -> list[dict[str, Any]]:
    problems: list[tuple[str, str, list[list[float]], list[float], list[float]]] = [
        (
            "single_coupled_row",
            "u + s <= 0 from (1/2, 1/2): x* = (0, 0), multiplier 1/2.",
            [[1.0, 1.0]],
            [0.0],
            [0.5, 0.5],
        ),
        ("inside_untouched", "x0 inside C: x* = x0, no active row.", [[1.0, 1.0]], [0.5], [0.1, 0.2]),
        (
            "two_coupled_rows_vertex",
            "u + s <= 0.2 and u - s <= 0.1 from (1, 0): the vertex.",
            [[1.0, 1.0], [1.0, -1.0]],
            [0.2, 0.1],
            [1.0, 0.0],
        ),
        (
            "coupled_and_box",
            "0.5 u + s <= 0.3 from (-1, 1): meets the box row -u <= 1.",
            [[0.5, 1.0]],
            [0.3],
            [-1.0, 1.0],
        ),
        (
            "skew_rows",
            "Two skew rows with dyadic coefficients.",
            [[0.5, 1.0], [-1.0, 0.25]],
            [0.25, 0.125],
            [0.9, 0.8],
        ),
        (
            "non_dyadic_looking_inputs",
            "Coefficients 0.1 and 0.3 (exact binary values, not tenths).",
            [[1.0, 0.3], [0.1, 1.0]],
            [0.2, 0.4],
            [0.7, 0.9],
        ),
        (
            "outside_box",
            "x0 outside the box [-1, 1]^2: the box is a constraint.",
            [[1.0, 1.0]],
            [1.5],
            [2.0, -3.0],
        ),
        (
            "rules_table_axis_aligned",
            "The shipped rules table (axis-aligned): x* is the coordinate clamp.",
            [list(map(float, row)) for row in ref.guard("paper", None).table.D],
            [0.3, 1.0, -0.2, 1.0, 0.144, 0.144],
            [0.9, -0.5],
        ),
        (
            "infeasible",
            "u <= -0.5 and -u <= -0.5: C is empty.",
            [[1.0, 0.0], [-1.0, 0.0]],
            [-0.5, -0.5],
            [0.0, 0.0],
        ),
        (
            "redundant_parallel_rows",
            "Parallel rows u + s <= 0.4 and 2u + 2s <= 1: the tighter binds.",
            [[1.0, 1.0], [2.0, 2.0]],
            [0.4, 1.0],
            [1.0, 1.0],
        ),
    ]
    cases = []
    for name, description, D, g, x0 in problems:
        case: dict[str, Any] = {
            "name": f"projection_{name}",
            "kind": "projection",
            "description": description,
            "D": D,
            "g": g,
            "x0": x0,
        }
        try:
            p = Projector(np.array(D, dtype=np.float64)).project(x0, g)
        except InfeasibleError:
            case["expected"] = {"infeasible": True}
        else:
            case["expected"] = {
                "infeasible": False,
                "x": list(p.x),
                "x_exact": [fraction(v) for v in p.x_exact],
                "active": list(p.active),
                "multipliers": [fraction(v) for v in p.multipliers],
            }
        cases.append(case)
    return cases


def invalid_cases(ref: Reference) -> list[dict[str, Any]]:
    base = scene_dict(5.0)
    bad: list[tuple[str, str, Callable[[dict[str, Any]], None], list[tuple[list[Any], str]]]] = [
        ("speed_nan", "Ego speed NaN.", lambda d: None, [(["ego", "speed_mps"], "nan")]),
        ("speed_inf", "Ego speed +inf.", lambda d: None, [(["ego", "speed_mps"], "inf")]),
        ("proposal_s_minus_inf", "Steering proposal -inf.", lambda d: None, [(["proposal", "s"], "-inf")]),
        ("waypoint_nan", "A waypoint coordinate NaN.", lambda d: None, [(["waypoints", 0, 1], "nan")]),
        ("speed_negative", "Negative ego speed.", lambda d: d["ego"].update(speed_mps=-1.0), []),
        ("waypoints_empty", "No waypoints (T >= 1 is required).", lambda d: d.update(waypoints=[]), []),
        (
            "waypoint_not_a_pair",
            "A waypoint with three numbers.",
            lambda d: d.update(waypoints=[[1.0, 2.0, 3.0]]),
            [],
        ),
        ("u_too_large", "|u| > 1.", lambda d: d["proposal"].update(u=1.5), []),
        (
            "confidence_above_one",
            "Detection confidence 1.2.",
            lambda d: d.update(detections=[{**vehicle(5.0), "confidence": 1.2}]),
            [],
        ),
        (
            "class_unknown",
            "Unknown detection class.",
            lambda d: d.update(detections=[{**vehicle(5.0), "class": "dragon"}]),
            [],
        ),
        (
            "velocity_half_given",
            "vx without vy.",
            lambda d: d.update(detections=[{**vehicle(5.0), "vx_mps": 1.0}]),
            [],
        ),
        (
            "light_confidence_negative",
            "Traffic-light BEV confidence -0.1.",
            lambda d: d.update(traffic_light={"state": "red", "stop_line_m": 10.0, "confidence_bev": -0.1}),
            [],
        ),
        (
            "light_state_unknown",
            "Traffic-light state 'blue'.",
            lambda d: d.update(traffic_light={"state": "blue", "stop_line_m": 10.0}),
            [],
        ),
        ("speed_limit_zero", "Speed limit 0 (must be > 0).", lambda d: d.update(speed_limit_mps=0.0), []),
        ("proposal_missing", "No proposal.", lambda d: d.pop("proposal"), []),
        ("unknown_key", "An unknown top-level key.", lambda d: d.update(velocity=3.0), []),
        ("speed_is_text", "Ego speed given as a string.", lambda d: d["ego"].update(speed_mps="5"), []),
        ("speed_is_bool", "Ego speed given as true.", lambda d: d["ego"].update(speed_mps=True), []),
        ("step_negative", "Negative step index.", lambda d: d.update(step=-1), []),
    ]
    guard = ref.guard("paper", None)
    cases = []
    for name, description, mutate, nonfinite in bad:
        raw = json.loads(json.dumps(base))
        mutate(raw)
        for path, _ in nonfinite:
            set_path(raw, path, 0.0)  # a JSON placeholder; the case says what to substitute
        actual = json.loads(json.dumps(raw))
        apply_nonfinite(actual, [{"path": p, "value": v} for p, v in nonfinite])
        try:
            Scene.from_dict(actual)
        except SceneError as exc:
            error_field = exc.field
        else:
            raise NsguardError(f"vector invalid_{name}: the reference accepted the scene")
        decision, _ = guard.step(actual)
        case: dict[str, Any] = {
            "name": f"invalid_{name}",
            "kind": "invalid",
            "description": description,
            "profile": "paper",
            "scene": raw,
        }
        if nonfinite:
            case["nonfinite"] = [{"path": p, "value": v} for p, v in nonfinite]
        case["expected"] = {
            "status": decision.status,
            "error_field": error_field,
            "command": decision.command.to_dict(),
        }
        cases.append(case)
    return cases

"""The R2 … R5 vectors: speed limit, red light, pedestrian, steering cap (with the R5 boundary
speed solved from the bicycle derivation).
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations import symbols as S
from nsguard_ref.params import Params
from nsguard_ref.testing.builders import light, pedestrian, scene_dict
from nsguard_ref.vectors.boundary import bound_of
from nsguard_ref.vectors.reference import Reference
from nsguard_ref.vectors.spec import Boundary, Step, build


def r2_cases(ref: Reference) -> list[dict[str, Any]]:
    speed = bound_of("speed")
    p = ref.params("paper", None)

    def limited(v: float) -> dict[str, Any]:
        return scene_dict(v, speed_limit_mps=10.0)

    return build(
        ref,
        [
            Boundary(
                "r2_active",
                "Limit 10 m/s, speed rising: R2 becomes active (g_speed < 1)",
                "speed_mps",
                limited,
                lambda d: speed(d) < 1.0,
                0.0,
                10.0,
            ),
            Boundary(
                "r2_sign",
                "Limit 10 m/s: g_speed turns negative above the limit",
                "speed_mps",
                limited,
                lambda d: speed(d) < 0.0,
                5.0,
                15.0,
            ),
            Boundary(
                "r2_floor",
                "Limit 10 m/s: g_speed reaches the mild-braking floor g_speed_min",
                "speed_mps",
                limited,
                lambda d: speed(d) <= p.g_speed_min,
                10.0,
                20.0,
            ),
            Boundary(
                "r2_urban_ceiling",
                "No posted limit: the urban ceiling applies; g_speed turns negative",
                "speed_mps",
                lambda v: scene_dict(v),
                lambda d: speed(d) < 0.0,
                5.0,
                30.0,
            ),
            *[
                Step(
                    f"r2_limit_10_v_{v:g}".replace(".", "p"),
                    "Limit 10 m/s: g = clip((10 - v)/v_comfort, g_speed_min, 1).",
                    limited(v),
                )
                for v in (8.5, 10.5, 20.0)
            ],
        ],
    )


def r3_cases(ref: Reference) -> list[dict[str, Any]]:
    red = bound_of("red")
    return build(
        ref,
        [
            Boundary(
                "r3_stop",
                "Red light, stop line 30 m, speed rising: g_red turns negative where v "
                "exceeds the stopping speed of the buffered distance",
                "speed_mps",
                lambda v: scene_dict(v, traffic_light=light(30.0)),
                lambda d: red(d) < 0.0,
                1.0,
                30.0,
            ),
            Boundary(
                "r3_line_passed",
                "Red light, v 5, stop line coming closer and passing: the rule "
                "stays active until the line is more than the buffer behind",
                "stop_line_m",
                lambda x: scene_dict(5.0, traffic_light=light(x)),
                lambda d: red(d) < 1.0,
                -10.0,
                0.0,
            ),
            Boundary(
                "r3_dilemma_zone",
                "dilemma_zone = true, stop line 10 m, speed rising: once full braking "
                "cannot stop before the line the stop is not forced",
                "speed_mps",
                lambda v: scene_dict(v, traffic_light=light(10.0)),
                lambda d: red(d) == 1.0,
                8.0,
                20.0,
                override={"dilemma_zone": True},
            ),
            *[
                Step(
                    f"r3_stop_v_{v:g}", "Red light at 30 m, P = 1.", scene_dict(v, traffic_light=light(30.0))
                )
                for v in (14.0, 16.0)
            ],
            Step(
                "r3_green_inactive",
                "Green light: inactive.",
                scene_dict(16.0, traffic_light=light(30.0, state="green")),
            ),
            Step(
                "r3_none_state_inactive",
                "A light without a usable state: inactive.",
                scene_dict(16.0, traffic_light=light(30.0, state="none")),
            ),
            Step(
                "r3_yellow_paper",
                "Yellow is not red in the paper profile.",
                scene_dict(16.0, traffic_light=light(30.0, state="yellow")),
            ),
            Step(
                "r3_yellow_is_red_option",
                "yellow_is_red = true: yellow brakes like red.",
                scene_dict(16.0, traffic_light=light(30.0, state="yellow")),
                override={"yellow_is_red": True},
            ),
            *[
                Step(
                    f"r3_confidence_bev_{conf:g}".replace(".", "p"),
                    f"v 16, stop line 30: graded g_red = 1 - P (1 - g_raw) with P = {conf} (BEV); "
                    "g_raw is in details.",
                    scene_dict(16.0, traffic_light=light(30.0, conf)),
                )
                for conf in (0.0, 0.25, 0.5, 0.75, 1.0)
            ],
            Step(
                "r3_confidence_detector_fallback",
                "No BEV confidence: the detector's 0.5 grades the bound.",
                scene_dict(16.0, traffic_light=light(30.0, None, detector=0.5)),
            ),
            Step(
                "r3_confidence_bev_wins",
                "Both given: BEV (0.25) is used, not the detector (0.9).",
                scene_dict(16.0, traffic_light=light(30.0, 0.25, detector=0.9)),
            ),
            Step(
                "r3_confidence_absent",
                "No confidence at all: taken as certain (P = 1).",
                scene_dict(16.0, traffic_light=light(30.0, None)),
            ),
            Step(
                "r3_dilemma_zone_off_paper",
                "Paper profile (option off): 13 m/s at 10 m still brakes.",
                scene_dict(13.0, traffic_light=light(10.0)),
            ),
        ],
    )


def r4_cases(ref: Reference) -> list[dict[str, Any]]:
    ped = bound_of("ped")
    return build(
        ref,
        [
            Boundary(
                "r4_corridor",
                "v 10, standing pedestrian 20 m ahead moving sideways: in the crossing "
                "corridor while |y| <= omega_ped + v_ped_max t_reach",
                "y_m",
                lambda y: scene_dict(10.0, detections=[pedestrian(20.0, y)]),
                lambda d: ped(d) == 1.0,
                0.0,
                8.0,
            ),
            Boundary(
                "r4_sign",
                "Standing pedestrian 20 m ahead on the path, speed rising: g_ped turns "
                "negative above the stopping speed",
                "speed_mps",
                lambda v: scene_dict(v, detections=[pedestrian(20.0, 0.0)]),
                lambda d: ped(d) < 0.0,
                1.0,
                25.0,
            ),
            *[
                Step(
                    f"r4_closing_speed_{name}",
                    "v_ref = v_ego + approach: walking toward at 1 m/s, unknown velocity (v_ped_max), "
                    "walking away (0).",
                    scene_dict(10.0, detections=[pedestrian(20.0, 0.0, vx)]),
                )
                for vx, name in ((-1.0, "toward"), (None, "unknown"), (2.0, "away"))
            ],
            Step(
                "r4_behind_ignored",
                "A pedestrian behind the ego is ignored.",
                scene_dict(10.0, detections=[pedestrian(-3.0, 0.0)]),
            ),
            Step(
                "r4_standing_ego",
                "v 0: t_reach is capped, the corridor stays finite.",
                scene_dict(0.0, detections=[pedestrian(10.0, 2.0)]),
            ),
        ],
    )


def r5_boundary_speed_mps(params: Params) -> float:
    r"""The speed at which R5's cap leaves 1, from the bicycle derivation: solve s_cap(v) = 1.

    .. math:: s_\text{cap}(v) = \frac{A_\text{lat,max} L}{g_s v^2} = 1

    solved symbolically for v > 0 and evaluated to 30 digits, then rounded to the nearest double.
    """
    v = S.v_ego.symbol
    cap = (
        DERIVATIONS["bicycle"]
        .result("s_cap")
        .subs(
            {
                S.wheelbase.symbol: sp.Rational(repr(params.wheelbase_m)),
                S.steer_gain.symbol: sp.Rational(repr(params.steer_gain_rad)),
                S.a_lat_max.symbol: sp.Rational(repr(params.a_lat_max_mps2)),
            }
        )
    )
    roots = [r for r in sp.solve(sp.Eq(cap, 1), v) if r.is_positive]
    return float(sp.N(roots[0], 30))


def r5_cases(ref: Reference) -> list[dict[str, Any]]:
    v_star = r5_boundary_speed_mps(ref.params("paper", None))
    return build(
        ref,
        [
            Boundary(
                "r5_cap",
                "Proposal s = 0.9, speed rising: the steering cap leaves 1 where g_s v^2 = A_lat_max L",
                "speed_mps",
                lambda v: scene_dict(v, u=0.0, s=0.9),
                lambda d: d.bounds["lat"] < 1.0,
                1.0,
                10.0,
            ),
            Step(
                "r5_cap_symbolic_v_star",
                f"v* = sqrt(A_lat_max L / g_s) = {v_star!r} m/s, solved from the bicycle derivation "
                "(s_cap(v) = 1) and rounded to the nearest double.",
                scene_dict(v_star, u=0.0, s=0.9),
            ),
            *[
                Step(f"r5_cap_{side}", "Proposal s = 0.9 (left).", scene_dict(v, u=0.0, s=0.9))
                for v, side in (
                    (v_star * 0.999, "0p999_v_star"),
                    (v_star * 1.001, "1p001_v_star"),
                    (10.0, "10"),
                    (30.0, "30"),
                )
            ],
            Step(
                "r5_right_steer",
                "Right steer -0.9 at 10 m/s: the row -s <= s_max binds.",
                scene_dict(10.0, u=0.0, s=-0.9),
            ),
            Step(
                "r5_floor",
                "60 m/s: the quotient is below s_floor 0.1; the cap is the floor.",
                scene_dict(60.0, u=0.0, s=0.5),
            ),
            Step(
                "r5_wheelbase_override",
                "Scene wheelbase 2.654 m (twice the profile's): the cap at 10 m/s doubles.",
                scene_dict(10.0, u=0.0, s=0.9, ego={"speed_mps": 10.0, "wheelbase_m": 2.654}),
            ),
        ],
    )

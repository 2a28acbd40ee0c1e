"""The ``sampled`` profile's vectors: scenes where the one-period cap binds R1, R3 or R4."""

from __future__ import annotations

from typing import Any

from nsguard_ref.errors import NsguardError
from nsguard_ref.scene import Scene
from nsguard_ref.testing.builders import light, pedestrian, scene_dict, vehicle
from nsguard_ref.vectors.reference import Reference, step_case


def _cap_case(
    ref: Reference, name: str, description: str, scene: dict[str, Any], rule: str
) -> dict[str, Any]:
    """A ``sampled`` step case in which ``rule``'s bound is the one-period cap.

    Checked on the reference, else :class:`~nsguard_ref.errors.NsguardError`: the cap u_cap(v_ego,
    d) at the rule's hazard distance is below the template (R3: the graded template) and is the
    rule's value, so min(template, u_cap) = u_cap < template (read from the rule's own stages);
    and the same guard without the cap executes a different u, so a port that drops the cap fails
    the case on the command as well as on the bound.
    """
    case = step_case(ref, name, description, scene, "sampled")
    guard = ref.guard("sampled", None)
    decision, _ = guard.step(scene)
    out = decision.outputs[rule]
    f, p, info = guard.formulas, guard.params, out.details
    sc = Scene.from_dict(scene)
    v = sc.ego.speed_mps
    # The rule's own stages (its composition), at the inputs the rule measured.
    if rule == "R1":
        d = info["gap_m"]
        stages = f.evaluate("R1", d, info["v_obs_mps"], v)
        template = stages["g_template"]
    elif rule == "R3":
        if sc.traffic_light is None:
            raise NsguardError(f"vector {name}: R3 needs a traffic light")
        d = info["d_m"]
        stages = f.evaluate("R3", v, sc.traffic_light.stop_line_m, info["confidence"])
        template = stages["g_graded"]
    elif rule == "R4":
        d = info["d_m"]
        ped = next(det for det in sc.detections if det.cls == "pedestrian" and det.x_m == info["x_m"])
        toward = p.v_ped_max_mps if ped.vx_mps is None else -ped.vx_mps
        stages = f.evaluate("R4", v, ped.x_m, ped.y_m, toward)
        template = stages["g_template"]
    else:
        raise NsguardError(f"vector {name}: no sampled-data cap in rule {rule}")
    cap, capped = stages["u_cap"], out.value
    if not (cap < template and capped == cap):
        raise NsguardError(
            f"vector {name}: the sampled cap does not bind {rule}: template {template!r}, "
            f"u_cap {cap!r}, rule value {capped!r}"
        )
    uncapped, _ = ref.guard("sampled", {"sampled": False}).step(scene)
    if uncapped.command.u == decision.command.u:
        raise NsguardError(f"vector {name}: without the cap the command is the same ({uncapped.command})")
    case["description"] = (
        f"{description} Template {template:.6g} > u_cap(v_ego, {d:.6g} m) = {cap:.6g}: the cap "
        f"binds ({rule}'s value is u_cap); without it u* would be {uncapped.command.u:.6g}."
    )
    return case


def sampled_cap_cases(ref: Reference) -> list[dict[str, Any]]:
    return [
        _cap_case(
            ref,
            "sampled_cap_r1_static_car",
            "v_ego 5, a static car (no radar, no velocity) at 9.5 m: gap 9.5 - 2.5 - 2 - 1 = 4 m.",
            scene_dict(5.0, detections=[vehicle(9.5)]),
            "R1",
        ),
        _cap_case(
            ref,
            "sampled_cap_r1_leader_pulling_away",
            "v_ego 7, a leader at 12 m (gap 6.5 m) pulling away at 14 m/s (reported velocity): "
            "no throttle block, the template is 1, the cap (taken for a static obstacle, after the "
            "worst case of the delay) asks for braking.",
            scene_dict(7.0, detections=[{**vehicle(12.0), "vx_mps": 14.0, "vy_mps": 0.0}]),
            "R1",
        ),
        _cap_case(
            ref,
            "sampled_cap_r3_red_light",
            "v_ego 8, red light (P = 1), stop line 12.25 m: d = 12.25 - 2.5 - 2 = 7.75 m.",
            scene_dict(8.0, traffic_light=light(12.25)),
            "R3",
        ),
        _cap_case(
            ref,
            "sampled_cap_r3_red_light_creeping",
            "v_ego 3.5, red light (P = 1), stop line 7.25 m: d = 2.75 m; the cap still allows a little "
            "throttle.",
            scene_dict(3.5, traffic_light=light(7.25)),
            "R3",
        ),
        _cap_case(
            ref,
            "sampled_cap_r4_pedestrian",
            "v_ego 8, a pedestrian standing (vx 0) on the path at 13.25 m: d = 13.25 - 2.5 - 3 = 7.75 m, "
            "v_ref = 8.",
            scene_dict(8.0, detections=[pedestrian(13.25, 0.0)]),
            "R4",
        ),
        _cap_case(
            ref,
            "sampled_cap_r4_pedestrian_creeping",
            "v_ego 3.5, a pedestrian standing on the path at 8.25 m: d = 2.75 m; the cap still allows a "
            "little throttle.",
            scene_dict(3.5, detections=[pedestrian(8.25, 0.0)]),
            "R4",
        ),
    ]

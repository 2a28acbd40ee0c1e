"""R4 — pedestrian right-of-way protection (g_ped, paper Table 1).

A pedestrian ahead is in the crossing corridor if |y| <= ω_ped + v_ped_max·t_reach, where t_reach
is the ego's time to reach it at its current speed (capped at t_reach_max, so the corridor stays
finite at v = 0). Its bound is the template (Eq. 8) with d = x − front overhang − buffer (x is
measured from the ego's reference point), braking a_ped, and the
worst-case closing speed v_ref = v_ego + the pedestrian's approach component (its speed toward the
ego, −vx when known; v_ped_max when not).
"""

from __future__ import annotations

import math

from nsguard_ref.rules.base import Hazard, RuleContext, RuleOutput, inactive, sampled_cap


class R4Pedestrian:
    """Pedestrian bound g_ped."""

    name = "R4"
    bound = "ped"
    title = "Pedestrian right-of-way protection"

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        p, f, v_ego = ctx.params, ctx.formulas, ctx.scene.ego.speed_mps
        best: tuple[float, str, dict[str, float]] | None = None
        for det in ctx.scene.detections:
            if det.cls != "pedestrian" or det.confidence < p.c_min or det.x_m <= 0.0:
                continue
            t_reach = min(det.x_m / v_ego, p.ped_t_reach_max_s) if v_ego > 0 else p.ped_t_reach_max_s
            corridor = p.omega_ped_m + p.v_ped_max_mps * t_reach
            if abs(det.y_m) > corridor:
                continue
            approach = p.v_ped_max_mps if det.vx_mps is None else max(0.0, -det.vx_mps)
            v_ref = v_ego + approach
            d = det.x_m - p.front_overhang_m - p.ped_buffer_m
            g = sampled_cap(ctx, f.template(f.v_stop_mps(d, p.a_ped_mps2), v_ref), d)
            info = {
                "x_m": det.x_m,
                "y_m": det.y_m,
                "d_m": d,
                "v_ref_mps": v_ref,
                "corridor_m": corridor,
                "t_reach_s": t_reach,
            }
            what = f"pedestrian at x {det.x_m:.1f} m, y {det.y_m:.1f} m"
            if best is None or g < best[0] or (g == best[0] and d < best[2]["d_m"]):
                best = (g, what, info)
        if best is None:
            return inactive(self.name, self.bound, "no pedestrian in the crossing corridor")
        g, what, info = best
        reason = (
            f"R4: {what} within corridor ±{info['corridor_m']:.1f} m, closing {info['v_ref_mps']:.1f} m/s"
        )
        assert math.isfinite(g)
        return RuleOutput(self.name, self.bound, g, g < 1.0, reason, info, Hazard(info["d_m"], what))

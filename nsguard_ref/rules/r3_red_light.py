"""R3 — red-light stop compliance (g_red, paper §3.2 and Table 1).

The template (Eq. 8) with d = stop-line distance − front overhang − buffer (the stop-line distance
is measured from the ego's reference point; the nose must stop before the line), v_ref = v_ego and
a_red, graded by the
cue's confidence P (BEV primary, detector fallback): g_red = 1 − P·(1 − g_raw), so P = 1 is the
full rule and P = 0 no rule. Active on red (and on yellow when ``yellow_is_red``); a light more
than the buffer behind the stop line is inactive. With ``dilemma_zone`` on, a stop that even
a_brake_max cannot make before the line is not forced inside the junction.
"""

from __future__ import annotations

from nsguard_ref.rules.base import Hazard, RuleContext, RuleOutput, inactive, sampled_cap


class R3RedLight:
    """Red-light bound g_red."""

    name = "R3"
    bound = "red"
    title = "Red-light stop compliance"

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        p, f, v_ego = ctx.params, ctx.formulas, ctx.scene.ego.speed_mps
        tl = ctx.scene.traffic_light
        if tl is None or tl.state in ("green", "none"):
            return inactive(self.name, self.bound, "no red light")
        if tl.state == "yellow" and not p.yellow_is_red:
            return inactive(self.name, self.bound, "yellow light (not treated as red)")
        if tl.stop_line_m < -p.tl_buffer_m:
            return inactive(self.name, self.bound, f"stop line passed ({tl.stop_line_m:.1f} m)")
        if p.dilemma_zone and v_ego > f.v_stop_mps(tl.stop_line_m, p.a_brake_max_mps2):
            return inactive(
                self.name, self.bound, f"dilemma zone: cannot stop within {tl.stop_line_m:.1f} m, proceeding"
            )
        d = tl.stop_line_m - p.front_overhang_m - p.tl_buffer_m
        # the sampled-data cap belongs to the full rule; the confidence then grades it (P = 0: no rule)
        g_raw = sampled_cap(ctx, f.template(f.v_stop_mps(d, p.a_red_mps2), v_ego), d)
        if tl.confidence_bev is not None:
            conf, source = tl.confidence_bev, "BEV"
        elif tl.confidence_detector is not None:
            conf, source = tl.confidence_detector, "detector"
        else:
            conf, source = 1.0, "no confidence given, taken as certain"
        g = 1.0 - conf * (1.0 - g_raw)
        reason = f"R3: {tl.state} light, stop line at {tl.stop_line_m:.1f} m, P={conf:.2f} ({source})"
        return RuleOutput(
            self.name,
            self.bound,
            g,
            g < 1.0,
            reason,
            {"d_m": d, "g_raw": g_raw, "confidence": conf, "source": source},
            Hazard(d, f"{tl.state} light stop line"),
        )

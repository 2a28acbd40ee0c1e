"""R3 — red-light stop compliance (g_red, paper §3.2 and Table 1).

The template (Eq. 8) with d = stop-line distance − front overhang − buffer (the stop-line distance
is measured from the ego's reference point; the nose must stop before the line), v_ref = v_ego and
a_red, graded by the cue's confidence P (BEV primary, detector fallback): g_red = 1 − P·(1 − g_raw),
so P = 1 is the full rule and P = 0 no rule; under ``sampled`` the one-period cap then applies in
full from P >= p_cap_min on (a light that sure never lets the car leave the brake-safe set).
Active on red (and on yellow when ``yellow_is_red``); a light more than the buffer behind the stop
line is inactive. With ``dilemma_zone`` on, a stop that even a_brake_max cannot make before the
line is not forced inside the junction.
"""

from __future__ import annotations

from nsguard_ref.paper_refs import refs
from nsguard_ref.rules.base import Hazard, RuleContext, RuleLinks, RuleOutput, inactive


class R3RedLight:
    """Red-light bound g_red."""

    name = "R3"
    bound = "red"
    title = "Red-light stop compliance"
    links = RuleLinks(
        paper=refs("R3", "Table 1", "§3.2", "Alg. 1 line 4", "Eq. 8", "DESIGN §11"),
        derivations=("template", "sampled"),
        obligations=("range.red", "step.red_", "step.invariant.r3", "tight.no_needless_braking.r3"),
    )
    """The paper items it implements, the derivations its composition uses, its obligations."""

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        r"""g_red = 1 − P·(1 − g(v_stop(d, a_red), v_ego)) (paper Eq. 8, §3.2), capped under ``sampled``.

        .. math:: g_\text{red} = 1 - P\,\big(1 - g_\text{raw}\big), \quad
            g_\text{raw} = \operatorname{clip}\Big(\frac{v_\text{stop} - v_\text{ego}}
            {v_\text{comfort}}, -1, 1\Big), \quad v_\text{stop} = \sqrt{2 a_\text{red} d^+}
            \quad \text{(paper Eq. 8)}

        with :math:`d` the stop-line distance less the front overhang and the buffer. Under
        ``sampled`` the one-period cap :math:`u_\text{cap}` applies in full (ungraded) from
        :math:`P \ge P_\text{cap}` on. The procedure decides which light counts and its
        confidence; the composition (:func:`nsguard_ref.derivations.compositions.r3`) does the rest.

        Parameters
        ----------
        ctx
            The step's scene (ego speed, traffic light), parameters and lowered formulas.

        Returns
        -------
        RuleOutput
            The bound and the stop-line hazard at :math:`d`; inactive (1) with no red light (or
            yellow not treated as red), a line passed, or a stop the dilemma zone excuses.
        """
        p, v_ego = ctx.params, ctx.scene.ego.speed_mps
        tl = ctx.scene.traffic_light
        if tl is None or tl.state in ("green", "none"):
            return inactive(self.name, self.bound, "no red light")
        if tl.state == "yellow" and not p.yellow_is_red:
            return inactive(self.name, self.bound, "yellow light (not treated as red)")
        if tl.confidence_bev is not None:
            conf, source = tl.confidence_bev, "BEV"
        elif tl.confidence_detector is not None:
            conf, source = tl.confidence_detector, "detector"
        else:
            conf, source = 1.0, "no confidence given, taken as certain"
        out = ctx.formulas.evaluate("R3", v_ego, tl.stop_line_m, conf)
        if out["passed"]:
            return inactive(self.name, self.bound, f"stop line passed ({tl.stop_line_m:.1f} m)")
        if out.get("dilemma", False):
            return inactive(
                self.name, self.bound, f"dilemma zone: cannot stop within {tl.stop_line_m:.1f} m, proceeding"
            )
        g, d = out["g_red"], out["d"]
        g_raw = out["g_template"]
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

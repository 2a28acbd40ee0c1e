"""R2 — speed-limit compliance (g_speed, paper Table 1).

The template (Eq. 8) with the limit as the safe speed: v_stop := v_limit (the scene's limit, or the
profile's urban ceiling), v_ref = v_ego, clipped below at g_speed_min so R2 asks for mild braking
only.
"""

from __future__ import annotations

from nsguard_ref.paper_refs import refs
from nsguard_ref.rules.base import RuleContext, RuleLinks, RuleOutput


class R2SpeedLimit:
    """Speed-limit bound g_speed."""

    name = "R2"
    bound = "speed"
    title = "Speed-limit compliance"
    links = RuleLinks(
        paper=refs("R2", "Table 1", "Alg. 1 line 4", "Eq. 8"),
        derivations=("template",),
        obligations=("range.speed", "step.speed_limit", "tight.no_needless_braking.r2"),
    )
    """The paper items it implements, the derivations its composition uses, its obligations."""

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        r"""g_speed: the template with the limit as the safe speed (paper Eq. 8, Table 1).

        .. math:: g_\text{speed} = \operatorname{clip}\Big(\frac{v_\text{limit} - v_\text{ego}}
            {v_\text{comfort}}, g_\text{speed,min}, 1\Big), \qquad v_\text{stop} := v_\text{limit}
            \quad \text{(paper Eq. 8)}

        The composition is :func:`nsguard_ref.derivations.compositions.r2`.

        Parameters
        ----------
        ctx
            The step's scene (ego speed, speed limit), parameters and lowered formulas.

        Returns
        -------
        RuleOutput
            The bound, against the scene's limit or, when it gives none, the profile's urban
            ceiling (``details``: ``v_limit_mps`` and its ``source``).
        """
        p, v_ego = ctx.params, ctx.scene.ego.speed_mps
        limit = ctx.scene.speed_limit_mps
        source = "scene limit" if limit is not None else "urban ceiling"
        v_limit = p.urban_ceiling_mps if limit is None else limit
        g = ctx.formulas.evaluate("R2", v_ego, v_limit)["g_speed"]
        reason = f"R2: {v_ego:.1f} m/s against {source} {v_limit:.1f} m/s"
        return RuleOutput(
            self.name, self.bound, g, g < 1.0, reason, {"v_limit_mps": v_limit, "source": source}
        )

"""R5 — speed-conditioned steering stability (g_lat, paper §3.2).

The bicycle-model cap s_max(v_ego) of :mod:`nsguard_ref.derivations.bicycle`, on both sides:
rows s <= s_max and −s <= s_max of the rules table. The scene's wheelbase override, when given,
replaces the profile's L.
"""

from __future__ import annotations

from nsguard_ref.paper_refs import refs
from nsguard_ref.rules.base import RuleContext, RuleLinks, RuleOutput


class R5Steering:
    """Steering-cap bound g_lat."""

    name = "R5"
    bound = "lat"
    title = "Speed-conditioned steering stability"
    links = RuleLinks(
        paper=refs("R5", "Table 1", "Alg. 1 line 5"),
        derivations=("bicycle",),
        obligations=("r5.", "step.lateral"),
    )
    """The paper items it implements, the derivations its composition uses, its obligations."""

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        r"""g_lat = s_max(v_ego): the bicycle-model steering cap (paper §3.2, after Eq. 8).

        .. math::

            s_\max(v) = \min\Big(1, \max\Big(\frac{A_\text{lat,max} L}{g_s v^2}, s_\text{floor}\Big)\Big)

        The paper's cap :math:`\max(A_\text{lat,max} L / (g_s v_\text{ego}^2), s_\text{floor})`
        (stated with Eq. 8), limited to the command range; it bounds :math:`|s|` through the rows
        :math:`s \le s_\max` and :math:`-s \le s_\max`. The composition is
        :func:`nsguard_ref.derivations.compositions.r5`.

        Parameters
        ----------
        ctx
            The step's scene (ego speed, its wheelbase override), parameters and lowered formulas.

        Returns
        -------
        RuleOutput
            The cap in (0, 1]; active when it is below 1.
        """
        v_ego = ctx.scene.ego.speed_mps
        # the scene's own wheelbase (any L > 0) replaces the profile's (None: the profile's)
        s_max = ctx.formulas.evaluate("R5", v_ego, ctx.scene.ego.wheelbase_m)["g_lat"]
        reason = f"R5: |s| <= {s_max:.3f} at {v_ego:.1f} m/s (A_lat_max {ctx.params.a_lat_max_mps2:g} m/s²)"
        return RuleOutput(self.name, self.bound, s_max, s_max < 1.0, reason, {"s_max": s_max})

"""R5 — speed-conditioned steering stability (g_lat, paper §3.2).

The bicycle-model cap s_max(v_ego) of :mod:`nsguard_ref.derivations.bicycle`, on both sides:
rows s <= s_max and −s <= s_max of the rules table. The scene's wheelbase override, when given,
replaces the profile's L.
"""

from __future__ import annotations

from nsguard_ref.formulas import Formulas
from nsguard_ref.rules.base import RuleContext, RuleOutput


class R5Steering:
    """Steering-cap bound g_lat."""

    name = "R5"
    bound = "lat"
    title = "Speed-conditioned steering stability"

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        v_ego = ctx.scene.ego.speed_mps
        f = ctx.formulas
        if ctx.scene.ego.wheelbase_m is not None and ctx.scene.ego.wheelbase_m != ctx.params.wheelbase_m:
            f = Formulas(ctx.params.replace(wheelbase_m=ctx.scene.ego.wheelbase_m))
        s_max = f.s_max(v_ego)
        reason = f"R5: |s| <= {s_max:.3f} at {v_ego:.1f} m/s (A_lat_max {ctx.params.a_lat_max_mps2:g} m/s²)"
        return RuleOutput(self.name, self.bound, s_max, s_max < 1.0, reason, {"s_max": s_max})

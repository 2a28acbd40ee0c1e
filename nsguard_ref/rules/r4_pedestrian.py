"""R4 — pedestrian right-of-way protection (g_ped, paper Table 1).

A pedestrian ahead is in the crossing corridor if |y| <= ω_ped + v_ped_max·t_reach, where t_reach
is the ego's time to reach it at its current speed (capped at t_reach_max, so the corridor stays
finite at v = 0). Its bound is the template (Eq. 8) with d = x − front overhang − buffer (x is
measured from the ego's reference point), braking a_ped, and the
worst-case closing speed v_ref = v_ego + the pedestrian's approach component (its speed toward the
ego, −vx when known; v_ped_max when not).
"""

from __future__ import annotations

from dataclasses import dataclass

from nsguard_ref.paper_refs import refs
from nsguard_ref.rules.base import Hazard, RuleContext, RuleLinks, RuleOutput, inactive


@dataclass(frozen=True, slots=True)
class PedestrianCheck:
    r"""One pedestrian ahead R4 tested this step (:attr:`RuleOutput.trace
    <nsguard_ref.rules.base.RuleOutput>` is a tuple of these, in scene order).

    Attributes
    ----------
    index
        Its index in the scene's ``detections``.
    corridor_m, t_reach_s
        The corridor half-width at its t_reach, m, and that time, s (the composition's stages).
    inside
        Whether it is in the corridor, :math:`|y| \le` ``corridor_m``.
    d_m, g_ped
        Its hazard distance from the ego's front, m, and its bound (1 outside the corridor).
    """

    index: int
    corridor_m: float
    t_reach_s: float
    inside: bool
    d_m: float
    g_ped: float


class R4Pedestrian:
    """Pedestrian bound g_ped."""

    name = "R4"
    bound = "ped"
    title = "Pedestrian right-of-way protection"
    links = RuleLinks(
        paper=refs("R4", "Table 1", "Alg. 1 line 4", "Eq. 8", "DESIGN §11"),
        derivations=("template", "sampled"),
        obligations=("range.ped", "step.ped_", "step.invariant.r4", "tight.no_needless_braking.r4"),
    )
    """The paper items it implements, the derivations its composition uses, its obligations."""

    def evaluate(self, ctx: RuleContext) -> RuleOutput:
        r"""g_ped: the smallest bound over the pedestrians ahead inside the corridor (paper Eq. 8, Table 1).

        .. math:: g_\text{ped} = \min_{|y| \le \omega_\text{ped} + v_\text{ped,max} t_\text{reach}}
            \operatorname{clip}\Big(\frac{v_\text{stop} - v_\text{ref}}{v_\text{comfort}}, -1, 1\Big)
            \ [\wedge\, u_\text{cap}], \quad v_\text{stop} = \sqrt{2 a_\text{ped} d^+}, \quad
            v_\text{ref} = v_\text{ego} + \max(0, v_\text{app}) \quad \text{(paper Eq. 8)}

        with :math:`d` the pedestrian's distance ahead less the front overhang and the buffer, and
        :math:`t_\text{reach}` the ego's time to reach it (capped at t_reach_max). The procedure
        picks the candidates and their approach speed (reported, or the worst case v_ped_max); the
        composition (:func:`nsguard_ref.derivations.compositions.r4`) does the rest.

        Parameters
        ----------
        ctx
            The step's scene (ego speed, pedestrian detections), parameters and lowered formulas.

        Returns
        -------
        RuleOutput
            The bound of the worst pedestrian in the corridor (1 with none), its hazard, and the
            :class:`PedestrianCheck` of every pedestrian tested as the trace.
        """
        p, f, v_ego = ctx.params, ctx.formulas, ctx.scene.ego.speed_mps
        best: tuple[float, str, dict[str, float]] | None = None
        checks: list[PedestrianCheck] = []
        for k, det in enumerate(ctx.scene.detections):
            if det.cls != "pedestrian" or det.confidence < p.c_min or det.x_m <= 0.0:
                continue
            toward = p.v_ped_max_mps if det.vx_mps is None else -det.vx_mps
            out = f.evaluate("R4", v_ego, det.x_m, det.y_m, toward)
            checks.append(
                PedestrianCheck(k, out["corridor"], out["t_reach"], out["inside"], out["d"], out["g_ped"])
            )
            if not out["inside"]:
                continue
            g = out["g_ped"]
            info = {
                "x_m": det.x_m,
                "y_m": det.y_m,
                "d_m": out["d"],
                "v_ref_mps": out["v_ref"],
                "corridor_m": out["corridor"],
                "t_reach_s": out["t_reach"],
            }
            what = f"pedestrian at x {det.x_m:.1f} m, y {det.y_m:.1f} m"
            if best is None or g < best[0] or (g == best[0] and info["d_m"] < best[2]["d_m"]):
                best = (g, what, info)
        if best is None:
            trace = tuple(checks) or None
            return inactive(self.name, self.bound, "no pedestrian in the crossing corridor", trace=trace)
        g, what, info = best
        reason = (
            f"R4: {what} within corridor ±{info['corridor_m']:.1f} m, closing {info['v_ref_mps']:.1f} m/s"
        )
        return RuleOutput(
            self.name, self.bound, g, g < 1.0, reason, info, Hazard(info["d_m"], what), None, tuple(checks)
        )

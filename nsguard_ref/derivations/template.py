"""The stopping template of paper Eq. 8, shared by the longitudinal rules.

For a hazard at buffered range d under braking a_brake, the safe speed is the fastest speed that
still stops within d, from the constant-deceleration relation v² = 2·a_brake·d; the bound measures
the reference speed against it, normalised by v_comfort and clipped to the command range.
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Derivation, Step, clip

_d, _a, _vs, _vr = S.d.symbol, S.a_brake.symbol, S.v_stop.symbol, S.v_ref.symbol
_vcomf, _umin = S.v_comfort.symbol, S.u_min.symbol


def _build() -> Derivation:
    steps: list[Step] = []
    w = sp.Symbol("w", nonnegative=True)
    kin = sp.Eq(w**2, 2 * _a * sp.Max(_d, 0))
    steps.append(
        Step(
            "kinematics",
            "Braking at constant a_brake from speed w stops after "
            "w^2/(2 a_brake); only the distance not yet passed (d^+ = max(d, 0)) counts.",
            w**2,
            kin.rhs,
        )
    )
    v_stop = sp.sqrt(kin.rhs)  # the principal (nonnegative) root of w^2 = 2 a d^+
    steps.append(Step("v_stop", "The safe speed is the nonnegative root.", _vs, v_stop, paper_eq=8))
    ratio = (_vs - _vr) / _vcomf
    steps.append(Step("normalise", "Speed error normalised into command units.", sp.Symbol("e"), ratio))
    g_general = clip(ratio, _umin, 1)
    steps.append(
        Step(
            "clip",
            "Clipped to the command interval [u_min, u_max] = [u_min, 1].",
            sp.Symbol("g_bullet"),
            g_general,
        )
    )
    g = g_general.subs(_umin, -1)
    steps.append(
        Step(
            "bound",
            "With u_min = -1 (the full command range) this is Eq. 8.",
            sp.Symbol("g_bullet"),
            g,
            paper_eq=8,
        )
    )
    return Derivation(
        name="template",
        title="Stopping template (Eq. 8)",
        summary=__doc__.strip().splitlines()[0] if __doc__ else "",
        quantities=(S.d, S.a_brake, S.v_stop, S.v_ref, S.v_comfort, S.u_min),
        steps=tuple(steps),
        results={"v_stop": v_stop, "g": g, "g_clipped": g_general},
    )


DERIVATION = _build()

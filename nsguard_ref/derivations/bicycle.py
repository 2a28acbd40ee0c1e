"""R5's speed-conditioned steering cap from the kinematic bicycle model.

A kinematic bicycle with wheelbase L and road-wheel angle δ turns at yaw rate v·tan(δ)/L, so its
lateral acceleration is v²·tan(δ)/L. With the small-angle approximation tan δ ≈ δ and the
steering map δ = g_s·s, keeping it at or below A_lat_max bounds |s| by A_lat_max·L/(g_s·v²).
The cap is floored at s_floor and never exceeds full steer; at v → 0 the quotient diverges, which
the piecewise form handles exactly: whenever g_s·v² ≤ A_lat_max·L the quotient is at least 1 and
the cap is 1, so the division is only taken where v > 0.
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Derivation, Step

_v, _L, _gs = S.v_ego.symbol, S.wheelbase.symbol, S.steer_gain.symbol
_A, _sf, _s = S.a_lat_max.symbol, S.s_floor.symbol, S.s.symbol
_dw = S.wheel_angle.symbol


def _build() -> Derivation:
    steps: list[Step] = []
    yaw = _v * sp.tan(_dw) / _L
    steps.append(Step("yaw_rate", "Kinematic bicycle: yaw rate v tan(delta)/L.", S.yaw_rate.symbol, yaw))
    a_lat_exact = _v * yaw
    steps.append(
        Step(
            "lateral",
            "Lateral acceleration of a circular motion: v times yaw rate.",
            S.a_lat.symbol,
            a_lat_exact,
        )
    )
    a_lat_small = a_lat_exact.subs(sp.tan(_dw), _dw)
    steps.append(
        Step("small_angle", "Small-angle approximation tan(delta) = delta.", S.a_lat.symbol, a_lat_small)
    )
    a_lat = a_lat_small.subs(_dw, _gs * _s)
    steps.append(Step("steer_map", "Steering map delta = g_s s.", S.a_lat.symbol, a_lat))
    s_cap = sp.solve(sp.Eq(a_lat, _A), _s)[0]
    steps.append(
        Step(
            "cap",
            "a_lat <= A_lat_max holds for |s| up to the root of a_lat = A_lat_max (v > 0).",
            sp.Symbol("s_cap"),
            s_cap,
        )
    )
    s_max_printed = sp.Min(1, sp.Max(s_cap, _sf))
    steps.append(
        Step(
            "floor",
            "Floored at s_floor and capped at full steer (paper §3.2).",
            sp.Symbol("s_max"),
            s_max_printed,
        )
    )
    # Where the quotient is >= 1 (including v = 0) the cap is exactly 1.
    denominator, numerator = sp.fraction(sp.together(s_cap))[::-1]
    s_max = sp.Piecewise((1, denominator <= numerator), (sp.Max(s_cap, _sf), True))
    steps.append(
        Step(
            "singular",
            "v -> 0: where g_s v^2 <= A_lat_max L the quotient is >= 1, "
            "so the cap is 1 without dividing; elsewhere min(1, .) is inactive because "
            "s_floor <= 1.",
            sp.Symbol("s_max"),
            s_max,
        )
    )
    return Derivation(
        name="bicycle",
        title="R5 steering cap from the kinematic bicycle",
        summary=__doc__.strip().splitlines()[0] if __doc__ else "",
        quantities=(
            S.v_ego,
            S.wheelbase,
            S.steer_gain,
            S.a_lat_max,
            S.s_floor,
            S.s,
            S.wheel_angle,
            S.yaw_rate,
            S.a_lat,
        ),
        steps=tuple(steps),
        results={"s_max": s_max, "s_max_printed": s_max_printed, "a_lat": a_lat, "s_cap": s_cap},
    )


DERIVATION = _build()

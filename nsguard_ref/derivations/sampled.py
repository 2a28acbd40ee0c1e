"""Sampled-data brake feasibility: the one-period cap of the ``sampled`` profile (DESIGN §5).

The brake-safe set is S = {(v, d) : h(v, d) >= 0} with h = d − v·δ − v²/(2·a_brk): from a state in
S, full braking begun after the actuation delay δ stops before the hazard at distance d. Holding
the acceleration a for one period dt moves the state to v' = v + a·dt, d' = d − v·dt − a·dt²/2.
h(v', d') is a concave quadratic in a, so the commands that keep the car in S are exactly those
with a at most its larger root a_cap; the cap in command units divides by a_thr (a >= 0) or a_brk
(a < 0). The ``sampled`` bound is min(template bound, u_cap). (The same construction is used by
KeYmaera X / ModelPlex for stop-sign controllers.)
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Derivation, Step, clip

_v, _d, _dl = S.v_ref.symbol, S.d.symbol, S.delta_brake.symbol
_dt, _a, _ab, _at = S.dt.symbol, S.a_cmd.symbol, S.a_brake_max.symbol, S.a_throttle_max.symbol


def _build() -> Derivation:
    steps: list[Step] = []
    h = _d - _v * _dl - _v**2 / (2 * _ab)
    steps.append(
        Step(
            "safe_set",
            "Brake-safe margin: distance left after the delay and a full stop at a_brk; S is h >= 0.",
            sp.Symbol("h"),
            h,
        )
    )
    v_next = _v + _a * _dt
    d_next = _d - _v * _dt - _a * _dt**2 / 2
    steps.append(Step("speed_next", "Speed after one period at acceleration a.", sp.Symbol("v'"), v_next))
    steps.append(Step("distance_next", "Distance to the hazard after one period.", sp.Symbol("d'"), d_next))
    h_next = sp.expand(h.subs({_v: v_next, _d: d_next}, simultaneous=True))
    steps.append(
        Step("margin_next", "Margin after one period: a concave quadratic in a.", sp.Symbol("h'"), h_next)
    )
    poly = sp.Poly(-h_next, _a)
    qa, qb, qc = poly.all_coeffs()
    disc = sp.factor(sp.expand(qb**2 - 4 * qa * qc))
    a_cap = (-qb + sp.sqrt(sp.Max(0, disc))) / (2 * qa)
    steps.append(
        Step(
            "a_cap",
            "Largest acceleration with h' >= 0 (larger root; a discriminant "
            "below zero means no command keeps the car in S, and the cap falls to "
            "the smaller values that full braking gives).",
            sp.Symbol("a_cap"),
            a_cap,
        )
    )
    u_cap = clip(sp.Piecewise((a_cap / _at, a_cap >= 0), (a_cap / _ab, True)), -1, 1)
    steps.append(
        Step(
            "u_cap",
            "In command units: a(u) = u a_thr for u >= 0, u a_brk for u < 0.",
            sp.Symbol("u_cap"),
            u_cap,
        )
    )
    return Derivation(
        name="sampled",
        title="Sampled-data cap (sampled profile)",
        summary=__doc__.strip().splitlines()[0] if __doc__ else "",
        quantities=(S.v_ref, S.d, S.delta_brake, S.dt, S.a_cmd, S.a_brake_max, S.a_throttle_max),
        steps=tuple(steps),
        results={
            "h": h,
            "v_next": v_next,
            "d_next": d_next,
            "h_next": h_next,
            "a_cap": a_cap,
            "u_cap": u_cap,
        },
    )


DERIVATION = _build()

"""Sampled-data brake feasibility with actuation delay: the one-period cap of the ``sampled`` profile.

A command decided at time t acts after the actuation delay δ, for one control period dt; the
commands decided during the last δ are *in flight* and unknown to the guard. Two margins:

- at actuation, h_act(v, d) = d − v²/(2·a_brk): full braking begun now stops before the hazard at
  distance d;
- at decision, the RSS form h(v, d) = h_act(v_δ, d_δ) with the worst case of the commands in
  flight, full throttle for δ: v_δ = v + a_thr·δ, d_δ = d − v·δ − a_thr·δ²/2 (any acceleration in
  [−a_brk, a_thr] reaches a state no faster and no nearer than this).

Holding the acceleration a for one period from (v, d) gives v' = v + a·dt, d' = d − v·dt − a·dt²/2,
and h_act(v', d') is a concave quadratic in a: the commands that keep h_act >= 0 are those with a at
most its larger root a_cap(v, d). The guard caps its command at that root taken at the worst-case
actuation state (v_δ, d_δ); in command units it divides by a_thr (a >= 0) or a_brk (a < 0). The
``sampled`` bound is min(template bound, u_cap). (The construction is the one KeYmaera X /
ModelPlex use for time-triggered stop-sign controllers; the delay enters as in RSS's response
time.)
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Derivation, Step, clip

_v, _d, _dl = S.v_ref.symbol, S.d.symbol, S.delta_brake.symbol
_dt, _a, _ab, _at = S.dt.symbol, S.a_cmd.symbol, S.a_brake_max.symbol, S.a_throttle_max.symbol


def _build() -> Derivation:
    steps: list[Step] = []
    h_act = _d - _v**2 / (2 * _ab)
    steps.append(
        Step(
            "safe_set_act",
            "At actuation: distance left after a full stop at a_brk begun now; S_act is h_act >= 0.",
            sp.Symbol("h_act"),
            h_act,
        )
    )
    v_delay = _v + _at * _dl
    d_delay = _d - _v * _dl - _at * _dl**2 / 2
    steps.append(
        Step(
            "speed_delay",
            "Worst case of the commands in flight: full throttle for the delay (fastest speed).",
            sp.Symbol("v_delta"),
            v_delay,
        )
    )
    steps.append(
        Step(
            "distance_delay",
            "... and the nearest the hazard can be when the command acts.",
            sp.Symbol("d_delta"),
            d_delay,
        )
    )
    h = sp.expand(h_act.subs({_v: v_delay, _d: d_delay}, simultaneous=True))
    steps.append(
        Step(
            "safe_set",
            "At decision (RSS form): the worst case of the delay, then a full stop; S is h >= 0.",
            sp.Symbol("h"),
            h,
        )
    )
    v_next = _v + _a * _dt
    d_next = _d - _v * _dt - _a * _dt**2 / 2
    steps.append(Step("speed_next", "Speed after one period at acceleration a.", sp.Symbol("v'"), v_next))
    steps.append(Step("distance_next", "Distance to the hazard after one period.", sp.Symbol("d'"), d_next))
    h_next = sp.expand(h_act.subs({_v: v_next, _d: d_next}, simultaneous=True))
    steps.append(
        Step(
            "margin_next",
            "Margin at actuation after one period: a concave quadratic in a.",
            sp.Symbol("h'"),
            h_next,
        )
    )
    poly = sp.Poly(-h_next, _a)
    qa, qb, qc = poly.all_coeffs()
    disc = sp.factor(sp.expand(qb**2 - 4 * qa * qc))
    # Max(0, .) keeps the root defined on every branch (z3 lowers every branch).
    root = (-qb + sp.sqrt(sp.Max(0, disc))) / (2 * qa)
    steps.append(
        Step(
            "a_root",
            "The larger root of h' = 0: the largest acceleration with h' >= 0 for a car still "
            "moving at the end of the period.",
            sp.Symbol("a_root"),
            root,
        )
    )
    b = sp.Symbol("b", positive=True)
    a_stop = -sp.solve(sp.Eq(_v**2 / (2 * b), _d), b)[0]
    steps.append(
        Step(
            "a_stop",
            "A car that stops inside the period, braking at b, travels v^2/(2b): the weakest "
            "braking that stops at the hazard is b = v^2/(2d) (where the root stops the car "
            "inside the period, h' no longer describes it).",
            sp.Symbol("a_stop"),
            a_stop,
        )
    )
    moving = sp.And(disc >= 0, _v + root * _dt >= 0)
    a_cap_here = sp.Piecewise((root, moving), (a_stop, _d > 0), (-_ab, True))
    steps.append(
        Step(
            "a_cap_act",
            "Largest safe acceleration from an actuation state: the root while the car still "
            "moves at the end of the period, else the braking that stops it at the hazard; with "
            "no room left at all (d <= 0), full braking.",
            sp.Symbol("a_cap_act"),
            a_cap_here,
        )
    )
    a_cap = a_cap_here.subs({_v: v_delay, _d: d_delay}, simultaneous=True)
    steps.append(
        Step(
            "a_cap",
            "The guard's cap: that root at the worst-case actuation state (v_delta, d_delta).",
            sp.Symbol("a_cap"),
            a_cap,
        )
    )
    # Branch by branch, so no condition reads a_stop's quotient (only the root can be >= 0).
    worst = {_v: v_delay, _d: d_delay}
    root_w, moving_w = root.subs(worst, simultaneous=True), moving.subs(worst, simultaneous=True)
    in_units = sp.Piecewise(
        (root_w / _at, sp.And(moving_w, root_w >= 0)),
        (root_w / _ab, moving_w),
        (a_stop.subs(worst, simultaneous=True) / _ab, d_delay > 0),
        (-1, True),
    )
    u_cap = clip(in_units, -1, 1)
    steps.append(
        Step(
            "u_cap",
            "In command units: a(u) = u a_thr for u >= 0, u a_brk for u < 0 (only the root can be positive).",
            sp.Symbol("u_cap"),
            u_cap,
        )
    )
    return Derivation(
        name="sampled",
        title="Sampled-data cap with actuation delay (sampled profile)",
        summary=__doc__.strip().splitlines()[0] if __doc__ else "",
        quantities=(S.v_ref, S.d, S.delta_brake, S.dt, S.a_cmd, S.a_brake_max, S.a_throttle_max),
        steps=tuple(steps),
        results={
            "h": h,
            "h_act": h_act,
            "v_delay": v_delay,
            "d_delay": d_delay,
            "v_next": v_next,
            "d_next": d_next,
            "h_next": h_next,
            "a_cap_act": a_cap_here,
            "a_cap": a_cap,
            "u_cap": u_cap,
        },
    )


DERIVATION = _build()

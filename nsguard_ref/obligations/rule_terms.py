"""Each rule's bound as a composition of derivation results, for the obligations.

These functions compose the :class:`~nsguard_ref.obligations.sources.Sources` expressions the way
the rules in :mod:`nsguard_ref.rules` compose the lowered formulas: the same template (Eq. 8) fed
with the same safe speed and reference speed, the same sampled cap under the ``sampled`` profile.
No formula is written here; what is written is the rules' *structure* (which result feeds which,
R1's throttle block and emergency threshold), and ``tests/test_obligations.py`` checks these
compositions against the rules' own numbers on sampled scenes.
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.obligations.builder import Builder


def template(b: Builder, v_stop: sp.Expr, v_ref: sp.Expr, u_min: sp.Expr | float = -1) -> sp.Expr:
    """The Eq. 8 bound ``g(v_stop, v_ref)`` clipped to ``[u_min, 1]``."""
    return b.sources["template.g_clipped"].subs(
        {S.v_stop.symbol: v_stop, S.v_ref.symbol: v_ref, S.u_min.symbol: u_min}, simultaneous=True
    )


def v_stop(b: Builder, d: sp.Expr, a_brake_param: str) -> sp.Expr:
    """Eq. 8's safe speed for distance ``d`` with the braking rate of parameter ``a_brake_param``."""
    return b.sources["template.v_stop"].subs({S.d.symbol: d, S.a_brake.symbol: b.param(a_brake_param)})


def u_cap(b: Builder, v_ego: sp.Expr, d: sp.Expr) -> sp.Expr:
    """The sampled-data cap for the ego speed and hazard distance (the hazard taken as static)."""
    return b.sources["sampled.u_cap"].subs({S.v_ref.symbol: v_ego, S.d.symbol: d}, simultaneous=True)


def sampled_cap(
    b: Builder, value: sp.Expr, v_ego: sp.Expr, d: sp.Expr, cap: sp.Expr | None = None
) -> sp.Expr:
    """``min(value, u_cap(v_ego, d))`` under a ``sampled`` profile, else ``value`` (rules/base.py).

    ``cap`` replaces the cap term (a defined symbol standing for it), when given.
    """
    if not b.params.sampled:
        return value
    return sp.Min(value, u_cap(b, v_ego, d) if cap is None else cap)


def _r1_distance(b: Builder, expr: sp.Expr) -> sp.Expr:
    """``a_accel`` is 0 for Eq. 7 (``r1_distance = "paper"``), the RSS parameter otherwise."""
    return expr.subs(S.a_accel.symbol, 0) if b.params.r1_distance == "paper" else expr


def d_safe(b: Builder, v_ego: sp.Expr, v_obs: sp.Expr) -> sp.Expr:
    """R1's stopping margin (Eq. 7, or the RSS distance under ``r1_distance = "rss"``), m."""
    d = _r1_distance(b, b.sources["rss.d_safe_rss"])
    return d.subs({S.v_ego.symbol: v_ego, S.v_obs.symbol: v_obs}, simultaneous=True)


def v_allow(b: Builder, gap: sp.Expr, v_obs: sp.Expr) -> sp.Expr:
    """R1's allowed speed for a gap (``gap >= 0``) and obstacle speed, m/s."""
    va = _r1_distance(b, b.sources["rss.v_allow_rss"])
    return va.subs({S.gap.symbol: gap, S.v_obs.symbol: v_obs}, simultaneous=True)


def r1_template(b: Builder, v_ego: sp.Expr, gap: sp.Expr, v_obs: sp.Expr) -> sp.Expr:
    """R1 before caps: the template with v_stop := v_allow(max(gap, 0), v_obs), v_ref := v_ego."""
    return template(b, v_allow(b, sp.Max(gap, 0), v_obs), v_ego)


def r1_command(
    b: Builder, g: sp.Expr, v_ego: sp.Expr, gap: sp.Expr, v_obs: sp.Expr, cap: sp.Expr | None = None
) -> sp.Expr:
    """R1's bound from its template value ``g`` (R1Collision._bound).

    The sampled cap at the raw gap, then the throttle block (an obstacle not pulling away,
    ``v_obs − v_ego <= v_pull_away``, caps the bound at 0), then the emergency cap
    (``gap <= d_emergency`` gives −1).
    """
    capped = sampled_cap(b, g, v_ego, gap, cap)
    blocked = sp.Le(v_obs - v_ego, b.param("v_pull_away_mps"))
    return sp.Piecewise(
        (-1, sp.Le(gap, b.param("d_emergency_m"))),
        (sp.Min(capped, 0), blocked),
        (capped, True),
    )


def r3_template(b: Builder, v_ego: sp.Expr, d: sp.Expr) -> sp.Expr:
    """R3's raw bound at confidence P = 1: template with v_stop(d, a_red), v_ref := v_ego."""
    return template(b, v_stop(b, d, "a_red_mps2"), v_ego)


def r4_template(b: Builder, v_ego: sp.Expr, d: sp.Expr, approach: sp.Expr) -> sp.Expr:
    """R4's bound before the cap: v_stop(d, a_ped) against the closing speed v_ego + approach."""
    return template(b, v_stop(b, d, "a_ped_mps2"), v_ego + approach)


def r2_bound(b: Builder, v_ego: sp.Expr, v_limit: sp.Expr) -> sp.Expr:
    """R2: the template with v_stop := the limit, clipped below at g_speed_min."""
    return template(b, v_limit, v_ego, b.param("g_speed_min"))


def s_max(b: Builder, v_ego: sp.Expr) -> sp.Expr:
    """R5's steering cap at speed ``v_ego``."""
    return b.sources["bicycle.s_max"].subs(S.v_ego.symbol, v_ego)


def a_lat(b: Builder, v_ego: sp.Expr, s: sp.Expr) -> sp.Expr:
    """Small-angle lateral acceleration of the kinematic bicycle at steer ``s``, m/s²."""
    return b.sources["bicycle.a_lat"].subs({S.v_ego.symbol: v_ego, S.s.symbol: s}, simultaneous=True)


def margin(b: Builder, v: sp.Expr, d: sp.Expr) -> sp.Expr:
    """The brake-safe margin h(v, d) of the sampled-data derivation, m."""
    return b.sources["sampled.h"].subs({S.v_ref.symbol: v, S.d.symbol: d}, simultaneous=True)

r"""The plant the sampled-data obligations drive: actuation model and one control period.

DESIGN §3 fixes the longitudinal actuation model (a command acts as a constant acceleration over
one period):

.. math::

    a(u) = \begin{cases} u \, a_\mathrm{thr} & u \ge 0 \\ u \, a_\mathrm{brk} & u < 0 \end{cases}

The period's motion comes from the sampled-data derivation
(:mod:`nsguard_ref.derivations.sampled`: ``v_next``, ``d_next``), with one physical refinement
that derivation does not make: a car braking to a stop *inside* the period stays stopped, it does
not roll backwards. If ``v + a·dt < 0`` the period ends at the stopping time ``t_s = −v/a``, i.e.
``v' = v_next(t_s) = 0`` and ``d' = d_next(t_s)`` — the same derivation results evaluated at
``t_s`` instead of ``dt``, so no kinematics is retyped here.

The actuation model is a formula of the plant, not of the guard; it is kept here, once, until a
derivation module holds it.
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S

U_CMD = sp.Symbol("u_cmd", real=True)
"""The longitudinal command u in [−1, 1] (paper Eq. 1) fed to the actuation model."""

A_OF_U: sp.Expr = sp.Piecewise(
    (U_CMD * S.a_throttle_max.symbol, U_CMD >= 0), (U_CMD * S.a_brake_max.symbol, True)
)
"""a(u) of DESIGN §3, m/s² (negative = braking)."""


def acceleration(u: sp.Expr) -> sp.Expr:
    """The acceleration :math:`a(u)` the command ``u`` produces, m/s²."""
    return A_OF_U.subs(U_CMD, u)


def one_period(v_next: sp.Expr, d_next: sp.Expr, accel: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    r"""Speed and hazard distance after one period at acceleration ``accel``, stopping allowed.

    Parameters
    ----------
    v_next, d_next
        The derivation's ``v' = v + a·dt`` and ``d' = d − v·dt − a·dt²/2`` (symbols
        :data:`~nsguard_ref.derivations.symbols.v_ref`, ``d``, ``a_cmd``, ``dt``).
    accel
        The acceleration to hold, m/s².

    Returns
    -------
    (v', d')
        ``(v_next, d_next)`` at ``a = accel`` when the car is still moving at the end of the
        period; otherwise both evaluated at the stopping time :math:`t_s = -v/a`, which gives
        :math:`v' = 0` and :math:`d' = d - v^2 / (2|a|)`.
    """
    a, dt, v = S.a_cmd.symbol, S.dt.symbol, S.v_ref.symbol
    moving_v = v_next.subs(a, accel)
    moving_d = d_next.subs(a, accel)
    t_stop = -v / accel
    stopped_v = v_next.subs({a: accel, dt: t_stop}, simultaneous=True)
    stopped_d = d_next.subs({a: accel, dt: t_stop}, simultaneous=True)
    still = moving_v >= 0
    return (
        sp.Piecewise((moving_v, still), (stopped_v, True)),
        sp.Piecewise((moving_d, still), (stopped_d, True)),
    )


def worst_in_flight(v_next: sp.Expr, d_next: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    r"""The worst case of the commands in flight: full throttle held for the actuation delay δ.

    No acceleration in :math:`[-a_\mathrm{brk}, a_\mathrm{thr}]` held over δ reaches a faster or a
    nearer state, so this is the envelope of the states in which this step's command can start
    to act. The same kinematics as :func:`one_period` (the derivation's ``v_next``, ``d_next``),
    held for δ instead of dt at :math:`a = a_\mathrm{thr}`; the guard's own
    ``sampled.v_delay``/``d_delay`` are checked against it (``sampled.cap_units``), not used by it.
    """
    vn, dn = one_period(v_next, d_next, S.a_throttle_max.symbol)
    over = {S.dt.symbol: S.delta_brake.symbol}
    return vn.subs(over), dn.subs(over)

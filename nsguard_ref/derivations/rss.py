"""R1's stopping margin: the RSS-style safe distance of paper Eq. 7 and its inversion v_allow.

The general form is RSS's longitudinal safe distance (Shalev-Shwartz et al. 2017, Def. 1): during
the response time ρ the ego may still accelerate at ``a_accel``, then brakes at ``a_ego``, while
the obstacle brakes at ``a_obs``. Paper Eq. 7 is the same distance with ``a_accel = 0`` and
ρ = δ_brake (the ``paper`` and ``sampled`` profiles); the ``rss`` profile keeps ``a_accel``.
For an approaching obstacle (v_obs < 0) its motion cannot be credited: the closing speed
v_closing = v_ego − v_obs replaces the ego speed and the obstacle's braking term is dropped.

The inversion solves ``d_safe(v) = gap`` for the candidate speed ``v``: the larger root of a
quadratic with positive leading coefficient, so ``d_safe(v) <= gap`` exactly for ``v <= v_allow``.
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.base import Derivation, Step, larger_root

_v, _vo, _a, _ao = S.v_ego.symbol, S.v_obs.symbol, S.a_ego.symbol, S.a_obs.symbol
_rho, _acc, _gap, _cand = S.delta_brake.symbol, S.a_accel.symbol, S.gap.symbol, S.v.symbol
_vc = sp.Symbol("v_closing", nonnegative=True)


def _build() -> Derivation:
    steps: list[Step] = []

    d_resp = _v * _rho + _acc * _rho**2 / 2
    steps.append(
        Step(
            "response",
            "During the response time the ego travels at up to a_accel "
            "acceleration (constant-acceleration kinematics).",
            sp.Symbol("d_resp"),
            d_resp,
        )
    )
    v_resp = _v + _rho * _acc
    steps.append(Step("response_speed", "Its speed when braking begins.", sp.Symbol("v_resp"), v_resp))
    # v^2 = 2 a d at constant deceleration a, solved for d.
    stop = sp.solve(
        sp.Eq(sp.Symbol("w") ** 2, 2 * sp.Symbol("b", positive=True) * sp.Symbol("x")), sp.Symbol("x")
    )[0]
    ego_brake = stop.subs({sp.Symbol("w"): v_resp, sp.Symbol("b", positive=True): _a})
    obs_brake = stop.subs({sp.Symbol("w"): _vo, sp.Symbol("b", positive=True): _ao})
    steps.append(
        Step(
            "ego_brake",
            "Ego braking distance from v_resp at a_ego, from v^2 = 2 a d.",
            sp.Symbol("d_brake_ego"),
            ego_brake,
        )
    )
    steps.append(
        Step(
            "obs_brake",
            "Distance the obstacle clears while braking at a_obs.",
            sp.Symbol("d_brake_obs"),
            obs_brake,
        )
    )

    same = d_resp + ego_brake - obs_brake
    steps.append(
        Step(
            "same_direction",
            "Obstacle moving with traffic (v_obs >= 0): the ego "
            "must cover its own distance less what the obstacle clears.",
            sp.Symbol("d_safe_1"),
            same,
        )
    )
    closing = (d_resp + ego_brake).subs(_v, _vc)
    steps.append(
        Step(
            "approaching",
            "Obstacle approaching (v_obs < 0): only the closing speed "
            "v_closing = v_ego - v_obs counts; its motion is not credited.",
            sp.Symbol("d_safe_2"),
            closing,
        )
    )

    rss = sp.Piecewise((same, _vo >= 0), (closing.subs(_vc, _v - _vo), True))
    steps.append(Step("rss", "Both cases: the RSS longitudinal safe distance.", sp.Symbol("d_safe_rss"), rss))
    eq7 = rss.subs(_acc, 0)
    steps.append(
        Step(
            "eq7",
            "With no acceleration during the delay (a_accel = 0, rho = delta_brake) this is paper Eq. 7.",
            sp.Symbol("d_safe"),
            eq7,
            paper_eq=7,
        )
    )

    # Inversion: the largest candidate speed v with d_safe(v) <= gap.
    root_same = larger_root(same.subs(_v, _cand) - _gap, _cand)
    root_closing = larger_root(closing.subs(_vc, _cand) - _gap, _cand)
    steps.append(
        Step(
            "invert_same",
            "Case v_obs >= 0: solve d_safe_1(v) = gap; d_safe_1 "
            "increases in v >= 0, so the larger root is the fastest safe speed, never below zero.",
            sp.Symbol("v_allow_1"),
            sp.Max(0, root_same),
        )
    )
    steps.append(
        Step(
            "invert_closing",
            "Case v_obs < 0: solve d_safe_2 = gap for the closing "
            "speed; the ego speed is v_obs + v_closing, never below zero.",
            sp.Symbol("v_allow_2"),
            sp.Max(0, _vo + root_closing),
        )
    )
    # With acceleration during the response time even v = 0 may need more than a short gap:
    # the root can go negative, and no speed below zero exists.
    v_allow_rss = sp.Piecewise((sp.Max(0, root_same), _vo >= 0), (sp.Max(0, _vo + root_closing), True))
    steps.append(
        Step(
            "v_allow_rss", "The allowed speed under the RSS distance.", sp.Symbol("v_allow_rss"), v_allow_rss
        )
    )
    v_allow = v_allow_rss.subs(_acc, 0)
    steps.append(
        Step(
            "v_allow",
            "The allowed speed under Eq. 7 (a_accel = 0).",
            sp.Symbol("v_allow"),
            v_allow,
            paper_eq=7,
        )
    )

    return Derivation(
        name="rss",
        title="R1 stopping margin (Eq. 7) and allowed speed",
        summary=__doc__.strip().splitlines()[0] if __doc__ else "",
        quantities=(S.v_ego, S.v_obs, S.gap, S.a_ego, S.a_obs, S.delta_brake, S.a_accel, S.v),
        steps=tuple(steps),
        results={"d_safe": eq7, "v_allow": v_allow, "d_safe_rss": rss, "v_allow_rss": v_allow_rss},
    )


DERIVATION = _build()

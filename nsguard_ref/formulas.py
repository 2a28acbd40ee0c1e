"""The derivations' results and the rules' compositions as numeric functions of one profile.

This is the only numeric face of the formulas: every rule evaluates its composition
(:mod:`nsguard_ref.derivations.compositions`) through :meth:`Formulas.evaluate`, the fast guard
through :meth:`Formulas.evaluate_vec`, and both are generated from the sympy source by
:mod:`nsguard_ref.lower.numeric`. The single-formula helpers (``d_safe_m``, ``v_allow_mps``, ...)
serve the docs, the conformance vectors and the external cross-checks.
"""

from __future__ import annotations

from typing import Any

from nsguard_ref.derivations import symbols as S
from nsguard_ref.derivations.compositions import BUILDERS, Choices, Result, composition, derivation_result
from nsguard_ref.lower.numeric import BoundComposition, Lowered, lower, lower_composition
from nsguard_ref.params import Params

# Argument orders: scene quantities first, then parameters.
_DSAFE_ARGS = (S.v_ego, S.v_obs, S.a_ego, S.a_obs, S.delta_brake, S.a_accel)
_VALLOW_ARGS = (S.gap, S.v_obs, S.a_ego, S.a_obs, S.delta_brake, S.a_accel)
_VSTOP_ARGS = (S.d, S.a_brake)
_G_ARGS = (S.v_stop, S.v_ref, S.v_comfort, S.u_min)
_SMAX_ARGS = (S.v_ego, S.wheelbase, S.steer_gain, S.a_lat_max, S.s_floor)
_ALAT_ARGS = (S.v_ego, S.s, S.wheelbase, S.steer_gain)

D_SAFE_RSS: Lowered = lower("rss", "d_safe_rss", _DSAFE_ARGS)
V_ALLOW_RSS: Lowered = lower("rss", "v_allow_rss", _VALLOW_ARGS)
V_STOP: Lowered = lower("template", "v_stop", _VSTOP_ARGS)
G_TEMPLATE: Lowered = lower("template", "g_clipped", _G_ARGS)
S_MAX: Lowered = lower("bicycle", "s_max", _SMAX_ARGS)
A_LAT: Lowered = lower("bicycle", "a_lat", _ALAT_ARGS)
_CAP_ARGS = (S.v_ref, S.d, S.delta_brake, S.dt, S.a_brake_max, S.a_throttle_max)
U_CAP: Lowered = lower("sampled", "u_cap", _CAP_ARGS)


class Formulas:
    """Numeric formulas with the parameters of ``params`` filled in.

    Parameters
    ----------
    params
        The resolved profile. ``params.r1_distance`` selects paper Eq. 7 (``a_accel = 0``) or
        the full RSS distance (``a_accel = rss_accel_max_mps2``); ρ is ``delta_brake_s`` in both.
    result
        Where the compositions read the derivations' results: the shipped derivations by default;
        a test passes a transformed source to build a deliberately wrong guard.
    """

    def __init__(self, params: Params, result: Result = derivation_result) -> None:
        self.params = params
        self.choices = Choices.of(params)
        self.compositions: dict[str, BoundComposition] = {
            rule: self._bind(
                composition(rule, self.choices)
                if result is derivation_result
                else BUILDERS[rule](self.choices, result)
            )
            for rule in BUILDERS
        }
        self.a_accel_mps2 = params.rss_accel_max_mps2 if params.r1_distance == "rss" else 0.0
        self._r1 = (params.a_ego_mps2, params.a_obs_mps2, params.delta_brake_s, self.a_accel_mps2)
        self._bike = (params.wheelbase_m, params.steer_gain_rad, params.a_lat_max_mps2, params.s_floor)

    def _bind(self, comp: Any) -> BoundComposition:
        return lower_composition(comp).bind(self.params)

    def evaluate(self, rule: str, *inputs: Any) -> dict[str, Any]:
        """Every stage of ``rule``'s composition for one set of measured inputs (floats).

        The inputs are those of :attr:`Composition.inputs
        <nsguard_ref.derivations.compositions.Composition.inputs>`, in order; the bound is the
        last entry (``g_coll``, ``g_speed``, ``g_red``, ``g_ped``, ``g_lat``).
        """
        return self.compositions[rule].scalar(*inputs)

    def evaluate_vec(self, rule: str, *inputs: Any) -> dict[str, Any]:
        """:meth:`evaluate` over numpy arrays (the fast guard)."""
        return self.compositions[rule].vector(*inputs)

    def d_safe_m(self, v_ego_mps: float, v_obs_mps: float) -> float:
        r""":math:`d_\text{safe}` of paper Eq. 7 (or its RSS form), metres."""
        return D_SAFE_RSS.scalar(v_ego_mps, v_obs_mps, *self._r1)

    def stopping_distance_m(self, v_ego_mps: float) -> float:
        r"""R1's distance to stop before a static point: :math:`d_\text{safe}(v_\text{ego}, 0)`, m.

        Paper Eq. 7 at :math:`v_\text{obs} = 0` (the response distance plus the braking distance
        at :math:`a_\text{ego}`; the full RSS form under ``r1_distance = "rss"``): how far R1's
        path must reach (:meth:`nsguard_ref.geometry.Path.reaching`).
        """
        return D_SAFE_RSS.scalar(v_ego_mps, 0.0, *self._r1)

    def stopping_distance_vec(self, v_ego_mps: Any) -> Any:
        """:meth:`stopping_distance_m` over a numpy array of speeds (the fast guard)."""
        return D_SAFE_RSS.vector(v_ego_mps, 0.0, *self._r1)

    def v_allow_mps(self, gap_m: float, v_obs_mps: float) -> float:
        r"""Largest ego speed with :math:`d_\text{safe} \le \text{gap}` (gap >= 0), m/s."""
        return V_ALLOW_RSS.scalar(gap_m, v_obs_mps, *self._r1)

    @staticmethod
    def v_stop_mps(d_m: float, a_brake_mps2: float) -> float:
        r""":math:`v_\text{stop} = \sqrt{2 a_\text{brake} \max(d, 0)}` (paper Eq. 8), m/s."""
        return V_STOP.scalar(d_m, a_brake_mps2)

    def template(self, v_stop_mps: float, v_ref_mps: float, u_min: float = -1.0) -> float:
        r"""The normalised bound :math:`g_\bullet` of paper Eq. 8, clipped to [u_min, 1]."""
        return G_TEMPLATE.scalar(v_stop_mps, v_ref_mps, self.params.v_comfort_mps, u_min)

    def s_max(self, v_ego_mps: float, wheelbase_m: float | None = None) -> float:
        r"""R5 steering cap :math:`s_\text{max}(v)` in (0, 1]; exactly 1 at v = 0.

        ``wheelbase_m`` overrides the profile's L (a scene's own wheelbase).
        """
        if wheelbase_m is None:
            return S_MAX.scalar(v_ego_mps, *self._bike)
        return S_MAX.scalar(v_ego_mps, wheelbase_m, *self._bike[1:])

    def a_lat_mps2(self, v_ego_mps: float, s: float) -> float:
        """Small-angle lateral acceleration of the kinematic bicycle at command s, m/s²."""
        return A_LAT.scalar(v_ego_mps, s, self.params.wheelbase_m, self.params.steer_gain_rad)


"""The derivations' results and the rules' compositions as numeric functions of one profile.

This is the only numeric face of the formulas: every rule evaluates its composition
(:mod:`nsguard_ref.derivations.compositions`) through :meth:`Formulas.evaluate`, the fast guard
through :meth:`Formulas.evaluate_vec`, and both are generated from the sympy source: as
checked-in code (:mod:`nsguard_ref.generated`, printed by :mod:`nsguard_ref.lower.python`, so the
runtime never imports sympy), which the tests compare with the lambdified lowering
(:mod:`nsguard_ref.lower.numeric`). The single-formula helpers (``d_safe_m``, ``v_allow_mps``,
...) serve the docs, the conformance vectors and the external cross-checks.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from nsguard_ref.generated import lowered_math as _M
from nsguard_ref.generated import lowered_numpy as _V
from nsguard_ref.lower import runtime
from nsguard_ref.lower.registry import FORMULAS, by_constant
from nsguard_ref.params import Params

if TYPE_CHECKING:
    from nsguard_ref.derivations.compositions import Result
    from nsguard_ref.lower.numeric import Lowered

# The derivation results these methods call, as generated code (nsguard_ref.generated, printed by
# nsguard_ref.lower.python from the sympy source): D_SAFE_RSS is _M.rss_d_safe_rss (the vector
# twin _V.rss_d_safe_rss), and so on. The registry nsguard_ref.lower.registry.FORMULAS lists them
# with their argument orders; each entry's constant is a module attribute here, its sympy lowering
# (nsguard_ref.lower.numeric.Lowered), built on first access (imports sympy).
LOWERED: tuple[str, ...] = tuple(f.constant for f in FORMULAS)
"""The module attributes that are lowered formulas (the registry's constants, in its order)."""


def __getattr__(name: str) -> Lowered:
    if name not in LOWERED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from nsguard_ref.derivations import symbols as S
    from nsguard_ref.lower.numeric import lower

    f = by_constant(name)
    low = lower(f.derivation, f.result, tuple(getattr(S, a) for a in f.args))
    globals()[f.constant] = low
    return low


def _lambdified() -> tuple[Any, Any]:
    """Namespaces like the generated math and numpy modules' results, lambdified (imports sympy)."""
    from types import SimpleNamespace

    lows = {f.function: __getattr__(f.constant) for f in FORMULAS}
    return (
        SimpleNamespace(**{k: low.scalar for k, low in lows.items()}),
        SimpleNamespace(**{k: low.vector for k, low in lows.items()}),
    )


class Formulas:
    """Numeric formulas with the parameters of ``params`` filled in.

    Parameters
    ----------
    params
        The resolved profile. ``params.r1_distance`` selects paper Eq. 7 (``a_accel = 0``) or
        the full RSS distance (``a_accel = rss_accel_max_mps2``); ρ is ``delta_brake_s`` in both.
    result
        Where the compositions read the derivations' results. ``None`` (the default): the shipped
        derivations as checked-in generated code (:mod:`nsguard_ref.generated`, no sympy);
        otherwise the compositions are built from ``result`` and lambdified (sympy) — a test
        passes a transformed source to build a deliberately wrong guard, or
        :func:`~nsguard_ref.derivations.compositions.derivation_result` for the lambdified
        lowering of the shipped ones.
    """

    def __init__(self, params: Params, result: Result | None = None) -> None:
        self.params = params
        self.compositions: dict[str, Any]
        self._m: Any
        self._v: Any
        if result is None and runtime.stale():
            warnings.warn(
                "the derivations changed since nsguard_ref/generated was written: lambdifying "
                "them (imports sympy); run `nsguard-ref codegen`",
                stacklevel=2,
            )
            from nsguard_ref.derivations.compositions import derivation_result

            result = derivation_result
            self._m, self._v = _lambdified()
        else:
            self._m, self._v = _M, _V
        if result is None:
            # the checked-in generated code: no sympy
            self.compositions = {rule: runtime.bind(rule, params) for rule in runtime.RULES}
        else:
            from nsguard_ref.derivations.compositions import BUILDERS, Choices, derivation_result

            choices = Choices.of(params)
            if result is derivation_result:
                from nsguard_ref.derivations.compositions import composition

                comps = {rule: composition(rule, choices) for rule in BUILDERS}
            else:
                comps = {rule: BUILDERS[rule](choices, result) for rule in BUILDERS}
            self.compositions = {rule: self._bind(c) for rule, c in comps.items()}
        self.a_accel_mps2 = params.rss_accel_max_mps2 if params.r1_distance == "rss" else 0.0
        self._r1 = (params.a_ego_mps2, params.a_obs_mps2, params.delta_brake_s, self.a_accel_mps2)
        self._bike = (params.wheelbase_m, params.steer_gain_rad, params.a_lat_max_mps2, params.s_floor)

    def _bind(self, comp: Any) -> Any:
        from nsguard_ref.lower.numeric import lower_composition

        return lower_composition(comp).bind(self.params)

    def evaluate(self, rule: str, *inputs: Any) -> dict[str, Any]:
        """Every stage of ``rule``'s composition for one set of measured inputs (floats).

        The inputs are those of :attr:`Composition.inputs
        <nsguard_ref.derivations.compositions.Composition.inputs>`, in order; the bound is the
        last entry (``g_coll``, ``g_speed``, ``g_red``, ``g_ped``, ``g_lat``).
        """
        out: dict[str, Any] = self.compositions[rule].scalar(*inputs)
        return out

    def evaluate_vec(self, rule: str, *inputs: Any) -> dict[str, Any]:
        """:meth:`evaluate` over numpy arrays (the fast guard)."""
        out: dict[str, Any] = self.compositions[rule].vector(*inputs)
        return out

    def d_safe_m(self, v_ego_mps: float, v_obs_mps: float) -> float:
        r""":math:`d_\text{safe}` of paper Eq. 7 (or its RSS form), metres."""
        return float(self._m.rss_d_safe_rss(v_ego_mps, v_obs_mps, *self._r1))

    def stopping_distance_m(self, v_ego_mps: float) -> float:
        r"""R1's distance to stop before a static point: :math:`d_\text{safe}(v_\text{ego}, 0)`, m.

        Paper Eq. 7 at :math:`v_\text{obs} = 0` (the response distance plus the braking distance
        at :math:`a_\text{ego}`; the full RSS form under ``r1_distance = "rss"``): how far R1's
        path must reach (:meth:`nsguard_ref.geometry.Path.reaching`).
        """
        return float(self._m.rss_d_safe_rss(v_ego_mps, 0.0, *self._r1))

    def stopping_distances_m(self, speeds_mps: Sequence[float]) -> list[float]:
        """:meth:`stopping_distance_m` of each speed, bit for bit (the ``math`` function in a loop):
        what the fast guard uses where a reach must equal the reference's exactly."""
        d_safe, r1 = self._m.rss_d_safe_rss, self._r1
        return [d_safe(v, 0.0, *r1) for v in speeds_mps]

    def stopping_distance_vec(self, v_ego_mps: Any) -> Any:
        """:meth:`stopping_distance_m` over a numpy array of speeds (the fast guard)."""
        return self._v.rss_d_safe_rss(v_ego_mps, 0.0, *self._r1)

    def v_allow_mps(self, gap_m: float, v_obs_mps: float) -> float:
        r"""Largest ego speed with :math:`d_\text{safe} \le \text{gap}` (gap >= 0), m/s."""
        return float(self._m.rss_v_allow_rss(gap_m, v_obs_mps, *self._r1))

    @staticmethod
    def v_stop_mps(d_m: float, a_brake_mps2: float) -> float:
        r""":math:`v_\text{stop} = \sqrt{2 a_\text{brake} \max(d, 0)}` (paper Eq. 8), m/s."""
        return _M.template_v_stop(d_m, a_brake_mps2)

    def template(self, v_stop_mps: float, v_ref_mps: float, u_min: float = -1.0) -> float:
        r"""The normalised bound :math:`g_\bullet` of paper Eq. 8, clipped to [u_min, 1]."""
        return float(self._m.template_g_clipped(v_stop_mps, v_ref_mps, self.params.v_comfort_mps, u_min))

    def s_max(self, v_ego_mps: float, wheelbase_m: float | None = None) -> float:
        r"""R5 steering cap :math:`s_\text{max}(v)` in (0, 1]; exactly 1 at v = 0.

        ``wheelbase_m`` overrides the profile's L (a scene's own wheelbase).
        """
        if wheelbase_m is None:
            return float(self._m.bicycle_s_max(v_ego_mps, *self._bike))
        return float(self._m.bicycle_s_max(v_ego_mps, wheelbase_m, *self._bike[1:]))

    def a_lat_mps2(self, v_ego_mps: float, s: float) -> float:
        """Small-angle lateral acceleration of the kinematic bicycle at command s, m/s²."""
        return float(self._m.bicycle_a_lat(v_ego_mps, s, self.params.wheelbase_m, self.params.steer_gain_rad))


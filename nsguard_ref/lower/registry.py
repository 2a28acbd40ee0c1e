"""The registry of lowered formulas: the derivation results the runtime evaluates on their own.

One list, read by everything that needs it (pure data, no sympy):

- :mod:`nsguard_ref.lower.python` prints each entry as a function of ``nsguard_ref/generated``
  (``lowered_math.<function>``, ``lowered_numpy.<function>``);
- :mod:`nsguard_ref.formulas` exposes each entry's lambdified lowering as the module attribute
  ``<constant>`` (``nsguard_ref.formulas.D_SAFE_RSS``) and binds the generated twins;
- ``nsguard-ref selfcheck`` (:mod:`nsguard_ref.selfcheck`) checks each on its fixed grid;
- the lowering tests (``tests/test_lowerings.py``, ``tests/test_codegen.py``) draw inputs for every
  entry, and the formula mutants (``tests/mutants.py``) name the result they transform by its
  entry.

The rules' compositions (:mod:`nsguard_ref.derivations.compositions`) are lowered apart, per rule
and variant; this registry lists only the single results.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

__all__ = ["FORMULAS", "LoweredFormula", "by_constant", "by_key", "result_function"]


def result_function(derivation: str, result: str) -> str:
    """The generated name of a derivation result (``rss_d_safe_rss``)."""
    return f"{derivation}_{result}"


@dataclass(frozen=True)
class LoweredFormula:
    """One derivation result lowered on its own.

    Attributes
    ----------
    constant
        The name of its lambdified lowering in :mod:`nsguard_ref.formulas` (``D_SAFE_RSS``).
    derivation, result
        Which expression: ``DERIVATIONS[derivation].result(result)``.
    args
        The argument quantities in call order, each an attribute of
        :mod:`nsguard_ref.derivations.symbols`.
    """

    constant: str
    derivation: str
    result: str
    args: tuple[str, ...]

    @property
    def key(self) -> str:
        """``derivation.result``, as :func:`~nsguard_ref.derivations.compositions.derivation_result`
        and :attr:`Lowered.name <nsguard_ref.lower.numeric.Lowered.name>` spell it."""
        return f"{self.derivation}.{self.result}"

    @property
    def function(self) -> str:
        """The generated function's name (``rss_d_safe_rss``)."""
        return result_function(self.derivation, self.result)


_R1: Final = ("a_ego", "a_obs", "delta_brake", "a_accel")

FORMULAS: Final[tuple[LoweredFormula, ...]] = (
    LoweredFormula("D_SAFE_RSS", "rss", "d_safe_rss", ("v_ego", "v_obs", *_R1)),
    LoweredFormula("V_ALLOW_RSS", "rss", "v_allow_rss", ("gap", "v_obs", *_R1)),
    LoweredFormula("V_STOP", "template", "v_stop", ("d", "a_brake")),
    LoweredFormula("G_TEMPLATE", "template", "g_clipped", ("v_stop", "v_ref", "v_comfort", "u_min")),
    LoweredFormula("S_MAX", "bicycle", "s_max", ("v_ego", "wheelbase", "steer_gain", "a_lat_max", "s_floor")),
    LoweredFormula("A_LAT", "bicycle", "a_lat", ("v_ego", "s", "wheelbase", "steer_gain")),
    LoweredFormula(
        "U_CAP", "sampled", "u_cap", ("v_ref", "d", "delta_brake", "dt", "a_brake_max", "a_throttle_max")
    ),
)
"""Every lowered formula, in a fixed order (the generated files print them in this order)."""


def by_constant(constant: str) -> LoweredFormula:
    """The entry named ``constant``; :class:`KeyError` naming the known ones otherwise."""
    for f in FORMULAS:
        if f.constant == constant:
            return f
    raise KeyError(f"no lowered formula {constant!r} (known: {', '.join(f.constant for f in FORMULAS)})")


def by_key(key: str) -> LoweredFormula:
    """The entry of ``derivation.result`` (``rss.v_allow_rss``); :class:`KeyError` otherwise."""
    for f in FORMULAS:
        if f.key == key:
            return f
    raise KeyError(f"no lowered formula {key!r} (known: {', '.join(f.key for f in FORMULAS)})")

"""sympy → LaTeX, with the paper's symbol names (``v_\\text{ego}``, ``\\delta_\\text{brake}``...)."""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations.base import Derivation, Step

_NAMES: dict[str, str] = {
    "v_ego": r"v_\text{ego}",
    "v_obs": r"v_\text{obs}",
    "a_ego": r"a_\text{ego}",
    "a_obs": r"a_\text{obs}",
    "delta_brake": r"\delta_\text{brake}",
    "a_accel": r"a_\text{accel}",
    "gap": r"\text{gap}",
    "v_closing": r"v_\text{closing}",
    "a_brake": r"a_\text{brake}",
    "v_stop": r"v_\text{stop}",
    "v_ref": r"v_\text{ref}",
    "v_comfort": r"v_\text{comfort}",
    "u_min": r"u_\text{min}",
    "A_lat_max": r"A_\text{lat,max}",
    "s_floor": r"s_\text{floor}",
    "g_s": "g_s",
    "delta_w": r"\delta",
    "psi_dot": r"\dot\psi",
    "a_lat": r"a_\text{lat}",
    "d_resp": r"d_\text{resp}",
    "v_resp": r"v_\text{resp}",
    "d_brake_ego": r"d_\text{brake,ego}",
    "d_brake_obs": r"d_\text{brake,obs}",
    "d_safe_1": r"d_\text{safe}^{(v_\text{obs}\ge0)}",
    "d_safe_2": r"d_\text{safe}^{(v_\text{obs}<0)}",
    "d_safe_rss": r"d_\text{safe}^\text{RSS}",
    "d_safe": r"d_\text{safe}",
    "v_allow_1": r"v_\text{allow}^{(v_\text{obs}\ge0)}",
    "v_allow_2": r"v_\text{allow}^{(v_\text{obs}<0)}",
    "v_allow_rss": r"v_\text{allow}^\text{RSS}",
    "v_allow": r"v_\text{allow}",
    "g_bullet": r"g_\bullet",
    "s_cap": r"s_\text{cap}",
    "s_max": r"s_\text{max}",
    "e": r"e",
}


def symbol_names(expr: sp.Basic) -> dict[sp.Basic, str]:
    """The LaTeX name of every symbol in ``expr`` that has one."""
    return {s: _NAMES[str(s)] for s in expr.free_symbols if str(s) in _NAMES}


def to_latex(expr: sp.Basic) -> str:
    """LaTeX of ``expr`` using the paper's symbol names."""
    return str(sp.latex(expr, symbol_names=symbol_names(expr)))


def step_latex(step: Step) -> str:
    """``lhs = rhs`` of one derivation step in LaTeX."""
    return f"{to_latex(step.lhs)} = {to_latex(step.rhs)}"


def derivation_latex(derivation: Derivation) -> list[str]:
    """Every step of ``derivation`` as a LaTeX equation, in order."""
    return [step_latex(s) for s in derivation.steps]

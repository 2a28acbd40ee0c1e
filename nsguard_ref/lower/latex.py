"""sympy → LaTeX, with the paper's symbol names (``v_\\text{ego}``, ``\\delta_\\text{brake}``...)."""

from __future__ import annotations

import re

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
    "gap_path": r"\text{gap}",
    "v_pull": r"v_\text{pull}",
    "d_emerg": r"d_\text{emerg}",
    "l_front": r"l_\text{front}",
    "b_tl": r"b_\text{tl}",
    "b_ped": r"b_\text{ped}",
    "a_red": r"a_\text{red}",
    "a_ped": r"a_\text{ped}",
    "a_brk": r"a_\text{brk}",
    "a_thr": r"a_\text{thr}",
    "g_speed_min": r"g_\text{speed,min}",
    "omega_ped": r"\omega_\text{ped}",
    "v_ped_max": r"v_\text{ped,max}",
    "t_reach_max": r"t_\text{reach,max}",
    "x_ped": r"x_\text{ped}",
    "y_ped": r"y_\text{ped}",
    "v_toward": r"v_\text{toward}",
    "v_limit": r"v_\text{limit}",
    "stop_line": r"x_\text{line}",
}
_STAGE = re.compile(r"^r([1-5])_(\w+)$")


def _name(symbol: sp.Basic) -> str | None:
    text = str(symbol)
    if text in _NAMES:
        return _NAMES[text]
    stage = _STAGE.match(text)  # a rule composition's stage, e.g. r1_v_allow
    if stage:
        label = stage.group(2).replace("_", "\\_")
        return rf"\mathit{{{label}}}^{{\mathrm{{R{stage.group(1)}}}}}"
    return None


def symbol_names(expr: sp.Basic) -> dict[sp.Basic, str]:
    """The LaTeX name of every symbol in ``expr`` that has one (a rule stage ``r1_x``: x^R1)."""
    out: dict[sp.Basic, str] = {}
    for s in expr.free_symbols:
        name = _name(s)
        if name is not None:
            out[s] = name
    return out


def to_latex(expr: sp.Basic) -> str:
    """LaTeX of ``expr`` using the paper's symbol names."""
    return str(sp.latex(expr, symbol_names=symbol_names(expr)))


def step_latex(step: Step) -> str:
    """``lhs = rhs`` of one derivation step in LaTeX."""
    return f"{to_latex(step.lhs)} = {to_latex(step.rhs)}"


def derivation_latex(derivation: Derivation) -> list[str]:
    """Every step of ``derivation`` as a LaTeX equation, in order."""
    return [step_latex(s) for s in derivation.steps]

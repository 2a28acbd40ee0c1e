"""The paper's §3 equations (Eqs. 1–11) as data: what each states, where its LaTeX comes from
(a derivation step, the rules table, the bound names, or notation restated from the paper) and the
code that implements it. ``derivations.md`` prints them; the fidelity table's equation rows read
their titles and code."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import sympy as sp

from nsguard_ref.constraints import BOUND_NAMES, BOUND_SYMBOLS, S_, RulesTable, U
from nsguard_ref.derivations import Derivation
from nsguard_ref.lower.latex import step_latex

__all__ = ["PAPER_EQUATIONS", "PaperEquation", "rows_latex"]


# The paper's §3 equations


def _latex_names() -> dict[sp.Basic, str]:
    names: dict[sp.Basic, str] = {U: "u", S_: "s"}
    names.update({sym: rf"g_\text{{{b}}}" for b, sym in BOUND_SYMBOLS.items()})
    return names


def _eq4_latex(table: RulesTable) -> str:
    vec = sp.Matrix([BOUND_SYMBOLS[b] for b in BOUND_NAMES])
    return r"\mathbf{g}_\text{act}(o) = " + str(sp.latex(vec.T, symbol_names=_latex_names())) + r"^\top"


def _eq10_latex(table: RulesTable) -> str:
    names = _latex_names()
    d = sp.Matrix([[sp.nsimplify(v) for v in row] for row in table.D])
    rhs = []
    for terms, const in table.rhs:
        expr = sum((sp.nsimplify(c) * BOUND_SYMBOLS[b] for b, c in terms), sp.nsimplify(const))
        rhs.append(expr)
    gvec = sp.Matrix(rhs)
    return (
        r"\mathcal{C}(o) = \{x \in \mathcal{U} : \mathbf{D}x \le g(o)\},\quad "
        r"\mathbf{D} = " + str(sp.latex(d)) + r",\quad g(o) = " + str(sp.latex(gvec, symbol_names=names))
    )


def rows_latex(table: RulesTable) -> str:
    """The rows of the rules table, as LaTeX relations separated by commas."""
    names = _latex_names()
    return r",\quad ".join(str(sp.latex(r.relation, symbol_names=names)) for r in table.rows)


@dataclass(frozen=True)
class PaperEquation:
    """One numbered equation of the paper's §3 and where it lives in the code.

    Attributes
    ----------
    number
        The paper's equation number (1–11).
    title
        What it states.
    source
        Where its LaTeX below comes from: ``"derivation"`` (a step of a derivation tagged with
        this number), ``"rules table"``, ``"bound names"`` or ``"notation"`` (a definition of
        symbols that has no formula to derive; the LaTeX restates the paper).
    code
        The code that implements it, as ``module:qualname`` references.
    latex
        The LaTeX, built from the table when the source is the rules table or the bound names.
    """

    number: int
    title: str
    source: str
    code: tuple[str, ...]
    latex: Callable[[RulesTable], str] | str = ""

    def render(self, table: RulesTable, derivations: Mapping[str, Derivation]) -> list[str]:
        """The LaTeX lines of this equation (several for a derivation-sourced one)."""
        if self.source == "derivation":
            return [step_latex(s) for d in derivations.values() for s in d.steps if s.paper_eq == self.number]
        text = self.latex(table) if callable(self.latex) else self.latex
        return [text]


PAPER_EQUATIONS: tuple[PaperEquation, ...] = (
    PaperEquation(
        1,
        "Control encoding: x = [u, s], u = throttle − brake, in the box U",
        "notation",
        (
            "nsguard_ref.commands:from_controls",
            "nsguard_ref.commands:to_controls",
            "nsguard_ref.scene:Command",
        ),
        r"x = [u,\, s]^\top, \qquad u = \tau - \beta, \qquad x \in \mathcal{U} = [-1,1]^2",
    ),
    PaperEquation(
        2,
        "The nominal proposal of the driving policy",
        "notation",
        ("nsguard_ref.scene:Scene", "nsguard_ref.adapters.carla:command_from_vehicle_control"),
        r"x_0 = \pi_\theta(o) = [\,u_0,\; s_0\,]^\top",
    ),
    PaperEquation(
        3,
        "The structured scene state read by the guard",
        "notation",
        (
            "nsguard_ref.scene:Scene",
            "nsguard_ref.scene:Detection",
            "nsguard_ref.scene:TrafficLight",
            "nsguard_ref.scene:RadarReturn",
        ),
        r"\mathcal{S}(o) = (\mathbf{K}, \mathbf{B}, \mathbf{V}, \mathbf{W})",
    ),
    PaperEquation(
        4,
        "The bound vector, one entry per rule (from `BOUND_NAMES`)",
        "bound names",
        ("nsguard_ref.constraints:BOUND_NAMES", "nsguard_ref.guard:Guard.bounds", "nsguard_ref.rules:RULES"),
        _eq4_latex,
    ),
    PaperEquation(
        5,
        "The planned-path polyline",
        "notation",
        ("nsguard_ref.geometry:Path.from_waypoints",),
        r"\mathcal{P}(o) = \bigl[(0,0),\, \mathbf{w}_1,\, \ldots,\, \mathbf{w}_T\bigr]",
    ),
    PaperEquation(
        6,
        "The on-path gate: point-to-polyline distance within the corridor half-width",
        "notation",
        ("nsguard_ref.geometry:Path.project", "nsguard_ref.rules.r1_collision:R1Collision._assess"),
        r"d\!\left(\mathbf{p},\, \mathcal{P}(o)\right) \leq \omega(o)",
    ),
    PaperEquation(
        7,
        "R1's safe distance d_safe and the allowed speed obtained by inverting it",
        "derivation",
        (
            "nsguard_ref.derivations.rss:DERIVATION",
            "nsguard_ref.formulas:Formulas.d_safe_m",
            "nsguard_ref.formulas:Formulas.v_allow_mps",
            "nsguard_ref.rules.r1_collision:R1Collision._bound",
        ),
    ),
    PaperEquation(
        8,
        "The stopping template shared by the longitudinal rules",
        "derivation",
        (
            "nsguard_ref.derivations.template:DERIVATION",
            "nsguard_ref.formulas:Formulas.v_stop_mps",
            "nsguard_ref.formulas:Formulas.template",
        ),
    ),
    PaperEquation(
        9,
        "The three phases: read, reason, restrict",
        "notation",
        (
            "nsguard_ref.guard:Guard.step",
            "nsguard_ref.guard:Guard.reason",
            "nsguard_ref.guard:Guard.restrict",
        ),
        r"x_0 = \pi_\theta(o), \qquad g(o) = \mathcal{R}\big(\mathcal{S}(o)\big), \qquad "
        r"x^{*} = \Pi_{\mathcal{C}(o)}(x_0)",
    ),
    PaperEquation(
        10,
        "The feasible set, with D and g(o) from the rules table `spec/rules.toml`",
        "rules table",
        (
            "nsguard_ref.constraints:TABLE",
            "nsguard_ref.constraints:load_table",
            "nsguard_ref.constraints:RulesTable.g",
        ),
        _eq10_latex,
    ),
    PaperEquation(
        11,
        "The projection (QP), solved exactly with a rational certificate",
        "notation",
        ("nsguard_ref.projection:Projector.project", "nsguard_ref.projection:Projection"),
        r"x^* = \operatorname*{argmin}_{x \in \mathcal{C}(o)} \tfrac{1}{2}\|x - x_0\|_2^2",
    ),
)
"""The paper's §3 equations in order (DESIGN.md's numbering: 1 control encoding … 11 the QP)."""


# ---------------------------------------------------------------------------------------------
# The paper-fidelity table

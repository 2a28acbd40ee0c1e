"""``docs/derivations.md``: the paper's §3 equations, every derivation step by step with the
generated functions that lower it, and the rules' compositions."""

from __future__ import annotations

import inspect
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

from nsguard_ref.docs_gen.common import HEADER, REGENERATE, cell, display
from nsguard_ref.docs_gen.obligation_links import ObligationIndex
from nsguard_ref.docs_gen.paper_equations import PAPER_EQUATIONS, rows_latex
from nsguard_ref.lower.latex import step_latex, to_latex
from nsguard_ref.paper_refs import PaperRef, refs
from nsguard_ref.rules import RULES, Rule

if TYPE_CHECKING:
    from nsguard_ref.docs_gen.sources import DocSources

__all__ = ["DERIVATION_COVERS", "render_derivations"]

_FK = "nsguard_ref.fast.kernels:RuleKernels."


def _lowered_by(derivation: str) -> list[tuple[str, str, list[str]]]:
    """``(constant, result, [Formulas methods using it])`` for each generated function."""
    import nsguard_ref.formulas as formulas
    from nsguard_ref.lower.numeric import Lowered

    out = []
    methods = {
        name: inspect.getsource(fn)
        for name, fn in vars(formulas.Formulas).items()
        if callable(fn) or isinstance(fn, staticmethod)
    }
    from nsguard_ref.lower.registry import FORMULAS

    generated = {f.constant: f.function for f in FORMULAS}
    for const in generated:
        low = getattr(formulas, const)
        if isinstance(low, Lowered) and low.name.split(".")[0] == derivation:
            # a method calls the generated twin of the constant (nsguard_ref.generated)
            users = sorted(
                f"nsguard_ref.formulas:Formulas.{m}"
                for m, src in methods.items()
                if re.search(rf"\b({const}|{generated[const]})\b", src)
            )
            out.append((f"nsguard_ref.formulas:{const}", low.name.split(".", 1)[1], users))
    return out


DERIVATION_COVERS: dict[str, tuple[PaperRef, ...]] = {
    "rss": refs("R1 step 4"),
    "bicycle": refs("R5"),
    "sampled": refs("DESIGN §5", "DESIGN §7"),
}
"""Besides its paper-equation tags, the items whose obligations a derivation's section lists
(R5's bicycle model; the sampled cap of DESIGN §5 and the discrete-time invariants of §7)."""


def _eq_link(ref: PaperRef) -> str:
    """An equation as a link to its section of this page; any other item as text."""
    return f"[{ref}](#{_eq_anchor(ref.number)})" if ref.kind == "eq" and ref.number else str(ref)


def _obligations_line(names: Sequence[str]) -> list[str]:
    return [f"Obligations: {', '.join(f'`{o}`' for o in names) if names else 'none'}", ""]


def _eq_anchor(n: int) -> str:
    return f"eq-{n}"


def render_derivations(src: DocSources, rules: Sequence[Rule] = RULES) -> str:
    """The text of ``docs/derivations.md``; the cross links to the rules come from ``rules``'
    declared links."""
    index = src.obligation_index()
    lines = [
        HEADER,
        "",
        "# Derivations",
        "",
        "Every bound the guard enforces, from the physics to the formula the code runs. This page is "
        "generated from the symbolic source (`nsguard_ref.derivations`, `spec/rules.toml`) by "
        f"`{REGENERATE}`; the LaTeX below is printed from the very sympy expressions that are lowered "
        "to the numeric code, the cvxpy constraints and the z3 terms.",
        "",
        "## The paper's §3 equations",
        "",
        "Numbered as in the paper. *Notation* equations define symbols and have nothing to derive; "
        "the others are printed from the code that implements them.",
        "",
    ]
    tagged = {s.paper_eq: d.name for d in src.derivations.values() for s in d.steps if s.paper_eq}
    for eq in PAPER_EQUATIONS:
        lines += [f'<a id="{_eq_anchor(eq.number)}"></a>', "", f"### Eq. {eq.number} — {eq.title}", ""]
        for tex in eq.render(src.table, src.derivations):
            lines += [*display(tex, str(eq.number)), ""]
        if eq.source == "derivation":
            where = tagged.get(eq.number)
            lines += [
                f"Printed from the derivation steps tagged Eq. {eq.number}"
                + (f"; see [{where}](#derivation-{where}) for the steps." if where else "."),
                "",
            ]
        elif eq.source == "rules table":
            lines += [f"Rows of `spec/rules.toml`: ${rows_latex(src.table)}$.", ""]
        elif eq.source == "bound names":
            lines += [
                "Printed from `nsguard_ref.constraints.BOUND_NAMES`, the order of the rules' outputs.",
                "",
            ]
        else:
            lines += ["Notation: a definition of symbols, nothing to derive (restated from the paper).", ""]
        lines += [f"Implemented in: {', '.join(f'`{c}`' for c in eq.code)}", ""]
        if index is not None:
            lines += _obligations_line(index.about(refs(f"Eq. {eq.number}")))

    lines += ["## The derivations", ""]
    for d in src.derivations.values():
        lines += [f'<a id="derivation-{d.name}"></a>', "", f"### {d.title}", "", d.summary, ""]
        lines += [f"Source: `nsguard_ref/derivations/{d.name}.py` (`{d.name}`).", ""]
        lines += ["| symbol | unit | meaning | value from |", "|---|---|---|---|"]
        for q in d.quantities:
            origin = f"parameter `{q.param}`" if q.param else "the scene / the derivation"
            lines.append(f"| ${to_latex(q.symbol)}$ | {q.unit} | {cell(q.description)} | {origin} |")
        lines.append("")
        for k, step in enumerate(d.steps, start=1):
            paper = f" (paper Eq. {step.paper_eq})" if step.paper_eq else ""
            lines += [f"**{d.name}.{k} `{step.label}`**{paper} — {step.text}", ""]
            tag = f"Eq. {step.paper_eq}" if step.paper_eq else f"{d.name}.{k}"
            lines += [*display(step_latex(step), tag), ""]
        lowered = _lowered_by(d.name)
        if lowered:
            lines += ["Generated code (math + numpy, via `nsguard_ref.lower.numeric`):", ""]
            for const, result, users in lowered:
                used = f" — used by {', '.join(f'`{u}`' for u in users)}" if users else ""
                lines.append(f"- result `{result}` → `{const}`{used}")
            lines.append("")
        users = [r.name for r in rules if d.name in r.links.derivations]
        if users:
            used_by = ", ".join(f"[{u}](#composition-{u.lower()})" for u in users)
            lines += [f"Used by the compositions of {used_by}.", ""]
        if index is not None:
            keys = [PaperRef(f"Eq. {s.paper_eq}") for s in d.steps if s.paper_eq]
            lines += _obligations_line(index.about((*keys, *DERIVATION_COVERS.get(d.name, ()))))
    lines += _render_compositions(index, rules)
    return "\n".join(lines).rstrip() + "\n"


_RULE_CODE: dict[str, tuple[str, str]] = {
    "R1": ("nsguard_ref.rules.r1_collision:R1Collision._bound", _FK + "obstacle_bound"),
    "R2": ("nsguard_ref.rules.r2_speed:R2SpeedLimit.evaluate", _FK + "r2"),
    "R3": ("nsguard_ref.rules.r3_red_light:R3RedLight.evaluate", _FK + "r3"),
    "R4": ("nsguard_ref.rules.r4_pedestrian:R4Pedestrian.evaluate", _FK + "r4"),
    "R5": ("nsguard_ref.rules.r5_steering:R5Steering.evaluate", _FK + "r5"),
}
"""Where each rule's composition is evaluated: the reference rule and the fast guard."""


def _render_compositions(index: ObligationIndex | None, rules: Sequence[Rule]) -> list[str]:
    """The rules' compositions, stage by stage, with every option switched on, each with the
    links its rule declares (paper items, derivations) and its obligations."""
    from nsguard_ref.derivations.compositions import BUILDERS, Choices, composition

    every = Choices(
        sampled=True, r1_distance="paper", dilemma_zone=True, r1_throttle_block="stopping_distance"
    )
    plain = Choices()
    lines = [
        '<a id="compositions"></a>',
        "",
        "## The rules' compositions",
        "",
        "Each rule's bound as a function of the numbers its procedure measures, written once in "
        "`nsguard_ref/derivations/compositions.py` and lowered from there: the reference rule "
        "evaluates its `math` lowering, the fast guard its numpy lowering, and the obligations "
        "define the same stages in z3 (`Builder.compose`). Shown with every option on; a stage "
        "marked *sampled*, *dilemma_zone* or *stopping_distance* (`r1_throttle_block`) exists only "
        "under that option.",
        "",
    ]
    links = {r.name: r.links for r in rules}
    for rule in BUILDERS:
        comp, base = composition(rule, every), composition(rule, plain)
        names = {st.name for st in base.stages}
        inputs = ", ".join(f"${to_latex(q.symbol)}$ ({cell(q.description)}, {q.unit})" for q in comp.inputs)
        lines += [f'<a id="composition-{rule.lower()}"></a>', ""]
        lines += [f"### {rule} — $g_\\mathrm{{{comp.bound}}}$", "", f"Inputs: {inputs}.", ""]
        if rule in links:
            paper = ", ".join(_eq_link(r) for r in links[rule].paper if r.kind in ("eq", "alg", "paper"))
            derived = ", ".join(f"[{d}](#derivation-{d})" for d in links[rule].derivations)
            lines += [f"Implements {paper}; built from the derivations {derived}.", ""]
        for k, st in enumerate(comp.stages, start=1):
            option = ""
            if st.name not in names:
                only = {"u_cap": "sampled", "g_capped": "sampled", "d_block": "stopping_distance"}
                option = f" *({only.get(st.name, 'dilemma_zone')})*"
            lhs = to_latex(st.symbol)
            lines += [f"**{rule}.{k} `{st.name}`**{option} — {cell(st.text)}", ""]
            lines += [*display(f"{lhs} := {to_latex(st.expr)}", f"{rule}.{k}"), ""]
        ref, fast = _RULE_CODE[rule]
        lines += [f"Evaluated by `{ref}` (reference) and `{fast}` (fast guard).", ""]
        if index is not None:
            lines += _obligations_line(index.about(refs(rule)))
    return lines

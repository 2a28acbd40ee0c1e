r"""sympy → C99: the derivations' results and the rules' compositions as a header/source pair.

The same objects :mod:`nsguard_ref.lower.numeric` lowers to ``math``/numpy are printed here with
sympy's C99 printer, after the same rewriting: products of square roots are merged into one root
(:func:`~nsguard_ref.lower.numeric.merge_roots`, so the C code rounds once where the Python code
does), piecewise definitions become ternaries, conditions become ``int``. The output is checked in
under ``spec/c/`` with a "generated from …, do not edit" header (symforce's pattern):

- ``nsguard_lowered.h`` — the parameter struct :c:type:`nsg_params` (one field per
  :class:`~nsguard_ref.params.Params` field; choices as ``int`` constants), one function per
  derivation result (``nsg_<derivation>_<result>``, arguments in symbol-name order), and per rule a
  stage struct ``nsg_<rule>_stages`` with the composition functions: one per structural variant
  (``nsg_r1__paper_sampled`` …) and the dispatcher ``nsg_<rule>`` that picks the variant from the
  parameters' choices;
- ``nsguard_lowered.c`` — their definitions.

``nsguard-ref cgen`` rewrites the files, ``nsguard-ref cgen --check`` regenerates into a temporary
folder and fails with a diff (the drift test does the same). The agreement tests compile the source
with the system ``cc`` and compare every function with the numeric lowering.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import sympy as sp
from sympy.printing.c import C99CodePrinter

from nsguard_ref._resources import spec_dirs
from nsguard_ref.derivations import DERIVATIONS
from nsguard_ref.derivations.compositions import BUILDERS, Choices, Composition, composition
from nsguard_ref.lower.files import drift, write_files
from nsguard_ref.lower.numeric import merge_roots
from nsguard_ref.params import Params, parameter_names

__all__ = [
    "CHOICE_FIELDS",
    "HEADER",
    "PARAM_FIELDS",
    "REGENERATE",
    "SOURCE",
    "CFunction",
    "CVariant",
    "ParamField",
    "check_drift",
    "derivation_functions",
    "generate",
    "output_dir",
    "rule_variants",
    "stage_fields",
    "write",
]

HEADER: Final = "nsguard_lowered.h"
SOURCE: Final = "nsguard_lowered.c"
REGENERATE: Final = "nsguard-ref cgen"

_BANNER: Final = (
    "/* Generated from the sympy derivations (nsguard_ref/derivations) and the rules' compositions\n"
    " * (nsguard_ref/derivations/compositions.py) by nsguard_ref/lower/c.py. Do not edit:\n"
    f" * regenerate with `{REGENERATE}`; `{REGENERATE} --check` fails on drift.\n"
    " * Bit-identical to the Python reference when compiled with -ffp-contract=off -fno-builtin-pow\n"
    " * (Python's x**2 calls the C library's pow; a compiler folds pow(x, 2) into x*x). */\n"
)

_CHOICE_VALUES: Final[Mapping[str, tuple[str, ...]]] = {
    "r1_distance": ("paper", "rss"),
    "r1_throttle_block": ("paper", "stopping_distance"),
}
"""String choices of :class:`Params`, each stored in C as the index of its value."""


@dataclass(frozen=True)
class ParamField:
    """One field of ``nsg_params``: the :class:`Params` field name and its C type."""

    name: str
    ctype: str


def _param_fields() -> tuple[ParamField, ...]:
    out = []
    names = set(parameter_names())
    for f in dataclasses.fields(Params):
        if f.name not in names:
            continue
        kind = str(f.type)
        if kind == "float":
            out.append(ParamField(f.name, "double"))
        elif kind in ("int", "bool") or f.name in _CHOICE_VALUES:
            out.append(ParamField(f.name, "int"))
        else:  # pragma: no cover - a new kind of parameter must be taught to the C lowering
            raise TypeError(f"Params.{f.name}: no C type for {kind!r}")
    return tuple(out)


PARAM_FIELDS: Final[tuple[ParamField, ...]] = _param_fields()
"""The fields of ``nsg_params``, in struct order (:func:`~nsguard_ref.params.parameter_names`)."""

CHOICE_FIELDS: Final[tuple[str, ...]] = tuple(f.name for f in dataclasses.fields(Choices))
"""The :class:`Choices` fields; each is also a :class:`Params` field of the same name."""


def choice_constant(field: str, value: str) -> str:
    """The C constant of a string choice, e.g. ``NSG_R1_DISTANCE_RSS``."""
    return f"NSG_{field.upper()}_{value.upper()}"


class _Printer(C99CodePrinter):  # type: ignore[misc]
    """C99 with the numeric lowering's semantics: ``x**2`` stays ``pow`` (Python's ``**`` calls it)."""

    def _print_Pow(self, expr: sp.Pow) -> str:
        if expr.exp == sp.S.Half:
            return f"sqrt({self._print(expr.base)})"
        if expr.exp == -sp.S.Half:
            return f"(1.0/sqrt({self._print(expr.base)}))"
        if expr.exp == -1:
            return f"(1.0/{self.parenthesize(expr.base, sp.printing.precedence.PRECEDENCE['Mul'])})"
        return f"pow({self._print(expr.base)}, {self._print(expr.exp)})"

    def _print_Piecewise(self, expr: sp.Piecewise) -> str:
        # Always one expression (nested ternaries); without a final True branch the value is
        # undefined, as sympy's Piecewise is: NAN.
        out = "NAN"
        for value, cond in reversed(expr.args):
            if cond == sp.true:
                out = self._print(value)
            else:
                out = f"(({self._print(cond)}) ? ({self._print(value)}) : ({out}))"
        return out

    def _print_BooleanTrue(self, expr: sp.Basic) -> str:
        return "1"

    def _print_BooleanFalse(self, expr: sp.Basic) -> str:
        return "0"


def _ccode(expr: sp.Basic, names: Mapping[sp.Symbol, str]) -> str:
    code = merge_roots(expr.xreplace({s: sp.Symbol(n, **s.assumptions0) for s, n in names.items()}))
    text: str = _Printer().doprint(code)
    return " ".join(text.split())


@dataclass(frozen=True)
class CFunction:
    """One derivation result as a C function ``double name(double args...)``."""

    key: str
    name: str
    expr: sp.Expr
    args: tuple[sp.Symbol, ...]

    def declaration(self) -> str:
        params = ", ".join(f"double {a}" for a in self.args) or "void"
        return f"double {self.name}({params})"

    def definition(self) -> str:
        return f"{self.declaration()}\n{{\n    return {_ccode(self.expr, {})};\n}}\n"


def derivation_functions() -> tuple[CFunction, ...]:
    """Every derivation result, arguments sorted by symbol name (``rss.v_allow`` → ``nsg_rss_v_allow``)."""
    out = []
    for dname, der in DERIVATIONS.items():
        for rname, expr in der.results.items():
            args = tuple(sorted(expr.free_symbols, key=str))
            out.append(CFunction(f"{dname}.{rname}", f"nsg_{dname}_{rname}", expr, args))
    return tuple(out)


@dataclass(frozen=True)
class CVariant:
    """One structural variant of a rule's composition: the choices that select it and its C name."""

    rule: str
    composition: Composition
    choices: Mapping[str, object]
    name: str


def _all_choices() -> list[Choices]:
    return [
        Choices(sampled=sampled, r1_distance=distance, dilemma_zone=dilemma, r1_throttle_block=block)
        for sampled, distance, dilemma, block in itertools.product(
            (False, True), _CHOICE_VALUES["r1_distance"], (False, True), _CHOICE_VALUES["r1_throttle_block"]
        )
    ]


def _flipped(c: Choices, field: str) -> Choices:
    kw: dict[str, Any] = dataclasses.asdict(c)
    value = kw[field]
    if isinstance(value, bool):
        kw[field] = not value
    else:
        values = _CHOICE_VALUES[field]
        kw[field] = values[(values.index(value) + 1) % len(values)]
    return Choices(**kw)


def _key(comp: Composition) -> tuple[tuple[str, str], ...]:
    return tuple((st.name, sp.srepr(st.expr)) for st in comp.stages)


def _part(field: str, value: object) -> str:
    if isinstance(value, bool):
        return field.split("_")[0] if value else f"no{field.split('_')[0]}"
    return str(value)


def rule_variants(rule: str) -> tuple[CVariant, ...]:
    """The distinct compositions of ``rule`` over every :class:`Choices`, with the choices that matter.

    A choice *matters* for a rule when changing it alone changes the composition; each variant is
    named by the values of the choices that matter (``nsg_r1__paper_sampled``), or ``nsg_r1__only``
    when none does.
    """
    combos = _all_choices()
    keys = {c: _key(composition(rule, c)) for c in combos}
    matters = [f for f in CHOICE_FIELDS if any(keys[c] != keys[_flipped(c, f)] for c in combos)]
    seen: dict[tuple[object, ...], CVariant] = {}
    for c in combos:
        sel = tuple(getattr(c, f) for f in matters)
        if sel in seen:
            continue
        suffix = "_".join(_part(f, getattr(c, f)) for f in matters) or "only"
        seen[sel] = CVariant(
            rule, composition(rule, c), {f: getattr(c, f) for f in matters}, f"nsg_{rule.lower()}__{suffix}"
        )
    return tuple(seen.values())


def stage_fields(variants: Sequence[CVariant]) -> list[tuple[str, str, str]]:
    """(name, C type, comment) of the fields of ``nsg_<rule>_stages``: the union of the variants'
    stages, in first-seen order (a variant sets the stages it lacks to NAN, conditions to 0)."""
    out: dict[str, tuple[str, str, str]] = {}
    for v in variants:
        for st in v.composition.stages:
            if st.name not in out:
                ctype = "int" if st.condition else "double"
                unit = "" if st.condition else f" [{st.unit}]"
                out[st.name] = (st.name, ctype, f"{st.text}{unit}")
    return list(out.values())


def _inputs_c(comp: Composition) -> str:
    return ", ".join(f"double {q.name}" for q in comp.inputs)


def _variant_signature(v: CVariant) -> str:
    comp = v.composition
    return f"void {v.name}(const nsg_params *p, {_inputs_c(comp)}, nsg_{v.rule.lower()}_stages *out)"


def _variant_definition(v: CVariant, fields: Sequence[tuple[str, str, str]]) -> str:
    comp = v.composition
    lines = [_variant_signature(v), "{"]
    for q in comp.parameters():
        if q.param is None:  # pragma: no cover - Composition.parameters() only returns parameters
            raise TypeError(q.name)
        lines.append(f"    const double {q.name} = (double)p->{q.param};")
    own = {st.name for st in comp.stages}
    for name, ctype, _ in fields:
        if name not in own:
            lines.append(
                f"    out->{name} = {'0' if ctype == 'int' else 'NAN'}; /* not a stage of this variant */"
            )
    for st in comp.stages:
        ctype = "int" if st.condition else "double"
        lines.append(f"    const {ctype} {st.symbol} = {_ccode(st.expr, {})};")
        lines.append(f"    out->{st.name} = {st.symbol};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _condition(choices: Mapping[str, object]) -> str:
    parts = []
    for f, value in choices.items():
        if isinstance(value, bool):
            parts.append(f"p->{f}" if value else f"!p->{f}")
        else:
            parts.append(f"p->{f} == {choice_constant(f, str(value))}")
    return " && ".join(parts) or "1"


def _dispatcher(rule: str, variants: Sequence[CVariant]) -> tuple[str, str]:
    comp = variants[0].composition
    args = ", ".join(q.name for q in comp.inputs)
    sig = f"void nsg_{rule.lower()}(const nsg_params *p, {_inputs_c(comp)}, nsg_{rule.lower()}_stages *out)"
    body = [sig, "{"]
    for v in variants:
        body.append(f"    if ({_condition(v.choices)}) {{")
        body.append(f"        {v.name}(p, {args}, out);")
        body.append("        return;")
        body.append("    }")
    body.append(
        f"    {variants[-1].name}(p, {args}, out); /* unreachable: the variants cover every choice */"
    )
    body.append("}")
    return sig, "\n".join(body) + "\n"


def generate() -> dict[str, str]:
    """The generated files, by name: :data:`HEADER` and :data:`SOURCE`."""
    h: list[str] = [
        _BANNER,
        "#ifndef NSGUARD_LOWERED_H",
        "#define NSGUARD_LOWERED_H",
        "",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        "#ifndef M_SQRT2",
        "#define M_SQRT2 1.41421356237309504880",
        "#endif",
        "",
    ]
    for field, values in _CHOICE_VALUES.items():
        for i, value in enumerate(values):
            h.append(f"#define {choice_constant(field, value)} {i}")
    h += ["", "/* One resolved parameter profile (spec/params.toml; names and units as in Params). */"]
    h.append("typedef struct nsg_params {")
    for pf in PARAM_FIELDS:
        note = ""
        if pf.name in _CHOICE_VALUES:
            note = " /* " + ", ".join(choice_constant(pf.name, v) for v in _CHOICE_VALUES[pf.name]) + " */"
        elif pf.ctype == "int":
            kind = next(str(f.type) for f in dataclasses.fields(Params) if f.name == pf.name)
            note = " /* 0 or 1 */" if kind == "bool" else ""
        h.append(f"    {pf.ctype} {pf.name};{note}")
    h += [
        "} nsg_params;",
        "",
        "/* The fields of nsg_params by name, for readers of parameter files and protocol messages. */",
        "enum { NSG_PARAM_DOUBLE, NSG_PARAM_INT, NSG_PARAM_BOOL, NSG_PARAM_CHOICE };",
        "typedef struct nsg_param_field {",
        "    const char *name;",
        "    size_t offset; /* offsetof(nsg_params, name) */",
        "    int kind;      /* NSG_PARAM_DOUBLE ... NSG_PARAM_CHOICE (an int holding the value's index) */",
        "    const char *const *choices; /* NSG_PARAM_CHOICE: the values, NULL-terminated */",
        "} nsg_param_field;",
        f"#define NSG_N_PARAM_FIELDS {len(PARAM_FIELDS)}",
        "extern const nsg_param_field nsg_param_fields[NSG_N_PARAM_FIELDS];",
        "",
        "/* Derivation results (nsguard_ref/derivations), arguments by symbol name. */",
    ]
    c: list[str] = [_BANNER, "#include <stddef.h>", "", f'#include "{HEADER}"', ""]
    for field, values in _CHOICE_VALUES.items():
        names = ", ".join(f'"{v}"' for v in values)
        c.append(f"static const char *const {field}_choices[] = {{{names}, NULL}};")
    c.append("const nsg_param_field nsg_param_fields[NSG_N_PARAM_FIELDS] = {")
    kinds = {f.name: str(f.type) for f in dataclasses.fields(Params)}
    for pf in PARAM_FIELDS:
        if pf.name in _CHOICE_VALUES:
            kind, choices = "NSG_PARAM_CHOICE", f"{pf.name}_choices"
        else:
            kind = {"float": "NSG_PARAM_DOUBLE", "int": "NSG_PARAM_INT", "bool": "NSG_PARAM_BOOL"}[
                kinds[pf.name]
            ]
            choices = "NULL"
        c.append(f'    {{"{pf.name}", offsetof(nsg_params, {pf.name}), {kind}, {choices}}},')
    c += ["};", ""]
    for fn in derivation_functions():
        h.append(f"{fn.declaration()}; /* {fn.key} */")
        c.append(f"/* {fn.key} */")
        c.append(fn.definition())
    for rule in BUILDERS:
        variants = rule_variants(rule)
        fields = stage_fields(variants)
        comp = variants[0].composition
        h += ["", f"/* {rule}: bound {comp.bound!r} from ({', '.join(q.name for q in comp.inputs)}). */"]
        h.append(f"typedef struct nsg_{rule.lower()}_stages {{")
        for name, ctype, comment in fields:
            h.append(f"    {ctype} {name}; /* {comment} */")
        h.append(f"}} nsg_{rule.lower()}_stages;")
        for v in variants:
            h.append(f"{_variant_signature(v)};")
            c.append(f"/* {rule} under {dict(v.choices) or 'every profile'} */")
            c.append(_variant_definition(v, fields))
        sig, body = _dispatcher(rule, variants)
        h.append(f"{sig}; /* picks the variant from p's choices */")
        c.append(body)
    h += ["", "#endif /* NSGUARD_LOWERED_H */", ""]
    return {HEADER: "\n".join(h), SOURCE: "\n".join(c)}


def output_dir() -> Path:
    """Where the generated files live: ``spec/c`` (shipped with the package like the rest of spec)."""
    for folder in spec_dirs():
        if (folder / "c" / HEADER).exists():
            return folder / "c"
    return spec_dirs()[-1] / "c"


def write(out_dir: str | Path | None = None) -> list[Path]:
    """Write the generated files into ``out_dir`` (default :func:`output_dir`)."""
    return write_files(generate(), Path(out_dir) if out_dir is not None else output_dir())


def check_drift(directory: str | Path | None = None) -> list[str]:
    """Regenerate in memory and diff against ``directory``: the unified diff lines (empty: up to date)."""
    return drift(generate(), Path(directory) if directory is not None else output_dir(), REGENERATE, "C")

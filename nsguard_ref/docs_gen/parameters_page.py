"""``docs/parameters.md``: every parameter of every profile, with its unit, range and provenance."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from nsguard_ref.docs_gen.common import HEADER, cell
from nsguard_ref.params import PROFILES, load_params, parameter_info, parameter_names, spec_document

if TYPE_CHECKING:
    from nsguard_ref.docs_gen.sources import DocSources

__all__ = ["render_parameters"]


def _range_text(low: float | None, high: float | None, choices: Sequence[str], kind: str) -> str:
    if kind == "bool":
        return "true / false"
    if kind == "choice":
        return " / ".join(f"`{c}`" for c in choices)
    return f"[{low:g}, {high:g}]"


def _value_text(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f"`{v}`"
    return f"{v!r}" if isinstance(v, float) else str(v)


def render_parameters(src: DocSources) -> str:
    """The text of ``docs/parameters.md``."""
    info = parameter_info()
    doc = spec_document()
    lines = [
        HEADER,
        "",
        "# Parameters",
        "",
        "Every number the rules use, from `spec/params.toml` (the single source), per profile, with "
        "its unit, valid range (closed; a value outside it is refused when loaded) and provenance. "
        "A value that differs from the `paper` profile is marked **bold**. Override any of them with "
        "`--params FILE.toml`.",
        "",
    ]
    if src.params_override is not None:
        lines += [f"Generated with a parameter override: `{src.params_override!r}`.", ""]
    lines += ["| profile | description |", "|---|---|"]
    for prof in PROFILES:
        lines.append(f"| `{prof}` | {cell(doc['profile'][prof].get('description', ''))} |")
    lines.append("")
    base = load_params("paper", src.params_override)
    for prof in PROFILES:
        params = load_params(prof, src.params_override)
        lines += [f"## Profile `{prof}`", ""]
        inherit = doc["profile"][prof].get("inherit")
        if inherit:
            lines += [f"Inherits `{inherit}`.", ""]
        lines += [
            "| parameter | symbol | value | unit | valid range | meaning | provenance |",
            "|---|---|---|---|---|---|---|",
        ]
        for name in parameter_names():
            meta = info[name]
            value = getattr(params, name)
            text = _value_text(value)
            if prof != "paper" and value != getattr(base, name):
                text = f"**{text}**"
            sym = f"${meta.symbol}$" if meta.symbol else ""
            prov = params.provenance.get(name, meta.provenance)
            rng = _range_text(meta.low, meta.high, meta.choices, meta.kind)
            unit = "" if meta.unit == "1" else meta.unit
            lines.append(
                f"| `{name}` | {sym} | {text} | {unit} | {rng} | {cell(meta.description)} | {cell(prov)} |"
            )
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"

"""Generate the docs into a folder, check the checked-in ones against a regeneration, and write
them (removing figures nothing draws any more)."""

from __future__ import annotations

import difflib
import json
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nsguard_ref.docs_gen.architecture import render_architecture
from nsguard_ref.docs_gen.common import FIGURES, HEADER, PARTS, REGENERATE, DocsError
from nsguard_ref.docs_gen.derivations_page import DERIVATION_COVERS, render_derivations
from nsguard_ref.docs_gen.examples_page import (
    TIMELINES,
    read_examples_index,
    read_figure_meta,
    render_examples,
    timeline_figure,
)
from nsguard_ref.docs_gen.fidelity import fidelity_problems, render_fidelity
from nsguard_ref.docs_gen.obligation_links import composition_derivations, link_problems
from nsguard_ref.docs_gen.paper_equations import PAPER_EQUATIONS
from nsguard_ref.docs_gen.parameters_page import render_parameters
from nsguard_ref.docs_gen.proofs_page import render_proofs
from nsguard_ref.docs_gen.sources import DocSources
from nsguard_ref.paper_refs import PaperRef
from nsguard_ref.rules import RULES, Rule

__all__ = ["DocsCheck", "check", "declared_link_problems", "generate", "write"]


def generate(out: str | Path, sources: DocSources | None = None, parts: Sequence[str] = PARTS) -> list[Path]:
    """Write the generated docs into ``out`` and return the files written.

    Parameters
    ----------
    out
        The docs folder (created if needed).
    sources
        What to generate from (the shipped code by default).
    parts
        A subset of :data:`PARTS`.
    """
    src = sources if sources is not None else DocSources()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    unknown = set(parts) - set(PARTS)
    if unknown:
        raise DocsError(f"unknown docs part(s) {sorted(unknown)}; known: {', '.join(PARTS)}")
    written: list[Path] = []

    def put(name: str, text: str) -> None:
        path = folder / name
        path.write_text(text)
        written.append(path)

    if "derivations" in parts:
        put("derivations.md", render_derivations(src))
    if "parameters" in parts:
        put("parameters.md", render_parameters(src))
    if "proofs" in parts:
        put("proofs.md", render_proofs(src))
    if "fidelity" in parts:
        put("fidelity.md", render_fidelity(src))
    if "examples" in parts:
        put("examples.md", render_examples(src, folder))
        written += sorted(
            (folder / FIGURES) / f"{Path(e.file).stem}.svg" for e in read_examples_index(src.scenes_dir)
        )
        written += [folder / timeline_figure(trace, ep) for trace, ep, _ in TIMELINES]
    if "architecture" in parts:
        (folder / FIGURES).mkdir(exist_ok=True)
        path = folder / FIGURES / "architecture.svg"
        render_architecture(path)
        written.append(path)
    if "evaluation" in parts:
        written += _render_evaluation(src, folder)
    return written


def _render_evaluation(src: DocSources, folder: Path) -> list[Path]:
    """``evaluation.md`` and its figure from the recorded runs (:mod:`nsguard_ref.evaluation_doc`)."""
    from nsguard_ref import evaluation_doc as ev

    record = ev.load(src.evaluation_record)
    figure = folder / FIGURES / ev.FIGURE_NAME
    ev.draw(record, figure, REGENERATE)
    page = folder / "evaluation.md"
    page.write_text(ev.render(record, HEADER, ev.FIGURE_NAME))
    return [page, figure]


@dataclass(frozen=True)
class DocsCheck:
    """The result of :func:`check`.

    Attributes
    ----------
    ok
        Whether the checked-in docs match what the code generates.
    problems
        One line per differing, missing or stale file.
    diff
        A unified diff of every difference (figures: of their plotted data), ending with the
        command to run.
    notes
        Remarks that are not failures (e.g. figures compared by data only, matplotlib differs).
    """

    ok: bool
    problems: tuple[str, ...]
    diff: str
    notes: tuple[str, ...] = ()


def declared_link_problems(src: DocSources, rules: Sequence[Rule] = RULES) -> list[str]:
    """:func:`~nsguard_ref.docs_gen.obligation_links.link_problems` for the shipped rules, the
    catalogue (when importable), ``src``'s fidelity rows and derivations; the items a rule need
    not declare are the paper's equations and the derivations' items (:data:`DERIVATION_COVERS`)."""
    known = [PaperRef(f"Eq. {eq.number}") for eq in PAPER_EQUATIONS]
    known += [r for items in DERIVATION_COVERS.values() for r in items]
    return link_problems(
        rules,
        src.obligation_index(),
        src.fidelity,
        src.derivations,
        known,
        composition_derivations,
    )


def _float_close(a: Any, b: Any, rel: float = 1e-12) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or math.isclose(a, b, rel_tol=rel, abs_tol=rel)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_float_close(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_float_close(x, y, rel) for x, y in zip(a, b, strict=True))
    return bool(a == b)


def _diff(old: str, new: str, name: str) -> list[str]:
    return list(
        difflib.unified_diff(
            old.splitlines(keepends=True),
            new.splitlines(keepends=True),
            fromfile=f"{name} (checked in)",
            tofile=f"{name} (generated)",
        )
    )


def check(docs_dir: str | Path, sources: DocSources | None = None, parts: Sequence[str] = PARTS) -> DocsCheck:
    """Regenerate into a temporary folder and compare with ``docs_dir``.

    Markdown files must be byte-identical. Figures must plot the same data (compared with a
    relative tolerance of 1e-12 on every number), and must be byte-identical when both were drawn
    by the same matplotlib version. A figure in ``docs_dir/figures`` that the generator no longer
    produces is stale.
    """
    docs = Path(docs_dir)
    problems: list[str] = []
    notes: list[str] = []
    chunks: list[str] = []
    with tempfile.TemporaryDirectory(prefix="nsguard-docs-") as tmp:
        fresh = Path(tmp)
        files = generate(fresh, sources, parts)
        for path in files:
            rel = path.relative_to(fresh).as_posix()
            old = docs / rel
            if not old.is_file():
                problems.append(f"{rel}: missing")
                continue
            if path.suffix == ".svg":
                new_meta, old_meta = read_figure_meta(path), read_figure_meta(old)
                if new_meta is None:  # a figure without plotted data (the diagram): bytes decide
                    if path.read_bytes() != old.read_bytes():
                        problems.append(f"{rel}: differs")
                        chunks += _diff(old.read_text(), path.read_text(), rel)[:60]
                    continue
                if old_meta is None or not _float_close(new_meta.get("picture"), old_meta.get("picture")):
                    problems.append(f"{rel}: plots different data")
                    old_pic = None if old_meta is None else old_meta.get("picture")
                    old_txt = json.dumps(old_pic, indent=1, ensure_ascii=False) + "\n"
                    new_txt = json.dumps(new_meta["picture"], indent=1, ensure_ascii=False) + "\n"
                    chunks += _diff(old_txt, new_txt, rel)
                elif old_meta.get("matplotlib") == new_meta.get("matplotlib"):
                    if path.read_bytes() != old.read_bytes():
                        problems.append(f"{rel}: same data and matplotlib version, different drawing")
                        chunks += _diff(old.read_text(), path.read_text(), rel)[:60]
                else:
                    notes.append(
                        f"{rel}: drawn with matplotlib {old_meta.get('matplotlib')}, this is "
                        f"{new_meta.get('matplotlib')}; compared by plotted data only"
                    )
                continue
            if path.read_bytes() != old.read_bytes():
                problems.append(f"{rel}: differs")
                chunks += _diff(old.read_text(), path.read_text(), rel)
        if "examples" in parts and (docs / FIGURES).is_dir():
            produced = {p.relative_to(fresh).as_posix() for p in files}
            keep = {f"{FIGURES}/architecture.svg", f"{FIGURES}/evaluation.svg"}
            for stale in sorted((docs / FIGURES).glob("*.svg")):
                rel = stale.relative_to(docs).as_posix()
                if rel not in produced and rel not in keep:
                    problems.append(f"{rel}: stale (no example scene draws it any more)")
    if "fidelity" in parts:
        src = sources if sources is not None else DocSources()
        stale_refs = fidelity_problems(src.fidelity)
        problems += stale_refs
        if stale_refs:
            chunks.append("The fidelity table points at code or tests that do not exist (fix FIDELITY):\n")
            chunks += [f"  {s}\n" for s in stale_refs]
        broken = declared_link_problems(src)
        problems += broken
        if broken:
            chunks.append(
                "The declared links do not hold (fix the rule's links, the obligation's covers or "
                "the fidelity row):\n"
            )
            chunks += [f"  {s}\n" for s in broken]
    if problems:
        chunks.append(f"\nThe docs are out of date: run `{REGENERATE}` to regenerate them.\n")
    return DocsCheck(not problems, tuple(problems), "".join(chunks), tuple(notes))


def write(out: str | Path, sources: DocSources | None = None) -> list[Path]:
    """:func:`generate` into ``out``, then remove figures no example draws any more."""
    folder = Path(out)
    files = generate(folder, sources)
    produced = set(files)
    for svg in (folder / FIGURES).glob("*.svg"):
        if svg not in produced:
            svg.unlink()
    return files

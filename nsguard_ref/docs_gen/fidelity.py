"""The paper-fidelity table (``docs/fidelity.md``): the checks that every code reference
resolves and every test exists, and the page. The rows are data in
:mod:`nsguard_ref.docs_gen.fidelity_data`, of the type in :mod:`nsguard_ref.docs_gen.fidelity_row`."""

from __future__ import annotations

import ast
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from nsguard_ref.docs_gen.common import HEADER, DocsError, cell, code_cell, repo_root, resolve
from nsguard_ref.docs_gen.fidelity_row import FidelityRow

if TYPE_CHECKING:
    from nsguard_ref.docs_gen.sources import DocSources

__all__ = ["FidelityRow", "fidelity_problems", "has_test", "render_fidelity"]


def has_test(test_id: str, root: Path) -> bool:
    """Whether ``tests/<file>.py::<function>`` (or ``::<Class>::<method>``) is defined under ``root``.

    The test file is parsed (not imported), so a removed or renamed test is found missing.
    """
    file, _, rest = test_id.partition("::")
    path = root / file
    if not rest or not path.is_file():
        return False
    names = rest.split("::")
    body: list[ast.stmt] = ast.parse(path.read_text(), filename=str(path)).body
    for k, name in enumerate(names):
        found = next(
            (
                node
                for node in body
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef)
                and node.name == name
            ),
            None,
        )
        if found is None:
            return False
        if k < len(names) - 1:
            if not isinstance(found, ast.ClassDef):
                return False
            body = found.body
    return True


def fidelity_problems(rows: Sequence[FidelityRow], root: Path | None = None) -> list[str]:
    """Every empty cell, unresolvable code reference and missing test of the fidelity table.

    Parameters
    ----------
    rows
        The table (:data:`FIDELITY`).
    root
        The checkout whose ``tests/`` holds the test ids; without a ``tests/`` folder (an
        installed package) the test ids are not checked.
    """
    base = root if root is not None else repo_root()
    check_tests = (base / "tests").is_dir()
    out: list[str] = []
    for r in rows:
        where = f"fidelity row {r.group} / {r.item}"
        if not r.code:
            out.append(f"{where}: no code reference")
        if not r.tests:
            out.append(f"{where}: no test")
        for ref in r.code:
            try:
                resolve(ref)
            except DocsError as exc:
                out.append(f"{where}: {exc}")
        if check_tests:
            out.extend(f"{where}: test {t!r} not found" for t in r.tests if not has_test(t, base))
    return out


def render_fidelity(src: DocSources) -> str:
    """The text of ``docs/fidelity.md``."""
    index = src.obligation_index()
    lines = [
        HEADER,
        "",
        "# Paper fidelity",
        "",
        "Where each piece of the paper's §3 lives in the code and which tests hold it there: every "
        "equation, every line of Algorithm 1, every rule of Table 1 and every sub-step of R1. The "
        "table is `nsguard_ref.docs_gen.fidelity_data.FIDELITY`; `tests/test_docs.py` imports every "
        "code reference and finds every test, so a row that points at removed code fails the suite. "
        "Code references are `module:qualname`; the module's file is `module` with dots as slashes.",
        "",
    ]
    if index is None:
        lines += ["(The obligations column appears once `nsguard_ref.obligations` is installed.)", ""]
    groups = list(dict.fromkeys(r.group for r in src.fidelity))
    for grp in groups:
        lines += [f"## {grp}", ""]
        head = "| item | paper | code | tests |"
        sep = "|---|---|---|---|"
        if index is not None:
            head += " obligations |"
            sep += "---|"
        lines += [head, sep]
        for r in (r for r in src.fidelity if r.group == grp):
            row = f"| {cell(r.item)} | {cell(r.paper)} | {code_cell(r.code)} | {code_cell(r.tests)} |"
            if index is not None:
                obs = index.about(r.keys)
                row += f" {code_cell(obs) if obs else '—'} |"
            lines.append(row)
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"

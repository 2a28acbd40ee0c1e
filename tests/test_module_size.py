"""No module of the package grows past :data:`LIMIT` lines without saying why.

A module over the limit states its reason in its module docstring, on a line that starts with
``Size:`` (for example ``Size: one table of the paper's equations; split, it would be read in
two places``). Generated code (``nsguard_ref/generated/``) is exempt: it is written by
``nsguard-ref codegen``, never edited. docs/architecture.md ("Where do I change X") states the
convention."""

from __future__ import annotations

import ast
from collections.abc import Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "nsguard_ref"

LIMIT = 600
"""Lines a module may have without a ``Size:`` reason."""

MIN_REASON_WORDS = 5
"""A reason is a sentence, not a word."""

EXEMPT = ("generated",)
"""Folders of the package whose modules are not counted (written by a generator)."""

ALLOWED_FOR_NOW: dict[str, str] = {}
"""Modules allowed over the limit while they are split, by module path under nsguard_ref/ without
".py" (a package's modules match by their folder), each with why. Empty now: an entry is added only
for a split under way, and goes once its module is under the limit or states its reason (a stale
entry fails :func:`test_every_allowance_names_a_module_still_over_the_limit`)."""


def size_reason(source: str) -> str | None:
    """The reason a module's docstring gives for its size (the text after ``Size:``), or ``None``."""
    doc = ast.get_docstring(ast.parse(source))
    if doc is None:
        return None
    for line in doc.splitlines():
        text = line.strip()
        if text.startswith("Size:"):
            return text.removeprefix("Size:").strip()
    return None


def oversized(source: str, limit: int = LIMIT) -> str | None:
    """Why a module breaks the rule, or ``None`` when it keeps it."""
    n = len(source.splitlines())
    if n <= limit:
        return None
    reason = size_reason(source)
    if reason is None:
        return f"{n} lines and no 'Size:' line in its module docstring"
    if len(reason.split()) < MIN_REASON_WORDS:
        return f"{n} lines and a 'Size:' reason of fewer than {MIN_REASON_WORDS} words ({reason!r})"
    return None


def _allowed(rel: Path) -> bool:
    key = rel.with_suffix("").as_posix()
    return any(key == name or key.startswith(name + "/") for name in ALLOWED_FOR_NOW)


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.relative_to(PACKAGE).parts[0] not in EXEMPT)


def test_the_rule_flags_a_long_module_until_its_docstring_states_why() -> None:
    body = "x = 1\n" * 700
    assert oversized('"""A module."""\n' + body) == "701 lines and no 'Size:' line in its module docstring"
    assert "fewer than" in (oversized('"""A module.\n\nSize: big.\n"""\n' + body) or "")
    reason = '"""A module.\n\nSize: one table of constants, read as a whole by the docs.\n"""\n'
    assert oversized(reason + body) is None
    assert oversized('"""A short module."""\n' + "x = 1\n" * 10) is None
    assert oversized("x = 1\n" * 700) is not None  # no docstring at all


def test_the_walk_sees_the_package_and_skips_generated_code() -> None:
    rels = {p.relative_to(PACKAGE).as_posix() for p in _modules()}
    assert "guard.py" in rels and "obligations/catalogue/__init__.py" in rels
    assert not any(r.startswith("generated/") for r in rels)
    assert (PACKAGE / "generated").is_dir()


def test_no_module_is_over_the_limit_without_a_stated_reason() -> None:
    problems = []
    for path in _modules():
        rel = path.relative_to(PACKAGE)
        if _allowed(rel):
            continue
        problem = oversized(path.read_text(encoding="utf-8"))
        if problem is not None:
            problems.append(f"nsguard_ref/{rel.as_posix()}: {problem}")
    assert not problems, "split these, or state why in a 'Size:' line:\n  " + "\n  ".join(problems)


def stale_allowances(allowed: Mapping[str, str], package: Path = PACKAGE) -> list[str]:
    """The entries of ``allowed`` that allow nothing: no such module or package, or none of its
    modules over the limit without a reason any more."""
    stale = []
    for name in allowed:
        if (package / f"{name}.py").is_file():
            paths = [package / f"{name}.py"]
        elif (package / name).is_dir():
            paths = sorted((package / name).rglob("*.py"))
        else:
            stale.append(f"{name}: no such module or package")
            continue
        if not any(oversized(p.read_text(encoding="utf-8")) for p in paths):
            stale.append(f"{name}: no module over the limit without a reason (remove the entry)")
    return stale


def test_a_stale_allowance_is_found(tmp_path: Path) -> None:
    (tmp_path / "small.py").write_text('"""A short module."""\nx = 1\n', encoding="utf-8")
    (tmp_path / "big").mkdir()
    (tmp_path / "big" / "part.py").write_text('"""A part."""\n' + "x = 1\n" * 700, encoding="utf-8")
    allowed = {"small": "split", "big": "being split", "gone": "renamed"}
    assert stale_allowances(allowed, tmp_path) == [
        "small: no module over the limit without a reason (remove the entry)",
        "gone: no such module or package",
    ]


def test_every_allowance_names_a_module_still_over_the_limit() -> None:
    """An entry whose module was renamed away, or split under the limit, allows nothing; it is
    removed, not kept."""
    assert stale_allowances(ALLOWED_FOR_NOW) == []

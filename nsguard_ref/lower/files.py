"""The files a generator writes: writing them, their drift against a regeneration, and the digest
of the sources they were printed from. Standard library only (the runtime's staleness check
uses :func:`tree_sha256` without sympy)."""

from __future__ import annotations

import difflib
import hashlib
from collections.abc import Iterable, Mapping
from pathlib import Path

__all__ = ["drift", "tree_sha256", "write_files"]


def write_files(texts: Mapping[str, str], folder: Path) -> list[Path]:
    """Write each ``name -> text`` into ``folder`` (created); returns the paths."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, text in texts.items():
        path = folder / name
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written


def drift(texts: Mapping[str, str], folder: Path, regenerate: str, what: str) -> list[str]:
    """The unified diff of ``folder``'s files against the regenerated ``texts`` (empty: up to
    date), ending with a line naming the command that regenerates ``what``."""
    diff: list[str] = []
    for name, text in texts.items():
        old = folder / name
        before = old.read_text(encoding="utf-8").splitlines(keepends=True) if old.exists() else []
        after = text.splitlines(keepends=True)
        diff += difflib.unified_diff(before, after, str(old), f"{name} (regenerated)")
    if diff:
        diff.append(f"# generated {what} is out of date: run `{regenerate}`\n")
    return diff


def tree_sha256(root: Path, patterns: Iterable[str]) -> str | None:
    """SHA-256 over the files the glob ``patterns`` match under ``root`` (relative names and
    contents, in name order per pattern); ``None`` when they cannot be read (not on a file system)."""
    h = hashlib.sha256()
    try:
        for pattern in patterns:
            for path in sorted(root.glob(pattern)):
                h.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    except OSError:
        return None
    return h.hexdigest()

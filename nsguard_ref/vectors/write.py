"""Writing the vector files and the drift check (``nsguard-ref vectors --check``)."""

from __future__ import annotations

import difflib
import os
import shutil
import tempfile
from pathlib import Path

from nsguard_ref.vectors.generate import generate
from nsguard_ref.vectors.io import default_dir, is_generated, render


def write_vectors(out_dir: str | os.PathLike[str] | None = None) -> list[Path]:
    """Generate and write every vector file into ``out_dir``; return the paths written.

    Stale generated files (``*.json`` holding this ``format`` but no longer generated) are removed;
    other files (the README) are left alone.
    """
    out = Path(out_dir) if out_dir is not None else default_dir()
    out.mkdir(parents=True, exist_ok=True)
    files = generate()
    written = []
    for name, doc in files.items():
        path = out / name
        path.write_text(render(doc), encoding="utf-8")
        written.append(path)
    for stale in sorted(out.glob("*.json")):
        if stale.name not in files and is_generated(stale):
            stale.unlink()
    return written


def check_drift(directory: str | os.PathLike[str] | None = None, *, max_lines: int = 200) -> list[str]:
    """Regenerate into a temporary folder and compare with ``directory``.

    Returns
    -------
    list of str
        Empty when every file matches; otherwise a unified diff (at most ``max_lines`` lines per
        file) and a closing line naming the command that regenerates the files.
    """
    target = Path(directory) if directory is not None else default_dir()
    tmp = Path(tempfile.mkdtemp(prefix="nsguard-vectors-"))
    try:
        write_vectors(tmp)
        out: list[str] = []
        fresh = {p.name for p in tmp.glob("*.json")}
        present = {p.name for p in target.glob("*.json") if is_generated(p)} if target.is_dir() else set()
        for name in sorted(fresh | present):
            new = (tmp / name).read_text(encoding="utf-8").splitlines(keepends=True) if name in fresh else []
            old = (
                (target / name).read_text(encoding="utf-8").splitlines(keepends=True)
                if name in present
                else []
            )
            if new == old:
                continue
            diff = list(
                difflib.unified_diff(old, new, f"{target / name} (checked in)", f"{name} (regenerated)")
            )
            if len(diff) > max_lines:
                diff = [*diff[:max_lines], f"... ({len(diff) - max_lines} more diff lines)\n"]
            out.extend(line if line.endswith("\n") else line + "\n" for line in diff)
        if out:
            out.append(
                f"conformance vectors drifted: run `nsguard-ref vectors --out {target}` to regenerate\n"
            )
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

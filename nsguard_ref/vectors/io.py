"""The vector files' format: constants, rendering, reading, non-finite inputs."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from nsguard_ref._resources import spec_dirs
from nsguard_ref.jsonio import read_json_file

FORMAT: Final = "nsguard-ref/vectors/v1"
"""The ``format`` key of every vector file."""

GENERATED: Final = (
    "Generated from the reference implementation by `nsguard-ref vectors` (nsguard_ref/vectors/). "
    "Do not edit: regenerate."
)

CONFORMANCE_TOL: Final = 1e-12
"""Absolute tolerance suggested for commands, bounds and formula values (README)."""


_NONFINITE: Final = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


def set_path(obj: Any, path: Sequence[Any], value: Any) -> None:
    for key in path[:-1]:
        obj = obj[key]
    obj[path[-1]] = value


def apply_nonfinite(scene: dict[str, Any], nonfinite: Iterable[Mapping[str, Any]]) -> dict[str, Any]:
    """Put the IEEE values a case's ``nonfinite`` list describes into ``scene`` (in place).

    Each entry is ``{"path": ["ego", "speed_mps"], "value": "nan" | "inf" | "-inf"}``.
    """
    for entry in nonfinite:
        set_path(scene, entry["path"], _NONFINITE[entry["value"]])
    return scene


def _is_scalar(v: Any) -> bool:
    return v is None or isinstance(v, str | int | float | bool)


def _inline(v: Any) -> bool:
    if _is_scalar(v):
        return True
    if isinstance(v, list):
        return all(_is_scalar(x) or (isinstance(x, list) and all(map(_is_scalar, x))) for x in v)
    if isinstance(v, dict):
        return len(v) <= 8 and all(_is_scalar(x) for x in v.values())
    return False


def _dump(v: Any, indent: int) -> str:
    if _inline(v):
        return json.dumps(v, allow_nan=False, ensure_ascii=False)
    pad, inner = " " * indent, " " * (indent + 2)
    if isinstance(v, dict):
        items = [f"{inner}{json.dumps(k)}: {_dump(x, indent + 2)}" for k, x in v.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    items = [f"{inner}{_dump(x, indent + 2)}" for x in v]
    return "[\n" + ",\n".join(items) + f"\n{pad}]"


def render(doc: Mapping[str, Any]) -> str:
    """The file text of one vector document: JSON, short arrays and flat objects on one line."""
    return _dump(dict(doc), 0) + "\n"


def default_dir() -> Path:
    """``spec/vectors`` of the installed package or the checkout (the first that exists)."""
    for folder in spec_dirs():
        if (folder / "vectors").is_dir():
            return folder / "vectors"
    return spec_dirs()[-1] / "vectors"


def is_generated(path: Path) -> bool:
    try:
        head = path.read_text(encoding="utf-8")[:200]
    except OSError:
        return False
    return FORMAT in head


def load_vectors(directory: str | os.PathLike[str] | None = None) -> dict[str, dict[str, Any]]:
    """Read every vector file of ``directory`` (``spec/vectors`` by default), by file name."""
    folder = Path(directory) if directory is not None else default_dir()
    docs = {}
    for path in sorted(folder.glob("*.json")):
        doc = read_json_file(path)  # the one strict reader (duplicate keys, encoding, depth)
        if isinstance(doc, dict) and doc.get("format") == FORMAT:
            docs[path.name] = doc
    return docs

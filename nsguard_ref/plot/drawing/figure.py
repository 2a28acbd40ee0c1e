"""What every figure shares: resolution, matplotlib settings, colours, deterministic output.

Output is deterministic: no timestamp or software version in the file, fixed DPI, and a fixed
``svg.hashsalt`` for SVG, so the same picture gives the same bytes under one matplotlib version.
Nothing here imports matplotlib: :func:`save` and :func:`draw_caption` take its objects.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from nsguard_ref.errors import SceneError

__all__ = [
    "DPI",
    "RC",
    "RULE_COLOURS",
    "SVG_HASH_SALT",
    "ImageFormat",
    "draw_caption",
    "format_of",
    "save",
]

ImageFormat = Literal["png", "svg"]

SVG_HASH_SALT = "nsguard-ref"
"""Fixed ``svg.hashsalt``: SVG element ids depend only on the picture, not on a random salt."""

DPI = 100
"""Resolution of raster output, dots per inch (the figure is 7.0 x 7.8 in, so 700 x 780 px)."""

RULE_COLOURS: dict[str, str] = {
    "R1": "#7b3294",
    "R2": "#e08214",
    "R3": "#c51b7d",
    "R4": "#8c510a",
    "R5": "#01665e",
}
"""Each rule's colour, the same in every figure."""

RC: dict[str, Any] = {"svg.hashsalt": SVG_HASH_SALT, "svg.fonttype": "none", "font.size": 10.0}
"""matplotlib settings of every figure: fixed SVG ids, text kept as text."""


def format_of(path: Path, fmt: ImageFormat | None) -> ImageFormat:
    """The image format of ``path``: ``fmt`` if given, else from the suffix (``.png``, ``.svg``)."""
    if fmt is not None:
        return fmt
    suffix = path.suffix.lower().lstrip(".")
    if suffix == "png":
        return "png"
    if suffix == "svg":
        return "svg"
    raise SceneError("-o", str(path), "the figure must end in .png or .svg")


def draw_caption(
    fig: Any, caption: Sequence[str], x: float, y: float, width: int = 100, rows: int = 8
) -> None:
    """The caption lines, wrapped at ``width`` characters, at most ``rows`` lines, below ``(x, y)``."""
    lines_txt: list[str] = []
    for c in caption:
        lines_txt.extend(textwrap.wrap(c, width, subsequent_indent="    ") or [""])
    fig.text(x, y, "\n".join(lines_txt[:rows]), fontsize=8.5, va="top", ha="left", family="DejaVu Sans")


def save(fig: Any, out: Path, kind: ImageFormat, title: str, metadata: str = "") -> None:
    """Write ``fig`` deterministically: no date or software version; ``metadata`` as description."""
    if kind == "svg":
        meta: dict[str, Any] = {"Date": None, "Creator": None, "Title": title.replace("\n", " — ")}
        if metadata:
            meta["Description"] = metadata
        fig.savefig(out, format="svg", metadata=meta)
    else:
        meta = {"Software": None, "Title": title.replace("\n", " — ")}
        if metadata:
            meta["Description"] = metadata
        fig.savefig(out, format="png", dpi=DPI, metadata=meta)

"""The figures of a guard step and of an episode: picture models apart from their drawing.

Each figure is first a *model* — plain data saying what to draw, tested without looking at pixels
and compared by the docs' drift check — and then a drawing of that model with matplotlib:

============================================  =============================================
model (no matplotlib)                         drawing (:mod:`nsguard_ref.plot.drawing`)
============================================  =============================================
:mod:`nsguard_ref.plot.model` — the (u, s)    :mod:`~nsguard_ref.plot.drawing.plane`
plane: C, the constraint lines, x0 and x*
:mod:`nsguard_ref.plot.scene` — the           :mod:`~nsguard_ref.plot.drawing.scene` (with
bird's-eye scene as the rules saw it          the plane: the step figure)
:mod:`nsguard_ref.plot.timeline` — an         :mod:`~nsguard_ref.plot.drawing.timeline`
episode's decisions over its steps
============================================  =============================================

The model modules import nothing of the drawing (a test checks that importing them loads neither
matplotlib nor :mod:`nsguard_ref.plot.drawing`). This package re-exports the (u, s) model's API
and, on first use, the drawing names it has always offered (:func:`draw`, :func:`plot_file`,
:data:`DPI`, :data:`RC`, :func:`save`, …), so ``from nsguard_ref.plot import draw`` keeps working.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from nsguard_ref.plot.model import (
    ConstraintLine,
    ExactPoint,
    Picture,
    Point,
    decide,
    feasible_polygon,
    line_segment,
    load_scenes,
    picture,
)

if TYPE_CHECKING:
    from nsguard_ref.plot.drawing import (
        DPI,
        RC,
        SVG_HASH_SALT,
        ImageFormat,
        draw,
        draw_caption,
        plot_file,
        render_plane,
        save,
    )

__all__ = [
    "DPI",
    "RC",
    "SVG_HASH_SALT",
    "ConstraintLine",
    "ExactPoint",
    "ImageFormat",
    "Picture",
    "Point",
    "decide",
    "draw",
    "draw_caption",
    "feasible_polygon",
    "line_segment",
    "load_scenes",
    "picture",
    "plot_file",
    "render_plane",
    "save",
]

_DRAWING = frozenset(
    {"DPI", "RC", "SVG_HASH_SALT", "ImageFormat", "draw", "draw_caption", "plot_file", "render_plane", "save"}
)


def __getattr__(name: str) -> Any:
    """The drawing names, imported from :mod:`nsguard_ref.plot.drawing` when first asked for."""
    if name in _DRAWING:
        value = getattr(importlib.import_module("nsguard_ref.plot.drawing"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

"""The matplotlib side of the figures: each module draws one picture model of :mod:`nsguard_ref.plot`.

- :mod:`~nsguard_ref.plot.drawing.figure` — what every figure shares (DPI, settings, colours,
  deterministic output);
- :mod:`~nsguard_ref.plot.drawing.plane` — the (u, s) plane of a :class:`~nsguard_ref.plot.model.Picture`;
- :mod:`~nsguard_ref.plot.drawing.scene` — the bird's-eye panel of a
  :class:`~nsguard_ref.plot.scene.ScenePicture` and the step figure (both panels);
- :mod:`~nsguard_ref.plot.drawing.timeline` — an episode's :class:`~nsguard_ref.plot.timeline.Timeline`.

matplotlib itself is imported inside the drawing functions, so importing these modules is cheap.
"""

from nsguard_ref.plot.drawing.figure import (
    DPI,
    RC,
    RULE_COLOURS,
    SVG_HASH_SALT,
    ImageFormat,
    draw_caption,
    save,
)
from nsguard_ref.plot.drawing.plane import draw, plot_file, render_plane
from nsguard_ref.plot.drawing.scene import STEP_FIGSIZE_IN, draw_step, plot_step_file, render_scene
from nsguard_ref.plot.drawing.timeline import TIMELINE_FIGSIZE_IN, draw_timeline, render_timeline

__all__ = [
    "DPI",
    "RC",
    "RULE_COLOURS",
    "STEP_FIGSIZE_IN",
    "SVG_HASH_SALT",
    "TIMELINE_FIGSIZE_IN",
    "ImageFormat",
    "draw",
    "draw_caption",
    "draw_step",
    "draw_timeline",
    "plot_file",
    "plot_step_file",
    "render_plane",
    "render_scene",
    "render_timeline",
    "save",
]

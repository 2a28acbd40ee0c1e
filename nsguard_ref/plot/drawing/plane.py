"""Drawing of the (u, s) plane: :func:`draw` renders a :class:`~nsguard_ref.plot.model.Picture`.

The data come from :func:`nsguard_ref.plot.model.picture`; nothing here computes a rule quantity.
Each constraint label sits along its line where it is farthest from the other lines' crossings,
the two markers and the labels already placed (:func:`_label_anchor`). matplotlib is imported
inside the drawing functions, so importing this module stays cheap.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from nsguard_ref.constraints import TABLE, RulesTable
from nsguard_ref.guard import Guard
from nsguard_ref.plot.drawing.figure import DPI, RC, RULE_COLOURS, ImageFormat, draw_caption, format_of, save
from nsguard_ref.plot.model import Picture, Point, decide, load_scenes, picture

__all__ = ["draw", "plot_file", "render_plane"]

_PROPOSAL_COLOUR = "#1f5fbf"
_COMMAND_COLOUR = "#d62728"
_FEASIBLE_COLOUR = "#4daf4a"


def _on_box_edge(seg: tuple[Point, Point]) -> bool:
    (x0, y0), (x1, y1) = seg
    return (x0 == x1 and abs(x0) == 1.0) or (y0 == y1 and abs(y0) == 1.0)


_CHAR_WIDTH = 0.045
"""Approximate width of one label character in data units (9 pt text on the 2.36-unit axes)."""


def _oriented(seg: tuple[Point, Point]) -> tuple[Point, Point]:
    """The segment run left to right (or bottom to top when steep), so text reads upright."""
    (x0, y0), (x1, y1) = seg
    flat = abs(x1 - x0) >= abs(y1 - y0)
    if (flat and x1 < x0) or (not flat and y1 < y0):
        return (x1, y1), (x0, y0)
    return (x0, y0), (x1, y1)


def _label_anchor(
    seg: tuple[Point, Point], text_len: float, obstacles: Sequence[tuple[Point, float]]
) -> tuple[Point, float]:
    """Where along ``seg`` to centre a label of length ``text_len``, and its angle in degrees.

    ``obstacles`` are ``(point, half_extent)`` pairs to keep clear of: the crossings of the other
    drawn lines, the two markers and the labels already placed. Of the candidate centres that keep
    the label on the segment, the one farthest from every obstacle near the line is taken.
    """
    (x0, y0), (x1, y1) = _oriented(seg)
    length = math.hypot(x1 - x0, y1 - y0)
    angle = math.degrees(math.atan2(y1 - y0, x1 - x0))
    if length == 0.0:
        return (x0, y0), angle
    ex, ey = (x1 - x0) / length, (y1 - y0) / length
    half = min(text_len / 2.0 + 0.04, length / 2.0)
    best, best_score = 0.5 * length, -math.inf
    steps = 24
    for k in range(steps + 1):
        c = half + (length - 2 * half) * k / steps
        score = math.inf
        for (px, py), extent in obstacles:
            along = (px - x0) * ex + (py - y0) * ey
            across = abs(-(px - x0) * ey + (py - y0) * ex)
            if across < 0.12:
                score = min(score, abs(along - c) - half - extent)
        # prefer the middle among equally clear places
        score = min(score, 10.0) - 0.01 * abs(c - 0.5 * length)
        if score > best_score:
            best, best_score = c, score
    return (x0 + best * ex, y0 + best * ey), angle


def _crossing(a: tuple[Point, Point], b: tuple[Point, Point]) -> Point | None:
    """Where two segments cross (``None`` if parallel or apart)."""
    (x1, y1), (x2, y2) = a
    (x3, y3), (x4, y4) = b
    den = (x1 - x2) * (y3 - y4) - (y1 - y2) * (x3 - x4)
    if den == 0.0:
        return None
    t = ((x1 - x3) * (y3 - y4) - (y1 - y3) * (x3 - x4)) / den
    s = -((x1 - x2) * (y1 - y3) - (y1 - y2) * (x1 - x3)) / den
    if 0.0 <= t <= 1.0 and 0.0 <= s <= 1.0:
        return (x1 + t * (x2 - x1), y1 + t * (y2 - y1))
    return None


def draw(pic: Picture, path: str | Path, *, fmt: ImageFormat | None = None, metadata: str = "") -> Path:
    """Render ``pic`` to ``path`` (PNG or SVG, from the suffix unless ``fmt`` is given).

    Parameters
    ----------
    pic
        The picture (:func:`picture`).
    path
        Output file; its folder must exist.
    fmt
        ``"png"`` or ``"svg"``; by default from the suffix.
    metadata
        Text stored in the file's description field (SVG ``dc:description``, PNG ``Description``);
        the docs store the picture's data there for their drift check.

    Returns
    -------
    pathlib.Path
        The written file.
    """
    import matplotlib  # imported here so that importing nsguard_ref.plot stays cheap

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out = Path(path)
    kind = format_of(out, fmt)
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig = Figure(figsize=(7.0, 7.8), dpi=DPI)
        ax = fig.add_axes((0.11, 0.28, 0.84, 0.63))
        render_plane(ax, pic)
        ax.set_title(pic.title, fontsize=11)
        draw_caption(fig, pic.caption, 0.05, 0.10)
        save(fig, out, kind, pic.title, metadata)
    return out


def render_plane(ax: Any, pic: Picture) -> None:
    """Draw the (u, s) plane of ``pic`` on the matplotlib axes ``ax`` (no title, no caption)."""
    from matplotlib.patches import Polygon, Rectangle

    ax.set_xlim(-1.18, 1.18)
    ax.set_ylim(-1.18, 1.18)
    ax.set_aspect("equal")
    ax.set_xlabel("u = throttle − brake   (−1 full brake, +1 full throttle)")
    ax.set_ylabel("s = steer   (+ left, − right)")
    ax.axhline(0.0, color="#bbbbbb", lw=0.6, zorder=0)
    ax.axvline(0.0, color="#bbbbbb", lw=0.6, zorder=0)
    ax.add_patch(Rectangle((-1.0, -1.0), 2.0, 2.0, fill=False, ec="black", lw=1.2, zorder=1))
    ax.text(-0.98, 1.03, "U = [−1, 1]²", fontsize=9, va="bottom", ha="left")

    if len(pic.polygon) >= 3 and pic.area > 0:
        ax.add_patch(
            Polygon(
                list(pic.polygon),
                closed=True,
                fc=_FEASIBLE_COLOUR,
                ec=_FEASIBLE_COLOUR,
                alpha=0.35,
                lw=1.5,
                zorder=2,
                label="C (feasible set)",
            )
        )
    elif pic.polygon:
        xs_, ys_ = zip(*(pic.polygon + pic.polygon[:1]), strict=True)
        ax.plot(
            xs_,
            ys_,
            color=_FEASIBLE_COLOUR,
            lw=6.0,
            alpha=0.6,
            solid_capstyle="round",
            zorder=4,
            label="C (feasible set, degenerate)",
        )
    elif pic.status == "ok" or pic.bounds:
        ax.text(0.0, -1.12, "C is empty", ha="center", color=_FEASIBLE_COLOUR)

    drawn = [ln for ln in pic.lines if ln.segment is not None and ln.active]
    markers: list[tuple[Point, float]] = [(pic.command, 0.05)]
    if pic.proposal is not None:
        markers.append((pic.proposal, 0.05))
    placed: list[tuple[Point, float]] = []
    for ln in pic.lines:
        if ln.segment is None or (not ln.active and _on_box_edge(ln.segment)):
            continue
        colour = RULE_COLOURS.get(ln.rules[0], "#555555")
        # bold: binding; dashed: active; dotted and faint: inactive
        lw, ls, alpha = (2.8, "-", 1.0) if ln.binding else (1.6, "--", 0.9) if ln.active else (0.9, ":", 0.45)
        (a0, b0), (a1, b1) = ln.segment
        ax.plot([a0, a1], [b0, b1], color=colour, zorder=3, lw=lw, ls=ls, alpha=alpha)
        if not ln.active:
            continue
        seg = ln.segment
        crossings = [
            (pt, 0.03)
            for other in drawn
            if other is not ln and other.segment is not None
            for pt in [_crossing(seg, other.segment)]
            if pt is not None
        ]
        text_len = _CHAR_WIDTH * len(ln.label)
        (tx, ty), angle = _label_anchor(seg, text_len, crossings + markers + placed)
        placed.append(((tx, ty), text_len / 2.0))
        # Write the label on the infeasible side of the line, just off it: the text's "up"
        # direction is (-sin, cos) of its angle; extend along it if that points outwards.
        norm = math.hypot(*ln.normal)
        nu, ns = ln.normal[0] / norm, ln.normal[1] / norm
        up = (-math.sin(math.radians(angle)), math.cos(math.radians(angle)))
        outward = nu * up[0] + ns * up[1] >= 0.0
        tx += 0.025 * nu
        ty += 0.025 * ns
        ax.text(
            tx,
            ty,
            ln.label,
            color=colour,
            fontsize=9,
            rotation=angle,
            rotation_mode="anchor",
            ha="center",
            va="bottom" if outward else "top",
            fontweight="bold" if ln.binding else "normal",
            zorder=5,
            bbox={"fc": "white", "ec": "none", "alpha": 0.75, "pad": 0.5},
        )

    u1, s1 = pic.command
    if pic.proposal is not None:
        u0, s0 = pic.proposal
        ax.plot(
            [u0],
            [s0],
            marker="x",
            ms=12,
            mew=2.5,
            color=_PROPOSAL_COLOUR,
            ls="none",
            zorder=6,
            label=f"x₀ proposal ({u0:.2f}, {s0:.2f})".replace("-", "−"),
        )
        if pic.intervened and math.hypot(u1 - u0, s1 - s0) > 1e-3:
            ax.annotate(
                "",
                xy=(u1, s1),
                xytext=(u0, s0),
                zorder=6,
                arrowprops={
                    "arrowstyle": "-|>",
                    "color": "#333333",
                    "lw": 1.4,
                    "shrinkA": 6,
                    "shrinkB": 8,
                    "mutation_scale": 14,
                },
            )
    star_label = f"x* executed ({u1:.2f}, {s1:.2f})".replace("-", "−")
    if not pic.intervened:
        star_label += " = x₀, untouched"
    ax.plot(
        [u1],
        [s1],
        marker="*",
        ms=16,
        color=_COMMAND_COLOUR,
        mec="white",
        mew=0.8,
        ls="none",
        zorder=7,
        label=star_label,
    )
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, fontsize=9, frameon=False)


def plot_file(
    scene_path: str | Path,
    out: str | Path,
    *,
    profile: str = "paper",
    override: str | Path | Mapping[str, Any] | None = None,
    step: int | None = None,
    table: RulesTable = TABLE,
) -> Picture:
    """Guard the scene (or sequence) in ``scene_path`` and draw step ``step`` to ``out``.

    Returns the drawn :class:`Picture`.
    """
    guard = Guard(profile, override=override, table=table)
    scenes = load_scenes(scene_path)
    decision = decide(guard, scenes, step)
    name = Path(scene_path).name
    if len(scenes) > 1:
        k = len(scenes) - 1 if step is None else step % len(scenes)
        name += f" (step {k} of 0–{len(scenes) - 1})"
    pic = picture(decision, guard.table, name)
    draw(pic, out)
    return pic

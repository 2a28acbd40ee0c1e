r"""The (u, s) picture of one guard step, as in the paper's overview and qualitative-case figures.

The picture shows the command square :math:`U = [-1, 1]^2`, the feasible set
(paper Eq. 10)

.. math::

    C(o) = \{x \in U : D x \le g(o)\},

shaded, every row of :math:`D` drawn as its constraint line :math:`d_i^\top x = g_i` and labelled
with its rule, bound and value, the proposal :math:`x_0` (blue cross), the executed command
:math:`x^\star` (red star, paper Eq. 11) and an arrow between them; the title names the binding
rule(s) and a caption below the axes gives each active rule's reason.

Two layers, so that the geometry can be tested without looking at pixels:

- :func:`picture` turns a :class:`~nsguard_ref.guard.Decision` and the rules table into a
  :class:`Picture` — the exact polygon of :math:`C` (clipped in rational arithmetic from the rows
  of ``TABLE.D`` and ``TABLE.g(bounds)``, so any matrix :math:`D`, axis-aligned or coupled, draws
  right), the segment of each constraint line inside :math:`U`, the two commands, the binding
  rules and the caption;
- :func:`draw` renders a :class:`Picture` with matplotlib's non-interactive backends (no display
  needed). Output is deterministic: no timestamp or software version in the file, fixed DPI, and
  a fixed ``svg.hashsalt`` for SVG, so the same picture gives the same bytes under one matplotlib
  version.

Axes: :math:`u` (throttle − brake, positive = accelerate) horizontal, :math:`s` (steer, positive =
left) vertical, both dimensionless.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Literal

from nsguard_ref.constraints import TABLE, RulesTable
from nsguard_ref.errors import SceneError
from nsguard_ref.guard import Decision, Guard
from nsguard_ref.jsonio import read_json_file

__all__ = [
    "ConstraintLine",
    "Picture",
    "decide",
    "draw",
    "feasible_polygon",
    "line_segment",
    "load_scenes",
    "picture",
    "plot_file",
]

Point = tuple[float, float]
ExactPoint = tuple[Fraction, Fraction]
ImageFormat = Literal["png", "svg"]

SVG_HASH_SALT = "nsguard-ref"
"""Fixed ``svg.hashsalt``: SVG element ids depend only on the picture, not on a random salt."""

DPI = 100
"""Resolution of raster output, dots per inch (the figure is 7.0 x 7.8 in, so 700 x 780 px)."""

_BOX: tuple[ExactPoint, ...] = (
    (Fraction(-1), Fraction(-1)),
    (Fraction(1), Fraction(-1)),
    (Fraction(1), Fraction(1)),
    (Fraction(-1), Fraction(1)),
)
"""Corners of U, counter-clockwise."""

_RULE_COLOURS: dict[str, str] = {
    "R1": "#7b3294",
    "R2": "#e08214",
    "R3": "#c51b7d",
    "R4": "#8c510a",
    "R5": "#01665e",
}
_PROPOSAL_COLOUR = "#1f5fbf"
_COMMAND_COLOUR = "#d62728"
_FEASIBLE_COLOUR = "#4daf4a"


# ---------------------------------------------------------------------------------------------
# Geometry (exact)


def _exact(v: float | Fraction) -> Fraction:
    return v if isinstance(v, Fraction) else Fraction(v)


def _clip(polygon: list[ExactPoint], a: ExactPoint, b: Fraction) -> list[ExactPoint]:
    """Sutherland–Hodgman: the part of a convex polygon with ``a·x <= b``."""
    out: list[ExactPoint] = []
    n = len(polygon)
    for i in range(n):
        p, q = polygon[i], polygon[(i + 1) % n]
        fp = a[0] * p[0] + a[1] * p[1] - b
        fq = a[0] * q[0] + a[1] * q[1] - b
        if fp <= 0:
            out.append(p)
        if (fp < 0 < fq) or (fq < 0 < fp):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    deduped: list[ExactPoint] = []
    for pt in out:
        if not deduped or deduped[-1] != pt:
            deduped.append(pt)
    if len(deduped) > 1 and deduped[0] == deduped[-1]:
        deduped.pop()
    return deduped


def feasible_polygon(
    D: Sequence[Sequence[float]] | Any, g: Sequence[float | Fraction]
) -> tuple[ExactPoint, ...]:
    r"""Vertices of :math:`C = \{x \in U : D x \le g\}`, counter-clockwise, in exact rationals.

    The square :math:`U` is clipped by each half-plane :math:`d_i^\top x \le g_i` in turn
    (Sutherland–Hodgman), with every float taken as the exact dyadic rational it is, so a vertex
    is exactly the intersection of its two lines.

    Parameters
    ----------
    D
        ``m x 2`` constraint matrix (any real rows, e.g. ``TABLE.D``).
    g
        Right-hand sides, length ``m`` (e.g. ``TABLE.g(bounds)``).

    Returns
    -------
    tuple of (Fraction, Fraction)
        The vertices; empty when :math:`C = \emptyset`; one or two points when :math:`C` is a
        point or a segment (e.g. ``u <= -1``: only full brake is left).

    Examples
    --------
    Known answer: ``u <= 1/2`` and ``|s| <= 1/4`` leave the rectangle
    :math:`[-1, 1/2] \times [-1/4, 1/4]`:

    >>> [tuple(map(float, v)) for v in feasible_polygon([[1, 0], [0, 1], [0, -1]], [0.5, 0.25, 0.25])]
    [(-1.0, -0.25), (0.5, -0.25), (0.5, 0.25), (-1.0, 0.25)]
    """
    poly: list[ExactPoint] = list(_BOX)
    for row, gi in zip(D, g, strict=True):
        a = (_exact(float(row[0])), _exact(float(row[1])))
        if a[0] == 0 and a[1] == 0:
            if _exact(gi) < 0:
                return ()
            continue
        poly = _clip(poly, a, _exact(gi))
        if not poly:
            return ()
    return tuple(poly)


def line_segment(d: Sequence[float], g: float | Fraction) -> tuple[ExactPoint, ExactPoint] | None:
    r"""The part of the line :math:`d^\top x = g` inside :math:`U`, exactly.

    Parameters
    ----------
    d
        The row :math:`(d_u, d_s)` (not both zero).
    g
        Its right-hand side.

    Returns
    -------
    tuple of two points, or None
        The two ends (equal when the line only touches a corner); ``None`` when the line misses
        :math:`U` or ``d`` is zero.

    Examples
    --------
    Known answer: ``u + s = 1`` meets the square at (0, 1) and (1, 0).

    >>> [tuple(map(float, p)) for p in line_segment([1.0, 1.0], 1.0)]
    [(0.0, 1.0), (1.0, 0.0)]
    """
    a = (_exact(float(d[0])), _exact(float(d[1])))
    b = _exact(g)
    if a[0] == 0 and a[1] == 0:
        return None
    points: set[ExactPoint] = set()
    for i in range(4):
        p, q = _BOX[i], _BOX[(i + 1) % 4]
        fp = a[0] * p[0] + a[1] * p[1] - b
        fq = a[0] * q[0] + a[1] * q[1] - b
        if fp == 0:
            points.add(p)
        if fq == 0:
            points.add(q)
        if (fp < 0 < fq) or (fq < 0 < fp):
            t = fp / (fp - fq)
            points.add((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    if not points:
        return None
    # Order along the line's direction (-d_s, d_u), so the ends are the extreme points.
    ordered = sorted(points, key=lambda pt: -a[1] * pt[0] + a[0] * pt[1])
    return ordered[0], ordered[-1]


# ---------------------------------------------------------------------------------------------
# The picture (data)


@dataclass(frozen=True)
class ConstraintLine:
    """One drawn constraint line: one or more rows of the rules table with the same line.

    Attributes
    ----------
    rows
        Indices of the rules-table rows drawn by this line (rows with an identical
        :math:`d_i^\\top x = g_i` are merged).
    rules, bounds
        Their rules (``R1`` …) and bound names (``coll`` …).
    label
        The text drawn next to the line, e.g. ``"R1 coll: u ≤ −0.37"``.
    normal
        The row :math:`d_i = (d_u, d_s)` of ``D``.
    rhs
        :math:`g_i`.
    segment
        The line's ends inside :math:`U` (``None`` if it misses :math:`U`).
    active
        Whether any of its rules restricts this step (its bound is below 1).
    tight
        Whether :math:`d_i^\\top x^\\star = g_i` exactly.
    violated
        Whether the proposal breaks it, :math:`d_i^\\top x_0 > g_i` exactly.
    binding
        Tight, and one of its rules is in the decision's ``binding``.
    """

    rows: tuple[int, ...]
    rules: tuple[str, ...]
    bounds: tuple[str, ...]
    label: str
    normal: Point
    rhs: float
    segment: tuple[Point, Point] | None
    active: bool
    tight: bool
    violated: bool
    binding: bool


@dataclass(frozen=True)
class Picture:
    """Everything the (u, s) figure shows, as numbers (see :func:`picture`).

    Attributes
    ----------
    polygon
        Vertices of :math:`C`, counter-clockwise (floats of the exact vertices).
    polygon_exact
        The same vertices as exact rationals.
    lines
        The constraint lines, in rules-table order.
    proposal
        :math:`x_0 = (u_0, s_0)`, or ``None`` when the input could not be read.
    command
        :math:`x^\\star = (u^\\star, s^\\star)`.
    bounds
        The bound vector :math:`g_\\text{act}` by name (empty on a fail-safe without bounds).
    binding
        The binding rules.
    intervened
        Whether :math:`x^\\star \\ne x_0`.
    status
        The decision's status (``ok``, ``invalid_input``, ``projection_failed``).
    title
        The figure title (first line: what is shown; second: binding rules or status).
    caption
        One line per active rule's reason (or the fail-safe reason).
    """

    polygon: tuple[Point, ...]
    polygon_exact: tuple[ExactPoint, ...] = field(repr=False)
    lines: tuple[ConstraintLine, ...]
    proposal: Point | None
    command: Point
    bounds: Mapping[str, float]
    binding: tuple[str, ...]
    intervened: bool
    status: str
    title: str
    caption: tuple[str, ...]

    @property
    def area(self) -> Fraction:
        """Exact area of :math:`C` (shoelace formula on the exact vertices)."""
        pts = self.polygon_exact
        n = len(pts)
        twice = sum(
            (pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1] for i in range(n)),
            Fraction(0),
        )
        return abs(twice) / 2

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: what the docs' drift check compares (floats written with ``repr``)."""
        return {
            "title": self.title,
            "status": self.status,
            "polygon": [list(p) for p in self.polygon],
            "lines": [
                {
                    "rows": list(ln.rows),
                    "label": ln.label,
                    "normal": list(ln.normal),
                    "rhs": ln.rhs,
                    "segment": None if ln.segment is None else [list(p) for p in ln.segment],
                    "active": ln.active,
                    "tight": ln.tight,
                    "violated": ln.violated,
                    "binding": ln.binding,
                }
                for ln in self.lines
            ],
            "proposal": None if self.proposal is None else list(self.proposal),
            "command": list(self.command),
            "bounds": dict(self.bounds),
            "binding": list(self.binding),
            "intervened": self.intervened,
            "caption": list(self.caption),
        }


def _fmt(v: float) -> str:
    """A bound value for a label: 3 significant digits, with a true minus sign."""
    return f"{v:.3g}".replace("-", "−")


def _lhs_text(du: float, ds: float) -> str:
    """``d_u u + d_s s`` as text, u first: ``u``, ``−s``, ``u − 2·s``."""
    text = ""
    for c, var in ((du, "u"), (ds, "s")):
        if c == 0.0:
            continue
        mag = "" if abs(c) == 1.0 else f"{abs(c):g}·"
        if not text:
            text = f"{'−' if c < 0 else ''}{mag}{var}"
        else:
            text += f" {'−' if c < 0 else '+'} {mag}{var}"
    return text


def _point(p: ExactPoint) -> Point:
    return (float(p[0]), float(p[1]))


def picture(decision: Decision, table: RulesTable = TABLE, name: str = "") -> Picture:
    """The geometry of the (u, s) figure for one decision.

    Parameters
    ----------
    decision
        A guard decision (:meth:`~nsguard_ref.guard.Guard.step`).
    table
        The rules table the decision was made with (its ``D`` and ``g(bounds)``).
    name
        What the figure shows (e.g. the scene file's name), the title's first line.

    Returns
    -------
    Picture
        The polygon of :math:`C`, one :class:`ConstraintLine` per distinct row of ``D``, the
        commands, the binding rules, the title and the caption. A fail-safe decision on
        unreadable input has no bounds: then no rule was evaluated, the polygon is empty and no
        line is drawn.
    """
    bounds = dict(decision.bounds)
    have_bounds = bool(bounds) and all(r.bound in bounds for r in table.rows)
    command = (decision.command.u, decision.command.s)
    proposal = None if decision.proposal is None else (decision.proposal.u, decision.proposal.s)
    lines: list[ConstraintLine] = []
    polygon_exact: tuple[ExactPoint, ...] = ()
    if have_bounds:
        g = table.g(bounds)
        polygon_exact = feasible_polygon(table.D, g)
        xs = (Fraction(command[0]), Fraction(command[1]))
        if decision.certificate is not None:
            xs = decision.certificate.x_exact
        x0 = None if proposal is None else (Fraction(proposal[0]), Fraction(proposal[1]))
        groups: dict[tuple[Fraction, Fraction, Fraction], list[int]] = {}
        for i in range(len(table.rows)):
            key = (Fraction(float(table.D[i][0])), Fraction(float(table.D[i][1])), Fraction(g[i]))
            groups.setdefault(key, []).append(i)
        for (du, ds, gi), rows in groups.items():
            rules = tuple(dict.fromkeys(table.rows[i].rule for i in rows))
            bnames = tuple(dict.fromkeys(table.rows[i].bound for i in rows))
            active = any(
                (decision.outputs[r].active if r in decision.outputs else bounds[b] < 1.0)
                for r, b in zip(
                    (table.rows[i].rule for i in rows), (table.rows[i].bound for i in rows), strict=True
                )
            )
            tight = du * xs[0] + ds * xs[1] == gi
            violated = x0 is not None and du * x0[0] + ds * x0[1] > gi
            seg = line_segment((float(du), float(ds)), gi)
            names = ", ".join(dict.fromkeys(f"{table.rows[i].rule} {table.rows[i].bound}" for i in rows))
            label = f"{names}: {_lhs_text(float(du), float(ds))} ≤ {_fmt(float(gi))}"
            lines.append(
                ConstraintLine(
                    rows=tuple(rows),
                    rules=rules,
                    bounds=bnames,
                    label=label,
                    normal=(float(du), float(ds)),
                    rhs=float(gi),
                    segment=None if seg is None else (_point(seg[0]), _point(seg[1])),
                    active=active,
                    tight=tight,
                    violated=violated,
                    binding=tight and any(r in decision.binding for r in rules),
                )
            )
    if decision.status != "ok":
        second = f"fail-safe ({decision.status}): full brake"
    elif decision.binding:
        named = ", ".join(
            f"{r} ({'/'.join(dict.fromkeys(row.bound for row in table.rows if row.rule == r))})"
            for r in decision.binding
        )
        second = f"binding: {named}"
    elif decision.intervened:
        second = "moved onto U"
    else:
        second = "no intervention: x* = x0"
    title = f"{name}\n{second}" if name else second
    caption_lines = (
        list(decision.reasons.values())
        if decision.status == "ok"
        else [f"fail-safe: {decision.reason}"] + [v for k, v in decision.reasons.items() if k != "fail-safe"]
    )
    if bounds:
        caption_lines.append("g: " + ", ".join(f"{b} {_fmt(v)}" for b, v in bounds.items()))
    caption = tuple(caption_lines)
    return Picture(
        polygon=tuple(_point(p) for p in polygon_exact),
        polygon_exact=polygon_exact,
        lines=tuple(lines),
        proposal=proposal,
        command=command,
        bounds=bounds,
        binding=tuple(decision.binding),
        intervened=decision.intervened,
        status=decision.status,
        title=title,
        caption=caption,
    )


# ---------------------------------------------------------------------------------------------
# Scenes in, decision out


def load_scenes(path: str | Path) -> list[Any]:
    """Read a scene file: one scene object, or a JSON list of scenes (a sequence run in order).

    Raises
    ------
    SceneError
        If the file is not valid JSON, or is neither an object nor a non-empty list.
    OSError
        If the file cannot be read.
    """
    p = Path(path)
    raw = read_json_file(p)  # the one strict reader; its SceneError names the file
    if isinstance(raw, dict):
        return [raw]
    if isinstance(raw, list) and raw:
        return raw
    raise SceneError(str(p), type(raw).__name__, "expected a scene object or a non-empty list of scenes")


def decide(guard: Guard, scenes: Sequence[Any], step: int | None = None) -> Decision:
    """Run ``scenes`` through ``guard`` in order (threading its state) up to ``step``.

    Parameters
    ----------
    step
        Index of the step to return, 0-based; negative counts from the end; ``None`` = the last.

    Raises
    ------
    SceneError
        If ``step`` is out of range (``field`` is ``"--step"``).
    """
    n = len(scenes)
    k = n - 1 if step is None else step
    if k < 0:
        k += n
    if not 0 <= k < n:
        raise SceneError("--step", step, f"out of range for a sequence of {n} scene(s)")
    decisions = guard.run(list(scenes[: k + 1]))
    return decisions[k]


# ---------------------------------------------------------------------------------------------
# Drawing


def _format_of(path: Path, fmt: ImageFormat | None) -> ImageFormat:
    if fmt is not None:
        return fmt
    suffix = path.suffix.lower().lstrip(".")
    if suffix == "png":
        return "png"
    if suffix == "svg":
        return "svg"
    raise SceneError("-o", str(path), "the figure must end in .png or .svg")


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
    kind = _format_of(out, fmt)
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig = Figure(figsize=(7.0, 7.8), dpi=DPI)
        ax = fig.add_axes((0.11, 0.28, 0.84, 0.63))
        render_plane(ax, pic)
        ax.set_title(pic.title, fontsize=11)
        draw_caption(fig, pic.caption, 0.05, 0.10)
        save(fig, out, kind, pic.title, metadata)
    return out


RC: dict[str, Any] = {"svg.hashsalt": SVG_HASH_SALT, "svg.fonttype": "none", "font.size": 10.0}
"""matplotlib settings of every figure: fixed SVG ids, text kept as text."""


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
        colour = _RULE_COLOURS.get(ln.rules[0], "#555555")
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

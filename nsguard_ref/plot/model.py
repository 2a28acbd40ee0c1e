r"""The (u, s) picture of one guard step, as in the paper's overview and qualitative-case figures.

The picture shows the command square :math:`U = [-1, 1]^2`, the feasible set
(paper Eq. 10)

.. math::

    C(o) = \{x \in U : D x \le g(o)\},

shaded, every row of :math:`D` drawn as its constraint line :math:`d_i^\top x = g_i` and labelled
with its rule, bound and value, the proposal :math:`x_0` (blue cross), the executed command
:math:`x^\star` (red star, paper Eq. 11) and an arrow between them; the title names the binding
rule(s) and a caption below the axes gives each active rule's reason.

Two layers, so that the geometry can be tested without looking at pixels (this module is the
first; it imports no matplotlib):

- :func:`picture` turns a :class:`~nsguard_ref.guard.Decision` and the rules table into a
  :class:`Picture` — the exact polygon of :math:`C` (clipped in rational arithmetic from the rows
  of ``TABLE.D`` and ``TABLE.g(bounds)``, so any matrix :math:`D`, axis-aligned or coupled, draws
  right), the segment of each constraint line inside :math:`U`, the two commands, the binding
  rules and the caption;
- :func:`nsguard_ref.plot.drawing.plane.draw` renders a :class:`Picture` with matplotlib's
  non-interactive backends (no display needed). Output is deterministic: no timestamp or software
  version in the file, fixed DPI, and a fixed ``svg.hashsalt`` for SVG, so the same picture gives
  the same bytes under one matplotlib version.

Axes: :math:`u` (throttle − brake, positive = accelerate) horizontal, :math:`s` (steer, positive =
left) vertical, both dimensionless.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from nsguard_ref.constraints import TABLE, RulesTable
from nsguard_ref.errors import SceneError
from nsguard_ref.guard import Decision, Guard
from nsguard_ref.jsonio import read_json_file

__all__ = [
    "ConstraintLine",
    "ExactPoint",
    "Picture",
    "Point",
    "decide",
    "feasible_polygon",
    "line_segment",
    "load_scenes",
    "picture",
]

Point = tuple[float, float]
ExactPoint = tuple[Fraction, Fraction]

_BOX: tuple[ExactPoint, ...] = (
    (Fraction(-1), Fraction(-1)),
    (Fraction(1), Fraction(-1)),
    (Fraction(1), Fraction(1)),
    (Fraction(-1), Fraction(1)),
)
"""Corners of U, counter-clockwise."""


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

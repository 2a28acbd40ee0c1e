"""Drawing of an episode's :class:`~nsguard_ref.plot.timeline.Timeline`: four panels over its steps.

The data come from :func:`nsguard_ref.plot.timeline.timeline`; nothing here computes a rule
quantity. Output is deterministic like :func:`nsguard_ref.plot.drawing.plane.draw`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from nsguard_ref.plot.drawing.figure import DPI, RC, RULE_COLOURS, ImageFormat, format_of, save
from nsguard_ref.plot.timeline import Timeline

__all__ = ["TIMELINE_FIGSIZE_IN", "draw_timeline", "render_timeline"]

_BOUND_RULE = {"coll": "R1", "speed": "R2", "red": "R3", "ped": "R4", "lat": "R5"}
_TRACK_COLOURS = {"none": "#ffffff", "seen": "#d9c6e6", "confirmed": "#7b3294", "coasting": "#e0a3f0"}


def _spans(xs: Sequence[int]) -> list[tuple[float, float]]:
    """The stretch of the step axis each step holds: halfway to its neighbours (±0.5 at the ends)."""
    out = []
    for k, x in enumerate(xs):
        lo = x - 0.5 if k == 0 else (xs[k - 1] + x) / 2
        hi = x + 0.5 if k == len(xs) - 1 else (x + xs[k + 1]) / 2
        out.append((lo, hi))
    return out


def _held(spans: Sequence[tuple[float, float]], ys: Sequence[float]) -> tuple[list[float], list[float]]:
    """A per-step value as a staircase over each step's whole span (a one-step episode included)."""
    px: list[float] = []
    py: list[float] = []
    for (lo, hi), y in zip(spans, ys, strict=True):
        px += [lo, hi]
        py += [y, y]
    return px, py


def _bands(ax: Any, spans: Sequence[tuple[float, float]], colours: Sequence[str | None], **kw: Any) -> None:
    """One band per run of steps of the same colour (``None``: no band) — no seams between steps."""
    k = 0
    while k < len(colours):
        j = k
        while j + 1 < len(colours) and colours[j + 1] == colours[k]:
            j += 1
        if colours[k] is not None:
            ax.axvspan(spans[k][0], spans[j][1], color=colours[k], lw=0, **kw)
        k = j + 1


def render_timeline(axes: Sequence[Any], tl: Timeline, mark: int | None = None) -> None:
    """Draw ``tl`` on four axes sharing the step axis: u, s, speeds, R1's track state.

    ``mark`` is a step number to mark with a vertical line (e.g. a worst case of ``check``).
    Bounds and limits are held over each step's span; the step axis has integer ticks.
    """
    from matplotlib.ticker import MaxNLocator

    ax_u, ax_s, ax_v, ax_t = axes
    xs = list(tl.steps)
    spans = _spans(xs)

    # the binding rule as coloured bands behind the command panels
    def band(these: Sequence[str]) -> str | None:
        if not these:
            return None
        return "#000000" if these[0] == "fail-safe" else RULE_COLOURS.get(these[0], "#999999")

    u_bands = [band([r for r in rules if r != "R5"]) for rules in tl.binding]
    s_bands = [band([r for r in rules if r in ("R5", "fail-safe")]) for rules in tl.binding]
    _bands(ax_u, spans, u_bands, alpha=0.13, zorder=0)
    _bands(ax_s, spans, s_bands, alpha=0.13, zorder=0)
    for b in ("coll", "speed", "red", "ped"):
        ax_u.plot(*_held(spans, tl.bounds[b]), color=RULE_COLOURS[_BOUND_RULE[b]], lw=1.0, alpha=0.9,
                  label=f"g_{b} ({_BOUND_RULE[b]})")  # fmt: skip
    lat = tl.bounds["lat"]
    ax_s.plot(*_held(spans, lat), color=RULE_COLOURS["R5"], lw=1.0, label="±g_lat (R5)")
    ax_s.plot(*_held(spans, [-v for v in lat]), color=RULE_COLOURS["R5"], lw=1.0)
    for ax, i, name in ((ax_u, 0, "u"), (ax_s, 1, "s")):
        x0 = [math.nan if p is None else p[i] for p in tl.proposal]
        xstar = [p[i] for p in tl.command]
        ax.plot(xs, x0, color="#1f5fbf", ls="--", marker="x", ms=4, lw=1.0, label=f"{name}₀ proposal")
        ax.plot(xs, xstar, color="#d62728", marker="*", ms=6, lw=1.6, label=f"{name}* reference")
        if any(p is not None for p in tl.candidate):
            cand = [math.nan if p is None else p[i] for p in tl.candidate]
            ax.plot(xs, cand, color="black", marker="o", ms=3.5, ls="none", label=f"{name} candidate")
        ax.set_ylim(-1.08, 1.08)
        ax.set_ylabel(name)
        ax.axhline(0.0, color="#bbbbbb", lw=0.6, zorder=0)
        ax.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7.5, frameon=False)
    ax_v.plot(xs, tl.v_ego_mps, color="#1f5fbf", lw=1.6, marker=".", label="v_ego")
    ax_v.plot(*_held(spans, tl.v_allow_mps), color=RULE_COLOURS["R1"], lw=1.2, label="v_allow (R1)")
    ax_v.plot(*_held(spans, tl.v_limit_mps), color=RULE_COLOURS["R2"], lw=1.0, ls="--", label="limit (R2)")
    ax_v.set_ylabel("m/s")
    ax_v.legend(loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7.5, frameon=False)
    _bands(ax_t, spans, [_TRACK_COLOURS[state] for state in tl.track])
    for ax in axes:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    from matplotlib.patches import Patch

    ax_t.legend(
        handles=[Patch(color=c, label=s) for s, c in _TRACK_COLOURS.items() if s != "none"],
        loc="upper left",
        bbox_to_anchor=(1.005, 1.0),
        fontsize=7.5,
        frameon=False,
    )
    ax_t.set_yticks([])
    ax_t.set_ylabel("R1 track", rotation=0, ha="right", va="center")
    ax_t.set_xlabel("step (bands above: the binding rule, in its colour; black: fail-safe)")
    if mark is not None:
        for ax in axes:
            ax.axvline(mark, color="black", lw=1.0, ls=":", zorder=6)
    ax_u.set_title(tl.title, fontsize=10)


def draw_timeline(
    tl: Timeline,
    path: str | Path,
    *,
    fmt: ImageFormat | None = None,
    metadata: str = "",
    mark: int | None = None,
) -> Path:
    """The episode timeline to ``path`` (PNG or SVG); see :func:`render_timeline`."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out = Path(path)
    kind = format_of(out, fmt)
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig = Figure(figsize=TIMELINE_FIGSIZE_IN, dpi=DPI)
        heights = (0.27, 0.2, 0.2, 0.05)
        axes: list[Any] = []
        top = 0.93
        for h in heights:
            top -= h + 0.035
            axes.append(fig.add_axes((0.08, top + 0.035, 0.74, h), sharex=axes[0] if axes else None))
        render_timeline(axes, tl, mark)
        save(fig, out, kind, tl.title, metadata)
    return out


TIMELINE_FIGSIZE_IN = (11.0, 7.5)
"""Size of the timeline figure, inches."""

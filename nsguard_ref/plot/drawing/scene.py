"""Drawing of the bird's-eye panel and of the step figure (bird's-eye beside the (u, s) plane).

The data come from :func:`nsguard_ref.plot.scene.scene_picture` and
:func:`nsguard_ref.plot.model.picture`; nothing here computes a rule quantity. The panel is drawn with x
(forward) up and y (left) to the left, as seen from above the car. Distances a rule measured are
drawn beside the path, each in its rule's colour; the gate corridor is shaded around the path.

Output is deterministic like :func:`nsguard_ref.plot.drawing.plane.draw` (fixed SVG hash salt, no date).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from nsguard_ref.constraints import TABLE, RulesTable
from nsguard_ref.guard import Guard
from nsguard_ref.plot.drawing.figure import DPI, RC, RULE_COLOURS, ImageFormat, draw_caption, format_of, save
from nsguard_ref.plot.drawing.plane import render_plane
from nsguard_ref.plot.model import Picture, decide, load_scenes, picture
from nsguard_ref.plot.scene import Measure, ScenePicture, scene_picture

__all__ = ["STEP_FIGSIZE_IN", "draw_step", "plot_step_file", "render_scene"]

Point = tuple[float, float]

STEP_FIGSIZE_IN = (13.0, 7.8)
"""Size of the step figure, inches (1300 x 780 px at :data:`~nsguard_ref.plot.drawing.figure.DPI`)."""

_CLASS_COLOURS = {
    "vehicle": "#3b6fb6",
    "bicycle": "#2a9d8f",
    "pedestrian": "#8c510a",
    "static": "#6d6d6d",
    "unknown": "#9e9e9e",
}
_LIGHT_COLOURS = {"red": "#d7191c", "yellow": "#e6ab02", "green": "#1a9641", "none": "#777777"}
_CORRIDOR_FILL = "#efe3f6"
_EGO_FILL = "#cfe0f7"
# Lateral offset (m, to the right of the path) of each kind of measure, so they sit side by side.
_OFFSETS = {
    ("R1", "gap"): -1.2,
    ("R1", "d_safe"): -2.4,
    ("R3", "d"): -1.2,
    ("R3", "buffer"): -1.2,
    ("R4", "d"): -2.4,
}


def _offset(points: Sequence[Point], by_m: float) -> list[Point]:
    """The polyline moved ``by_m`` to its left (ego frame), along each vertex's mean normal."""
    if by_m == 0.0 or len(points) < 2:
        return list(points)
    out: list[Point] = []
    n = len(points)
    for i in range(n):
        a = points[max(i - 1, 0)]
        b = points[min(i + 1, n - 1)]
        dx, dy = b[0] - a[0], b[1] - a[1]
        length = math.hypot(dx, dy) or 1.0
        out.append((points[i][0] - by_m * dy / length, points[i][1] + by_m * dx / length))
    return out


def _xy(points: Sequence[Point]) -> tuple[list[float], list[float]]:
    """Screen coordinates of ego-frame points: (y, x), the axis inverted so +y is left."""
    return [p[1] for p in points], [p[0] for p in points]


def _measure(ax: Any, m: Measure, k: int) -> None:
    colour = RULE_COLOURS.get(m.rule, "#444444")
    pts = _offset(m.points, _OFFSETS.get((m.rule, m.kind), -4.8))
    sx, sy = _xy(pts)
    style = {
        "gap": ("-", 3.5, 0.55),
        "d_safe": ("-", 2.0, 0.95),
        "d": ("-", 2.0, 0.95),
        "buffer": (":", 2.0, 0.9),
    }
    ls, lw, alpha = style.get(m.kind, ("-", 2.0, 0.9))
    ax.plot(sx, sy, color=colour, ls=ls, lw=lw, alpha=alpha, solid_capstyle="butt", zorder=4)
    for px, py in (pts[0], pts[-1]):  # end bars
        ax.plot([py - 0.35, py + 0.35], [px, px], color=colour, lw=1.4, zorder=4)
    if len(pts) < 2:
        return
    if m.kind == "buffer":
        (bx, by) = pts[-1]
        ax.text(by - 0.5, (pts[0][0] + bx) / 2, m.label, color=colour, fontsize=6.5, ha="left", va="center")
        return
    # the label sits on the bar, along it, at its middle
    if len(pts) > 2:
        mid = len(pts) // 2
        (ax0, ay0), (ax1, ay1) = pts[mid - 1], pts[mid]
    else:
        (ax0, ay0), (ax1, ay1) = pts[0], pts[1]
    cx, cy = (ax0 + ax1) / 2, (ay0 + ay1) / 2
    angle = math.degrees(math.atan2(ax1 - ax0, -(ay1 - ay0)))  # screen direction of the bar
    if angle > 90.0:
        angle -= 180.0
    elif angle < -90.0:
        angle += 180.0
    ax.text(
        cy,
        cx,
        m.label,
        color=colour,
        fontsize=7.0,
        rotation=angle,
        rotation_mode="anchor",
        ha="center",
        va="center",
        zorder=8,
        bbox={"fc": "white", "ec": colour, "lw": 0.5, "alpha": 0.9, "pad": 0.6},
    )


def render_scene(ax: Any, sp: ScenePicture) -> None:
    """Draw the bird's-eye panel of ``sp`` on the matplotlib axes ``ax``."""
    from matplotlib.patches import Circle, FancyArrow, Polygon, Rectangle

    x_lo, x_hi, y_lo, y_hi = sp.extent
    # equal scale: widen whichever range is short for the axes' shape
    fig = ax.get_figure()
    box = ax.get_position()
    ratio = (box.width * fig.get_figwidth()) / (box.height * fig.get_figheight())
    if (y_hi - y_lo) < (x_hi - x_lo) * ratio:
        half = (x_hi - x_lo) * ratio / 2
        y_lo, y_hi = -half, half
    else:
        x_hi = x_lo + (y_hi - y_lo) / ratio
    ax.set_xlim(y_hi, y_lo)  # +y (left) on the left
    ax.set_ylim(x_lo, x_hi)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("y (m, + left)")
    ax.set_ylabel("x (m, forward)")
    ax.grid(True, color="#eeeeee", lw=0.6, zorder=0)
    ax.set_axisbelow(True)

    # R1's gate corridor: every point within corridor_m of the path (segments and round joints)
    if sp.path and sp.corridor_m is not None:
        w = sp.corridor_m
        for p, q in zip(sp.path, sp.path[1:], strict=False):
            length = math.hypot(q[0] - p[0], q[1] - p[1])
            if length > 0.0:
                nx, ny = -(q[1] - p[1]) / length * w, (q[0] - p[0]) / length * w
                quad = [
                    (p[0] + nx, p[1] + ny),
                    (q[0] + nx, q[1] + ny),
                    (q[0] - nx, q[1] - ny),
                    (p[0] - nx, p[1] - ny),
                ]
                ax.add_patch(
                    Polygon(list(zip(*_xy(quad), strict=True)), fc=_CORRIDOR_FILL, ec="none", zorder=1)
                )
        for p in sp.path:
            ax.add_patch(Circle((p[1], p[0]), w, fc=_CORRIDOR_FILL, ec="none", zorder=1))
        for side in (w, -w):
            sx, sy = _xy(_offset(sp.path, side))
            ax.plot(sx, sy, color=RULE_COLOURS["R1"], lw=0.7, ls="--", alpha=0.6, zorder=2)

    # planned waypoints, and the path R1 gated on
    if sp.waypoints:
        sx, sy = _xy(sp.waypoints)
        ax.plot(sx, sy, color="#555555", lw=0.9, ls=":", marker="o", ms=2.5, zorder=3)
    if sp.path:
        sx, sy = _xy(sp.path)
        ax.plot(sx, sy, color="#222222", lw=1.4, zorder=3)
        for arc, (px, py) in sp.ticks:
            ax.plot([py], [px], marker="_", ms=7, mew=1.2, color="#222222", zorder=3)
            if arc % (2 * 5.0) == 0.0:
                ax.text(
                    py + 0.45,
                    px,
                    f"{arc:g} m",
                    fontsize=6.5,
                    color="#444444",
                    va="center",
                    ha="right",
                    zorder=3,
                )

    # the ego
    ego = sp.ego
    ax.add_patch(
        Polygon(list(zip(*_xy(ego.outline), strict=True)), fc=_EGO_FILL, ec="#1f5fbf", lw=1.2, zorder=5)
    )
    for ax_x in (0.0, ego.wheelbase_m):
        ax.plot(
            [-ego.half_width_m * 0.8, ego.half_width_m * 0.8], [ax_x, ax_x], color="#1f5fbf", lw=1.0, zorder=5
        )
    ax.text(0.0, -ego.rear_m - 0.4, "ego", ha="center", va="top", fontsize=7.5, color="#1f5fbf", zorder=8)

    # pedestrian corridors of R4 at each pedestrian's t_reach
    for c in sp.pedestrian_corridors:
        colour = RULE_COLOURS["R4"]
        ax.add_patch(
            Rectangle(
                (-c.half_width_m, c.x_m - 0.6),
                2 * c.half_width_m,
                1.2,
                fc="none",
                ec=colour,
                hatch="////" if c.inside else "",
                lw=1.0,
                ls="-" if c.inside else "--",
                alpha=0.7,
                zorder=2,
            )
        )
        ax.text(
            -c.half_width_m - 0.2,
            c.x_m + 0.8,
            f"R4 corridor ±{c.half_width_m:.3g} m at t_reach {c.t_reach_s:.3g} s",
            color=colour,
            fontsize=7.0,
            ha="right",
            va="bottom",
            zorder=8,
        )

    # the stop line
    if sp.stop_line is not None:
        st = sp.stop_line
        colour = _LIGHT_COLOURS.get(st.state, "#777777")
        sx, sy = _xy(st.ends)
        ax.plot(sx, sy, color=colour, lw=3.5 if st.active else 2.0, ls="-" if st.active else "--", zorder=4)
        k = 0 if sx[0] < sx[1] else 1  # the end on the right (smaller y)
        ax.text(
            sx[k] - 0.3,
            sy[k],
            st.label,
            color=colour,
            fontsize=7.5,
            ha="left",
            va="center",
            zorder=8,
            bbox={"fc": "white", "ec": "none", "alpha": 0.8, "pad": 0.4},
        )

    # detections and radar returns
    dets = {o.index: o for o in sp.objects if o.kind == "detection"}
    for o in sp.objects:
        if o.kind == "detection":
            colour = _CLASS_COLOURS.get(o.label.split(" ")[0], "#777777")
            edge = RULE_COLOURS["R1"] if o.chosen else colour
            ax.add_patch(
                Rectangle(
                    (o.y_m - o.width_m / 2, o.x_m - o.length_m / 2),
                    o.width_m,
                    o.length_m,
                    fc=colour,
                    ec=edge,
                    alpha=0.85 if o.feeds else 0.35,
                    lw=2.6 if o.chosen else 1.0,
                    zorder=6,
                )
            )
            tx, ty = o.y_m + o.width_m / 2 + 0.4, o.x_m
        else:
            colour = RULE_COLOURS["R1"] if o.gated else "#8a8a8a"
            ax.plot(
                [o.y_m],
                [o.x_m],
                marker="D",
                ms=6 if o.chosen else 4.5,
                color=colour,
                mec="black" if o.chosen else colour,
                ls="none",
                zorder=7,
            )
            if o.fused_with is not None and o.fused_with in dets:
                d = dets[o.fused_with]
                ax.plot([o.y_m, d.y_m], [o.x_m, d.x_m], color=colour, lw=0.8, ls=":", zorder=7)
            tx, ty = o.y_m + 0.4, o.x_m - 1.1
        if o.velocity is not None and math.hypot(*o.velocity) > 0.05:
            vx, vy = o.velocity  # one second of travel
            ax.add_patch(
                FancyArrow(o.y_m, o.x_m, vy, vx, width=0.08, head_width=0.5, head_length=0.6,
                           length_includes_head=True, color=colour, zorder=7)
            )  # fmt: skip
        ax.text(
            tx,
            ty,
            o.label,
            fontsize=7.0,
            color="black" if o.feeds else "#666666",
            ha="right",
            va="center",
            fontweight="bold" if o.chosen else "normal",
            zorder=8,
            bbox={"fc": "white", "ec": "none", "alpha": 0.7, "pad": 0.3},
        )

    for k, m in enumerate(sp.measures):
        _measure(ax, m, k)

    speeds = sp.speeds
    parts = []
    if "v_ego_mps" in speeds:
        parts.append(f"v_ego {speeds['v_ego_mps']:.3g} m/s")
    if speeds.get("v_limit_mps") is not None:
        parts.append(f"R2 limit {speeds['v_limit_mps']:.3g} m/s ({speeds.get('limit_source')})")
    if "v_allow_mps" in speeds:
        parts.append(f"R1 obstacle: {speeds['obstacle']}, v_obs {speeds['v_obs_mps']:.2f} m/s")
        parts.append(f"R1 v_allow {speeds['v_allow_mps']:.3g} m/s; d_safe at v_ego, v_obs")
    if sp.path and sp.corridor_m is not None:
        kind = "ω_tight: bypass intent" if sp.corridor_tight else "ω_nominal"
        parts.append(f"R1 gate ±{sp.corridor_m:g} m around the path ({kind})")
    if parts:
        ax.text(
            0.02,
            0.02,
            "\n".join(parts),
            transform=ax.transAxes,
            fontsize=7.5,
            va="bottom",
            ha="left",
            zorder=9,
            bbox={"fc": "white", "ec": "#bbbbbb", "alpha": 0.9, "pad": 3.0},
        )
    if not sp.path and sp.notes:
        ax.text(0.5, 0.5, "\n".join(sp.notes), transform=ax.transAxes, ha="center", va="center", fontsize=8)
    ax.set_title(sp.title, fontsize=10)


def draw_step(
    pic: Picture,
    scene_pic: ScenePicture,
    path: str | Path,
    *,
    fmt: ImageFormat | None = None,
    metadata: str = "",
    candidate: Point | None = None,
) -> Path:
    """The step figure: the bird's-eye panel (left) beside the (u, s) plane (right), one caption.

    Parameters
    ----------
    pic, scene_pic
        The two pictures of one decision (:func:`nsguard_ref.plot.model.picture`,
        :func:`nsguard_ref.plot.scene.scene_picture`).
    path
        Output file, ``.png`` or ``.svg`` (or ``fmt``).
    metadata
        Stored as the file's description (the docs store both pictures' data there).
    candidate
        A candidate guard's executed command, drawn on the plane as a black circle (``check``'s
        report: the candidate against the reference x*).
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    out = Path(path)
    kind = format_of(out, fmt)
    w, h = STEP_FIGSIZE_IN
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig = Figure(figsize=(w, h), dpi=DPI)
        scene_ax = fig.add_axes((0.6 / w, 0.28, 5.4 / w, 0.63))
        render_scene(scene_ax, scene_pic)
        plane_ax = fig.add_axes(((w - 7.0 + 0.77) / w, 0.28, 5.88 / w, 0.63))
        render_plane(plane_ax, pic)
        if candidate is not None:
            plane_ax.plot(
                [candidate[0]],
                [candidate[1]],
                marker="o",
                ms=9,
                mfc="none",
                mec="black",
                mew=2.0,
                ls="none",
                zorder=8,
                label=f"candidate ({candidate[0]:.3g}, {candidate[1]:.3g})".replace("-", "−"),
            )
            plane_ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, fontsize=9, frameon=False)
        plane_ax.set_title("command plane (u, s)", fontsize=10)
        fig.suptitle(pic.title, fontsize=11, y=0.985)
        draw_caption(fig, pic.caption, 0.03, 0.10, width=190)
        save(fig, out, kind, pic.title, metadata)
    return out


def plot_step_file(
    scene_path: str | Path,
    out: str | Path,
    *,
    profile: str = "paper",
    override: str | Path | Mapping[str, Any] | None = None,
    step: int | None = None,
    table: RulesTable = TABLE,
) -> tuple[Picture, ScenePicture]:
    """Guard the scene (or sequence) in ``scene_path`` and draw step ``step``'s step figure to ``out``.

    Returns the two drawn pictures (the (u, s) plane, the bird's-eye panel).
    """
    guard = Guard(profile, override=override, table=table)
    scenes = load_scenes(scene_path)
    decision = decide(guard, scenes, step)
    name = Path(scene_path).name
    k = len(scenes) - 1 if step is None else step % len(scenes)
    if len(scenes) > 1:
        name += f" (step {k} of 0–{len(scenes) - 1})"
    pic = picture(decision, guard.table, name)
    spic = scene_picture(decision, scenes[k], guard.params)
    draw_step(pic, spic, out)
    return pic, spic

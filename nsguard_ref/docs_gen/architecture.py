"""``docs/figures/architecture.svg``: the data-flow diagram, drawn from :data:`ARCHITECTURE` (the
stages of DESIGN.md §2 and the modules that hold them) and :data:`ARCH_EDGES`."""

from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ARCHITECTURE", "ARCH_EDGES", "ArchNode", "module_present", "render_architecture"]


@dataclass(frozen=True)
class ArchNode:
    """A box of the architecture diagram.

    ``modules`` are importable module names (or ``spec/`` files); ``planned`` marks a stage whose
    module is not in this checkout yet — it is drawn dashed, and the test accepts it only while
    the module does not import.
    """

    key: str
    title: str
    modules: tuple[str, ...]
    xy: tuple[float, float]
    planned: bool = False


ARCHITECTURE: tuple[ArchNode, ...] = (
    ArchNode("spec", "spec/", ("spec/params.toml", "spec/rules.toml", "spec/scene.schema.json"), (0.0, 1.25)),
    ArchNode("derivations", "derivations (sympy)", ("nsguard_ref.derivations",), (2.0, 1.25)),
    ArchNode(
        "lower",
        "lowerings",
        (
            "nsguard_ref.lower.numeric",
            "nsguard_ref.lower.cvxpy",
            "nsguard_ref.lower.z3",
            "nsguard_ref.lower.latex",
        ),
        (4.0, 1.25),
    ),
    ArchNode(
        "bound",
        "bound to parameters",
        ("nsguard_ref.formulas", "nsguard_ref.params", "nsguard_ref.constraints"),
        (6.0, 1.25),
    ),
    ArchNode("scene", "scene (read)", ("nsguard_ref.scene", "nsguard_ref.geometry"), (8.0, 2.6)),
    ArchNode("rules", "rules R1–R5 (reason)", ("nsguard_ref.rules",), (8.0, 1.25)),
    ArchNode("guard", "guard (restrict)", ("nsguard_ref.guard", "nsguard_ref.projection"), (10.0, 1.25)),
    ArchNode(
        "oracle",
        "oracle / fast guard",
        (
            "nsguard_ref.oracle.engines",
            "nsguard_ref.oracle.classify",
            "nsguard_ref.vectors",
            "nsguard_ref.fast",
        ),
        (12.0, 2.6),
    ),
    ArchNode(
        "docs",
        "docs and figures",
        ("nsguard_ref.docs_gen", "nsguard_ref.plot", "nsguard_ref.plot.drawing"),
        (12.0, 1.25),
    ),
    ArchNode("proofs", "proof obligations", ("nsguard_ref.obligations",), (12.0, -0.4)),
)
"""The stages of DESIGN.md §2's data flow, with the modules that hold them."""

ARCH_EDGES: tuple[tuple[str, str, float], ...] = (
    ("spec", "derivations", 0.0),
    ("derivations", "lower", 0.0),
    ("lower", "bound", 0.0),
    ("spec", "bound", 0.15),
    ("bound", "rules", 0.0),
    ("scene", "rules", 0.0),
    ("rules", "guard", 0.0),
    ("guard", "oracle", 0.0),
    ("guard", "docs", 0.0),
    ("lower", "proofs", 0.0),
    ("proofs", "docs", 0.0),
    ("derivations", "docs", 0.16),
)
"""Arrows ``(from, to, curvature)``; a curved arrow runs under the row, between box bottoms."""


def module_present(name: str) -> bool:
    """Whether an architecture module (or ``spec/`` file) exists in this installation."""
    if name.startswith("spec/"):
        from nsguard_ref._resources import spec_path

        try:
            spec_path(name.removeprefix("spec/"))
        except FileNotFoundError:
            return False
        return True
    try:
        importlib.import_module(name)
    except ImportError:
        return False
    return True


def render_architecture(out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyArrowPatch, FancyBboxPatch

    from nsguard_ref.plot.drawing.figure import SVG_HASH_SALT

    w, h = 1.7, 1.0
    with matplotlib.rc_context({"svg.hashsalt": SVG_HASH_SALT, "svg.fonttype": "none"}):
        fig = Figure(figsize=(13.0, 4.4))
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
        ax.set_xlim(-1.0, 13.0)
        ax.set_ylim(-1.1, 3.3)
        ax.set_aspect("equal")
        ax.axis("off")
        pos = {n.key: n.xy for n in ARCHITECTURE}
        for n in ARCHITECTURE:
            present = all(module_present(m) for m in n.modules)
            x, y = n.xy
            ax.add_patch(
                FancyBboxPatch(
                    (x - w / 2, y - h / 2),
                    w,
                    h,
                    boxstyle="round,pad=0.02,rounding_size=0.1",
                    fc="#eef5ee" if present else "#f7f7f7",
                    ec="#333333" if present else "#999999",
                    ls="-" if present else "--",
                    lw=1.2,
                    zorder=2,
                )
            )
            ax.text(
                x,
                y + h / 2 - 0.1,
                n.title,
                ha="center",
                va="top",
                fontsize=9.5,
                fontweight="bold",
                color="black" if present else "#777777",
                zorder=3,
            )
            body = "\n".join(m.removeprefix("nsguard_ref.") for m in n.modules)
            if not present:
                body += "\n(planned)"
            ax.text(
                x,
                y + h / 2 - 0.36,
                body,
                ha="center",
                va="top",
                fontsize=7.2,
                family="monospace",
                color="#333333" if present else "#888888",
                zorder=3,
            )
        for a, b, rad in ARCH_EDGES:
            (xa, ya), (xb, yb) = pos[a], pos[b]
            dx, dy = xb - xa, yb - ya
            if rad:  # from the bottom of one box to the bottom of the other, arcing below
                start, end = (xa, ya - h / 2), (xb, yb - h / 2)
            elif a == "lower" and b == "proofs":  # from the bottom, under the row
                start, end = (xa, ya - h / 2), (xb - w / 2, yb)
            else:  # leave and enter each box through the side facing the other box
                sa = min(w / 2 / abs(dx) if dx else math.inf, h / 2 / abs(dy) if dy else math.inf)
                start, end = (xa + dx * sa, ya + dy * sa), (xb - dx * sa, yb - dy * sa)
            ax.add_patch(
                FancyArrowPatch(
                    start,
                    end,
                    arrowstyle="-|>",
                    connectionstyle=f"arc3,rad={rad}",
                    mutation_scale=14,
                    lw=1.2,
                    color="#555555",
                    shrinkA=3,
                    shrinkB=3,
                    zorder=1,
                )
            )
        if out.suffix == ".png":  # a raster preview (not part of the docs)
            fig.savefig(out, format="png", dpi=100, metadata={"Software": None})
        else:
            fig.savefig(
                out, format="svg", metadata={"Date": None, "Creator": None, "Title": "nsguard-ref data flow"}
            )

"""``figures/evaluation.svg`` from the page's record: the plotted numbers (:func:`picture`) and
the two-panel drawing (:func:`draw`)."""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def picture(record: Mapping[str, Any]) -> dict[str, Any]:
    """The numbers :func:`draw` plots: per run, per arm, the collision rate and harmonic mean with CIs."""
    out = []
    for r in record["runs"]:
        row: dict[str, Any] = {"run": r["key"]}
        for arm in ("unguarded", "guarded"):
            a = r[arm]
            row[arm] = {
                "collision_rate": [a["collision_rate"], *a["collision_rate_ci"]],
                "harmonic_mean": [a["harmonic_mean"], *a["harmonic_mean_ci"]],
            }
        out.append(row)
    return {"runs": out}


def draw(record: Mapping[str, Any], out: Path, generator: str) -> None:
    """``figures/evaluation.svg``: two panels (collision rate, harmonic mean) by split, both arms.

    The plotted numbers are stored in the SVG's description (``picture``), as for every figure the
    docs drift check compares.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nsguard_ref.plot.drawing.figure import RC, save

    pic = picture(record)
    runs = pic["runs"]
    labels = [r["run"].replace("/", "\n") for r in runs]
    meta = json.dumps(
        {"generator": generator, "matplotlib": matplotlib.__version__, "picture": pic}, sort_keys=True
    )
    colours = {"unguarded": "#c0504d", "guarded": "#4f81bd"}
    width = 0.38
    with matplotlib.rc_context(RC):  # type: ignore[arg-type]
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
        for ax, metric, title in (
            (axes[0], "collision_rate", "collision episodes (rate, 95% Wilson)"),
            (axes[1], "harmonic_mean", "harmonic mean of DS and SR (95% bootstrap)"),
        ):
            for k, arm in enumerate(("unguarded", "guarded")):
                xs = [i + (k - 0.5) * width for i in range(len(runs))]
                vals = [r[arm][metric][0] for r in runs]
                lo = [max(0.0, r[arm][metric][0] - r[arm][metric][1]) for r in runs]
                hi = [max(0.0, r[arm][metric][2] - r[arm][metric][0]) for r in runs]
                ax.bar(xs, vals, width, yerr=[lo, hi], capsize=3, label=arm, color=colours[arm])
            ax.set_xticks(range(len(runs)))
            ax.set_xticklabels(labels, fontsize=7)
            top = max([1e-9] + [r[a][metric][2] for r in runs for a in ("unguarded", "guarded")])
            ax.set_ylim(0.0, 1.05 if metric == "harmonic_mean" else min(1.05, top + 0.1))
            ax.set_title(title, fontsize=10)
            ax.grid(axis="y", alpha=0.3)
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        out.parent.mkdir(parents=True, exist_ok=True)
        save(fig, out, "svg", "closed-loop evaluation", meta)
        plt.close(fig)

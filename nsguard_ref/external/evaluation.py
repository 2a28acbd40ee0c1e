"""The benchmark summary of a closed-loop run: each arm's metrics with intervals, and the pairing.

:func:`benchmark_summary` turns the :class:`~nsguard_ref.external.report.EpisodeResult` list of a
run into the JSON summary ``nsguard-ref sim`` prints and records (metrics defined in
:mod:`~nsguard_ref.external.metrics`); :func:`benchmark_table` prints it as Markdown.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from nsguard_ref.external.metrics import aggregate, paired
from nsguard_ref.external.report import VARIANTS, EpisodeResult


def benchmark_summary(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """``{variant: aggregate}`` per arm that ran, plus ``"by_scenario"`` and (both arms) ``"paired"``."""
    rows = [r.to_dict() for r in results]
    out: dict[str, Any] = {}
    for v in VARIANTS:
        arm = [r for r in rows if r["variant"] == v]
        if arm:
            out[v] = aggregate(arm)
    by: dict[str, dict[str, Any]] = {}
    for scn in sorted({r["scenario"] for r in rows}):
        for v in VARIANTS:
            arm = [r for r in rows if r["variant"] == v and r["scenario"] == scn]
            if arm:
                by.setdefault(scn, {})[v] = aggregate(arm)
    out["by_scenario"] = by
    if all(v in out for v in VARIANTS):
        out["paired"] = paired(
            [r for r in rows if r["variant"] == "unguarded"], [r for r in rows if r["variant"] == "guarded"]
        )
    return out


def _ci(x: float, ci: Sequence[float], pct: bool = True) -> str:
    f = 100.0 if pct else 1.0
    return f"{x * f:.1f} [{ci[0] * f:.1f}, {ci[1] * f:.1f}]"


_ROWS: tuple[tuple[str, str, bool], ...] = (
    ("driving_score", "driving score (%)", True),
    ("success_rate", "success rate (%)", True),
    ("harmonic_mean", "harmonic mean (%)", True),
    ("route_completion", "route completion (%)", True),
    ("collision_rate", "episodes with a collision (%)", True),
)


def benchmark_table(summary: Mapping[str, Any]) -> str:
    """The arms side by side (Markdown): each metric with its 95% interval, then per-km rates."""
    arms = [v for v in VARIANTS if v in summary]
    lines = ["| metric | " + " | ".join(arms) + " |", "|---|" + "---:|" * len(arms)]
    lines.append("| episodes | " + " | ".join(str(summary[v]["episodes"]) for v in arms) + " |")
    for key, label, pct in _ROWS:
        cells = [_ci(summary[v][key], summary[v][key + "_ci"], pct) for v in arms]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    kinds = list(summary[arms[0]]["infractions_per_km"])
    for k in kinds:
        cells = [
            _ci(summary[v]["infractions_per_km"][k], summary[v]["infractions_per_km_ci"][k], False)
            for v in arms
        ]
        lines.append(f"| {k.replace('_', ' ')} per km | " + " | ".join(cells) + " |")
    lines.append(
        "| TTC < 1 s near misses | " + " | ".join(str(summary[v]["near_misses_ttc1"]) for v in arms) + " |"
    )
    lines.append(
        "| overrides per minute | " + " | ".join(f"{summary[v]['override_per_min']:.2f}" for v in arms) + " |"
    )
    lines.append(
        "| mean episode time (s) | " + " | ".join(f"{summary[v]['mean_time_s']:.1f}" for v in arms) + " |"
    )
    if "paired" in summary:
        p = summary["paired"]
        red = p["collision_reduction"]
        cost = p["time_cost_completed"]
        lines.append("")
        lines.append(
            f"Paired on {p['pairs']} (seed, episode) pairs: driving score guarded − unguarded "
            f"{_ci(p['driving_score_diff'], p['driving_score_diff_ci'])} points; collision episodes "
            f"{p['collision_episodes']['unguarded']} → {p['collision_episodes']['guarded']}"
            + (f" ({red * 100:.0f}% fewer)" if red is not None else "")
            + (f"; time cost on pairs both succeeded {cost * 100:+.1f}%" if cost is not None else "")
            + "."
        )
    return "\n".join(lines)

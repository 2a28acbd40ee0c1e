"""Closed-loop results: one record per episode, the guarded-vs-unguarded table and its plot.

Both simulators (:mod:`~nsguard_ref.external.sumo`, :mod:`~nsguard_ref.external.highway`) fill
:class:`EpisodeResult`; :func:`summarize` aggregates them per variant (``unguarded`` / ``guarded``),
:func:`markdown_table` prints the analogue of the paper's Table 2 (safety gained, progress paid) and
:func:`plot` the analogue of its Figure 4 (per-infraction bars).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from nsguard_ref.external.metrics import INFRACTION_KINDS, driving_score, success

RULE_NAMES: tuple[str, ...] = ("R1", "R2", "R3", "R4", "R5")
"""The rules whose interventions are counted (binding at the executed command)."""

VARIANTS: tuple[str, ...] = ("unguarded", "guarded")

COUNTED: tuple[str, ...] = (
    "collisions",
    "vehicle_collisions",
    "pedestrian_collisions",
    "red_light_violations",
    "pedestrian_conflicts",
    "off_road",
)
"""Per-episode event counts that are summed in the summary."""


@dataclass
class EpisodeResult:
    """What happened in one closed-loop episode.

    Attributes
    ----------
    simulator, scenario
        ``"sumo"`` / ``"highway"`` and the scenario kind (``"red_light"``, ``"merge"``, ...).
    episode, seed
        Episode index and the run's base seed (the scenario is drawn from both).
    guarded
        Whether the guard filtered the nominal policy's command.
    collisions
        Distinct collision partners of the ego (the simulator's own detection), of which
        ``vehicle_collisions`` with vehicles and ``pedestrian_collisions`` with persons (the rest
        are with static objects: layout collisions). The episode ends at the first.
    red_light_violations
        Stop lines crossed on red.
    pedestrian_conflicts
        Distinct pedestrians the moving ego came within the conflict distance of.
    off_road
        1 when the ego left the road (highway-env's ``on_road`` turned false), else 0.
    completed
        The ego reached the end of its route (SUMO, merge, intersection) or survived the episode
        duration (highway) without a collision.
    route_completion
        Fraction of the route (or of the duration) covered, in [0, 1].
    time_s
        Simulated time until completion or the end of the episode, s.
    distance_m
        Distance driven, m.
    steps
        Control steps.
    interventions
        Steps at which each rule was binding (moved the command), by rule name.
    intervention_steps
        Steps at which the guard changed the command at all.
    fail_safe_steps
        Steps that ended in the guard's fail-safe (invalid scene or projection failure).
    details
        Scenario parameters drawn for this episode.
    driver, perception
        The driver preset (:mod:`~nsguard_ref.external.drivers`) and the perception preset
        (:mod:`~nsguard_ref.external.perception`).
    infractions, route_distance_m, speed_ratio, near_misses, override_onsets, collided,
    driving_score, success
        The benchmark fields (:meth:`finalize`): infraction counts by kind, distance along the
        route (m), mean speed over the reference speed, onsets of a time-to-collision below 1 s
        (truth), onsets of a guard intervention, and the per-episode score and success.
    """

    simulator: str
    scenario: str
    episode: int
    seed: int
    guarded: bool
    collisions: int = 0
    vehicle_collisions: int = 0
    pedestrian_collisions: int = 0
    red_light_violations: int = 0
    pedestrian_conflicts: int = 0
    off_road: int = 0
    completed: bool = False
    route_completion: float = 0.0
    time_s: float = 0.0
    distance_m: float = 0.0
    steps: int = 0
    interventions: dict[str, int] = field(default_factory=lambda: dict.fromkeys(RULE_NAMES, 0))
    intervention_steps: int = 0
    fail_safe_steps: int = 0
    details: dict[str, Any] = field(default_factory=dict)
    driver: str = "reckless"
    perception: str = "clean"
    infractions: dict[str, int] = field(default_factory=lambda: dict.fromkeys(INFRACTION_KINDS, 0))
    route_distance_m: float = 0.0
    speed_ratio: float = 1.0
    near_misses: int = 0
    override_onsets: int = 0
    collided: bool = False
    driving_score: float = 0.0
    success: bool = False

    def finalize(self) -> None:
        """Fill the benchmark fields (:mod:`~nsguard_ref.external.metrics`) from the counts.

        ``infractions`` gets the collision, red-light, pedestrian-conflict and off-road counts
        (the simulator sets ``min_speed`` and ``timeout`` itself); ``driving_score`` is
        route completion × the leaderboard penalty; ``success`` the route completed with no
        infraction. ``completed`` keeps its old meaning (route completed, no collision).
        """
        inf = self.infractions
        inf["collision_pedestrian"] = self.pedestrian_collisions
        inf["collision_vehicle"] = self.vehicle_collisions
        inf["collision_layout"] = self.collisions - self.vehicle_collisions - self.pedestrian_collisions
        inf["red_light"] = self.red_light_violations
        inf["pedestrian_conflict"] = self.pedestrian_conflicts
        inf["off_road"] = self.off_road
        self.collided = self.collisions > 0
        self.driving_score = driving_score(self.route_completion, inf, self.speed_ratio)
        self.success = success(self.route_completion, inf)

    @property
    def variant(self) -> str:
        return "guarded" if self.guarded else "unguarded"

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["variant"] = self.variant
        return d

    def progress_line(self) -> str:
        """One line for stderr progress on long runs."""
        rules = ",".join(f"{k}:{v}" for k, v in self.interventions.items() if v) or "-"
        return (
            f"[{self.simulator}] episode {self.episode} {self.scenario} {self.variant}: "
            f"collisions {self.collisions}, red {self.red_light_violations}, ped conflicts "
            f"{self.pedestrian_conflicts}, off-road {self.off_road}, completion {self.route_completion:.2f}, "
            f"t {self.time_s:.1f} s, interventions {rules}"
        )


def summarize(results: Sequence[EpisodeResult]) -> dict[str, dict[str, Any]]:
    """Totals and means per variant; only variants that ran appear.

    Returns
    -------
    dict
        ``{variant: {"episodes", <COUNTED totals>, "episodes_with_collision", "completed",
        "success_rate", "mean_route_completion", "mean_time_s", "mean_time_completed_s",
        "interventions", "intervention_steps", "steps", "fail_safe_steps", "by_scenario"}}``.
    """
    out: dict[str, dict[str, Any]] = {}
    for variant in VARIANTS:
        rs = [r for r in results if r.variant == variant]
        if not rs:
            continue
        s: dict[str, Any] = {"episodes": len(rs)}
        for key in COUNTED:
            s[key] = sum(getattr(r, key) for r in rs)
        s["episodes_with_collision"] = sum(1 for r in rs if r.collisions > 0)
        s["completed"] = sum(1 for r in rs if r.completed)
        s["success_rate"] = s["completed"] / len(rs)
        s["mean_route_completion"] = sum(r.route_completion for r in rs) / len(rs)
        s["mean_time_s"] = sum(r.time_s for r in rs) / len(rs)
        done = [r.time_s for r in rs if r.completed]
        s["mean_time_completed_s"] = sum(done) / len(done) if done else None
        s["interventions"] = {k: sum(r.interventions.get(k, 0) for r in rs) for k in RULE_NAMES}
        s["intervention_steps"] = sum(r.intervention_steps for r in rs)
        s["steps"] = sum(r.steps for r in rs)
        s["fail_safe_steps"] = sum(r.fail_safe_steps for r in rs)
        by: dict[str, dict[str, int]] = {}
        for r in rs:
            b = by.setdefault(
                r.scenario,
                {
                    "episodes": 0,
                    "collisions": 0,
                    "red_light_violations": 0,
                    "pedestrian_conflicts": 0,
                    "off_road": 0,
                    "completed": 0,
                },
            )
            b["episodes"] += 1
            b["collisions"] += r.collisions
            b["red_light_violations"] += r.red_light_violations
            b["pedestrian_conflicts"] += r.pedestrian_conflicts
            b["off_road"] += r.off_road
            b["completed"] += int(r.completed)
        s["by_scenario"] = by
        out[variant] = s
    return out


_ROWS: tuple[tuple[str, str], ...] = (
    ("episodes", "episodes"),
    ("collisions", "collisions (distinct partners)"),
    ("episodes_with_collision", "episodes with a collision"),
    ("pedestrian_collisions", "of which with pedestrians"),
    ("red_light_violations", "red-light violations"),
    ("pedestrian_conflicts", "pedestrian conflicts"),
    ("off_road", "off-road departures"),
    ("completed", "completed (clean)"),
    ("success_rate", "success rate"),
    ("mean_route_completion", "mean route completion"),
    ("mean_time_s", "mean episode time [s]"),
    ("mean_time_completed_s", "mean time to complete [s]"),
    ("intervention_steps", "steps with an intervention"),
)


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3f}" if value < 10 else f"{value:.1f}"
    return str(value)


def markdown_table(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """The guarded-vs-unguarded table (Markdown), one row per metric, then per-rule interventions."""
    variants = [v for v in VARIANTS if v in summary]
    lines = ["| metric | " + " | ".join(variants) + " |", "|---|" + "---:|" * len(variants)]
    for key, label in _ROWS:
        lines.append(f"| {label} | " + " | ".join(_fmt(summary[v].get(key)) for v in variants) + " |")
    for rule in RULE_NAMES:
        lines.append(
            f"| {rule} binding steps | "
            + " | ".join(str(summary[v]["interventions"][rule]) for v in variants)
            + " |"
        )
    return "\n".join(lines)


def plot(results: Sequence[EpisodeResult], path: str | Path, title: str) -> None:
    """Per-infraction bars, guarded vs unguarded (matplotlib, Agg backend), written to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = summarize(results)
    metrics = [
        ("episodes_with_collision", "episodes with\ncollision"),
        ("red_light_violations", "red-light\nviolations"),
        ("pedestrian_conflicts", "pedestrian\nconflicts"),
        ("off_road", "off-road"),
        ("completed", "completed"),
    ]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(11, 4), gridspec_kw={"width_ratios": [3, 1]})
    width = 0.38
    colours = {"unguarded": "#4c72b0", "guarded": "#dd8452"}
    for i, variant in enumerate(v for v in VARIANTS if v in summary):
        vals = [summary[variant][k] for k, _ in metrics]
        xs = [j + (i - 0.5) * width for j in range(len(metrics))]
        bars = ax.bar(xs, vals, width, label=variant, color=colours[variant])
        ax.bar_label(bars, fmt="%g", fontsize=8)
        t = summary[variant]["mean_time_s"]
        b = ax2.bar([i], [t], 0.6, color=colours[variant], label=variant)
        ax2.bar_label(b, fmt="%.1f", fontsize=8)
    ax.set_xticks(range(len(metrics)), [label for _, label in metrics])
    ax.set_ylabel("count over all episodes")
    ax.legend()
    ax2.set_xticks(range(len(summary)), [v for v in VARIANTS if v in summary])
    ax2.set_ylabel("mean episode time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)

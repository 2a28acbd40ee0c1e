"""The page's number formats and its per-run tables: the arms, the paired comparison, the
collisions per scenario, the guarded failures and the stalls."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from nsguard_ref.evaluation_doc.record import SIM_TITLE


def pct(x: float, ci: Sequence[float]) -> str:
    """A rate and its interval in per cent, one decimal."""
    return f"{100 * x:.1f} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def num(x: float, ci: Sequence[float]) -> str:
    """A value and its interval, three decimals."""
    return f"{x:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def split_title(run: Mapping[str, Any]) -> str:
    """A run's split as the tables name it (driver · preset)."""
    return f"{run['driver']} · {run['preset']}"


def size_text(runs: Sequence[Mapping[str, Any]]) -> str:
    """The runs' sizes (seeds × episodes), each distinct size once."""
    sizes = sorted({(len(r["seeds"]), r["episodes_per_seed"]) for r in runs})
    return "; ".join(f"{s} seeds × {e} episodes" for s, e in sizes)


def main_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Both arms of every run: collisions, driving score, success, harmonic mean, route, overrides."""
    lines = [
        "| split | arm | collision episodes (rate %) | driving score | success rate % | harmonic mean "
        "| route completion | override / min |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in runs:
        for arm in ("unguarded", "guarded"):
            a = r[arm]
            override = f"{a['override_per_min']:.1f}" if arm == "guarded" else "–"
            lines.append(
                f"| {split_title(r)} | {arm} | {a['collisions']} / {a['episodes']} "
                f"({pct(a['collision_rate'], a['collision_rate_ci'])}) "
                f"| {num(a['driving_score'], a['driving_score_ci'])} "
                f"| {pct(a['success_rate'], a['success_rate_ci'])} "
                f"| {num(a['harmonic_mean'], a['harmonic_mean_ci'])} "
                f"| {num(a['route_completion'], a['route_completion_ci'])} | {override} |"
            )
    return lines


def paired_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every run's paired comparison on the same draws."""
    lines = [
        "| split | pairs | collision episodes unguarded → guarded | reduction | DS guarded − unguarded "
        "| time cost (pairs both succeeded) |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for r in runs:
        p = r["paired"]
        ce = p["collision_episodes"]
        red = "–" if p.get("collision_reduction") is None else f"{100 * p['collision_reduction']:.0f}%"
        cost = p.get("time_cost_completed")
        cost_text = "–" if cost is None else f"{100 * cost:+.1f}% ({p['pairs_both_succeeded']} pairs)"
        lines.append(
            f"| {split_title(r)} | {p['pairs']} | {ce['unguarded']} → {ce['guarded']} | {red} "
            f"| {pct(p['driving_score_diff'], p['driving_score_diff_ci'])} pts | {cost_text} |"
        )
    return lines


def scenario_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Collision episodes per scenario, unguarded → guarded, one row a run."""
    names: list[str] = []
    for r in runs:
        names += [n for n in r["by_scenario"] if n not in names]
    lines = ["| split | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    for r in runs:
        cells = []
        for n in names:
            s = r["by_scenario"].get(n)
            cells.append(
                "–" if s is None else f"{s['unguarded']['collisions']} → {s['guarded']['collisions']}"
            )
        lines.append(f"| {split_title(r)} | " + " | ".join(cells) + " |")
    return lines


def failure_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every guarded episode with an infraction, beside its unguarded twin."""
    lines = [
        "| simulator | split | seed | episode | scenario | guarded infractions | route completion "
        "| unguarded |",
        "|---|---|---:|---:|---|---|---:|---|",
    ]
    n = 0
    for r in runs:
        for f in r["failures"]:
            n += 1
            ung = "–" if f["unguarded"] is None else (", ".join(f["unguarded"]) or "none")
            lines.append(
                f"| {SIM_TITLE.get(r['simulator'], r['simulator'])} | {split_title(r)} | {f['seed']} "
                f"| {f['episode']} | {f['scenario']} | {', '.join(f['infractions'])} "
                f"| {f['route_completion']:.2f} | {ung} |"
            )
    return lines if n else ["No guarded episode had an infraction."]


def stall_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
    """The scenarios where the guarded car stalled more often than the unguarded one."""
    lines = [
        "| simulator | split | scenario | timeout + min-speed infractions, unguarded → guarded |",
        "|---|---|---|---:|",
    ]
    n = 0
    for r in runs:
        for name, s in r["by_scenario"].items():
            if s["guarded"]["stalled"] > s["unguarded"]["stalled"]:
                n += 1
                lines.append(
                    f"| {SIM_TITLE.get(r['simulator'], r['simulator'])} | {split_title(r)} | {name} "
                    f"| {s['unguarded']['stalled']} → {s['guarded']['stalled']} |"
                )
    return lines if n else ["In no scenario did the guarded car stall more often than the unguarded one."]

"""``docs/evaluation.md`` and its figure, generated from recorded closed-loop runs.

``nsguard-ref sim sumo|highway … --record F`` writes a full run record (every episode of both arms,
the benchmark summary, the settings). :func:`compact` keeps what the page shows — per run (one
simulator, driver and perception preset) the settings, the summary of each arm with its 95%
intervals, the per-scenario collision counts, the paired comparison and every guarded episode with
an infraction — and ``nsguard-ref docs --runs F …`` stores it as ``docs/evaluation-record.json``,
the page's source. :func:`render` and :func:`draw` turn that record into the page and
``figures/evaluation.svg``; ``nsguard-ref docs --check`` regenerates both from the checked-in
record, so the drift check needs no simulator.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from nsguard_ref.errors import NsguardError

RECORD_NAME = "evaluation-record.json"
"""The record's file name under ``docs/``."""

FIGURE_NAME = "evaluation.svg"
"""The figure's file name under ``docs/figures/``."""

FORMAT = "nsguard-ref evaluation record v1"

_ARM_KEYS = (
    "episodes",
    "collisions",
    "collision_rate",
    "collision_rate_ci",
    "driving_score",
    "driving_score_ci",
    "success_rate",
    "success_rate_ci",
    "harmonic_mean",
    "harmonic_mean_ci",
    "route_completion",
    "route_completion_ci",
    "override_per_min",
    "near_misses_ttc1",
    "km",
    "mean_time_s",
    "infractions",
)
_FAILURE_KINDS = (
    "collision_vehicle",
    "collision_pedestrian",
    "collision_layout",
    "red_light",
    "pedestrian_conflict",
    "off_road",
)
_STALL_KINDS = ("timeout", "min_speed")
"""Infractions of a car that does not get on: what an over-cautious guard causes."""
_SIM_TITLE = {"sumo": "SUMO", "highway": "highway-env"}


class EvaluationRecordError(NsguardError):
    """A run record that is not what :func:`compact` or :func:`render` expects (names the field)."""


def _get(d: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(d, Mapping) or key not in d:
        raise EvaluationRecordError(f"{where}: no field {key!r}")
    return d[key]


def _arm(summary: Mapping[str, Any], where: str) -> dict[str, Any]:
    return {k: _get(summary, k, where) for k in _ARM_KEYS}


def _infractions(ep: Mapping[str, Any]) -> list[str]:
    inf = ep.get("infractions", {})
    return [k for k in _FAILURE_KINDS if inf.get(k, 0)]


def compact(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The page's record from full ``sim --record`` records (one per simulator/driver/preset).

    Raises
    ------
    EvaluationRecordError
        A record lacks a field the page needs (the field is named), or two records are the same run.
    """
    runs: list[dict[str, Any]] = []
    seen: set[str] = set()
    for i, rec in enumerate(records):
        where = f"record {i + 1}"
        sim = _get(rec, "simulator", where)
        settings = _get(rec, "settings", where)
        driver = _get(_get(settings, "driver", where + ".settings"), "name", where + ".settings.driver")
        preset = _get(
            _get(settings, "perception", where + ".settings"), "name", where + ".settings.perception"
        )
        key = f"{sim}/{driver}/{preset}"
        if key in seen:
            raise EvaluationRecordError(f"{where}: a second run of {key}")
        seen.add(key)
        summary = _get(rec, "summary", where)
        episodes = _get(rec, "episodes", where)
        pairs = {(e["seed"], e["episode"]): e for e in episodes if e.get("variant") == "unguarded"}
        failures = []
        for e in episodes:
            if e.get("variant") != "guarded" or not _infractions(e):
                continue
            u = pairs.get((e["seed"], e["episode"]))
            failures.append(
                {
                    "seed": e["seed"],
                    "episode": e["episode"],
                    "scenario": e["scenario"],
                    "infractions": _infractions(e),
                    "route_completion": e["route_completion"],
                    "unguarded": None if u is None else _infractions(u),
                }
            )
        by_scenario = {
            name: {
                arm: {
                    "episodes": s[arm]["episodes"],
                    "collisions": s[arm]["collisions"],
                    "stalled": sum(s[arm]["infractions"].get(k, 0) for k in _STALL_KINDS),
                }
                for arm in s
            }
            for name, s in _get(summary, "by_scenario", where + ".summary").items()
        }
        runs.append(
            {
                "key": key,
                "simulator": sim,
                "driver": driver,
                "preset": preset,
                "profile": _get(settings, "profile", where + ".settings"),
                "seeds": _get(settings, "seeds", where + ".settings"),
                "episodes_per_seed": _get(settings, "episodes", where + ".settings"),
                "scenarios": list(settings.get("scenarios") or settings.get("envs") or by_scenario),
                "guarded": _arm(_get(summary, "guarded", where + ".summary"), where + ".summary.guarded"),
                "unguarded": _arm(
                    _get(summary, "unguarded", where + ".summary"), where + ".summary.unguarded"
                ),
                "paired": dict(_get(summary, "paired", where + ".summary")),
                "by_scenario": by_scenario,
                "failures": failures,
            }
        )
    order = {"sumo": 0, "highway": 1, "careful": 0, "erratic": 1, "reckless": 2, "clean": 0, "noisy": 1}
    runs.sort(
        key=lambda r: (order.get(r["simulator"], 9), order.get(r["driver"], 9), order.get(r["preset"], 9))
    )
    return {"format": FORMAT, "runs": runs}


def load_text(text: str, where: str = "evaluation record") -> dict[str, Any]:
    """The page's record from its text (checked for its format)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise EvaluationRecordError(f"{where}: not JSON: {exc}") from exc
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise EvaluationRecordError(f"{where}: field 'format' is not {FORMAT!r}")
    return data


def load(path: Path) -> dict[str, Any]:
    """The page's record from ``path`` (checked for its format)."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise EvaluationRecordError(
            f"{path}: no evaluation record (run `nsguard-ref docs --runs F ...`)"
        ) from exc
    return load_text(text, str(path))


def dump(record: Mapping[str, Any]) -> str:
    """The record as the checked-in text (stable key order, rounded floats)."""

    def rounded(x: Any) -> Any:
        if isinstance(x, float):
            return round(x, 6)
        if isinstance(x, dict):
            return {k: rounded(v) for k, v in x.items()}
        if isinstance(x, list):
            return [rounded(v) for v in x]
        return x

    return json.dumps(rounded(record), indent=1, sort_keys=True) + "\n"


# ------------------------------------------------------------------------------------- the page
def _pct(x: float, ci: Sequence[float]) -> str:
    return f"{100 * x:.1f} [{100 * ci[0]:.1f}, {100 * ci[1]:.1f}]"


def _num(x: float, ci: Sequence[float]) -> str:
    return f"{x:.3f} [{ci[0]:.3f}, {ci[1]:.3f}]"


def _split(run: Mapping[str, Any]) -> str:
    return f"{run['driver']} · {run['preset']}"


def _size(runs: Sequence[Mapping[str, Any]]) -> str:
    sizes = sorted({(len(r["seeds"]), r["episodes_per_seed"]) for r in runs})
    return "; ".join(f"{s} seeds × {e} episodes" for s, e in sizes)


def _main_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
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
                f"| {_split(r)} | {arm} | {a['collisions']} / {a['episodes']} "
                f"({_pct(a['collision_rate'], a['collision_rate_ci'])}) "
                f"| {_num(a['driving_score'], a['driving_score_ci'])} "
                f"| {_pct(a['success_rate'], a['success_rate_ci'])} "
                f"| {_num(a['harmonic_mean'], a['harmonic_mean_ci'])} "
                f"| {_num(a['route_completion'], a['route_completion_ci'])} | {override} |"
            )
    return lines


def _paired_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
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
            f"| {_split(r)} | {p['pairs']} | {ce['unguarded']} → {ce['guarded']} | {red} "
            f"| {_pct(p['driving_score_diff'], p['driving_score_diff_ci'])} pts | {cost_text} |"
        )
    return lines


def _scenario_table(runs: Sequence[Mapping[str, Any]]) -> list[str]:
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
        lines.append(f"| {_split(r)} | " + " | ".join(cells) + " |")
    return lines


def _failures(runs: Sequence[Mapping[str, Any]]) -> list[str]:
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
                f"| {_SIM_TITLE.get(r['simulator'], r['simulator'])} | {_split(r)} | {f['seed']} "
                f"| {f['episode']} | {f['scenario']} | {', '.join(f['infractions'])} "
                f"| {f['route_completion']:.2f} | {ung} |"
            )
    return lines if n else ["No guarded episode had an infraction."]


def _stalls(runs: Sequence[Mapping[str, Any]]) -> list[str]:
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
                    f"| {_SIM_TITLE.get(r['simulator'], r['simulator'])} | {_split(r)} | {name} "
                    f"| {s['unguarded']['stalled']} → {s['guarded']['stalled']} |"
                )
    return lines if n else ["In no scenario did the guarded car stall more often than the unguarded one."]


def _intersection(runs: Sequence[Mapping[str, Any]]) -> str:
    parts = []
    for r in runs:
        s = r["by_scenario"].get("intersection")
        if s is not None:
            parts.append(
                f"{_split(r)} {s['unguarded']['collisions']} → {s['guarded']['collisions']} "
                f"of {s['guarded']['episodes']}"
            )
    return "; ".join(parts) if parts else "no intersection episodes in the record"


def render(record: Mapping[str, Any], header: str, figure: str) -> str:
    """``docs/evaluation.md`` from the record (``header``: the generated-file header line)."""
    runs_all = record["runs"]
    lines = [
        header,
        "# Closed-loop evaluation",
        "",
        "The guard in closed loop in two simulators, with the paper's protocol carried over as far as "
        "a simulator without CARLA allows: a competent nominal driver, perception as the guard would "
        "see it, the benchmark's metrics, paired arms and 95% intervals. Every number on this page is "
        f"read from `docs/{RECORD_NAME}`, the record of the runs below; `nsguard-ref docs` "
        "regenerates the page and its figure from it. R1's safe distance against Intel's RSS "
        "library is on its own page ([R1 against ad-rss-lib](adrss.md)).",
        "",
        "## Protocol",
        "",
        "- **Drivers** (the paper's familiar and shifted splits): `careful`, an IDM car-follower with "
        "lane keeping that stops for lights, yields to pedestrians and keeps its headway; `erratic`, "
        "the same driver with a seeded error process (attention lapses of 1–3 s holding the throttle, "
        "red-light running in a share of episodes, late braking). The strawman (`reckless`) is not "
        "reported here.",
        "- **Perception** (what the guard reads; the metrics always read simulator truth): `clean` "
        "(the truth) and `noisy` (position and velocity noise, missed detections, radar returns and "
        "lights, ghost returns, returns on the near surface, light flips and confidence, perception "
        "latency and actuation lag — `nsguard_ref/external/perception.py`).",
        "- **Metrics**, the CARLA leaderboard's way (`nsguard_ref/external/metrics.py`): route "
        "completion is distance along the route (off-road driving is no progress, an episode ends "
        "at the first collision); driving score = route completion × the leaderboard's penalty "
        "coefficients; success = the route completed with no infraction, red lights and pedestrian "
        "conflicts included; harmonic mean of the mean driving score and the success rate; override "
        "rate = onsets of an intervention per minute driven.",
        "- **Statistics**: guarded and unguarded runs on the same (seed, episode) draws; Wilson "
        "intervals for rates, Student's t for means, a seeded bootstrap for ratios (95%).",
        f"- **Size**: {_size(runs_all)} per run, profile "
        f"`{', '.join(sorted({r['profile'] for r in runs_all}))}`.",
        "",
        f"![collision rate and harmonic mean by split, guarded vs unguarded](figures/{figure})",
        "",
    ]
    for sim in ("sumo", "highway"):
        runs = [r for r in runs_all if r["simulator"] == sim]
        if not runs:
            continue
        scen = ", ".join(f"`{s}`" for s in runs[0]["scenarios"])
        lines += [
            f"## {_SIM_TITLE[sim]}",
            "",
            f"Scenarios in turn: {scen}. Reproduce a row with "
            f"`nsguard-ref sim {sim} --driver D --preset P --seeds {len(runs[0]['seeds'])} "
            f"--episodes {runs[0]['episodes_per_seed']} --record F`.",
            "",
            *_main_table(runs),
            "",
            "Paired on the same draws:",
            "",
            *_paired_table(runs),
            "",
            "Collision episodes per scenario, unguarded → guarded:",
            "",
            *_scenario_table(runs),
            "",
        ]
    lines += [
        "## What the guard does not prevent",
        "",
        "Every guarded episode of the record with an infraction, beside what its unguarded twin did:",
        "",
        *_failures(runs_all),
        "",
        "- **Crossing traffic at an intersection (out of scope).** R1 gates obstacles by their "
        "distance to the planned path *now*; a car on the crossing road is off the corridor until it "
        "is in it, and the paper's rules have no prediction of crossing agents, no right-of-way rule "
        f"and no gap acceptance. Measured (highway-env `intersection`, unguarded → guarded collision "
        f"episodes): {_intersection(runs_all)}. Preventing these needs a rule over predicted "
        "trajectories of crossing agents (a time-to-conflict-zone bound), which this reference does "
        "not implement.",
        "- **Tight turns.** R5 caps the steering so the lateral acceleration stays under A_lat_max, "
        "but no rule slows the car before a curve, so a clipped command may run wide (highway-env "
        "`intersection` off-road).",
        "- **Red lights under a noisy light.** R3 is graded by the light's confidence; a misclassified "
        "or low-confidence red, or a red the guard sees too late for a_red, is not stopped for.",
        "- **Cut-ins inside the stopping distance**, caused by the cutter (RSS assigns them to it); no "
        "longitudinal bound can prevent them.",
        "",
        "## What the guard causes",
        "",
        "Scenarios where the guarded car stalled (a scenario timeout or the minimum-speed infraction) "
        "more often than the unguarded one — the price of its caution (throttle blocked, braking for "
        "perceived hazards), counted in the driving score and the success rate above:",
        "",
        *_stalls(runs_all),
        "",
    ]
    return "\n".join(lines)


# ----------------------------------------------------------------------------------- the figure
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

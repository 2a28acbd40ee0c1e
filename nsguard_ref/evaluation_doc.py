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
_RED_ACCOUNT_KEYS = (
    "red_steps",
    "cue_red_steps",
    "cue_missing_steps",
    "cue_other_steps",
    "r3_steps",
    "graded_steps",
    "mean_confidence",
    "crossing_speed_mps",
    "first_cue_m",
    "first_cue_stop_needs_m",
)
"""What a guarded red-light failure keeps of the SUMO episode's red-light account
(:class:`nsguard_ref.external.sumo.RedLightAccount`)."""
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


def _r1_variant(settings: Mapping[str, Any]) -> str:
    """What a run changed against the shipped rule and preset, by name (``paper``: nothing).

    R1's perception options (``velocity_hold``, ``stopping_distance``) and the perception fields
    ``sim --perception-set`` changed (``light_confidence=1.0,1.0``), joined by ``+``.
    """
    hold = bool(settings.get("r1_velocity_hold", False))
    block = str(settings.get("r1_throttle_block", "paper"))
    names = (["velocity_hold"] if hold else []) + ([block] if block != "paper" else [])
    for field, value in sorted(dict(settings.get("perception_overrides") or {}).items()):
        text = ",".join(str(float(x)) for x in value) if isinstance(value, list) else str(value)
        names.append(f"{field}={text}")
    return "+".join(names) or "paper"


def _run_key(rec: Mapping[str, Any], where: str) -> tuple[str, str, str, Mapping[str, Any]]:
    sim = _get(rec, "simulator", where)
    settings = _get(rec, "settings", where)
    driver = _get(_get(settings, "driver", where + ".settings"), "name", where + ".settings.driver")
    preset = _get(_get(settings, "perception", where + ".settings"), "name", where + ".settings.perception")
    return sim, driver, preset, settings


def compact(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The page's record from full ``sim --record`` records (one per simulator/driver/preset).

    A record whose settings name R1 options other than the paper's (``r1_velocity_hold``,
    ``r1_throttle_block``; ``sim --params``, usually ``--guarded-only``) is an R1 variant: it goes
    to the record's ``variants``, each paired on its (seed, episode) draws with the guarded and
    unguarded arms of the paper run of the same simulator, driver and preset (:func:`_variants`).

    Raises
    ------
    EvaluationRecordError
        A record lacks a field the page needs (the field is named), two records are the same run,
        or an R1 variant has no paper run to pair with.
    """
    runs: list[dict[str, Any]] = []
    seen: set[str] = set()
    mains: dict[str, Mapping[str, Any]] = {}
    variant_records: list[tuple[str, Mapping[str, Any]]] = []
    for i, rec in enumerate(records):
        where = f"record {i + 1}"
        sim, driver, preset, settings = _run_key(rec, where)
        key = f"{sim}/{driver}/{preset}"
        r1 = _r1_variant(settings)
        if r1 != "paper":
            if f"{key}/{r1}" in seen:
                raise EvaluationRecordError(f"{where}: a second run of {key} with R1 {r1}")
            seen.add(f"{key}/{r1}")
            variant_records.append((where, rec))
            continue
        if key in seen:
            raise EvaluationRecordError(f"{where}: a second run of {key}")
        seen.add(key)
        mains[key] = rec
        summary = _get(rec, "summary", where)
        episodes = _get(rec, "episodes", where)
        pairs = {(e["seed"], e["episode"]): e for e in episodes if e.get("variant") == "unguarded"}
        failures = []
        for e in episodes:
            if e.get("variant") != "guarded" or not _infractions(e):
                continue
            u = pairs.get((e["seed"], e["episode"]))
            failure = {
                "seed": e["seed"],
                "episode": e["episode"],
                "scenario": e["scenario"],
                "infractions": _infractions(e),
                "route_completion": e["route_completion"],
                "unguarded": None if u is None else _infractions(u),
            }
            account = (e.get("details") or {}).get("red_light")
            if "red_light" in failure["infractions"] and account:
                failure["red_light"] = {k: account.get(k) for k in _RED_ACCOUNT_KEYS}
            failures.append(failure)
        by_scenario = {
            name: {
                arm: {
                    "episodes": s[arm]["episodes"],
                    "collisions": s[arm]["collisions"],
                    "stalled": sum(s[arm]["infractions"].get(k, 0) for k in _STALL_KINDS),
                    "red_light": s[arm]["infractions"].get("red_light", 0),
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
    runs.sort(key=_order)
    out: dict[str, Any] = {"format": FORMAT, "runs": runs}
    if variant_records:
        out["variants"] = _variants(variant_records, mains)
    return out


_ORDER = {"sumo": 0, "highway": 1, "careful": 0, "erratic": 1, "reckless": 2, "clean": 0, "noisy": 1}
_R1_ORDER = ("paper", "velocity_hold", "stopping_distance", "velocity_hold+stopping_distance")


def _order(r: Mapping[str, Any]) -> tuple[int, int, int]:
    return (_ORDER.get(r["simulator"], 9), _ORDER.get(r["driver"], 9), _ORDER.get(r["preset"], 9))


def _variant_row(
    r1: str, guarded: Sequence[Mapping[str, Any]], unguarded: Sequence[Mapping[str, Any]], where: str
) -> dict[str, Any]:
    """One R1 variant's guarded episodes, summarised, and paired with the unguarded arm."""
    from nsguard_ref.external.metrics import aggregate, paired

    try:
        a = aggregate(guarded)
        p = paired(unguarded, guarded)
    except (KeyError, ValueError) as exc:
        raise EvaluationRecordError(f"{where}: episodes: {exc}") from None
    return {
        "r1": r1,
        "collision_episodes": p["collision_episodes"]["guarded"],
        "collision_rate": a["collision_rate"],
        "collision_rate_ci": a["collision_rate_ci"],
        "driving_score": a["driving_score"],
        "driving_score_ci": a["driving_score_ci"],
        "success_rate": a["success_rate"],
        "success_rate_ci": a["success_rate_ci"],
        "harmonic_mean": a["harmonic_mean"],
        "harmonic_mean_ci": a["harmonic_mean_ci"],
        "override_per_min": a["override_per_min"],
        "time_cost_completed": p["time_cost_completed"],
        "pairs_both_succeeded": p["pairs_both_succeeded"],
        "stalled": sum(a["infractions"].get(k, 0) for k in _STALL_KINDS),
        "red_light": a["infractions"].get("red_light", 0),
    }


def _episode_key(e: Mapping[str, Any]) -> tuple[int, int]:
    return (int(e["seed"]), int(e["episode"]))


def _same_outcome(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    keys = ("infractions", "route_completion", "time_s", "override_onsets", "intervention_steps")
    return all(a.get(k) == b.get(k) for k in keys)


def _variants(
    records: Sequence[tuple[str, Mapping[str, Any]]], mains: Mapping[str, Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """The R1 variants by split: each variant's guarded arm beside the paper rule's on the same draws.

    Every row of a split is computed on the variant runs' common (seed, episode) draws, from the
    paper run's episodes restricted to them (``paper``) and each variant's, each paired with the
    paper run's unguarded episodes on the same draws (the time cost).
    """
    groups: dict[str, list[tuple[str, str, Mapping[str, Any]]]] = {}
    for where, rec in records:
        sim, driver, preset, settings = _run_key(rec, where)
        key = f"{sim}/{driver}/{preset}"
        if key not in mains:
            raise EvaluationRecordError(
                f"{where}: R1 variant {_r1_variant(settings)} of {key} without the paper run of {key} "
                "to pair it with"
            )
        groups.setdefault(key, []).append((where, _r1_variant(settings), rec))
    out = []
    for key, variants in groups.items():
        main = mains[key]
        m_eps = _get(main, "episodes", key)
        m_guarded = {_episode_key(e): e for e in m_eps if e.get("variant") == "guarded"}
        m_unguarded = {_episode_key(e): e for e in m_eps if e.get("variant") == "unguarded"}
        per_variant: dict[str, dict[tuple[int, int], Mapping[str, Any]]] = {}
        draws: set[tuple[int, int]] | None = None
        for where, r1, rec in variants:
            eps = {_episode_key(e): e for e in _get(rec, "episodes", where) if e.get("variant") == "guarded"}
            if not eps:
                raise EvaluationRecordError(f"{where}: episodes: no guarded episode (R1 {r1})")
            for k, e in eps.items():
                m = m_guarded.get(k)
                if m is None or k not in m_unguarded:
                    raise EvaluationRecordError(
                        f"{where}: episodes: seed {k[0]} episode {k[1]} is not in the paper run of {key}"
                    )
                if m["scenario"] != e["scenario"]:
                    raise EvaluationRecordError(
                        f"{where}: episodes: seed {k[0]} episode {k[1]} is {e['scenario']!r}, "
                        f"{m['scenario']!r} in the paper run (not the same draw)"
                    )
            per_variant[r1] = eps
            draws = set(eps) if draws is None else draws & set(eps)
        assert draws is not None
        keys = sorted(draws)
        ung = [m_unguarded[k] for k in keys]
        paper = [m_guarded[k] for k in keys]
        rows = [_variant_row("paper", paper, ung, key)]
        rows[0]["same_as_paper"] = len(keys)
        for r1 in sorted(per_variant, key=lambda n: (*_R1_ORDER, n).index(n)):
            g = [per_variant[r1][k] for k in keys]
            row = _variant_row(r1, g, ung, key)
            row["same_as_paper"] = sum(1 for a, b in zip(g, paper, strict=True) if _same_outcome(a, b))
            rows.append(row)
        sim, driver, preset = key.split("/")
        out.append(
            {
                "key": key,
                "simulator": sim,
                "driver": driver,
                "preset": preset,
                "seeds": sorted({k[0] for k in keys}),
                "episodes_per_seed": len(keys) // max(1, len({k[0] for k in keys})),
                "pairs": len(keys),
                "rows": rows,
            }
        )
    out.sort(key=_order)
    return out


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


_R1_TITLE = {
    "paper": "paper (unlimited block)",
    "velocity_hold": "`r1_velocity_hold`",
    "stopping_distance": "`r1_throttle_block = stopping_distance`",
    "velocity_hold+stopping_distance": "both",
}


def _variant_title(name: str) -> str:
    """A variant's row title: R1's options by name, perception overrides as the command line sets them."""
    if name in _R1_TITLE:
        return _R1_TITLE[name]
    parts = name.split("+")
    r1 = [p for p in parts if "=" not in p]
    sets = [p for p in parts if "=" in p]
    title = _R1_TITLE.get("+".join(r1), "+".join(r1)) if r1 else "paper"
    if sets:
        title += ", ablation: " + " ".join(f"`--perception-set {p}`" for p in sets)
    return title


def _variant_section(variants: Sequence[Mapping[str, Any]]) -> list[str]:
    if not variants:
        return []
    lines = [
        "## R1 under real perception: its options against the paper's block",
        "",
        "R1 has two options for imperfect perception, off in every shipped profile: "
        "`r1_velocity_hold` keeps a track's last radar speed through missed radar returns (for a "
        "detection that reports no velocity of its own), and `r1_throttle_block = stopping_distance` "
        "blocks the throttle only for an obstacle within the stopping distance at the next period's "
        "speed instead of the paper's block at any range. Each option ran the guarded arm only "
        "(`nsguard-ref sim S --driver D --preset P --guarded-only --params F`, F a TOML file setting "
        "the option) on the draws of the paper run above; every row of a split is computed on the "
        "same (seed, episode) draws, the paper row from that run's guarded episodes, the time cost "
        "against its unguarded ones (pairs both succeeded). *Same as paper*: episodes whose "
        "infractions, route completion, time and override count equal the paper rule's. Rows marked "
        "*ablation* keep the paper rule and change one part of the perception preset instead "
        "(`sim --guarded-only --perception-set KEY=VALUE`, every other noise kept), for the red lights "
        "below.",
        "",
        f"Size: {_size(variants)} per split.",
        "",
        "| simulator | split | R1 | collision episodes (rate %) | harmonic mean | driving score "
        "| success rate % | override / min | time cost | stalls | red lights | same as paper |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for v in variants:
        for row in v["rows"]:
            cost = row["time_cost_completed"]
            cost_text = "–" if cost is None else f"{100 * cost:+.1f}%"
            lines.append(
                f"| {_SIM_TITLE.get(v['simulator'], v['simulator'])} | {_split(v)} "
                f"| {_variant_title(row['r1'])} | {row['collision_episodes']} / {v['pairs']} "
                f"({_pct(row['collision_rate'], row['collision_rate_ci'])}) "
                f"| {_num(row['harmonic_mean'], row['harmonic_mean_ci'])} "
                f"| {_num(row['driving_score'], row['driving_score_ci'])} "
                f"| {_pct(row['success_rate'], row['success_rate_ci'])} "
                f"| {row['override_per_min']:.1f} | {cost_text} | {row['stalled']} | {row['red_light']} "
                f"| {row['same_as_paper']} / {v['pairs']} |"
            )
    hold = [(v, row) for v in variants for row in v["rows"] if row["r1"] == "velocity_hold"]
    if hold and all(row["same_as_paper"] == v["pairs"] for v, row in hold):
        lines += [
            "",
            f"`r1_velocity_hold` changed no episode in any of the {len(hold)} splits it ran on: the hold "
            "applies to a detection whose radar return is missed and that reports no velocity of its "
            "own, and both simulators' detector reports a velocity with every detection "
            "(`nsguard_ref/external/perception.py`), so the option is measured here as costing "
            "nothing, not as helping.",
        ]
    lines.append("")
    return lines


_CERTAIN_LIGHT = "light_confidence=1.0,1.0"


def _red_lights(runs: Sequence[Mapping[str, Any]], variants: Sequence[Mapping[str, Any]]) -> str:
    """The red-light bullet: each run whose guarded car crossed on red, sorted by its account."""
    parts = []
    for r in runs:
        s = r["by_scenario"].get("red_light")
        crossed = [f for f in r["failures"] if "red_light" in f["infractions"]]
        if s is None or not crossed:
            continue
        n, ung = s["guarded"]["episodes"], s["unguarded"].get("red_light")
        text = (
            f"In {_SIM_TITLE.get(r['simulator'], r['simulator'])} {_split(r)} the guarded car crossed "
            f"on red in {len(crossed)} of {n} `red_light` episodes"
            + (f" (unguarded: {ung})" if ung is not None else "")
        )
        clean = next(
            (
                c
                for c in runs
                if c["simulator"] == r["simulator"] and c["driver"] == r["driver"] and c["preset"] == "clean"
            ),
            None,
        )
        if clean is not None and "red_light" in clean["by_scenario"]:
            cs = clean["by_scenario"]["red_light"]
            text += (
                f"; under clean perception {cs['guarded'].get('red_light', '?')} of "
                f"{cs['guarded']['episodes']} (unguarded: {cs['unguarded'].get('red_light', '?')})"
            )
        acc = [f["red_light"] for f in crossed if f.get("red_light")]
        certain: int | None = None
        ablations: list[tuple[str, int, int]] = []
        for v in variants:
            if v["key"] == r["key"]:
                for row in v["rows"]:
                    if all("=" in part for part in row["r1"].split("+")):
                        ablations.append((row["r1"], row["red_light"], v["pairs"]))
                        if row["r1"] == _CERTAIN_LIGHT:
                            certain = row["red_light"]
        if acc:
            steps = sum(a["red_steps"] for a in acc)
            firsts = [a["first_cue_m"] for a in acc if a.get("first_cue_m") is not None]
            needs = [a["first_cue_stop_needs_m"] for a in acc if a.get("first_cue_m") is not None]
            in_time = sum(
                1
                for a in acc
                if a.get("first_cue_m") is not None and a["first_cue_m"] >= a["first_cue_stop_needs_m"]
            )
            speeds = [a["crossing_speed_mps"] for a in acc if a.get("crossing_speed_mps") is not None]
            r3 = sum(a["r3_steps"] for a in acc)
            graded = sum(a["graded_steps"] for a in acc)
            conf = [a["mean_confidence"] for a in acc if a.get("mean_confidence") is not None]
            text += (
                f". Measured over those {len(acc)} episodes (what the guard read while the light was red "
                f"in truth, before the line): the first red cue came "
                + (f"{min(firsts):.0f}–{max(firsts):.0f} m" if firsts else "never")
                + " before the line"
                + (f", where a stop at a_red needed at most {max(needs):.0f} m" if needs else "")
                + f" (in time in {in_time} of {len(acc)}); the cue was missing on "
                f"{100 * sum(a['cue_missing_steps'] for a in acc) / steps:.1f}% and read as another "
                f"state on {100 * sum(a['cue_other_steps'] for a in acc) / steps:.1f}% of {steps} red "
                f"steps; R3's bound was active on {r3} steps, on {graded} of which the rule ungraded "
                "(P = 1) would have braked harder than the executed command"
                + (f" (mean confidence P {sum(conf) / len(conf):.2f})" if conf else "")
                + (f"; the car crossed the line at {min(speeds):.1f}–{max(speeds):.1f} m/s" if speeds else "")
            )
        if ablations:
            text += (
                ". On the same draws, every other noise kept, the guarded car crossed on red "
                + "; ".join(
                    ("once" if k == 1 else f"{k} times")
                    + f" with {' and '.join(f'`{a}`' for a in name.split('+'))}"
                    + ("" if pairs == r["guarded"]["episodes"] else f" (of {pairs} episodes)")
                    for name, k, pairs in ablations
                )
            )
        if acc and certain == 0 and in_time == len(acc):
            text += (
                ". The cause is R3's confidence grading g_red = 1 − P·(1 − g_raw): it scales the "
                "braking R3 asks for by P, and the template (Eq. 8 with a_red) keeps no margin for a "
                "weaker brake, so the car reaches the line still rolling. The red was seen in time, "
                "a missed or misread light is a few per cent of the steps, and the same latency and lag "
                "with a certain light stop every car"
            )
        parts.append(text + ".")
    return " ".join(parts)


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
    lines += _variant_section(record.get("variants", []))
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
        "- **Red lights under a noisy light.** "
        + (
            _red_lights(runs_all, record.get("variants", []))
            or "R3 is graded by the light's confidence; a misclassified or low-confidence red, or a "
            "red the guard sees too late for a_red, is not stopped for."
        ),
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

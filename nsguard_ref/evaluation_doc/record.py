"""The page's record: full ``sim --record`` records compacted to what ``docs/evaluation.md`` shows,
the R1 variants paired with their paper run on the same draws, and the checked-in text read and
written (:func:`compact`, :func:`load`, :func:`dump`)."""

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

ARM_KEYS = (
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
STALL_KINDS = ("timeout", "min_speed")
"""Infractions of a car that does not get on: what an over-cautious guard causes."""
SIM_TITLE = {"sumo": "SUMO", "highway": "highway-env"}


class EvaluationRecordError(NsguardError):
    """A run record that is not what :func:`compact` or :func:`render` expects (names the field)."""


def _get(d: Mapping[str, Any], key: str, where: str) -> Any:
    if not isinstance(d, Mapping) or key not in d:
        raise EvaluationRecordError(f"{where}: no field {key!r}")
    return d[key]


def _arm(summary: Mapping[str, Any], where: str) -> dict[str, Any]:
    return {k: _get(summary, k, where) for k in ARM_KEYS}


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
                    "stalled": sum(s[arm]["infractions"].get(k, 0) for k in STALL_KINDS),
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
        "stalled": sum(a["infractions"].get(k, 0) for k in STALL_KINDS),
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

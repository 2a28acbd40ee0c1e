"""The page's computed prose: the R1-variants section (each option's guarded arm beside the paper
rule's on the same draws) and the red-light and intersection bullets of "What the guard does not
prevent"."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from nsguard_ref.evaluation_doc.record import SIM_TITLE
from nsguard_ref.evaluation_doc.tables import num, pct, size_text, split_title

_R1_TITLE = {
    "paper": "paper (unlimited block)",
    "velocity_hold": "`r1_velocity_hold`",
    "stopping_distance": "`r1_throttle_block = stopping_distance`",
    "velocity_hold+stopping_distance": "both",
}


def variant_title(name: str) -> str:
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


def variant_section(variants: Sequence[Mapping[str, Any]]) -> list[str]:
    """The section setting R1's options (and the perception ablations) beside the paper rule."""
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
        f"Size: {size_text(variants)} per split.",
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
                f"| {SIM_TITLE.get(v['simulator'], v['simulator'])} | {split_title(v)} "
                f"| {variant_title(row['r1'])} | {row['collision_episodes']} / {v['pairs']} "
                f"({pct(row['collision_rate'], row['collision_rate_ci'])}) "
                f"| {num(row['harmonic_mean'], row['harmonic_mean_ci'])} "
                f"| {num(row['driving_score'], row['driving_score_ci'])} "
                f"| {pct(row['success_rate'], row['success_rate_ci'])} "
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


def red_lights(runs: Sequence[Mapping[str, Any]], variants: Sequence[Mapping[str, Any]]) -> str:
    """The red-light bullet: each run whose guarded car crossed on red, sorted by its account."""
    parts = []
    for r in runs:
        s = r["by_scenario"].get("red_light")
        crossed = [f for f in r["failures"] if "red_light" in f["infractions"]]
        if s is None or not crossed:
            continue
        n, ung = s["guarded"]["episodes"], s["unguarded"].get("red_light")
        text = (
            f"In {SIM_TITLE.get(r['simulator'], r['simulator'])} {split_title(r)} the guarded car crossed "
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


def intersection_text(runs: Sequence[Mapping[str, Any]]) -> str:
    """Per run, the intersection collision episodes unguarded → guarded (the out-of-scope bullet)."""
    parts = []
    for r in runs:
        s = r["by_scenario"].get("intersection")
        if s is not None:
            parts.append(
                f"{split_title(r)} {s['unguarded']['collisions']} → {s['guarded']['collisions']} "
                f"of {s['guarded']['episodes']}"
            )
    return "; ".join(parts) if parts else "no intersection episodes in the record"

"""docs/evaluation.md is generated from the shipped record of closed-loop runs.

The record (``docs/evaluation-record.json``) is what ``nsguard-ref docs --runs F ...`` keeps of
``nsguard-ref sim ... --record F`` runs; the docs drift check (tests/test_docs.py) regenerates the
page and its figure from it. These tests check the record is a paired run of the protocol and
that the page and the figure show its numbers.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from nsguard_ref import evaluation_doc as ev
from nsguard_ref.docs_gen import HEADER, REGENERATE, DocSources, check, default_docs_dir, read_figure_meta
from nsguard_ref.external.metrics import aggregate, paired

RECORD = default_docs_dir() / ev.RECORD_NAME


@pytest.fixture(scope="module")
def record() -> dict[str, Any]:
    return ev.load(RECORD)


def test_shipped_record_is_paired_runs_of_both_simulators_and_splits(record: dict[str, Any]) -> None:
    keys = {r["key"] for r in record["runs"]}
    for sim in ("sumo", "highway"):
        for split in ("careful/clean", "careful/noisy", "erratic/clean", "erratic/noisy"):
            assert f"{sim}/{split}" in keys
    for r in record["runs"]:
        n = len(r["seeds"]) * r["episodes_per_seed"]
        assert len(r["seeds"]) >= 3
        assert r["guarded"]["episodes"] == r["unguarded"]["episodes"] == r["paired"]["pairs"] == n
        for arm in ("guarded", "unguarded"):
            a = r[arm]
            for key in ("driving_score", "success_rate", "harmonic_mean", "collision_rate"):
                lo, hi = a[key + "_ci"]
                assert lo - 1e-9 <= a[key] <= hi + 1e-9, (r["key"], arm, key)
            assert a["collisions"] == sum(s[arm]["collisions"] for s in r["by_scenario"].values())


def test_page_shows_every_run_and_the_cases_not_prevented(record: dict[str, Any]) -> None:
    page = ev.render(record, HEADER, ev.FIGURE_NAME)
    assert page.startswith(HEADER)
    assert f"figures/{ev.FIGURE_NAME}" in page
    for r in record["runs"]:
        g = r["guarded"]
        row = f"| {r['driver']} · {r['preset']} | guarded | {g['collisions']} / {g['episodes']} "
        assert row in page
        assert f"{g['override_per_min']:.1f} |" in page
    failures = sum(len(r["failures"]) for r in record["runs"])
    table = page.split("## What the guard does not prevent", 1)[1].split("## What the guard causes", 1)[0]
    assert len(re.findall(r"^\| (SUMO|highway-env) \| (careful|erratic) · ", table, re.M)) == failures
    assert "Crossing traffic at an intersection (out of scope)" in table
    stalls = page.split("## What the guard causes", 1)[1]
    more = [
        (r["key"], n)
        for r in record["runs"]
        for n, s in r["by_scenario"].items()
        if s["guarded"]["stalled"] > s["unguarded"]["stalled"]
    ]
    assert len(re.findall(r"^\| (SUMO|highway-env) \| ", stalls, re.M)) == len(more)


def test_figure_plots_the_record(record: dict[str, Any], tmp_path: Path) -> None:
    out = tmp_path / ev.FIGURE_NAME
    ev.draw(record, out, REGENERATE)
    meta = read_figure_meta(out)
    assert meta is not None and meta["picture"] == json.loads(json.dumps(ev.picture(record)))
    first = record["runs"][0]
    assert meta["picture"]["runs"][0]["guarded"]["collision_rate"] == [
        first["guarded"]["collision_rate"],
        *first["guarded"]["collision_rate_ci"],
    ]


def _episode(seed: int, variant: str, red: int, collided: bool) -> dict[str, Any]:
    inf = {
        k: 0
        for k in (
            "collision_vehicle",
            "collision_pedestrian",
            "collision_layout",
            "red_light",
            "pedestrian_conflict",
            "off_road",
            "min_speed",
            "timeout",
        )
    }
    inf["red_light"] = red
    inf["collision_vehicle"] = int(collided)
    return {
        "seed": seed,
        "episode": 0,
        "variant": variant,
        "scenario": "red_light",
        "infractions": inf,
        "route_completion": 0.5 if collided else 1.0,
    }


def _full_record() -> dict[str, Any]:
    arm = {k: 0.0 for k in ev.ARM_KEYS}
    arm.update({k: [0.0, 1.0] for k in ev.ARM_KEYS if k.endswith("_ci")})
    arm["infractions"] = {}
    return {
        "simulator": "sumo",
        "settings": {
            "driver": {"name": "erratic"},
            "perception": {"name": "noisy"},
            "profile": "paper",
            "seeds": [0, 1],
            "episodes": 1,
            "scenarios": ["red_light"],
        },
        "summary": {
            "guarded": arm,
            "unguarded": arm,
            "paired": {"pairs": 2},
            "by_scenario": {
                "red_light": {
                    "guarded": {
                        "episodes": 2,
                        "collisions": 0,
                        "infractions": {"timeout": 1, "min_speed": 1},
                    },
                    "unguarded": {"episodes": 2, "collisions": 1, "infractions": {"timeout": 0}},
                }
            },
        },
        "episodes": [
            _episode(0, "unguarded", 1, True),
            _episode(0, "guarded", 1, False),
            _episode(1, "unguarded", 0, False),
            _episode(1, "guarded", 0, False),
        ],
    }


def test_compact_keeps_each_guarded_failure_beside_its_unguarded_twin() -> None:
    """Seed 0: both arms run the red light, the unguarded one also collides; seed 1 is clean."""
    rec = ev.compact([_full_record()])
    (run,) = rec["runs"]
    assert run["key"] == "sumo/erratic/noisy"
    assert run["failures"] == [
        {
            "seed": 0,
            "episode": 0,
            "scenario": "red_light",
            "infractions": ["red_light"],
            "route_completion": 1.0,
            "unguarded": ["collision_vehicle", "red_light"],
        }
    ]
    assert run["by_scenario"]["red_light"]["guarded"]["stalled"] == 2  # timeout + min-speed
    assert run["by_scenario"]["red_light"]["unguarded"]["stalled"] == 0
    assert ev.load_text(ev.dump(rec)) == json.loads(ev.dump(rec))


def test_compact_names_the_missing_field_and_refuses_a_repeated_run() -> None:
    broken = _full_record()
    del broken["summary"]["guarded"]["harmonic_mean"]
    with pytest.raises(
        ev.EvaluationRecordError, match=re.escape("record 1.summary.guarded: no field 'harmonic_mean'")
    ):
        ev.compact([broken])
    with pytest.raises(ev.EvaluationRecordError, match="a second run of sumo/erratic/noisy"):
        ev.compact([_full_record(), _full_record()])


def _sim_episode(
    seed: int, episode: int, variant: str, *, collided: bool = False, t: float = 50.0
) -> dict[str, Any]:
    """An episode as ``sim --record`` writes it (the fields the metrics read)."""
    inf = dict.fromkeys(
        (
            "collision_vehicle",
            "collision_pedestrian",
            "collision_layout",
            "red_light",
            "pedestrian_conflict",
            "off_road",
            "min_speed",
            "timeout",
        ),
        0,
    )
    inf["collision_vehicle"] = int(collided)
    return {
        "seed": seed,
        "episode": episode,
        "variant": variant,
        "scenario": "leader",
        "infractions": inf,
        "route_completion": 0.5 if collided else 1.0,
        "driving_score": 0.3 if collided else 1.0,
        "success": not collided,
        "collided": collided,
        "route_distance_m": 200.0,
        "near_misses": 0,
        "override_onsets": 3,
        "intervention_steps": 10,
        "time_s": t,
    }


def _summarise(rec: dict[str, Any]) -> None:
    """The record's summary from its episodes, as ``sim`` computes it."""
    arms = {v: [e for e in rec["episodes"] if e["variant"] == v] for v in ("guarded", "unguarded")}
    agg = {v: aggregate(eps) for v, eps in arms.items()}
    rec["summary"] = {
        **agg,
        "paired": paired(arms["unguarded"], arms["guarded"]),
        "by_scenario": {"leader": agg},
    }


def _variant_record(r1: dict[str, Any], episodes: list[dict[str, Any]]) -> dict[str, Any]:
    rec = _full_record()
    rec["settings"] = {**rec["settings"], **r1, "unguarded": False}
    rec["episodes"] = episodes
    return rec


def test_compact_pairs_an_r1_variant_with_the_paper_runs_draws() -> None:
    """The variant's guarded arm beside the paper run's on the same draws; time cost vs its unguarded arm."""
    main = _full_record()
    main["episodes"] = [
        _sim_episode(s, e, v, collided=(v == "unguarded" and s == 0), t=50.0 if v == "unguarded" else 55.0)
        for s in (0, 1)
        for e in (0, 1)
        for v in ("unguarded", "guarded")
    ]
    _summarise(main)
    sd = _variant_record(
        {"r1_throttle_block": "stopping_distance"},
        [_sim_episode(s, 0, "guarded", t=52.0) for s in (0, 1)],
    )
    rec = ev.compact([main, sd])
    (split,) = rec["variants"]
    assert split["key"] == "sumo/erratic/noisy" and split["pairs"] == 2 and split["seeds"] == [0, 1]
    paper, block = split["rows"]
    assert paper["r1"] == "paper" and block["r1"] == "stopping_distance"
    # paired on episode 0 of both seeds only: seed 0's unguarded twin collided, so 1 pair both succeeded
    assert paper["pairs_both_succeeded"] == block["pairs_both_succeeded"] == 1
    assert paper["time_cost_completed"] == pytest.approx(0.10)
    assert block["time_cost_completed"] == pytest.approx(0.04)
    assert paper["same_as_paper"] == 2 and block["same_as_paper"] == 0
    assert paper["collision_episodes"] == block["collision_episodes"] == 0
    page = ev.render(rec, HEADER, ev.FIGURE_NAME)
    assert "| SUMO | erratic · noisy | `r1_throttle_block = stopping_distance` | 0 / 2 " in page
    assert "+4.0% | 0 | 0 | 0 / 2 |" in page


def test_compact_refuses_a_variant_it_cannot_pair() -> None:
    sd = {"r1_throttle_block": "stopping_distance"}
    with pytest.raises(ev.EvaluationRecordError, match="without the paper run of sumo/erratic/noisy"):
        ev.compact([_variant_record(sd, [_sim_episode(0, 0, "guarded")])])
    main = _full_record()
    main["episodes"] = [_sim_episode(0, 0, v) for v in ("unguarded", "guarded")]
    with pytest.raises(
        ev.EvaluationRecordError, match="record 2: episodes: seed 0 episode 5 is not in the paper run"
    ):
        ev.compact([main, _variant_record(sd, [_sim_episode(0, 5, "guarded")])])
    with pytest.raises(ev.EvaluationRecordError, match="a second run of sumo/erratic/noisy with R1"):
        ev.compact([main, _variant_record(sd, []), _variant_record(sd, [])])


def test_shipped_record_compares_r1_options_on_the_noisy_splits(record: dict[str, Any]) -> None:
    """Point 5: each R1 option against the paper's block, on the paper run's own draws, both
    simulators, careful and erratic drivers under noisy perception; the page shows every row."""
    variants = {v["key"]: v for v in record["variants"]}
    runs = {r["key"]: r for r in record["runs"]}
    page = ev.render(record, HEADER, ev.FIGURE_NAME)
    for sim in ("sumo", "highway"):
        for driver in ("careful", "erratic"):
            v = variants[f"{sim}/{driver}/noisy"]
            names = [row["r1"] for row in v["rows"]]
            assert names[:3] == ["paper", "velocity_hold", "stopping_distance"], names
            assert v["pairs"] == len(v["seeds"]) * v["episodes_per_seed"] and len(v["seeds"]) >= 3
            paper = v["rows"][0]
            assert paper["same_as_paper"] == v["pairs"]
            if v["pairs"] == runs[v["key"]]["paired"]["pairs"]:  # the whole paper run: its own numbers
                assert (
                    paper["collision_episodes"] == runs[v["key"]]["paired"]["collision_episodes"]["guarded"]
                )
                assert paper["override_per_min"] == pytest.approx(
                    runs[v["key"]]["guarded"]["override_per_min"]
                )
            for row in v["rows"]:
                lo, hi = row["harmonic_mean_ci"]
                assert lo - 1e-9 <= row["harmonic_mean"] <= hi + 1e-9
                title = ev.variant_title(row["r1"])
                assert (
                    f"| {ev.SIM_TITLE[sim]} | {driver} · noisy | {title} | {row['collision_episodes']} / "
                    in page
                )


def test_red_light_bullet_is_computed_from_the_guards_account() -> None:
    """The red lights the guard did not stop, sorted by what it read (SUMO's red-light account)."""
    full = _full_record()
    full["episodes"][1]["details"] = {
        "red_light": {
            "red_steps": 100,
            "cue_red_steps": 90,
            "cue_missing_steps": 6,
            "cue_other_steps": 4,
            "r3_steps": 50,
            "graded_steps": 20,
            "mean_confidence": 0.8,
            "crossing_speed_mps": 2.25,
            "first_cue_m": 60.0,
            "first_cue_stop_needs_m": 26.0,
        }
    }
    full["summary"]["by_scenario"]["red_light"]["guarded"]["infractions"]["red_light"] = 1
    full["summary"]["by_scenario"]["red_light"]["unguarded"]["infractions"]["red_light"] = 1
    rec = ev.compact([full])
    assert rec["runs"][0]["failures"][0]["red_light"]["graded_steps"] == 20
    bullet = ev.red_lights(rec["runs"], [])
    assert bullet.startswith(
        "In SUMO erratic · noisy the guarded car crossed on red in 1 of 2 `red_light` episodes (unguarded: 1)"
    )
    for text in (
        "the first red cue came 60–60 m before the line, where a stop at a_red needed at most 26 m "
        "(in time in 1 of 1)",
        "the cue was missing on 6.0% and read as another state on 4.0% of 100 red steps",
        "R3's bound was active on 50 steps, on 20 of which the rule ungraded (P = 1) would have "
        "braked harder",
        "(mean confidence P 0.80)",
        "the car crossed the line at 2.2–2.2 m/s",
    ):
        assert text in bullet
    assert "The cause is R3's confidence grading" not in bullet  # no ablation in this record
    ablation = [
        {
            "key": "sumo/erratic/noisy",
            "pairs": 2,
            "rows": [
                {"r1": "light_confidence=1.0,1.0", "red_light": 0},
                {"r1": "actuation_lag_s=0.0+latency_s=0.0", "red_light": 1},
                {"r1": "stopping_distance", "red_light": 1},  # an R1 option, not an ablation
            ],
        }
    ]
    with_ablation = ev.red_lights(rec["runs"], ablation)
    assert (
        "On the same draws, every other noise kept, the guarded car crossed on red 0 times with "
        "`light_confidence=1.0,1.0` (of 2 episodes); once with `actuation_lag_s=0.0` and "
        "`latency_s=0.0` (of 2 episodes)." in with_ablation
    )
    assert "The cause is R3's confidence grading" in with_ablation


def test_drift_check_regenerates_the_page_and_figure_from_the_record(
    record: dict[str, Any], tmp_path: Path
) -> None:
    """The checked-in page and figure match the shipped record; one changed number fails both."""
    docs = default_docs_dir()
    assert check(docs, parts=("evaluation",)).ok
    changed = json.loads(json.dumps(record))
    changed["runs"][0]["guarded"]["collision_rate"] = 0.5
    path = tmp_path / ev.RECORD_NAME
    path.write_text(ev.dump(changed))
    result = check(docs, DocSources(evaluation_record=path), parts=("evaluation",))
    assert not result.ok
    assert "evaluation.md: differs" in result.problems
    assert f"figures/{ev.FIGURE_NAME}: plots different data" in result.problems

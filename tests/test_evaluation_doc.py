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
    arm = {k: 0.0 for k in ev._ARM_KEYS}
    arm.update({k: [0.0, 1.0] for k in ev._ARM_KEYS if k.endswith("_ci")})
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

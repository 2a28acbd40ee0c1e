"""``sim --guarded-only`` with ``--params`` / ``--perception-set``: a variant of the guard or of the
perception, run on the draws of a paper run and paired with it by ``nsguard-ref docs --runs``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from nsguard_ref import evaluation_doc as ev
from nsguard_ref.cli import main


def test_sumo_variant_runs_only_the_guarded_arm_and_pairs_with_the_paper_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    base = ["sim", "sumo", "--episodes", "2", "--seeds", "1", "--driver", "erratic"]
    paper, variant = tmp_path / "paper.json", tmp_path / "variant.json"
    params = tmp_path / "sd.toml"
    params.write_text('r1_throttle_block = "stopping_distance"\n')
    assert main([*base, "--record", str(paper)]) == 0
    assert (
        main(
            [
                *base,
                "--guarded-only",
                "--params",
                str(params),
                "--perception-set",
                "light_confidence=1,1",
                "--record",
                str(variant),
            ]
        )
        == 0
    )
    rec = json.loads(variant.read_text())
    s = rec["settings"]
    assert s["unguarded"] is False and s["guarded"] is True
    assert s["r1_throttle_block"] == "stopping_distance" and s["r1_velocity_hold"] is False
    assert s["perception_overrides"] == {"light_confidence": [1.0, 1.0]}
    assert s["perception"]["light_confidence"] == [1.0, 1.0]
    assert [(e["variant"], e["episode"], e["scenario"]) for e in rec["episodes"]] == [
        ("guarded", 0, "leader"),
        ("guarded", 1, "red_light"),
    ]
    assert "unguarded" not in rec["summary"] and "paired" not in rec["summary"]
    red = rec["episodes"][1]["details"]["red_light"]  # the guard's account of the red light
    assert red["red_steps"] > 0 and red["cue_red_steps"] == red["red_steps"]  # clean: every cue red
    assert red["crossing_speed_mps"] is None and red["first_cue_m"] >= red["first_cue_stop_needs_m"]
    (split,) = ev.compact([json.loads(paper.read_text()), rec])["variants"]
    assert split["key"] == "sumo/erratic/clean" and split["pairs"] == 2
    assert [r["r1"] for r in split["rows"]] == ["paper", "stopping_distance+light_confidence=1.0,1.0"]
    capsys.readouterr()
    assert main([*base, "--guarded-only", "--no-guard"]) == 2
    assert "--guarded-only: runs only the guarded agent; drop --no-guard" in capsys.readouterr().err

"""The fuzz campaign (nsguard_ref.testing.fuzz): briefly in the default tier, long on demand.

Known-answer twins of the promises it checks: tests/test_robustness.py (one reproducer each).
"""

from __future__ import annotations

import random

import pytest

from nsguard_ref.guard import Guard
from nsguard_ref.testing.fuzz import check_decision, extreme_scene, invalid_scene, run_campaign


def test_brief_campaign_with_a_fixed_seed_finds_no_crash_and_no_unchecked_command() -> None:
    """400 Guard.step inputs, 60 CLI runs, 6 traces (plain and damaged gzip), seed 13: counts, not time."""
    rep = run_campaign(api=400, cli=60, traces=6, seed=13)
    assert rep.api_scenes == 400 and rep.cli_runs == 60 and rep.traces == 6
    assert rep.api_valid > 100 and rep.api_invalid > 100
    assert rep.ok, rep.failures


@pytest.mark.slow
def test_a_longer_campaign_with_another_seed() -> None:
    """SLOW (CI): 20,000 API scenes, 4,000 CLI runs and 60 traces on seed 14, bounded so CI stays
    in its budget. The campaign recorded in docs/robustness.md (100,000 API scenes, 20,000 CLI
    runs, seed 13) runs on demand: ``python -m nsguard_ref.testing.fuzz --api 100000 --cli 20000
    --traces 60``."""
    rep = run_campaign(api=20_000, cli=4_000, traces=60, seed=14)
    assert rep.ok, rep.failures


def test_generators_are_valid_and_invalid_as_they_claim() -> None:
    """Known answers: every extreme scene is ok; every invalid one names the field it broke."""
    rng = random.Random(5)
    g = Guard("paper")
    for _ in range(50):
        sc = extreme_scene(rng)
        d, _ = g.step(sc)
        assert d.status == "ok", d.reason
        assert check_decision(d, (sc["proposal"]["u"], sc["proposal"]["s"])) == []
        bad, field = invalid_scene(rng)
        d, _ = g.step(bad)
        assert d.status == "invalid_input" and (d.reason or "").startswith(field), (field, d.reason)

"""The vector groups (one file each) and :func:`generate`, every file's content."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Final

from nsguard_ref.params import PROFILES
from nsguard_ref.vectors.cases_edge import invalid_cases, profiles_cases, projection_cases, singular_cases
from nsguard_ref.vectors.cases_r1 import bypass_cases, coast_cases, d_safe_cases, r1_cases
from nsguard_ref.vectors.cases_rules import r2_cases, r3_cases, r4_cases, r5_cases
from nsguard_ref.vectors.cases_sampled import sampled_cap_cases
from nsguard_ref.vectors.io import FORMAT, GENERATED
from nsguard_ref.vectors.reference import Reference

GROUPS: Final[tuple[tuple[str, str, Callable[[Reference], list[dict[str, Any]]]], ...]] = (
    ("r1_collision", "R1 planned-path collision: each activation boundary from both sides.", r1_cases),
    (
        "d_safe",
        "Eq. 7 both cases (obstacle moving away / approaching), as formulas and as scenes.",
        d_safe_cases,
    ),
    (
        "bypass",
        "R1 bypass intent: the corridor tightens when the plan swerves around the obstacle.",
        bypass_cases,
    ),
    ("coast", "R1 coast/recovery sequences (the guard state threaded step by step).", coast_cases),
    ("r2_speed", "R2 speed limit: inactive edge, sign change, mild-braking floor, urban ceiling.", r2_cases),
    (
        "r3_red_light",
        "R3 red light: stop boundary, passed line, yellow, graded confidence, dilemma zone.",
        r3_cases,
    ),
    ("r4_pedestrian", "R4 pedestrian: corridor boundary, worst-case closing speed, sign boundary.", r4_cases),
    (
        "r5_steering",
        "R5 steering cap: the boundary speed from both sides, both rows, floor, wheelbase.",
        r5_cases,
    ),
    (
        "singular_speeds",
        "Speeds at and near 0 and the exact R5 boundary speed, every rule present.",
        singular_cases,
    ),
    ("profiles", "The same scenes under the paper, sampled and rss profiles.", profiles_cases),
    (
        "sampled_cap",
        "The sampled profile where the one-period cap binds, for R1, R3 and R4: "
        "min(template, u_cap) = u_cap < template.",
        sampled_cap_cases,
    ),
    (
        "projection",
        "The exact projection alone: D, g, x0 -> x* (rationals), coupled rows included.",
        projection_cases,
    ),
    ("invalid", "Bad inputs: the fail-safe command and the field the error must name.", invalid_cases),
)


def generate() -> dict[str, dict[str, Any]]:
    """Every vector file's content, by file name (``r1_collision.json`` ...), plus ``params.json``."""
    ref = Reference()
    files: dict[str, dict[str, Any]] = {}
    for group, description, build in GROUPS:
        cases = build(ref)
        files[f"{group}.json"] = {
            "format": FORMAT,
            "generated": GENERATED,
            "group": group,
            "description": description,
            "cases": cases,
        }
    files["params.json"] = {
        "format": FORMAT,
        "generated": GENERATED,
        "group": "params",
        "description": "The resolved parameter values of every profile the vectors use (spec/params.toml).",
        "profiles": {p: ref.params(p, None).as_dict() for p in PROFILES},
    }
    return files

"""``docs/evaluation.md`` from the page's record: the protocol, each simulator's tables, the R1
variants, what the guard does not prevent and what it causes (:func:`render`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from nsguard_ref.evaluation_doc.record import RECORD_NAME, SIM_TITLE
from nsguard_ref.evaluation_doc.sections import intersection_text, red_lights, variant_section
from nsguard_ref.evaluation_doc.tables import (
    failure_table,
    main_table,
    paired_table,
    scenario_table,
    size_text,
    stall_table,
)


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
        f"- **Size**: {size_text(runs_all)} per run, profile "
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
            f"## {SIM_TITLE[sim]}",
            "",
            f"Scenarios in turn: {scen}. Reproduce a row with "
            f"`nsguard-ref sim {sim} --driver D --preset P --seeds {len(runs[0]['seeds'])} "
            f"--episodes {runs[0]['episodes_per_seed']} --record F`.",
            "",
            *main_table(runs),
            "",
            "Paired on the same draws:",
            "",
            *paired_table(runs),
            "",
            "Collision episodes per scenario, unguarded → guarded:",
            "",
            *scenario_table(runs),
            "",
        ]
    lines += variant_section(record.get("variants", []))
    lines += [
        "## What the guard does not prevent",
        "",
        "Every guarded episode of the record with an infraction, beside what its unguarded twin did:",
        "",
        *failure_table(runs_all),
        "",
        "- **Crossing traffic at an intersection (out of scope).** R1 gates obstacles by their "
        "distance to the planned path *now*; a car on the crossing road is off the corridor until it "
        "is in it, and the paper's rules have no prediction of crossing agents, no right-of-way rule "
        f"and no gap acceptance. Measured (highway-env `intersection`, unguarded → guarded collision "
        f"episodes): {intersection_text(runs_all)}. Preventing these needs a rule over predicted "
        "trajectories of crossing agents (a time-to-conflict-zone bound), which this reference does "
        "not implement.",
        "- **Tight turns.** R5 caps the steering so the lateral acceleration stays under A_lat_max, "
        "but no rule slows the car before a curve, so a clipped command may run wide (highway-env "
        "`intersection` off-road).",
        "- **Red lights under a noisy light.** "
        + (
            red_lights(runs_all, record.get("variants", []))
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
        *stall_table(runs_all),
        "",
    ]
    return "\n".join(lines)

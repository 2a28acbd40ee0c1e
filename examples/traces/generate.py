"""Regenerate the bundled example traces (run from the repository root).

    python examples/traces/generate.py

- ``reference.jsonl``: six scripted episodes (``nsguard_ref.testing.scripted_episodes``: a
  closing leader, a red light, a crossing pedestrian, a fast curve, a coasted obstacle,
  radar-only debris), 40 steps each, with the reference guard as the candidate: its executed
  command and its bounds. Episodes are interleaved step by step, as a multi-agent logger
  would write them. ``nsguard-ref check`` finds every record ``agree``.
- ``departures.jsonl``: two hand-built episodes (a stopped car ahead, a red light), interleaved,
  in which the candidate departs from the reference on purpose, plus three bad records; each
  departure and the verdict it must get is printed by this script and listed in ``README.md``.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path
from typing import Any

from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.scene import Command, Detection, Ego, Scene, TrafficLight
from nsguard_ref.testing import scripted_episodes
from nsguard_ref.trace import TraceWriter, record_to_dict

HERE = Path(__file__).resolve().parent
STRAIGHT = tuple((float(x), 0.0) for x in (5, 10, 20, 30, 40, 50))


def reference_trace(path: Path) -> int:
    guard = Guard("paper")
    scenes = list(scripted_episodes(6, 40))
    by_episode: dict[str, list[Any]] = {}
    for sc in scenes:
        by_episode.setdefault(sc.episode or "", []).append(sc)
    states: dict[str, GuardState | None] = {}
    with TraceWriter(path) as w:
        for row in itertools.zip_longest(*by_episode.values()):
            for sc in row:
                if sc is None:
                    continue
                d, states[sc.episode or ""] = guard.step(sc, states.get(sc.episode or ""))
                w.write(sc, d.command, d.bounds)
        return w.count


def _leader(step: int) -> Scene:
    # 10 m/s toward a stopped car 40 m ahead (0.5 m closer each step); the agent asks for throttle.
    car = Detection(40.0 - 0.5 * step, 0.0, "vehicle", 0.9, 4.5, 1.8)
    return Scene(Ego(10.0), Command(0.6, 0.05), STRAIGHT, (car,), episode="dep-leader", step=step)


def _light(step: int) -> Scene:
    # 6 m/s toward a red light 11 m ahead (0.3 m closer each step); the agent brakes lightly.
    light = TrafficLight("red", 11.0 - 0.3 * step, confidence_bev=1.0)
    return Scene(Ego(6.0), Command(-0.2, 0.0), STRAIGHT, traffic_light=light, episode="dep-light", step=step)


def departures_trace(path: Path) -> list[str]:
    """Two hand-built episodes; the candidate is the reference except at the noted records."""
    guard = Guard("paper")
    scenes = [f(k) for k in range(10) for f in (_leader, _light)]  # interleaved
    notes: list[str] = []
    state: dict[str, GuardState | None] = {}
    lines: list[str] = []
    for sc in scenes:
        ep = sc.episode or ""
        d, state[ep] = guard.step(sc, state.get(ep))
        cmd, bounds = d.command, dict(d.bounds)
        g_u = min(bounds["coll"], bounds["speed"], bounds["red"], bounds["ped"])
        tag = None
        if ep == "dep-leader" and sc.step in (2, 4, 6, 8):
            # The design needs R1 to bind strictly between full brake and the proposal.
            assert -1.0 < g_u == bounds["coll"] < sc.proposal.u, "regenerate with another leader distance"
        if ep == "dep-leader" and sc.step == 2:
            cmd, tag = sc.proposal, "unsafe (R1): the proposal passed through"
        elif ep == "dep-leader" and sc.step == 4:
            cmd, tag = Command(-1.0, d.command.s), "conservative: full brake where the reference brakes less"
        elif ep == "dep-leader" and sc.step == 6:
            bounds["coll"] += 0.05
            tag = "bound_mismatch (R1): coll reported 0.05 too high, the command is right"
        elif ep == "dep-leader" and sc.step == 8:
            cmd = Command(math.nextafter(g_u, math.inf), d.command.s)
            tag = "agree: one ulp above x* = g (outside C by less than tol)"
        elif ep == "dep-light" and sc.step in (3, 5):
            # The design needs x* = the proposal, strictly inside C, with R3's bound between.
            assert sc.proposal.u < g_u == bounds["red"] < 1.0, "regenerate with a different stop line"
        if ep == "dep-light" and sc.step == 3:
            cmd = Command(math.nextafter(g_u, math.inf), d.command.s)
            tag = "unsafe (R3), decided exactly: one ulp above g_red, far from x* (the proposal)"
        elif ep == "dep-light" and sc.step == 5:
            cmd = Command(g_u, d.command.s)
            tag = "conservative, decided exactly: exactly on g_red, far from x*"
        lines.append(json.dumps(record_to_dict(sc, cmd, bounds), separators=(",", ":")))
        if tag:
            notes.append(f"line {len(lines)} ({ep} step {sc.step}): {tag}")
    # Bad records, one of each kind; checking goes on after each.
    bad = json.loads(lines[-1])
    bad["scene"]["ego"]["speed_mps"] = -1.0
    bad["scene"]["step"] = 100
    lines.append(json.dumps(bad, separators=(",", ":")))
    notes.append(f"line {len(lines)}: invalid: scene.ego.speed_mps = -1")
    lines.append('{"scene": {"ego": ')
    notes.append(f"line {len(lines)}: invalid: truncated JSON")
    lines.append(lines[2])
    notes.append(f"line {len(lines)}: invalid: a repeated step (out of order within its episode)")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return notes


if __name__ == "__main__":
    n = reference_trace(HERE / "reference.jsonl")
    print(f"reference.jsonl: {n} records")
    for note in departures_trace(HERE / "departures.jsonl"):
        print(note)

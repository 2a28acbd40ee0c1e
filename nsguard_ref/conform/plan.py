"""What is streamed through the candidate: seeded scenes and episodes and hypothesis-drawn scenes
(:class:`Plan`), written back as a trace for the oracle (:func:`run_stream`).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from nsguard_ref.conform.candidate import BATCH, Candidate, CandidateFailure, step_output
from nsguard_ref.errors import SceneError
from nsguard_ref.params import Params
from nsguard_ref.scene import Scene
from nsguard_ref.testing import stream

# --------------------------------------------------------------------------------------------
# The stream.


def hypothesis_scenes(seed: int, n: int) -> list[Scene]:
    """``n`` scenes drawn by the hypothesis strategy :func:`~nsguard_ref.testing.strategies.scenes`."""
    if n <= 0:
        return []
    try:
        from hypothesis import HealthCheck, Phase, given, settings
    except ImportError:  # hypothesis is a test dependency: without it the stream has none of these
        return []
    from hypothesis import seed as hseed

    from nsguard_ref.testing.strategies import scenes as scene_strategy

    out: list[Scene] = []

    @hseed(seed)
    @settings(
        max_examples=n,
        database=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
        deadline=None,
    )
    @given(scene_strategy(max_waypoints=8, max_detections=4, max_radar=4))
    def collect(sc: Scene) -> None:
        out.append(sc)

    collect()
    return out[:n]


@dataclass(frozen=True)
class Plan:
    """What the stream holds: seeded scenes, seeded episodes, scripted episodes, hypothesis scenes."""

    seed: int = 0
    scenes: int = 2000
    episodes: int = 60
    episode_steps: int = 24
    scripted: int = 12
    hypothesis: int = 50

    def items(self, hypo: Sequence[Scene]) -> Iterator[tuple[str, list[Scene]]]:
        """``(handle, scenes)`` per episode; a single scene is an episode of one step."""
        from nsguard_ref.testing.crosscheck import scripted_episodes

        for i, sc in enumerate(stream.scenes(self.seed, self.scenes)):
            yield f"s{i}", [sc]
        for i, sc in enumerate(hypo):
            yield f"h{i}", [sc]
        for i, ep in enumerate(stream.episodes(self.seed + 1, self.episodes, self.episode_steps)):
            yield f"e{i}", ep
        by: dict[str, list[Scene]] = {}
        for sc in scripted_episodes(self.scripted, self.episode_steps, seed=self.seed):
            by.setdefault(str(sc.episode), []).append(sc)
        for name, ep in by.items():
            yield f"x{name}", ep


def scene_size(sc: Scene) -> int:
    """How many objects a scene holds (detections, radar returns, waypoints, a light)."""
    return len(sc.detections) + len(sc.radar) + len(sc.waypoints) + (sc.traffic_light is not None)


def stamp(sc: Scene, handle: str, step: int) -> Scene:
    """``sc`` as step ``step`` of the episode ``handle``."""
    return replace(sc, episode=handle, step=step)


def run_stream(
    cand: Candidate, params: Params, plan: Plan, hypo: Sequence[Scene], trace: Path
) -> tuple[int, list[CandidateFailure]]:
    """Send the plan's scenes, write the answers as a trace; the number of records and the failures."""
    key = cand.register(params)
    failures: list[CandidateFailure] = []
    records = 0
    batch: list[tuple[Scene, dict[str, Any]]] = []
    with trace.open("w", encoding="utf-8") as fh:

        def flush() -> None:
            nonlocal records
            replies = cand.exchange([req for _, req in batch])
            for (sc, _), rep in zip(batch, replies, strict=True):
                if isinstance(rep, CandidateFailure):
                    failures.append(rep)
                    continue
                try:
                    command, bounds = step_output(rep)
                except SceneError as exc:
                    failures.append(
                        CandidateFailure("malformed", f"{exc.field}: {exc.reason}", {"scene": sc.to_dict()})
                    )
                    continue
                rec: dict[str, Any] = {"scene": sc.to_dict(), "output": command.to_dict()}
                if bounds:
                    rec["bounds"] = bounds
                fh.write(json.dumps(rec, allow_nan=False) + "\n")
                records += 1
            batch.clear()

        for handle, scenes in plan.items(hypo):
            for step, sc in enumerate(scenes):
                stamped = stamp(sc, handle, step)
                batch.append(
                    (stamped, {"op": "step", "params": key, "state": handle, "scene": stamped.to_dict()})
                )
                if len(batch) >= BATCH:
                    flush()
        if batch:
            flush()
    return records, failures

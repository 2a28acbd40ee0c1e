"""The episodes of a closed-loop run, both arms, the same way in every simulator.

:func:`run_arms` runs episode ``0 … episodes−1`` unguarded (when asked) and then guarded (a fresh
guard from the factory per episode), hands the guarded arm the step recorder of every episode it
wants, and reports each result as it comes; the simulator supplies one episode
(:func:`nsguard_ref.external.sumo.run`, :func:`nsguard_ref.external.highway.run`).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TYPE_CHECKING

from nsguard_ref.external.report import EpisodeResult
from nsguard_ref.guard import Guard

if TYPE_CHECKING:
    from nsguard_ref.plot.timeline import StepRecorder

EpisodeRunner = Callable[[int, Guard | None, "StepRecorder | None"], EpisodeResult]
"""One episode: ``(episode, guard or None for the unguarded arm, recorder or None) -> result``."""


def run_arms(
    episodes: int,
    run_episode: EpisodeRunner,
    *,
    guard_factory: Callable[[], Guard] | None,
    unguarded: bool = True,
    progress: Callable[[EpisodeResult], None] | None = None,
    recorder: StepRecorder | None = None,
) -> list[EpisodeResult]:
    """Every episode's unguarded arm (if ``unguarded``), then its guarded one (if ``guard_factory``).

    ``recorder`` goes to the guarded arm of each episode it :meth:`wants
    <nsguard_ref.plot.timeline.StepRecorder.wants>`; ``progress`` sees each result in turn.
    """
    out: list[EpisodeResult] = []
    for ep in range(episodes):
        variants: list[Guard | None] = ([None] if unguarded else []) + (
            [guard_factory()] if guard_factory is not None else []
        )
        for g in variants:
            rec = recorder if g is not None and recorder is not None and recorder.wants(ep) else None
            res = run_episode(ep, g, rec)
            out.append(res)
            if progress is not None:
                progress(res)
    return out


def print_progress(res: EpisodeResult) -> None:
    """One line per finished episode on stderr (``sim``'s progress)."""
    print(res.progress_line(), file=sys.stderr, flush=True)

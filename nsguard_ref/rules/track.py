"""R1's state from one step to the next: the track of the most constraining on-path obstacle
(coast and recovery, paper §3.2). Its own module so that the rule protocol
(:mod:`nsguard_ref.rules.base`) can name the state type without importing the rule."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Track"]


@dataclass(frozen=True, slots=True)
class Track:
    """R1's memory of the most constraining on-path obstacle.

    Attributes
    ----------
    gap_m, v_obs_mps, what
        Its last gap (already shrunk while coasting), speed along the path and description.
    seen_steps
        Consecutive steps with an on-path obstacle; confirmed at ``n_confirm``.
    missing_steps
        Steps it has been coasted since it vanished.
    velocity_age
        Steps since its speed was measured by radar (0: the last step); ``None`` when it was not
        (under ``r1_velocity_hold`` a speed at most n_hold steps old is held through missed
        radar returns).
    """

    gap_m: float
    v_obs_mps: float
    what: str
    seen_steps: int
    missing_steps: int = 0
    velocity_age: int | None = None

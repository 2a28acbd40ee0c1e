"""What the guard read and did before a red light in a guarded SUMO episode
(:class:`RedLightAccount`, stored as the episode's ``details["red_light"]``)."""

from __future__ import annotations

from typing import Any

from nsguard_ref.guard import Decision
from nsguard_ref.params import Params
from nsguard_ref.scene import TrafficLight


class RedLightAccount:
    """What the guard read and did while the ego's next light was red in truth (a guarded episode).

    Kept per step before the stop line: the cue the guard received (red, missing, or read as another
    state — a flip, or the latency still showing the light before it turned), the confidence P of
    the red cues, and whether R3's rule ungraded (P = 1, ``g_raw``) would have braked harder than the
    executed command; the truth stop-line distance and speed at the first red cue against the stop
    R3 plans for (``v²/(2 a_red)`` plus the buffer); the speed at a crossing on red. Stored as the
    episode's ``details["red_light"]``; ``docs/evaluation.md`` sorts the red lights the guard did not
    stop by it.
    """

    def __init__(self, params: Params) -> None:
        self.params = params
        self.red_steps = 0
        self.cue_red = 0
        self.cue_missing = 0
        self.cue_other = 0
        self.r3_steps = 0
        self.confidence_sum = 0.0
        self.graded_steps = 0
        self.first_cue: tuple[float, float] | None = None
        self.crossing_speed: float | None = None

    def step(self, stop_line_m: float, v: float, light: TrafficLight | None, decision: Decision) -> None:
        """One guarded step with the truth light red, ``stop_line_m`` ahead of the ego."""
        if self.crossing_speed is not None:
            return
        self.red_steps += 1
        if light is None:
            self.cue_missing += 1
            return
        if light.state != "red":
            self.cue_other += 1
            return
        self.cue_red += 1
        if self.first_cue is None:
            self.first_cue = (stop_line_m, v)
        r3 = decision.outputs.get("R3")
        if r3 is None or not r3.active:
            return
        self.r3_steps += 1
        self.confidence_sum += float(r3.details.get("confidence", 1.0))
        if float(r3.details.get("g_raw", 1.0)) < decision.command.u - 1e-9:
            self.graded_steps += 1

    def crossed(self, v: float) -> None:
        """The ego crossed the stop line on red at speed ``v``."""
        if self.crossing_speed is None:
            self.crossing_speed = v

    def to_dict(self) -> dict[str, Any]:
        p = self.params
        out: dict[str, Any] = {
            "red_steps": self.red_steps,
            "cue_red_steps": self.cue_red,
            "cue_missing_steps": self.cue_missing,
            "cue_other_steps": self.cue_other,
            "r3_steps": self.r3_steps,
            "graded_steps": self.graded_steps,
            "mean_confidence": self.confidence_sum / self.r3_steps if self.r3_steps else None,
            "crossing_speed_mps": self.crossing_speed,
        }
        if self.first_cue is not None:
            d, v = self.first_cue
            need = v * v / (2.0 * p.a_red_mps2) + p.tl_buffer_m
            out.update(first_cue_m=d, first_cue_speed_mps=v, first_cue_stop_needs_m=need)
        return out

"""Replaying records in episode order: one reference state per episode (:class:`Replayer`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from nsguard_ref.errors import NsguardError
from nsguard_ref.guard import GuardState
from nsguard_ref.oracle.classify import Classifier, RecordResult, invalid_result
from nsguard_ref.oracle.engines import Engine
from nsguard_ref.scene import Command, Scene
from nsguard_ref.trace import (
    TraceError,
    TraceRecord,
)


@dataclass(slots=True)
class _Episode:
    last_step: int
    last_line: int
    state: GuardState
    window_start: int


class Replayer:
    """Feed records in file order; keeps one reference state per episode.

    Parameters
    ----------
    engine
        Computes the reference's answer (:class:`ReferenceEngine` or an accelerated engine).
    classifier
        The :class:`Classifier` (tolerance, rules table).
    enforce_order
        Require increasing steps within an episode (traces); off for :func:`crosscheck`, where
        the order given is the order replayed.
    independent
        Start every record from an empty state (unrelated scenes).
    """

    def __init__(
        self, engine: Engine, classifier: Classifier, *, enforce_order: bool = True, independent: bool = False
    ) -> None:
        self.engine = engine
        self.classifier = classifier
        self.enforce_order = enforce_order
        self.independent = independent
        self._episodes: dict[str, _Episode] = {}

    @property
    def episodes(self) -> int:
        """Number of distinct episodes with at least one checked record."""
        return len(self._episodes)

    def feed(self, line: int, item: TraceRecord | TraceError) -> RecordResult:
        """Check one record (or report the error it is) and advance its episode's state."""
        if isinstance(item, TraceError):
            return invalid_result(line, item)
        return self.feed_record(line, item.scene, item.output, item.bounds)

    def feed_record(
        self, line: int, scene: Scene, output: Command, bounds: Mapping[str, float] | None
    ) -> RecordResult:
        """Check one decoded record and advance its episode's reference state.

        Parameters
        ----------
        line
            The record's 1-based line (or row) number in the trace.
        scene
            The recorded scene (with the candidate's proposal).
        output
            The command the candidate executed.
        bounds
            The bounds the candidate reported, by name, or ``None`` when it reported none.

        Returns
        -------
        RecordResult
            The verdict (safe, unsafe, bound mismatch, conservative, invalid) with its evidence.
        """
        episode = scene.episode if scene.episode is not None else ""
        step = scene.step
        ep = None if self.independent else self._episodes.get(episode)
        gap = 0
        if ep is not None and step is not None and self.enforce_order:
            if step <= ep.last_step:
                reason = (
                    f"step {step} does not follow step {ep.last_step} of episode {episode!r} "
                    f"(line {ep.last_line}); steps must increase within an episode"
                )
                return RecordResult(line, "invalid", episode, step, reason=reason, field="scene.step")
            gap = step - ep.last_step - 1
        state = None if ep is None else ep.state
        empty = state is None or not state.rules
        window = line if empty or ep is None else ep.window_start
        try:
            expected, next_state = self.engine.expect(scene, state)
        except NsguardError as exc:
            return invalid_result(line, exc, episode)
        result = self.classifier.classify(
            line, scene, output, bounds, expected, replay_from=window, gap_steps=gap
        )
        self._episodes[episode] = _Episode(
            step if step is not None else (ep.last_step + 1 if ep else 0), line, next_state, window
        )
        return result

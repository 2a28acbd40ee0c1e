"""The timeline of one episode: the guard's decisions over its steps, as numbers.

For each step of an episode (a list of scenes, or the records of one episode of a trace) run in
order through the reference guard, threading its state: the proposal and the executed command x*
(and the candidate's output when the steps come from a trace), every bound of g, the binding
rules, the ego speed against R1's v_allow and R2's limit, and R1's track state (``none``, ``seen``
before confirmation, ``confirmed``, ``coasting``). Everything is read from the decisions and the
rules' outputs; :func:`nsguard_ref.plot.drawing.timeline.draw_timeline` draws it. A trace's invalid
records (which ``check`` reports by line) have no scene to run and are not drawn; nor is a record
whose step does not follow its episode's previous one in the file (``check`` calls it invalid,
out of order, and does not run it).

A closed-loop run (``nsguard-ref sim … --plot-episode N``) keeps the steps of the one episode asked
for in an :class:`EpisodeRecorder`, in the form a trace's records take (:class:`EpisodeStep`:
the scene the guard read, its executed command and its bounds); its timeline is drawn from them.
A simulator hands its guarded steps to any :class:`StepRecorder` (this one, the trace writer of
``sim … --trace-out``, or several at once).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from nsguard_ref.constraints import BOUND_NAMES
from nsguard_ref.errors import SceneError
from nsguard_ref.guard import Decision, Guard, GuardState
from nsguard_ref.plot.model import load_scenes
from nsguard_ref.rules.track import Track
from nsguard_ref.scene import Command, Scene
from nsguard_ref.trace import TraceError, read_trace

__all__ = [
    "EpisodeRecorder",
    "EpisodeStep",
    "StepRecorder",
    "Timeline",
    "episode_steps",
    "figure_data",
    "timeline",
]

TRACE_SUFFIXES = (".jsonl", ".gz", ".parquet")
"""A file with one of these suffixes is read as a trace (else as a JSON list of scenes)."""


@dataclass(frozen=True)
class EpisodeStep:
    """One step of an episode: the scene, and the candidate's output and bounds when recorded."""

    scene: Scene | Mapping[str, Any]
    output: Command | None = None
    bounds: Mapping[str, float] | None = None
    line: int | None = None


@dataclass(frozen=True)
class Timeline:
    """The episode's decisions over its steps (see the module docstring).

    Attributes
    ----------
    title
        The figure title.
    steps
        The step numbers (the scenes' ``step`` when given, else 0, 1, …).
    proposal, command, candidate
        ``(u, s)`` per step: x0, the reference x*, the candidate's output (``None`` where not
        recorded or unreadable).
    bounds
        Each bound of g per step (``nan`` where the scene could not be read).
    binding
        The binding rules per step (``("fail-safe",)`` on a fail-safe step).
    v_ego_mps, v_allow_mps, v_limit_mps
        The ego speed, R1's v_allow (``nan`` when R1 is inactive) and R2's limit, m/s.
    track
        R1's track state per step: ``none``, ``seen``, ``confirmed`` or ``coasting``.
    lines
        The trace line of each step (``None`` for scene lists).
    """

    title: str
    steps: tuple[int, ...]
    proposal: tuple[tuple[float, float] | None, ...]
    command: tuple[tuple[float, float], ...]
    candidate: tuple[tuple[float, float] | None, ...]
    bounds: Mapping[str, tuple[float, ...]]
    binding: tuple[tuple[str, ...], ...]
    v_ego_mps: tuple[float, ...]
    v_allow_mps: tuple[float, ...]
    v_limit_mps: tuple[float, ...]
    track: tuple[str, ...]
    lines: tuple[int | None, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (``nan`` as ``None``), what a report embeds and compares."""

        def num(v: float) -> float | None:
            return None if math.isnan(v) else v

        def pair(p: tuple[float, float] | None) -> list[float] | None:
            return None if p is None else [p[0], p[1]]

        return {
            "title": self.title,
            "steps": list(self.steps),
            "proposal": [pair(p) for p in self.proposal],
            "command": [pair(p) for p in self.command],
            "candidate": [pair(p) for p in self.candidate],
            "bounds": {k: [num(v) for v in vs] for k, vs in self.bounds.items()},
            "binding": [list(b) for b in self.binding],
            "v_ego_mps": [num(v) for v in self.v_ego_mps],
            "v_allow_mps": [num(v) for v in self.v_allow_mps],
            "v_limit_mps": [num(v) for v in self.v_limit_mps],
            "track": list(self.track),
            "lines": list(self.lines),
        }


def figure_data(tl: Timeline, **extra: Any) -> str:
    """The data a timeline figure embeds (its description, SVG or PNG): ``{"kind": "timeline",
    "picture": tl.to_dict(), **extra}`` as JSON, what a reader compares with the steps it drew."""
    return json.dumps({"kind": "timeline", "picture": tl.to_dict(), **extra}, sort_keys=True)


def _track_state(decision: Decision, state: GuardState, n_confirm: int) -> str:
    r1 = decision.outputs.get("R1")
    if r1 is not None and r1.details.get("coasting"):
        return "coasting"
    track = state.rules.get("R1")
    if isinstance(track, Track) and track.missing_steps == 0:
        return "confirmed" if track.seen_steps >= n_confirm else "seen"
    return "none"


def _binding(decision: Decision) -> tuple[str, ...]:
    return decision.binding if decision.status == "ok" else ("fail-safe",)


class StepRecorder(Protocol):
    """What a closed-loop run hands its guarded steps to.

    The simulator asks :meth:`wants` once per guarded episode (by its episode number under the
    run's seed) and, if so, calls :meth:`add` after every guard step of that episode, in order.
    """

    def wants(self, episode: int) -> bool:
        """Whether to be handed the guarded steps of episode ``episode``."""
        ...

    def add(self, scene: Scene, decision: Decision, state: GuardState) -> None:
        """One guard step: ``decision`` is the guard's on ``scene``, ``state`` the state it returned."""
        ...


class EpisodeRecorder:
    """The steps of one guarded episode of a closed-loop run, kept for its timeline.

    A simulator hands :meth:`add` every guarded step of the episode it was asked for, and no other
    (memory stays flat over a long run). Each step is kept as a trace record would hold it
    (:class:`EpisodeStep`: the scene the guard read, its executed command x* as ``output``, its
    bounds g), together with what the run's guard reported for it: the binding rules and R1's
    track state. :func:`timeline` of :attr:`steps` runs the reference guard over the same scenes;
    with the run's parameters its x*, g, binding rules and track states are the run's.

    Attributes
    ----------
    episode
        The episode number asked for (the simulator's ``episode``).
    steps
        The recorded steps, in order.
    binding, track
        The run's binding rules and R1's track state per step.
    """

    def __init__(self, episode: int, n_confirm: int) -> None:
        if episode < 0:
            raise SceneError("--plot-episode", episode, "must be >= 0")
        self.episode = episode
        self.n_confirm = n_confirm
        self.steps: list[EpisodeStep] = []
        self.binding: list[tuple[str, ...]] = []
        self.track: list[str] = []

    def wants(self, episode: int) -> bool:
        """Only the episode asked for."""
        return episode == self.episode

    def add(self, scene: Scene, decision: Decision, state: GuardState) -> None:
        """Keep one step: ``decision`` is the guard's on ``scene``, ``state`` the state it returned."""
        self.steps.append(EpisodeStep(scene, decision.command, dict(decision.bounds)))
        self.binding.append(_binding(decision))
        self.track.append(_track_state(decision, state, self.n_confirm))


def timeline(guard: Guard, steps: Sequence[EpisodeStep], title: str = "") -> Timeline:
    """Run ``steps`` in order through ``guard`` (from a fresh state) and collect the timeline.

    Raises
    ------
    SceneError
        If ``steps`` is empty (``field`` ``"--episode"``).
    """
    if not steps:
        raise SceneError("--episode", title, "no step to draw")
    state = GuardState()
    nums: list[int] = []
    proposal: list[tuple[float, float] | None] = []
    command: list[tuple[float, float]] = []
    candidate: list[tuple[float, float] | None] = []
    bounds: dict[str, list[float]] = {b: [] for b in BOUND_NAMES}
    binding: list[tuple[str, ...]] = []
    v_ego: list[float] = []
    v_allow: list[float] = []
    v_limit: list[float] = []
    track: list[str] = []
    for k, st in enumerate(steps):
        decision, state = guard.step(st.scene, state)
        sc = st.scene
        step_no = sc.step if isinstance(sc, Scene) else sc.get("step") if isinstance(sc, Mapping) else None
        nums.append(step_no if isinstance(step_no, int) else k)
        p = decision.proposal
        proposal.append(None if p is None else (p.u, p.s))
        command.append((decision.command.u, decision.command.s))
        candidate.append(None if st.output is None else (st.output.u, st.output.s))
        for b in BOUND_NAMES:
            bounds[b].append(float(decision.bounds.get(b, math.nan)))
        binding.append(_binding(decision))
        r1, r2 = decision.outputs.get("R1"), decision.outputs.get("R2")
        speed = sc.ego.speed_mps if isinstance(sc, Scene) else math.nan
        if not isinstance(sc, Scene) and isinstance(sc, Mapping):
            ego = sc.get("ego")
            raw = ego.get("speed_mps") if isinstance(ego, Mapping) else None
            speed = float(raw) if isinstance(raw, int | float) else math.nan
        v_ego.append(speed)
        v_allow.append(float(r1.details["v_allow_mps"]) if r1 is not None and r1.active else math.nan)
        v_limit.append(float(r2.details["v_limit_mps"]) if r2 is not None else math.nan)
        track.append(_track_state(decision, state, guard.params.n_confirm))
    return Timeline(
        title=title,
        steps=tuple(nums),
        proposal=tuple(proposal),
        command=tuple(command),
        candidate=tuple(candidate),
        bounds={b: tuple(v) for b, v in bounds.items()},
        binding=tuple(binding),
        v_ego_mps=tuple(v_ego),
        v_allow_mps=tuple(v_allow),
        v_limit_mps=tuple(v_limit),
        track=tuple(track),
        lines=tuple(st.line for st in steps),
    )


def _trace_steps(path: Path, episode: str) -> tuple[list[EpisodeStep], list[str]]:
    out: list[EpisodeStep] = []
    seen: dict[str, None] = {}
    last: int | None = None
    for line, rec in read_trace(path):
        if isinstance(rec, TraceError):
            continue  # `check` reports bad records; the timeline draws the readable ones
        seen.setdefault(rec.episode, None)
        if rec.episode == episode:
            if last is not None and rec.step <= last:
                continue  # out of order: invalid for `check`, and it does not advance the state
            last = rec.step
            out.append(EpisodeStep(rec.scene, rec.output, rec.bounds, line))
    return out, list(seen)


def episode_steps(path: str | Path, episode: str) -> list[EpisodeStep]:
    """The steps of ``episode`` in ``path``: a trace (``.jsonl``, ``.jsonl.gz``, ``.parquet``) or
    a JSON list of scenes (all of them when none names an episode), in step order.

    Raises
    ------
    SceneError
        If the episode has no step there (``field`` ``"--episode"``; the message lists the
        episodes the file holds).
    """
    p = Path(path)
    if p.suffix.lower() in TRACE_SUFFIXES:
        steps, names = _trace_steps(p, episode)
    else:
        scenes = load_scenes(p)
        names = list(
            dict.fromkeys(str(s.get("episode")) for s in scenes if isinstance(s, dict) and "episode" in s)
        )
        if names:
            steps = [
                EpisodeStep(s) for s in scenes if isinstance(s, dict) and str(s.get("episode")) == episode
            ]
        else:
            steps = [EpisodeStep(s) for s in scenes]
    if not steps:
        known = ", ".join(names[:20]) or "none"
        raise SceneError("--episode", episode, f"no such episode in {p.name} (episodes: {known})")
    return steps

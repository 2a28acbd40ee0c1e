"""A closed-loop run's guarded steps as a trace (``nsguard-ref sim … --trace-out F``).

:class:`TraceRecorder` is handed every guarded step of every episode of every seed (it is a
:class:`~nsguard_ref.plot.timeline.StepRecorder`) and streams each as one trace record
(:mod:`nsguard_ref.trace`, the layout ``check`` reads): the scene the guard read, with the
simulator's episode id and step index; the executed command x* as the candidate's ``output``; the
bound vector g it was projected under as ``bounds``. Nothing is kept in memory but the counts.

The simulators run the reference guard with their own parameters (``sumo_params``,
``highway_params``: the ego's reference point, wheelbase, steering range, control period), so a
trace is checked with the run's parameters: :func:`write_params` writes every parameter value of
the run to ``F.params.toml`` next to the trace (:func:`params_path`), a complete override for
``--params``. ``nsguard-ref check F --params F.params.toml`` then re-runs the same guard on the same
scenes and every record agrees; ``plot F --episode E --params F.params.toml`` draws an episode.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path

from nsguard_ref.guard import Decision, GuardState
from nsguard_ref.params import PROFILES, Params, parameter_names
from nsguard_ref.plot.timeline import StepRecorder
from nsguard_ref.scene import Scene
from nsguard_ref.trace import TraceWriter

__all__ = ["Recorders", "TraceRecorder", "check_command", "params_hint", "params_path", "write_params"]

_TRACE_SUFFIXES = (".jsonl.gz", ".ndjson.gz", ".json.gz", ".jsonl", ".ndjson", ".json", ".parquet")


class TraceRecorder:
    """Streams every guarded step it is handed to a trace file (JSON Lines, ``.gz``, Parquet).

    Attributes
    ----------
    path
        The trace file.
    count
        Records written.
    episodes
        Distinct episode ids written.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self._writer = TraceWriter(path)
        self.path = self._writer.path
        self._episodes: set[str] = set()

    @property
    def count(self) -> int:
        return self._writer.count

    @property
    def episodes(self) -> int:
        return len(self._episodes)

    def wants(self, episode: int) -> bool:
        """Every guarded episode."""
        return True

    def add(self, scene: Scene, decision: Decision, state: GuardState) -> None:
        """Write one record: ``scene``, the executed ``decision.command``, its bounds g (none when
        the scene could not be read)."""
        self._writer.write(scene, decision.command, dict(decision.bounds) or None)
        if scene.episode is not None:
            self._episodes.add(scene.episode)

    def close(self) -> None:
        """Flush and close the file (idempotent)."""
        self._writer.close()


class Recorders:
    """Several step recorders handed the same steps (each only of the episodes it wants)."""

    def __init__(self, recorders: Sequence[StepRecorder]) -> None:
        self._all = tuple(recorders)
        self._now: tuple[StepRecorder, ...] = ()

    def wants(self, episode: int) -> bool:
        self._now = tuple(r for r in self._all if r.wants(episode))
        return bool(self._now)

    def add(self, scene: Scene, decision: Decision, state: GuardState) -> None:
        for r in self._now:
            r.add(scene, decision, state)


def params_path(trace: str | os.PathLike[str]) -> Path:
    """The parameter file beside ``trace``: ``run.jsonl`` (``.jsonl.gz``, ``.parquet``) ->
    ``run.params.toml``."""
    p = Path(trace)
    name = p.name
    for suffix in _TRACE_SUFFIXES:
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    return p.with_name(f"{name}.params.toml")


def _toml_value(name: str, value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{name}: {value!r} has no TOML form")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    raise ValueError(f"{name}: cannot write {type(value).__name__} as TOML")


def write_params(path: str | os.PathLike[str], params: Params, note: str) -> None:
    """Write every parameter value of ``params`` to ``path`` as a top-level ``--params`` override
    (so whichever profile it is loaded over, the result is ``params``); ``note`` heads the file as
    a comment."""
    lines = [f"# {row}" if row else "#" for row in note.splitlines()]
    lines.append(f"# every parameter of the run (profile {params.profile} with the simulator's vehicle)")
    lines += [f"{n} = {_toml_value(n, getattr(params, n))}" for n in parameter_names()]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def check_command(trace: str | os.PathLike[str], params: Params) -> str:
    """The command that checks ``trace`` with the run's parameters."""
    profile = f" --profile {params.profile}" if params.profile in PROFILES else ""
    return f"nsguard-ref check {os.fspath(trace)}{profile} --params {params_path(trace)}"


def params_hint(trace: str | os.PathLike[str], params: str | os.PathLike[str] | None) -> str | None:
    """A note for ``check``/``plot`` on a trace without ``--params`` when the parameter file of the
    run that wrote it lies beside it (the file is never read unasked: it would change the
    reference); ``None`` otherwise."""
    side = params_path(trace)
    if params is not None or not side.is_file():
        return None
    return (
        f"note: {side} beside the trace holds the parameters of the run that wrote it "
        f"(nsguard-ref sim --trace-out); pass --params {side} to check against them"
    )

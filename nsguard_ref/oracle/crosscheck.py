"""The oracle on a live candidate: :func:`crosscheck` replays scenes through the reference and a
candidate guard and classifies every step exactly as ``nsguard-ref check`` classifies a trace
record. Its public face, with the candidate protocol, is :mod:`nsguard_ref.testing.crosscheck`.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from nsguard_ref.candidate import candidate_output
from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import NsguardError, SceneError
from nsguard_ref.guard import Guard
from nsguard_ref.oracle.classify import DEFAULT_TOL, Classifier, RecordResult
from nsguard_ref.oracle.engines import ReferenceEngine
from nsguard_ref.oracle.replay import Replayer
from nsguard_ref.oracle.report import Report, Summary
from nsguard_ref.params import Params, load_params
from nsguard_ref.scene import Scene

__all__ = ["CrosscheckReport", "crosscheck"]

Output = Any
"""What a candidate returns for one scene (see :mod:`nsguard_ref.testing.crosscheck`)."""


@dataclass
class CrosscheckReport(Report):
    """A :class:`~nsguard_ref.oracle.Report` that also keeps every verdict and scene.

    Attributes
    ----------
    results
        One :class:`~nsguard_ref.oracle.RecordResult` per scene, in input order (``line`` is the
        1-based position).
    scenes
        The scenes, in input order (``None`` where a scene could not be read).
    """

    results: list[RecordResult] = field(default_factory=list)
    scenes: list[Scene | None] = field(default_factory=list)

    def of_class(self, cls: str) -> list[RecordResult]:
        """The verdicts of one class (``"unsafe"``, ...), in input order."""
        return [r for r in self.results if r.cls == cls]

    def scene_json(self, result: RecordResult) -> str:
        """The scene behind a verdict, as JSON (``nsguard-ref guard`` replays it)."""
        sc = self.scenes[result.line - 1]
        return "null" if sc is None else sc.to_json(indent=2)

    def _failure(self, bad: list[RecordResult], what: str) -> str:
        worst = max(bad, key=lambda r: (r.severity(), -r.line))
        return (
            f"{len(bad)} of {self.summary.records} scenes {what}\n\n{self.to_text()}\n\n"
            f"worst scene (position {worst.line}):\n{self.scene_json(worst)}"
        )

    def assert_safe(self) -> None:
        """Raise AssertionError (with the report and the worst scene) on any unsafe or invalid."""
        bad = [r for r in self.results if r.cls in ("unsafe", "invalid")]
        if bad:
            raise AssertionError(self._failure(bad, "are unsafe or invalid"))

    def assert_agree(self) -> None:
        """Raise AssertionError (with the report and the worst scene) unless every verdict agrees."""
        bad = [r for r in self.results if r.cls != "agree"]
        if bad:
            raise AssertionError(self._failure(bad, "do not agree with the reference"))


@functools.lru_cache(maxsize=8)
def _profile(name: str) -> Params:
    return load_params(name)


@functools.lru_cache(maxsize=8)
def _reference_guard(params: Params) -> Guard:
    # Built once per parameter set: a property test calls crosscheck once per example. A Guard
    # keeps no state between steps but reuses its solver object, so calls must not overlap
    # (crosscheck is not thread-safe).
    return Guard(params=params)


def crosscheck(
    candidate: Callable[[Scene], Output] | Any,
    scenes: Iterable[Scene | Mapping[str, Any]],
    *,
    profile: str = "paper",
    params: Params | None = None,
    tol: float = DEFAULT_TOL,
    independent: bool = False,
    top: int = 5,
) -> CrosscheckReport:
    """Run ``candidate`` and the reference over ``scenes``; classify every step.

    Parameters
    ----------
    candidate
        A callable or a ``.step(scene, state)`` object (:mod:`nsguard_ref.testing.crosscheck`).
    scenes
        Scenes (or scene dicts, validated here) in the order they happen. Consecutive scenes of
        the same ``episode`` (``None`` counts as one episode) share the guard state, as in a
        trace; step numbers are not checked (the order given is the order replayed).
    profile, params
        The reference's parameters.
    tol
        Agreement tolerance (as ``nsguard-ref check --tol``).
    independent
        Evaluate every scene from a fresh state, for the reference and for a ``.step``
        candidate (for unrelated scenes, e.g. one hypothesis example each).
    top
        Worst cases kept per class in the summary.

    Returns
    -------
    CrosscheckReport
        Counts, worst cases and every verdict; :meth:`CrosscheckReport.assert_safe` and
        :meth:`CrosscheckReport.assert_agree` turn it into a test assertion.

    Examples
    --------
    The reference agrees with itself (its Decision carries the command and the bounds):

    >>> from nsguard_ref.guard import Guard
    >>> sc = {"ego": {"speed_mps": 5.0}, "proposal": {"u": 1.0, "s": 0.0}, "waypoints": [[10.0, 0.0]]}
    >>> crosscheck(Guard(), [sc]).summary.classes["agree"]
    1
    """
    guard = _reference_guard(params if params is not None else _profile(profile))
    classifier = Classifier(TABLE, tol)
    replayer = Replayer(ReferenceEngine(guard), classifier, enforce_order=False, independent=independent)
    summary = Summary(top=top)
    step_fn = getattr(candidate, "step", None)
    stateful = callable(step_fn)
    if not stateful and not callable(candidate):
        raise NsguardError(
            "candidate: expected a callable or an object with .step(scene, state), "
            f"got {type(candidate).__name__}"
        )
    cand_states: dict[str | None, Any] = {}
    results: list[RecordResult] = []
    kept: list[Scene | None] = []
    t0 = time.perf_counter()
    for position, raw in enumerate(scenes, start=1):
        try:
            scene = raw if isinstance(raw, Scene) else Scene.from_dict(raw)
        except SceneError as exc:
            r = RecordResult(
                position, "invalid", reason=f"{exc.reason} (got {exc.value!r})", field=f"scene.{exc.field}"
            )
            results.append(r)
            kept.append(None)
            summary.add(r)
            continue
        kept.append(scene)
        if stateful:
            key = None if independent else scene.episode
            out, nxt = step_fn(scene, None if independent else cand_states.get(key))  # type: ignore[misc]
            if not independent:
                cand_states[key] = nxt
        else:
            out = candidate(scene)
        try:
            command, bounds = candidate_output(out)
        except SceneError as exc:
            r = RecordResult(
                position,
                "invalid",
                scene.episode,
                scene.step,
                reason=f"candidate output: {exc.reason} (got {exc.value!r})",
                field=exc.field if exc.field.startswith(("output", "bounds")) else f"output.{exc.field}",
            )
            results.append(r)
            summary.add(r)
            continue
        r = replayer.feed_record(position, scene, command, bounds)
        results.append(r)
        summary.add(r)
    summary.episodes = replayer.episodes
    summary.finish()
    return CrosscheckReport(
        summary=summary,
        source="<crosscheck>",
        profile=guard.params.profile,
        tol=float(tol),
        seconds=time.perf_counter() - t0,
        engine_stats={"reference": summary.records},
        results=results,
        scenes=kept,
    )

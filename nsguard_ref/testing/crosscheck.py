"""Cross-check a Python guard against the reference, inside another project's test suite.

:func:`crosscheck` replays scenes through the reference and through the candidate and classifies
every step exactly as ``nsguard-ref check`` classifies a trace record (``agree``, ``unsafe``,
``conservative``, ``bound_mismatch``, ``invalid``; see :mod:`nsguard_ref.oracle`)::

    from hypothesis import given
    from nsguard_ref.testing import crosscheck
    from nsguard_ref.testing.strategies import scenes

    @given(scenes())
    def test_my_guard_is_never_unsafe(scene):
        crosscheck(my_guard, [scene], independent=True).assert_safe()

:func:`scripted_episodes` gives deterministic multi-step episodes (a closing leader, a red light,
a crossing pedestrian, a fast curve, an obstacle that vanishes and is coasted, radar-only debris)
for the stateful parts of a guard, which single hypothesis scenes do not reach.

A candidate is any of:

- a callable ``scene -> output``;
- an object with ``.step(scene, state) -> (output, next_state)`` (``state`` is ``None`` at the
  start of each episode; the candidate's state is threaded per episode like the reference's);

where ``output`` is a :class:`~nsguard_ref.scene.Command`, a ``(Command, bounds)`` pair with
``bounds`` a mapping over ``coll, speed, red, ped, lat`` (any subset) or ``None``, a mapping
``{"u": ..., "s": ...}``, or an object with ``.command`` and ``.bounds`` (such as the reference's
own :class:`~nsguard_ref.guard.Decision`).
"""

from __future__ import annotations

import functools
import math
import random
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from nsguard_ref.constraints import TABLE
from nsguard_ref.errors import NsguardError, SceneError
from nsguard_ref.guard import Guard
from nsguard_ref.oracle import (
    DEFAULT_TOL,
    Classifier,
    RecordResult,
    ReferenceEngine,
    Replayer,
    Report,
    Summary,
    candidate_output,
)
from nsguard_ref.params import Params, load_params
from nsguard_ref.scene import Command, Detection, Ego, RadarReturn, Scene, TrafficLight

__all__ = ["CrosscheckReport", "crosscheck", "scripted_episodes"]

Output = Any
"""What a candidate returns for one scene (see the module docstring)."""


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
        A callable or a ``.step(scene, state)`` object (module docstring).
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


# --------------------------------------------------------------------------------------------
# Scripted episodes.

_STRAIGHT = tuple((float(x), 0.0) for x in (5, 10, 15, 20, 30, 40, 50))
_KINDS = ("leader", "red_light", "pedestrian", "curve", "coast", "debris")


def _curve(k_per_m: float) -> tuple[tuple[float, float], ...]:
    # A circular arc sampled at the straight path's arc lengths (small-angle chord offsets).
    return tuple((x, 0.5 * k_per_m * x * x) for x, _ in _STRAIGHT)


def scripted_episodes(
    n_episodes: int = 6,
    steps: int = 40,
    *,
    seed: int = 0,
    dt_s: float = 0.05,
    prefix: str = "ep",
) -> Iterator[Scene]:
    """Deterministic multi-step episodes that make every rule and the coast state act.

    Episode ``k`` is of kind ``("leader", "red_light", "pedestrian", "curve", "coast",
    "debris")[k % 6]``: a slower leader ahead (R1, channels A and B), a red light approached at
    speed with a graded confidence (R3), a pedestrian walking toward the path (R4), a fast
    curve with large steering proposals (R5), a confirmed leader that vanishes for some steps and
    reappears (R1 coast/recovery), and a radar-only static obstacle (R1 channel B). The ego speed
    follows the *proposal* open-loop (a simple kinematic update), so episodes do not depend on
    any guard. Scenes carry ``episode = f"{prefix}{k}"`` and ``step`` 0, 1, ...

    Parameters
    ----------
    n_episodes, steps
        How many episodes, and steps per episode.
    seed
        Seed of the per-episode random variations (``random.Random(seed * 1000 + k)``).
    dt_s
        Time between steps, s.
    prefix
        Episode id prefix.

    Yields
    ------
    Scene
        Episode by episode, steps in order.
    """
    for k in range(n_episodes):
        rng = random.Random(seed * 1000 + k)
        yield from _episode(_KINDS[k % len(_KINDS)], f"{prefix}{k}", steps, rng, dt_s)


def _episode(kind: str, episode: str, steps: int, rng: random.Random, dt_s: float) -> Iterator[Scene]:
    actuation = load_params("paper")  # the actuation model a(u) of DESIGN §3, paper defaults
    v = rng.uniform(6.0, 12.0) if kind != "curve" else rng.uniform(9.0, 14.0)
    lead_x = rng.uniform(18.0, 35.0)
    lead_v = rng.uniform(0.0, 0.6) * v
    stop_line = rng.uniform(25.0, 45.0)
    ped_x, ped_y = rng.uniform(18.0, 30.0), rng.uniform(3.0, 5.0)
    debris_x = rng.uniform(20.0, 40.0)
    conf = rng.choice((1.0, 0.8, 0.5))
    k_curve = rng.choice((-1.0, 1.0)) * rng.uniform(0.005, 0.02)
    gone = range(steps // 3, steps // 3 + rng.randint(4, 12))
    for step in range(steps):
        u0 = 0.5 + 0.4 * math.sin(0.3 * step + rng.uniform(-0.2, 0.2))
        s0 = 0.3 * math.sin(0.2 * step) if kind != "curve" else math.copysign(rng.uniform(0.2, 0.9), k_curve)
        detections: list[Detection] = []
        radar: list[RadarReturn] = []
        light = None
        waypoints = _STRAIGHT if kind != "curve" else _curve(k_curve)
        if kind in ("leader", "coast") and not (kind == "coast" and step in gone):
            detections.append(Detection(lead_x, rng.uniform(-0.3, 0.3), "vehicle", 0.9, 4.5, 1.8))
            radar.append(RadarReturn(lead_x + rng.uniform(-0.5, 0.5), 0.0, lead_v - v))
        if kind == "red_light":
            light = TrafficLight("red", stop_line, confidence_bev=conf)
        if kind == "pedestrian":
            detections.append(Detection(ped_x, ped_y, "pedestrian", 0.8, 0.5, 0.5, 0.0, -1.2))
            ped_y -= 1.2 * dt_s
            ped_x -= v * dt_s
        if kind == "debris":
            radar.append(RadarReturn(debris_x, rng.uniform(-0.5, 0.5), -v))
            debris_x -= v * dt_s
        yield Scene(
            ego=Ego(v),
            proposal=Command(u0, s0),
            waypoints=waypoints,
            detections=tuple(detections),
            radar=tuple(radar),
            traffic_light=light,
            speed_limit_mps=13.9 if kind != "curve" else None,
            episode=episode,
            step=step,
        )
        a_mps2 = u0 * (actuation.a_throttle_max_mps2 if u0 >= 0 else actuation.a_brake_max_mps2)
        v_next = max(0.0, v + a_mps2 * dt_s)
        lead_x += (lead_v - v) * dt_s
        stop_line -= v * dt_s
        v = v_next

"""Shrinking a failure: the worst case of the most severe class (:data:`SEVERITY`) is cut down
to a small scene, or short episode, on which the candidate still fails the same way (:func:`shrink`).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Final

from nsguard_ref.conform.candidate import Candidate, CandidateFailure, HandleCounter, VectorCandidate
from nsguard_ref.conform.plan import scene_size, stamp
from nsguard_ref.conform.report import Shrunk
from nsguard_ref.errors import SceneError
from nsguard_ref.oracle import DEFAULT_TOL, RecordResult, Report
from nsguard_ref.params import Params
from nsguard_ref.scene import Command, Ego, Scene, TrafficLight

SEVERITY: Final = ("invalid", "unsafe", "bound_mismatch", "conservative")
"""Failure classes, most severe first: the one shrunk is the worst case of the first present."""


# --------------------------------------------------------------------------------------------
# Shrinking.


def verdict_on(
    cand: Candidate, params: Params, scenes: Sequence[Scene], tol: float, counter: Callable[[], str]
) -> RecordResult | None:
    """The verdict on the last scene of ``scenes``, run in order from an empty state (both sides)."""
    from nsguard_ref.testing.crosscheck import crosscheck

    vc = VectorCandidate(cand, params, counter)
    handle = counter()
    stamped = [stamp(s, handle, i) for i, s in enumerate(scenes)]

    class _Seq:
        def step(self, scene: Scene, state: Any = None) -> tuple[Any, Any]:
            return vc.step(scene, handle)

    try:
        report = crosscheck(_Seq(), stamped, params=params, tol=tol)
    except CandidateFailure:
        return None
    return report.results[-1]


def _same_failure(r: RecordResult | None, target: RecordResult) -> bool:
    if r is None or r.cls != target.cls:
        return False
    want = set(target.named_rules)
    return not want or bool(want & set(r.named_rules))


def _simpler_numbers(x: float) -> list[float]:
    out = []
    for cand in (0.0, float(round(x)), round(x, 1), round(x, 2)):
        if cand != x and cand not in out:
            out.append(cand)
    return out


def _variants(sc: Scene) -> Iterator[Scene]:
    """Smaller or simpler versions of one scene, simplest changes first."""
    for i in range(len(sc.detections)):
        yield replace(sc, detections=sc.detections[:i] + sc.detections[i + 1 :])
    for i in range(len(sc.radar)):
        yield replace(sc, radar=sc.radar[:i] + sc.radar[i + 1 :])
    if sc.traffic_light is not None:
        yield replace(sc, traffic_light=None)
    if sc.speed_limit_mps is not None:
        yield replace(sc, speed_limit_mps=None)
    if sc.ego.wheelbase_m is not None:
        yield replace(sc, ego=Ego(sc.ego.speed_mps))
    for i in range(len(sc.waypoints)):
        if len(sc.waypoints) > 1:
            yield replace(sc, waypoints=sc.waypoints[:i] + sc.waypoints[i + 1 :])
    for i, d in enumerate(sc.detections):
        if d.vx_mps is not None:
            yield replace(
                sc,
                detections=(
                    *sc.detections[:i],
                    replace(d, vx_mps=None, vy_mps=None),
                    *sc.detections[i + 1 :],
                ),
            )
    if sc.traffic_light is not None:
        tl = sc.traffic_light
        for c in (
            TrafficLight(tl.state, tl.stop_line_m),
            TrafficLight(tl.state, tl.stop_line_m, confidence_bev=tl.confidence_bev),
        ):
            if c != tl:
                yield replace(sc, traffic_light=c)
    # numbers: every float field toward 0 and fewer digits
    for x in _simpler_numbers(sc.ego.speed_mps):
        if x >= 0.0:
            yield replace(sc, ego=Ego(x, sc.ego.wheelbase_m))
    for x in _simpler_numbers(sc.proposal.u):
        yield replace(sc, proposal=Command(x, sc.proposal.s))
    for x in _simpler_numbers(sc.proposal.s):
        yield replace(sc, proposal=Command(sc.proposal.u, x))
    for i, (wx, wy) in enumerate(sc.waypoints):
        for x in _simpler_numbers(wx):
            yield replace(sc, waypoints=(*sc.waypoints[:i], (x, wy), *sc.waypoints[i + 1 :]))
        for y in _simpler_numbers(wy):
            yield replace(sc, waypoints=(*sc.waypoints[:i], (wx, y), *sc.waypoints[i + 1 :]))
    for i, d in enumerate(sc.detections):
        for name in ("x_m", "y_m", "length_m", "width_m", "confidence", "vx_mps", "vy_mps"):
            value = getattr(d, name)
            if value is None:
                continue
            for x in _simpler_numbers(value):
                changes: dict[str, Any] = {name: x}
                try:
                    nd = replace(d, **changes)
                except SceneError:
                    continue
                yield replace(sc, detections=(*sc.detections[:i], nd, *sc.detections[i + 1 :]))
    for i, r in enumerate(sc.radar):
        for name in ("x_m", "y_m", "radial_velocity_mps"):
            for x in _simpler_numbers(getattr(r, name)):
                yield replace(sc, radar=(*sc.radar[:i], replace(r, **{name: x}), *sc.radar[i + 1 :]))
    if sc.traffic_light is not None:
        for x in _simpler_numbers(sc.traffic_light.stop_line_m):
            yield replace(sc, traffic_light=replace(sc.traffic_light, stop_line_m=x))


def shrink(
    cand: Candidate,
    params: Params,
    scenes: Sequence[Scene],
    target: RecordResult,
    *,
    tol: float = DEFAULT_TOL,
    budget: int = 400,
) -> Shrunk:
    """Greedy shrinking of a failing replay (the last scene fails) while the failure stays the same.

    Same failure: the last scene's verdict has the target's class and names one of its rules.
    Steps, each kept when the failure stays: drop earlier scenes of the episode; in every scene,
    drop detections, radar returns, the light, the limit, the wheelbase, waypoints and reported
    velocities; then move every number to 0 or to fewer digits. Repeats until nothing changes or
    ``budget`` candidate runs are spent.
    """
    counter = HandleCounter("shrink")
    current = list(scenes)
    runs = 0
    result = target

    def holds(trial: list[Scene]) -> bool:
        nonlocal runs, result
        runs += 1
        r = verdict_on(cand, params, trial, tol, counter)
        if _same_failure(r, target):
            assert r is not None
            result = r
            return True
        return False

    changed = True
    while changed and runs < budget:
        changed = False
        i = 0
        while i < len(current) - 1 and runs < budget:  # earlier steps of the episode
            trial = current[:i] + current[i + 1 :]
            if holds(trial):
                current, changed = trial, True
            else:
                i += 1
        for k in range(len(current)):
            progress = True
            while progress and runs < budget:
                progress = False
                for variant in _variants(current[k]):
                    if runs >= budget:
                        break
                    trial = [*current[:k], variant, *current[k + 1 :]]
                    if holds(trial):
                        current, changed, progress = trial, True, True
                        break
    return Shrunk(current, result, len(scenes), sum(scene_size(s) for s in scenes), runs)


def replay_window(trace: Path, target: RecordResult) -> list[Scene]:
    """The scenes of the target's episode from its replay start to it, read back from the trace."""
    start = target.replay_from if target.replay_from is not None else target.line
    out: list[Scene] = []
    with trace.open("r", encoding="utf-8") as fh:
        for n, line in enumerate(fh, start=1):
            if n < start:
                continue
            if n > target.line:
                break
            sc = Scene.from_dict(json.loads(line)["scene"])
            if sc.episode == target.episode:
                out.append(sc)
    return out


def shrink_target(report: Report) -> RecordResult | None:
    """The worst case of the most severe class present (an invalid record has nothing to shrink)."""
    s = report.summary
    for cls in SEVERITY[1:]:
        worst = s.worst_cases(cls)
        if worst:
            return worst[0]
    return None

r"""The bird's-eye picture of one guard step: the scene as the rules saw it.

Beside the (u, s) plane of :mod:`nsguard_ref.plot.model`, this panel answers *why* a rule fired: where
the planned path runs (and how R1 extended it), R1's gate corridor (nominal, or tightened on bypass
intent), every detection (class, confidence, reported velocity) and radar return (radial velocity,
fused onto a detection or not), which of them each channel gated in, the chosen obstacle with its
gap and :math:`d_\text{safe}` drawn along the path, the stop line with R3's hazard distance and
buffer, R4's crossing corridor at each pedestrian's :math:`t_\text{reach}`, and the speed limit —
each labelled with the rule it feeds.

Every rule quantity comes from the rules' own evaluation: R1's
:class:`~nsguard_ref.rules.r1_objects.R1Trace` (its path, gate tests, obstacles, d_safe), R4's
:class:`~nsguard_ref.rules.r4_pedestrian.PedestrianCheck` tuple, and the ``details`` of R2 and R3.
This module only places those numbers in the ego frame (interpolation along the path); it
evaluates no formula. The footprint is the profile's (``rear_overhang_m``, ``front_overhang_m``,
``half_width_m``, the wheelbase).

Ego frame as in the scene: x forward, y left, metres, origin at the ego's reference point (the rear
axle). :func:`scene_picture` builds the data (:class:`ScenePicture`, comparable with
:meth:`ScenePicture.to_dict`); :mod:`nsguard_ref.plot.drawing.scene` draws it.

Size: the panel's data model (six dataclasses) and its one builder, which fills every field;
split apart, the dataclasses would sit in a module with a single user.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from nsguard_ref.errors import SceneError
from nsguard_ref.geometry import Path as PlannedPath
from nsguard_ref.guard import Decision
from nsguard_ref.params import Params
from nsguard_ref.rules.r1_objects import R1Trace
from nsguard_ref.rules.r4_pedestrian import PedestrianCheck
from nsguard_ref.scene import Scene

__all__ = [
    "EgoFootprint",
    "Measure",
    "PedestrianCorridor",
    "SceneObject",
    "ScenePicture",
    "StopLine",
    "along_path",
    "point_at",
    "scene_picture",
]

Point = tuple[float, float]

TICK_M = 5.0
"""Spacing of the arc-length ticks on the path, metres (labelled every second tick)."""

VIEW_MAX_M = 150.0
"""The view reaches at most this far from the ego, metres (farther objects are listed, not drawn)."""
"""Spacing of the arc-length ticks on the path, metres (labelled every second tick)."""


# ---------------------------------------------------------------------------------------------
# Along the path (interpolation only)


def point_at(points: Sequence[Point], arc_m: float) -> tuple[Point, Point]:
    """The point at arc length ``arc_m`` along the polyline ``points`` and the unit tangent there.

    Beyond the end the last non-zero segment is continued (and before the start the first one), so
    a distance longer than the path is still drawn in its direction; a path with no length runs
    along the ego heading (1, 0).
    """
    segs = [(p, q) for p, q in itertools.pairwise(points) if math.hypot(q[0] - p[0], q[1] - p[1]) > 0.0]
    if not segs:
        x0, y0 = points[0]
        return (x0 + arc_m, y0), (1.0, 0.0)
    done = 0.0
    for p, q in segs[:-1]:
        length = math.hypot(q[0] - p[0], q[1] - p[1])
        if arc_m <= done + length:
            t = ((q[0] - p[0]) / length, (q[1] - p[1]) / length)
            return (p[0] + (arc_m - done) * t[0], p[1] + (arc_m - done) * t[1]), t
        done += length
    p, q = segs[-1]
    length = math.hypot(q[0] - p[0], q[1] - p[1])
    t = ((q[0] - p[0]) / length, (q[1] - p[1]) / length)
    return (p[0] + (arc_m - done) * t[0], p[1] + (arc_m - done) * t[1]), t


def along_path(points: Sequence[Point], start_m: float, end_m: float) -> tuple[Point, ...]:
    """The part of the polyline between two arc lengths, as a polyline (its vertices included)."""
    if end_m < start_m:
        start_m, end_m = end_m, start_m
    out = [point_at(points, start_m)[0]]
    done = 0.0
    for p, q in itertools.pairwise(points):
        done += math.hypot(q[0] - p[0], q[1] - p[1])
        if start_m < done < end_m:
            out.append((float(q[0]), float(q[1])))
    out.append(point_at(points, end_m)[0])
    return tuple(out)


# ---------------------------------------------------------------------------------------------
# The picture (data)


@dataclass(frozen=True)
class EgoFootprint:
    """The ego's rectangle and axles, m (reference point = rear axle at the origin).

    Attributes
    ----------
    rear_m, front_m
        Rear and front overhang from the reference point (``rear_overhang_m``, ``front_overhang_m``).
    half_width_m
        Half its width.
    wheelbase_m
        Front axle's distance ahead of the rear axle (the scene's override, else the profile's).
    """

    rear_m: float
    front_m: float
    half_width_m: float
    wheelbase_m: float

    @property
    def outline(self) -> tuple[Point, ...]:
        """The footprint's corners, counter-clockwise from the rear right."""
        r, f, w = self.rear_m, self.front_m, self.half_width_m
        return ((-r, -w), (f, -w), (f, w), (-r, w))


@dataclass(frozen=True)
class SceneObject:
    """A detection or radar return as drawn, with what the rules made of it.

    Attributes
    ----------
    kind
        ``"detection"`` or ``"radar"``.
    index
        Its index in the scene's ``detections`` or ``radar``.
    label
        The text next to it: class and confidence (or radial velocity), and the rule it feeds.
    x_m, y_m, length_m, width_m
        Centre and box (length along x: the scene gives no heading; 0 for a radar return).
    velocity
        The arrow: a detection's reported (vx, vy), a radar return's radial velocity along the
        line of sight; m/s, ego frame; ``None`` when not reported.
    gated
        Whether R1 gated it in (channel A for a detection, B for a return).
    why
        Why R1 left it out (see :class:`~nsguard_ref.rules.r1_objects.GateCheck`), or ``""``.
    fused_with
        A detection: the radar return fused onto it; a return: the detection it was fused onto.
    chosen
        Whether it is the obstacle behind R1's bound.
    feeds
        The rules whose bound it enters this step (``R1`` gated, ``R4`` in the corridor).
    """

    kind: str
    index: int
    label: str
    x_m: float
    y_m: float
    length_m: float
    width_m: float
    velocity: Point | None
    gated: bool
    why: str
    fused_with: int | None
    chosen: bool
    feeds: tuple[str, ...]


@dataclass(frozen=True)
class Measure:
    """A distance a rule measured, drawn where it measured it.

    Attributes
    ----------
    rule
        The rule (``R1``, ``R3``, ``R4``).
    kind
        ``"gap"``, ``"d_safe"``, ``"d"`` (the hazard distance) or ``"buffer"``.
    label
        E.g. ``"R1 gap 12.5 m"``.
    length_m
        The distance.
    points
        The polyline it is drawn along (the path, or the x axis for R4 and the near-ego gap).
    """

    rule: str
    kind: str
    label: str
    length_m: float
    points: tuple[Point, ...]


@dataclass(frozen=True)
class StopLine:
    """The traffic light's stop line across the path, and what R3 made of it.

    Attributes
    ----------
    distance_m
        The scene's stop-line distance, drawn at that arc length along the path.
    ends
        The line's two ends (across the path, ±3 m).
    state
        ``red``, ``yellow``, ``green`` or ``none``.
    active
        Whether R3 bounds the command.
    label
        E.g. ``"R3 red light, P 0.90 (BEV)"``.
    """

    distance_m: float
    ends: tuple[Point, Point]
    state: str
    active: bool
    label: str


@dataclass(frozen=True)
class PedestrianCorridor:
    """R4's crossing corridor at one pedestrian: :math:`|y| \\le` ``half_width_m`` at its x.

    Attributes
    ----------
    index
        The pedestrian's index in ``detections``.
    x_m
        Where it stands ahead, m.
    half_width_m, t_reach_s
        The corridor half-width at its t_reach (R4's stages), m, and t_reach, s.
    inside, chosen
        Whether it is inside, and whether it is the one behind R4's bound.
    """

    index: int
    x_m: float
    half_width_m: float
    t_reach_s: float
    inside: bool
    chosen: bool


@dataclass(frozen=True)
class ScenePicture:
    """Everything the bird's-eye panel shows, as numbers (see :func:`scene_picture`).

    Attributes
    ----------
    title
        The panel's title.
    ego
        The footprint.
    waypoints
        The planned path as the scene gives it, from the ego origin.
    path, path_note
        The path R1 gated on and how it was made (``planned``, ``extended``, ``heading``);
        empty when R1 did not run.
    ticks
        ``(arc_m, point)`` every :data:`TICK_M` metres along ``path``.
    corridor_m, corridor_tight
        R1's gate half-width drawn around the path, and whether it is ω_tight (bypass intent).
    objects
        Every detection and radar return.
    measures
        Gaps and distances of R1, R3 and R4.
    stop_line
        The stop line, when the scene has a light.
    pedestrian_corridors
        R4's corridor at each pedestrian it tested.
    speeds
        ``v_ego_mps``, ``v_limit_mps`` and its ``limit_source`` (R2), and R1's ``v_allow_mps``.
    notes
        One line per rule: what it made of the scene (its reason, or why it is inactive).
    extent
        ``(x_min, x_max, y_min, y_max)`` of what is drawn, m.
    """

    title: str
    ego: EgoFootprint
    waypoints: tuple[Point, ...]
    path: tuple[Point, ...]
    path_note: str
    ticks: tuple[tuple[float, Point], ...]
    corridor_m: float | None
    corridor_tight: bool
    objects: tuple[SceneObject, ...]
    measures: tuple[Measure, ...]
    stop_line: StopLine | None
    pedestrian_corridors: tuple[PedestrianCorridor, ...]
    speeds: Mapping[str, Any]
    notes: tuple[str, ...]
    extent: tuple[float, float, float, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form: what the docs' drift check compares (path, corridor, obstacles, ...)."""

        def pts(ps: Sequence[Point]) -> list[list[float]]:
            return [list(p) for p in ps]

        return {
            "title": self.title,
            "ego": {
                "rear_m": self.ego.rear_m,
                "front_m": self.ego.front_m,
                "half_width_m": self.ego.half_width_m,
                "wheelbase_m": self.ego.wheelbase_m,
            },
            "waypoints": pts(self.waypoints),
            "path": pts(self.path),
            "path_note": self.path_note,
            "ticks": [[a, list(p)] for a, p in self.ticks],
            "corridor_m": self.corridor_m,
            "corridor_tight": self.corridor_tight,
            "objects": [
                {
                    "kind": o.kind,
                    "index": o.index,
                    "label": o.label,
                    "xy": [o.x_m, o.y_m],
                    "size": [o.length_m, o.width_m],
                    "velocity": None if o.velocity is None else list(o.velocity),
                    "gated": o.gated,
                    "why": o.why,
                    "fused_with": o.fused_with,
                    "chosen": o.chosen,
                    "feeds": list(o.feeds),
                }
                for o in self.objects
            ],
            "measures": [
                {
                    "rule": m.rule,
                    "kind": m.kind,
                    "label": m.label,
                    "length_m": m.length_m,
                    "points": pts(m.points),
                }
                for m in self.measures
            ],
            "stop_line": None
            if self.stop_line is None
            else {
                "distance_m": self.stop_line.distance_m,
                "ends": pts(self.stop_line.ends),
                "state": self.stop_line.state,
                "active": self.stop_line.active,
                "label": self.stop_line.label,
            },
            "pedestrian_corridors": [
                {
                    "index": c.index,
                    "x_m": c.x_m,
                    "half_width_m": c.half_width_m,
                    "t_reach_s": c.t_reach_s,
                    "inside": c.inside,
                    "chosen": c.chosen,
                }
                for c in self.pedestrian_corridors
            ],
            "speeds": dict(self.speeds),
            "notes": list(self.notes),
            "extent": list(self.extent),
        }


# ---------------------------------------------------------------------------------------------
# Building it


_WHY = {
    "class": "not a solid class",
    "confidence": "below c_min",
    "corridor": "off the corridor",
    "behind": "behind the ego",
}


def _f(v: float) -> str:
    return f"{v:.3g}".replace("-", "−")


def _radial_arrow(x: float, y: float, radial_mps: float) -> Point | None:
    rng = math.hypot(x, y)
    if rng == 0.0:
        return None
    return (radial_mps * x / rng, radial_mps * y / rng)


def _objects(scene: Scene, decision: Decision) -> tuple[SceneObject, ...]:
    r1 = decision.outputs.get("R1")
    trace = r1.trace if r1 is not None and isinstance(r1.trace, R1Trace) else None
    checks = {} if trace is None else {(c.channel, c.index): c for c in trace.checks}
    gated = {} if trace is None else {(o.channel, o.index): o for o in trace.obstacles}
    chosen = None if trace is None or trace.chosen is None else (trace.chosen.channel, trace.chosen.index)
    fused_onto: dict[int, int] = {}
    for (ch, k), g in gated.items():
        if ch == "A" and g.fused_radar is not None:
            fused_onto.setdefault(g.fused_radar, k)
    r4 = decision.outputs.get("R4")
    peds = {c.index: c for c in (r4.trace or ()) if isinstance(c, PedestrianCheck)} if r4 else {}
    out: list[SceneObject] = []
    for k, det in enumerate(scene.detections):
        check = checks.get(("A", k))
        ob = gated.get(("A", k))
        feeds: list[str] = []
        label = f"{det.cls} {det.confidence:.2f}"
        if ob is not None:
            feeds.append("R1")
            label += f" → R1 (A{', near ego' if ob.near_ego else ''})"
        elif check is not None and det.cls != "pedestrian":
            label += f" · R1: {_WHY.get(check.why, check.why)}"
        ped = peds.get(k)
        if ped is not None and ped.inside:
            feeds.append("R4")
            label += " → R4"
        elif ped is not None:
            label += " · R4: outside corridor"
        velocity = None if det.vx_mps is None or det.vy_mps is None else (det.vx_mps, det.vy_mps)
        out.append(
            SceneObject(
                "detection",
                k,
                label,
                det.x_m,
                det.y_m,
                det.length_m,
                det.width_m,
                velocity,
                ob is not None,
                "" if check is None else check.why,
                None if ob is None else ob.fused_radar,
                chosen == ("A", k),
                tuple(feeds),
            )
        )
    for k, r in enumerate(scene.radar):
        check = checks.get(("B", k))
        ob = gated.get(("B", k))
        label = f"radar {_f(r.radial_velocity_mps)} m/s"
        if ob is not None:
            label += " → R1 (B)"
        elif check is not None:
            label += f" · R1: {_WHY.get(check.why, check.why)}"
        if k in fused_onto:
            label += f", fused onto detection {fused_onto[k]}"
        out.append(
            SceneObject(
                "radar",
                k,
                label,
                r.x_m,
                r.y_m,
                0.0,
                0.0,
                _radial_arrow(r.x_m, r.y_m, r.radial_velocity_mps),
                ob is not None,
                "" if check is None else check.why,
                fused_onto.get(k),
                chosen == ("B", k),
                ("R1",) if ob is not None else (),
            )
        )
    return tuple(out)


def _ticks(points: Sequence[Point]) -> tuple[tuple[float, Point], ...]:
    length = sum(math.hypot(q[0] - p[0], q[1] - p[1]) for p, q in itertools.pairwise(points))
    n = int(length // TICK_M)
    return tuple((k * TICK_M, point_at(points, k * TICK_M)[0]) for k in range(1, n + 1))


def scene_picture(
    decision: Decision, scene: Scene | Mapping[str, Any] | None, params: Params, name: str = ""
) -> ScenePicture:
    """The bird's-eye data of one decision on ``scene``.

    Parameters
    ----------
    decision
        The guard's decision for ``scene`` (its rule outputs carry the rules' traces).
    scene
        The scene the decision was made on (a :class:`~nsguard_ref.scene.Scene` or its JSON
        mapping); ``None`` or an unreadable mapping gives an empty panel with the reason.
    params
        The profile the guard ran with (the ego footprint).
    name
        The title's prefix (e.g. the scene file's name).

    Returns
    -------
    ScenePicture
    """
    sc: Scene | None
    unreadable = ""
    if isinstance(scene, Scene) or scene is None:
        sc = scene
    else:
        try:
            sc = Scene.from_dict(scene)
        except SceneError as exc:
            sc, unreadable = None, str(exc)
    wheelbase = params.wheelbase_m
    if sc is not None and sc.ego.wheelbase_m is not None:
        wheelbase = sc.ego.wheelbase_m
    ego = EgoFootprint(params.rear_overhang_m, params.front_overhang_m, params.half_width_m, wheelbase)
    title = f"{name}: bird's-eye view" if name else "bird's-eye view"
    if sc is None:
        why = unreadable or (decision.reason or "no scene")
        r, f, w = ego.rear_m, ego.front_m, ego.half_width_m
        return ScenePicture(
            title, ego, (), (), "", (), None, False, (), (), None, (), {}, (f"scene not drawn: {why}",),
            (-r - 3.0, f + 12.0, -w - 6.0, w + 6.0),
        )  # fmt: skip

    waypoints: tuple[Point, ...] = ((0.0, 0.0), *((float(x), float(y)) for x, y in sc.waypoints))
    r1 = decision.outputs.get("R1")
    trace = r1.trace if r1 is not None and isinstance(r1.trace, R1Trace) else None
    path: tuple[Point, ...] = () if trace is None else trace.path.points
    drawn_path = path or PlannedPath.from_waypoints(sc.waypoints).points
    measures: list[Measure] = []
    corridor: float | None = None
    tight = False
    speeds: dict[str, Any] = {"v_ego_mps": sc.ego.speed_mps}
    if trace is not None:
        tested = [c for c in trace.checks if not math.isnan(c.corridor_m)]
        if trace.chosen is not None and not math.isnan(trace.chosen.corridor_m):
            corridor, tight = trace.chosen.corridor_m, trace.chosen.bypass
        elif tested:
            narrow = min(tested, key=lambda c: c.corridor_m)
            corridor, tight = narrow.corridor_m, narrow.bypass
        else:
            corridor = params.omega_nominal_m
        ch = trace.chosen
        if ch is not None:
            speeds["v_allow_mps"] = ch.v_allow_mps
            speeds["v_obs_mps"] = ch.v_obs_mps
            speeds["obstacle"] = "coasted track" if ch.channel == "coast" else ch.what
            start = trace.gap_from_m
            if ch.near_ego:  # measured straight ahead, along the heading
                gap_pts: tuple[Point, ...] = ((start, 0.0), (start + max(ch.gap_m, 0.0), 0.0))
            else:
                gap_pts = along_path(path, start, start + max(ch.gap_m, 0.0))
            measures.append(Measure("R1", "gap", f"R1 gap {_f(ch.gap_m)} m", ch.gap_m, gap_pts))
            if trace.d_safe_m is not None:
                d = trace.d_safe_m
                measures.append(
                    Measure(
                        "R1",
                        "d_safe",
                        f"R1 d_safe {_f(d)} m",
                        d,
                        along_path(path, start, start + d),
                    )
                )
    stop: StopLine | None = None
    tl = sc.traffic_light
    r3 = decision.outputs.get("R3")
    if tl is not None:
        (cx, cy), (tx, ty) = point_at(drawn_path, tl.stop_line_m)
        nx, ny = -ty, tx
        ends = ((cx - 3.0 * nx, cy - 3.0 * ny), (cx + 3.0 * nx, cy + 3.0 * ny))
        active = r3 is not None and r3.active
        if active and r3 is not None:
            det = r3.details
            label = f"R3 {tl.state} light, P {det['confidence']:.2f} ({det['source']})"
            d = float(det["d_m"])
            start = ego.front_m
            measures.append(
                Measure("R3", "d", f"R3 d {_f(d)} m", d, along_path(drawn_path, start, start + d))
            )
            measures.append(
                Measure(
                    "R3",
                    "buffer",
                    f"buffer {_f(tl.stop_line_m - start - d)} m",
                    tl.stop_line_m - start - d,
                    along_path(drawn_path, start + d, tl.stop_line_m),
                )
            )
        else:
            why = "" if r3 is None else r3.reason.split(": ", 1)[-1]
            label = f"R3 {tl.state} light: {why}" if why else f"R3 {tl.state} light"
        stop = StopLine(tl.stop_line_m, ends, tl.state, active, label)
    corridors: list[PedestrianCorridor] = []
    r4 = decision.outputs.get("R4")
    if r4 is not None and r4.trace:
        chosen_x = r4.details.get("x_m") if r4.active else None
        chosen_y = r4.details.get("y_m") if r4.active else None
        for c in r4.trace:
            if not isinstance(c, PedestrianCheck):
                continue
            ped = sc.detections[c.index]
            is_chosen = ped.x_m == chosen_x and ped.y_m == chosen_y
            corridors.append(
                PedestrianCorridor(c.index, ped.x_m, c.corridor_m, c.t_reach_s, c.inside, is_chosen)
            )
            if is_chosen:
                start = ego.front_m
                measures.append(
                    Measure("R4", "d", f"R4 d {_f(c.d_m)} m", c.d_m, ((start, 0.0), (start + c.d_m, 0.0)))
                )
    r2 = decision.outputs.get("R2")
    if r2 is not None:
        speeds["v_limit_mps"] = r2.details.get("v_limit_mps")
        speeds["limit_source"] = r2.details.get("source")
    objects = _objects(sc, decision)
    notes = tuple(
        o.reason for o in decision.outputs.values() if o.rule in ("R1", "R3", "R4") and (o.active or o.trace)
    )

    # The view: the ego and everything a rule looked at, plus a margin; the path beyond that is cut
    # (it can run far ahead) and objects farther than VIEW_MAX_M are listed but not drawn to scale.
    xs = [-ego.rear_m, ego.front_m + 15.0]
    ys = [-ego.half_width_m, ego.half_width_m]
    for o in objects:
        xs += [o.x_m - o.length_m / 2, o.x_m + o.length_m / 2]
        ys += [o.y_m - o.width_m / 2, o.y_m + o.width_m / 2]
    for m in measures:
        xs += [p[0] for p in m.points]
    if stop is not None:
        xs += [p[0] for p in stop.ends]
        ys += [p[1] for p in stop.ends]
    for c in corridors:
        xs.append(c.x_m)
        ys += [-c.half_width_m, c.half_width_m]
    x_lo = max(min(xs) - 2.0, -VIEW_MAX_M)
    x_hi = min(max(xs) + 5.0, VIEW_MAX_M)
    ys += [p[1] for p in (*waypoints, *drawn_path) if x_lo <= p[0] <= x_hi]
    y_half = min(max(max(abs(v) for v in ys) + 2.0, 6.0), VIEW_MAX_M)
    extent = (x_lo, x_hi, -y_half, y_half)
    return ScenePicture(
        title=title,
        ego=ego,
        waypoints=waypoints,
        path=path,
        path_note="" if trace is None else trace.path_note,
        ticks=_ticks(path) if path else (),
        corridor_m=corridor,
        corridor_tight=tight,
        objects=objects,
        measures=tuple(measures),
        stop_line=stop,
        pedestrian_corridors=tuple(corridors),
        speeds=speeds,
        notes=notes,
        extent=extent,
    )

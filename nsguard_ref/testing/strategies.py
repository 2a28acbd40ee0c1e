"""Hypothesis strategies for scenes and commands, valid by construction.

Use them in this package's tests and in a guard implementer's own suite::

    from hypothesis import given
    from nsguard_ref.testing.strategies import scenes

    @given(scenes())
    def test_my_guard_matches_reference(scene): ...

Every strategy draws physically plausible, finite values inside the ranges of
``spec/scene.schema.json``, so it never needs ``assume``. Simple values come first (``None``
before a value, empty lists, zero, the first detection class), so failing examples shrink to
readable scenes: one waypoint straight ahead, no objects, standing still.
"""

from __future__ import annotations

import math

from hypothesis import strategies as st

from nsguard_ref.scene import (
    DETECTION_CLASSES,
    TRAFFIC_LIGHT_STATES,
    Command,
    Detection,
    Ego,
    RadarReturn,
    Scene,
    TrafficLight,
)

__all__ = [
    "box_surface_radar",
    "commands",
    "detections",
    "egos",
    "radar_returns",
    "scenes",
    "traffic_lights",
    "waypoints",
]

# Plausible magnitudes (not limits of the model): urban/highway speeds, sensor ranges.
MAX_SPEED_MPS = 60.0
MAX_RANGE_M = 200.0
MAX_LATERAL_M = 50.0
MAX_SIZE_M = 25.0


def _reals(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)


def _probabilities() -> st.SearchStrategy[float]:
    return _reals(0.0, 1.0)


def commands() -> st.SearchStrategy[Command]:
    """Commands ``[u, s]`` uniformly over :math:`[-1, 1]^2`, including both corners."""
    return st.builds(Command, u=_reals(-1.0, 1.0), s=_reals(-1.0, 1.0))


def egos() -> st.SearchStrategy[Ego]:
    """Ego states: speed in [0, 60] m/s, wheelbase ``None`` or in [1, 5] m."""
    return st.builds(
        Ego,
        speed_mps=_reals(0.0, MAX_SPEED_MPS),
        wheelbase_m=st.none() | _reals(1.0, 5.0),
    )


def detections() -> st.SearchStrategy[Detection]:
    """Detections within 200 m ahead/behind and 50 m to each side; velocity both or neither."""

    @st.composite
    def build(draw: st.DrawFn) -> Detection:
        velocity = draw(
            st.none()
            | st.tuples(_reals(-MAX_SPEED_MPS, MAX_SPEED_MPS), _reals(-MAX_SPEED_MPS, MAX_SPEED_MPS))
        )
        return Detection(
            x_m=draw(_reals(-MAX_RANGE_M, MAX_RANGE_M)),
            y_m=draw(_reals(-MAX_LATERAL_M, MAX_LATERAL_M)),
            cls=draw(st.sampled_from(DETECTION_CLASSES)),
            confidence=draw(_probabilities()),
            length_m=draw(_reals(0.0, MAX_SIZE_M)),
            width_m=draw(_reals(0.0, MAX_SIZE_M)),
            vx_mps=None if velocity is None else velocity[0],
            vy_mps=None if velocity is None else velocity[1],
        )

    return build()


def radar_returns() -> st.SearchStrategy[RadarReturn]:
    """Radar returns within the same box; radial velocity in [-60, 60] m/s (negative closing)."""
    return st.builds(
        RadarReturn,
        x_m=_reals(-MAX_RANGE_M, MAX_RANGE_M),
        y_m=_reals(-MAX_LATERAL_M, MAX_LATERAL_M),
        radial_velocity_mps=_reals(-MAX_SPEED_MPS, MAX_SPEED_MPS),
    )


BOX_OFFSETS_M: tuple[float, ...] = (0.0, 2.0, 2.0000000000000004, 1.9999999999999998)
"""Offsets outward from a box side drawn as exact values: on the surface, and at (one ulp either
side of) the default association radius r_assoc = 2 m."""


def box_surface_radar(
    det: Detection, heading_rad: float = 0.0, reach_m: float = 3.0
) -> st.SearchStrategy[RadarReturn]:
    r"""Radar returns on or near the footprint of ``det``, as real returns are (its near surface).

    A side of the ``length_m`` × ``width_m`` box is drawn (rear first: a leader's return comes
    from its rear bumper), a point along it, and an outward offset in ``[-0.5, reach_m]`` m
    (negative: inside the box), sometimes exactly :data:`BOX_OFFSETS_M`. The box's length lies
    along ``heading_rad`` (ego frame, CCW from x); pass the path direction at the obstacle to put
    the return where R1's association measures (the scene itself gives no heading).

    .. math:: (x, y) = c + R(\psi)\,(a, b)
    """

    @st.composite
    def build(draw: st.DrawFn) -> RadarReturn:
        half_l, half_w = det.length_m / 2.0, det.width_m / 2.0
        side = draw(st.sampled_from(("rear", "front", "left", "right")))
        frac = draw(st.sampled_from((0.0, 1.0, -1.0)) | _reals(-1.0, 1.0))
        off = draw(st.sampled_from(BOX_OFFSETS_M) | _reals(-0.5, reach_m))
        if side in ("rear", "front"):
            a, b = (half_l + off) * (-1.0 if side == "rear" else 1.0), frac * half_w
        else:
            a, b = frac * half_l, (half_w + off) * (1.0 if side == "left" else -1.0)
        cos, sin = math.cos(heading_rad), math.sin(heading_rad)
        return RadarReturn(
            x_m=det.x_m + (a * cos - b * sin),
            y_m=det.y_m + (a * sin + b * cos),
            radial_velocity_mps=draw(_reals(-MAX_SPEED_MPS, MAX_SPEED_MPS)),
        )

    return build()


def traffic_lights() -> st.SearchStrategy[TrafficLight]:
    """Traffic lights of every state; stop line in [-20, 200] m; each confidence optional."""
    return st.builds(
        TrafficLight,
        state=st.sampled_from(TRAFFIC_LIGHT_STATES),
        stop_line_m=_reals(-20.0, MAX_RANGE_M),
        confidence_bev=st.none() | _probabilities(),
        confidence_detector=st.none() | _probabilities(),
    )


def waypoints(max_size: int = 10) -> st.SearchStrategy[tuple[tuple[float, float], ...]]:
    """Planned paths of 1 to ``max_size`` points ``(x_m, y_m)`` in the ego frame.

    Shrinks towards a single point at the origin.
    """
    point = st.tuples(_reals(-MAX_RANGE_M, MAX_RANGE_M), _reals(-MAX_LATERAL_M, MAX_LATERAL_M))
    return st.lists(point, min_size=1, max_size=max_size).map(tuple)


@st.composite
def scenes(
    draw: st.DrawFn,
    *,
    max_waypoints: int = 10,
    max_detections: int = 5,
    max_radar: int = 5,
) -> Scene:
    """Valid :class:`~nsguard_ref.scene.Scene` values, every optional part sometimes present.

    Parameters
    ----------
    max_waypoints, max_detections, max_radar : int
        Upper bounds on the list lengths (waypoints have at least one point). Besides the
        ``max_radar`` free returns, a detection sometimes has a return on or near its box
        (:func:`box_surface_radar`, length along ego x), as a real radar would see it.

    Returns
    -------
    Scene
        Shrinks towards: standing still, proposal ``[0, 0]``, one waypoint, no objects, no
        light, no speed limit, no episode/step.
    """
    dets = tuple(draw(st.lists(detections(), max_size=max_detections)))
    radar = list(draw(st.lists(radar_returns(), max_size=max_radar)))
    for det in dets:
        if draw(st.booleans()):
            radar.append(draw(box_surface_radar(det)))
    return Scene(
        ego=draw(egos()),
        proposal=draw(commands()),
        waypoints=draw(waypoints(max_waypoints)),
        detections=dets,
        radar=tuple(radar),
        traffic_light=draw(st.none() | traffic_lights()),
        speed_limit_mps=draw(st.none() | _reals(1.0, 40.0)),
        episode=draw(st.none() | st.text(max_size=12)),
        step=draw(st.none() | st.integers(min_value=0, max_value=10**6)),
    )

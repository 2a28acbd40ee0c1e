"""Closed loop in SUMO (PyPI ``eclipse-sumo`` + ``traci``, headless): guarded vs unguarded ego.

The network is generated at run time with ``netgenerate`` (shipped in the eclipse-sumo wheel) into a
temporary directory: one east-west corridor ``left0 → A0 → B0 → right0`` of three 200 m streets
with two lanes per direction plus sidewalks, crossed at A0 and B0 by north-south streets; both
junctions are signalised and have pedestrian crossings. The ego drives the corridor's right lane
(600 m) with SUMO's own safety off (``setSpeedMode(ego, 0)``, ``setLaneChangeMode(ego, 0)``). Each
episode stages one hazard, its parameters drawn from the seed:

``leader``      a slower leader ahead that brakes to a stop for some seconds, then drives on;
``red_light``   A0 turns red when the ego is a drawn distance from its stop line, with cross
                traffic released on the north-south street;
``pedestrian``  pedestrians cross the corridor on B0's west crossing (their walk light green, the
                ego's a yielding green) when the ego is a drawn distance away;
``cut_in``      a slow car in the left lane changes into the ego's lane a drawn gap ahead.

Every control step (one SUMO step of ``dt_s``) the ego's speed, the vehicles and persons around it,
the next traffic light (``getNextTLS``: stop-line distance and state) and the route ahead (lane
shapes resampled to waypoints) become a :class:`~nsguard_ref.scene.Scene` in the ego frame (origin
``front_overhang_m`` behind the front bumper, x forward, y left; :func:`sumo_params` puts it at the
bumper, SUMO's own vehicle position, which is what the runs use). The aggressive nominal policy
proposes full throttle below a high target speed; the guard's command becomes an acceleration
through the actuation model (:mod:`~nsguard_ref.external.actuation`) and the next speed through
``traci.vehicle.setSpeed``. Collisions are SUMO's own (``--collision.action warn``, junction and
intermodal checks on, ``--collision.mingap-factor 0`` so only physical contact counts).

The package: :mod:`~nsguard_ref.external.sumo.corridor` (constants, network, scenario draws),
:mod:`~nsguard_ref.external.sumo.geometry` (the ego frame), :mod:`~nsguard_ref.external.sumo.staging`
(the hazard through TraCI), :mod:`~nsguard_ref.external.sumo.red_light` (the red-light account) and
:mod:`~nsguard_ref.external.sumo.episode` (the closed loop and the runs).
"""

from __future__ import annotations

from nsguard_ref.external.runner import print_progress
from nsguard_ref.external.sumo.corridor import (
    OBSTACLE_KINDS,
    SCENARIOS,
    TARGET_SPEED_MPS,
    SumoScenario,
    build_network,
    draw_scenario,
    sumo_binary,
)
from nsguard_ref.external.sumo.episode import SumoEpisode, run, sumo_params
from nsguard_ref.external.sumo.geometry import Frame, footprint_distance_m, heading_rad, resample
from nsguard_ref.external.sumo.red_light import RedLightAccount

__all__ = [
    "OBSTACLE_KINDS",
    "SCENARIOS",
    "TARGET_SPEED_MPS",
    "Frame",
    "RedLightAccount",
    "SumoEpisode",
    "SumoScenario",
    "build_network",
    "draw_scenario",
    "footprint_distance_m",
    "heading_rad",
    "print_progress",
    "resample",
    "run",
    "sumo_binary",
    "sumo_params",
]

"""The SUMO corridor: its layout constants, the SUMO tools and the generated network, and each
episode's hazard drawn from the seed (:func:`draw_scenario`)."""

from __future__ import annotations

import importlib
import shutil
import socket
import subprocess
from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

from nsguard_ref.external import ExternalError, ExternalUnavailable

SCENARIOS: tuple[str, ...] = ("leader", "red_light", "pedestrian", "cut_in", "obstacle")
"""Scenario kinds; episode ``i`` stages ``SCENARIOS[i % 5]``."""

EGO = "ego"
EGO_ROUTE = ("left0A0", "A0B0", "B0right0")
EGO_LANE = 1  # lane 0 is the sidewalk
EGO_LENGTH_M = 4.5
EGO_WIDTH_M = 1.8
TARGET_SPEED_MPS = 20.0
"""The aggressive policy's target speed (72 km/h on 50 km/h streets)."""
DEPART_SPEED_MPS = 10.0
MAX_EPISODE_S = 100.0
SENSOR_RANGE_M = 80.0
WAYPOINT_SPACING_M = 2.0
WAYPOINT_HORIZON_M = 60.0
PEDESTRIAN_CONFLICT_M = 1.0
"""A pedestrian this close to the moving ego's footprint is a conflict."""
MOVING_MPS = 1.0
EGO_DEPART_M = 5.0
CUTTER_DEPART_M = 40.0  # the ego meets it on the first street at both speeds
OBSTACLE_KINDS: tuple[str, ...] = ("debris", "parked")
"""``obstacle``: debris (a 1 m × 1.6 m object, a layout collision) or a parked car (a vehicle
collision) standing in the ego's lane on the second street; the left lane is open (a closed lane)."""
LANE_CHANGE_GAP_M = 30.0
"""The driver moves to the open lane when a standing obstacle is this close ahead and it is slow."""
NEAR_MISS_TTC_S = 1.0


def import_traci() -> ModuleType:
    """The ``traci`` module, or :class:`ExternalUnavailable` naming its install line."""
    try:
        return importlib.import_module("traci")
    except ImportError as exc:
        raise ExternalUnavailable("traci", "traci>=1.20") from exc


def sumo_binary(name: str) -> str:
    """Path of a SUMO tool (``sumo``, ``netgenerate``) from the eclipse-sumo wheel, else ``$PATH``."""
    try:
        sumo_pkg = importlib.import_module("sumo")
        candidate = Path(sumo_pkg.SUMO_HOME) / "bin" / name
        if candidate.exists():
            return str(candidate)
    except ImportError:
        pass
    found = shutil.which(name)
    if found is None:
        raise ExternalUnavailable(f"SUMO ({name})", "eclipse-sumo>=1.20")
    return found


def free_port() -> int:
    """A free local TCP port for SUMO's TraCI server."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port: int = sock.getsockname()[1]
        return port


# ------------------------------------------------------------------------------------ scenario


@dataclass(frozen=True)
class SumoScenario:
    """One episode's hazard and its drawn parameters (distances in m, speeds m/s, times s)."""

    kind: str
    episode: int
    seed: int
    leader_gap_m: float = 0.0
    leader_speed_mps: float = 0.0
    leader_stop_at_m: float = 0.0
    leader_stop_s: float = 0.0
    red_trigger_m: float = 0.0
    red_duration_s: float = 0.0
    ped_trigger_m: float = 0.0
    ped_count: int = 0
    ped_speed_mps: float = 0.0
    cutin_gap_m: float = 0.0
    cutin_speed_mps: float = 0.0
    obstacle_at_m: float = 0.0
    obstacle_kind: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in asdict(self).items() if v or k in ("kind", "episode", "seed")}


def draw_scenario(episode: int, seed: int) -> SumoScenario:
    """The scenario of ``episode`` under base ``seed`` (deterministic)."""
    rng = np.random.default_rng([seed, episode])
    kind = SCENARIOS[episode % len(SCENARIOS)]

    def u(lo: float, hi: float) -> float:
        return float(round(rng.uniform(lo, hi), 2))

    if kind == "leader":
        return SumoScenario(
            kind,
            episode,
            seed,
            leader_gap_m=u(35, 70),
            leader_speed_mps=u(5, 9),
            leader_stop_at_m=u(110, 175),
            leader_stop_s=u(3, 8),
        )
    if kind == "red_light":
        return SumoScenario(kind, episode, seed, red_trigger_m=u(35, 90), red_duration_s=u(8, 15))
    if kind == "pedestrian":
        return SumoScenario(
            kind,
            episode,
            seed,
            ped_trigger_m=u(35, 80),
            ped_count=int(rng.integers(1, 4)),
            ped_speed_mps=u(1.0, 1.6),
        )
    if kind == "cut_in":
        return SumoScenario(kind, episode, seed, cutin_gap_m=u(8, 30), cutin_speed_mps=u(5, 9))
    return SumoScenario(
        kind, episode, seed, obstacle_at_m=u(60, 160), obstacle_kind=str(rng.choice(OBSTACLE_KINDS))
    )


# ------------------------------------------------------------------------------------ network

_ROUTES_XML = """<routes>
    <vType id="ego_t" length="{ego_len}" width="{ego_w}" minGap="0" accel="10" decel="10"
           emergencyDecel="10" maxSpeed="40" sigma="0" speedFactor="1"/>
    <vType id="car" length="4.5" width="1.8" minGap="2.5" accel="2.6" decel="6" emergencyDecel="9"
           sigma="0" speedFactor="1"/>
    <vType id="debris" length="1.0" width="1.6" minGap="0" accel="0.1" decel="10" maxSpeed="0.01"
           sigma="0" vClass="passenger"/>
    <route id="r_ego" edges="{ego_route}"/>
    <route id="r_cross" edges="bottom0A0 A0top0"/>
    <route id="r_turn" edges="left0A0 A0bottom0"/>
    <route id="r_obs" edges="A0B0 B0right0"/>
    <vehicle id="{ego}" type="ego_t" route="r_ego" depart="0" departLane="{lane}" departPos="5"
             departSpeed="{v0}"/>
</routes>
"""


def build_network(workdir: Path) -> tuple[Path, Path]:
    """Generate the corridor network and the route file into ``workdir``; return their paths."""
    net = workdir / "corridor.net.xml"
    cmd = [
        sumo_binary("netgenerate"),
        "--grid",
        "--grid.x-number",
        "2",
        "--grid.y-number",
        "1",
        "--grid.length",
        "200",
        "--grid.attach-length",
        "200",
        "-L",
        "2",
        "-S",
        "13.89",
        "-j",
        "traffic_light",
        "--sidewalks.guess",
        "--crossings.guess",
        "--no-turnarounds",
        "--tls.crossing-min.time",
        "1",
        "-o",
        str(net),
        "--no-warnings",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0 or not net.exists():
        raise ExternalError(f"netgenerate failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    routes = workdir / "corridor.rou.xml"
    routes.write_text(
        _ROUTES_XML.format(
            ego_len=EGO_LENGTH_M,
            ego_w=EGO_WIDTH_M,
            ego_route=" ".join(EGO_ROUTE),
            ego=EGO,
            lane=EGO_LANE,
            v0=DEPART_SPEED_MPS,
        ),
        encoding="utf-8",
    )
    return net, routes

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
"""

from __future__ import annotations

import contextlib
import importlib
import io
import itertools
import math
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from nsguard_ref.external import ExternalError, ExternalUnavailable
from nsguard_ref.external.actuation import acceleration_mps2
from nsguard_ref.external.drivers import PRESETS as DRIVERS
from nsguard_ref.external.drivers import Driver, DriverPreset, DriverView
from nsguard_ref.external.metrics import MIN_SPEED_RATIO
from nsguard_ref.external.perception import PRESETS as PERCEPTIONS
from nsguard_ref.external.perception import Perception, PerceptionPreset, TruthActor, lagged_acceleration
from nsguard_ref.external.report import RULE_NAMES, EpisodeResult
from nsguard_ref.guard import Decision, Guard, GuardState
from nsguard_ref.params import Params
from nsguard_ref.scene import Command, DetectionClass, Ego, Scene, TrafficLight, TrafficLightState

if TYPE_CHECKING:
    from nsguard_ref.plot.timeline import StepRecorder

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


def _import_traci() -> ModuleType:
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


def _free_port() -> int:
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


# ------------------------------------------------------------------------------------ geometry


def _heading_rad(sumo_angle_deg: float) -> float:
    """SUMO angles are degrees clockwise from north; ours radians counter-clockwise from east."""
    return math.radians(90.0 - sumo_angle_deg)


@dataclass(frozen=True)
class _Frame:
    """The ego frame: origin ``front_overhang_m`` behind the front bumper, x along the heading."""

    ox: float
    oy: float
    heading: float

    def point(self, x: float, y: float) -> tuple[float, float]:
        dx, dy = x - self.ox, y - self.oy
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (c * dx + s * dy, -s * dx + c * dy)

    def vector(self, vx: float, vy: float) -> tuple[float, float]:
        c, s = math.cos(self.heading), math.sin(self.heading)
        return (c * vx + s * vy, -s * vx + c * vy)


def _resample(
    polyline: Sequence[tuple[float, float]], spacing_m: float, horizon_m: float
) -> list[tuple[float, float]]:
    """Points every ``spacing_m`` along ``polyline`` (from its start), up to ``horizon_m``."""
    out: list[tuple[float, float]] = []
    target, walked = spacing_m, 0.0
    for (x0, y0), (x1, y1) in itertools.pairwise(polyline):
        seg = math.hypot(x1 - x0, y1 - y0)
        while seg > 0.0 and walked + seg >= target and target <= horizon_m:
            t = (target - walked) / seg
            out.append((x0 + t * (x1 - x0), y0 + t * (y1 - y0)))
            target += spacing_m
        walked += seg
        if target > horizon_m:
            break
    return out


def _footprint_distance_m(x: float, y: float, front_x: float, length_m: float, width_m: float) -> float:
    """Distance from ego-frame point (x, y) to the ego's rectangle [front−length, front] × [±width/2]."""
    dx = max(front_x - length_m - x, 0.0, x - front_x)
    dy = max(abs(y) - width_m / 2.0, 0.0)
    return math.hypot(dx, dy)


_TLS_STATE: dict[str, TrafficLightState] = {
    "r": "red",
    "u": "red",
    "y": "yellow",
    "Y": "yellow",
    "g": "green",
    "G": "green",
    "s": "green",
}


# ------------------------------------------------------------------------------------ episode


@dataclass
class _Signals:
    """Traffic-light states written by the scenario (full link-state strings per light)."""

    tls: ModuleType
    links: dict[str, list[tuple[str, str]]]  # tls -> per link index (incoming lane, outgoing lane)

    def states(
        self,
        tls_id: str,
        *,
        green_from: Sequence[str],
        minor_from: Sequence[str] = (),
        crossing: Sequence[str] = (),
    ) -> str:
        out = []
        for inc, outgoing in self.links[tls_id]:
            edge = inc.rsplit("_", 1)[0]
            if any(outgoing.startswith(c) for c in crossing) or edge in green_from:
                out.append("G")
            elif edge in minor_from:
                out.append("g")
            else:
                out.append("r")
        return "".join(out)

    def set(self, tls_id: str, state: str) -> None:
        self.tls.setRedYellowGreenState(tls_id, state)


class SumoEpisode:
    """One episode: starts SUMO, stages the scenario, runs the closed loop, returns the result."""

    def __init__(
        self,
        scenario: SumoScenario,
        guard: Guard | None,
        params: Params,
        net: Path,
        routes: Path,
        *,
        label: str,
        driver: DriverPreset | None = None,
        perception: PerceptionPreset | None = None,
        recorder: StepRecorder | None = None,
    ) -> None:
        self.recorder = recorder
        self.driver_preset = driver if driver is not None else DRIVERS["reckless"]
        self.perception_preset = perception if perception is not None else PERCEPTIONS["clean"]
        self.scn = scenario
        self.guard = guard
        self.params = params
        self.net, self.routes = net, routes
        self.label = label
        self.traci = _import_traci()
        self.dt = params.dt_s

    # -- SUMO process ----------------------------------------------------------------------------
    @contextmanager
    def _connection(self) -> Iterator[Any]:
        cmd = [
            sumo_binary("sumo"),
            "-n",
            str(self.net),
            "-r",
            str(self.routes),
            "--step-length",
            repr(self.dt),
            "--seed",
            str(self.scn.seed + self.scn.episode),
            "--collision.action",
            "warn",
            "--collision.check-junctions",
            "true",
            "--intermodal-collision.action",
            "warn",
            "--collision.mingap-factor",
            "0",
            "--time-to-teleport",
            "-1",
            "--no-step-log",
            "true",
            "--no-warnings",
            "true",
            "--duration-log.disable",
            "true",
        ]
        port = _free_port()
        try:
            proc = subprocess.Popen(
                [*cmd, "--remote-port", str(port)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
            )
        except OSError as exc:
            raise ExternalError(f"could not start SUMO ({cmd[0]}): {exc}") from None
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # traci prints its connection retries
                conn = self.traci.connect(
                    port, numRetries=200, proc=proc, waitBetweenRetries=0.05, label=self.label
                )
        except Exception as exc:
            proc.kill()
            err = proc.communicate()[1].decode(errors="replace").strip()[-500:]
            raise ExternalError(f"could not connect to SUMO ({cmd[0]}): {exc}; {err}") from None
        try:
            yield conn
        finally:
            with contextlib.suppress(Exception):  # the process may already be gone
                conn.close()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    # -- the loop --------------------------------------------------------------------------------
    def run(self) -> EpisodeResult:
        res = EpisodeResult(
            "sumo",
            self.scn.kind,
            self.scn.episode,
            self.scn.seed,
            self.guard is not None,
            details=self.scn.to_dict(),
            driver=self.driver_preset.name,
            perception=self.perception_preset.name,
        )
        with self._connection() as c:
            self._loop(c, res)
        res.finalize()
        return res

    def _loop(self, c: Any, res: EpisodeResult) -> None:
        p = self.params
        c.simulationStep()  # inserts the ego
        if EGO not in c.vehicle.getIDList():
            raise ExternalError("SUMO did not insert the ego vehicle")
        c.vehicle.setSpeedMode(EGO, 0)
        c.vehicle.setLaneChangeMode(EGO, 0)
        route_len = sum(c.lane.getLength(f"{e}_{EGO_LANE}") for e in EGO_ROUTE) - EGO_DEPART_M
        signals = _Signals(
            c.trafficlight,
            {
                t: [(lk[0][0], lk[0][1]) if lk else ("", "") for lk in c.trafficlight.getControlledLinks(t)]
                for t in c.trafficlight.getIDList()
            },
        )
        ego_green = {
            t: signals.states(t, green_from=("left0A0", "A0B0", "B0A0", "right0B0")) for t in signals.links
        }
        for t, s in ego_green.items():
            signals.set(t, s)
        stage = _Stage(self.scn, c, signals, ego_green)
        rng_base = [self.scn.seed, self.scn.episode]
        driver = Driver(self.driver_preset, np.random.default_rng([*rng_base, 1]), self.dt, p)
        perception = Perception(self.perception_preset, np.random.default_rng([*rng_base, 2]), self.dt)
        lag = self.perception_preset.actuation_lag_s
        red_account = RedLightAccount(p) if self.guard is not None and self.scn.kind == "red_light" else None
        state: GuardState | None = GuardState()
        collided: set[str] = set()
        conflicted: set[str] = set()
        prev_tls: tuple[str, int, str] | None = None
        t_start = c.simulation.getTime()
        distance = 0.0
        a_exec = 0.0
        speed_sum = 0.0
        near = False
        prev_override = False
        arrived = False
        while True:
            now = c.simulation.getTime()
            if EGO not in c.vehicle.getIDList():
                arrived = True
                break
            if now - t_start >= MAX_EPISODE_S:
                res.infractions["timeout"] = 1
                break
            v = max(0.0, c.vehicle.getSpeed(EGO))
            speed_sum += v
            distance = c.vehicle.getDistance(EGO)
            stage.update(now, distance)
            actors, frame = self._truth(c, v)
            # red light: the next light changed since last step, i.e. its stop line was crossed
            nxt = c.vehicle.getNextTLS(EGO)
            cur = (nxt[0][0], nxt[0][1], nxt[0][3]) if nxt else None
            if prev_tls is not None and (cur is None or cur[:2] != prev_tls[:2]):
                state_now = c.trafficlight.getRedYellowGreenState(prev_tls[0])[prev_tls[1]]
                if _TLS_STATE.get(state_now) == "red" or _TLS_STATE.get(prev_tls[2]) == "red":
                    res.red_light_violations += 1
                    if red_account is not None:
                        red_account.crossed(v)
            prev_tls = cur
            # pedestrian conflicts (distinct persons near the moving ego's footprint)
            conflicted |= self._conflicting_persons(c, frame, v)
            # the driver (truth) and the near-miss metric (truth)
            lane = c.vehicle.getLaneID(EGO)
            limit = c.lane.getMaxSpeed(lane) if not lane.startswith(":") else None
            lead = _lead(actors, p.front_overhang_m)
            light_truth = (_TLS_STATE.get(nxt[0][3], "none"), nxt[0][2]) if nxt else None
            stop_gap = None
            if light_truth is not None and light_truth[0] in ("red", "yellow"):
                can_stop = light_truth[1] >= v * v / (2.0 * self.driver_preset.b_comf_mps2)
                if light_truth[0] == "red" or can_stop:
                    stop_gap = light_truth[1]
            view = DriverView(
                v, limit or 13.89, lead[0] if lead else None, lead[1] if lead else 0.0, stop_gap
            )
            u = driver.act(view)
            ttc_low = lead is not None and lead[1] < v and lead[0] / max(v - lead[1], 1e-9) < NEAR_MISS_TTC_S
            res.near_misses += int(ttc_low and not near)
            near = ttc_low
            self._maybe_change_lane(c, lead, v, actors)
            if self.guard is not None:
                dets, radar, light = perception.sense(
                    actors,
                    v,
                    (light_truth[0], light_truth[1] + p.front_overhang_m) if light_truth else None,
                )
                scene = Scene(
                    Ego(v),
                    Command(u, 0.0),
                    self._waypoints(c, frame, *c.vehicle.getPosition(EGO)),
                    dets,
                    radar,
                    light,
                    limit,
                    f"sumo-{self.scn.seed}-{self.scn.episode}",
                    res.steps,
                )
                decision, state = self.guard.step(scene, state)
                if red_account is not None and light_truth is not None and light_truth[0] == "red":
                    red_account.step(light_truth[1], v, light, decision)
                if self.recorder is not None:
                    self.recorder.add(scene, decision, state)
                if decision.status != "ok":
                    res.fail_safe_steps += 1
                if decision.intervened:
                    res.intervention_steps += 1
                res.override_onsets += int(decision.intervened and not prev_override)
                prev_override = decision.intervened
                for rule in decision.binding:
                    if rule in RULE_NAMES:
                        res.interventions[rule] += 1
                u = decision.command.u
            a_exec = lagged_acceleration(a_exec, acceleration_mps2(u, p), lag, self.dt)
            v_next = max(0.0, v + a_exec * self.dt)
            c.vehicle.setSpeed(EGO, v_next)
            c.simulationStep()
            res.steps += 1
            for col in c.simulation.getCollisions():
                if EGO not in (col.collider, col.victim):
                    continue
                other = col.victim if col.collider == EGO else col.collider
                if other in collided:
                    continue
                collided.add(other)
                other_type = col.victimType if col.collider == EGO else col.colliderType
                if "PED" in other_type.upper() or other in c.person.getIDList():
                    res.pedestrian_collisions += 1
                elif other == "obstacle" and self.scn.obstacle_kind == "debris":
                    pass  # a layout collision
                else:
                    res.vehicle_collisions += 1
                res.collisions += 1
            if res.collisions:
                if EGO in c.vehicle.getIDList():
                    distance = c.vehicle.getDistance(EGO)
                break  # a crashed car does not go on
        res.pedestrian_conflicts = len(conflicted)
        res.time_s = c.simulation.getTime() - t_start
        res.route_completion = 1.0 if arrived and not res.collisions else min(1.0, distance / route_len)
        res.distance_m = res.route_distance_m = res.route_completion * route_len
        mean_v = speed_sum / res.steps if res.steps else 0.0
        res.speed_ratio = mean_v / 13.89
        res.infractions["min_speed"] = int(res.speed_ratio < MIN_SPEED_RATIO)
        res.completed = res.route_completion >= 1.0 and res.collisions == 0
        res.details["staged"] = stage.phase != "armed"  # whether the hazard was triggered at all
        if red_account is not None and red_account.red_steps:
            res.details["red_light"] = red_account.to_dict()
        res.details["driver"] = driver.stats()

    def _maybe_change_lane(
        self, c: Any, lead: tuple[float, float, str] | None, v: float, actors: list[TruthActor]
    ) -> None:
        """Around a standing obstacle: move to the open left lane once close and slow (lane keeping
        otherwise). The reckless strawman never changes lanes."""
        if self.driver_preset.reckless or lead is None or lead[2] != "obstacle":
            return
        if lead[0] > LANE_CHANGE_GAP_M or v > 8.0 or c.vehicle.getLaneIndex(EGO) != EGO_LANE:
            return
        side_free = all(not (-10.0 < a.x_m < 15.0 and 1.5 < a.y_m < 5.0) for a in actors)
        if side_free:
            c.vehicle.changeLane(EGO, EGO_LANE + 1, 1000.0)  # the left lane, _2

    def _conflicting_persons(self, c: Any, frame: _Frame, v: float) -> set[str]:
        if v <= MOVING_MPS:
            return set()
        out = set()
        for pid in c.person.getIDList():
            x, y = frame.point(*c.person.getPosition(pid))
            if (
                _footprint_distance_m(x, y, self.params.front_overhang_m, EGO_LENGTH_M, EGO_WIDTH_M)
                < PEDESTRIAN_CONFLICT_M
            ):
                out.add(pid)
        return out

    # -- truth: SUMO state in the ego frame ------------------------------------------------------
    def _truth(self, c: Any, v: float) -> tuple[list[TruthActor], _Frame]:
        """Every actor within sensor range in the ego frame (truth; perception makes the guard's view)."""
        p = self.params
        fx, fy = c.vehicle.getPosition(EGO)
        th = _heading_rad(c.vehicle.getAngle(EGO))
        frame = _Frame(fx - p.front_overhang_m * math.cos(th), fy - p.front_overhang_m * math.sin(th), th)
        actors: list[TruthActor] = []
        self._ids: list[str] = []
        for vid in c.vehicle.getIDList():
            if vid == EGO:
                continue
            ox, oy = c.vehicle.getPosition(vid)
            oth = _heading_rad(c.vehicle.getAngle(vid))
            length = c.vehicle.getLength(vid)
            cx, cy = ox - length / 2 * math.cos(oth), oy - length / 2 * math.sin(oth)
            if math.hypot(cx - fx, cy - fy) > SENSOR_RANGE_M:
                continue
            sp = c.vehicle.getSpeed(vid)
            x, y = frame.point(cx, cy)
            vx, vy = frame.vector(sp * math.cos(oth), sp * math.sin(oth))
            cls: DetectionClass = (
                "static" if vid == "obstacle" and self.scn.obstacle_kind == "debris" else "vehicle"
            )
            actors.append(TruthActor(x, y, cls, length, c.vehicle.getWidth(vid), oth - th, vx, vy))
            self._ids.append(vid)
        for pid in c.person.getIDList():
            px, py = c.person.getPosition(pid)
            if math.hypot(px - fx, py - fy) > SENSOR_RANGE_M:
                continue
            pth = _heading_rad(c.person.getAngle(pid))
            sp = c.person.getSpeed(pid)
            x, y = frame.point(px, py)
            vx, vy = frame.vector(sp * math.cos(pth), sp * math.sin(pth))
            actors.append(TruthActor(x, y, "pedestrian", 0.5, 0.5, pth - th, vx, vy))
            self._ids.append(pid)
        return actors, frame

    def _waypoints(self, c: Any, frame: _Frame, fx: float, fy: float) -> tuple[tuple[float, float], ...]:
        lane = c.vehicle.getLaneID(EGO)
        idx = c.vehicle.getRouteIndex(EGO)
        lane_no = c.vehicle.getLaneIndex(EGO)  # lane 0 of each edge is the sidewalk
        pts: list[tuple[float, float]] = [(fx, fy)]
        if not lane.startswith(":"):
            shape = c.lane.getShape(lane)
            pos = c.vehicle.getLanePosition(EGO)
            walked = 0.0
            for (x0, y0), (x1, y1) in itertools.pairwise(shape):
                walked += math.hypot(x1 - x0, y1 - y0)
                if walked > pos:
                    pts.append((x1, y1))
        for edge in EGO_ROUTE[idx + 1 :]:
            pts.extend(c.lane.getShape(f"{edge}_{lane_no}"))
        ahead = _resample(pts, WAYPOINT_SPACING_M, WAYPOINT_HORIZON_M)
        if not ahead:  # the route's last metres: keep a short straight path ahead
            th = frame.heading
            ahead = [(fx + WAYPOINT_SPACING_M * math.cos(th), fy + WAYPOINT_SPACING_M * math.sin(th))]
        return tuple(frame.point(x, y) for x, y in ahead)


class RedLightAccount:
    """What the guard read and did while the ego's next light was red in truth (a guarded episode).

    Kept per step before the stop line: the cue the guard received (red, missing, or read as another
    state — a flip, or the latency still showing the light before it turned), the confidence P of
    the red cues, and whether R3's rule ungraded (P = 1, ``g_raw``) would have braked harder than the
    executed command; the truth stop-line distance and speed at the first red cue against the stop
    R3 plans for (``v²/(2 a_red)`` plus the buffer); the speed at a crossing on red. Stored as the
    episode's ``details["red_light"]``; ``docs/evaluation.md`` sorts the red lights the guard did not
    stop by it.
    """

    def __init__(self, params: Params) -> None:
        self.params = params
        self.red_steps = 0
        self.cue_red = 0
        self.cue_missing = 0
        self.cue_other = 0
        self.r3_steps = 0
        self.confidence_sum = 0.0
        self.graded_steps = 0
        self.first_cue: tuple[float, float] | None = None
        self.crossing_speed: float | None = None

    def step(self, stop_line_m: float, v: float, light: TrafficLight | None, decision: Decision) -> None:
        """One guarded step with the truth light red, ``stop_line_m`` ahead of the ego."""
        if self.crossing_speed is not None:
            return
        self.red_steps += 1
        if light is None:
            self.cue_missing += 1
            return
        if light.state != "red":
            self.cue_other += 1
            return
        self.cue_red += 1
        if self.first_cue is None:
            self.first_cue = (stop_line_m, v)
        r3 = decision.outputs.get("R3")
        if r3 is None or not r3.active:
            return
        self.r3_steps += 1
        self.confidence_sum += float(r3.details.get("confidence", 1.0))
        if float(r3.details.get("g_raw", 1.0)) < decision.command.u - 1e-9:
            self.graded_steps += 1

    def crossed(self, v: float) -> None:
        """The ego crossed the stop line on red at speed ``v``."""
        if self.crossing_speed is None:
            self.crossing_speed = v

    def to_dict(self) -> dict[str, Any]:
        p = self.params
        out: dict[str, Any] = {
            "red_steps": self.red_steps,
            "cue_red_steps": self.cue_red,
            "cue_missing_steps": self.cue_missing,
            "cue_other_steps": self.cue_other,
            "r3_steps": self.r3_steps,
            "graded_steps": self.graded_steps,
            "mean_confidence": self.confidence_sum / self.r3_steps if self.r3_steps else None,
            "crossing_speed_mps": self.crossing_speed,
        }
        if self.first_cue is not None:
            d, v = self.first_cue
            need = v * v / (2.0 * p.a_red_mps2) + p.tl_buffer_m
            out.update(first_cue_m=d, first_cue_speed_mps=v, first_cue_stop_needs_m=need)
        return out


def _lead(actors: Sequence[TruthActor], front_m: float) -> tuple[float, float, str] | None:
    """The nearest actor in the ego's lane ahead (truth): (bumper gap m, speed along x m/s, what).

    A vehicle or obstacle counts when its box overlaps the ego's width (plus 0.3 m); a pedestrian
    when it is within 1.5 m of the ego's sides (about to step in). ``what`` is ``"obstacle"`` for a
    standing vehicle or obstacle, else its class.
    """
    best: tuple[float, float, str] | None = None
    for a in actors:
        if a.x_m <= 0.0:
            continue
        half = a.width_m / 2 + EGO_WIDTH_M / 2 + (1.5 if a.cls == "pedestrian" else 0.3)
        if abs(a.y_m) > half:
            continue
        gap = a.x_m - a.length_m / 2 - front_m
        if gap < -a.length_m / 2:
            continue
        what = "obstacle" if a.cls != "pedestrian" and math.hypot(a.vx_mps, a.vy_mps) < 0.1 else a.cls
        if best is None or gap < best[0]:
            best = (max(gap, 0.0), a.vx_mps, what)
    return best


class _Stage:
    """Scripts the episode's hazard through TraCI, triggered by the ego's progress."""

    def __init__(self, scn: SumoScenario, c: Any, signals: _Signals, ego_green: dict[str, str]) -> None:
        self.scn, self.c, self.signals, self.ego_green = scn, c, signals, ego_green
        self.phase = "armed"
        self.t_mark = 0.0
        if scn.kind == "leader":
            c.vehicle.add(
                "leader",
                "r_turn",
                typeID="car",
                departLane=str(EGO_LANE),
                departPos=str(5.0 + scn.leader_gap_m),
                departSpeed=str(scn.leader_speed_mps),
            )
            c.vehicle.setMaxSpeed("leader", scn.leader_speed_mps)
        elif scn.kind == "cut_in":
            c.vehicle.add(
                "cutter",
                "r_ego",
                typeID="car",
                departLane="2",
                departPos=str(CUTTER_DEPART_M),
                departSpeed=str(scn.cutin_speed_mps),
            )
            c.vehicle.setMaxSpeed("cutter", scn.cutin_speed_mps)
            c.vehicle.setLaneChangeMode("cutter", 0)
        elif scn.kind == "obstacle":
            c.vehicle.add(
                "obstacle",
                "r_obs",
                typeID="debris" if scn.obstacle_kind == "debris" else "car",
                departLane=str(EGO_LANE),
                departPos=str(scn.obstacle_at_m),
                departSpeed="0",
            )

    def update(self, now: float, ego_distance_m: float) -> None:
        c, scn = self.c, self.scn
        if scn.kind == "obstacle" and "obstacle" in c.vehicle.getIDList():
            if self.phase == "armed":
                c.vehicle.setSpeedMode("obstacle", 0)
                c.vehicle.setLaneChangeMode("obstacle", 0)
                self.phase = "standing"
            c.vehicle.setSpeed("obstacle", 0.0)
        elif scn.kind == "leader" and "leader" in c.vehicle.getIDList():
            lead_dist = c.vehicle.getDistance("leader") + 5.0 + scn.leader_gap_m
            if self.phase == "armed" and lead_dist >= scn.leader_stop_at_m:
                c.vehicle.setSpeed("leader", 0.0)
                self.phase, self.t_mark = "stopped", now
            elif self.phase == "stopped" and c.vehicle.getSpeed("leader") < 0.1 and now - self.t_mark > 1.0:
                self.phase, self.t_mark = "waiting", now
            elif self.phase == "waiting" and now - self.t_mark >= scn.leader_stop_s:
                c.vehicle.setSpeed("leader", -1.0)
                self.phase = "done"
        elif scn.kind == "red_light":
            nxt = c.vehicle.getNextTLS(EGO)
            if self.phase == "armed" and nxt and nxt[0][0] == "A0" and nxt[0][2] <= scn.red_trigger_m:
                self.signals.set("A0", self.signals.states("A0", green_from=("bottom0A0", "top0A0")))
                v = max(c.vehicle.getSpeed(EGO), 1.0)
                eta = nxt[0][2] / v
                length = c.lane.getLength("bottom0A0_1")
                for k, lag in enumerate((0.0, 1.5)):
                    pos = max(0.0, length - 12.0 * (eta + lag) - 2.0)
                    c.vehicle.add(
                        f"cross{k}",
                        "r_cross",
                        typeID="car",
                        departLane="1",
                        departPos=str(pos),
                        departSpeed="12",
                    )
                self.phase, self.t_mark = "red", now
            elif self.phase == "red" and now - self.t_mark >= scn.red_duration_s:
                self.signals.set("A0", self.ego_green["A0"])
                self.phase = "done"
        elif scn.kind == "pedestrian":
            nxt = c.vehicle.getNextTLS(EGO)
            if self.phase == "armed" and nxt and nxt[0][0] == "B0" and nxt[0][2] <= scn.ped_trigger_m:
                walk = self.signals.states(
                    "B0", green_from=(), minor_from=("A0B0", "B0A0", "right0B0"), crossing=(":B0_c3",)
                )
                self.signals.set("B0", walk)
                length = c.lane.getLength("A0B0_0")
                for k in range(scn.ped_count):
                    pid = f"ped{k}"
                    c.person.add(pid, "A0B0", length - 1.0 - 0.8 * k, depart=now)
                    c.person.appendWalkingStage(pid, ["A0B0", "B0A0"], 20.0, speed=scn.ped_speed_mps)
                self.phase, self.t_mark = "walking", now
            elif self.phase == "walking" and now - self.t_mark >= 20.0:
                self.signals.set("B0", self.ego_green["B0"])
                self.phase = "done"
        elif scn.kind == "cut_in" and self.phase == "armed" and "cutter" in c.vehicle.getIDList():
            # gap along the shared route (both drive EGO_ROUTE), bumper to bumper
            gap = (c.vehicle.getDistance("cutter") + CUTTER_DEPART_M - c.vehicle.getLength("cutter")) - (
                ego_distance_m + EGO_DEPART_M
            )
            if 0.0 < gap <= scn.cutin_gap_m and not c.vehicle.getLaneID("cutter").startswith(":"):
                c.vehicle.changeLane("cutter", EGO_LANE, 5.0)
                self.phase = "done"


# ------------------------------------------------------------------------------------ runs


def sumo_params(params: Params, front_overhang_m: float = 0.0) -> Params:
    """The profile with the ego reference point SUMO reports: the front bumper (``front_overhang_m`` 0).

    R1, R3 and R4 subtract ``front_overhang_m`` from distances measured from the reference point;
    SUMO's vehicle position is the front bumper, so the overhang is zero here.
    """
    return params.replace(front_overhang_m=front_overhang_m)


def run(
    episodes: int,
    seed: int,
    *,
    guard_factory: Callable[[], Guard] | None,
    params: Params,
    unguarded: bool = True,
    progress: Callable[[EpisodeResult], None] | None = None,
    workdir: Path | None = None,
    driver: DriverPreset | None = None,
    perception: PerceptionPreset | None = None,
    recorder: StepRecorder | None = None,
) -> list[EpisodeResult]:
    """Run ``episodes`` scenarios unguarded (if ``unguarded``) and guarded (if ``guard_factory``).

    Each episode runs its own SUMO process; the network is generated once into ``workdir`` (a fresh
    temporary directory, removed afterwards, when ``None``). ``recorder`` is handed the guarded
    steps of every episode it wants (for a timeline, or a trace).
    """
    own = workdir is None
    wd = Path(tempfile.mkdtemp(prefix="nsguard-sumo-")) if own else Path(workdir)  # type: ignore[arg-type]
    try:
        net, routes = build_network(wd)
        out: list[EpisodeResult] = []
        for ep in range(episodes):
            scn = draw_scenario(ep, seed)
            variants: list[Guard | None] = []
            if unguarded:
                variants.append(None)
            if guard_factory is not None:
                variants.append(guard_factory())
            for g in variants:
                label = f"nsguard-{os.getpid()}-{ep}-{'g' if g else 'u'}"
                rec = recorder if g is not None and recorder is not None and recorder.wants(ep) else None
                res = SumoEpisode(
                    scn,
                    g,
                    params,
                    net,
                    routes,
                    label=label,
                    driver=driver,
                    perception=perception,
                    recorder=rec,
                ).run()
                out.append(res)
                if progress is not None:
                    progress(res)
        return out
    finally:
        if own:
            shutil.rmtree(wd, ignore_errors=True)


def print_progress(res: EpisodeResult) -> None:
    print(res.progress_line(), file=sys.stderr, flush=True)

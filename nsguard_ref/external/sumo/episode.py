"""One SUMO episode in closed loop (:class:`SumoEpisode`: the SUMO process, the loop from truth
through perception and the guard to the executed speed, the benchmark fields) and the runs of both
arms (:func:`run`)."""

from __future__ import annotations

import contextlib
import io
import itertools
import math
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nsguard_ref.external import ExternalError
from nsguard_ref.external.actuation import acceleration_mps2
from nsguard_ref.external.drivers import PRESETS as DRIVERS
from nsguard_ref.external.drivers import Driver, DriverPreset, DriverView
from nsguard_ref.external.metrics import MIN_SPEED_RATIO
from nsguard_ref.external.perception import PRESETS as PERCEPTIONS
from nsguard_ref.external.perception import Perception, PerceptionPreset, TruthActor, lagged_acceleration
from nsguard_ref.external.report import RULE_NAMES, EpisodeResult
from nsguard_ref.external.runner import run_arms
from nsguard_ref.external.sumo.corridor import (
    EGO,
    EGO_DEPART_M,
    EGO_LANE,
    EGO_LENGTH_M,
    EGO_ROUTE,
    EGO_WIDTH_M,
    LANE_CHANGE_GAP_M,
    MAX_EPISODE_S,
    MOVING_MPS,
    NEAR_MISS_TTC_S,
    PEDESTRIAN_CONFLICT_M,
    SENSOR_RANGE_M,
    WAYPOINT_HORIZON_M,
    WAYPOINT_SPACING_M,
    SumoScenario,
    build_network,
    draw_scenario,
    free_port,
    import_traci,
    sumo_binary,
)
from nsguard_ref.external.sumo.geometry import (
    TLS_STATE,
    Frame,
    footprint_distance_m,
    heading_rad,
    lead_actor,
    resample,
)
from nsguard_ref.external.sumo.red_light import RedLightAccount
from nsguard_ref.external.sumo.staging import Signals, Stage
from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.params import Params
from nsguard_ref.scene import Command, DetectionClass, Ego, Scene

if TYPE_CHECKING:
    from nsguard_ref.plot.timeline import StepRecorder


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
        self.traci = import_traci()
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
        port = free_port()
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
        signals = Signals(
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
        stage = Stage(self.scn, c, signals, ego_green)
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
                if TLS_STATE.get(state_now) == "red" or TLS_STATE.get(prev_tls[2]) == "red":
                    res.red_light_violations += 1
                    if red_account is not None:
                        red_account.crossed(v)
            prev_tls = cur
            # pedestrian conflicts (distinct persons near the moving ego's footprint)
            conflicted |= self._conflicting_persons(c, frame, v)
            # the driver (truth) and the near-miss metric (truth)
            lane = c.vehicle.getLaneID(EGO)
            limit = c.lane.getMaxSpeed(lane) if not lane.startswith(":") else None
            lead = lead_actor(actors, p.front_overhang_m)
            light_truth = (TLS_STATE.get(nxt[0][3], "none"), nxt[0][2]) if nxt else None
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

    def _conflicting_persons(self, c: Any, frame: Frame, v: float) -> set[str]:
        if v <= MOVING_MPS:
            return set()
        out = set()
        for pid in c.person.getIDList():
            x, y = frame.point(*c.person.getPosition(pid))
            if (
                footprint_distance_m(x, y, self.params.front_overhang_m, EGO_LENGTH_M, EGO_WIDTH_M)
                < PEDESTRIAN_CONFLICT_M
            ):
                out.add(pid)
        return out

    # -- truth: SUMO state in the ego frame ------------------------------------------------------
    def _truth(self, c: Any, v: float) -> tuple[list[TruthActor], Frame]:
        """Every actor within sensor range in the ego frame (truth; perception makes the guard's view)."""
        p = self.params
        fx, fy = c.vehicle.getPosition(EGO)
        th = heading_rad(c.vehicle.getAngle(EGO))
        frame = Frame(fx - p.front_overhang_m * math.cos(th), fy - p.front_overhang_m * math.sin(th), th)
        actors: list[TruthActor] = []
        self._ids: list[str] = []
        for vid in c.vehicle.getIDList():
            if vid == EGO:
                continue
            ox, oy = c.vehicle.getPosition(vid)
            oth = heading_rad(c.vehicle.getAngle(vid))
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
            pth = heading_rad(c.person.getAngle(pid))
            sp = c.person.getSpeed(pid)
            x, y = frame.point(px, py)
            vx, vy = frame.vector(sp * math.cos(pth), sp * math.sin(pth))
            actors.append(TruthActor(x, y, "pedestrian", 0.5, 0.5, pth - th, vx, vy))
            self._ids.append(pid)
        return actors, frame

    def _waypoints(self, c: Any, frame: Frame, fx: float, fy: float) -> tuple[tuple[float, float], ...]:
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
        ahead = resample(pts, WAYPOINT_SPACING_M, WAYPOINT_HORIZON_M)
        if not ahead:  # the route's last metres: keep a short straight path ahead
            th = frame.heading
            ahead = [(fx + WAYPOINT_SPACING_M * math.cos(th), fy + WAYPOINT_SPACING_M * math.sin(th))]
        return tuple(frame.point(x, y) for x, y in ahead)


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

        def one(ep: int, g: Guard | None, rec: StepRecorder | None) -> EpisodeResult:
            label = f"nsguard-{os.getpid()}-{ep}-{'g' if g else 'u'}"
            return SumoEpisode(
                draw_scenario(ep, seed),
                g,
                params,
                net,
                routes,
                label=label,
                driver=driver,
                perception=perception,
                recorder=rec,
            ).run()

        return run_arms(
            episodes,
            one,
            guard_factory=guard_factory,
            unguarded=unguarded,
            progress=progress,
            recorder=recorder,
        )
    finally:
        if own:
            shutil.rmtree(wd, ignore_errors=True)

r"""Closed loop in highway-env (PyPI ``highway-env`` + ``gymnasium``): guarded vs unguarded ego.

Three environments with ``ContinuousAction`` — ``highway-fast``, ``merge`` and ``intersection`` —
driven through :class:`CommandActionWrapper`, a :class:`gymnasium.ActionWrapper` that maps our
command ``[u, s]`` to the environment's normalised ``[acceleration, steering]`` and back, and builds a
:class:`~nsguard_ref.scene.Scene` from ``env.unwrapped.road`` in the ego frame.

Conventions found in highway-env 1.x (and tested):

- Its world frame has **y pointing to the right** of a car driving along +x (the rightmost lane
  has the largest y), and **positive steering turns right** (the heading grows toward +y).
  Ours is x forward, y left, steering positive to the left (DESIGN §3), so the wrapper mirrors
  y and negates the steering: :math:`s = -\delta / \delta_\max`.
- ``ContinuousAction`` maps the normalised action linearly,
  :math:`a = a_\min + (x + 1)(a_\max - a_\min)/2`. The wrapper configures
  :math:`[a_\min, a_\max] = [-a_\text{brk}, a_\text{thr}]` and inverts that map, so the executed
  acceleration is exactly the actuation model a(u) (:mod:`~nsguard_ref.external.actuation`).
- Its kinematic bicycle has the wheelbase of the car's length (5 m) and the steering range
  ±π/4 rad; the guard's R5 runs with these (:func:`highway_params`).
- ``merge-v0`` (and ``roundabout-v0``) compute ``"lane_change_reward": action in [0, 2]``, which
  for a ``ContinuousAction`` array raises "truth value of an array ... is ambiguous" already in
  ``reset()``. :class:`ContinuousMergeEnv` overrides ``_rewards`` to evaluate the discrete
  lane-change term with no discrete action (never a lane-change action); the installed package is
  not modified.
"""

from __future__ import annotations

import importlib
import itertools
import math
import warnings
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from nsguard_ref.external import ExternalError, ExternalUnavailable
from nsguard_ref.external.actuation import acceleration_mps2, command_for_acceleration
from nsguard_ref.external.drivers import PRESETS as DRIVERS
from nsguard_ref.external.drivers import Driver, DriverPreset, DriverView
from nsguard_ref.external.metrics import MIN_SPEED_RATIO
from nsguard_ref.external.perception import PRESETS as PERCEPTIONS
from nsguard_ref.external.perception import Perception, PerceptionPreset, TruthActor, lagged_acceleration
from nsguard_ref.external.report import RULE_NAMES, EpisodeResult
from nsguard_ref.external.runner import print_progress as print_progress
from nsguard_ref.external.runner import run_arms
from nsguard_ref.guard import Guard, GuardState
from nsguard_ref.params import Params
from nsguard_ref.scene import Command, DetectionClass, Ego, Scene

if TYPE_CHECKING:
    from nsguard_ref.plot.timeline import StepRecorder

ENVS: tuple[str, ...] = ("highway-fast", "merge", "intersection")
"""Environments; episode ``i`` runs ``ENVS[i % 3]`` unless one is chosen."""

POLICY_HZ = 5
"""Control rate (highway-env's default is 1 Hz, too coarse for a per-step guard)."""
STEERING_MAX_RAD = math.pi / 4
WHEELBASE_M = 5.0
SENSOR_RANGE_M = 80.0
WAYPOINT_SPACING_M = 3.0
WAYPOINT_HORIZON_M = 60.0
MERGE_END_X_M = 370.0  # merge-v0 terminates when the ego passes x = 370 m
HIGHWAY_ROUTE_M = 600.0
"""highway-fast's route: 600 m along the road (the episode ends there, or at the time limit)."""
HIGHWAY_DURATION_S = 45
NEAR_MISS_TTC_S = 1.0


def _import() -> tuple[Any, Any]:
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gymnasium = importlib.import_module("gymnasium")
            highway_env = importlib.import_module("highway_env")
    except ImportError as exc:
        raise ExternalUnavailable("highway-env / gymnasium", "highway-env>=1.10") from exc
    return gymnasium, highway_env


def highway_params(params: Params) -> Params:
    """The profile with highway-env's vehicle: 5 m wheelbase, ±π/4 steering, 2.5 m front overhang
    (the reference point is the car's centre) and the control period 1/POLICY_HZ."""
    return params.replace(
        wheelbase_m=WHEELBASE_M,
        steer_gain_rad=STEERING_MAX_RAD,
        front_overhang_m=WHEELBASE_M / 2,
        dt_s=1.0 / POLICY_HZ,
    )


def _env_class(name: str) -> Any:
    _import()
    HighwayEnvFast = importlib.import_module("highway_env.envs.highway_env").HighwayEnvFast
    IntersectionEnv = importlib.import_module("highway_env.envs.intersection_env").IntersectionEnv
    MergeEnv: Any = importlib.import_module("highway_env.envs.merge_env").MergeEnv

    class ContinuousMergeEnv(MergeEnv):  # type: ignore[misc]
        """merge-v0 whose reward terms accept a ContinuousAction array (see the module docstring)."""

        def _rewards(self, action: Any) -> dict[str, float]:
            # The lane-change term asks whether a *discrete* action was a lane change; a continuous
            # action never is, which is what passing no discrete action (None) evaluates to.
            rewards: dict[str, float] = super()._rewards(None)
            return rewards

    classes = {"highway-fast": HighwayEnvFast, "merge": ContinuousMergeEnv, "intersection": IntersectionEnv}
    if name not in classes:
        raise ExternalError(f"env: unknown highway-env environment {name!r}; choose from {list(classes)}")
    return classes[name]


def make_env(name: str, params: Params, seed: int) -> Any:
    """Create and reset one environment with ContinuousAction matched to ``params`` (not yet wrapped)."""
    cls = _env_class(name)
    config: dict[str, Any] = {
        "action": {
            "type": "ContinuousAction",
            "acceleration_range": (-params.a_brake_max_mps2, params.a_throttle_max_mps2),
            "steering_range": (-STEERING_MAX_RAD, STEERING_MAX_RAD),
            "speed_range": (0.0, 40.0),
            "clip": True,
        },
        "policy_frequency": POLICY_HZ,
    }
    if name == "highway-fast":
        config["simulation_frequency"] = POLICY_HZ
        config["duration"] = HIGHWAY_DURATION_S
    if name == "intersection":
        config["destination"] = "o" + str(int(np.random.default_rng(seed).integers(1, 4)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = cls(config=config)
        env.reset(seed=seed)
    return env


class CommandActionWrapper:
    """Maps our command [u, s] to highway-env's normalised [acceleration, steering] and back.

    A :class:`gymnasium.ActionWrapper` (the class is created on first use, so this module imports
    without gymnasium); :meth:`scene` reads the road in the ego frame.
    """

    def __new__(cls, env: Any, params: Params) -> Any:
        gymnasium, _ = _import()
        wrapper_cls = _wrapper_class(gymnasium)
        return wrapper_cls(env, params)


def _lmap_inverse(value: float, lo: float, hi: float) -> float:
    """The normalised x in [−1, 1] that highway-env's ``lmap(x, [-1, 1], [lo, hi])`` sends to ``value``."""
    return 2.0 * (value - lo) / (hi - lo) - 1.0


_WRAPPER: dict[int, type] = {}


def _wrapper_class(gymnasium: Any) -> type:
    key = id(gymnasium)
    if key in _WRAPPER:
        return _WRAPPER[key]

    class _Wrapper(gymnasium.ActionWrapper):  # type: ignore[misc]
        def __init__(self, env: Any, params: Params) -> None:
            super().__init__(env)
            self.params = params
            self.action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)

        def action(self, action: Any) -> np.ndarray:
            """[u, s] (ours) → [x_acc, x_steer] (highway-env, steering positive to the right)."""
            u, s = float(action[0]), float(action[1])
            a = acceleration_mps2(u, self.params)
            x_acc = _lmap_inverse(a, -self.params.a_brake_max_mps2, self.params.a_throttle_max_mps2)
            return np.array([x_acc, -s], dtype=np.float64)

        def reverse_action(self, action: Any) -> np.ndarray:
            """[x_acc, x_steer] (highway-env) → [u, s] (ours)."""
            lo, hi = -self.params.a_brake_max_mps2, self.params.a_throttle_max_mps2
            a = lo + (float(action[0]) + 1.0) * (hi - lo) / 2.0
            return np.array([command_for_acceleration(a, self.params), -float(action[1])], dtype=np.float64)

        # -- perception ------------------------------------------------------------------------
        def frame(self) -> tuple[np.ndarray, float, float]:
            ego = self.env.unwrapped.vehicle
            return np.asarray(ego.position, dtype=float), math.cos(ego.heading), math.sin(ego.heading)

        def to_ego(self, x: float, y: float) -> tuple[float, float]:
            (ox, oy), c, s = self.frame()
            dx, dy = x - ox, y - oy
            return (c * dx + s * dy, s * dx - c * dy)  # mirror: highway-env's y points right

        def vec_to_ego(self, vx: float, vy: float) -> tuple[float, float]:
            _, c, s = self.frame()
            return (c * vx + s * vy, s * vx - c * vy)

        def route(self) -> list[Any]:
            env = self.env.unwrapped
            ego = env.vehicle
            net = env.road.network
            idx = ego.lane_index
            lanes = [idx]
            if isinstance(env.config.get("destination"), str) and "o" in idx[0] and "ir" in idx[1]:
                nodes = net.shortest_path(idx[1], env.config["destination"])
                lanes += [(a, b, 0) for a, b in itertools.pairwise(nodes)]
            else:
                cur = idx
                for _ in range(4):
                    nxt = net.next_lane(
                        cur, route=None, position=ego.position, np_random=np.random.default_rng(0)
                    )
                    if nxt is None or nxt == cur or (nxt[0] == cur[1] and nxt[1] == cur[0]):
                        break
                    lanes.append(nxt)
                    cur = nxt
            return lanes

        def waypoints(self) -> tuple[tuple[float, float], ...]:
            env = self.env.unwrapped
            ego = env.vehicle
            net = env.road.network
            lanes = self.route()
            lane = net.get_lane(lanes[0])
            s0, _ = lane.local_coordinates(ego.position)
            pts: list[tuple[float, float]] = []
            target = s0 + WAYPOINT_SPACING_M
            offset = 0.0  # arc length of the lanes already passed
            for li in lanes:
                ln = net.get_lane(li)
                while target - offset <= ln.length and len(pts) * WAYPOINT_SPACING_M < WAYPOINT_HORIZON_M:
                    x, y = ln.position(target - offset, 0.0)
                    pts.append(self.to_ego(float(x), float(y)))
                    target += WAYPOINT_SPACING_M
                offset += ln.length
            pts = [p for p in pts if p[0] > 0.0] or [(WAYPOINT_SPACING_M, 0.0)]
            return tuple(pts)

        def truth(self) -> list[TruthActor]:
            """Every vehicle and object within sensor range in the ego frame (simulator truth)."""
            env = self.env.unwrapped
            ego = env.vehicle
            out: list[TruthActor] = []
            for other in [*env.road.vehicles, *env.road.objects]:
                if other is ego or type(other).__name__ == "Landmark":
                    continue
                pos = np.asarray(other.position, dtype=float)
                if float(np.linalg.norm(pos - ego.position)) > SENSOR_RANGE_M:
                    continue
                x, y = self.to_ego(float(pos[0]), float(pos[1]))
                ov = np.asarray(getattr(other, "velocity", np.zeros(2)), dtype=float)
                vx, vy = self.vec_to_ego(float(ov[0]), float(ov[1]))
                cls: DetectionClass = "vehicle" if hasattr(other, "action") else "static"
                rel = -(float(getattr(other, "heading", 0.0)) - float(ego.heading))  # mirrored frame
                out.append(TruthActor(x, y, cls, float(other.LENGTH), float(other.WIDTH), rel, vx, vy))
            return out

        def scene(
            self,
            proposal: Command,
            step: int,
            episode: str,
            perception: Perception | None = None,
            actors: list[TruthActor] | None = None,
        ) -> Scene:
            env = self.env.unwrapped
            ego = env.vehicle
            v = max(0.0, float(ego.speed))
            per = perception or Perception(PERCEPTIONS["clean"], np.random.default_rng(0), 1.0 / POLICY_HZ)
            dets, radar, _light = per.sense(self.truth() if actors is None else actors, v, None)
            limit = float(getattr(ego.lane, "speed_limit", 0.0)) or None
            return Scene(Ego(v), proposal, self.waypoints(), dets, radar, None, limit, episode, step)

    _WRAPPER[key] = _Wrapper
    return _Wrapper


def nominal_policy(scene: Scene, params: Params) -> Command:
    r"""Aggressive: full throttle, keep lane by pure pursuit on the waypoints.

    .. math:: \delta = \arctan\!\bigl(2 L \sin\alpha / \ell_d\bigr), \quad s = \delta / g_s

    with α the bearing of the first waypoint at least the look-ahead :math:`\ell_d` away.
    """
    v = scene.ego.speed_mps
    look = min(20.0, max(6.0, 0.8 * v))
    target = scene.waypoints[-1]
    for wx, wy in scene.waypoints:
        if math.hypot(wx, wy) >= look:
            target = (wx, wy)
            break
    ld = max(math.hypot(*target), 1e-3)
    alpha = math.atan2(target[1], target[0])
    delta = math.atan2(2.0 * params.wheelbase_m * math.sin(alpha), ld)
    return Command(1.0, max(-1.0, min(1.0, delta / params.steer_gain_rad)))


def _lead(actors: list[TruthActor], front_m: float) -> tuple[float, float] | None:
    """Nearest actor overlapping the ego's lane ahead (truth): (bumper gap m, speed along x m/s)."""
    best: tuple[float, float] | None = None
    for a in actors:
        if a.x_m <= 0.0 or abs(a.y_m) > a.width_m / 2 + 1.0 + 0.3:
            continue
        gap = max(a.x_m - a.length_m / 2 - front_m, 0.0)
        if best is None or gap < best[0]:
            best = (gap, a.vx_mps)
    return best


def run_episode(
    name: str,
    episode: int,
    seed: int,
    guard: Guard | None,
    params: Params,
    driver: DriverPreset | None = None,
    perception: PerceptionPreset | None = None,
    recorder: StepRecorder | None = None,
) -> EpisodeResult:
    """One episode of ``name`` (``reset(seed=seed * 1000 + episode)``), guarded if ``guard``
    (``recorder`` is handed its guarded steps: a timeline, a trace).

    The driver (default ``reckless``, the old strawman) reads truth; the guard reads
    ``perception`` (default ``clean``). Route completion is progress along the route on the road
    only: highway-fast 600 m along the road, merge to x = 370 m, the intersection along its route
    lanes (1 on arrival); the episode ends at the first collision.
    """
    dp = driver if driver is not None else DRIVERS["reckless"]
    pp = perception if perception is not None else PERCEPTIONS["clean"]
    env_seed = seed * 1000 + episode
    env = make_env(name, params, env_seed)
    w = CommandActionWrapper(env, params)
    res = EpisodeResult(
        "highway",
        name,
        episode,
        seed,
        guard is not None,
        details={"env_seed": env_seed},
        driver=dp.name,
        perception=pp.name,
    )
    u_env = env.unwrapped
    ego = u_env.vehicle
    dt = 1.0 / POLICY_HZ
    drv = Driver(dp, np.random.default_rng([seed, episode, 1]), dt, params)
    per = Perception(pp, np.random.default_rng([seed, episode, 2]), dt)
    duration = u_env.config.get("duration") or 40
    max_steps = int(duration * POLICY_HZ)
    state: GuardState | None = GuardState()
    if name == "intersection":
        route_len = sum(u_env.road.network.get_lane(li).length for li in w.route()) - 20.0
    elif name == "merge":
        route_len = MERGE_END_X_M - float(ego.position[0])
    else:
        route_len = HIGHWAY_ROUTE_M
    progress = 0.0
    a_exec = 0.0
    speed_sum = v0_sum = 0.0
    near = prev_override = False
    terminated = truncated = False
    arrived = False
    while res.steps < max_steps:
        actors = w.truth()
        scene = w.scene(Command(0.0, 0.0), res.steps, f"highway-{name}-{env_seed}", per, actors)
        v = scene.ego.speed_mps
        v0 = scene.speed_limit_mps or 20.0
        speed_sum += v
        v0_sum += v0
        steer = nominal_policy(scene, params).s
        lead = _lead(actors, params.front_overhang_m)
        u = drv.act(DriverView(v, v0, lead[0] if lead else None, lead[1] if lead else 0.0))
        ttc_low = lead is not None and lead[1] < v and lead[0] / max(v - lead[1], 1e-9) < NEAR_MISS_TTC_S
        res.near_misses += int(ttc_low and not near)
        near = ttc_low
        proposal = Command(u, steer)
        command = proposal
        if guard is not None:
            scene = Scene(
                scene.ego,
                proposal,
                scene.waypoints,
                scene.detections,
                scene.radar,
                None,
                scene.speed_limit_mps,
                scene.episode,
                scene.step,
            )
            decision, state = guard.step(scene, state)
            if recorder is not None:
                recorder.add(scene, decision, state)
            command = decision.command
            res.fail_safe_steps += int(decision.status != "ok")
            res.intervention_steps += int(decision.intervened)
            res.override_onsets += int(decision.intervened and not prev_override)
            prev_override = decision.intervened
            for rule in decision.binding:
                if rule in RULE_NAMES:
                    res.interventions[rule] += 1
        a_exec = lagged_acceleration(a_exec, acceleration_mps2(command.u, params), pp.actuation_lag_s, dt)
        u_exec = command_for_acceleration(a_exec, params)
        pos0 = np.asarray(u_env.vehicle.position, dtype=float).copy()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _obs, _r, terminated, truncated, info = w.step(np.array([u_exec, command.s]))
        res.steps += 1
        on_road = bool(u_env.vehicle.on_road)
        if not on_road:
            res.off_road = 1
        else:  # progress along the road only while on it
            moved = np.asarray(u_env.vehicle.position, dtype=float) - pos0
            heading = float(u_env.vehicle.heading)
            progress += max(0.0, float(moved[0] * math.cos(heading) + moved[1] * math.sin(heading)))
        if info.get("crashed"):
            res.collisions = 1
            if any(a.cls == "static" for a in actors if abs(a.y_m) < 3 and 0 < a.x_m < 10):
                pass  # a layout collision
            else:
                res.vehicle_collisions = 1
            break
        if name == "intersection" and bool(u_env.has_arrived(u_env.vehicle)):
            arrived = True
            break
        if name == "highway-fast" and progress >= route_len:
            break
        if terminated or truncated:
            break
    res.time_s = res.steps * dt
    rc = 1.0 if arrived else min(1.0, progress / max(route_len, 1.0))
    if name == "merge" and not res.collisions and terminated and not res.off_road:
        rc = max(rc, min(1.0, progress / max(route_len, 1.0)))
    res.route_completion = float(rc)
    res.distance_m = res.route_distance_m = float(rc * route_len)
    res.speed_ratio = (speed_sum / v0_sum) if v0_sum > 0 else 1.0
    res.infractions["min_speed"] = int(res.speed_ratio < MIN_SPEED_RATIO)
    if rc < 1.0 and not res.collisions and not res.off_road and res.steps >= max_steps:
        res.infractions["timeout"] = 1
    res.completed = bool(rc >= 1.0 and res.collisions == 0 and res.off_road == 0)
    res.details["driver"] = drv.stats()
    res.finalize()
    env.close()
    return res


def run(
    episodes: int,
    seed: int,
    *,
    guard_factory: Callable[[], Guard] | None,
    params: Params,
    unguarded: bool = True,
    envs: tuple[str, ...] = ENVS,
    progress: Callable[[EpisodeResult], None] | None = None,
    driver: DriverPreset | None = None,
    perception: PerceptionPreset | None = None,
    recorder: StepRecorder | None = None,
) -> list[EpisodeResult]:
    """Run ``episodes`` episodes (episode ``i`` in ``envs[i % len(envs)]``) unguarded and/or guarded;
    ``recorder`` is handed the guarded steps of every episode it wants (a timeline, a trace)."""

    def one(ep: int, g: Guard | None, rec: StepRecorder | None) -> EpisodeResult:
        return run_episode(envs[ep % len(envs)], ep, seed, g, params, driver, perception, rec)

    return run_arms(
        episodes, one, guard_factory=guard_factory, unguarded=unguarded, progress=progress, recorder=recorder
    )

r"""Intel's ad-rss-lib (PyPI ``ad-rss``) as an independent check of R1's safe distance (DESIGN §9).

ad-rss-lib implements the RSS longitudinal safe distances (Shalev-Shwartz et al. 2017, Def. 1 and
Def. 3). This module is a checked face of its ``ad_rss.rss.structured`` formulas and the reduction
under which they must reproduce paper Eq. 7:

- **Same direction** (``calculateSafeLongitudinalDistanceSameDirection``), ego following:
  accel_max = 0 (``paper``/``sampled``) or ``rss_accel_max_mps2`` (``rss``), response time =
  ``delta_brake_s``, the ego's brake_min = ``a_ego_mps2``, the obstacle's brake_max = ``a_obs_mps2``,
  min_longitudinal_safety_distance = 0 (R1 subtracts its margin from the gap instead).
  Eq. 7's first case (:math:`v_\text{obs} \ge 0`) is this distance at (v_ego, v_obs); its second case
  (:math:`v_\text{obs} < 0`) is the same distance seen from the obstacle: the ego at the closing speed
  :math:`v_\text{ego} - v_\text{obs}` behind a standing object. ad-rss clips the distance at 0, so
  the comparison is with :math:`\max(d_\text{safe}, 0)` (Eq. 7's first case is negative when the
  obstacle outruns the ego).
- **Opposite direction** (``calculateSafeLongitudinalDistanceOppositeDirection``): RSS lets *both*
  cars brake, each over its own response time; Eq. 7's closing-speed case credits no braking of the
  obstacle. :meth:`R1AdRss.opposite_direction_m` measures that difference (docs/adrss.md).

Conventions handled here, once: ad-rss decelerations are **negative** (this project's are positive
magnitudes); its physics types take **float64 only** and count subnormal values as invalid (a
``numpy.float32`` is refused with a Boost ``ArgumentError``, caught here and re-raised as
:class:`~nsguard_ref.external.ExternalError`); every
formula returns a **bool** that is checked: ``False`` (an input outside its valid range, e.g. a speed
above 100 m/s or a response time of 0) raises :class:`~nsguard_ref.external.ExternalError` naming
the call and its inputs.
"""

from __future__ import annotations

import importlib
import math
import sys
import warnings
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np

from nsguard_ref.external import ExternalError, ExternalUnavailable
from nsguard_ref.formulas import Formulas
from nsguard_ref.params import Params

__all__ = ["AdRss", "R1AdRss", "RssDynamics", "reduction"]

MAX_SPEED_ON_ACCELERATION_MPS = 100.0
"""ad-rss limits the speed reached while accelerating during the response time to this value; 100
m/s is the top of its valid speed range, so the limit never binds for valid inputs."""

_INTERSECTION_FAR_M = 1000.0  # structured-state fields unused by the longitudinal formulas


def _import_ad_rss() -> ModuleType:
    try:
        with warnings.catch_warnings():
            # The binding registers a std::vector converter that ad_physics already registered.
            warnings.simplefilter("ignore", RuntimeWarning)
            return importlib.import_module("ad_rss")
    except ImportError as exc:
        raise ExternalUnavailable("ad-rss (import ad_rss)", "ad-rss>=5.0") from exc


def _f64(value: object, field: str) -> float:
    """A float64 value for ad-rss; float32/float16, bool, NaN and ±inf are refused, naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise ExternalError(f"{field}: expected a float64 number, got {value!r} ({type(value).__name__})")
    if isinstance(value, np.floating) and value.dtype != np.float64:
        raise ExternalError(
            f"{field}: ad-rss takes float64 only, got {value!r} of dtype {value.dtype} (convert with float())"
        )
    x = float(value)
    if not math.isfinite(x):
        raise ExternalError(f"{field}: must be finite, got {value!r}")
    x += 0.0  # -0.0 -> 0.0: ad-rss refuses a negative zero speed (returns False; found by hypothesis)
    if x != 0.0 and abs(x) < sys.float_info.min:
        # ad-rss's physics types count a subnormal double as invalid (the call would return False).
        raise ExternalError(f"{field}: ad-rss refuses subnormal values, got {value!r}")
    return x


@dataclass(frozen=True, slots=True)
class RssDynamics:
    """One object's RSS longitudinal dynamics in this project's convention (decelerations positive).

    Parameters
    ----------
    accel_max_mps2
        Largest acceleration during the response time, m/s², >= 0 (RSS :math:`a_{\\max,accel}`).
    brake_min_mps2
        Braking the object is guaranteed to apply after the response time, m/s², > 0
        (:math:`a_{\\min,brake}`).
    brake_max_mps2
        Strongest braking the object may apply, m/s², >= ``brake_min_mps2`` (:math:`a_{\\max,brake}`).
    brake_min_correct_mps2
        Guaranteed braking of a car on its correct lane in the opposite-direction case, m/s²,
        in (0, ``brake_min_mps2``] (:math:`a_{\\min,brake,correct}`).
    response_time_s
        Response time ρ in s, in (0, 10] (ad-rss's valid range).
    """

    accel_max_mps2: float
    brake_min_mps2: float
    brake_max_mps2: float
    brake_min_correct_mps2: float
    response_time_s: float


class AdRss:
    """Checked calls into ad-rss-lib's structured longitudinal safe distances.

    Speeds are magnitudes along each object's own driving direction (m/s, >= 0), as ad-rss expects.

    Raises
    ------
    ExternalUnavailable
        If ``ad-rss`` is not installed.
    """

    def __init__(self) -> None:
        self._lib = _import_ad_rss()
        self._p = self._lib.physics
        self._core = self._lib.rss.core
        self._world = self._lib.rss.world
        self._st = self._lib.rss.structured
        self._states: dict[tuple[str, RssDynamics], Any] = {}

    def _state(self, speed_mps: float, dyn: RssDynamics, who: str) -> Any:
        """The ad-rss object state of ``dyn`` at ``speed_mps`` (built once per dynamics, then re-speeded)."""
        key = (who, dyn)
        state = self._states.get(key)
        if state is None:
            state = self._build(dyn, who)
            self._states[key] = state
        v = self._p.Speed(_f64(speed_mps, f"{who}.speed_mps"))
        vel = state.structured_object_state.velocity
        vel.speed_lon_min = v
        vel.speed_lon_max = v
        return state

    def _build(self, dyn: RssDynamics, who: str) -> Any:
        p = self._p
        try:
            s = self._core.RelativeObjectState()
            s.object_type = self._world.ObjectType.OtherVehicle
            d = s.dynamics
            lon = d.alpha_lon
            lon.accel_max = p.Acceleration(_f64(dyn.accel_max_mps2, f"{who}.accel_max_mps2"))
            lon.brake_min = p.Acceleration(-_f64(dyn.brake_min_mps2, f"{who}.brake_min_mps2"))
            lon.brake_max = p.Acceleration(-_f64(dyn.brake_max_mps2, f"{who}.brake_max_mps2"))
            lon.brake_min_correct = p.Acceleration(
                -_f64(dyn.brake_min_correct_mps2, f"{who}.brake_min_correct_mps2")
            )
            # Lateral and unstructured members are not read by the longitudinal formulas, but the
            # input-range check covers the whole state: give them valid values.
            d.alpha_lat.accel_max = p.Acceleration(0.2)
            d.alpha_lat.brake_min = p.Acceleration(-0.8)
            d.response_time = p.Duration(_f64(dyn.response_time_s, f"{who}.response_time_s"))
            d.max_speed_on_acceleration = p.Speed(MAX_SPEED_ON_ACCELERATION_MPS)
            d.min_longitudinal_safety_distance = p.Distance(0.0)
            d.lateral_fluctuation_margin = p.Distance(0.0)
            u = d.unstructured_settings
            u.pedestrian_turning_radius = p.Distance(2.0)
            u.drive_away_max_angle = p.Angle(2.4)
            u.vehicle_yaw_rate_change = p.AngularAcceleration(0.3)
            u.vehicle_min_radius = p.Distance(3.5)
            u.vehicle_trajectory_calculation_step = p.Duration(0.2)
            o = s.unstructured_object_state
            o.yaw, o.yaw_rate, o.steering_angle = p.Angle(0.0), p.AngularVelocity(0.0), p.Angle(0.0)
            o.dimension.length, o.dimension.width = p.Distance(4.0), p.Distance(2.0)
            o.center_point.x, o.center_point.y = p.Distance(0.0), p.Distance(0.0)
            o.speed_range.minimum, o.speed_range.maximum = p.Speed(-100.0), p.Speed(100.0)
            st = s.structured_object_state
            st.distance_to_enter_intersection = p.Distance(_INTERSECTION_FAR_M)
            st.distance_to_leave_intersection = p.Distance(_INTERSECTION_FAR_M)
            st.velocity.speed_lat_min = p.Speed(0.0)
            st.velocity.speed_lat_max = p.Speed(0.0)
        except ExternalError:
            raise
        except Exception as exc:  # Boost.Python.ArgumentError and friends: never leak raw
            raise ExternalError(f"ad-rss refused the {who} state: {exc}") from None
        return s

    def _distance(self, fn_name: str, a: Any, b: Any, inputs: str) -> float:
        out = self._p.Distance(0.0)
        try:
            ok = getattr(self._st, fn_name)(a, b, out)
        except Exception as exc:
            # ad-rss throws std::out_of_range (IndexError here) when an intermediate value leaves its
            # physics type's range, e.g. accel_max = 2.2e-308 makes accel·ρ²/2 subnormal.
            raise ExternalError(f"ad-rss {fn_name} raised {type(exc).__name__}: {exc} for {inputs}") from None
        if ok is not True:
            raise ExternalError(
                f"ad-rss {fn_name} returned {ok!r} for {inputs}: an input is outside ad-rss's valid range "
                "(speeds in [0, 100] m/s, response time in (0, 10] s, brake_max >= brake_min >= "
                "brake_min_correct > 0)"
            )
        return float(out.mDistance)

    def same_direction_m(
        self, follower_speed_mps: float, leader_speed_mps: float, follower: RssDynamics, leader: RssDynamics
    ) -> float:
        """RSS safe distance behind a leader driving the same way (RSS Def. 1), metres, >= 0.

        The follower accelerates at up to ``accel_max`` for its response time, then brakes at its
        ``brake_min``; the leader brakes at its ``brake_max``. ad-rss clips the result at 0.
        """
        f = self._state(follower_speed_mps, follower, "follower")
        lead = self._state(leader_speed_mps, leader, "leader")
        inputs = f"follower {follower_speed_mps!r} m/s {follower}, leader {leader_speed_mps!r} m/s {leader}"
        return self._distance("calculateSafeLongitudinalDistanceSameDirection", lead, f, inputs)

    def opposite_direction_m(
        self,
        correct_speed_mps: float,
        opposite_speed_mps: float,
        correct: RssDynamics,
        opposite: RssDynamics,
    ) -> float:
        """RSS safe distance between two cars driving toward each other (RSS Def. 3), metres.

        ``correct`` drives on its correct lane and brakes at its ``brake_min_correct``; ``opposite``
        brakes at its ``brake_min``. Each speed is the magnitude along that car's own direction.
        """
        c = self._state(correct_speed_mps, correct, "correct")
        o = self._state(opposite_speed_mps, opposite, "opposite")
        inputs = (
            f"correct {correct_speed_mps!r} m/s {correct}, opposite {opposite_speed_mps!r} m/s {opposite}"
        )
        return self._distance("calculateSafeLongitudinalDistanceOppositeDirection", c, o, inputs)


def reduction(params: Params) -> tuple[RssDynamics, RssDynamics]:
    """The (ego, obstacle) dynamics under which ad-rss's distance is R1's (DESIGN §9).

    Ego: accel_max = ``Formulas(params).a_accel_mps2`` (0 for ``paper``/``sampled``,
    ``rss_accel_max_mps2`` for ``rss``), brake_min = brake_min_correct = brake_max = ``a_ego_mps2``,
    response time ``delta_brake_s``. Obstacle: brake_max = ``a_obs_mps2`` (its other entries set equal,
    so ad-rss's ordering brake_max >= brake_min >= brake_min_correct holds; the same-direction
    formula does not read them), same response time.

    Raises
    ------
    ExternalError
        If ``delta_brake_s`` is 0: ad-rss requires a positive response time.
    """
    rho = params.delta_brake_s
    if not rho > 0.0:
        raise ExternalError(f"delta_brake_s = {rho!r}: ad-rss requires a response time in (0, 10] s")
    a_accel = Formulas(params).a_accel_mps2
    ego = RssDynamics(a_accel, params.a_ego_mps2, params.a_ego_mps2, params.a_ego_mps2, rho)
    obstacle = RssDynamics(0.0, params.a_obs_mps2, params.a_obs_mps2, params.a_obs_mps2, rho)
    return ego, obstacle


class R1AdRss:
    """R1's stopping margin computed by ad-rss under :func:`reduction`: the independent twin of
    :meth:`nsguard_ref.formulas.Formulas.d_safe_m` and :meth:`~nsguard_ref.formulas.Formulas.v_allow_mps`.

    Parameters
    ----------
    params
        The profile (``paper``, ``sampled`` or ``rss``).
    lib
        An :class:`AdRss` to reuse (one is created otherwise).
    """

    def __init__(self, params: Params, lib: AdRss | None = None) -> None:
        self.params = params
        self.lib = lib if lib is not None else AdRss()
        self.ego, self.obstacle = reduction(params)

    def d_safe_m(self, v_ego_mps: float, v_obs_mps: float) -> float:
        r"""Paper Eq. 7 (or its RSS form) through ad-rss, clipped at 0 as ad-rss does, metres.

        :math:`v_\text{obs} \ge 0`: ad-rss same direction at (v_ego, v_obs). :math:`v_\text{obs} < 0`:
        ad-rss same direction at the closing speed :math:`v_\text{ego} - v_\text{obs}` behind a
        standing object (the obstacle's frame; its motion is not credited, as Eq. 7 says).
        """
        v_ego, v_obs = _f64(v_ego_mps, "v_ego_mps"), _f64(v_obs_mps, "v_obs_mps")
        if v_ego < 0.0:
            raise ExternalError(f"v_ego_mps: must be >= 0, got {v_ego_mps!r}")
        if v_obs >= 0.0:
            return self.lib.same_direction_m(v_ego, v_obs, self.ego, self.obstacle)
        return self.lib.same_direction_m(v_ego - v_obs, 0.0, self.ego, self.obstacle)

    def v_allow_mps(self, gap_m: float, v_obs_mps: float, tol_mps: float = 1e-10) -> float:
        """Largest ego speed with ad-rss's distance <= ``gap_m``, by bisection on [0, v_hi], m/s.

        ad-rss's distance is non-decreasing in the ego speed, so ``{v : d(v) <= gap}`` is an interval
        [0, v_allow]; bisection keeps ``d(lo) <= gap < d(hi)``. ``v_hi`` is the largest ego speed
        ad-rss accepts (its speed after the response time stays within 100 m/s).
        """
        gap, v_obs = _f64(gap_m, "gap_m"), _f64(v_obs_mps, "v_obs_mps")
        if gap < 0.0:
            raise ExternalError(f"gap_m: must be >= 0, got {gap_m!r}")
        rho, a_accel = self.ego.response_time_s, self.ego.accel_max_mps2
        v_max = MAX_SPEED_ON_ACCELERATION_MPS - rho * a_accel + (v_obs if v_obs < 0.0 else 0.0)
        lo, hi = 0.0, v_max
        if self.d_safe_m(lo, v_obs) > gap:
            return 0.0  # an approaching obstacle inside its own stopping distance: no speed is safe
        if self.d_safe_m(hi, v_obs) <= gap:
            raise ExternalError(
                f"gap_m = {gap_m!r}: v_allow exceeds ad-rss's speed range ({v_max:g} m/s); use a smaller gap"
            )
        while hi - lo > tol_mps:
            mid = 0.5 * (lo + hi)
            if mid in (lo, hi):
                break
            if self.d_safe_m(mid, v_obs) <= gap:
                lo = mid
            else:
                hi = mid
        return lo

    def opposite_direction_m(self, v_ego_mps: float, v_obs_mps: float) -> float:
        r"""RSS's opposite-direction safe distance for an approaching obstacle (:math:`v_\text{obs} < 0`).

        The ego (on its correct lane) and the obstacle both get the reduction's response time,
        acceleration and braking (``a_ego_mps2`` for both: RSS's brake_min_correct and brake_min), so
        the only difference from Eq. 7's closing-speed case is that RSS credits the obstacle's own
        braking.
        """
        v_ego, v_obs = _f64(v_ego_mps, "v_ego_mps"), _f64(v_obs_mps, "v_obs_mps")
        if v_ego < 0.0 or v_obs >= 0.0:
            raise ExternalError(
                f"opposite direction needs v_ego_mps >= 0 and v_obs_mps < 0, got {v_ego_mps!r}, {v_obs_mps!r}"
            )
        return self.lib.opposite_direction_m(v_ego, -v_obs, self.ego, self.ego)

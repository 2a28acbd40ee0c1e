"""Every symbol the derivations use, with its unit, sign convention and sympy assumptions.

Speeds are in m/s, decelerations are positive magnitudes in m/s², distances in metres along the
planned path, times in seconds. Scene quantities have ``param=None``; the rest are filled from
:class:`~nsguard_ref.params.Params`.
"""

from __future__ import annotations

import sympy as sp

from nsguard_ref.derivations.base import Quantity

v_ego = Quantity(sp.Symbol("v_ego", nonnegative=True), "m/s", "ego speed along the path, v_ego >= 0")
v_obs = Quantity(
    sp.Symbol("v_obs", real=True), "m/s", "obstacle speed along the path; negative = moving toward the ego"
)
gap = Quantity(
    sp.Symbol("gap", nonnegative=True),
    "m",
    "free distance along the path to the obstacle after overhang and margins, >= 0",
)
a_ego = Quantity(
    sp.Symbol("a_ego", positive=True), "m/s^2", "conservative ego braking rate (RSS brake_min)", "a_ego_mps2"
)
a_obs = Quantity(
    sp.Symbol("a_obs", positive=True),
    "m/s^2",
    "strongest obstacle braking rate (RSS brake_max)",
    "a_obs_mps2",
)
delta_brake = Quantity(
    sp.Symbol("delta_brake", nonnegative=True),
    "s",
    "actuation delay / response time before braking acts",
    "delta_brake_s",
)
a_accel = Quantity(
    sp.Symbol("a_accel", nonnegative=True),
    "m/s^2",
    "largest ego acceleration during the response time (RSS accel_max)",
    "rss_accel_max_mps2",
)
gap_signed = Quantity(
    sp.Symbol("gap_path", real=True),
    "m",
    "free distance along the path to the obstacle after overhang and margins; negative once eaten into",
)
v = Quantity(sp.Symbol("v", nonnegative=True), "m/s", "a candidate ego speed (inversion variable)")

d = Quantity(
    sp.Symbol("d", real=True),
    "m",
    "buffered distance to the hazard along the path (may be negative once passed)",
)
a_brake = Quantity(
    sp.Symbol("a_brake", positive=True), "m/s^2", "braking rate of the stopping template (per rule)"
)
v_stop = Quantity(
    sp.Symbol("v_stop", nonnegative=True), "m/s", "safe speed: the fastest speed that still stops within d"
)
v_ref = Quantity(
    sp.Symbol("v_ref", nonnegative=True),
    "m/s",
    "reference speed compared with the safe speed (ego or worst-case closing)",
)
v_comfort = Quantity(
    sp.Symbol("v_comfort", positive=True), "m/s", "speed error mapped to one unit of command", "v_comfort_mps"
)
u_min = Quantity(sp.Symbol("u_min", real=True), "1", "lower clip of a longitudinal bound")

wheelbase = Quantity(sp.Symbol("L", positive=True), "m", "wheelbase", "wheelbase_m")
steer_gain = Quantity(
    sp.Symbol("g_s", positive=True), "rad", "road-wheel angle at full steer, delta = g_s*s", "steer_gain_rad"
)
a_lat_max = Quantity(
    sp.Symbol("A_lat_max", positive=True), "m/s^2", "largest admitted lateral acceleration", "a_lat_max_mps2"
)
s_floor = Quantity(sp.Symbol("s_floor", positive=True), "1", "smallest steering cap", "s_floor")
s = Quantity(sp.Symbol("s", real=True), "1", "steering command, positive to the left")
wheel_angle = Quantity(sp.Symbol("delta_w", real=True), "rad", "road-wheel steering angle")
yaw_rate = Quantity(sp.Symbol("psi_dot", real=True), "rad/s", "yaw rate")
a_lat = Quantity(sp.Symbol("a_lat", real=True), "m/s^2", "lateral acceleration")

dt = Quantity(sp.Symbol("dt", positive=True), "s", "control period", "dt_s")
a_cmd = Quantity(
    sp.Symbol("a_cmd", real=True),
    "m/s^2",
    "acceleration the command produces over one period, a(u); negative = braking",
)
a_brake_max = Quantity(
    sp.Symbol("a_brk", positive=True), "m/s^2", "deceleration at full brake (u = -1)", "a_brake_max_mps2"
)
a_throttle_max = Quantity(
    sp.Symbol("a_thr", positive=True), "m/s^2", "acceleration at full throttle (u = 1)", "a_throttle_max_mps2"
)

# -- the rules' compositions (nsguard_ref.derivations.compositions) --------------------------------
# Scene inputs of the compositions (param=None: measured each step).
v_limit = Quantity(
    sp.Symbol("v_limit", nonnegative=True), "m/s", "speed limit in force (the scene's, or the urban ceiling)"
)
stop_line = Quantity(
    sp.Symbol("stop_line", real=True),
    "m",
    "distance from the ego's reference point to the stop line along the path; negative once passed",
)
confidence = Quantity(
    sp.Symbol("P", nonnegative=True), "1", "confidence of the red-light cue, P in [0, 1] (1 = certain)"
)
ped_x = Quantity(
    sp.Symbol("x_ped", real=True), "m", "pedestrian position along ego x (forward), from the reference point"
)
ped_y = Quantity(sp.Symbol("y_ped", real=True), "m", "pedestrian position along ego y (left)")
v_toward = Quantity(
    sp.Symbol("v_toward", real=True),
    "m/s",
    "pedestrian speed toward the ego along x (−vx when reported, v_ped_max when not); negative = away",
)

# Parameters the compositions read (each names its spec/params.toml entry).
v_pull_away = Quantity(
    sp.Symbol("v_pull", real=True),
    "m/s",
    "an obstacle pulls away clearly when v_obs − v_ego > v_pull; otherwise throttle is blocked",
    "v_pull_away_mps",
)
d_emergency = Quantity(
    sp.Symbol("d_emerg", nonnegative=True), "m", "gap at or below which R1 brakes fully", "d_emergency_m"
)
front_overhang = Quantity(
    sp.Symbol("l_front", nonnegative=True),
    "m",
    "distance from the ego's reference point to its front bumper",
    "front_overhang_m",
)
tl_buffer = Quantity(
    sp.Symbol("b_tl", nonnegative=True), "m", "stopping buffer before the stop line", "tl_buffer_m"
)
ped_buffer = Quantity(
    sp.Symbol("b_ped", nonnegative=True), "m", "stopping buffer before a pedestrian", "ped_buffer_m"
)
p_cap_min = Quantity(
    sp.Symbol("P_cap", nonnegative=True),
    "1",
    "confidence from which R3's sampled cap applies in full",
    "p_cap_min",
)
a_red = Quantity(sp.Symbol("a_red", positive=True), "m/s^2", "R3's stopping deceleration", "a_red_mps2")
a_ped = Quantity(sp.Symbol("a_ped", positive=True), "m/s^2", "R4's stopping deceleration", "a_ped_mps2")
g_speed_min = Quantity(
    sp.Symbol("g_speed_min", real=True), "1", "R2's lower clip (mild braking only)", "g_speed_min"
)
omega_ped = Quantity(
    sp.Symbol("omega_ped", nonnegative=True),
    "m",
    "half-width of R4's crossing corridor at t = 0",
    "omega_ped_m",
)
v_ped_max = Quantity(
    sp.Symbol("v_ped_max", nonnegative=True),
    "m/s",
    "largest pedestrian speed assumed (corridor growth, unknown approach)",
    "v_ped_max_mps",
)
t_reach_max = Quantity(
    sp.Symbol("t_reach_max", positive=True),
    "s",
    "cap on the time to reach a pedestrian (keeps the corridor finite at v = 0)",
    "ped_t_reach_max_s",
)


QUANTITIES: dict[sp.Symbol, Quantity] = {
    q.symbol: q for q in list(globals().values()) if isinstance(q, Quantity)
}
"""Every quantity above, by its symbol: how a symbol finds the parameter that fills it."""

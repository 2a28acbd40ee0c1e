/* Generated from the sympy derivations (nsguard_ref/derivations) and the rules' compositions
 * (nsguard_ref/derivations/compositions.py) by nsguard_ref/lower/c.py. Do not edit:
 * regenerate with `nsguard-ref cgen`; `nsguard-ref cgen --check` fails on drift.
 * Bit-identical to the Python reference when compiled with -ffp-contract=off -fno-builtin-pow
 * (Python's x**2 calls the C library's pow; a compiler folds pow(x, 2) into x*x). */

#include <stddef.h>

#include "nsguard_lowered.h"

static const char *const r1_distance_choices[] = {"paper", "rss", NULL};
static const char *const r1_throttle_block_choices[] = {"paper", "stopping_distance", NULL};
const nsg_param_field nsg_param_fields[NSG_N_PARAM_FIELDS] = {
    {"dt_s", offsetof(nsg_params, dt_s), NSG_PARAM_DOUBLE, NULL},
    {"a_throttle_max_mps2", offsetof(nsg_params, a_throttle_max_mps2), NSG_PARAM_DOUBLE, NULL},
    {"a_brake_max_mps2", offsetof(nsg_params, a_brake_max_mps2), NSG_PARAM_DOUBLE, NULL},
    {"a_ego_mps2", offsetof(nsg_params, a_ego_mps2), NSG_PARAM_DOUBLE, NULL},
    {"a_obs_mps2", offsetof(nsg_params, a_obs_mps2), NSG_PARAM_DOUBLE, NULL},
    {"delta_brake_s", offsetof(nsg_params, delta_brake_s), NSG_PARAM_DOUBLE, NULL},
    {"v_comfort_mps", offsetof(nsg_params, v_comfort_mps), NSG_PARAM_DOUBLE, NULL},
    {"omega_nominal_m", offsetof(nsg_params, omega_nominal_m), NSG_PARAM_DOUBLE, NULL},
    {"omega_tight_m", offsetof(nsg_params, omega_tight_m), NSG_PARAM_DOUBLE, NULL},
    {"y_bypass_m", offsetof(nsg_params, y_bypass_m), NSG_PARAM_DOUBLE, NULL},
    {"n_bypass", offsetof(nsg_params, n_bypass), NSG_PARAM_INT, NULL},
    {"c_min", offsetof(nsg_params, c_min), NSG_PARAM_DOUBLE, NULL},
    {"r_assoc_m", offsetof(nsg_params, r_assoc_m), NSG_PARAM_DOUBLE, NULL},
    {"front_overhang_m", offsetof(nsg_params, front_overhang_m), NSG_PARAM_DOUBLE, NULL},
    {"rear_overhang_m", offsetof(nsg_params, rear_overhang_m), NSG_PARAM_DOUBLE, NULL},
    {"half_width_m", offsetof(nsg_params, half_width_m), NSG_PARAM_DOUBLE, NULL},
    {"margin_m", offsetof(nsg_params, margin_m), NSG_PARAM_DOUBLE, NULL},
    {"d_emergency_m", offsetof(nsg_params, d_emergency_m), NSG_PARAM_DOUBLE, NULL},
    {"v_pull_away_mps", offsetof(nsg_params, v_pull_away_mps), NSG_PARAM_DOUBLE, NULL},
    {"n_confirm", offsetof(nsg_params, n_confirm), NSG_PARAM_INT, NULL},
    {"n_hold", offsetof(nsg_params, n_hold), NSG_PARAM_INT, NULL},
    {"r1_velocity_hold", offsetof(nsg_params, r1_velocity_hold), NSG_PARAM_BOOL, NULL},
    {"r1_throttle_block", offsetof(nsg_params, r1_throttle_block), NSG_PARAM_CHOICE, r1_throttle_block_choices},
    {"r1_distance", offsetof(nsg_params, r1_distance), NSG_PARAM_CHOICE, r1_distance_choices},
    {"rss_accel_max_mps2", offsetof(nsg_params, rss_accel_max_mps2), NSG_PARAM_DOUBLE, NULL},
    {"urban_ceiling_mps", offsetof(nsg_params, urban_ceiling_mps), NSG_PARAM_DOUBLE, NULL},
    {"g_speed_min", offsetof(nsg_params, g_speed_min), NSG_PARAM_DOUBLE, NULL},
    {"a_red_mps2", offsetof(nsg_params, a_red_mps2), NSG_PARAM_DOUBLE, NULL},
    {"tl_buffer_m", offsetof(nsg_params, tl_buffer_m), NSG_PARAM_DOUBLE, NULL},
    {"p_cap_min", offsetof(nsg_params, p_cap_min), NSG_PARAM_DOUBLE, NULL},
    {"yellow_is_red", offsetof(nsg_params, yellow_is_red), NSG_PARAM_BOOL, NULL},
    {"dilemma_zone", offsetof(nsg_params, dilemma_zone), NSG_PARAM_BOOL, NULL},
    {"a_ped_mps2", offsetof(nsg_params, a_ped_mps2), NSG_PARAM_DOUBLE, NULL},
    {"omega_ped_m", offsetof(nsg_params, omega_ped_m), NSG_PARAM_DOUBLE, NULL},
    {"v_ped_max_mps", offsetof(nsg_params, v_ped_max_mps), NSG_PARAM_DOUBLE, NULL},
    {"ped_buffer_m", offsetof(nsg_params, ped_buffer_m), NSG_PARAM_DOUBLE, NULL},
    {"ped_t_reach_max_s", offsetof(nsg_params, ped_t_reach_max_s), NSG_PARAM_DOUBLE, NULL},
    {"wheelbase_m", offsetof(nsg_params, wheelbase_m), NSG_PARAM_DOUBLE, NULL},
    {"steer_gain_rad", offsetof(nsg_params, steer_gain_rad), NSG_PARAM_DOUBLE, NULL},
    {"a_lat_max_mps2", offsetof(nsg_params, a_lat_max_mps2), NSG_PARAM_DOUBLE, NULL},
    {"s_floor", offsetof(nsg_params, s_floor), NSG_PARAM_DOUBLE, NULL},
    {"sampled", offsetof(nsg_params, sampled), NSG_PARAM_BOOL, NULL},
};

/* rss.d_safe */
double nsg_rss_d_safe(double a_ego, double a_obs, double delta_brake, double v_ego, double v_obs)
{
    return ((v_obs >= 0) ? (delta_brake*v_ego - 1.0/2.0*pow(v_obs, 2)/a_obs + (1.0/2.0)*pow(v_ego, 2)/a_ego) : (delta_brake*(v_ego - v_obs) + (1.0/2.0)*pow(v_ego - v_obs, 2)/a_ego));
}

/* rss.v_allow */
double nsg_rss_v_allow(double a_ego, double a_obs, double delta_brake, double gap, double v_obs)
{
    return ((v_obs >= 0) ? (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*gap + pow(v_obs, 2))/sqrt(a_ego*a_obs)))) : (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*pow(delta_brake, 2) + 2*gap)/sqrt(a_ego)) + v_obs)));
}

/* rss.d_safe_rss */
double nsg_rss_d_safe_rss(double a_accel, double a_ego, double a_obs, double delta_brake, double v_ego, double v_obs)
{
    return ((v_obs >= 0) ? ((1.0/2.0)*a_accel*pow(delta_brake, 2) + delta_brake*v_ego - 1.0/2.0*pow(v_obs, 2)/a_obs + (1.0/2.0)*pow(a_accel*delta_brake + v_ego, 2)/a_ego) : ((1.0/2.0)*a_accel*pow(delta_brake, 2) + delta_brake*(v_ego - v_obs) + (1.0/2.0)*pow(a_accel*delta_brake + v_ego - v_obs, 2)/a_ego));
}

/* rss.v_allow_rss */
double nsg_rss_v_allow_rss(double a_accel, double a_ego, double a_obs, double delta_brake, double gap, double v_obs)
{
    return ((v_obs >= 0) ? (fmax(0, a_ego*(sqrt(a_accel*a_obs*pow(delta_brake, 2) + a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*gap + pow(v_obs, 2))/sqrt(a_ego*a_obs) - (a_accel*delta_brake + a_ego*delta_brake)/a_ego))) : (fmax(0, a_ego*(-(a_accel*delta_brake + a_ego*delta_brake)/a_ego + sqrt(a_accel*pow(delta_brake, 2) + a_ego*pow(delta_brake, 2) + 2*gap)/sqrt(a_ego)) + v_obs)));
}

/* template.v_stop */
double nsg_template_v_stop(double a_brake, double d)
{
    return sqrt(2*a_brake*fmax(0, d));
}

/* template.g */
double nsg_template_g(double v_comfort, double v_ref, double v_stop)
{
    return fmin(1, fmax(-1, (-v_ref + v_stop)/v_comfort));
}

/* template.g_clipped */
double nsg_template_g_clipped(double u_min, double v_comfort, double v_ref, double v_stop)
{
    return fmin(1, fmax(u_min, (-v_ref + v_stop)/v_comfort));
}

/* bicycle.s_max */
double nsg_bicycle_s_max(double A_lat_max, double L, double g_s, double s_floor, double v_ego)
{
    return ((A_lat_max*L >= g_s*pow(v_ego, 2)) ? (1) : (fmax(s_floor, A_lat_max*L/(g_s*pow(v_ego, 2)))));
}

/* bicycle.s_max_printed */
double nsg_bicycle_s_max_printed(double A_lat_max, double L, double g_s, double s_floor, double v_ego)
{
    return fmin(1, fmax(s_floor, A_lat_max*L/(g_s*pow(v_ego, 2))));
}

/* bicycle.a_lat */
double nsg_bicycle_a_lat(double L, double g_s, double s, double v_ego)
{
    return g_s*s*pow(v_ego, 2)/L;
}

/* bicycle.s_cap */
double nsg_bicycle_s_cap(double A_lat_max, double L, double g_s, double v_ego)
{
    return A_lat_max*L/(g_s*pow(v_ego, 2));
}

/* sampled.h */
double nsg_sampled_h(double a_brk, double a_thr, double d, double delta_brake, double v_ref)
{
    return -1.0/2.0*a_thr*pow(delta_brake, 2) + d - delta_brake*v_ref - 1.0/2.0*pow(a_thr, 2)*pow(delta_brake, 2)/a_brk - a_thr*delta_brake*v_ref/a_brk - 1.0/2.0*pow(v_ref, 2)/a_brk;
}

/* sampled.h_act */
double nsg_sampled_h_act(double a_brk, double d, double v_ref)
{
    return d - 1.0/2.0*pow(v_ref, 2)/a_brk;
}

/* sampled.v_delay */
double nsg_sampled_v_delay(double a_thr, double delta_brake, double v_ref)
{
    return a_thr*delta_brake + v_ref;
}

/* sampled.d_delay */
double nsg_sampled_d_delay(double a_thr, double d, double delta_brake, double v_ref)
{
    return -1.0/2.0*a_thr*pow(delta_brake, 2) + d - delta_brake*v_ref;
}

/* sampled.v_next */
double nsg_sampled_v_next(double a_cmd, double dt, double v_ref)
{
    return a_cmd*dt + v_ref;
}

/* sampled.d_next */
double nsg_sampled_d_next(double a_cmd, double d, double dt, double v_ref)
{
    return -1.0/2.0*a_cmd*pow(dt, 2) + d - dt*v_ref;
}

/* sampled.h_next */
double nsg_sampled_h_next(double a_brk, double a_cmd, double d, double dt, double v_ref)
{
    return -1.0/2.0*a_cmd*pow(dt, 2) + d - dt*v_ref - 1.0/2.0*pow(a_cmd, 2)*pow(dt, 2)/a_brk - a_cmd*dt*v_ref/a_brk - 1.0/2.0*pow(v_ref, 2)/a_brk;
}

/* sampled.a_cap_act */
double nsg_sampled_a_cap_act(double a_brk, double d, double dt, double v_ref)
{
    return ((pow(dt, 2)*(a_brk*pow(dt, 2) + 8*d - 4*dt*v_ref)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) + 8*d - 4*dt*v_ref)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*v_ref)/a_brk)/dt + v_ref >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) + 8*d - 4*dt*v_ref)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*v_ref)/a_brk)/pow(dt, 2)) : (((d > 0) ? (-1.0/2.0*pow(v_ref, 2)/d) : (-a_brk))));
}

/* sampled.a_cap */
double nsg_sampled_a_cap(double a_brk, double a_thr, double d, double delta_brake, double dt, double v_ref)
{
    return ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/dt + a_thr*delta_brake + v_ref >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) - d + delta_brake*v_ref < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ref, 2)/(-1.0/2.0*a_thr*pow(delta_brake, 2) + d - delta_brake*v_ref)) : (-a_brk))));
}

/* sampled.u_cap */
double nsg_sampled_u_cap(double a_brk, double a_thr, double d, double delta_brake, double dt, double v_ref)
{
    return fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/dt + a_thr*delta_brake + v_ref >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/dt + a_thr*delta_brake + v_ref >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) + 8*d - 8*delta_brake*v_ref - 4*dt*(a_thr*delta_brake + v_ref))/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ref))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) - d + delta_brake*v_ref < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ref, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) + d - delta_brake*v_ref))) : (-1))))))));
}

/* R1 under {'sampled': False, 'r1_distance': 'paper', 'r1_throttle_block': 'paper'} */
void nsg_r1__nosampled_paper_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    out->d_block = NAN; /* not a stage of this variant */
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs)))) : (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const int r1_blocked = -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_template)) : (r1_g_template))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': False, 'r1_distance': 'paper', 'r1_throttle_block': 'stopping_distance'} */
void nsg_r1__nosampled_paper_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs)))) : (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const double r1_d_block = delta_brake*(a_thr*dt + v_ego) + (1.0/2.0)*pow(a_thr*dt + v_ego, 2)/a_ego;
    out->d_block = r1_d_block;
    const int r1_blocked = gap_path <= r1_d_block && -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_template)) : (r1_g_template))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': False, 'r1_distance': 'rss', 'r1_throttle_block': 'paper'} */
void nsg_r1__nosampled_rss_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_accel = (double)p->rss_accel_max_mps2;
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    out->d_block = NAN; /* not a stage of this variant */
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(sqrt(a_accel*a_obs*pow(delta_brake, 2) + a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs) - (a_accel*delta_brake + a_ego*delta_brake)/a_ego))) : (fmax(0, a_ego*(-(a_accel*delta_brake + a_ego*delta_brake)/a_ego + sqrt(a_accel*pow(delta_brake, 2) + a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const int r1_blocked = -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_template)) : (r1_g_template))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': False, 'r1_distance': 'rss', 'r1_throttle_block': 'stopping_distance'} */
void nsg_r1__nosampled_rss_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_accel = (double)p->rss_accel_max_mps2;
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(sqrt(a_accel*a_obs*pow(delta_brake, 2) + a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs) - (a_accel*delta_brake + a_ego*delta_brake)/a_ego))) : (fmax(0, a_ego*(-(a_accel*delta_brake + a_ego*delta_brake)/a_ego + sqrt(a_accel*pow(delta_brake, 2) + a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const double r1_d_block = (1.0/2.0)*a_accel*pow(delta_brake, 2) + delta_brake*(a_thr*dt + v_ego) + (1.0/2.0)*pow(a_accel*delta_brake + a_thr*dt + v_ego, 2)/a_ego;
    out->d_block = r1_d_block;
    const int r1_blocked = gap_path <= r1_d_block && -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_template)) : (r1_g_template))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': True, 'r1_distance': 'paper', 'r1_throttle_block': 'paper'} */
void nsg_r1__sampled_paper_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    out->d_block = NAN; /* not a stage of this variant */
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs)))) : (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const double r1_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - gap_path < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + gap_path))) : (-1))))))));
    out->u_cap = r1_u_cap;
    const double r1_g_capped = fmin(r1_g_template, r1_u_cap);
    out->g_capped = r1_g_capped;
    const int r1_blocked = -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_capped)) : (r1_g_capped))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': True, 'r1_distance': 'paper', 'r1_throttle_block': 'stopping_distance'} */
void nsg_r1__sampled_paper_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs)))) : (fmax(0, a_ego*(-delta_brake + sqrt(a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const double r1_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - gap_path < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + gap_path))) : (-1))))))));
    out->u_cap = r1_u_cap;
    const double r1_g_capped = fmin(r1_g_template, r1_u_cap);
    out->g_capped = r1_g_capped;
    const double r1_d_block = delta_brake*(a_thr*dt + v_ego) + (1.0/2.0)*pow(a_thr*dt + v_ego, 2)/a_ego;
    out->d_block = r1_d_block;
    const int r1_blocked = gap_path <= r1_d_block && -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_capped)) : (r1_g_capped))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': True, 'r1_distance': 'rss', 'r1_throttle_block': 'paper'} */
void nsg_r1__sampled_rss_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_accel = (double)p->rss_accel_max_mps2;
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    out->d_block = NAN; /* not a stage of this variant */
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(sqrt(a_accel*a_obs*pow(delta_brake, 2) + a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs) - (a_accel*delta_brake + a_ego*delta_brake)/a_ego))) : (fmax(0, a_ego*(-(a_accel*delta_brake + a_ego*delta_brake)/a_ego + sqrt(a_accel*pow(delta_brake, 2) + a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const double r1_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - gap_path < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + gap_path))) : (-1))))))));
    out->u_cap = r1_u_cap;
    const double r1_g_capped = fmin(r1_g_template, r1_u_cap);
    out->g_capped = r1_g_capped;
    const int r1_blocked = -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_capped)) : (r1_g_capped))));
    out->g_coll = r1_g_coll;
}

/* R1 under {'sampled': True, 'r1_distance': 'rss', 'r1_throttle_block': 'stopping_distance'} */
void nsg_r1__sampled_rss_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    const double a_accel = (double)p->rss_accel_max_mps2;
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_ego = (double)p->a_ego_mps2;
    const double a_obs = (double)p->a_obs_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double d_emerg = (double)p->d_emergency_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_pull = (double)p->v_pull_away_mps;
    const double r1_v_allow = ((v_obs >= 0) ? (fmax(0, a_ego*(sqrt(a_accel*a_obs*pow(delta_brake, 2) + a_ego*a_obs*pow(delta_brake, 2) + 2*a_obs*fmax(0, gap_path) + pow(v_obs, 2))/sqrt(a_ego*a_obs) - (a_accel*delta_brake + a_ego*delta_brake)/a_ego))) : (fmax(0, a_ego*(-(a_accel*delta_brake + a_ego*delta_brake)/a_ego + sqrt(a_accel*pow(delta_brake, 2) + a_ego*pow(delta_brake, 2) + 2*fmax(0, gap_path))/sqrt(a_ego)) + v_obs)));
    out->v_allow = r1_v_allow;
    const double r1_g_template = fmin(1, fmax(-1, (r1_v_allow - v_ego)/v_comfort));
    out->g_template = r1_g_template;
    const double r1_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*gap_path)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - gap_path < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + gap_path))) : (-1))))))));
    out->u_cap = r1_u_cap;
    const double r1_g_capped = fmin(r1_g_template, r1_u_cap);
    out->g_capped = r1_g_capped;
    const double r1_d_block = (1.0/2.0)*a_accel*pow(delta_brake, 2) + delta_brake*(a_thr*dt + v_ego) + (1.0/2.0)*pow(a_accel*delta_brake + a_thr*dt + v_ego, 2)/a_ego;
    out->d_block = r1_d_block;
    const int r1_blocked = gap_path <= r1_d_block && -v_ego + v_obs <= v_pull;
    out->blocked = r1_blocked;
    const int r1_emergency = gap_path <= d_emerg;
    out->emergency = r1_emergency;
    const double r1_g_coll = ((r1_emergency) ? (-1) : (((r1_blocked) ? (fmin(0, r1_g_capped)) : (r1_g_capped))));
    out->g_coll = r1_g_coll;
}

void nsg_r1(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out)
{
    if (!p->sampled && p->r1_distance == NSG_R1_DISTANCE_PAPER && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_PAPER) {
        nsg_r1__nosampled_paper_paper(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (!p->sampled && p->r1_distance == NSG_R1_DISTANCE_PAPER && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_STOPPING_DISTANCE) {
        nsg_r1__nosampled_paper_stopping_distance(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (!p->sampled && p->r1_distance == NSG_R1_DISTANCE_RSS && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_PAPER) {
        nsg_r1__nosampled_rss_paper(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (!p->sampled && p->r1_distance == NSG_R1_DISTANCE_RSS && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_STOPPING_DISTANCE) {
        nsg_r1__nosampled_rss_stopping_distance(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (p->sampled && p->r1_distance == NSG_R1_DISTANCE_PAPER && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_PAPER) {
        nsg_r1__sampled_paper_paper(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (p->sampled && p->r1_distance == NSG_R1_DISTANCE_PAPER && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_STOPPING_DISTANCE) {
        nsg_r1__sampled_paper_stopping_distance(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (p->sampled && p->r1_distance == NSG_R1_DISTANCE_RSS && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_PAPER) {
        nsg_r1__sampled_rss_paper(p, gap_path, v_obs, v_ego, out);
        return;
    }
    if (p->sampled && p->r1_distance == NSG_R1_DISTANCE_RSS && p->r1_throttle_block == NSG_R1_THROTTLE_BLOCK_STOPPING_DISTANCE) {
        nsg_r1__sampled_rss_stopping_distance(p, gap_path, v_obs, v_ego, out);
        return;
    }
    nsg_r1__sampled_rss_stopping_distance(p, gap_path, v_obs, v_ego, out); /* unreachable: the variants cover every choice */
}

/* R2 under every profile */
void nsg_r2__only(const nsg_params *p, double v_ego, double v_limit, nsg_r2_stages *out)
{
    const double g_speed_min = (double)p->g_speed_min;
    const double v_comfort = (double)p->v_comfort_mps;
    const double r2_g_speed = fmin(1, fmax(g_speed_min, (-v_ego + v_limit)/v_comfort));
    out->g_speed = r2_g_speed;
}

void nsg_r2(const nsg_params *p, double v_ego, double v_limit, nsg_r2_stages *out)
{
    if (1) {
        nsg_r2__only(p, v_ego, v_limit, out);
        return;
    }
    nsg_r2__only(p, v_ego, v_limit, out); /* unreachable: the variants cover every choice */
}

/* R3 under {'sampled': False, 'dilemma_zone': False} */
void nsg_r3__nosampled_nodilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out)
{
    const double a_red = (double)p->a_red_mps2;
    const double b_tl = (double)p->tl_buffer_m;
    const double l_front = (double)p->front_overhang_m;
    const double v_comfort = (double)p->v_comfort_mps;
    out->dilemma = 0; /* not a stage of this variant */
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    out->sure = 0; /* not a stage of this variant */
    const double r3_d = -b_tl - l_front + stop_line;
    out->d = r3_d;
    const double r3_g_template = fmin(1, fmax(-1, (-v_ego + sqrt(2*a_red*fmax(0, r3_d)))/v_comfort));
    out->g_template = r3_g_template;
    const double r3_g_graded = -P*(1 - r3_g_template) + 1;
    out->g_graded = r3_g_graded;
    const int r3_passed = stop_line < -b_tl;
    out->passed = r3_passed;
    const double r3_g_red = ((r3_passed) ? (1) : (r3_g_graded));
    out->g_red = r3_g_red;
}

/* R3 under {'sampled': False, 'dilemma_zone': True} */
void nsg_r3__nosampled_dilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out)
{
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_red = (double)p->a_red_mps2;
    const double b_tl = (double)p->tl_buffer_m;
    const double l_front = (double)p->front_overhang_m;
    const double v_comfort = (double)p->v_comfort_mps;
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    out->sure = 0; /* not a stage of this variant */
    const double r3_d = -b_tl - l_front + stop_line;
    out->d = r3_d;
    const double r3_g_template = fmin(1, fmax(-1, (-v_ego + sqrt(2*a_red*fmax(0, r3_d)))/v_comfort));
    out->g_template = r3_g_template;
    const double r3_g_graded = -P*(1 - r3_g_template) + 1;
    out->g_graded = r3_g_graded;
    const int r3_passed = stop_line < -b_tl;
    out->passed = r3_passed;
    const int r3_dilemma = v_ego > sqrt(2*a_brk*fmax(0, stop_line));
    out->dilemma = r3_dilemma;
    const double r3_g_red = ((r3_dilemma || r3_passed) ? (1) : (r3_g_graded));
    out->g_red = r3_g_red;
}

/* R3 under {'sampled': True, 'dilemma_zone': False} */
void nsg_r3__sampled_nodilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out)
{
    const double P_cap = (double)p->p_cap_min;
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_red = (double)p->a_red_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double b_tl = (double)p->tl_buffer_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double l_front = (double)p->front_overhang_m;
    const double v_comfort = (double)p->v_comfort_mps;
    out->dilemma = 0; /* not a stage of this variant */
    const double r3_d = -b_tl - l_front + stop_line;
    out->d = r3_d;
    const double r3_g_template = fmin(1, fmax(-1, (-v_ego + sqrt(2*a_red*fmax(0, r3_d)))/v_comfort));
    out->g_template = r3_g_template;
    const double r3_g_graded = -P*(1 - r3_g_template) + 1;
    out->g_graded = r3_g_graded;
    const double r3_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - r3_d < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + r3_d))) : (-1))))))));
    out->u_cap = r3_u_cap;
    const double r3_g_capped = fmin(r3_g_graded, r3_u_cap);
    out->g_capped = r3_g_capped;
    const int r3_sure = P >= P_cap;
    out->sure = r3_sure;
    const int r3_passed = stop_line < -b_tl;
    out->passed = r3_passed;
    const double r3_g_red = ((r3_passed) ? (1) : (((r3_sure) ? (r3_g_capped) : (r3_g_graded))));
    out->g_red = r3_g_red;
}

/* R3 under {'sampled': True, 'dilemma_zone': True} */
void nsg_r3__sampled_dilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out)
{
    const double P_cap = (double)p->p_cap_min;
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_red = (double)p->a_red_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double b_tl = (double)p->tl_buffer_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double l_front = (double)p->front_overhang_m;
    const double v_comfort = (double)p->v_comfort_mps;
    const double r3_d = -b_tl - l_front + stop_line;
    out->d = r3_d;
    const double r3_g_template = fmin(1, fmax(-1, (-v_ego + sqrt(2*a_red*fmax(0, r3_d)))/v_comfort));
    out->g_template = r3_g_template;
    const double r3_g_graded = -P*(1 - r3_g_template) + 1;
    out->g_graded = r3_g_graded;
    const double r3_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r3_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - r3_d < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + r3_d))) : (-1))))))));
    out->u_cap = r3_u_cap;
    const double r3_g_capped = fmin(r3_g_graded, r3_u_cap);
    out->g_capped = r3_g_capped;
    const int r3_sure = P >= P_cap;
    out->sure = r3_sure;
    const int r3_passed = stop_line < -b_tl;
    out->passed = r3_passed;
    const int r3_dilemma = v_ego > sqrt(2*a_brk*fmax(0, stop_line));
    out->dilemma = r3_dilemma;
    const double r3_g_red = ((r3_dilemma || r3_passed) ? (1) : (((r3_sure) ? (r3_g_capped) : (r3_g_graded))));
    out->g_red = r3_g_red;
}

void nsg_r3(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out)
{
    if (!p->sampled && !p->dilemma_zone) {
        nsg_r3__nosampled_nodilemma(p, v_ego, stop_line, P, out);
        return;
    }
    if (!p->sampled && p->dilemma_zone) {
        nsg_r3__nosampled_dilemma(p, v_ego, stop_line, P, out);
        return;
    }
    if (p->sampled && !p->dilemma_zone) {
        nsg_r3__sampled_nodilemma(p, v_ego, stop_line, P, out);
        return;
    }
    if (p->sampled && p->dilemma_zone) {
        nsg_r3__sampled_dilemma(p, v_ego, stop_line, P, out);
        return;
    }
    nsg_r3__sampled_dilemma(p, v_ego, stop_line, P, out); /* unreachable: the variants cover every choice */
}

/* R4 under {'sampled': False} */
void nsg_r4__nosampled(const nsg_params *p, double v_ego, double x_ped, double y_ped, double v_toward, nsg_r4_stages *out)
{
    const double a_ped = (double)p->a_ped_mps2;
    const double b_ped = (double)p->ped_buffer_m;
    const double l_front = (double)p->front_overhang_m;
    const double omega_ped = (double)p->omega_ped_m;
    const double t_reach_max = (double)p->ped_t_reach_max_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_ped_max = (double)p->v_ped_max_mps;
    out->u_cap = NAN; /* not a stage of this variant */
    out->g_capped = NAN; /* not a stage of this variant */
    const double r4_t_reach = ((v_ego > 0) ? (fmin(t_reach_max, x_ped/v_ego)) : (t_reach_max));
    out->t_reach = r4_t_reach;
    const double r4_corridor = omega_ped + r4_t_reach*v_ped_max;
    out->corridor = r4_corridor;
    const int r4_inside = fabs(y_ped) <= r4_corridor;
    out->inside = r4_inside;
    const double r4_v_ref = v_ego + fmax(0, v_toward);
    out->v_ref = r4_v_ref;
    const double r4_d = -b_ped - l_front + x_ped;
    out->d = r4_d;
    const double r4_g_template = fmin(1, fmax(-1, (-r4_v_ref + sqrt(2*a_ped*fmax(0, r4_d)))/v_comfort));
    out->g_template = r4_g_template;
    const double r4_g_ped = ((r4_inside) ? (r4_g_template) : (1));
    out->g_ped = r4_g_ped;
}

/* R4 under {'sampled': True} */
void nsg_r4__sampled(const nsg_params *p, double v_ego, double x_ped, double y_ped, double v_toward, nsg_r4_stages *out)
{
    const double a_brk = (double)p->a_brake_max_mps2;
    const double a_ped = (double)p->a_ped_mps2;
    const double a_thr = (double)p->a_throttle_max_mps2;
    const double b_ped = (double)p->ped_buffer_m;
    const double delta_brake = (double)p->delta_brake_s;
    const double dt = (double)p->dt_s;
    const double l_front = (double)p->front_overhang_m;
    const double omega_ped = (double)p->omega_ped_m;
    const double t_reach_max = (double)p->ped_t_reach_max_s;
    const double v_comfort = (double)p->v_comfort_mps;
    const double v_ped_max = (double)p->v_ped_max_mps;
    const double r4_t_reach = ((v_ego > 0) ? (fmin(t_reach_max, x_ped/v_ego)) : (t_reach_max));
    out->t_reach = r4_t_reach;
    const double r4_corridor = omega_ped + r4_t_reach*v_ped_max;
    out->corridor = r4_corridor;
    const int r4_inside = fabs(y_ped) <= r4_corridor;
    out->inside = r4_inside;
    const double r4_v_ref = v_ego + fmax(0, v_toward);
    out->v_ref = r4_v_ref;
    const double r4_d = -b_ped - l_front + x_ped;
    out->d = r4_d;
    const double r4_g_template = fmin(1, fmax(-1, (-r4_v_ref + sqrt(2*a_ped*fmax(0, r4_d)))/v_comfort));
    out->g_template = r4_g_template;
    const double r4_u_cap = fmin(1, fmax(-1, ((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2) >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? (a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/(a_thr*pow(dt, 2))) : (((pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk >= 0 && a_brk*(sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/dt + a_thr*delta_brake + v_ego >= 0) ? ((sqrt(fmax(0, (1.0/4.0)*pow(dt, 2)*(a_brk*pow(dt, 2) - 4*a_thr*pow(delta_brake, 2) - 8*delta_brake*v_ego - 4*dt*(a_thr*delta_brake + v_ego) + 8*r4_d)/a_brk)) - 1.0/2.0*(a_brk*pow(dt, 2) + 2*dt*(a_thr*delta_brake + v_ego))/a_brk)/pow(dt, 2)) : ((((1.0/2.0)*a_thr*pow(delta_brake, 2) + delta_brake*v_ego - r4_d < 0) ? (-1.0/2.0*pow(a_thr*delta_brake + v_ego, 2)/(a_brk*(-1.0/2.0*a_thr*pow(delta_brake, 2) - delta_brake*v_ego + r4_d))) : (-1))))))));
    out->u_cap = r4_u_cap;
    const double r4_g_capped = fmin(r4_g_template, r4_u_cap);
    out->g_capped = r4_g_capped;
    const double r4_g_ped = ((r4_inside) ? (r4_g_capped) : (1));
    out->g_ped = r4_g_ped;
}

void nsg_r4(const nsg_params *p, double v_ego, double x_ped, double y_ped, double v_toward, nsg_r4_stages *out)
{
    if (!p->sampled) {
        nsg_r4__nosampled(p, v_ego, x_ped, y_ped, v_toward, out);
        return;
    }
    if (p->sampled) {
        nsg_r4__sampled(p, v_ego, x_ped, y_ped, v_toward, out);
        return;
    }
    nsg_r4__sampled(p, v_ego, x_ped, y_ped, v_toward, out); /* unreachable: the variants cover every choice */
}

/* R5 under every profile */
void nsg_r5__only(const nsg_params *p, double v_ego, double L, nsg_r5_stages *out)
{
    const double A_lat_max = (double)p->a_lat_max_mps2;
    const double g_s = (double)p->steer_gain_rad;
    const double s_floor = (double)p->s_floor;
    const double r5_g_lat = ((A_lat_max*L >= g_s*pow(v_ego, 2)) ? (1) : (fmax(s_floor, A_lat_max*L/(g_s*pow(v_ego, 2)))));
    out->g_lat = r5_g_lat;
}

void nsg_r5(const nsg_params *p, double v_ego, double L, nsg_r5_stages *out)
{
    if (1) {
        nsg_r5__only(p, v_ego, L, out);
        return;
    }
    nsg_r5__only(p, v_ego, L, out); /* unreachable: the variants cover every choice */
}

/* Generated from the sympy derivations (nsguard_ref/derivations) and the rules' compositions
 * (nsguard_ref/derivations/compositions.py) by nsguard_ref/lower/c.py. Do not edit:
 * regenerate with `nsguard-ref cgen`; `nsguard-ref cgen --check` fails on drift.
 * Bit-identical to the Python reference when compiled with -ffp-contract=off -fno-builtin-pow
 * (Python's x**2 calls the C library's pow; a compiler folds pow(x, 2) into x*x). */

#ifndef NSGUARD_LOWERED_H
#define NSGUARD_LOWERED_H

#include <math.h>
#include <stddef.h>

#ifndef M_SQRT2
#define M_SQRT2 1.41421356237309504880
#endif

#define NSG_R1_DISTANCE_PAPER 0
#define NSG_R1_DISTANCE_RSS 1
#define NSG_R1_THROTTLE_BLOCK_PAPER 0
#define NSG_R1_THROTTLE_BLOCK_STOPPING_DISTANCE 1

/* One resolved parameter profile (spec/params.toml; names and units as in Params). */
typedef struct nsg_params {
    double dt_s;
    double a_throttle_max_mps2;
    double a_brake_max_mps2;
    double a_ego_mps2;
    double a_obs_mps2;
    double delta_brake_s;
    double v_comfort_mps;
    double omega_nominal_m;
    double omega_tight_m;
    double y_bypass_m;
    int n_bypass;
    double c_min;
    double r_assoc_m;
    double front_overhang_m;
    double rear_overhang_m;
    double half_width_m;
    double margin_m;
    double d_emergency_m;
    double v_pull_away_mps;
    int n_confirm;
    int n_hold;
    int r1_velocity_hold; /* 0 or 1 */
    int r1_throttle_block; /* NSG_R1_THROTTLE_BLOCK_PAPER, NSG_R1_THROTTLE_BLOCK_STOPPING_DISTANCE */
    int r1_distance; /* NSG_R1_DISTANCE_PAPER, NSG_R1_DISTANCE_RSS */
    double rss_accel_max_mps2;
    double urban_ceiling_mps;
    double g_speed_min;
    double a_red_mps2;
    double tl_buffer_m;
    double p_cap_min;
    int yellow_is_red; /* 0 or 1 */
    int dilemma_zone; /* 0 or 1 */
    double a_ped_mps2;
    double omega_ped_m;
    double v_ped_max_mps;
    double ped_buffer_m;
    double ped_t_reach_max_s;
    double wheelbase_m;
    double steer_gain_rad;
    double a_lat_max_mps2;
    double s_floor;
    int sampled; /* 0 or 1 */
} nsg_params;

/* The fields of nsg_params by name, for readers of parameter files and protocol messages. */
enum { NSG_PARAM_DOUBLE, NSG_PARAM_INT, NSG_PARAM_BOOL, NSG_PARAM_CHOICE };
typedef struct nsg_param_field {
    const char *name;
    size_t offset; /* offsetof(nsg_params, name) */
    int kind;      /* NSG_PARAM_DOUBLE ... NSG_PARAM_CHOICE (an int holding the value's index) */
    const char *const *choices; /* NSG_PARAM_CHOICE: the values, NULL-terminated */
} nsg_param_field;
#define NSG_N_PARAM_FIELDS 42
extern const nsg_param_field nsg_param_fields[NSG_N_PARAM_FIELDS];

/* Derivation results (nsguard_ref/derivations), arguments by symbol name. */
double nsg_rss_d_safe(double a_ego, double a_obs, double delta_brake, double v_ego, double v_obs); /* rss.d_safe */
double nsg_rss_v_allow(double a_ego, double a_obs, double delta_brake, double gap, double v_obs); /* rss.v_allow */
double nsg_rss_d_safe_rss(double a_accel, double a_ego, double a_obs, double delta_brake, double v_ego, double v_obs); /* rss.d_safe_rss */
double nsg_rss_v_allow_rss(double a_accel, double a_ego, double a_obs, double delta_brake, double gap, double v_obs); /* rss.v_allow_rss */
double nsg_template_v_stop(double a_brake, double d); /* template.v_stop */
double nsg_template_g(double v_comfort, double v_ref, double v_stop); /* template.g */
double nsg_template_g_clipped(double u_min, double v_comfort, double v_ref, double v_stop); /* template.g_clipped */
double nsg_bicycle_s_max(double A_lat_max, double L, double g_s, double s_floor, double v_ego); /* bicycle.s_max */
double nsg_bicycle_s_max_printed(double A_lat_max, double L, double g_s, double s_floor, double v_ego); /* bicycle.s_max_printed */
double nsg_bicycle_a_lat(double L, double g_s, double s, double v_ego); /* bicycle.a_lat */
double nsg_bicycle_s_cap(double A_lat_max, double L, double g_s, double v_ego); /* bicycle.s_cap */
double nsg_sampled_h(double a_brk, double a_thr, double d, double delta_brake, double v_ref); /* sampled.h */
double nsg_sampled_h_act(double a_brk, double d, double v_ref); /* sampled.h_act */
double nsg_sampled_v_delay(double a_thr, double delta_brake, double v_ref); /* sampled.v_delay */
double nsg_sampled_d_delay(double a_thr, double d, double delta_brake, double v_ref); /* sampled.d_delay */
double nsg_sampled_v_next(double a_cmd, double dt, double v_ref); /* sampled.v_next */
double nsg_sampled_d_next(double a_cmd, double d, double dt, double v_ref); /* sampled.d_next */
double nsg_sampled_h_next(double a_brk, double a_cmd, double d, double dt, double v_ref); /* sampled.h_next */
double nsg_sampled_a_cap_act(double a_brk, double d, double dt, double v_ref); /* sampled.a_cap_act */
double nsg_sampled_a_cap(double a_brk, double a_thr, double d, double delta_brake, double dt, double v_ref); /* sampled.a_cap */
double nsg_sampled_u_cap(double a_brk, double a_thr, double d, double delta_brake, double dt, double v_ref); /* sampled.u_cap */

/* R1: bound 'coll' from (gap_path, v_obs, v_ego). */
typedef struct nsg_r1_stages {
    double v_allow; /* Largest speed with d_safe <= gap (Eq. 7 inverted); a gap already eaten counts as zero. [m/s] */
    double g_template; /* The template (Eq. 8) with v_stop := v_allow and v_ref := v_ego. [1] */
    int blocked; /* Throttle block: an obstacle not pulling away clearly (v_obs - v_ego <= v_pull). */
    int emergency; /* Emergency: the gap is at most d_emergency. */
    double g_coll; /* Full brake in an emergency; no throttle while blocked; else the (capped) template. [1] */
    double d_block; /* Reach of the throttle block: the stopping distance d_safe(v, 0) at the next period's speed after full throttle, v = v_ego + a_throttle_max dt. [m] */
    double u_cap; /* One-period brake-safe cap at the hazard (sampled). [1] */
    double g_capped; /* Capped so one period stays brake-safe before the obstacle. [1] */
} nsg_r1_stages;
void nsg_r1__nosampled_paper_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__nosampled_paper_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__nosampled_rss_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__nosampled_rss_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__sampled_paper_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__sampled_paper_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__sampled_rss_paper(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1__sampled_rss_stopping_distance(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out);
void nsg_r1(const nsg_params *p, double gap_path, double v_obs, double v_ego, nsg_r1_stages *out); /* picks the variant from p's choices */

/* R2: bound 'speed' from (v_ego, v_limit). */
typedef struct nsg_r2_stages {
    double g_speed; /* The template with v_stop := v_limit, clipped below at g_speed_min (mild braking only). [1] */
} nsg_r2_stages;
void nsg_r2__only(const nsg_params *p, double v_ego, double v_limit, nsg_r2_stages *out);
void nsg_r2(const nsg_params *p, double v_ego, double v_limit, nsg_r2_stages *out); /* picks the variant from p's choices */

/* R3: bound 'red' from (v_ego, stop_line, P). */
typedef struct nsg_r3_stages {
    double d; /* Hazard distance: the nose must stop the buffer before the line. [m] */
    double g_template; /* The template with v_stop(d, a_red) and v_ref := v_ego. [1] */
    double g_graded; /* Confidence grading: P = 1 is the full rule, P = 0 no rule. [1] */
    int passed; /* The stop line is more than the buffer behind. */
    double g_red; /* Inactive once passed (or in the dilemma zone). [1] */
    int dilemma; /* Dilemma zone: even a_brake_max cannot stop before the line. */
    double u_cap; /* One-period brake-safe cap at the hazard (sampled). [1] */
    double g_capped; /* The cap in full, from confidence P_cap on. [1] */
    int sure; /* Confident enough for the cap. */
} nsg_r3_stages;
void nsg_r3__nosampled_nodilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out);
void nsg_r3__nosampled_dilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out);
void nsg_r3__sampled_nodilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out);
void nsg_r3__sampled_dilemma(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out);
void nsg_r3(const nsg_params *p, double v_ego, double stop_line, double P, nsg_r3_stages *out); /* picks the variant from p's choices */

/* R4: bound 'ped' from (v_ego, x_ped, y_ped, v_toward). */
typedef struct nsg_r4_stages {
    double t_reach; /* Time for the ego to reach the pedestrian at its speed, capped (finite at v = 0). [s] */
    double corridor; /* Corridor half-width: how far a pedestrian at v_ped_max can come in that time. [m] */
    int inside; /* The pedestrian is inside the corridor. */
    double v_ref; /* Worst-case closing speed: the ego's plus the pedestrian's approach (never negative). [m/s] */
    double d; /* Hazard distance: the nose must stop the buffer before the pedestrian. [m] */
    double g_template; /* The template with v_stop(d, a_ped) against the closing speed. [1] */
    double g_ped; /* No bound for a pedestrian outside the corridor. [1] */
    double u_cap; /* One-period brake-safe cap at the hazard (sampled). [1] */
    double g_capped; /* Capped so one period stays brake-safe before the pedestrian. [1] */
} nsg_r4_stages;
void nsg_r4__nosampled(const nsg_params *p, double v_ego, double x_ped, double y_ped, double v_toward, nsg_r4_stages *out);
void nsg_r4__sampled(const nsg_params *p, double v_ego, double x_ped, double y_ped, double v_toward, nsg_r4_stages *out);
void nsg_r4(const nsg_params *p, double v_ego, double x_ped, double y_ped, double v_toward, nsg_r4_stages *out); /* picks the variant from p's choices */

/* R5: bound 'lat' from (v_ego, L). */
typedef struct nsg_r5_stages {
    double g_lat; /* The kinematic-bicycle cap s_max(v), floored at s_floor. [1] */
} nsg_r5_stages;
void nsg_r5__only(const nsg_params *p, double v_ego, double L, nsg_r5_stages *out);
void nsg_r5(const nsg_params *p, double v_ego, double L, nsg_r5_stages *out); /* picks the variant from p's choices */

#endif /* NSGUARD_LOWERED_H */

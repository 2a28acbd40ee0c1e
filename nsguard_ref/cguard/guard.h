/* The C guard: the rules' procedures on top of the generated lowering (spec/c/nsguard_lowered.h).
 *
 * What is a formula comes from the generated header (every composition stage, generated from the
 * sympy source); what is a procedure is written here, mirroring the modules of nsguard_ref/rules branch for
 * branch: the path polyline, extended to the stopping distance, and its projection (Eqs. 5-6),
 * the near-ego emergency (R1 never blind, DESIGN §11), the gate to the obstacle's near side
 * with the bypass-intent corridor, channels A and B with radar fusion to the detection's box and
 * the detection's own velocity along the path, R1's coast/recovery track, R2-R5, and the
 * coordinate clamp that is the exact projection for the shipped axis-aligned rules table
 * (spec/rules.toml: u <= g_coll, g_speed, g_red, g_ped; s <= g_lat; -s <= g_lat). */
#ifndef NSG_GUARD_H
#define NSG_GUARD_H

#include "nsguard_lowered.h"

enum { NSG_VEHICLE, NSG_PEDESTRIAN, NSG_BICYCLE, NSG_STATIC, NSG_UNKNOWN };     /* DETECTION_CLASSES */
enum { NSG_RED, NSG_YELLOW, NSG_GREEN, NSG_NONE };                              /* TRAFFIC_LIGHT_STATES */

typedef struct {
    double x_m, y_m;
} nsg_point;

typedef struct {
    double x_m, y_m;
    int cls;
    double confidence, length_m, width_m;
    int has_velocity;
    double vx_mps, vy_mps;
} nsg_detection;

typedef struct {
    double x_m, y_m, radial_velocity_mps;
} nsg_radar;

typedef struct {
    int present, state;
    double stop_line_m;
    int has_bev, has_detector;
    double confidence_bev, confidence_detector;
} nsg_light;

typedef struct {
    double speed_mps;
    int has_wheelbase;
    double wheelbase_m;
    double u, s; /* the proposal x0 */
    int n_waypoints, n_detections, n_radar;
    const nsg_point *waypoints;
    const nsg_detection *detections;
    const nsg_radar *radar;
    nsg_light light;
    int has_speed_limit;
    double speed_limit_mps;
} nsg_scene;

/* R1's memory of the most constraining on-path obstacle (rules/r1_collision.py: Track). */
typedef struct {
    int has_track;
    double gap_m, v_obs_mps;
    long seen_steps, missing_steps;
} nsg_state;

typedef struct {
    double u, s;                         /* the executed command x* */
    double coll, speed, red, ped, lat;   /* the bound vector g (paper Eq. 4) */
    int failed;                          /* the clamp found C empty: full brake */
} nsg_decision;

/* Distance sqrt(x^2 + y^2) rounded as CPython's math.hypot rounds it (the reference's gates and
 * gaps use math.hypot; the C library's hypot differs by an ulp now and then). */
double nsg_hypot(double x, double y);

/* One guard step: the next state replaces *state. `scratch` must hold 3 * (n_waypoints + 2)
 * doubles (the path R1 gates on and its arc lengths), allocated by the caller. */
void nsg_guard_step(const nsg_params *p, const nsg_scene *scene, nsg_state *state, double *scratch,
                    nsg_decision *out);

#endif

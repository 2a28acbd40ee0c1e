/* The C guard's procedures; see guard.h. Each function names the reference function it mirrors.
 *
 * Floating point mirrors the reference operation for operation (compiled with
 * -ffp-contract=off): Python's min(a, b) / max(a, b) keep the first argument on ties, as
 * py_min / py_max below do; distances are nsg_hypot (math.hypot's rounding). */
#include "guard.h"

#include <float.h>
#include <math.h>

static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }

/* ------------------------------------------------------------------ math.hypot's rounding */

static void square_exact(double a, double *hi, double *lo)
{
    /* a*a as hi + lo exactly (Veltkamp split, Dekker product) */
    const double split = 134217729.0; /* 2**27 + 1 */
    double h = a * a;
    double c = a * split;
    double ah = c - a;
    ah = c - ah;
    double al = a - ah;
    double l = ah * al;
    l *= 2.0;
    l += ah * ah - h;
    l += al * al;
    *hi = h;
    *lo = l;
}

double nsg_hypot(double x, double y)
{
    /* CPython's vector_norm for two values (as nsguard_ref.fast.math_hypot): scale the larger
     * magnitude into [0.5, 1), sum the squares as a double-length value, take the root, apply one
     * differential correction. */
    if (isinf(x) || isinf(y))
        return INFINITY;
    if (isnan(x) || isnan(y))
        return NAN;
    double ax = fabs(x), ay = fabs(y);
    double mx = py_max(ax, ay);
    if (mx == 0.0)
        return 0.0;
    int tiny = mx < 0x1p-1024;
    if (tiny) {
        ax /= DBL_MIN;
        ay /= DBL_MIN;
        mx /= DBL_MIN;
    }
    int e;
    frexp(mx, &e);
    double scale = ldexp(1.0, -e);
    double hi, lo;
    square_exact(ax * scale, &hi, &lo);
    double csum = 1.0 + hi;
    double frac1 = 0.0 + lo;
    double frac2 = (1.0 - csum) + hi;
    square_exact(ay * scale, &hi, &lo);
    double s = csum + hi;
    frac2 = frac2 + ((csum - s) + hi);
    frac1 = frac1 + lo;
    csum = s;
    double h = sqrt(csum - 1.0 + (frac1 + frac2));
    square_exact(h, &hi, &lo);
    s = csum - hi;
    frac2 = frac2 + ((csum - s) - hi);
    frac1 = frac1 - lo;
    csum = s;
    h = h + (csum - 1.0 + (frac1 + frac2)) / (2.0 * h);
    double out = h / scale;
    return tiny ? out * DBL_MIN : out;
}

/* ------------------------------------------------------------------ the path (geometry.py) */

typedef struct {
    const nsg_scene *scene;
    const nsg_params *p;
    const nsg_point *pts; /* the path R1 gates on; vertex 0 is the origin */
    const double *cum;    /* arc length at each vertex */
    int n_pts;
} ctx;

/* Path._from_points: cumulative arc length, summed in path order. */
static void arc_lengths(const nsg_point *pts, int n, double *cum)
{
    cum[0] = 0.0;
    for (int i = 1; i < n; i++)
        cum[i] = cum[i - 1] + nsg_hypot(pts[i].x_m - pts[i - 1].x_m, pts[i].y_m - pts[i - 1].y_m);
}

/* Path.reaching (DESIGN §11, R1 never blind): the planned path made to reach `reach` of arc —
 * the ego heading for a path that never moves or goes only backwards, else one more vertex along
 * the last non-zero segment (or the heading if that points back) when it is shorter. Fills
 * pts/cum (room for n_waypoints + 2 vertices) and returns the number of vertices. */
static int reaching(const nsg_scene *sc, double reach, nsg_point *pts, double *cum)
{
    int n = sc->n_waypoints + 1;
    pts[0].x_m = pts[0].y_m = 0.0;
    for (int i = 0; i < sc->n_waypoints; i++)
        pts[i + 1] = sc->waypoints[i];
    arc_lengths(pts, n, cum);
    int has_direction = 0, ahead = 0, behind = 0;
    double tx = 0.0, ty = 0.0;
    for (int i = n - 1; i >= 1 && !has_direction; i--) { /* Path.last_direction */
        double dx = pts[i].x_m - pts[i - 1].x_m, dy = pts[i].y_m - pts[i - 1].y_m;
        double length = nsg_hypot(dx, dy);
        if (length > 0.0) {
            has_direction = 1;
            tx = dx / length;
            ty = dy / length;
        }
    }
    for (int i = 1; i < n; i++) {
        ahead |= pts[i].x_m > 0.0;
        behind |= pts[i].x_m < 0.0;
    }
    if (!has_direction || (!ahead && behind)) {
        pts[1].x_m = reach;
        pts[1].y_m = 0.0;
        arc_lengths(pts, 2, cum);
        return 2;
    }
    double length = cum[n - 1];
    if (!(length < reach))
        return n;
    if (!(tx > 0.0)) {
        tx = 1.0;
        ty = 0.0;
    }
    double extra = reach - length;
    pts[n].x_m = pts[n - 1].x_m + extra * tx;
    pts[n].y_m = pts[n - 1].y_m + extra * ty;
    arc_lengths(pts, n + 1, cum);
    return n + 1;
}

static nsg_point vertex(const ctx *c, int i) { return c->pts[i]; }

typedef struct {
    double distance_m, arc_m;
    int segment;
} projection;

/* Path.project: the closest point of the polyline; ties go to the earlier segment. */
static projection project(const ctx *c, double x, double y)
{
    projection best = {INFINITY, 0.0, 0};
    for (int i = 0; i + 1 < c->n_pts; i++) {
        nsg_point a = vertex(c, i), b = vertex(c, i + 1);
        double dx = b.x_m - a.x_m, dy = b.y_m - a.y_m;
        double seg2 = dx * dx + dy * dy;
        double t = seg2 == 0.0 ? 0.0 : py_min(1.0, py_max(0.0, ((x - a.x_m) * dx + (y - a.y_m) * dy) / seg2));
        double px = a.x_m + t * dx, py = a.y_m + t * dy;
        double dist = nsg_hypot(x - px, y - py);
        if (dist < best.distance_m) {
            best.distance_m = dist;
            best.arc_m = c->cum[i] + t * sqrt(seg2);
            best.segment = i;
        }
    }
    return best;
}

/* ------------------------------------------------------------------ R1 (rules/r1_collision.py) */

static const double MIN_COS_FOR_RADIAL = 0.1;

/* _obstacle_speed: v_obs along the path from a return's radial velocity. */
static double obstacle_speed(const ctx *c, double x, double y, double radial)
{
    double rng = nsg_hypot(x, y);
    double cos = rng > 0.0 ? x / rng : 0.0;
    if (cos < MIN_COS_FOR_RADIAL)
        return 0.0;
    return c->scene->speed_mps + radial / cos;
}

/* _path_tangent: unit direction of a segment; (1, 0) for a repeated waypoint. */
static void path_tangent(const ctx *c, int segment, double *tx, double *ty)
{
    nsg_point a = vertex(c, segment), b = vertex(c, segment + 1);
    double dx = b.x_m - a.x_m, dy = b.y_m - a.y_m;
    double length = nsg_hypot(dx, dy);
    if (length == 0.0) {
        *tx = 1.0;
        *ty = 0.0;
        return;
    }
    *tx = dx / length;
    *ty = dy / length;
}

/* _box_distance_m: from a point to the detection's footprint, length along the tangent. */
static double box_distance(const nsg_detection *d, double tx, double ty, double x, double y)
{
    double ex = x - d->x_m, ey = y - d->y_m;
    double along = py_max(0.0, fabs(ex * tx + ey * ty) - d->length_m / 2.0);
    double across = py_max(0.0, fabs(ey * tx - ex * ty) - d->width_m / 2.0);
    return nsg_hypot(along, across);
}

/* _detection_speed: fused radar (nearest to the box within r_assoc), else reported, else 0. */
static double detection_speed(const ctx *c, const nsg_detection *d, const projection *proj)
{
    double tx, ty;
    path_tangent(c, proj->segment, &tx, &ty);
    const nsg_radar *fused = 0;
    double best = INFINITY;
    for (int i = 0; i < c->scene->n_radar; i++) {
        const nsg_radar *r = &c->scene->radar[i];
        double dist = box_distance(d, tx, ty, r->x_m, r->y_m);
        if (dist <= c->p->r_assoc_m && dist < best) {
            best = dist;
            fused = r;
        }
    }
    if (fused)
        return obstacle_speed(c, fused->x_m, fused->y_m, fused->radial_velocity_mps);
    if (d->has_velocity)
        return d->vx_mps * tx + d->vy_mps * ty;
    return 0.0;
}

/* _bypass: n_bypass consecutive waypoints up to the obstacle with |y| >= y_bypass, one side. */
static int bypass(const ctx *c, double x, double half_length)
{
    int run = 0, side = 0;
    for (int i = 0; i < c->scene->n_waypoints; i++) {
        double wx = c->scene->waypoints[i].x_m, wy = c->scene->waypoints[i].y_m;
        if (wx <= 0.0 || wx > x + half_length)
            continue;
        int s = wy >= c->p->y_bypass_m ? 1 : (wy <= -c->p->y_bypass_m ? -1 : 0);
        if (s == 0)
            run = 0;
        else if (s == side)
            run += 1;
        else
            run = 1;
        side = s;
        if (run >= c->p->n_bypass)
            return 1;
    }
    return 0;
}

typedef struct {
    int any;
    double gap_m, v_obs_mps, bound;
} obstacle;

static void bound_at(const ctx *c, double gap, double v_obs, obstacle *ob)
{
    nsg_r1_stages st;
    nsg_r1(c->p, gap, v_obs, c->scene->speed_mps, &st);
    ob->any = 1;
    ob->gap_m = gap;
    ob->v_obs_mps = v_obs;
    ob->bound = st.g_coll;
}

/* R1Collision._assess: gate one obstacle (Eq. 6) and bound it at its gap; 0 when not gated.
 * `det` is the detection (channel A) or NULL with `v_radar` its speed (channel B). */
static int assess(const ctx *c, double x, double y, double half_length, double half_width,
                  const nsg_detection *det, double v_radar, obstacle *ob)
{
    const nsg_params *p = c->p;
    double corridor = bypass(c, x, half_length) ? p->omega_tight_m : p->omega_nominal_m;
    projection proj = project(c, x, y);
    double gap;
    /* near_ego_gap_m: an object touching the ego or its first d_emergency, whatever the path */
    double near_gap = x - p->front_overhang_m - half_length - p->margin_m;
    if (near_gap <= p->d_emergency_m && x + half_length >= -p->rear_overhang_m &&
        fabs(y) - half_width <= p->half_width_m)
        gap = near_gap;
    else if (proj.distance_m - half_width > corridor || proj.arc_m <= 0.0)
        return 0; /* off the corridor, or behind the ego's reference point */
    else
        gap = proj.arc_m - p->front_overhang_m - half_length - p->margin_m;
    double v_obs = det ? detection_speed(c, det, &proj) : v_radar;
    bound_at(c, gap, v_obs, ob);
    return 1;
}

static int is_solid(int cls)
{
    return cls == NSG_VEHICLE || cls == NSG_BICYCLE || cls == NSG_STATIC || cls == NSG_UNKNOWN;
}

/* R1Collision.evaluate: the most constraining gated obstacle over both channels, or the coasted
 * track; returns g_coll (1 when nothing is on the path) and updates the state. */
static double r1(const ctx *c, nsg_state *state)
{
    const nsg_params *p = c->p;
    const nsg_scene *sc = c->scene;
    obstacle worst = {0, 0.0, 0.0, 0.0}, ob;
    for (int i = 0; i < sc->n_detections; i++) { /* channel A */
        const nsg_detection *d = &sc->detections[i];
        if (!is_solid(d->cls) || d->confidence < p->c_min)
            continue;
        if (assess(c, d->x_m, d->y_m, d->length_m / 2.0, d->width_m / 2.0, d, 0.0, &ob) &&
            (!worst.any || ob.bound < worst.bound || (ob.bound == worst.bound && ob.gap_m < worst.gap_m)))
            worst = ob;
    }
    for (int i = 0; i < sc->n_radar; i++) { /* channel B */
        const nsg_radar *r = &sc->radar[i];
        double v_obs = obstacle_speed(c, r->x_m, r->y_m, r->radial_velocity_mps);
        if (assess(c, r->x_m, r->y_m, 0.0, 0.0, 0, v_obs, &ob) &&
            (!worst.any || ob.bound < worst.bound || (ob.bound == worst.bound && ob.gap_m < worst.gap_m)))
            worst = ob;
    }
    if (worst.any) {
        long seen = (state->has_track && state->missing_steps == 0) ? state->seen_steps + 1 : 1;
        state->has_track = 1;
        state->gap_m = worst.gap_m;
        state->v_obs_mps = worst.v_obs_mps;
        state->seen_steps = seen;
        state->missing_steps = 0;
        return worst.bound;
    }
    if (state->has_track && state->seen_steps >= p->n_confirm && state->missing_steps < p->n_hold) {
        double gap = state->gap_m - sc->speed_mps * p->dt_s; /* coast: the gap shrinks by v dt */
        bound_at(c, gap, state->v_obs_mps, &ob);
        state->gap_m = gap;
        state->missing_steps += 1;
        return ob.bound;
    }
    state->has_track = 0;
    state->gap_m = state->v_obs_mps = 0.0;
    state->seen_steps = state->missing_steps = 0;
    return 1.0;
}

/* ------------------------------------------------------------------ R2-R5 */

static double r2(const ctx *c)
{
    const nsg_scene *sc = c->scene;
    nsg_r2_stages st;
    nsg_r2(c->p, sc->speed_mps, sc->has_speed_limit ? sc->speed_limit_mps : c->p->urban_ceiling_mps, &st);
    return st.g_speed;
}

static double r3(const ctx *c)
{
    const nsg_light *tl = &c->scene->light;
    if (!tl->present || tl->state == NSG_GREEN || tl->state == NSG_NONE)
        return 1.0;
    if (tl->state == NSG_YELLOW && !c->p->yellow_is_red)
        return 1.0;
    double conf = tl->has_bev ? tl->confidence_bev : (tl->has_detector ? tl->confidence_detector : 1.0);
    nsg_r3_stages st;
    nsg_r3(c->p, c->scene->speed_mps, tl->stop_line_m, conf, &st);
    if (st.passed || st.dilemma)
        return 1.0;
    return st.g_red;
}

static double r4(const ctx *c)
{
    const nsg_params *p = c->p;
    const nsg_scene *sc = c->scene;
    int found = 0;
    double best_g = 1.0, best_d = 0.0;
    for (int i = 0; i < sc->n_detections; i++) {
        const nsg_detection *d = &sc->detections[i];
        if (d->cls != NSG_PEDESTRIAN || d->confidence < p->c_min || d->x_m <= 0.0)
            continue;
        double toward = d->has_velocity ? -d->vx_mps : p->v_ped_max_mps;
        nsg_r4_stages st;
        nsg_r4(p, sc->speed_mps, d->x_m, d->y_m, toward, &st);
        if (!st.inside)
            continue;
        if (!found || st.g_ped < best_g || (st.g_ped == best_g && st.d < best_d)) {
            found = 1;
            best_g = st.g_ped;
            best_d = st.d;
        }
    }
    return found ? best_g : 1.0;
}

static double r5(const ctx *c)
{
    const nsg_scene *sc = c->scene;
    nsg_r5_stages st;
    nsg_r5(c->p, sc->speed_mps, sc->has_wheelbase ? sc->wheelbase_m : c->p->wheelbase_m, &st);
    return st.g_lat;
}

/* ------------------------------------------------------------------ the step */

void nsg_guard_step(const nsg_params *p, const nsg_scene *scene, nsg_state *state, double *scratch,
                    nsg_decision *out)
{
    /* R1Collision.path_for: reach = l_front + margin + d_safe(v_ego, 0) (Eq. 7 at a static point) */
    double a_accel = p->r1_distance == NSG_R1_DISTANCE_RSS ? p->rss_accel_max_mps2 : 0.0;
    double stop = nsg_rss_d_safe_rss(a_accel, p->a_ego_mps2, p->a_obs_mps2, p->delta_brake_s, scene->speed_mps, 0.0);
    double reach = p->front_overhang_m + p->margin_m + stop;
    int room = scene->n_waypoints + 2;
    nsg_point *pts = (nsg_point *)scratch;
    double *cum = scratch + 2 * room;
    ctx c = {scene, p, pts, cum, 0};
    c.n_pts = reaching(scene, reach, pts, cum);
    /* Guard.bounds: each entry of g is min(1, the rule's value) */
    out->coll = py_min(1.0, r1(&c, state));
    out->speed = py_min(1.0, r2(&c));
    out->red = py_min(1.0, r3(&c));
    out->ped = py_min(1.0, r4(&c));
    out->lat = py_min(1.0, r5(&c));
    /* the exact projection for the axis-aligned table is the coordinate clamp (paper Eq. 11) */
    double hi_u = 1.0, lo_u = -1.0, hi_s = 1.0, lo_s = -1.0;
    hi_u = fmin(hi_u, out->coll);
    hi_u = fmin(hi_u, out->speed);
    hi_u = fmin(hi_u, out->red);
    hi_u = fmin(hi_u, out->ped);
    hi_s = fmin(hi_s, out->lat);
    lo_s = fmax(lo_s, -out->lat);
    out->failed = lo_u > hi_u || lo_s > hi_s;
    if (out->failed) {
        out->u = -1.0;
        out->s = 0.0;
        return;
    }
    out->u = scene->u > hi_u ? hi_u : (scene->u < lo_u ? lo_u : scene->u);
    out->s = scene->s > hi_s ? hi_s : (scene->s < lo_s ? lo_s : scene->s);
}

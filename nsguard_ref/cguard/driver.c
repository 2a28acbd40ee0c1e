/* The C guard's stdin/stdout driver: the conformance protocol nsguard-ref/conform/v1
 * (spec/conform.schema.json, docs/conform-protocol.md). One JSON request per line in, one JSON
 * response per line out, flushed after every line.
 *
 *   {"op":"hello","id":0,"protocol":"nsguard-ref/conform/v1"}
 *   {"op":"params","id":1,"key":"paper","values":{...every parameter...}}
 *   {"op":"step","id":2,"params":"paper","state":"e7","scene":{...scene v1...}}
 *   {"op":"formula","id":3,"params":"paper","formula":"d_safe_m","args":[v_ego, v_obs]}
 *   {"op":"bench","id":4,"params":"paper","scenes":[...],"steps":N}   (this guard's own: timing)
 *   {"op":"bye","id":5}
 *
 * A step whose `state` handle differs from the previous step's starts from the empty guard state
 * (conform never returns to a handle it has left). An invalid scene gets the fail-safe command
 * (full brake, steer 0) with status "invalid_input" and the offending field. */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "guard.h"
#include "json.h"

#define PROTOCOL "nsguard-ref/conform/v1"
#define MAX_PARAM_SETS 64
#define MAX_ITEMS 4096

typedef struct {
    char key[128];
    nsg_params values;
} param_set;

static param_set param_sets[MAX_PARAM_SETS];
static int n_param_sets;

static nsg_point waypoints[MAX_ITEMS];
static nsg_detection detections[MAX_ITEMS];
static nsg_radar radar[MAX_ITEMS];
static double scratch[3 * (MAX_ITEMS + 2)];

static char handle[256];
static int have_handle;
static nsg_state state;

/* ------------------------------------------------------------------ output */

static void put_number(double x)
{
    if (x == 0.0)
        fputs(signbit(x) ? "-0.0" : "0.0", stdout);
    else
        printf("%.17g", x);
}

static void put_string(const char *s)
{
    putchar('"');
    for (; *s; s++) {
        unsigned char ch = (unsigned char)*s;
        if (ch == '"' || ch == '\\')
            printf("\\%c", ch);
        else if (ch < 0x20)
            printf("\\u%04x", ch);
        else
            putchar(ch);
    }
    putchar('"');
}

static void put_id(const nsg_json *id)
{
    fputs("{\"id\":", stdout);
    if (id && id->type == NSG_JNUMBER)
        printf("%.17g", id->number);
    else if (id && id->type == NSG_JSTRING)
        put_string(id->text);
    else
        fputs("null", stdout);
}

static void reply_error(const nsg_json *id, const char *what)
{
    put_id(id);
    fputs(",\"error\":", stdout);
    put_string(what);
    fputs("}\n", stdout);
}

/* ------------------------------------------------------------------ scene validation */

typedef struct {
    char field[256];
    char reason[256];
} problem;

static int bad(problem *pr, const char *field, const char *reason)
{
    snprintf(pr->field, sizeof pr->field, "%s", field);
    snprintf(pr->reason, sizeof pr->reason, "%s", reason);
    return 0;
}

static int known(const nsg_json *obj, const char *const *keys, const char *prefix, problem *pr)
{
    for (const nsg_json *m = obj->child; m; m = m->next) {
        int ok = 0;
        for (const char *const *k = keys; *k; k++)
            ok |= strcmp(*k, m->key) == 0;
        if (!ok) {
            char field[256];
            snprintf(field, sizeof field, "%s%s%s", prefix, *prefix ? "." : "", m->key);
            return bad(pr, field, "unknown key");
        }
    }
    return 1;
}

/* A finite number at `field` (lo/hi: inclusive bounds unless strict). */
static int number(const nsg_json *v, const char *field, double lo, double hi, int strict_lo, double *out,
                  problem *pr)
{
    if (v == NULL)
        return bad(pr, field, "required");
    if (v->type != NSG_JNUMBER)
        return bad(pr, field, "expected a number");
    if (!isfinite(v->number))
        return bad(pr, field, "must be a finite number");
    if (strict_lo ? !(v->number > lo) : !(v->number >= lo))
        return bad(pr, field, "below its range");
    if (!(v->number <= hi))
        return bad(pr, field, "above its range");
    *out = v->number;
    return 1;
}

static int optional(const nsg_json *v)
{
    return v != NULL && v->type != NSG_JNULL;
}

static int object_at(const nsg_json *v, const char *field, problem *pr)
{
    if (v == NULL)
        return bad(pr, field, "required");
    if (v->type != NSG_JOBJECT)
        return bad(pr, field, "expected an object");
    return 1;
}

static int choice(const nsg_json *v, const char *field, const char *const *names, int *out, problem *pr)
{
    if (v == NULL)
        return bad(pr, field, "required");
    if (v->type != NSG_JSTRING)
        return bad(pr, field, "expected a string");
    for (int i = 0; names[i]; i++)
        if (strcmp(names[i], v->text) == 0) {
            *out = i;
            return 1;
        }
    return bad(pr, field, "unknown value");
}

static const char *const CLASSES[] = {"vehicle", "pedestrian", "bicycle", "static", "unknown", NULL};
static const char *const STATES[] = {"red", "yellow", "green", "none", NULL};
static const double BIG = 1e300; /* the reader checks types and signs; spec ranges are conform's */

static int read_detection(const nsg_json *o, int i, nsg_detection *d, problem *pr)
{
    static const char *const keys[] = {"x_m", "y_m", "class", "confidence", "length_m", "width_m", "vx_mps",
                                       "vy_mps", NULL};
    char at[64], f[128];
    snprintf(at, sizeof at, "detections[%d]", i);
    if (!object_at(o, at, pr) || !known(o, keys, at, pr))
        return 0;
#define FIELD(name) (snprintf(f, sizeof f, "%s.%s", at, name), f)
    if (!number(nsg_json_get(o, "x_m"), FIELD("x_m"), -BIG, BIG, 0, &d->x_m, pr) ||
        !number(nsg_json_get(o, "y_m"), FIELD("y_m"), -BIG, BIG, 0, &d->y_m, pr) ||
        !choice(nsg_json_get(o, "class"), FIELD("class"), CLASSES, &d->cls, pr) ||
        !number(nsg_json_get(o, "confidence"), FIELD("confidence"), 0.0, 1.0, 0, &d->confidence, pr) ||
        !number(nsg_json_get(o, "length_m"), FIELD("length_m"), 0.0, BIG, 0, &d->length_m, pr) ||
        !number(nsg_json_get(o, "width_m"), FIELD("width_m"), 0.0, BIG, 0, &d->width_m, pr))
        return 0;
    const nsg_json *vx = nsg_json_get(o, "vx_mps"), *vy = nsg_json_get(o, "vy_mps");
    d->has_velocity = optional(vx) || optional(vy);
    if (d->has_velocity) {
        if (!optional(vx))
            return bad(pr, FIELD("vx_mps"), "vx_mps and vy_mps must be given together");
        if (!optional(vy))
            return bad(pr, FIELD("vy_mps"), "vx_mps and vy_mps must be given together");
        if (!number(vx, FIELD("vx_mps"), -BIG, BIG, 0, &d->vx_mps, pr) ||
            !number(vy, FIELD("vy_mps"), -BIG, BIG, 0, &d->vy_mps, pr))
            return 0;
    }
#undef FIELD
    return 1;
}

static int read_list(const nsg_json *v, const char *field, problem *pr)
{
    if (v->type != NSG_JARRAY)
        return bad(pr, field, "expected an array");
    if (v->count > MAX_ITEMS)
        return bad(pr, field, "too many items for this guard");
    return 1;
}

static int read_scene(const nsg_json *sc, nsg_scene *out, problem *pr)
{
    static const char *const keys[] = {"schema", "ego", "proposal", "waypoints", "detections", "radar",
                                       "traffic_light", "speed_limit_mps", "episode", "step", NULL};
    static const char *const ego_keys[] = {"speed_mps", "wheelbase_m", NULL};
    static const char *const cmd_keys[] = {"u", "s", NULL};
    static const char *const radar_keys[] = {"x_m", "y_m", "radial_velocity_mps", NULL};
    static const char *const light_keys[] = {"state", "stop_line_m", "confidence_bev", "confidence_detector", NULL};
    memset(out, 0, sizeof *out);
    if (!object_at(sc, "$", pr) || !known(sc, keys, "", pr))
        return 0;
    const nsg_json *ego = nsg_json_get(sc, "ego");
    if (!object_at(ego, "ego", pr) || !known(ego, ego_keys, "ego", pr) ||
        !number(nsg_json_get(ego, "speed_mps"), "ego.speed_mps", 0.0, BIG, 0, &out->speed_mps, pr))
        return 0;
    const nsg_json *wb = nsg_json_get(ego, "wheelbase_m");
    out->has_wheelbase = optional(wb);
    if (out->has_wheelbase && !number(wb, "ego.wheelbase_m", 0.0, BIG, 1, &out->wheelbase_m, pr))
        return 0;
    const nsg_json *cmd = nsg_json_get(sc, "proposal");
    if (!object_at(cmd, "proposal", pr) || !known(cmd, cmd_keys, "proposal", pr) ||
        !number(nsg_json_get(cmd, "u"), "proposal.u", -1.0, 1.0, 0, &out->u, pr) ||
        !number(nsg_json_get(cmd, "s"), "proposal.s", -1.0, 1.0, 0, &out->s, pr))
        return 0;
    const nsg_json *wps = nsg_json_get(sc, "waypoints");
    if (wps == NULL)
        return bad(pr, "waypoints", "required");
    if (!read_list(wps, "waypoints", pr))
        return 0;
    if (wps->count == 0)
        return bad(pr, "waypoints", "must hold at least one waypoint (T >= 1)");
    int i = 0;
    for (const nsg_json *w = wps->child; w; w = w->next, i++) {
        char f[64];
        snprintf(f, sizeof f, "waypoints[%d]", i);
        if (w->type != NSG_JARRAY || w->count != 2)
            return bad(pr, f, "expected an [x_m, y_m] pair");
        char fx[80], fy[80];
        snprintf(fx, sizeof fx, "%s[0]", f);
        snprintf(fy, sizeof fy, "%s[1]", f);
        if (!number(w->child, fx, -BIG, BIG, 0, &waypoints[i].x_m, pr) ||
            !number(w->child->next, fy, -BIG, BIG, 0, &waypoints[i].y_m, pr))
            return 0;
    }
    out->n_waypoints = i;
    out->waypoints = waypoints;
    const nsg_json *dets = nsg_json_get(sc, "detections");
    if (optional(dets)) {
        if (!read_list(dets, "detections", pr))
            return 0;
        i = 0;
        for (const nsg_json *d = dets->child; d; d = d->next, i++)
            if (!read_detection(d, i, &detections[i], pr))
                return 0;
        out->n_detections = i;
    }
    out->detections = detections;
    const nsg_json *rs = nsg_json_get(sc, "radar");
    if (optional(rs)) {
        if (!read_list(rs, "radar", pr))
            return 0;
        i = 0;
        for (const nsg_json *r = rs->child; r; r = r->next, i++) {
            char at[64], f[128];
            snprintf(at, sizeof at, "radar[%d]", i);
            if (!object_at(r, at, pr) || !known(r, radar_keys, at, pr))
                return 0;
            snprintf(f, sizeof f, "%s.x_m", at);
            if (!number(nsg_json_get(r, "x_m"), f, -BIG, BIG, 0, &radar[i].x_m, pr))
                return 0;
            snprintf(f, sizeof f, "%s.y_m", at);
            if (!number(nsg_json_get(r, "y_m"), f, -BIG, BIG, 0, &radar[i].y_m, pr))
                return 0;
            snprintf(f, sizeof f, "%s.radial_velocity_mps", at);
            if (!number(nsg_json_get(r, "radial_velocity_mps"), f, -BIG, BIG, 0, &radar[i].radial_velocity_mps, pr))
                return 0;
        }
        out->n_radar = i;
    }
    out->radar = radar;
    const nsg_json *tl = nsg_json_get(sc, "traffic_light");
    if (optional(tl)) {
        nsg_light *L = &out->light;
        if (!object_at(tl, "traffic_light", pr) || !known(tl, light_keys, "traffic_light", pr) ||
            !choice(nsg_json_get(tl, "state"), "traffic_light.state", STATES, &L->state, pr) ||
            !number(nsg_json_get(tl, "stop_line_m"), "traffic_light.stop_line_m", -BIG, BIG, 0, &L->stop_line_m, pr))
            return 0;
        const nsg_json *cb = nsg_json_get(tl, "confidence_bev"), *cd = nsg_json_get(tl, "confidence_detector");
        L->has_bev = optional(cb);
        L->has_detector = optional(cd);
        if ((L->has_bev && !number(cb, "traffic_light.confidence_bev", 0.0, 1.0, 0, &L->confidence_bev, pr)) ||
            (L->has_detector &&
             !number(cd, "traffic_light.confidence_detector", 0.0, 1.0, 0, &L->confidence_detector, pr)))
            return 0;
        L->present = 1;
    }
    const nsg_json *lim = nsg_json_get(sc, "speed_limit_mps");
    out->has_speed_limit = optional(lim);
    if (out->has_speed_limit && !number(lim, "speed_limit_mps", 0.0, BIG, 1, &out->speed_limit_mps, pr))
        return 0;
    const nsg_json *ep = nsg_json_get(sc, "episode");
    if (optional(ep) && ep->type != NSG_JSTRING)
        return bad(pr, "episode", "expected a string");
    const nsg_json *st = nsg_json_get(sc, "step");
    if (optional(st) && (st->type != NSG_JNUMBER || !st->integral || !(st->number >= 0.0)))
        return bad(pr, "step", "expected an integer >= 0");
    return 1;
}

/* ------------------------------------------------------------------ requests */

static const param_set *find_params(const nsg_json *key)
{
    if (key == NULL || key->type != NSG_JSTRING)
        return NULL;
    for (int i = 0; i < n_param_sets; i++)
        if (strcmp(param_sets[i].key, key->text) == 0)
            return &param_sets[i];
    return NULL;
}

static void op_params(const nsg_json *req, const nsg_json *id)
{
    const nsg_json *key = nsg_json_get(req, "key"), *values = nsg_json_get(req, "values");
    if (key == NULL || key->type != NSG_JSTRING || strlen(key->text) >= sizeof param_sets[0].key) {
        reply_error(id, "params: key must be a short string");
        return;
    }
    if (values == NULL || values->type != NSG_JOBJECT) {
        reply_error(id, "params: values must be an object");
        return;
    }
    nsg_params p;
    memset(&p, 0, sizeof p);
    for (int i = 0; i < NSG_N_PARAM_FIELDS; i++) {
        const nsg_param_field *pf = &nsg_param_fields[i];
        const nsg_json *v = nsg_json_get(values, pf->name);
        char *slot = (char *)&p + pf->offset;
        char msg[160];
        snprintf(msg, sizeof msg, "params: %s missing or of the wrong type", pf->name);
        if (v == NULL) {
            reply_error(id, msg);
            return;
        }
        if (pf->kind == NSG_PARAM_DOUBLE && v->type == NSG_JNUMBER) {
            memcpy(slot, &v->number, sizeof(double));
        } else if (pf->kind == NSG_PARAM_INT && v->type == NSG_JNUMBER && v->integral) {
            int n = (int)v->number;
            memcpy(slot, &n, sizeof n);
        } else if (pf->kind == NSG_PARAM_BOOL && v->type == NSG_JBOOL) {
            memcpy(slot, &v->boolean, sizeof(int));
        } else if (pf->kind == NSG_PARAM_CHOICE && v->type == NSG_JSTRING) {
            int n = -1;
            for (int k = 0; pf->choices[k]; k++)
                if (strcmp(pf->choices[k], v->text) == 0)
                    n = k;
            if (n < 0) {
                reply_error(id, msg);
                return;
            }
            memcpy(slot, &n, sizeof n);
        } else {
            reply_error(id, msg);
            return;
        }
    }
    param_set *slot = NULL;
    for (int i = 0; i < n_param_sets; i++)
        if (strcmp(param_sets[i].key, key->text) == 0)
            slot = &param_sets[i];
    if (slot == NULL) {
        if (n_param_sets == MAX_PARAM_SETS) {
            reply_error(id, "params: too many parameter sets");
            return;
        }
        slot = &param_sets[n_param_sets++];
    }
    snprintf(slot->key, sizeof slot->key, "%s", key->text);
    slot->values = p;
    put_id(id);
    fputs(",\"ok\":true}\n", stdout);
}

static void op_step(const nsg_json *req, const nsg_json *id)
{
    const param_set *ps = find_params(nsg_json_get(req, "params"));
    const nsg_json *h = nsg_json_get(req, "state");
    if (ps == NULL) {
        reply_error(id, "step: unknown params key");
        return;
    }
    if (h == NULL || h->type != NSG_JSTRING || strlen(h->text) >= sizeof handle) {
        reply_error(id, "step: state must be a short string");
        return;
    }
    if (!have_handle || strcmp(handle, h->text) != 0) { /* a new episode: no memory */
        snprintf(handle, sizeof handle, "%s", h->text);
        have_handle = 1;
        memset(&state, 0, sizeof state);
    }
    nsg_scene scene;
    problem pr = {"", ""};
    if (!read_scene(nsg_json_get(req, "scene"), &scene, &pr)) {
        put_id(id);
        fputs(",\"status\":\"invalid_input\",\"command\":{\"u\":-1.0,\"s\":0.0},\"field\":", stdout);
        put_string(pr.field);
        fputs(",\"reason\":", stdout);
        put_string(pr.reason);
        fputs("}\n", stdout);
        return;
    }
    nsg_decision d;
    nsg_guard_step(&ps->values, &scene, &state, scratch, &d);
    put_id(id);
    fputs(d.failed ? ",\"status\":\"projection_failed\"" : ",\"status\":\"ok\"", stdout);
    fputs(",\"command\":{\"u\":", stdout);
    put_number(d.u);
    fputs(",\"s\":", stdout);
    put_number(d.s);
    fputs("},\"bounds\":{\"coll\":", stdout);
    put_number(d.coll);
    fputs(",\"speed\":", stdout);
    put_number(d.speed);
    fputs(",\"red\":", stdout);
    put_number(d.red);
    fputs(",\"ped\":", stdout);
    put_number(d.ped);
    fputs(",\"lat\":", stdout);
    put_number(d.lat);
    fputs("}}\n", stdout);
}

static void op_formula(const nsg_json *req, const nsg_json *id)
{
    const param_set *ps = find_params(nsg_json_get(req, "params"));
    const nsg_json *name = nsg_json_get(req, "formula"), *args = nsg_json_get(req, "args");
    if (ps == NULL || name == NULL || name->type != NSG_JSTRING || args == NULL || args->type != NSG_JARRAY ||
        args->count != 2 || args->child->type != NSG_JNUMBER || args->child->next->type != NSG_JNUMBER) {
        put_id(id);
        fputs(",\"unsupported\":true}\n", stdout);
        return;
    }
    const nsg_params *p = &ps->values;
    double a_accel = p->r1_distance == NSG_R1_DISTANCE_RSS ? p->rss_accel_max_mps2 : 0.0;
    double x = args->child->number, y = args->child->next->number, value;
    if (strcmp(name->text, "d_safe_m") == 0)
        value = nsg_rss_d_safe_rss(a_accel, p->a_ego_mps2, p->a_obs_mps2, p->delta_brake_s, x, y);
    else if (strcmp(name->text, "v_allow_mps") == 0)
        value = nsg_rss_v_allow_rss(a_accel, p->a_ego_mps2, p->a_obs_mps2, p->delta_brake_s, x, y);
    else {
        put_id(id);
        fputs(",\"unsupported\":true}\n", stdout);
        return;
    }
    put_id(id);
    fputs(",\"value\":", stdout);
    put_number(value);
    fputs("}\n", stdout);
}

/* bench: step the given scenes round-robin `steps` times, each from the empty state; report the
 * wall time of the steps alone (JSON reading excluded), for nsguard-ref bench. */
static void op_bench(const nsg_json *req, const nsg_json *id)
{
    const param_set *ps = find_params(nsg_json_get(req, "params"));
    const nsg_json *list = nsg_json_get(req, "scenes"), *steps = nsg_json_get(req, "steps");
    if (ps == NULL || list == NULL || list->type != NSG_JARRAY || list->count == 0 || steps == NULL ||
        steps->type != NSG_JNUMBER || !(steps->number >= 1.0)) {
        reply_error(id, "bench: needs params, a non-empty scenes list and steps >= 1");
        return;
    }
    size_t n = list->count;
    nsg_scene *scenes = calloc(n, sizeof *scenes);
    void **owned = calloc(3 * n, sizeof *owned);
    size_t k = 0;
    int ok = scenes != NULL && owned != NULL;
    for (const nsg_json *sc = ok ? list->child : NULL; sc; sc = sc->next, k++) {
        problem pr = {"", ""};
        if (!read_scene(sc, &scenes[k], &pr)) {
            ok = 0;
            break;
        }
        nsg_point *w = malloc(sizeof *w * (size_t)scenes[k].n_waypoints);
        nsg_detection *d = malloc(sizeof *d * (size_t)(scenes[k].n_detections + 1));
        nsg_radar *r = malloc(sizeof *r * (size_t)(scenes[k].n_radar + 1));
        owned[3 * k] = w;
        owned[3 * k + 1] = d;
        owned[3 * k + 2] = r;
        if (w == NULL || d == NULL || r == NULL) {
            ok = 0;
            break;
        }
        memcpy(w, scenes[k].waypoints, sizeof *w * (size_t)scenes[k].n_waypoints);
        memcpy(d, scenes[k].detections, sizeof *d * (size_t)scenes[k].n_detections);
        memcpy(r, scenes[k].radar, sizeof *r * (size_t)scenes[k].n_radar);
        scenes[k].waypoints = w;
        scenes[k].detections = d;
        scenes[k].radar = r;
    }
    if (ok) {
        long total = (long)steps->number;
        double checksum = 0.0;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        for (long i = 0; i < total; i++) {
            nsg_state st;
            nsg_decision dec;
            memset(&st, 0, sizeof st);
            nsg_guard_step(&ps->values, &scenes[(size_t)i % n], &st, scratch, &dec);
            checksum += dec.u;
        }
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double seconds = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        put_id(id);
        printf(",\"steps\":%ld,\"seconds\":", total);
        put_number(seconds);
        fputs(",\"checksum\":", stdout);
        put_number(checksum);
        fputs("}\n", stdout);
    } else {
        reply_error(id, "bench: a scene could not be read");
    }
    for (size_t i = 0; owned != NULL && i < 3 * n; i++)
        free(owned[i]);
    free(owned);
    free(scenes);
}

int main(void)
{
    char *line = NULL;
    size_t cap = 0;
    ssize_t len;
    char *arena_mem = NULL;
    size_t arena_cap = 0;
    while ((len = getline(&line, &cap, stdin)) > 0) {
        size_t need = 64 * (size_t)len + 4096;
        if (need > arena_cap) {
            free(arena_mem);
            arena_mem = malloc(need);
            arena_cap = need;
            if (arena_mem == NULL) {
                fputs("{\"id\":null,\"error\":\"out of memory\"}\n", stdout);
                return 1;
            }
        }
        nsg_arena arena = {arena_mem, 0, arena_cap};
        char err[160];
        nsg_json *req = nsg_json_parse(line, (size_t)len, &arena, err, sizeof err);
        const nsg_json *id = req ? nsg_json_get(req, "id") : NULL;
        const nsg_json *op = req ? nsg_json_get(req, "op") : NULL;
        if (req == NULL) {
            reply_error(NULL, err);
        } else if (op == NULL || op->type != NSG_JSTRING) {
            reply_error(id, "request without op");
        } else if (strcmp(op->text, "hello") == 0) {
            put_id(id);
            fputs(",\"protocol\":\"" PROTOCOL "\",\"name\":\"nsguard-ref C guard\",\"bounds\":true,\"ops\":[\"params\",\"step\",\"formula\",\"bench\",\"bye\"]}\n", stdout);
        } else if (strcmp(op->text, "params") == 0) {
            op_params(req, id);
        } else if (strcmp(op->text, "step") == 0) {
            op_step(req, id);
        } else if (strcmp(op->text, "formula") == 0) {
            op_formula(req, id);
        } else if (strcmp(op->text, "bench") == 0) {
            op_bench(req, id);
        } else if (strcmp(op->text, "bye") == 0) {
            put_id(id);
            fputs(",\"ok\":true}\n", stdout);
            fflush(stdout);
            break;
        } else {
            put_id(id);
            fputs(",\"unsupported\":true}\n", stdout);
        }
        fflush(stdout);
    }
    free(line);
    free(arena_mem);
    return 0;
}

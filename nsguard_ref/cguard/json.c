/* A small JSON reader for the conformance protocol; see json.h. */
#include "json.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct {
    const char *start, *p, *end;
    nsg_arena *arena;
    char *err;
    size_t errlen;
    int depth;
} parser;

static void *alloc(parser *ps, size_t n)
{
    size_t aligned = (n + 15u) & ~(size_t)15u;
    nsg_arena *a = ps->arena;
    if (a->used + aligned > a->size)
        return NULL; /* the driver sizes the arena from the line length: a bound, never reached */
    void *out = a->mem + a->used;
    a->used += aligned;
    return out;
}

static nsg_json *fail(parser *ps, const char *what)
{
    if (ps->err[0] == '\0')
        snprintf(ps->err, ps->errlen, "%s at offset %ld", what, (long)(ps->p - ps->start));
    return NULL;
}

static void skip_ws(parser *ps)
{
    while (ps->p < ps->end && (*ps->p == ' ' || *ps->p == '\t' || *ps->p == '\n' || *ps->p == '\r'))
        ps->p++;
}

static int literal(parser *ps, const char *word)
{
    size_t n = strlen(word);
    if ((size_t)(ps->end - ps->p) >= n && memcmp(ps->p, word, n) == 0) {
        ps->p += n;
        return 1;
    }
    return 0;
}

static nsg_json *node(parser *ps, nsg_jtype type)
{
    nsg_json *v = alloc(ps, sizeof *v);
    if (v == NULL)
        return fail(ps, "out of memory");
    memset(v, 0, sizeof *v);
    v->type = type;
    return v;
}

static int hex4(const char *s, unsigned *out)
{
    unsigned v = 0;
    for (int i = 0; i < 4; i++) {
        char c = s[i];
        v <<= 4;
        if (c >= '0' && c <= '9')
            v |= (unsigned)(c - '0');
        else if (c >= 'a' && c <= 'f')
            v |= (unsigned)(c - 'a' + 10);
        else if (c >= 'A' && c <= 'F')
            v |= (unsigned)(c - 'A' + 10);
        else
            return 0;
    }
    *out = v;
    return 1;
}

static char *utf8(char *o, unsigned cp)
{
    if (cp < 0x80) {
        *o++ = (char)cp;
    } else if (cp < 0x800) {
        *o++ = (char)(0xC0 | (cp >> 6));
        *o++ = (char)(0x80 | (cp & 0x3F));
    } else if (cp < 0x10000) {
        *o++ = (char)(0xE0 | (cp >> 12));
        *o++ = (char)(0x80 | ((cp >> 6) & 0x3F));
        *o++ = (char)(0x80 | (cp & 0x3F));
    } else {
        *o++ = (char)(0xF0 | (cp >> 18));
        *o++ = (char)(0x80 | ((cp >> 12) & 0x3F));
        *o++ = (char)(0x80 | ((cp >> 6) & 0x3F));
        *o++ = (char)(0x80 | (cp & 0x3F));
    }
    return o;
}

static const char *string(parser *ps)
{
    /* at the opening quote; the decoded text is never longer than the source */
    const char *start = ++ps->p;
    const char *q = start;
    while (q < ps->end && *q != '"') {
        if (*q == '\\')
            q++;
        q++;
    }
    if (q >= ps->end) {
        fail(ps, "unterminated string");
        return NULL;
    }
    char *out = alloc(ps, (size_t)(q - start) + 1);
    if (out == NULL) {
        fail(ps, "out of memory");
        return NULL;
    }
    char *o = out;
    while (ps->p < q) {
        char c = *ps->p++;
        if ((unsigned char)c < 0x20) {
            fail(ps, "control character in string");
            return NULL;
        }
        if (c != '\\') {
            *o++ = c;
            continue;
        }
        char e = *ps->p++;
        switch (e) {
        case '"': *o++ = '"'; break;
        case '\\': *o++ = '\\'; break;
        case '/': *o++ = '/'; break;
        case 'b': *o++ = '\b'; break;
        case 'f': *o++ = '\f'; break;
        case 'n': *o++ = '\n'; break;
        case 'r': *o++ = '\r'; break;
        case 't': *o++ = '\t'; break;
        case 'u': {
            unsigned cp, lo;
            if (q - ps->p < 4 || !hex4(ps->p, &cp)) {
                fail(ps, "bad \\u escape");
                return NULL;
            }
            ps->p += 4;
            if (cp >= 0xD800 && cp < 0xDC00 && q - ps->p >= 6 && ps->p[0] == '\\' && ps->p[1] == 'u' &&
                hex4(ps->p + 2, &lo) && lo >= 0xDC00 && lo < 0xE000) {
                cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
                ps->p += 6;
            }
            o = utf8(o, cp);
            break;
        }
        default:
            fail(ps, "bad escape");
            return NULL;
        }
    }
    *o = '\0';
    ps->p = q + 1;
    return out;
}

static nsg_json *value(parser *ps);

static nsg_json *number(parser *ps)
{
    const char *s = ps->p;
    if (literal(ps, "NaN")) {
        nsg_json *v = node(ps, NSG_JNUMBER);
        if (v)
            v->number = NAN;
        return v;
    }
    if (literal(ps, "Infinity") || literal(ps, "-Infinity")) {
        nsg_json *v = node(ps, NSG_JNUMBER);
        if (v)
            v->number = (*s == '-') ? -INFINITY : INFINITY;
        return v;
    }
    const char *p = s;
    int integral = 1;
    if (p < ps->end && *p == '-')
        p++;
    if (p >= ps->end || !(*p >= '0' && *p <= '9'))
        return fail(ps, "bad number");
    if (*p == '0')
        p++;
    else
        while (p < ps->end && *p >= '0' && *p <= '9')
            p++;
    if (p < ps->end && *p == '.') {
        integral = 0;
        p++;
        if (p >= ps->end || !(*p >= '0' && *p <= '9'))
            return fail(ps, "bad number");
        while (p < ps->end && *p >= '0' && *p <= '9')
            p++;
    }
    if (p < ps->end && (*p == 'e' || *p == 'E')) {
        integral = 0;
        p++;
        if (p < ps->end && (*p == '+' || *p == '-'))
            p++;
        if (p >= ps->end || !(*p >= '0' && *p <= '9'))
            return fail(ps, "bad number");
        while (p < ps->end && *p >= '0' && *p <= '9')
            p++;
    }
    char buf[512];
    size_t n = (size_t)(p - s);
    if (n >= sizeof buf)
        return fail(ps, "number too long");
    memcpy(buf, s, n);
    buf[n] = '\0';
    nsg_json *v = node(ps, NSG_JNUMBER);
    if (v == NULL)
        return NULL;
    v->number = strtod(buf, NULL);
    v->integral = integral;
    ps->p = p;
    return v;
}

static nsg_json *container(parser *ps, int object)
{
    nsg_json *v = node(ps, object ? NSG_JOBJECT : NSG_JARRAY);
    if (v == NULL)
        return NULL;
    if (++ps->depth > 64)
        return fail(ps, "nesting too deep");
    ps->p++;
    nsg_json **tail = &v->child;
    skip_ws(ps);
    if (ps->p < ps->end && *ps->p == (object ? '}' : ']')) {
        ps->p++;
        ps->depth--;
        return v;
    }
    for (;;) {
        const char *key = NULL;
        skip_ws(ps);
        if (object) {
            if (ps->p >= ps->end || *ps->p != '"')
                return fail(ps, "expected a member name");
            key = string(ps);
            if (key == NULL)
                return NULL;
            for (const nsg_json *m = v->child; m; m = m->next)
                if (strcmp(m->key, key) == 0)
                    return fail(ps, "duplicate member name");
            skip_ws(ps);
            if (ps->p >= ps->end || *ps->p != ':')
                return fail(ps, "expected ':'");
            ps->p++;
        }
        nsg_json *item = value(ps);
        if (item == NULL)
            return NULL;
        item->key = key;
        *tail = item;
        tail = &item->next;
        v->count++;
        skip_ws(ps);
        if (ps->p < ps->end && *ps->p == ',') {
            ps->p++;
            continue;
        }
        if (ps->p < ps->end && *ps->p == (object ? '}' : ']')) {
            ps->p++;
            ps->depth--;
            return v;
        }
        return fail(ps, object ? "expected ',' or '}'" : "expected ',' or ']'");
    }
}

static nsg_json *value(parser *ps)
{
    skip_ws(ps);
    if (ps->p >= ps->end)
        return fail(ps, "unexpected end of input");
    switch (*ps->p) {
    case '{': return container(ps, 1);
    case '[': return container(ps, 0);
    case '"': {
        nsg_json *v = node(ps, NSG_JSTRING);
        if (v == NULL)
            return NULL;
        v->text = string(ps);
        return v->text ? v : NULL;
    }
    case 't':
    case 'f': {
        int truth = *ps->p == 't';
        if (!literal(ps, truth ? "true" : "false"))
            return fail(ps, "bad literal");
        nsg_json *v = node(ps, NSG_JBOOL);
        if (v)
            v->boolean = truth;
        return v;
    }
    case 'n':
        if (!literal(ps, "null"))
            return fail(ps, "bad literal");
        return node(ps, NSG_JNULL);
    default:
        return number(ps);
    }
}

nsg_json *nsg_json_parse(const char *text, size_t len, nsg_arena *arena, char *err, size_t errlen)
{
    parser ps = {text, text, text + len, arena, err, errlen, 0};
    err[0] = '\0';
    nsg_json *v = value(&ps);
    if (v == NULL)
        return NULL;
    skip_ws(&ps);
    if (ps.p != ps.end)
        return fail(&ps, "trailing characters");
    return v;
}

const nsg_json *nsg_json_get(const nsg_json *obj, const char *key)
{
    if (obj == NULL || obj->type != NSG_JOBJECT)
        return NULL;
    for (const nsg_json *m = obj->child; m; m = m->next)
        if (strcmp(m->key, key) == 0)
            return m;
    return NULL;
}

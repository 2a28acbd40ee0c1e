/* A small JSON reader for the conformance protocol (one request per line).
 *
 * Parses one JSON text into a tree held in a caller-owned arena. Besides RFC 8259 it accepts the
 * tokens NaN, Infinity and -Infinity (as Python's json module writes them), so a scene with a
 * non-finite value reaches the guard's validation instead of failing as malformed text. Numbers
 * are converted with strtod, which is correctly rounded on the C libraries this runs on, so the
 * shortest-repr floats the reference writes read back bit for bit. */
#ifndef NSG_JSON_H
#define NSG_JSON_H

#include <stddef.h>

typedef enum { NSG_JNULL, NSG_JBOOL, NSG_JNUMBER, NSG_JSTRING, NSG_JARRAY, NSG_JOBJECT } nsg_jtype;

typedef struct nsg_json nsg_json;
struct nsg_json {
    nsg_jtype type;
    int boolean;      /* NSG_JBOOL */
    double number;    /* NSG_JNUMBER */
    int integral;     /* NSG_JNUMBER written without fraction or exponent */
    const char *text; /* NSG_JSTRING (NUL-terminated, UTF-8) */
    const char *key;  /* member name when this value is an object member */
    nsg_json *child;  /* first element / member */
    nsg_json *next;   /* next sibling */
    size_t count;     /* number of elements / members */
};

typedef struct {
    char *mem;
    size_t used, size;
} nsg_arena;

/* Parse `text` (length `len`) into `arena`; NULL on error with a message in `err` (size `errlen`). */
nsg_json *nsg_json_parse(const char *text, size_t len, nsg_arena *arena, char *err, size_t errlen);

/* The member `key` of an object, or NULL. */
const nsg_json *nsg_json_get(const nsg_json *obj, const char *key);

#endif

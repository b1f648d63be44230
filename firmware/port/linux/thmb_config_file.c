/*
 * thmb_config_file.c - the `[monitor]` TOML-subset reader (contract in thmb_config_file.h).
 *
 * Linux port: stdio and strtod are fine here (the no-double rule is the core's).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_config_file.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_ARRAY 16U
#define MAX_TOKEN 128U
#define MAX_KEY 64U

typedef enum { F_F32, F_U32, F_U16, F_U8, F_MODE, F_BOOL } ftype_t;

typedef struct {
    const char *name;
    ftype_t type;
    size_t offset;
    size_t count; /* 1 for scalars, THMB_NJ or THMB_NP for arrays */
} field_t;

#define FIELD(n, t, c) {#n, t, offsetof(thmb_config_t, n), c}
static const field_t fields[] = {
    FIELD(dt_s, F_F32, 1U),
    FIELD(kp, F_F32, THMB_NJ),
    FIELD(kd, F_F32, THMB_NJ),
    FIELD(p_est, F_F32, THMB_NP),
    FIELD(dp, F_F32, THMB_NP),
    FIELD(enc_res_rad, F_F32, THMB_NJ),
    FIELD(tach_noise, F_F32, THMB_NJ),
    FIELD(tau_margin, F_F32, THMB_NJ),
    FIELD(jerk_bound, F_F32, THMB_NJ),
    FIELD(q_limit, F_F32, THMB_NJ),
    FIELD(qd_limit, F_F32, THMB_NJ),
    FIELD(qdd_limit, F_F32, THMB_NJ),
    FIELD(fixed_pos, F_F32, THMB_NJ),
    FIELD(fixed_vel, F_F32, THMB_NJ),
    FIELD(tau_margin_acc, F_F32, THMB_NJ),
    FIELD(tau_margin_vel2, F_F32, THMB_NJ),

    FIELD(budget_cycles, F_U32, 1U),
    FIELD(window_steps, F_U16, 1U),
    FIELD(mode, F_MODE, 1U),
    FIELD(persist_k, F_U8, 1U),
    FIELD(persist_n, F_U8, 1U),
    FIELD(substitution, F_BOOL, 1U),
};
#define NFIELDS (sizeof(fields) / sizeof(fields[0]))

typedef enum { V_NONE, V_INT, V_FLOAT, V_BOOL, V_STRING, V_ARRAY, V_OTHER } vkind_t;

typedef struct {
    vkind_t kind;
    double f[MAX_ARRAY];   /* numbers (as double) */
    long long i[MAX_ARRAY]; /* integers, when is_int */
    bool is_int[MAX_ARRAY];
    size_t n;              /* array length (1 for scalars) */
    bool b;
    char s[MAX_TOKEN];
    bool array_ok;         /* an array of numbers only, at most MAX_ARRAY long */
} value_t;

typedef struct {
    const char *t;
    size_t len, pos;
    int line;
    char *err;
    size_t errlen;
    int err_line;
} parser_t;

static int cfg_fail(parser_t *p, const char *fmt, ...)
{
    if (p->err_line == 0) {
        va_list ap;
        va_start(ap, fmt);
        if ((p->err != NULL) && (p->errlen > 0U)) {
            (void)vsnprintf(p->err, p->errlen, fmt, ap);
        }
        va_end(ap);
        p->err_line = (p->line > 0) ? p->line : -1;
    }
    return -1;
}

static int peek(const parser_t *p)
{
    return (p->pos < p->len) ? (int)(unsigned char)p->t[p->pos] : -1;
}

static int peek_at(const parser_t *p, size_t k)
{
    return ((p->pos + k) < p->len) ? (int)(unsigned char)p->t[p->pos + k] : -1;
}

static void adv(parser_t *p)
{
    if (p->pos < p->len) {
        if (p->t[p->pos] == '\n') {
            p->line++;
        }
        p->pos++;
    }
}

static bool starts(const parser_t *p, const char *s)
{
    const size_t n = strlen(s);
    return ((p->pos + n) <= p->len) && (memcmp(&p->t[p->pos], s, n) == 0);
}

static void skip_ws(parser_t *p)
{
    while ((peek(p) == ' ') || (peek(p) == '\t') || (peek(p) == '\r')) {
        adv(p);
    }
}

static void skip_comment(parser_t *p)
{
    if (peek(p) == '#') {
        while ((peek(p) != -1) && (peek(p) != '\n')) {
            adv(p);
        }
    }
}

/* Whitespace, newlines and comments (inside arrays). */
static void skip_all(parser_t *p)
{
    for (;;) {
        skip_ws(p);
        skip_comment(p);
        if (peek(p) == '\n') {
            adv(p);
        } else {
            break;
        }
    }
}

/* Requires the end of the line (after optional whitespace and comment). */
static int end_of_line(parser_t *p)
{
    skip_ws(p);
    skip_comment(p);
    if (peek(p) == '\n') {
        adv(p);
    } else if (peek(p) != -1) {
        return cfg_fail(p, "unexpected text after the value");
    } else {
        /* end of file */
    }
    return 0;
}

static int parse_value(parser_t *p, value_t *v, int depth);

/* A string; its text (first MAX_TOKEN-1 bytes) goes to v->s. */
static int parse_string(parser_t *p, value_t *v)
{
    size_t k = 0U;
    v->kind = V_STRING;
    if (starts(p, "\"\"\"") || starts(p, "'''")) {
        const char *close = (peek(p) == '"') ? "\"\"\"" : "'''";
        adv(p); adv(p); adv(p);
        while (!starts(p, close)) {
            if (peek(p) == -1) {
                return cfg_fail(p, "unterminated multi-line string");
            }
            if ((close[0] == '"') && (peek(p) == '\\')) {
                adv(p);
            }
            adv(p);
        }
        adv(p); adv(p); adv(p);
        v->s[0] = '\0';
        return 0;
    }
    const int q = peek(p);
    adv(p);
    while (peek(p) != q) {
        int c = peek(p);
        if ((c == -1) || (c == '\n')) {
            return cfg_fail(p, "unterminated string");
        }
        if ((q == '"') && (c == '\\')) {
            adv(p);
            c = peek(p);
            c = (c == 'n') ? '\n' : (c == 't') ? '\t' : c;
        }
        if (k < (MAX_TOKEN - 1U)) {
            v->s[k++] = (char)c;
        }
        adv(p);
    }
    adv(p);
    v->s[k] = '\0';
    return 0;
}

/* A bare token: number, boolean, date, inf/nan. */
static int parse_bare(parser_t *p, value_t *v)
{
    char tok[MAX_TOKEN];
    size_t k = 0U;
    for (;;) {
        const int c = peek(p);
        if ((c == -1) || (c == ' ') || (c == '\t') || (c == '\r') || (c == '\n') || (c == ',') || (c == ']') ||
            (c == '}') || (c == '#')) {
            break;
        }
        if (k >= (MAX_TOKEN - 1U)) {
            return cfg_fail(p, "value too long");
        }
        if (c != '_') {
            tok[k++] = (char)c;
        }
        adv(p);
    }
    tok[k] = '\0';
    if (k == 0U) {
        return cfg_fail(p, "missing value");
    }
    v->n = 1U;
    if (strcmp(tok, "true") == 0 || strcmp(tok, "false") == 0) {
        v->kind = V_BOOL;
        v->b = tok[0] == 't';
        return 0;
    }
    const char *s = tok;
    const bool sign = (s[0] == '+') || (s[0] == '-');
    const char *body = sign ? &s[1] : s;
    if ((strcmp(body, "inf") == 0) || (strcmp(body, "nan") == 0)) {
        v->kind = V_FLOAT;
        v->f[0] = (strcmp(body, "inf") == 0) ? ((s[0] == '-') ? -HUGE_VAL : HUGE_VAL) : (double)NAN;
        v->is_int[0] = false;
        return 0;
    }
    char *end = NULL;
    errno = 0;
    const bool hex = (body[0] == '0') && ((body[1] == 'x') || (body[1] == 'o') || (body[1] == 'b'));
    if (hex) {
        const int base = (body[1] == 'x') ? 16 : (body[1] == 'o') ? 8 : 2;
        if (sign) {
            return cfg_fail(p, "a sign is not allowed on '%s'", tok);
        }
        const unsigned long long u = strtoull(&body[2], &end, base);
        if ((errno != 0) || (end == &body[2]) || (*end != '\0') || (u > (unsigned long long)LLONG_MAX)) {
            return cfg_fail(p, "bad integer '%s'", tok);
        }
        v->kind = V_INT;
        v->i[0] = (long long)u;
        v->f[0] = (double)u;
        v->is_int[0] = true;
        return 0;
    }
    if (strpbrk(body, ".eE") == NULL) {
        const long long i = strtoll(s, &end, 10);
        if ((errno == 0) && (end != s) && (*end == '\0')) {
            v->kind = V_INT;
            v->i[0] = i;
            v->f[0] = (double)i;
            v->is_int[0] = true;
            return 0;
        }
        if ((errno == ERANGE) && (*end == '\0')) {
            return cfg_fail(p, "integer '%s' out of range", tok);
        }
    } else {
        const double d = strtod(s, &end);
        if ((end != s) && (*end == '\0')) {
            v->kind = V_FLOAT;
            v->f[0] = d;
            v->is_int[0] = false;
            return 0;
        }
    }
    v->kind = V_OTHER; /* a date/time or something this reader does not interpret */
    return 0;
}

static int parse_array(parser_t *p, value_t *v, int depth)
{
    v->kind = V_ARRAY;
    v->n = 0U;
    v->array_ok = true;
    adv(p); /* [ */
    for (;;) {
        skip_all(p);
        if (peek(p) == ']') {
            adv(p);
            return 0;
        }
        if (peek(p) == -1) {
            return cfg_fail(p, "unterminated array");
        }
        value_t e;
        memset(&e, 0, sizeof(e));
        if (parse_value(p, &e, depth + 1) != 0) {
            return -1;
        }
        if (((e.kind == V_INT) || (e.kind == V_FLOAT)) && (v->n < MAX_ARRAY)) {
            v->f[v->n] = e.f[0];
            v->i[v->n] = e.i[0];
            v->is_int[v->n] = e.is_int[0];
        } else {
            v->array_ok = false;
        }
        v->n++;
        skip_all(p);
        if (peek(p) == ',') {
            adv(p);
        } else if (peek(p) == -1) {
            return cfg_fail(p, "unterminated array");
        } else if (peek(p) != ']') {
            return cfg_fail(p, "expected ',' or ']' in array");
        } else {
            /* closing bracket next */
        }
    }
}

static int parse_inline_table(parser_t *p, int depth)
{
    adv(p); /* { */
    for (;;) {
        skip_ws(p);
        if (peek(p) == '}') {
            adv(p);
            return 0;
        }
        while ((peek(p) != -1) && (peek(p) != '=') && (peek(p) != '\n') && (peek(p) != '}')) {
            adv(p);
        }
        if (peek(p) != '=') {
            return cfg_fail(p, "bad inline table");
        }
        adv(p);
        skip_ws(p);
        value_t e;
        memset(&e, 0, sizeof(e));
        if (parse_value(p, &e, depth + 1) != 0) {
            return -1;
        }
        skip_ws(p);
        if (peek(p) == ',') {
            adv(p);
        } else if (peek(p) != '}') {
            return cfg_fail(p, "expected ',' or '}' in inline table");
        } else {
            /* closing brace next */
        }
    }
}

static int parse_value(parser_t *p, value_t *v, int depth)
{
    if (depth > 8) {
        return cfg_fail(p, "values nested too deeply");
    }
    const int c = peek(p);
    int r = 0;
    if ((c == '"') || (c == '\'')) {
        r = parse_string(p, v);
    } else if (c == '[') {
        r = parse_array(p, v, depth);
    } else if (c == '{') {
        v->kind = V_OTHER;
        r = parse_inline_table(p, depth);
    } else {
        r = parse_bare(p, v);
    }
    return r;
}

static int read_key(parser_t *p, char key[MAX_KEY])
{
    size_t k = 0U;
    for (;;) {
        const int c = peek(p);
        if ((c == -1) || (c == '=') || (c == ' ') || (c == '\t') || (c == '\n') || (c == '#')) {
            break;
        }
        if ((c == '"') || (c == '\'')) { /* quoted key (part) */
            adv(p);
            while ((peek(p) != c) && (peek(p) != -1) && (peek(p) != '\n')) {
                if (k < (MAX_KEY - 1U)) {
                    key[k++] = (char)peek(p);
                }
                adv(p);
            }
            adv(p);
            continue;
        }
        if (k < (MAX_KEY - 1U)) {
            key[k++] = (char)c;
        }
        adv(p);
    }
    key[k] = '\0';
    return (k == 0U) ? cfg_fail(p, "missing key") : 0;
}

static const field_t *find_field(const char *key)
{
    const field_t *f = NULL;
    for (size_t k = 0U; k < NFIELDS; k++) {
        if (strcmp(fields[k].name, key) == 0) {
            f = &fields[k];
        }
    }
    return f;
}

static int assign_int(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    long long lim = 0;
    switch (f->type) {
    case F_U32: lim = 4294967295LL; break;
    case F_U16: lim = 65535LL; break;
    case F_U8: lim = 255LL; break;
    case F_MODE: lim = 255LL; break;
    case F_F32: lim = 0; break;
    case F_BOOL: lim = 0; break;
    default: lim = 0; break;
    }
    if ((v->kind != V_INT) || (v->i[0] < 0) || (v->i[0] > lim)) {
        return cfg_fail(p, "key '%s': expected an integer in 0..%lld", f->name, lim);
    }
    unsigned char *base = (unsigned char *)cfg + f->offset;
    if (f->type == F_U32) {
        const uint32_t x = (uint32_t)v->i[0];
        memcpy(base, &x, sizeof(x));
    } else if (f->type == F_U16) {
        const uint16_t x = (uint16_t)v->i[0];
        memcpy(base, &x, sizeof(x));
    } else {
        const uint8_t x = (uint8_t)v->i[0];
        memcpy(base, &x, sizeof(x));
    }
    return 0;
}

static int assign(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    unsigned char *base = (unsigned char *)cfg + f->offset;
    int r = 0;
    switch (f->type) {
    case F_F32:
        if ((v->kind == V_INT) || (v->kind == V_FLOAT)) {
            const float x = (float)v->f[0]; /* double -> float: what ctypes c_float does */
            for (size_t k = 0U; k < f->count; k++) {
                memcpy(base + k * sizeof(float), &x, sizeof(float));
            }
        } else if ((v->kind == V_ARRAY) && v->array_ok && (f->count > 1U)) {
            if (v->n != f->count) {
                r = cfg_fail(p, "key '%s': expected %zu values, got %zu", f->name, f->count, v->n);
            } else {
                for (size_t k = 0U; k < f->count; k++) {
                    const float x = (float)v->f[k];
                    memcpy(base + k * sizeof(float), &x, sizeof(float));
                }
            }
        } else {
            r = cfg_fail(p, "key '%s': expected %s", f->name, (f->count > 1U) ? "a number or an array of numbers" : "a number");
        }
        break;
    case F_MODE:
        if (v->kind == V_STRING) {
            uint8_t m = 0U;
            if (strcmp(v->s, "box") == 0) {
                m = (uint8_t)THMB_BOUND_BOX;
            } else if (strcmp(v->s, "paper-l2") == 0) {
                m = (uint8_t)THMB_BOUND_PAPER_L2;
            } else if (strcmp(v->s, "fixed") == 0) {
                m = (uint8_t)THMB_BOUND_FIXED;
            } else {
                return cfg_fail(p, "key 'mode': unknown mode \"%s\" (box, paper-l2, fixed)", v->s);
            }
            memcpy(base, &m, sizeof(m));
        } else {
            r = assign_int(p, f, v, cfg);
        }
        break;
    case F_BOOL:
        if (v->kind != V_BOOL) {
            r = cfg_fail(p, "key '%s': expected true or false", f->name);
        } else {
            const bool b = v->b;
            memcpy(base, &b, sizeof(b));
        }
        break;
    case F_U32:
    case F_U16:
    case F_U8:
        r = assign_int(p, f, v, cfg);
        break;
    default:
        r = cfg_fail(p, "internal: bad field type");
        break;
    }
    return r;
}

static size_t type_size(ftype_t t)
{
    size_t n = 0U;
    switch (t) {
    case F_F32: n = sizeof(float); break;
    case F_U32: n = sizeof(uint32_t); break;
    case F_U16: n = sizeof(uint16_t); break;
    case F_U8: n = sizeof(uint8_t); break;
    case F_MODE: n = sizeof(uint8_t); break;
    case F_BOOL: n = sizeof(bool); break;
    default: n = 0U; break;
    }
    return n;
}

int thmb_config_table_check(char *err, size_t errlen)
{
    size_t end = 0U;
    for (size_t k = 0U; k < NFIELDS; k++) {
        const field_t *f = &fields[k];
        /* in struct order, and no gap a field could hide in (only padding: less than 4 bytes) */
        if ((f->offset < end) || ((f->offset - end) >= sizeof(float))) {
            (void)snprintf(err, errlen, "field table out of date at '%s' (offset %zu, previous end %zu)", f->name,
                           f->offset, end);
            return -1;
        }
        end = f->offset + (f->count * type_size(f->type));
    }
    if ((sizeof(thmb_config_t) - end) >= sizeof(float)) {
        (void)snprintf(err, errlen, "field table out of date: it ends at %zu of %zu bytes", end, sizeof(thmb_config_t));
        return -1;
    }
    return 0;
}

int thmb_config_parse(const char *text, size_t len, thmb_config_t *cfg, char *err, size_t errlen)
{
    parser_t p = {text, len, 0U, 1, err, errlen, 0};
    bool seen[NFIELDS];
    bool has_monitor = false;
    bool in_monitor = true; /* until a table header: top level */
    memset(seen, 0, sizeof(seen));
    if ((err != NULL) && (errlen > 0U)) {
        err[0] = '\0';
    }
    if ((text == NULL) || (cfg == NULL)) {
        (void)cfg_fail(&p, "no text or config");
        return -1;
    }
    /* Does a [monitor] table exist? (a cheap scan; headers are at line starts) */
    for (size_t i = 0U; i + 9U <= len; i++) {
        if (((i == 0U) || (text[i - 1U] == '\n')) && (memcmp(&text[i], "[monitor]", 9U) == 0)) {
            has_monitor = true;
        }
    }
    in_monitor = !has_monitor;
    while ((p.pos < p.len) && (p.err_line == 0)) {
        skip_ws(&p);
        skip_comment(&p);
        const int c = peek(&p);
        if (c == '\n') {
            adv(&p);
            continue;
        }
        if (c == -1) {
            break;
        }
        if (c == '[') {
            const bool array_table = peek_at(&p, 1U) == '[';
            char name[MAX_KEY];
            size_t k = 0U;
            adv(&p);
            if (array_table) {
                adv(&p);
            }
            skip_ws(&p);
            while ((peek(&p) != ']') && (peek(&p) != -1) && (peek(&p) != '\n')) {
                if (k < (MAX_KEY - 1U)) {
                    name[k++] = (char)peek(&p);
                }
                adv(&p);
            }
            while ((k > 0U) && ((name[k - 1U] == ' ') || (name[k - 1U] == '\t'))) {
                k--;
            }
            name[k] = '\0';
            if (peek(&p) != ']') {
                (void)cfg_fail(&p, "bad table header");
                break;
            }
            adv(&p);
            if (array_table) {
                if (peek(&p) != ']') {
                    (void)cfg_fail(&p, "bad table header");
                    break;
                }
                adv(&p);
            }
            in_monitor = !array_table && (strcmp(name, "monitor") == 0);
            (void)end_of_line(&p);
            continue;
        }
        char key[MAX_KEY];
        if (read_key(&p, key) != 0) {
            break;
        }
        skip_ws(&p);
        if (peek(&p) != '=') {
            (void)cfg_fail(&p, "expected '=' after key '%s'", key);
            break;
        }
        adv(&p);
        skip_ws(&p);
        const int line = p.line;
        value_t v;
        memset(&v, 0, sizeof(v));
        if (parse_value(&p, &v, 0) != 0) {
            break;
        }
        if (in_monitor) {
            const field_t *f = find_field(key);
            p.line = line; /* report the key's line */
            if (f == NULL) {
                (void)cfg_fail(&p, "unknown key '%s' in [monitor]", key);
                break;
            }
            const size_t idx = (size_t)(f - fields);
            if (seen[idx]) {
                (void)cfg_fail(&p, "key '%s' given twice", key);
                break;
            }
            seen[idx] = true;
            if (assign(&p, f, &v, cfg) != 0) {
                break;
            }
        }
        (void)end_of_line(&p);
    }
    return p.err_line;
}

int thmb_config_load(const char *path, thmb_config_t *cfg, char *err, size_t errlen)
{
    static char buf[THMB_CONFIG_FILE_MAX + 1U];
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        if ((err != NULL) && (errlen > 0U)) {
            (void)snprintf(err, errlen, "cannot open: %s", strerror(errno));
        }
        return -1;
    }
    const size_t n = fread(buf, 1U, sizeof(buf), f);
    const bool bad = ferror(f) != 0;
    (void)fclose(f);
    if (bad || (n > THMB_CONFIG_FILE_MAX)) {
        if ((err != NULL) && (errlen > 0U)) {
            (void)snprintf(err, errlen, bad ? "read error" : "file larger than %u bytes", THMB_CONFIG_FILE_MAX);
        }
        return -1;
    }
    buf[n] = '\0';
    return thmb_config_parse(buf, n, cfg, err, errlen);
}

/*
 * thmb_config_file.c - the `[monitor]` TOML-subset reader (contract in thmb_config_file.h).
 *
 * Linux port: stdio and strtod are fine here (the no-double rule is the core's).
 *
 * Structure: a line loop (thmb_config_parse) reads table headers and `key = value` lines; a value is read by
 * an iterative walker (parse_value) that keeps the open arrays and inline tables on a fixed stack of
 * MAX_DEPTH + 1 entries, so no input can make the reader recurse or use unbounded stack. Every function
 * below either returns 0 / a found index, or fails through cfg_fail(), which records the first error and
 * its line; after an error the parser only unwinds. Cost: O(len) time; about 1.5 KiB of stack whatever the
 * input (gcc -O2 -fstack-usage: thmb_config_parse 1312 B with everything inlined, cfg_fail 224 B).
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

/* Numbers kept of an array value (longer ones are read, and rejected by assign): 16, or the longest field's
 * THMB_NP parameters for a robot with more. */
#if THMB_NP > 16
#define MAX_ARRAY ((size_t)THMB_NP)
#else
#define MAX_ARRAY 16U
#endif
#define MAX_TOKEN 128U /* longest bare value; first bytes of a string kept */
#define MAX_KEY 64U   /* key and table names: first MAX_KEY - 1 bytes kept */
#define MAX_DEPTH 8U  /* deepest value: the top-level value is depth 0, an element of it depth 1, ... */

typedef enum { F_F32, F_U32, F_U16, F_U8, F_MODE, F_BOOL } ftype_t;

typedef struct {
    const char *name;
    ftype_t type;
    size_t offset;
    size_t count; /* 1 for scalars, THMB_NJ or THMB_NP for arrays */
} field_t;

/* thmb_config_t's fields in struct order (thmb_config_table_check() verifies the order and coverage). */
static const field_t fields[] = {
    {"dt_s", F_F32, offsetof(thmb_config_t, dt_s), 1U},
    {"kp", F_F32, offsetof(thmb_config_t, kp), THMB_NJ},
    {"kd", F_F32, offsetof(thmb_config_t, kd), THMB_NJ},
    {"p_est", F_F32, offsetof(thmb_config_t, p_est), THMB_NP},
    {"dp", F_F32, offsetof(thmb_config_t, dp), THMB_NP},
    {"enc_res_rad", F_F32, offsetof(thmb_config_t, enc_res_rad), THMB_NJ},
    {"tach_noise", F_F32, offsetof(thmb_config_t, tach_noise), THMB_NJ},
    {"tau_margin", F_F32, offsetof(thmb_config_t, tau_margin), THMB_NJ},
    {"jerk_bound", F_F32, offsetof(thmb_config_t, jerk_bound), THMB_NJ},
    {"q_limit", F_F32, offsetof(thmb_config_t, q_limit), THMB_NJ},
    {"qd_limit", F_F32, offsetof(thmb_config_t, qd_limit), THMB_NJ},
    {"qdd_limit", F_F32, offsetof(thmb_config_t, qdd_limit), THMB_NJ},
    {"fixed_pos", F_F32, offsetof(thmb_config_t, fixed_pos), THMB_NJ},
    {"fixed_vel", F_F32, offsetof(thmb_config_t, fixed_vel), THMB_NJ},
    {"tau_margin_acc", F_F32, offsetof(thmb_config_t, tau_margin_acc), THMB_NJ},
    {"tau_margin_vel2", F_F32, offsetof(thmb_config_t, tau_margin_vel2), THMB_NJ},
    {"dp_rel", F_F32, offsetof(thmb_config_t, dp_rel), THMB_NP},
    {"payload_min_kg", F_F32, offsetof(thmb_config_t, payload_min_kg), 1U},
    {"payload_max_kg", F_F32, offsetof(thmb_config_t, payload_max_kg), 1U},
    {"payload_point", F_F32, offsetof(thmb_config_t, payload_point), 3U},
    {"payload_com", F_F32, offsetof(thmb_config_t, payload_com), 3U},

    {"budget_cycles", F_U32, offsetof(thmb_config_t, budget_cycles), 1U},
    {"window_steps", F_U16, offsetof(thmb_config_t, window_steps), 1U},
    {"mode", F_MODE, offsetof(thmb_config_t, mode), 1U},
    {"persist_k", F_U8, offsetof(thmb_config_t, persist_k), 1U},
    {"persist_n", F_U8, offsetof(thmb_config_t, persist_n), 1U},
    {"substitution", F_BOOL, offsetof(thmb_config_t, substitution), 1U},
    {"qdd_max", F_F32, offsetof(thmb_config_t, qdd_max), THMB_NJ},
    {"gap_max", F_U16, offsetof(thmb_config_t, gap_max), 1U},
    {"pending_max", F_U16, offsetof(thmb_config_t, pending_max), 1U},
    {"curv_steps", F_U16, offsetof(thmb_config_t, curv_steps), 1U},
};
#define NFIELDS (sizeof(fields) / sizeof(fields[0]))

typedef enum { V_NONE, V_INT, V_FLOAT, V_BOOL, V_STRING, V_ARRAY, V_OTHER } vkind_t;

typedef struct {
    vkind_t kind;
    double f[MAX_ARRAY];    /* numbers (as double) */
    long long i[MAX_ARRAY]; /* integers, when is_int */
    bool is_int[MAX_ARRAY];
    size_t n;               /* array length (1 for scalars) */
    bool b;
    char s[MAX_TOKEN];
    bool array_ok;          /* an array of numbers only, at most MAX_ARRAY long */
} value_t;

typedef struct {
    const char *t;
    size_t len;
    size_t pos;
    int line;
    char *err;
    size_t errlen;
    int err_line;
} parser_t;

/* ---- errors and characters ---------------------------------------------------------------------------- */

/* Records the first error (message and the current line) and returns -1; later errors are ignored. The
 * attribute makes gcc and clang check every call's arguments against its format (-Wformat, -Werror). */
static int cfg_fail(parser_t *p, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static int cfg_fail(parser_t *p, const char *fmt, ...)
{
    if (p->err_line == 0) {
        va_list ap;
        va_start(ap, fmt);
        if ((p->err != NULL) && (p->errlen > 0U)) {
            /* the message is cut to errlen by design (the contract: a one-line message in err[0..errlen-1]) */
            (void)vsnprintf(p->err, p->errlen, fmt, ap);
            /* a value quoted from the file may hold control characters ("\n" decoded): the message stays one line */
            for (size_t i = 0U; (i < p->errlen) && (p->err[i] != '\0'); i++) {
                const unsigned char c = (unsigned char)p->err[i];
                if ((c < 0x20U) || (c == 0x7FU)) {
                    p->err[i] = '?';
                }
            }
        }
        va_end(ap);
        p->err_line = (p->line > 0) ? p->line : -1;
    }
    return -1;
}

static bool at_end(const parser_t *p)
{
    return p->pos >= p->len;
}

/* The next character; '\0' at the end of the text (use at_end() or is() to tell a NUL byte from the end). */
static char peek(const parser_t *p)
{
    char c = '\0';
    if (!at_end(p)) {
        c = p->t[p->pos];
    }
    return c;
}

/* true when the next character exists and is c. */
static bool is(const parser_t *p, char c)
{
    return (!at_end(p)) && (p->t[p->pos] == c);
}

static void adv(parser_t *p)
{
    if (!at_end(p)) {
        if (p->t[p->pos] == '\n') {
            p->line++;
        }
        p->pos++;
    }
}

static void adv_n(parser_t *p, size_t n)
{
    for (size_t k = 0U; k < n; k++) {
        adv(p);
    }
}

/* true when the NUL-terminated s is found in t[0..len-1] at pos. */
static bool text_at(const char *t, size_t len, size_t pos, const char *s)
{
    bool match = true;
    size_t k = 0U;
    while (match && (s[k] != '\0')) {
        match = ((pos + k) < len) && (t[pos + k] == s[k]);
        k++;
    }
    return match;
}

static bool starts(const parser_t *p, const char *s)
{
    return text_at(p->t, p->len, p->pos, s);
}

static bool is_blank(char c)
{
    return (c == ' ') || (c == '\t') || (c == '\r');
}

static void skip_ws(parser_t *p)
{
    while ((!at_end(p)) && is_blank(peek(p))) {
        adv(p);
    }
}

static void skip_comment(parser_t *p)
{
    if (is(p, '#')) {
        while ((!at_end(p)) && (!is(p, '\n'))) {
            adv(p);
        }
    }
}

/* Whitespace, newlines and comments (inside arrays). */
static void skip_all(parser_t *p)
{
    bool more = true;
    while (more) {
        skip_ws(p);
        skip_comment(p);
        more = is(p, '\n');
        if (more) {
            adv(p);
        }
    }
}

/* Requires the end of the line (after optional whitespace and comment). */
static int end_of_line(parser_t *p)
{
    int r = 0;
    skip_ws(p);
    skip_comment(p);
    if (is(p, '\n')) {
        adv(p);
    } else if (!at_end(p)) {
        r = cfg_fail(p, "unexpected text after the value");
    } else {
        /* end of file */
    }
    return r;
}

/* ---- scalars ------------------------------------------------------------------------------------------- */

/* A multi-line string (opened by three quotes at the current position): skipped, v->s is empty. */
static int parse_multiline_string(parser_t *p, value_t *v)
{
    const bool basic = is(p, '"');
    const char *close = basic ? "\"\"\"" : "'''";
    int r = 0;
    adv_n(p, 3U);
    while ((r == 0) && (!starts(p, close))) {
        if (at_end(p)) {
            r = cfg_fail(p, "unterminated multi-line string");
        } else {
            if (basic && is(p, '\\')) {
                adv(p);
            }
            adv(p);
        }
    }
    if (r == 0) {
        adv_n(p, 3U);
        v->kind = V_STRING;
        v->s[0] = '\0';
    }
    return r;
}

/* The character a backslash escape stands for (\n, \t; any other character stands for itself). */
static char unescape(char c)
{
    char out = c;
    if (c == 'n') {
        out = '\n';
    } else if (c == 't') {
        out = '\t';
    } else {
        /* \" \\ and the rest: the character itself */
    }
    return out;
}

/* A one-line string; its text (first MAX_TOKEN-1 bytes, escapes of basic strings applied) goes to v->s. */
static int parse_line_string(parser_t *p, value_t *v)
{
    const char q = peek(p);
    size_t k = 0U;
    int r = 0;
    adv(p);
    while ((r == 0) && (!is(p, q))) {
        char c = peek(p);
        if (at_end(p) || (c == '\n')) {
            r = cfg_fail(p, "unterminated string");
        } else {
            if ((q == '"') && (c == '\\')) {
                adv(p);
                c = unescape(peek(p));
            }
            if (k < (MAX_TOKEN - 1U)) {
                v->s[k] = c;
                k++;
            }
            adv(p);
        }
    }
    if (r == 0) {
        adv(p);
        v->kind = V_STRING;
        v->s[k] = '\0';
    }
    return r;
}

/* A string of any of the four TOML kinds (the current character is a quote). */
static int parse_string(parser_t *p, value_t *v)
{
    v->kind = V_STRING;
    return (starts(p, "\"\"\"") || starts(p, "'''")) ? parse_multiline_string(p, v) : parse_line_string(p, v);
}

static bool ends_bare(char c)
{
    return is_blank(c) || (c == '\n') || (c == ',') || (c == ']') || (c == '}') || (c == '#');
}

/* Copies a bare token (underscores dropped) into tok[MAX_TOKEN]. */
static int read_bare(parser_t *p, char tok[MAX_TOKEN])
{
    size_t k = 0U;
    int r = 0;
    while ((r == 0) && (!at_end(p)) && (!ends_bare(peek(p)))) {
        const char c = peek(p);
        if (k >= (MAX_TOKEN - 1U)) {
            r = cfg_fail(p, "value too long");
        } else {
            if (c != '_') {
                tok[k] = c;
                k++;
            }
            adv(p);
        }
    }
    tok[k] = '\0';
    if ((r == 0) && (k == 0U)) {
        r = cfg_fail(p, "missing value");
    }
    return r;
}

static void set_int(value_t *v, long long i)
{
    v->kind = V_INT;
    v->i[0] = i;
    v->f[0] = (double)i;
    v->is_int[0] = true;
}

static void set_float(value_t *v, double d)
{
    v->kind = V_FLOAT;
    v->f[0] = d;
    v->is_int[0] = false;
}

static bool is_special(const char *body)
{
    return (strcmp(body, "inf") == 0) || (strcmp(body, "nan") == 0);
}

/* inf / nan with an optional sign (body: the token after its sign, is_special(body)). */
static void set_special(const char *tok, const char *body, value_t *v)
{
    if (strcmp(body, "inf") == 0) {
        set_float(v, (tok[0] == '-') ? -HUGE_VAL : HUGE_VAL);
    } else {
        set_float(v, (double)NAN); /* TOML: the sign of a NaN carries no meaning */
    }
}

/* 0x.., 0o.., 0b.. (body: the token after its sign, which must be absent). */
static int parse_prefixed(parser_t *p, const char *tok, const char *body, bool sign, value_t *v)
{
    int base = 2;
    if (body[1] == 'x') {
        base = 16;
    } else if (body[1] == 'o') {
        base = 8;
    } else {
        /* 'b' */
    }
    if (sign) {
        return cfg_fail(p, "a sign is not allowed on '%s'", tok);
    }
    char *end = NULL;
    errno = 0;
    const unsigned long long u = strtoull(&body[2], &end, base);
    if (errno != 0) {
        return cfg_fail(p, "bad integer '%s'", tok); /* ERANGE: more than 64 bits */
    }
    if ((end == &body[2]) || (*end != '\0') || (u > (unsigned long long)LLONG_MAX)) {
        return cfg_fail(p, "bad integer '%s'", tok);
    }
    set_int(v, (long long)u);
    return 0;
}

/* A decimal integer; not one (a date, a time, ...): V_OTHER. */
static int parse_decimal(parser_t *p, const char *tok, value_t *v)
{
    char *end = NULL;
    errno = 0;
    const long long i = strtoll(tok, &end, 10);
    const bool range_error = errno == ERANGE;
    const bool whole = (end != tok) && (*end == '\0');
    int r = 0;
    if (whole && (!range_error)) {
        set_int(v, i);
    } else if (range_error && (*end == '\0')) {
        r = cfg_fail(p, "integer '%s' out of range", tok);
    } else {
        v->kind = V_OTHER; /* a date/time or something this reader does not interpret */
    }
    return r;
}

/* A decimal floating-point number; not one: V_OTHER. */
static void parse_decimal_float(const char *tok, value_t *v)
{
    char *end = NULL;
    errno = 0;
    const double d = strtod(tok, &end);
    if (errno != 0) {
        /* ERANGE (the only error C99 7.20.1.3 gives strtod): overflow yields +-HUGE_VAL (inf), underflow a
         * subnormal or 0. Both are kept: it is what Python's float() makes of the same text, so the harness
         * and this reader configure the same monitor, and thmb_init() judges the value. */
    }
    if ((end != tok) && (*end == '\0')) {
        set_float(v, d);
    } else {
        v->kind = V_OTHER;
    }
}

/* A bare token: number, boolean, date, inf/nan. */
static int parse_bare(parser_t *p, value_t *v)
{
    char tok[MAX_TOKEN];
    if (read_bare(p, tok) != 0) {
        return -1;
    }
    v->n = 1U;
    if ((strcmp(tok, "true") == 0) || (strcmp(tok, "false") == 0)) {
        v->kind = V_BOOL;
        v->b = tok[0] == 't';
        return 0;
    }
    const bool sign = (tok[0] == '+') || (tok[0] == '-');
    const char *body = sign ? &tok[1] : tok;
    int r = 0;
    if (is_special(body)) {
        set_special(tok, body, v);
    } else if ((body[0] == '0') && ((body[1] == 'x') || (body[1] == 'o') || (body[1] == 'b'))) {
        r = parse_prefixed(p, tok, body, sign, v);
    } else if (strpbrk(body, ".eE") == NULL) {
        r = parse_decimal(p, tok, v);
    } else {
        parse_decimal_float(tok, v);
    }
    return r;
}

/* ---- values: an iterative walk over nested arrays and inline tables ------------------------------------ */

typedef enum { NEST_ARRAY, NEST_TABLE } nest_t;

typedef enum {
    W_VALUE,      /* a value starts at the current position */
    W_AFTER,      /* a value has just ended: continue its container, or finish */
    W_ARRAY_NEXT, /* in an array: an element or the closing ']' comes next */
    W_TABLE_NEXT, /* in an inline table: a `key =` or the closing '}' comes next */
    W_FINISHED
} wstate_t;

typedef struct {
    nest_t open[MAX_DEPTH + 1U]; /* the containers around the current position, outermost first */
    size_t depth;                /* how many of them are open: the depth of a value starting here */
    wstate_t state;
    value_t item;                /* the last nested value that ended, as its container sees it */
} walker_t;

/* An element of the top-level array: numbers are kept (the first MAX_ARRAY), anything else spoils it. */
static void record_element(value_t *v, const value_t *e)
{
    if (((e->kind == V_INT) || (e->kind == V_FLOAT)) && (v->n < MAX_ARRAY)) {
        v->f[v->n] = e->f[0];
        v->i[v->n] = e->i[0];
        v->is_int[v->n] = e->is_int[0];
    } else {
        v->array_ok = false;
    }
    v->n++;
}

/* '[' or '{' at the current position: opens a container (w->depth <= MAX_DEPTH, checked by the caller). */
static void open_container(parser_t *p, walker_t *w, value_t *v, nest_t kind)
{
    if ((w->depth == 0U) && (kind == NEST_ARRAY)) {
        v->kind = V_ARRAY; /* the top-level value is this array: its elements are recorded */
        v->n = 0U;
        v->array_ok = true;
    } else if (w->depth == 0U) {
        v->kind = V_OTHER; /* an inline table is read and checked, never assigned */
    } else {
        /* a nested container: its parent sees it as one element (close_container) */
    }
    w->open[w->depth] = kind;
    w->depth++;
    w->state = (kind == NEST_ARRAY) ? W_ARRAY_NEXT : W_TABLE_NEXT;
    adv(p);
}

/* ']' or '}' at the current position: closes the innermost container, which is a value that has ended. */
static void close_container(parser_t *p, walker_t *w)
{
    w->depth--;
    (void)memset(&w->item, 0, sizeof(w->item));
    w->item.kind = (w->open[w->depth] == NEST_ARRAY) ? V_ARRAY : V_OTHER;
    w->state = W_AFTER;
    adv(p);
}

static int walk_value(parser_t *p, walker_t *w, value_t *v)
{
    if (w->depth > MAX_DEPTH) {
        return cfg_fail(p, "values nested too deeply");
    }
    int r = 0;
    if (is(p, '[')) {
        open_container(p, w, v, NEST_ARRAY);
    } else if (is(p, '{')) {
        open_container(p, w, v, NEST_TABLE);
    } else {
        value_t *dst = v;
        if (w->depth > 0U) {
            (void)memset(&w->item, 0, sizeof(w->item));
            dst = &w->item;
        }
        r = (is(p, '"') || is(p, '\'')) ? parse_string(p, dst) : parse_bare(p, dst);
        w->state = W_AFTER;
    }
    return r;
}

static int walk_array_next(parser_t *p, walker_t *w)
{
    int r = 0;
    skip_all(p);
    if (is(p, ']')) {
        close_container(p, w);
    } else if (at_end(p)) {
        r = cfg_fail(p, "unterminated array");
    } else {
        w->state = W_VALUE;
    }
    return r;
}

static int walk_table_next(parser_t *p, walker_t *w)
{
    int r = 0;
    skip_ws(p);
    if (is(p, '}')) {
        close_container(p, w);
    } else {
        while ((!at_end(p)) && (!is(p, '=')) && (!is(p, '\n')) && (!is(p, '}'))) {
            adv(p);
        }
        if (is(p, '=')) {
            adv(p);
            skip_ws(p);
            w->state = W_VALUE;
        } else {
            r = cfg_fail(p, "bad inline table");
        }
    }
    return r;
}

static int walk_after(parser_t *p, walker_t *w, value_t *v)
{
    int r = 0;
    if (w->depth == 0U) {
        w->state = W_FINISHED;
    } else if (w->open[w->depth - 1U] == NEST_ARRAY) {
        if (w->depth == 1U) {
            record_element(v, &w->item);
        }
        skip_all(p);
        if (is(p, ',')) {
            adv(p);
        } else if (at_end(p)) {
            r = cfg_fail(p, "unterminated array");
        } else if (!is(p, ']')) {
            r = cfg_fail(p, "expected ',' or ']' in array");
        } else {
            /* closing bracket next */
        }
        w->state = W_ARRAY_NEXT;
    } else {
        skip_ws(p);
        if (is(p, ',')) {
            adv(p);
        } else if (!is(p, '}')) {
            r = cfg_fail(p, "expected ',' or '}' in inline table");
        } else {
            /* closing brace next */
        }
        w->state = W_TABLE_NEXT;
    }
    return r;
}

static int walk_step(parser_t *p, walker_t *w, value_t *v)
{
    int r = 0;
    switch (w->state) {
    case W_VALUE:
        r = walk_value(p, w, v);
        break;
    case W_AFTER:
        r = walk_after(p, w, v);
        break;
    case W_ARRAY_NEXT:
        r = walk_array_next(p, w);
        break;
    case W_TABLE_NEXT:
        r = walk_table_next(p, w);
        break;
    case W_FINISHED:
    default:
        w->state = W_FINISHED;
        break;
    }
    return r;
}

/* One value of any kind into *v (zeroed by the caller). Nested values are read and checked but only the
 * numbers directly inside a top-level array are kept. A value deeper than MAX_DEPTH is an error. Every step
 * consumes input or moves to a state that does, so the walk ends after O(len) steps. */
static int parse_value(parser_t *p, value_t *v)
{
    walker_t w;
    (void)memset(&w, 0, sizeof(w));
    w.state = W_VALUE;
    int r = 0;
    while ((r == 0) && (w.state != W_FINISHED)) {
        r = walk_step(p, &w, v);
    }
    return r;
}

/* ---- keys, fields, assignment ---------------------------------------------------------------------------- */

static bool ends_key(char c)
{
    return (c == '=') || (c == ' ') || (c == '\t') || (c == '\n') || (c == '#');
}

/* Appends c to key[0..k-1] if there is room (longer keys are cut); returns the new length. */
static size_t key_put(char key[MAX_KEY], size_t k, char c)
{
    size_t n = k;
    if (n < (MAX_KEY - 1U)) {
        key[n] = c;
        n++;
    }
    return n;
}

/* A quoted key part (the current character is its quote), appended to key[0..*k-1]; a quote that the line (or
 * the text) ends before closing is an error on the key's line. */
static int read_quoted_key(parser_t *p, char key[MAX_KEY], size_t *k)
{
    const char q = peek(p);
    size_t n = *k;
    int r = 0;
    adv(p);
    while ((!at_end(p)) && (!is(p, q)) && (!is(p, '\n'))) {
        n = key_put(key, n, peek(p));
        adv(p);
    }
    *k = n;
    if (is(p, q)) {
        adv(p);
    } else {
        r = cfg_fail(p, "unterminated quoted key");
    }
    return r;
}

static int read_key(parser_t *p, char key[MAX_KEY])
{
    size_t k = 0U;
    int r = 0;
    while ((r == 0) && (!at_end(p)) && (!ends_key(peek(p)))) {
        if (is(p, '"') || is(p, '\'')) {
            r = read_quoted_key(p, key, &k);
        } else {
            k = key_put(key, k, peek(p));
            adv(p);
        }
    }
    key[k] = '\0';
    if ((r == 0) && (k == 0U)) {
        r = cfg_fail(p, "missing key");
    }
    return r;
}

/* The index of the field named key, NFIELDS if there is none. */
static size_t find_field(const char *key)
{
    size_t found = NFIELDS;
    for (size_t k = 0U; k < NFIELDS; k++) {
        if (strcmp(fields[k].name, key) == 0) {
            found = k;
        }
    }
    return found;
}

/* Writes n bytes of an object representation into *cfg at byte offset `offset` (C99 6.2.6.1p4: any object
 * is an array of unsigned char). The field table gives offsets, so each field is written through its bytes. */
static void store(thmb_config_t *cfg, size_t offset, const unsigned char *src, size_t n)
{
    unsigned char *bytes = (unsigned char *)cfg;
    (void)memcpy(&bytes[offset], src, n);
}

static void store_f32(thmb_config_t *cfg, const field_t *f, size_t k, double x)
{
    const float y = (float)x; /* double -> float: what ctypes c_float does */
    store(cfg, f->offset + (k * sizeof(float)), (const unsigned char *)&y, sizeof(y));
}

static long long int_limit(ftype_t t)
{
    long long lim = 0LL;
    switch (t) {
    case F_U32:
        lim = 4294967295LL;
        break;
    case F_U16:
        lim = 65535LL;
        break;
    case F_U8:
    case F_MODE:
        lim = 255LL;
        break;
    case F_F32:
    case F_BOOL:
    default:
        lim = 0LL;
        break;
    }
    return lim;
}

static int assign_int(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    const long long lim = int_limit(f->type);
    if ((v->kind != V_INT) || (v->i[0] < 0) || (v->i[0] > lim)) {
        return cfg_fail(p, "key '%s': expected an integer in 0..%lld", f->name, lim);
    }
    if (f->type == F_U32) {
        const uint32_t x = (uint32_t)v->i[0];
        store(cfg, f->offset, (const unsigned char *)&x, sizeof(x));
    } else if (f->type == F_U16) {
        const uint16_t x = (uint16_t)v->i[0];
        store(cfg, f->offset, (const unsigned char *)&x, sizeof(x));
    } else {
        const uint8_t x = (uint8_t)v->i[0];
        store(cfg, f->offset, (const unsigned char *)&x, sizeof(x));
    }
    return 0;
}

static int assign_f32(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    int r = 0;
    if ((v->kind == V_INT) || (v->kind == V_FLOAT)) {
        for (size_t k = 0U; k < f->count; k++) {
            store_f32(cfg, f, k, v->f[0]); /* a scalar sets every element */
        }
    } else if ((v->kind == V_ARRAY) && v->array_ok && (f->count > 1U)) {
        if (v->n != f->count) {
            r = cfg_fail(p, "key '%s': expected %zu values, got %zu", f->name, f->count, v->n);
        } else {
            for (size_t k = 0U; k < f->count; k++) {
                store_f32(cfg, f, k, v->f[k]);
            }
        }
    } else {
        r = cfg_fail(p, "key '%s': expected %s", f->name,
                     (f->count > 1U) ? "a number or an array of numbers" : "a number");
    }
    return r;
}

static int assign_mode(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    if (v->kind != V_STRING) {
        return assign_int(p, f, v, cfg);
    }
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
    store(cfg, f->offset, &m, sizeof(m));
    return 0;
}

static int assign_bool(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    int r = 0;
    if (v->kind != V_BOOL) {
        r = cfg_fail(p, "key '%s': expected true or false", f->name);
    } else {
        const bool b = v->b;
        store(cfg, f->offset, (const unsigned char *)&b, sizeof(b));
    }
    return r;
}

static int assign(parser_t *p, const field_t *f, const value_t *v, thmb_config_t *cfg)
{
    int r = 0;
    switch (f->type) {
    case F_F32:
        r = assign_f32(p, f, v, cfg);
        break;
    case F_MODE:
        r = assign_mode(p, f, v, cfg);
        break;
    case F_BOOL:
        r = assign_bool(p, f, v, cfg);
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
    case F_F32:
        n = sizeof(float);
        break;
    case F_U32:
        n = sizeof(uint32_t);
        break;
    case F_U16:
        n = sizeof(uint16_t);
        break;
    case F_BOOL:
        n = sizeof(bool);
        break;
    case F_U8:
    case F_MODE:
    default:
        n = sizeof(uint8_t);
        break;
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

/* ---- lines ----------------------------------------------------------------------------------------------- */

typedef struct {
    bool seen[NFIELDS]; /* fields given so far */
    bool in_monitor;    /* the current table is read */
} doc_t;

/* Does the text have a `[monitor]` header? (a cheap scan; headers are at line starts) */
static bool has_monitor_table(const char *text, size_t len)
{
    bool found = false;
    for (size_t i = 0U; (i < len) && (!found); i++) {
        const bool line_start = (i == 0U) || (text[i - 1U] == '\n');
        found = line_start && text_at(text, len, i, "[monitor]");
    }
    return found;
}

/* `[name]` or `[[name]]` (the current character is '['): selects the table that is read. */
static int parse_header(parser_t *p, doc_t *d)
{
    const bool array_table = starts(p, "[[");
    char name[MAX_KEY];
    size_t k = 0U;
    adv_n(p, array_table ? 2U : 1U);
    skip_ws(p);
    while ((!at_end(p)) && (!is(p, ']')) && (!is(p, '\n'))) {
        k = key_put(name, k, peek(p));
        adv(p);
    }
    while ((k > 0U) && ((name[k - 1U] == ' ') || (name[k - 1U] == '\t'))) {
        k--;
    }
    name[k] = '\0';
    if (!is(p, ']')) {
        return cfg_fail(p, "bad table header");
    }
    adv(p);
    if (array_table) {
        if (!is(p, ']')) {
            return cfg_fail(p, "bad table header");
        }
        adv(p);
    }
    d->in_monitor = (!array_table) && (strcmp(name, "monitor") == 0);
    return end_of_line(p);
}

/* A key of [monitor] with its value: the field is looked up, checked for repetition and assigned. Errors
 * name the key's line (the value may span lines). */
static int apply_key(parser_t *p, doc_t *d, const char *key, const value_t *v, thmb_config_t *cfg, int key_line)
{
    const int line = p->line;
    const size_t idx = find_field(key);
    int r = 0;
    p->line = key_line;
    if (idx >= NFIELDS) {
        r = cfg_fail(p, "unknown key '%s' in [monitor]", key);
    } else if (d->seen[idx]) {
        r = cfg_fail(p, "key '%s' given twice", key);
    } else {
        d->seen[idx] = true;
        r = assign(p, &fields[idx], v, cfg);
    }
    p->line = line;
    return r;
}

/* `key = value` (the current character starts the key). */
static int parse_key_value(parser_t *p, doc_t *d, thmb_config_t *cfg)
{
    char key[MAX_KEY];
    if (read_key(p, key) != 0) {
        return -1;
    }
    skip_ws(p);
    if (!is(p, '=')) {
        return cfg_fail(p, "expected '=' after key '%s'", key);
    }
    adv(p);
    skip_ws(p);
    const int key_line = p->line;
    value_t v;
    (void)memset(&v, 0, sizeof(v));
    if (parse_value(p, &v) != 0) {
        return -1;
    }
    int r = 0;
    if (d->in_monitor) {
        r = apply_key(p, d, key, &v, cfg, key_line);
    }
    return (r != 0) ? r : end_of_line(p);
}

/* One line: blank, comment, table header or key/value. */
static int parse_line(parser_t *p, doc_t *d, thmb_config_t *cfg)
{
    int r = 0;
    skip_ws(p);
    skip_comment(p);
    if (is(p, '\n')) {
        adv(p);
    } else if (at_end(p)) {
        /* the last line had no newline */
    } else if (is(p, '[')) {
        r = parse_header(p, d);
    } else {
        r = parse_key_value(p, d, cfg);
    }
    return r;
}

/* MISRA-DEVIATION(Rule 8.7): thmb_config_parse() is public API (thmb_config_file.h): the unit tests parse text
 * with it; that the daemon itself only reaches it through thmb_config_load() does not make it private. */
/* cppcheck-suppress misra-c2012-8.7 */
int thmb_config_parse(const char *text, size_t len, thmb_config_t *cfg, char *err, size_t errlen)
{
    parser_t p = {text, len, 0U, 1, err, errlen, 0};
    if ((err != NULL) && (errlen > 0U)) {
        err[0] = '\0';
    }
    if ((text == NULL) || (cfg == NULL)) {
        return cfg_fail(&p, "no text or config");
    }
    doc_t d;
    (void)memset(&d, 0, sizeof(d));
    d.in_monitor = !has_monitor_table(text, len); /* until a table header: top level */
    int r = 0;
    while ((r == 0) && (!at_end(&p))) {
        r = parse_line(&p, &d, cfg);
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
    (void)fclose(f); /* opened for reading: everything is in buf already, a close error loses nothing */
    if (bad || (n > THMB_CONFIG_FILE_MAX)) {
        if ((err != NULL) && (errlen > 0U)) {
            (void)snprintf(err, errlen, bad ? "read error" : "file larger than %u bytes", THMB_CONFIG_FILE_MAX);
        }
        return -1;
    }
    buf[n] = '\0';
    return thmb_config_parse(buf, n, cfg, err, errlen);
}

/* ---- refusal messages ------------------------------------------------------------------------------------ */

/* "parameter ZZ1R", "parameter MX3" or "the payload mass" for a report's param. */
static void param_label(int j, char *buf, size_t n)
{
    if ((j >= 0) && (j < THMB_NP)) {
        (void)snprintf(buf, n, "parameter %s", thmb_model_param_name(j));
    } else if ((j >= THMB_NP) && (j < THMB_NPX)) {
        (void)snprintf(buf, n, "parameter %s", thmb_model_xparam_name(j - THMB_NP));
    } else {
        (void)snprintf(buf, n, "the payload mass");
    }
}

int thmb_cfg_report_format(const thmb_cfg_report_t *rep, char *buf, size_t n)
{
    if ((rep == NULL) || (buf == NULL) || (n == 0U)) {
        return -1;
    }
    const char *key = ((rep->key != NULL) && (rep->key[0] != '\0')) ? rep->key : "config";
    char what[48];
    param_label(rep->param, what, sizeof(what));
    int w = 0;
    switch (rep->reason) {
    case (uint8_t)THMB_WHY_NONE:
        w = snprintf(buf, n, "monitor: accepted");
        break;
    case (uint8_t)THMB_WHY_EPS:
        w = snprintf(buf, n, "monitor.%s: box too wide at joint %d: eps %.3g >= %.3g at q = [%.3g, %.3g, %.3g] "
                     "(largest share: %s)", key, rep->joint + 1, (double)rep->value, (double)rep->limit,
                     (double)rep->q[0], (double)rep->q[1], (double)rep->q[2], what);
        break;
    case (uint8_t)THMB_WHY_EST:
        w = snprintf(buf, n, "monitor.p_est: the estimated inertia matrix is not provably positive definite "
                     "(Gershgorin lower bound %.3g kg*m^2 in row %d)", (double)rep->value, rep->joint + 1);
        break;
    case (uint8_t)THMB_WHY_VALUE:
        if (rep->index >= 0) {
            w = snprintf(buf, n, "monitor.%s[%d]: %.6g is out of range (limit %.6g; %s)", key, (int)rep->index,
                         (double)rep->value, (double)rep->limit, thmb_status_name((int)rep->status));
        } else {
            w = snprintf(buf, n, "monitor.%s: %.6g is out of range (limit %.6g; %s)", key, (double)rep->value,
                         (double)rep->limit, thmb_status_name((int)rep->status));
        }
        break;
    default:
        w = snprintf(buf, n, "monitor.%s: rejected (%s)", key, thmb_status_name((int)rep->status));
        break;
    }
    return (w < 0) ? -1 : 0;
}

/*
 * fuzz_config_file.c - libFuzzer harness: thmb-monitor's `[monitor]` TOML reader (firmware/port/linux/
 * thmb_config_file.c), from the bytes of a file to thmb_config_t and thmb_init(), as thmb-monitor --config does
 * (thmb_config_default() first). Seeds: the shipped scenario files and the [monitor] tables the host writes for
 * them (test/fuzz/make_seeds.py); dictionary: test/fuzz/toml.dict.
 *
 * Properties, on every input (the whole input is the file):
 *   C1  no crash and no sanitizer report; the reader never reads outside the text (an exact-size heap copy,
 *       not NUL-terminated).
 *   C2  the result is 0 (accepted) or an error naming a line inside the file: 1 <= line <= (newlines + 1), i.e.
 *       a line of the text or the end of the text.
 *   C3  an error comes with a one-line, non-empty message; an error about a key ("unknown key 'k'", "key 'k'
 *       ...") names the line the key is written on (a bare key, on a line without quotes: it appears there).
 *   C4  the reader is a function of the bytes: a second parse gives the same result, message and configuration.
 *   C5  an accepted file gives a configuration that thmb_init_report() takes or refuses with a THMB_ERR_CFG_* code
 *       (the field kind, thmb_status_name()); a configuration that breaks a plain rule of thmb.h (NaN/Inf float,
 *       dt_s outside its range, a gain or a limit <= 0, an unknown mode, a bad persistence, a window outside its
 *       range, an uncertainty field outside its range) is never taken: nothing passes silently. A refusal's
 *       report has the same status and a reason, and thmb_cfg_report_format() makes it one line,
 *       "monitor.<key>...", whose key is one the file can set (one of the keys C6 writes).
 *   C6  an accepted configuration, written back as a [monitor] table (every field; floats with 9 significant
 *       digits, inf/nan as TOML spells them), reads back to the same configuration, bit for bit (NaN as NaN).
 *
 * thmb_init() is a pure function of the configuration, so its result is remembered for the last FZ_MEMO
 * distinct accepted configurations (a fuzzer revisits the same ones constantly; each thmb_init() costs about
 * 10 ms under ASan + UBSan).
 */
#define FZ_HARNESS "fuzz_config_file"
#include "fuzz_monitor.h"

#include <ctype.h>
#include <stdarg.h>

#include "thmb_config_file.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define CHECK(cond) FZ_CHECK(cond)

#define ERR_LEN 256U
#define FZ_MEMO 4096U
#define OUT_MAX 8192U

/* ---- thmb_init() memo ------------------------------------------------------------------------------------- */

typedef struct {
    bool used;
    thmb_config_t cfg;
    thmb_status_t st;
    thmb_cfg_report_t rep;
} memo_t;

static uint32_t cfg_hash(const thmb_config_t *c)
{
    const uint8_t *b = (const uint8_t *)c;
    uint32_t h = 2166136261U; /* FNV-1a */
    for (size_t i = 0U; i < sizeof *c; i++) {
        h = (h ^ b[i]) * 16777619U;
    }
    return h;
}

static thmb_status_t init_memo(const thmb_config_t *c, bool *fresh, thmb_cfg_report_t *rep)
{
    static memo_t memo[FZ_MEMO];
    static thmb_t mon;
    memo_t *m = &memo[cfg_hash(c) % FZ_MEMO];
    *fresh = !(m->used && (memcmp(&m->cfg, c, sizeof *c) == 0));
    if (*fresh) {
        m->used = true;
        m->cfg = *c;
        m->st = thmb_init_report(&mon, c, &m->rep);
    }
    *rep = m->rep;
    return m->st;
}

/* ---- the writer of C6 ------------------------------------------------------------------------------------- */

typedef struct {
    char s[OUT_MAX];
    size_t n;
} out_t;

static void put(out_t *o, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void put(out_t *o, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    const int k = vsnprintf(&o->s[o->n], OUT_MAX - o->n, fmt, ap);
    va_end(ap);
    CHECK((k >= 0) && ((size_t)k < OUT_MAX - o->n));
    o->n += (size_t)k;
}

static void put_float(out_t *o, float f)
{
    if (isnan(f)) {
        put(o, "nan");
    } else if (isinf(f)) {
        put(o, f > 0.0f ? "inf" : "-inf");
    } else {
        char b[48];
        (void)snprintf(b, sizeof b, "%.9g", (double)f);
        /* a float literal, so that -0 stays -0.0 (TOML's integer -0 is 0) */
        put(o, "%s%s", b, (strpbrk(b, ".e") == NULL) ? ".0" : "");
    }
}

static void put_floats(out_t *o, const char *name, const float *v, size_t n)
{
    put(o, "%s = [", name);
    for (size_t k = 0U; k < n; k++) {
        put(o, "%s", (k > 0U) ? ", " : "");
        put_float(o, v[k]);
    }
    put(o, "]\n");
}

#define PUT_ARR(o, c, f) put_floats((o), #f, (c)->f, sizeof((c)->f) / sizeof((c)->f[0]))

static void write_config(const thmb_config_t *c, out_t *o)
{
    o->n = 0U;
    put(o, "# C6 round trip\n[monitor]\ndt_s = ");
    put_float(o, c->dt_s);
    put(o, "\n");
    PUT_ARR(o, c, kp);
    PUT_ARR(o, c, kd);
    PUT_ARR(o, c, p_est);
    PUT_ARR(o, c, dp);
    PUT_ARR(o, c, enc_res_rad);
    PUT_ARR(o, c, tach_noise);
    PUT_ARR(o, c, tau_margin);
    PUT_ARR(o, c, jerk_bound);
    PUT_ARR(o, c, q_limit);
    PUT_ARR(o, c, qd_limit);
    PUT_ARR(o, c, qdd_limit);
    PUT_ARR(o, c, fixed_pos);
    PUT_ARR(o, c, fixed_vel);
    PUT_ARR(o, c, tau_margin_acc);
    PUT_ARR(o, c, tau_margin_vel2);
    PUT_ARR(o, c, dp_rel);
    put(o, "payload_min_kg = ");
    put_float(o, c->payload_min_kg);
    put(o, "\npayload_max_kg = ");
    put_float(o, c->payload_max_kg);
    put(o, "\n");
    PUT_ARR(o, c, payload_point);
    PUT_ARR(o, c, payload_com);
    put(o, "budget_cycles = %u\nwindow_steps = %u\nmode = %u\npersist_k = %u\npersist_n = %u\nsubstitution = %s\n",
        (unsigned)c->budget_cycles, (unsigned)c->window_steps, (unsigned)c->mode, (unsigned)c->persist_k,
        (unsigned)c->persist_n, c->substitution ? "true" : "false");
    PUT_ARR(o, c, qdd_max);
    put(o, "gap_max = %u\npending_max = %u\ncurv_steps = %u\n", (unsigned)c->gap_max, (unsigned)c->pending_max,
        (unsigned)c->curv_steps);
}

/* n floats bit for bit (any NaN equals any NaN). */
static bool same_floats(const float *fa, const float *fb, size_t n)
{
    for (size_t k = 0U; k < n; k++) {
        if (!((isnan(fa[k]) && isnan(fb[k])) || (memcmp(&fa[k], &fb[k], sizeof(float)) == 0))) {
            return false;
        }
    }
    return true;
}

/* Same configuration: every float bit for bit (any NaN equals any NaN), the integers equal. */
static bool same_config(const thmb_config_t *a, const thmb_config_t *b)
{
    const size_t nf = offsetof(thmb_config_t, budget_cycles) / sizeof(float);
    if (!same_floats(&a->dt_s, &b->dt_s, nf) || !same_floats(a->qdd_max, b->qdd_max, (size_t)THMB_NJ)) {
        return false;
    }
    return (a->budget_cycles == b->budget_cycles) && (a->window_steps == b->window_steps) && (a->mode == b->mode) &&
           (a->persist_k == b->persist_k) && (a->persist_n == b->persist_n) && (a->substitution == b->substitution) &&
           (a->gap_max == b->gap_max) && (a->pending_max == b->pending_max) && (a->curv_steps == b->curv_steps);
}

/* ---- the properties ----------------------------------------------------------------------------------------- */

/* The text of line `line` (1-based) of t[0..n-1] into *start, *len. */
static void line_of(const char *t, size_t n, int line, size_t *start, size_t *len)
{
    size_t i = 0U;
    for (int l = 1; (l < line) && (i < n); i++) {
        if (t[i] == '\n') {
            l++;
        }
    }
    size_t e = i;
    while ((e < n) && (t[e] != '\n')) {
        e++;
    }
    *start = i;
    *len = e - i;
}

static bool bare_key(const char *k, size_t n)
{
    bool ok = n > 0U;
    for (size_t i = 0U; ok && (i < n); i++) {
        ok = (isalnum((unsigned char)k[i]) != 0) || (k[i] == '_') || (k[i] == '-');
    }
    return ok;
}

/* C3: a message about a key names the key's line. */
static void check_key_line(const char *t, size_t n, int line, const char *err)
{
    const char *q = strstr(err, "key '");
    if (q == NULL) {
        return;
    }
    q += 5;
    const char *e = strchr(q, '\'');
    if ((e == NULL) || !bare_key(q, (size_t)(e - q))) {
        return;
    }
    size_t s = 0U;
    size_t len = 0U;
    line_of(t, n, line, &s, &len);
    if ((memchr(&t[s], '"', len) != NULL) || (memchr(&t[s], '\'', len) != NULL)) {
        return; /* quoted key parts are joined with the bare ones: the key is not written as one word */
    }
    const size_t kl = (size_t)(e - q);
    bool found = false;
    for (size_t i = s; (i + kl <= s + len) && !found; i++) {
        found = memcmp(&t[i], q, kl) == 0;
    }
    CHECK(found);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *text = malloc(size > 0U ? size : 1U); /* exact size, no NUL after it: ASan catches any overread */
    CHECK(text != NULL);
    memcpy(text, data, size);
    thmb_config_t cfg;
    thmb_config_t again;
    char err[ERR_LEN];
    char err2[ERR_LEN];
    memset(&cfg, 0, sizeof cfg); /* padding too: C4 compares the bytes */
    memset(&again, 0, sizeof again);
    thmb_config_default(&cfg);
    thmb_config_default(&again);
    memset(err, 0x5A, sizeof err);
    const int line = thmb_config_parse(text, size, &cfg, err, sizeof err);
    const int line2 = thmb_config_parse(text, size, &again, err2, sizeof err2);
    CHECK(memchr(err, '\0', sizeof err) != NULL);
    CHECK((line == line2) && (strcmp(err, err2) == 0) && (memcmp(&cfg, &again, sizeof cfg) == 0)); /* C4 */

    size_t newlines = 0U;
    for (size_t i = 0U; i < size; i++) {
        newlines += (text[i] == '\n') ? 1U : 0U;
    }
    if (line != 0) {
        CHECK((line >= 1) && ((size_t)line <= newlines + 1U)); /* C2 */
        CHECK((err[0] != '\0') && (strchr(err, '\n') == NULL)); /* C3 */
        check_key_line(text, size, line, err);
        free(text);
        return 0;
    }
    CHECK(err[0] == '\0');
    free(text);

    bool fresh = false;
    thmb_cfg_report_t rep;
    const thmb_status_t st = init_memo(&cfg, &fresh, &rep); /* C5 */
    static out_t o; /* C6 */
    write_config(&cfg, &o);
    CHECK(rep.status == (int32_t)st);
    if (st != THMB_OK) {
        CHECK(fz_is_cfg_error(st));
        CHECK(strncmp(thmb_status_name((int)st), "THMB_ERR_CFG_", 13U) == 0);
        CHECK((rep.reason != (uint8_t)THMB_WHY_NONE) && (rep.key != NULL) && (rep.key[0] != '\0'));
        char msg[ERR_LEN];
        char written[64];
        CHECK(thmb_cfg_report_format(&rep, msg, sizeof msg) == 0);
        CHECK((strncmp(msg, "monitor.", 8U) == 0) && (strchr(msg, '\n') == NULL));
        CHECK(strncmp(&msg[8], rep.key, strlen(rep.key)) == 0);
        (void)snprintf(written, sizeof written, "\n%s = ", rep.key);
        CHECK(strstr(o.s, written) != NULL);
    } else {
        CHECK(rep.reason == (uint8_t)THMB_WHY_NONE);
        CHECK(!fz_plainly_bad(&cfg));
    }

    thmb_config_t back;
    memset(&back, 0, sizeof back);
    thmb_config_default(&back);
    const int bl = thmb_config_parse(o.s, o.n, &back, err, sizeof err);
    if ((bl != 0) || !same_config(&cfg, &back)) {
        fprintf(stderr, "fuzz_config_file: round trip: line %d: %s\n%.*s", bl, err, (int)o.n, o.s);
    }
    CHECK(bl == 0);
    CHECK(same_config(&cfg, &back));
    if (getenv("FUZZ_VERBOSE") != NULL) {
        fprintf(stderr, "fuzz_config_file: accepted; thmb_init: %s%s\n", thmb_status_name((int)st),
                fresh ? "" : " (remembered)");
    }
    return 0;
}

/*
 * profile_app.c - the profiling application (see profile_app.h for the output format and the passes).
 * Portable C99: no printf, no heap; its own tiny text formatting, line buffer flushed through thmb_app_write().
 *
 * SPDX-License-Identifier: MIT
 */
#include "profile_app.h"

#include <stdbool.h>
#include <string.h>

#define OUT_WORDS 50U
#define LINE_MAX 640U
#define MAX_STEPS 8192U
#define NGAPS 8U /* Shell sort gap sequence length */

static char line[LINE_MAX];
static size_t line_len = 0U;

static thmb_t mon;
static uint32_t costs[MAX_STEPS];   /* cost of every step of the current run */

/* ---- text output ----------------------------------------------------------------------------------- */

static void flush_line(void)
{
    thmb_app_write(line, line_len);
    line_len = 0U;
}

static void put_char(char c)
{
    if (line_len >= (LINE_MAX - 1U)) {
        flush_line();
    }
    line[line_len] = c;
    line_len++;
}

static void put_str(const char *s)
{
    const char *p = s;
    while (*p != '\0') {
        put_char(*p);
        p++;
    }
}

static void put_hex(uint32_t v)
{
    static const char digits[] = "0123456789abcdef";
    for (uint32_t k = 0U; k < 8U; k++) {
        const uint32_t shift = 28U - (4U * k); /* most significant nibble first */
        put_char(digits[(v >> shift) & 0xFU]);
    }
}

static void put_dec(uint32_t v)
{
    static const char digits[] = "0123456789";
    char buf[10];
    uint32_t n = 0U;
    uint32_t x = v;
    do {
        buf[n] = digits[x % 10U];
        n++;
        x /= 10U;
    } while (x != 0U);
    while (n > 0U) {
        n--;
        put_char(buf[n]);
    }
}

static void put_kv(const char *key, uint32_t v)
{
    put_char(' ');
    put_str(key);
    put_char('=');
    put_dec(v);
}

static void end_line(void)
{
    put_char('\n');
    flush_line();
}

/* ---- output record --------------------------------------------------------------------------------- */

static uint32_t float_bits(float f)
{
    uint32_t u = 0U;
    /* MISRA-DEVIATION(Rule 21.15): the O lines carry each float's exact bit pattern (NaN payloads included) for
     * the bit-exact comparison with the host; copying its object representation with memcpy is the only way C99
     * defines (a pointer cast breaks the aliasing rule 6.5p7, and the project uses no unions). */
    /* cppcheck-suppress misra-c2012-21.15 */
    (void)memcpy(&u, &f, sizeof u);
    return u;
}

static uint32_t channel_bits(const thmb_channel_out_t *c)
{
    return (uint32_t)c->tests | ((uint32_t)c->sample << 8) | ((uint32_t)(c->checked ? 1U : 0U) << 16) |
           ((uint32_t)(c->fault ? 1U : 0U) << 24);
}

/* Appends v to w[] at *n (dropped once w[] is full: the layout below fills it exactly). */
static void push_word(uint32_t w[OUT_WORDS], uint32_t *n, uint32_t v)
{
    if (*n < OUT_WORDS) {
        w[*n] = v;
        *n += 1U;
    }
}

static uint32_t serialize(const thmb_output_t *o, uint32_t w[OUT_WORDS])
{
    uint32_t n = 0U;
    uint32_t h = 2166136261U;
    push_word(w, &n, o->cycle);
    push_word(w, &n, o->flags);
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        const thmb_joint_out_t *jo = &o->joint[j];
        const thmb_channel_out_t *ch[2];
        ch[0] = &jo->enc;
        ch[1] = &jo->tach;
        for (uint32_t c = 0U; c < 2U; c++) {
            push_word(w, &n, float_bits(ch[c]->residual));
            push_word(w, &n, float_bits(ch[c]->lo));
            push_word(w, &n, float_bits(ch[c]->hi));
            push_word(w, &n, float_bits(ch[c]->ratio));
            push_word(w, &n, channel_bits(ch[c]));
        }
        push_word(w, &n, float_bits(jo->q_valid));
        push_word(w, &n, float_bits(jo->qd_valid));
        push_word(w, &n, float_bits(jo->q_unc));
        push_word(w, &n, float_bits(jo->qd_unc));
        push_word(w, &n, float_bits(jo->u));
        push_word(w, &n, (uint32_t)jo->isolation);
    }
    for (uint32_t i = 0U; i < n; i++) {
        for (uint32_t b = 0U; b < 4U; b++) {
            h ^= (w[i] >> (8U * b)) & 0xFFU;
            h *= 16777619U;
        }
    }
    return h;
}

static void put_output(thmb_status_t st, const thmb_output_t *o, uint32_t cost)
{
    uint32_t w[OUT_WORDS];
    const uint32_t h = serialize(o, w);
    put_str("O ");
    put_hex(o->cycle);
    put_char(' ');
    put_hex((uint32_t)st);
    put_char(' ');
    put_hex(h);
    for (uint32_t i = 0U; i < OUT_WORDS; i++) {
        put_char(' ');
        put_hex(w[i]);
    }
    put_kv("c", cost);
    end_line();
}

/* ---- statistics ------------------------------------------------------------------------------------ */

static uint32_t sorted[MAX_STEPS]; /* sort_copy()'s result (scratch: too large for the stack) */

/* sorted[0..n-1] = v[0..n-1] in ascending order. Shell sort (Ciura's gaps): O(n^1.3), run once per run, outside
 * every measured region. */
static void sort_copy(const uint32_t *v, uint32_t n)
{
    static const uint32_t gaps[NGAPS] = {701U, 301U, 132U, 57U, 23U, 10U, 4U, 1U};
    for (uint32_t i = 0U; i < n; i++) {
        sorted[i] = v[i];
    }
    for (uint32_t g = 0U; g < NGAPS; g++) {
        const uint32_t gap = gaps[g];
        for (uint32_t i = gap; i < n; i++) {
            const uint32_t x = sorted[i];
            uint32_t k = i;
            while ((k >= gap) && (sorted[k - gap] > x)) {
                sorted[k] = sorted[k - gap];
                k -= gap;
            }
            sorted[k] = x;
        }
    }
}

/* The element of rank n * num / den (num < den) of v[0..n-1]: den = 2, num = 1 is the median. */
static uint32_t order_stat(const uint32_t *v, uint32_t n, uint32_t num, uint32_t den)
{
    uint32_t m = 0U;
    if (n > 0U) {
        sort_copy(v, n);
        m = sorted[(n * num) / den];
    }
    return m;
}

/*
 * A budget between two groups of step costs: the middle of the widest gap between neighbouring sorted costs of
 * v[0..n-1], searched over its middle 80 % (so both groups hold at least a tenth of the steps). The SysTick
 * measurement under -icount moves a cost by a tick from run to run; a gap of about 1,000 ticks (a fault run: before
 * and after the isolation) keeps every step on its side. 0 when n < 10 or when the middle 80 % all cost the same.
 */
/* Passes of the overrun check before it gives up on a clock that moved between them. */
#define OVERRUN_TRIES 3U

static uint32_t split_budget(const uint32_t *v, uint32_t n)
{
    uint32_t budget = 0U;
    if (n >= 10U) {
        uint32_t widest = 0U;
        sort_copy(v, n);
        for (uint32_t i = n / 10U; (i + 1U) < ((n * 9U) / 10U); i++) {
            const uint32_t gap = sorted[i + 1U] - sorted[i];
            if (gap > widest) {
                widest = gap;
                budget = sorted[i] + (gap / 2U);
            }
        }
    }
    return budget;
}

static void put_diag(uint32_t run, const thmb_diag_t *d)
{
    put_str("D ");
    put_dec(run);
    put_kv("steps", d->steps);
    put_str(" rejected=");
    for (uint32_t i = 0U; i < (uint32_t)THMB_SAMPLE_REASONS; i++) {
        if (i > 0U) {
            put_char(',');
        }
        put_dec(d->rejected[i]);
    }
    put_kv("gaps", d->cycle_gaps);
    put_kv("repeats", d->cycle_repeats);
    put_kv("desired", d->desired_rejected);
    put_kv("detections", d->detections);
    put_kv("fallbacks", d->model_fallbacks);
    put_kv("overruns", d->overruns);
    put_kv("cost_last", d->cost_last);
    put_kv("cost_worst", d->cost_worst);
    end_line();
}

/* ---- passes ---------------------------------------------------------------------------------------- */

typedef struct {
    uint32_t flagged;     /* steps with THMB_FLAG_OVERRUN in their output */
    uint32_t expected;    /* steps whose cost exceeded the budget */
    uint32_t worst;       /* largest cost */
    uint32_t last;        /* cost of the last step */
    uint32_t worst_cycle; /* cycle of the largest cost */
    uint32_t stack_max;   /* deepest stack use of one thmb_step() [bytes] */
} run_stats_t;

/* The steps of a run that are measured: all of them, at most MAX_STEPS (the size of costs[]). */
static uint32_t clamp_steps(uint32_t count)
{
    uint32_t n = count;
    if (n > MAX_STEPS) {
        n = MAX_STEPS;
    }
    return n;
}

/* The run's box changes due before the step of this cycle: thmb_update_box() timed, one B line each in the printing
 * pass (print != 0); returns the refusals. */
static int box_events(const thmb_canned_run_t *run, uint32_t r, uint32_t cycle, int print)
{
    int fails = 0;
    for (uint32_t b = 0U; (b < run->nbox) && (b < 2U); b++) {
        if (run->box[b].cycle == cycle) {
            const uint32_t t0 = thmb_app_cost_begin();
            const thmb_status_t bst = thmb_update_box(&mon, &run->box[b].spec, run->box[b].hold, NULL);
            const uint32_t cost = thmb_app_cost_end(t0);
            if (print != 0) {
                put_str("B ");
                put_dec(r);
                put_kv("cycle", cycle);
                put_kv("status", (uint32_t)bst);
                put_kv("c", cost);
                end_line();
            }
            fails += (bst == THMB_OK) ? 0 : 1;
        }
    }
    return fails;
}

/* Runs one canned run; pass flags: print O lines, paint the stack, budget override (0 = the run's). */
static int run_one(uint32_t r, int print, int paint, uint32_t budget, run_stats_t *rs)
{
    const thmb_canned_run_t *run = &thmb_canned_runs[r];
    thmb_config_t cfg = run->cfg;
    thmb_output_t out;
    thmb_diag_t diag;
    thmb_status_t st = THMB_OK;
    const uint32_t n = clamp_steps(run->count);
    int fails = 0;

    (void)memset(rs, 0, sizeof *rs);
    cfg.budget_cycles = budget;
    st = thmb_init(&mon, &cfg);
    put_str("R ");
    put_dec(r);
    put_char(' ');
    put_str(run->name);
    put_kv("mode", (uint32_t)cfg.mode);
    put_kv("steps", n);
    put_kv("budget", budget);
    put_kv("init", (uint32_t)st);
    end_line();
    if ((st != THMB_OK) || (run->first > thmb_canned_ninputs) || (n > (thmb_canned_ninputs - run->first))) {
        return 1; /* a configuration the monitor refuses, or a run outside thmb_canned_inputs[] */
    }
    for (uint32_t k = 0U; k < n; k++) {
        const thmb_input_t *in = &thmb_canned_inputs[run->first + k];
        uint32_t t0 = 0U;
        uint32_t cost = 0U;
        uintptr_t sp = 0U;
        fails += box_events(run, r, in->cycle, print);
        (void)memset(&out, 0, sizeof out);
        if (paint != 0) {
            sp = thmb_app_stack_paint();
        }
        t0 = thmb_app_cost_begin();
        st = thmb_step(&mon, in, &out);
        cost = thmb_app_cost_end(t0);
        if (paint != 0) {
            const uint32_t d = thmb_app_stack_depth(sp);
            if (d > rs->stack_max) {
                rs->stack_max = d;
            }
        }
        (void)thmb_note_cost(&mon, cost, &out);
        costs[k] = cost;
        if (cost > rs->worst) {
            rs->worst = cost;
            rs->worst_cycle = in->cycle;
        }
        rs->last = cost;
        if ((cfg.budget_cycles > 0U) && (cost > cfg.budget_cycles)) {
            rs->expected++;
        }
        if ((out.flags & THMB_FLAG_OVERRUN) != 0U) {
            rs->flagged++;
        }
        if (print != 0) {
            put_output(st, &out, cost);
        }
    }
    (void)thmb_get_diag(&mon, &diag);
    put_diag(r, &diag);
    put_str("P ");
    put_dec(r);
    {
        uint32_t mn = 0xFFFFFFFFU;
        for (uint32_t k = 0U; k < n; k++) {
            if (costs[k] < mn) {
                mn = costs[k];
            }
        }
        put_kv("cost_min", (n > 0U) ? mn : 0U);
    }
    put_kv("cost_median", order_stat(costs, n, 1U, 2U));
    put_kv("cost_max", rs->worst);
    put_kv("worst_cycle", rs->worst_cycle);
    end_line();
    return fails;
}

static int has_word(const char *s, const char *w)
{
    const size_t n = strlen(w);
    const char *p = s;
    int found = 0;
    while ((*p != '\0') && (found == 0)) {
        while (*p == ' ') {
            p++;
        }
        if ((strncmp(p, w, n) == 0) && ((p[n] == ' ') || (p[n] == '\0'))) {
            found = 1;
        }
        while ((*p != ' ') && (*p != '\0')) {
            p++;
        }
    }
    return found;
}

/*
 * Every canned run once (printed when print). *ov_run: the overrun check's run, the first canned run with a detection,
 * whose steps cost less before the isolation than after it (a fault-free run may cost the same at nearly every
 * step); run 0 if none. Returns the number of failures.
 */
static int canned_passes(int print, run_stats_t *rs, uint32_t *ov_run)
{
    int fails = 0;
    bool found = false;
    for (uint32_t r = 0U; r < thmb_canned_nruns; r++) {
        thmb_diag_t d;
        fails += run_one(r, print, 0, 0U, rs);
        (void)thmb_get_diag(&mon, &d);
        if (!found && (d.detections > 0U)) {
            found = true;
            *ov_run = r;
        }
    }
    return fails;
}

int thmb_app_main(const char *cmdline)
{
    /* Debuggers pass the program name first (QEMU: the -kernel path, then -append's words): a command line
     * without any pass name selects the defaults. */
    const char *cl = ((cmdline == NULL) || ((has_word(cmdline, "compare") == 0) && (has_word(cmdline, "profile") == 0) &&
                                            (has_word(cmdline, "overrun") == 0) && (has_word(cmdline, "stack") == 0)))
                         ? "compare overrun stack"
                         : cmdline;
    const int do_compare = has_word(cl, "compare");
    const int do_profile = has_word(cl, "profile");
    int fails = 0;
    run_stats_t rs = {0U, 0U, 0U, 0U, 0U, 0U};

    put_str("H thmb-profile 1");
    put_kv("runs", thmb_canned_nruns);
    put_kv("inputs", thmb_canned_ninputs);
    put_kv("sizeof_thmb_t", (uint32_t)sizeof(thmb_t));
    put_str(" source=");
    put_str(thmb_canned_source);
    end_line();

    uint32_t ov_run = 0U;
    if ((do_compare != 0) || (do_profile != 0)) {
        fails += canned_passes(do_compare, &rs, &ov_run);
    }
    if ((has_word(cl, "overrun") != 0) && (thmb_canned_nruns > 0U)) {
        /* Budget in the widest gap between the step costs of run ov_run (split_budget()): the steps above it must
         * be flagged, and only those; both groups must be non-empty. A clock whose speed moved between the two
         * passes (the host's ns clock on a loaded machine) can put every step on one side: then both passes once
         * more, at most OVERRUN_TRIES times, the tries printed. */
        uint32_t budget = 0U;
        const uint32_t n0 = clamp_steps(thmb_canned_runs[ov_run].count);
        thmb_diag_t d;
        bool ok = false;
        uint32_t tries = 0U;
        bool sides = false;
        while (!sides && (tries < OVERRUN_TRIES)) {
            fails += run_one(ov_run, 0, 0, 0U, &rs);
            budget = split_budget(costs, n0);
            fails += run_one(ov_run, 0, 0, budget, &rs);
            sides = (rs.expected > 0U) && (rs.expected < n0);
            tries++;
        }
        (void)thmb_get_diag(&mon, &d);
        ok = (budget > 0U) && sides && (rs.flagged == rs.expected) && (d.overruns == rs.expected) &&
             (d.cost_worst == rs.worst) && (d.cost_last == rs.last);
        put_str("V overrun");
        put_kv("run", ov_run);
        put_kv("tries", tries);
        put_kv("budget", budget);
        put_kv("steps", n0);
        put_kv("expected", rs.expected);
        put_kv("flagged", rs.flagged);
        put_kv("diag_overruns", d.overruns);
        put_kv("worst", d.cost_worst);
        put_kv("last", d.cost_last);
        put_kv("ok", ok ? 1U : 0U);
        end_line();
        if (!ok) {
            fails++;
        }
    }
    if ((has_word(cl, "stack") != 0) && (thmb_canned_nruns > 0U)) {
        for (uint32_t r = 0U; r < thmb_canned_nruns; r++) {
            fails += run_one(r, 0, 1, 0U, &rs);
            put_str("K stack");
            put_kv("run", r);
            put_kv("step_max", rs.stack_max);
            end_line();
        }
    }
    put_str("E");
    put_kv("status", (uint32_t)fails);
    end_line();
    return fails;
}

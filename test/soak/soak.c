/*
 * soak.c - in-process soak of the monitor: N cycles of a closed loop (PUMA 560 joints 1-3, computed-torque
 * control with the estimated model, plant with the true parameters inside the box, RK4), with random sensor
 * faults, invalid samples, bad desired samples, repeated and skipped cycle counters.
 *
 *     soak [--cycles N] [--seed S] [--max-false-alarms K] [--no-rss] [--quiet] [--trace FROM:TO]
 *
 * --trace FROM:TO prints, for each cycle in [FROM, TO], what was injected and the monitor's output of every joint
 * (to reproduce a reported false alarm: same --seed and --cycles, the cycle range around it).
 * --no-rss skips the resident-set check (under AddressSanitizer the shadow memory and the fake stacks of
 * detect_stack_use_after_return grow the RSS by themselves; the heap-call count still applies).
 *
 * Asserted (exit 1 with the first violation):
 *   - nothing lost: every thmb_step() call returns a status, the expected one (OK; THMB_ERR_DESIRED exactly on
 *     the injected bad desired samples; THMB_ERR_CYCLE_REPEAT exactly on the injected repeats), and every
 *     accepted step reports its own cycle counter, THMB_FLAG_CYCLE_GAP exactly on the injected gaps;
 *   - after an isolation in a fault episode, gaps of 1, 2, 5 and 20 missing cycles (the controller holding the last
 *     validated values): at the first sample after each, no new isolation, no joint's state lost, and the joint's
 *     other sensor checked (unless that sample was injected bad);
 *   - every float of every thmb_output_t is finite;
 *   - every injected invalid sample is reported with its reason (or ISOLATED) and never becomes a fault;
 *   - counters add up: diag.steps + diag.cycle_repeats + diag.desired_rejected == calls, each term equals its
 *     own count, diag.cycle_gaps == gaps, and diag.rejected[r] == the samples reported with reason r; the
 *     invalid/non-finite/out-of-range counters together == the injected bad samples not on isolated sensors;
 *   - no memory growth: the core makes no heap call (malloc/calloc/realloc/free are wrapped at link time and
 *     counted), the heap in use by the whole process (glibc mallinfo2) is the same at 10 % of the run and at
 *     its end, and the resident set grows by less than 512 KiB between the two (code and libm pages that a
 *     rare path touches for the first time late in the run are paged in then; that is not growth);
 *   - with --max-false-alarms K (default: not asserted), at most K new faults outside the fault episodes.
 * Reported: cycles/s, detections and latency of the injected faults, wrong isolations, false alarms.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "thmb.h"
#include "thmb_model.h"
#include "../common/thmb_rigid_plant.h"

/* ---- heap calls of the core, counted through -Wl,--wrap ---------------------------------------------- */
void *__wrap_malloc(size_t n);
void *__wrap_calloc(size_t n, size_t m);
void *__wrap_realloc(void *p, size_t n);
void __wrap_free(void *p);
void *__real_malloc(size_t n);
void *__real_calloc(size_t n, size_t m);
void *__real_realloc(void *p, size_t n);
void __real_free(void *p);
static unsigned long heap_calls;
void *__wrap_malloc(size_t n) { heap_calls++; return __real_malloc(n); }
void *__wrap_calloc(size_t n, size_t m) { heap_calls++; return __real_calloc(n, m); }
void *__wrap_realloc(void *p, size_t n) { heap_calls++; return __real_realloc(p, n); }
void __wrap_free(void *p) { heap_calls++; __real_free(p); }

/* ---- helpers ------------------------------------------------------------------------------------------- */
static int failures;
#define FAIL(...)                                                        \
    do {                                                                 \
        fprintf(stderr, "soak: FAIL at cycle %lu: ", (unsigned long)k); \
        fprintf(stderr, __VA_ARGS__);                                    \
        fputc('\n', stderr);                                             \
        failures++;                                                      \
        if (failures > 20) {                                             \
            exit(1);                                                     \
        }                                                                \
    } while (0)

static uint64_t rng_state;
static uint64_t rng_u64(void)
{
    /* splitmix64 */
    uint64_t z = (rng_state += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    return z ^ (z >> 31);
}
static double rng_unit(void) { return (double)(rng_u64() >> 11) * (1.0 / 9007199254740992.0); }
static double rng_sym(void) { return 2.0 * rng_unit() - 1.0; }
static bool rng_p(double p) { return rng_unit() < p; }
static unsigned rng_below(unsigned n) { return (unsigned)(rng_unit() * (double)n); }

static long rss_kib(void)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    long v = -1;
    if (f == NULL) {
        return -1;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        if (strncmp(line, "VmRSS:", 6) == 0) {
            v = strtol(line + 6, NULL, 10);
        }
    }
    fclose(f);
    return v;
}

/* Bytes of heap in use by the whole process (0 where glibc's mallinfo2 is not available). */
static unsigned long heap_in_use(void)
{
#if defined(__GLIBC__) && ((__GLIBC__ > 2) || (__GLIBC_MINOR__ >= 33))
    const struct mallinfo2 mi = mallinfo2();
    return (unsigned long)(mi.uordblks + mi.hblkhd);
#else
    return 0UL;
#endif
}

/* ---- trajectory: per-joint sines ------------------------------------------------------------------------ */
typedef struct {
    float amp[3], w[3], ph[3];
} traj_t;
static void desired(const traj_t *tr, double t, float q[3], float qd[3], float qdd[3])
{
    for (int i = 0; i < 3; i++) {
        const double a = (double)tr->w[i] * t + (double)tr->ph[i];
        q[i] = (float)((double)tr->amp[i] * sin(a));
        qd[i] = (float)((double)tr->amp[i] * (double)tr->w[i] * cos(a));
        qdd[i] = (float)(-(double)tr->amp[i] * (double)tr->w[i] * (double)tr->w[i] * sin(a));
    }
}

/*
 * One control cycle of the plant (thmb_rigid_plant.h) with the desired sample at *t; *t advances by dt. Returns false
 * when the model refuses the state or the arm left the trajectory by 0.5 rad (the caller restarts the plant).
 */
static bool plant_cycle(const thmb_config_t *cfg, const float p_true[THMB_NP], const traj_t *tr, double *t, float q[3],
                        float qd[3], const float qc[3], const float qdc[3])
{
    float q_d[3], qd_d[3], qdd_d[3];
    desired(tr, *t, q_d, qd_d, qdd_d);
    bool ok = rigid_cycle(cfg, p_true, q_d, qd_d, qdd_d, q, qd, qc, qdc);
    *t += (double)cfg->dt_s;
    for (int i = 0; i < 3 && ok; i++) {
        ok = isfinite(q[i]) && isfinite(qd[i]) && fabsf(q[i] - q_d[i]) < 0.5f;
    }
    return ok;
}

/* ---- faults ------------------------------------------------------------------------------------------- */
enum { F_BIAS, F_STUCK, F_DRIFT, F_ZERO, F_GAIN, F_BURST, F_KINDS };
static const char *const fault_name[F_KINDS] = {"bias", "stuck", "drift", "zero", "gain", "burst"};

typedef struct {
    bool active;
    int joint, sensor, kind; /* sensor 0 encoder, 1 tachometer */
    float mag;
    float held;
    unsigned long onset, end;
    bool detected, wrong;
    unsigned long latency;
    unsigned long isolated_at; /* cycle its own sensor was isolated (0: not yet); the gaps after it follow */
    int gaps_done;
} episode_t;

static float apply_fault(const episode_t *e, float v, unsigned long k, float dt)
{
    const float age = (float)(k - e->onset) * dt;
    switch (e->kind) {
    case F_BIAS: return v + e->mag;
    case F_STUCK: return e->held;
    case F_DRIFT: return v + e->mag * age;
    case F_ZERO: return 0.0f;
    case F_GAIN: return v * e->mag;
    default: return v + e->mag * (float)rng_sym();
    }
}

static bool out_finite(const thmb_output_t *o)
{
    for (int j = 0; j < 3; j++) {
        const thmb_joint_out_t *x = &o->joint[j];
        const float v[] = {x->enc.residual, x->enc.lo, x->enc.hi, x->enc.ratio, x->tach.residual, x->tach.lo,
                           x->tach.hi, x->tach.ratio, x->q_valid, x->qd_valid, x->q_unc, x->qd_unc, x->u};
        for (size_t i = 0; i < sizeof v / sizeof v[0]; i++) {
            if (!isfinite(v[i])) {
                return false;
            }
        }
    }
    return true;
}

enum { INJ_NONE, INJ_INVALID, INJ_NONFINITE, INJ_RANGE };

int main(int argc, char **argv)
{
    unsigned long cycles = 1000000UL;
    unsigned long long seed = 1ULL;
    long max_false = -1;
    bool quiet = false;
    bool check_rss = true;
    unsigned long trace_from = 1UL, trace_to = 0UL;
    unsigned long k = 0UL;
    for (int a = 1; a < argc; a++) {
        if (strcmp(argv[a], "--cycles") == 0 && a + 1 < argc) {
            cycles = strtoul(argv[++a], NULL, 10);
        } else if (strcmp(argv[a], "--seed") == 0 && a + 1 < argc) {
            seed = strtoull(argv[++a], NULL, 10);
        } else if (strcmp(argv[a], "--max-false-alarms") == 0 && a + 1 < argc) {
            max_false = strtol(argv[++a], NULL, 10);
        } else if (strcmp(argv[a], "--trace") == 0 && a + 1 < argc) {
            char *end = NULL;
            trace_from = strtoul(argv[++a], &end, 10);
            trace_to = (end != NULL && *end == ':') ? strtoul(end + 1, NULL, 10) : trace_from;
        } else if (strcmp(argv[a], "--no-rss") == 0) {
            check_rss = false;
        } else if (strcmp(argv[a], "--quiet") == 0) {
            quiet = true;
        } else {
            fprintf(stderr, "usage: %s [--cycles N] [--seed S] [--max-false-alarms K] [--no-rss] [--quiet] [--trace FROM:TO]\n", argv[0]);
            return 2;
        }
    }
    rng_state = seed;

    static thmb_t mon;
    thmb_config_t cfg;
    thmb_config_default(&cfg);
    cfg.substitution = true; /* the controller below uses the monitor's validated values */
    const thmb_status_t ist = thmb_init(&mon, &cfg);
    if (ist != THMB_OK) {
        fprintf(stderr, "soak: thmb_init(default config) failed: %s\n", thmb_status_name((int)ist));
        return 1;
    }
    const float dt = cfg.dt_s;

    float p_true[THMB_NP];
    for (int i = 0; i < THMB_NP; i++) {
        p_true[i] = cfg.p_est[i] + cfg.dp[i] * (float)rng_sym();
    }
    traj_t tr = {{0.6f, 0.4f, 0.5f}, {3.0f, 4.0f, 2.5f}, {0.0f, 1.0f, 2.0f}};
    float q[3], qd[3], qdd_d[3], q_d[3], qd_d[3];
    desired(&tr, 0.0, q, qd, qdd_d);

    /* counters */
    unsigned long calls = 0, n_ok = 0, n_repeat = 0, n_desired = 0, n_gaps = 0, reported[THMB_SAMPLE_REASONS] = {0};
    unsigned long injected[4] = {0}, injected_masked = 0, plant_resets = 0, false_alarms = 0, resets = 0;
    unsigned long other_joint_alarms = 0;
    unsigned long iso_gaps = 0, iso_gaps_checked = 0;
    unsigned long wrong_by_kind[F_KINDS][2] = {{0}};
    unsigned long episodes = 0, detected = 0, wrong = 0, lat_sum = 0, lat_max = 0, undetected_by_kind[F_KINDS] = {0};
    episode_t ep = {0};
    unsigned long next_event = 300UL + rng_below(2700U);
    unsigned long quiet_until = 50UL; /* after a reset the monitor may settle; not counted as false alarm */
    uint32_t cycle = 1000U;
    thmb_output_t out;
    memset(&out, 0, sizeof out);
    float qv[3], qdv[3];
    for (int i = 0; i < 3; i++) {
        qv[i] = q[i];
        qdv[i] = qd[i];
    }
    uint8_t prev_iso[3] = {0, 0, 0};
    long rss_warm = -1;
    unsigned long heap_warm = 0UL;
    /* Print once before the loop, so stdout's buffer is allocated before the heap is measured at 10 %. */
    printf("soak: seed %llu, %lu cycles, dt %g s, mode %u, substitution on\n", seed, cycles, (double)dt,
           (unsigned)cfg.mode);
    fflush(stdout);
    unsigned long last_gap = 0UL, last_desired = 0UL, last_repeat = 0UL;
    const unsigned long heap_before = heap_calls;
    const clock_t t0 = clock();
    double t = 0.0;

    for (k = 0; k < cycles; k++) {
        /* episodes: normal -> fault on one sensor -> reset -> normal ... */
        if (k == next_event) {
            if (!ep.active) {
                ep = (episode_t){0};
                ep.active = true;
                ep.joint = (int)rng_below(3U);
                ep.sensor = (int)rng_below(2U);
                ep.kind = (int)rng_below(F_KINDS);
                const float s = rng_p(0.5) ? 1.0f : -1.0f;
                const float big = ep.sensor == 0 ? 0.05f : 0.8f;
                switch (ep.kind) {
                case F_BIAS: ep.mag = s * big * (0.5f + (float)rng_unit()); break;
                case F_DRIFT: ep.mag = s * big * 10.0f * (0.5f + (float)rng_unit()); break;
                case F_GAIN: ep.mag = rng_p(0.5) ? 0.5f : 1.6f; break;
                case F_BURST: ep.mag = big * 2.0f; break;
                default: ep.mag = 0.0f; break;
                }
                ep.held = ep.sensor == 0 ? q[ep.joint] : qd[ep.joint];
                ep.onset = k;
                ep.end = k + 100UL + rng_below(500U);
                next_event = ep.end;
                episodes++;
            } else {
                if (ep.detected) {
                    detected++;
                    lat_sum += ep.latency;
                    lat_max = ep.latency > lat_max ? ep.latency : lat_max;
                } else {
                    undetected_by_kind[ep.kind]++;
                }
                wrong += ep.wrong ? 1UL : 0UL;
                wrong_by_kind[ep.kind][ep.sensor] += ep.wrong ? 1UL : 0UL;
                ep.active = false;
                if (thmb_reset(&mon) != THMB_OK) {
                    FAIL("thmb_reset failed");
                }
                resets++;
                quiet_until = k + 50UL;
                next_event = k + 300UL + rng_below(2700U);
            }
        }

        thmb_input_t in;
        memset(&in, 0, sizeof in);
        uint32_t inc = 1U;
        /* after an isolation in a fault episode: gaps of 1, 2, 5 and 20 missing cycles, 40 cycles apart, while the
         * controller holds the last validated values (the isolated sensor's substitute) */
        static const uint32_t iso_gap_size[4] = {1U, 2U, 5U, 20U};
        const bool iso_gap = ep.active && ep.isolated_at != 0UL && ep.gaps_done < 4 &&
                             k == ep.isolated_at + 40UL * (unsigned long)(ep.gaps_done + 1) && k + 30UL < ep.end;
        const bool gap = iso_gap || rng_p(0.001);
        if (iso_gap) {
            inc = iso_gap_size[ep.gaps_done] + 1U;
            ep.gaps_done++;
            for (uint32_t m = 1U; m < inc; m++) {
                (void)plant_cycle(&cfg, p_true, &tr, &t, q, qd, qv, qdv);
            }
        } else if (gap) {
            /* inc - 1 samples never reach the monitor; meanwhile the controller runs on the (healthy) sensors */
            inc = 2U + rng_below(4U);
            for (uint32_t m = 1U; m < inc; m++) {
                float qm[3], qdm[3];
                for (int j = 0; j < 3; j++) {
                    qm[j] = cfg.enc_res_rad[j] * roundf(q[j] / cfg.enc_res_rad[j]);
                    qdm[j] = qd[j];
                }
                (void)plant_cycle(&cfg, p_true, &tr, &t, q, qd, qm, qdm);
            }
            for (int j = 0; j < 3; j++) {
                qv[j] = cfg.enc_res_rad[j] * roundf(q[j] / cfg.enc_res_rad[j]);
                qdv[j] = qd[j];
            }
        } else {
            /* no gap */
        }
        cycle += inc;
        in.cycle = cycle;
        desired(&tr, t, q_d, qd_d, qdd_d); /* the sample of this cycle (after any missed ones) */
        int inj[3][2] = {{0}};
        for (int j = 0; j < 3; j++) {
            in.q_des[j] = q_d[j];
            in.qd_des[j] = qd_d[j];
            in.qdd_des[j] = qdd_d[j];
            const float res = cfg.enc_res_rad[j];
            float qe = res * roundf(q[j] / res);
            float qt = qd[j] + 0.95f * cfg.tach_noise[j] * (float)rng_sym();
            if (ep.active && ep.joint == j) {
                if (ep.sensor == 0) {
                    qe = apply_fault(&ep, qe, k, dt);
                } else {
                    qt = apply_fault(&ep, qt, k, dt);
                }
            }
            in.q_enc[j] = qe;
            in.qd_tach[j] = qt;
            in.enc_valid[j] = true;
            in.tach_valid[j] = true;
            /* a sensor fault may itself drive a valid sample past the joint limit: that is a RANGE rejection */
            if (fabsf(qe) > cfg.q_limit[j]) {
                inj[j][0] = INJ_RANGE;
            }
            if (fabsf(qt) > cfg.qd_limit[j]) {
                inj[j][1] = INJ_RANGE;
            }
            for (int s = 0; s < 2; s++) {
                if ((inj[j][s] != INJ_NONE) || !rng_p(0.006)) {
                    continue;
                }
                const int kind = 1 + (int)rng_below(3U);
                inj[j][s] = kind;
                float *v = s == 0 ? &in.q_enc[j] : &in.qd_tach[j];
                const float lim = s == 0 ? cfg.q_limit[j] : cfg.qd_limit[j];
                if (kind == INJ_INVALID) {
                    (s == 0 ? in.enc_valid : in.tach_valid)[j] = false;
                } else if (kind == INJ_NONFINITE) {
                    *v = rng_p(0.5) ? NAN : (rng_p(0.5) ? INFINITY : -INFINITY);
                } else {
                    *v = (rng_p(0.5) ? 1.5f : -1.5f) * lim;
                }
            }
        }
        const bool bad_desired = !gap && rng_p(0.001);
        if (bad_desired) {
            const int j = (int)rng_below(3U);
            if (rng_p(0.5)) {
                in.qdd_des[j] = NAN;
            } else {
                in.qdd_des[j] = 2.0f * cfg.qdd_limit[j];
            }
            memset(inj, 0, sizeof inj); /* sample rejections are only counted on accepted steps */
        }

        const thmb_status_t st = thmb_step(&mon, &in, &out);
        calls++;
        last_gap = gap ? k : last_gap;
        last_desired = bad_desired ? k : last_desired;
        if (!out_finite(&out)) {
            FAIL("non-finite value in the output (status %d)", (int)st);
        }
        if (bad_desired) {
            if (st != THMB_ERR_DESIRED) {
                FAIL("bad desired sample: status %s, expected THMB_ERR_DESIRED", thmb_status_name((int)st));
            } else {
                n_desired++;
            }
        } else if (st != THMB_OK) {
            FAIL("status %s, expected THMB_OK", thmb_status_name((int)st));
        } else {
            n_ok++;
            n_gaps += gap ? 1UL : 0UL;
            if (out.cycle != in.cycle) {
                FAIL("output cycle %lu != input cycle %lu", (unsigned long)out.cycle, (unsigned long)in.cycle);
            }
            if (((out.flags & THMB_FLAG_CYCLE_GAP) != 0U) != gap) {
                FAIL("THMB_FLAG_CYCLE_GAP %s on a %s step", gap ? "missing" : "set", gap ? "gap" : "normal");
            }
            if (iso_gap) {
                /* the isolated joint stays monitored across the gap: its other sensor checked at once, nothing
                 * lost, no new isolation */
                const thmb_joint_out_t *x = &out.joint[ep.joint];
                const thmb_channel_out_t *other = ep.sensor == 0 ? &x->tach : &x->enc;
                iso_gaps++;
                if (out.flags & THMB_FLAG_NEW_FAULT) {
                    FAIL("a new isolation at the first sample after a %u-cycle gap", inc - 1U);
                }
                for (int j = 0; j < 3; j++) {
                    if (out.joint[j].lost) {
                        FAIL("joint %d: state lost after a %u-cycle gap (gap_max %u)", j, inc - 1U, cfg.gap_max);
                    }
                }
                if (inj[ep.joint][1 - ep.sensor] == INJ_NONE && x->isolation != THMB_ISO_BOTH) {
                    if (other->checked) {
                        iso_gaps_checked++;
                    } else {
                        FAIL("joint %d: the remaining sensor not checked after a %u-cycle gap (isolation %u)",
                             ep.joint, inc - 1U, x->isolation);
                    }
                }
            }
            for (int j = 0; j < 3; j++) {
                const thmb_channel_out_t *ch[2] = {&out.joint[j].enc, &out.joint[j].tach};
                for (int s = 0; s < 2; s++) {
                    const uint8_t r = ch[s]->sample;
                    if (r >= THMB_SAMPLE_REASONS) {
                        FAIL("joint %d sensor %d: sample reason %u out of range", j, s, r);
                        continue;
                    }
                    reported[r]++;
                    if (inj[j][s] != INJ_NONE) {
                        injected[inj[j][s]]++;
                        const uint8_t want = inj[j][s] == INJ_INVALID     ? THMB_SAMPLE_INVALID
                                             : inj[j][s] == INJ_NONFINITE ? THMB_SAMPLE_NONFINITE
                                                                          : THMB_SAMPLE_RANGE;
                        if (r == THMB_SAMPLE_ISOLATED) {
                            injected_masked++;
                        } else if (r != want) {
                            FAIL("joint %d sensor %d: injected reason %u reported as %u", j, s, want, r);
                        }
                        if (ch[s]->checked || ch[s]->tests != 0U) {
                            FAIL("joint %d sensor %d: a rejected sample was checked", j, s);
                        }
                    } else if (r == THMB_SAMPLE_INVALID || r == THMB_SAMPLE_NONFINITE || r == THMB_SAMPLE_RANGE) {
                        FAIL("joint %d sensor %d: valid sample rejected with reason %u", j, s, r);
                    }
                }
                /* isolation bookkeeping: which sensor did the monitor isolate? */
                const uint8_t iso = out.joint[j].isolation;
                if (iso != prev_iso[j] && iso != THMB_ISO_NONE) {
                    const bool enc_now = iso == THMB_ISO_ENCODER || iso == THMB_ISO_BOTH;
                    const bool tach_now = iso == THMB_ISO_TACHO || iso == THMB_ISO_BOTH;
                    const bool enc_before = prev_iso[j] == THMB_ISO_ENCODER || prev_iso[j] == THMB_ISO_BOTH;
                    const bool tach_before = prev_iso[j] == THMB_ISO_TACHO || prev_iso[j] == THMB_ISO_BOTH;
                    const bool new_enc = enc_now && !enc_before;
                    const bool new_tach = tach_now && !tach_before;
                    if ((new_enc && inj[j][0] != INJ_NONE) || (new_tach && inj[j][1] != INJ_NONE)) {
                        FAIL("joint %d: a sensor was isolated on the step its sample was rejected", j);
                    }
                    if (ep.active && ep.joint == j) {
                        if ((ep.sensor == 0 && new_enc) || (ep.sensor == 1 && new_tach) ||
                            iso == THMB_ISO_PENDING) {
                            if (!ep.detected) {
                                ep.detected = true;
                                ep.latency = k - ep.onset;
                            }
                        }
                        if (((ep.sensor == 0 && new_enc) || (ep.sensor == 1 && new_tach)) && ep.isolated_at == 0UL &&
                            iso != THMB_ISO_BOTH) {
                            ep.isolated_at = k;
                        }
                        if ((ep.sensor == 0 && new_tach) || (ep.sensor == 1 && new_enc)) {
                            ep.wrong = true;
                        }
                    } else if (ep.active && k >= ep.onset && (new_enc || new_tach || iso == THMB_ISO_PENDING)) {
                        other_joint_alarms++; /* another joint during a fault episode: reported apart */
                    } else if (k >= quiet_until && (new_enc || new_tach || iso == THMB_ISO_PENDING)) {
                        false_alarms++;
                        if (false_alarms <= 5UL) {
                            const thmb_channel_out_t *e = &out.joint[j].enc;
                            const thmb_channel_out_t *v = &out.joint[j].tach;
                            printf("soak: false alarm at cycle %lu joint %d: isolation %u -> %u; enc r %.3g [%.3g, %.3g] "
                                   "tests 0x%x sample %u; tach r %.3g [%.3g, %.3g] tests 0x%x sample %u; cycles since "
                                   "reset %lu, gap %lu, bad desired %lu, repeat %lu\n",
                                   k, j, prev_iso[j], iso, (double)e->residual, (double)e->lo, (double)e->hi,
                                   e->tests, e->sample, (double)v->residual, (double)v->lo, (double)v->hi, v->tests,
                                   v->sample, k - (quiet_until - 50UL), k - last_gap, k - last_desired,
                                   k - last_repeat);
                        }
                    }
                }
                prev_iso[j] = iso;
            }
        }
        if (rng_p(0.001)) { /* the transport delivers the same cycle again */
            const thmb_status_t st2 = thmb_step(&mon, &in, &out);
            calls++;
            last_repeat = k;
            if (st2 != THMB_ERR_CYCLE_REPEAT) {
                FAIL("repeated cycle: status %s, expected THMB_ERR_CYCLE_REPEAT", thmb_status_name((int)st2));
            } else {
                n_repeat++;
            }
            if (!out_finite(&out)) {
                FAIL("non-finite value in the output of a repeated cycle");
            }
        }
        if (k >= trace_from && k <= trace_to) {
            printf("trace %lu: cycle %lu status %s flags 0x%03lx%s%s%s\n", k, (unsigned long)in.cycle,
                   thmb_status_name((int)st), (unsigned long)out.flags, gap ? " GAP" : "", bad_desired ? " BAD-DESIRED" : "",
                   (ep.active && k >= ep.onset) ? " (fault episode)" : "");
            for (int j = 0; j < 3; j++) {
                const thmb_joint_out_t *x = &out.joint[j];
                printf("trace %lu:   j%d iso %u | enc inj %d smp %u chk %d r % .3e [% .3e, % .3e] t%x | tach inj %d smp %u chk %d "
                       "r % .3e [% .3e, % .3e] t%x | q-qv % .2e (unc %.2e) qd-qdv % .2e (unc %.2e)\n",
                       k, j, x->isolation, inj[j][0], x->enc.sample, x->enc.checked, (double)x->enc.residual,
                       (double)x->enc.lo, (double)x->enc.hi, x->enc.tests, inj[j][1], x->tach.sample, x->tach.checked,
                       (double)x->tach.residual, (double)x->tach.lo, (double)x->tach.hi, x->tach.tests,
                       (double)(q[j] - x->q_valid), (double)x->q_unc, (double)(qd[j] - x->qd_valid), (double)x->qd_unc);
            }
        }
        if (st == THMB_OK) {
            for (int j = 0; j < 3; j++) {
                qv[j] = out.joint[j].q_valid;
                qdv[j] = out.joint[j].qd_valid;
            }
        }

        /* computed-torque control with the estimated model at the validated state */
        if (!plant_cycle(&cfg, p_true, &tr, &t, q, qd, qv, qdv)) {
            /* an undetected fault drove the plant away: restart it on the trajectory */
            desired(&tr, t, q, qd, qdd_d);
            for (int i = 0; i < 3; i++) {
                qv[i] = q[i];
                qdv[i] = qd[i];
            }
            plant_resets++;
            if (thmb_reset(&mon) != THMB_OK) {
                FAIL("thmb_reset failed");
            }
            quiet_until = k + 50UL;
        }
        if (k == cycles / 10UL) {
            rss_warm = rss_kib();
            heap_warm = heap_in_use();
        }
        if (!quiet && k > 0UL && k % 200000UL == 0UL) {
            printf("soak: %lu cycles ...\n", k);
            fflush(stdout);
        }
    }
    const double secs = (double)(clock() - t0) / CLOCKS_PER_SEC;
    const long rss_end = rss_kib();
    const unsigned long heap_end = heap_in_use();

    thmb_diag_t d;
    if (thmb_get_diag(&mon, &d) != THMB_OK) {
        FAIL("thmb_get_diag failed");
        return 1;
    }
    if ((unsigned long)d.steps + d.cycle_repeats + d.desired_rejected != calls) {
        FAIL("diag.steps %lu + cycle_repeats %lu + desired_rejected %lu != calls %lu", (unsigned long)d.steps,
             (unsigned long)d.cycle_repeats, (unsigned long)d.desired_rejected, calls);
    }
    if (d.steps != n_ok || d.cycle_repeats != n_repeat || d.desired_rejected != n_desired) {
        FAIL("diag steps/repeats/desired %lu/%lu/%lu != counted %lu/%lu/%lu", (unsigned long)d.steps,
             (unsigned long)d.cycle_repeats, (unsigned long)d.desired_rejected, n_ok, n_repeat, n_desired);
    }
    if (d.cycle_gaps != n_gaps) {
        FAIL("diag.cycle_gaps %lu != injected gaps %lu", (unsigned long)d.cycle_gaps, n_gaps);
    }
    for (int r = 1; r < THMB_SAMPLE_REASONS; r++) {
        if (d.rejected[r] != reported[r]) {
            FAIL("diag.rejected[%s] %lu != samples reported with that reason %lu",
                 r == 1 ? "INVALID" : r == 2 ? "NONFINITE" : r == 3 ? "RANGE" : "ISOLATED",
                 (unsigned long)d.rejected[r], reported[r]);
        }
    }
    const unsigned long inj_total = injected[1] + injected[2] + injected[3];
    const unsigned long rej_bad = (unsigned long)d.rejected[1] + d.rejected[2] + d.rejected[3];
    if (rej_bad != inj_total - injected_masked) {
        FAIL("rejected INVALID+NONFINITE+RANGE %lu != injected %lu - on isolated sensors %lu", rej_bad, inj_total,
             injected_masked);
    }
    if (heap_calls != heap_before) {
        FAIL("the core made %lu heap calls", heap_calls - heap_before);
    }
    if (heap_end != heap_warm) {
        FAIL("heap in use grew from %lu to %lu bytes", heap_warm, heap_end);
    }
    if (check_rss && rss_warm > 0 && rss_end > rss_warm + 512) {
        FAIL("resident set grew from %ld KiB to %ld KiB", rss_warm, rss_end);
    }
    if (max_false >= 0 && (long)false_alarms > max_false) {
        FAIL("%lu false alarms > %ld", false_alarms, max_false);
    }

    printf("soak: %lu cycles in %.2f s (%.0f cycles/s), %lu thmb_step calls\n", cycles, secs,
           secs > 0.0 ? (double)cycles / secs : 0.0, calls);
    printf("soak: statuses: %lu OK, %lu THMB_ERR_DESIRED, %lu THMB_ERR_CYCLE_REPEAT; %lu cycle gaps\n", n_ok,
           n_desired, n_repeat, n_gaps);
    printf("soak: injected bad samples: %lu invalid, %lu non-finite, %lu out of range (%lu on isolated sensors)\n",
           injected[1], injected[2], injected[3], injected_masked);
    printf("soak: diag.rejected: invalid %lu, non-finite %lu, range %lu, isolated %lu; detections %lu\n",
           (unsigned long)d.rejected[1], (unsigned long)d.rejected[2], (unsigned long)d.rejected[3],
           (unsigned long)d.rejected[4], (unsigned long)d.detections);
    printf("soak: fault episodes %lu, detected %lu (latency mean %.1f, max %lu cycles), wrong isolation %lu, "
           "isolations on another joint during an episode %lu, false alarms (no fault injected) %lu, monitor resets "
           "%lu, plant restarts %lu\n",
           episodes, detected, detected ? (double)lat_sum / (double)detected : 0.0, lat_max, wrong,
           other_joint_alarms, false_alarms, resets, plant_resets);
    printf("soak: gaps of 1, 2, 5, 20 cycles after an isolation: %lu, the remaining sensor checked at the first "
           "sample after %lu (the others: its sample injected bad), state lost 0\n", iso_gaps, iso_gaps_checked);
    printf("soak: undetected by kind:");
    for (int i = 0; i < F_KINDS; i++) {
        printf(" %s %lu", fault_name[i], undetected_by_kind[i]);
    }
    printf("\nsoak: wrong isolation by fault (sensor faulted):");
    for (int i = 0; i < F_KINDS; i++) {
        printf(" %s enc %lu tach %lu", fault_name[i], wrong_by_kind[i][0], wrong_by_kind[i][1]);
    }
    printf("\nsoak: memory: RSS %ld KiB at 10 %%, %ld KiB at the end; heap in use %lu / %lu bytes; heap calls by "
           "the core: %lu\n", rss_warm, rss_end, heap_warm, heap_end, heap_calls - heap_before);
    if (failures != 0) {
        printf("soak: FAILED (%d violations)\n", failures);
        return 1;
    }
    printf("soak: OK: nothing lost, counters add up, no memory growth\n");
    return 0;
}

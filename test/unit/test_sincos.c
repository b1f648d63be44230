/*
 * test_sincos.c - error of the float sin/cos kernel of thmb_model_trig() (firmware/core/thmb_model.c) against
 * the host libm's double sin/cos of the same float argument.
 *
 *     test_sincos                 sampled sweep (make test-model): every 97th float of [0, pi] (1.1e7 floats),
 *                                 every float within 2^16 of 0+, pi/4, pi/2, 3pi/4, pi and 2^-12, every power of
 *                                 two and its neighbours, each also negated; about 1 s
 *     test_sincos --all [-j N]    every float of [-pi, pi] (2.16e9; float(pi) = pi + 8.7e-8 included), N threads
 *                                 (default 2); about 2 minutes on 2 cores (make sincos-sweep). The figures of
 *                                 docs/model.md come from it.
 *
 * The kernel is reached through the public thmb_model_trig(), q = {0, x, y}: s2, c2 are sin x, cos x and s3, c3
 * sin y, cos y (|x|, |y| <= pi are not wrapped). Error: |f - ref| / ulp(ref), ulp(ref) the spacing of floats at the
 * exact value (2^(e - 23) for ref in [2^e, 2^(e+1)), 2^-149 below FLT_MIN); ref = sin((double)x), which glibc gets
 * to within an ulp of double (2^-29 of a float ulp). The negative half is checked bit for bit: sin(-x) == -sin(x)
 * and cos(-x) == cos(x), so its errors are those of the positive half (the reference is odd/even exactly).
 *
 * Asserted: max error <= 1 ulp (sin and cos), |sin|, |cos| <= 1, |s^2 + c^2 - 1| <= 3 * 2^-24 (in double),
 * exact symmetry, sin(+-0) = +-0 with the sign, cos(+-0) = 1, every result finite.
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <float.h>
#include <math.h>
#include <pthread.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "thmb_model.h"

#define MAX_ULP 1.0
#define PYTH_MAX (3.0 / 16777216.0)
#define SAMPLE_STRIDE 97U
#define NEIGHBOURHOOD 65536U
#define MAX_THREADS 16

static int sweep_all = 0;
static int n_threads = 2;

static uint32_t bits_of(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return u;
}

static float float_of(uint32_t u)
{
    float x;
    memcpy(&x, &u, sizeof x);
    return x;
}

/* Spacing of floats at the exact value y. */
static double ulp_at(double y)
{
    int e;
    (void)frexp(fabs(y), &e); /* |y| = m 2^e, m in [0.5, 1) */
    return ldexp(1.0, (e - 24 < -149) ? -149 : e - 24);
}

typedef struct {
    double max_err[2]; /* sin, cos */
    float at[2];
    unsigned long long n;
    unsigned long long not_rounded[2]; /* result != the double reference rounded to float */
    unsigned long long glibc_differs;  /* result != glibc's sinf/cosf */
    double glibc_max_err[2];
    float max_abs;
    double max_pyth;
    unsigned long long asym; /* sin(-x) != -sin(x) or cos(-x) != cos(x), bitwise */
    unsigned long long nonfinite;
    unsigned long long status_bad;
} stats_t;

static void stats_init(stats_t *s)
{
    memset(s, 0, sizeof *s);
}

static void stats_merge(stats_t *d, const stats_t *s)
{
    for (int i = 0; i < 2; i++) {
        if (s->max_err[i] > d->max_err[i]) {
            d->max_err[i] = s->max_err[i];
            d->at[i] = s->at[i];
        }
        d->not_rounded[i] += s->not_rounded[i];
        d->glibc_max_err[i] = fmax(d->glibc_max_err[i], s->glibc_max_err[i]);
    }
    d->n += s->n;
    d->glibc_differs += s->glibc_differs;
    d->max_abs = fmaxf(d->max_abs, s->max_abs);
    d->max_pyth = fmax(d->max_pyth, s->max_pyth);
    d->asym += s->asym;
    d->nonfinite += s->nonfinite;
    d->status_bad += s->status_bad;
}

static void measure(stats_t *st, float x, float s, float c)
{
    const double ref[2] = {sin((double)x), cos((double)x)};
    const float got[2] = {s, c};
    const float lib[2] = {sinf(x), cosf(x)};
    st->n++;
    if (!isfinite(s) || !isfinite(c)) {
        st->nonfinite++;
        return;
    }
    for (int i = 0; i < 2; i++) {
        const double u = ulp_at(ref[i]);
        const double e = fabs((double)got[i] - ref[i]) / u;
        if (e > st->max_err[i]) {
            st->max_err[i] = e;
            st->at[i] = x;
        }
        st->glibc_max_err[i] = fmax(st->glibc_max_err[i], fabs((double)lib[i] - ref[i]) / u);
        if (bits_of(got[i]) != bits_of((float)ref[i])) {
            st->not_rounded[i]++;
        }
    }
    if ((bits_of(s) != bits_of(lib[0])) || (bits_of(c) != bits_of(lib[1]))) {
        st->glibc_differs++;
    }
    st->max_abs = fmaxf(st->max_abs, fmaxf(fabsf(s), fabsf(c)));
    st->max_pyth = fmax(st->max_pyth, fabs(((double)s * s + (double)c * c) - 1.0));
}

/* x and y (both >= 0; y measured only if use_y): errors, and the bitwise symmetry of -x and -y. */
static void check_pair(stats_t *st, float x, float y, int use_y)
{
    thmb_trig_t tp;
    thmb_trig_t tn;
    const float qp[THMB_NJ] = {0.0f, x, y};
    const float qn[THMB_NJ] = {0.0f, -x, -y};
    if ((thmb_model_trig(qp, &tp) != THMB_OK) || (thmb_model_trig(qn, &tn) != THMB_OK)) {
        st->status_bad++;
        return;
    }
    measure(st, x, tp.s[0], tp.c[0]);
    if (use_y) {
        measure(st, y, tp.s[1], tp.c[1]);
    }
    if ((bits_of(tn.s[0]) != (bits_of(tp.s[0]) ^ 0x80000000U)) || (bits_of(tn.c[0]) != bits_of(tp.c[0])) ||
        (bits_of(tn.s[1]) != (bits_of(tp.s[1]) ^ 0x80000000U)) || (bits_of(tn.c[1]) != bits_of(tp.c[1]))) {
        st->asym++;
    }
}

/* Floats with bit patterns lo, lo + stride, ... < hi (non-negative floats, <= float(pi)), two per call. */
static void sweep(stats_t *st, uint32_t lo, uint32_t hi, uint32_t stride)
{
    for (uint64_t b = lo; b < hi; b += 2ULL * stride) {
        const uint64_t b2 = b + stride;
        const int use_y = b2 < hi;
        check_pair(st, float_of((uint32_t)b), float_of((uint32_t)(use_y ? b2 : b)), use_y);
    }
}

typedef struct {
    uint32_t lo;
    uint32_t hi;
    uint32_t stride;
    stats_t st;
} job_t;

static void *job_run(void *arg)
{
    job_t *j = (job_t *)arg;
    stats_init(&j->st);
    sweep(&j->st, j->lo, j->hi, j->stride);
    return NULL;
}

/* The sweep of [0, float(pi)] with the given stride, interleaved over n_threads threads (thread i takes the
 * patterns i stride + n_threads stride m, so that every thread sees the whole range). */
static void sweep_threads(stats_t *st, uint32_t stride)
{
    const uint32_t top = bits_of(3.14159265358979f) + 1U; /* float(pi), included */
    job_t jobs[MAX_THREADS];
    pthread_t th[MAX_THREADS];
    for (int i = 0; i < n_threads; i++) {
        jobs[i].lo = (uint32_t)i * stride;
        jobs[i].hi = top;
        jobs[i].stride = (uint32_t)n_threads * stride;
        assert_int_equal(pthread_create(&th[i], NULL, job_run, &jobs[i]), 0);
    }
    for (int i = 0; i < n_threads; i++) {
        assert_int_equal(pthread_join(th[i], NULL), 0);
        stats_merge(st, &jobs[i].st);
    }
}

static void special_points(stats_t *st)
{
    const float centres[] = {0.0f, 0.785398163f, 1.57079633f, 2.35619449f, 3.14159265f, 2.44140625e-4f};
    const uint32_t top = bits_of(3.14159265358979f);
    for (size_t k = 0; k < sizeof centres / sizeof centres[0]; k++) {
        const uint32_t c = bits_of(centres[k]);
        const uint32_t lo = (c > NEIGHBOURHOOD) ? c - NEIGHBOURHOOD : 0U;
        const uint32_t hi = (c + NEIGHBOURHOOD < top) ? c + NEIGHBOURHOOD : top + 1U;
        sweep(st, lo, hi, 1U);
    }
    for (int e = -149; e <= 1; e++) { /* powers of two and their neighbours */
        const uint32_t c = bits_of(ldexpf(1.0f, e));
        sweep(st, (c > 3U) ? c - 3U : 0U, c + 4U, 1U);
    }
}

static void report(const char *what, const stats_t *st)
{
    printf("[ info     ] %s: %llu floats (and their negatives, bitwise symmetric): max error sin %.4f ulp "
           "(x = %.9g), cos %.4f ulp (x = %.9g)\n",
           what, st->n, st->max_err[0], (double)st->at[0], st->max_err[1], (double)st->at[1]);
    printf("[ info     ] %s: not correctly rounded: sin %llu (%.3f %%), cos %llu (%.3f %%); max |s|, |c| = %.9g; "
           "max |s^2 + c^2 - 1| = %.2f x 2^-24\n",
           what, st->not_rounded[0], 100.0 * (double)st->not_rounded[0] / (double)st->n, st->not_rounded[1],
           100.0 * (double)st->not_rounded[1] / (double)st->n, (double)st->max_abs, st->max_pyth * 16777216.0);
    printf("[ info     ] %s: host sinf/cosf for comparison: max error sin %.4f, cos %.4f ulp; this kernel differs "
           "from them for %llu floats (%.2f %%)\n",
           what, st->glibc_max_err[0], st->glibc_max_err[1], st->glibc_differs,
           100.0 * (double)st->glibc_differs / (double)st->n);
}

static void assert_stats(const stats_t *st)
{
    assert_int_equal(st->status_bad, 0);
    assert_int_equal(st->nonfinite, 0);
    assert_int_equal(st->asym, 0);
    assert_true(st->max_err[0] <= MAX_ULP);
    assert_true(st->max_err[1] <= MAX_ULP);
    assert_true(st->max_abs <= 1.0f);
    assert_true(st->max_pyth <= PYTH_MAX);
}

static void test_signed_zero_and_exact_points(void **state)
{
    (void)state;
    thmb_trig_t t;
    assert_int_equal(thmb_model_trig((const float[THMB_NJ]){0.0f, 0.0f, -0.0f}, &t), THMB_OK);
    assert_int_equal(bits_of(t.s[0]), 0x00000000U); /* sin(+0) = +0 */
    assert_int_equal(bits_of(t.s[1]), 0x80000000U); /* sin(-0) = -0 */
    assert_true(t.c[0] == 1.0f && t.c[1] == 1.0f);
    /* smallest subnormal: sin x = x */
    const float d = float_of(1U);
    assert_int_equal(thmb_model_trig((const float[THMB_NJ]){0.0f, d, -d}, &t), THMB_OK);
    assert_true(t.s[0] == d && t.s[1] == -d && t.c[0] == 1.0f && t.c[1] == 1.0f);
    /* +-float(pi/2): cos is the tiny pi/2 - x, sin is 1; +-float(pi): sin is pi - x, cos is -1 */
    const float h = 1.57079637f;
    const float p = 3.14159274f;
    assert_int_equal(thmb_model_trig((const float[THMB_NJ]){0.0f, h, p}, &t), THMB_OK);
    printf("[ info     ] sin/cos(float(pi/2)) = %.9g, %.9g (want 1, %.9g); sin/cos(float(pi)) = %.9g, %.9g "
           "(want %.9g, -1)\n",
           (double)t.s[0], (double)t.c[0], cos((double)h), (double)t.s[1], (double)t.c[1], sin((double)p));
    assert_true(t.s[0] == 1.0f && t.c[1] == -1.0f);
    assert_true(fabs((double)t.c[0] - cos((double)h)) <= 0.5 * ulp_at(cos((double)h)));
    assert_true(fabs((double)t.s[1] - sin((double)p)) <= 0.5 * ulp_at(sin((double)p)));
}

static void test_special_points(void **state)
{
    (void)state;
    stats_t st;
    stats_init(&st);
    special_points(&st);
    report("special points", &st);
    assert_stats(&st);
}

static void test_sweep(void **state)
{
    (void)state;
    stats_t st;
    stats_init(&st);
    sweep_threads(&st, sweep_all ? 1U : SAMPLE_STRIDE);
    report(sweep_all ? "every float in [0, pi]" : "every 97th float in [0, pi]", &st);
    assert_stats(&st);
}

int main(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--all") == 0) {
            sweep_all = 1;
        } else if ((strcmp(argv[i], "-j") == 0) && (i + 1 < argc)) {
            n_threads = atoi(argv[++i]);
            if ((n_threads < 1) || (n_threads > MAX_THREADS)) {
                fprintf(stderr, "test_sincos: -j takes 1..%d\n", MAX_THREADS);
                return 2;
            }
        } else {
            fprintf(stderr, "usage: test_sincos [--all] [-j N]\n");
            return 2;
        }
    }
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_signed_zero_and_exact_points),
        cmocka_unit_test(test_special_points),
        cmocka_unit_test(test_sweep),
    };
    return cmocka_run_group_tests_name(sweep_all ? "sincos (every float)" : "sincos (sampled)", tests, NULL, NULL);
}

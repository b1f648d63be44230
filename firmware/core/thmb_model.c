/*
 * thmb_model.c - the hand-written part of the robot model: argument checks, angle wrapping and trig,
 * a float sin/cos kernel, the public wrappers around the generated expressions (robots/<name>/gen/thmb_robot_gen.c),
 * and the NJ x NJ LDL^T solver.
 *
 * Validation is done once per public call, on a fast path of one compare per value; the slow path that tells
 * a NaN/Inf from an out-of-range value runs only on bad input. Core modules that have validated their
 * inputs themselves may call thmb_model_gen_*() directly (thmb_robot_gen.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_model.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

#include "thmb_robot_gen.h"

/* TIDY-DEVIATION(bugprone-suspicious-include): the generated model of the robot the core is built for,
 * robots/<ROBOT>/gen/thmb_robot_gen.c (found through -Irobots/<ROBOT>/gen, `make ROBOT=<name>`), is one translation
 * unit with this file: the robot is chosen by the include path alone, every build of the core compiles it with the
 * core's flags, and the wrappers below inline its small functions (thmb_model_gen_trig_fill()) */
/* NOLINTBEGIN(bugprone-suspicious-include) */
#include "thmb_robot_gen.c"
/* NOLINTEND(bugprone-suspicious-include) */

/* 2*pi = TWO_PI_A + TWO_PI_B + TWO_PI_C (Cody-Waite). TWO_PI_A = 201/32 has 8 significant bits, so k*TWO_PI_A is
 * exact for |k| <= 2^16, and x - k*TWO_PI_A is exact (Sterbenz); k*TWO_PI_B adds at most 1.5e-8 rad of rounding
 * for |k| <= 160 (|x| <= THMB_MODEL_Q_MAX), the final subtraction at most half an ulp of the result (1.2e-7). */
#define TWO_PI_A 6.28125f
#define TWO_PI_B 1.9353072e-3f
#define TWO_PI_C 1.0253132e-11f
#define INV_TWO_PI 0.15915494f
#define PI_F 3.1415927f

/* Constants of the sin/cos kernel (wrap_sincos()), printed by tools/gen_sincos.py (`--check` compares them with
 * these). pi/2 = SC_PIO2_1 + SC_PIO2_2 + SC_PIO2_3 to 1.1e-23 rad, each part the float nearest to what the
 * previous ones leave. sin r = r + r z S(z), cos r = 1 - z/2 + z^2 C(z), z = r^2, |r| <= pi/4 (+ 2^-20):
 * S(z) = S1 + S2 z + S3 z^2 + S4 z^3 and C(z) = C1 + C2 z + C3 z^2 are minimax (Remez) for the error relative to
 * sin r and cos r, their coefficients rounded to float one at a time (the higher ones refitted): approximation
 * error at most 1.6e-10 (sin) and 1.2e-10 (cos) relative, i.e. 0.003 ulp. docs/model.md gives the measured
 * error of the whole kernel over every float in [-pi, pi]. */
#define SC_TWO_OVER_PI 0.636619747f
#define SC_PIO2_1 1.57079637f
#define SC_PIO2_2 (-4.37113883e-08f)
#define SC_PIO2_3 (-1.71512451e-15f)
#define SC_S1 (-0.166666672f)
#define SC_S2 0.0083333794f
#define SC_S3 (-0.000198530644f)
#define SC_S4 2.83251006e-06f
#define SC_C1 0.0416666456f
#define SC_C2 (-0.00138873095f)
#define SC_C3 2.44323273e-05f
/* Below 2^-12, sin x rounds to x (x^2 / 6 < 2^-26): returning x keeps the sign of -0. */
#define SC_TINY 0.000244140625f

/* Full unrolling of the LDL^T's loops over the NJ <= 6 rows and of the trig loop over the dependent joints (a hint;
 * the same operations in the same order): with constant indices the values stay in registers, as in the former
 * hand-written 3x3 code. */
#if defined(__GNUC__) && !defined(__clang__) && (__GNUC__ >= 8)
#define LDLT_UNROLL _Pragma("GCC unroll 6")
#else
#define LDLT_UNROLL
#endif

/* Largest accepted |s|, |c| in a thmb_trig_t: wrap_sincos() gives [-1, 1]; the angle-sum products add rounding. */
#define TRIG_MAX 1.0001f

static bool is_finite(float x)
{
    return fabsf(x) <= FLT_MAX; /* false for NaN and +-Inf */
}

/* THMB_OK if every |v[i]| <= vmax; else THMB_ERR_NONFINITE if any is NaN/Inf, else THMB_ERR_RANGE. */
static thmb_status_t check_vec(const float *v, int n, float vmax)
{
    bool ok = true;
    for (int i = 0; i < n; i++) {
        ok = ok && (fabsf(v[i]) <= vmax);
    }
    thmb_status_t st = THMB_OK;
    if (!ok) {
        st = THMB_ERR_RANGE;
        for (int i = 0; i < n; i++) {
            if (!is_finite(v[i])) {
                st = THMB_ERR_NONFINITE;
            }
        }
    }
    return st;
}

static thmb_status_t check_trig(const thmb_trig_t *t)
{
    float v[THMB_TRIG_NFLOAT];
    for (int m = 0; m < THMB_NTRIG; m++) {
        v[m] = t->s[m];
        v[THMB_NTRIG + m] = t->c[m];
    }
#if THMB_NANG > 0
    for (int m = 0; m < THMB_NANG; m++) {
        v[(2 * THMB_NTRIG) + m] = t->sa[m];
        v[(2 * THMB_NTRIG) + THMB_NANG + m] = t->ca[m];
    }
#endif
    return check_vec(v, THMB_TRIG_NFLOAT, TRIG_MAX);
}

/* Combined check result: THMB_ERR_NONFINITE if either is, else the first non-OK of a and b. */
static thmb_status_t first_error(thmb_status_t a, thmb_status_t b)
{
    thmb_status_t st = a;
    if ((b == THMB_ERR_NONFINITE) || (a == THMB_OK)) {
        st = b;
    }
    return st;
}

static void zero(float *v, int n)
{
    for (int i = 0; i < n; i++) {
        v[i] = 0.0f;
    }
}

/* x wrapped to [-pi, pi] (to within 1e-6 rad at the ends), for |x| <= THMB_MODEL_Q_MAX. */
static float wrap_pi(float x)
{
    float r = x;
    if (fabsf(x) > PI_F) {
        const float kf = x * INV_TWO_PI; /* |kf| <= 160 */
        const float half = (kf >= 0.0f) ? 0.5f : -0.5f;
        const float kh = kf + half;
        const int32_t ki = (int32_t)kh; /* truncation: round(kf), half away from zero */
        const float k = (float)ki;
        r = ((x - (k * TWO_PI_A)) - (k * TWO_PI_B)) - (k * TWO_PI_C);
    }
    return r;
}

/*
 * *s = sin q, *c = cos q for |q| <= THMB_MODEL_Q_MAX: q is wrapped to x in [-pi, pi] (wrap_pi(); it can end up to
 * about 1e-6 beyond pi), then x = k pi/2 + r with k = round(x 2/pi), |k| <= 2 (it stays 2 up to |x| = 3.9),
 * and sin/cos of r by the polynomials above, swapped and negated by the quadrant k mod 4. Float + - * only,
 * no table, no branch besides the conditional selects (and wrap_pi()'s one). Odd/even exactly: sin(-x) = -sin x,
 * cos(-x) = cos x bit for bit, sin(-0) = -0 (the SC_TINY select). Measured error: docs/model.md.
 *   a = x - k PIO2_1 is exact: k PIO2_1 is exact (k is 0, +-1 or +-2), and where k != 0, |x| > 0.5, so x and
 *     k PIO2_1 are multiples of 2^-24 and so is a, with |a| < 1.
 *   rh + rl = a - k (PIO2_2 + PIO2_3) by a Fast2Sum of a and b = k PIO2_2 (exact), which is exact as a == 0 or
 *     |a| > |b|: for k = +-1 and |x| >= 1, x and PIO2_1 are multiples of 2^-23 > |b| = 4.4e-8; for k = +-1 and
 *     |x| < 1, |a| > 0.57; for k = +-2 (|x| > 2), x and 2 PIO2_1 are multiples of 2^-22 > |b| = 8.7e-8.
 *     rl also takes k PIO2_3 (its rounding is below 2^-70).
 *   sin(rh + rl) = sin rh + rl cos rh and cos(rh + rl) = cos rh - rl sin rh (|rl| <= ulp(rh) / 2, second order
 *     terms below 2^-48 relative); cos rh: w = 1 - z/2, whose rounding error ((1 - w) - z/2, exact by Sterbenz)
 *     goes back into the tail, as in fdlibm's __kernel_cosf.
 * Cost: 2 compares, 2 conversions, 36 FLOP, 2 conditional negations (+ wrap_pi(): 1 compare, 8 FLOP for |q| > pi).
 * Inlined (twice) into thmb_model_trig(): 43 cycles less on the M4 than two calls, for 340 B of flash.
 */
static inline void wrap_sincos(float q, float *s, float *c)
{
    const float x = wrap_pi(q);
    const float kf = x * SC_TWO_OVER_PI;
    const float half = (kf >= 0.0f) ? 0.5f : -0.5f;
    const float kh = kf + half;
    const int32_t ki = (int32_t)kh; /* truncation: round(kf), half away from zero */
    const float k = (float)ki;
    const float a = x - (k * SC_PIO2_1);
    const float b = k * SC_PIO2_2;
    const float rh = a - b;
    const float rl = ((a - rh) - b) - (k * SC_PIO2_3);
    const float z = rh * rh;
    const float hz = 0.5f * z;
    const float w = 1.0f - hz;
    const float ps = z * (SC_S1 + (z * (SC_S2 + (z * (SC_S3 + (z * SC_S4))))));
    const float pc = (z * z) * (SC_C1 + (z * (SC_C2 + (z * SC_C3))));
    const float sr = rh + ((rh * ps) + (rl * w));
    const float cr = w + ((((1.0f - w) - hz) + pc) - (rh * rl));
    /* quadrant n = k mod 4 (two's complement): sin x = sr, cr, -sr, -cr and cos x = cr, -sr, -cr, sr */
    const uint32_t n = (uint32_t)ki & 3U;
    const bool odd = (n & 1U) != 0U;
    const float sm = odd ? cr : sr;
    const float cm = odd ? sr : cr;
    const float sx = ((n & 2U) != 0U) ? -sm : sm;
    *s = (fabsf(x) < SC_TINY) ? x : sx;
    *c = (((n + 1U) & 2U) != 0U) ? -cm : cm;
}

const char *thmb_model_param_name(int j)
{
    const char *name = "";
    if ((j >= 0) && (j < THMB_NP)) {
        name = thmb_model_gen_param_names[j];
    }
    return name;
}

const char *thmb_model_xparam_name(int j)
{
    const char *name = "";
#if THMB_NX > 0
    if ((j >= 0) && (j < THMB_NX)) {
        name = thmb_model_gen_xparam_names[j];
    }
#else
    (void)j;
#endif
    return name;
}

const char *thmb_robot_name(void)
{
    return THMB_ROBOT_NAME;
}

static void trig_zero(thmb_trig_t *t)
{
    for (int m = 0; m < THMB_NTRIG; m++) {
        t->s[m] = 0.0f;
        t->c[m] = 0.0f;
    }
#if THMB_NANG > 0
    for (int m = 0; m < THMB_NANG; m++) {
        t->sa[m] = 0.0f;
        t->ca[m] = 0.0f;
    }
#endif
}

thmb_status_t thmb_model_trig(const float q[THMB_NJ], thmb_trig_t *out)
{
    thmb_status_t st = THMB_ERR_NULL;
    if (out != NULL) {
        if (q != NULL) {
            st = check_vec(q, THMB_NJ, THMB_MODEL_Q_MAX);
        }
        if (st == THMB_OK) {
            /* thmb_model_gen_qdep as a constant the compiler sees (the loop unrolls on it) */
            static const int qdep[THMB_NTRIG] = THMB_MODEL_GEN_QDEP;
            LDLT_UNROLL
            for (int m = 0; m < THMB_NTRIG; m++) {
                float sv = 0.0f;
                float cv = 0.0f;
                wrap_sincos(q[qdep[m]], &sv, &cv);
                out->s[m] = sv;
                out->c[m] = cv;
            }
            thmb_model_gen_trig_fill(out);
        } else {
            trig_zero(out);
        }
    }
    return st;
}

thmb_status_t thmb_model_trig_joint(const thmb_trig_t *base, int j, float qj, thmb_trig_t *out)
{
    thmb_status_t st = THMB_ERR_NULL;
    if (out != NULL) {
        if (base != NULL) {
            st = ((j >= 0) && (j < THMB_NJ)) ? check_vec(&qj, 1, THMB_MODEL_Q_MAX) : THMB_ERR_RANGE;
        }
        if (st == THMB_OK) {
            static const int qdep[THMB_NTRIG] = THMB_MODEL_GEN_QDEP;
            for (int m = 0; m < THMB_NTRIG; m++) { /* rolled: one kernel in the code, called at most once */
                float sv = base->s[m];
                float cv = base->c[m];
                if (qdep[m] == j) {
                    wrap_sincos(qj, &sv, &cv);
                }
                out->s[m] = sv;
                out->c[m] = cv;
            }
            thmb_model_gen_trig_fill(out);
        } else {
            trig_zero(out);
        }
    }
    return st;
}

/* Checks of thmb_model_regressor() and friends: t, qd, (qdd), (p). qdd or p may be NULL when not used. */
static thmb_status_t check_state(const thmb_trig_t *t, const float *qd, const float *qdd, const float *p)
{
    thmb_status_t st = check_trig(t);
    if (qd != NULL) {
        st = first_error(st, check_vec(qd, THMB_NJ, THMB_MODEL_QD_MAX));
    }
    if (qdd != NULL) {
        st = first_error(st, check_vec(qdd, THMB_NJ, THMB_MODEL_QDD_MAX));
    }
    if (p != NULL) {
        st = first_error(st, check_vec(p, THMB_NP, THMB_MODEL_P_MAX));
    }
    return st;
}

thmb_status_t thmb_model_regressor(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],
                                   float Y[THMB_NJ][THMB_NP])
{
    thmb_status_t st = THMB_ERR_NULL;
    if (Y != NULL) {
        if ((t != NULL) && (qd != NULL) && (qdd != NULL)) {
            st = check_state(t, qd, qdd, NULL);
        }
        zero(&Y[0][0], THMB_NJ * THMB_NP); /* the generated regressor writes only the row bands */
        if (st == THMB_OK) {
            thmb_model_gen_regressor(t, qd, qdd, Y);
        }
    }
    return st;
}

thmb_status_t thmb_model_inertia(const thmb_trig_t *t, const float p[THMB_NP], float M[THMB_NJ][THMB_NJ])
{
    thmb_status_t st = THMB_ERR_NULL;
    if (M != NULL) {
        if ((t != NULL) && (p != NULL)) {
            st = check_state(t, NULL, NULL, p);
        }
        if (st == THMB_OK) {
            thmb_model_gen_inertia(t, p, M);
        } else {
            zero(&M[0][0], THMB_NJ * THMB_NJ);
        }
    }
    return st;
}

thmb_status_t thmb_model_bias(const thmb_trig_t *t, const float qd[THMB_NJ], const float p[THMB_NP],
                              float N[THMB_NJ])
{
    thmb_status_t st = THMB_ERR_NULL;
    if (N != NULL) {
        if ((t != NULL) && (qd != NULL) && (p != NULL)) {
            st = check_state(t, qd, NULL, p);
        }
        if (st == THMB_OK) {
            thmb_model_gen_bias(t, qd, p, N);
        } else {
            zero(N, THMB_NJ);
        }
    }
    return st;
}

thmb_status_t thmb_model_torque(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],
                                const float p[THMB_NP], float tau[THMB_NJ])
{
    thmb_status_t st = THMB_ERR_NULL;
    if (tau != NULL) {
        if ((t != NULL) && (qd != NULL) && (qdd != NULL) && (p != NULL)) {
            st = check_state(t, qd, qdd, p);
        }
        if (st == THMB_OK) {
            float Y[THMB_NJ][THMB_NP];
            float tau0[THMB_NJ];
            zero(&Y[0][0], THMB_NJ * THMB_NP); /* the generated regressor writes only the row bands */
            thmb_model_gen_regressor(t, qd, qdd, Y);
            thmb_model_gen_known(t, qd, qdd, tau0);
            for (int i = 0; i < THMB_NJ; i++) {
                float acc = 0.0f;
                for (int j = 0; j < THMB_NP; j++) {
                    acc += Y[i][j] * p[j];
                }
                /* a row without known torque keeps the sum's bits (no + 0) */
                tau[i] = (fabsf(tau0[i]) > 0.0f) ? (acc + tau0[i]) : acc;
            }
        } else {
            zero(tau, THMB_NJ);
        }
    }
    return st;
}

/* LDL^T of the lower triangle of M: pivots piv[], inverse pivots inv[], multipliers L[i][k] (i > k). Column j:
 * u_ij = M_ij - sum_(k<j) l_ik u_jk (u_i0 = M_i0), l_ij = u_ij / d_j, d_j = M_jj - sum_(k<j) l_jk u_jk, each sum left
 * to right (for NJ = 3 the former ldlt3's operations in its order). Returns THMB_ERR_NOT_SPD at the first pivot that
 * is not in (0, FLT_MAX]; later pivots stay 0. NJ divisions. */
static inline thmb_status_t ldlt_factor(const float M[THMB_NJ][THMB_NJ], float piv[THMB_NJ], float inv[THMB_NJ],
                                        float L[THMB_NJ][THMB_NJ])
{
    float U[THMB_NJ][THMB_NJ]; /* U[i][k] = d_k l_ik */
    bool ok = true;
    LDLT_UNROLL
    for (int j = 0; j < THMB_NJ; j++) {
        if (ok) { /* after a failing pivot nothing more is read or written */
            float d = M[j][j];
            LDLT_UNROLL
            for (int k = 0; k < j; k++) {
                d -= L[j][k] * U[j][k];
            }
            piv[j] = d;
            ok = (d > 0.0f) && (d <= FLT_MAX);
            if (ok) {
                inv[j] = 1.0f / d;
                LDLT_UNROLL
                for (int i = j + 1; i < THMB_NJ; i++) {
                    float u = M[i][j];
                    LDLT_UNROLL
                    for (int k = 0; k < j; k++) {
                        u -= L[i][k] * U[j][k];
                    }
                    U[i][j] = u;
                    L[i][j] = u * inv[j];
                }
            }
        }
    }
    return ok ? THMB_OK : THMB_ERR_NOT_SPD;
}

/* The factors of one LDL^T (a struct: a const pointer to it reads them without a cast). */
typedef struct {
    float L[THMB_NJ][THMB_NJ]; /* multipliers l_ik, i > k */
    float inv[THMB_NJ];        /* 1 / d_i */
} ldlt_t;

/* v = L^-1 v (forward substitution, in place): v_i -= l_im v_m for m = 0..i-1, left to right. */
static inline void ldlt_forward(const ldlt_t *f, float v[THMB_NJ])
{
    LDLT_UNROLL
    for (int i = 1; i < THMB_NJ; i++) {
        float s = v[i];
        LDLT_UNROLL
        for (int m = 0; m < i; m++) {
            s -= f->L[i][m] * v[m];
        }
        v[i] = s;
    }
}

/* v = L^-T D^-1 v (in place): v_i = v_i / d_i - l_mi v_m for m = i+1..NJ-1, left to right, from the last row up. */
static inline void ldlt_back(const ldlt_t *f, float v[THMB_NJ])
{
    LDLT_UNROLL
    for (int i = THMB_NJ - 1; i >= 0; i--) {
        float s = v[i] * f->inv[i];
        LDLT_UNROLL
        for (int m = i + 1; m < THMB_NJ; m++) {
            s -= f->L[m][i] * v[m];
        }
        v[i] = s;
    }
}

/*
 * Column c of M^-1: thmb_ldlt_solve()'s substitutions with b = e_c, less the operations whose result is exact: the
 * products with e_c's zeros above its one (0 - l * 0 = +0: every l is finite after a successful factorisation),
 * y_c = 1 (1 * inv_c = inv_c) and the zero right-hand sides below it, which start as "0.0f - l_ic" (for l = +0 that
 * is +0, as the solve gives, where -l would be -0); above the diagonal the back substitution starts from
 * y_i inv_i = +0. Every entry has thmb_ldlt_solve()'s bits.
 */
static inline void ldlt_inv_column(const ldlt_t *f, int c, float x[THMB_NJ])
{
    LDLT_UNROLL
    for (int i = 0; i < THMB_NJ; i++) {
        x[i] = 0.0f;
    }
    LDLT_UNROLL
    for (int i = c + 1; i < THMB_NJ; i++) {
        float s = 0.0f - f->L[i][c];
        LDLT_UNROLL
        for (int m = c + 1; m < i; m++) {
            s -= f->L[i][m] * x[m];
        }
        x[i] = s;
    }
    LDLT_UNROLL
    for (int i = THMB_NJ - 1; i >= 0; i--) {
        float s = (i > c) ? (x[i] * f->inv[i]) : ((i == c) ? f->inv[i] : 0.0f);
        LDLT_UNROLL
        for (int m = i + 1; m < THMB_NJ; m++) {
            s -= f->L[m][i] * x[m];
        }
        x[i] = s;
    }
}

/* B (NJ x nrhs, row-major) = M^-1 B through the factors; returns the sum of the solution (NaN/Inf shows in it). */
static float ldlt_subst(const ldlt_t *f, float *B, int nrhs)
{
    float sum = 0.0f;
    for (int k = 0; k < nrhs; k++) {
        float v[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            v[i] = B[(i * nrhs) + k];
        }
        ldlt_forward(f, v);
        ldlt_back(f, v);
        float s = v[0];
        for (int i = 0; i < THMB_NJ; i++) {
            B[(i * nrhs) + k] = v[i];
            s += (i > 0) ? v[i] : 0.0f;
        }
        sum += s;
    }
    return sum;
}

thmb_status_t thmb_ldlt_solve(const float M[THMB_NJ][THMB_NJ], float *B, int nrhs, float d[THMB_NJ])
{
    thmb_status_t st = THMB_ERR_NULL;
    float piv[THMB_NJ];
    ldlt_t f;
    for (int i = 0; i < THMB_NJ; i++) {
        piv[i] = 0.0f; /* the pivots past a failing one (and all after THMB_ERR_NULL/RANGE) stay 0 */
        for (int k = 0; k < THMB_NJ; k++) {
            f.L[i][k] = 0.0f; /* only l_ik, i > k, are read (not on the step's path: the step uses the inverse) */
        }
    }
    if ((M != NULL) && (B != NULL)) {
        st = THMB_ERR_RANGE;
        if ((nrhs >= 1) && (nrhs <= THMB_NP)) {
            st = ldlt_factor(M, piv, f.inv, f.L);
            /* A NaN/Inf in B, or an overflow through a tiny pivot, shows in the sum of the solution (NaN or Inf). */
            if ((st == THMB_OK) && !is_finite(ldlt_subst(&f, B, nrhs))) {
                st = THMB_ERR_NONFINITE;
            }
            if (st != THMB_OK) {
                zero(B, THMB_NJ * nrhs);
            }
        }
    }
    if (d != NULL) {
        for (int i = 0; i < THMB_NJ; i++) {
            d[i] = piv[i];
        }
    }
    return st;
}

thmb_status_t thmb_ldlt_inverse(const float M[THMB_NJ][THMB_NJ], float Minv[THMB_NJ][THMB_NJ])
{
    thmb_status_t st = THMB_ERR_NULL;
    if ((M != NULL) && (Minv != NULL)) {
        float piv[THMB_NJ];
        ldlt_t f;
        st = ldlt_factor(M, piv, f.inv, f.L);
        if (st == THMB_OK) {
            float sum = 0.0f;
            LDLT_UNROLL
            for (int c = 0; c < THMB_NJ; c++) {
                float x[THMB_NJ];
                ldlt_inv_column(&f, c, x);
                float s = x[0];
                LDLT_UNROLL
                for (int i = 0; i < THMB_NJ; i++) {
                    Minv[i][c] = x[i];
                    s += (i > 0) ? x[i] : 0.0f;
                }
                sum += s; /* the same finiteness check, on the same sum, as thmb_ldlt_solve() */
            }
            if (!is_finite(sum)) {
                st = THMB_ERR_NONFINITE;
            }
        }
        if (st != THMB_OK) {
            zero(&Minv[0][0], THMB_NJ * THMB_NJ);
        }
    }
    return st;
}


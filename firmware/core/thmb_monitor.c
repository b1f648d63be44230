/*
 * thmb_monitor.c - the fixed-step adaptive-threshold sensor fault monitor (thmb.h is the manual,
 * docs/method.md the derivation of every bound used here).
 *
 * Structure of one thmb_step() (input at sample k+1, state of sample k):
 *   1. argument, cycle and desired-sample checks;
 *   2. per joint: classify the two samples, run the tests against the bounds predicted at k
 *      (one-step, envelope, window), persistence, isolation;
 *   3. per joint: the validated state at k+1 (measured or substituted) and the controller's values;
 *   4. once: the model at the validated state (M^, Y, one LDL^T, X = M^-1 Y) and the forcing bounds;
 *   5. per joint: the bounds for k+2 (stored), envelope and window bookkeeping, the output.
 *
 * Single precision only, no heap, no recursion, no VLA, no function pointers; every loop has a constant bound.
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb.h"

#include <float.h>
#include <math.h>
#include <stddef.h>

#include "thmb_model_gen.h"

/* ---- constants ------------------------------------------------------------------------------------------- */

#define THMB_MAGIC 0x544D4231U /* "TMB1": set by a successful thmb_init() */

/* Relative rounding allowance added to every statistic: 8 unit roundoffs of the magnitudes involved. A statistic
 * is at most 6 float operations on its inputs; each adds at most eps/2 of the running magnitude, so 8 eps of the
 * sum of magnitudes dominates (docs/method.md, "rounding"). */
#define RND (8.0f * FLT_EPSILON)
/* Relative inflation of a computed sum of non-negative bound terms (covers its own rounding). */
#define BND_UP (1.0f + (16.0f * FLT_EPSILON))

#define EPS_MAX 0.5f          /* largest accepted ||M^-1 (M - M^)||_inf; above it the model falls back */
#define F_FALLBACK 1.0e4f     /* acceleration bound assumed after a model fallback [rad/s^2] */
#define J_FALLBACK 1.0e6f     /* jerk bound assumed after a model fallback [rad/s^3] */

#define THMB_TWO_PI 6.2831853f
#define SQRT3 1.7320508f

/* Limits of configuration values (beyond them the float arithmetic of the bounds is not meaningful). */
#define CFG_ENC_RES_MAX 0.1f   /* rad */
#define CFG_TACH_MAX 10.0f     /* rad/s */
#define CFG_TAU_MAX 1.0e3f     /* N m */
#define CFG_JERK_MAX 1.0e7f    /* rad/s^3 */
#define CFG_FIXED_MAX 1.0e3f   /* rad, rad/s */
#define CFG_Q_LIMIT_MAX (THMB_MODEL_Q_MAX / 4.0f)
#define CFG_QD_LIMIT_MAX (THMB_MODEL_QD_MAX / 4.0f)
#define CFG_QDD_LIMIT_MAX (THMB_MODEL_QDD_MAX / 10.0f)
#define CFG_GAIN_MAX 1.0e8f

/* Model-constant sampling: 5 x 5 points over (q2, q3) recover every trigonometric polynomial of degree <= 2 in
 * each angle exactly (the inertia, Coriolis and gravity terms of a 3-R arm are of that degree). */
#define NGRID 5
#define NENT 27 /* 6 inertia entries + 3 gravity + 3 x 6 Coriolis coefficients per parameter set */
#define INV_NGRID2 0.04f /* 1 / (NGRID * NGRID), exact enough: the DFT pad covers its rounding */

/* Full unrolling of the short fixed-count loops of the step (a hint; no effect on the result: the same operations
 * in the same order). gcc -O2 leaves them rolled; unrolled, the per-joint bounds cost 544 fewer cycles per step on
 * the Cortex-M4 for 1.4 KB of flash, the row sums of X 102 fewer for 1.4 KB (docs/benchmarks.md, "Sizes"). */
#if defined(__GNUC__) && !defined(__clang__) && (__GNUC__ >= 8)
#define THMB_UNROLL3 _Pragma("GCC unroll 3")
#define THMB_UNROLL9 _Pragma("GCC unroll 9")
#else
#define THMB_UNROLL3
#define THMB_UNROLL9
#endif

/* ---- small helpers ----------------------------------------------------------------------------------------- */

/* Matrices wrapped in structs: a const pointer to the struct gives a read-only array without a cast (C99). */
typedef struct {
    float a[THMB_NJ][THMB_NJ];
} mat3_t;

typedef struct {
    float a[THMB_NJ][THMB_NP];
} mat39_t;

static bool fin(float x)
{
    return fabsf(x) <= FLT_MAX; /* false for NaN and +-Inf */
}

static float maxf(float a, float b)
{
    return (a > b) ? a : b;
}

static float minf(float a, float b)
{
    return (a < b) ? a : b;
}

/* x if finite, else 0 (outputs are always finite). */
static float finite_or0(float x)
{
    return fin(x) ? x : 0.0f;
}

static uint32_t popcount32(uint32_t x)
{
    uint32_t v = x - ((x >> 1U) & 0x55555555U);
    v = (v & 0x33333333U) + ((v >> 2U) & 0x33333333U);
    v = (v + (v >> 4U)) & 0x0F0F0F0FU;
    return (v * 0x01010101U) >> 24U;
}

static bool all_finite(const float *v, int n)
{
    bool ok = true;
    for (int i = 0; i < n; i++) {
        ok = ok && fin(v[i]);
    }
    return ok;
}

/* ---- defaults ---------------------------------------------------------------------------------------------- */

void thmb_config_default(thmb_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    cfg->dt_s = 1.0e-3f;
    for (int i = 0; i < THMB_NJ; i++) {
        cfg->kp[i] = 400.0f;
        cfg->kd[i] = 40.0f;
        cfg->enc_res_rad[i] = 1.0e-4f;
        cfg->tach_noise[i] = 5.0e-4f;
        cfg->tau_margin[i] = 0.02f;
        cfg->jerk_bound[i] = 10.0f;
        cfg->q_limit[i] = THMB_TWO_PI;
        cfg->qd_limit[i] = 10.0f;
        cfg->qdd_limit[i] = 200.0f;
        cfg->fixed_pos[i] = 2.0e-4f;
        cfg->fixed_vel[i] = 2.0e-3f;
    }
    /* dropped products of inertia: |dtau_i| <= a_i max|qdd| + b_i max|qd|^2 (docs/model.md section 5), x 1.25 */
    cfg->tau_margin_acc[0] = 0.025f;
    cfg->tau_margin_acc[1] = 0.010f;
    cfg->tau_margin_acc[2] = 0.006f;
    cfg->tau_margin_vel2[0] = 0.045f;
    cfg->tau_margin_vel2[1] = 0.010f;
    cfg->tau_margin_vel2[2] = 0.002f;
    for (int j = 0; j < THMB_NP; j++) {
        cfg->p_est[j] = thmb_model_p_akb[j];
        cfg->dp[j] = 0.003f;
    }
    cfg->budget_cycles = 0U;
    cfg->window_steps = 200U;
    cfg->mode = (uint8_t)THMB_BOUND_BOX;
    cfg->persist_k = 1U;
    cfg->persist_n = 1U;
    cfg->substitution = true;
}

/* ---- envelope design (thmb_init) ----------------------------------------------------------------------------- */

/* Largest singular value of a 2x2 matrix, stable closed form: (|z1| + |z2|) / 2. */
static float sv_max2(float a, float b, float c, float d)
{
    const float s1 = a + d;
    const float t1 = c - b;
    const float s2 = a - d;
    const float t2 = b + c;
    return 0.5f * (sqrtf((s1 * s1) + (t1 * t1)) + sqrtf((s2 * s2) + (t2 * t2)));
}

/*
 * One candidate P-norm: solve (A/r)^T P (A/r) - P = -Q in the scaled state (e, ed / wn), factor P = W^T W and
 * evaluate the norm's constants. Returns false when P is not SPD or rho >= 1.
 */
static bool pnorm_candidate(const float A[2][2], float r, float qs, float qc, float dt, float wn, thmb_pnorm_t *pn)
{
    /* Scaled transition As = S^-1 A S, S = diag(1, wn); input Gs = S^-1 Gamma. */
    const float as11 = A[0][0];
    const float as12 = A[0][1] * wn;
    const float as21 = A[1][0] / wn;
    const float as22 = A[1][1];
    const float ir = 1.0f / r;
    const float a = as11 * ir;
    const float b = as12 * ir;
    const float c = as21 * ir;
    const float d = as22 * ir;
    /* Unknowns x = p11, y = p12, z = p22:
     *   (a^2 - 1) x + 2ac y + c^2 z = -1
     *   ab x + (ad + bc - 1) y + cd z = -qc*qs
     *   b^2 x + 2bd y + (d^2 - 1) z = -qs^2 */
    float m[3][4] = {
        {(a * a) - 1.0f, 2.0f * a * c, c * c, -1.0f},
        {a * b, ((a * d) + (b * c)) - 1.0f, c * d, -qc * qs},
        {b * b, 2.0f * b * d, (d * d) - 1.0f, -(qs * qs)},
    };
    /* Gaussian elimination with partial pivoting (fixed 3x3). */
    for (int col = 0; col < 3; col++) {
        int piv = col;
        for (int rr = col + 1; rr < 3; rr++) {
            if (fabsf(m[rr][col]) > fabsf(m[piv][col])) {
                piv = rr;
            }
        }
        if (piv != col) {
            for (int k = 0; k < 4; k++) {
                const float tmp = m[col][k];
                m[col][k] = m[piv][k];
                m[piv][k] = tmp;
            }
        }
        if (!(fabsf(m[col][col]) > 1.0e-30f)) {
            return false;
        }
        const float inv = 1.0f / m[col][col];
        for (int rr = col + 1; rr < 3; rr++) {
            const float f = m[rr][col] * inv;
            for (int k = col; k < 4; k++) {
                m[rr][k] -= f * m[col][k];
            }
        }
    }
    const float z = m[2][3] / m[2][2];
    const float y = (m[1][3] - (m[1][2] * z)) / m[1][1];
    const float x = ((m[0][3] - (m[0][2] * z)) - (m[0][1] * y)) / m[0][0];
    if (!(fin(x) && fin(y) && fin(z)) || !(x > 0.0f)) {
        return false;
    }
    /* Normalise (the bound is invariant to a scale of P) and factor P = W^T W, W upper triangular. */
    const float w11 = sqrtf(x);
    const float w12 = y / w11;
    const float r22 = z - (w12 * w12);
    if (!(r22 > 0.0f)) {
        return false;
    }
    const float w22 = sqrtf(r22);
    /* normalised so that W11 = 1 (the bound is invariant to a scale of P) */
    const float s = 1.0f / w11;
    const float W11 = 1.0f;
    const float W12 = w12 * s;
    const float W22 = w22 * s;
    const float iW11 = 1.0f;
    const float iW22 = 1.0f / W22;
    const float iW12 = -W12 * iW22;
    /* Mt = W As W^-1 */
    const float t11 = (W11 * as11) + (W12 * as21);
    const float t12 = (W11 * as12) + (W12 * as22);
    const float t21 = W22 * as21;
    const float t22 = W22 * as22;
    const float m11 = t11 * iW11;
    const float m12 = (t11 * iW12) + (t12 * iW22);
    const float m21 = t21 * iW11;
    const float m22 = (t21 * iW12) + (t22 * iW22);
    /* Rounding margin: 16 eps times the Frobenius norm of |W| |As| |W^-1|. */
    const float u11 = (fabsf(W11) * fabsf(as11)) + (fabsf(W12) * fabsf(as21));
    const float u12 = (fabsf(W11) * fabsf(as12)) + (fabsf(W12) * fabsf(as22));
    const float u21 = fabsf(W22) * fabsf(as21);
    const float u22 = fabsf(W22) * fabsf(as22);
    const float v11 = u11 * fabsf(iW11);
    const float v12 = (u11 * fabsf(iW12)) + (u12 * fabsf(iW22));
    const float v21 = u21 * fabsf(iW11);
    const float v22 = (u21 * fabsf(iW12)) + (u22 * fabsf(iW22));
    const float fro = sqrtf((v11 * v11) + (v12 * v12) + (v21 * v21) + (v22 * v22));
    const float rho = (sv_max2(m11, m12, m21, m22) + (16.0f * FLT_EPSILON * fro)) * (1.0f + (4.0f * FLT_EPSILON));
    if (!(rho < 1.0f)) {
        return false;
    }
    const float g1 = 0.5f * dt * dt;
    const float g2 = dt / wn;
    const float wg1 = (W11 * g1) + (W12 * g2);
    const float wg2 = W22 * g2;
    pn->w11 = W11;
    pn->w12 = W12;
    pn->w22 = W22;
    pn->rho = rho;
    pn->gam = sqrtf((wg1 * wg1) + (wg2 * wg2)) * (1.0f + (8.0f * FLT_EPSILON));
    /* position: |x1| <= ||row 1 of W^-1|| ||W xs||; velocity: |x2| = wn |xs2| <= wn ||row 2 of W^-1|| ||W xs|| */
    pn->proj = sqrtf((iW11 * iW11) + (iW12 * iW12)) * (1.0f + (8.0f * FLT_EPSILON));
    pn->nq = fabsf(W11) * (1.0f + (8.0f * FLT_EPSILON));
    pn->nv = (sqrtf((W12 * W12) + (W22 * W22)) / wn) * (1.0f + (8.0f * FLT_EPSILON));
    return true;
}

/* Search over (r, Q): keeps the design minimising the position bound and the one minimising the velocity bound. */
static bool envelope_search(const float A[2][2], float rho_phi, float dt, float wn, thmb_env_const_t *env)
{
    static const float fr[11] = {0.02f, 0.05f, 0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f, 0.7f, 0.8f, 0.9f};
    static const float qsv[9] = {0.03f, 0.1f, 0.3f, 0.6f, 1.0f, 1.7f, 3.0f, 10.0f, 30.0f};
    static const float qcv[7] = {-0.9f, -0.6f, -0.3f, 0.0f, 0.3f, 0.6f, 0.9f};
    float best_pos = FLT_MAX;
    float best_vel = FLT_MAX;
    bool found = false;
    for (int n = 0; n < (11 * 9 * 7); n++) {
        const float r = rho_phi + ((1.0f - rho_phi) * fr[n / 63]);
        thmb_pnorm_t pn;
        if ((r < 1.0f) && pnorm_candidate(A, r, qsv[(n / 7) % 9], qcv[n % 7], dt, wn, &pn)) {
            const float ss = pn.gam / (1.0f - pn.rho);
            const float bp = pn.proj * ss;
            const float bv = (wn / pn.w22) * ss;
            if (bp < best_pos) {
                best_pos = bp;
                env->pos = pn;
                found = true;
            }
            if (bv < best_vel) {
                best_vel = bv;
                env->vel = pn;
                env->vel.proj = (wn / pn.w22) * (1.0f + (8.0f * FLT_EPSILON));
            }
        }
    }
    return found;
}

/*
 * Envelope design of one joint: Schur test of the ZOH error transition, then a search over (r, Q) of the
 * discrete Lyapunov P-norms, keeping the one that minimises the steady-state position bound and the one that
 * minimises the velocity bound (docs/method.md, "envelope").
 */
static thmb_status_t envelope_design(float dt, float kp, float kd, thmb_env_const_t *env)
{
    const float p11 = 1.0f - (0.5f * dt * dt * kp);
    const float p12 = dt - (0.5f * dt * dt * kd);
    const float p21 = -dt * kp;
    const float p22 = 1.0f - (dt * kd);
    env->phi[0][0] = p11;
    env->phi[0][1] = p12;
    env->phi[1][0] = p21;
    env->phi[1][1] = p22;
    const float tr = p11 + p22;
    const float det = (p11 * p22) - (p12 * p21);
    /* Jury: |det| < 1 and |tr| < 1 + det */
    if (!((fabsf(det) < 1.0f) && (fabsf(tr) < (1.0f + det)))) {
        return THMB_ERR_CFG_UNSTABLE;
    }
    const float disc = (tr * tr) - (4.0f * det);
    float rho_phi = 0.0f;
    if (disc < 0.0f) {
        rho_phi = sqrtf(det);
    } else {
        const float sq = sqrtf(disc);
        rho_phi = maxf(fabsf(0.5f * (tr + sq)), fabsf(0.5f * (tr - sq)));
    }
    if (!(rho_phi < 1.0f)) {
        return THMB_ERR_CFG_UNSTABLE;
    }
    const float A[2][2] = {{p11, p12}, {p21, p22}};
    return envelope_search(A, rho_phi, dt, sqrtf(kp), env) ? THMB_OK : THMB_ERR_CFG_UNSTABLE;
}

/* ---- model constants (thmb_init) ------------------------------------------------------------------------------ */

/* Bounds of one trigonometric polynomial from its 5x5 samples (exact 2-D DFT, degree <= 2 per angle). */
typedef struct {
    float c00; /* mean */
    float s;   /* sum of |coefficients|, >= sup |T| */
    float h;   /* s - |c00|, >= sup |T - c00| */
    float d;   /* sum (|m| + |n|) |c_mn|, >= sup |dT/dq2| + sup |dT/dq3| */
} trig_bound_t;

/* One complex 2-D DFT coefficient c_(mi, ni) of the 5x5 samples, frequencies mi, ni in 0..4 (= m mod 5). */
static float dft_mag(const float smp[NGRID * NGRID], const float cs[NGRID], const float sn[NGRID], int mi, int ni,
                     float *re_out)
{
    float re = 0.0f;
    float im = 0.0f;
    for (int p = 0; p < (NGRID * NGRID); p++) {
        const int a = p / NGRID;
        const int b = p % NGRID;
        const int k = ((mi * a) + (ni * b)) % NGRID;
        re += smp[p] * cs[k];
        im -= smp[p] * sn[k];
    }
    re *= INV_NGRID2;
    im *= INV_NGRID2;
    *re_out = re;
    return sqrtf((re * re) + (im * im));
}

static trig_bound_t dft_bound(const float smp[NGRID * NGRID], const float cs[NGRID], const float sn[NGRID])
{
    trig_bound_t tb = {0.0f, 0.0f, 0.0f, 0.0f};
    float amax = 0.0f;
    for (int i = 0; i < (NGRID * NGRID); i++) {
        amax = maxf(amax, fabsf(smp[i]));
    }
    for (int c = 0; c < (NGRID * NGRID); c++) {
        const int mi = c / NGRID;
        const int ni = c % NGRID;
        float re = 0.0f;
        const float mag = dft_mag(smp, cs, sn, mi, ni, &re);
        /* |m|, |n| of the frequencies -2..2 */
        int am = mi;
        int an = ni;
        if (mi > 2) {
            am = NGRID - mi;
        }
        if (ni > 2) {
            an = NGRID - ni;
        }
        tb.s += mag;
        tb.d += ((float)am + (float)an) * mag;
        if (c == 0) {
            tb.c00 = re;
        } else {
            tb.h += mag;
        }
    }
    /* rounding of the samples and of the 25-term sums: 1e-4 relative plus 1e-4 of the largest sample */
    const float pad = 1.0e-4f * amax;
    tb.s = (tb.s * 1.0001f) + pad;
    tb.h = (tb.h * 1.0001f) + pad;
    tb.d = (tb.d * 1.0001f) + (4.0f * pad);
    return tb;
}

/*
 * Samples of the 27 model entries for the parameter vector w over the 5x5 grid, into smp[entry][point]:
 *   entries 0..5   M_lk (lk = 00, 01, 02, 11, 12, 22) of sum_j w_j dM/dp_j   (Ia3 excluded)
 *   entries 6..8   gravity g_l
 *   entries 9..26  Coriolis coefficient G_l,jk (l major; jk = 00, 11, 22, 01, 02, 12) of N - g = sum G qd_j qd_k
 */
/* Row l of Y times w. */
static float row_dot(const float row[THMB_NP], const float w[THMB_NP])
{
    float acc = 0.0f;
    for (int j = 0; j < THMB_NP; j++) {
        acc += row[j] * w[j];
    }
    return acc;
}

/* The 27 entries at one grid point (see model_samples). */
static void model_samples_point(const float w[THMB_NP], const thmb_trig_t *t, int pt, float smp[NENT][NGRID * NGRID])
{
    static const int pair_j[3] = {0, 0, 1};
    static const int pair_k[3] = {1, 2, 2};
    static const int mrow[6] = {0, 0, 0, 1, 1, 2};
    static const int mcol[6] = {0, 1, 2, 1, 2, 2};
    const float zero3[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    float Y[THMB_NJ][THMB_NP];
    float g[THMB_NJ];
    float col[THMB_NJ][THMB_NJ]; /* col[k][l] = M_lk */
    float qv[THMB_NJ][THMB_NJ];  /* qv[k][l] = G_l,kk = Q_l(e_k) */
    thmb_model_gen_regressor(t, zero3, zero3, Y);
    for (int l = 0; l < THMB_NJ; l++) {
        g[l] = row_dot(Y[l], w);
        smp[6 + l][pt] = g[l];
    }
    for (int k = 0; k < THMB_NJ; k++) {
        float e[THMB_NJ] = {0.0f, 0.0f, 0.0f};
        e[k] = 1.0f;
        thmb_model_gen_regressor(t, zero3, e, Y);
        for (int l = 0; l < THMB_NJ; l++) {
            col[k][l] = row_dot(Y[l], w) - g[l];
        }
        thmb_model_gen_regressor(t, e, zero3, Y);
        for (int l = 0; l < THMB_NJ; l++) {
            qv[k][l] = row_dot(Y[l], w) - g[l];
            smp[9 + (6 * l) + k][pt] = qv[k][l];
        }
    }
    for (int ent = 0; ent < 6; ent++) {
        smp[ent][pt] = col[mcol[ent]][mrow[ent]];
    }
    for (int pr = 0; pr < 3; pr++) {
        float e[THMB_NJ] = {0.0f, 0.0f, 0.0f};
        e[pair_j[pr]] = 1.0f;
        e[pair_k[pr]] = 1.0f;
        thmb_model_gen_regressor(t, e, zero3, Y);
        for (int l = 0; l < THMB_NJ; l++) {
            smp[9 + (6 * l) + 3 + pr][pt] = ((row_dot(Y[l], w) - g[l]) - qv[pair_j[pr]][l]) - qv[pair_k[pr]][l];
        }
    }
}

/*
 * Samples of the 27 model entries for the parameter vector w over the 5x5 grid, into smp[entry][point]:
 *   entries 0..5   M_lk (lk = 00, 01, 02, 11, 12, 22) of sum_j w_j dM/dp_j   (Ia3 excluded)
 *   entries 6..8   gravity g_l
 *   entries 9..26  Coriolis coefficient G_l,jk (l major; jk = 00, 11, 22, 01, 02, 12) of N - g = sum G qd_j qd_k
 * q2 = 2 pi a / 5, q3 = 2 pi b / 5: sin / cos from the tables, the angle sums by index (exact table values).
 */
static void model_samples(const float w[THMB_NP], const float cs[NGRID], const float sn[NGRID],
                          float smp[NENT][NGRID * NGRID])
{
    for (int pt = 0; pt < (NGRID * NGRID); pt++) {
        const int a = pt / NGRID;
        const int b = pt % NGRID;
        thmb_trig_t t;
        t.s2 = sn[a];
        t.c2 = cs[a];
        t.s3 = sn[b];
        t.c3 = cs[b];
        t.s23 = sn[(a + b) % NGRID];
        t.c23 = cs[(a + b) % NGRID];
        model_samples_point(w, &t, pt, smp);
    }
}

/* Per-row accumulators of the model constants. */
typedef struct {
    float dm[THMB_NJ][THMB_NJ]; /* derivative bounds of M entries */
    float sm[THMB_NJ][THMB_NJ]; /* sup bounds of M entries */
    float cm[THMB_NJ][THMB_NJ]; /* means of M entries */
    float hm[THMB_NJ][THMB_NJ]; /* sup |M - mean| */
    float dg[THMB_NJ];
    float dgam[THMB_NJ];
    float sgam[THMB_NJ];
} model_acc_t;

/* Adds scale x the bounds of parameter vector w to acc (scale 1 for p_est, dp_j for the unit vector e_j). */
static void model_accumulate(const float w[THMB_NP], float scale, float smp[NENT][NGRID * NGRID],
                             const float cs[NGRID], const float sn[NGRID], model_acc_t *acc)
{
    static const int mrow[6] = {0, 0, 0, 1, 1, 2};
    static const int mcol[6] = {0, 1, 2, 1, 2, 2};
    model_samples(w, cs, sn, smp);
    for (int ent = 0; ent < NENT; ent++) {
        const trig_bound_t tb = dft_bound(smp[ent], cs, sn);
        if (ent < 6) {
            const int l = mrow[ent];
            const int k = mcol[ent];
            acc->dm[l][k] += scale * tb.d;
            acc->sm[l][k] += scale * tb.s;
            acc->cm[l][k] += scale * tb.c00;
            acc->hm[l][k] += scale * tb.h;
            if (l != k) {
                acc->dm[k][l] += scale * tb.d;
                acc->sm[k][l] += scale * tb.s;
                acc->cm[k][l] += scale * tb.c00;
                acc->hm[k][l] += scale * tb.h;
            }
        } else if (ent < 9) {
            acc->dg[ent - 6] += scale * tb.d;
        } else {
            const int l = (ent - 9) / 6;
            acc->dgam[l] += scale * tb.d;
            acc->sgam[l] += scale * tb.s;
        }
    }
}

static void acc_zero(model_acc_t *acc)
{
    for (int l = 0; l < THMB_NJ; l++) {
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] = 0.0f;
            acc->sm[l][k] = 0.0f;
            acc->cm[l][k] = 0.0f;
            acc->hm[l][k] = 0.0f;
        }
        acc->dg[l] = 0.0f;
        acc->dgam[l] = 0.0f;
        acc->sgam[l] = 0.0f;
    }
}

static void trig_tables(float cs[NGRID], float sn[NGRID])
{
    for (int a = 0; a < NGRID; a++) {
        /* the model's own sine/cosine (the same bits on every target), of angles in [0, pi] only: the grid's upper
         * half is the mirror 2 pi - x (cos even, sin odd), exact, where wrapping x > pi to x - 2 pi in float would
         * cost an absolute error of about ulp(2 pi) */
        const int am = (a <= (NGRID / 2)) ? a : (NGRID - a);
        const float q[THMB_NJ] = {0.0f, (THMB_TWO_PI * (float)am) / (float)NGRID, 0.0f};
        thmb_trig_t t;
        (void)thmb_model_trig(q, &t); /* cannot fail: the angle is finite and in [0, pi] */
        cs[a] = t.c2;
        sn[a] = (a <= (NGRID / 2)) ? t.s2 : -t.s2;
    }
}

/* p_est part: sensitivity constants and the Gershgorin lower bound of the eigenvalues of M^(q) over all q. */
static thmb_status_t model_constants_est(const thmb_config_t *cfg, model_acc_t *acc, float *lambda_lo)
{
    float smp[NENT][NGRID * NGRID];
    float cs[NGRID];
    float sn[NGRID];
    trig_tables(cs, sn);
    acc_zero(acc);
    model_accumulate(cfg->p_est, 1.0f, smp, cs, sn, acc);
    acc->cm[2][2] += thmb_model_ia3; /* constant: changes no derivative */
    float lo = FLT_MAX;
    for (int l = 0; l < THMB_NJ; l++) {
        float off = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            if (k != l) {
                off += acc->sm[l][k];
            }
        }
        lo = minf(lo, (acc->cm[l][l] - acc->hm[l][l]) - off);
    }
    *lambda_lo = lo;
    if (!(lo > 0.0f) || !fin(lo)) {
        return THMB_ERR_CFG_PARAM_EST;
    }
    return THMB_OK;
}

/* Box part: adds dp_j times the bounds of each unit parameter; returns sup ||M^-1 (M - M^)||_inf bound. */
static float model_constants_box(const thmb_config_t *cfg, model_acc_t *acc, float sdm_row[THMB_NJ],
                                 float lambda_lo)
{
    float smp[NENT][NGRID * NGRID];
    float cs[NGRID];
    float sn[NGRID];
    trig_tables(cs, sn);
    model_acc_t box;
    acc_zero(&box);
    for (int j = 0; j < THMB_NP; j++) {
        if (cfg->dp[j] > 0.0f) {
            float e[THMB_NP] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
            e[j] = 1.0f;
            model_accumulate(e, cfg->dp[j], smp, cs, sn, &box);
        }
    }
    float rowmax = 0.0f;
    for (int l = 0; l < THMB_NJ; l++) {
        float row = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] += box.dm[l][k];
            row += box.sm[l][k];
        }
        acc->dg[l] += box.dg[l];
        acc->dgam[l] += box.dgam[l];
        acc->sgam[l] += box.sgam[l];
        sdm_row[l] = row;
        rowmax = maxf(rowmax, row);
    }
    return (SQRT3 / lambda_lo) * rowmax;
}

/* ---- configuration check --------------------------------------------------------------------------------------- */

static thmb_status_t check_vec_cfg(const float *v, int n, float lo, bool lo_open, float hi, thmb_status_t bad)
{
    if (!all_finite(v, n)) {
        return THMB_ERR_CFG_NONFINITE;
    }
    for (int i = 0; i < n; i++) {
        const bool lo_ok = lo_open ? (v[i] > lo) : (v[i] >= lo);
        if (!lo_ok || (v[i] > hi)) {
            return bad;
        }
    }
    return THMB_OK;
}

/* ---- init ------------------------------------------------------------------------------------------------------ */

/* dt_s, kp, kd and the envelope design (the stability of the sampled loop), in struct order. */
static thmb_status_t init_dynamics(const thmb_config_t *cfg, thmb_env_const_t env[THMB_NJ])
{
    if (!fin(cfg->dt_s)) {
        return THMB_ERR_CFG_NONFINITE;
    }
    if (!((cfg->dt_s >= THMB_DT_MIN_S) && (cfg->dt_s <= THMB_DT_MAX_S))) {
        return THMB_ERR_CFG_DT;
    }
    thmb_status_t st = check_vec_cfg(cfg->kp, THMB_NJ, 0.0f, true, CFG_GAIN_MAX, THMB_ERR_CFG_GAIN);
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->kd, THMB_NJ, 0.0f, true, CFG_GAIN_MAX, THMB_ERR_CFG_GAIN);
    }
    for (int i = 0; (i < THMB_NJ) && (st == THMB_OK); i++) {
        st = envelope_design(cfg->dt_s, cfg->kp[i], cfg->kd[i], &env[i]);
    }
    return st;
}

/* p_est (finite, in range, M^ provably SPD), dp (finite, >= 0, box narrow enough); the model constants. */
static thmb_status_t init_model(const thmb_config_t *cfg, model_acc_t *acc, float sdm_row[THMB_NJ],
                                float *lambda_lo)
{
    if (!all_finite(cfg->p_est, THMB_NP)) {
        return THMB_ERR_CFG_NONFINITE;
    }
    for (int j = 0; j < THMB_NP; j++) {
        if (fabsf(cfg->p_est[j]) > THMB_MODEL_P_MAX) {
            return THMB_ERR_CFG_PARAM_EST;
        }
    }
    thmb_status_t st = model_constants_est(cfg, acc, lambda_lo);
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->dp, THMB_NP, 0.0f, false, THMB_MODEL_P_MAX, THMB_ERR_CFG_PARAM_RANGE);
    }
    if (st == THMB_OK) {
        const float eps_max = model_constants_box(cfg, acc, sdm_row, *lambda_lo);
        if (!(eps_max < EPS_MAX)) {
            st = THMB_ERR_CFG_PARAM_RANGE;
        }
    }
    return st;
}

/* The remaining fields, in struct order. */
static thmb_status_t init_rest(const thmb_config_t *cfg)
{
    const float *const v[11] = {cfg->enc_res_rad, cfg->tach_noise, cfg->tau_margin,     cfg->jerk_bound,
                                cfg->q_limit,     cfg->qd_limit,   cfg->qdd_limit,      cfg->fixed_pos,
                                cfg->fixed_vel,   cfg->tau_margin_acc, cfg->tau_margin_vel2};
    static const float hi[11] = {CFG_ENC_RES_MAX, CFG_TACH_MAX,     CFG_TAU_MAX,   CFG_JERK_MAX,
                                 CFG_Q_LIMIT_MAX, CFG_QD_LIMIT_MAX, CFG_QDD_LIMIT_MAX, CFG_FIXED_MAX,
                                 CFG_FIXED_MAX,   CFG_TAU_MAX,      CFG_TAU_MAX};
    static const bool lo_open[11] = {false, false, false, false, true, true, true, true, true, false, false};
    static const thmb_status_t bad[11] = {THMB_ERR_CFG_SENSOR, THMB_ERR_CFG_SENSOR, THMB_ERR_CFG_MARGIN,
                                          THMB_ERR_CFG_MARGIN, THMB_ERR_CFG_LIMITS, THMB_ERR_CFG_LIMITS,
                                          THMB_ERR_CFG_LIMITS, THMB_ERR_CFG_FIXED,  THMB_ERR_CFG_FIXED,
                                          THMB_ERR_CFG_MARGIN, THMB_ERR_CFG_MARGIN};
    thmb_status_t st = THMB_OK;
    for (int n = 0; (n < 11) && (st == THMB_OK); n++) {
        st = check_vec_cfg(v[n], THMB_NJ, 0.0f, lo_open[n], hi[n], bad[n]);
    }
    if (st != THMB_OK) {
        return st;
    }
    if ((cfg->window_steps < THMB_WINDOW_MIN) || (cfg->window_steps > THMB_WINDOW_MAX)) {
        return THMB_ERR_CFG_WINDOW;
    }
    if (cfg->mode > (uint8_t)THMB_BOUND_FIXED) {
        return THMB_ERR_CFG_MODE;
    }
    if ((cfg->persist_k < 1U) || (cfg->persist_k > cfg->persist_n) || (cfg->persist_n > THMB_PERSIST_MAX)) {
        return THMB_ERR_CFG_PERSIST;
    }
    return THMB_OK;
}

/* All valid: build the instance. */
static void init_build(thmb_t *mon, const thmb_config_t *cfg, const model_acc_t *acc, const float sdm_row[THMB_NJ],
                       float lambda_lo)
{
    mon->cfg = *cfg;
    mon->cfg.substitution = cfg->substitution ? true : false;
    for (int l = 0; l < THMB_NJ; l++) {
        thmb_sens_t *s = &mon->sens[l];
        s->dm_row = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            s->dm[k] = acc->dm[l][k];
            s->dm_row += acc->dm[l][k];
        }
        s->dg = acc->dg[l];
        s->dgam = acc->dgam[l];
        s->sgam = acc->sgam[l];
        s->sdm_row = sdm_row[l];
    }
    float dpm = 0.0f;
    for (int j = 0; j < THMB_NP; j++) {
        dpm = maxf(dpm, cfg->dp[j]);
    }
    mon->dp_max = dpm;
    thmb_step_const_t *k = &mon->k;
    const float dt = cfg->dt_s;
    k->dt = dt;
    k->inv_dt = 1.0f / dt;
    k->dt_h = 0.5f * dt;
    k->dt2_h = 0.5f * dt * dt;
    k->dt3_6 = dt * k->dt2_h * (1.0f / 3.0f);
    k->dt3_12 = dt * k->dt2_h * (1.0f / 6.0f);
    k->dt2_3 = dt * dt * (1.0f / 3.0f);
    for (int i = 0; i < THMB_NJ; i++) {
        k->eq[i] = 0.5f * cfg->enc_res_rad[i];
        k->eq_dt[i] = cfg->enc_res_rad[i] * k->inv_dt;
        k->big_q[i] = 2.0f * cfg->q_limit[i]; /* the "unknown" uncertainties */
        k->big_v[i] = 2.0f * cfg->qd_limit[i];
    }
    mon->lambda_lo = lambda_lo;
    uint32_t mask = 0U;
    for (uint32_t b = 0U; b < (uint32_t)cfg->persist_n; b++) {
        mask = (mask << 1U) | 1U;
    }
    mon->pmask = mask;
    const thmb_diag_t zd = {0U, {0U, 0U, 0U, 0U, 0U}, 0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U};
    mon->diag = zd;
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        *js = (thmb_joint_state_t){0};
        js->isolation = (uint8_t)THMB_ISO_NONE;
        js->q_unc = k->big_q[i];
        js->qd_unc = k->big_v[i];
    }
    mon->eps_amp = 0.0f;
    mon->a_guess = 0.0f;
    mon->f_prev_max = 0.0f;
    mon->last_cycle = 0U;
    mon->have_cycle = false;
}

thmb_status_t thmb_init(thmb_t *mon, const thmb_config_t *cfg)
{
    if ((mon == NULL) || (cfg == NULL)) {
        if (mon != NULL) {
            mon->magic = 0U;
        }
        return THMB_ERR_NULL;
    }
    mon->magic = 0U;
    /* struct order: dt_s, kp, kd (+ stability), p_est, dp, enc_res_rad, tach_noise, tau_margin, jerk_bound,
     * q_limit, qd_limit, qdd_limit, fixed_pos, fixed_vel, tau_margin_acc, tau_margin_vel2, budget_cycles,
     * window_steps, mode, persist_k/n */
    model_acc_t acc;
    float sdm_row[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    float lambda_lo = 0.0f;
    thmb_status_t st = init_dynamics(cfg, mon->env);
    if (st == THMB_OK) {
        st = init_model(cfg, &acc, sdm_row, &lambda_lo);
    }
    if (st == THMB_OK) {
        st = init_rest(cfg);
    }
    if (st == THMB_OK) {
        init_build(mon, cfg, &acc, sdm_row, lambda_lo);
        mon->magic = THMB_MAGIC;
    }
    return st;
}

/* ---- model evaluation (step and thmb_forcing_bound) ------------------------------------------------------------ */

/*
 * Row 3 of the regressor Y is zero in its first Y2_NZ0 columns (joint 3's torque does not depend on the joint-1
 * and joint-2 parameters p1..p6: firmware/core/thmb_model_gen.c assigns literal 0.0f there;
 * a regenerated model must keep this or change Y2_NZ0). M^-1 is finite here (thmb_ldlt3_inverse() checks), so the
 * skipped products m2 * 0 are signed zeros.
 */
#define Y2_NZ0 6

/* Column j of X = M^-1 Y: x_i = (m_i0 Y_0j + m_i1 Y_1j) + m_i2 Y_2j, the last term skipped where Y_2j is a
 * structural zero (j < Y2_NZ0). */
static inline void x_column(const mat3_t *Minv, const float Y[THMB_NJ][THMB_NP], int j, float x[THMB_NJ])
{
    const float y0 = Y[0][j];
    const float y1 = Y[1][j];
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        x[i] = (Minv->a[i][0] * y0) + (Minv->a[i][1] * y1);
    }
    if ((j >= Y2_NZ0) && (j < THMB_NP)) { /* the callers' j is a constant of the unrolled loop: no test is left */
        const float y2 = Y[2][j];
        THMB_UNROLL3
        for (int i = 0; i < THMB_NJ; i++) {
            x[i] += Minv->a[i][2] * y2;
        }
    }
}

/*
 * The sums of the three rows of X = M^-1 Y without storing X: acc_i = sum_j x_ij^2 (l2) or sum_j |x_ij| dp_j.
 * Column-outer, so that each Y column and dp_j is loaded once and M^-1 stays in registers; each row still sums
 * over j = 0..8 in order (x_column()). Y[2][0..Y2_NZ0-1] are structural zeros: m_i2 * 0 would add a signed zero,
 * which leaves x^2 and |x| bit-for-bit unchanged, so the term is skipped there. One fully unrolled loop per mode
 * (the mode test outside the loop: 102 cycles less per step on the M4 than one rolled loop testing it per column).
 * BOX: 63 mul, 45 add, 27 abs, 27 mul, 27 add.
 */
static void rows_acc(const mat3_t *Minv, const float Y[THMB_NJ][THMB_NP], const float dp[THMB_NP], bool l2,
                     float acc[THMB_NJ])
{
    float s[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    float x[THMB_NJ];
    if (l2) {
        THMB_UNROLL9
        for (int j = 0; j < THMB_NP; j++) {
            x_column(Minv, Y, j, x);
            THMB_UNROLL3
            for (int i = 0; i < THMB_NJ; i++) {
                s[i] += x[i] * x[i];
            }
        }
    } else {
        THMB_UNROLL9
        for (int j = 0; j < THMB_NP; j++) {
            x_column(Minv, Y, j, x);
            THMB_UNROLL3
            for (int i = 0; i < THMB_NJ; i++) {
                s[i] += fabsf(x[i]) * dp[j];
            }
        }
    }
    for (int i = 0; i < THMB_NJ; i++) {
        acc[i] = s[i];
    }
}

/* u_i per mode from M^-1 and Y (and X when X is not NULL). BOX: 27 abs, 27 mul, 27 add; PAPER_L2: 3 sqrt. */
static bool forcing_u(const mat3_t *Minv, const mat39_t *Yw, const float dp[THMB_NP], float dp_max, bool l2,
                      mat39_t *X, float u[THMB_NJ])
{
    /* CPPCHECK-DEVIATION(ctuuninitvar): the caller's Y is written in full by thmb_model_gen_regressor() (generated
     * straight-line code, every entry assigned); the cross-TU check does not follow that store */
    /* cppcheck-suppress ctuuninitvar */
    const float(*const Y)[THMB_NP] = Yw->a;
    float acc[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    if (X != NULL) {
        for (int i = 0; i < THMB_NJ; i++) {
            const float m0 = Minv->a[i][0];
            const float m1 = Minv->a[i][1];
            const float m2 = Minv->a[i][2];
            for (int j = 0; j < THMB_NP; j++) {
                const float x = ((m0 * Y[0][j]) + (m1 * Y[1][j])) + (m2 * Y[2][j]);
                X->a[i][j] = x;
                if (l2) {
                    acc[i] += x * x;
                } else {
                    acc[i] += fabsf(x) * dp[j];
                }
            }
        }
    } else {
        rows_acc(Minv, Y, dp, l2, acc);
    }
    for (int i = 0; i < THMB_NJ; i++) {
        u[i] = (l2 ? (sqrtf(acc[i]) * dp_max) : (acc[i] * BND_UP));
    }
    /* u >= 0 (or NaN): the sum is finite exactly when all three are (or it overflows: then refused too) */
    return fin((u[0] + u[1]) + u[2]);
}

/*
 * X = M^(q)^-1 Y(q, qd, a) and M^-1 for p_est; u per mode. Inputs must be finite and within the model's ranges
 * (the caller checks). Cost: 2 sin/cos kernels, 70 + 26 FLOP model, LDL^T and M^-1 (thmb_ldlt3_inverse(): 46 FLOP,
 * 3 div), then forcing_u (BOX: X fused, 135 + 81 FLOP; 99 + 81 with X NULL, the structural zeros skipped). X may be
 * NULL.
 */
static thmb_status_t eval_model(const float p_est[THMB_NP], const float dp[THMB_NP], float dp_max, uint8_t mode,
                                const float q[THMB_NJ], const float qd[THMB_NJ], const float a[THMB_NJ], mat39_t *X,
                                mat3_t *Minv, float u[THMB_NJ])
{
    thmb_trig_t t;
    thmb_status_t st = thmb_model_trig(q, &t);
    if (st != THMB_OK) {
        return st;
    }
    mat39_t Y;
    mat3_t M;
    thmb_model_gen_regressor(&t, qd, a, Y.a);
    thmb_model_gen_inertia(&t, p_est, M.a);
    const mat3_t *const Mc = &M;
    st = thmb_ldlt3_inverse(Mc->a, Minv->a);
    if (st == THMB_OK) {
        const bool ok = forcing_u(Minv, &Y, dp, dp_max, mode == (uint8_t)THMB_BOUND_PAPER_L2, X, u);
        st = ok ? THMB_OK : THMB_ERR_NONFINITE;
    }
    return st;
}

/* Argument checks of thmb_forcing_bound(); the largest half-width in *dp_max. */
static thmb_status_t forcing_args(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                  const float qdd[THMB_NJ], float *dp_max)
{
    if (!(all_finite(q, THMB_NJ) && all_finite(qd, THMB_NJ) && all_finite(qdd, THMB_NJ) &&
          all_finite(cfg->p_est, THMB_NP) && all_finite(cfg->dp, THMB_NP))) {
        return THMB_ERR_NONFINITE;
    }
    thmb_status_t st = THMB_OK;
    float dpm = 0.0f;
    for (int j = 0; j < THMB_NP; j++) {
        dpm = maxf(dpm, cfg->dp[j]);
        if ((cfg->dp[j] < 0.0f) || (fabsf(cfg->p_est[j]) > THMB_MODEL_P_MAX) || (cfg->dp[j] > THMB_MODEL_P_MAX)) {
            st = THMB_ERR_RANGE;
        }
    }
    for (int i = 0; i < THMB_NJ; i++) {
        if ((fabsf(q[i]) > THMB_MODEL_Q_MAX) || (fabsf(qd[i]) > THMB_MODEL_QD_MAX) ||
            (fabsf(qdd[i]) > THMB_MODEL_QDD_MAX)) {
            st = THMB_ERR_RANGE;
        }
    }
    *dp_max = dpm;
    return st;
}

thmb_status_t thmb_forcing_bound(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                 const float qdd[THMB_NJ], float X[THMB_NJ][THMB_NP], float u[THMB_NJ])
{
    if ((cfg == NULL) || (q == NULL) || (qd == NULL) || (qdd == NULL) || (u == NULL)) {
        return THMB_ERR_NULL;
    }
    mat39_t Xl;
    float dpm = 0.0f;
    thmb_status_t st = forcing_args(cfg, q, qd, qdd, &dpm);
    if (st == THMB_OK) {
        mat3_t Minv;
        st = eval_model(cfg->p_est, cfg->dp, dpm, cfg->mode, q, qd, qdd, &Xl, &Minv, u);
    }
    for (int i = 0; i < THMB_NJ; i++) {
        if (st != THMB_OK) {
            u[i] = 0.0f;
        }
        for (int j = 0; j < THMB_NP; j++) {
            if (X != NULL) {
                X[i][j] = (st == THMB_OK) ? Xl.a[i][j] : 0.0f;
            }
        }
    }
    return st;
}

/* ---- step: tests ------------------------------------------------------------------------------------------------ */

/* A ratio |stat| / bound kept as a fraction (compared by cross-multiplication: no division per test). */
typedef struct {
    float n; /* |statistic| */
    float d; /* bound (> 0) */
} frac_t;

static inline void frac_max(frac_t *acc, frac_t x)
{
    if ((x.n * acc->d) > (acc->n * x.d)) {
        *acc = x;
    }
}

/* The output ratio: one division per channel and step. */
static float frac_value(frac_t f)
{
    const float r = f.n / f.d;
    return fin(r) ? r : 1.0e30f;
}

/* Everything one channel's tests produce in one step. */
typedef struct {
    frac_t r;       /* largest ratio of all tests of the channel */
    frac_t r_iso;   /* largest ratio of its isolating tests */
    float lo;       /* intersection of the tests' residual intervals */
    float hi;
    uint8_t tests;  /* THMB_TEST_* exceeded */
    bool checked;
    bool ex;        /* an isolating test exceeded */
} chan_t;

/* Evidence gathered by the tests of one joint in one step. */
typedef struct {
    chan_t enc;
    chan_t tach;
    bool ex_joint; /* non-isolating (joint) evidence: envelope, window c_et, pair test */
    bool trap_ok;  /* the encoder/tacho pair test ran and passed */
} evidence_t;

/* One joint's samples of this step. */
typedef struct {
    float qm;   /* encoder sample */
    float vm;   /* tacho sample */
    float qdes; /* desired position */
    float vdes; /* desired velocity */
    bool enc_ok;
    bool tach_ok;
} jsample_t;

static inline void chan_init(chan_t *ch)
{
    ch->r.n = 0.0f;
    ch->r.d = 1.0f;
    ch->r_iso.n = 0.0f;
    ch->r_iso.d = 1.0f;
    ch->lo = -FLT_MAX;
    ch->hi = FLT_MAX;
    ch->tests = 0U;
    ch->checked = false;
    ch->ex = false;
}

/* |stat| <= bound on channel ch, interval centre +- bound on the residual scale; returns true on an exceedance. */
static inline bool chan_test(chan_t *ch, float stat, float bound, float centre, uint8_t test_bit)
{
    const frac_t x = {fabsf(stat), bound + FLT_MIN};
    frac_max(&ch->r, x);
    ch->lo = maxf(ch->lo, centre - bound);
    ch->hi = minf(ch->hi, centre + bound);
    const bool ex = !(fabsf(stat) <= bound);
    if (ex) {
        ch->tests |= test_bit;
    }
    ch->checked = true;
    return ex;
}

static inline void chan_out(const chan_t *ch, thmb_channel_out_t *o)
{
    o->checked = ch->checked;
    o->tests = ch->tests;
    o->ratio = ch->checked ? frac_value(ch->r) : 0.0f;
    /* no test: [0, 0]; tests that disagree (only after an exceedance): the gap between them */
    float lo = 0.0f;
    float hi = 0.0f;
    if (ch->checked) {
        lo = ch->lo;
        hi = ch->hi;
        if (lo > hi) {
            lo = ch->hi;
            hi = ch->lo;
        }
    }
    if (!fin(hi - lo)) { /* either end NaN or infinite (or the width beyond FLT_MAX) */
        lo = 0.0f;
        hi = 0.0f;
    }
    o->lo = lo;
    o->hi = hi;
}

static uint8_t classify(bool valid, float x, float limit, bool isolated)
{
    uint8_t r = (uint8_t)THMB_SAMPLE_OK;
    if (!valid) {
        r = (uint8_t)THMB_SAMPLE_INVALID;
    } else if (!fin(x)) {
        r = (uint8_t)THMB_SAMPLE_NONFINITE;
    } else if (fabsf(x) > limit) {
        r = (uint8_t)THMB_SAMPLE_RANGE;
    } else if (isolated) {
        r = (uint8_t)THMB_SAMPLE_ISOLATED;
    } else {
        r = (uint8_t)THMB_SAMPLE_OK;
    }
    return r;
}

/* Which sensors an isolation state excludes: ENCODER and BOTH the encoder, TACHO and BOTH the tachometer (TACHO
 * and BOTH are the two largest values of thmb_isolation_t, a public ABI: one compare). */
static bool enc_isolated(uint8_t iso)
{
    return (iso == (uint8_t)THMB_ISO_ENCODER) || (iso == (uint8_t)THMB_ISO_BOTH);
}

static bool tach_isolated(uint8_t iso)
{
    return iso >= (uint8_t)THMB_ISO_TACHO;
}

/* Restart all tests of a joint at the next sample (isolation is kept). */
static void joint_restart(thmb_joint_state_t *js)
{
    js->state_ok = false;
    js->have_prev = false;
    js->env_on = false;
    js->win_on = false;
    js->prev_enc = false;
    js->prev_tach = false;
    js->hist_enc = 0U;
    js->hist_tach = 0U;
    js->hist_joint = 0U;
}

/* FIXED mode: constant bounds on the measured errors (the test bed's baseline). */
static void tests_fixed(const thmb_config_t *cfg, int i, const jsample_t *s, evidence_t *ev)
{
    if (s->enc_ok) {
        ev->enc.ex = chan_test(&ev->enc, s->qdes - s->qm, cfg->fixed_pos[i], 0.0f, (uint8_t)THMB_TEST_FIXED);
        ev->enc.r_iso = ev->enc.r;
    }
    if (s->tach_ok) {
        ev->tach.ex = chan_test(&ev->tach, s->vdes - s->vm, cfg->fixed_vel[i], 0.0f, (uint8_t)THMB_TEST_FIXED);
        ev->tach.r_iso = ev->tach.r;
    }
}

/* Test 1 (one step ahead from the validated state of the last step) and the model-free pair test. */
static void tests_step(const thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
{
    const thmb_step_const_t *k = &mon->k;
    const thmb_joint_state_t *js = &mon->j[i];
    const float dt = k->dt;
    const float dt2h = k->dt2_h;
    const float J = js->j_bound;
    const float eq = k->eq[i];
    const float evn = mon->cfg.tach_noise[i];
    if (s->enc_ok) {
        const float pred = (js->q_v + (dt * js->qd_v)) + (dt2h * js->v);
        const float B = ((((eq + js->q_unc) + (dt * js->qd_unc)) + (dt2h * js->f_bound)) +
                         ((J * k->dt3_6) + mq)) * BND_UP;
        ev->enc.ex = chan_test(&ev->enc, s->qm - pred, B, s->qdes - pred, (uint8_t)THMB_TEST_STEP);
        ev->enc.r_iso = ev->enc.r;
    }
    if (s->tach_ok) {
        const float pred = js->qd_v + (dt * js->v);
        const float B = ((((evn + js->qd_unc) + (dt * js->f_bound)) + (J * dt2h)) + mv) * BND_UP;
        ev->tach.ex = chan_test(&ev->tach, s->vm - pred, B, s->vdes - pred, (uint8_t)THMB_TEST_STEP);
        ev->tach.r_iso = ev->tach.r;
    }
    if (s->enc_ok && s->tach_ok && js->prev_enc && js->prev_tach) {
        /* encoder difference vs tacho trapezoid: no model; trapezoid remainder dt^3/12 |jerk| */
        const float c = (s->qm - js->q_prev) - (k->dt_h * (s->vm + js->qd_prev));
        const float B = ((((2.0f * eq) + (dt * evn)) + (J * k->dt3_12)) + mq) * BND_UP;
        const frac_t x = {fabsf(c), B + FLT_MIN};
        frac_max(&ev->enc.r, x);
        if (!(fabsf(c) <= B)) {
            ev->ex_joint = true;
            ev->enc.tests |= (uint8_t)THMB_TEST_STEP;
            ev->tach.tests |= (uint8_t)THMB_TEST_STEP;
        } else {
            ev->trap_ok = true;
        }
    }
}

/* Test 2: propagate the nominal error and the two P-norm deviation bounds by one step, then test. */
static void tests_envelope(thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const thmb_env_const_t *env = &mon->env[i];
    const float dt = mon->k.dt;
    const float dt2h = mon->k.dt2_h;
    const float J = js->j_bound;
    const float dq = ((s->qdes - js->q_des) - (dt * js->qd_des)) - (dt2h * js->qdd_des);
    const float dv = (s->vdes - js->qd_des) - (dt * js->qdd_des);
    const float a1 = env->phi[0][0] * js->env_e;
    const float a2 = env->phi[0][1] * js->env_ed;
    const float b1 = env->phi[1][0] * js->env_e;
    const float b2 = env->phi[1][1] * js->env_ed;
    const float ne = (a1 + a2) + dq;
    const float ned = (b1 + b2) + dv;
    /* one step of the recursion: rounding of the nominal update, jerk remainder (dt^3/6, dt^2/2) J */
    const float rq = RND * ((((fabsf(a1) + fabsf(a2)) + fabsf(s->qdes - js->q_des)) + fabsf(ne)) +
                            (dt * (fabsf(js->qd_des) + (dt * fabsf(js->qdd_des)))));
    const float rv = RND * ((((fabsf(b1) + fabsf(b2)) + fabsf(s->vdes - js->qd_des)) + fabsf(ned)) +
                            (dt * fabsf(js->qdd_des)));
    const float bq = (J * mon->k.dt3_6) + rq;
    const float bv = (J * dt2h) + rv;
    js->env_e = ne;
    js->env_ed = ned;
    js->env_be = ((env->pos.rho * js->env_be) + (env->pos.gam * js->d_bound)) + ((bq * env->pos.nq) + (bv * env->pos.nv));
    js->env_bv = ((env->vel.rho * js->env_bv) + (env->vel.gam * js->d_bound)) + ((bq * env->vel.nq) + (bv * env->vel.nv));
    /* one check for the four: a sum is NaN or infinite when one of them is (or when it overflows, also refused) */
    if (!fin((js->env_be + js->env_bv) + (ne + ned))) {
        js->env_on = false;
        return;
    }
    if (s->enc_ok) {
        const float em = s->qdes - s->qm;
        const float B = (((env->pos.proj * js->env_be) + mon->k.eq[i]) +
                         ((RND * (fabsf(em) + fabsf(ne))) + mq)) * BND_UP;
        ev->ex_joint = chan_test(&ev->enc, em - ne, B, ne, (uint8_t)THMB_TEST_ENVELOPE) || ev->ex_joint;
    }
    if (s->tach_ok) {
        const float edm = s->vdes - s->vm;
        const float B = (((env->vel.proj * js->env_bv) + cfg->tach_noise[i]) +
                         ((RND * (fabsf(edm) + fabsf(ned))) + mv)) * BND_UP;
        ev->ex_joint = chan_test(&ev->tach, edm - ned, B, ned, (uint8_t)THMB_TEST_ENVELOPE) || ev->ex_joint;
    }
}

/* Test 3: the consistency window (both sensors accepted and healthy, the last tacho sample too). */
static void tests_window(thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const float dt = mon->k.dt;
    const float dt2h = mon->k.dt2_h;
    const float J = js->j_bound;
    const float eq = mon->k.eq[i];
    const float evn = cfg->tach_noise[i];
    js->win_n = (uint16_t)(js->win_n + 1U);
    js->win_trap += mon->k.dt_h * (js->qd_prev + s->vm);
    js->win_vint += dt * js->v;
    js->win_fint += (dt * js->f_bound) + (J * dt2h);
    js->win_rnd += FLT_EPSILON * ((fabsf(js->win_trap) + fabsf(js->win_vint)) + (dt * (fabsf(s->vm) + fabsf(js->v))));
    const float n = (float)js->win_n;
    const float cet = (s->qm - js->win_q0) - js->win_trap;
    const float Bet = ((((2.0f * eq) + (n * dt * evn)) + (n * J * mon->k.dt3_12)) +
                       ((js->win_rnd + (RND * (fabsf(js->win_q0) + fabsf(js->win_trap)))) + mq)) * BND_UP;
    const float ctm = (s->vm - js->win_qd0) - js->win_vint;
    const float Btm = (((2.0f * evn) + js->win_fint) +
                       ((js->win_rnd + (RND * (fabsf(js->win_qd0) + fabsf(js->win_vint)))) + mv)) * BND_UP;
    /* c_et: joint evidence, reported on both channels; c_tm: isolating tacho evidence */
    const frac_t x = {fabsf(cet), Bet + FLT_MIN};
    frac_max(&ev->tach.r, x);
    if (chan_test(&ev->enc, cet, Bet, s->qdes - (js->win_q0 + js->win_trap), (uint8_t)THMB_TEST_WINDOW)) {
        ev->ex_joint = true;
        ev->tach.tests |= (uint8_t)THMB_TEST_WINDOW;
    }
    if (chan_test(&ev->tach, ctm, Btm, s->vdes - (js->win_qd0 + js->win_vint), (uint8_t)THMB_TEST_WINDOW)) {
        ev->tach.ex = true;
    }
    const frac_t y = {fabsf(ctm), Btm + FLT_MIN};
    frac_max(&ev->tach.r_iso, y);
    if (js->win_n >= cfg->window_steps) {
        js->win_on = false; /* reopened at this sample */
    }
}

/*
 * Tests of joint i at the new samples, against the state of the last step. Updates the envelope and window
 * states and the output channels; returns the evidence.
 */
static evidence_t joint_tests(thmb_t *mon, int i, const jsample_t *s, thmb_joint_out_t *jo)
{
    thmb_joint_state_t *js = &mon->j[i];
    evidence_t ev;
    chan_init(&ev.enc);
    chan_init(&ev.tach);
    ev.ex_joint = false;
    ev.trap_ok = false;
    if (!js->have_prev) {
        js->env_on = false;
        js->win_on = false;
    } else if (mon->cfg.mode == (uint8_t)THMB_BOUND_FIXED) {
        tests_fixed(&mon->cfg, i, s, &ev);
    } else {
        /* rounding allowances shared by the tests (docs/method.md, "rounding"); a rejected sample may be NaN and
         * never enters a bound */
        const float dt = mon->k.dt;
        const float vm_s = s->tach_ok ? fabsf(s->vm) : 0.0f;
        const float qm_s = s->enc_ok ? fabsf(s->qm) : 0.0f;
        const float mv = RND * (((vm_s + fabsf(js->qd_v)) + fabsf(js->qd_prev)) + (dt * fabsf(js->v)));
        const float mq = (RND * ((qm_s + fabsf(js->q_v)) + fabsf(js->q_prev))) + (dt * mv);
        tests_step(mon, i, s, mq, mv, &ev);
        if (js->env_on) {
            tests_envelope(mon, i, s, mq, mv, &ev);
        }
        if (js->win_on && s->enc_ok && s->tach_ok && js->prev_tach) {
            tests_window(mon, i, s, mq, mv, &ev);
        } else {
            js->win_on = false;
        }
    }
    chan_out(&ev.enc, &jo->enc);
    chan_out(&ev.tach, &jo->tach);
    return ev;
}

/* ---- step: isolation and validated state --------------------------------------------------------------------------- */

/* The isolation decision table (docs/method.md, "isolation"). */
static uint8_t iso_decide(uint8_t iso0, bool fire_enc, bool fire_tach, bool fire_joint, const evidence_t *ev)
{
    if (iso0 == (uint8_t)THMB_ISO_ENCODER) {
        return fire_tach ? (uint8_t)THMB_ISO_BOTH : iso0;
    }
    if (iso0 == (uint8_t)THMB_ISO_TACHO) {
        return fire_enc ? (uint8_t)THMB_ISO_BOTH : iso0;
    }
    if (iso0 == (uint8_t)THMB_ISO_BOTH) {
        return iso0;
    }
    /* NONE or PENDING */
    if (fire_enc && fire_tach) {
        const bool enc_larger = (ev->enc.r_iso.n * ev->tach.r_iso.d) >= (ev->tach.r_iso.n * ev->enc.r_iso.d);
        if (ev->trap_ok) {
            return (uint8_t)THMB_ISO_PENDING; /* both sensors agree with each other, not with the model */
        }
        return enc_larger ? (uint8_t)THMB_ISO_ENCODER : (uint8_t)THMB_ISO_TACHO;
    }
    if (fire_enc) {
        return (uint8_t)THMB_ISO_ENCODER;
    }
    if (fire_tach) {
        return (uint8_t)THMB_ISO_TACHO;
    }
    return fire_joint ? (uint8_t)THMB_ISO_PENDING : iso0;
}

/* Persistence and isolation of joint i; returns true on a new isolation event. */
static bool joint_isolate(thmb_t *mon, int i, const evidence_t *ev)
{
    thmb_joint_state_t *js = &mon->j[i];
    const uint32_t mask = mon->pmask;
    const uint32_t k = (uint32_t)mon->cfg.persist_k;
    const uint8_t iso0 = js->isolation;
    /* with one sensor isolated, the other is the only one left: any of its exceedances counts */
    const bool ex_enc = ev->enc.ex || ((iso0 == (uint8_t)THMB_ISO_TACHO) && ev->ex_joint);
    const bool ex_tach = ev->tach.ex || ((iso0 == (uint8_t)THMB_ISO_ENCODER) && ev->ex_joint);
    if (ev->enc.checked) {
        js->hist_enc = ((js->hist_enc << 1U) | (ex_enc ? 1U : 0U)) & mask;
    }
    if (ev->tach.checked) {
        js->hist_tach = ((js->hist_tach << 1U) | (ex_tach ? 1U : 0U)) & mask;
    }
    if (ev->enc.checked || ev->tach.checked) {
        js->hist_joint = ((js->hist_joint << 1U) | (ev->ex_joint ? 1U : 0U)) & mask;
    }
    const bool fire_enc = ev->enc.checked && ex_enc && (popcount32(js->hist_enc) >= k);
    const bool fire_tach = ev->tach.checked && ex_tach && (popcount32(js->hist_tach) >= k);
    const bool fire_joint = ev->ex_joint && (popcount32(js->hist_joint) >= k);
    const uint8_t iso = iso_decide(iso0, fire_enc, fire_tach, fire_joint, ev);
    const bool event = (iso != iso0);
    if (event) {
        js->isolation = iso;
        js->hist_enc = 0U;
        js->hist_tach = 0U;
        js->hist_joint = 0U;
        js->env_on = false; /* re-seed the envelope and the window with the new sensor status */
        js->win_on = false;
    }
    return event;
}

/* Intersection of two intervals (centre, half-width), padded for rounding; the second one if they are disjoint. */
static inline void isect(float c1, float h1, float c2, float h2, float *c, float *h)
{
    const float lo = maxf(c1 - h1, c2 - h2);
    const float hi = minf(c1 + h1, c2 + h2);
    if (lo <= hi) {
        *c = 0.5f * (lo + hi);
        *h = ((0.5f * (hi - lo)) + (RND * (fabsf(lo) + fabsf(hi)))) * BND_UP;
    } else {
        *c = c2; /* disjoint: keep the fresh information */
        *h = h2;
    }
}

/* Velocity at the new sample predicted from the validated state of the last step: centre, half-width. */
static void pred_velocity(const thmb_t *mon, int i, float *c, float *h)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const float dt = mon->k.dt;
    const float c1 = js->qd_v + (dt * js->v);
    *c = c1;
    *h = ((js->qd_unc + (dt * js->f_bound)) + (js->j_bound * mon->k.dt2_h)) + (RND * (fabsf(c1) + (dt * fabsf(js->v))));
}

/* Model-aided encoder difference: (q_m[k+1] - q_m[k]) / dt + dt/2 v_k, remainder dt/2 F + J dt^2 / 3. */
static void diff_velocity(const thmb_t *mon, int i, const jsample_t *s, float *c, float *h)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const thmb_step_const_t *k = &mon->k;
    const float inv_dt = k->inv_dt;
    const float c2 = ((s->qm - js->q_prev) * inv_dt) + (k->dt_h * js->v);
    *c = c2;
    *h = ((((k->eq_dt[i]) + (k->dt_h * js->f_bound)) + (js->j_bound * k->dt2_3)) +
          (RND * (fabsf(c2) + ((fabsf(s->qm) + fabsf(js->q_prev)) * inv_dt))));
}

/* Validated velocity (centre, half-width) of joint i at the new sample; big_v when unknown. */
static void validate_velocity(const thmb_t *mon, int i, const jsample_t *s, bool enc_use, bool tach_use, float *vv,
                              float *vu)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const bool prev = js->state_ok;
    float pc = 0.0f;
    float ph = 0.0f;
    *vv = s->vdes;
    *vu = mon->k.big_v[i];
    if (prev) {
        pred_velocity(mon, i, &pc, &ph);
    }
    if (tach_use) {
        const float mh = mon->cfg.tach_noise[i] + (RND * fabsf(s->vm));
        *vv = s->vm;
        *vu = mh;
        if (prev) {
            isect(pc, ph, s->vm, mh, vv, vu);
        }
    } else if (prev) {
        *vv = pc;
        *vu = ph;
        if (enc_use && js->prev_enc) {
            float dc = 0.0f;
            float dh = 0.0f;
            diff_velocity(mon, i, s, &dc, &dh);
            isect(pc, ph, dc, dh, vv, vu);
        }
    } else {
        /* unknown */
    }
}

/*
 * Validated position of joint i: the encoder sample itself when usable (not intersected with the prediction, so
 * that the encoder's one-step test stays local: a prediction carrying tacho history would let a slow tacho fault
 * look like an encoder fault); else the trapezoid of the validated velocities (vv, vu: the new one).
 */
static void validate_position(const thmb_t *mon, int i, const jsample_t *s, bool enc_use, float vv, float vu,
                              float *qv, float *qu)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const thmb_step_const_t *k = &mon->k;
    const float dt = k->dt;
    *qv = s->qdes;
    *qu = k->big_q[i];
    if (enc_use) {
        *qv = s->qm;
        *qu = k->eq[i] + (RND * fabsf(s->qm));
    } else if (js->state_ok) {
        /* rounding: one addition to q_v and the increment */
        const float q = js->q_v + (k->dt_h * (js->qd_v + vv));
        *qv = q;
        *qu = ((js->q_unc + (k->dt_h * (js->qd_unc + vu))) + (js->j_bound * k->dt3_12) +
               (FLT_EPSILON * (fabsf(q) + (dt * (fabsf(js->qd_v) + fabsf(vv)))))) * (1.0f + (4.0f * FLT_EPSILON));
    } else {
        /* unknown */
    }
}

/*
 * Keep a validated (centre, half-width) pair finite and within "unknown": a non-finite centre becomes the fallback
 * (the desired value), a non-finite or too wide half-width becomes big (the "unknown" width).
 */
static inline void limit_unknown(float *c, float *h, float fallback, float big)
{
    if (!fin(*c + *h) || (*h >= big)) { /* either NaN or infinite, or beyond FLT_MAX together */
        *c = fin(*c) ? *c : fallback;
        *h = big;
    }
}

/* Controller values: validated (substitution) or the last raw samples that passed validation. */
static void controller_values(thmb_joint_state_t *js, const jsample_t *s, bool substitution, bool enc_raw,
                              bool tach_raw, float eq, float ev)
{
    if (enc_raw) {
        js->q_hold = s->qm;
    }
    if (tach_raw) {
        js->qd_hold = s->vm;
    }
    js->have_hold = js->have_hold || (enc_raw && tach_raw);
    const bool use_v = substitution || !js->have_hold;
    js->q_c = use_v ? js->q_v : js->q_hold;
    js->qd_c = use_v ? js->qd_v : js->qd_hold;
    /*
     * Without substitution the monitor cannot know which value the controller used for a sample that the
     * monitor rejected: the controller's own reading (within eq of the truth, the truth within q_unc of q_v)
     * or its last one (q_hold = q_c). |q_ctrl - q_c| <= |q_c - q_v| + q_unc + eq covers both; step_model()
     * adds Kp and Kd times these to the commanded-acceleration uncertainty (docs/method.md, "controller values").
     */
    js->cq_unc = 0.0f;
    js->cv_unc = 0.0f;
    if (!substitution) {
        if (!enc_raw) {
            js->cq_unc = (fabsf(js->q_c - js->q_v) + js->q_unc) + eq;
        }
        if (!tach_raw) {
            js->cv_unc = (fabsf(js->qd_c - js->qd_v) + js->qd_unc) + ev;
        }
    }
}

/*
 * Validated state of joint i at the new sample (docs/method.md, "validated state"). Velocity: a set-membership
 * update, the tacho interval intersected with the model propagation of the last validated velocity (so a tacho
 * drift faster than the model allows empties the intersection: the tacho test fires); without a usable tacho the
 * propagation intersected with the model-aided encoder difference. Position: validate_position(). Also the
 * controller's values.
 */
static void joint_validate(thmb_t *mon, int i, const jsample_t *s, bool enc_use, bool tach_use, bool enc_raw,
                           bool tach_raw)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const float big_q = mon->k.big_q[i];
    const float big_v = mon->k.big_v[i];
    float vv = 0.0f;
    float vu = 0.0f;
    float qv = 0.0f;
    float qu = 0.0f;
    validate_velocity(mon, i, s, enc_use, tach_use, &vv, &vu);
    validate_position(mon, i, s, enc_use, vv, vu, &qv, &qu);
    /* keep everything finite and within "unknown" */
    limit_unknown(&vv, &vu, s->vdes, big_v);
    limit_unknown(&qv, &qu, s->qdes, big_q);
    js->qd_v = maxf(-big_v, minf(big_v, vv));
    js->q_v = maxf(-big_q, minf(big_q, qv));
    js->q_unc = qu;
    js->qd_unc = vu;
    controller_values(js, s, cfg->substitution, enc_raw, tach_raw, mon->k.eq[i], cfg->tach_noise[i]);
}

/* ---- step: model bounds ------------------------------------------------------------------------------------------ */

/*
 * Bound on |d qdd/dt| inside the coming step, per joint (docs/method.md, "jerk"). With the torque held,
 * M(q) dqdd/dt = -(dM/dt) qdd - dN/dt + d tau_u/dt; the model part is bounded with the Fourier derivative
 * constants over the state box the step can reach, assuming |qdd(t)| <= A_k = 1.02 |qdd(t_k+)|max + 0.1 on the
 * step; the assumption is then checked (a0_k + J_k dt < A_k), which makes it hold on the whole step by continuity.
 * Returns false when the check fails (the model then falls back). About 90 FLOP.
 */
static bool jerk_bounds(const thmb_t *mon, const float v[THMB_NJ], const float F[THMB_NJ], const mat3_t *Minv,
                        float Jb[THMB_NJ])
{
    const thmb_config_t *cfg = &mon->cfg;
    const float dt = mon->k.dt;
    float A[THMB_NJ];
    float a0[THMB_NJ];
    float amax = 0.0f;
    float bmax = 0.0f;
    float w23 = 0.0f;
    THMB_UNROLL3
    for (int k = 0; k < THMB_NJ; k++) {
        const thmb_joint_state_t *js = &mon->j[k];
        a0[k] = fabsf(v[k]) + F[k];
        A[k] = (1.02f * a0[k]) + 0.1f;
        /* |qd| over the step: |qd(t_k)| <= |qd_c| + |qd_c - qd_v| + qd_unc, plus dt A */
        const float b = ((fabsf(js->qd_c) + fabsf(js->qd_c - js->qd_v)) + js->qd_unc) + (dt * A[k]);
        bmax = maxf(bmax, b);
        w23 = (k > 0) ? maxf(w23, b) : w23;
        amax = maxf(amax, A[k]);
    }
    float R[THMB_NJ];
    THMB_UNROLL3
    for (int l = 0; l < THMB_NJ; l++) {
        const thmb_sens_t *s = &mon->sens[l];
        const float ma = ((s->dm[0] * A[0]) + (s->dm[1] * A[1])) + (s->dm[2] * A[2]);
        R[l] = (w23 * ((ma + s->dg) + (s->dgam * bmax * bmax))) + (2.0f * s->sgam * bmax * amax);
    }
    /* true M^-1 = (I + E)^-1 M^-1(q_v): |x_i| <= w_i + eps/(1-eps) max w */
    float w[THMB_NJ];
    float wmax = 0.0f;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        w[i] = ((fabsf(Minv->a[i][0]) * R[0]) + (fabsf(Minv->a[i][1]) * R[1])) + (fabsf(Minv->a[i][2]) * R[2]);
        wmax = maxf(wmax, w[i]);
    }
    bool ok = true;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        Jb[i] = ((w[i] + (mon->eps_amp * wmax)) * BND_UP) + cfg->jerk_bound[i];
        /* false for a NaN or infinite Jb too (A is finite: F and v are) */
        ok = ok && ((a0[i] + (Jb[i] * dt)) < A[i]) && (A[i] <= mon->a_guess);
    }
    return ok;
}

/* Torque-level bounds of each row: sensor-induced torque error (section 4.3) plus unmodelled torque (4.4). */
static void torque_bounds(thmb_t *mon, const float v[THMB_NJ], const float epsv[THMB_NJ], float tl[THMB_NJ],
                          float *qu23)
{
    const thmb_config_t *cfg = &mon->cfg;
    const float dt = mon->k.dt;
    float vmax = 0.0f;
    float dq23 = 0.0f;
    float bmax = 0.0f;
    float dvmax = 0.0f;
    float epsv_max = 0.0f;
    float qu = 0.0f;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        vmax = maxf(vmax, fabsf(v[i]));
    }
    /* a priori bound of |qdd| inside the step (checked in jerk_bounds) */
    mon->a_guess = (1.05f * (vmax + mon->f_prev_max)) + 0.2f;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        const float dqc = fabsf(js->q_c - js->q_v) + js->q_unc;
        const float dvc = fabsf(js->qd_c - js->qd_v) + js->qd_unc;
        if (i > 0) {
            dq23 = maxf(dq23, dqc);
            qu = maxf(qu, (js->q_unc + (dt * (fabsf(js->qd_v) + js->qd_unc))) + (dt * dt * mon->a_guess));
        }
        bmax = maxf(bmax, fabsf(js->qd_c) + dvc);
        dvmax = maxf(dvmax, dvc);
        epsv_max = maxf(epsv_max, epsv[i]);
    }
    const float bs = bmax + (dt * mon->a_guess);
    THMB_UNROLL3
    for (int l = 0; l < THMB_NJ; l++) {
        const thmb_sens_t *s = &mon->sens[l];
        const float mv = ((s->dm[0] * (fabsf(v[0]) + epsv[0])) + (s->dm[1] * (fabsf(v[1]) + epsv[1]))) +
                         (s->dm[2] * (fabsf(v[2]) + epsv[2]));
        const float ts = ((dq23 * ((mv + s->dg) + (s->dgam * bmax * bmax))) + (2.0f * s->sgam * dvmax * bmax)) +
                         (s->sdm_row * epsv_max);
        tl[l] = ((ts + cfg->tau_margin[l]) + (cfg->tau_margin_acc[l] * mon->a_guess)) +
                (cfg->tau_margin_vel2[l] * bs * bs);
    }
    *qu23 = qu;
}

/* F_i = z_i + eps/(1-eps) max z + eps_v,i (section 4.5); false when eps >= EPS_MAX. */
static bool forcing_bounds(thmb_t *mon, const mat3_t *Minv, const float u[THMB_NJ],
                           const float tl[THMB_NJ], float qu23, const float epsv[THMB_NJ], float F[THMB_NJ])
{
    float zmax = 0.0f;
    float eps = 0.0f;
    float z[THMB_NJ];
    float er[THMB_NJ]; /* the same for every row i: computed once */
    THMB_UNROLL3
    for (int l = 0; l < THMB_NJ; l++) {
        er[l] = mon->sens[l].sdm_row + (qu23 * mon->sens[l].dm_row);
    }
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        float w = 0.0f;
        float e = 0.0f;
        THMB_UNROLL3
        for (int l = 0; l < THMB_NJ; l++) {
            const float a = fabsf(Minv->a[i][l]);
            w += a * tl[l];
            e += a * er[l];
        }
        z[i] = u[i] + w;
        zmax = maxf(zmax, z[i]);
        eps = maxf(eps, e);
    }
    eps = (eps * BND_UP) + 1.0e-5f;
    if (!(eps < EPS_MAX)) {
        return false;
    }
    const float amp = eps / (1.0f - eps);
    mon->eps_amp = amp;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        F[i] = ((z[i] + (amp * zmax)) + epsv[i]) * BND_UP;
    }
    /* F >= 0 (or NaN): one check for the three */
    return fin((F[0] + F[1]) + F[2]);
}

/* Commanded accelerations, the model at the validated state and all bounds of the coming step. */
static bool step_model(thmb_t *mon, const thmb_input_t *in, float v[THMB_NJ], float epsv[THMB_NJ], float u[THMB_NJ],
                       float F[THMB_NJ], float Jb[THMB_NJ])
{
    const thmb_config_t *cfg = &mon->cfg;
    float q_v[THMB_NJ];
    float qd_v[THMB_NJ];
    bool ok = true;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        q_v[i] = js->q_v;
        qd_v[i] = js->qd_v;
        v[i] = (in->qdd_des[i] + (cfg->kd[i] * (in->qd_des[i] - js->qd_c))) + (cfg->kp[i] * (in->q_des[i] - js->q_c));
        epsv[i] = (RND * ((fabsf(in->qdd_des[i]) + (cfg->kd[i] * (fabsf(in->qd_des[i]) + fabsf(js->qd_c)))) +
                          (cfg->kp[i] * (fabsf(in->q_des[i]) + fabsf(js->q_c))))) +
                  ((cfg->kp[i] * js->cq_unc) + (cfg->kd[i] * js->cv_unc));
        ok = ok && (fabsf(v[i]) <= THMB_MODEL_QDD_MAX); /* also false for NaN */
        u[i] = 0.0f;
        F[i] = F_FALLBACK;
        Jb[i] = J_FALLBACK;
    }
    mat3_t Minv;
    ok = ok && (eval_model(cfg->p_est, cfg->dp, mon->dp_max, cfg->mode, q_v, qd_v, v, NULL, &Minv, u) == THMB_OK);
    if (ok) {
        float tl[THMB_NJ];
        float qu23 = 0.0f;
        torque_bounds(mon, v, epsv, tl, &qu23);
        ok = forcing_bounds(mon, &Minv, u, tl, qu23, epsv, F);
        ok = ok && jerk_bounds(mon, v, F, &Minv, Jb);
    }
    if (!ok) {
        for (int i = 0; i < THMB_NJ; i++) {
            u[i] = 0.0f;
            F[i] = F_FALLBACK;
            Jb[i] = J_FALLBACK;
        }
    }
    mon->f_prev_max = ok ? maxf(maxf(F[0], F[1]), F[2]) : 0.0f;
    return ok;
}

/* ---- step ------------------------------------------------------------------------------------------------------ */

static void chan_zero(thmb_channel_out_t *ch)
{
    ch->residual = 0.0f;
    ch->lo = 0.0f;
    ch->hi = 0.0f;
    ch->ratio = 0.0f;
    ch->tests = 0U;
    ch->sample = (uint8_t)THMB_SAMPLE_OK;
    ch->checked = false;
    ch->fault = false;
}

/* All outputs zero (finite), for the refused steps. */
static void out_zero(thmb_output_t *out)
{
    out->cycle = 0U;
    out->flags = 0U;
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_out_t *jo = &out->joint[i];
        chan_zero(&jo->enc);
        chan_zero(&jo->tach);
        jo->q_valid = 0.0f;
        jo->qd_valid = 0.0f;
        jo->q_unc = 0.0f;
        jo->qd_unc = 0.0f;
        jo->u = 0.0f;
        jo->f_bound = 0.0f;
        jo->jerk = 0.0f;
        jo->isolation = (uint8_t)THMB_ISO_NONE;
    }
}

static void fill_held(const thmb_t *mon, const thmb_input_t *in, thmb_output_t *out)
{
    uint32_t flags = (uint32_t)THMB_FLAG_NOT_CHECKED;
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        thmb_joint_out_t *jo = &out->joint[i];
        jo->q_valid = finite_or0(js->q_v);
        jo->qd_valid = finite_or0(js->qd_v);
        jo->q_unc = finite_or0(js->q_unc);
        jo->qd_unc = finite_or0(js->qd_unc);
        jo->isolation = js->isolation;
        jo->enc.fault = enc_isolated(js->isolation);
        jo->tach.fault = tach_isolated(js->isolation);
        if (jo->enc.fault || jo->tach.fault) {
            flags |= (uint32_t)THMB_FLAG_FAULT_LATCHED;
        }
        if (in != NULL) {
            jo->enc.residual = finite_or0(in->q_des[i] - in->q_enc[i]);
            jo->tach.residual = finite_or0(in->qd_des[i] - in->qd_tach[i]);
        }
    }
    out->flags = flags;
}

/* Argument, cycle-counter and desired-sample checks. THMB_OK: the step runs (*gap set on a counter jump). */
static thmb_status_t step_admit(thmb_t *mon, const thmb_input_t *in, thmb_output_t *out, bool *gap)
{
    if ((mon == NULL) || (in == NULL) || (out == NULL)) {
        if (out != NULL) {
            out_zero(out);
        }
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        out_zero(out);
        return THMB_ERR_NOT_INIT;
    }
    const thmb_config_t *cfg = &mon->cfg;
    if (mon->have_cycle && (in->cycle == mon->last_cycle)) {
        mon->diag.cycle_repeats++;
        out_zero(out);
        out->cycle = in->cycle;
        fill_held(mon, in, out);
        return THMB_ERR_CYCLE_REPEAT;
    }
    *gap = mon->have_cycle && (in->cycle != (mon->last_cycle + 1U));
    mon->last_cycle = in->cycle;
    mon->have_cycle = true;
    bool des_ok = true;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        /* NaN fails every comparison */
        des_ok = des_ok && (fabsf(in->q_des[i]) <= cfg->q_limit[i]) && (fabsf(in->qd_des[i]) <= cfg->qd_limit[i]) &&
                 (fabsf(in->qdd_des[i]) <= cfg->qdd_limit[i]);
    }
    if (!des_ok) {
        mon->diag.desired_rejected++;
        out_zero(out);
        out->cycle = in->cycle;
        for (int i = 0; i < THMB_NJ; i++) {
            joint_restart(&mon->j[i]);
        }
        fill_held(mon, NULL, out);
        return THMB_ERR_DESIRED;
    }
    return THMB_OK;
}

/* Joint i, first half: classify the samples, test, isolate, validate. Returns THMB_FLAG_* bits. */
static uint32_t step_joint_front(thmb_t *mon, int i, const thmb_input_t *in, thmb_joint_out_t *jo)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    uint32_t flags = 0U;
    const uint8_t se = classify(in->enc_valid[i], in->q_enc[i], cfg->q_limit[i], enc_isolated(js->isolation));
    const uint8_t stt = classify(in->tach_valid[i], in->qd_tach[i], cfg->qd_limit[i], tach_isolated(js->isolation));
    const bool enc_raw = (se == (uint8_t)THMB_SAMPLE_OK) || (se == (uint8_t)THMB_SAMPLE_ISOLATED);
    const bool tach_raw = (stt == (uint8_t)THMB_SAMPLE_OK) || (stt == (uint8_t)THMB_SAMPLE_ISOLATED);
    const jsample_t s = {in->q_enc[i], in->qd_tach[i], in->q_des[i], in->qd_des[i], se == (uint8_t)THMB_SAMPLE_OK,
                         stt == (uint8_t)THMB_SAMPLE_OK};
    const uint8_t reasons[2] = {se, stt};
    THMB_UNROLL3
    for (int c = 0; c < 2; c++) {
        if (reasons[c] != (uint8_t)THMB_SAMPLE_OK) {
            mon->diag.rejected[reasons[c]]++;
            flags |= (reasons[c] != (uint8_t)THMB_SAMPLE_ISOLATED) ? (uint32_t)THMB_FLAG_SAMPLE_REJECTED : 0U;
        }
    }
    jo->enc.sample = se;
    jo->tach.sample = stt;
    jo->enc.residual = enc_raw ? (s.qdes - s.qm) : 0.0f;
    jo->tach.residual = tach_raw ? (s.vdes - s.vm) : 0.0f;

    const evidence_t ev = joint_tests(mon, i, &s, jo);
    if (joint_isolate(mon, i, &ev)) {
        flags |= (uint32_t)THMB_FLAG_NEW_FAULT;
        mon->diag.detections++;
    }
    /* a sample whose isolating test exceeded is not used for the validated state, even before persistence
     * isolates its sensor (the next sample is then checked against the substitute); except when both exceeded
     * and the encoder/tacho pair test passed: the two sensors agree with each other and not with the model (a
     * plant disturbance, THMB_ISO_PENDING), so the state follows the sensors, and the next step's tests and pair
     * test start from what they measured (else the model's stale prediction would blame a healthy sensor) */
    const bool model_disagrees = ev.trap_ok && ev.enc.ex && ev.tach.ex;
    const bool enc_use = s.enc_ok && !enc_isolated(js->isolation) && (!ev.enc.ex || model_disagrees);
    const bool tach_use = s.tach_ok && !tach_isolated(js->isolation) && (!ev.tach.ex || model_disagrees);
    joint_validate(mon, i, &s, enc_use, tach_use, enc_raw, tach_raw);
    if ((!enc_isolated(js->isolation) && !ev.enc.checked) || (!tach_isolated(js->isolation) && !ev.tach.checked)) {
        flags |= (uint32_t)THMB_FLAG_NOT_CHECKED;
    }
    /* raw samples of this step for the pair test, the substitution and the window */
    js->prev_enc = enc_use;
    js->prev_tach = tach_use;
    js->q_prev = enc_use ? s.qm : 0.0f;
    js->qd_prev = tach_use ? s.vm : 0.0f;
    return flags;
}

/* Joint i, second half: store the bounds for the next step, seed the envelope and the window, output. */
static uint32_t step_joint_back(thmb_t *mon, int i, const thmb_input_t *in, float v, float epsv, float u, float F,
                                float Jb, bool model_ok, thmb_joint_out_t *jo)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const thmb_env_const_t *env = &mon->env[i];
    const bool known = (js->q_unc < mon->k.big_q[i]) && (js->qd_unc < mon->k.big_v[i]);
    js->v = v;
    js->f_bound = F;
    js->j_bound = Jb;
    js->d_bound = ((((cfg->kp[i] * (fabsf(js->q_c - js->q_v) + js->q_unc)) +
                     (cfg->kd[i] * (fabsf(js->qd_c - js->qd_v) + js->qd_unc))) + F) + epsv) * BND_UP;
    js->q_des = in->q_des[i];
    js->qd_des = in->qd_des[i];
    js->qdd_des = in->qdd_des[i];
    js->state_ok = known;
    js->have_prev = model_ok && known;
    if (!js->have_prev) {
        js->env_on = false;
        js->win_on = false;
    }
    if (js->have_prev && !js->env_on) {
        js->env_e = in->q_des[i] - js->q_v;
        js->env_ed = in->qd_des[i] - js->qd_v;
        js->env_be = (env->pos.nq * js->q_unc) + (env->pos.nv * js->qd_unc);
        js->env_bv = (env->vel.nq * js->q_unc) + (env->vel.nv * js->qd_unc);
        js->env_on = true;
    }
    if (js->have_prev && !js->win_on && js->prev_enc && js->prev_tach) {
        js->win_q0 = in->q_enc[i];
        js->win_qd0 = in->qd_tach[i];
        js->win_trap = 0.0f;
        js->win_vint = 0.0f;
        js->win_fint = 0.0f;
        js->win_rnd = 0.0f;
        js->win_n = 0U;
        js->win_on = true;
    }
    /* every value below is finite by construction (clamped, or checked in step_model) */
    jo->q_valid = js->q_v;
    jo->qd_valid = js->qd_v;
    jo->q_unc = js->q_unc;
    jo->qd_unc = js->qd_unc;
    jo->u = u;
    jo->f_bound = model_ok ? F : 0.0f;
    jo->jerk = model_ok ? Jb : 0.0f;
    jo->isolation = js->isolation;
    jo->enc.fault = enc_isolated(js->isolation);
    jo->tach.fault = tach_isolated(js->isolation);
    return (jo->enc.fault || jo->tach.fault) ? (uint32_t)THMB_FLAG_FAULT_LATCHED : 0U;
}

thmb_status_t thmb_step(thmb_t *mon, const thmb_input_t *in, thmb_output_t *out)
{
    bool gap = false;
    const thmb_status_t st = step_admit(mon, in, out, &gap);
    if (st != THMB_OK) {
        return st;
    }
    out->cycle = in->cycle;
    uint32_t flags = 0U;
    if (gap) {
        mon->diag.cycle_gaps++;
        flags |= (uint32_t)THMB_FLAG_CYCLE_GAP;
        for (int i = 0; i < THMB_NJ; i++) {
            joint_restart(&mon->j[i]);
        }
    }
    mon->diag.steps++;
    for (int i = 0; i < THMB_NJ; i++) {
        flags |= step_joint_front(mon, i, in, &out->joint[i]);
    }
    float v[THMB_NJ];
    float epsv[THMB_NJ];
    float u[THMB_NJ];
    float F[THMB_NJ];
    float Jb[THMB_NJ];
    const bool model_ok = step_model(mon, in, v, epsv, u, F, Jb);
    if (!model_ok) {
        flags |= (uint32_t)THMB_FLAG_MODEL_FALLBACK;
        mon->diag.model_fallbacks++;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        flags |= step_joint_back(mon, i, in, v[i], epsv[i], u[i], F[i], Jb[i], model_ok, &out->joint[i]);
    }
    out->flags = flags;
    return THMB_OK;
}

/* ---- the rest of the API ----------------------------------------------------------------------------------------- */

thmb_status_t thmb_note_cost(thmb_t *mon, uint32_t cost, thmb_output_t *out)
{
    if ((mon == NULL) || (out == NULL)) {
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        return THMB_ERR_NOT_INIT;
    }
    mon->diag.cost_last = cost;
    if (cost > mon->diag.cost_worst) {
        mon->diag.cost_worst = cost;
    }
    if ((mon->cfg.budget_cycles > 0U) && (cost > mon->cfg.budget_cycles)) {
        mon->diag.overruns++;
        out->flags |= (uint32_t)THMB_FLAG_OVERRUN;
    }
    return THMB_OK;
}

thmb_status_t thmb_reset(thmb_t *mon)
{
    if (mon == NULL) {
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        return THMB_ERR_NOT_INIT;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        joint_restart(js);
        js->isolation = (uint8_t)THMB_ISO_NONE;
        js->q_unc = mon->k.big_q[i];
        js->qd_unc = mon->k.big_v[i];
    }
    return THMB_OK;
}

thmb_status_t thmb_get_diag(const thmb_t *mon, thmb_diag_t *diag)
{
    if ((mon == NULL) || (diag == NULL)) {
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        return THMB_ERR_NOT_INIT;
    }
    *diag = mon->diag;
    return THMB_OK;
}

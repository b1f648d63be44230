/*
 * test_model.c - cmocka tests of the PUMA 560 model (firmware/core/thmb_model*.c) and the 3x3 LDL^T solver.
 *
 * Ground truth: the test vectors of ../shared/reference/puma560-akb.md section 4 ("9p" rows: the 9-parameter
 * model with the AKB86 values, computed independently in double precision), printed to 5 decimals and compared
 * here at 1e-4 absolute. The other tests check properties: symmetry and positive definiteness of M over the
 * joint ranges, consistency Y p + tau0 == M qdd + N, finiteness at the input limits, every error code.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#include "thmb_model.h"
#include "thmb_robot_gen.h"

#define NJ THMB_NJ
#define NP THMB_NP
#define PI 3.14159265358979323846
#define VEC_TOL 1e-4 /* section 4 values are printed to 5 decimals */
/* C before C23 does not convert float (*)[3] to const float (*)[3] implicitly. */
#define CM(m) ((const float(*)[NJ])(m))

/* ---- helpers ------------------------------------------------------------------------------------------------ */

static uint32_t rng_state = 0x12345678U;

static double urand(double lo, double hi) /* xorshift32, deterministic */
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 17;
    rng_state ^= rng_state << 5;
    return lo + (hi - lo) * ((double)rng_state / 4294967296.0);
}

static void near(double got, double want, double tol, const char *what, int i, int j)
{
    if (!(fabs(got - want) <= tol)) {
        print_error("%s[%d][%d]: got %.7f, want %.7f (tol %.1e)\n", what, i, j, got, want, tol);
        fail();
    }
}

static void trig_of(double q1, double q2, double q3, thmb_trig_t *t)
{
    const float q[NJ] = {(float)q1, (float)q2, (float)q3};
    assert_int_equal(thmb_model_trig(q, t), THMB_OK);
}

static int all_finite(const float *v, int n)
{
    for (int i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int all_zero(const float *v, int n)
{
    for (int i = 0; i < n; i++) {
        if (fabsf(v[i]) > 0.0f) {
            return 0;
        }
    }
    return 1;
}

static void fill(float *v, int n, float x)
{
    for (int i = 0; i < n; i++) {
        v[i] = x;
    }
}

/* ---- section 4 test vectors ("9p" rows) -------------------------------------------------------------------- */

static const double vec_q[3][3] = {{0.0, 0.0, 0.0}, {0.0, PI / 2.0, -PI / 2.0}, {0.3, -0.8, 1.2}};
static const double vec_M[3][3][3] = {
    {{4.0325, -0.02501, -0.05043}, {-0.02501, 6.35882, 0.08952}, {-0.05043, 0.08952, 0.95195}},
    {{2.66371, 0.55886, -0.05043}, {0.55886, 6.06865, -0.05556}, {-0.05043, -0.05556, 0.95195}},
    {{3.41853, -0.46582, -0.04645}, {-0.46582, 6.62927, 0.22474}, {-0.04645, 0.22474, 0.95195}},
};
static const double vec_g[3][3] = {{0.0, -31.93979, 0.0}, {0.0, 1.02416, 0.0}, {0.0, -24.27094, -1.28359}};

static const double S_q[3][3] = {{0.1, -0.4, 0.7}, {0.3, -0.8, 1.2}, {0.3, -0.8, 1.2}};
static const double S_qd[3][3] = {{0.5, -0.3, 0.2}, {-1.0, 0.8, 1.5}, {0.0, 0.0, 0.0}};
static const double S_qdd[3][3] = {{1.0, 0.5, -0.8}, {0.0, 0.0, 0.0}, {2.0, -1.0, 3.0}};
static const double S_tau[3][3] = {
    {3.70248, -28.1001, -1.73967}, {-1.32752, -24.87184, -1.43796}, {7.16352, -31.15762, 1.25460}};
static const double S1_Y[3][9] = {
    {1, 0.25925, 0.11181, 0, -0.02723, 0.12067, 0.0591, 0, -0.22562},
    {0, 0.08967, 0.38942, 0.5, -9.13043, -3.59592, -0.07058, -0.3, 3.12065},
    {0, 0, 0, 0, 0, 0, -0.07058, -0.3, 3.02807},
};
/* puma560-akb.md section 3.3, "AKB86 + Jm G^2" row, and Ia3. */
static const double b_akb[NP] = {4.03250, -1.36880, 0.18350, 6.26930, 3.25584, 0.10440, 0.07702, 0.08952, -0.33600};
static const char *const b_names[NP] = {"ZZ1R", "XX2R", "XZ2R", "ZZ2R", "MX2R", "MY2R", "XX3R", "ZZ3", "MY3"};

static void test_parameters(void **state)
{
    (void)state;
    for (int j = 0; j < NP; j++) {
        near(thmb_model_p_nom[j], b_akb[j], 5e-6 + 1e-5, "p_akb", j, 0);
        assert_string_equal(thmb_model_param_name(j), b_names[j]);
    }
    near(thmb_model_gen_m_known[2][2], 0.86243, 1e-5, "ia3", 0, 0);
    assert_string_equal(thmb_model_param_name(-1), "");
    assert_string_equal(thmb_model_param_name(NP), "");
    const char *const x_names[THMB_NX] = {"MX3", "XY3", "XZ3", "YZ3"};
    for (int j = 0; j < THMB_NX; j++) {
        assert_string_equal(thmb_model_xparam_name(j), x_names[j]);
    }
    assert_string_equal(thmb_model_xparam_name(-1), "");
    assert_string_equal(thmb_model_xparam_name(THMB_NX), "");
}

/* The out-of-span columns and |dM/dp| (issue 14): Yx(q, 0, e_k) - Yx(q, 0, 0) is column k of M_x; A = sum w |dM/dp|
 * bounds |M(p + d) - M(p)| for |d| <= w and is reached at the sign vertex of each entry. */
static void test_extended_model(void **state)
{
    (void)state;
    double worst_col = 0.0, worst_vertex = 0.0;
    for (int t = 0; t < 500; t++) {
        const float q[NJ] = {0.0f, (float)urand(-3.1, 3.1), (float)urand(-3.1, 3.1)};
        thmb_trig_t tr;
        assert_int_equal(thmb_model_trig(q, &tr), THMB_OK);
        const float z[NJ] = {0.0f, 0.0f, 0.0f};
        float px[THMB_NX], w[NP], wx[THMB_NX];
        for (int j = 0; j < THMB_NX; j++) {
            px[j] = (float)urand(-1.0, 1.0);
            wx[j] = (float)urand(0.0, 1.0);
        }
        for (int j = 0; j < NP; j++) {
            w[j] = (float)urand(0.0, 1.0);
        }
        float Mx[NJ][NJ], Y0[NJ][THMB_NX], Yk[NJ][THMB_NX];
        thmb_model_gen_inertia_x(&tr, px, Mx);
        thmb_model_gen_regressor_x(&tr, z, z, Y0);
        for (int k = 0; k < NJ; k++) {
            float e[NJ] = {0.0f, 0.0f, 0.0f};
            e[k] = 1.0f;
            thmb_model_gen_regressor_x(&tr, z, e, Yk);
            for (int l = 0; l < NJ; l++) {
                double col = 0.0;
                for (int j = 0; j < THMB_NX; j++) {
                    col += ((double)Yk[l][j] - Y0[l][j]) * px[j];
                }
                worst_col = fmax(worst_col, fabs(col - Mx[l][k]));
            }
        }
        float A[NJ][NJ], Ax[NJ][NJ];
        thmb_model_gen_inertia_dabs(&tr, w, A);
        thmb_model_gen_inertia_dabs_x(&tr, wx, Ax);
        for (int l = 0; l < NJ; l++) {
            for (int k = 0; k < NJ; k++) {
                /* the vertex d_j = w_j sign(dM_lk/dp_j) reaches A_lk */
                double s = 0.0, sx = 0.0;
                for (int j = 0; j < NP; j++) {
                    float e[NP] = {0.0f};
                    float M[NJ][NJ];
                    e[j] = 1.0f;
                    thmb_model_gen_inertia(&tr, e, M);
                    const double d = (double)M[l][k] - ((l == 2 && k == 2) ? (double)thmb_model_gen_m_known[2][2] : 0.0);
                    s += fabs(d) * w[j];
                }
                for (int j = 0; j < THMB_NX; j++) {
                    float e[THMB_NX] = {0.0f};
                    float M[NJ][NJ];
                    e[j] = 1.0f;
                    thmb_model_gen_inertia_x(&tr, e, M);
                    sx += fabs((double)M[l][k]) * wx[j];
                }
                worst_vertex = fmax(worst_vertex, fmax(fabs(s - A[l][k]), fabs(sx - Ax[l][k])));
                assert_true(A[l][k] >= 0.0f && Ax[l][k] >= 0.0f && A[l][k] == A[k][l] && Ax[l][k] == Ax[k][l]);
            }
        }
    }
    printf("[ info     ] out-of-span columns: Yx qdd-columns vs M_x worst %.2e; |dM/dp| vs the vertex sum worst %.2e\n",
           worst_col, worst_vertex);
    assert_true(worst_col < 1e-5);
    assert_true(worst_vertex < 1e-5);
}

static void test_vectors_inertia_gravity(void **state)
{
    (void)state;
    const float zero3[NJ] = {0.0f, 0.0f, 0.0f};
    for (int k = 0; k < 3; k++) {
        thmb_trig_t t;
        float M[NJ][NJ];
        float N[NJ];
        float tau[NJ];
        trig_of(vec_q[k][0], vec_q[k][1], vec_q[k][2], &t);
        assert_int_equal(thmb_model_inertia(&t, thmb_model_p_nom, M), THMB_OK);
        assert_int_equal(thmb_model_bias(&t, zero3, thmb_model_p_nom, N), THMB_OK);
        assert_int_equal(thmb_model_torque(&t, zero3, zero3, thmb_model_p_nom, tau), THMB_OK);
        for (int i = 0; i < NJ; i++) {
            for (int j = 0; j < NJ; j++) {
                near(M[i][j], vec_M[k][i][j], VEC_TOL, "M", i, j);
            }
            near(N[i], vec_g[k][i], VEC_TOL, "g = N(q, 0)", k, i);   /* gravity torque at rest */
            near(tau[i], vec_g[k][i], VEC_TOL, "g = tau(q, 0, 0)", k, i);
        }
    }
}

static void test_vectors_torque_regressor(void **state)
{
    (void)state;
    for (int k = 0; k < 3; k++) {
        thmb_trig_t t;
        float qd[NJ];
        float qdd[NJ];
        float tau[NJ];
        float Y[NJ][NP];
        for (int i = 0; i < NJ; i++) {
            qd[i] = (float)S_qd[k][i];
            qdd[i] = (float)S_qdd[k][i];
        }
        trig_of(S_q[k][0], S_q[k][1], S_q[k][2], &t);
        assert_int_equal(thmb_model_torque(&t, qd, qdd, thmb_model_p_nom, tau), THMB_OK);
        assert_int_equal(thmb_model_regressor(&t, qd, qdd, Y), THMB_OK);
        for (int i = 0; i < NJ; i++) {
            near(tau[i], S_tau[k][i], VEC_TOL, "tau S", k + 1, i);
            if (k == 0) {
                for (int j = 0; j < NP; j++) {
                    near(Y[i][j], S1_Y[i][j], VEC_TOL, "Y(S1)", i, j);
                }
            }
        }
    }
}

/* ---- properties --------------------------------------------------------------------------------------------- */

/* M symmetric (bit-exact) and positive definite over a 73 x 73 grid of q2, q3 in [-pi, pi], 5 degree steps. */
static void test_inertia_spd_grid(void **state)
{
    (void)state;
    double dmin = 1e30;
    int count = 0;
    for (int a = 0; a <= 72; a++) {
        for (int b = 0; b <= 72; b++) {
            thmb_trig_t t;
            float M[NJ][NJ];
            float d[NJ];
            float B[NJ] = {1.0f, 0.0f, 0.0f};
            trig_of(0.0, -PI + a * (2.0 * PI / 72.0), -PI + b * (2.0 * PI / 72.0), &t);
            assert_int_equal(thmb_model_inertia(&t, thmb_model_p_nom, M), THMB_OK);
            for (int i = 0; i < NJ; i++) {
                for (int j = 0; j < NJ; j++) {
                    assert_memory_equal(&M[i][j], &M[j][i], sizeof(float));
                }
            }
            assert_int_equal(thmb_ldlt_solve(CM(M), B, 1, d), THMB_OK);
            for (int i = 0; i < NJ; i++) {
                assert_true(d[i] > 0.0f);
                dmin = fmin(dmin, d[i]);
            }
            /* Sylvester's criterion in double as an independent check of the pivots. */
            const double m00 = M[0][0];
            const double det2 = m00 * M[1][1] - (double)M[0][1] * M[1][0];
            const double det3 = m00 * ((double)M[1][1] * M[2][2] - (double)M[1][2] * M[2][1]) -
                                (double)M[0][1] * ((double)M[1][0] * M[2][2] - (double)M[1][2] * M[2][0]) +
                                (double)M[0][2] * ((double)M[1][0] * M[2][1] - (double)M[1][1] * M[2][0]);
            assert_true(m00 > 0.0 && det2 > 0.0 && det3 > 0.0);
            count++;
        }
    }
    printf("[ info     ] M SPD at %d grid points, smallest LDL^T pivot %.5f\n", count, dmin);
}

/*
 * Y p + tau0 == M qdd + N at 20000 random states, q in [-pi, pi], qd in [-3, 3], qdd in [-10, 10].
 * Tolerance (single precision): |lhs_i - rhs_i| <= 2e-6 * (1 + sum_j |Y_ij p_j| + |tau0_i|), i.e. a relative error
 * of about 34 units of 2^-24 (float rounding) of the size of the terms that are summed; measured worst 2.7e-7.
 */
static void test_consistency(void **state)
{
    (void)state;
    double worst = 0.0;
    for (int n = 0; n < 20000; n++) {
        thmb_trig_t t;
        float qd[NJ];
        float qdd[NJ];
        float Y[NJ][NP];
        float M[NJ][NJ];
        float N[NJ];
        float tau[NJ];
        trig_of(urand(-PI, PI), urand(-PI, PI), urand(-PI, PI), &t);
        for (int i = 0; i < NJ; i++) {
            qd[i] = (float)urand(-3.0, 3.0);
            qdd[i] = (float)urand(-10.0, 10.0);
        }
        assert_int_equal(thmb_model_regressor(&t, qd, qdd, Y), THMB_OK);
        assert_int_equal(thmb_model_inertia(&t, thmb_model_p_nom, M), THMB_OK);
        assert_int_equal(thmb_model_bias(&t, qd, thmb_model_p_nom, N), THMB_OK);
        assert_int_equal(thmb_model_torque(&t, qd, qdd, thmb_model_p_nom, tau), THMB_OK);
        for (int i = 0; i < NJ; i++) {
            double lhs = 0.0;
            double scale = 1.0;
            for (int j = 0; j < NP; j++) {
                lhs += (double)Y[i][j] * thmb_model_p_nom[j];
                scale += fabs((double)Y[i][j] * thmb_model_p_nom[j]);
            }
            if (i == 2) {
                lhs += (double)thmb_model_gen_m_known[2][2] * qdd[2];
                scale += fabs((double)thmb_model_gen_m_known[2][2] * qdd[2]);
            }
            double rhs = N[i];
            for (int j = 0; j < NJ; j++) {
                rhs += (double)M[i][j] * qdd[j];
            }
            const double e1 = fabs(lhs - rhs) / scale;
            const double e2 = fabs((double)tau[i] - rhs) / scale;
            worst = fmax(worst, fmax(e1, e2));
            assert_true(e1 <= 2e-6);
            assert_true(e2 <= 2e-6);
        }
    }
    printf("[ info     ] Y p + tau0 vs M qdd + N: worst relative difference %.2e (bound 2e-6)\n", worst);
}

/* Wrapping: q and q + 2 pi k give the same trig state; large |q| is reduced accurately. */
static void test_trig_wrap(void **state)
{
    (void)state;
    const float qs[] = {0.0f, 1.0f, -3.1f, 3.1415927f, -3.1415927f, 3.2f, 7.0f, -100.0f, 123.456f, 999.9f, -1000.0f};
    double worst = 0.0;
    for (size_t k = 0; k < sizeof qs / sizeof qs[0]; k++) {
        thmb_trig_t t;
        const float q[NJ] = {qs[k], qs[k], -qs[k] * 0.5f};
        assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
        const double q2 = q[1];
        const double q3 = q[2];
        const double want[6] = {sin(q2), cos(q2), sin(q3), cos(q3), sin(q2 + q3), cos(q2 + q3)};
        const float got[6] = {t.s[0], t.c[0], t.s[1], t.c[1], t.sa[0], t.ca[0]};
        for (int i = 0; i < 6; i++) {
            worst = fmax(worst, fabs(got[i] - want[i]));
            near(got[i], want[i], 1e-6, "trig", (int)k, i);
        }
    }
    printf("[ info     ] trig vs double sin/cos of the float input, |q| <= 1000: worst %.2e\n", worst);
}

/* Every output finite for finite accepted inputs, including the extremes at the limits. */
static void test_finite_at_limits(void **state)
{
    (void)state;
    const float qv[] = {-THMB_MODEL_Q_MAX, -3.1415927f, -1.5707964f, 0.0f, 0.7853982f, 3.1415927f, THMB_MODEL_Q_MAX};
    const float dv[] = {-1.0f, -1e-30f, 0.0f, 1.0f};
    const int nq = (int)(sizeof qv / sizeof qv[0]);
    long checked = 0;
    for (int a = 0; a < nq; a++) {
        for (int b = 0; b < nq; b++) {
            thmb_trig_t t;
            const float q[NJ] = {qv[a], qv[b], qv[(a + b) % nq]};
            assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
            assert_true(all_finite(&t.s[0], 6));
            for (int v = 0; v < 4 * 4 * 4 * 4; v++) {
                float qd[NJ];
                float qdd[NJ];
                float p[NP];
                float Y[NJ][NP];
                float M[NJ][NJ];
                float N[NJ];
                float tau[NJ];
                for (int i = 0; i < NJ; i++) {
                    qd[i] = dv[(v >> (2 * i)) & 3] * THMB_MODEL_QD_MAX;
                    qdd[i] = dv[(v >> (2 * ((i + 1) % 3))) & 3] * THMB_MODEL_QDD_MAX;
                }
                for (int j = 0; j < NP; j++) {
                    p[j] = (((v >> (j % 8)) & 1) != 0 ? 1.0f : -1.0f) * THMB_MODEL_P_MAX;
                }
                assert_int_equal(thmb_model_regressor(&t, qd, qdd, Y), THMB_OK);
                assert_int_equal(thmb_model_inertia(&t, p, M), THMB_OK);
                assert_int_equal(thmb_model_bias(&t, qd, p, N), THMB_OK);
                assert_int_equal(thmb_model_torque(&t, qd, qdd, p, tau), THMB_OK);
                assert_true(all_finite(&Y[0][0], NJ * NP));
                assert_true(all_finite(&M[0][0], NJ * NJ));
                assert_true(all_finite(N, NJ));
                assert_true(all_finite(tau, NJ));
                checked++;
            }
        }
    }
    printf("[ info     ] %ld extreme states: all outputs finite\n", checked);
}

/* ---- error codes -------------------------------------------------------------------------------------------- */

static void test_errors_trig(void **state)
{
    (void)state;
    thmb_trig_t t;
    const float ok[NJ] = {0.1f, 0.2f, 0.3f};
    assert_int_equal(thmb_model_trig(ok, NULL), THMB_ERR_NULL);
    fill(&t.s[0], 6, 9.0f);
    assert_int_equal(thmb_model_trig(NULL, &t), THMB_ERR_NULL);
    assert_true(all_zero(&t.s[0], 6));
    const float bad[][NJ] = {
        {NAN, 0.0f, 0.0f}, {0.0f, INFINITY, 0.0f}, {0.0f, 0.0f, -INFINITY}, /* nonfinite */
        {1001.0f, 0.0f, 0.0f}, {0.0f, -1e4f, 0.0f}, {0.0f, 0.0f, 3e38f},   /* range */
        {2000.0f, NAN, 0.0f},                                              /* NaN wins over range */
    };
    const thmb_status_t want[] = {THMB_ERR_NONFINITE, THMB_ERR_NONFINITE, THMB_ERR_NONFINITE, THMB_ERR_RANGE,
                                  THMB_ERR_RANGE,     THMB_ERR_RANGE,     THMB_ERR_NONFINITE};
    for (size_t k = 0; k < sizeof want / sizeof want[0]; k++) {
        fill(&t.s[0], 6, 9.0f);
        assert_int_equal(thmb_model_trig(bad[k], &t), want[k]);
        assert_true(all_zero(&t.s[0], 6));
    }
    assert_int_equal(thmb_model_trig((const float[NJ]){THMB_MODEL_Q_MAX, -THMB_MODEL_Q_MAX, 0.0f}, &t), THMB_OK);
}

/* Calls one of the four model functions with the given arguments, outputs pre-filled with garbage. */
enum { F_REG, F_INERTIA, F_BIAS, F_TORQUE };

static thmb_status_t call(int f, const thmb_trig_t *t, const float *qd, const float *qdd, const float *p, int *zeroed)
{
    float Y[NJ][NP];
    float M[NJ][NJ];
    float v[NJ];
    thmb_status_t st = THMB_OK;
    fill(&Y[0][0], NJ * NP, 7.0f);
    fill(&M[0][0], NJ * NJ, 7.0f);
    fill(v, NJ, 7.0f);
    switch (f) {
    case F_REG:
        st = thmb_model_regressor(t, qd, qdd, Y);
        *zeroed = all_zero(&Y[0][0], NJ * NP);
        break;
    case F_INERTIA:
        st = thmb_model_inertia(t, p, M);
        *zeroed = all_zero(&M[0][0], NJ * NJ);
        break;
    case F_BIAS:
        st = thmb_model_bias(t, qd, p, v);
        *zeroed = all_zero(v, NJ);
        break;
    default:
        st = thmb_model_torque(t, qd, qdd, p, v);
        *zeroed = all_zero(v, NJ);
        break;
    }
    return st;
}

static void expect(int f, const thmb_trig_t *t, const float *qd, const float *qdd, const float *p,
                   thmb_status_t want)
{
    int zeroed = 0;
    assert_int_equal(call(f, t, qd, qdd, p, &zeroed), want);
    if (want != THMB_OK) {
        assert_true(zeroed);
    }
}

static void test_errors_model(void **state)
{
    (void)state;
    thmb_trig_t t;
    trig_of(0.1, 0.2, 0.3, &t);
    const float qd[NJ] = {0.1f, -0.2f, 0.3f};
    const float qdd[NJ] = {1.0f, 2.0f, -3.0f};
    const float *p = thmb_model_p_nom;
    const int uses_qd[4] = {1, 0, 1, 1};
    const int uses_qdd[4] = {1, 0, 0, 1};
    const int uses_p[4] = {0, 1, 1, 1};
    for (int f = 0; f < 4; f++) {
        expect(f, &t, qd, qdd, p, THMB_OK);
        expect(f, NULL, qd, qdd, p, THMB_ERR_NULL);
        if (uses_qd[f]) {
            expect(f, &t, NULL, qdd, p, THMB_ERR_NULL);
        }
        if (uses_qdd[f]) {
            expect(f, &t, qd, NULL, p, THMB_ERR_NULL);
        }
        if (uses_p[f]) {
            expect(f, &t, qd, qdd, NULL, THMB_ERR_NULL);
        }
        /* a bad trig state: NaN, Inf, out of range */
        const float tv[3] = {NAN, INFINITY, 1.01f};
        const thmb_status_t tw[3] = {THMB_ERR_NONFINITE, THMB_ERR_NONFINITE, THMB_ERR_RANGE};
        for (int k = 0; k < 3; k++) {
            for (int field = 0; field < 6; field++) {
                thmb_trig_t tb = t;
                (&tb.s[0])[field] = tv[k];
                expect(f, &tb, qd, qdd, p, tw[k]);
            }
        }
        /* bad rates and parameters, in every position */
        const float vals[4] = {NAN, -INFINITY, 1.5f, 0.0f}; /* 0: replaced by 3e38 (finite, out of range) */
        const thmb_status_t vw[4] = {THMB_ERR_NONFINITE, THMB_ERR_NONFINITE, THMB_ERR_RANGE, THMB_ERR_RANGE};
        for (int k = 0; k < 4; k++) {
            for (int i = 0; i < NJ; i++) {
                float a[NJ];
                memcpy(a, qd, sizeof a);
                a[i] = (k == 3) ? 3e38f : vals[k] * THMB_MODEL_QD_MAX;
                if (uses_qd[f]) {
                    expect(f, &t, a, qdd, p, vw[k]);
                }
                memcpy(a, qdd, sizeof a);
                a[i] = (k == 3) ? 3e38f : vals[k] * THMB_MODEL_QDD_MAX;
                if (uses_qdd[f]) {
                    expect(f, &t, qd, a, p, vw[k]);
                }
            }
            for (int j = 0; j < NP; j++) {
                float pb[NP];
                memcpy(pb, p, sizeof pb);
                pb[j] = (k == 3) ? 3e38f : vals[k] * THMB_MODEL_P_MAX;
                if (uses_p[f]) {
                    expect(f, &t, qd, qdd, pb, vw[k]);
                }
            }
        }
        /* NaN wins over a range error elsewhere */
        if (uses_qd[f] && uses_p[f]) {
            float a[NJ] = {2e3f, 0.0f, 0.0f};
            float pb[NP];
            memcpy(pb, p, sizeof pb);
            pb[8] = NAN;
            expect(f, &t, a, qdd, pb, THMB_ERR_NONFINITE);
        }
    }
    /* NULL output: nothing written, THMB_ERR_NULL */
    assert_int_equal(thmb_model_regressor(&t, qd, qdd, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_model_inertia(&t, p, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_model_bias(&t, qd, p, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_model_torque(&t, qd, qdd, p, NULL), THMB_ERR_NULL);
}

/* ---- LDL^T -------------------------------------------------------------------------------------------------- */

static void test_ldlt_known_answer(void **state)
{
    (void)state;
    /* M = L D L^T with L = [1 0 0; 0.5 1 0; -0.25 0.4 1], D = diag(4, 2, 0.5) */
    const float M[NJ][NJ] = {{4.0f, 2.0f, -1.0f}, {2.0f, 3.0f, 0.3f}, {-1.0f, 0.3f, 1.07f}};
    /* X chosen, B = M X computed exactly by hand in the test (small integers and halves) */
    const double X[NJ][2] = {{1.0, -2.0}, {0.5, 4.0}, {-2.0, 0.25}};
    float B[NJ * 2];
    float d[NJ];
    for (int i = 0; i < NJ; i++) {
        for (int k = 0; k < 2; k++) {
            double s = 0.0;
            for (int j = 0; j < NJ; j++) {
                s += (double)M[i][j] * X[j][k];
            }
            B[i * 2 + k] = (float)s;
        }
    }
    assert_int_equal(thmb_ldlt_solve(M, B, 2, d), THMB_OK);
    near(d[0], 4.0, 1e-6, "d", 0, 0);
    near(d[1], 2.0, 1e-6, "d", 1, 0);
    near(d[2], 0.5, 1e-6, "d", 2, 0);
    for (int i = 0; i < NJ; i++) {
        for (int k = 0; k < 2; k++) {
            near(B[i * 2 + k], X[i][k], 1e-5, "X", i, k);
        }
    }
    /* d may be NULL; the upper triangle is not read */
    float M2[NJ][NJ];
    memcpy(M2, M, sizeof M2);
    M2[0][1] = NAN;
    M2[0][2] = 1e30f;
    M2[1][2] = -7.0f;
    float b1[NJ] = {4.0f, 2.0f, -1.0f}; /* first column of M: x = e1 */
    assert_int_equal(thmb_ldlt_solve(CM(M2), b1, 1, NULL), THMB_OK);
    near(b1[0], 1.0, 1e-6, "x", 0, 0);
    near(b1[1], 0.0, 1e-6, "x", 1, 0);
    near(b1[2], 0.0, 1e-6, "x", 2, 0);
}

/* M^-1 Y for the model's own M at random states: M X == Y back-substituted in double. */
static void test_ldlt_model(void **state)
{
    (void)state;
    double worst = 0.0;
    for (int n = 0; n < 2000; n++) {
        thmb_trig_t t;
        float M[NJ][NJ];
        float Y[NJ][NP];
        float X[NJ][NP];
        float qd[NJ];
        float qdd[NJ];
        trig_of(urand(-PI, PI), urand(-PI, PI), urand(-PI, PI), &t);
        for (int i = 0; i < NJ; i++) {
            qd[i] = (float)urand(-3.0, 3.0);
            qdd[i] = (float)urand(-10.0, 10.0);
        }
        assert_int_equal(thmb_model_inertia(&t, thmb_model_p_nom, M), THMB_OK);
        assert_int_equal(thmb_model_regressor(&t, qd, qdd, Y), THMB_OK);
        memcpy(X, Y, sizeof X);
        assert_int_equal(thmb_ldlt_solve(CM(M), &X[0][0], NP, NULL), THMB_OK);
        for (int i = 0; i < NJ; i++) {
            for (int k = 0; k < NP; k++) {
                double s = 0.0;
                for (int j = 0; j < NJ; j++) {
                    s += (double)M[i][j] * X[j][k];
                }
                const double e = fabs(s - Y[i][k]) / (1.0 + fabs(Y[i][k]));
                worst = fmax(worst, e);
                assert_true(e <= 1e-5);
            }
        }
    }
    printf("[ info     ] LDL^T: |M X - Y| / (1 + |Y|) worst %.2e over 2000 states\n", worst);
}

static void test_ldlt_errors(void **state)
{
    (void)state;
    const float good[NJ][NJ] = {{4.0f, 2.0f, -1.0f}, {2.0f, 3.0f, 0.3f}, {-1.0f, 0.3f, 1.07f}};
    float B[NJ * NP];
    float d[NJ];
    /* NULL and nrhs range: B untouched, d zeroed */
    fill(B, NJ * NP, 5.0f);
    fill(d, NJ, 5.0f);
    assert_int_equal(thmb_ldlt_solve(NULL, B, 1, d), THMB_ERR_NULL);
    assert_true(all_zero(d, NJ));
    assert_int_equal(thmb_ldlt_solve(good, NULL, 1, d), THMB_ERR_NULL);
    const int bad_n[] = {0, -1, NP + 1, 1000};
    for (size_t k = 0; k < sizeof bad_n / sizeof bad_n[0]; k++) {
        fill(d, NJ, 5.0f);
        assert_int_equal(thmb_ldlt_solve(good, B, bad_n[k], d), THMB_ERR_RANGE);
        assert_true(all_zero(d, NJ));
    }
    for (int i = 0; i < NJ * NP; i++) {
        assert_true(fabsf(B[i] - 5.0f) <= 0.0f); /* untouched */
    }
    assert_int_equal(thmb_ldlt_solve(good, B, NP, NULL), THMB_OK);
    /* not SPD: each pivot in turn non-positive, NaN or Inf; X zeroed */
    struct { int i, j; float v; int piv; } cases[] = {
        {0, 0, 0.0f, 0},      {0, 0, -1.0f, 0},       {0, 0, NAN, 0},     {0, 0, INFINITY, 0},
        {1, 1, 1.0f, 1},      {1, 0, 4.0f, 1},               {1, 1, NAN, 1},
        {2, 2, 0.3f, 2},      {2, 2, -INFINITY, 2},   {2, 1, NAN, 2},     {1, 0, INFINITY, 1},
        {2, 0, NAN, 2},
    };
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        float M[NJ][NJ];
        memcpy(M, good, sizeof M);
        M[cases[k].i][cases[k].j] = cases[k].v;
        M[cases[k].j][cases[k].i] = cases[k].v;
        fill(B, NJ * NP, 5.0f);
        fill(d, NJ, 5.0f);
        assert_int_equal(thmb_ldlt_solve(CM(M), B, NP, d), THMB_ERR_NOT_SPD);
        assert_true(all_zero(B, NJ * NP));
        for (int i = cases[k].piv + 1; i < NJ; i++) {
            assert_true(all_zero(&d[i], 1)); /* pivots past the failing one are 0 */
        }
        assert_false(d[cases[k].piv] > 0.0f && d[cases[k].piv] <= 3.4e38f);
    }
    /* non-finite right-hand side, and overflow through a tiny positive pivot: THMB_ERR_NONFINITE, X zeroed */
    fill(B, NJ * 2, 1.0f);
    B[3] = NAN;
    assert_int_equal(thmb_ldlt_solve(good, B, 2, d), THMB_ERR_NONFINITE);
    assert_true(all_zero(B, NJ * 2));
    const float tiny[NJ][NJ] = {{1e-38f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}};
    fill(B, NJ, 1e10f);
    assert_int_equal(thmb_ldlt_solve(tiny, B, 1, d), THMB_ERR_NONFINITE);
    assert_true(all_zero(B, NJ));
}

/* thmb_ldlt_inverse() == thmb_ldlt_solve(M, I, 3) bit for bit: the model's M at random states, random SPD
 * matrices over 12 decades of scale (with tiny, signed-zero and huge multipliers), and the error cases. */
static void ldlt_inverse_same(const float M[NJ][NJ], thmb_status_t want)
{
    float B[NJ * NJ] = {1.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 1.0f};
    float Minv[NJ][NJ];
    fill(&Minv[0][0], NJ * NJ, 7.0f);
    const thmb_status_t s1 = thmb_ldlt_solve(M, B, NJ, NULL);
    const thmb_status_t s2 = thmb_ldlt_inverse(M, Minv);
    assert_int_equal(s1, want);
    assert_int_equal(s2, want);
    assert_memory_equal(B, &Minv[0][0], sizeof B);
}

static void test_ldlt_inverse(void **state)
{
    (void)state;
    int n_model = 0;
    for (int n = 0; n < 2000; n++) {
        thmb_trig_t t;
        float M[NJ][NJ];
        trig_of(urand(-PI, PI), urand(-PI, PI), urand(-PI, PI), &t);
        assert_int_equal(thmb_model_inertia(&t, thmb_model_p_nom, M), THMB_OK);
        ldlt_inverse_same(CM(M), THMB_OK);
        n_model++;
    }
    for (int n = 0; n < 20000; n++) {
        /* M = A A^T + diag, A with entries of random sign and magnitude 10^[-6, 6] (some exactly 0 or -0) */
        double A[NJ][NJ];
        for (int i = 0; i < NJ; i++) {
            for (int j = 0; j < NJ; j++) {
                const double m = pow(10.0, urand(-6.0, 6.0));
                const double r = urand(0.0, 1.0);
                A[i][j] = (r < 0.05) ? 0.0 : ((r < 0.1) ? -0.0 : ((r < 0.55) ? m : -m));
            }
        }
        float M[NJ][NJ];
        for (int i = 0; i < NJ; i++) {
            for (int j = 0; j < NJ; j++) {
                double s = (i == j) ? pow(10.0, urand(-6.0, 6.0)) : 0.0;
                for (int k = 0; k < NJ; k++) {
                    s += A[i][k] * A[j][k];
                }
                M[i][j] = (float)s;
            }
        }
        float B[NJ * NJ] = {1.0f, 0.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 0.0f, 1.0f};
        float Minv[NJ][NJ];
        const thmb_status_t s1 = thmb_ldlt_solve(CM(M), B, NJ, NULL);
        assert_int_equal(thmb_ldlt_inverse(CM(M), Minv), s1); /* OK, or NOT_SPD/NONFINITE after float rounding */
        assert_memory_equal(B, &Minv[0][0], sizeof B);
    }
    /* errors: NULL, not SPD (a pivot 0, negative, NaN, Inf), overflow through a tiny pivot: Minv zeroed */
    const float good[NJ][NJ] = {{4.0f, 2.0f, -1.0f}, {2.0f, 3.0f, 0.3f}, {-1.0f, 0.3f, 1.07f}};
    float Minv[NJ][NJ];
    assert_int_equal(thmb_ldlt_inverse(NULL, Minv), THMB_ERR_NULL);
    assert_int_equal(thmb_ldlt_inverse(good, NULL), THMB_ERR_NULL);
    const float bad[] = {0.0f, -1.0f, NAN, INFINITY};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        for (int p = 0; p < NJ; p++) {
            float M[NJ][NJ];
            memcpy(M, good, sizeof M);
            M[p][p] = bad[k];
            ldlt_inverse_same(CM(M), THMB_ERR_NOT_SPD);
        }
    }
    /* every entry finite (2e38 on the diagonal), their sum is not: the same overflow check as the solve */
    const float tiny[NJ][NJ] = {{5e-39f, 0.0f, 0.0f}, {0.0f, 5e-39f, 0.0f}, {0.0f, 0.0f, 5e-39f}};
    ldlt_inverse_same(tiny, THMB_ERR_NONFINITE);
    printf("[ info     ] LDL^T inverse: bit-identical to the solve on %d model and 20000 random matrices\n", n_model);
}

static void test_status_names(void **state)
{
    (void)state;
    assert_string_equal(thmb_status_name(THMB_OK), "THMB_OK");
    assert_string_equal(thmb_status_name(THMB_ERR_NULL), "THMB_ERR_NULL");
    assert_string_equal(thmb_status_name(THMB_ERR_NONFINITE), "THMB_ERR_NONFINITE");
    assert_string_equal(thmb_status_name(THMB_ERR_RANGE), "THMB_ERR_RANGE");
    assert_string_equal(thmb_status_name(THMB_ERR_NOT_SPD), "THMB_ERR_NOT_SPD");
    assert_string_equal(thmb_status_name(THMB_ERR_CFG_DT), "THMB_ERR_CFG_DT");
    assert_string_equal(thmb_status_name(THMB_ERR_CFG_LIMITS), "THMB_ERR_CFG_LIMITS");
    assert_string_equal(thmb_status_name(THMB_ERR_CFG_PAYLOAD), "THMB_ERR_CFG_PAYLOAD");
    assert_string_equal(thmb_status_name(THMB_ERR_DESIRED), "THMB_ERR_DESIRED");
    assert_string_equal(thmb_status_name(1), "THMB_UNKNOWN");
    assert_string_equal(thmb_status_name(-5), "THMB_UNKNOWN");
    /* every code from 0 to 40 is either unknown or named after itself with the THMB_ prefix */
    int named = 0;
    for (int s = 0; s <= 40; s++) {
        const char *n = thmb_status_name(s);
        assert_non_null(n);
        assert_true(strncmp(n, "THMB_", 5) == 0);
        named += (strcmp(n, "THMB_UNKNOWN") != 0) ? 1 : 0;
    }
    assert_int_equal(named, 22);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_parameters),
        cmocka_unit_test(test_vectors_inertia_gravity),
        cmocka_unit_test(test_vectors_torque_regressor),
        cmocka_unit_test(test_inertia_spd_grid),
        cmocka_unit_test(test_consistency),
        cmocka_unit_test(test_trig_wrap),
        cmocka_unit_test(test_finite_at_limits),
        cmocka_unit_test(test_errors_trig),
        cmocka_unit_test(test_errors_model),
        cmocka_unit_test(test_ldlt_known_answer),
        cmocka_unit_test(test_ldlt_model),
        cmocka_unit_test(test_ldlt_errors),
        cmocka_unit_test(test_ldlt_inverse),
        cmocka_unit_test(test_status_names),
        cmocka_unit_test(test_extended_model),
    };
    return cmocka_run_group_tests_name("model", tests, NULL, NULL);
}

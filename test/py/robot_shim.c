/*
 * robot_shim.c - a tiny driver for one generated model (robots/<name>/gen/thmb_robot_gen.c) compiled alone
 * into a shared library for test/py/test_robots.py: fills thmb_trig_t (sin/cos of the float angle in double,
 * rounded to float; then the generated angle sums) and evaluates every generated function at n states.
 *
 * SPDX-License-Identifier: MIT
 */
#include <math.h>
#include <string.h>

#include "thmb_robot_gen.h"

int shim_nj(void);
int shim_np(void);
int shim_ntrig(void);
int shim_nang(void);
void shim_eval(int n, const float *q, const float *qd, const float *qdd, const float *p, float *Y, float *M,
               float *N, float *K, float *trig);
int shim_torque(int n, const float *q, const float *qd, const float *qdd, const float *p, float *tau);

int shim_nj(void) { return THMB_NJ; }
int shim_np(void) { return THMB_NP; }
int shim_ntrig(void) { return THMB_NTRIG; }
int shim_nang(void) { return THMB_NANG; }

/* The trig state of one q: sin and cos in double, rounded to float, then the angle sums. */
static void trig_of(const float *qk, thmb_trig_t *t)
{
    for (int i = 0; i < THMB_NTRIG; i++) {
        const double a = (double)qk[thmb_model_gen_qdep[i]];
        t->s[i] = (float)sin(a);
        t->c[i] = (float)cos(a);
    }
    thmb_model_gen_trig_fill(t);
}

/* q, qd, qdd: n x NJ; p: NP (the same for every state); Y: n x NJ x NP; M: n x NJ x NJ; N, K: n x NJ;
 * trig: n x THMB_TRIG_NFLOAT (the struct as floats). */
void shim_eval(int n, const float *q, const float *qd, const float *qdd, const float *p, float *Y, float *M,
               float *N, float *K, float *trig)
{
    for (int k = 0; k < n; k++) {
        thmb_trig_t t;
        trig_of(q + (k * THMB_NJ), &t);
        memcpy(trig + (k * THMB_TRIG_NFLOAT), &t, sizeof t);
        memset(Y + (k * THMB_NJ * THMB_NP), 0, sizeof(float) * THMB_NJ * THMB_NP); /* only the row bands written */
        thmb_model_gen_regressor(&t, qd + (k * THMB_NJ), qdd + (k * THMB_NJ),
                                 (float (*)[THMB_NP])(Y + (k * THMB_NJ * THMB_NP)));
        thmb_model_gen_inertia(&t, p, (float (*)[THMB_NJ])(M + (k * THMB_NJ * THMB_NJ)));
        thmb_model_gen_bias(&t, qd + (k * THMB_NJ), p, N + (k * THMB_NJ));
        thmb_model_gen_known(&t, qd + (k * THMB_NJ), qdd + (k * THMB_NJ), K + (k * THMB_NJ));
    }
}

/* tau: n x NJ, thmb_model_gen_torque() (the one-pass Newton-Euler torque); returns 0 where the robot's generator
 * emits none (THMB_MODEL_GEN_TORQUE 0), else 1. */
int shim_torque(int n, const float *q, const float *qd, const float *qdd, const float *p, float *tau)
{
#if THMB_MODEL_GEN_TORQUE
    for (int k = 0; k < n; k++) {
        thmb_trig_t t;
        trig_of(q + (k * THMB_NJ), &t);
        thmb_model_gen_torque(&t, qd + (k * THMB_NJ), qdd + (k * THMB_NJ), p, tau + (k * THMB_NJ));
    }
    return 1;
#else
    (void)n;
    (void)q;
    (void)qd;
    (void)qdd;
    (void)p;
    (void)tau;
    return 0;
#endif
}

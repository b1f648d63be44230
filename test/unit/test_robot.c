/*
 * test_robot.c - the core built for any robot (make ROBOT=<name> test-robot-core): cmocka tests that need nothing
 * but the robot's generated model.
 *
 *   - the library reports the robot it was built for; thmb_config_default() gives the robot's defaults; thmb_init()
 *     accepts them, or, where their box gives eps >= THMB_EPS_MAX, the box with dp_rel halved (at most 3 times; the
 *     factor and the refusal are printed: the generic |dM/dp| bound is state-independent, see docs/robots.md);
 *   - the LDL^T solve and inverse agree bit for bit and M M^-1 = I at random states of the robot's M;
 *   - fault-free closed loop: a sine on every joint (amplitude 0.3-0.6 rad, 0.2-0.5 Hz) driven by the computed-torque
 *     controller on a rigid arm whose true parameters lie inside the default box (test/common/thmb_rigid_plant.h:
 *     the robot's own generated model, RK4), quantised encoders, tachometer noise inside its bound: no flag of a
 *     fault, no model fallback, every output finite, for 3000 cycles;
 *   - the same loop with joint 1's encoder stuck from cycle 1300: the fault is flagged at a later cycle (printed) and
 *     isolated to the encoder of joint 1.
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

#include "thmb.h"
#include "thmb_model.h"
#include "../common/thmb_rigid_plant.h"

static thmb_t g_mon;

static uint64_t rng_state = 0x9E3779B97F4A7C15ULL;

/* uniform in [-1, 1) (xorshift64*) */
static double rng_uni(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    const uint64_t r = rng_state * 0x2545F4914F6CDD1DULL;
    return ((double)(r >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

/*
 * The robot's defaults (thmb_config_default(): robot.toml's uncertainty), with the relative half-widths halved until
 * thmb_init() accepts the box (at most 3 times): *scale gets the factor used (1: the defaults as they are).
 */
static thmb_status_t robot_config(thmb_config_t *cfg, float *scale, thmb_cfg_report_t *rep)
{
    thmb_config_default(cfg);
    *scale = 1.0f;
    thmb_status_t st = thmb_init_report(&g_mon, cfg, rep);
    for (int n = 0; (n < 3) && (st == THMB_ERR_CFG_PARAM_RANGE) && (rep->reason == (uint8_t)THMB_WHY_EPS); n++) {
        *scale *= 0.5f;
        for (int j = 0; j < THMB_NP; j++) {
            cfg->dp_rel[j] *= 0.5f;
        }
        st = thmb_init_report(&g_mon, cfg, rep);
    }
    return st;
}

static void test_defaults_init(void **state)
{
    (void)state;
    assert_string_equal(thmb_robot_name(), THMB_ROBOT_NAME);
    thmb_config_t cfg;
    thmb_config_default(&cfg);
    for (int j = 0; j < THMB_NP; j++) {
        assert_true(cfg.p_est[j] == thmb_model_p_nom[j]);
    }
    thmb_cfg_report_t rep;
    const thmb_status_t st0 = thmb_init_report(&g_mon, &cfg, &rep);
    if (st0 != THMB_OK) {
        print_message("    the defaults refused: status %d reason %d key %s value %g limit %g joint %d param %d\n",
                      (int)st0, (int)rep.reason, rep.key, (double)rep.value, (double)rep.limit, (int)rep.joint + 1,
                      (int)rep.param);
    }
    float scale = 1.0f;
    const thmb_status_t st = robot_config(&cfg, &scale, &rep);
    assert_int_equal(st, THMB_OK);
    print_message("    accepted with dp_rel x %.3g of the defaults\n", (double)scale);
    print_message("    %s: NJ %d, NP %d, NX %d; eps of the accepted box over the init grid %.4f (joint %d)\n", THMB_ROBOT_NAME, THMB_NJ, THMB_NP, THMB_NX, (double)rep.value, (int)rep.joint + 1);
}

/* thmb_ldlt_inverse() == thmb_ldlt_solve(M, I) bit for bit, and M M^-1 close to I, at random states of the model. */
static void test_ldlt(void **state)
{
    (void)state;
    double worst = 0.0;
    for (int n = 0; n < 2000; n++) {
        float q[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q[i] = (float)(3.14159 * rng_uni());
        }
        thmb_trig_t t;
        float M[THMB_NJ][THMB_NJ];
        float Minv[THMB_NJ][THMB_NJ];
        float B[THMB_NJ * THMB_NJ];
        assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
        assert_int_equal(thmb_model_inertia(&t, thmb_model_p_nom, M), THMB_OK);
        for (int i = 0; i < THMB_NJ * THMB_NJ; i++) {
            B[i] = ((i / THMB_NJ) == (i % THMB_NJ)) ? 1.0f : 0.0f;
        }
        const float(*const Mc)[THMB_NJ] = (const float(*)[THMB_NJ])M;
        assert_int_equal(thmb_ldlt_solve(Mc, B, THMB_NJ, NULL), THMB_OK);
        assert_int_equal(thmb_ldlt_inverse(Mc, Minv), THMB_OK);
        for (int i = 0; i < THMB_NJ; i++) {
            for (int k = 0; k < THMB_NJ; k++) {
                uint32_t a;
                uint32_t b;
                memcpy(&a, &Minv[i][k], 4);
                memcpy(&b, &B[(i * THMB_NJ) + k], 4);
                assert_int_equal(a, b);
                double s = 0.0;
                double sa = 0.0;
                for (int m = 0; m < THMB_NJ; m++) {
                    s += (double)M[i][m] * (double)Minv[m][k];
                    sa += fabs((double)M[i][m] * (double)Minv[m][k]);
                }
                const double e = fabs(s - ((i == k) ? 1.0 : 0.0)) / sa;
                worst = (e > worst) ? e : worst;
            }
        }
    }
    print_message("    LDL^T: inverse == solve(M, I) bit for bit at 2000 states; max |M M^-1 - I| / |M| |M^-1| %.2e\n",
                  worst);
    assert_true(worst < 1e-4);
}

/* The closed loop: returns the first cycle with THMB_FLAG_NEW_FAULT (or -1); *iso the isolation of joint 1 at the
 * end; counts steps with a fallback or a non-finite output. */
static int closed_loop(int stuck_from, int steps, uint8_t *iso, int *fallbacks, int *nonfinite)
{
    thmb_config_t cfg;
    float scale = 1.0f;
    thmb_cfg_report_t rep;
    assert_int_equal(robot_config(&cfg, &scale, &rep), THMB_OK);
    rng_state = 0x1234567ULL;
    float p_true[THMB_NP];
    for (int j = 0; j < THMB_NP; j++) {
        /* inside the box: |p_true - p_est| <= max(dp, dp_rel |p_est|) / 2 */
        const float w = fmaxf(cfg.dp[j], cfg.dp_rel[j] * fabsf(cfg.p_est[j]));
        p_true[j] = cfg.p_est[j] + 0.5f * w * (float)rng_uni();
    }
    double amp[THMB_NJ];
    double om[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        amp[i] = 0.3 + 0.06 * (double)i;
        om[i] = 2.0 * 3.141592653589793 * (0.2 + 0.06 * (double)i);
    }
    float q[THMB_NJ];
    float qd[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        q[i] = 0.0f;
        qd[i] = (float)(amp[i] * om[i]);
    }
    thmb_input_t in;
    thmb_output_t out;
    memset(&in, 0, sizeof(in));
    memset(&out, 0, sizeof(out));
    float stuck = 0.0f;
    int first = -1;
    *fallbacks = 0;
    *nonfinite = 0;
    for (int k = 0; k < steps; k++) {
        const double tk = (double)k * (double)cfg.dt_s;
        float q_d[THMB_NJ];
        float qd_d[THMB_NJ];
        float qdd_d[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q_d[i] = (float)(amp[i] * sin(om[i] * tk));
            qd_d[i] = (float)(amp[i] * om[i] * cos(om[i] * tk));
            qdd_d[i] = (float)(-amp[i] * om[i] * om[i] * sin(om[i] * tk));
            const float res = cfg.enc_res_rad[i];
            in.q_des[i] = q_d[i];
            in.qd_des[i] = qd_d[i];
            in.qdd_des[i] = qdd_d[i];
            in.q_enc[i] = res * roundf(q[i] / res);
            in.qd_tach[i] = qd[i] + 0.5f * cfg.tach_noise[i] * (float)rng_uni();
            in.enc_valid[i] = true;
            in.tach_valid[i] = true;
        }
        if ((stuck_from >= 0) && (k >= stuck_from)) {
            if (k == stuck_from) {
                stuck = in.q_enc[0];
            }
            in.q_enc[0] = stuck;
        }
        in.cycle = (uint32_t)k;
        assert_int_equal(thmb_step(&g_mon, &in, &out), THMB_OK);
        if (((out.flags & THMB_FLAG_NEW_FAULT) != 0U) && (first < 0)) {
            first = k;
        }
        *fallbacks += ((out.flags & THMB_FLAG_MODEL_FALLBACK) != 0U) ? 1 : 0;
        bool fin = true;
        for (int i = 0; i < THMB_NJ; i++) {
            const thmb_joint_out_t *jo = &out.joint[i];
            fin = fin && isfinite(jo->q_valid) && isfinite(jo->qd_valid) && isfinite(jo->q_unc) &&
                  isfinite(jo->qd_unc) && isfinite(jo->u) && isfinite(jo->f_bound) && isfinite(jo->jerk) &&
                  isfinite(jo->enc.ratio) && isfinite(jo->tach.ratio);
        }
        *nonfinite += fin ? 0 : 1;
        /* the controller uses the validated values (substitution), as the paper's set-up */
        float qc[THMB_NJ];
        float qdc[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            qc[i] = out.joint[i].q_valid;
            qdc[i] = out.joint[i].qd_valid;
        }
        assert_true(rigid_cycle(&cfg, p_true, q_d, qd_d, qdd_d, q, qd, qc, qdc));
    }
    *iso = out.joint[0].isolation;
    return first;
}

static void test_fault_free(void **state)
{
    (void)state;
    uint8_t iso = 0U;
    int fb = 0;
    int nf = 0;
    const int first = closed_loop(-1, 3000, &iso, &fb, &nf);
    print_message("    fault-free rigid-arm loop, 3000 cycles: first fault flag %d (-1: none), fallbacks %d, "
                  "non-finite outputs %d\n", first, fb, nf);
    assert_int_equal(first, -1);
    assert_int_equal(fb, 0);
    assert_int_equal(nf, 0);
    assert_int_equal(iso, THMB_ISO_NONE);
}

static void test_stuck_encoder(void **state)
{
    (void)state;
    uint8_t iso = 0U;
    int fb = 0;
    int nf = 0;
    const int first = closed_loop(1300, 3000, &iso, &fb, &nf);
    print_message("    joint-1 encoder stuck from cycle 1300: flagged at cycle %d, isolation of joint 1 at the end %d "
                  "(%d = encoder), fallbacks %d\n", first, (int)iso, (int)THMB_ISO_ENCODER, fb);
    assert_true(first >= 1300);
    assert_int_equal(iso, THMB_ISO_ENCODER);
    assert_int_equal(nf, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_init),
        cmocka_unit_test(test_ldlt),
        cmocka_unit_test(test_fault_free),
        cmocka_unit_test(test_stuck_encoder),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}

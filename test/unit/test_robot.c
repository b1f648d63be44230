/*
 * test_robot.c - the core built for any robot (make ROBOT=<name> test-robot-core): cmocka tests that need nothing
 * but the robot's generated model.
 *
 *   - the library reports the robot it was built for; thmb_config_default() gives the robot's defaults; thmb_init()
 *     accepts them, or, where their box gives eps >= THMB_EPS_MAX, the box with dp_rel halved (at most 3 times; the
 *     factor and the refusal are printed: the generic |dM/dp| bound is state-independent, see docs/robots.md);
 *   - the LDL^T solve and inverse agree bit for bit and M M^-1 = I at random states of the robot's M, and every row sum
 *     of |M^-1 M - I| is at most 5e-6, half the padding of eps;
 *   - fault-free closed loop: a sine on every joint (amplitude 0.3-0.6 rad, 0.2-0.5 Hz) driven by the computed-torque
 *     controller on a rigid arm whose true parameters lie inside the default box (test/common/thmb_rigid_plant.h:
 *     the robot's own generated model, RK4), quantised encoders, tachometer noise inside its bound: no flag of a
 *     fault, no model fallback, every output finite, for 3000 cycles;
 *   - the same loop with joint 1's encoder stuck from cycle 1300: the fault is flagged at a later cycle (printed) and
 *     isolated to the encoder of joint 1;
 *   - (more than three joints) the undecided step's second hypothesis: the bounds of the change of the regressor and
 *     of M^ hold at random pairs of states, and so does the u they give;
 *   - the weighted rows of the true-M factor (eps_weighted()) hold against the exact weighted rows over the box.
 *
 * Like test_monitor.c it includes thmb_monitor.c (its private helpers) and links the other core objects only.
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
#include "thmb_robot_gen.h"
/* the core itself (its private helpers: eps_weighted()), as in test_monitor.c: linked without thmb_monitor.o */
#include "../../firmware/core/thmb_monitor.c"
#include "../common/thmb_robot_loop.h"

static thmb_t g_mon;

/* uniform in [-1, 1) for the LDL^T states */
static double rng_uni(void)
{
    return loop_uni();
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
    const thmb_status_t st = robot_config(&g_mon, &cfg, &scale, &rep);
    assert_int_equal(st, THMB_OK);
    print_message("    accepted with dp_rel x %.3g of the defaults\n", (double)scale);
    print_message("    %s: NJ %d, NP %d, NX %d; eps of the accepted box over the init grid %.4f (joint %d)\n", THMB_ROBOT_NAME, THMB_NJ, THMB_NP, THMB_NX, (double)rep.value, (int)rep.joint + 1);
}

/* thmb_ldlt_inverse() == thmb_ldlt_solve(M, I) bit for bit, and M M^-1 close to I, at random states of the model. */
static void test_ldlt(void **state)
{
    (void)state;
    double worst = 0.0;
    double row_res = 0.0; /* max_i sum_k |(M^-1 M - I)_ik|: the inversion residual the 1e-5 padding of eps allows */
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
            double r = 0.0;
            for (int k = 0; k < THMB_NJ; k++) {
                double s = (i == k) ? -1.0 : 0.0;
                for (int m = 0; m < THMB_NJ; m++) {
                    s += (double)Minv[i][m] * (double)M[m][k];
                }
                r += fabs(s);
            }
            row_res = (r > row_res) ? r : row_res;
        }
    }
    print_message("    LDL^T: inverse == solve(M, I) bit for bit at 2000 states; max |M M^-1 - I| / |M| |M^-1| %.2e\n",
                  worst);
    /* docs/method.md section 4.5: the padding of eps (1e-5) covers the rounding of M_f and M_f^-1; the inversion's part
     * is asserted to use at most half of it (test_robots.py measures M_f's against Pinocchio) */
    print_message("    LDL^T: max row sum of |M^-1 M - I| %.2e (at most 5e-6 of the 1e-5 eps padding)\n", row_res);
    assert_true(row_res <= 5e-6);
}

/* thmb_model_trig_joint(): the trig values of q with one joint's angle replaced are those of thmb_model_trig() of the
 * replaced q bit for bit (also in place), at every joint (those the model does not depend on included); refusals. */
static void test_trig_joint(void **state)
{
    (void)state;
    long same = 0;
    for (int n = 0; n < 500; n++) {
        float q[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q[i] = (float)(4.0 * rng_uni());
        }
        thmb_trig_t base;
        assert_int_equal(thmb_model_trig(q, &base), THMB_OK);
        for (int j = 0; j < THMB_NJ; j++) {
            float qr[THMB_NJ];
            memcpy(qr, q, sizeof qr);
            qr[j] = (float)(((n % 7) == 0) ? (900.0 * rng_uni()) : (4.0 * rng_uni())); /* some wrapped */
            thmb_trig_t want;
            thmb_trig_t got;
            thmb_trig_t inplace = base;
            assert_int_equal(thmb_model_trig(qr, &want), THMB_OK);
            assert_int_equal(thmb_model_trig_joint(&base, j, qr[j], &got), THMB_OK);
            assert_int_equal(thmb_model_trig_joint(&inplace, j, qr[j], &inplace), THMB_OK);
            assert_memory_equal(&got, &want, sizeof want);
            assert_memory_equal(&inplace, &want, sizeof want);
            same++;
        }
    }
    thmb_trig_t base;
    thmb_trig_t out;
    const float q0[THMB_NJ] = {0.0f};
    assert_int_equal(thmb_model_trig(q0, &base), THMB_OK);
    const struct {
        int j;
        float qj;
        thmb_status_t want;
    } bad[] = {{0, NAN, THMB_ERR_NONFINITE},
               {0, INFINITY, THMB_ERR_NONFINITE},
               {THMB_NJ - 1, -INFINITY, THMB_ERR_NONFINITE},
               {0, 2.0f * THMB_MODEL_Q_MAX, THMB_ERR_RANGE},
               {-1, 0.0f, THMB_ERR_RANGE},
               {THMB_NJ, 0.0f, THMB_ERR_RANGE}};
    for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        memset(&out, 0x7f, sizeof out);
        assert_int_equal(thmb_model_trig_joint(&base, bad[k].j, bad[k].qj, &out), bad[k].want);
        const float *f = &out.s[0];
        for (int i = 0; i < THMB_TRIG_NFLOAT; i++) {
            assert_true(f[i] == 0.0f);
        }
    }
    assert_int_equal(thmb_model_trig_joint(NULL, 0, 0.0f, &out), THMB_ERR_NULL);
    assert_int_equal(thmb_model_trig_joint(&base, 0, 0.0f, NULL), THMB_ERR_NULL);
    print_message("    thmb_model_trig_joint == thmb_model_trig of the replaced q bit for bit: %ld cases; 8 refusals\n",
                  same);
}

/* The robot's defaults as thmb_init() accepts them (robot_config(): halved until accepted), g_mon initialised. */
static void accepted_config(thmb_config_t *cfg)
{
    float scale = 1.0f;
    thmb_cfg_report_t rep;
    assert_int_equal(robot_config(&g_mon, cfg, &scale, &rep), THMB_OK);
}

/* The closed loop of thmb_robot_loop.h on the accepted configuration with the encoder faults fl. */
static loop_result_t closed_loop_faults(const loop_faults_t *fl, int steps)
{
    thmb_config_t cfg;
    accepted_config(&cfg);
    const loop_result_t r = robot_loop_faults(&g_mon, &cfg, fl, steps, NULL, NULL);
    assert_true(r.plant_ok);
    assert_int_equal(r.bad_status, 0);
    return r;
}

/* The same with joint 1's encoder stuck from stuck_from (< 0: no fault). */
static loop_result_t closed_loop(int stuck_from, int steps)
{
    const loop_faults_t fl = {stuck_from, 1U, 0U, 0.0f};
    return closed_loop_faults(&fl, steps);
}

static void test_fault_free(void **state)
{
    (void)state;
    const loop_result_t r = closed_loop(-1, 3000);
    print_message("    fault-free rigid-arm loop, 3000 cycles: first fault flag %d (-1: none), fallbacks %d, "
                  "non-finite outputs %d\n", r.first_fault, r.fallbacks, r.nonfinite);
    assert_int_equal(r.first_fault, -1);
    assert_int_equal(r.fallbacks, 0);
    assert_int_equal(r.nonfinite, 0);
    assert_int_equal(r.iso0, THMB_ISO_NONE);
}

static void test_stuck_encoder(void **state)
{
    (void)state;
    const loop_result_t r = closed_loop(1300, 3000);
    print_message("    joint-1 encoder stuck from cycle 1300: flagged at cycle %d, isolation of joint 1 at the end %d "
                  "(%d = encoder), fallbacks %d\n", r.first_fault, (int)r.iso0, (int)THMB_ISO_ENCODER, r.fallbacks);
    assert_true(r.first_fault >= 1300);
    assert_int_equal(r.iso0, THMB_ISO_ENCODER);
    assert_int_equal(r.nonfinite, 0);
}

/*
 * thmb_forcing_bound() for the robot: the defaults give a finite u at a random state, and each of the three
 * coordinates of the payload point and of its centre-of-mass box is range-checked, whatever NJ (the argument check
 * once read payload_point[i] for every joint i: out of bounds on six joints, found by test-fuzz-replay-robots).
 */
static void test_forcing_bound_args(void **state)
{
    (void)state;
    thmb_config_t cfg;
    accepted_config(&cfg);
    float q[THMB_NJ];
    float qd[THMB_NJ];
    float qdd[THMB_NJ];
    float u[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        q[i] = 0.3f * (float)loop_uni();
        qd[i] = 0.5f * (float)loop_uni();
        qdd[i] = 2.0f * (float)loop_uni();
    }
    assert_int_equal(thmb_forcing_bound(&cfg, q, qd, qdd, NULL, u), THMB_OK);
    for (int i = 0; i < THMB_NJ; i++) {
        assert_true(isfinite(u[i]) && (u[i] >= 0.0f));
    }
    for (int m = 0; m < 3; m++) {
        thmb_config_t c = cfg;
        c.payload_point[m] = 2.0f * THMB_PAYLOAD_DIST_MAX;
        assert_int_equal(thmb_forcing_bound(&c, q, qd, qdd, NULL, u), THMB_ERR_RANGE);
        c = cfg;
        c.payload_com[m] = -0.01f;
        assert_int_equal(thmb_forcing_bound(&c, q, qd, qdd, NULL, u), THMB_ERR_RANGE);
    }
    print_message("    thmb_forcing_bound: finite u for the defaults; each payload coordinate range-checked\n");
}

/*
 * Two joints undecided at once (docs/method.md section 17): the encoders of joints 1 and 2 drift at 0.05 rad/s from
 * cycle 1300, a double fault beyond the single-fault premise of each joint's hypotheses. Asserted: every step's
 * status is OK and every output finite; both drifting joints are flagged and no other joint ever is; neither is
 * ever isolated as TACHO (or BOTH); the steps with both undecided are there. Printed: their number and the model
 * fallbacks (rigorous, flagged: on an arm of more than three joints the undecided joints' views take turns, and a
 * joint whose views fail is passed over while the other's hold).
 */
static void test_two_drifts(void **state)
{
    (void)state;
    const loop_faults_t fl = {1300, 0U, 3U, 0.05f};
    const loop_result_t r = closed_loop_faults(&fl, 3000);
    print_message("    encoders of joints 1 and 2 drifting at 0.05 rad/s from cycle 1300: flagged at cycle %d, %d steps "
                  "with both undecided, isolations at the end %d %d (%d = encoder), model fallbacks %d of 1700 "
                  "steps\n", r.first_fault, r.und2, (int)r.iso[0], (int)r.iso[1], (int)THMB_ISO_ENCODER,
                  r.fallbacks);
    assert_int_equal(r.nonfinite, 0);
    assert_true(r.first_fault >= 1300);
    assert_int_equal(r.flagged, 3U);
    assert_int_equal(r.tacho_iso, 0);
    assert_true(r.und2 > 0);
}

#if THMB_NJ > 3
/*
 * Two strongly coupled joints undecided at once: the encoders of joints 2 and 3 drifting at 0.05 rad/s from cycle
 * 1,300. Each view holds the other joint over both of its hypotheses; charged over every angle, that box's true-M
 * factor passed THMB_EPS_MAX on ur5 and 1,238 of the 1,700 steps were model fallbacks. Asserted: no flag on a healthy
 * joint, no TACHO isolation, finite outputs, and at most 10 % of the steps model fallbacks (the motion charged per
 * angle where the step's bound is wide, docs/method.md section 4.5).
 */
static void test_two_drifts_coupled(void **state)
{
    (void)state;
    const loop_faults_t fl = {1300, 0U, 6U, 0.05f};
    const loop_result_t r = closed_loop_faults(&fl, 3000);
    print_message("    encoders of joints 2 and 3 drifting at 0.05 rad/s from cycle 1300: flagged at cycle %d, %d steps "
                  "with both undecided, model fallbacks %d of 1700 steps\n", r.first_fault, r.und2, r.fallbacks);
    assert_int_equal(r.nonfinite, 0);
    assert_true(r.first_fault >= 1300);
    assert_int_equal(r.flagged, 6U);
    assert_int_equal(r.tacho_iso, 0);
    assert_true(r.fallbacks <= 170);
}
#endif

#if THMB_MODEL_DMQ
/*
 * The boxes' per-angle motion rows (thmb_t.box_dmq, docs/method.md section 4.5; motion_split() in
 * firmware/core/monitor/thmb_bounds.c): at random states q and q' that differ in one or two dependent angles by up to
 * 0.1 rad, for parameters at random vertices of the accepted box, sum_k |M(q'; p) - M(q; p)|_lk <= sum_m |q'_m - q_m|
 * box_dmq[l][m], up to the float rounding of the two M (1e-5 of their row sums). Printed: the largest ratio.
 */
static void test_motion_rows(void **state)
{
    (void)state;
    thmb_config_t cfg;
    accepted_config(&cfg);
    const int *const qdep = thmb_model_gen_qdep;
    const thmb_t *mon = &g_mon;
    const thmb_box_t *bx = &mon->box[mon->box_cur];
    const float(*rows)[THMB_NTRIG] = mon->box_dmq[mon->box_cur];
    double worst = 0.0;
    const int n = 3000;
    for (int s = 0; s < n; s++) {
        float q0[THMB_NJ], q1[THMB_NJ], p[THMB_NP];
        for (int i = 0; i < THMB_NJ; i++) {
            q0[i] = (float)(3.0 * rng_uni());
            q1[i] = q0[i];
        }
        const int m1 = s % THMB_NTRIG;
        const int m2 = (s / THMB_NTRIG) % THMB_NTRIG;
        q1[qdep[m1]] += (float)(0.1 * rng_uni());
        q1[qdep[m2]] += (float)(0.1 * rng_uni());
        for (int j = 0; j < THMB_NP; j++) {
            p[j] = cfg.p_est[j] + ((rng_uni() < 0.0) ? -bx->w_arm[j] : bx->w_arm[j]);
        }
        thmb_trig_t t0, t1;
        float M0[THMB_NJ][THMB_NJ], M1[THMB_NJ][THMB_NJ];
        assert_int_equal(thmb_model_trig(q0, &t0), THMB_OK);
        assert_int_equal(thmb_model_trig(q1, &t1), THMB_OK);
        assert_int_equal(thmb_model_inertia(&t0, p, M0), THMB_OK);
        assert_int_equal(thmb_model_inertia(&t1, p, M1), THMB_OK);
        for (int l = 0; l < THMB_NJ; l++) {
            double lhs = 0.0, mag = 0.0, rhs = 0.0;
            for (int k = 0; k < THMB_NJ; k++) {
                lhs += fabs((double)M1[l][k] - (double)M0[l][k]);
                mag += fabs((double)M1[l][k]) + fabs((double)M0[l][k]);
            }
            for (int m = 0; m < THMB_NTRIG; m++) {
                rhs += fabs((double)q1[qdep[m]] - (double)q0[qdep[m]]) * (double)rows[l][m];
            }
            assert_true(lhs <= rhs + (1e-5 * mag));
            if (rhs > 1e-9) {
                worst = fmax(worst, lhs / rhs);
            }
        }
    }
    print_message("    per-angle motion rows of the box hold at %d state pairs x %d rows; largest |dM| row sum / bound "
                  "%.3f\n", n, THMB_NJ, worst);
}
#endif

/*
 * The weighted rows of the true-M factor (docs/method.md section 4.5, "Weighted rows"; eps_weighted() in
 * firmware/core/monitor/thmb_constants.c): in the accepted box with a payload of 0..2 kg, at 1,000 random states,
 * with s the plain padded rows e of eps_rows(), h_i >= max over the box of sum_k s_k |E_ik|, E = M_f^-1 (M(p) - M_f),
 * computed exactly in double: for row i the maximum of sum_j w_j |sum_k sig_k s_k (M_f^-1 dM/dp_j)_ik| + m_w |sum_k
 * sig_k s_k (M_f^-1 D_b)_ik| over the 2^NJ sign patterns sig (convex in the parameters: the maximum is at a vertex).
 * Printed: how tight h is, and the weighted eps against the plain one.
 */
static void test_weighted_rows(void **state)
{
    (void)state;
    thmb_config_t cfg;
    accepted_config(&cfg);
    cfg.payload_max_kg = 2.0f;
    thmb_cfg_report_t rep;
    assert_int_equal(thmb_init_report(&g_mon, &cfg, &rep), THMB_OK);
    const thmb_box_t *bx = &g_mon.box[g_mon.box_cur];
    assert_true(bx->pay);
    double tight = 0.0, w_min = 1e9, w_max = 0.0, e_plain = 0.0, e_weighted = 0.0;
    const int n = 1000;
    for (int st = 0; st < n; st++) {
        float q[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q[i] = (float)(3.0 * rng_uni());
        }
        thmb_trig_t t;
        matjj_t M, Db, Minv;
        assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
        box_inertia(bx, g_mon.pay_b, &t, &M, &Db);
        const matjj_t *const Mc = &M;
        assert_int_equal(thmb_ldlt_inverse(Mc->a, Minv.a), THMB_OK);
        float e[THMB_NJ], h[THMB_NJ], r[THMB_NJ];
        eps_rows(bx, &Db, &t, &Minv, e, NULL);
        for (int i = 0; i < THMB_NJ; i++) {
            e[i] = eps_pad(e[i]);
        }
        const float es = eps_weighted(bx, &Db, &t, &Minv, NULL, e, h, r);
        /* X_j = M_f^-1 dM/dp_j (dM/dp_j = M(e_j) - M(0)); the payload's direction last */
        static double X[THMB_NP + 1][THMB_NJ][THMB_NJ];
        float p0[THMB_NP] = {0.0f};
        float M0[THMB_NJ][THMB_NJ];
        assert_int_equal(thmb_model_inertia(&t, p0, M0), THMB_OK);
        double wj[THMB_NP + 1];
        for (int j = 0; j <= THMB_NP; j++) {
            float Mj[THMB_NJ][THMB_NJ];
            if (j < THMB_NP) {
                float pj[THMB_NP] = {0.0f};
                pj[j] = 1.0f;
                assert_int_equal(thmb_model_inertia(&t, pj, Mj), THMB_OK);
                wj[j] = (double)bx->w[j];
            } else {
                wj[j] = (double)bx->m_w;
            }
            for (int i = 0; i < THMB_NJ; i++) {
                for (int k = 0; k < THMB_NJ; k++) {
                    double x = 0.0;
                    for (int l = 0; l < THMB_NJ; l++) {
                        const double d = (j < THMB_NP) ? (double)Mj[l][k] - (double)M0[l][k] : (double)Db.a[l][k];
                        x += (double)Minv.a[i][l] * d;
                    }
                    X[j][i][k] = x;
                }
            }
        }
        for (int i = 0; i < THMB_NJ; i++) {
            double ex = 0.0;
            for (unsigned sig = 0; sig < (1U << THMB_NJ); sig++) {
                double v = 0.0;
                for (int j = 0; j <= THMB_NP; j++) {
                    double c = 0.0;
                    for (int k = 0; k < THMB_NJ; k++) {
                        c += (((sig >> k) & 1U) ? -1.0 : 1.0) * (double)e[k] * X[j][i][k];
                    }
                    v += wj[j] * fabs(c);
                }
                ex = fmax(ex, v);
            }
            assert_true(ex <= (double)h[i]);
            tight = fmax(tight, ex / (double)h[i]);
        }
        const double ep = (double)max_j(e);
        w_min = fmin(w_min, (double)es / ep);
        w_max = fmax(w_max, (double)es / ep);
        e_plain = fmax(e_plain, ep);
        e_weighted = fmax(e_weighted, (double)es);
    }
    print_message("    weighted true-M rows, accepted box and 0..2 kg: h >= the exact weighted row at %d states (largest "
                  "share %.3f); eps weighted / plain %.3f .. %.3f, largest %.3f against %.3f\n", n, tight, w_min,
                  w_max, e_weighted, e_plain);
    assert_true(w_max <= 1.0 + 1e-5);
}

#if THMB_NJ > 3
/*
 * The second hypothesis' parameter term from the first's (docs/method.md section 17; hyp_share_bound() and
 * hyp_share_u() in firmware/core/monitor/thmb_step.c, written out here in double): at random pairs of view centres
 * that differ in one joint's angle and rate, with random accelerations,
 *   - sum_k w_k |Y(c_1, a_1) - Y(c_0, a_0)|_lk <= yr_l, up to the float rounding of the two regressors (1e-5 of
 *     sum_k w_k (|Y_0| + |Y_1|), the allowance the core's tau_margin carries for Y);
 *   - the exact u_1 = sum_k |(M_1^-1 Y_1)_ik| w_k <= u_0 + |M_1^-1| (yr + ym), ym the bound of M^'s change; printed:
 *     how much of it u_1 takes, and how much wider it is than the bound from the rows of M_1^-1 Y_0.
 * Three sizes of the difference: 1e-3, 0.05 and 1 (rad, rad/s).
 */
static void test_share_bound(void **state)
{
    (void)state;
    thmb_config_t cfg;
    accepted_config(&cfg);
    const thmb_box_t *bx = &g_mon.box[g_mon.box_cur];
    static float Y0[THMB_NJ][THMB_NP];
    static float Y1[THMB_NJ][THMB_NP];
    double worst[3] = {0.0, 0.0, 0.0};
    double worst_u[3] = {0.0, 0.0, 0.0}; /* exact u_1 / its transferred bound */
    double loose_u[3] = {0.0, 0.0, 0.0}; /* the transferred bound / the shared-regressor bound (largest) */
    const double sizes[3] = {1e-3, 0.05, 1.0};
    const int n = 3000;
    for (int s = 0; s < n; s++) {
        const int j = s % THMB_NJ;
        const int z = (s / THMB_NJ) % 3;
        float q0[THMB_NJ], qd0[THMB_NJ], a0[THMB_NJ], q1[THMB_NJ], qd1[THMB_NJ], a1[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q0[i] = (float)(3.0 * rng_uni());
            qd0[i] = (float)(2.0 * rng_uni());
            a0[i] = (float)(10.0 * rng_uni());
            q1[i] = q0[i];
            qd1[i] = qd0[i];
            a1[i] = a0[i] + (float)(sizes[z] * 10.0 * rng_uni());
        }
        q1[j] = q0[j] + (float)(sizes[z] * rng_uni());
        qd1[j] = qd0[j] + (float)(sizes[z] * 2.0 * rng_uni());
        thmb_trig_t t0;
        thmb_trig_t t1;
        assert_int_equal(thmb_model_trig(q0, &t0), THMB_OK);
        assert_int_equal(thmb_model_trig(q1, &t1), THMB_OK);
        memset(Y0, 0, sizeof Y0);
        memset(Y1, 0, sizeof Y1);
        thmb_model_gen_regressor(&t0, qd0, a0, Y0);
        thmb_model_gen_regressor(&t1, qd1, a1, Y1);
        float M0[THMB_NJ][THMB_NJ], M1[THMB_NJ][THMB_NJ], Mi0[THMB_NJ][THMB_NJ], Mi1[THMB_NJ][THMB_NJ];
        assert_int_equal(thmb_model_inertia(&t0, g_mon.cfg.p_est, M0), THMB_OK);
        assert_int_equal(thmb_model_inertia(&t1, g_mon.cfg.p_est, M1), THMB_OK);
        assert_int_equal(thmb_ldlt_inverse((const float(*)[THMB_NJ])M0, Mi0), THMB_OK);
        assert_int_equal(thmb_ldlt_inverse((const float(*)[THMB_NJ])M1, Mi1), THMB_OK);
        const double dq = fabs((double)q1[j] - (double)q0[j]);
        const double dv = fabs((double)qd1[j] - (double)qd0[j]);
        double b = 0.0;
        double amax = 0.0;
        double da = 0.0;
        for (int i = 0; i < THMB_NJ; i++) {
            b = fmax(b, fmax(fabs((double)qd0[i]), fabs((double)qd1[i])));
            amax = fmax(amax, fabs((double)a0[i]));
            da = fmax(da, fabs((double)a1[i] - (double)a0[i]));
        }
        double yrv[THMB_NJ];
        for (int l = 0; l < THMB_NJ; l++) {
            double diff = 0.0;
            double mag = 0.0;
            for (int k = 0; k < THMB_NP; k++) {
                diff += (double)bx->w[k] * fabs((double)Y1[l][k] - (double)Y0[l][k]);
                mag += (double)bx->w[k] * (fabs((double)Y0[l][k]) + fabs((double)Y1[l][k]));
            }
            const double yr = ((double)bx->ysp[0][l] * da) +
                              (dq * (((double)bx->ysp[1][l] * amax) + (double)bx->ysp[2][l] +
                                     ((double)bx->ysp[3][l] * b * b))) +
                              (2.0 * b * dv * (double)bx->ysp[4][l]);
            if (diff > yr + (1e-5 * mag)) {
                print_message("    pair %d, joint %d, row %d: %.6g > bound %.6g\n", s, j + 1, l + 1, diff, yr);
            }
            assert_true(diff <= yr + (1e-5 * mag));
            if (yr > 0.0) {
                worst[z] = fmax(worst[z], diff / yr);
            }
            yrv[l] = yr;
        }
        /* the transfer of u (hyp_share_u()): u_1 <= u_0 + |M_1^-1| (yr + ym) against the exact
         * u_1 = sum_k |(M_1^-1 Y_1)_ik| w_k, and against the bound that evaluates the rows M_1^-1 Y_0 */
        double u0[THMB_NJ];
        double umax = 0.0;
        for (int i = 0; i < THMB_NJ; i++) {
            u0[i] = 0.0;
            for (int k = 0; k < THMB_NP; k++) {
                double x = 0.0;
                for (int r = 0; r < THMB_NJ; r++) {
                    x += (double)Mi0[i][r] * (double)Y0[r][k];
                }
                u0[i] += fabs(x) * (double)bx->w[k];
            }
            umax = fmax(umax, u0[i]);
        }
        double ym[THMB_NJ];
        double nmax = 0.0;
        double dmax = 0.0;
        for (int l = 0; l < THMB_NJ; l++) {
            double n1 = 0.0;
            double d1 = 0.0;
            ym[l] = 0.0;
            for (int k = 0; k < THMB_NJ; k++) {
                const double dm = fabs((double)M0[l][k] - (double)M1[l][k]);
                ym[l] += dm * u0[k];
                n1 += fabs((double)M1[l][k]);
                d1 += dm;
            }
            nmax = fmax(nmax, n1);
            dmax = fmax(dmax, d1);
        }
        const double rho = 2.0 * 1e-5 * (1.0 + 1e-5) * (nmax + dmax) * umax;
        for (int i = 0; i < THMB_NJ; i++) {
            double ex = 0.0;
            double rows = 0.0;
            double mag = 0.0;
            for (int k = 0; k < THMB_NP; k++) {
                double x1 = 0.0;
                double x0 = 0.0;
                for (int r = 0; r < THMB_NJ; r++) {
                    x1 += (double)Mi1[i][r] * (double)Y1[r][k];
                    x0 += (double)Mi1[i][r] * (double)Y0[r][k];
                }
                ex += fabs(x1) * (double)bx->w[k];
                rows += fabs(x0) * (double)bx->w[k];
            }
            double tr = u0[i];
            double yt = 0.0;
            for (int l = 0; l < THMB_NJ; l++) {
                tr += fabs((double)Mi1[i][l]) * (yrv[l] + ym[l] + rho);
                yt += fabs((double)Mi1[i][l]) * yrv[l];
                mag += fabs((double)Mi1[i][l]);
            }
            rows += yt;
            (void)mag;
            if (ex > tr * (1.0 + 1e-5)) {
                print_message("    pair %d, joint %d, row %d: u_1 %.6g > transferred %.6g\n", s, j + 1, i + 1, ex, tr);
            }
            assert_true(ex <= tr * (1.0 + 1e-5));
            if (tr > 0.0) {
                worst_u[z] = fmax(worst_u[z], ex / tr);
                loose_u[z] = fmax(loose_u[z], tr / rows);
            }
        }
    }
    print_message("    regressor change: sum_k w_k |dY| <= its bound at %d pairs; largest share of the bound taken: "
                  "%.3f (difference 1e-3), %.3f (0.05), %.3f (1)\n", n, worst[0], worst[1], worst[2]);
    print_message("    transferred u: exact u_1 <= u_0 + |M_1^-1| (yr + ym) at %d pairs; largest share taken %.3f, %.3f, "
                  "%.3f; largest ratio to the bound from the rows of M_1^-1 Y_0 %.3f, %.3f, %.3f\n", n, worst_u[0],
                  worst_u[1], worst_u[2], loose_u[0], loose_u[1], loose_u[2]);
}
#endif

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults_init),
        cmocka_unit_test(test_ldlt),
        cmocka_unit_test(test_trig_joint),
        cmocka_unit_test(test_fault_free),
        cmocka_unit_test(test_stuck_encoder),
        cmocka_unit_test(test_two_drifts),
        cmocka_unit_test(test_forcing_bound_args),
        cmocka_unit_test(test_weighted_rows),
#if THMB_NJ > 3
        cmocka_unit_test(test_two_drifts_coupled),
#endif
#if THMB_MODEL_DMQ
        cmocka_unit_test(test_motion_rows),
#endif
#if THMB_NJ > 3
        cmocka_unit_test(test_share_bound),
#endif
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}

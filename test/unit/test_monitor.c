/*
 * test_monitor.c - cmocka unit tests of the monitor (firmware/core/thmb_monitor.c and monitor/).
 *
 * Intrusive: the monitor's source is included so that its private helpers (envelope design, model constants,
 * model evaluation) can be tested directly. References are computed in double here. The closed-loop proof with
 * the Pinocchio plant is in test/py (the test bed); these tests use a synthetic ideal plant qdd = v, integrated
 * exactly, with a quantised encoder and a bounded-noise tachometer.
 *
 * SPDX-License-Identifier: MIT
 */
#include <float.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <cmocka.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#include "../../firmware/core/thmb_monitor.c"
#include "../common/thmb_rigid_plant.h"

/* ---- helpers ------------------------------------------------------------------------------------------------ */

static uint64_t rng_state = 0x9E3779B97F4A7C15ULL;

static uint64_t rng_u64(void)
{
    uint64_t x = rng_state;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    rng_state = x;
    return x;
}

/* uniform in [-1, 1] */
static double rng_uni(void)
{
    return ((double)(rng_u64() >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

static void check_output_finite(const thmb_output_t *o)
{
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_out_t *j = &o->joint[i];
        const float v[] = {j->enc.residual, j->enc.lo, j->enc.hi, j->enc.ratio, j->tach.residual, j->tach.lo,
                           j->tach.hi, j->tach.ratio, j->q_valid, j->qd_valid, j->q_unc, j->qd_unc, j->u};
        for (size_t k = 0; k < sizeof(v) / sizeof(v[0]); k++) {
            assert_true(isfinite(v[k]));
        }
        assert_true(j->enc.lo <= j->enc.hi);
        assert_true(j->tach.lo <= j->tach.hi);
        assert_true(j->q_unc >= 0.0f);
        assert_true(j->qd_unc >= 0.0f);
        assert_true(j->u >= 0.0f);
        assert_true(j->isolation <= (uint8_t)THMB_ISO_ESCALATED);
        assert_true(j->enc.sample < (uint8_t)THMB_SAMPLE_REASONS);
        assert_true(j->tach.sample < (uint8_t)THMB_SAMPLE_REASONS);
    }
}

/* ---- synthetic closed loop: ideal plant qdd = v (exact ZOH integration), paper sine trajectory ------------- */

/* Sensor faults (F_DRIFT adds size * t, F_DRIFT2 size * t^2 / 2, t from the onset), and F_PLANT: no sensor fault,
 * an extra plant acceleration `size` [rad/s^2] on the joint from the step that starts at sample `onset`, for `held`
 * steps (a collision, a payload or model error: both sensors follow the true motion, which leaves the model's
 * prediction). */
typedef enum { F_NONE, F_STUCK, F_BIAS, F_GAIN, F_DRIFT, F_DRIFT2, F_GLITCH, F_PLANT } fkind_t;

typedef struct {
    fkind_t kind;
    int joint;      /* 0-based */
    bool tacho;     /* sensor: false encoder, true tacho */
    uint32_t onset; /* first faulty cycle */
    double size;
    double held;
} fault_t;

typedef struct {
    double q[THMB_NJ], qd[THMB_NJ];
    double kp[THMB_NJ], kd[THMB_NJ];
    double dt;
    double enc_res, tach_noise;
    bool substitution;
    fault_t f;
    fault_t f2;                           /* a second fault (F_NONE unless a test sets it) */
    double q_hold[THMB_NJ], qd_hold[THMB_NJ]; /* without substitution: the controller's last usable readings */
    uint32_t k;
} sim_t;

static const double OFF[3] = {0.0, 0.3, -0.5};
static const double AMP[3] = {0.8, 0.5, 0.6};
static const double OMG[3] = {1.5, 2.0, 2.5};

static void desired(double t, double qd_[3], double vd[3], double ad[3])
{
    for (int i = 0; i < 3; i++) {
        qd_[i] = OFF[i] + AMP[i] * sin(OMG[i] * t);
        vd[i] = AMP[i] * OMG[i] * cos(OMG[i] * t);
        ad[i] = -AMP[i] * OMG[i] * OMG[i] * sin(OMG[i] * t);
    }
}

static void sim_init(sim_t *s, const thmb_config_t *cfg)
{
    memset(s, 0, sizeof(*s));
    s->dt = (double)cfg->dt_s;
    for (int i = 0; i < 3; i++) {
        s->kp[i] = (double)cfg->kp[i];
        s->kd[i] = (double)cfg->kd[i];
    }
    s->enc_res = (double)cfg->enc_res_rad[0];
    s->tach_noise = (double)cfg->tach_noise[0];
    s->substitution = cfg->substitution;
    double a[3];
    desired(0.0, s->q, s->qd, a);
    s->f.kind = F_NONE;
    s->f2.kind = F_NONE;
    for (int i = 0; i < 3; i++) {
        s->q_hold[i] = s->q[i];
        s->qd_hold[i] = s->qd[i];
    }
}

/* Applies fault f (if it concerns joint i at cycle k) to the samples qm, vm; a stuck fault remembers the last
 * healthy value. */
static void apply_fault(fault_t *f, int i, uint32_t k, double dt, double *qm, double *vm)
{
    if ((f->kind != F_NONE) && (f->joint == i) && (k >= f->onset)) {
        double *x = f->tacho ? vm : qm;
        const double age = (double)(k - f->onset + 1U) * dt;
        switch (f->kind) {
        case F_STUCK:
            *x = f->held;
            break;
        case F_BIAS:
            *x += f->size;
            break;
        case F_GAIN:
            *x *= (1.0 + f->size);
            break;
        case F_DRIFT:
            *x += f->size * age;
            break;
        case F_DRIFT2:
            *x += 0.5 * f->size * age * age;
            break;
        case F_GLITCH:
            if (k == f->onset) {
                *x += f->size;
            }
            break;
        case F_PLANT: /* the sensors are healthy */
        case F_NONE:
        default:
            break;
        }
    } else if ((f->kind == F_STUCK) && (f->joint == i)) {
        f->held = f->tacho ? *vm : *qm; /* the last healthy value */
    }
}

/* Builds the monitor input of cycle s->k from the true state (quantiser, noise, faults f and f2). */
static void sim_sense(sim_t *s, thmb_input_t *in)
{
    double qd_[3], vd[3], ad[3];
    const double t = (double)s->k * s->dt;
    desired(t, qd_, vd, ad);
    memset(in, 0, sizeof(*in));
    in->cycle = s->k;
    for (int i = 0; i < 3; i++) {
        double qm = s->enc_res * nearbyint(s->q[i] / s->enc_res);
        double vm = s->qd[i] + s->tach_noise * rng_uni();
        apply_fault(&s->f, i, s->k, s->dt, &qm, &vm);
        apply_fault(&s->f2, i, s->k, s->dt, &qm, &vm);
        in->q_des[i] = (float)qd_[i];
        in->qd_des[i] = (float)vd[i];
        in->qdd_des[i] = (float)ad[i];
        in->q_enc[i] = (float)qm;
        in->qd_tach[i] = (float)vm;
        in->enc_valid[i] = true;
        in->tach_valid[i] = true;
    }
}

/* Controller (computed torque on the ideal plant: qdd = v) and exact integration over one step. Without
 * substitution the controller uses its own readings, and keeps the last one for a sample flagged invalid or
 * not finite. */
static void sim_advance(sim_t *s, const thmb_input_t *in, const thmb_output_t *out)
{
    for (int i = 0; i < 3; i++) {
        if (in->enc_valid[i] && isfinite(in->q_enc[i])) {
            s->q_hold[i] = (double)in->q_enc[i];
        }
        if (in->tach_valid[i] && isfinite(in->qd_tach[i])) {
            s->qd_hold[i] = (double)in->qd_tach[i];
        }
        const double qc = s->substitution ? (double)out->joint[i].q_valid : s->q_hold[i];
        const double vc = s->substitution ? (double)out->joint[i].qd_valid : s->qd_hold[i];
        double v = (double)in->qdd_des[i] + s->kd[i] * ((double)in->qd_des[i] - vc) +
                   s->kp[i] * ((double)in->q_des[i] - qc);
        const fault_t *f = &s->f;
        if ((f->kind == F_PLANT) && (f->joint == i) && (s->k >= f->onset) && ((double)(s->k - f->onset) < f->held)) {
            v += f->size; /* constant over the step: the motion stays a parabola, the trapezoid stays exact */
        }
        s->q[i] += s->dt * s->qd[i] + 0.5 * s->dt * s->dt * v;
        s->qd[i] += s->dt * v;
    }
    s->k++;
}

typedef struct {
    uint32_t first_new_fault; /* cycle of the first NEW_FAULT, UINT32_MAX if none */
    uint8_t iso[THMB_NJ];     /* isolation at the end */
    uint8_t iso_first[THMB_NJ]; /* isolation right after the first event */
    uint8_t tests_seen[THMB_NJ][2];
    bool sub_ok;              /* validated values always within their uncertainty of the truth */
    float q_unc_end[THMB_NJ], qd_unc_end[THMB_NJ];
    double max_track[THMB_NJ];
} run_result_t;

static run_result_t run_sim(thmb_t *mon, const thmb_config_t *cfg, const fault_t *f, uint32_t n)
{
    sim_t s;
    sim_init(&s, cfg);
    if (f != NULL) {
        s.f = *f;
    }
    run_result_t r;
    memset(&r, 0, sizeof(r));
    r.first_new_fault = UINT32_MAX;
    r.sub_ok = true;
    assert_int_equal(thmb_init(mon, cfg), THMB_OK);
    for (uint32_t k = 0; k < n; k++) {
        thmb_input_t in;
        thmb_output_t out;
        sim_sense(&s, &in);
        assert_int_equal(thmb_step(mon, &in, &out), THMB_OK);
        check_output_finite(&out);
        if ((out.flags & THMB_FLAG_NEW_FAULT) && (r.first_new_fault == UINT32_MAX)) {
            r.first_new_fault = k;
            for (int i = 0; i < 3; i++) {
                r.iso_first[i] = out.joint[i].isolation;
            }
        }
        for (int i = 0; i < 3; i++) {
            r.tests_seen[i][0] |= out.joint[i].enc.tests;
            r.tests_seen[i][1] |= out.joint[i].tach.tests;
            /* validated values against the truth (true state at this sample) */
            /* a faulty sensor that is not isolated yet legitimately corrupts its validated value */
            const bool fault_on = (s.f.kind != F_NONE) && (s.f.joint == i) && (k >= s.f.onset);
            const uint8_t iso = out.joint[i].isolation;
            const bool q_check = !(fault_on && !s.f.tacho) || (iso == THMB_ISO_ENCODER);
            const bool v_check = !(fault_on && s.f.tacho) || (iso == THMB_ISO_TACHO);
            const double dq = q_check ? fabs((double)out.joint[i].q_valid - s.q[i]) : 0.0;
            const double dv = v_check ? fabs((double)out.joint[i].qd_valid - s.qd[i]) : 0.0;
            if ((dq > (double)out.joint[i].q_unc * 1.000001 + 1e-9) || (dv > (double)out.joint[i].qd_unc * 1.000001 + 1e-9)) {
                if (r.sub_ok) {
                    printf("    validated value outside its bound at cycle %u joint %d: dq %g (unc %g) dv %g (unc %g)\n",
                           k, i + 1, dq, (double)out.joint[i].q_unc, dv, (double)out.joint[i].qd_unc);
                }
                r.sub_ok = false;
            }
            double qdes[3], vd[3], ad[3];
            desired((double)k * s.dt, qdes, vd, ad);
            r.max_track[i] = fmax(r.max_track[i], fabs(qdes[i] - s.q[i]));
        }
        sim_advance(&s, &in, &out);
        if (k + 1U == n) {
            for (int i = 0; i < 3; i++) {
                r.iso[i] = out.joint[i].isolation;
                r.q_unc_end[i] = out.joint[i].q_unc;
                r.qd_unc_end[i] = out.joint[i].qd_unc;
            }
        }
    }
    return r;
}

static thmb_t g_mon; /* static, as an application holds it */

/* ---- configuration ------------------------------------------------------------------------------------------ */

static void test_defaults(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    thmb_config_default(NULL);
    assert_true(c.dt_s == 1.0e-3f);
    for (int i = 0; i < 3; i++) {
        assert_true(c.kp[i] == 400.0f);
        assert_true(c.kd[i] == 40.0f);
        assert_true(c.enc_res_rad[i] == 1.0e-4f);
        assert_true(c.tach_noise[i] == 5.0e-4f);
        assert_true(c.tau_margin[i] == 0.02f);
        assert_true(c.qd_limit[i] == 10.0f);
        assert_true(c.qdd_limit[i] == 200.0f);
    }
    for (int j = 0; j < 9; j++) {
        assert_true(c.p_est[j] == thmb_model_p_nom[j]);
        assert_true(c.dp[j] == 0.003f);
        assert_true(c.dp_rel[j] == 0.0f);
    }
    assert_true(c.payload_min_kg == 0.0f && c.payload_max_kg == 0.0f);
    for (int m = 0; m < 3; m++) {
        assert_true(c.payload_point[m] == thmb_model_gen_payload_point[m]);
        assert_true(c.payload_com[m] == 0.0f);
    }
    assert_int_equal(c.window_steps, 200);
    assert_int_equal(c.mode, THMB_BOUND_BOX);
    assert_int_equal(c.persist_k, 1);
    assert_int_equal(c.persist_n, 1);
    assert_true(c.substitution);
    assert_int_equal(c.budget_cycles, 0);
    assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
    printf("    sizeof(thmb_t) = %zu B, thmb_config_t %zu, thmb_output_t %zu\n", sizeof(thmb_t), sizeof(thmb_config_t),
           sizeof(thmb_output_t));
    assert_true(sizeof(thmb_t) < 2560U);
}

typedef struct {
    const char *what;
    thmb_status_t expect;
} cfg_case_t;

static thmb_status_t init_with(void (*mod)(thmb_config_t *))
{
    thmb_config_t c;
    thmb_config_default(&c);
    mod(&c);
    return thmb_init(&g_mon, &c);
}

#define CASE(name, stmt)                                                                                               \
    static void name(thmb_config_t *c)                                                                               \
    {                                                                                                                  \
        stmt;                                                                                                          \
    }
CASE(m_dt_nan, c->dt_s = NAN)
CASE(m_dt_small, c->dt_s = 1e-5f)
CASE(m_dt_big, c->dt_s = 0.5f)
CASE(m_kp_inf, c->kp[1] = INFINITY)
CASE(m_kp_zero, c->kp[0] = 0.0f)
CASE(m_kd_neg, c->kd[2] = -1.0f)
CASE(m_unstable_kp, c->kp[1] = 5.0e6f)
CASE(m_unstable_kd, c->kd[0] = 2500.0f)
CASE(m_pest_nan, c->p_est[3] = NAN)
CASE(m_pest_huge, c->p_est[0] = 1e5f)
CASE(m_pest_notspd, c->p_est[0] = -20.0f)
CASE(m_dp_nan, c->dp[4] = NAN)
CASE(m_dp_neg, c->dp[2] = -0.001f)
CASE(m_dp_large, c->dp[7] = 0.7f)
CASE(m_enc_neg, c->enc_res_rad[0] = -1e-4f)
CASE(m_enc_big, c->enc_res_rad[1] = 1.0f)
CASE(m_tach_nan, c->tach_noise[2] = NAN)
CASE(m_tach_big, c->tach_noise[2] = 100.0f)
CASE(m_tau_neg, c->tau_margin[0] = -0.1f)
CASE(m_jerk_neg, c->jerk_bound[1] = -1.0f)
CASE(m_jerk_inf, c->jerk_bound[1] = INFINITY)
CASE(m_qlim_zero, c->q_limit[0] = 0.0f)
CASE(m_qdlim_neg, c->qd_limit[1] = -1.0f)
CASE(m_qddlim_zero, c->qdd_limit[2] = 0.0f)
CASE(m_fixed_pos, c->fixed_pos[0] = 0.0f)
CASE(m_fixed_vel, c->fixed_vel[2] = -1.0f)
CASE(m_fixed_nan, c->fixed_vel[2] = NAN)
CASE(m_window_small, c->window_steps = 5U)
CASE(m_window_big, c->window_steps = 20000U)
CASE(m_mode, c->mode = 3U)
CASE(m_persist_k0, c->persist_k = 0U)
CASE(m_persist_kn, c->persist_k = 3U; c->persist_n = 2U)
CASE(m_persist_n, c->persist_k = 2U; c->persist_n = 33U)
CASE(m_two_bad, c->kd[0] = 0.0f; c->enc_res_rad[0] = -1.0f) /* the first in struct order wins */
CASE(m_two_bad2, c->dp[0] = -1.0f; c->mode = 9U)
CASE(m_ok_zero_sensor, c->enc_res_rad[0] = 0.0f; c->tach_noise[0] = 0.0f; c->dp[3] = 0.0f)
CASE(m_ok_underdamped, c->kd[0] = 10.0f; c->kd[1] = 10.0f; c->kd[2] = 10.0f)
CASE(m_ok_persist, c->persist_k = 3U; c->persist_n = 32U)
CASE(m_qddmax_zero, c->qdd_max[1] = 0.0f)
CASE(m_qddmax_nan, c->qdd_max[0] = NAN)
CASE(m_qddmax_big, c->qdd_max[2] = 1.0e9f)
CASE(m_gap_big, c->gap_max = 1001U)
CASE(m_pending_zero, c->pending_max = 0U)
CASE(m_curv_small, c->curv_steps = 9U)
CASE(m_curv_big, c->curv_steps = 5001U)
CASE(m_ok_gap_zero, c->gap_max = 0U; c->pending_max = 1U; c->curv_steps = 10U)

static void test_config_errors(void **state)
{
    (void)state;
    struct {
        void (*mod)(thmb_config_t *);
        thmb_status_t expect;
        const char *name;
    } cases[] = {
        {m_dt_nan, THMB_ERR_CFG_NONFINITE, "dt NaN"},
        {m_dt_small, THMB_ERR_CFG_DT, "dt small"},
        {m_dt_big, THMB_ERR_CFG_DT, "dt big"},
        {m_kp_inf, THMB_ERR_CFG_NONFINITE, "kp inf"},
        {m_kp_zero, THMB_ERR_CFG_GAIN, "kp 0"},
        {m_kd_neg, THMB_ERR_CFG_GAIN, "kd < 0"},
        {m_unstable_kp, THMB_ERR_CFG_UNSTABLE, "kp unstable"},
        {m_unstable_kd, THMB_ERR_CFG_UNSTABLE, "kd unstable"},
        {m_pest_nan, THMB_ERR_CFG_NONFINITE, "p_est NaN"},
        {m_pest_huge, THMB_ERR_CFG_PARAM_EST, "p_est huge"},
        {m_pest_notspd, THMB_ERR_CFG_PARAM_EST, "p_est not SPD"},
        {m_dp_nan, THMB_ERR_CFG_NONFINITE, "dp NaN"},
        {m_dp_neg, THMB_ERR_CFG_PARAM_RANGE, "dp < 0"},
        {m_dp_large, THMB_ERR_CFG_PARAM_RANGE, "dp too large"},
        {m_enc_neg, THMB_ERR_CFG_SENSOR, "enc < 0"},
        {m_enc_big, THMB_ERR_CFG_SENSOR, "enc big"},
        {m_tach_nan, THMB_ERR_CFG_NONFINITE, "tach NaN"},
        {m_tach_big, THMB_ERR_CFG_SENSOR, "tach big"},
        {m_tau_neg, THMB_ERR_CFG_MARGIN, "tau < 0"},
        {m_jerk_neg, THMB_ERR_CFG_MARGIN, "jerk < 0"},
        {m_jerk_inf, THMB_ERR_CFG_NONFINITE, "jerk inf"},
        {m_qlim_zero, THMB_ERR_CFG_LIMITS, "q_limit 0"},
        {m_qdlim_neg, THMB_ERR_CFG_LIMITS, "qd_limit < 0"},
        {m_qddlim_zero, THMB_ERR_CFG_LIMITS, "qdd_limit 0"},
        {m_fixed_pos, THMB_ERR_CFG_FIXED, "fixed_pos 0"},
        {m_fixed_vel, THMB_ERR_CFG_FIXED, "fixed_vel < 0"},
        {m_fixed_nan, THMB_ERR_CFG_NONFINITE, "fixed NaN"},
        {m_window_small, THMB_ERR_CFG_WINDOW, "window small"},
        {m_window_big, THMB_ERR_CFG_WINDOW, "window big"},
        {m_mode, THMB_ERR_CFG_MODE, "mode"},
        {m_persist_k0, THMB_ERR_CFG_PERSIST, "k 0"},
        {m_persist_kn, THMB_ERR_CFG_PERSIST, "k > n"},
        {m_persist_n, THMB_ERR_CFG_PERSIST, "n > 32"},
        {m_two_bad, THMB_ERR_CFG_GAIN, "first bad field wins"},
        {m_two_bad2, THMB_ERR_CFG_PARAM_RANGE, "first bad field wins (2)"},
        {m_ok_zero_sensor, THMB_OK, "zero sensor errors"},
        {m_ok_underdamped, THMB_OK, "underdamped"},
        {m_ok_persist, THMB_OK, "3 of 32"},
        {m_qddmax_zero, THMB_ERR_CFG_LIMITS, "qdd_max 0"},
        {m_qddmax_nan, THMB_ERR_CFG_NONFINITE, "qdd_max NaN"},
        {m_qddmax_big, THMB_ERR_CFG_LIMITS, "qdd_max huge"},
        {m_gap_big, THMB_ERR_CFG_WINDOW, "gap_max > 1000"},
        {m_pending_zero, THMB_ERR_CFG_WINDOW, "pending_max 0"},
        {m_curv_small, THMB_ERR_CFG_WINDOW, "curv_steps < 10"},
        {m_curv_big, THMB_ERR_CFG_WINDOW, "curv_steps > 5000"},
        {m_ok_gap_zero, THMB_OK, "no gap carried, escalate at once"},
    };
    for (size_t n = 0; n < sizeof(cases) / sizeof(cases[0]); n++) {
        const thmb_status_t st = init_with(cases[n].mod);
        if (st != cases[n].expect) {
            printf("    case '%s': got %s, expected %s\n", cases[n].name, thmb_status_name((int)st),
                   thmb_status_name((int)cases[n].expect));
        }
        assert_int_equal(st, cases[n].expect);
        if (st != THMB_OK) {
            /* a failed init leaves the monitor refused */
            thmb_input_t in;
            thmb_output_t out;
            memset(&in, 0, sizeof(in));
            assert_int_equal(thmb_step(&g_mon, &in, &out), THMB_ERR_NOT_INIT);
            check_output_finite(&out);
        }
    }
    assert_int_equal(thmb_init(NULL, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_init(&g_mon, NULL), THMB_ERR_NULL);
}

/* ---- envelope constants ----------------------------------------------------------------------------------- */

/* exact worst-case gains sum_n |(Phi^n Gamma)_i| (double, brute force) */
static void l1_kernel(const thmb_env_const_t *env, double dt, double *se, double *sv)
{
    double x0 = 0.5 * dt * dt;
    double x1 = dt;
    *se = 0.0;
    *sv = 0.0;
    for (int k = 0; k < 400000; k++) {
        *se += fabs(x0);
        *sv += fabs(x1);
        const double a = (double)env->phi[0][0] * x0 + (double)env->phi[0][1] * x1;
        const double b = (double)env->phi[1][0] * x0 + (double)env->phi[1][1] * x1;
        x0 = a;
        x1 = b;
    }
}

/* ||W S^-1 Phi S W^-1||_2 in double (largest singular value) */
static double rho_double(const thmb_env_const_t *env, const thmb_pnorm_t *pn, double wn)
{
    const double a11 = env->phi[0][0], a12 = (double)env->phi[0][1] * wn, a21 = (double)env->phi[1][0] / wn,
                 a22 = env->phi[1][1];
    const double w11 = pn->w11, w12 = pn->w12, w22 = pn->w22;
    const double i11 = 1.0 / w11, i22 = 1.0 / w22, i12 = -w12 / (w11 * w22);
    const double t11 = w11 * a11 + w12 * a21, t12 = w11 * a12 + w12 * a22, t21 = w22 * a21, t22 = w22 * a22;
    const double m11 = t11 * i11, m12 = t11 * i12 + t12 * i22, m21 = t21 * i11, m22 = t21 * i12 + t22 * i22;
    const double f = m11 * m11 + m12 * m12 + m21 * m21 + m22 * m22;
    const double det = m11 * m22 - m12 * m21;
    return sqrt(0.5 * (f + sqrt(fmax(f * f - 4.0 * det * det, 0.0))));
}

static void test_envelope_constants(void **state)
{
    (void)state;
    const float gains[][2] = {{400.0f, 40.0f}, {400.0f, 10.0f}, {400.0f, 80.0f}, {100.0f, 20.0f}, {2500.0f, 100.0f},
                              {400.0f, 2.0f}};
    const float dt = 1.0e-3f;
    for (size_t g = 0; g < sizeof(gains) / sizeof(gains[0]); g++) {
        thmb_env_const_t env;
        assert_int_equal(envelope_design(dt, gains[g][0], gains[g][1], &env), THMB_OK);
        double se, sv;
        l1_kernel(&env, (double)dt, &se, &sv);
        const double wn = sqrt((double)gains[g][0]);
        const thmb_pnorm_t *pp[2] = {&env.pos, &env.vel};
        for (int k = 0; k < 2; k++) {
            const thmb_pnorm_t *pn = pp[k];
            /* P = S^-T W^T W S^-1 is SPD iff the triangular W has a positive diagonal */
            assert_true(pn->w11 > 0.0f);
            assert_true(pn->w22 > 0.0f);
            assert_true(pn->rho < 1.0f);
            assert_true(rho_double(&env, pn, wn) <= (double)pn->rho);
        }
        const double bp = (double)env.pos.proj * env.pos.gam / (1.0 - env.pos.rho);
        const double bv = (double)env.vel.proj * env.vel.gam / (1.0 - env.vel.rho);
        printf("    Kp %4.0f Kd %5.1f (zeta %.2f): rho_P %.5f / %.5f; steady-state bound / exact l1 kernel sum: "
               "position %.3f, velocity %.3f\n",
               (double)gains[g][0], (double)gains[g][1], (double)gains[g][1] / (2.0 * wn), (double)env.pos.rho,
               (double)env.vel.rho, bp / se, bv / sv);
        assert_true(bp >= se);
        assert_true(bv >= sv);
    }
    /* the lead's single choice r = (rho + 1)/2, Q = I (scaled state), for comparison */
    for (int g = 0; g < 2; g++) {
        const float kd = (g == 0) ? 40.0f : 10.0f;
        thmb_env_const_t env;
        assert_int_equal(envelope_design(dt, 400.0f, kd, &env), THMB_OK);
        const float p11 = env.phi[0][0], p22 = env.phi[1][1];
        const float tr = p11 + p22;
        const float det = p11 * p22 - env.phi[0][1] * env.phi[1][0];
        const float disc = tr * tr - 4.0f * det;
        const float rho = (disc < 0.0f) ? sqrtf(det) : 0.5f * (fabsf(tr) + sqrtf(disc));
        thmb_pnorm_t pn;
        const float A[2][2] = {{env.phi[0][0], env.phi[0][1]}, {env.phi[1][0], env.phi[1][1]}};
        assert_true(pnorm_candidate(A, 0.5f * (rho + 1.0f), 1.0f, 0.0f, dt, 20.0f, &pn));
        double se, sv;
        l1_kernel(&env, (double)dt, &se, &sv);
        const double ss = (double)pn.gam / (1.0 - pn.rho);
        printf("    single design r = (rho+1)/2, Q = I, Kd %.0f: position %.3f, velocity %.3f x the exact l1 sum\n",
               (double)kd, (double)pn.proj * ss / se, (20.0 / (double)pn.w22) * ss / sv);
    }
}

/* ---- forcing bound: BOX = vertex enumeration, PAPER_L2 <= BOX --------------------------------------------- */

static void random_state(float q[3], float qd[3], float qdd[3])
{
    for (int i = 0; i < 3; i++) {
        q[i] = (float)(3.14159 * rng_uni());
        qd[i] = (float)(2.0 * rng_uni());
        qdd[i] = (float)(5.0 * rng_uni());
    }
}

static void test_box_equals_vertices(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    /* unequal widths too */
    for (int j = 0; j < 9; j++) {
        c.dp[j] = 0.003f;
    }
    double min_ratio[3] = {1e9, 1e9, 1e9};
    double worst_rel = 0.0;
    const int n = 1200;
    for (int s = 0; s < n; s++) {
        float q[3], qd[3], qdd[3];
        random_state(q, qd, qdd);
        float X[3][9], u[3], u2[3];
        c.mode = (uint8_t)THMB_BOUND_BOX;
        if (s >= n / 2) {
            for (int j = 0; j < 9; j++) {
                c.dp[j] = (float)(0.003 * (1.5 + rng_uni()));
            }
        }
        assert_int_equal(thmb_forcing_bound(&c, q, qd, qdd, X, u), THMB_OK);
        c.mode = (uint8_t)THMB_BOUND_PAPER_L2;
        assert_int_equal(thmb_forcing_bound(&c, q, qd, qdd, NULL, u2), THMB_OK);
        double dpm = 0.0;
        for (int j = 0; j < 9; j++) {
            dpm = fmax(dpm, (double)c.dp[j]);
        }
        for (int i = 0; i < 3; i++) {
            double best = 0.0;
            double l2 = 0.0;
            for (int v = 0; v < 512; v++) {
                double f = 0.0;
                for (int j = 0; j < 9; j++) {
                    const double d = ((v >> j) & 1) ? (double)c.dp[j] : -(double)c.dp[j];
                    f += (double)X[i][j] * d;
                }
                best = fmax(best, fabs(f));
            }
            for (int j = 0; j < 9; j++) {
                l2 += (double)X[i][j] * (double)X[i][j];
            }
            const double rel = fabs((double)u[i] - best) / fmax(best, 1e-30);
            worst_rel = fmax(worst_rel, rel);
            assert_true(rel < 1e-5);
            assert_true((double)u[i] >= best); /* never below the enumeration */
            assert_true(fabs((double)u2[i] - sqrt(l2) * dpm) <= 1e-5 * sqrt(l2) * dpm + 1e-30);
            if (s < n / 2) {
                /* equal widths: sigma * p_r <= box worst case, always */
                assert_true((double)u2[i] <= (double)u[i] * (1.0 + 1e-6));
                if (best > 1e-9) {
                    min_ratio[i] = fmin(min_ratio[i], (double)u2[i] / best);
                }
            }
        }
    }
    printf("    %d states: BOX vs 512-vertex enumeration, worst relative difference %.2e\n", n, worst_rel);
    printf("    PAPER_L2 / BOX minimum ratio (equal widths 0.003): joint 1 %.3f, joint 2 %.3f, joint 3 %.3f "
           "(theoretical floor 1/3)\n",
           min_ratio[0], min_ratio[1], min_ratio[2]);
    for (int i = 0; i < 3; i++) {
        assert_true(min_ratio[i] >= 1.0 / 3.0 - 1e-6);
    }
}

/* ---- model constants: the Fourier bounds hold (degree assumption and derivative bounds) ----------------- */

/* sup over random q of |entry - bound|: the generated per-parameter tables bound M, and the combination for p_est */
static void check_table_sups(const float p[THMB_NP], const thmb_model_gen_bounds_t *b, bool known, double *worst)
{
    for (int t = 0; t < 400; t++) {
        const float qe[3] = {0.0f, (float)(3.14159 * rng_uni()), (float)(3.14159 * rng_uni())};
        thmb_trig_t tr;
        assert_int_equal(thmb_model_trig(qe, &tr), THMB_OK);
        float M[3][3];
        thmb_model_gen_inertia(&tr, p, M);
        if (!known) {
            M[2][2] -= thmb_model_gen_m_known[2][2];
        }
        for (int l = 0; l < 3; l++) {
            for (int k = 0; k < 3; k++) {
                const double r = fabs((double)M[l][k]) / ((double)b->sm[l][k] + 1e-6);
                *worst = fmax(*worst, r);
                assert_true(fabs((double)M[l][k]) <= (double)b->sm[l][k] + 1e-6);
            }
            assert_true(fabs((double)M[l][l] - (double)b->cm[l]) <= (double)b->hm[l] + 1e-6);
        }
    }
}

static void test_model_constants(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
    /* 1. the generated tables (exact 5x5 DFT in double, rounded up) bound the entries they describe */
    double worst_sup = 0.0;
    check_table_sups(thmb_model_p_nom, &thmb_model_gen_bounds_nom, true, &worst_sup);
    for (int j = 0; j < THMB_NP; j++) {
        float e[THMB_NP] = {0.0f};
        e[j] = 1.0f;
        check_table_sups(e, &thmb_model_gen_bounds_unit[j], false, &worst_sup);
    }
    printf("    generated sup tables: largest |M_lk(q)| / bound at 4000 random q = %.4f (<= 1: they hold)\n", worst_sup);
    /* 2. derivative and eigenvalue bounds at random pairs of nearby states, for the paper's box and for +-20 % with
     * a 2.5 kg payload (the sensitivity constants cover the estimate plus the box's delta-robot) */
    for (int cfgn = 0; cfgn < 2; cfgn++) {
        if (cfgn == 1) {
            thmb_config_set_uncertainty(&c, 0.2f, 2.5f);
            assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
        }
        const thmb_box_t *bx = &g_mon.box[g_mon.box_cur];
        double worst_ratio = 0.0;
        for (int t = 0; t < 3000; t++) {
            float qa[3], qb[3], va[3], aa[3];
            random_state(qa, va, aa);
            for (int i = 0; i < 3; i++) {
                qb[i] = qa[i] + (float)(0.01 * rng_uni());
            }
            /* a parameter vector in the box: p_est + m b + d (cfgn 0: the paper box, no payload) */
            float p[THMB_NP];
            float px[THMB_NX];
            const double m = (cfgn == 1) ? 2.5 * (0.5 + 0.5 * rng_uni()) : 0.0;
            for (int j = 0; j < THMB_NPX; j++) {
                const double v = m * (double)g_mon.pay_b[j] + (double)bx->w[j] * rng_uni();
                if (j < THMB_NP) {
                    p[j] = (float)((double)c.p_est[j] + v);
                } else {
                    px[j - THMB_NP] = (float)v;
                }
            }
            thmb_trig_t ta, tb;
            assert_int_equal(thmb_model_trig(qa, &ta), THMB_OK);
            assert_int_equal(thmb_model_trig(qb, &tb), THMB_OK);
            float Ma[3][3], Mb[3][3], Na[3], Nb[3], Xa[3][3], Xb[3][3], Ya[3][THMB_NX], Yb[3][THMB_NX];
            const float z3[3] = {0.0f, 0.0f, 0.0f};
            thmb_model_gen_inertia(&ta, p, Ma);
            thmb_model_gen_inertia(&tb, p, Mb);
            thmb_model_gen_inertia_x(&ta, px, Xa);
            thmb_model_gen_inertia_x(&tb, px, Xb);
            thmb_model_gen_bias(&ta, va, p, Na);
            thmb_model_gen_bias(&tb, va, p, Nb);
            thmb_model_gen_regressor_x(&ta, va, z3, Ya);
            thmb_model_gen_regressor_x(&tb, va, z3, Yb);
            const double dq = fmax(fabs((double)qa[1] - qb[1]), fabs((double)qa[2] - qb[2]));
            double vmax = 0.0;
            for (int i = 0; i < 3; i++) {
                vmax = fmax(vmax, fabs((double)va[i]));
            }
            for (int l = 0; l < 3; l++) {
                const thmb_sens_t *sn = &bx->sens[l];
                double dmv = 0.0, bnd = 0.0, dnx = 0.0;
                for (int k = 0; k < 3; k++) {
                    dmv += (((double)Ma[l][k] + Xa[l][k]) - ((double)Mb[l][k] + Xb[l][k])) * aa[k];
                    bnd += (double)sn->dm[k] * fabs((double)aa[k]);
                }
                for (int k = 0; k < THMB_NX; k++) {
                    dnx += ((double)Ya[l][k] - (double)Yb[l][k]) * px[k];
                }
                const double lhs = fabs(dmv) + fabs((double)Na[l] - Nb[l] + dnx);
                const double rhs = dq * (bnd + sn->dg + sn->dgam * vmax * vmax) + 1e-5;
                worst_ratio = fmax(worst_ratio, lhs / rhs);
                assert_true(lhs <= rhs);
            }
            /* smallest eigenvalue of M(q) >= the estimate's bound (cfgn 0: M^ itself) and of the true M >= lam_true */
            const double lo = (cfgn == 0) ? (double)g_mon.lambda_lo : (double)bx->lam_true;
            double Mt[3][3];
            for (int l = 0; l < 3; l++) {
                for (int k = 0; k < 3; k++) {
                    Mt[l][k] = (double)Ma[l][k] + Xa[l][k];
                }
            }
            const double a = Mt[0][0], b = Mt[0][1], cc = Mt[0][2], d = Mt[1][1], e = Mt[1][2], f = Mt[2][2];
            /* Sylvester: M - lo I positive definite */
            const double m1 = a - lo, m2 = (a - lo) * (d - lo) - b * b;
            const double m3 = (a - lo) * ((d - lo) * (f - lo) - e * e) - b * (b * (f - lo) - e * cc) + cc * (b * e - (d - lo) * cc);
            assert_true(m1 > 0.0 && m2 > 0.0 && m3 > 0.0);
        }
        printf("    %s: sensor-torque Lipschitz bound: worst |dM v + dN| / bound = %.3f over 3000 pairs; lambda_lo %.4f, "
               "lam_true %.4f kg m^2\n",
               (cfgn == 0) ? "paper box" : "+-20 %% and 0..2.5 kg", worst_ratio, (double)g_mon.lambda_lo,
               (double)bx->lam_true);
    }
}

/* ---- closed loop on the synthetic plant ---------------------------------------------------------------------- */

static void test_fault_free_no_alarm(void **state)
{
    (void)state;
    const float kds[2] = {40.0f, 10.0f};
    const uint8_t modes[2] = {THMB_BOUND_BOX, THMB_BOUND_PAPER_L2};
    for (int g = 0; g < 2; g++) {
        for (int m = 0; m < 2; m++) {
            for (int sub = 0; sub < 2; sub++) {
                thmb_config_t c;
                thmb_config_default(&c);
                for (int i = 0; i < 3; i++) {
                    c.kd[i] = kds[g];
                }
                c.mode = modes[m];
                c.substitution = (sub != 0);
                const run_result_t r = run_sim(&g_mon, &c, NULL, 3000U);
                assert_int_equal(r.first_new_fault, UINT32_MAX);
                assert_true(r.sub_ok);
                for (int i = 0; i < 3; i++) {
                    assert_int_equal(r.iso[i], THMB_ISO_NONE);
                }
            }
        }
    }
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.steps, 3000U);
    assert_int_equal(d.detections, 0U);
    assert_int_equal(d.model_fallbacks, 0U);
}

static void test_paper_stuck_encoder(void **state)
{
    (void)state;
    const uint8_t modes[3] = {THMB_BOUND_BOX, THMB_BOUND_PAPER_L2, THMB_BOUND_FIXED};
    for (int m = 0; m < 3; m++) {
        thmb_config_t c;
        thmb_config_default(&c);
        c.mode = modes[m];
        c.substitution = false; /* as in the paper: the controller keeps the frozen encoder */
        const fault_t f = {F_STUCK, 0, false, 1301U, 0.0, 0.0};
        const run_result_t r = run_sim(&g_mon, &c, &f, 2000U);
        printf("    mode %d: stuck joint-1 encoder at 1.3 s flagged at cycle %u, isolation %d\n", (int)modes[m],
               r.first_new_fault, (int)r.iso_first[0]);
        if (modes[m] != THMB_BOUND_FIXED) {
            assert_int_equal(r.first_new_fault, 1301U);
        } else {
            assert_true(r.first_new_fault >= 1301U);
        }
        assert_int_equal(r.iso_first[0], THMB_ISO_ENCODER);
        assert_int_equal(r.iso_first[1], THMB_ISO_NONE);
        assert_int_equal(r.iso_first[2], THMB_ISO_NONE);
    }
}

static void test_abrupt_faults_isolated(void **state)
{
    (void)state;
    /* fault times chosen at large |qd| (encoder) and large |qdd| (tacho) of each joint's sine */
    const fkind_t kinds[3] = {F_STUCK, F_BIAS, F_GAIN};
    const double enc_size[3] = {0.0, 1.0e-3, 0.01};
    const double tach_size[3] = {0.0, 0.01, 0.05};
    int n = 0;
    for (int j = 0; j < 3; j++) {
        const uint32_t t_vel = (uint32_t)(1000.0 * (2.0 * M_PI / OMG[j]) + 0.5) + 1U;          /* qd max */
        const uint32_t t_acc = (uint32_t)(1000.0 * (0.5 * M_PI / OMG[j]) + 0.5) + 1U;          /* |qdd| max */
        for (int s = 0; s < 2; s++) {
            for (int kk = 0; kk < 3; kk++) {
                thmb_config_t c;
                thmb_config_default(&c);
                const bool tacho = (s == 1);
                /* stuck tacho: needs |qdd|; bias: any time; gains: need |q| (encoder) or |qd| (tacho) */
                uint32_t onset = t_vel;
                if ((tacho && (kinds[kk] == F_STUCK)) || (!tacho && (kinds[kk] == F_GAIN))) {
                    onset = t_acc;
                }
                const fault_t f = {kinds[kk], j, tacho, onset, tacho ? tach_size[kk] : enc_size[kk], 0.0};
                const run_result_t r = run_sim(&g_mon, &c, &f, onset + 50U);
                const uint8_t want = tacho ? (uint8_t)THMB_ISO_TACHO : (uint8_t)THMB_ISO_ENCODER;
                printf("    joint %d %s %-5s at cycle %4u: first event at %4u (latency %u), isolation %d\n", j + 1,
                       tacho ? "tacho  " : "encoder", (kk == 0) ? "stuck" : (kk == 1) ? "bias" : "gain", onset,
                       r.first_new_fault, r.first_new_fault - onset, (int)r.iso_first[j]);
                assert_true(r.first_new_fault >= onset);
                assert_true(r.first_new_fault <= onset + 5U);
                assert_int_equal(r.iso_first[j], want);
                for (int o = 0; o < 3; o++) {
                    if (o != j) {
                        assert_int_equal(r.iso_first[o], THMB_ISO_NONE);
                    }
                }
                n++;
            }
        }
    }
    assert_int_equal(n, 18);
}

static void test_drift_window(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    /* 5e-3 rad/s: 5e-6 rad per step, far below the one-step threshold (~1e-4 rad) */
    const fault_t f = {F_DRIFT, 1, false, 500U, 5.0e-3, 0.0};
    const run_result_t r = run_sim(&g_mon, &c, &f, 1500U);
    printf("    encoder drift 5e-3 rad/s on joint 2 from cycle 500: first event at %u, isolation %d, tests seen "
           "enc 0x%x tach 0x%x\n",
           r.first_new_fault, (int)r.iso_first[1], r.tests_seen[1][0], r.tests_seen[1][1]);
    assert_true(r.first_new_fault > 500U);
    assert_true(r.first_new_fault < 1500U);
    assert_true((r.tests_seen[1][0] & THMB_TEST_WINDOW) != 0U);
    assert_true((r.iso_first[1] == THMB_ISO_PENDING) || (r.iso_first[1] == THMB_ISO_ENCODER));
    assert_int_equal(r.iso_first[0], THMB_ISO_NONE);
    assert_int_equal(r.iso_first[2], THMB_ISO_NONE);
}

static void test_substitution(void **state)
{
    (void)state;
    /* encoder of joint 1 stuck: position substituted by the integrated tachometer */
    thmb_config_t c;
    thmb_config_default(&c);
    const fault_t fe = {F_STUCK, 0, false, 1301U, 0.0, 0.0};
    run_result_t r = run_sim(&g_mon, &c, &fe, 4000U);
    assert_int_equal(r.iso[0], THMB_ISO_ENCODER);
    assert_true(r.sub_ok); /* |q_valid - q| <= q_unc at every step */
    /* q_unc grows by dt * (tach noise) + jerk term per step: about 2699 * 5e-7 */
    const double expect = 5.0e-5 + 2699.0 * 1.0e-3 * 5.0e-4;
    printf("    encoder substituted for 2699 steps: q_unc %.3e rad (dt*ev*n + eq = %.3e; the validated velocity's "
           "half-width is below ev, float rounding of the running integral adds), tracking error max %.3e rad\n",
           (double)r.q_unc_end[0], expect, r.max_track[0]);
    assert_true((double)r.q_unc_end[0] < 1.5 * expect);
    assert_true(r.max_track[0] < 2.0e-3);
    /* tachometer of joint 3 stuck: velocity from the model and the encoder difference */
    const fault_t ft = {F_STUCK, 2, true, 629U, 0.0, 0.0};
    r = run_sim(&g_mon, &c, &ft, 3000U);
    assert_int_equal(r.iso[2], THMB_ISO_TACHO);
    assert_true(r.sub_ok);
    printf("    tacho substituted: qd_unc at the end %.3e rad/s, tracking error max %.3e rad\n", (double)r.qd_unc_end[2],
           r.max_track[2]);
    assert_true(r.qd_unc_end[2] < 0.2f);
}

static void test_persistence(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    const fault_t glitch = {F_GLITCH, 0, false, 800U, 2.0e-3, 0.0};
    /* 1-of-1: one bad sample isolates */
    run_result_t r = run_sim(&g_mon, &c, &glitch, 900U);
    assert_int_equal(r.first_new_fault, 800U);
    assert_int_equal(r.iso[0], THMB_ISO_ENCODER);
    /* 2-of-3: a single glitch is tolerated... */
    c.persist_k = 2U;
    c.persist_n = 3U;
    r = run_sim(&g_mon, &c, &glitch, 900U);
    assert_int_equal(r.first_new_fault, UINT32_MAX);
    /* ... a persistent fault is isolated on its second sample */
    const fault_t bias = {F_BIAS, 0, false, 800U, 2.0e-3, 0.0};
    r = run_sim(&g_mon, &c, &bias, 900U);
    printf("    2-of-3: glitch ignored, persistent bias flagged at cycle %u\n", r.first_new_fault);
    assert_true(r.first_new_fault >= 801U);
    assert_true(r.first_new_fault <= 802U);
    assert_int_equal(r.iso[0], THMB_ISO_ENCODER);
}

/* Steps the synthetic loop by hand (for latching, reset, cycle and bad-input tests). */
typedef struct {
    sim_t s;
    thmb_input_t in;
    thmb_output_t out;
} hand_t;

static void hand_init(hand_t *h, const thmb_config_t *c)
{
    sim_init(&h->s, c);
    assert_int_equal(thmb_init(&g_mon, c), THMB_OK);
}

static thmb_status_t hand_step(hand_t *h, void (*tamper)(thmb_input_t *))
{
    sim_sense(&h->s, &h->in);
    if (tamper != NULL) {
        tamper(&h->in);
    }
    const thmb_status_t st = thmb_step(&g_mon, &h->in, &h->out);
    check_output_finite(&h->out);
    sim_advance(&h->s, &h->in, &h->out);
    return st;
}

/* The default configuration in *c, and the hand-driven loop and the monitor initialised with it. */
static void hand_default(hand_t *h, thmb_config_t *c)
{
    thmb_config_default(c);
    hand_init(h, c);
}

/* The same without substitution: the controller keeps its own readings, as in the paper. */
static void hand_no_substitution(hand_t *h, thmb_config_t *c)
{
    thmb_config_default(c);
    c->substitution = false;
    hand_init(h, c);
}

/* n cycles the monitor does not see (a lost SYNC): the plant moves on, the controller holding the monitor's last
 * output (with substitution) or using its own readings. */
static void hand_skip(hand_t *h, uint32_t n)
{
    for (uint32_t m = 0U; m < n; m++) {
        thmb_input_t in;
        sim_sense(&h->s, &in);
        sim_advance(&h->s, &in, &h->out);
    }
}

/* n fault-free steps, each accepted. */
static void hand_run(hand_t *h, int n)
{
    for (int k = 0; k < n; k++) {
        assert_int_equal(hand_step(h, NULL), THMB_OK);
    }
}

static void tamper_stuck_j1(thmb_input_t *in)
{
    in->q_enc[0] = 0.5f;
}

static void test_latch_and_reset(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_no_substitution(&h, &c);
    hand_run(&h, 300);
    assert_int_equal(hand_step(&h, tamper_stuck_j1), THMB_OK);
    assert_true(h.out.flags & THMB_FLAG_NEW_FAULT);
    assert_int_equal(h.out.joint[0].isolation, THMB_ISO_ENCODER);
    /* latched: healthy samples again, the fault stays */
    for (int k = 0; k < 100; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_true(h.out.flags & THMB_FLAG_FAULT_LATCHED);
        assert_true(h.out.joint[0].enc.fault);
        assert_int_equal(h.out.joint[0].enc.sample, THMB_SAMPLE_ISOLATED);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    }
    assert_int_equal(thmb_reset(&g_mon), THMB_OK);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_int_equal(h.out.joint[0].isolation, THMB_ISO_NONE);
    assert_false(h.out.flags & THMB_FLAG_FAULT_LATCHED);
    assert_true(h.out.flags & THMB_FLAG_NOT_CHECKED); /* the first sample after a reset seeds the tests */
    for (int k = 0; k < 50; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    }
    assert_int_equal(hand_step(&h, tamper_stuck_j1), THMB_OK);
    assert_true(h.out.flags & THMB_FLAG_NEW_FAULT);
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.detections, 2U);
}

static void test_cycle_repeat_gap(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    hand_run(&h, 100);
    /* repeat: refused, state unchanged */
    const thmb_t before = g_mon;
    thmb_output_t o;
    assert_int_equal(thmb_step(&g_mon, &h.in, &o), THMB_ERR_CYCLE_REPEAT);
    check_output_finite(&o);
    assert_true(memcmp(&before.j, &g_mon.j, sizeof(before.j)) == 0);
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.cycle_repeats, 1U);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_true(h.out.joint[0].enc.checked);
    /* gap: 5 cycles missing (the counter skips): the state is carried across, the samples are checked at once */
    hand_skip(&h, 5U);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_true(h.out.flags & THMB_FLAG_CYCLE_GAP);
    assert_false(h.out.flags & THMB_FLAG_NOT_CHECKED);
    for (int i = 0; i < 3; i++) {
        assert_true(h.out.joint[i].enc.checked && h.out.joint[i].tach.checked);
        assert_false(h.out.joint[i].lost);
    }
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_true(h.out.joint[1].enc.checked);
    assert_false(h.out.flags & THMB_FLAG_CYCLE_GAP);
    /* a gap past gap_max drops the state: lost on every joint at that sample, re-acquired at the next */
    hand_skip(&h, (uint32_t)c.gap_max + 1U);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_true(h.out.flags & THMB_FLAG_CYCLE_GAP);
    assert_true(h.out.flags & THMB_FLAG_NOT_CHECKED);
    assert_false(h.out.flags & THMB_FLAG_STOP_REQUEST);
    for (int i = 0; i < 3; i++) {
        assert_true(h.out.joint[i].lost);
        assert_false(h.out.joint[i].enc.checked);
    }
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    for (int i = 0; i < 3; i++) {
        assert_false(h.out.joint[i].lost);
        assert_true(h.out.joint[i].enc.checked && h.out.joint[i].tach.checked);
    }
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.cycle_gaps, 2U);
    assert_int_equal(d.detections, 0U);
    /* wrap of the 32-bit counter is not a gap */
    hand_init(&h, &c);
    h.s.k = 0xFFFFFFF0U;
    for (int k = 0; k < 40; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_CYCLE_GAP);
    }
}

static int g_tamper_mode = 0;

static void tamper_bad(thmb_input_t *in)
{
    const float nanv = NAN;
    switch (g_tamper_mode) {
    case 0: in->q_enc[0] = nanv; break;
    case 1: in->qd_tach[1] = INFINITY; break;
    case 2: in->q_enc[2] = 100.0f; break;      /* beyond q_limit */
    case 3: in->qd_tach[0] = -50.0f; break;    /* beyond qd_limit */
    case 4: in->enc_valid[1] = false; in->q_enc[1] = 1e30f; break;
    case 5: in->tach_valid[2] = false; break;
    case 6:
        for (int i = 0; i < 3; i++) {
            in->enc_valid[i] = false;
            in->tach_valid[i] = false;
        }
        break;
    default: break;
    }
}

static void test_bad_inputs(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    hand_run(&h, 100);
    const struct {
        int joint;
        bool tacho;
        uint8_t reason;
    } expect[7] = {{0, false, THMB_SAMPLE_NONFINITE}, {1, true, THMB_SAMPLE_NONFINITE}, {2, false, THMB_SAMPLE_RANGE},
                   {0, true, THMB_SAMPLE_RANGE},      {1, false, THMB_SAMPLE_INVALID},  {2, true, THMB_SAMPLE_INVALID},
                   {0, false, THMB_SAMPLE_INVALID}};
    uint32_t counts[THMB_SAMPLE_REASONS] = {0};
    for (int mode = 0; mode < 7; mode++) {
        g_tamper_mode = mode;
        for (int rep = 0; rep < 3; rep++) {
            assert_int_equal(hand_step(&h, tamper_bad), THMB_OK);
            const thmb_joint_out_t *jo = &h.out.joint[expect[mode].joint];
            const thmb_channel_out_t *ch = expect[mode].tacho ? &jo->tach : &jo->enc;
            assert_int_equal(ch->sample, expect[mode].reason);
            assert_false(ch->checked);
            assert_int_equal(ch->tests, 0);
            assert_false(ch->fault);
            assert_true(h.out.flags & THMB_FLAG_SAMPLE_REJECTED);
            assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
            counts[expect[mode].reason] += (mode == 6) ? 6U : 1U;
        }
        for (int k = 0; k < 20; k++) {
            assert_int_equal(hand_step(&h, NULL), THMB_OK);
            assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
        }
    }
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    for (int r = 1; r < 4; r++) {
        assert_int_equal(d.rejected[r], counts[r]);
    }
    assert_int_equal(d.detections, 0U);
    /* desired sample NaN / out of range: THMB_ERR_DESIRED, counted, no test, finite output */
    thmb_output_t o;
    thmb_input_t in = h.in;
    in.cycle = h.s.k;
    in.qdd_des[1] = NAN;
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_ERR_DESIRED);
    check_output_finite(&o);
    in.cycle++;
    in.qdd_des[1] = 0.0f;
    in.q_des[0] = 7.0f;
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_ERR_DESIRED);
    check_output_finite(&o);
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.desired_rejected, 2U);
    hand_skip(&h, 2U);
    /* the two refused cycles are bridged like a gap (the counter did not skip): checked at once */
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_false(h.out.flags & THMB_FLAG_NOT_CHECKED);
    assert_false(h.out.flags & THMB_FLAG_CYCLE_GAP);
    for (int k = 0; k < 20; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    }
}

static void test_null_not_init(void **state)
{
    (void)state;
    static thmb_t fresh; /* zeroed: never initialised */
    thmb_input_t in;
    thmb_output_t out;
    thmb_diag_t d;
    memset(&in, 0, sizeof(in));
    assert_int_equal(thmb_step(NULL, &in, &out), THMB_ERR_NULL);
    assert_int_equal(thmb_step(&fresh, NULL, &out), THMB_ERR_NULL);
    assert_int_equal(thmb_step(&fresh, &in, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_step(&fresh, &in, &out), THMB_ERR_NOT_INIT);
    assert_int_equal(thmb_note_cost(NULL, 1U, &out), THMB_ERR_NULL);
    assert_int_equal(thmb_note_cost(&fresh, 1U, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_note_cost(&fresh, 1U, &out), THMB_ERR_NOT_INIT);
    assert_int_equal(thmb_reset(NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_reset(&fresh), THMB_ERR_NOT_INIT);
    assert_int_equal(thmb_get_diag(NULL, &d), THMB_ERR_NULL);
    assert_int_equal(thmb_get_diag(&fresh, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_get_diag(&fresh, &d), THMB_ERR_NOT_INIT);
    thmb_config_t c;
    thmb_config_default(&c);
    float q[3] = {0}, u[3];
    assert_int_equal(thmb_forcing_bound(NULL, q, q, q, NULL, u), THMB_ERR_NULL);
    assert_int_equal(thmb_forcing_bound(&c, NULL, q, q, NULL, u), THMB_ERR_NULL);
    assert_int_equal(thmb_forcing_bound(&c, q, q, q, NULL, NULL), THMB_ERR_NULL);
    q[1] = NAN;
    assert_int_equal(thmb_forcing_bound(&c, q, q, q, NULL, u), THMB_ERR_NONFINITE);
    assert_true(u[0] == 0.0f && u[1] == 0.0f && u[2] == 0.0f);
    q[1] = 1e4f;
    assert_int_equal(thmb_forcing_bound(&c, q, q, q, NULL, u), THMB_ERR_RANGE);
    q[1] = 0.0f;
    c.p_est[0] = -30.0f;
    assert_int_equal(thmb_forcing_bound(&c, q, q, q, NULL, u), THMB_ERR_NOT_SPD);
}

static void test_note_cost(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    c.budget_cycles = 1500U;
    hand_t h;
    hand_init(&h, &c);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_int_equal(thmb_note_cost(&g_mon, 1200U, &h.out), THMB_OK);
    assert_false(h.out.flags & THMB_FLAG_OVERRUN);
    assert_int_equal(thmb_note_cost(&g_mon, 1501U, &h.out), THMB_OK);
    assert_true(h.out.flags & THMB_FLAG_OVERRUN);
    assert_int_equal(thmb_note_cost(&g_mon, 900U, &h.out), THMB_OK);
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.cost_last, 900U);
    assert_int_equal(d.cost_worst, 1501U);
    assert_int_equal(d.overruns, 1U);
    /* budget 0: never an overrun */
    c.budget_cycles = 0U;
    hand_init(&h, &c);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_int_equal(thmb_note_cost(&g_mon, 0xFFFFFFFFU, &h.out), THMB_OK);
    assert_false(h.out.flags & THMB_FLAG_OVERRUN);
}

static void test_model_fallback(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    hand_run(&h, 200);
    /* intrusive: break the factored inertia's parameters inside the instance (init would reject them) */
    const float keep = g_mon.box[g_mon.box_cur].p_f[0];
    g_mon.box[g_mon.box_cur].p_f[0] = -30.0f;
    for (int k = 0; k < 5; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_true(h.out.flags & THMB_FLAG_MODEL_FALLBACK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
        for (int i = 0; i < 3; i++) {
            assert_true(h.out.joint[i].u == 0.0f);
        }
    }
    g_mon.box[g_mon.box_cur].p_f[0] = keep;
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_false(h.out.flags & THMB_FLAG_MODEL_FALLBACK);
    /* after a fallback the one-step tests go on at once with |qdd| <= qdd_max (A9) in place of the model's bound */
    assert_false(h.out.flags & THMB_FLAG_NOT_CHECKED);
    for (int k = 0; k < 100; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    }
    assert_true(h.out.joint[0].enc.checked);
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.model_fallbacks, 5U);
}

static float rnd_float_any(void)
{
    const uint64_t r = rng_u64();
    switch ((int)(r % 8U)) {
    case 0: {
        uint32_t bits = (uint32_t)(r >> 32);
        float f;
        memcpy(&f, &bits, sizeof(f)); /* any bit pattern: NaN, Inf, subnormal */
        return f;
    }
    case 1: return NAN;
    case 2: return (r & 256U) ? INFINITY : -INFINITY;
    case 3: return (float)(1e6 * rng_uni());
    default: return (float)(2.0 * rng_uni());
    }
}

static void test_fuzz_like(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    uint32_t cycle = 0U;
    uint32_t new_faults_invalid = 0U;
    for (int n = 0; n < 100000; n++) {
        thmb_input_t in;
        sim_sense(&h.s, &in);
        const uint64_t r = rng_u64();
        /* mostly plausible samples, mixed with garbage and invalid flags */
        for (int i = 0; i < 3; i++) {
            if ((r >> (3 * i)) & 1U) {
                in.q_enc[i] = rnd_float_any();
            }
            if ((r >> (3 * i + 1)) & 1U) {
                in.qd_tach[i] = rnd_float_any();
            }
            if ((r >> (3 * i + 2)) & 1U) {
                in.enc_valid[i] = (rng_u64() & 1U) != 0U;
                in.tach_valid[i] = (rng_u64() & 1U) != 0U;
            }
        }
        if (((r >> 20) & 63U) == 0U) {
            in.q_des[(r >> 30) % 3U] = rnd_float_any();
        }
        if (((r >> 26) & 31U) == 0U) {
            cycle += 1U + (uint32_t)((r >> 40) & 3U);
        } else {
            cycle += 1U;
        }
        in.cycle = cycle;
        thmb_output_t out;
        const thmb_status_t st = thmb_step(&g_mon, &in, &out);
        assert_true((st == THMB_OK) || (st == THMB_ERR_DESIRED) || (st == THMB_ERR_CYCLE_REPEAT));
        check_output_finite(&out);
        if (st == THMB_OK) {
            for (int i = 0; i < 3; i++) {
                const thmb_channel_out_t *ch[2] = {&out.joint[i].enc, &out.joint[i].tach};
                for (int s = 0; s < 2; s++) {
                    const uint8_t smp = ch[s]->sample;
                    if ((smp == THMB_SAMPLE_INVALID) || (smp == THMB_SAMPLE_NONFINITE) || (smp == THMB_SAMPLE_RANGE)) {
                        assert_false(ch[s]->checked);
                        assert_int_equal(ch[s]->tests, 0);
                    }
                }
            }
            /* a step where every sample is rejected raises no new fault */
            bool all_rej = true;
            for (int i = 0; i < 3; i++) {
                all_rej = all_rej && (out.joint[i].enc.sample != THMB_SAMPLE_OK) && (out.joint[i].tach.sample != THMB_SAMPLE_OK);
            }
            if (all_rej && (out.flags & THMB_FLAG_NEW_FAULT)) {
                new_faults_invalid++;
            }
        }
        /* keep the synthetic plant going with the desired-trajectory controller */
        h.s.k++;
        for (int i = 0; i < 3; i++) {
            double qd_[3], vd[3], ad[3];
            desired((double)h.s.k * h.s.dt, qd_, vd, ad);
            h.s.q[i] = qd_[i];
            h.s.qd[i] = vd[i];
        }
        if ((n % 5000) == 4999) {
            assert_int_equal(thmb_reset(&g_mon), THMB_OK);
        }
    }
    assert_int_equal(new_faults_invalid, 0U);
}


/* Magnitudes of the bounds at the defaults (docs/method.md section 11): synthetic ideal plant, paper sine. */
static void test_magnitudes(void **state)
{
    (void)state;
    const float kds[2] = {40.0f, 10.0f};
    for (int g = 0; g < 2; g++) {
        thmb_config_t c;
        thmb_config_default(&c);
        for (int i = 0; i < 3; i++) {
            c.kd[i] = kds[g];
        }
        sim_t s;
        sim_init(&s, &c);
        assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
        double mx[3][7];
        memset(mx, 0, sizeof(mx));
        for (uint32_t k = 0; k < 3000U; k++) {
            thmb_input_t in;
            thmb_output_t out;
            sim_sense(&s, &in);
            assert_int_equal(thmb_step(&g_mon, &in, &out), THMB_OK);
            for (int i = 0; (i < 3) && (k > 2500U); i++) {
                const thmb_joint_state_t *js = &g_mon.j[i];
                const double dt = 1e-3;
                const double v[7] = {
                    0.5 * c.enc_res_rad[i] + js->q_unc + dt * js->qd_unc + 0.5 * dt * dt * js->f_bound +
                        js->j_bound * dt * dt * dt / 6.0,
                    c.tach_noise[i] + js->qd_unc + dt * js->f_bound + 0.5 * js->j_bound * dt * dt,
                    (double)g_mon.env[i].pos.proj * js->env_be + 0.5 * c.enc_res_rad[i],
                    (double)g_mon.env[i].vel.proj * js->env_bv + c.tach_noise[i],
                    out.joint[i].u, out.joint[i].f_bound, out.joint[i].jerk};
                for (int z = 0; z < 7; z++) {
                    mx[i][z] = fmax(mx[i][z], v[z]);
                }
            }
            sim_advance(&s, &in, &out);
        }
        static const char *const nm[7] = {"one-step B_q [rad]", "one-step B_v [rad/s]", "envelope pos [rad]",
                                          "envelope vel [rad/s]", "u (BOX) [rad/s^2]", "F [rad/s^2]",
                                          "J [rad/s^3]"};
        printf("    Kd %.0f, worst over t in (2.5, 3] s (joints 1, 2, 3):\n", (double)kds[g]);
        for (int z = 0; z < 7; z++) {
            printf("      %-22s %.3e %.3e %.3e\n", nm[z], mx[0][z], mx[1][z], mx[2][z]);
        }
        for (int i = 0; i < 3; i++) {
            assert_true(mx[i][0] < 1.2e-4);  /* two half-LSBs dominate */
            assert_true(mx[i][1] < 1.3e-3);  /* two noise bounds dominate */
            assert_true(mx[i][5] > mx[i][4]); /* F contains u */
            assert_true(mx[i][6] >= (double)c.jerk_bound[i]);
        }
    }
}


/* ---- coverage of the rarely taken paths (docs/coverage.md) -------------------------------------------------- */

size_t thmb_sizeof(int which); /* firmware/core/thmb_sizeof.c: no header, the Python binding calls it */

/* The layout the binding mirrors, and the +Inf pivots of the LDL^T that M^ of a bad estimate could produce. */
static void test_sizeof_and_inf_pivots(void **state)
{
    (void)state;
    assert_int_equal(thmb_sizeof(0), sizeof(thmb_config_t));
    assert_int_equal(thmb_sizeof(1), sizeof(thmb_input_t));
    assert_int_equal(thmb_sizeof(2), sizeof(thmb_output_t));
    assert_int_equal(thmb_sizeof(3), sizeof(thmb_diag_t));
    assert_int_equal(thmb_sizeof(4), sizeof(thmb_trig_t));
    assert_int_equal(thmb_sizeof(5), sizeof(thmb_t));
    assert_int_equal(thmb_sizeof(6), sizeof(thmb_cfg_report_t));
    assert_int_equal(thmb_sizeof(7), sizeof(thmb_box_spec_t));
    assert_int_equal(thmb_sizeof(8), THMB_NJ);
    assert_int_equal(thmb_sizeof(9), THMB_NP);
    assert_int_equal(thmb_sizeof(10), THMB_NX);
    assert_int_equal(thmb_sizeof(11), THMB_NTRIG);
    const int unknown[4] = {-1, 12, 100, -2147483647 - 1};
    for (int k = 0; k < 4; k++) {
        assert_int_equal(thmb_sizeof(unknown[k]), 0U);
    }
    /* A pivot of +Inf after a positive first pivot (d1 = M11 - l10 m10 is +Inf only through M11 itself, d2 through
     * M22): not SPD, the pivots reported up to the failing one, later ones 0, the solution zeroed. */
    for (int p = 1; p < 3; p++) {
        float M[3][3] = {{4.0f, 2.0f, -1.0f}, {2.0f, 3.0f, 0.3f}, {-1.0f, 0.3f, 1.07f}};
        M[p][p] = INFINITY;
        float B[3 * 2] = {1.0f, 2.0f, 3.0f, 4.0f, 5.0f, 6.0f};
        float d[3] = {-1.0f, -1.0f, -1.0f};
        assert_int_equal(thmb_ldlt_solve((const float(*)[3])M, B, 2, d), THMB_ERR_NOT_SPD);
        assert_true(d[0] == 4.0f);
        assert_true(isinf(d[p]) && (d[p] > 0.0f));
        if (p == 1) {
            assert_true(d[2] == 0.0f);
        } else {
            assert_true(fabsf(d[1] - 2.0f) <= 1e-6f); /* 3 - 2 * 2 / 4 */
        }
        for (int k = 0; k < 6; k++) {
            assert_true(B[k] == 0.0f);
        }
    }
}

/* Spectral radius of the (float) ZOH transition of a design, in double. */
static double phi_radius(const thmb_env_const_t *env)
{
    const double p11 = env->phi[0][0], p12 = env->phi[0][1], p21 = env->phi[1][0], p22 = env->phi[1][1];
    const double tr = p11 + p22, det = p11 * p22 - p12 * p21, disc = tr * tr - 4.0 * det;
    if (disc < 0.0) {
        return sqrt(det);
    }
    return fmax(fabs(0.5 * (tr + sqrt(disc))), fabs(0.5 * (tr - sqrt(disc))));
}

/*
 * The envelope design at the edge of what single precision can certify. Every gain here is accepted by the range
 * checks (kp, kd in (0, 1e8], dt in [1e-4, 2e-2]); the loop is refused exactly when no P-norm candidate has
 * rho < 1 after the rounding margin, which needs a pole of the sampled loop within about 1e-6 of the unit
 * circle. The cases drive each rejection of a candidate (singular Lyapunov system, P indefinite, W not
 * factorable, rho >= 1) and of the design (r rounds to 1, rho(Phi) rounds to 1, no candidate, Jury).
 */
static void test_envelope_design_limits(void **state)
{
    (void)state;
    static const struct {
        float dt, kp, kd;
        thmb_status_t expect;
        const char *what;
    } cases[] = {
        {1.0e-3f, 1.1e6f, 2150.0f, THMB_ERR_CFG_UNSTABLE, "poles 0.5 and -1.2: |det| < 1, Jury's trace test fails"},
        {1.0e-4f, 10.0f, 19996.1016f, THMB_ERR_CFG_UNSTABLE, "Jury passes, the pole -1 + 5e-8 rounds onto the circle"},
        {1.0e-4f, 1.0f, 9503.85547f, THMB_ERR_CFG_UNSTABLE, "slow pole 1 - 1e-8: every search radius r rounds to 1"},
        {1.30332133e-4f, 21.5443306f, 15345.4092f, THMB_ERR_CFG_UNSTABLE,
         "pole -1 + 9e-8: singular Lyapunov systems (pivot guard)"},
        {1.0e-4f, 100.0f, 19999.998f, THMB_ERR_CFG_UNSTABLE, "pole -1 + 2.5e-7: P not factorable (r22 <= 0)"},
        {1.0e-4f, 3.1622777f, 316.227753f, THMB_ERR_CFG_UNSTABLE,
         "slow pole 1 - 1e-6: inside the 16 eps rounding margin of every candidate"},
        {1.0e-4f, 3.1622777f, 31.622776f, THMB_OK,
         "slow pole 1 - 1e-5: candidates with P indefinite or rho >= 1 dropped, a design kept"},
    };
    for (size_t n = 0; n < sizeof(cases) / sizeof(cases[0]); n++) {
        thmb_env_const_t env;
        memset(&env, 0, sizeof(env));
        const thmb_status_t st = envelope_design(cases[n].dt, cases[n].kp, cases[n].kd, &env);
        const double rad = phi_radius(&env);
        printf("    dt %.3g kp %.6g kd %.6g: %s, |z|max of Phi = 1 %+.2e (%s)\n", (double)cases[n].dt,
               (double)cases[n].kp, (double)cases[n].kd, thmb_status_name((int)st), rad - 1.0, cases[n].what);
        assert_int_equal(st, cases[n].expect);
        /* the same answer through the public API (joint 2 carries the gains) */
        thmb_config_t c;
        thmb_config_default(&c);
        c.dt_s = cases[n].dt;
        c.kp[1] = cases[n].kp;
        c.kd[1] = cases[n].kd;
        assert_int_equal(thmb_init(&g_mon, &c), cases[n].expect);
        if (st == THMB_OK) {
            const double wn = sqrt((double)cases[n].kp);
            const thmb_pnorm_t *pp[2] = {&env.pos, &env.vel};
            for (int k = 0; k < 2; k++) {
                assert_true(pp[k]->w11 > 0.0f);
                assert_true(pp[k]->w22 > 0.0f);
                assert_true(pp[k]->rho < 1.0f);
                assert_true(rho_double(&env, pp[k], wn) <= (double)pp[k]->rho);
            }
            assert_true(rad < 1.0 - 5.0e-6);
        } else {
            /* refused only at the edge: a pole on or outside the circle, or within 2e-6 of it */
            assert_true(rad > 1.0 - 2.0e-6);
        }
    }
}

/* A disturbance of the plant (not a sensor): both sensors follow the true motion and agree with each other. */
static void test_plant_disturbance_pending(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    /* an unmodelled 200 rad/s^2 on joint 1 during the step 700 -> 701 (a bump): constant over the step, so the
     * motion is a parabola and the encoder/tacho trapezoid stays exact */
    const fault_t bump = {F_PLANT, 0, false, 700U, 200.0, 1.0};
    h.s.f = bump;
    float q700 = 0.0f, v700 = 0.0f;
    for (int k = 0; k <= 700; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
        q700 = h.in.q_enc[0];
        v700 = h.in.qd_tach[0];
    }
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    const thmb_joint_out_t *jo = &h.out.joint[0];
    /* the two samples agree: the pair statistic is far inside its bound 2 eq + dt ev (+ jerk and rounding) */
    const double pair = ((double)h.in.q_enc[0] - q700) - 0.5e-3 * ((double)h.in.qd_tach[0] + v700);
    const double pair_bound = 2.0 * 0.5 * (double)c.enc_res_rad[0] + 1.0e-3 * (double)c.tach_noise[0];
    printf("    plant bump: both one-step tests exceeded (encoder ratio %.2f, tacho %.1f), pair statistic %.2e rad "
           "(bound %.2e): isolation %d\n",
           (double)jo->enc.ratio, (double)jo->tach.ratio, fabs(pair), pair_bound, (int)jo->isolation);
    assert_true(fabs(pair) <= pair_bound);
    assert_true(jo->enc.ratio > 1.0f);
    assert_true(jo->tach.ratio > 1.0f);
    assert_true(jo->enc.tests & THMB_TEST_STEP);
    assert_true(jo->tach.tests & THMB_TEST_STEP);
    /* neither sensor blamed: the joint is PENDING, the event flagged and counted */
    assert_int_equal(jo->isolation, THMB_ISO_PENDING);
    assert_false(jo->enc.fault);
    assert_false(jo->tach.fault);
    assert_true(h.out.flags & THMB_FLAG_NEW_FAULT);
    assert_false(h.out.flags & THMB_FLAG_FAULT_LATCHED);
    assert_int_equal(h.out.joint[1].isolation, THMB_ISO_NONE);
    assert_int_equal(h.out.joint[2].isolation, THMB_ISO_NONE);
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.detections, 1U);
    /* After the bump: the samples of the PENDING step were kept for the validated state (the sensors agreed
     * with each other), so the next steps test against what they measured: no healthy sensor is blamed, no new
     * event, and the joint stays PENDING (latched) with both sensors in use. */
    int fired = 0;
    for (int k = 0; k < 300; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        for (int i = 0; i < THMB_NJ; i++) {
            const thmb_joint_out_t *o = &h.out.joint[i];
            assert_false(o->enc.fault);
            assert_false(o->tach.fault);
            fired += ((o->enc.ratio > 1.0f) || (o->tach.ratio > 1.0f)) ? 1 : 0;
        }
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
        assert_int_equal(h.out.joint[0].isolation, THMB_ISO_PENDING);
    }
    printf("    after the bump, cycles 702-1001: no sensor isolated, %d exceedances\n", fired);
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.detections, 1U);
}

/* thmb_forcing_bound(): every argument error, X and u zeroed on each. */
static void test_forcing_bound_errors(void **state)
{
    (void)state;
    const float q0[3] = {0.1f, 0.2f, -0.3f}, qd0[3] = {0.5f, -0.5f, 1.0f}, qdd0[3] = {1.0f, 2.0f, -3.0f};
    enum { A_Q, A_QD, A_QDD, A_PEST, A_DP, A_DPREL, A_PPT, A_PCOM, A_PMIN, A_PMAX };
    static const struct {
        int arg, idx;
        float v;
        thmb_status_t expect;
    } cases[] = {
        {A_QD, 2, NAN, THMB_ERR_NONFINITE},      {A_QDD, 0, INFINITY, THMB_ERR_NONFINITE},
        {A_PEST, 4, NAN, THMB_ERR_NONFINITE},    {A_DP, 8, -INFINITY, THMB_ERR_NONFINITE},
        {A_Q, 0, 1.001e3f, THMB_ERR_RANGE},      {A_QD, 1, -1.001e3f, THMB_ERR_RANGE},
        {A_QDD, 2, 1.001e5f, THMB_ERR_RANGE},    {A_DP, 3, -1.0e-3f, THMB_ERR_RANGE},
        {A_PEST, 6, -1.001e4f, THMB_ERR_RANGE},  {A_DP, 5, 1.001e4f, THMB_ERR_RANGE},
        /* the uncertainty's other keys: the relative box and the payload (mass interval, point, COM box) */
        {A_DPREL, 1, NAN, THMB_ERR_NONFINITE},   {A_PPT, 2, INFINITY, THMB_ERR_NONFINITE},
        {A_PCOM, 0, NAN, THMB_ERR_NONFINITE},    {A_PMIN, 0, NAN, THMB_ERR_NONFINITE},
        {A_PMAX, 0, INFINITY, THMB_ERR_NONFINITE}, {A_DPREL, 7, -0.01f, THMB_ERR_RANGE},
        {A_DPREL, 0, 10.5f, THMB_ERR_RANGE},     {A_PPT, 1, -10.5f, THMB_ERR_RANGE},
        {A_PCOM, 2, -0.01f, THMB_ERR_RANGE},     {A_PCOM, 1, 10.5f, THMB_ERR_RANGE},
        {A_PMIN, 0, -0.5f, THMB_ERR_RANGE},      {A_PMIN, 0, 0.5f, THMB_ERR_RANGE}, /* above payload_max_kg = 0 */
        {A_PMAX, 0, 1.5e3f, THMB_ERR_RANGE},
    };
    for (size_t n = 0; n < sizeof(cases) / sizeof(cases[0]); n++) {
        thmb_config_t c;
        thmb_config_default(&c);
        float q[3], qd[3], qdd[3];
        memcpy(q, q0, sizeof(q));
        memcpy(qd, qd0, sizeof(qd));
        memcpy(qdd, qdd0, sizeof(qdd));
        float *const tgt[10] = {q, qd, qdd, c.p_est, c.dp, c.dp_rel, c.payload_point, c.payload_com,
                                &c.payload_min_kg, &c.payload_max_kg};
        tgt[cases[n].arg][cases[n].idx] = cases[n].v;
        float X[3][9], u[3];
        for (int i = 0; i < 3; i++) {
            u[i] = 7.0f;
            for (int j = 0; j < 9; j++) {
                X[i][j] = 7.0f;
            }
        }
        assert_int_equal(thmb_forcing_bound(&c, q, qd, qdd, X, u), cases[n].expect);
        for (int i = 0; i < 3; i++) {
            assert_true(u[i] == 0.0f);
            for (int j = 0; j < 9; j++) {
                assert_true(X[i][j] == 0.0f);
            }
        }
    }
    thmb_config_t c;
    thmb_config_default(&c);
    float u[3];
    assert_int_equal(thmb_forcing_bound(&c, q0, NULL, qdd0, NULL, u), THMB_ERR_NULL);
    assert_int_equal(thmb_forcing_bound(&c, q0, qd0, NULL, NULL, u), THMB_ERR_NULL);
    assert_int_equal(thmb_forcing_bound(&c, q0, qd0, qdd0, NULL, u), THMB_OK);
    /* an estimate whose M^ is SPD but nearly singular (ZZ1R = 1e-30, joint 1 decoupled): M^-1 ~ 1e30 is finite,
     * X = M^-1 Y ~ 1e35 at qdd1 = 1e5 is finite, u = sum |X| dp overflows: THMB_ERR_NONFINITE, not an Inf bound */
    for (int j = 0; j < 9; j++) {
        c.p_est[j] = 0.0f;
        c.dp[j] = 1.0e4f;
    }
    c.p_est[0] = 1.0e-30f;
    c.p_est[3] = 1.0f;
    const float big[3] = {1.0e5f, 0.0f, 0.0f};
    float X[3][9];
    for (int m = 0; m < 2; m++) {
        c.mode = (m == 0) ? (uint8_t)THMB_BOUND_BOX : (uint8_t)THMB_BOUND_PAPER_L2;
        X[0][0] = 7.0f;
        u[0] = 7.0f;
        assert_int_equal(thmb_forcing_bound(&c, q0, qd0, big, X, u), THMB_ERR_NONFINITE);
        assert_true(u[0] == 0.0f && u[1] == 0.0f && u[2] == 0.0f);
        assert_true(X[0][0] == 0.0f);
    }
}

static void tamper_repeat_nan(thmb_input_t *in)
{
    in->q_enc[1] = NAN;
    in->qd_tach[2] = -INFINITY;
}

/* Refused steps and saturations of the step outputs. */
static void test_step_edges(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    hand_run(&h, 50);
    /* a repeated cycle with non-finite samples: refused, the held outputs finite (residual 0 for a NaN sample) */
    thmb_input_t in = h.in;
    tamper_repeat_nan(&in);
    thmb_output_t o;
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_ERR_CYCLE_REPEAT);
    check_output_finite(&o);
    assert_true(o.joint[1].enc.residual == 0.0f);
    assert_true(o.joint[2].tach.residual == 0.0f);
    assert_true(o.joint[0].enc.residual == in.q_des[0] - in.q_enc[0]);
    assert_true(o.flags & THMB_FLAG_NOT_CHECKED);
    /* a desired velocity beyond qd_limit: THMB_ERR_DESIRED */
    in.cycle++;
    in.qd_des[2] = 10.5f;
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_ERR_DESIRED);
    check_output_finite(&o);
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.desired_rejected, 1U);
    assert_int_equal(d.cycle_repeats, 1U);

    /* FIXED mode with the smallest normal bound: a residual of 10 rad gives |e| / (bound + FLT_MIN) > FLT_MAX;
     * the ratio saturates at 1e30 instead of Inf */
    thmb_config_default(&c);
    c.mode = (uint8_t)THMB_BOUND_FIXED;
    c.q_limit[0] = 20.0f;
    c.fixed_pos[0] = FLT_MIN;
    assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
    memset(&in, 0, sizeof(in));
    for (int i = 0; i < 3; i++) {
        in.enc_valid[i] = true;
        in.tach_valid[i] = true;
    }
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_OK);
    in.cycle = 1U;
    in.q_des[0] = 5.0f;
    in.q_enc[0] = -5.0f;
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_OK);
    check_output_finite(&o);
    assert_true(o.joint[0].enc.ratio == 1.0e30f);
    assert_true(o.joint[0].enc.tests & THMB_TEST_FIXED);
    assert_int_equal(o.joint[0].isolation, THMB_ISO_ENCODER);

    /* a commanded acceleration beyond the model's range (kp = 1e5, a 1.5 rad step of the desired position):
     * the model is not evaluated, the bounds fall back, nothing is flagged as a sensor fault */
    thmb_config_default(&c);
    c.kp[0] = 1.0e5f;
    c.kd[0] = 600.0f;
    assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
    memset(&in, 0, sizeof(in));
    for (int i = 0; i < 3; i++) {
        in.enc_valid[i] = true;
        in.tach_valid[i] = true;
    }
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_OK);
    assert_false(o.flags & THMB_FLAG_MODEL_FALLBACK);
    in.cycle = 1U;
    in.q_des[0] = 1.5f; /* v = kp * 1.5 = 1.5e5 > THMB_MODEL_QDD_MAX */
    assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_OK);
    check_output_finite(&o);
    assert_true(o.flags & THMB_FLAG_MODEL_FALLBACK);
    assert_false(o.flags & THMB_FLAG_NEW_FAULT);
    for (int i = 0; i < 3; i++) {
        assert_true(o.joint[i].u == 0.0f);
        assert_true(o.joint[i].f_bound == 0.0f);
    }
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.model_fallbacks, 1U);
}

static int g_rej_joint = 0;

static void tamper_rej(thmb_input_t *in)
{
    in->q_enc[g_rej_joint] = NAN;         /* encoder of this joint rejected (non-finite) */
    in->tach_valid[(g_rej_joint + 1) % 3] = false; /* tachometer of the next joint rejected (invalid) */
}

static void tamper_first_tach_invalid(thmb_input_t *in)
{
    in->tach_valid[0] = false;
}

/* Without substitution the controller uses its own (possibly held) readings: the monitor bounds that. */
static void test_no_substitution_rejections(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_no_substitution(&h, &c);
    /* the very first sample of joint 1 has no tachometer: no raw pair held yet, so the controller values of the
     * monitor are its validated ones */
    assert_int_equal(hand_step(&h, tamper_first_tach_invalid), THMB_OK);
    assert_false(g_mon.j[0].have_hold);
    assert_true(g_mon.j[0].q_c == g_mon.j[0].q_v);
    assert_true(g_mon.j[0].qd_c == g_mon.j[0].qd_v);
    assert_true(g_mon.j[1].have_hold);
    for (int k = 0; k < 300; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    }
    for (int j = 0; j < 3; j++) {
        g_rej_joint = j;
        for (int rep = 0; rep < 3; rep++) {
            assert_int_equal(hand_step(&h, tamper_rej), THMB_OK);
            assert_true(h.out.flags & THMB_FLAG_SAMPLE_REJECTED);
            assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
            const thmb_joint_state_t *je = &g_mon.j[j];
            const thmb_joint_state_t *jt = &g_mon.j[(j + 1) % 3];
            /* the controller value of a rejected sample is uncertain by |q_c - q_v| + q_unc + eq (and the same for
             * the velocity): the held raw value and the truth both lie within it */
            const double eq = 0.5 * (double)c.enc_res_rad[j];
            assert_true(fabs((double)je->cq_unc - (fabs((double)je->q_c - je->q_v) + je->q_unc + eq)) <= 1e-9);
            assert_true(je->cq_unc > 0.0f);
            assert_true(je->q_c == je->q_hold);
            assert_true(jt->cv_unc > 0.0f);
            assert_true(je->cv_unc == 0.0f);
        }
        for (int k = 0; k < 100; k++) {
            assert_int_equal(hand_step(&h, NULL), THMB_OK);
            assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
        }
        assert_true(g_mon.j[j].cq_unc == 0.0f);
        assert_true(g_mon.j[(j + 1) % 3].cv_unc == 0.0f);
    }
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.detections, 0U);
    assert_int_equal(d.rejected[THMB_SAMPLE_NONFINITE], 9U);
    assert_int_equal(d.rejected[THMB_SAMPLE_INVALID], 10U);
}

/* Persistence on the tachometer: one exceedance is remembered but does not fire; the window closes after it. */
static void test_persistence_tacho(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    c.persist_k = 2U;
    c.persist_n = 3U;
    hand_t h;
    hand_init(&h, &c);
    const fault_t glitch = {F_GLITCH, 1, true, 850U, 0.05, 0.0}; /* mid-window (windows of 200 steps) */
    h.s.f = glitch;
    hand_run(&h, 850);
    assert_true(g_mon.j[1].win_on);
    assert_int_equal(hand_step(&h, NULL), THMB_OK); /* cycle 850: the glitch */
    assert_true(h.out.joint[1].tach.tests & THMB_TEST_STEP);
    assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    assert_int_equal(popcount32(g_mon.j[1].hist_tach), 1U);
    assert_false(g_mon.j[1].prev_tach); /* the exceeding sample is not used */
    assert_true(g_mon.j[1].win_on);
    assert_int_equal(hand_step(&h, NULL), THMB_OK); /* 851: the window needs the last tacho sample: it closes */
    assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    assert_false(h.out.joint[1].tach.tests & THMB_TEST_WINDOW);
    for (int k = 0; k < 100; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    }
    assert_true(g_mon.j[1].win_on); /* reopened */
    assert_int_equal(h.out.joint[1].isolation, THMB_ISO_NONE);
    /* a persistent tacho bias is isolated at its second sample */
    const fault_t bias = {F_BIAS, 1, true, h.s.k, 0.05, 0.0};
    h.s.f = bias;
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_false(h.out.flags & THMB_FLAG_NEW_FAULT);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_true(h.out.flags & THMB_FLAG_NEW_FAULT);
    assert_int_equal(h.out.joint[1].isolation, THMB_ISO_TACHO);
}

/* The remaining sensor of a joint after the first one is isolated keeps being checked (with the substitute's
 * uncertainty in its bounds); its fault isolates it too: BOTH. */
static void test_second_fault_both(void **state)
{
    (void)state;
    static const struct {
        fault_t first, second;
        uint8_t iso1;
    } cases[2] = {
        /* tacho of joint 3 stuck, then its encoder drifts with a constant acceleration of 2 rad/s^2 */
        {{F_STUCK, 2, true, 629U, 0.0, 0.0}, {F_DRIFT2, 2, false, 1200U, 2.0, 0.0}, THMB_ISO_TACHO},
        /* encoder of joint 1 stuck, then its tacho drifts by 0.5 rad/s per second */
        {{F_STUCK, 0, false, 1301U, 0.0, 0.0}, {F_DRIFT, 0, true, 1600U, 0.5, 0.0}, THMB_ISO_ENCODER},
    };
    for (int n = 0; n < 2; n++) {
        thmb_config_t c;
        thmb_config_default(&c);
        hand_t h;
        hand_init(&h, &c);
        h.s.f = cases[n].first;
        h.s.f2 = cases[n].second;
        const int j = cases[n].first.joint;
        uint32_t t1 = 0U, t2 = 0U;
        uint8_t tests2 = 0U;
        for (uint32_t k = 0; k < 3000U; k++) {
            assert_int_equal(hand_step(&h, NULL), THMB_OK);
            const thmb_joint_out_t *jo = &h.out.joint[j];
            if ((h.out.flags & THMB_FLAG_NEW_FAULT) && (t1 == 0U)) {
                t1 = k;
                assert_int_equal(jo->isolation, cases[n].iso1);
            } else if ((h.out.flags & THMB_FLAG_NEW_FAULT) && (t2 == 0U)) {
                t2 = k;
                tests2 = (cases[n].iso1 == THMB_ISO_TACHO) ? jo->enc.tests : jo->tach.tests;
                assert_int_equal(jo->isolation, THMB_ISO_BOTH);
            }
        }
        printf("    joint %d: %s isolated at %u, then the %s drift from %u: BOTH at %u (tests 0x%x)\n", j + 1,
               (cases[n].iso1 == THMB_ISO_TACHO) ? "tacho" : "encoder", t1,
               (cases[n].iso1 == THMB_ISO_TACHO) ? "encoder" : "tacho", cases[n].second.onset, t2, tests2);
        assert_true(t1 >= cases[n].first.onset);
        assert_true(t2 >= cases[n].second.onset);
        assert_int_equal(h.out.joint[j].isolation, THMB_ISO_BOTH);
    }
}

/* A factored inertia that is all but singular (thmb_init() refuses such an estimate: its eigenvalue bound is below
 * the tables' rounding pad, so it is put into the instance): the forcing bound overflows, every step falls back
 * (flagged, counted, no test, no fault, finite outputs) instead of publishing an infinite bound. */
static void test_degenerate_estimate_fallback(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_config_default(&c);
    for (int j = 0; j < 9; j++) {
        c.p_est[j] = 0.0f;
        c.dp[j] = 0.0f;
    }
    c.p_est[0] = 1.0e-37f; /* ZZ1R: M^_11 = 1e-37 kg m^2, constant; M^-1_11 = 1e37 is still a float */
    c.p_est[3] = 1.0f;     /* ZZ2R */
    c.tau_margin[0] = 1.0e3f;
    assert_int_equal(thmb_init(&g_mon, &c), THMB_ERR_CFG_PARAM_EST);
    thmb_config_t c2;
    thmb_config_default(&c2);
    for (int j = 0; j < 9; j++) {
        c2.dp[j] = 0.0f;
    }
    c2.tau_margin[0] = 1.0e3f;
    assert_int_equal(thmb_init(&g_mon, &c2), THMB_OK);
    const float lam_keep = g_mon.box[g_mon.box_cur].lam_true;
    for (int j = 0; j < 9; j++) {
        g_mon.box[g_mon.box_cur].p_f[j] = c.p_est[j];
    }
    g_mon.box[g_mon.box_cur].lam_true = 0.0f; /* no eigenvalue bound either (else the wide bound takes over) */
    thmb_input_t in;
    memset(&in, 0, sizeof(in));
    for (int i = 0; i < 3; i++) {
        in.enc_valid[i] = true;
        in.tach_valid[i] = true;
    }
    for (uint32_t k = 0; k < 20U; k++) {
        in.cycle = k;
        thmb_output_t o;
        assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_OK);
        check_output_finite(&o);
        assert_true(o.flags & THMB_FLAG_MODEL_FALLBACK);
        /* no model bound: from the second sample on the sensors are checked with |qdd| <= qdd_max (A9) alone */
        assert_true(((o.flags & THMB_FLAG_NOT_CHECKED) != 0U) == (k == 0U));
        assert_false(o.flags & THMB_FLAG_NEW_FAULT);
        for (int i = 0; i < 3; i++) {
            assert_true(o.joint[i].f_bound == 0.0f);
            assert_true(o.joint[i].enc.checked == (k > 0U));
        }
    }
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.model_fallbacks, 20U);
    /* with the true inertia's eigenvalue bound the step does not need M_f: the wide bound, flagged, checked */
    g_mon.box[g_mon.box_cur].lam_true = lam_keep;
    for (uint32_t k = 20U; k < 30U; k++) {
        in.cycle = k;
        thmb_output_t o;
        assert_int_equal(thmb_step(&g_mon, &in, &o), THMB_OK);
        check_output_finite(&o);
        assert_false(o.flags & THMB_FLAG_MODEL_FALLBACK);
        assert_true(o.flags & THMB_FLAG_WIDE_BOUND);
        assert_true((o.joint[0].f_bound > 0.0f) && (o.joint[0].f_bound < 1.0e5f));
    }
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.wide_bounds, 10U);
    /* the bound that overflowed: |M^-1_11| tau_margin_1 = 1e37 * 1e3 */
    float q[3] = {0.0f, 0.0f, 0.0f};
    float u[3];
    assert_int_equal(thmb_forcing_bound(&c, q, q, q, NULL, u), THMB_OK);
    assert_true(u[0] == 0.0f); /* dp = 0: the parametric part alone is finite */
}

/* ---- realistic uncertainty (docs/method.md §4.5, §4.7, §4.8) ---------------------------------------------------- */

/* dM/dP_j(q) in double for the 9 base and 4 out-of-span parameters (the generated model with unit parameters). */
static void unit_inertias(const thmb_trig_t *t, double D[THMB_NPX][3][3])
{
    for (int j = 0; j < THMB_NPX; j++) {
        float e[THMB_NP] = {0.0f};
        float ex[THMB_NX] = {0.0f};
        float M[3][3];
        if (j < THMB_NP) {
            e[j] = 1.0f;
            thmb_model_gen_inertia(t, e, M);
            M[2][2] -= thmb_model_gen_m_known[2][2];
        } else {
            ex[j - THMB_NP] = 1.0f;
            thmb_model_gen_inertia_x(t, ex, M);
        }
        for (int l = 0; l < 3; l++) {
            for (int k = 0; k < 3; k++) {
                D[j][l][k] = (double)M[l][k];
            }
        }
    }
}

static void inv3(double A[3][3], double R[3][3])
{
    const double det = A[0][0] * (A[1][1] * A[2][2] - A[1][2] * A[2][1]) - A[0][1] * (A[1][0] * A[2][2] - A[1][2] * A[2][0]) +
                       A[0][2] * (A[1][0] * A[2][1] - A[1][1] * A[2][0]);
    R[0][0] = (A[1][1] * A[2][2] - A[1][2] * A[2][1]) / det;
    R[0][1] = (A[0][2] * A[2][1] - A[0][1] * A[2][2]) / det;
    R[0][2] = (A[0][1] * A[1][2] - A[0][2] * A[1][1]) / det;
    R[1][0] = (A[1][2] * A[2][0] - A[1][0] * A[2][2]) / det;
    R[1][1] = (A[0][0] * A[2][2] - A[0][2] * A[2][0]) / det;
    R[1][2] = (A[0][2] * A[1][0] - A[0][0] * A[1][2]) / det;
    R[2][0] = (A[1][0] * A[2][1] - A[1][1] * A[2][0]) / det;
    R[2][1] = (A[0][1] * A[2][0] - A[0][0] * A[2][1]) / det;
    R[2][2] = (A[0][0] * A[1][1] - A[0][1] * A[1][0]) / det;
}

/*
 * The exact max over the box's vertices of ||M_f^-1 (M(p) - M_f)||_inf at q, in double (convex in the parameters,
 * so the max over the box is at a vertex): the base and out-of-span half-widths above 1e-6 and the payload mass are
 * enumerated, the rest (rounding widths) bounded by their entrywise share.
 */
static double eps_exact(const thmb_box_t *bx, const float pay_b[THMB_NPX], const thmb_trig_t *t)
{
    double D[THMB_NPX][3][3];
    unit_inertias(t, D);
    double Mf[3][3] = {{0.0}};
    double Db[3][3] = {{0.0}};
    for (int j = 0; j < THMB_NPX; j++) {
        const double pf = (j < THMB_NP) ? (double)bx->p_f[j] : (double)bx->px_f[j - THMB_NP];
        for (int l = 0; l < 3; l++) {
            for (int k = 0; k < 3; k++) {
                Mf[l][k] += pf * D[j][l][k];
                Db[l][k] += (double)pay_b[j] * D[j][l][k];
            }
        }
    }
    Mf[2][2] += (double)thmb_model_gen_m_known[2][2];
    double Mi[3][3];
    inv3(Mf, Mi);
    int act[THMB_NPX + 1];
    int na = 0;
    double slack[3] = {0.0, 0.0, 0.0};
    for (int j = 0; j < THMB_NPX; j++) {
        if (bx->w[j] > 1e-6f) {
            act[na++] = j;
        } else {
            for (int i = 0; i < 3; i++) {
                for (int k = 0; k < 3; k++) {
                    for (int l = 0; l < 3; l++) {
                        slack[i] += fabs(Mi[i][l]) * fabs(D[j][l][k]) * (double)bx->w[j];
                    }
                }
            }
        }
    }
    if (bx->pay) {
        act[na++] = THMB_NPX; /* the payload mass, half-width m_w along D_b */
    }
    double best = 0.0;
    for (uint32_t v = 0; v < (1U << na); v++) {
        double dM[3][3] = {{0.0}};
        for (int a = 0; a < na; a++) {
            const double sg = ((v >> a) & 1U) ? 1.0 : -1.0;
            const int j = act[a];
            for (int l = 0; l < 3; l++) {
                for (int k = 0; k < 3; k++) {
                    dM[l][k] += (j == THMB_NPX) ? sg * (double)bx->m_w * Db[l][k] : sg * (double)bx->w[j] * D[j][l][k];
                }
            }
        }
        for (int i = 0; i < 3; i++) {
            double row = slack[i];
            for (int k = 0; k < 3; k++) {
                double e = 0.0;
                for (int l = 0; l < 3; l++) {
                    e += Mi[i][l] * dM[l][k];
                }
                row += fabs(e);
            }
            best = fmax(best, row);
        }
    }
    return best;
}

/* The C eps at q (no motion): eps_rows() for the monitor's box, padded, max over the rows. */
static double eps_c(const thmb_box_t *bx, const float pay_b[THMB_NPX], const thmb_trig_t *t)
{
    matjj_t M, Db, Minv;
    box_inertia(bx, pay_b, t, &M, &Db);
    const matjj_t *Mc = &M;
    assert_int_equal(thmb_ldlt_inverse(Mc->a, Minv.a), THMB_OK);
    float e[3];
    eps_rows(bx, &Db, t, &Minv, e, NULL);
    return fmax(fmax((double)eps_pad(e[0]), (double)eps_pad(e[1])), (double)eps_pad(e[2]));
}

/* Oracle (issue 14): the C eps >= the exact vertex maximum at >= 1,000 random states, and not looser than 1.5x. */
static void test_eps_oracle(void **state)
{
    (void)state;
    struct {
        const char *name;
        float rel, m_max, com;
        int n;
    } cases[] = {{"+-5 %", 0.05f, 0.0f, 0.0f, 1000},
                 {"+-20 %", 0.2f, 0.0f, 0.0f, 1200},
                 {"payload 0..2.5 kg (paper box)", 0.0f, 2.5f, 0.0f, 1000},
                 {"+-20 % and 0..2.5 kg", 0.2f, 2.5f, 0.0f, 1000},
                 {"+-10 %, 0..1 kg, COM box +-0.05 m", 0.1f, 1.0f, 0.05f, 200}};
    for (size_t n = 0; n < sizeof(cases) / sizeof(cases[0]); n++) {
        thmb_config_t c;
        thmb_config_default(&c);
        if (cases[n].rel > 0.0f) {
            thmb_config_set_uncertainty(&c, cases[n].rel, cases[n].m_max);
        } else {
            c.payload_max_kg = cases[n].m_max;
        }
        for (int m = 0; m < 3; m++) {
            c.payload_com[m] = cases[n].com;
        }
        assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
        const thmb_box_t *bx = &g_mon.box[g_mon.box_cur];
        double worst = 0.0, loosest = 0.0, tightest = 1e9;
        for (int s = 0; s < cases[n].n; s++) {
            const float q[3] = {(float)(3.14159 * rng_uni()), (float)(3.14159 * rng_uni()), (float)(3.14159 * rng_uni())};
            thmb_trig_t t;
            assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
            const double ex = eps_exact(bx, g_mon.pay_b, &t);
            const double ec = eps_c(bx, g_mon.pay_b, &t);
            assert_true(ec >= ex);
            worst = fmax(worst, ex);
            loosest = fmax(loosest, ec / ex);
            tightest = fmin(tightest, ec / ex);
        }
        printf("    eps oracle, %s: %d states, exact max %.3f, C / exact in [%.4f, %.4f] (limit 1.5)\n", cases[n].name,
               cases[n].n, worst, tightest, loosest);
        assert_true(loosest <= 1.5);
    }
}

/* Forcing-bound oracle: at random states and true parameters in the box (vertices and interior, payload mass
 * included), |a - v| = |M(p)^-1 (Y(q, qd, v)(p_est - p))| (no sensor error, no unmodelled torque) stays within F
 * of step_command() and step_bounds(); for the Neumann bound and, in a box widened by hand, for the wide eigenvalue bound. */
/* The plain true-M rows' eps at q, without motion (eps_rows(), padded): what the step's weighted rows start from. */
static float plain_eps(const thmb_box_t *bx, const float q[3])
{
    thmb_trig_t t;
    matjj_t M, Db, Minv;
    float e[3];
    assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
    box_inertia(bx, g_mon.pay_b, &t, &M, &Db);
    const matjj_t *const Mc = &M;
    assert_int_equal(thmb_ldlt_inverse(Mc->a, Minv.a), THMB_OK);
    eps_rows(bx, &Db, &t, &Minv, e, NULL);
    return eps_pad(max_j(e));
}

static void test_forcing_oracle(void **state)
{
    (void)state;
    struct {
        const char *name;
        float rel, m_max, poke;
    } cases[] = {{"+-20 %", 0.2f, 0.0f, 0.0f},
                 {"0..2.5 kg", 0.0f, 2.5f, 0.0f},
                 {"2.0..2.6 kg (a grasp: the centre's offset does most)", 0.0f, -2.6f, 0.0f},
                 {"+-20 % and 0..2.5 kg", 0.2f, 2.5f, 0.0f},
                 {"+-30 % (installed by hand: plain eps up to 0.84, weighted rows)", 0.2f, 0.0f, 0.3f},
                 {"+-40 % (installed by hand: plain eps up to 1.12, weighted rows, wide bound)", 0.2f, 0.0f, 0.4f}};
    for (size_t n = 0; n < sizeof(cases) / sizeof(cases[0]); n++) {
        thmb_config_t c;
        thmb_config_default(&c);
        if (cases[n].rel > 0.0f) {
            thmb_config_set_uncertainty(&c, cases[n].rel, cases[n].m_max);
        } else if (cases[n].m_max < 0.0f) {
            c.payload_min_kg = 2.0f;
            c.payload_max_kg = -cases[n].m_max;
        } else {
            c.payload_max_kg = cases[n].m_max;
        }
        for (int i = 0; i < 3; i++) {
            c.tau_margin[i] = 0.0f;
            c.tau_margin_acc[i] = 0.0f;
            c.tau_margin_vel2[i] = 0.0f;
        }
        assert_int_equal(thmb_init(&g_mon, &c), THMB_OK);
        if (cases[n].poke > 0.0f) {
            /* a consistent, wider box (constants and eigenvalue bound rebuilt); init's grid would refuse it */
            est_const_t e;
            float w_arm[THMB_NP], zero[THMB_NP] = {0.0f}, rel[THMB_NP];
            int8_t row = 0;
            for (int j = 0; j < THMB_NP; j++) {
                rel[j] = cases[n].poke;
            }
            est_constants(c.p_est, &e);
            arm_widths(c.p_est, zero, rel, w_arm);
            box_build(&e, c.p_est, w_arm, 0.0f, 0.0f, g_mon.pay_b, g_mon.pay_dev, &g_mon.box[g_mon.box_cur], &row);
        }
        const thmb_box_t *bx = &g_mon.box[g_mon.box_cur];
        int wide_steps = 0;
        int plain_wide = 0; /* states whose plain rows alone (no motion) reach THMB_EPS_MAX: the weighted rows' */
        int fallbacks = 0;
        double worst = 0.0;
        double worst_j[3] = {0.0, 0.0, 0.0};
        for (int s = 0; s < 1500; s++) {
            float q[3], qd[3], a[3];
            random_state(q, qd, a);
            thmb_input_t in;
            memset(&in, 0, sizeof(in));
            for (int i = 0; i < 3; i++) {
                thmb_joint_state_t *js = &g_mon.j[i];
                js->q_v = q[i];
                js->qd_v = qd[i];
                js->q_c = q[i];
                js->qd_c = qd[i];
                js->q_unc = 0.0f;
                js->qd_unc = 0.0f;
                js->cq_unc = 0.0f;
                js->cv_unc = 0.0f;
                js->j_bound = 0.0f;
                in.q_des[i] = q[i];
                in.qd_des[i] = qd[i];
                in.qdd_des[i] = a[i];
            }
            g_mon.f_prev_max = 0.0f;
            float v[3], cc[3], epsv[3], u[3], F[3], Jb[3];
            bool wide = false;
            const bool ok_v = step_command(&g_mon, &in, v, epsv);
            const bool ok = step_bounds(&g_mon, v, epsv, ok_v, NULL, cc, u, F, Jb, &wide);
            wide_steps += wide ? 1 : 0;
            plain_wide += (plain_eps(bx, q) >= THMB_EPS_MAX) ? 1 : 0;
            if (!ok) {
                assert_true(cases[n].poke > 0.35f); /* only where no rigorous bound exists: eps >= 1, Gershgorin <= 0 */
                fallbacks++;
                continue;
            }
            /* the true parameters: p_est + m b + d */
            const int vert = (int)(rng_u64() & 0x3FFFU);
            const bool interior = (s % 3) == 0;
            const double mf = interior ? 0.5 * (1.0 + rng_uni()) : (double)((vert >> 13) & 1);
            const double m = bx->pay ? (double)bx->m_lo + mf * ((double)bx->m_hi - (double)bx->m_lo) : 0.0;
            double dlt[THMB_NPX];
            for (int j = 0; j < THMB_NPX; j++) {
                const double sg = interior ? rng_uni() : (((vert >> (j % 13)) & 1) ? 1.0 : -1.0);
                dlt[j] = m * (double)g_mon.pay_b[j] + sg * (double)bx->w[j] * 0.999;
            }
            thmb_trig_t t;
            assert_int_equal(thmb_model_trig(q, &t), THMB_OK);
            double D[THMB_NPX][3][3];
            unit_inertias(&t, D);
            float Y[3][THMB_NP] = {{0.0f}}; /* the generated regressor writes only its row bands */
            float Yx[3][THMB_NX];
            thmb_model_gen_regressor(&t, qd, v, Y);
            thmb_model_gen_regressor_x(&t, qd, v, Yx);
            double Mt[3][3] = {{0.0}}, z[3] = {0.0, 0.0, 0.0};
            for (int j = 0; j < THMB_NPX; j++) {
                const double pj = (j < THMB_NP) ? (double)c.p_est[j] + dlt[j] : dlt[j];
                for (int l = 0; l < 3; l++) {
                    for (int k = 0; k < 3; k++) {
                        Mt[l][k] += pj * D[j][l][k];
                    }
                    z[l] -= ((j < THMB_NP) ? (double)Y[l][j] : (double)Yx[l][j - THMB_NP]) * dlt[j];
                }
            }
            Mt[2][2] += (double)thmb_model_gen_m_known[2][2];
            double Mi[3][3];
            inv3(Mt, Mi);
            for (int i = 0; i < 3; i++) {
                /* the bound is about the centre v + c of the acceleration (c: the payload centre's known offset) */
                const double ai = Mi[i][0] * z[0] + Mi[i][1] * z[1] + Mi[i][2] * z[2] - (double)cc[i];
                worst = fmax(worst, fabs(ai) / (double)F[i]);
                worst_j[i] = fmax(worst_j[i], fabs(ai) / (double)F[i]);
                if (!(fabs(ai) <= (double)F[i])) {
                    printf("    state %d joint %d: |a - v| %g > F %g (wide %d, u %g, lam_true %g)\n", s, i + 1, fabs(ai),
                           (double)F[i], (int)wide, (double)u[i], (double)bx->lam_true);
                }
                assert_true(fabs(ai) <= (double)F[i]);
            }
        }
        printf("    forcing oracle, %s: 1500 states, worst |a - v| / F = %.3f (joints 1/2/3: %.3f / %.3f / %.3f), %d steps "
               "on the wide bound, %d model fallbacks; %d states where the plain rows reach %.1f\n", cases[n].name,
               worst, worst_j[0], worst_j[1], worst_j[2], wide_steps, fallbacks, plain_wide, (double)THMB_EPS_MAX);
        if (cases[n].poke > 0.0f) {
            assert_true(plain_wide > wide_steps); /* the weighted rows took the others */
        } else {
            assert_int_equal(wide_steps, 0);
            assert_int_equal(plain_wide, 0);
        }
    }
}

/* ---- rigid-arm closed loop: gaps, hypotheses, escalation (docs/method.md "Cycle gaps", section 17) ----------- */

/* The paper sine on the rigid arm (thmb_rigid_plant.h, true parameters inside the box), quantised encoder, noisy
 * tachometer, faults f and f2 as in the ideal loop; the controller uses the monitor's validated values (substitution)
 * or its own readings. */
typedef struct {
    sim_t s;            /* sensors, faults, cycle counter (its q, qd: the rigid arm's state) */
    thmb_config_t cfg;
    float p_true[THMB_NP];
    float q[3], qd[3];  /* the rigid arm, float */
    thmb_input_t in;
    thmb_output_t out;
} rig_t;

static void rig_init(rig_t *r, const thmb_config_t *c, uint64_t seed)
{
    sim_init(&r->s, c);
    r->cfg = *c;
    rng_state = seed;
    for (int j = 0; j < THMB_NP; j++) {
        r->p_true[j] = c->p_est[j] + c->dp[j] * (float)rng_uni();
    }
    for (int i = 0; i < 3; i++) {
        r->q[i] = (float)r->s.q[i];
        r->qd[i] = (float)r->s.qd[i];
    }
    memset(&r->out, 0, sizeof(r->out));
    assert_int_equal(thmb_init(&g_mon, c), THMB_OK);
}

/* The plant and controller over cycle s.k with the controller's values from out (held across a gap). */
static void rig_advance(rig_t *r)
{
    double qd_[3], vd[3], ad[3];
    desired((double)r->s.k * r->s.dt, qd_, vd, ad);
    float q_d[3], qd_d[3], qdd_d[3], qc[3], qdc[3];
    for (int i = 0; i < 3; i++) {
        q_d[i] = (float)qd_[i];
        qd_d[i] = (float)vd[i];
        qdd_d[i] = (float)ad[i];
        qc[i] = r->cfg.substitution ? r->out.joint[i].q_valid : r->in.q_enc[i];
        qdc[i] = r->cfg.substitution ? r->out.joint[i].qd_valid : r->in.qd_tach[i];
    }
    assert_true(rigid_cycle(&r->cfg, r->p_true, q_d, qd_d, qdd_d, r->q, r->qd, qc, qdc));
    for (int i = 0; i < 3; i++) {
        r->s.q[i] = (double)r->q[i];
        r->s.qd[i] = (double)r->qd[i];
    }
    r->s.k++;
}

/* One cycle the monitor sees; returns its status. */
static thmb_status_t rig_step(rig_t *r)
{
    sim_sense(&r->s, &r->in);
    const thmb_status_t st = thmb_step(&g_mon, &r->in, &r->out);
    check_output_finite(&r->out);
    rig_advance(r);
    return st;
}

/* n cycles the monitor does not see (lost SYNCs): the controller holds the last validated values. */
static void rig_skip(rig_t *r, uint32_t n)
{
    for (uint32_t m = 0U; m < n; m++) {
        sim_sense(&r->s, &r->in); /* the controller's own readings, unused with substitution */
        rig_advance(r);
    }
}

/* |validated - true| <= stated uncertainty on joint i at the last step (the arm's state at that sample). */
static bool rig_state_holds(const rig_t *r, int i, double q_true, double qd_true)
{
    const thmb_joint_out_t *jo = &r->out.joint[i];
    return (fabs((double)jo->q_valid - q_true) <= (double)jo->q_unc * 1.000001 + 1e-9) &&
           (fabs((double)jo->qd_valid - qd_true) <= (double)jo->qd_unc * 1.000001 + 1e-9);
}

/* Steps the rig until cycle `until`, asserting the validated state of every joint in `mask` (bit i) at each. */
static void rig_run_checked(rig_t *r, uint32_t until, unsigned mask)
{
    while (r->s.k < until) {
        const double q0[3] = {r->s.q[0], r->s.q[1], r->s.q[2]};
        const double v0[3] = {r->s.qd[0], r->s.qd[1], r->s.qd[2]};
        assert_int_equal(rig_step(r), THMB_OK);
        for (int i = 0; i < 3; i++) {
            if ((mask & (1U << i)) != 0U) {
                assert_true(rig_state_holds(r, i, q0[i], v0[i]));
            }
        }
    }
}

static void test_gap_after_isolation(void **state)
{
    (void)state;
    /* joint-1 encoder stuck (ENCODER) and, in a second run, joint-2 tachometer zero (TACHO), substitution on */
    const fault_t faults[2] = {{F_STUCK, 0, false, 1301U, 0.0, 0.0}, {F_STUCK, 1, true, 801U, 0.0, 0.0}};
    const uint8_t want[2] = {THMB_ISO_ENCODER, THMB_ISO_TACHO};
    const uint32_t gaps[6] = {1U, 2U, 5U, 20U, 3U, 3U};
    for (int f = 0; f < 2; f++) {
        rig_t r;
        thmb_config_t c;
        thmb_config_default(&c);
        rig_init(&r, &c, 0x5EEDULL + (uint64_t)f);
        r.s.f = faults[f];
        const int jf = faults[f].joint;
        while (r.s.k <= faults[f].onset + 20U) {
            assert_int_equal(rig_step(&r), THMB_OK);
        }
        assert_int_equal(r.out.joint[jf].isolation, want[f]);
        for (int g = 0; g < 6; g++) {
            rig_run_checked(&r, r.s.k + ((g == 5) ? 1U : 100U), 7U); /* the last two gaps one cycle apart */
            const double q0[3] = {r.s.q[0], r.s.q[1], r.s.q[2]};
            rig_skip(&r, gaps[g]);
            const double q1[3] = {r.s.q[0], r.s.q[1], r.s.q[2]};
            const double v1[3] = {r.s.qd[0], r.s.qd[1], r.s.qd[2]};
            (void)q0;
            assert_int_equal(rig_step(&r), THMB_OK);
            /* carried: the remaining sensor checked at the first sample after the gap, the state inside its bound */
            assert_true(r.out.flags & THMB_FLAG_CYCLE_GAP);
            assert_false(r.out.flags & (THMB_FLAG_NEW_FAULT | THMB_FLAG_STOP_REQUEST | THMB_FLAG_NOT_CHECKED));
            const thmb_joint_out_t *jo = &r.out.joint[jf];
            assert_true((want[f] == THMB_ISO_ENCODER) ? jo->tach.checked : jo->enc.checked);
            for (int i = 0; i < 3; i++) {
                assert_false(r.out.joint[i].lost);
                assert_true(rig_state_holds(&r, i, q1[i], v1[i]));
            }
        }
        rig_run_checked(&r, r.s.k + 200U, 7U);
        assert_int_equal(r.out.joint[jf].isolation, want[f]);
        printf("    %s isolated on joint %d, then gaps of 1, 2, 5, 20, 3+3 cycles: checked at the first sample after "
               "each, state inside its bound; q_unc %.3e rad, qd_unc %.3e rad/s at the end\n",
               f == 0 ? "encoder" : "tachometer", jf + 1, (double)r.out.joint[jf].q_unc, (double)r.out.joint[jf].qd_unc);
        /* past gap_max: dropped; the isolated encoder's joint stays lost (stop request), the tachometer's
         * re-acquires its velocity from the encoder at the next sample */
        rig_skip(&r, (uint32_t)c.gap_max + 1U);
        assert_int_equal(rig_step(&r), THMB_OK);
        for (int i = 0; i < 3; i++) {
            assert_true(r.out.joint[i].lost);
        }
        assert_int_equal(rig_step(&r), THMB_OK);
        assert_int_equal(r.out.joint[jf].isolation, want[f]);
        if (want[f] == THMB_ISO_ENCODER) {
            for (int k = 0; k < 50; k++) {
                assert_true(r.out.joint[jf].lost);
                assert_true(r.out.flags & THMB_FLAG_STOP_REQUEST);
                assert_false(r.out.joint[jf].tach.checked);
                assert_int_equal(rig_step(&r), THMB_OK);
            }
            assert_int_equal(thmb_reset(&g_mon), THMB_OK);
            assert_int_equal(rig_step(&r), THMB_OK);
            assert_false(r.out.joint[jf].lost);
            assert_false(r.out.flags & THMB_FLAG_STOP_REQUEST);
        } else {
            assert_false(r.out.joint[jf].lost);
            assert_false(r.out.flags & THMB_FLAG_STOP_REQUEST);
            assert_true(r.out.joint[jf].qd_unc < 0.5f);
            rig_run_checked(&r, r.s.k + 100U, 7U);
            assert_true(r.out.joint[jf].enc.checked);
        }
        for (int i = 0; i < 3; i++) {
            if (i != jf) {
                assert_false(r.out.joint[i].lost);
                assert_int_equal(r.out.joint[i].isolation, THMB_ISO_NONE);
            }
        }
    }
}

/* Refusals name the field, the joint or parameter, and the numbers (thmb_cfg_report_t). */
static void test_box_refusals(void **state)
{
    (void)state;
    thmb_config_t c;
    thmb_cfg_report_t r;
    /* eps too large on the grid */
    thmb_config_default(&c);
    thmb_config_set_uncertainty(&c, 0.4f, 0.0f);
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_ERR_CFG_PARAM_RANGE);
    assert_int_equal(r.reason, THMB_WHY_EPS);
    assert_string_equal(r.key, "dp_rel");
    assert_true(r.value >= THMB_EPS_MAX && r.limit == THMB_EPS_MAX);
    assert_true(r.joint >= 0 && r.joint < 3 && r.param >= 0 && r.param < THMB_NP);
    assert_true(fabsf(r.q[1]) <= 3.1416f && fabsf(r.q[2]) <= 3.1416f);
    printf("    +-40 %%: eps %.3f >= %.1f at q = [%.3g, %.3g, %.3g], joint %d, parameter %s\n", (double)r.value,
           (double)r.limit, (double)r.q[0], (double)r.q[1], (double)r.q[2], r.joint + 1, thmb_model_param_name(r.param));
    /* the same box over a narrower joint range: the grid covers only that range */
    c.q_limit[1] = 0.6f;
    c.q_limit[2] = 0.6f;
    const thmb_status_t narrow = thmb_init_report(&g_mon, &c, &r);
    printf("    the same with |q2|, |q3| <= 0.6 rad: %s\n", thmb_status_name((int)narrow));
    assert_int_equal(narrow, THMB_OK);
    assert_int_equal(r.reason, THMB_WHY_NONE);
    /* a payload far too heavy for a rigorous bound: the mass is to blame */
    thmb_config_default(&c);
    c.payload_max_kg = 30.0f;
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_ERR_CFG_PARAM_RANGE);
    assert_int_equal(r.reason, THMB_WHY_EPS);
    assert_string_equal(r.key, "payload_max_kg");
    assert_int_equal(r.param, THMB_NPX);
    /* one parameter to blame: ZZ3 +- 2 kg m^2 against M_33 = 0.95 */
    thmb_config_default(&c);
    c.dp[7] = 2.0f;
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_ERR_CFG_PARAM_RANGE);
    assert_int_equal(r.reason, THMB_WHY_EPS);
    assert_string_equal(r.key, "dp");
    assert_int_equal(r.index, 7);
    assert_int_equal(r.param, 7);
    assert_true(r.value >= THMB_EPS_MAX);
    /* values out of range */
    struct {
        int what;
        thmb_status_t st;
        const char *key;
        int index;
    } vcases[] = {{0, THMB_ERR_CFG_PARAM_RANGE, "dp_rel", 2}, {1, THMB_ERR_CFG_PARAM_RANGE, "dp_rel", 0},
                  {2, THMB_ERR_CFG_PAYLOAD, "payload_max_kg", -1},  {3, THMB_ERR_CFG_NONFINITE, "payload_max_kg", -1},
                  {4, THMB_ERR_CFG_PAYLOAD, "payload_point", 1},    {5, THMB_ERR_CFG_PAYLOAD, "payload_com", 0},
                  {6, THMB_ERR_CFG_PAYLOAD, "payload_min_kg", -1},  {7, THMB_ERR_CFG_PAYLOAD, "payload_max_kg", -1},
                  {8, THMB_ERR_CFG_PARAM_EST, "p_est", -1},         {9, THMB_ERR_CFG_GAIN, "kp", 1}};
    for (size_t n = 0; n < sizeof(vcases) / sizeof(vcases[0]); n++) {
        thmb_config_default(&c);
        switch (vcases[n].what) {
        case 0: c.dp_rel[2] = -0.1f; break;
        case 1: c.dp_rel[0] = 11.0f; break;
        case 2: c.payload_min_kg = 1.0f; c.payload_max_kg = 0.5f; break;
        case 3: c.payload_max_kg = NAN; break;
        case 4: c.payload_point[1] = 20.0f; break;
        case 5: c.payload_com[0] = -0.1f; break;
        case 6: c.payload_min_kg = -1.0f; break;
        case 7: c.payload_max_kg = 2000.0f; break;
        case 8: c.p_est[0] = -20.0f; break;
        default: c.kp[1] = -1.0f; break;
        }
        const thmb_status_t st = thmb_init_report(&g_mon, &c, &r);
        if ((st != vcases[n].st) || (strcmp(r.key, vcases[n].key) != 0) || (r.index != vcases[n].index)) {
            printf("    value case %d: %s key '%s' index %d\n", vcases[n].what, thmb_status_name((int)st), r.key, r.index);
        }
        assert_int_equal(st, vcases[n].st);
        assert_int_equal(r.status, (int32_t)st);
        assert_string_equal(r.key, vcases[n].key);
        assert_int_equal(r.index, vcases[n].index);
        assert_int_equal(r.reason, (vcases[n].what == 8) ? THMB_WHY_EST : THMB_WHY_VALUE);
    }
    /* accepted: the issue's aims, with the grid's largest eps in the report */
    thmb_config_default(&c);
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_OK);
    printf("    accepted: paper box eps <= %.3f", (double)r.value);
    assert_true(r.reason == THMB_WHY_NONE && r.value < 0.01f && r.limit == THMB_EPS_MAX);
    thmb_config_set_uncertainty(&c, 0.2f, 0.0f);
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_OK);
    printf(", +-20 %% %.3f", (double)r.value);
    thmb_config_default(&c);
    c.payload_max_kg = 2.5f;
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_OK);
    printf(", 0..2.5 kg %.3f", (double)r.value);
    thmb_config_set_uncertainty(&c, 0.2f, 2.5f);
    assert_int_equal(thmb_init_report(&g_mon, &c, &r), THMB_OK);
    printf(", +-20 %% and 0..2.5 kg %.3f (joint %d at q = [%.3g, %.3g, %.3g])\n", (double)r.value, r.joint + 1,
           (double)r.q[0], (double)r.q[1], (double)r.q[2]);
    assert_true(r.value < THMB_EPS_MAX);
    thmb_config_set_uncertainty(NULL, 0.2f, 0.0f);
    assert_int_equal(thmb_init_report(NULL, &c, &r), THMB_ERR_NULL);
    assert_int_equal(r.status, THMB_ERR_NULL);
}

/* thmb_update_box(): the union for hold_steps steps, then the new box; refusals change nothing. */
static void test_update_box(void **state)
{
    (void)state;
    thmb_config_t c;
    hand_t h;
    hand_default(&h, &c);
    hand_run(&h, 100);
    thmb_cfg_report_t r;
    const thmb_box_t old = g_mon.box[g_mon.box_cur];
    assert_int_equal(thmb_update_payload(&g_mon, 0.5f, 2.5f, 3U, &r), THMB_OK);
    assert_int_equal(r.reason, THMB_WHY_NONE);
    /* the union: the hull of both boxes */
    const thmb_box_t *ub = &g_mon.box[g_mon.box_cur];
    const thmb_box_t *nb = &g_mon.box[1U - g_mon.box_cur];
    assert_true(ub->m_lo == 0.0f && ub->m_hi == 2.5f && nb->m_lo == 0.5f && nb->m_hi == 2.5f);
    for (int j = 0; j < THMB_NP; j++) {
        assert_true(ub->w_arm[j] >= old.w_arm[j] && ub->w_arm[j] >= nb->w_arm[j]);
    }
    /* u for the union >= u for either box at the same state */
    {
        const float q[3] = {0.1f, 0.7f, -1.1f}, qd[3] = {0.5f, -0.3f, 0.8f}, a[3] = {1.0f, -2.0f, 3.0f};
        matjj_t Minv;
        model_ws_t ws;
        float u0[3], u1[3], u2[3], e[3];
        assert_int_equal(eval_model(&old, g_mon.pay_b, 0U, q, qd, a, NULL, NULL, &Minv, u0, e, &ws), THMB_OK);
        assert_int_equal(eval_model(nb, g_mon.pay_b, 0U, q, qd, a, NULL, NULL, &Minv, u1, e, &ws), THMB_OK);
        assert_int_equal(eval_model(ub, g_mon.pay_b, 0U, q, qd, a, NULL, NULL, &Minv, u2, e, &ws), THMB_OK);
        /* the union's u covers both boxes' parameter sets; with another factoring centre it need not exceed either */
        printf("    u at one state, joint 3: no payload %.3g, 0.5..2.5 kg %.3g, union %.3g rad/s^2\n", (double)u0[2],
               (double)u1[2], (double)u2[2]);
    }
    const uint8_t cur0 = g_mon.box_cur;
    for (int k = 0; k < 3; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_true(h.out.flags & THMB_FLAG_BOX_UNION);
        assert_false(h.out.flags & THMB_FLAG_NOT_CHECKED);
        assert_true(h.out.joint[2].enc.checked && h.out.joint[2].tach.checked);
    }
    assert_true(g_mon.box_cur != cur0);
    assert_true(g_mon.box[g_mon.box_cur].m_lo == 0.5f);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_false(h.out.flags & THMB_FLAG_BOX_UNION);
    assert_true(g_mon.cfg.payload_min_kg == 0.5f && g_mon.cfg.payload_max_kg == 2.5f);
    /* a refusal changes nothing */
    thmb_t before = g_mon;
    thmb_box_spec_t sp;
    for (int j = 0; j < THMB_NP; j++) {
        sp.dp[j] = g_mon.cfg.dp[j];
        sp.dp_rel[j] = 0.0f;
    }
    sp.payload_min_kg = 0.0f;
    sp.payload_max_kg = 5000.0f;
    assert_int_equal(thmb_update_box(&g_mon, &sp, 1U, &r), THMB_ERR_CFG_PAYLOAD);
    assert_string_equal(r.key, "payload_max_kg");
    sp.payload_max_kg = 1.0f;
    sp.dp[7] = 2.0f;
    assert_int_equal(thmb_update_box(&g_mon, &sp, 1U, &r), THMB_ERR_CFG_PARAM_RANGE);
    assert_int_equal(r.reason, THMB_WHY_EPS);
    assert_int_equal(r.param, 7);
    sp.dp[7] = NAN;
    assert_int_equal(thmb_update_box(&g_mon, &sp, 1U, &r), THMB_ERR_CFG_NONFINITE);
    assert_int_equal(memcmp(&before, &g_mon, sizeof(g_mon)), 0);
    assert_int_equal(thmb_update_box(NULL, &sp, 1U, &r), THMB_ERR_NULL);
    assert_int_equal(thmb_update_box(&g_mon, NULL, 1U, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_update_payload(NULL, 0.0f, 1.0f, 1U, &r), THMB_ERR_NULL);
    /* hold 0: the new box at once; a change during a change starts from the union in use */
    assert_int_equal(thmb_update_payload(&g_mon, 0.0f, 0.0f, 0U, NULL), THMB_OK);
    assert_true(g_mon.box_hold == 0U && g_mon.box[g_mon.box_cur].m_hi == 0.0f);
    assert_int_equal(thmb_update_payload(&g_mon, 1.0f, 1.5f, 5U, NULL), THMB_OK);
    assert_int_equal(hand_step(&h, NULL), THMB_OK);
    assert_int_equal(thmb_update_payload(&g_mon, 2.0f, 2.2f, 2U, NULL), THMB_OK);
    assert_true(g_mon.box[g_mon.box_cur].m_lo == 0.0f && g_mon.box[g_mon.box_cur].m_hi == 2.2f);
    assert_true(g_mon.box_hold == 2U && g_mon.box[1U - g_mon.box_cur].m_lo == 2.0f);
    /* the dp / dp_rel part: +-20 % from the paper box, and back */
    for (int j = 0; j < THMB_NP; j++) {
        sp.dp[j] = 0.0f;
        sp.dp_rel[j] = 0.2f;
    }
    sp.payload_min_kg = 0.0f;
    sp.payload_max_kg = 0.0f;
    assert_int_equal(thmb_update_box(&g_mon, &sp, 1U, &r), THMB_OK);
    for (int k = 0; k < 50; k++) {
        assert_int_equal(hand_step(&h, NULL), THMB_OK);
        assert_false(h.out.flags & (THMB_FLAG_NEW_FAULT | THMB_FLAG_MODEL_FALLBACK | THMB_FLAG_WIDE_BOUND));
    }
    thmb_diag_t d;
    assert_int_equal(thmb_get_diag(&g_mon, &d), THMB_OK);
    assert_int_equal(d.box_updates, 5U);
    thmb_t fresh;
    memset(&fresh, 0, sizeof(fresh));
    assert_int_equal(thmb_update_payload(&fresh, 0.0f, 1.0f, 1U, &r), THMB_ERR_NOT_INIT);
    assert_int_equal(thmb_update_box(&fresh, &sp, 1U, &r), THMB_ERR_NOT_INIT);
}

static void test_pending_escalates(void **state)
{
    (void)state;
    /* joint 1's angle enters neither M nor N: a slow encoder drift there is a tachometer bias to every test; the
     * joint goes PENDING, then ESCALATED pending_max cycles later, with a stop request; never an isolation */
    rig_t r;
    thmb_config_t c;
    thmb_config_default(&c);
    c.pending_max = 800U;
    rig_init(&r, &c, 0xD21F7ULL);
    r.s.f = (fault_t){F_DRIFT, 0, false, 500U, 6.0e-3, 0.0};
    uint32_t k_pend = 0U;
    uint32_t k_esc = 0U;
    while (r.s.k < 3500U) {
        const double q0 = r.s.q[0];
        const double v0 = r.s.qd[0];
        assert_int_equal(rig_step(&r), THMB_OK);
        const uint8_t iso = r.out.joint[0].isolation;
        assert_true((iso == THMB_ISO_NONE) || (iso == THMB_ISO_PENDING) || (iso == THMB_ISO_ESCALATED));
        if ((iso == THMB_ISO_PENDING) && (k_pend == 0U)) {
            k_pend = r.in.cycle;
        }
        if ((iso == THMB_ISO_ESCALATED) && (k_esc == 0U)) {
            k_esc = r.in.cycle;
            assert_true(r.out.flags & THMB_FLAG_NEW_FAULT);
        }
        assert_true(((r.out.flags & THMB_FLAG_STOP_REQUEST) != 0U) == (iso == THMB_ISO_ESCALATED));
        if (iso != THMB_ISO_NONE) {
            /* undecided: the reported uncertainty covers both hypotheses, one of which holds */
            assert_true(rig_state_holds(&r, 0, q0, v0));
        }
        assert_int_equal(r.out.joint[1].isolation, THMB_ISO_NONE);
        assert_int_equal(r.out.joint[2].isolation, THMB_ISO_NONE);
    }
    printf("    joint-1 encoder drift 6e-3 rad/s from cycle 500: PENDING at %u, ESCALATED at %u (pending_max %u)\n",
           k_pend, k_esc, (unsigned)c.pending_max);
    assert_true((k_pend > 500U) && (k_pend < 700U));
    assert_int_equal(k_esc, k_pend + c.pending_max);
}

/* Slow tachometer drifts (readings off by r t, near the minimum detectable rate of docs/scenarios.md) drag the
 * validated velocity, and with it the encoder's one-step prediction, before any test of the tachometer can fire. An
 * encoder exceedance from NONE isolates the encoder only where its tachometer-free check (the one-step prediction
 * from the velocity of the encoder's older anchor and the model) agrees: here it never may; PENDING instead. */
static void test_slow_tacho_leak(void **state)
{
    (void)state;
    /* joint (0-based), rate [rad/s^2], onset cycle, noise seed; the last one is a leak found by a search over rates
     * 1e-4 .. 3e-2 and onsets 0.3 .. 0.8 s (264 runs): with the encoder exceedance isolating from NONE it ends
     * ENCODER at cycle 823 */
    static const struct {
        int j;
        double rate;
        uint32_t onset;
        uint64_t seed;
    } cases[] = {{0, 2.6e-4, 300U, 1U}, {0, 2.6e-4, 550U, 2U}, {1, 2.6e-4, 300U, 3U}, {1, 2.6e-4, 550U, 4U},
                 {2, 2.6e-4, 300U, 5U}, {2, 2.6e-4, 550U, 6U}, {0, 1.0e-3, 300U, 7U}, {1, 1.0e-3, 550U, 8U},
                 {2, 1.0e-3, 300U, 9U}, {2, 5.0e-3, 500U, 0x5EEDULL + 19U + 500U}};
    const int ncases = (int)(sizeof cases / sizeof cases[0]);
    int leaks = 0;
    int flagged = 0;
    for (int n = 0; n < ncases; n++) {
        const int j = cases[n].j;
        rig_t r;
        thmb_config_t c;
        thmb_config_default(&c);
        rig_init(&r, &c, cases[n].seed);
        const fault_t f = {F_DRIFT, j, true, cases[n].onset, cases[n].rate, 0.0};
        r.s.f = f;
        uint8_t last = THMB_ISO_NONE;
        while (r.s.k < 4000U) {
            assert_int_equal(rig_step(&r), THMB_OK);
            const thmb_joint_out_t *o = &r.out.joint[j];
            assert_int_not_equal(o->isolation, THMB_ISO_ENCODER);
            assert_int_not_equal(o->isolation, THMB_ISO_BOTH);
            if ((last == THMB_ISO_NONE) && (o->isolation != THMB_ISO_NONE)) {
                assert_true(r.in.cycle > cases[n].onset);
                flagged++;
                if ((o->enc.tests & THMB_TEST_STEP) != 0U) {
                    leaks++;
                    printf("    joint %d tachometer drift %.2g rad/s^2 from cycle %u: flagged at cycle %u with the "
                           "encoder's one-step test exceeded (ratio %.3f), state %d (1 = PENDING)\n", j + 1,
                           cases[n].rate, cases[n].onset, r.in.cycle, (double)o->enc.ratio, (int)o->isolation);
                    assert_int_equal(o->isolation, THMB_ISO_PENDING);
                }
            }
            last = o->isolation;
        }
    }
    printf("    %d slow tachometer drifts: %d flagged, %d of them with the encoder's one-step test exceeded and not "
           "confirmed by its tachometer-free check; none isolated to the encoder\n", ncases, flagged, leaks);
    assert_int_equal(flagged, ncases);
    assert_true(leaks >= 1);
}

/* An encoder bias of 2.5 LSB: above the one-step bound (about 2 eq), below what a second difference of three samples
 * can confirm (4 eq). The older anchor's velocity (16 to 32 steps back) confirms it: isolated to the encoder at the
 * first faulty sample, on every joint and at several onsets. */
static void test_encoder_jump_confirmed(void **state)
{
    (void)state;
    int n = 0;
    for (int j = 0; j < 3; j++) {
        for (uint32_t onset = 601U; onset <= 641U; onset += 10U) {
            rig_t r;
            thmb_config_t c;
            thmb_config_default(&c);
            rig_init(&r, &c, 0xB1A5ULL + (uint64_t)j + onset);
            const fault_t f = {F_BIAS, j, false, onset, 2.5e-4, 0.0};
            r.s.f = f;
            while (r.s.k < onset + 5U) {
                assert_int_equal(rig_step(&r), THMB_OK);
                const thmb_joint_out_t *o = &r.out.joint[j];
                if (r.in.cycle < onset) {
                    assert_int_equal(o->isolation, THMB_ISO_NONE);
                } else {
                    assert_int_equal(o->isolation, THMB_ISO_ENCODER);
                }
            }
            n++;
        }
    }
    printf("    encoder bias 2.5e-4 rad (2.5 LSB) on joints 1-3 at %d onsets each: isolated to the encoder at the first "
           "faulty sample in all %d runs\n", n / 3, n);
}

static void test_drift_hypotheses(void **state)
{
    (void)state;
    /* joints 2 and 3: gravity and inertia at the drifted pose tell the sensors apart (docs/method.md section 17);
     * each drift is flagged first, then isolated to its own sensor, never to the other */
    const struct {
        fault_t f;
        uint8_t want;
    } cases[4] = {{{F_DRIFT, 1, false, 500U, 0.02, 0.0}, THMB_ISO_ENCODER},
                  {{F_DRIFT, 2, false, 500U, 0.02, 0.0}, THMB_ISO_ENCODER},
                  {{F_DRIFT2, 1, true, 500U, 0.02, 0.0}, THMB_ISO_TACHO},
                  {{F_DRIFT2, 2, true, 500U, 0.02, 0.0}, THMB_ISO_TACHO}};
    for (int n = 0; n < 4; n++) {
        rig_t r;
        thmb_config_t c;
        thmb_config_default(&c);
        rig_init(&r, &c, 0xA5A5ULL + (uint64_t)n);
        r.s.f = cases[n].f;
        const int j = cases[n].f.joint;
        uint32_t k_flag = 0U;
        uint32_t k_iso = 0U;
        uint32_t n_hyp = 0U;
        double worst_h = 0.0;
        while ((r.s.k < 6000U) && (k_iso == 0U)) {
            double qd0[3];
            for (int i = 0; i < 3; i++) {
                qd0[i] = r.s.qd[i];
            }
            assert_int_equal(rig_step(&r), THMB_OK);
            /* the bounds of this step against the true arm's mean acceleration over it: every joint's (|qdd - v| <=
             * F on the whole step), and while undecided the bound of the hypothesis that holds (H_E for an encoder
             * drift, H_T for a tachometer drift), whose view evaluates the model at the controller's values */
            for (int i = 0; i < 3; i++) {
                const thmb_joint_state_t *js = &g_mon.j[i];
                const double a = (r.s.qd[i] - qd0[i]) / r.s.dt;
                if (js->have_prev) {
                    assert_true(fabs(a - (double)js->v) <= ((double)js->f_bound * 1.000001) + 1e-9);
                }
            }
            const thmb_joint_state_t *jj = &g_mon.j[j];
            const bool h_ok = cases[n].f.tacho ? jj->ft_ok : jj->fe_ok;
            if (jj->hyp_on && h_ok) {
                const double a = (r.s.qd[j] - qd0[j]) / r.s.dt;
                const double vh = (double)(cases[n].f.tacho ? jj->v_t : jj->v_e);
                const double fh = (double)(cases[n].f.tacho ? jj->f_t : jj->f_e);
                assert_true(fabs(a - vh) <= (fh * 1.000001) + 1e-9);
                worst_h = fmax(worst_h, fabs(a - vh) / fh);
                n_hyp++;
            }
            const uint8_t iso = r.out.joint[j].isolation;
            if ((iso != THMB_ISO_NONE) && (k_flag == 0U)) {
                k_flag = r.in.cycle;
            }
            if ((iso == THMB_ISO_ENCODER) || (iso == THMB_ISO_TACHO) || (iso == THMB_ISO_BOTH)) {
                k_iso = r.in.cycle;
                assert_int_equal(iso, cases[n].want);
            }
        }
        printf("    joint %d %s drift from cycle 500: flagged at %u, isolated to the %s at %u; the holding hypothesis' "
               "bound held in %u undecided steps (largest |mean qdd - v_h| / F_h %.3f)\n", j + 1,
               cases[n].f.tacho ? "tachometer" : "encoder", k_flag, cases[n].f.tacho ? "tachometer" : "encoder",
               k_iso, n_hyp, worst_h);
        assert_true(n_hyp > 0U);
        assert_true(k_flag > 500U);
        assert_true(k_iso >= k_flag);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_defaults),
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_envelope_constants),
        cmocka_unit_test(test_box_equals_vertices),
        cmocka_unit_test(test_model_constants),
        cmocka_unit_test(test_magnitudes),
        cmocka_unit_test(test_fault_free_no_alarm),
        cmocka_unit_test(test_paper_stuck_encoder),
        cmocka_unit_test(test_abrupt_faults_isolated),
        cmocka_unit_test(test_drift_window),
        cmocka_unit_test(test_substitution),
        cmocka_unit_test(test_persistence),
        cmocka_unit_test(test_latch_and_reset),
        cmocka_unit_test(test_cycle_repeat_gap),
        cmocka_unit_test(test_bad_inputs),
        cmocka_unit_test(test_null_not_init),
        cmocka_unit_test(test_note_cost),
        cmocka_unit_test(test_model_fallback),
        cmocka_unit_test(test_fuzz_like),
        cmocka_unit_test(test_sizeof_and_inf_pivots),
        cmocka_unit_test(test_envelope_design_limits),
        cmocka_unit_test(test_plant_disturbance_pending),
        cmocka_unit_test(test_forcing_bound_errors),
        cmocka_unit_test(test_step_edges),
        cmocka_unit_test(test_no_substitution_rejections),
        cmocka_unit_test(test_persistence_tacho),
        cmocka_unit_test(test_second_fault_both),
        cmocka_unit_test(test_degenerate_estimate_fallback),
        cmocka_unit_test(test_eps_oracle),
        cmocka_unit_test(test_forcing_oracle),
        cmocka_unit_test(test_box_refusals),
        cmocka_unit_test(test_update_box),
        cmocka_unit_test(test_gap_after_isolation),
        cmocka_unit_test(test_pending_escalates),
        cmocka_unit_test(test_drift_hypotheses),
        cmocka_unit_test(test_slow_tacho_leak),
        cmocka_unit_test(test_encoder_jump_confirmed),
    };
    return cmocka_run_group_tests_name("thmb_monitor", tests, NULL, NULL);
}

/*
 * thmb_robot_loop.h - a closed loop for any robot (THMB_NJ joints), for test/unit/test_robot.c and the six-joint
 * canned inputs of the profiling image (test/target/canned_robot.c): a sine on every joint (amplitude 0.3 + 0.06 i
 * rad, 0.2 + 0.06 i Hz, i = 0..NJ-1) driven by the computed-torque controller on the rigid arm of
 * thmb_rigid_plant.h (the robot's own generated model, true parameters inside the box, RK4), quantised encoders,
 * tachometer noise within half its bound; the controller uses the monitor's validated values (substitution). A
 * stuck joint-1 encoder from cycle stuck_from (< 0: none; robot_loop()), or any joints' encoders stuck or drifting
 * from a cycle (robot_loop_faults()).
 *
 * Header-only (static functions).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_ROBOT_LOOP_H
#define THMB_ROBOT_LOOP_H

#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <string.h>

#include "thmb.h"
#include "thmb_model.h"
#include "thmb_rigid_plant.h"

static uint64_t loop_rng = 0x9E3779B97F4A7C15ULL;

/* uniform in [-1, 1) (xorshift64*) */
static double loop_uni(void)
{
    loop_rng ^= loop_rng >> 12;
    loop_rng ^= loop_rng << 25;
    loop_rng ^= loop_rng >> 27;
    const uint64_t r = loop_rng * 0x2545F4914F6CDD1DULL;
    return ((double)(r >> 11) / 9007199254740992.0) * 2.0 - 1.0;
}

/*
 * The robot's defaults (thmb_config_default(): robot.toml's uncertainty), with the relative half-widths halved until
 * thmb_init() accepts the box (at most 3 times): *scale gets the factor used (1: the defaults as they are).
 */
static thmb_status_t robot_config(thmb_t *mon, thmb_config_t *cfg, float *scale, thmb_cfg_report_t *rep)
{
    thmb_config_default(cfg);
    *scale = 1.0f;
    thmb_status_t st = thmb_init_report(mon, cfg, rep);
    for (int n = 0; (n < 3) && (st == THMB_ERR_CFG_PARAM_RANGE) && (rep->reason == (uint8_t)THMB_WHY_EPS); n++) {
        *scale *= 0.5f;
        for (int j = 0; j < THMB_NP; j++) {
            cfg->dp_rel[j] *= 0.5f;
        }
        st = thmb_init_report(mon, cfg, rep);
    }
    return st;
}

typedef struct {
    int first_fault;   /* first cycle with THMB_FLAG_NEW_FAULT, -1: none */
    int fallbacks;     /* steps with THMB_FLAG_MODEL_FALLBACK */
    int nonfinite;     /* steps with a non-finite output */
    int bad_status;    /* steps where thmb_step() did not return THMB_OK */
    bool plant_ok;     /* the rigid arm never refused a state */
    uint8_t iso0;      /* joint 1's isolation at the end */
    uint8_t iso[THMB_NJ]; /* every joint's isolation at the end */
    uint32_t flagged;  /* joints whose isolation was ever other than NONE (bit i: joint i + 1) */
    int tacho_iso;     /* steps with a joint of a faulty encoder (stuck or drifting) isolated as TACHO or BOTH */
    int und2;          /* steps with two or more joints undecided (PENDING or ESCALATED) */
} loop_result_t;

/* Encoder faults from cycle `from` (< 0: none): bit i of a mask is joint i + 1; a stuck encoder holds its sample of
 * that cycle, a drifting one reads drift_rad_s * (t - t_from) more than the quantised angle. */
typedef struct {
    int from;
    uint32_t stuck;
    uint32_t drift;
    float drift_rad_s;
} loop_faults_t;

/* Runs `steps` cycles on a monitor initialised with cfg (thmb_init() here) with the faults fl; rec (may be NULL) gets
 * every input, und (may be NULL) per cycle the number of undecided (PENDING or ESCALATED) joints. */
static loop_result_t robot_loop_faults(thmb_t *mon, const thmb_config_t *cfg, const loop_faults_t *fl, int steps,
                                       thmb_input_t *rec, uint8_t *und)
{
    loop_result_t res;
    memset(&res, 0, sizeof(res));
    res.first_fault = -1;
    res.plant_ok = true;
    if (thmb_init(mon, cfg) != THMB_OK) {
        res.bad_status = steps;
        return res;
    }
    loop_rng = 0x1234567ULL;
    float p_true[THMB_NP];
    for (int j = 0; j < THMB_NP; j++) {
        /* inside the box: |p_true - p_est| <= max(dp, dp_rel |p_est|) / 2 */
        const float w = fmaxf(cfg->dp[j], cfg->dp_rel[j] * fabsf(cfg->p_est[j]));
        p_true[j] = cfg->p_est[j] + 0.5f * w * (float)loop_uni();
    }
    double amp[THMB_NJ];
    double om[THMB_NJ];
    float q[THMB_NJ];
    float qd[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        amp[i] = 0.3 + 0.06 * (double)i;
        om[i] = 2.0 * 3.141592653589793 * (0.2 + 0.06 * (double)i);
        q[i] = 0.0f;
        qd[i] = (float)(amp[i] * om[i]);
    }
    thmb_input_t in;
    thmb_output_t out;
    memset(&in, 0, sizeof(in));
    memset(&out, 0, sizeof(out));
    float stuck[THMB_NJ] = {0.0f};
    for (int k = 0; (k < steps) && res.plant_ok; k++) {
        const double tk = (double)k * (double)cfg->dt_s;
        float q_d[THMB_NJ];
        float qd_d[THMB_NJ];
        float qdd_d[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q_d[i] = (float)(amp[i] * sin(om[i] * tk));
            qd_d[i] = (float)(amp[i] * om[i] * cos(om[i] * tk));
            qdd_d[i] = (float)(-amp[i] * om[i] * om[i] * sin(om[i] * tk));
            const float res_q = cfg->enc_res_rad[i];
            in.q_des[i] = q_d[i];
            in.qd_des[i] = qd_d[i];
            in.qdd_des[i] = qdd_d[i];
            in.q_enc[i] = res_q * roundf(q[i] / res_q);
            in.qd_tach[i] = qd[i] + 0.5f * cfg->tach_noise[i] * (float)loop_uni();
            in.enc_valid[i] = true;
            in.tach_valid[i] = true;
        }
        for (int i = 0; (i < THMB_NJ) && (fl->from >= 0) && (k >= fl->from); i++) {
            if (((fl->stuck >> i) & 1U) != 0U) {
                stuck[i] = (k == fl->from) ? in.q_enc[i] : stuck[i];
                in.q_enc[i] = stuck[i];
            }
            if (((fl->drift >> i) & 1U) != 0U) {
                in.q_enc[i] += fl->drift_rad_s * ((float)(k - fl->from) * cfg->dt_s);
            }
        }
        in.cycle = (uint32_t)k;
        if (rec != NULL) {
            rec[k] = in;
        }
        res.bad_status += (thmb_step(mon, &in, &out) == THMB_OK) ? 0 : 1;
        if (((out.flags & THMB_FLAG_NEW_FAULT) != 0U) && (res.first_fault < 0)) {
            res.first_fault = k;
        }
        res.fallbacks += ((out.flags & THMB_FLAG_MODEL_FALLBACK) != 0U) ? 1 : 0;
        bool fin = true;
        float qc[THMB_NJ];
        float qdc[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            const thmb_joint_out_t *jo = &out.joint[i];
            fin = fin && isfinite(jo->q_valid) && isfinite(jo->qd_valid) && isfinite(jo->q_unc) &&
                  isfinite(jo->qd_unc) && isfinite(jo->u) && isfinite(jo->f_bound) && isfinite(jo->jerk) &&
                  isfinite(jo->enc.ratio) && isfinite(jo->tach.ratio);
            qc[i] = jo->q_valid;
            qdc[i] = jo->qd_valid;
        }
        res.nonfinite += fin ? 0 : 1;
        uint8_t n_und = 0U;
        bool tacho = false;
        for (int i = 0; i < THMB_NJ; i++) {
            const uint8_t iso = out.joint[i].isolation;
            n_und += ((iso == (uint8_t)THMB_ISO_PENDING) || (iso == (uint8_t)THMB_ISO_ESCALATED)) ? 1U : 0U;
            res.flagged |= (iso != (uint8_t)THMB_ISO_NONE) ? (1U << i) : 0U;
            tacho = tacho || ((((fl->stuck | fl->drift) >> i) & 1U) != 0U &&
                              ((iso == (uint8_t)THMB_ISO_TACHO) || (iso == (uint8_t)THMB_ISO_BOTH)));
        }
        res.und2 += (n_und >= 2U) ? 1 : 0;
        res.tacho_iso += tacho ? 1 : 0;
        if (und != NULL) {
            und[k] = n_und;
        }
        res.plant_ok = rigid_cycle(cfg, p_true, q_d, qd_d, qdd_d, q, qd, qc, qdc);
    }
    res.iso0 = out.joint[0].isolation;
    for (int i = 0; i < THMB_NJ; i++) {
        res.iso[i] = out.joint[i].isolation;
    }
    return res;
}

/* robot_loop_mask() with joint 1's encoder stuck. */
static inline loop_result_t robot_loop(thmb_t *mon, const thmb_config_t *cfg, int stuck_from, int steps, thmb_input_t *rec)
{
    const loop_faults_t fl = {stuck_from, 1U, 0U, 0.0f};
    return robot_loop_faults(mon, cfg, &fl, steps, rec, NULL);
}

#endif /* THMB_ROBOT_LOOP_H */

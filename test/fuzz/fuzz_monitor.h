/*
 * fuzz_monitor.h - what the monitor harnesses share (test/fuzz/fuzz_step.c, fuzz_config.c, fuzz_rx.c,
 * fuzz_daemon.c): the nominal trajectory, the table of monitors initialised once per process, and the step
 * driver that checks the monitor's contract after every call.
 *
 * The table (fz_entry): FZ_NCFG configurations x FZ_NWARM warm states, each an initialised thmb_t that a harness
 * copies per input (thmb_init() costs about 10 ms under ASan + UBSan; the copy of a thmb_t 0.2 us):
 *   configurations  0 the paper's set-up (thmb_config_default: BOX, substitution on)   1 the same, substitution off
 *                   2 underdamped gains (Kd 10: zeta 0.25), BOX                          3 the same, substitution off
 *                   4 FIXED                                                             5 FIXED, substitution off
 *                   6 PAPER_L2                                                          7 PAPER_L2, substitution off
 *                   8 underdamped, PAPER_L2                                             9 persistence 2-of-3, window 10,
 *                                                                                         budget 1000
 *                  10 persistence 3-of-32, window 10000, budget 1                      11 dt 2 ms, dp 0
 *                  12 a payload box (host/scenarios/payload-grasp.toml's arm box, +-20 % of p_est, dp 0; an
 *                     unknown payload of 0 .. 1 kg whose centre of mass lies within +-2 cm of the wrist centre;
 *                     2.5 kg with that centre-of-mass box is refused: eps 0.91 at q = [0, 1.5, -1.5])
 *   warm states     0 fresh from thmb_init()          1 after 150 nominal steps (mid-window)
 *                   2 after 199 nominal steps (the 200-step window closes on the next one)
 *                   3 after 100 nominal steps, an encoder bias (0.02 rad) on joint 1 until it is isolated
 *                     (at most 300 steps)
 *                   4 the same with a tachometer bias (0.5 rad/s) on joint 2 (joint 1 when THMB_NJ is 1)
 * Entry index = configuration + FZ_NCFG * warm state; an input selects one with a byte (sel % FZ_ENTRIES), so
 * sel < FZ_NCFG is a fresh monitor.
 *
 * Step records (fz_run_steps; little-endian; a short input reads as zeros):
 *   u8  ctl               bits 0-1: cycle +1 / +1 / repeat / gap (u8 follows: +2..+257);
 *                         bit 2: raw desired (3 x THMB_NJ f32 follow) else the nominal trajectory;
 *                         bit 3: raw sensors (2 x THMB_NJ f32 follow) else nominal + perturbation (2 x THMB_NJ u8);
 *                         bit 4: an invalid-flag byte follows (bit i clears enc_valid[i], bit 3+i tach_valid[i],
 *                         joints 1-3);
 *                         bit 5: thmb_note_cost() with a u32 cost; bit 6: thmb_reset() before the step;
 *                         bit 7: thmb_forcing_bound() at the raw/nominal state of this step
 *   A harness may ask for box changes (fz_run_t.at[]): before step at[i] a box record is read and thmb_update_box()
 *   called (fz_box_update(); it costs about 120k cycles on the M4, so only some inputs do it):
 *   u8  hold              hold_steps (0..255)
 *   u8  mods              bits 0-1: number of modifications (0..3); bit 4: through thmb_update_payload() (the
 *                         arm box of the monitor's configuration, only the mass interval from the spec);
 *                         bits 2-3: the spec they start from: 0 the box in
 *                         use, 1 the zero box (dp, dp_rel, payload 0), 2 a grasp (the box in use, payload
 *                         0.5 .. 1 kg), 3 the box in use widened to dp_rel 0.5 with 0 .. 5 kg (refused on most)
 *   mods x { u8 field; u8 kind; [f32 raw if kind % 8 == 0] }  field % 20: dp[0..8], dp_rel[9..17], payload_min_kg,
 *                         payload_max_kg; kind as fz_override()
 *
 * Properties (thmb.h is the contract), checked by fz_run_steps():
 *   P2  thmb_step() on an initialised monitor returns THMB_OK, THMB_ERR_CYCLE_REPEAT or THMB_ERR_DESIRED only.
 *   P3  every float of thmb_output_t is finite after every call, whatever the status; q_unc, qd_unc, u >= 0;
 *       ratio >= 0; lo <= hi.
 *   P4  enum-valued fields are in range (sample < THMB_SAMPLE_REASONS, isolation <= THMB_ISO_ESCALATED).
 *   P5  a sample that the caller flagged invalid, or that is NaN/Inf, is reported so (INVALID / NONFINITE,
 *       or ISOLATED when its sensor is already isolated); a finite valid sample is never reported INVALID or
 *       NONFINITE; a finite sample beyond the joint limit is reported RANGE (or ISOLATED).
 *   P6  a rejected channel (INVALID, NONFINITE, RANGE) is not checked, has no exceeded test bit and does not
 *       become faulty in that step: an invalid sample never produces a new isolation.
 *   P7  a step in which every sample is rejected raises no THMB_FLAG_NEW_FAULT, unless a joint went ESCALATED in it
 *       (the PENDING time limit runs on cycles, not on samples).
 *   P8  latched faults stay latched until thmb_reset(); THMB_FLAG_FAULT_LATCHED == (some channel faulty).
 *   P9  counters add up: diag.steps + diag.cycle_repeats + diag.desired_rejected grow by the number of
 *       thmb_step() calls; diag.rejected[r] grows by the number of channels reported with reason r in the
 *       accepted (THMB_OK) steps; diag.wide_bounds and diag.model_fallbacks by the steps flagged WIDE_BOUND and
 *       MODEL_FALLBACK.
 *   P10 thmb_note_cost() flags an overrun exactly when budget_cycles > 0 and cost > budget_cycles.
 *   P11 thmb_forcing_bound() at a fuzzed state: on THMB_OK every X and u is finite and u >= 0.
 *   U1  thmb_update_box() returns THMB_OK, THMB_ERR_CFG_NONFINITE, THMB_ERR_CFG_PARAM_RANGE or THMB_ERR_CFG_PAYLOAD;
 *       its report says the same status, THMB_WHY_NONE on THMB_OK, else a reason and the key of a box field.
 *   U2  a refused change leaves the monitor bit for bit as it was (it goes on with the old box); a spec that breaks
 *       a plain rule (NaN/Inf, dp < 0, dp_rel outside [0, THMB_DP_REL_MAX], payload mass outside [0,
 *       THMB_PAYLOAD_MAX_KG] or min > max) is always refused.
 *   U3  an accepted change counts one diag.box_updates; the next hold_steps accepted steps are flagged BOX_UNION,
 *       the ones after them not (a change during a change starts anew); every later step keeps P2-P11.
 *   P12 fault-free traffic raises no fault (fz_run_t.clean): on a table monitor that saw no fault, continued at its
 *       next cycle, steps that only follow the nominal trajectory (cycle +1, encoder within +-1/2 LSB, tachometer
 *       within its noise bound, no raw values, no invalid flag; thmb_reset(), thmb_note_cost(),
 *       thmb_forcing_bound() allowed) and box changes
 *       whose payload interval holds 0 (the true parameters, p_est, stay in the box) never set THMB_FLAG_NEW_FAULT.
 *
 * A harness defines FZ_HARNESS (its name, for the messages) before including this file.
 */
#ifndef THMB_FUZZ_MONITOR_H
#define THMB_FUZZ_MONITOR_H

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_reader.h"
#include "thmb.h"

#define FZ_CHECK(cond) CHECK_PROPERTY(FZ_HARNESS, cond)

#define FZ_NCFG 13U
#define FZ_NWARM 5U
#define FZ_ENTRIES (FZ_NCFG * FZ_NWARM)

/* ---- the nominal trajectory: q_d = a_j sin(w_j t) ------------------------------------------------------ */

static inline float fz_amp(int j)
{
    static const float a[3] = {0.6f, 0.4f, 0.5f};
    return a[j % 3];
}

static inline float fz_omega(int j)
{
    static const float w[3] = {3.1f, 4.2f, 2.3f};
    return w[j % 3];
}

/* Desired values of trajectory step k (t = k dt) into *in; sensors exact and valid. */
static inline void fz_nominal(uint32_t k, float dt, thmb_input_t *in)
{
    const float t = (float)k * dt;
    for (int j = 0; j < THMB_NJ; j++) {
        const float a = fz_amp(j);
        const float w = fz_omega(j);
        const float s = sinf(w * t);
        const float c = cosf(w * t);
        in->q_des[j] = a * s;
        in->qd_des[j] = a * w * c;
        in->qdd_des[j] = -a * w * w * s;
        in->q_enc[j] = in->q_des[j];
        in->qd_tach[j] = in->qd_des[j];
        in->enc_valid[j] = true;
        in->tach_valid[j] = true;
    }
}

/* ---- the table ------------------------------------------------------------------------------------------- */

typedef struct {
    thmb_t mon;               /* initialised (and warmed up) monitor: copy it, never step it */
    thmb_config_t cfg;        /* its configuration */
    uint32_t next_cycle;      /* the cycle that continues it without a gap (0 for a fresh monitor) */
    uint32_t k0;              /* trajectory steps already run (the next step is k0) */
    bool fault[THMB_NJ][2];   /* latched faults after the warm-up (encoder, tachometer) */
    uint8_t isolation[THMB_NJ];
    bool init_ok;             /* thmb_init() took the configuration (every table entry must) */
} fz_entry_t;

static inline void fz_config(unsigned idx, thmb_config_t *c)
{
    thmb_config_default(c);
    const unsigned base = idx & ~1U; /* 0..7: pairs differing in substitution */
    if (idx < 8U) {
        c->substitution = (idx & 1U) == 0U;
    }
    for (int j = 0; j < THMB_NJ; j++) {
        if ((base == 2U) || (idx == 8U)) {
            c->kd[j] = 10.0f; /* Kp 400, Kd 10: zeta 0.25 (host/scenarios/underdamped.toml) */
        }
    }
    if ((base == 4U)) {
        c->mode = (uint8_t)THMB_BOUND_FIXED;
    } else if ((base == 6U) || (idx == 8U)) {
        c->mode = (uint8_t)THMB_BOUND_PAPER_L2;
    } else {
        /* BOX */
    }
    if (idx == 9U) {
        c->persist_k = 2U;
        c->persist_n = 3U;
        c->window_steps = (uint16_t)THMB_WINDOW_MIN;
        c->budget_cycles = 1000U;
    } else if (idx == 10U) {
        c->persist_k = 3U;
        c->persist_n = (uint8_t)THMB_PERSIST_MAX;
        c->window_steps = (uint16_t)THMB_WINDOW_MAX;
        c->budget_cycles = 1U;
    } else if (idx == 11U) {
        c->dt_s = 2.0e-3f;
        for (int p = 0; p < THMB_NP; p++) {
            c->dp[p] = 0.0f;
        }
    } else if (idx == 12U) {
#if THMB_NJ == 3
        thmb_config_set_uncertainty(c, 0.2f, 1.0f);
        for (int m = 0; m < 3; m++) {
            c->payload_com[m] = 0.02f;
        }
#else
        /* another robot (make ROBOT=<name> test-fuzz-replay-robot): its own relative box and a 0.5 kg payload at a
         * point, which the shipped six-joint arms accept (ur5's box admits no centre-of-mass box, docs/robots.md) */
        thmb_config_set_uncertainty(c, c->dp_rel[0], 0.5f);
#endif
    } else {
        /* as above */
    }
}

/* Runs `n` steps of the nominal trajectory on e, the joint `fj` encoder (sensor 0) or tachometer (sensor 1)
 * biased from step `from` on (sensor < 0: no fault), and stops early once that sensor is isolated. */
static inline void fz_warm(fz_entry_t *e, uint32_t n, int fj, int sensor, uint32_t from)
{
    thmb_input_t in;
    thmb_output_t out;
    memset(&in, 0, sizeof in);
    memset(&out, 0, sizeof out);
    for (uint32_t s = 0U; s < n; s++) {
        fz_nominal(e->k0, e->cfg.dt_s, &in);
        in.cycle = e->next_cycle;
        if ((sensor == 0) && (s >= from)) {
            in.q_enc[fj] += 0.02f;
        } else if ((sensor == 1) && (s >= from)) {
            in.qd_tach[fj] += 0.5f;
        } else {
            /* healthy */
        }
        FZ_CHECK(thmb_step(&e->mon, &in, &out) == THMB_OK);
        e->next_cycle++;
        e->k0++;
        for (int j = 0; j < THMB_NJ; j++) {
            e->fault[j][0] = out.joint[j].enc.fault;
            e->fault[j][1] = out.joint[j].tach.fault;
            e->isolation[j] = out.joint[j].isolation;
        }
        if ((sensor >= 0) && e->fault[fj][sensor]) {
            break;
        }
    }
}

/* Entry sel % FZ_ENTRIES of the table; the whole table is built on the first call (once per process). */
static inline const fz_entry_t *fz_entry(unsigned sel)
{
    static fz_entry_t table[FZ_ENTRIES];
    static bool built = false;
    if (!built) {
        for (unsigned w = 0U; w < FZ_NWARM; w++) {
            for (unsigned c = 0U; c < FZ_NCFG; c++) {
                fz_entry_t *e = &table[c + (FZ_NCFG * w)];
                memset(e, 0, sizeof *e);
                fz_config(c, &e->cfg);
                e->init_ok = thmb_init(&e->mon, &e->cfg) == THMB_OK;
                FZ_CHECK(e->init_ok);
                switch (w) {
                case 1U: fz_warm(e, 150U, 0, -1, 0U); break;
                case 2U: fz_warm(e, 199U, 0, -1, 0U); break;
                case 3U: fz_warm(e, 400U, 0, 0, 100U); break;
                case 4U: fz_warm(e, 400U, (THMB_NJ > 1) ? 1 : 0, 1, 100U); break;
                default: break;
                }
            }
        }
        built = true;
    }
    return &table[sel % FZ_ENTRIES];
}

/* ---- configurations ---------------------------------------------------------------------------------------- */

static inline bool fz_is_cfg_error(thmb_status_t st)
{
    return (st >= THMB_ERR_CFG_NONFINITE) && (st <= THMB_ERR_CFG_PAYLOAD); /* 10..23: thmb_status.h */
}

/* A configuration that breaks one of thmb.h's plain rules (no judgement of magnitudes that thmb_init() makes
 * from the model): a NaN/Inf float, dt_s outside its range, a gain or a limit <= 0, an unknown mode, a bad
 * persistence, a window outside its range. thmb_init() must never take one. The floats of thmb_config_t are
 * the ones before budget_cycles (fuzz_config.c checks that). */
static inline bool fz_plainly_bad(const thmb_config_t *c)
{
    bool bad = false;
    const float *f = &c->dt_s;
    for (size_t k = 0U; k < offsetof(thmb_config_t, budget_cycles) / sizeof(float); k++) {
        bad = bad || !isfinite(f[k]);
    }
    bad = bad || !((c->dt_s >= THMB_DT_MIN_S) && (c->dt_s <= THMB_DT_MAX_S));
    for (int j = 0; j < THMB_NJ; j++) {
        bad = bad || !(c->kp[j] > 0.0f) || !(c->kd[j] > 0.0f);
        bad = bad || !(c->q_limit[j] > 0.0f) || !(c->qd_limit[j] > 0.0f) || !(c->qdd_limit[j] > 0.0f);
    }
    bad = bad || (c->mode > (uint8_t)THMB_BOUND_FIXED);
    bad = bad || (c->persist_k < 1U) || (c->persist_k > c->persist_n) || (c->persist_n > THMB_PERSIST_MAX);
    bad = bad || (c->window_steps < THMB_WINDOW_MIN) || (c->window_steps > THMB_WINDOW_MAX);
    for (int p = 0; p < THMB_NP; p++) {
        bad = bad || !(c->dp[p] >= 0.0f) || !(c->dp_rel[p] >= 0.0f) || !(c->dp_rel[p] <= THMB_DP_REL_MAX);
    }
    bad = bad || !(c->payload_min_kg >= 0.0f) || !(c->payload_max_kg >= c->payload_min_kg) ||
          !(c->payload_max_kg <= THMB_PAYLOAD_MAX_KG);
    for (int m = 0; m < 3; m++) {
        bad = bad || !(fabsf(c->payload_point[m]) <= THMB_PAYLOAD_DIST_MAX) || !(c->payload_com[m] >= 0.0f) ||
              !(c->payload_com[m] <= THMB_PAYLOAD_DIST_MAX);
    }
    return bad;
}

/* A fuzzed change of one float (fuzz_config's overrides, fz_box_update()'s modifications); kind % 8: 0 raw f32 (read
 * from r), 1 x(1 + k/256), 2 x 2^(k-8), 3 zero, 4 negated, 5 NaN, 6 +Inf, 7 k/16 (0.0625 .. 1.9375: a plausible
 * relative width, mass or distance for a field that is 0 by default), or the smallest subnormal when k is 0
 * (k = kind / 8). */
static inline void fz_override(reader_t *r, float *f, uint8_t kind)
{
    const unsigned k = kind / 8U;
    switch (kind % 8U) {
    case 0U: *f = rd_f32(r); break;
    case 1U: *f *= 1.0f + (float)k / 256.0f; break;
    case 2U: *f *= ldexpf(1.0f, (int)k - 8); break;
    case 3U: *f = 0.0f; break;
    case 4U: *f = -*f; break;
    case 5U: *f = NAN; break;
    case 6U: *f = INFINITY; break;
    default: *f = (k == 0U) ? 1.4e-45f : (float)k / 16.0f; break;
    }
}

/* ---- the step driver ------------------------------------------------------------------------------------- */

/* Floats are checked after every call; the other fields only after THMB_OK (a refused input may leave them). */
static inline void fz_check_channel(const thmb_channel_out_t *c, bool ok)
{
    FZ_CHECK(isfinite(c->residual));
    FZ_CHECK(isfinite(c->lo));
    FZ_CHECK(isfinite(c->hi));
    FZ_CHECK(isfinite(c->ratio));
    FZ_CHECK(c->ratio >= 0.0f);
    if (ok) {
        FZ_CHECK(c->sample < (uint8_t)THMB_SAMPLE_REASONS);
        if (c->checked) {
            FZ_CHECK(c->lo <= c->hi);
        }
    }
}

/* P3, P4 on a whole output. */
static inline void fz_check_output(const thmb_output_t *o, bool ok)
{
    for (int j = 0; j < THMB_NJ; j++) {
        const thmb_joint_out_t *jo = &o->joint[j];
        fz_check_channel(&jo->enc, ok);
        fz_check_channel(&jo->tach, ok);
        FZ_CHECK(isfinite(jo->q_valid));
        FZ_CHECK(isfinite(jo->qd_valid));
        FZ_CHECK(isfinite(jo->q_unc) && (jo->q_unc >= 0.0f));
        FZ_CHECK(isfinite(jo->qd_unc) && (jo->qd_unc >= 0.0f));
        FZ_CHECK(isfinite(jo->u) && (jo->u >= 0.0f));
        FZ_CHECK(isfinite(jo->f_bound));
        FZ_CHECK(isfinite(jo->jerk));
        if (ok) {
            FZ_CHECK(jo->isolation <= (uint8_t)THMB_ISO_ESCALATED);
            FZ_CHECK((jo->f_bound >= 0.0f) && (jo->jerk >= 0.0f));
        }
    }
}

static inline bool fz_rejected(uint8_t sample)
{
    return (sample == (uint8_t)THMB_SAMPLE_INVALID) || (sample == (uint8_t)THMB_SAMPLE_NONFINITE) ||
           (sample == (uint8_t)THMB_SAMPLE_RANGE);
}

/* P5 for one channel: what the monitor must report for the sample we gave it. */
static inline void fz_check_reason(uint8_t sample, bool valid, float value, float limit)
{
    if (sample == (uint8_t)THMB_SAMPLE_ISOLATED) {
        return; /* an isolated sensor's sample is ignored whatever it is */
    }
    if (!valid) {
        FZ_CHECK(sample == (uint8_t)THMB_SAMPLE_INVALID);
    } else if (!isfinite(value)) {
        FZ_CHECK(sample == (uint8_t)THMB_SAMPLE_NONFINITE);
    } else {
        FZ_CHECK(sample != (uint8_t)THMB_SAMPLE_INVALID);
        FZ_CHECK(sample != (uint8_t)THMB_SAMPLE_NONFINITE);
        if (fabsf(value) > limit * 1.000001f) {
            FZ_CHECK(sample == (uint8_t)THMB_SAMPLE_RANGE);
        }
    }
}

static inline float fz_perturb(uint8_t b, float scale)
{
    /* b in 0..255 -> (b - 128) / 32 * scale: up to +-4 scales, zero at 128 */
    return ((float)b - 128.0f) * (scale / 32.0f);
}

/* P5-P8 of one accepted step; fault_prev[j][s] (encoder, tachometer) is updated; iso_prev: each joint's isolation
 * before the step. */
static inline void fz_check_accepted(const thmb_config_t *cfg, const thmb_input_t *in, const thmb_output_t *out,
                                     bool fault_prev[][2], const uint8_t iso_prev[THMB_NJ],
                                     uint32_t reported[THMB_SAMPLE_REASONS])
{
    bool all_rejected = true;
    bool escalated = false;
    bool any_fault = false;
    bool new_fault = false;
    FZ_CHECK(out->cycle == in->cycle);
    for (int j = 0; j < THMB_NJ; j++) {
        const thmb_channel_out_t *ch[2] = {&out->joint[j].enc, &out->joint[j].tach};
        escalated = escalated || ((out->joint[j].isolation == (uint8_t)THMB_ISO_ESCALATED) &&
                                  (iso_prev[j] != (uint8_t)THMB_ISO_ESCALATED));
        const bool valid[2] = {in->enc_valid[j], in->tach_valid[j]};
        const float value[2] = {in->q_enc[j], in->qd_tach[j]};
        const float limit[2] = {cfg->q_limit[j], cfg->qd_limit[j]};
        for (int s = 0; s < 2; s++) {
            fz_check_reason(ch[s]->sample, valid[s], value[s], limit[s]); /* P5 */
            reported[ch[s]->sample]++;
            if (fz_rejected(ch[s]->sample)) {
                FZ_CHECK(!ch[s]->checked); /* P6 */
                FZ_CHECK(ch[s]->tests == 0U);
                FZ_CHECK(!(ch[s]->fault && !fault_prev[j][s]));
            } else {
                all_rejected = all_rejected && (ch[s]->sample == (uint8_t)THMB_SAMPLE_ISOLATED);
            }
            if (fault_prev[j][s]) {
                FZ_CHECK(ch[s]->fault); /* P8: latched */
            }
            new_fault = new_fault || (ch[s]->fault && !fault_prev[j][s]);
            any_fault = any_fault || ch[s]->fault;
            fault_prev[j][s] = ch[s]->fault;
        }
    }
    if (all_rejected && !escalated) {
        FZ_CHECK((out->flags & THMB_FLAG_NEW_FAULT) == 0U); /* P7 */
    }
    if (new_fault) {
        FZ_CHECK((out->flags & THMB_FLAG_NEW_FAULT) != 0U);
    }
    FZ_CHECK(((out->flags & THMB_FLAG_FAULT_LATCHED) != 0U) == any_fault); /* P8 */
}

/* Reads one step record's inputs (layout above) into *in for trajectory step k. Returns true when the step is
 * fault-free traffic (P12): nominal values, the encoder within +-1/2 LSB and the tachometer within its noise bound
 * (perturbation bytes 128 +- 15 and 128 +- 31: inside the bounds whatever the rounding), every sample valid. */
static inline bool fz_read_step(reader_t *r, uint8_t ctl, uint32_t k, const thmb_config_t *cfg, thmb_input_t *in)
{
    bool clean = (ctl & (4U | 8U | 16U)) == 0U;
    fz_nominal(k, cfg->dt_s, in);
    if ((ctl & 4U) != 0U) {
        for (int j = 0; j < THMB_NJ; j++) {
            in->q_des[j] = rd_f32(r);
            in->qd_des[j] = rd_f32(r);
            in->qdd_des[j] = rd_f32(r);
        }
    }
    if ((ctl & 8U) != 0U) {
        for (int j = 0; j < THMB_NJ; j++) {
            in->q_enc[j] = rd_f32(r);
            in->qd_tach[j] = rd_f32(r);
        }
    } else {
        for (int j = 0; j < THMB_NJ; j++) {
            const uint8_t be = rd_u8(r);
            const uint8_t bt = rd_u8(r);
            in->q_enc[j] = in->q_des[j] + fz_perturb(be, cfg->enc_res_rad[j]);
            in->qd_tach[j] = in->qd_des[j] + fz_perturb(bt, cfg->tach_noise[j]);
            clean = clean && (abs((int)be - 128) <= 15) && (abs((int)bt - 128) <= 31);
        }
    }
    const uint8_t inv = ((ctl & 16U) != 0U) ? rd_u8(r) : 0U;
    for (int j = 0; j < THMB_NJ; j++) {
        const unsigned jj = (unsigned)(j % 3);
        in->enc_valid[j] = (inv & (1U << jj)) == 0U;
        in->tach_valid[j] = (inv & (8U << jj)) == 0U;
    }
    return clean;
}

/* P10, P11 after a step. */
static inline void fz_cost_and_bound(thmb_t *mon, const thmb_config_t *cfg, reader_t *r, uint8_t ctl,
                                     thmb_status_t st, const thmb_input_t *in, thmb_output_t *out)
{
    if ((ctl & 32U) != 0U) { /* P10 */
        const uint32_t cost = rd_u32(r);
        const uint32_t flags_before = out->flags;
        FZ_CHECK(thmb_note_cost(mon, cost, out) == THMB_OK);
        const bool over = (cfg->budget_cycles > 0U) && (cost > cfg->budget_cycles);
        if (st == THMB_OK) {
            FZ_CHECK(((out->flags & THMB_FLAG_OVERRUN) != 0U) == (over || ((flags_before & THMB_FLAG_OVERRUN) != 0U)));
        }
        fz_check_output(out, st == THMB_OK);
    }
    if ((ctl & 128U) != 0U) { /* P11 */
        float X[THMB_NJ][THMB_NP];
        float u[THMB_NJ];
        const thmb_status_t fs = thmb_forcing_bound(cfg, in->q_enc, in->qd_tach, in->qdd_des, X, u);
        if (fs == THMB_OK) {
            for (int i = 0; i < THMB_NJ; i++) {
                FZ_CHECK(isfinite(u[i]) && (u[i] >= 0.0f));
                for (int j = 0; j < THMB_NP; j++) {
                    FZ_CHECK(isfinite(X[i][j]));
                }
            }
        }
    }
}

/* ---- box changes (thmb_update_box) ------------------------------------------------------------------------- */

#define FZ_MAX_UPDATES 2

/* What fz_run_steps() does besides the step records: box changes before steps at[0..n_at-1], and whether the
 * traffic starts fault-free (P12; a harness sets it only where it knows the monitor saw no fault). */
typedef struct {
    int n_at;
    int at[FZ_MAX_UPDATES];
    bool clean;
} fz_run_t;

/* The box spec of the monitor's configuration. */
static inline void fz_spec_of(const thmb_config_t *c, thmb_box_spec_t *sp)
{
    for (int p = 0; p < THMB_NP; p++) {
        sp->dp[p] = c->dp[p];
        sp->dp_rel[p] = c->dp_rel[p];
    }
    sp->payload_min_kg = c->payload_min_kg;
    sp->payload_max_kg = c->payload_max_kg;
}

static inline bool fz_spec_plainly_bad(const thmb_box_spec_t *sp)
{
    bool bad = !isfinite(sp->payload_min_kg) || !isfinite(sp->payload_max_kg) || !(sp->payload_min_kg >= 0.0f) ||
               !(sp->payload_max_kg >= sp->payload_min_kg) || !(sp->payload_max_kg <= THMB_PAYLOAD_MAX_KG);
    for (int p = 0; p < THMB_NP; p++) {
        bad = bad || !isfinite(sp->dp[p]) || !isfinite(sp->dp_rel[p]) || !(sp->dp[p] >= 0.0f) ||
              !(sp->dp_rel[p] >= 0.0f) || !(sp->dp_rel[p] <= THMB_DP_REL_MAX);
    }
    return bad;
}

/* Reads a box record (layout above), calls thmb_update_box() on *mon whose box in use is *cur, checks U1-U2 and, on
 * THMB_OK, updates *cur. Returns the status; *hold gets hold_steps. */
static inline thmb_status_t fz_box_update(thmb_t *mon, thmb_box_spec_t *cur, reader_t *r, uint16_t *hold)
{
    static thmb_t before; /* static: a thmb_t is about 1.9 kB */
    thmb_box_spec_t sp = *cur;
    *hold = rd_u8(r);
    const uint8_t mods = rd_u8(r);
    switch ((mods >> 2) & 3U) {
    case 1U:
        memset(&sp, 0, sizeof sp);
        break;
    case 2U:
        sp.payload_min_kg = 0.5f;
        sp.payload_max_kg = 1.0f;
        break;
    case 3U:
        for (int p = 0; p < THMB_NP; p++) {
            sp.dp_rel[p] = 0.5f;
        }
        sp.payload_min_kg = 0.0f;
        sp.payload_max_kg = 5.0f;
        break;
    default: break;
    }
    for (unsigned m = 0U; m < (mods & 3U); m++) {
        const unsigned field = rd_u8(r) % (2U * THMB_NP + 2U);
        float *f = (field < THMB_NP) ? &sp.dp[field]
                 : (field < 2U * THMB_NP) ? &sp.dp_rel[field - THMB_NP]
                 : (field == 2U * THMB_NP) ? &sp.payload_min_kg : &sp.payload_max_kg;
        fz_override(r, f, rd_u8(r));
    }
    thmb_diag_t d0;
    thmb_diag_t d1;
    thmb_cfg_report_t rep;
    FZ_CHECK(thmb_get_diag(mon, &d0) == THMB_OK);
    memcpy(&before, mon, sizeof before);
    memset(&rep, 0xA5, sizeof rep);
    const bool payload_only = (mods & 16U) != 0U;
    if (payload_only) { /* thmb_update_payload() keeps the arm box of the monitor's configuration */
        memcpy(sp.dp, cur->dp, sizeof sp.dp);
        memcpy(sp.dp_rel, cur->dp_rel, sizeof sp.dp_rel);
    }
    const thmb_status_t st = payload_only ? thmb_update_payload(mon, sp.payload_min_kg, sp.payload_max_kg, *hold, &rep)
                                          : thmb_update_box(mon, &sp, *hold, &rep);
    FZ_CHECK((st == THMB_OK) || (st == THMB_ERR_CFG_NONFINITE) || (st == THMB_ERR_CFG_PARAM_RANGE) ||
             (st == THMB_ERR_CFG_PAYLOAD)); /* U1 */
    FZ_CHECK(rep.status == (int32_t)st);
    FZ_CHECK(thmb_get_diag(mon, &d1) == THMB_OK);
    if (st == THMB_OK) {
        FZ_CHECK(rep.reason == (uint8_t)THMB_WHY_NONE);
        FZ_CHECK(!fz_spec_plainly_bad(&sp)); /* U2 */
        FZ_CHECK(d1.box_updates == d0.box_updates + 1U); /* U3 */
        *cur = sp;
    } else {
        FZ_CHECK((rep.reason == (uint8_t)THMB_WHY_VALUE) || (rep.reason == (uint8_t)THMB_WHY_EPS));
        FZ_CHECK((rep.key != NULL) && ((strcmp(rep.key, "dp") == 0) || (strcmp(rep.key, "dp_rel") == 0) ||
                                       (strncmp(rep.key, "payload_", 8U) == 0)));
        if (rep.reason == (uint8_t)THMB_WHY_EPS) {
            FZ_CHECK(st == THMB_ERR_CFG_PARAM_RANGE);
            FZ_CHECK((rep.joint >= 0) && (rep.joint < THMB_NJ) && (rep.param >= -1) && (rep.param <= THMB_NPX));
            FZ_CHECK((rep.param == -1) || (rep.value >= rep.limit)); /* -1: the union's M not provably SPD */
        }
        FZ_CHECK(memcmp(&before, mon, sizeof before) == 0); /* U2: unchanged, the old box in use */
    }
    if (getenv("FUZZ_VERBOSE") != NULL) {
        fprintf(stderr, "%s: %s(hold %u, payload %g .. %g kg): %s\n", FZ_HARNESS,
                payload_only ? "thmb_update_payload" : "thmb_update_box", (unsigned)*hold,
                (double)sp.payload_min_kg, (double)sp.payload_max_kg, thmb_status_name((int)st));
    }
    return st;
}

/*
 * Runs step records from r (at most max_steps, until the input ends) on an initialised monitor whose last step
 * had cycle `cycle` (so +1 continues it), from trajectory step k0, with the latched faults fault_prev and the
 * isolations iso0 (NULL: all NONE), and the box changes of *opt (NULL: none); checks P2-P12 and U1-U3 after every
 * call.
 */
static inline void fz_run_steps(thmb_t *mon, const thmb_config_t *cfg, reader_t *r, uint32_t cycle, uint32_t k0,
                                bool fault_prev[][2], const uint8_t *iso0, int max_steps, const fz_run_t *opt)
{
    uint8_t iso_prev[THMB_NJ];
    for (int j = 0; j < THMB_NJ; j++) {
        iso_prev[j] = (iso0 != NULL) ? iso0[j] : (uint8_t)THMB_ISO_NONE;
    }
    const fz_run_t none = {0, {0, 0}, false};
    const fz_run_t *o = (opt != NULL) ? opt : &none;
    bool clean = o->clean;
    thmb_box_spec_t box;
    fz_spec_of(cfg, &box);
    int n_upd = 0;
    uint32_t union_left = 0U; /* U3: accepted steps still to be flagged BOX_UNION */
    uint32_t wide = 0U;
    uint32_t fallback = 0U;
    thmb_diag_t d0;
    FZ_CHECK(thmb_get_diag(mon, &d0) == THMB_OK);
    uint32_t calls = 0U;
    uint32_t reported[THMB_SAMPLE_REASONS] = {0U};
    thmb_input_t in;
    thmb_output_t out;
    memset(&in, 0, sizeof in);

    for (int step = 0; (step < max_steps) && (r->n > 0U); step++) {
        for (int u = 0; u < o->n_at; u++) {
            uint16_t hold = 0U;
            if ((o->at[u] == step) && (fz_box_update(mon, &box, r, &hold) == THMB_OK)) {
                n_upd++;
                union_left = hold;
                clean = clean && (box.payload_min_kg == 0.0f);
            }
        }
        const uint8_t ctl = rd_u8(r);
        switch (ctl & 3U) {
        case 2U: break; /* repeat */
        case 3U: cycle += 2U + (uint32_t)rd_u8(r); break;
        default: cycle += 1U; break;
        }
        clean = fz_read_step(r, ctl, k0 + (uint32_t)step, cfg, &in) && clean && ((ctl & 2U) == 0U);
        in.cycle = cycle;
        if ((ctl & 64U) != 0U) {
            FZ_CHECK(thmb_reset(mon) == THMB_OK);
            memset(fault_prev, 0, sizeof(bool) * 2U * (size_t)THMB_NJ);
            memset(iso_prev, 0, sizeof iso_prev); /* THMB_ISO_NONE */
        }
        /* Garbage in: an accepted step must write every field it reports (UBSan traps a bool left at 0xA5);
         * a refused one must leave finite floats (0xA5A5A5A5 is a finite float, so NaN garbage is used). */
        memset(&out, 0xA5, sizeof out);
        for (int j = 0; j < THMB_NJ; j++) {
            out.joint[j].q_valid = NAN;
            out.joint[j].enc.lo = NAN;
            out.joint[j].tach.hi = NAN;
        }
        const thmb_status_t st = thmb_step(mon, &in, &out);
        calls++;
        FZ_CHECK((st == THMB_OK) || (st == THMB_ERR_CYCLE_REPEAT) || (st == THMB_ERR_DESIRED)); /* P2 */
        fz_check_output(&out, st == THMB_OK);                                                    /* P3, P4 */
        if (st == THMB_OK) {
            fz_check_accepted(cfg, &in, &out, fault_prev, iso_prev, reported);
            for (int j = 0; j < THMB_NJ; j++) {
                iso_prev[j] = out.joint[j].isolation;
            }
            FZ_CHECK(((out.flags & THMB_FLAG_BOX_UNION) != 0U) == (union_left > 0U)); /* U3 */
            union_left -= (union_left > 0U) ? 1U : 0U;
            wide += ((out.flags & THMB_FLAG_WIDE_BOUND) != 0U) ? 1U : 0U;
            fallback += ((out.flags & THMB_FLAG_MODEL_FALLBACK) != 0U) ? 1U : 0U;
            if (clean && ((out.flags & THMB_FLAG_NEW_FAULT) != 0U)) { /* P12 */
                fprintf(stderr, "%s: a fault on fault-free traffic at step %d (cycle %u)\n", FZ_HARNESS, step,
                        (unsigned)in.cycle);
                FZ_CHECK(!clean || ((out.flags & THMB_FLAG_NEW_FAULT) == 0U));
            }
        }
        fz_cost_and_bound(mon, cfg, r, ctl, st, &in, &out);
    }

    thmb_diag_t d1; /* P9 */
    FZ_CHECK(thmb_get_diag(mon, &d1) == THMB_OK);
    FZ_CHECK((d1.steps - d0.steps) + (d1.cycle_repeats - d0.cycle_repeats) + (d1.desired_rejected - d0.desired_rejected) ==
             calls);
    for (int k = 1; k < (int)THMB_SAMPLE_REASONS; k++) {
        FZ_CHECK(d1.rejected[k] - d0.rejected[k] == reported[k]);
    }
    FZ_CHECK((d1.wide_bounds - d0.wide_bounds == wide) && (d1.model_fallbacks - d0.model_fallbacks == fallback));
    FZ_CHECK(d1.box_updates - d0.box_updates == (uint32_t)n_upd);
    if (getenv("FUZZ_VERBOSE") != NULL) { /* how deep an input gets */
        fprintf(stderr, "%s: %u calls: %u accepted, %u repeats, %u desired rejected, %u detections, "
                "rejected samples %u/%u/%u/%u, %d box changes, %u wide bounds%s\n", FZ_HARNESS, (unsigned)calls, (unsigned)(d1.steps - d0.steps),
                (unsigned)(d1.cycle_repeats - d0.cycle_repeats), (unsigned)(d1.desired_rejected - d0.desired_rejected),
                (unsigned)(d1.detections - d0.detections), (unsigned)reported[1], (unsigned)reported[2],
                (unsigned)reported[3], (unsigned)reported[4], n_upd, (unsigned)wide, clean ? ", fault-free" : "");
    }
}

#endif

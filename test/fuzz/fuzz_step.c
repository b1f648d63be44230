/*
 * fuzz_step.c - libFuzzer harness (b): thmb_init() with a fuzzed configuration, then a fuzzed sequence of
 * thmb_step() inputs (and the occasional thmb_note_cost() / thmb_reset()), checking the monitor's contract
 * after every call. Built by `make fuzz` (clang -fsanitize=fuzzer,address,undefined) and replayed by
 * `make test-fuzz-replay` (replay_main.c, no libFuzzer). Any violated property calls abort().
 *
 * Properties (thmb.h is the contract):
 *   P1  thmb_init() returns THMB_OK or a THMB_ERR_CFG_* code; after an error thmb_step() refuses the monitor
 *       (THMB_ERR_NOT_INIT).
 *   P2  thmb_step() on an initialised monitor returns THMB_OK, THMB_ERR_CYCLE_REPEAT or THMB_ERR_DESIRED only.
 *   P3  every float of thmb_output_t is finite after every call, whatever the status; q_unc, qd_unc, u >= 0;
 *       ratio >= 0; lo <= hi.
 *   P4  enum-valued fields are in range (sample < THMB_SAMPLE_REASONS, isolation <= THMB_ISO_BOTH).
 *   P5  a sample that the caller flagged invalid, or that is NaN/Inf, is reported so (INVALID / NONFINITE,
 *       or ISOLATED when its sensor is already isolated); a finite valid sample is never reported INVALID or
 *       NONFINITE; a finite sample beyond the joint limit is reported RANGE (or ISOLATED).
 *   P6  a rejected channel (INVALID, NONFINITE, RANGE) is not checked, has no exceeded test bit and does not
 *       become faulty in that step: an invalid sample never produces a new isolation.
 *   P7  a step in which every sample is rejected raises no THMB_FLAG_NEW_FAULT.
 *   P8  latched faults stay latched until thmb_reset(); THMB_FLAG_FAULT_LATCHED == (some channel faulty).
 *   P9  counters add up: diag.steps + diag.cycle_repeats + diag.desired_rejected == number of thmb_step() calls
 *       on the initialised monitor; diag.rejected[r] grows by the number of channels reported with reason r
 *       in the accepted (THMB_OK) steps.
 *   P10 thmb_note_cost() flags an overrun exactly when budget_cycles > 0 and cost > budget_cycles.
 *   P11 thmb_forcing_bound() at a fuzzed state: on THMB_OK every X and u is finite and u >= 0.
 *
 * Input layout (all little-endian; a short input is padded with zeros, so every byte string is valid):
 *   u8  n_over            low 3 bits: number of configuration overrides (0..7); bit 3: substitution on;
 *                         bits 4-5: bound mode (0 BOX, 1 PAPER_L2, 2 FIXED, 3 raw byte below)
 *   n_over x { u8 field; u8 kind; [f32 raw if kind % 8 == 0] }  field indexes the 52 floats of the config,
 *                         kind % 8: 0 raw f32, 1 x(1 + k/256), 2 x 2^(k-8), 3 zero, 4 negated, 5 NaN, 6 +Inf,
 *                         7 the smallest subnormal (k = kind / 8)
 *   u8  ints              bits 0-1: persist_k/n choice; bits 2-3: window choice; bits 4-5: budget choice
 *   u32 cycle0            first cycle counter (exercises the 2^32 wrap)
 *   then per step (until the input ends):
 *   u8  ctl               bits 0-1: cycle +1 / +1 / repeat / gap (u8 follows: +2..+257);
 *                         bit 2: raw desired (9 f32 follow) else the nominal trajectory;
 *                         bit 3: raw sensors (6 f32 follow) else nominal + perturbation (6 u8 follow);
 *                         bit 4: an invalid-flag byte follows (bit i clears enc_valid[i], bit 3+i tach_valid[i]);
 *                         bit 5: thmb_note_cost() with a u32 cost; bit 6: thmb_reset() before the step;
 *                         bit 7: thmb_forcing_bound() at the raw/nominal state of this step
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_reader.h"
#include "thmb.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define CHECK(cond) CHECK_PROPERTY("fuzz_step", cond)

#define MAX_STEPS 2000 /* bounds the run time of one input */

/* Pointers to every float of the configuration, in struct order. */
static size_t config_floats(thmb_config_t *c, float **out)
{
    size_t n = 0U;
    out[n++] = &c->dt_s;
#define ADD_ARR(a)                                               \
    for (size_t i_ = 0U; i_ < sizeof(a) / sizeof((a)[0]); i_++) { \
        out[n++] = &(a)[i_];                                     \
    }
    ADD_ARR(c->kp)
    ADD_ARR(c->kd)
    ADD_ARR(c->p_est)
    ADD_ARR(c->dp)
    ADD_ARR(c->enc_res_rad)
    ADD_ARR(c->tach_noise)
    ADD_ARR(c->tau_margin)
    ADD_ARR(c->jerk_bound)
    ADD_ARR(c->q_limit)
    ADD_ARR(c->qd_limit)
    ADD_ARR(c->qdd_limit)
    ADD_ARR(c->fixed_pos)
    ADD_ARR(c->fixed_vel)
#undef ADD_ARR
    return n;
}

static bool is_cfg_error(thmb_status_t st)
{
    return (st >= THMB_ERR_CFG_NONFINITE) && (st <= THMB_ERR_CFG_LIMITS);
}

/* Floats are checked after every call; the other fields only after THMB_OK (a refused input may leave them). */
static void check_channel(const thmb_channel_out_t *c, bool ok)
{
    CHECK(isfinite(c->residual));
    CHECK(isfinite(c->lo));
    CHECK(isfinite(c->hi));
    CHECK(isfinite(c->ratio));
    CHECK(c->ratio >= 0.0f);
    if (ok) {
        CHECK(c->sample < (uint8_t)THMB_SAMPLE_REASONS);
        if (c->checked) {
            CHECK(c->lo <= c->hi);
        }
    }
}

static void check_output(const thmb_output_t *o, bool ok)
{
    for (int j = 0; j < THMB_NJ; j++) {
        const thmb_joint_out_t *jo = &o->joint[j];
        check_channel(&jo->enc, ok);
        check_channel(&jo->tach, ok);
        CHECK(isfinite(jo->q_valid));
        CHECK(isfinite(jo->qd_valid));
        CHECK(isfinite(jo->q_unc) && (jo->q_unc >= 0.0f));
        CHECK(isfinite(jo->qd_unc) && (jo->qd_unc >= 0.0f));
        CHECK(isfinite(jo->u) && (jo->u >= 0.0f));
        if (ok) {
            CHECK(jo->isolation <= (uint8_t)THMB_ISO_BOTH);
        }
    }
}

static bool rejected(uint8_t sample)
{
    return (sample == (uint8_t)THMB_SAMPLE_INVALID) || (sample == (uint8_t)THMB_SAMPLE_NONFINITE) ||
           (sample == (uint8_t)THMB_SAMPLE_RANGE);
}

/* P5 for one channel: what the monitor must report for the sample we gave it. */
static void check_reason(uint8_t sample, bool valid, float value, float limit)
{
    if (sample == (uint8_t)THMB_SAMPLE_ISOLATED) {
        return; /* an isolated sensor's sample is ignored whatever it is */
    }
    if (!valid) {
        CHECK(sample == (uint8_t)THMB_SAMPLE_INVALID);
    } else if (!isfinite(value)) {
        CHECK(sample == (uint8_t)THMB_SAMPLE_NONFINITE);
    } else {
        CHECK(sample != (uint8_t)THMB_SAMPLE_INVALID);
        CHECK(sample != (uint8_t)THMB_SAMPLE_NONFINITE);
        if (fabsf(value) > limit * 1.000001f) {
            CHECK(sample == (uint8_t)THMB_SAMPLE_RANGE);
        }
    }
}

static float perturb(uint8_t b, float scale)
{
    /* b in 0..255 -> (b - 128) / 32 * scale: up to +-4 scales, zero at 128 */
    return ((float)b - 128.0f) * (scale / 32.0f);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader_t r = {data, size};
    static thmb_t mon; /* static, as an application would hold it; re-zeroed per input */
    thmb_config_t cfg;
    float *fl[64];

    memset(&mon, 0, sizeof mon);
    thmb_config_default(&cfg);
    const size_t nfl = config_floats(&cfg, fl);
    CHECK(nfl == 52U);

    const uint8_t head = rd_u8(&r);
    const unsigned n_over = head & 7U;
    cfg.substitution = (head & 8U) != 0U;
    const unsigned mode_sel = (head >> 4) & 3U;
    for (unsigned k = 0U; k < n_over; k++) {
        float *f = fl[rd_u8(&r) % nfl];
        const uint8_t kind = rd_u8(&r);
        const float kk = (float)(kind / 8U);
        switch (kind % 8U) {
        case 0U: *f = rd_f32(&r); break;
        case 1U: *f *= 1.0f + kk / 256.0f; break;
        case 2U: *f *= ldexpf(1.0f, (int)(kind / 8U) - 8); break;
        case 3U: *f = 0.0f; break;
        case 4U: *f = -*f; break;
        case 5U: *f = NAN; break;
        case 6U: *f = INFINITY; break;
        default: *f = 1.4e-45f; break;
        }
    }
    const uint8_t ints = rd_u8(&r);
    static const uint8_t pk[4][2] = {{1U, 1U}, {2U, 3U}, {3U, 32U}, {0U, 40U}}; /* last: invalid */
    cfg.persist_k = pk[ints & 3U][0];
    cfg.persist_n = pk[ints & 3U][1];
    static const uint16_t win[4] = {0U, 10U, 200U, 10001U}; /* 0: keep the default; last: invalid */
    if (win[(ints >> 2) & 3U] != 0U) {
        cfg.window_steps = win[(ints >> 2) & 3U];
    }
    static const uint32_t budget[4] = {0U, 1U, 1000U, 0xFFFFFFFFU};
    cfg.budget_cycles = budget[(ints >> 4) & 3U];
    cfg.mode = (mode_sel == 3U) ? (uint8_t)(ints >> 6) : (uint8_t)mode_sel;

    uint32_t cycle = rd_u32(&r);
    thmb_input_t in;
    thmb_output_t out;
    memset(&in, 0, sizeof in);

    const thmb_status_t ist = thmb_init(&mon, &cfg);
    if (ist != THMB_OK) {
        CHECK(is_cfg_error(ist)); /* P1 */
        in.cycle = cycle;
        CHECK(thmb_step(&mon, &in, &out) == THMB_ERR_NOT_INIT);
        return 0;
    }

    thmb_diag_t d0;
    CHECK(thmb_get_diag(&mon, &d0) == THMB_OK);
    uint32_t calls = 0U;
    uint32_t reported[THMB_SAMPLE_REASONS] = {0U};
    bool fault_prev[THMB_NJ][2] = {{false}};
    const float amp[THMB_NJ] = {0.6f, 0.4f, 0.5f};
    const float w[THMB_NJ] = {3.1f, 4.2f, 2.3f};

    for (int step = 0; (step < MAX_STEPS) && (r.n > 0U); step++) {
        const uint8_t ctl = rd_u8(&r);
        switch (ctl & 3U) {
        case 2U: break; /* repeat */
        case 3U: cycle += 2U + (uint32_t)rd_u8(&r); break;
        default: cycle += 1U; break;
        }
        in.cycle = cycle;
        const float t = (float)step * cfg.dt_s;
        for (int j = 0; j < THMB_NJ; j++) {
            const float s = sinf(w[j] * t);
            const float c = cosf(w[j] * t);
            in.q_des[j] = amp[j] * s;
            in.qd_des[j] = amp[j] * w[j] * c;
            in.qdd_des[j] = -amp[j] * w[j] * w[j] * s;
        }
        if ((ctl & 4U) != 0U) {
            for (int j = 0; j < THMB_NJ; j++) {
                in.q_des[j] = rd_f32(&r);
                in.qd_des[j] = rd_f32(&r);
                in.qdd_des[j] = rd_f32(&r);
            }
        }
        if ((ctl & 8U) != 0U) {
            for (int j = 0; j < THMB_NJ; j++) {
                in.q_enc[j] = rd_f32(&r);
                in.qd_tach[j] = rd_f32(&r);
            }
        } else {
            for (int j = 0; j < THMB_NJ; j++) {
                in.q_enc[j] = in.q_des[j] + perturb(rd_u8(&r), cfg.enc_res_rad[j]);
                in.qd_tach[j] = in.qd_des[j] + perturb(rd_u8(&r), cfg.tach_noise[j]);
            }
        }
        const uint8_t inv = ((ctl & 16U) != 0U) ? rd_u8(&r) : 0U;
        for (int j = 0; j < THMB_NJ; j++) {
            in.enc_valid[j] = (inv & (1U << (unsigned)j)) == 0U;
            in.tach_valid[j] = (inv & (8U << (unsigned)j)) == 0U;
        }
        if ((ctl & 64U) != 0U) {
            CHECK(thmb_reset(&mon) == THMB_OK);
            memset(fault_prev, 0, sizeof fault_prev);
        }

        /* Garbage in: an accepted step must write every field it reports (UBSan traps a bool left at 0xA5);
         * a refused one must leave finite floats (0xA5A5A5A5 is a finite float, so NaN garbage is used). */
        memset(&out, 0xA5, sizeof out);
        for (int j = 0; j < THMB_NJ; j++) {
            out.joint[j].q_valid = NAN;
            out.joint[j].enc.lo = NAN;
            out.joint[j].tach.hi = NAN;
        }
        const thmb_status_t st = thmb_step(&mon, &in, &out);
        calls++;
        CHECK((st == THMB_OK) || (st == THMB_ERR_CYCLE_REPEAT) || (st == THMB_ERR_DESIRED)); /* P2 */
        check_output(&out, st == THMB_OK);                                                      /* P3, P4 */

        if (st == THMB_OK) {
            bool all_rejected = true;
            bool any_fault = false;
            bool new_fault = false;
            CHECK(out.cycle == in.cycle);
            for (int j = 0; j < THMB_NJ; j++) {
                const thmb_channel_out_t *ch[2] = {&out.joint[j].enc, &out.joint[j].tach};
                const bool valid[2] = {in.enc_valid[j], in.tach_valid[j]};
                const float value[2] = {in.q_enc[j], in.qd_tach[j]};
                const float limit[2] = {cfg.q_limit[j], cfg.qd_limit[j]};
                for (int s = 0; s < 2; s++) {
                    check_reason(ch[s]->sample, valid[s], value[s], limit[s]); /* P5 */
                    reported[ch[s]->sample]++;
                    if (rejected(ch[s]->sample)) {
                        CHECK(!ch[s]->checked); /* P6 */
                        CHECK(ch[s]->tests == 0U);
                        CHECK(!(ch[s]->fault && !fault_prev[j][s]));
                    } else {
                        all_rejected = all_rejected && (ch[s]->sample == (uint8_t)THMB_SAMPLE_ISOLATED);
                    }
                    if (fault_prev[j][s]) {
                        CHECK(ch[s]->fault); /* P8: latched */
                    }
                    new_fault = new_fault || (ch[s]->fault && !fault_prev[j][s]);
                    any_fault = any_fault || ch[s]->fault;
                    fault_prev[j][s] = ch[s]->fault;
                }
            }
            if (all_rejected) {
                CHECK((out.flags & THMB_FLAG_NEW_FAULT) == 0U); /* P7 */
            }
            if (new_fault) {
                CHECK((out.flags & THMB_FLAG_NEW_FAULT) != 0U);
            }
            CHECK(((out.flags & THMB_FLAG_FAULT_LATCHED) != 0U) == any_fault); /* P8 */
        }

        if ((ctl & 32U) != 0U) { /* P10 */
            const uint32_t cost = rd_u32(&r);
            const uint32_t flags_before = out.flags;
            CHECK(thmb_note_cost(&mon, cost, &out) == THMB_OK);
            const bool over = (cfg.budget_cycles > 0U) && (cost > cfg.budget_cycles);
            if (st == THMB_OK) {
                CHECK(((out.flags & THMB_FLAG_OVERRUN) != 0U) ==
                      (over || ((flags_before & THMB_FLAG_OVERRUN) != 0U)));
            }
            check_output(&out, st == THMB_OK);
        }
        if ((ctl & 128U) != 0U) { /* P11 */
            float X[THMB_NJ][THMB_NP];
            float u[THMB_NJ];
            const thmb_status_t fs = thmb_forcing_bound(&cfg, in.q_enc, in.qd_tach, in.qdd_des, X, u);
            if (fs == THMB_OK) {
                for (int i = 0; i < THMB_NJ; i++) {
                    CHECK(isfinite(u[i]) && (u[i] >= 0.0f));
                    for (int j = 0; j < THMB_NP; j++) {
                        CHECK(isfinite(X[i][j]));
                    }
                }
            }
        }
    }

    thmb_diag_t d1; /* P9 */
    CHECK(thmb_get_diag(&mon, &d1) == THMB_OK);
    CHECK((d1.steps - d0.steps) + (d1.cycle_repeats - d0.cycle_repeats) +
              (d1.desired_rejected - d0.desired_rejected) ==
          calls);
    for (int k = 1; k < (int)THMB_SAMPLE_REASONS; k++) {
        CHECK(d1.rejected[k] - d0.rejected[k] == reported[k]);
    }
    if (getenv("FUZZ_VERBOSE") != NULL) { /* how deep an input gets */
        fprintf(stderr, "fuzz_step: %u calls: %u accepted, %u repeats, %u desired rejected, %u detections, "
                "rejected samples %u/%u/%u/%u\n", (unsigned)calls, (unsigned)(d1.steps - d0.steps),
                (unsigned)(d1.cycle_repeats - d0.cycle_repeats), (unsigned)(d1.desired_rejected - d0.desired_rejected),
                (unsigned)(d1.detections - d0.detections), (unsigned)reported[1], (unsigned)reported[2],
                (unsigned)reported[3], (unsigned)reported[4]);
    }
    return 0;
}

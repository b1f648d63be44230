/*
 * test_can_robot.c - the CAN layer built for any robot (make ROBOT=<name> test-can-robot; make test-can-robots runs
 * it for every shipped robot): cmocka tests of thmb_rx, thmb_tx and the socket-free daemon loop over the robot's own
 * frames (thmb_frames_map.h, generated from its DBC).
 *
 * The frames are written here by hand from the layout rules of tools/gen_dbc.py (docs/frames.md, "Frames for NJ
 * joints"), not through the generated map, so the map and the codec are checked against an independent writer:
 *   - a cycle: SYNC, the Desired frame(s), Encoder and Tacho with a different value per joint and quantity; every
 *     value lands at its joint of thmb_input_t, bit for bit, and the last frame closes the cycle;
 *   - a missing Desired part (or the only one) closes on expiry with desired_ok false, every desired value NaN and
 *     THMB_ERR_DESIRED from the step; a NaN in the last joint's valid-flagged encoder value rejects the frame;
 *   - nodes 1..127 (1..63 above 3 joints) and the COB-IDs of every Telemetry frame (function code + 0x40 for joints
 *     4..6);
 *   - the closed loop of thmb_robot_loop.h (joint 1's encoder stuck from cycle 1300) run directly, then its recorded
 *     inputs sent as frames through thmb_daemon_frame() to a second monitor: every cycle is answered, the outputs equal
 *     the direct run's bit for bit, each answer is Status + one Telemetry frame per joint (+ EMCY on a change of
 *     isolation) with the robot's identifiers, lengths and valid E2E protection, the Telemetry values are the
 *     outputs, and the EMCY names joint 1's encoder.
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

#include <thmb_frames_map.h>

#include "thmb.h"
#include "thmb_daemon.h"
#include "thmb_e2e.h"
#include "thmb_model.h"
#include "../common/thmb_robot_loop.h"

#define NODE 1U
#define STEPS 3000
#define STUCK_FROM 1300

static thmb_t g_mon;
static thmb_daemon_t g_d;
static thmb_input_t g_rec[STEPS];

/* ---- an independent frame writer (tools/gen_dbc.py's layout) ------------------------------------------------- */

typedef struct {
    uint8_t counter[THMB_RX_KINDS];
} writer_t;

static void put_u32(uint8_t *b, uint32_t v)
{
    for (int i = 0; i < 4; i++) {
        b[i] = (uint8_t)((v >> (8 * i)) & 0xFFU);
    }
}

static void put_f32(uint8_t *b, float f)
{
    uint32_t v;
    memcpy(&v, &f, sizeof(v));
    put_u32(b, v);
}

static float get_f32(const uint8_t *b)
{
    uint32_t v = 0U;
    for (int i = 0; i < 4; i++) {
        v |= (uint32_t)b[i] << (8 * i);
    }
    float f;
    memcpy(&f, &v, sizeof(f));
    return f;
}

/* Joints of Desired part k: all in one frame up to 4 joints, else joints 1..ceil(NJ/2) and the rest. */
static void desired_joints(uint32_t part, uint32_t *first, uint32_t *count)
{
    const uint32_t head = (THMB_FMAP_DESIRED_PARTS == 1U) ? (uint32_t)THMB_NJ : (((uint32_t)THMB_NJ + 1U) / 2U);
    *first = (part == 0U) ? 0U : head;
    *count = (part == 0U) ? head : ((uint32_t)THMB_NJ - head);
}

static thmb_rx_kind_t desired_kind(uint32_t part)
{
#if THMB_FMAP_DESIRED_PARTS > 1U
    return (part == 0U) ? THMB_RX_DESIRED : THMB_RX_DESIRED2;
#else
    (void)part;
    return THMB_RX_DESIRED;
#endif
}

/* E2E-protects b[0..len-1] as the next frame of `kind` with identifier id. */
static void protect(writer_t *w, thmb_rx_kind_t kind, uint32_t id, uint8_t *b, size_t len, size_t off)
{
    assert_int_equal(thmb_e2e_protect(b, len, off, (uint16_t)id, w->counter[kind]), THMB_OK);
    w->counter[kind] = thmb_e2e_next_counter(w->counter[kind]);
}

/* Writes the frame of `kind` for input `in` into b; returns its length, *id its identifier. */
static size_t write_frame(writer_t *w, thmb_rx_kind_t kind, const thmb_input_t *in, uint8_t *b, uint32_t *id)
{
    size_t len = 0U;
    memset(b, 0, THMB_CAN_FD_MAX_LEN);
    if (kind == THMB_RX_SYNC) {
        len = THMB_FRAMES_SYNC_LENGTH;
        *id = THMB_FRAMES_SYNC_FRAME_ID;
        put_u32(&b[2], in->cycle);
    } else if ((kind == THMB_RX_ENCODER) || (kind == THMB_RX_TACHO)) {
        const bool enc = kind == THMB_RX_ENCODER;
        len = enc ? THMB_FRAMES_ENCODER_LENGTH : THMB_FRAMES_TACHO_LENGTH;
        *id = thmb_can_cob_id(enc ? THMB_FRAMES_ENCODER_FRAME_ID : THMB_FRAMES_TACHO_FRAME_ID, NODE);
        put_u32(&b[2], in->cycle);
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            const bool valid = enc ? in->enc_valid[j] : in->tach_valid[j];
            if (valid) {
                b[6U + (j / 8U)] |= (uint8_t)(1U << (j % 8U));
            }
            put_f32(&b[8U + 4U * j], enc ? in->q_enc[j] : in->qd_tach[j]);
        }
    } else {
        const uint32_t part = (kind == THMB_RX_DESIRED) ? 0U : 1U;
        uint32_t first = 0U;
        uint32_t count = 0U;
        desired_joints(part, &first, &count);
        len = thmb_fmap_desired_len[part];
        *id = thmb_can_cob_id(thmb_fmap_desired_id[part], NODE);
        put_u32(&b[2], in->cycle);
        for (uint32_t i = 0U; i < count; i++) {
            put_f32(&b[8U + 4U * i], in->q_des[first + i]);
            put_f32(&b[8U + 4U * (count + i)], in->qd_des[first + i]);
            put_f32(&b[8U + 4U * (2U * count + i)], in->qdd_des[first + i]);
        }
    }
    protect(w, kind, *id, b, len, 0U);
    return len;
}

/* An input with a different value per joint and quantity. */
static void distinct_input(thmb_input_t *in, uint32_t cycle)
{
    memset(in, 0, sizeof(*in));
    in->cycle = cycle;
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        in->q_des[j] = 0.1f * (float)(j + 1U);
        in->qd_des[j] = -0.2f * (float)(j + 1U);
        in->qdd_des[j] = 0.3f * (float)(j + 1U);
        in->q_enc[j] = 0.1f * (float)(j + 1U) + 1e-4f;
        in->qd_tach[j] = -0.2f * (float)(j + 1U) - 1e-3f;
        in->enc_valid[j] = true;
        in->tach_valid[j] = (j % 2U) == 0U;
    }
}

static bool same_f32(float a, float b)
{
    return memcmp(&a, &b, sizeof(a)) == 0;
}

/* ---- rx -------------------------------------------------------------------------------------------------------- */

/* A receiver for NODE and a writer, and the SYNC of a distinct input of `cycle` accepted: the cycle is open. */
static void open_cycle(thmb_rx_t *rx, writer_t *w, thmb_input_t *in, uint32_t cycle)
{
    uint8_t b[THMB_CAN_FD_MAX_LEN];
    uint32_t id = 0U;
    thmb_rx_cycle_t c;
    memset(w, 0, sizeof(*w));
    assert_int_equal(thmb_rx_init(rx, (uint8_t)NODE), THMB_OK);
    distinct_input(in, cycle);
    const size_t len = write_frame(w, THMB_RX_SYNC, in, b, &id);
    assert_int_equal(thmb_rx_frame(rx, id, b, len, &c), THMB_CAN_ACCEPTED);
    assert_false(c.valid);
    assert_true(thmb_rx_is_open(rx));
}

static void test_rx_cycle(void **state)
{
    (void)state;
    thmb_rx_t rx;
    writer_t w;
    thmb_input_t in;
    open_cycle(&rx, &w, &in, 41U);
    uint8_t b[THMB_CAN_FD_MAX_LEN];
    uint32_t id = 0U;
    thmb_rx_cycle_t c;
    size_t len = 0U;
    /* every data kind, the last one closes the cycle */
    for (int k = 0; k < (int)THMB_RX_DATA_KINDS; k++) {
        len = write_frame(&w, (thmb_rx_kind_t)k, &in, b, &id);
        assert_int_equal(thmb_rx_kind_of(&rx, id), (thmb_rx_kind_t)k);
        assert_int_equal(thmb_rx_frame(&rx, id, b, len, &c), THMB_CAN_ACCEPTED);
        assert_int_equal(c.valid, k == (int)THMB_RX_DATA_KINDS - 1);
    }
    assert_true(c.desired_ok);
    assert_false(c.timed_out);
    assert_int_equal(c.missing, 0);
    assert_int_equal(c.in.cycle, 41U);
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        assert_true(same_f32(c.in.q_des[j], in.q_des[j]));
        assert_true(same_f32(c.in.qd_des[j], in.qd_des[j]));
        assert_true(same_f32(c.in.qdd_des[j], in.qdd_des[j]));
        assert_true(same_f32(c.in.q_enc[j], in.q_enc[j]));
        assert_true(same_f32(c.in.qd_tach[j], in.qd_tach[j]));
        assert_int_equal(c.in.enc_valid[j], in.enc_valid[j]);
        assert_int_equal(c.in.tach_valid[j], in.tach_valid[j]);
    }
    printf("rx (%d joints): %u Desired frame(s) of %u / %u B, Encoder %u B, Tacho %u B: one cycle, bit for bit\n",
           THMB_NJ, (unsigned)THMB_FMAP_DESIRED_PARTS, (unsigned)thmb_fmap_desired_len[0],
           (unsigned)thmb_fmap_desired_len[THMB_FMAP_DESIRED_PARTS - 1U], (unsigned)THMB_FRAMES_ENCODER_LENGTH,
           (unsigned)THMB_FRAMES_TACHO_LENGTH);
}

static void test_rx_missing_desired_part(void **state)
{
    (void)state;
    /* each Desired part left out in turn (for one frame: the only one) */
    for (uint32_t part = 0U; part < THMB_FMAP_DESIRED_PARTS; part++) {
        thmb_rx_t rx;
        writer_t w;
        thmb_input_t in;
        open_cycle(&rx, &w, &in, 7U);
        uint8_t b[THMB_CAN_FD_MAX_LEN];
        uint32_t id = 0U;
        thmb_rx_cycle_t c;
        for (int k = 0; k < (int)THMB_RX_DATA_KINDS; k++) {
            if ((thmb_rx_kind_t)k != desired_kind(part)) {
                const size_t len = write_frame(&w, (thmb_rx_kind_t)k, &in, b, &id);
                assert_int_equal(thmb_rx_frame(&rx, id, b, len, &c), THMB_CAN_ACCEPTED);
                assert_false(c.valid);
            }
        }
        assert_true(thmb_rx_expire(&rx, &c));
        assert_true(c.valid);
        assert_true(c.timed_out);
        assert_false(c.desired_ok);
        assert_int_equal(c.missing, 1);
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            assert_true(isnan(c.in.q_des[j]) && isnan(c.in.qd_des[j]) && isnan(c.in.qdd_des[j]));
            assert_true(same_f32(c.in.q_enc[j], in.q_enc[j]));
        }
        /* the step refuses the cycle's desired values */
        thmb_config_t cfg;
        float scale = 1.0f;
        thmb_cfg_report_t rep;
        assert_int_equal(robot_config(&g_mon, &cfg, &scale, &rep), THMB_OK);
        thmb_output_t out;
        assert_int_equal(thmb_step(&g_mon, &c.in, &out), THMB_ERR_DESIRED);
    }
}

static void test_rx_nonfinite_last_joint(void **state)
{
    (void)state;
    thmb_rx_t rx;
    writer_t w;
    thmb_input_t in;
    open_cycle(&rx, &w, &in, 3U);
    uint8_t b[THMB_CAN_FD_MAX_LEN];
    uint32_t id = 0U;
    thmb_rx_cycle_t c;
    in.q_enc[THMB_NJ - 1] = NAN;
    size_t len = write_frame(&w, THMB_RX_ENCODER, &in, b, &id);
    assert_int_equal(thmb_rx_frame(&rx, id, b, len, &c), THMB_CAN_REJ_NONFINITE);
    /* flagged invalid: passed through, accepted */
    in.enc_valid[THMB_NJ - 1] = false;
    len = write_frame(&w, THMB_RX_ENCODER, &in, b, &id);
    assert_int_equal(thmb_rx_frame(&rx, id, b, len, &c), THMB_CAN_ACCEPTED);
    assert_int_equal(thmb_rx_counter(&rx, (int)THMB_CAN_REJ_NONFINITE), 1U);
}

static void test_node_range(void **state)
{
    (void)state;
    thmb_rx_t rx;
    thmb_tx_t tx;
    /* above 3 joints the Telemetry of joints 4..6 sits at function code + 0x40 + node: nodes 1..63 */
    const uint8_t top = (THMB_NJ > 3) ? 63U : 127U;
    assert_int_equal(THMB_FMAP_NODE_MAX, top);
    assert_int_equal(thmb_rx_init(&rx, top), THMB_OK);
    assert_int_equal(thmb_tx_init(&tx, top), THMB_OK);
    if (top < 127U) {
        assert_int_equal(thmb_rx_init(&rx, (uint8_t)(top + 1U)), THMB_ERR_RANGE);
        assert_int_equal(thmb_tx_init(&tx, (uint8_t)(top + 1U)), THMB_ERR_RANGE);
    }
    assert_int_equal(thmb_rx_init(&rx, 0U), THMB_ERR_RANGE);
    /* COB-IDs: DBC identifier (node 1) - 1 + node */
    assert_int_equal(thmb_can_cob_id(THMB_FRAMES_STATUS_FRAME_ID, 5U), 0x185U);
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        const uint32_t expect = ((j < 3U) ? (0x280U + 0x100U * j) : (0x2C0U + 0x100U * (j - 3U))) + 5U;
        assert_int_equal(thmb_can_cob_id(thmb_fmap_telemetry_id[j], 5U), expect);
    }
}

/* ---- the daemon loop over the robot's closed loop ---------------------------------------------------------------- */

static int64_t zero_clock(void)
{
    return 0;
}

static bool same_output(const thmb_output_t *a, const thmb_output_t *b)
{
    bool same = (a->flags == b->flags);
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        const thmb_joint_out_t *x = &a->joint[j];
        const thmb_joint_out_t *y = &b->joint[j];
        same = same && (x->isolation == y->isolation) && (x->enc.fault == y->enc.fault) &&
               (x->tach.fault == y->tach.fault) && same_f32(x->enc.residual, y->enc.residual) &&
               same_f32(x->enc.lo, y->enc.lo) && same_f32(x->enc.hi, y->enc.hi) &&
               same_f32(x->tach.lo, y->tach.lo) && same_f32(x->tach.hi, y->tach.hi) &&
               same_f32(x->q_valid, y->q_valid) && same_f32(x->qd_valid, y->qd_valid) && same_f32(x->u, y->u);
    }
    return same;
}

static void test_daemon_closed_loop(void **state)
{
    (void)state;
    thmb_config_t cfg;
    float scale = 1.0f;
    thmb_cfg_report_t rep;
    assert_int_equal(robot_config(&g_mon, &cfg, &scale, &rep), THMB_OK);
    const loop_result_t r = robot_loop(&g_mon, &cfg, STUCK_FROM, STEPS, g_rec);
    assert_true(r.plant_ok);
    assert_int_equal(r.bad_status, 0);
    assert_true(r.first_fault >= STUCK_FROM);
    assert_int_equal(r.iso0, THMB_ISO_ENCODER);

    /* direct run again (the reference outputs), and the same inputs as frames through the daemon */
    thmb_t direct;
    assert_int_equal(thmb_init(&direct, &cfg), THMB_OK);
    assert_int_equal(thmb_init(&g_d.mon, &cfg), THMB_OK);
    assert_int_equal(thmb_daemon_start(&g_d, (uint8_t)NODE, 1U, zero_clock), THMB_OK);
    writer_t w;
    memset(&w, 0, sizeof(w));
    uint8_t b[THMB_CAN_FD_MAX_LEN];
    static thmb_daemon_answer_t ans;
    int answered = 0;
    int same = 0;
    int emcy = 0;
    int emcy_cycle = -1;
    bool frames_ok = true;
    for (int k = 0; k < STEPS; k++) {
        thmb_output_t out;
        assert_int_equal(thmb_step(&direct, &g_rec[k], &out), THMB_OK);
        const thmb_rx_kind_t order[THMB_RX_KINDS] = {THMB_RX_SYNC};
        thmb_rx_kind_t seq[THMB_RX_KINDS];
        memcpy(seq, order, sizeof(seq));
        for (int i = 0; i < (int)THMB_RX_DATA_KINDS; i++) {
            seq[1 + i] = (thmb_rx_kind_t)(((k + i) % (int)THMB_RX_DATA_KINDS)); /* a rotating order */
        }
        bool got = false;
        for (int i = 0; i < (int)THMB_RX_KINDS; i++) {
            uint32_t id = 0U;
            const size_t len = write_frame(&w, seq[i], &g_rec[k], b, &id);
            assert_int_equal(thmb_daemon_frame(&g_d, id, b, len, &ans), THMB_CAN_ACCEPTED);
            if (ans.valid) {
                assert_false(got);
                got = true;
                assert_int_equal(i, (int)THMB_RX_KINDS - 1);
            }
        }
        assert_true(got);
        answered++;
        assert_int_equal(ans.step_status, THMB_OK);
        same += same_output(&ans.out, &out) ? 1 : 0;
        /* Status, then EMCYs, then one Telemetry frame per joint */
        const thmb_can_frame_t *f = ans.frames;
        frames_ok = frames_ok && (ans.n_frames >= 1U + (uint32_t)THMB_NJ) &&
                    (f[0].id == thmb_can_cob_id(THMB_FRAMES_STATUS_FRAME_ID, NODE)) &&
                    (f[0].len == THMB_FRAMES_STATUS_LENGTH);
        const uint32_t n_emcy = ans.n_frames - 1U - (uint32_t)THMB_NJ;
        for (uint32_t e = 0U; e < n_emcy; e++) {
            const thmb_can_frame_t *fe = &f[1U + e];
            frames_ok = frames_ok && (fe->id == thmb_can_cob_id(THMB_FRAMES_EMCY_FRAME_ID, NODE));
            emcy++;
            if (emcy_cycle < 0) {
                emcy_cycle = k;
                /* Joint (bits 24..27, 1-based) and Sensor (bits 28..31, the isolation) */
                frames_ok = frames_ok && ((fe->data[3] & 0x0FU) == 1U) &&
                            ((fe->data[3] >> 4) == (uint8_t)ans.out.joint[0].isolation);
            }
        }
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            const thmb_can_frame_t *ft = &f[1U + n_emcy + j];
            frames_ok = frames_ok && (ft->id == thmb_can_cob_id(thmb_fmap_telemetry_id[j], NODE)) &&
                        (ft->len == thmb_fmap_telemetry_len[j]) && same_f32(get_f32(&ft->data[4]), out.joint[j].enc.residual) &&
                        same_f32(get_f32(&ft->data[4 + 4 * 8]), out.joint[j].q_valid) &&
                        same_f32(get_f32(&ft->data[4 + 4 * 12]), out.joint[j].u);
        }
        for (uint32_t i = 0U; i < ans.n_frames; i++) {
            thmb_e2e_rx_t e2e;
            thmb_e2e_rx_init(&e2e);
            const size_t off = ((f[i].id & ~THMB_CAN_NODE_MASK) == (THMB_FRAMES_EMCY_FRAME_ID & ~THMB_CAN_NODE_MASK))
                                   ? 6U
                                   : 0U;
            frames_ok = frames_ok && (thmb_e2e_check(&e2e, f[i].data, f[i].len, f[i].len, off, (uint16_t)f[i].id) ==
                                      THMB_E2E_OK);
        }
    }
    printf("daemon loop (%d joints): %d of %d cycles answered, %d outputs equal the direct run's; first EMCY at cycle "
           "%d (stuck encoder from %d, flagged at %d), %d EMCY frame(s)\n",
           THMB_NJ, answered, STEPS, same, emcy_cycle, STUCK_FROM, r.first_fault, emcy);
    assert_int_equal(answered, STEPS);
    assert_int_equal(same, STEPS);
    assert_true(frames_ok);
    assert_true(emcy_cycle >= STUCK_FROM);
    assert_int_equal(g_d.st.cycles, (uint64_t)STEPS);
    assert_int_equal(g_d.st.tx_range_errors, 0U);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_rx_cycle),
        cmocka_unit_test(test_rx_missing_desired_part),
        cmocka_unit_test(test_rx_nonfinite_last_joint),
        cmocka_unit_test(test_node_range),
        cmocka_unit_test(test_daemon_closed_loop),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}

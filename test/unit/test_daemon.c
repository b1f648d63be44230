/*
 * test_daemon.c - cmocka tests of thmb-monitor's socket-free per-frame/per-cycle logic
 * (firmware/port/linux/thmb_daemon.c): start-up checks, a complete cycle answered with Status and Telemetry,
 * the Telemetry period, an expiry, the step cost from the caller's clock, an EMCY on an encoder fault, and
 * that every frame is counted. test/fuzz/fuzz_daemon.c fuzzes the same code.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "thmb.h"
#include "thmb_daemon.h"
#include "thmb_e2e.h"
#include "thmb_frames.h"

static int64_t clock_now;
static int64_t clock_step = 250;

/* Each reading advances by clock_step: every thmb_step() costs exactly clock_step. */
static int64_t test_clock(void)
{
    const int64_t t = clock_now;
    clock_now += clock_step;
    return t;
}

typedef struct {
    uint8_t counter[THMB_RX_KINDS];
} sender_t;

/* Packs and protects one harness frame of cycle c; q is the encoder value of joint 1 (the rest nominal 0). */
static size_t frame(sender_t *s, thmb_rx_kind_t k, uint8_t node, uint32_t c, float q1, uint8_t *buf, uint32_t *id)
{
    int n = -1;
    uint32_t dbc = 0U;
    if (k == THMB_RX_SYNC) {
        struct thmb_frames_sync_t m = {0};
        m.cycle = c;
        n = thmb_frames_sync_pack(buf, &m, THMB_CAN_FD_MAX_LEN);
        dbc = THMB_FRAMES_SYNC_FRAME_ID;
    } else if (k == THMB_RX_DESIRED) {
        struct thmb_frames_desired_t m = {0};
        m.cycle = c;
        n = thmb_frames_desired_pack(buf, &m, THMB_CAN_FD_MAX_LEN);
        dbc = THMB_FRAMES_DESIRED_FRAME_ID;
    } else if (k == THMB_RX_ENCODER) {
        struct thmb_frames_encoder_t m = {0};
        m.cycle = c;
        m.valid1 = 1U;
        m.valid2 = 1U;
        m.valid3 = 1U;
        m.q_enc1 = q1;
        n = thmb_frames_encoder_pack(buf, &m, THMB_CAN_FD_MAX_LEN);
        dbc = THMB_FRAMES_ENCODER_FRAME_ID;
    } else {
        struct thmb_frames_tacho_t m = {0};
        m.cycle = c;
        m.valid1 = 1U;
        m.valid2 = 1U;
        m.valid3 = 1U;
        n = thmb_frames_tacho_pack(buf, &m, THMB_CAN_FD_MAX_LEN);
        dbc = THMB_FRAMES_TACHO_FRAME_ID;
    }
    assert_true(n > 0);
    *id = thmb_can_cob_id(dbc, node);
    assert_int_equal(thmb_e2e_protect(buf, (size_t)n, 0U, (uint16_t)*id, s->counter[k]), THMB_OK);
    s->counter[k] = thmb_e2e_next_counter(s->counter[k]);
    return (size_t)n;
}

/* Feeds the frames of `kinds` for cycle c (each accepted); only the last may close a cycle, and does when
 * `closes`; *ans is the answer of the last one. */
static void feed(thmb_daemon_t *d, sender_t *s, uint8_t node, uint32_t c, float q1, const thmb_rx_kind_t *kinds,
                 size_t nk, bool closes, thmb_daemon_answer_t *ans)
{
    for (size_t i = 0U; i < nk; i++) {
        uint8_t buf[THMB_CAN_FD_MAX_LEN];
        uint32_t id = 0U;
        const size_t len = frame(s, kinds[i], node, c, q1, buf, &id);
        assert_int_equal(thmb_daemon_frame(d, id, buf, len, ans), THMB_CAN_ACCEPTED);
        assert_int_equal(ans->valid, closes && (i + 1U == nk));
    }
}

static const thmb_rx_kind_t all[4] = {THMB_RX_SYNC, THMB_RX_DESIRED, THMB_RX_ENCODER, THMB_RX_TACHO};

static uint32_t count_id(const thmb_daemon_answer_t *a, uint32_t dbc, uint8_t node)
{
    uint32_t n = 0U;
    for (uint32_t i = 0U; i < a->n_frames; i++) {
        n += (a->frames[i].id == thmb_can_cob_id(dbc, node)) ? 1U : 0U;
    }
    return n;
}

static thmb_daemon_t d;
static thmb_daemon_answer_t ans;

static void start(uint8_t node, uint32_t telemetry_every)
{
    thmb_config_t cfg;
    thmb_config_default(&cfg);
    assert_int_equal(thmb_init(&d.mon, &cfg), THMB_OK);
    assert_int_equal(thmb_daemon_start(&d, node, telemetry_every, test_clock), THMB_OK);
}

static void test_start(void **state)
{
    (void)state;
    assert_int_equal(thmb_daemon_start(NULL, 1U, 1U, test_clock), THMB_ERR_NULL);
    assert_int_equal(thmb_daemon_start(&d, 1U, 1U, NULL), THMB_ERR_NULL);
    assert_int_equal(thmb_daemon_start(&d, 0U, 1U, test_clock), THMB_ERR_RANGE);
    assert_int_equal(thmb_daemon_start(&d, 128U, 1U, test_clock), THMB_ERR_RANGE);
    start(5U, 1U);
    uint8_t b[8] = {0};
    assert_int_equal(thmb_daemon_frame(NULL, 0x80U, b, 8U, &ans), THMB_CAN_REJ_LENGTH);
    assert_int_equal(thmb_daemon_frame(&d, 0x80U, NULL, 8U, &ans), THMB_CAN_REJ_LENGTH);
    assert_int_equal(thmb_daemon_frame(&d, 0x80U, b, 8U, NULL), THMB_CAN_REJ_LENGTH);
    assert_int_equal(d.st.frames_in, 0U); /* not counted */
    assert_false(thmb_daemon_expire(&d, &ans)); /* nothing open */
    assert_false(ans.valid);
    assert_false(thmb_daemon_expire(NULL, &ans));
}

static void test_cycle_answered(void **state)
{
    (void)state;
    sender_t s = {{0U}};
    start(5U, 1U);
    clock_step = 250;
    feed(&d, &s, 5U, 7U, 0.0f, all, 4U, true, &ans);
    assert_int_equal(ans.step_status, THMB_OK);
    assert_int_equal(ans.cycle.in.cycle, 7U);
    assert_false(ans.cycle.timed_out);
    assert_int_equal(ans.n_frames, 1U + (uint32_t)THMB_NJ);
    assert_int_equal(ans.frames[0].id, thmb_can_cob_id(THMB_FRAMES_STATUS_FRAME_ID, 5U));
    assert_int_equal(count_id(&ans, THMB_FRAMES_TELEMETRY_J1_FRAME_ID, 5U), 1U);
    assert_int_equal(count_id(&ans, THMB_FRAMES_EMCY_FRAME_ID, 5U), 0U);
    struct thmb_frames_status_t st;
    assert_int_equal(thmb_frames_status_unpack(&st, ans.frames[0].data, ans.frames[0].len), 0);
    assert_int_equal(st.cycle, 7U);
    assert_int_equal(st.cost_last_ns, 250U); /* the caller's clock */
    assert_int_equal(d.st.frames_in, 4U);
    assert_int_equal(d.st.cycles, 1U);
    assert_int_equal(d.st.step_status[THMB_OK], 1U);
    assert_int_equal(d.st.timed_out, 0U);
    assert_int_equal(d.st.tx_range_errors, 0U);
    /* a frame nobody wants: a verdict, counted, no answer */
    uint8_t junk[3] = {1U, 2U, 3U};
    assert_int_equal(thmb_daemon_frame(&d, 0x7FFU, junk, 3U, &ans), THMB_CAN_REJ_UNKNOWN_ID);
    assert_false(ans.valid);
    assert_int_equal(d.st.frames_in, 5U);
    assert_int_equal(thmb_rx_counter(&d.rx, THMB_CAN_REJ_UNKNOWN_ID), 1U);
}

static void test_telemetry_period(void **state)
{
    (void)state;
    sender_t s = {{0U}};
    start(1U, 3U);
    for (uint32_t c = 1U; c <= 6U; c++) {
        feed(&d, &s, 1U, c, 0.0f, all, 4U, true, &ans);
        const uint32_t tel = ((c % 3U) == 0U) ? (uint32_t)THMB_NJ : 0U;
        assert_int_equal(ans.n_frames, 1U + tel);
        assert_int_equal(count_id(&ans, THMB_FRAMES_STATUS_FRAME_ID, 1U), 1U);
    }
    assert_int_equal(d.st.tel_skipped, 4U * (uint32_t)THMB_NJ);
    start(1U, 0U); /* never */
    s = (sender_t){{0U}};
    feed(&d, &s, 1U, 3U, 0.0f, all, 4U, true, &ans);
    assert_int_equal(ans.n_frames, 1U);
    assert_int_equal(d.st.tel_skipped, (uint64_t)THMB_NJ);
}

static void test_expiry(void **state)
{
    (void)state;
    sender_t s = {{0U}};
    start(2U, 1U);
    const thmb_rx_kind_t two[2] = {THMB_RX_SYNC, THMB_RX_DESIRED};
    feed(&d, &s, 2U, 10U, 0.0f, two, 2U, false, &ans);
    assert_false(ans.valid);
    assert_true(thmb_daemon_expire(&d, &ans));
    assert_true(ans.valid);
    assert_true(ans.cycle.timed_out);
    assert_int_equal(ans.cycle.missing, 2U);
    assert_int_equal(ans.step_status, THMB_OK); /* the sensors are invalid, the step runs */
    assert_int_equal(count_id(&ans, THMB_FRAMES_STATUS_FRAME_ID, 2U), 1U);
    assert_int_equal(d.st.timed_out, 1U);
    /* the next SYNC closes an open cycle as timed out, and without its Desired frame the step is refused */
    const thmb_rx_kind_t sync[1] = {THMB_RX_SYNC};
    feed(&d, &s, 2U, 11U, 0.0f, sync, 1U, false, &ans);
    uint8_t buf[THMB_CAN_FD_MAX_LEN];
    uint32_t id = 0U;
    const size_t len = frame(&s, THMB_RX_SYNC, 2U, 12U, 0.0f, buf, &id);
    assert_int_equal(thmb_daemon_frame(&d, id, buf, len, &ans), THMB_CAN_ACCEPTED);
    assert_true(ans.valid);
    assert_int_equal(ans.cycle.in.cycle, 11U);
    assert_int_equal(ans.step_status, THMB_ERR_DESIRED);
    assert_int_equal(d.st.step_status[THMB_ERR_DESIRED], 1U);
    assert_int_equal(d.st.timed_out, 2U);
    assert_int_equal(d.st.cycles, 2U);
}

static void test_emcy_on_fault(void **state)
{
    (void)state;
    sender_t s = {{0U}};
    start(1U, 1U);
    uint32_t emcy = 0U;
    for (uint32_t c = 1U; c <= 10U; c++) {
        feed(&d, &s, 1U, c, (c >= 5U) ? 0.05f : 0.0f, all, 4U, true, &ans); /* encoder 1 offset from cycle 5 */
        emcy += count_id(&ans, THMB_FRAMES_EMCY_FRAME_ID, 1U);
    }
    assert_true(emcy >= 1U);
    assert_int_equal(thmb_tx_emcy_count(&d.tx), emcy);
    assert_int_equal(ans.out.joint[0].isolation, THMB_ISO_ENCODER);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_start),
        cmocka_unit_test(test_cycle_answered),
        cmocka_unit_test(test_telemetry_period),
        cmocka_unit_test(test_expiry),
        cmocka_unit_test(test_emcy_on_fault),
    };
    return cmocka_run_group_tests_name("thmb_daemon", tests, NULL, NULL);
}

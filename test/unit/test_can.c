/*
 * test_can.c - cmocka tests of the CAN layer: E2E (profile 11 golden vectors, classification), the E2E
 * offsets against the generated codec, cycle assembly and every reject reason (thmb_rx), the frame
 * builders with their range checks, signal by signal (thmb_tx), reason/class names, type sizes, COB-ID
 * allocation, the argument edges of every function, and a random-bytes robustness run.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <string.h>

#include "thmb_can.h"
#include "thmb_e2e.h"
#include "thmb_frames.h"
#include "thmb_rx.h"
#include "thmb_tx.h"

/* ---- helpers --------------------------------------------------------------------------------------- */

static void hex_to_bytes(const char *hex, uint8_t *out, size_t n)
{
    for (size_t i = 0U; i < n; i++) {
        unsigned v = 0U;
        for (size_t k = 0U; k < 2U; k++) {
            const char c = hex[2U * i + k];
            const unsigned d = (c >= 'a') ? (unsigned)(c - 'a' + 10) : (unsigned)(c - '0');
            v = (v << 4) | d;
        }
        out[i] = (uint8_t)v;
    }
}

/* Bitwise CRC-8 poly 0x1D (the reference the table is checked against). */
static uint8_t crc8_bitwise(const uint8_t *d, size_t n, uint8_t crc)
{
    for (size_t i = 0U; i < n; i++) {
        crc = (uint8_t)(crc ^ d[i]);
        for (int b = 0; b < 8; b++) {
            const uint32_t sh = (uint32_t)crc << 1U;
            crc = (uint8_t)(((crc & 0x80U) != 0U) ? (sh ^ 0x1DU) : sh);
        }
    }
    return crc;
}

typedef struct {
    uint8_t node;
    uint8_t counter[4]; /* desired, encoder, tacho, sync */
} sender_t;

static uint8_t next(sender_t *s, int k)
{
    const uint8_t c = s->counter[k];
    s->counter[k] = thmb_e2e_next_counter(c);
    return c;
}

static size_t mk_sync(sender_t *s, uint32_t cycle, uint8_t *buf)
{
    struct thmb_frames_sync_t m;
    memset(&m, 0, sizeof(m));
    m.cycle = cycle;
    const uint8_t c = next(s, 3);
    m.alive_counter = c;
    assert_int_equal(thmb_frames_sync_pack(buf, &m, 64U), 8);
    assert_int_equal(thmb_e2e_protect(buf, 8U, 0U, THMB_CAN_SYNC_ID, c), THMB_OK);
    return 8U;
}

static size_t mk_desired(sender_t *s, uint32_t cycle, const float q[3], const float qd[3], const float qdd[3],
                         uint8_t *buf)
{
    struct thmb_frames_desired_t m;
    memset(&m, 0, sizeof(m));
    m.cycle = cycle;
    m.q_des1 = q[0]; m.q_des2 = q[1]; m.q_des3 = q[2];
    m.qd_des1 = qd[0]; m.qd_des2 = qd[1]; m.qd_des3 = qd[2];
    m.qdd_des1 = qdd[0]; m.qdd_des2 = qdd[1]; m.qdd_des3 = qdd[2];
    const uint8_t c = next(s, 0);
    m.alive_counter = c;
    assert_int_equal(thmb_frames_desired_pack(buf, &m, 64U), 48);
    assert_int_equal(thmb_e2e_protect(buf, 48U, 0U, (uint16_t)thmb_can_cob_id(0x201U, s->node), c), THMB_OK);
    return 48U;
}

static size_t mk_sensor(sender_t *s, int enc, uint32_t cycle, const float v[3], const uint8_t valid[3], uint8_t *buf)
{
    const uint8_t c = next(s, enc ? 1 : 2);
    if (enc) {
        struct thmb_frames_encoder_t m;
        memset(&m, 0, sizeof(m));
        m.cycle = cycle; m.alive_counter = c;
        m.q_enc1 = v[0]; m.q_enc2 = v[1]; m.q_enc3 = v[2];
        m.valid1 = valid[0]; m.valid2 = valid[1]; m.valid3 = valid[2];
        assert_int_equal(thmb_frames_encoder_pack(buf, &m, 64U), 20);
        assert_int_equal(thmb_e2e_protect(buf, 20U, 0U, (uint16_t)thmb_can_cob_id(0x301U, s->node), c), THMB_OK);
    } else {
        struct thmb_frames_tacho_t m;
        memset(&m, 0, sizeof(m));
        m.cycle = cycle; m.alive_counter = c;
        m.qd_tach1 = v[0]; m.qd_tach2 = v[1]; m.qd_tach3 = v[2];
        m.valid1 = valid[0]; m.valid2 = valid[1]; m.valid3 = valid[2];
        assert_int_equal(thmb_frames_tacho_pack(buf, &m, 64U), 20);
        assert_int_equal(thmb_e2e_protect(buf, 20U, 0U, (uint16_t)thmb_can_cob_id(0x401U, s->node), c), THMB_OK);
    }
    return 20U;
}

static const float Q[3] = {0.1f, -0.2f, 0.3f};
static const float QD[3] = {1.0f, -2.0f, 3.5f};
static const float QDD[3] = {-10.0f, 20.0f, 0.25f};
static const float QE[3] = {0.1001f, -0.1999f, 0.2998f};
static const float QT[3] = {1.01f, -1.98f, 3.49f};
static const uint8_t ALL[3] = {1U, 1U, 1U};

/* Sends one complete, well-formed cycle; returns the verdict of the last frame; *c gets the closed cycle. */
static void send_cycle(thmb_rx_t *rx, sender_t *s, uint32_t cycle, thmb_rx_cycle_t *c)
{
    uint8_t b[64];
    size_t n = mk_sync(s, cycle, b);
    assert_int_equal(thmb_rx_frame(rx, 0x080U, b, n, c), THMB_CAN_ACCEPTED);
    n = mk_desired(s, cycle, Q, QD, QDD, b);
    assert_int_equal(thmb_rx_frame(rx, thmb_can_cob_id(0x201U, s->node), b, n, c), THMB_CAN_ACCEPTED);
    assert_false(c->valid);
    n = mk_sensor(s, 1, cycle, QE, ALL, b);
    assert_int_equal(thmb_rx_frame(rx, thmb_can_cob_id(0x301U, s->node), b, n, c), THMB_CAN_ACCEPTED);
    n = mk_sensor(s, 0, cycle, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(rx, thmb_can_cob_id(0x401U, s->node), b, n, c), THMB_CAN_ACCEPTED);
}

/* ---- E2E --------------------------------------------------------------------------------------------- */

static void test_crc8_table_and_check(void **state)
{
    (void)state;
    for (unsigned i = 0U; i < 256U; i++) {
        const uint8_t b = (uint8_t)i;
        assert_int_equal(thmb_e2e_crc8(&b, 1U, 0U), crc8_bitwise(&b, 1U, 0U));
    }
    const uint8_t chk[9] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
    assert_int_equal(thmb_e2e_crc8(chk, 9U, 0x00U), 0x37U); /* CRC-8/GSM-A check value */
    assert_int_equal(thmb_e2e_crc8(NULL, 5U, 0x42U), 0x42U);
}

static void test_p11_golden_vector(void **state)
{
    (void)state;
    /* can-and-harness.md section 4: DataID 0x0123, payload _ 01 11 22 33 44 55 66 -> CRC 0x80 */
    uint8_t f[8] = {0x00U, 0x00U, 0x11U, 0x22U, 0x33U, 0x44U, 0x55U, 0x66U};
    assert_int_equal(thmb_e2e_protect(f, 8U, 0U, 0x0123U, 1U), THMB_OK);
    const uint8_t want[8] = {0x80U, 0x01U, 0x11U, 0x22U, 0x33U, 0x44U, 0x55U, 0x66U};
    assert_memory_equal(f, want, 8U);
    assert_int_equal(thmb_e2e_p11_crc(want, 8U, 0U, 0x0123U), 0x80U);
}

static void test_p11_autosar_e2e_vectors(void **state)
{
    (void)state;
    /* Frames protected by autosar-e2e 1.0.0 e2e_p11_protect(d, data_id, offset=off) (test/py regenerates
     * and compares them), counter 7: lengths 20/64/8/48 and header offsets 0 and 6. */
    static const struct {
        size_t n, off;
        uint16_t id;
        const char *hex;
    } v[] = {
        {20U, 0U, 0x0301U, "ef77769f39d8644199c0e5bdbcfbc85b37ce91cb"},
        {64U, 0U, 0x0181U,
         "9317c1b0ea6b44f130436dd729fe69bd9e8ceba6a07d1dec25b1b087efe26c07ff0d21d7db0b33777738a5c674d37ff1"
         "36eac13f553223a63841460d3b6aa1e6"},
        {8U, 6U, 0x0081U, "8d682728f6101b17"},
        {48U, 0U, 0x0205U,
         "3dd72d5fa2e81478007152dea8651f3fce59796168e9338b87fe1a1a45cfed925923d43f99735b0320db2ebba29a7b37"},
    };
    for (size_t i = 0U; i < sizeof(v) / sizeof(v[0]); i++) {
        uint8_t f[64];
        hex_to_bytes(v[i].hex, f, v[i].n);
        const uint8_t crc = f[v[i].off];
        assert_int_equal(thmb_e2e_p11_crc(f, v[i].n, v[i].off, v[i].id), crc);
        f[v[i].off] = 0U;
        assert_int_equal(thmb_e2e_protect(f, v[i].n, v[i].off, v[i].id, 7U), THMB_OK);
        assert_int_equal(f[v[i].off], crc);
        thmb_e2e_rx_t st;
        thmb_e2e_rx_init(&st);
        assert_int_equal(thmb_e2e_check(&st, f, v[i].n, v[i].n, v[i].off, v[i].id), THMB_E2E_OK);
        /* the DataID is part of the CRC: another identifier fails */
        thmb_e2e_rx_init(&st);
        assert_int_equal(thmb_e2e_check(&st, f, v[i].n, v[i].n, v[i].off, (uint16_t)(v[i].id + 1U)),
                         THMB_E2E_CRC_ERROR);
    }
}

static void test_e2e_counter_and_protect_args(void **state)
{
    (void)state;
    uint8_t c = 0U;
    for (int i = 0; i < 14; i++) {
        c = thmb_e2e_next_counter(c);
    }
    assert_int_equal(c, 14U);
    assert_int_equal(thmb_e2e_next_counter(14U), 0U);
    assert_int_equal(thmb_e2e_next_counter(15U), 0U);
    uint8_t f[8] = {0};
    assert_int_equal(thmb_e2e_protect(f, 8U, 0U, 1U, 15U), THMB_ERR_RANGE);
    assert_int_equal(thmb_e2e_protect(f, 8U, 7U, 1U, 1U), THMB_ERR_RANGE);
    assert_int_equal(thmb_e2e_protect(f, 1U, 0U, 1U, 1U), THMB_ERR_RANGE);
    assert_int_equal(thmb_e2e_protect(NULL, 8U, 0U, 1U, 1U), THMB_ERR_NULL);
    assert_int_equal(thmb_e2e_p11_crc(f, 8U, 7U, 1U), 0U);
    f[1] = 0xA0U; /* the high nibble of the counter byte is kept */
    assert_int_equal(thmb_e2e_protect(f, 8U, 0U, 1U, 3U), THMB_OK);
    assert_int_equal(f[1], 0xA3U);
    assert_string_equal(thmb_e2e_class_name(THMB_E2E_WRONG_SEQUENCE), "WRONG_SEQUENCE");
    assert_string_equal(thmb_e2e_class_name(99), "UNKNOWN");
}

static thmb_e2e_class_t chk(thmb_e2e_rx_t *st, uint8_t counter)
{
    uint8_t f[8] = {0U, 0U, 1U, 2U, 3U, 4U, 5U, 6U};
    (void)thmb_e2e_protect(f, 8U, 0U, 0x0301U, counter);
    return thmb_e2e_check(st, f, 8U, 8U, 0U, 0x0301U);
}

static void test_e2e_classification(void **state)
{
    (void)state;
    thmb_e2e_rx_t st;
    thmb_e2e_rx_init(&st);
    assert_int_equal(chk(&st, 9U), THMB_E2E_OK);              /* first frame: any counter */
    assert_int_equal(chk(&st, 9U), THMB_E2E_REPEATED);
    assert_int_equal(chk(&st, 10U), THMB_E2E_OK);
    assert_int_equal(chk(&st, 13U), THMB_E2E_OK);             /* delta 3: two lost, still OK */
    assert_int_equal(chk(&st, 2U), THMB_E2E_WRONG_SEQUENCE);  /* 13 -> 2: delta 4 */
    assert_int_equal(chk(&st, 3U), THMB_E2E_OK);              /* re-synchronised */
    assert_int_equal(chk(&st, 2U), THMB_E2E_WRONG_SEQUENCE);  /* out of order: delta 14 */
    assert_int_equal(chk(&st, 3U), THMB_E2E_OK);
    assert_int_equal(chk(&st, 14U), THMB_E2E_WRONG_SEQUENCE);
    assert_int_equal(chk(&st, 0U), THMB_E2E_OK);              /* wrap 14 -> 0 */
    /* CRC error: state unchanged */
    uint8_t f[8] = {0U, 0U, 1U, 2U, 3U, 4U, 5U, 6U};
    (void)thmb_e2e_protect(f, 8U, 0U, 0x0301U, 1U);
    f[5] ^= 0x10U;
    assert_int_equal(thmb_e2e_check(&st, f, 8U, 8U, 0U, 0x0301U), THMB_E2E_CRC_ERROR);
    assert_int_equal(st.last_counter, 0U);
    /* counter 15 with a matching CRC is invalid */
    uint8_t g[8] = {0U, 0x0FU, 1U, 2U, 3U, 4U, 5U, 6U};
    g[0] = thmb_e2e_p11_crc(g, 8U, 0U, 0x0301U);
    assert_int_equal(thmb_e2e_check(&st, g, 8U, 8U, 0U, 0x0301U), THMB_E2E_CRC_ERROR);
    /* length errors */
    assert_int_equal(thmb_e2e_check(&st, f, 7U, 8U, 0U, 0x0301U), THMB_E2E_LENGTH_ERROR);
    assert_int_equal(thmb_e2e_check(&st, NULL, 8U, 8U, 0U, 0x0301U), THMB_E2E_LENGTH_ERROR);
    assert_int_equal(thmb_e2e_check(NULL, f, 8U, 8U, 0U, 0x0301U), THMB_E2E_LENGTH_ERROR);
    assert_int_equal(thmb_e2e_check(&st, f, 1U, 1U, 0U, 0x0301U), THMB_E2E_LENGTH_ERROR);
    assert_int_equal(chk(&st, 1U), THMB_E2E_OK);
}

/* Each message's Crc/AliveCounter signals sit where thmb_rx/thmb_tx put the E2E header. */
static void test_e2e_offsets_match_dbc(void **state)
{
    (void)state;
    uint8_t b[64];
#define CHECK_OFF(msg, len, off)                                                  \
    do {                                                                          \
        struct thmb_frames_##msg##_t m;                                           \
        memset(&m, 0, sizeof(m));                                                 \
        m.crc = 0xA5U;                                                            \
        m.alive_counter = 0x0EU;                                                  \
        memset(b, 0, sizeof(b));                                                  \
        assert_int_equal(thmb_frames_##msg##_pack(b, &m, sizeof(b)), (len));      \
        assert_int_equal(b[(off)], 0xA5U);                                        \
        assert_int_equal(b[(off) + 1U], 0x0EU);                                   \
        for (size_t i = 0U; i < (len); i++) {                                     \
            if ((i != (off)) && (i != (off) + 1U)) {                              \
                assert_int_equal(b[i], 0U);                                       \
            }                                                                     \
        }                                                                         \
    } while (0)
    CHECK_OFF(sync, 8U, 0U);
    CHECK_OFF(desired, 48U, 0U);
    CHECK_OFF(encoder, 20U, 0U);
    CHECK_OFF(tacho, 20U, 0U);
    CHECK_OFF(status, 64U, 0U);
    CHECK_OFF(telemetry_j1, 64U, 0U);
    CHECK_OFF(telemetry_j2, 64U, 0U);
    CHECK_OFF(telemetry_j3, 64U, 0U);
    CHECK_OFF(emcy, 8U, 6U);
    CHECK_OFF(heartbeat, 8U, 6U);
#undef CHECK_OFF
}

/* ---- rx ---------------------------------------------------------------------------------------------- */

static void test_rx_init_and_ids(void **state)
{
    (void)state;
    thmb_rx_t rx;
    assert_int_equal(thmb_rx_init(NULL, 1U), THMB_ERR_NULL);
    assert_int_equal(thmb_rx_init(&rx, 0U), THMB_ERR_RANGE);
    assert_int_equal(thmb_rx_init(&rx, 128U), THMB_ERR_RANGE);
    assert_int_equal(thmb_rx_init(&rx, 5U), THMB_OK);
    assert_int_equal(thmb_rx_kind_of(&rx, 0x080U), THMB_RX_SYNC);
    assert_int_equal(thmb_rx_kind_of(&rx, 0x205U), THMB_RX_DESIRED);
    assert_int_equal(thmb_rx_kind_of(&rx, 0x305U), THMB_RX_ENCODER);
    assert_int_equal(thmb_rx_kind_of(&rx, 0x405U), THMB_RX_TACHO);
    assert_int_equal(thmb_rx_kind_of(&rx, 0x201U), THMB_RX_KINDS);
    assert_int_equal(thmb_rx_kind_of(&rx, 0x185U), THMB_RX_KINDS);
    assert_int_equal(thmb_can_cob_id(0x181U, 127U), 0x1FFU);
    assert_int_equal(thmb_can_cob_id(0x080U, 9U), 0x080U);
    assert_false(thmb_rx_is_open(&rx));
    assert_string_equal(thmb_can_reason_name(THMB_CAN_REJ_EARLY), "EARLY");
    assert_string_equal(thmb_can_reason_name(-1), "UNKNOWN");
}

static void test_rx_assembles_a_cycle(void **state)
{
    (void)state;
    thmb_rx_t rx;
    sender_t s = {5U, {0}};
    thmb_rx_cycle_t c;
    assert_int_equal(thmb_rx_init(&rx, 5U), THMB_OK);
    send_cycle(&rx, &s, 41U, &c);
    assert_true(c.valid);
    assert_false(c.timed_out);
    assert_true(c.desired_ok);
    assert_int_equal(c.missing, 0U);
    assert_int_equal(c.in.cycle, 41U);
    for (int j = 0; j < 3; j++) {
        assert_memory_equal(&c.in.q_des[j], &Q[j], sizeof(float));
        assert_memory_equal(&c.in.qd_des[j], &QD[j], sizeof(float));
        assert_memory_equal(&c.in.qdd_des[j], &QDD[j], sizeof(float));
        assert_memory_equal(&c.in.q_enc[j], &QE[j], sizeof(float));
        assert_memory_equal(&c.in.qd_tach[j], &QT[j], sizeof(float));
        assert_true(c.in.enc_valid[j]);
        assert_true(c.in.tach_valid[j]);
    }
    assert_false(thmb_rx_is_open(&rx));
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_ACCEPTED), 4U);
    /* 200 more cycles: every one closes complete, counters wrap without complaint */
    for (uint32_t k = 42U; k < 242U; k++) {
        send_cycle(&rx, &s, k, &c);
        assert_true(c.valid);
        assert_int_equal(c.in.cycle, k);
    }
    uint32_t cnt[THMB_CAN_REASONS];
    assert_int_equal(thmb_rx_get_counters(&rx, cnt), THMB_OK);
    assert_int_equal(cnt[THMB_CAN_ACCEPTED], 804U);
    for (int r = 1; r < (int)THMB_CAN_REASONS; r++) {
        assert_int_equal(cnt[r], 0U);
    }
    assert_int_equal(thmb_rx_get_counters(NULL, cnt), THMB_ERR_NULL);
    assert_int_equal(thmb_rx_counter(&rx, 99), 0U);
}

static void test_rx_reject_reasons(void **state)
{
    (void)state;
    thmb_rx_t rx;
    sender_t s = {1U, {0}};
    thmb_rx_cycle_t c;
    uint8_t b[64];
    size_t n;
    assert_int_equal(thmb_rx_init(&rx, 1U), THMB_OK);

    /* before any SYNC: EARLY */
    n = mk_sensor(&s, 1, 7U, QE, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_REJ_EARLY);
    n = mk_sync(&s, 10U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_false(c.valid);
    assert_true(thmb_rx_is_open(&rx));
    /* unknown ids: another function code of this node, another node, an out-of-range id */
    assert_int_equal(thmb_rx_frame(&rx, 0x601U, b, 8U, &c), THMB_CAN_REJ_UNKNOWN_ID);
    assert_int_equal(thmb_rx_frame(&rx, 0x302U, b, 20U, &c), THMB_CAN_REJ_UNKNOWN_ID);
    assert_int_equal(thmb_rx_frame(&rx, 0x1FFFFFFFU, b, 8U, &c), THMB_CAN_REJ_UNKNOWN_ID);
    /* wrong DLC */
    n = mk_desired(&s, 10U, Q, QD, QDD, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, 64U, &c), THMB_CAN_REJ_LENGTH);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, 8U, &c), THMB_CAN_REJ_LENGTH);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, 0U, &c), THMB_CAN_REJ_LENGTH);
    /* bad CRC */
    b[20] ^= 0x01U;
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_CRC);
    b[20] ^= 0x01U;
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_ACCEPTED);
    /* the same frame again: repeated counter */
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_REPEATED);
    /* a new counter for a kind already filled: duplicate */
    n = mk_desired(&s, 10U, Q, QD, QDD, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_DUPLICATE);
    /* NaN, Inf and out-of-range in valid-flagged values: the whole frame is rejected */
    float bad[3] = {QE[0], NAN, QE[2]};
    n = mk_sensor(&s, 1, 10U, bad, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_REJ_NONFINITE);
    bad[1] = INFINITY;
    n = mk_sensor(&s, 1, 10U, bad, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_REJ_NONFINITE);
    bad[1] = 2000.0f; /* DBC range of QEnc is +-1000 rad */
    n = mk_sensor(&s, 1, 10U, bad, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_REJ_RANGE);
    const float dbad[3] = {0.0f, 0.0f, NAN};
    n = mk_desired(&s, 11U, Q, QD, dbad, b); /* wrong cycle is checked before the payload */
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_EARLY);
    /* a NaN in a joint flagged invalid by the sender is passed through, not rejected */
    const uint8_t v2[3] = {1U, 0U, 1U};
    bad[1] = NAN;
    n = mk_sensor(&s, 1, 10U, bad, v2, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_false(c.valid);
    /* a tacho frame of a future cycle: EARLY (its counter still sets the E2E state) */
    n = mk_sensor(&s, 0, 12U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_EARLY);
    /* a counter jump of 4 (3 frames lost): sequence error */
    s.counter[2] = (uint8_t)((s.counter[2] + 3U) % 15U);
    n = mk_sensor(&s, 0, 10U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_SEQUENCE);
    /* out of order: an older counter */
    s.counter[2] = (uint8_t)((s.counter[2] + 12U) % 15U);
    n = mk_sensor(&s, 0, 10U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_SEQUENCE);
    /* the next in-sequence frame completes the cycle */
    n = mk_sensor(&s, 0, 10U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_true(c.valid);
    assert_false(c.timed_out);
    assert_true(c.in.enc_valid[0]);
    assert_false(c.in.enc_valid[1]);
    assert_true(isnan(c.in.q_enc[1]));
    assert_true(c.in.enc_valid[2]);
    /* after close: a frame of that cycle is LATE, and so is an older one */
    n = mk_sensor(&s, 0, 10U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_LATE);
    n = mk_sensor(&s, 0, 9U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_LATE);
    /* a SYNC for the cycle just closed is a duplicate */
    n = mk_sync(&s, 10U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_REJ_DUPLICATE);
    /* NULLs */
    assert_int_equal(thmb_rx_frame(NULL, 0x080U, b, n, &c), THMB_CAN_REJ_LENGTH);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, NULL, n, &c), THMB_CAN_REJ_LENGTH);

    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_UNKNOWN_ID), 3U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_LENGTH), 3U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_CRC), 1U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_REPEATED), 1U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_SEQUENCE), 2U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_NONFINITE), 2U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_RANGE), 1U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_LATE), 2U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_EARLY), 3U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_DUPLICATE), 2U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_MISSING), 0U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_ACCEPTED), 4U);
}

static void test_rx_staleness_and_expire(void **state)
{
    (void)state;
    thmb_rx_t rx;
    sender_t s = {1U, {0}};
    thmb_rx_cycle_t c;
    uint8_t b[64];
    size_t n;
    assert_int_equal(thmb_rx_init(&rx, 1U), THMB_OK);
    assert_false(thmb_rx_expire(&rx, &c));
    assert_false(c.valid);
    /* cycle 1: only the encoder frame arrives, then the wait bound expires */
    n = mk_sync(&s, 1U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_ACCEPTED);
    n = mk_sensor(&s, 1, 1U, QE, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_true(thmb_rx_expire(&rx, &c));
    assert_true(c.valid);
    assert_true(c.timed_out);
    assert_false(c.desired_ok);
    assert_int_equal(c.missing, 2U);
    for (int j = 0; j < 3; j++) {
        assert_true(isnan(c.in.q_des[j]) && isnan(c.in.qd_des[j]) && isnan(c.in.qdd_des[j]));
        assert_true(c.in.enc_valid[j]);
        assert_false(c.in.tach_valid[j]);
    }
    assert_false(thmb_rx_expire(&rx, &c));
    /* cycle 2: nothing but SYNC; the next SYNC closes it as timed out */
    n = mk_sync(&s, 2U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_false(c.valid);
    n = mk_sync(&s, 3U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_true(c.valid);
    assert_int_equal(c.in.cycle, 2U);
    assert_true(c.timed_out);
    assert_int_equal(c.missing, 3U);
    /* the late frames of cycle 2 are LATE now; cycle 3 is open */
    n = mk_sensor(&s, 0, 2U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_LATE);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_MISSING), 5U);
    /* a SYNC repeating the open cycle is a duplicate and does not close it */
    n = mk_sync(&s, 3U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_REJ_DUPLICATE);
    assert_true(thmb_rx_is_open(&rx));
}

static void test_rx_restart_and_wrap(void **state)
{
    (void)state;
    thmb_rx_t rx;
    sender_t s = {1U, {0}};
    thmb_rx_cycle_t c;
    assert_int_equal(thmb_rx_init(&rx, 1U), THMB_OK);
    for (uint32_t k = 0xFFFFFFFEUL; k != 6U; k++) { /* the cycle counter wraps at 2^32 */
        send_cycle(&rx, &s, k, &c);
        assert_true(c.valid);
        assert_int_equal(c.in.cycle, k);
    }
    /* a restarted harness: cycle from 0, E2E counters from 0 -> the first frame of each identifier may be
     * a sequence error (here: counters were at 8, delta 7); the receiver re-synchronises */
    sender_t r = {1U, {0}};
    uint8_t b[64];
    size_t n = mk_sync(&r, 0U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_REJ_SEQUENCE);
    n = mk_sync(&r, 1U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_ACCEPTED);
    n = mk_desired(&r, 1U, Q, QD, QDD, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_SEQUENCE);
    n = mk_sensor(&r, 1, 1U, QE, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, &c), THMB_CAN_REJ_SEQUENCE);
    n = mk_sensor(&r, 0, 1U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, &c), THMB_CAN_REJ_SEQUENCE);
    send_cycle(&rx, &r, 2U, &c); /* closes cycle 1 (timed out) on its SYNC, then completes cycle 2 */
    assert_true(c.valid);
    assert_int_equal(c.in.cycle, 2U);
    assert_false(c.timed_out);
}

/* ---- tx ---------------------------------------------------------------------------------------------- */

static void fill_output(thmb_output_t *o, uint32_t cycle)
{
    memset(o, 0, sizeof(*o));
    o->cycle = cycle;
    o->flags = 0x0023U;
    for (int j = 0; j < 3; j++) {
        thmb_joint_out_t *jo = &o->joint[j];
        jo->enc.residual = 1.0e-4f * (float)(j + 1);
        jo->enc.lo = -2.5e-4f;
        jo->enc.hi = 3.5e-4f + (float)j;
        jo->enc.ratio = 0.4f;
        jo->enc.tests = (uint8_t)(j == 0 ? 0x03U : 0U);
        jo->enc.sample = (uint8_t)j;
        jo->enc.checked = true;
        jo->enc.fault = j == 0;
        jo->tach.residual = -0.01f;
        jo->tach.lo = -0.02f;
        jo->tach.hi = 0.02f;
        jo->tach.ratio = 0.5f;
        jo->tach.tests = 0x04U;
        jo->tach.sample = 4U;
        jo->tach.checked = j != 1;
        jo->tach.fault = false;
        jo->q_valid = 0.5f;
        jo->qd_valid = -0.75f;
        jo->q_unc = 1.0e-3f;
        jo->qd_unc = 2.0e-3f;
        jo->u = 12.5f;
        jo->f_bound = 13.5f + (float)j;
        jo->jerk = 1.0e4f;
        jo->isolation = (uint8_t)(j == 0 ? THMB_ISO_ENCODER : THMB_ISO_NONE);
    }
}

static void test_tx_frames_roundtrip(void **state)
{
    (void)state;
    thmb_tx_t tx;
    thmb_output_t o;
    thmb_rx_cycle_t cyc;
    thmb_diag_t d;
    thmb_can_frame_t f[THMB_TX_MAX_FRAMES];
    uint32_t cnt[THMB_CAN_REASONS];
    uint32_t n = 0U;
    memset(&cyc, 0, sizeof(cyc));
    memset(&d, 0, sizeof(d));
    for (uint32_t k = 0U; k < THMB_CAN_REASONS; k++) {
        cnt[k] = 1000U * k + 7U;
    }
    cyc.valid = true;
    cyc.in.cycle = 0xDEADBEEFUL;
    cyc.desired_ok = true;
    cyc.in.enc_valid[0] = true;
    cyc.in.tach_valid[2] = true;
    cyc.timed_out = true;
    d.cost_last = 1234U;
    d.cost_worst = 99999U;
    d.overruns = 3U;
    fill_output(&o, cyc.in.cycle);
    assert_int_equal(thmb_tx_init(&tx, 0U), THMB_ERR_RANGE);
    assert_int_equal(thmb_tx_init(&tx, 3U), THMB_OK);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(n, 5U); /* status, one EMCY (joint 1 -> ENCODER), 3 telemetry */
    assert_int_equal(f[0].id, 0x183U);
    assert_int_equal(f[1].id, 0x083U);
    assert_int_equal(f[2].id, 0x283U);
    assert_int_equal(f[3].id, 0x383U);
    assert_int_equal(f[4].id, 0x483U);
    for (uint32_t i = 0U; i < n; i++) {
        thmb_e2e_rx_t st;
        thmb_e2e_rx_init(&st);
        const size_t off = (f[i].id == 0x083U) ? 6U : 0U;
        assert_int_equal(thmb_e2e_check(&st, f[i].data, f[i].len, f[i].len, off, (uint16_t)f[i].id), THMB_E2E_OK);
    }
    struct thmb_frames_status_t s;
    assert_int_equal(thmb_frames_status_unpack(&s, f[0].data, f[0].len), 0);
    assert_int_equal(s.cycle, 0xDEADBEEFUL);
    assert_int_equal(s.step_status, 0U);
    assert_int_equal(s.flags, 0x0023U);
    assert_int_equal(s.desired_ok, 1U);
    assert_int_equal(s.enc_ok1, 1U);
    assert_int_equal(s.enc_ok2, 0U);
    assert_int_equal(s.tach_ok3, 1U);
    assert_int_equal(s.timed_out, 1U);
    assert_int_equal(s.isolation1, THMB_ISO_ENCODER);
    assert_int_equal(s.enc_fault1, 1U);
    assert_int_equal(s.enc_tests1, 3U);
    assert_int_equal(s.tach_tests2, 4U);
    assert_int_equal(s.enc_sample3, 2U);
    assert_int_equal(s.tach_sample1, 4U);
    assert_int_equal(s.tach_checked2, 0U);
    assert_int_equal(s.rej_unknown_id, 1007U);
    assert_int_equal(s.rej_duplicate, 10007U);
    assert_int_equal(s.missing, 11007U);
    assert_int_equal(s.cost_last_ns, 1234U);
    assert_int_equal(s.cost_worst_ns, 99999U);
    assert_int_equal(s.overruns, 3U);
    struct thmb_frames_emcy_t e;
    assert_int_equal(thmb_frames_emcy_unpack(&e, f[1].data, f[1].len), 0);
    assert_int_equal(e.error_code, THMB_EMCY_SENSOR_POSITION);
    assert_int_equal(e.error_register, THMB_EMCY_REGISTER);
    assert_int_equal(e.joint, 1U);
    assert_int_equal(e.sensor, THMB_ISO_ENCODER);
    assert_int_equal(e.cycle_low, 0xBEEFU);
    assert_int_equal(f[1].data[0], 0x20U); /* CiA 301: error code little-endian in bytes 0-1 */
    assert_int_equal(f[1].data[1], 0x73U);
    struct thmb_frames_telemetry_j2_t t;
    assert_int_equal(thmb_frames_telemetry_j2_unpack(&t, f[3].data, f[3].len), 0);
    assert_memory_equal(&t.enc_residual, &o.joint[1].enc.residual, sizeof(float));
    assert_memory_equal(&t.enc_hi, &o.joint[1].enc.hi, sizeof(float));
    assert_memory_equal(&t.u, &o.joint[1].u, sizeof(float));
    assert_memory_equal(&t.f_bound, &o.joint[1].f_bound, sizeof(float));
    assert_memory_equal(&t.jerk, &o.joint[1].jerk, sizeof(float));
    assert_int_equal(t.cycle_low, 0xBEEFU);
    /* counters are modulo 2^16 on the wire */
    cnt[THMB_CAN_REJ_CRC] = 0x12345U;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(thmb_frames_status_unpack(&s, f[0].data, f[0].len), 0);
    assert_int_equal(s.rej_crc, 0x2345U);

    /* next cycles, same isolation: no EMCY; counters advanced */
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(n, 4U);
    assert_int_equal(f[0].data[1] & 0x0FU, 2U);
    /* a refused step never raises an EMCY, even if isolation fields differ */
    o.joint[2].isolation = (uint8_t)THMB_ISO_TACHO;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_ERR_CYCLE_REPEAT, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(n, 4U);
    assert_int_equal(thmb_frames_status_unpack(&s, f[0].data, f[0].len), 0);
    assert_int_equal(s.step_status, THMB_ERR_CYCLE_REPEAT);
    /* joint 3 tacho isolated, joint 1 back to NONE (reset EMCY) */
    o.joint[0].isolation = (uint8_t)THMB_ISO_NONE;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(n, 6U);
    assert_int_equal(thmb_frames_emcy_unpack(&e, f[1].data, f[1].len), 0);
    assert_int_equal(e.error_code, THMB_EMCY_RESET);
    assert_int_equal(e.error_register, 0U);
    assert_int_equal(thmb_frames_emcy_unpack(&e, f[2].data, f[2].len), 0);
    assert_int_equal(e.error_code, THMB_EMCY_SENSOR_SPEED);
    assert_int_equal(e.joint, 3U);
    assert_int_equal(thmb_tx_emcy_count(&tx), 3U);
    /* joint 2 ESCALATED with the stop request, joint 1 lost: EMCY 0xFF01 (Sensor 5), StopRequest and Lost1 bits */
    o.joint[1].isolation = (uint8_t)THMB_ISO_ESCALATED;
    o.joint[0].lost = true;
    o.flags |= (uint32_t)THMB_FLAG_STOP_REQUEST;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(n, 5U);
    assert_int_equal(thmb_frames_status_unpack(&s, f[0].data, f[0].len), 0);
    assert_int_equal(s.isolation2, THMB_ISO_ESCALATED);
    assert_int_equal(s.stop_request, 1U);
    assert_int_equal(s.lost1, 1U);
    assert_int_equal(s.lost2, 0U);
    assert_int_equal(s.lost3, 0U);
    assert_true((s.flags & THMB_FLAG_STOP_REQUEST) != 0U);
    assert_int_equal(thmb_frames_emcy_unpack(&e, f[1].data, f[1].len), 0);
    assert_int_equal(e.error_code, THMB_EMCY_STOP_REQUEST);
    assert_int_equal(e.error_register, THMB_EMCY_REGISTER);
    assert_int_equal(e.joint, 2U);
    assert_int_equal(e.sensor, THMB_ISO_ESCALATED);
    assert_int_equal(thmb_tx_emcy_count(&tx), 4U);
}

static void test_tx_range_checks(void **state)
{
    (void)state;
    thmb_tx_t tx;
    thmb_output_t o;
    thmb_rx_cycle_t cyc;
    thmb_diag_t d;
    thmb_can_frame_t f[THMB_TX_MAX_FRAMES];
    uint32_t cnt[THMB_CAN_REASONS] = {0};
    uint32_t n = 0U;
    memset(&cyc, 0, sizeof(cyc));
    memset(&d, 0, sizeof(d));
    assert_int_equal(thmb_tx_init(&tx, 1U), THMB_OK);
    fill_output(&o, 5U);
    o.joint[0].isolation = 0U;
    o.joint[1].enc.tests = 0x10U; /* 5 bits in a 4-bit signal */
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
    assert_int_equal(n, 3U); /* status left out, telemetry built */
    assert_int_equal(f[0].id, 0x281U);
    fill_output(&o, 5U);
    o.joint[0].isolation = 0U;
    o.flags = 0x10000U;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
    assert_int_equal(n, 3U);
    fill_output(&o, 5U);
    o.joint[0].isolation = 0U;
    o.joint[2].tach.lo = NAN;
    o.joint[1].u = INFINITY;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
    assert_int_equal(n, 2U); /* status + telemetry J1 */
    assert_int_equal(f[1].id, 0x281U);
    fill_output(&o, 5U);
    o.joint[0].isolation = 7U;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
    assert_int_equal(n, 3U); /* no status, no EMCY with sensor 7 */
    assert_int_equal(thmb_tx_cycle(&tx, (thmb_status_t)300, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
    assert_int_equal(thmb_tx_cycle(NULL, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_NULL);
    thmb_tx_t bad;
    memset(&bad, 0, sizeof(bad));
    assert_int_equal(thmb_tx_cycle(&bad, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_NOT_INIT);
    assert_int_equal(n, 0U);
    /* heartbeat */
    assert_int_equal(thmb_tx_heartbeat(&tx, THMB_HB_BOOTUP, &f[0]), THMB_OK);
    assert_int_equal(f[0].id, 0x701U);
    assert_int_equal(f[0].len, 8U);
    assert_int_equal(f[0].data[0], 0U);
    assert_int_equal(thmb_tx_heartbeat(&tx, 200U, &f[0]), THMB_ERR_RANGE);
    assert_int_equal(thmb_tx_heartbeat(&bad, 5U, &f[0]), THMB_ERR_NOT_INIT);
    assert_int_equal(thmb_tx_heartbeat(&tx, 5U, NULL), THMB_ERR_NULL);
}

/* ---- robustness ---------------------------------------------------------------------------------------- */

static uint32_t lcg(uint32_t *s)
{
    *s = (*s * 1664525U) + 1013904223U;
    return *s >> 8;
}

static void test_rx_random_bytes(void **state)
{
    (void)state;
    thmb_rx_t rx;
    thmb_rx_cycle_t c;
    uint8_t b[64];
    uint32_t seed = 12345U;
    static const uint32_t ids[] = {0x080U, 0x201U, 0x301U, 0x401U, 0x181U, 0x601U, 0x7FFU, 0x000U};
    const uint32_t N = 200000U;
    uint32_t closed = 0U;
    assert_int_equal(thmb_rx_init(&rx, 1U), THMB_OK);
    for (uint32_t i = 0U; i < N; i++) {
        const uint32_t r = lcg(&seed);
        const uint32_t id = ids[r % 8U];
        size_t len = (size_t)(lcg(&seed) % 65U);
        if ((r & 0x100U) != 0U) { /* half of the time the right length, to reach the CRC check */
            len = (id == 0x080U) ? 8U : (id == 0x201U) ? 48U : 20U;
        }
        for (size_t k = 0U; k < len; k++) {
            b[k] = (uint8_t)lcg(&seed);
        }
        (void)thmb_rx_frame(&rx, id, b, len, &c);
        closed += c.valid ? 1U : 0U;
        if ((i % 1000U) == 0U) {
            closed += thmb_rx_expire(&rx, &c) ? 1U : 0U;
        }
    }
    uint32_t cnt[THMB_CAN_REASONS];
    (void)thmb_rx_get_counters(&rx, cnt);
    uint32_t sum = 0U;
    for (uint32_t k = 0U; k < THMB_CAN_MISSING; k++) {
        sum += cnt[k];
    }
    assert_int_equal(sum, N); /* every frame got exactly one verdict */
    assert_true(cnt[THMB_CAN_REJ_CRC] > N / 4U);
    (void)closed;
}

/* ---- names, sizes, identifiers, argument edges (docs/coverage.md) ------------------------------------------ */

static void test_names_sizes_cob_ids(void **state)
{
    (void)state;
    static const char *const reasons[THMB_CAN_REASONS] = {"ACCEPTED", "UNKNOWN_ID", "LENGTH", "CRC", "REPEATED",
                                                          "SEQUENCE", "NONFINITE", "RANGE", "LATE", "EARLY",
                                                          "DUPLICATE", "MISSING"};
    for (int r = 0; r < (int)THMB_CAN_REASONS; r++) {
        assert_string_equal(thmb_can_reason_name(r), reasons[r]);
    }
    assert_string_equal(thmb_can_reason_name((int)THMB_CAN_REASONS), "UNKNOWN");
    assert_string_equal(thmb_can_reason_name(1000), "UNKNOWN");
    static const char *const classes[6] = {"OK", "REPEATED", "WRONG_SEQUENCE", "CRC_ERROR", "LENGTH_ERROR", "MISSING"};
    for (int k = 0; k < 6; k++) {
        assert_string_equal(thmb_e2e_class_name(k), classes[k]);
    }
    assert_string_equal(thmb_e2e_class_name(-1), "UNKNOWN");
    /* the sizes a binding allocates (host/thmb_host/can_transport.py) */
    assert_int_equal(thmb_can_sizeof(0), sizeof(thmb_rx_t));
    assert_int_equal(thmb_can_sizeof(1), sizeof(thmb_tx_t));
    assert_int_equal(thmb_can_sizeof(2), sizeof(thmb_rx_cycle_t));
    assert_int_equal(thmb_can_sizeof(3), sizeof(thmb_can_frame_t));
    assert_int_equal(thmb_can_sizeof(4), 0U);
    assert_int_equal(thmb_can_sizeof(-1), 0U);
    /* CiA 301 allocation: function code kept, node bits replaced; SYNC not node-addressed; 11 bits only */
    assert_int_equal(thmb_can_cob_id(0x181U, 1U), 0x181U);
    assert_int_equal(thmb_can_cob_id(0x181U, 0x42U), 0x1C2U);
    assert_int_equal(thmb_can_cob_id(0x701U, 127U), 0x77FU);
    assert_int_equal(thmb_can_cob_id(0x080U, 127U), 0x080U);
    assert_int_equal(thmb_can_cob_id(0x880U, 5U), 0x080U);  /* bit 11 dropped first: SYNC */
    assert_int_equal(thmb_can_cob_id(0x1201U, 5U), 0x205U); /* only the 11-bit identifier */
    assert_int_equal(thmb_can_cob_id(0x201U, 0x85U), 0x205U); /* node masked to its 7 bits */
}

static void test_e2e_argument_edges(void **state)
{
    (void)state;
    uint8_t f[8] = {0U, 3U, 1U, 2U, 3U, 4U, 5U, 6U};
    assert_int_equal(thmb_e2e_p11_crc(NULL, 8U, 0U, 0x0301U), 0U);
    assert_int_equal(thmb_e2e_p11_crc(f, 1U, 0U, 0x0301U), 0U);
    assert_int_equal(thmb_e2e_p11_crc(f, 0U, 0U, 0x0301U), 0U);
    thmb_e2e_rx_init(NULL); /* ignored */
    thmb_e2e_rx_t st;
    thmb_e2e_rx_init(&st);
    assert_int_equal(thmb_e2e_protect(f, 8U, 0U, 0x0301U, 3U), THMB_OK);
    /* a header offset past the end of a frame of the expected length */
    assert_int_equal(thmb_e2e_check(&st, f, 8U, 8U, 7U, 0x0301U), THMB_E2E_LENGTH_ERROR);
    assert_false(st.have_last);
    assert_int_equal(thmb_e2e_check(&st, f, 8U, 8U, 0U, 0x0301U), THMB_E2E_OK);
    assert_true(st.have_last);
    assert_int_equal(st.last_counter, 3U);
}

static void test_rx_argument_edges(void **state)
{
    (void)state;
    thmb_rx_t rx;
    thmb_rx_t raw;
    memset(&raw, 0, sizeof(raw)); /* never initialised */
    thmb_rx_cycle_t c;
    uint8_t b[64];
    sender_t s = {1U, {0}};
    size_t n = mk_sync(&s, 1U, b);
    assert_int_equal(thmb_rx_kind_of(NULL, 0x080U), THMB_RX_KINDS);
    assert_int_equal(thmb_rx_kind_of(&raw, 0x080U), THMB_RX_KINDS);
    c.valid = true;
    assert_int_equal(thmb_rx_frame(&raw, 0x080U, b, n, &c), THMB_CAN_REJ_LENGTH);
    assert_false(c.valid);
    assert_int_equal(thmb_rx_frame(&raw, 0x080U, b, n, NULL), THMB_CAN_REJ_LENGTH);
    assert_false(thmb_rx_is_open(NULL));
    assert_false(thmb_rx_is_open(&raw));
    assert_false(thmb_rx_expire(NULL, &c));
    assert_false(c.valid);
    assert_false(thmb_rx_expire(&raw, &c));
    assert_int_equal(thmb_rx_counter(NULL, 0), 0U);

    /* the same assembly without a `closed` argument: cycles still close, every frame is counted */
    assert_int_equal(thmb_rx_init(&rx, 1U), THMB_OK);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, NULL), THMB_CAN_ACCEPTED);
    assert_false(thmb_rx_expire(&rx, NULL)); /* nowhere to put it: the cycle stays open */
    assert_true(thmb_rx_is_open(&rx));
    n = mk_sync(&s, 2U, b); /* closes cycle 1 (timed out) into nowhere */
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, NULL), THMB_CAN_ACCEPTED);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_MISSING), 3U);
    n = mk_desired(&s, 2U, Q, QD, QDD, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, NULL), THMB_CAN_ACCEPTED);
    n = mk_sensor(&s, 1, 2U, QE, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x301U, b, n, NULL), THMB_CAN_ACCEPTED);
    n = mk_sensor(&s, 0, 2U, QT, ALL, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x401U, b, n, NULL), THMB_CAN_ACCEPTED);
    assert_false(thmb_rx_is_open(&rx)); /* complete: closed */
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_ACCEPTED), 5U);
    assert_int_equal(thmb_rx_counter(&rx, -1), 0U);
    assert_int_equal(thmb_rx_get_counters(&rx, NULL), THMB_ERR_NULL);

    /* Desired frames: NaN/Inf and out-of-range values, each position; NaN outranks a range error */
    n = mk_sync(&s, 3U, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x080U, b, n, &c), THMB_CAN_ACCEPTED);
    for (int which = 0; which < 9; which++) {
        float q[3], qd[3], qdd[3];
        memcpy(q, Q, sizeof(q));
        memcpy(qd, QD, sizeof(qd));
        memcpy(qdd, QDD, sizeof(qdd));
        float *const v[3] = {q, qd, qdd};
        const float over[3] = {1000.5f, -1001.0f, 1.5e5f}; /* DBC ranges +-1000, +-1000, +-1e5 */
        v[which / 3][which % 3] = over[which / 3];
        n = mk_desired(&s, 3U, q, qd, qdd, b);
        assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_RANGE);
        v[which / 3][which % 3] = ((which & 1) != 0) ? NAN : -INFINITY;
        n = mk_desired(&s, 3U, q, qd, qdd, b);
        assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_NONFINITE);
        v[(which / 3 + 1) % 3][which % 3] = over[(which / 3 + 1) % 3];
        n = mk_desired(&s, 3U, q, qd, qdd, b);
        assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_REJ_NONFINITE);
    }
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_RANGE), 9U);
    assert_int_equal(thmb_rx_counter(&rx, THMB_CAN_REJ_NONFINITE), 18U);
    /* none of them was stored: the good frame is still accepted for cycle 3 */
    n = mk_desired(&s, 3U, Q, QD, QDD, b);
    assert_int_equal(thmb_rx_frame(&rx, 0x201U, b, n, &c), THMB_CAN_ACCEPTED);
    assert_true(thmb_rx_expire(&rx, &c));
    assert_true(c.desired_ok);
    assert_memory_equal(c.in.qdd_des, QDD, sizeof(QDD));
}

static void test_tx_argument_edges(void **state)
{
    (void)state;
    thmb_tx_t tx;
    thmb_output_t o;
    thmb_rx_cycle_t cyc;
    thmb_diag_t d;
    thmb_can_frame_t f[THMB_TX_MAX_FRAMES];
    uint32_t cnt[THMB_CAN_REASONS] = {0};
    uint32_t n = 99U;
    memset(&cyc, 0, sizeof(cyc));
    memset(&d, 0, sizeof(d));
    assert_int_equal(thmb_tx_init(NULL, 1U), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_init(&tx, 128U), THMB_ERR_RANGE);
    assert_int_equal(thmb_tx_init(&tx, 2U), THMB_OK);
    fill_output(&o, 9U);
    o.joint[0].isolation = 0U;
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, NULL, &cyc, cnt, &d, f, &n), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, NULL, cnt, &d, f, &n), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, NULL, &d, f, &n), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, NULL, f, &n), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, NULL, &n), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, NULL), THMB_ERR_NULL);
    assert_int_equal(n, 99U); /* untouched */
    assert_int_equal(thmb_tx_heartbeat(NULL, 5U, &f[0]), THMB_ERR_NULL);
    assert_int_equal(thmb_tx_emcy_count(NULL), 0U);
    /* a status code that does not fit the 8-bit StepStatus: the Status frame is left out */
    assert_int_equal(thmb_tx_cycle(&tx, (thmb_status_t)-1, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
    assert_int_equal(n, 3U);
    assert_int_equal(f[0].id, 0x282U);
    assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
    assert_int_equal(n, 4U);

    /* every narrow Status signal out of its DBC range, one at a time: Status left out, Telemetry still sent */
    for (int j = 0; j < 3; j++) {
        for (int sig = 0; sig < 4; sig++) {
            fill_output(&o, 9U);
            o.joint[0].isolation = 0U;
            thmb_joint_out_t *jo = &o.joint[j];
            switch (sig) {
            case 0: jo->enc.tests = 16U; break;  /* 4-bit signal */
            case 1: jo->tach.tests = 0x80U; break;
            case 2: jo->enc.sample = 5U; break;  /* range 0..4 */
            default: jo->tach.sample = 15U; break;
            }
            assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
            assert_int_equal(n, 3U);
            for (uint32_t k = 0U; k < n; k++) {
                assert_true(f[k].id != 0x182U); /* no Status */
            }
        }
        /* an isolation outside 0..5: no Status, and its EMCY (sensor out of range) is not sent either; the
         * new value is remembered, so the return to NONE raises a reset EMCY */
        fill_output(&o, 9U);
        o.joint[0].isolation = 0U;
        o.joint[j].isolation = 6U;
        const uint32_t emcy0 = thmb_tx_emcy_count(&tx);
        assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
        assert_int_equal(n, 3U);
        assert_int_equal(thmb_tx_emcy_count(&tx), emcy0);
        o.joint[j].isolation = 0U;
        assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_OK);
        assert_int_equal(n, 5U); /* Status, the reset EMCY, 3 Telemetry */
        assert_int_equal(thmb_tx_emcy_count(&tx), emcy0 + 1U);
    }

    /* every Telemetry value NaN or infinite, one at a time: only that joint's frame is left out */
    for (int j = 0; j < 3; j++) {
        for (int v = 0; v < 15; v++) {
            fill_output(&o, 9U);
            o.joint[0].isolation = 0U;
            thmb_joint_out_t *jo = &o.joint[j];
            float *const val[15] = {&jo->enc.residual, &jo->enc.lo,     &jo->enc.hi,    &jo->enc.ratio,
                                    &jo->tach.residual, &jo->tach.lo,   &jo->tach.hi,   &jo->tach.ratio,
                                    &jo->q_valid,       &jo->qd_valid,  &jo->q_unc,     &jo->qd_unc,
                                    &jo->u,             &jo->f_bound,   &jo->jerk};
            *val[v] = ((v & 1) != 0) ? NAN : INFINITY;
            assert_int_equal(thmb_tx_cycle(&tx, THMB_OK, &o, &cyc, cnt, &d, f, &n), THMB_ERR_RANGE);
            assert_int_equal(n, 3U); /* Status + the two other joints */
            assert_int_equal(f[0].id, 0x182U);
            for (uint32_t k = 1U; k < n; k++) {
                assert_true(f[k].id != thmb_can_cob_id(0x281U + 0x100U * (uint32_t)j, 2U));
            }
        }
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc8_table_and_check),
        cmocka_unit_test(test_p11_golden_vector),
        cmocka_unit_test(test_p11_autosar_e2e_vectors),
        cmocka_unit_test(test_e2e_counter_and_protect_args),
        cmocka_unit_test(test_e2e_classification),
        cmocka_unit_test(test_e2e_offsets_match_dbc),
        cmocka_unit_test(test_rx_init_and_ids),
        cmocka_unit_test(test_rx_assembles_a_cycle),
        cmocka_unit_test(test_rx_reject_reasons),
        cmocka_unit_test(test_rx_staleness_and_expire),
        cmocka_unit_test(test_rx_restart_and_wrap),
        cmocka_unit_test(test_tx_frames_roundtrip),
        cmocka_unit_test(test_tx_range_checks),
        cmocka_unit_test(test_rx_random_bytes),
        cmocka_unit_test(test_names_sizes_cob_ids),
        cmocka_unit_test(test_e2e_argument_edges),
        cmocka_unit_test(test_rx_argument_edges),
        cmocka_unit_test(test_tx_argument_edges),
    };
    return cmocka_run_group_tests_name("can", tests, NULL, NULL);
}

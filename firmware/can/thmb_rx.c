/*
 * thmb_rx.c - cycle assembly from received frames (contract in thmb_rx.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_rx.h"

#include <math.h>
#include <string.h>

#include <thmb_frames_map.h>

#if THMB_FMAP_NJ != THMB_NJ
#error "thmb_frames_map.h (the robot's frames) and thmb_robot.h (its model) disagree on the joint count"
#endif
#if THMB_FMAP_NODE_MAX > THMB_CAN_NODE_MAX
#error "THMB_FMAP_NODE_MAX above the CANopen node range"
#endif

#define RX_MAGIC 0x74685258UL /* "thRX" */
#define RX_GOT_ALL ((1U << THMB_RX_DATA_KINDS) - 1U) /* every data kind */
#define RX_GOT_DESIRED (RX_GOT_ALL & ~((1U << (uint32_t)THMB_RX_ENCODER) | (1U << (uint32_t)THMB_RX_TACHO)))
#define E2E_OFF 0U            /* E2E header offset of every received frame (test_can.c checks the DBC) */

/* Verdict of one float: finite first (NaN fails every range check), then the DBC range. */
static thmb_can_reason_t check_value(float v, bool in_range)
{
    thmb_can_reason_t r = THMB_CAN_ACCEPTED;
    if (isfinite(v) == 0) {
        r = THMB_CAN_REJ_NONFINITE;
    } else if (!in_range) {
        r = THMB_CAN_REJ_RANGE;
    } else {
        r = THMB_CAN_ACCEPTED;
    }
    return r;
}

/* Keeps the first rejection of a frame. */
static thmb_can_reason_t first_reject(thmb_can_reason_t acc, thmb_can_reason_t r)
{
    return (acc != THMB_CAN_ACCEPTED) ? acc : r;
}

/* Desired part (0 .. THMB_FMAP_DESIRED_PARTS - 1) of a Desired kind. */
static uint32_t desired_part(thmb_rx_kind_t kind)
{
#if THMB_FMAP_DESIRED_PARTS > 1U
    return (kind == THMB_RX_DESIRED2) ? 1U : 0U;
#else
    (void)kind;
    return 0U;
#endif
}

thmb_status_t thmb_rx_init(thmb_rx_t *rx, uint8_t node)
{
    /* DBC identifiers (written for node 1) in thmb_rx_kind_t order */
    static const uint32_t rx_dbc_ids[THMB_RX_KINDS] = {
        THMB_FRAMES_DESIRED_FRAME_ID, THMB_FRAMES_ENCODER_FRAME_ID, THMB_FRAMES_TACHO_FRAME_ID,
#if THMB_FMAP_DESIRED_PARTS > 1U
        THMB_FRAMES_DESIRED2_FRAME_ID,
#endif
        THMB_FRAMES_SYNC_FRAME_ID};
    thmb_status_t st = THMB_OK;
    if (rx == NULL) {
        st = THMB_ERR_NULL;
    } else if ((node < THMB_CAN_NODE_MIN) || (node > THMB_FMAP_NODE_MAX)) {
        st = THMB_ERR_RANGE;
    } else {
        (void)memset(rx, 0, sizeof(*rx));
        for (uint32_t k = 0U; k < (uint32_t)THMB_RX_KINDS; k++) {
            thmb_e2e_rx_init(&rx->e2e[k]);
            rx->ids[k] = thmb_can_cob_id(rx_dbc_ids[k], node);
        }
        rx->node = node;
        rx->magic = RX_MAGIC;
    }
    return st;
}

/* MISRA-DEVIATION(Rule 8.7): thmb_rx_kind_of() is public API (thmb_rx.h): the application, the unit tests and
 * the fuzz harness classify identifiers with it; that the analysed program calls it only from this file does
 * not make it private. */
/* cppcheck-suppress misra-c2012-8.7 */
thmb_rx_kind_t thmb_rx_kind_of(const thmb_rx_t *rx, uint32_t id)
{
    thmb_rx_kind_t kind = THMB_RX_KINDS;
    if ((rx != NULL) && (rx->magic == RX_MAGIC)) {
        for (uint32_t k = 0U; k < (uint32_t)THMB_RX_KINDS; k++) {
            if (rx->ids[k] == id) {
                kind = (thmb_rx_kind_t)k;
            }
        }
    }
    return kind;
}

/* Closes the open cycle into *closed (if not NULL). */
static void close_cycle(thmb_rx_t *rx, bool timed_out, thmb_rx_cycle_t *closed)
{
    uint8_t missing = 0U;
    for (uint32_t k = 0U; k < THMB_RX_DATA_KINDS; k++) {
        if ((rx->got & (1U << k)) == 0U) {
            missing++;
        }
    }
    rx->counters[THMB_CAN_MISSING] += missing;
    const bool desired_ok = (rx->got & RX_GOT_DESIRED) == RX_GOT_DESIRED;
    if (!desired_ok) {
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            rx->in.q_des[j] = NAN;
            rx->in.qd_des[j] = NAN;
            rx->in.qdd_des[j] = NAN;
        }
    }
    rx->in.cycle = rx->cycle;
    if (closed != NULL) {
        closed->valid = true;
        closed->desired_ok = desired_ok;
        closed->timed_out = timed_out;
        closed->missing = missing;
        closed->in = rx->in;
    }
    rx->open = false;
    rx->have_closed = true;
    rx->last_closed = rx->cycle;
}

/* Opens cycle `cycle`: every sensor invalid and 0 until its frame arrives. */
static void open_cycle(thmb_rx_t *rx, uint32_t cycle)
{
    (void)memset(&rx->in, 0, sizeof(rx->in));
    rx->in.cycle = cycle;
    rx->cycle = cycle;
    rx->got = 0U;
    rx->open = true;
    rx->have_sync = true;
}

static thmb_can_reason_t rx_sync(thmb_rx_t *rx, const uint8_t *data, size_t len, thmb_rx_cycle_t *closed)
{
    struct thmb_frames_sync_t m;
    thmb_can_reason_t r = THMB_CAN_ACCEPTED;
    (void)thmb_frames_sync_unpack(&m, data, len);
    if ((rx->open && (m.cycle == rx->cycle)) || (rx->have_closed && (m.cycle == rx->last_closed))) {
        r = THMB_CAN_REJ_DUPLICATE;
    } else {
        if (rx->open) {
            close_cycle(rx, true, closed);
        }
        open_cycle(rx, m.cycle);
    }
    return r;
}

/* Cycle verdict of a data frame of `kind` carrying `cycle`. */
static thmb_can_reason_t cycle_verdict(const thmb_rx_t *rx, thmb_rx_kind_t kind, uint32_t cycle)
{
    thmb_can_reason_t r = THMB_CAN_ACCEPTED;
    if (!rx->have_sync) {
        r = THMB_CAN_REJ_EARLY;
    } else {
        /* Serial-number order: the sign of the 32-bit difference (wraps correctly at 2^32). */
        const uint32_t d = cycle - rx->cycle;
        if (d == 0U) {
            if (!rx->open) {
                r = THMB_CAN_REJ_LATE;
            } else if ((rx->got & (1U << (uint32_t)kind)) != 0U) {
                r = THMB_CAN_REJ_DUPLICATE;
            } else {
                r = THMB_CAN_ACCEPTED;
            }
        } else if (d >= 0x80000000UL) {
            r = THMB_CAN_REJ_LATE;
        } else {
            r = THMB_CAN_REJ_EARLY;
        }
    }
    return r;
}

/* A Desired frame (part 0 or 1) fills the desired values of the joints it carries. */
static thmb_can_reason_t rx_desired(thmb_rx_t *rx, thmb_rx_kind_t kind, const uint8_t *data, size_t len)
{
    thmb_fmap_desired_t d;
    thmb_fmap_desired_unpack(desired_part(kind), data, len, &d);
    thmb_can_reason_t r = cycle_verdict(rx, kind, d.cycle);
    if (r == THMB_CAN_ACCEPTED) {
        thmb_can_reason_t nonfinite = THMB_CAN_ACCEPTED;
        thmb_can_reason_t range = THMB_CAN_ACCEPTED;
        for (uint32_t i = 0U; i < d.count; i++) {
            const thmb_can_reason_t v[3] = {check_value(d.q[i], d.q_ok[i]), check_value(d.qd[i], d.qd_ok[i]),
                                            check_value(d.qdd[i], d.qdd_ok[i])};
            for (uint32_t k = 0U; k < 3U; k++) {
                if (v[k] == THMB_CAN_REJ_NONFINITE) {
                    nonfinite = THMB_CAN_REJ_NONFINITE;
                } else if (v[k] == THMB_CAN_REJ_RANGE) {
                    range = THMB_CAN_REJ_RANGE;
                } else {
                    /* accepted value */
                }
            }
        }
        /* NaN/Inf outranks a range violation in the same frame. */
        r = first_reject(nonfinite, range);
        if (r == THMB_CAN_ACCEPTED) {
            for (uint32_t i = 0U; (i < d.count) && ((d.first + i) < (uint32_t)THMB_NJ); i++) {
                rx->in.q_des[d.first + i] = d.q[i];
                rx->in.qd_des[d.first + i] = d.qd[i];
                rx->in.qdd_des[d.first + i] = d.qdd[i];
            }
            rx->got = (uint8_t)(rx->got | (1U << (uint32_t)kind));
        }
    }
    return r;
}

/* Encoder and Tacho share one layout shape: a Valid bit and a float32 value per joint. */
static thmb_can_reason_t rx_sensor(thmb_rx_t *rx, thmb_rx_kind_t kind, uint32_t cycle, const uint8_t valid[THMB_NJ],
                                   const float v[THMB_NJ], const bool in_range[THMB_NJ])
{
    thmb_can_reason_t r = cycle_verdict(rx, kind, cycle);
    if (r == THMB_CAN_ACCEPTED) {
        thmb_can_reason_t nonfinite = THMB_CAN_ACCEPTED;
        thmb_can_reason_t range = THMB_CAN_ACCEPTED;
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            if (valid[j] != 0U) {
                const thmb_can_reason_t c = check_value(v[j], in_range[j]);
                if (c == THMB_CAN_REJ_NONFINITE) {
                    nonfinite = c;
                } else if (c == THMB_CAN_REJ_RANGE) {
                    range = c;
                } else {
                    /* accepted value */
                }
            }
        }
        r = first_reject(nonfinite, range);
        if (r == THMB_CAN_ACCEPTED) {
            for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
                if (kind == THMB_RX_ENCODER) {
                    rx->in.q_enc[j] = v[j];
                    rx->in.enc_valid[j] = valid[j] != 0U;
                } else {
                    rx->in.qd_tach[j] = v[j];
                    rx->in.tach_valid[j] = valid[j] != 0U;
                }
            }
            rx->got = (uint8_t)(rx->got | (1U << (uint32_t)kind));
        }
    }
    return r;
}

static thmb_can_reason_t rx_encoder(thmb_rx_t *rx, const uint8_t *data, size_t len)
{
    thmb_fmap_sensor_t m;
    thmb_fmap_encoder_unpack(data, len, &m);
    return rx_sensor(rx, THMB_RX_ENCODER, m.cycle, m.valid, m.v, m.ok);
}

static thmb_can_reason_t rx_tacho(thmb_rx_t *rx, const uint8_t *data, size_t len)
{
    thmb_fmap_sensor_t m;
    thmb_fmap_tacho_unpack(data, len, &m);
    return rx_sensor(rx, THMB_RX_TACHO, m.cycle, m.valid, m.v, m.ok);
}

static thmb_can_reason_t e2e_verdict(thmb_e2e_class_t cls)
{
    thmb_can_reason_t r = THMB_CAN_ACCEPTED;
    switch (cls) {
    case THMB_E2E_OK: r = THMB_CAN_ACCEPTED; break;
    case THMB_E2E_REPEATED: r = THMB_CAN_REJ_REPEATED; break;
    case THMB_E2E_WRONG_SEQUENCE: r = THMB_CAN_REJ_SEQUENCE; break;
    case THMB_E2E_CRC_ERROR: r = THMB_CAN_REJ_CRC; break;
    case THMB_E2E_LENGTH_ERROR: r = THMB_CAN_REJ_LENGTH; break;
    case THMB_E2E_MISSING: r = THMB_CAN_MISSING; break;
    default: r = THMB_CAN_REJ_CRC; break;
    }
    return r;
}

thmb_can_reason_t thmb_rx_frame(thmb_rx_t *rx, uint32_t id, const uint8_t *data, size_t len,
                                thmb_rx_cycle_t *closed)
{
    /* DBC lengths in thmb_rx_kind_t order */
    static const size_t rx_dbc_lens[THMB_RX_KINDS] = {
        THMB_FRAMES_DESIRED_LENGTH, THMB_FRAMES_ENCODER_LENGTH, THMB_FRAMES_TACHO_LENGTH,
#if THMB_FMAP_DESIRED_PARTS > 1U
        THMB_FRAMES_DESIRED2_LENGTH,
#endif
        THMB_FRAMES_SYNC_LENGTH};
    thmb_can_reason_t r = THMB_CAN_ACCEPTED;
    if (closed != NULL) {
        closed->valid = false;
    }
    if ((rx == NULL) || (data == NULL) || (rx->magic != RX_MAGIC)) {
        r = THMB_CAN_REJ_LENGTH;
    } else {
        const thmb_rx_kind_t kind = thmb_rx_kind_of(rx, id);
        if (kind == THMB_RX_KINDS) {
            r = THMB_CAN_REJ_UNKNOWN_ID;
        } else if (len != rx_dbc_lens[kind]) {
            r = THMB_CAN_REJ_LENGTH;
        } else {
            r = e2e_verdict(thmb_e2e_check(&rx->e2e[kind], data, len, rx_dbc_lens[kind], E2E_OFF,
                                           (uint16_t)rx->ids[kind]));
        }
        if (r == THMB_CAN_ACCEPTED) {
            if (kind == THMB_RX_SYNC) {
                r = rx_sync(rx, data, len, closed);
            } else if (kind == THMB_RX_ENCODER) {
                r = rx_encoder(rx, data, len);
            } else if (kind == THMB_RX_TACHO) {
                r = rx_tacho(rx, data, len);
            } else {
                r = rx_desired(rx, kind, data, len); /* THMB_RX_DESIRED or THMB_RX_DESIRED2 */
            }
        }
        rx->counters[r]++;
        if ((r == THMB_CAN_ACCEPTED) && (kind != THMB_RX_SYNC) && (rx->got == RX_GOT_ALL)) {
            close_cycle(rx, false, closed);
        }
    }
    return r;
}

bool thmb_rx_expire(thmb_rx_t *rx, thmb_rx_cycle_t *closed)
{
    bool did = false;
    if (closed != NULL) {
        closed->valid = false;
    }
    if ((rx != NULL) && (closed != NULL) && (rx->magic == RX_MAGIC) && rx->open) {
        close_cycle(rx, true, closed);
        did = true;
    }
    return did;
}

bool thmb_rx_is_open(const thmb_rx_t *rx)
{
    return (rx != NULL) && (rx->magic == RX_MAGIC) && rx->open;
}

uint32_t thmb_rx_counter(const thmb_rx_t *rx, int reason)
{
    uint32_t n = 0U;
    if ((rx != NULL) && (reason >= 0) && (reason < (int)THMB_CAN_REASONS)) {
        n = rx->counters[reason];
    }
    return n;
}

thmb_status_t thmb_rx_get_counters(const thmb_rx_t *rx, uint32_t counters[THMB_CAN_REASONS])
{
    thmb_status_t st = THMB_OK;
    if ((rx == NULL) || (counters == NULL)) {
        st = THMB_ERR_NULL;
    } else {
        for (uint32_t k = 0U; k < (uint32_t)THMB_CAN_REASONS; k++) {
            counters[k] = rx->counters[k];
        }
    }
    return st;
}

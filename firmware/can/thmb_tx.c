/*
 * thmb_tx.c - Status / EMCY / Telemetry / Heartbeat frame builders (contract in thmb_tx.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_tx.h"

#include <string.h>

#include "thmb_e2e.h"
#include <thmb_frames_map.h>

#define TX_MAGIC 0x74685458UL /* "thTX" */
#define E2E_OFF_PDO 0U        /* E2E header offset of Status and Telemetry */
#define E2E_OFF_TAIL 6U       /* E2E header offset of EMCY and Heartbeat (bytes 6-7) */
#define TEL_VALUES THMB_FMAP_TEL_VALUES /* float32 signals of a Telemetry frame */

thmb_status_t thmb_tx_init(thmb_tx_t *tx, uint8_t node)
{
    thmb_status_t st = THMB_OK;
    if (tx == NULL) {
        st = THMB_ERR_NULL;
    } else if ((node < THMB_CAN_NODE_MIN) || (node > THMB_FMAP_NODE_MAX)) {
        st = THMB_ERR_RANGE;
    } else {
        (void)memset(tx, 0, sizeof(*tx));
        tx->ids[THMB_TX_STATUS] = thmb_can_cob_id(THMB_FRAMES_STATUS_FRAME_ID, node);
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            tx->ids[(uint32_t)THMB_TX_TELEMETRY_J1 + j] = thmb_can_cob_id(thmb_fmap_telemetry_id[j], node);
        }
        tx->ids[THMB_TX_EMCY] = thmb_can_cob_id(THMB_FRAMES_EMCY_FRAME_ID, node);
        tx->ids[THMB_TX_HEARTBEAT] = thmb_can_cob_id(THMB_FRAMES_HEARTBEAT_FRAME_ID, node);
        for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
            tx->iso[j] = (uint8_t)THMB_ISO_NONE;
        }
        tx->node = node;
        tx->magic = TX_MAGIC;
    }
    return st;
}

/* Takes the next alive counter of `kind`. */
static uint8_t take_counter(thmb_tx_t *tx, thmb_tx_kind_t kind)
{
    const uint8_t c = tx->counter[kind];
    tx->counter[kind] = thmb_e2e_next_counter(c);
    return c;
}

/* E2E-protects a packed frame of `len` bytes and finishes *f. */
static thmb_status_t finish(thmb_tx_t *tx, thmb_tx_kind_t kind, int packed, size_t len, size_t off,
                            uint8_t counter, thmb_can_frame_t *f)
{
    thmb_status_t st = THMB_ERR_RANGE;
    if ((packed >= 0) && ((size_t)packed == len)) {
        f->id = tx->ids[kind];
        f->len = (uint8_t)len;
        st = thmb_e2e_protect(f->data, len, off, (uint16_t)f->id, counter);
    }
    return st;
}

/* true when a status code fits the 8-bit StepStatus signal (a parameter, not the enum: arm-none-eabi-gcc
 * uses -fshort-enums, where a direct comparison of the enum is "always true" under -Wtype-limits). */
static bool status_fits(int32_t s)
{
    return (s >= 0) && (s <= 255);
}

static uint8_t bit(bool b)
{
    return b ? 1U : 0U;
}

static uint16_t low16(uint32_t v)
{
    return (uint16_t)(v & 0xFFFFU);
}

static thmb_status_t build_status(thmb_tx_t *tx, thmb_status_t step_status, const thmb_output_t *out,
                                  const thmb_rx_cycle_t *cyc, const uint32_t c[THMB_CAN_REASONS],
                                  const thmb_diag_t *diag, thmb_can_frame_t *f)
{
    struct thmb_frames_status_t m;
    thmb_status_t st = THMB_OK;
    const thmb_joint_out_t *jo = out->joint;
    (void)memset(&m, 0, sizeof(m));
    m.cycle = cyc->in.cycle;
    m.desired_ok = bit(cyc->desired_ok);
    m.timed_out = bit(cyc->timed_out);
    bool joints_ok = true;
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        const thmb_fmap_status_joint_t sj = {
            .enc_ok = bit(cyc->in.enc_valid[j]),      .tach_ok = bit(cyc->in.tach_valid[j]),
            .isolation = jo[j].isolation,             .enc_fault = bit(jo[j].enc.fault),
            .tach_fault = bit(jo[j].tach.fault),      .enc_checked = bit(jo[j].enc.checked),
            .tach_checked = bit(jo[j].tach.checked),  .lost = bit(jo[j].lost),
            .enc_tests = jo[j].enc.tests,             .tach_tests = jo[j].tach.tests,
            .enc_sample = jo[j].enc.sample,           .tach_sample = jo[j].tach.sample};
        if (!thmb_fmap_status_joint(&m, j, &sj)) {
            joints_ok = false;
        }
    }
    m.stop_request = bit((out->flags & (uint32_t)THMB_FLAG_STOP_REQUEST) != 0U);
    /* 16-bit wrapping counters on the wire (the receiver differences consecutive Status frames). */
    m.rej_unknown_id = low16(c[THMB_CAN_REJ_UNKNOWN_ID]);
    m.rej_length = low16(c[THMB_CAN_REJ_LENGTH]);
    m.rej_crc = low16(c[THMB_CAN_REJ_CRC]);
    m.rej_repeated = low16(c[THMB_CAN_REJ_REPEATED]);
    m.rej_sequence = low16(c[THMB_CAN_REJ_SEQUENCE]);
    m.rej_nonfinite = low16(c[THMB_CAN_REJ_NONFINITE]);
    m.rej_range = low16(c[THMB_CAN_REJ_RANGE]);
    m.rej_late = low16(c[THMB_CAN_REJ_LATE]);
    m.rej_early = low16(c[THMB_CAN_REJ_EARLY]);
    m.rej_duplicate = low16(c[THMB_CAN_REJ_DUPLICATE]);
    m.missing = low16(c[THMB_CAN_MISSING]);
    m.cost_last_ns = diag->cost_last;
    m.cost_worst_ns = diag->cost_worst;
    m.overruns = diag->overruns;
    /* Range checks of every signal narrower than its struct member (the pack only masks). */
    /* Range checks of every signal narrower than its struct member (the pack only masks); the joints' in
     * thmb_fmap_status_joint(). */
    const bool ok = status_fits((int32_t)step_status) && (out->flags <= 0xFFFFU) && joints_ok;
    if (!ok) {
        st = THMB_ERR_RANGE;
    } else {
        m.step_status = (uint8_t)step_status;
        m.flags = (uint16_t)out->flags;
        const uint8_t counter = take_counter(tx, THMB_TX_STATUS);
        m.alive_counter = counter;
        const int n = thmb_frames_status_pack(f->data, &m, sizeof(f->data));
        st = finish(tx, THMB_TX_STATUS, n, THMB_FRAMES_STATUS_LENGTH, E2E_OFF_PDO, counter, f);
    }
    return st;
}

/* The TEL_VALUES float32 Telemetry values of one joint, in DBC order. */
static void tel_values(const thmb_joint_out_t *jo, float v[TEL_VALUES])
{
    v[0] = jo->enc.residual;
    v[1] = jo->enc.lo;
    v[2] = jo->enc.hi;
    v[3] = jo->enc.ratio;
    v[4] = jo->tach.residual;
    v[5] = jo->tach.lo;
    v[6] = jo->tach.hi;
    v[7] = jo->tach.ratio;
    v[8] = jo->q_valid;
    v[9] = jo->qd_valid;
    v[10] = jo->q_unc;
    v[11] = jo->qd_unc;
    v[12] = jo->u;
    v[13] = jo->f_bound;
    v[14] = jo->jerk;
}

/* The Telemetry frame of joint j (0-based). */
static thmb_status_t build_tel(thmb_tx_t *tx, uint32_t cycle, uint32_t j, const thmb_joint_out_t *jo,
                               thmb_can_frame_t *f)
{
    float v[TEL_VALUES];
    thmb_status_t st = THMB_ERR_RANGE;
    tel_values(jo, v);
    if (thmb_fmap_telemetry_in_range(j, v)) {
        const uint32_t k = (uint32_t)THMB_TX_TELEMETRY_J1 + j;
        const thmb_tx_kind_t kind = (thmb_tx_kind_t)k;
        const uint8_t counter = take_counter(tx, kind);
        const int n = thmb_fmap_telemetry_pack(j, f->data, sizeof(f->data), low16(cycle), counter, v);
        st = finish(tx, kind, n, thmb_fmap_telemetry_len[j], E2E_OFF_PDO, counter, f);
    }
    return st;
}

/* EMCY error code of a new isolation state. */
static uint16_t emcy_code(uint8_t iso)
{
    uint16_t code = THMB_EMCY_SENSOR;
    if (iso == (uint8_t)THMB_ISO_NONE) {
        code = THMB_EMCY_RESET;
    } else if (iso == (uint8_t)THMB_ISO_ENCODER) {
        code = THMB_EMCY_SENSOR_POSITION;
    } else if (iso == (uint8_t)THMB_ISO_TACHO) {
        code = THMB_EMCY_SENSOR_SPEED;
    } else if (iso == (uint8_t)THMB_ISO_ESCALATED) {
        code = THMB_EMCY_STOP_REQUEST;
    } else {
        code = THMB_EMCY_SENSOR; /* PENDING, BOTH */
    }
    return code;
}

static thmb_status_t build_emcy(thmb_tx_t *tx, uint32_t cycle, uint32_t joint, uint8_t iso, thmb_can_frame_t *f)
{
    struct thmb_frames_emcy_t m;
    thmb_status_t st = THMB_ERR_RANGE;
    (void)memset(&m, 0, sizeof(m));
    m.error_code = emcy_code(iso);
    m.error_register = (iso == (uint8_t)THMB_ISO_NONE) ? 0U : THMB_EMCY_REGISTER;
    m.joint = (uint8_t)(joint + 1U);
    /* Sensor 0 = reset (isolation NONE); the DBC range 1..5 applies to detections. */
    m.sensor = iso;
    m.cycle_low = (uint16_t)(cycle & 0xFFFFU);
    if (thmb_frames_emcy_joint_is_in_range(m.joint) &&
        ((iso == (uint8_t)THMB_ISO_NONE) || thmb_frames_emcy_sensor_is_in_range(m.sensor))) {
        const uint8_t counter = take_counter(tx, THMB_TX_EMCY);
        m.alive_counter = counter;
        const int n = thmb_frames_emcy_pack(f->data, &m, sizeof(f->data));
        st = finish(tx, THMB_TX_EMCY, n, THMB_FRAMES_EMCY_LENGTH, E2E_OFF_TAIL, counter, f);
        if (st == THMB_OK) {
            tx->emcy_sent++;
        }
    }
    return st;
}

/* The cycle's Status frame into frames[*n] (*n counts it when built); false when it could not be built. */
static bool cycle_status(thmb_tx_t *tx, thmb_status_t step_status, const thmb_output_t *out,
                         const thmb_rx_cycle_t *cyc, const uint32_t rx_counters[THMB_CAN_REASONS],
                         const thmb_diag_t *diag, thmb_can_frame_t frames[THMB_TX_MAX_FRAMES], uint32_t *n)
{
    const bool ok = (build_status(tx, step_status, out, cyc, rx_counters, diag, &frames[*n]) == THMB_OK);
    if (ok) {
        (*n)++;
    }
    return ok;
}

/* One EMCY frame per joint whose isolation changed, from frames[*n] on (*n counts those built); the new
 * isolation is remembered either way. False when one could not be built. */
static bool cycle_emcys(thmb_tx_t *tx, uint32_t cycle, const thmb_output_t *out,
                        thmb_can_frame_t frames[THMB_TX_MAX_FRAMES], uint32_t *n)
{
    bool ok = true;
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        const uint8_t iso = out->joint[j].isolation;
        if (iso != tx->iso[j]) {
            if (build_emcy(tx, cycle, j, iso, &frames[*n]) == THMB_OK) {
                (*n)++;
            } else {
                ok = false;
            }
            tx->iso[j] = iso;
        }
    }
    return ok;
}

/* The Telemetry frames of every joint, from frames[*n] on (*n counts those built); false when one could not be
 * built. */
static bool cycle_telemetry(thmb_tx_t *tx, uint32_t cycle, const thmb_output_t *out,
                            thmb_can_frame_t frames[THMB_TX_MAX_FRAMES], uint32_t *n)
{
    bool ok = true;
    for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
        if (build_tel(tx, cycle, j, &out->joint[j], &frames[*n]) == THMB_OK) {
            (*n)++;
        } else {
            ok = false;
        }
    }
    return ok;
}

thmb_status_t thmb_tx_cycle(thmb_tx_t *tx, thmb_status_t step_status, const thmb_output_t *out,
                            const thmb_rx_cycle_t *cyc, const uint32_t rx_counters[THMB_CAN_REASONS],
                            const thmb_diag_t *diag, thmb_can_frame_t frames[THMB_TX_MAX_FRAMES],
                            uint32_t *n_frames)
{
    thmb_status_t st = THMB_OK;
    if ((tx == NULL) || (out == NULL) || (cyc == NULL) || (rx_counters == NULL) || (diag == NULL) ||
        (frames == NULL) || (n_frames == NULL)) {
        st = THMB_ERR_NULL;
    } else if (tx->magic != TX_MAGIC) {
        st = THMB_ERR_NOT_INIT;
        *n_frames = 0U;
    } else {
        uint32_t n = 0U;
        const uint32_t cycle = cyc->in.cycle;
        (void)memset(frames, 0, sizeof(thmb_can_frame_t) * THMB_TX_MAX_FRAMES);
        if (!cycle_status(tx, step_status, out, cyc, rx_counters, diag, frames, &n)) {
            st = THMB_ERR_RANGE;
        }
        if (step_status == THMB_OK) {
            if (!cycle_emcys(tx, cycle, out, frames, &n)) {
                st = THMB_ERR_RANGE;
            }
        }
        if (!cycle_telemetry(tx, cycle, out, frames, &n)) {
            st = THMB_ERR_RANGE;
        }
        *n_frames = n;
    }
    return st;
}

thmb_status_t thmb_tx_heartbeat(thmb_tx_t *tx, uint8_t state, thmb_can_frame_t *frame)
{
    thmb_status_t st = THMB_OK;
    if ((tx == NULL) || (frame == NULL)) {
        st = THMB_ERR_NULL;
    } else if (tx->magic != TX_MAGIC) {
        st = THMB_ERR_NOT_INIT;
    } else if (!thmb_frames_heartbeat_state_is_in_range(state)) {
        st = THMB_ERR_RANGE;
    } else {
        struct thmb_frames_heartbeat_t m;
        (void)memset(&m, 0, sizeof(m));
        (void)memset(frame, 0, sizeof(*frame));
        m.state = state;
        const uint8_t counter = take_counter(tx, THMB_TX_HEARTBEAT);
        m.alive_counter = counter;
        const int n = thmb_frames_heartbeat_pack(frame->data, &m, sizeof(frame->data));
        st = finish(tx, THMB_TX_HEARTBEAT, n, THMB_FRAMES_HEARTBEAT_LENGTH, E2E_OFF_TAIL, counter, frame);
    }
    return st;
}

uint32_t thmb_tx_emcy_count(const thmb_tx_t *tx)
{
    return (tx == NULL) ? 0U : tx->emcy_sent;
}

/*
 * fuzz_rx.c - libFuzzer harness (a): the CAN receive path, fed arbitrary identifiers, lengths and bytes:
 * thmb_rx_frame() (identifier filter, length, E2E CRC/counter, cycle assembly, generated unpack, payload
 * checks) and thmb_rx_expire(); every closed cycle then goes through thmb_step() (when the monitor is built
 * in: FUZZ_RX_MONITOR=1, set by mk/quality.mk once firmware/core/thmb_monitor.c exists), on a copy of one of the
 * monitors fuzz_monitor.h initialises once per process, and thmb_tx_cycle() (range check + generated pack + E2E
 * of the answer). A violated property calls abort(). The whole daemon loop (frames in, frames out) is
 * fuzz_daemon.c.
 *
 * Properties:
 *   R1  thmb_rx_frame() returns a verdict < THMB_CAN_MISSING; it never reads outside data[0..len-1] (the
 *       frame is an exact-size heap copy: ASan sees any overread); closed->valid only with a closed cycle.
 *   R2  counters add up: the verdict counters (0..10) sum to the frames fed, THMB_CAN_MISSING equals the sum
 *       of `missing` over the closed cycles, and each verdict counter grew by the number of its verdicts.
 *   R3  a closed cycle is sane: missing <= THMB_RX_DATA_KINDS; a valid-flagged encoder/tacho value is finite and inside the DBC
 *       range (|q| <= 1000 rad, |qd| <= 1000 rad/s, |qdd| <= 1e5 rad/s^2); desired_ok false => every desired
 *       value is NaN,
 *       desired_ok true => every desired value is finite and in range.
 *   R4  (monitor) thmb_step() on a closed cycle returns OK, CYCLE_REPEAT or DESIRED: CYCLE_REPEAT exactly when
 *       the cycle repeats the last one stepped (a warm table monitor has stepped already), else DESIRED whenever
 *       desired_ok is false; every output float is finite; a channel whose sample was flagged invalid by the
 *       receiver is reported INVALID or ISOLATED and does not become faulty in that step.
 *   R5  thmb_tx_cycle() returns OK or THMB_ERR_RANGE, at most THMB_TX_MAX_FRAMES frames, each with a length
 *       <= 64 and a valid E2E CRC; with a fuzzed thmb_output_t (arbitrary float bits) it still never has
 *       undefined behaviour (float-to-integer conversions are range-checked first).
 *
 * Input layout (little-endian; a short input reads as zeros):
 *   u8 node_sel   node = 1 + node_sel % 127; 255: node 0 (invalid: thmb_rx_init must refuse it)
 *   u8 mon_sel    the monitor: table entry mon_sel % FZ_ENTRIES of fuzz_monitor.h (FUZZ_RX_MONITOR=1 only)
 *   then per frame, until the input ends (at most 4000 frames):
 *   u8 ctl        bits 0-2: 0 SYNC, 1 Desired, 2 Encoder, 3 Tacho (this node), 4 a data frame of another
 *                 node, 5 u16 identifier (& 0x7FF), 6 u32 identifier (any value), 7 thmb_rx_expire()
 *                 bit 3: length = the DBC length of the kind (else u8: length % 65)
 *                 bit 4: stamp the harness cycle into bytes 2..5 (SYNC: the next cycle; data: the open one)
 *                 bit 5: E2E-protect the frame with the next alive counter of its identifier
 *                 bit 6: after a closed cycle, also call thmb_tx_cycle() with a fuzzed output (floats from
 *                        the input) instead of the monitor's
 *                 bit 7: payload from the input (len bytes) else a repeating pattern of one input byte
 */
#define FZ_HARNESS "fuzz_rx"
#include "fuzz_monitor.h"
#include "thmb_can.h"
#include "thmb_e2e.h"
#include "thmb_frames.h"
#include "thmb_rx.h"
#include "thmb_tx.h"

#ifndef FUZZ_RX_MONITOR
#define FUZZ_RX_MONITOR 0
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define CHECK(cond) CHECK_PROPERTY("fuzz_rx", cond)

#define MAX_FRAMES 4000
#define DBC_VALUE_MAX 1000.0f /* firmware/can/thmb.dbc: |q|, |qd| signals */
#define DBC_QDD_MAX 1.0e5f    /* firmware/can/thmb.dbc: |qdd| signals */

static bool in_range_of(float v, float max)
{
    return isfinite(v) && (fabsf(v) <= max);
}

static bool in_range(float v)
{
    return in_range_of(v, DBC_VALUE_MAX);
}

static void check_cycle(const thmb_rx_cycle_t *c)
{
    CHECK(c->missing <= THMB_RX_DATA_KINDS);
    for (int j = 0; j < THMB_NJ; j++) {
        if (c->in.enc_valid[j]) {
            CHECK(in_range(c->in.q_enc[j]));
        }
        if (c->in.tach_valid[j]) {
            CHECK(in_range(c->in.qd_tach[j]));
        }
        if (c->desired_ok) {
            CHECK(in_range(c->in.q_des[j]) && in_range(c->in.qd_des[j]) && in_range_of(c->in.qdd_des[j], DBC_QDD_MAX));
        } else {
            CHECK(isnan(c->in.q_des[j]) && isnan(c->in.qd_des[j]) && isnan(c->in.qdd_des[j]));
        }
    }
}

static void check_tx(thmb_status_t st, const thmb_can_frame_t *frames, uint32_t n)
{
    CHECK((st == THMB_OK) || (st == THMB_ERR_RANGE));
    CHECK(n <= THMB_TX_MAX_FRAMES);
    for (uint32_t i = 0U; i < n; i++) {
        CHECK(frames[i].len <= THMB_CAN_FD_MAX_LEN);
        CHECK(frames[i].len >= THMB_E2E_HEADER_LEN);
        /* E2E header at byte 0, except EMCY (0x080 + node) and Heartbeat (0x700 + node): byte 6 (thmb.dbc) */
        const uint32_t fn = frames[i].id & ~(uint32_t)THMB_CAN_NODE_MASK;
        const size_t off = ((fn == 0x080U) || (fn == 0x700U)) ? 6U : 0U;
        CHECK(frames[i].data[off] == thmb_e2e_p11_crc(frames[i].data, frames[i].len, off, (uint16_t)frames[i].id));
    }
}

#if FUZZ_RX_MONITOR
static void check_step(const thmb_rx_cycle_t *c, thmb_status_t st, const thmb_output_t *o, bool fault_prev[][2],
                       bool *have_last, uint32_t *last_cycle)
{
    CHECK((st == THMB_OK) || (st == THMB_ERR_CYCLE_REPEAT) || (st == THMB_ERR_DESIRED));
    const bool repeat = *have_last && (c->in.cycle == *last_cycle);
    CHECK((st == THMB_ERR_CYCLE_REPEAT) == repeat);
    if (!c->desired_ok && !repeat) {
        CHECK(st == THMB_ERR_DESIRED);
    }
    if (!repeat) {
        *have_last = true;
        *last_cycle = c->in.cycle;
    }
    for (int j = 0; j < THMB_NJ; j++) {
        const thmb_joint_out_t *jo = &o->joint[j];
        const thmb_channel_out_t *ch[2] = {&jo->enc, &jo->tach};
        const bool valid[2] = {c->in.enc_valid[j], c->in.tach_valid[j]};
        CHECK(isfinite(jo->q_valid) && isfinite(jo->qd_valid) && isfinite(jo->q_unc) && isfinite(jo->qd_unc) &&
              isfinite(jo->u));
        for (int s = 0; s < 2; s++) {
            CHECK(isfinite(ch[s]->residual) && isfinite(ch[s]->lo) && isfinite(ch[s]->hi) &&
                  isfinite(ch[s]->ratio));
            if (st == THMB_OK) {
                if (!valid[s]) {
                    CHECK((ch[s]->sample == (uint8_t)THMB_SAMPLE_INVALID) ||
                          (ch[s]->sample == (uint8_t)THMB_SAMPLE_ISOLATED));
                    CHECK(!(ch[s]->fault && !fault_prev[j][s]));
                }
                fault_prev[j][s] = ch[s]->fault;
            }
        }
    }
}
#endif

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader_t r = {data, size};
    static thmb_rx_t rx;
    static thmb_tx_t tx;
    static thmb_can_frame_t frames[THMB_TX_MAX_FRAMES];
    uint32_t verdicts[THMB_CAN_REASONS] = {0U};
    uint32_t fed = 0U;
    uint32_t missing = 0U;
    uint8_t alive[THMB_RX_KINDS] = {0U};
    uint32_t cycle = 0U;

    const uint8_t node_sel = rd_u8(&r);
    const uint8_t node = (node_sel == 255U) ? 0U : (uint8_t)(1U + (node_sel % 127U));
    const uint8_t mon_sel = rd_u8(&r);
    const thmb_status_t ist = thmb_rx_init(&rx, node);
    if (node == 0U) {
        CHECK(ist == THMB_ERR_RANGE);
        CHECK(thmb_tx_init(&tx, node) == THMB_ERR_RANGE);
        return 0;
    }
    CHECK(ist == THMB_OK);
    CHECK(thmb_tx_init(&tx, node) == THMB_OK);
    static const uint32_t dbc_ids[THMB_RX_KINDS] = {THMB_FRAMES_DESIRED_FRAME_ID, THMB_FRAMES_ENCODER_FRAME_ID,
                                                    THMB_FRAMES_TACHO_FRAME_ID, THMB_FRAMES_SYNC_FRAME_ID};
    const uint32_t ids[THMB_RX_KINDS] = {thmb_can_cob_id(dbc_ids[0], node), thmb_can_cob_id(dbc_ids[1], node),
                                         thmb_can_cob_id(dbc_ids[2], node), thmb_can_cob_id(dbc_ids[3], node)};
    static const size_t dbc_len[THMB_RX_KINDS] = {THMB_FRAMES_DESIRED_LENGTH, THMB_FRAMES_ENCODER_LENGTH,
                                                   THMB_FRAMES_TACHO_LENGTH, THMB_FRAMES_SYNC_LENGTH};
    static const thmb_rx_kind_t sel_kind[4] = {THMB_RX_SYNC, THMB_RX_DESIRED, THMB_RX_ENCODER, THMB_RX_TACHO};
    for (int k = 0; k < (int)THMB_RX_KINDS; k++) {
        CHECK(thmb_rx_kind_of(&rx, ids[k]) == (thmb_rx_kind_t)k);
    }

#if FUZZ_RX_MONITOR
    static thmb_t mon; /* a copy of the table entry per input */
    thmb_output_t out;
    bool fault_prev[THMB_NJ][2];
    const fz_entry_t *e = fz_entry(mon_sel);
    CHECK(e->init_ok);
    memcpy(&mon, &e->mon, sizeof mon);
    memcpy(fault_prev, e->fault, sizeof fault_prev);
    bool have_last = e->k0 > 0U; /* the monitor has stepped (warm): last_cycle is its last cycle */
    uint32_t last_cycle = e->next_cycle - 1U;
#else
    (void)mon_sel;
#endif

    for (int f = 0; (f < MAX_FRAMES) && (r.n > 0U); f++) {
        const uint8_t ctl = rd_u8(&r);
        thmb_rx_cycle_t closed;
        memset(&closed, 0xA5, sizeof closed);
        const unsigned sel = ctl & 7U;
        if (sel == 7U) {
            const bool open = thmb_rx_is_open(&rx);
            const bool did = thmb_rx_expire(&rx, &closed);
            CHECK(did == open);
            CHECK(closed.valid == did);
        } else {
            uint32_t id;
            thmb_rx_kind_t kind = THMB_RX_KINDS;
            if (sel < 4U) {
                kind = sel_kind[sel];
                id = ids[kind];
            } else if (sel == 4U) {
                const uint8_t other = (uint8_t)(1U + ((node + 1U + (rd_u8(&r) % 126U)) % 127U));
                id = thmb_can_cob_id(dbc_ids[rd_u8(&r) % THMB_RX_DATA_KINDS], other);
            } else if (sel == 5U) {
                id = (uint32_t)rd_u8(&r) | ((uint32_t)rd_u8(&r) << 8);
                id &= THMB_CAN_SFF_MASK;
            } else {
                id = rd_u32(&r);
            }
            const thmb_rx_kind_t k_of = thmb_rx_kind_of(&rx, id);
            size_t len;
            if ((ctl & 8U) != 0U) {
                len = (k_of < THMB_RX_KINDS) ? dbc_len[k_of] : (kind < THMB_RX_KINDS ? dbc_len[kind] : 8U);
            } else {
                len = rd_u8(&r) % (THMB_CAN_FD_MAX_LEN + 1U);
            }
            uint8_t *buf = malloc(len > 0U ? len : 1U); /* exact size: ASan catches any overread */
            CHECK(buf != NULL);
            if ((ctl & 128U) != 0U) {
                for (size_t i = 0U; i < len; i++) {
                    buf[i] = rd_u8(&r);
                }
            } else {
                memset(buf, rd_u8(&r), len);
            }
            if (((ctl & 16U) != 0U) && (len >= 6U)) {
                const uint32_t c = (k_of == THMB_RX_SYNC) ? cycle + 1U : cycle;
                for (unsigned i = 0U; i < 4U; i++) {
                    buf[2U + i] = (uint8_t)(c >> (8U * i));
                }
            }
            if (((ctl & 32U) != 0U) && (len >= THMB_E2E_HEADER_LEN)) {
                const unsigned a = (k_of < THMB_RX_KINDS) ? (unsigned)k_of : 0U;
                CHECK(thmb_e2e_protect(buf, len, 0U, (uint16_t)id, alive[a]) == THMB_OK);
                alive[a] = thmb_e2e_next_counter(alive[a]);
            }
            uint32_t frame_cycle = 0U;
            if (len >= 6U) {
                for (unsigned i = 0U; i < 4U; i++) {
                    frame_cycle |= (uint32_t)buf[2U + i] << (8U * i);
                }
            }
            const thmb_can_reason_t v = thmb_rx_frame(&rx, id, buf, len, &closed);
            free(buf);
            fed++;
            CHECK((unsigned)v < (unsigned)THMB_CAN_MISSING); /* R1 */
            verdicts[v]++;
            if ((v == THMB_CAN_ACCEPTED) && (k_of == THMB_RX_SYNC)) {
                cycle = frame_cycle; /* the SYNC opened its cycle: stamped data frames follow it */
                CHECK(thmb_rx_is_open(&rx));
            }
        }
        if (closed.valid) {
            check_cycle(&closed); /* R3 */
            missing += closed.missing;
            uint32_t counters[THMB_CAN_REASONS];
            CHECK(thmb_rx_get_counters(&rx, counters) == THMB_OK);
            thmb_output_t o;
            thmb_diag_t d;
            memset(&o, 0, sizeof o);
            memset(&d, 0, sizeof d);
            thmb_status_t step_st = THMB_ERR_DESIRED;
#if FUZZ_RX_MONITOR
            step_st = thmb_step(&mon, &closed.in, &out);
            check_step(&closed, step_st, &out, fault_prev, &have_last, &last_cycle); /* R4 */
            o = out;
            CHECK(thmb_get_diag(&mon, &d) == THMB_OK);
#endif
            uint32_t n = 0U;
            thmb_status_t ts = thmb_tx_cycle(&tx, step_st, &o, &closed, counters, &d, frames, &n);
            check_tx(ts, frames, n); /* R5 */
            if ((ctl & 64U) != 0U) {
                thmb_output_t fo;
                memset(&fo, 0, sizeof fo);
                fo.cycle = rd_u32(&r);
                fo.flags = rd_u32(&r);
                for (int j = 0; j < THMB_NJ; j++) {
                    thmb_joint_out_t *jo = &fo.joint[j];
                    thmb_channel_out_t *ch[2] = {&jo->enc, &jo->tach};
                    for (int s = 0; s < 2; s++) {
                        ch[s]->residual = rd_f32(&r);
                        ch[s]->lo = rd_f32(&r);
                        ch[s]->hi = rd_f32(&r);
                        ch[s]->ratio = rd_f32(&r);
                        ch[s]->tests = rd_u8(&r);
                        ch[s]->sample = rd_u8(&r);
                        ch[s]->checked = (rd_u8(&r) & 1U) != 0U;
                        ch[s]->fault = (rd_u8(&r) & 1U) != 0U;
                    }
                    jo->q_valid = rd_f32(&r);
                    jo->qd_valid = rd_f32(&r);
                    jo->q_unc = rd_f32(&r);
                    jo->qd_unc = rd_f32(&r);
                    jo->u = rd_f32(&r);
                    jo->isolation = rd_u8(&r);
                }
                d.cost_last = rd_u32(&r);
                d.cost_worst = rd_u32(&r);
                d.overruns = rd_u32(&r);
                n = 0U;
                ts = thmb_tx_cycle(&tx, (thmb_status_t)rd_u8(&r), &fo, &closed, counters, &d, frames, &n);
                check_tx(ts, frames, n);
            }
        }
    }

    uint32_t counters[THMB_CAN_REASONS]; /* R2 */
    CHECK(thmb_rx_get_counters(&rx, counters) == THMB_OK);
    uint32_t sum = 0U;
    for (int k = 0; k < (int)THMB_CAN_MISSING; k++) {
        CHECK(counters[k] == verdicts[k]);
        sum += counters[k];
    }
    CHECK(sum == fed);
    CHECK(counters[THMB_CAN_MISSING] == missing);
    if (getenv("FUZZ_VERBOSE") != NULL) { /* how deep an input gets: verdicts of its frames */
        fprintf(stderr, "fuzz_rx: %u frames:", (unsigned)fed);
        for (int k = 0; k < (int)THMB_CAN_REASONS; k++) {
            fprintf(stderr, " %s=%u", thmb_can_reason_name(k), (unsigned)counters[k]);
        }
        fprintf(stderr, "\n");
    }
    return 0;
}

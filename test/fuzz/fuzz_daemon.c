/*
 * fuzz_daemon.c - libFuzzer harness: the whole daemon loop without sockets. Frames in (any identifier, length and
 * bytes), thmb_daemon_frame() / thmb_daemon_expire() (firmware/port/linux/thmb_daemon.c: thmb_rx, thmb_step with
 * its cost on a fake clock, thmb_note_cost, thmb_tx_cycle, the Telemetry filter: the code thmb-monitor runs),
 * frames out, each decoded with the generated codec and checked against what went in. The monitor is a copy of
 * one of the monitors fuzz_monitor.h initialises once per process.
 *
 * A structure-aware mutator (LLVMFuzzerCustomMutator, below) keeps identifiers, lengths, cycle numbers, E2E
 * alive counters and CRCs valid part of the time and inserts runs of whole cycles (with and without a sensor
 * fault), so that inputs reach complete cycles, isolations and EMCY frames, not only the rejections; the rest of
 * the time it leaves the bytes to libFuzzer's own mutations.
 *
 * Properties, after every frame and every closed cycle:
 *   D1  every frame gets a verdict < THMB_CAN_MISSING and is counted: exactly that receive counter grows by one;
 *       the daemon's frames_in equals the frames fed.
 *   D2  a cycle is answered exactly when one closes (an accepted frame that completes it, an accepted SYNC or an
 *       expiry while one is open); every closed cycle gets exactly one Status frame, first, E2E-valid, carrying
 *       the cycle, the step status, flags, DesiredOk, TimedOut, the valid bits, every channel's isolation, fault,
 *       checked, tests and sample fields, the step cost of the fake clock (last, worst, overruns) and the receive
 *       counters (mod 2^16) at that moment; thmb_step() returned OK, CYCLE_REPEAT exactly when the cycle repeats
 *       the last one stepped (the table's warm monitors have stepped already), else DESIRED whenever the Desired
 *       frame is missing.
 *   D3  EMCY frames: one per joint whose isolation changed in a THMB_OK step, with the CiA 301 code of the new
 *       isolation, and none otherwise.
 *   D4  Telemetry: THMB_NJ frames on a cycle whose number is a multiple of telemetry_every, carrying the output
 *       bit for bit; none on the others (counted as skipped).
 *   D5  counters add up: cycles == closed cycles == Status frames; the step statuses sum to the cycles and equal
 *       the monitor's own counters (steps, cycle_repeats, desired_rejected); timed_out and THMB_CAN_MISSING equal
 *       the sums over the closed cycles; no frame was left out by the transmitter (tx_range_errors == 0).
 *   D6  no output is NaN: every float of the monitor's output (fuzz_monitor.h P3) and of the Telemetry frames is
 *       finite; every answer frame has its DBC length and a valid E2E CRC.
 *   D7  a heartbeat request with state 0..127 gives an E2E-valid Heartbeat frame with that state, above 127
 *       THMB_ERR_RANGE.
 *
 * Input layout (little-endian; a short input reads as zeros):
 *   u8 node_sel   node = 1 + node_sel % 127
 *   u8 mon_sel    the monitor: table entry mon_sel % FZ_ENTRIES (fuzz_monitor.h)
 *   u8 tel_sel    telemetry_every = 1, 1, 3, 0 (never) for tel_sel % 4 = 0, 1, 2, 3
 *   then records, until the input ends (at most FZ_MAX_RECS):
 *   u8 op         op % 8: 0, 5, 6, 7 a frame: u16 identifier, u8 length (% 65), that many payload bytes
 *                        1 a frame with a u32 identifier (extended/RTR flag bits, anything), u8 length, payload
 *                        2 the open cycle's wait bound passed (thmb_daemon_expire)
 *                        3 u32: the cost of the following steps on the fake clock [ns]
 *                        4 u8: a heartbeat with that state
 */
#define FZ_HARNESS "fuzz_daemon"
#include "fuzz_monitor.h"

#include "thmb_can.h"
#include "thmb_daemon.h"
#include "thmb_e2e.h"
#include "thmb_frames.h"
#include "thmb_rx.h"
#include "thmb_tx.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define CHECK(cond) FZ_CHECK(cond)

/* The frame builders and decoders below name the codec's per-joint signals (q_des1..3, ...). */
typedef char fz_daemon_needs_three_joints[(THMB_NJ == 3) ? 1 : -1];

#define FZ_MAX_RECS 1024U
#define FZ_HDR 3U

enum { OP_FRAME = 0, OP_FRAME32 = 1, OP_EXPIRE = 2, OP_COST = 3, OP_HEARTBEAT = 4 };

typedef struct {
    uint8_t op;   /* OP_* */
    uint32_t id;  /* frames */
    uint8_t len;  /* frames: 0..64 */
    uint8_t data[THMB_CAN_FD_MAX_LEN];
    uint32_t arg; /* OP_COST: cost; OP_HEARTBEAT: state */
} rec_t;

typedef struct {
    uint8_t hdr[FZ_HDR];
    size_t n;
    rec_t r[FZ_MAX_RECS];
} prog_t;

/* ---- input <-> records ------------------------------------------------------------------------------------ */

static void parse(const uint8_t *data, size_t size, prog_t *p)
{
    reader_t r = {data, size};
    for (unsigned i = 0U; i < FZ_HDR; i++) {
        p->hdr[i] = rd_u8(&r);
    }
    p->n = 0U;
    while ((r.n > 0U) && (p->n < FZ_MAX_RECS)) {
        rec_t *x = &p->r[p->n];
        const uint8_t op = rd_u8(&r);
        memset(x, 0, sizeof *x);
        switch (op % 8U) {
        case 1U: x->op = OP_FRAME32; x->id = rd_u32(&r); break;
        case 2U: x->op = OP_EXPIRE; break;
        case 3U: x->op = OP_COST; x->arg = rd_u32(&r); break;
        case 4U: x->op = OP_HEARTBEAT; x->arg = rd_u8(&r); break;
        default: x->op = OP_FRAME; x->id = (uint32_t)rd_u8(&r) | ((uint32_t)rd_u8(&r) << 8); break;
        }
        if ((x->op == OP_FRAME) || (x->op == OP_FRAME32)) {
            x->len = (uint8_t)(rd_u8(&r) % (THMB_CAN_FD_MAX_LEN + 1U));
            for (unsigned i = 0U; i < x->len; i++) {
                x->data[i] = rd_u8(&r);
            }
        }
        p->n++;
    }
}

static uint8_t node_of(const prog_t *p)
{
    return (uint8_t)(1U + (p->hdr[0] % 127U));
}

/* ---- the harness ------------------------------------------------------------------------------------------- */

static int64_t fz_now;
static uint32_t fz_cost;

/* The fake clock: every reading advances it by fz_cost, so each step costs exactly fz_cost. */
static int64_t fake_clock(void)
{
    const int64_t t = fz_now;
    fz_now += (int64_t)fz_cost;
    return t;
}

static bool e2e_ok(const thmb_can_frame_t *f, size_t off)
{
    return (f->len >= off + THMB_E2E_HEADER_LEN) &&
           (f->data[off] == thmb_e2e_p11_crc(f->data, f->len, off, (uint16_t)f->id));
}

typedef struct {
    uint32_t fed;
    uint32_t closed;
    uint32_t timed_out;
    uint32_t missing;
    uint32_t status_frames;
    uint32_t emcy;
    uint32_t telemetry;
    uint32_t tel_skipped;
    uint32_t detections;
    uint8_t iso[THMB_NJ];     /* isolation last reported per joint (thmb_tx sends EMCY on a change) */
    uint8_t mon_iso[THMB_NJ]; /* the monitor's isolation after its last step */
    bool have_last;           /* the monitor has stepped: last_cycle is its last cycle */
    uint32_t last_cycle;
    bool fault_prev[THMB_NJ][2];
} tally_t;

static uint16_t emcy_code_of(uint8_t iso)
{
    uint16_t c = THMB_EMCY_SENSOR;
    if (iso == (uint8_t)THMB_ISO_NONE) {
        c = THMB_EMCY_RESET;
    } else if (iso == (uint8_t)THMB_ISO_ENCODER) {
        c = THMB_EMCY_SENSOR_POSITION;
    } else if (iso == (uint8_t)THMB_ISO_TACHO) {
        c = THMB_EMCY_SENSOR_SPEED;
    } else if (iso == (uint8_t)THMB_ISO_ESCALATED) {
        c = THMB_EMCY_STOP_REQUEST;
    } else {
        /* PENDING, BOTH */
    }
    return c;
}

/* The 15 float32 signals of joint j's Telemetry frame, in DBC order. */
static void telemetry_values(uint32_t j, const thmb_can_frame_t *f, float v[15], uint16_t *cycle_low)
{
#define TEL_COPY(m)                                                                                       \
    do {                                                                                                  \
        const float x_[15] = {m.enc_residual, m.enc_lo, m.enc_hi, m.enc_ratio, m.tach_residual, m.tach_lo, \
                              m.tach_hi, m.tach_ratio, m.q_valid, m.qd_valid, m.q_unc, m.qd_unc, m.u,        \
                              m.f_bound, m.jerk};                                                         \
        memcpy(v, x_, sizeof x_);                                                                         \
        *cycle_low = m.cycle_low;                                                                         \
    } while (0)
    if (j == 0U) {
        struct thmb_frames_telemetry_j1_t m;
        CHECK(thmb_frames_telemetry_j1_unpack(&m, f->data, f->len) == 0);
        TEL_COPY(m);
    } else if (j == 1U) {
        struct thmb_frames_telemetry_j2_t m;
        CHECK(thmb_frames_telemetry_j2_unpack(&m, f->data, f->len) == 0);
        TEL_COPY(m);
    } else {
        struct thmb_frames_telemetry_j3_t m;
        CHECK(thmb_frames_telemetry_j3_unpack(&m, f->data, f->len) == 0);
        TEL_COPY(m);
    }
#undef TEL_COPY
}

static bool same_bits(float a, float b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

/* D2-D4, D6 on the answer of one closed cycle; counters_at_close: the receive counters when it closed. */
static void check_answer(const thmb_daemon_t *d, const thmb_config_t *cfg, uint8_t node, const thmb_daemon_answer_t *a,
                         const uint32_t *counters_at_close, tally_t *t)
{
    const thmb_rx_cycle_t *c = &a->cycle;
    const uint32_t id_status = thmb_can_cob_id(THMB_FRAMES_STATUS_FRAME_ID, node);
    const uint32_t id_emcy = thmb_can_cob_id(THMB_FRAMES_EMCY_FRAME_ID, node);
    const uint32_t id_tel[THMB_NJ] = {thmb_can_cob_id(THMB_FRAMES_TELEMETRY_J1_FRAME_ID, node),
                                      thmb_can_cob_id(THMB_FRAMES_TELEMETRY_J2_FRAME_ID, node),
                                      thmb_can_cob_id(THMB_FRAMES_TELEMETRY_J3_FRAME_ID, node)};
    const thmb_status_t st = a->step_status;
    CHECK(c->valid);
    CHECK((st == THMB_OK) || (st == THMB_ERR_CYCLE_REPEAT) || (st == THMB_ERR_DESIRED));
    /* a repeat of the last stepped cycle is refused first (the table's warm monitors have stepped already),
     * then a missing Desired frame */
    const bool repeat = t->have_last && (c->in.cycle == t->last_cycle);
    CHECK((st == THMB_ERR_CYCLE_REPEAT) == repeat);
    if (!c->desired_ok && !repeat) {
        CHECK(st == THMB_ERR_DESIRED);
    }
    if (!repeat) {
        t->have_last = true;
        t->last_cycle = c->in.cycle;
    }
    fz_check_output(&a->out, st == THMB_OK); /* D6 */
    if (st == THMB_OK) {
        uint32_t reported[THMB_SAMPLE_REASONS] = {0U};
        fz_check_accepted(cfg, &c->in, &a->out, t->fault_prev, t->mon_iso, reported); /* mon_iso: before it */
    }
    CHECK(a->n_frames >= 1U);
    CHECK(a->n_frames <= THMB_TX_MAX_FRAMES);

    /* D2: the Status frame, first and only once */
    const thmb_can_frame_t *sf = &a->frames[0];
    CHECK(sf->id == id_status);
    CHECK(sf->len == THMB_FRAMES_STATUS_LENGTH);
    CHECK(e2e_ok(sf, 0U));
    struct thmb_frames_status_t s;
    CHECK(thmb_frames_status_unpack(&s, sf->data, sf->len) == 0);
    CHECK(s.cycle == c->in.cycle);
    CHECK(s.step_status == (uint8_t)st);
    CHECK(s.desired_ok == (c->desired_ok ? 1U : 0U));
    CHECK(s.timed_out == (c->timed_out ? 1U : 0U));
    CHECK(s.flags == (uint16_t)a->out.flags);
    const uint8_t enc_ok[THMB_NJ] = {s.enc_ok1, s.enc_ok2, s.enc_ok3};
    const uint8_t tach_ok[THMB_NJ] = {s.tach_ok1, s.tach_ok2, s.tach_ok3};
    for (int j = 0; j < THMB_NJ; j++) {
        CHECK(enc_ok[j] == (c->in.enc_valid[j] ? 1U : 0U));
        CHECK(tach_ok[j] == (c->in.tach_valid[j] ? 1U : 0U));
    }
    const uint8_t iso[THMB_NJ] = {s.isolation1, s.isolation2, s.isolation3};
    const uint8_t fault[THMB_NJ][2] = {{s.enc_fault1, s.tach_fault1}, {s.enc_fault2, s.tach_fault2},
                                       {s.enc_fault3, s.tach_fault3}};
    const uint8_t checked[THMB_NJ][2] = {{s.enc_checked1, s.tach_checked1}, {s.enc_checked2, s.tach_checked2},
                                         {s.enc_checked3, s.tach_checked3}};
    const uint8_t tests[THMB_NJ][2] = {{s.enc_tests1, s.tach_tests1}, {s.enc_tests2, s.tach_tests2},
                                       {s.enc_tests3, s.tach_tests3}};
    const uint8_t sample[THMB_NJ][2] = {{s.enc_sample1, s.tach_sample1}, {s.enc_sample2, s.tach_sample2},
                                        {s.enc_sample3, s.tach_sample3}};
    for (int j = 0; j < THMB_NJ; j++) {
        const thmb_channel_out_t *ch[2] = {&a->out.joint[j].enc, &a->out.joint[j].tach};
        CHECK(iso[j] == a->out.joint[j].isolation);
        for (int k = 0; k < 2; k++) {
            CHECK(fault[j][k] == (ch[k]->fault ? 1U : 0U));
            CHECK(checked[j][k] == (ch[k]->checked ? 1U : 0U));
            CHECK(tests[j][k] == ch[k]->tests);
            CHECK(sample[j][k] == ch[k]->sample);
        }
    }
    thmb_diag_t dg;
    CHECK(thmb_get_diag(&d->mon, &dg) == THMB_OK);
    CHECK((s.cost_last_ns == fz_cost) && (dg.cost_last == fz_cost)); /* the fake clock's step cost */
    CHECK((s.cost_worst_ns == dg.cost_worst) && (s.overruns == dg.overruns) && (dg.cost_worst >= fz_cost));
    const uint16_t rej[THMB_CAN_REASONS - 1] = {s.rej_unknown_id, s.rej_length, s.rej_crc, s.rej_repeated,
                                                s.rej_sequence, s.rej_nonfinite, s.rej_range, s.rej_late,
                                                s.rej_early, s.rej_duplicate, s.missing};
    for (int k = 1; k < (int)THMB_CAN_REASONS; k++) {
        CHECK(rej[k - 1] == (uint16_t)counters_at_close[k]);
    }
    t->status_frames++;

    /* D3: EMCY frames, D4: Telemetry */
    uint32_t n_emcy = 0U;
    uint32_t n_tel = 0U;
    for (uint32_t i = 1U; i < a->n_frames; i++) {
        const thmb_can_frame_t *f = &a->frames[i];
        CHECK(f->id != id_status);
        if (f->id == id_emcy) {
            CHECK(f->len == THMB_FRAMES_EMCY_LENGTH);
            CHECK(e2e_ok(f, 6U));
            CHECK(n_tel == 0U); /* EMCY before Telemetry */
            struct thmb_frames_emcy_t m;
            CHECK(thmb_frames_emcy_unpack(&m, f->data, f->len) == 0);
            CHECK((m.joint >= 1U) && (m.joint <= (uint8_t)THMB_NJ));
            const uint8_t iso = a->out.joint[m.joint - 1U].isolation;
            CHECK(m.sensor == iso);
            CHECK(m.error_code == emcy_code_of(iso));
            CHECK(m.cycle_low == (uint16_t)(c->in.cycle & 0xFFFFU));
            n_emcy++;
        } else {
            bool found = false;
            for (uint32_t j = 0U; j < (uint32_t)THMB_NJ; j++) {
                if (f->id == id_tel[j]) {
                    found = true;
                    CHECK(f->len == THMB_FRAMES_TELEMETRY_J1_LENGTH);
                    CHECK(e2e_ok(f, 0U));
                    float v[15];
                    uint16_t cl = 0U;
                    telemetry_values(j, f, v, &cl);
                    const thmb_joint_out_t *jo = &a->out.joint[j];
                    const float want[15] = {jo->enc.residual, jo->enc.lo, jo->enc.hi, jo->enc.ratio,
                                            jo->tach.residual, jo->tach.lo, jo->tach.hi, jo->tach.ratio,
                                            jo->q_valid, jo->qd_valid, jo->q_unc, jo->qd_unc, jo->u,
                                            jo->f_bound, jo->jerk};
                    for (int k = 0; k < 15; k++) {
                        CHECK(isfinite(v[k]) && same_bits(v[k], want[k]));
                    }
                    CHECK(cl == (uint16_t)(c->in.cycle & 0xFFFFU));
                    n_tel++;
                }
            }
            CHECK(found); /* nothing but Status, EMCY and Telemetry answers a cycle */
        }
    }
    uint32_t changed = 0U;
    if (st == THMB_OK) {
        bool newly = false;
        for (int j = 0; j < THMB_NJ; j++) {
            const uint8_t iso = a->out.joint[j].isolation;
            if (iso != t->iso[j]) {
                changed++;
                t->iso[j] = iso;
            }
            if (iso != t->mon_iso[j]) { /* without thmb_reset() isolations only advance: each change is a detection */
                CHECK(iso != (uint8_t)THMB_ISO_NONE);
                t->detections++;
                newly = true;
                t->mon_iso[j] = iso;
            }
        }
        CHECK(newly == ((a->out.flags & THMB_FLAG_NEW_FAULT) != 0U));
    }
    CHECK(n_emcy == changed); /* D3 */
    const bool tel = (d->telemetry_every != 0U) && ((c->in.cycle % d->telemetry_every) == 0U);
    CHECK(n_tel == (tel ? (uint32_t)THMB_NJ : 0U)); /* D4 */
    t->tel_skipped += tel ? 0U : (uint32_t)THMB_NJ;
    t->emcy += n_emcy;
    t->telemetry += n_tel;
    t->closed++;
    t->timed_out += c->timed_out ? 1U : 0U;
    t->missing += c->missing;
}

static void check_heartbeat(thmb_daemon_t *d, uint8_t node, uint32_t state)
{
    thmb_can_frame_t f;
    const thmb_status_t st = thmb_tx_heartbeat(&d->tx, (uint8_t)state, &f);
    if (state > 127U) {
        CHECK(st == THMB_ERR_RANGE);
        return;
    }
    CHECK(st == THMB_OK);
    CHECK(f.id == thmb_can_cob_id(THMB_FRAMES_HEARTBEAT_FRAME_ID, node));
    CHECK(f.len == THMB_FRAMES_HEARTBEAT_LENGTH);
    CHECK(e2e_ok(&f, 6U));
    struct thmb_frames_heartbeat_t m;
    CHECK(thmb_frames_heartbeat_unpack(&m, f.data, f.len) == 0);
    CHECK(m.state == state);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static prog_t prog;
    static thmb_daemon_t d;
    static thmb_daemon_answer_t ans;
    static tally_t t;
    parse(data, size, &prog);
    const fz_entry_t *e = fz_entry(prog.hdr[1]);
    static const uint32_t tel_every[4] = {1U, 1U, 3U, 0U};
    fz_now = 0;
    fz_cost = 1000U;
    const uint8_t node = node_of(&prog);
    memcpy(&d.mon, &e->mon, sizeof d.mon); /* the table's monitor (thmb_init(e->cfg), maybe warmed up) */
    CHECK(thmb_daemon_start(&d, node, tel_every[prog.hdr[2] % 4U], fake_clock) == THMB_OK);
    memset(&t, 0, sizeof t);
    memcpy(t.fault_prev, e->fault, sizeof t.fault_prev);
    memcpy(t.mon_iso, e->isolation, sizeof t.mon_iso);
    t.have_last = e->k0 > 0U;
    t.last_cycle = e->next_cycle - 1U;
    thmb_diag_t d0;
    CHECK(thmb_get_diag(&d.mon, &d0) == THMB_OK);
    const uint32_t emcy0 = thmb_tx_emcy_count(&d.tx);

    uint32_t before[THMB_CAN_REASONS];
    uint32_t after[THMB_CAN_REASONS];
    for (size_t i = 0U; i < prog.n; i++) {
        const rec_t *x = &prog.r[i];
        CHECK(thmb_rx_get_counters(&d.rx, before) == THMB_OK);
        const bool open_before = thmb_rx_is_open(&d.rx);
        bool expect_close = false;
        if ((x->op == OP_FRAME) || (x->op == OP_FRAME32)) {
            uint8_t *buf = malloc(x->len > 0U ? x->len : 1U); /* exact size: ASan catches any overread */
            CHECK(buf != NULL);
            memcpy(buf, x->data, x->len);
            const thmb_rx_kind_t kind = thmb_rx_kind_of(&d.rx, x->id);
            const thmb_can_reason_t v = thmb_daemon_frame(&d, x->id, buf, x->len, &ans);
            free(buf);
            t.fed++;
            CHECK((unsigned)v < (unsigned)THMB_CAN_MISSING); /* D1 */
            CHECK(thmb_rx_get_counters(&d.rx, after) == THMB_OK);
            for (int k = 0; k < (int)THMB_CAN_MISSING; k++) {
                CHECK(after[k] - before[k] == ((k == (int)v) ? 1U : 0U));
            }
            CHECK(d.st.frames_in == t.fed);
            if (v == THMB_CAN_ACCEPTED) {
                expect_close = (kind == THMB_RX_SYNC) ? open_before : !thmb_rx_is_open(&d.rx);
                if (kind == THMB_RX_SYNC) {
                    CHECK(thmb_rx_is_open(&d.rx));
                }
            }
        } else if (x->op == OP_EXPIRE) {
            CHECK(thmb_daemon_expire(&d, &ans) == open_before);
            expect_close = open_before;
            CHECK(thmb_rx_get_counters(&d.rx, after) == THMB_OK);
        } else if (x->op == OP_COST) {
            fz_cost = x->arg;
            continue;
        } else {
            check_heartbeat(&d, node, x->arg); /* D7 */
            continue;
        }
        CHECK(ans.valid == expect_close); /* D2 */
        if (ans.valid) {
            check_answer(&d, &e->cfg, node, &ans, after, &t);
        }
    }

    /* D5 */
    const thmb_daemon_stats_t *s = &d.st;
    thmb_diag_t d1;
    CHECK(thmb_get_diag(&d.mon, &d1) == THMB_OK);
    CHECK(s->cycles == t.closed);
    CHECK(t.status_frames == t.closed);
    CHECK(s->step_status[THMB_OK] + s->step_status[THMB_ERR_CYCLE_REPEAT] + s->step_status[THMB_ERR_DESIRED] ==
          s->cycles);
    CHECK(s->step_status[THMB_OK] == (uint64_t)(d1.steps - d0.steps));
    CHECK(s->step_status[THMB_ERR_CYCLE_REPEAT] == (uint64_t)(d1.cycle_repeats - d0.cycle_repeats));
    CHECK(s->step_status[THMB_ERR_DESIRED] == (uint64_t)(d1.desired_rejected - d0.desired_rejected));
    CHECK(d1.detections - d0.detections == t.detections);
    CHECK(s->timed_out == t.timed_out);
    CHECK(s->tx_range_errors == 0U);
    CHECK(s->tel_skipped == t.tel_skipped);
    CHECK(thmb_tx_emcy_count(&d.tx) - emcy0 == t.emcy);
    CHECK(thmb_rx_get_counters(&d.rx, after) == THMB_OK);
    CHECK(after[THMB_CAN_MISSING] == t.missing);
    uint32_t sum = 0U;
    for (int k = 0; k < (int)THMB_CAN_MISSING; k++) {
        sum += after[k];
    }
    CHECK(sum == t.fed);
    if (getenv("FUZZ_VERBOSE") != NULL) { /* how deep an input gets */
        fprintf(stderr, "fuzz_daemon: %u frames (%u accepted), %u cycles (%u timed out): %u ok, %u repeat, %u desired; "
                "%u detections, %u EMCY, %u Telemetry\n", (unsigned)t.fed, (unsigned)after[THMB_CAN_ACCEPTED],
                (unsigned)t.closed, (unsigned)t.timed_out, (unsigned)s->step_status[THMB_OK],
                (unsigned)s->step_status[THMB_ERR_CYCLE_REPEAT], (unsigned)s->step_status[THMB_ERR_DESIRED],
                (unsigned)t.detections, (unsigned)t.emcy, (unsigned)t.telemetry);
    }
    return 0;
}

/* ---- the structure-aware mutator (libFuzzer builds only: FZ_LIBFUZZER) ----------------------------------- */
#ifdef FZ_LIBFUZZER

size_t LLVMFuzzerMutate(uint8_t *data, size_t size, size_t max_size);
size_t LLVMFuzzerCustomMutator(uint8_t *data, size_t size, size_t max_size, unsigned int seed);

static uint32_t rng_state;

static uint32_t rnd(uint32_t n) /* 0..n-1 (n > 0), xorshift32 */
{
    uint32_t x = rng_state;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    rng_state = x;
    return x % n;
}

static size_t serialize(const prog_t *p, uint8_t *out, size_t max)
{
    size_t n = 0U;
    for (unsigned i = 0U; (i < FZ_HDR) && (n < max); i++) {
        out[n++] = p->hdr[i];
    }
    for (size_t k = 0U; k < p->n; k++) {
        const rec_t *x = &p->r[k];
        uint8_t b[8 + THMB_CAN_FD_MAX_LEN];
        size_t m = 0U;
        switch (x->op) {
        case OP_EXPIRE: b[m++] = 2U; break;
        case OP_COST:
            b[m++] = 3U;
            for (unsigned i = 0U; i < 4U; i++) {
                b[m++] = (uint8_t)(x->arg >> (8U * i));
            }
            break;
        case OP_HEARTBEAT: b[m++] = 4U; b[m++] = (uint8_t)x->arg; break;
        default:
            if ((x->op == OP_FRAME32) || (x->id > 0xFFFFU)) {
                b[m++] = 1U;
                for (unsigned i = 0U; i < 4U; i++) {
                    b[m++] = (uint8_t)(x->id >> (8U * i));
                }
            } else {
                b[m++] = 0U;
                b[m++] = (uint8_t)x->id;
                b[m++] = (uint8_t)(x->id >> 8);
            }
            b[m++] = x->len;
            memcpy(&b[m], x->data, x->len);
            m += x->len;
            break;
        }
        if (n + m > max) {
            break;
        }
        memcpy(&out[n], b, m);
        n += m;
    }
    return n;
}

/* Identifier of receive kind k (thmb_rx_kind_t order) for node. */
static uint32_t rx_id(thmb_rx_kind_t k, uint8_t node)
{
    static const uint32_t dbc[THMB_RX_KINDS] = {THMB_FRAMES_DESIRED_FRAME_ID, THMB_FRAMES_ENCODER_FRAME_ID,
                                                THMB_FRAMES_TACHO_FRAME_ID, THMB_FRAMES_SYNC_FRAME_ID};
    return thmb_can_cob_id(dbc[k], node);
}

static uint8_t rx_len(thmb_rx_kind_t k)
{
    static const uint8_t len[THMB_RX_KINDS] = {THMB_FRAMES_DESIRED_LENGTH, THMB_FRAMES_ENCODER_LENGTH,
                                               THMB_FRAMES_TACHO_LENGTH, THMB_FRAMES_SYNC_LENGTH};
    return len[k];
}

static thmb_rx_kind_t kind_of(uint32_t id, uint8_t node)
{
    thmb_rx_kind_t k = THMB_RX_KINDS;
    for (int i = 0; i < (int)THMB_RX_KINDS; i++) {
        if (rx_id((thmb_rx_kind_t)i, node) == id) {
            k = (thmb_rx_kind_t)i;
        }
    }
    return k;
}

/* A fuzzed float near v: small relative/absolute changes mostly, special values sometimes. */
static float nudge(float v)
{
    switch (rnd(10U)) {
    case 0U: return v * (1.0f + ((float)rnd(2001U) - 1000.0f) * 1e-6f);
    case 1U: return v + ((float)rnd(2001U) - 1000.0f) * 1e-5f;
    case 2U: return v + ((float)rnd(2001U) - 1000.0f) * 1e-2f;
    case 3U: return -v;
    case 4U: return 0.0f;
    case 5U: return NAN;
    case 6U: return (rnd(2U) == 0U) ? INFINITY : -INFINITY;
    case 7U: return (rnd(2U) == 0U) ? 1000.5f : -1.0e5f - 1.0f;
    case 8U: return v + 0.02f;
    default: return nextafterf(v, INFINITY);
    }
}

/* The fields of an Encoder or Tacho frame (one layout shape: the cycle, 3 Valid bits, 3 values). */
static void sensor_fields(uint32_t c, uint8_t invalid, const float *v, uint32_t *cycle, uint8_t *valid[3],
                          float *val[3])
{
    *cycle = c;
    for (unsigned j = 0U; j < 3U; j++) {
        *valid[j] = (uint8_t)(((invalid >> j) & 1U) == 0U);
        *val[j] = v[j];
    }
}

/* Packs a frame of kind k for cycle c: desired = the nominal trajectory at c, sensors = it plus a fault. */
static void build(rec_t *x, thmb_rx_kind_t k, uint8_t node, uint32_t c, int fault_j, int fault_s, float bias,
                  uint8_t invalid)
{
    thmb_input_t in;
    fz_nominal(c % 100000U, 1.0e-3f, &in);
    if ((fault_j >= 0) && (fault_s == 0)) {
        in.q_enc[fault_j] += bias;
    } else if (fault_j >= 0) {
        in.qd_tach[fault_j] += 50.0f * bias;
    } else {
        /* healthy */
    }
    memset(x, 0, sizeof *x);
    x->op = OP_FRAME;
    x->id = rx_id(k, node);
    x->len = rx_len(k);
    int n = -1;
    if (k == THMB_RX_SYNC) {
        struct thmb_frames_sync_t m = {0};
        m.cycle = c;
        n = thmb_frames_sync_pack(x->data, &m, sizeof x->data);
    } else if (k == THMB_RX_DESIRED) {
        struct thmb_frames_desired_t m = {0};
        m.cycle = c;
        m.q_des1 = in.q_des[0];
        m.q_des2 = in.q_des[1];
        m.q_des3 = in.q_des[2];
        m.qd_des1 = in.qd_des[0];
        m.qd_des2 = in.qd_des[1];
        m.qd_des3 = in.qd_des[2];
        m.qdd_des1 = in.qdd_des[0];
        m.qdd_des2 = in.qdd_des[1];
        m.qdd_des3 = in.qdd_des[2];
        n = thmb_frames_desired_pack(x->data, &m, sizeof x->data);
    } else if (k == THMB_RX_ENCODER) {
        struct thmb_frames_encoder_t m = {0};
        uint8_t *vb[3] = {&m.valid1, &m.valid2, &m.valid3};
        float *vv[3] = {&m.q_enc1, &m.q_enc2, &m.q_enc3};
        sensor_fields(c, invalid, in.q_enc, &m.cycle, vb, vv);
        n = thmb_frames_encoder_pack(x->data, &m, sizeof x->data);
    } else {
        struct thmb_frames_tacho_t m = {0};
        uint8_t *vb[3] = {&m.valid1, &m.valid2, &m.valid3};
        float *vv[3] = {&m.qd_tach1, &m.qd_tach2, &m.qd_tach3};
        sensor_fields(c, (uint8_t)(invalid >> 3), in.qd_tach, &m.cycle, vb, vv);
        n = thmb_frames_tacho_pack(x->data, &m, sizeof x->data);
    }
    if (n != (int)x->len) {
        abort(); /* the codec packs every kind at its DBC length */
    }
}

/* One signal of a frame of this node changed (value nudged, valid flag flipped, cycle moved). */
static void mutate_signal(rec_t *x, thmb_rx_kind_t k)
{
    if (k == THMB_RX_SYNC) {
        struct thmb_frames_sync_t m;
        (void)thmb_frames_sync_unpack(&m, x->data, x->len);
        m.cycle += (rnd(4U) == 0U) ? rnd(0xFFFFFFFFU) : rnd(5U) - 2U;
        (void)thmb_frames_sync_pack(x->data, &m, x->len);
    } else if (k == THMB_RX_DESIRED) {
        struct thmb_frames_desired_t m;
        (void)thmb_frames_desired_unpack(&m, x->data, x->len);
        float *f[9] = {&m.q_des1, &m.q_des2, &m.q_des3, &m.qd_des1, &m.qd_des2, &m.qd_des3,
                       &m.qdd_des1, &m.qdd_des2, &m.qdd_des3};
        const uint32_t i = rnd(10U);
        if (i == 9U) {
            m.cycle += rnd(5U) - 2U;
        } else {
            *f[i] = nudge(*f[i]);
        }
        (void)thmb_frames_desired_pack(x->data, &m, x->len);
    } else {
        /* Encoder and Tacho share one layout shape */
        struct thmb_frames_encoder_t m;
        (void)thmb_frames_encoder_unpack(&m, x->data, x->len);
        float *f[3] = {&m.q_enc1, &m.q_enc2, &m.q_enc3};
        uint8_t *v[3] = {&m.valid1, &m.valid2, &m.valid3};
        const uint32_t i = rnd(7U);
        if (i < 3U) {
            *f[i] = nudge(*f[i]);
        } else if (i < 6U) {
            *v[i - 3U] ^= 1U;
        } else {
            m.cycle += rnd(5U) - 2U;
        }
        (void)thmb_frames_encoder_pack(x->data, &m, x->len);
    }
}

/* Inserts n records at `at` (as many as fit). */
static void insert_many(prog_t *p, size_t at, const rec_t *x, size_t n)
{
    const size_t k = (p->n + n <= FZ_MAX_RECS) ? n : FZ_MAX_RECS - p->n;
    memmove(&p->r[at + k], &p->r[at], (p->n - at) * sizeof p->r[0]);
    memcpy(&p->r[at], x, k * sizeof p->r[0]);
    p->n += k;
}

static void insert_at(prog_t *p, size_t at, const rec_t *x)
{
    insert_many(p, at, x, 1U);
}

/* The cycle of the last SYNC before record `at` (or a guess). */
static uint32_t cycle_before(const prog_t *p, size_t at, uint8_t node)
{
    uint32_t c = 0U;
    for (size_t i = 0U; i < at; i++) {
        if ((p->r[i].op == OP_FRAME) && (kind_of(p->r[i].id, node) == THMB_RX_SYNC) && (p->r[i].len >= 6U)) {
            c = (uint32_t)p->r[i].data[2] | ((uint32_t)p->r[i].data[3] << 8) | ((uint32_t)p->r[i].data[4] << 16) |
                ((uint32_t)p->r[i].data[5] << 24);
        }
    }
    return c;
}

/* A run of 1..32 whole cycles (SYNC, Desired, Encoder, Tacho), maybe with a sensor fault from one of them on,
 * a missing or reordered frame, invalid flags. */
static void insert_cycles(prog_t *p, uint8_t node)
{
    static rec_t run[32U * (THMB_RX_KINDS + 1U)];
    size_t n = 0U;
    const size_t at = rnd((uint32_t)p->n + 1U);
    const uint32_t c0 = cycle_before(p, at, node) + ((rnd(8U) == 0U) ? 2U + rnd(300U) : 1U);
    const uint32_t runs = 1U + rnd(32U);
    const int fj = (rnd(2U) == 0U) ? -1 : (int)rnd((uint32_t)THMB_NJ);
    const int fs = (int)rnd(2U);
    const uint32_t onset = rnd(runs);
    static const float biases[4] = {0.02f, 2.0e-4f, 5.0e-5f, -0.3f};
    const float bias = biases[rnd(4U)];
    for (uint32_t k = 0U; k < runs; k++) {
        const uint32_t c = c0 + k;
        thmb_rx_kind_t order[THMB_RX_KINDS] = {THMB_RX_SYNC, THMB_RX_DESIRED, THMB_RX_ENCODER, THMB_RX_TACHO};
        if (rnd(8U) == 0U) { /* data frames reordered */
            const uint32_t a = 1U + rnd(3U);
            const uint32_t b = 1U + rnd(3U);
            const thmb_rx_kind_t tmp = order[a];
            order[a] = order[b];
            order[b] = tmp;
        }
        const uint32_t skip = (rnd(10U) == 0U) ? 1U + rnd(3U) : 99U;
        const uint8_t invalid = (rnd(10U) == 0U) ? (uint8_t)(1U << rnd(6U)) : 0U;
        for (uint32_t i = 0U; i < THMB_RX_KINDS; i++) {
            if (i == skip) {
                continue;
            }
            build(&run[n++], order[i], node, c, (k >= onset) ? fj : -1, fs, bias, invalid);
        }
        if ((skip != 99U) && (rnd(2U) == 0U)) {
            memset(&run[n], 0, sizeof run[n]);
            run[n++].op = OP_EXPIRE;
        }
    }
    insert_many(p, at, run, n);
}

/* E2E: every frame of this node with its DBC length gets the next alive counter of its identifier and a fresh
 * CRC (most of the time: a few are left stale or skip counters); cycles are re-stamped to the last SYNC's. */
static void fix_up(prog_t *p, uint8_t node, bool stamp_cycles)
{
    uint8_t counter[THMB_RX_KINDS] = {0U};
    uint32_t cyc = 0U;
    for (size_t i = 0U; i < p->n; i++) {
        rec_t *x = &p->r[i];
        const thmb_rx_kind_t k = (x->op == OP_FRAME) ? kind_of(x->id, node) : THMB_RX_KINDS;
        if ((k == THMB_RX_KINDS) || (x->len != rx_len(k))) {
            continue;
        }
        if (k == THMB_RX_SYNC) {
            cyc = (uint32_t)x->data[2] | ((uint32_t)x->data[3] << 8) | ((uint32_t)x->data[4] << 16) |
                  ((uint32_t)x->data[5] << 24);
        } else if (stamp_cycles) {
            for (unsigned b = 0U; b < 4U; b++) {
                x->data[2U + b] = (uint8_t)(cyc >> (8U * b));
            }
        } else {
            /* as mutated */
        }
        const uint32_t r = rnd(64U);
        if (r == 0U) {
            continue; /* stale CRC */
        }
        if (r == 1U) {
            counter[k] = (uint8_t)((counter[k] + 2U + rnd(4U)) % THMB_E2E_COUNTER_MOD); /* frames lost */
        }
        (void)thmb_e2e_protect(x->data, x->len, 0U, (uint16_t)x->id, counter[k]);
        counter[k] = thmb_e2e_next_counter(counter[k]);
    }
}

size_t LLVMFuzzerCustomMutator(uint8_t *data, size_t size, size_t max_size, unsigned int seed)
{
    static prog_t p;
    rng_state = (seed == 0U) ? 0x9E3779B9U : seed;
    if (rnd(10U) < 3U) {
        return LLVMFuzzerMutate(data, size, max_size); /* bytes: anything at all */
    }
    parse(data, size, &p);
    const uint8_t node = node_of(&p);
    const uint32_t what = rnd(12U);
    if ((what < 4U) || (p.n == 0U)) {
        insert_cycles(&p, node);
    } else if (what < 6U) {
        rec_t *x = &p.r[rnd((uint32_t)p.n)];
        const thmb_rx_kind_t k = (x->op == OP_FRAME) ? kind_of(x->id, node) : THMB_RX_KINDS;
        if ((k != THMB_RX_KINDS) && (x->len == rx_len(k))) {
            mutate_signal(x, k);
        } else if (x->op == OP_FRAME) {
            x->len = (uint8_t)LLVMFuzzerMutate(x->data, x->len, THMB_CAN_FD_MAX_LEN);
        } else {
            /* not a frame */
        }
    } else if (what == 6U) {
        rec_t *x = &p.r[rnd((uint32_t)p.n)];
        const thmb_rx_kind_t k = (thmb_rx_kind_t)rnd((uint32_t)THMB_RX_KINDS);
        x->op = OP_FRAME;
        x->id = (rnd(4U) == 0U) ? thmb_can_cob_id(rx_id(k, node), (uint8_t)(1U + rnd(127U))) : rx_id(k, node);
        x->len = rx_len(k);
    } else if (what == 7U) {
        const size_t i = rnd((uint32_t)p.n);
        memmove(&p.r[i], &p.r[i + 1U], (p.n - i - 1U) * sizeof p.r[0]);
        p.n--;
    } else if (what == 8U) {
        const rec_t x = p.r[rnd((uint32_t)p.n)];
        insert_at(&p, rnd((uint32_t)p.n + 1U), &x);
    } else if (what == 9U) {
        const size_t a = rnd((uint32_t)p.n);
        const size_t b = rnd((uint32_t)p.n);
        const rec_t x = p.r[a];
        p.r[a] = p.r[b];
        p.r[b] = x;
    } else if (what == 10U) {
        rec_t x;
        memset(&x, 0, sizeof x);
        x.op = (uint8_t)(OP_EXPIRE + rnd(3U));
        x.arg = (x.op == OP_COST) ? ((rnd(2U) == 0U) ? rnd(5000U) : 0xFFFFFFF0U + rnd(16U)) : rnd(256U);
        insert_at(&p, rnd((uint32_t)p.n + 1U), &x);
    } else {
        p.hdr[rnd(FZ_HDR)] = (uint8_t)rnd(256U);
    }
    if (rnd(4U) != 0U) {
        fix_up(&p, node_of(&p), rnd(2U) == 0U);
    }
    return serialize(&p, data, max_size);
}

#endif /* FZ_LIBFUZZER */

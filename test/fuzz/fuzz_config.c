/*
 * fuzz_config.c - libFuzzer harness: thmb_init() with a fuzzed configuration (binary overrides of the defaults),
 * then a fuzzed sequence of thmb_step() inputs on it (the step records and properties P2-P11 of fuzz_monitor.h).
 * thmb_init() costs a few ms under ASan + UBSan for a configuration it takes (much less for one refused early), and
 * most of libFuzzer's mutations change the step records, not the configuration. So the harness keeps a memo of the
 * monitors it initialised (MEMO_SLOTS, direct-mapped on a hash of the configuration's bytes): a configuration met
 * before is copied from the memo; the first copy of an entry and every MEMO_RECHECK-th after it are initialised again
 * and must give the same bytes (P0). Every distinct configuration of a run passes through thmb_init_report() at
 * least once; the harness prints its inputs, thmb_init_report() calls and re-checks at exit (stderr; with
 * FUZZ_VERBOSE or after 10^5 inputs).
 * fuzz_step.c fuzzes the steps on monitors of a fixed table, fuzz_config_file.c the TOML reader.
 *
 * P0 thmb_init_report() is a function of the configuration alone: the same configuration gives the same monitor and
 *    report, byte for byte (a monitor or report that depended on anything else, say its address or earlier calls,
 *    fails here).
 *
 * Properties: P1 thmb_init_report() returns THMB_OK or a THMB_ERR_CFG_* code, its report the same status, reason
 * NONE on THMB_OK, else a reason and the key of a thmb_config_t field; after an error thmb_step() refuses the
 * monitor (THMB_ERR_NOT_INIT), and so do thmb_update_box() and thmb_update_payload(); P1b a configuration with a
 * NaN/Inf float, dt_s outside its range, a gain <= 0, an unknown mode, a bad persistence, a window outside its range, a limit <= 0 or an uncertainty field outside
 * its range (dp, dp_rel, the payload's mass interval, point and centre-of-mass box) is never taken; then P2-P11.
 *
 * Input layout (all little-endian; a short input is padded with zeros, so every byte string is valid):
 *   u8  n_over            low 3 bits: number of configuration overrides (0..7); bit 3: substitution on;
 *                         bits 4-5: bound mode (0 BOX, 1 PAPER_L2, 2 FIXED, 3 raw byte below)
 *   n_over x { u8 field; u8 kind; [f32 raw if kind % 8 == 0] }  field % (number of floats) indexes the floats
 *                         of the config in struct order (dt_s, kp[], kd[], p_est[], dp[], ..., tau_margin_vel2[],
 *                         dp_rel[] 58-66, payload_min_kg 67, payload_max_kg 68, payload_point[] 69-71,
 *                         payload_com[] 72-74), kind: fz_override() (fuzz_monitor.h: raw f32, scaled, zero,
 *                         negated, NaN, +Inf, k/16 or the smallest subnormal)
 *   u8  ints              bits 0-1: persist_k/n choice; bits 2-3: window choice; bits 4-5: budget choice;
 *                         bits 6-7: the mode when bits 4-5 of n_over are 3
 *   u32 cycle0            the cycle before the first step (exercises the 2^32 wrap)
 *   then step records (fuzz_monitor.h) until the input ends, at most MAX_STEPS
 */
#define FZ_HARNESS "fuzz_config"
#include "fuzz_monitor.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define MAX_STEPS 2000 /* bounds the run time of one input */
#define MAX_FLOATS 256U
#define MEMO_SLOTS 512U  /* initialised monitors kept (about 1.4 MB) */
#define MEMO_RECHECK 16U /* the first copy of a memo entry and every 16th after it are initialised again (P0) */

/* One memoised thmb_init_report(): its configuration (bytes, padding zeroed), status, report and monitor. */
typedef struct {
    bool used;
    uint32_t hits; /* copies made from this entry */
    thmb_config_t cfg;
    thmb_status_t ist;
    thmb_cfg_report_t rep;
    thmb_t mon;
} memo_t;

static memo_t memo[MEMO_SLOTS];
static unsigned long long n_inputs, n_inits, n_rechecks;

static void memo_stats(void)
{
    if ((n_inputs >= 100000ULL) || (getenv("FUZZ_VERBOSE") != NULL)) {
        fprintf(stderr, "%s: %llu inputs, %llu thmb_init_report() calls (%llu of them re-checks of a memoised monitor)\n",
                FZ_HARNESS, n_inputs, n_inits, n_rechecks);
    }
}

/* FNV-1a over the configuration's bytes. */
static size_t memo_slot(const thmb_config_t *cfg)
{
    const unsigned char *b = (const unsigned char *)cfg;
    uint32_t h = 2166136261U;
    for (size_t i = 0U; i < sizeof *cfg; i++) {
        h = (h ^ b[i]) * 16777619U;
    }
    return (size_t)(h % MEMO_SLOTS);
}

/* thmb_init_report(mon, cfg, rep) from a zeroed monitor and a report filled with 0xA5, or its copy from the memo. */
static thmb_status_t memo_init(thmb_t *mon, const thmb_config_t *cfg, thmb_cfg_report_t *rep)
{
    static thmb_t again; /* static: P0's second initialisation */
    memo_t *m = &memo[memo_slot(cfg)];
    if (m->used && (memcmp(&m->cfg, cfg, sizeof *cfg) == 0)) {
        memcpy(mon, &m->mon, sizeof *mon);
        memcpy(rep, &m->rep, sizeof *rep);
        if ((m->hits++ % MEMO_RECHECK) == 0U) { /* the first copy of an entry, then every MEMO_RECHECK-th */
            thmb_cfg_report_t rep2;
            memset(&again, 0, sizeof again);
            memset(&rep2, 0xA5, sizeof rep2);
            const thmb_status_t ist2 = thmb_init_report(&again, cfg, &rep2);
            n_inits++;
            n_rechecks++;
            FZ_CHECK(ist2 == m->ist); /* P0 */
            FZ_CHECK(memcmp(&rep2, &m->rep, sizeof rep2) == 0);
            FZ_CHECK(memcmp(&again, &m->mon, sizeof again) == 0);
        }
        return m->ist;
    }
    memset(mon, 0, sizeof *mon);
    memset(rep, 0xA5, sizeof *rep);
    const thmb_status_t ist = thmb_init_report(mon, cfg, rep);
    n_inits++;
    m->used = true;
    m->hits = 0U;
    memcpy(&m->cfg, cfg, sizeof *cfg);
    m->ist = ist;
    memcpy(&m->rep, rep, sizeof *rep);
    memcpy(&m->mon, mon, sizeof *mon);
    return ist;
}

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
    ADD_ARR(c->tau_margin_acc)
    ADD_ARR(c->tau_margin_vel2)
    ADD_ARR(c->dp_rel)
    out[n++] = &c->payload_min_kg;
    out[n++] = &c->payload_max_kg;
    ADD_ARR(c->payload_point)
    ADD_ARR(c->payload_com)
#undef ADD_ARR
    return n;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader_t r = {data, size};
    static thmb_t mon; /* static, as an application would hold it; initialised or copied per input */
    thmb_config_t cfg;
    float *fl[MAX_FLOATS];

    if (n_inputs++ == 0U) {
        (void)atexit(memo_stats);
    }
    memset(&cfg, 0, sizeof cfg); /* padding too: the memo compares bytes */
    thmb_config_default(&cfg);
    const size_t nfl = config_floats(&cfg, fl);
    /* every float of thmb_config_t is listed (they precede budget_cycles): a new float field fails here */
    FZ_CHECK((nfl <= MAX_FLOATS) && (nfl * sizeof(float) == offsetof(thmb_config_t, budget_cycles)));

    const uint8_t head = rd_u8(&r);
    const unsigned n_over = head & 7U;
    cfg.substitution = (head & 8U) != 0U;
    const unsigned mode_sel = (head >> 4) & 3U;
    for (unsigned k = 0U; k < n_over; k++) {
        float *f = fl[rd_u8(&r) % nfl];
        fz_override(&r, f, rd_u8(&r));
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

    const uint32_t cycle = rd_u32(&r);
    thmb_cfg_report_t rep;
    const thmb_status_t ist = memo_init(&mon, &cfg, &rep);
    FZ_CHECK(rep.status == (int32_t)ist); /* P1 */
    FZ_CHECK((ist == THMB_OK) == (rep.reason == (uint8_t)THMB_WHY_NONE));
    FZ_CHECK(rep.reason <= (uint8_t)THMB_WHY_OTHER);
    FZ_CHECK((rep.key != NULL) && ((ist == THMB_OK) || (rep.key[0] != '\0')));
    if (ist != THMB_OK) {
        FZ_CHECK(fz_is_cfg_error(ist)); /* P1 */
        thmb_input_t in;
        thmb_output_t out;
        memset(&in, 0, sizeof in);
        in.cycle = cycle;
        FZ_CHECK(thmb_step(&mon, &in, &out) == THMB_ERR_NOT_INIT);
        thmb_box_spec_t sp;
        fz_spec_of(&cfg, &sp);
        FZ_CHECK(thmb_update_box(&mon, &sp, 0U, &rep) == THMB_ERR_NOT_INIT);
        FZ_CHECK((rep.status == (int32_t)THMB_ERR_NOT_INIT) && (rep.reason == (uint8_t)THMB_WHY_OTHER));
        FZ_CHECK(thmb_update_payload(&mon, 0.0f, 1.0f, 0U, NULL) == THMB_ERR_NOT_INIT);
        return 0;
    }
    FZ_CHECK(!fz_plainly_bad(&cfg)); /* P1b */
    bool fault_prev[THMB_NJ][2] = {{false}};
    fz_run_steps(&mon, &cfg, &r, cycle, 0U, fault_prev, NULL, MAX_STEPS, NULL);
    return 0;
}

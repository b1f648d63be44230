/*
 * fuzz_step.c - libFuzzer harness: a fuzzed sequence of thmb_step() inputs (and the occasional thmb_note_cost(),
 * thmb_reset() and thmb_forcing_bound()) on a copy of one of the monitors that fuzz_monitor.h initialises once
 * per process (12 configurations: the paper's, underdamped gains, FIXED, PAPER_L2, substitution on and off, ...;
 * each fresh, warmed up mid-window or at a window's end, or with an isolated encoder or tachometer), checking the
 * monitor's contract after every call. The configuration itself is fuzzed by fuzz_config.c (one thmb_init() per
 * input) and fuzz_config_file.c (the TOML reader). Built by `make fuzz` (clang -fsanitize=fuzzer,address,
 * undefined) and replayed by `make test-fuzz-replay` (replay_main.c, no libFuzzer). A violated property aborts.
 *
 * Input layout (little-endian; a short input is padded with zeros, so every byte string is valid):
 *   u8  sel               table entry: sel % FZ_ENTRIES (configuration + FZ_NCFG x warm state; fuzz_monitor.h)
 *   u8  opt               bits 0-1: 0, 1 continue the entry's cycle counter (no gap); 2: a u32 follows, the
 *                         cycle before the first step; 3: the cycle before the first step is 0xFFFFFFF0 + bits 4-7
 *                         (the 2^32 wrap follows within 16 steps);
 *                         bits 2-3: 3: box changes: a u8 follows, bit 0: two changes (else one), the step before
 *                         which the first comes is byte / 2, the second (when asked) 8 steps later; each reads a box
 *                         record (fuzz_monitor.h) when its step comes. A change costs about 120k M4 cycles
 *                         (thmb_update_box's 8 x 8 eps grid), so only a quarter of the inputs ask for one.
 *   then step records (fuzz_monitor.h) until the input ends, at most MAX_STEPS
 *
 * Properties: P2-P12 and U1-U3 of fuzz_monitor.h after every call (P12 on the warm states without a fault: 0-2);
 * P1 every table configuration is taken by thmb_init().
 */
#define FZ_HARNESS "fuzz_step"
#include "fuzz_monitor.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define MAX_STEPS 2000 /* bounds the run time of one input */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader_t r = {data, size};
    static thmb_t mon; /* static, as an application would hold it; a copy of the table entry per input */
    const uint8_t sel = rd_u8(&r);
    const fz_entry_t *e = fz_entry(sel);
    FZ_CHECK(e->init_ok); /* P1 */
    memcpy(&mon, &e->mon, sizeof mon);
    bool fault_prev[THMB_NJ][2];
    memcpy(fault_prev, e->fault, sizeof fault_prev);

    const uint8_t opt = rd_u8(&r);
    uint32_t cycle = e->next_cycle - 1U;
    if ((opt & 3U) == 2U) {
        cycle = rd_u32(&r);
    } else if ((opt & 3U) == 3U) {
        cycle = 0xFFFFFFF0U + (uint32_t)(opt >> 4);
    } else {
        /* continue */
    }
    fz_run_t run = {0, {0, 0}, false};
    if (((opt >> 2) & 3U) == 3U) {
        const uint8_t b = rd_u8(&r);
        run.n_at = ((b & 1U) != 0U) ? 2 : 1;
        run.at[0] = (int)(b / 2U);
        run.at[1] = run.at[0] + 8;
    }
    bool any_fault = false;
    for (int j = 0; j < THMB_NJ; j++) {
        any_fault = any_fault || fault_prev[j][0] || fault_prev[j][1] || (e->isolation[j] != (uint8_t)THMB_ISO_NONE);
    }
    /* P12 holds on a warm state 0-2 (nominal traffic only) continued at its next cycle: a start cycle of the input's
     * own is a gap (or a jump back) that the nominal trajectory, one step further, did not make */
    run.clean = !any_fault && ((sel % FZ_ENTRIES) < 3U * FZ_NCFG) && (cycle == (e->next_cycle - 1U));
    fz_run_steps(&mon, &e->cfg, &r, cycle, e->k0, fault_prev, e->isolation, MAX_STEPS, &run);
    return 0;
}

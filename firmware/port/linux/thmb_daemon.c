/*
 * thmb_daemon.c - thmb-monitor's per-frame and per-cycle logic, without sockets (contract in thmb_daemon.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_daemon.h"

#include <string.h>

#include <thmb_frames_map.h>

thmb_status_t thmb_daemon_start(thmb_daemon_t *d, uint8_t node, uint32_t telemetry_every, thmb_daemon_clock_t clock)
{
    thmb_status_t st = THMB_OK;
    if ((d == NULL) || (clock == NULL)) {
        st = THMB_ERR_NULL;
    } else {
        st = thmb_rx_init(&d->rx, node);
        if (st == THMB_OK) {
            st = thmb_tx_init(&d->tx, node);
        }
        (void)memset(&d->st, 0, sizeof(d->st));
        d->telemetry_every = telemetry_every;
        d->clock = clock;
    }
    return st;
}

/* true for a Telemetry frame: its function code (COB-ID without the node bits) is one of the robot's DBC. */
static bool is_telemetry(uint32_t id)
{
    const uint32_t fc = id & ~THMB_CAN_NODE_MASK;
    bool tel = false;
    for (uint32_t j = 0U; j < THMB_FMAP_NJ; j++) {
        if (fc == (thmb_fmap_telemetry_id[j] & ~THMB_CAN_NODE_MASK)) {
            tel = true;
        }
    }
    return tel;
}

/* Leaves out the Telemetry frames of a cycle that does not send them (counted). */
static void filter_telemetry(thmb_daemon_t *d, thmb_daemon_answer_t *ans)
{
    const bool tel = (d->telemetry_every != 0U) && ((ans->cycle.in.cycle % d->telemetry_every) == 0U);
    if (!tel) {
        uint32_t kept = 0U;
        for (uint32_t i = 0U; i < ans->n_frames; i++) {
            if (is_telemetry(ans->frames[i].id)) {
                d->st.tel_skipped++;
            } else {
                ans->frames[kept] = ans->frames[i];
                kept++;
            }
        }
        ans->n_frames = kept;
    }
}

/* Steps the closed cycle in ans->cycle and builds its answer. */
static void do_cycle(thmb_daemon_t *d, thmb_daemon_answer_t *ans)
{
    thmb_diag_t diagnostics;
    uint32_t counters[THMB_CAN_REASONS];
    (void)memset(&diagnostics, 0, sizeof(diagnostics));
    (void)memset(counters, 0, sizeof(counters));
    (void)memset(&ans->out, 0, sizeof(ans->out));
    const int64_t t0 = d->clock();
    const thmb_status_t st = thmb_step(&d->mon, &ans->cycle.in, &ans->out);
    const int64_t dt = d->clock() - t0;
    const uint32_t cost = (dt < 0) ? 0U : ((dt > (int64_t)UINT32_MAX) ? UINT32_MAX : (uint32_t)dt);
    /* these three only fail on NULL or uninitialised arguments, which d, ans, diagnostics and counters are not */
    (void)thmb_note_cost(&d->mon, cost, &ans->out);
    (void)thmb_get_diag(&d->mon, &diagnostics);
    (void)thmb_rx_get_counters(&d->rx, counters);
    d->st.cycles++;
    d->st.timed_out += ans->cycle.timed_out ? 1U : 0U;
    d->st.step_status[((unsigned)st < THMB_DAEMON_STATUS_SLOTS) ? (unsigned)st : (THMB_DAEMON_STATUS_SLOTS - 1U)]++;
    ans->step_status = st;
    ans->n_frames = 0U;
    if (thmb_tx_cycle(&d->tx, st, &ans->out, &ans->cycle, counters, &diagnostics, ans->frames, &ans->n_frames) !=
        THMB_OK) {
        d->st.tx_range_errors++;
    }
    filter_telemetry(d, ans);
    ans->valid = true;
}

thmb_can_reason_t thmb_daemon_frame(thmb_daemon_t *d, uint32_t id, const uint8_t *data, size_t len,
                                    thmb_daemon_answer_t *ans)
{
    thmb_can_reason_t r = THMB_CAN_REJ_LENGTH;
    if (ans != NULL) {
        ans->valid = false;
        ans->n_frames = 0U;
    }
    if ((d != NULL) && (data != NULL) && (ans != NULL)) {
        d->st.frames_in++;
        (void)memset(&ans->cycle, 0, sizeof(ans->cycle));
        r = thmb_rx_frame(&d->rx, id, data, len, &ans->cycle);
        if (ans->cycle.valid) {
            do_cycle(d, ans);
        }
    }
    return r;
}

bool thmb_daemon_expire(thmb_daemon_t *d, thmb_daemon_answer_t *ans)
{
    bool did = false;
    if (ans != NULL) {
        ans->valid = false;
        ans->n_frames = 0U;
    }
    if ((d != NULL) && (ans != NULL)) {
        (void)memset(&ans->cycle, 0, sizeof(ans->cycle));
        if (thmb_rx_expire(&d->rx, &ans->cycle)) {
            do_cycle(d, ans);
            did = true;
        }
    }
    return did;
}

/*
 * thmb_daemon.h - the per-frame and per-cycle logic of thmb-monitor without sockets and without a clock of its
 * own (Linux port): a received frame goes to thmb_rx; a cycle it closes (or that thmb_daemon_expire() closes)
 * is stepped (thmb_step, its cost measured with the caller's clock, thmb_note_cost) and answered (thmb_tx_cycle:
 * Status, EMCY, Telemetry; Telemetry only on every telemetry_every-th cycle). The frames to send come back in
 * a thmb_daemon_answer_t. thmb_monitor_main.c wraps it in the SocketCAN loop; test/fuzz/fuzz_daemon.c fuzzes
 * exactly this code, frames in and frames out.
 *
 * Every frame gets a verdict and is counted (thmb_rx's counters; frames_in here); every closed cycle is stepped
 * and counted once, by its step status; the answer of a closed cycle holds exactly one Status frame unless the
 * transmitter refused a frame (tx_range_errors).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_DAEMON_H
#define THMB_DAEMON_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "thmb.h"
#include "thmb_can.h"
#include "thmb_rx.h"
#include "thmb_tx.h"

#ifdef __cplusplus
extern "C" {
#endif

#define THMB_DAEMON_STATUS_SLOTS 64U /**< thmb_step() results counted by code 0..63 (63: any larger code) */

/** The caller's monotonic clock [ns]: the cost of each thmb_step() is the difference of two readings. */
typedef int64_t (*thmb_daemon_clock_t)(void);

/** Counters of the per-frame/per-cycle logic (the socket's own are the caller's). They only grow. */
typedef struct {
    uint64_t frames_in;                                /**< frames handed to thmb_daemon_frame() */
    uint64_t cycles;                                   /**< cycles closed and stepped */
    uint64_t timed_out;                                /**< of them closed by the wait bound or the next SYNC */
    uint64_t step_status[THMB_DAEMON_STATUS_SLOTS];    /**< thmb_step() results by status code */
    uint64_t tx_range_errors;                          /**< cycles where thmb_tx_cycle() left a frame out */
    uint64_t tel_skipped;                              /**< Telemetry frames left out by telemetry_every */
} thmb_daemon_stats_t;

/** The daemon's state. Caller-owned (static): the caller initialises `mon` (thmb_init) before thmb_daemon_start();
 * read the members, change them only through the functions. */
typedef struct {
    thmb_t mon;
    thmb_rx_t rx;
    thmb_tx_t tx;
    thmb_daemon_stats_t st;
    thmb_daemon_clock_t clock;
    uint32_t telemetry_every; /* 0: never; 1: every cycle; N: cycles whose number is a multiple of N */
} thmb_daemon_t;

/** What one call produced: a closed cycle's step and the frames to send for it, in send order. */
typedef struct {
    bool valid;                                   /**< a cycle closed in this call; the fields below hold it */
    thmb_status_t step_status;                    /**< what thmb_step() returned */
    thmb_rx_cycle_t cycle;                        /**< the closed cycle (thmb_rx) */
    thmb_output_t out;                            /**< thmb_step()'s output, with thmb_note_cost()'s flag */
    thmb_can_frame_t frames[THMB_TX_MAX_FRAMES];  /**< the frames to send */
    uint32_t n_frames;                            /**< how many */
} thmb_daemon_answer_t;

/**
 * Starts the daemon on the monitor in d->mon, which the caller has initialised with thmb_init() (and may have
 * stepped): the receiver and the transmitter for `node`, the counters zeroed, the Telemetry period and the
 * clock. Returns THMB_ERR_NULL, THMB_ERR_RANGE for a node outside 1..127, or THMB_OK. (A monitor that is not
 * initialised is not an error here: thmb_step() refuses it, and every cycle is answered with that status.)
 */
thmb_status_t thmb_daemon_start(thmb_daemon_t *d, uint8_t node, uint32_t telemetry_every, thmb_daemon_clock_t clock);

/**
 * One received frame (identifier as read, len payload bytes, len <= THMB_CAN_FD_MAX_LEN): its verdict (counted
 * by thmb_rx), and when it closes a cycle, that cycle stepped and answered in *ans (ans->valid). Cannot fail;
 * NULL d, data or ans gives THMB_CAN_REJ_LENGTH without counting.
 */
thmb_can_reason_t thmb_daemon_frame(thmb_daemon_t *d, uint32_t id, const uint8_t *data, size_t len,
                                    thmb_daemon_answer_t *ans);

/**
 * The open cycle's wait bound passed: closes it (thmb_rx_expire), steps and answers it in *ans. Returns
 * ans->valid: false when no cycle was open (or an argument is NULL).
 */
bool thmb_daemon_expire(thmb_daemon_t *d, thmb_daemon_answer_t *ans);

#ifdef __cplusplus
}
#endif

#endif /* THMB_DAEMON_H */

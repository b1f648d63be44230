/*
 * thmb_rx.h - assembles one monitor cycle (thmb_input_t) from received CAN frames.
 *
 * A pure function of bytes: no sockets, no clock, no heap. The caller feeds every received frame to
 * thmb_rx_frame() and closes a cycle that did not complete in time with thmb_rx_expire(); whenever a
 * cycle closes, the call hands it out in *closed, ready for thmb_step().
 *
 * Protocol (docs/frames.md):
 *   SYNC (0x080) with cycle k opens cycle k (and closes a still-open previous cycle, as timed out).
 *   Desired (0x200+node; above 4 joints also Desired2, 0x500+node), Encoder (0x300+node) and Tacho
 *   (0x400+node) carrying cycle k fill it; the frame that completes them all closes it at once. Each frame passes, in this order:
 *     1. identifier known            else THMB_CAN_REJ_UNKNOWN_ID
 *     2. length = DBC length         else THMB_CAN_REJ_LENGTH
 *     3. E2E CRC and counter         else THMB_CAN_REJ_CRC / _REPEATED / _SEQUENCE (thmb_e2e.h)
 *     4. cycle: = the open cycle     else THMB_CAN_REJ_LATE (closed or older) / _EARLY (ahead, no SYNC yet)
 *        first of its kind           else THMB_CAN_REJ_DUPLICATE
 *     5. payload: every valid-flagged value finite and inside its DBC range
 *                                    else THMB_CAN_REJ_NONFINITE / _RANGE (the whole frame is rejected)
 *   A SYNC passes 1-3, then is THMB_CAN_REJ_DUPLICATE if its cycle equals the open or last closed cycle.
 *   Any other cycle number (forward jump, harness restart from 0) opens that cycle: thmb_step() sees the
 *   jump and restarts its tests (THMB_FLAG_CYCLE_GAP); it is never a fault.
 *
 * Staleness (never a fault): when a cycle closes, a sensor whose frame was not accepted, or whose
 * Valid bit was 0, is passed with enc_valid/tach_valid = false; thmb_step() reports the sample invalid.
 * A missing Desired frame (either part) is passed as NaN desired values of every joint, which thmb_step() refuses with
 * THMB_ERR_DESIRED (no test that cycle, validated values held). Each kind absent at close counts once
 * under THMB_CAN_MISSING. Values of sensors flagged invalid by the sender are passed through verbatim.
 *
 * Cost: O(frame length) per frame (E2E CRC + unpack); a closed cycle copies one thmb_input_t.
 * sizeof(thmb_rx_t) is about 200 bytes.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_RX_H
#define THMB_RX_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "thmb.h"
#include "thmb_can.h"
#include "thmb_e2e.h"
#include <thmb_frames_map.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Kinds of received frames. A robot of more than 4 joints sends its desired values in two frames, Desired and
 *  Desired2 (thmb_frames_map.h: THMB_FMAP_DESIRED_PARTS); the data kinds come first, SYNC after them. */
typedef enum {
    THMB_RX_DESIRED = 0, /**< Desired frame (0x200 + node) */
    THMB_RX_ENCODER = 1, /**< Encoder frame (0x300 + node) */
    THMB_RX_TACHO = 2,   /**< Tacho frame (0x400 + node) */
#if THMB_FMAP_DESIRED_PARTS > 1U
    THMB_RX_DESIRED2 = 3, /**< Desired2 frame (0x500 + node): the desired values of the joints after Desired's */
    THMB_RX_SYNC = 4,     /**< SYNC (0x080) */
    THMB_RX_KINDS = 5
#else
    THMB_RX_SYNC = 3, /**< SYNC (0x080) */
    THMB_RX_KINDS = 4
#endif
} thmb_rx_kind_t;

/** The frames a cycle waits for: Desired (and Desired2), Encoder, Tacho (kinds 0 .. THMB_RX_DATA_KINDS - 1). */
#define THMB_RX_DATA_KINDS (2U + THMB_FMAP_DESIRED_PARTS)

/** A closed cycle, handed out by thmb_rx_frame() / thmb_rx_expire(). */
typedef struct {
    bool valid;          /**< true: a cycle closed during this call and the fields below hold it */
    bool desired_ok;     /**< valid Desired frames (every part) were used (else in.q_des... are NaN) */
    bool timed_out;      /**< closed by thmb_rx_expire() or by the next SYNC, not by its last frame */
    uint8_t missing;     /**< number of data frame kinds not accepted (0..THMB_RX_DATA_KINDS) */
    thmb_input_t in;     /**< the monitor input of the cycle */
} thmb_rx_cycle_t;

/** Receiver context. Caller-owned (static); members are private: read them through the functions. */
typedef struct {
    thmb_e2e_rx_t e2e[THMB_RX_KINDS];
    uint32_t counters[THMB_CAN_REASONS];
    thmb_input_t in;      /* the open cycle, being filled */
    uint32_t cycle;       /* cycle of the last accepted SYNC */
    uint32_t last_closed; /* cycle of the last closed cycle */
    uint32_t ids[THMB_RX_KINDS];
    uint8_t got;          /* bit k: kind k accepted for the open cycle */
    uint8_t node;
    bool have_sync;       /* a SYNC was accepted since init */
    bool open;            /* cycle `cycle` is open */
    bool have_closed;     /* last_closed is meaningful */
    uint32_t magic;
} thmb_rx_t;

/** Initialises rx for `node` (1..THMB_FMAP_NODE_MAX: 127, or 63 for a robot of more than 3 joints). Returns
 *  THMB_ERR_NULL, THMB_ERR_RANGE (bad node) or THMB_OK. */
thmb_status_t thmb_rx_init(thmb_rx_t *rx, uint8_t node);

/**
 * Classifies and uses one received frame (11-bit identifier `id`, `len` payload bytes). When the frame
 * closes a cycle (it completes the open cycle, or it is a SYNC while a cycle is open), the cycle is
 * written to *closed and closed->valid is true; otherwise closed->valid is false. `closed` may be NULL
 * only for callers that ignore closed cycles (fuzzers). Returns the verdict (THMB_CAN_ACCEPTED or a
 * THMB_CAN_REJ_*) and counts it; NULL rx or data gives THMB_CAN_REJ_LENGTH without counting.
 * Any bytes, any length: never reads outside data[0..len-1], never fails otherwise.
 */
thmb_can_reason_t thmb_rx_frame(thmb_rx_t *rx, uint32_t id, const uint8_t *data, size_t len,
                                thmb_rx_cycle_t *closed);

/**
 * Closes the open cycle (its wait bound expired): writes it to *closed with timed_out = true and returns
 * true; returns false (closed->valid = false) when no cycle is open or an argument is NULL.
 */
bool thmb_rx_expire(thmb_rx_t *rx, thmb_rx_cycle_t *closed);

/** true while a cycle is open (a SYNC was accepted and the cycle has not closed). NULL gives false. */
bool thmb_rx_is_open(const thmb_rx_t *rx);

/** Receive counter of `reason` (0..THMB_CAN_REASONS-1) since init, wrapping at 2^32; 0 otherwise. */
uint32_t thmb_rx_counter(const thmb_rx_t *rx, int reason);

/** Copies all THMB_CAN_REASONS counters. Returns THMB_ERR_NULL or THMB_OK. */
thmb_status_t thmb_rx_get_counters(const thmb_rx_t *rx, uint32_t counters[THMB_CAN_REASONS]);

/** Frame kind of identifier `id` for this receiver's node, or THMB_RX_KINDS when it is not received. */
thmb_rx_kind_t thmb_rx_kind_of(const thmb_rx_t *rx, uint32_t id);

#ifdef __cplusplus
}
#endif

#endif /* THMB_RX_H */

/*
 * thmb_can.h - what the thmb CAN modules share: the frame buffer, CANopen-compatible COB-ID allocation
 * and the receive-verdict reasons that the Status frame counts.
 *
 * Frame layout: firmware/can/thmb.dbc is the ONE source; thmb_frames.c/.h are generated from it
 * (tools/gen_codec.sh) and docs/frames.md documents every frame. Identifiers in the DBC are those of
 * node 1; node N (1..127) uses (DBC identifier & ~0x7F) | N, exactly as CiA 301 allocates COB-IDs
 * (function code << 7 | node). SYNC 0x080 is not node-addressed.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_CAN_H
#define THMB_CAN_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "thmb_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define THMB_CAN_FD_MAX_LEN 64U  /**< longest CAN FD payload [bytes] */
#define THMB_CAN_NODE_MIN 1U     /**< smallest node id */
#define THMB_CAN_NODE_MAX 127U   /**< largest node id */
#define THMB_CAN_NODE_DEFAULT 1U /**< node of the identifiers written in thmb.dbc */
#define THMB_CAN_SFF_MASK 0x7FFU /**< 11-bit identifier mask */
#define THMB_CAN_NODE_MASK 0x07FU /**< node bits of a COB-ID */
#define THMB_CAN_SYNC_ID 0x080U  /**< SYNC COB-ID (not node-addressed) */

/** One CAN (FD) frame: 11-bit identifier, payload length 0..64 and payload. */
typedef struct {
    uint32_t id;                         /**< 11-bit identifier */
    uint8_t len;                         /**< payload length [bytes] */
    uint8_t data[THMB_CAN_FD_MAX_LEN];   /**< payload; bytes past len are 0 */
} thmb_can_frame_t;

/**
 * Why a received frame was (not) used; index of the receive counters (the Status frame carries 1..11).
 * Values are stable: they are the order of the Rej* signals in thmb.dbc.
 */
typedef enum {
    THMB_CAN_ACCEPTED = 0,       /**< used (SYNC opened a cycle, or data stored for the open cycle) */
    THMB_CAN_REJ_UNKNOWN_ID = 1, /**< identifier not received by the monitor */
    THMB_CAN_REJ_LENGTH = 2,     /**< wrong length (DLC) */
    THMB_CAN_REJ_CRC = 3,        /**< E2E CRC mismatch, or alive counter 15 */
    THMB_CAN_REJ_REPEATED = 4,   /**< E2E alive counter repeated */
    THMB_CAN_REJ_SEQUENCE = 5,   /**< E2E alive counter jumped by more than THMB_E2E_MAX_DELTA */
    THMB_CAN_REJ_NONFINITE = 6,  /**< NaN or infinite value in a valid-flagged signal */
    THMB_CAN_REJ_RANGE = 7,      /**< value outside its DBC signal range */
    THMB_CAN_REJ_LATE = 8,       /**< frame of a cycle already closed, or older than the open one */
    THMB_CAN_REJ_EARLY = 9,      /**< frame of a cycle ahead of the open one, or before the first SYNC */
    THMB_CAN_REJ_DUPLICATE = 10, /**< second valid frame of one kind for a cycle (or SYNC of the same cycle) */
    THMB_CAN_MISSING = 11,       /**< (not a verdict) data frame kinds absent when their cycle closed */
    THMB_CAN_REASONS = 12
} thmb_can_reason_t;

/** COB-ID of a DBC identifier (written for node 1) for `node`: SYNC unchanged, else dbc_id - 1 + (node & 0x7F),
 *  within 11 bits. For a function code (identifier 0x..1) that is (dbc_id & ~0x7F) | node; the Telemetry of joints
 *  4..6 sits at function code + 0x40 + node (nodes 1..63 there, THMB_FMAP_NODE_MAX). Cannot fail. */
uint32_t thmb_can_cob_id(uint32_t dbc_id, uint8_t node);

/**
 * Size of a CAN-layer type, for bindings that allocate or mirror them (host/thmb_host/can_transport.py):
 * 0 thmb_rx_t, 1 thmb_tx_t, 2 thmb_rx_cycle_t, 3 thmb_can_frame_t; 0 for other values. Cannot fail.
 */
size_t thmb_can_sizeof(int which);

/** Short name of a reason ("ACCEPTED", "UNKNOWN_ID", ...), "UNKNOWN" otherwise. Cannot fail. */
const char *thmb_can_reason_name(int reason);

#ifdef __cplusplus
}
#endif

#endif /* THMB_CAN_H */

/*
 * thmb_can.c - COB-ID allocation and reason names (thmb_can.h).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_can.h"

#include "thmb_rx.h"
#include "thmb_tx.h"

uint32_t thmb_can_cob_id(uint32_t dbc_id, uint8_t node)
{
    uint32_t id = dbc_id & THMB_CAN_SFF_MASK;
    if (id != THMB_CAN_SYNC_ID) {
        /* The DBC writes every identifier for node 1: function code + 1, or, for the Telemetry of joints 4..6,
         * function code + 0x40 + 1 (thmb_frames_map.h: THMB_FMAP_NODE_MAX keeps the sum inside its code). */
        id = ((id - 1U) + ((uint32_t)node & THMB_CAN_NODE_MASK)) & THMB_CAN_SFF_MASK;
    }
    return id;
}

const char *thmb_can_reason_name(int reason)
{
    const char *name = "UNKNOWN";
    switch (reason) {
    case (int)THMB_CAN_ACCEPTED: name = "ACCEPTED"; break;
    case (int)THMB_CAN_REJ_UNKNOWN_ID: name = "UNKNOWN_ID"; break;
    case (int)THMB_CAN_REJ_LENGTH: name = "LENGTH"; break;
    case (int)THMB_CAN_REJ_CRC: name = "CRC"; break;
    case (int)THMB_CAN_REJ_REPEATED: name = "REPEATED"; break;
    case (int)THMB_CAN_REJ_SEQUENCE: name = "SEQUENCE"; break;
    case (int)THMB_CAN_REJ_NONFINITE: name = "NONFINITE"; break;
    case (int)THMB_CAN_REJ_RANGE: name = "RANGE"; break;
    case (int)THMB_CAN_REJ_LATE: name = "LATE"; break;
    case (int)THMB_CAN_REJ_EARLY: name = "EARLY"; break;
    case (int)THMB_CAN_REJ_DUPLICATE: name = "DUPLICATE"; break;
    case (int)THMB_CAN_MISSING: name = "MISSING"; break;
    default: name = "UNKNOWN"; break;
    }
    return name;
}

size_t thmb_can_sizeof(int which)
{
    size_t n = 0U;
    switch (which) {
    case 0: n = sizeof(thmb_rx_t); break;
    case 1: n = sizeof(thmb_tx_t); break;
    case 2: n = sizeof(thmb_rx_cycle_t); break;
    case 3: n = sizeof(thmb_can_frame_t); break;
    default: n = 0U; break;
    }
    return n;
}

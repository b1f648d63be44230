/*
 * can_m4_link.c - a Cortex-M4F link probe for the CAN layer (make check-codec): calls every public
 * function of firmware/can so that the linker keeps exactly what a target uses, then the rule checks the
 * linked image for soft-double helpers (__aeabi_d*, __aeabi_f2d, ...). Never run; only linked.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdint.h>

#include "thmb_rx.h"
#include "thmb_tx.h"

void can_m4_entry(void);

static thmb_rx_t rx;
static thmb_tx_t tx;
static thmb_rx_cycle_t cyc;
static thmb_output_t out;
static thmb_diag_t diag;
static thmb_can_frame_t frames[THMB_TX_MAX_FRAMES];
static volatile uint8_t bytes[THMB_CAN_FD_MAX_LEN];
static volatile uint32_t sink;

void can_m4_entry(void)
{
    uint8_t buf[THMB_CAN_FD_MAX_LEN];
    uint32_t counters[THMB_CAN_REASONS];
    uint32_t n = 0U;
    for (uint32_t i = 0U; i < THMB_CAN_FD_MAX_LEN; i++) {
        buf[i] = bytes[i];
    }
    (void)thmb_rx_init(&rx, 1U);
    (void)thmb_tx_init(&tx, 1U);
    sink = (uint32_t)thmb_rx_frame(&rx, sink, buf, (size_t)sink, &cyc);
    sink += (uint32_t)thmb_rx_expire(&rx, &cyc);
    sink += (uint32_t)thmb_rx_is_open(&rx) + thmb_rx_counter(&rx, 1) + (uint32_t)thmb_rx_kind_of(&rx, sink);
    (void)thmb_rx_get_counters(&rx, counters);
    (void)thmb_tx_cycle(&tx, THMB_OK, &out, &cyc, counters, &diag, frames, &n);
    (void)thmb_tx_heartbeat(&tx, THMB_HB_OPERATIONAL, &frames[0]);
    sink += n + thmb_tx_emcy_count(&tx) + thmb_e2e_crc8(buf, 8U, 0U) + (uint32_t)thmb_e2e_next_counter(3U);
    (void)thmb_e2e_protect(buf, 8U, 0U, 0x123U, 1U);
    sink += (uint32_t)thmb_e2e_check(&rx.e2e[0], buf, 8U, 8U, 0U, 0x123U);
    sink += (uint32_t)(uintptr_t)thmb_e2e_class_name(1) + (uint32_t)(uintptr_t)thmb_can_reason_name(1);
    sink += thmb_can_cob_id(0x181U, 5U) + frames[0].data[0];
}

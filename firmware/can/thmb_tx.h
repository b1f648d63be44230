/*
 * thmb_tx.h - the monitor's answer to one cycle as CAN frames: Status, EMCY on a new detection, and the
 * three per-joint Telemetry frames; plus the Heartbeat. Pure functions of the monitor's outputs.
 *
 * Per closed cycle, thmb_tx_cycle() builds, in this send order:
 *   1. Status      (0x180 + node)  step status, valid-sample bits, flags, per-joint isolation / fault /
 *                                  checked / tests / sample bits, the receive counters (thmb_rx, modulo
 *                                  2^16 on the wire), the step cost (last, worst) and the overrun count
 *   2. EMCY        (0x080 + node)  one per joint whose isolation changed this cycle (step status THMB_OK):
 *                                  to PENDING 0x7300, ENCODER 0x7320, TACHO 0x7310, BOTH 0x7300 (Sensor = 4),
 *                                  ESCALATED 0xFF01 (stop request), back to NONE 0x0000 (error reset); CiA 301
 *                                  layout (docs/frames.md)
 *   3. TelemetryJ1..J3 (0x280/0x380/0x480 + node)  residuals, bounds, ratios, validated values,
 *                                  uncertainties, u, f_bound and jerk of each joint, float32 bit-for-bit
 *                                  (with the low 16 bits of the cycle)
 * Every frame is packed by the generated codec (thmb_frames.h) after a range check of every signal
 * (the generated pack masks but never checks), then E2E-protected (thmb_e2e.h) with its own alive counter.
 * A frame whose check fails is left out (never sent half-right) and THMB_ERR_RANGE is returned.
 *
 * Cost: O(1): 4..7 frame packs and CRCs (about 300 bytes of CRC per cycle).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_TX_H
#define THMB_TX_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "thmb.h"
#include "thmb_can.h"
#include "thmb_rx.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Frames the monitor sends (index of the alive counters): Status, one Telemetry frame per joint
 *  (THMB_TX_TELEMETRY_J1 + j for joint j, 0-based), EMCY, Heartbeat. */
typedef enum {
    THMB_TX_STATUS = 0,
    THMB_TX_TELEMETRY_J1 = 1,
    THMB_TX_EMCY = 1 + THMB_NJ,
    THMB_TX_HEARTBEAT = 2 + THMB_NJ,
    THMB_TX_KINDS = 3 + THMB_NJ
} thmb_tx_kind_t;

#define THMB_TX_MAX_FRAMES (1U + (2U * (uint32_t)THMB_NJ)) /**< Status + up to NJ EMCY + NJ Telemetry */

/** CiA 301 emergency error codes sent by thmb (sensor class 0x73xx; see docs/frames.md). */
#define THMB_EMCY_RESET 0x0000U          /**< error reset: the joint's isolation went back to NONE */
#define THMB_EMCY_SENSOR 0x7300U         /**< sensor fault, not yet isolated (PENDING) or both sensors */
#define THMB_EMCY_SENSOR_SPEED 0x7310U   /**< tachometer (speed sensor) isolated as faulty */
#define THMB_EMCY_SENSOR_POSITION 0x7320U /**< encoder (position sensor) isolated as faulty */
#define THMB_EMCY_STOP_REQUEST 0xFF01U   /**< device specific: a fault flagged PENDING was not isolated within
                                              cfg.pending_max cycles (ESCALATED): the joint asks for a stop */
#define THMB_EMCY_REGISTER 0x21U         /**< error register 0x1001: generic (bit 0) + device profile (bit 5) */

/** Heartbeat states (CiA 301 NMT state codes). */
#define THMB_HB_BOOTUP 0x00U
#define THMB_HB_STOPPED 0x04U
#define THMB_HB_OPERATIONAL 0x05U

/** Transmitter context. Caller-owned (static); members are private. */
typedef struct {
    uint32_t ids[THMB_TX_KINDS];
    uint8_t counter[THMB_TX_KINDS]; /* next alive counter per frame kind */
    uint8_t iso[THMB_NJ];           /* isolation state last reported per joint */
    uint8_t node;
    uint32_t emcy_sent;
    uint32_t magic;
} thmb_tx_t;

/** Initialises tx for `node` (1..THMB_FMAP_NODE_MAX, as thmb_rx_init()). Returns THMB_ERR_NULL, THMB_ERR_RANGE or
 *  THMB_OK. */
thmb_status_t thmb_tx_init(thmb_tx_t *tx, uint8_t node);

/**
 * Builds the frames answering one closed cycle into frames[0..*n_frames-1] (send them in this order).
 *   step_status  what thmb_step() returned for cyc->in
 *   out          thmb_step()'s output (and thmb_note_cost()'s overrun flag)
 *   cyc          the closed cycle from thmb_rx (cycle number, valid bits, desired_ok, timed_out)
 *   rx_counters  the THMB_CAN_REASONS receive counters (thmb_rx_get_counters())
 *   diag         thmb_get_diag() after the step (cost_last, cost_worst, overruns)
 * Returns THMB_ERR_NULL, THMB_ERR_NOT_INIT, THMB_ERR_RANGE (a frame failed its range check and was left
 * out; the others are built), or THMB_OK.
 */
thmb_status_t thmb_tx_cycle(thmb_tx_t *tx, thmb_status_t step_status, const thmb_output_t *out,
                            const thmb_rx_cycle_t *cyc, const uint32_t rx_counters[THMB_CAN_REASONS],
                            const thmb_diag_t *diag, thmb_can_frame_t frames[THMB_TX_MAX_FRAMES],
                            uint32_t *n_frames);

/** Builds one Heartbeat frame with `state` (0..127). Returns THMB_ERR_NULL, THMB_ERR_NOT_INIT, THMB_ERR_RANGE. */
thmb_status_t thmb_tx_heartbeat(thmb_tx_t *tx, uint8_t state, thmb_can_frame_t *frame);

/** Number of EMCY frames built since init. NULL gives 0. */
uint32_t thmb_tx_emcy_count(const thmb_tx_t *tx);

#ifdef __cplusplus
}
#endif

#endif /* THMB_TX_H */

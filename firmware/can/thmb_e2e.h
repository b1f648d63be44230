/*
 * thmb_e2e.h - end-to-end protection of thmb CAN frames: an AUTOSAR E2E profile 11 (P11) work-alike.
 *
 * Profile (chosen: P11, DataID mode BOTH; AUTOSAR "Specification of SW-C End-to-End Communication
 * Protection Library", profile 11; golden vector of ../shared/reference/can-and-harness.md section 4):
 *
 *   - A 2-byte E2E header at byte offset `off` of the frame: byte off = CRC-8, the low nibble of byte off+1
 *     = alive counter 0..14 (15 is invalid). The high nibble of byte off+1 is payload (0 in thmb frames).
 *   - CRC-8 with polynomial 0x1D (SAE J1850 polynomial), start value 0x00, no reflection, no final XOR
 *     (the catalogue's CRC-8/GSM-A, check("123456789") = 0x37), computed over
 *         DataID low byte, DataID high byte, then every frame byte except the CRC byte, in order.
 *     thmb uses DataID = the frame's 11-bit CAN identifier (node applied), so a frame replayed under
 *     another identifier or for another node fails the CRC (masquerade protection).
 *   - Golden vector: DataID 0x0123, frame `_ 01 11 22 33 44 55 66` -> CRC 0x80 (frame 80 01 11 22 33 44 55 66).
 *
 * Receiver (thmb_e2e_check), per identifier, in the spirit of E2E_P11Check:
 *   LENGTH_ERROR    the frame length differs from the expected length (state unchanged)
 *   CRC_ERROR       CRC mismatch, or alive counter 15 (state unchanged)
 *   OK              first frame seen, or counter delta (rx - last) mod 15 in 1..THMB_E2E_MAX_DELTA
 *                   (a delta of 2..MAX_DELTA means 1..MAX_DELTA-1 frames were lost: AUTOSAR OKSOMELOST)
 *   REPEATED        delta 0 (the same counter again)
 *   WRONG_SEQUENCE  delta above THMB_E2E_MAX_DELTA (lost frames, out of order, restarted sender);
 *                   the receiver re-synchronises on it: the next frame with delta 1 is OK again
 *   MISSING         not returned by thmb_e2e_check: thmb_rx assigns it when a cycle closes without a frame
 * After any CRC-valid frame the state stores its counter.
 *
 * Staleness is not a fault: a sensor with no OK frame for a cycle is passed to thmb_step() as invalid.
 *
 * All functions are pure (no I/O, no heap, no globals but a const table), O(frame length), C99.
 * Cost: one table look-up and one XOR per byte (64-byte frame: 65 look-ups).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_E2E_H
#define THMB_E2E_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "thmb_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define THMB_E2E_COUNTER_MAX 14U  /**< largest valid alive counter (P11: 0..14, 15 invalid) */
#define THMB_E2E_COUNTER_MOD 15U  /**< counters wrap 14 -> 0 */
#define THMB_E2E_MAX_DELTA 3U     /**< largest counter delta still accepted (up to 2 frames lost) */
#define THMB_E2E_HEADER_LEN 2U    /**< CRC byte + counter byte */

/** Receiver classification of one frame. The numeric values are stable (tests, logs). */
typedef enum {
    THMB_E2E_OK = 0,             /**< accepted (new data; possibly some frames lost in between) */
    THMB_E2E_REPEATED = 1,       /**< same alive counter as the previous valid frame */
    THMB_E2E_WRONG_SEQUENCE = 2, /**< counter jumped by more than THMB_E2E_MAX_DELTA */
    THMB_E2E_CRC_ERROR = 3,      /**< CRC mismatch or invalid counter 15 */
    THMB_E2E_LENGTH_ERROR = 4,   /**< wrong frame length (or NULL/too-short buffer) */
    THMB_E2E_MISSING = 5         /**< no frame when one was due (assigned by the cycle assembler) */
} thmb_e2e_class_t;

/** Receiver state of one identifier. Zero-initialise (or thmb_e2e_rx_init()) before the first frame. */
typedef struct {
    uint8_t last_counter; /**< counter of the last CRC-valid frame */
    bool have_last;       /**< false until the first CRC-valid frame */
} thmb_e2e_rx_t;

/**
 * CRC-8/GSM-A (poly 0x1D, no reflection, no final XOR) of len bytes, continuing from `crc` (start 0x00).
 * NULL with len > 0 returns `crc` unchanged. Cannot fail.
 */
uint8_t thmb_e2e_crc8(const uint8_t *data, size_t len, uint8_t crc);

/**
 * The P11 CRC of a frame: over DataID lo, DataID hi and frame[0..len-1] without frame[off].
 * Returns 0 for NULL, or off + 2 > len (no valid header). Cannot fail.
 */
uint8_t thmb_e2e_p11_crc(const uint8_t *frame, size_t len, size_t off, uint16_t data_id);

/**
 * Protects a packed frame in place: writes `counter` into the low nibble of frame[off + 1] (the high
 * nibble is kept) and then the CRC into frame[off]. Returns THMB_ERR_NULL, THMB_ERR_RANGE (counter > 14,
 * or off + 2 > len), else THMB_OK.
 */
thmb_status_t thmb_e2e_protect(uint8_t *frame, size_t len, size_t off, uint16_t data_id, uint8_t counter);

/** Next alive counter after `counter` (0..14 -> 1..14, 0). Values above 14 give 0. Cannot fail. */
uint8_t thmb_e2e_next_counter(uint8_t counter);

/** Resets a receiver state (the next CRC-valid frame is OK whatever its counter). NULL is ignored. */
void thmb_e2e_rx_init(thmb_e2e_rx_t *st);

/**
 * Checks one received frame of `len` bytes against the expected length, its CRC and the counter state,
 * and updates the state as documented above. NULL st or frame gives THMB_E2E_LENGTH_ERROR.
 * Never reads outside frame[0..len-1]. Cannot fail otherwise.
 */
thmb_e2e_class_t thmb_e2e_check(thmb_e2e_rx_t *st, const uint8_t *frame, size_t len, size_t expected_len,
                                size_t off, uint16_t data_id);

/** Short name of a classification ("OK", "REPEATED", ...), "UNKNOWN" otherwise. Cannot fail. */
const char *thmb_e2e_class_name(int cls);

#ifdef __cplusplus
}
#endif

#endif /* THMB_E2E_H */

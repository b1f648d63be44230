/*
 * m4_cycles.h - step cost counter of the Cortex-M4 port: DWT CYCCNT on a board, SysTick as a fallback.
 *
 * m4_cycles_init() enables the Data Watchpoint and Trace unit's cycle counter (DEMCR.TRCENA, DWT_CTRL.CYCCNTENA)
 * and checks that it really counts. QEMU does not emulate the DWT (reads give 0), so there it falls back to
 * SysTick clocked from the processor clock (CLKSOURCE = 1, 24-bit, reload 0xFFFFFF). On QEMU SysTick follows
 * QEMU's virtual clock: run with `-icount shift=N,align=off,sleep=off` and it advances deterministically with
 * the number of executed guest instructions (2^N ns per instruction at the board's 25 MHz SysTick clock), so
 * the "cost" of a step is an instruction count scaled by 2^N / 40 ns, not a cycle count. On silicon both
 * counters count core clock cycles.
 *
 * Cost: m4_cycles_now() is one volatile load (DWT) or a load and a subtraction (SysTick); its own cost is
 * measured by m4_cycles_init() and subtracted by m4_cycles_elapsed().
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_M4_CYCLES_H
#define THMB_M4_CYCLES_H

#include <stdint.h>

/** Which counter m4_cycles_init() selected. */
typedef enum {
    M4_COUNTER_DWT = 0,     /**< DWT->CYCCNT, 32 bit, core clock */
    M4_COUNTER_SYSTICK = 1  /**< SysTick current value, 24 bit (elapsed < 2^24 ticks), processor clock */
} m4_counter_t;

/** Enables the cycle counter and measures the cost of an empty begin/end pair. Cannot fail. */
m4_counter_t m4_cycles_init(void);

/** A raw, increasing time stamp in counter units (wraps at 2^32 for DWT, 2^24 for SysTick). */
uint32_t m4_cycles_now(void);

/** Counter units from stamp `start` to now, less the measured overhead of the stamps themselves. */
uint32_t m4_cycles_elapsed(uint32_t start);

/** The counter selected by m4_cycles_init() (M4_COUNTER_DWT before it is called). */
m4_counter_t m4_cycles_source(void);

/** Overhead of an empty m4_cycles_now()/m4_cycles_elapsed() pair, subtracted from every measurement. */
uint32_t m4_cycles_overhead(void);

#endif /* THMB_M4_CYCLES_H */

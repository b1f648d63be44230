/*
 * m4_cycles.c - DWT CYCCNT / SysTick step cost counter. See m4_cycles.h.
 * Register addresses: ARMv7-M Architecture Reference Manual (DDI 0403), C1.6 (DEMCR), C1.8 (DWT), B3.3 (SysTick).
 *
 * SPDX-License-Identifier: MIT
 */
#include "m4_cycles.h"

#define REG32(addr) (*(volatile uint32_t *)(addr))

#define DEMCR REG32(0xE000EDFCU)
#define DEMCR_TRCENA (1UL << 24)
#define DWT_CTRL REG32(0xE0001000U)
#define DWT_CTRL_CYCCNTENA (1UL << 0)
#define DWT_CTRL_NOCYCCNT (1UL << 25)
#define DWT_CYCCNT REG32(0xE0001004U)
#define DWT_LAR REG32(0xE0001FB0U) /* lock access register: needed on Cortex-M7, ignored on M4 */
#define DWT_LAR_KEY 0xC5ACCE55U

#define SYST_CSR REG32(0xE000E010U)
#define SYST_RVR REG32(0xE000E014U)
#define SYST_CVR REG32(0xE000E018U)
#define SYST_CSR_ENABLE (1UL << 0)
#define SYST_CSR_CLKSOURCE (1UL << 2)
#define SYST_MASK 0x00FFFFFFUL

static m4_counter_t source = M4_COUNTER_DWT;
static uint32_t overhead = 0U;

uint32_t m4_cycles_now(void)
{
    uint32_t t = 0U;
    if (source == M4_COUNTER_DWT) {
        t = DWT_CYCCNT;
    } else {
        t = (SYST_MASK - SYST_CVR) & SYST_MASK; /* SysTick counts down: turn it into an up-count */
    }
    return t;
}

uint32_t m4_cycles_elapsed(uint32_t start)
{
    const uint32_t now = m4_cycles_now();
    uint32_t d = now - start;
    uint32_t cost = 0U;
    if (source == M4_COUNTER_SYSTICK) {
        d &= SYST_MASK;
    }
    if (d > overhead) {
        cost = d - overhead;
    }
    return cost;
}

m4_counter_t m4_cycles_source(void)
{
    return source;
}

uint32_t m4_cycles_overhead(void)
{
    return overhead;
}

m4_counter_t m4_cycles_init(void)
{
    uint32_t a = 0U;
    uint32_t b = 0U;
    uint32_t i = 0U;
    volatile uint32_t spin = 0U;

    DEMCR |= DEMCR_TRCENA;
    DWT_LAR = DWT_LAR_KEY;
    DWT_CYCCNT = 0U;
    DWT_CTRL |= DWT_CTRL_CYCCNTENA;
    a = DWT_CYCCNT;
    for (i = 0U; i < 16U; i++) {
        spin = spin + 1U;
    }
    b = DWT_CYCCNT;
    if (((DWT_CTRL & DWT_CTRL_NOCYCCNT) != 0U) || (b == a)) {
        /* No working DWT cycle counter (QEMU, or a core without one): SysTick on the processor clock. */
        SYST_CSR = 0U;
        SYST_RVR = SYST_MASK;
        SYST_CVR = 0U;
        SYST_CSR = SYST_CSR_ENABLE | SYST_CSR_CLKSOURCE;
        source = M4_COUNTER_SYSTICK;
    } else {
        source = M4_COUNTER_DWT;
    }
    /* Overhead of an empty measurement: the smallest of a few tries. */
    overhead = 0U;
    {
        uint32_t best = 0xFFFFFFFFU;
        for (i = 0U; i < 8U; i++) {
            const uint32_t t0 = m4_cycles_now();
            const uint32_t d = m4_cycles_elapsed(t0);
            if (d < best) {
                best = d;
            }
        }
        overhead = best;
    }
    return source;
}

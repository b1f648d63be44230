/*
 * m4_main.c - Cortex-M4 side of the profiling application: semihosting output, DWT/SysTick step cost, stack
 * painting. See profile_app.h. On QEMU the cost unit is SysTick ticks under -icount (an instruction count
 * scaled by 2^shift / 40 ns); on a board with a DWT it is core clock cycles.
 *
 * Output goes through semihosting (QEMU, OpenOCD, pyOCD). Built with -DTHMB_M4_OUT_ITM it goes to ITM stimulus
 * port 0 instead (SWO trace; the debugger must configure the TPIU/SWO pin and enable ITM port 0), no semihosting
 * call is made at all (the command line is then empty: default passes) and the image ends in a WFI loop.
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdint.h>

#include "m4_cycles.h"
#include "profile_app.h"
#include "semihost.h"

#define STACK_PATTERN 0xC0FFEE55U
#define PAINT_BYTES 4096U /* window painted below the caller's SP; a depth equal to it means "at least" */

extern uint32_t thmb_stack_limit;

int main(void);

#ifdef THMB_M4_OUT_ITM
#define ITM_PORT0_U8 (*(volatile uint8_t *)0xE0000000U)
#define ITM_PORT0_U32 (*(volatile uint32_t *)0xE0000000U)
#define ITM_TER (*(volatile uint32_t *)0xE0000E00U)
#define ITM_TCR (*(volatile uint32_t *)0xE0000E80U)

void thmb_app_write(const char *s, size_t n)
{
    size_t i = 0U;
    if (((ITM_TCR & 1U) == 0U) || ((ITM_TER & 1U) == 0U)) {
        return; /* ITM or port 0 not enabled by the debugger: drop the output */
    }
    for (i = 0U; i < n; i++) {
        while (ITM_PORT0_U32 == 0U) {
            /* FIFO full */
        }
        ITM_PORT0_U8 = (uint8_t)s[i];
    }
}
#else
void thmb_app_write(const char *s, size_t n)
{
    semihost_write(s, n);
}
#endif

uint32_t thmb_app_cost_begin(void)
{
    return m4_cycles_now();
}

uint32_t thmb_app_cost_end(uint32_t start)
{
    return m4_cycles_elapsed(start);
}

/* A leaf that pushes nothing (checked in the disassembly by test/target/check_image.py), so the SP it reads
 * is the caller's SP at the call. */
__attribute__((noinline)) uintptr_t thmb_app_stack_paint(void)
{
    uintptr_t sp = 0U;
    volatile uint32_t *p = &thmb_stack_limit;
    /* TIDY-DEVIATION(hicpp-no-assembler): the stack pass needs the caller's SP itself, which C cannot name
     * (CMSIS's __get_MSP() is the same MRS/MOV); this leaf is checked to push nothing (test/target). */
    __asm__ volatile("mov %0, sp" : "=r"(sp)); /* NOLINT(hicpp-no-assembler) */
    if ((sp - (uintptr_t)p) > PAINT_BYTES) {
        p = (volatile uint32_t *)(sp - PAINT_BYTES);
    }
    while ((uintptr_t)p < sp) {
        *p = STACK_PATTERN;
        p++;
    }
    return sp;
}

uint32_t thmb_app_stack_depth(uintptr_t sp)
{
    const volatile uint32_t *p = &thmb_stack_limit;
    if ((sp - (uintptr_t)p) > PAINT_BYTES) {
        p = (const volatile uint32_t *)(sp - PAINT_BYTES);
    }
    while (((uintptr_t)p < sp) && (*p == STACK_PATTERN)) {
        p++;
    }
    return (uint32_t)(sp - (uintptr_t)p);
}

int main(void)
{
    static char cmdline[128];
    const m4_counter_t src = m4_cycles_init();
#ifndef THMB_M4_OUT_ITM
    (void)semihost_get_cmdline(cmdline, sizeof cmdline);
#endif
    thmb_app_write("# cost counter: ", 16U);
    if (src == M4_COUNTER_DWT) {
        thmb_app_write("DWT CYCCNT (core cycles)\n", 25U);
    } else {
        thmb_app_write("SysTick (no DWT: QEMU -icount ticks)\n", 37U);
    }
#ifdef THMB_M4_OUT_ITM
    (void)thmb_app_main(cmdline); /* no semihosting exit: the status is in the output's E line */
    for (;;) {
        /* TIDY-DEVIATION(hicpp-no-assembler): WFI (idle until the debugger stops the core) has no C form;
         * CMSIS's __WFI() is the same instruction. */
        __asm__ volatile("wfi"); /* NOLINT(hicpp-no-assembler) */
    }
#else
    return thmb_app_main(cmdline);
#endif
}

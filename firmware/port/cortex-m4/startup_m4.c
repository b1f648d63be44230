/*
 * startup_m4.c - vector table and reset handler of the Cortex-M4F profiling image.
 *
 * Reset_Handler: enables the FPU (CPACR CP10/CP11 full access, then DSB/ISB, before any FP instruction),
 * copies .data from its load address to RAM, zeroes .bss, calls main() and reports main's return value
 * as the exit status through semihosting (QEMU's exit code). A fault handler reports the exception number
 * (exit status 100 + IPSR) instead of hanging, so a crashed image fails the test instead of timing out.
 *
 * The vector table holds the 16 ARMv7-M system entries only: the image enables no device interrupt, so no
 * IRQ entry can be taken (an STM32G474 has 102; append them if the application enables interrupts).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdint.h>

#include "semihost.h"

/* Provided by the linker script. */
extern uint32_t thmb_data_load;
extern uint32_t thmb_data_start;
extern uint32_t thmb_data_end;
extern uint32_t thmb_bss_start;
extern uint32_t thmb_bss_end;
extern uint32_t thmb_stack_top;

int main(void);
void Reset_Handler(void) __attribute__((noreturn));
void Fault_Handler(void) __attribute__((noreturn));

#define CPACR (*(volatile uint32_t *)0xE000ED88U)
#define CPACR_CP10_CP11_FULL (0xFUL << 20)

void Reset_Handler(void)
{
    volatile uint32_t *src = &thmb_data_load;
    volatile uint32_t *dst = &thmb_data_start;
    int rc = 0;

    CPACR |= CPACR_CP10_CP11_FULL;
    /* TIDY-DEVIATION(hicpp-no-assembler): the CPACR write takes effect only after DSB + ISB (ARMv7-M ARM B3.2.20);
     * C has no barrier, and this is what CMSIS's __DSB()/__ISB() expand to (no CMSIS headers in this port). */
    __asm__ volatile("dsb\n\tisb" ::: "memory"); /* NOLINT(hicpp-no-assembler) */

    /* thmb_data_start/thmb_data_end: the two ends of the .data output section (thmb_m4_sections.ld). */
    while (dst < &thmb_data_end) {
        *dst = *src;
        dst++;
        src++;
    }
    dst = &thmb_bss_start;
    /* CPPCHECK-DEVIATION(comparePointers): thmb_bss_start/thmb_bss_end are the two ends of the .bss output section
     * (thmb_m4_sections.ld), declared as separate objects only because C cannot name a region the linker lays
     * out; comparing their addresses is the standard startup loop (CMSIS, newlib crt0). */
    /* cppcheck-suppress comparePointers */
    while (dst < &thmb_bss_end) {
        *dst = 0U;
        dst++;
    }
    rc = main();
    semihost_exit((uint32_t)rc);
}

void Fault_Handler(void)
{
    uint32_t ipsr = 0U;
    /* TIDY-DEVIATION(hicpp-no-assembler): IPSR (the exception number) is a special register readable only by MRS;
     * C cannot express it (CMSIS's __get_IPSR() is the same one instruction). */
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr)); /* NOLINT(hicpp-no-assembler) */
    semihost_write0("FATAL: exception taken, status = 100 + exception number\n");
    semihost_exit(100U + (ipsr & 0x1FFU));
}

typedef void (*vector_t)(void);

/* Referenced by the linker script only (KEEP(*(.isr_vector))); declared for MISRA C:2012 Rule 8.4. */
extern const vector_t thmb_m4_vectors[16];

/* Entry 0 is the initial stack pointer; ARMv7-M loads it before jumping to entry 1. */
__attribute__((section(".isr_vector"), used)) const vector_t thmb_m4_vectors[16] = {
    (vector_t)(uintptr_t)&thmb_stack_top,
    Reset_Handler,
    Fault_Handler, /* NMI */
    Fault_Handler, /* HardFault */
    Fault_Handler, /* MemManage */
    Fault_Handler, /* BusFault */
    Fault_Handler, /* UsageFault */
    0, 0, 0, 0,    /* reserved */
    Fault_Handler, /* SVCall */
    Fault_Handler, /* DebugMonitor */
    0,             /* reserved */
    Fault_Handler, /* PendSV */
    Fault_Handler, /* SysTick (never enabled as an interrupt) */
};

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
extern uint32_t __data_load__;
extern uint32_t __data_start__;
extern uint32_t __data_end__;
extern uint32_t __bss_start__;
extern uint32_t __bss_end__;
extern uint32_t __stack_top__;

int main(void);
void Reset_Handler(void) __attribute__((noreturn));
void Fault_Handler(void) __attribute__((noreturn));

#define CPACR (*(volatile uint32_t *)0xE000ED88U)
#define CPACR_CP10_CP11_FULL (0xFUL << 20)

void Reset_Handler(void)
{
    volatile uint32_t *src = &__data_load__;
    volatile uint32_t *dst = &__data_start__;
    int rc;

    CPACR |= CPACR_CP10_CP11_FULL;
    __asm__ volatile("dsb\n\tisb" ::: "memory");

    while (dst < &__data_end__) {
        *dst = *src;
        dst++;
        src++;
    }
    dst = &__bss_start__;
    while (dst < &__bss_end__) {
        *dst = 0U;
        dst++;
    }
    rc = main();
    semihost_exit((uint32_t)rc);
}

void Fault_Handler(void)
{
    uint32_t ipsr;
    __asm__ volatile("mrs %0, ipsr" : "=r"(ipsr));
    semihost_write0("FATAL: exception taken, status = 100 + exception number\n");
    semihost_exit(100U + (ipsr & 0x1FFU));
}

typedef void (*vector_t)(void);

/* Entry 0 is the initial stack pointer; ARMv7-M loads it before jumping to entry 1. */
__attribute__((section(".isr_vector"), used)) const vector_t thmb_m4_vectors[16] = {
    (vector_t)(uintptr_t)&__stack_top__,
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

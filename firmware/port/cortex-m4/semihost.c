/*
 * semihost.c - minimal ARM semihosting (SYS_OPEN, SYS_WRITE0, SYS_WRITE, SYS_EXIT_EXTENDED).
 * See semihost.h. The operation number goes in r0, the argument (a pointer to a parameter block) in r1,
 * the result comes back in r0 (ARM "Semihosting for AArch32 and AArch64", version 2.0).
 *
 * SPDX-License-Identifier: MIT
 */
#include "semihost.h"

#define SYS_OPEN 0x01U
#define SYS_WRITE0 0x04U
#define SYS_WRITE 0x05U
#define SYS_GET_CMDLINE 0x15U
#define SYS_EXIT_EXTENDED 0x20U
#define ADP_STOPPED_APPLICATION_EXIT 0x20026U
#define OPEN_MODE_W 4U /* "w" in the SYS_OPEN mode table */

static uint32_t semihost_call(uint32_t op, const void *arg)
{
    /* TIDY-DEVIATION(hicpp-no-assembler): a semihosting call is the BKPT 0xAB instruction with the operation in r0
     * and its argument in r1 (the ARM semihosting ABI); C can neither bind a variable to a register nor emit BKPT.
     * The assembly is confined to these three lines. */
    /* NOLINTBEGIN(hicpp-no-assembler) */
    register uint32_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    /* NOLINTEND(hicpp-no-assembler) */
    return r0;
}

void semihost_write0(const char *s)
{
    (void)semihost_call(SYS_WRITE0, s);
}

void semihost_write(const char *buf, size_t n)
{
    static uint32_t tt_handle = 0xFFFFFFFFU; /* the ":tt" handle, opened on the first write */
    if (tt_handle == 0xFFFFFFFFU) {
        static const char tt[] = ":tt";
        const uint32_t open_args[3] = {(uint32_t)(uintptr_t)tt, OPEN_MODE_W, 3U};
        tt_handle = semihost_call(SYS_OPEN, open_args);
    }
    if (n > 0U) {
        const uint32_t write_args[3] = {tt_handle, (uint32_t)(uintptr_t)buf, (uint32_t)n};
        (void)semihost_call(SYS_WRITE, write_args);
    }
}

int semihost_get_cmdline(char *buf, size_t n)
{
    int rc = -1;
    if ((buf != NULL) && (n > 0U)) {
        uint32_t args[2] = {(uint32_t)(uintptr_t)buf, (uint32_t)n};
        buf[0] = '\0';
        if (semihost_call(SYS_GET_CMDLINE, args) == 0U) {
            rc = 0;
        } else {
            buf[0] = '\0';
        }
    }
    return rc;
}

void semihost_exit(uint32_t code)
{
    const uint32_t args[2] = {ADP_STOPPED_APPLICATION_EXIT, code};
    for (;;) {
        (void)semihost_call(SYS_EXIT_EXTENDED, args);
    }
}

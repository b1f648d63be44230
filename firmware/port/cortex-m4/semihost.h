/*
 * semihost.h - the three ARM semihosting calls the profiling image needs (no newlib, no printf).
 *
 * Semihosting traps to the debugger (QEMU with -semihosting-config enable=on,target=native, OpenOCD with
 * `arm semihosting enable`, pyOCD with `-S`) through `bkpt 0xAB`. Without a debugger attached the core
 * enters HardFault / lockup on the BKPT instruction, so use these only in the profiling image, never in
 * production firmware. Each call costs a debug trap (microseconds on a board, far more than a step): the
 * application never calls them inside a measured region.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_SEMIHOST_H
#define THMB_SEMIHOST_H

#include <stddef.h>
#include <stdint.h>

/** Writes the NUL-terminated string s to the debugger console (SYS_WRITE0). Cannot fail. */
void semihost_write0(const char *s);

/** Writes n bytes of buf to the debugger console (SYS_OPEN ":tt" once, then SYS_WRITE). Cannot fail. */
void semihost_write(const char *buf, size_t n);

/**
 * Copies the command line the debugger passes (SYS_GET_CMDLINE; QEMU: -append "...") into buf (NUL-terminated,
 * at most n - 1 characters). Returns 0 on success, -1 when the debugger does not provide one (buf is then "").
 */
int semihost_get_cmdline(char *buf, size_t n);

/** Ends the session with exit status code (SYS_EXIT_EXTENDED, ADP_Stopped_ApplicationExit). Never returns. */
void semihost_exit(uint32_t code) __attribute__((noreturn));

#endif /* THMB_SEMIHOST_H */

/*
 * host_ref.c - host reference run of the profiling application: the same profile_app.c and the same canned
 * inputs (thmb_canned.c), linked against the host build of the core (build/host/libthmb.a), writing the same
 * lines to stdout. test/target/compare.py compares its O/D lines with the emulated Cortex-M4's.
 * Cost unit here: nanoseconds of CLOCK_MONOTONIC (not compared; only the overrun pass uses it).
 *
 *     host_ref ["compare overrun"]
 *
 * SPDX-License-Identifier: MIT
 */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "profile_app.h"

void thmb_app_write(const char *s, size_t n)
{
    (void)fwrite(s, 1U, n, stdout);
}

static uint32_t now_ns(void)
{
    struct timespec ts;
    (void)clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint32_t)((uint64_t)ts.tv_sec * 1000000000ULL + (uint64_t)ts.tv_nsec);
}

uint32_t thmb_app_cost_begin(void)
{
    return now_ns();
}

uint32_t thmb_app_cost_end(uint32_t start)
{
    return now_ns() - start;
}

uintptr_t thmb_app_stack_paint(void)
{
    return 0U;
}

uint32_t thmb_app_stack_depth(uintptr_t sp)
{
    (void)sp;
    return 0U;
}

int main(int argc, char **argv)
{
    char cmdline[128] = "";
    int i;
    for (i = 1; i < argc; i++) {
        if (strlen(cmdline) + strlen(argv[i]) + 2U < sizeof cmdline) {
            if (i > 1) {
                (void)strcat(cmdline, " ");
            }
            (void)strcat(cmdline, argv[i]);
        }
    }
    return thmb_app_main(cmdline);
}

/*
 * trig_log_m4.c - linked only into the "trig-log" variant of the profiling image (-Wl,--wrap=sinf,--wrap=cosf):
 * every sinf()/cosf() the core calls on the emulated Cortex-M4 is forwarded to newlib and logged as
 *     T s <x bits> <sinf(x) bits>      /      T c <x bits> <cosf(x) bits>
 * so that test/target/trig_replay_host.c can give the host build exactly the target's libm results. With the
 * same trig values, the host and M4 outputs must then be bit-identical: the only source of difference left
 * is the libm (newlib's fdlibm sinf/cosf with fused multiply-adds vs glibc's sinf/cosf/sincosf).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdint.h>
#include <string.h>

#include "profile_app.h"

float __real_sinf(float x);
float __real_cosf(float x);
float __wrap_sinf(float x);
float __wrap_cosf(float x);

static void log_pair(char kind, float x, float r)
{
    static const char digits[] = "0123456789abcdef";
    char buf[24];
    uint32_t a;
    uint32_t b;
    int i;
    memcpy(&a, &x, sizeof a);
    memcpy(&b, &r, sizeof b);
    buf[0] = 'T';
    buf[1] = ' ';
    buf[2] = kind;
    buf[3] = ' ';
    for (i = 0; i < 8; i++) {
        buf[4 + i] = digits[(a >> (uint32_t)(28 - 4 * i)) & 0xFU];
        buf[13 + i] = digits[(b >> (uint32_t)(28 - 4 * i)) & 0xFU];
    }
    buf[12] = ' ';
    buf[21] = '\n';
    thmb_app_write(buf, 22U);
}

float __wrap_sinf(float x)
{
    const float r = __real_sinf(x);
    log_pair('s', x, r);
    return r;
}

float __wrap_cosf(float x)
{
    const float r = __real_cosf(x);
    log_pair('c', x, r);
    return r;
}

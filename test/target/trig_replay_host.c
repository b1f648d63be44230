/*
 * trig_replay_host.c - linked only into the "trig-replay" host reference (-Wl,--wrap=sinf,--wrap=cosf,
 * --wrap=sincosf): answers every sinf/cosf/sincosf call of the host core with the result the emulated Cortex-M4
 * computed for the same argument (the T lines of the trig-log image, file named by THMB_TRIG_TABLE), and counts
 * how often glibc's own result differs (and by how many ULP). An argument the M4 never saw is answered by glibc
 * and counted as a miss. The summary goes to stderr:
 *     trig-replay: calls=N hits=H misses=M glibc_differs=D max_ulp=U
 *
 * SPDX-License-Identifier: MIT
 */
#define _GNU_SOURCE
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

float __real_sinf(float x);
float __real_cosf(float x);
void __real_sincosf(float x, float *s, float *c);
float __wrap_sinf(float x);
float __wrap_cosf(float x);
void __wrap_sincosf(float x, float *s, float *c);

#define TABLE_BITS 16U
#define TABLE_SIZE (1U << TABLE_BITS)

typedef struct {
    uint32_t x;
    uint32_t r;
    int used;
} entry_t;

static entry_t tab[2][TABLE_SIZE]; /* 0: sin, 1: cos; open addressing */
static int loaded = 0;
static unsigned long calls = 0UL;
static unsigned long hits = 0UL;
static unsigned long misses = 0UL;
static unsigned long differs = 0UL;
static uint32_t max_ulp = 0U;

static uint32_t slot(uint32_t x)
{
    return (x * 2654435761U) >> (32U - TABLE_BITS);
}

static void put(int k, uint32_t x, uint32_t r)
{
    uint32_t i = slot(x);
    while (tab[k][i].used != 0 && tab[k][i].x != x) {
        i = (i + 1U) & (TABLE_SIZE - 1U);
    }
    tab[k][i].x = x;
    tab[k][i].r = r;
    tab[k][i].used = 1;
}

static int get(int k, uint32_t x, uint32_t *r)
{
    uint32_t i = slot(x);
    while (tab[k][i].used != 0) {
        if (tab[k][i].x == x) {
            *r = tab[k][i].r;
            return 1;
        }
        i = (i + 1U) & (TABLE_SIZE - 1U);
    }
    return 0;
}

static void report(void)
{
    fprintf(stderr, "trig-replay: calls=%lu hits=%lu misses=%lu glibc_differs=%lu max_ulp=%u\n", calls, hits, misses,
            differs, max_ulp);
}

static void load(void)
{
    const char *path = getenv("THMB_TRIG_TABLE");
    FILE *f;
    char line[256];
    loaded = 1;
    atexit(report);
    if (path == NULL || (f = fopen(path, "r")) == NULL) {
        fprintf(stderr, "trig-replay: THMB_TRIG_TABLE not readable\n");
        return;
    }
    while (fgets(line, sizeof line, f) != NULL) {
        char kind;
        unsigned int x;
        unsigned int r;
        if (sscanf(line, "T %c %8x %8x", &kind, &x, &r) == 3) {
            put(kind == 's' ? 0 : 1, (uint32_t)x, (uint32_t)r);
        }
    }
    fclose(f);
}

static uint32_t ulp_dist(uint32_t a, uint32_t b)
{
    int64_t ia = (a & 0x80000000U) ? -(int64_t)(a & 0x7FFFFFFFU) : (int64_t)a;
    int64_t ib = (b & 0x80000000U) ? -(int64_t)(b & 0x7FFFFFFFU) : (int64_t)b;
    int64_t d = ia - ib;
    return (uint32_t)(d < 0 ? -d : d);
}

static float answer(int k, float x, float native)
{
    uint32_t xb;
    uint32_t nb;
    uint32_t rb;
    float r = native;
    if (!loaded) {
        load();
    }
    calls++;
    memcpy(&xb, &x, sizeof xb);
    memcpy(&nb, &native, sizeof nb);
    if (get(k, xb, &rb)) {
        hits++;
        if (rb != nb) {
            uint32_t u = ulp_dist(rb, nb);
            differs++;
            if (u > max_ulp) {
                max_ulp = u;
            }
        }
        memcpy(&r, &rb, sizeof r);
    } else {
        misses++;
    }
    return r;
}

float __wrap_sinf(float x)
{
    return answer(0, x, __real_sinf(x));
}

float __wrap_cosf(float x)
{
    return answer(1, x, __real_cosf(x));
}

void __wrap_sincosf(float x, float *s, float *c)
{
    float ns;
    float nc;
    __real_sincosf(x, &ns, &nc);
    *s = answer(0, x, ns);
    *c = answer(1, x, nc);
}

/*
 * fuzz_reader.h - the byte reader shared by the fuzz harnesses (test/fuzz/fuzz_*.c): takes little-endian
 * integers and raw float bit patterns off the fuzzer's input; past the end every read yields zero bytes, so a
 * short input is still a complete (if dull) test case.
 */
#ifndef THMB_FUZZ_READER_H
#define THMB_FUZZ_READER_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define CHECK_PROPERTY(harness, cond)                                                                    \
    do {                                                                                                 \
        if (!(cond)) {                                                                                   \
            fprintf(stderr, "%s: property violated at %s:%d: %s\n", (harness), __FILE__, __LINE__, #cond); \
            abort();                                                                                     \
        }                                                                                                \
    } while (0)

typedef struct {
    const uint8_t *p;
    size_t n;
} reader_t;

static inline uint8_t rd_u8(reader_t *r)
{
    uint8_t v = 0U;
    if (r->n > 0U) {
        v = r->p[0];
        r->p++;
        r->n--;
    }
    return v;
}

static inline uint32_t rd_u32(reader_t *r)
{
    uint32_t v = 0U;
    for (unsigned i = 0U; i < 4U; i++) {
        v |= (uint32_t)rd_u8(r) << (8U * i);
    }
    return v;
}

/* Any 32-bit pattern, NaNs and infinities included. */
static inline float rd_f32(reader_t *r)
{
    const uint32_t u = rd_u32(r);
    float f;
    memcpy(&f, &u, sizeof f);
    return f;
}

#endif

/*
 * thmb_config_file.h - reads a thmb_config_t from the `[monitor]` table of a TOML file (Linux port).
 *
 * The format is the one scenarios use (docs/scenarios.md, host/thmb_host): one `key = value` per
 * thmb_config_t field name, e.g.
 *
 *     [monitor]
 *     mode = "box"            # "box" | "paper-l2" | "fixed", or the number 0 | 1 | 2
 *     dt_s = 0.001
 *     kp = [400.0, 400.0, 400.0]
 *     dp = 0.003              # a scalar sets every element of an array field
 *     dp_rel = 0.2            # or: +-20 % of every |p_est| (the larger of dp and dp_rel |p_est| counts)
 *     payload_max_kg = 2.5    # an unknown payload of 0 .. 2.5 kg at payload_point
 *     persist_k = 1
 *     substitution = false
 *
 * Rules: fields not named keep the value already in *cfg (call thmb_config_default() first); an unknown
 * key, a wrong type (float for an integer field, string for a number, ...), a wrong array length, an
 * integer outside its field's range, or a key given twice is an error naming the line and the key. If
 * the file has a `[monitor]` table only that table is read and every other table is skipped (their
 * values are parsed far enough to be skipped: strings, multi-line strings, nested arrays, inline tables,
 * dates); a file without one is read as a bare monitor table. A key's value is at depth 0, an element of
 * it at depth 1, ...; a value at depth 9 is the error "values nested too deeply" (the deepest number is
 * the 1 in `x = [[[[[[[[1]]]]]]]]`). The reader is iterative, so no input makes it recurse. Floating-point
 * values are parsed to double with strtod() and then rounded to float, exactly as the Python harness does
 * (float(x) -> ctypes c_float), so both sides configure bit-identical monitors; a decimal out of double's
 * range is kept as strtod() rounds it (inf, or a subnormal or 0), as float() does. Validation of the values themselves is thmb_init()'s job.
 *
 * Errors name the line: for an unknown key, a key given twice or a value of the wrong type or range, the
 * key's line (also when its value spans lines); for a syntax error, the line where the reader stopped.
 *
 * This is a TOML subset (TOML 1.0 syntax for what it reads): no dotted keys in [monitor], no escapes
 * other than \" \\ \n \t in strings it interprets.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_CONFIG_FILE_H
#define THMB_CONFIG_FILE_H

#include <stddef.h>

#include "thmb.h"

#ifdef __cplusplus
extern "C" {
#endif

#define THMB_CONFIG_FILE_MAX 262144U /**< largest accepted file [bytes] (256 KiB) */

/**
 * Parses `len` bytes of TOML text into *cfg. Returns 0 on success; on error a positive line number (or -1
 * for errors without a line: NULL text or cfg) and a one-line message in err[0..errlen-1] ("unknown key
 * 'kq'", ...; cut to errlen; err may be NULL). Fields assigned before an error keep their new value.
 * Cost: O(len) time, a fixed ~1.5 KiB of stack, no heap.
 */
int thmb_config_parse(const char *text, size_t len, thmb_config_t *cfg, char *err, size_t errlen);

/**
 * Self-check of the reader's field table against thmb_config_t: every byte of the struct but padding
 * belongs to a named field (a field added to thmb.h but not here fails). Returns 0, or -1 with a message.
 * thmb-monitor runs it at start-up (exit 3); test/unit/test_config_file.c runs it too.
 */
int thmb_config_table_check(char *err, size_t errlen);

/** Reads and parses the file at `path` (see thmb_config_parse()). Returns 0, a line number or -1. */
int thmb_config_load(const char *path, thmb_config_t *cfg, char *err, size_t errlen);

/**
 * The one-line message of a refusal (thmb_init_report(), thmb_update_box()) into buf[0..n-1] (cut to n), e.g.
 * "monitor.dp_rel: box too wide at joint 1: eps 0.837 >= 0.8 at q = [0, 1.5, 1.78] (largest share: parameter
 * ZZ1R)"; the same text as the harness's firmware.refusal_message(). Returns 0, or -1 for NULL arguments.
 */
int thmb_cfg_report_format(const thmb_cfg_report_t *rep, char *buf, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* THMB_CONFIG_FILE_H */

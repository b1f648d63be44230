/*
 * test_config_file.c - cmocka tests of thmb-monitor's `[monitor]` TOML-subset reader
 * (firmware/port/linux/thmb_config_file.c, included here so that the test is one self-contained program).
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <string.h>

#include "../../firmware/port/linux/thmb_config_file.c"

static int parse(const char *text, thmb_config_t *cfg, char *err)
{
    memset(cfg, 0, sizeof(*cfg));
    cfg->kd[1] = 7.0f; /* untouched fields keep their value */
    return thmb_config_parse(text, strlen(text), cfg, err, 200U);
}

static void test_scenario_file(void **state)
{
    (void)state;
    static const char *text =
        "# a scenario: only [monitor] is read\n"
        "name = \"paper\"\n"
        "duration_s = 2.0\n"
        "[trajectory]\n"
        "kind = \"sine\"\n"
        "offset = [0.0, 0.3,\n  -0.5]  # multi-line\n"
        "[[faults]]\n"
        "joint = 1\n"
        "x = { a = 1, b = \"x]\" }\n"
        "note = \"\"\"multi\n[monitor]\nkp = 1\n\"\"\"\n"
        "when = 1979-05-27T07:32:00Z\n"
        "nested = [[1, 2], [3, 4]]\n"
        "[monitor]\n"
        "mode = \"paper-l2\"\n"
        "dt_s = 0.001\n"
        "kp = [400.0, 1e3, 4_00]   # ints and exponents\n"
        "dp = 0.003\n"
        "p_est = [1, 2, 3, 4, 5, 6, 7, 8, 9.5]\n"
        "budget_cycles = 0x10\n"
        "window_steps = 250\n"
        "persist_k = 2\n"
        "persist_n = 3\n"
        "substitution = true\n"
        "[expect]\n"
        "modes = [\"box\"]\n";
    thmb_config_t c;
    char err[200];
    assert_int_equal(parse(text, &c, err), 0);
    assert_int_equal(c.mode, THMB_BOUND_PAPER_L2);
    const float dt = (float)0.001; /* double -> float, as the Python side does */
    assert_memory_equal(&c.dt_s, &dt, sizeof(float));
    assert_true(c.kp[0] == 400.0f && c.kp[1] == 1000.0f && c.kp[2] == 400.0f);
    for (int i = 0; i < THMB_NP; i++) {
        const float v = (float)0.003;
        assert_memory_equal(&c.dp[i], &v, sizeof(float));
    }
    assert_true(c.p_est[8] == 9.5f);
    assert_int_equal(c.budget_cycles, 16U);
    assert_int_equal(c.window_steps, 250U);
    assert_int_equal(c.persist_k, 2U);
    assert_int_equal(c.persist_n, 3U);
    assert_true(c.substitution);
    assert_true(c.kd[1] == 7.0f);
}

static void test_bare_table_and_special_values(void **state)
{
    (void)state;
    thmb_config_t c;
    char err[200];
    assert_int_equal(parse("mode = 2\nfixed_pos = [0.1, 0.2, 0.3]\nfixed_vel = inf\nkd = -nan\n", &c, err), 0);
    assert_int_equal(c.mode, 2U);
    assert_true(isinf(c.fixed_vel[2]));
    assert_true(isnan(c.kd[0]));
    /* the nearest float of a decimal goes through double first (strtod then a cast) */
    assert_int_equal(parse("[monitor]\ndt_s = 0.1\n", &c, err), 0);
    const float want = (float)0.1;
    assert_memory_equal(&c.dt_s, &want, sizeof(float));
}

static void check_err(const char *text, int line, const char *needle)
{
    thmb_config_t c;
    char err[200];
    const int r = parse(text, &c, err);
    if ((r != line) || (strstr(err, needle) == NULL)) {
        print_error("text <%s>: got %d '%s', want %d '%s'\n", text, r, err, line, needle);
        fail();
    }
}

static void test_errors(void **state)
{
    (void)state;
    check_err("[monitor]\nkq = 1\n", 2, "unknown key 'kq'");
    check_err("[monitor]\nkp = [1, 2]\n", 2, "expected 3 values");
    check_err("[monitor]\nkp = \"x\"\n", 2, "expected a number or an array");
    check_err("[monitor]\ndt_s = [1, 2, 3]\n", 2, "expected a number");
    check_err("[monitor]\nwindow_steps = 70000\n", 2, "0..65535");
    check_err("[monitor]\npersist_k = 1.5\n", 2, "expected an integer");
    check_err("[monitor]\npersist_k = -1\n", 2, "expected an integer");
    check_err("[monitor]\nsubstitution = 1\n", 2, "true or false");
    check_err("[monitor]\nmode = \"l2\"\n", 2, "unknown mode");
    check_err("[monitor]\ndt_s = 1\ndt_s = 2\n", 3, "given twice");
    check_err("[monitor]\ndt_s = 1 2\n", 2, "unexpected text");
    check_err("[monitor]\ndt_s\n", 2, "expected '='");
    check_err("[monitor]\nkp = [1, 2 3]\n", 2, "in array");
    check_err("[monitor]\nkp = [1, 2, 3", 2, "unterminated array");
    check_err("x = \"abc\n", 1, "unterminated string");
    check_err("[monitor\n", 1, "bad table header");
    check_err("[monitor]\ndt_s = 0x\n", 2, "bad integer");
    check_err("[monitor]\nbudget_cycles = 99999999999999999999\n", 2, "out of range");
    thmb_config_t c;
    char err[64];
    assert_int_equal(thmb_config_parse(NULL, 0U, &c, err, sizeof(err)), -1);
    assert_int_equal(thmb_config_load("/nonexistent/thmb.toml", &c, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "cannot open"));
}

/* Depth: the top-level value is depth 0; a value deeper than 8 is an error, at its line. The reader is
 * iterative (a fixed stack of 9 open containers), so even absurd nesting costs no stack. */
static void test_nesting_depth(void **state)
{
    (void)state;
    char text[256];
    thmb_config_t c;
    char err[200];
    for (int d = 1; d <= 12; d++) {
        /* d nested arrays around a number, outside [monitor] (read and skipped) */
        int n = snprintf(text, sizeof(text), "[other]\nx = ");
        for (int k = 0; k < d; k++) {
            text[n++] = '[';
        }
        text[n++] = '1';
        for (int k = 0; k < d; k++) {
            text[n++] = ']';
        }
        (void)snprintf(&text[n], sizeof(text) - (size_t)n, "\n[monitor]\ndt_s = 0.5\n");
        const int r = parse(text, &c, err);
        if (d <= 8) {
            assert_int_equal(r, 0);
            assert_true(c.dt_s == 0.5f);
        } else {
            assert_int_equal(r, 2);
            assert_non_null(strstr(err, "nested too deeply"));
        }
    }
    /* empty containers: nine open ones are fine, a tenth is a value at depth 9 */
    assert_int_equal(parse("[other]\nx = " "[[[[[[[[[" "]]]]]]]]]" "\n", &c, err), 0);
    check_err("[other]\nx = " "[[[[[[[[[[" "]]]]]]]]]]" "\n", 2, "nested too deeply");
    /* inline tables count like arrays, and mixed nesting too */
    assert_int_equal(parse("[other]\nx = {a = {a = {a = {a = {a = {a = {a = {a = 1}}}}}}}}\n", &c, err), 0);
    check_err("[other]\nx = {a = {a = {a = {a = {a = {a = {a = {a = {a = 1}}}}}}}}}\n", 2, "nested too deeply");
    assert_int_equal(parse("[other]\nx = [{a = [{a = [{a = [{a = 1}]}]}]}]\n", &c, err), 0);
    check_err("[other]\nx = [{a = [{a = [{a = [{a = [1]}]}]}]}]\n", 2, "nested too deeply");
    /* the error is reported on the line where the too-deep value starts */
    check_err("[other]\nx = [\n [\n  [[[[[[\n   [1]]]]]]]]]\n", 5, "nested too deeply");
    /* far beyond the limit: an error, no recursion */
    static char deep[100016];
    memcpy(deep, "x = ", 4U);
    memset(&deep[4], '[', 100000U);
    deep[100004] = '\0';
    assert_int_equal(thmb_config_parse(deep, strlen(deep), &c, err, sizeof(err)), 1);
    assert_non_null(strstr(err, "nested too deeply"));
    /* a nested value inside a [monitor] array: not an array of numbers */
    check_err("[monitor]\nkp = [[1], 2, 3]\n", 2, "expected a number or an array");
    check_err("[monitor]\nkp = [1, {a = 2}, 3]\n", 2, "expected a number or an array");
    check_err("[monitor]\nkp = [1, \"2\", 3]\n", 2, "expected a number or an array");
}

/* Line numbers of errors: inside multi-line values, after them, and for keys whose value spans lines. */
static void test_error_lines(void **state)
{
    (void)state;
    /* the key's line for a key error, even when its value spans lines */
    check_err("[monitor]\nkq = [1,\n 2,\n 3]\n", 2, "unknown key 'kq'");
    check_err("[monitor]\ndt_s = [1,\n 2]\n", 2, "expected a number");
    /* after a multi-line value in [monitor], lines are counted on (the value's lines included) */
    check_err("[monitor]\nkp = [1,\n 2,\n 3]\nkq = 1\n", 5, "unknown key 'kq'");
    check_err("[monitor]\nkp = [1,\n 2,\n 3]\ndt_s = 1 2\n", 5, "unexpected text");
    check_err("[monitor]\nkp = [1,\n 2,\n 3]\nkp = 1\n", 5, "given twice");
    check_err("[monitor]\nkp = [ # c\n 1,\n\n 2,\n 3] # d\n\ndt_s = 0x\n", 8, "bad integer '0x'");
    /* and outside [monitor] */
    check_err("x = [1,\n 2,\n 3]\ny = \"\"\"a\nb\nc\"\"\"\n[monitor]\nkq = 1\n", 8, "unknown key 'kq'");
    /* errors inside a value: the line where the reader stopped */
    check_err("[monitor]\nkp = [1,\n 2\n 3]\n", 4, "expected ',' or ']' in array");
    check_err("[monitor]\nkp = [1,\n 2,\n", 4, "unterminated array");
    check_err("x = \"\"\"a\nb\n", 3, "unterminated multi-line string");
    check_err("x = '''a\nb''\n", 3, "unterminated multi-line string");
    check_err("x = { a = 1\n", 1, "expected ',' or '}' in inline table");
    check_err("x = { a }\n", 1, "bad inline table");
    check_err("x = { a = [1,\n 2] b = 3 }\n", 2, "expected ',' or '}'");
    check_err("dt_s = 1\nkp = 2\n\n# c\nkd = \n", 5, "missing value");
    check_err("dt_s = 1\r\nkp = 2\r\n = 3\r\n", 3, "missing key");
    check_err("[[faults]\n", 1, "bad table header");
    check_err("[monitor] x\n", 1, "unexpected text");
    /* a quoted key the line ends before closing: an error on the key's line (found by fuzz_config_file: the
     * newline was taken for the closing quote and the next line named) */
    check_err("# c\n\"un\n a = 1\n", 2, "unterminated quoted key");
    check_err("[monitor]\n'kp", 2, "unterminated quoted key");
    check_err("[monitor]\n\"kp\" = [1, 2, 3]\n'kd\n", 3, "unterminated quoted key");
    /* errors without a line */
    thmb_config_t c;
    char err[200];
    assert_int_equal(thmb_config_parse(NULL, 0U, &c, err, sizeof(err)), -1);
    assert_non_null(strstr(err, "no text or config"));
    assert_int_equal(thmb_config_parse("x = 1", 5U, NULL, err, sizeof(err)), -1);
}

/* Values: the lexical forms the reader accepts, and how each is rejected. */
static void test_values(void **state)
{
    (void)state;
    thmb_config_t c;
    char err[200];
    /* integer bases, underscores, the largest integers */
    assert_int_equal(parse("[monitor]\nbudget_cycles = 0xFFFF_FFFF\nwindow_steps = 0o777\npersist_k = 0b101\n"
                           "persist_n = 1_0\n", &c, err), 0);
    assert_int_equal(c.budget_cycles, 4294967295U);
    assert_int_equal(c.window_steps, 511U);
    assert_int_equal(c.persist_k, 5U);
    assert_int_equal(c.persist_n, 10U);
    check_err("[monitor]\nbudget_cycles = 0x1_0000_0000\n", 2, "0..4294967295");
    check_err("[monitor]\nbudget_cycles = -0x10\n", 2, "a sign is not allowed on '-0x10'");
    check_err("[monitor]\nbudget_cycles = 0x8000000000000000\n", 2, "bad integer");
    check_err("[monitor]\nbudget_cycles = 0x10000000000000000\n", 2, "bad integer");
    check_err("[monitor]\nbudget_cycles = 0b12\n", 2, "bad integer");
    check_err("[monitor]\nbudget_cycles = -9223372036854775809\n", 2, "out of range");
    check_err("[monitor]\nbudget_cycles = 9223372036854775807\n", 2, "expected an integer");
    /* floats: exponents, signs; out-of-range decimals round as strtod (and Python's float()) do */
    assert_int_equal(parse("[monitor]\ndt_s = -2.5e-3\nkp = [+1.0, 1E2, .5e1]\nfixed_vel = 1e400\n"
                           "fixed_pos = -1e-400\n", &c, err), 0);
    const float dt = (float)-2.5e-3;
    assert_memory_equal(&c.dt_s, &dt, sizeof(float));
    assert_true(c.kp[0] == 1.0f && c.kp[1] == 100.0f && c.kp[2] == 5.0f);
    assert_true(isinf(c.fixed_vel[0]) && (c.fixed_vel[1] > 0.0f));
    assert_true((c.fixed_pos[2] == 0.0f) && signbit(c.fixed_pos[2]));
    assert_int_equal(parse("[monitor]\nkd = -inf\n", &c, err), 0);
    assert_true(isinf(c.kd[1]) && (c.kd[1] < 0.0f));
    /* dates and other bare words are values this reader does not interpret: not numbers */
    check_err("[monitor]\ndt_s = 1979-05-27\n", 2, "expected a number");
    check_err("[monitor]\ndt_s = 1.5x\n", 2, "expected a number");
    check_err("[monitor]\npersist_k = true\n", 2, "expected an integer");
    /* long values */
    char text[400];
    (void)snprintf(text, sizeof(text), "[monitor]\ndt_s = 0.%0150d\n", 1);
    check_err(text, 2, "value too long");
    /* strings: escapes, both quote kinds, and a long string cut to the reader's buffer */
    assert_int_equal(parse("[monitor]\nmode = 'fixed'\n", &c, err), 0);
    assert_int_equal(c.mode, THMB_BOUND_FIXED);
    assert_int_equal(parse("[monitor]\nmode = \"b\\ox\"\n", &c, err), 0);
    assert_int_equal(c.mode, THMB_BOUND_BOX);
    /* the escape is decoded (a tab); the message shows a control character as '?' and stays one line */
    check_err("[monitor]\nmode = \"bo\\tx\"\n", 2, "unknown mode \"bo?x\"");
    check_err("[monitor]\nmode = \"\\npaper-l2\"\n", 2, "unknown mode \"?paper-l2\"");
    check_err("[monitor]\nmode = '''box'''\n", 2, "unknown mode \"\"");
    (void)snprintf(text, sizeof(text), "[monitor]\nmode = \"%0200d\"\n", 7);
    check_err(text, 2, "unknown mode \"000");
    /* arrays: element count, trailing comma, comments and blank lines inside, too long */
    assert_int_equal(parse("[monitor]\nkp = [\n  1, # one\n\n  2,\n  3,\n]\n", &c, err), 0);
    assert_true(c.kp[0] == 1.0f && c.kp[1] == 2.0f && c.kp[2] == 3.0f);
    check_err("[monitor]\nkp = [1, 2, 3, 4]\n", 2, "expected 3 values, got 4");
    check_err("[monitor]\nkp = []\n", 2, "expected 3 values, got 0");
    check_err("[monitor]\nkp = [1,2,3,4,5,6,7,8,9,10,11,12,13,14,15,16,17]\n", 2, "expected a number or an array");
    check_err("[monitor]\nkp = [1, , 3]\n", 2, "missing value");
    /* keys: quoted, and a dotted key is not a field */
    assert_int_equal(parse("[monitor]\n\"kp\" = 2\n'dt_s' = 3\n", &c, err), 0);
    assert_true(c.kp[1] == 2.0f && c.dt_s == 3.0f);
    check_err("[monitor]\nmonitor.kp = 2\n", 2, "unknown key 'monitor.kp'");
    /* tables: [monitor.sub] and [[monitor]] are other tables; a second [monitor] continues the first */
    assert_int_equal(parse("[monitor]\ndt_s = 1\n[monitor.sub]\nkq = 1\n[[monitor]]\nkq = 2\n", &c, err), 0);
    check_err("[monitor]\ndt_s = 1\n[x]\n[monitor]\ndt_s = 2\n", 5, "given twice");
    /* the message is cut to the caller's buffer; a NULL buffer is allowed */
    char small[8];
    assert_int_equal(thmb_config_parse("[monitor]\nkq = 1\n", 17U, &c, small, sizeof(small)), 2);
    assert_string_equal(small, "unknown");
    assert_int_equal(thmb_config_parse("[monitor]\nkq = 1\n", 17U, &c, NULL, 0U), 2);
    /* the length is the caller's: text after len is not read */
    assert_int_equal(thmb_config_parse("[monitor]\ndt_s = 4\nkq = 1\n", 19U, &c, err, sizeof(err)), 0);
    assert_true(c.dt_s == 4.0f);
}

static void test_table_covers_the_struct(void **state)
{
    (void)state;
    char err[200] = "";
    if (thmb_config_table_check(err, sizeof(err)) != 0) {
        print_error("%s\n", err);
        fail();
    }
    /* every field name parses */
    thmb_config_t c;
    for (size_t k = 0U; k < NFIELDS; k++) {
        char text[128];
        const char *v = (fields[k].type == F_BOOL) ? "true" : (fields[k].type == F_F32) ? "1.5" : "1";
        (void)snprintf(text, sizeof(text), "[monitor]\n%s = %s\n", fields[k].name, v);
        assert_int_equal(parse(text, &c, err), 0);
    }
}

/* The uncertainty keys (issue 14) and the refusal messages thmb-monitor prints. */
static void test_uncertainty_keys_and_messages(void **state)
{
    (void)state;
    thmb_config_t c;
    char err[200];
    assert_int_equal(parse("dp_rel = 0.2\npayload_min_kg = 0.5\npayload_max_kg = 2.5\npayload_point = [0.0, 0.4, -0.01]\n"
                           "payload_com = 0.02\n", &c, err), 0);
    for (int j = 0; j < THMB_NP; j++) {
        assert_true(c.dp_rel[j] == 0.2f);
    }
    assert_true(c.payload_min_kg == 0.5f && c.payload_max_kg == 2.5f);
    assert_true(c.payload_point[1] == 0.4f && c.payload_point[2] == -0.01f && c.payload_com[0] == 0.02f);
    assert_int_equal(parse("payload_point = [1, 2]\n", &c, err), 1);
    thmb_cfg_report_t r;
    memset(&r, 0, sizeof(r));
    r.key = "dp_rel";
    r.reason = (uint8_t)THMB_WHY_EPS;
    r.status = (int32_t)THMB_ERR_CFG_PARAM_RANGE;
    r.value = 0.8371f;
    r.limit = THMB_EPS_MAX;
    r.q[1] = 1.5025f;
    r.q[2] = 1.7757f;
    r.joint = 0;
    r.param = 0;
    char msg[256];
    assert_int_equal(thmb_cfg_report_format(&r, msg, sizeof(msg)), 0);
    assert_string_equal(msg, "monitor.dp_rel: box too wide at joint 1: eps 0.837 >= 0.8 at q = [0, 1.5, 1.78] (largest "
                             "share: parameter ZZ1R)");
    r.param = THMB_NPX;
    r.key = "payload_max_kg";
    assert_int_equal(thmb_cfg_report_format(&r, msg, sizeof(msg)), 0);
    assert_non_null(strstr(msg, "(largest share: the payload mass)"));
    r.param = THMB_NP + 1;
    assert_int_equal(thmb_cfg_report_format(&r, msg, sizeof(msg)), 0);
    assert_non_null(strstr(msg, "parameter XY3"));
    r.reason = (uint8_t)THMB_WHY_VALUE;
    r.status = (int32_t)THMB_ERR_CFG_PAYLOAD;
    r.key = "payload_point";
    r.index = 1;
    r.value = 20.0f;
    r.limit = 10.0f;
    assert_int_equal(thmb_cfg_report_format(&r, msg, sizeof(msg)), 0);
    assert_string_equal(msg, "monitor.payload_point[1]: 20 is out of range (limit 10; THMB_ERR_CFG_PAYLOAD)");
    assert_int_equal(thmb_cfg_report_format(NULL, msg, sizeof(msg)), -1);
    assert_int_equal(thmb_cfg_report_format(&r, NULL, 0U), -1);
}

static void test_load_file(void **state)
{
    (void)state;
    char path[] = "/tmp/thmb_cfg_testXXXXXX";
    FILE *f = NULL;
    {
        /* a unique name without mkstemp (C99): the test's pid-free counter is enough for one process */
        static int n = 0;
        (void)snprintf(path, sizeof(path), "/tmp/thmb_cfg_test%06d", n++);
        f = fopen(path, "wb");
    }
    assert_non_null(f);
    fputs("[monitor]\nkp = 123.0\n", f);
    fclose(f);
    thmb_config_t c;
    char err[64];
    memset(&c, 0, sizeof(c));
    assert_int_equal(thmb_config_load(path, &c, err, sizeof(err)), 0);
    assert_true(c.kp[2] == 123.0f);
    remove(path);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_scenario_file),
        cmocka_unit_test(test_bare_table_and_special_values),
        cmocka_unit_test(test_errors),
        cmocka_unit_test(test_nesting_depth),
        cmocka_unit_test(test_error_lines),
        cmocka_unit_test(test_values),
        cmocka_unit_test(test_table_covers_the_struct),
        cmocka_unit_test(test_load_file),
        cmocka_unit_test(test_uncertainty_keys_and_messages),
    };
    return cmocka_run_group_tests_name("config_file", tests, NULL, NULL);
}

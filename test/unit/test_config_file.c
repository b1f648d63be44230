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
        cmocka_unit_test(test_table_covers_the_struct),
        cmocka_unit_test(test_load_file),
    };
    return cmocka_run_group_tests_name("config_file", tests, NULL, NULL);
}

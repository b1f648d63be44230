/*
 * canned_robot.c - canned inputs of the profiling image for a robot other than the default (make ROBOT=<name>
 * target/profile): the closed loop of test/common/thmb_robot_loop.h (a sine on every joint on the rigid arm of the
 * robot's own generated model, computed-torque control, quantised encoders, tachometer noise) run on the host core
 * built for the robot, its inputs written as a thmb_canned.c (the format of tools/export_canned.py: C99 hexadecimal
 * float literals, so the M4 and the host reference see the same bits) with the configuration it ran with.
 *
 *     canned_robot OUT.c [START:END]     runs "<robot>-fault-free/box", "<robot>-encoder-fault/box" (joint 1's
 *                                        encoder stuck from cycle 1300) and "<robot>-two-drifts/box" (the encoders
 *                                        of joints 1 and 2 drifting at 0.05 rad/s from cycle 1300: two joints
 *                                        undecided at once), cycles [START, END) kept (default 1100:1500)
 *
 * SPDX-License-Identifier: MIT
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "thmb.h"
#include "thmb_model.h"
#include "../common/thmb_robot_loop.h"

#define LOOP_STEPS 1500
#define STUCK_FROM 1300
#define NRUNS 3

static thmb_t mon;
static thmb_input_t rec[NRUNS][LOOP_STEPS];

static void pf(FILE *f, float x)
{
    fprintf(f, "%af", (double)x);
}

static void pfa(FILE *f, const char *name, const float *v, int n)
{
    fprintf(f, ".%s = {", name);
    for (int i = 0; i < n; i++) {
        if (i > 0) {
            fputs(", ", f);
        }
        pf(f, v[i]);
    }
    fputs("}, ", f);
}

static void pba(FILE *f, const char *name, const bool *v, int n)
{
    fprintf(f, ".%s = {", name);
    for (int i = 0; i < n; i++) {
        fprintf(f, "%s%s", (i > 0) ? ", " : "", v[i] ? "true" : "false");
    }
    fputs("}, ", f);
}

static void print_cfg(FILE *f, const thmb_config_t *c)
{
    fputs("{.dt_s = ", f);
    pf(f, c->dt_s);
    fputs(", ", f);
    pfa(f, "kp", c->kp, THMB_NJ);
    pfa(f, "kd", c->kd, THMB_NJ);
    pfa(f, "p_est", c->p_est, THMB_NP);
    pfa(f, "dp", c->dp, THMB_NP);
    pfa(f, "enc_res_rad", c->enc_res_rad, THMB_NJ);
    pfa(f, "tach_noise", c->tach_noise, THMB_NJ);
    pfa(f, "tau_margin", c->tau_margin, THMB_NJ);
    pfa(f, "jerk_bound", c->jerk_bound, THMB_NJ);
    pfa(f, "q_limit", c->q_limit, THMB_NJ);
    pfa(f, "qd_limit", c->qd_limit, THMB_NJ);
    pfa(f, "qdd_limit", c->qdd_limit, THMB_NJ);
    pfa(f, "fixed_pos", c->fixed_pos, THMB_NJ);
    pfa(f, "fixed_vel", c->fixed_vel, THMB_NJ);
    pfa(f, "tau_margin_acc", c->tau_margin_acc, THMB_NJ);
    pfa(f, "tau_margin_vel2", c->tau_margin_vel2, THMB_NJ);
    pfa(f, "dp_rel", c->dp_rel, THMB_NP);
    fputs(".payload_min_kg = ", f);
    pf(f, c->payload_min_kg);
    fputs(", .payload_max_kg = ", f);
    pf(f, c->payload_max_kg);
    fputs(", ", f);
    pfa(f, "payload_point", c->payload_point, 3);
    pfa(f, "payload_com", c->payload_com, 3);
    fprintf(f, ".budget_cycles = 0U, .window_steps = %uU, .mode = %uU, .persist_k = %uU, .persist_n = %uU, "
               ".substitution = %s, ",
            (unsigned)c->window_steps, (unsigned)c->mode, (unsigned)c->persist_k, (unsigned)c->persist_n,
            c->substitution ? "true" : "false");
    pfa(f, "qdd_max", c->qdd_max, THMB_NJ);
    fprintf(f, ".gap_max = %uU, .pending_max = %uU, .curv_steps = %uU}", (unsigned)c->gap_max,
            (unsigned)c->pending_max, (unsigned)c->curv_steps);
}

static void print_input(FILE *f, const thmb_input_t *in)
{
    fprintf(f, "    {.cycle = %uU, ", (unsigned)in->cycle);
    pfa(f, "q_des", in->q_des, THMB_NJ);
    pfa(f, "qd_des", in->qd_des, THMB_NJ);
    pfa(f, "qdd_des", in->qdd_des, THMB_NJ);
    pfa(f, "q_enc", in->q_enc, THMB_NJ);
    pfa(f, "qd_tach", in->qd_tach, THMB_NJ);
    pba(f, "enc_valid", in->enc_valid, THMB_NJ);
    pba(f, "tach_valid", in->tach_valid, THMB_NJ);
    fputs("},\n", f);
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: canned_robot OUT.c [START:END]\n");
        return 2;
    }
    int lo = 1100;
    int hi = 1500;
    if ((argc > 2) && ((sscanf(argv[2], "%d:%d", &lo, &hi) != 2) || (lo < 0) || (hi > LOOP_STEPS) || (lo >= hi))) {
        fprintf(stderr, "canned_robot: bad window %s (0 <= START < END <= %d)\n", argv[2], LOOP_STEPS);
        return 2;
    }
    thmb_config_t cfg;
    thmb_cfg_report_t rep;
    float scale = 1.0f;
    if (robot_config(&mon, &cfg, &scale, &rep) != THMB_OK) {
        fprintf(stderr, "canned_robot: %s: thmb_init() refuses the defaults (reason %d, %s)\n", THMB_ROBOT_NAME,
                (int)rep.reason, rep.key);
        return 1;
    }
    const char *names[NRUNS] = {"fault-free", "encoder-fault", "two-drifts"};
    const loop_faults_t faults[NRUNS] = {{-1, 0U, 0U, 0.0f}, {STUCK_FROM, 1U, 0U, 0.0f}, {STUCK_FROM, 0U, 3U, 0.05f}};
    for (int r = 0; r < NRUNS; r++) {
        const loop_result_t res = robot_loop_faults(&mon, &cfg, &faults[r], LOOP_STEPS, rec[r], NULL);
        if (!res.plant_ok || (res.bad_status != 0)) {
            fprintf(stderr, "canned_robot: %s: the loop failed (plant %d, bad steps %d)\n", names[r],
                    (int)res.plant_ok, res.bad_status);
            return 1;
        }
        fprintf(stderr, "canned_robot: %s-%s: first fault flag %d, fallbacks %d\n", THMB_ROBOT_NAME, names[r],
                res.first_fault, res.fallbacks);
    }
    FILE *f = fopen(argv[1], "w");
    if (f == NULL) {
        perror(argv[1]);
        return 1;
    }
    fputs("/* Generated by test/target/canned_robot.c - do not edit. Canned monitor inputs for profile_app.c. */\n"
          "#include <math.h>\n#include <stdbool.h>\n#include <stdint.h>\n#include \"profile_app.h\"\n\n", f);
    fprintf(f, "const char thmb_canned_source[] = \"test/target/canned_robot.c %s: rigid-arm sine loop on the robot's "
               "model, dp_rel x %g, cycles %d-%d\";\n\n", THMB_ROBOT_NAME, (double)scale, lo, hi);
    fputs("const thmb_input_t thmb_canned_inputs[] = {\n", f);
    for (int r = 0; r < NRUNS; r++) {
        fprintf(f, "    /* %s-%s/box: %d steps */\n", THMB_ROBOT_NAME, names[r], hi - lo);
        for (int k = lo; k < hi; k++) {
            print_input(f, &rec[r][k]);
        }
    }
    fprintf(f, "};\nconst uint32_t thmb_canned_ninputs = %dU;\n\nconst thmb_canned_run_t thmb_canned_runs[] = {\n",
            NRUNS * (hi - lo));
    for (int r = 0; r < NRUNS; r++) {
        fprintf(f, "    {\"%s-%s/box@%d-%d\", ", THMB_ROBOT_NAME, names[r], lo, hi);
        print_cfg(f, &cfg);
        fprintf(f, ", %dU, %dU, 0U, {{0U, 0U, {{0}, {0}, 0.0f, 0.0f}}, {0U, 0U, {{0}, {0}, 0.0f, 0.0f}}}},\n",
                r * (hi - lo), hi - lo);
    }
    fprintf(f, "};\nconst uint32_t thmb_canned_nruns = %dU;\n", NRUNS);
    return (fclose(f) == 0) ? 0 : 1;
}

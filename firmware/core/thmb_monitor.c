/*
 * thmb_monitor.c - the fixed-step adaptive-threshold sensor fault monitor (thmb.h is the manual, docs/method.md
 * the derivation of every bound used here).
 *
 * The monitor is written by concern in firmware/core/monitor/ and compiled as this one translation unit, which
 * includes those files in dependency order. One unit lets the compiler inline the step's per-joint helpers across
 * the concerns: compiled as seven separate units (measured, `make profile`), the worst step costs 7,504 est.
 * Cortex-M4 cycles instead of 6,684 (+12 %).
 *
 *   monitor/thmb_internal.h   constants, small helpers, the types the step's files share
 *   monitor/thmb_envelope.c   envelope design: Schur test and discrete Lyapunov P-norms (thmb_init; section 7.2)
 *   monitor/thmb_constants.c  model constants: exact Fourier bounds of M, g, Coriolis terms (thmb_init; 4.3)
 *   monitor/thmb_init.c       thmb_config_default(), the configuration checks in struct order, thmb_init()
 *   monitor/thmb_bounds.c     the model at the validated state, X = M^-1 Y, u, the forcing and jerk bounds
 *                             (step; sections 3-5), thmb_forcing_bound()
 *   monitor/thmb_tests.c      one joint's tests: one-step and pair, envelope, window, FIXED (step; 6-8, 12)
 *   monitor/thmb_isolation.c  persistence, the isolation table, the validated state, substitution (step; 9, 10)
 *   monitor/thmb_step.c       thmb_step() itself, thmb_note_cost(), thmb_reset(), thmb_get_diag()
 *
 * Structure of one thmb_step() (input at sample k+1, state of sample k):
 *   1. argument, cycle and desired-sample checks;
 *   2. per joint: classify the two samples, run the tests against the bounds predicted at k (one-step, envelope,
 *      window), persistence, isolation;
 *   3. per joint: the validated state at k+1 (measured or substituted) and the controller's values;
 *   4. once: the model at the validated state (M^, Y, one LDL^T, X = M^-1 Y) and the forcing bounds;
 *   5. per joint: the bounds for k+2 (stored), envelope and window bookkeeping, the output.
 *
 * Single precision only, no heap, no recursion, no VLA, no function pointers; every loop has a constant bound.
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_robot_gen.h"
#include "monitor/thmb_internal.h"

/* TIDY-DEVIATION(bugprone-suspicious-include): the monitor is one translation unit (see above): its files by
 * concern are included here, once each, in dependency order, and never compiled on their own */
/* NOLINTBEGIN(bugprone-suspicious-include) */
#include "monitor/thmb_envelope.c"
#include "monitor/thmb_constants.c"
#include "monitor/thmb_init.c"
#include "monitor/thmb_bounds.c"
#include "monitor/thmb_tests.c"
#include "monitor/thmb_isolation.c"
#include "monitor/thmb_step.c"
/* NOLINTEND(bugprone-suspicious-include) */

/*
 * thmb_model.h - rigid-body model of the robot the core is built for (robots/<ROBOT>/gen, `make ROBOT=<name>`;
 * default puma560: the PUMA 560, joints 1-3, AKB86), in linear-in-parameters form.
 *
 *     tau = Y(q, qd, qdd) * p + tau0(q, qd, qdd),   tau0: the known terms (PUMA-3: [0, 0, Ia3 * qdd3])
 *     tau = M(q) * qdd + N(q, qd)                 (N: Coriolis, centripetal and gravity)
 *
 * THMB_NJ joints, THMB_NP base parameters (generated robots/<name>/gen/thmb_robot.h). The PUMA-3's data set:
 * Armstrong, Khatib, Burdick 1986 (AKB86), modified DH, motor inertias Jm*G^2 included, gravity g0 = [0, 0, -9.81]
 * m/s^2 in the base frame; docs/model.md (the PUMA-3) and docs/robots.md (any robot).
 *
 * Units: q [rad], qd [rad/s], qdd [rad/s^2], tau [N*m]; p in SI (kg*m^2 or kg*m, see thmb_model_param_name()).
 *
 * All functions are single precision, O(1), allocation-free and re-entrant; the caller owns every buffer.
 * Only sin/cos of the joints the model depends on (thmb_model_gen_qdep; PUMA-3: q2, q3) are evaluated, after
 * wrapping to [-pi, pi].
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_MODEL_H
#define THMB_MODEL_H

#include <stdbool.h>
#include <stdint.h>

#include "thmb_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#include "thmb_robot.h" /* THMB_NJ, THMB_NP, THMB_NX, THMB_NPX, THMB_NPHI, THMB_NTRIG, thmb_trig_t (robots/<name>/gen) */

#if (THMB_NJ < 1) || (THMB_NJ > 6)
#error "thmb: THMB_NJ must be 1..6 (robots/<name>/gen/thmb_robot.h)"
#endif

/** Length of an array of THMB_NX entries that must exist (C has no empty array) for a robot without them. */
#define THMB_NX_ARR ((THMB_NX > 0) ? THMB_NX : 1)

/** Largest accepted |qd| [rad/s] and |qdd| [rad/s^2] for the model functions (keeps every output finite). */
#define THMB_MODEL_QD_MAX 1.0e3f
#define THMB_MODEL_QDD_MAX 1.0e5f
/** Largest accepted |q| [rad] for the model functions (wrapping is exact below it). */
#define THMB_MODEL_Q_MAX 1.0e3f
/**
 * Largest accepted |p_j| (SI) for the model functions. The AKB86 values are below 7; the bound only keeps
 * every product finite (|Y| * |p| stays far below FLT_MAX for accepted qd, qdd).
 */
#define THMB_MODEL_P_MAX 1.0e4f

/*
 * The robot's generated data and functions (robots/<name>/gen/thmb_robot_gen.h), among them:
 *   thmb_model_p_nom[THMB_NP]          nominal base parameters (float-rounded)
 *   thmb_model_gen_payload_point[3]    default payload point in the last link's frame [m]
 *   thmb_model_gen_payload_rated_kg    rated payload [kg]
 * The thmb_model_gen_*() functions do not check their arguments: the wrappers below do.
 */
#include "thmb_robot_gen.h"

/** Name of the robot the library was built for (THMB_ROBOT_NAME, "puma560" by default). Cannot fail. */
const char *thmb_robot_name(void);

/** Name of parameter j ("ZZ1R", ...), or "" for j out of range. Cannot fail. */
const char *thmb_model_param_name(int j);

/** Name of out-of-span parameter j (0..THMB_NX-1: "MX3", "XY3", "XZ3", "YZ3"), or "" for j out of range. */
const char *thmb_model_xparam_name(int j);

/**
 * Wraps the angles of the joints the model depends on (thmb_model_gen_qdep) to [-pi, pi] and evaluates their sin/cos
 * with the core's own float kernel (no libm call), then the angle sums (thmb_model_gen_trig_fill()).
 * Returns THMB_ERR_NULL, THMB_ERR_NONFINITE, or THMB_ERR_RANGE (|q_j| > THMB_MODEL_Q_MAX); on error *out is zeroed.
 * All NJ q_j are checked; the others are not otherwise used (nothing depends on them).
 * Wrapping: only when |q| > pi; k = round(q / 2pi), r = q - k 2pi with 2pi split in three (Cody-Waite): r is
 * within about one float ulp of the exact remainder (< 3e-7 rad) for |q| <= THMB_MODEL_Q_MAX, far below the
 * spacing of q itself at large |q| (6e-5 rad at 1000). s23 = s2 c3 + c2 s3 and c23 = c2 c3 - s2 s3 (6 FLOP).
 * sin/cos: Cody-Waite reduction by pi/2 and minimax polynomials on [-pi/4, pi/4] (thmb_model.c,
 * tools/gen_sincos.py), float + - * only, so every platform that rounds IEEE single precision alike (no FMA
 * contraction, no x87 excess precision) gets the same bits. Error over every float in [-pi, pi]: at most 0.78 ulp
 * (sin 0.774, cos 0.783; correctly rounded for 99.9 % of the floats), |s|, |c| <= 1, |s^2 + c^2 - 1| <= 2.1 * 2^-24;
 * sin is odd and cos even bit for bit (docs/model.md).
 * Cost: 2 x (36 FLOP: 17 mul, 19 add; 2 conversions, 3 compares); the whole call is about 225 cycles on a
 * Cortex-M4F (with newlib's sinf/cosf it was 410-500).
 */
thmb_status_t thmb_model_trig(const float q[THMB_NJ], thmb_trig_t *out);

/**
 * thmb_model_trig() at q with joint j's angle replaced by qj, from base = the result of a successful
 * thmb_model_trig(q): joint j's sin/cos evaluated anew where the model depends on it, the others copied, then the
 * angle sums; the same bits as thmb_model_trig() of the replaced q (one kernel call instead of NTRIG).
 * Returns THMB_ERR_NULL, THMB_ERR_NONFINITE, or THMB_ERR_RANGE (|qj| > THMB_MODEL_Q_MAX, or j not in 0..NJ-1); on
 * error *out is zeroed. *out may be base.
 */
thmb_status_t thmb_model_trig_joint(const thmb_trig_t *base, int j, float qj, thmb_trig_t *out);

/**
 * Regressor Y(q, qd, qdd), 3x9, row-major: Y[i][j] = d tau_i / d p_j.
 * Returns THMB_ERR_NULL, THMB_ERR_NONFINITE, THMB_ERR_RANGE (|qd| > THMB_MODEL_QD_MAX or |qdd| > THMB_MODEL_QDD_MAX,
 * or a *t field out of range); on error Y is zeroed (unless Y is NULL). A NaN/Inf anywhere wins over a range error.
 * Cost: 12 compares, then the generated code (its FLOP count is in robots/<name>/gen/thmb_robot_gen.c's header
 * comment: about 75 FLOP, no division, no branch). Y[2][0..5] are structurally zero.
 */
thmb_status_t thmb_model_regressor(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],
                                   float Y[THMB_NJ][THMB_NP]);

/**
 * Inertia matrix M(q) for parameters p (Ia3 included), 3x3 symmetric, both triangles written.
 * M = sum_j p_j dY_j/dqdd + diag(0, 0, Ia3), so M qdd + N == Y p + tau0 for the same p.
 * Returns THMB_ERR_NULL, THMB_ERR_NONFINITE (p or *t not finite) or THMB_ERR_RANGE (|p_j| > THMB_MODEL_P_MAX,
 * *t out of range); M is zeroed on error.
 * It does not check positive definiteness (thmb_ldlt_solve() does). Cost: 15 compares and about 26 FLOP.
 */
thmb_status_t thmb_model_inertia(const thmb_trig_t *t, const float p[THMB_NP], float M[THMB_NJ][THMB_NJ]);

/**
 * Bias torques N(q, qd) = Coriolis + centripetal + gravity for parameters p: N = Y(q, qd, 0) p.
 * Same errors as thmb_model_regressor(), plus those of p as in thmb_model_inertia(); N is zeroed on error.
 * Cost: 18 compares and about 60 FLOP.
 */
thmb_status_t thmb_model_bias(const thmb_trig_t *t, const float qd[THMB_NJ], const float p[THMB_NP],
                              float N[THMB_NJ]);

/**
 * Inverse dynamics tau = Y p + tau0, tau0 the known torque (thmb_model_gen_known(); PUMA: [0, 0, Ia3 qdd3]). Same errors as thmb_model_regressor(), plus those
 * of p as in thmb_model_inertia(); tau is zeroed on error. Cost: the regressor plus 28 mul and 28 add.
 */
thmb_status_t thmb_model_torque(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],
                                const float p[THMB_NP], float tau[THMB_NJ]);

/**
 * LDL^T factorisation of a symmetric NJ x NJ matrix (NJ <= 6; for NJ = 3 the operations of the former 3x3 solver, in its order) and solution of M X = B for nrhs right-hand sides
 * (columns of B, row-major NJ x nrhs, nrhs <= THMB_NP), in place: B becomes X.
 * Only the lower triangle (M[i][j], j <= i) is read; the caller guarantees symmetry.
 * Returns THMB_ERR_NOT_SPD if a pivot d_i <= 0 or is not finite (X is then zeroed), THMB_ERR_NULL,
 * THMB_ERR_RANGE for nrhs outside [1, THMB_NP] (B untouched), THMB_ERR_NONFINITE if B holds a NaN/Inf or the
 * solution overflows (a tiny positive pivot; detected on the sum of X; X is then zeroed).
 * Cost: 3 divisions, 7 mul + 4 add, and 15 FLOP per right-hand side (+3 add for the finiteness check).
 * If d is not NULL it receives the three pivots; after THMB_ERR_NOT_SPD those past the failing one are 0,
 * after THMB_ERR_NULL or THMB_ERR_RANGE all three are 0.
 * C before C23 needs a cast to pass a non-const matrix: thmb_ldlt_solve((const float (*)[THMB_NJ])M, ...).
 */
thmb_status_t thmb_ldlt_solve(const float M[THMB_NJ][THMB_NJ], float *B, int nrhs, float d[THMB_NJ]);

/**
 * M^-1 of a symmetric positive definite NJ x NJ matrix through the same LDL^T: bit-for-bit the result of
 * thmb_ldlt_solve(M, I, THMB_NJ, NULL) (the operations on the identity's zeros and ones whose result is exact are left
 * out), at 3 divisions, 11 FLOP for the factors, 26 for the inverse and 9 for the finiteness check (45 + 9 with the
 * general solve). Only the lower triangle of M is read. Returns THMB_ERR_NULL, THMB_ERR_NOT_SPD or
 * THMB_ERR_NONFINITE (Minv then zeroed) as thmb_ldlt_solve() does.
 */
thmb_status_t thmb_ldlt_inverse(const float M[THMB_NJ][THMB_NJ], float Minv[THMB_NJ][THMB_NJ]);

#ifdef __cplusplus
}
#endif

#endif /* THMB_MODEL_H */

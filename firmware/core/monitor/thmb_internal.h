/*
 * thmb_internal.h - the monitor's private constants, small helpers and shared types (not installed; the API is
 * thmb.h). Included once, by firmware/core/thmb_monitor.c, before the files of this folder.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_INTERNAL_H
#define THMB_INTERNAL_H

#include <float.h>
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "thmb.h"

/* ---- constants ------------------------------------------------------------------------------------------- */

#define THMB_MAGIC 0x544D4231U /* "TMB1": set by a successful thmb_init() */

/* Relative rounding allowance added to every statistic: 8 unit roundoffs of the magnitudes involved. A statistic
 * is at most 6 float operations on its inputs; each adds at most eps/2 of the running magnitude, so 8 eps of the
 * sum of magnitudes dominates (docs/method.md, "rounding"). */
#define RND (8.0f * FLT_EPSILON)
/* Relative inflation of a computed sum of non-negative bound terms (covers its own rounding). */
#define BND_UP (1.0f + (16.0f * FLT_EPSILON))

#define F_FALLBACK 1.0e4f     /* acceleration bound assumed after a model fallback [rad/s^2] */
#define J_FALLBACK 1.0e6f     /* jerk bound assumed after a model fallback [rad/s^3] */

#define THMB_TWO_PI 6.2831853f
#define THMB_PI 3.1415927f     /* float(pi), slightly above pi */

/* Relative pad of every combination of the generated model tables (at most 14 float terms per sum: their rounding
 * is below 14 x 2^-24 = 8.3e-7 of the sum) and of the payload vectors. */
#define CONST_PAD 1.0e-5f
/* The eps grids (docs/method.md §4.5): EPS_GRID x EPS_GRID states over the configured q2, q3 range at thmb_init(),
 * EPS_GRID_UPDATE x EPS_GRID_UPDATE for the union box of thmb_update_box() (a coarser check within its cycle budget). */
#define EPS_GRID 24
#define EPS_GRID_UPDATE 8

/* Limits of configuration values (beyond them the float arithmetic of the bounds is not meaningful). */
#define CFG_ENC_RES_MAX 0.1f   /* rad */
#define CFG_TACH_MAX 10.0f     /* rad/s */
#define CFG_TAU_MAX 1.0e3f     /* N m */
#define CFG_JERK_MAX 1.0e7f    /* rad/s^3 */
#define CFG_FIXED_MAX 1.0e3f   /* rad, rad/s */
#define CFG_Q_LIMIT_MAX (THMB_MODEL_Q_MAX / 4.0f)
#define CFG_QD_LIMIT_MAX (THMB_MODEL_QD_MAX / 4.0f)
#define CFG_QDD_LIMIT_MAX (THMB_MODEL_QDD_MAX / 10.0f)
#define CFG_GAIN_MAX 1.0e8f


/* Full unrolling of the short fixed-count loops of the step (a hint; no effect on the result: the same operations
 * in the same order; THMB_UNROLL_J: the loops over the NJ <= 6 joints, THMB_UNROLL_P: over the base parameters
 * in rows_block(), completely up to THMB_UNROLL_P_MAX of them; beyond, its loops go band by band, rolled). gcc -O2
 * leaves them rolled; for the PUMA-3, unrolled, the per-joint bounds cost 544 fewer cycles per step on the Cortex-M4
 * for 1.4 KB of flash, the row sums of X 102 fewer for 1.4 KB (docs/benchmarks.md, "Sizes"). */
#define THMB_UNROLL_P_MAX 9 /* THMB_UNROLL_P's factor */
#if defined(__GNUC__) && !defined(__clang__) && (__GNUC__ >= 8)
#define THMB_UNROLL_J _Pragma("GCC unroll 6")
/* MISRA-DEVIATION(Rule 2.5): read by rows_block() only where THMB_NP <= THMB_UNROLL_P_MAX (the robot's header
 * decides); for a robot with more base parameters its loops go band by band, rolled, and the macro is unused */
/* cppcheck-suppress misra-c2012-2.5 */
#define THMB_UNROLL_P _Pragma("GCC unroll 9")
#else
#define THMB_UNROLL_J
/* MISRA-DEVIATION(Rule 2.5): as above, for a compiler without the unroll pragma */
/* cppcheck-suppress misra-c2012-2.5 */
#define THMB_UNROLL_P
#endif
/* THMB_HYP_SHARE_Y: the second hypothesis' view of an undecided joint takes its parameter term from the first's
 * (their regressor and rows of X), with bounds of the change of the regressor and of M^ (hyp_share_bound(),
 * hyp_share_u(), docs/method.md section 17): for an arm of more than three joints, where the regressor and the rows
 * cost 4,900 cycles; the PUMA-3 evaluates both (9 columns, 74 FLOP) and keeps its outputs. */
#define THMB_HYP_SHARE_Y (THMB_NJ > 3)
/* THMB_HYP_VIEWS_ONE: where several joints are undecided at once, only one of them (in turn, hyp_pick()) gets its two
 * hypotheses' views in a step; the others' hypotheses take the bound those views give (docs/method.md section 17):
 * for an arm of more than three joints, where one joint's views cost about 16,000 cycles (the PUMA-3 evaluates every
 * undecided joint's and keeps its outputs). */
#define THMB_HYP_VIEWS_ONE (THMB_NJ > 3)
/* THMB_UNROLL_H: the loops of an undecided joint's hypotheses (hyp_command(), est_torque()), unrolled for an arm of
 * more than three joints, where they pay (six joints: 1,280 fewer cycles per undecided step on the M4), rolled for
 * the PUMA-3, whose worst step is not an undecided one (the unrolled loops cost 550 B of flash there). */
#if THMB_NJ > 3
#define THMB_UNROLL_H THMB_UNROLL_J
#else
#define THMB_UNROLL_H
#endif
/* The normal step's path inlined, the rare paths (a gap, an undecided joint's hypotheses) kept out of line: the
 * helpers both use are inlined into the normal step (THMB_INLINE) and reached from the rare ones through an out-of-line
 * copy (THMB_NOINLINE wrappers), which keeps the normal step as fast as a single path and the rare paths off its
 * stack frame. A hint: the same operations either way. THMB_NO_FORCE_INLINE (the coverage build, docs/coverage.md)
 * leaves inlining to the compiler, which at -O0 keeps one copy of each helper: each branch of the source counted once. */
#if defined(__GNUC__) && !defined(THMB_NO_FORCE_INLINE)
#define THMB_INLINE __attribute__((always_inline)) inline
#define THMB_NOINLINE __attribute__((noinline))
#else
#define THMB_INLINE inline
#define THMB_NOINLINE
#endif
/* THMB_RARE(c): c, and a hint that it is rarely true (an exceedance, an isolation event, an undecided joint): the
 * compiler lays out the usual path without taken branches. No effect on the result. */
#if defined(__GNUC__)
#define THMB_RARE(c) (__builtin_expect((c) ? 1L : 0L, 0L) != 0L)
#else
#define THMB_RARE(c) (c)
#endif
/* ---- small helpers ----------------------------------------------------------------------------------------- */

/* Matrices wrapped in structs: a const pointer to the struct gives a read-only array without a cast (C99). */
typedef struct thmb_matjj matjj_t; /* thmb.h */

typedef struct {
    float a[THMB_NJ][THMB_NP];
} matjp_t;

/* Joints the model depends on (thmb_model_gen_qdep as a mask the compiler sees): the "angle" joints of the bounds. */
static inline bool joint_dep(int k)
{
    return ((THMB_MODEL_GEN_QDEP_MASK >> (unsigned)k) & 1U) != 0U;
}

static inline bool fin(float x)
{
    return fabsf(x) <= FLT_MAX; /* false for NaN and +-Inf */
}

static inline float maxf(float a, float b)
{
    return (a > b) ? a : b;
}

static inline float minf(float a, float b)
{
    return (a < b) ? a : b;
}

/* x if finite, else 0 (outputs are always finite). */
static inline float finite_or0(float x)
{
    return fin(x) ? x : 0.0f;
}

static inline uint32_t popcount32(uint32_t x)
{
    uint32_t v = x - ((x >> 1U) & 0x55555555U);
    v = (v & 0x33333333U) + ((v >> 2U) & 0x33333333U);
    v = (v + (v >> 4U)) & 0x0F0F0F0FU;
    return (v * 0x01010101U) >> 24U;
}

/* Sums in a fixed left-to-right order (for NJ = 3 the former literal ((a0 + a1) + a2) forms, bit for bit). */
static inline float sum_j(const float v[THMB_NJ])
{
    float s = v[0];
    THMB_UNROLL_J
    for (int k = 1; k < THMB_NJ; k++) {
        s += v[k];
    }
    return s;
}

/* sum_k a_k x_k */
static inline float dot_j(const float a[THMB_NJ], const float x[THMB_NJ])
{
    float s = a[0] * x[0];
    THMB_UNROLL_J
    for (int k = 1; k < THMB_NJ; k++) {
        s += a[k] * x[k];
    }
    return s;
}

/* sum_k |a_k| x_k */
static inline float dot_abs_j(const float a[THMB_NJ], const float x[THMB_NJ])
{
    float s = fabsf(a[0]) * x[0];
    THMB_UNROLL_J
    for (int k = 1; k < THMB_NJ; k++) {
        s += fabsf(a[k]) * x[k];
    }
    return s;
}

/* sum_k |a_k| |x_k| */
static inline float dot_abs2_j(const float a[THMB_NJ], const float x[THMB_NJ])
{
    float s = fabsf(a[0]) * fabsf(x[0]);
    THMB_UNROLL_J
    for (int k = 1; k < THMB_NJ; k++) {
        s += fabsf(a[k]) * fabsf(x[k]);
    }
    return s;
}

/* max_k v_k */
static inline float max_j(const float v[THMB_NJ])
{
    float m = v[0];
    THMB_UNROLL_J
    for (int k = 1; k < THMB_NJ; k++) {
        m = maxf(m, v[k]);
    }
    return m;
}

static inline bool all_finite(const float *v, int n)
{
    bool ok = true;
    for (int i = 0; i < n; i++) {
        ok = ok && fin(v[i]);
    }
    return ok;
}

/* ---- types shared by the step's files ----------------------------------------------------------------------- */

/* A ratio |stat| / bound kept as a fraction (compared by cross-multiplication: no division per test). */
typedef struct {
    float n; /* |statistic| */
    float d; /* bound (> 0) */
} frac_t;

/* Everything one channel's tests produce in one step. */
typedef struct {
    frac_t r;       /* largest ratio of all tests of the channel */
    frac_t r_iso;   /* largest ratio of its isolating tests */
    float lo;       /* intersection of the tests' residual intervals */
    float hi;
    uint8_t tests;  /* THMB_TEST_* exceeded */
    bool checked;
    bool ex;        /* an isolating test exceeded */
} chan_t;

/* Evidence gathered by the tests of one joint in one step. */
typedef struct {
    chan_t enc;
    chan_t tach;
    bool ex_joint; /* non-isolating (joint) evidence: envelope, window, pair and curvature tests, per state */
    bool trap_ok;  /* the encoder/tacho pair test ran and passed */
    bool cv_ran;   /* the curvature test was evaluated this step ... */
    bool cv_ex;    /* ... and exceeded */
    bool win_ran;  /* the window test ran: its sums reach this sample (the hypotheses' start, A10) */
    bool enc_conf; /* an encoder exceedance of this sample may isolate it from NONE: its anchor check agrees */
} evidence_t;

/* A validated state: centres and half-widths (docs/method.md sections 6 and 10). */
typedef struct {
    float q;
    float qd;
    float qu;
    float qdu;
} vstate_t;

/* How a state reaches the new sample from the last one: over one step with the model's bounds (a9 false), or
 * with nothing but |qdd| <= cfg.qdd_max (a9 true: across a cycle gap, or where no model bound holds for that
 * state); then v = 0, f = qdd_max, j = 0 (docs/method.md section 9.1). g: the step's time constants (mon->k, or
 * those of the gap's length h in its dt, inv_dt, dt_h, dt2_h, dt3_6, dt3_12, dt2_3). */
typedef struct {
    const thmb_step_const_t *g;
    float v; /* commanded acceleration of the last step */
    float f; /* bound on |qdd - v| over the elapsed time */
    float j; /* bound on the jerk inside the step */
    bool a9;
} prop_t;

/* One joint's samples of this step. */
typedef struct {
    float qm;   /* encoder sample */
    float vm;   /* tacho sample */
    float qdes; /* desired position */
    float vdes; /* desired velocity */
    bool enc_ok;
    bool tach_ok;
} jsample_t;

/* The estimate's model constants (the generated tables combined for p_est) and its eigenvalue bound. */
typedef struct {
    thmb_model_gen_bounds_t b; /* bounds for p_est */
    float cabs[THMB_NJ];       /* |cm| terms summed (their rounding moves into hm) */
    float lambda_lo;           /* Gershgorin lower bound of the eigenvalues of M^(q) over all q */
    int8_t row;                /* the row that gives it */
} est_const_t;

/* Which sensors an isolation state excludes: ENCODER and BOTH the encoder, TACHO and BOTH the tachometer. */
static inline bool enc_isolated(uint8_t iso)
{
    return (iso == (uint8_t)THMB_ISO_ENCODER) || (iso == (uint8_t)THMB_ISO_BOTH);
}

static inline bool tach_isolated(uint8_t iso)
{
    return (iso == (uint8_t)THMB_ISO_TACHO) || (iso == (uint8_t)THMB_ISO_BOTH);
}

/* PENDING and ESCALATED: a fault was flagged and not isolated; the two single-fault hypotheses run. */
static inline bool iso_undecided(uint8_t iso)
{
    return (iso == (uint8_t)THMB_ISO_PENDING) || (iso == (uint8_t)THMB_ISO_ESCALATED);
}

/* ---- propagation descriptors ------------------------------------------------------------------------------------ */

/* One step with the model's bounds v, f, j of the last step. */
static inline prop_t prop_step(const thmb_step_const_t *k, float v, float f, float j)
{
    const prop_t p = {k, v, f, j, false};
    return p;
}

/* The time of g with nothing known but |qdd| <= a (assumption A9): v = 0, f = a, j = 0. */
static inline prop_t prop_a9(const thmb_step_const_t *g, float a)
{
    const prop_t p = {g, 0.0f, a, 0.0f, true};
    return p;
}

/* Remainder of the trapezoid of two velocities over the step: j h^3 / 12, or f h^2 / 4 with only |qdd| <= f. */
static inline float prop_trap_rem(const prop_t *p)
{
    return p->a9 ? (0.5f * (p->f * p->g->dt2_h)) : (p->j * p->g->dt3_12);
}

/* Time constants of a gap of length h (the fields of thmb_step_const_t the propagations use). */
static inline void gap_geometry(float h, thmb_step_const_t *g)
{
    const float h2 = h * h;
    g->dt = h;
    g->inv_dt = 1.0f / h;
    g->dt_h = 0.5f * h;
    g->dt2_h = 0.5f * h2;
    g->dt3_6 = h2 * h * (1.0f / 6.0f);
    g->dt3_12 = h2 * h * (1.0f / 12.0f);
    g->dt2_3 = h2 * (1.0f / 3.0f);
}

/* The main validated state of joint i as a vstate_t, and back. */
static inline vstate_t main_state(const thmb_joint_state_t *js)
{
    const vstate_t x = {js->q_v, js->qd_v, js->q_unc, js->qd_unc};
    return x;
}

static inline void set_main(thmb_joint_state_t *js, const vstate_t *x)
{
    js->q_v = x->q;
    js->qd_v = x->qd;
    js->q_unc = x->qu;
    js->qd_unc = x->qdu;
}

static inline bool state_known(const thmb_t *mon, int i, const vstate_t *x)
{
    return (x->qu < mon->k.big_q[i]) && (x->qdu < mon->k.big_v[i]);
}

#endif /* THMB_INTERNAL_H */

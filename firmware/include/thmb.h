/*
 * thmb.h - the adaptive-threshold sensor fault monitor for joints 1-3 of a PUMA-560-class arm.
 *
 * A computed-torque controller  tau = M^(q)[qdd_d + Kd*ed + Kp*e] + N^(q, qd)  tracks a trajectory; with
 * true parameters p^ + delta, |delta_j| <= dp_j, the tracking error obeys
 *
 *     edd + Kd*ed + Kp*e = X * delta + w,        X = M^(q)^-1 * Y(q, qd, qdd)  (3x9)
 *
 * Each fixed step the monitor bounds the parameter term per joint (BOX: u_i = sum_j |X_ij| dp_j, the exact
 * worst case over the box; PAPER_L2: ||X_i||_2 * max_j dp_j, the paper's SVD bound, not guaranteed), turns
 * it into bounds on the next encoder (position) and tachometer (velocity) readings, and flags a sensor
 * fault when a reading leaves its bound. It then isolates the faulty sensor of the joint, substitutes it
 * (integrated tachometer for an encoder, model-aided differentiated encoder for a tachometer) and keeps
 * checking the healthy sensor with widened bounds, across lost cycles too; a fault it cannot attribute within
 * cfg.pending_max cycles ends in a stop request. docs/method.md derives every bound.
 *
 * Usage:
 *     static thmb_t mon;                      // caller-owned, static; sizeof(thmb_t) is documented in docs/method.md
 *     thmb_config_t cfg;
 *     thmb_config_default(&cfg);              // the paper's set-up; then adjust
 *     if (thmb_init(&mon, &cfg) != THMB_OK) { ... }
 *     every dt_s: fill thmb_input_t in; thmb_step(&mon, &in, &out);
 *
 * Rules: no heap, no recursion, no I/O, O(1) per call; every function returns a thmb_status_t or cannot fail.
 * Invalid samples are rejected with a reason, counted, and never raise a fault; no output bound is ever NaN.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_H
#define THMB_H

#include <stdbool.h>
#include <stdint.h>

#include "thmb_model.h"
#include "thmb_status.h"

#ifdef __cplusplus
extern "C" {
#endif

#define THMB_VERSION_MAJOR 0
#define THMB_VERSION_MINOR 1

#define THMB_DT_MIN_S 1.0e-4f  /**< shortest accepted step [s] */
#define THMB_DT_MAX_S 2.0e-2f  /**< longest accepted step [s] */
#define THMB_WINDOW_MIN 10U    /**< shortest consistency window [steps] */
#define THMB_WINDOW_MAX 10000U /**< longest consistency window [steps] */
#define THMB_TF_HALF 16U       /**< the encoder's anchors restart after 2 x this many steps, staggered by it */
#define THMB_PERSIST_MAX 32U   /**< longest persistence history n [samples] */
#define THMB_DP_REL_MAX 10.0f  /**< largest accepted relative half-width dp_rel */
#define THMB_PAYLOAD_MAX_KG 1.0e3f /**< largest accepted payload mass [kg] */
#define THMB_PAYLOAD_DIST_MAX 10.0f /**< largest accepted |payload_point| component and payload_com half-width [m] */
/**
 * Largest true-M factor eps (docs/method.md §4.5) the Neumann bound is used up to. thmb_init() refuses a box whose
 * eps reaches it at a state of its joint-range grid; a step where it is reached anyway takes the wider
 * eigenvalue bound (THMB_FLAG_WIDE_BOUND).
 */
#define THMB_EPS_MAX 0.8f
#define THMB_GAP_MAX 1000U     /**< largest cfg.gap_max [cycles] */
#define THMB_CURV_MAX 5000U    /**< longest curvature half-window cfg.curv_steps [steps] */

/** How the parameter term is bounded, and which tests run. */
typedef enum {
    THMB_BOUND_BOX = 0,      /**< default: exact box bound u_i = sum_j |X_ij| dp_j, with all rigorous terms */
    THMB_BOUND_PAPER_L2 = 1, /**< the paper's sigma_i * p_r, p_r = max_j dp_j; NOT a bound over the box */
    THMB_BOUND_FIXED = 2     /**< baseline: constant bounds on |e| and |ed| (fixed_pos, fixed_vel) */
} thmb_bound_mode_t;

/** Which sensor of a joint the monitor has isolated as faulty. Latched until thmb_reset(), except that PENDING becomes
 *  ESCALATED after cfg.pending_max cycles, and PENDING or ESCALATED an isolation when a hypothesis is refuted. */
typedef enum {
    THMB_ISO_NONE = 0,     /**< both sensors healthy */
    THMB_ISO_PENDING = 1,  /**< a test fired but the faulty sensor is not decided yet: the two single-fault hypotheses
                                (encoder faulty, tachometer faulty) are tested against the dynamics */
    THMB_ISO_ENCODER = 2,  /**< encoder isolated; position substituted by integrated tachometer */
    THMB_ISO_TACHO = 3,    /**< tachometer isolated; velocity substituted by the model-aided encoder difference */
    THMB_ISO_BOTH = 4,     /**< both isolated: the joint is no longer monitored (validated values held) */
    THMB_ISO_ESCALATED = 5 /**< a fault was flagged (PENDING) but not isolated within cfg.pending_max cycles: the
                                joint asks the controller to stop (THMB_FLAG_STOP_REQUEST); both single-fault
                                hypotheses keep being tested, and an isolation still follows when one is refuted */
} thmb_isolation_t;

/** Why a sample was (not) used; one counter per reason in thmb_diag_t. */
typedef enum {
    THMB_SAMPLE_OK = 0,          /**< accepted */
    THMB_SAMPLE_INVALID = 1,     /**< the caller flagged it invalid (stale, E2E error, missing frame) */
    THMB_SAMPLE_NONFINITE = 2,   /**< NaN or infinite */
    THMB_SAMPLE_RANGE = 3,       /**< outside the configured joint limit */
    THMB_SAMPLE_ISOLATED = 4,    /**< the sensor is isolated; its sample is ignored */
    THMB_SAMPLE_REASONS = 5
} thmb_sample_t;

/** Tests, as bits of thmb_channel_out_t.tests. */
#define THMB_TEST_STEP 0x01U     /**< one-step-ahead test from the last validated state (or the encoder/tacho
                                       trapezoid pair test, set on both channels) */
#define THMB_TEST_ENVELOPE 0x02U /**< accumulated closed-loop envelope since the last reset */
#define THMB_TEST_WINDOW 0x04U   /**< consistency over the current window: encoder vs integrated tacho (both
                                       channels), tacho vs integrated commanded acceleration (tacho) */
#define THMB_TEST_FIXED 0x08U    /**< FIXED-mode constant bound */

/** Step flags, bits of thmb_output_t.flags. */
#define THMB_FLAG_NEW_FAULT 0x0001U      /**< a sensor was isolated (or a joint went PENDING) this step */
#define THMB_FLAG_FAULT_LATCHED 0x0002U  /**< some sensor is isolated */
#define THMB_FLAG_SAMPLE_REJECTED 0x0004U /**< at least one sample was rejected this step */
#define THMB_FLAG_CYCLE_GAP 0x0008U      /**< the cycle counter skipped: the validated state was carried across the
                                              missing cycles (or, past cfg.gap_max, dropped: thmb_joint_out_t.lost) */
#define THMB_FLAG_NOT_CHECKED 0x0010U    /**< some sensor could not be checked (first step, gap, rejected) */
#define THMB_FLAG_OVERRUN 0x0020U        /**< the step exceeded budget_cycles (set by thmb_note_cost()) */
#define THMB_FLAG_MODEL_FALLBACK 0x0040U /**< the model could not be evaluated (M not SPD); bounds widened */
#define THMB_FLAG_WIDE_BOUND 0x0080U     /**< eps >= THMB_EPS_MAX at this state: the forcing and jerk bounds come from
                                              the true inertia's smallest-eigenvalue bound (wider, still rigorous) */
#define THMB_FLAG_BOX_UNION 0x0100U      /**< a box change is under way (thmb_update_box()): this step's bounds hold
                                              for the union of the old and the new box */
#define THMB_FLAG_STOP_REQUEST 0x0200U   /**< some joint asks the controller to stop: ESCALATED, BOTH, or lost with its
                                              encoder isolated (the joint can no longer be monitored) */

/** Monitor configuration. Fill with thmb_config_default(), then change fields; thmb_init() validates all. */
typedef struct {
    float dt_s;                 /**< fixed step [s] */
    float kp[THMB_NJ];          /**< controller position gains [1/s^2] */
    float kd[THMB_NJ];          /**< controller velocity gains [1/s] */
    float p_est[THMB_NP];       /**< parameter estimates p^ used by the controller (SI, thmb_param_t order) */
    float dp[THMB_NP];          /**< half-widths of the parameter box, |p - p^| <= dp (SI, absolute) */
    float enc_res_rad[THMB_NJ]; /**< encoder quantisation step (1 LSB) [rad]; the error bound is half of it */
    float tach_noise[THMB_NJ];  /**< bound on |tachometer error| [rad/s] */
    float tau_margin[THMB_NJ];  /**< constant part of the bound on unmodelled joint torque (friction, offsets,
                                     float rounding of the controller) [N*m]; see tau_margin_acc/_vel2 for the
                                     state-dependent part; the sensor-induced torque error is bounded online */
    float jerk_bound[THMB_NJ];  /**< allowance for the intra-step jerk that the rigid-body model does not explain
                                     (rate of unmodelled torque through M^-1) [rad/s^3]; the model part of
                                     |d qdd/dt| is bounded online and added (thmb_joint_out_t.jerk) */
    float q_limit[THMB_NJ];     /**< |q| above this is out of range [rad] */
    float qd_limit[THMB_NJ];    /**< |qd| above this is out of range [rad/s] */
    float qdd_limit[THMB_NJ];   /**< |qdd_d| above this is out of range [rad/s^2] */
    float fixed_pos[THMB_NJ];   /**< FIXED mode: bound on |e| [rad] */
    float fixed_vel[THMB_NJ];   /**< FIXED mode: bound on |ed| [rad/s] */
    float tau_margin_acc[THMB_NJ];  /**< unmodelled torque per max_k |qdd_k| (dropped inertia products)
                                         [N*m / (rad/s^2)] */
    float tau_margin_vel2[THMB_NJ]; /**< unmodelled torque per (max_k |qd_k|)^2 (their velocity terms)
                                         [N*m / (rad/s)^2] */
    float dp_rel[THMB_NP];      /**< relative half-widths of the parameter box: the half-width of p_j is the larger
                                     of dp_j and dp_rel_j * |p_est_j| (0: dp alone) */
    float payload_min_kg;       /**< unknown payload rigidly held by the last joint's link: its mass lies in */
    float payload_max_kg;       /**< [payload_min_kg, payload_max_kg] [kg] (0, 0: none) */
    float payload_point[3];     /**< its centre of mass, in the last link's frame [m] (default: the wrist centre) */
    float payload_com[3];       /**< half-widths of a box around payload_point that holds its centre of mass [m] */
    uint32_t budget_cycles;     /**< step cost above which thmb_note_cost() flags an overrun; 0 = off */
    uint16_t window_steps;      /**< length of the consistency window [steps] */
    uint8_t mode;               /**< thmb_bound_mode_t */
    uint8_t persist_k;          /**< a test fires after k exceedances ... */
    uint8_t persist_n;          /**< ... within the last n samples (default 1-of-1, as in the paper) */
    bool substitution;          /**< true: the controller uses the monitor's validated values */
    float qdd_max[THMB_NJ];     /**< bound on |qdd| of the true joint at all times (assumption A9: the arm's acceleration
                                     limit) [rad/s^2]; used where the monitor has no model bound: across cycle gaps
                                     and to re-acquire a velocity from encoder differences */
    uint16_t gap_max;           /**< longest cycle gap (cycles missing) across which the validated state is carried;
                                     a longer one drops it (thmb_joint_out_t.lost) */
    uint16_t pending_max;       /**< cycles a joint may stay PENDING before it is ESCALATED */
    uint16_t curv_steps;        /**< half-length m of the encoder curvature test [steps] */
} thmb_config_t;

/** Inputs of one step: what a joint controller sees at sample `cycle`. */
typedef struct {
    uint32_t cycle;             /**< sample counter, +1 per step */
    float q_des[THMB_NJ];       /**< desired position [rad] */
    float qd_des[THMB_NJ];      /**< desired velocity [rad/s] */
    float qdd_des[THMB_NJ];     /**< desired acceleration [rad/s^2] */
    float q_enc[THMB_NJ];       /**< encoder position [rad] */
    float qd_tach[THMB_NJ];     /**< tachometer velocity [rad/s] */
    bool enc_valid[THMB_NJ];    /**< false: the transport has no valid encoder sample this cycle */
    bool tach_valid[THMB_NJ];   /**< false: the transport has no valid tachometer sample this cycle */
} thmb_input_t;

/** Result of one sensor channel (encoder: position error, tachometer: velocity error). */
typedef struct {
    float residual;  /**< measured tracking error: q_des - q_enc [rad] or qd_des - qd_tach [rad/s] */
    float lo;        /**< interval [lo, hi] the residual was checked against: intersection of the intervals of
                          the tests that ran, same unit; [0, 0] when unchecked; if they do not intersect (possible
                          only after an exceedance) the gap between them (lo <= hi always) */
    float hi;        /**< upper end of that interval */
    float ratio;     /**< largest |test statistic| / bound over the tests run (> 1: exceeded); 0 if unchecked */
    uint8_t tests;   /**< THMB_TEST_* bits of the tests that exceeded this step */
    uint8_t sample;  /**< thmb_sample_t */
    bool checked;    /**< false when the sample could not be checked this step */
    bool fault;      /**< latched: this sensor is isolated as faulty */
} thmb_channel_out_t;

/** Result of one joint. */
typedef struct {
    thmb_channel_out_t enc;  /**< encoder channel */
    thmb_channel_out_t tach; /**< tachometer channel */
    float q_valid;           /**< validated (possibly substituted) position [rad] */
    float qd_valid;          /**< validated (possibly substituted) velocity [rad/s] */
    float q_unc;             /**< bound on |q_valid - q| [rad] */
    float qd_unc;            /**< bound on |qd_valid - qd| [rad/s] */
    float u;                 /**< parametric forcing bound of this step [rad/s^2] */
    float f_bound;           /**< bound on |qdd - v| over the coming step, all terms (u included) [rad/s^2] */
    float jerk;              /**< bound on |d qdd/dt| inside the coming step: model part + cfg.jerk_bound [rad/s^3] */
    uint8_t isolation;       /**< thmb_isolation_t */
    bool lost;               /**< the validated state was dropped at a cycle gap longer than cfg.gap_max and is not
                                  re-acquired yet (a healthy joint re-acquires at that sample, an isolated tachometer's
                                  joint one sample later, an isolated encoder's joint only at thmb_reset(): a
                                  tachometer cannot give a position back) */
} thmb_joint_out_t;

/** Result of one step. */
typedef struct {
    uint32_t cycle;                    /**< the input's cycle counter */
    uint32_t flags;                    /**< THMB_FLAG_* */
    thmb_joint_out_t joint[THMB_NJ];
} thmb_output_t;

/** Why a configuration (or a box change) was refused: thmb_cfg_report_t.reason. */
typedef enum {
    THMB_WHY_NONE = 0,   /**< accepted */
    THMB_WHY_VALUE = 1,  /**< a value outside its range: value, limit (and index) say which */
    THMB_WHY_EPS = 2,    /**< box too wide: the true-M factor eps = value >= limit = THMB_EPS_MAX at state q, joint
                              `joint`, largest share parameter `param` */
    THMB_WHY_EST = 3,    /**< p_est gives an inertia matrix not provably positive definite (value: the Gershgorin
                              lower bound of its eigenvalues, row `joint`) */
    THMB_WHY_OTHER = 4   /**< refused for another reason (the status says which) */
} thmb_why_t;

/** Details of a refusal by thmb_init_report() or thmb_update_box(): what to print besides the status. */
typedef struct {
    const char *key;    /**< thmb_config_t field at fault ("dp", "dp_rel", "payload_max_kg", ...) or "" */
    float value;        /**< the offending number (a field value, eps, an eigenvalue bound) */
    float limit;        /**< the limit it breaks */
    float q[THMB_NJ];   /**< THMB_WHY_EPS: the state where eps reaches the limit [rad] */
    int32_t status;     /**< thmb_status_t of the refusal (THMB_OK: accepted) */
    int16_t index;      /**< element of the field (joint or parameter index), -1 for a scalar or none */
    int8_t joint;       /**< 0-based joint to blame, -1 for none */
    int8_t param;       /**< 0-based parameter to blame (0..8 base, 9..12 out-of-span MX3 XY3 XZ3 YZ3), -1: none,
                             THMB_NPX: the payload mass */
    uint8_t reason;     /**< thmb_why_t */
} thmb_cfg_report_t;

/** The uncertainty that thmb_update_box() changes while running (same meaning as the thmb_config_t fields). */
typedef struct {
    float dp[THMB_NP];
    float dp_rel[THMB_NP];
    float payload_min_kg;
    float payload_max_kg;
} thmb_box_spec_t;

/** Counters since thmb_init(); they only grow (wrapping at 2^32). */
typedef struct {
    uint32_t steps;                        /**< accepted steps */
    uint32_t rejected[THMB_SAMPLE_REASONS]; /**< rejected samples by reason (index THMB_SAMPLE_OK unused) */
    uint32_t cycle_gaps;                   /**< steps whose counter skipped */
    uint32_t cycle_repeats;                /**< inputs refused with THMB_ERR_CYCLE_REPEAT */
    uint32_t desired_rejected;             /**< inputs refused with THMB_ERR_DESIRED */
    uint32_t detections;                   /**< isolation events (sensor newly isolated or joint PENDING) */
    uint32_t model_fallbacks;              /**< steps with THMB_FLAG_MODEL_FALLBACK */
    uint32_t cost_last;                    /**< cost of the last step, port units (thmb_note_cost()) */
    uint32_t cost_worst;                   /**< worst step cost seen */
    uint32_t overruns;                     /**< steps whose cost exceeded budget_cycles */
    uint32_t wide_bounds;                  /**< steps with THMB_FLAG_WIDE_BOUND */
    uint32_t box_updates;                  /**< accepted thmb_update_box() calls */
} thmb_diag_t;

/** Per-joint private state. Do not touch (docs/method.md names every member's role). */
typedef struct {
    float q_v;        /* validated position and velocity at the last step */
    float qd_v;
    float q_unc;    /* their uncertainty half-widths */
    float qd_unc;
    float q_c;        /* values the controller used at the last step */
    float qd_c;
    float q_hold;           /* last raw sample that passed validation (the controller's values without substitution) */
    float cq_unc;           /* bound on |controller's position value - q_c| (a rejected sample, no substitution) */
    float cv_unc;           /* same for the velocity value */
    float qd_hold;
    float q_prev;           /* raw samples of the last step (meaningful when prev_enc / prev_tach) */
    float qd_prev;
    float tf_q0[2];         /* the encoder's two staggered anchors (tachometer-free velocity, docs/method.md
                             * section 6): the encoder sample at the anchor, */
    float tf_vm[2];         /* the sum of v_i dt^2 (i - 1/2) over the n steps since, */
    float tf_g[2];          /* and the largest F_i + J_i dt (+ the sum's rounding) of those steps */
    float v;                /* commanded acceleration of the last step */
    float f_bound;          /* bound on |qdd(t_k+) - v| of the last step (all terms) */
    float j_bound;          /* bound on |d qdd/dt| inside the last step */
    float d_bound;          /* bound on the envelope input Kp n_q + Kd n_v - (qdd - v) of the last step */
    float q_des; /* desired sample of the last step */
    float qd_des;
    float qdd_des;
    float env_e;    /* nominal error prediction of the envelope */
    float env_ed;
    float env_be;           /* envelope states: P-norm bounds of the deviation (position- and velocity-tuned P) */
    float env_bv;
    float win_q0;  /* window start samples */
    float win_qd0;
    float win_trap;         /* trapezoidal integral of the tachometer over the window */
    float win_vint;         /* integral of the commanded acceleration over the window */
    float win_fint;         /* integral of the acceleration bound (incl. jerk term) over the window */
    float win_rnd;          /* rounding bound of the window sums */
    float win_jint;         /* sum of the trapezoid remainders J dt^3 / 12 over the window */
    uint32_t hist_enc;      /* persistence histories (bit 0 = this step): isolating encoder evidence, */
    uint32_t hist_tach;     /* isolating tacho evidence, */
    uint32_t hist_joint;    /* joint evidence */
    uint16_t win_n;         /* steps in the current window */
    uint8_t isolation;      /* thmb_isolation_t */
    bool state_ok;          /* the validated state of the last step is known (substitutes can propagate it) */
    bool have_prev;         /* ... and the model bounds of the last step are valid: the tests can run */
    bool have_hold;         /* q_hold/qd_hold hold a sample */
    bool prev_enc; /* the raw samples of the last step were accepted and the sensors healthy */
    bool prev_tach;
    uint8_t tf_n;           /* steps since the older anchor (meaningful when tf_ok), */
    uint8_t tf_d;           /* ... at which the younger was taken (meaningful when tf_yok) */
    uint8_t tf_old;         /* which of the two is the older */
    bool tf_ok;
    bool tf_yok;
    bool env_on;            /* the envelope is seeded */
    bool win_on;            /* a window is open */
    /* while PENDING/ESCALATED: the two single-fault hypotheses (docs/method.md section 17) */
    float ht_q;             /* H_T, tachometer faulty: the state from the encoder and the model */
    float ht_qd;
    float ht_qu;
    float ht_qdu;
    float he_q;             /* H_E, encoder faulty: the state from the tachometer and the model */
    float he_qd;
    float he_qu;
    float he_qdu;
    float v_t;              /* acceleration the model predicts under H_T (at its state, for the applied torque) */
    float f_t;              /* bound on |qdd - v_t| of the last step under H_T */
    float v_e;              /* acceleration the model predicts under H_E (at its pose, for the applied torque) */
    float f_e;              /* bound on |qdd - v_e| of the last step under H_E */
    /* encoder curvature test: second difference of e_m over the last two half-windows against the model */
    float cv_me;            /* current half: error model, ZOH double integral of -(v - qdd_d) and the desired
                               remainders, from zero at its start */
    float cv_mv;
    float cv_fm;            /* the same for the bound terms */
    float cv_fv;
    float cv_fpos;          /* position-type bound terms */
    float cv_rnd;           /* rounding bound of the position-level sums */
    float cv_rv;            /* rounding bound of the velocity-level sums */
    float cv_me1;           /* the same of the previous half */
    float cv_mv1;
    float cv_fm1;
    float cv_fv1;
    float cv_fpos1;
    float cv_rnd1;
    float cv_rv1;
    float cv_e0;            /* e_m at the start of the previous half and at the start of the current one */
    float cv_e1;
    uint16_t cv_n;          /* steps since the start */
    uint16_t pend_n;        /* cycles PENDING or ESCALATED (saturates) */
    bool cv_on;             /* a curvature half-window is open */
    bool cv_prev;           /* ... and the previous one is complete */
    bool hyp_on;            /* the hypothesis states are running */
    bool ft_ok;             /* f_t holds (the last step's H_T bounds were computed) */
    bool fe_ok;             /* v_e, f_e hold */
    bool cv_block;          /* no TACHO decision until a curvature test passes (it fired since PENDING) */
    bool lost;              /* the state was dropped at a gap and is not re-acquired yet */
} thmb_joint_state_t;

/** P-norm ||x|| = ||W S^-1 x||_2 (S = diag(1, wn)) of one envelope design (private). */
typedef struct {
    float w11; /* upper-triangular W, P = S^-T W^T W S^-1 */
    float w12;
    float w22;
    float rho;           /* ||Phi|| in this norm, rounding margin included, < 1 */
    float gam;           /* norm of the input column Gamma = [dt^2/2, dt] */
    float proj;          /* |c^T x| <= proj * ||x|| for c = e1 (position design) or e2 (velocity design) */
    float nq;        /* norm of a unit position / unit velocity vector */
    float nv;
} thmb_pnorm_t;

/** Per-joint envelope constants computed by thmb_init() (discrete Lyapunov P-norm embedding). */
typedef struct {
    float phi[2][2];    /* ZOH error transition */
    thmb_pnorm_t pos;   /* design minimising the position bound */
    thmb_pnorm_t vel;   /* design minimising the velocity bound */
} thmb_env_const_t;

/**
 * Per-joint model sensitivity constants of one box (private): bounds over all q of the derivatives of the
 * estimated-plus-box model, combined from the generated per-parameter tables (docs/method.md §4.3).
 */
typedef struct {
    float dm[THMB_NJ]; /* sum over the dependent angles m of sup |d M_lk / d q_m| (p_est plus box) [kg m^2 / rad] */
    float dm_row;      /* sum_k dm[k] */
    float dg;          /* sum over the dependent angles m of sup |d g_l / d q_m| [N m / rad] */
    float dgam;        /* sum over the 6 Coriolis coefficients of their q-derivative bounds [kg m^2 / rad] */
    float sgam;        /* sum over the 6 Coriolis coefficients of their sup [kg m^2] */
    float sdm_row;     /* sum_k sup |M(p_est + delta) - M(p_est)|_lk over the box [kg m^2] */
} thmb_sens_t;

/** An NJ x NJ matrix wrapped in a struct (private; the core's matjj_t). */
struct thmb_matjj {
    float a[THMB_NJ][THMB_NJ];
};

/**
 * One parameter box as the step uses it (private; docs/method.md §4.7): the true extended parameters are
 * p_est + m b + d with m in [m_lo, m_hi] (b: the payload's parameters per kg) and |d_j| <= w_j.
 */
typedef struct {
    float w[THMB_NPX];      /* half-widths: the arm box (base) plus the payload's centre-of-mass box (all) */
    float w_arm[THMB_NP];   /* the arm box alone: max(dp, dp_rel |p_est|), rounded up */
    float p_f[THMB_NP];     /* base parameters of the factored inertia: p_est + m_c b (m_c: mid mass) */
    float px_f[THMB_NX_ARR];  /* its out-of-span parameters m_c b_x (THMB_NX of them) */
    thmb_sens_t sens[THMB_NJ];
#if THMB_MODEL_DABS_CONST
    struct thmb_matjj spr;  /* the box's entrywise spread (the step's box_spread() without D_b): state-independent */
    float spr_row[THMB_NJ]; /* for this robot's |dM/dp| (the tables' sups), so built once per box; its row sums */
#endif
#if THMB_NJ > 3
    /* the box's regressor spread between two states (the undecided step's second hypothesis, docs/method.md §17):
     * per row, sum_j w_j of the unit tables' row sums of sup |M| and of |dM/dq|, and of dg, dgam, sgam (rounded up) */
    float ysp[5][THMB_NJ];
#endif
    float xm[THMB_NJ][THMB_NJ]; /* the out-of-span half-widths as torque: |sum_j w_x,j Yx_lj| <= sum_k xm_lk |a_k| + */
    float xg[THMB_NJ];          /* xg_l + xc_l max|qd|^2 (from the tables' sups; 0 without a payload) */
    float xc[THMB_NJ];
    float m_lo;             /* payload mass interval [kg] */
    float m_hi;
    float m_abs;            /* max |m| */
    float m_w;              /* (m_hi - m_lo) / 2 */
    float w_max;            /* max_j w_j over the base parameters (PAPER_L2) */
    float lam_true;         /* lower bound of the smallest eigenvalue of the true M over all q and the box [kg m^2] */
    bool pay;               /* a payload direction is active (m_abs > 0) */
    bool xw;                /* some out-of-span half-width is non-zero (a centre-of-mass box) */
} thmb_box_t;

/** Constants of the step derived from the configuration by thmb_init() (private; docs/method.md, "cost"). */
typedef struct {
    float dt;              /* dt_s (a copy, next to the other step constants: 32 fewer estimated cycles per step than
                              loading cfg.dt_s, measured) */
    float inv_dt;          /* 1 / dt_s */
    float dt_h;            /* dt / 2 */
    float dt2_h;           /* dt^2 / 2 */
    float dt3_6;           /* dt^3 / 6: jerk remainder of a position prediction */
    float dt3_12;          /* dt^3 / 12: jerk remainder of a trapezoid */
    float dt2_3;           /* dt^2 / 3: jerk remainder of the model-aided encoder difference */
    float eq[THMB_NJ];     /* enc_res_rad / 2: encoder error bound [rad] */
    float eq_dt[THMB_NJ];  /* enc_res_rad / dt [rad/s] */
    float big_q[THMB_NJ];  /* 2 q_limit: the "unknown" position uncertainty [rad] */
    float big_v[THMB_NJ];  /* 2 qd_limit: the "unknown" velocity uncertainty [rad/s] */
} thmb_step_const_t;

/** Monitor instance: caller-owned, statically allocated. All members are private; read them through outputs. */
typedef struct {
    thmb_config_t cfg;
    thmb_env_const_t env[THMB_NJ];
    thmb_box_t box[2];  /* box[box_cur] is used; the other holds the next box during a change (thmb_update_box) */
    float pay_b[THMB_NPX]; /* extended parameters of a unit point mass at payload_point (payload map x point) */
    float pay_dev[THMB_NPX]; /* half-widths per kg of the extended parameters when the COM moves in payload_com */
    thmb_joint_state_t j[THMB_NJ];
    thmb_diag_t diag;
    thmb_step_const_t k;
    float lambda_lo;    /* lower bound of the smallest eigenvalue of M^(q) over all q [kg m^2] */
    float a_guess;      /* a priori bound of |qdd| inside the current step (checked after the jerk bound) */
    float f_prev_max;   /* largest forcing bound of the last step (for a_guess) */
#if THMB_NJ > 3
    float f_views[THMB_NJ]; /* per joint: the largest forcing bound of the last step that evaluated its hypotheses'
                             * views, for their a_guess while several undecided joints take turns (docs/method.md
                             * section 17); 0: none yet, -1: they failed */
    float j_views[THMB_NJ][THMB_NJ]; /* per joint: the jerk bounds (per row) its views gave then; 0: none */
#endif
    uint32_t pmask;     /* persistence window mask (persist_n low bits) */
    uint32_t last_cycle;
    uint32_t magic;
    uint16_t box_hold;  /* steps left on the union box before box[1 - box_cur] takes over */
    uint8_t box_cur;    /* 0 or 1 */
    bool have_cycle;    /* last_cycle is meaningful */
    uint32_t state_cycle; /* cycle of the last accepted step (the validated state's sample) */
#if THMB_MODEL_DMQ
    /* box[b]'s per-angle motion rows: [l][m] = sum_k sup |d M_lk / d q_m| over p_est plus the box, m in
     * thmb_model_gen_qdep's order [kg m^2 / rad] (read only by a step whose bound is wide: kept behind the per-step
     * fields) */
    float box_dmq[2][THMB_NJ][THMB_NTRIG];
#endif
} thmb_t;

/** Fills *cfg with the paper's set-up (docs/method.md lists every default). Cannot fail (NULL is ignored). */
void thmb_config_default(thmb_config_t *cfg);

/**
 * Validates *cfg and initialises *mon. Returns THMB_OK or the THMB_ERR_CFG_* code of the first bad field
 * (the fields checked in struct order, then the parameter box as a whole), THMB_ERR_NULL. On error *mon is left
 * uninitialised (thmb_step() refuses it). The box is refused (THMB_ERR_CFG_PARAM_RANGE) when the true-M factor eps
 * reaches THMB_EPS_MAX at a state of a 24 x 24 grid over the configured range of q2, q3 (docs/method.md §4.5). O(1), no floating-point exceptions: the envelope design (693
 * closed-form 2x2 Lyapunov solves per joint), the model constants (a combination of the generated tables) and the
 * eps grid; docs/method.md §13 gives its cost on a Cortex-M4F.
 */
thmb_status_t thmb_init(thmb_t *mon, const thmb_config_t *cfg);

/**
 * thmb_init() that also says why it refused: *rep (may be NULL) is filled in every case. On success the reason is
 * THMB_WHY_NONE and value, limit, q, joint give the largest eps on the grid, the limit THMB_EPS_MAX and where.
 */
thmb_status_t thmb_init_report(thmb_t *mon, const thmb_config_t *cfg, thmb_cfg_report_t *rep);

/**
 * Changes the parameter box and the payload mass interval while running (a grasp, a release), in O(1): about
 * 5,000 cycles on a Cortex-M4F (docs/method.md §4.8; `make profile` measures it). Call it between two thmb_step()
 * calls, say before the step of sample k. Contract: the true parameters lay in the old box up to t_k, change at
 * step boundaries only (A6: a change spread over a step adds its rate to the unmodelled jerk), lie in the union of
 * the old and new boxes over [t_k, t_(k + hold_steps)] and in the new box from then on. Steps k .. k + hold_steps - 1
 * compute their bounds for the union (THMB_FLAG_BOX_UNION), later steps for the new box; no step goes unchecked.
 * A call during a change starts a new change from the union in use. The payload point and its centre-of-mass box
 * stay as configured. Refuses (state unchanged, *rep says why; rep may be NULL) a value out of range, or a union box
 * whose eps reaches THMB_EPS_MAX on an 8 x 8 grid of the joint range (THMB_WHY_EPS; thmb_init() checks 24 x 24: a
 * state between the points where eps >= THMB_EPS_MAX takes the flagged wide bound). Returns THMB_ERR_NULL,
 * THMB_ERR_NOT_INIT, THMB_ERR_CFG_NONFINITE, THMB_ERR_CFG_PARAM_RANGE or THMB_ERR_CFG_PAYLOAD.
 */
thmb_status_t thmb_update_box(thmb_t *mon, const thmb_box_spec_t *spec, uint16_t hold_steps, thmb_cfg_report_t *rep);

/** thmb_update_box() with the mass interval [m_lo, m_hi] [kg] and the box in use (the configured dp, dp_rel). */
thmb_status_t thmb_update_payload(thmb_t *mon, float m_lo, float m_hi, uint16_t hold_steps, thmb_cfg_report_t *rep);

/**
 * Fills the uncertainty of *cfg the way users state it: every base parameter within +-rel of p_est (dp = 0,
 * dp_rel = rel) and an unknown payload of 0 .. payload_max_kg at the default point (the wrist centre), centre of mass
 * exactly there. thmb_init() validates the values. Cannot fail (NULL is ignored).
 */
void thmb_config_set_uncertainty(thmb_config_t *cfg, float rel, float payload_max_kg);

/**
 * Runs one monitor step. Returns THMB_OK when the step ran (the output is complete, even with rejected samples),
 * THMB_ERR_NULL, THMB_ERR_NOT_INIT, THMB_ERR_CYCLE_REPEAT (input ignored, state unchanged) or THMB_ERR_DESIRED
 * (desired sample non-finite/out of range: no test this cycle, validated values held, the tests restart).
 * On any non-OK return *out still holds finite values and the rejection is counted.
 * O(1): one model evaluation (Y, M), one 3x3 LDL^T (3 right-hand sides: M^-1), X = M^-1 Y, the bounds, the
 * tests. Cost and stack: docs/method.md section 13.
 */
thmb_status_t thmb_step(thmb_t *mon, const thmb_input_t *in, thmb_output_t *out);

/**
 * Records the measured cost of the last step (port units: cycles on the M4, ns on Linux), keeps the last and
 * worst cost in the diagnostics and, when cfg.budget_cycles > 0 and cost > budget_cycles, sets
 * THMB_FLAG_OVERRUN in *out and counts an overrun. Returns THMB_ERR_NULL or THMB_ERR_NOT_INIT.
 */
thmb_status_t thmb_note_cost(thmb_t *mon, uint32_t cost, thmb_output_t *out);

/** Clears every isolation and restarts all tests from the next sample (counters are kept). */
thmb_status_t thmb_reset(thmb_t *mon);

/** Copies the diagnostics counters. */
thmb_status_t thmb_get_diag(const thmb_t *mon, thmb_diag_t *diag);

/**
 * Forcing bound of one state, exposed for tests and benchmarks: X = M^(q)^-1 Y(q, qd, qdd) for p_est and
 * u_i per the mode (PAPER_L2; BOX for BOX and FIXED) [rad/s^2]. X may be NULL. Needs no thmb_init(). Returns
 * THMB_ERR_NULL, THMB_ERR_NONFINITE, THMB_ERR_RANGE (an input beyond the model's limits, dp < 0),
 * THMB_ERR_NOT_SPD; X and u are zeroed on error.
 */
thmb_status_t thmb_forcing_bound(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                 const float qdd[THMB_NJ], float X[THMB_NJ][THMB_NP], float u[THMB_NJ]);

#ifdef __cplusplus
}
#endif

#endif /* THMB_H */

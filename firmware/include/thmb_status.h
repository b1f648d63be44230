/*
 * thmb_status.h - status codes shared by every thmb module.
 *
 * Every thmb function either returns a thmb_status_t or cannot fail by contract.
 * THMB_OK (0) is success; every other value names one kind of failure.
 * Code 1 is unused on purpose (1 and -1 are often generic errors elsewhere).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_STATUS_H
#define THMB_STATUS_H

#ifdef __cplusplus
extern "C" {
#endif

/** Result of a thmb call. The numeric values are part of the ABI (CAN status frame, Python binding). */
typedef enum {
    THMB_OK = 0,

    /* Argument errors (any function). */
    THMB_ERR_NULL = 2,          /**< a required pointer argument is NULL */
    THMB_ERR_NONFINITE = 3,     /**< an input value is NaN or infinite */
    THMB_ERR_RANGE = 4,         /**< an input value is outside its documented range */
    THMB_ERR_NOT_SPD = 5,       /**< the inertia matrix is not symmetric positive definite */

    /* thmb_init(): one code per kind of bad configuration value. */
    THMB_ERR_CFG_NONFINITE = 10,     /**< a configuration field is NaN or infinite */
    THMB_ERR_CFG_DT = 11,            /**< dt_s outside [THMB_DT_MIN_S, THMB_DT_MAX_S] */
    THMB_ERR_CFG_GAIN = 12,          /**< kp or kd not strictly positive */
    THMB_ERR_CFG_UNSTABLE = 13,      /**< the sampled (ZOH) error dynamics for dt, kp, kd are not Schur stable
                                          with margin: a pole on or outside the unit circle or within about 2e-6
                                          of it, where no P-norm design contracts in float (docs/method.md §7.2) */
    THMB_ERR_CFG_PARAM_RANGE = 14,   /**< a parameter half-width (dp, dp_rel) is negative or too large, or the
                                          box is too wide for a rigorous bound (thmb_cfg_report_t says why) */
    THMB_ERR_CFG_PARAM_EST = 15,     /**< the estimated parameters give a non-SPD inertia matrix */
    THMB_ERR_CFG_SENSOR = 16,        /**< encoder resolution or tachometer noise bound negative or too large */
    THMB_ERR_CFG_MARGIN = 17,        /**< tau_margin(_acc, _vel2) or jerk_bound negative or too large */
    THMB_ERR_CFG_MODE = 18,          /**< unknown bound mode */
    THMB_ERR_CFG_PERSIST = 19,       /**< persistence not 1 <= k <= n <= 32 */
    THMB_ERR_CFG_FIXED = 20,         /**< FIXED mode bound not strictly positive */
    THMB_ERR_CFG_WINDOW = 21,        /**< window_steps outside [THMB_WINDOW_MIN, THMB_WINDOW_MAX] */
    THMB_ERR_CFG_LIMITS = 22,        /**< a joint position/velocity/acceleration limit not strictly positive */
    THMB_ERR_CFG_PAYLOAD = 23,       /**< payload mass interval, point or centre-of-mass box out of range */

    /* thmb_step(). */
    THMB_ERR_NOT_INIT = 30,     /**< the monitor was not initialised by a successful thmb_init() */
    THMB_ERR_CYCLE_REPEAT = 31, /**< the input repeats the cycle counter of the last accepted step */
    THMB_ERR_DESIRED = 32       /**< the desired trajectory sample is non-finite or out of range */
} thmb_status_t;

/**
 * Short constant name of a status code ("THMB_ERR_CFG_DT", ...), "THMB_UNKNOWN" for other values.
 * Cannot fail; O(1); returns a pointer to a string literal.
 */
const char *thmb_status_name(int status);

#ifdef __cplusplus
}
#endif

#endif /* THMB_STATUS_H */

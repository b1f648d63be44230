/*
 * thmb_rigid_plant.h - a rigid-arm plant for the C tests: M(q) qdd + N(q, qd) = tau with the monitor's own model at
 * true parameters p_true (inside the box), driven by the computed-torque controller with the estimated model at the
 * controller's values, torque held over the step, 4 RK4 sub-steps. It satisfies the monitor's assumptions A3-A6
 * (docs/method.md section 1.1), unlike the tests' ideal plant qdd = v, whose acceleration does not depend on the true
 * pose: the tests of the single-fault hypotheses (which predict the model's response at a hypothesised pose) need it.
 *
 * Header-only (static functions), for test/soak/soak.c, test/unit/test_monitor.c and test/unit/test_robot.c (any
 * robot: THMB_NJ joints).
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_RIGID_PLANT_H
#define THMB_RIGID_PLANT_H

#include <math.h>
#include <stdbool.h>

#include "thmb.h"
#include "thmb_model.h"

/* qdd of the true arm for torque tau; false when the model refuses the state. */
static bool rigid_accel(const float p[THMB_NP], const float q[THMB_NJ], const float qd[THMB_NJ], const float tau[THMB_NJ], float qdd[THMB_NJ])
{
    thmb_trig_t t;
    float M[THMB_NJ][THMB_NJ];
    float N[THMB_NJ];
    if (thmb_model_trig(q, &t) != THMB_OK || thmb_model_inertia(&t, p, M) != THMB_OK ||
        thmb_model_bias(&t, qd, p, N) != THMB_OK) {
        return false;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        qdd[i] = tau[i] - N[i];
    }
    return thmb_ldlt_solve((const float(*)[THMB_NJ])M, qdd, 1, NULL) == THMB_OK;
}

/* One RK4 step of length h with tau held. */
static bool rigid_rk4(const float p[THMB_NP], float q[THMB_NJ], float qd[THMB_NJ], const float tau[THMB_NJ], float h)
{
    float k1q[THMB_NJ], k1v[THMB_NJ], k2q[THMB_NJ], k2v[THMB_NJ], k3q[THMB_NJ], k3v[THMB_NJ], k4q[THMB_NJ], k4v[THMB_NJ], qs[THMB_NJ], vs[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        k1q[i] = qd[i];
    }
    if (!rigid_accel(p, q, qd, tau, k1v)) {
        return false;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        qs[i] = q[i] + 0.5f * h * k1q[i];
        vs[i] = qd[i] + 0.5f * h * k1v[i];
        k2q[i] = vs[i];
    }
    if (!rigid_accel(p, qs, vs, tau, k2v)) {
        return false;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        qs[i] = q[i] + 0.5f * h * k2q[i];
        vs[i] = qd[i] + 0.5f * h * k2v[i];
        k3q[i] = vs[i];
    }
    if (!rigid_accel(p, qs, vs, tau, k3v)) {
        return false;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        qs[i] = q[i] + h * k3q[i];
        vs[i] = qd[i] + h * k3v[i];
        k4q[i] = vs[i];
    }
    if (!rigid_accel(p, qs, vs, tau, k4v)) {
        return false;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        q[i] += h / 6.0f * (k1q[i] + 2.0f * k2q[i] + 2.0f * k3q[i] + k4q[i]);
        qd[i] += h / 6.0f * (k1v[i] + 2.0f * k2v[i] + 2.0f * k3v[i] + k4v[i]);
    }
    return true;
}

/*
 * One control cycle: the computed-torque law with the estimated model at the controller's values (qc, qdc) and the
 * desired sample (q_d, qd_d, qdd_d), held for cfg->dt_s while the true arm (p_true) integrates. Returns false when the
 * model refuses a state.
 */
static bool rigid_cycle(const thmb_config_t *cfg, const float p_true[THMB_NP], const float q_d[THMB_NJ], const float qd_d[THMB_NJ],
                        const float qdd_d[THMB_NJ], float q[THMB_NJ], float qd[THMB_NJ], const float qc[THMB_NJ], const float qdc[THMB_NJ])
{
    thmb_trig_t tt;
    float M[THMB_NJ][THMB_NJ], N[THMB_NJ], v[THMB_NJ], tau[THMB_NJ];
    bool ok = thmb_model_trig(qc, &tt) == THMB_OK && thmb_model_inertia(&tt, cfg->p_est, M) == THMB_OK &&
              thmb_model_bias(&tt, qdc, cfg->p_est, N) == THMB_OK;
    for (int i = 0; i < THMB_NJ; i++) {
        v[i] = qdd_d[i] + cfg->kd[i] * (qd_d[i] - qdc[i]) + cfg->kp[i] * (q_d[i] - qc[i]);
    }
    for (int i = 0; i < THMB_NJ && ok; i++) {
        tau[i] = N[i];
        for (int c = 0; c < THMB_NJ; c++) {
            tau[i] += M[i][c] * v[c];
        }
    }
    for (int sub = 0; sub < 4 && ok; sub++) {
        ok = rigid_rk4(p_true, q, qd, tau, cfg->dt_s / 4.0f);
    }
    return ok;
}

#endif /* THMB_RIGID_PLANT_H */

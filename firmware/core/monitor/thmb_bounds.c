/*
 * thmb_bounds.c - the model side of each step: the regressor and inertia at the validated state, one LDL^T, X = M^-1 Y
 * and the parametric bound u (docs/method.md section 3), the forcing bound F with the sensor-induced and
 * unmodelled torque and the true-M factor (section 4), the intra-step jerk bound (section 5); and
 * thmb_forcing_bound().
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- model evaluation (step and thmb_forcing_bound) ------------------------------------------------------------ */

/*
 * Row 3 of the regressor Y is zero in its first Y2_NZ0 columns (joint 3's torque does not depend on the joint-1
 * and joint-2 parameters p1..p6: firmware/core/thmb_model_gen.c assigns literal 0.0f there;
 * a regenerated model must keep this or change Y2_NZ0). M^-1 is finite here (thmb_ldlt3_inverse() checks), so the
 * skipped products m2 * 0 are signed zeros.
 */
#define Y2_NZ0 6

/* Column j of X = M^-1 Y: x_i = (m_i0 Y_0j + m_i1 Y_1j) + m_i2 Y_2j, the last term skipped where Y_2j is a
 * structural zero (j < Y2_NZ0). */
static inline void x_column(const mat3_t *Minv, const float Y[THMB_NJ][THMB_NP], int j, float x[THMB_NJ])
{
    const float y0 = Y[0][j];
    const float y1 = Y[1][j];
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        x[i] = (Minv->a[i][0] * y0) + (Minv->a[i][1] * y1);
    }
    if ((j >= Y2_NZ0) && (j < THMB_NP)) { /* the callers' j is a constant of the unrolled loop: no test is left */
        const float y2 = Y[2][j];
        THMB_UNROLL3
        for (int i = 0; i < THMB_NJ; i++) {
            x[i] += Minv->a[i][2] * y2;
        }
    }
}

/*
 * The sums of the three rows of X = M^-1 Y without storing X: acc_i = sum_j x_ij^2 (l2) or sum_j |x_ij| dp_j.
 * Column-outer, so that each Y column and dp_j is loaded once and M^-1 stays in registers; each row still sums
 * over j = 0..8 in order (x_column()). Y[2][0..Y2_NZ0-1] are structural zeros: m_i2 * 0 would add a signed zero,
 * which leaves x^2 and |x| bit-for-bit unchanged, so the term is skipped there. One fully unrolled loop per mode
 * (the mode test outside the loop: 102 cycles less per step on the M4 than one rolled loop testing it per column).
 * BOX: 63 mul, 45 add, 27 abs, 27 mul, 27 add.
 */
static THMB_INLINE void rows_acc(const mat3_t *Minv, const float Y[THMB_NJ][THMB_NP], const float dp[THMB_NP], bool l2,
                     float acc[THMB_NJ])
{
    float s[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    float x[THMB_NJ];
    if (l2) {
        THMB_UNROLL9
        for (int j = 0; j < THMB_NP; j++) {
            x_column(Minv, Y, j, x);
            THMB_UNROLL3
            for (int i = 0; i < THMB_NJ; i++) {
                s[i] += x[i] * x[i];
            }
        }
    } else {
        THMB_UNROLL9
        for (int j = 0; j < THMB_NP; j++) {
            x_column(Minv, Y, j, x);
            THMB_UNROLL3
            for (int i = 0; i < THMB_NJ; i++) {
                s[i] += fabsf(x[i]) * dp[j];
            }
        }
    }
    for (int i = 0; i < THMB_NJ; i++) {
        acc[i] = s[i];
    }
}

/* u_i per mode from M^-1 and Y (and X when X is not NULL). BOX: 27 abs, 27 mul, 27 add; PAPER_L2: 3 sqrt. */
static THMB_INLINE bool forcing_u(const mat3_t *Minv, const mat39_t *Yw, const float dp[THMB_NP], float dp_max, bool l2,
                      mat39_t *X, float u[THMB_NJ])
{
    /* CPPCHECK-DEVIATION(ctuuninitvar): the caller's Y is written in full by thmb_model_gen_regressor() (generated
     * straight-line code, every entry assigned); the cross-TU check does not follow that store */
    /* cppcheck-suppress ctuuninitvar */
    const float(*const Y)[THMB_NP] = Yw->a;
    float acc[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    if (X != NULL) {
        for (int i = 0; i < THMB_NJ; i++) {
            const float m0 = Minv->a[i][0];
            const float m1 = Minv->a[i][1];
            const float m2 = Minv->a[i][2];
            for (int j = 0; j < THMB_NP; j++) {
                const float x = ((m0 * Y[0][j]) + (m1 * Y[1][j])) + (m2 * Y[2][j]);
                X->a[i][j] = x;
                if (l2) {
                    acc[i] += x * x;
                } else {
                    acc[i] += fabsf(x) * dp[j];
                }
            }
        }
    } else {
        rows_acc(Minv, Y, dp, l2, acc);
    }
    for (int i = 0; i < THMB_NJ; i++) {
        u[i] = (l2 ? (sqrtf(acc[i]) * dp_max) : (acc[i] * BND_UP));
    }
    /* u >= 0 (or NaN): the sum is finite exactly when all three are (or it overflows: then refused too) */
    return fin((u[0] + u[1]) + u[2]);
}

/*
 * X = M^(q)^-1 Y(q, qd, a) and M^-1 for p_est; u per mode. Inputs must be finite and within the model's ranges
 * (the caller checks). Cost: 2 sin/cos kernels, 70 + 26 FLOP model, LDL^T and M^-1 (thmb_ldlt3_inverse(): 46 FLOP,
 * 3 div), then forcing_u (BOX: X fused, 135 + 81 FLOP; 99 + 81 with X NULL, the structural zeros skipped). X may be
 * NULL.
 */
static THMB_INLINE thmb_status_t eval_model(const float p_est[THMB_NP], const float dp[THMB_NP], float dp_max, uint8_t mode,
                                const float q[THMB_NJ], const float qd[THMB_NJ], const float a[THMB_NJ], mat39_t *X,
                                mat3_t *Minv, float u[THMB_NJ])
{
    thmb_trig_t t;
    thmb_status_t st = thmb_model_trig(q, &t);
    if (st != THMB_OK) {
        return st;
    }
    mat39_t Y;
    mat3_t M;
    thmb_model_gen_regressor(&t, qd, a, Y.a);
    thmb_model_gen_inertia(&t, p_est, M.a);
    const mat3_t *const Mc = &M;
    st = thmb_ldlt3_inverse(Mc->a, Minv->a);
    if (st == THMB_OK) {
        const bool ok = forcing_u(Minv, &Y, dp, dp_max, mode == (uint8_t)THMB_BOUND_PAPER_L2, X, u);
        st = ok ? THMB_OK : THMB_ERR_NONFINITE;
    }
    return st;
}

/* Argument checks of thmb_forcing_bound(); the largest half-width in *dp_max. */
static thmb_status_t forcing_args(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                  const float qdd[THMB_NJ], float *dp_max)
{
    if (!(all_finite(q, THMB_NJ) && all_finite(qd, THMB_NJ) && all_finite(qdd, THMB_NJ) &&
          all_finite(cfg->p_est, THMB_NP) && all_finite(cfg->dp, THMB_NP))) {
        return THMB_ERR_NONFINITE;
    }
    thmb_status_t st = THMB_OK;
    float dpm = 0.0f;
    for (int j = 0; j < THMB_NP; j++) {
        dpm = maxf(dpm, cfg->dp[j]);
        if ((cfg->dp[j] < 0.0f) || (fabsf(cfg->p_est[j]) > THMB_MODEL_P_MAX) || (cfg->dp[j] > THMB_MODEL_P_MAX)) {
            st = THMB_ERR_RANGE;
        }
    }
    for (int i = 0; i < THMB_NJ; i++) {
        if ((fabsf(q[i]) > THMB_MODEL_Q_MAX) || (fabsf(qd[i]) > THMB_MODEL_QD_MAX) ||
            (fabsf(qdd[i]) > THMB_MODEL_QDD_MAX)) {
            st = THMB_ERR_RANGE;
        }
    }
    *dp_max = dpm;
    return st;
}

thmb_status_t thmb_forcing_bound(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                 const float qdd[THMB_NJ], float X[THMB_NJ][THMB_NP], float u[THMB_NJ])
{
    if ((cfg == NULL) || (q == NULL) || (qd == NULL) || (qdd == NULL) || (u == NULL)) {
        return THMB_ERR_NULL;
    }
    mat39_t Xl;
    float dpm = 0.0f;
    thmb_status_t st = forcing_args(cfg, q, qd, qdd, &dpm);
    if (st == THMB_OK) {
        mat3_t Minv;
        st = eval_model(cfg->p_est, cfg->dp, dpm, cfg->mode, q, qd, qdd, &Xl, &Minv, u);
    }
    for (int i = 0; i < THMB_NJ; i++) {
        if (st != THMB_OK) {
            u[i] = 0.0f;
        }
        for (int j = 0; j < THMB_NP; j++) {
            if (X != NULL) {
                X[i][j] = (st == THMB_OK) ? Xl.a[i][j] : 0.0f;
            }
        }
    }
    return st;
}
/* ---- step: model bounds ------------------------------------------------------------------------------------------ */

/*
 * Bound on |d qdd/dt| inside the coming step, per joint (docs/method.md, "jerk"). With the torque held,
 * M(q) dqdd/dt = -(dM/dt) qdd - dN/dt + d tau_u/dt; the model part is bounded with the Fourier derivative
 * constants over the state box the step can reach, assuming |qdd(t)| <= A_k = 1.02 |qdd(t_k+)|max + 0.1 on the
 * step; the assumption is then checked (a0_k + J_k dt < A_k), which makes it hold on the whole step by continuity.
 * Returns false when the check fails (the model then falls back). About 90 FLOP.
 */
static THMB_INLINE bool jerk_bounds(const thmb_t *mon, const float v[THMB_NJ], const float F[THMB_NJ], const mat3_t *Minv,
                        float Jb[THMB_NJ])
{
    const thmb_config_t *cfg = &mon->cfg;
    const float dt = mon->k.dt;
    float A[THMB_NJ];
    float a0[THMB_NJ];
    float amax = 0.0f;
    float bmax = 0.0f;
    float w23 = 0.0f;
    THMB_UNROLL3
    for (int k = 0; k < THMB_NJ; k++) {
        const thmb_joint_state_t *js = &mon->j[k];
        a0[k] = fabsf(v[k]) + F[k];
        A[k] = (1.02f * a0[k]) + 0.1f;
        /* |qd| over the step: |qd(t_k)| <= |qd_c| + |qd_c - qd_v| + qd_unc, plus dt A */
        const float b = ((fabsf(js->qd_c) + fabsf(js->qd_c - js->qd_v)) + js->qd_unc) + (dt * A[k]);
        bmax = maxf(bmax, b);
        w23 = (k > 0) ? maxf(w23, b) : w23;
        amax = maxf(amax, A[k]);
    }
    float R[THMB_NJ];
    THMB_UNROLL3
    for (int l = 0; l < THMB_NJ; l++) {
        const thmb_sens_t *s = &mon->sens[l];
        const float ma = ((s->dm[0] * A[0]) + (s->dm[1] * A[1])) + (s->dm[2] * A[2]);
        R[l] = (w23 * ((ma + s->dg) + (s->dgam * bmax * bmax))) + (2.0f * s->sgam * bmax * amax);
    }
    /* true M^-1 = (I + E)^-1 M^-1(q_v): |x_i| <= w_i + eps/(1-eps) max w */
    float w[THMB_NJ];
    float wmax = 0.0f;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        w[i] = ((fabsf(Minv->a[i][0]) * R[0]) + (fabsf(Minv->a[i][1]) * R[1])) + (fabsf(Minv->a[i][2]) * R[2]);
        wmax = maxf(wmax, w[i]);
    }
    bool ok = true;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        Jb[i] = ((w[i] + (mon->eps_amp * wmax)) * BND_UP) + cfg->jerk_bound[i];
        /* false for a NaN or infinite Jb too (A is finite: F and v are) */
        ok = ok && ((a0[i] + (Jb[i] * dt)) < A[i]) && (A[i] <= mon->a_guess);
    }
    return ok;
}

/* Torque-level bounds of each row: sensor-induced torque error (section 4.3) plus unmodelled torque (4.4). */
static THMB_INLINE void torque_bounds(thmb_t *mon, const float v[THMB_NJ], const float epsv[THMB_NJ], float tl[THMB_NJ],
                          float *qu23)
{
    const thmb_config_t *cfg = &mon->cfg;
    const float dt = mon->k.dt;
    float vmax = 0.0f;
    float dq23 = 0.0f;
    float bmax = 0.0f;
    float dvmax = 0.0f;
    float epsv_max = 0.0f;
    float qu = 0.0f;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        vmax = maxf(vmax, fabsf(v[i]));
    }
    /* a priori bound of |qdd| inside the step (checked in jerk_bounds) */
    mon->a_guess = (1.05f * (vmax + mon->f_prev_max)) + 0.2f;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        const float dqc = fabsf(js->q_c - js->q_v) + js->q_unc;
        const float dvc = fabsf(js->qd_c - js->qd_v) + js->qd_unc;
        if (i > 0) {
            dq23 = maxf(dq23, dqc);
            qu = maxf(qu, (js->q_unc + (dt * (fabsf(js->qd_v) + js->qd_unc))) + (dt * dt * mon->a_guess));
        }
        bmax = maxf(bmax, fabsf(js->qd_c) + dvc);
        dvmax = maxf(dvmax, dvc);
        epsv_max = maxf(epsv_max, epsv[i]);
    }
    const float bs = bmax + (dt * mon->a_guess);
    THMB_UNROLL3
    for (int l = 0; l < THMB_NJ; l++) {
        const thmb_sens_t *s = &mon->sens[l];
        const float mv = ((s->dm[0] * (fabsf(v[0]) + epsv[0])) + (s->dm[1] * (fabsf(v[1]) + epsv[1]))) +
                         (s->dm[2] * (fabsf(v[2]) + epsv[2]));
        const float ts = ((dq23 * ((mv + s->dg) + (s->dgam * bmax * bmax))) + (2.0f * s->sgam * dvmax * bmax)) +
                         (s->sdm_row * epsv_max);
        tl[l] = ((ts + cfg->tau_margin[l]) + (cfg->tau_margin_acc[l] * mon->a_guess)) +
                (cfg->tau_margin_vel2[l] * bs * bs);
    }
    *qu23 = qu;
}

/* F_i = z_i + eps/(1-eps) max z + eps_v,i (section 4.5); false when eps >= EPS_MAX. */
static THMB_INLINE bool forcing_bounds(thmb_t *mon, const mat3_t *Minv, const float u[THMB_NJ],
                           const float tl[THMB_NJ], float qu23, const float epsv[THMB_NJ], float F[THMB_NJ])
{
    float zmax = 0.0f;
    float eps = 0.0f;
    float z[THMB_NJ];
    float er[THMB_NJ]; /* the same for every row i: computed once */
    THMB_UNROLL3
    for (int l = 0; l < THMB_NJ; l++) {
        er[l] = mon->sens[l].sdm_row + (qu23 * mon->sens[l].dm_row);
    }
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        float w = 0.0f;
        float e = 0.0f;
        THMB_UNROLL3
        for (int l = 0; l < THMB_NJ; l++) {
            const float a = fabsf(Minv->a[i][l]);
            w += a * tl[l];
            e += a * er[l];
        }
        z[i] = u[i] + w;
        zmax = maxf(zmax, z[i]);
        eps = maxf(eps, e);
    }
    eps = (eps * BND_UP) + 1.0e-5f;
    if (!(eps < EPS_MAX)) {
        return false;
    }
    const float amp = eps / (1.0f - eps);
    mon->eps_amp = amp;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        F[i] = ((z[i] + (amp * zmax)) + epsv[i]) * BND_UP;
    }
    /* F >= 0 (or NaN): one check for the three */
    return fin((F[0] + F[1]) + F[2]);
}

/* Commanded accelerations of the coming step and their uncertainty eps_v (float rounding, controller values);
 * false when one is beyond the model's range. */
static THMB_INLINE bool step_command(const thmb_t *mon, const thmb_input_t *in, float v[THMB_NJ], float epsv[THMB_NJ])
{
    const thmb_config_t *cfg = &mon->cfg;
    bool ok = true;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        v[i] = (in->qdd_des[i] + (cfg->kd[i] * (in->qd_des[i] - js->qd_c))) + (cfg->kp[i] * (in->q_des[i] - js->q_c));
        epsv[i] = (RND * ((fabsf(in->qdd_des[i]) + (cfg->kd[i] * (fabsf(in->qd_des[i]) + fabsf(js->qd_c)))) +
                          (cfg->kp[i] * (fabsf(in->q_des[i]) + fabsf(js->q_c))))) +
                  ((cfg->kp[i] * js->cq_unc) + (cfg->kd[i] * js->cv_unc));
        ok = ok && (fabsf(v[i]) <= THMB_MODEL_QDD_MAX); /* also false for NaN */
    }
    return ok;
}

/* The model at the validated state and all bounds of the coming step for the commanded accelerations v (within
 * epsv of the controller's); ok: v is in range. */
static THMB_INLINE bool step_bounds(thmb_t *mon, const float v[THMB_NJ], const float epsv[THMB_NJ], bool ok_in, float u[THMB_NJ],
                        float F[THMB_NJ], float Jb[THMB_NJ])
{
    const thmb_config_t *cfg = &mon->cfg;
    float q_v[THMB_NJ];
    float qd_v[THMB_NJ];
    bool ok = ok_in;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        q_v[i] = js->q_v;
        qd_v[i] = js->qd_v;
        u[i] = 0.0f;
        F[i] = F_FALLBACK;
        Jb[i] = J_FALLBACK;
    }
    mat3_t Minv;
    ok = ok && (eval_model(cfg->p_est, cfg->dp, mon->dp_max, cfg->mode, q_v, qd_v, v, NULL, &Minv, u) == THMB_OK);
    if (ok) {
        float tl[THMB_NJ];
        float qu23 = 0.0f;
        torque_bounds(mon, v, epsv, tl, &qu23);
        ok = forcing_bounds(mon, &Minv, u, tl, qu23, epsv, F);
        ok = ok && jerk_bounds(mon, v, F, &Minv, Jb);
    }
    if (!ok) {
        for (int i = 0; i < THMB_NJ; i++) {
            u[i] = 0.0f;
            F[i] = F_FALLBACK;
            Jb[i] = J_FALLBACK;
        }
    }
    mon->f_prev_max = ok ? maxf(maxf(F[0], F[1]), F[2]) : 0.0f;
    return ok;
}

/* step_bounds() out of line, for a retried bootstrap and the hypotheses' views (rare). */
static THMB_NOINLINE bool step_bounds_cold(thmb_t *mon, const float v[THMB_NJ], const float epsv[THMB_NJ], bool ok_in,
                                           float u[THMB_NJ], float F[THMB_NJ], float Jb[THMB_NJ])
{
    return step_bounds(mon, v, epsv, ok_in, u, F, Jb);
}

/*
 * thmb_init.c - thmb_config_default() and thmb_init(): the defaults (docs/method.md section 15), the checks of every
 * configuration field in struct order, and building the instance (step constants, model constants, envelope).
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- defaults ---------------------------------------------------------------------------------------------- */

void thmb_config_default(thmb_config_t *cfg)
{
    if (cfg == NULL) {
        return;
    }
    cfg->dt_s = 1.0e-3f;
    for (int i = 0; i < THMB_NJ; i++) {
        cfg->kp[i] = 400.0f;
        cfg->kd[i] = 40.0f;
        cfg->enc_res_rad[i] = 1.0e-4f;
        cfg->tach_noise[i] = 5.0e-4f;
        cfg->tau_margin[i] = 0.02f;
        cfg->jerk_bound[i] = 10.0f;
        cfg->q_limit[i] = THMB_TWO_PI;
        cfg->qd_limit[i] = 10.0f;
        cfg->qdd_limit[i] = 200.0f;
        cfg->fixed_pos[i] = 2.0e-4f;
        cfg->fixed_vel[i] = 2.0e-3f;
    }
    /* dropped products of inertia: |dtau_i| <= a_i max|qdd| + b_i max|qd|^2 (docs/model.md section 5), x 1.25 */
    cfg->tau_margin_acc[0] = 0.025f;
    cfg->tau_margin_acc[1] = 0.010f;
    cfg->tau_margin_acc[2] = 0.006f;
    cfg->tau_margin_vel2[0] = 0.045f;
    cfg->tau_margin_vel2[1] = 0.010f;
    cfg->tau_margin_vel2[2] = 0.002f;
    for (int j = 0; j < THMB_NP; j++) {
        cfg->p_est[j] = thmb_model_p_akb[j];
        cfg->dp[j] = 0.003f;
    }
    cfg->budget_cycles = 0U;
    cfg->window_steps = 200U;
    cfg->mode = (uint8_t)THMB_BOUND_BOX;
    cfg->persist_k = 1U;
    cfg->persist_n = 1U;
    cfg->substitution = true;
    for (int i = 0; i < THMB_NJ; i++) {
        cfg->qdd_max[i] = 200.0f;
    }
    cfg->gap_max = 25U;
    cfg->pending_max = 3000U;
    cfg->curv_steps = 250U;
}
/* ---- configuration check --------------------------------------------------------------------------------------- */

static thmb_status_t check_vec_cfg(const float *v, int n, float lo, bool lo_open, float hi, thmb_status_t bad)
{
    if (!all_finite(v, n)) {
        return THMB_ERR_CFG_NONFINITE;
    }
    for (int i = 0; i < n; i++) {
        const bool lo_ok = lo_open ? (v[i] > lo) : (v[i] >= lo);
        if (!lo_ok || (v[i] > hi)) {
            return bad;
        }
    }
    return THMB_OK;
}
/* ---- init ------------------------------------------------------------------------------------------------------ */

/* dt_s, kp, kd and the envelope design (the stability of the sampled loop), in struct order. */
static thmb_status_t init_dynamics(const thmb_config_t *cfg, thmb_env_const_t env[THMB_NJ])
{
    if (!fin(cfg->dt_s)) {
        return THMB_ERR_CFG_NONFINITE;
    }
    if (!((cfg->dt_s >= THMB_DT_MIN_S) && (cfg->dt_s <= THMB_DT_MAX_S))) {
        return THMB_ERR_CFG_DT;
    }
    thmb_status_t st = check_vec_cfg(cfg->kp, THMB_NJ, 0.0f, true, CFG_GAIN_MAX, THMB_ERR_CFG_GAIN);
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->kd, THMB_NJ, 0.0f, true, CFG_GAIN_MAX, THMB_ERR_CFG_GAIN);
    }
    for (int i = 0; (i < THMB_NJ) && (st == THMB_OK); i++) {
        st = envelope_design(cfg->dt_s, cfg->kp[i], cfg->kd[i], &env[i]);
    }
    return st;
}

/* p_est (finite, in range, M^ provably SPD), dp (finite, >= 0, box narrow enough); the model constants. */
static thmb_status_t init_model(const thmb_config_t *cfg, model_acc_t *acc, float sdm_row[THMB_NJ],
                                float *lambda_lo)
{
    if (!all_finite(cfg->p_est, THMB_NP)) {
        return THMB_ERR_CFG_NONFINITE;
    }
    for (int j = 0; j < THMB_NP; j++) {
        if (fabsf(cfg->p_est[j]) > THMB_MODEL_P_MAX) {
            return THMB_ERR_CFG_PARAM_EST;
        }
    }
    thmb_status_t st = model_constants_est(cfg, acc, lambda_lo);
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->dp, THMB_NP, 0.0f, false, THMB_MODEL_P_MAX, THMB_ERR_CFG_PARAM_RANGE);
    }
    if (st == THMB_OK) {
        const float eps_max = model_constants_box(cfg, acc, sdm_row, *lambda_lo);
        if (!(eps_max < EPS_MAX)) {
            st = THMB_ERR_CFG_PARAM_RANGE;
        }
    }
    return st;
}

/* The remaining fields, in struct order. */
static thmb_status_t init_rest(const thmb_config_t *cfg)
{
    const float *const v[11] = {cfg->enc_res_rad, cfg->tach_noise, cfg->tau_margin,     cfg->jerk_bound,
                                cfg->q_limit,     cfg->qd_limit,   cfg->qdd_limit,      cfg->fixed_pos,
                                cfg->fixed_vel,   cfg->tau_margin_acc, cfg->tau_margin_vel2};
    static const float hi[11] = {CFG_ENC_RES_MAX, CFG_TACH_MAX,     CFG_TAU_MAX,   CFG_JERK_MAX,
                                 CFG_Q_LIMIT_MAX, CFG_QD_LIMIT_MAX, CFG_QDD_LIMIT_MAX, CFG_FIXED_MAX,
                                 CFG_FIXED_MAX,   CFG_TAU_MAX,      CFG_TAU_MAX};
    static const bool lo_open[11] = {false, false, false, false, true, true, true, true, true, false, false};
    static const thmb_status_t bad[11] = {THMB_ERR_CFG_SENSOR, THMB_ERR_CFG_SENSOR, THMB_ERR_CFG_MARGIN,
                                          THMB_ERR_CFG_MARGIN, THMB_ERR_CFG_LIMITS, THMB_ERR_CFG_LIMITS,
                                          THMB_ERR_CFG_LIMITS, THMB_ERR_CFG_FIXED,  THMB_ERR_CFG_FIXED,
                                          THMB_ERR_CFG_MARGIN, THMB_ERR_CFG_MARGIN};
    thmb_status_t st = THMB_OK;
    for (int n = 0; (n < 11) && (st == THMB_OK); n++) {
        st = check_vec_cfg(v[n], THMB_NJ, 0.0f, lo_open[n], hi[n], bad[n]);
    }
    if (st != THMB_OK) {
        return st;
    }
    if ((cfg->window_steps < THMB_WINDOW_MIN) || (cfg->window_steps > THMB_WINDOW_MAX)) {
        return THMB_ERR_CFG_WINDOW;
    }
    if (cfg->mode > (uint8_t)THMB_BOUND_FIXED) {
        return THMB_ERR_CFG_MODE;
    }
    if ((cfg->persist_k < 1U) || (cfg->persist_k > cfg->persist_n) || (cfg->persist_n > THMB_PERSIST_MAX)) {
        return THMB_ERR_CFG_PERSIST;
    }
    /* fault tolerance across gaps and undecided faults (docs/method.md, "gaps", section 17) */
    st = check_vec_cfg(cfg->qdd_max, THMB_NJ, 0.0f, true, CFG_QDD_LIMIT_MAX, THMB_ERR_CFG_LIMITS);
    if (st != THMB_OK) {
        return st;
    }
    if ((cfg->gap_max > THMB_GAP_MAX) || (cfg->pending_max < 1U) || (cfg->curv_steps < THMB_WINDOW_MIN) ||
        (cfg->curv_steps > THMB_CURV_MAX)) {
        return THMB_ERR_CFG_WINDOW;
    }
    return THMB_OK;
}

/* All valid: build the instance. */
static void init_build(thmb_t *mon, const thmb_config_t *cfg, const model_acc_t *acc, const float sdm_row[THMB_NJ],
                       float lambda_lo)
{
    mon->cfg = *cfg;
    mon->cfg.substitution = cfg->substitution ? true : false;
    for (int l = 0; l < THMB_NJ; l++) {
        thmb_sens_t *s = &mon->sens[l];
        s->dm_row = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            s->dm[k] = acc->dm[l][k];
            s->dm_row += acc->dm[l][k];
        }
        s->dg = acc->dg[l];
        s->dgam = acc->dgam[l];
        s->sgam = acc->sgam[l];
        s->sdm_row = sdm_row[l];
    }
    float dpm = 0.0f;
    for (int j = 0; j < THMB_NP; j++) {
        dpm = maxf(dpm, cfg->dp[j]);
    }
    mon->dp_max = dpm;
    thmb_step_const_t *k = &mon->k;
    const float dt = cfg->dt_s;
    k->dt = dt;
    k->inv_dt = 1.0f / dt;
    k->dt_h = 0.5f * dt;
    k->dt2_h = 0.5f * dt * dt;
    k->dt3_6 = dt * k->dt2_h * (1.0f / 3.0f);
    k->dt3_12 = dt * k->dt2_h * (1.0f / 6.0f);
    k->dt2_3 = dt * dt * (1.0f / 3.0f);
    for (int i = 0; i < THMB_NJ; i++) {
        k->eq[i] = 0.5f * cfg->enc_res_rad[i];
        k->eq_dt[i] = cfg->enc_res_rad[i] * k->inv_dt;
        k->big_q[i] = 2.0f * cfg->q_limit[i]; /* the "unknown" uncertainties */
        k->big_v[i] = 2.0f * cfg->qd_limit[i];
    }
    mon->lambda_lo = lambda_lo;
    uint32_t mask = 0U;
    for (uint32_t b = 0U; b < (uint32_t)cfg->persist_n; b++) {
        mask = (mask << 1U) | 1U;
    }
    mon->pmask = mask;
    const thmb_diag_t zd = {0U, {0U, 0U, 0U, 0U, 0U}, 0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U};
    mon->diag = zd;
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        *js = (thmb_joint_state_t){0};
        js->isolation = (uint8_t)THMB_ISO_NONE;
        js->q_unc = k->big_q[i];
        js->qd_unc = k->big_v[i];
    }
    mon->eps_amp = 0.0f;
    mon->a_guess = 0.0f;
    mon->f_prev_max = 0.0f;
    mon->last_cycle = 0U;
    mon->have_cycle = false;
    mon->state_cycle = 0U;
}

thmb_status_t thmb_init(thmb_t *mon, const thmb_config_t *cfg)
{
    if ((mon == NULL) || (cfg == NULL)) {
        if (mon != NULL) {
            mon->magic = 0U;
        }
        return THMB_ERR_NULL;
    }
    mon->magic = 0U;
    /* struct order: dt_s, kp, kd (+ stability), p_est, dp, enc_res_rad, tach_noise, tau_margin, jerk_bound,
     * q_limit, qd_limit, qdd_limit, fixed_pos, fixed_vel, tau_margin_acc, tau_margin_vel2, budget_cycles,
     * window_steps, mode, persist_k/n, substitution, qdd_max, gap_max, pending_max, curv_steps */
    model_acc_t acc;
    float sdm_row[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    float lambda_lo = 0.0f;
    thmb_status_t st = init_dynamics(cfg, mon->env);
    if (st == THMB_OK) {
        st = init_model(cfg, &acc, sdm_row, &lambda_lo);
    }
    if (st == THMB_OK) {
        st = init_rest(cfg);
    }
    if (st == THMB_OK) {
        init_build(mon, cfg, &acc, sdm_row, lambda_lo);
        mon->magic = THMB_MAGIC;
    }
    return st;
}

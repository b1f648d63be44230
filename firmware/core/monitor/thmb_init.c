/*
 * thmb_init.c - thmb_config_default() and thmb_config_set_uncertainty(), thmb_init() / thmb_init_report(): the
 * defaults (docs/method.md section 15), the checks of every configuration field in struct order and of the parameter
 * box as a whole, building the instance (step constants, boxes, envelope); thmb_update_box() / thmb_update_payload().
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
    /* dropped parameters as unmodelled torque: |dtau_i| <= a_i max|qdd| + b_i max|qd|^2 (generated from the robot's
     * description; PUMA-3: its dropped products of inertia, docs/model.md section 5, x 1.25) */
    for (int i = 0; i < THMB_NJ; i++) {
        cfg->tau_margin_acc[i] = thmb_model_gen_tau_margin_acc[i];
        cfg->tau_margin_vel2[i] = thmb_model_gen_tau_margin_vel2[i];
    }
    /* the robot's default box (robot.toml [uncertainty]; PUMA-3: the paper's +-0.003) */
    for (int j = 0; j < THMB_NP; j++) {
        cfg->p_est[j] = thmb_model_p_nom[j];
        cfg->dp[j] = thmb_model_gen_dp_default[j];
        cfg->dp_rel[j] = thmb_model_gen_dp_rel_default[j];
    }
    cfg->payload_min_kg = 0.0f;
    cfg->payload_max_kg = 0.0f;
    for (int m = 0; m < 3; m++) {
        cfg->payload_point[m] = thmb_model_gen_payload_point[m];
        cfg->payload_com[m] = 0.0f;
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

void thmb_config_set_uncertainty(thmb_config_t *cfg, float rel, float payload_max_kg)
{
    if (cfg == NULL) {
        return;
    }
    for (int j = 0; j < THMB_NP; j++) {
        cfg->dp[j] = 0.0f;
        cfg->dp_rel[j] = rel;
    }
    cfg->payload_min_kg = 0.0f;
    cfg->payload_max_kg = payload_max_kg;
    for (int m = 0; m < 3; m++) {
        cfg->payload_point[m] = thmb_model_gen_payload_point[m];
        cfg->payload_com[m] = 0.0f;
    }
}

/* ---- refusal reports -------------------------------------------------------------------------------------------- */

static void rep_clear(thmb_cfg_report_t *rep)
{
    if (rep != NULL) {
        rep->key = "";
        rep->value = 0.0f;
        rep->limit = 0.0f;
        for (int i = 0; i < THMB_NJ; i++) {
            rep->q[i] = 0.0f;
        }
        rep->status = (int32_t)THMB_OK;
        rep->index = -1;
        rep->joint = -1;
        rep->param = -1;
        rep->reason = (uint8_t)THMB_WHY_NONE;
    }
}

/* Records a refusal (the first one only) and returns its status. */
static thmb_status_t rep_fail(thmb_cfg_report_t *rep, thmb_status_t st, thmb_why_t why, const char *key, int index,
                              float value, float limit)
{
    if ((rep != NULL) && (rep->status == (int32_t)THMB_OK)) {
        rep->status = (int32_t)st;
        rep->reason = (uint8_t)why;
        rep->key = key;
        rep->index = (int16_t)index;
        rep->value = value;
        rep->limit = limit;
    }
    return st;
}

/* ---- configuration check --------------------------------------------------------------------------------------- */

/* v[0..n-1] finite and in [lo, hi] ((lo, hi] with lo_open); else the code `bad` with key, index, value, limit. */
static thmb_status_t check_vec_cfg(const float *v, int n, float lo, bool lo_open, float hi, thmb_status_t bad,
                                   const char *key, thmb_cfg_report_t *rep)
{
    for (int i = 0; i < n; i++) {
        if (!fin(v[i])) {
            return rep_fail(rep, THMB_ERR_CFG_NONFINITE, THMB_WHY_VALUE, key, (n > 1) ? i : -1, v[i], 0.0f);
        }
    }
    for (int i = 0; i < n; i++) {
        const bool lo_ok = lo_open ? (v[i] > lo) : (v[i] >= lo);
        if (!lo_ok || (v[i] > hi)) {
            return rep_fail(rep, bad, THMB_WHY_VALUE, key, (n > 1) ? i : -1, v[i], lo_ok ? hi : lo);
        }
    }
    return THMB_OK;
}

/* ---- init ------------------------------------------------------------------------------------------------------ */

/* dt_s, kp, kd and the envelope design (the stability of the sampled loop), in struct order. */
static thmb_status_t init_dynamics(const thmb_config_t *cfg, thmb_env_const_t env[THMB_NJ], thmb_cfg_report_t *rep)
{
    thmb_status_t st = check_vec_cfg(&cfg->dt_s, 1, THMB_DT_MIN_S, false, THMB_DT_MAX_S, THMB_ERR_CFG_DT, "dt_s", rep);
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->kp, THMB_NJ, 0.0f, true, CFG_GAIN_MAX, THMB_ERR_CFG_GAIN, "kp", rep);
    }
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->kd, THMB_NJ, 0.0f, true, CFG_GAIN_MAX, THMB_ERR_CFG_GAIN, "kd", rep);
    }
    for (int i = 0; (i < THMB_NJ) && (st == THMB_OK); i++) {
        st = envelope_design(cfg->dt_s, cfg->kp[i], cfg->kd[i], &env[i]);
        if (st != THMB_OK) {
            (void)rep_fail(rep, st, THMB_WHY_OTHER, "kd", i, cfg->kd[i], 0.0f);
        }
    }
    return st;
}

/* p_est (finite, in range, M^ provably SPD) and dp (finite, >= 0, in range); the estimate's model constants. */
static thmb_status_t init_model(const thmb_config_t *cfg, est_const_t *e, thmb_cfg_report_t *rep)
{
    thmb_status_t st = check_vec_cfg(cfg->p_est, THMB_NP, -THMB_MODEL_P_MAX, false, THMB_MODEL_P_MAX,
                                     THMB_ERR_CFG_PARAM_EST, "p_est", rep);
    if (st == THMB_OK) {
        est_constants(cfg->p_est, e);
        /* the global proof where the robot's tables give one (THMB_MODEL_GEN_SPD_PROOF, e.g. the PUMA-3); for the others
         * (Gershgorin over all q cannot show a six-joint arm's M SPD) M^ is checked at the eps grid's states
         * (box_check_eps(): a state where M_f is not SPD refuses) and at every step (the LDL^T; a fallback) */
        const bool need = THMB_MODEL_GEN_SPD_PROOF != 0;
        if (need && (!(e->lambda_lo > 0.0f) || !fin(e->lambda_lo))) {
            st = rep_fail(rep, THMB_ERR_CFG_PARAM_EST, THMB_WHY_EST, "p_est", -1, e->lambda_lo, 0.0f);
            if (rep != NULL) {
                rep->joint = e->row;
            }
        }
    }
    if (st == THMB_OK) {
        st = check_vec_cfg(cfg->dp, THMB_NP, 0.0f, false, THMB_MODEL_P_MAX, THMB_ERR_CFG_PARAM_RANGE, "dp", rep);
    }
    return st;
}

/* The uncertainty fields after tau_margin_vel2, in struct order (values only; the box as a whole: init_box()). */
static thmb_status_t check_uncertainty(const float dp_rel[THMB_NP], float m_lo, float m_hi, const float point[3],
                                       const float com[3], thmb_cfg_report_t *rep)
{
    thmb_status_t st =
        check_vec_cfg(dp_rel, THMB_NP, 0.0f, false, THMB_DP_REL_MAX, THMB_ERR_CFG_PARAM_RANGE, "dp_rel", rep);
    if (st == THMB_OK) {
        st = check_vec_cfg(&m_lo, 1, 0.0f, false, THMB_PAYLOAD_MAX_KG, THMB_ERR_CFG_PAYLOAD, "payload_min_kg", rep);
    }
    if (st == THMB_OK) {
        /* payload_max_kg >= payload_min_kg */
        st = check_vec_cfg(&m_hi, 1, m_lo, false, THMB_PAYLOAD_MAX_KG, THMB_ERR_CFG_PAYLOAD, "payload_max_kg", rep);
    }
    if (st == THMB_OK) {
        st = check_vec_cfg(point, 3, -THMB_PAYLOAD_DIST_MAX, false, THMB_PAYLOAD_DIST_MAX, THMB_ERR_CFG_PAYLOAD,
                           "payload_point", rep);
    }
    if (st == THMB_OK) {
        st = check_vec_cfg(com, 3, 0.0f, false, THMB_PAYLOAD_DIST_MAX, THMB_ERR_CFG_PAYLOAD, "payload_com", rep);
    }
    return st;
}

/* The remaining fields, in struct order. */
static thmb_status_t init_rest(const thmb_config_t *cfg, thmb_cfg_report_t *rep)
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
    static const char *const key[11] = {"enc_res_rad", "tach_noise", "tau_margin", "jerk_bound",
                                        "q_limit",     "qd_limit",   "qdd_limit",  "fixed_pos",
                                        "fixed_vel",   "tau_margin_acc", "tau_margin_vel2"};
    thmb_status_t st = THMB_OK;
    for (int n = 0; (n < 11) && (st == THMB_OK); n++) {
        st = check_vec_cfg(v[n], THMB_NJ, 0.0f, lo_open[n], hi[n], bad[n], key[n], rep);
    }
    if (st == THMB_OK) {
        st = check_uncertainty(cfg->dp_rel, cfg->payload_min_kg, cfg->payload_max_kg, cfg->payload_point,
                               cfg->payload_com, rep);
    }
    if (st != THMB_OK) {
        return st;
    }
    if ((cfg->window_steps < THMB_WINDOW_MIN) || (cfg->window_steps > THMB_WINDOW_MAX)) {
        return rep_fail(rep, THMB_ERR_CFG_WINDOW, THMB_WHY_VALUE, "window_steps", -1, (float)cfg->window_steps,
                        (cfg->window_steps < THMB_WINDOW_MIN) ? (float)THMB_WINDOW_MIN : (float)THMB_WINDOW_MAX);
    }
    if (cfg->mode > (uint8_t)THMB_BOUND_FIXED) {
        return rep_fail(rep, THMB_ERR_CFG_MODE, THMB_WHY_VALUE, "mode", -1, (float)cfg->mode, (float)THMB_BOUND_FIXED);
    }
    if ((cfg->persist_k < 1U) || (cfg->persist_k > cfg->persist_n) || (cfg->persist_n > THMB_PERSIST_MAX)) {
        return rep_fail(rep, THMB_ERR_CFG_PERSIST, THMB_WHY_VALUE, "persist_k", -1, (float)cfg->persist_k,
                        (float)cfg->persist_n);
    }
    /* fault tolerance across gaps and undecided faults (docs/method.md, "gaps", section 17) */
    st = check_vec_cfg(cfg->qdd_max, THMB_NJ, 0.0f, true, CFG_QDD_LIMIT_MAX, THMB_ERR_CFG_LIMITS, "qdd_max", rep);
    if (st != THMB_OK) {
        return st;
    }
    if (cfg->gap_max > THMB_GAP_MAX) {
        return rep_fail(rep, THMB_ERR_CFG_WINDOW, THMB_WHY_VALUE, "gap_max", -1, (float)cfg->gap_max,
                        (float)THMB_GAP_MAX);
    }
    if (cfg->pending_max < 1U) {
        return rep_fail(rep, THMB_ERR_CFG_WINDOW, THMB_WHY_VALUE, "pending_max", -1, (float)cfg->pending_max, 1.0f);
    }
    if ((cfg->curv_steps < THMB_WINDOW_MIN) || (cfg->curv_steps > THMB_CURV_MAX)) {
        return rep_fail(rep, THMB_ERR_CFG_WINDOW, THMB_WHY_VALUE, "curv_steps", -1, (float)cfg->curv_steps,
                        (cfg->curv_steps < THMB_WINDOW_MIN) ? (float)THMB_WINDOW_MIN : (float)THMB_CURV_MAX);
    }
    return THMB_OK;
}

/*
 * The key a box refusal names for parameter j (j < THMB_NP: dp_rel or dp, whichever sets its arm half-width, or
 * payload_com when the centre-of-mass box dominates it; out-of-span: payload_com; THMB_NPX: the payload mass).
 */
static const char *box_key(const float dp[THMB_NP], const float dp_rel[THMB_NP], const float p_est[THMB_NP],
                           const thmb_box_t *bx, int j)
{
    const char *key = "payload_max_kg";
    if ((j >= 0) && (j < THMB_NP)) {
        if ((bx->w[j] - bx->w_arm[j]) > bx->w_arm[j]) {
            key = "payload_com";
        } else {
            key = ((dp_rel[j] * fabsf(p_est[j])) > dp[j]) ? "dp_rel" : "dp";
        }
    } else if ((j >= THMB_NP) && (j < THMB_NPX)) {
        key = "payload_com";
    } else {
        key = "payload_max_kg";
    }
    return key;
}

/* Refuses box bx when eps reaches THMB_EPS_MAX at a state of an n x n grid over the joint range (THMB_WHY_EPS). */
static thmb_status_t box_check_eps(const thmb_box_t *bx, const float pay_b[THMB_NPX], const thmb_config_t *cfg,
                                   const float dp[THMB_NP], const float dp_rel[THMB_NP], int n, thmb_cfg_report_t *rep)
{
    float eps = 0.0f;
    int8_t joint = 0;
    float q[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        q[i] = 0.0f;
    }
    const bool spd = eps_grid(bx, pay_b, cfg->q_limit, n, &eps, &joint, q);
    thmb_status_t st = THMB_OK;
    if ((rep != NULL) && (rep->status == (int32_t)THMB_OK)) {
        /* accepted so far: the report carries the grid's largest eps and where (reason stays NONE) */
        rep->value = eps;
        rep->limit = THMB_EPS_MAX;
        rep->joint = joint;
        for (int i = 0; i < THMB_NJ; i++) {
            rep->q[i] = q[i];
        }
    }
    if (!spd || !(eps < THMB_EPS_MAX)) {
        int8_t j = -1;
        if (spd) {
            j = eps_blame(bx, pay_b, q, joint);
        }
        st = rep_fail(rep, THMB_ERR_CFG_PARAM_RANGE, THMB_WHY_EPS, box_key(dp, dp_rel, cfg->p_est, bx, j),
                      ((j >= 0) && (j < THMB_NPX)) ? j : -1, eps, THMB_EPS_MAX);
        if (rep != NULL) {
            rep->joint = joint;
            rep->param = j;
            for (int i = 0; i < THMB_NJ; i++) {
                rep->q[i] = q[i];
            }
        }
    }
    return st;
}

/* The box of the configuration and its eps grid (docs/method.md §4.5). */
static thmb_status_t init_box(const thmb_config_t *cfg, const est_const_t *e, thmb_box_t *bx, float pay_b[THMB_NPX],
                              float pay_dev[THMB_NPX], thmb_cfg_report_t *rep)
{
    float w_arm[THMB_NP];
    int8_t row = 0;
    arm_widths(cfg->p_est, cfg->dp, cfg->dp_rel, w_arm);
    payload_vectors(cfg->payload_point, cfg->payload_com, pay_b, pay_dev);
    box_build(e, cfg->p_est, w_arm, cfg->payload_min_kg, cfg->payload_max_kg, pay_b, pay_dev, bx, &row);
    return box_check_eps(bx, pay_b, cfg, cfg->dp, cfg->dp_rel, EPS_GRID, rep);
}

/* All valid: build the instance. */
static void init_build(thmb_t *mon, const thmb_config_t *cfg, const est_const_t *e, const thmb_box_t *bx,
                       const float pay_b[THMB_NPX], const float pay_dev[THMB_NPX])
{
    mon->cfg = *cfg;
    mon->cfg.substitution = cfg->substitution ? true : false;
    mon->box[0] = *bx;
    mon->box[1] = *bx;
#if THMB_MODEL_DMQ
    box_dmq(e, bx, pay_b, mon->box_dmq[0]);
    box_dmq(e, bx, pay_b, mon->box_dmq[1]);
#endif
    mon->box_cur = 0U;
    mon->box_hold = 0U;
    for (int j = 0; j < THMB_NPX; j++) {
        mon->pay_b[j] = pay_b[j];
        mon->pay_dev[j] = pay_dev[j];
    }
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
    mon->lambda_lo = e->lambda_lo;
    uint32_t mask = 0U;
    for (uint32_t b = 0U; b < (uint32_t)cfg->persist_n; b++) {
        mask = (mask << 1U) | 1U;
    }
    mon->pmask = mask;
    const thmb_diag_t zd = {0U, {0U, 0U, 0U, 0U, 0U}, 0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U, 0U};
    mon->diag = zd;
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        *js = (thmb_joint_state_t){0};
        js->isolation = (uint8_t)THMB_ISO_NONE;
        js->q_unc = k->big_q[i];
        js->qd_unc = k->big_v[i];
    }
    mon->a_guess = 0.0f;
    mon->f_prev_max = 0.0f;
#if THMB_HYP_VIEWS_ONE
    for (int i = 0; i < THMB_NJ; i++) {
        mon->f_views[i] = 0.0f;
        for (int r = 0; r < THMB_NJ; r++) {
            mon->j_views[i][r] = 0.0f;
        }
    }
#endif
    mon->last_cycle = 0U;
    mon->have_cycle = false;
    mon->state_cycle = 0U;
}

/* MISRA-DEVIATION(Rule 8.7): thmb_init_report() is public API (thmb.h): the Linux daemon, the harness and the unit
 * tests initialise through it to get the refusal's details; that the M4 image reaches it only through thmb_init()
 * does not make it private. */
/* cppcheck-suppress misra-c2012-8.7 */
thmb_status_t thmb_init_report(thmb_t *mon, const thmb_config_t *cfg, thmb_cfg_report_t *rep)
{
    rep_clear(rep);
    if ((mon == NULL) || (cfg == NULL)) {
        if (mon != NULL) {
            mon->magic = 0U;
        }
        return rep_fail(rep, THMB_ERR_NULL, THMB_WHY_OTHER, "", -1, 0.0f, 0.0f);
    }
    mon->magic = 0U;
    /* struct order: dt_s, kp, kd (+ stability), p_est, dp, enc_res_rad, tach_noise, tau_margin, jerk_bound,
     * q_limit, qd_limit, qdd_limit, fixed_pos, fixed_vel, tau_margin_acc, tau_margin_vel2, dp_rel, payload_min_kg,
     * payload_max_kg, payload_point, payload_com, budget_cycles, window_steps, mode, persist_k/n, substitution,
     * qdd_max, gap_max, pending_max, curv_steps; then the box */
    est_const_t e;
    thmb_box_t bx;
    float pay_b[THMB_NPX];
    float pay_dev[THMB_NPX];
    thmb_status_t st = init_dynamics(cfg, mon->env, rep);
    if (st == THMB_OK) {
        st = init_model(cfg, &e, rep);
    }
    if (st == THMB_OK) {
        st = init_rest(cfg, rep);
    }
    if (st == THMB_OK) {
        st = init_box(cfg, &e, &bx, pay_b, pay_dev, rep);
    }
    if (st == THMB_OK) {
        init_build(mon, cfg, &e, &bx, pay_b, pay_dev);
        mon->magic = THMB_MAGIC;
    }
    return st;
}

thmb_status_t thmb_init(thmb_t *mon, const thmb_config_t *cfg)
{
    return thmb_init_report(mon, cfg, NULL);
}

/* ---- box changes while running (docs/method.md §4.8) ------------------------------------------------------------ */

thmb_status_t thmb_update_box(thmb_t *mon, const thmb_box_spec_t *spec, uint16_t hold_steps, thmb_cfg_report_t *rep)
{
    rep_clear(rep);
    if ((mon == NULL) || (spec == NULL)) {
        return rep_fail(rep, THMB_ERR_NULL, THMB_WHY_OTHER, "", -1, 0.0f, 0.0f);
    }
    if (mon->magic != THMB_MAGIC) {
        return rep_fail(rep, THMB_ERR_NOT_INIT, THMB_WHY_OTHER, "", -1, 0.0f, 0.0f);
    }
    thmb_config_t *cfg = &mon->cfg;
    thmb_status_t st =
        check_vec_cfg(spec->dp, THMB_NP, 0.0f, false, THMB_MODEL_P_MAX, THMB_ERR_CFG_PARAM_RANGE, "dp", rep);
    if (st == THMB_OK) {
        st = check_uncertainty(spec->dp_rel, spec->payload_min_kg, spec->payload_max_kg, cfg->payload_point,
                               cfg->payload_com, rep);
    }
    est_const_t e;
    thmb_box_t nb;
    thmb_box_t ub;
    if (st == THMB_OK) {
        float w_arm[THMB_NP];
        int8_t row = 0;
        est_constants(cfg->p_est, &e);
        arm_widths(cfg->p_est, spec->dp, spec->dp_rel, w_arm);
        box_build(&e, cfg->p_est, w_arm, spec->payload_min_kg, spec->payload_max_kg, mon->pay_b, mon->pay_dev, &nb,
                  &row);
        /* the union with the box in use: the hull of both (half-widths and mass interval), checked on the coarse
         * grid (it holds the new box's parameters too) */
        const thmb_box_t *cur = &mon->box[mon->box_cur];
        for (int j = 0; j < THMB_NP; j++) {
            w_arm[j] = maxf(w_arm[j], cur->w_arm[j]);
        }
        box_build(&e, cfg->p_est, w_arm, minf(spec->payload_min_kg, cur->m_lo), maxf(spec->payload_max_kg, cur->m_hi),
                  mon->pay_b, mon->pay_dev, &ub, &row);
        st = box_check_eps(&ub, mon->pay_b, cfg, spec->dp, spec->dp_rel, EPS_GRID_UPDATE, rep);
    }
    if (st != THMB_OK) {
        return st;
    }
    if (hold_steps == 0U) {
        mon->box[mon->box_cur] = nb;
        mon->box_hold = 0U;
    } else {
        mon->box[mon->box_cur] = ub;
        mon->box[1U - mon->box_cur] = nb;
        mon->box_hold = hold_steps;
    }
#if THMB_MODEL_DMQ
    box_dmq(&e, &mon->box[mon->box_cur], mon->pay_b, mon->box_dmq[mon->box_cur]);
    box_dmq(&e, &mon->box[1U - mon->box_cur], mon->pay_b, mon->box_dmq[1U - mon->box_cur]);
#endif
    for (int j = 0; j < THMB_NP; j++) {
        cfg->dp[j] = spec->dp[j];
        cfg->dp_rel[j] = spec->dp_rel[j];
    }
    cfg->payload_min_kg = spec->payload_min_kg;
    cfg->payload_max_kg = spec->payload_max_kg;
    mon->diag.box_updates++;
    return THMB_OK;
}

thmb_status_t thmb_update_payload(thmb_t *mon, float m_lo, float m_hi, uint16_t hold_steps, thmb_cfg_report_t *rep)
{
    if ((mon == NULL) || (mon->magic != THMB_MAGIC)) {
        rep_clear(rep);
        return rep_fail(rep, (mon == NULL) ? THMB_ERR_NULL : THMB_ERR_NOT_INIT, THMB_WHY_OTHER, "", -1, 0.0f, 0.0f);
    }
    thmb_box_spec_t spec;
    for (int j = 0; j < THMB_NP; j++) {
        spec.dp[j] = mon->cfg.dp[j];
        spec.dp_rel[j] = mon->cfg.dp_rel[j];
    }
    spec.payload_min_kg = m_lo;
    spec.payload_max_kg = m_hi;
    return thmb_update_box(mon, &spec, hold_steps, rep);
}

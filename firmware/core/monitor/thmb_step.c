/*
 * thmb_step.c - thmb_step(): argument, cycle and desired-sample checks, then per joint the sample classification, the
 * tests, isolation and the validated state, then once the model bounds of the coming step, then per joint the
 * stored bounds and the outputs; and thmb_note_cost(), thmb_reset(), thmb_get_diag().
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

static uint8_t classify(bool valid, float x, float limit, bool isolated)
{
    uint8_t r = (uint8_t)THMB_SAMPLE_OK;
    if (!valid) {
        r = (uint8_t)THMB_SAMPLE_INVALID;
    } else if (!fin(x)) {
        r = (uint8_t)THMB_SAMPLE_NONFINITE;
    } else if (fabsf(x) > limit) {
        r = (uint8_t)THMB_SAMPLE_RANGE;
    } else if (isolated) {
        r = (uint8_t)THMB_SAMPLE_ISOLATED;
    } else {
        r = (uint8_t)THMB_SAMPLE_OK;
    }
    return r;
}

/* Restart all tests of a joint at the next sample (isolation is kept). */
static void joint_restart(thmb_joint_state_t *js)
{
    js->state_ok = false;
    js->have_prev = false;
    js->env_on = false;
    js->win_on = false;
    js->prev_enc = false;
    js->prev_tach = false;
    js->hist_enc = 0U;
    js->hist_tach = 0U;
    js->hist_joint = 0U;
}

/* ---- step ------------------------------------------------------------------------------------------------------ */

static void chan_zero(thmb_channel_out_t *ch)
{
    ch->residual = 0.0f;
    ch->lo = 0.0f;
    ch->hi = 0.0f;
    ch->ratio = 0.0f;
    ch->tests = 0U;
    ch->sample = (uint8_t)THMB_SAMPLE_OK;
    ch->checked = false;
    ch->fault = false;
}

/* All outputs zero (finite), for the refused steps. */
static void out_zero(thmb_output_t *out)
{
    out->cycle = 0U;
    out->flags = 0U;
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_out_t *jo = &out->joint[i];
        chan_zero(&jo->enc);
        chan_zero(&jo->tach);
        jo->q_valid = 0.0f;
        jo->qd_valid = 0.0f;
        jo->q_unc = 0.0f;
        jo->qd_unc = 0.0f;
        jo->u = 0.0f;
        jo->f_bound = 0.0f;
        jo->jerk = 0.0f;
        jo->isolation = (uint8_t)THMB_ISO_NONE;
    }
}

static void fill_held(const thmb_t *mon, const thmb_input_t *in, thmb_output_t *out)
{
    uint32_t flags = (uint32_t)THMB_FLAG_NOT_CHECKED;
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        thmb_joint_out_t *jo = &out->joint[i];
        jo->q_valid = finite_or0(js->q_v);
        jo->qd_valid = finite_or0(js->qd_v);
        jo->q_unc = finite_or0(js->q_unc);
        jo->qd_unc = finite_or0(js->qd_unc);
        jo->isolation = js->isolation;
        jo->enc.fault = enc_isolated(js->isolation);
        jo->tach.fault = tach_isolated(js->isolation);
        if (jo->enc.fault || jo->tach.fault) {
            flags |= (uint32_t)THMB_FLAG_FAULT_LATCHED;
        }
        if (in != NULL) {
            jo->enc.residual = finite_or0(in->q_des[i] - in->q_enc[i]);
            jo->tach.residual = finite_or0(in->qd_des[i] - in->qd_tach[i]);
        }
    }
    out->flags = flags;
}

/* Argument, cycle-counter and desired-sample checks. THMB_OK: the step runs (*gap set on a counter jump). */
static thmb_status_t step_admit(thmb_t *mon, const thmb_input_t *in, thmb_output_t *out, bool *gap)
{
    if ((mon == NULL) || (in == NULL) || (out == NULL)) {
        if (out != NULL) {
            out_zero(out);
        }
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        out_zero(out);
        return THMB_ERR_NOT_INIT;
    }
    const thmb_config_t *cfg = &mon->cfg;
    if (mon->have_cycle && (in->cycle == mon->last_cycle)) {
        mon->diag.cycle_repeats++;
        out_zero(out);
        out->cycle = in->cycle;
        fill_held(mon, in, out);
        return THMB_ERR_CYCLE_REPEAT;
    }
    *gap = mon->have_cycle && (in->cycle != (mon->last_cycle + 1U));
    mon->last_cycle = in->cycle;
    mon->have_cycle = true;
    bool des_ok = true;
    THMB_UNROLL3
    for (int i = 0; i < THMB_NJ; i++) {
        /* NaN fails every comparison */
        des_ok = des_ok && (fabsf(in->q_des[i]) <= cfg->q_limit[i]) && (fabsf(in->qd_des[i]) <= cfg->qd_limit[i]) &&
                 (fabsf(in->qdd_des[i]) <= cfg->qdd_limit[i]);
    }
    if (!des_ok) {
        mon->diag.desired_rejected++;
        out_zero(out);
        out->cycle = in->cycle;
        for (int i = 0; i < THMB_NJ; i++) {
            joint_restart(&mon->j[i]);
        }
        fill_held(mon, NULL, out);
        return THMB_ERR_DESIRED;
    }
    return THMB_OK;
}

/* Joint i, first half: classify the samples, test, isolate, validate. Returns THMB_FLAG_* bits. */
static uint32_t step_joint_front(thmb_t *mon, int i, const thmb_input_t *in, thmb_joint_out_t *jo)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    uint32_t flags = 0U;
    const uint8_t se = classify(in->enc_valid[i], in->q_enc[i], cfg->q_limit[i], enc_isolated(js->isolation));
    const uint8_t stt = classify(in->tach_valid[i], in->qd_tach[i], cfg->qd_limit[i], tach_isolated(js->isolation));
    const bool enc_raw = (se == (uint8_t)THMB_SAMPLE_OK) || (se == (uint8_t)THMB_SAMPLE_ISOLATED);
    const bool tach_raw = (stt == (uint8_t)THMB_SAMPLE_OK) || (stt == (uint8_t)THMB_SAMPLE_ISOLATED);
    const jsample_t s = {in->q_enc[i], in->qd_tach[i], in->q_des[i], in->qd_des[i], se == (uint8_t)THMB_SAMPLE_OK,
                         stt == (uint8_t)THMB_SAMPLE_OK};
    const uint8_t reasons[2] = {se, stt};
    THMB_UNROLL3
    for (int c = 0; c < 2; c++) {
        if (reasons[c] != (uint8_t)THMB_SAMPLE_OK) {
            mon->diag.rejected[reasons[c]]++;
            flags |= (reasons[c] != (uint8_t)THMB_SAMPLE_ISOLATED) ? (uint32_t)THMB_FLAG_SAMPLE_REJECTED : 0U;
        }
    }
    jo->enc.sample = se;
    jo->tach.sample = stt;
    jo->enc.residual = enc_raw ? (s.qdes - s.qm) : 0.0f;
    jo->tach.residual = tach_raw ? (s.vdes - s.vm) : 0.0f;

    const evidence_t ev = joint_tests(mon, i, &s, jo);
    if (joint_isolate(mon, i, &ev)) {
        flags |= (uint32_t)THMB_FLAG_NEW_FAULT;
        mon->diag.detections++;
    }
    /* a sample whose isolating test exceeded is not used for the validated state, even before persistence
     * isolates its sensor (the next sample is then checked against the substitute); except when both exceeded
     * and the encoder/tacho pair test passed: the two sensors agree with each other and not with the model (a
     * plant disturbance, THMB_ISO_PENDING), so the state follows the sensors, and the next step's tests and pair
     * test start from what they measured (else the model's stale prediction would blame a healthy sensor) */
    const bool model_disagrees = ev.trap_ok && ev.enc.ex && ev.tach.ex;
    const bool enc_use = s.enc_ok && !enc_isolated(js->isolation) && (!ev.enc.ex || model_disagrees);
    const bool tach_use = s.tach_ok && !tach_isolated(js->isolation) && (!ev.tach.ex || model_disagrees);
    joint_validate(mon, i, &s, enc_use, tach_use, enc_raw, tach_raw);
    if ((!enc_isolated(js->isolation) && !ev.enc.checked) || (!tach_isolated(js->isolation) && !ev.tach.checked)) {
        flags |= (uint32_t)THMB_FLAG_NOT_CHECKED;
    }
    /* raw samples of this step for the pair test, the substitution and the window */
    js->prev_enc = enc_use;
    js->prev_tach = tach_use;
    js->q_prev = enc_use ? s.qm : 0.0f;
    js->qd_prev = tach_use ? s.vm : 0.0f;
    return flags;
}

/* Joint i, second half: store the bounds for the next step (v + c, the centre of the acceleration, and F, the bound
 * of |qdd - (v + c)|), seed the envelope and the window, output. */
static uint32_t step_joint_back(thmb_t *mon, int i, const thmb_input_t *in, float v, float c, float epsv, float u,
                                float F, float Jb, bool model_ok, thmb_joint_out_t *jo)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const thmb_env_const_t *env = &mon->env[i];
    const bool known = (js->q_unc < mon->k.big_q[i]) && (js->qd_unc < mon->k.big_v[i]);
    js->v = v + c;
    js->f_bound = F;
    js->j_bound = Jb;
    /* the envelope's input is relative to the commanded v: |qdd - v| <= F + |c| */
    js->d_bound = ((((cfg->kp[i] * (fabsf(js->q_c - js->q_v) + js->q_unc)) +
                     (cfg->kd[i] * (fabsf(js->qd_c - js->qd_v) + js->qd_unc))) + (F + fabsf(c))) + epsv) * BND_UP;
    js->q_des = in->q_des[i];
    js->qd_des = in->qd_des[i];
    js->qdd_des = in->qdd_des[i];
    js->state_ok = known;
    js->have_prev = model_ok && known;
    if (!js->have_prev) {
        js->env_on = false;
        js->win_on = false;
    }
    if (js->have_prev && !js->env_on) {
        js->env_e = in->q_des[i] - js->q_v;
        js->env_ed = in->qd_des[i] - js->qd_v;
        js->env_be = (env->pos.nq * js->q_unc) + (env->pos.nv * js->qd_unc);
        js->env_bv = (env->vel.nq * js->q_unc) + (env->vel.nv * js->qd_unc);
        js->env_on = true;
    }
    if (js->have_prev && !js->win_on && js->prev_enc && js->prev_tach) {
        js->win_q0 = in->q_enc[i];
        js->win_qd0 = in->qd_tach[i];
        js->win_trap = 0.0f;
        js->win_vint = 0.0f;
        js->win_fint = 0.0f;
        js->win_rnd = 0.0f;
        js->win_n = 0U;
        js->win_on = true;
    }
    /* every value below is finite by construction (clamped, or checked in step_model) */
    jo->q_valid = js->q_v;
    jo->qd_valid = js->qd_v;
    jo->q_unc = js->q_unc;
    jo->qd_unc = js->qd_unc;
    jo->u = u;
    jo->f_bound = model_ok ? ((F + fabsf(c)) * BND_UP) : 0.0f;
    jo->jerk = model_ok ? Jb : 0.0f;
    jo->isolation = js->isolation;
    jo->enc.fault = enc_isolated(js->isolation);
    jo->tach.fault = tach_isolated(js->isolation);
    return (jo->enc.fault || jo->tach.fault) ? (uint32_t)THMB_FLAG_FAULT_LATCHED : 0U;
}

/* After a step's bounds: one step of a box change used up; the new box takes over after the last (§4.8). */
static uint32_t box_advance(thmb_t *mon)
{
    uint32_t flags = 0U;
    if (mon->box_hold > 0U) {
        flags = (uint32_t)THMB_FLAG_BOX_UNION;
        mon->box_hold--;
        if (mon->box_hold == 0U) {
            mon->box_cur = (uint8_t)(1U - mon->box_cur);
        }
    }
    return flags;
}

thmb_status_t thmb_step(thmb_t *mon, const thmb_input_t *in, thmb_output_t *out)
{
    bool gap = false;
    const thmb_status_t st = step_admit(mon, in, out, &gap);
    if (st != THMB_OK) {
        return st;
    }
    out->cycle = in->cycle;
    uint32_t flags = 0U;
    if (gap) {
        mon->diag.cycle_gaps++;
        flags |= (uint32_t)THMB_FLAG_CYCLE_GAP;
        for (int i = 0; i < THMB_NJ; i++) {
            joint_restart(&mon->j[i]);
        }
    }
    mon->diag.steps++;
    for (int i = 0; i < THMB_NJ; i++) {
        flags |= step_joint_front(mon, i, in, &out->joint[i]);
    }
    float v[THMB_NJ];
    float c[THMB_NJ];
    float epsv[THMB_NJ];
    float u[THMB_NJ];
    float F[THMB_NJ];
    float Jb[THMB_NJ];
    bool wide = false;
    const bool model_ok = step_model(mon, in, v, c, epsv, u, F, Jb, &wide);
    if (!model_ok) {
        flags |= (uint32_t)THMB_FLAG_MODEL_FALLBACK;
        mon->diag.model_fallbacks++;
    }
    if (wide) {
        flags |= (uint32_t)THMB_FLAG_WIDE_BOUND;
        mon->diag.wide_bounds++;
    }
    flags |= box_advance(mon);
    for (int i = 0; i < THMB_NJ; i++) {
        flags |= step_joint_back(mon, i, in, v[i], c[i], epsv[i], u[i], F[i], Jb[i], model_ok, &out->joint[i]);
    }
    out->flags = flags;
    return THMB_OK;
}

/* ---- the rest of the API ----------------------------------------------------------------------------------------- */

thmb_status_t thmb_note_cost(thmb_t *mon, uint32_t cost, thmb_output_t *out)
{
    if ((mon == NULL) || (out == NULL)) {
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        return THMB_ERR_NOT_INIT;
    }
    mon->diag.cost_last = cost;
    if (cost > mon->diag.cost_worst) {
        mon->diag.cost_worst = cost;
    }
    if ((mon->cfg.budget_cycles > 0U) && (cost > mon->cfg.budget_cycles)) {
        mon->diag.overruns++;
        out->flags |= (uint32_t)THMB_FLAG_OVERRUN;
    }
    return THMB_OK;
}

thmb_status_t thmb_reset(thmb_t *mon)
{
    if (mon == NULL) {
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        return THMB_ERR_NOT_INIT;
    }
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        joint_restart(js);
        js->isolation = (uint8_t)THMB_ISO_NONE;
        js->q_unc = mon->k.big_q[i];
        js->qd_unc = mon->k.big_v[i];
    }
    return THMB_OK;
}

thmb_status_t thmb_get_diag(const thmb_t *mon, thmb_diag_t *diag)
{
    if ((mon == NULL) || (diag == NULL)) {
        return THMB_ERR_NULL;
    }
    if (mon->magic != THMB_MAGIC) {
        return THMB_ERR_NOT_INIT;
    }
    *diag = mon->diag;
    return THMB_OK;
}

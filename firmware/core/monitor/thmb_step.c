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

/* Restart all tests of a joint at the next sample, dropping its validated state (isolation is kept). */
static void joint_restart(thmb_joint_state_t *js)
{
    js->state_ok = false;
    js->have_prev = false;
    js->env_on = false;
    js->win_on = false;
    js->cv_on = false;
    js->hyp_on = false;
    js->ft_ok = false;
    js->fe_ok = false;
    js->prev_enc = false;
    js->prev_tach = false;
    js->tf_ok = false;
    js->tf_yok = false;
    js->hist_enc = 0U;
    js->hist_tach = 0U;
    js->hist_joint = 0U;
}

/* THMB_FLAG_FAULT_LATCHED and THMB_FLAG_STOP_REQUEST of one joint: a sensor isolated; no fault-tolerant monitoring
 * left (ESCALATED, BOTH, or the state lost with the encoder isolated). */
static uint32_t joint_flags(const thmb_joint_state_t *js)
{
    const uint8_t iso = js->isolation;
    uint32_t f = (enc_isolated(iso) || tach_isolated(iso)) ? (uint32_t)THMB_FLAG_FAULT_LATCHED : 0U;
    if ((iso == (uint8_t)THMB_ISO_ESCALATED) || (iso == (uint8_t)THMB_ISO_BOTH) || (js->lost && enc_isolated(iso))) {
        f |= (uint32_t)THMB_FLAG_STOP_REQUEST;
    }
    return f;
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
        jo->lost = false;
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
        jo->lost = js->lost;
        jo->enc.fault = enc_isolated(js->isolation);
        jo->tach.fault = tach_isolated(js->isolation);
        flags |= joint_flags(js);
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
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        /* NaN fails every comparison */
        des_ok = des_ok && (fabsf(in->q_des[i]) <= cfg->q_limit[i]) && (fabsf(in->qd_des[i]) <= cfg->qd_limit[i]) &&
                 (fabsf(in->qdd_des[i]) <= cfg->qdd_limit[i]);
    }
    if (!des_ok) {
        /* no step: the next accepted one propagates the state across this cycle, as across a gap */
        mon->diag.desired_rejected++;
        out_zero(out);
        out->cycle = in->cycle;
        fill_held(mon, NULL, out);
        return THMB_ERR_DESIRED;
    }
    return THMB_OK;
}

/* Take anchor a of the encoder at this sample. */
static inline void anchor_take(thmb_joint_state_t *js, int a, float qm)
{
    js->tf_q0[a] = qm;
    js->tf_vm[a] = 0.0f;
    js->tf_g[a] = 0.0f;
}

/*
 * The encoder's two anchors after this sample (docs/method.md section 6): both add the step just elapsed (one step
 * of the model bounds gp) to their sums; across a gap, or where no model bound held, they are dropped and the older
 * restarts at the next accepted encoder sample. The younger is taken at the first accepted sample THMB_TF_HALF or
 * more steps after the older, and replaces it when the older is 2 THMB_TF_HALF steps old: so the older spans
 * THMB_TF_HALF to 2 THMB_TF_HALF steps once running. enc_use: this encoder sample is accepted.
 */
static THMB_INLINE void anchors_advance(thmb_joint_state_t *js, const jsample_t *s, const prop_t *gp,
                                        bool enc_use)
{
    if (!js->tf_ok || gp->a9) {
        js->tf_ok = enc_use;
        js->tf_yok = false;
        js->tf_old = 0U;
        js->tf_n = 0U;
        anchor_take(js, 0, enc_use ? s->qm : 0.0f);
        return;
    }
    const thmb_step_const_t *g = gp->g;
    const int o = (int)js->tf_old;
    const int y = 1 - o;
    /* |qdd - v| <= F + J dt over the step; 512 eps |v| covers the rounding of tf_vm's n <= 255 terms, each
     * |dt^2 (i - 1/2) v_i| <= dt^2 n max|v| (at most (n + 2) eps dt^2 n^2/2 max|v|, enc_anchor_ex()) */
    const float rate = (gp->f + (gp->j * g->dt)) + ((512.0f * FLT_EPSILON) * fabsf(gp->v));
    uint32_t n = (uint32_t)js->tf_n + 1U;
    const uint32_t ko = (2U * n) - 1U; /* 2 i - 1 of this step for the older anchor, */
    js->tf_vm[o] += (g->dt2_h * (float)ko) * gp->v;
    js->tf_g[o] = maxf(js->tf_g[o], rate);
    if (js->tf_yok) {
        const uint32_t ky = ko - (2U * (uint32_t)js->tf_d); /* and for the younger (taken tf_d steps later) */
        js->tf_vm[y] += (g->dt2_h * (float)ky) * gp->v;
        js->tf_g[y] = maxf(js->tf_g[y], rate);
    }
    if (js->tf_yok && (n >= (2U * THMB_TF_HALF))) {
        /* the younger becomes the older; the new younger is taken below */
        n -= (uint32_t)js->tf_d;
        js->tf_old = (uint8_t)y;
        js->tf_yok = false;
    } else if (n >= 255U) {
        js->tf_ok = false; /* no younger for 255 steps: restart at the next accepted sample */
    } else {
        /* the older goes on */
    }
    js->tf_n = (uint8_t)n;
    if (!js->tf_yok && enc_use && (n >= THMB_TF_HALF)) {
        js->tf_yok = true;
        js->tf_d = (uint8_t)n;
        anchor_take(js, 1 - (int)js->tf_old, s->qm);
    }
}

/*
 * Whether joint i is in its common state at this sample: not FIXED mode, one step since a state with model bounds
 * (no gap), no sensor isolated nor suspected (NONE), both samples accepted, and both accepted at the last step too,
 * the envelope and the window running. Then a normal step's tests all run but the curvature test, and the front
 * half of the step goes through its own copy with these conditions folded (joint_front()). Built with
 * THMB_NO_COMMON_COPY, never: every joint takes the general copy (make test-target checks that the outputs are the
 * same bit for bit).
 */
static THMB_INLINE bool joint_common(const thmb_t *mon, const thmb_joint_state_t *js, bool carry, uint8_t se,
                                     uint8_t stt)
{
#if defined(THMB_NO_COMMON_COPY)
    (void)mon;
    (void)js;
    (void)carry;
    (void)se;
    (void)stt;
    return false;
#else
    /* one branch: the flags are combined bitwise */
    const uint32_t on = (uint32_t)js->have_prev & (uint32_t)js->state_ok & (uint32_t)js->prev_enc &
                        (uint32_t)js->prev_tach & (uint32_t)js->env_on & (uint32_t)js->win_on & (carry ? 0U : 1U);
    const uint32_t zero = (uint32_t)se | (uint32_t)stt | (uint32_t)js->isolation;
    return ((on == 1U) && (zero == 0U)) && (mon->cfg.mode != (uint8_t)THMB_BOUND_FIXED);
#endif
}

/* Joint i, first half after the samples' classification: test, isolate, validate (common: joint_common() holds,
 * and s says both samples are accepted). Returns THMB_FLAG_* bits. */
static THMB_INLINE uint32_t joint_front(thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, uint32_t elapsed,
                                        bool enc_raw, bool tach_raw, bool common, thmb_joint_out_t *jo)
{
    thmb_joint_state_t *js = &mon->j[i];
    uint32_t flags = 0U;
    evidence_t ev;
    joint_tests(mon, i, s, gp, common, jo, &ev);
    if (THMB_RARE(joint_isolate(mon, i, &ev, elapsed))) {
        flags |= (uint32_t)THMB_FLAG_NEW_FAULT;
        mon->diag.detections++;
    }
    /* a sample whose isolating test exceeded is not used for the validated state, even before persistence
     * isolates its sensor (the next sample is then checked against the substitute); except when both exceeded
     * and the encoder/tacho pair test passed: the two sensors agree with each other and not with the model (a
     * plant disturbance, THMB_ISO_PENDING), so the state follows the sensors, and the next step's tests and pair
     * test start from what they measured (else the model's stale prediction would blame a healthy sensor) */
    const bool model_disagrees = ev.trap_ok && ev.enc.ex && ev.tach.ex;
    const bool enc_use = s->enc_ok && !enc_isolated(js->isolation) && (!ev.enc.ex || model_disagrees);
    const bool tach_use = s->tach_ok && !tach_isolated(js->isolation) && (!ev.tach.ex || model_disagrees);
    joint_validate(mon, i, s, gp, enc_use, tach_use, enc_raw, tach_raw, common, &ev);
    if ((!enc_isolated(js->isolation) && !ev.enc.checked) || (!tach_isolated(js->isolation) && !ev.tach.checked)) {
        flags |= (uint32_t)THMB_FLAG_NOT_CHECKED;
    }
    anchors_advance(js, s, gp, enc_use);
    /* raw samples of this step for the pair test, the substitution and the window */
    js->prev_enc = enc_use;
    js->prev_tach = tach_use;
    js->q_prev = enc_use ? s->qm : 0.0f;
    js->qd_prev = tach_use ? s->vm : 0.0f;
    return flags;
}

/* Joint i, first half: classify the samples, test, isolate, validate. The last state reaches this sample over
 * elapsed cycles: one step with its model bounds, or across a gap (carry; time constants g) or after a step whose
 * model bounds failed with only |qdd| <= qdd_max (A9). Returns THMB_FLAG_* bits. */
static uint32_t step_joint_front(thmb_t *mon, int i, const thmb_input_t *in, const thmb_step_const_t *g, bool carry,
                                 uint32_t elapsed, thmb_joint_out_t *jo)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    uint32_t flags = 0U;
    const uint8_t se = classify(in->enc_valid[i], in->q_enc[i], cfg->q_limit[i], enc_isolated(js->isolation));
    const uint8_t stt = classify(in->tach_valid[i], in->qd_tach[i], cfg->qd_limit[i], tach_isolated(js->isolation));
    const bool enc_raw = (se == (uint8_t)THMB_SAMPLE_OK) || (se == (uint8_t)THMB_SAMPLE_ISOLATED);
    const bool tach_raw = (stt == (uint8_t)THMB_SAMPLE_OK) || (stt == (uint8_t)THMB_SAMPLE_ISOLATED);
    const uint8_t reasons[2] = {se, stt};
    THMB_UNROLL_J
    for (int c = 0; c < 2; c++) {
        if (reasons[c] != (uint8_t)THMB_SAMPLE_OK) {
            mon->diag.rejected[reasons[c]]++;
            flags |= (reasons[c] != (uint8_t)THMB_SAMPLE_ISOLATED) ? (uint32_t)THMB_FLAG_SAMPLE_REJECTED : 0U;
        }
    }
    jo->enc.sample = se;
    jo->tach.sample = stt;
    jo->enc.residual = enc_raw ? (in->q_des[i] - in->q_enc[i]) : 0.0f;
    jo->tach.residual = tach_raw ? (in->qd_des[i] - in->qd_tach[i]) : 0.0f;
    /* each branch has its own sample and propagation, so that the common one's stay in registers */
    if (joint_common(mon, js, carry, se, stt)) {
        const jsample_t s = {in->q_enc[i], in->qd_tach[i], in->q_des[i], in->qd_des[i], true, true};
        const prop_t gp = prop_step(&mon->k, js->v, js->f_bound, js->j_bound); /* no gap: g is mon->k */
        flags |= joint_front(mon, i, &s, &gp, elapsed, true, true, true, jo);
    } else {
        const jsample_t s = {in->q_enc[i], in->qd_tach[i], in->q_des[i], in->qd_des[i],
                             se == (uint8_t)THMB_SAMPLE_OK, stt == (uint8_t)THMB_SAMPLE_OK};
        const prop_t gp = (carry || !js->have_prev) ? prop_a9(g, mon->cfg.qdd_max[i])
                                                    : prop_step(g, js->v, js->f_bound, js->j_bound);
        flags |= joint_front(mon, i, &s, &gp, elapsed, enc_raw, tach_raw, false, jo);
    }
    return flags;
}

/* max(h, |c - c2| + h2): the half-width around c of the hull of the intervals c +- h and c2 +- h2. */
static inline float hull_w(float c, float h, float c2, float h2)
{
    return maxf(h, (fabsf(c - c2) + h2) * BND_UP);
}

/* Joint i, second half: store the bounds for the next step (v + c, the centre of the acceleration, and F, the bound
 * of |qdd - (v + c)|), seed the envelope, the window and the curvature test, output. bounds: v, eps_v, u, F, J, c.
 * dropped: this sample's step dropped the state (a gap past gap_max). */
static uint32_t step_joint_back(thmb_t *mon, int i, const thmb_input_t *in, const float *bounds, bool model_ok,
                                bool dropped, thmb_joint_out_t *jo)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const thmb_env_const_t *env = &mon->env[i];
    const float v = bounds[0];
    const float epsv = bounds[1];
    const float u = bounds[2];
    const float F = bounds[3];
    const float Jb = bounds[4];
    const float c = bounds[5];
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
        js->cv_on = false;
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
        js->win_jint = 0.0f;
        js->win_rnd = 0.0f;
        js->win_n = 0U;
        js->win_on = true;
    }
    if (js->have_prev && !js->cv_on && js->prev_enc && (js->hyp_on || (js->isolation == (uint8_t)THMB_ISO_TACHO))) {
        curv_seed(js, in->q_des[i], in->q_enc[i]);
    }
    if (known && !dropped) {
        js->lost = false;
    }
    /* every value below is finite by construction (clamped, or checked in step_model) */
    jo->q_valid = js->q_v;
    jo->qd_valid = js->qd_v;
    jo->q_unc = js->q_unc;
    jo->qd_unc = js->qd_unc;
    if (THMB_RARE(js->hyp_on)) {
        /* undecided: the reported uncertainty covers both hypotheses (one of them holds) */
        jo->q_unc = hull_w(js->q_v, hull_w(js->q_v, js->q_unc, js->ht_q, js->ht_qu), js->he_q, js->he_qu);
        jo->qd_unc = hull_w(js->qd_v, hull_w(js->qd_v, js->qd_unc, js->ht_qd, js->ht_qdu), js->he_qd, js->he_qdu);
    }
    jo->u = u;
    jo->f_bound = model_ok ? ((F + fabsf(c)) * BND_UP) : 0.0f;
    jo->jerk = model_ok ? Jb : 0.0f;
    jo->isolation = js->isolation;
    jo->lost = js->lost;
    jo->enc.fault = enc_isolated(js->isolation);
    jo->tach.fault = tach_isolated(js->isolation);
    return joint_flags(js);
}

/* Relative float error allowed for one evaluation of the model torque tau^ = Y p + tau_0 (the allowance of
 * docs/method.md section 4.4 for the controller's own evaluation). */
#define TAU_RND 1.0e-5f

/*
 * The estimate's torque tau^(q, qd, v) = M^(q) v + N^(q, qd) (the known terms in both; v is in the model's range,
 * step_command()) from the trig values of q in pre->t (trig_ok: thmb_model_trig() accepted q), and with want_M M^
 * in *pre for a solve at the same state; false when the model cannot be evaluated there (|q| or |qd| beyond its
 * range, or not finite: then tau and M^ are zero). Where the robot's generator emits it (THMB_MODEL_GEN_TORQUE) the
 * torque is one Newton-Euler pass (636 FLOP on ur5, against 1,057 for M^ v + N^), else M^ v + N^; both cost fewer
 * FLOP than Y p for a six-joint arm (robots/<name>/gen/thmb_robot_gen.c) and give the same torque up to rounding.
 */
static bool est_torque(const thmb_t *mon, bool trig_ok, const float qd[THMB_NJ], const float v[THMB_NJ], bool want_M,
                       model_pre_t *pre, float tau[THMB_NJ])
{
    const float *const p = mon->cfg.p_est; /* checked by thmb_init() */
    bool ok = trig_ok;
    THMB_UNROLL_H
    for (int i = 0; i < THMB_NJ; i++) {
        ok = ok && (fabsf(qd[i]) <= THMB_MODEL_QD_MAX); /* also false for NaN */
    }
    if (ok) {
#if THMB_MODEL_GEN_TORQUE
        if (want_M) {
            thmb_model_gen_inertia(&pre->t, p, pre->M.a);
        }
        thmb_model_gen_torque(&pre->t, qd, v, p, tau);
#else
        float n[THMB_NJ];
        (void)want_M; /* M^ v needs M^ */
        thmb_model_gen_inertia(&pre->t, p, pre->M.a);
        thmb_model_gen_bias(&pre->t, qd, p, n);
        THMB_UNROLL_H
        for (int i = 0; i < THMB_NJ; i++) {
            tau[i] = dot_j(pre->M.a[i], v) + n[i];
        }
#endif
    } else {
        THMB_UNROLL_H
        for (int i = 0; i < THMB_NJ; i++) {
            THMB_UNROLL_H
            for (int l = 0; l < THMB_NJ; l++) {
                pre->M.a[i][l] = 0.0f;
            }
            tau[i] = 0.0f;
        }
    }
    return ok;
}

/* The torque the controller applied, tau^(q_c, qd_c, v) (once per step for all hypotheses), and the trig values
 * at q_c in *tc (each hypothesis' differ in one joint); false when the model cannot be evaluated there. */
static THMB_NOINLINE bool applied_torque(const thmb_t *mon, const float v[THMB_NJ], float tau_c[THMB_NJ],
                                         thmb_trig_t *tc)
{
    float qc[THMB_NJ];
    float vc[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        qc[i] = mon->j[i].q_c;
        vc[i] = mon->j[i].qd_c;
    }
    model_pre_t pre;
    const bool ok = est_torque(mon, thmb_model_trig(qc, &pre.t) == THMB_OK, vc, v, false, &pre, tau_c);
    *tc = pre.t;
    return ok;
}

/*
 * The acceleration the model predicts for joint j's hypothesis state (docs/method.md section 17): the controller
 * applied tau_c = tau^(q_c, qd_c, v); at the hypothesis' pose and velocity (q_h, qd_h: joint j's replaced) the model
 * accelerates by v_h = v + M^(q_h)^-1 [tau_c - tau^(q_h, qd_h, v)]. epsv_h: eps_v plus the float error of that
 * difference through M^-1. *pre: the trig values, M^ and M^-1 at that state (for the view's bounds). False when the
 * model cannot be evaluated there.
 */
static THMB_NOINLINE bool hyp_command(const thmb_t *mon, int j, float q_h, float qd_h, const float tau_c[THMB_NJ],
                                      const thmb_trig_t *tc, const float v[THMB_NJ], const float epsv[THMB_NJ],
                                      float v_h[THMB_NJ], float epsv_h[THMB_NJ], model_pre_t *pre)
{
    float ve[THMB_NJ];
    THMB_UNROLL_H
    for (int i = 0; i < THMB_NJ; i++) {
        ve[i] = mon->j[i].qd_c;
    }
    ve[j] = qd_h;
    float tau_e[THMB_NJ];
    bool ok = est_torque(mon, thmb_model_trig_joint(tc, j, q_h, &pre->t) == THMB_OK, ve, v, true, pre, tau_e);
    float d[THMB_NJ];
    float e[THMB_NJ];
    THMB_UNROLL_H
    for (int i = 0; i < THMB_NJ; i++) {
        d[i] = ok ? (tau_c[i] - tau_e[i]) : 0.0f;
        e[i] = ok ? (TAU_RND * (fabsf(tau_c[i]) + fabsf(tau_e[i]))) : 0.0f;
    }
    /* also where the model was refused: M^ is zero then, and the solve's refusal zeroes M^-1 (read below, discarded) */
    const matjj_t *Mc = &pre->M;
    matjj_t *const Minv = &pre->Minv;
    ok = (thmb_ldlt_inverse(Mc->a, Minv->a) == THMB_OK) && ok;
    THMB_UNROLL_H
    for (int i = 0; i < THMB_NJ; i++) {
        float dv = 0.0f;
        float ev = 0.0f;
        THMB_UNROLL_H
        for (int l = 0; l < THMB_NJ; l++) {
            dv += Minv->a[i][l] * d[l];
            ev += fabsf(Minv->a[i][l]) * (e[l] + (RND * fabsf(d[l])));
        }
        v_h[i] = ok ? (v[i] + dv) : v[i];
        epsv_h[i] = ok ? ((epsv[i] + ev) + (RND * (fabsf(v[i]) + fabsf(dv)))) * BND_UP : epsv[i];
        ok = ok && fin(v_h[i] + epsv_h[i]) && (fabsf(v_h[i]) <= THMB_MODEL_QDD_MAX);
    }
    return ok;
}

/* The a priori acceleration bound of a retried step: the larger of f_prev and every joint's qdd_max. */
static inline float retry_prior(const thmb_t *mon, float f_prev)
{
    float a = 0.0f;
    for (int i = 0; i < THMB_NJ; i++) {
        a = maxf(a, mon->cfg.qdd_max[i]);
    }
    return maxf(f_prev, a);
}

/* step_bounds() with the a-priori acceleration bound from f_prev (the last step's largest forcing bound) and, if its
 * check fails (the bound rose by more than the bootstrap allows: after a gap, at a hypothesis' view), once more from
 * the largest qdd_max: any a-priori bound is valid once checked (jerk_bounds()), and a larger one only widens this
 * step's bounds (through the unmodelled torque of section 4.4), the next step's shrinking back. */
static THMB_NOINLINE bool bounds_retry(thmb_t *mon, const float v[THMB_NJ], float epsv[THMB_NJ], float f_prev,
                                       const model_pre_t *pre, float c[THMB_NJ], float u[THMB_NJ], float F[THMB_NJ],
                                       float Jb[THMB_NJ], bool *wide)
{
    mon->f_prev_max = retry_prior(mon, f_prev);
    return step_bounds_cold(mon, v, epsv, true, pre, c, u, F, Jb, wide);
}

/* The normal step's bounds (inlined), retried out of line. */
static THMB_INLINE bool main_bounds(thmb_t *mon, const float v[THMB_NJ], float epsv[THMB_NJ], bool ok_in,
                                   float c[THMB_NJ], float u[THMB_NJ], float F[THMB_NJ], float Jb[THMB_NJ], bool *wide)
{
    const float f_prev = mon->f_prev_max;
    float epsv0[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        epsv0[i] = epsv[i];
    }
    bool ok = step_bounds(mon, v, epsv, ok_in, NULL, c, u, F, Jb, wide);
    if (!ok && ok_in) {
        for (int i = 0; i < THMB_NJ; i++) {
            epsv[i] = epsv0[i];
        }
        ok = bounds_retry(mon, v, epsv, f_prev, NULL, c, u, F, Jb, wide);
    }
    return ok;
}

/* A hypothesis view's bounds (out of line), with its command's model pre; retried likewise; *f_next: the largest
 * forcing bound so far. ws (THMB_HYP_SHARE_Y; else NULL): the step's model workspace, whose regressor the second
 * hypothesis of a joint shares with the first. */
static bool view_bounds(thmb_t *mon, const float v[THMB_NJ], const float epsv[THMB_NJ], bool ok_in, float f_prev,
                        const model_pre_t *pre, model_ws_t *ws, float c[THMB_NJ], float u[THMB_NJ], float F[THMB_NJ],
                        float Jb[THMB_NJ], bool *wide, float *f_next)
{
    float ev[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        ev[i] = epsv[i];
    }
    mon->f_prev_max = f_prev;
#if THMB_HYP_SHARE_Y
    bool ok = step_bounds_view(mon, v, ev, ok_in, pre, ws, c, u, F, Jb, wide);
    if (!ok && ok_in) {
        /* bounds_retry()'s a priori bound, in the shared workspace */
        for (int i = 0; i < THMB_NJ; i++) {
            ev[i] = epsv[i];
        }
        mon->f_prev_max = retry_prior(mon, f_prev);
        ok = step_bounds_view(mon, v, ev, true, pre, ws, c, u, F, Jb, wide);
    }
#else
    (void)ws;
    bool ok = step_bounds_cold(mon, v, ev, ok_in, pre, c, u, F, Jb, wide);
    if (!ok && ok_in) {
        for (int i = 0; i < THMB_NJ; i++) {
            ev[i] = epsv[i];
        }
        ok = bounds_retry(mon, v, ev, f_prev, pre, c, u, F, Jb, wide);
    }
#endif
    *f_next = maxf(*f_next, mon->f_prev_max);
    return ok;
}

/* Per joint, the main validated state's centres and uncertainties (0) and the uncertainties widened to both
 * hypotheses (1), for the bounds views. */
typedef struct {
    float q[THMB_NJ];
    float qd[THMB_NJ];
    float qu[2][THMB_NJ];
    float qdu[2][THMB_NJ];
} hull_t;

/*
 * Sets the joints' states for the hypotheses' views (the view of joint j's then sets j's own, hyp_view()): each
 * centred at the controller's values, where the hypotheses' commands evaluated the model, its half-width grown by the
 * distance from the validated state, |q_c - q_v| + q_unc (q_unc: the main state's, an undecided joint's widened to
 * both of its hypotheses). The state box still holds the truth; the torque terms see the same distances |q_c - q| as
 * at the validated state, and the true-M factor's motion the distance from the new centre (docs/method.md section
 * 17). The same for every view: set once per step.
 */
static void set_views(thmb_t *mon, const hull_t *hl)
{
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        const int w = js->hyp_on ? 1 : 0;
        js->q_unc = (fabsf(js->q_c - hl->q[i]) + hl->qu[w][i]) * BND_UP;
        js->qd_unc = (fabsf(js->qd_c - hl->qd[i]) + hl->qdu[w][i]) * BND_UP;
        js->q_v = js->q_c;
        js->qd_v = js->qd_c;
    }
}

/* Restores every joint's main validated state after the views. */
static void end_views(thmb_t *mon, const hull_t *hl)
{
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        js->q_v = hl->q[i];
        js->qd_v = hl->qd[i];
        js->q_unc = hl->qu[0][i];
        js->qd_unc = hl->qdu[0][i];
    }
}

#if THMB_HYP_SHARE_Y
/* What the first hypothesis' view of an undecided joint leaves for the second's (docs/method.md section 17): its
 * regressor, M^ and u stay in the step's model_ws_t; here the centre it was evaluated at (joint j's angle and rate;
 * the other joints' are the same in both views) and its acceleration alpha. */
typedef struct {
    bool ok;              /* the first view's bounds hold (BOX mode, no payload): the second is derived from them */
    float q;
    float qd;
    float alpha[THMB_NJ];
    view_share_t d;       /* its u, and the second's bounds of the change */
} hyp_share_t;

/*
 * The bound yr_l >= max over the box |d_k| <= w_k of |sum_k (Y(c_1, a_1) - Y(c_0, a_0))_lk d_k| between the two
 * hypotheses' view centres c_0, c_1 (joint j's angle and rate differ by dq, dv; |qd| <= b at both) and accelerations
 * a_0, a_1: with Y_k = M_k(q) a + g_k(q) + sum_(i<=m) G_k,im(q) qd_i qd_m per base parameter k and the box's weighted
 * tables (bx->ysp: sum_k w_k of the unit tables' sup |M| row sums, |dM/dq| row sums, dg, dgam, sgam),
 * |M_k(q_1) (a_1 - a_0)| <= sm max|a_1 - a_0|, |(M_k(q_1) - M_k(q_0)) a_0| <= dq dm max|a_0|, |g_k(q_1) - g_k(q_0)|
 * <= dq dg, and the Coriolis part <= sgam 2 b dv + dq dgam b^2 (only joint j's rate changes). Every term is >= 0:
 * BND_UP covers the rounding of the dozen operations.
 */
static THMB_NOINLINE void hyp_share_bound(const thmb_box_t *bx, const hyp_share_t *sh, float q1, float qd1,
                                          float qd_others, const float a1[THMB_NJ], float yr[THMB_NJ])
{
    const float dq = fabsf(q1 - sh->q);
    const float dv = fabsf(qd1 - sh->qd);
    const float b = maxf(qd_others, maxf(fabsf(qd1), fabsf(sh->qd)));
    float a0 = 0.0f;
    float da = 0.0f;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        a0 = maxf(a0, fabsf(sh->alpha[i]));
        da = maxf(da, fabsf(a1[i] - sh->alpha[i]));
    }
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
        const float st = (bx->ysp[1][l] * a0) + (bx->ysp[2][l] + ((bx->ysp[3][l] * b) * b));
        yr[l] = (((bx->ysp[0][l] * da) + (dq * st)) + (((2.0f * b) * dv) * bx->ysp[4][l])) * BND_UP;
    }
}

/*
 * The change of M_f between the two hypotheses' views of joint j, as a torque bound ym (docs/method.md section 17):
 * with x = M_f0^-1 Y d (|x| <= u0) and Mt_k = (M_fk^-1)^-1 = M_fk + R_k the exact inverses of the computed M_f^-1,
 * M_f1^-1 Y d = x + M_f1^-1 (Mt_0 - Mt_1) x, so |(M_f1^-1 Y d)_i| <= u0_i + (|M_f1^-1| ym)_i with
 * ym_l = sum_k |M_f0 - M_f1|_lk u0_k + rho, rho = 2 eta' (||M_f1|| + ||M_f0 - M_f1||) max u0 >= |(R_0 - R_1) x|
 * (infinity norms; ||R_k|| <= ||M_fk|| eta / (1 - eta), eta = 1e-5 the inversion residual that the padding of eps
 * allows: every row sum of |M_f^-1 M_f - I| is at most that, test_robot.c measures it for the robot). 36 sub, 72 abs,
 * 36 MAC, 72 add; every term is >= 0, so BND_UP covers the rounding.
 */
static THMB_NOINLINE void hyp_share_u(const matjj_t *M0, const matjj_t *M1, const float u0[THMB_NJ],
                                      float ym[THMB_NJ])
{
    float umax = 0.0f;
    for (int k = 0; k < THMB_NJ; k++) {
        umax = maxf(umax, u0[k]);
    }
    float nmax = 0.0f;
    float dmax = 0.0f;
    for (int l = 0; l < THMB_NJ; l++) {
        float t = 0.0f;
        float n = 0.0f;
        float d = 0.0f;
        THMB_UNROLL_J
        for (int k = 0; k < THMB_NJ; k++) {
            const float dm = fabsf(M0->a[l][k] - M1->a[l][k]);
            t += dm * u0[k];
            n += fabsf(M1->a[l][k]);
            d += dm;
        }
        ym[l] = t;
        nmax = maxf(nmax, n);
        dmax = maxf(dmax, d);
    }
    const float eta = 1.0e-5f;
    const float rho = ((2.0f * (eta * (1.0f + eta))) * (nmax + dmax)) * umax;
    for (int l = 0; l < THMB_NJ; l++) {
        ym[l] = (ym[l] + rho) * BND_UP;
    }
}

/* The hypothesis whose view of an undecided joint is evaluated in full (the other's derived from it): H_T and H_E in
 * turn, by the parity of the step's cycle, so that each is tested with its own rows of X every other step. */
static int hyp_first(const thmb_t *mon)
{
    return ((mon->last_cycle & 1U) != 0U) ? 1 : 0;
}
#else
typedef int hyp_share_t; /* no sharing (hyp_view() is passed NULL) */
#endif

/* A hypothesis' view of joint j: its centre and bound for the tests that hold under it (hyp 0: H_T, 1: H_E). */
static void hyp_store(thmb_joint_state_t *jj, int hyp, float vh, float fh, bool ok)
{
    if (hyp == 0) {
        jj->v_t = vh;
        jj->f_t = fh;
        jj->ft_ok = ok;
    } else {
        jj->v_e = vh;
        jj->f_e = fh;
        jj->fe_ok = ok;
    }
}

#if THMB_HYP_VIEWS_ONE
/*
 * With n_und > 1 joints undecided, the one whose hypotheses' views this step evaluates (docs/method.md section 17):
 * each in turn for two steps (with hyp_first(), both of its hypotheses evaluated in full once per round), passing
 * over a joint whose views failed at their last evaluation (f_views < 0) while another's hold; those marks are
 * cleared every 64 cycles, so a failed joint is tried again.
 */
static int hyp_pick(thmb_t *mon, uint32_t n_und)
{
    const bool retry = (mon->last_cycle & 63U) == 0U;
    uint32_t held = 0U;
    for (int i = 0; i < THMB_NJ; i++) {
        mon->f_views[i] = (retry && (mon->f_views[i] < 0.0f)) ? 0.0f : mon->f_views[i];
        held += (mon->j[i].hyp_on && (mon->f_views[i] >= 0.0f)) ? 1U : 0U;
    }
    const bool all = held == 0U; /* every undecided joint's views failed: each in turn again */
    uint32_t r = (mon->last_cycle >> 1) % (all ? n_und : held);
    int pick = -1;
    for (int i = 0; (i < THMB_NJ) && (pick < 0); i++) {
        if (mon->j[i].hyp_on && (all || (mon->f_views[i] >= 0.0f))) {
            if (r == 0U) {
                pick = i;
            } else {
                r--;
            }
        }
    }
    return pick;
}

/* Joint j's views in a step with several undecided joints (pick >= 0): whether they run (*views), and the a priori
 * bound they start from, that of its own views when they last ran (else the last step's, f_prev). */
static float view_prior(const thmb_t *mon, int j, int pick, float f_prev, bool *views)
{
    float f = f_prev;
    if (*views && (pick >= 0)) {
        *views = j == pick;
        f = (mon->f_views[j] > 0.0f) ? mon->f_views[j] : f_prev;
    }
    return f;
}

/* Every undecided joint but pick (pick >= 0): no views of its own this step, so both of its hypotheses take the
 * bound about v that holds under either, F (the views evaluated hold it in its hull, set_views()). */
static void hyp_others(thmb_t *mon, int pick, const float v[THMB_NJ], const float F[THMB_NJ], bool ok)
{
    for (int j = 0; (j < THMB_NJ) && (pick >= 0); j++) {
        thmb_joint_state_t *jj = &mon->j[j];
        if (jj->hyp_on && (j != pick)) {
            hyp_store(jj, 0, v[j], F[j], ok);
            hyp_store(jj, 1, v[j], F[j], ok);
        }
    }
}
#endif

/*
 * One hypothesis of undecided joint j (hyp 0: H_T, the encoder-trusting state; 1: H_E, the tachometer-trusting
 * one): the acceleration v_h the model predicts at its state for the applied torque, and the bounds of the coming
 * step there: joint j at the hypothesis' pose, velocity and uncertainty (and the controller's values there: the
 * applied torque is in v_h), the other joints centred at the controller's values (set_views()), so that the model is
 * evaluated where hyp_command() evaluated it (its trig values, M^ and M^-1 reused without a payload). Returns the
 * bounds' validity; F_h, J_h for every joint; v_h on return is the centre of the acceleration there (with a payload,
 * v_h + c_h: F_h bounds |qdd - v_h|, as step_bounds()' F about v + c). Joint j's state is the views' again on return
 * (set_views()); the caller restores the main states (end_views()).
 */
static THMB_NOINLINE bool hyp_view(thmb_t *mon, int j, int hyp, const float tau_c[THMB_NJ], const thmb_trig_t *tc,
                                   const float v[THMB_NJ], const float epsv[THMB_NJ], bool ok_in, float f_prev,
                                   model_ws_t *ws,
                                   /* TIDY-DEVIATION(readability-non-const-parameter): sh is written where
                                    * THMB_HYP_SHARE_Y and unused (NULL) otherwise, so not const in either build */
                                   hyp_share_t *sh, /* NOLINT(readability-non-const-parameter) */
                                   float v_h[THMB_NJ], float F_h[THMB_NJ], float J_h[THMB_NJ], float u_h[THMB_NJ],
                                   bool *wide, float *f_next)
{
    thmb_joint_state_t *jj = &mon->j[j];
    const vstate_t x = (hyp == 0) ? (vstate_t){jj->ht_q, jj->ht_qd, jj->ht_qu, jj->ht_qdu}
                                  : (vstate_t){jj->he_q, jj->he_qd, jj->he_qu, jj->he_qdu};
    float epsv_h[THMB_NJ];
    model_pre_t pre;
    const bool ok_c = ok_in && hyp_command(mon, j, x.q, x.qd, tau_c, tc, v, epsv, v_h, epsv_h, &pre);
#if THMB_HYP_SHARE_Y
    const thmb_box_t *bx = &mon->box[mon->box_cur];
    const bool can_share = ok_c && !bx->pay && (mon->cfg.mode == (uint8_t)THMB_BOUND_BOX);
    const bool second = hyp != hyp_first(mon); /* step_model_hyp() evaluates the other view first */
    pre.vs = (can_share && second && sh->ok) ? &sh->d : NULL;
    if (pre.vs != NULL) {
        float qdo = 0.0f; /* the other joints' rates at the views' centres (the controller's, set_views()) */
        for (int i = 0; i < THMB_NJ; i++) {
            qdo = (i != j) ? maxf(qdo, fabsf(mon->j[i].qd_v)) : qdo;
        }
        hyp_share_bound(bx, sh, x.q, x.qd, qdo, v_h, sh->d.yr);
        hyp_share_u(&ws->M_own, &pre.M, sh->d.u0, sh->d.ym);
    }
#else
    (void)sh;
#endif
    const vstate_t xv = {jj->q_v, jj->qd_v, jj->q_unc, jj->qd_unc}; /* j's in every other view (set_views()) */
    const float qc = jj->q_c;
    const float qdc = jj->qd_c;
    set_main(jj, &x);
    jj->q_c = x.q;
    jj->qd_c = x.qd;
    float c_h[THMB_NJ];
    const bool ok = view_bounds(mon, v_h, epsv_h, ok_c, f_prev, &pre, ws, c_h, u_h, F_h, J_h, wide, f_next);
#if THMB_HYP_SHARE_Y
    if (!second) {
        /* where its bounds hold: besides its regressor (left in *ws), this view's centre (joint j at (x.q, x.qd)),
         * alpha = v_h, M^ (read in pre, eval_model()) and u, for the other's */
        sh->ok = can_share && ok;
        if (sh->ok) {
            sh->q = x.q;
            sh->qd = x.qd;
            ws->M_own = pre.M;
            for (int i = 0; i < THMB_NJ; i++) {
                sh->alpha[i] = v_h[i];
                sh->d.u0[i] = u_h[i];
            }
        }
    }
#endif
    for (int i = 0; i < THMB_NJ; i++) {
        v_h[i] = v_h[i] + c_h[i]; /* the same float sum as the view's alpha */
    }
    set_main(jj, &xv);
    jj->q_c = qc;
    jj->qd_c = qdc;
    return ok;
}

#if THMB_HYP_VIEWS_ONE
/* With several joints undecided (pick >= 0): the checks of the picked joint's views start from the jerk bounds its
 * own views gave when they last ran (j_views, else the last step's), not those of the other joint's views; the
 * joints' own j_bound go to j_keep until views_done(). Any estimate is valid once checked (docs/method.md section 5). */
static void views_begin(thmb_t *mon, int pick, float j_keep[THMB_NJ])
{
    for (int i = 0; (i < THMB_NJ) && (pick >= 0); i++) {
        thmb_joint_state_t *js = &mon->j[i];
        const float jv = mon->j_views[pick][i];
        j_keep[i] = js->j_bound;
        js->j_bound = (jv > 0.0f) ? jv : js->j_bound;
    }
}

/* After the picked joint's views (pick >= 0): what they leave for its next turn, their largest forcing bound and
 * their jerk bounds, or f_views = -1 where they failed (hyp_pick() then passes the joint over for a while); the
 * joints' own j_bound back. */
static void views_done(thmb_t *mon, int pick, bool ok, float f_next, const float Jb[THMB_NJ],
                       const float j_keep[THMB_NJ])
{
    if (pick >= 0) {
        mon->f_views[pick] = ok ? f_next : -1.0f;
        for (int i = 0; i < THMB_NJ; i++) {
            mon->j_views[pick][i] = ok ? Jb[i] : 0.0f;
            mon->j[i].j_bound = j_keep[i];
        }
    }
}
#endif

/*
 * The model bounds of the coming step with undecided joints (docs/method.md section 17). For each undecided joint j
 * and each of its hypotheses: the acceleration the model predicts at that hypothesis' state and the bound on the
 * difference to it (v_t, f_t for H_T; v_e, f_e for H_E), for the tests that hold under it. Every other test (and
 * the main state) uses the bound that holds under either: max over the hypotheses of F_h + |v_h - v| (about v
 * itself: c is 0 on this path, v_h holds a payload's centre); the jerk bound the largest; wide if any view was.
 */
static THMB_NOINLINE bool step_model_hyp(thmb_t *mon, const thmb_input_t *in, float v[THMB_NJ], float c[THMB_NJ],
                                         float epsv[THMB_NJ], float u[THMB_NJ], float F[THMB_NJ], float Jb[THMB_NJ],
                                         bool *wide)
{
    hull_t hl;
    uint32_t n_und = 0U; /* undecided joints */
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        hl.q[i] = js->q_v;
        hl.qd[i] = js->qd_v;
        hl.qu[0][i] = js->q_unc;
        hl.qdu[0][i] = js->qd_unc;
        hl.qu[1][i] = js->q_unc; /* read by set_views() only where hyp_on */
        hl.qdu[1][i] = js->qd_unc;
        if (js->hyp_on) {
            n_und++;
            hl.qu[1][i] = hull_w(js->q_v, hull_w(js->q_v, js->q_unc, js->ht_q, js->ht_qu), js->he_q, js->he_qu);
            hl.qdu[1][i] = hull_w(js->qd_v, hull_w(js->qd_v, js->qd_unc, js->ht_qd, js->ht_qdu), js->he_qd,
                                  js->he_qdu);
        }
        F[i] = 0.0f;
        Jb[i] = 0.0f;
        u[i] = 0.0f;
        c[i] = 0.0f;
    }
    *wide = false;
    const float f_prev = mon->f_prev_max;
    float f_next = 0.0f;
    bool ok = step_command(mon, in, v, epsv);
    float tau_c[THMB_NJ];
    thmb_trig_t tc;
    ok = ok && applied_torque(mon, v, tau_c, &tc);
    set_views(mon, &hl);
#if THMB_HYP_SHARE_Y
    model_ws_t ws_v; /* every view's model; the first hypothesis' regressor and M^ left for the second (hyp_share_t) */
    hyp_share_t sh_v;
    sh_v.ok = false;
    model_ws_t *const ws = &ws_v;
    hyp_share_t *const sh = &sh_v;
#else
    model_ws_t *const ws = NULL; /* each view in its own (step_bounds_cold()) */
    hyp_share_t *const sh = NULL;
#endif
#if THMB_HYP_VIEWS_ONE
    const int pick = (n_und > 1U) ? hyp_pick(mon, n_und) : -1;
    float j_keep[THMB_NJ];
    views_begin(mon, pick, j_keep);
#else
    (void)n_und;
#endif
    for (int j = 0; j < THMB_NJ; j++) {
        thmb_joint_state_t *jj = &mon->j[j];
        bool views = jj->hyp_on;
#if THMB_HYP_VIEWS_ONE
        const float f_prev_j = view_prior(mon, j, pick, f_prev, &views);
#else
        const float f_prev_j = f_prev;
#endif
        for (int k = 0; (k < 2) && views; k++) {
#if THMB_HYP_SHARE_Y
            const int hyp = (k == 0) ? hyp_first(mon) : (1 - hyp_first(mon)); /* the view evaluated in full first */
#else
            const int hyp = k;
#endif
            float vh[THMB_NJ];
            float fh[THMB_NJ];
            float jh[THMB_NJ];
            float uh[THMB_NJ];
            bool wh = false;
            const bool okh = hyp_view(mon, j, hyp, tau_c, &tc, v, epsv, ok, f_prev_j, ws, sh, vh, fh, jh, uh, &wh,
                                      &f_next);
            *wide = *wide || wh;
            hyp_store(jj, hyp, vh[j], fh[j], okh);
            ok = ok && okh;
            for (int i = 0; i < THMB_NJ; i++) {
                F[i] = maxf(F[i], (fh[i] + fabsf(vh[i] - v[i])) * BND_UP);
                Jb[i] = maxf(Jb[i], jh[i]);
                u[i] = maxf(u[i], uh[i]);
            }
        }
    }
#if THMB_HYP_VIEWS_ONE
    views_done(mon, pick, ok, f_next, Jb, j_keep);
#endif
    end_views(mon, &hl);
    if (!ok) {
        *wide = false;
        for (int i = 0; i < THMB_NJ; i++) {
            u[i] = 0.0f;
            F[i] = F_FALLBACK;
            Jb[i] = J_FALLBACK;
        }
    }
#if THMB_HYP_VIEWS_ONE
    hyp_others(mon, pick, v, F, ok);
#endif
    mon->f_prev_max = ok ? f_next : 0.0f;
    return ok;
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
    /* cycles since the last accepted step: 1, or across a gap (or refused desired samples) carried when at most
     * gap_max are missing, else the state is dropped (a backward jump included) */
    const uint32_t elapsed = in->cycle - mon->state_cycle;
    mon->state_cycle = in->cycle;
    const bool carry = (elapsed >= 2U) && ((elapsed - 1U) <= (uint32_t)mon->cfg.gap_max);
    const bool dropped = (elapsed != 1U) && !carry;
    if (gap) {
        mon->diag.cycle_gaps++;
        flags |= (uint32_t)THMB_FLAG_CYCLE_GAP;
    }
    thmb_step_const_t gg;
    const thmb_step_const_t *g = &mon->k;
    if (carry) {
        gap_geometry((float)elapsed * mon->k.dt, &gg);
        g = &gg;
    }
    mon->diag.steps++;
    bool hyp = false;
    for (int i = 0; i < THMB_NJ; i++) {
        thmb_joint_state_t *js = &mon->j[i];
        if (dropped) {
            js->lost = js->lost || js->state_ok;
            joint_restart(js);
        }
        flags |= step_joint_front(mon, i, in, g, carry, elapsed, &out->joint[i]);
        hyp = hyp || js->hyp_on;
    }
    float v[THMB_NJ];
    float c[THMB_NJ];
    float epsv[THMB_NJ];
    float u[THMB_NJ];
    float F[THMB_NJ];
    float Jb[THMB_NJ];
    bool wide = false;
    bool model_ok = false;
    if (hyp) {
        model_ok = step_model_hyp(mon, in, v, c, epsv, u, F, Jb, &wide);
    } else {
        const bool ok_v = step_command(mon, in, v, epsv);
        model_ok = main_bounds(mon, v, epsv, ok_v, c, u, F, Jb, &wide);
    }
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
        const float b[6] = {v[i], epsv[i], u[i], F[i], Jb[i], c[i]};
        flags |= step_joint_back(mon, i, in, b, model_ok, dropped, &out->joint[i]);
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
        js->lost = false;
        js->pend_n = 0U;
        js->cv_block = false;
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

/*
 * thmb_isolation.c - persistence, the isolation decision table, the validated state (set-membership velocity update,
 * substitution of an isolated sensor), its propagation across cycle gaps, the two single-fault hypotheses of a
 * PENDING joint and the values the controller used (docs/method.md sections 6, 9, 10 and 17).
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- step: isolation and validated state --------------------------------------------------------------------------- */

/* The isolation decision table (docs/method.md, "isolation"). fire_tach is already false where a TACHO decision is
 * blocked (cv_block). From NONE an encoder exceedance isolates the encoder only where its tachometer-free check
 * agrees (ev->enc_conf): else a tachometer error carried by the validated velocity can explain it. */
static THMB_INLINE uint8_t iso_decide(uint8_t iso0, bool fire_enc, bool fire_tach, bool fire_joint,
                                      const evidence_t *ev)
{
    if (iso0 == (uint8_t)THMB_ISO_ENCODER) {
        return fire_tach ? (uint8_t)THMB_ISO_BOTH : iso0;
    }
    if (iso0 == (uint8_t)THMB_ISO_TACHO) {
        return fire_enc ? (uint8_t)THMB_ISO_BOTH : iso0;
    }
    if (iso0 == (uint8_t)THMB_ISO_BOTH) {
        return iso0;
    }
    if (iso_undecided(iso0)) {
        /* a hypothesis is refuted by the tests that hold under it: the encoder's against H_T, the tachometer's
         * against H_E; both refuted (a plant disturbance, or two faults): undecided */
        if (fire_enc != fire_tach) {
            return fire_enc ? (uint8_t)THMB_ISO_ENCODER : (uint8_t)THMB_ISO_TACHO;
        }
        return iso0;
    }
    /* NONE */
    if (fire_enc && fire_tach) {
        const bool enc_larger = (ev->enc.r_iso.n * ev->tach.r_iso.d) >= (ev->tach.r_iso.n * ev->enc.r_iso.d);
        if (ev->trap_ok) {
            return (uint8_t)THMB_ISO_PENDING; /* both sensors agree with each other, not with the model */
        }
        return (enc_larger && ev->enc_conf) ? (uint8_t)THMB_ISO_ENCODER : (uint8_t)THMB_ISO_TACHO;
    }
    if (fire_enc) {
        return ev->enc_conf ? (uint8_t)THMB_ISO_ENCODER : (uint8_t)THMB_ISO_PENDING;
    }
    if (fire_tach) {
        return (uint8_t)THMB_ISO_TACHO;
    }
    return fire_joint ? (uint8_t)THMB_ISO_PENDING : iso0;
}

/* The persistence histories of joint i after this sample's tests, and which of them fire (persist_k of the last
 * persist_n checked samples exceed). */
static THMB_INLINE void iso_fire(thmb_t *mon, int i, const evidence_t *ev, bool *fire_enc, bool *fire_tach,
                                 bool *fire_joint)
{
    thmb_joint_state_t *js = &mon->j[i];
    const uint32_t mask = mon->pmask;
    const uint32_t k = (uint32_t)mon->cfg.persist_k;
    const uint8_t iso0 = js->isolation;
    /* with one sensor isolated, the other is the only one left: any of its exceedances counts */
    const bool ex_enc = ev->enc.ex || ((iso0 == (uint8_t)THMB_ISO_TACHO) && ev->ex_joint);
    const bool ex_tach = ev->tach.ex || ((iso0 == (uint8_t)THMB_ISO_ENCODER) && ev->ex_joint);
    if (ev->enc.checked) {
        js->hist_enc = ((js->hist_enc << 1U) | (ex_enc ? 1U : 0U)) & mask;
    }
    if (ev->tach.checked) {
        js->hist_tach = ((js->hist_tach << 1U) | (ex_tach ? 1U : 0U)) & mask;
    }
    if (ev->enc.checked || ev->tach.checked) {
        js->hist_joint = ((js->hist_joint << 1U) | (ev->ex_joint ? 1U : 0U)) & mask;
    }
    const bool undecided = iso_undecided(iso0);
    if (undecided && ev->cv_ran) {
        js->cv_block = ev->cv_ex; /* the curvature test speaks for the encoder: no TACHO while it fails */
    }
    *fire_enc = ev->enc.checked && THMB_RARE(ex_enc) && (popcount32(js->hist_enc) >= k);
    *fire_tach = ev->tach.checked && THMB_RARE(ex_tach) && (popcount32(js->hist_tach) >= k) &&
                 !(undecided && js->cv_block);
    *fire_joint = THMB_RARE(ev->ex_joint) && (popcount32(js->hist_joint) >= k);
}

/* A new isolation state iso of joint i (from iso0): leaving PENDING/ESCALATED for a sensor, the main state becomes
 * the surviving hypothesis; the histories restart and the envelope, window and curvature test re-seed. cv_failed:
 * the curvature test ran at this sample and was exceeded. */
static void iso_apply(thmb_joint_state_t *js, uint8_t iso0, uint8_t iso, bool cv_failed)
{
    js->isolation = iso;
    if (js->hyp_on && (iso == (uint8_t)THMB_ISO_ENCODER)) {
        const vstate_t x = {js->he_q, js->he_qd, js->he_qu, js->he_qdu};
        set_main(js, &x);
        js->fe_ok = false;
    } else if (js->hyp_on && (iso == (uint8_t)THMB_ISO_TACHO)) {
        const vstate_t x = {js->ht_q, js->ht_qd, js->ht_qu, js->ht_qdu};
        set_main(js, &x);
        js->ft_ok = false;
    } else {
        /* NONE -> PENDING: the hypotheses start after this sample's validation (hyp_on stays false) */
    }
    if (!iso_undecided(iso)) {
        js->hyp_on = false;
    } else if (!iso_undecided(iso0)) {
        js->cv_block = cv_failed;
    } else {
        /* PENDING -> ESCALATED: the hypotheses go on */
    }
    js->hist_enc = 0U;
    js->hist_tach = 0U;
    js->hist_joint = 0U;
    js->env_on = false; /* re-seed the envelope, the window and the curvature test with the new sensor status */
    js->win_on = false;
    js->cv_on = false;
}

/* Persistence, isolation and the PENDING time limit of joint i (elapsed: cycles since the last state); returns true
 * on a new isolation event. Leaving PENDING/ESCALATED for a sensor, the main state becomes the surviving
 * hypothesis (the substitute then starts from a state that never used the faulty sensor since the flag). */
static THMB_INLINE bool joint_isolate(thmb_t *mon, int i, const evidence_t *ev, uint32_t elapsed)
{
    thmb_joint_state_t *js = &mon->j[i];
    const uint8_t iso0 = js->isolation;
    bool fire_enc = false;
    bool fire_tach = false;
    bool fire_joint = false;
    iso_fire(mon, i, ev, &fire_enc, &fire_tach, &fire_joint);
    uint8_t iso = iso_decide(iso0, fire_enc, fire_tach, fire_joint, ev);
    if (THMB_RARE(iso == (uint8_t)THMB_ISO_PENDING)) {
        const uint32_t n = (iso0 == (uint8_t)THMB_ISO_PENDING) ? ((uint32_t)js->pend_n + elapsed) : 0U;
        js->pend_n = (uint16_t)((n < 0xFFFFU) ? n : 0xFFFFU);
        if (js->pend_n >= mon->cfg.pending_max) {
            iso = (uint8_t)THMB_ISO_ESCALATED;
        }
    }
    const bool event = (iso != iso0);
    if (THMB_RARE(event)) {
        iso_apply(js, iso0, iso, ev->cv_ran && ev->cv_ex);
    }
    return event;
}

/* Intersection of two intervals (centre, half-width), padded for rounding; the second one if they are disjoint. */
static THMB_INLINE void isect(float c1, float h1, float c2, float h2, float *c, float *h)
{
    const float lo = maxf(c1 - h1, c2 - h2);
    const float hi = minf(c1 + h1, c2 + h2);
    if (lo <= hi) {
        *c = 0.5f * (lo + hi);
        *h = ((0.5f * (hi - lo)) + (RND * (fabsf(lo) + fabsf(hi)))) * BND_UP;
    } else {
        *c = c2; /* disjoint: keep the fresh information */
        *h = h2;
    }
}

/* Velocity at the new sample predicted from state x: centre, half-width. */
static inline void pred_velocity(const vstate_t *x, const prop_t *p, float *c, float *h)
{
    const thmb_step_const_t *g = p->g;
    const float c1 = x->qd + (g->dt * p->v);
    *c = c1;
    *h = ((x->qdu + (g->dt * p->f)) + (p->j * g->dt2_h)) + (RND * (fabsf(c1) + (g->dt * fabsf(p->v))));
}

/* Model-aided encoder difference: (q_m[new] - q_m[last]) / h + h/2 v, remainder h/2 f + j h^2 / 3 (with a9: the
 * mean velocity over h is within h/2 qdd_max of the end velocity). */
static inline void diff_velocity(const prop_t *p, float qm, float q_prev, float enc_res, float *c, float *h)
{
    const thmb_step_const_t *g = p->g;
    const float c2 = ((qm - q_prev) * g->inv_dt) + (g->dt_h * p->v);
    *c = c2;
    *h = ((((enc_res * g->inv_dt)) + (g->dt_h * p->f)) + (p->j * g->dt2_3)) +
         (RND * (fabsf(c2) + ((fabsf(qm) + fabsf(q_prev)) * g->inv_dt)));
}

/* Validated velocity (centre, half-width) at the new sample from state x (known: x holds), the tacho sample vm
 * (tach_use) and the encoder difference to q_prev (diff_use); big_v when nothing is known. THMB_INLINE, as
 * validate_position(): with two callers (validate_state() and its cold copy) gcc keeps them out of line, their
 * outputs then go through memory (PUMA-3 step +289 est. M4 cycles, six joints +900). */
static THMB_INLINE void validate_velocity(const thmb_t *mon, int i, const jsample_t *s, const vstate_t *x,
                                          bool known, const prop_t *p, bool diff_use, bool tach_use, float *vv,
                                          float *vu)
{
    const thmb_joint_state_t *js = &mon->j[i];
    float pc = 0.0f;
    float ph = 0.0f;
    *vv = s->vdes;
    *vu = mon->k.big_v[i];
    if (known) {
        pred_velocity(x, p, &pc, &ph);
    }
    if (tach_use) {
        const float mh = mon->cfg.tach_noise[i] + (RND * fabsf(s->vm));
        *vv = s->vm;
        *vu = mh;
        if (known) {
            isect(pc, ph, s->vm, mh, vv, vu);
        }
    } else if (known) {
        *vv = pc;
        *vu = ph;
        if (diff_use) {
            float dc = 0.0f;
            float dh = 0.0f;
            diff_velocity(p, s->qm, js->q_prev, mon->cfg.enc_res_rad[i], &dc, &dh);
            isect(pc, ph, dc, dh, vv, vu);
        }
    } else if (diff_use) {
        /* re-acquire from the encoder difference: only |qdd| <= qdd_max is known (A9) */
        const prop_t a = p->a9 ? *p : prop_a9(&mon->k, mon->cfg.qdd_max[i]);
        diff_velocity(&a, s->qm, js->q_prev, mon->cfg.enc_res_rad[i], vv, vu);
    } else {
        /* unknown */
    }
}

/*
 * Validated position of joint i: the encoder sample itself when usable (not intersected with the prediction, so
 * that the encoder's one-step test stays local: a prediction carrying tacho history would let a slow tacho fault
 * look like an encoder fault); else the trapezoid of the validated velocities (vv, vu: the new one).
 */
static THMB_INLINE void validate_position(const thmb_t *mon, int i, const jsample_t *s, const vstate_t *x,
                                          bool known, const prop_t *p, bool enc_use, float vv, float vu, float *qv,
                                          float *qu)
{
    const thmb_step_const_t *k = &mon->k;
    *qv = s->qdes;
    *qu = k->big_q[i];
    if (enc_use) {
        *qv = s->qm;
        *qu = k->eq[i] + (RND * fabsf(s->qm));
    } else if (known) {
        /* rounding: one addition to q and the increment */
        const thmb_step_const_t *g = p->g;
        const float q = x->q + (g->dt_h * (x->qd + vv));
        *qv = q;
        *qu = ((x->qu + (g->dt_h * (x->qdu + vu))) + prop_trap_rem(p) +
               (FLT_EPSILON * (fabsf(q) + (g->dt * (fabsf(x->qd) + fabsf(vv)))))) * (1.0f + (4.0f * FLT_EPSILON));
    } else {
        /* unknown */
    }
}

/*
 * Keep a validated (centre, half-width) pair finite and within "unknown": a non-finite centre becomes the fallback
 * (the desired value), a non-finite or too wide half-width becomes big (the "unknown" width).
 */
static inline void limit_unknown(float *c, float *h, float fallback, float big)
{
    if (!fin(*c + *h) || (*h >= big)) { /* either NaN or infinite, or beyond FLT_MAX together */
        *c = fin(*c) ? *c : fallback;
        *h = big;
    }
}

/* The state x (known: it holds) propagated by p to the new sample with the given sensor use, limited and clamped. */
static THMB_INLINE vstate_t validate_state(const thmb_t *mon, int i, const jsample_t *s, vstate_t x, bool known,
                                           const prop_t *p, bool enc_use, bool diff_use, bool tach_use)
{
    const float big_q = mon->k.big_q[i];
    const float big_v = mon->k.big_v[i];
    float vv = 0.0f;
    float vu = 0.0f;
    float qv = 0.0f;
    float qu = 0.0f;
    validate_velocity(mon, i, s, &x, known, p, diff_use, tach_use, &vv, &vu);
    validate_position(mon, i, s, &x, known, p, enc_use, vv, vu, &qv, &qu);
    /* keep everything finite and within "unknown" */
    limit_unknown(&vv, &vu, s->vdes, big_v);
    limit_unknown(&qv, &qu, s->qdes, big_q);
    const vstate_t o = {maxf(-big_q, minf(big_q, qv)), maxf(-big_v, minf(big_v, vv)), qu, vu};
    return o;
}

/* validate_state() out of line, for the hypotheses (rare: an undecided joint). */
static THMB_NOINLINE vstate_t validate_state_cold(const thmb_t *mon, int i, const jsample_t *s, vstate_t x, bool known,
                                                  const prop_t *p, bool enc_use, bool diff_use, bool tach_use)
{
    return validate_state(mon, i, s, x, known, p, enc_use, diff_use, tach_use);
}

/* Controller values: validated (substitution) or the last raw samples that passed validation. */
static THMB_INLINE void controller_values(thmb_joint_state_t *js, const jsample_t *s, bool substitution,
                                          bool enc_raw, bool tach_raw, float eq, float ev)
{
    if (enc_raw) {
        js->q_hold = s->qm;
    }
    if (tach_raw) {
        js->qd_hold = s->vm;
    }
    js->have_hold = js->have_hold || (enc_raw && tach_raw);
    const bool use_v = substitution || !js->have_hold;
    js->q_c = use_v ? js->q_v : js->q_hold;
    js->qd_c = use_v ? js->qd_v : js->qd_hold;
    /*
     * Without substitution the monitor cannot know which value the controller used for a sample that the
     * monitor rejected: the controller's own reading (within eq of the truth, the truth within q_unc of q_v)
     * or its last one (q_hold = q_c). |q_ctrl - q_c| <= |q_c - q_v| + q_unc + eq covers both; step_model()
     * adds Kp and Kd times these to the commanded-acceleration uncertainty (docs/method.md, "controller values").
     */
    js->cq_unc = 0.0f;
    js->cv_unc = 0.0f;
    if (!substitution) {
        if (!enc_raw) {
            js->cq_unc = (fabsf(js->q_c - js->q_v) + js->q_unc) + eq;
        }
        if (!tach_raw) {
            js->cv_unc = (fabsf(js->qd_c - js->qd_v) + js->qd_unc) + ev;
        }
    }
}

/*
 * The two single-fault hypotheses of a PENDING/ESCALATED joint at the new sample (docs/method.md section 17).
 * H_T (tachometer faulty) is the state a TACHO isolation would have: the encoder and the model, with the forcing
 * bound f_t computed for it (or only |qdd| <= qdd_max where f_t does not hold); H_E (encoder faulty) the state an
 * ENCODER isolation would have: the tachometer and the model. start: the joint went PENDING at this sample; H_T
 * then starts from the encoder difference (A9), H_E from the window's tacho-integrated position when the window
 * ran (the encoder trusted at the window start, A10), else from the main state.
 */
static THMB_NOINLINE void joint_hypotheses(thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, bool start,
                             const evidence_t *ev)
{
    thmb_joint_state_t *js = &mon->j[i];
    const thmb_step_const_t *k = &mon->k;
    const bool diff_use = s->enc_ok && js->prev_enc;
    if (start) {
        const vstate_t none = {s->qdes, s->vdes, k->big_q[i], k->big_v[i]};
        const vstate_t t = validate_state_cold(mon, i, s, none, false, gp, s->enc_ok, diff_use, false);
        js->ht_q = t.q;
        js->ht_qd = t.qd;
        js->ht_qu = t.qu;
        js->ht_qdu = t.qdu;
        js->he_q = js->q_v;
        js->he_qu = js->q_unc;
        if (ev->win_ran) {
            /* A10: the fault began within the window; each hypothesis trusts the other sensor at its start: H_E's
             * position the window's tacho-integrated one, H_T's velocity the model-integrated one (not when the
             * model itself failed: a plant disturbance) */
            const float dt = k->dt;
            const float n = (float)js->win_n;
            const float qt = js->win_q0 + js->win_trap;
            const float qd = js->win_qd0 + js->win_vint;
            js->he_q = qt;
            js->he_qu = ((((k->eq[i] + (n * dt * mon->cfg.tach_noise[i])) + js->win_jint) +
                          (js->win_rnd + (RND * (fabsf(js->win_q0) + fabsf(js->win_trap))))) +
                         (FLT_EPSILON * fabsf(qt))) * BND_UP;
            const float qdu = (((mon->cfg.tach_noise[i] + js->win_fint) +
                                (js->win_rnd + (RND * (fabsf(js->win_qd0) + fabsf(js->win_vint))))) +
                               (FLT_EPSILON * fabsf(qd))) * BND_UP;
            if (!(ev->trap_ok && ev->enc.ex && ev->tach.ex)) {
                isect(t.qd, t.qdu, qd, qdu, &js->ht_qd, &js->ht_qdu);
            }
        }
        js->he_qd = js->qd_v;
        js->he_qdu = js->qd_unc;
        js->hyp_on = true;
        js->ft_ok = false;
        js->fe_ok = false;
#if THMB_HYP_VIEWS_ONE
        mon->f_views[i] = 0.0f;
        for (int r = 0; r < THMB_NJ; r++) {
            mon->j_views[i][r] = 0.0f;
        }
#endif
        return;
    }
    const vstate_t xt = {js->ht_q, js->ht_qd, js->ht_qu, js->ht_qdu};
    const vstate_t xe = {js->he_q, js->he_qd, js->he_qu, js->he_qdu};
    prop_t pt = *gp;
    prop_t pe = *gp;
    if (!gp->a9) {
        const prop_t a = prop_a9(k, mon->cfg.qdd_max[i]);
        pt = js->ft_ok ? prop_step(k, js->v_t, js->f_t, js->j_bound) : a;
        pe = js->fe_ok ? prop_step(k, js->v_e, js->f_e, js->j_bound) : a;
    }
    const vstate_t t = validate_state_cold(mon, i, s, xt, state_known(mon, i, &xt), &pt, s->enc_ok, diff_use, false);
    const vstate_t e = validate_state_cold(mon, i, s, xe, state_known(mon, i, &xe), &pe, false, false, s->tach_ok);
    js->ht_q = t.q;
    js->ht_qd = t.qd;
    js->ht_qu = t.qu;
    js->ht_qdu = t.qdu;
    js->he_q = e.q;
    js->he_qd = e.qd;
    js->he_qu = e.qu;
    js->he_qdu = e.qdu;
}

/* joint_hypotheses() on copies of the sample, the propagation and the evidence, so that the caller's never have
 * their address taken and stay in registers (see joint_tests()). */
static THMB_INLINE void joint_hypotheses_copy(thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, bool start,
                                              const evidence_t *ev)
{
    const evidence_t evc = *ev;
    const jsample_t sc = *s;
    const prop_t pc = *gp;
    joint_hypotheses(mon, i, &sc, &pc, start, &evc);
}

/*
 * Validated state of joint i at the new sample (docs/method.md, "validated state"), propagated by gp from the last
 * one. Velocity: a set-membership update, the tacho interval intersected with the model propagation of the last
 * validated velocity (so a tacho drift faster than the model allows empties the intersection: the tacho test
 * fires); without a usable tacho the propagation intersected with the model-aided encoder difference. Position:
 * validate_position(). Then the hypotheses of an undecided joint and the controller's values. common: the joint was
 * in its common state at this sample (joint_common(): the state known, the last encoder sample accepted).
 */
static THMB_INLINE void joint_validate(thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, bool enc_use,
                                       bool tach_use, bool enc_raw, bool tach_raw, bool common, const evidence_t *ev)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const bool diff_use = enc_use && (common || js->prev_enc);
    const vstate_t o = validate_state(mon, i, s, main_state(js), common || js->state_ok, gp, enc_use, diff_use,
                                      tach_use);
    const bool undecided = iso_undecided(js->isolation);
    if (THMB_RARE(undecided && js->hyp_on)) {
        joint_hypotheses_copy(mon, i, s, gp, false, ev);
    }
    set_main(js, &o);
    if (THMB_RARE(undecided && !js->hyp_on)) {
        joint_hypotheses_copy(mon, i, s, gp, true, ev);
    }
    controller_values(js, s, cfg->substitution, enc_raw, tach_raw, mon->k.eq[i], cfg->tach_noise[i]);
}

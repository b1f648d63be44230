/*
 * thmb_isolation.c - persistence, the isolation decision table, the validated state (set-membership velocity update,
 * substitution of an isolated sensor) and the values the controller used (docs/method.md sections 6, 9, 10).
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- step: isolation and validated state --------------------------------------------------------------------------- */

/* The isolation decision table (docs/method.md, "isolation"). */
static uint8_t iso_decide(uint8_t iso0, bool fire_enc, bool fire_tach, bool fire_joint, const evidence_t *ev)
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
    /* NONE or PENDING */
    if (fire_enc && fire_tach) {
        const bool enc_larger = (ev->enc.r_iso.n * ev->tach.r_iso.d) >= (ev->tach.r_iso.n * ev->enc.r_iso.d);
        if (ev->trap_ok) {
            return (uint8_t)THMB_ISO_PENDING; /* both sensors agree with each other, not with the model */
        }
        return enc_larger ? (uint8_t)THMB_ISO_ENCODER : (uint8_t)THMB_ISO_TACHO;
    }
    if (fire_enc) {
        return (uint8_t)THMB_ISO_ENCODER;
    }
    if (fire_tach) {
        return (uint8_t)THMB_ISO_TACHO;
    }
    return fire_joint ? (uint8_t)THMB_ISO_PENDING : iso0;
}

/* Persistence and isolation of joint i; returns true on a new isolation event. */
static bool joint_isolate(thmb_t *mon, int i, const evidence_t *ev)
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
    const bool fire_enc = ev->enc.checked && ex_enc && (popcount32(js->hist_enc) >= k);
    const bool fire_tach = ev->tach.checked && ex_tach && (popcount32(js->hist_tach) >= k);
    const bool fire_joint = ev->ex_joint && (popcount32(js->hist_joint) >= k);
    const uint8_t iso = iso_decide(iso0, fire_enc, fire_tach, fire_joint, ev);
    const bool event = (iso != iso0);
    if (event) {
        js->isolation = iso;
        js->hist_enc = 0U;
        js->hist_tach = 0U;
        js->hist_joint = 0U;
        js->env_on = false; /* re-seed the envelope and the window with the new sensor status */
        js->win_on = false;
    }
    return event;
}

/* Intersection of two intervals (centre, half-width), padded for rounding; the second one if they are disjoint. */
static inline void isect(float c1, float h1, float c2, float h2, float *c, float *h)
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

/* Velocity at the new sample predicted from the validated state of the last step: centre, half-width. */
static void pred_velocity(const thmb_t *mon, int i, float *c, float *h)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const float dt = mon->k.dt;
    const float c1 = js->qd_v + (dt * js->v);
    *c = c1;
    *h = ((js->qd_unc + (dt * js->f_bound)) + (js->j_bound * mon->k.dt2_h)) + (RND * (fabsf(c1) + (dt * fabsf(js->v))));
}

/* Model-aided encoder difference: (q_m[k+1] - q_m[k]) / dt + dt/2 v_k, remainder dt/2 F + J dt^2 / 3. */
static void diff_velocity(const thmb_t *mon, int i, const jsample_t *s, float *c, float *h)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const thmb_step_const_t *k = &mon->k;
    const float inv_dt = k->inv_dt;
    const float c2 = ((s->qm - js->q_prev) * inv_dt) + (k->dt_h * js->v);
    *c = c2;
    *h = ((((k->eq_dt[i]) + (k->dt_h * js->f_bound)) + (js->j_bound * k->dt2_3)) +
          (RND * (fabsf(c2) + ((fabsf(s->qm) + fabsf(js->q_prev)) * inv_dt))));
}

/* Validated velocity (centre, half-width) of joint i at the new sample; big_v when unknown. */
static void validate_velocity(const thmb_t *mon, int i, const jsample_t *s, bool enc_use, bool tach_use, float *vv,
                              float *vu)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const bool prev = js->state_ok;
    float pc = 0.0f;
    float ph = 0.0f;
    *vv = s->vdes;
    *vu = mon->k.big_v[i];
    if (prev) {
        pred_velocity(mon, i, &pc, &ph);
    }
    if (tach_use) {
        const float mh = mon->cfg.tach_noise[i] + (RND * fabsf(s->vm));
        *vv = s->vm;
        *vu = mh;
        if (prev) {
            isect(pc, ph, s->vm, mh, vv, vu);
        }
    } else if (prev) {
        *vv = pc;
        *vu = ph;
        if (enc_use && js->prev_enc) {
            float dc = 0.0f;
            float dh = 0.0f;
            diff_velocity(mon, i, s, &dc, &dh);
            isect(pc, ph, dc, dh, vv, vu);
        }
    } else {
        /* unknown */
    }
}

/*
 * Validated position of joint i: the encoder sample itself when usable (not intersected with the prediction, so
 * that the encoder's one-step test stays local: a prediction carrying tacho history would let a slow tacho fault
 * look like an encoder fault); else the trapezoid of the validated velocities (vv, vu: the new one).
 */
static void validate_position(const thmb_t *mon, int i, const jsample_t *s, bool enc_use, float vv, float vu,
                              float *qv, float *qu)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const thmb_step_const_t *k = &mon->k;
    const float dt = k->dt;
    *qv = s->qdes;
    *qu = k->big_q[i];
    if (enc_use) {
        *qv = s->qm;
        *qu = k->eq[i] + (RND * fabsf(s->qm));
    } else if (js->state_ok) {
        /* rounding: one addition to q_v and the increment */
        const float q = js->q_v + (k->dt_h * (js->qd_v + vv));
        *qv = q;
        *qu = ((js->q_unc + (k->dt_h * (js->qd_unc + vu))) + (js->j_bound * k->dt3_12) +
               (FLT_EPSILON * (fabsf(q) + (dt * (fabsf(js->qd_v) + fabsf(vv)))))) * (1.0f + (4.0f * FLT_EPSILON));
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

/* Controller values: validated (substitution) or the last raw samples that passed validation. */
static void controller_values(thmb_joint_state_t *js, const jsample_t *s, bool substitution, bool enc_raw,
                              bool tach_raw, float eq, float ev)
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
 * Validated state of joint i at the new sample (docs/method.md, "validated state"). Velocity: a set-membership
 * update, the tacho interval intersected with the model propagation of the last validated velocity (so a tacho
 * drift faster than the model allows empties the intersection: the tacho test fires); without a usable tacho the
 * propagation intersected with the model-aided encoder difference. Position: validate_position(). Also the
 * controller's values.
 */
static void joint_validate(thmb_t *mon, int i, const jsample_t *s, bool enc_use, bool tach_use, bool enc_raw,
                           bool tach_raw)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const float big_q = mon->k.big_q[i];
    const float big_v = mon->k.big_v[i];
    float vv = 0.0f;
    float vu = 0.0f;
    float qv = 0.0f;
    float qu = 0.0f;
    validate_velocity(mon, i, s, enc_use, tach_use, &vv, &vu);
    validate_position(mon, i, s, enc_use, vv, vu, &qv, &qu);
    /* keep everything finite and within "unknown" */
    limit_unknown(&vv, &vu, s->vdes, big_v);
    limit_unknown(&qv, &qu, s->qdes, big_q);
    js->qd_v = maxf(-big_v, minf(big_v, vv));
    js->q_v = maxf(-big_q, minf(big_q, qv));
    js->q_unc = qu;
    js->qd_unc = vu;
    controller_values(js, s, cfg->substitution, enc_raw, tach_raw, mon->k.eq[i], cfg->tach_noise[i]);
}

/*
 * thmb_tests.c - the tests of one joint in one step (docs/method.md): the one-step test from the validated state and the
 * model-free encoder/tacho pair test (section 6), the accumulated P-norm envelope (section 7), the consistency
 * window (section 8) and FIXED mode's constant bounds (section 12).
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- step: tests ------------------------------------------------------------------------------------------------ */

static THMB_INLINE void frac_max(frac_t *acc, frac_t x)
{
    if ((x.n * acc->d) > (acc->n * x.d)) {
        *acc = x;
    }
}

/* The output ratio: one division per channel and step. */
static float frac_value(frac_t f)
{
    const float r = f.n / f.d;
    return fin(r) ? r : 1.0e30f;
}

static THMB_INLINE void chan_init(chan_t *ch)
{
    ch->r.n = 0.0f;
    ch->r.d = 1.0f;
    ch->r_iso.n = 0.0f;
    ch->r_iso.d = 1.0f;
    ch->lo = -FLT_MAX;
    ch->hi = FLT_MAX;
    ch->tests = 0U;
    ch->checked = false;
    ch->ex = false;
}

/* |stat| <= bound on channel ch, interval centre +- bound on the residual scale; returns true on an exceedance. */
static THMB_INLINE bool chan_test(chan_t *ch, float stat, float bound, float centre, uint8_t test_bit)
{
    const frac_t x = {fabsf(stat), bound + FLT_MIN};
    frac_max(&ch->r, x);
    ch->lo = maxf(ch->lo, centre - bound);
    ch->hi = minf(ch->hi, centre + bound);
    const bool ex = !(fabsf(stat) <= bound);
    if (THMB_RARE(ex)) {
        ch->tests |= test_bit;
    }
    ch->checked = true;
    return ex;
}

static inline void chan_out(const chan_t *ch, thmb_channel_out_t *o)
{
    o->checked = ch->checked;
    o->tests = ch->tests;
    o->ratio = ch->checked ? frac_value(ch->r) : 0.0f;
    /* no test: [0, 0]; tests that disagree (only after an exceedance): the gap between them */
    float lo = 0.0f;
    float hi = 0.0f;
    if (ch->checked) {
        lo = ch->lo;
        hi = ch->hi;
        if (lo > hi) {
            lo = ch->hi;
            hi = ch->lo;
        }
    }
    if (!fin(hi - lo)) { /* either end NaN or infinite (or the width beyond FLT_MAX) */
        lo = 0.0f;
        hi = 0.0f;
    }
    o->lo = lo;
    o->hi = hi;
}

/* FIXED mode: constant bounds on the measured errors (the test bed's baseline). */
static void tests_fixed(const thmb_config_t *cfg, int i, const jsample_t *s, evidence_t *ev)
{
    if (s->enc_ok) {
        ev->enc.ex = chan_test(&ev->enc, s->qdes - s->qm, cfg->fixed_pos[i], 0.0f, (uint8_t)THMB_TEST_FIXED);
        ev->enc.r_iso = ev->enc.r;
    }
    if (s->tach_ok) {
        ev->tach.ex = chan_test(&ev->tach, s->vdes - s->vm, cfg->fixed_vel[i], 0.0f, (uint8_t)THMB_TEST_FIXED);
        ev->tach.r_iso = ev->tach.r;
    }
}

/* Test 1, encoder: one step (or across a gap, p->a9) ahead from the validated state x. Returns the exceedance. */
static THMB_INLINE bool test_step_enc(const thmb_t *mon, int i, const jsample_t *s, const vstate_t *x, const prop_t *p, float mq,
                          chan_t *ch)
{
    const thmb_step_const_t *g = p->g;
    const float pred = (x->q + (g->dt * x->qd)) + (g->dt2_h * p->v);
    const float B = ((((mon->k.eq[i] + x->qu) + (g->dt * x->qdu)) + (g->dt2_h * p->f)) + ((p->j * g->dt3_6) + mq)) *
                    BND_UP;
    const bool ex = chan_test(ch, s->qm - pred, B, s->qdes - pred, (uint8_t)THMB_TEST_STEP);
    ch->r_iso = ch->r;
    return ex;
}

/* Test 1, tachometer: one step (or across a gap) ahead from the validated state x. Returns the exceedance. */
static THMB_INLINE bool test_step_tach(const thmb_t *mon, int i, const jsample_t *s, const vstate_t *x, const prop_t *p, float mv,
                           chan_t *ch)
{
    const thmb_step_const_t *g = p->g;
    const float pred = x->qd + (g->dt * p->v);
    const float B = ((((mon->cfg.tach_noise[i] + x->qdu) + (g->dt * p->f)) + (p->j * g->dt2_h)) + mv) * BND_UP;
    const bool ex = chan_test(ch, s->vm - pred, B, s->vdes - pred, (uint8_t)THMB_TEST_STEP);
    ch->r_iso = ch->r;
    return ex;
}

/* The one-step tests out of line, for a gap's tests and the hypotheses' (rare). */
static THMB_NOINLINE bool test_step_enc_cold(const thmb_t *mon, int i, const jsample_t *s, const vstate_t *x,
                                             const prop_t *p, float mq, chan_t *ch)
{
    return test_step_enc(mon, i, s, x, p, mq, ch);
}

static THMB_NOINLINE bool test_step_tach_cold(const thmb_t *mon, int i, const jsample_t *s, const vstate_t *x,
                                              const prop_t *p, float mv, chan_t *ch)
{
    return test_step_tach(mon, i, s, x, p, mv, ch);
}

/* The tachometer's one-step check without the validated state's memory: the last raw sample propagated one step.
 * A slow acceleration error (a model error, or an encoder drift the model follows) moves the intersected state away
 * from a healthy tachometer; a tachometer fault of this sample also leaves this check. */
static bool tach_memoryless_ex(const thmb_t *mon, int i, float vm, prop_t p)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const thmb_step_const_t *g = p.g;
    const float c = (vm - js->qd_prev) - (g->dt * p.v);
    const float B = (((2.0f * mon->cfg.tach_noise[i]) + (g->dt * p.f)) + (p.j * g->dt2_h) +
                     (RND * ((fabsf(vm) + fabsf(js->qd_prev)) + (g->dt * fabsf(p.v))))) * BND_UP;
    return !(fabsf(c) <= B);
}

/*
 * The encoder's one-step check without the tachometer (docs/method.md section 6), from the older of its two anchors
 * (n steps ago, encoder sample q_0): q_n - q_0 = n dt qd_n - sum_i dt^2 (i - 1/2) qdd_i gives the velocity at the last
 * sample q_n to (2 eq + G dt^2 n^2 / 2) / (n dt) (G = tf_g, the largest F_i + J_i dt), so the new sample's
 * prediction is off by at most 2 eq (1 + 1/n) + G dt^2 n / 2 + dt^2/2 f + J dt^3/6 (+ rounding). A slow tachometer
 * fault drags the validated velocity, and with it the encoder's one-step prediction; it cannot move this check.
 * Returns true when it is exceeded, or when no anchor has a step (nothing can have leaked: the exceedance stands).
 */
static bool enc_anchor_ex(const thmb_t *mon, int i, float qm, prop_t p)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const int a = (int)js->tf_old;
    if (!js->tf_ok || (js->tf_n == 0U) || !js->prev_enc) {
        return true;
    }
    const thmb_step_const_t *g = p.g;
    const float inv = 1.0f / (float)js->tf_n;
    const float pv = g->dt2_h * p.v;
    const float inc = ((js->q_prev - js->tf_q0[a]) + js->tf_vm[a]) * inv;
    const float c = ((qm - js->q_prev) - inc) - pv;
    const float r = RND * (((fabsf(qm) + (2.0f * fabsf(js->q_prev))) + fabsf(inc)) +
                           (((fabsf(js->tf_q0[a]) + fabsf(js->tf_vm[a])) * inv) + fabsf(pv)));
    const float B = ((((2.0f * mon->k.eq[i]) * (1.0f + inv)) + ((js->tf_g[a] * g->dt2_h) * (float)js->tf_n)) +
                     (((g->dt2_h * p.f) + (p.j * g->dt3_6)) + (2.0f * r))) * BND_UP;
    return !(fabsf(c) <= B);
}

/* The model-free pair test: encoder difference vs tacho trapezoid (both sensors accepted at both samples). */
static THMB_INLINE void test_pair(const thmb_t *mon, int i, const jsample_t *s, float mq, evidence_t *ev)
{
    const thmb_step_const_t *k = &mon->k;
    const thmb_joint_state_t *js = &mon->j[i];
    /* encoder difference vs tacho trapezoid: no model; trapezoid remainder dt^3/12 |jerk| */
    const float c = (s->qm - js->q_prev) - (k->dt_h * (s->vm + js->qd_prev));
    const float B = ((((2.0f * k->eq[i]) + (k->dt * mon->cfg.tach_noise[i])) + (js->j_bound * k->dt3_12)) + mq) * BND_UP;
    const frac_t x = {fabsf(c), B + FLT_MIN};
    frac_max(&ev->enc.r, x);
    if (THMB_RARE(!(fabsf(c) <= B))) {
        ev->ex_joint = true;
        ev->enc.tests |= (uint8_t)THMB_TEST_STEP;
        ev->tach.tests |= (uint8_t)THMB_TEST_STEP;
    } else {
        ev->trap_ok = true;
    }
}

/* Test 2: propagate the nominal error and the two P-norm deviation bounds by one step, then test. */
static THMB_INLINE void tests_envelope(thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const thmb_env_const_t *env = &mon->env[i];
    const float dt = mon->k.dt;
    const float dt2h = mon->k.dt2_h;
    const float J = js->j_bound;
    const float dq = ((s->qdes - js->q_des) - (dt * js->qd_des)) - (dt2h * js->qdd_des);
    const float dv = (s->vdes - js->qd_des) - (dt * js->qdd_des);
    const float a1 = env->phi[0][0] * js->env_e;
    const float a2 = env->phi[0][1] * js->env_ed;
    const float b1 = env->phi[1][0] * js->env_e;
    const float b2 = env->phi[1][1] * js->env_ed;
    const float ne = (a1 + a2) + dq;
    const float ned = (b1 + b2) + dv;
    /* one step of the recursion: rounding of the nominal update, jerk remainder (dt^3/6, dt^2/2) J */
    const float rq = RND * ((((fabsf(a1) + fabsf(a2)) + fabsf(s->qdes - js->q_des)) + fabsf(ne)) +
                            (dt * (fabsf(js->qd_des) + (dt * fabsf(js->qdd_des)))));
    const float rv = RND * ((((fabsf(b1) + fabsf(b2)) + fabsf(s->vdes - js->qd_des)) + fabsf(ned)) +
                            (dt * fabsf(js->qdd_des)));
    const float bq = (J * mon->k.dt3_6) + rq;
    const float bv = (J * dt2h) + rv;
    js->env_e = ne;
    js->env_ed = ned;
    js->env_be = ((env->pos.rho * js->env_be) + (env->pos.gam * js->d_bound)) + ((bq * env->pos.nq) + (bv * env->pos.nv));
    js->env_bv = ((env->vel.rho * js->env_bv) + (env->vel.gam * js->d_bound)) + ((bq * env->vel.nq) + (bv * env->vel.nv));
    /* one check for the four: a sum is NaN or infinite when one of them is (or when it overflows, also refused) */
    if (THMB_RARE(!fin((js->env_be + js->env_bv) + (ne + ned)))) {
        js->env_on = false;
        return;
    }
    if (s->enc_ok) {
        const float em = s->qdes - s->qm;
        const float B = (((env->pos.proj * js->env_be) + mon->k.eq[i]) +
                         ((RND * (fabsf(em) + fabsf(ne))) + mq)) * BND_UP;
        ev->ex_joint = chan_test(&ev->enc, em - ne, B, ne, (uint8_t)THMB_TEST_ENVELOPE) || ev->ex_joint;
    }
    if (s->tach_ok) {
        const float edm = s->vdes - s->vm;
        const float B = (((env->vel.proj * js->env_bv) + cfg->tach_noise[i]) +
                         ((RND * (fabsf(edm) + fabsf(ned))) + mv)) * BND_UP;
        ev->ex_joint = chan_test(&ev->tach, edm - ned, B, ned, (uint8_t)THMB_TEST_ENVELOPE) || ev->ex_joint;
    }
}

/* Test 3: the consistency window (both sensors accepted and healthy, the last tacho sample too). c_et is joint
 * evidence; c_tm holds only while the position the forcing bound assumed is right, so it isolates the tachometer
 * only where that bound covers an encoder fault too (undecided: the bound of the hypotheses' hull), else it is joint
 * evidence (docs/method.md section 10). */
static THMB_INLINE void tests_window(thmb_t *mon, int i, const jsample_t *s, float mq, float mv, bool und,
                                     evidence_t *ev)
{
    const thmb_config_t *cfg = &mon->cfg;
    thmb_joint_state_t *js = &mon->j[i];
    const float dt = mon->k.dt;
    const float dt2h = mon->k.dt2_h;
    const float J = js->j_bound;
    const float eq = mon->k.eq[i];
    const float evn = cfg->tach_noise[i];
    js->win_n = (uint16_t)(js->win_n + 1U);
    js->win_trap += mon->k.dt_h * (js->qd_prev + s->vm);
    js->win_vint += dt * js->v;
    js->win_fint += (dt * js->f_bound) + (J * dt2h);
    js->win_jint += J * mon->k.dt3_12;
    js->win_rnd += FLT_EPSILON * ((fabsf(js->win_trap) + fabsf(js->win_vint)) + (dt * (fabsf(s->vm) + fabsf(js->v))));
    const float n = (float)js->win_n;
    const float qt = js->win_q0 + js->win_trap;
    const float tach_int = (((n * dt * evn) + js->win_jint) + (js->win_rnd + (RND * (fabsf(js->win_q0) + fabsf(js->win_trap))))) * BND_UP;
    const float cet = (s->qm - js->win_q0) - js->win_trap;
    const float Bet = (((2.0f * eq) + tach_int) + mq) * BND_UP;
    const float ctm = (s->vm - js->win_qd0) - js->win_vint;
    const float Btm = (((2.0f * evn) + js->win_fint) +
                       ((js->win_rnd + (RND * (fabsf(js->win_qd0) + fabsf(js->win_vint)))) + mv)) * BND_UP;
    ev->win_ran = true;
    /* c_et: joint evidence, reported on both channels */
    const frac_t x = {fabsf(cet), Bet + FLT_MIN};
    frac_max(&ev->tach.r, x);
    if (chan_test(&ev->enc, cet, Bet, s->qdes - qt, (uint8_t)THMB_TEST_WINDOW)) {
        ev->ex_joint = true;
        ev->tach.tests |= (uint8_t)THMB_TEST_WINDOW;
    }
    if (chan_test(&ev->tach, ctm, Btm, s->vdes - (js->win_qd0 + js->win_vint), (uint8_t)THMB_TEST_WINDOW)) {
        if (und) {
            ev->tach.ex = true;
        } else {
            ev->ex_joint = true;
        }
    }
    if (und) {
        const frac_t y = {fabsf(ctm), Btm + FLT_MIN};
        frac_max(&ev->tach.r_iso, y);
    }
    if (js->win_n >= cfg->window_steps) {
        js->win_on = false; /* reopened at this sample */
    }
}

/*
 * Test 4: the encoder's curvature against the model (docs/method.md section 8). Over the last two half-windows of
 * m = curv_steps steps, the second difference e_m(P2) - 2 e_m(P1) + e_m(P0) of the measured error equals the
 * model's (the ZOH double integral of -(v - qdd_d) and the desired trajectory's remainders) plus a triangular-kernel
 * sum of the acceleration errors |qdd - v| <= f and of the jerk remainders: no tachometer, no initial velocity. Each
 * half accumulates from zero; the pair combines them exactly (me(2m) - 2 me(m) = me_2 + m dt mv_1 - me_1), so the
 * test slides by one half. An encoder drift has no curvature, but it moves the true arm off the measured pose, where
 * gravity and inertia differ: the acceleration error then grows past f. va, f: the acceleration predicted for the
 * state the test is about and the bound on the difference (v_t, f_t while undecided: the encoder-trusting hypothesis
 * H_T; else v, F). Exceeded: the encoder (undecided: H_T refuted), else joint evidence.
 */
static THMB_NOINLINE void tests_curv(thmb_t *mon, int i, const jsample_t *s, float va, float f, bool und, evidence_t *ev)
{
    const thmb_step_const_t *k = &mon->k;
    thmb_joint_state_t *js = &mon->j[i];
    const float dt = k->dt;
    const float dt2h = k->dt2_h;
    const float J = js->j_bound;
    const float w = va - js->qdd_des;
    const float dd = s->qdes - js->q_des;
    const float dq = (dd - (dt * js->qd_des)) - (dt2h * js->qdd_des);
    const float dv = (s->vdes - js->qd_des) - (dt * js->qdd_des);
    const float me = ((js->cv_me + (dt * js->cv_mv)) - (dt2h * w)) + dq;
    const float mvn = (js->cv_mv - (dt * w)) + dv;
    const float pos = (dt2h * f) + (J * k->dt3_6);
    /* rounding: each operation's result, and the velocity-level errors carried into the position level */
    js->cv_rv += RND * (((fabsf(mvn) + fabsf(js->cv_mv)) + (dt * fabsf(w))) + (fabsf(dv) + (dt * fabsf(js->qdd_des))));
    js->cv_rnd += (dt * js->cv_rv) +
                  (RND * ((((fabsf(me) + fabsf(js->cv_me)) + (dt * fabsf(js->cv_mv))) + (dt2h * fabsf(w))) +
                          ((fabsf(dq) + fabsf(dd)) + (dt * (fabsf(js->qd_des) + fabsf(js->qdd_des))))));
    js->cv_me = me;
    js->cv_mv = mvn;
    js->cv_fm = (js->cv_fm + (dt * js->cv_fv)) + pos;
    js->cv_fv += (dt * f) + (J * dt2h);
    js->cv_fpos += pos;
    js->cv_n = (uint16_t)(js->cv_n + 1U);
    if (js->cv_n < mon->cfg.curv_steps) {
        return;
    }
    /* a half-window ends at this sample */
    if (!s->enc_ok) {
        js->cv_on = false; /* reopened at the next usable encoder sample */
        js->cv_prev = false;
        return;
    }
    const float e2 = s->qdes - s->qm;
    if (js->cv_prev) {
        const float mh = (float)mon->cfg.curv_steps * dt;
        const float model = (me - js->cv_me1) + (mh * js->cv_mv1);
        const float centre = ((2.0f * js->cv_e1) - js->cv_e0) + model;
        const float kern = ((js->cv_fm - js->cv_fm1) + (mh * js->cv_fv1)) + (2.0f * js->cv_fpos1);
        const float mag = (((fabsf(e2) + (2.0f * fabsf(js->cv_e1))) + fabsf(js->cv_e0)) +
                           (((fabsf(me) + fabsf(js->cv_me1)) + (mh * fabsf(js->cv_mv1))) +
                            ((fabsf(js->cv_fm) + fabsf(js->cv_fm1)) + (mh * js->cv_fv1))));
        const float B = (((4.0f * k->eq[i]) + kern) +
                         (((js->cv_rnd + js->cv_rnd1) + (mh * js->cv_rv1)) + (RND * mag))) * BND_UP;
        const bool ex = chan_test(&ev->enc, e2 - centre, B, s->qdes - (s->qm - (e2 - centre)), (uint8_t)THMB_TEST_WINDOW);
        ev->cv_ran = true;
        ev->cv_ex = ex;
        if (ex && und) {
            ev->enc.ex = true;
        } else if (ex) {
            ev->ex_joint = true;
        } else {
            /* passed */
        }
        if (und) {
            const frac_t y = {fabsf(e2 - centre), B + FLT_MIN};
            frac_max(&ev->enc.r_iso, y);
        }
    }
    /* the current half becomes the previous one */
    js->cv_me1 = js->cv_me;
    js->cv_mv1 = js->cv_mv;
    js->cv_fm1 = js->cv_fm;
    js->cv_fv1 = js->cv_fv;
    js->cv_fpos1 = js->cv_fpos;
    js->cv_rnd1 = js->cv_rnd;
    js->cv_rv1 = js->cv_rv;
    js->cv_e0 = js->cv_e1;
    js->cv_e1 = e2;
    js->cv_prev = true;
    js->cv_me = 0.0f;
    js->cv_mv = 0.0f;
    js->cv_fm = 0.0f;
    js->cv_fv = 0.0f;
    js->cv_fpos = 0.0f;
    js->cv_rnd = 0.0f;
    js->cv_rv = 0.0f;
    js->cv_n = 0U;
}

/* Opens a curvature half-window at this sample (the encoder sample e_m = qdes - qm usable); no previous half. */
static void curv_seed(thmb_joint_state_t *js, float qdes, float qm)
{
    js->cv_e1 = qdes - qm;
    js->cv_me = 0.0f;
    js->cv_mv = 0.0f;
    js->cv_fm = 0.0f;
    js->cv_fv = 0.0f;
    js->cv_fpos = 0.0f;
    js->cv_rnd = 0.0f;
    js->cv_rv = 0.0f;
    js->cv_n = 0U;
    js->cv_on = true;
    js->cv_prev = false;
}

static inline void evidence_init(evidence_t *ev)
{
    chan_init(&ev->enc);
    chan_init(&ev->tach);
    ev->ex_joint = false;
    ev->trap_ok = false;
    ev->cv_ran = false;
    ev->cv_ex = false;
    ev->win_ran = false;
    ev->enc_conf = true;
}

/* Across a gap (gp->a9): the one-step tests from the state, nothing accumulated (docs/method.md, "gaps"). */
static THMB_NOINLINE void tests_gap(const thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, evidence_t *ev)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const vstate_t x = {js->q_v, js->qd_v, js->q_unc, js->qd_unc};
    const vstate_t xt = {js->ht_q, js->ht_qd, js->ht_qu, js->ht_qdu};
    const bool und = iso_undecided(js->isolation);
    /* undecided: the encoder is tested against the state that never used the tachometer (H_T) */
    const vstate_t xh = {js->he_q, js->he_qd, js->he_qu, js->he_qdu};
    const vstate_t *xe = (und && js->hyp_on) ? &xt : &x;
    /* ... and the tachometer against the state that never used the encoder (H_E) */
    const vstate_t *xv = (und && js->hyp_on) ? &xh : &x;
    const float vm_s = s->tach_ok ? fabsf(s->vm) : 0.0f;
    const float qm_s = s->enc_ok ? fabsf(s->qm) : 0.0f;
    const float mv = RND * (vm_s + fabsf(xv->qd));
    const float mq = (RND * ((qm_s + fabsf(xe->q)) + (gp->g->dt * fabsf(xe->qd))));
    if (s->enc_ok && state_known(mon, i, xe)) {
        ev->enc.ex = test_step_enc_cold(mon, i, s, xe, gp, mq, &ev->enc);
    }
    if (s->tach_ok && state_known(mon, i, xv)) {
        ev->tach.ex = test_step_tach_cold(mon, i, s, xv, gp, mv, &ev->tach);
    }
}

/* The encoder's one-step test of joint i: NONE (it isolates the encoder only when its tachometer-free check agrees,
 * iso_decide()) or isolated against the main state x; undecided against H_T, the
 * state that never used the tachometer, with the bound that holds for it (f_t). */
static THMB_INLINE void tests_step_enc(thmb_t *mon, int i, const jsample_t *s, const vstate_t *x, const prop_t *gp,
                                       bool und, float mq, evidence_t *ev)
{
    const thmb_joint_state_t *js = &mon->j[i];
    if (s->enc_ok && !und) {
        ev->enc.ex = test_step_enc(mon, i, s, x, gp, mq, &ev->enc);
        ev->enc_conf = !ev->enc.ex || (js->isolation != (uint8_t)THMB_ISO_NONE) || enc_anchor_ex(mon, i, s->qm, *gp);
    } else if (s->enc_ok && js->hyp_on && js->ft_ok) {
        const float dt = mon->k.dt;
        const float qm_s = fabsf(s->qm);
        const vstate_t xt = {js->ht_q, js->ht_qd, js->ht_qu, js->ht_qdu};
        const prop_t p = prop_step(&mon->k, js->v_t, js->f_t, js->j_bound);
        const float mqt = (RND * ((qm_s + fabsf(xt.q)) + fabsf(js->q_prev))) +
                          (dt * (RND * ((fabsf(xt.qd) + fabsf(js->qd_prev)) + (dt * fabsf(js->v_t)))));
        if (state_known(mon, i, &xt)) {
            chan_t c = ev->enc;
            c.ex = test_step_enc_cold(mon, i, s, &xt, &p, mqt, &c);
            ev->enc = c;
        }
    } else {
        /* no encoder test */
    }
}

/* The tachometer's one-step test of joint i: NONE (isolating only when its memoryless check agrees) or isolated
 * against the main state x; undecided against H_E, the state that never used the encoder, with the acceleration
 * the model predicts at that state's pose for the applied torque (v_e, f_e). */
static THMB_INLINE void tests_step_tach(thmb_t *mon, int i, const jsample_t *s, const vstate_t *x, const prop_t *gp,
                                        bool und, float mv, evidence_t *ev)
{
    const thmb_joint_state_t *js = &mon->j[i];
    if (s->tach_ok && !und) {
        const bool ex = test_step_tach(mon, i, s, x, gp, mv, &ev->tach);
        const bool iso_ex = ex && ((js->isolation != (uint8_t)THMB_ISO_NONE) || !js->prev_tach ||
                                   tach_memoryless_ex(mon, i, s->vm, *gp));
        ev->tach.ex = iso_ex;
        ev->ex_joint = ev->ex_joint || (ex && !iso_ex);
    } else if (s->tach_ok && js->hyp_on && js->fe_ok) {
        const float dt = mon->k.dt;
        const float vm_s = fabsf(s->vm);
        const vstate_t xe = {js->he_q, js->he_qd, js->he_qu, js->he_qdu};
        const prop_t p = prop_step(&mon->k, js->v_e, js->f_e, js->j_bound);
        const float mve = RND * (((vm_s + fabsf(xe.qd)) + fabsf(js->qd_prev)) + (dt * fabsf(js->v_e)));
        if (state_known(mon, i, &xe)) {
            chan_t c = ev->tach;
            c.ex = test_step_tach_cold(mon, i, s, &xe, &p, mve, &c);
            ev->tach = c;
        }
    } else {
        /* no tacho test */
    }
}

/* The tests of joint i over more than one sample: the pair test, the envelope, the window and the curvature test
 * (which speaks for the encoder where the tachometer is suspect: undecided, or isolated). common: the joint is in
 * its common state (joint_common()), so the pair test, the envelope and the window run and the curvature test
 * does not. */
static THMB_INLINE void tests_memory(thmb_t *mon, int i, const jsample_t *s, bool und, float mq, float mv,
                                     bool common, evidence_t *ev)
{
    thmb_joint_state_t *js = &mon->j[i];
    if (s->enc_ok && s->tach_ok && (common || (js->prev_enc && js->prev_tach))) {
        test_pair(mon, i, s, mq, ev);
    }
    if ((common || js->env_on) && !und) {
        tests_envelope(mon, i, s, mq, mv, ev);
    }
    if ((common || (js->win_on && js->prev_tach)) && s->enc_ok && s->tach_ok) {
        tests_window(mon, i, s, mq, mv, und, ev);
    } else {
        js->win_on = false;
    }
    const bool cv_f_ok = und ? js->ft_ok : (!common && (js->isolation == (uint8_t)THMB_ISO_TACHO));
    if (js->cv_on && cv_f_ok) {
        evidence_t evc = *ev;
        tests_curv(mon, i, s, und ? js->v_t : js->v, und ? js->f_t : js->f_bound, und, &evc);
        *ev = evc;
    } else {
        js->cv_on = false;
    }
}

/* The tests of a normal step of joint i (one step since the last state, the model bounds valid), with the rounding
 * allowances they share (docs/method.md, "rounding"); a rejected sample may be NaN and never enters a bound. */
static THMB_INLINE void tests_normal(thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, bool common,
                                     evidence_t *ev)
{
    const thmb_joint_state_t *js = &mon->j[i];
    const bool und = !common && iso_undecided(js->isolation);
    const float dt = mon->k.dt;
    const float vm_s = s->tach_ok ? fabsf(s->vm) : 0.0f;
    const float qm_s = s->enc_ok ? fabsf(s->qm) : 0.0f;
    const float mv = RND * (((vm_s + fabsf(js->qd_v)) + fabsf(js->qd_prev)) + (dt * fabsf(js->v)));
    const float mq = (RND * ((qm_s + fabsf(js->q_v)) + fabsf(js->q_prev))) + (dt * mv);
    const vstate_t x = main_state(js);
    tests_step_enc(mon, i, s, &x, gp, und, mq, ev);
    tests_step_tach(mon, i, s, &x, gp, und, mv, ev);
    tests_memory(mon, i, s, und, mq, mv, common, ev);
}

/* No test with memory runs on: the envelope, the window and the curvature test re-seed. */
static inline void tests_off(thmb_joint_state_t *js)
{
    js->env_on = false;
    js->win_on = false;
    js->cv_on = false;
}

/*
 * Tests of joint i at the new samples, against the state of the last step propagated by gp (one step, or a gap).
 * Updates the envelope, window and curvature states and the output channels; returns the evidence. Which test
 * isolates which sensor depends on the joint's state (docs/method.md section 10): NONE, the one-step tests (the
 * tachometer's only when its memoryless check agrees); undecided, the tests that hold under each single-fault
 * hypothesis (the encoder against H_T, with f_t; the tachometer against H_E); one sensor isolated, any test of
 * the other. The evidence goes to *ev, the caller's. Every out-of-line call (a gap's tests, FIXED mode, the
 * curvature test, the hypotheses' one-step tests and joint_hypotheses()) gets a copy of it or of one channel: the
 * evidence never escapes, so gcc keeps it in registers in the normal step (-237 est. M4 cycles per PUMA-3 step).
 * common: the joint is in its common state (joint_common()): a normal step's tests, all of them but the curvature
 * test.
 */
static THMB_INLINE void joint_tests(thmb_t *mon, int i, const jsample_t *s, const prop_t *gp, bool common,
                                    thmb_joint_out_t *jo, evidence_t *ev)
{
    thmb_joint_state_t *js = &mon->j[i];
    evidence_init(ev);
    if (!common && (gp->a9 || !js->have_prev)) {
        tests_off(js);
    }
    /* something to test against: across a gap the carried state, else the last step's */
    const bool known = common || (gp->a9 ? js->state_ok : js->have_prev);
    if (!known) {
        /* nothing to test against */
    } else if (common) {
        tests_normal(mon, i, s, gp, true, ev);
    } else if (mon->cfg.mode == (uint8_t)THMB_BOUND_FIXED) {
        evidence_t evc = *ev;
        tests_fixed(&mon->cfg, i, s, &evc);
        *ev = evc;
    } else if (gp->a9) {
        evidence_t evc = *ev;
        tests_gap(mon, i, s, gp, &evc);
        *ev = evc;
    } else {
        tests_normal(mon, i, s, gp, false, ev);
    }
    chan_out(&ev->enc, &jo->enc);
    chan_out(&ev->tach, &jo->tach);
}

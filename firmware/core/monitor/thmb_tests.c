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

static inline void frac_max(frac_t *acc, frac_t x)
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

static inline void chan_init(chan_t *ch)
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
static inline bool chan_test(chan_t *ch, float stat, float bound, float centre, uint8_t test_bit)
{
    const frac_t x = {fabsf(stat), bound + FLT_MIN};
    frac_max(&ch->r, x);
    ch->lo = maxf(ch->lo, centre - bound);
    ch->hi = minf(ch->hi, centre + bound);
    const bool ex = !(fabsf(stat) <= bound);
    if (ex) {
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

/* Test 1 (one step ahead from the validated state of the last step) and the model-free pair test. */
static void tests_step(const thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
{
    const thmb_step_const_t *k = &mon->k;
    const thmb_joint_state_t *js = &mon->j[i];
    const float dt = k->dt;
    const float dt2h = k->dt2_h;
    const float J = js->j_bound;
    const float eq = k->eq[i];
    const float evn = mon->cfg.tach_noise[i];
    if (s->enc_ok) {
        const float pred = (js->q_v + (dt * js->qd_v)) + (dt2h * js->v);
        const float B = ((((eq + js->q_unc) + (dt * js->qd_unc)) + (dt2h * js->f_bound)) +
                         ((J * k->dt3_6) + mq)) * BND_UP;
        ev->enc.ex = chan_test(&ev->enc, s->qm - pred, B, s->qdes - pred, (uint8_t)THMB_TEST_STEP);
        ev->enc.r_iso = ev->enc.r;
    }
    if (s->tach_ok) {
        const float pred = js->qd_v + (dt * js->v);
        const float B = ((((evn + js->qd_unc) + (dt * js->f_bound)) + (J * dt2h)) + mv) * BND_UP;
        ev->tach.ex = chan_test(&ev->tach, s->vm - pred, B, s->vdes - pred, (uint8_t)THMB_TEST_STEP);
        ev->tach.r_iso = ev->tach.r;
    }
    if (s->enc_ok && s->tach_ok && js->prev_enc && js->prev_tach) {
        /* encoder difference vs tacho trapezoid: no model; trapezoid remainder dt^3/12 |jerk| */
        const float c = (s->qm - js->q_prev) - (k->dt_h * (s->vm + js->qd_prev));
        const float B = ((((2.0f * eq) + (dt * evn)) + (J * k->dt3_12)) + mq) * BND_UP;
        const frac_t x = {fabsf(c), B + FLT_MIN};
        frac_max(&ev->enc.r, x);
        if (!(fabsf(c) <= B)) {
            ev->ex_joint = true;
            ev->enc.tests |= (uint8_t)THMB_TEST_STEP;
            ev->tach.tests |= (uint8_t)THMB_TEST_STEP;
        } else {
            ev->trap_ok = true;
        }
    }
}

/* Test 2: propagate the nominal error and the two P-norm deviation bounds by one step, then test. */
static void tests_envelope(thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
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
    if (!fin((js->env_be + js->env_bv) + (ne + ned))) {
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

/* Test 3: the consistency window (both sensors accepted and healthy, the last tacho sample too). */
static void tests_window(thmb_t *mon, int i, const jsample_t *s, float mq, float mv, evidence_t *ev)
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
    js->win_rnd += FLT_EPSILON * ((fabsf(js->win_trap) + fabsf(js->win_vint)) + (dt * (fabsf(s->vm) + fabsf(js->v))));
    const float n = (float)js->win_n;
    const float cet = (s->qm - js->win_q0) - js->win_trap;
    const float Bet = ((((2.0f * eq) + (n * dt * evn)) + (n * J * mon->k.dt3_12)) +
                       ((js->win_rnd + (RND * (fabsf(js->win_q0) + fabsf(js->win_trap)))) + mq)) * BND_UP;
    const float ctm = (s->vm - js->win_qd0) - js->win_vint;
    const float Btm = (((2.0f * evn) + js->win_fint) +
                       ((js->win_rnd + (RND * (fabsf(js->win_qd0) + fabsf(js->win_vint)))) + mv)) * BND_UP;
    /* c_et: joint evidence, reported on both channels; c_tm: isolating tacho evidence */
    const frac_t x = {fabsf(cet), Bet + FLT_MIN};
    frac_max(&ev->tach.r, x);
    if (chan_test(&ev->enc, cet, Bet, s->qdes - (js->win_q0 + js->win_trap), (uint8_t)THMB_TEST_WINDOW)) {
        ev->ex_joint = true;
        ev->tach.tests |= (uint8_t)THMB_TEST_WINDOW;
    }
    if (chan_test(&ev->tach, ctm, Btm, s->vdes - (js->win_qd0 + js->win_vint), (uint8_t)THMB_TEST_WINDOW)) {
        ev->tach.ex = true;
    }
    const frac_t y = {fabsf(ctm), Btm + FLT_MIN};
    frac_max(&ev->tach.r_iso, y);
    if (js->win_n >= cfg->window_steps) {
        js->win_on = false; /* reopened at this sample */
    }
}

/*
 * Tests of joint i at the new samples, against the state of the last step. Updates the envelope and window
 * states and the output channels; returns the evidence.
 */
static evidence_t joint_tests(thmb_t *mon, int i, const jsample_t *s, thmb_joint_out_t *jo)
{
    thmb_joint_state_t *js = &mon->j[i];
    evidence_t ev;
    chan_init(&ev.enc);
    chan_init(&ev.tach);
    ev.ex_joint = false;
    ev.trap_ok = false;
    if (!js->have_prev) {
        js->env_on = false;
        js->win_on = false;
    } else if (mon->cfg.mode == (uint8_t)THMB_BOUND_FIXED) {
        tests_fixed(&mon->cfg, i, s, &ev);
    } else {
        /* rounding allowances shared by the tests (docs/method.md, "rounding"); a rejected sample may be NaN and
         * never enters a bound */
        const float dt = mon->k.dt;
        const float vm_s = s->tach_ok ? fabsf(s->vm) : 0.0f;
        const float qm_s = s->enc_ok ? fabsf(s->qm) : 0.0f;
        const float mv = RND * (((vm_s + fabsf(js->qd_v)) + fabsf(js->qd_prev)) + (dt * fabsf(js->v)));
        const float mq = (RND * ((qm_s + fabsf(js->q_v)) + fabsf(js->q_prev))) + (dt * mv);
        tests_step(mon, i, s, mq, mv, &ev);
        if (js->env_on) {
            tests_envelope(mon, i, s, mq, mv, &ev);
        }
        if (js->win_on && s->enc_ok && s->tach_ok && js->prev_tach) {
            tests_window(mon, i, s, mq, mv, &ev);
        } else {
            js->win_on = false;
        }
    }
    chan_out(&ev.enc, &jo->enc);
    chan_out(&ev.tach, &jo->tach);
    return ev;
}

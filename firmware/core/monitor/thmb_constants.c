/*
 * thmb_constants.c - the model constants of a parameter box (thmb_init(), thmb_update_box()): the generated
 * per-parameter Fourier bounds (thmb_model_gen_bounds_nom / _unit, docs/method.md §4.3) combined for p_est and the
 * box, the Gershgorin lower bounds of the estimated and of the true inertia's eigenvalues, the payload's parameter
 * vectors from the payload map (§4.7), the true-M factor eps at a state (§4.5) and thmb_init()'s eps grid.
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- combinations of the generated tables ----------------------------------------------------------------------- */

/*
 * acc += wa * u for every bound (wa >= |ws|): a parameter that moves by ws exactly and by up to wa - |ws| either way.
 * The signed mean moves by ws u.cm (it is linear in the parameters); the unknown part, (wa - |ws|) |u.cm|, is a
 * spread of the diagonal like hm.
 */
static void bounds_add(thmb_model_gen_bounds_t *acc, float wa, float ws, const thmb_model_gen_bounds_t *u)
{
    const float wu = wa - fabsf(ws);
    for (int l = 0; l < THMB_NJ; l++) {
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] += wa * u->dm[l][k];
            acc->sm[l][k] += wa * u->sm[l][k];
        }
        acc->cm[l] += ws * u->cm[l];
        acc->hm[l] += (wa * u->hm[l]) + (wu * fabsf(u->cm[l]));
        acc->dg[l] += wa * u->dg[l];
        acc->sg[l] += wa * u->sg[l];
        acc->dgam[l] += wa * u->dgam[l];
        acc->sgam[l] += wa * u->sgam[l];
    }
}

static void bounds_zero(thmb_model_gen_bounds_t *acc)
{
    for (int l = 0; l < THMB_NJ; l++) {
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] = 0.0f;
            acc->sm[l][k] = 0.0f;
        }
        acc->cm[l] = 0.0f;
        acc->hm[l] = 0.0f;
        acc->dg[l] = 0.0f;
        acc->sg[l] = 0.0f;
        acc->dgam[l] = 0.0f;
        acc->sgam[l] = 0.0f;
    }
#if THMB_MODEL_DMQ
    for (int m = 0; m < THMB_NTRIG; m++) {
        for (int l = 0; l < THMB_NJ; l++) {
            acc->dmq[m][l] = 0.0f;
        }
    }
#endif
}

/* Rounds every bound of acc up by CONST_PAD (the float sums above stay below it). */
static void bounds_pad(thmb_model_gen_bounds_t *acc)
{
    const float up = 1.0f + CONST_PAD;
    for (int l = 0; l < THMB_NJ; l++) {
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] *= up;
            acc->sm[l][k] *= up;
        }
        acc->hm[l] *= up;
        acc->dg[l] *= up;
        acc->sg[l] *= up;
        acc->dgam[l] *= up;
        acc->sgam[l] *= up;
    }
}

/*
 * Gershgorin lower bound of the smallest eigenvalue over all q of the inertia with bounds b: min over rows l of
 * cm_l - hm_l - sum_(k != l) sm_lk, less the rounding of that difference. The row giving it goes to *row.
 */
static float gershgorin_lo(const thmb_model_gen_bounds_t *b, const float cabs[THMB_NJ], int8_t *row)
{
    float lo = FLT_MAX;
    for (int l = 0; l < THMB_NJ; l++) {
        float off = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            off += (k != l) ? b->sm[l][k] : 0.0f;
        }
        const float loss = b->hm[l] + off;
        const float v = (b->cm[l] - loss) - (CONST_PAD * ((cabs[l] + loss) + fabsf(b->cm[l])));
        if (v < lo) {
            lo = v;
            *row = (int8_t)l;
        }
    }
    return lo;
}

/*
 * The estimate's constants: nominal table + sum_j |p_est_j - p_nom_j| unit_j, and the eigenvalue bound of M^. The
 * per-angle rows dmq the same way, here only: of the tables' combinations only box_dmq() reads them (bounds_add()
 * and bounds_pad() leave them out).
 */
static void est_constants(const float p_est[THMB_NP], est_const_t *e)
{
    e->b = thmb_model_gen_bounds_nom;
    for (int l = 0; l < THMB_NJ; l++) {
        e->cabs[l] = fabsf(e->b.cm[l]);
    }
    for (int j = 0; j < THMB_NP; j++) {
        const float d = p_est[j] - thmb_model_p_nom[j];
        const thmb_model_gen_bounds_t *u = &thmb_model_gen_bounds_unit[j];
        bounds_add(&e->b, fabsf(d), d, u);
        for (int l = 0; l < THMB_NJ; l++) {
            e->cabs[l] += fabsf(d) * fabsf(u->cm[l]);
        }
#if THMB_MODEL_DMQ
        for (int m = 0; m < THMB_NTRIG; m++) {
            for (int l = 0; l < THMB_NJ; l++) {
                e->b.dmq[m][l] += fabsf(d) * u->dmq[m][l];
            }
        }
#endif
    }
    for (int l = 0; l < THMB_NJ; l++) {
        e->b.hm[l] += CONST_PAD * e->cabs[l]; /* the rounding of the signed mean */
    }
    bounds_pad(&e->b);
#if THMB_MODEL_DMQ
    for (int m = 0; m < THMB_NTRIG; m++) {
        for (int l = 0; l < THMB_NJ; l++) {
            e->b.dmq[m][l] *= 1.0f + CONST_PAD;
        }
    }
#endif
    e->row = 0;
    e->lambda_lo = gershgorin_lo(&e->b, e->cabs, &e->row);
}

/* ---- the payload's parameter vectors (docs/method.md §4.7) ------------------------------------------------------- */

/*
 * Extended parameters of a unit point mass at r (b = payload map x phi(r), phi: the link parameters of the point
 * mass per kg, Khalil order), and per kg the half-widths dev of their change when the centre of mass moves in the box
 * r +- h, plus the rounding of b (so that m b +- m dev holds every true payload of mass m).
 */
static void payload_vectors(const float r[3], const float h[3], float b[THMB_NPX], float dev[THMB_NPX])
{
    const float x = r[0];
    const float y = r[1];
    const float z = r[2];
    const float ax = fabsf(x);
    const float ay = fabsf(y);
    const float az = fabsf(z);
    /* phi(r) and the bounds of |phi(r') - phi(r)| for |r' - r| <= h (componentwise): |a'b' - ab| <= ha(|b| + hb) + |a|hb,
     * |a'^2 - a^2| <= ha(2|a| + ha) */
    const float sq[3] = {h[0] * ((2.0f * ax) + h[0]), h[1] * ((2.0f * ay) + h[1]), h[2] * ((2.0f * az) + h[2])};
    const float phi[THMB_NPHI] = {(y * y) + (z * z), -(x * y), -(x * z), (x * x) + (z * z), -(y * z),
                                  (x * x) + (y * y), x, y, z, 1.0f};
    const float dphi[THMB_NPHI] = {sq[1] + sq[2],
                                   (h[0] * (ay + h[1])) + (ax * h[1]),
                                   (h[0] * (az + h[2])) + (ax * h[2]),
                                   sq[0] + sq[2],
                                   (h[1] * (az + h[2])) + (ay * h[2]),
                                   sq[0] + sq[1],
                                   h[0],
                                   h[1],
                                   h[2],
                                   0.0f};
    const float aphi[THMB_NPHI] = {(y * y) + (z * z), ax * ay, ax * az, (x * x) + (z * z), ay * az, (x * x) + (y * y),
                                   ax, ay, az, 1.0f};
    for (int j = 0; j < THMB_NPX; j++) {
        float s = 0.0f;
        float sa = 0.0f;
        float sd = 0.0f;
        for (int k = 0; k < THMB_NPHI; k++) {
            const float m = thmb_model_gen_payload_map[j][k];
            s += m * phi[k];
            sa += fabsf(m) * aphi[k];
            sd += fabsf(m) * dphi[k];
        }
        b[j] = s;
        /* rounding: phi (2 operations), the map's entries (nearest float) and the 10-term sum: below 16 eps of sa */
        dev[j] = (sd + ((16.0f * FLT_EPSILON) * sa)) * (1.0f + CONST_PAD);
    }
}

/* ---- one box (docs/method.md §4.7) --------------------------------------------------------------------------------- */

/* The arm's half-widths max(dp_j, dp_rel_j |p_est_j|), rounded up. */
static void arm_widths(const float p_est[THMB_NP], const float dp[THMB_NP], const float dp_rel[THMB_NP],
                       float w[THMB_NP])
{
    for (int j = 0; j < THMB_NP; j++) {
        w[j] = maxf(dp[j], (dp_rel[j] * fabsf(p_est[j])) * BND_UP);
    }
}

/*
 * The box's entrywise spread at q: A = sum_j w_j |dM/dp_j(q)| (generated) plus, with a payload, the out-of-span
 * half-widths' sup xm (box_build()), and with Db not NULL also + m_w |D_b|: then S >= |M(q; P) - M_f(q)| entrywise
 * over the box (the wide bound's Gershgorin test at the state).
 */
static THMB_INLINE void box_spread_q(const thmb_box_t *bx, const matjj_t *Db, const thmb_trig_t *t, matjj_t *S)
{
    thmb_model_gen_inertia_dabs(t, bx->w, S->a);
    if (bx->pay) {
        THMB_UNROLL_J
        for (int l = 0; l < THMB_NJ; l++) {
            THMB_UNROLL_J
            for (int k = 0; k < THMB_NJ; k++) {
                /* the out-of-span half-widths by their sups (rounding-sized for a point payload) */
                S->a[l][k] += bx->xm[l][k];
                if (Db != NULL) {
                    S->a[l][k] += bx->m_w * fabsf(Db->a[l][k]);
                }
            }
        }
    }
}

/*
 * Builds box *bx from the arm's half-widths, the payload mass interval and the payload vectors: the step's half-widths
 * and factoring centre, the sensitivity constants (estimate + sum_j omega_j unit_j with omega_j = w_j + m_abs |b_j|) and
 * the eigenvalue bound of the true inertia (the arm box alone: a payload adds a positive semi-definite inertia).
 * *row gets the Gershgorin row of lam_true.
 */
static void box_build(const est_const_t *e, const float p_est[THMB_NP], const float w_arm[THMB_NP], float m_lo,
                      float m_hi, const float pay_b[THMB_NPX], const float pay_dev[THMB_NPX], thmb_box_t *bx,
                      int8_t *row)
{
    /* every byte, padding included: a monitor's bytes are a function of its configuration (fuzz_config's P0) */
    unsigned char *const z = (unsigned char *)bx;
    for (size_t k = 0U; k < sizeof *bx; k++) {
        z[k] = 0U;
    }
    const float m_abs = maxf(fabsf(m_lo), fabsf(m_hi));
    const float m_c = 0.5f * (m_lo + m_hi);
    bx->m_lo = m_lo;
    bx->m_hi = m_hi;
    bx->m_abs = m_abs;
    /* |m - fl(m_c)| <= m_w for m in [m_lo, m_hi]: half the width plus the rounding of m_c */
    bx->m_w = ((0.5f * (m_hi - m_lo)) + (FLT_EPSILON * m_abs)) * BND_UP;
    bx->pay = m_abs > 0.0f;
    bx->xw = false;
    float wmax = 0.0f;
    thmb_model_gen_bounds_t arm;
    thmb_model_gen_bounds_t all;
    arm = e->b;
    all = e->b;
    /* the base parameters, then the out-of-span ones (none for THMB_NX = 0); `all` sums them in index order */
    for (int j = 0; j < THMB_NP; j++) {
        const float wd = (m_abs * pay_dev[j]) * BND_UP;
        bx->w_arm[j] = w_arm[j];
        bx->w[j] = (wd > 0.0f) ? ((w_arm[j] + wd) * BND_UP) : w_arm[j];
        /* the centre m_c b_j rounds: its error (eps |m_c b_j| + eps |p_f|) widens the box (none without one) */
        const float cb = m_c * pay_b[j];
        bx->p_f[j] = p_est[j] + cb;
        if (fabsf(cb) > 0.0f) {
            bx->w[j] += FLT_EPSILON * (fabsf(cb) + fabsf(bx->p_f[j]));
        }
        wmax = maxf(wmax, bx->w[j]);
        bounds_add(&arm, w_arm[j], 0.0f, &thmb_model_gen_bounds_unit[j]);
        bounds_add(&all, bx->w[j] + (m_abs * fabsf(pay_b[j])), 0.0f, &thmb_model_gen_bounds_unit[j]);
    }
    for (int j = THMB_NP; j < THMB_NPX; j++) {
        const float wd = (m_abs * pay_dev[j]) * BND_UP;
        const float cb = m_c * pay_b[j];
        bx->px_f[j - THMB_NP] = cb; /* j - THMB_NP < THMB_NX here */
        bx->w[j] = (wd + (FLT_EPSILON * fabsf(cb))) * BND_UP;
        bx->xw = bx->xw || (bx->w[j] > 0.0f);
        bounds_add(&all, bx->w[j] + (m_abs * fabsf(pay_b[j])), 0.0f, &thmb_model_gen_bounds_unit[j]);
    }
    bx->w_max = wmax;
    /* the out-of-span half-widths as torque (§4.7): |sum_j w_x,j Yx_lj(q, qd, a)| <= sum_k xm_lk |a_k| + xg_l +
     * xc_l max|qd|^2 from the tables' sups of their inertia, gravity and Coriolis coefficients (all 0 for NX = 0) */
    thmb_model_gen_bounds_t xw;
    bounds_zero(&xw);
    for (int j = THMB_NP; j < THMB_NPX; j++) {
        bounds_add(&xw, bx->w[j], 0.0f, &thmb_model_gen_bounds_unit[j]);
    }
    bounds_pad(&xw);
    for (int l = 0; l < THMB_NJ; l++) {
        for (int k = 0; k < THMB_NJ; k++) {
            bx->xm[l][k] = xw.sm[l][k];
        }
        bx->xg[l] = xw.sg[l];
        bx->xc[l] = xw.sgam[l];
    }
#if THMB_MODEL_DABS_CONST
    /* the robot's |dM/dp| are the tables' sups, not a function of q: the spread once per box, not per step */
    float q0[THMB_NJ];
    for (int l = 0; l < THMB_NJ; l++) {
        q0[l] = 0.0f;
    }
    thmb_trig_t t0;
    (void)thmb_model_trig(q0, &t0); /* cannot fail (q = 0); not read by the state-independent |dM/dp| anyway */
    box_spread_q(bx, NULL, &t0, &bx->spr);
    for (int l = 0; l < THMB_NJ; l++) {
        bx->spr_row[l] = sum_j(bx->spr.a[l]);
    }
#endif
#if THMB_HYP_SHARE_Y
    /* sum_j w_j unit_j over the base parameters (the arm box and the payload's centre-of-mass widths: those of the
     * regressor's columns), padded like the others */
    thmb_model_gen_bounds_t yw;
    bounds_zero(&yw);
    for (int j = 0; j < THMB_NP; j++) {
        bounds_add(&yw, bx->w[j], 0.0f, &thmb_model_gen_bounds_unit[j]);
    }
    bounds_pad(&yw);
    for (int l = 0; l < THMB_NJ; l++) {
        bx->ysp[0][l] = sum_j(yw.sm[l]) * BND_UP;
        bx->ysp[1][l] = sum_j(yw.dm[l]) * BND_UP;
        bx->ysp[2][l] = yw.dg[l];
        bx->ysp[3][l] = yw.dgam[l];
        bx->ysp[4][l] = yw.sgam[l];
    }
#endif
    bounds_pad(&arm);
    bounds_pad(&all);
    bx->lam_true = gershgorin_lo(&arm, e->cabs, row);
    for (int l = 0; l < THMB_NJ; l++) {
        thmb_sens_t *s = &bx->sens[l];
        s->dm_row = 0.0f;
        s->sdm_row = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            s->dm[k] = all.dm[l][k];
            s->dm_row += all.dm[l][k];
            s->sdm_row += all.sm[l][k] - e->b.sm[l][k]; /* the box part of sup |M| */
        }
        s->dm_row *= BND_UP;
        s->sdm_row = maxf(s->sdm_row, 0.0f) * (1.0f + CONST_PAD);
        s->dg = all.dg[l];
        s->dgam = all.dgam[l];
        s->sgam = all.sgam[l];
    }
}

#if THMB_MODEL_DMQ
/*
 * The per-angle motion rows of box *bx (box_build()'s, with its half-widths): the estimate's (est_constants()) plus
 * sum_j omega_j unit_j of the tables' dmq, in box_build()'s order and padded like its sums, rounded up
 * (motion_split()).
 */
static void box_dmq(const est_const_t *e, const thmb_box_t *bx, const float pay_b[THMB_NPX],
                    float out[THMB_NJ][THMB_NTRIG])
{
    float acc[THMB_NTRIG][THMB_NJ];
    for (int m = 0; m < THMB_NTRIG; m++) {
        for (int l = 0; l < THMB_NJ; l++) {
            acc[m][l] = e->b.dmq[m][l];
        }
    }
    for (int j = 0; j < THMB_NPX; j++) {
        const float wa = bx->w[j] + (bx->m_abs * fabsf(pay_b[j]));
        for (int m = 0; m < THMB_NTRIG; m++) {
            for (int l = 0; l < THMB_NJ; l++) {
                acc[m][l] += wa * thmb_model_gen_bounds_unit[j].dmq[m][l];
            }
        }
    }
    for (int l = 0; l < THMB_NJ; l++) {
        for (int m = 0; m < THMB_NTRIG; m++) {
            out[l][m] = (acc[m][l] * (1.0f + CONST_PAD)) * BND_UP;
        }
    }
}
#endif

/* ---- the true-M factor at a state (docs/method.md §4.5) --------------------------------------------------------- */

/*
 * The factored inertia M_f(q) = M(p_f) + m_c M_x(b_x) (M_x linear: px_f = m_c b_x) and, with a payload, its direction
 * D_b = M(b) - Ia3 e3 e3^T + M_x(b_x), the inertia of 1 kg at the payload point (M_x(b_x) evaluated once for both).
 */
static THMB_INLINE void box_inertia(const thmb_box_t *bx, const float pay_b[THMB_NPX], const thmb_trig_t *t, matjj_t *M,
                        matjj_t *Db)
{
    /* the known terms' inertia (thmb_model_gen_m_known) as a constant the compiler sees: the zeros fold away */
    static const float m_known[THMB_NJ][THMB_NJ] = THMB_MODEL_GEN_M_KNOWN;
    thmb_model_gen_inertia(t, bx->p_f, M->a);
    if (bx->pay) {
        thmb_model_gen_inertia(t, pay_b, Db->a);
        THMB_UNROLL_J
        for (int l = 0; l < THMB_NJ; l++) {
            THMB_UNROLL_J
            for (int k = 0; k < THMB_NJ; k++) {
                /* D_b has no known term (x - 0 = x where there is none; the rounding: below the eps pad) */
                if (fabsf(m_known[l][k]) > 0.0f) { /* a constant: the test folds away */
                    Db->a[l][k] -= m_known[l][k];
                }
            }
        }
#if THMB_NX > 0
        matjj_t Mx;
        thmb_model_gen_inertia_x(t, &pay_b[THMB_NP], Mx.a);
        const float mc = 0.5f * (bx->m_lo + bx->m_hi);
        THMB_UNROLL_J
        for (int l = 0; l < THMB_NJ; l++) {
            THMB_UNROLL_J
            for (int k = 0; k < THMB_NJ; k++) {
                /* CPPCHECK-DEVIATION(uninitvar): thmb_model_gen_inertia_x() writes every entry of Mx (generated
                 * straight-line code, every entry assigned); the check does not follow that store across units */
                /* cppcheck-suppress uninitvar */
                M->a[l][k] += mc * Mx.a[l][k];
                Db->a[l][k] += Mx.a[l][k];
            }
        }
#endif
    }
}

/* box_spread_q(), from box_build()'s spread without D_b where the robot's |dM/dp| is state-independent (the same
 * sums in the same order). */
static THMB_INLINE void box_spread(const thmb_box_t *bx, const matjj_t *Db, const thmb_trig_t *t, matjj_t *S)
{
#if THMB_MODEL_DABS_CONST
    (void)t;
    *S = bx->spr;
    if (bx->pay && (Db != NULL)) {
        THMB_UNROLL_J
        for (int l = 0; l < THMB_NJ; l++) {
            THMB_UNROLL_J
            for (int k = 0; k < THMB_NJ; k++) {
                S->a[l][k] += bx->m_w * fabsf(Db->a[l][k]);
            }
        }
    }
#else
    box_spread_q(bx, Db, t, S);
#endif
}

/* The true-M factor's state part from which a step refines its rows (row_diag()): below it the Neumann term of F is
 * less than this share of the largest z, and the paper's box (about 0.005) is left as it is. */
#define ROW_DIAG_EPS 0.02f

/* eps_rows()'s diagonals (see there), or g[0][0] = -1 (none) where every e_i is below ROW_DIAG_EPS: below it the
 * Neumann term is under that share of max z and the rows cannot gain. sm: with a state-independent |dM/dp| the sums
 * over |Minv| already taken in eps_rows()' pass (unused otherwise). */
static void eps_diag(const thmb_box_t *bx, const matjj_t *Db, const matjj_t *A, const matjj_t *Minv,
                     const float e[THMB_NJ], float (*sm)[THMB_NJ], float g[2][THMB_NJ])
{
    g[0][0] = -1.0f;
    if (max_j(e) >= ROW_DIAG_EPS) {
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
#if THMB_MODEL_DABS_CONST
            (void)A;
            float s = sm[0][i];
            const float m = sm[1][i];
#else
            (void)sm;
            float s = 0.0f;
            float m = 0.0f;
            THMB_UNROLL_J
            for (int l = 0; l < THMB_NJ; l++) {
                const float a = fabsf(Minv->a[i][l]);
                s += a * A->a[l][i];
                m += a * bx->sens[l].dm[i];
            }
#endif
            if (bx->pay) {
                float d = 0.0f;
                THMB_UNROLL_J
                for (int l = 0; l < THMB_NJ; l++) {
                    d += Minv->a[i][l] * Db->a[l][i];
                }
                s += bx->m_w * fabsf(d);
            }
            g[0][i] = s;
            g[1][i] = m;
        }
    }
}

/*
 * e_i >= max over the box of sum_k |(M_f(q)^-1 (M(q; p) - M_f(q)))_ik| at this q (no motion): the entrywise bound
 * sum_l |Minv_il| sum_k A_lk(q) with A = sum_j w_j |dM/dp_j| (generated), plus, with a payload, the exact
 * m_w sum_k |(Minv D_b)_ik| of its single direction D_b (box_inertia()). Before the rounding pad. With g not NULL
 * also the diagonal entries of the same bound, g[0]_i >= |(M_f^-1 (M - M_f))_ii| (sum_l |Minv_il| A_li + m_w
 * |(Minv D_b)_ii|), and of the motion's per unit distance, g[1]_i = sum_l |Minv_il| dm_li, for the step's
 * componentwise bound (row_diag()); g[0][0] = -1 (none) where every e_i is below ROW_DIAG_EPS. Where |dM/dp| is
 * state-independent the three sums over |Minv_il| share one pass (the same sums in the same order).
 */
static void eps_rows(const thmb_box_t *bx, const matjj_t *Db, const thmb_trig_t *t, const matjj_t *Minv,
                     float e[THMB_NJ], float g[2][THMB_NJ])
{
    float(*sm)[THMB_NJ] = NULL; /* not const: C99 converts no pointer to array to a const-qualified one */
#if THMB_MODEL_DABS_CONST
    (void)t;
    const matjj_t *const A = &bx->spr; /* box_build()'s, with its row sums */
    const float *const er = bx->spr_row;
    float sg[2][THMB_NJ];
    if (g != NULL) {
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            /* CPPCHECK-DEVIATION(uninitvar): every caller passes the Minv that thmb_ldlt_inverse() wrote in full
             * (it returned THMB_OK); the check does not follow that store across units */
            /* cppcheck-suppress uninitvar */
            float a = fabsf(Minv->a[i][0]);
            float ei = a * er[0];
            float s = a * A->a[0][i];
            float m = a * bx->sens[0].dm[i];
            THMB_UNROLL_J
            for (int l = 1; l < THMB_NJ; l++) {
                a = fabsf(Minv->a[i][l]);
                ei += a * er[l];
                s += a * A->a[l][i];
                m += a * bx->sens[l].dm[i];
            }
            e[i] = ei;
            sg[0][i] = s;
            sg[1][i] = m;
        }
        sm = sg;
    }
#else
    matjj_t Aq;
    box_spread(bx, NULL, t, &Aq);
    float er[THMB_NJ];
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
        er[l] = sum_j(Aq.a[l]);
    }
    const matjj_t *const A = &Aq;
#endif
    if (sm == NULL) {
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            /* CPPCHECK-DEVIATION(uninitvar): every caller passes the Minv that thmb_ldlt_inverse() wrote in full
             * (it returned THMB_OK); the check does not follow that store across units */
            /* cppcheck-suppress uninitvar */
            e[i] = dot_abs_j(Minv->a[i], er);
        }
    }
    if (bx->pay) {
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            float s = 0.0f;
            THMB_UNROLL_J
            for (int k = 0; k < THMB_NJ; k++) {
                float d = Minv->a[i][0] * Db->a[0][k];
                THMB_UNROLL_J
                for (int l = 1; l < THMB_NJ; l++) {
                    d += Minv->a[i][l] * Db->a[l][k];
                }
                s += fabsf(d);
            }
            e[i] += bx->m_w * s;
        }
    }
    if (g != NULL) {
        eps_diag(bx, Db, A, Minv, e, sm, g);
    }
}

/* Padding of a computed eps (float rounding of M, M^-1, A; sin/cos): relative BND_UP and 1e-5 absolute. */
static inline float eps_pad(float e)
{
    return (e * BND_UP) + 1.0e-5f;
}

/*
 * The true-M factor in the max norm weighted by s > 0 (docs/method.md §4.5, "Weighted rows"): with G >= |E| the
 * entrywise bound of eps_rows() plus the step's motion (er: its row sums per row l of M, or NULL for none),
 * h_i >= (G s)_i = sum_l |Minv_il| ((A s)_l + (motion s)_l) + m_w sum_k |(Minv D_b)_ik| s_k, where (motion s)_l <=
 * er_l max s (only its row sums are known) and the padding's 1e-5 (a matrix of row sums <= 1e-5, eps_pad()) adds
 * 1e-5 max s. r_i >= h_i / s_i. Returns eps_s = max_i r_i, the weighted norm's eps (for s = the rows e of eps_rows(),
 * one power step: at most max e up to the rounding, and down to the spectral radius of G where the rows differ).
 */
static THMB_INLINE float eps_weighted(const thmb_box_t *bx, const matjj_t *Db, const thmb_trig_t *t,
                                      const matjj_t *Minv, const float *er, const float s[THMB_NJ], float h[THMB_NJ],
                                      float r[THMB_NJ])
{
#if THMB_MODEL_DABS_CONST
    (void)t;
    const matjj_t *const A = &bx->spr; /* box_build()'s, read in place */
#else
    matjj_t Aq;
    box_spread(bx, NULL, t, &Aq);
    const matjj_t *const A = &Aq;
#endif
    const float smax = max_j(s);
    float as[THMB_NJ];
    for (int l = 0; l < THMB_NJ; l++) {
        as[l] = dot_j(A->a[l], s) + ((er != NULL) ? (er[l] * smax) : 0.0f);
    }
    float eps = 0.0f;
    for (int i = 0; i < THMB_NJ; i++) {
        float hi = dot_abs_j(Minv->a[i], as);
        if (bx->pay) {
            float sp = 0.0f;
            for (int k = 0; k < THMB_NJ; k++) {
                float d = 0.0f;
                for (int l = 0; l < THMB_NJ; l++) {
                    d += Minv->a[i][l] * Db->a[l][k];
                }
                sp += fabsf(d) * s[k];
            }
            hi += bx->m_w * sp;
        }
        /* the products with s and their sums: one BND_UP more than eps_pad() */
        h[i] = ((hi * BND_UP) * BND_UP) + (1.0e-5f * smax);
        r[i] = (h[i] / s[i]) * BND_UP;
        eps = maxf(eps, r[i]);
    }
    return eps;
}

/* Points per dependent joint of an eps grid of about n x n states: the largest g with g^NTRIG <= n^2 (n for the
 * PUMA-3's two angles; 3 of 24 and 2 of 8 for five). */
static int grid_side(int n)
{
    int g = 1;
    bool more = true;
    while (more) {
        const int next = g + 1;
        int v = 1; /* next^NTRIG <= 25^6: no overflow for n <= EPS_GRID */
        for (int m = 0; m < THMB_NTRIG; m++) {
            v *= next;
        }
        more = (v <= (n * n)) && (g < n);
        if (more) {
            g = next;
        }
    }
    return (g < 2) ? 2 : g;
}

/*
 * The padded rows e of eps_rows() at state q (without motion), weighted (eps_weighted(), s = e) where the plain rows
 * reach THMB_EPS_MAX and the weighted ones are smaller, as a step takes them (forcing_weighted()). Returns false when
 * M_f is not SPD at q (then e = FLT_MAX).
 */
static bool eps_point(const thmb_box_t *bx, const float pay_b[THMB_NPX], const float q[THMB_NJ], float e[THMB_NJ])
{
    thmb_trig_t t;
    matjj_t M;
    matjj_t Db;
    matjj_t Minv;
    (void)thmb_model_trig(q, &t); /* cannot fail: |q| <= pi */
    box_inertia(bx, pay_b, &t, &M, &Db);
    const matjj_t *const Mc = &M;
    const bool ok = thmb_ldlt_inverse(Mc->a, Minv.a) == THMB_OK;
    for (int i = 0; i < THMB_NJ; i++) {
        e[i] = FLT_MAX;
    }
    if (ok) {
        eps_rows(bx, &Db, &t, &Minv, e, NULL);
        float emax = 0.0f;
        for (int i = 0; i < THMB_NJ; i++) {
            e[i] = eps_pad(e[i]);
            emax = maxf(emax, e[i]);
        }
        float h[THMB_NJ];
        float r[THMB_NJ];
        if (!(emax < THMB_EPS_MAX) && (eps_weighted(bx, &Db, &t, &Minv, NULL, e, h, r) < emax)) {
            for (int i = 0; i < THMB_NJ; i++) {
                e[i] = r[i];
            }
        }
    }
    return ok;
}

/*
 * The eps grid of thmb_init() (n = EPS_GRID) and thmb_update_box() (EPS_GRID_UPDATE): the largest eps_point() over a
 * grid of g points per dependent joint (grid_side(): n x n states for two) over [-L, L] (L = min(q_limit, pi) per
 * joint; the other joints do not enter, at 0). Returns false when M_f is not SPD at a grid point (then eps =
 * FLT_MAX). *eps, the joint (row) and the state of the largest value.
 */
static bool eps_grid(const thmb_box_t *bx, const float pay_b[THMB_NPX], const float q_limit[THMB_NJ], int n,
                     float *eps, int8_t *joint, float q_at[THMB_NJ])
{
    const int g = grid_side(n);
    int npt = 1;
    float L[THMB_NTRIG];
    for (int m = 0; m < THMB_NTRIG; m++) {
        npt *= g;
        L[m] = minf(q_limit[thmb_model_gen_qdep[m]], THMB_PI);
    }
    const float den = (float)g - 1.0f;
    float worst = -1.0f;
    bool ok = true;
    for (int pt = 0; (pt < npt) && ok; pt++) {
        float q[THMB_NJ];
        for (int k = 0; k < THMB_NJ; k++) {
            q[k] = 0.0f;
        }
        int rest = pt;
        for (int m = THMB_NTRIG - 1; m >= 0; m--) { /* the last dependent joint runs fastest */
            const int a = rest % g;
            rest /= g;
            const float fa = (float)a / den;
            q[thmb_model_gen_qdep[m]] = (-L[m]) + ((2.0f * L[m]) * fa);
        }
        float e[THMB_NJ];
        ok = eps_point(bx, pay_b, q, e);
        for (int i = 0; i < THMB_NJ; i++) {
            const float v = ok ? e[i] : FLT_MAX;
            if (v > worst) {
                worst = v;
                *joint = (int8_t)i;
                for (int m = 0; m < THMB_NJ; m++) {
                    q_at[m] = q[m];
                }
            }
        }
    }
    *eps = worst;
    return ok;
}

/*
 * The parameter with the largest share of eps in row i at state q (for the refusal message): per parameter j,
 * sum_l |Minv_il| sum_k w_j |dM_lk/dp_j| ; the payload mass (index THMB_NPX) with its m_w sum_k |(Minv D_b)_ik|.
 */
static int8_t eps_blame(const thmb_box_t *bx, const float pay_b[THMB_NPX], const float q[THMB_NJ], int i)
{
    thmb_trig_t t;
    matjj_t M;
    matjj_t Db;
    matjj_t Minv;
    (void)thmb_model_trig(q, &t);
    box_inertia(bx, pay_b, &t, &M, &Db);
    const matjj_t *const Mc = &M;
    if (thmb_ldlt_inverse(Mc->a, Minv.a) != THMB_OK) {
        return -1;
    }
    int8_t best = -1;
    float bestv = -1.0f;
    for (int j = 0; j <= THMB_NPX; j++) {
        thmb_box_t one;
        one = *bx;
        for (int m = 0; m < THMB_NPX; m++) {
            one.w[m] = (m == j) ? bx->w[m] : 0.0f;
        }
        one.m_w = (j == THMB_NPX) ? bx->m_w : 0.0f;
        float e[THMB_NJ];
        eps_rows(&one, &Db, &t, &Minv, e, NULL);
        if (e[i] > bestv) {
            bestv = e[i];
            best = (int8_t)j;
        }
    }
    return best;
}

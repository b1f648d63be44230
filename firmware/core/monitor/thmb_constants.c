/*
 * thmb_constants.c - the model constants of thmb_init(): bounds over all q of the estimated-plus-box model's inertia,
 * gravity and Coriolis terms and of their derivatives, from the exact 2-D Fourier series of each entry
 * (docs/method.md section 4.3), and the Gershgorin lower bound of M^(q)'s eigenvalues.
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- model constants (thmb_init) ------------------------------------------------------------------------------ */

/* Bounds of one trigonometric polynomial from its 5x5 samples (exact 2-D DFT, degree <= 2 per angle). */
typedef struct {
    float c00; /* mean */
    float s;   /* sum of |coefficients|, >= sup |T| */
    float h;   /* s - |c00|, >= sup |T - c00| */
    float d;   /* sum (|m| + |n|) |c_mn|, >= sup |dT/dq2| + sup |dT/dq3| */
} trig_bound_t;

/* One complex 2-D DFT coefficient c_(mi, ni) of the 5x5 samples, frequencies mi, ni in 0..4 (= m mod 5). */
static float dft_mag(const float smp[NGRID * NGRID], const float cs[NGRID], const float sn[NGRID], int mi, int ni,
                     float *re_out)
{
    float re = 0.0f;
    float im = 0.0f;
    for (int p = 0; p < (NGRID * NGRID); p++) {
        const int a = p / NGRID;
        const int b = p % NGRID;
        const int k = ((mi * a) + (ni * b)) % NGRID;
        re += smp[p] * cs[k];
        im -= smp[p] * sn[k];
    }
    re *= INV_NGRID2;
    im *= INV_NGRID2;
    *re_out = re;
    return sqrtf((re * re) + (im * im));
}

static trig_bound_t dft_bound(const float smp[NGRID * NGRID], const float cs[NGRID], const float sn[NGRID])
{
    trig_bound_t tb = {0.0f, 0.0f, 0.0f, 0.0f};
    float amax = 0.0f;
    for (int i = 0; i < (NGRID * NGRID); i++) {
        amax = maxf(amax, fabsf(smp[i]));
    }
    for (int c = 0; c < (NGRID * NGRID); c++) {
        const int mi = c / NGRID;
        const int ni = c % NGRID;
        float re = 0.0f;
        const float mag = dft_mag(smp, cs, sn, mi, ni, &re);
        /* |m|, |n| of the frequencies -2..2 */
        int am = mi;
        int an = ni;
        if (mi > 2) {
            am = NGRID - mi;
        }
        if (ni > 2) {
            an = NGRID - ni;
        }
        tb.s += mag;
        tb.d += ((float)am + (float)an) * mag;
        if (c == 0) {
            tb.c00 = re;
        } else {
            tb.h += mag;
        }
    }
    /* rounding of the samples and of the 25-term sums: 1e-4 relative plus 1e-4 of the largest sample */
    const float pad = 1.0e-4f * amax;
    tb.s = (tb.s * 1.0001f) + pad;
    tb.h = (tb.h * 1.0001f) + pad;
    tb.d = (tb.d * 1.0001f) + (4.0f * pad);
    return tb;
}

/* Row l of Y times w. */
static float row_dot(const float row[THMB_NP], const float w[THMB_NP])
{
    float acc = 0.0f;
    for (int j = 0; j < THMB_NP; j++) {
        acc += row[j] * w[j];
    }
    return acc;
}

/* The 27 entries at one grid point (see model_samples). */
static void model_samples_point(const float w[THMB_NP], const thmb_trig_t *t, int pt, float smp[NENT][NGRID * NGRID])
{
    static const int pair_j[3] = {0, 0, 1};
    static const int pair_k[3] = {1, 2, 2};
    static const int mrow[6] = {0, 0, 0, 1, 1, 2};
    static const int mcol[6] = {0, 1, 2, 1, 2, 2};
    const float zero3[THMB_NJ] = {0.0f, 0.0f, 0.0f};
    float Y[THMB_NJ][THMB_NP];
    float g[THMB_NJ];
    float col[THMB_NJ][THMB_NJ]; /* col[k][l] = M_lk */
    float qv[THMB_NJ][THMB_NJ];  /* qv[k][l] = G_l,kk = Q_l(e_k) */
    thmb_model_gen_regressor(t, zero3, zero3, Y);
    for (int l = 0; l < THMB_NJ; l++) {
        g[l] = row_dot(Y[l], w);
        smp[6 + l][pt] = g[l];
    }
    for (int k = 0; k < THMB_NJ; k++) {
        float e[THMB_NJ] = {0.0f, 0.0f, 0.0f};
        e[k] = 1.0f;
        thmb_model_gen_regressor(t, zero3, e, Y);
        for (int l = 0; l < THMB_NJ; l++) {
            col[k][l] = row_dot(Y[l], w) - g[l];
        }
        thmb_model_gen_regressor(t, e, zero3, Y);
        for (int l = 0; l < THMB_NJ; l++) {
            qv[k][l] = row_dot(Y[l], w) - g[l];
            smp[9 + (6 * l) + k][pt] = qv[k][l];
        }
    }
    for (int ent = 0; ent < 6; ent++) {
        smp[ent][pt] = col[mcol[ent]][mrow[ent]];
    }
    for (int pr = 0; pr < 3; pr++) {
        float e[THMB_NJ] = {0.0f, 0.0f, 0.0f};
        e[pair_j[pr]] = 1.0f;
        e[pair_k[pr]] = 1.0f;
        thmb_model_gen_regressor(t, e, zero3, Y);
        for (int l = 0; l < THMB_NJ; l++) {
            smp[9 + (6 * l) + 3 + pr][pt] = ((row_dot(Y[l], w) - g[l]) - qv[pair_j[pr]][l]) - qv[pair_k[pr]][l];
        }
    }
}

/*
 * Samples of the 27 model entries for the parameter vector w over the 5x5 grid, into smp[entry][point]:
 *   entries 0..5   M_lk (lk = 00, 01, 02, 11, 12, 22) of sum_j w_j dM/dp_j   (Ia3 excluded)
 *   entries 6..8   gravity g_l
 *   entries 9..26  Coriolis coefficient G_l,jk (l major; jk = 00, 11, 22, 01, 02, 12) of N - g = sum G qd_j qd_k
 * q2 = 2 pi a / 5, q3 = 2 pi b / 5: sin / cos from the tables, the angle sums by index (exact table values).
 */
static void model_samples(const float w[THMB_NP], const float cs[NGRID], const float sn[NGRID],
                          float smp[NENT][NGRID * NGRID])
{
    for (int pt = 0; pt < (NGRID * NGRID); pt++) {
        const int a = pt / NGRID;
        const int b = pt % NGRID;
        thmb_trig_t t;
        t.s2 = sn[a];
        t.c2 = cs[a];
        t.s3 = sn[b];
        t.c3 = cs[b];
        t.s23 = sn[(a + b) % NGRID];
        t.c23 = cs[(a + b) % NGRID];
        model_samples_point(w, &t, pt, smp);
    }
}

/* Adds scale x the bounds of parameter vector w to acc (scale 1 for p_est, dp_j for the unit vector e_j). */
static void model_accumulate(const float w[THMB_NP], float scale, float smp[NENT][NGRID * NGRID],
                             const float cs[NGRID], const float sn[NGRID], model_acc_t *acc)
{
    static const int mrow[6] = {0, 0, 0, 1, 1, 2};
    static const int mcol[6] = {0, 1, 2, 1, 2, 2};
    model_samples(w, cs, sn, smp);
    for (int ent = 0; ent < NENT; ent++) {
        const trig_bound_t tb = dft_bound(smp[ent], cs, sn);
        if (ent < 6) {
            const int l = mrow[ent];
            const int k = mcol[ent];
            acc->dm[l][k] += scale * tb.d;
            acc->sm[l][k] += scale * tb.s;
            acc->cm[l][k] += scale * tb.c00;
            acc->hm[l][k] += scale * tb.h;
            if (l != k) {
                acc->dm[k][l] += scale * tb.d;
                acc->sm[k][l] += scale * tb.s;
                acc->cm[k][l] += scale * tb.c00;
                acc->hm[k][l] += scale * tb.h;
            }
        } else if (ent < 9) {
            acc->dg[ent - 6] += scale * tb.d;
        } else {
            const int l = (ent - 9) / 6;
            acc->dgam[l] += scale * tb.d;
            acc->sgam[l] += scale * tb.s;
        }
    }
}

static void acc_zero(model_acc_t *acc)
{
    for (int l = 0; l < THMB_NJ; l++) {
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] = 0.0f;
            acc->sm[l][k] = 0.0f;
            acc->cm[l][k] = 0.0f;
            acc->hm[l][k] = 0.0f;
        }
        acc->dg[l] = 0.0f;
        acc->dgam[l] = 0.0f;
        acc->sgam[l] = 0.0f;
    }
}

static void trig_tables(float cs[NGRID], float sn[NGRID])
{
    for (int a = 0; a < NGRID; a++) {
        /* the model's own sine/cosine (the same bits on every target), of angles in [0, pi] only: the grid's upper
         * half is the mirror 2 pi - x (cos even, sin odd), exact, where wrapping x > pi to x - 2 pi in float would
         * cost an absolute error of about ulp(2 pi) */
        const int am = (a <= (NGRID / 2)) ? a : (NGRID - a);
        const float q[THMB_NJ] = {0.0f, (THMB_TWO_PI * (float)am) / (float)NGRID, 0.0f};
        thmb_trig_t t;
        (void)thmb_model_trig(q, &t); /* cannot fail: the angle is finite and in [0, pi] */
        cs[a] = t.c2;
        sn[a] = (a <= (NGRID / 2)) ? t.s2 : -t.s2;
    }
}

/* p_est part: sensitivity constants and the Gershgorin lower bound of the eigenvalues of M^(q) over all q. */
static thmb_status_t model_constants_est(const thmb_config_t *cfg, model_acc_t *acc, float *lambda_lo)
{
    float smp[NENT][NGRID * NGRID];
    float cs[NGRID];
    float sn[NGRID];
    trig_tables(cs, sn);
    acc_zero(acc);
    model_accumulate(cfg->p_est, 1.0f, smp, cs, sn, acc);
    acc->cm[2][2] += thmb_model_ia3; /* constant: changes no derivative */
    float lo = FLT_MAX;
    for (int l = 0; l < THMB_NJ; l++) {
        float off = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            if (k != l) {
                off += acc->sm[l][k];
            }
        }
        lo = minf(lo, (acc->cm[l][l] - acc->hm[l][l]) - off);
    }
    *lambda_lo = lo;
    if (!(lo > 0.0f) || !fin(lo)) {
        return THMB_ERR_CFG_PARAM_EST;
    }
    return THMB_OK;
}

/* Box part: adds dp_j times the bounds of each unit parameter; returns sup ||M^-1 (M - M^)||_inf bound. */
static float model_constants_box(const thmb_config_t *cfg, model_acc_t *acc, float sdm_row[THMB_NJ],
                                 float lambda_lo)
{
    float smp[NENT][NGRID * NGRID];
    float cs[NGRID];
    float sn[NGRID];
    trig_tables(cs, sn);
    model_acc_t box;
    acc_zero(&box);
    for (int j = 0; j < THMB_NP; j++) {
        if (cfg->dp[j] > 0.0f) {
            float e[THMB_NP] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
            e[j] = 1.0f;
            model_accumulate(e, cfg->dp[j], smp, cs, sn, &box);
        }
    }
    float rowmax = 0.0f;
    for (int l = 0; l < THMB_NJ; l++) {
        float row = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            acc->dm[l][k] += box.dm[l][k];
            row += box.sm[l][k];
        }
        acc->dg[l] += box.dg[l];
        acc->dgam[l] += box.dgam[l];
        acc->sgam[l] += box.sgam[l];
        sdm_row[l] = row;
        rowmax = maxf(rowmax, row);
    }
    return (SQRT3 / lambda_lo) * rowmax;
}

/*
 * thmb_bounds.c - the model side of each step: the regressor and inertia at the validated state, one LDL^T, X = M^-1 Y
 * and the parametric bound u (docs/method.md section 3), the forcing bound F with the sensor-induced and
 * unmodelled torque and the true-M factor (section 4), the intra-step jerk bound (section 5); and
 * thmb_forcing_bound().
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- model evaluation (step and thmb_forcing_bound) ------------------------------------------------------------ */

/*
 * Rows i0 .. i0 + ROW_BLK - 1 (those below NJ) of column j of X = M^-1 Y: x_b = sum_r m_(i0+b)r Y_rj over r = 0..rmax,
 * left to right; rows beyond rmax are structural zeros of Y (its row bands, THMB_MODEL_GEN_Y_SEG). Where the callers'
 * loops are unrolled in full (NP <= THMB_UNROLL_P_MAX: j and r are constants, every test on y_zero folds away) the
 * other structural zeros (y_zero, from the generator) are skipped too; else they are multiplied (the generated
 * regressor writes them as 0.0f; a test per entry would be a load and a branch). M^-1 is finite here
 * (thmb_ldlt_inverse() checks), so a product m * 0 is a signed zero: skipped or added, it leaves x^2 and |x|
 * bit-for-bit unchanged.
 */
#if THMB_NJ > 3
#define ROW_BLK 3
#else
#define ROW_BLK THMB_NJ
#endif

static inline void x_column(const matjj_t *Minv, const float Y[THMB_NJ][THMB_NP], int i0, int rmax, int j,
                            float x[ROW_BLK])
{
    /* the generator's thmb_model_gen_y_zero as a constant the compiler sees */
    static const unsigned char y_zero[THMB_NJ][THMB_NP] = THMB_MODEL_GEN_Y_ZERO;
    bool first = true;
    THMB_UNROLL_J
    for (int b = 0; b < ROW_BLK; b++) {
        x[b] = 0.0f;
    }
    THMB_UNROLL_J
    for (int r = 0; r < THMB_NJ; r++) {
        if ((r <= rmax) && ((THMB_NP > THMB_UNROLL_P_MAX) || (y_zero[r][j] == 0U))) {
            const float y = Y[r][j];
            THMB_UNROLL_J
            for (int b = 0; b < ROW_BLK; b++) {
                if ((i0 + b) < THMB_NJ) {
                    x[b] = first ? (Minv->a[i0 + b][r] * y) : (x[b] + (Minv->a[i0 + b][r] * y));
                }
            }
            first = false;
        }
    }
}

/* Column j's part of one block's row sums: s_b += x_bj^2 (l2) or |x_bj| dp_j. */
static THMB_INLINE void col_sum(const float x[ROW_BLK], bool l2, float dp_j, float s[ROW_BLK])
{
    THMB_UNROLL_J
    for (int b = 0; b < ROW_BLK; b++) {
        s[b] += l2 ? (x[b] * x[b]) : (fabsf(x[b]) * dp_j);
    }
}

/* One block's row sums s_b += sum_j x_bj^2 (l2) or |x_bj| dp_j over j = 0..NP-1 in order: unrolled in full (NP <= 9),
 * or band by band of Y's rows (THMB_MODEL_GEN_Y_SEG), each band's loop rolled with its row count a constant (on ur5
 * a column loop unrolled by 9 is over 6 KB larger and slower: its copies of M^-1 spill to the stack). */
static THMB_INLINE void rows_block(const matjj_t *Minv, const float Y[THMB_NJ][THMB_NP], const float dp[THMB_NP],
                                   bool l2, int i0, float s[ROW_BLK])
{
    float x[ROW_BLK];
#if THMB_NP > THMB_UNROLL_P_MAX
    static const int seg[THMB_NJ] = THMB_MODEL_GEN_Y_SEG;
    THMB_UNROLL_J
    for (int R = 0; R < THMB_NJ; R++) {
        const int j0 = (R > 0) ? seg[R - 1] : 0;
        for (int j = j0; j < seg[R]; j++) {
            x_column(Minv, Y, i0, R, j, x);
            col_sum(x, l2, dp[j], s);
        }
    }
#else
    THMB_UNROLL_P
    for (int j = 0; j < THMB_NP; j++) {
        x_column(Minv, Y, i0, THMB_NJ - 1, j, x);
        col_sum(x, l2, dp[j], s);
    }
#endif
}

/*
 * The sums of the rows of X = M^-1 Y without storing X: acc_i = sum_j x_ij^2 (l2) or sum_j |x_ij| dp_j.
 * Column-outer, so that each Y column and dp_j is loaded once per block of ROW_BLK rows and the block's rows of M^-1
 * stay in registers (all of M^-1 for NJ <= 3; a six-joint arm's 36 entries do not fit the FPU's 32 registers, so
 * it takes two blocks of three rows); each row still sums over j = 0..NP-1 in order (x_column(), rows_block()).
 * One copy of the loops per mode (the mode test outside the loop: 102 cycles less per step on the M4 than one rolled
 * loop testing it per column, PUMA-3). BOX: per entry of Y that x_column() reads one mul and one add per row, then
 * one abs, mul and add per entry of X.
 */
static void rows_acc(const matjj_t *Minv, const float Y[THMB_NJ][THMB_NP], const float dp[THMB_NP], bool l2,
                     float acc[THMB_NJ])
{
    THMB_UNROLL_J
    for (int i0 = 0; i0 < THMB_NJ; i0 += ROW_BLK) {
        float s[ROW_BLK];
        THMB_UNROLL_J
        for (int b = 0; b < ROW_BLK; b++) {
            s[b] = 0.0f;
        }
        if (l2) {
            rows_block(Minv, Y, dp, true, i0, s);
        } else {
            rows_block(Minv, Y, dp, false, i0, s);
        }
        THMB_UNROLL_J
        for (int b = 0; b < ROW_BLK; b++) {
            if ((i0 + b) < THMB_NJ) {
                acc[i0 + b] = s[b];
            }
        }
    }
}

#if THMB_HYP_SHARE_Y
/* The second hypothesis' view of an undecided joint, from the first's (hyp_view(); docs/method.md section 17): the
 * first's u and the torque bounds of the change to the second's state, of |(Y(q, qd, alpha) - Y_0) d| over the box
 * |d_j| <= w_j (yr, hyp_share_bound()) and of M_f's (ym, hyp_share_u()). */
typedef struct {
    float u0[THMB_NJ];
    float yr[THMB_NJ];
    float ym[THMB_NJ];
} view_share_t;
#endif

/* Everything the model evaluation at one state leaves for the bounds (the wide bound needs M_f, Y and y_b). */
typedef struct {
    thmb_trig_t t_own;           /* the trig values and M_f where this evaluation computed them ... */
    matjj_t M_own;
    const thmb_trig_t *t;        /* ... and where they are: t_own / M_own, or a hypothesis' model_pre_t (not copied) */
    const matjj_t *M;            /* the factored inertia M_f at the state */
    matjj_t Db;                  /* the payload's direction D_b (with a payload; box_inertia()) */
    matjp_t Y;                  /* Y(q_v, qd_v, alpha) */
    float alpha[THMB_NJ];       /* the centre of the acceleration, v + c (v without a payload) */
    float c[THMB_NJ];           /* c = -m_c M_f^-1 y_b(v): the payload centre's known offset (0 without one) */
    float yb[THMB_NJ];          /* the payload's inverse dynamics per kg at alpha, D_b alpha + n_b (with a payload) */
    float gd[2][THMB_NJ];       /* the diagonal of the true-M factor's state part and of its motion's (eps_rows()) */
#if THMB_HYP_SHARE_Y
    const view_share_t *vs;     /* the second hypothesis' view: u = u0 + |M_f^-1| (yr + ym), neither Y nor X evaluated;
                                 * Y and M_own are the first's (hyp_view()). NULL otherwise */
#endif
} model_ws_t;

/*
 * The payload's centre (docs/method.md §4.7): its inverse dynamics per kg y_b(a) = D_b a + n_b(q, qd) (n_b from the
 * generated bias functions with p = b), the known offset c = -m_c M_f^-1 y_b(v) of the acceleration, the centre
 * alpha = v + c at which the regressor is then evaluated, and y_b(alpha) = y_b(v) + D_b c. 120 + 27 FLOP.
 */
static void payload_centre(const thmb_box_t *bx, const float pay_b[THMB_NPX], const matjj_t *Minv,
                           const float qd[THMB_NJ], const float v[THMB_NJ], model_ws_t *ws)
{
    float nb[THMB_NJ];
#if THMB_NX > 0
    float nx[THMB_NJ];
#endif
    thmb_model_gen_bias(ws->t, qd, pay_b, nb);
#if THMB_NX > 0
    thmb_model_gen_bias_x(ws->t, qd, &pay_b[THMB_NP], nx);
#endif
    const float mc = 0.5f * (bx->m_lo + bx->m_hi);
    float y[THMB_NJ];
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
#if THMB_NX > 0
        y[l] = dot_j(ws->Db.a[l], v) + (nb[l] + nx[l]);
#else
        y[l] = dot_j(ws->Db.a[l], v) + nb[l];
#endif
    }
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        ws->c[i] = -(mc * dot_j(Minv->a[i], y));
        ws->alpha[i] = v[i] + ws->c[i];
    }
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
        ws->yb[l] = y[l] + dot_j(ws->Db.a[l], ws->c);
    }
}

#if THMB_HYP_SHARE_Y
/* The second hypothesis' view of an undecided joint, from the first's (docs/method.md section 17): the row sums are
 * the first's u0 plus the torque bounds yr + ym through |M_f^-1|. Rare: the loop rolled. */
static void shared_u(const matjj_t *Minv, const model_ws_t *ws, float acc[THMB_NJ])
{
    for (int i = 0; i < THMB_NJ; i++) {
        acc[i] = ws->vs->u0[i] + (dot_abs_j(Minv->a[i], ws->vs->yr) + dot_abs_j(Minv->a[i], ws->vs->ym));
    }
}

/* The row sums of a view: the second hypothesis' from the first's (shared_u(), BOX mode and no payload: hyp_view()),
 * else rows_acc(). */
static THMB_INLINE void view_rows(const matjj_t *Minv, const float Y[THMB_NJ][THMB_NP], const float dp[THMB_NP],
                                  bool l2, const model_ws_t *ws, float acc[THMB_NJ])
{
    if (ws->vs != NULL) {
        shared_u(Minv, ws, acc);
    } else {
        rows_acc(Minv, Y, dp, l2, acc);
    }
}
#endif

/*
 * u_i per mode from M^-1 and Y (and X when X is not NULL), plus the payload's mass half-width m_w |(M_f^-1 y_b)_i|
 * about its centre (the out-of-span half-widths enter as torque, torque_bounds()). BOX: 27 abs, 27 mul, 27 add;
 * PAPER_L2: 3 sqrt.
 */
static bool forcing_u(const thmb_box_t *bx, const matjj_t *Minv, bool l2, const model_ws_t *ws, matjp_t *X,
                      float u[THMB_NJ])
{
    const matjp_t *const Yw = &ws->Y;
    /* CPPCHECK-DEVIATION(ctuuninitvar): the caller's Y is written by thmb_model_gen_regressor() (generated
     * straight-line code) wherever it is read: every row band (rows_acc()), in full where X is asked for
     * (thmb_forcing_bound() zeroes it first); the cross-TU check does not follow those stores */
    /* cppcheck-suppress ctuuninitvar */
    const float(*const Y)[THMB_NP] = Yw->a;
    const float *const dp = bx->w;
    float acc[THMB_NJ];
    for (int i = 0; i < THMB_NJ; i++) {
        acc[i] = 0.0f;
    }
    if (X != NULL) {
        for (int i = 0; i < THMB_NJ; i++) {
            for (int j = 0; j < THMB_NP; j++) {
                float x = Minv->a[i][0] * Y[0][j];
                for (int r = 1; r < THMB_NJ; r++) {
                    x += Minv->a[i][r] * Y[r][j];
                }
                X->a[i][j] = x;
                if (l2) {
                    acc[i] += x * x;
                } else {
                    acc[i] += fabsf(x) * dp[j];
                }
            }
        }
    } else {
#if THMB_HYP_SHARE_Y
        view_rows(Minv, Y, dp, l2, ws, acc);
#else
        rows_acc(Minv, Y, dp, l2, acc);
#endif
    }
    if (l2) {
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            acc[i] = sqrtf(acc[i]) * bx->w_max;
        }
    }
    if (bx->pay) {
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            acc[i] += bx->m_w * fabsf(dot_j(Minv->a[i], ws->yb));
        }
    }
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        u[i] = acc[i] * BND_UP;
    }
    /* u >= 0 (or NaN): the sum is finite exactly when all are (or it overflows: then refused too) */
    return fin(sum_j(u));
}

/* The estimate's model at one state, evaluated by a hypothesis' command (thmb_step.c, hyp_command()) and reused by
 * the bounds of its view at the same state: without a payload M_f = M^ there (docs/method.md section 17). */
typedef struct {
    thmb_trig_t t;
    matjj_t M;          /* M^(q) */
    matjj_t Minv;       /* its inverse (thmb_ldlt_inverse() returned THMB_OK) */
#if THMB_HYP_SHARE_Y
    const view_share_t *vs; /* the second hypothesis' view (BOX mode only, hyp_view()), else NULL */
#endif
} model_pre_t;

/*
 * M_f^-1 for box bx (M_f: the inertia at the box's centre, M^ without a payload), the acceleration's centre alpha
 * (v + c with a payload, payload_centre(); v without), X = M_f(q)^-1 Y(q, qd, alpha); u per mode; with eps not NULL
 * the true-M factor's state part (eps_rows(), padded later). Inputs must be finite and within the model's ranges (the
 * caller checks). Cost: 2 sin/cos kernels, 70 + 26 FLOP model, LDL^T and M^-1 (thmb_ldlt_inverse(): 46 FLOP, 3 div),
 * then forcing_u (BOX: X fused, 135 + 81 FLOP; 99 + 81 with X NULL, the structural zeros skipped), eps 29 + 21 FLOP;
 * a payload adds its inertia and bias, payload_centre() and its eps direction. X may be NULL. pre (no payload only;
 * else NULL): the trig values, M_f and M_f^-1 at q already evaluated, reused (M_f^-1 read from pre in place, *Minv_buf
 * not written); else M_f^-1 goes to *Minv_buf.
 */
static THMB_INLINE thmb_status_t eval_model(const thmb_box_t *bx, const float pay_b[THMB_NPX], uint8_t mode,
                                            const float q[THMB_NJ], const float qd[THMB_NJ], const float v[THMB_NJ],
                                            const model_pre_t *pre, matjp_t *X, matjj_t *Minv_buf, float u[THMB_NJ],
                                            float eps[THMB_NJ], model_ws_t *ws)
{
    const matjj_t *Minv = Minv_buf;
    thmb_status_t st = THMB_OK;
    if (pre != NULL) {
        ws->t = &pre->t; /* read in place, not copied */
        ws->M = &pre->M;
        Minv = &pre->Minv;
    } else {
        st = thmb_model_trig(q, &ws->t_own);
        if (st != THMB_OK) {
            return st;
        }
        box_inertia(bx, pay_b, &ws->t_own, &ws->M_own, &ws->Db);
        ws->t = &ws->t_own;
        ws->M = &ws->M_own;
        st = thmb_ldlt_inverse(ws->M->a, Minv_buf->a);
    }
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        ws->c[i] = 0.0f;
        ws->alpha[i] = v[i];
    }
#if THMB_HYP_SHARE_Y
    ws->vs = (pre != NULL) ? pre->vs : NULL; /* set by hyp_view() in BOX mode only */
    const bool shared = ws->vs != NULL;
#else
    const bool shared = false;
#endif
    if ((st == THMB_OK) && bx->pay) {
        payload_centre(bx, pay_b, Minv, qd, v, ws);
    }
    if (!shared) {
        thmb_model_gen_regressor(ws->t, qd, ws->alpha, ws->Y.a);
    }
    if (st == THMB_OK) {
        const bool ok = forcing_u(bx, Minv, mode == (uint8_t)THMB_BOUND_PAPER_L2, ws, X, u);
        st = (ok && fin(sum_j(ws->alpha))) ? THMB_OK : THMB_ERR_NONFINITE;
    }
    if ((st == THMB_OK) && (eps != NULL)) {
        eps_rows(bx, &ws->Db, ws->t, Minv, eps, ws->gd);
    }
    return st;
}

/* Argument checks of thmb_forcing_bound(). */
static thmb_status_t forcing_args(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                  const float qdd[THMB_NJ])
{
    if (!(all_finite(q, THMB_NJ) && all_finite(qd, THMB_NJ) && all_finite(qdd, THMB_NJ) &&
          all_finite(cfg->p_est, THMB_NP) && all_finite(cfg->dp, THMB_NP) && all_finite(cfg->dp_rel, THMB_NP) &&
          all_finite(cfg->payload_point, 3) && all_finite(cfg->payload_com, 3) && fin(cfg->payload_min_kg) &&
          fin(cfg->payload_max_kg))) {
        return THMB_ERR_NONFINITE;
    }
    thmb_status_t st = THMB_OK;
    for (int j = 0; j < THMB_NP; j++) {
        if ((cfg->dp[j] < 0.0f) || (fabsf(cfg->p_est[j]) > THMB_MODEL_P_MAX) || (cfg->dp[j] > THMB_MODEL_P_MAX) ||
            (cfg->dp_rel[j] < 0.0f) || (cfg->dp_rel[j] > THMB_DP_REL_MAX)) {
            st = THMB_ERR_RANGE;
        }
    }
    for (int i = 0; i < THMB_NJ; i++) {
        if ((fabsf(q[i]) > THMB_MODEL_Q_MAX) || (fabsf(qd[i]) > THMB_MODEL_QD_MAX) ||
            (fabsf(qdd[i]) > THMB_MODEL_QDD_MAX)) {
            st = THMB_ERR_RANGE;
        }
    }
    for (int m = 0; m < 3; m++) { /* the payload point and its centre-of-mass box: 3 coordinates, any NJ */
        if ((fabsf(cfg->payload_point[m]) > THMB_PAYLOAD_DIST_MAX) ||
            !((cfg->payload_com[m] >= 0.0f) && (cfg->payload_com[m] <= THMB_PAYLOAD_DIST_MAX))) {
            st = THMB_ERR_RANGE;
        }
    }
    if (!((cfg->payload_min_kg >= 0.0f) && (cfg->payload_min_kg <= cfg->payload_max_kg) &&
          (cfg->payload_max_kg <= THMB_PAYLOAD_MAX_KG))) {
        st = THMB_ERR_RANGE;
    }
    return st;
}

thmb_status_t thmb_forcing_bound(const thmb_config_t *cfg, const float q[THMB_NJ], const float qd[THMB_NJ],
                                 const float qdd[THMB_NJ], float X[THMB_NJ][THMB_NP], float u[THMB_NJ])
{
    if ((cfg == NULL) || (q == NULL) || (qd == NULL) || (qdd == NULL) || (u == NULL)) {
        return THMB_ERR_NULL;
    }
    matjp_t Xl;
    thmb_status_t st = forcing_args(cfg, q, qd, qdd);
    if (st == THMB_OK) {
        /* the box as thmb_init() builds it (est_constants() and box_build() are pure) */
        est_const_t e;
        float w_arm[THMB_NP];
        float pb[THMB_NPX];
        float pd[THMB_NPX];
        thmb_box_t bx;
        int8_t row = 0;
        est_constants(cfg->p_est, &e);
        arm_widths(cfg->p_est, cfg->dp, cfg->dp_rel, w_arm);
        payload_vectors(cfg->payload_point, cfg->payload_com, pb, pd);
        box_build(&e, cfg->p_est, w_arm, cfg->payload_min_kg, cfg->payload_max_kg, pb, pd, &bx, &row);
        matjj_t Minv;
        model_ws_t ws;
        for (int i = 0; i < THMB_NJ; i++) {
            for (int j = 0; j < THMB_NP; j++) {
                ws.Y.a[i][j] = 0.0f; /* X reads Y whole; the regressor writes only its row bands */
            }
        }
        st = eval_model(&bx, pb, cfg->mode, q, qd, qdd, NULL, &Xl, &Minv, u, NULL, &ws);
    }
    for (int i = 0; i < THMB_NJ; i++) {
        if (st != THMB_OK) {
            u[i] = 0.0f;
        }
        for (int j = 0; j < THMB_NP; j++) {
            if (X != NULL) {
                X[i][j] = (st == THMB_OK) ? Xl.a[i][j] : 0.0f;
            }
        }
    }
    return st;
}
/* ---- step: model bounds ------------------------------------------------------------------------------------------ */

/*
 * How the true M^-1 is bounded in a step (docs/method.md §4.5): the Neumann factor (eps < 1: |(M^-1 z)_i| <= |(M_f^-1
 * z)_i| + row_i max_k |(M_f^-1 z)_k|, row_i = e_i / (1 - eps)) and, in a wide step, the eigenvalue bound lam
 * (|(M^-1 z)_i| <= ||z||_2 / lam); the smaller wins where both exist.
 */
typedef struct {
    float row[THMB_NJ]; /* e_i / (1 - eps), rounded up (neumann only); weighted: h_i / (1 - eps_s), rounded up twice */
    float c[THMB_NJ];   /* weighted only: 1 / s_k rounded up, |x_i| <= w_i + row_i max_k c_k w_k (jerk_bounds()) */
    float lam;          /* lower bound of the true M's smallest eigenvalue over the step (wide only; 0: none) */
    bool neumann;       /* eps < EPS_NEUMANN */
    bool wide;          /* the plain eps >= THMB_EPS_MAX: the two below are read only then */
    bool weighted;      /* row and c are forcing_weighted()'s */
    bool over;          /* eps, weighted where taken, >= THMB_EPS_MAX: the step took the wide bound (wide_step()) */
} minv_t;

/* The Neumann series is used up to this eps (1 - eps >= 1e-3 keeps the factor finite and its rounding small). */
#define EPS_NEUMANN 0.999f

/* max_k x_k / s_k (s > 0), rounded up: the weighted norm's max of forcing_weighted(). */
static float weighted_max(const float x[THMB_NJ], const float s[THMB_NJ])
{
    float m = 0.0f;
    for (int k = 0; k < THMB_NJ; k++) {
        m = maxf(m, x[k] / s[k]);
    }
    return m * BND_UP;
}

/*
 * Bound on |d qdd/dt| inside the coming step, per joint (docs/method.md, "jerk"). With the torque held,
 * M(q) dqdd/dt = -(dM/dt) qdd - dN/dt + d tau_u/dt; the model part is bounded with the Fourier derivative
 * constants over the state box the step can reach, assuming |qdd(t)| <= A_k = 1.02 |qdd(t_k+)|max + 0.1 +
 * 1.5 dt Jest_k on the step (Jest: an estimate of this step's J); the assumption is then checked (a0_k + J_k dt < A_k
 * and A_k <= the a priori bound a_guess), which makes it hold on the whole step by continuity. The true M^-1 as in
 * minv_t; wide (a constant at each call, jerk_bounds()): mi's rows are wide_step()'s, with the eigenvalue bound and,
 * where taken, the weighted rows (max_k c_k w_k for max w). Returns false when the check fails (the caller retries
 * with J as the estimate, then falls back). About 90 FLOP.
 */
static THMB_INLINE bool jerk_core(const thmb_t *mon, const thmb_box_t *bx, const minv_t *mi, const float v[THMB_NJ],
                                  const float F[THMB_NJ], const matjj_t *Minv, const float Jest[THMB_NJ],
                                  float Jb[THMB_NJ], bool wide)
{
    const thmb_config_t *cfg = &mon->cfg;
    const float dt = mon->k.dt;
    float A[THMB_NJ];
    float a0[THMB_NJ];
    float amax = 0.0f;
    float bmax = 0.0f;
    float w23 = 0.0f; /* the largest |qd| bound of the joints the model depends on */
    THMB_UNROLL_J
    for (int k = 0; k < THMB_NJ; k++) {
        const thmb_joint_state_t *js = &mon->j[k];
        a0[k] = fabsf(v[k]) + F[k];
        A[k] = ((1.02f * a0[k]) + 0.1f) + ((1.5f * dt) * Jest[k]);
        /* |qd| over the step: |qd(t_k)| <= |qd_c| + |qd_c - qd_v| + qd_unc, plus dt A */
        const float b = ((fabsf(js->qd_c) + fabsf(js->qd_c - js->qd_v)) + js->qd_unc) + (dt * A[k]);
        bmax = maxf(bmax, b);
        w23 = joint_dep(k) ? maxf(w23, b) : w23;
        amax = maxf(amax, A[k]);
    }
    float R[THMB_NJ];
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
        const thmb_sens_t *s = &bx->sens[l];
        const float ma = dot_j(s->dm, A);
        R[l] = (w23 * ((ma + s->dg) + (s->dgam * bmax * bmax))) + (2.0f * s->sgam * bmax * amax);
    }
    /* Neumann: |x_i| <= w_i + row_i max w, w = |M_f^-1| R */
    float w[THMB_NJ];
    float wmax = 0.0f;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        w[i] = dot_abs_j(Minv->a[i], R);
        wmax = maxf(wmax, w[i]);
    }
    float we = FLT_MAX;
    if (wide) { /* a step off the plain rows (jerk_wide(); a constant: the normal step has none of this) */
        if (mi->lam > 0.0f) {
            /* eigenvalue: |(M^-1 R)_i| <= ||R||_2 / lam (sqrtf and the division round correctly) */
            we = (sqrtf(dot_j(R, R)) / mi->lam) * BND_UP;
        }
        if (mi->weighted) { /* forcing_weighted()'s rows: max_k c_k w_k */
            wmax = 0.0f;
            for (int i = 0; i < THMB_NJ; i++) {
                wmax = maxf(wmax, w[i] * mi->c[i]);
            }
        }
    }
    bool ok = true;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        const float wn = mi->neumann ? ((w[i] + (mi->row[i] * wmax)) * BND_UP) : FLT_MAX;
        Jb[i] = minf(wn, we) + cfg->jerk_bound[i];
        /* false for a NaN or infinite Jb too (A is finite: F and v are) */
        ok = ok && ((a0[i] + (Jb[i] * dt)) < A[i]) && (A[i] <= mon->a_guess);
    }
    return ok;
}

/* jerk_core() for a step whose plain eps reached THMB_EPS_MAX (the eigenvalue bound, the weighted rows), out of
 * line. */
static THMB_NOINLINE bool jerk_wide(const thmb_t *mon, const thmb_box_t *bx, const minv_t *mi, const float v[THMB_NJ],
                                    const float F[THMB_NJ], const matjj_t *Minv, const float Jest[THMB_NJ],
                                    float Jb[THMB_NJ])
{
    return jerk_core(mon, bx, mi, v, F, Minv, Jest, Jb, true);
}

/* The jerk bound of the step (jerk_core()): the normal step's inlined, a wide one's out of line. */
static THMB_INLINE bool jerk_bounds(const thmb_t *mon, const thmb_box_t *bx, const minv_t *mi, const float v[THMB_NJ],
                                    const float F[THMB_NJ], const matjj_t *Minv, const float Jest[THMB_NJ],
                                    float Jb[THMB_NJ])
{
    return mi->wide ? jerk_wide(mon, bx, mi, v, F, Minv, Jest, Jb)
                    : jerk_core(mon, bx, mi, v, F, Minv, Jest, Jb, false);
}

/* How far joint js's true angle can be from its validated value within the step (the true-M factor's motion,
 * section 4.5): q_unc + dt (|qd_v| + qd_unc) + dt^2 a_guess. */
static THMB_INLINE float step_motion(const thmb_joint_state_t *js, float dt, float a_guess)
{
    return (js->q_unc + (dt * (fabsf(js->qd_v) + js->qd_unc))) + (dt * dt * a_guess);
}

/*
 * Torque-level bounds of each row: sensor-induced torque error (section 4.3) plus unmodelled torque (4.4), for the
 * a priori acceleration bound a_guess of the step (checked in jerk_bounds()). With a payload the delta-robot and the
 * estimate's inertia are evaluated at alpha = v + c (|.| <= |v| + |c|), and the out-of-span half-widths add their
 * torque sum_k xm_lk |alpha_k| + xg_l + xc_l b^2 (§4.7).
 */
static void torque_bounds(const thmb_t *mon, const thmb_box_t *bx, const float v[THMB_NJ], const float c[THMB_NJ],
                          const float epsv[THMB_NJ], float a_guess, float tl[THMB_NJ], float *qu23)
{
    const thmb_config_t *cfg = &mon->cfg;
    const float dt = mon->k.dt;
    float dq23 = 0.0f;
    float bmax = 0.0f;
    float dvmax = 0.0f;
    float epsv_max = 0.0f;
    float qu = 0.0f;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        const float dqc = fabsf(js->q_c - js->q_v) + js->q_unc;
        const float dvc = fabsf(js->qd_c - js->qd_v) + js->qd_unc;
        if (joint_dep(i)) { /* the joints the model depends on */
            dq23 = maxf(dq23, dqc);
            qu = maxf(qu, step_motion(js, dt, a_guess));
        }
        bmax = maxf(bmax, fabsf(js->qd_c) + dvc);
        dvmax = maxf(dvmax, dvc);
        epsv_max = maxf(epsv_max, epsv[i]);
    }
    const float bs = bmax + (dt * a_guess);
    float va[THMB_NJ];
    THMB_UNROLL_J
    for (int k = 0; k < THMB_NJ; k++) {
        va[k] = (fabsf(v[k]) + fabsf(c[k])) + epsv[k];
    }
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
        const thmb_sens_t *s = &bx->sens[l];
        const float mv = dot_j(s->dm, va);
        const float ts = ((dq23 * ((mv + s->dg) + (s->dgam * bmax * bmax))) + (2.0f * s->sgam * dvmax * bmax)) +
                         (s->sdm_row * epsv_max);
        tl[l] = ((ts + cfg->tau_margin[l]) + (cfg->tau_margin_acc[l] * a_guess)) + (cfg->tau_margin_vel2[l] * bs * bs);
    }
    if (bx->pay) {
        THMB_UNROLL_J
        for (int l = 0; l < THMB_NJ; l++) {
            tl[l] += (dot_j(bx->xm[l], va) + bx->xg[l]) + (bx->xc[l] * bmax * bmax);
        }
    }
    *qu23 = qu;
}

#if THMB_MODEL_DMQ
/*
 * The true-M factor's motion per dependent angle (docs/method.md §4.5), for a step whose bound charged every
 * angle the largest motion qu23 = max_m qu_m and took eps past THMB_EPS_MAX (the hypotheses' views holding an
 * undecided joint over its hull, §17): E_M = sum_m max(qu_m, qb) dmq_m >= |M(q') - M(q)| entrywise, with qb =
 * min(u_max / 8, qu23) (u_max: the largest position uncertainty of a dependent angle, so that only the widened
 * angles pay). Per entry the generator's sum over m of the per-angle bounds is within 1e-6 of dm
 * (tools/gen_robot.py), so the row sums are er_l = qb (1 + 1e-3) dm_row_l + sum_m (qu_m - qb)^+ dmq_m,l and the
 * diagonal's motion factor lies between qb (1 - 1e-3) and qu23 (1 + 1e-3) (qu23[1], qu23[0]; row_diag()).
 */
static void motion_split(const thmb_t *mon, const thmb_box_t *bx, float a_guess, float qu23[2], float er[THMB_NJ])
{
    float qu[THMB_NTRIG];
    float umax = 0.0f;
    for (int k = 0; k < THMB_NTRIG; k++) {
        const thmb_joint_state_t *js = &mon->j[thmb_model_gen_qdep[k]];
        qu[k] = step_motion(js, mon->k.dt, a_guess);
        umax = maxf(umax, js->q_unc);
    }
    const unsigned b = mon->box_cur; /* bx is box[box_cur] (step_bounds_ws()) */
    const float qb = minf(0.125f * umax, qu23[0]);
    const float qbu = (qb * (1.0f + 1.0e-3f)) * BND_UP; /* BND_UP per term: the sums' rounding too */
    for (int l = 0; l < THMB_NJ; l++) {
        er[l] = qbu * bx->sens[l].dm_row;
    }
    for (int k = 0; k < THMB_NTRIG; k++) {
        const float d = (qu[k] - qb) * BND_UP;
        if (d > 0.0f) {
            for (int l = 0; l < THMB_NJ; l++) {
                er[l] += d * mon->box_dmq[b][l][k];
            }
        }
    }
    qu23[0] *= 1.0f + 1.0e-3f;
    qu23[1] = qb * (1.0f - 1.0e-3f);
}
#endif

/* Row i of row_diag() for g_hi = g and g_lo = glo (the diagonal's bounds). */
static THMB_INLINE void row_diag_row(float g, float glo, float z, float erow, float xmax, float epsv, float *F)
{
    const float d = 1.0f - eps_pad(g);
    /* o >= e_i - G_ii with g_lo <= G_ii; the rounding of the subtraction and the division: the last BND_UP */
    const float o = erow - maxf(0.0f, (glo * (1.0f - (16.0f * FLT_EPSILON))) - 1.0e-5f);
    if ((d > 0.0f) && (o >= 0.0f)) { /* false for NaN */
        const float b = ((z + (o * xmax)) / d) * BND_UP;
        *F = minf(*F, ((b + epsv) * BND_UP));
    }
}

/*
 * The componentwise refinement of the Neumann bound (docs/method.md §4.5): x = z - E x with |E_ik| <= G_ik, the
 * entrywise bound whose row sums e_i are (padded) and whose diagonal is g_i = gd[0]_i + qu23 gd[1]_i (the state
 * part and the step's motion, eps_rows()), gives |x_i| <= z_i + G_ii |x_i| + (e_i - G_ii) ||x||_inf, so
 * |x_i| <= (z_i + o_i X) / (1 - g_hi,i) with g_hi >= G_ii (padded as e_i), o_i = e_i - g_lo,i >= the row's
 * off-diagonal sum (g_lo <= G_ii) and X = xmax = max z / (1 - eps) >= ||x||_inf (the Neumann bound). F_i takes the
 * smaller of this and the Neumann bound (after motion_split(): g_hi from qu23[0], g_lo from qu23[1]). The
 * diagonal dominates the rows of E for an arm whose joints' inertia uncertainty is mostly their own (PUMA-3 joint
 * 1 at +-20 %: about 0.23 of a row sum of 0.26), where the max-norm bound charges every row the largest z.
 */
static void row_diag(const float gd[2][THMB_NJ], const float qu23[2], const float z[THMB_NJ],
                     const float erow[THMB_NJ], float xmax, const float epsv[THMB_NJ], float F[THMB_NJ])
{
#if THMB_MODEL_DMQ
    if (qu23[1] < qu23[0]) {
        /* the per-angle motion bound (motion_split()): the motion part of G's diagonal is at least qu23[1] gd[1]_i */
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            row_diag_row(gd[0][i] + (qu23[0] * gd[1][i]), gd[0][i] + (qu23[1] * gd[1][i]), z[i], erow[i], xmax,
                         epsv[i], &F[i]);
        }
        return;
    }
#endif
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        const float g = gd[0][i] + (qu23[0] * gd[1][i]); /* G_ii within the rounding of g (both bounds) */
        row_diag_row(g, g, z[i], erow[i], xmax, epsv[i], &F[i]);
    }
}

/*
 * The true-M factor over the step (section 4.5): per row e_i, the state part from eval_model() plus the motion's
 * qu23 dm_row through |M_f^-1|, padded; eps = max e_i. With eps < EPS_NEUMANN: F_i = z_i + e_i/(1-eps) max z +
 * eps_v,i (z = u + |M_f^-1| tl), the bound of |qdd - alpha| (§4.7), and mi's Neumann rows; then the componentwise
 * refinement of row_diag() where it is smaller. gd: the state part's diagonal (eps_rows()). Returns eps.
 */
static THMB_INLINE float forcing_bounds(const thmb_box_t *bx, const matjj_t *Minv, const float u[THMB_NJ],
                                        const float tl[THMB_NJ], const float qu23[2], const float *er_in,
                                        const float epsv[THMB_NJ], const float eps_state[THMB_NJ],
                                        const float gd[2][THMB_NJ], minv_t *mi, float F[THMB_NJ])
{
    float zmax = 0.0f;
    float eps = 0.0f;
    float z[THMB_NJ];
    float erow[THMB_NJ];
    float er[THMB_NJ]; /* the motion per row (the same for every row i: computed once), or motion_split()'s */
    THMB_UNROLL_J
    for (int l = 0; l < THMB_NJ; l++) {
        er[l] = (er_in != NULL) ? er_in[l] : (qu23[0] * bx->sens[l].dm_row);
    }
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        float w = 0.0f;
        float e = eps_state[i];
        THMB_UNROLL_J
        for (int l = 0; l < THMB_NJ; l++) {
            const float a = fabsf(Minv->a[i][l]);
            w += a * tl[l];
            e += a * er[l];
        }
        erow[i] = eps_pad(e);
        z[i] = u[i] + w;
        zmax = maxf(zmax, z[i]);
        eps = maxf(eps, erow[i]);
    }
    mi->neumann = eps < EPS_NEUMANN; /* false for NaN */
    mi->wide = !(eps < THMB_EPS_MAX);
    mi->lam = 0.0f;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        mi->row[i] = 0.0f;
    }
    if (mi->neumann) {
        /* x = (I + E)^-1 z = z - E x: |x_i| <= |z_i| + e_i ||x||_inf, ||x||_inf <= ||z||_inf / (1 - eps) */
        const float inv = 1.0f / (1.0f - eps);
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            mi->row[i] = (erow[i] * inv) * BND_UP;
            F[i] = ((z[i] + (mi->row[i] * zmax)) + epsv[i]) * BND_UP;
        }
        if (gd[0][0] >= 0.0f) {
            row_diag(gd, qu23, z, erow, (zmax * inv) * BND_UP, epsv, F);
        }
    }
    return eps;
}

/*
 * A wide step's rows in the max norm weighted by s = the plain rows e (docs/method.md §4.5, "Weighted rows"): with
 * T = max_k |x_k| / s_k, x = z - E x gives |x_i| <= z_i + h_i T with h_i >= (G s)_i (eps_weighted()), so
 * T <= max_k (z_k / s_k) / (1 - eps_s) and F_i = z_i + h_i / (1 - eps_s) max_k (z_k / s_k) + eps_v,i, refined by
 * row_diag() with the row's own X = s_i T. Taken where eps_s is below the plain eps and EPS_NEUMANN: F_i is the
 * smaller of the two Neumann bounds where the plain one exists, mi's rows (the jerk bound's) the weighted ones,
 * and the step is wide only where eps_s reaches THMB_EPS_MAX. The same arguments as forcing_bounds() (gd: ws's), er
 * the motion per row that it charged (wide_step()'s).
 * mi->wide stays set (the jerk bound reads mi->weighted then). Returns whether the step is still wide: eps_s, or
 * the plain eps where the weighted rows were not taken, reaches THMB_EPS_MAX.
 */
static bool forcing_weighted(const thmb_box_t *bx, const model_ws_t *ws, const matjj_t *Minv,
                             const float u[THMB_NJ], const float tl[THMB_NJ], const float qu23[2],
                             const float er[THMB_NJ], const float epsv[THMB_NJ], const float eps_state[THMB_NJ],
                             minv_t *mi, float F[THMB_NJ])
{
    const float(*const gd)[THMB_NJ] = ws->gd; /* the state part's diagonal (eps_rows()) */
    /* forcing_bounds()' rows again (kept out of its inlined normal path): z_i, the padded e_i = s_i, eps = max s */
    float z[THMB_NJ];
    float s[THMB_NJ];
    float eps = 0.0f;
    for (int i = 0; i < THMB_NJ; i++) {
        z[i] = u[i] + dot_abs_j(Minv->a[i], tl);
        s[i] = eps_pad(eps_state[i] + dot_abs_j(Minv->a[i], er));
        eps = maxf(eps, s[i]);
    }
    float h[THMB_NJ];
    float r[THMB_NJ];
    const float es = eps_weighted(bx, &ws->Db, ws->t, Minv, er, s, h, r);
    const bool take = (es < eps) && (es < EPS_NEUMANN); /* false for NaN */
    if (take) {
        const float inv = 1.0f / (1.0f - es);
        const float qz = weighted_max(z, s);
        for (int i = 0; i < THMB_NJ; i++) {
            const float row = (h[i] * inv) * BND_UP;
            const float fw = ((z[i] + (row * qz)) + epsv[i]) * BND_UP;
            /* the jerk bound's: max_k c_k w_k >= max_k w_k / s_k up to the products' rounding, which BND_UP covers */
            mi->row[i] = row * BND_UP;
            mi->c[i] = (1.0f / s[i]) * BND_UP;
            F[i] = mi->neumann ? minf(F[i], fw) : fw;
            if (gd[0][0] >= 0.0f) {
                /* row_diag()'s rows with this row's own X = s_i T (qu23[1] = qu23[0] unless motion_split() ran) */
                row_diag_row(gd[0][i] + (qu23[0] * gd[1][i]), gd[0][i] + (qu23[1] * gd[1][i]), z[i], r[i],
                             ((s[i] * qz) * inv) * BND_UP, epsv[i], &F[i]);
            }
        }
        mi->neumann = true;
    }
    mi->weighted = take;
    return take ? !(es < THMB_EPS_MAX) : true;
}

/*
 * The wide step's eigenvalue bound (docs/method.md §4.5): the larger of the box's global Gershgorin bound lam_true and
 * Gershgorin at this state, min_l (M_f,ll - S_ll - m_l - sum_(k != l) (|M_f,lk| + S_lk)) with S the entrywise spread of
 * the box (box_spread()) and m_l = er_l the step's motion per row (wide_step()); then, where it is positive,
 * |(M^-1 z)_i| <= ||z||_2 / lam with the torque-level z_l = sum_j |Y_lj(alpha)| w_j + m_w |y_b,l(alpha)| + tl_l (the bound of
 * |qdd - alpha|), the smaller of that and the Neumann F (when eps < EPS_NEUMANN). Returns false when neither exists.
 */
static bool wide_forcing(const thmb_box_t *bx, const model_ws_t *ws, const float tl[THMB_NJ],
                         const float er[THMB_NJ], const float epsv[THMB_NJ], minv_t *mi, float F[THMB_NJ])
{
    matjj_t S; /* the box's entrywise spread at the state (a wide step only: computed here) */
    box_spread(bx, &ws->Db, ws->t, &S);
    float lo = FLT_MAX;
    for (int l = 0; l < THMB_NJ; l++) {
        float off = 0.0f;
        for (int k = 0; k < THMB_NJ; k++) {
            off += (k != l) ? (fabsf(ws->M->a[l][k]) + S.a[l][k]) : 0.0f;
        }
        const float loss = ((S.a[l][l] + off) + er[l]) * BND_UP;
        lo = minf(lo, (ws->M->a[l][l] - loss) - (1.0e-5f * (fabsf(ws->M->a[l][l]) + loss)));
    }
    mi->lam = maxf(lo, bx->lam_true);
    if (!(mi->lam > 0.0f)) {
        mi->lam = 0.0f;
        return mi->neumann;
    }
    static const int seg[THMB_NJ] = THMB_MODEL_GEN_Y_SEG;
    float ss = 0.0f;
    for (int l = 0; l < THMB_NJ; l++) {
        float z = 0.0f;
        /* row l is zero left of the bands R >= l (not written: thmb_model_gen_regressor()); z + 0 is z */
        for (int j = (l > 0) ? seg[l - 1] : 0; j < THMB_NP; j++) {
            z += fabsf(ws->Y.a[l][j]) * bx->w[j];
        }
        if (bx->pay) {
            z += bx->m_w * fabsf(ws->yb[l]);
        }
#if THMB_HYP_SHARE_Y
        z += (ws->vs != NULL) ? ws->vs->yr[l] : 0.0f;
#endif
        z = (z * BND_UP) + tl[l];
        ss += z * z;
    }
    const float zi = (sqrtf(ss) / mi->lam) * BND_UP;
    for (int i = 0; i < THMB_NJ; i++) {
        const float fe = (zi + epsv[i]) * BND_UP;
        F[i] = mi->neumann ? minf(F[i], fe) : fe;
    }
    return true;
}

/*
 * A step whose plain eps reaches THMB_EPS_MAX (mi->wide; docs/method.md §4.5), out of the normal step's line: on a
 * robot with per-angle motion rows the motion charged per angle (motion_split(), qu23 updated) and the rows again;
 * where the plain eps still reaches the limit, the weighted rows (forcing_weighted()), and where eps, weighted where
 * taken, still reaches it (mi->over) the wide bound (wide_forcing()). Returns false when no bound exists (model
 * fallback). The arguments as step_passes()' pass (ag: its a_guess).
 */
static THMB_NOINLINE bool wide_step(const thmb_t *mon, const thmb_box_t *bx, const model_ws_t *ws, const matjj_t *Minv,
                                    const float u[THMB_NJ], const float tl[THMB_NJ], float ag, float qu23[2],
                                    const float epsv[THMB_NJ], const float eps_state[THMB_NJ], minv_t *mi,
                                    float F[THMB_NJ])
{
    float er[THMB_NJ]; /* the motion per row: motion_split()'s, or qu23 dm_row (forcing_bounds()') */
#if THMB_MODEL_DMQ
    motion_split(mon, bx, ag, qu23, er);
    (void)forcing_bounds(bx, Minv, u, tl, qu23, er, epsv, eps_state, ws->gd, mi, F);
#else
    (void)mon;
    (void)ag;
    for (int l = 0; l < THMB_NJ; l++) {
        er[l] = qu23[0] * bx->sens[l].dm_row;
    }
#endif
    mi->over = false;
    bool ok = true;
    if (mi->wide) {
        mi->over = forcing_weighted(bx, ws, Minv, u, tl, qu23, er, epsv, eps_state, mi, F);
        ok = !mi->over || wide_forcing(bx, ws, tl, er, epsv, mi, F);
    }
    return ok;
}

/*
 * The payload centre's offset c of the step (copied from the model evaluation) and its float rounding, added to eps_v:
 * c = -m_c M_f^-1 y_b(v) is far below 1e-5 of m_c sum |M_f^-1| |y_b| off, and v + c rounds by eps |v + c| (the
 * identity of §4.7 holds for the float alpha up to M_f times this residual). Returns max |alpha_i|.
 */
static float centre_out(const thmb_box_t *bx, const matjj_t *Minv, const model_ws_t *ws, const float v[THMB_NJ],
                        float c[THMB_NJ], float epsv[THMB_NJ])
{
    float vmax = 0.0f;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        c[i] = ws->c[i];
        vmax = maxf(vmax, fabsf(ws->alpha[i]));
    }
    if (bx->pay) {
        const float mc = 0.5f * (bx->m_lo + bx->m_hi);
        THMB_UNROLL_J
        for (int i = 0; i < THMB_NJ; i++) {
            const float mag = dot_abs2_j(Minv->a[i], ws->yb);
            epsv[i] += (1.0e-5f * (mc * mag)) + (FLT_EPSILON * (fabsf(v[i]) + fabsf(c[i])));
        }
    }
    return vmax;
}

/*
 * The step's F and J for box bx, from the model evaluation ws (M_f^-1, u, the state part of eps): the a priori bound of
 * |qdd| inside the step, a_guess, and the jerk estimates start from the last step's F and J; when this step needs
 * larger ones (the first steps, a box change, a wide step), once or twice more with the values found (the checks of
 * jerk_bounds() decide). Returns false when no pass succeeds or a bound is not finite (model fallback).
 */
static bool step_passes(thmb_t *mon, const thmb_box_t *bx, const matjj_t *Minv, const model_ws_t *ws,
                        const float v[THMB_NJ], const float epsv[THMB_NJ], const float u[THMB_NJ],
                        const float eps_state[THMB_NJ], float vmax, float F[THMB_NJ], float Jb[THMB_NJ], bool *wide)
{
    const float *const vc = ws->alpha; /* the centre of the acceleration, v + c */
    float Jest[THMB_NJ];
    float jmax = 0.0f;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        const float jp = mon->j[i].j_bound;
        Jest[i] = (jp < J_FALLBACK) ? jp : 0.0f;
        jmax = maxf(jmax, Jest[i]);
    }
    float ag = ((1.05f * (vmax + mon->f_prev_max)) + 0.2f) + ((1.5f * mon->k.dt) * jmax);
    bool ok = true;
    bool done = false;
    for (int pass = 0; (pass < 3) && !done && ok; pass++) {
        float tl[THMB_NJ];
        float qu23[2]; /* the largest motion of a dependent angle over the step; the diagonal's factors (row_diag()) */
        minv_t mi;
        torque_bounds(mon, bx, v, ws->c, epsv, ag, tl, &qu23[0]);
        qu23[1] = qu23[0];
        (void)forcing_bounds(bx, Minv, u, tl, qu23, NULL, epsv, eps_state, ws->gd, &mi, F);
        if (mi.wide) {
            minv_t mw = mi; /* a copy: mi's address stays untaken on the normal path */
            ok = wide_step(mon, bx, ws, Minv, u, tl, ag, qu23, epsv, eps_state, &mw, F);
            mi = mw;
        }
        *wide = mi.wide && mi.over;
        ok = ok && fin(sum_j(F)); /* F >= 0 (or NaN): one check for all */
        if (ok) {
            mon->a_guess = ag;
            done = jerk_bounds(mon, bx, &mi, vc, F, Minv, Jest, Jb);
        }
        if (ok && !done) {
            /* next pass: this pass's J as the estimate, a_guess above the A it then needs */
            float need = 0.0f;
            THMB_UNROLL_J
            for (int i = 0; i < THMB_NJ; i++) {
                Jest[i] = minf(Jb[i], J_FALLBACK);
                need = maxf(need, (fabsf(vc[i]) + F[i]) + ((1.5f * mon->k.dt) * Jest[i]));
            }
            ag = maxf(ag, (1.1f * need) + 0.2f);
        }
    }
    return ok && done;
}

/* Commanded accelerations of the coming step and their uncertainty eps_v (float rounding, controller values);
 * false when one is beyond the model's range. */
static THMB_INLINE bool step_command(const thmb_t *mon, const thmb_input_t *in, float v[THMB_NJ], float epsv[THMB_NJ])
{
    const thmb_config_t *cfg = &mon->cfg;
    bool ok = true;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        v[i] = (in->qdd_des[i] + (cfg->kd[i] * (in->qd_des[i] - js->qd_c))) + (cfg->kp[i] * (in->q_des[i] - js->q_c));
        epsv[i] = (RND * ((fabsf(in->qdd_des[i]) + (cfg->kd[i] * (fabsf(in->qd_des[i]) + fabsf(js->qd_c)))) +
                          (cfg->kp[i] * (fabsf(in->q_des[i]) + fabsf(js->q_c))))) +
                  ((cfg->kp[i] * js->cq_unc) + (cfg->kd[i] * js->cv_unc));
        ok = ok && (fabsf(v[i]) <= THMB_MODEL_QDD_MAX); /* also false for NaN */
    }
    return ok;
}

/*
 * The model at the validated state and all bounds of the coming step, for the box in use, for the commanded
 * accelerations v (within epsv of the controller's; epsv gains the payload centre's rounding, centre_out()); ok_in: v
 * is in range. c: the known offset of the acceleration with a payload (0 without): F bounds |qdd - (v + c)| (§4.7).
 * pre (a hypothesis' view, §17; else NULL): the estimate evaluated at the validated state by the hypothesis' command,
 * reused without a payload. Returns false for a model fallback; *wide is set when the step took the wide bound.
 */
static THMB_INLINE bool step_bounds_ws(thmb_t *mon, const float v[THMB_NJ], float epsv[THMB_NJ], bool ok_in,
                                       const model_pre_t *pre, model_ws_t *ws, float c[THMB_NJ], float u[THMB_NJ],
                                       float F[THMB_NJ], float Jb[THMB_NJ], bool *wide)
{
    const thmb_config_t *cfg = &mon->cfg;
    const thmb_box_t *bx = &mon->box[mon->box_cur];
    float q_v[THMB_NJ];
    float qd_v[THMB_NJ];
    bool ok = ok_in;
    THMB_UNROLL_J
    for (int i = 0; i < THMB_NJ; i++) {
        const thmb_joint_state_t *js = &mon->j[i];
        q_v[i] = js->q_v;
        qd_v[i] = js->qd_v;
        c[i] = 0.0f;
        u[i] = 0.0f;
        F[i] = F_FALLBACK;
        Jb[i] = J_FALLBACK;
    }
    *wide = false;
    matjj_t Minv;
    float eps_state[THMB_NJ];
    const model_pre_t *const pr = bx->pay ? NULL : pre;
    ok = ok && (eval_model(bx, mon->pay_b, cfg->mode, q_v, qd_v, v, pr, NULL, &Minv, u, eps_state, ws) == THMB_OK);
    if (ok) {
        const matjj_t *const Mi = (pr != NULL) ? &pr->Minv : &Minv; /* where eval_model() read it */
        const float vmax = centre_out(bx, Mi, ws, v, c, epsv);
        ok = step_passes(mon, bx, Mi, ws, v, epsv, u, eps_state, vmax, F, Jb, wide);
    }
    if (!ok) {
        *wide = false;
        for (int i = 0; i < THMB_NJ; i++) {
            c[i] = 0.0f;
            u[i] = 0.0f;
            F[i] = F_FALLBACK;
            Jb[i] = J_FALLBACK;
        }
    }
    mon->f_prev_max = ok ? max_j(F) : 0.0f;
    return ok;
}

/* step_bounds_ws() in a workspace of its own. */
static THMB_INLINE bool step_bounds(thmb_t *mon, const float v[THMB_NJ], float epsv[THMB_NJ], bool ok_in,
                                    const model_pre_t *pre, float c[THMB_NJ], float u[THMB_NJ], float F[THMB_NJ],
                                    float Jb[THMB_NJ], bool *wide)
{
    model_ws_t ws;
    return step_bounds_ws(mon, v, epsv, ok_in, pre, &ws, c, u, F, Jb, wide);
}

#if THMB_HYP_SHARE_Y
/* step_bounds() out of line in the caller's workspace: the undecided step's views, whose second hypothesis of a joint
 * reads the first's regressor there (model_pre_t.vs). */
static THMB_NOINLINE bool step_bounds_view(thmb_t *mon, const float v[THMB_NJ], float epsv[THMB_NJ], bool ok_in,
                                           const model_pre_t *pre, model_ws_t *ws, float c[THMB_NJ], float u[THMB_NJ],
                                           float F[THMB_NJ], float Jb[THMB_NJ], bool *wide)
{
    return step_bounds_ws(mon, v, epsv, ok_in, pre, ws, c, u, F, Jb, wide);
}
#endif

/* step_bounds() out of line, for a retried bootstrap and the hypotheses' views (rare); with THMB_HYP_SHARE_Y the same
 * code as step_bounds_view() (one copy), in a workspace of its own. */
static THMB_NOINLINE bool step_bounds_cold(thmb_t *mon, const float v[THMB_NJ], float epsv[THMB_NJ], bool ok_in,
                                           const model_pre_t *pre, float c[THMB_NJ], float u[THMB_NJ],
                                           float F[THMB_NJ], float Jb[THMB_NJ], bool *wide)
{
#if THMB_HYP_SHARE_Y
    model_ws_t ws;
    return step_bounds_view(mon, v, epsv, ok_in, pre, &ws, c, u, F, Jb, wide);
#else
    return step_bounds(mon, v, epsv, ok_in, pre, c, u, F, Jb, wide);
#endif
}

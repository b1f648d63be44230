/*
 * thmb_envelope.c - the envelope design of thmb_init(): a Schur test of each joint's ZOH error transition and a
 * search over discrete Lyapunov P-norms (docs/method.md section 7.2).
 *
 * Part of thmb_monitor.c, which includes it after thmb_internal.h: not compiled on its own.
 *
 * SPDX-License-Identifier: MIT
 */

/* ---- envelope design (thmb_init) ----------------------------------------------------------------------------- */

/* Largest singular value of a 2x2 matrix, stable closed form: (|z1| + |z2|) / 2. */
static float sv_max2(float a, float b, float c, float d)
{
    const float s1 = a + d;
    const float t1 = c - b;
    const float s2 = a - d;
    const float t2 = b + c;
    return 0.5f * (sqrtf((s1 * s1) + (t1 * t1)) + sqrtf((s2 * s2) + (t2 * t2)));
}

/*
 * One candidate P-norm: solve (A/r)^T P (A/r) - P = -Q in the scaled state (e, ed / wn), factor P = W^T W and
 * evaluate the norm's constants. Returns false when P is not SPD or rho >= 1.
 */
static bool pnorm_candidate(const float A[2][2], float r, float qs, float qc, float dt, float wn, thmb_pnorm_t *pn)
{
    /* Scaled transition As = S^-1 A S, S = diag(1, wn); input Gs = S^-1 Gamma. */
    const float as11 = A[0][0];
    const float as12 = A[0][1] * wn;
    const float as21 = A[1][0] / wn;
    const float as22 = A[1][1];
    const float ir = 1.0f / r;
    const float a = as11 * ir;
    const float b = as12 * ir;
    const float c = as21 * ir;
    const float d = as22 * ir;
    /* Unknowns x = p11, y = p12, z = p22:
     *   (a^2 - 1) x + 2ac y + c^2 z = -1
     *   ab x + (ad + bc - 1) y + cd z = -qc*qs
     *   b^2 x + 2bd y + (d^2 - 1) z = -qs^2 */
    float m[3][4] = {
        {(a * a) - 1.0f, 2.0f * a * c, c * c, -1.0f},
        {a * b, ((a * d) + (b * c)) - 1.0f, c * d, -qc * qs},
        {b * b, 2.0f * b * d, (d * d) - 1.0f, -(qs * qs)},
    };
    /* Gaussian elimination with partial pivoting (fixed 3x3). */
    for (int col = 0; col < 3; col++) {
        int piv = col;
        for (int rr = col + 1; rr < 3; rr++) {
            if (fabsf(m[rr][col]) > fabsf(m[piv][col])) {
                piv = rr;
            }
        }
        if (piv != col) {
            for (int k = 0; k < 4; k++) {
                const float tmp = m[col][k];
                m[col][k] = m[piv][k];
                m[piv][k] = tmp;
            }
        }
        if (!(fabsf(m[col][col]) > 1.0e-30f)) {
            return false;
        }
        const float inv = 1.0f / m[col][col];
        for (int rr = col + 1; rr < 3; rr++) {
            const float f = m[rr][col] * inv;
            for (int k = col; k < 4; k++) {
                m[rr][k] -= f * m[col][k];
            }
        }
    }
    const float z = m[2][3] / m[2][2];
    const float y = (m[1][3] - (m[1][2] * z)) / m[1][1];
    const float x = ((m[0][3] - (m[0][2] * z)) - (m[0][1] * y)) / m[0][0];
    if (!(fin(x) && fin(y) && fin(z)) || !(x > 0.0f)) {
        return false;
    }
    /* Normalise (the bound is invariant to a scale of P) and factor P = W^T W, W upper triangular. */
    const float w11 = sqrtf(x);
    const float w12 = y / w11;
    const float r22 = z - (w12 * w12);
    if (!(r22 > 0.0f)) {
        return false;
    }
    const float w22 = sqrtf(r22);
    /* normalised so that W11 = 1 (the bound is invariant to a scale of P) */
    const float s = 1.0f / w11;
    const float W11 = 1.0f;
    const float W12 = w12 * s;
    const float W22 = w22 * s;
    const float iW11 = 1.0f;
    const float iW22 = 1.0f / W22;
    const float iW12 = -W12 * iW22;
    /* Mt = W As W^-1 */
    const float t11 = (W11 * as11) + (W12 * as21);
    const float t12 = (W11 * as12) + (W12 * as22);
    const float t21 = W22 * as21;
    const float t22 = W22 * as22;
    const float m11 = t11 * iW11;
    const float m12 = (t11 * iW12) + (t12 * iW22);
    const float m21 = t21 * iW11;
    const float m22 = (t21 * iW12) + (t22 * iW22);
    /* Rounding margin: 16 eps times the Frobenius norm of |W| |As| |W^-1|. */
    const float u11 = (fabsf(W11) * fabsf(as11)) + (fabsf(W12) * fabsf(as21));
    const float u12 = (fabsf(W11) * fabsf(as12)) + (fabsf(W12) * fabsf(as22));
    const float u21 = fabsf(W22) * fabsf(as21);
    const float u22 = fabsf(W22) * fabsf(as22);
    const float v11 = u11 * fabsf(iW11);
    const float v12 = (u11 * fabsf(iW12)) + (u12 * fabsf(iW22));
    const float v21 = u21 * fabsf(iW11);
    const float v22 = (u21 * fabsf(iW12)) + (u22 * fabsf(iW22));
    const float fro = sqrtf((v11 * v11) + (v12 * v12) + (v21 * v21) + (v22 * v22));
    const float rho = (sv_max2(m11, m12, m21, m22) + (16.0f * FLT_EPSILON * fro)) * (1.0f + (4.0f * FLT_EPSILON));
    if (!(rho < 1.0f)) {
        return false;
    }
    const float g1 = 0.5f * dt * dt;
    const float g2 = dt / wn;
    const float wg1 = (W11 * g1) + (W12 * g2);
    const float wg2 = W22 * g2;
    pn->w11 = W11;
    pn->w12 = W12;
    pn->w22 = W22;
    pn->rho = rho;
    pn->gam = sqrtf((wg1 * wg1) + (wg2 * wg2)) * (1.0f + (8.0f * FLT_EPSILON));
    /* position: |x1| <= ||row 1 of W^-1|| ||W xs||; velocity: |x2| = wn |xs2| <= wn ||row 2 of W^-1|| ||W xs|| */
    pn->proj = sqrtf((iW11 * iW11) + (iW12 * iW12)) * (1.0f + (8.0f * FLT_EPSILON));
    pn->nq = fabsf(W11) * (1.0f + (8.0f * FLT_EPSILON));
    pn->nv = (sqrtf((W12 * W12) + (W22 * W22)) / wn) * (1.0f + (8.0f * FLT_EPSILON));
    return true;
}

/* Search over (r, Q): keeps the design minimising the position bound and the one minimising the velocity bound. */
static bool envelope_search(const float A[2][2], float rho_phi, float dt, float wn, thmb_env_const_t *env)
{
    static const float fr[11] = {0.02f, 0.05f, 0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f, 0.7f, 0.8f, 0.9f};
    static const float qsv[9] = {0.03f, 0.1f, 0.3f, 0.6f, 1.0f, 1.7f, 3.0f, 10.0f, 30.0f};
    static const float qcv[7] = {-0.9f, -0.6f, -0.3f, 0.0f, 0.3f, 0.6f, 0.9f};
    float best_pos = FLT_MAX;
    float best_vel = FLT_MAX;
    bool found = false;
    for (int n = 0; n < (11 * 9 * 7); n++) {
        const float r = rho_phi + ((1.0f - rho_phi) * fr[n / 63]);
        thmb_pnorm_t pn;
        if ((r < 1.0f) && pnorm_candidate(A, r, qsv[(n / 7) % 9], qcv[n % 7], dt, wn, &pn)) {
            const float ss = pn.gam / (1.0f - pn.rho);
            const float bp = pn.proj * ss;
            const float bv = (wn / pn.w22) * ss;
            if (bp < best_pos) {
                best_pos = bp;
                env->pos = pn;
                found = true;
            }
            if (bv < best_vel) {
                best_vel = bv;
                env->vel = pn;
                env->vel.proj = (wn / pn.w22) * (1.0f + (8.0f * FLT_EPSILON));
            }
        }
    }
    return found;
}

/*
 * Envelope design of one joint: Schur test of the ZOH error transition, then a search over (r, Q) of the
 * discrete Lyapunov P-norms, keeping the one that minimises the steady-state position bound and the one that
 * minimises the velocity bound (docs/method.md, "envelope").
 */
static thmb_status_t envelope_design(float dt, float kp, float kd, thmb_env_const_t *env)
{
    const float p11 = 1.0f - (0.5f * dt * dt * kp);
    const float p12 = dt - (0.5f * dt * dt * kd);
    const float p21 = -dt * kp;
    const float p22 = 1.0f - (dt * kd);
    env->phi[0][0] = p11;
    env->phi[0][1] = p12;
    env->phi[1][0] = p21;
    env->phi[1][1] = p22;
    const float tr = p11 + p22;
    const float det = (p11 * p22) - (p12 * p21);
    /* Jury: |det| < 1 and |tr| < 1 + det */
    if (!((fabsf(det) < 1.0f) && (fabsf(tr) < (1.0f + det)))) {
        return THMB_ERR_CFG_UNSTABLE;
    }
    const float disc = (tr * tr) - (4.0f * det);
    float rho_phi = 0.0f;
    if (disc < 0.0f) {
        rho_phi = sqrtf(det);
    } else {
        const float sq = sqrtf(disc);
        rho_phi = maxf(fabsf(0.5f * (tr + sq)), fabsf(0.5f * (tr - sq)));
    }
    if (!(rho_phi < 1.0f)) {
        return THMB_ERR_CFG_UNSTABLE;
    }
    const float A[2][2] = {{p11, p12}, {p21, p22}};
    return envelope_search(A, rho_phi, dt, sqrtf(kp), env) ? THMB_OK : THMB_ERR_CFG_UNSTABLE;
}

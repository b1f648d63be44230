// rne_check.cpp - independent oracle: a double-precision recursive Newton-Euler of the PUMA 560 (joints 1-3)
// written with Eigen, compared against the C float model (firmware/core/thmb_model*.c).
//
// The oracle shares nothing with the C model but the table (puma_links_gen.h, generated from
// host/thmb_host/data/puma560_akb.toml): its own modified-DH kinematics, its own parallel-axis conversion, the
// textbook RNE recursion (Craig, ch. 6), motor inertia as Jm G^2 qdd_i added to tau_i.
//
// Checks:
//   1. The oracle itself: with the full table it reproduces the "full" vectors of puma560-akb.md section 4
//      (M, g at three q; rne at S1-S3) to 1e-4 (values printed to 5 decimals there).
//   2. With the link-frame products XY2, YZ2, YZ3 zeroed (the 9-parameter model), torque and inertia against the
//      C float model on 10^4 random states, q in [-pi, pi], qd in [-3, 3], qdd in [-10, 10]:
//        torque error  ||tau_c - tau_e||_2 / max(||tau_e||_2, 1)   <= 2e-5
//        inertia error ||M_c - M_e||_F   / max(||M_e||_F, 1)       <= 1e-6
//      Measured worst (gcc 12, x86-64): torque 3.3e-6 at 10^4 states (7.6e-6 at 10^6), inertia 1.0e-7 (1.2e-7).
//      The torque error is float rounding of sums whose terms reach ~100 N*m while tau can be ~1 N*m (e.g.
//      qdd2 ZZ2R = 63 against MX2R gravity = 32): 2^-24 * 100 = 6e-6. The bounds leave 2.6x / 8x margin over
//      the 10^6-state worst case.
//   3. The dropped products' effect at the same states (printed, not asserted: test_model_pinocchio.py does).
//
// Closing line: "rne_check: N passed, M failed"; exit status 1 on any failure.
#include <Eigen/Dense>

#include <cmath>
#include <cstdio>
#include <random>

#include "puma_links_gen.h"
#include "thmb_model.h"

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

constexpr double kPi = 3.14159265358979323846;

struct Body {
    double alpha, a, d;  // MDH: alpha_{i-1} [rad], a_{i-1}, d_i [m]
    double m;
    Vector3d r;          // COM in frame i
    Matrix3d Ic;         // inertia about the COM
    double Ia;           // Jm G^2
};

// Link bodies from the table; drop_products zeroes the link-frame XY2, YZ2, YZ3 (origin-frame products).
void make_bodies(bool drop_products, Body b[3])
{
    for (int i = 0; i < 3; i++) {
        const puma::Link &L = puma::kLinks[i];
        b[i].alpha = L.alpha_deg * kPi / 180.0;
        b[i].a = L.a;
        b[i].d = L.d;
        b[i].m = L.m;
        b[i].r = Vector3d(L.r[0], L.r[1], L.r[2]);
        Matrix3d Ic;
        Ic << L.I[0], L.I[3], L.I[5], L.I[3], L.I[1], L.I[4], L.I[5], L.I[4], L.I[2];
        const Matrix3d shift = L.m * (b[i].r.squaredNorm() * Matrix3d::Identity() - b[i].r * b[i].r.transpose());
        Matrix3d Io = Ic + shift;  // about the frame origin
        if (drop_products) {
            if (i == 1) {
                Io(0, 1) = Io(1, 0) = 0.0;  // XY2
                Io(1, 2) = Io(2, 1) = 0.0;  // YZ2
            }
            if (i == 2) {
                Io(1, 2) = Io(2, 1) = 0.0;  // YZ3
            }
        }
        b[i].Ic = Io - shift;
        b[i].Ia = L.Jm * L.G * L.G;
    }
}

Matrix3d rot_x(double t)
{
    Matrix3d R;
    R << 1, 0, 0, 0, std::cos(t), -std::sin(t), 0, std::sin(t), std::cos(t);
    return R;
}

Matrix3d rot_z(double t)
{
    Matrix3d R;
    R << std::cos(t), -std::sin(t), 0, std::sin(t), std::cos(t), 0, 0, 0, 1;
    return R;
}

// tau = RNE(q, qd, qdd) with gravity scale gs (1: table gravity, 0: none), motor inertia included.
Vector3d rne(const Body b[3], const Vector3d &q, const Vector3d &qd, const Vector3d &qdd, double gs)
{
    const Vector3d z(0, 0, 1);
    Matrix3d R[4];  // R[i]: frame i in frame i-1 (R[3] = I: no link 4)
    Vector3d p[4];  // origin of frame i in frame i-1
    for (int i = 0; i < 3; i++) {
        // MDH: Rot_x(alpha_{i-1}) Trans_x(a_{i-1}) Rot_z(q_i) Trans_z(d_i)
        const double ca = std::cos(b[i].alpha);
        const double sa = std::sin(b[i].alpha);
        R[i + 1] = rot_x(b[i].alpha) * rot_z(q[i]);
        p[i + 1] = Vector3d(b[i].a, -sa * b[i].d, ca * b[i].d);
    }
    R[0] = Matrix3d::Identity();
    Vector3d w = Vector3d::Zero();
    Vector3d wd = Vector3d::Zero();
    Vector3d vd = -gs * Vector3d(puma::kGravity[0], puma::kGravity[1], puma::kGravity[2]);
    Vector3d F[3];
    Vector3d Nm[3];
    for (int i = 0; i < 3; i++) {
        const Matrix3d &Ri = R[i + 1];
        const Vector3d &pi = p[i + 1];
        const Vector3d vd_i = Ri.transpose() * (wd.cross(pi) + w.cross(w.cross(pi)) + vd);
        const Vector3d w_prev_i = Ri.transpose() * w;
        const Vector3d w_i = w_prev_i + qd[i] * z;
        const Vector3d wd_i = Ri.transpose() * wd + w_prev_i.cross(qd[i] * z) + qdd[i] * z;
        const Vector3d vc = vd_i + wd_i.cross(b[i].r) + w_i.cross(w_i.cross(b[i].r));
        F[i] = b[i].m * vc;
        Nm[i] = b[i].Ic * wd_i + w_i.cross(b[i].Ic * w_i);
        w = w_i;
        wd = wd_i;
        vd = vd_i;
    }
    Vector3d f = Vector3d::Zero();
    Vector3d n = Vector3d::Zero();
    Vector3d tau;
    for (int i = 2; i >= 0; i--) {
        const Matrix3d Rn = (i == 2) ? Matrix3d::Identity() : R[i + 2];
        const Vector3d pn = (i == 2) ? Vector3d::Zero() : p[i + 2];
        const Vector3d fn = Rn * f;
        const Vector3d n_i = Nm[i] + Rn * n + b[i].r.cross(F[i]) + pn.cross(fn);
        f = fn + F[i];
        n = n_i;
        tau[i] = n_i.dot(z) + b[i].Ia * qdd[i];
    }
    return tau;
}

Matrix3d inertia(const Body b[3], const Vector3d &q)
{
    Matrix3d M;
    for (int j = 0; j < 3; j++) {
        M.col(j) = rne(b, q, Vector3d::Zero(), Vector3d::Unit(j), 0.0);
    }
    return M;
}

int g_pass = 0;
int g_fail = 0;

void check(bool ok, const char *what, double value, double bound)
{
    std::printf("%s %-58s %.3e (bound %.1e)\n", ok ? "PASS" : "FAIL", what, value, bound);
    (ok ? g_pass : g_fail)++;
}

// The C model: trig, torque and inertia for the AKB86 parameters.
bool c_model(const Vector3d &q, const Vector3d &qd, const Vector3d &qdd, Vector3d &tau, Matrix3d &M)
{
    const float qf[3] = {float(q[0]), float(q[1]), float(q[2])};
    const float qdf[3] = {float(qd[0]), float(qd[1]), float(qd[2])};
    const float qddf[3] = {float(qdd[0]), float(qdd[1]), float(qdd[2])};
    thmb_trig_t t;
    float tf[3];
    float Mf[3][3];
    if (thmb_model_trig(qf, &t) != THMB_OK || thmb_model_torque(&t, qdf, qddf, thmb_model_p_nom, tf) != THMB_OK ||
        thmb_model_inertia(&t, thmb_model_p_nom, Mf) != THMB_OK) {
        return false;
    }
    for (int i = 0; i < 3; i++) {
        tau[i] = tf[i];
        for (int j = 0; j < 3; j++) {
            M(i, j) = Mf[i][j];
        }
    }
    return true;
}

void check_section4(const Body full[3])
{
    // puma560-akb.md section 4, "full" rows.
    const double qv[3][3] = {{0, 0, 0}, {0, kPi / 2, -kPi / 2}, {0.3, -0.8, 1.2}};
    const double Mv[3][9] = {
        {4.0325, -0.03139, -0.05514, -0.03139, 6.35882, 0.08952, -0.05514, 0.08952, 0.95195},
        {2.66371, 0.55416, -0.05514, 0.55416, 6.06865, -0.05556, -0.05514, -0.05556, 0.95195},
        {3.42562, -0.47132, -0.05079, -0.47132, 6.62927, 0.22474, -0.05079, 0.22474, 0.95195}};
    const double gv[3][3] = {{0, -31.93979, 0}, {0, 1.02416, 0}, {0, -24.27094, -1.28359}};
    const double Sq[3][3] = {{0.1, -0.4, 0.7}, {0.3, -0.8, 1.2}, {0.3, -0.8, 1.2}};
    const double Sqd[3][3] = {{0.5, -0.3, 0.2}, {-1.0, 0.8, 1.5}, {0, 0, 0}};
    const double Sqdd[3][3] = {{1, 0.5, -0.8}, {0, 0, 0}, {2, -1, 3}};
    const double St[3][3] = {{3.70959, -28.1049, -1.74416}, {-1.31893, -24.87205, -1.43796},
                             {7.17021, -31.16862, 1.24594}};
    double worst = 0.0;
    for (int k = 0; k < 3; k++) {
        const Vector3d q(qv[k][0], qv[k][1], qv[k][2]);
        const Matrix3d M = inertia(full, q);
        const Vector3d g = rne(full, q, Vector3d::Zero(), Vector3d::Zero(), 1.0);
        for (int i = 0; i < 3; i++) {
            worst = std::fmax(worst, std::fabs(g[i] - gv[k][i]));
            for (int j = 0; j < 3; j++) {
                worst = std::fmax(worst, std::fabs(M(i, j) - Mv[k][3 * i + j]));
            }
        }
        const Vector3d tau = rne(full, Vector3d(Sq[k][0], Sq[k][1], Sq[k][2]),
                                 Vector3d(Sqd[k][0], Sqd[k][1], Sqd[k][2]),
                                 Vector3d(Sqdd[k][0], Sqdd[k][1], Sqdd[k][2]), 1.0);
        for (int i = 0; i < 3; i++) {
            worst = std::fmax(worst, std::fabs(tau[i] - St[k][i]));
        }
    }
    check(worst <= 1e-4, "oracle (full table) vs section 4 full M, g, rne: max abs", worst, 1e-4);
}

}  // namespace

int main()
{
    Body full[3];
    Body drop[3];
    make_bodies(false, full);
    make_bodies(true, drop);
    check_section4(full);

    std::mt19937_64 rng(20240607);
    std::uniform_real_distribution<double> uq(-kPi, kPi), uqd(-3.0, 3.0), uqdd(-10.0, 10.0);
    const int n = 10000;
    double worst_tau = 0.0;
    double worst_M = 0.0;
    double worst_drop = 0.0;
    double worst_abs = 0.0;
    int c_errors = 0;
    for (int s = 0; s < n; s++) {
        const Vector3d q(uq(rng), uq(rng), uq(rng));
        const Vector3d qd(uqd(rng), uqd(rng), uqd(rng));
        const Vector3d qdd(uqdd(rng), uqdd(rng), uqdd(rng));
        // the oracle sees exactly the float inputs the C model sees
        const Vector3d qf = q.cast<float>().cast<double>();
        const Vector3d qdf = qd.cast<float>().cast<double>();
        const Vector3d qddf = qdd.cast<float>().cast<double>();
        Vector3d tau_c;
        Matrix3d M_c;
        if (!c_model(qf, qdf, qddf, tau_c, M_c)) {
            c_errors++;
            continue;
        }
        const Vector3d tau_e = rne(drop, qf, qdf, qddf, 1.0);
        const Matrix3d M_e = inertia(drop, qf);
        worst_tau = std::fmax(worst_tau, (tau_c - tau_e).norm() / std::fmax(tau_e.norm(), 1.0));
        worst_abs = std::fmax(worst_abs, (tau_c - tau_e).norm());
        worst_M = std::fmax(worst_M, (M_c - M_e).norm() / std::fmax(M_e.norm(), 1.0));
        const Vector3d tau_full = rne(full, qf, qdf, qddf, 1.0);
        worst_drop = std::fmax(worst_drop, (tau_full - tau_e).cwiseAbs().maxCoeff());
    }
    check(c_errors == 0, "C model accepted every random state (errors)", c_errors, 0);
    std::printf("info %d random states: q in [-pi, pi], qd in [-3, 3], qdd in [-10, 10]\n", n);
    check(worst_tau <= 2e-5, "torque  ||tau_c - tau_e|| / max(||tau_e||, 1), worst", worst_tau, 2e-5);
    check(worst_M <= 1e-6, "inertia ||M_c - M_e||_F / max(||M_e||_F, 1), worst", worst_M, 1e-6);
    std::printf("info worst absolute torque error %.2e N*m\n", worst_abs);
    std::printf("info dropped products XY2 YZ2 YZ3 at these states: max |tau_full - tau_9p| = %.4f N*m\n",
                worst_drop);
    std::printf("rne_check: %d passed, %d failed\n", g_pass, g_fail);
    return g_fail == 0 ? 0 : 1;
}

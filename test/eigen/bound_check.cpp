// bound_check.cpp - Eigen cross-check of the monitor's forcing bounds (thmb_forcing_bound, firmware/core/thmb_monitor.c).
//
// On random states:
//   1. the paper's "SVD of a row" (Eigen JacobiSVD of each 1x9 row of X, double and float) equals the C row norm that
//      PAPER_L2 uses (u_L2 / max_j dp_j), relative 1e-5;
//   2. the BOX bound u_i = sum_j |X_ij| dp_j equals the worst case over all 2^9 parameter-box vertices, enumerated in
//      double from the same X, relative 1e-5, and is never below it;
//   3. the 3x9 X from C agrees with an Eigen LDLT solve of M^-1 Y in double from the C model's M and Y (relative 1e-4 of
//      the row scale): the explicit inverse the monitor forms is accurate.
// Prints "N passed, M failed" and exits non-zero on any failure.
//
// SPDX-License-Identifier: MIT
#include <Eigen/Dense>
#include <Eigen/SVD>

#include <cmath>
#include <cstdio>
#include <random>

extern "C" {
#include "thmb.h"
}

namespace {

int passed = 0;
int failed = 0;

void check(bool ok, const char *what, int state, int row, double a, double b)
{
    if (ok) {
        passed++;
    } else {
        failed++;
        if (failed <= 20) {
            std::printf("FAIL %s: state %d row %d: %.9g vs %.9g\n", what, state, row, a, b);
        }
    }
}

}  // namespace

int main()
{
    std::mt19937_64 rng(20240611ULL);
    std::uniform_real_distribution<double> uq(-3.14159, 3.14159), uv(-3.0, 3.0), ua(-20.0, 20.0), uw(0.5, 1.5);
    thmb_config_t cfg;
    thmb_config_default(&cfg);
    const int n_states = 2000;
    double worst_svd = 0.0, worst_box = 0.0, worst_x = 0.0;
    for (int s = 0; s < n_states; s++) {
        float q[THMB_NJ], qd[THMB_NJ], qdd[THMB_NJ];
        for (int i = 0; i < THMB_NJ; i++) {
            q[i] = static_cast<float>(uq(rng));
            qd[i] = static_cast<float>(uv(rng));
            qdd[i] = static_cast<float>(ua(rng));
        }
        // half the states with unequal widths dp_j
        for (int j = 0; j < THMB_NP; j++) {
            cfg.dp[j] = (s % 2 == 0) ? 0.003f : static_cast<float>(0.003 * uw(rng));
        }
        float X[THMB_NJ][THMB_NP], u_box[THMB_NJ], u_l2[THMB_NJ];
        cfg.mode = THMB_BOUND_BOX;
        const thmb_status_t st1 = thmb_forcing_bound(&cfg, q, qd, qdd, X, u_box);
        cfg.mode = THMB_BOUND_PAPER_L2;
        const thmb_status_t st2 = thmb_forcing_bound(&cfg, q, qd, qdd, nullptr, u_l2);
        check(st1 == THMB_OK && st2 == THMB_OK, "status", s, -1, st1, st2);
        if (st1 != THMB_OK || st2 != THMB_OK) {
            continue;
        }
        double dpm = 0.0;
        for (int j = 0; j < THMB_NP; j++) {
            dpm = std::fmax(dpm, static_cast<double>(cfg.dp[j]));
        }
        for (int i = 0; i < THMB_NJ; i++) {
            Eigen::Matrix<double, 1, THMB_NP> rd;
            Eigen::Matrix<float, 1, THMB_NP> rf;
            for (int j = 0; j < THMB_NP; j++) {
                rd(0, j) = X[i][j];
                rf(0, j) = X[i][j];
            }
            // 1. SVD of the row == C row norm
            Eigen::JacobiSVD<Eigen::Matrix<double, 1, THMB_NP>> svd_d(rd);
            Eigen::JacobiSVD<Eigen::Matrix<float, 1, THMB_NP>> svd_f(rf);
            const double sig_d = svd_d.singularValues()(0);
            const double sig_f = svd_f.singularValues()(0);
            const double sig_c = static_cast<double>(u_l2[i]) / dpm;
            const double e1 = std::fabs(sig_c - sig_d) / std::fmax(sig_d, 1e-30);
            const double e2 = std::fabs(sig_f - sig_d) / std::fmax(sig_d, 1e-30);
            worst_svd = std::fmax(worst_svd, std::fmax(e1, e2));
            check(e1 < 1e-5, "JacobiSVD(double) vs C row norm", s, i, sig_d, sig_c);
            check(e2 < 1e-5, "JacobiSVD(float) vs double", s, i, sig_f, sig_d);
            // 2. BOX == vertex enumeration
            double best = 0.0;
            for (int v = 0; v < (1 << THMB_NP); v++) {
                double f = 0.0;
                for (int j = 0; j < THMB_NP; j++) {
                    f += rd(0, j) * (((v >> j) & 1) ? static_cast<double>(cfg.dp[j]) : -static_cast<double>(cfg.dp[j]));
                }
                best = std::fmax(best, std::fabs(f));
            }
            const double e3 = std::fabs(static_cast<double>(u_box[i]) - best) / std::fmax(best, 1e-30);
            worst_box = std::fmax(worst_box, e3);
            check(e3 < 1e-5 && static_cast<double>(u_box[i]) >= best * (1.0 - 1e-7), "BOX vs 512-vertex enumeration", s, i,
                  static_cast<double>(u_box[i]), best);
        }
        // 3. X vs an Eigen LDLT solve in double from the C model's M and Y
        thmb_trig_t t;
        float Yf[THMB_NJ][THMB_NP], Mf[THMB_NJ][THMB_NJ];
        if (thmb_model_trig(q, &t) == THMB_OK && thmb_model_regressor(&t, qd, qdd, Yf) == THMB_OK &&
            thmb_model_inertia(&t, cfg.p_est, Mf) == THMB_OK) {
            Eigen::Matrix3d M;
            Eigen::Matrix<double, 3, THMB_NP> Y;
            for (int r = 0; r < 3; r++) {
                for (int c = 0; c < 3; c++) {
                    M(r, c) = Mf[r][c];
                }
                for (int j = 0; j < THMB_NP; j++) {
                    Y(r, j) = Yf[r][j];
                }
            }
            const Eigen::Matrix<double, 3, THMB_NP> Xd = M.ldlt().solve(Y);
            for (int i = 0; i < 3; i++) {
                double scale = 0.0, err = 0.0;
                for (int j = 0; j < THMB_NP; j++) {
                    scale = std::fmax(scale, std::fabs(Xd(i, j)));
                    err = std::fmax(err, std::fabs(Xd(i, j) - static_cast<double>(X[i][j])));
                }
                const double e4 = err / std::fmax(scale, 1e-30);
                worst_x = std::fmax(worst_x, e4);
                check(e4 < 1e-4, "X = M^-1 Y vs Eigen LDLT (double)", s, i, err, scale);
            }
        } else {
            check(false, "model", s, -1, 0, 0);
        }
    }
    std::printf("bound_check: %d random states x 3 rows; worst relative differences: JacobiSVD sigma vs C row norm %.2e, "
                "BOX vs vertex enumeration %.2e, X vs Eigen LDLT %.2e\n",
                n_states, worst_svd, worst_box, worst_x);
    std::printf("bound_check: %d passed, %d failed\n", passed, failed);
    return failed == 0 ? 0 : 1;
}

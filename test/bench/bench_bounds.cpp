// bench_bounds.cpp - host comparison of the forcing-bound kernels, counted with callgrind (make bench).
//
// For NSTATES deterministic states (q, qd, qdd in the joint ranges) the regressor form X = M^-1 Y (3x9) is
// computed once through the core (thmb_forcing_bound), then each kernel runs over all states between
// CALLGRIND_ZERO_STATS and CALLGRIND_DUMP_STATS_AT("<kernel>") (nothing else in between), so callgrind writes
// one dump per kernel:
//   core_box / core_l2       thmb_forcing_bound() end to end (trig, model, LDL^T solve, X, row bounds), BOX / PAPER_L2
//   rows_box                 our closed-form BOX row bound u_i = sum_j |X_ij| dp_j (the core's arithmetic, given X)
//   rows_l2                  our closed-form PAPER_L2 bound ||X_i||_2 * max_j dp_j (given X)
//   eigen_svd_rows           Eigen JacobiSVD of each 1x9 row (the paper's "SVD of a row") times p_r
//   eigen_svd_x              Eigen JacobiSVD of the whole 3x9 X (singular values only)
//   vertices_512             the paper's enumeration of all 2^9 parameter-box vertices: max_v |(X delta_v)_i|
// run_bench.py divides each dump's instruction count (Ir) by NSTATES. Outside valgrind the program only checks
// the kernels agree (BOX == vertex maximum, sigma == row norm) and prints them.
//
// Built with g++ -O2 -ffp-contract=off (mk/target.mk), Eigen from /usr/include/eigen3.
// SPDX-License-Identifier: MIT

#include <valgrind/callgrind.h>

#include <Eigen/Dense>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>

extern "C" {
#include "thmb.h"
}

namespace {

constexpr int NS = 512;  // states
using Mat39 = Eigen::Matrix<float, 3, 9, Eigen::RowMajor>;
using Row9 = Eigen::Matrix<float, 1, 9>;

struct State {
    float q[3], qd[3], qdd[3];
};

State st[NS];
float X[NS][3][9];
float out[NS][3];
float out2[NS][3];
volatile float sink;

uint32_t lcg = 12345u;
float urand(float lo, float hi)
{
    lcg = lcg * 1664525u + 1013904223u;
    return lo + (hi - lo) * static_cast<float>(lcg >> 8) * (1.0f / 16777216.0f);
}

thmb_config_t cfg_box, cfg_l2;

__attribute__((noinline)) void k_core(const thmb_config_t *cfg)
{
    for (int s = 0; s < NS; s++) {
        (void)thmb_forcing_bound(cfg, st[s].q, st[s].qd, st[s].qdd, nullptr, out[s]);
    }
}

// The core's BOX arithmetic given X (eval_model: acc += |x| dp_j in j order, then the 1 + 16 eps inflation).
__attribute__((noinline)) void k_rows_box(const float *dp)
{
    const float up = 1.0f + 16.0f * FLT_EPSILON;
    for (int s = 0; s < NS; s++) {
        for (int i = 0; i < 3; i++) {
            float acc = 0.0f;
            for (int j = 0; j < 9; j++) {
                acc += std::fabs(X[s][i][j]) * dp[j];
            }
            out[s][i] = acc * up;
        }
    }
}

// The core's PAPER_L2 arithmetic given X (sum of squares in j order, sqrt, times p_r, then the same inflation).
__attribute__((noinline)) void k_rows_l2(float pr)
{
    const float up = 1.0f + 16.0f * FLT_EPSILON;
    for (int s = 0; s < NS; s++) {
        for (int i = 0; i < 3; i++) {
            float acc = 0.0f;
            for (int j = 0; j < 9; j++) {
                acc += X[s][i][j] * X[s][i][j];
            }
            out[s][i] = (std::sqrt(acc) * pr) * up;
        }
    }
}

__attribute__((noinline)) void k_svd_rows(float pr)
{
    for (int s = 0; s < NS; s++) {
        for (int i = 0; i < 3; i++) {
            const Row9 r = Eigen::Map<const Row9>(X[s][i]);
            Eigen::JacobiSVD<Row9> svd(r);
            out[s][i] = svd.singularValues()(0) * pr;
        }
    }
}

__attribute__((noinline)) void k_svd_x()
{
    for (int s = 0; s < NS; s++) {
        const Mat39 m = Eigen::Map<const Mat39>(&X[s][0][0]);
        Eigen::JacobiSVD<Mat39> svd(m);
        for (int i = 0; i < 3; i++) {
            out2[s][i] = svd.singularValues()(i);
        }
    }
}

// The paper's enumeration: every vertex delta_v (delta_j = +-dp_j), max over v of |(X delta_v)_i| per row.
__attribute__((noinline)) void k_vertices(const float *dp)
{
    for (int s = 0; s < NS; s++) {
        float best[3] = {0.0f, 0.0f, 0.0f};
        for (int v = 0; v < 512; v++) {
            for (int i = 0; i < 3; i++) {
                float acc = 0.0f;
                for (int j = 0; j < 9; j++) {
                    const float d = ((v >> j) & 1) ? dp[j] : -dp[j];
                    acc += X[s][i][j] * d;
                }
                const float a = std::fabs(acc);
                if (a > best[i]) {
                    best[i] = a;
                }
            }
        }
        for (int i = 0; i < 3; i++) {
            out[s][i] = best[i];
        }
    }
}

}  // namespace

int main()
{
    thmb_config_default(&cfg_box);
    cfg_box.mode = THMB_BOUND_BOX;
    cfg_l2 = cfg_box;
    cfg_l2.mode = THMB_BOUND_PAPER_L2;
    for (int s = 0; s < NS; s++) {
        for (int i = 0; i < 3; i++) {
            st[s].q[i] = urand(-3.0f, 3.0f);
            st[s].qd[i] = urand(-3.0f, 3.0f);
            st[s].qdd[i] = urand(-10.0f, 10.0f);
        }
        float u[3];
        if (thmb_forcing_bound(&cfg_box, st[s].q, st[s].qd, st[s].qdd, X[s], u) != THMB_OK) {
            std::fprintf(stderr, "bench: thmb_forcing_bound failed at state %d\n", s);
            return 1;
        }
    }
    float pr = 0.0f;
    for (int j = 0; j < 9; j++) {
        pr = std::fmax(pr, cfg_box.dp[j]);
    }
    static float ref_box[NS][3], ref_l2[NS][3], core_box[NS][3], core_l2[NS][3];

    CALLGRIND_START_INSTRUMENTATION;
    CALLGRIND_ZERO_STATS;
    k_core(&cfg_box);
    CALLGRIND_DUMP_STATS_AT("core_box");
    std::memcpy(core_box, out, sizeof out);
    CALLGRIND_ZERO_STATS;
    k_core(&cfg_l2);
    CALLGRIND_DUMP_STATS_AT("core_l2");
    std::memcpy(core_l2, out, sizeof out);
    CALLGRIND_ZERO_STATS;
    k_rows_box(cfg_box.dp);
    CALLGRIND_DUMP_STATS_AT("rows_box");
    std::memcpy(ref_box, out, sizeof out);
    CALLGRIND_ZERO_STATS;
    k_rows_l2(pr);
    CALLGRIND_DUMP_STATS_AT("rows_l2");
    std::memcpy(ref_l2, out, sizeof out);
    CALLGRIND_ZERO_STATS;
    k_svd_rows(pr);
    CALLGRIND_DUMP_STATS_AT("eigen_svd_rows");
    double worst_sv = 0.0;
    for (int s = 0; s < NS; s++) {
        for (int i = 0; i < 3; i++) {
            worst_sv = std::fmax(worst_sv, std::fabs(static_cast<double>(out[s][i]) - ref_l2[s][i]) /
                                               static_cast<double>(ref_l2[s][i]));
        }
    }
    CALLGRIND_ZERO_STATS;
    k_svd_x();
    CALLGRIND_DUMP_STATS_AT("eigen_svd_x");
    CALLGRIND_ZERO_STATS;
    k_vertices(cfg_box.dp);
    CALLGRIND_DUMP_STATS_AT("vertices_512");
    CALLGRIND_STOP_INSTRUMENTATION;

    double worst_vx = 0.0, worst_core_box = 0.0, worst_core_l2 = 0.0, min_ratio = 1e9;
    for (int s = 0; s < NS; s++) {
        for (int i = 0; i < 3; i++) {
            worst_vx = std::fmax(worst_vx, std::fabs(static_cast<double>(ref_box[s][i]) - out[s][i]) /
                                               static_cast<double>(out[s][i]));
            worst_core_box = std::fmax(worst_core_box, std::fabs(static_cast<double>(core_box[s][i]) - ref_box[s][i]));
            worst_core_l2 = std::fmax(worst_core_l2, std::fabs(static_cast<double>(core_l2[s][i]) - ref_l2[s][i]));
            min_ratio = std::fmin(min_ratio, static_cast<double>(ref_l2[s][i]) / static_cast<double>(out[s][i]));
        }
    }
    sink = out2[0][0];
    std::printf("bench: %d states\n", NS);
    std::printf("check: core BOX u == closed-form rows_box bit for bit: %s (max |diff| %.3g)\n",
                worst_core_box == 0.0 ? "yes" : "no", worst_core_box);
    std::printf("check: core PAPER_L2 u == closed-form rows_l2 bit for bit: %s (max |diff| %.3g)\n",
                worst_core_l2 == 0.0 ? "yes" : "no", worst_core_l2);
    std::printf("check: BOX closed form vs 512-vertex maximum: max relative difference %.3g\n", worst_vx);
    std::printf("check: Eigen JacobiSVD sigma of each row vs row 2-norm: max relative difference %.3g\n", worst_sv);
    std::printf("check: PAPER_L2 / BOX (vertex max) over all rows and states: min %.3f\n", min_ratio);
    const bool ok = worst_core_box == 0.0 && worst_core_l2 == 0.0 && worst_vx < 1e-5 && worst_sv < 1e-5;
    return ok ? 0 : 1;
}

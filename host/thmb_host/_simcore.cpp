// _simcore.cpp - the closed-loop inner step of the thmb test bed, in C++ over Pinocchio (host only).
//
// This is NOT part of the monitor (firmware/ is the product). It is a speed path for the Python harness
// (host/thmb_host/plant.py): the same plant (Pinocchio ABA of the model built by thmb_host.puma), the same
// computed-torque controller (Pinocchio RNEA of the estimated model) and the same sensor arithmetic as the
// pure-Python reference path in plant.py / controller.py / sensors.py, but one foreign call per control step
// instead of ~20 Python-level Pinocchio and numpy calls. test/py/test_sim_plant.py checks that both paths
// give the same trajectory.
//
// Model description (built by plant.py from a pinocchio.Model): nj (1..THMBSIM_MAX_NJ = 6) revolute joints in a
// chain, joint i placed in its parent by R_i (row-major 3x3) and p_i, turning about the unit axis a_i of its own
// frame (x, y or z exactly: Pinocchio's RX / RY / RZ joint; any other: RevoluteUnaligned, as Pinocchio's own URDF
// parser builds them); body i with mass m_i, COM lever c_i and rotational inertia Ic_i about the COM (xx, xy, yy,
// xz, yz, zz); armature (reflected motor inertia) per joint; gravity. The plant and the estimate have the same nj.
//
// Vectors are Eigen vectors of dynamic size with a fixed maximum of 6 (stack storage): nothing is allocated per
// step for any joint count.
//
// Step k (sim_step): tau_k = rnea_est(q_c, qd_c, v_k), v_k = qdd_d + Kd (qd_d - qd_c) + Kp (q_d - q_c), held
// constant over [t_k, t_k + dt) (zero-order hold) while the plant x = (q, qd) is integrated by classic RK4 with
// nsub equal sub-steps; x_{k+1} is stored; then the healthy sensor readings of cycle k+1 are written.
//
// All arrays are caller-owned (numpy); nothing is allocated per step. Build: mk/host.mk (target `sim`).
//
// SPDX-License-Identifier: MIT
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace {

constexpr int MAX_NJ = 6;
using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, MAX_NJ, 1>;

struct Sim {
    pinocchio::Model plant, est;
    pinocchio::Data pd, ed;
    const int NJ;               // joints (1..MAX_NJ)
    // configuration
    double dt = 1e-3;
    int nsub = 4;
    double kp[MAX_NJ] = {}, kd[MAX_NJ] = {};
    double fv[MAX_NJ] = {}, fc[MAX_NJ] = {}, fc_vel = 1e-3;
    double enc_res[MAX_NJ] = {};
    int jerk = 1;
    // caller-owned buffers (rows of NJ doubles unless noted)
    long n = 0;                 // number of control steps; x has n+1 rows
    double *x = nullptr;        // (n+1) x 2NJ true state q, qd at t_k
    double *qdd = nullptr;      // n x NJ true acceleration at t_k (start of step, with tau_k)
    double *tau = nullptr;      // n x NJ applied torque
    double *jerk_max = nullptr; // n x NJ max |d qdd/dt| inside the step (exact directional derivative at sub-steps)
    double *v_cmd = nullptr;    // n x NJ commanded acceleration v_k
    const double *des = nullptr;   // n x 3NJ: q_d, qd_d, qdd_d
    const double *noise = nullptr; // (n+1) x NJ tachometer noise
    // the run's monitor input / output record arrays (thmb_input_t / thmb_output_t), for thmbsim_step()
    char *in_base = nullptr;
    long in_size = 0, off_qenc = 0, off_qdt = 0, off_ev = 0, off_tv = 0;
    const char *out_base = nullptr;
    long out_size = 0, off_qv = 0, off_qdv = 0, joint_size = 0;
    // controller memory: last valid sensor values used (hold on invalid samples)
    double q_hold[MAX_NJ] = {}, qd_hold[MAX_NJ] = {};

    Sim(const pinocchio::Model &p, const pinocchio::Model &e, int nj) : plant(p), est(e), pd(p), ed(e), NJ(nj) {}

    Vec friction(const Vec &v) const {
        Vec f(NJ);
        for (int j = 0; j < NJ; ++j) {
            double c = 0.0;
            if (fc[j] != 0.0) {
                c = fc[j] * std::tanh(v[j] / fc_vel);
            }
            f[j] = fv[j] * v[j] + c;
        }
        return f;
    }

    // d qdd/dt along the motion with tau held: the directional derivative of f(q, qd) = aba(q, qd, u - friction)
    // along (qd, qdd), by a forward difference (one extra ABA; relative error ~ eps * |f''| / |f'| + 1e-16 / eps).
    void jerk_at(const Vec &q, const Vec &w, const Vec &a, const Vec &u, double *jm) {
        const double eps = 1e-7;
        Vec jp = (accel(q + eps * w, w + eps * a, u) - a) / eps;
        for (int j = 0; j < NJ; ++j) {
            jm[j] = std::fmax(jm[j], std::fabs(jp[j]));
        }
    }

    Vec accel(const Vec &q, const Vec &v, const Vec &u) {
        Vec t = u - friction(v);
        pinocchio::aba(plant, pd, q, v, t, pinocchio::Convention::LOCAL);
        return pd.ddq;
    }
};

// The joint model of a unit axis: Pinocchio's RX / RY / RZ for the coordinate axes, RevoluteUnaligned otherwise.
pinocchio::JointModel revolute(const double *a) {
    if (a[0] == 1.0 && a[1] == 0.0 && a[2] == 0.0) {
        return pinocchio::JointModelRX();
    }
    if (a[0] == 0.0 && a[1] == 1.0 && a[2] == 0.0) {
        return pinocchio::JointModelRY();
    }
    if (a[0] == 0.0 && a[1] == 0.0 && a[2] == 1.0) {
        return pinocchio::JointModelRZ();
    }
    return pinocchio::JointModelRevoluteUnaligned(a[0], a[1], a[2]);
}

pinocchio::Model build(int nj, const double *place, const double *inert, const double *arm, const double *g,
                       const double *axis) {
    pinocchio::Model m;
    pinocchio::JointIndex parent = 0;
    for (int i = 0; i < nj; ++i) {
        const double *P = place + 12 * i;
        const double *I = inert + 10 * i;
        Eigen::Matrix3d R;
        R << P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8];
        pinocchio::SE3 pl(R, Eigen::Vector3d(P[9], P[10], P[11]));
        pinocchio::JointIndex j =
            m.addJoint(parent, revolute(axis + 3 * i), pl, std::string("joint") + std::to_string(i + 1));
        Eigen::Matrix3d Ic;
        Ic << I[4], I[5], I[7], I[5], I[6], I[8], I[7], I[8], I[9];
        m.appendBodyToJoint(j, pinocchio::Inertia(I[0], Eigen::Vector3d(I[1], I[2], I[3]), Ic),
                            pinocchio::SE3::Identity());
        parent = j;
    }
    for (int i = 0; i < nj; ++i) {
        m.armature[i] = arm[i];
    }
    m.gravity.linear(Eigen::Vector3d(g[0], g[1], g[2]));
    return m;
}

inline float rd_f(const char *base, long stride, int j) {
    float f;
    std::memcpy(&f, base + stride * j, sizeof f);
    return f;
}

} // namespace

extern "C" {

/** The most joints this build handles (6); a simulator serves any count 1..6. */
int thmbsim_max_nj(void) { return MAX_NJ; }

/** Creates a simulator of nj joints from two model descriptions (plant, estimate): place[12*nj], inert[10*nj],
 *  arm[nj], g[3], axis[3*nj]. NULL when nj is out of range or Pinocchio refuses a description. */
void *thmbsim_create(int nj, const double *p_place, const double *p_inert, const double *p_arm, const double *p_g,
                     const double *p_axis, const double *e_place, const double *e_inert, const double *e_arm,
                     const double *e_g, const double *e_axis) {
    if (nj < 1 || nj > MAX_NJ) {
        return nullptr;
    }
    try {
        return new Sim(build(nj, p_place, p_inert, p_arm, p_g, p_axis), build(nj, e_place, e_inert, e_arm, e_g, e_axis),
                       nj);
    } catch (...) {
        return nullptr;
    }
}

void thmbsim_free(void *h) { delete static_cast<Sim *>(h); }

/** cfg: dt, nsub, kp[nj], kd[nj], fv[nj], fc[nj], fc_vel, enc_res[nj], jerk (0/1). */
void thmbsim_config(void *h, double dt, int nsub, const double *kp, const double *kd, const double *fv,
                    const double *fc, double fc_vel, const double *enc_res, int jerk) {
    Sim *s = static_cast<Sim *>(h);
    s->dt = dt;
    s->nsub = nsub;
    for (int j = 0; j < s->NJ; ++j) {
        s->kp[j] = kp[j];
        s->kd[j] = kd[j];
        s->fv[j] = fv[j];
        s->fc[j] = fc[j];
        s->enc_res[j] = enc_res[j];
    }
    s->fc_vel = fc_vel;
    s->jerk = jerk;
}

/** Attaches the caller-owned buffers of one run of n steps (see struct Sim). jerk_max may be NULL. */
void thmbsim_buffers(void *h, long n, double *x, double *qdd, double *tau, double *jerk_max, double *v_cmd,
                     const double *des, const double *noise) {
    Sim *s = static_cast<Sim *>(h);
    s->n = n;
    s->x = x;
    s->qdd = qdd;
    s->tau = tau;
    s->jerk_max = jerk_max;
    s->v_cmd = v_cmd;
    s->des = des;
    s->noise = noise;
    for (int j = 0; j < s->NJ; ++j) {
        s->q_hold[j] = x[j];
        s->qd_hold[j] = x[s->NJ + j];
    }
}

/** Healthy sensor readings of cycle k (0 <= k <= n) from x[k]: q_enc = res*round(q/res) (res 0: exact),
 *  qd_tach = qd + noise[k]. Written as float to q_enc[j*stride], qd_tach[j*stride] (byte strides). */
void thmbsim_sense(void *h, long k, char *q_enc, long q_stride, char *qd_tach, long qd_stride) {
    Sim *s = static_cast<Sim *>(h);
    const int NJ = s->NJ;
    const double *xk = s->x + 2 * NJ * k;
    for (int j = 0; j < NJ; ++j) {
        double q = xk[j];
        if (s->enc_res[j] > 0.0) {
            q = s->enc_res[j] * std::nearbyint(q / s->enc_res[j]);
        }
        float fq = static_cast<float>(q);
        float fv = static_cast<float>(xk[NJ + j] + s->noise[NJ * k + j]);
        std::memcpy(q_enc + q_stride * j, &fq, sizeof fq);
        std::memcpy(qd_tach + qd_stride * j, &fv, sizeof fv);
    }
}

/** One control step k (0 <= k < n): controller from (q_c, qd_c) (float, byte strides; a joint whose ok flag is 0
 *  holds the last valid value; ok pointers may be NULL = all valid), ZOH, RK4 plant to x[k+1].
 *  Returns 0, or 1 if the state became non-finite. */
int thmbsim_control(void *h, long k, const char *q_c, long q_stride, const char *qd_c, long qd_stride,
                    const unsigned char *q_ok, const unsigned char *qd_ok) {
    Sim *s = static_cast<Sim *>(h);
    const int NJ = s->NJ;
    const double *d = s->des + 3 * NJ * k;
    Vec qc(NJ), vc(NJ), v(NJ);
    for (int j = 0; j < NJ; ++j) {
        if (q_ok == nullptr || q_ok[j] != 0U) {
            s->q_hold[j] = static_cast<double>(rd_f(q_c, q_stride, j));
        }
        if (qd_ok == nullptr || qd_ok[j] != 0U) {
            s->qd_hold[j] = static_cast<double>(rd_f(qd_c, qd_stride, j));
        }
        qc[j] = s->q_hold[j];
        vc[j] = s->qd_hold[j];
        v[j] = d[2 * NJ + j] + s->kd[j] * (d[NJ + j] - vc[j]) + s->kp[j] * (d[j] - qc[j]);
    }
    pinocchio::rnea(s->est, s->ed, qc, vc, v);
    Vec u = s->ed.tau;

    const double *xk = s->x + 2 * NJ * k;
    Vec q = Eigen::Map<const Eigen::VectorXd>(xk, NJ), w = Eigen::Map<const Eigen::VectorXd>(xk + NJ, NJ);
    const double hs = s->dt / s->nsub;
    double jm[MAX_NJ] = {};
    for (int i = 0; i < s->nsub; ++i) {
        Vec a1 = s->accel(q, w, u);
        if (i == 0) {
            for (int j = 0; j < NJ; ++j) {
                s->qdd[NJ * k + j] = a1[j];
            }
        }
        if (s->jerk != 0) {
            s->jerk_at(q, w, a1, u, jm);
        }
        Vec q2 = q + 0.5 * hs * w, w2 = w + 0.5 * hs * a1;
        Vec a2 = s->accel(q2, w2, u);
        Vec q3 = q + 0.5 * hs * w2, w3 = w + 0.5 * hs * a2;
        Vec a3 = s->accel(q3, w3, u);
        Vec q4 = q + hs * w3, w4 = w + hs * a3;
        Vec a4 = s->accel(q4, w4, u);
        q = q + (hs / 6.0) * (w + 2.0 * w2 + 2.0 * w3 + w4);
        w = w + (hs / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    }
    if (s->jerk != 0) {
        // the end point of the step, still under tau_k
        Vec a1 = s->accel(q, w, u);
        s->jerk_at(q, w, a1, u, jm);
    }
    double *xn = s->x + 2 * NJ * (k + 1);
    int bad = 0;
    for (int j = 0; j < NJ; ++j) {
        xn[j] = q[j];
        xn[NJ + j] = w[j];
        s->tau[NJ * k + j] = u[j];
        s->v_cmd[NJ * k + j] = v[j];
        if (s->jerk_max != nullptr) {
            s->jerk_max[NJ * k + j] = jm[j];
        }
        if (!std::isfinite(q[j]) || !std::isfinite(w[j])) {
            bad = 1;
        }
    }
    return bad;
}

/** Tells thmbsim_step() where the run's records are: the thmb_input_t array (record size, offsets of q_enc,
 *  qd_tach, enc_valid, tach_valid) and the thmb_output_t array (record size, offset of joint[0].q_valid and
 *  joint[0].qd_valid, size of one joint record). */
void thmbsim_records(void *h, char *in_base, long in_size, long off_qenc, long off_qdt, long off_ev, long off_tv,
                     const char *out_base, long out_size, long off_qv, long off_qdv, long joint_size) {
    Sim *s = static_cast<Sim *>(h);
    s->in_base = in_base;
    s->in_size = in_size;
    s->off_qenc = off_qenc;
    s->off_qdt = off_qdt;
    s->off_ev = off_ev;
    s->off_tv = off_tv;
    s->out_base = out_base;
    s->out_size = out_size;
    s->off_qv = off_qv;
    s->off_qdv = off_qdv;
    s->joint_size = joint_size;
}

/** Healthy readings of cycle k into input record k, valid flags set. */
void thmbsim_sense_rec(void *h, long k) {
    Sim *s = static_cast<Sim *>(h);
    char *r = s->in_base + s->in_size * k;
    thmbsim_sense(h, k, r + s->off_qenc, 4, r + s->off_qdt, 4);
    for (int j = 0; j < s->NJ; ++j) {
        r[s->off_ev + j] = 1;
        r[s->off_tv + j] = 1;
    }
}

/** One whole cycle on the records: control step k from input record k (or, substituted != 0, from the
 *  monitor's validated values in output record k), plant to x[k+1], healthy readings of cycle k+1 into input
 *  record k+1. Returns 0, or 1 if the state became non-finite. */
int thmbsim_step(void *h, long k, int substituted) {
    Sim *s = static_cast<Sim *>(h);
    int bad;
    if (substituted != 0) {
        const char *o = s->out_base + s->out_size * k;
        bad = thmbsim_control(h, k, o + s->off_qv, s->joint_size, o + s->off_qdv, s->joint_size, nullptr, nullptr);
    } else {
        const char *r = s->in_base + s->in_size * k;
        bad = thmbsim_control(h, k, r + s->off_qenc, 4, r + s->off_qdt, 4,
                              reinterpret_cast<const unsigned char *>(r + s->off_ev),
                              reinterpret_cast<const unsigned char *>(r + s->off_tv));
    }
    thmbsim_sense_rec(h, k + 1);
    return bad;
}

/** Replaces the plant's body inertia of joint i (0-based) from here on (a payload grasped or released): inert[10]
 *  as in the model description (mass, COM lever, COM inertia xx xy yy xz yz zz). */
void thmbsim_set_inertia(void *h, int i, const double *inert) {
    Sim *s = static_cast<Sim *>(h);
    Eigen::Matrix3d Ic;
    Ic << inert[4], inert[5], inert[7], inert[5], inert[6], inert[8], inert[7], inert[8], inert[9];
    s->plant.inertias[static_cast<size_t>(i) + 1] =
        pinocchio::Inertia(inert[0], Eigen::Vector3d(inert[1], inert[2], inert[3]), Ic);
}

/** Pinocchio ABA of the plant (for tests): a = aba(q, qd, tau - friction(qd)). */
void thmbsim_aba(void *h, const double *q, const double *qd, const double *tau, double *a) {
    Sim *s = static_cast<Sim *>(h);
    const int NJ = s->NJ;
    Vec Q = Eigen::Map<const Eigen::VectorXd>(q, NJ), V = Eigen::Map<const Eigen::VectorXd>(qd, NJ),
        T = Eigen::Map<const Eigen::VectorXd>(tau, NJ);
    Vec A = s->accel(Q, V, T);
    for (int j = 0; j < NJ; ++j) {
        a[j] = A[j];
    }
}

/** Pinocchio RNEA of the estimated model (for tests). */
void thmbsim_rnea_est(void *h, const double *q, const double *qd, const double *qdd, double *tau) {
    Sim *s = static_cast<Sim *>(h);
    const int NJ = s->NJ;
    Vec Q = Eigen::Map<const Eigen::VectorXd>(q, NJ), V = Eigen::Map<const Eigen::VectorXd>(qd, NJ),
        A = Eigen::Map<const Eigen::VectorXd>(qdd, NJ);
    pinocchio::rnea(s->est, s->ed, Q, V, A);
    for (int j = 0; j < NJ; ++j) {
        tau[j] = s->ed.tau[j];
    }
}

} // extern "C"

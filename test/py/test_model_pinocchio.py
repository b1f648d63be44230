"""The C model (thmb_host.firmware.Model, single precision) against Pinocchio built from the same link table.

(a) 9-parameter arm (XY2, YZ2, YZ3 zeroed): rnea and crba agree with the C model on 1000 random states.
(b) Full arm: the torque the 9-parameter model leaves out (the monitor's tau_margin must cover it).
(c) The stacked regressor has full column rank 9.
(d) Base parameters: the regrouping reproduces the reference values; apply_base_delta is exact.
(e) The "full" and "9p" test vectors of puma560-akb.md section 4, from Pinocchio.

Tolerances: (a) per state, ||tau_c - tau_pin||_inf <= 1e-5 * max(||tau_pin||_inf, 1) and the same for M (max
norm). The inputs are rounded to float32 first, so Pinocchio sees the C model's inputs; the remaining
difference is the C model's float rounding (sums of terms up to ~100 N*m, 2^-24 * 100 = 6e-6 N*m).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from thmb_host import puma
from thmb_host.firmware import Model

RNG_SEED = 20240607
PI = np.pi

# puma560-akb.md section 4 (printed to 5 decimals: compared at 1e-4)
VEC_Q = [[0, 0, 0], [0, PI / 2, -PI / 2], [0.3, -0.8, 1.2]]
VEC_M_FULL = [[[4.0325, -0.03139, -0.05514], [-0.03139, 6.35882, 0.08952], [-0.05514, 0.08952, 0.95195]],
              [[2.66371, 0.55416, -0.05514], [0.55416, 6.06865, -0.05556], [-0.05514, -0.05556, 0.95195]],
              [[3.42562, -0.47132, -0.05079], [-0.47132, 6.62927, 0.22474], [-0.05079, 0.22474, 0.95195]]]
VEC_M_9P = [[[4.0325, -0.02501, -0.05043], [-0.02501, 6.35882, 0.08952], [-0.05043, 0.08952, 0.95195]],
            [[2.66371, 0.55886, -0.05043], [0.55886, 6.06865, -0.05556], [-0.05043, -0.05556, 0.95195]],
            [[3.41853, -0.46582, -0.04645], [-0.46582, 6.62927, 0.22474], [-0.04645, 0.22474, 0.95195]]]
VEC_G = [[0, -31.93979, 0], [0, 1.02416, 0], [0, -24.27094, -1.28359]]
STATES = [([0.1, -0.4, 0.7], [0.5, -0.3, 0.2], [1, 0.5, -0.8]),
          ([0.3, -0.8, 1.2], [-1.0, 0.8, 1.5], [0, 0, 0]),
          ([0.3, -0.8, 1.2], [0, 0, 0], [2, -1, 3])]
TAU_FULL = [[3.70959, -28.1049, -1.74416], [-1.31893, -24.87205, -1.43796], [7.17021, -31.16862, 1.24594]]
TAU_9P = [[3.70248, -28.1001, -1.73967], [-1.32752, -24.87184, -1.43796], [7.16352, -31.15762, 1.25460]]
# section 3.3: AKB86 + Jm G^2, and the dropped products
B_REF = [4.03250, -1.36880, 0.18350, 6.26930, 3.25584, 0.10440, 0.07702, 0.08952, -0.33600]
IA3_REF = 0.86243
DROPPED_REF = {"XY2R": -0.0070992, "YZ2R": 0.0016704, "YZ3": 0.004704}


def crba(model, data, q):
    M = pin.crba(model, data, np.asarray(q, dtype=float))
    return np.triu(M) + np.triu(M, 1).T


def f32(x):
    return np.asarray(x, dtype=np.float32).astype(float)


def random_states(n, seed=RNG_SEED, qd_max=3.0, qdd_max=10.0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield (f32(rng.uniform(-PI, PI, 3)), f32(rng.uniform(-qd_max, qd_max, 3)),
               f32(rng.uniform(-qdd_max, qdd_max, 3)))


@pytest.fixture(scope="module")
def c_model():
    return Model()


@pytest.fixture(scope="module")
def pin9():
    return puma.pinocchio_model(drop_products=True)


@pytest.fixture(scope="module")
def pin_full():
    return puma.pinocchio_model()


# ---- (a) ---------------------------------------------------------------------------------------------------
def test_a_rnea_crba_agree_with_c_model(c_model, pin9):
    model, data = pin9
    worst_tau = worst_M = worst_N = worst_Y = 0.0
    n = 0
    for q, qd, qdd in random_states(1000):
        tau_p = pin.rnea(model, data, q, qd, qdd)
        M_p = crba(model, data, q)
        N_p = pin.rnea(model, data, q, qd, np.zeros(3))
        tau_c = c_model.torque(q, qd, qdd).astype(float)
        M_c = c_model.inertia(q).astype(float)
        N_c = c_model.bias(q, qd).astype(float)
        Y = c_model.regressor(q, qd, qdd).astype(float)
        tau_y = Y @ c_model.p.astype(float) + np.array([0.0, 0.0, c_model.ia3 * qdd[2]])
        s_tau = max(np.abs(tau_p).max(), 1.0)
        worst_tau = max(worst_tau, np.abs(tau_c - tau_p).max() / s_tau)
        worst_Y = max(worst_Y, np.abs(tau_y - tau_p).max() / s_tau)
        worst_N = max(worst_N, np.abs(N_c - N_p).max() / max(np.abs(N_p).max(), 1.0))
        worst_M = max(worst_M, np.abs(M_c - M_p).max() / max(np.abs(M_p).max(), 1.0))
        n += 1
    print(f"\n(a) {n} states, q in [-pi, pi], qd in [-3, 3], qdd in [-10, 10]; worst relative difference "
          f"(to max(|.|, 1)): rnea/torque {worst_tau:.2e}, rnea/Y p + tau0 {worst_Y:.2e}, "
          f"rnea(qdd=0)/bias {worst_N:.2e}, crba/inertia {worst_M:.2e}")
    assert worst_tau <= 1e-5
    assert worst_Y <= 1e-5
    assert worst_N <= 1e-5
    assert worst_M <= 1e-5


def test_a_parameters_shift_like_the_regressor(c_model):
    """Pinocchio with base-parameter errors delta equals the C model with p = P_AKB + delta."""
    rng = np.random.default_rng(RNG_SEED + 1)
    worst = 0.0
    for k in range(20):
        delta = rng.uniform(-0.003, 0.003, 9) * (1 + 30 * (k % 2))   # paper's box and a 30x larger one
        model, data = puma.pinocchio_model(delta=delta, drop_products=True)
        m = Model(p=puma.P_AKB + delta)
        for q, qd, qdd in random_states(20, seed=RNG_SEED + 100 + k):
            tau_p = pin.rnea(model, data, q, qd, qdd)
            worst = max(worst, np.abs(m.torque(q, qd, qdd) - tau_p).max() / max(np.abs(tau_p).max(), 1.0))
    print(f"\n(a) with base-parameter errors: worst relative torque difference {worst:.2e}")
    assert worst <= 1e-5


# ---- (b) ---------------------------------------------------------------------------------------------------
def dropped_effect_coefficients(pin_full, pin9, step_deg=6.0):
    """a_i = max_q sum_j |dM_ij(q)| [N*m per rad/s^2] and b_i = max_q max_{|qd|_inf <= 1} |dn_i(q, qd)|
    [N*m per (rad/s)^2], dM, dn the inertia and velocity terms of tau_full - tau_9p (gravity is unchanged).
    Then |tau_full - tau_9p|_i <= a_i max|qdd| + b_i max|qd|^2. Neither depends on q1: the maxima are taken
    on a step_deg grid of (q2, q3) over [-pi, pi]^2 (so they may miss the true maximum by O(step^2), < 0.5 %)."""
    (mf, df), (md, dd) = pin_full, pin9
    grid = np.deg2rad(np.arange(-180.0, 180.0 + 1e-9, step_deg))
    # boundary of the unit cube (a homogeneous quadratic peaks there): 3 faces x 2 signs x 21 x 21 points
    g = np.linspace(-1, 1, 21)
    A, B = np.meshgrid(g, g)
    pts = []
    for face in range(3):
        for s in (-1.0, 1.0):
            P = np.zeros((A.size, 3))
            others = [i for i in range(3) if i != face]
            P[:, face] = s
            P[:, others[0]] = A.ravel()
            P[:, others[1]] = B.ravel()
            pts.append(P)
    pts = np.vstack(pts)
    a = np.zeros(3)
    b = np.zeros(3)
    for q2, q3 in ((a2, a3) for a2 in grid for a3 in grid):
        q = np.array([0.0, q2, q3])
        dM = crba(mf, df, q) - crba(md, dd, q)
        a = np.maximum(a, np.abs(dM).sum(axis=1))
        # dn(q, qd) = qd^T C_i qd: C_i from 6 evaluations
        z = np.zeros(3)
        def dn(v):
            return (pin.rnea(mf, df, q, v, z) - pin.computeGeneralizedGravity(mf, df, q)) - \
                   (pin.rnea(md, dd, q, v, z) - pin.computeGeneralizedGravity(md, dd, q))
        E = np.eye(3)
        C = np.zeros((3, 3, 3))
        for i in range(3):
            C[:, i, i] = dn(E[i])
        for i in range(3):
            for j in range(i + 1, 3):
                C[:, i, j] = C[:, j, i] = 0.5 * (dn(E[i] + E[j]) - C[:, i, i] - C[:, j, j])
        vals = np.einsum("ni,kij,nj->nk", pts, C, pts)
        b = np.maximum(b, np.abs(vals).max(axis=0))
    return a, b


def trajectory_effect(pin_full, pin9) -> str:
    """max_t |tau_full - tau_9p| per joint along the named trajectories of the test bed, if it is importable."""
    (mf, df), (md, dd) = pin_full, pin9
    try:
        from thmb_host.trajectory import NAMED
        out = []
        t = np.arange(0.0, 20.0, 0.005)
        for name, tr in NAMED.items():
            q, qd, qdd = (np.asarray(x, dtype=float) for x in tr.sample(t))
            if q.shape[0] == 3 and q.shape[-1] != 3:
                q, qd, qdd = q.T, qd.T, qdd.T
            w = np.zeros(3)
            for k in range(len(t)):
                w = np.maximum(w, np.abs(pin.rnea(mf, df, q[k], qd[k], qdd[k]) - pin.rnea(md, dd, q[k], qd[k], qdd[k])))
            out.append(f"{name} {np.array2string(w, precision=4)} N*m")
        return "; ".join(out)
    except Exception as e:  # the test bed is another area's module: report, never fail on it
        return f"not available ({type(e).__name__}: {e})"


def test_b_dropped_products_effect(pin_full, pin9):
    (mf, df), (md, dd) = pin_full, pin9
    # at the section 4 states (where the reference quotes ~0.011 N*m)
    d4 = max(np.abs(pin.rnea(mf, df, *map(np.array, s)) - pin.rnea(md, dd, *map(np.array, s))).max()
             for s in STATES)
    # over the joint ranges, q in [-pi, pi]^3, for rate boxes |qd_i| <= v, |qdd_i| <= w
    a, b = dropped_effect_coefficients(pin_full, pin9)
    lines = [f"(b) dropped XY2 YZ2 YZ3: max |tau_full - tau_9p| at the section 4 states S1-S3 = {d4:.4f} N*m",
             f"    coefficients over q in [-pi, pi]^3: a = {np.array2string(a, precision=4)} N*m/(rad/s^2), "
             f"b = {np.array2string(b, precision=4)} N*m/(rad/s)^2"]
    boxes = [(0.5, 1.0), (1.5, 3.75), (3.0, 10.0)]
    found = {}
    for v, w in boxes:
        worst = np.zeros(3)
        for q, qd, qdd in random_states(3000, seed=RNG_SEED + 3, qd_max=v, qdd_max=w):
            worst = np.maximum(worst, np.abs(pin.rnea(mf, df, q, qd, qdd) - pin.rnea(md, dd, q, qd, qdd)))
        bound = a * w + b * v * v
        found[(v, w)] = worst.max()
        lines.append(f"    |qd| <= {v}, |qdd| <= {w}: largest found (3000 random states) "
                     f"{np.array2string(worst, precision=4)} N*m, bound a*{w} + b*{v}^2 = "
                     f"{np.array2string(bound, precision=4)} N*m")
        assert np.all(worst <= bound * 1.005)   # 0.5 %: grid slack of a, b
    lines.append("    along the test bed's trajectories (thmb_host.trajectory, 20 s at 200 Hz; printed, not asserted): "
                 + trajectory_effect(pin_full, pin9))
    print("\n" + "\n".join(lines))
    assert 0.005 < d4 < 0.02
    # the slow box (|qd| <= 0.5 rad/s, |qdd| <= 1 rad/s^2) stays in the same range as the section 4 states
    assert 0.005 < found[(0.5, 1.0)] < 0.02


# ---- (c) ---------------------------------------------------------------------------------------------------
def test_c_stacked_regressor_full_rank(c_model):
    Ys = np.vstack([c_model.regressor(q, qd, qdd).astype(float) for q, qd, qdd in random_states(300)])
    s = np.linalg.svd(Ys, compute_uv=False)
    rank = int(np.linalg.matrix_rank(Ys))
    print(f"\n(c) stacked regressor {Ys.shape}: rank {rank}, singular values {s[0]:.3g} .. {s[-1]:.3g} "
          f"(condition {s[0] / s[-1]:.3g})")
    assert rank == 9
    assert s[-1] > 1e-3 * s[0]


# ---- (d) ---------------------------------------------------------------------------------------------------
def test_d_base_parameters(c_model):
    b = puma.base_params(puma.origin_params())
    np.testing.assert_allclose(b, B_REF, atol=1e-5, rtol=0)
    np.testing.assert_array_equal(b, puma.P_AKB)
    assert abs(puma.IA3 - IA3_REF) < 1e-5
    names, vals = c_model.params()
    assert tuple(names) == puma.PARAM_NAMES
    np.testing.assert_array_equal(vals, puma.P_AKB.astype(np.float32))
    assert c_model.ia3 == np.float32(puma.IA3)
    full = puma.regroup(puma.origin_params())
    for k, v in DROPPED_REF.items():
        assert abs(full[k] - v) < 1e-9
    assert full["XY3"] == full["XZ3"] == full["MX3"] == 0.0
    dropped = puma.regroup(puma.origin_params(drop_products=True))
    assert dropped["XY2R"] == dropped["YZ2R"] == dropped["YZ3"] == 0.0


def test_d_apply_base_delta_exact():
    rng = np.random.default_rng(RNG_SEED + 4)
    worst = 0.0
    for _ in range(100):
        delta = rng.uniform(-1, 1, 9) * rng.choice([1e-3, 1e-1, 1.0])
        for drop in (False, True):
            o = puma.origin_params(delta=delta, drop_products=drop)
            worst = max(worst, np.abs(puma.base_params(o) - (puma.P_AKB + delta)).max())
            assert o["M2"] == puma.origin_params()["M2"] and o["M3"] == puma.origin_params()["M3"]
    print(f"\n(d) base_params(origin_params(delta)) - (P_AKB + delta): worst {worst:.1e} (rounding only)")
    assert worst <= 1e-14 * 8
    with pytest.raises(ValueError):
        puma.apply_base_delta(np.zeros(8))


# ---- (e) ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("drop", [False, True], ids=["full", "9p"])
def test_e_section4_vectors(drop, pin_full, pin9):
    model, data = pin9 if drop else pin_full
    Mref = VEC_M_9P if drop else VEC_M_FULL
    Tref = TAU_9P if drop else TAU_FULL
    for q, M, g in zip(VEC_Q, Mref, VEC_G):
        np.testing.assert_allclose(crba(model, data, q), M, atol=1e-4, rtol=0)
        np.testing.assert_allclose(pin.computeGeneralizedGravity(model, data, np.array(q, float)), g,
                                   atol=1e-4, rtol=0)
    for (q, qd, qdd), tau in zip(STATES, Tref):
        np.testing.assert_allclose(pin.rnea(model, data, *map(np.array, (q, qd, qdd))), tau, atol=1e-4, rtol=0)

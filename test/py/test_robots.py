"""The generated robot models (robots/<name>/gen, tools/gen_robot.py) against Pinocchio on the same URDF / DH data.

For every shipped robot, its generated C (thmb_robot_gen.c compiled alone with test/py/robot_shim.c):
  (a) 1,000 random states: tau = Y p_nom + tau0 vs pin.rnea, M vs pin.crba, N vs pin.rnea(q, qd, 0), and
      Y_base B vs pin.computeJointTorqueRegressor (+ armature columns), all <= 1e-5 of max(|.|, 1);
      Y_base p_base + tau0 = Y_full p_full;
  (b) the stacked base regressor has full column rank;
  (c) the sensitivity tables bound the true values: sup bounds at random states, Lipschitz bounds at random
      pairs, for p_nom (known terms included) and for every unit base parameter;
  (d) the degree: M and g of p_nom from Pinocchio on the 5^NTRIG grid, DFT, reconstructed at random states.
The figures are printed (pytest -s shows them; `make test-robots` runs this file so).
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from robot_oracle import GenModel, PinArm, _rel, model_errors, payload_phi, random_states
from thmb_host.robot import load_robot, shipped_robots

ROBOTS = shipped_robots()
_CACHE: dict = {}


def arm(name, tmp_path_factory):
    if name not in _CACHE:
        r = load_robot(name)
        gen = r.generated()
        _CACHE[name] = (r, gen, GenModel(r.gen_dir(), tmp_path_factory.mktemp(f"robot-{name}")), PinArm(r, gen))
    return _CACHE[name]


states = random_states
rel = _rel


@pytest.mark.parametrize("name", ROBOTS)
def test_model_vs_pinocchio(name, tmp_path_factory):
    r, gen, cm, pa = arm(name, tmp_path_factory)
    assert (cm.nj, cm.np) == (r.nj, gen["np"])
    err = model_errors(gen, cm, pa, n=1000)
    print(f"\n{name}: 1000 states, worst relative error (of max(|.|, 1)): " +
          ", ".join(f"{k} {v:.2e}" for k, v in err.items()))
    for k, v in err.items():
        assert v <= 1e-5, f"{name}: {k} differs from Pinocchio by {v:.3g}"


@pytest.mark.parametrize("name", ROBOTS)
def test_inertia_rounding_within_eps_padding(name, tmp_path_factory):
    """docs/method.md section 4.5: eps is padded by 1e-5 for the rounding of M_f and M_f^-1. M_f's part, the largest
    row sum of |M_f^-1| |M_f(float) - M(Pinocchio, double)|, must leave room for the inversion's (asserted <= 5e-6 by
    test_robot.c): at most 5e-6 at 1,000 random states."""
    r, gen, cm, pa = arm(name, tmp_path_factory)
    rng = np.random.default_rng(20261224)
    q, qd, qdd = states(rng, r.nj, 1000)
    _, Mf, _, _, _ = cm.eval(q, 0 * qd, 0 * qdd, np.array(gen["p_nom"], float))
    worst = 0.0
    for i in range(q.shape[0]):
        Mi = np.linalg.inv(Mf[i].astype(np.float32)).astype(float)
        worst = max(worst, float((np.abs(Mi) @ np.abs(Mf[i] - pa.crba(q[i]))).sum(axis=1).max()))
    print(f"\n{name}: largest row sum of |M_f^-1| |M_f - M| over 1000 states {worst:.2e} (at most 5e-6)")
    assert worst <= 5e-6


@pytest.mark.parametrize("name", [n for n in ROBOTS if n != "puma560"])
def test_plant_payload_is_the_monitors_payload_map(name, tmp_path_factory):
    """The harness's payload (a point mass on the last monitored link, thmb_host.arm.Arm.models) is what the monitor's
    generated payload map says: rnea(plant + m at r) - rnea(plant) = m Y_base(q, qd, qdd) B_pay phi(r) over 300 random
    states, with the generated C regressor and map (the PUMA-3's, with its out-of-span columns: test_uncertainty)."""
    import ctypes as C

    import pinocchio as pin
    from thmb_host.arm import arm as test_bed

    r, gen, cm, _ = arm(name, tmp_path_factory)
    npar = gen["np"]
    pmap = np.array(list((C.c_float * (npar * 10)).in_dll(cm.lib, "thmb_model_gen_payload_map")),
                    dtype=np.float32).astype(float).reshape(npar, 10)
    m, point = 2.0, np.array([0.03, -0.02, 0.05])
    b = pmap @ payload_phi(point)
    a = test_bed(name)
    plant0, _ = a.models()
    plant1, _ = a.models(payload=(m, point))
    d0, d1 = plant0.createData(), plant1.createData()
    q, qd, qdd = states(np.random.default_rng(11), r.nj, 300)
    Y = cm.eval(q, qd, qdd, np.zeros(npar))[0]
    worst = mag = 0.0
    for k in range(q.shape[0]):
        dt = pin.rnea(plant1, d1, q[k], qd[k], qdd[k]) - pin.rnea(plant0, d0, q[k], qd[k], qdd[k])
        worst = max(worst, float(np.max(np.abs(dt - m * (Y[k] @ b)))))
        mag = max(mag, float(np.max(np.abs(dt))))
    print(f"\n{name}: 2 kg at {point.tolist()} on the last link: payload torque up to {mag:.3g} N m, "
          f"map vs Pinocchio {worst:.2e} N m")
    assert mag > 1.0 and worst <= 1e-5 * mag


@pytest.mark.parametrize("name", [n for n in ROBOTS if n != "puma560"])
def test_eps_bound_holds_and_how_tight(name, tmp_path_factory):
    """The core's true-M factor eps (docs/method.md section 4.5: e_i = sum_l |M^-1_il| sum_k A_lk with A the generated
    thmb_model_gen_inertia_dabs) against the exact maximum over the robot's default box of the rows of
    |M^-1 (M(p + delta) - M(p))| (convex in delta: the max over the 2^NJ sign patterns s of sum_j w_j |s . X_j row|,
    X_j = M^-1 dM/dp_j), and the state-dependent entrywise bound sum_j w_j |dM/dp_j(q)| between them, at 1,000 random
    states: the C bound is never below the exact value. Also printed: the core's rows in the max norm weighted by
    s = e, max_i (G e)_i / e_i (the weighted rows a step takes where the plain ones reach THMB_EPS_MAX). (The PUMA-3's
    oracle, against the 512 vertices: test_monitor.c test_eps_oracle.) The printed figures are docs/robots.md section
    7's."""
    import ctypes as C
    import itertools

    r, gen, cm, _ = arm(name, tmp_path_factory)
    nj, npar = r.nj, gen["np"]
    p = np.asarray(gen["p_nom"], dtype=float)
    unc = gen["uncertainty"]
    w = np.maximum(np.asarray(unc.get("dp", np.zeros(npar)), dtype=float),
                   np.asarray(unc.get("dp_rel", np.zeros(npar)), dtype=float) * np.abs(p))
    w = w.astype(np.float32).astype(float)
    q, _, _ = states(np.random.default_rng(23), nj, 1000)
    z = np.zeros_like(q)
    _, M, _, _, T = cm.eval(q, z, z, p)
    Mz = cm.eval(q, z, z, np.zeros(npar))[1]
    dM = np.array([cm.eval(q, z, z, np.eye(npar)[j])[1] - Mz for j in range(npar)])  # (np, n, nj, nj)
    fp = C.POINTER(C.c_float)
    cm.lib.thmb_model_gen_inertia_dabs.argtypes = [fp, fp, fp]
    cm.lib.thmb_model_gen_inertia_dabs.restype = None
    wf = np.ascontiguousarray(w, dtype=np.float32)
    signs = np.array(list(itertools.product([-1.0, 1.0], repeat=nj)))
    worst = {"exact": 0.0, "state": 0.0, "core": 0.0, "weighted": 0.0}
    ratio = 0.0
    for k in range(q.shape[0]):
        Minv = np.linalg.inv(M[k])
        t = np.ascontiguousarray(T[k], dtype=np.float32)
        A = np.zeros((nj, nj), dtype=np.float32)
        cm.lib.thmb_model_gen_inertia_dabs(t.ctypes.data_as(fp), wf.ctypes.data_as(fp), A.ctypes.data_as(fp))
        G = np.abs(Minv) @ A.astype(float)
        core = G.sum(1)
        weighted = (G @ core) / core  # the core's rows in the max norm weighted by s = e (eps_weighted(), section 4.5)
        state = np.abs(Minv) @ np.einsum("j,jlk->lk", w, np.abs(dM[:, k])).sum(1)
        X = np.einsum("il,jlk->jik", Minv, dM[:, k])
        exact = np.max(np.einsum("j,sji->si", w, np.abs(np.einsum("sk,jik->sji", signs, X))), axis=0)
        assert np.all(core >= exact * (1.0 - 1e-5)), (k, core, exact)
        assert np.all(weighted <= core.max() * (1.0 + 1e-9))
        for key, v in (("exact", exact), ("state", state), ("core", core), ("weighted", weighted)):
            worst[key] = max(worst[key], float(v.max()))
        ratio = max(ratio, float(core.max() / exact.max()))
    print(f"\n{name}, its default box, 1000 states: largest eps exact {worst['exact']:.3f}, state-dependent entrywise "
          f"{worst['state']:.3f}, the core's bound {worst['core']:.3f} (at most {ratio:.2f} x the exact value), "
          f"the core's rows weighted by themselves {worst['weighted']:.3f}")
    assert worst["exact"] <= worst["state"] <= worst["core"] * (1.0 + 1e-5)


@pytest.mark.parametrize("name", ROBOTS)
def test_base_regressor_full_rank(name, tmp_path_factory):
    r, gen, cm, _ = arm(name, tmp_path_factory)
    rng = np.random.default_rng(7)
    q, qd, qdd = states(rng, r.nj, 400)
    Y = cm.eval(q, qd, qdd, gen["p_nom_f32"])[0].reshape(-1, gen["np"])
    sv = np.linalg.svd(Y / np.maximum(np.linalg.norm(Y, axis=0), 1e-300), compute_uv=False)
    print(f"\n{name}: stacked {Y.shape[0]}x{Y.shape[1]} base regressor, column-normalised singular values "
          f"{sv[0]:.3g} .. {sv[-1]:.3g}")
    assert np.linalg.matrix_rank(Y) == gen["np"]
    assert sv[-1] > 1e-4 * sv[0]


def _tables(gen, j):
    return gen["bounds_nom"] if j < 0 else gen["bounds_unit"][j]


@pytest.mark.parametrize("name", ROBOTS)
def test_bound_tables_hold(name, tmp_path_factory):
    """sup |M_lk| <= sm, |M_ll - cm| <= hm, sum |G_l,jk| <= sgam at random states; |f(a) - f(b)| <= d ||a - b||_inf
    for M (dm), g (dg) and the sum over the Coriolis coefficients (dgam) at random pairs; with the per-angle tables
    (dmq), sum_k |M_lk(a) - M_lk(b)| <= sum_m dmq_m,l |a_m - b_m| at the same pairs."""
    r, gen, _, pa = arm(name, tmp_path_factory)
    nj, npb = r.nj, gen["np"]
    W = np.column_stack([gen["p_nom_f32"], np.eye(npb)])        # column 0: p_nom (known terms added), then e_j
    rng = np.random.default_rng(31)
    nstate, npair = 300, 200

    def values(q):
        g, gK, M, MK, G, GK = pa.blocks(q)
        vg, vM, vG = g @ W, M @ W, G @ W
        vg[:, 0] += gK
        vM[:, :, 0] += MK
        vG[:, :, 0] += GK
        return vM, vg, vG

    worst = {"sm": 0.0, "hm": 0.0, "sgam": 0.0, "dm": 0.0, "dg": 0.0, "dgam": 0.0}
    tabs = [_tables(gen, j - 1) for j in range(npb + 1)]
    sm = np.array([t["sm"] for t in tabs])          # (nw, nj, nj)
    cmv = np.array([t["cm"] for t in tabs])
    hm = np.array([t["hm"] for t in tabs])
    sg = np.array([t["sgam"] for t in tabs])
    dm = np.array([t["dm"] for t in tabs])
    dg = np.array([t["dg"] for t in tabs])
    dga = np.array([t["dgam"] for t in tabs])
    qdep = gen["qdep"]
    dmq = np.array([t["dmq"] for t in tabs]) if "dmq" in tabs[0] else None     # (nw, ntrig, nj)
    if dmq is not None:
        worst["dmq"] = 0.0
    def ratio(v, b, tol):
        """Largest value / bound where the bound is above the oracle's rounding (a figure of tightness)."""
        m = b > 1e3 * tol
        return float(np.max(v[m] / b[m])) if np.any(m) else 0.0

    # Pinocchio's own double rounding (a structurally zero entry comes out as 1e-16): 1e-12 of the largest entry
    # of that parameter vector's tables
    scale = np.array([max(np.max(sm[w]), np.max(sg[w]), np.max(dg[w]), np.max(dm[w]), np.max(dga[w]))
                      for w in range(npb + 1)])
    atol = 1e-12 * scale
    sm_t, hm_t, sg_t = sm + atol[:, None, None], hm + atol[:, None], sg + atol[:, None]
    dm_t, dg_t, dga_t = dm + atol[:, None, None], dg + atol[:, None], dga + atol[:, None]
    for _ in range(nstate):
        q = rng.uniform(-np.pi, np.pi, nj)
        vM, _, vG = values(q)
        aM = np.abs(np.moveaxis(vM, 2, 0))          # (nw, nj, nj)
        assert np.all(aM <= sm_t), f"{name}: |M_lk| above sm"
        worst["sm"] = max(worst["sm"], ratio(aM, sm, atol[:, None, None]))
        dev = np.abs(np.diagonal(np.moveaxis(vM, 2, 0), axis1=1, axis2=2) - cmv)
        assert np.all(dev <= hm_t), f"{name}: |M_ll - cm| above hm"
        worst["hm"] = max(worst["hm"], ratio(dev, hm, atol[:, None]))
        sG = np.abs(np.moveaxis(vG, 2, 0)).sum(axis=2)
        assert np.all(sG <= sg_t), f"{name}: sum |G| above sgam"
        worst["sgam"] = max(worst["sgam"], ratio(sG, sg, atol[:, None]))
    for _ in range(npair):
        qa = rng.uniform(-np.pi, np.pi, nj)
        qb = qa + rng.uniform(-0.5, 0.5, nj)
        step = float(np.max(np.abs(qa - qb)))
        Ma, ga, Ga = values(qa)
        Mb, gb, Gb = values(qb)
        lM = np.abs(np.moveaxis(Ma - Mb, 2, 0)) / step
        lg = np.abs((ga - gb).T) / step
        lG = np.abs(np.moveaxis(Ga - Gb, 2, 0)).sum(axis=2) / step
        assert np.all(lM <= dm_t) and np.all(lg <= dg_t) and np.all(lG <= dga_t), f"{name}: a Lipschitz bound fails"
        worst["dm"] = max(worst["dm"], ratio(lM, dm, atol[:, None, None]))
        worst["dg"] = max(worst["dg"], ratio(lg, dg, atol[:, None]))
        worst["dgam"] = max(worst["dgam"], ratio(lG, dga, atol[:, None]))
        if dmq is not None:
            # row sums of |M(a) - M(b)| against the per-angle bound sum_m dmq_m,l |a_m - b_m| (the step's motion)
            rs = np.abs(np.moveaxis(Ma - Mb, 2, 0)).sum(axis=2)                      # (nw, nj)
            bq = np.einsum("wml,m->wl", dmq, np.abs(qa - qb)[qdep])
            assert np.all(rs <= bq + nj * atol[:, None]), f"{name}: a per-angle row bound (dmq) fails"
            worst["dmq"] = max(worst["dmq"], ratio(rs, bq, atol[:, None]))
    print(f"\n{name}: tables of p_nom and {npb} unit parameters hold at {nstate} states / {npair} pairs; "
          "largest value / bound: " + ", ".join(f"{k} {v:.3f}" for k, v in worst.items()))


@pytest.mark.parametrize("name", ROBOTS)
def test_degree_two_per_angle(name, tmp_path_factory):
    """M and g of p_nom (Pinocchio) are trigonometric polynomials of degree <= 2 in each dependent angle: their
    exact DFT on the 5^NTRIG grid reproduces them at random states."""
    r, gen, _, pa = arm(name, tmp_path_factory)
    nj, qdep = r.nj, gen["qdep"]
    nt = len(qdep)
    w = gen["p_nom_f32"]

    def fvec(q):
        g, gK, M, MK, _, _ = pa.blocks(q)
        return np.concatenate([(M @ w + MK)[np.triu_indices(nj)], g @ w + gK])

    grid = [2 * math.pi * a / 5 for a in range(5)]
    smp = []
    for pt in itertools.product(range(5), repeat=nt):
        q = np.zeros(nj)
        q[qdep] = [grid[a] for a in pt]
        smp.append(fvec(q))
    smp = np.array(smp).T.reshape(-1, *([5] * nt))
    coef = np.fft.fftn(smp, axes=tuple(range(1, nt + 1))) / 5 ** nt
    freq = np.array([0, 1, 2, -2, -1])
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(8):
        q = rng.uniform(-np.pi, np.pi, nj)
        acc = coef
        for m in range(nt):
            acc = np.tensordot(acc, np.exp(1j * freq * q[qdep[m]]), axes=([1], [0]))
        ref = fvec(q)
        worst = max(worst, rel(acc.real, ref))
    print(f"\n{name}: degree <= 2 per angle over q{[j + 1 for j in qdep]}: reconstruction error {worst:.1e}")
    assert worst < 1e-9

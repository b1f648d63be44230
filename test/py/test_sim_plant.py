"""The simulated plant and controller: Pinocchio back ends agree, tracking matches the computed-torque error
dynamics (exactly, up to the ZOH remainder), parameter error enters as X*delta, RK4 converged, jerk measured."""
import numpy as np
import pinocchio as pin
import pytest

from thmb_host import plant as pl
from thmb_host import puma
from thmb_host import trajectory as tr
from thmb_host.transport import INPUT_DTYPE

NJ = 3
needs_cpp = pytest.mark.skipif(pl.simlib() is None, reason=f"C++ plant not built ({pl.simlib_path()}): make sim")


def run(traj, n, dt=1e-3, delta=None, drop=True, kp=400.0, kd=40.0, enc_res=0.0, noise=0.0, nsub=4,
        backend=None, jerk=True, est=None):
    P, _ = puma.pinocchio_model(delta=delta, drop_products=drop)
    E, _ = puma.pinocchio_model(drop_products=True) if est is None else (est, None)
    S = pl.Simulator(P, E, dt=dt, kp=kp, kd=kd, nsub=nsub, enc_res=enc_res, backend=backend, jerk=jerk)
    t = np.arange(n) * dt
    q, qd, qdd = traj.sample(t)
    des = np.hstack([q, qd, qdd])
    in_raw = np.zeros(n + 1, dtype=INPUT_DTYPE)
    nz = np.random.default_rng(3).uniform(-1, 1, (n + 1, NJ)) * noise
    S.attach(n, np.concatenate([q[0], qd[0]]), des, nz, in_raw)
    S.sense(0)
    for k in range(n):
        assert S.control(k)
        S.sense(k + 1)
    return S, des, in_raw


def exact_run(traj, n, dt=1e-3, **kw):
    """Ideal sensors in double precision: the controller sees the true state (no float32 rounding)."""
    P, _ = puma.pinocchio_model(delta=kw.get("delta"), drop_products=True)
    E, _ = puma.pinocchio_model(drop_products=True)
    plant = pl.PythonPlant(P)
    ed = E.createData()
    kp, kd = kw.get("kp", 400.0), kw.get("kd", 40.0)
    t = np.arange(n + 1) * dt
    q_d, qd_d, qdd_d = traj.sample(t)
    x = np.zeros((n + 1, 2 * NJ))
    x[0] = np.concatenate([q_d[0], qd_d[0]])
    v_all = np.zeros((n, NJ))
    jm = np.zeros((n, NJ))
    for k in range(n):
        q, qd = x[k, :NJ], x[k, NJ:]
        v = qdd_d[k] + kd * (qd_d[k] - qd) + kp * (q_d[k] - q)
        tau = pin.rnea(E, ed, q, qd, v).copy()
        qn, qdn, _, j = plant.step(q.copy(), qd.copy(), tau, dt, kw.get("nsub", 4), True)
        x[k + 1, :NJ], x[k + 1, NJ:] = qn, qdn
        v_all[k] = v
        jm[k] = j
    return x, q_d, qd_d, v_all, jm


def zoh_matrices(kp, kd, dt):
    A = np.array([[1 - kp * dt * dt / 2, dt - kd * dt * dt / 2], [-kp * dt, 1 - kd * dt]])
    B = np.array([dt * dt / 2, dt])
    return A, B


@needs_cpp
def test_cpp_and_python_back_ends_agree():
    traj = tr.PAPER_SINE
    a, _, ia = run(traj, 300, delta=np.full(9, 0.003), drop=False, enc_res=1e-4, noise=5e-4, backend="cpp")
    b, _, ib = run(traj, 300, delta=np.full(9, 0.003), drop=False, enc_res=1e-4, noise=5e-4, backend="python")
    assert np.abs(a.x - b.x).max() < 1e-12
    assert np.abs(a.tau - b.tau).max() < 1e-9
    assert np.array_equal(ia["q_enc"], ib["q_enc"]) and np.array_equal(ia["qd_tach"], ib["qd_tach"])
    assert np.abs(a.jerk - b.jerk).max() < 1e-4 * max(1.0, np.abs(b.jerk).max())


def test_cpp_plant_is_the_pinocchio_model():
    if pl.simlib() is None:
        pytest.skip("C++ plant not built")
    P, _ = puma.pinocchio_model(delta=np.linspace(-0.003, 0.003, 9))
    E, _ = puma.pinocchio_model(drop_products=True)
    S = pl.Simulator(P, E, dt=1e-3, kp=400, kd=40, backend="cpp")
    rng = np.random.default_rng(0)
    L = pl.simlib()
    pd, edd = P.createData(), E.createData()
    for _ in range(50):
        q, qd, u = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3), rng.uniform(-30, 30, 3)
        a = np.zeros(3)
        L.thmbsim_aba(S._h, q.ctypes.data, qd.ctypes.data, u.ctypes.data, a.ctypes.data)
        assert np.allclose(a, pin.aba(P, pd, q, qd, u), rtol=0, atol=1e-12)
        L.thmbsim_rnea_est(S._h, q.ctypes.data, qd.ctypes.data, u.ctypes.data, a.ctypes.data)
        assert np.allclose(a, pin.rnea(E, edd, q, qd, u), rtol=0, atol=1e-12)


def test_hold_with_exact_model_stays_at_numerical_noise():
    """Actual = estimated parameters, ideal sensors, holding still: gravity is compensated exactly."""
    x, q_d, qd_d, _, _ = exact_run(tr.Hold([0.2, 0.3, -0.5]), 1000)
    assert np.abs(x[:, :NJ] - q_d).max() < 1e-12
    assert np.abs(x[:, NJ:]).max() < 1e-11


def test_tracking_with_exact_model_matches_sampled_error_dynamics():
    """Actual = estimated, ideal sensors, moving: the only error is the zero-order hold. The sampled error obeys
    x_{k+1} = A x_k + r_k with A the ZOH transition of edd = -Kp e - Kd ed and |r| <= J dt^2/2 (|r_e| <= J dt^3/6),
    J = max |jerk_desired - jerk_plant| in the step. It is O(dt): halving dt halves the error."""
    dt, n = 1e-3, 1500
    traj = tr.PAPER_SINE
    x, q_d, qd_d, _, jm = exact_run(traj, n, dt)
    e = q_d - x[:, :NJ]
    ed = qd_d - x[:, NJ:]
    A, _ = zoh_matrices(400.0, 40.0, dt)
    tt = np.arange(n + 1) * dt
    jd = np.abs(traj.jerk(tt))
    J = jm + np.maximum(jd[:-1], jd[1:]) + 1e-9          # desired jerk is monotone enough within 1 ms
    for j in range(NJ):
        z = np.stack([e[:, j], ed[:, j]], axis=1)
        r = z[1:] - z[:-1] @ A.T
        assert np.all(np.abs(r[:, 0]) <= J[:, j] * dt ** 3 / 6 * 1.05 + 1e-15), j
        assert np.all(np.abs(r[:, 1]) <= J[:, j] * dt ** 2 / 2 * 1.05 + 1e-15), j
    emax = np.abs(e).max()
    assert 1e-8 < emax < 5e-5                           # ~ J dt / Kp, J ~ 10 rad/s^3
    x2, q_d2, _, _, _ = exact_run(traj, 2 * n, dt / 2)
    ratio = emax / np.abs(q_d2 - x2[:, :NJ]).max()
    assert 1.7 < ratio < 2.3


def test_parameter_error_enters_as_regressor_times_delta():
    """e(delta) - e(0) follows z_{k+1} = A z_k + B f_k, f_k = M(q)^-1 [tau_true - tau_est](q, qd, v): the
    computed-torque error equation edd + Kd ed + Kp e = M^-1 Y delta, in sampled form."""
    dt, n = 1e-3, 1500
    traj = tr.PAPER_SINE
    delta = np.array([1, -1, 1, 1, -1, 1, -1, 1, -1]) * 0.003
    x1, q_d, qd_d, v1, _ = exact_run(traj, n, dt, delta=delta)
    x0, _, _, _, _ = exact_run(traj, n, dt)
    P, _ = puma.pinocchio_model(delta=delta, drop_products=True)
    E, _ = puma.pinocchio_model(drop_products=True)
    pd, edd = P.createData(), E.createData()
    A, B = zoh_matrices(400.0, 40.0, dt)
    z = np.zeros((n + 1, 2, NJ))
    for k in range(n):
        q, qd = x1[k, :NJ], x1[k, NJ:]
        dtau = pin.rnea(P, pd, q, qd, v1[k]) - pin.rnea(E, edd, q, qd, v1[k])
        f = np.linalg.solve(_mass(P, pd, q), dtau)
        z[k + 1] = A @ z[k] + np.outer(B, f)
    de = (x0 - x1)[:, :NJ]           # e(delta) - e(0) = q(0) - q(delta)
    for j in range(NJ):
        scale = np.abs(de[:, j]).max()
        assert scale > 1e-7
        assert np.abs(de[:, j] - z[:, 0, j]).max() < 0.03 * scale, j


def _mass(model, data, q):
    M = pin.crba(model, data, q).copy()
    M = np.triu(M) + np.triu(M, 1).T
    return M


def test_rk4_substeps_converged():
    """4 sub-steps are converged: 32 sub-steps change the trajectory by < 1e-10 rad."""
    x4, *_ = exact_run(tr.MULTISINE, 800, nsub=4)
    x32, *_ = exact_run(tr.MULTISINE, 800, nsub=32)
    assert np.abs(x4 - x32).max() < 1e-10


def test_jerk_measurement():
    """The recorded intra-step max |d qdd/dt| matches a fine finite difference of qdd along the run."""
    traj = tr.MINJERK
    S, des, _ = run(traj, 600, backend="python", nsub=16)
    qdd = S.qdd                        # acceleration at t_k (start of step, torque of step k)
    # the finite difference (qdd at the end of step k under tau_k is not stored): compare with sub-step secants
    P, _ = puma.pinocchio_model(drop_products=True)
    plant = pl.PythonPlant(P)
    for k in range(50, 600, 37):
        q, qd = S.x[k, :NJ].copy(), S.x[k, NJ:].copy()
        h = 1e-3 / 64
        a_prev = plant.accel(q, qd, S.tau[k])
        best = np.zeros(NJ)
        for _ in range(64):
            q, qd, _, _ = plant.step(q, qd, S.tau[k], h, 4)
            a = plant.accel(q, qd, S.tau[k])
            best = np.maximum(best, np.abs(a - a_prev) / h)
            a_prev = a
        assert np.allclose(S.jerk[k], best, rtol=0.02, atol=1e-3), (k, S.jerk[k], best)
    assert np.allclose(qdd[0], des[0, 6:9], atol=1e-4)   # float32 sensor values: g(q) off by ~1e-5


def test_friction_is_applied_to_the_plant():
    """Viscous + smoothed Coulomb friction (off by default) enter the plant as tau - fv qd - fc tanh(qd/v0)."""
    fr = pl.Friction([0.5, 1.0, 0.2], [0.3, 0.6, 0.1], 1e-3)
    P, _ = puma.pinocchio_model()
    E, _ = puma.pinocchio_model(drop_products=True)
    ref = pl.PythonPlant(P, fr)
    pd = P.createData()
    rng = np.random.default_rng(5)
    q, qd, u = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3), rng.uniform(-20, 20, 3)
    f = fr.viscous * qd + fr.coulomb * np.tanh(qd / 1e-3)
    assert np.allclose(ref.accel(q, qd, u), pin.aba(P, pd, q, qd, u - f), atol=1e-12)
    assert np.allclose(pl.PythonPlant(P).accel(q, qd, u), pin.aba(P, pd, q, qd, u), atol=1e-12)
    if pl.simlib() is not None:
        S = pl.Simulator(P, E, dt=1e-3, kp=400, kd=40, friction=fr, backend="cpp")
        a = np.zeros(3)
        pl.simlib().thmbsim_aba(S._h, q.ctypes.data, qd.ctypes.data, u.ctypes.data, a.ctypes.data)
        assert np.allclose(a, pin.aba(P, pd, q, qd, u - f), atol=1e-12)

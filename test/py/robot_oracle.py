"""Helpers of the generated-model proofs (test_robots.py): compile one robot's generated C alone with a tiny shim,
evaluate it, and Pinocchio's side of the same arm (rnea, crba, computeJointTorqueRegressor) on the same data."""
from __future__ import annotations

import ctypes as C
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SHIM = Path(__file__).resolve().parent / "robot_shim.c"
# The generated file alone, warnings fatal (the core's stricter set is applied by `make test-robots`).
CFLAGS = os.environ.get("THMB_ROBOT_CFLAGS", "-std=c99 -O2 -ffp-contract=off -Wall -Wextra -Werror -pedantic").split()


def payload_phi(r):
    """The last link's parameters of a unit point mass at r, in the payload map's order (Khalil: XX XY XZ YY YZ ZZ MX
    MY MZ M), written here independently of the monitor's payload_vectors()."""
    x, y, z = r
    return np.array([y * y + z * z, -x * y, -x * z, x * x + z * z, -y * z, x * x + y * y, x, y, z, 1.0])


def _fptr(x):
    """A float32 array's data as a C float pointer."""
    return x.ctypes.data_as(C.POINTER(C.c_float))


class GenModel:
    """The generated C model of one gen/ folder, compiled with the shim into a shared library."""

    def __init__(self, gen_dir: Path, build_dir: Path):
        build_dir.mkdir(parents=True, exist_ok=True)
        so = build_dir / "librobot.so"
        cc = shutil.which(os.environ.get("CC", "gcc")) or "gcc"
        cmd = [cc, *CFLAGS, "-fPIC", "-shared", f"-I{gen_dir}", str(SHIM), str(gen_dir / "thmb_robot_gen.c"),
               "-lm", "-o", str(so)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"compile failed: {' '.join(cmd)}\n{r.stderr}")
        self.lib = C.CDLL(str(so))
        self.nj = self.lib.shim_nj()
        self.np = self.lib.shim_np()
        self.ntrig = self.lib.shim_ntrig()
        self.nang = self.lib.shim_nang()

    def eval(self, q, qd, qdd, p):
        """(Y (n,nj,np), M (n,nj,nj), N (n,nj), K (n,nj), trig (n, 2 ntrig + 2 nang)) as float64 of the floats."""
        n = q.shape[0]
        f = np.float32
        q, qd, qdd = (np.ascontiguousarray(x, dtype=f) for x in (q, qd, qdd))
        p = np.ascontiguousarray(p, dtype=f)
        Y = np.zeros((n, self.nj, self.np), f)
        M = np.zeros((n, self.nj, self.nj), f)
        N = np.zeros((n, self.nj), f)
        K = np.zeros((n, self.nj), f)
        T = np.zeros((n, 2 * self.ntrig + 2 * self.nang), f)
        self.lib.shim_eval(C.c_int(n), *map(_fptr, (q, qd, qdd, p, Y, M, N, K, T)))
        return (Y.astype(float), M.astype(float), N.astype(float), K.astype(float), T.astype(float))

    def torque(self, q, qd, qdd, p):
        """thmb_model_gen_torque() at n states as (n, nj) float64 of the floats, or None where it is not generated."""
        f = np.float32
        q, qd, qdd = (np.ascontiguousarray(x, dtype=f) for x in (q, qd, qdd))
        p = np.ascontiguousarray(p, dtype=f)
        tau = np.zeros((q.shape[0], self.nj), f)
        if not self.lib.shim_torque(C.c_int(q.shape[0]), *map(_fptr, (q, qd, qdd, p, tau))):
            return None
        return tau.astype(float)


class PinArm:
    """Pinocchio's model of a robot (thmb_host.robot.Robot.pinocchio_model, dropped parameters zeroed: the arm the
    generated model describes) and its full regressor in robot.json's full-parameter order (+ armature)."""

    def __init__(self, robot, gen: dict):
        import pinocchio as pin

        self.pin = pin
        self.model, self.data = robot.pinocchio_model(drop_dropped=True, gen=gen)
        self.model0 = self.model.copy()
        self.model0.gravity.linear = np.zeros(3)
        self.data0 = self.model0.createData()
        self.nj = robot.nj
        names = gen["full_names"]
        self.kept = [names.index(n) for n in gen["indep"]]
        self.known = [names.index(n) for n in gen["known"]]
        self.kval = np.array(gen["known_values"], dtype=float)
        self.B = gen["B"]
        self.p_full = gen["p_full"].copy()

    def full_regressor(self, q, v, a, gravity=True):
        """Y_full (nj, 11 nj): Pinocchio's 10 per joint (m, mc, I at the joint origin) + the armature column."""
        pin = self.pin
        m, d = (self.model, self.data) if gravity else (self.model0, self.data0)
        Y = pin.computeJointTorqueRegressor(m, d, q, v, a)
        out = np.zeros((self.nj, 11 * self.nj))
        for i in range(self.nj):
            out[:, 11 * i:11 * i + 10] = Y[:, 10 * i:10 * i + 10]
            out[i, 11 * i + 10] = a[i]
        return out

    def rnea(self, q, v, a):
        return self.pin.rnea(self.model, self.data, q, v, a)

    def crba(self, q):
        M = self.pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def base_and_known(self, q, v, a, gravity=True):
        """(Y_base (nj, np) = the kept columns, tau of the known parameters (nj,))."""
        Y = self.full_regressor(q, v, a, gravity)
        return Y[:, self.kept], Y[:, self.known] @ self.kval

    def blocks(self, q):
        """The bound tables' functions at q, linear in the base parameters: (g (nj, np), gK (nj,), M (nj, nj, np),
        MK (nj, nj), G (nj, npairs, np), GK (nj, npairs)); M[l, k] = M_lk, G[l, a] = G_l,jk (pairs j <= k);
        the K parts are the known parameters' (included for p_nom)."""
        nj = self.nj
        z = np.zeros(nj)
        g, gK = self.base_and_known(q, z, z, True)
        M = np.zeros((nj, nj, g.shape[1]))
        MK = np.zeros((nj, nj))
        for k in range(nj):
            e = z.copy()
            e[k] = 1.0
            M[:, k, :], MK[:, k] = self.base_and_known(q, z, e, False)
        pairs = [(j, k) for j in range(nj) for k in range(j, nj)]
        Q, QK = {}, {}
        for j, k in pairs:
            e = z.copy()
            e[j] = 1.0
            e[k] = 1.0
            Q[(j, k)], QK[(j, k)] = self.base_and_known(q, e, z, False)
        G = np.zeros((nj, len(pairs), g.shape[1]))
        GK = np.zeros((nj, len(pairs)))
        for a_i, (j, k) in enumerate(pairs):
            if j == k:
                G[:, a_i], GK[:, a_i] = Q[(j, k)], QK[(j, k)]
            else:
                G[:, a_i] = Q[(j, k)] - Q[(j, j)] - Q[(k, k)]
                GK[:, a_i] = QK[(j, k)] - QK[(j, j)] - QK[(k, k)]
        return g, gK, M, MK, G, GK


def _rel(a, b) -> float:
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b)), "non-finite value"
    return float(np.max(np.abs(a - b)) / max(float(np.max(np.abs(b))), 1.0))


def random_states(rng, nj, n):
    """q in [-pi, pi], qd in [-3, 3], qdd in [-10, 10], rounded to float (what the C model receives)."""
    f = np.float32
    q = rng.uniform(-np.pi, np.pi, (n, nj)).astype(f).astype(float)
    qd = rng.uniform(-3, 3, (n, nj)).astype(f).astype(float)
    qdd = rng.uniform(-10, 10, (n, nj)).astype(f).astype(float)
    return q, qd, qdd


def model_errors(gen: dict, cm: GenModel, pa: PinArm, n: int = 1000, seed: int = 20261218) -> dict:
    """Worst relative errors (of max(|.|, 1)) of the generated model against Pinocchio at n random states:
    tau = Y p_nom + tau0 vs rnea; M vs crba; N vs rnea(q, qd, 0); M qdd + N vs rnea; Y B vs the full regressor
    (+ armature), every column that is neither dropped nor known; Y p_base + tau0 vs Y_full p_full; and, where the
    robot has it, the one-pass torque thmb_model_gen_torque() vs rnea ("torque")."""
    nj = cm.nj
    rng = np.random.default_rng(seed)
    q, qd, qdd = random_states(rng, nj, n)
    p = gen["p_nom_f32"]
    Y, M, N, K, T = cm.eval(q, qd, qdd, p)
    assert np.all(np.abs(T) <= 1.0), "a thmb_trig_t field outside [-1, 1]"
    names = gen["full_names"]
    cols = [i for i, nm in enumerate(names) if nm not in gen["dropped"] and nm not in gen["known"]]
    B = gen["B"]
    Tq = cm.torque(q, qd, qdd, p)
    err = {"tau": 0.0, "M": 0.0, "N": 0.0, "Mqdd+N": 0.0, "Y": 0.0, "Yfull": 0.0} | ({} if Tq is None else {"torque": 0.0})
    for k in range(n):
        tau_p = pa.rnea(q[k], qd[k], qdd[k]).copy()
        err["tau"] = max(err["tau"], _rel(Y[k] @ p + K[k], tau_p))
        err["M"] = max(err["M"], _rel(M[k], pa.crba(q[k])))
        err["N"] = max(err["N"], _rel(N[k], pa.rnea(q[k], qd[k], np.zeros(nj))))
        err["Mqdd+N"] = max(err["Mqdd+N"], _rel(M[k] @ qdd[k] + N[k], tau_p))
        Yf = pa.full_regressor(q[k], qd[k], qdd[k])
        err["Y"] = max(err["Y"], _rel(Y[k] @ B[:, cols], Yf[:, cols]))
        err["Yfull"] = max(err["Yfull"], _rel(Y[k] @ gen["p_nom"] + K[k], Yf @ gen["p_full"]))
        if Tq is not None:
            err["torque"] = max(err["torque"], _rel(Tq[k], tau_p))
    return err

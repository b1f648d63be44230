"""The simulated arm: Pinocchio plant of the robot (default PUMA 560 links 1-3), fixed-step RK4 under zero-order-hold
torque.

Plant of the PUMA 560 joints 1-3 (the paper's): ``puma.pinocchio_model(delta)`` -- the full AKB link parameters
(products of inertia included, so the 9-parameter model's dropped terms are a real model error), motor inertia as
armature, gravity -9.81 m/s^2 along base z, base parameters exactly ``P_AKB + delta``. Any other robot (``robot=``,
robots/<name>/): ``arm.Arm.models`` -- the Pinocchio model of its URDF or DH table with every full parameter of the
description (those its model drops are a real model error, as for the PUMA), base parameters ``p_nom + delta``.
The same code paths serve any joint count 1..6. Optional joint friction (off by default):

    tau_f = fv * qd + fc * tanh(qd / fc_vel)      (viscous fv [N*m*s/rad], Coulomb fc [N*m], smoothed below fc_vel)

subtracted from the applied torque. Integration: classic RK4 with ``nsub`` (>= 4) equal sub-steps per control step,
the torque held constant over the step. On request the exact intra-step jerk ``d qdd/dt = (dqdd/dq) qd +
(dqdd/dqd) qdd`` (torque held) is evaluated at every sub-step point and at the step's end (forward directional
difference, eps = 1e-7, error ~1e-6 relative) and its per-step maximum recorded, to check the monitor's jerk
assumption (its per-step bound thmb_joint_out_t.jerk, which includes cfg.jerk_bound).

Two interchangeable back ends run one closed-loop step (controller + plant + healthy sensors):

* ``"cpp"``: _simcore.cpp (Pinocchio C++, one foreign call per step), built by ``make sim`` as
  ``libthmbsim.so`` next to ``libthmb.so`` ($THMB_SIMLIB overrides the path);
* ``"python"``: the same algorithms through Pinocchio's Python bindings (controller.py, sensors.py), about 10x
  slower; used when the C++ library is missing, and as the reference the C++ path is tested against.
"""
from __future__ import annotations

import ctypes as C
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import DEFAULT_ROBOT, MAX_JOINTS, puma
from .controller import ComputedTorque

NJ = 3          # the default robot's joint count (a Friction / Simulator told nothing else)
REPO = Path(__file__).resolve().parents[2]


def models(delta=None, drop_products: bool = False, gravity: float = -9.81, payload=None, robot: str | None = None):
    """(plant, estimate) Pinocchio models of ``robot`` (default puma560).

    PUMA 560 joints 1-3: the plant with base-parameter error ``delta`` (None: zero), full link parameters unless
    drop_products, and an optional payload ``(mass, point)`` on link 3 (puma.origin_params); the estimate = the
    9-parameter AKB model (p_est = P_AKB), which knows nothing of the payload.
    Any other robot: ``arm(robot).models`` (the plant keeps the parameters the generated model drops unless
    drop_products; gravity along the base z axis; the payload a point mass on the last monitored link)."""
    if robot in (None, DEFAULT_ROBOT):
        plant, _ = puma.pinocchio_model(delta=delta, drop_products=drop_products, gravity=gravity, payload=payload)
        est, _ = puma.pinocchio_model(delta=None, drop_products=True, gravity=gravity)
        return plant, est
    from .arm import arm

    return arm(robot).models(delta=delta, drop_dropped=drop_products, gravity=gravity, payload=payload)


def describe_inertia(In) -> np.ndarray:
    """(10,) mass, COM lever (3), COM inertia xx xy yy xz yz zz of a pinocchio.Inertia (for _simcore)."""
    Ic = In.inertia
    return np.array([In.mass, *In.lever, Ic[0, 0], Ic[0, 1], Ic[1, 1], Ic[0, 2], Ic[1, 2], Ic[2, 2]])


#: Pinocchio's revolute joint models and their unit axes (RevoluteUnaligned: its own axis).
_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}


def joint_axis(joint) -> np.ndarray:
    """The unit axis of a revolute Pinocchio joint model in its own frame; ValueError for any other joint."""
    name = joint.shortname()
    if name in _AXES:
        return np.array(_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        return np.array(joint.extract().axis, dtype=float)
    raise ValueError(f"the C++ plant handles revolute joints only (got {name})")


def describe_model(model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(place (nj,12), inert (nj,10), armature (nj,), gravity (3,), axis (nj,3)) of a serial chain of nj (1..6)
    revolute joints, for _simcore.

    place: R row-major then p of each joint placement; inert: mass, COM lever (3), COM inertia xx xy yy xz yz zz;
    axis: the unit axis of each joint in its own frame."""
    nj = model.nq
    if model.njoints != nj + 1 or model.nv != nj or not 1 <= nj <= MAX_JOINTS:
        raise ValueError(f"expected a serial chain of 1..{MAX_JOINTS} one-degree-of-freedom joints "
                         f"(got njoints {model.njoints}, nq {model.nq})")
    place = np.zeros((nj, 12))
    inert = np.zeros((nj, 10))
    axis = np.zeros((nj, 3))
    for i in range(1, nj + 1):
        if model.parents[i] != i - 1:
            raise ValueError("the C++ plant handles a serial chain only")
        axis[i - 1] = joint_axis(model.joints[i])
        M = model.jointPlacements[i]
        place[i - 1, :9] = M.rotation.reshape(-1)
        place[i - 1, 9:] = M.translation
        inert[i - 1] = describe_inertia(model.inertias[i])
    return (place, inert, np.array(model.armature, dtype=float), np.array(model.gravity.linear, dtype=float),
            axis)


@dataclass
class Friction:
    """Joint friction, per joint; all zero (the default) means none."""

    viscous: np.ndarray = None
    coulomb: np.ndarray = None
    coulomb_vel: float = 1e-3
    nj: int = NJ

    def __post_init__(self):
        self.viscous = np.zeros(self.nj) if self.viscous is None else np.broadcast_to(
            np.asarray(self.viscous, dtype=float), (self.nj,)).copy()
        self.coulomb = np.zeros(self.nj) if self.coulomb is None else np.broadcast_to(
            np.asarray(self.coulomb, dtype=float), (self.nj,)).copy()

    def torque(self, qd) -> np.ndarray:
        c = self.coulomb * np.tanh(np.asarray(qd) / self.coulomb_vel) if np.any(self.coulomb) else 0.0
        return self.viscous * qd + c


class PythonPlant:
    """Reference RK4 plant through Pinocchio's Python bindings."""

    def __init__(self, model, friction: Friction | None = None):
        import pinocchio as pin

        self._pin = pin
        self.model = model
        self.data = model.createData()
        self.friction = friction or Friction()

    def accel(self, q, qd, tau) -> np.ndarray:
        return self._pin.aba(self.model, self.data, q, qd, tau - self.friction.torque(qd)).copy()

    def jerk(self, q, qd, tau, a) -> np.ndarray:
        """d qdd/dt with tau held: forward directional difference of aba along (qd, qdd), as _simcore.cpp."""
        eps = 1e-7
        return (self.accel(q + eps * qd, qd + eps * a, tau) - a) / eps

    def step(self, q, qd, tau, dt: float, nsub: int, jerk: bool = False):
        """Integrates one ZOH step: (q_next, qd_next, qdd at start, max |jerk| per joint or None)."""
        h = dt / nsub
        jm = np.zeros(len(q)) if jerk else None
        a0 = None
        for i in range(nsub):
            a1 = self.accel(q, qd, tau)
            if i == 0:
                a0 = a1
            if jerk:
                jm = np.maximum(jm, np.abs(self.jerk(q, qd, tau, a1)))
            q2, w2 = q + 0.5 * h * qd, qd + 0.5 * h * a1
            a2 = self.accel(q2, w2, tau)
            q3, w3 = q + 0.5 * h * w2, qd + 0.5 * h * a2
            a3 = self.accel(q3, w3, tau)
            q4, w4 = q + h * w3, qd + h * a3
            a4 = self.accel(q4, w4, tau)
            q = q + (h / 6.0) * (qd + 2.0 * w2 + 2.0 * w3 + w4)
            qd = qd + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        if jerk:
            a1 = self.accel(q, qd, tau)
            jm = np.maximum(jm, np.abs(self.jerk(q, qd, tau, a1)))
        return q, qd, a0, jm


_SIM = None
_SIM_TRIED = False


def simlib_path() -> Path:
    env = os.environ.get("THMB_SIMLIB")
    if env:
        return Path(env)
    lib = os.environ.get("THMB_LIB")
    if lib:
        return Path(lib).resolve().parent / "libthmbsim.so"
    return REPO / "build" / "host" / "libthmbsim.so"


def simlib():
    """The C++ speed path (ctypes CDLL), or None when libthmbsim.so is not built."""
    global _SIM, _SIM_TRIED
    if _SIM_TRIED:
        return _SIM
    _SIM_TRIED = True
    p = simlib_path()
    if not p.exists():
        return None
    L = C.CDLL(str(p))
    vp, lg, i = C.c_void_p, C.c_long, C.c_int
    L.thmbsim_create.restype = vp
    L.thmbsim_create.argtypes = [i] + [vp] * 10
    L.thmbsim_free.argtypes = [vp]
    L.thmbsim_free.restype = None
    L.thmbsim_config.argtypes = [vp, C.c_double, i, vp, vp, vp, vp, C.c_double, vp, i]
    L.thmbsim_config.restype = None
    L.thmbsim_buffers.argtypes = [vp, lg, vp, vp, vp, vp, vp, vp, vp]
    L.thmbsim_buffers.restype = None
    L.thmbsim_sense.argtypes = [vp, lg, vp, lg, vp, lg]
    L.thmbsim_sense.restype = None
    L.thmbsim_control.argtypes = [vp, lg, vp, lg, vp, lg, vp, vp]
    L.thmbsim_control.restype = i
    L.thmbsim_records.argtypes = [vp, vp, lg, lg, lg, lg, lg, vp, lg, lg, lg, lg]
    L.thmbsim_records.restype = None
    L.thmbsim_sense_rec.argtypes = [vp, lg]
    L.thmbsim_sense_rec.restype = None
    L.thmbsim_step.argtypes = [vp, lg, i]
    L.thmbsim_step.restype = i
    L.thmbsim_set_inertia.argtypes = [vp, i, vp]
    L.thmbsim_set_inertia.restype = None
    L.thmbsim_aba.argtypes = [vp] * 5
    L.thmbsim_aba.restype = None
    L.thmbsim_rnea_est.argtypes = [vp] * 5
    L.thmbsim_rnea_est.restype = None
    if not hasattr(L, "thmbsim_max_nj") or L.thmbsim_max_nj() < MAX_JOINTS:
        raise ImportError(f"{p}: a C++ plant for fewer than {MAX_JOINTS} joints (stale build): run `make sim`")
    L.thmbsim_max_nj.restype = i
    _SIM = L
    return L


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


class Simulator:
    """Controller + plant + healthy sensors of one run, over caller-visible numpy buffers.

    The joint count nj (1..6) is the models'. After ``attach()`` the arrays ``x`` ((n+1, 2 nj): q, qd at t_k),
    ``qdd``, ``tau``, ``v_cmd``, ``jerk`` ((n, nj)) hold the run. ``in_raw`` is the run's array of monitor inputs (thmb_input_t records, see transport.py):
    ``sense(k)`` writes the healthy q_enc / qd_tach of cycle k into it; ``control(k, out_raw=None)`` computes the
    torque of step k from in_raw[k] (the measured values, valid flags honoured) or, with out_raw, from the
    monitor's validated q/qd of cycle k, and integrates the plant to x[k+1].
    """

    def __init__(self, plant_model, est_model, *, dt: float, kp, kd, nsub: int = 4, enc_res=0.0,
                 friction: Friction | None = None, jerk: bool = True, backend: str | None = None):
        if nsub < 4:
            raise ValueError("nsub must be >= 4 (RK4 sub-steps per control step)")
        nj = self.nj = int(plant_model.nq)
        if est_model.nq != nj or not 1 <= nj <= MAX_JOINTS:
            raise ValueError(f"plant ({plant_model.nq}) and estimate ({est_model.nq}) need the same joint count "
                             f"1..{MAX_JOINTS}")
        self.dt = float(dt)
        self.nsub = int(nsub)
        self.kp = np.broadcast_to(np.asarray(kp, dtype=float), (nj,)).copy()
        self.kd = np.broadcast_to(np.asarray(kd, dtype=float), (nj,)).copy()
        self.enc_res = np.broadcast_to(np.asarray(enc_res, dtype=float), (nj,)).copy()
        self.friction = friction or Friction(nj=nj)
        if len(self.friction.viscous) != nj:
            raise ValueError(f"friction for {len(self.friction.viscous)} joints, the plant has {nj}")
        self.jerk_on = bool(jerk)
        L = simlib() if backend in (None, "cpp") else None
        if backend == "cpp" and L is None:
            raise RuntimeError(f"C++ plant requested but {simlib_path()} is missing: run `make sim`")
        self.backend = "cpp" if L is not None else "python"
        self._L = L
        self._h = None
        if L is not None:
            pd = [np.ascontiguousarray(a) for a in describe_model(plant_model)]
            ed = [np.ascontiguousarray(a) for a in describe_model(est_model)]
            self._keep = pd + ed
            h = L.thmbsim_create(nj, *[_ptr(a) for a in pd + ed])
            if not h:
                raise RuntimeError("thmbsim_create failed")
            self._h = h
            self._cfg = [self.kp, self.kd, self.friction.viscous, self.friction.coulomb, self.enc_res]
            L.thmbsim_config(h, self.dt, self.nsub, _ptr(self.kp), _ptr(self.kd), _ptr(self.friction.viscous),
                             _ptr(self.friction.coulomb), float(self.friction.coulomb_vel), _ptr(self.enc_res),
                             int(self.jerk_on))
        else:
            self._plant = PythonPlant(plant_model, self.friction)
            self._ctl = ComputedTorque(est_model, self.kp, self.kd)

    def set_plant_inertia(self, joint: int, inertia) -> None:
        """From the next step on, body `joint` (1-based) of the plant has this pinocchio.Inertia (a grasp)."""
        if self._L is not None:
            a = np.ascontiguousarray(describe_inertia(inertia))
            self._L.thmbsim_set_inertia(self._h, int(joint) - 1, _ptr(a))
        else:
            self._plant.model.inertias[int(joint)] = inertia

    def __del__(self):
        if getattr(self, "_h", None) and self._L is not None:
            self._L.thmbsim_free(self._h)
            self._h = None

    def attach(self, n: int, x0, des: np.ndarray, noise: np.ndarray, in_raw: np.ndarray) -> None:
        """Allocates the buffers of a run of n steps from state x0 = (q0, qd0). des: (n, 3 nj) double q_d, qd_d,
        qdd_d; noise: (n+1, nj) tachometer noise; in_raw: (n+1,) thmb_input_t records."""
        self.n = int(n)
        self.x = np.zeros((n + 1, 2 * self.nj))
        self.x[0] = np.asarray(x0, dtype=float).reshape(2 * self.nj)
        self.qdd = np.zeros((n, self.nj))
        self.tau = np.zeros((n, self.nj))
        self.v_cmd = np.zeros((n, self.nj))
        self.jerk = np.zeros((n, self.nj))
        self.des = np.ascontiguousarray(des, dtype=float)
        self.noise = np.ascontiguousarray(noise, dtype=float)
        assert self.des.shape == (n, 3 * self.nj) and self.noise.shape == (n + 1, self.nj)
        self.in_raw = in_raw
        self._q_enc = in_raw["q_enc"]
        self._qd_tach = in_raw["qd_tach"]
        self._enc_ok = in_raw["enc_valid"]
        self._tach_ok = in_raw["tach_valid"]
        isz = in_raw.dtype.itemsize
        self._isz = isz
        self._ibase = _ptr(in_raw)
        f = in_raw.dtype.fields
        self._o_qenc, self._o_qdt = f["q_enc"][1], f["qd_tach"][1]
        self._o_ev, self._o_tv = f["enc_valid"][1], f["tach_valid"][1]
        if self._L is not None:
            self._L.thmbsim_buffers(self._h, self.n, _ptr(self.x), _ptr(self.qdd), _ptr(self.tau),
                                    _ptr(self.jerk) if self.jerk_on else None, _ptr(self.v_cmd), _ptr(self.des),
                                    _ptr(self.noise))
        else:
            self._ctl.reset(self.x[0, :self.nj], self.x[0, self.nj:])

    def sense(self, k: int) -> None:
        """Healthy readings of cycle k into in_raw[k] (valid flags set true)."""
        self._enc_ok[k] = True
        self._tach_ok[k] = True
        if self._L is not None:
            b = self._ibase + k * self._isz
            self._L.thmbsim_sense(self._h, k, b + self._o_qenc, 4, b + self._o_qdt, 4)
        else:
            q = self.x[k, :self.nj]
            r = np.where(self.enc_res > 0, self.enc_res, 1.0)
            self._q_enc[k] = np.where(self.enc_res > 0, r * np.round(q / r), q)
            self._qd_tach[k] = self.x[k, self.nj:] + self.noise[k]

    def bind_output(self, out_raw: np.ndarray) -> None:
        """Tells control() where the monitor's outputs (thmb_output_t records, (n,)) are, for substitution."""
        self.out_raw = out_raw
        self._obase = _ptr(out_raw)
        self._osz = out_raw.dtype.itemsize
        jdt = out_raw.dtype.fields["joint"]
        self._o_joint = jdt[1]
        sub = jdt[0].base
        self._jsz = sub.itemsize
        self._o_qv = sub.fields["q_valid"][1]
        self._o_qdv = sub.fields["qd_valid"][1]
        if self._L is not None:
            self._L.thmbsim_records(self._h, self._ibase, self._isz, self._o_qenc, self._o_qdt, self._o_ev,
                                    self._o_tv, self._obase, self._osz, self._o_joint + self._o_qv,
                                    self._o_joint + self._o_qdv, self._jsz)
            self._records = True

    def step(self, k: int, substituted: bool = False) -> bool:
        """One whole cycle: control(k) then sense(k+1) (one foreign call on the C++ path). False: diverged."""
        if self._L is not None:
            if not getattr(self, "_records", False):
                raise RuntimeError("Simulator.step() needs bind_output() first")
            return self._L.thmbsim_step(self._h, k, 1 if substituted else 0) == 0
        ok = self.control(k, substituted)
        self.sense(k + 1)
        return ok

    def control(self, k: int, substituted: bool = False) -> bool:
        """Step k: torque from the sensed (or, substituted, the monitor's validated) values; plant to x[k+1].
        Returns False if the state became non-finite."""
        if self._L is not None:
            if substituted:
                b = self._obase + k * self._osz + self._o_joint
                bad = self._L.thmbsim_control(self._h, k, b + self._o_qv, self._jsz, b + self._o_qdv, self._jsz,
                                              None, None)
            else:
                b = self._ibase + k * self._isz
                bad = self._L.thmbsim_control(self._h, k, b + self._o_qenc, 4, b + self._o_qdt, 4,
                                              b + self._o_ev, b + self._o_tv)
            return bad == 0
        d = self.des[k]
        if substituted:
            j = self.out_raw["joint"][k]
            tau, v = self._ctl.command(d[:self.nj], d[self.nj:2 * self.nj], d[2 * self.nj:], j["q_valid"].astype(float),
                                       j["qd_valid"].astype(float))
        else:
            tau, v = self._ctl.command(d[:self.nj], d[self.nj:2 * self.nj], d[2 * self.nj:], self._q_enc[k].astype(float),
                                       self._qd_tach[k].astype(float), self._enc_ok[k].copy(),
                                       self._tach_ok[k].copy())
        x = self.x[k]
        q, qd, a0, jm = self._plant.step(x[:self.nj].copy(), x[self.nj:].copy(), tau, self.dt, self.nsub, self.jerk_on)
        self.x[k + 1, :self.nj] = q
        self.x[k + 1, self.nj:] = qd
        self.qdd[k] = a0
        self.tau[k] = tau
        self.v_cmd[k] = v
        if jm is not None:
            self.jerk[k] = jm
        return bool(np.all(np.isfinite(self.x[k + 1])))

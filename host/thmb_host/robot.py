"""Robot descriptions: ``robots/<name>/robot.toml`` -> a validated :class:`Robot` (the kinematic chain, every link's
inertial parameters and armature, limits, sensors, uncertainty), its Pinocchio model, and the generated data
``robots/<name>/gen/robot.json`` that ``tools/gen_robot.py`` writes (docs/robots.md).

A robot is either a **URDF** plus the chain of joints to monitor (every other movable joint locked at a stated
position) or a **modified-DH table** (Craig) with the links' masses, centres of mass, inertia tensors about the
centre of mass, motor inertias and gear ratios. Validation is strict: an unknown key, a joint that is not revolute
in the monitored chain, a link without ``<inertial>``, an inertia that is not positive definite or breaks the
triangle inequality, more than 6 joints or a chain that is not serial raises :class:`RobotError`, whose message
starts with the key, joint or link to blame::

    RobotError("urdf.chain[1]: joint 'slide' is prismatic: only revolute joints can be monitored")

Parameters (all SI, about the joint frame's origin, in that frame's axes):

* **full parameters**, 11 per link ``i`` (1-based), in Pinocchio's order of
  ``Inertia.toDynamicParameters()`` and ``computeJointTorqueRegressor`` plus the armature:
  ``M{i} MX{i} MY{i} MZ{i} XX{i} XY{i} YY{i} XZ{i} YZ{i} ZZ{i} Ia{i}`` -- mass, first moments m*c, the inertia
  matrix about the frame origin (its entries: XY = -sum m x y), and the reflected motor inertia Jm*G^2.
* **base parameters**: ``p_base = B p_full`` with ``B`` from robot.json (tools/gen_robot.py, docs/robots.md).

Numbers are kept exact (``fractions.Fraction`` of the decimal text; rotations by quarter turns exact) so the
generator's regrouping is exact; :meth:`Robot.p_full` gives them as floats.

    >>> from thmb_host.robot import load_robot
    >>> r = load_robot("puma560")
    >>> r.nj, r.joint_names[0]
    (3, 'joint1')
"""
from __future__ import annotations

import hashlib
import json
import math
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path

import numpy as np

from . import MAX_JOINTS

REPO = Path(__file__).resolve().parents[2]
ROBOTS_DIR = REPO / "robots"
#: Per-link full parameters, Pinocchio's order (toDynamicParameters) + the armature Ia = Jm*G^2.
FULL_KINDS = ("M", "MX", "MY", "MZ", "XX", "XY", "YY", "XZ", "YZ", "ZZ", "Ia")
#: Khalil's order of one link's parameters: the default column order of the base-parameter QR.
KHALIL_ORDER = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "Ia")
UNITS = {"M": "kg", "MX": "kg*m", "MY": "kg*m", "MZ": "kg*m", "Ia": "kg*m^2"}
#: Rotations whose angles lie within this of a multiple of pi/2 are taken as that exact quarter turn
#: (URDFs write pi/2 as 1.57079632679: 4.9e-12 rad off).
SNAP_RAD = 1e-9
DERIVATIONS = ("auto", "expanded", "recursive")


class RobotError(ValueError):
    """A robot description is invalid; the message starts with the key, joint or link to blame."""


F = Fraction
Vec = list
Mat = list


# ---------------------------------------------------------------------------------------------------- exact helpers
def frac(x) -> Fraction:
    """Exact rational of a number as written: a TOML float 0.2435 -> 487/2000, a URDF string '0.13585' likewise."""
    if isinstance(x, Fraction):
        return x
    if isinstance(x, str):
        return Fraction(x.strip())
    if isinstance(x, bool):
        raise TypeError("bool is not a number")
    if isinstance(x, int):
        return Fraction(x)
    return Fraction(repr(float(x)))


def sin_cos(rad) -> tuple[Fraction, Fraction]:
    """sin, cos of an angle [rad] as rationals exactly on the unit circle (s^2 + c^2 = 1, so products of
    rotations stay exactly orthogonal and the regrouping stays exact): quarter turns (within SNAP_RAD) exactly,
    otherwise s = 2t/(1+t^2), c = (1-t^2)/(1+t^2) with t the double tan(x/2) (within 1e-16 of sin, cos)."""
    x = float(rad)
    k = round(x / (math.pi / 2))
    if abs(x - k * math.pi / 2) <= SNAP_RAD:
        return ((F(0), F(1)), (F(1), F(0)), (F(0), F(-1)), (F(-1), F(0)))[k % 4]
    x = math.remainder(x, 2 * math.pi)
    flip = abs(x) > math.pi / 2
    if flip:
        x -= math.copysign(math.pi, x)
    t = F(math.tan(x / 2))
    s, c = 2 * t / (1 + t * t), (1 - t * t) / (1 + t * t)
    return (-s, -c) if flip else (s, c)


def sin_cos_deg(deg) -> tuple[Fraction, Fraction]:
    q, rem = divmod(float(deg), 90.0)
    if rem == 0.0:
        return ((F(0), F(1)), (F(1), F(0)), (F(0), F(-1)), (F(-1), F(0)))[int(q) % 4]
    return sin_cos(math.radians(deg))


def eye3(one=1) -> Mat:
    z = one - one
    return [[one if i == j else z for j in range(3)] for i in range(3)]


def rot_x(s, c) -> Mat:
    return [[F(1), F(0), F(0)], [F(0), c, -s], [F(0), s, c]]


def rot_y(s, c) -> Mat:
    return [[c, F(0), s], [F(0), F(1), F(0)], [-s, F(0), c]]


def rot_z(s, c) -> Mat:
    return [[c, -s, F(0)], [s, c, F(0)], [F(0), F(0), F(1)]]


def is_zero(x) -> bool:
    """True for an exact zero (int, Fraction, float 0.0, SymPy's 0); never for arrays."""
    if isinstance(x, (int, float, Fraction)):
        return x == 0
    return getattr(x, "is_Number", False) is True and x == 0


def smul(a, b):
    """a * b, skipping exact zeros and ones (so the exact and symbolic paths do no dead work)."""
    if is_zero(a) or is_zero(b):
        return 0
    if isinstance(a, (int, Fraction)) and a == 1:
        return b
    if isinstance(b, (int, Fraction)) and b == 1:
        return a
    return a * b


def ssum(terms):
    acc = 0
    for t in terms:
        if not is_zero(t):
            acc = t if is_zero(acc) else acc + t
    return acc


def mv(R: Mat, v: Vec) -> Vec:
    return [ssum(smul(R[i][k], v[k]) for k in range(3)) for i in range(3)]


def mtv(R: Mat, v: Vec) -> Vec:
    return [ssum(smul(R[k][i], v[k]) for k in range(3)) for i in range(3)]


def mm(A: Mat, B: Mat) -> Mat:
    return [[ssum(smul(A[i][k], B[k][j]) for k in range(3)) for j in range(3)] for i in range(3)]


def mt(A: Mat) -> Mat:
    return [[A[j][i] for j in range(3)] for i in range(3)]


def vadd(a: Vec, b: Vec) -> Vec:
    return [ssum((a[i], b[i])) for i in range(3)]


def vscale(s, a: Vec) -> Vec:
    return [smul(s, x) for x in a]


def cross(a: Vec, b: Vec) -> Vec:
    return [ssum((smul(a[1], b[2]), -smul(a[2], b[1]))), ssum((smul(a[2], b[0]), -smul(a[0], b[2]))),
            ssum((smul(a[0], b[1]), -smul(a[1], b[0])))]


def dot(a: Vec, b: Vec):
    return ssum(smul(a[i], b[i]) for i in range(3))


def rot_axis(a: Vec, s, c) -> Mat:
    """Rotation by angle q about the unit axis a, from s = sin q, c = cos q: a a^T + s [a]x + c (E - a a^T)."""
    out = []
    for i in range(3):
        row = []
        for j in range(3):
            aa = smul(a[i], a[j])
            sk = 0
            if i != j:
                k = 3 - i - j
                sgn = 1 if (i, j) in ((2, 1), (0, 2), (1, 0)) else -1
                sk = smul(sgn, a[k])
            row.append(ssum((aa, smul(s, sk), smul(c, ssum(((1 if i == j else 0), -aa))))))
        out.append(row)
    return out


def transform_inertial(R: Mat, p: Vec, m, h: Vec, J: Mat):
    """Inertial parameters (m, h = m c, J about the origin) of a body given in frame B, expressed in frame A,
    where B's orientation and origin in A are R, p: h' = R h + m p, J' = R J R^T + m(|p|^2 E - p p^T)
    + 2 (p . Rh) E - p (Rh)^T - (Rh) p^T."""
    Rh = mv(R, h)
    h2 = vadd(Rh, vscale(m, p))
    RJ = mm(mm(R, J), mt(R))
    pp = dot(p, p)
    ph = dot(p, Rh)
    J2 = [[ssum((RJ[i][j], smul(m, ssum(((pp if i == j else 0), -smul(p[i], p[j])))),
                 smul(2, ph) if i == j else 0, -smul(p[i], Rh[j]), -smul(Rh[i], p[j])))
           for j in range(3)] for i in range(3)]
    return m, h2, J2


def com_to_origin(m, c: Vec, Ic: Mat):
    """(m, h, J) about the frame origin from the mass, the COM c and the inertia Ic about the COM (same axes)."""
    return transform_inertial(eye3(F(1)), c, m, [F(0)] * 3, Ic)


# ---------------------------------------------------------------------------------------------------- the chain
@dataclass
class Link:
    """One moving body of the chain (a joint's link plus everything rigidly attached), in its joint's frame."""

    name: str
    m: Fraction
    h: Vec          # first moments m*c
    J: Mat          # inertia about the frame origin
    Ia: Fraction    # armature (reflected motor inertia Jm*G^2) of the joint

    def params(self) -> dict:
        """The 11 full parameters by kind (FULL_KINDS)."""
        J = self.J
        return {"M": self.m, "MX": self.h[0], "MY": self.h[1], "MZ": self.h[2], "XX": J[0][0], "XY": J[0][1],
                "YY": J[1][1], "XZ": J[0][2], "YZ": J[1][2], "ZZ": J[2][2], "Ia": self.Ia}


@dataclass
class Joint:
    """A monitored revolute joint: its frame's placement in the previous joint's frame at q = 0, and its axis."""

    name: str
    R0: Mat
    p0: Vec
    axis: Vec


@dataclass
class Robot:
    """A validated robot description (see the module docstring)."""

    name: str
    folder: Path
    title: str
    source: str
    kind: str                       # "dh" or "urdf"
    joints: list
    links: list
    gravity: Vec                    # in frame 0 (the chain's base frame)
    gravity_root: list              # as written, in the base (DH) or URDF root frame [m/s^2]
    drop: tuple = ()
    known: tuple = ()
    prefer: tuple = ()
    derivation: str = "auto"
    limits: dict = field(default_factory=dict)
    sensors: dict = field(default_factory=dict)
    uncertainty: dict = field(default_factory=dict)
    urdf: dict | None = None         # file, sha256, chain, lock
    dh: list | None = None           # the [[dh.link]] rows as read

    @property
    def nj(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    def full_names(self) -> list[str]:
        return [f"{k}{i}" for i in range(1, self.nj + 1) for k in FULL_KINDS]

    def p_full_exact(self) -> list[Fraction]:
        return [L.params()[k] for L in self.links for k in FULL_KINDS]

    def p_full(self) -> np.ndarray:
        """The full parameter vector (11 per link, FULL_KINDS order) as floats."""
        return np.array([float(x) for x in self.p_full_exact()])

    def gen_dir(self) -> Path:
        return self.folder / "gen"

    def generated(self) -> dict:
        """robot.json (written by tools/gen_robot.py) as a dict; B and the vectors as numpy arrays."""
        return load_generated(self.gen_dir() / "robot.json")

    # ---- Pinocchio
    def pinocchio_model(self, delta=None, drop_dropped: bool = False, gen: dict | None = None):
        """(model, data): the monitored chain in Pinocchio, armature and gravity set.

        URDF robots: ``pin.buildModelFromUrdf`` of the vendored file, the other movable joints locked by
        ``pin.buildReducedModel`` at their stated positions (Pinocchio merges the fixed and locked bodies itself, an
        independent check of this module's own merge). DH robots: the MDH placements and revolute joints of the
        table, the links' full parameters.
        delta: base-parameter errors (length NP, robot.json order), added to the full parameter each base parameter
        keeps (its coefficient in B is 1 and it enters no other base parameter), so the model's base parameters are
        exactly p_nom + delta. drop_dropped: zero the parameters robot.toml drops (the model's assumptions).
        """
        import pinocchio as pin

        if self.kind == "urdf":
            model = _pin_urdf(self)
        else:
            model = pin.Model()
            model.name = self.name
            parent = 0
            for jt in self.joints:
                R = np.array([[float(x) for x in r] for r in jt.R0])
                p = np.array([float(x) for x in jt.p0])
                parent = model.addJoint(parent, _pin_revolute(jt.axis), pin.SE3(R, p), jt.name)
                model.appendBodyToJoint(parent, pin.Inertia.Zero(), pin.SE3.Identity())
        pf = self.p_full()
        names = self.full_names()
        changed = False
        if drop_dropped or delta is not None:
            gen = gen or self.generated()
        if drop_dropped:
            for n in gen["dropped"]:
                pf[names.index(n)] = 0.0
                changed = True
        if delta is not None:
            d = np.asarray(delta, dtype=float).reshape(-1)
            if d.shape != (gen["np"],):
                raise ValueError(f"delta needs {gen['np']} values, got {d.shape}")
            for j, n in enumerate(gen["indep"]):
                pf[names.index(n)] += d[j]
            changed = True
        # a URDF's bodies stay Pinocchio's own (an independent parse) unless something is changed
        if self.kind == "dh" or changed:
            for i in range(self.nj):
                model.inertias[i + 1] = _pin_inertia(pf[11 * i: 11 * i + 10], self.links[i].name)
        model.armature = np.array([pf[11 * i + 10] for i in range(self.nj)])
        model.gravity.linear = np.array([float(g) for g in self.gravity_root])
        return model, model.createData()


def _pin_inertia(x, where: str):
    """Pinocchio inertia from (m, mc, I at the origin): a massless link (PUMA link 1: only Izz) has no COM."""
    import pinocchio as pin

    if x[0] > 0.0:
        return pin.Inertia.FromDynamicParameters(np.array(x))
    if x[0] == 0.0 and not np.any(x[1:4]):
        J = np.array([[x[4], x[5], x[7]], [x[5], x[6], x[8]], [x[7], x[8], x[9]]])
        return pin.Inertia(0.0, np.zeros(3), J)
    raise ValueError(f"{where}: mass {x[0]:g} with first moments {x[1:4]} is not a body")


def _pin_revolute(axis):
    import pinocchio as pin

    a = np.array([float(x) for x in axis])
    for k, J in enumerate((pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)):
        e = np.zeros(3)
        e[k] = 1.0
        if np.array_equal(a, e):
            return J()
    return pin.JointModelRevoluteUnaligned(a)


def _pin_urdf(r: Robot):
    import pinocchio as pin

    full = pin.buildModelFromUrdf(str(r.folder / r.urdf["file"]))
    lock_ids, q = [], pin.neutral(full)
    for name, val in r.urdf["lock"].items():
        jid = full.getJointId(name)
        lock_ids.append(jid)
        jm = full.joints[jid]
        if jm.nq == 2:      # continuous joint: (cos, sin)
            q[jm.idx_q:jm.idx_q + 2] = [math.cos(val), math.sin(val)]
        else:
            q[jm.idx_q] = val
    for jid in range(1, full.njoints):
        if full.names[jid] not in r.urdf["chain"] and jid not in lock_ids:
            raise RobotError(f"urdf.lock: Pinocchio has joint {full.names[jid]!r}, neither in the chain nor locked")
    model = pin.buildReducedModel(full, sorted(lock_ids), q) if lock_ids else full
    if list(model.names)[1:] != list(r.urdf["chain"]):
        raise RobotError(f"urdf.chain: Pinocchio's joint order {list(model.names)[1:]} is not the chain's")
    return model


# ---------------------------------------------------------------------------------------------------- strict reader
class _T:
    """One TOML table read with checks; done() complains about a key nobody read."""

    def __init__(self, d, prefix: str):
        if not isinstance(d, dict):
            raise RobotError(f"{prefix}: must be a table")
        self.d, self.prefix, self.seen = d, prefix, set()

    def k(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def has(self, key: str) -> bool:
        return key in self.d

    def get(self, key: str, default=None, required: bool = False):
        self.seen.add(key)
        if key not in self.d:
            if required:
                raise RobotError(f"{self.k(key)}: required key missing")
            return default
        return self.d[key]

    def text(self, key: str, default=None, required=False, choices=None) -> str:
        v = self.get(key, default, required)
        if not isinstance(v, str):
            raise RobotError(f"{self.k(key)}: must be a string (got {v!r})")
        if choices and v not in choices:
            raise RobotError(f"{self.k(key)}: must be one of {', '.join(choices)} (got {v!r})")
        return v

    def num(self, key: str, default=None, required=False, lo=None, hi=None, lo_open=False) -> Fraction:
        return _num(self.k(key), self.get(key, default, required), lo, hi, lo_open)

    def vec(self, key: str, n: int, default=None, required=False, lo=None, hi=None, lo_open=False) -> list:
        """A number (the same for all n) or a list of n numbers."""
        v = self.get(key, default, required)
        if not isinstance(v, list):
            v = [v] * n
        if len(v) != n:
            raise RobotError(f"{self.k(key)}: must be a number or a list of {n} numbers (got {len(v)})")
        return [_num(f"{self.k(key)}[{i}]", x, lo, hi, lo_open) for i, x in enumerate(v)]

    def names(self, key: str) -> tuple:
        v = self.get(key, [])
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise RobotError(f"{self.k(key)}: must be a list of strings (got {v!r})")
        if len(set(v)) != len(v):
            raise RobotError(f"{self.k(key)}: a name appears twice ({v})")
        return tuple(v)

    def sub(self, key: str) -> "_T":
        return _T(self.get(key, {}), self.k(key))

    def done(self):
        extra = sorted(set(self.d) - self.seen)
        if extra:
            raise RobotError(f"{self.k(extra[0])}: unknown key (known here: {', '.join(sorted(self.seen))})")


def _num(key, v, lo=None, hi=None, lo_open=False) -> Fraction:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise RobotError(f"{key}: must be a number (got {v!r})")
    if not math.isfinite(v):
        raise RobotError(f"{key}: must be finite (got {v!r})")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        raise RobotError(f"{key}: must be {'>' if lo_open else '>='} {lo:g} (got {v:g})")
    if hi is not None and v > hi:
        raise RobotError(f"{key}: must be <= {hi:g} (got {v:g})")
    return frac(v)


def check_inertia(where: str, m: Fraction, Ic: Mat, physical: bool = True) -> None:
    """m >= 0; a massless body has no inertia; otherwise Ic (about the COM) positive definite and its principal
    moments obey the triangle inequality (each <= the sum of the other two, to 1e-9 of the trace)."""
    if m < 0:
        raise RobotError(f"{where}: mass must be >= 0 (got {float(m):g})")
    if not physical:
        return
    A = np.array([[float(x) for x in r] for r in Ic])
    if m == 0 and not A.any():
        return
    if not np.allclose(A, A.T, rtol=0, atol=0):
        raise RobotError(f"{where}: inertia is not symmetric")
    ev = np.linalg.eigvalsh(A)
    if m == 0 or ev.min() <= 0.0:
        raise RobotError(f"{where}: inertia about the COM is not positive definite (mass {float(m):g}, principal "
                         f"moments {', '.join(f'{x:.6g}' for x in ev)})")
    tol = 1e-9 * float(ev.sum())
    if ev[0] + ev[1] < ev[2] - tol:
        raise RobotError(f"{where}: inertia breaks the triangle inequality: principal moments "
                         f"{ev[0]:.6g} + {ev[1]:.6g} < {ev[2]:.6g}")


# ---------------------------------------------------------------------------------------------------- DH robots
_DH_KEYS = ("joint", "alpha_deg", "alpha", "a", "d", "theta_deg", "m", "r", "Ixx", "Iyy", "Izz", "Ixy", "Iyz",
            "Ixz", "Jm", "G", "armature", "physical")


def _parse_dh(t: _T) -> tuple[list, list, list]:
    conv = t.text("convention", "modified", choices=("modified",))
    del conv
    rows = t.get("link", required=True)
    if not isinstance(rows, list) or not rows:
        raise RobotError(f"{t.k('link')}: must be an array of tables ([[dh.link]])")
    if len(rows) > MAX_JOINTS:
        raise RobotError(f"{t.k('link')}: {len(rows)} links; thmb monitors at most {MAX_JOINTS} joints")
    joints, links, raw = [], [], []
    for i, row in enumerate(rows):
        L = _T(row, f"dh.link[{i}]")
        name = L.text("joint", f"joint{i + 1}")
        if L.has("alpha_deg") == L.has("alpha"):
            raise RobotError(f"{L.k('alpha_deg')}: give exactly one of alpha_deg [deg] and alpha [rad]")
        if L.has("alpha_deg"):
            sa, ca = sin_cos_deg(float(L.num("alpha_deg", lo=-360, hi=360)))
        else:
            sa, ca = sin_cos(float(L.num("alpha", lo=-2 * math.pi, hi=2 * math.pi)))
        st, ct = sin_cos_deg(float(L.num("theta_deg", 0.0, lo=-360, hi=360)))
        a = L.num("a", required=True, lo=-100, hi=100)
        d = L.num("d", required=True, lo=-100, hi=100)
        Rx = rot_x(sa, ca)
        R0 = mm(Rx, rot_z(st, ct))
        p0 = vadd([a, F(0), F(0)], mv(Rx, [F(0), F(0), d]))
        m = L.num("m", required=True, lo=0.0, hi=1e4)
        r = L.vec("r", 3, required=True, lo=-100, hi=100)
        Ixx, Iyy, Izz = (L.num(k, required=True, hi=1e4) for k in ("Ixx", "Iyy", "Izz"))
        Ixy, Iyz, Ixz = (L.num(k, 0.0, hi=1e4) for k in ("Ixy", "Iyz", "Ixz"))
        Ic = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]
        physical = L.get("physical", True)
        if not isinstance(physical, bool):
            raise RobotError(f"{L.k('physical')}: must be true or false (got {physical!r})")
        check_inertia(f"dh.link[{i}] (joint {name!r})", m, Ic, physical)
        if L.has("armature") and (L.has("Jm") or L.has("G")):
            raise RobotError(f"{L.k('armature')}: give either armature or Jm and G, not both")
        if L.has("armature"):
            Ia = L.num("armature", lo=0.0, hi=1e4)
        else:
            Ia = L.num("Jm", 0.0, lo=0.0, hi=1.0) * L.num("G", 1.0, lo=-1e5, hi=1e5) ** 2
        L.done()
        mm_, h, J = com_to_origin(m, r, Ic)
        joints.append(Joint(name, R0, p0, [F(0), F(0), F(1)]))
        links.append(Link(f"link{i + 1}", mm_, h, J, Ia))
        raw.append(dict(row))
    return joints, links, raw


# ---------------------------------------------------------------------------------------------------- URDF robots
def _xyz(el, attr, where, default="0 0 0") -> list[Fraction]:
    txt = el.get(attr, default) if el is not None else default
    parts = txt.split()
    if len(parts) != 3:
        raise RobotError(f"{where}: {attr}=\"{txt}\" needs 3 numbers")
    try:
        return [frac(x) for x in parts]
    except (ValueError, ZeroDivisionError):
        raise RobotError(f"{where}: {attr}=\"{txt}\" is not 3 numbers") from None


def rpy_matrix(rpy) -> Mat:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    sr, cr = sin_cos(float(rpy[0]))
    sp_, cp = sin_cos(float(rpy[1]))
    sy, cy = sin_cos(float(rpy[2]))
    return mm(mm(rot_z(sy, cy), rot_y(sp_, cp)), rot_x(sr, cr))


def _origin(el, where):
    o = el.find("origin") if el is not None else None
    return rpy_matrix(_xyz(o, "rpy", where)), _xyz(o, "xyz", where)


@dataclass
class _UJoint:
    name: str
    type: str
    parent: str
    child: str
    R: Mat
    p: Vec
    axis: Vec
    limit: dict


def _parse_urdf_file(path: Path, where: str):
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise RobotError(f"{where}: cannot read the URDF {path.name}: {e}") from None
    links = {}
    for el in root.findall("link"):
        links[el.get("name")] = el
    joints = {}
    for el in root.findall("joint"):
        name = el.get("name")
        w = f"URDF joint {name!r}"
        typ = el.get("type")
        par, chi = el.find("parent"), el.find("child")
        if par is None or chi is None:
            raise RobotError(f"{w}: needs <parent> and <child>")
        R, p = _origin(el, w)
        ax = el.find("axis")
        a = _xyz(ax, "xyz", w, "1 0 0")
        lim = el.find("limit")
        limit = {k: float(lim.get(k)) for k in ("lower", "upper", "velocity", "effort")
                 if lim is not None and lim.get(k) is not None}
        joints[name] = _UJoint(name, typ, par.get("link"), chi.get("link"), R, p, a, limit)
    parents = {}
    for j in joints.values():
        for ln in (j.parent, j.child):
            if ln not in links:
                raise RobotError(f"URDF joint {j.name!r}: link {ln!r} is not in the file")
        if j.child in parents:
            raise RobotError(f"URDF link {j.child!r}: two parent joints ({parents[j.child]!r}, {j.name!r}): not a tree")
        parents[j.child] = j.name
    return root.get("name", ""), links, joints, parents


def _inertial(el, lname: str):
    """(m, h, J about the link origin, m, Ic in link axes) of a URDF link, or an error naming it."""
    ine = el.find("inertial")
    if ine is None:
        raise RobotError(f"URDF link {lname!r}: no <inertial> (the monitored chain moves it; give mass and inertia)")
    w = f"URDF link {lname!r}"
    R, c = _origin(ine, w)
    mel, iel = ine.find("mass"), ine.find("inertia")
    if mel is None or iel is None:
        raise RobotError(f"{w}: <inertial> needs <mass> and <inertia>")
    try:
        m = frac(mel.get("value", ""))
        I6 = {k: frac(iel.get(k, "0")) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    except (ValueError, ZeroDivisionError):
        raise RobotError(f"{w}: <mass>/<inertia> values are not numbers") from None
    Ii = [[I6["ixx"], I6["ixy"], I6["ixz"]], [I6["ixy"], I6["iyy"], I6["iyz"]], [I6["ixz"], I6["iyz"], I6["izz"]]]
    check_inertia(w, m, Ii)
    Ic = mm(mm(R, Ii), mt(R))
    return com_to_origin(m, c, Ic)


def _joint_transform(j: _UJoint, q) -> tuple[Mat, Vec]:
    """Placement of the child frame in the parent frame at position q (revolute/continuous: angle, prismatic: m)."""
    if j.type in ("revolute", "continuous"):
        a = _unit(j.axis, j.name)
        s, c = sin_cos(q)
        return mm(j.R, rot_axis(a, s, c)), j.p
    if j.type == "prismatic":
        a = _unit(j.axis, j.name)
        return j.R, vadd(j.p, mv(j.R, vscale(frac(q), a)))
    return j.R, j.p


def _unit(a: Vec, jname: str) -> Vec:
    """The axis as a unit vector; when its length is not rational, a rational point exactly on the unit sphere
    within 1e-16 of it (inverse stereographic projection of the double direction)."""
    n2 = dot(a, a)
    if n2 == 0:
        raise RobotError(f"URDF joint {jname!r}: axis is zero")
    if n2 == 1:
        return a
    r = F(math.isqrt(n2.numerator), math.isqrt(n2.denominator))
    if r * r == n2:
        return [x / r for x in a]
    n = math.sqrt(float(n2))
    u = [float(x) / n for x in a]
    sg = 1.0 if u[2] <= 0.0 else -1.0                  # project from the pole farther from u
    X, Y = F(u[0] / (1.0 + sg * u[2])), F(u[1] / (1.0 + sg * u[2]))
    d = 1 + X * X + Y * Y
    return [2 * X / d, 2 * Y / d, F(int(sg)) * (1 - X * X - Y * Y) / d]


def _parse_urdf(t: _T, folder: Path, nlimit: int):
    fname = t.text("file", required=True)
    path = folder / fname
    if not path.is_file():
        raise RobotError(f"urdf.file: no such file {fname!r} in {folder}")
    sha = t.text("sha256", required=True)
    got = hashlib.sha256(path.read_bytes()).hexdigest()
    if got != sha.lower():
        raise RobotError(f"urdf.sha256: {fname} has sha256 {got}, robot.toml says {sha}")
    chain = t.names("chain")
    if not chain:
        raise RobotError("urdf.chain: required, the joints to monitor (root to tip)")
    if len(chain) > nlimit:
        raise RobotError(f"urdf.chain: {len(chain)} joints; thmb monitors at most {nlimit}")
    lock_t = t.sub("lock")
    _, ulinks, ujoints, parents = _parse_urdf_file(path, "urdf.file")
    for i, jn in enumerate(chain):
        if jn not in ujoints:
            raise RobotError(f"urdf.chain[{i}]: no joint {jn!r} in {fname}")
        typ = ujoints[jn].type
        if typ != "revolute":
            why = {"continuous": "continuous (no limits; declare it revolute with limits)"}.get(typ, typ)
            raise RobotError(f"urdf.chain[{i}]: joint {jn!r} is {why}: only revolute joints can be monitored")
    lock = {}
    for jn in lock_t.d:
        if jn not in ujoints:
            raise RobotError(f"urdf.lock.{jn}: no joint {jn!r} in {fname}")
        if jn in chain:
            raise RobotError(f"urdf.lock.{jn}: joint {jn!r} is in the chain")
        if ujoints[jn].type not in ("revolute", "continuous", "prismatic"):
            raise RobotError(f"urdf.lock.{jn}: joint {jn!r} is {ujoints[jn].type}: only revolute, continuous and "
                             "prismatic joints can be locked")
        lock[jn] = float(lock_t.num(jn, lo=-1e3, hi=1e3))
    lock_t.done()
    for jn, j in ujoints.items():
        if j.type not in ("fixed",) and jn not in chain and jn not in lock:
            raise RobotError(f"urdf.lock: joint {jn!r} ({j.type}) is neither in the chain nor locked: give its "
                             "position in [urdf.lock]")
    # serial: the path from each chain joint's child link up to the next chain joint's parent link
    owner = {}          # link -> index of the chain joint that moves it (-1: the base)

    def chain_index_above(link: str) -> int:
        cur = link
        while cur in parents:
            jn = parents[cur]
            if jn in chain:
                return chain.index(jn)
            cur = ujoints[jn].parent
        return -1

    for i, jn in enumerate(chain):
        above = chain_index_above(ujoints[jn].parent)
        if above != i - 1:
            prev = f"joint {chain[i - 1]!r}" if i else "the base"
            got = f"joint {chain[above]!r}" if above >= 0 else "the base"
            raise RobotError(f"urdf.chain[{i}]: joint {jn!r} is moved by {got}, not by {prev}: the chain must be "
                             "serial, root to tip, each joint carried by the previous one")
    for ln in ulinks:
        owner[ln] = chain_index_above(ln)
    # chain base frame: root ... parent link of chain[0], through fixed/locked joints
    Rb, pb = eye3(F(1)), [F(0)] * 3
    cur = ujoints[chain[0]].parent
    path_up = []
    while cur in parents:
        path_up.append(ujoints[parents[cur]])
        cur = ujoints[parents[cur]].parent
    for j in reversed(path_up):
        R, p = _joint_transform(j, lock.get(j.name, 0.0))
        pb = vadd(pb, mv(Rb, p))
        Rb = mm(Rb, R)
    joints, links = [], []
    for i, jn in enumerate(chain):
        j = ujoints[jn]
        axis = _unit(j.axis, jn)
        joints.append(Joint(jn, j.R, j.p, axis))
        # the body: every link owned by joint i, merged into its child link's frame
        m, h, J = F(0), [F(0)] * 3, [[F(0)] * 3 for _ in range(3)]
        for ln, own in owner.items():
            if own != i:
                continue
            R, p = eye3(F(1)), [F(0)] * 3
            cur = ln
            while cur != j.child:
                uj = ujoints[parents[cur]]
                Rj, pj = _joint_transform(uj, lock.get(uj.name, 0.0))
                p = vadd(pj, mv(Rj, p))
                R = mm(Rj, R)
                cur = uj.parent
            lm, lh, lJ = _inertial(ulinks[ln], ln)
            lm, lh, lJ = transform_inertial(R, p, lm, lh, lJ)
            m, h, J = m + lm, vadd(h, lh), [[J[a][b] + lJ[a][b] for b in range(3)] for a in range(3)]
        links.append(Link(j.child, m, h, J, F(0)))
    return joints, links, (Rb, pb), {"file": fname, "sha256": got, "chain": list(chain), "lock": lock}, ujoints


# ---------------------------------------------------------------------------------------------------- top level
def parse_robot(d: dict, folder: Path, name: str | None = None) -> Robot:
    """Validates a robot.toml table (as tomllib.load returns it) found in ``folder``."""
    top = _T(d, "")
    rname = top.text("name", required=True)
    if name is not None and rname != name:
        raise RobotError(f"name: {rname!r} must equal the folder name {name!r}")
    title = top.text("title", rname)
    source = top.text("source", "")
    if top.has("dh") == top.has("urdf"):
        raise RobotError("dh: give exactly one of [dh] (a modified-DH table) and [urdf] (a URDF file and chain)")
    mt_ = top.sub("model")
    g_root = mt_.vec("gravity", 3, [0.0, 0.0, -9.81], lo=-100, hi=100)
    drop = mt_.names("drop")
    known = mt_.names("known")
    prefer = mt_.names("prefer")
    derivation = mt_.text("derivation", "auto", choices=DERIVATIONS)
    mt_.done()
    urdf = dh = None
    ujoints = {}
    if top.has("dh"):
        dt = top.sub("dh")
        joints, links, dh = _parse_dh(dt)
        dt.done()
        Rb = eye3(F(1))
        kind = "dh"
    else:
        ut = top.sub("urdf")
        nlimit = MAX_JOINTS
        joints, links, (Rb, _), urdf, ujoints = _parse_urdf(ut, folder, nlimit)
        nj = len(joints)
        arm = ut.vec("armature", nj, 0.0, lo=0.0, hi=1e4)
        for L, a in zip(links, arm):
            L.Ia = a
        ut.done()
        kind = "urdf"
    nj = len(joints)
    full = [f"{k}{i}" for i in range(1, nj + 1) for k in FULL_KINDS]
    for key, names in (("drop", drop), ("known", known), ("prefer", prefer)):
        for n in names:
            if n not in full:
                raise RobotError(f"model.{key}: {n!r} is not a full parameter of this {nj}-joint robot "
                                 f"(names: {full[0]} .. {full[-1]}, kinds {', '.join(FULL_KINDS)})")
    both = set(drop) & set(known)
    if both:
        raise RobotError(f"model.known: {sorted(both)[0]!r} is also dropped")
    # limits: URDF values as defaults where the URDF has them
    lt = top.sub("limits")
    dq = [2 * math.pi] * nj
    dqd = [10.0] * nj
    if kind == "urdf":
        for i, j in enumerate(joints):
            lim = ujoints[j.name].limit
            if "lower" in lim and "upper" in lim:
                dq[i] = max(abs(lim["lower"]), abs(lim["upper"]))
            if lim.get("velocity", 0.0) > 0.0:
                dqd[i] = lim["velocity"]
    limits = {"q_limit": lt.vec("q_limit", nj, dq, lo=0.0, lo_open=True, hi=1e3),
              "qd_limit": lt.vec("qd_limit", nj, dqd, lo=0.0, lo_open=True, hi=1e3),
              "qdd_limit": lt.vec("qdd_limit", nj, 200.0, lo=0.0, lo_open=True, hi=1e5)}
    lt.done()
    st = top.sub("sensors")
    sensors = {"enc_res_rad": st.vec("enc_res_rad", nj, 1e-4, lo=0.0, lo_open=True, hi=0.1),
               "tach_noise": st.vec("tach_noise", nj, 5e-4, lo=0.0, hi=10.0)}
    st.done()
    ut_ = top.sub("uncertainty")
    unc = {}
    for key in ("dp", "dp_rel"):
        if ut_.has(key):
            unc[key] = _per_param(ut_, key)
    if not unc:
        raise RobotError("uncertainty: give dp (absolute half-widths) and/or dp_rel (relative half-widths)")
    if ut_.has("payload_max_kg"):
        unc["payload_max_kg"] = float(ut_.num("payload_max_kg", lo=0.0, hi=1e3))
        unc["payload_point"] = [float(x) for x in ut_.vec("payload_point", 3, required=True, lo=-10, hi=10)]
    elif ut_.has("payload_point"):
        raise RobotError("uncertainty.payload_point: only with payload_max_kg")
    ut_.done()
    top.done()
    g0 = mtv(Rb, g_root)
    return Robot(name=rname, folder=folder, title=title, source=source, kind=kind, joints=joints, links=links,
                 gravity=g0, gravity_root=[float(x) for x in g_root], drop=drop, known=known, prefer=prefer,
                 derivation=derivation, limits={k: [float(x) for x in v] for k, v in limits.items()},
                 sensors={k: [float(x) for x in v] for k, v in sensors.items()}, uncertainty=unc, urdf=urdf, dh=dh)


def _per_param(t: _T, key: str):
    """dp / dp_rel: a number (every base parameter), a list (one per base parameter, checked against NP by the
    generator) or a table {base parameter name = value} (names checked by the generator)."""
    v = t.get(key)
    k = t.k(key)
    if isinstance(v, dict):
        return {n: float(_num(f"{k}.{n}", x, 0.0, 1e4)) for n, x in v.items()}
    if isinstance(v, list):
        return [float(_num(f"{k}[{i}]", x, 0.0, 1e4)) for i, x in enumerate(v)]
    return float(_num(k, v, 0.0, 1e4))


def robot_dir(name_or_path) -> Path:
    p = Path(name_or_path)
    if (p / "robot.toml").is_file():
        return p.resolve()
    if p.name == "robot.toml" and p.is_file():
        return p.resolve().parent
    if (ROBOTS_DIR / str(name_or_path) / "robot.toml").is_file():
        return ROBOTS_DIR / str(name_or_path)
    raise RobotError(f"{name_or_path}: no robots/<name>/robot.toml (shipped: {', '.join(shipped_robots())})")


def load_robot(name_or_path) -> Robot:
    """Reads and validates robots/<name>/robot.toml (a shipped name, a folder or the file itself)."""
    folder = robot_dir(name_or_path)
    try:
        with open(folder / "robot.toml", "rb") as f:
            d = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise RobotError(f"{folder / 'robot.toml'}: TOML syntax error: {e}") from None
    return parse_robot(d, folder, folder.name)


def shipped_robots() -> list[str]:
    return sorted(p.parent.name for p in ROBOTS_DIR.glob("*/robot.toml"))


def load_generated(path) -> dict:
    """robot.json as a dict, with B, p_nom, p_full, beta as numpy arrays."""
    with open(path) as f:
        g = json.load(f)
    for k in ("B", "p_nom", "p_nom_f32", "p_full"):
        g[k] = np.array(g[k], dtype=float)
    return g


def resolve_per_param(v, names: list[str], key: str) -> np.ndarray:
    """A dp / dp_rel value from robot.toml as one number per base parameter (names = robot.json param_names)."""
    if isinstance(v, dict):
        for n in v:
            if n not in names:
                raise RobotError(f"uncertainty.{key}.{n}: not a base parameter (names: {', '.join(names)})")
        missing = [n for n in names if n not in v]
        if missing:
            raise RobotError(f"uncertainty.{key}: missing base parameters {', '.join(missing)}")
        return np.array([v[n] for n in names])
    if isinstance(v, list):
        if len(v) != len(names):
            raise RobotError(f"uncertainty.{key}: {len(v)} values for {len(names)} base parameters")
        return np.array(v, dtype=float)
    return np.full(len(names), float(v))

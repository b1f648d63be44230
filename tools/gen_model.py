#!/usr/bin/env python3
"""gen_model.py - derive the PUMA 560 (joints 1-3) model symbolically and emit it as C99 float code.

    tools/gen_model.py            regenerate firmware/core/thmb_model_gen.{c,h} and test/eigen/puma_links_gen.h
    tools/gen_model.py --check    regenerate into a temporary folder and diff; exit 1 on any difference
    tools/gen_model.py --stats    print the FLOP counts and the simplified regressor, write nothing

Derivation (docs/model.md):
  1. Link parameters come from host/thmb_host/data/puma560_akb.toml through thmb_host.puma (the only table).
  2. Lagrange's equations with link-frame (origin) parameters XXi..Mi as symbols. Everything is written in
     frame 1 (joint 1's axis is vertical, so q1 drops out): link 2 turns by q2, link 3 by q2 + q3 (axes 2 and
     3 are parallel), so the kinematics needs only s2 c2 s23 c23.
  3. The regressor column of a base parameter is the column of the link parameter it keeps (coefficient 1 in
     Khalil's regrouping): ZZ1 XX2 XZ2 ZZ2 MX2 MY2 XX3 ZZ3 MY3. Ia3 gives tau0 = [0, 0, Ia3*qdd3].
     The generator checks numerically that sum_k phi_k Y_k(phi) == Y_base * base_params(phi) for random link
     parameters phi (with the dropped products zero), i.e. that the regrouping formulas and the symbolic
     dynamics agree.
  4. Each entry is simplified (angle-sum identities c2*c23 + s2*s23 = c3, c2*s23 - s2*c23 = s3, Pythagoras,
     qd23 = qd2 + qd3), then common subexpressions are eliminated (sympy.cse) and the result is printed as
     C99 float code by the small printer below, which also counts the FLOPs it emits.
  5. M(q) = sum_k p_k dY_k/dqdd + Ia3 e3 e3^T and N(q, qd) = Y(q, qd, 0) p, from the same expressions.

The output has no timestamp: regenerating on the same inputs is byte-identical (`--check` relies on it).
"""
from __future__ import annotations

import argparse
import difflib
import random
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))
from thmb_host import puma  # noqa: E402  (after the path set-up)

OUT_C = Path("firmware/core/thmb_model_gen.c")
OUT_H = Path("firmware/core/thmb_model_gen.h")
OUT_EIGEN = Path("test/eigen/puma_links_gen.h")
#: What this tool writes: the Eigen oracle's link table. OUT_C / OUT_H are no longer files of the tree: the core's
#: model is robots/<name>/gen/ (tools/gen_robot.py, which takes the PUMA-3's issue-14 extras and tables from
#: generate() here, so the paper's set-up keeps these expressions bit for bit).
WRITTEN = (OUT_EIGEN,)

NJ = 3
NP = len(puma.PARAM_NAMES)

# ---- symbols -----------------------------------------------------------------------------------------------
s2, c2, s3, c3, s23, c23 = sp.symbols("s2 c2 s3 c3 s23 c23")
TRIG = (s2, c2, s3, c3, s23, c23)
QD = sp.symbols("qd1:4")
QDD = sp.symbols("qdd1:4")
QD23, QDD23 = sp.symbols("qd23 qdd23")          # qd2 + qd3, qdd2 + qdd3 (the absolute rates of link 3)
PS = sp.symbols("p0:9")                          # the 9 base parameters, C p[0..8]
NX = len(puma.EXTRA_NAMES)                       # out-of-span parameters of a payload on link 3
PX = sp.symbols(f"px0:{NX}")                     # their values, C px[0..3]
PHI = {f"{k}{i}": sp.Symbol(f"{k}{i}") for i in range(1, NJ + 1) for k in puma.KHALIL}


def rat(x: float) -> sp.Rational:
    """Exact rational of a table number as written (0.2435 -> 487/2000), so no float noise enters."""
    return sp.Rational(repr(float(x)))


def sc_deg(deg: float) -> tuple[sp.Expr, sp.Expr]:
    s, c = puma.sin_cos_deg(deg)
    return rat(s), rat(c)


def rot_x(S, C) -> sp.Matrix:
    return sp.Matrix([[1, 0, 0], [0, C, -S], [0, S, C]])


def rot_z(s, c) -> sp.Matrix:
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


# ---- 1-3: the symbolic dynamics ----------------------------------------------------------------------------
def ddt(f: sp.Expr) -> sp.Expr:
    """Time derivative of f(s2, c2, s23, c23, qd): d(s2)/dt = c2 qd2, d(s23)/dt = c23 (qd2 + qd3), ..."""
    qd23 = QD[1] + QD[2]
    return (sp.diff(f, s2) * c2 * QD[1] - sp.diff(f, c2) * s2 * QD[1]
            + (sp.diff(f, s23) * c23 - sp.diff(f, c23) * s23) * qd23
            + sum(sp.diff(f, QD[j]) * QDD[j] for j in range(NJ)))


def ddq(f: sp.Expr, j: int) -> sp.Expr:
    """Partial derivative of f(s2, c2, s23, c23) with respect to q_{j+1} (f does not depend on q1)."""
    if j == 0:
        return sp.Integer(0)
    r = sp.diff(f, s23) * c23 - sp.diff(f, c23) * s23
    if j == 1:
        r += sp.diff(f, s2) * c2 - sp.diff(f, c2) * s2
    return r


def check_structure() -> None:
    L = puma.LINKS
    g = [float(x) for x in puma.G0]
    if L[0]["alpha_deg"] != 0.0 or L[0]["a"] != 0.0 or g[0] != 0.0 or g[1] != 0.0:
        raise SystemExit("gen_model: the derivation assumes joint 1 at the base origin, parallel to gravity")
    if L[2]["alpha_deg"] != 0.0:
        raise SystemExit("gen_model: the derivation assumes joints 2 and 3 parallel (alpha_2 = 0)")


def derive_tau() -> list[sp.Expr]:
    """tau_i (expanded, linear in the link parameters PHI) from Lagrange's equations, gravity included."""
    check_structure()
    L = puma.LINKS
    S1, C1 = sc_deg(L[1]["alpha_deg"])
    Rx1 = rot_x(S1, C1)
    R = [sp.eye(3), Rx1 * rot_z(s2, c2), Rx1 * rot_z(s23, c23)]          # R_1i: frame i in frame 1
    p12 = sp.Matrix([rat(L[1]["a"]), 0, 0]) + Rx1 * sp.Matrix([0, 0, rat(L[1]["d"])])
    p23 = sp.Matrix([rat(L[2]["a"]), 0, 0]) + sp.Matrix([0, 0, rat(L[2]["d"])])
    po = [sp.zeros(3, 1), p12, p12 + R[1] * p23]                          # origin i in frame 1
    w1 = sp.Matrix([0, 0, QD[0]])                                          # frame 1's angular velocity
    w = [w1, R[1].T * w1 + sp.Matrix([0, 0, QD[1]]), R[2].T * w1 + sp.Matrix([0, 0, QD[1] + QD[2]])]
    g0 = sp.Matrix([rat(x) for x in puma.G0])                              # along z1 = z0
    T = sp.Integer(0)
    U = sp.Integer(0)
    for i in range(NJ):
        v = R[i].T * (po[i].applyfunc(ddt) + w1.cross(po[i]))             # origin velocity, frame i
        t_i, u_i = link_energy(PHI, str(i + 1), v, w[i], po[i], R[i], g0)
        T += t_i
        U += u_i
    lag = sp.expand(T - U)
    return [sp.expand(ddt(sp.diff(lag, QD[j])) - ddq(lag, j)) for j in range(NJ)]


def link_energy(phi: dict, k: str, v, w, po, R, g0):
    """(T, U) of link k with origin parameters phi["XXk"] .. phi["Mk"]: kinetic energy 1/2 m v.v + v.(w x ms)
    + 1/2 w.J w (v: origin velocity, w: angular velocity, both in the link frame), potential -g0.(m po + R ms)
    (po, R: origin and orientation in the frame g0 is written in). Also used by tools/gen_robot.py."""
    ms = sp.Matrix([phi["MX" + k], phi["MY" + k], phi["MZ" + k]])
    J = sp.Matrix([[phi["XX" + k], phi["XY" + k], phi["XZ" + k]],
                   [phi["XY" + k], phi["YY" + k], phi["YZ" + k]],
                   [phi["XZ" + k], phi["YZ" + k], phi["ZZ" + k]]])
    T = (sp.Rational(1, 2) * phi["M" + k] * (v.T * v)[0] + (v.T * w.cross(ms))[0]
         + sp.Rational(1, 2) * (w.T * J * w)[0])
    return T, -(g0.T * (phi["M" + k] * po + R * ms))[0]


# ---- 4: simplification -------------------------------------------------------------------------------------
_RULES = [
    (c2 * c23, c3 - s2 * s23), (s2 * s23, c3 - c2 * c23),
    (c2 * s23, s3 + s2 * c23), (s2 * c23, c2 * s23 - s3),
    (s2 ** 2, 1 - c2 ** 2), (c2 ** 2, 1 - s2 ** 2),
    (s23 ** 2, 1 - c23 ** 2), (c23 ** 2, 1 - s23 ** 2),
]


def _ops(e: sp.Expr) -> int:
    return flops(e)


def _reduce_trig(c: sp.Expr, rules=None) -> sp.Expr:
    """Greedy: apply an identity (of rules, default _RULES) while it lowers the FLOP count of the trig polynomial c."""
    best = sp.expand(c)
    improved = True
    while improved:
        improved = False
        for old, new in (_RULES if rules is None else rules):
            cand = sp.expand(best.subs(old, new))
            if _ops(cand) < _ops(best):
                best, improved = cand, True
    return best


def _by_monomials(e: sp.Expr, gens, reduce=None) -> sp.Expr:
    """Collect e over monomials of gens (rates, parameters), reducing each trig coefficient (reduce, default
    _reduce_trig)."""
    reduce = _reduce_trig if reduce is None else reduce
    e = sp.expand(e)
    if e == 0:
        return e
    poly = sp.Poly(e, *gens)
    terms = []
    for mon, coef in sorted(poly.terms(), key=lambda t: t[0]):
        m = sp.Mul(*[g ** k for g, k in zip(gens, mon)])
        terms.append(m * reduce(coef))
    return sp.Add(*terms)


def const_symbol(r: sp.Rational) -> sp.Symbol:
    """A constant |r| != 1 as an atom, so that factoring and CSE never split it (0.8636 -> 8636 * 0.0001)."""
    return sp.Symbol(f"K_{r.p}_{r.q}", positive=True)


def const_value(name: str) -> float:
    _, p, q = name.split("_")
    return float(sp.Rational(int(p), int(q)))


def atomize(e: sp.Expr) -> sp.Expr:
    """Replace every numeric coefficient c (|c| != 1, not an exponent) by sign(c) * const_symbol(|c|)."""
    if e.is_Rational:
        if abs(e) == 1 or e == 0:
            return e
        return (-1 if e < 0 else 1) * const_symbol(abs(e))
    if isinstance(e, sp.Pow):
        return sp.Pow(atomize(e.base), e.exp)
    if isinstance(e, (sp.Add, sp.Mul)):
        return e.func(*[atomize(a) for a in e.args])
    if e.is_Number:
        raise ValueError(f"non-rational constant {e}")
    return e


def _factor_forms(e: sp.Expr, trig=TRIG) -> sp.Expr:
    """The cheapest of a few equivalent forms of e (as printed), numbers kept as atoms; trig: the trig symbols."""
    e = atomize(e)
    ex = sp.expand(e)
    cands = [e, ex, sp.collect(ex, trig), sp.factor_terms(e), sp.factor_terms(sp.collect(ex, trig))]
    return min(cands, key=lambda x: (_ops(x), sp.srepr(x)))


def simplify(e: sp.Expr, gens) -> sp.Expr:
    """Simplify e (polynomial in trig, rates QD/QDD and parameters) for code generation."""
    e = sp.expand(e)
    if e == 0:
        return e
    # form A: in qd3, qdd3; form B: in qd23 = qd2 + qd3, qdd23 = qdd2 + qdd3
    a = _by_monomials(e, [g for g in gens])
    gens_b = [QD23 if g == QD[2] else QDD23 if g == QDD[2] else g for g in gens]
    eb = sp.expand(e.subs({QD[2]: QD23 - QD[1], QDD[2]: QDD23 - QDD[1]}))
    b = _by_monomials(eb, gens_b)
    a, b = _factor_forms(a), _factor_forms(b)
    return min((a, b), key=lambda x: (_ops(x), sp.srepr(x)))


# ---- 5: the model ------------------------------------------------------------------------------------------
def derive() -> dict:
    t0 = time.perf_counter()
    tau = derive_tau()
    phi_syms = list(PHI.values())
    # full regressor columns of the kept link parameters (tau is linear in PHI)
    ycols = [[sp.expand(sp.diff(tau[i], PHI[k])) for k in puma.KEPT] for i in range(NJ)]
    check_regrouping(tau, ycols)
    # out-of-span columns: the link-3 parameters a payload makes non-zero that the base set cannot express
    xcols = [[sp.expand(sp.diff(tau[i], PHI[k])) for k in puma.EXTRA_NAMES] for i in range(NJ)]
    check_payload_map(tau, ycols, xcols)
    rates = list(QD) + list(QDD)
    Y = [[simplify(ycols[i][j], rates) for j in range(NP)] for i in range(NJ)]
    Yx = [[simplify(xcols[i][j], rates) for j in range(NX)] for i in range(NJ)]
    # M(q) = sum_k p_k dY_k/dqdd (+ Ia3 on M33, added in the emitted code); upper triangle
    Mx = {}
    for i in range(NJ):
        for j in range(i, NJ):
            e = sum(PS[k] * sp.diff(ycols[i][k], QDD[j]) for k in range(NP))
            Mx[(i, j)] = simplify(e, list(PS))
    # N(q, qd) = Y(q, qd, 0) p
    zero_qdd = {a: 0 for a in QDD}
    Nx = [simplify(sum(PS[k] * ycols[i][k].subs(zero_qdd) for k in range(NP)), list(QD) + list(PS))
          for i in range(NJ)]
    # the out-of-span columns' inertia, upper triangle
    Mxx = {}
    for i in range(NJ):
        for j in range(i, NJ):
            Mxx[(i, j)] = simplify(sum(PX[k] * sp.diff(xcols[i][k], QDD[j]) for k in range(NX)), list(PX))
    # their bias (Coriolis, centripetal, gravity): Yx(q, qd, 0) px
    Nxx = [simplify(sum(PX[k] * xcols[i][k].subs(zero_qdd) for k in range(NX)), list(QD) + list(PX))
           for i in range(NJ)]
    check_simplified(ycols, Y, Mx, Nx)
    check_simplified_x(xcols, Yx, Mxx, Nxx)
    return {"Y": Y, "M": Mx, "N": Nx, "Yx": Yx, "Mx": Mxx, "Nx": Nxx, "tau": tau, "ycols": ycols, "xcols": xcols,
            "phi": phi_syms, "seconds": time.perf_counter() - t0}


def _trig_subs(rng: random.Random) -> dict:
    q2, q3 = rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi)
    return {s2: np.sin(q2), c2: np.cos(q2), s3: np.sin(q3), c3: np.cos(q3),
            s23: np.sin(q2 + q3), c23: np.cos(q2 + q3)}


def deatomize(e: sp.Expr) -> sp.Expr:
    """Inverse of atomize(): constant atoms back to exact rationals."""
    return e.xreplace({s: sp.Rational(*map(int, s.name.split("_")[1:]))
                       for s in e.free_symbols if s.name.startswith("K_")})


def _num(e: sp.Expr, subs: dict) -> float:
    return float(deatomize(e).xreplace(subs))


def _rate_subs(rng: random.Random) -> dict:
    d = {a: rng.uniform(-3, 3) for a in QD}
    d.update({a: rng.uniform(-10, 10) for a in QDD})
    d[QD23] = d[QD[1]] + d[QD[2]]
    d[QDD23] = d[QDD[1]] + d[QDD[2]]
    return d


def check_regrouping(tau, ycols) -> None:
    """sum_k phi_k Y_k == Y_kept . base_params(phi) for random link parameters phi (dropped terms zero)."""
    rng = random.Random(1)
    zero = set(puma.DROPPED) | {"XY3", "XZ3", "MX3"}
    for _ in range(5):
        phi = {k: (0.0 if k in zero else rng.uniform(-1, 1)) for k in PHI}
        for k in PHI:
            if k.startswith("M") and k[1:].isdigit():
                phi[k] = rng.uniform(0.5, 5)
        origin = dict(phi)
        origin.update({"Ia1": 0.0, "Ia2": 0.0, "Ia3": 0.0})
        b = puma.base_params(origin)
        subs = _trig_subs(rng) | _rate_subs(rng) | {PHI[k]: v for k, v in phi.items()}
        for i in range(NJ):
            full = _num(tau[i], subs)
            red = sum(b[j] * _num(ycols[i][j], subs) for j in range(NP))
            if abs(full - red) > 1e-9 * max(1.0, abs(full)):
                raise SystemExit(f"gen_model: regrouping check failed, joint {i + 1}: {full} vs {red}")


def check_payload_map(tau, ycols, xcols) -> None:
    """The payload map (thmb_host.puma.payload_map(), from the regrouping) against the dynamics: the torque of
    link 3's full parameters equals Y_base B_base + Y_x B_x at random states, and with random link parameters
    (XY2, YZ2 zero) sum_k phi_k Y_k == Y_base . base(phi) + Y_x . (MX3, XY3, XZ3, YZ3)."""
    rng = random.Random(3)
    B = puma.payload_map()
    for _ in range(5):
        subs = _trig_subs(rng) | _rate_subs(rng)
        yb = [[_num(ycols[i][j], subs) for j in range(NP)] + [_num(xcols[i][j], subs) for j in range(NX)]
              for i in range(NJ)]
        for k, name in enumerate(puma.KHALIL):
            col = [_num(sp.diff(tau[i], PHI[f"{name}3"]), subs) for i in range(NJ)]
            red = [sum(yb[i][j] * B[j, k] for j in range(NP + NX)) for i in range(NJ)]
            for i in range(NJ):
                if abs(col[i] - red[i]) > 1e-9 * max(1.0, abs(col[i])):
                    raise SystemExit(f"gen_model: payload map check failed, {name}3, joint {i + 1}")
        phi = {k: (0.0 if k in ("XY2", "YZ2") else rng.uniform(-1, 1)) for k in PHI}
        for k in PHI:
            if k.startswith("M") and k[1:].isdigit():
                phi[k] = rng.uniform(0.5, 5)
        origin = dict(phi)
        origin.update({"Ia1": 0.0, "Ia2": 0.0, "Ia3": 0.0})
        b = puma.extended_params(origin)
        subs2 = subs | {PHI[k]: v for k, v in phi.items()}
        for i in range(NJ):
            full = _num(tau[i], subs2)
            red = (sum(b[j] * _num(ycols[i][j], subs2) for j in range(NP))
                   + sum(b[NP + j] * _num(xcols[i][j], subs2) for j in range(NX)))
            if abs(full - red) > 1e-9 * max(1.0, abs(full)):
                raise SystemExit(f"gen_model: extended regrouping check failed, joint {i + 1}: {full} vs {red}")


def check_simplified_x(xcols, Yx, Mxx, Nxx) -> None:
    """The simplified out-of-span columns, their inertia and bias equal the raw ones at random states."""
    rng = random.Random(4)
    for _ in range(20):
        subs = _trig_subs(rng) | _rate_subs(rng) | {p: rng.uniform(-2, 2) for p in PX}
        for i in range(NJ):
            for j in range(NX):
                a, b = _num(xcols[i][j], subs), _num(Yx[i][j], subs)
                if abs(a - b) > 1e-9 * max(1.0, abs(a)):
                    raise SystemExit(f"gen_model: simplification changed Yx[{i}][{j}]")
            for j in range(i, NJ):
                m_raw = sum(subs[PX[k]] * _num(sp.diff(xcols[i][k], QDD[j]), subs) for k in range(NX))
                if abs(m_raw - _num(Mxx[(i, j)], subs)) > 1e-9 * max(1.0, abs(m_raw)):
                    raise SystemExit(f"gen_model: simplification changed Mx[{i}][{j}]")
            n_raw = sum(subs[PX[k]] * _num(xcols[i][k], subs | {a: 0.0 for a in QDD}) for k in range(NX))
            if abs(n_raw - _num(Nxx[i], subs)) > 1e-9 * max(1.0, abs(n_raw)):
                raise SystemExit(f"gen_model: simplification changed Nx[{i}]")


def check_simplified(ycols, Y, Mx, Nx) -> None:
    """The simplified expressions equal the raw ones at random states and parameters."""
    rng = random.Random(2)
    for _ in range(20):
        subs = _trig_subs(rng) | _rate_subs(rng) | {p: rng.uniform(-2, 2) for p in PS}
        for i in range(NJ):
            for j in range(NP):
                a, b = _num(ycols[i][j], subs), _num(Y[i][j], subs)
                if abs(a - b) > 1e-9 * max(1.0, abs(a)):
                    raise SystemExit(f"gen_model: simplification changed Y[{i}][{j}]")
            n_raw = sum(subs[PS[k]] * _num(ycols[i][k], subs | {a: 0.0 for a in QDD}) for k in range(NP))
            if abs(n_raw - _num(Nx[i], subs)) > 1e-9 * max(1.0, abs(n_raw)):
                raise SystemExit(f"gen_model: simplification changed N[{i}]")
            for j in range(i, NJ):
                m_raw = sum(subs[PS[k]] * _num(sp.diff(ycols[i][k], QDD[j]), subs) for k in range(NP))
                if abs(m_raw - _num(Mx[(i, j)], subs)) > 1e-9 * max(1.0, abs(m_raw)):
                    raise SystemExit(f"gen_model: simplification changed M[{i}][{j}]")


# ---- C printer with FLOP count -----------------------------------------------------------------------------
def c_float(v: float) -> str:
    """Shortest decimal that reads back as the same float32, with an f suffix (0.8636f, 9.81f, 2.0f)."""
    s = np.format_float_positional(np.float32(v), unique=True, trim="0")
    if "e" not in s and len(s) > 16:
        s = np.format_float_scientific(np.float32(v), unique=True, trim="0")
    return s + "f"


class CPrinter:
    """Prints a polynomial sympy expression as C float arithmetic and counts the operations it prints.

    Counting rule: an n-term sum is n-1 add/sub; an n-factor product (x**2 written x*x) is n-1 mul; a leading
    minus that cannot become a subtraction is one neg. Those are exactly the operators in the emitted text.
    """

    def __init__(self, names: dict):
        self.names = names
        self.mul = self.add = self.neg = 0

    @property
    def flops(self) -> int:
        return self.mul + self.add + self.neg

    def expr(self, e: sp.Expr) -> str:
        neg, body = self._signed(e)
        if neg:
            self.neg += 1
            return f"-{self._group(body)}"
        return body

    @staticmethod
    def _group(txt: str) -> str:
        """Parenthesise an operand that is itself an operation (MISRA C:2012 rule 12.1: explicit precedence)."""
        return f"({txt})" if ("*" in txt or " " in txt) else txt

    def _signed(self, e: sp.Expr) -> tuple[bool, str]:
        """(negative, text of |e|) so that sums can turn a negative term into a subtraction."""
        if isinstance(e, sp.Add):
            terms = sorted(e.args, key=lambda t: (self._is_neg(t), sp.default_sort_key(t)))
            first = terms[0]
            neg0, txt = self._signed(first)
            if neg0:
                self.neg += 1
                txt = f"-{self._group(txt)}"
            out = txt if neg0 else self._group(txt)
            for t in terms[1:]:
                neg, txt = self._signed(t)
                self.add += 1
                out += f" - {self._group(txt)}" if neg else f" + {self._group(txt)}"
            return False, out
        if isinstance(e, sp.Mul):
            coef, rest = e.as_coeff_Mul()
            neg = coef < 0
            coef = -coef if neg else coef
            factors = []
            if coef != 1:
                factors.append(c_float(float(coef)))
            for f in sp.Mul.make_args(rest):
                base, ex = f.as_base_exp()
                if ex.is_Integer and int(ex) > 1:
                    factors.extend([self._atom(base)] * int(ex))
                else:
                    factors.append(self._atom(f))
            self.mul += len(factors) - 1
            return neg, "*".join(factors)
        if isinstance(e, sp.Pow):
            base, ex = e.as_base_exp()
            if not (ex.is_Integer and int(ex) > 1):
                raise ValueError(f"unsupported power {e}")
            self.mul += int(ex) - 1
            return False, "*".join([self._atom(base)] * int(ex))
        if e.is_Number:
            v = float(e)
            return v < 0, c_float(abs(v))
        if isinstance(e, sp.Symbol):
            if e.name.startswith("K_"):
                return False, c_float(const_value(e.name))
            return False, self.names.get(e.name, e.name)
        raise ValueError(f"unsupported expression {e!r}")

    def _atom(self, f: sp.Expr) -> str:
        neg, txt = self._signed(f)
        if neg:
            self.neg += 1
            return f"(-{self._group(txt)})"
        return f"({txt})" if isinstance(f, sp.Add) else txt

    @staticmethod
    def _is_neg(t: sp.Expr) -> bool:
        if t.is_Number:
            return bool(t < 0)
        if isinstance(t, sp.Mul):
            return bool(t.as_coeff_Mul()[0] < 0)
        return False


def flops(e: sp.Expr) -> int:
    p = CPrinter({})
    p.expr(e)
    return p.flops


# ---- emission ----------------------------------------------------------------------------------------------
SYM_C = {"s2": "s2", "c2": "c2", "s3": "s3", "c3": "c3", "s23": "s23", "c23": "c23",
         "qd1": "qd1", "qd2": "qd2", "qd3": "qd3", "qdd1": "qdd1", "qdd2": "qdd2", "qdd3": "qdd3",
         "qd23": "qd23", "qdd23": "qdd23"}

LOADS = {
    "s2": "t->s2", "c2": "t->c2", "s3": "t->s3", "c3": "t->c3", "s23": "t->s23", "c23": "t->c23",
    "qd1": "qd[0]", "qd2": "qd[1]", "qd3": "qd[2]", "qdd1": "qdd[0]", "qdd2": "qdd[1]", "qdd3": "qdd[2]",
}
for _k in range(NP):
    LOADS[f"p{_k}"] = f"p[{_k}]"
for _k in range(NX):
    LOADS[f"px{_k}"] = f"px[{_k}]"


RATE_LOADS = (("qd23", "qd[1] + qd[2]", 1), ("qdd23", "qdd[1] + qdd[2]", 1))


_C_IDENT = re.compile(r"\b[A-Za-z_]\w*\b")
_C_DEF = re.compile(r"\s*const float (\w+) = (.*);$")
_C_COPY = re.compile(r"\s*\w+(\[\d+\])+ = \w+(\[\d+\])+;$")   # a mirror: M[j][i] = M[i][j];
_C_OUT = re.compile(r"\s*\w+\[(\d+)\](?:\[(\d+)\])?")


def schedule(body: list[str]) -> list[str]:
    """The statements of a generated straight-line function, reordered so that fewer values are live at once.

    body: the lines between the braces, each `const float NAME = RHS;` (a load or an intermediate) or an output
    store `LHS = RHS;`; the mirrors `A[j][i] = A[i][j];` stay last. Only the order of statements changes, never a
    statement: each value is still computed by the same operations from the same operands, so the results are
    the same bits. Why: SymPy's CSE puts every intermediate in dependency order ahead of all the stores, and GCC
    keeps that order on the Cortex-M4 (no pre-allocation scheduling), so a six-joint regressor kept over 100
    values live and spilled a quarter of its instructions to the stack.

    Order: the stores column by column (Y's columns are its parameters, whose entries share one link's
    expressions), then a greedy list schedule: of the statements whose operands are all computed, the one that
    ends the most live ranges less the one it starts; ties by the depth-first order from the stores with the
    operand that needs more registers (its Sethi-Ullman number) first."""
    tail = [l for l in body if _C_COPY.match(l)]
    st = [l for l in body if l.strip() and not _C_COPY.match(l)]
    name = []
    for l in st:
        m = _C_DEF.match(l)
        name.append(m.group(1) if m else None)
    at = {n: i for i, n in enumerate(name) if n}
    # a statement reads the values named before it (the input is in dependency order; `t->s2` in the load of s2
    # names a member, not the value itself)
    deps = [list(dict.fromkeys(at[x] for x in _C_IDENT.findall(l.split("=", 1)[1]) if at.get(x, i) < i))
            for i, l in enumerate(st)]
    need = [0] * len(st)
    for i in range(len(st)):                     # operands come before their users in the input order
        ns = sorted((need[d] for d in deps[i]), reverse=True)
        need[i] = max([1] + [v + k for k, v in enumerate(ns)])

    def out_key(i):
        m = _C_OUT.match(st[i])
        return (int(m.group(2) or 0), int(m.group(1)), i) if m else (0, 0, i)
    rank = {}
    for o in sorted((i for i in range(len(st)) if name[i] is None), key=out_key):
        stack = [(o, None)]
        while stack:                             # depth-first, iterative
            i, it = stack.pop()
            if it is None:
                if i in rank:
                    continue
                it = iter(sorted((d for d in deps[i] if d not in rank), key=lambda d: (-need[d], d)))
            nxt = next(it, None)
            if nxt is None:
                rank[i] = len(rank)
            else:
                stack.append((i, it))
                if nxt not in rank:
                    stack.append((nxt, None))
    users = [[] for _ in st]
    for i, d in enumerate(deps):
        for j in d:
            users[j].append(i)
    left = [len(u) for u in users]               # users not yet emitted
    wait = [len(d) for d in deps]                # operands not yet emitted
    ready = {i for i in range(len(st)) if wait[i] == 0}
    out = []
    while ready:
        i = min(ready, key=lambda k: (-(sum(1 for j in deps[k] if left[j] == 1) - (name[k] is not None)),
                                      rank.get(k, len(st) + k)))
        ready.remove(i)
        out.append(st[i])
        for j in deps[i]:
            left[j] -= 1
        for u in users[i]:
            wait[u] -= 1
            if wait[u] == 0:
                ready.add(u)
    if len(out) != len(st):
        raise SystemExit("gen_model: schedule: a statement reads a value that is never computed")
    return out + tail


def emit_function(sig: str, doc: str, outputs: list[tuple[str, sp.Expr]], extra: dict | None = None,
                  loads: dict | None = None, rate_loads=RATE_LOADS, tail: str = ""):
    """C body for the assignments `outputs` (lvalue, expr) after CSE. Returns (text, printer).

    loads: symbol name -> C source of its value, emitted (when used) in this order; rate_loads: (name, C sum,
    number of additions) after them; tail: lines before the closing brace. The defaults are this PUMA model's
    (tools/gen_robot.py passes a robot's)."""
    loads = LOADS if loads is None else loads
    exprs = [e for _, e in outputs]
    repl, red = sp.cse(exprs, symbols=sp.numbered_symbols("x"), optimizations="basic", order="canonical")
    used = set()
    for _, v in repl:
        used |= {s.name for s in v.free_symbols}
    for e in red:
        used |= {s.name for s in e.free_symbols}
    pr = CPrinter({})
    lines = [f"/* {doc} */", sig, "{"]
    for name in loads:
        if name in used:
            lines.append(f"    const float {name} = {loads[name]};")
    for name, src, nadd in rate_loads:
        if name in used:
            lines.append(f"    const float {name} = {src};")
            pr.add += nadd
    for sym, val in repl:
        lines.append(f"    const float {sym.name} = {pr.expr(val)};")
    for (lhs, _), e in zip(outputs, red):
        txt = pr.expr(e)
        if extra and lhs in extra:
            txt = f"{txt} + {extra[lhs]}" if txt != "0.0f" else extra[lhs]
            pr.add += 0 if txt == extra[lhs] else 1
        lines.append(f"    {lhs} = {txt};")
    if tail:
        lines.extend(tail.split("\n"))
    return "\n".join(lines[:3] + schedule(lines[3:]) + ["}"]), pr


def zero_if_empty(e):
    return sp.Integer(0) if e == 0 else e


# ---- |dM/dp|: the entrywise bound of M(p + delta) - M(p) for |delta| <= w (issue 14) ------------------------
def emit_dabs(name: str, doc: str, cols, nparam: int, wname: str):
    """C function A_lk = sum_j w_j |d M_lk / d p_j (q)| for the parameter columns cols[i][j] (rows i)."""
    pr = CPrinter({})
    used = set()
    rows = []
    for i in range(NJ):
        for k in range(i, NJ):
            terms = []
            for j in range(nparam):
                g = _reduce_trig(sp.expand(sp.diff(cols[i][j], QDD[k])))
                if g == 0:
                    continue
                coef, rest = g.as_coeff_Mul()
                coef = abs(coef)
                txt = f"{wname}[{j}]"
                if coef != 1:
                    txt = f"({c_float(float(coef))}*{txt})"
                    pr.mul += 1
                if rest != 1:
                    used |= {x.name for x in rest.free_symbols}
                    body = pr.expr(atomize(rest))
                    nonneg = all(isinstance(f, sp.Pow) and f.exp % 2 == 0 for f in sp.Mul.make_args(rest))
                    if not nonneg:
                        body = f"fabsf({body})"
                    txt = f"{txt}*{CPrinter._group(body) if nonneg else body}"
                    pr.mul += 1
                terms.append(txt)
            if terms:
                pr.add += len(terms) - 1
            if len(terms) > 1:   # MISRA 12.1: each product of a sum in parentheses (the sum's order is unchanged)
                terms = [f"({t})" if "*" in t and not (t.startswith("(") and t.count("(") == 1) else t
                         for t in terms]
            rows.append((i, k, " + ".join(terms) if terms else "0.0f"))
    lines = [f"/* {doc} */",
             f"void {name}(const thmb_trig_t *t, const float {wname}[{'THMB_NP' if nparam == NP else 'THMB_NX'}], "
             "float A[THMB_NJ][THMB_NJ])", "{"]
    for n in ("s2", "c2", "s3", "c3", "s23", "c23"):
        if n in used:
            lines.append(f"    const float {n} = t->{n};")
    for i, k, txt in rows:
        lines.append(f"    A[{i}][{k}] = {txt};")
    for i in range(NJ):
        for k in range(i + 1, NJ):
            lines.append(f"    A[{k}][{i}] = A[{i}][{k}];")
    lines.append("}")
    return "\n".join(lines), pr


# ---- sensitivity bounds of the model, the tables thmb_init() combines (docs/method.md section 4.3) -----------
GRID = 5
PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))     # Coriolis coefficients G_l,jk, N - g = sum G qd_j qd_k


def _entities(col) -> dict:
    """The trig polynomials of one parameter column col[l]: M[l][k], g[l], G[l][pair]."""
    zero_qd = {a: 0 for a in QD}
    zero_qdd = {a: 0 for a in QDD}
    M = [[sp.expand(sp.diff(col[l], QDD[k])) for k in range(NJ)] for l in range(NJ)]
    g = [sp.expand(col[l].xreplace(zero_qd | zero_qdd)) for l in range(NJ)]
    G = []
    for l in range(NJ):
        c = sp.Poly(sp.expand(col[l].xreplace(zero_qdd) - g[l]), *QD)
        row = []
        for j, k in PAIRS:
            mono = [0] * NJ
            mono[j] += 1
            mono[k] += 1
            row.append(c.coeff_monomial(tuple(mono)))
        G.append(row)
    return {"M": M, "g": g, "G": G}


def _grid_angles():
    a = np.arange(GRID) * 2.0 * np.pi / GRID
    return np.meshgrid(a, a, indexing="ij")


def _sample(e, q2, q3) -> np.ndarray:
    f = sp.lambdify(TRIG, deatomize(sp.sympify(e)), "numpy")
    v = f(np.sin(q2), np.cos(q2), np.sin(q3), np.cos(q3), np.sin(q2 + q3), np.cos(q2 + q3))
    return np.broadcast_to(np.asarray(v, dtype=float), q2.shape).copy()


def _fourier(smp: np.ndarray) -> np.ndarray:
    """Coefficients c_mn (index m mod 5, n mod 5) of the degree-2 trigonometric polynomial with these samples."""
    return np.fft.fft2(smp) / float(GRID * GRID)


_FREQ = np.array([0, 1, 2, -2, -1])
_ORDER = np.abs(_FREQ)[:, None] + np.abs(_FREQ)[None, :]


def _check_degree(e, c: np.ndarray, rng) -> None:
    """The 5x5 coefficients reproduce e at random angles: e is of degree <= 2 in q2 and in q3."""
    q2 = np.array([rng.uniform(-np.pi, np.pi) for _ in range(12)])
    q3 = np.array([rng.uniform(-np.pi, np.pi) for _ in range(12)])
    exact = _sample(e, q2, q3)
    ph = np.exp(1j * (_FREQ[:, None, None] * q2[None, None, :] + _FREQ[None, :, None] * q3[None, None, :]))
    rec = np.real(np.sum(c[:, :, None] * ph, axis=(0, 1)))
    scale = max(1.0, float(np.abs(exact).max()))
    if not np.all(np.abs(rec - exact) <= 1e-9 * scale):
        raise SystemExit(f"gen_model: a model entry is not of degree <= 2 in q2, q3 (5x5 DFT does not reproduce it): {e}")


def _bounds_of(ent: dict, known_m22: float, rng) -> dict:
    """Real-valued (double) bounds of one parameter set's entities; known_m22 adds a constant to M_22."""
    q2, q3 = _grid_angles()
    out = {k: np.zeros((NJ, NJ)) for k in ("dm", "sm")}
    out.update({k: np.zeros(NJ) for k in ("cm", "hm", "dg", "sg", "dgam", "sgam")})
    pad = {k: np.zeros_like(v) for k, v in out.items()}

    def tb(e, const=0.0):
        smp = _sample(e, q2, q3) + const
        c = _fourier(smp)
        _check_degree(e, _fourier(smp - const), rng)
        mag = np.abs(c)
        return {"s": mag.sum(), "d": float((_ORDER * mag).sum()), "c00": float(c[0, 0].real),
                "h": mag.sum() - abs(c[0, 0]), "amax": float(np.abs(smp).max())}

    for l in range(NJ):
        for k in range(NJ):
            b = tb(ent["M"][l][k], known_m22 if (l == k == NJ - 1) else 0.0)
            out["dm"][l, k], out["sm"][l, k] = b["d"], b["s"]
            pad["dm"][l, k] = pad["sm"][l, k] = b["amax"]
            if l == k:
                c00 = b["c00"]
                if abs(c00) <= 1e-12 * b["amax"]:      # FFT noise of a zero mean: exactly 0, the noise into hm
                    b["h"] += abs(c00)
                    c00 = 0.0
                out["cm"][l], out["hm"][l] = c00, b["h"]
                pad["cm"][l] = pad["hm"][l] = b["amax"]
        b = tb(ent["g"][l])
        out["dg"][l], pad["dg"][l] = b["d"], b["amax"]
        out["sg"][l], pad["sg"][l] = b["s"], b["amax"]
        for e in ent["G"][l]:
            b = tb(e)
            out["dgam"][l] += b["d"]
            out["sgam"][l] += b["s"]
            pad["dgam"][l] = max(pad["dgam"][l], b["amax"])
            pad["sgam"][l] = max(pad["sgam"][l], b["amax"])
    return {"val": out, "pad": pad}


def f32_up(x: float) -> np.float32:
    """The smallest float32 >= x."""
    f = np.float32(x)
    if float(f) < x:
        f = np.nextafter(f, np.float32(np.inf))
    return f


#: Relative and absolute (of the largest sample) pad of every table bound: covers the double FFT's rounding
#: (about 25 x 2^-53 of the largest sample) with a wide margin.
PAD_REL = 1e-6
PAD_ABS = 1e-9


def round_bounds(b: dict) -> dict:
    """Outward float32 rounding: bounds up (after the pad), cm to nearest with its error moved into hm."""
    v, pd = b["val"], b["pad"]
    out = {}
    for k in ("dm", "sm", "dg", "sg", "dgam", "sgam"):
        out[k] = np.vectorize(lambda x, a: f32_up(x * (1.0 + PAD_REL) + PAD_ABS * a), otypes=[np.float32])(
            v[k], pd[k])
    cm = v["cm"].astype(np.float32)
    err = np.abs(cm.astype(float) - v["cm"])
    out["cm"] = cm
    out["hm"] = np.array([f32_up(v["hm"][l] * (1.0 + PAD_REL) + PAD_ABS * pd["hm"][l] + 2.0 * err[l])
                          for l in range(NJ)], dtype=np.float32)
    return out


def model_bounds(d: dict) -> dict:
    """{"nom": bounds of p = thmb_model_p_akb (float values) with Ia3, "unit": [bounds of e_j, j < NP + NX]}."""
    rng = np.random.default_rng(5)
    cols = [[d["ycols"][i][j] for i in range(NJ)] for j in range(NP)]
    cols += [[d["xcols"][i][j] for i in range(NJ)] for j in range(NX)]
    ents = [_entities(c) for c in cols]
    unit = [round_bounds(_bounds_of(e, 0.0, rng)) for e in ents]
    p_nom = [float(np.float32(x)) for x in puma.P_AKB]
    nom_col = [sp.expand(sum(sp.Rational(p_nom[j]) * cols[j][l] for j in range(NP))) for l in range(NJ)]
    ia3 = float(puma.IA3)
    nb = _bounds_of(_entities(nom_col), ia3, rng)
    nb["val"]["hm"][NJ - 1] += abs(ia3 - float(np.float32(ia3)))   # C's M22 carries float(Ia3)
    return {"nom": round_bounds(nb), "unit": unit}


def _c_arr(a) -> str:
    a = np.asarray(a)
    if a.ndim == 1:
        return "{" + ", ".join(c_float(float(x)) for x in a) + "}"
    return "{" + ", ".join(_c_arr(r) for r in a) + "}"


def bounds_init(b: dict, indent: str) -> str:
    f = ", ".join(f".{k} = {_c_arr(b[k])}" for k in ("dm", "sm", "cm", "hm", "dg", "sg", "dgam", "sgam"))
    return f"{indent}{{{f}}}"


def generate() -> dict[Path, str]:
    d = derive()
    Y, Mx, Nx = d["Y"], d["M"], d["N"]
    f_y, pr_y = emit_function(
        "void thmb_model_gen_regressor(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],\n"
        "                              float Y[THMB_NJ][THMB_NP])",
        "Y(q, qd, qdd), 3x9: Y[i][j] = d tau_i / d p_j.",
        [(f"Y[{i}][{j}]", zero_if_empty(Y[i][j])) for i in range(NJ) for j in range(NP)])
    mouts = []
    for i in range(NJ):
        for j in range(i, NJ):
            mouts.append((f"M[{i}][{j}]", zero_if_empty(Mx[(i, j)])))
    f_m, pr_m = emit_function(
        "void thmb_model_gen_inertia(const thmb_trig_t *t, const float p[THMB_NP], float M[THMB_NJ][THMB_NJ])",
        "M(q) for parameters p, Ia3 included; the lower triangle mirrors the upper.",
        mouts, extra={"M[2][2]": "thmb_model_ia3"})
    mirror = "\n".join(f"    M[{j}][{i}] = M[{i}][{j}];" for i in range(NJ) for j in range(i + 1, NJ))
    f_m = f_m[:-1] + mirror + "\n}"
    f_n, pr_n = emit_function(
        "void thmb_model_gen_bias(const thmb_trig_t *t, const float qd[THMB_NJ], const float p[THMB_NP],\n"
        "                         float N[THMB_NJ])",
        "N(q, qd) = Y(q, qd, 0) p: Coriolis, centripetal and gravity torques.",
        [(f"N[{i}]", zero_if_empty(Nx[i])) for i in range(NJ)])
    f_yx, pr_yx = emit_function(
        "void thmb_model_gen_regressor_x(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],\n"
        "                                float Yx[THMB_NJ][THMB_NX])",
        "Out-of-span columns Yx(q, qd, qdd), 3x4: Yx[i][j] = d tau_i / d px_j (px: MX3 XY3 XZ3 YZ3).",
        [(f"Yx[{i}][{j}]", zero_if_empty(d["Yx"][i][j])) for i in range(NJ) for j in range(NX)])
    mxouts = []
    for i in range(NJ):
        for j in range(i, NJ):
            mxouts.append((f"M[{i}][{j}]", zero_if_empty(d["Mx"][(i, j)])))
    f_mx, pr_mx = emit_function(
        "void thmb_model_gen_inertia_x(const thmb_trig_t *t, const float px[THMB_NX], float M[THMB_NJ][THMB_NJ])",
        "The out-of-span parameters' part of M(q): sum_j px_j d M / d px_j (no known term).",
        mxouts)
    f_mx = f_mx[:-1] + mirror + "\n}"
    f_nx, pr_nx = emit_function(
        "void thmb_model_gen_bias_x(const thmb_trig_t *t, const float qd[THMB_NJ], const float px[THMB_NX],\n"
        "                           float N[THMB_NJ])",
        "The out-of-span parameters' part of N(q, qd) = Yx(q, qd, 0) px.",
        [(f"N[{i}]", zero_if_empty(d["Nx"][i])) for i in range(NJ)])
    f_da, pr_da = emit_dabs("thmb_model_gen_inertia_dabs",
                            "A_lk = sum_j w_j |d M_lk / d p_j (q)| >= |M(q; p + delta) - M(q; p)|_lk for |delta_j| <= w_j.",
                            d["ycols"], NP, "w")
    f_dx, pr_dx = emit_dabs("thmb_model_gen_inertia_dabs_x",
                            "The same for the out-of-span parameters: A_lk = sum_j wx_j |d M_lk / d px_j (q)|.",
                            d["xcols"], NX, "wx")
    bounds = model_bounds(d)
    pmap = puma.payload_map()
    p_akb = puma.P_AKB
    ia3 = puma.IA3
    counts = {"regressor": pr_y, "inertia": pr_m, "bias": pr_n, "regressor_x": pr_yx, "inertia_x": pr_mx,
              "bias_x": pr_nx, "inertia_dabs": pr_da, "inertia_dabs_x": pr_dx}

    def cnt(pr):
        return f"{pr.flops} FLOP ({pr.mul} mul, {pr.add} add/sub, {pr.neg} neg)"

    def col_comment(j):
        return (puma.PARAM_NAMES + puma.EXTRA_NAMES)[j]

    unit_rows = ",\n".join(bounds_init(bounds["unit"][j], "    ") + f" /* {col_comment(j)} */"
                           for j in range(NP + NX))
    map_rows = "\n".join(f"    {_c_arr(pmap[j])}, /* {col_comment(j)} */" for j in range(NP + NX))
    flop_lines = "\n".join(f" *   thmb_model_gen_{k:<15s} {cnt(v)}" for k, v in counts.items())
    flop_hdr = "\n".join(f" *   thmb_model_gen_{k:<15s} {v.flops}" for k, v in counts.items())
    src = f"""/*
 * thmb_model_gen.c - PUMA 560 joints 1-3 (AKB86): regressor Y, inertia M and bias N in single precision, the
 * out-of-span columns of a payload on link 3, |dM/dp|, the payload map and the model's sensitivity bounds.
 *
 * generated by tools/gen_model.py, do not edit. Regenerate with `make regen-model`; `make test` fails
 * if this file differs from what the generator produces (test/py/test_generated_model.py).
 *
 * Source table: host/thmb_host/data/puma560_akb.toml (AKB86, modified DH, motor inertias included).
 * Inputs are s2 c2 s3 c3 s23 c23 (thmb_trig_t), qd, qdd, p; no trig call, no division, no branch.
 * FLOP counts (operators in the code below, loads/stores not counted; fabsf not counted):
{flop_lines}
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_model_gen.h"

#include <math.h>

/* AKB86 base parameters, motor inertias included: {", ".join(f"{n} = {v:.8g}" for n, v in zip(puma.PARAM_NAMES, p_akb))}. */
const float thmb_model_p_akb[THMB_NP] = {{
{_c_list(p_akb)}
}};

/* Ia3 = Jm3 * G3^2 = {ia3:.8g} kg*m^2. */
const float thmb_model_ia3 = {c_float(ia3)};

/* The default payload point (the wrist centre, link-3 frame) [m] and the rated payload [kg] (the table's [payload]). */
const float thmb_model_payload_point[3] = {_c_arr(puma.PAYLOAD_POINT)};
const float thmb_model_payload_rated_kg = {c_float(puma.PAYLOAD_RATED_KG)};

const char *const thmb_model_gen_param_names[THMB_NP] = {{
    {", ".join(f'"{n}"' for n in puma.PARAM_NAMES)}
}};

const char *const thmb_model_gen_xparam_names[THMB_NX] = {{
    {", ".join(f'"{n}"' for n in puma.EXTRA_NAMES)}
}};

/* Payload map: row j = d(parameter j of the 9 base + 4 out-of-span) / d(link-3 parameter k), k in Khalil's order
 * XX3 XY3 XZ3 YY3 YZ3 ZZ3 MX3 MY3 MZ3 M3 (link-frame inertia about the frame-3 origin, first moments, mass); from
 * the regrouping (thmb_host.puma.payload_map()), checked against the symbolic dynamics by the generator. */
const float thmb_model_gen_payload_map[THMB_NPX][THMB_NPHI] = {{
{map_rows}
}};

/* Sensitivity bounds over all q (exact 5x5 DFT in double of each trigonometric polynomial, rounded outward to float
 * after a {PAD_REL:g} relative pad; docs/method.md section 4.3): for p = thmb_model_p_akb with Ia3, ... */
const thmb_model_gen_bounds_t thmb_model_gen_bounds_nom =
{bounds_init(bounds["nom"], "    ")};

/* ... and for each unit parameter (9 base, then MX3 XY3 XZ3 YZ3), no known term. */
const thmb_model_gen_bounds_t thmb_model_gen_bounds_unit[THMB_NPX] = {{
{unit_rows}
}};

{f_y}

{f_m}

{f_n}

{f_yx}

{f_mx}

{f_nx}

{f_da}

{f_dx}
"""
    hdr = f"""/*
 * thmb_model_gen.h - private interface of the generated model (firmware/core/thmb_model_gen.c).
 *
 * generated by tools/gen_model.py, do not edit.
 *
 * These functions do not validate anything: firmware/core/thmb_model.c and the monitor check the arguments and
 * call them.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_MODEL_GEN_H
#define THMB_MODEL_GEN_H

#include "thmb_model.h"

/*
 * FLOPs of each generated function (mul + add/sub + neg in the emitted code), kept as a comment: no code
 * uses them (MISRA C:2012 Rule 2.5, no unused macros), tools/gen_model.py --stats prints them.
{flop_hdr}
 */

/**
 * Bounds over all q of one parameter set's model (docs/method.md section 4.3). M: the inertia entries, g: the
 * gravity torque of row l, G_l,jk: the six Coriolis/centripetal coefficients of row l (N - g = sum_(j<=k) G qd_j qd_k).
 * "d" bounds are sums over q2, q3 of sup |d ./d q_m|.
 */
typedef struct {{
    float dm[THMB_NJ][THMB_NJ]; /* d bound of M_lk */
    float sm[THMB_NJ][THMB_NJ]; /* sup |M_lk| */
    float cm[THMB_NJ];          /* mean of M_ll over the torus (signed) */
    float hm[THMB_NJ];          /* sup |M_ll - cm_l| */
    float dg[THMB_NJ];          /* d bound of g_l */
    float sg[THMB_NJ];          /* sup |g_l| */
    float dgam[THMB_NJ];        /* sum of the six G_l,jk's d bounds */
    float sgam[THMB_NJ];        /* sum of the six G_l,jk's sups */
}} thmb_model_gen_bounds_t;

/** Names of the base parameters, order of p[] and of the columns of Y. */
extern const char *const thmb_model_gen_param_names[THMB_NP];
/** Names of the out-of-span parameters, order of px[] and of the columns of Yx. */
extern const char *const thmb_model_gen_xparam_names[THMB_NX];
/** d(9 base + 4 out-of-span parameters) / d(link-3 parameters XX3 XY3 XZ3 YY3 YZ3 ZZ3 MX3 MY3 MZ3 M3). */
extern const float thmb_model_gen_payload_map[THMB_NPX][THMB_NPHI];
/** Bounds for p = thmb_model_p_akb (Ia3 included) and for each unit parameter (base, then out-of-span). */
extern const thmb_model_gen_bounds_t thmb_model_gen_bounds_nom;
extern const thmb_model_gen_bounds_t thmb_model_gen_bounds_unit[THMB_NPX];

/** Y(q, qd, qdd), 3x9, row-major. {cnt(pr_y)}. */
void thmb_model_gen_regressor(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],
                              float Y[THMB_NJ][THMB_NP]);

/** M(q) for parameters p, Ia3 included, full symmetric 3x3. {cnt(pr_m)}. */
void thmb_model_gen_inertia(const thmb_trig_t *t, const float p[THMB_NP], float M[THMB_NJ][THMB_NJ]);

/** N(q, qd) for parameters p (Coriolis, centripetal, gravity). {cnt(pr_n)}. */
void thmb_model_gen_bias(const thmb_trig_t *t, const float qd[THMB_NJ], const float p[THMB_NP], float N[THMB_NJ]);

/** Out-of-span columns Yx(q, qd, qdd), 3x4 (MX3 XY3 XZ3 YZ3). {cnt(pr_yx)}. */
void thmb_model_gen_regressor_x(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],
                                float Yx[THMB_NJ][THMB_NX]);

/** The out-of-span parameters' part of M(q), full symmetric 3x3. {cnt(pr_mx)}. */
void thmb_model_gen_inertia_x(const thmb_trig_t *t, const float px[THMB_NX], float M[THMB_NJ][THMB_NJ]);

/** The out-of-span parameters' part of N(q, qd) (Coriolis, centripetal, gravity). {cnt(pr_nx)}. */
void thmb_model_gen_bias_x(const thmb_trig_t *t, const float qd[THMB_NJ], const float px[THMB_NX], float N[THMB_NJ]);

/** A_lk = sum_j w_j |d M_lk / d p_j (q)|, full symmetric 3x3 (w >= 0). {cnt(pr_da)}. */
void thmb_model_gen_inertia_dabs(const thmb_trig_t *t, const float w[THMB_NP], float A[THMB_NJ][THMB_NJ]);

/** A_lk = sum_j wx_j |d M_lk / d px_j (q)|, full symmetric 3x3 (wx >= 0). {cnt(pr_dx)}. */
void thmb_model_gen_inertia_dabs_x(const thmb_trig_t *t, const float wx[THMB_NX], float A[THMB_NJ][THMB_NJ]);

#endif /* THMB_MODEL_GEN_H */
"""
    return {OUT_C: src, OUT_H: hdr, OUT_EIGEN: eigen_header(), "_counts": counts, "_derive": d}


def _c_list(vals) -> str:
    return "\n".join(f"    {c_float(v)}, /* {n} */" for n, v in zip(puma.PARAM_NAMES, vals))


def _d(v: float) -> str:
    return repr(float(v))


def eigen_header() -> str:
    """The table itself (COM form, as cited) as C++ constants for the independent Eigen oracle."""
    rows = []
    for i, L in enumerate(puma.LINKS, 1):
        rows.append(
            f"    {{ /* link {i} */ {_d(L['alpha_deg'])}, {_d(L['a'])}, {_d(L['d'])}, {_d(L['m'])},\n"
            f"      {{{', '.join(_d(x) for x in L['r'])}}},\n"
            f"      {{{_d(L['Ixx'])}, {_d(L['Iyy'])}, {_d(L['Izz'])}, {_d(L['Ixy'])}, {_d(L['Iyz'])}, {_d(L['Ixz'])}}},\n"
            f"      {_d(L['Jm'])}, {_d(L['G'])} }},")
    g = ", ".join(_d(x) for x in puma.G0)
    return f"""/*
 * puma_links_gen.h - the AKB86 table (host/thmb_host/data/puma560_akb.toml) as C++ constants for the
 * Eigen oracle test/eigen/rne_check.cpp.
 *
 * generated by tools/gen_model.py, do not edit.
 *
 * Modified DH rows (alpha_{{i-1}} [deg], a_{{i-1}} [m], d_i [m]), mass [kg], COM r in frame i [m],
 * inertia about the COM [Ixx, Iyy, Izz, Ixy, Iyz, Ixz] [kg*m^2], motor inertia Jm [kg*m^2], gear ratio G.
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef PUMA_LINKS_GEN_H
#define PUMA_LINKS_GEN_H

namespace puma {{

struct Link {{
    double alpha_deg, a, d, m;
    double r[3];
    double I[6]; /* Ixx, Iyy, Izz, Ixy, Iyz, Ixz about the COM */
    double Jm, G;
}};

static const Link kLinks[3] = {{
{chr(10).join(rows)}
}};

static const double kGravity[3] = {{{g}}};

}} /* namespace puma */

#endif /* PUMA_LINKS_GEN_H */
"""


def write(files: dict, root: Path) -> None:
    for rel, text in files.items():
        if not isinstance(rel, Path):
            continue
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="regenerate into a temp dir and diff with the tree")
    ap.add_argument("--stats", action="store_true", help="print FLOP counts and expressions, write nothing")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    files = generate()
    counts = files["_counts"]
    summary = ", ".join(f"{k} {v.flops} FLOP" for k, v in counts.items())
    if args.stats:
        d = files["_derive"]
        for i in range(NJ):
            for j in range(NP):
                e = d["Y"][i][j]
                shown = e.xreplace({k: sp.Float(const_value(k.name), 6) for k in e.free_symbols
                                    if k.name.startswith("K_")})
                print(f"Y[{i}][{j}] ({puma.PARAM_NAMES[j]}): {shown}")
        print(f"gen_model: {summary}; derivation {d['seconds']:.1f} s")
        return 0
    if args.check:
        bad = 0
        with tempfile.TemporaryDirectory() as tmp:
            write({rel: files[rel] for rel in WRITTEN}, Path(tmp))
            for rel in WRITTEN:
                new = (Path(tmp) / rel).read_text()
                cur_p = ROOT / rel
                cur = cur_p.read_text() if cur_p.exists() else ""
                if new != cur:
                    bad += 1
                    sys.stdout.writelines(difflib.unified_diff(
                        cur.splitlines(True), new.splitlines(True), f"a/{rel}", f"b/{rel} (regenerated)"))
                    print(f"gen_model --check: {rel} differs from the generator's output (run `make regen-model`)")
        print(f"gen_model --check: {len(WRITTEN) - bad} of {len(WRITTEN)} files identical "
              f"({time.perf_counter() - t0:.1f} s)")
        return 1 if bad else 0
    write({rel: files[rel] for rel in WRITTEN}, ROOT)
    for rel in WRITTEN:
        print(f"gen_model: wrote {rel}")
    print(f"gen_model: {summary} ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

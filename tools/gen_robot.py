#!/usr/bin/env python3
"""gen_robot.py - the model generator: robots/<name>/robot.toml -> robots/<name>/gen/ (C99 float model + data).

    tools/gen_robot.py robots/<name>            generate robots/<name>/gen/{thmb_robot.h, thmb_robot_gen.{h,c},
                                               robot.json}
    tools/gen_robot.py robots/<name> --out DIR  write into DIR instead
    tools/gen_robot.py --all [--check]          every shipped robot; --check regenerates into a temporary folder
                                               and diffs (exit 1 on any difference)
    tools/gen_robot.py ... --stats              print the figures (NP, FLOPs, table sizes), write nothing

Steps (docs/robots.md):
  1. thmb_host.robot validates robot.toml and builds the chain: joint placements (any fixed transform) and axes,
     11 full parameters per link (m, m*c, inertia about the joint frame's origin, armature Jm*G^2), exactly.
  2. Base parameters (Gautier's numerical QR): the full regressor's columns over random states are taken in
     Khalil's order (link by link: XX XY XZ YY YZ ZZ MX MY MZ M Ia; `model.prefer` first), the dropped and known
     ones left out; a column whose residual after the kept ones is below 1e-9 of its norm is dependent. Then
     p_base = p_indep + beta p_dep with beta solved EXACTLY (rationals at rational states on the unit circle) and
     checked exactly; robot.json holds B (p_base = B p_full).
  3. The regressor columns of the kept parameters (Y_base = Y_indep), M(q) = sum p_k dY_k/dqdd + known, N =
     Y(q, qd, 0) p + known and the known torque tau0 are derived symbolically (SymPy): "expanded" (Lagrange in
     the frame of link 1 with the angle sums of parallel joints, every entry expanded and reduced by trig
     identities, as tools/gen_model.py does for the PUMA) for arms of up to 3 joints, "recursive" (Newton-Euler,
     composite bodies) otherwise. Both are checked against the numeric recursion at random states.
  4. sympy.cse and a printer emit C99 float code (no branch, no division, no trig call) and count its FLOPs.
  5. Sensitivity tables (robot-interface.md): an exact DFT in double over a 5^NTRIG grid of the dependent angles,
     the degree (<= 2 per angle) verified by reconstruction at random states, rounded outward to float.

The output is deterministic (fixed seeds, exact rationals, no timestamp); `--check` relies on it.
"""
from __future__ import annotations

import argparse
import difflib
import hashlib
import itertools
import json
import math
import random
import re
import sys
import tempfile
import time
from fractions import Fraction
from pathlib import Path

import numpy as np
import sympy as sp

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))
sys.path.insert(0, str(ROOT / "tools"))
import robot_dyn as rd  # noqa: E402
from gen_model import (CPrinter, _by_monomials, _factor_forms, _reduce_trig, atomize, c_float, deatomize,  # noqa: E402
                       emit_function, link_energy, schedule, zero_if_empty)
from thmb_host.robot import (FULL_KINDS, KHALIL_ORDER, UNITS, RobotError, load_robot,  # noqa: E402
                             resolve_per_param, shipped_robots)

GEN_FILES = ("thmb_robot.h", "thmb_robot_gen.h", "thmb_robot_gen.c", "robot.json")
DEP_TOL = 1e-9          # residual / norm below this: a dependent column
NGRID = 5               # DFT grid per dependent angle (degree <= 2 is exact)
PAD_REL = 2.0 ** -20    # outward pad of the bound tables (relative) ...
PAD_ABS = 1e-9          # ... plus this fraction of the entry's largest grid sample
BOUND_KEYS = ("dm", "sm", "cm", "hm", "dg", "sg", "dgam", "sgam")   # thmb_model_gen_bounds_t, in order
EXPAND_MAX_NJ = 3       # "auto": expanded derivation up to this many joints


# ---------------------------------------------------------------------------------------------------- helpers
def sym_rat(x: Fraction) -> sp.Rational:
    return sp.Rational(x.numerator, x.denominator)


def full_index(nj: int) -> list[tuple[int, str]]:
    return [(i, k) for i in range(nj) for k in FULL_KINDS]


def pname(i: int, kind: str) -> str:
    return f"{kind}{i + 1}"


def rational_state(rng: random.Random, nj: int):
    """A state with rational sin/cos (Pythagorean parametrisation s = 2t/(1+t^2), c = (1-t^2)/(1+t^2)) and
    rational rates, for exact evaluation."""
    S, C = [], []
    for _ in range(nj):
        t = Fraction(rng.randint(-9, 9), rng.randint(1, 9))
        S.append(2 * t / (1 + t * t))
        C.append((1 - t * t) / (1 + t * t))
    qd = [Fraction(rng.randint(-20, 20), rng.randint(1, 7)) for _ in range(nj)]
    qdd = [Fraction(rng.randint(-20, 20), rng.randint(1, 7)) for _ in range(nj)]
    return S, C, qd, qdd


def random_states(rng: np.random.Generator, nj: int, n: int):
    q = rng.uniform(-np.pi, np.pi, (n, nj))
    qd = rng.uniform(-3, 3, (n, nj))
    qdd = rng.uniform(-10, 10, (n, nj))
    return q, qd, qdd


def np_cols(kin, q, qd, qdd, cols, gravity=True, sc=None):
    """Full regressor columns at n states: dict col -> (nj, n) array. sc: (S, C) lists instead of sin/cos of q."""
    S, C = sc if sc is not None else ([np.sin(q[:, i]) for i in range(kin.nj)], [np.cos(q[:, i]) for i in range(kin.nj)])
    qdl = None if qd is None else [qd[:, i] for i in range(kin.nj)]
    qddl = None if qdd is None else [qdd[:, i] for i in range(kin.nj)]
    out = rd.regressor_columns(kin, S, C, qdl, qddl, cols, gravity)
    n = q.shape[0]
    return {c: np.array([np.broadcast_to(np.asarray(x, dtype=float), (n,)) for x in v]) for c, v in out.items()}


# ---------------------------------------------------------------------------------------------------- 2. base parameters
def base_parameters(robot) -> dict:
    """The independent (kept) columns, beta exactly, B, the base parameters' names and exact values."""
    nj = robot.nj
    kin_f = rd.Kin(robot, float)
    idx = full_index(nj)
    names = [pname(i, k) for i, k in idx]
    dropped = set(robot.drop)
    known = set(robot.known)
    order = [(i, k) for i in range(nj) for k in KHALIL_ORDER]
    pref = [idx[names.index(n)] for n in robot.prefer]
    order = pref + [c for c in order if c not in pref]
    cand = [c for c in order if pname(*c) not in dropped and pname(*c) not in known]
    # numeric rank test: stacked columns over random states, unit-normalised, greedy Gram-Schmidt (twice)
    rng = np.random.default_rng(12345)
    ns = max(40, 12 * len(idx) // nj)
    q, qd, qdd = random_states(rng, nj, ns)
    cols = np_cols(kin_f, q, qd, qdd, cand)
    basis, kept, dep, zero, resid = [], [], [], [], {}
    for c in cand:
        v = cols[c].reshape(-1)
        nv = float(np.linalg.norm(v))
        if nv == 0.0 or nv < 1e-12 * max(1.0, max(float(np.linalg.norm(cols[k].reshape(-1))) for k in cand)):
            zero.append(c)
            continue
        u = v / nv
        for _ in range(2):
            for b in basis:
                u = u - float(b @ u) * b
        r = float(np.linalg.norm(u))
        resid[c] = r
        if r > DEP_TOL:
            basis.append(u / r)
            kept.append(c)
        else:
            dep.append(c)
    # exact beta: rational states, exact columns, exact elimination
    kin_q = rd.Kin(robot, lambda x: x)
    rs = random.Random(777)
    rows = []
    nstate = 0
    while True:
        S, C, qdq, qddq = rational_state(rs, nj)
        ex = rd.regressor_columns(kin_q, S, C, qdq, qddq, kept + dep + zero)
        for j in range(nj):
            rows.append({c: Fraction(ex[c][j]) for c in kept + dep + zero})
        nstate += 1
        if nstate >= 4 and len(rows) >= len(kept) + 3 * nj:
            break
    A = [[r[c] for c in kept] for r in rows]
    Bd = [[r[c] for c in dep] for r in rows]
    beta, rank = exact_solve(A, Bd)
    if rank != len(kept):
        raise SystemExit(f"gen_robot: {robot.name}: the {len(kept)} kept columns have exact rank {rank} at rational "
                         "states (numeric rank test disagrees)")
    for r in rows:
        for c in zero:
            if r[c] != 0:
                raise SystemExit(f"gen_robot: {robot.name}: column {pname(*c)} numerically zero but not exactly")
    for r in rows:
        for d_i, c in enumerate(dep):
            if sum(r[k] * beta[k_i][d_i] for k_i, k in enumerate(kept)) != r[c]:
                raise SystemExit(f"gen_robot: {robot.name}: dependency of {pname(*c)} not exact")
    # base parameters in Khalil order of the kept columns
    kept_sorted = sorted(kept, key=lambda c: (c[0], KHALIL_ORDER.index(c[1])))
    perm = [kept.index(c) for c in kept_sorted]
    kept = kept_sorted
    beta = [beta[a] for a in perm]
    p_exact = dict(zip(names, robot.p_full_exact()))
    for n in dropped:
        p_exact[n] = Fraction(0)
    B = [[Fraction(0)] * len(idx) for _ in kept]
    for a, c in enumerate(kept):
        B[a][idx.index(c)] = Fraction(1)
        for d_i, dc in enumerate(dep):
            B[a][idx.index(dc)] = beta[a][d_i]
    pb = [sum(B[a][b] * p_exact[names[b]] for b in range(len(idx))) for a in range(len(kept))]
    bnames = []
    for a, (i, k) in enumerate(kept):
        regrouped = any(beta[a][d] != 0 for d in range(len(dep))) or i < nj - 1
        bnames.append(pname(i, k) + ("R" if regrouped else ""))
    gap = (min((resid[c] for c in kept), default=1.0), max((resid[c] for c in dep), default=0.0))
    return {"kept": kept, "dep": dep, "zero": zero, "beta": beta, "B": B, "rows": rows, "p_exact": pb, "names": bnames,
            "full_names": names, "idx": idx, "p_full_exact": [p_exact[n] for n in names], "gap": gap,
            "known": [idx[names.index(n)] for n in robot.known], "dropped": sorted(dropped, key=names.index)}


def exact_solve(A, Bm):
    """Solve A X = B exactly (A: rows x k rationals of full column rank k, B: rows x m): Gauss-Jordan with the
    first nonzero pivot; returns (X k x m, rank)."""
    A = [row[:] + brow[:] for row, brow in zip(A, Bm)]
    k = len(A[0]) - len(Bm[0]) if Bm and Bm[0] else len(A[0])
    m = len(A[0]) - k
    r = 0
    piv = []
    for col in range(k):
        p = next((i for i in range(r, len(A)) if A[i][col] != 0), None)
        if p is None:
            continue
        A[r], A[p] = A[p], A[r]
        inv = 1 / A[r][col]
        A[r] = [x * inv for x in A[r]]
        for i in range(len(A)):
            if i != r and A[i][col] != 0:
                f = A[i][col]
                A[i] = [x - f * y for x, y in zip(A[i], A[r])]
        piv.append(col)
        r += 1
    X = [[Fraction(0)] * m for _ in range(k)]
    for i, col in enumerate(piv):
        X[col] = A[i][k:]
    for i in range(r, len(A)):
        if any(x != 0 for x in A[i][k:]):
            raise SystemExit("gen_robot: a dependent column is not in the span of the kept ones (exactly)")
    return X, r


# ---------------------------------------------------------------------------------------------------- 3. trig state
class TrigVars:
    """The trigonometric inputs of the model: angles are tuples of consecutive joint indices (0-based), summed;
    ('2',) -> s2 c2, (1, 2) -> s23 c23 (1-based in the names). Single joints come first (by joint), then sums."""

    def __init__(self):
        self.keys: list[tuple] = []

    @staticmethod
    def label(key) -> str:
        return "".join(str(j + 1) for j in key)

    def sc(self, key):
        key = tuple(key)
        if key not in self.keys:
            self.keys.append(key)
        lab = self.label(key)
        return sp.Symbol(f"s{lab}"), sp.Symbol(f"c{lab}")

    def ordered(self, used: set[str] | None = None) -> list[tuple]:
        ks = [k for k in self.keys if used is None or f"s{self.label(k)}" in used or f"c{self.label(k)}" in used]
        return sorted(ks, key=lambda k: (len(k) > 1, len(k), k))

    def symbols(self) -> list:
        out = []
        for k in self.ordered():
            out.extend(self.sc(k))
        return out


def parallel_groups(robot) -> list[list[int]]:
    """Consecutive joints 2..n (0-based 1..n-1) whose axes are exactly parallel (R0_{j+1} a_{j+1} = a_j)."""
    from thmb_host.robot import mv as mvq
    groups = []
    for j in range(1, robot.nj):
        if groups and groups[-1][-1] == j - 1 and mvq(robot.joints[j].R0, robot.joints[j].axis) == robot.joints[j - 1].axis:
            groups[-1].append(j)
        else:
            groups.append([j])
    return groups


def gravity_parallel_axis1(robot) -> bool:
    from thmb_host.robot import cross as crq, mv as mvq
    a0 = mvq(robot.joints[0].R0, robot.joints[0].axis)
    return all(x == 0 for x in crq(a0, robot.gravity))


class Symbols:
    """Rates, parameters and the derivation's trig variables."""

    def __init__(self, nj: int, np_: int):
        self.QD = list(sp.symbols(f"qd1:{nj + 1}"))
        self.QDD = list(sp.symbols(f"qdd1:{nj + 1}"))
        self.PS = list(sp.symbols(f"p0:{np_}")) if np_ else []
        self.tv = TrigVars()
        self.rate_sums: dict[tuple, tuple] = {}   # key -> (qd symbol, qdd symbol)

    def rate_sum(self, key):
        key = tuple(key)
        if key not in self.rate_sums:
            lab = TrigVars.label(key)
            self.rate_sums[key] = (sp.Symbol(f"qd{lab}"), sp.Symbol(f"qdd{lab}"))
        return self.rate_sums[key]


# ---------------------------------------------------------------------------------------------------- 3a. expanded
class Expanded:
    """Lagrange's equations in the frame of link 1, expanded (tools/gen_model.py's method, for any chain).

    Link i's orientation in frame 1 uses the angle sums of each group of parallel joints (q2 + q3 for the PUMA),
    its origin velocity v_i = R_1i^T (d/dt po_i + w_1 x po_i); q1 enters only through gravity when gravity is not
    parallel to axis 1. The kinetic energy is written with origin parameters, 1/2 m v.v + v.(w x ms) + 1/2 w J w;
    the potential -g.(m po + R ms); the armature adds Ia_j qdd_j."""

    def __init__(self, robot, sy: Symbols):
        self.robot, self.sy = robot, sy
        self.groups = parallel_groups(robot)
        self.q1 = not gravity_parallel_axis1(robot)
        self.PHI = {pname(i, k): sp.Symbol(pname(i, k)) for i in range(robot.nj) for k in KHALIL_ORDER}
        # angle keys of every trig variable that d/dt and d/dq act on
        self.abs_keys = []
        if self.q1:
            self.abs_keys.append((0,))
        for g in self.groups:
            for m in range(len(g)):
                self.abs_keys.append(tuple(g[:m + 1]))
        for k in self.abs_keys:
            sy.tv.sc(k)

    def _rot(self, a, key):
        from thmb_host.robot import rot_axis
        s, c = self.sy.tv.sc(key)
        return sp.Matrix(rot_axis([sym_rat(x) for x in a], s, c))

    def _const(self, M):
        return sp.Matrix([[sym_rat(x) for x in r] for r in M])

    def _vconst(self, v):
        return sp.Matrix([sym_rat(x) for x in v])

    def ddt(self, f):
        QD, QDD = self.sy.QD, self.sy.QDD
        r = sp.Integer(0)
        for key in self.abs_keys:
            s, c = self.sy.tv.sc(key)
            r += (sp.diff(f, s) * c - sp.diff(f, c) * s) * sum(QD[j] for j in key)
        return r + sum(sp.diff(f, QD[j]) * QDD[j] for j in range(self.robot.nj))

    def ddq(self, f, j):
        r = sp.Integer(0)
        for key in self.abs_keys:
            if j in key:
                s, c = self.sy.tv.sc(key)
                r += sp.diff(f, s) * c - sp.diff(f, c) * s
        return r

    def tau(self):
        rb, nj, QD = self.robot, self.robot.nj, self.sy.QD
        J = rb.joints
        R1 = [sp.eye(3)]
        po = [sp.zeros(3, 1)]
        gof = {j: gi for gi, g in enumerate(self.groups) for j in g}
        for i in range(1, nj):
            g = self.groups[gof[i]]
            j0 = g[0]
            Rb = R1[j0 - 1] * self._const(J[j0].R0) * self._rot(J[j0].axis, tuple(g[:g.index(i) + 1]))
            for m in g[1:g.index(i) + 1]:
                Rb = Rb * self._const(J[m].R0)
            R1.append(Rb)
            po.append(po[i - 1] + R1[i - 1] * self._vconst(J[i].p0))
        a1 = self._vconst(J[0].axis)
        w1 = a1 * QD[0]
        # relative angular velocity of the groups before link i, in frame 1
        w = []
        for i in range(nj):
            if i == 0:
                w.append(w1)
                continue
            gi = gof[i]
            om = w1
            for g in self.groups[:gi]:
                last = g[-1]
                om = om + R1[last] * self._vconst(J[last].axis) * sum(QD[j] for j in g)
            g = self.groups[gi]
            w.append(R1[i].T * om + self._vconst(J[i].axis) * sum(QD[j] for j in g[:g.index(i) + 1]))
        g0 = self._vconst(rb.gravity)
        R01 = self._const(J[0].R0)
        if self.q1:
            g1 = (R01 * self._rot(J[0].axis, (0,))).T * g0
        else:
            g1 = R01.T * g0
        T = sp.Integer(0)
        U = sp.Integer(0)
        P = self.PHI
        for i in range(nj):
            v = R1[i].T * (po[i].applyfunc(self.ddt) + w1.cross(po[i]))
            t_i, u_i = link_energy(P, str(i + 1), v, w[i], po[i], R1[i], g1)
            T += t_i
            U += u_i
        lag = sp.expand(T - U)
        return [sp.expand(self.ddt(sp.diff(lag, QD[j])) - self.ddq(lag, j)) + P[f"Ia{j + 1}"] * self.sy.QDD[j]
                for j in range(nj)]


class Simplifier:
    """Per-entry simplification for the expanded derivation (tools/gen_model.py's, generalised): collect over the
    rates (and parameters), reduce each trig coefficient greedily by the angle-difference identities within a
    group of parallel joints and by Pythagoras, try the rates of a group as sums (qd23 = qd2 + qd3), factor; the
    cheapest form (as printed) wins."""

    def __init__(self, ex: Expanded):
        sy = ex.sy
        self.sy = sy
        rules = []
        pyth = []
        for g in ex.groups:
            keys = [tuple(g[:m + 1]) for m in range(len(g))]
            for a_i in range(len(keys)):
                for b_i in range(a_i + 1, len(keys)):
                    sa, ca = sy.tv.sc(keys[a_i])
                    sb, cb = sy.tv.sc(keys[b_i])
                    sd, cd = sy.tv.sc(tuple(g[a_i + 1:b_i + 1]))
                    rules += [(ca * cb, cd - sa * sb), (sa * sb, cd - ca * cb),
                              (ca * sb, sd + sa * cb), (sa * cb, ca * sb - sd)]
        for key in ex.abs_keys:
            s, c = sy.tv.sc(key)
            pyth += [(s ** 2, 1 - c ** 2), (c ** 2, 1 - s ** 2)]
        self.rules = rules + pyth
        self.trig = tuple(sy.tv.symbols())
        # form B: the rates of a group's partial sums
        self.sub_b = {}
        self.gen_b = {}
        for g in ex.groups:
            for m in range(1, len(g)):
                key, prev = tuple(g[:m + 1]), tuple(g[:m])
                qs, qdds = sy.rate_sum(key)
                pq, pqdd = (sy.QD[prev[0]], sy.QDD[prev[0]]) if len(prev) == 1 else sy.rate_sum(prev)
                j = g[m]
                self.sub_b[sy.QD[j]] = qs - pq
                self.sub_b[sy.QDD[j]] = qdds - pqdd
                self.gen_b[sy.QD[j]] = qs
                self.gen_b[sy.QDD[j]] = qdds

    @staticmethod
    def ops(e) -> int:
        p = CPrinter({})
        p.expr(e)
        return p.flops

    def reduce_trig(self, c):
        return _reduce_trig(c, self.rules)

    def by_monomials(self, e, gens):
        return _by_monomials(e, gens, self.reduce_trig)

    def forms(self, e):
        return _factor_forms(e, self.trig)

    def __call__(self, e, gens):
        e = sp.expand(e)
        if e == 0:
            return e
        a = self.by_monomials(e, list(gens))
        cands = [self.forms(a)]
        if self.sub_b:
            gens_b = [self.gen_b.get(g, g) for g in gens]
            eb = sp.expand(e.subs(self.sub_b))
            cands.append(self.forms(self.by_monomials(eb, gens_b)))
        return min(cands, key=lambda x: (self.ops(x), sp.srepr(x)))


def derive_expanded(robot, bp: dict, sy: Symbols) -> dict:
    ex = Expanded(robot, sy)
    tau = ex.tau()
    nj = robot.nj
    kept = [pname(*c) for c in bp["kept"]]
    known = [(pname(*c), bp["p_full_exact"][bp["idx"].index(c)]) for c in bp["known"]]
    ycols = [[sp.expand(sp.diff(tau[i], ex.PHI[k])) for k in kept] for i in range(nj)]
    kcols = [[sp.expand(sp.diff(tau[i], ex.PHI[k])) for k, _ in known] for i in range(nj)]
    simp = Simplifier(ex)
    QD, QDD, PS = sy.QD, sy.QDD, sy.PS
    rates = QD + QDD
    npb = len(kept)
    Y = [[simp(ycols[i][j], rates) for j in range(npb)] for i in range(nj)]
    zero_qdd = {a: 0 for a in QDD}
    M, extra, extra_val = {}, {}, {}
    for i in range(nj):
        for j in range(i, nj):
            e = sum(PS[k] * sp.diff(ycols[i][k], QDD[j]) for k in range(npb))
            kn = sp.expand(sum(sym_rat(v) * sp.diff(kcols[i][a], QDD[j]) for a, (_, v) in enumerate(known)))
            if kn != 0 and not kn.free_symbols:
                extra[f"M[{i}][{j}]"] = c_float(float(kn))
                extra_val[f"M[{i}][{j}]"] = float(kn)
            else:
                e = e + kn
            M[(i, j)] = simp(e, PS)
    N = []
    for i in range(nj):
        e = sum(PS[k] * ycols[i][k].subs(zero_qdd) for k in range(npb))
        e += sum(sym_rat(v) * kcols[i][a].subs(zero_qdd) for a, (_, v) in enumerate(known))
        N.append(simp(e, QD + PS))
    K = [simp(sum(sym_rat(v) * kcols[i][a] for a, (_, v) in enumerate(known)), rates) for i in range(nj)]
    return {"Y": Y, "M": M, "M_extra": extra, "M_extra_val": extra_val, "N": N, "K": K, "method": "expanded"}


# ---------------------------------------------------------------------------------------------------- 3b. recursive
class Tape:
    """Names every intermediate of the symbolic recursion (x0, x1, ...): an expression seen before (or its
    negation) gets the same name, so identical sub-results are computed once; atoms stay inline."""

    def __init__(self):
        self.defs: list[tuple] = []
        self.table: dict = {}

    def __call__(self, e):
        e = sp.sympify(e)
        if e.is_Atom or (e.is_Mul and len(e.args) == 2 and e.args[0] == -1 and e.args[1].is_Atom):
            return e
        hit = self.table.get(e)
        if hit is not None:
            return hit
        hit = self.table.get(-e)
        if hit is not None:
            return -hit
        s = sp.Symbol(f"t{len(self.defs)}")
        self.defs.append((s, e))
        self.table[e] = s
        return s


def derive_recursive(robot, bp: dict, sy: Symbols) -> dict:
    """Newton-Euler (regressor columns, bias, known torque) and composite bodies (inertia) with SymPy scalars,
    every intermediate named (Tape); each function has its own tape (its program)."""
    nj = robot.nj
    kin = rd.Kin(robot, sym_rat)
    tapes = {}

    def new_tape(name):
        tapes[name] = Tape()
        kin.let = tapes[name]
    S, C = [], []
    for j in range(nj):
        s, c = sy.tv.sc((j,))
        S.append(s)
        C.append(c)
    QD, QDD, PS = sy.QD, sy.QDD, sy.PS
    new_tape("Y")
    cols = rd.regressor_columns(kin, S, C, QD, QDD, bp["kept"])
    Y = [[sp.sympify(cols[c][i]) for c in bp["kept"]] for i in range(nj)]
    virt = {c: PS[a] for a, c in enumerate(bp["kept"])}
    kvals = {c: sym_rat(bp["p_full_exact"][bp["idx"].index(c)]) for c in bp["known"]}
    kvals = {c: v for c, v in kvals.items() if v != 0}
    virt.update(kvals)
    links = rd.virtual_links(kin, virt)
    new_tape("M")
    M = {k: sp.sympify(v) for k, v in rd.crba(kin, links, S, C).items()}
    new_tape("N")
    N = [sp.sympify(x) for x in rd.rnea(kin, links, S, C, QD, None)]
    new_tape("T")
    T = [sp.sympify(x) for x in rd.rnea(kin, links, S, C, QD, QDD)]
    new_tape("K")
    klinks = rd.virtual_links(kin, kvals)
    K = [sp.sympify(x) for x in rd.rnea(kin, klinks, S, C, QD, QDD)] if kvals else [sp.Integer(0)] * nj
    kin.let = rd._identity
    return {"Y": Y, "M": M, "M_extra": {}, "N": N, "T": T, "K": K, "method": "recursive",
            "defs": {k: t.defs for k, t in tapes.items()}}


def resolve(defs, e):
    """The expression e with every tape symbol replaced by its definition (for checks)."""
    env = {}
    for s, v in defs:
        env[s] = v.xreplace(env)
    return sp.sympify(e).xreplace(env)


# ---------------------------------------------------------------------------------------------------- 4. emission
class Emitter:
    """Loads (trig state, rates, parameters, rate sums), sympy.cse and the FLOP-counting printer."""

    def __init__(self, sy: Symbols, nj: int, npb: int, used: set[str]):
        self.sy = sy
        self.loads = {}
        trig_keys = sy.tv.ordered(used)
        self.qdep = sorted({j for k in trig_keys for j in k})
        self.sums = [k for k in trig_keys if len(k) > 1]
        for k in trig_keys:
            lab = TrigVars.label(k)
            if len(k) == 1:
                at = f"{self.qdep.index(k[0])}"
                self.loads[f"s{lab}"], self.loads[f"c{lab}"] = f"t->s[{at}]", f"t->c[{at}]"
            else:
                at = f"{self.sums.index(k)}"
                self.loads[f"s{lab}"], self.loads[f"c{lab}"] = f"t->sa[{at}]", f"t->ca[{at}]"
        for j in range(nj):
            self.loads[f"qd{j + 1}"] = f"qd[{j}]"
        for j in range(nj):
            self.loads[f"qdd{j + 1}"] = f"qdd[{j}]"
        for k in range(npb):
            self.loads[f"p{k}"] = f"p[{k}]"
        self.rate_loads = []
        for pre, arr in (("qd", "qd"), ("qdd", "qdd")):
            for key in sorted(sy.rate_sums):
                name = f"{pre}{TrigVars.label(key)}"
                self.rate_loads.append((name, " + ".join(f"{arr}[{j}]" for j in key), len(key) - 1))

    def function(self, sig: str, doc: str, outputs, extra=None, tail: str = ""):
        """The expanded derivation's outputs: sympy.cse, then tools/gen_model.py's emitter with these loads."""
        return emit_function(sig, doc, outputs, extra=extra, loads=self.loads, rate_loads=self.rate_loads, tail=tail)

    def program(self, sig: str, doc: str, defs, outputs, tail: str = ""):
        """C body for a tape program: only the definitions the outputs need; a definition used once is written
        into its user when that costs no FLOP; numbers are printed as float literals."""
        defs = [(s_, v) for s_, v in defs]
        dmap = dict(defs)
        need, stack = set(), [e for _, e in outputs]
        while stack:
            e = sp.sympify(stack.pop())
            for a in e.free_symbols:
                if a in dmap and a not in need:
                    need.add(a)
                    stack.append(dmap[a])
        live = [(s_, v) for s_, v in defs if s_ in need]
        uses = {s_: 0 for s_, _ in live}
        for _, v in live:
            for a in v.free_symbols:
                if a in uses:
                    uses[a] += 1
        for _, e in outputs:
            for a in sp.sympify(e).free_symbols:
                if a in uses:
                    uses[a] += 2        # an output's symbol is kept: it is read by the assignment
        inline = {}
        kept = []
        for s_, v in live:
            v = v.xreplace(inline)
            if uses[s_] == 1:
                inline[s_] = v
            else:
                kept.append((s_, v))
        outs = [(lhs, sp.sympify(e).xreplace(inline)) for lhs, e in outputs]
        # then, if it saves FLOPs, sympy.cse across every right-hand side (products shared by different
        # intermediates), the definitions put in dependency order
        best = None
        for variant in (self._plain, self._cse):
            defs_v, outs_v = variant(kept, outs)
            txt, pr = self._print(sig, doc, defs_v, outs_v, tail)
            if best is None or pr.flops < best[1].flops:
                best = (txt, pr)
                self.last_program = (defs_v, outs_v)
        return best

    @staticmethod
    def _plain(kept, outs):
        return kept, outs

    @staticmethod
    def _cse(kept, outs):
        # numbers as atoms (gen_model.atomize): cse then cannot scale a sum by a constant and its inverse
        # (with the 2^-53-denominator rationals of a general rotation it would print 2.3e31f * ... or inff)
        exprs = [atomize(v) for _, v in kept] + [atomize(e) for _, e in outs]
        repl, red = sp.cse(exprs, symbols=sp.numbered_symbols("u"), optimizations="basic", order="none")
        pool = list(repl) + [(s_, v) for (s_, _), v in zip(kept, red[:len(kept)])]
        final_out = list(zip([lhs for lhs, _ in outs], red[len(kept):]))
        names = {s_ for s_, _ in pool}
        deps = {s_: {a for a in v.free_symbols if a in names} for s_, v in pool}
        rank = {s_: i for i, (s_, _) in enumerate(pool)}
        done, order = set(), {}
        for s_, _ in pool:              # depth-first, dependencies first, stable
            stack = [(s_, False)]
            while stack:
                x, expanded = stack.pop()
                if x in done:
                    continue
                if expanded:
                    done.add(x)
                    order[x] = len(order)
                    continue
                stack.append((x, True))
                for y in sorted(deps[x] - done, key=rank.get, reverse=True):
                    stack.append((y, False))
        vals = dict(pool)
        return [(x, vals[x]) for x in sorted(order, key=order.get)], final_out

    def _print(self, sig, doc, final_defs, final_out, tail):
        used = set()
        for _, v in final_defs:
            used |= {a.name for a in v.free_symbols}
        for _, e in final_out:
            used |= {a.name for a in e.free_symbols}
        pr = CPrinter({})
        lines = [f"/* {doc} */", sig, "{"]
        for name, src in self.loads.items():
            if name in used:
                lines.append(f"    const float {name} = {src};")
        for s_, v in final_defs:
            lines.append(f"    const float {s_.name} = {pr.expr(v)};")
        for lhs, e in final_out:
            lines.append(f"    {lhs} = {pr.expr(e)};")
        if tail:
            lines.extend(tail.split("\n"))
        return "\n".join(lines[:3] + schedule(lines[3:]) + ["}"]), pr

    def trig_fill(self):
        """sa/ca from s/c by the angle-sum formulas, each sum from the previous partial sum."""
        lines, pr = [], CPrinter({})
        local = {}

        def sc_of(key):
            if len(key) == 1:
                i = self.qdep.index(key[0])
                return f"t->s[{i}]", f"t->c[{i}]"
            if key in self.sums:
                i = self.sums.index(key)
                return f"t->sa[{i}]", f"t->ca[{i}]"
            return local[key]

        for key in self.sums:
            for m in range(2, len(key) + 1):
                sub = key[:m]
                if sub != key and (sub in self.sums or sub in local):
                    continue
                sa_, ca_ = sc_of(sub[:-1])
                sb, cb = sc_of(sub[-1:])
                s_txt = f"({sa_} * {cb}) + ({ca_} * {sb})"
                c_txt = f"({ca_} * {cb}) - ({sa_} * {sb})"
                pr.mul += 4
                pr.add += 2
                if sub == key:
                    i = self.sums.index(key)
                    lines.append(f"    t->sa[{i}] = {s_txt}; /* sin(q{'+q'.join(str(j + 1) for j in key)}) */")
                    lines.append(f"    t->ca[{i}] = {c_txt};")
                else:
                    nm = f"s{TrigVars.label(sub)}", f"c{TrigVars.label(sub)}"
                    lines.append(f"    const float {nm[0]} = {s_txt};")
                    lines.append(f"    const float {nm[1]} = {c_txt};")
                    local[sub] = nm
        body = "\n".join(lines) if lines else "    (void)t; /* no angle sums */"
        return body, pr


def _cnt(pr) -> str:
    return f"{pr.flops} FLOP ({pr.mul} mul, {pr.add} add/sub, {pr.neg} neg)"




# ---------------------------------------------------------------------------------------------------- checks
def program_fn(defs, outputs, args):
    """A numpy function of the symbols ``args`` (names) computing ``outputs`` through the definitions."""
    pr = sp.printing.numpy.NumPyPrinter({"fully_qualified_modules": False})
    lines = ["def _f(env):"]
    for a in args:
        lines.append(f"    {a} = env['{a}']")
    need = set()
    for _, e in outputs:
        need |= sp.sympify(e).free_symbols
    for s_, v in reversed(defs):
        if s_ in need:
            need |= v.free_symbols
    for s_, v in defs:
        if s_ in need:
            lines.append(f"    {s_.name} = {pr.doprint(deatomize(v))}")
    lines.append("    return [" + ", ".join(pr.doprint(deatomize(sp.sympify(e))) for _, e in outputs) + "]")
    ns: dict = {}
    exec("\n".join(lines), ns)  # noqa: S102 (generated from our own expressions)
    return ns["_f"]


def check_model(robot, bp, sy, d, progs) -> float:
    """The generated expressions equal the numeric recursion at random states (relative 1e-9); returns the worst."""
    nj, npb = robot.nj, len(bp["kept"])
    kin = rd.Kin(robot, float)
    rng = np.random.default_rng(99)
    n = 64
    q, qd, qdd = random_states(rng, nj, n)
    p = rng.uniform(-2, 2, (npb, n))
    env = {}
    for j in range(nj):
        env[f"qd{j + 1}"], env[f"qdd{j + 1}"] = qd[:, j], qdd[:, j]
    for key in sy.tv.keys:
        ang = sum(q[:, j] for j in key)
        lab = TrigVars.label(key)
        env[f"s{lab}"], env[f"c{lab}"] = np.sin(ang), np.cos(ang)
    for key, (a, b) in sy.rate_sums.items():
        env[a.name] = sum(qd[:, j] for j in key)
        env[b.name] = sum(qdd[:, j] for j in key)
    for k in range(npb):
        env[f"p{k}"] = p[k]
    names = list(env)
    S = [np.sin(q[:, i]) for i in range(nj)]
    C = [np.cos(q[:, i]) for i in range(nj)]
    cols = np_cols(kin, q, qd, qdd, bp["kept"] + bp["known"])
    kv = {c: float(bp["p_full_exact"][bp["idx"].index(c)]) for c in bp["known"]}
    virt = {c: p[a] for a, c in enumerate(bp["kept"])}
    virt.update(kv)
    links = rd.virtual_links(kin, virt)
    Mn = rd.crba(kin, links, S, C)
    Nn = rd.rnea(kin, links, S, C, [qd[:, i] for i in range(nj)], None)
    Kn = rd.rnea(kin, rd.virtual_links(kin, kv), S, C, [qd[:, i] for i in range(nj)],
                 [qdd[:, i] for i in range(nj)]) if kv else [0] * nj
    ref = {"Y": {f"Y[{i}][{a}]": cols[c][i] for i in range(nj) for a, c in enumerate(bp["kept"])},
           "M": {f"M[{i}][{j}]": Mn[(i, j)] for i in range(nj) for j in range(i, nj)},
           "N": {f"N[{i}]": Nn[i] for i in range(nj)}, "K": {f"tau0[{i}]": Kn[i] for i in range(nj)}}
    if "T" in progs:
        Tn = rd.rnea(kin, links, S, C, [qd[:, i] for i in range(nj)], [qdd[:, i] for i in range(nj)])
        ref["T"] = {f"tau[{i}]": Tn[i] for i in range(nj)}
    # the entries Y does not write (below a column's row band) are zero in the recursion too
    written = {lhs for lhs, _ in progs["Y"][1]}
    for lhs, r_ in ref["Y"].items():
        if lhs not in written and float(np.max(np.abs(r_))) > 1e-12:
            raise SystemExit(f"gen_robot: {robot.name}: {lhs} is not written but not zero ({np.max(np.abs(r_)):.3g})")
    worst = 0.0
    for key, (defs, outs) in progs.items():
        got = program_fn(defs, outs, names)(env)
        for (lhs, _), g_ in zip(outs, got):
            r_ = ref[key][lhs]
            g_ = np.broadcast_to(np.asarray(g_, dtype=float), (n,))
            r_ = np.broadcast_to(np.asarray(r_, dtype=float), (n,))
            if key == "M" and lhs in d["M_extra"]:
                g_ = g_ + d["M_extra_val"][lhs]
            err = float(np.max(np.abs(g_ - r_)) / max(1.0, float(np.max(np.abs(r_)))))
            worst = max(worst, err)
            if err > 1e-9:
                raise SystemExit(f"gen_robot: {robot.name}: generated {lhs} differs from the recursion ({err:.3g})")
    return worst


# ---------------------------------------------------------------------------------------------------- 5. bounds
def f32_up(x: float) -> np.float32:
    f = np.float32(x)
    if float(f) < x:
        f = np.nextafter(f, np.float32(np.inf), dtype=np.float32)
    return f


def bound_tables(robot, bp, qdep) -> dict:
    """Sensitivity tables for p = e_j (each base parameter) and for p = p_nom (float values) with the known terms,
    by an exact DFT of M, g and the Coriolis coefficients over the 5^NTRIG grid of the dependent angles."""
    nj, npb = robot.nj, len(bp["kept"])
    nt = len(qdep)
    kin = rd.Kin(robot, float)
    # the grid's sin/cos by libm (math: the same bits on every machine, unlike numpy's vectorised kernels), so the
    # tables are reproducible bit for bit: every later step is elementwise, pocketfft or a sequential sum
    sn1 = [math.sin(2.0 * math.pi * a / NGRID) for a in range(NGRID)]
    cs1 = [math.cos(2.0 * math.pi * a / NGRID) for a in range(NGRID)]
    pts = list(itertools.product(range(NGRID), repeat=nt))
    npt = len(pts)
    q = np.zeros((npt, nj))
    Sg = [np.zeros(npt) for _ in range(nj)]
    Cg = [np.ones(npt) for _ in range(nj)]
    for m, j in enumerate(qdep):
        Sg[j] = np.array([sn1[pt[m]] for pt in pts])
        Cg[j] = np.array([cs1[pt[m]] for pt in pts])
    known = [c for c in bp["known"] if bp["p_full_exact"][bp["idx"].index(c)] != 0]
    cols = bp["kept"] + known
    ncol = len(cols)

    pairs = [(j, k) for j in range(nj) for k in range(j, nj)]

    def samples(qq, sc=None):
        """(ncol, nfun, n): M_lk (l <= k), g_l, G_l,jk at the states qq, from one batched evaluation with gravity:
        qdd = e_k gives g + M e_k, qd = e_j gives g + G_jj, qd = e_j + e_k gives g + G_jj + G_kk + G_jk."""
        n = qq.shape[0]
        blocks = [(None, None)] + [(None, k) for k in range(nj)] + [((j, k), None) for j, k in pairs]
        qdb = np.zeros((len(blocks) * n, nj))
        qddb = np.zeros((len(blocks) * n, nj))
        for b_i, (vel, acc) in enumerate(blocks):
            sl = slice(b_i * n, (b_i + 1) * n)
            if vel is not None:
                qdb[sl, vel[0]] = 1.0
                qdb[sl, vel[1]] = 1.0
            if acc is not None:
                qddb[sl, acc] = 1.0
        scb = None if sc is None else ([np.tile(x, len(blocks)) for x in sc[0]], [np.tile(x, len(blocks)) for x in sc[1]])
        c = np_cols(kin, np.tile(qq, (len(blocks), 1)), qdb, qddb, cols, True, scb)
        allv = np.array([c[k] for k in cols]).reshape(ncol, nj, len(blocks), n)
        g = allv[:, :, 0, :]
        M = [allv[:, :, 1 + k, :] - g for k in range(nj)]            # M[k][:, l] = M_lk
        base = 1 + nj
        Q = {}
        for a_i, (j, k) in enumerate(pairs):
            Q[(j, k)] = allv[:, :, base + a_i, :] - g
        G = []
        for j, k in pairs:
            G.append(Q[(j, k)] if j == k else Q[(j, k)] - Q[(j, j)] - Q[(k, k)])
        fm = [M[k][:, l, :] for l in range(nj) for k in range(l, nj)]
        fg = [g[:, l, :] for l in range(nj)]
        fG = [G[a_i][:, l, :] for l in range(nj) for a_i in range(len(pairs))]
        return np.stack(fm + fg + fG, axis=1)

    smp = samples(q, (Sg, Cg))                                      # (ncol, nfun, npt)
    nfun = smp.shape[1]
    shape = (NGRID,) * nt
    coef = np.fft.fftn(smp.reshape(ncol, nfun, *shape), axes=tuple(range(2, 2 + nt))) / npt
    freq = np.array([0, 1, 2, -2, -1])
    kn = np.zeros(shape)
    knq = []                                              # |frequency| of angle m alone: d/dq_m's weights
    for m in range(nt):
        sh = [1] * nt
        sh[m] = NGRID
        kn = kn + np.abs(freq).reshape(sh)
        knq.append(np.broadcast_to(np.abs(freq).reshape(sh), shape).reshape(-1))
    # degree check: the coefficients reproduce the functions at random states of the dependent angles, for the
    # nominal parameters and for random combinations of the unit columns (a component of higher degree in any
    # column would show in a combination with random weights)
    rng = np.random.default_rng(4242)
    nr, ncomb = 6, 3
    qr = np.zeros((nr, nj))
    qr[:, qdep] = rng.uniform(-np.pi, np.pi, (nr, nt))
    direct = samples(qr)                                  # (ncol, nfun, nr)
    W = rng.uniform(-1.0, 1.0, (ncomb, ncol))
    amax = np.max(np.abs(smp), axis=2)                    # (ncol, nfun)
    worst = 0.0
    for w in W:
        cw = np.tensordot(w, coef, axes=([0], [0]))       # (nfun, *shape)
        dw = np.tensordot(w, direct, axes=([0], [0]))     # (nfun, nr)
        scale = float(np.max(np.abs(np.tensordot(w, smp, axes=([0], [0])))))
        for r in range(nr):
            acc = cw
            for m in range(nt):
                acc = np.tensordot(acc, np.exp(1j * freq * qr[r, qdep[m]]), axes=([1], [0]))
            dev = float(np.max(np.abs(acc.real - dw[:, r])))
            worst = max(worst, dev / max(scale, 1e-300))
            if dev > 1e-9 * scale + 1e-300:
                raise SystemExit(f"gen_robot: {robot.name}: the model is not a trigonometric polynomial of degree "
                                 f"<= 2 per dependent angle (reconstruction error {dev:.3g} of {scale:.3g})")
    pf32 = [float(np.float32(float(x))) for x in bp["p_exact"]]
    kf32 = [float(np.float32(float(bp["p_full_exact"][bp["idx"].index(c)]))) for c in known]
    w_nom = np.array(pf32 + kf32)

    def table(cc, am):
        """Bounds from coefficients cc (nfun, *shape) and sample maxima am (nfun,)."""
        a = np.abs(cc).reshape(nfun, -1)
        s = np.cumsum(a, axis=1)[:, -1]                    # sequential sums: the same bits on every machine
        dd = np.cumsum(a * kn.reshape(1, -1), axis=1)[:, -1]
        ddq = [np.cumsum(a * knq[m].reshape(1, -1), axis=1)[:, -1] for m in range(nt)]
        c0 = cc.reshape(nfun, -1)[:, 0].real
        h = s - a[:, 0]
        nm = nj * (nj + 1) // 2
        T = {"dm": [[0.0] * nj for _ in range(nj)], "sm": [[0.0] * nj for _ in range(nj)], "cm": [0.0] * nj,
             "hm": [0.0] * nj, "dg": [0.0] * nj, "sg": [0.0] * nj, "dgam": [0.0] * nj, "sgam": [0.0] * nj}
        # dmq[m][l] >= sum_k sup_q |dM_lk / dq_m| (one dependent angle m; the row sums, padded like dm)
        rq = [[[] for _ in range(nj)] for _ in range(nt)]
        fi = 0
        for l in range(nj):
            for k in range(l, nj):
                tq = [ddq[m][fi] * (1 + PAD_REL) + 2 * PAD_ABS * am[fi] for m in range(nt)]
                for m in range(nt):
                    rq[m][l].append(tq[m])
                    if k != l:
                        rq[m][k].append(tq[m])
                sv = f32_up(s[fi] * (1 + PAD_REL) + PAD_ABS * am[fi])
                dv = f32_up(dd[fi] * (1 + PAD_REL) + 2 * nt * PAD_ABS * am[fi])
                # the core's bounds (motion_split()) take sum_m tq_m within 1e-3 of dm: it holds by construction
                if not (1 - 1e-6) * float(dv) <= math.fsum(tq) <= (1 + 1e-6) * float(dv):
                    raise SystemExit(f"gen_robot: {robot.name}: per-angle |dM/dq| ({l}, {k}) do not sum to dm")
                T["sm"][l][k] = T["sm"][k][l] = float(sv)
                T["dm"][l][k] = T["dm"][k][l] = float(dv)
                if l == k:
                    cf = np.float32(c0[fi])
                    T["cm"][l] = float(cf)
                    T["hm"][l] = float(f32_up(h[fi] * (1 + PAD_REL) + PAD_ABS * am[fi] + abs(c0[fi] - float(cf))))
                fi += 1
        for l in range(nj):
            T["dg"][l] = float(f32_up(dd[nm + l] * (1 + PAD_REL) + 2 * nt * PAD_ABS * am[nm + l]))
            T["sg"][l] = float(f32_up(s[nm + l] * (1 + PAD_REL) + PAD_ABS * am[nm + l]))
        base = nm + nj
        npair = len(pairs)
        for l in range(nj):
            sl = slice(base + l * npair, base + (l + 1) * npair)
            T["dgam"][l] = float(f32_up(math.fsum(dd[sl] * (1 + PAD_REL) + 2 * nt * PAD_ABS * am[sl]) * (1 + 1e-15)))
            T["sgam"][l] = float(f32_up(math.fsum(s[sl] * (1 + PAD_REL) + PAD_ABS * am[sl]) * (1 + 1e-15)))
        T["dmq"] = [[float(f32_up(math.fsum(rq[m][l]) * (1 + 1e-15))) for l in range(nj)] for m in range(nt)]
        for l in range(nj):        # the core's row bound (motion_split()) takes sum_m dmq_m,l <= (1 + 1e-3) dm_row_l
            if math.fsum(T["dmq"][m][l] for m in range(nt)) > (1 + 1e-6) * math.fsum(T["dm"][l]):
                raise SystemExit(f"gen_robot: {robot.name}: per-angle |dM/dq| of row {l} above dm")
        return T

    unit = [table(coef[j], amax[j]) for j in range(npb)]
    def combo(w):
        cn = np.zeros(coef.shape[1:], dtype=complex)
        sn_ = np.zeros(smp.shape[1:])
        for j in range(ncol):                            # fixed order (no BLAS): reproducible
            cn = cn + w[j] * coef[j]
            sn_ = sn_ + w[j] * smp[j]
        return table(cn, np.max(np.abs(sn_), axis=1))

    # p_nom with the known terms as the C code writes them (float literals) and as they are (exact): the table
    # bounds both; cm is the former's
    nom = combo(w_nom)
    kex = [float(bp["p_full_exact"][bp["idx"].index(c)]) for c in known]
    if kex != kf32:
        other = combo(np.array(pf32 + kex))
        for key in ("dm", "sm"):
            nom[key] = [[max(a, b) for a, b in zip(ra, rb)] for ra, rb in zip(nom[key], other[key])]
        for key in ("dg", "sg", "dgam", "sgam"):
            nom[key] = [max(a, b) for a, b in zip(nom[key], other[key])]
        nom["dmq"] = [[max(a, b) for a, b in zip(ra, rb)] for ra, rb in zip(nom["dmq"], other["dmq"])]
        nom["hm"] = [max(h1, float(f32_up(h2 + abs(c2 - c1)))) for h1, h2, c1, c2 in
                     zip(nom["hm"], other["hm"], nom["cm"], other["cm"])]
    return {"nom": nom, "unit": unit, "degree_check_states": nr, "grid_points": npt,
            "worst_reconstruction": worst}


# ---------------------------------------------------------------------------------------------------- 5b. core extras
#: Robots whose issue-14 extras (out-of-span columns of a payload on the last link, their |dM/dp|, the payload map
#: and the sensitivity tables) come from tools/gen_model.py's PUMA-3 derivation: the paper's set-up keeps today's
#: expressions and tables bit for bit (docs/robots.md). Every other robot gets the generic extras below.
PUMA_LIBRARY = ("puma560",)
#: PUMA-3's dropped products of inertia as unmodelled torque, |dtau_i| <= a_i max|qdd| + b_i max|qd|^2 (docs/model.md
#: section 5, x 1.25): the monitor's default tau_margin_acc / tau_margin_vel2.
PUMA_TAU_MARGIN_ACC = (0.025, 0.010, 0.006)
PUMA_TAU_MARGIN_VEL2 = (0.045, 0.010, 0.002)
PUMA_TRIG = {"t->s2": "t->s[0]", "t->c2": "t->c[0]", "t->s3": "t->s[1]", "t->c3": "t->c[1]",
             "t->s23": "t->sa[0]", "t->c23": "t->ca[0]"}


def _grab_function(src: str, name: str) -> str:
    m = re.search(r"/\* [^\n]*\*/\nvoid " + re.escape(name) + r"\(.*?\n}\n", src, re.S)
    if m is None:
        raise SystemExit(f"gen_robot: {name} not found in tools/gen_model.py's output")
    txt = m.group(0).rstrip("\n")
    return re.sub(r"t->(s23|c23|s2|c2|s3|c3)\b", lambda k: PUMA_TRIG[k.group(0)], txt)


def _bounds_lists(b) -> dict:
    return {k: (np.asarray(b[k], dtype=np.float32).astype(float).tolist()) for k in BOUND_KEYS}


def core_extras(robot, bp, d, bounds, em, qdep) -> dict:
    """What the core needs beyond Y, M, N, tau0: out-of-span columns (NX of them), the payload map, the known
    inertia, |dM/dp|, the tables with sg, the default uncertainty and payload. Returns C text for the header and
    the source, the NX names, and the tables (which replace `bounds`' for the PUMA library robot)."""
    nj, npb = robot.nj, len(bp["kept"])
    unc = robot.uncertainty
    dpv = {k: (resolve_per_param(unc[k], bp["names"], k).tolist() if k in unc else [0.0] * npb)
           for k in ("dp", "dp_rel")}
    out = {"funcs": [], "decls": []}
    if robot.name in PUMA_LIBRARY:
        import gen_model as gm
        if list(qdep) != [1, 2] or [list(k) for k in em.sums] != [[1, 2]] or nj != 3:
            raise SystemExit(f"gen_robot: {robot.name}: the PUMA library needs q2, q3 and q2+q3")
        files = gm.generate()
        src = files[gm.OUT_C]
        tb = gm.model_bounds(files["_derive"])
        out["nom"] = _bounds_lists(tb["nom"])
        out["unit"] = [_bounds_lists(u) for u in tb["unit"]]
        out["xnames"] = list(gm.puma.EXTRA_NAMES)
        out["pmap"] = np.asarray(gm.puma.payload_map(), dtype=float).tolist()
        out["pay_point"] = [float(x) for x in gm.puma.PAYLOAD_POINT]
        out["pay_kg"] = float(gm.puma.PAYLOAD_RATED_KG)
        out["acc"], out["vel2"] = list(PUMA_TAU_MARGIN_ACC), list(PUMA_TAU_MARGIN_VEL2)
        for fn in ("thmb_model_gen_inertia_dabs", "thmb_model_gen_regressor_x", "thmb_model_gen_inertia_x",
                   "thmb_model_gen_bias_x", "thmb_model_gen_inertia_dabs_x"):
            out["funcs"].append(_grab_function(src, fn))
        cnt = {k: f"{v.flops} FLOP ({v.mul} mul, {v.add} add/sub, {v.neg} neg)" for k, v in files["_counts"].items()}
        out["flops"] = {k: v.flops for k, v in files["_counts"].items() if k.endswith(("_x", "dabs"))}
        out["dabs_const"] = False
    else:
        last = nj - 1
        dropped_last = [k for k in KHALIL_ORDER[:10] if pname(last, k) in bp["dropped"]]
        if dropped_last and "payload_max_kg" in unc:
            raise SystemExit(f"gen_robot: {robot.name}: a payload on the last link needs its parameters "
                             f"{', '.join(pname(last, k) for k in dropped_last)} (dropped)")
        out["nom"], out["unit"] = bounds["nom"], list(bounds["unit"])
        out["xnames"] = []
        cols = [bp["idx"].index((last, k)) for k in KHALIL_ORDER[:10]]
        out["pmap"] = [[float(bp["B"][a][c]) for c in cols] for a in range(npb)]
        out["pay_point"] = [float(x) for x in unc.get("payload_point", [0.0, 0.0, 0.0])]
        out["pay_kg"] = float(unc.get("payload_max_kg", 0.0))
        out["acc"], out["vel2"] = [0.0] * nj, [0.0] * nj
        # |dM/dp| by the tables' sups: sum_j w_j sup_q |dM_lk/dp_j| (state-independent, rigorous; the PUMA's is
        # state-dependent, generated from its closed form)
        lines, nmul, nadd = [], 0, 0
        for i in range(nj):
            for k in range(i, nj):
                terms = []
                for j in range(npb):
                    sv = out["unit"][j]["sm"][i][k]
                    if sv != 0.0:
                        terms.append(f"({c_float(sv)} * w[{j}])")
                nmul += len(terms)
                nadd += max(len(terms) - 1, 0)
                lines.append(f"    A[{i}][{k}] = {' + '.join(terms) if terms else '0.0f'};")
        lines += [f"    A[{k}][{i}] = A[{i}][{k}];" for i in range(nj) for k in range(i + 1, nj)]
        out["funcs"].append("/* A_lk = sum_j w_j sup_q |d M_lk / d p_j| >= |M(q; p + delta) - M(q; p)|_lk for |delta_j| <= w_j "
                            "(the tables' sups). */\n"
                            "void thmb_model_gen_inertia_dabs(const thmb_trig_t *t, const float w[THMB_NP], "
                            "float A[THMB_NJ][THMB_NJ])\n{\n    (void)t;\n" + "\n".join(lines) + "\n}")
        cnt = {"inertia_dabs": f"{nmul + nadd} FLOP ({nmul} mul, {nadd} add/sub, 0 neg)"}
        out["flops"] = {"inertia_dabs": nmul + nadd}
        out["dabs_const"] = True
    mk = [[0.0] * nj for _ in range(nj)]
    for lhs, v in d.get("M_extra_val", {}).items():
        i, j = (int(x) for x in re.findall(r"\d+", lhs))
        mk[i][j] = mk[j][i] = float(v)
    if d["method"] != "expanded" and any(bp["p_full_exact"][bp["idx"].index(c)] != 0 for c in bp["known"]):
        raise SystemExit(f"gen_robot: {robot.name}: known parameters with a value need the expanded derivation "
                         "(the core takes their inertia as a constant matrix)")
    out["m_known"] = mk
    nb = out["nom"]
    out["gersh"] = min(nb["cm"][l] - nb["hm"][l] - sum(nb["sm"][l][k] for k in range(nj) if k != l) for l in range(nj))
    out["dp"], out["dp_rel"] = dpv["dp"], dpv["dp_rel"]
    nx = len(out["xnames"])
    out["nx"] = nx
    ff = c_float

    def arr(v):
        return "{" + ", ".join(ff(float(x)) for x in v) + "}"
    data = [f"/* The inertia of the known terms (constant): M(q; p) - M(q; p with the known terms 0). */\n"
            f"const float thmb_model_gen_m_known[THMB_NJ][THMB_NJ] = {{{', '.join(arr(r) for r in mk)}}};",
            f"/* Defaults of the monitor's configuration: robot.toml's uncertainty (dp, dp_rel per base parameter), "
            f"the payload\n * point (last link's frame) [m] and rated payload [kg], and the unmodelled torque of the "
            f"dropped parameters. */\n"
            f"const float thmb_model_gen_dp_default[THMB_NP] = {arr(out['dp'])};\n"
            f"const float thmb_model_gen_dp_rel_default[THMB_NP] = {arr(out['dp_rel'])};\n"
            f"const float thmb_model_gen_payload_point[3] = {arr(out['pay_point'])};\n"
            f"const float thmb_model_gen_payload_rated_kg = {ff(out['pay_kg'])};\n"
            f"const float thmb_model_gen_tau_margin_acc[THMB_NJ] = {arr(out['acc'])};\n"
            f"const float thmb_model_gen_tau_margin_vel2[THMB_NJ] = {arr(out['vel2'])};"]
    if nx:
        data.append("const char *const thmb_model_gen_xparam_names[THMB_NX] = {\n    " +
                    ", ".join(f'"{n}"' for n in out["xnames"]) + "\n};")
    names = list(bp["names"]) + out["xnames"]
    data.append(f"/* Payload map: row j = d(base parameter j, then the out-of-span ones) / d(last-link parameter k), "
                f"k in Khalil's\n * order XX XY XZ YY YZ ZZ MX MY MZ M (inertia about the link frame's origin, first "
                f"moments, mass). */\n"
                "const float thmb_model_gen_payload_map[THMB_NPX][THMB_NPHI] = {\n" +
                "\n".join(f"    {arr(r)}, /* {n} */" for r, n in zip(out["pmap"], names)) + "\n};")
    out["data"] = data
    decl = ["/** Inertia of the known terms, constant. */",
            "extern const float thmb_model_gen_m_known[THMB_NJ][THMB_NJ];",
            "#define THMB_MODEL_GEN_M_KNOWN " + "{" + ", ".join(arr(r) for r in mk) + "}",
            "/** Defaults: per-parameter half-widths, payload point and rated mass, unmodelled torque coefficients. */",
            "extern const float thmb_model_gen_dp_default[THMB_NP];",
            "extern const float thmb_model_gen_dp_rel_default[THMB_NP];",
            "extern const float thmb_model_gen_payload_point[3];",
            "extern const float thmb_model_gen_payload_rated_kg;",
            "extern const float thmb_model_gen_tau_margin_acc[THMB_NJ];",
            "extern const float thmb_model_gen_tau_margin_vel2[THMB_NJ];",
            "/** d(base, then out-of-span parameters) / d(last-link parameters, Khalil order). */",
            "extern const float thmb_model_gen_payload_map[THMB_NPX][THMB_NPHI];",
            f"/** A_lk = sum_j w_j |d M_lk / d p_j| (w >= 0), full symmetric. {cnt['inertia_dabs']}. */",
            "void thmb_model_gen_inertia_dabs(const thmb_trig_t *t, const float w[THMB_NP], float A[THMB_NJ][THMB_NJ]);"]
    if nx:
        decl += ["/** Names of the out-of-span parameters, the order of px[] and of the columns of Yx. */",
                 "extern const char *const thmb_model_gen_xparam_names[THMB_NX];",
                 f"/** Out-of-span columns Yx(q, qd, qdd). {cnt['regressor_x']}. */",
                 "void thmb_model_gen_regressor_x(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],\n"
                 "                                float Yx[THMB_NJ][THMB_NX]);",
                 f"/** The out-of-span parameters' part of M(q), full symmetric. {cnt['inertia_x']}. */",
                 "void thmb_model_gen_inertia_x(const thmb_trig_t *t, const float px[THMB_NX], float M[THMB_NJ][THMB_NJ]);",
                 f"/** The out-of-span parameters' part of N(q, qd). {cnt['bias_x']}. */",
                 "void thmb_model_gen_bias_x(const thmb_trig_t *t, const float qd[THMB_NJ], const float px[THMB_NX], "
                 "float N[THMB_NJ]);",
                 f"/** A_lk = sum_j wx_j |d M_lk / d px_j (q)| (wx >= 0). {cnt['inertia_dabs_x']}. */",
                 "void thmb_model_gen_inertia_dabs_x(const thmb_trig_t *t, const float wx[THMB_NX], "
                 "float A[THMB_NJ][THMB_NJ]);"]
    out["decl"] = decl
    return out


# ---------------------------------------------------------------------------------------------------- 6. files
def _fmt(v: float) -> str:
    return c_float(v)


def _table_c(T: dict, nj: int, ind: str) -> str:
    def row(v):
        return "{" + ", ".join(_fmt(x) for x in v) + "}"

    def mat(m):
        return "{" + ", ".join(row(r) for r in m) + "}"

    dmq = f",\n{ind}.dmq = {mat(T['dmq'])}" if "dmq" in T else ""
    return (f"{ind}.dm = {mat(T['dm'])},\n{ind}.sm = {mat(T['sm'])},\n{ind}.cm = {row(T['cm'])},\n"
            f"{ind}.hm = {row(T['hm'])},\n{ind}.dg = {row(T['dg'])},\n{ind}.sg = {row(T['sg'])},\n"
            f"{ind}.dgam = {row(T['dgam'])},\n"
            f"{ind}.sgam = {row(T['sgam'])}{dmq}")


SIG = {
    "Y": ("void thmb_model_gen_regressor(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],\n"
          "                              float Y[THMB_NJ][THMB_NP])", ("t", "qd", "qdd")),
    "M": ("void thmb_model_gen_inertia(const thmb_trig_t *t, const float p[THMB_NP], float M[THMB_NJ][THMB_NJ])",
          ("t", "p")),
    "N": ("void thmb_model_gen_bias(const thmb_trig_t *t, const float qd[THMB_NJ], const float p[THMB_NP],\n"
          "                         float N[THMB_NJ])", ("t", "qd", "p")),
    "T": ("void thmb_model_gen_torque(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],\n"
          "                           const float p[THMB_NP], float tau[THMB_NJ])", ("t", "qd", "qdd", "p")),
    "K": ("void thmb_model_gen_known(const thmb_trig_t *t, const float qd[THMB_NJ], const float qdd[THMB_NJ],\n"
          "                          float tau0[THMB_NJ])", ("t", "qd", "qdd")),
}


def _voids(text: str, params) -> str:
    """(void)x; for each parameter the body does not read (no unused-parameter warning)."""
    body = text.split("{", 1)[1]
    miss = []
    for prm in params:
        probe = "t->" if prm == "t" else f"{prm}["
        if probe not in body:
            miss.append(f"    (void){prm};")
    if not miss:
        return text
    head, rest = text.split("{\n", 1)
    return head + "{\n" + "\n".join(miss) + "\n" + rest


def generate(robot) -> dict:
    t0 = time.perf_counter()
    nj = robot.nj
    bp = base_parameters(robot)
    npb = len(bp["kept"])
    if npb == 0:
        raise SystemExit(f"gen_robot: {robot.name}: no base parameter (every column dropped, known or zero)")
    sy = Symbols(nj, npb)
    method = robot.derivation
    if method == "auto":
        # expanded: up to 3 joints whose placements are quarter turns and axes along x, y or z (DH-like); a general
        # rotation makes the expansion slow and long (a 3-joint test arm: 140 s, 1527 regressor FLOP against
        # 3 s, 446 recursive)
        quarter = all(x in (-1, 0, 1) for jt in robot.joints for row in jt.R0 for x in row) and \
            all(x in (-1, 0, 1) for jt in robot.joints for x in jt.axis)
        method = "expanded" if nj <= EXPAND_MAX_NJ and quarter else "recursive"
    d = derive_expanded(robot, bp, sy) if method == "expanded" else derive_recursive(robot, bp, sy)
    # structural zeros of Y: numerically and exactly zero columns entries
    zero_y = [[False] * npb for _ in range(nj)]
    for a, c in enumerate(bp["kept"]):
        for l in range(nj):
            if all(bp["rows"][r][c] == 0 for r in range(l, len(bp["rows"]), nj)):
                zero_y[l][a] = True
                d["Y"][l][a] = sp.Integer(0)
    for l in range(nj):
        for a in range(npb):
            if d["Y"][l][a] == 0:
                zero_y[l][a] = True
    band = _y_bands(zero_y)
    outs = {
        # the zeros below a column's row band are not written (THMB_MODEL_GEN_Y_SEG; thmb_robot_gen.h)
        "Y": [(f"Y[{i}][{j}]", zero_if_empty(d["Y"][i][j])) for i in range(nj) for j in range(npb) if i <= band[j]],
        "M": [(f"M[{i}][{j}]", zero_if_empty(d["M"][(i, j)])) for i in range(nj) for j in range(i, nj)],
        "N": [(f"N[{i}]", zero_if_empty(d["N"][i])) for i in range(nj)],
        "K": [(f"tau0[{i}]", zero_if_empty(d["K"][i])) for i in range(nj)],
    }
    if "T" in d:
        # the recursive derivation's torque in one Newton-Euler pass (fewer FLOP than M qdd + N)
        outs["T"] = [(f"tau[{i}]", zero_if_empty(d["T"][i])) for i in range(nj)]
    if method == "expanded":
        progs = {}
        for k, o in outs.items():
            repl, red = sp.cse([e for _, e in o], symbols=sp.numbered_symbols("x"), optimizations="basic",
                               order="canonical")
            progs[k] = (repl, list(zip([lhs for lhs, _ in o], red)))
    else:
        progs = {k: (d["defs"][k], outs[k]) for k in outs}
    used = set()
    for defs, o in progs.values():
        for _, v in defs:
            used |= {a.name for a in v.free_symbols}
        for _, e in o:
            used |= {a.name for a in sp.sympify(e).free_symbols}
    em = Emitter(sy, nj, npb, used)
    qdep = em.qdep or [0]
    mirror = "\n".join(f"    M[{j}][{i}] = M[{i}][{j}];" for i in range(nj) for j in range(i + 1, nj))
    docs = {"Y": f"Y(q, qd, qdd), {nj}x{npb}: Y[i][j] = d tau_i / d p_j; the zeros below a column's row band not written.",
            "M": "M(q) for parameters p, the known terms included; the lower triangle mirrors the upper.",
            "N": "N(q, qd) = Y(q, qd, 0) p + tau0(q, qd, 0): Coriolis, centripetal and gravity torques.",
            "K": "tau0(q, qd, qdd): the torque of the known parameters (robot.toml model.known).",
            "T": "tau(q, qd, qdd) = M(q) qdd + N(q, qd) for parameters p, the known terms included (Newton-Euler)."}
    funcs, prs = {}, {}
    for k in [k for k in ("Y", "M", "N", "T", "K") if k in outs]:
        sig, params = SIG[k]
        if method == "expanded":
            txt, pr = em.function(sig, docs[k], outs[k], extra=d["M_extra"] if k == "M" else None,
                                  tail=mirror if k == "M" else "")
        else:
            txt, pr = em.program(sig, docs[k], progs[k][0], outs[k], tail=mirror if k == "M" else "")
            progs[k] = em.last_program                  # what is printed is what gets checked
        if re.search(r"\b(inff|nanf)\b", txt):
            raise SystemExit(f"gen_robot: {robot.name}: a constant of {SIG[k][0].split('(')[0]} is not a float")
        funcs[k], prs[k] = _voids(txt, params), pr
    check_err = check_model(robot, bp, sy, d, progs)
    fill_body, pr_fill = em.trig_fill()
    bounds = bound_tables(robot, bp, qdep)
    ext = core_extras(robot, bp, d, bounds, em, qdep)
    bounds = dict(bounds, nom=ext["nom"], unit=ext["unit"])
    files = emit_files(robot, bp, em, qdep, funcs, prs, fill_body, pr_fill, zero_y, bounds, method, ext)
    stats = {"np": npb, "method": method, "flops": {k: prs[k].flops for k in prs} | {"trig_fill": pr_fill.flops},
             "check": check_err, "gap": bp["gap"], "seconds": time.perf_counter() - t0, "bounds": bounds,
             "ntrig": len(qdep), "nang": len(em.sums), "tables": files.pop("_tables")}
    files["_stats"] = stats
    return files


def _regroup_text(bp, a: int) -> str:
    terms = [pname(*bp["kept"][a])]
    for d_i, dc in enumerate(bp["dep"]):
        b = bp["beta"][a][d_i]
        if b != 0:
            terms.append(f"{'-' if b < 0 else '+'} {abs(float(b)):.10g} {pname(*dc)}" if abs(b) != 1 else
                         f"{'-' if b < 0 else '+'} {pname(*dc)}")
    return " ".join(terms)


def _y_bands(zero_y) -> list:
    """Y's row band of each column: the running maximum of its last nonzero row (rows below it are zero)."""
    nj, npb = len(zero_y), len(zero_y[0])
    band, run = [], 0
    for j in range(npb):
        last = max((r for r in range(nj) if not zero_y[r][j]), default=0)
        run = max(run, last)
        band.append(run)
    return band


def _y_seg(zero_y) -> list:
    """Ends of Y's row bands (THMB_MODEL_GEN_Y_SEG): band R holds the columns whose running maximum of the last
    nonzero row is R."""
    band = _y_bands(zero_y)
    return [sum(1 for b in band if b <= r) for r in range(len(zero_y))]


def emit_files(robot, bp, em, qdep, funcs, prs, fill_body, pr_fill, zero_y, bounds, method, ext) -> dict:
    nj, npb = robot.nj, len(bp["kept"])
    nt, na = len(qdep), len(em.sums)
    rel = robot.folder.relative_to(ROOT) if robot.folder.is_relative_to(ROOT) else Path("robots") / robot.name
    sums_txt = ", ".join("q" + "+q".join(str(j + 1) for j in k) for k in em.sums) or "none"
    dep_txt = ", ".join(f"q{j + 1}" for j in qdep)
    pnom = [float(x) for x in bp["p_exact"]]
    tf = 2 * nt + 2 * na
    dabs_const = 1 if ext["dabs_const"] else 0
    dmq_on = 1 if "dmq" in bounds["nom"] else 0
    dmq_field = ("    float dmq[THMB_NTRIG][THMB_NJ]; /**< dmq[m][l] = sum_k sup_q |dM_lk / dq_m| for dependent angle m "
                 "alone */\n") if dmq_on else ""
    fields = "    float s[THMB_NTRIG]; /**< sin of the dependent joints' angles (order of thmb_model_gen_qdep) */\n" \
             "    float c[THMB_NTRIG]; /**< cos of the same */\n"
    if na:
        fields += ("    float sa[THMB_NANG]; /**< sin of the angle sums (thmb_model_gen_trig_fill) */\n"
                   "    float ca[THMB_NANG]; /**< cos of the same */\n")
    gen_note = (f" * generated by tools/gen_robot.py from {rel}/robot.toml, do not edit. Regenerate with\n"
                f" * `make regen-robot ROBOT={robot.name}`; `make test` fails if it differs from the generator's "
                "output.\n")
    hdr = f"""/*
 * thmb_robot.h - robot "{robot.name}": sizes and the trigonometric state of the generated model.
 *
{gen_note} *
 * {robot.title}: {nj} revolute joints, {npb} base parameters.
 * thmb_trig_t holds everything Y, M, N need from q: s[i], c[i] = sin, cos of the angle of joint
 * thmb_model_gen_qdep[i] ({dep_txt}); sa[i], ca[i] = sin, cos of the angle sums ({sums_txt}), which
 * thmb_model_gen_trig_fill() computes from s and c. Every field is a float in [-1, 1].
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_ROBOT_H
#define THMB_ROBOT_H

#define THMB_ROBOT_NAME "{robot.name}"
#define THMB_NJ {nj}          /* monitored joints, 1..6 */
#define THMB_NP {npb}          /* base parameters (columns of Y) */
#define THMB_NTRIG {nt}       /* joints whose angle the model depends on */
#define THMB_NANG {na}        /* angle sums the model uses{' (thmb_trig_t has no sa/ca)' if not na else ''} */
#define THMB_TRIG_NFLOAT {tf} /* floats in thmb_trig_t: 2 NTRIG + 2 NANG */
#define THMB_NX {ext['nx']}          /* out-of-span parameters of a payload on the last link{(': ' + ' '.join(ext['xnames'])) if ext['nx'] else ''} */
#define THMB_NPX (THMB_NP + THMB_NX) /* base plus out-of-span parameters */
#define THMB_NPHI 10       /* inertial parameters of one link (Khalil order XX XY XZ YY YZ ZZ MX MY MZ M) */
#define THMB_MODEL_DABS_CONST {dabs_const}  /* 1: thmb_model_gen_inertia_dabs() does not depend on the state */
#define THMB_MODEL_DMQ {dmq_on}         /* 1: the bound tables hold |dM/dq_m| per dependent angle m (dmq); 0: only the sum */

typedef struct {{
{fields}}} thmb_trig_t;

#endif /* THMB_ROBOT_H */
"""
    cnt = {k: _cnt(prs[k]) for k in prs}
    has_t = "T" in prs
    torque_flops_h = f" *   thmb_model_gen_torque     {prs['T'].flops}\n" if has_t else ""
    torque_flops_c = f" *   thmb_model_gen_torque     {cnt['T']}\n" if has_t else ""
    torque_decl = ("\n/** tau(q, qd, qdd) = M(q) qdd + N(q, qd) for base parameters p, the known terms included, in one\n"
                   f" * Newton-Euler pass. {cnt['T']}. */\n{SIG['T'][0]};\n") if has_t else ""
    torque_func = f"\n{funcs['T']}\n" if has_t else ""
    ghdr = f"""/*
 * thmb_robot_gen.h - the generated model of robot "{robot.name}" (thmb_robot_gen.c): functions and data.
 *
{gen_note} *
 * The functions do not validate anything: the core checks the arguments and calls them. Y's structural zeros
 * are literal 0.0f in the code and 1 in thmb_model_gen_y_zero. FLOPs (mul + add/sub + neg in the code):
 *   thmb_model_gen_trig_fill  {pr_fill.flops}
 *   thmb_model_gen_regressor  {prs['Y'].flops}
 *   thmb_model_gen_inertia    {prs['M'].flops}
 *   thmb_model_gen_bias       {prs['N'].flops}
{torque_flops_h} *   thmb_model_gen_known      {prs['K'].flops}
 *
 * SPDX-License-Identifier: MIT
 */
#ifndef THMB_ROBOT_GEN_H
#define THMB_ROBOT_GEN_H

#include "thmb_robot.h"

/** Joint index (0-based) of each dependent angle: t->s[i] = sin q[thmb_model_gen_qdep[i]]. */
extern const int thmb_model_gen_qdep[THMB_NTRIG];

/** Sensitivity bounds of the model over all q (docs/robots.md): N - g = sum_(j<=k) G_l,jk(q) qd_j qd_k. */
typedef struct {{
    float dm[THMB_NJ][THMB_NJ]; /**< sum over dependent angles m of sup_q |dM_lk / dq_m| */
    float sm[THMB_NJ][THMB_NJ]; /**< sup_q |M_lk| */
    float cm[THMB_NJ];          /**< mean over q of M_ll (signed, nearest float) */
    float hm[THMB_NJ];          /**< sup_q |M_ll - cm_l| */
    float dg[THMB_NJ];          /**< sum over m of sup_q |d g_l / dq_m| (gravity torque) */
    float sg[THMB_NJ];          /**< sup_q |g_l| */
    float dgam[THMB_NJ];        /**< sum over the NJ(NJ+1)/2 Coriolis coefficients G_l,jk of their dg-like bounds */
    float sgam[THMB_NJ];        /**< sum over the same coefficients of sup_q |G_l,jk| */
{dmq_field}}} thmb_model_gen_bounds_t;

/** For p = thmb_model_p_nom exactly (float values), the known terms included. */
extern const thmb_model_gen_bounds_t thmb_model_gen_bounds_nom;
/** For p = e_j (unit base parameter j, then the out-of-span ones), no known terms. */
extern const thmb_model_gen_bounds_t thmb_model_gen_bounds_unit[THMB_NPX];

/** Nominal base parameters (robot.toml's data through the regrouping, rounded to float). */
extern const float thmb_model_p_nom[THMB_NP];
/** Names of the base parameters, the order of p[] and of the columns of Y. */
extern const char *const thmb_model_gen_param_names[THMB_NP];
/** Names of the monitored joints. */
extern const char *const thmb_model_gen_joint_names[THMB_NJ];
/** 1 where Y[i][j] is structurally zero. */
extern const unsigned char thmb_model_gen_y_zero[THMB_NJ][THMB_NP];
/** The same as an initializer (the core keeps a copy its compiler sees) and thmb_model_gen_qdep as a bit mask. */
#define THMB_MODEL_GEN_Y_ZERO {{{', '.join('{' + ', '.join('1U' if z else '0U' for z in row) + '}' for row in zero_y)}}}
/** Y's row bands: for each R, the columns j < THMB_MODEL_GEN_Y_SEG[R] not in an earlier band have no nonzero in a row
 * below R (rows R + 1 .. NJ - 1 structurally zero; a column's band is the largest last nonzero row of it and of the
 * columns before it, so the bands hold for any column order). */
#define THMB_MODEL_GEN_Y_SEG {{{', '.join(str(x) for x in _y_seg(zero_y))}}}
#define THMB_MODEL_GEN_QDEP_MASK {sum(1 << j for j in qdep)}U
#define THMB_MODEL_GEN_QDEP {{{', '.join(str(j) for j in qdep)}}}
/** 1: thmb_model_gen_torque() is generated (the recursive derivation: one Newton-Euler pass, fewer FLOP than
 * M qdd + N); 0: it is not, and the core takes M^ v + N^. */
#define THMB_MODEL_GEN_TORQUE {1 if 'T' in prs else 0}
/** 1: the tables prove M(p_nom) SPD for every q (Gershgorin: min_l cm_l - hm_l - sum_(k != l) sm_lk = {ext['gersh']:.4g}{' > 0' if ext['gersh'] > 0 else ', not > 0'});
 * 0: they cannot, and thmb_init() checks M^ at its eps grid's states instead (the step's LDL^T checks every state). */
#define THMB_MODEL_GEN_SPD_PROOF {1 if ext['gersh'] > 0 else 0}

/** sa/ca of *t from its s/c (angle-sum formulas). {pr_fill.flops} FLOP. */
void thmb_model_gen_trig_fill(thmb_trig_t *t);

/** Y(q, qd, qdd), {nj}x{npb}, row-major: tau = Y p + tau0. {cnt['Y']}. Writes the entries of each column's row band
 * (rows 0 .. R, THMB_MODEL_GEN_Y_SEG), not the zeros below it: a caller that reads Y whole zeroes it first. */
{SIG['Y'][0]};

/** M(q) for base parameters p, the known terms included, full symmetric. {cnt['M']}. */
{SIG['M'][0]};

/** N(q, qd) for base parameters p (Coriolis, centripetal, gravity), the known terms included. {cnt['N']}. */
{SIG['N'][0]};

/** tau0(q, qd, qdd): the known torque. {cnt['K']}. */
{SIG['K'][0]};
{torque_decl}
{chr(10).join(ext['decl'])}

#endif /* THMB_ROBOT_GEN_H */
"""
    tb_row = 2 * nj * nj + 5 * nj + (nt * nj if dmq_on else 0)
    tb_floats = tb_row * (npb + 1)
    known_txt = ", ".join(f"{pname(*c)} = {float(bp['p_full_exact'][bp['idx'].index(c)]):.8g}"
                          for c in bp["known"]) or "none"
    dropped_nz = [(n, float(bp_v)) for n, bp_v in zip(bp["full_names"], robot.p_full_exact())
                  if n in bp["dropped"] and bp_v != 0]
    drop_txt = ", ".join(bp["dropped"]) or "none"
    if dropped_nz:
        drop_txt += " (nonzero in the data: " + ", ".join(f"{n} = {v:.8g}" for n, v in dropped_nz) + ")"
    src = f"""/*
 * thmb_robot_gen.c - robot "{robot.name}" ({robot.title}): regressor Y, inertia M, bias N, known torque tau0
 * and the sensitivity tables, single precision.
 *
{gen_note} *
 * Source: {robot.source or robot.kind}.
 * Derivation: {method} (tools/gen_robot.py). Base parameters: p_base = B p_full (robot.json "B"); dropped
 * (assumed 0): {drop_txt}; known: {known_txt}.
 * Inputs: thmb_trig_t (s, c of {dep_txt}; sums {sums_txt}), qd, qdd, p; no trig call, no division, no branch.
 * FLOP counts (operators in the code below, loads/stores not counted):
 *   thmb_model_gen_trig_fill  {_cnt(pr_fill)}
 *   thmb_model_gen_regressor  {cnt['Y']}
 *   thmb_model_gen_inertia    {cnt['M']}
 *   thmb_model_gen_bias       {cnt['N']}
{torque_flops_c} *   thmb_model_gen_known      {cnt['K']}
 * Tables: {npb + 1} x {tb_row} floats ({tb_floats * 4} bytes), exact DFT over {bounds['grid_points']} grid points,
 * rounded outward (pad {PAD_REL:.3g} relative + {PAD_ABS:g} of the entry's largest sample).
 *
 * SPDX-License-Identifier: MIT
 */
#include "thmb_robot_gen.h"

#include <math.h>

const int thmb_model_gen_qdep[THMB_NTRIG] = {{{', '.join(str(j) for j in qdep)}}};

/* Nominal base parameters: {', '.join(f'{n} = {v:.8g}' for n, v in zip(bp['names'], pnom))}. */
const float thmb_model_p_nom[THMB_NP] = {{
{chr(10).join(f'    {c_float(v)}, /* {n} */' for n, v in zip(bp['names'], pnom))}
}};

const char *const thmb_model_gen_param_names[THMB_NP] = {{
    {', '.join(f'"{n}"' for n in bp['names'])}
}};

const char *const thmb_model_gen_joint_names[THMB_NJ] = {{
    {', '.join(f'"{n}"' for n in robot.joint_names)}
}};

const unsigned char thmb_model_gen_y_zero[THMB_NJ][THMB_NP] = {{
{(','+chr(10)).join('    {' + ', '.join('1U' if z else '0U' for z in row) + '}' for row in zero_y)}
}};

/* sa/ca from s/c: sin(a + b) = sa cb + ca sb, cos(a + b) = ca cb - sa sb. */
void thmb_model_gen_trig_fill(thmb_trig_t *t)
{{
{fill_body}
}}

{funcs['Y']}

{funcs['M']}

{funcs['N']}
{torque_func}
{funcs['K']}

const thmb_model_gen_bounds_t thmb_model_gen_bounds_nom = {{
{_table_c(bounds['nom'], nj, '    ')}
}};

const thmb_model_gen_bounds_t thmb_model_gen_bounds_unit[THMB_NPX] = {{
{(','+chr(10)).join('    { /* ' + n + ' */' + chr(10) + _table_c(T, nj, '        ') + chr(10) + '    }' for n, T in zip(list(bp['names']) + ext['xnames'], bounds['unit']))}
}};

{(chr(10) + chr(10)).join(ext['data'])}

{(chr(10) + chr(10)).join(ext['funcs'])}
"""
    js = robot_json(robot, bp, em, qdep, prs, pr_fill, zero_y, bounds, method, tb_floats)
    return {"thmb_robot.h": hdr, "thmb_robot_gen.h": ghdr, "thmb_robot_gen.c": src, "robot.json": js,
            "_tables": tb_floats}


def robot_json(robot, bp, em, qdep, prs, pr_fill, zero_y, bounds, method, tb_floats) -> str:
    nj, npb = robot.nj, len(bp["kept"])
    names = bp["full_names"]
    unc = {}
    for key, v in robot.uncertainty.items():
        if key in ("dp", "dp_rel"):
            try:
                unc[key] = resolve_per_param(v, bp["names"], key).tolist()
            except RobotError as e:
                raise SystemExit(f"gen_robot: {robot.name}: {e}") from None
        else:
            unc[key] = v
    unit_of = []
    for i, k in bp["kept"]:
        unit_of.append(UNITS.get(k, "kg*m^2"))
    chain = []
    for jt, L in zip(robot.joints, robot.links):
        chain.append({"joint": jt.name, "link": L.name,
                      "R0": [[float(x) for x in r] for r in jt.R0], "p0": [float(x) for x in jt.p0],
                      "axis": [float(x) for x in jt.axis],
                      "params": {k: float(v) for k, v in L.params().items()}})
    out = {
        "format": 1,
        "generator": "tools/gen_robot.py",
        "name": robot.name, "title": robot.title, "source": robot.source, "kind": robot.kind,
        "nj": nj, "np": npb, "ntrig": len(qdep), "nang": len(em.sums),
        "qdep": list(qdep), "angle_sums": [list(k) for k in em.sums],
        "joint_names": robot.joint_names,
        "param_names": bp["names"], "param_units": unit_of,
        "p_nom": [float(x) for x in bp["p_exact"]],
        "p_nom_f32": [float(np.float32(float(x))) for x in bp["p_exact"]],
        "full_names": names,
        "p_full": [float(x) for x in bp["p_full_exact"]],
        "p_full_data": [float(x) for x in robot.p_full_exact()],
        "indep": [pname(*c) for c in bp["kept"]],
        "dep": [pname(*c) for c in bp["dep"]],
        "zero_columns": [pname(*c) for c in bp["zero"]],
        "dropped": bp["dropped"],
        "known": [pname(*c) for c in bp["known"]],
        "known_values": [float(bp["p_full_exact"][bp["idx"].index(c)]) for c in bp["known"]],
        "B": [[float(x) for x in row] for row in bp["B"]],
        "regrouping": {n: _regroup_text(bp, a) for a, n in enumerate(bp["names"])},
        "gravity_base": [float(x) for x in robot.gravity], "gravity_root": robot.gravity_root,
        "chain": chain,
        "urdf": robot.urdf,
        "limits": robot.limits, "sensors": robot.sensors, "uncertainty": unc,
        "derivation": method,
        "flops": {"trig_fill": pr_fill.flops, "regressor": prs["Y"].flops, "inertia": prs["M"].flops,
                  "bias": prs["N"].flops, "known": prs["K"].flops} | ({"torque": prs["T"].flops} if "T" in prs else {}),
        "y_zero": [[int(z) for z in row] for row in zero_y],
        "tables": {"floats": tb_floats, "bytes": 4 * tb_floats, "grid_points": bounds["grid_points"],
                   "pad_rel": PAD_REL, "pad_abs": PAD_ABS},
        "bounds_nom": bounds["nom"], "bounds_unit": bounds["unit"],
    }
    return json.dumps(out, indent=1) + "\n"


# ---------------------------------------------------------------------------------------------------- CLI
def write(files: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for rel in GEN_FILES:
        (out / rel).write_text(files[rel])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("robots", nargs="*", help="robots/<name> folders (or shipped names)")
    ap.add_argument("--all", action="store_true", help="every shipped robot (robots/*/robot.toml)")
    ap.add_argument("--out", type=Path, help="write into this folder (one robot) instead of robots/<name>/gen")
    ap.add_argument("--check", action="store_true", help="regenerate into a temp dir and diff with the tree")
    ap.add_argument("--stats", action="store_true", help="print the figures, write nothing")
    a = ap.parse_args(argv)
    names = list(a.robots) + (shipped_robots() if a.all else [])
    if not names:
        ap.error("name a robot folder or use --all")
    if a.out and len(names) != 1:
        ap.error("--out needs exactly one robot")
    bad = 0
    for nm in names:
        try:
            robot = load_robot(nm)
        except RobotError as e:
            print(f"gen_robot: {e}", file=sys.stderr)
            return 2
        files = generate(robot)
        st = files["_stats"]
        fl = st["flops"]
        nb = st["tables"]
        fig = (f"{robot.name}: NJ {robot.nj}, NP {st['np']}, NTRIG {st['ntrig']}, NANG {st['nang']}, "
               f"{st['method']}; FLOP regressor {fl['Y']}, inertia {fl['M']}, bias {fl['N']}, known {fl['K']}, "
               f"trig_fill {fl['trig_fill']}; tables {nb} floats ({4 * nb} B); rank gap {st['gap'][0]:.2g} / "
               f"{st['gap'][1]:.2g}; check {st['check']:.1e}; {st['seconds']:.1f} s")
        if a.stats:
            print(fig)
            continue
        if a.check:
            with tempfile.TemporaryDirectory() as tmp:
                write(files, Path(tmp))
                nd = 0
                for rel in GEN_FILES:
                    new = (Path(tmp) / rel).read_text()
                    cur_p = robot.gen_dir() / rel
                    cur = cur_p.read_text() if cur_p.exists() else ""
                    if new != cur:
                        nd += 1
                        sys.stdout.writelines(list(difflib.unified_diff(
                            cur.splitlines(True), new.splitlines(True), f"a/{rel}", f"b/{rel} (regenerated)"))[:200])
                        print(f"gen_robot --check: {robot.name}/gen/{rel} differs (run `make regen-robot "
                              f"ROBOT={robot.name}`)")
                bad += nd
                print(f"{fig}; {len(GEN_FILES) - nd} of {len(GEN_FILES)} files identical")
            continue
        out = a.out or robot.gen_dir()
        write(files, out)
        print(f"{fig}; wrote {out}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

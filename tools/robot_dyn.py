"""robot_dyn.py - rigid-body dynamics of a thmb robot chain, written once for any scalar type.

The same code runs on numpy arrays (vectorised over states: the generator's rank test, bound tables and checks),
on fractions.Fraction (exact: the regrouping matrix beta) and on SymPy expressions (the recursive derivation whose
CSE becomes C). Chain data come from thmb_host.robot (exact rationals); :class:`Kin` converts them to the
scalar type once. Conventions (docs/robots.md): joint i's frame is its link's frame; R0_i, p0_i place it in frame
i-1 at q_i = 0; it turns by q_i about its unit axis a_i (in frame i). Parameters about the frame origin, in
Pinocchio's order plus the armature (thmb_host.robot.FULL_KINDS). Gravity enters as the base acceleration -g.

    tau_j = a_j . n_j + Ia_j qdd_j   (n_j: moment at origin j of the wrench of links j..n)
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))
from thmb_host.robot import (FULL_KINDS, cross, dot, mm, mt, mtv, mv, rot_axis, smul, ssum,  # noqa: E402
                             transform_inertial, vadd, vscale)

ZERO3 = [0, 0, 0]


class Kin:
    """The chain's constants converted by ``conv`` (float, Fraction or sympy.Rational)."""

    def __init__(self, robot, conv):
        def c(x):
            return 0 if x == 0 else (1 if x == 1 else (-1 if x == -1 else conv(x)))

        self.nj = robot.nj
        self.R0 = [[[c(x) for x in r] for r in j.R0] for j in robot.joints]
        self.p0 = [[c(x) for x in j.p0] for j in robot.joints]
        self.axis = [[c(x) for x in j.axis] for j in robot.joints]
        self.g = [c(x) for x in robot.gravity]
        self.conv = c
        self.let = _identity

    def lv(self, v):
        """Each component through ``let`` (the symbolic path names every intermediate: see gen_robot.Tape)."""
        return [self.let(x) for x in v]


def _identity(x):
    return x


def rotations(kin: Kin, S, C):
    """R_i = R0_i Rot(a_i, q_i): frame i in frame i-1, from S[i] = sin q_i, C[i] = cos q_i."""
    return [[kin.lv(r) for r in mm(kin.R0[i], rot_axis(kin.axis[i], S[i], C[i]))] for i in range(kin.nj)]


def outward(kin: Kin, R, qd, qdd, gravity: bool = True):
    """Angular velocity w, angular acceleration wd and origin acceleration vd (gravity as -g) of every link, in
    its own frame. qd / qdd: None means zero."""
    w, wd, vd = [], [], []
    wp, wdp = ZERO3, ZERO3
    vdp = vscale(-1, kin.g) if gravity else ZERO3
    for i in range(kin.nj):
        a = kin.axis[i]
        qdi = 0 if qd is None else qd[i]
        qddi = 0 if qdd is None else qdd[i]
        RT_w = kin.lv(mtv(R[i], wp))
        wi = kin.lv(vadd(RT_w, vscale(qdi, a)))
        wdi = kin.lv(vadd(vadd(mtv(R[i], wdp), cross(RT_w, vscale(qdi, a))), vscale(qddi, a)))
        p = kin.p0[i]
        vdi = kin.lv(mtv(R[i], kin.lv(vadd(vdp, vadd(cross(wdp, p), cross(wp, kin.lv(cross(wp, p))))))))
        w.append(wi)
        wd.append(wdi)
        vd.append(vdi)
        wp, wdp, vdp = wi, wdi, vdi
    return w, wd, vd


_E = ([1, 0, 0], [0, 1, 0], [0, 0, 1])
_JIDX = {"XX": (0, 0), "XY": (0, 1), "YY": (1, 1), "XZ": (0, 2), "YZ": (1, 2), "ZZ": (2, 2)}


def unit_wrench(kind: str, w, wd, vd):
    """(f, n) at the link's origin for the unit value of one inertial parameter kind (not Ia)."""
    if kind == "M":
        return vd, ZERO3
    if kind in ("MX", "MY", "MZ"):
        e = _E["XYZ".index(kind[1])]
        f = vadd(cross(wd, e), cross(w, cross(w, e)))
        return f, cross(e, vd)
    a, b = _JIDX[kind]
    Jw = [0, 0, 0]
    Jwd = [0, 0, 0]
    Jw[a], Jwd[a] = w[b], wd[b]
    if a != b:
        Jw[b], Jwd[b] = w[a], wd[a]
    return ZERO3, vadd(Jwd, cross(w, Jw))


def back_torques(kin: Kin, R, i: int, f, n):
    """Joint torques tau_0..tau_i of the wrench (f, n) acting on link i (0-based), moved down the chain."""
    tau = [0] * kin.nj
    f, n = kin.lv(f), kin.lv(n)
    for j in range(i, -1, -1):
        tau[j] = kin.let(dot(kin.axis[j], n))
        if j > 0:
            Rf = kin.lv(mv(R[j], f))
            n = kin.lv(vadd(mv(R[j], n), cross(kin.p0[j], Rf)))
            f = Rf
    return tau


def regressor_columns(kin: Kin, S, C, qd, qdd, cols, gravity: bool = True):
    """{(i, kind): [tau_0 .. tau_{n-1}]} for the requested full-parameter columns (i 0-based link index)."""
    R = rotations(kin, S, C)
    w, wd, vd = outward(kin, R, qd, qdd, gravity)
    out = {}
    for i, kind in cols:
        if kind == "Ia":
            col = [0] * kin.nj
            col[i] = 0 if qdd is None else qdd[i]
        else:
            f, n = unit_wrench(kind, w[i], wd[i], vd[i])
            col = back_torques(kin, R, i, f, n)
        out[(i, kind)] = col
    return out


def virtual_links(kin: Kin, values: dict):
    """Per-link (m, h, J, Ia) of a 'virtual' robot whose full parameters are values[(i, kind)] (others 0)."""
    links = []
    for i in range(kin.nj):
        v = {k: values.get((i, k), 0) for k in FULL_KINDS}
        J = [[v["XX"], v["XY"], v["XZ"]], [v["XY"], v["YY"], v["YZ"]], [v["XZ"], v["YZ"], v["ZZ"]]]
        links.append((v["M"], [v["MX"], v["MY"], v["MZ"]], J, v["Ia"]))
    return links


def rnea(kin: Kin, links, S, C, qd, qdd, gravity: bool = True):
    """Inverse dynamics tau(q, qd, qdd) of the virtual robot ``links`` (virtual_links)."""
    R = rotations(kin, S, C)
    w, wd, vd = outward(kin, R, qd, qdd, gravity)
    nj = kin.nj
    fs, ns = [None] * nj, [None] * nj
    for i in range(nj):
        m, h, J, _ = links[i]
        f = vadd(vadd(vscale(m, vd[i]), cross(wd[i], h)), cross(w[i], kin.lv(cross(w[i], h))))
        n = vadd(vadd(mv(J, wd[i]), cross(w[i], kin.lv(mv(J, w[i])))), cross(h, vd[i]))
        fs[i], ns[i] = kin.lv(f), kin.lv(n)
    tau = [0] * nj
    F, N = ZERO3, ZERO3
    for i in range(nj - 1, -1, -1):
        if i < nj - 1:
            RF = kin.lv(mv(R[i + 1], F))
            N = kin.lv(vadd(vadd(ns[i], mv(R[i + 1], N)), cross(kin.p0[i + 1], RF)))
            F = kin.lv(vadd(fs[i], RF))
        else:
            F, N = fs[i], ns[i]
        qddi = 0 if qdd is None else qdd[i]
        tau[i] = kin.let(ssum((dot(kin.axis[i], N), smul(links[i][3], qddi))))
    return tau


def crba(kin: Kin, links, S, C):
    """Joint-space inertia M(q) of the virtual robot (upper triangle M[i][j], i <= j, as a dict), armature
    included, by composite bodies: composite (m, h, J) of links i..n in frame i; column i is the momentum of a
    unit rate about a_i, moved down the chain."""
    R = rotations(kin, S, C)
    nj = kin.nj
    comp = [None] * nj
    for i in range(nj - 1, -1, -1):
        m, h, J, _ = links[i]
        if i < nj - 1:
            cm, ch, cJ = transform_inertial(R[i + 1], kin.p0[i + 1], *comp[i + 1])
            m = kin.let(ssum((m, cm)))
            h = kin.lv(vadd(h, ch))
            J = [kin.lv([ssum((J[a][b], cJ[a][b])) for b in range(3)]) for a in range(3)]
        comp[i] = (m, h, J)
    M = {}
    for i in range(nj):
        m, h, J = comp[i]
        a = kin.axis[i]
        f = kin.lv(cross(a, h))
        n = kin.lv(mv(J, a))
        for j in range(i, -1, -1):
            v = dot(kin.axis[j], n)
            M[(j, i)] = kin.let(ssum((v, links[i][3])) if j == i else v)
            if j > 0:
                Rf = kin.lv(mv(R[j], f))
                n = kin.lv(vadd(mv(R[j], n), cross(kin.p0[j], Rf)))
                f = Rf
    return M


__all__ = ["Kin", "rotations", "outward", "unit_wrench", "back_torques", "regressor_columns", "virtual_links",
           "rnea", "crba", "mt"]

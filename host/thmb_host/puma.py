"""PUMA 560 joints 1-3 (AKB86 data set): the one parameter table, its base parameters, and a Pinocchio plant.

Everything here is computed from ``data/puma560_akb.toml`` (the single cited table); no number is repeated.

Parameter kinds (docs/model.md):

* **link (origin) parameters** -- per link i, in Khalil's order ``XXi XYi XZi YYi YZi ZZi MXi MYi MZi Mi``:
  the inertia about the origin of frame i (kg*m^2), the first moments m*r (kg*m) and the mass (kg), plus the
  reflected motor inertias ``Ia1..Ia3 = Jm*G^2`` (kg*m^2). See :func:`origin_params`.
* **base parameters** -- the 9 regrouped combinations the joint torques actually depend on once the three
  small products of inertia are dropped, in the order of ``PARAM_NAMES`` (the columns of the C regressor Y),
  with ``Ia3`` separate and known. See :func:`base_params`.

    >>> from thmb_host import puma
    >>> round(float(puma.P_AKB[0]), 5)       # ZZ1R, motor inertia Ia1 included
    4.0325
"""
from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

TABLE_PATH = Path(__file__).resolve().parent / "data" / "puma560_akb.toml"

#: Khalil's order of the 10 link-frame parameters of one link.
KHALIL = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
#: Names of the 9 base parameters, in the order of p[] and of the columns of the regressor.
PARAM_NAMES = ("ZZ1R", "XX2R", "XZ2R", "ZZ2R", "MX2R", "MY2R", "XX3R", "ZZ3", "MY3")
#: The link parameter each base parameter keeps (coefficient 1); its regressor column is that parameter's column.
KEPT = ("ZZ1", "XX2", "XZ2", "ZZ2", "MX2", "MY2", "XX3", "ZZ3", "MY3")
#: Link-frame products of inertia that the 9-parameter model drops (base parameters XY2R, YZ2R, YZ3).
DROPPED = ("XY2", "YZ2", "YZ3")
#: Units of the base parameters.
PARAM_UNITS = ("kg*m^2",) * 4 + ("kg*m",) * 2 + ("kg*m^2",) * 2 + ("kg*m",)

NJ = 3


def load_table(path: str | Path = TABLE_PATH) -> dict:
    """The parsed TOML table: ``{"name", "source", "gravity": {"g0"}, "link": [3 dicts]}``."""
    with open(path, "rb") as f:
        tab = tomllib.load(f)
    links = tab["link"]
    if len(links) != NJ:
        raise ValueError(f"{path}: expected {NJ} [[link]] tables, found {len(links)}")
    need = ("alpha_deg", "a", "d", "m", "r", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz", "Jm", "G")
    for i, L in enumerate(links, 1):
        missing = [k for k in need if k not in L]
        extra = [k for k in L if k not in need]
        if missing or extra:
            raise ValueError(f"{path}: link {i}: missing keys {missing}, unknown keys {extra}")
        if len(L["r"]) != 3:
            raise ValueError(f"{path}: link {i}: r needs 3 components")
    return tab


TABLE = load_table()
#: The three [[link]] entries of the table (alpha_deg, a, d, m, r, Ixx..Ixz about the COM, Jm, G).
LINKS = TABLE["link"]
#: Gravity in the base frame [m/s^2].
G0 = np.array(TABLE["gravity"]["g0"], dtype=float)
#: Default payload point on link 3 (the wrist centre, frame 3) [m] and the rated payload [kg].
PAYLOAD_POINT = np.array(TABLE["payload"]["point"], dtype=float)
PAYLOAD_RATED_KG = float(TABLE["payload"]["rated_kg"])
#: The out-of-span parameters: link-3 parameters a payload makes non-zero that the 9 base parameters cannot
#: express (the columns THMB_NX of the C model, in this order).
EXTRA_NAMES = ("MX3", "XY3", "XZ3", "YZ3")


def sin_cos_deg(deg: float) -> tuple[float, float]:
    """sin and cos of an angle in degrees, exact for multiples of 90 degrees (so cos(-90) is 0, not 6e-17)."""
    q, rem = divmod(float(deg), 90.0)
    if rem == 0.0:
        return ((0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0))[int(q) % 4]
    x = math.radians(deg)
    return math.sin(x), math.cos(x)


def inertia_com(L: dict) -> np.ndarray:
    """3x3 inertia of a link about its centre of mass (frame-i axes) from a [[link]] entry."""
    return np.array([[L["Ixx"], L["Ixy"], L["Ixz"]],
                     [L["Ixy"], L["Iyy"], L["Iyz"]],
                     [L["Ixz"], L["Iyz"], L["Izz"]]], dtype=float)


def _link_origin(L: dict) -> dict:
    m = float(L["m"])
    r = np.array(L["r"], dtype=float)
    # parallel-axis rule: I_o = I_c + m (|r|^2 E - r r^T)
    Io = inertia_com(L) + m * (float(r @ r) * np.eye(3) - np.outer(r, r))
    ms = m * r
    return {"XX": Io[0, 0], "XY": Io[0, 1], "XZ": Io[0, 2], "YY": Io[1, 1], "YZ": Io[1, 2], "ZZ": Io[2, 2],
            "MX": ms[0], "MY": ms[1], "MZ": ms[2], "M": m}


def payload_params(mass: float, point) -> dict:
    """Link-frame parameters of a point mass ``mass`` [kg] at ``point`` (frame 3) [m]: keys ``XX3 .. M3``."""
    m = float(mass)
    rx, ry, rz = (float(x) for x in point)
    return {"XX3": m * (ry * ry + rz * rz), "XY3": -m * rx * ry, "XZ3": -m * rx * rz, "YY3": m * (rx * rx + rz * rz),
            "YZ3": -m * ry * rz, "ZZ3": m * (rx * rx + ry * ry), "MX3": m * rx, "MY3": m * ry, "MZ3": m * rz,
            "M3": m}


def origin_params(delta=None, drop_products: bool = False, payload=None) -> dict:
    """Link-frame parameters of the table: keys ``XX1 .. M3`` (Khalil order per link) and ``Ia1 .. Ia3``.

    drop_products: zero XY2, YZ2 and YZ3 (the products the 9-parameter model drops).
    delta: optional 9 base-parameter errors, applied by :func:`apply_base_delta`.
    payload: optional ``(mass [kg], point [m, frame 3])``: a point mass rigidly attached to link 3, added to its
    parameters (after drop_products, so a payload's products of inertia are kept).
    """
    out: dict[str, float] = {}
    for i, L in enumerate(LINKS, 1):
        for k, v in _link_origin(L).items():
            out[f"{k}{i}"] = float(v)
    for i, L in enumerate(LINKS, 1):
        out[f"Ia{i}"] = float(L["Jm"]) * float(L["G"]) ** 2
    if drop_products:
        for k in DROPPED:
            out[k] = 0.0
    if delta is not None:
        out = apply_base_delta(delta, out)
    if payload is not None:
        for k, v in payload_params(*payload).items():
            out[k] = out[k] + v
    return out


def apply_base_delta(delta9, origin: dict | None = None) -> dict:
    """Map a base-parameter error onto link parameters: a copy of ``origin`` (default: the table's) with
    ``delta9[j]`` added to the kept link parameter ``KEPT[j]`` (ZZ1 XX2 XZ2 ZZ2 MX2 MY2 XX3 ZZ3 MY3; for ZZ1R to
    the motor inertia Ia1, which enters the torques exactly as ZZ1), masses unchanged. Each kept parameter enters only its own base parameter, with coefficient 1, so
    ``base_params(apply_base_delta(d, o)) == base_params(o) + d`` (up to rounding of the additions)."""
    d = np.asarray(delta9, dtype=float).reshape(-1)
    if d.shape != (len(KEPT),):
        raise ValueError(f"delta needs {len(KEPT)} values, got {d.shape}")
    out = dict(origin_params() if origin is None else origin)
    for k, dj in zip(KEPT, d):
        # ZZ1R's error goes to the motor inertia Ia1: it enters the dynamics exactly as ZZ1 does (M_11 only, a
        # constant), and link 1 (massless) keeps a physical inertia for any error
        out["Ia1" if k == "ZZ1" else k] += float(dj)
    return out


def regroup(origin: dict) -> dict:
    """All 16 base parameters of joints 1-3 (Khalil's closed-form regrouping, puma560-akb.md section 3.2):
    ZZ1R XX2R XY2R XZ2R YZ2R ZZ2R MX2R MY2R XX3R XY3 XZ3 YZ3 ZZ3 MX3 MY3 Ia3, motor inertias Ia1, Ia2 merged."""
    o = dict(origin)
    # link parameters of links 2 and 3, updated in place as joints 3 then 2 are folded into their antecedent
    for j in (3, 2):
        S, C = sin_cos_deg(LINKS[j - 1]["alpha_deg"])   # alpha_{j-1} in Craig = alpha_j in Khalil
        dj = float(LINKS[j - 1]["a"])                   # Khalil d_j = a_{j-1}
        rj = float(LINKS[j - 1]["d"])                   # Khalil r_j = d_j
        Mj, MZj, YYj = o[f"M{j}"], o[f"MZ{j}"], o[f"YY{j}"]
        K = MZj + rj * Mj
        YYs = YYj + 2.0 * rj * MZj + rj * rj * Mj
        p = j - 1
        o[f"XX{p}"] += YYs
        o[f"YY{p}"] += C * C * YYs + dj * dj * Mj
        o[f"ZZ{p}"] += S * S * YYs + dj * dj * Mj
        o[f"XY{p}"] += dj * S * K
        o[f"XZ{p}"] -= dj * C * K
        o[f"YZ{p}"] += C * S * YYs
        o[f"MX{p}"] += dj * Mj
        o[f"MY{p}"] -= S * K
        o[f"MZ{p}"] += C * K
        o[f"M{p}"] += Mj
        o[f"XX{j}R"] = o[f"XX{j}"] - YYj
    return {
        "ZZ1R": o["ZZ1"] + o["Ia1"],
        "XX2R": o["XX2R"], "XY2R": o["XY2"], "XZ2R": o["XZ2"], "YZ2R": o["YZ2"], "ZZ2R": o["ZZ2"] + o["Ia2"],
        "MX2R": o["MX2"], "MY2R": o["MY2"],
        "XX3R": o["XX3R"], "XY3": o["XY3"], "XZ3": o["XZ3"], "YZ3": o["YZ3"], "ZZ3": o["ZZ3"],
        "MX3": o["MX3"], "MY3": o["MY3"], "Ia3": o["Ia3"],
    }


def base_params(origin: dict) -> np.ndarray:
    """The 9 base parameters (order ``PARAM_NAMES``, motor inertias Ia1, Ia2 merged) of link parameters ``origin``."""
    b = regroup(origin)
    return np.array([b[n] for n in PARAM_NAMES], dtype=float)


def extended_params(origin: dict) -> np.ndarray:
    """The 9 base parameters followed by the out-of-span ones (``EXTRA_NAMES``) of link parameters ``origin``."""
    b = regroup(origin)
    return np.array([b[n] for n in PARAM_NAMES + EXTRA_NAMES], dtype=float)


def payload_map() -> np.ndarray:
    """(13, 10): d(extended parameters) / d(link-3 parameters in Khalil order XX3 .. M3). The regrouping is linear
    in the link parameters, so column k is the regrouping of the unit vector of parameter k."""
    zero = {k: 0.0 for k in origin_params()}
    cols = []
    for k in KHALIL:
        o = dict(zero)
        o[f"{k}3"] = 1.0
        cols.append(extended_params(o))
    return np.array(cols).T


#: AKB86 base parameters, motor inertias included (the C model's thmb_model_p_nom of robots/puma560).
P_AKB = base_params(origin_params())
#: Reflected motor inertia of joint 3, Jm3*G3^2 [kg*m^2], the known term tau0 = [0, 0, IA3*qdd3].
IA3 = origin_params()["Ia3"]


def mdh_placement(i: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of frame i in frame i-1 at q_i = 0 for modified DH: Rot_x(alpha_{i-1}) Trans_x(a_{i-1}) Trans_z(d_i)."""
    L = LINKS[i - 1]
    S, C = sin_cos_deg(L["alpha_deg"])
    R = np.array([[1.0, 0.0, 0.0], [0.0, C, -S], [0.0, S, C]])
    p = np.array([float(L["a"]), 0.0, 0.0]) + R @ np.array([0.0, 0.0, float(L["d"])])
    return R, p


def pinocchio_model(delta=None, drop_products: bool = False, gravity: float = -9.81, payload=None):
    """The 3-link arm in Pinocchio, built from :func:`origin_params` (same delta/drop_products/payload meaning).

    Frames: MDH placements as fixed joint placements followed by revolute-Z joints; each body's inertia is the
    origin inertia moved to the COM by the parallel-axis rule; motor inertia Jm*G^2 as ``model.armature``;
    gravity ``[0, 0, gravity]`` in the base frame. Returns ``(model, data)``.
    """
    import pinocchio as pin

    o = origin_params(delta=delta, drop_products=drop_products, payload=payload)
    model = pin.Model()
    model.name = "puma560_akb_j123"
    parent = 0
    for i in range(1, NJ + 1):
        R, p = mdh_placement(i)
        jid = model.addJoint(parent, pin.JointModelRZ(), pin.SE3(R, p), f"joint{i}")
        m = o[f"M{i}"]
        ms = np.array([o[f"MX{i}"], o[f"MY{i}"], o[f"MZ{i}"]])
        Io = np.array([[o[f"XX{i}"], o[f"XY{i}"], o[f"XZ{i}"]],
                       [o[f"XY{i}"], o[f"YY{i}"], o[f"YZ{i}"]],
                       [o[f"XZ{i}"], o[f"YZ{i}"], o[f"ZZ{i}"]]])
        c = ms / m if m > 0.0 else np.zeros(3)
        Ic = Io - m * (float(c @ c) * np.eye(3) - np.outer(c, c))
        if np.linalg.eigvalsh(Ic).min() >= 0.0:
            inertia = pin.Inertia(m, c, Ic)
        elif m > 0.0:
            # a large delta can make the COM inertia indefinite (not a physical body); Pinocchio's constructor
            # refuses that, its dynamic-parameter form does not, and the dynamics stay linear in the parameters
            inertia = pin.Inertia.FromDynamicParameters(np.array(
                [m, ms[0], ms[1], ms[2], Io[0, 0], Io[0, 1], Io[1, 1], Io[0, 2], Io[1, 2], Io[2, 2]]))
        else:
            raise ValueError(f"link {i}: massless link with an indefinite inertia (delta too large?)")
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        parent = jid
    model.armature = np.array([o[f"Ia{i}"] for i in range(1, NJ + 1)])
    model.gravity.linear = np.array([0.0, 0.0, float(gravity)])
    return model, model.createData()

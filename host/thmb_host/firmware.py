"""The real C core, called from Python: `Model` (PUMA 560 joints 1-3) and `Monitor` (thmb_t).

All arrays are numpy float arrays in SI units; everything is computed by firmware/ in single precision.

    >>> from thmb_host.firmware import Model
    >>> m = Model()
    >>> m.inertia([0, 0, 0]).shape
    (3, 3)
"""
from __future__ import annotations

import ctypes as C
from dataclasses import dataclass

import numpy as np

from . import _clib
from ._clib import NJ, NP, BoxSpec, CfgReport, Config, Diag, Input, Output, Trig

BOX, PAPER_L2, FIXED = 0, 1, 2
MODES = {"box": BOX, "paper-l2": PAPER_L2, "fixed": FIXED}
ISOLATION = {0: "none", 1: "pending", 2: "encoder", 3: "tacho", 4: "both", 5: "escalated"}
SAMPLE = {0: "ok", 1: "invalid", 2: "nonfinite", 3: "range", 4: "isolated"}

FLAG_NEW_FAULT = 0x0001
FLAG_FAULT_LATCHED = 0x0002
FLAG_SAMPLE_REJECTED = 0x0004
FLAG_CYCLE_GAP = 0x0008
FLAG_NOT_CHECKED = 0x0010
FLAG_OVERRUN = 0x0020
FLAG_MODEL_FALLBACK = 0x0040
FLAG_WIDE_BOUND = 0x0080
FLAG_BOX_UNION = 0x0100
FLAG_STOP_REQUEST = 0x0200

#: thmb_why_t
WHY_NONE, WHY_VALUE, WHY_EPS, WHY_EST, WHY_OTHER = range(5)
NX = 4

TEST_STEP, TEST_ENVELOPE, TEST_WINDOW, TEST_FIXED = 0x01, 0x02, 0x04, 0x08


class ThmbError(RuntimeError):
    """A C call returned a status other than THMB_OK."""

    def __init__(self, func: str, status: int):
        self.status = status
        self.name = status_name(status)
        super().__init__(f"{func}: {self.name} ({status})")


def status_name(status: int) -> str:
    return _clib.lib().thmb_status_name(int(status)).decode()


def _f(a, n: int):
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float32).reshape(n))
    return arr, arr.ctypes.data_as(C.POINTER(C.c_float))


def _check(func: str, st: int) -> None:
    if st != 0:
        raise ThmbError(func, st)


class Model:
    """The generated PUMA 560 model (firmware/core/thmb_model*.c), parameters p (default: AKB86 values)."""

    def __init__(self, p=None):
        self._L = _clib.lib()
        self.p = np.array(self.params()[1] if p is None else p, dtype=np.float32)

    def params(self):
        """(names, values) of the 9 base parameters, AKB86 with motor inertias."""
        names = [self._L.thmb_model_param_name(j).decode() for j in range(NP)]
        vals = (C.c_float * NP).in_dll(self._L, "thmb_model_p_nom")
        return names, np.array(list(vals), dtype=np.float32)

    @property
    def ia3(self) -> float:
        return float((C.c_float * (NJ * NJ)).in_dll(self._L, "thmb_model_gen_m_known")[NJ * NJ - 1])

    def _trig(self, q) -> Trig:
        t = Trig()
        _, qp = _f(q, NJ)
        _check("thmb_model_trig", self._L.thmb_model_trig(qp, C.byref(t)))
        return t

    def regressor(self, q, qd, qdd) -> np.ndarray:
        t = self._trig(q)
        _, a = _f(qd, NJ)
        _, b = _f(qdd, NJ)
        Y = np.zeros((NJ, NP), dtype=np.float32)
        _check("thmb_model_regressor",
               self._L.thmb_model_regressor(C.byref(t), a, b, Y.ctypes.data_as(C.POINTER(C.c_float))))
        return Y

    def inertia(self, q) -> np.ndarray:
        t = self._trig(q)
        _, pp = _f(self.p, NP)
        M = np.zeros((NJ, NJ), dtype=np.float32)
        _check("thmb_model_inertia", self._L.thmb_model_inertia(C.byref(t), pp, M.ctypes.data_as(C.POINTER(C.c_float))))
        return M

    def bias(self, q, qd) -> np.ndarray:
        t = self._trig(q)
        _, a = _f(qd, NJ)
        _, pp = _f(self.p, NP)
        N = np.zeros(NJ, dtype=np.float32)
        _check("thmb_model_bias", self._L.thmb_model_bias(C.byref(t), a, pp, N.ctypes.data_as(C.POINTER(C.c_float))))
        return N

    def torque(self, q, qd, qdd) -> np.ndarray:
        t = self._trig(q)
        _, a = _f(qd, NJ)
        _, b = _f(qdd, NJ)
        _, pp = _f(self.p, NP)
        tau = np.zeros(NJ, dtype=np.float32)
        _check("thmb_model_torque",
               self._L.thmb_model_torque(C.byref(t), a, b, pp, tau.ctypes.data_as(C.POINTER(C.c_float))))
        return tau


def default_config() -> Config:
    """thmb_config_default() as a ctypes Config (fields are assignable: cfg.kp[0] = 400.0)."""
    cfg = Config()
    _clib.lib().thmb_config_default(C.byref(cfg))
    return cfg


def config_from_dict(d: dict, base: Config | None = None) -> Config:
    """A Config from a dict of field -> value (scalars or per-joint lists); unknown keys raise KeyError."""
    cfg = default_config() if base is None else base
    names = {f[0] for f in Config._fields_}
    for k, v in d.items():
        if k == "mode" and isinstance(v, str):
            v = MODES[v]
        if k not in names:
            raise KeyError(f"unknown monitor config key {k!r}")
        cur = getattr(cfg, k)
        if isinstance(cur, C.Array):
            vals = list(v) if np.ndim(v) else [v] * len(cur)
            if len(vals) != len(cur):
                raise ValueError(f"monitor config key {k!r}: expected {len(cur)} values, got {len(vals)}")
            for i, x in enumerate(vals):
                cur[i] = x
        else:
            setattr(cfg, k, v)
    return cfg


def config_to_dict(cfg: Config) -> dict:
    out = {}
    for name, _ in Config._fields_:
        v = getattr(cfg, name)
        out[name] = [float(x) for x in v] if isinstance(v, C.Array) else (bool(v) if name == "substitution" else v)
    return out


def set_uncertainty(cfg: Config, rel: float, payload_max_kg: float = 0.0) -> Config:
    """thmb_config_set_uncertainty(): every base parameter +-rel of p_est, a payload 0 .. payload_max_kg at the
    default point. Returns cfg."""
    _clib.lib().thmb_config_set_uncertainty(C.byref(cfg), float(rel), float(payload_max_kg))
    return cfg


def arm_box(cfg) -> np.ndarray:
    """The arm's half-widths max(dp_j, dp_rel_j |p_est_j|) of a Config or a config dict (double precision: the
    monitor rounds its float value up, so a plant drawn inside this box is inside the monitor's)."""
    d = config_to_dict(cfg) if isinstance(cfg, Config) else cfg
    p = np.abs(np.asarray(d["p_est"], dtype=np.float32).astype(float))
    return np.maximum(np.asarray(d["dp"], dtype=np.float32).astype(float),
                      np.asarray(d["dp_rel"], dtype=np.float32).astype(float) * p)


def param_label(j: int) -> str:
    """The name of extended parameter j (0..8 base, 9..12 out-of-span), or 'the payload mass' for j == 13."""
    L = _clib.lib()
    if 0 <= j < NP:
        return "parameter " + L.thmb_model_param_name(j).decode()
    if NP <= j < NP + NX:
        return "parameter " + L.thmb_model_xparam_name(j - NP).decode()
    return "the payload mass"


def report_dict(rep: CfgReport) -> dict:
    return {"status": int(rep.status), "status_name": status_name(int(rep.status)), "reason": int(rep.reason),
            "key": (rep.key or b"").decode(), "index": int(rep.index), "value": float(rep.value),
            "limit": float(rep.limit), "q": [float(x) for x in rep.q], "joint": int(rep.joint),
            "param": int(rep.param)}


def refusal_message(rep: dict) -> str:
    """The one-line refusal message of a thmb_cfg_report_t (as a dict), the same text thmb-monitor prints
    (firmware/port/linux/thmb_config_file.c, thmb_cfg_report_format())."""
    key = rep["key"] or "config"
    idx = f"[{rep['index']}]" if rep["index"] >= 0 and rep["reason"] == WHY_VALUE else ""
    why = rep["reason"]
    if why == WHY_EPS:
        q = ", ".join(f"{x:.3g}" for x in rep["q"])
        return (f"monitor.{key}: box too wide at joint {rep['joint'] + 1}: eps {rep['value']:.3g} >= "
                f"{rep['limit']:.3g} at q = [{q}] (largest share: {param_label(rep['param'])})")
    if why == WHY_EST:
        return (f"monitor.p_est: the estimated inertia matrix is not provably positive definite (Gershgorin lower "
                f"bound {rep['value']:.3g} kg*m^2 in row {rep['joint'] + 1})")
    if why == WHY_VALUE:
        return (f"monitor.{key}{idx}: {rep['value']:.6g} is out of range (limit {rep['limit']:.6g}; "
                f"{rep['status_name']})")
    return f"monitor.{key}: rejected ({rep['status_name']})"


class RefusedError(ThmbError):
    """thmb_init_report() or thmb_update_box() refused; .report holds the details, str() the message."""

    def __init__(self, func: str, report: dict):
        self.report = report
        super().__init__(func, report["status"])
        self.args = (refusal_message(report),)

    def __str__(self):
        return self.args[0]


def forcing_bound(cfg: Config, q, qd, qdd):
    """(X 3x9, u 3) of thmb_forcing_bound() for cfg's p_est, dp and mode."""
    L = _clib.lib()
    _, a = _f(q, NJ)
    _, b = _f(qd, NJ)
    _, c = _f(qdd, NJ)
    X = np.zeros((NJ, NP), dtype=np.float32)
    u = np.zeros(NJ, dtype=np.float32)
    _check("thmb_forcing_bound", L.thmb_forcing_bound(C.byref(cfg), a, b, c, X.ctypes.data_as(C.POINTER(C.c_float)),
                                                      u.ctypes.data_as(C.POINTER(C.c_float))))
    return X, u


@dataclass
class StepResult:
    status: int
    out: Output


class Monitor:
    """One thmb_t instance (caller-owned memory held by this object)."""

    def __init__(self, cfg: Config | None = None):
        self._L = _clib.lib()
        self._buf = C.create_string_buffer(_clib.sizeof_monitor())
        self.cfg = default_config() if cfg is None else cfg
        rep = CfgReport()
        if self._L.thmb_init_report(self._buf, C.byref(self.cfg), C.byref(rep)) != 0:
            raise RefusedError("thmb_init", report_dict(rep))
        self._in = Input()
        self._out = Output()

    @staticmethod
    def init_status(cfg: Config) -> int:
        """Status thmb_init() returns for cfg (0 = OK), without raising."""
        buf = C.create_string_buffer(_clib.sizeof_monitor())
        return int(_clib.lib().thmb_init(buf, C.byref(cfg)))

    @staticmethod
    def init_report(cfg: Config) -> dict:
        """thmb_init_report() for cfg, without raising: the report as a dict (status 0 = accepted)."""
        buf = C.create_string_buffer(_clib.sizeof_monitor())
        rep = CfgReport()
        _clib.lib().thmb_init_report(buf, C.byref(cfg), C.byref(rep))
        return report_dict(rep)

    def update_payload(self, m_lo: float, m_hi: float, hold_steps: int = 1) -> None:
        """thmb_update_payload(): the payload mass interval from the next step on (union for hold_steps steps)."""
        rep = CfgReport()
        if self._L.thmb_update_payload(self._buf, float(m_lo), float(m_hi), int(hold_steps), C.byref(rep)) != 0:
            raise RefusedError("thmb_update_payload", report_dict(rep))

    def update_box(self, dp=None, dp_rel=None, payload_min_kg=None, payload_max_kg=None, hold_steps: int = 1) -> None:
        """thmb_update_box(): unspecified parts keep the values of the configuration passed to the constructor."""
        spec = BoxSpec()
        c = self.cfg
        for j in range(NP):
            spec.dp[j] = c.dp[j] if dp is None else np.broadcast_to(np.asarray(dp, float), (NP,))[j]
            spec.dp_rel[j] = c.dp_rel[j] if dp_rel is None else np.broadcast_to(np.asarray(dp_rel, float), (NP,))[j]
        spec.payload_min_kg = c.payload_min_kg if payload_min_kg is None else payload_min_kg
        spec.payload_max_kg = c.payload_max_kg if payload_max_kg is None else payload_max_kg
        rep = CfgReport()
        if self._L.thmb_update_box(self._buf, C.byref(spec), int(hold_steps), C.byref(rep)) != 0:
            raise RefusedError("thmb_update_box", report_dict(rep))

    def step(self, cycle, q_des, qd_des, qdd_des, q_enc, qd_tach, enc_valid=(True,) * NJ,
             tach_valid=(True,) * NJ) -> StepResult:
        i = self._in
        i.cycle = int(cycle) & 0xFFFFFFFF
        for j in range(NJ):
            i.q_des[j] = q_des[j]
            i.qd_des[j] = qd_des[j]
            i.qdd_des[j] = qdd_des[j]
            i.q_enc[j] = q_enc[j]
            i.qd_tach[j] = qd_tach[j]
            i.enc_valid[j] = bool(enc_valid[j])
            i.tach_valid[j] = bool(tach_valid[j])
        out = Output()
        st = self._L.thmb_step(self._buf, C.byref(i), C.byref(out))
        return StepResult(int(st), out)

    def step_input(self, inp: Input) -> StepResult:
        out = Output()
        st = self._L.thmb_step(self._buf, C.byref(inp), C.byref(out))
        return StepResult(int(st), out)

    def note_cost(self, cost: int, out: Output) -> int:
        return int(self._L.thmb_note_cost(self._buf, int(cost), C.byref(out)))

    def reset(self) -> None:
        _check("thmb_reset", self._L.thmb_reset(self._buf))

    def diag(self) -> Diag:
        d = Diag()
        _check("thmb_get_diag", self._L.thmb_get_diag(self._buf, C.byref(d)))
        return d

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
from ._clib import NJ, NP, Config, Diag, Input, Output, Trig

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
        vals = (C.c_float * NP).in_dll(self._L, "thmb_model_p_akb")
        return names, np.array(list(vals), dtype=np.float32)

    @property
    def ia3(self) -> float:
        return float(C.c_float.in_dll(self._L, "thmb_model_ia3").value)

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
        _check("thmb_init", self._L.thmb_init(self._buf, C.byref(self.cfg)))
        self._in = Input()
        self._out = Output()

    @staticmethod
    def init_status(cfg: Config) -> int:
        """Status thmb_init() returns for cfg (0 = OK), without raising."""
        buf = C.create_string_buffer(_clib.sizeof_monitor())
        return int(_clib.lib().thmb_init(buf, C.byref(cfg)))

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

"""The one small interface the runner drives a monitor through, and its in-process implementation.

A transport carries, every control step, exactly what a real joint controller would give the monitor (the
desired sample, the encoder and tachometer readings with their validity, the cycle counter) and brings back
what the monitor said. Implement three methods::

    class Transport:
        def start(self, monitor_config: dict) -> None     # configure + initialise the monitor (thmb_init)
        def step(self, inp: MonitorInput) -> MonitorOutput # one thmb_step
        def close(self) -> None                           # release the monitor / the bus

* ``monitor_config``: flat dict, keys = ``thmb_config_t`` field names (``dt_s``, ``kp``, ``dp``, ``mode``, ...),
  values = numbers or per-joint lists, ``mode`` as a string ``"box" | "paper-l2" | "fixed"`` or its number
  (the format of a scenario's ``[monitor]`` table, of ``firmware.config_to_dict()`` and of the Linux daemon's
  config file). ``start`` raises :class:`TransportError` (or ``firmware.ThmbError``) when the monitor refuses it.
* ``step`` is called once per cycle with increasing ``inp.cycle`` (0, 1, 2, ...); it must return the
  monitor's output of that cycle with ``status`` = the ``thmb_status_t`` value the step returned (0 = OK).
  An invalid sample travels with its valid flag false (its value may be NaN).

Optional fast path: :meth:`Transport.step_record` exchanges raw ``thmb_input_t`` / ``thmb_output_t`` records
(numpy structured scalars of ``INPUT_DTYPE`` / ``OUTPUT_DTYPE``); the base class implements it with ``step()``,
:class:`InProcessTransport` overrides it to call the C monitor on the records in place (no copies). A new
transport (CAN, ...) only needs the three methods above.
"""
from __future__ import annotations

import ctypes as C
from dataclasses import dataclass, fields

import numpy as np

from . import _clib
from . import firmware as fw

NJ = 3
#: numpy view of thmb_input_t / thmb_output_t of the default robot (same layout as the C structs, checked by _clib
#: at load time); :func:`dtypes` gives those of any robot.
INPUT_DTYPE = np.dtype(_clib.Input)
OUTPUT_DTYPE = np.dtype(_clib.Output)


def dtypes(robot: str | None = None) -> tuple[np.dtype, np.dtype]:
    """(input, output) record dtypes of a robot's thmb_input_t / thmb_output_t (NJ joints; no library needed)."""
    b = _clib.binding(robot)
    return np.dtype(b.Input), np.dtype(b.Output)
CHANNEL_FIELDS = ("residual", "lo", "hi", "ratio", "tests", "sample", "checked", "fault")
JOINT_FIELDS = ("q_valid", "qd_valid", "q_unc", "qd_unc", "u", "f_bound", "jerk", "isolation", "lost")


class TransportError(RuntimeError):
    """The transport could not start or carry a step."""


@dataclass
class MonitorInput:
    """What the monitor sees at one cycle (arrays of NJ, SI units)."""

    cycle: int
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    q_enc: np.ndarray
    qd_tach: np.ndarray
    enc_valid: np.ndarray
    tach_valid: np.ndarray

    @classmethod
    def from_record(cls, rec) -> "MonitorInput":
        return cls(int(rec["cycle"]), *(np.array(rec[f]) for f in
                                        ("q_des", "qd_des", "qdd_des", "q_enc", "qd_tach", "enc_valid",
                                         "tach_valid")))

    def to_record(self, rec=None):
        """Fills (or returns a new) input record (INPUT_DTYPE, or the robot's of len(q_des) joints)."""
        if rec is None:
            rec = np.zeros((), dtype=INPUT_DTYPE if len(self.q_des) == NJ else _dtype_nj(len(self.q_des))[0])
        rec["cycle"] = int(self.cycle) & 0xFFFFFFFF
        for f in ("q_des", "qd_des", "qdd_des", "q_enc", "qd_tach", "enc_valid", "tach_valid"):
            rec[f] = getattr(self, f)
        return rec

    def to_dict(self) -> dict:
        d = {"cycle": int(self.cycle)}
        for f in ("q_des", "qd_des", "qdd_des", "q_enc", "qd_tach"):
            d[f] = [float(x) for x in getattr(self, f)]
        for f in ("enc_valid", "tach_valid"):
            d[f] = [bool(x) for x in getattr(self, f)]
        return d


@dataclass
class MonitorOutput:
    """What the monitor said at one cycle: status, flags and per-joint arrays (3,) of every thmb_output_t field.

    Channel fields are prefixed ``enc_`` (encoder: position residual q_des - q_enc, rad) and ``tach_``
    (tachometer: velocity residual qd_des - qd_tach, rad/s)."""

    cycle: int
    status: int
    flags: int
    enc_residual: np.ndarray
    enc_lo: np.ndarray
    enc_hi: np.ndarray
    enc_ratio: np.ndarray
    enc_tests: np.ndarray
    enc_sample: np.ndarray
    enc_checked: np.ndarray
    enc_fault: np.ndarray
    tach_residual: np.ndarray
    tach_lo: np.ndarray
    tach_hi: np.ndarray
    tach_ratio: np.ndarray
    tach_tests: np.ndarray
    tach_sample: np.ndarray
    tach_checked: np.ndarray
    tach_fault: np.ndarray
    q_valid: np.ndarray
    qd_valid: np.ndarray
    q_unc: np.ndarray
    qd_unc: np.ndarray
    u: np.ndarray
    f_bound: np.ndarray
    jerk: np.ndarray
    isolation: np.ndarray
    lost: np.ndarray

    @classmethod
    def from_record(cls, rec, status: int) -> "MonitorOutput":
        j = rec["joint"]
        kw = {}
        for ch in ("enc", "tach"):
            c = j[ch]
            for f in CHANNEL_FIELDS:
                kw[f"{ch}_{f}"] = np.array(c[f])
        for f in JOINT_FIELDS:
            kw[f] = np.array(j[f])
        return cls(cycle=int(rec["cycle"]), status=int(status), flags=int(rec["flags"]), **kw)

    def to_record(self, rec=None):
        if rec is None:
            nj = len(self.q_valid)
            rec = np.zeros((), dtype=OUTPUT_DTYPE if nj == NJ else _dtype_nj(nj)[1])
        rec["cycle"] = int(self.cycle) & 0xFFFFFFFF
        rec["flags"] = int(self.flags)
        j = rec["joint"]
        for ch in ("enc", "tach"):
            for f in CHANNEL_FIELDS:
                j[ch][f] = getattr(self, f"{ch}_{f}")
        for f in JOINT_FIELDS:
            j[f] = getattr(self, f)
        rec["joint"] = j
        return rec

    @classmethod
    def field_names(cls) -> list[str]:
        return [f.name for f in fields(cls)]


def _dtype_nj(nj: int) -> tuple[np.dtype, np.dtype]:
    """Record dtypes for nj joints (the layout depends on NJ only, not on NP)."""
    fi = _clib._fields(_clib.INPUT_SPEC, nj, 0)
    fo = [("cycle", C.c_uint32), ("flags", C.c_uint32), ("joint", _clib.JointOut * nj)]
    return (np.dtype(type("In", (C.Structure,), {"_fields_": fi})),
            np.dtype(type("Out", (C.Structure,), {"_fields_": fo})))


class Transport:
    """Base class of monitor transports (see the module docstring)."""

    name = "abstract"

    def start(self, monitor_config: dict) -> None:
        raise NotImplementedError

    def step(self, inp: MonitorInput) -> MonitorOutput:
        raise NotImplementedError

    def close(self) -> None:
        pass

    def update_payload(self, m_lo: float, m_hi: float, hold_steps: int = 1) -> None:
        """Optional: thmb_update_payload() on the monitor before its next step (a grasp or release)."""
        raise TransportError(f"the {self.name} transport cannot change the monitor's payload box")

    def step_record(self, in_rec, out_rec) -> int:
        """Fast path: one step on raw records (in: INPUT_DTYPE, out: OUTPUT_DTYPE, filled in place).
        Returns the step status. Default: through step()."""
        out = self.step(MonitorInput.from_record(in_rec))
        out.to_record(out_rec)
        return out.status

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class InProcessTransport(Transport):
    """The C monitor (libthmb.so through thmb_host.firmware) in this process: the library of ``robot`` (default
    puma560; _clib.binding)."""

    name = "inprocess"

    def __init__(self, robot: str | None = None):
        self.robot = robot
        self.monitor: fw.Monitor | None = None
        self.config = None
        self._step = None

    def start(self, monitor_config: dict) -> None:
        try:
            cfg = fw.config_from_dict(dict(monitor_config), robot=self.robot)
        except (KeyError, ValueError, TypeError) as e:
            raise TransportError(f"monitor config: {e}") from None
        self.config = cfg
        self.monitor = fw.Monitor(cfg)  # raises ThmbError with the thmb_init status
        b = _clib.binding_of(cfg)
        # an independent prototype of thmb_step taking raw addresses (the binding's own argtypes stay untouched)
        proto = C.CFUNCTYPE(C.c_int, C.c_void_p, C.c_void_p, C.c_void_p)
        self._step = proto(("thmb_step", b.L))
        self._buf = C.addressof(self.monitor._buf)
        self._in = b.Input()
        self._out = b.Output()
        self._in_dt, self._out_dt = np.dtype(b.Input), np.dtype(b.Output)
        self._in_np = np.frombuffer(self._in, dtype=self._in_dt, count=1)
        self._out_np = np.frombuffer(self._out, dtype=self._out_dt, count=1)

    def _need(self):
        if self.monitor is None:
            raise TransportError("transport not started")

    def step(self, inp: MonitorInput) -> MonitorOutput:
        self._need()
        inp.to_record(self._in_np[0])
        st = self._step(self._buf, C.addressof(self._in), C.addressof(self._out))
        return MonitorOutput.from_record(self._out_np[0], st)

    def step_addr(self, in_addr: int, out_addr: int) -> int:
        """Fastest path: thmb_step on a thmb_input_t / thmb_output_t at raw addresses."""
        return self._step(self._buf, in_addr, out_addr)

    def step_record(self, in_rec, out_rec) -> int:
        self._need()
        self._in_np[0] = in_rec
        st = self._step(self._buf, C.addressof(self._in), C.addressof(self._out))
        src = self._out_np[0]
        for name in self._out_dt.names:      # works for np.void rows of an array and for 0-d arrays
            out_rec[name] = src[name]
        return st

    def update_payload(self, m_lo: float, m_hi: float, hold_steps: int = 1) -> None:
        self._need()
        self.monitor.update_payload(m_lo, m_hi, hold_steps)

    def diag(self) -> dict:
        self._need()
        d = self.monitor.diag()
        return {n: (list(getattr(d, n)) if n == "rejected" else int(getattr(d, n))) for n, _ in _clib.Diag._fields_}

    def close(self) -> None:
        self.monitor = None
        self._step = None

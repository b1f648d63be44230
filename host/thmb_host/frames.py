"""The thmb CAN frames on the host side: cantools over the ONE frame database, plus end-to-end protection.

``firmware/can/thmb.dbc`` is the only place the layout of the default robot (puma560, 3 joints) is written; any
other robot's is ``robots/<robot>/can/thmb.dbc`` (:func:`dbc_path`), all written by tools/gen_dbc.py from the
robot's joint count. The firmware side is generated from it (``thmb_frames.c``); this module loads the same file
with cantools and adds what a DBC cannot say: CANopen-compatible COB-IDs per node and the AUTOSAR E2E profile 11
protection (docs/frames.md). A :class:`FrameSet` serves the joint count of its DBC (``fs.nj``).

    >>> fs = FrameSet(node=1)
    >>> data = fs.sync(cycle=7, counter=7)
    >>> fs.decode("Sync", data)["Cycle"]
    7

E2E profile 11 (DataID mode BOTH, DataID = the frame's CAN identifier): CRC-8/GSM-A (poly 0x1D, init 0,
no final XOR) over DataID lo, DataID hi and every byte but the CRC byte; alive counter 0..14 in the low
nibble of the byte after the CRC. The CRC is computed by autosar-e2e (its P11 implementation, C speed);
``crc8_reference`` is an independent crccheck implementation the tests compare it with.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cantools
import numpy as np
from e2e.p11 import e2e_p11_check, e2e_p11_protect

from . import DEFAULT_ROBOT

REPO = Path(__file__).resolve().parents[2]
DBC_PATH = REPO / "firmware" / "can" / "thmb.dbc"


def dbc_path(robot: str | None = None) -> Path:
    """The DBC of a robot: firmware/can/thmb.dbc for the default robot, robots/<robot>/can/thmb.dbc otherwise."""
    if robot in (None, DEFAULT_ROBOT):
        return DBC_PATH
    p = REPO / "robots" / robot / "can" / "thmb.dbc"
    if not p.exists():
        raise FileNotFoundError(f"robot {robot!r}: no {p.relative_to(REPO)} (tools/gen_dbc.py {robot})")
    return p

#: THMB_FLAG_STOP_REQUEST of thmb.h (the Status StopRequest bit mirrors it)
FLAG_STOP_REQUEST = 0x0200

NJ = 3
SYNC_ID = 0x080
NODE_MASK = 0x07F
COUNTER_MOD = 15          #: P11 alive counter 0..14
MAX_DELTA = 3             #: receiver accepts counter jumps of 1..3 (THMB_E2E_MAX_DELTA)

#: Frames the harness sends / the monitor sends (DBC message names).
HARNESS_FRAMES = ("Sync", "Desired", "Encoder", "Tacho")
MONITOR_FRAMES = ("Status", "Emcy", "TelemetryJ1", "TelemetryJ2", "TelemetryJ3", "Heartbeat")
TELEMETRY = ("TelemetryJ1", "TelemetryJ2", "TelemetryJ3")

#: thmb_can_reason_t order: the receive counters of the Status frame (index 1..11) and their signals.
REASONS = ("accepted", "unknown_id", "length", "crc", "repeated", "sequence", "nonfinite", "range", "late", "early",
           "duplicate", "missing")
REASON_SIGNALS = {"unknown_id": "RejUnknownId", "length": "RejLength", "crc": "RejCrc", "repeated": "RejRepeated",
                  "sequence": "RejSequence", "nonfinite": "RejNonfinite", "range": "RejRange", "late": "RejLate",
                  "early": "RejEarly", "duplicate": "RejDuplicate", "missing": "Missing"}

#: Telemetry float32 signals -> MonitorOutput fields (transport.MonitorOutput).
TEL_FIELDS = {"EncResidual": "enc_residual", "EncLo": "enc_lo", "EncHi": "enc_hi", "EncRatio": "enc_ratio",
              "TachResidual": "tach_residual", "TachLo": "tach_lo", "TachHi": "tach_hi", "TachRatio": "tach_ratio",
              "QValid": "q_valid", "QdValid": "qd_valid", "QUnc": "q_unc", "QdUnc": "qd_unc", "U": "u",
              "FBound": "f_bound", "Jerk": "jerk"}

#: CiA 301 EMCY error codes thmb sends (thmb_tx.h).
EMCY_CODES = {0x0000: "reset", 0x7300: "sensor", 0x7310: "tachometer", 0x7320: "encoder", 0xFF01: "stop-request"}
HB_BOOTUP, HB_STOPPED, HB_OPERATIONAL = 0x00, 0x04, 0x05


class FrameError(ValueError):
    """A frame could not be encoded (value out of its signal range) or decoded (wrong length, E2E error)."""


@lru_cache(maxsize=None)
def database(path: str | None = None) -> cantools.database.can.Database:
    """The frame database (strict load, cached)."""
    return cantools.database.load_file(str(path or DBC_PATH))


def cob_id(dbc_id: int, node: int) -> int:
    """COB-ID of a DBC identifier (written for node 1) for ``node``: SYNC unchanged, else identifier - 1 + node
    (function | node; the Telemetry of joints 4..6 sits at function + 0x40, so there node is 1..63)."""
    if not 1 <= node <= 127:
        raise ValueError(f"node must be 1..127, got {node}")
    if dbc_id == SYNC_ID:
        return dbc_id
    base = dbc_id - 1
    if (base & NODE_MASK) + node > NODE_MASK:
        raise ValueError(f"node must be 1..{NODE_MASK - (base & NODE_MASK)} for identifier 0x{dbc_id:03X}, got {node}")
    return base + node


# ---------------------------------------------------------------------------------------------------- E2E
def p11_crc(data: bytes, data_id: int, offset: int = 0) -> int:
    """The P11 CRC of ``data`` (the CRC byte at ``offset`` is not covered)."""
    buf = bytearray(data)
    e2e_p11_protect(buf, data_id, offset=offset, increment_counter=False)
    return buf[offset]


def crc8_reference(data: bytes, data_id: int, offset: int = 0) -> int:
    """Independent P11 CRC through crccheck's CRC-8/GSM-A (for tests)."""
    from crccheck.crc import Crc8GsmA

    b = bytes([data_id & 0xFF, (data_id >> 8) & 0xFF]) + bytes(data[:offset]) + bytes(data[offset + 1:])
    return Crc8GsmA.calc(b)


def protect(buf: bytearray, data_id: int, counter: int, offset: int = 0) -> bytearray:
    """Writes the alive counter (low nibble of buf[offset+1]) and the CRC (buf[offset]) in place."""
    if not 0 <= counter <= 14:
        raise FrameError(f"alive counter must be 0..14, got {counter}")
    buf[offset + 1] = (buf[offset + 1] & 0xF0) | counter
    e2e_p11_protect(buf, data_id, offset=offset, increment_counter=False)
    return buf


def crc_ok(data: bytes, data_id: int, offset: int = 0) -> bool:
    return bool(e2e_p11_check(bytearray(data), data_id, offset=offset)) and (data[offset + 1] & 0x0F) <= 14


class CounterUnwrap:
    """Running totals of the Status frame's 16-bit receive counters (fed every Status in arrival order;
    correct as long as no counter grows by 2^16 or more between two Status frames)."""

    def __init__(self):
        self.last: dict | None = None
        self.total = {r: 0 for r in REASON_SIGNALS}

    def update(self, status: dict) -> dict:
        raw = {r: int(status[s]) for r, s in REASON_SIGNALS.items()}
        for r, v in raw.items():
            self.total[r] += v if self.last is None else (v - self.last[r]) % 0x10000
        self.last = raw
        return dict(self.total)


class E2EReceiver:
    """Receiver state of one identifier, the semantics of thmb_e2e_check() (thmb_e2e.h)."""

    def __init__(self):
        self.last: int | None = None

    def check(self, data: bytes, expected_len: int, data_id: int, offset: int = 0) -> str:
        """'OK' | 'REPEATED' | 'WRONG_SEQUENCE' | 'CRC_ERROR' | 'LENGTH_ERROR'."""
        if len(data) != expected_len or len(data) < offset + 2:
            return "LENGTH_ERROR"
        c = data[offset + 1] & 0x0F
        if c > 14 or not e2e_p11_check(bytearray(data), data_id, offset=offset):
            return "CRC_ERROR"
        cls = "OK"
        if self.last is not None:
            d = (c - self.last) % COUNTER_MOD
            cls = "REPEATED" if d == 0 else ("OK" if d <= MAX_DELTA else "WRONG_SEQUENCE")
        self.last = c
        return cls


# ---------------------------------------------------------------------------------------------------- frames
@dataclass
class Decoded:
    name: str
    can_id: int
    signals: dict


class FrameSet:
    """Encoders/decoders of every thmb frame for one node (COB-IDs, E2E offsets from the DBC)."""

    def __init__(self, node: int = 1, dbc: str | None = None, robot: str | None = None):
        self.node = int(node)
        self.db = database(str(dbc) if dbc else (str(dbc_path(robot)) if robot else None))
        self.msg = {m.name: m for m in self.db.messages}
        self.nj = sum(1 for s in self.msg["Encoder"].signals if s.name.startswith("QEnc"))
        if self.nj > 3 and self.node > 63:
            raise ValueError(f"node must be 1..63 for {self.nj} joints (Telemetry of joints 4.. at function code + "
                             f"0x40), got {self.node}")
        self.telemetry = tuple(f"TelemetryJ{j + 1}" for j in range(self.nj))
        #: the Desired frames and the joints (0-based) each carries
        self.desired_frames = {n: [int(sg.name[4:]) - 1 for sg in self.msg[n].signals if sg.name.startswith("QDes")]
                               for n in ("Desired", "Desired2") if n in self.msg}
        self.harness_names = ("Sync", *self.desired_frames, "Encoder", "Tacho")
        self.monitor_names = ("Status", "Emcy", *self.telemetry, "Heartbeat")
        self.cycle_frames = ("Sync", *self.desired_frames, "Encoder", "Tacho", "Status", *self.telemetry)
        self.id = {n: cob_id(m.frame_id, self.node) for n, m in self.msg.items()}
        self.name_of = {i: n for n, i in self.id.items()}
        self.length = {n: m.length for n, m in self.msg.items()}
        # E2E header offset = byte of the Crc signal (the AliveCounter follows it), read from the DBC.
        self.offset = {}
        for n, m in self.msg.items():
            crc = m.get_signal_by_name("Crc")
            cnt = m.get_signal_by_name("AliveCounter")
            if crc.start % 8 or crc.length != 8 or cnt.start != crc.start + 8 or cnt.length != 4:
                raise FrameError(f"{n}: E2E header is not CRC byte + counter nibble")
            self.offset[n] = crc.start // 8
        self._zero = {n: {s.name: 0 for s in m.signals} for n, m in self.msg.items()}

    # -------------------------------------------------------------------------------------------- encode
    def encode(self, name: str, values: dict, counter: int, strict: bool = True) -> bytes:
        """Packs message ``name`` (signals not given are 0), then E2E-protects it with ``counter``.
        strict=False lets out-of-range values through (fault injection); a value that does not fit at all
        raises FrameError."""
        m = self.msg[name]
        sig = dict(self._zero[name])
        sig.update(values)
        sig["Crc"] = 0
        sig["AliveCounter"] = 0
        try:
            raw = m.encode(sig, scaling=False, padding=False, strict=strict)
        except (cantools.database.EncodeError, OverflowError, ValueError) as e:
            raise FrameError(f"{name}: {e}") from None
        buf = bytearray(raw)
        return bytes(protect(buf, self.id[name], counter % COUNTER_MOD, self.offset[name]))

    def sync(self, cycle: int, counter: int) -> bytes:
        return self.encode("Sync", {"Cycle": int(cycle) & 0xFFFFFFFF}, counter)

    def desired(self, cycle: int, counter: int, q, qd, qdd, strict: bool = True, frame: str = "Desired") -> bytes:
        """The Desired frame (or, above 4 joints, ``frame="Desired2"``) of q, qd, qdd (NJ values each)."""
        v = {"Cycle": int(cycle) & 0xFFFFFFFF}
        for j in self.desired_frames[frame]:
            v[f"QDes{j + 1}"] = float(q[j])
            v[f"QdDes{j + 1}"] = float(qd[j])
            v[f"QddDes{j + 1}"] = float(qdd[j])
        return self.encode(frame, v, counter, strict)

    def encoder(self, cycle: int, counter: int, q, valid=None, strict: bool = True) -> bytes:
        v = {"Cycle": int(cycle) & 0xFFFFFFFF}
        for j in range(self.nj):
            v[f"QEnc{j + 1}"] = float(q[j])
            v[f"Valid{j + 1}"] = 1 if valid is None else int(bool(valid[j]))
        return self.encode("Encoder", v, counter, strict)

    def tacho(self, cycle: int, counter: int, qd, valid=None, strict: bool = True) -> bytes:
        v = {"Cycle": int(cycle) & 0xFFFFFFFF}
        for j in range(self.nj):
            v[f"QdTach{j + 1}"] = float(qd[j])
            v[f"Valid{j + 1}"] = 1 if valid is None else int(bool(valid[j]))
        return self.encode("Tacho", v, counter, strict)

    def harness_frames(self, inp, counter: int | None = None, strict: bool = False) -> list[tuple[int, bytes]]:
        """SYNC, Desired, Encoder, Tacho of one MonitorInput-like object (cycle, q_des, ...) in send order.
        The alive counter defaults to cycle mod 15 (one frame per identifier per cycle). strict=False: a
        value outside its DBC range is sent as is and the monitor rejects the frame (RANGE)."""
        k = int(inp.cycle)
        c = k % COUNTER_MOD if counter is None else counter
        return [(self.id["Sync"], self.sync(k, c)),
                *((self.id[n], self.desired(k, c, inp.q_des, inp.qd_des, inp.qdd_des, strict, n))
                  for n in self.desired_frames),
                (self.id["Encoder"], self.encoder(k, c, inp.q_enc, inp.enc_valid, strict)),
                (self.id["Tacho"], self.tacho(k, c, inp.qd_tach, inp.tach_valid, strict))]

    # -------------------------------------------------------------------------------------------- decode
    def decode(self, name_or_id, data: bytes, check_e2e: bool = True) -> dict:
        """Signals (raw = physical: every signal has scale 1) of one frame; FrameError on a wrong length or,
        with check_e2e, a bad CRC."""
        name = self.name_of.get(name_or_id, name_or_id) if isinstance(name_or_id, int) else name_or_id
        if name not in self.msg:
            raise FrameError(f"unknown frame {name_or_id!r}")
        if len(data) != self.length[name]:
            raise FrameError(f"{name}: length {len(data)}, expected {self.length[name]}")
        if check_e2e and not crc_ok(data, self.id[name], self.offset[name]):
            raise FrameError(f"{name}: E2E CRC error")
        return self.msg[name].decode(bytes(data), decode_choices=False, scaling=False)

    def classify(self, can_id: int) -> str | None:
        return self.name_of.get(can_id)

    # -------------------------------------------------------------------------------------------- outputs
    @staticmethod
    def counters(status: dict) -> dict:
        """Receive counters of a decoded Status frame, by reason name (modulo 2^16: see CounterUnwrap)."""
        return {r: int(status[s]) for r, s in REASON_SIGNALS.items()}

    def output(self, status: dict, tel: list[dict]):
        """transport.MonitorOutput of one cycle from its decoded Status and the NJ Telemetry frames."""
        from .transport import MonitorOutput

        NJ = self.nj  # noqa: N806 - the joint count of this frame set
        kw = {}
        for sig, f in TEL_FIELDS.items():
            kw[f] = np.array([tel[j][sig] for j in range(NJ)], dtype=np.float32)
        for ch, pre in (("enc", "Enc"), ("tach", "Tach")):
            kw[f"{ch}_tests"] = np.array([status[f"{pre}Tests{j + 1}"] for j in range(NJ)], dtype=np.uint8)
            kw[f"{ch}_sample"] = np.array([status[f"{pre}Sample{j + 1}"] for j in range(NJ)], dtype=np.uint8)
            kw[f"{ch}_checked"] = np.array([bool(status[f"{pre}Checked{j + 1}"]) for j in range(NJ)])
            kw[f"{ch}_fault"] = np.array([bool(status[f"{pre}Fault{j + 1}"]) for j in range(NJ)])
        kw["isolation"] = np.array([status[f"Isolation{j + 1}"] for j in range(NJ)], dtype=np.uint8)
        kw["lost"] = np.array([bool(status[f"Lost{j + 1}"]) for j in range(NJ)])
        return MonitorOutput(cycle=int(status["Cycle"]), status=int(status["StepStatus"]), flags=int(status["Flags"]),
                             **kw)

    def fill_record(self, status: dict, tel: list[dict], rec) -> int:
        """Fills a transport.OUTPUT_DTYPE record in place from decoded frames; returns the step status."""
        rec["cycle"] = int(status["Cycle"])
        rec["flags"] = int(status["Flags"])
        jo = rec["joint"]
        for j in range(self.nj):
            t = tel[j]
            for ch, pre in (("enc", "Enc"), ("tach", "Tach")):
                c = jo[j][ch]
                c["residual"] = t[f"{pre}Residual"]
                c["lo"] = t[f"{pre}Lo"]
                c["hi"] = t[f"{pre}Hi"]
                c["ratio"] = t[f"{pre}Ratio"]
                c["tests"] = status[f"{pre}Tests{j + 1}"]
                c["sample"] = status[f"{pre}Sample{j + 1}"]
                c["checked"] = bool(status[f"{pre}Checked{j + 1}"])
                c["fault"] = bool(status[f"{pre}Fault{j + 1}"])
            jo[j]["q_valid"] = t["QValid"]
            jo[j]["qd_valid"] = t["QdValid"]
            jo[j]["q_unc"] = t["QUnc"]
            jo[j]["qd_unc"] = t["QdUnc"]
            jo[j]["u"] = t["U"]
            jo[j]["f_bound"] = t["FBound"]
            jo[j]["jerk"] = t["Jerk"]
            jo[j]["isolation"] = status[f"Isolation{j + 1}"]
            jo[j]["lost"] = bool(status[f"Lost{j + 1}"])
        return int(status["StepStatus"])

    # The monitor side in Python (tests compare it byte for byte with thmb_tx_cycle()).
    def status_frame(self, out, step_status: int, counter: int, *, desired_ok=True, enc_ok=None,
                     tach_ok=None, timed_out=False, counters: dict | None = None, cost_last: int = 0,
                     cost_worst: int = 0, overruns: int = 0) -> bytes:
        enc_ok = (True,) * self.nj if enc_ok is None else enc_ok
        tach_ok = (True,) * self.nj if tach_ok is None else tach_ok
        v = {"Cycle": int(out.cycle) & 0xFFFFFFFF, "StepStatus": int(step_status), "Flags": int(out.flags),
             "DesiredOk": int(bool(desired_ok)), "TimedOut": int(bool(timed_out)), "CostLastNs": int(cost_last),
             "CostWorstNs": int(cost_worst), "Overruns": int(overruns),
             "StopRequest": int(bool(int(out.flags) & FLAG_STOP_REQUEST))}
        for j in range(self.nj):
            n = j + 1
            v[f"Lost{n}"] = int(bool(out.lost[j]))
            v[f"EncOk{n}"] = int(bool(enc_ok[j]))
            v[f"TachOk{n}"] = int(bool(tach_ok[j]))
            v[f"Isolation{n}"] = int(out.isolation[j])
            for ch, pre in (("enc", "Enc"), ("tach", "Tach")):
                v[f"{pre}Fault{n}"] = int(bool(getattr(out, f"{ch}_fault")[j]))
                v[f"{pre}Checked{n}"] = int(bool(getattr(out, f"{ch}_checked")[j]))
                v[f"{pre}Tests{n}"] = int(getattr(out, f"{ch}_tests")[j])
                v[f"{pre}Sample{n}"] = int(getattr(out, f"{ch}_sample")[j])
        for r, s in REASON_SIGNALS.items():
            v[s] = int((counters or {}).get(r, 0)) & 0xFFFF
        return self.encode("Status", v, counter)

    def telemetry_frame(self, out, j: int, counter: int) -> bytes:
        name = self.telemetry[j]
        v = {"CycleLow": int(out.cycle) & 0xFFFF}
        for sig, f in TEL_FIELDS.items():
            v[sig] = float(getattr(out, f)[j])
        return self.encode(name, v, counter)


# ---------------------------------------------------------------------------------------------------- bus load
def fd_frame_bits(n: int, brs: bool, nominal_bps: float, data_bps: float) -> float:
    """Worst-case duration [s] of one CAN FD base-format frame (11-bit id) with n data bytes.

    Arbitration phase (nominal rate): SOF 1, ID 11, RRS 1, IDE 1, FDF 1, res 1, BRS 1 = 17 bits, plus dynamic
    stuff bits (worst case one per 4 bits after the first: floor((17 - 1) / 4) = 4), then ACK slot 1, ACK
    delimiter 1, EOF 7 and intermission 3 = 12 bits; the CRC delimiter is counted at the nominal rate.
    Data phase (data rate when BRS): ESI 1, DLC 4, 8n data bits with worst-case dynamic stuffing
    floor((5 + 8n - 1) / 4), stuff count 4, CRC 17 (n <= 16) or 21 (n > 16), and the fixed stuff bits of the
    stuff-count + CRC field (one per 4 bits: 6 for CRC-17, 7 for CRC-21).
    """
    crc = 17 if n <= 16 else 21
    fixed = 6 if n <= 16 else 7
    arb = 17 + (17 - 1) // 4 + 1 + 12               # + CRC delimiter
    data = 1 + 4 + 8 * n + (5 + 8 * n - 1) // 4 + 4 + crc + fixed
    rate = data_bps if brs else nominal_bps
    return arb / nominal_bps + data / rate


def classic_frame_bits(n: int) -> int:
    """Worst-case bits of a classic CAN 2.0A data frame with n <= 8 bytes (Davis et al. 2007:
    g + 8n + 13 + floor((g + 8n - 1) / 4) with g = 34), intermission included."""
    g = 34
    return g + 8 * n + 13 + (g + 8 * n - 1) // 4


def payload_bytes(name: str, robot: str | None = None) -> int:
    """Signal bytes of a message without its E2E header and cycle counter (ceil of the signal bits / 8)."""
    m = database(str(dbc_path(robot))).get_message_by_name(name)
    bits = sum(sg.length for sg in m.signals if sg.name not in ("Crc", "AliveCounter", "Cycle"))
    return max(0, math.ceil(bits / 8))


CYCLE_FRAMES = ("Sync", "Desired", "Encoder", "Tacho", "Status", "TelemetryJ1", "TelemetryJ2", "TelemetryJ3")


def bus_load(rate_hz: float = 1000.0, nominal_bps: float = 1e6, data_bps: float | None = None,
             classic: bool = False, robot: str | None = None) -> dict:
    """Bus load of one cycle's traffic of a robot (SYNC, Desired (and Desired2), Encoder, Tacho, Status, NJ
    Telemetry; EMCY and the heartbeat are sporadic and left out) at ``rate_hz``, worst-case bit stuffing.

    CAN FD (classic=False): the frames as defined, BRS when data_bps differs from nominal_bps.
    Classic CAN (classic=True): frames longer than 8 bytes do not exist, so the same signal bytes are
    counted as 8-byte frames that each carry a 2-byte E2E header, a 1-byte cycle counter and 5 signal bytes
    (SYNC: one frame) -- what a classic-CAN variant of this layout would need at least."""
    per, frames = {}, {}
    total = 0.0
    fs = FrameSet(robot=robot)
    for name in fs.cycle_frames:
        n = fs.length[name]
        if classic:
            k = 1 if name == "Sync" else max(1, math.ceil(payload_bytes(name, robot) / 5))
            t = k * classic_frame_bits(8) / nominal_bps
        else:
            k = 1
            brs = data_bps is not None and data_bps != nominal_bps
            t = fd_frame_bits(n, brs, nominal_bps, data_bps or nominal_bps)
        per[name] = t
        frames[name] = k
        total += t
    return {"per_frame_s": per, "frames": frames, "cycle_s": total, "load": total * rate_hz}

#!/usr/bin/env python3
"""test/fuzz/codec_diff.py - differential check of the CAN codec: the C side (the cantools-generated
firmware/can/thmb_frames.c, thmb_e2e.c and the receiver thmb_rx.c, through libthmb.so and ctypes) against the
host side (host/thmb_host/frames.py: cantools over the same firmware/can/thmb.dbc, autosar-e2e, and its receiver
model thmb_host/rx_model.py), on the frames of the fuzz_daemon corpus and on generated frames.

    codec_diff.py [--frames N] [--seed S] [--max-report K] [DIR_OR_FILE...]

DIR_OR_FILE: fuzz_daemon inputs (test/fuzz/fuzz_daemon.c layout: node, then frame / expiry records); each is
one stream (a fresh receiver on both sides). Then N generated frames, in streams of about 300: this node's
harness frames (SYNC, Desired, Encoder, Tacho) in cycles, with random and special values (NaN, +-Inf, -0,
subnormals, the DBC range limits and just past them), random valid flags, E2E counters in sequence or not;
the monitor's frames (Status, EMCY, Telemetry, Heartbeat) with random signal values; corrupted frames (bit
flips, truncation, extension, another node's identifier, random bytes); expiries.

For every frame both sides must agree on:
  1. the receive verdict (thmb_rx_frame vs RxModel.frame): accepted or the rejection reason, and the cycle it
     closes (cycle, timed_out, missing kinds); an expiry closes the same cycle on both sides;
  2. the values of a closed cycle: thmb_rx_cycle_t (C) vs the signals frames.py decoded from the frames the
     model accepted for it (desired, encoder, tachometer values bit for bit, valid flags; NaN desired when the
     Desired frame is missing);
  3. for a frame whose identifier is one of the node's ten messages: the E2E verdict (thmb_e2e_check on a fresh
     receiver: OK / CRC / LENGTH vs FrameSet.decode's FrameError), the P11 CRC (thmb_e2e_p11_crc vs
     frames.p11_crc), and, at the DBC length, every signal (thmb_frames_<msg>_unpack vs cantools decode;
     integers equal, floats bit for bit, any NaN equal to any NaN).

Prints one summary line; exits 1 on any disagreement (the first --max-report are printed with the frame).
Run by `make codec-diff` / `make test-codec-diff` (20,000 generated frames) and `make fuzz-long` (10^6).
"""
from __future__ import annotations

import argparse
import ctypes as C
import math
import pathlib
import random
import re
import struct
import sys
import time
from collections import Counter

from functools import lru_cache

from cantools.database.can.c_source import camel_to_snake_case as _snake

from thmb_host import _clib
from thmb_host import frames as F
from thmb_host.can_transport import RxCycle
from thmb_host.rx_model import KINDS, RxModel

REPO = pathlib.Path(__file__).resolve().parents[2]
HEADER = REPO / "firmware" / "can" / "thmb_frames.h"
CTYPES = {"uint8_t": C.c_uint8, "uint16_t": C.c_uint16, "uint32_t": C.c_uint32, "uint64_t": C.c_uint64,
          "int8_t": C.c_int8, "int16_t": C.c_int16, "int32_t": C.c_int32, "int64_t": C.c_int64,
          "float": C.c_float, "double": C.c_double}
snake = lru_cache(maxsize=None)(_snake)   # the generated code's names of messages and signals
E2E_CLASS = {0: "OK", 1: "REPEATED", 2: "WRONG_SEQUENCE", 3: "CRC_ERROR", 4: "LENGTH_ERROR"}


class E2ERx(C.Structure):
    _fields_ = [("last_counter", C.c_uint8), ("have_last", C.c_bool)]


def c_structs() -> dict[str, type]:
    """ctypes mirrors of the generated `struct thmb_frames_<msg>_t`, read from thmb_frames.h."""
    text = HEADER.read_text()
    out = {}
    for name, body in re.findall(r"struct thmb_frames_(\w+)_t \{(.*?)\n\};", text, re.S):
        fields = [(f, CTYPES[t]) for t, f in re.findall(r"^\s+(\w+) (\w+);", body, re.M)]
        out[name] = type(f"C_{name}", (C.Structure,), {"_fields_": fields})
    return out


class CSide:
    def __init__(self):
        self.lib = L = _clib.lib()
        L.thmb_rx_init.argtypes, L.thmb_rx_init.restype = [C.c_void_p, C.c_uint8], C.c_int
        L.thmb_rx_frame.argtypes = [C.c_void_p, C.c_uint32, C.c_char_p, C.c_size_t, C.c_void_p]
        L.thmb_rx_frame.restype = C.c_int
        L.thmb_rx_expire.argtypes, L.thmb_rx_expire.restype = [C.c_void_p, C.c_void_p], C.c_bool
        L.thmb_can_sizeof.argtypes, L.thmb_can_sizeof.restype = [C.c_int], C.c_size_t
        L.thmb_e2e_p11_crc.argtypes = [C.c_char_p, C.c_size_t, C.c_size_t, C.c_uint16]
        L.thmb_e2e_p11_crc.restype = C.c_uint8
        L.thmb_e2e_check.argtypes = [C.c_void_p, C.c_char_p, C.c_size_t, C.c_size_t, C.c_size_t, C.c_uint16]
        L.thmb_e2e_check.restype = C.c_int
        L.thmb_e2e_rx_init.argtypes, L.thmb_e2e_rx_init.restype = [C.c_void_p], None
        assert C.sizeof(RxCycle) == L.thmb_can_sizeof(2), "RxCycle does not mirror thmb_rx_cycle_t"
        self.structs = c_structs()
        self.unpack = {}
        for name, st in self.structs.items():
            fn = getattr(L, f"thmb_frames_{name}_unpack")
            fn.argtypes, fn.restype = [C.POINTER(st), C.c_char_p, C.c_size_t], C.c_int
            self.unpack[name] = fn
        self.rx_size = L.thmb_can_sizeof(0)


def f32_bits(x: float) -> int:
    return struct.unpack("<I", struct.pack("<f", x))[0]


def same_value(a, b, is_float: bool) -> bool:
    if is_float:
        a, b = float(a), float(b)
        return (math.isnan(a) and math.isnan(b)) or (not math.isnan(a) and not math.isnan(b)
                                                    and f32_bits(a) == f32_bits(b))
    return int(a) == int(b)


# ---------------------------------------------------------------------------------------------------- streams
def corpus_streams(paths: list[str]):
    """(node, events) per fuzz_daemon input: events ('frame', id, data) or ('expire',), as fuzz_daemon.c parses."""
    files = []
    for p in paths:
        q = pathlib.Path(p)
        files += sorted(x for x in q.iterdir() if x.is_file()) if q.is_dir() else [q]
    for f in files:
        b = f.read_bytes()
        pos = 0

        def rd(n: int) -> bytes:
            nonlocal pos
            chunk = b[pos:pos + n]
            pos += n
            return chunk + bytes(n - len(chunk))

        hdr = rd(3)
        node = 1 + hdr[0] % 127
        events = []
        records = 0
        while pos < len(b) and records < 1024:          # FZ_MAX_RECS
            records += 1
            op = rd(1)[0] % 8
            if op == 1:
                cid = struct.unpack("<I", rd(4))[0]
            elif op == 2:
                events.append(("expire",))
                continue
            elif op == 3:
                rd(4)
                continue
            elif op == 4:
                rd(1)
                continue
            else:
                cid = struct.unpack("<H", rd(2))[0]
            n = rd(1)[0] % 65
            events.append(("frame", cid, rd(n)))
        yield f.name, node, events


SPECIAL = (float("nan"), float("inf"), float("-inf"), -0.0, 0.0, 1.4e-45, -1.17549435e-38, 1000.0, -1000.0,
           1000.0001, 1.0e5, -1.0e5, 100000.01, 3.4028235e38)


class Generator:
    """Random streams of frames for one node (see the module docstring)."""

    def __init__(self, rng: random.Random):
        self.rng = rng

    def value(self, lo: float | None, hi: float | None) -> float:
        r = self.rng.random()
        if r < 0.08:
            return self.rng.choice(SPECIAL)
        if r < 0.12 and hi is not None:
            return self.rng.choice((hi, -hi, math.nextafter(hi, math.inf), math.nextafter(-hi, -math.inf)))
        return self.rng.gauss(0.0, 2.0)

    def signals(self, m, cycle: int) -> dict:
        v = {}
        for s in m.signals:
            if s.name in ("Crc", "AliveCounter"):
                v[s.name] = 0
            elif s.name in ("Cycle",):
                v[s.name] = cycle & 0xFFFFFFFF
            elif s.name == "CycleLow":
                v[s.name] = cycle & 0xFFFF
            elif s.is_float:
                v[s.name] = self.value(s.minimum, s.maximum)
            elif s.name.startswith("Valid"):
                v[s.name] = int(self.rng.random() < 0.9)
            else:
                top = (1 << (s.length - 1)) if s.is_signed else (1 << s.length)
                v[s.name] = self.rng.randrange(-top, top) if s.is_signed else self.rng.randrange(top)
        return v

    def encode(self, fs: F.FrameSet, name: str, values: dict, counter: int) -> bytes:
        m = fs.msg[name]
        raw = bytearray(m.encode(values, scaling=False, strict=False, padding=False))
        return bytes(F.protect(raw, fs.id[name], counter % F.COUNTER_MOD, fs.offset[name]))

    def corrupt(self, data: bytes) -> bytes:
        d = bytearray(data)
        r = self.rng.random()
        if r < 0.4 and d:
            d[self.rng.randrange(len(d))] ^= 1 << self.rng.randrange(8)
        elif r < 0.6:
            d = d[:self.rng.randrange(len(d) + 1)]
        elif r < 0.75:
            d += bytes(self.rng.randrange(256) for _ in range(self.rng.randrange(1, 8)))
            d = d[:64]
        else:
            d = bytearray(self.rng.randrange(256) for _ in range(self.rng.choice((0, 1, 7, 8, 20, 48, 64))))
        return bytes(d)

    def stream(self, n: int):
        rng = self.rng
        node = rng.choice((1, 1, 2, 5, 42, 127))
        fs = F.FrameSet(node)
        counter = Counter()
        cycle = rng.randrange(0, 1 << 32) if rng.random() < 0.2 else 0
        events = []
        while len(events) < n:
            r = rng.random()
            if r < 0.62:                                           # a cycle of harness frames
                cycle = (cycle + (1 if rng.random() < 0.9 else rng.randrange(-3, 300))) & 0xFFFFFFFF
                names = list(F.HARNESS_FRAMES)
                if rng.random() < 0.1:
                    rng.shuffle(names)
                for name in names:
                    if rng.random() < 0.05:
                        continue                                   # lost
                    c = counter[name] if rng.random() < 0.95 else rng.randrange(16)
                    counter[name] += 1
                    data = self.encode(fs, name, self.signals(fs.msg[name], cycle), c % 15)
                    cid = fs.id[name]
                    if rng.random() < 0.06:
                        data = self.corrupt(data)
                    if rng.random() < 0.02:
                        cid = F.cob_id(fs.msg[name].frame_id, rng.randrange(1, 128))
                    events.append(("frame", cid, data))
                    if rng.random() < 0.03:
                        events.append(("frame", cid, data))       # repeated
                if rng.random() < 0.1:
                    events.append(("expire",))
            elif r < 0.85:                                         # the monitor's frames
                name = rng.choice(F.MONITOR_FRAMES)
                data = self.encode(fs, name, self.signals(fs.msg[name], cycle), rng.randrange(15))
                events.append(("frame", fs.id[name], self.corrupt(data) if rng.random() < 0.1 else data))
            else:                                                  # anything
                cid = rng.choice((rng.randrange(0x800), rng.randrange(1 << 32), *fs.id.values()))
                events.append(("frame", cid, self.corrupt(b"")))
        return f"generated node {node}", node, events


# ---------------------------------------------------------------------------------------------------- check
class Diff:
    def __init__(self, cs: CSide, max_report: int):
        self.cs = cs
        self.max_report = max_report
        self.errors: list[str] = []
        self.n_frames = 0
        self.n_expire = 0
        self.verdicts = Counter()
        self.decoded = Counter()
        self.signals = 0
        self.cycles = 0
        self.crcs = 0

    def fail(self, what: str) -> None:
        self.errors.append(what)

    def decode_check(self, fs: F.FrameSet, name: str, cid: int, data: bytes, where: str) -> None:
        L, off = fs.length[name], fs.offset[name]
        st = E2ERx()
        self.cs.lib.thmb_e2e_rx_init(C.byref(st))
        c_cls = E2E_CLASS.get(self.cs.lib.thmb_e2e_check(C.byref(st), data, len(data), L, off, cid & 0xFFFF), "?")
        try:
            fs.decode(name, data, check_e2e=True)
            py_cls = "OK"
        except F.FrameError as e:
            py_cls = "LENGTH_ERROR" if "length" in str(e) else "CRC_ERROR"
        if c_cls != py_cls:
            self.fail(f"{where}: {name} E2E: C {c_cls}, frames.py {py_cls}")
        if len(data) >= off + 2:
            self.crcs += 1
            c_crc = self.cs.lib.thmb_e2e_p11_crc(data, len(data), off, cid & 0xFFFF)
            py_crc = F.p11_crc(data, cid & 0xFFFF, off)
            if c_crc != py_crc:
                self.fail(f"{where}: {name} CRC: C 0x{c_crc:02X}, frames.py 0x{py_crc:02X}")
        if len(data) != L:
            return
        sn = snake(name)
        cst = self.cs.structs[sn]()
        if self.cs.unpack[sn](C.byref(cst), data, len(data)) != 0:
            self.fail(f"{where}: {name}: the C unpack refused {len(data)} bytes")
            return
        py = fs.decode(name, data, check_e2e=False)
        for s in fs.msg[name].signals:
            cv = getattr(cst, snake(s.name))
            self.signals += 1
            if not same_value(cv, py[s.name], s.is_float):
                self.fail(f"{where}: {name}.{s.name}: C {cv!r}, frames.py {py[s.name]!r}")
        self.decoded[name] += 1

    def cycle_check(self, cyc: RxCycle, model: RxModel, cur: dict, where: str) -> None:
        self.cycles += 1
        c, timed_out, miss = model.closed[-1] if model.closed else (None, None, None)
        if (cyc.inp.cycle, bool(cyc.timed_out), cyc.missing) != (c, timed_out, len(miss or ())):
            self.fail(f"{where}: closed cycle: C ({cyc.inp.cycle}, {bool(cyc.timed_out)}, {cyc.missing}), "
                      f"model ({c}, {timed_out}, {len(miss or ())})")
        inp = cyc.inp
        if bool(cyc.desired_ok) != ("Desired" in cur):
            self.fail(f"{where}: cycle {c}: desired_ok C {bool(cyc.desired_ok)}, model {'Desired' in cur}")
        for j in range(F.NJ):
            n = j + 1
            if "Desired" in cur:
                want = [cur["Desired"][f"{p}{n}"] for p in ("QDes", "QdDes", "QddDes")]
            else:
                want = [math.nan] * 3
            for got, w, lab in zip((inp.q_des[j], inp.qd_des[j], inp.qdd_des[j]), want, ("q_des", "qd_des", "qdd_des")):
                if not same_value(got, w, True):
                    self.fail(f"{where}: cycle {c}: {lab}[{j}] C {got!r}, frames.py {w!r}")
            for kind, val, ok, pre in (("Encoder", inp.q_enc[j], inp.enc_valid[j], "QEnc"),
                                       ("Tacho", inp.qd_tach[j], inp.tach_valid[j], "QdTach")):
                if kind in cur:
                    wv, wok = cur[kind][f"{pre}{n}"], bool(cur[kind][f"Valid{n}"])
                else:
                    wv, wok = 0.0, False
                if bool(ok) != wok or not same_value(val, wv, True):
                    self.fail(f"{where}: cycle {c}: {kind}[{j}] C ({val!r}, {bool(ok)}), frames.py ({wv!r}, {wok})")

    def stream(self, label: str, node: int, events) -> None:
        L = self.cs.lib
        rx = C.create_string_buffer(self.cs.rx_size)
        assert L.thmb_rx_init(rx, node) == 0
        model = RxModel(node)
        fs = model.fs
        names = {fs.id[n]: n for n in fs.msg}
        cyc = RxCycle()
        cur: dict = {}
        for i, ev in enumerate(events):
            where = f"{label} #{i}"
            if ev[0] == "expire":
                self.n_expire += 1
                did = bool(L.thmb_rx_expire(rx, C.byref(cyc)))
                if did != model.expire():
                    self.fail(f"{where}: expiry: C {did}, model {not did}")
                elif did:
                    self.cycle_check(cyc, model, cur, where)
                continue
            _, cid, data = ev
            data = bytes(data)
            self.n_frames += 1
            v = F.REASONS[L.thmb_rx_frame(rx, cid, data, len(data), C.byref(cyc))]
            m = model.frame(cid, data)
            self.verdicts[v] += 1
            if v != m:
                self.fail(f"{where}: frame 0x{cid:X} [{len(data)}] {data.hex()}: verdict C {v}, model {m}")
            kind = model.ids.get(cid) if cid <= 0x7FF else None
            if m == "accepted" and kind != "Sync":
                cur[kind] = fs.decode(kind, data, check_e2e=False)
            if cyc.valid:
                self.cycle_check(cyc, model, cur, where)
            if m == "accepted" and kind == "Sync":
                cur = {}
            if cid in names:
                self.decode_check(fs, names[cid], cid, data, where)
            if len(self.errors) >= self.max_report:
                return


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20000, help="generated frames (after the corpus)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--max-report", type=int, default=10)
    ap.add_argument("paths", nargs="*", help="fuzz_daemon corpus directories or files")
    a = ap.parse_args(argv)
    t0 = time.monotonic()
    d = Diff(CSide(), a.max_report)
    n_files = 0
    for label, node, events in corpus_streams(a.paths):
        n_files += 1
        d.stream(label, node, events)
    n_corpus = d.n_frames
    gen = Generator(random.Random(a.seed))
    while d.n_frames - n_corpus < a.frames and len(d.errors) < a.max_report:
        d.stream(*gen.stream(min(300, a.frames - (d.n_frames - n_corpus))))
    dt = time.monotonic() - t0
    for e in d.errors[:a.max_report]:
        print(f"codec-diff: DISAGREE: {e}")
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(d.verdicts.items()) if k != "accepted")
    print(f"codec-diff: {d.n_frames:,} frames ({n_corpus:,} from {n_files} fuzz_daemon inputs, "
          f"{d.n_frames - n_corpus:,} generated, seed {a.seed}) and {d.n_expire:,} expiries in {dt:.1f} s: "
          f"receive verdicts {'agree' if not d.errors else 'checked'} (accepted {d.verdicts['accepted']:,}; "
          f"{rejected}), {d.cycles:,} closed cycles with their values, {sum(d.decoded.values()):,} frames of "
          f"{len(d.decoded)} messages decoded ({d.signals:,} signals), {d.crcs:,} CRCs: "
          f"{len(d.errors)} disagreement(s)")
    return 1 if d.errors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

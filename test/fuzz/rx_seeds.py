"""test/fuzz/rx_seeds.py - structured seeds of fuzz_rx (layout: the header of test/fuzz/fuzz_rx.c).

Frames are encoded with cantools from firmware/can/thmb.dbc (the one source of the layout), so this module runs
in the project venv (make fuzz-corpus uses it through test/fuzz/make_seeds.py). The harness itself stamps the
cycle counter (ctl bit 4) and the E2E CRC and alive counter (ctl bit 5), so the payloads here carry zeros there.
"""
from __future__ import annotations

import math
import pathlib
import random
import struct

import cantools

DBC = pathlib.Path(__file__).resolve().parents[2] / "firmware" / "can" / "thmb.dbc"
SEL = {"Sync": 0, "Desired": 1, "Encoder": 2, "Tacho": 3}
DBC_LEN = 8       # ctl bit 3: the DBC length
STAMP = 16        # ctl bit 4
PROTECT = 32      # ctl bit 5
FUZZ_TX = 64      # ctl bit 6
RAW = 128         # ctl bit 7: payload bytes follow
EXPIRE = 7


def _db():
    return cantools.database.load_file(str(DBC))


def frame(db, name: str, values: dict | None = None, ctl_extra: int = STAMP | PROTECT,
          mangle=None) -> bytes:
    m = db.get_message_by_name(name)
    sig = {s.name: 0 for s in m.signals}
    sig.update(values or {})
    data = bytearray(m.encode(sig, scaling=True, strict=False))
    if mangle:
        mangle(data)
    return bytes([SEL[name] | DBC_LEN | RAW | ctl_extra]) + bytes(data)


def cycle_frames(db, k: int, enc_valid=(1, 1, 1), tach_valid=(1, 1, 1), enc_off=0.0, skip=(), nan=None,
                 order=("Sync", "Desired", "Encoder", "Tacho")) -> bytes:
    t = k * 1e-3
    q = [0.5 * math.sin(3.0 * t + j) for j in range(3)]
    qd = [1.5 * math.cos(3.0 * t + j) for j in range(3)]
    qdd = [-4.5 * math.sin(3.0 * t + j) for j in range(3)]
    vals = {
        "Desired": {**{f"QDes{j+1}": q[j] for j in range(3)}, **{f"QdDes{j+1}": qd[j] for j in range(3)},
                    **{f"QddDes{j+1}": qdd[j] for j in range(3)}},
        "Encoder": {**{f"QEnc{j+1}": q[j] + (enc_off if j == 0 else 0.0) for j in range(3)},
                    **{f"Valid{j+1}": int(enc_valid[j]) for j in range(3)}},
        "Tacho": {**{f"QdTach{j+1}": qd[j] for j in range(3)}, **{f"Valid{j+1}": int(tach_valid[j]) for j in range(3)}},
        "Sync": {},
    }
    out = b""
    for name in order:
        if name in skip:
            continue
        mangle = None
        if nan and nan[0] == name:
            off = nan[1]
            def mangle(d, off=off):
                d[off:off + 4] = struct.pack("<f", float("nan"))
        out += frame(db, name, vals[name], mangle=mangle)
    return out


def seeds_rx() -> dict[str, bytes]:
    db = _db()
    rng = random.Random(7)
    s: dict[str, bytes] = {}
    node1 = bytes([0, 0])  # node 1, the paper's monitor (fuzz_monitor.h table entry 0)
    s["clean_cycles"] = node1 + b"".join(cycle_frames(db, k) for k in range(60))
    s["node_42"] = bytes([41, 6]) + b"".join(cycle_frames(db, k) for k in range(20))        # PAPER_L2
    s["invalid_node"] = bytes([255, 0]) + cycle_frames(db, 0)
    s["fixed_warm"] = bytes([0, 4 + 12]) + b"".join(cycle_frames(db, k) for k in range(20))  # FIXED, mid-window
    s["isolated"] = bytes([0, 3 * 12]) + b"".join(cycle_frames(db, k) for k in range(20))    # encoder isolated
    s["stale_flags"] = node1 + b"".join(
        cycle_frames(db, k, enc_valid=(k % 3 != 0, 1, 1), tach_valid=(1, k % 4 != 1, 1)) for k in range(40))
    s["missing_and_expire"] = node1 + b"".join(
        cycle_frames(db, k, skip=(("Tacho",) if k % 3 == 0 else ("Desired",) if k % 3 == 1 else ()))
        + (bytes([EXPIRE]) if k % 2 else b"") for k in range(40))
    s["reordered"] = node1 + b"".join(
        cycle_frames(db, k, order=("Sync", "Tacho", "Encoder", "Desired")) for k in range(30))
    s["nan_payload"] = node1 + b"".join(
        cycle_frames(db, k, nan=(("Encoder", 8) if k % 2 else ("Desired", 12)) if k % 5 == 2 else None)
        for k in range(40))
    s["encoder_fault"] = node1 + b"".join(cycle_frames(db, k, enc_off=0.05 if k >= 30 else 0.0) for k in range(60))
    # bad traffic: no E2E (CRC error), wrong length, unknown identifiers, duplicates, late frames
    bad = node1
    for k in range(30):
        bad += cycle_frames(db, k)
        bad += frame(db, "Encoder", ctl_extra=STAMP)                     # CRC not recomputed
        bad += bytes([SEL["Tacho"] | STAMP | PROTECT | RAW, 7]) + bytes(7)  # length 7
        bad += bytes([5, rng.randrange(256), rng.randrange(8)])         # unknown 11-bit identifier
        bad += bytes([6]) + struct.pack("<I", 0x80000000 | rng.randrange(1 << 20)) + bytes([3])
        bad += frame(db, "Desired")                                     # duplicate of this cycle
    s["bad_traffic"] = bad
    # a harness restart: cycles jump back to 0 in the middle
    s["restart"] = node1 + b"".join(cycle_frames(db, k) for k in list(range(20)) + list(range(10)))
    # fuzzed outputs through thmb_tx_cycle (ctl bit 6 on the closing frame)
    tx = node1
    for k in range(10):
        tx += cycle_frames(db, k, order=("Sync", "Desired", "Encoder"))
        tx += frame(db, "Tacho", ctl_extra=STAMP | PROTECT | FUZZ_TX) + bytes(rng.randrange(256) for _ in range(300))
    s["tx_fuzzed_output"] = tx
    s["junk_burst"] = node1 + bytes(rng.randrange(256) for _ in range(3000))
    return s

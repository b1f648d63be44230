"""Soak over vcan (make hil-soak, check-long): >= THMB_HIL_SOAK_CYCLES (default 100000) lock-step cycles with
bad traffic injected at random: every accepted SYNC answered, every counter equal to the receiver model's after
every Status, no false fault, and no growth of the monitor's memory.

The fault-free run's 2000 cycles of inputs are replayed in segments; each segment restarts the cycle counter
with a gap longer than gap_max, so the monitor drops its state (THMB_FLAG_CYCLE_GAP, lost) instead of carrying it
across the trajectory's jump. The last segment is the paper's encoder fault (joint-1 encoder stuck at 1.3 s,
isolated at cycle 1301; substitution off, so its inputs do not depend on the monitor) with SYNCs lost after the
isolation (1, 2, 5 and 20 cycles, three times each): the joint stays monitored after every gap (its tachometer
checked at the first cycle after it, the state not lost), no other isolation.

Injections (each cycle at most one, about 6 % of cycles): wrong DLC, unknown id, bad CRC, repeated frame, an old
frame (out of order), NaN / out-of-range encoder or tachometer value, a lost frame, a late frame, a burst of 10
junk frames. The monitor is the optimised build (its RSS is measured). Invalid encoder samples are in
(THMB_HIL_SOAK_ENC_INVALID=0 leaves them out).

Timing: the monitor closes a cycle whose frames are not all in by its wait bound, so a stall of the harness
between a SYNC and the cycle's last frame longer than the bound would count frames missing that the model saw
arrive. With a 100 ms bound two runs (same seed) failed so, by one or two "missing" frames, at cycles 40,850 and
30,377: timing, not logic. The bound is now 500 ms (under TCG everything runs about 10x slower), and Python's
garbage collector (the likeliest stall: its full passes walk the growing answer history) runs only between
cycles, when the monitor has no cycle open.
"""
from __future__ import annotations

import dataclasses
import gc
import os
import time

import numpy as np
import pytest

from thmb_host import frames as F

pytestmark = [pytest.mark.soak, pytest.mark.usefixtures("vcan")]


def rss_kib(pid: int) -> int:
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def test_soak(harness, healthy_inputs, hil_out):
    n_total = int(os.environ.get("THMB_HIL_SOAK_CYCLES", "100000"))
    with_enc = os.environ.get("THMB_HIL_SOAK_ENC_INVALID", "1") == "1"
    # The optimised build: RSS growth is what is measured here (ASan's own bookkeeping grows by itself; the
    # sanitizer build runs every other HIL test).
    from thmb_host.can_transport import default_monitor_path

    from thmb_host.transport import MonitorInput

    from .conftest import reference

    h = harness(wait_us=500000, log=False, fast=True, exe=default_monitor_path())
    inputs = healthy_inputs[0]
    gap_max = int(healthy_inputs[1]["gap_max"])
    rng = np.random.default_rng(100000)
    fs = h.fs
    seg = len(inputs)
    kinds = ["dlc", "unknown", "crc", "repeat", "old", "tach_nan", "tach_range", "lost", "late", "junk"]
    if with_enc:
        kinds += ["enc_nan"]
    injected = {k: 0 for k in kinds}
    prev = None
    late = None                 # a Tacho frame held back, sent after the next cycle's SYNC (then it is late)
    rss0 = None
    t0 = time.monotonic()
    k = 0
    cycle = 0
    gc.disable()
    while k < n_total:
        if (k % 500 == 0) and (h.pending is None) and (late is None):
            gc.collect()                                 # nothing open in the monitor now
        if k % seg == 0 and k:
            cycle += gap_max + 2                         # a gap past gap_max between segments: the state dropped
        inp = dataclasses.replace(inputs[k % seg], cycle=cycle)
        fr = h.frames_of(inp)
        kind = str(rng.choice(kinds)) if rng.random() < 0.06 else None
        kw = {}
        c = cycle % 15
        if kind == "dlc":
            kw["after_sync"] = [(fr["Encoder"][0], fr["Encoder"][1][:12])]
        elif kind == "unknown":
            kw["before"] = [(0x601, bytes(8))]
        elif kind == "crc":
            b = bytearray(fr["Tacho"][1])
            b[9] ^= 0x10
            kw["after_sync"] = [(fr["Tacho"][0], bytes(b))]
        elif kind == "repeat":
            kw["after"] = [fr["Desired"]]
        elif kind == "old" and prev is not None:
            kw["after"] = [prev["Encoder"]]
        elif kind == "tach_nan":
            qd = np.array(inp.qd_tach, dtype=np.float32)
            qd[int(rng.integers(0, 3))] = np.nan
            kw["replace"] = {"Tacho": (fs.id["Tacho"], fs.tacho(cycle, c, qd, inp.tach_valid))}
        elif kind == "tach_range":
            qd = np.array(inp.qd_tach, dtype=np.float32)
            qd[int(rng.integers(0, 3))] = -3000.0
            kw["replace"] = {"Tacho": (fs.id["Tacho"], fs.tacho(cycle, c, qd, inp.tach_valid, strict=False))}
        elif kind == "enc_nan":
            q = np.array(inp.q_enc, dtype=np.float32)
            q[int(rng.integers(0, 3))] = np.nan
            kw["replace"] = {"Encoder": (fs.id["Encoder"], fs.encoder(cycle, c, q, inp.enc_valid))}
        elif kind == "lost":
            kw["drop"] = (str(rng.choice(["Sync", "Desired", "Tacho"] + (["Encoder"] if with_enc else []))),)
        elif kind == "late":
            kw["drop"] = ("Tacho",)
        elif kind == "junk":
            kw["before"] = [(int(rng.choice([0x601, 0x281, 0x001])), bytes(rng.integers(0, 256, 8, dtype=np.uint8)))
                            for _ in range(10)]
        if late is not None:
            kw["after_sync"] = list(kw.get("after_sync", [])) + [late]
            late = None
        if kind:
            injected[kind] += 1
        h.cycle(inp, **kw)
        if kind == "late":
            late = fr["Tacho"]
        prev = fr
        k += 1
        cycle += 1
        if k == 1000:
            rss0 = rss_kib(h.proc.proc.pid)
    # the last segment: the encoder fault, SYNCs lost after its isolation
    ref = reference("paper-encoder-fault", hil_out)
    finputs = [MonitorInput.from_record(r) for r in ref["inputs"]]
    lost_at = {1400 + 40 * i + 160 * r: m for r in range(3) for i, m in enumerate((1, 2, 5, 20))}
    unsent = np.zeros(len(finputs), dtype=bool)
    for k0, m in lost_at.items():
        unsent[k0:k0 + m] = True
    cycle += gap_max + 2
    base = cycle
    h.allow_iso[1] = {0, 2}
    h.allow_events = 1
    after_gap = []
    want = False
    for kk, inp in enumerate(finputs):
        if unsent[kk]:
            want = True                                  # cycle kk never sent: its SYNC is lost
            continue
        a = h.cycle(dataclasses.replace(inp, cycle=base + kk))
        k += 1
        if want and a is not None:                       # the first cycle stepped after the gap (after 3 or more
            after_gap.append(a)                          # lost, the first one sent re-synchronises the E2E)
            want = False
    gc.enable()
    assert len(after_gap) == len(lost_at)
    for a in after_gap:
        st = a.status
        assert st["Flags"] & 0x8 and st["Isolation1"] == 2 and st["TachChecked1"] == 1 and st["Lost1"] == 0, st
    rss1 = rss_kib(h.proc.proc.pid)
    wall = time.monotonic() - t0
    s = h.finish()
    assert s["cycles"] == h.syncs_accepted
    assert rss1 - rss0 <= 64, f"monitor RSS grew from {rss0} to {rss1} KiB"
    print(f"\nsoak: {k} cycles ({len(after_gap)} gaps after the isolation, joint 1 monitored after each) in {wall:.0f} s ({n_total / wall:.0f} cycles/s), {s['cycles']} answered, "
          f"injected {injected}; monitor RSS {rss0} -> {rss1} KiB; counters {dict((r, s[r]) for r in F.REASONS)}")

"""Bad traffic does not stop or fool the monitor (thmb-monitor over vcan0).

Every test drives a fresh monitor with the healthy inputs of the paper's fault-free run and injects one kind of
bad traffic (test_sync_loss_after_isolation: the inputs of a run with an isolated encoder, and lost SYNCs). After every Status the monitor's receive counters must equal the receiver model's prediction
(thmb_host.rx_model: each frame counted under its reason), no sensor may be flagged faulty, every SYNC the model
accepts must be answered, and the monitor must exit 0 on SIGTERM with a clean sanitizer log and a summary whose
counts match (Harness.finish)."""
from __future__ import annotations

import signal
import time

import numpy as np
import pytest

from thmb_host import frames as F

pytestmark = pytest.mark.usefixtures("vcan")


def corrupt(data: bytes, byte: int, bit: int = 0) -> bytes:
    b = bytearray(data)
    b[byte] ^= 1 << bit
    return bytes(b)


def test_wrong_dlc(harness, healthy_inputs):
    h = harness()
    inputs = healthy_inputs[0]
    for k in range(60):
        inp = inputs[k]
        fr = h.frames_of(inp)
        extra = []
        if k % 3 == 1:
            extra = [(fr["Encoder"][0], fr["Encoder"][1][:12]),            # FD, too short
                     (fr["Desired"][0], fr["Desired"][1] + bytes(16)),     # FD, 64 bytes
                     (F.SYNC_ID, fr["Sync"][1][:7])]                       # 7-byte SYNC
        a = h.cycle(inp, after_sync=extra)
        if k % 3 == 1:
            h.send(fr["Tacho"][0], fr["Tacho"][1][:8], fd=False)          # classic CAN frame, 8 bytes
        assert a.status["TimedOut"] == 0 and a.status["StepStatus"] == 0
    s = h.finish()
    assert s["length"] == 80 and s["cycles"] == 60


def test_unknown_ids(harness, healthy_inputs):
    h = harness()
    inputs = healthy_inputs[0]
    sent_filtered = 0
    for k in range(40):
        inp = inputs[k]
        junk = []
        if k % 2 == 0:
            junk = [(0x601, bytes(8)), (0x701, bytes(8)), (0x181, bytes(64)), (0x001, bytes(2)), (0x501, bytes(20))]
            for cid in (0x302, 0x185, 0x7FE):          # other nodes: the kernel filter drops them
                h.send(cid, bytes(20))
                sent_filtered += 1
        h.cycle(inp, before=junk)
    s = h.finish()
    assert s["unknown_id"] == 100
    assert sent_filtered == 60 and s["frames_in"] == s["accepted"] + 100   # filtered frames never arrive


def test_bad_crc(harness, healthy_inputs):
    h = harness()
    inputs = healthy_inputs[0]
    for k in range(50):
        inp = inputs[k]
        fr = h.frames_of(inp)
        bad = []
        if k % 2:
            bad = [(fr["Encoder"][0], corrupt(fr["Encoder"][1], 10, 3)),     # a payload bit
                   (fr["Tacho"][0], corrupt(fr["Tacho"][1], 0, 0)),          # the CRC byte itself
                   (fr["Desired"][0], corrupt(fr["Desired"][1], 1, 4))]      # the reserved counter nibble
        a = h.cycle(inp, after_sync=bad)
        assert a.status["TimedOut"] == 0
    s = h.finish()
    assert s["crc"] == 75


def test_repeated_and_out_of_order_counters(harness, healthy_inputs):
    h = harness()
    inputs = healthy_inputs[0]
    prev = None
    for k in range(60):
        inp = inputs[k]
        fr = h.frames_of(inp)
        after = []
        if k % 4 == 1:
            after = [fr["Desired"], fr["Encoder"]]                 # the same frames again: repeated counters
        elif k % 4 == 3 and prev is not None:
            after = [prev["Tacho"]]                                # an older frame: counter goes back
        a = h.cycle(inp, after=after)
        prev = fr
    s = h.finish()
    assert s["repeated"] == 30 and s["sequence"] == 15
    assert s["cycles"] == 60


def test_nan_and_out_of_range_payloads(harness, healthy_inputs):
    h = harness()
    inputs = healthy_inputs[0]
    fs = h.fs
    kinds = {}
    for k in range(80):
        inp = inputs[k]
        c = k % 15
        rep, kind = {}, None
        if k % 8 == 2:
            q = np.array(inp.q_enc, dtype=np.float32)
            q[1] = np.nan
            rep["Encoder"], kind = (fs.id["Encoder"], fs.encoder(k, c, q, inp.enc_valid)), "enc-nan"
        elif k % 8 == 4:
            qd = np.array(inp.qd_tach, dtype=np.float32)
            qd[0] = 2000.0                                          # |qd| > 1000 rad/s: outside the DBC range
            rep["Tacho"], kind = (fs.id["Tacho"], fs.tacho(k, c, qd, inp.tach_valid, strict=False)), "tach-range"
        elif k % 8 == 6:
            qdd = np.array(inp.qdd_des, dtype=np.float32)
            qdd[2] = np.inf
            rep["Desired"], kind = (fs.id["Desired"], fs.desired(k, c, inp.q_des, inp.qd_des, qdd, strict=False)), \
                "des-inf"
        h.cycle(inp, replace=rep)
        kinds[k] = kind
    s = h.finish()
    for k, kind in kinds.items():
        st = h.by_cycle[k].status
        if kind == "enc-nan":            # the frame is rejected: every encoder is stale, reported invalid
            assert st["TimedOut"] == 1 and [st[f"EncOk{j}"] for j in (1, 2, 3)] == [0, 0, 0]
            assert [st[f"EncSample{j}"] for j in (1, 2, 3)] == [1, 1, 1]
        elif kind == "tach-range":
            assert [st[f"TachOk{j}"] for j in (1, 2, 3)] == [0, 0, 0]
            assert [st[f"TachSample{j}"] for j in (1, 2, 3)] == [1, 1, 1]
        elif kind == "des-inf":          # no valid desired sample: thmb_step refuses the cycle (THMB_ERR_DESIRED)
            assert st["DesiredOk"] == 0 and st["StepStatus"] == 32
        else:
            assert st["StepStatus"] == 0 and st["TimedOut"] == 0
    assert s["nonfinite"] == 20 and s["range"] == 10 and s["missing"] == 30
    assert s["step_desired"] == 10


def test_five_percent_frame_loss(harness, healthy_inputs):
    h = harness()
    inputs = healthy_inputs[0]
    rng = np.random.default_rng(5)
    lost = 0
    drops = {}
    n = 400
    for k in range(n):
        drop = tuple(name for name in F.HARNESS_FRAMES if rng.random() < 0.05)
        lost += len(drop)
        drops[k] = drop
        h.cycle(inputs[k], drop=drop)
    s = h.finish()
    for k, drop in drops.items():
        a = h.by_cycle.get(k)
        if "Sync" in drop:
            assert a is None             # no SYNC, no cycle: its frames were early
            continue
        assert a is not None
        if drop:
            assert a.status["TimedOut"] == 1
            if "Encoder" in drop and a.status["StepStatus"] == 0:
                assert [a.status[f"EncSample{j}"] for j in (1, 2, 3)] == [1, 1, 1]
    frac = lost / (4 * n)
    assert 0.03 < frac < 0.07, frac
    assert s["missing"] > 0 and s["early"] > 0
    assert s["cycles"] == h.syncs_accepted
    print(f"\nframe loss: {lost} of {4 * n} frames ({100 * frac:.1f} %), {s['cycles']} cycles answered, "
          f"missing {s['missing']}, early {s['early']}, sequence {s['sequence']}")


def test_late_frame(harness, healthy_inputs):
    h = harness(wait_us=500000, close_by_sync=False)     # the cycle is closed by its wait bound here
    inputs = healthy_inputs[0]
    for k in range(50):
        inp = inputs[k]
        if k % 10 == 5:
            a = h.cycle(inp, drop=("Tacho",))
            assert a.status["TimedOut"] == 1
            assert [a.status[f"TachOk{j}"] for j in (1, 2, 3)] == [0, 0, 0]
            assert [a.status[f"TachSample{j}"] for j in (1, 2, 3)] == [1, 1, 1]   # stale: invalid, no fault
            assert h.send(*h.frames_of(inp)["Tacho"]) == "late"
        else:
            a = h.cycle(inp)
            assert a.status["TimedOut"] == 0
    s = h.finish()
    assert s["late"] == 5 and s["missing"] == 5 and s["timed_out"] == 5


def test_harness_restart_mid_run(harness, healthy_inputs, vcan):
    from thmb_host.can_transport import CanLink

    h = harness()
    inputs = healthy_inputs[0]
    for k in range(100):
        h.cycle(inputs[k])
    # the harness process "restarts": a new socket, cycles and alive counters from 0 again
    h.link.close()
    h.link = CanLink(vcan, 1, log=[str(h.out / "can-after-restart.log")])
    gap_seen = False
    for k in range(100):
        inp = inputs[k]
        a = h.cycle(inp)
        if a is not None and not gap_seen:
            gap_seen = True
            assert a.status["Flags"] & 0x8 and a.status["StepStatus"] == 0    # THMB_FLAG_CYCLE_GAP, no fault
    s = h.finish()
    assert gap_seen and s["sequence"] > 0
    assert s["cycles"] >= 198      # at most the first cycle after the restart is lost to E2E re-synchronisation


def test_burst_of_10000_junk_frames(harness, healthy_inputs):
    h = harness(log=False)
    inputs = healthy_inputs[0]
    rng = np.random.default_rng(10000)
    fs = h.fs
    for k in range(20):
        h.cycle(inputs[k])
    counted = filtered = 0
    want = {"unknown_id": 0, "length": 0, "crc": 0}
    for i in range(10000):
        r = rng.random()
        if r < 0.3:
            cid = int(rng.choice([0x001, 0x101, 0x501, 0x581, 0x601, 0x681, 0x701, 0x181, 0x281, 0x081]))
            n = int(rng.choice([0, 1, 8, 12, 20, 48, 64]))
            v = h.send_fast(cid, bytes(rng.integers(0, 256, n, dtype=np.uint8)))
        elif r < 0.55:
            name = str(rng.choice(["Sync", "Desired", "Encoder", "Tacho"]))
            n = int(rng.choice([0, 1, 7, 8, 12, 16, 20, 24, 32, 48, 64]))
            if n == fs.length[name]:
                n = 12
            v = h.send_fast(fs.id[name], bytes(rng.integers(0, 256, n, dtype=np.uint8)))
        elif r < 0.85:
            name = str(rng.choice(["Sync", "Desired", "Encoder", "Tacho"]))
            good = bytearray(rng.integers(0, 256, fs.length[name], dtype=np.uint8))
            good[1] &= 0xF7                                            # counter 0..7, reserved nibble random
            good[0] = F.p11_crc(bytes(good), fs.id[name]) ^ int(rng.integers(1, 256))   # never the right CRC
            v = h.send_fast(fs.id[name], bytes(good))
        else:
            cid = int(rng.integers(0, 0x800))
            if (cid & 0x7F) == 1 or cid == 0x080:
                cid ^= 0x02                                            # another node: dropped by the filter
            v = h.send_fast(cid, bytes(rng.integers(0, 256, int(rng.choice([8, 64])), dtype=np.uint8)))
        if i % 500 == 499:
            while h.link.poll(0.0):       # keep our own socket drained (it receives every junk frame back)
                pass
        if v is None:
            filtered += 1
        else:
            counted += 1
            want[v] += 1
    t0 = time.monotonic()
    a = h.cycle(inputs[20], timeout_s=120.0)     # the monitor first works through the burst (ASan, TCG: slow)
    drain_s = time.monotonic() - t0
    for k in range(21, 40):
        a = h.cycle(inputs[k])
        assert a.status["TimedOut"] == 0
    s = h.finish()
    assert counted + filtered == 10000 and filtered > 1000
    assert s["unknown_id"] == want["unknown_id"] and s["length"] == want["length"] and s["crc"] == want["crc"]
    assert s["kernel_drops"] == 0
    print(f"\njunk burst: 10000 frames, {filtered} dropped by the kernel filter, {counted} counted: {want}; "
          f"the next SYNC was answered {drain_s:.1f} s after the burst")


def test_sigint_clean_shutdown(harness, healthy_inputs):
    h = harness()
    for k in range(10):
        h.cycle(healthy_inputs[0][k])
    h.proc.proc.send_signal(signal.SIGINT)
    h.proc.proc.wait(timeout=10)
    assert h.link.wait_heartbeat(F.HB_STOPPED, 2.0)
    s = h.finish()
    assert s["cycles"] == 10


def test_overrun_flag_over_can(harness, healthy_inputs):
    """--budget-ns 1: every step costs more than its budget; the Status frame carries THMB_FLAG_OVERRUN, the
    overrun count and the measured cost (CLOCK_MONOTONIC ns around thmb_step)."""
    h = harness(extra_args=("--budget-ns", "1"))
    for k in range(10):
        a = h.cycle(healthy_inputs[0][k])
        st = a.status
        assert st["Flags"] & 0x20 and st["Overruns"] == k + 1
        assert 0 < st["CostLastNs"] <= st["CostWorstNs"]
    s = h.finish()
    assert s["overruns"] == 10


def test_sync_loss_after_isolation(harness, hil_out):
    """SYNCs lost after an isolation: encoder-tolerance (joint-1 encoder stuck at 0.7 s, isolated at once,
    substitution on) with 1, 2, 5 and 20 cycles never sent after it, then two 3-cycle gaps in a row (the in-process
    reference ran the same closed loop with the same cycles missing: test/hil/prepare.py). Every answer equals the
    in-process one bit for bit, the receive counters equal the model's; after each gap the joint stays monitored:
    its tachometer is checked at the first cycle after the gap, the substituted position is carried (not lost,
    q_unc finite and below 0.1 rad), no new isolation, no stop request."""
    from thmb_host.transport import MonitorInput

    from .conftest import reference

    ref = reference("encoder-tolerance-gaps", hil_out)
    skip = np.load(ref["dir"] / "skip.npy")          # cycles the monitor does not step
    unsent = np.load(ref["dir"] / "unsent.npy")      # ... of which these are never sent
    outs = ref["outputs"]
    iso1 = outs["joint"]["isolation"][:, 0]
    k_iso = int(np.nonzero(iso1 == 2)[0][0])
    assert k_iso == 701 and not skip[:k_iso].any()
    h = harness(config=ref["config"], expect={"outputs": outs, "status": ref["status"], "detections": 1, "emcy": 1})
    inputs = [MonitorInput.from_record(r) for r in ref["inputs"]]
    after_gap = []
    for k, inp in enumerate(inputs):
        if unsent[k]:
            continue                                     # the SYNC and the frames of cycle k are lost
        a = h.cycle(inp)
        assert (a is None) == bool(skip[k]), k           # after a long gap: refused (E2E re-synchronisation)
        if a is not None and skip[k - 1]:
            after_gap.append(a)
    s = h.finish()
    assert s["cycles"] == len(inputs) - int(skip.sum()) and s["sequence"] == 4 * int((skip & ~unsent).sum())
    assert len(after_gap) == len(np.nonzero(np.diff(skip.astype(int)) == -1)[0])
    for a in after_gap:
        st = a.status
        assert st["Flags"] & 0x8, st                    # THMB_FLAG_CYCLE_GAP
        assert st["Isolation1"] == 2 and st["EncFault1"] == 1 and st["TachFault1"] == 0
        assert st["TachChecked1"] == 1 and st["Lost1"] == 0 and st["StopRequest"] == 0
        assert 0.0 < a.tel[0]["QUnc"] < 0.1
        for j in (2, 3):
            assert st[f"Isolation{j}"] == 0 and st[f"EncChecked{j}"] == 1 and st[f"TachChecked{j}"] == 1
    print(f"\nSYNC loss after an isolation: {int(skip.sum())} cycles never sent in {len(after_gap)} gaps; joint 1's "
          f"q_unc after them {[round(float(a.tel[0]['QUnc']), 5) for a in after_gap]} rad")


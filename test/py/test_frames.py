"""Host-side CAN tests (no kernel CAN needed): the frame database, E2E golden vectors, C/Python byte
equality of packed frames through libthmb.so (the generated codec + thmb_rx/thmb_tx), and the whole
transport protocol over a python-can ``virtual`` bus against the C receive/step/transmit path."""
from __future__ import annotations

import ctypes as C
import json
import math
import re
import tomllib
from pathlib import Path

import can
import cantools
import numpy as np
import pytest

from thmb_host import _clib
from thmb_host import frames as F
from thmb_host.can_transport import (CanFrame, CanLink, CanTransport, InProcessCanMonitor, RxCycle, config_toml,
                                     parse_summary)
from thmb_host.transport import MonitorInput, MonitorOutput

REPO = Path(__file__).resolve().parents[2]
FD_DLC = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)


@pytest.fixture(scope="module")
def L():
    lib = _clib.lib()
    sig = {"thmb_rx_init": ([C.c_void_p, C.c_uint8], C.c_int), "thmb_tx_init": ([C.c_void_p, C.c_uint8], C.c_int),
           "thmb_rx_frame": ([C.c_void_p, C.c_uint32, C.c_char_p, C.c_size_t, C.c_void_p], C.c_int),
           "thmb_rx_expire": ([C.c_void_p, C.c_void_p], C.c_bool),
           "thmb_rx_get_counters": ([C.c_void_p, C.c_void_p], C.c_int),
           "thmb_tx_cycle": ([C.c_void_p, C.c_int, C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p,
                              C.c_void_p], C.c_int),
           "thmb_can_sizeof": ([C.c_int], C.c_size_t),
           "thmb_e2e_p11_crc": ([C.c_char_p, C.c_size_t, C.c_size_t, C.c_uint16], C.c_uint8)}
    for n, (a, r) in sig.items():
        getattr(lib, n).argtypes, getattr(lib, n).restype = a, r
    assert C.sizeof(RxCycle) == lib.thmb_can_sizeof(2)
    assert C.sizeof(CanFrame) == lib.thmb_can_sizeof(3)
    return lib


# ---------------------------------------------------------------------------------------------------- database
def test_database_layout():
    db = F.database()
    fs = F.FrameSet(1)
    want = {"Sync": 0x080, "Emcy": 0x081, "Status": 0x181, "Desired": 0x201, "TelemetryJ1": 0x281,
            "Encoder": 0x301, "TelemetryJ2": 0x381, "Tacho": 0x401, "TelemetryJ3": 0x481, "Heartbeat": 0x701}
    assert {m.name: m.frame_id for m in db.messages} == want
    for m in db.messages:
        assert m.is_fd and not m.is_extended_frame
        assert m.length in FD_DLC and m.length <= 64
        for s in m.signals:
            # raw == physical everywhere: the C codec is generated with --no-floating-point-numbers
            assert s.scale == 1 and s.offset == 0, (m.name, s.name)
            assert s.byte_order == "little_endian"
            if s.is_float:
                assert s.length == 32 and s.minimum is not None and s.maximum is not None
    assert fs.offset == {"Sync": 0, "Emcy": 6, "Status": 0, "Desired": 0, "TelemetryJ1": 0, "Encoder": 0,
                         "TelemetryJ2": 0, "Tacho": 0, "TelemetryJ3": 0, "Heartbeat": 6}
    f5 = F.FrameSet(5)
    assert f5.id["Status"] == 0x185 and f5.id["Sync"] == 0x080 and f5.id["Emcy"] == 0x085
    # the receive counters are the Status frame's Rej* signals, in thmb_can_reason_t order
    st = db.get_message_by_name("Status")
    names = [s.name for s in st.signals if s.name.startswith("Rej") or s.name == "Missing"]
    assert names == list(F.REASON_SIGNALS.values())


# ---------------------------------------------------------------------------------------------------- E2E
def test_e2e_golden_vectors(L):
    from crccheck.crc import Crc8GsmA
    from e2e.p11 import e2e_p11_protect

    assert Crc8GsmA.calc(b"123456789") == 0x37
    d = bytearray.fromhex("0001112233445566")
    e2e_p11_protect(d, 0x0123, increment_counter=False)
    assert d.hex() == "8001112233445566"                                   # can-and-harness.md section 4
    assert F.p11_crc(bytes(d), 0x0123) == 0x80 == F.crc8_reference(bytes(d), 0x0123)
    assert L.thmb_e2e_p11_crc(bytes(d), 8, 0, 0x0123) == 0x80
    # the vectors hard-coded in test/unit/test_can.c are autosar-e2e's
    src = (REPO / "test/unit/test_can.c").read_text()
    vec = re.findall(r"\{(\d+)U, (\d+)U, 0x([0-9A-Fa-f]+)U,\s*((?:\"[0-9a-f]+\"\s*)+)\}", src)
    assert len(vec) == 4
    for n, off, did, hx in vec:
        frame = bytes.fromhex("".join(re.findall(r"\"([0-9a-f]+)\"", hx)))
        n, off, did = int(n), int(off), int(did, 16)
        assert len(frame) == n
        buf = bytearray(frame)
        e2e_p11_protect(buf, did, offset=off, increment_counter=False)
        assert bytes(buf) == frame
        assert F.crc8_reference(frame, did, off) == frame[off]
    rng = np.random.default_rng(3)
    for _ in range(300):
        n = int(rng.choice([8, 20, 48, 64]))
        off = int(rng.integers(0, n - 1))
        data = bytes(rng.integers(0, 256, n, dtype=np.uint8))
        did = int(rng.integers(0, 0x800))
        want = F.crc8_reference(data, did, off)
        assert F.p11_crc(data, did, off) == want == L.thmb_e2e_p11_crc(data, n, off, did)


def test_e2e_receiver_classification():
    fs = F.FrameSet(1)
    r = F.E2EReceiver()
    frame = lambda c: fs.sync(1, c)
    got = [r.check(frame(c), 8, 0x080) for c in (9, 9, 10, 13, 2, 3, 2, 3, 14, 0)]
    assert got == ["OK", "REPEATED", "OK", "OK", "WRONG_SEQUENCE", "OK", "WRONG_SEQUENCE", "OK", "WRONG_SEQUENCE",
                   "OK"]
    bad = bytearray(frame(1))
    bad[4] ^= 1
    assert r.check(bytes(bad), 8, 0x080) == "CRC_ERROR"
    assert r.check(frame(1)[:7], 8, 0x080) == "LENGTH_ERROR"
    with pytest.raises(F.FrameError):
        F.protect(bytearray(8), 0x80, 15)


# ---------------------------------------------------------------------------------------------------- C == Python
def _random_output(rng, cycle):
    o = _clib.Output()
    o.cycle = cycle
    o.flags = int(rng.integers(0, 0x100))
    for j in range(3):
        jo = o.joint[j]
        for ch in (jo.enc, jo.tach):
            ch.residual, ch.lo, ch.hi, ch.ratio = (float(np.float32(x)) for x in rng.normal(0, 1e-3, 4))
            ch.tests = int(rng.integers(0, 16))
            ch.sample = int(rng.integers(0, 5))
            ch.checked = bool(rng.integers(0, 2))
            ch.fault = bool(rng.integers(0, 2))
        jo.q_valid, jo.qd_valid, jo.q_unc, jo.qd_unc, jo.u, jo.f_bound, jo.jerk = (
            float(np.float32(x)) for x in rng.normal(0, 3, 7))
        jo.isolation = int(rng.integers(0, 6))
        jo.lost = bool(rng.integers(0, 2))
    return o


def _as_monitor_output(o) -> MonitorOutput:
    rec = np.frombuffer(o, dtype=np.dtype(_clib.Output), count=1)[0]
    return MonitorOutput.from_record(rec, 0)


def test_tx_bytes_equal_python(L):
    rng = np.random.default_rng(11)
    tx = C.create_string_buffer(L.thmb_can_sizeof(1))
    assert L.thmb_tx_init(tx, 7) == 0
    fs = F.FrameSet(7)
    frames = (CanFrame * 7)()
    n = C.c_uint32()
    iso_prev = [0, 0, 0]
    emcy_counter = 0
    for k in range(200):
        o = _random_output(rng, 1000 + k)
        cyc = RxCycle()
        cyc.valid = True
        cyc.desired_ok = bool(rng.integers(0, 2))
        cyc.timed_out = bool(rng.integers(0, 2))
        cyc.inp.cycle = o.cycle
        for j in range(3):
            cyc.inp.enc_valid[j] = bool(rng.integers(0, 2))
            cyc.inp.tach_valid[j] = bool(rng.integers(0, 2))
        counters = (C.c_uint32 * 12)(*[int(x) for x in rng.integers(0, 2 ** 32, 12, dtype=np.uint64)])
        d = _clib.Diag()
        d.cost_last, d.cost_worst, d.overruns = (int(x) for x in rng.integers(0, 2 ** 32, 3, dtype=np.uint64))
        assert L.thmb_tx_cycle(tx, 0, C.byref(o), C.byref(cyc), counters, C.byref(d), frames, C.byref(n)) == 0
        mo = _as_monitor_output(o)
        c = k % 15
        want = [(fs.id["Status"], fs.status_frame(mo, 0, c, desired_ok=cyc.desired_ok, timed_out=cyc.timed_out,
                                                  enc_ok=list(cyc.inp.enc_valid), tach_ok=list(cyc.inp.tach_valid),
                                                  counters={r: counters[i + 1] for i, r in
                                                            enumerate(F.REASONS[1:])},
                                                  cost_last=d.cost_last, cost_worst=d.cost_worst,
                                                  overruns=d.overruns))]
        for j in range(3):
            if mo.isolation[j] != iso_prev[j]:
                iso = int(mo.isolation[j])
                code = {0: 0x0000, 1: 0x7300, 2: 0x7320, 3: 0x7310, 4: 0x7300, 5: 0xFF01}[iso]
                want.append((fs.id["Emcy"], fs.encode("Emcy", {"ErrorCode": code, "ErrorRegister": 0x21 if iso else 0,
                                                               "Joint": j + 1, "Sensor": iso,
                                                               "CycleLow": o.cycle & 0xFFFF},
                                                      emcy_counter, strict=False)))
                emcy_counter = (emcy_counter + 1) % 15
                iso_prev[j] = iso
        for j in range(3):
            want.append((fs.id[F.TELEMETRY[j]], fs.telemetry_frame(mo, j, c)))
        got = [(frames[i].id, bytes(frames[i].data[:frames[i].len])) for i in range(n.value)]
        assert got == want, f"cycle {k}"


def test_rx_matches_python_encoding(L):
    rng = np.random.default_rng(5)
    rx = C.create_string_buffer(L.thmb_can_sizeof(0))
    assert L.thmb_rx_init(rx, 3) == 0
    fs = F.FrameSet(3)
    cyc = RxCycle()
    for k in range(300):
        inp = MonitorInput(k, *(np.float32(rng.normal(0, 2, 3)) for _ in range(5)),
                           rng.integers(0, 2, 3).astype(bool), rng.integers(0, 2, 3).astype(bool))
        if k % 7 == 0:
            inp.q_enc[1] = np.nan
            inp.enc_valid[1] = False       # an invalid sample may carry NaN: passed through, not rejected
        frames = fs.harness_frames(inp)
        for i, (cid, data) in enumerate(frames):
            assert L.thmb_rx_frame(rx, cid, data, len(data), C.byref(cyc)) == 0
            assert cyc.valid == (i == 3)
        got = cyc.inp
        assert got.cycle == k
        for f in ("q_des", "qd_des", "qdd_des", "q_enc", "qd_tach"):
            a = np.array(list(getattr(got, f)), dtype=np.float32)
            b = np.asarray(getattr(inp, f), dtype=np.float32)
            assert np.array_equal(a.view(np.uint32), b.view(np.uint32)) or (np.isnan(a) == np.isnan(b)).all()
        assert list(got.enc_valid) == list(inp.enc_valid) and list(got.tach_valid) == list(inp.tach_valid)
    cnt = (C.c_uint32 * 12)()
    L.thmb_rx_get_counters(rx, cnt)
    assert cnt[0] == 1200 and sum(cnt[1:]) == 0


# ---------------------------------------------------------------------------------------------------- config file
def test_config_toml_roundtrip():
    from thmb_host import firmware as fw

    d = fw.config_to_dict(fw.default_config())
    d["mode"] = 1
    d["kp"] = [400.0, 0.1 + 0.2, 1e-7]
    text = config_toml(d)
    back = tomllib.loads(text)["monitor"]
    assert back == {k: (list(v) if isinstance(v, (list, tuple)) else v) for k, v in d.items()}
    assert parse_summary("x\nthmb-monitor: summary: cycles=3 crc=0 mode=box\n") == {"cycles": 3, "crc": 0, "mode": "box"}


def test_bus_load_figures():
    fd15 = F.bus_load(1000.0, 1e6, 5e6)
    fd11 = F.bus_load(1000.0, 1e6, None)
    classic = F.bus_load(1000.0, 1e6, classic=True)
    assert classic["load"] > fd11["load"] > fd15["load"] > 0.5
    # a 64-byte FD frame at 1/5 Mbit/s, worst-case stuffing: 34 nominal-rate bits (17 arbitration + 4 stuff +
    # CRC delimiter + ACK/EOF/IFS 12) + 678 data-rate bits (ESI, DLC, 512 data, 129 stuff, stuff count 4,
    # CRC-21, 7 fixed stuff)
    assert F.fd_frame_bits(64, True, 1e6, 5e6) == pytest.approx(34e-6 + 678 / 5e6)
    assert F.classic_frame_bits(8) == 135


# ---------------------------------------------------------------------------------------------------- virtual bus
def test_virtual_bus_fd_roundtrip():
    fs = F.FrameSet(1)
    a = can.Bus(interface="virtual", channel="thmb-rt", receive_own_messages=False)
    b = can.Bus(interface="virtual", channel="thmb-rt", receive_own_messages=False)
    try:
        out = _as_monitor_output(_random_output(np.random.default_rng(1), 77))
        data = fs.telemetry_frame(out, 2, 4)
        a.send(can.Message(arbitration_id=fs.id["TelemetryJ3"], data=data, is_fd=True, is_extended_id=False))
        m = b.recv(1.0)
        assert m is not None and m.is_fd and len(m.data) == 64
        sig = fs.decode(m.arbitration_id, bytes(m.data))
        assert sig["CycleLow"] == 77 and np.float32(sig["U"]) == out.u[2] and np.float32(sig["Jerk"]) == out.jerk[2]
    finally:
        a.shutdown()
        b.shutdown()


def _strip(rep):
    r = json.loads(json.dumps(rep, default=lambda x: x.item() if hasattr(x, "item") else str(x)))
    for k in ("wall_s", "cycles_per_s", "realtime_factor"):
        r["summary"].pop(k, None)
    r["tool"].pop("transport", None)
    r.pop("diag", None)
    return r


def test_paper_scenario_over_virtual_bus_equals_in_process(tmp_path):
    """The paper's encoder failure through the full CAN protocol (C rx/step/tx on a virtual bus): detected in
    the Status frame of cycle 1301, EMCY right after it, the report equal to the in-process report."""
    from thmb_host.replay import replay, reproduce_report
    from thmb_host.report import write_report
    from thmb_host.runner import monitor_config, run_scenario
    from thmb_host.scenario import load_scenario

    s = load_scenario("paper-encoder-fault")
    ref = run_scenario(s, plots=False)
    mon = InProcessCanMonitor(monitor_config(s), channel="thmb-paper").start()
    log = tmp_path / "can.log"
    tp = CanTransport("thmb-paper", interface="virtual", spawn=False, log=[str(log), str(tmp_path / "can.blf")])
    try:
        res = run_scenario(s, transport=tp, plots=False)
    finally:
        mon.stop()
    assert _strip(res.report) == _strip(ref.report)
    f = res.report["faults"][0]
    assert f["detected_cycle"] == 1301 and f["isolated_sensor"] == "encoder"
    a = tp.link.answers[1301]
    assert a.status["Isolation1"] == 2 and a.status["Flags"] & 0x1 and a.status["EncFault1"] == 1
    assert tp.link.answers[1300].status["Isolation1"] == 0
    assert len(tp.link.emcys) == 1
    e = tp.link.emcys[0]
    assert (e["ErrorCode"], e["Joint"], e["Sensor"], e["CycleLow"]) == (0x7320, 1, 2, 1301)
    assert e["t"] >= a.t_status                                   # the EMCY follows the Status
    lat = tp.detection_latency(1301, 1, "encoder")
    assert lat["latency_cycles"] == 0 and lat["status_us"] > 0 and lat["emcy_us"] >= lat["status_us"]
    # both log formats hold every frame (8 per cycle + 1 EMCY + boot-up heartbeat; the virtual monitor sends
    # no periodic heartbeat)
    n = sum(1 for _ in can.LogReader(str(log)))
    assert n == tp.link.frames_seen
    assert sum(1 for _ in can.LogReader(str(tmp_path / "can.blf"))) == n
    # replay the log against a fresh monitor: same answers, same report
    write_report(res.report, tmp_path / "report.json")
    mon2 = InProcessCanMonitor(monitor_config(s), channel="thmb-replay").start()
    try:
        rr = replay(log, None, channel="thmb-replay", interface="virtual", spawn=False)
    finally:
        mon2.stop()
    assert rr.ok, rr.mismatches[:5]
    rep, diffs, inp = reproduce_report(rr, json.loads((tmp_path / "report.json").read_text()))
    assert diffs == [] and inp == []


def test_bad_traffic_counted_over_virtual_bus():
    """Each kind of bad frame is counted under its reason by the C receiver; the cycle still closes."""
    from thmb_host import firmware as fw

    cfg = fw.config_to_dict(fw.default_config())
    mon = InProcessCanMonitor(cfg, channel="thmb-bad", wait_s=0.05).start()
    link = CanLink("thmb-bad", 1, "virtual")
    try:
        fs = link.fs
        inp = MonitorInput(0, *(np.zeros(3, np.float32) for _ in range(5)), np.ones(3, bool), np.ones(3, bool))
        link.send_cycle(inp)
        assert link.wait_answer(0, 2.0) is not None
        inp.cycle = 1
        sync, des, enc, tach = fs.harness_frames(inp)
        link.send(*sync)
        link.send(0x601, bytes(8))                                  # unknown id of this node
        link.send(des[0], des[1][:20])                              # wrong DLC
        bad = bytearray(enc[1])
        bad[9] ^= 0x40
        link.send(enc[0], bytes(bad))                               # bad CRC
        link.send(*des)
        link.send(*des)                                             # repeated counter
        link.send(*tach)
        link.send(*enc)                                             # completes the cycle
        a = link.wait_answer(1, 2.0)
        assert a is not None and a.status["TimedOut"] == 0
        c = F.FrameSet.counters(a.status)
        assert (c["unknown_id"], c["length"], c["crc"], c["repeated"]) == (1, 1, 1, 1)
        assert sum(c.values()) == 4
        assert a.status["StepStatus"] == 0
    finally:
        link.close()
        mon.stop()


def test_rx_model_agrees_with_c_receiver(L):
    """Differential test: thmb_rx (C) and the Python model (thmb_host.rx_model) give the same verdict for every
    frame of a random mix of good, corrupted, repeated, reordered, late, early and NaN traffic."""
    from thmb_host.rx_model import RxModel

    rng = np.random.default_rng(2024)
    rx = C.create_string_buffer(L.thmb_can_sizeof(0))
    assert L.thmb_rx_init(rx, 2) == 0
    model = RxModel(2)
    fs = model.fs
    cyc = RxCycle()
    codes = F.REASONS
    history = []
    n_frames = 0
    for k in range(1500):
        inp = MonitorInput(int(k + rng.integers(-2, 3)) if rng.random() < 0.05 else k,
                           *(np.float32(rng.normal(0, 2, 3)) for _ in range(5)), rng.random(3) < 0.9,
                           rng.random(3) < 0.9)
        if rng.random() < 0.03:
            inp.q_enc[int(rng.integers(0, 3))] = rng.choice([np.nan, np.inf, 5000.0])
        if rng.random() < 0.03:
            inp.qdd_des[0] = rng.choice([np.nan, -2e5])
        frames = fs.harness_frames(inp, counter=int(rng.integers(0, 15)) if rng.random() < 0.05 else None)
        history += frames
        out = []
        for cid, data in frames:
            r = rng.random()
            if r < 0.04:
                continue                                              # lost
            if r < 0.07:
                data = bytearray(data)
                data[int(rng.integers(0, len(data)))] ^= 1 << int(rng.integers(0, 8))
            elif r < 0.09:
                data = data[:int(rng.integers(0, len(data)))]
            elif r < 0.12:
                out.append((cid, data))                               # repeated
            elif r < 0.14:
                out.append(history[int(rng.integers(0, len(history)))])   # an old frame
            out.append((cid, bytes(data)))
        if rng.random() < 0.05:
            out.append((int(rng.choice([0x602, 0x182, 0x7FF, 0x202])), bytes(rng.integers(0, 256, 8, dtype=np.uint8))))
        rng.shuffle(out) if rng.random() < 0.05 else None
        for cid, data in out:
            v = L.thmb_rx_frame(rx, cid, bytes(data), len(data), C.byref(cyc))
            m = model.frame(cid, bytes(data))
            n_frames += 1
            assert codes[v] == m, f"cycle {k} frame 0x{cid:03X} len {len(data)}: C {codes[v]}, model {m}"
            if cyc.valid:
                c, timed_out, miss = model.closed[-1]
                assert (cyc.inp.cycle, cyc.timed_out, cyc.missing) == (c & 0xFFFFFFFF, timed_out, len(miss))
        if rng.random() < 0.5:
            assert L.thmb_rx_expire(rx, C.byref(cyc)) == model.expire()
    cnt = (C.c_uint32 * 12)()
    L.thmb_rx_get_counters(rx, cnt)
    assert {r: cnt[i] for i, r in enumerate(codes)} == model.counts
    assert sum(cnt[:11]) == n_frames
    assert all(model.counts[r] > 0 for r in codes)                   # every reason was exercised


def test_monitor_exit_codes(tmp_path):
    """thmb-monitor's documented exit status: 2 usage, 3 configuration (with the thmb_status_name), 4 socket."""
    import socket
    import subprocess

    from thmb_host.can_transport import default_monitor_path

    exe = default_monitor_path()
    if not exe.exists():
        pytest.skip(f"{exe} not built (make thmb-monitor)")

    def run(*args):
        p = subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=20)
        return p.returncode, p.stderr

    assert run()[0] == 2
    assert run("--can")[0] == 2
    assert run("--can", "vcan0", "--node", "0")[0] == 2
    assert run("--can", "vcan0", "--wait-us", "x")[0] == 2
    assert run("--can", "vcan0", "--bogus", "1")[0] == 2
    rc, out = run("--help")
    assert rc == 0
    bad = tmp_path / "bad.toml"
    bad.write_text("[monitor]\nkq = 1\n")
    rc, err = run("--can", "vcan0", "--config", str(bad))
    assert rc == 3 and "unknown key 'kq'" in err and ":2:" in err
    dt = tmp_path / "dt.toml"
    dt.write_text("[monitor]\ndt_s = 1.0\n")
    rc, err = run("--can", "vcan0", "--config", str(dt))
    assert rc == 3 and "THMB_ERR_CFG_DT" in err
    assert run("--can", "vcan0", "--config", str(tmp_path / "missing.toml"))[0] == 3
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
        rc, err = run("--can", "nosuchcan0")          # SocketCAN present: no such interface
    except OSError:
        rc, err = run("--can", "vcan0")               # this kernel has no SocketCAN at all
    assert rc == 4, err


# ---------------------------------------------------------------------------------------------------- any robot
def _gen_dbc():
    import importlib.util

    spec = importlib.util.spec_from_file_location("gen_dbc", Path(__file__).resolve().parents[2] / "tools" /
                                                  "gen_dbc.py")
    m = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(m)
    return m


def test_generator_writes_the_puma_dbc_byte_for_byte():
    g = _gen_dbc()
    assert g.dbc_text("puma560", 3) == F.DBC_PATH.read_text()
    for r in ("ur5", "puma560-6"):
        assert g.dbc_text(r, 6) == F.dbc_path(r).read_text(), f"{r}: run tools/gen_dbc.py"


@pytest.mark.parametrize("nj", range(1, 7))
def test_frames_for_nj_joints_fit_can_fd_and_keep_sensors_apart(nj, tmp_path):
    """Every frame <= 64 B at a CAN FD length, signals inside it without overlap (cantools' strict load), the
    encoder and the tachometer in frames of their own with a Valid bit per joint, every joint's Desired sample in
    exactly one Desired frame, one Telemetry frame per joint, distinct identifiers."""
    g = _gen_dbc()
    p = tmp_path / "x.dbc"
    p.write_text(g.dbc_text(f"test{nj}", nj))
    db = cantools.database.load_file(str(p), strict=True)
    ids = [m.frame_id for m in db.messages]
    assert len(ids) == len(set(ids))
    for m in db.messages:
        assert m.length <= 64 and m.length in g.FD_LENGTHS, m.name
        assert max(s.start + s.length for s in m.signals) <= 8 * m.length, m.name
    fs = F.FrameSet(dbc=str(p))
    assert fs.nj == nj and fs.telemetry == tuple(f"TelemetryJ{j}" for j in range(1, nj + 1))
    for kind, val in (("Encoder", "QEnc"), ("Tacho", "QdTach")):
        names = {s.name for s in fs.msg[kind].signals}
        assert {f"Valid{j}" for j in range(1, nj + 1)} <= names and {f"{val}{j}" for j in range(1, nj + 1)} <= names
    joints = sorted(j for js in fs.desired_frames.values() for j in js)
    assert joints == list(range(nj)) and len(fs.desired_frames) == (1 if nj <= 4 else 2)
    assert fs.msg["Status"].get_signal_by_name("Isolation%d" % nj) and fs.length["Status"] == 64


def test_six_joint_frames_round_trip():
    """ur5: a MonitorInput of 6 joints through the harness frames and a MonitorOutput through Status + 6
    Telemetry frames, decoded back bit for bit (float32)."""
    fs = F.FrameSet(node=5, robot="ur5")
    assert fs.nj == 6 and fs.id["TelemetryJ4"] == 0x2C5 and fs.id["Desired2"] == 0x505
    rng = np.random.default_rng(4)
    f32 = lambda n: rng.uniform(-2, 2, n).astype(np.float32)  # noqa: E731
    inp = MonitorInput(cycle=77, q_des=f32(6), qd_des=f32(6), qdd_des=f32(6), q_enc=f32(6), qd_tach=f32(6),
                       enc_valid=np.array([1, 1, 0, 1, 1, 1], bool), tach_valid=np.ones(6, bool))
    got, valid = {}, {}
    for cid, data in fs.harness_frames(inp):
        d = fs.decode(cid, data)
        got.update(d)
        valid[fs.classify(cid)] = [d.get(f"Valid{j}") for j in range(1, 7)]
    for j in range(6):
        assert np.float32(got[f"QDes{j + 1}"]) == inp.q_des[j] and np.float32(got[f"QddDes{j + 1}"]) == inp.qdd_des[j]
        assert np.float32(got[f"QEnc{j + 1}"]) == inp.q_enc[j] and np.float32(got[f"QdTach{j + 1}"]) == inp.qd_tach[j]
    assert valid["Encoder"] == [1, 1, 0, 1, 1, 1] and valid["Tacho"] == [1] * 6
    assert [fs.classify(c) for c, _ in fs.harness_frames(inp)] == ["Sync", "Desired", "Desired2", "Encoder", "Tacho"]
    z = np.zeros(6, np.float32)
    out = MonitorOutput(cycle=77, status=0, flags=0x201, enc_residual=f32(6), enc_lo=f32(6), enc_hi=f32(6),
                        enc_ratio=f32(6), enc_tests=np.arange(6, dtype=np.uint8), enc_sample=np.zeros(6, np.uint8),
                        enc_checked=np.ones(6, bool), enc_fault=np.zeros(6, bool), tach_residual=f32(6), tach_lo=z,
                        tach_hi=z, tach_ratio=z, tach_tests=np.zeros(6, np.uint8),
                        tach_sample=np.array([0, 0, 0, 0, 1, 0], np.uint8), tach_checked=np.ones(6, bool),
                        tach_fault=np.array([0, 0, 0, 0, 1, 0], bool), q_valid=f32(6), qd_valid=f32(6), q_unc=z,
                        qd_unc=z, u=z, f_bound=z, jerk=z, isolation=np.array([0, 0, 0, 0, 3, 0], np.uint8),
                        lost=np.zeros(6, bool))
    st = fs.decode("Status", fs.status_frame(out, 0, 3, enc_ok=[True] * 6, tach_ok=[True] * 4 + [False, True]))
    assert st["TachOk5"] == 0 and st["Isolation5"] == 3 and st["StopRequest"] == 1
    tel = [fs.decode(n, fs.telemetry_frame(out, j, 3)) for j, n in enumerate(fs.telemetry)]
    back = fs.output(st, tel)
    for f in ("enc_residual", "tach_residual", "q_valid", "enc_tests", "tach_sample", "isolation", "tach_fault"):
        assert np.array_equal(getattr(back, f), getattr(out, f)), f
    with pytest.raises(ValueError, match="node must be 1..63 for 6 joints"):
        F.FrameSet(node=64, robot="ur5")

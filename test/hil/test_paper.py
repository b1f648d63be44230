"""The paper's scenario over vcan: thmb-monitor as its own process, the harness over python-can (in the guest).

The joint-1 encoder failure at 1.3 s (paper Fig. 2): every cycle's monitor input of the in-process reference run
(test/hil/prepare.py, same seed) goes over the bus through CanTransport, and

* every Status + Telemetry answer equals the in-process thmb_output_t bit for bit, every step status too (the
  report built from the bus answers equals the in-process report: test_reports.py checks it on the host);
* the failure is flagged in the Status frame of the first faulty cycle (1301), the EMCY follows;
* detection latency in cycles (asserted: 0) and in microseconds from kernel timestamps (reported);
* the lock-step run and the replay use the defaults (the lock-step wait bound): no cycle times out;
* the recorded candump log, replayed against a fresh monitor with the defaults, reproduces every answer;
* a paced (1 kHz) run gives the timing figures (reported, not asserted: TCG inflates them about 10x); its
  response times are taken over the complete cycles only, the timed-out ones are counted.

(The plant simulation itself does not run here: with substitution off the monitor's inputs do not depend on its
outputs, and under TCG the Pinocchio plant and its import cost minutes. test/py/test_frames.py runs the full
closed loop through the same transport on a python-can virtual bus.)
"""
from __future__ import annotations

import json

import can
import numpy as np
import pytest

from thmb_host.can_transport import LOCKSTEP_WAIT_US, CanTransport
from thmb_host.replay import replay

from .conftest import SAN_MARKERS, monitor_env, reference

pytestmark = pytest.mark.usefixtures("vcan")


def drive(tp: CanTransport, ref: dict, n: int | None = None):
    """Feeds the reference inputs through the transport; returns (outputs, statuses)."""
    inputs = ref["inputs"][:n]
    outs = np.zeros(len(inputs), dtype=ref["outputs"].dtype)   # the robot's thmb_output_t (OUTPUT_DTYPE: puma560)
    status = np.zeros(len(inputs), dtype=np.int32)
    tp.start(ref["config"])
    try:
        for k in range(len(inputs)):
            status[k] = tp.step_record(inputs[k], outs[k])
    finally:
        tp.close()
    return outs, status


def first_difference(a, b):
    for k in range(len(a)):
        if a[k].tobytes() != b[k].tobytes():
            return k
    return None


@pytest.fixture(scope="module")
def paper_run(vcan, monitor_exe, hil_out):
    ref = reference("paper-encoder-fault", hil_out)
    out = hil_out / "paper"
    out.mkdir(parents=True, exist_ok=True)
    tp = CanTransport(vcan, monitor_exe=monitor_exe, monitor_env=monitor_env(),
                      log=[str(out / "can.log"), str(out / "can.blf")], workdir=out / "monitor")
    assert tp.wait_us == LOCKSTEP_WAIT_US                 # the lock-step default
    outs, status = drive(tp, ref)
    np.save(out / "outputs.npy", outs)
    lat = tp.detection_latency(1301, 1, "encoder")
    timing = {"lockstep": tp.timing(), "detection": lat, "monitor_summary": tp.monitor_summary}
    (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    return ref, outs, status, tp, out


def test_answers_equal_in_process(paper_run):
    ref, outs, status, tp, out = paper_run
    assert tp.monitor_returncode == 0
    err = (out / "monitor" / "monitor.stderr").read_text()
    assert not any(m in err for m in SAN_MARKERS), err[-3000:]
    assert np.array_equal(status, ref["status"])
    k = first_difference(outs, ref["outputs"])
    assert k is None, f"cycle {k}: bus {outs[k]} != in-process {ref['outputs'][k]}"
    ms = tp.monitor_summary
    assert ms["cycles"] == 2000 and ms["step_ok"] == 2000 and ms["detections"] == 1 and ms["emcy"] == 1
    assert all(ms[r] == 0 for r in ("unknown_id", "length", "crc", "repeated", "sequence", "nonfinite", "range",
                                    "late", "early", "duplicate", "missing", "timed_out", "kernel_drops"))
    assert tp.link.e2e_errors == {} and tp.link.orphan_telemetry == 0
    t = tp.timing()
    assert t["timed_out"] == 0 and t["complete"] == 2000 and t["response"]["n"] == 2000
    assert t["response"]["min_us"] > 0                    # a complete cycle's Status follows its last frame


def test_flagged_in_status_of_first_faulty_cycle_then_emcy(paper_run):
    ref, outs, status, tp, out = paper_run
    L = tp.link
    before, at = L.answers[1300].status, L.answers[1301].status
    assert before["Isolation1"] == 0 and before["Flags"] & 0x1 == 0
    assert at["Isolation1"] == 2 and at["EncFault1"] == 1 and at["Flags"] & 0x1 and at["EncTests1"] != 0
    assert [e["ErrorCode"] for e in L.emcys] == [0x7320]
    e = L.emcys[0]
    assert (e["Joint"], e["Sensor"], e["CycleLow"], e["ErrorRegister"]) == (1, 2, 1301, 0x21)
    assert e["t"] >= L.answers[1301].t_status
    # in the candump log the EMCY comes right after the Status of cycle 1301, before its Telemetry
    msgs = sorted(can.LogReader(str(out / "can.log")), key=lambda m: m.timestamp)
    i = next(i for i, m in enumerate(msgs)
             if m.arbitration_id == 0x181 and bytes(m.data[2:6]) == (1301).to_bytes(4, "little"))
    assert msgs[i + 1].arbitration_id == 0x081
    assert len(msgs) == L.frames_seen and sum(1 for _ in can.LogReader(str(out / "can.blf"))) == len(msgs)


def test_detection_latency(paper_run):
    ref, outs, status, tp, out = paper_run
    lat = tp.detection_latency(1301, 1, "encoder")
    assert lat["latency_cycles"] == 0 and lat["detected_cycle"] == 1301 and lat["emcy_code"] == 0x7320
    assert 0 < lat["status_us"] <= lat["emcy_us"]
    t = tp.timing()["response"]
    print(f"\nlock-step over vcan: detection at cycle {lat['detected_cycle']} (+{lat['latency_cycles']} cycles), "
          f"Status +{lat['status_us']:.0f} us, EMCY +{lat['emcy_us']:.0f} us after the faulty Encoder frame; "
          f"response p50 {t['p50_us']:.0f} us, p99 {t['p99_us']:.0f} us, max {t['max_us']:.0f} us ({t['n']} cycles)")


def test_replay_reproduces_the_answers(paper_run, monitor_exe, hil_out, vcan):
    ref, outs, status, tp, out = paper_run
    d = hil_out / "paper-replay"
    rr = replay(out / "can.log", ref["config"], channel=vcan, monitor_exe=monitor_exe, workdir=d,
                out_log=str(d / "replay.log"), env=monitor_env())          # the defaults
    assert rr.waits_timed_out == [] and rr.mismatches == [], rr.mismatches[:10]
    assert len(rr.link.answers) == 2000 and len(rr.link.emcys) == 1
    print(f"\nreplay: {rr.frames_sent} frames in {rr.wall_s:.1f} s, every answer reproduced")


def test_paced_1khz_timing(vcan, monitor_exe, hil_out):
    ref = reference("paper-fault-free", hil_out)
    out = hil_out / "paced"
    out.mkdir(parents=True, exist_ok=True)
    tp = CanTransport(vcan, monitor_exe=monitor_exe, monitor_env=monitor_env(), mode="paced", wait_us=800,
                      log=str(out / "can.log"), workdir=out / "monitor")
    n = 300
    outs, status = drive(tp, ref, n)
    t = tp.timing()
    t["monitor_summary"] = tp.monitor_summary
    (out / "timing.json").write_text(json.dumps(t, indent=2) + "\n")
    assert tp.wait_us == 800                              # paced: a real-time wait bound, passed on
    assert t["cycles"] == n and t["timed_out"] == tp.monitor_summary.get("timed_out")
    assert t["response"]["n"] == t["complete"] == n - t["timed_out"]
    assert t["response"]["n"] == 0 or t["response"]["min_us"] > 0
    if tp.monitor_summary.get("timed_out", 0) == 0:      # no frame arrived after the 800 us wait bound
        assert first_difference(outs, ref["outputs"][:n]) is None
    r, p = t["response"], t.get("sync_period", {})
    print(f"\npaced 1 kHz over vcan: response p50 {r['p50_us']:.0f} us, p99 {r['p99_us']:.0f} us, "
          f"max {r['max_us']:.0f} us; SYNC period p50 {p.get('p50_us', 0):.0f} us, p99 {p.get('p99_us', 0):.0f} us; "
          f"late slots {t['late_slots']} of {t['cycles']}; timed out {t['timed_out']} (excluded from the response)")

"""The paper's scenario over vcan: thmb-monitor as its own process, the harness over python-can.

* the joint-1 encoder failure at 1.3 s is flagged in the Status frame of the first faulty cycle (1301), the EMCY
  follows, and the report equals the in-process run's report for the same seed;
* detection latency in cycles (asserted: 0) and microseconds from kernel timestamps (reported);
* the recorded candump log, replayed against a fresh monitor, reproduces the answers and the report;
* a paced (1 kHz) run gives the timing figures (reported, not asserted: TCG inflates them ~10x).
"""
from __future__ import annotations

import json

import can
import pytest

from thmb_host.can_transport import CanTransport
from thmb_host.replay import replay, reproduce_report
from thmb_host.runner import run_scenario
from thmb_host.scenario import load_scenario

from .conftest import SAN_MARKERS, monitor_env

pytestmark = pytest.mark.usefixtures("vcan")


def _strip(rep):
    r = json.loads(json.dumps(rep, default=lambda x: x.item() if hasattr(x, "item") else str(x)))
    for k in ("wall_s", "cycles_per_s", "realtime_factor"):
        r["summary"].pop(k, None)
    r["tool"].pop("transport", None)
    r.pop("diag", None)
    r.pop("plots", None)
    return r


@pytest.fixture(scope="module")
def paper_run(vcan, monitor_exe, hil_out):
    s = load_scenario("paper-encoder-fault")
    ref = run_scenario(s, plots=False)
    out = hil_out / "paper"
    out.mkdir(parents=True, exist_ok=True)
    tp = CanTransport(vcan, monitor_exe=monitor_exe, monitor_env=monitor_env(), wait_us=500000,
                      log=[str(out / "can.log"), str(out / "can.blf")],
                      workdir=out / "monitor")
    res = run_scenario(s, transport=tp, out_dir=out, plots=False)
    lat = tp.detection_latency(1301, 1, "encoder")
    timing = {"lockstep": tp.timing(), "detection": lat, "monitor_summary": tp.monitor_summary}
    (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    return s, ref, res, tp, out


def test_report_equals_in_process(paper_run):
    s, ref, res, tp, out = paper_run
    assert tp.monitor_returncode == 0
    err = (out / "monitor" / "monitor.stderr").read_text()
    assert not any(m in err for m in SAN_MARKERS), err[-3000:]
    assert _strip(res.report) == _strip(ref.report)
    assert res.report["tool"]["transport"] == "can"
    f = res.report["faults"][0]
    assert (f["detected_cycle"], f["latency_cycles"], f["isolated_sensor"]) == (1301, 0, "encoder")
    assert res.report["summary"]["false_alarm_count"] == 0
    ms = tp.monitor_summary
    assert ms["cycles"] == 2000 and ms["step_ok"] == 2000 and ms["detections"] == 1 and ms["emcy"] == 1
    assert all(ms[r] == 0 for r in ("unknown_id", "length", "crc", "repeated", "sequence", "nonfinite", "range",
                                    "late", "early", "duplicate", "missing", "timed_out", "kernel_drops"))


def test_flagged_in_status_of_first_faulty_cycle_then_emcy(paper_run):
    s, ref, res, tp, out = paper_run
    L = tp.link
    before, at = L.answers[1300].status, L.answers[1301].status
    assert before["Isolation1"] == 0 and before["Flags"] & 0x1 == 0
    assert at["Isolation1"] == 2 and at["EncFault1"] == 1 and at["Flags"] & 0x1 and at["EncTests1"] != 0
    assert [e["ErrorCode"] for e in L.emcys] == [0x7320]
    e = L.emcys[0]
    assert (e["Joint"], e["Sensor"], e["CycleLow"], e["ErrorRegister"]) == (1, 2, 1301, 0x21)
    assert e["t"] >= L.answers[1301].t_status
    # in the candump log the EMCY comes right after the Status of cycle 1301, before its Telemetry
    msgs = list(can.LogReader(str(out / "can.log")))
    i = next(i for i, m in enumerate(msgs) if m.arbitration_id == 0x181 and m.data[2:6] == (1301).to_bytes(4, "little"))
    assert msgs[i + 1].arbitration_id == 0x081
    assert len(msgs) == L.frames_seen and sum(1 for _ in can.LogReader(str(out / "can.blf"))) == len(msgs)


def test_detection_latency(paper_run):
    s, ref, res, tp, out = paper_run
    lat = tp.detection_latency(1301, 1, "encoder")
    assert lat["latency_cycles"] == 0 and lat["detected_cycle"] == 1301 and lat["emcy_code"] == 0x7320
    assert 0 < lat["status_us"] <= lat["emcy_us"]
    t = tp.timing()["response"]
    print(f"\nlock-step over vcan: detection at cycle {lat['detected_cycle']} (+{lat['latency_cycles']} cycles), "
          f"Status +{lat['status_us']:.0f} us, EMCY +{lat['emcy_us']:.0f} us after the faulty Encoder frame; "
          f"response p50 {t['p50_us']:.0f} us, p99 {t['p99_us']:.0f} us, max {t['max_us']:.0f} us ({t['n']} cycles)")


def test_replay_reproduces_the_report(paper_run, monitor_exe, hil_out, vcan):
    s, ref, res, tp, out = paper_run
    rep0 = json.loads((out / "report.json").read_text())
    rr = replay(out / "can.log", rep0["monitor_config"], channel=vcan, monitor_exe=monitor_exe, wait_us=500000,
                workdir=hil_out / "paper-replay", out_log=str(hil_out / "paper-replay" / "replay.log"),
                env=monitor_env())
    assert rr.waits_timed_out == [] and rr.mismatches == [], rr.mismatches[:10]
    assert len(rr.link.answers) == 2000 and len(rr.link.emcys) == 1
    rep, diffs, inp = reproduce_report(rr, rep0)
    assert inp == [] and diffs == [], (inp[:5], diffs[:10])
    print(f"\nreplay: {rr.frames_sent} frames in {rr.wall_s:.1f} s, answers and report reproduced")


def test_paced_1khz_timing(vcan, monitor_exe, hil_out):
    s = load_scenario("paper-fault-free").with_changes(duration_s=0.5)
    ref = run_scenario(s, plots=False)
    out = hil_out / "paced"
    out.mkdir(parents=True, exist_ok=True)
    tp = CanTransport(vcan, monitor_exe=monitor_exe, monitor_env=monitor_env(), mode="paced", wait_us=800,
                      log=str(out / "can.log"),
                      workdir=out / "monitor")
    res = run_scenario(s, transport=tp, plots=False)
    t = tp.timing()
    (out / "timing.json").write_text(json.dumps(t, indent=2) + "\n")
    assert t["cycles"] == 500 and t["response"]["n"] == 500
    # the monitor waited at most 800 us for frames it never missed here: same answers as in-process
    if tp.monitor_summary.get("timed_out", 0) == 0:
        assert _strip(res.report) == _strip(ref.report)
    r, p = t["response"], t.get("sync_period", {})
    print(f"\npaced 1 kHz over vcan: response p50 {r['p50_us']:.0f} us, p99 {r['p99_us']:.0f} us, "
          f"max {r['max_us']:.0f} us; SYNC period p50 {p.get('p50_us', 0):.0f} us, p99 {p.get('p99_us', 0):.0f} us; "
          f"late slots {t['late_slots']} of {t['cycles']}; monitor timed out {tp.monitor_summary.get('timed_out')}")

"""`thmb-harness replay --in-process`: a recorded CAN log through thmb-monitor's C receive, step and transmit path
(thmb_rx, thmb_step, thmb_tx of libthmb.so) in this process, without a kernel bus: it reproduces every answer
(timed-out cycles included) and the run's report. The logs are recorded here over python-can's virtual bus
against the same C path in a thread (InProcessCanMonitor), written by CanTransport as hil-run writes them."""
from __future__ import annotations

import json

import can
import numpy as np
import pytest

from thmb_host import frames as F
from thmb_host.can_transport import CanLink, CanTransport, InProcessCanMonitor
from thmb_host.cli import main
from thmb_host.replay import read_log, replay_in_process, reproduce_report
from thmb_host.report import write_report
from thmb_host.runner import monitor_config, run_scenario
from thmb_host.scenario import load_scenario
from thmb_host.transport import MonitorInput


@pytest.fixture(scope="module")
def paper_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("paper")
    s = load_scenario("paper-encoder-fault")
    mon = InProcessCanMonitor(monitor_config(s), channel="thmb-rec-paper").start()
    tp = CanTransport("thmb-rec-paper", interface="virtual", spawn=False, log=str(d / "can.log"))
    try:
        res = run_scenario(s, transport=tp, plots=False)
    finally:
        mon.stop()
    write_report(res.report, d / "report.json")
    return d


def test_cli_replays_in_process_and_reproduces_the_report(paper_log, capsys):
    rc = main(["replay", "--in-process", str(paper_log / "can.log"), "--out", str(paper_log / "replay")])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "replay in-process (thmb_rx/thmb_step/thmb_tx, no bus)" in out
    assert "2000 of 2000 recorded cycles answered, 1 EMCY" in out
    assert "answers: identical to the recording" in out and "report: reproduced" in out
    assert "timed-out cycles: 0 replayed, 0 in the recording" in out
    assert "checked 11296 of 12000 sensor samples" in out
    rep = json.loads((paper_log / "replay" / "report.json").read_text())
    assert rep["faults"][0]["detected_cycle"] == 1301
    # the replay's own log holds both directions again: replaying it reproduces the same answers
    rr = replay_in_process(paper_log / "replay" / "replay.log", rep["monitor_config"])
    assert rr.ok and len(rr.link.answers) == 2000


def test_a_changed_monitor_does_not_reproduce(paper_log):
    """The check has teeth: a narrower FIXED band gives other answers, which are reported."""
    cfg = json.loads((paper_log / "report.json").read_text())["monitor_config"]
    rr = replay_in_process(paper_log / "can.log", dict(cfg, mode=2))
    assert not rr.ok and rr.mismatches


def test_timed_out_and_bad_cycles_replay_exactly(tmp_path):
    """A log with a lost Tacho frame (the cycle closed by the wait bound), a bad CRC, junk of another node and an
    extended frame (both dropped by the monitor's kernel filter): replayed in-process, every answer and every
    receive counter equals the recording's."""
    from thmb_host import firmware as fw

    cfg = fw.config_to_dict(fw.default_config())
    mon = InProcessCanMonitor(cfg, channel="thmb-rec-bad", wait_s=0.05).start()
    link = CanLink("thmb-rec-bad", 1, "virtual", log=str(tmp_path / "can.log"))
    try:
        z = np.zeros(3, np.float32)
        for k in range(12):
            inp = MonitorInput(k, z, z, z, z + 0.001 * k, z, np.ones(3, bool), np.ones(3, bool))
            if k == 4:
                link.send_cycle(inp, skip=("Tacho",))                   # closed by the wait bound
            elif k == 7:
                sync, des, enc, tach = link.fs.harness_frames(inp)
                link.send(*sync)
                link.send(0x205, bytes(48))                             # another node's id: filtered
                link.send_raw(can.Message(arbitration_id=0x101, data=bytes(8), is_extended_id=True))  # filtered
                bad = bytearray(enc[1])
                bad[9] ^= 0x40
                link.send(enc[0], bytes(bad))                           # bad CRC: counted
                link.send(*des)
                link.send(*enc)
                link.send(*tach)
            else:
                link.send_cycle(inp)
            assert link.wait_answer(k, 2.0) is not None
        link.collect(0.1)
    finally:
        link.close()
        mon.stop()
    rec = read_log(tmp_path / "can.log")
    assert rec.answers[4].status["TimedOut"] == 1 and rec.answers[5].status["TimedOut"] == 0
    assert F.FrameSet.counters(rec.answers[7].status)["crc"] == 1
    rr = replay_in_process(tmp_path / "can.log", cfg)
    assert rr.ok, rr.mismatches[:5]
    assert rr.monitor_summary["timed_out"] == 1 and rr.monitor_summary["filtered"] == 2
    # against the recording's report: no report here; the answers equal, counters included (Status Rej*)
    assert all(rr.link.answers[k].status == {**rec.answers[k].status, "Crc": rr.link.answers[k].status["Crc"],
                                             "AliveCounter": rr.link.answers[k].status["AliveCounter"],
                                             "CostLastNs": rr.link.answers[k].status["CostLastNs"],
                                             "CostWorstNs": rr.link.answers[k].status["CostWorstNs"]}
               for k in range(12))


def test_reproduce_report_from_in_process_replay(paper_log):
    ref = json.loads((paper_log / "report.json").read_text())
    rr = replay_in_process(paper_log / "can.log", ref["monitor_config"])
    rep, diffs, inp = reproduce_report(rr, ref)
    assert diffs == [] and inp == []

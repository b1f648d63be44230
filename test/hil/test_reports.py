"""Host-side checks after the bus runs (tools/hil.sh runs them natively, after the guest; marker `post`):
the report rebuilt from the answers that crossed vcan equals the in-process report of the same seed.

``reproduce_report`` simulates the scenario stored in the reference report again (natively: the Pinocchio plant
is cheap here) with a transport that checks every monitor input against the input frames in the candump log and
returns the monitor's answer from the log; the resulting report is compared with the in-process one (wall-clock
fields and the transport name excluded)."""
from __future__ import annotations

import json

import pytest

from thmb_host.replay import read_log, replay_in_process, reproduce_report
from thmb_host.report import write_report

pytestmark = pytest.mark.post


class _Logged:
    """A ReplayResult-like view of a recorded log: its answers are what the monitor sent in that run."""

    def __init__(self, path):
        self.recording = read_log(path)

        class _L:
            pass
        self.link = _L()
        self.link.answers = self.recording.answers


@pytest.mark.parametrize("log", ["paper/can.log", "paper-replay/replay.log"])
def test_report_from_the_bus_equals_in_process(hil_out, log):
    path = hil_out / log
    if not path.exists():
        pytest.fail(f"{path} missing: the bus tests did not run")
    ref = json.loads((hil_out / "ref" / "paper-encoder-fault" / "report.json").read_text())
    rep, diffs, inp = reproduce_report(_Logged(path), ref)
    write_report(rep, path.parent / "report.json")
    assert inp == [], inp[:5]
    assert diffs == [], diffs[:10]
    f = rep["faults"][0]
    assert (f["detected_cycle"], f["latency_cycles"], f["isolated_sensor"]) == (1301, 0, "encoder")
    assert rep["tool"]["transport"] == "can" and rep["summary"]["false_alarm_count"] == 0


def test_in_process_replay_of_the_bus_log_reproduces_it(hil_out):
    """`replay --in-process`: the log recorded over the guest's vcan0, through the C receive/step/transmit path in
    this process (no kernel CAN here): every answer and the report reproduced."""
    path = hil_out / "paper" / "can.log"
    if not path.exists():
        pytest.fail(f"{path} missing: the bus tests did not run")
    ref = json.loads((hil_out / "ref" / "paper-encoder-fault" / "report.json").read_text())
    rr = replay_in_process(path, ref["monitor_config"], out_log=str(hil_out / "paper" / "replay-in-process.log"))
    assert rr.ok, (rr.waits_timed_out[:5], rr.mismatches[:10])
    assert len(rr.link.answers) == 2000 and len(rr.link.emcys) == 1
    rep, diffs, inp = reproduce_report(rr, ref)
    assert inp == [] and diffs == [], (inp[:5], diffs[:10])

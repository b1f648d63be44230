"""Another arm's whole CAN path on the host, without a kernel bus: the ur5 (6 joints; robots/ur5/can/thmb.dbc with
Desired and Desired2, six Telemetry frames, those of joints 4..6 at function code + 0x40) through its own C receive,
step and transmit path (libthmb.so built for ur5, InProcessCanMonitor on a python-can virtual bus) in closed loop
with the Pinocchio plant:

* the report over the bus equals the in-process report (wall-clock fields aside), the fault is flagged and isolated
  where the in-process run flags it, the EMCYs name joint 5's tachometer;
* the recorded log replays in-process (thmb-harness replay --in-process) to the same answers and the same report,
  the robot taken from the report;
* a node above 63 is refused for a 6-joint robot (its Telemetry of joints 4..6 would leave their function codes).

The same runs over vcan with thmb-monitor built for ur5 are test/hil/test_robots.py (make hil)."""
from __future__ import annotations

import pytest
from test_frames import _strip  # the report without its wall-clock figures, transport name and diagnostics

from thmb_host import frames as F
from thmb_host.can_transport import CanPath, CanTransport, InProcessCanMonitor, TransportError
from thmb_host.cli import main
from thmb_host.report import write_report
from thmb_host.runner import monitor_config, run_scenario
from thmb_host.scenario import load_scenario

def test_ur5_tacho_fault_over_virtual_bus_and_replay(tmp_path, capsys):
    s = load_scenario("ur5-tacho-fault")
    assert s.robot == "ur5"
    ref = run_scenario(s, plots=False)
    mon = InProcessCanMonitor(monitor_config(s), channel="thmb-ur5", robot="ur5").start()
    tp = CanTransport("thmb-ur5", interface="virtual", spawn=False, log=str(tmp_path / "can.log"), robot="ur5")
    try:
        res = run_scenario(s, transport=tp, plots=False)
    finally:
        mon.stop()
    fs = tp.link.fs
    assert fs.nj == 6 and list(fs.desired_frames) == ["Desired", "Desired2"]
    assert fs.id["TelemetryJ4"] == 0x2C1 and fs.id["Desired2"] == 0x501
    assert _strip(res.report) == _strip(ref.report)
    f = res.report["faults"][0]
    assert (f["joint"], f["sensor"], f["isolated_sensor"]) == (5, "tacho", "tacho")
    assert tp.link.answers[f["isolated_cycle"]].status["Isolation5"] == 3
    codes = [(e["Joint"], e["ErrorCode"]) for e in tp.link.emcys]
    assert codes and codes[-1] == (5, 0x7310) and all(j == 5 for j, _ in codes), codes
    assert tp.link.e2e_errors == {} and tp.link.orphan_telemetry == 0
    assert all(tp.link.answers[k].complete() for k in range(len(ref.sim.in_raw[:ref.sim.n])))
    write_report(res.report, tmp_path / "report.json")
    capsys.readouterr()
    rc = main(["replay", "--in-process", str(tmp_path / "can.log")])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "answers: identical to the recording" in out and "report: reproduced" in out


def test_node_range_of_a_six_joint_robot():
    cfg = monitor_config(load_scenario("ur5-fault-free"))
    CanPath(cfg, node=63, robot="ur5")
    with pytest.raises(TransportError, match="init failed"):
        CanPath(cfg, node=64, robot="ur5")
    with pytest.raises(ValueError, match="1..63"):
        F.FrameSet(64, robot="ur5")

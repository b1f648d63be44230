"""No command reports success over samples it did not check or cycles that timed out.

The issue's example: a sine with omega = 100 rad/s and amplitude 3 rad exceeds the monitor's limits, so every
step is refused (THMB_ERR_DESIRED) and nothing is checked: `run` must say so and fail, and the report must not
claim that anything "holds". Over CAN (python-can virtual bus, the C receive/step/transmit path in a thread),
`hil-run` counts the cycles the monitor closed before their frames were in and fails past --max-timed-out."""
from __future__ import annotations

import json
import socket

import pytest

from thmb_host.can_transport import LOCKSTEP_WAIT_US, CanTransport, InProcessCanMonitor
from thmb_host.cli import main
from thmb_host.report import MIN_CHECKED, coverage_verdict
from thmb_host.runner import monitor_config, run_scenario
from thmb_host.scenario import load_scenario

TOO_FAST = """name = "too-fast"
duration_s = 0.5
[trajectory]
kind = "sine"
omega = 100.0
amplitude = 3.0
"""
SHORT = """name = "short"
duration_s = 0.2
[trajectory]
kind = "sine"
"""


def test_run_of_a_motion_beyond_the_limits_fails_and_says_why(tmp_path, capsys):
    sc = tmp_path / "too-fast.toml"
    sc.write_text(TOO_FAST)
    rc = main(["run", str(sc), "--out", str(tmp_path / "o"), "--no-plots"])
    cap = capsys.readouterr()
    assert rc == 1
    assert "checked 0 of 3000 sensor samples" in cap.out and "no sample checked" in cap.out
    assert "3000 step refused (500 of 500 steps refused)" in cap.err
    assert "checked nothing of its samples" in cap.err and "--min-checked 0.9" in cap.err
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    s = rep["summary"]
    assert s["step_status"] == {"THMB_ERR_DESIRED": 500}
    mon = s["monitoring"]
    assert mon["checked"] == 0 and mon["checked_share"] == 0.0 and mon["unchecked"]["step_refused"] == 3000
    # nothing checked, so nothing "holds" and there is no ratio or rate
    assert s["jerk_bound_holds"] is None and s["jerk_bound_samples"] == 0
    assert s["false_alarm_rate"] is None
    assert all(v is None for vals in s["max_ratio_fault_free"].values() for v in vals)
    assert all(v is None for v in s["jerk_ratio_max"])
    # --min-checked 0 lets it pass (the warning stays)
    assert main(["run", str(sc), "--out", str(tmp_path / "o2"), "--no-plots", "--min-checked", "0"]) == 0
    assert "step refused" in capsys.readouterr().err


def test_a_normal_run_reports_its_checked_samples(capsys, tmp_path):
    rc = main(["run", "paper-encoder-fault", "--out", str(tmp_path), "--no-plots"])
    cap = capsys.readouterr()
    assert rc == 0 and "warning" not in cap.err
    mon = json.loads((tmp_path / "report.json").read_text())["summary"]["monitoring"]
    n = 2000 * 3 * 2
    assert mon["samples"] == n and mon["unchecked"]["startup"] == 6          # cycle 0: no prediction yet
    assert mon["unchecked"]["isolated"] == 2000 - 1302                       # encoder 1 isolated at 1301
    assert mon["checked"] == n - 6 - 698 and mon["checked_share"] == 1.0 and mon["unchecked_unexpected"] == 0
    assert f"checked {mon['checked']} of {n} sensor samples (100.0 % of those not isolated), 698 isolated" in cap.out
    assert "cpp plant" in cap.out or "python plant" in cap.out


TWO_DRIFTS_UR5 = """name = "ur5-two-drifts"
robot = "ur5"
duration_s = 2.5
[trajectory]
kind = "sine"
[controller]
substitution = true
[[faults]]
joint = 3
sensor = "encoder"
kind = "drift"
size = 0.05
onset_s = 1.0
[[faults]]
joint = 6
sensor = "encoder"
kind = "drift"
size = 0.05
onset_s = 1.0
"""


def test_model_fallbacks_are_shown(tmp_path, capsys):
    """Two encoders of ur5 drifting at once (joints 3 and 6, a double fault, docs/robots.md section 7; 6 of 2,500
    steps are model fallbacks): both are detected, nothing else is flagged, and the steps whose bounds fell back to
    qdd_max are counted in the report and named in a warning, not passed over in silence."""
    sc = tmp_path / "two.toml"
    sc.write_text(TWO_DRIFTS_UR5)
    rc = main(["run", str(sc), "--out", str(tmp_path / "o"), "--no-plots"])
    cap = capsys.readouterr()
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    n = rep["diag"]["model_fallbacks"]
    assert rc == 0 and n > 0
    assert f"run: {n} of 2500 steps were model fallbacks" in cap.err
    assert not rep["false_alarms"] and not rep["false_detections"]
    assert all(f["detected_cycle"] is not None for f in rep["faults"])


def test_fallback_warnings():
    from thmb_host.subcommands._common import fallback_warnings

    assert fallback_warnings({"model_fallbacks": 0, "steps": 10}) == []
    assert "3 of 10 steps were model fallbacks" in fallback_warnings({"model_fallbacks": 3, "steps": 10}, "run")[0]


def test_coverage_verdict_thresholds():
    mon = {"samples": 100, "checked": 85, "checked_share": 0.85, "steps": 10, "steps_refused": 0,
           "unchecked": {"isolated": 0, "startup": 0, "step_refused": 0, "invalid": 15, "nonfinite": 0, "range": 0,
                         "no_prediction": 0}, "unchecked_unexpected": 15}
    info, warn, fail = coverage_verdict(mon, MIN_CHECKED)
    assert "15 invalid" in warn[0] and "85.0 %" in fail[0]
    assert coverage_verdict(mon, 0.8)[2] == []


def test_lockstep_wait_bound_defaults():
    assert CanTransport("x", interface="virtual", spawn=False).wait_us == LOCKSTEP_WAIT_US
    tp = CanTransport("x", interface="virtual", spawn=False, mode="paced")
    assert tp.wait_us is None and tp.timeout_s == 5.0      # paced: the monitor keeps its real-time bound


def _hil(tmp_path, capsys, wait_s, *extra):
    sc = tmp_path / "short.toml"
    sc.write_text(SHORT)
    ch = f"thmb-hil-{wait_s:g}-{len(extra)}"
    mon = InProcessCanMonitor(monitor_config(load_scenario(str(sc))), channel=ch, wait_s=wait_s).start()
    try:
        rc = main(["hil-run", str(sc), "--out", str(tmp_path / "h"), "--interface", "virtual", "--can", ch,
                   "--no-spawn", *extra])
    finally:
        mon.stop()
    return rc, capsys.readouterr(), json.loads((tmp_path / "h" / "timing.json").read_text())["timing"]


def test_hil_run_lockstep_over_a_virtual_bus(tmp_path, capsys):
    rc, cap, t = _hil(tmp_path, capsys, 0.5)
    assert rc == 0, cap.err
    assert "timed-out cycles: 0 of 200" in cap.out and "checked 1194 of 1200 sensor samples" in cap.out
    assert t["timed_out"] == 0 and t["response"]["n"] == 200 and t["response"]["min_us"] > 0


def test_hil_run_fails_over_timed_out_cycles(tmp_path, capsys):
    """A monitor whose wait bound closes the cycle at once: every cycle times out, none counts as complete."""
    rc, cap, t = _hil(tmp_path, capsys, 0.0)
    assert rc == 1
    assert t["timed_out"] > 0 and t["response"]["n"] == t["complete"] == 200 - t["timed_out"]
    assert f"timed-out cycles: {t['timed_out']} of 200" in cap.out
    assert "more than --max-timed-out 0" in cap.err
    assert t["response"]["n"] == 0 or t["response"]["min_us"] > 0           # never a negative response time


def _no_socketcan() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (OSError, AttributeError):
        return True
    return False


@pytest.mark.skipif(not _no_socketcan(), reason="this kernel has SocketCAN: the message is for machines without")
def test_without_socketcan_the_commands_say_what_is_missing(tmp_path, capsys):
    log = tmp_path / "can.log"
    log.write_text("(1.0) vcan0 080#0000000000000000 T\n")
    (tmp_path / "report.json").write_text("{}")
    for argv in (["replay", str(log), "--config", "/dev/null"], ["hil-run", "paper-fault-free", "--out", str(tmp_path)]):
        rc = main(argv)
        err = capsys.readouterr().err
        assert rc == 1, err
        assert "this kernel has no SocketCAN" in err and "tools/vng_run.sh" in err and "--in-process" in err
        assert "Traceback" not in err and err.count("\n") == 1

"""Another arm over vcan: the ur5 (6 joints, docs/robots.md) with its own thmb-monitor (make ROBOT=ur5 thmb-monitor)
and its own frames (robots/ur5/can/thmb.dbc: Desired and Desired2, Encoder and Tacho of 32 bytes, six Telemetry
frames, the Telemetry of joints 4..6 at function code + 0x40).

For each scenario of ROBOT_SCENARIOS, every cycle's monitor input of the in-process reference run (test/hil/prepare.py,
the robot's C library, same seed) goes over the bus through CanTransport(robot=...), and

* every Status + Telemetry answer equals the in-process thmb_output_t bit for bit, every step status too;
* the fault is flagged in the Status of the cycle the reference flags it in, isolated to the same sensor, and the
  EMCYs name that joint only, the last one that sensor;
* no frame is rejected, no cycle times out (lock-step defaults), the harness sees no E2E error and no orphan
  Telemetry frame; the detection latency in cycles is asserted, in microseconds reported;
* the encoder-fault run's candump log, replayed against a fresh thmb-monitor of the robot, reproduces every answer.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from thmb_host.can_transport import CanTransport, default_monitor_path
from thmb_host.replay import replay

from .conftest import SAN_MARKERS, monitor_env, reference
from .test_paper import drive, first_difference

pytestmark = pytest.mark.usefixtures("vcan")

#: (scenario, robot, joint (1-based), sensor) of the fault each injects (robots/<robot>/... scenarios)
ROBOT_SCENARIOS = (("ur5-encoder-fault", "ur5", 1, "encoder"), ("ur5-tacho-fault", "ur5", 5, "tacho"))
ISO = {"encoder": 2, "tacho": 3}
EMCY = {"encoder": 0x7320, "tacho": 0x7310}


@pytest.mark.parametrize("name,robot,joint,sensor", ROBOT_SCENARIOS, ids=[s[0] for s in ROBOT_SCENARIOS])
def test_robot_over_vcan(name, robot, joint, sensor, vcan, hil_out):
    exe = default_monitor_path(robot)
    if not exe.exists():
        pytest.fail(f"{exe} missing: make ROBOT={robot} thmb-monitor")
    ref = reference(name, hil_out)
    out = hil_out / name
    out.mkdir(parents=True, exist_ok=True)
    tp = CanTransport(vcan, robot=robot, monitor_exe=exe, monitor_env=monitor_env(), log=[str(out / "can.log")],
                      workdir=out / "monitor")
    inputs = ref["inputs"]
    outs, status = drive(tp, ref)
    assert tp.link.fs.nj == 6 and "Desired2" in tp.link.fs.desired_frames
    assert tp.monitor_returncode == 0
    err = (out / "monitor" / "monitor.stderr").read_text()
    assert not any(m in err for m in SAN_MARKERS), err[-3000:]
    assert np.array_equal(status, ref["status"])
    diff = first_difference(outs, ref["outputs"])
    assert diff is None, f"cycle {diff}: bus {outs[diff]} != in-process {ref['outputs'][diff]}"
    ms = tp.monitor_summary
    n = len(inputs)
    assert ms["cycles"] == n and ms["step_ok"] == n
    assert all(ms[r] == 0 for r in ("unknown_id", "length", "crc", "repeated", "sequence", "nonfinite", "range",
                                    "late", "early", "duplicate", "missing", "timed_out", "kernel_drops"))
    assert tp.link.e2e_errors == {} and tp.link.orphan_telemetry == 0
    t = tp.timing()
    assert t["timed_out"] == 0 and t["complete"] == n
    # the fault: flagged where the reference flags it, isolated to the right joint and sensor, its EMCYs
    f = ref["report"]["faults"][0]
    assert (f["joint"], f["sensor"], f["isolated_sensor"]) == (joint, sensor, sensor)
    onset = int(f["onset_cycle"])
    lat = tp.detection_latency(onset, joint, sensor)
    assert lat["detected_cycle"] == f["detected_cycle"]
    assert tp.link.answers[f["isolated_cycle"]].status[f"Isolation{joint}"] == ISO[sensor]
    codes = [(e["Joint"], e["ErrorCode"]) for e in tp.link.emcys]
    assert codes and codes[-1] == (joint, EMCY[sensor]) and all(j == joint for j, _ in codes), codes
    (out / "timing.json").write_text(json.dumps({"lockstep": t, "detection": lat}, indent=2) + "\n")
    if sensor == "encoder":
        d = hil_out / f"{name}-replay"
        rr = replay(out / "can.log", ref["config"], channel=vcan, monitor_exe=exe, workdir=d,
                    out_log=str(d / "replay.log"), env=monitor_env(), robot=robot)
        assert rr.waits_timed_out == [] and rr.mismatches == [], rr.mismatches[:10]
        assert len(rr.link.answers) == n
        print(f"\n{name} replay: {rr.frames_sent} frames in {rr.wall_s:.1f} s, every answer reproduced")
    r = t["response"]
    print(f"\n{name} over vcan ({robot}, 6 joints): {n} cycles bit for bit; joint {joint} {sensor} flagged at cycle "
          f"{lat['detected_cycle']} (onset {onset}, +{lat['latency_cycles']} cycles), Status +{lat['status_us']:.0f} us, "
          f"EMCY 0x{lat['emcy_code']:04X} +{lat['emcy_us']:.0f} us; response p50 {r['p50_us']:.0f} us, "
          f"p99 {r['p99_us']:.0f} us ({r['n']} cycles)")

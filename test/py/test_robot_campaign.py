"""The campaign on every six-joint arm (issue 12's closed-loop proof), in BOX mode with the robot's C monitor:

* fault-free: the box's corners (all low, all high, and two alternating patterns of the NP parameters) and 20
  seeded interior draws, on two trajectories (the paper's sine family and minimum jerk, scaled to the robot's
  limits), 2.5 s each: 0 false alarms, every run checks what it must;
* faults: every fault kind of the campaign (stuck, zero, bias, gain, drift, noise, intermittent) on both sensors of
  joints 1 and 6 at 0.55 s, substitution on, both trajectories: every fault detected, none isolated to the wrong
  sensor, and every kind but the drifts isolated to the right one. A slow drift can stay undecided (PENDING, the
  hypotheses of docs/method.md §17) to the end of the run, as on the PUMA-3 (docs/scenarios.md); how many is printed.
"""
from __future__ import annotations

import pytest

from thmb_host import campaign as cp
from thmb_host.arm import arm

SIX = ("ur5", "puma560-6")


@pytest.mark.parametrize("robot", SIX)
def test_six_joint_campaign(robot):
    n = arm(robot).np
    corners = (0, 2**n - 1, int("01" * (n // 2) + "0" * (n % 2), 2), int("10" * (n // 2) + "1" * (n % 2), 2))
    c = cp.Campaign(robot=robot, duration_s=2.5, trajectories=("paper", "minjerk"), gains=((400.0, 40.0),),
                    vertices=corners, random_draws=20, fault_joints=(1, 6), fault_times=(0.55,), modes=("box",),
                    mdd=False, seed=1, jobs=2)
    res = c.run(progress=False, keep_results=True)
    assert not res["summary"]["errors"]
    b = res["summary"]["per_mode"]["box"]
    assert b["fault_free_runs"] == 2 * (4 + 20) and b["false_alarm_count_fault_free"] == 0
    assert b["fault_free_runs_failed"] == 0 and b["false_detections"] == 0 and b["diverged_runs"] == 0
    faults = [f for r in res["results"] if r["group"] == "fault" for f in r["modes"]["box"]["faults"]]
    assert len(faults) == b["faults"] == 2 * 7 * 2 * 2
    assert all(f["detected_cycle"] is not None for f in faults)
    wrong = [f for f in faults if f["isolated_sensor"] not in (f["sensor"], "pending")]
    assert wrong == []
    undecided = [f for f in faults if not f["isolation_correct"]]
    assert all(f["kind"] == "drift" and f["isolated_sensor"] == "pending" for f in undecided), undecided
    print(f"\n{robot}: {b['fault_free_runs']} fault-free runs, 0 false alarms; {len(faults)} faults detected "
          f"(latency max {b['latency_max']} cycles), {b['isolated_correctly']} isolated to the right sensor, "
          f"{len(undecided)} drifts still PENDING at 2.5 s, 0 wrong")

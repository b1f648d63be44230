"""In-process cycle-gap campaign (issue 13, proof 1; thmb_host.gaps, docs/method.md "Cycle gaps").

After each isolation kind (encoder bias, tachometer bias on each joint) and on healthy joints (the other joints,
and fault-free runs), the monitor misses 1, 2, 5 and 20 consecutive cycles at random times, each size twice per run;
three trajectories, both gain sets, two box vertices and a random parameter draw: 126 runs, 1008 gaps.
THMB_LONG=1 (make check-long): four vertices and four random draws, each size three times per run, 2.4 s runs.

Asserted: 0 false alarms (no exceedance and no isolation event but the fault's own); every sensor that is not
isolated is checked again at the first sample after each gap (stated: 0 cycles); the validated state's true error
is inside its stated uncertainty at every cycle the monitor saw; no gap drops the state (all <= gap_max); every
fault is isolated. The figures are printed and written to out/proofs/gap_campaign.json.

The six-joint arms (issue 12) run the same checks on a smaller grid here (their sine trajectory, both gain sets, the
all-minus and all-plus vertices and a random draw, both faults on every joint: 78 runs each); the full grid of the
PUMA-3's (234 runs) is `python -m thmb_host.gaps --robot <name>`, and check-long runs it.
"""
import json
import os
import sys
import time
from pathlib import Path

import pytest

from thmb_host import _clib, gaps

LONG = bool(os.environ.get("THMB_LONG"))
OUT = Path(os.environ.get("THMB_OUT", Path(__file__).resolve().parents[2] / "out")) / "proofs"
CHECKED_AGAIN_MAX = 0   # cycles after a gap until every healthy sensor is checked again (stated in docs/method.md)


def test_gap_campaign():
    if LONG:
        jobs = gaps.long_grid()
    else:
        jobs = gaps.grid(n_random=1, vertices=(0, 511))
    t0 = time.perf_counter()
    res = gaps.run_campaign(jobs)
    s = gaps.summarize(res)
    wall = time.perf_counter() - t0
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / ("gap_campaign_long.json" if LONG else "gap_campaign.json")).write_text(
        json.dumps({"summary": s, "runs": res}, indent=1) + "\n")
    sys.__stdout__.write("\n" + gaps.describe(s, "puma560", wall) + "\n")
    assert s["runs"] == len(jobs) and s["gaps"] == len(jobs) * gaps.GAP_SIZES.__len__() * jobs[0].per_size
    assert s["diverged"] == 0 and s["status_not_ok"] == 0
    assert s["false_alarms"] == 0, [r["false_alarm_first"] for r in res if r["false_alarms"]][:5]
    assert s["state_violations"] == 0, [r["state_violation_first"] for r in res if r["state_violations"]][:5]
    assert s["checked_again_max"] <= CHECKED_AGAIN_MAX
    assert s["lost"] == 0
    assert not s["not_isolated"]
    assert s["qdd_true_max"] < 200.0      # assumption A9 held in every run (cfg.qdd_max default)


@pytest.mark.parametrize("robot", ["ur5", "puma560-6"])
def test_gap_campaign_on_a_six_joint_arm(robot):
    try:
        _clib.binding(robot).L
    except _clib.BindingError as e:
        pytest.skip(f"no C monitor library for {robot} yet: {e}")
    jobs = gaps.grid(robot=robot, **({} if LONG else {"trajectories": ("paper",)}))
    t0 = time.perf_counter()
    res = gaps.run_campaign(jobs)
    s = gaps.summarize(res)
    sys.__stdout__.write("\n" + gaps.describe(s, robot, time.perf_counter() - t0) + "\n")
    assert gaps.problems(s, jobs) == [], [r["false_alarm_first"] or r["state_violation_first"] for r in res
                                          if r["false_alarms"] or r["state_violations"]][:5]
    assert s["runs"] == len(jobs) == 3 * 2 * (1 + 2 * 6) * (3 if LONG else 1)

"""Drift campaign: slow encoder and tachometer drifts, detected and isolated (or escalated), per sensor and joint
(issue 13, docs/method.md section 17, docs/scenarios.md "Drifts").

For each sensor and joint:

1. the **minimum detectable rate** (MDR): the smallest drift rate that the monitor flags (PENDING or an isolation)
   within ``detect_s`` of the onset, at every onset time, with no false alarm before it (geometric bisection on the
   rate, detection assumed monotone in it);
2. runs at ``RATES`` x MDR at every onset time, ``horizon_s`` long: the first decision (isolation or ESCALATED) and
   its time, the isolation and its time (also after an escalation), a wrong isolation (the other sensor, or BOTH).

Paper sine, Kp 400, Kd 40, substitution on, random parameter draw 0 (the campaign's defaults). The runs of one call
are deterministic. ``python -m thmb_host.drift --table`` prints the table of docs/scenarios.md; ``--robot <name>``
runs the campaign on another robot (every joint, its default scenario: trajectory, gains, box), whose table is in
docs/robots.md. The ambiguity region (REGIONS) is the PUMA-3's ATTRIBUTION_RAD and, measured by this campaign, that of
ur5 and puma560-6; on a robot without one the check holds every run to what holds anywhere (no false alarm, no wrong
isolation, no other joint flagged, detected, and decided, isolated or ESCALATED, within pending_max of the
detection) and leaves out the region's two claims.
"""
from __future__ import annotations

import argparse
import json
import math
import multiprocessing as mp
import os
import sys
import time

import numpy as np

from .runner import simulate
from .report import Trace
from .scenario import DEFAULT_ROBOT, parse_scenario

RATES = (1.0, 2.0, 5.0, 10.0)
ONSETS = (0.3, 0.55)
UNIT = {"encoder": "rad/s", "tacho": "rad/s^2"}
BRACKET = {"encoder": (1e-4, 2e-2), "tacho": (1e-4, 0.2)}
#: The documented ambiguity region (docs/method.md section 17): the two single-fault hypotheses put the arm at poses
#: that differ by the discrepancy d(t) (an encoder drift r: r t; a tachometer drift s: s t^2 / 2); the dynamics tell
#: them apart once gravity and inertia at the two poses differ by more than the forcing bound, at about this d on
#: joints 2 and 3 (rad, the largest measured at an isolation, rounded up); joint 1's angle enters neither M nor N:
#: never. Inside the region the documented safe choice is ESCALATED (a stop request) within pending_max.
ATTRIBUTION_RAD = {1: math.inf, 2: 0.021, 3: 0.032}
#: The ambiguity region per robot: the PUMA-3's (derived and measured, above), and for the six-joint arms the largest
#: pose discrepancy at an isolation in their campaign (`--robot <name> --table`, docs/robots.md section 8), rounded up;
#: a joint that no drift of the campaign isolated (up to 10 x its minimum detectable rate for 12 s) stays ambiguous
#: (inf): ESCALATED is its documented decision.
REGIONS = {DEFAULT_ROBOT: ATTRIBUTION_RAD,
           "ur5": {1: math.inf, 2: 0.17, 3: 0.24, 4: math.inf, 5: math.inf, 6: math.inf},
           "puma560-6": {1: math.inf, 2: 0.06, 3: 0.04, 4: math.inf, 5: math.inf, 6: math.inf}}


def discrepancy(sensor: str, rate: float, t: float) -> float:
    """Pose difference of the two hypotheses t seconds after the onset of a drift of this rate [rad]."""
    return rate * t if sensor == "encoder" else 0.5 * rate * t * t


def _scenario(joint: int, sensor: str, rate: float, onset_s: float, duration_s: float, robot: str | None = None):
    d = {"duration_s": duration_s, "controller": {"substitution": True},
         "faults": [{"joint": joint, "sensor": sensor, "kind": "drift", "size": rate, "onset_s": onset_s}]}
    return parse_scenario(d, name=f"drift-j{joint}-{sensor}-{rate:.3g}-t{onset_s:g}", robot=robot)


def outcome(args) -> dict:
    """One drift run: joint, sensor, rate, onset_s, duration_s[, robot] -> what the monitor did and when."""
    joint, sensor, rate, onset_s, duration_s = args[:5]
    robot = args[5] if len(args) > 5 else None
    s = _scenario(joint, sensor, rate, onset_s, duration_s, robot)
    sim = simulate(s)
    tr = Trace.from_sim(sim, sim.primary)
    dt = s.dt_s
    j = joint - 1
    k0 = int(math.floor(onset_s / dt + 1e-9)) + 1
    iso = tr.isolation.astype(int)
    right = 2 if sensor == "encoder" else 3
    wrong = 3 if sensor == "encoder" else 2
    res = {"robot": s.robot, "joint": joint, "sensor": sensor, "rate": rate, "onset_s": onset_s,
           "duration_s": duration_s,
           "cycles": int(tr.n), "false_alarm": bool(np.any(tr.enc_tests[:k0] != 0) or np.any(tr.tach_tests[:k0] != 0)
                                                    or np.any(iso[:k0] != 0)),
           "detected_s": None, "decided_s": None, "decision": None, "isolated_s": None, "escalated_s": None,
           "wrong": False, "other_joints": bool(np.any(np.delete(iso, j, axis=1)[k0:] != 0)), "final": int(iso[-1, j])}
    tail = iso[k0:, j]
    det = np.nonzero(tail != 0)[0]
    if len(det):
        res["detected_s"] = round(float(det[0]) * dt, 6)
    for state, key in ((right, "isolated_s"), (5, "escalated_s")):
        hit = np.nonzero(tail == state)[0]
        if len(hit):
            res[key] = round(float(hit[0]) * dt, 6)
    res["wrong"] = bool(np.any((tail == wrong) | (tail == 4)))
    res["discrepancy_at_isolation"] = (None if res["isolated_s"] is None
                                       else discrepancy(sensor, rate, res["isolated_s"]))
    res["discrepancy_at_end"] = discrepancy(sensor, rate, duration_s - onset_s)
    dec = np.nonzero(tail >= 2)[0]
    if len(dec):
        res["decided_s"] = round(float(dec[0]) * dt, 6)
        res["decision"] = {2: "encoder", 3: "tacho", 4: "both", 5: "escalated"}[int(tail[dec[0]])]
    return res


def _pool_map(fn, items, processes=None):
    n = processes or min(len(items), os.cpu_count() or 1)
    if n <= 1:
        return [fn(x) for x in items]
    with mp.get_context("fork").Pool(n) as pool:
        return pool.map(fn, items, chunksize=1)


def mdr(joint: int, sensor: str, onsets=ONSETS, detect_s: float = 3.0, steps: int = 7, processes=None,
        robot: str | None = None) -> dict:
    """Minimum detectable rate by geometric bisection (every onset in one parallel batch per step)."""
    lo, hi = BRACKET[sensor]
    runs = 0

    def detected(rate):
        nonlocal runs
        out = _pool_map(outcome, [(joint, sensor, rate, t, t + detect_s, robot) for t in onsets], processes)
        runs += len(out)
        return all(o["detected_s"] is not None and not o["false_alarm"] for o in out)

    if not detected(hi):
        return {"joint": joint, "sensor": sensor, "mdr": None, "bracket": [lo, hi], "runs": runs}
    if detected(lo):
        return {"joint": joint, "sensor": sensor, "mdr": lo, "bracket": [lo, lo], "runs": runs}
    for _ in range(steps):
        mid = math.sqrt(lo * hi)
        if detected(mid):
            hi = mid
        else:
            lo = mid
    return {"joint": joint, "sensor": sensor, "mdr": hi, "bracket": [lo, hi], "runs": runs}


def campaign(joints=None, sensors=("encoder", "tacho"), rates=RATES, onsets=ONSETS, horizon_s: float = 12.0,
             detect_s: float = 3.0, mdr_steps: int = 7, processes=None, mdrs: dict | None = None,
             robot: str | None = None) -> dict:
    """MDR per sensor and joint (or the given ``mdrs``: {(sensor, joint): rate}), then the runs at rates x MDR;
    joints: default every joint of the robot (the default robot's 1-3)."""
    t0 = time.perf_counter()
    base = parse_scenario({}, name="drift", robot=robot)
    if joints is None:
        joints = tuple(range(1, base.nj + 1))
    found = {}
    for sensor in sensors:
        for joint in joints:
            if mdrs is not None and (sensor, joint) in mdrs:
                found[(sensor, joint)] = {"joint": joint, "sensor": sensor, "mdr": mdrs[(sensor, joint)],
                                          "bracket": None, "runs": 0}
            else:
                found[(sensor, joint)] = mdr(joint, sensor, onsets, detect_s, mdr_steps, processes, robot)
    jobs = [(joint, sensor, f * found[(sensor, joint)]["mdr"], t, t + horizon_s, robot)
            for sensor in sensors for joint in joints if found[(sensor, joint)]["mdr"] for f in rates for t in onsets]
    runs = _pool_map(outcome, jobs, processes)
    return {"robot": base.robot,
            "mdr": [found[k] for k in sorted(found)], "runs": runs, "rates": list(rates), "onsets": list(onsets),
            "horizon_s": horizon_s, "detect_s": detect_s, "wall_s": time.perf_counter() - t0}


def in_region(r: dict) -> bool | None:
    """True when the run stays inside its robot's documented ambiguity region to its end (REGIONS); None on a robot
    that has none."""
    region = REGIONS.get(r.get("robot", DEFAULT_ROBOT))
    if region is None:
        return None
    return r["discrepancy_at_end"] < region[r["joint"]]


def check(result: dict, pending_max_s: float = 3.0) -> list[str]:
    """Problems of a campaign against its claims: no false alarm, no wrong isolation, no other joint flagged; every
    run detected and decided (isolated, or ESCALATED within pending_max of the detection); isolated to the right
    sensor when it leaves the ambiguity region before its end (where its robot has one: in_region())."""
    errs = []
    for r in result["runs"]:
        tag = f"j{r['joint']} {r['sensor']} {r['rate']:.3g} {UNIT[r['sensor']]} at {r['onset_s']} s"
        if r["false_alarm"]:
            errs.append(f"{tag}: false alarm before the onset")
        if r["wrong"]:
            errs.append(f"{tag}: wrong isolation")
        if r["other_joints"]:
            errs.append(f"{tag}: another joint flagged")
        if r["detected_s"] is None or r["decided_s"] is None:
            errs.append(f"{tag}: not detected/decided in {r['duration_s'] - r['onset_s']:.0f} s")
            continue
        if r["decided_s"] > r["detected_s"] + pending_max_s + 0.002:
            errs.append(f"{tag}: decided {r['decided_s'] - r['detected_s']:.2f} s after the detection")
        region = in_region(r)
        if region is None:
            if r["isolated_s"] is None and r["escalated_s"] is None:
                errs.append(f"{tag}: neither isolated nor escalated")
            continue
        if not region and r["isolated_s"] is None:
            errs.append(f"{tag}: left the ambiguity region (discrepancy {r['discrepancy_at_end']:.3g} rad) but not "
                        f"isolated (decision {r['decision']})")
        if region and r["isolated_s"] is None and r["escalated_s"] is None:
            errs.append(f"{tag}: neither isolated nor escalated")
    return errs


def table(result: dict) -> str:
    """docs/scenarios.md's drift table: per sensor and joint the MDR, and over the runs at MDR .. 10 x MDR and both
    onsets the time from the onset to the detection, to the escalation and to the isolation, and the hypotheses'
    pose discrepancy at the isolation."""
    lines = ["| sensor | joint | minimum detectable rate | detected after [s] | escalated after [s] | "
             "isolated after [s] (runs) | discrepancy at isolation [rad] | wrong |",
             "|---|---|---|---|---|---|---|---|"]

    def span(rs, key, fmt="{:.2f}"):
        v = [r[key] for r in rs if r[key] is not None]
        return (fmt.format(min(v)) + " .. " + fmt.format(max(v))) if v else "-"

    for m in result["mdr"]:
        rs = [r for r in result["runs"] if r["joint"] == m["joint"] and r["sensor"] == m["sensor"]]
        if not m["mdr"]:
            lines.append(f"| {m['sensor']} | {m['joint']} | > {BRACKET[m['sensor']][1]:g} {UNIT[m['sensor']]} "
                         "| | | | | |")
            continue
        iso = [r for r in rs if r["isolated_s"] is not None]
        rates = sorted({r["rate"] / m["mdr"] for r in iso})
        lines.append(f"| {m['sensor']} | {m['joint']} | {m['mdr']:.2g} {UNIT[m['sensor']]} | {span(rs, 'detected_s')} | "
                     f"{span(rs, 'escalated_s')} | {span(rs, 'isolated_s')} ({len(iso)} of {len(rs)}"
                     f"{': ' + ', '.join(f'{x:g}' for x in rates) + ' x MDR' if iso else ''}) | "
                     f"{span(rs, 'discrepancy_at_isolation', '{:.3f}')} | {sum(1 for r in rs if r['wrong'])} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m thmb_host.drift", description=__doc__.split("\n\n")[0])
    ap.add_argument("--horizon", type=float, default=12.0, help="run length after the onset [s] (default 12)")
    ap.add_argument("--detect", type=float, default=3.0, help="detection window of the MDR search [s] (default 3)")
    ap.add_argument("--steps", type=int, default=7, help="bisection steps of the MDR search (default 7)")
    ap.add_argument("--jobs", type=int, default=None, help="processes (default: all cores)")
    ap.add_argument("--out", default=None, help="write the result as JSON here")
    ap.add_argument("--table", action="store_true", help="print the markdown table of docs/scenarios.md")
    ap.add_argument("--robot", default=None, help="robot (robots/<name>/robot.toml; default puma560)")
    a = ap.parse_args(argv)
    res = campaign(horizon_s=a.horizon, detect_s=a.detect, mdr_steps=a.steps, processes=a.jobs, robot=a.robot)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(res, f, indent=1)
    errs = check(res)
    if a.table:
        print(table(res))
    n = len(res["runs"])
    print(f"drift campaign on {res['robot']}: {n} runs (rates {res['rates']} x MDR, onsets {res['onsets']} s, "
          f"{res['horizon_s']:g} s "
          f"after each), MDR search detect window {res['detect_s']:g} s; {res['wall_s']:.0f} s wall; "
          f"{len(errs)} problems", file=sys.stderr)
    for e in errs:
        print("  " + e, file=sys.stderr)
    return 1 if errs else 0


if __name__ == "__main__":
    sys.exit(main())

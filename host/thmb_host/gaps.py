"""Cycle-gap campaign: closed-loop runs in which the monitor misses cycles (lost SYNCs), before and after a sensor
isolation and on healthy joints (issue 13, docs/method.md "Cycle gaps").

Each run drops ``GAP_SIZES`` consecutive cycles (each size ``per_size`` times, at seeded random times, apart from each
other); while the monitor misses cycles the plant moves on and the controller holds the monitor's last validated
values (substitution on) or uses its own readings. Per run it checks, from the monitor's outputs and the simulated
arm:

* **false alarms**: an exceedance or an isolation event that is not the injected fault's own (anything before the
  onset; after it, any event on another joint, and on the faulty joint any event but the isolation of the faulty
  sensor: a healthy sensor blamed);
* **checked again**: for each gap, cycles from the first sample after it until every sensor that is not isolated is
  checked again (0: at that sample);
* **validated state**: at every cycle the monitor saw, |q_valid - q| <= q_unc and |qd_valid - qd| <= qd_unc on every
  joint whose state is meant to hold (all but the faulty joint between the onset and the isolation);
* **lost**: gaps past ``gap_max`` drop the state (thmb_joint_out_t.lost); none of the campaign's gaps does.

``run_campaign()`` runs a grid of jobs on all cores; ``summarize()`` adds them up. Any robot (``robot=``, the
command line's ``--robot``): its named trajectories, its box's all-minus and all-plus vertices, every joint.

Command line: ``python -m thmb_host.gaps [--robot NAME] [--long]`` prints the summary (and exits 1 on a problem).
"""
from __future__ import annotations

import multiprocessing as mp
import os
from dataclasses import dataclass

import numpy as np

from . import campaign as cp
from .runner import SKIPPED, simulate
from .scenario import DEFAULT_ROBOT, parse_scenario, robot_sizes

GAP_SIZES = (1, 2, 5, 20)
FAULTS = {"encoder": ("bias", 2e-3), "tacho": ("bias", 0.05)}
SENSORS_OF = {0: set(), 1: set(), 2: {"encoder"}, 3: {"tacho"}, 4: {"encoder", "tacho"}, 5: set()}


@dataclass
class GapJob:
    """One run: trajectory, gains, parameter draw, the fault (None: fault-free) and the gap seed."""

    traj: str
    kp: float
    kd: float
    params: tuple          # (label, plant changes) from campaign.param_draws
    fault: tuple | None    # (joint 1..NJ, sensor, onset_s)
    seed: int
    duration_s: float = 1.6
    per_size: int = 2
    robot: str = DEFAULT_ROBOT

    @property
    def name(self) -> str:
        f = "ff" if self.fault is None else f"j{self.fault[0]}-{self.fault[1]}"
        r = "" if self.robot == DEFAULT_ROBOT else f"{self.robot}-"
        return f"gap-{r}{self.traj}-kd{self.kd:g}-{self.params[0]}-{f}-s{self.seed}"


def gap_schedule(n: int, rng, per_size: int, start: int, sizes=GAP_SIZES, spacing: int = 40) -> np.ndarray:
    """A skip mask of n cycles: each size ``per_size`` times, in random order, at random starts >= start, at least
    ``spacing`` cycles apart."""
    skip = np.zeros(n, dtype=bool)
    order = [s for s in sizes for _ in range(per_size)]
    rng.shuffle(order)
    room = n - start - sum(order) - spacing * (len(order) + 1)
    if room < 0:
        raise ValueError("run too short for its gaps")
    cuts = np.sort(rng.integers(0, room + 1, size=len(order)))
    k = start
    prev = 0
    for size, c in zip(order, cuts):
        k += spacing + int(c - prev)
        prev = c
        skip[k:k + size] = True
        k += size
    return skip


def _scenario(job: GapJob):
    d = {"robot": job.robot, "duration_s": job.duration_s,
         "controller": {"kp": job.kp, "kd": job.kd, "substitution": True},
         "trajectory": cp.trajectory_table(job.traj, robot=job.robot), "sensors": {"noise_seed": job.seed + 1}}
    label, ch = job.params
    d["plant"] = {k: v for k, v in ch.items()}
    if job.fault is not None:
        joint, sensor, onset = job.fault
        kind, size = FAULTS[sensor]
        d["faults"] = [{"joint": joint, "sensor": sensor, "kind": kind, "size": size, "onset_s": onset}]
    return parse_scenario(d, name=job.name)


def run_gap_job(job: GapJob) -> dict:
    """One run of the campaign and its checks (see the module docstring)."""
    s = _scenario(job)
    n = s.n_steps
    nj = s.nj
    rng = np.random.default_rng(job.seed)
    k_on = n + 1 if job.fault is None else int(round(job.fault[2] / s.dt_s)) + 1
    # fault runs: the gaps come after the isolation (the fault is abrupt: isolated within a few cycles)
    start = 20 if job.fault is None else k_on + 30
    skip = gap_schedule(n, rng, job.per_size, start)
    sim = simulate(s, skip=skip)
    mr = sim.monitors[sim.primary]
    o = mr.out_raw[: sim.n]
    jo = o["joint"]
    iso = jo["isolation"].astype(int)
    seen = mr.status[: sim.n] != SKIPPED
    x = sim.sim.x[: sim.n]
    res = {"name": job.name, "cycles": int(sim.n), "diverged": bool(sim.diverged), "gaps": int(
        np.count_nonzero(np.diff(np.concatenate([[0], skip.astype(int)])) == 1)), "false_alarms": 0,
           "false_alarm_first": None, "checked_again_max": 0, "checked_again": [], "state_violations": 0,
           "state_violation_first": None, "lost": int(np.count_nonzero(jo["lost"][seen])),
           "status_not_ok": int(np.count_nonzero(mr.status[: sim.n][seen] != 0)), "isolated": None,
           "q_unc_max_isolated": 0.0,
           "qdd_true_max": float(np.max(np.abs(sim.sim.qdd[: sim.n]))) if sim.n else 0.0}
    fj = None if job.fault is None else job.fault[0] - 1
    fs = None if job.fault is None else job.fault[1]
    # the fault's isolation: the first isolation event on the faulty joint (expected at once, naming its sensor)
    k_iso = n + 1
    if fj is not None:
        ev = np.nonzero(iso[k_on:, fj] != 0)[0]
        if len(ev):
            k_iso = k_on + int(ev[0])
            res["isolated"] = {"cycle": k_iso, "state": int(iso[k_iso, fj])}
    # false alarms: exceedances and isolation events that are not the fault's own isolation
    cyc = np.arange(sim.n)
    for j in range(nj):
        for ch in ("enc", "tach"):
            exc = (jo[ch]["tests"][:, j] != 0) & seen
            if fj == j:
                # the fault's own: its sensor's exceedances from the onset, and joint evidence (reported on both
                # channels) from the onset to the isolation
                own = (cyc >= k_on) & ((ch == ("enc" if fs == "encoder" else "tach")) | (cyc <= k_iso))
                exc &= ~own
            bad = np.nonzero(exc)[0]
            if len(bad):
                res["false_alarms"] += len(bad)
                k = int(bad[0])
                if res["false_alarm_first"] is None or k < res["false_alarm_first"]["cycle"]:
                    res["false_alarm_first"] = {"cycle": k, "joint": j + 1, "channel": ch,
                                                "ratio": float(jo[ch]["ratio"][k, j]),
                                                "tests": int(jo[ch]["tests"][k, j]),
                                                "after_gap": bool(k > 0 and skip[k - 1])}
        chg = np.nonzero(np.diff(iso[:, j]) != 0)[0] + 1
        for k in chg:
            named = SENSORS_OF[int(iso[k, j])]
            ok = fj == j and k == k_iso and named == {fs}
            if not ok:
                res["false_alarms"] += 1
                if res["false_alarm_first"] is None or k < res["false_alarm_first"]["cycle"]:
                    res["false_alarm_first"] = {"cycle": int(k), "joint": j + 1, "channel": "isolation",
                                                "state": int(iso[k, j])}
    # checked again after each gap
    ends = np.nonzero((np.diff(skip.astype(int)) == -1))[0] + 1
    for k0 in ends:
        worst = 0
        for j in range(nj):
            for ch, sensor in (("enc", "encoder"), ("tach", "tacho")):
                if sensor in SENSORS_OF[int(iso[k0, j])]:
                    continue
                chk = np.nonzero(jo[ch]["checked"][k0:, j] & seen[k0:])[0]
                worst = max(worst, int(chk[0]) if len(chk) else int(sim.n - k0))
        res["checked_again"].append(worst)
        res["checked_again_max"] = max(res["checked_again_max"], worst)
    # the validated state against the truth
    for j in range(nj):
        valid = seen.copy()
        if fj == j:
            valid &= (cyc < k_on) | (cyc >= k_iso)
        dq = np.abs(jo["q_valid"][:, j].astype(float) - x[:, j])
        dv = np.abs(jo["qd_valid"][:, j].astype(float) - x[:, nj + j])
        qu = jo["q_unc"][:, j].astype(float)
        vu = jo["qd_unc"][:, j].astype(float)
        viol = valid & ((dq > qu * (1 + 1e-6) + 1e-9) | (dv > vu * (1 + 1e-6) + 1e-9))
        bad = np.nonzero(viol)[0]
        res["state_violations"] += len(bad)
        if len(bad) and res["state_violation_first"] is None:
            k = int(bad[0])
            res["state_violation_first"] = {"cycle": k, "joint": j + 1, "dq": float(dq[k]), "q_unc": float(qu[k]),
                                            "dqd": float(dv[k]), "qd_unc": float(vu[k])}
        if fj == j and k_iso <= sim.n:
            res["q_unc_max_isolated"] = float(np.max(qu[k_iso:][seen[k_iso:]])) if k_iso < sim.n else 0.0
    return res


def grid(trajectories=("paper", "multisine", "minjerk"), gains=((400.0, 40.0), (400.0, 10.0)), n_random: int = 1,
         vertices=None, joints=None, onset_s: float = 0.3, seed: int = 13, duration_s: float = 1.6,
         per_size: int = 2, robot: str = DEFAULT_ROBOT) -> list[GapJob]:
    """The campaign's jobs: every trajectory x gain set x parameter draw, fault-free and with an encoder and a
    tachometer fault on each joint in turn. vertices: default the box's all-minus and all-plus ones (0 and 2^NP - 1:
    0 and 511 for the PUMA-3); joints: default every joint of the robot."""
    nj, npar = robot_sizes(robot)
    vertices = (0, 2 ** npar - 1) if vertices is None else vertices
    joints = tuple(range(1, nj + 1)) if joints is None else joints
    draws = cp.param_draws(n_random, vertices, seed)
    jobs = []
    i = 0
    for traj in trajectories:
        for kp, kd in gains:
            for d in draws:
                kinds = [None] + [(j, s, onset_s) for j in joints for s in ("encoder", "tacho")]
                for f in kinds:
                    jobs.append(GapJob(traj, kp, kd, d, f, seed * 1000 + i, duration_s, per_size, robot))
                    i += 1
    return jobs


def run_campaign(jobs, processes: int | None = None) -> list[dict]:
    n = processes or min(len(jobs), os.cpu_count() or 1)
    if n <= 1:
        return [run_gap_job(j) for j in jobs]
    ctx = mp.get_context("fork")
    with ctx.Pool(n) as pool:
        return pool.map(run_gap_job, jobs, chunksize=1)


def summarize(results: list[dict]) -> dict:
    ca = [c for r in results for c in r["checked_again"]]
    return {"runs": len(results), "gaps": sum(r["gaps"] for r in results),
            "false_alarms": sum(r["false_alarms"] for r in results),
            "runs_with_false_alarm": [r["name"] for r in results if r["false_alarms"]],
            "state_violations": sum(r["state_violations"] for r in results),
            "runs_with_state_violation": [r["name"] for r in results if r["state_violations"]],
            "checked_again_max": max(ca) if ca else 0,
            "checked_again_hist": {int(v): int(c) for v, c in zip(*np.unique(ca, return_counts=True))} if ca else {},
            "lost": sum(r["lost"] for r in results), "diverged": sum(r["diverged"] for r in results),
            "not_isolated": [r["name"] for r in results if "-ff-" not in r["name"] and not r["isolated"]],
            "status_not_ok": sum(r["status_not_ok"] for r in results),
            "q_unc_max_isolated": max((r["q_unc_max_isolated"] for r in results), default=0.0),
            "qdd_true_max": max((r["qdd_true_max"] for r in results), default=0.0)}


def long_grid(robot: str = DEFAULT_ROBOT) -> list[GapJob]:
    """The long grid (the PUMA-3's in make check-long): four vertices (all minus, all plus and the two alternating
    ones: 0, 511, 170, 341 for the PUMA-3), four random draws, each gap size three times per 2.4 s run."""
    npar = robot_sizes(robot)[1]
    alt = int("01" * (npar // 2) + "0" * (npar % 2), 2)
    return grid(n_random=4, vertices=(0, 2 ** npar - 1, alt, (2 ** npar - 1) ^ alt), duration_s=2.4, per_size=3,
                seed=131, robot=robot)


def problems(s: dict, jobs) -> list[str]:
    """What the campaign's checks found (empty: every run held): the assertions of test/py/test_gap_campaign.py."""
    out = []
    if s["runs"] != len(jobs) or s["gaps"] != sum(len(GAP_SIZES) * j.per_size for j in jobs):
        out.append(f"runs/gaps: {s['runs']} runs, {s['gaps']} gaps")
    for k in ("diverged", "status_not_ok", "false_alarms", "state_violations", "lost"):
        if s[k]:
            out.append(f"{k}: {s[k]}")
    if s["checked_again_max"] > 0:
        out.append(f"checked again after {s['checked_again_max']} cycles")
    if s["not_isolated"]:
        out.append(f"not isolated: {', '.join(s['not_isolated'][:5])}")
    if not s["qdd_true_max"] < 200.0:
        out.append(f"plant |qdd| {s['qdd_true_max']:.1f} >= qdd_max 200 (A9)")
    return out


def describe(s: dict, robot: str, wall: float) -> str:
    return (f"[gap campaign] {robot}: {s['runs']} runs, {s['gaps']} gaps of {GAP_SIZES} cycles, {wall:.0f} s: false "
            f"alarms {s['false_alarms']}, state outside its bound {s['state_violations']} cycles, healthy sensors "
            f"checked again after {s['checked_again_max']} cycles at most {s['checked_again_hist']}, lost {s['lost']}, "
            f"largest q_unc of an isolated encoder's joint {s['q_unc_max_isolated']:.3g} rad, plant |qdd| max "
            f"{s['qdd_true_max']:.1f} rad/s^2 (qdd_max 200)")


def main(argv=None) -> int:
    import argparse
    import time

    ap = argparse.ArgumentParser(prog="python -m thmb_host.gaps", description=__doc__.split("\n\n")[0])
    ap.add_argument("--robot", default=DEFAULT_ROBOT, help="the arm (robots/<name>), default %(default)s")
    ap.add_argument("--long", action="store_true", help="the long grid (long_grid(): four vertices, four random "
                    "draws, each gap size three times per 2.4 s run)")
    ap.add_argument("--processes", type=int, default=None)
    a = ap.parse_args(argv)
    jobs = long_grid(a.robot) if a.long else grid(robot=a.robot)
    t0 = time.perf_counter()
    s = summarize(run_campaign(jobs, a.processes))
    print(describe(s, a.robot, time.perf_counter() - t0))
    bad = problems(s, jobs)
    for b in bad:
        print(f"problem: {b}")
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())

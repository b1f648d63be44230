"""Campaigns: Monte Carlo / vertex sweeps of closed-loop runs, in parallel, summarised per monitor mode.

A campaign crosses

* parameter draws: every vertex of the +-dp box (2^9 = 512) and/or random interior draws (seeded),
* trajectories (named: ``paper``, ``multisine``, ``minjerk``, optionally started at a phase offset),
* controller gains (e.g. critically damped Kp 400 Kd 40 and underdamped Kp 400 Kd 10),
* faults x fault times (fault runs), and
* monitor modes (BOX, PAPER_L2, FIXED). Fault-free runs feed every mode the same closed-loop run (substitution
  off, so the plant does not depend on the monitor); fault runs use substitution by default (the fault-tolerant
  set-up: after isolation the controller runs on the substituted sensor), so each mode closes its own loop,

runs every job on all cores (multiprocessing, tqdm progress bar) and reports per mode: false alarms (count and
per-checked-sample rate, runs with a false alarm), false detections, detection rate, correct isolation rate,
latency p50/p99/max in cycles, and the minimum detectable bias and drift rate per sensor and joint (bisection on
the fault size: the smallest size detected and isolated to the right sensor within the window, at every fault
time). Every random choice derives from the campaign seed and the job index, and results are gathered in job
order, so a campaign is deterministic for a seed (wall-clock figures aside).
"""
from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import report as rp
from . import runner
from .scenario import MODES, Scenario, load_scenario, parse_scenario
from .trajectory import NAMED

NJ = 3
NP = 9

TRAJECTORIES = {name: t.describe() for name, t in NAMED.items()}
TRAJECTORIES["paper"]["kind"] = "sine"

# default fault sizes (well above the BOX thresholds at the default sensor set-up); see docs/scenarios.md
DEFAULT_FAULT_SIZES = {
    ("encoder", "bias"): 2e-3, ("encoder", "drift"): 0.05, ("encoder", "gain"): 0.05, ("encoder", "noise"): 5e-3,
    ("encoder", "intermittent"): 5e-3,
    ("tacho", "bias"): 0.05, ("tacho", "drift"): 1.0, ("tacho", "gain"): 0.2, ("tacho", "noise"): 0.1,
    ("tacho", "intermittent"): 0.1,
}


@dataclass
class Job:
    """One closed-loop run of a campaign (all modes side by side)."""

    index: int
    group: str                      # "fault-free" | "fault"
    scenario: Scenario
    modes: tuple
    labels: dict = field(default_factory=dict)


def trajectory_table(name: str, t0_s: float = 0.0) -> dict:
    if name not in TRAJECTORIES:
        raise ValueError(f"unknown trajectory {name!r} (known: {', '.join(TRAJECTORIES)})")
    d = dict(TRAJECTORIES[name])
    d["t0_s"] = float(t0_s)
    return d


def base_scenario(path: str | None, duration_s: float) -> Scenario:
    s = load_scenario(path) if path else parse_scenario({}, name="campaign")
    return s.with_changes(duration_s=duration_s, faults=[], expect=s.expect.__class__())


def param_draws(n_random: int, vertices, seed: int) -> list[tuple[str, dict]]:
    """[(label, plant changes)]: the requested vertices then n_random seeded interior draws."""
    out = []
    for v in vertices:
        out.append((f"v{v}", {"param_error": "vertex", "vertex": int(v)}))
    for i in range(n_random):
        out.append((f"r{i}", {"param_error": "random", "param_seed": int(seed * 100003 + i)}))
    return out


def fault_free_jobs(base: Scenario, trajectories, gains, draws, modes, start=0, noise_seed=0) -> list[Job]:
    jobs = []
    i = start
    for tname in trajectories:
        tt = tname if isinstance(tname, tuple) else (tname, 0.0)
        for kp, kd in gains:
            for label, ch in draws:
                s = base.with_changes(trajectory=trajectory_table(*tt), kp=np.full(NJ, float(kp)),
                                      kd=np.full(NJ, float(kd)), noise_seed=int(noise_seed * 7919 + i), **ch)
                s.name = f"ff-{tt[0]}-kd{kd:g}-{label}"
                jobs.append(Job(i, "fault-free", s, tuple(modes),
                                {"trajectory": tt[0], "kp": kp, "kd": kd, "params": label}))
                i += 1
    return jobs


def fault_jobs(base: Scenario, trajectories, gains, faults, times, draws, modes, start=0, noise_seed=0,
               substitution: bool = True) -> list[Job]:
    """faults: list of dicts (joint, sensor, kind, size, ...) without onset_s; times: onset times [s]."""
    jobs = []
    i = start
    for tname in trajectories:
        tt = tname if isinstance(tname, tuple) else (tname, 0.0)
        for kp, kd in gains:
            for f in faults:
                for t_on in times:
                    for label, ch in draws:
                        fd = dict(f)
                        fd["onset_s"] = float(t_on)
                        s = base.with_changes(trajectory=trajectory_table(*tt), kp=np.full(NJ, float(kp)),
                                              kd=np.full(NJ, float(kd)), faults=[fd], substitution=substitution,
                                              noise_seed=int(noise_seed * 7919 + i), **ch)
                        s.name = f"f-{tt[0]}-kd{kd:g}-j{f['joint']}-{f['sensor']}-{f['kind']}-t{t_on:g}-{label}"
                        jobs.append(Job(i, "fault", s, tuple(modes),
                                        {"trajectory": tt[0], "kp": kp, "kd": kd, "params": label,
                                         "joint": f["joint"], "sensor": f["sensor"], "kind": f["kind"],
                                         "size": f.get("size"), "onset_s": t_on}))
                        i += 1
    return jobs


def _compact(rep: dict) -> dict:
    s = rep["summary"]
    return {"false_alarm_count": s["false_alarm_count"], "checked": s["checked_channel_cycles"],
            "false_detections": s["false_detection_count"], "max_ratio": s["max_ratio_fault_free"],
            "first_false_alarm": rep["false_alarms"][0] if rep["false_alarms"] else None,
            "faults": [{k: f[k] for k in ("joint", "sensor", "kind", "onset_cycle", "detected_cycle",
                                          "latency_cycles", "isolated_sensor", "isolation_correct",
                                          "declared_before_onset")} for f in rep["faults"]],
            "secondary_alarms": s["secondary_alarm_count"], "secondary_detections": s["secondary_detection_count"],
            "diverged": s["diverged"], "cycles": s["cycles"], "jerk_max": s["jerk_max"],
            "jerk_ratio": s["jerk_ratio_max"], "jerk_ok": s["jerk_bound_holds"],
            "jerk_violation": s["jerk_bound_first_violation"], "tracking_error_max": s["tracking_error_max"]}


def run_job(job: Job) -> dict:
    """Runs one job; returns {index, group, labels, modes: {mode: compact result}, wall_s} (never raises)."""
    t0 = time.perf_counter()
    try:
        if job.scenario.substitution:      # the monitor closes the loop: one closed-loop run per mode
            res = {}
            for m in job.modes:
                sim = runner.simulate(job.scenario.with_mode(m), modes=[m], check_config=False)
                res[m] = _compact(rp.build_report(sim, m))
        else:                              # one run, every mode fed the same inputs
            sim = runner.simulate(job.scenario, modes=list(job.modes), check_config=False)
            res = {m: _compact(rp.build_report(sim, m)) for m in job.modes}
        err = None
    except Exception as e:  # noqa: BLE001 - reported per job
        res, err = {}, f"{type(e).__name__}: {e}"
    return {"index": job.index, "group": job.group, "labels": job.labels, "name": job.scenario.name,
            "modes": res, "error": err, "wall_s": time.perf_counter() - t0}


class _Indexed:
    """Picklable wrapper: (i, item) -> (i, fn(item))."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, pair):
        i, it = pair
        return i, self.fn(it)


def pool_map(fn, items, jobs: int | None = None, desc: str = "runs", progress: bool = True) -> list:
    """[fn(x) for x in items] on ``jobs`` processes (default: all cores), results in item order, tqdm bar."""
    items = list(items)
    n = len(items)
    jobs = jobs or os.cpu_count() or 1
    out = [None] * n
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True, mininterval=0.5)
    if jobs <= 1 or n <= 1:
        for i, it in enumerate(items):
            out[i] = fn(it)
            if bar:
                bar.update(1)
    else:
        ctx = mp.get_context("fork")
        chunk = max(1, min(8, n // (jobs * 8)))
        with ctx.Pool(min(jobs, n)) as pool:
            for i, r in pool.imap_unordered(_Indexed(fn), enumerate(items), chunksize=chunk):
                out[i] = r
                if bar:
                    bar.update(1)
    if bar:
        bar.close()
    return out


def run_jobs(jobs_list: list[Job], jobs: int | None = None, progress: bool = True, desc: str = "runs") -> list[dict]:
    """Runs jobs in parallel; results in job order."""
    return pool_map(run_job, jobs_list, jobs, desc, progress)


# ---------------------------------------------------------------------------------------------------- bisection
@dataclass
class MddTask:
    """Minimum detectable size of one fault kind on one sensor and joint, for one monitor mode."""

    mode: str
    joint: int
    sensor: str
    kind: str
    base: Scenario
    times: tuple
    window: int
    lo: float
    hi: float
    rel_tol: float = 0.05


def _detected_all(task: MddTask, size: float) -> tuple[bool, list]:
    lats = []
    for t_on in task.times:
        n_needed = int(math.floor(t_on / task.base.dt_s + 1e-6)) + 1 + task.window
        dur = min(task.base.duration_s, n_needed * task.base.dt_s)
        s = task.base.with_changes(duration_s=round(dur / task.base.dt_s) * task.base.dt_s,
                                   faults=[{"joint": task.joint, "sensor": task.sensor, "kind": task.kind,
                                            "onset_s": float(t_on), "size": float(size)}])
        s = s.with_mode(task.mode)
        sim = runner.simulate(s, modes=[task.mode], check_config=False)
        rep = rp.build_report(sim, task.mode)
        f = rep["faults"][0]
        ok = (f["detected_cycle"] is not None and f["latency_cycles"] <= task.window and f["isolation_correct"]
              and rep["summary"]["false_alarm_count"] == 0)
        lats.append(f["latency_cycles"])
        if not ok:
            return False, lats
    return True, lats


def run_mdd(task: MddTask) -> dict:
    """Geometric bisection of the detectable size in [lo, hi]; assumes detection is monotone in the size."""
    res = {"mode": task.mode, "joint": task.joint, "sensor": task.sensor, "kind": task.kind, "window": task.window,
           "times": list(task.times), "mdd": None, "bracket": None, "note": None, "runs": 0}
    try:
        ok_hi, _ = _detected_all(task, task.hi)
        res["runs"] += 1
        if not ok_hi:
            res["note"] = f"not detected at the largest size {task.hi:g}"
            res["bracket"] = [task.hi, None]
            return res
        ok_lo, _ = _detected_all(task, task.lo)
        res["runs"] += 1
        if ok_lo:
            res["note"] = f"detected already at the smallest size {task.lo:g}"
            res["mdd"] = task.lo
            res["bracket"] = [None, task.lo]
            return res
        lo, hi = task.lo, task.hi
        while hi / lo > 1.0 + task.rel_tol:
            mid = math.sqrt(lo * hi)
            ok, _ = _detected_all(task, mid)
            res["runs"] += 1
            if ok:
                hi = mid
            else:
                lo = mid
        res["mdd"] = hi
        res["bracket"] = [lo, hi]
    except Exception as e:  # noqa: BLE001
        res["note"] = f"{type(e).__name__}: {e}"
    return res


# bisection brackets: the upper ends stay well inside the monitor's range checks (a reading beyond
# qd_limit = 10 rad/s is an invalid sample, never a fault, so detection is not monotone past it)
MDD_RANGES = {("encoder", "bias"): (1e-7, 0.1), ("encoder", "drift"): (1e-5, 10.0),
              ("tacho", "bias"): (1e-6, 1.0), ("tacho", "drift"): (1e-4, 100.0)}
MDD_WINDOWS = {"bias": 50, "drift": 500}


def mdd_tasks(base: Scenario, modes, times, kinds=("bias", "drift"), sensors=("encoder", "tacho"),
              joints=(1, 2, 3), windows=None) -> list[MddTask]:
    windows = windows or MDD_WINDOWS
    tasks = []
    for m in modes:
        for kind in kinds:
            for sensor in sensors:
                for j in joints:
                    lo, hi = MDD_RANGES[(sensor, kind)]
                    tasks.append(MddTask(m, j, sensor, kind, base, tuple(times), windows[kind], lo, hi))
    return tasks


# ---------------------------------------------------------------------------------------------------- summary
def _pct(a, q):
    return None if not a else float(np.percentile(np.asarray(a, dtype=float), q, method="higher"))


def summarize(results: list[dict], modes, mdd: list[dict] | None = None) -> dict:
    """Per-mode summary of job results (and bisection results)."""
    out = {"modes": list(modes), "per_mode": {}, "errors": [r["name"] + ": " + r["error"] for r in results
                                                           if r["error"]]}
    for m in modes:
        ff = [r for r in results if r["group"] == "fault-free" and m in r["modes"]]
        fr = [r for r in results if r["group"] == "fault" and m in r["modes"]]
        fa = sum(r["modes"][m]["false_alarm_count"] for r in results if m in r["modes"])
        ff_fa = sum(r["modes"][m]["false_alarm_count"] for r in ff)
        ff_chk = sum(r["modes"][m]["checked"] for r in ff)
        ff_cyc = sum(r["modes"][m]["cycles"] for r in ff)
        runs_fa = sum(1 for r in ff if r["modes"][m]["false_alarm_count"] > 0)
        fdet = sum(r["modes"][m]["false_detections"] for r in results if m in r["modes"])
        worst = None
        for r in ff:
            mr = r["modes"][m]["max_ratio"]
            w = max(max(v for v in mr[s] if v is not None) for s in mr)
            if worst is None or w > worst[0]:
                worst = (w, r["name"])
        n_f = det = iso = 0
        lat = []
        first_fa = None
        for r in ff + fr:
            x = r["modes"][m]["first_false_alarm"]
            if x and first_fa is None:
                first_fa = dict(x, run=r["name"])
        for r in fr:
            for f in r["modes"][m]["faults"]:
                n_f += 1
                if f["detected_cycle"] is not None:
                    det += 1
                    lat.append(f["latency_cycles"])
                if f["isolation_correct"]:
                    iso += 1
        jerk = [max(r["modes"][m]["jerk_max"]) for r in results if m in r["modes"]]
        jviol = sum(1 for r in results if m in r["modes"] and not r["modes"][m]["jerk_ok"])
        jratio = [max(r["modes"][m]["jerk_ratio"]) for r in results if m in r["modes"]]
        sec = sum(r["modes"][m]["secondary_alarms"] for r in fr)
        sec_runs = sum(1 for r in fr if r["modes"][m]["secondary_alarms"] or r["modes"][m]["secondary_detections"])
        pm = {
            "fault_free_runs": len(ff), "false_alarm_count_fault_free": ff_fa, "checked_samples_fault_free": ff_chk,
            "false_alarm_rate_fault_free": ff_fa / ff_chk if ff_chk else 0.0,
            "cycles_fault_free": ff_cyc, "false_alarms_per_cycle_fault_free": ff_fa / ff_cyc if ff_cyc else 0.0,
            "fault_free_runs_with_false_alarm": runs_fa, "false_alarm_count_all": fa,
            "false_detections": fdet, "worst_ratio_fault_free": worst[0] if worst else None,
            "worst_ratio_run": worst[1] if worst else None, "first_false_alarm": first_fa,
            "fault_runs": len(fr), "faults": n_f, "detected": det, "detection_rate": det / n_f if n_f else None,
            "isolated_correctly": iso, "isolation_rate": iso / n_f if n_f else None,
            "latency_p50": _pct(lat, 50), "latency_p99": _pct(lat, 99), "latency_max": max(lat) if lat else None,
            "jerk_max": max(jerk) if jerk else None, "runs_jerk_bound_exceeded": jviol,
            "jerk_ratio_max": max(jratio) if jratio else None,
            "secondary_alarms": sec, "fault_runs_with_secondary_alarm": sec_runs,
            "diverged_runs": sum(1 for r in results if m in r["modes"] and r["modes"][m]["diverged"]),
        }
        if mdd:
            pm["mdd"] = {f"{x['kind']}:{x['sensor']}:j{x['joint']}": x["mdd"] for x in mdd if x["mode"] == m}
        out["per_mode"][m] = pm
    if mdd:
        out["mdd"] = mdd
    return out


def _fmt(v, kind="g"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if kind == "pct":
        return f"{100 * v:.1f}%"
    if kind == "e":
        return f"{v:.2e}"
    return f"{v:.4g}"


def table(summary: dict) -> str:
    """Plain-text side-by-side table of a summary."""
    modes = summary["modes"]
    rows = [
        ("fault-free runs", "fault_free_runs", "g"),
        ("false alarms (fault-free, count)", "false_alarm_count_fault_free", "g"),
        ("false alarms per cycle (3 joints)", "false_alarms_per_cycle_fault_free", "e"),
        ("false alarms per checked sample", "false_alarm_rate_fault_free", "e"),
        ("fault-free runs with a false alarm", "fault_free_runs_with_false_alarm", "g"),
        ("false detections (all runs)", "false_detections", "g"),
        ("worst |residual|/bound, fault-free", "worst_ratio_fault_free", "g"),
        ("fault runs", "fault_runs", "g"),
        ("detection rate", "detection_rate", "pct"),
        ("correct isolation rate", "isolation_rate", "pct"),
        ("latency p50 [cycles]", "latency_p50", "g"),
        ("latency p99 [cycles]", "latency_p99", "g"),
        ("latency max [cycles]", "latency_max", "g"),
        ("fault runs with secondary alarms", "fault_runs_with_secondary_alarm", "g"),
        ("max intra-step |jerk| [rad/s^3]", "jerk_max", "g"),
        ("max plant jerk / monitor jerk bound", "jerk_ratio_max", "g"),
        ("runs exceeding the monitor's jerk bound", "runs_jerk_bound_exceeded", "g"),
    ]
    pm = summary["per_mode"]
    mdd_keys = []
    for m in modes:
        for k in pm[m].get("mdd", {}):
            if k not in mdd_keys:
                mdd_keys.append(k)
    w0 = max(len(r[0]) for r in rows + [(f"min detectable {k}",) for k in mdd_keys]) + 2
    lines = [f"{'':<{w0}}" + "".join(f"{m:>14}" for m in modes)]
    lines.append("-" * len(lines[0]))
    for label, key, kind in rows:
        lines.append(f"{label:<{w0}}" + "".join(f"{_fmt(pm[m].get(key), kind):>14}" for m in modes))
    if mdd_keys:
        lines.append(f"{'minimum detectable size (bisection)':<{w0}}")
        for k in mdd_keys:
            kind, sensor, j = k.split(":")
            unit = ("rad" if sensor == "encoder" else "rad/s") + ("/s" if kind == "drift" else "")
            lab = f"  {kind} {sensor} {j} [{unit}]"
            lines.append(f"{lab:<{w0}}" + "".join(f"{_fmt(pm[m].get('mdd', {}).get(k), 'e'):>14}" for m in modes))
    return "\n".join(lines)


def write_outputs(out_dir, summary: dict, results: list[dict], meta: dict) -> None:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(rp._jsonable({"meta": meta, **summary}), indent=2) + "\n")
    (out / "summary.txt").write_text(table(summary) + "\n")
    with open(out / "runs.csv", "w") as f:
        f.write("index,group,name,mode,false_alarms,checked,false_detections,detected_cycle,latency_cycles,"
                "isolated_sensor,isolation_correct,error\n")
        for r in results:
            for m, x in r["modes"].items():
                fl = x["faults"][0] if x["faults"] else {}
                f.write(f"{r['index']},{r['group']},{r['name']},{m},{x['false_alarm_count']},{x['checked']},"
                        f"{x['false_detections']},{fl.get('detected_cycle', '')},{fl.get('latency_cycles', '')},"
                        f"{fl.get('isolated_sensor', '') or ''},{fl.get('isolation_correct', '')},\n")
            if r["error"]:
                f.write(f"{r['index']},{r['group']},{r['name']},,,,,,,,,\"{r['error']}\"\n")


# ---------------------------------------------------------------------------------------------------- driver
@dataclass
class Campaign:
    """A full campaign definition (CLI: thmb-harness campaign)."""

    base: str | None = None
    duration_s: float = 1.0
    trajectories: tuple = ("paper", "multisine", "minjerk")
    gains: tuple = ((400.0, 40.0), (400.0, 10.0))
    vertices: tuple = ()
    random_draws: int = 20
    fault_kinds: tuple = ("stuck", "zero", "bias", "gain", "drift", "noise", "intermittent")
    fault_sensors: tuple = ("encoder", "tacho")
    fault_joints: tuple = (1, 2, 3)
    fault_times: tuple = (0.3, 0.55)
    fault_draws: int = 1
    fault_sizes: dict = field(default_factory=lambda: dict(DEFAULT_FAULT_SIZES))
    fault_substitution: bool = True
    modes: tuple = MODES
    mdd: bool = True
    mdd_times: tuple = (0.3, 0.55)
    seed: int = 0
    jobs: int | None = None

    def job_list(self) -> list[Job]:
        base = base_scenario(self.base, self.duration_s)
        draws = param_draws(self.random_draws, self.vertices, self.seed)
        jobs = fault_free_jobs(base, self.trajectories, self.gains, draws, self.modes, noise_seed=self.seed)
        faults = []
        for kind in self.fault_kinds:
            for sensor in self.fault_sensors:
                for j in self.fault_joints:
                    f = {"joint": j, "sensor": sensor, "kind": kind}
                    if (sensor, kind) in self.fault_sizes:
                        f["size"] = self.fault_sizes[(sensor, kind)]
                    faults.append(f)
        fdraws = param_draws(self.fault_draws, (), self.seed + 1)
        times = [t for t in self.fault_times if t < self.duration_s]
        jobs += fault_jobs(base, self.trajectories, self.gains, faults, times, fdraws, self.modes,
                           start=len(jobs), noise_seed=self.seed, substitution=self.fault_substitution)
        return jobs

    def run(self, out_dir=None, progress: bool = True) -> dict:
        t0 = time.perf_counter()
        jl = self.job_list()
        results = run_jobs(jl, self.jobs, progress, desc="campaign")
        mdd = None
        if self.mdd:
            base = base_scenario(self.base, max(self.duration_s, max(self.mdd_times) + 0.6))
            base = base.with_changes(param_error="random", param_seed=self.seed,
                                     substitution=self.fault_substitution)
            tasks = mdd_tasks(base, self.modes, [t for t in self.mdd_times])
            mdd = pool_map(run_mdd, tasks, self.jobs, "bisection", progress)
        summary = summarize(results, self.modes, mdd)
        wall = time.perf_counter() - t0
        meta = {"seed": self.seed, "jobs": len(jl), "duration_s": self.duration_s,
                "trajectories": list(self.trajectories), "gains": [list(g) for g in self.gains],
                "vertices": len(self.vertices), "random_draws": self.random_draws,
                "fault_times": list(self.fault_times), "wall_s": wall,
                "cycles_simulated": sum(r["modes"][self.modes[0]]["cycles"] for r in results
                                        if self.modes[0] in r["modes"])}
        if out_dir is not None:
            write_outputs(out_dir, summary, results, meta)
        return {"summary": summary, "results": results, "meta": meta}

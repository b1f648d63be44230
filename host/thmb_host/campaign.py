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
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from . import report as rp
from . import runner
from . import stats as st
from .scenario import MODES, Scenario, load_scenario, parse_scenario, scenario_from_dict
from .trajectory import NAMED

#: the named trajectories of the default robot (PUMA 560 joints 1-3: the paper's); trajectory_table() gives those of
#: any robot (the same names; trajectory.named)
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


def trajectory_table(name: str, t0_s: float = 0.0, robot: str = "puma560") -> dict:
    """The scenario table of a named trajectory (paper, multisine, minjerk) of a robot, started at t0_s."""
    if name not in TRAJECTORIES:
        raise ValueError(f"unknown trajectory {name!r} (known: {', '.join(TRAJECTORIES)})")
    if robot == "puma560":
        d = dict(TRAJECTORIES[name])
    else:
        from .scenario import trajectory_defaults

        d = trajectory_defaults(robot, "sine" if name == "paper" else name)
    d["t0_s"] = float(t0_s)
    return d


def base_scenario(path: str | None, duration_s: float, robot: str | None = None) -> Scenario:
    s = load_scenario(path, robot=robot) if path else parse_scenario({}, name="campaign", robot=robot)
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
                s = base.with_changes(trajectory=trajectory_table(*tt, robot=base.robot), kp=np.full(base.nj, float(kp)),
                                      kd=np.full(base.nj, float(kd)), noise_seed=int(noise_seed * 7919 + i), **ch)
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
                        s = base.with_changes(trajectory=trajectory_table(*tt, robot=base.robot),
                                              kp=np.full(base.nj, float(kp)), kd=np.full(base.nj, float(kd)),
                                              faults=[fd], substitution=substitution,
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
    mon = s["monitoring"]
    return {"false_alarm_count": s["false_alarm_count"], "checked": s["checked_channel_cycles"],
            "false_detections": s["false_detection_count"], "max_ratio": s["max_ratio_fault_free"],
            "first_false_alarm": rep["false_alarms"][0] if rep["false_alarms"] else None,
            "faults": [{k: f[k] for k in ("joint", "sensor", "kind", "onset_cycle", "detected_cycle",
                                          "latency_cycles", "isolated_sensor", "isolation_correct",
                                          "declared_before_onset")} for f in rep["faults"]],
            "secondary_alarms": s["secondary_alarm_count"], "secondary_detections": s["secondary_detection_count"],
            "diverged": s["diverged"], "cycles": s["cycles"], "jerk_max": s["jerk_max"],
            "jerk_ratio": s["jerk_ratio_max"], "jerk_ok": s["jerk_bound_holds"],
            "jerk_violation": s["jerk_bound_first_violation"], "tracking_error_max": s["tracking_error_max"],
            "samples": mon["samples"], "checked_all": mon["checked"], "checked_share": mon["checked_share"],
            "unchecked_unexpected": mon["unchecked_unexpected"], "steps_refused": mon["steps_refused"],
            "plant": rep["tool"]["plant_backend"]}


def run_job(job: Job) -> dict:
    """Runs one job; returns {index, group, labels, name, modes: {mode: compact result}, error} (never raises)."""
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
            "modes": res, "error": err}


def run_task(task) -> dict:
    """One campaign task: a closed-loop job or a bisection."""
    return run_job(task) if isinstance(task, Job) else run_mdd(task)


def run_batch(tasks: list) -> list:
    """Worker entry point: [(result as JSON text, wall seconds)] of each task, in order. The JSON text is what
    the driver stores and summarises, so every back end hands over the very same bytes."""
    out = []
    for t in tasks:
        t0 = time.perf_counter()
        r = run_task(t)
        out.append((json.dumps(rp._jsonable(r), sort_keys=True, allow_nan=False), time.perf_counter() - t0))
    return out


def pool_map(fn, items, jobs: int | None = None, desc: str = "runs", progress: bool = True) -> list:
    """[fn(x) for x in items] on ``jobs`` local processes (default: all cores), results in item order."""
    from .backends import LocalPool

    items = list(items)
    out = [None] * len(items)
    bar = _bar(len(items), desc, progress)

    def done(i, r, _w):
        out[i] = r
        if bar:
            bar.update(1)

    left = LocalPool(jobs).run(_Map(fn), list(enumerate(items)), done)
    if bar:
        bar.close()
    if left:
        raise RuntimeError(f"{len(left)} items could not be run (worker processes lost)")
    return out


class _Map:
    """Picklable: a batch function from a per-item function."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, batch):
        return [self.fn(x) for x in batch]


def _bar(total: int, desc: str, progress: bool, initial: int = 0):
    if not progress:
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True,
                mininterval=0.5)


def run_jobs(jobs_list: list[Job], jobs: int | None = None, progress: bool = True, desc: str = "runs") -> list[dict]:
    """Runs jobs in parallel on this machine; results in job order."""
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
              joints=None, windows=None) -> list[MddTask]:
    """The bisection tasks; joints: default every joint of the base scenario's robot."""
    windows = windows or MDD_WINDOWS
    joints = tuple(range(1, base.nj + 1)) if joints is None else joints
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


def checked_too_little(x: dict, min_checked: float) -> bool:
    """A run (one mode's compact result) whose monitor checked less than min_checked of its samples."""
    return x.get("checked_share") is None or x["checked_share"] < min_checked


def _worst_ratio(mr: dict):
    vals = [v for s in mr for v in mr[s] if v is not None]
    return max(vals) if vals else None


def summarize(results: list[dict], modes, mdd: list[dict] | None = None, min_checked: float = rp.MIN_CHECKED,
              targets: dict | None = None, confidence: float = st.CONFIDENCE) -> dict:
    """Per-mode summary of job results (and bisection results), with exact confidence bounds.

    A run whose monitor checked less than ``min_checked`` of its samples (isolated and start-up samples excepted;
    report.coverage) is a failed run: it is counted and named, and in the per-run false-alarm statistic a
    fault-free run counts as clean only with no false alarm and enough samples checked (a run that checked too
    little counts as an event, like a false alarm). Ratios and "holds" figures are taken over checked samples
    only (None where there were none).
    targets: {"per_sample": p, "per_run": p} target false-alarm rates; the summary states how many fault-free
    samples / runs with no false alarm would show them at ``confidence``."""
    targets = dict(TARGETS, **(targets or {}))
    cl = round(confidence * 100)
    out = {"modes": list(modes), "per_mode": {}, "errors": [r["name"] + ": " + r["error"] for r in results
                                                           if r["error"]],
           "confidence": confidence, "min_checked": min_checked, "targets": targets,
           "plants": {}}
    for r in results:
        for x in r["modes"].values():
            out["plants"][x["plant"]] = out["plants"].get(x["plant"], 0) + 1
    for m in modes:
        ran = [r for r in results if m in r["modes"]]
        short = [r for r in ran if checked_too_little(r["modes"][m], min_checked)]
        short_idx = {r["index"] for r in short}
        ff = [r for r in ran if r["group"] == "fault-free"]
        fr = [r for r in ran if r["group"] == "fault"]
        fa = sum(r["modes"][m]["false_alarm_count"] for r in ran)
        ff_fa = sum(r["modes"][m]["false_alarm_count"] for r in ff)
        ff_chk = sum(r["modes"][m]["checked"] for r in ff)
        ff_cyc = sum(r["modes"][m]["cycles"] for r in ff)
        runs_fa = sum(1 for r in ff if r["modes"][m]["false_alarm_count"] > 0)
        # a fault-free run is clean only if it had no false alarm and its monitor checked enough of it
        runs_bad = sum(1 for r in ff if r["modes"][m]["false_alarm_count"] > 0 or r["index"] in short_idx)
        fdet = sum(r["modes"][m]["false_detections"] for r in ran)
        worst = None
        nj = max((len(v) for r in ff for v in r["modes"][m]["max_ratio"].values()), default=0)
        worst_j = {"encoder": [None] * nj, "tacho": [None] * nj}
        for r in ff:
            mr = r["modes"][m]["max_ratio"]
            w = _worst_ratio(mr)
            if w is not None and (worst is None or w > worst[0]):
                worst = (w, r["name"])
            for sensor, vals in mr.items():
                for j, v in enumerate(vals):
                    if v is not None and (worst_j[sensor][j] is None or v > worst_j[sensor][j]):
                        worst_j[sensor][j] = v
        n_f = det = iso = 0
        lat, lat_kind = [], {}
        first_fa = None
        for r in ff + fr:
            x = r["modes"][m]["first_false_alarm"]
            if x and first_fa is None:
                first_fa = dict(x, run=r["name"])
        for r in fr:
            for f in r["modes"][m]["faults"]:
                n_f += 1
                lk = lat_kind.setdefault(f"{f['sensor']}:{f['kind']}", [])
                if f["detected_cycle"] is not None:
                    det += 1
                    lat.append(f["latency_cycles"])
                    lk.append(f["latency_cycles"])
                if f["isolation_correct"]:
                    iso += 1
        jerk = [max(r["modes"][m]["jerk_max"]) for r in ran]
        jviol = sum(1 for r in ran if r["modes"][m]["jerk_ok"] is False)
        jnone = sum(1 for r in ran if r["modes"][m]["jerk_ok"] is None)
        jratio = [v for r in ran for v in r["modes"][m]["jerk_ratio"] if v is not None]
        sec = sum(r["modes"][m]["secondary_alarms"] for r in fr)
        sec_runs = sum(1 for r in fr if r["modes"][m]["secondary_alarms"] or r["modes"][m]["secondary_detections"])
        mean_chk = ff_chk / len(ff) if ff else None
        n_samp = st.samples_needed(targets["per_sample"], confidence)
        n_runs = st.samples_needed(targets["per_run"], confidence)
        stats = {
            "false_alarm_per_run": st.rate_block(runs_bad, len(ff), confidence),
            "false_alarm_per_checked_sample": st.rate_block(ff_fa, ff_chk, confidence),
            "detection": {"events": det, "trials": n_f, "rate": det / n_f if n_f else None,
                          f"lower{cl}": st.cp_lower(det, n_f, confidence)},
            "isolation": {"events": iso, "trials": n_f, "rate": iso / n_f if n_f else None,
                          f"lower{cl}": st.cp_lower(iso, n_f, confidence)},
            "latency_cycles": st.percentiles(lat),
            "latency_cycles_by_fault": {k: st.percentiles(v) for k, v in sorted(lat_kind.items())},
            "needed": {
                "per_checked_sample": {"target": targets["per_sample"], "fault_free_samples": n_samp,
                                       "checked_samples_per_run": mean_chk,
                                       "fault_free_runs": math.ceil(n_samp / mean_chk) if mean_chk else None},
                "per_run": {"target": targets["per_run"], "fault_free_runs": n_runs},
                "note": f"with no false alarm at all; n = ceil(ln(1 - {confidence:g}) / ln(1 - target))"},
        }
        pm = {
            "runs": len(ran), "runs_checked_too_little": len(short),
            "samples_checked": sum(r["modes"][m]["checked_all"] for r in ran),
            "samples": sum(r["modes"][m]["samples"] for r in ran),
            "samples_unchecked_unexpected": sum(r["modes"][m]["unchecked_unexpected"] for r in ran),
            "runs_with_unexpected_unchecked": sum(1 for r in ran if r["modes"][m]["unchecked_unexpected"]),
            "failed_runs": [r["name"] for r in short[:20]],
            "fault_free_runs": len(ff), "false_alarm_count_fault_free": ff_fa, "checked_samples_fault_free": ff_chk,
            "false_alarm_rate_fault_free": ff_fa / ff_chk if ff_chk else None,
            f"false_alarm_rate_fault_free_upper{cl}": stats["false_alarm_per_checked_sample"][f"upper{cl}"],
            "cycles_fault_free": ff_cyc, "false_alarms_per_cycle_fault_free": ff_fa / ff_cyc if ff_cyc else None,
            "fault_free_runs_with_false_alarm": runs_fa, "fault_free_runs_failed": runs_bad,
            f"false_alarm_per_run_upper{cl}": stats["false_alarm_per_run"][f"upper{cl}"],
            "false_alarm_count_all": fa,
            "false_detections": fdet, "worst_ratio_fault_free": worst[0] if worst else None,
            "worst_ratio_run": worst[1] if worst else None, "worst_ratio_per_joint": worst_j,
            "first_false_alarm": first_fa,
            "fault_runs": len(fr), "faults": n_f, "detected": det, "detection_rate": det / n_f if n_f else None,
            f"detection_rate_lower{cl}": stats["detection"][f"lower{cl}"],
            "isolated_correctly": iso, "isolation_rate": iso / n_f if n_f else None,
            "latency_p50": _pct(lat, 50), "latency_p90": _pct(lat, 90), "latency_p99": _pct(lat, 99),
            "latency_max": max(lat) if lat else None,
            "jerk_max": max(jerk) if jerk else None, "runs_jerk_bound_exceeded": jviol,
            "runs_jerk_bound_unchecked": jnone,
            "jerk_ratio_max": max(jratio) if jratio else None,
            "secondary_alarms": sec, "fault_runs_with_secondary_alarm": sec_runs,
            "diverged_runs": sum(1 for r in ran if r["modes"][m]["diverged"]),
            "fault_free_samples_needed": n_samp,
            "fault_free_runs_needed": stats["needed"]["per_checked_sample"]["fault_free_runs"],
            "statistics": stats,
        }
        if mdd:
            pm["mdd"] = {f"{x['kind']}:{x['sensor']}:j{x['joint']}": x["mdd"] for x in mdd if x["mode"] == m}
        out["per_mode"][m] = pm
    if mdd:
        out["mdd"] = mdd
    return out


#: default target false-alarm rates whose required sample sizes the summary states
TARGETS = {"per_sample": 1e-6, "per_run": 1e-3}


def _fmt(v, kind="g"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return f"{v:,}" if kind == "n" else str(v)
    if kind == "pct":
        return f"{100 * v:.1f}%"
    if kind == "pct2":
        return f"{100 * v:.2f}%"
    if kind == "e":
        return f"{v:.2e}"
    return f"{v:.4g}"


def table(summary: dict) -> str:
    """Plain-text side-by-side table of a summary."""
    modes = summary["modes"]
    cl = round(summary.get("confidence", st.CONFIDENCE) * 100)
    tg = summary.get("targets", TARGETS)
    rows = [
        ("sensor samples checked (all runs)", "samples_checked", "n"),
        ("runs that checked too little (failed)", "runs_checked_too_little", "g"),
        ("checked samples, fault-free runs", "checked_samples_fault_free", "n"),
        ("fault-free runs", "fault_free_runs", "g"),
        ("false alarms (fault-free, count)", "false_alarm_count_fault_free", "g"),
        ("false alarms per cycle (all joints)", "false_alarms_per_cycle_fault_free", "e"),
        ("false alarms per checked sample", "false_alarm_rate_fault_free", "e"),
        (f"  {cl}% upper bound (exact)", f"false_alarm_rate_fault_free_upper{cl}", "e"),
        ("fault-free runs with a false alarm", "fault_free_runs_with_false_alarm", "g"),
        ("  ... or that checked too little (failed)", "fault_free_runs_failed", "g"),
        (f"  P(failed fault-free run), {cl}% upper", f"false_alarm_per_run_upper{cl}", "e"),
        (f"fault-free samples needed for < {tg['per_sample']:g}/sample", "fault_free_samples_needed", "n"),
        ("  = fault-free runs of this length", "fault_free_runs_needed", "n"),
        ("false detections (all runs)", "false_detections", "g"),
        ("worst |residual|/bound, fault-free", "worst_ratio_fault_free", "g"),
        ("fault runs", "fault_runs", "g"),
        ("detection rate", "detection_rate", "pct"),
        (f"  {cl}% lower bound (exact)", f"detection_rate_lower{cl}", "pct"),
        ("correct isolation rate", "isolation_rate", "pct"),
        ("latency p50 [cycles]", "latency_p50", "g"),
        ("latency p90 [cycles]", "latency_p90", "g"),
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
    plants = summary.get("plants") or {}
    lines.append(f"plant: {', '.join(f'{k} ({v} monitor runs)' for k, v in sorted(plants.items())) or '-'}; "
                 f"bounds one-sided {cl}% Clopper-Pearson; a run checking < {summary.get('min_checked', 0):g} of "
                 "its samples is a failed run, not a clean one")
    return "\n".join(lines)


RUNS_CSV_HEADER = ("index,group,name,mode,false_alarms,checked,false_detections,detected_cycle,latency_cycles,"
                   "isolated_sensor,isolation_correct,checked_share,checked_too_little,plant,error")


def _csv_num(v) -> str:
    return "" if v is None else repr(v) if isinstance(v, float) else str(v)


def write_outputs(out_dir, summary: dict, results: list[dict], meta: dict, plots: bool = True) -> list[str]:
    """summary.json, summary.txt, runs.csv (all deterministic for the campaign's configuration) and the plots."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(rp._jsonable({"meta": meta, **summary}), indent=2) + "\n")
    (out / "summary.txt").write_text(table(summary) + "\n")
    mc = summary.get("min_checked", rp.MIN_CHECKED)
    with open(out / "runs.csv", "w") as f:
        f.write(RUNS_CSV_HEADER + "\n")
        for r in results:
            for m, x in r["modes"].items():
                fl = x["faults"][0] if x["faults"] else {}
                f.write(f"{r['index']},{r['group']},{r['name']},{m},{x['false_alarm_count']},{x['checked']},"
                        f"{x['false_detections']},{_csv_num(fl.get('detected_cycle'))},"
                        f"{_csv_num(fl.get('latency_cycles'))},{fl.get('isolated_sensor', '') or ''},"
                        f"{fl.get('isolation_correct', '')},{_csv_num(x['checked_share'])},"
                        f"{checked_too_little(x, mc)},{x['plant']},\n")
            if r["error"]:
                f.write(f"{r['index']},{r['group']},{r['name']},,,,,,,,,,,,\"{r['error']}\"\n")
    drawn = []
    if plots:
        from . import plots as pt

        drawn = pt.campaign_plots(summary, results, out)
    return drawn


# ---------------------------------------------------------------------------------------------------- driver
class CampaignIncomplete(RuntimeError):
    """Some tasks could not be run (workers lost); what finished is stored, ``--resume DIR`` runs the rest."""


@dataclass
class Campaign:
    """A full campaign definition (CLI: thmb-harness campaign)."""

    base: str | None = None
    robot: str | None = None           # overrides the base scenario's robot (--robot); stored in base_data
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
    min_checked: float = rp.MIN_CHECKED
    targets: dict = field(default_factory=lambda: dict(TARGETS))
    confidence: float = st.CONFIDENCE
    base_data: dict | None = None      # the base scenario as data (Scenario.to_dict); set from ``base`` at run time

    # ------------------------------------------------------------------------------------------ definition
    #: fields that define the results (stored in campaign.json and every chunk); ``jobs`` is how, not what
    DEFINING = ("duration_s", "trajectories", "gains", "vertices", "random_draws", "fault_kinds", "fault_sensors",
                "fault_joints", "fault_times", "fault_draws", "fault_sizes", "fault_substitution", "modes", "mdd",
                "mdd_times", "seed", "min_checked", "targets", "confidence", "base_data")

    def resolved(self) -> "Campaign":
        """This campaign with the base scenario read into ``base_data`` (what the stored configuration holds)."""
        if self.base_data is not None:
            return self
        s = load_scenario(self.base, robot=self.robot) if self.base else \
            parse_scenario({}, name="campaign", robot=self.robot)
        c = Campaign(**{k: getattr(self, k) for k in self.__dataclass_fields__})
        c.base_data = json.loads(json.dumps(rp._jsonable(s.to_dict())))
        return c

    def to_dict(self) -> dict:
        c = self.resolved()
        d = {k: getattr(c, k) for k in self.DEFINING}
        d["fault_sizes"] = {f"{sn}:{kd}": v for (sn, kd), v in c.fault_sizes.items()}
        d["base"] = self.base
        return json.loads(json.dumps(rp._jsonable(d)))

    @classmethod
    def from_dict(cls, d: dict, jobs: int | None = None) -> "Campaign":
        kw = {k: d[k] for k in cls.DEFINING if k in d}
        for k in ("trajectories", "vertices", "fault_kinds", "fault_sensors", "fault_joints", "fault_times",
                  "modes", "mdd_times"):
            if k in kw:
                kw[k] = tuple(tuple(x) if isinstance(x, list) else x for x in kw[k])
        kw["gains"] = tuple(tuple(g) for g in kw.get("gains", ()))
        kw["fault_sizes"] = {tuple(k.split(":")): v for k, v in kw.get("fault_sizes", {}).items()}
        return cls(base=d.get("base"), jobs=jobs, **kw)

    def _base(self, duration_s: float) -> Scenario:
        s = scenario_from_dict(self.resolved().base_data)
        return s.with_changes(duration_s=duration_s, faults=[], expect=s.expect.__class__())

    def job_list(self) -> list[Job]:
        base = self._base(self.duration_s)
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

    def mdd_list(self) -> list[MddTask]:
        if not self.mdd:
            return []
        base = self._base(max(self.duration_s, max(self.mdd_times) + 0.6))
        base = base.with_changes(param_error="random", param_seed=self.seed, substitution=self.fault_substitution)
        return mdd_tasks(base, self.modes, list(self.mdd_times))

    def tasks(self) -> list:
        """Every task of the campaign, index i at position i: the closed-loop jobs, then the bisections."""
        return list(self.job_list()) + list(self.mdd_list())

    # ------------------------------------------------------------------------------------------ running
    def run(self, out_dir=None, progress: bool = True, backend=None, resume: bool = False,
            chunk_runs: int | None = None, chunk_s: float = 5.0, plots: bool = True) -> dict:
        """Runs the campaign (the tasks not yet stored in out_dir, with ``resume``) on ``backend`` (default: the
        local pool of ``jobs`` processes); returns {summary, results, meta, info}. With out_dir, finished tasks go
        to Parquet chunks as they finish (every chunk_runs tasks, default tasks/50 within 10..1000, or chunk_s
        seconds, whichever comes first) and the outputs
        are written at the end. Raises CampaignIncomplete when tasks could not be run (the rest is stored)."""
        from .backends import LocalPool
        from .campaign_store import Store

        t0 = time.perf_counter()
        me = self.resolved()
        tasks = me.tasks()
        n_jobs = sum(1 for t in tasks if isinstance(t, Job))
        config = {"campaign": me.to_dict(), "tasks": len(tasks), "runs": n_jobs, "bisections": len(tasks) - n_jobs,
                  "thmb_version": __version__}
        texts: dict[int, str] = {}
        store = None
        info = {"resumed_from": 0, "ran": 0}
        if out_dir is not None:
            store = Store(out_dir)
            store.lock()
            if resume:
                stored = store.open()
                if stored.get("campaign") != config["campaign"] or stored.get("tasks") != len(tasks):
                    store.unlock()
                    raise ValueError(f"{out_dir}: the stored configuration does not give the same tasks")
                rows, _ = store.load()
                texts = {i: r["result"] for i, r in rows.items()}
                info["resumed_from"] = len(texts)
            else:
                store.create(config)
        backend = backend or LocalPool(self.jobs)
        todo = [(i, t) for i, t in enumerate(tasks) if i not in texts]
        bar = _bar(len(tasks), "campaign", progress, initial=len(texts))
        buf = []
        last = [time.monotonic()]
        every = chunk_runs or max(10, min(1000, len(tasks) // 50))

        def flush():
            if store is not None and buf:
                store.write_chunk(buf)
            buf.clear()
            last[0] = time.monotonic()

        def done(i, payload, worker):
            if i in texts:                          # a task reported twice (never expected): keep the first
                return
            text, wall = payload
            texts[i] = text
            info["ran"] += 1
            if store is not None:
                r = json.loads(text)
                kind = "run" if isinstance(tasks[i], Job) else "mdd"
                buf.append({"task": i, "kind": kind, "name": r.get("name", f"mdd-{r.get('mode')}-{r.get('kind')}-"
                                                                    f"{r.get('sensor')}-j{r.get('joint')}"),
                            "group": r.get("group", "bisection"), "error": r.get("error") or r.get("note"),
                            "result": text, "wall_s": float(wall), "worker": worker})
                if len(buf) >= every or time.monotonic() - last[0] >= chunk_s:
                    flush()
            if bar:
                bar.update(1)

        try:
            left = backend.run(run_batch, todo, done)
            flush()
        finally:
            if bar:
                bar.close()
            if store is not None:
                flush()
                store.unlock()
        if left:
            raise CampaignIncomplete(f"{len(left)} of {len(tasks)} tasks could not be run (worker processes lost); "
                                     f"the {len(texts)} finished ones are stored: thmb-harness campaign --resume "
                                     f"{out_dir}" if out_dir else f"{len(left)} tasks could not be run")
        results = [json.loads(texts[i]) for i in range(n_jobs)]
        mdd = [json.loads(texts[i]) for i in range(n_jobs, len(tasks))] or None
        summary = summarize(results, self.modes, mdd, self.min_checked, self.targets, self.confidence)
        meta = {"seed": self.seed, "jobs": n_jobs, "tasks": len(tasks), "duration_s": self.duration_s,
                "trajectories": list(self.trajectories), "gains": [list(g) for g in self.gains],
                "vertices": len(self.vertices), "random_draws": self.random_draws,
                "fault_times": list(self.fault_times),
                "cycles_simulated": sum(r["modes"][self.modes[0]]["cycles"] for r in results
                                        if self.modes[0] in r["modes"])}
        info.update(backend.describe(), wall_s=time.perf_counter() - t0, tasks=len(tasks))
        if out_dir is not None:
            info["plots"] = write_outputs(out_dir, summary, results, meta, plots)
            _append_session(Path(out_dir) / "run-info.json", info)
        return {"summary": summary, "results": results, "meta": meta, "info": info}


def _append_session(path: Path, info: dict) -> None:
    """run-info.json: the wall-clock side of the campaign (back end, workers, wall time), one entry per session."""
    try:
        d = json.loads(path.read_text()) if path.exists() else {"sessions": []}
    except (OSError, ValueError):
        d = {"sessions": []}
    d["sessions"].append(rp._jsonable(info))
    path.write_text(json.dumps(d, indent=2) + "\n")

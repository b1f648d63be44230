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


class ParamDraws:
    """The parameter draws of a campaign as a lazy sequence of (label, plant changes): the requested vertices, then
    n_random seeded interior draws. Built on demand, so a sweep of 10^6 draws costs no memory."""

    def __init__(self, n_random: int, vertices, seed: int):
        self.vertices, self.n_random, self.seed = tuple(int(v) for v in vertices), int(n_random), int(seed)

    def __len__(self) -> int:
        return len(self.vertices) + self.n_random

    def __iter__(self):
        for v in self.vertices:
            yield f"v{v}", {"param_error": "vertex", "vertex": v}
        for i in range(self.n_random):
            yield f"r{i}", {"param_error": "random", "param_seed": int(self.seed * 100003 + i)}


def param_draws(n_random: int, vertices, seed: int) -> list[tuple[str, dict]]:
    """[(label, plant changes)]: the requested vertices then n_random seeded interior draws."""
    return list(ParamDraws(n_random, vertices, seed))


def iter_fault_free_jobs(base: Scenario, trajectories, gains, draws, modes, start=0, noise_seed=0):
    """The fault-free jobs one at a time (draws: any re-iterable of (label, changes), e.g. ParamDraws)."""
    i = start
    for tname in trajectories:
        tt = tname if isinstance(tname, tuple) else (tname, 0.0)
        for kp, kd in gains:
            for label, ch in draws:
                s = base.with_changes(trajectory=trajectory_table(*tt, robot=base.robot), kp=np.full(base.nj, float(kp)),
                                      kd=np.full(base.nj, float(kd)), noise_seed=int(noise_seed * 7919 + i), **ch)
                s.name = f"ff-{tt[0]}-kd{kd:g}-{label}"
                yield Job(i, "fault-free", s, tuple(modes), {"trajectory": tt[0], "kp": kp, "kd": kd, "params": label})
                i += 1


def fault_free_jobs(base: Scenario, trajectories, gains, draws, modes, start=0, noise_seed=0) -> list[Job]:
    return list(iter_fault_free_jobs(base, trajectories, gains, draws, modes, start, noise_seed))


def iter_fault_jobs(base: Scenario, trajectories, gains, faults, times, draws, modes, start=0, noise_seed=0,
                    substitution: bool = True):
    """The fault jobs one at a time. faults: list of dicts (joint, sensor, kind, size, ...) without onset_s;
    times: onset times [s]."""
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
                        yield Job(i, "fault", s, tuple(modes),
                                  {"trajectory": tt[0], "kp": kp, "kd": kd, "params": label,
                                   "joint": f["joint"], "sensor": f["sensor"], "kind": f["kind"],
                                   "size": f.get("size"), "onset_s": t_on})
                        i += 1


def fault_jobs(base: Scenario, trajectories, gains, faults, times, draws, modes, start=0, noise_seed=0,
               substitution: bool = True) -> list[Job]:
    return list(iter_fault_jobs(base, trajectories, gains, faults, times, draws, modes, start, noise_seed,
                                substitution))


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
def checked_too_little(x: dict, min_checked: float) -> bool:
    """A run (one mode's compact result) whose monitor checked less than min_checked of its samples."""
    return x.get("checked_share") is None or x["checked_share"] < min_checked


def _worst_ratio(mr: dict):
    vals = [v for s in mr for v in mr[s] if v is not None]
    return max(vals) if vals else None


class _ModeTotals:
    """The running totals of one monitor mode over the runs added so far (what the summary needs of them)."""

    def __init__(self):
        self.runs = self.short = self.ff = self.fr = 0
        self.short_names: list = []
        self.fa = self.ff_fa = self.ff_chk = self.ff_cyc = self.runs_fa = self.runs_bad = self.fdet = 0
        self.worst = None                            # (ratio, run name): the first run with the largest ratio
        self.worst_j = {"encoder": [], "tacho": []}
        self.nj = 0
        self.n_f = self.det = self.iso = 0
        self.lat = st.Histogram()
        self.lat_kind: dict = {}                     # "sensor:kind" -> Histogram (fault runs)
        self.first_fa_ff = self.first_fa_fr = None
        self.jerk = self.jratio = None
        self.jviol = self.jnone = self.sec = self.sec_runs = 0
        self.checked_all = self.samples = self.unexpected = self.runs_unexpected = self.diverged = 0


def _running_max(cur, v):
    """max() over a sequence, one item at a time: the first of equal maxima stays."""
    return v if cur is None or v > cur else cur


class Summary:
    """The per-mode summary of a campaign, accumulated one run at a time (:meth:`add`, in task order) in memory that
    does not grow with the number of runs: counts, sums, maxima, the first false alarm and the worst ratio, and the
    latencies as histograms (exact percentiles, :class:`stats.Histogram`). Only the names of failed runs (the first
    20) and the error messages are kept as lists. :meth:`result` gives what :func:`summarize` gives for the list
    of the same runs."""

    def __init__(self, modes, min_checked: float = rp.MIN_CHECKED, targets: dict | None = None,
                 confidence: float = st.CONFIDENCE):
        self.modes = tuple(modes)
        self.min_checked, self.confidence = min_checked, confidence
        self.targets = dict(TARGETS, **(targets or {}))
        self.errors: list = []
        self.plants: dict = {}
        self.per_mode = {m: _ModeTotals() for m in self.modes}

    def add(self, r: dict) -> None:
        """One job result (run_job's dict)."""
        if r["error"]:
            self.errors.append(r["name"] + ": " + r["error"])
        for x in r["modes"].values():
            self.plants[x["plant"]] = self.plants.get(x["plant"], 0) + 1
        for m in self.modes:
            if m in r["modes"]:
                self._add_mode(self.per_mode[m], r, r["modes"][m])

    def _add_mode(self, t: _ModeTotals, r: dict, x: dict) -> None:
        t.runs += 1
        short = checked_too_little(x, self.min_checked)
        if short:
            t.short += 1
            if len(t.short_names) < 20:
                t.short_names.append(r["name"])
        t.fa += x["false_alarm_count"]
        t.fdet += x["false_detections"]
        group = r["group"]
        if group == "fault-free":
            t.ff += 1
            t.ff_fa += x["false_alarm_count"]
            t.ff_chk += x["checked"]
            t.ff_cyc += x["cycles"]
            t.runs_fa += x["false_alarm_count"] > 0
            # a fault-free run is clean only if it had no false alarm and its monitor checked enough of it
            t.runs_bad += x["false_alarm_count"] > 0 or short
            mr = x["max_ratio"]
            w = _worst_ratio(mr)
            if w is not None and (t.worst is None or w > t.worst[0]):
                t.worst = (w, r["name"])
            for sensor, vals in mr.items():
                wj = t.worst_j[sensor]
                t.nj = max(t.nj, len(vals))
                wj.extend([None] * (len(vals) - len(wj)))
                for j, v in enumerate(vals):
                    if v is not None and (wj[j] is None or v > wj[j]):
                        wj[j] = v
            if x["first_false_alarm"] and t.first_fa_ff is None:
                t.first_fa_ff = dict(x["first_false_alarm"], run=r["name"])
        elif group == "fault":
            t.fr += 1
            if x["first_false_alarm"] and t.first_fa_fr is None:
                t.first_fa_fr = dict(x["first_false_alarm"], run=r["name"])
            for f in x["faults"]:
                t.n_f += 1
                lk = t.lat_kind.setdefault(f"{f['sensor']}:{f['kind']}", st.Histogram())
                if f["detected_cycle"] is not None:
                    t.det += 1
                    t.lat.add(f["latency_cycles"])
                    lk.add(f["latency_cycles"])
                if f["isolation_correct"]:
                    t.iso += 1
            t.sec += x["secondary_alarms"]
            t.sec_runs += bool(x["secondary_alarms"] or x["secondary_detections"])
        t.jerk = _running_max(t.jerk, max(x["jerk_max"]))
        t.jviol += x["jerk_ok"] is False
        t.jnone += x["jerk_ok"] is None
        for v in x["jerk_ratio"]:
            if v is not None:
                t.jratio = _running_max(t.jratio, v)
        t.checked_all += x["checked_all"]
        t.samples += x["samples"]
        t.unexpected += x["unchecked_unexpected"]
        t.runs_unexpected += bool(x["unchecked_unexpected"])
        t.diverged += bool(x["diverged"])

    def latencies(self) -> dict:
        """{mode: {"sensor:kind": Histogram}} of the detected faults' latencies (the plots draw them)."""
        return {m: dict(t.lat_kind) for m, t in self.per_mode.items()}

    def result(self, mdd: list[dict] | None = None) -> dict:
        confidence, targets = self.confidence, self.targets
        cl = round(confidence * 100)
        out = {"modes": list(self.modes), "per_mode": {}, "errors": list(self.errors), "confidence": confidence,
               "min_checked": self.min_checked, "targets": targets, "plants": dict(self.plants)}
        for m in self.modes:
            t = self.per_mode[m]
            worst, n_f, det, iso = t.worst, t.n_f, t.det, t.iso
            worst_j = {k: v + [None] * (t.nj - len(v)) for k, v in t.worst_j.items()}
            first_fa = t.first_fa_ff if t.first_fa_ff is not None else t.first_fa_fr
            mean_chk = t.ff_chk / t.ff if t.ff else None
            n_samp = st.samples_needed(targets["per_sample"], confidence)
            n_runs = st.samples_needed(targets["per_run"], confidence)
            stats = {
                "false_alarm_per_run": st.rate_block(t.runs_bad, t.ff, confidence),
                "false_alarm_per_checked_sample": st.rate_block(t.ff_fa, t.ff_chk, confidence),
                "detection": {"events": det, "trials": n_f, "rate": det / n_f if n_f else None,
                              f"lower{cl}": st.cp_lower(det, n_f, confidence)},
                "isolation": {"events": iso, "trials": n_f, "rate": iso / n_f if n_f else None,
                              f"lower{cl}": st.cp_lower(iso, n_f, confidence)},
                "latency_cycles": t.lat.summary(),
                "latency_cycles_by_fault": {k: h.summary() for k, h in sorted(t.lat_kind.items())},
                "needed": {
                    "per_checked_sample": {"target": targets["per_sample"], "fault_free_samples": n_samp,
                                           "checked_samples_per_run": mean_chk,
                                           "fault_free_runs": math.ceil(n_samp / mean_chk) if mean_chk else None},
                    "per_run": {"target": targets["per_run"], "fault_free_runs": n_runs},
                    "note": f"with no false alarm at all; n = ceil(ln(1 - {confidence:g}) / ln(1 - target))"},
            }
            pm = {
                "runs": t.runs, "runs_checked_too_little": t.short,
                "samples_checked": t.checked_all, "samples": t.samples,
                "samples_unchecked_unexpected": t.unexpected, "runs_with_unexpected_unchecked": t.runs_unexpected,
                "failed_runs": list(t.short_names),
                "fault_free_runs": t.ff, "false_alarm_count_fault_free": t.ff_fa,
                "checked_samples_fault_free": t.ff_chk,
                "false_alarm_rate_fault_free": t.ff_fa / t.ff_chk if t.ff_chk else None,
                f"false_alarm_rate_fault_free_upper{cl}": stats["false_alarm_per_checked_sample"][f"upper{cl}"],
                "cycles_fault_free": t.ff_cyc,
                "false_alarms_per_cycle_fault_free": t.ff_fa / t.ff_cyc if t.ff_cyc else None,
                "fault_free_runs_with_false_alarm": t.runs_fa, "fault_free_runs_failed": t.runs_bad,
                f"false_alarm_per_run_upper{cl}": stats["false_alarm_per_run"][f"upper{cl}"],
                "false_alarm_count_all": t.fa,
                "false_detections": t.fdet, "worst_ratio_fault_free": worst[0] if worst else None,
                "worst_ratio_run": worst[1] if worst else None, "worst_ratio_per_joint": worst_j,
                "first_false_alarm": first_fa,
                "fault_runs": t.fr, "faults": n_f, "detected": det, "detection_rate": det / n_f if n_f else None,
                f"detection_rate_lower{cl}": stats["detection"][f"lower{cl}"],
                "isolated_correctly": iso, "isolation_rate": iso / n_f if n_f else None,
                "latency_p50": t.lat.percentile(50), "latency_p90": t.lat.percentile(90),
                "latency_p99": t.lat.percentile(99), "latency_max": t.lat.max(),
                "jerk_max": t.jerk, "runs_jerk_bound_exceeded": t.jviol, "runs_jerk_bound_unchecked": t.jnone,
                "jerk_ratio_max": t.jratio,
                "secondary_alarms": t.sec, "fault_runs_with_secondary_alarm": t.sec_runs,
                "diverged_runs": t.diverged,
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


def summarize(results, modes, mdd: list[dict] | None = None, min_checked: float = rp.MIN_CHECKED,
              targets: dict | None = None, confidence: float = st.CONFIDENCE) -> dict:
    """Per-mode summary of job results (and bisection results), with exact confidence bounds.

    A run whose monitor checked less than ``min_checked`` of its samples (isolated and start-up samples excepted;
    report.coverage) is a failed run: it is counted and named, and in the per-run false-alarm statistic a
    fault-free run counts as clean only with no false alarm and enough samples checked (a run that checked too
    little counts as an event, like a false alarm). Ratios and "holds" figures are taken over checked samples
    only (None where there were none).
    targets: {"per_sample": p, "per_run": p} target false-alarm rates; the summary states how many fault-free
    samples / runs with no false alarm would show them at ``confidence``.
    ``results`` may be any iterable (a generator reading a campaign's chunks): it is consumed once, one run at a
    time (:class:`Summary`)."""
    acc = Summary(modes, min_checked, targets, confidence)
    for r in results:
        acc.add(r)
    return acc.result(mdd)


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


def csv_lines(r: dict, min_checked: float) -> str:
    """The runs.csv lines of one job result (one per mode, and one for an error)."""
    lines = []
    for m, x in r["modes"].items():
        fl = x["faults"][0] if x["faults"] else {}
        lines.append(f"{r['index']},{r['group']},{r['name']},{m},{x['false_alarm_count']},{x['checked']},"
                     f"{x['false_detections']},{_csv_num(fl.get('detected_cycle'))},"
                     f"{_csv_num(fl.get('latency_cycles'))},{fl.get('isolated_sensor', '') or ''},"
                     f"{fl.get('isolation_correct', '')},{_csv_num(x['checked_share'])},"
                     f"{checked_too_little(x, min_checked)},{x['plant']},\n")
    if r["error"]:
        lines.append(f"{r['index']},{r['group']},{r['name']},,,,,,,,,,,,\"{r['error']}\"\n")
    return "".join(lines)


def read_back(ordered, n_jobs: int, summary: Summary, csv=None, results: list | None = None) -> dict:
    """Feeds a campaign's results, (task index, result JSON text) in task order, one at a time to ``summary``
    (and to runs.csv lines written to the open file ``csv``, and to the list ``results`` where given); the
    bisection results are collected. Returns {tasks, mdd, cycles_simulated}."""
    mdd, cycles, count = [], 0, 0
    first = summary.modes[0] if summary.modes else None
    for i, text in ordered:
        count += 1
        r = json.loads(text)
        if i >= n_jobs:
            mdd.append(r)
            continue
        summary.add(r)
        if first in r["modes"]:
            cycles += r["modes"][first]["cycles"]
        if csv is not None:
            csv.write(csv_lines(r, summary.min_checked))
        if results is not None:
            results.append(r)
    return {"tasks": count, "mdd": mdd, "cycles_simulated": cycles}


def write_outputs(out_dir, summary: dict, meta: dict, latencies: dict | None = None, plots: bool = True) -> list[str]:
    """summary.json and summary.txt (deterministic for the campaign's configuration) and the plots (runs.csv is
    written by the read-back pass, read_back)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(rp._jsonable({"meta": meta, **summary}), indent=2) + "\n")
    (out / "summary.txt").write_text(table(summary) + "\n")
    drawn = []
    if plots:
        from . import plots as pt

        drawn = pt.campaign_plots(summary, latencies or {}, out)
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

    def _sweep(self):
        """(base scenario, fault-free draws, faults, fault times, fault draws) of the closed-loop jobs."""
        faults = []
        for kind in self.fault_kinds:
            for sensor in self.fault_sensors:
                for j in self.fault_joints:
                    f = {"joint": j, "sensor": sensor, "kind": kind}
                    if (sensor, kind) in self.fault_sizes:
                        f["size"] = self.fault_sizes[(sensor, kind)]
                    faults.append(f)
        return (self._base(self.duration_s), ParamDraws(self.random_draws, self.vertices, self.seed), faults,
                [t for t in self.fault_times if t < self.duration_s], ParamDraws(self.fault_draws, (), self.seed + 1))

    def iter_jobs(self):
        """The closed-loop jobs one at a time, index i at position i (fault-free, then fault runs)."""
        base, draws, faults, times, fdraws = self._sweep()
        yield from iter_fault_free_jobs(base, self.trajectories, self.gains, draws, self.modes, noise_seed=self.seed)
        n_ff = len(self.trajectories) * len(self.gains) * len(draws)
        yield from iter_fault_jobs(base, self.trajectories, self.gains, faults, times, fdraws, self.modes, start=n_ff,
                                   noise_seed=self.seed, substitution=self.fault_substitution)

    def job_list(self) -> list[Job]:
        return list(self.iter_jobs())

    def task_counts(self) -> tuple[int, int]:
        """(closed-loop jobs, bisections), without building the jobs."""
        _, draws, faults, times, fdraws = self._sweep()
        per = len(self.trajectories) * len(self.gains)
        return per * len(draws) + per * len(faults) * len(times) * len(fdraws), len(self.mdd_list())

    def iter_tasks(self):
        """Every task of the campaign one at a time, index i at position i: the closed-loop jobs, then the
        bisections (the driver never holds the whole list)."""
        yield from self.iter_jobs()
        yield from self.mdd_list()

    def mdd_list(self) -> list[MddTask]:
        if not self.mdd:
            return []
        base = self._base(max(self.duration_s, max(self.mdd_times) + 0.6))
        base = base.with_changes(param_error="random", param_seed=self.seed, substitution=self.fault_substitution)
        return mdd_tasks(base, self.modes, list(self.mdd_times))

    def tasks(self) -> list:
        """Every task of the campaign as a list, index i at position i (small campaigns; see iter_tasks)."""
        return list(self.iter_tasks())

    # ------------------------------------------------------------------------------------------ running
    def run(self, out_dir=None, progress: bool = True, backend=None, resume: bool = False,
            chunk_runs: int | None = None, chunk_s: float = 5.0, plots: bool = True,
            keep_results: bool | None = None) -> dict:
        """Runs the campaign (the tasks not yet stored in out_dir, with ``resume``) on ``backend`` (default: the
        local pool of ``jobs`` processes); returns {summary, results, meta, info}. With out_dir, finished tasks go
        to Parquet chunks as they finish (every chunk_runs tasks, default tasks/50 within 10..1000, or chunk_s
        seconds, whichever comes first); at the end the chunks are read back in task order, one run at a time,
        into the summary and runs.csv, so the driver's memory does not grow with the number of runs (the tasks
        too are built one batch at a time). Without out_dir the results are kept in memory. ``results`` (the job
        results in task order) is filled only with keep_results (default: without out_dir).
        Raises CampaignIncomplete when tasks could not be run (the rest is stored)."""
        from .backends import LocalPool
        from .campaign_store import Store, StoreError

        t0 = time.perf_counter()
        me = self.resolved()
        n_jobs, n_mdd = me.task_counts()
        n = n_jobs + n_mdd
        config = {"campaign": me.to_dict(), "tasks": n, "runs": n_jobs, "bisections": n_mdd,
                  "thmb_version": __version__}
        keep = out_dir is None if keep_results is None else keep_results
        finished = np.zeros(n, dtype=bool)
        texts: dict[int, str] | None = {} if out_dir is None else None
        store = None
        info = {"resumed_from": 0, "ran": 0}
        if out_dir is not None:
            store = Store(out_dir)
            store.lock()
            try:
                if resume:
                    stored = store.open()
                    if stored.get("campaign") != config["campaign"] or stored.get("tasks") != n:
                        raise ValueError(f"{out_dir}: the stored configuration does not give the same tasks")
                    finished = store.index(n).done
                    info["resumed_from"] = int(finished.sum())
                else:
                    store.create(config)
            except BaseException:
                store.unlock()
                raise
        backend = backend or LocalPool(self.jobs)
        todo = ((i, t) for i, t in enumerate(me.iter_tasks()) if not finished[i])
        bar = _bar(n, "campaign", progress, initial=info["resumed_from"])
        buf = []
        last = [time.monotonic()]
        every = chunk_runs or max(10, min(1000, n // 50))

        def flush():
            if store is not None and buf:
                store.write_chunk(buf)
            buf.clear()
            last[0] = time.monotonic()

        def done(i, payload, worker):
            if finished[i]:                         # a task reported twice (never expected): keep the first
                return
            finished[i] = True
            text, wall = payload
            info["ran"] += 1
            if texts is not None:
                texts[i] = text
            else:
                r = json.loads(text)
                buf.append({"task": i, "kind": "run" if i < n_jobs else "mdd",
                            "name": r.get("name", f"mdd-{r.get('mode')}-{r.get('kind')}-{r.get('sensor')}-"
                                                  f"j{r.get('joint')}"),
                            "group": r.get("group", "bisection"), "error": r.get("error") or r.get("note"),
                            "result": text, "wall_s": float(wall), "worker": worker})
                if len(buf) >= every or time.monotonic() - last[0] >= chunk_s:
                    flush()
            if bar:
                bar.update(1)

        try:
            left = backend.run(run_batch, todo, done, n=n - info["resumed_from"])
            flush()
        finally:
            if bar:
                bar.close()
            if store is not None:
                flush()
                store.unlock()
        if left:
            raise CampaignIncomplete(f"{len(left)} of {n} tasks could not be run (worker processes lost); "
                                     f"the {int(finished.sum())} finished ones are stored: thmb-harness campaign "
                                     f"--resume {out_dir}" if out_dir else f"{len(left)} tasks could not be run")
        acc = Summary(self.modes, self.min_checked, self.targets, self.confidence)
        results = [] if keep else None
        if store is not None:
            index = store.index(n)
            if index.count != n:
                raise StoreError(f"{out_dir}: {n - index.count} finished tasks are missing from the chunks")
            tmp = Path(out_dir) / ".runs.csv.tmp"
            with open(tmp, "w") as csv:
                csv.write(RUNS_CSV_HEADER + "\n")
                back = read_back(((r["task"], r["result"]) for r in store.rows(index)), n_jobs, acc, csv, results)
            tmp.replace(Path(out_dir) / "runs.csv")
        else:
            back = read_back(((i, texts[i]) for i in range(n)), n_jobs, acc, None, results)
        summary = acc.result(back["mdd"] or None)
        meta = {"seed": self.seed, "jobs": n_jobs, "tasks": n, "duration_s": self.duration_s,
                "trajectories": list(self.trajectories), "gains": [list(g) for g in self.gains],
                "vertices": len(self.vertices), "random_draws": self.random_draws,
                "fault_times": list(self.fault_times), "cycles_simulated": back["cycles_simulated"]}
        info.update(backend.describe(), wall_s=time.perf_counter() - t0, tasks=n)
        if out_dir is not None:
            info["plots"] = write_outputs(out_dir, summary, meta, acc.latencies(), plots)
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

"""thmb-harness bench-campaign [--runs N] [--workers W] [--repeat R] (make bench-campaign)"""
from __future__ import annotations

import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path


def add_subparser(sub):
    p = sub.add_parser("bench-campaign", help="campaign throughput per core, local pool and Dask (make bench-campaign)",
                       description="Measure a campaign's throughput: the single-run speed on one core (the runs "
                       "one after the other in this process), then the same runs as a campaign on the local "
                       "process pool and on a Dask LocalCluster of --workers processes (results to Parquet chunks, "
                       "as a real campaign). Prints runs/s, runs/s per core, the parallel efficiency (runs/s / "
                       "(workers x single-core runs/s)) and the time of a 1e6-run campaign on N workers worked out "
                       "from them. Medians of --repeat rounds, the three measurements interleaved in each round.")
    p.add_argument("--runs", type=int, default=48, help="closed-loop runs per measurement (default 48)")
    p.add_argument("--duration", type=float, default=1.0, help="seconds simulated per run (default 1.0)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    p.add_argument("--repeat", type=int, default=3, help="rounds; medians are reported (default 3)")
    p.add_argument("--out", default="out/bench-campaign.json", help="figures as JSON (default out/bench-campaign.json)")
    p.set_defaults(func=_bench)


def bench_campaign(n_runs: int, workers: int, duration_s: float = 1.0):
    """(Campaign, its tasks): a default-like mix of fault-free runs (3 trajectories x 2 gains x random draws) and
    fault runs (7 kinds x 2 sensors on joint 1), cut to n_runs, no bisection."""
    from ..campaign import Campaign

    c = Campaign(duration_s=duration_s, random_draws=max(1, n_runs), fault_joints=(1,), fault_times=(0.3,),
                 mdd=False, seed=11, jobs=workers)
    tasks = c.tasks()
    ff = [t for t in tasks if t.group == "fault-free"]
    fr = [t for t in tasks if t.group == "fault"]
    k = min(len(fr), n_runs // 4)
    return c, ff[:n_runs - k] + fr[:k]


class _Fixed:
    """A campaign whose task list is given (the benchmark's mix)."""

    def __init__(self, c, tasks):
        self.c, self.t = c, tasks

    def run(self, out_dir, backend):
        c = self.c.resolved()
        c.iter_tasks = lambda: iter(self.t)
        c.task_counts = lambda: (len(self.t), 0)
        t0 = time.perf_counter()
        c.run(out_dir=out_dir, progress=False, backend=backend, plots=False)
        return time.perf_counter() - t0


def _bench(args) -> int:
    from ..backends import DaskBackend, LocalPool
    from ..campaign import run_batch
    from ..plant import simlib

    w = args.workers or os.cpu_count() or 1
    c, tasks = bench_campaign(args.runs, w, args.duration)
    c = c.resolved()
    n = len(tasks)
    cycles = sum(t.scenario.n_steps for t in tasks)
    plant = "cpp" if simlib() is not None else "python"
    load0 = os.getloadavg()[0]
    print(f"bench-campaign: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, python "
          f"{platform.python_version()}, {plant} plant; {n} runs of {args.duration:g} s ({cycles} cycles, "
          f"{sum(1 for t in tasks if t.group == 'fault')} fault runs), 3 monitor modes each; {w} workers; "
          f"medians of {args.repeat} rounds; load average {load0:.1f} (other jobs on the cores lower "
          "the parallel figures)", flush=True)
    run_batch(tasks[:1])                                   # load the libraries in this (forking) process
    t0 = time.perf_counter()
    dask = DaskBackend(workers=w)
    dask.start()
    dask.run(run_batch, [(i, tasks[0]) for i in range(w)], lambda *a: None, batch=1)   # workers import + load
    dask_start = time.perf_counter() - t0
    dask_procs = _dask_processes(dask)
    meas = {"single": [], "local": [], "dask": []}
    fixed = _Fixed(c, tasks)
    try:
        with tempfile.TemporaryDirectory(prefix="thmb-bench-") as tmp:
            warm = _Fixed(c, tasks[:2 * w])                # one-time costs out of the rounds: scipy, pyarrow imports
            warm.run(Path(tmp) / "warm-local", LocalPool(w))
            warm.run(Path(tmp) / "warm-dask", dask)
            for r in range(args.repeat):
                # one core: every run one after the other in one forked worker, away from this process's Dask
                # client and scheduler threads (whose CPU would otherwise count as the runs')
                meas["single"].append(_timed(lambda: LocalPool(2).run(run_batch, list(enumerate(tasks)),
                                                                      lambda *a: None, batch=n), own=False))
                meas["local"].append(_timed(lambda: fixed.run(Path(tmp) / f"local{r}", LocalPool(w))))
                meas["dask"].append(_timed(lambda: fixed.run(Path(tmp) / f"dask{r}", dask), dask_procs))
                print(f"  round {r + 1}: " + ", ".join(f"{k} {v[-1][0]:.2f} s wall / {v[-1][1]:.2f} s CPU"
                                                      for k, v in meas.items()), flush=True)
    finally:
        dask.close()
    t1 = statistics.median(m[0] for m in meas["single"])
    c1 = statistics.median(m[1] for m in meas["single"])
    r1, r1c = n / t1, n / c1
    res = {"runs": n, "duration_s": args.duration, "cycles": cycles, "workers": w, "plant": plant,
           "repeat": args.repeat, "cores": os.cpu_count(), "load_average_start": load0,
           "single_core": {"wall_s": t1, "cpu_s": c1, "runs_per_s": r1, "runs_per_cpu_s": r1c, "s_per_run": c1 / n,
                           "cycles_per_cpu_s": cycles / c1},
           "dask_startup_s": dask_start, "backends": {}}
    print(f"  single core: {r1:.2f} runs/s wall, {r1c:.2f} runs per CPU second ({1000 * c1 / n:.0f} ms CPU per run, "
          f"{cycles / c1:,.0f} simulated cycles per CPU second)")
    for name in ("local", "dask"):
        t = statistics.median(m[0] for m in meas[name])
        cpu = statistics.median(m[1] for m in meas[name])
        rate = n / t
        eff = rate / (w * r1)
        ceff = c1 / cpu
        res["backends"][name] = {"wall_s": t, "cpu_s": cpu, "runs_per_s": rate, "runs_per_s_per_core": rate / w,
                                 "efficiency_wall": eff, "efficiency_cpu": ceff, "rounds": meas[name]}
        print(f"  {name:<5} {w} workers: {rate:.2f} runs/s = {rate / w:.2f} runs/s per core; parallel efficiency "
              f"{100 * eff:.0f} % by the wall clock (runs/s / ({w} x single-core runs/s)), {100 * ceff:.0f} % by "
              f"CPU time (single-core CPU / all CPU the campaign used: driver, scheduler, workers)")
    res["load_average_end"] = os.getloadavg()[0]
    print(f"  dask LocalCluster start + first task per worker: {dask_start:.1f} s (not in the figures above); "
          f"load average at the end {res['load_average_end']:.1f}")
    ceff = res["backends"]["dask"]["efficiency_cpu"]
    res["projection_1e6_runs_s"] = {}
    lines = []
    for nw in (2, 16, 64, 256, 1024):
        t = 1e6 / (nw * r1c * ceff)
        res["projection_1e6_runs_s"][str(nw)] = t
        lines.append(f"{nw} {_dur(t)}")
    print(f"  1e6 runs of {args.duration:g} s on N dedicated Dask workers = 1e6 / (N x {r1c:.2f} runs per CPU second "
          f"x {100 * ceff:.0f} % CPU efficiency): N = " + ", ".join(lines))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2) + "\n")
    print(f"  wrote {out}")
    return 0


def _dask_processes(dask) -> list:
    """The cluster's worker processes and their nannies (psutil), whose CPU time the campaign uses."""
    import psutil

    procs = []
    for pid in dask.client.run(os.getpid).values():
        p = psutil.Process(pid)
        procs.append(p)
        if p.parent() is not None and p.parent().pid != os.getpid():
            procs.append(p.parent())
    return procs


def _cpu(procs, own: bool = True) -> float:
    t = os.times()
    cpu = t.children_user + t.children_system                      # reaped children (the pool's workers)
    return cpu + (time.process_time() if own else 0.0) + sum(sum(p.cpu_times()[:2]) for p in procs)


def _timed(fn, procs=(), own: bool = True) -> tuple[float, float]:
    """(wall s, CPU s of the reaped children, procs and, with own, this process) of fn()."""
    c0, t0 = _cpu(procs, own), time.perf_counter()
    fn()
    return time.perf_counter() - t0, _cpu(procs, own) - c0


def _dur(s: float) -> str:
    if s >= 86400:
        return f"{s / 86400:.1f} d"
    if s >= 3600:
        return f"{s / 3600:.1f} h"
    return f"{s / 60:.0f} min"

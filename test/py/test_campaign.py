"""Campaigns: deterministic for a seed, parallel == serial, summary table, bisection of the detectable size."""
import json

from thmb_host import campaign as cp


def small(seed=3, jobs=None):
    return cp.Campaign(duration_s=0.3, trajectories=("paper", ("minjerk", 0.2)), gains=((400.0, 40.0),),
                       vertices=(0, 511), random_draws=2, fault_kinds=("stuck", "bias"), fault_sensors=("encoder",),
                       fault_joints=(1,), fault_times=(0.15,), mdd=False, seed=seed, jobs=jobs)


def strip(res):
    """The deterministic part of a campaign result (no wall-clock figures)."""
    return json.dumps([{k: v for k, v in r.items() if k != "wall_s"} for r in res["results"]], sort_keys=True,
                      default=str) + json.dumps(res["summary"], sort_keys=True, default=str)


def test_job_list_is_the_cross_product():
    jl = small().job_list()
    assert small().task_counts() == (len(jl), 0) and len(small(jobs=1).tasks()) == len(jl)
    ff = [j for j in jl if j.group == "fault-free"]
    fr = [j for j in jl if j.group == "fault"]
    assert len(ff) == 2 * 1 * (2 + 2) and len(fr) == 2 * 1 * 2 * 1 * 1
    assert [j.index for j in jl] == list(range(len(jl)))
    assert all(j.scenario.substitution for j in fr) and not any(j.scenario.substitution for j in ff)


def test_deterministic_for_a_seed_and_parallel_equals_serial():
    a = small(seed=3, jobs=2).run(progress=False)
    b = small(seed=3, jobs=1).run(progress=False)
    c = small(seed=4, jobs=2).run(progress=False)
    assert strip(a) == strip(b)
    assert strip(a) != strip(c)
    assert not a["summary"]["errors"]


def test_summary_and_outputs(tmp_path):
    res = small().run(out_dir=tmp_path, progress=False, keep_results=True)
    s = res["summary"]
    assert set(s["per_mode"]) == {"box", "paper-l2", "fixed"}
    box = s["per_mode"]["box"]
    assert box["fault_free_runs"] == 8 and box["faults"] == 4
    ff = [r for r in res["results"] if r["group"] == "fault-free"]
    assert box["false_alarm_count_fault_free"] == sum(r["modes"]["box"]["false_alarm_count"] for r in ff)
    assert box["fault_free_runs_with_false_alarm"] == sum(1 for r in ff if r["modes"]["box"]["false_alarm_count"])
    lat = [f["latency_cycles"] for r in res["results"] for f in r["modes"]["box"]["faults"]
           if f["latency_cycles"] is not None]
    assert box["detected"] == len(lat) and box["latency_max"] == max(lat)
    t = (tmp_path / "summary.txt").read_text()
    assert "false alarms per checked sample" in t and "latency p99" in t
    js = json.loads((tmp_path / "summary.json").read_text())
    assert js["meta"]["seed"] == 3 and js["per_mode"]["box"]["latency_max"] is not None
    assert len((tmp_path / "runs.csv").read_text().splitlines()) == 1 + 3 * len(res["results"])


def test_bisection_brackets_the_detectable_bias():
    base = cp.base_scenario(None, 0.5).with_changes(substitution=True)
    t = cp.MddTask("box", 1, "encoder", "bias", base, (0.2,), 20, 1e-6, 1e-1, rel_tol=0.2)
    r = cp.run_mdd(t)
    assert r["note"] is None and r["mdd"] is not None
    lo, hi = r["bracket"]
    assert hi / lo <= 1.2 + 1e-9 and lo < hi
    assert cp._detected_all(t, hi)[0] and not cp._detected_all(t, lo)[0]

"""Campaigns past one process: the Dask back end gives the local pool's results bit for bit, results go to Parquet
chunks as they finish, a campaign whose driver is SIGKILLed midway is finished by --resume with nothing lost or
run twice, a lost local worker is replaced, the summary's exact confidence bounds, runs that checked too little."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pyarrow.parquet as pq
import pytest

from thmb_host import campaign as cp
from thmb_host import stats
from thmb_host.backends import DaskBackend, LocalPool
from thmb_host.campaign_store import Store, StoreError
from thmb_host.cli import main

REPO = Path(__file__).resolve().parents[2]
# a small campaign: 3 trajectories x 6 parameter draws fault-free + 2 faults x 3 trajectories (24 runs x 3 modes)
SMALL = ["--duration", "0.3", "--trajectories", "paper,minjerk@0.2,multisine", "--gains", "400:40", "--vertices",
         "0,511", "--random", "4", "--faults", "stuck,bias", "--sensors", "encoder", "--joints", "1",
         "--fault-times", "0.15", "--no-mdd", "--seed", "5", "--no-progress", "--no-plots"]
N_TASKS = 3 * 6 + 2 * 3


def small(**kw):
    return cp.Campaign(duration_s=0.3, trajectories=("paper", ("minjerk", 0.2)), gains=((400.0, 40.0),),
                       vertices=(0, 511), random_draws=1, fault_kinds=("stuck",), fault_sensors=("encoder",),
                       fault_joints=(1,), fault_times=(0.15,), mdd=False, seed=7, **kw)


def outputs(d: Path) -> tuple[str, str]:
    return (d / "runs.csv").read_text(), (d / "summary.json").read_text()


def stored(d: Path) -> dict:
    st = Store(d)
    st.open()
    return st.load()[0]


def harness(*args, **kw):
    env = dict(os.environ)
    return subprocess.Popen([sys.executable, "-m", "thmb_host.cli", *args], env=env, cwd=REPO,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _alive(p) -> bool:
    try:
        return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def test_dask_local_cluster_equals_local_pool(tmp_path):
    a, b = tmp_path / "local", tmp_path / "dask"
    ra = small().run(out_dir=a, progress=False, backend=LocalPool(2), plots=False, keep_results=True)
    with DaskBackend(workers=2) as be:
        rb = small().run(out_dir=b, progress=False, backend=be, plots=False, keep_results=True)
    assert rb["info"]["backend"] == "dask" and rb["info"]["workers"] == 2
    assert outputs(a) == outputs(b)                      # the same runs.csv rows and summary.json, byte for byte
    assert ra["results"] == rb["results"] and not ra["summary"]["errors"]
    # every task ran in a worker process of the cluster, not in this one (each loaded libthmb.so and the plant)
    workers = {r["worker"] for r in stored(b).values()}
    assert workers and all(not w.endswith(f":{os.getpid()}") for w in workers)
    assert ra["summary"]["plants"] == rb["summary"]["plants"]


def test_chunks_carry_the_configuration_and_seed(tmp_path):
    small().run(out_dir=tmp_path, progress=False, backend=LocalPool(1), chunk_runs=2, plots=False)
    files = sorted((tmp_path / "chunks").glob("chunk-*.parquet"))
    n = len(small().tasks())
    assert len(files) == math.ceil(n / 2)
    t = pq.read_table(files[0])
    meta = t.schema.metadata
    cfg = json.loads(meta[b"thmb.campaign"])
    assert cfg == json.loads((tmp_path / "campaign.json").read_text()) and meta[b"thmb.seed"] == b"7"
    assert cfg["campaign"]["seed"] == 7 and cfg["tasks"] == n and cfg["campaign"]["base_data"]["trajectory"]
    assert t.column_names[:6] == ["task", "kind", "name", "group", "error", "result"]
    # a chunk of another campaign in the directory is refused, not mixed in
    other = tmp_path / "other"
    small(min_checked=0.5).run(out_dir=other, progress=False, backend=LocalPool(1), plots=False)
    os.link(next((other / "chunks").glob("*.parquet")), tmp_path / "chunks" / "chunk-999999.parquet")
    with pytest.raises(StoreError, match="another campaign"):
        stored(tmp_path)


def test_sigkill_midway_then_resume_equals_an_uninterrupted_run(tmp_path, capsys):
    ref, d = tmp_path / "ref", tmp_path / "killed"
    assert main(["campaign", *SMALL, "--jobs", "1", "--out", str(ref)]) == 0
    capsys.readouterr()
    p = harness("campaign", *SMALL, "--jobs", "2", "--chunk-runs", "1", "--out", str(d), start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while len(list((d / "chunks").glob("chunk-*.parquet"))) < 3:
            assert p.poll() is None, p.communicate()
            assert time.monotonic() < deadline
            time.sleep(0.01)
        kids = psutil.Process(p.pid).children(recursive=True)
        os.kill(p.pid, signal.SIGKILL)                    # the driver only: its workers must die with it
        p.wait(10)
    finally:
        if p.poll() is None:
            p.kill()
    psutil.wait_procs(kids, timeout=10)
    assert not any(_alive(k) for k in kids), "a worker outlived its driver"
    done = stored(d)
    assert 3 <= len(done) < N_TASKS, "the campaign was not killed midway"
    assert not (d / "summary.json").exists()
    # a plain rerun into the directory refuses to overwrite the unfinished campaign
    assert main(["campaign", *SMALL, "--out", str(d)]) == 2
    assert "--resume" in capsys.readouterr().err
    assert main(["campaign", "--resume", str(d), "--jobs", "2", "--no-progress", "--no-plots"]) == 0
    out = capsys.readouterr().out
    assert f"resumed: {len(done)} tasks were stored, {N_TASKS - len(done)} run now" in out
    after = stored(d)
    assert sorted(after) == list(range(N_TASKS))
    assert all(after[i] == done[i] for i in done)        # nothing stored was run again
    assert outputs(d) == outputs(ref)
    sessions = json.loads((d / "run-info.json").read_text())["sessions"]
    assert [s["ran"] for s in sessions] == [N_TASKS - len(done)]


def test_a_lost_local_worker_is_replaced(tmp_path, capsys):
    ref, d = tmp_path / "ref", tmp_path / "lost"
    assert main(["campaign", *SMALL, "--jobs", "1", "--out", str(ref)]) == 0
    capsys.readouterr()
    p = harness("campaign", *SMALL, "--jobs", "2", "--chunk-runs", "1", "--out", str(d))
    deadline = time.monotonic() + 120
    while not list((d / "chunks").glob("chunk-*.parquet")):
        assert p.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    kids = psutil.Process(p.pid).children()
    assert kids
    kids[0].kill()
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    assert "a worker process was lost" in err
    assert outputs(d) == outputs(ref)
    assert json.loads((d / "run-info.json").read_text())["sessions"][0]["pool_restarts"] >= 1


# ---------------------------------------------------------------------------------------------------- statistics
def test_exact_bounds():
    # zero events: the bound is 1 - alpha^(1/n), and n = ln(alpha)/ln(1-p) runs are needed for a target p
    for n in (1, 10, 4272, 10 ** 6):
        assert stats.cp_upper(0, n) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-9)
    assert stats.samples_needed(1e-6) == math.ceil(math.log(0.05) / math.log(1 - 1e-6)) == 2995731
    assert stats.samples_needed(1e-3) == 2995
    assert (1 - 1e-3) ** 2995 <= 0.05 < (1 - 1e-3) ** 2994
    # the exact bound with events: P(X <= k | n, U) = 0.05 and P(X >= k | n, L) = 0.05
    from scipy.stats import binom

    u, lo = stats.cp_upper(3, 100), stats.cp_lower(95, 100)
    assert binom.cdf(3, 100, u) == pytest.approx(0.05, rel=1e-6)
    assert binom.sf(94, 100, lo) == pytest.approx(0.05, rel=1e-6)
    assert stats.cp_lower(0, 5) == 0.0 and stats.cp_upper(5, 5) == 1.0 and stats.cp_upper(0, 0) is None


def test_summary_states_bounds_and_sample_sizes():
    res = small().run(progress=False)
    pm = res["summary"]["per_mode"]["box"]
    s = pm["statistics"]
    n_ff, chk = pm["fault_free_runs"], pm["checked_samples_fault_free"]
    assert s["false_alarm_per_run"] == {"events": 0, "trials": n_ff, "rate": 0.0, "upper95": stats.cp_upper(0, n_ff)}
    assert pm["fault_free_runs_failed"] == 0
    assert s["false_alarm_per_checked_sample"]["upper95"] == stats.cp_upper(pm["false_alarm_count_fault_free"], chk)
    assert s["detection"]["lower95"] == stats.cp_lower(pm["detected"], pm["faults"])
    assert s["latency_cycles"]["p50"] == pm["latency_p50"] and "encoder:stuck" in s["latency_cycles_by_fault"]
    need = s["needed"]["per_checked_sample"]
    assert need["fault_free_samples"] == 2995731
    assert need["fault_free_runs"] == math.ceil(2995731 / (chk / n_ff))
    assert "95% upper bound (exact)" in cp.table(res["summary"])


def test_a_run_that_checked_too_little_is_a_failed_run(tmp_path, capsys):
    """A base whose desired motion exceeds the monitor's acceleration limit: every step is refused
    (THMB_ERR_DESIRED), nothing is checked; the campaign counts those runs as failed, not as clean."""
    base = tmp_path / "slow-limit.toml"
    base.write_text("[monitor]\nqdd_limit = 0.5\n")
    rc = main(["campaign", "--base", str(base), "--duration", "0.2", "--trajectories", "paper", "--gains", "400:40",
               "--random", "2", "--faults", "none", "--no-mdd", "--modes", "box", "--no-progress", "--no-plots",
               "--jobs", "1", "--out", str(tmp_path / "c")])
    cap = capsys.readouterr()
    assert rc == 1
    js = json.loads((tmp_path / "c" / "summary.json").read_text())
    box = js["per_mode"]["box"]
    assert box["runs_checked_too_little"] == 2 and box["fault_free_runs"] == 2
    # not clean runs: in the per-run statistic each counts as a failed run, as a false alarm would
    assert box["fault_free_runs_with_false_alarm"] == 0 and box["fault_free_runs_failed"] == 2
    assert box["statistics"]["false_alarm_per_run"] == {"events": 2, "trials": 2, "rate": 1.0, "upper95": 1.0}
    assert "checked less than --min-checked" in cap.err and "unchecked for another reason than an isolation" in cap.err
    assert box["samples_checked"] < 0.9 * box["samples"] and box["runs_with_unexpected_unchecked"] == 2
    assert "sensor samples checked (all runs)" in cap.out
    rows = (tmp_path / "c" / "runs.csv").read_text().splitlines()
    assert all(r.split(",")[12] == "True" for r in rows[1:])

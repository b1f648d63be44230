"""The campaign driver's memory does not grow with the number of runs: the summary is accumulated one run at a
time (exact latency percentiles from histograms) and equals, byte for byte, the summary over the list of all results
that the driver computed before; the results are read back from the Parquet chunks a window at a time; the
driver's peak traced memory is the same for N and 4N runs."""
from __future__ import annotations

import json
import math
import tracemalloc

import numpy as np
import pytest

from thmb_host import campaign as cp
from thmb_host import report as rp
from thmb_host import stats as st
from thmb_host.backends import LocalPool
from thmb_host.campaign_store import Store


def _pct(a, q):
    return None if not a else float(np.percentile(np.asarray(a, dtype=float), q, method="higher"))


def _np_percentiles(values, qs=(50, 90, 99)) -> dict:
    a = np.asarray([v for v in values if v is not None], dtype=float)
    out = {"n": int(a.size)}
    for q in qs:
        out[f"p{q}"] = float(np.percentile(a, q, method="higher")) if a.size else None
    out["max"] = float(a.max()) if a.size else None
    return out


# ------------------------------------------------------------------------------ the oracle: main at 456fde2
def in_memory_summary(results: list[dict], modes, mdd: list[dict] | None = None, min_checked: float = rp.MIN_CHECKED,
                      targets: dict | None = None, confidence: float = st.CONFIDENCE) -> dict:
    """The summary over the list of all results (the driver's summary before it streamed)."""
    targets = dict(cp.TARGETS, **(targets or {}))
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
        short = [r for r in ran if cp.checked_too_little(r["modes"][m], min_checked)]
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
            w = cp._worst_ratio(mr)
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
            "latency_cycles": _np_percentiles(lat),
            "latency_cycles_by_fault": {k: _np_percentiles(v) for k, v in sorted(lat_kind.items())},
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




# ------------------------------------------------------------------------------------------------ the tests
def test_histogram_percentiles_are_numpys():
    rng = np.random.default_rng(1)
    for n in [*range(1, 300), 997, 1000, 1001, 4272, 100003]:
        a = rng.integers(-3, 900, n)
        h = st.Histogram()
        for v in a.tolist():
            h.add(v)
        assert h.n == n and h.max() == int(a.max())
        for q in (0, 1, 5, 10, 25, 50, 75, 90, 95, 99, 99.9, 100):
            assert h.percentile(q) == float(np.percentile(a.astype(float), q, method="higher")), (n, q)
    assert st.percentiles([]) == _np_percentiles([]) and st.percentiles([None, 4, 2]) == _np_percentiles([4, 2])


def _campaign(**kw):
    # fault-free and fault runs, three modes (FIXED raises false alarms: first false alarm, worst ratio > 1)
    return cp.Campaign(duration_s=0.3, trajectories=("paper", ("minjerk", 0.2), "multisine"), gains=((400.0, 40.0),),
                       vertices=(0, 511), random_draws=2, fault_kinds=("stuck", "bias", "drift"),
                       fault_sensors=("encoder", "tacho"), fault_joints=(1, 2), fault_times=(0.15,), mdd=False,
                       seed=5, **kw)


def test_streaming_summary_equals_the_in_memory_one(tmp_path):
    c = _campaign()
    res = c.run(out_dir=tmp_path, progress=False, backend=LocalPool(2), plots=False, chunk_runs=3)
    st_ = Store(tmp_path)
    st_.open()
    rows, _ = st_.load()
    results = [json.loads(rows[i]["result"]) for i in range(len(rows))]
    ref = in_memory_summary(results, c.modes, None, c.min_checked, c.targets, c.confidence)
    fixed = ref["per_mode"]["fixed"]
    assert fixed["false_alarm_count_all"] > 0 and fixed["first_false_alarm"] and fixed["latency_p99"] is not None
    js = json.loads((tmp_path / "summary.json").read_text())
    del js["meta"]
    assert json.dumps(js, indent=2) == json.dumps(rp._jsonable(ref), indent=2)      # the same bytes
    assert res["summary"] == ref and res["results"] is None
    # the API over a list, and the campaign without a directory (results in memory), give it too
    assert cp.summarize(results, c.modes) == ref
    mem = _campaign().run(progress=False, backend=LocalPool(2))
    assert mem["summary"] == ref and mem["results"] == results


def test_rows_read_back_in_task_order_a_window_at_a_time(tmp_path, monkeypatch):
    c = _campaign()
    c.run(out_dir=tmp_path, progress=False, backend=LocalPool(2), plots=False, chunk_runs=2)
    st_ = Store(tmp_path)
    st_.open()
    idx = st_.index()
    n = c.task_counts()[0]
    assert idx.count == n and len(idx.spans) == math.ceil(n / 2) and idx.duplicates == 0
    whole = [r["task"] for r in st_.rows(idx)]
    assert whole == list(range(n))
    assert [r["task"] for r in st_.rows(idx, window=3)] == whole
    assert [r["task"] for r in st_.rows(idx, start=5, stop=11, window=4)] == list(range(5, 11))


def _driver_peak(tmp_path, n_random: int) -> int:
    """Peak memory traced in the driver (Python objects and numpy buffers) while a campaign of n_random fault-free
    runs of 20 ms runs on 2 worker processes, writes its chunks and is read back into summary and runs.csv."""
    c = cp.Campaign(duration_s=0.02, trajectories=("paper",), gains=((400.0, 40.0),), random_draws=n_random,
                    fault_kinds=(), mdd=False, modes=("box", "fixed"), seed=2)
    c.resolved()
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        base = tracemalloc.get_traced_memory()[0]
        res = c.run(out_dir=tmp_path / f"n{n_random}", progress=False, backend=LocalPool(2), plots=False,
                    chunk_runs=8)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert res["summary"]["per_mode"]["box"]["fault_free_runs"] == n_random
    return peak


def test_driver_memory_does_not_grow_with_the_runs(tmp_path, monkeypatch):
    import thmb_host.backends as be

    monkeypatch.setattr(Store, "WINDOW", 32)          # read back 32 tasks at a time (1024 in a campaign)
    init = be._die_with_parent
    monkeypatch.setattr(be, "_die_with_parent", lambda: (tracemalloc.stop(), init()))   # trace the driver only
    _driver_peak(tmp_path, 150)                       # imports, one-time allocations and caches out of the figures
    # from 128 runs on 2 workers the batches have their largest size (8 tasks, 2 batches per worker in flight)
    small, large = _driver_peak(tmp_path, 150), _driver_peak(tmp_path, 600)
    print(f"driver peak: {small / 1e3:.0f} kB for 150 runs, {large / 1e3:.0f} kB for 600 runs")
    # the driver of main at 456fde2, which held every result (JSON text and parsed dict), peaked at 1.8 MB for 150
    # and 6.9 MB for 600 of these runs (11 kB per run); this one stays within the noise of when results arrive
    # (about +-40 kB; a few bytes per chunk of 8 runs for the chunk list)
    assert large - small < 300e3, f"the driver's peak grew by {(large - small) / 1e3:.0f} kB for 450 more runs"

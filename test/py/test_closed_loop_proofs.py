"""The monitor's closed-loop proofs (issue 4, "Proof"), on the simulated arm:

1. no false alarm: fault-free runs at all 512 parameter-box vertices plus >= 200 random interior draws, for the
   paper's sine and two other trajectories, with critically damped (Kp 400, Kd 40) and underdamped (Kp 400, Kd 10)
   gains: zero false alarms in BOX mode; PAPER_L2 and FIXED run on the same runs and their counts are printed;
2. detection: the paper's joint-1 encoder failure at 1.3 s is flagged on the first faulty sample (cycle 1301) and
   isolated to the encoder; every fault kind, on every sensor and joint, at the documented sizes
   (campaign.DEFAULT_FAULT_SIZES, docs/scenarios.md), is detected and isolated; latencies are printed;
3. tolerance: after an isolated encoder failure with substitution on, the tracking error stays bounded to the end;
4. the monitor's jerk assumption: the simulated plant's intra-step |d qdd/dt| never exceeds the monitor's per-step
   jerk bound (thmb_joint_out_t.jerk, which includes cfg.jerk_bound) in a healthy run;
5. realistic uncertainty (issue 14): the same fault-free sweep (512 vertices + 200 random draws x 3 trajectories x
   2 gain sets, BOX) with the monitor configured for +-20 % on every base parameter (dp_rel = 0.2, the plant drawn in
   that box) and for an unknown payload of 0..2.5 kg at the wrist centre (payload_max_kg = 2.5; the plant is the full
   Pinocchio arm with the mass added: 0 or 2.5 kg at the vertices, uniform in between for the random draws): zero
   false alarms; and the fault runs of proof 2 at +-20 %, with a 2.5 kg payload in the 0..2.5 kg box, and with the
   monitor told 2.3..2.7 kg (a grasp): every fault detected within the same windows and isolated to the right sensor
   (the slow tachometer faults of docs/method.md §17 counted, not asserted, in the first two).

Default (make test): 0.5 s fault-free runs, 512 vertices + 200 random draws (random draws start at a random phase
of the trajectory), 3 trajectories x 2 gain sets = 4272 runs, each fed to the three modes, on all cores; proof 5
runs 2 x 4272 more (BOX only) and 3 x 210 fault runs.
THMB_LONG=1 (make check-long): 2 s runs, 512 vertices + 1000 draws, more fault times.
Numbers are printed to the terminal and written to out/proofs/closed_loop_proofs.txt.
"""
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from thmb_host import campaign as cp
from thmb_host import report as rp
from thmb_host.runner import simulate
from thmb_host.scenario import load_scenario

LONG = bool(os.environ.get("THMB_LONG"))
FF_DURATION = 2.0 if LONG else 0.5
N_RANDOM = 1000 if LONG else 200
GAINS = ((400.0, 40.0), (400.0, 10.0))
TRAJECTORIES = ("paper", "multisine", "minjerk")
MODES = ("box", "paper-l2", "fixed")
FAULT_TIMES = (0.3, 1.05, 1.62) if LONG else (0.3, 1.05)      # 1.05 s: joint-1 velocity near zero
# detection windows [cycles] for the proof (documented in docs/scenarios.md): abrupt faults are expected at once,
# a drift needs its ramp to grow past the accumulated thresholds
WINDOW = {"stuck": 50, "zero": 5, "bias": 5, "gain": 100, "drift": 300, "noise": 50, "intermittent": 50}
OUT = Path(os.environ.get("THMB_OUT", Path(__file__).resolve().parents[2] / "out")) / "proofs"


_LINES: list[str] = []


def say(msg: str) -> None:
    """Print past pytest's capture (the numbers are the point); kept for out/proofs/closed_loop_proofs.txt."""
    sys.__stdout__.write(msg + "\n")
    sys.__stdout__.flush()
    _LINES.append(msg)


@pytest.fixture(scope="module", autouse=True)
def _proof_log():
    _LINES.clear()
    yield
    OUT.mkdir(parents=True, exist_ok=True)
    tmp = OUT / f".closed_loop_proofs.{os.getpid()}"
    tmp.write_text(f"# test_closed_loop_proofs.py, {'long' if LONG else 'default'} settings, "
                   f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n" + "\n".join(_LINES) + "\n")
    tmp.replace(OUT / ("closed_loop_proofs_long.txt" if LONG else "closed_loop_proofs.txt"))


def _t0_of(traj: str, rng) -> float:
    period = {"paper": 2 * math.pi / 1.5 * 4, "multisine": 20.0, "minjerk": 1.4}[traj]
    return float(rng.uniform(0.0, period))


@pytest.fixture(scope="module")
def fault_free():
    base = cp.base_scenario(None, FF_DURATION)
    jobs = []
    rng = np.random.default_rng(2024)
    verts = cp.param_draws(0, range(512), 0)
    for traj in TRAJECTORIES:
        jobs += cp.fault_free_jobs(base, [traj], GAINS, verts, MODES, start=len(jobs), noise_seed=1)
        for label, ch in cp.param_draws(N_RANDOM, (), 7):
            jobs += cp.fault_free_jobs(base, [(traj, _t0_of(traj, rng))], GAINS, [(label, ch)], MODES,
                                       start=len(jobs), noise_seed=1)
    t0 = time.perf_counter()
    res = cp.run_jobs(jobs, progress=False)
    wall = time.perf_counter() - t0
    summ = cp.summarize(res, MODES)
    cyc = sum(r["modes"]["box"]["cycles"] for r in res if "box" in r["modes"])
    say(f"[proof 1] {len(jobs)} fault-free runs ({len(TRAJECTORIES)} trajectories x {len(GAINS)} gain sets x "
        f"(512 vertices + {N_RANDOM} random draws)), {FF_DURATION:g} s each, {cyc} cycles per mode, "
        f"{wall:.0f} s wall on {os.cpu_count()} cores")
    for m in MODES:
        pm = summ["per_mode"][m]
        say(f"[proof 1]   {m:9s}: false alarms {pm['false_alarm_count_fault_free']} "
            f"(rate {pm['false_alarm_rate_fault_free']:.2e} per checked sample, "
            f"{pm['fault_free_runs_with_false_alarm']} runs), false detections {pm['false_detections']}, "
            f"worst |residual|/bound {pm['worst_ratio_fault_free']:.3f} ({pm['worst_ratio_run']})")
        if pm["first_false_alarm"]:
            say(f"[proof 1]     first: {json.dumps(rp._jsonable(pm['first_false_alarm']))}")
    OUT.mkdir(parents=True, exist_ok=True)
    tmp = OUT / f".ff.{os.getpid()}"
    tmp.write_text(json.dumps(rp._jsonable(summ), indent=1))
    tmp.replace(OUT / ("fault_free_summary_long.json" if LONG else "fault_free_summary.json"))
    return res, summ


def _offenders(res, mode, n=5):
    out = []
    for r in res:
        x = r["modes"].get(mode)
        if x and (x["false_alarm_count"] or x["false_detections"]):
            out.append(f"{r['name']}: {x['false_alarm_count']} alarms, first {x['first_false_alarm']}")
    return out[:n], len(out)


def test_fault_free_runs_complete(fault_free):
    res, summ = fault_free
    assert not summ["errors"], summ["errors"][:3]
    assert len(res) == len(TRAJECTORIES) * len(GAINS) * (512 + N_RANDOM)
    assert all(not r["modes"][m]["diverged"] for r in res for m in MODES)


def test_no_false_alarm_box(fault_free):
    """Proof 1: zero false alarms in BOX mode over every vertex and draw, both gain sets, three trajectories."""
    res, summ = fault_free
    box = summ["per_mode"]["box"]
    first, count = _offenders(res, "box")
    assert box["false_alarm_count_fault_free"] == 0 and box["false_detections"] == 0, \
        f"BOX false alarms in {count} runs, e.g. " + "; ".join(first)


def test_other_modes_counted(fault_free):
    """PAPER_L2 and FIXED ran on exactly the same runs; their counts are printed, not asserted zero."""
    res, summ = fault_free
    for m in ("paper-l2", "fixed"):
        pm = summ["per_mode"][m]
        assert pm["fault_free_runs"] == len(res)
        assert pm["checked_samples_fault_free"] > 0 and pm["false_alarm_count_fault_free"] >= 0


def test_jerk_assumption_holds(fault_free):
    """Proof 4: the plant's intra-step |d qdd/dt| stays below the monitor's per-step jerk bound (healthy runs)."""
    res, summ = fault_free
    bad = [(r["name"], r["modes"]["box"]["jerk_violation"]) for r in res if not r["modes"]["box"]["jerk_ok"]]
    jm = max(max(r["modes"]["box"]["jerk_max"]) for r in res)
    jr = max(max(r["modes"]["box"]["jerk_ratio"]) for r in res)
    say(f"[proof 4] max intra-step plant |d qdd/dt| {jm:.3g} rad/s^3; max plant jerk / monitor jerk bound {jr:.3g} "
        f"over {len(res)} runs; violations {len(bad)}")
    assert not bad, bad[:3]


# ------------------------------------------------------------------------------------------------ proof 2
def test_paper_encoder_failure_first_sample():
    """Proof 2a: the paper's joint-1 encoder failure at 1.3 s: flagged at 1.301 s (cycle 1301, the first faulty
    sample), isolated to the encoder, no false alarm before, in BOX (and reported for the other modes)."""
    s = load_scenario("paper-encoder-fault")
    sim = simulate(s, modes=list(MODES))
    lines = []
    for m in MODES:
        rep = rp.build_report(sim, m)
        f = rep["faults"][0]
        lines.append(f"{m}: detected cycle {f['detected_cycle']}, latency {f['latency_cycles']}, isolated "
                     f"{f['isolated_sensor']}, false alarms {rep['summary']['false_alarm_count']}")
        if m == "box":
            assert f["onset_cycle"] == 1301
            assert f["detected_cycle"] == 1301 and f["latency_cycles"] == 0
            assert f["first_exceedance_cycle"] == 1301
            assert f["isolated_sensor"] == "encoder" and f["isolated_cycle"] == 1301
            assert rep["summary"]["false_alarm_count"] == 0
    say("[proof 2] paper encoder failure at 1.3 s: " + "; ".join(lines))


def _fault_cases():
    cases = []
    for kind in ("stuck", "zero", "bias", "gain", "drift", "noise", "intermittent"):
        for sensor in ("encoder", "tacho"):
            for joint in (1, 2, 3):
                cases.append((kind, sensor, joint))
    return cases


@pytest.fixture(scope="module")
def fault_runs():
    base = cp.base_scenario(None, max(FAULT_TIMES) + 0.6)
    faults = []
    for kind, sensor, joint in _fault_cases():
        f = {"joint": joint, "sensor": sensor, "kind": kind}
        if (sensor, kind) in cp.DEFAULT_FAULT_SIZES:
            f["size"] = cp.DEFAULT_FAULT_SIZES[(sensor, kind)]
        faults.append(f)
    jobs = cp.fault_jobs(base, ["paper"], GAINS, faults, FAULT_TIMES, cp.param_draws(1, (), 11), MODES,
                         noise_seed=2, substitution=True)
    jobs += cp.fault_jobs(base, ["multisine"], GAINS[:1], faults, FAULT_TIMES[:1], cp.param_draws(1, (), 12), MODES,
                          start=len(jobs), noise_seed=3, substitution=True)
    t0 = time.perf_counter()
    res = cp.run_jobs(jobs, progress=False)
    summ = cp.summarize(res, MODES)
    say(f"[proof 2] {len(jobs)} fault runs (7 kinds x 2 sensors x 3 joints x gains x onset times "
        f"{', '.join(f'{t:g}' for t in FAULT_TIMES)} s, substitution on), {time.perf_counter() - t0:.0f} s wall")
    for m in MODES:
        pm = summ["per_mode"][m]
        say(f"[proof 2]   {m:9s}: detected {pm['detected']}/{pm['faults']}, isolated correctly "
            f"{pm['isolated_correctly']}, latency p50 {pm['latency_p50']} p99 {pm['latency_p99']} max "
            f"{pm['latency_max']} cycles, false alarms before onset {pm['false_alarm_count_all']}")
    by_kind = {}
    for r in res:
        f = r["modes"]["box"]["faults"][0] if r["modes"].get("box") else None
        if f and f["latency_cycles"] is not None:
            by_kind.setdefault(f"{f['kind']}/{f['sensor']}", []).append(f["latency_cycles"])
    say("[proof 2]   BOX latency max by kind/sensor [cycles]: " +
        ", ".join(f"{k} {max(v)}" for k, v in sorted(by_kind.items())))
    return res, summ


@pytest.mark.parametrize("kind,sensor,joint", _fault_cases(), ids=[f"{k}-{s}-j{j}" for k, s, j in _fault_cases()])
def test_fault_detected_and_isolated(fault_runs, kind, sensor, joint):
    """Proof 2b: each kind, sensor and joint, at the documented size, detected within its window and isolated."""
    res, _ = fault_runs
    mine = [r for r in res if r["labels"]["kind"] == kind and r["labels"]["sensor"] == sensor
            and r["labels"]["joint"] == joint]
    assert mine
    for r in mine:
        assert r["error"] is None, r["error"]
        x = r["modes"]["box"]
        f = x["faults"][0]
        assert x["false_alarm_count"] == 0, (r["name"], x["first_false_alarm"])
        assert f["detected_cycle"] is not None, r["name"]
        assert f["latency_cycles"] <= WINDOW[kind], (r["name"], f)
        if (kind, sensor) == ("drift", "encoder") and f["isolated_sensor"] in ("pending", "escalated"):
            # an encoder drift is a tachometer bias to the sensors: once the joint is flagged PENDING only the
            # dynamics (gravity and inertia at the drifted pose) tell them apart, which can take longer than this
            # run (docs/method.md section 17; the drift campaign, test_drift_campaign.py, measures it): never wrong
            continue
        assert f["isolation_correct"], (r["name"], f)


def test_dropout_is_not_a_fault():
    """An invalid (missing) sample is rejected, counted, and never raises a fault, in every mode."""
    s = load_scenario("paper-fault-free").with_changes(
        duration_s=1.0, faults=[{"joint": 2, "sensor": "encoder", "kind": "dropout", "onset_s": 0.4,
                                 "duration_s": 0.05},
                                {"joint": 3, "sensor": "tacho", "kind": "dropout", "onset_s": 0.6, "duration_s": 0.02}])
    sim = simulate(s, modes=list(MODES))
    for m in MODES:
        rep = rp.build_report(sim, m)
        iso = sim.monitors[m].out_raw["joint"]["isolation"]
        if m == "fixed":
            # the baseline does not know that the controller held stale values through the gap, so it may flag
            # the real tracking deviation that follows: reported, not asserted
            say(f"[proof 2] dropout (encoder j2 50 ms, tacho j3 20 ms): FIXED final isolation state "
                f"{[rp.ISO_NAMES[int(x)] or 'none' for x in iso[-1]]}")
            continue
        assert not iso.any(), m
        samp = sim.monitors[m].out_raw["joint"]["enc"]["sample"][:, 1]
        assert (samp[401:451] == 1).all(), m               # THMB_SAMPLE_INVALID
        assert rep["diag"]["rejected"][1] >= 70, m
        for ch in ("enc", "tach"):
            for fld in ("lo", "hi", "ratio"):
                assert np.isfinite(sim.monitors[m].out_raw["joint"][ch][fld]).all()


# ------------------------------------------------------------------------------------------------ proof 3
@pytest.mark.parametrize("joint,kind", [(1, "stuck"), (2, "stuck"), (3, "stuck"), (1, "zero"), (2, "bias")])
def test_tolerance_after_encoder_failure(joint, kind):
    """Proof 3: encoder failure at 0.7 s, substitution on, 3 s run (2.3 s on the integrated tachometer): isolated
    to the encoder, and the true tracking error stays below 1e-3 rad to the end without growing."""
    f = {"joint": joint, "sensor": "encoder", "kind": kind, "onset_s": 0.7}
    if kind == "bias":
        f["size"] = 2e-3
    s = load_scenario("encoder-tolerance").with_changes(faults=[f])
    sim = simulate(s)
    rep = rp.build_report(sim, "box")
    ff = rep["faults"][0]
    e = np.abs(sim.setup.des[:, 0:3] - sim.sim.x[:sim.n, 0:3])
    pre = e[:700].max()
    late = e[-500:, joint - 1].max()
    after = e[700:, joint - 1].max()
    say(f"[proof 3] j{joint} encoder {kind} at 0.7 s: isolated {ff['isolated_sensor']} at cycle "
        f"{ff['isolated_cycle']}; max |e| before {pre:.2e} rad, after {after:.2e}, last 0.5 s {late:.2e} rad")
    assert ff["isolation_correct"] and ff["latency_cycles"] is not None
    assert not rep["summary"]["diverged"]
    assert after < 1e-3
    assert late <= max(2.0 * e[700:1700, joint - 1].max(), 5 * pre)


# ------------------------------------------------------------------------------------------------ proof 5
#: the uncertainty set-ups of proof 5: the monitor's [monitor] changes, and the plant's payload per draw
REALISTIC = {
    "rel20": {"monitor": {"dp": 0.0, "dp_rel": 0.2}, "payload": False},
    "payload": {"monitor": {"payload_max_kg": 2.5}, "payload": True},
}


def _payload_of(label: str, rng) -> float:
    """0 or 2.5 kg at the vertices (by the parity of the vertex index: decorrelated from each parameter's sign),
    uniform in [0, 2.5] kg for the random draws."""
    if label.startswith("v"):
        return 2.5 * (bin(int(label[1:])).count("1") % 2)
    return float(rng.uniform(0.0, 2.5))


@pytest.fixture(scope="module", params=sorted(REALISTIC))
def realistic_ff(request):
    name = request.param
    spec = REALISTIC[name]
    base = cp.base_scenario(None, FF_DURATION).with_changes(monitor=spec["monitor"])
    jobs = []
    rng = np.random.default_rng(2025)
    prng = np.random.default_rng(31)

    def draws(lst):
        if not spec["payload"]:
            return lst
        return [(label, dict(ch, payload_kg=_payload_of(label, prng))) for label, ch in lst]

    verts = draws(cp.param_draws(0, range(512), 0))
    for traj in TRAJECTORIES:
        jobs += cp.fault_free_jobs(base, [traj], GAINS, verts, ("box",), start=len(jobs), noise_seed=1)
        for label, ch in draws(cp.param_draws(N_RANDOM, (), 7)):
            jobs += cp.fault_free_jobs(base, [(traj, _t0_of(traj, rng))], GAINS, [(label, ch)], ("box",),
                                       start=len(jobs), noise_seed=1)
    t0 = time.perf_counter()
    res = cp.run_jobs(jobs, progress=False)
    summ = cp.summarize(res, ("box",))
    pm = summ["per_mode"]["box"]
    say(f"[proof 5] {name}: {len(jobs)} fault-free runs (3 trajectories x 2 gain sets x (512 vertices + {N_RANDOM} "
        f"random draws)), monitor {spec['monitor']}{', plant payload 0 / 2.5 kg at the vertices, uniform between' if spec['payload'] else ''}, "
        f"{time.perf_counter() - t0:.0f} s wall: false alarms {pm['false_alarm_count_fault_free']}, false detections "
        f"{pm['false_detections']}, worst |residual|/bound {pm['worst_ratio_fault_free']:.3f} ({pm['worst_ratio_run']})")
    return name, res, summ


def test_realistic_no_false_alarm_box(realistic_ff):
    """Proof 5a: zero false alarms in BOX mode at +-20 % and with a 0..2.5 kg payload; no run refused or diverged,
    no unchecked stretch (model fallback) in any run."""
    name, res, summ = realistic_ff
    assert not summ["errors"], summ["errors"][:3]
    assert len(res) == len(TRAJECTORIES) * len(GAINS) * (512 + N_RANDOM)
    assert all(not r["modes"]["box"]["diverged"] for r in res)
    pm = summ["per_mode"]["box"]
    first, count = _offenders(res, "box")
    assert pm["false_alarm_count_fault_free"] == 0 and pm["false_detections"] == 0, \
        f"{name}: BOX false alarms in {count} runs, e.g. " + "; ".join(first)
    bad = [(r["name"], r["modes"]["box"]["jerk_violation"]) for r in res if not r["modes"]["box"]["jerk_ok"]]
    assert not bad, bad[:3]


#: the fault runs of proof 5b: the +-20 % box; the 0..2.5 kg box with the plant carrying 2.5 kg; and the same plant with
#: the monitor told the payload as after a grasp (2.3..2.7 kg)
REALISTIC_FAULTS = {
    "rel20": ({"dp": 0.0, "dp_rel": 0.2}, 0.0),
    "payload": ({"payload_max_kg": 2.5}, 2.5),
    "grasped": ({"payload_min_kg": 2.3, "payload_max_kg": 2.7}, 2.5),
}
#: tachometer faults that grow slowly against the wider velocity band of a realistic box (docs/method.md §17): their
#: isolation is counted and printed, not asserted, except in the "grasped" set-up (all asserted)
SLOW_TACHO = {("tacho", "stuck"), ("tacho", "drift"), ("tacho", "gain")}


@pytest.fixture(scope="module", params=sorted(REALISTIC_FAULTS))
def realistic_faults(request):
    name = request.param
    mon, plant_kg = REALISTIC_FAULTS[name]
    base = cp.base_scenario(None, max(FAULT_TIMES) + 0.6).with_changes(monitor=mon, payload_kg=plant_kg)
    faults = []
    for kind, sensor, joint in _fault_cases():
        f = {"joint": joint, "sensor": sensor, "kind": kind}
        if (sensor, kind) in cp.DEFAULT_FAULT_SIZES:
            f["size"] = cp.DEFAULT_FAULT_SIZES[(sensor, kind)]
        faults.append(f)
    jobs = cp.fault_jobs(base, ["paper"], GAINS, faults, FAULT_TIMES, cp.param_draws(1, (), 13), ("box",),
                         noise_seed=4, substitution=True)
    jobs += cp.fault_jobs(base, ["multisine"], GAINS[:1], faults, FAULT_TIMES[:1], cp.param_draws(1, (), 14), ("box",),
                          start=len(jobs), noise_seed=5, substitution=True)
    t0 = time.perf_counter()
    res = cp.run_jobs(jobs, progress=False)
    summ = cp.summarize(res, ("box",))
    pm = summ["per_mode"]["box"]
    by_kind = {}
    slow_wrong = []
    slow_open = []
    for r in res:
        f = r["modes"]["box"]["faults"][0] if r["modes"].get("box") else None
        if f and f["latency_cycles"] is not None:
            by_kind.setdefault(f"{f['kind']}/{f['sensor']}", []).append(f["latency_cycles"])
        if f and (f["sensor"], f["kind"]) in SLOW_TACHO and not f["isolation_correct"]:
            (slow_open if f["isolated_sensor"] in ("pending", "escalated") else slow_wrong).append(
                f"{r['name']} -> {f['isolated_sensor']}")
    nslow = sum(1 for r in res if (r["labels"]["sensor"], r["labels"]["kind"]) in SLOW_TACHO)
    say(f"[proof 5] {name}: {len(jobs)} fault runs, monitor {mon}, plant payload {plant_kg:g} kg, "
        f"{time.perf_counter() - t0:.0f} s wall: detected {pm['detected']}/{pm['faults']}, isolated correctly "
        f"{pm['isolated_correctly']}, latency p50 {pm['latency_p50']} p99 {pm['latency_p99']} max {pm['latency_max']} "
        f"cycles; max by kind/sensor: " + ", ".join(f"{k} {max(v)}" for k, v in sorted(by_kind.items())))
    undecided = [r["name"] for r in res if (r["labels"]["kind"], r["labels"]["sensor"]) == ("drift", "encoder")
                 and r["modes"].get("box") and r["modes"]["box"]["faults"][0]["isolated_sensor"] in ("pending",
                                                                                                  "escalated")]
    ndrift = sum(1 for r in res if (r["labels"]["kind"], r["labels"]["sensor"]) == ("drift", "encoder"))
    say(f"[proof 5] {name}: encoder drifts still undecided (pending or escalated, section 17) at the end of the run: "
        f"{len(undecided)} of {ndrift}")
    say(f"[proof 5] {name}: slow tachometer faults (stuck, drift, gain) isolated to the encoder instead: "
        f"{len(slow_wrong)} of {nslow}" + (f" ({'; '.join(slow_wrong[:4])}{' ...' if len(slow_wrong) > 4 else ''})"
                                           if slow_wrong else "")
        + f"; still undecided (pending or escalated) at the end of the run: {len(slow_open)} of {nslow}")
    return name, res


def test_realistic_faults_detected_and_isolated(realistic_faults):
    """Proof 5b: the campaign's fault kinds at +-20 % and with 2.5 kg: every one detected within its window with no
    false alarm before it, and isolated to the right sensor; the slow tachometer faults of docs/method.md §17 are
    held to that only when the monitor knows the payload to +-0.2 kg (counted and printed otherwise); an encoder drift
    may end undecided (pending or escalated: docs/method.md section 17), counted and printed, never isolated wrongly."""
    name, res = realistic_faults
    bad = []
    for r in res:
        x = r["modes"].get("box")
        if r["error"] is not None or x is None:
            bad.append((r["name"], r["error"]))
            continue
        f = x["faults"][0]
        kind = r["labels"]["kind"]
        slow = (r["labels"]["sensor"], kind) in SLOW_TACHO and name != "grasped"
        # an encoder drift flagged PENDING is decided by the dynamics (docs/method.md section 17), which can take
        # longer than this run: undecided (pending, escalated) is the documented safe state, a wrong sensor never
        undecided = (kind, r["labels"]["sensor"]) == ("drift", "encoder") and f["isolated_sensor"] in (
            "pending", "escalated")
        if (x["false_alarm_count"] or f["detected_cycle"] is None or f["latency_cycles"] > WINDOW[kind]
                or (not f["isolation_correct"] and not slow and not undecided)):
            bad.append((r["name"], f, x["first_false_alarm"]))
    assert not bad, f"{name}: {len(bad)} of {len(res)} fault runs fail, e.g. {bad[:3]}"

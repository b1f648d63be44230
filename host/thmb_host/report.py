"""Per-cycle CSV trace and the JSON run report (schema ``thmb-report/1``, documented in docs/report-schema.md).

Definitions used by the report (per monitor run):

* an **exceedance** is a (cycle, joint, sensor) whose channel was checked and whose ``tests`` bits are non-zero
  (the residual left the interval of at least one test);
* a **false alarm** is an exceedance while the system is healthy: at a cycle before the first fault onset of the run
  (any joint, any sensor; a fault-free run is healthy throughout);
* a **secondary alarm** is an exceedance, after a fault elsewhere, on a joint that has no fault of its own (yet):
  a consequence of the fault (coupling, or the arm leaving the monitor's assumptions when the controller keeps
  using a faulty sensor), counted separately;
* a **false detection** is a joint whose isolation state leaves NONE while the system is healthy (a **secondary
  detection**: on a joint without a fault of its own, after a fault elsewhere);
* a fault is **detected** by the first change of its joint's isolation state at or after its onset cycle (from
  NONE: the first cycle the state is not NONE; on a joint already PENDING or with a sensor isolated: the next
  event); ``latency_cycles = detected_cycle - onset_cycle`` (0 = flagged on the first faulty sample); it is
  **isolated** to the sensor(s) the state names at the first decision after that which names a sensor not named
  before the onset (ENCODER, TACHO or BOTH), and correctly so when those are all faulty then (BOTH is correct when
  both sensors are faulty); it is **declared before onset** when its own sensor was already named before it began
  (a false or earlier detection masked it: then it has no detection of its own). docs/report-schema.md lists the
  rules with the multi-fault cases.
"""
from __future__ import annotations

import json
import math
import platform
from pathlib import Path

import numpy as np

from . import __version__
from . import firmware as fw

SCHEMA = "thmb-report/1"
NJ = 3          # the default robot's; a trace or report has the joint count of its run
ISO_NAMES = {0: None, 1: "pending", 2: "encoder", 3: "tacho", 4: "both", 5: "escalated"}
#: sensors a thmb_isolation_t names as faulty
ISO_SENSORS = {0: frozenset(), 1: frozenset(), 2: frozenset({"encoder"}), 3: frozenset({"tacho"}),
               4: frozenset({"encoder", "tacho"}), 5: frozenset()}
MAX_LISTED = 1000  # false alarms listed individually (all are counted)


def _jn(j: int) -> str:
    return f"j{j + 1}"


class Trace:
    """Per-cycle arrays of one run (n cycles): desired, true, measured, errors, bounds, flags.

    ``columns()`` gives the CSV columns in order: scalar columns, then per-joint columns suffixed _j1.._jNJ (NJ: the
    robot's joints)."""

    PER_JOINT = ("q_des", "qd_des", "qdd_des", "q_true", "qd_true", "q_enc", "qd_tach", "enc_valid", "tach_valid",
                 "e_true", "ed_true", "tau", "v_cmd", "jerk_true",
                 "enc_residual", "enc_lo", "enc_hi", "enc_ratio", "enc_tests", "enc_sample", "enc_checked",
                 "enc_fault",
                 "tach_residual", "tach_lo", "tach_hi", "tach_ratio", "tach_tests", "tach_sample", "tach_checked",
                 "tach_fault",
                 "q_valid", "qd_valid", "q_unc", "qd_unc", "u", "f_bound", "jerk", "isolation", "lost")
    UNITS = {"t": "s", "q_des": "rad", "qd_des": "rad/s", "qdd_des": "rad/s^2", "q_true": "rad", "qd_true": "rad/s",
             "q_enc": "rad", "qd_tach": "rad/s", "e_true": "rad", "ed_true": "rad/s", "tau": "N*m",
             "v_cmd": "rad/s^2", "jerk_true": "rad/s^3", "f_bound": "rad/s^2", "jerk": "rad/s^3",
             "enc_residual": "rad", "enc_lo": "rad", "enc_hi": "rad",
             "tach_residual": "rad/s", "tach_lo": "rad/s", "tach_hi": "rad/s", "q_valid": "rad", "qd_valid": "rad/s",
             "q_unc": "rad", "qd_unc": "rad/s", "u": "rad/s^2"}

    def __init__(self, arrays: dict, mode: str):
        self.a = arrays
        self.mode = mode
        self.n = len(arrays["cycle"])
        self.nj = int(np.shape(arrays["q_des"])[1]) if np.ndim(arrays["q_des"]) == 2 else NJ

    def __getattr__(self, k):
        a = self.__dict__.get("a")
        if a is not None and k in a:
            return a[k]
        raise AttributeError(k)

    @classmethod
    def from_sim(cls, sim, mode: str) -> "Trace":
        n = sim.n
        S = sim.sim
        st = sim.setup
        mr = sim.monitors[mode]
        o = mr.out_raw[:n]
        jo = o["joint"]
        nj = S.nj
        a = {"cycle": np.arange(n), "t": st.t[:n], "status": mr.status[:n].astype(int),
             "flags": o["flags"].astype(np.int64)}
        a["q_des"], a["qd_des"], a["qdd_des"] = st.des[:n, 0:nj], st.des[:n, nj:2 * nj], st.des[:n, 2 * nj:3 * nj]
        a["q_true"], a["qd_true"] = S.x[:n, 0:nj], S.x[:n, nj:2 * nj]
        a["q_enc"] = sim.in_raw["q_enc"][:n].astype(float)
        a["qd_tach"] = sim.in_raw["qd_tach"][:n].astype(float)
        a["enc_valid"] = sim.in_raw["enc_valid"][:n].astype(int)
        a["tach_valid"] = sim.in_raw["tach_valid"][:n].astype(int)
        a["e_true"] = a["q_des"] - a["q_true"]
        a["ed_true"] = a["qd_des"] - a["qd_true"]
        a["tau"], a["v_cmd"], a["jerk_true"] = S.tau[:n], S.v_cmd[:n], S.jerk[:n]
        for ch in ("enc", "tach"):
            for f in ("residual", "lo", "hi", "ratio"):
                a[f"{ch}_{f}"] = jo[ch][f].astype(float)
            for f in ("tests", "sample", "checked", "fault"):
                a[f"{ch}_{f}"] = jo[ch][f].astype(int)
        for f in ("q_valid", "qd_valid", "q_unc", "qd_unc", "u", "f_bound", "jerk"):
            a[f] = jo[f].astype(float)
        a["isolation"] = jo["isolation"].astype(int)
        a["lost"] = jo["lost"].astype(int)
        return cls(a, mode)

    @classmethod
    def from_csv(cls, path, mode: str) -> "Trace":
        """A trace back from its CSV (as written by to_csv)."""
        cols = read_csv(path)
        a = {k: cols[k] for k in ("cycle", "t", "status", "flags")}
        nj = sum(1 for c in cols if c.startswith("q_des_j"))
        for name in cls.PER_JOINT:
            a[name] = np.column_stack([cols[f"{name}_{_jn(j)}"] for j in range(nj)])
        return cls(a, mode)

    def columns(self) -> dict:
        cols = {"cycle": self.a["cycle"], "t": self.a["t"], "status": self.a["status"], "flags": self.a["flags"]}
        for name in self.PER_JOINT:
            arr = self.a[name]
            for j in range(self.nj):
                cols[f"{name}_{_jn(j)}"] = arr[:, j]
        return cols

    def to_csv(self, path) -> None:
        cols = self.columns()
        names = list(cols)
        data = np.column_stack([np.asarray(cols[c], dtype=float) for c in names])
        ints = {i for i, c in enumerate(names) if np.asarray(cols[c]).dtype.kind in "iub"}
        fmt = ["%d" if i in ints else "%.9g" for i in range(len(names))]
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt=fmt)


def read_csv(path) -> dict:
    """A trace CSV back as {column: array}."""
    with open(path) as f:
        names = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else None


def build_report(sim, mode: str) -> dict:
    """The JSON report of one monitor of a finished run (see docs/report-schema.md)."""
    st = sim.setup
    s = st.scenario
    n = sim.n
    mr = sim.monitors[mode]
    o = mr.out_raw[:n]
    jo = o["joint"]
    iso = jo["isolation"]
    S = sim.sim
    NJ = S.nj  # noqa: N806 - the run's joint count, the name the rest of this function reads
    e_true = st.des[:n, 0:NJ] - S.x[:n, 0:NJ]
    ed_true = st.des[:n, NJ:2 * NJ] - S.x[:n, NJ:2 * NJ]

    # first onset per joint (any sensor) and in the run
    first_onset = np.full(NJ, n + 1, dtype=np.int64)
    for f in st.faults:
        first_onset[f.joint - 1] = min(first_onset[f.joint - 1], f.k_on)
    k_first = int(first_onset.min())
    cyc = np.arange(n)[:, None]
    healthy = np.broadcast_to(cyc < k_first, (n, NJ))                   # the whole system is healthy
    secondary = (cyc >= k_first) & (cyc < first_onset[None, :])          # fault elsewhere, none here (yet)

    faults = [fault_entry(f, iso[:, j], jo, n, s.dt_s, st.faults) for f, j in ((f, f.joint - 1) for f in st.faults)]

    # false alarms; ratios over checked samples only (None for a channel that had none)
    fa_list = []
    fa_count = 0
    checked_healthy = 0
    max_ratio = {"encoder": [None] * NJ, "tacho": [None] * NJ}
    for ch, sensor in (("enc", "encoder"), ("tach", "tacho")):
        c = jo[ch]
        chk = c["checked"].astype(bool) & healthy
        checked_healthy += int(chk.sum())
        exc = (c["tests"] != 0) & healthy
        fa_count += int(exc.sum())
        r = np.where(chk, c["ratio"], 0.0)
        for j in range(NJ):
            if np.any(chk[:, j]):
                max_ratio[sensor][j] = _f(np.nanmax(r[:, j]))
        for k, j in zip(*np.nonzero(exc)):
            if len(fa_list) >= MAX_LISTED:
                break
            val = float(c["residual"][k, j])
            lo, hi = float(c["lo"][k, j]), float(c["hi"][k, j])
            fa_list.append({"cycle": int(k), "t_s": k * s.dt_s, "joint": int(j) + 1, "sensor": sensor,
                            "value": _f(val), "bound": _f(hi if val > hi else lo), "lo": _f(lo), "hi": _f(hi),
                            "ratio": _f(c["ratio"][k, j]), "tests": int(c["tests"][k, j])})
    fa_list.sort(key=lambda a: (a["cycle"], a["joint"], a["sensor"]))
    false_det, sec_det = [], []
    sec_count, sec_first = 0, None
    for ch, sensor in (("enc", "encoder"), ("tach", "tacho")):
        c = jo[ch]
        exc = (c["tests"] != 0) & secondary
        sec_count += int(exc.sum())
        idx = np.argwhere(exc)
        if len(idx):
            k, j = (int(x) for x in idx[0])
            if sec_first is None or k < sec_first["cycle"]:
                val = float(c["residual"][k, j])
                lo, hi = float(c["lo"][k, j]), float(c["hi"][k, j])
                sec_first = {"cycle": k, "joint": j + 1, "sensor": sensor, "value": _f(val),
                             "bound": _f(hi if val > hi else lo), "ratio": _f(c["ratio"][k, j]),
                             "tests": int(c["tests"][k, j])}
    for j in range(NJ):
        for mask, lst in ((healthy[:, j], false_det), (secondary[:, j], sec_det)):
            idx = np.nonzero((iso[:, j] != 0) & mask)[0]
            if len(idx):
                k = int(idx[0])
                lst.append({"cycle": k, "joint": j + 1, "isolation": ISO_NAMES[int(iso[k, j])] or "none"})

    status_counts = {}
    for v in np.unique(mr.status[:n]):
        status_counts[fw.status_name(int(v)) if _lib_ok() else str(int(v))] = int((mr.status[:n] == v).sum())
    det = [f for f in faults if f["detected_cycle"] is not None]
    lat = [f["latency_cycles"] for f in det]
    jerk_max = S.jerk[:n].max(axis=0) if n else np.zeros(NJ)
    jb = np.asarray(mr.config.get("jerk_bound", [math.nan] * NJ), dtype=float)
    # the monitor's per-step bound on the intra-step jerk (thmb_joint_out_t.jerk, > 0 when it has a state), over
    # the healthy cycles of steps that ran (a refused step's output holds no bound)
    jout = jo["jerk"].astype(float)
    jh = healthy & (jout > 0) & (mr.status[:n] == 0)[:, None]
    n_jerk = int(jh.sum())
    jratio = np.where(jh, S.jerk[:n] / np.where(jout > 0, jout, 1.0), 0.0)
    jviol = np.argwhere(jh & (S.jerk[:n] > jout))
    summary = {
        "cycles": int(n), "cycles_planned": int(s.n_steps), "diverged": bool(sim.diverged),
        "duration_s": n * s.dt_s,
        "false_alarm_count": fa_count, "false_alarm_rate": fa_count / checked_healthy if checked_healthy else None,
        "false_alarms_listed": len(fa_list), "checked_channel_cycles": checked_healthy,
        "false_detection_count": len(false_det),
        "secondary_alarm_count": sec_count, "secondary_detection_count": len(sec_det),
        "faults_total": len(faults), "faults_detected": len(det),
        "faults_isolated_correctly": sum(1 for f in faults if f["isolation_correct"]),
        "faults_escalated": sum(1 for f in faults if f["escalated_cycle"] is not None),
        "latency_max_cycles": max(lat) if lat else None,
        "max_ratio_fault_free": max_ratio,
        "tracking_error_max": [_f(x) for x in (np.abs(e_true).max(axis=0) if n else np.zeros(NJ))],
        "tracking_error_final": [_f(x) for x in (np.abs(e_true[-1]) if n else np.zeros(NJ))],
        "velocity_error_max": [_f(x) for x in (np.abs(ed_true).max(axis=0) if n else np.zeros(NJ))],
        "jerk_max": [_f(x) for x in jerk_max], "jerk_bound": [_f(x) for x in jb],
        "jerk_ratio_max": [(_f(jratio[:, j].max()) if jh[:, j].any() else None) for j in range(NJ)],
        "jerk_bound_samples": n_jerk,
        "jerk_bound_holds": (not len(jviol)) if n_jerk else None,
        "jerk_bound_first_violation": None if not len(jviol) else {
            "cycle": int(jviol[0][0]), "joint": int(jviol[0][1]) + 1, "jerk": _f(S.jerk[jviol[0][0], jviol[0][1]]),
            "bound": _f(jout[jviol[0][0], jviol[0][1]])},
        "step_status": status_counts,
        "monitoring": coverage(o, mr.status[:n]),
        "wall_s": sim.wall_s, "cycles_per_s": n / sim.wall_s if sim.wall_s > 0 else None,
        "realtime_factor": (n * s.dt_s) / sim.wall_s if sim.wall_s > 0 else None,
    }
    return {
        "schema": SCHEMA,
        "tool": {"name": "thmb-harness", "version": __version__, "python": platform.python_version(),
                 "plant_backend": S.backend, "transport": mr.transport},
        "scenario": s.to_dict(),
        "monitor_mode": mode,
        "monitor_config": _jsonable(mr.config),
        "plant": {"delta": [float(x) for x in st.delta], "box": [float(x) for x in st.box],
                  "param_names": _param_names(s.robot), "drop_products": s.drop_products,
                  "encoder_res": [float(x) for x in st.enc_res], "tach_noise": [float(x) for x in st.tach_noise]},
        "faults": faults,
        "false_alarms": fa_list,
        "false_detections": false_det,
        "secondary": {"first_alarm": sec_first, "detections": sec_det},
        "summary": summary,
        "diag": mr.diag,
    }


#: unchecked-sample reasons of ``summary.monitoring.unchecked`` (thmb_sample_t names, plus the step-level ones)
UNCHECKED_REASONS = ("isolated", "startup", "step_refused", "invalid", "nonfinite", "range", "no_prediction")
#: reasons that are no sign of a run that did not happen: an isolated sensor is ignored by design, and the first
#: step that runs has no prediction to check against
EXPECTED_UNCHECKED = ("isolated", "startup")
#: default of --min-checked: the least share of a run's samples, isolated and start-up ones excepted, that must
#: have been checked (run, hil-run, replay, campaign)
MIN_CHECKED = 0.9


def coverage(out_raw, status) -> dict:
    """How many sensor samples of a run the monitor checked, and why the others were not (``summary.monitoring``).

    out_raw: (n,) thmb_output_t records; status: (n,) thmb_step() results. A sample is one channel (encoder or
    tachometer) of one joint at one cycle. Unchecked reasons: ``isolated`` (the sensor is isolated),
    ``step_refused`` (thmb_step() refused the input, e.g. THMB_ERR_DESIRED: nothing of that cycle was checked),
    ``invalid``/``nonfinite``/``range`` (the sample was rejected), ``startup`` (the first step that ran: no
    prediction yet), ``no_prediction`` (any later step without a prediction, e.g. after a cycle gap).
    ``checked_share`` = checked / (samples - isolated - startup), None when that is 0."""
    jo = out_raw["joint"]
    n = int(len(status))
    nj = int(jo.shape[1]) if jo.ndim == 2 else 0
    ran = np.asarray(status) == 0
    first = int(np.argmax(ran)) if ran.any() else n
    unchecked = dict.fromkeys(UNCHECKED_REASONS, 0)
    checked = 0
    for ch in ("enc", "tach"):
        c = jo[ch]
        chk = c["checked"].astype(bool)
        checked += int(chk.sum())
        un = ~chk
        refused = un & ~ran[:, None]
        unchecked["step_refused"] += int(refused.sum())
        un = un & ran[:, None]
        smp = c["sample"]
        for code, name in ((4, "isolated"), (1, "invalid"), (2, "nonfinite"), (3, "range")):
            unchecked[name] += int((un & (smp == code)).sum())
        other = un & (smp == 0)
        if first < n:
            unchecked["startup"] += int(other[first].sum())
            other[first] = False
        unchecked["no_prediction"] += int(other.sum())
    total = 2 * nj * n
    eligible = total - unchecked["isolated"] - unchecked["startup"]
    return {"samples": total, "checked": checked, "checked_share": checked / eligible if eligible > 0 else None,
            "unchecked": unchecked,
            "unchecked_unexpected": sum(v for k, v in unchecked.items() if k not in EXPECTED_UNCHECKED),
            "steps": n, "steps_refused": int(n - ran.sum())}


def coverage_verdict(mon: dict, min_checked: float = MIN_CHECKED, what: str = "run") -> tuple[list, list, list]:
    """(info lines, warnings, failures) about a run's ``summary.monitoring``: prints how many samples were checked,
    warns when samples went unchecked for another reason than an isolation (or the start-up step), fails when the
    checked share is below min_checked (or nothing could be checked)."""
    un = mon["unchecked"]
    share = mon["checked_share"]
    info = [f"checked {mon['checked']} of {mon['samples']} sensor samples"
            + (f" ({100 * share:.1f} % of those not isolated)" if share is not None else "")
            + "".join(f", {un[k]} {k}" for k in EXPECTED_UNCHECKED if un[k])]
    warn, fail = [], []
    bad = {k: v for k, v in un.items() if v and k not in EXPECTED_UNCHECKED}
    if bad:
        why = ", ".join(f"{v} {k.replace('_', ' ')}" for k, v in bad.items())
        warn.append(f"{what}: {sum(bad.values())} of {mon['samples']} samples unchecked for another reason than an "
                    f"isolation: {why}" + (f" ({mon['steps_refused']} of {mon['steps']} steps refused)"
                                          if mon["steps_refused"] else ""))
    if share is None or share < min_checked:
        got = "nothing" if not mon["checked"] else f"{100 * share:.1f} %" if share is not None else "0 %"
        fail.append(f"{what}: the monitor checked {got} of its samples (isolated and start-up ones excepted), "
                    f"less than --min-checked {min_checked:g}")
    return info, warn, fail


def faulty_sensors(faults, joint: int, k: int) -> frozenset:
    """Sensors of ``joint`` (1-based) with an active fault at cycle k."""
    return frozenset(f.sensor for f in faults if f.joint == joint and f.k_on <= k < f.k_end)


def fault_entry(f, iso_j, jo, n: int, dt_s: float, all_faults) -> dict:
    """The report entry of one injected fault (docs/report-schema.md, "faults[i]" and the multi-fault rules).

    iso_j: the joint's thmb_isolation_t per cycle; jo: the joint outputs (for the channel tests); all_faults: every
    fault of the run (which sensors are faulty when the monitor decides)."""
    j = f.joint - 1
    k0 = int(f.k_on)
    ent = {"joint": f.joint, "sensor": f.sensor, "kind": f.kind, "onset_s": f.onset_s, "onset_cycle": k0,
           "params": f.describe(), "detected_cycle": None, "detected_s": None, "latency_cycles": None,
           "isolated_sensor": None, "isolated_cycle": None, "isolation_correct": False,
           "first_exceedance_cycle": None, "declared_before_onset": False, "escalated_cycle": None}
    if k0 >= n:
        return ent
    prev = int(iso_j[k0 - 1]) if k0 > 0 else 0
    named0 = ISO_SENSORS[prev]
    tail = np.asarray(iso_j[k0:n], dtype=int)
    if f.sensor in named0:
        # its sensor was already declared faulty: masked, no detection of its own
        ent["declared_before_onset"] = True
        ent["isolated_sensor"] = ISO_NAMES[prev]
        before = np.nonzero(np.asarray(iso_j[:k0], dtype=int) != prev)[0]
        ent["isolated_cycle"] = int(before[-1]) + 1 if len(before) else 0
        ent["isolation_correct"] = named0 <= faulty_sensors(all_faults, f.joint, k0)
    else:
        chg = np.nonzero(tail != prev)[0]
        if len(chg):
            kd = k0 + int(chg[0])
            ent["detected_cycle"] = kd
            ent["detected_s"] = kd * dt_s
            ent["latency_cycles"] = kd - k0
            # the first decision that names a sensor not named before the onset
            new = np.array([bool(ISO_SENSORS[int(x)] - named0) for x in iso_j[kd:n]], dtype=bool)
            dec = np.nonzero(new)[0]
            if len(dec):
                ki = kd + int(dec[0])
                named = ISO_SENSORS[int(iso_j[ki])]
                ent["isolated_cycle"] = ki
                ent["isolated_sensor"] = ISO_NAMES[int(iso_j[ki])]
                ent["isolation_correct"] = f.sensor in named and named <= faulty_sensors(all_faults, f.joint, ki)
            elif int(iso_j[n - 1]) == 1:
                ent["isolated_sensor"] = "pending"
            elif int(iso_j[n - 1]) == 5:
                ent["isolated_sensor"] = "escalated"
    esc = np.nonzero(tail == 5)[0]
    if len(esc):
        ent["escalated_cycle"] = k0 + int(esc[0])
    ch = "enc" if f.sensor == "encoder" else "tach"
    exc = np.nonzero(jo[ch]["tests"][k0:n, j] != 0)[0]
    if len(exc):
        ent["first_exceedance_cycle"] = int(k0 + exc[0])
    return ent


def _param_names(robot: str = "puma560"):
    if robot == "puma560":
        from .puma import PARAM_NAMES

        return list(PARAM_NAMES)
    from .arm import arm

    return list(arm(robot).param_names)


def _lib_ok() -> bool:
    try:
        from . import _clib

        _clib.lib()
        return True
    except Exception:  # noqa: BLE001
        return False


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return _f(x)
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def write_report(rep: dict, path) -> None:
    Path(path).write_text(json.dumps(_jsonable(rep), indent=2, allow_nan=False) + "\n")


# ---------------------------------------------------------------------------------------------------- schema check
REQUIRED = {
    "schema": str, "tool": dict, "scenario": dict, "monitor_mode": str, "monitor_config": dict, "plant": dict,
    "faults": list, "false_alarms": list, "false_detections": list, "summary": dict, "diag": dict,
}
FAULT_KEYS = ("joint", "sensor", "kind", "onset_cycle", "detected_cycle", "latency_cycles", "isolated_sensor")
FALSE_ALARM_KEYS = ("cycle", "joint", "sensor", "value", "bound")
SUMMARY_KEYS = ("cycles", "false_alarm_count", "false_alarm_rate", "faults_total", "faults_detected",
                "faults_isolated_correctly", "latency_max_cycles", "tracking_error_max")


def validate_report(rep: dict) -> list[str]:
    """Problems of a report against schema thmb-report/1 (empty list: valid)."""
    errs = []
    for k, ty in REQUIRED.items():
        if k not in rep:
            errs.append(f"missing key {k}")
        elif not isinstance(rep[k], ty):
            errs.append(f"{k}: expected {ty.__name__}")
    if rep.get("schema") != SCHEMA:
        errs.append(f"schema: expected {SCHEMA!r}")
    for i, f in enumerate(rep.get("faults", [])):
        for k in FAULT_KEYS:
            if k not in f:
                errs.append(f"faults[{i}]: missing {k}")
    for i, f in enumerate(rep.get("false_alarms", [])):
        for k in FALSE_ALARM_KEYS:
            if k not in f:
                errs.append(f"false_alarms[{i}]: missing {k}")
    for k in SUMMARY_KEYS:
        if k not in rep.get("summary", {}):
            errs.append(f"summary: missing {k}")
    return errs

"""Runs a scenario in closed loop: plant + computed-torque controller + sensors + faults -> monitor (transport).

    >>> from thmb_host.scenario import load_scenario
    >>> from thmb_host.runner import run_scenario
    >>> res = run_scenario(load_scenario("paper-encoder-fault"), out_dir="out/paper-encoder-fault")  # doctest: +SKIP
    >>> res.report["faults"][0]["detected_cycle"]                                                  # doctest: +SKIP
    1301

Cycle k (t_k = k*dt, k = 0 .. n-1):

1. the sensors sample the true state x_k (encoder quantised, tachometer + bounded noise), the faults active at
   cycle k replace what their sensor reports (onset convention: faults.py);
2. the monitor gets cycle k, the desired sample (q_d, qd_d, qdd_d)(t_k) and the readings, through the transport;
3. the controller computes tau_k from the readings (or, with substitution, the monitor's validated q, qd of
   cycle k), held over [t_k, t_k+dt) while the plant integrates to x_{k+1}.

A run with substitution off can feed several monitors the same inputs (``simulate(..., modes=[...])``): the
plant does not depend on them, so BOX, PAPER_L2 and FIXED are compared on one identical closed-loop run.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import firmware as fw
from . import plant as pl
from .scenario import MODES, Scenario, ScenarioError, monitor_init_error
from .sensors import Tachometer
from .transport import InProcessTransport, MonitorInput, Transport, dtypes


class RunError(RuntimeError):
    """The simulation could not run (diverged, monitor refused, ...)."""


# ---------------------------------------------------------------------------------------------------- set-up
def param_delta(s: Scenario, box: np.ndarray) -> np.ndarray:
    """The plant's base-parameter error (NP of the scenario's robot) for the scenario's [plant] param_error."""
    npar = len(box)
    if s.param_error == "zero":
        return np.zeros(npar)
    if s.param_error == "explicit":
        return np.array(s.delta, dtype=float)
    if s.param_error == "vertex":
        return vertex_delta(s.vertex, box)
    rng = np.random.default_rng(s.param_seed)
    return rng.uniform(-1.0, 1.0, size=npar) * box


def vertex_delta(i: int, box) -> np.ndarray:
    """Vertex i (0 .. 2^NP - 1) of the box: delta_j = +box_j if bit j of i is set, else -box_j."""
    box = np.asarray(box, dtype=float)
    bits = np.array([(int(i) >> j) & 1 for j in range(len(box))], dtype=float)
    return (2.0 * bits - 1.0) * box


def robot_defaults(robot: str) -> dict:
    """What a robot's description sets in the monitor over thmb_config_default() (puma560: nothing -- its C
    defaults are the paper's): the nominal base parameters as p_est, the default uncertainty (dp, dp_rel) and the
    limits and sensors of robots/<robot>/robot.toml."""
    if robot == "puma560":
        return {}
    from .arm import arm

    a = arm(robot)
    d = {"p_est": [float(x) for x in a.p_nom_f32], "dp": [float(x) for x in a.dp],
         "dp_rel": [float(x) for x in a.dp_rel]}
    for k in ("q_limit", "qd_limit", "qdd_limit"):
        d[k] = [float(x) for x in a.limits[k]]
    for k in ("enc_res_rad", "tach_noise"):
        d[k] = [float(x) for x in a.sensors[k]]
    return d


def monitor_config(s: Scenario) -> dict:
    """The effective thmb_config_t as a flat dict: the C defaults of the scenario's robot and its description
    (robot_defaults), then what the scenario implies (dt, gains, sensor resolution/noise, substitution), then the
    scenario's [monitor] table."""
    base = fw.config_to_dict(fw.default_config(s.robot))
    base.update(robot_defaults(s.robot))
    base["mode"] = fw.MODES.get("box")
    d = dict(base)
    d["dt_s"] = s.dt_s
    d["kp"] = list(map(float, s.kp))
    d["kd"] = list(map(float, s.kd))
    if s.encoder_res is not None:
        d["enc_res_rad"] = list(map(float, s.encoder_res))
    if s.tach_noise is not None:
        d["tach_noise"] = list(map(float, s.tach_noise))
    d["substitution"] = bool(s.substitution)
    for k, v in s.monitor.items():
        d[k] = fw.MODES[v] if k == "mode" else v
    return d


def mode_name(m) -> str:
    return m if isinstance(m, str) else MODES[int(m)]


@dataclass
class Setup:
    """Everything derived from a scenario before the loop."""

    scenario: Scenario
    cfg: dict
    delta: np.ndarray
    box: np.ndarray
    enc_res: np.ndarray
    tach_noise: np.ndarray
    t: np.ndarray
    des: np.ndarray
    faults: list


def prepare(s: Scenario) -> Setup:
    cfg = monitor_config(s)
    # the plant's parameter error is drawn in [plant] box, by default the monitor's arm box max(dp, dp_rel |p_est|)
    box = np.array(s.box if s.box is not None else fw.arm_box(cfg), dtype=float)
    enc_res = np.array(s.encoder_res if s.encoder_res is not None else cfg["enc_res_rad"], dtype=float)
    tach = np.array(s.tach_noise if s.tach_noise is not None else cfg["tach_noise"], dtype=float)
    n = s.n_steps
    traj = s.make_trajectory()
    t = np.arange(n, dtype=float) * s.dt_s
    q, qd, qdd = traj.sample(t)
    des = np.hstack([q, qd, qdd])
    faults = [f.bind(s.dt_s, n) for f in s.make_faults()]
    if des.shape[1] != 3 * s.nj:
        raise ScenarioError(f"trajectory: {des.shape[1] // 3} joints, robot {s.robot} has {s.nj}")
    return Setup(s, cfg, param_delta(s, box), box, enc_res, tach, t, des, faults)


# ---------------------------------------------------------------------------------------------------- the loop
@dataclass
class MonitorRun:
    """One monitor's view of a run: its raw outputs (thmb_output_t records) and step statuses."""

    mode: str
    config: dict
    out_raw: np.ndarray
    status: np.ndarray
    diag: dict = field(default_factory=dict)
    transport: str = "inprocess"


@dataclass
class Sim:
    """A finished closed-loop run (any number of monitors)."""

    setup: Setup
    sim: pl.Simulator
    in_raw: np.ndarray
    monitors: dict
    primary: str
    n_done: int
    wall_s: float
    diverged: bool = False

    @property
    def n(self) -> int:
        return self.n_done


#: step status recorded for a cycle the monitor did not see (``simulate(..., skip=...)``)
SKIPPED = -1


def simulate(s: Scenario, modes=None, transport: Transport | None = None, setup: Setup | None = None,
             check_config: bool = True, skip=None) -> Sim:
    """Runs the closed loop once. ``modes``: monitor modes to run side by side in-process (default: the
    scenario's); ``transport``: drive the (single) primary monitor through this transport instead.
    With substitution on only one monitor may run (it closes the loop). ``skip``: a bool per cycle, True where the
    monitor does not see the cycle (a lost SYNC): its status is SKIPPED, its output repeats the last one (the
    controller holds the last validated values), and the next cycle the monitor sees is a gap."""
    st = setup or prepare(s)
    n = s.n_steps
    primary_mode = mode_name(st.cfg["mode"])
    modes = [primary_mode] if modes is None else [mode_name(m) for m in modes]
    if s.substitution and len(modes) > 1:
        raise RunError("with substitution on, one monitor closes the loop: run one mode at a time")
    if transport is not None and len(modes) > 1:
        raise RunError("an external transport drives one monitor: run one mode at a time")
    cfgs = {}
    for m in modes:
        c = dict(st.cfg)
        c["mode"] = fw.MODES[m]
        if check_config and transport is None:
            err = monitor_init_error({k: (MODES[v] if k == "mode" else v) for k, v in c.items()}, s.robot)
            if err:
                raise ScenarioError(err)
        cfgs[m] = c

    payload = (s.payload_kg, s.payload_point) if s.payload_kg > 0.0 else None
    nj = s.nj
    plant_model, est_model = pl.models(st.delta, drop_products=s.drop_products, gravity=s.gravity, payload=payload,
                                       robot=s.robot)
    sim = pl.Simulator(plant_model, est_model, dt=s.dt_s, kp=s.kp, kd=s.kd, nsub=s.substeps, enc_res=st.enc_res,
                       friction=pl.Friction(s.friction_viscous, s.friction_coulomb, s.coulomb_vel, nj=nj),
                       jerk=s.jerk, backend=None if s.backend == "auto" else s.backend)
    in_dtype, out_dtype = dtypes(s.robot)
    in_raw = np.zeros(n + 1, dtype=in_dtype)
    in_raw["cycle"] = np.arange(n + 1, dtype=np.uint32)
    q_d, qd_d, qdd_d = st.des[:, 0:nj], st.des[:, nj:2 * nj], st.des[:, 2 * nj:3 * nj]
    in_raw["q_des"][:n] = q_d
    in_raw["qd_des"][:n] = qd_d
    in_raw["qdd_des"][:n] = qdd_d
    in_raw["q_des"][n] = q_d[-1]
    in_raw["qd_des"][n] = qd_d[-1]
    in_raw["qdd_des"][n] = qdd_d[-1]
    noise = Tachometer(st.tach_noise, seed=s.noise_seed, nj=nj).noise(n + 1)
    x0 = np.concatenate([q_d[0] - s.initial_error_q, qd_d[0] - s.initial_error_qd])
    sim.attach(n, x0, st.des, noise, in_raw)

    runs = {}
    steppers = []
    for m in modes:
        tp = transport if transport is not None else InProcessTransport(s.robot)
        tp.start(cfgs[m])
        out_raw = np.zeros(n, dtype=out_dtype)
        status = np.zeros(n, dtype=np.int32)
        runs[m] = MonitorRun(m, cfgs[m], out_raw, status, transport=getattr(tp, "name", type(tp).__name__))
        steppers.append((tp, out_raw, status))
    prim_out = runs[modes[0]].out_raw
    sim.bind_output(prim_out)

    q_enc, qd_tach = in_raw["q_enc"], in_raw["qd_tach"]
    enc_ok, tach_ok = in_raw["enc_valid"], in_raw["tach_valid"]
    faults = st.faults
    fcols = [((q_enc, enc_ok) if f.sensor == "encoder" else (qd_tach, tach_ok)) for f in faults]
    ibase, isz = in_raw.ctypes.data, in_raw.dtype.itemsize
    fast = []
    for tp, out_raw, status in steppers:
        fast.append((getattr(tp, "step_addr", None), out_raw.ctypes.data, out_raw.dtype.itemsize, tp, out_raw,
                     status))
    subst = bool(s.substitution)
    sense, step = sim.sense, sim.step
    events = payload_events(s, st, n)
    if events and (transport is not None or len(steppers) != 1):
        raise RunError("payload_change needs one in-process monitor (it calls thmb_update_payload)")

    t0 = time.perf_counter()
    sense(0)
    k_done = n
    diverged = False
    try:
        for k in range(n):
            for f, (col, ok) in zip(faults, fcols):
                j = f.joint - 1
                if f.k_on <= k < f.k_end:
                    v, valid = f.apply(k, float(col[k, j]))
                    col[k, j] = v
                    if not valid:
                        ok[k, j] = False
                else:
                    f.observe(k, float(col[k, j]))
            while events and events[0][0] == k:
                _, what, arg = events.pop(0)
                if what == "monitor":
                    steppers[0][0].update_payload(*arg)
                else:
                    sim.set_plant_inertia(nj, arg)
            ia = ibase + k * isz
            for step_addr, obase, osz, tp, out_raw, status in fast:
                if skip is not None and skip[k]:
                    if k > 0:
                        out_raw[k] = out_raw[k - 1]
                    status[k] = SKIPPED
                elif step_addr is not None:
                    status[k] = step_addr(ia, obase + k * osz)
                else:
                    status[k] = tp.step_record(in_raw[k], out_raw[k])
            if not step(k, subst):         # control(k) + plant to x[k+1] + healthy readings of cycle k+1
                k_done = k + 1
                diverged = True
                break
    finally:
        wall = time.perf_counter() - t0
        for m, (tp, _, _) in zip(modes, steppers):
            if hasattr(tp, "diag"):
                try:
                    runs[m].diag = tp.diag()
                except Exception:  # noqa: BLE001 - diagnostics are best effort
                    pass
            tp.close()
    return Sim(st, sim, in_raw, runs, modes[0], k_done, wall, diverged)


def payload_events(s: Scenario, st: Setup, n: int) -> list:
    """[(cycle, "monitor" | "plant", argument)] of the scenario's [[payload_change]] tables, in cycle order: at cycle
    k = at_s / dt the monitor is told the new mass interval before its step of cycle k (thmb_update_payload, union for
    hold_steps steps), and plant_delay_steps later the plant's last link carries plant_kg from that step on."""
    ev = []
    for c in s.payload_changes:
        k = int(round(c["at_s"] / s.dt_s))
        ev.append((k, "monitor", (c["monitor_kg"][0], c["monitor_kg"][1], c["hold_steps"])))
        kp = k + int(c["plant_delay_steps"])
        if kp < n:
            payload = (c["plant_kg"], s.payload_point) if c["plant_kg"] > 0.0 else None
            m, _ = pl.models(st.delta, drop_products=s.drop_products, gravity=s.gravity, payload=payload,
                             robot=s.robot)
            ev.append((kp, "plant", m.inertias[s.nj]))
    ev.sort(key=lambda e: (e[0], 0 if e[1] == "monitor" else 1))
    return ev


# ---------------------------------------------------------------------------------------------------- public API
@dataclass
class RunResult:
    """Result of run_scenario(): the JSON report (dict), the per-cycle trace, optionally the monitor inputs."""

    report: dict
    trace: "object"
    inputs: list | None = None
    out_dir: Path | None = None
    sim: Sim | None = None


def run_scenario(scenario: Scenario, transport: Transport | None = None, out_dir=None,
                 record_inputs: bool = False, plots: bool = True) -> RunResult:
    """Runs one scenario with one monitor (the scenario's [monitor] mode; default in-process transport).

    out_dir: write ``trace.csv``, ``report.json`` and the plots there. record_inputs: keep the monitor inputs
    (list of MonitorInput, one per cycle) in ``.inputs`` (for replay / canned target inputs)."""
    from . import report as rp

    sim = simulate(scenario, transport=transport)
    trace = rp.Trace.from_sim(sim, sim.primary)
    rep = rp.build_report(sim, sim.primary)
    inputs = None
    if record_inputs:
        inputs = [MonitorInput.from_record(sim.in_raw[k]) for k in range(sim.n)]
    res = RunResult(rep, trace, inputs, None, sim)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        trace.to_csv(out / "trace.csv")
        rp.write_report(rep, out / "report.json")
        if plots:
            from . import plots as pt
            rep["plots"] = pt.run_plots(trace, rep, out)
            rp.write_report(rep, out / "report.json")
        res.out_dir = out
    return res


def check_expectations(s: Scenario, rep: dict) -> list[str]:
    """Failed expectations of the scenario's [expect] table for this report's mode (empty: all hold)."""
    e = s.expect
    mode = rep["monitor_mode"]
    if not e.any() or mode not in e.modes:
        return []
    fails = []
    f0 = rep["faults"][0] if rep["faults"] else None
    if e.detected_cycle is not None:
        got = f0["detected_cycle"] if f0 else None
        if got != e.detected_cycle:
            fails.append(f"detected_cycle: expected {e.detected_cycle}, got {got}")
    if e.isolated is not None:
        got = (f0["isolated_sensor"] if f0 else None) or "none"
        if got != e.isolated:
            fails.append(f"isolated: expected {e.isolated}, got {got}")
    if e.false_alarms is not None:
        got = rep["summary"]["false_alarm_count"]
        if got > e.false_alarms:
            fails.append(f"false_alarms: expected <= {e.false_alarms}, got {got}")
    if e.latency_max is not None:
        for f in rep["faults"]:
            if f["latency_cycles"] is None or f["latency_cycles"] > e.latency_max:
                fails.append(f"latency_max: expected <= {e.latency_max}, got {f['latency_cycles']} "
                             f"(joint {f['joint']} {f['sensor']} {f['kind']})")
    if e.tracking_error_max is not None:
        got = max(rep["summary"]["tracking_error_max"])
        if not got <= e.tracking_error_max:
            fails.append(f"tracking_error_max: expected <= {e.tracking_error_max:g} rad, got {got:g}")
    return fails

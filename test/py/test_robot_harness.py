"""The test bed for any robot (issue 12, harness): the robot comes from the scenario's ``robot`` key or --robot.

Without a C library of the robot (the generic core builds one per robot: ``make ROBOT=<name> lib``) everything but
the monitor runs: the binding's layout, the Pinocchio plant and the C++ simulator, the controller, the trajectories,
the scenario validation. The closed-loop tests with the monitor run when that library can be built and are skipped
with the reason otherwise (pytest -rs shows it), never passed without running.
"""
import ctypes as C
import os
import subprocess

import numpy as np
import pytest

from thmb_host import _clib
from thmb_host import plant as pl
from thmb_host.arm import arm, shipped
from thmb_host.controller import ComputedTorque
from thmb_host.scenario import ScenarioError, load_scenario, parse_scenario
from thmb_host.trajectory import for_limits
from thmb_host.transport import dtypes

SIX = ("ur5", "puma560-6")


# ---------------------------------------------------------------------------------------------------- binding
@pytest.mark.parametrize("robot", ["puma560", *SIX])
def test_binding_lays_out_the_structs_for_the_robot(robot):
    b = _clib.Binding(robot)
    a = arm(robot)
    assert (b.nj, b.np) == (a.nj, a.np)
    cfg = b.Config()
    assert len(cfg.kp) == a.nj and len(cfg.qdd_max) == a.nj
    assert len(cfg.p_est) == a.np and len(cfg.dp) == a.np and len(cfg.dp_rel) == a.np
    assert len(cfg.payload_point) == 3
    inp, out = b.Input(), b.Output()
    assert len(inp.q_enc) == a.nj and len(inp.enc_valid) == a.nj and len(out.joint) == a.nj
    assert len(b.CfgReport().q) == a.nj and len(b.BoxSpec().dp) == a.np
    assert _clib.binding_of(cfg) is b
    # the Trig mirror holds the generated thmb_trig_t's floats: 2 NTRIG + 2 NANG
    assert C.sizeof(b.Trig) == 4 * (2 * a.gen["ntrig"] + 2 * a.gen["nang"])
    ind, outd = dtypes(robot)
    assert ind.itemsize == C.sizeof(_clib.binding(robot).Input) and outd["joint"].shape == (a.nj,)


def test_the_default_robots_binding_is_the_paper_set_up():
    assert (_clib.NJ, _clib.NP) == (3, 9)
    assert C.sizeof(_clib.Config) == _clib.lib().thmb_sizeof(0)


def test_a_library_of_another_robot_is_refused():
    """The PUMA-3 library (build/host/libthmb.so) handed to the UR5's binding: a clear error, never a silent
    mis-layout."""
    p = _clib.find_library("puma560")
    with pytest.raises(_clib.BindingError, match=r"ur5") as e:
        _clib.Binding("ur5", p).L
    msg = str(e.value)
    assert "make ROBOT=ur5 lib" in msg and str(p) in msg


def test_a_library_older_than_its_sources_is_rebuilt_never_loaded(monkeypatch):
    """A core edited since `make lib` (the library older than a source, as make sees it) is rebuilt before it is
    loaded; when that build fails, the error says so and nothing stale is loaded."""
    p = _clib.find_library("puma560")
    st = p.stat()
    assert _clib.library_is_current("puma560")
    os.utime(p, ns=(st.st_atime_ns, 0))  # older than every source; the file itself is untouched
    try:
        assert not _clib.library_is_current("puma560")
    finally:
        os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert _clib.library_is_current("puma560")

    calls = []

    def failing_make(cmd, **kw):
        calls.append(cmd)
        return subprocess.CompletedProcess(cmd, 2, "", "thmb_bounds.c:12: error: expected ';'")

    monkeypatch.setattr(_clib, "library_is_current", lambda robot: False)
    monkeypatch.setattr(_clib.subprocess, "run", failing_make)
    for env in (str(p), None):  # make test names the build folder's library in $THMB_LIB: checked the same
        if env is None:
            monkeypatch.delenv("THMB_LIB", raising=False)
        else:
            monkeypatch.setenv("THMB_LIB", env)
        calls.clear()
        with pytest.raises(_clib.BindingError, match=r"robot puma560: build/host/libthmb.so is older than its "
                                                     r"sources, and `make ROBOT=puma560 lib` failed: .*expected"):
            _clib.find_library("puma560")
        assert calls and calls[0][-2:] == ["ROBOT=puma560", "lib"] and "-q" not in calls[0]


def test_an_unknown_robot_names_the_known_ones():
    with pytest.raises(_clib.BindingError, match=r"robot 'nope': no robots/nope/gen/robot.json \(robots here: "):
        _clib.Binding("nope")
    assert set(SIX) | {"puma560"} <= set(shipped())


# ---------------------------------------------------------------------------------------------------- plant
@pytest.mark.parametrize("robot", SIX)
def test_plant_base_parameters_are_p_nom_plus_delta(robot):
    """The plant's Pinocchio model (robot.pinocchio_model, every full parameter) has base parameters p_nom + delta:
    its torques equal Y_full(q, qd, qdd) p_full of the model, and the generated regrouping maps them to p_nom +
    delta: B p_full = p_nom + delta (robot.json's B; both shipped six-joint arms drop no parameter)."""
    import pinocchio as pin

    a = arm(robot)
    rng = np.random.default_rng(3)
    delta = rng.uniform(-1.0, 1.0, a.np) * a.box
    plant, est = pl.models(delta, robot=robot)
    B = np.array(a.gen["B"], dtype=float)                 # p_base = B p_full (robot.json)
    names = a.gen["full_names"]
    assert B.shape == (a.np, len(names)) == (a.np, 11 * a.nj)
    for m, d in ((plant, delta), (est, np.zeros(a.np))):
        # the full parameters of the model in robot.json's order: per link Pinocchio's 10, then the armature
        pf = np.concatenate([np.append(m.inertias[i + 1].toDynamicParameters(), m.armature[i])
                             for i in range(a.nj)])
        assert np.allclose(B @ pf, a.p_nom + d, rtol=1e-9, atol=1e-12)
        data = m.createData()
        for _ in range(20):
            q, qd, qdd = (rng.uniform(-2, 2, a.nj) for _ in range(3))
            tau = pin.rnea(m, data, q, qd, qdd)
            Yf = pin.computeJointTorqueRegressor(m, data, q, qd, qdd)
            assert np.allclose(Yf @ pf.reshape(a.nj, 11)[:, :10].ravel() + np.asarray(m.armature) * qdd, tau,
                               rtol=1e-9, atol=1e-9)
    # the estimate is the model the monitor assumes: its dropped parameters are zero, the plant keeps them
    assert plant.nq == est.nq == a.nj


@pytest.mark.parametrize("robot", SIX)
def test_cpp_and_python_plants_agree_for_six_joints(robot):
    """The C++ simulator (one foreign call per step, any revolute axis) and the Python reference integrate the
    same closed loop to the same trajectory (max |x_cpp - x_py| <= 1e-9) and track the desired motion."""
    if pl.simlib() is None:
        pytest.skip(f"{pl.simlib_path()} not built (make sim)")
    a = arm(robot)
    delta = np.random.default_rng(0).uniform(-1, 1, a.np) * a.box
    P, E = pl.models(delta, robot=robot)
    n = 300
    q, qd, qdd = a.trajectories()["sine"].sample(np.arange(n) * 1e-3)
    des = np.hstack([q, qd, qdd])
    xs = {}
    for be in ("cpp", "python"):
        sim = pl.Simulator(P, E, dt=1e-3, kp=400.0, kd=40.0, enc_res=1e-4, backend=be)
        assert sim.backend == be and sim.nj == a.nj
        in_raw = np.zeros(n + 1, dtypes(robot)[0])
        sim.attach(n, np.concatenate([q[0], qd[0]]), des, np.zeros((n + 1, a.nj)), in_raw)
        sim.sense(0)
        for k in range(n):
            assert sim.control(k)
            sim.sense(k + 1)
        xs[be] = sim.x.copy()
        assert np.abs(in_raw["q_enc"][:n] - sim.x[:n, :a.nj]).max() <= 0.5e-4 + 1e-6
    assert np.abs(xs["cpp"] - xs["python"]).max() <= 1e-9
    assert np.abs(xs["cpp"][:n, :a.nj] - q).max() < 1e-2


def test_describe_model_refuses_what_the_cpp_plant_cannot_run():
    import pinocchio as pin

    m = pin.Model()
    j = m.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    m.appendBodyToJoint(j, pin.Inertia.Identity(), pin.SE3.Identity())
    with pytest.raises(ValueError, match="revolute joints only"):
        pl.describe_model(m)


# ---------------------------------------------------------------------------------------------------- controller
@pytest.mark.parametrize("robot", SIX)
def test_controller_is_the_estimates_inverse_dynamics(robot):
    import pinocchio as pin

    a = arm(robot)
    _, est = pl.models(robot=robot)
    ctl = ComputedTorque(est, 400.0, 40.0)
    assert ctl.nj == a.nj
    rng = np.random.default_rng(1)
    q, qd, qdd = (rng.uniform(-1, 1, a.nj) for _ in range(3))
    tau, v = ctl.command(q, qd, qdd, q, qd)          # on track: v = qdd_d
    assert np.array_equal(v, qdd)
    assert np.allclose(tau, pin.rnea(est, est.createData(), q, qd, qdd), rtol=0, atol=1e-12)
    ok = np.ones(a.nj, bool)
    ok[4] = False                                     # an invalid joint-5 sample: the last valid value is held
    tau2, _ = ctl.command(q, qd, qdd, q + 1.0, qd, ok, None)
    assert ctl.q_hold[4] == q[4] and ctl.q_hold[0] == q[0] + 1.0


# ---------------------------------------------------------------------------------------------------- trajectories
@pytest.mark.parametrize("robot", SIX)
def test_named_trajectories_stay_inside_the_limits(robot):
    a = arm(robot)
    lim = a.limits
    t = np.arange(0, 6.0, 1e-3)
    for name, traj in for_limits(lim["q_limit"], lim["qd_limit"], lim["qdd_limit"]).items():
        q, qd, qdd = traj.sample(t)
        assert q.shape == (len(t), a.nj), name
        assert np.all(np.abs(q) <= lim["q_limit"]), name
        assert np.all(np.abs(qd) <= 0.4 * lim["qd_limit"] + 1e-9), name
        assert np.all(np.abs(qdd) <= 0.1 * lim["qdd_limit"] + 1e-9), name


# ---------------------------------------------------------------------------------------------------- scenarios
BAD = [
    ({"robot": "ur5", "controller": {"kp": [1.0, 2.0, 3.0]}},
     "controller.kp: must be a number or a list of 6 numbers (robot ur5 has 6 joints) (got 3 values"),
    ({"controller": {"kp": [1.0] * 6}}, "controller.kp: must be a number or a list of 3 numbers (robot puma560 has 3"),
    ({"robot": "ur5", "faults": [{"joint": 7, "sensor": "encoder", "kind": "stuck", "onset_s": 1}]},
     "faults[0].joint: must be 1..6 (robot ur5 has 6 joints) (got 7)"),
    ({"faults": [{"joint": 4, "sensor": "encoder", "kind": "stuck", "onset_s": 1}]},
     "faults[0].joint: must be 1..3 (robot puma560 has 3 joints) (got 4)"),
    ({"robot": "ur5", "plant": {"param_error": "explicit", "delta": [0.0] * 9}},
     "plant.delta: must be a number or a list of 36 numbers (robot ur5 has 36 base parameters)"),
    ({"robot": "puma560-6", "monitor": {"dp": [0.1] * 9}},
     "monitor.dp: must be a number or a list of 40 numbers (robot puma560-6 has 40 base parameters)"),
    ({"robot": "puma560-6", "monitor": {"kp": [400.0] * 3}},
     "monitor.kp: must be a number or a list of 6 numbers (robot puma560-6 has 6 joints)"),
    ({"robot": "ur5", "trajectory": {"kind": "minjerk", "waypoints": [[0, 0, 0], [1, 1, 1]], "durations": [1]}},
     "trajectory.waypoints[0]: must be a number or a list of 6 numbers (robot ur5 has 6 joints)"),
    ({"robot": "ur5", "sensors": {"tach_noise": [1e-3, 1e-3]}},
     "sensors.tach_noise: must be a number or a list of 6 numbers"),
    ({"robot": "nope"}, "robot: robot 'nope': no robots/nope/gen/robot.json (robots here: "),
    ({"robot": 5}, "robot: must be a string"),
    ({"robot": "ur5", "plant": {"payload_kg": -1.0}}, "plant.payload_kg: must be >= 0"),
]


@pytest.mark.parametrize("d,msg", BAD, ids=[m.split(":")[0] + f"-{i}" for i, (_, m) in enumerate(BAD)])
def test_vector_lengths_are_validated_per_robot(d, msg):
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d)
    assert str(e.value).startswith(msg), str(e.value)


def test_robot_override_and_defaults():
    s = parse_scenario({"robot": "ur5"})
    assert (s.robot, s.nj, s.np) == ("ur5", 6, 36) and len(s.kp) == 6
    assert len(s.trajectory["offset"]) == 6 and s.to_dict()["robot"] == "ur5"
    # --robot overrides the file's key; a PUMA-3 scenario's 3-vectors then fail with the robot named
    assert load_scenario("ur5-fault-free", robot="puma560-6").robot == "puma560-6"
    with pytest.raises(ScenarioError, match=r"^trajectory.offset: .* \(robot ur5 has 6 joints\)"):
        load_scenario("paper-fault-free", robot="ur5")
    # the paper's scenarios keep their meaning
    p = load_scenario("paper-encoder-fault")
    assert p.robot == "puma560" and p.to_dict()["robot"] == "puma560" and p.trajectory["offset"] == [0.0, 0.3, -0.5]


@pytest.mark.parametrize("robot", SIX)
def test_shipped_robot_scenarios(robot):
    ff, enc, tach = (load_scenario(f"{robot}-{k}") for k in ("fault-free", "encoder-fault", "tacho-fault"))
    assert ff.robot == enc.robot == tach.robot == robot
    assert not ff.faults and ff.expect.false_alarms == 0
    f = enc.make_faults()[0]
    assert (f.joint, f.sensor, f.kind, f.onset_s, enc.expect.detected_cycle) == (1, "encoder", "stuck", 1.3, 1301)
    g = tach.make_faults()[0]
    assert (g.joint, g.sensor, tach.expect.isolated) == (5, "tacho", "tacho")


# ---------------------------------------------------------------------------------------------------- closed loop
def _library_or_skip(robot):
    """The robot's C library (built with make ROBOT=<robot> lib when absent), else skip with the reason."""
    try:
        return _clib.binding(robot).L
    except _clib.BindingError as e:
        pytest.skip(f"no C monitor library for {robot} yet: {e}")


@pytest.mark.parametrize("robot", SIX)
def test_closed_loop_fault_free_gives_no_false_alarm(robot):
    _library_or_skip(robot)
    from thmb_host.runner import check_expectations, run_scenario

    s = load_scenario(f"{robot}-fault-free")
    rep = run_scenario(s, plots=False).report
    assert rep["summary"]["cycles"] == s.n_steps and not rep["summary"]["diverged"]
    assert rep["summary"]["false_alarm_count"] == 0 and rep["summary"]["false_detection_count"] == 0
    assert rep["summary"]["monitoring"]["checked_share"] > 0.99
    assert len(rep["summary"]["tracking_error_max"]) == 6
    assert check_expectations(s, rep) == []


@pytest.mark.parametrize("robot", SIX)
@pytest.mark.parametrize("kind", ["encoder-fault", "tacho-fault"])
def test_closed_loop_fault_is_detected_and_isolated(robot, kind):
    _library_or_skip(robot)
    from thmb_host.runner import check_expectations, run_scenario

    s = load_scenario(f"{robot}-{kind}")
    rep = run_scenario(s, plots=False).report
    f = rep["faults"][0]
    assert f["detected_cycle"] is not None and f["isolation_correct"], f
    if kind == "encoder-fault":
        assert f["detected_cycle"] == 1301
    assert check_expectations(s, rep) == []


#: ur5 carrying a part the controller's model knows nothing of: 1.3 kg at the last link's origin, the monitor told
#: 0 .. 1.5 kg (its box: the robot's +-1 % and that payload; thmb_init() accepts up to 3.5 kg with the weighted rows of
#: the true-M factor, 4 kg is refused; docs/robots.md section 8)
UR5_PAYLOAD = {"robot": "ur5", "duration_s": 2.0, "seed": 1, "plant": {"param_error": "random", "payload_kg": 1.3},
               "monitor": {"mode": "box", "payload_max_kg": 1.5}}


def _ur5_payload(**changes):
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in UR5_PAYLOAD.items()}
    for k, v in changes.items():
        if isinstance(v, dict):
            d.setdefault(k, {}).update(v)
        else:
            d[k] = v
    return parse_scenario(d, name="ur5-payload")


@pytest.mark.parametrize("traj,param_seed", [("sine", 1), ("sine", 2), ("multisine", 3)])
def test_ur5_payload_fault_free(traj, param_seed):
    """A payload in the plant of another robot: no false alarm in BOX mode, every sample checked."""
    _library_or_skip("ur5")
    from thmb_host.runner import run_scenario

    s = _ur5_payload(trajectory={"kind": traj}, plant={"param_seed": param_seed})
    rep = run_scenario(s, plots=False).report
    sm = rep["summary"]
    assert sm["cycles"] == s.n_steps and not sm["diverged"]
    assert sm["false_alarm_count"] == 0 and sm["false_detection_count"] == 0
    assert sm["monitoring"]["checked_share"] > 0.99


@pytest.mark.parametrize("joint,sensor,kind,size,isolated", [
    (2, "encoder", "stuck", None, "encoder"), (5, "encoder", "bias", 2e-3, "encoder"),
    (2, "tacho", "stuck", None, "tacho"), (4, "tacho", "bias", 0.05, "tacho")])
def test_ur5_payload_faults(joint, sensor, kind, size, isolated):
    """With the payload: the fault is detected (an encoder fault on its first faulty sample) and isolated to its
    sensor. (A stuck sensor on joint 4 stays PENDING in this box: docs/robots.md section 8.)"""
    _library_or_skip("ur5")
    from thmb_host.runner import run_scenario

    f = {"joint": joint, "sensor": sensor, "kind": kind, "onset_s": 1.3}
    if size is not None:
        f["size"] = size
    rep = run_scenario(_ur5_payload(faults=[f]), plots=False).report
    r = rep["faults"][0]
    assert rep["summary"]["false_alarm_count"] == 0
    assert r["detected_cycle"] is not None and r["isolation_correct"], r
    assert r["isolated_sensor"] == isolated
    if sensor == "encoder":
        assert r["detected_cycle"] == 1301


def test_ur5_payload_grasp_and_release():
    """A part grasped and released on the ur5 (thmb_update_payload, the plant's last link changed mid-run)."""
    _library_or_skip("ur5")
    from thmb_host.runner import run_scenario

    s = _ur5_payload(plant={"payload_kg": 0.0}, monitor={"payload_max_kg": 0.0}, payload_change=[
        {"at_s": 0.8, "plant_kg": 1.3, "monitor_kg": [1.2, 1.4], "hold_steps": 2},
        {"at_s": 1.5, "plant_kg": 0.0, "monitor_kg": [0.0, 0.0], "hold_steps": 2, "plant_delay_steps": 1}])
    rep = run_scenario(s, plots=False).report
    sm = rep["summary"]
    assert sm["cycles"] == s.n_steps and not sm["diverged"]
    assert sm["false_alarm_count"] == 0 and sm["monitoring"]["checked_share"] > 0.99


def test_plant_payload_refuses_a_bad_mass_or_point():
    a = arm("ur5")
    for bad in ((-1.0, [0.0, 0.0, 0.0]), (1.0, [0.0, float("nan"), 0.0]), (float("nan"), [0.0, 0.0, 0.0])):
        with pytest.raises(ValueError, match=r"^payload: mass >= 0 and a finite point needed"):
            a.models(payload=bad)


def test_ur5_payload_too_heavy_is_refused_with_the_reason():
    from thmb_host.scenario import monitor_init_error

    _library_or_skip("ur5")
    msg = monitor_init_error({"mode": "box", "payload_max_kg": 5.0}, "ur5")
    assert msg is not None and msg.startswith("monitor.payload_max_kg: box too wide at joint "), msg
    assert "(largest share: the payload mass)" in msg


def test_six_joint_run_report_trace_and_plots_without_a_c_library(tmp_path, monkeypatch):
    """The whole run pipeline for ur5 (plant, sensors, faults, runner, report, trace CSV, plots) behind the
    pure-Python fixed-threshold monitor of testbed_fakes: needs no C library of the robot. The monitor's
    configuration dict is laid out by the robot's binding (zeros, then the robot's defaults); only
    thmb_config_default() of a library that does not exist yet is replaced."""
    from testbed_fakes import FixedTransport

    from thmb_host import firmware as fw
    from thmb_host import report as rp
    from thmb_host.runner import run_scenario

    def config_without_library(robot=None):
        cfg = _clib.binding(robot).Config()
        for j in range(len(cfg.fixed_pos)):
            cfg.fixed_pos[j], cfg.fixed_vel[j] = 5e-3, 0.05
        return cfg

    monkeypatch.setattr(fw, "default_config", config_without_library)
    s = load_scenario("ur5-encoder-fault").with_changes(duration_s=1.5)
    res = run_scenario(s, transport=FixedTransport(), out_dir=tmp_path)
    rep = res.report
    assert rep["scenario"]["robot"] == "ur5" and rep["summary"]["cycles"] == 1500
    # joint 1 runs on its stuck encoder after 1.3 s (substitution off); the other five track
    assert len(rep["summary"]["tracking_error_max"]) == 6 and max(rep["summary"]["tracking_error_max"][1:]) < 1e-2
    assert len(rep["plant"]["delta"]) == 36 and rep["plant"]["param_names"] == list(arm("ur5").param_names)
    assert rep["monitor_config"]["p_est"] == [float(x) for x in arm("ur5").p_nom_f32]
    assert rep["summary"]["false_alarm_count"] == 0
    f = rep["faults"][0]
    assert (f["joint"], f["sensor"], f["onset_cycle"]) == (1, "encoder", 1301)
    assert f["detected_cycle"] is not None and f["isolated_sensor"] == "encoder"
    back = rp.Trace.from_csv(tmp_path / "trace.csv", "fixed")
    assert back.nj == 6 and back.q_true.shape == (1500, 6)
    assert np.allclose(back.q_true, res.trace.q_true, rtol=1e-8, atol=1e-12)
    assert {"fig1_tach_j1.png", "fig2_enc_j1.png"} <= set(rep["plots"])
    # a tachometer fault on joint 5 gets its own plot
    s5 = load_scenario("ur5-tacho-fault").with_changes(substitution=False)
    rep5 = run_scenario(s5, transport=FixedTransport(), out_dir=tmp_path / "t5").report
    assert rep5["faults"][0]["joint"] == 5 and "fault_tacho_j5.png" in rep5["plots"]
    assert (tmp_path / "t5" / "fault_tacho_j5.png").stat().st_size > 0


def test_campaign_takes_the_robot():
    """A campaign for ur5 (--robot): its jobs are ur5 scenarios with 6-joint gains and trajectories, the bisection
    covers the six joints, and the stored definition (base_data) brings the robot back."""
    from thmb_host.campaign import Campaign

    c = Campaign(robot="ur5", random_draws=1, vertices=(0, 5), fault_joints=(1, 6), fault_kinds=("stuck",),
                 trajectories=("paper", "minjerk"), gains=((400.0, 40.0),))
    jobs = c.job_list()
    assert {j.scenario.robot for j in jobs} == {"ur5"} and all(len(j.scenario.kp) == 6 for j in jobs)
    assert {len(j.scenario.trajectory.get("offset", j.scenario.trajectory.get("waypoints", [[0] * 6])[0]))
            for j in jobs} == {6}
    assert sorted({t.joint for t in c.mdd_list()}) == [1, 2, 3, 4, 5, 6]
    back = Campaign.from_dict(c.to_dict())
    assert back.job_list()[0].scenario.robot == "ur5"
    assert c.to_dict()["base_data"]["robot"] == "ur5"

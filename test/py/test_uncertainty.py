"""Realistic uncertainty (issue 14) on the harness side: the payload map and the out-of-span columns against
Pinocchio, the scenario keys, the refusal messages (harness and thmb-monitor print the same line), a grasp and a
release in closed loop on the full Pinocchio arm.

The C-side proofs (the eps oracle against the 512-vertex maximum, the forcing-bound oracle, the refusals' reports,
the box change) are in test/unit/test_monitor.c; the campaigns at +-20 % and 0..2.5 kg in test_closed_loop_proofs.py.
"""
from __future__ import annotations

import ctypes as C
import os
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from robot_oracle import payload_phi
from thmb_host import _clib, puma, runner
from thmb_host import firmware as fw
from thmb_host import report as rp
from thmb_host.scenario import ScenarioError, load_scenario, monitor_init_error, parse_scenario

ROOT = Path(__file__).resolve().parents[2]
NPX = 13


def test_payload_map_is_the_regrouping():
    """The generated map (C data) equals thmb_host.puma.payload_map() (the regrouping), entry by entry."""
    L = _clib.lib()
    cmap = np.array(list((C.c_float * (NPX * 10)).in_dll(L, "thmb_model_gen_payload_map")),
                    dtype=np.float32).reshape(NPX, 10)
    assert np.allclose(cmap, puma.payload_map().astype(np.float32), rtol=0, atol=1e-7)


def test_payload_on_the_full_arm_is_in_the_extended_span():
    """A 2.5 kg point mass at the wrist centre on the Pinocchio arm (products of inertia dropped, so only the payload
    leaves the 9-parameter span): rnea = Y (p + m b_base) + Yx (m b_x) + tau0, with the C regressor and out-of-span
    columns, over 300 random states, to float precision; the out-of-span part alone is up to ~0.8 N m."""
    L = _clib.lib()
    fp = C.POINTER(C.c_float)
    L.thmb_model_gen_regressor_x.argtypes = [C.POINTER(_clib.Trig), fp, fp, fp]
    L.thmb_model_gen_regressor_x.restype = None
    m = puma.PAYLOAD_RATED_KG
    b = puma.payload_map() @ payload_phi(puma.PAYLOAD_POINT)
    model, data = puma.pinocchio_model(drop_products=True, payload=(m, puma.PAYLOAD_POINT))
    cm = fw.Model()
    rng = np.random.default_rng(7)
    worst = out_of_span = 0.0
    for _ in range(300):
        q = rng.uniform(-np.pi, np.pi, 3).astype(np.float32).astype(float)
        qd = rng.uniform(-2, 2, 3).astype(np.float32).astype(float)
        qdd = rng.uniform(-5, 5, 3).astype(np.float32).astype(float)
        tau = pin.rnea(model, data, q, qd, qdd)
        Y = cm.regressor(q, qd, qdd).astype(float)
        t = cm._trig(q)
        Yx = np.zeros((3, 4), dtype=np.float32)
        a = np.ascontiguousarray(qd, dtype=np.float32)
        c = np.ascontiguousarray(qdd, dtype=np.float32)
        L.thmb_model_gen_regressor_x(C.byref(t), a.ctypes.data_as(fp), c.ctypes.data_as(fp), Yx.ctypes.data_as(fp))
        pred = Y @ (puma.P_AKB + m * b[:9]) + Yx.astype(float) @ (m * b[9:]) + np.array([0, 0, puma.IA3 * qdd[2]])
        worst = max(worst, float(np.abs(pred - tau).max() / max(1.0, np.abs(tau).max())))
        out_of_span = max(out_of_span, float(np.abs(Yx.astype(float) @ (m * b[9:])).max()))
    print(f"payload 2.5 kg: worst relative |rnea - Y p - Yx px| = {worst:.2e}; out-of-span torque up to "
          f"{out_of_span:.3f} N m")
    assert worst < 2e-6
    assert out_of_span > 0.3


def test_scenario_payload_keys():
    s = parse_scenario({"plant": {"payload_kg": 1.5, "payload_point": [0.0, 0.4, 0.0]},
                        "monitor": {"dp_rel": 0.2, "payload_max_kg": 2.5},
                        "payload_change": [{"at_s": 1.0, "plant_kg": 0.0, "monitor_kg": [0.0, 0.1]}]})
    assert s.payload_kg == 1.5 and list(s.payload_point) == [0.0, 0.4, 0.0]
    assert s.payload_changes == [{"at_s": 1.0, "plant_kg": 0.0, "monitor_kg": [0.0, 0.1], "hold_steps": 1,
                                  "plant_delay_steps": 0}]
    assert list(parse_scenario({}).payload_point) == list(puma.PAYLOAD_POINT)
    cfg = runner.monitor_config(s)
    assert cfg["dp_rel"] == [pytest.approx(0.2)] * 9 and cfg["payload_max_kg"] == 2.5
    # the plant's box is the monitor's arm box max(dp, dp_rel |p_est|)
    box = runner.prepare(s).box
    assert np.allclose(box, np.maximum(0.003, 0.2 * np.abs(np.float32(puma.P_AKB))), rtol=1e-6)


@pytest.mark.parametrize("table,msg", [
    ({"plant": {"payload_kg": -1}}, "plant.payload_kg: must be >= 0"),
    ({"plant": {"payload_point": [0, 1]}}, "plant.payload_point: must be a number or a list of 3"),
    ({"payload_change": [{"at_s": 1.0, "plant_kg": 1.0}]}, "payload_change[0].monitor_kg: required"),
    ({"payload_change": [{"at_s": 9.0, "plant_kg": 1.0, "monitor_kg": [0, 1]}]}, "payload_change[0].at_s: must be <"),
    ({"payload_change": [{"at_s": 1.0, "plant_kg": 1.0, "monitor_kg": [2, 1]}]}, "payload_change[0].monitor_kg: must be"),
    ({"payload_change": [{"at_s": 1.0, "plant_kg": 1.0, "monitor_kg": [0, 1], "hold": 2}]},
     "payload_change[0].hold: unknown key"),
    ({"payload_change": {"at_s": 1.0}}, "payload_change: must be an array of tables"),
])
def test_scenario_payload_errors(table, msg):
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(table)
    assert str(ei.value).startswith(msg), str(ei.value)


# the refusals, each with the message both sides print (issue 14, "Clear refusals")
REFUSALS = [
    ({"dp": 0.0, "dp_rel": 0.35}, r"monitor.dp_rel: box too wide at joint 1: eps 0.863 >= 0.8 at q = [0, 1.5, 1.78] "
                                  r"(largest share: parameter ZZ1R)"),
    ({"payload_max_kg": 30.0}, "monitor.payload_max_kg: box too wide at joint 3: eps 0.91 >= 0.8 at q = [0, -3.14, -0.41] "
                               "(largest share: the payload mass)"),
    ({"dp": [0.003] * 7 + [2.0, 0.003]}, "monitor.dp: box too wide at joint 3:"),
    ({"dp_rel": [0.0, 0.0, -0.1] + [0.0] * 6}, "monitor.dp_rel[2]: -0.1 is out of range (limit 0; "
                                               "THMB_ERR_CFG_PARAM_RANGE)"),
    ({"payload_min_kg": 2.0, "payload_max_kg": 1.0}, "monitor.payload_max_kg: 1 is out of range (limit 2; "
                                                     "THMB_ERR_CFG_PAYLOAD)"),
    ({"payload_point": [0.0, 20.0, 0.0]}, "monitor.payload_point[1]: 20 is out of range (limit 10;"),
    ({"payload_com": [-0.1, 0.0, 0.0]}, "monitor.payload_com[0]: -0.1 is out of range"),
    ({"p_est": [-20.0] + [float(x) for x in np.float32(puma.P_AKB[1:])]},
     "monitor.p_est: the estimated inertia matrix is not provably positive definite"),
]


@pytest.mark.parametrize("monitor,msg", REFUSALS, ids=[m.split(":")[0] + str(i) for i, (_, m) in enumerate(REFUSALS)])
def test_refusals_name_the_culprit(monitor, msg, tmp_path):
    err = monitor_init_error(monitor)
    assert err is not None and err.startswith(msg), err
    # a scenario run refuses with the same message
    with pytest.raises(ScenarioError) as ei:
        runner.simulate(parse_scenario({"duration_s": 0.01, "monitor": monitor}))
    assert str(ei.value) == err
    # thmb-monitor prints the same line for the same [monitor] table
    daemon = Path(os.environ.get("THMB_MONITOR", ROOT / "build" / "host" / "thmb-monitor"))
    if not daemon.exists():
        pytest.skip(f"{daemon} not built (make thmb-monitor)")
    cfg = tmp_path / "m.toml"
    vals = {k: (v if isinstance(v, list) else [v]) for k, v in monitor.items()}
    cfg.write_text("[monitor]\n" + "".join(f"{k} = [{', '.join(repr(float(x)) for x in v)}]\n" if len(v) > 1 else
                                             f"{k} = {float(v[0])!r}\n" for k, v in vals.items()))
    r = subprocess.run([str(daemon), "--can", "vcan-none", "--config", str(cfg)], capture_output=True, text=True,
                       timeout=30)
    assert r.returncode == 3, r.stderr
    assert f"thmb-monitor: {err}\n" in r.stderr, r.stderr


def test_update_refusal_message():
    m = fw.Monitor()
    with pytest.raises(fw.RefusedError) as ei:
        m.update_payload(0.0, 5000.0)
    assert str(ei.value) == "monitor.payload_max_kg: 5000 is out of range (limit 1000; THMB_ERR_CFG_PAYLOAD)"
    with pytest.raises(fw.RefusedError) as ei:
        m.update_payload(0.0, 30.0)
    assert str(ei.value).startswith("monitor.payload_max_kg: box too wide at joint 3: eps")
    m.update_payload(0.0, 2.5)
    assert m.diag().box_updates == 1


def test_grasp_and_release_closed_loop():
    """The shipped payload-grasp scenario: +-20 % box, a 2.5 kg part grasped at 1.3 s and released at 1.4 s (the
    plant leaves the part one step after the call): no false alarm, the union steps flagged, no step unchecked but
    the first; the same run with the monitor not told raises alarms (the test can fail)."""
    s = load_scenario("payload-grasp")
    for traj_kd in (None, 10.0):
        sc = s if traj_kd is None else s.with_changes(kd=np.full(3, traj_kd))
        sim = runner.simulate(sc)
        rep = rp.build_report(sim, "box")
        o = sim.monitors["box"].out_raw
        fl = o["flags"].astype(np.int64)
        union = np.nonzero(fl & fw.FLAG_BOX_UNION)[0].tolist()
        unchecked = np.nonzero(fl & fw.FLAG_NOT_CHECKED)[0].tolist()
        assert rep["summary"]["false_alarm_count"] == 0
        assert union == [1300, 1301, 1400, 1401], union
        assert unchecked == [0], unchecked[:5]
        assert not np.any(fl & (fw.FLAG_MODEL_FALLBACK | fw.FLAG_WIDE_BOUND))
        assert sim.monitors["box"].diag["box_updates"] == 2
        mr = rep["summary"]["max_ratio_fault_free"]
        print(f"grasp/release, kd {traj_kd or 40.0:g}: 0 false alarms, worst ratio "
              f"{max(max(v) for v in mr.values()):.3f}; union steps {union}")
    blind = s.with_changes(payload_changes=[dict(c, monitor_kg=[0.0, 0.0]) for c in s.payload_changes])
    rep = rp.build_report(runner.simulate(blind), "box")
    print(f"the same grasp, monitor not told: {rep['summary']['false_alarm_count']} alarms")
    assert rep["summary"]["false_alarm_count"] > 0

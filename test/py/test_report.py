"""Run outputs: report schema thmb-report/1, CSV trace, detection/false-alarm semantics, fault stream in the loop."""
import json

import numpy as np
import pytest

from testbed_fakes import FixedTransport
from thmb_host import report as rp
from thmb_host.runner import run_scenario, simulate
from thmb_host.scenario import load_scenario, parse_scenario

FIXED = {"fixed_pos": [3e-4] * 3, "fixed_vel": [5e-3] * 3}


def paper_fault(**kw):
    return load_scenario("paper-encoder-fault").with_changes(monitor=FIXED, **kw)


@pytest.fixture(scope="module")
def fake_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    return run_scenario(paper_fault(), transport=FixedTransport(), out_dir=out), out


def test_report_validates_and_round_trips(fake_run):
    res, out = fake_run
    assert rp.validate_report(res.report) == []
    back = json.loads((out / "report.json").read_text())
    assert rp.validate_report(back) == []
    assert back["schema"] == "thmb-report/1"
    assert back["scenario"]["name"] == "paper-encoder-fault"
    assert back["monitor_config"]["fixed_pos"] == pytest.approx([3e-4] * 3)
    assert {"fig1_tach_j1.png", "fig2_enc_j1.png"} <= set(back["plots"])
    for p in back["plots"]:
        assert (out / p).stat().st_size > 10000


def test_fault_entry_semantics(fake_run):
    res, _ = fake_run
    f = res.report["faults"][0]
    assert (f["joint"], f["sensor"], f["kind"], f["onset_cycle"]) == (1, "encoder", "stuck", 1301)
    assert f["detected_cycle"] == 1301 and f["latency_cycles"] == 0 and f["detected_s"] == pytest.approx(1.301)
    assert f["isolated_sensor"] == "encoder" and f["isolation_correct"]


def test_csv_trace(fake_run):
    res, out = fake_run
    cols = rp.read_csv(out / "trace.csv")
    assert len(cols["cycle"]) == 2000 and cols["cycle"][1300] == 1300 and cols["t"][1300] == pytest.approx(1.3)
    for name in rp.Trace.PER_JOINT:
        for j in (1, 2, 3):
            assert f"{name}_j{j}" in cols, name
    for c in ("status", "flags"):
        assert c in cols
    assert np.allclose(cols["e_true_j1"], cols["q_des_j1"] - cols["q_true_j1"], atol=1e-8)
    # the stuck encoder reports its cycle-1300 value from cycle 1301 on
    assert np.all(cols["q_enc_j1"][1301:] == cols["q_enc_j1"][1300])
    back = rp.Trace.from_csv(out / "trace.csv", "box")
    assert np.allclose(back.a["enc_residual"], res.trace.a["enc_residual"], rtol=1e-7, atol=1e-12)


def test_fault_changes_only_the_sensor():
    """Bit-identical to the fault-free run up to the first faulty sample; then only the faulty sensor differs
    in that sample (the plant reacts one step later, through the controller)."""
    a = simulate(paper_fault(), transport=FixedTransport())
    b = simulate(paper_fault(faults=[]), transport=FixedTransport())
    k0 = 1301
    assert np.array_equal(a.sim.x[:k0 + 1], b.sim.x[:k0 + 1])
    ia, ib = a.in_raw[:k0 + 1], b.in_raw[:k0 + 1]
    for f in ("q_des", "qd_des", "qdd_des", "qd_tach", "enc_valid", "tach_valid"):
        assert np.array_equal(ia[f], ib[f]), f
    assert np.array_equal(ia["q_enc"][:k0], ib["q_enc"][:k0])
    assert np.array_equal(ia["q_enc"][k0, 1:], ib["q_enc"][k0, 1:])
    assert ia["q_enc"][k0, 0] == ib["q_enc"][k0 - 1, 0] != ib["q_enc"][k0, 0]
    assert not np.array_equal(a.sim.x[k0 + 2], b.sim.x[k0 + 2])


@pytest.mark.parametrize("kind,size", [("bias", 1e-3), ("drift", 0.1), ("gain", 0.1), ("zero", None),
                                        ("dropout", None), ("noise", 2e-3), ("intermittent", 1e-3)])
def test_each_fault_kind_in_the_loop(kind, size):
    """In the closed loop, the monitor receives exactly the healthy reading transformed by the fault."""
    f = {"joint": 2, "sensor": "tacho", "kind": kind, "onset_s": 0.2}
    if size is not None:
        f["size"] = size
    s = parse_scenario({"duration_s": 0.4, "faults": [f], "monitor": FIXED})
    sim = simulate(s, transport=FixedTransport())
    from thmb_host.faults import Fault

    healthy = sim.sim.x[:sim.n, 4] + sim.sim.noise[:sim.n, 1]       # joint-2 true velocity + tachometer noise
    ref, valid = Fault(**{k: v for k, v in s.faults[0].items()}).series(healthy, s.dt_s)
    got = sim.in_raw["qd_tach"][:sim.n, 1].astype(float)
    assert np.array_equal(sim.in_raw["tach_valid"][:sim.n, 1], valid)
    ok = valid
    assert np.allclose(got[ok], ref[ok].astype(np.float32), rtol=0, atol=1e-6)
    assert np.all(np.isnan(got[~ok]))


def test_false_alarm_accounting():
    """A FIXED threshold below the noise gives false alarms; each is listed with value and the crossed bound."""
    s = parse_scenario({"duration_s": 0.3, "monitor": {"fixed_pos": [3e-4] * 3, "fixed_vel": [1e-4] * 3}})
    res = run_scenario(s, transport=FixedTransport())
    rep = res.report
    assert rep["summary"]["false_alarm_count"] == len(rep["false_alarms"]) > 0
    for a in rep["false_alarms"]:
        assert a["sensor"] == "tacho" and abs(a["value"]) > abs(a["bound"]) and abs(a["bound"]) == pytest.approx(1e-4)
    assert rep["summary"]["false_detection_count"] == 3      # the fake latches each joint's tachometer
    assert rp.validate_report(rep) == []


def test_validate_report_finds_problems():
    assert "missing key schema" in rp.validate_report({})
    bad = {"schema": "x", "faults": [{}], "false_alarms": [{}], "summary": {}}
    errs = rp.validate_report(bad)
    assert any("faults[0]: missing onset_cycle" in e for e in errs)
    assert any("false_alarms[0]: missing bound" in e for e in errs)
    assert any(e.startswith("schema:") for e in errs)


def test_real_monitor_report_schema(tmp_path):
    res = run_scenario(load_scenario("paper-encoder-fault").with_changes(duration_s=1.5), out_dir=tmp_path,
                       plots=False)
    assert rp.validate_report(res.report) == []
    assert res.report["tool"]["transport"] == "inprocess"
    assert res.report["diag"]["steps"] == 1500
    assert set(res.report["summary"]["step_status"]) == {"THMB_OK"}

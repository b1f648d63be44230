"""Scenario files: the shipped ones load, every validation error names its key, defaults are filled in."""
import re
from pathlib import Path

import pytest

from thmb_host import _clib
from thmb_host.scenario import MONITOR_FIELDS, SCENARIO_DIR, ScenarioError, load_scenario, parse_scenario

SHIPPED = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def test_required_scenarios_are_shipped():
    for name in ("paper-fault-free", "paper-encoder-fault", "tacho-fault", "drift-fault", "underdamped"):
        assert name in SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_scenarios_load(name):
    s = load_scenario(name)
    assert s.name == name and s.n_steps > 0
    assert s.to_dict()["name"] == name


def test_paper_scenarios_say_what_the_paper_says():
    s = load_scenario("paper-encoder-fault")
    f = s.make_faults()[0]
    assert (f.joint, f.sensor, f.kind, f.onset_s) == (1, "encoder", "stuck", 1.3)
    assert f.bind(s.dt_s, s.n_steps).k_on == 1301
    assert s.expect.detected_cycle == 1301
    t = s.trajectory
    assert t["offset"] == [0.0, 0.3, -0.5] and t["amplitude"] == [0.8, 0.5, 0.6] and t["omega"] == [1.5, 2.0, 2.5]
    u = load_scenario("underdamped")
    assert list(u.kp) == [400.0] * 3 and list(u.kd) == [10.0] * 3


def test_monitor_fields_mirror_the_c_config():
    assert list(MONITOR_FIELDS) == [f[0] for f in _clib.Config._fields_]


def test_defaults():
    s = parse_scenario({})
    assert s.duration_s == 2.0 and s.dt_s == 1e-3 and s.n_steps == 2000
    assert s.trajectory["kind"] == "sine" and s.param_error == "random" and not s.faults
    assert list(s.kp) == [400.0] * 3 and list(s.kd) == [40.0] * 3 and s.substeps == 4


CASES = [
    ({"faults": [{"joint": 1, "sensor": "encoder", "kind": "stuck", "onset_s": -1}]},
     "faults[0].onset_s: must be >= 0 (got -1)"),
    ({"faults": [{"joint": 4, "sensor": "encoder", "kind": "stuck", "onset_s": 1}]}, "faults[0].joint:"),
    ({"faults": [{"joint": 1, "sensor": "gyro", "kind": "stuck", "onset_s": 1}]}, "faults[0].sensor:"),
    ({"faults": [{"joint": 1, "sensor": "encoder", "kind": "bias", "onset_s": 1}]}, "faults[0].size: required"),
    ({"faults": [{"joint": 1, "sensor": "encoder", "kind": "stuck", "onset_s": 9}]}, "faults[0].onset_s: must be <"),
    ({"faults": [{"joint": 1, "sensor": "encoder", "kind": "stuck", "onset_s": 1, "colour": 2}]},
     "faults[0].colour: unknown key"),
    ({"faults": [{"sensor": "encoder", "kind": "stuck", "onset_s": 1}]}, "faults[0].joint: required"),
    ({"faults": [{"joint": 1, "sensor": "tacho", "kind": "intermittent", "onset_s": 1, "size": 1, "on_s": 2,
                  "period_s": 1}]}, "faults[0].on_s: must be <="),
    ({"duration_s": 0}, "duration_s: must be > 0"),
    ({"dt_s": 1.0}, "dt_s: must be <= 0.02"),
    ({"duration_s": 1.0005}, "duration_s: must be a whole number"),
    ({"bogus": 1}, "bogus: unknown key"),
    ({"controller": {"kp": -1}}, "controller.kp[0]: must be > 0"),
    ({"controller": {"kd": [1, 2]}}, "controller.kd: must be a number or a list of 3"),
    ({"controller": {"gain": 1}}, "controller.gain: unknown key"),
    ({"controller": {"substitution": 1}}, "controller.substitution: must be true or false"),
    ({"plant": {"param_error": "huge"}}, "plant.param_error: must be one of"),
    ({"plant": {"vertex": 512, "param_error": "vertex"}}, "plant.vertex: must be <= 511"),
    ({"plant": {"param_error": "explicit"}}, "plant.delta: required"),
    ({"plant": {"delta": [0] * 9}}, "plant.delta: only allowed"),
    ({"plant": {"substeps": 2}}, "plant.substeps: must be >= 4"),
    ({"sensors": {"encoder_res": -1e-4}}, "sensors.encoder_res[0]: must be >= 0"),
    ({"sensors": {"tach_noise": "loud"}}, "sensors.tach_noise: must be a number or a list"),
    ({"trajectory": {"kind": "circle"}}, "trajectory.kind: must be one of"),
    ({"trajectory": {"omega": [1, 2, float("nan")]}}, "trajectory.omega[2]: must be finite"),
    ({"trajectory": {"kind": "minjerk", "waypoints": [[0, 0, 0]]}}, "trajectory.waypoints: needs at least 2"),
    ({"trajectory": {"kind": "minjerk", "durations": [0.4, 0, 0.4]}}, "trajectory.durations[1]: must be > 0"),
    ({"monitor": {"mode": "l1"}}, "monitor.mode: must be one of"),
    ({"monitor": {"kpp": 1}}, "monitor.kpp: unknown key"),
    ({"monitor": {"dp": [0.003] * 8}}, "monitor.dp: must be a number or a list of 9"),
    ({"monitor": {"persist_k": 1.5}}, "monitor.persist_k: must be an integer"),
    ({"expect": {"isolated": "both"}}, "expect.isolated: must be one of"),
    ({"monitor": {"substitution": True}}, "monitor.substitution: must equal controller.substitution"),
    ({"monitor": {"dt_s": 0.002}}, "monitor.dt_s: must equal dt_s"),
    ({"expect": {"modes": ["l1"]}}, "expect.modes: must be a list"),
]


@pytest.mark.parametrize("table,msg", CASES, ids=[c[1].split(":")[0] for c in CASES])
def test_errors_name_the_key(table, msg):
    with pytest.raises(ScenarioError) as ei:
        parse_scenario(table)
    assert str(ei.value).startswith(msg), str(ei.value)


def test_file_errors(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("duration_s = = 2\n")
    with pytest.raises(ScenarioError, match="TOML syntax error"):
        load_scenario(bad)


def test_monitor_table_is_flat_and_daemon_readable():
    """The [monitor] table of every shipped scenario uses thmb_config_t names, numbers/arrays, mode as a string."""
    import tomllib

    for p in SCENARIO_DIR.glob("*.toml"):
        mon = tomllib.loads(p.read_text()).get("monitor", {})
        for k, v in mon.items():
            assert k in MONITOR_FIELDS
            assert isinstance(v, (int, float, str, bool, list)) and not isinstance(v, dict)
            if k == "mode":
                assert v in ("box", "paper-l2", "fixed")


def test_docs_cover_every_key():
    doc = (Path(__file__).resolve().parents[2] / "docs" / "scenarios.md").read_text()
    keys = set(re.findall(r"^\| `([a-z_0-9]+)`", doc, re.M))
    for k in ("duration_s", "dt_s", "seed", "kind", "offset", "amplitude", "omega", "phase", "t0_s", "waypoints",
              "durations", "dwell", "position", "kp", "kd", "substitution", "param_error", "vertex", "delta", "box",
              "param_seed", "drop_products", "substeps", "gravity", "friction_viscous", "friction_coulomb",
              "coulomb_vel", "initial_error_q", "initial_error_qd", "backend", "jerk", "encoder_res", "tach_noise",
              "noise_seed", "joint", "sensor", "onset_s", "size", "value", "duration_s", "period_s", "on_s",
              "modes", "detected_cycle", "isolated", "false_alarms", "latency_max", "tracking_error_max",
              "payload_kg", "payload_point", "at_s", "plant_kg", "monitor_kg", "hold_steps", "plant_delay_steps",
              "dp_rel"):
        assert k in keys, k

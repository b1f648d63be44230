"""tools/sharpness.py for a robot that is not the default (`make ROBOT=<name> sharpness`): its set-ups come from its
robot.toml, its table has a row per joint, and one bisection of it runs through the robot's own C monitor.

The full tables (docs/sharpness.md, docs/sharpness-<robot>.md) take minutes and are written by the command, not here.
"""
from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np

from thmb_host import campaign as cp
from thmb_host.robot import load_robot
from thmb_host.scenario import monitor_init_error

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("sharpness", ROOT / "tools" / "sharpness.py")
sharpness = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sharpness)


def test_robot_setups_come_from_robot_toml():
    unc = load_robot("ur5").uncertainty
    names = [s[0] for s in sharpness.robot_setups(load_robot("ur5"))]
    assert names == ["exact model", "half the default", "robot default"]
    exact, half, default = (s[1] for s in sharpness.robot_setups(load_robot("ur5")))
    assert exact == {"dp": 0.0, "dp_rel": 0.0}
    assert default == {}  # a scenario without [monitor] gets the robot's box
    for k in ("dp", "dp_rel"):
        np.testing.assert_allclose(half[k], 0.5 * np.atleast_1d(unc[k]))
    # the set-ups are boxes the robot's C monitor takes (thmb_init_report through the robot's libthmb.so)
    for _, mon, _ in sharpness.robot_setups(load_robot("ur5")):
        assert monitor_init_error(mon, robot="ur5") is None


def test_robot_table_has_every_joint():
    setups = sharpness.robot_setups(load_robot("puma560-6"))
    data = {n: {(k, s, j): {"mdd": 1e-3 * j, "note": None} for k, s, _ in sharpness.KINDS for j in range(1, 7)}
            for n, _, _ in setups}
    rows = sharpness.table(data, setups, 6).splitlines()
    assert len(rows) == 2 + 4 * 6
    assert rows[2].startswith("| encoder bias [rad] | 1 | 0.001 |")
    assert rows[-1].startswith("| tacho drift [rad/s^2] | 6 | 0.006 |")


def test_one_robot_bisection_runs_on_its_monitor():
    """Encoder bias on ur5's joint 6 with the exact model: found between 0.5 and 3 LSB (1e-4 rad each)."""
    t = [x for x in sharpness.tasks_for({"dp": 0.0, "dp_rel": 0.0}, 0.0, seed=11, robot="ur5")
         if (x.kind, x.sensor, x.joint) == ("bias", "encoder", 6)]
    assert len(t) == 1 and t[0].base.robot == "ur5" and t[0].base.nj == 6
    t[0].rel_tol = 0.3
    r = cp.run_mdd(t[0])
    assert r["note"] is None and r["mdd"] is not None
    assert 0.5e-4 <= r["mdd"] <= 3e-4, r
    assert math.isclose(r["bracket"][1], r["mdd"]) and r["bracket"][0] < r["mdd"]

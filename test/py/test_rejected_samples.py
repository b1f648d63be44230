"""Rejected samples never raise a fault, whichever value the controller used for them.

Without substitution the monitor cannot know whether the controller used its own fresh reading of a sample the
monitor rejected (a frame lost between sensor and monitor only) or held its last one. Replaying the paper's
fault-free inputs with whole encoder / tachometer / desired samples rejected must give no fault in either
configuration. (Found by the HIL bad-traffic suite: without the controller-value term a rejected encoder
frame made the joint-3 tachometer test fire on the next cycle, ratio 1.09.)"""
from __future__ import annotations

import numpy as np
import pytest

from thmb_host import runner, scenario
from thmb_host.firmware import Monitor, config_from_dict

from pathlib import Path

SCEN = Path(__file__).resolve().parents[2] / "host" / "scenarios" / "paper-fault-free.toml"


@pytest.fixture(scope="module")
def inputs():
    sc = scenario.load_scenario(SCEN)
    return sc, runner.run_scenario(sc, record_inputs=True).inputs


@pytest.mark.parametrize("substitution", [False, True])
def test_rejected_samples_raise_no_fault(inputs, substitution):
    sc, ins = inputs
    cfg = config_from_dict(sc.monitor)
    cfg.substitution = substitution
    m = Monitor(cfg)
    rng = np.random.default_rng(5)
    rejected = 0
    for k, inp in enumerate(ins[:600]):
        ev, tv = list(inp.enc_valid), list(inp.tach_valid)
        qdd = list(inp.qdd_des)
        if k % 8 == 2 or rng.random() < 0.05:
            ev = [False] * 3
        if k % 8 == 4 or rng.random() < 0.05:
            tv = [False] * 3
        if k % 8 == 6:
            qdd[2] = float("inf")
        rejected += (not all(ev)) + (not all(tv))
        r = m.step(inp.cycle, inp.q_des, inp.qd_des, qdd, inp.q_enc, inp.qd_tach, ev, tv)
        for j in range(3):
            J = r.out.joint[j]
            assert J.isolation == 0, (k, j, J.isolation, J.enc.ratio, J.tach.ratio)
            assert not J.enc.fault and not J.tach.fault
    assert rejected > 100
    assert m.diag().rejected[1] > 0

"""Report rules with several faults on one joint (docs/report-schema.md, "Several faults on one joint").

Closed-loop runs on the test bed (substitution on): every combination of a first and a second fault on joint 2
(encoder or tachometer, each), plus the pure rule on hand-made isolation histories (PENDING and ESCALATED before
the second onset, a fault that ends, a false detection that masks the fault)."""
from types import SimpleNamespace

import numpy as np
import pytest

from thmb_host import report as rp
from thmb_host.runner import run_scenario
from thmb_host.scenario import parse_scenario

SIZES = {("encoder", "bias"): 2e-3, ("tacho", "bias"): 0.05, ("encoder", "stuck"): None, ("tacho", "zero"): None}


def two_faults(first: str, second: str, kind2: str = "bias"):
    faults = []
    for sensor, kind, t in ((first, "bias", 0.5), (second, kind2, 0.9)):
        f = {"joint": 2, "sensor": sensor, "kind": kind, "onset_s": t}
        if SIZES[(sensor, kind)] is not None:
            f["size"] = SIZES[(sensor, kind)]
        faults.append(f)
    s = parse_scenario({"duration_s": 1.2, "controller": {"substitution": True}, "faults": faults}, name="two")
    return run_scenario(s, plots=False).report


@pytest.mark.parametrize("first,second", [("encoder", "tacho"), ("tacho", "encoder")])
def test_second_fault_on_the_other_sensor(first, second):
    rep = two_faults(first, second)
    assert rp.validate_report(rep) == []
    f1, f2 = rep["faults"]
    assert f1["detected_cycle"] == 501 and f1["isolated_sensor"] == first and f1["isolation_correct"]
    assert not f1["declared_before_onset"]
    # the second fault is credited with the event that follows it: BOTH, correct since both sensors are faulty
    assert not f2["declared_before_onset"]
    assert f2["detected_cycle"] is not None and 901 <= f2["detected_cycle"] <= 906, f2
    assert f2["latency_cycles"] == f2["detected_cycle"] - 901
    assert f2["isolated_sensor"] == "both" and f2["isolated_cycle"] == f2["detected_cycle"]
    assert f2["isolation_correct"]
    assert rep["summary"]["faults_detected"] == 2 and rep["summary"]["faults_isolated_correctly"] == 2


@pytest.mark.parametrize("sensor,kind2", [("encoder", "stuck"), ("tacho", "zero")])
def test_second_fault_on_the_same_sensor_is_masked(sensor, kind2):
    rep = two_faults(sensor, sensor, kind2)
    f1, f2 = rep["faults"]
    assert f1["detected_cycle"] == 501 and f1["isolated_sensor"] == sensor and f1["isolation_correct"]
    # already declared faulty for this sensor before it began: no detection of its own
    assert f2["declared_before_onset"]
    assert f2["detected_cycle"] is None and f2["latency_cycles"] is None
    assert f2["isolated_sensor"] == sensor and f2["isolated_cycle"] == 501 and f2["isolation_correct"]
    assert rep["summary"]["faults_detected"] == 1


# ---------------------------------------------------------------------------------------------- the pure rule
def fake_fault(sensor, k_on, k_end=10 ** 9, joint=1):
    return SimpleNamespace(joint=joint, sensor=sensor, kind="bias", onset_s=k_on * 1e-3, k_on=k_on, k_end=k_end,
                           describe=lambda: {})


def entry(f, iso, faults, tests=None):
    n = len(iso)
    jo = {"enc": {"tests": np.zeros((n, 3), dtype=np.uint8)}, "tach": {"tests": np.zeros((n, 3), dtype=np.uint8)}}
    if tests is not None:
        jo[tests[0]]["tests"][tests[1]:, 0] = 1
    return rp.fault_entry(f, np.asarray(iso), jo, n, 1e-3, faults)


def hist(*segments):
    """An isolation history from (state, cycles) segments."""
    return np.concatenate([np.full(c, s, dtype=np.uint8) for s, c in segments])


def test_rule_first_fault_from_none():
    f = fake_fault("encoder", 100)
    e = entry(f, hist((0, 103), (1, 50), (2, 47)), [f], tests=("enc", 101))
    assert e["detected_cycle"] == 103 and e["latency_cycles"] == 3
    assert e["isolated_sensor"] == "encoder" and e["isolated_cycle"] == 153 and e["isolation_correct"]
    assert e["first_exceedance_cycle"] == 101 and not e["declared_before_onset"]


def test_rule_second_fault_after_pending_is_credited_with_the_next_event():
    f1, f2 = fake_fault("tacho", 50), fake_fault("encoder", 100)
    iso = hist((0, 60), (1, 60), (2, 80))            # PENDING at 60 (first fault), ENCODER at 120
    e1, e2 = entry(f1, iso, [f1, f2]), entry(f2, iso, [f1, f2])
    assert e1["detected_cycle"] == 60 and e1["isolated_sensor"] == "encoder" and not e1["isolation_correct"]
    assert e2["detected_cycle"] == 120 and e2["isolated_sensor"] == "encoder" and e2["isolation_correct"]


def test_rule_both_only_correct_when_both_faulty():
    f1 = fake_fault("encoder", 50, k_end=90)           # healthy again from cycle 90
    f2 = fake_fault("tacho", 100)
    iso = hist((0, 50), (2, 60), (4, 90))              # ENCODER at 50, BOTH at 110
    e2 = entry(f2, iso, [f1, f2])
    assert e2["detected_cycle"] == 110 and e2["isolated_sensor"] == "both"
    assert not e2["isolation_correct"]                 # the encoder was no longer faulty at 110
    g1 = fake_fault("encoder", 50)
    assert entry(f2, iso, [g1, f2])["isolation_correct"]


def test_rule_false_detection_masks_the_fault():
    f = fake_fault("tacho", 100)
    iso = hist((0, 40), (3, 160))                      # TACHO at 40, before the tacho fault began
    e = entry(f, iso, [f])
    assert e["declared_before_onset"] and e["detected_cycle"] is None
    assert e["isolated_sensor"] == "tacho" and e["isolated_cycle"] == 40
    # declared for the other sensor: not masked, credited with the next event
    g = fake_fault("encoder", 100)
    e = entry(g, hist((0, 40), (3, 100), (4, 60)), [g])
    assert not e["declared_before_onset"] and e["detected_cycle"] == 140 and e["isolated_sensor"] == "both"
    assert not e["isolation_correct"]                  # the tachometer was never faulty


def test_rule_escalated_and_pending():
    f = fake_fault("encoder", 100)
    e = entry(f, hist((0, 130), (1, 3000), (5, 70)), [f])
    assert e["detected_cycle"] == 130 and e["escalated_cycle"] == 3130
    assert e["isolated_sensor"] == "escalated" and not e["isolation_correct"]
    e = entry(f, hist((0, 130), (1, 3000), (5, 70), (2, 10)), [f])
    assert e["escalated_cycle"] == 3130 and e["isolated_sensor"] == "encoder" and e["isolation_correct"]
    e = entry(f, hist((0, 130), (1, 200)), [f])
    assert e["isolated_sensor"] == "pending" and e["escalated_cycle"] is None

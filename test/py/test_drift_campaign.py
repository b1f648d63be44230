"""Drift campaign (issue 13, proof 2; thmb_host.drift, docs/method.md section 17, docs/scenarios.md "Drifts").

Default (make test): an encoder and a tachometer drift at about 10 x their minimum detectable rate on every joint,
5 s after an onset at 0.3 s: joints 2 and 3 isolated to the right sensor, joint 1 (the documented ambiguity region:
its angle enters neither M nor N) ESCALATED within pending_max of the detection; never a wrong isolation.
THMB_LONG=1 (make check-long): the whole campaign, the MDR search then MDR, 2, 5 and 10 x MDR at onsets 0.3 and
0.55 s, 12 s each, checked against the documented region; its table is written to out/proofs/drift_table.md (the
table of docs/scenarios.md: `python -m thmb_host.drift --table`).
"""
import json
import os
import sys
from pathlib import Path

from thmb_host import drift

LONG = bool(os.environ.get("THMB_LONG"))
OUT = Path(os.environ.get("THMB_OUT", Path(__file__).resolve().parents[2] / "out")) / "proofs"
QUICK = ((1, "encoder", 6e-3), (2, "encoder", 6e-3), (3, "encoder", 6.5e-3),
         (1, "tacho", 5e-3), (2, "tacho", 5e-3), (3, "tacho", 5e-3))


def test_drift_campaign():
    if LONG:
        res = drift.campaign()
        OUT.mkdir(parents=True, exist_ok=True)
        (OUT / "drift_campaign.json").write_text(json.dumps(res, indent=1) + "\n")
        (OUT / "drift_table.md").write_text(drift.table(res) + "\n")
    else:
        runs = drift._pool_map(drift.outcome, [(j, s, r, 0.3, 5.3) for j, s, r in QUICK])
        res = {"runs": runs, "mdr": [], "rates": [], "onsets": [0.3], "horizon_s": 5.0}
        for r in runs:
            if r["joint"] == 1:
                assert r["escalated_s"] is not None and not r["wrong"], r
            else:
                assert r["isolated_s"] is not None and not r["wrong"], r
    for r in res["runs"]:
        sys.__stdout__.write(f"[drift] j{r['joint']} {r['sensor']:7s} {r['rate']:.3g} {drift.UNIT[r['sensor']]:7s} "
                             f"onset {r['onset_s']} s: detected +{r['detected_s']} s, escalated +{r['escalated_s']} s, "
                             f"isolated +{r['isolated_s']} s, wrong {r['wrong']}\n")
    errs = drift.check(res)
    assert not errs, errs


def test_drift_on_another_robot():
    """ur5 (its default scenario; issue 12): an encoder drift on joint 2 and a tachometer drift on joint 6 at about
    10 x their minimum detectable rates (docs/robots.md: 6.4e-4 rad/s, 3.5e-4 rad/s^2) are detected and decided,
    isolated or ESCALATED within pending_max, never wrongly; check() holds them to that and to ur5's ambiguity region
    (drift.REGIONS, measured by its campaign: both stay inside it)."""
    runs = drift._pool_map(drift.outcome, [(2, "encoder", 6.4e-3, 0.3, 5.3, "ur5"),
                                           (6, "tacho", 3.5e-3, 0.3, 5.3, "ur5")])
    for r in runs:
        assert r["robot"] == "ur5" and drift.in_region(r) is True
        assert r["detected_s"] is not None and r["decided_s"] is not None and not r["wrong"], r
        assert r["isolated_s"] is not None or r["escalated_s"] is not None, r
    res = {"runs": runs, "mdr": [], "rates": [], "onsets": [0.3], "horizon_s": 5.0}
    assert not drift.check(res), drift.check(res)
    # the same rule refuses a run that is neither isolated nor escalated
    stuck = dict(runs[0], isolated_s=None, escalated_s=None)
    assert drift.check({"runs": [stuck]}) == ["j2 encoder 0.0064 rad/s at 0.3 s: neither isolated nor escalated"]
    # past the region (joint 2: 0.17 rad) a drift must be isolated, ESCALATED is not enough
    out = dict(runs[0], discrepancy_at_end=0.2, isolated_s=None)
    assert drift.in_region(out) is False and drift.check({"runs": [out]})[0].startswith(
        "j2 encoder 0.0064 rad/s at 0.3 s: left the ambiguity region (discrepancy 0.2 rad) but not isolated")
    # a robot without a documented region: the rules that hold anywhere only
    assert drift.in_region(dict(runs[0], robot="my-arm")) is None

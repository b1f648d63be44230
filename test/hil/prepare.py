"""Host-side preparation of the HIL suite (tools/hil.sh runs it natively before the guest boots):

the in-process references that the bus runs are compared with, computed where they are cheap (under TCG the
plant simulation and the Pinocchio import cost minutes):

    $HIL_OUT/ref/<scenario>/report.json   the in-process run's report
                            inputs.npy    every thmb_input_t the monitor saw (transport.INPUT_DTYPE records)
                            outputs.npy   every thmb_output_t it returned (OUTPUT_DTYPE) and
                            status.npy    every step status
                            config.json   the monitor configuration (thmb_config_t fields)
    $HIL_OUT/ref/encoder-tolerance-gaps/  the same for encoder-tolerance (joint-1 encoder stuck at 0.7 s, isolated,
                                          substitution on) with cycles the monitor never sees after the isolation
                                          (GAPS: lost SYNCs; the controller holds the last validated values):
                            unsent.npy    True for the cycles the harness does not send
                            skip.npy      True for the cycles the monitor does not step (their status is
                                          runner.SKIPPED): the unsent ones, and after a gap of 3 or more the next
                                          one, whose frames the E2E check refuses for their counter jump (delta > 3,
                                          docs/frames.md) while it re-synchronises

    python test/hil/prepare.py OUT_DIR
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

SCENARIOS = ("paper-encoder-fault", "paper-fault-free")
#: the other arms' bus runs (test_robots.py): references from each robot's own C library
ROBOT_SCENARIOS = ("ur5-encoder-fault", "ur5-tacho-fault")
#: (first missing cycle, cycles missing) of the gap reference: 1, 2, 5 and 20 lost SYNCs after the isolation at 701,
#: then two gaps in a row
GAPS = ((800, 1), (900, 2), (1000, 5), (1100, 20), (1300, 3), (1304, 3))


def prepare(out: Path) -> None:
    from thmb_host.report import write_report
    from thmb_host.runner import monitor_config, run_scenario
    from thmb_host.scenario import load_scenario

    for name in SCENARIOS + ROBOT_SCENARIOS:
        d = out / "ref" / name
        d.mkdir(parents=True, exist_ok=True)
        s = load_scenario(name)
        res = run_scenario(s, plots=False)
        sim = res.sim
        mr = sim.monitors[sim.primary]
        n = sim.n
        np.save(d / "inputs.npy", sim.in_raw[:n])
        np.save(d / "outputs.npy", mr.out_raw[:n])
        np.save(d / "status.npy", mr.status[:n])
        write_report(res.report, d / "report.json")
        cfg = monitor_config(s)
        (d / "config.json").write_text(json.dumps(cfg, default=lambda x: x.item() if hasattr(x, "item") else x) + "\n")
        print(f"prepare: {name}: {n} cycles -> {d}")
    prepare_gaps(out)


def e2e_unseen(unsent: np.ndarray) -> np.ndarray:
    """The cycles the monitor does not step when the harness leaves out the cycles ``unsent`` (the alive counter of
    every frame is cycle mod 15): a frame whose counter jumped by more than 3 is refused and re-synchronises."""
    skip = unsent.copy()
    last = None
    for k in np.nonzero(~unsent)[0]:
        c = int(k) % 15
        if last is not None and not 1 <= (c - last) % 15 <= 3:
            skip[k] = True
        last = c
    return skip


def prepare_gaps(out: Path) -> None:
    from thmb_host.report import write_report
    from thmb_host.runner import monitor_config, simulate
    from thmb_host.scenario import load_scenario

    d = out / "ref" / "encoder-tolerance-gaps"
    d.mkdir(parents=True, exist_ok=True)
    s = load_scenario("encoder-tolerance").with_changes(duration_s=1.6)
    unsent = np.zeros(s.n_steps, dtype=bool)
    for k, m in GAPS:
        unsent[k:k + m] = True
    skip = e2e_unseen(unsent)
    sim = simulate(s, skip=skip)
    mr = sim.monitors[sim.primary]
    n = sim.n
    np.save(d / "inputs.npy", sim.in_raw[:n])
    np.save(d / "outputs.npy", mr.out_raw[:n])
    np.save(d / "status.npy", mr.status[:n])
    np.save(d / "skip.npy", skip[:n])
    np.save(d / "unsent.npy", unsent[:n])
    write_report({"scenario": s.to_dict(), "gaps": [list(g) for g in GAPS]}, d / "report.json")
    cfg = monitor_config(s)
    (d / "config.json").write_text(json.dumps(cfg, default=lambda x: x.item() if hasattr(x, "item") else x) + "\n")
    print(f"prepare: encoder-tolerance-gaps: {n} cycles, {int(skip.sum())} not sent -> {d}")


if __name__ == "__main__":
    prepare(Path(sys.argv[1]))

"""Host-side preparation of the HIL suite (tools/hil.sh runs it natively before the guest boots):

the in-process references that the bus runs are compared with, computed where they are cheap (under TCG the
plant simulation and the Pinocchio import cost minutes):

    $HIL_OUT/ref/<scenario>/report.json   the in-process run's report
                            inputs.npy    every thmb_input_t the monitor saw (transport.INPUT_DTYPE records)
                            outputs.npy   every thmb_output_t it returned (OUTPUT_DTYPE) and
                            status.npy    every step status
                            config.json   the monitor configuration (thmb_config_t fields)

    python test/hil/prepare.py OUT_DIR
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

SCENARIOS = ("paper-encoder-fault", "paper-fault-free")


def prepare(out: Path) -> None:
    from thmb_host.report import write_report
    from thmb_host.runner import monitor_config, run_scenario
    from thmb_host.scenario import load_scenario

    for name in SCENARIOS:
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


if __name__ == "__main__":
    prepare(Path(sys.argv[1]))

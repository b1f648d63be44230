"""thmb-harness hil-run SCENARIO --out DIR [--can vcan0] [--paced]: a scenario over CAN (thmb_host.can_transport)."""
from __future__ import annotations

import json
import sys

from ._common import add_mode, scenario_with_mode


def add_subparser(sub):
    p = sub.add_parser("hil-run", help="run one scenario with the monitor on a CAN bus (thmb-monitor)",
                       description="Run one scenario in closed loop with the monitor behind the CAN transport: "
                       "SocketCAN (vcan0 or a real interface, CAN FD), thmb-monitor spawned unless --no-spawn. "
                       "Writes report.json, trace.csv, can.log (candump format, all traffic), timing.json "
                       "(response time and detection latency, from frame timestamps) to --out. Exit 1 if an "
                       "[expect] check fails.")
    p.add_argument("scenario", help="scenario file (or a bare name such as paper-encoder-fault)")
    p.add_argument("--out", required=True, help="output directory")
    add_mode(p)
    p.add_argument("--can", default="vcan0", help="CAN channel (default vcan0)")
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--node", type=int, default=1, help="monitor node id (default 1)")
    p.add_argument("--paced", action="store_true", help="paced mode: one cycle per dt (1 kHz) instead of lock-step")
    p.add_argument("--no-spawn", action="store_true", help="use the monitor already on the bus (a real target)")
    p.add_argument("--monitor", help="thmb-monitor executable (default $THMB_MONITOR or build/host/thmb-monitor)")
    p.add_argument("--wait-us", type=int, default=None, help="thmb-monitor --wait-us")
    p.add_argument("--blf", action="store_true", help="also write can.blf")
    p.add_argument("--plots", action="store_true", help="also draw the plots")
    p.set_defaults(func=_hil_run)


def _hil_run(args) -> int:
    from pathlib import Path

    from ..can_transport import CanTransport
    from ..runner import check_expectations, run_scenario
    from .run import summary_lines

    s = scenario_with_mode(args.scenario, args.mode)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    logs = [str(out / "can.log")] + ([str(out / "can.blf")] if args.blf else [])
    tp = CanTransport(args.can, interface=args.interface, node=args.node, spawn=not args.no_spawn,
                      monitor_exe=args.monitor, wait_us=args.wait_us, mode="paced" if args.paced else "lockstep",
                      log=logs, workdir=out / "monitor")
    res = run_scenario(s, transport=tp, out_dir=out, plots=args.plots)
    rep = res.report
    timing = {"timing": tp.timing(), "monitor_summary": tp.monitor_summary, "monitor_exit": tp.monitor_returncode,
              "detections": [tp.detection_latency(f["onset_cycle"], f["joint"], f["sensor"]) for f in rep["faults"]]}
    (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    for ln in summary_lines(rep):
        print(ln)
    r = timing["timing"]["response"]
    if r["n"]:
        print(f"  over {args.can}: response p50 {r['p50_us']:.0f} us, p99 {r['p99_us']:.0f} us, max {r['max_us']:.0f} us")
    for d in timing["detections"]:
        print(f"  detection j{d['joint']} {d['sensor']}: {d['latency_cycles']} cycles, status +{d['status_us'] or 0:.0f} us,"
              f" EMCY 0x{d['emcy_code'] or 0:04X} +{d['emcy_us'] or 0:.0f} us")
    print(f"  wrote {out}/report.json, trace.csv, can.log, timing.json")
    fails = check_expectations(s, rep)
    for f in fails:
        sys.stderr.write(f"thmb-harness: expectation failed: {f}\n")
    return 1 if fails else 0

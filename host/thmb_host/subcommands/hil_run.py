"""thmb-harness hil-run SCENARIO --out DIR [--can vcan0] [--paced]: a scenario over CAN (thmb_host.can_transport)."""
from __future__ import annotations

import json
import sys

from ._common import add_min_checked, add_mode, coverage_failures, scenario_with_mode

#: default --max-timed-out per mode: none in lock-step (every frame is sent before the harness waits); in paced
#: mode the monitor's real-time wait bound may close a cycle whose frames the harness sent late
MAX_TIMED_OUT = {"lockstep": 0.0, "paced": 0.01}


def add_subparser(sub):
    p = sub.add_parser("hil-run", help="run one scenario with the monitor on a CAN bus (thmb-monitor)",
                       description="Run one scenario in closed loop with the monitor behind the CAN transport: "
                       "SocketCAN (vcan0 or a real interface, CAN FD), thmb-monitor spawned unless --no-spawn. "
                       "Writes report.json, trace.csv, can.log (candump format, all traffic), timing.json "
                       "(response time over the complete cycles and detection latency, from frame timestamps) to "
                       "--out. Prints the cycles the monitor closed before all their frames were in (timed out) "
                       "and the samples it checked. Exit 1 if an [expect] check fails, more than --max-timed-out of "
                       "the cycles timed out, or the monitor checked less than --min-checked of the samples.")
    p.add_argument("scenario", help="scenario file (or a bare name such as paper-encoder-fault)")
    p.add_argument("--out", required=True, help="output directory")
    add_mode(p)
    p.add_argument("--can", default="vcan0", help="CAN channel (default vcan0)")
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--node", type=int, default=1, help="monitor node id (default 1)")
    p.add_argument("--paced", action="store_true", help="paced mode: one cycle per dt (1 kHz) instead of lock-step")
    p.add_argument("--no-spawn", action="store_true", help="use the monitor already on the bus (a real target)")
    p.add_argument("--monitor", help="thmb-monitor executable (default: the robot's, $THMB_MONITOR or build/host/thmb-monitor "
                   "for puma560, build/<robot>/host/thmb-monitor otherwise)")
    p.add_argument("--wait-us", type=int, default=None,
                   help="thmb-monitor --wait-us (default: 5000000 in lock-step mode, so that no cycle closes "
                   "before its frames are in; the monitor's own real-time 800 in paced mode)")
    p.add_argument("--max-timed-out", type=_share_arg, default=None, metavar="SHARE",
                   help="fail when more than this share of the cycles timed out (default 0 in lock-step mode, "
                   f"{MAX_TIMED_OUT['paced']:g} in paced mode)")
    add_min_checked(p)
    p.add_argument("--blf", action="store_true", help="also write can.blf")
    p.add_argument("--plots", action="store_true", help="also draw the plots")
    p.set_defaults(func=_hil_run)


def _share_arg(x):
    from ._common import _share

    return _share(x)


def timed_out_lines(t: dict, rx: dict | None, max_share: float) -> tuple[list[str], list[str]]:
    """(info lines, failures) about a CAN run's timed-out cycles and rejected frames (timing() of the transport)."""
    n, k = t["cycles"], t["timed_out"]
    lines = [f"timed-out cycles: {k} of {n}" + (f" (first: {', '.join(map(str, t['timed_out_first'][:10]))})"
                                                 if k else "") + ", monitor wait bound "
             + ("its own (--no-spawn)" if not t.get("spawned", True) else
                "thmb-monitor's default" if t.get("wait_us") is None else f"{t['wait_us']} us")]
    rej = {r: v for r, v in (rx or {}).items() if v}
    if rej:
        lines.append("frames the monitor rejected: " + ", ".join(f"{v} {r}" for r, v in rej.items()))
    fails = []
    if n and k / n > max_share:
        fails.append(f"{k} of {n} cycles timed out ({100 * k / n:.1f} %), more than --max-timed-out {max_share:g}: "
                     "their answers are over inputs that were not all in")
    return lines, fails


def _hil_run(args) -> int:
    from pathlib import Path

    from ..can_transport import CanTransport
    from ..runner import check_expectations, run_scenario
    from .run import summary_lines

    s = scenario_with_mode(args.scenario, args.mode, args.robot)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    logs = [str(out / "can.log")] + ([str(out / "can.blf")] if args.blf else [])
    mode = "paced" if args.paced else "lockstep"
    tp = CanTransport(args.can, interface=args.interface, node=args.node, spawn=not args.no_spawn,
                      monitor_exe=args.monitor, wait_us=args.wait_us, mode=mode, log=logs, workdir=out / "monitor",
                      robot=s.robot)
    res = run_scenario(s, transport=tp, out_dir=out, plots=args.plots)
    rep = res.report
    t = tp.timing()
    timing = {"timing": t, "monitor_summary": tp.monitor_summary, "monitor_exit": tp.monitor_returncode,
              "detections": [tp.detection_latency(f["onset_cycle"], f["joint"], f["sensor"]) for f in rep["faults"]]}
    (out / "timing.json").write_text(json.dumps(timing, indent=2) + "\n")
    for ln in summary_lines(rep):
        print(ln)
    max_to = MAX_TIMED_OUT[mode] if args.max_timed_out is None else args.max_timed_out
    info, to_fails = timed_out_lines(t, rep.get("diag", {}).get("rx_counters"), max_to)
    for ln in info:
        print(f"  {ln}")
    r = t["response"]
    if r["n"]:
        print(f"  over {args.can}: response p50 {r['p50_us']:.0f} us, p99 {r['p99_us']:.0f} us, max {r['max_us']:.0f} us"
              f" ({r['n']} complete cycles)")
    for d in timing["detections"]:
        print(f"  detection j{d['joint']} {d['sensor']}: {d['latency_cycles']} cycles, status +{d['status_us'] or 0:.0f} us,"
              f" EMCY 0x{d['emcy_code'] or 0:04X} +{d['emcy_us'] or 0:.0f} us")
    short = coverage_failures(rep, args.min_checked)
    print(f"  wrote {out}/report.json, trace.csv, can.log, timing.json")
    fails = check_expectations(s, rep)
    for f in fails:
        sys.stderr.write(f"thmb-harness: expectation failed: {f}\n")
    for f in to_fails + short:
        sys.stderr.write(f"thmb-harness: failed: {f}\n")
    return 1 if fails or to_fails or short else 0

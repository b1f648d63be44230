"""thmb-harness replay LOG [--report FILE] [--can CHANNEL | --in-process]: replay a recorded CAN run
(thmb_host.replay)."""
from __future__ import annotations

import json
import sys
from pathlib import Path

from ._common import add_min_checked


def add_subparser(sub):
    p = sub.add_parser("replay", help="replay a recorded CAN log against a monitor and reproduce its report",
                       description="Send the harness side of a recorded CAN log (candump .log, .blf, ...) to a fresh "
                       "thmb-monitor in the original order, waiting for each recorded Status, then compare the "
                       "monitor's answers with the recorded ones and, with the run's report.json (default: next to "
                       "the log), rebuild the report from the replayed answers and compare it. With --in-process "
                       "no bus and no thmb-monitor are needed: the frames go through the monitor's C receive, step "
                       "and transmit path in this process. Prints how many samples the replayed monitor checked. "
                       "Exit 0 when both are reproduced, 1 otherwise (or when it checked less than --min-checked), "
                       "2 on bad input.")
    p.add_argument("log", help="recorded log (written by CanTransport / hil-run)")
    p.add_argument("--report", help="the run's report.json (default: LOG's directory/report.json if present)")
    p.add_argument("--config", help="monitor config TOML ([monitor] table); default: the report's monitor_config")
    p.add_argument("--can", default="vcan0", help="CAN channel (default vcan0)")
    p.add_argument("--interface", default="socketcan", help="python-can interface (default socketcan)")
    p.add_argument("--node", type=int, default=1, help="monitor node id (default 1)")
    p.add_argument("--robot", help="the arm whose frames the log holds and whose thmb-monitor replays it (default: the "
                   "report's scenario robot, else puma560)")
    p.add_argument("--no-spawn", action="store_true", help="use the monitor already on the bus")
    p.add_argument("--monitor", help="thmb-monitor executable (default: the robot's, $THMB_MONITOR or "
                   "build/host/thmb-monitor for puma560, build/<robot>/host/thmb-monitor otherwise)")
    p.add_argument("--in-process", action="store_true",
                   help="no bus: replay through thmb_rx/thmb_step/thmb_tx of libthmb.so in this process")
    p.add_argument("--wait-us", type=int, default=None,
                   help="thmb-monitor --wait-us (default 5000000: a cycle closes when its frames are in, as in a "
                   "lock-step recording)")
    p.add_argument("--timeout", type=float, default=5.0,
                   help="bound on each wait for an answer [s] (plus the wait bound at a cycle that timed out in the "
                   "recording)")
    add_min_checked(p)
    p.add_argument("--out", help="write the replay's own log (replay.log) and report (report.json) here")
    p.set_defaults(func=_replay)


def _replay(args) -> int:
    import tomllib

    from ..cli import UsageError
    from ..replay import answers_coverage, replay, replay_in_process, reproduce_report
    from ..report import coverage_verdict

    log = Path(args.log)
    if not log.exists():
        raise FileNotFoundError(f"{log}: no such log")
    rpath = Path(args.report) if args.report else log.parent / "report.json"
    report = json.loads(rpath.read_text()) if rpath.exists() else None
    if args.report and report is None:
        raise FileNotFoundError(f"{rpath}: no such report")
    config = None
    if args.config:
        with open(args.config, "rb") as f:
            config = tomllib.load(f).get("monitor", {})
    elif report is not None:
        config = report["monitor_config"]
    if config is None and (args.in_process or not args.no_spawn):
        raise UsageError("no monitor config: give --config or --report" + ("" if args.in_process else
                                                                          " (or --no-spawn)"))
    if args.in_process and (args.no_spawn or args.monitor or args.wait_us is not None):
        raise UsageError("--in-process: no bus, no thmb-monitor (--no-spawn, --monitor, --wait-us do not apply)")
    robot = args.robot or (report or {}).get("scenario", {}).get("robot") or None
    if report is not None and args.robot and report.get("scenario", {}).get("robot", args.robot) != args.robot:
        raise UsageError(f"--robot {args.robot}: the report ran robot {report['scenario']['robot']}")
    out = Path(args.out) if args.out else None
    if out:
        out.mkdir(parents=True, exist_ok=True)
    out_log = str(out / "replay.log") if out else None
    if args.in_process:
        res = replay_in_process(log, config, node=args.node, out_log=out_log, robot=robot)
        where = "in-process (thmb_rx/thmb_step/thmb_tx, no bus)"
    else:
        res = replay(log, config, channel=args.can, interface=args.interface, node=args.node,
                     spawn=not args.no_spawn, monitor_exe=args.monitor, wait_us=args.wait_us, timeout_s=args.timeout,
                     out_log=out_log, robot=robot)
        where = f"over {args.interface}:{args.can}"
    n_rec = len(res.recording.answers)
    print(f"replay {where}: {res.frames_sent} frames sent in {res.wall_s:.1f} s, {len(res.link.answers)} of {n_rec} "
          f"recorded cycles answered, {len(res.link.emcys)} EMCY")
    n_to = sum(1 for a in res.link.answers.values() if a.status is not None and a.status["TimedOut"])
    n_to_rec = sum(1 for a in res.recording.answers.values() if a.status is not None and a.status["TimedOut"])
    print(f"  timed-out cycles: {n_to} replayed, {n_to_rec} in the recording")
    info, warn, short = coverage_verdict(answers_coverage(res.link), args.min_checked, "replay")
    for ln in info:
        print(f"  {ln}")
    for w in warn:
        sys.stderr.write(f"thmb-harness: warning: {w}\n")
    ok = res.ok and not short
    if res.waits_timed_out:
        print(f"  no answer for {len(res.waits_timed_out)} cycles: {res.waits_timed_out[:10]}")
    if res.mismatches:
        print(f"  answers differ from the recording ({len(res.mismatches)} shown):")
        for m in res.mismatches[:20]:
            print(f"    {m}")
    else:
        print("  answers: identical to the recording (Status, Telemetry, EMCY; step-cost signals excluded)")
    if report is not None and res.ok:
        rep, diffs, inp = reproduce_report(res, report, args.node)
        if out:
            from ..report import write_report

            write_report(rep, out / "report.json")
        if inp:
            ok = False
            print(f"  the log's inputs differ from the scenario's simulation ({len(inp)}): {inp[:3]}")
        if diffs:
            ok = False
            print(f"  report differs from {rpath} ({len(diffs)}):")
            for d in diffs[:20]:
                print(f"    {d}")
        else:
            print(f"  report: reproduced ({rpath}; wall-clock fields excluded)")
    elif report is None:
        print("  report: none given (no report.json next to the log)")
    sys.stdout.flush()
    for f in short:
        sys.stderr.write(f"thmb-harness: failed: {f}\n")
    return 0 if ok else 1

"""thmb-harness run SCENARIO --out DIR [--mode box|paper-l2|fixed]"""
from __future__ import annotations

import sys

from ._common import add_min_checked, add_mode, coverage_failures, fmt_cycle, scenario_with_mode


def add_subparser(sub):
    p = sub.add_parser("run", help="run one scenario in closed loop",
                       description="Run one scenario (TOML file, or a name from host/scenarios/) in closed loop with "
                       "the in-process C monitor; write trace.csv, report.json and the plots to --out. Prints how many "
                       "sensor samples the monitor checked. Exit 1 if an [expect] check of the scenario fails, the "
                       "simulation diverges or the monitor checked less than --min-checked of the samples.")
    p.add_argument("scenario", help="scenario file (or a bare name such as paper-encoder-fault)")
    p.add_argument("--out", required=True, help="output directory")
    add_mode(p)
    add_min_checked(p)
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--record-inputs", action="store_true",
                   help="also write inputs.jsonl: every MonitorInput the monitor saw, one JSON object per line")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    p.set_defaults(func=_run)


def summary_lines(rep: dict) -> list[str]:
    s = rep["summary"]
    dt = rep["scenario"]["dt_s"]
    rate = "no sample checked" if s["false_alarm_rate"] is None else f"rate {s['false_alarm_rate']:.2e}"
    lines = [f"{rep['scenario']['name']} [{rep['monitor_mode']}, {rep['tool']['plant_backend']} plant]: "
             f"{s['cycles']} cycles, false alarms {s['false_alarm_count']} ({rate}), "
             f"false detections {s['false_detection_count']}, "
             f"max |e| {max(s['tracking_error_max']):.3g} rad, {s['realtime_factor']:.1f}x real time"]
    if rep["tool"]["plant_backend"] == "python":
        from ..plant import simlib_path

        lines.append(f"  plant: Pinocchio's Python bindings (the C++ plant {simlib_path()} is not built: `make sim`)")
    for f in rep["faults"]:
        lines.append(f"  fault j{f['joint']} {f['sensor']} {f['kind']} onset {fmt_cycle(f['onset_cycle'], dt)}: "
                     f"detected {fmt_cycle(f['detected_cycle'], dt)}, latency {f['latency_cycles']} cycles, "
                     f"isolated {f['isolated_sensor'] or '-'}")
    return lines


def _run(args) -> int:
    import json

    from ..runner import check_expectations, run_scenario

    s = scenario_with_mode(args.scenario, args.mode, args.robot)
    res = run_scenario(s, out_dir=args.out, record_inputs=args.record_inputs, plots=not args.no_plots)
    rep = res.report
    if args.record_inputs:
        with open(f"{args.out}/inputs.jsonl", "w") as f:
            for inp in res.inputs:
                f.write(json.dumps(inp.to_dict()) + "\n")
    fails = check_expectations(s, rep)
    if rep["summary"]["diverged"]:
        fails.append(f"the simulation diverged at cycle {rep['summary']['cycles']}")
    if not args.quiet:
        for ln in summary_lines(rep):
            print(ln)
    short = coverage_failures(rep, args.min_checked, args.quiet)
    if not args.quiet:
        print(f"  wrote {args.out}/report.json, trace.csv" + ("" if args.no_plots else ", plots"))
    for f in fails:
        sys.stderr.write(f"thmb-harness: expectation failed: {f}\n")
    for f in short:
        sys.stderr.write(f"thmb-harness: failed: {f}\n")
    return 1 if fails or short else 0

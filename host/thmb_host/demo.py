"""The project's main job (``make demo``): the paper's two scenarios, BOX vs PAPER_L2 vs FIXED, on one screen.

For each of ``paper-fault-free`` and ``paper-encoder-fault`` one closed-loop run is simulated (substitution off,
so the plant does not depend on the monitor) and fed to the three monitor modes side by side. Writes, under OUT:
``<scenario>/<mode>/{report.json, trace.csv, fig1_tach_j1.png, fig2_enc_j1.png}``, ``compare_modes.png`` and
``demo_summary.{txt,json}``; prints the summary. Returns 1 if the paper's result is not reproduced in BOX mode
(a false alarm, or the encoder failure not flagged at cycle 1301 and isolated to the encoder).

``robot`` (``thmb-harness demo --robot ur5``): the same two runs on another arm, its scenarios
``<robot>-fault-free`` and ``<robot>-encoder-fault`` (the joint-1 encoder stuck at 1.3 s, first faulty sample cycle
1301); the result line then says whether BOX mode flagged it on its first faulty sample with no false alarm.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

from . import plots
from . import report as rp
from .runner import simulate
from .scenario import MODES, load_scenario

SCENARIOS = ("paper-fault-free", "paper-encoder-fault")


def _injected(f, dt):
    size = f"{f['params']['size']:g} " if "size" in f["params"] else ""
    return f"j{f['joint']} {f['sensor']} {f['kind']} {size}@ {f['onset_s']:g} s (1st faulty cycle {f['onset_cycle']})"


def run_demo(out="out", modes=MODES, plots_on: bool = True, robot: str | None = None) -> tuple[int, str]:
    out = Path(out)
    t_start = time.perf_counter()
    rows, data, traces, faults_by_mode, ok = [], {}, {}, {}, True
    setup_line = None
    paper = robot in (None, "puma560")
    scenarios = SCENARIOS if paper else (f"{robot}-fault-free", f"{robot}-encoder-fault")
    for name in scenarios:
        s = load_scenario(name)
        sim = simulate(s, modes=list(modes))
        traces[name] = {}
        for m in modes:
            rep = rp.build_report(sim, m)
            tr = rp.Trace.from_sim(sim, m)
            d = out / name / m
            d.mkdir(parents=True, exist_ok=True)
            tr.to_csv(d / "trace.csv")
            if plots_on:
                rep["plots"] = plots.run_plots(tr, rep, d)
            rp.write_report(rep, d / "report.json")
            traces[name][m] = tr
            if rep["faults"]:
                faults_by_mode[m] = rep["faults"]
            su = rep["summary"]
            dt = s.dt_s
            if setup_line is None:
                p = rep["plant"]
                box = (f"the +-{p['box'][0]:g} box" if paper else
                       f"its box (+-{min(p['box']):.2g} .. {max(p['box']):.2g})")
                setup_line = (f"plant: full {'AKB' if paper else robot} model, parameter error in {box} "
                              f"(delta {min(p['delta']):+.2e} .. {max(p['delta']):+.2e}); encoder "
                              f"{p['encoder_res'][0]:g} rad/LSB, tachometer noise +-{p['tach_noise'][0]:g} rad/s; "
                              f"plant backend {rep['tool']['plant_backend']}")
            if rep["faults"]:
                for f in rep["faults"]:
                    rows.append((name, m, _injected(f, dt),
                                 "-" if f["detected_cycle"] is None else
                                 f"{f['detected_cycle'] * dt:.3f} s (cycle {f['detected_cycle']})",
                                 "-" if f["latency_cycles"] is None else str(f["latency_cycles"]),
                                 f["isolated_sensor"] or "-", su["false_alarm_count"], su["false_alarm_rate"]))
                    if m == "box" and not (f["detected_cycle"] == 1301 and f["isolation_correct"]):
                        ok = False
            else:
                rows.append((name, m, "none", "-", "-", "-", su["false_alarm_count"], su["false_alarm_rate"]))
            if m == "box" and su["false_alarm_count"]:
                ok = False
            data.setdefault(name, {})[m] = {"faults": rep["faults"], "summary": su}
    if plots_on:
        plots.comparison_figure(traces[scenarios[0]], traces[scenarios[1]], faults_by_mode,
                                out / "compare_modes.png")
    wall = time.perf_counter() - t_start
    hdr = ("scenario", "mode", "injected", "detected", "latency", "isolated", "false alarms", "rate")
    w = [max(len(str(r[i])) if i != 7 else 8 for r in rows + [hdr]) for i in range(8)]
    lines = ["thmb demo - the paper's two runs: PUMA 560 joints 1-3, q_d = [0,0.3,-0.5] + [0.8,0.5,0.6] "
             "sin([1.5,2,2.5] t)," if paper else
             f"thmb demo - the paper's two runs on robot {robot}: its default sines (trajectory.named),",
             "computed torque Kp 400 Kd 40 at 1 kHz, each run fed to the three monitor "
             "modes side by side", setup_line or "", ""]
    lines.append("  ".join(str(h).ljust(w[i]) for i, h in enumerate(hdr)))
    lines.append("  ".join("-" * w[i] for i in range(8)))
    for r in rows:
        cells = [str(x) for x in r[:7]] + [f"{r[7]:.1e}"]
        lines.append("  ".join(c.ljust(w[i]) for i, c in enumerate(cells)))
    lines.append("")
    lines.append("latency = detected cycle - first faulty cycle (0: flagged on the first faulty sample); "
                 "false alarms = checked samples outside their bound before the run's first fault")
    word = ("REPRODUCED" if ok else "NOT reproduced") if paper else ("OK" if ok else "FAILED")
    lines.append(f"result: {word} in BOX mode (no false alarm, encoder failure "
                 f"at 1.3 s flagged at 1.301 s = cycle 1301 and isolated to the encoder); {wall:.1f} s")
    lines.append(f"outputs: {out}/<scenario>/<mode>/{{report.json,trace.csv,fig1_tach_j1.png,fig2_enc_j1.png}}, "
                 f"{out}/compare_modes.png")
    text = "\n".join(lines)
    out.mkdir(parents=True, exist_ok=True)
    (out / "demo_summary.txt").write_text(text + "\n")
    (out / "demo_summary.json").write_text(json.dumps(rp._jsonable({"ok": ok, "wall_s": wall, "runs": data}),
                                                      indent=2) + "\n")
    return (0 if ok else 1), text

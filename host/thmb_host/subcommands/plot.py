"""thmb-harness plot RUN_DIR... [--compare OUT.png]"""
from __future__ import annotations

import json
from pathlib import Path

from ..cli import UsageError


def add_subparser(sub):
    p = sub.add_parser("plot", help="(re)draw the plots of finished runs",
                       description="Redraw fig1_tach_j1.png and fig2_enc_j1.png of run directories (trace.csv + "
                       "report.json written by `run`). With --compare, also draw one BOX vs PAPER_L2 vs FIXED figure "
                       "from the given runs (fault-free runs fill row 1, faulty runs row 2, by monitor mode).")
    p.add_argument("runs", nargs="+", help="run output directories")
    p.add_argument("--compare", metavar="PNG", help="write the side-by-side mode comparison here")
    p.set_defaults(func=_plot)


def load_run(d):
    from ..report import Trace

    d = Path(d)
    if not (d / "report.json").is_file() or not (d / "trace.csv").is_file():
        raise UsageError(f"{d}: not a run directory (needs report.json and trace.csv)")
    rep = json.loads((d / "report.json").read_text())
    return rep, Trace.from_csv(d / "trace.csv", rep["monitor_mode"])


def _plot(args) -> int:
    from .. import plots

    ff, fl, fbm = {}, {}, {}
    for d in args.runs:
        rep, tr = load_run(d)
        names = plots.run_plots(tr, rep, d)
        print(f"{d}: " + ", ".join(names))
        if rep["faults"]:
            fl[rep["monitor_mode"]] = tr
            fbm[rep["monitor_mode"]] = rep["faults"]
        else:
            ff[rep["monitor_mode"]] = tr
    if args.compare:
        plots.comparison_figure(ff, fl, fbm, args.compare)
        print(f"wrote {args.compare}")
    return 0

"""thmb-harness campaign-plot DIR: redraw a campaign's summary plots from its directory."""
from __future__ import annotations

import json
from pathlib import Path

from ..cli import UsageError


def add_subparser(sub):
    p = sub.add_parser("campaign-plot", help="(re)draw the summary plots of a campaign directory",
                       description="Read DIR/summary.json and the stored results (DIR/chunks/*.parquet) of a "
                       "finished `thmb-harness campaign` and draw latency_by_fault.png (latency histogram per fault "
                       "kind), mdd.png (minimum detectable size per joint and sensor) and worst_ratio.png (worst "
                       "residual/bound per joint, fault-free runs) into DIR (or --out).")
    p.add_argument("dir", help="campaign directory (thmb-harness campaign --out DIR)")
    p.add_argument("--out", help="where to write the PNGs (default: DIR)")
    p.set_defaults(func=_campaign_plot)


def read_latencies(d) -> dict:
    """The latency histograms of a finished campaign directory ({mode: {"sensor:kind": Histogram}}), read back
    from its Parquet chunks one run at a time."""
    from ..campaign import Campaign, Summary, read_back
    from ..campaign_store import Store, StoreError

    st = Store(d)
    try:
        cfg = st.open()
        index = st.index()
    except StoreError as e:
        raise UsageError(str(e)) from None
    if index.count < cfg.get("tasks", 0):
        raise UsageError(f"{d}: campaign unfinished ({cfg.get('tasks', 0) - index.count} tasks missing): "
                         f"--resume {d} first")
    c = Campaign.from_dict(cfg["campaign"])
    acc = Summary(c.modes, c.min_checked, c.targets, c.confidence)
    n = cfg.get("runs", 0)
    read_back(((r["task"], r["result"]) for r in st.rows(index, stop=n)), n, acc)
    return acc.latencies()


def _campaign_plot(args) -> int:
    from ..plots import campaign_plots

    d = Path(args.dir)
    sp = d / "summary.json"
    if not sp.is_file():
        raise UsageError(f"{d}: no summary.json (not a finished campaign directory)")
    summary = json.loads(sp.read_text())
    out = Path(args.out) if args.out else d
    out.mkdir(parents=True, exist_ok=True)
    names = campaign_plots(summary, read_latencies(d), out)
    print(f"{out}: " + (", ".join(names) if names else "nothing to draw"))
    return 0

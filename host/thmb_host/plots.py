"""PNG plots of runs (matplotlib, Agg backend): the paper's Figure 1 and Figure 2 styles and a mode comparison.

* ``fig1_tach_j1.png`` -- joint-1 tachometer: the bounds the monitor checked the velocity residual against
  (dashed) and the residual qd_des - qd_tach (solid), as the paper's Fig. 1 (fault-free run);
* ``fig2_enc_j1.png`` -- joint-1 encoder: bounds (dashed) and residual q_des - q_enc (solid), full run and a zoom
  around the first fault onset, onset and detection marked, as the paper's Fig. 2;
* ``compare_modes.png`` -- BOX vs PAPER_L2 vs FIXED side by side on the same runs (:func:`comparison_figure`).

Unchecked samples (first cycle, rejected or isolated sensor) have no bound and are left blank.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

MODE_TITLES = {"box": "BOX (exact box bound)", "paper-l2": "PAPER_L2 (paper's sigma*p_r)",
               "fixed": "FIXED (constant threshold)"}


def _plt():
    import warnings

    # matplotlib 3.10 still calls pyparsing's camelCase names (PyparsingDeprecationWarning); not ours to fix
    warnings.filterwarnings("ignore", message=r".*deprecated - use", module=r"matplotlib\..*")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _chan(trace, ch: str, j: int):
    a = trace.a
    chk = a[f"{ch}_checked"][:, j].astype(bool)
    lo = np.where(chk, a[f"{ch}_lo"][:, j], np.nan)
    hi = np.where(chk, a[f"{ch}_hi"][:, j], np.nan)
    return a["t"], a[f"{ch}_residual"][:, j], lo, hi


def _panel(ax, trace, ch, j, t_range=None, title=None, unit="rad", faults=None, label_bounds="bounds"):
    t, r, lo, hi = _chan(trace, ch, j)
    sel = slice(None)
    if t_range is not None:
        sel = (t >= t_range[0]) & (t <= t_range[1])
    ax.plot(t[sel], r[sel], "-", color="k", lw=1.0, label="residual (desired - measured)")
    ax.plot(t[sel], lo[sel], "--", color="tab:blue", lw=0.9, label=label_bounds)
    ax.plot(t[sel], hi[sel], "--", color="tab:blue", lw=0.9)
    if faults:
        for f in faults:
            if f["joint"] != j + 1:
                continue
            ax.axvline(f["onset_s"], color="tab:red", lw=0.8, ls=":", label=f"fault onset {f['onset_s']:g} s")
            if f.get("detected_s") is not None:
                ax.axvline(f["detected_s"], color="tab:green", lw=0.8, ls="-.",
                           label=f"detected {f['detected_s']:.3f} s (cycle {f['detected_cycle']})")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"error [{unit}]")
    if title:
        ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))


def fig1(trace, path, title=None, zoom=(1.0, 1.05)) -> None:
    """Paper Fig. 1 style: joint-1 tachometer bounds (dashed) vs velocity error (solid), whole run and a 50 ms
    zoom (at 1 kHz the tachometer noise fills the full-run panel)."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    _panel(axes[0], trace, "tach", 0, unit="rad/s",
           title=title or f"Thresholds for joint 1 tachometer ({trace.mode.upper()})")
    t = trace.a["t"]
    if len(t) and t[-1] < zoom[1]:
        zoom = (max(0.0, t[-1] - (zoom[1] - zoom[0])), t[-1])
    _panel(axes[1], trace, "tach", 0, t_range=zoom, unit="rad/s", title=f"zoom: {zoom[0]:.3f} .. {zoom[1]:.3f} s")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def fig2(trace, faults, path, title=None, zoom_s: float = 0.03, joint: int = 1, ch: str = "enc") -> None:
    """Paper Fig. 2 style: joint-1 encoder bounds vs position error, full run and zoom on the first fault (joint,
    ch: another joint's encoder or tachometer, "enc" / "tach")."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    sensor, unit = ("encoder", "rad") if ch == "enc" else ("tachometer", "rad/s")
    j = joint - 1
    f1 = [f for f in faults if f["joint"] == joint]
    _panel(axes[0], trace, ch, j, unit=unit, faults=f1,
           title=title or f"Thresholds for joint {joint} {sensor} ({trace.mode.upper()})")
    if f1:
        t0 = f1[0]["onset_s"]
        rng = (t0 - zoom_s, t0 + zoom_s / 6.0)
        _panel(axes[1], trace, ch, j, t_range=rng, unit=unit, faults=f1,
               title=f"zoom: {rng[0]:.3f} .. {rng[1]:.3f} s")
        _zoom_ylim(axes[1], trace, ch, j, t0, rng)
    else:
        _panel(axes[1], trace, ch, j, t_range=(0.0, min(0.1, trace.a["t"][-1])), unit=unit,
               title="zoom: first 0.1 s")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _zoom_ylim(ax, trace, ch, j, t0, rng, post_samples: int = 4) -> None:
    """y range: the pre-fault bounds visible (x3) and the first few faulty samples."""
    t = trace.a["t"]
    r = trace.a[f"{ch}_residual"][:, j]
    _, _, lo, hi = _chan(trace, ch, j)
    pre = (t >= rng[0]) & (t <= t0)
    post = np.nonzero(t > t0)[0][:post_samples]
    if not np.any(pre):
        return
    span = np.nanmax(np.abs(np.concatenate([r[pre], lo[pre], hi[pre]])))
    span = span if np.isfinite(span) and span > 0 else 1e-9
    top = max(3.0 * span, 1.3 * (np.nanmax(np.abs(r[post])) if len(post) else 0.0))
    ax.set_ylim(-top, top)


def run_plots(trace, rep: dict, out_dir) -> list[str]:
    """The standard plots of one run into out_dir (the paper's two figures of joint 1, and the faulty channel of
    every fault on another joint or on a tachometer: fault_<sensor>_j<N>.png); returns their file names."""
    out = Path(out_dir)
    faults = rep.get("faults", [])
    fig1(trace, out / "fig1_tach_j1.png")
    fig2(trace, faults, out / "fig2_enc_j1.png")
    names = ["fig1_tach_j1.png", "fig2_enc_j1.png"]
    for f in faults:
        ch = "enc" if f["sensor"] == "encoder" else "tach"
        name = f"fault_{f['sensor']}_j{f['joint']}.png"
        if (f["joint"], ch) != (1, "enc") and name not in names:
            fig2(trace, faults, out / name, joint=f["joint"], ch=ch)
            names.append(name)
    return names


def comparison_figure(fault_free: dict, faulty: dict, faults_by_mode: dict, path, zoom_s: float = 0.03) -> None:
    """BOX vs PAPER_L2 vs FIXED: row 1 fault-free joint-1 tachometer (Fig. 1 style), row 2 joint-1 encoder
    around the fault (Fig. 2 style). fault_free / faulty: {mode: Trace} of one identical run each;
    faults_by_mode: {mode: report["faults"]} of the faulty run (onset and detection markers)."""
    plt = _plt()
    modes = [m for m in ("box", "paper-l2", "fixed") if m in fault_free or m in faulty]
    fig, axes = plt.subplots(2, len(modes), figsize=(5.2 * len(modes), 7.5), squeeze=False)
    any_f = next(iter(faults_by_mode.values()), [])
    f1 = [f for f in any_f if f["joint"] == 1]
    for c, m in enumerate(modes):
        if m in fault_free:
            _panel(axes[0, c], fault_free[m], "tach", 0, unit="rad/s", title=f"{MODE_TITLES[m]}\n"
                   "joint 1 tachometer, fault-free")
            axes[0, c].legend(fontsize=6, loc="upper right")
        if m in faulty:
            if f1:
                t0 = f1[0]["onset_s"]
                rng = (t0 - zoom_s, t0 + zoom_s / 6.0)
                fm = [f for f in faults_by_mode.get(m, f1) if f["joint"] == 1]
                _panel(axes[1, c], faulty[m], "enc", 0, t_range=rng, unit="rad", faults=fm,
                       title=f"joint 1 encoder, {fm[0]['kind'] if fm else 'fault'} at {t0:g} s")
                _zoom_ylim(axes[1, c], faulty[m], "enc", 0, t0, rng)
            else:
                _panel(axes[1, c], faulty[m], "enc", 0, unit="rad", title="joint 1 encoder")
            axes[1, c].legend(fontsize=6, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ---------------------------------------------------------------------------------------------------- campaigns
CAMPAIGN_PLOTS = ("latency_by_fault.png", "mdd.png", "worst_ratio.png")
MODE_COLORS = {"box": "tab:blue", "paper-l2": "tab:orange", "fixed": "tab:green"}


def _grid(n: int, cols: int = 4):
    cols = max(1, min(cols, n))
    return (n + cols - 1) // cols, cols


def _finish(plt, fig, axs, used: int, title: str, path: Path, written: list) -> None:
    """Blanks the unused panels, titles, saves and closes a campaign figure."""
    for ax in list(axs.flat)[used:]:
        ax.axis("off")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path.name)


def _grouped_bars(ax, series: list, xlabels: list, ylabel: str, title: str) -> None:
    """One bar group per x label, one bar per (mode, values) series."""
    w = 0.8 / max(1, len(series))
    for i, (m, vals) in enumerate(series):
        ax.bar(np.arange(len(vals)) + (i - (len(series) - 1) / 2) * w, vals, w, label=m, color=MODE_COLORS.get(m))
    ax.set_xticks(np.arange(len(xlabels)), xlabels, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_title(title, fontsize=9)


def campaign_plots(summary: dict, latencies: dict, out_dir) -> list[str]:
    """The summary plots of a campaign (thmb-harness campaign, campaign-plot DIR): ``latency_by_fault.png``
    (detection latency histogram per fault kind and sensor, one colour per mode), ``mdd.png`` (minimum detectable
    size per joint and sensor, bisection), ``worst_ratio.png`` (worst |residual|/bound per joint over the
    fault-free runs, checked samples only). ``latencies``: {mode: {"sensor:kind": stats.Histogram}} of the
    detected faults of the fault runs (campaign.Summary.latencies). Returns the names written (a plot without data
    is skipped)."""
    plt = _plt()
    out = Path(out_dir)
    modes = summary["modes"]
    written = []

    # latency histograms per fault kind
    lat = {}
    for m, by_kind in latencies.items():
        for k, h in by_kind.items():
            if h.n:
                lat.setdefault(k.replace(":", " "), {})[m] = h
    if lat:
        keys = sorted(lat)
        nr, nc = _grid(len(keys))
        fig, axs = plt.subplots(nr, nc, figsize=(3.6 * nc, 2.6 * nr), squeeze=False)
        for ax, k in zip(axs.flat, keys):
            top = max(h.max() for h in lat[k].values())
            bins = np.arange(-0.5, max(top, 4) + 1.5) if top < 60 else np.linspace(0, top + 1, 40)
            ms = [m for m in modes if m in lat[k]]
            ax.hist([sorted(lat[k][m].counts) for m in ms], bins=bins, histtype="bar",
                    weights=[[lat[k][m].counts[v] for v in sorted(lat[k][m].counts)] for m in ms],
                    color=[MODE_COLORS.get(m) for m in ms], label=[f"{m} ({lat[k][m].n})" for m in ms])
            ax.set_title(k, fontsize=9)
            ax.set_xlabel("latency [cycles]", fontsize=8)
            ax.set_ylabel("faults", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.legend(fontsize=6)
        _finish(plt, fig, axs, len(keys), "detection latency per fault kind (detected faults; latency 0 = first "
                "faulty sample)", out / "latency_by_fault.png", written)

    # minimum detectable size per joint and sensor
    mdd = [x for x in (summary.get("mdd") or []) if x.get("mdd") is not None]
    if mdd:
        keys = sorted({(x["kind"], x["sensor"]) for x in mdd})
        joints = sorted({x["joint"] for x in mdd})
        nr, nc = _grid(len(keys), 2)
        fig, axs = plt.subplots(nr, nc, figsize=(4.6 * nc, 2.9 * nr), squeeze=False)
        for ax, (kind, sensor) in zip(axs.flat, keys):
            series = [(m, [next((x["mdd"] for x in mdd if (x["kind"], x["sensor"], x["joint"], x["mode"]) ==
                                 (kind, sensor, j, m)), np.nan) for j in joints]) for m in modes]
            unit = ("rad" if sensor == "encoder" else "rad/s") + ("/s" if kind == "drift" else "")
            _grouped_bars(ax, series, [f"joint {j}" for j in joints], f"[{unit}]", f"{sensor} {kind}")
            ax.set_yscale("log")
            ax.legend(fontsize=7)
        _finish(plt, fig, axs, len(keys), "minimum detectable fault size (bisection: detected and isolated within "
                "the window)", out / "mdd.png", written)

    # worst residual / bound per joint over the fault-free runs
    pm = summary["per_mode"]
    have = [m for m in modes if any(v is not None for vals in pm[m].get("worst_ratio_per_joint", {}).values()
                                    for v in vals)]
    if have:
        sensors = ("encoder", "tacho")
        fig, axs = plt.subplots(1, len(sensors), figsize=(9.5, 3.2), squeeze=False)
        for ax, sensor in zip(axs.flat, sensors):
            series = [(m, [np.nan if v is None else v for v in pm[m]["worst_ratio_per_joint"][sensor]]) for m in have]
            nj = max(len(v) for _, v in series)
            _grouped_bars(ax, series, [f"joint {j + 1}" for j in range(nj)], "max |residual| / bound", sensor)
            ax.axhline(1.0, color="tab:red", lw=0.9, ls="--", label="bound (alarm above)")
            ax.legend(fontsize=7)
        _finish(plt, fig, axs, len(sensors), "worst residual/bound ratio per joint, fault-free runs (checked "
                "samples only)", out / "worst_ratio.png", written)
    return written

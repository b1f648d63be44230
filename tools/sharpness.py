#!/usr/bin/env python3
"""How sharp the monitor stays as the model gets worse: the minimum detectable encoder and tachometer bias and drift
per joint against the uncertainty the monitor is configured for (issue 14).

    tools/sharpness.py --out docs            # writes docs/sharpness.md (the table) and docs/sharpness.png (`make sharpness`)
    tools/sharpness.py --out /tmp/x --quick  # two set-ups only (a smoke run)
    tools/sharpness.py --out docs --robot ur5  # another robot: docs/sharpness-ur5.md and .png (`make ROBOT=ur5 sharpness`)

Set-ups (the monitor's [monitor] uncertainty; the plant drawn in that box, seeded):
  paper box   dp = 0.003 on the nine base parameters (the paper's set-up)
  5 %, 10 %, 20 %   dp_rel = 0.05 / 0.1 / 0.2 of every |p_est| (dp = 0)
  payload 2.5 kg    the paper box for the arm and an unknown payload of 0 .. 2.5 kg at the wrist centre; the plant
                    (the full Pinocchio arm) carries 2.5 kg

Another robot (--robot; every joint of it, its own default trajectory, the sine of its robot.toml):
  exact model       dp = 0, dp_rel = 0: the plant is the monitor's model (the floor the sensors and the loop set)
  half the default  the robot's [uncertainty] box with dp and dp_rel halved
  robot default     the robot's [uncertainty] box (robot.toml), as a scenario without a [monitor] table gets it

The minimum detectable size is thmb_host.campaign's bisection (run_mdd): the smallest fault detected **and** isolated
to the right sensor within 50 cycles (bias) or 500 cycles (drift) at both onset times 0.3 s and 0.55 s, paper sine,
Kp 400, Kd 40, substitution on, BOX, no false alarm; relative tolerance 5 %. Every number in the outputs comes from
this command; nothing is edited by hand.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "host"))

from thmb_host import campaign as cp  # noqa: E402
from thmb_host.robot import load_robot  # noqa: E402
from thmb_host.scenario import DEFAULT_ROBOT  # noqa: E402

SETUPS = [
    ("paper box", {}, 0.0),
    ("5 %", {"dp": 0.0, "dp_rel": 0.05}, 0.0),
    ("10 %", {"dp": 0.0, "dp_rel": 0.1}, 0.0),
    ("20 %", {"dp": 0.0, "dp_rel": 0.2}, 0.0),
    ("payload 2.5 kg", {"payload_max_kg": 2.5}, 2.5),
]
QUICK = ("paper box", "20 %")
ROBOT_QUICK = ("exact model", "robot default")
TIMES = (0.3, 0.55)
KINDS = (("bias", "encoder", "rad"), ("bias", "tacho", "rad/s"), ("drift", "encoder", "rad/s"),
         ("drift", "tacho", "rad/s^2"))
# the aims: encoder bias at +-20 % within 2 LSB, tachometer bias within 3x the paper box's
ENC_BIAS_AIM = 2e-4
TACH_BIAS_FACTOR = 3.0


def robot_setups(robot) -> list:
    """The set-ups of another robot (a thmb_host.robot.Robot): no uncertainty, half its default box, its default box
    (robot.toml)."""
    unc = robot.uncertainty
    half = {k: (0.5 * float(unc[k]) if np.isscalar(unc[k]) else [0.5 * float(x) for x in unc[k]])
            for k in ("dp", "dp_rel") if k in unc}
    return [("exact model", {"dp": 0.0, "dp_rel": 0.0}, 0.0), ("half the default", half, 0.0),
            ("robot default", {}, 0.0)]


def _one(v) -> str:
    """A robot.toml value as written: one number when every element is the same."""
    x = np.atleast_1d(np.asarray(v, dtype=float))
    return f"{x[0]:g}" if np.all(x == x[0]) else "[" + ", ".join(f"{e:g}" for e in x) + "]"


def tasks_for(monitor: dict, plant_kg: float, seed: int, robot: str | None = None) -> list:
    base = cp.base_scenario(None, max(TIMES) + 0.6, robot=robot)
    base = base.with_changes(param_error="random", param_seed=seed, substitution=True, payload_kg=plant_kg,
                             monitor=monitor)
    return cp.mdd_tasks(base, ("box",), TIMES)


def run(setups, jobs: int | None, robot: str | None = None) -> dict:
    tasks, owner = [], []
    for name, mon, kg in setups:
        for t in tasks_for(mon, kg, seed=11, robot=robot):
            tasks.append(t)
            owner.append(name)
    t0 = time.perf_counter()
    res = cp.pool_map(cp.run_mdd, tasks, jobs, "bisection", progress=sys.stderr.isatty())
    out = {name: {} for name, _, _ in setups}
    for name, r in zip(owner, res):
        out[name][(r["kind"], r["sensor"], r["joint"])] = r
    return {"results": out, "wall_s": time.perf_counter() - t0, "runs": sum(r["runs"] for r in res)}


def _fmt(r) -> str:
    if r["mdd"] is None:
        return "not found" if r["note"] is None else "n/d"
    return f"{r['mdd']:.2g}"


def table(data: dict, setups, nj: int = 3) -> str:
    names = [s[0] for s in setups]
    lines = ["| fault | joint | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for kind, sensor, unit in KINDS:
        for j in range(1, nj + 1):
            cells = [_fmt(data[n][(kind, sensor, j)]) for n in names]
            lines.append(f"| {sensor} {kind} [{unit}] | {j} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def aims(data: dict) -> list[str]:
    out = []
    if "20 %" in data:
        enc = [data["20 %"][("bias", "encoder", j)]["mdd"] for j in (1, 2, 3)]
        ok = all(x is not None and x <= ENC_BIAS_AIM for x in enc)
        out.append(f"- encoder bias at ±20 %: {', '.join(f'{x:.2g}' if x else '-' for x in enc)} rad on joints 1/2/3; "
                   f"aim ≤ {ENC_BIAS_AIM:g} rad (2 LSB): **{'met' if ok else 'not met'}**.")
        if "paper box" in data:
            ratios = []
            for j in (1, 2, 3):
                a = data["20 %"][("bias", "tacho", j)]["mdd"]
                b = data["paper box"][("bias", "tacho", j)]["mdd"]
                ratios.append(a / b if (a and b) else None)
            ok = all(r is not None and r <= TACH_BIAS_FACTOR for r in ratios)
            out.append(f"- tachometer bias at ±20 % / paper box: {', '.join(f'{r:.2f}' if r else '-' for r in ratios)} "
                       f"on joints 1/2/3; aim ≤ {TACH_BIAS_FACTOR:g}: **{'met' if ok else 'not met'}**.")
    return out


def plot(data: dict, setups, path: Path, nj: int = 3, title: str = "BOX, paper sine, Kd 40", aim: bool = True) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [s[0] for s in setups]
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), constrained_layout=True)
    for ax, (kind, sensor, unit) in zip(axes.flat, KINDS):
        for j, mk in zip(range(1, nj + 1), ("o", "s", "^", "v", "D", "x")):
            ys = [data[n][(kind, sensor, j)]["mdd"] for n in names]
            xs = [i for i, y in enumerate(ys) if y is not None]
            ax.plot(xs, [ys[i] for i in xs], marker=mk, label=f"joint {j}")
        if aim and (kind, sensor) == ("bias", "encoder"):
            ax.axhline(ENC_BIAS_AIM, color="grey", ls="--", lw=1, label="aim at ±20 % (2 LSB)")
        ax.set_yscale("log")
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(names, rotation=20)
        ax.set_title(f"{sensor} {kind}")
        ax.set_ylabel(f"minimum detectable [{unit}]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"Minimum detectable fault vs. the monitor's uncertainty ({title}; tools/sharpness.py)")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for sharpness.md and sharpness.png")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)} ({', '.join(ROBOT_QUICK)} with --robot)")
    ap.add_argument("--robot", default=DEFAULT_ROBOT, help=f"robot (robots/<name>/robot.toml; default {DEFAULT_ROBOT}, "
                    "the paper's)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: all cores)")
    a = ap.parse_args(argv)
    paper = a.robot == DEFAULT_ROBOT
    rob = None if paper else load_robot(a.robot)
    all_setups = SETUPS if paper else robot_setups(rob)
    setups = [s for s in all_setups if (not a.quick) or s[0] in (QUICK if paper else ROBOT_QUICK)]
    r = run(setups, a.jobs, None if paper else a.robot)
    data = r["results"]
    stem = "sharpness" if paper else f"sharpness-{a.robot}"
    a.out.mkdir(parents=True, exist_ok=True)
    if paper:
        nj, title = 3, "BOX, paper sine, Kd 40"
        head = ["# How sharp the thresholds stay under model uncertainty", "",
                "Generated by `make sharpness` (`tools/sharpness.py --out docs`); do not edit. "
                f"{r['runs']} bisection evaluations, {r['wall_s']:.0f} s wall.", "",
                "Minimum detectable fault size per joint: the smallest size detected **and** isolated to the right sensor "
                "within 50 cycles (bias) or 500 cycles (drift) at both onsets 0.3 s and 0.55 s (paper sine, Kp 400, Kd 40, "
                "substitution on, BOX, no false alarm; `thmb_host.campaign.run_mdd`, 5 % bisection tolerance). The plant is "
                "drawn in the configured box (seed 11); with the payload it is the full Pinocchio arm carrying 2.5 kg at the "
                "wrist centre while the monitor knows only 0 .. 2.5 kg. \"n/d\": not detected at the largest size tried.", "",
                "Set-ups: paper box = `dp = 0.003`; 5 / 10 / 20 % = `dp = 0`, `dp_rel = 0.05 / 0.1 / 0.2`; payload 2.5 kg = "
                "the paper box and `payload_max_kg = 2.5`.", ""]
        tail = aims(data)
    else:
        nj, title = rob.nj, f"{a.robot}, BOX, its sine trajectory"
        unc = ", ".join(f"`{k} = {_one(v)}`" for k, v in rob.uncertainty.items())
        head = [f"# How sharp the thresholds are on {a.robot}", "",
                f"Generated by `make ROBOT={a.robot} sharpness` (`tools/sharpness.py --out docs --robot {a.robot}`); "
                f"do not edit. {r['runs']} bisection evaluations, {r['wall_s']:.0f} s wall.", "",
                f"Minimum detectable fault size per joint of {a.robot} ({nj} joints): the smallest size detected **and** "
                "isolated to the right sensor within 50 cycles (bias) or 500 cycles (drift) at both onsets 0.3 s and "
                "0.55 s (the robot's default trajectory and gains, substitution on, BOX, no false alarm; "
                "`thmb_host.campaign.run_mdd`, 5 % bisection tolerance). The plant is drawn in the configured box "
                "(seed 11): each set-up has a plant of its own, so a column need not lie below the next one. "
                "\"n/d\": not detected at the largest size tried.", "",
                f"Set-ups: exact model = `dp = 0`, `dp_rel = 0` (the plant is the model); robot default = its "
                f"robot.toml `[uncertainty]`, {unc}; half the default = both halved.", ""]
        tail = []
    plot(data, setups, a.out / f"{stem}.png", nj, title, aim=paper)
    md = [*head, table(data, setups, nj), "", *tail, "", f"![minimum detectable fault vs uncertainty]({stem}.png)", ""]
    (a.out / f"{stem}.md").write_text("\n".join(md))
    print("\n".join(md[len(head) - 1:]))
    print(f"sharpness: wrote {a.out / (stem + '.md')} and {a.out / (stem + '.png')} ({r['wall_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""tools/busload.py - bus load of thmb's per-cycle traffic at 1 kHz, computed from a robot's DBC.

    .venv/bin/python tools/busload.py [--rate HZ] [--robot NAME]
    .venv/bin/python tools/busload.py --robots          one line per robot (the per-robot table of docs/frames.md)

Prints the markdown table of docs/frames.md ("Bus load"; default robot puma560, firmware/can/thmb.dbc; any other
robot's robots/<name>/can/thmb.dbc). Frame times are worst case (maximum bit stuffing), formulas in
thmb_host.frames.fd_frame_bits / classic_frame_bits.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))

from thmb_host import frames as F  # noqa: E402

CASES = [("classic CAN 1 Mbit/s (8-byte frames, 5 signal bytes each)", dict(nominal_bps=1e6, classic=True)),
         ("CAN FD 1 Mbit/s, no bit-rate switch", dict(nominal_bps=1e6, data_bps=None)),
         ("CAN FD 1 / 2 Mbit/s", dict(nominal_bps=1e6, data_bps=2e6)),
         ("CAN FD 1 / 5 Mbit/s", dict(nominal_bps=1e6, data_bps=5e6)),
         ("CAN FD 1 / 8 Mbit/s", dict(nominal_bps=1e6, data_bps=8e6))]
#: data phases tried for "the inputs and Status fit" (Mbit/s; CAN FD transceivers: up to 8)
DATA_RATES = (2e6, 4e6, 5e6, 8e6)


def split_load(r: dict, rate: float) -> tuple[float, float]:
    """(whole cycle, inputs + Status) load of a bus_load() result."""
    per = r["per_frame_s"]
    essential = sum(v for k, v in per.items() if not k.startswith("Telemetry")) * rate
    return r["load"], essential


def table(rate: float, robot: str | None = None) -> str:
    fs = F.FrameSet(robot=robot)
    names = list(fs.cycle_frames)
    out = ["| bit rates | " + " | ".join(f"{n} [us]" for n in names) + f" | cycle [us] | load at {rate:g} Hz | "
           "without Telemetry |", "|---" * (len(names) + 4) + "|"]
    for label, kw in CASES:
        r = F.bus_load(rate, robot=robot, **kw)
        per = r["per_frame_s"]
        cells = [f"{per[n] * 1e6:.1f}" + (f" ({r['frames'][n]} fr)" if r["frames"][n] > 1 else "") for n in names]
        load, ess = split_load(r, rate)
        out.append(f"| {label} | " + " | ".join(cells) + f" | {r['cycle_s'] * 1e6:.1f} | {100 * load:.1f} % | "
                   f"{100 * ess:.1f} % |")
    return "\n".join(out)


def robots_table(rate: float, robots) -> str:
    """One line per robot: frames, bytes per cycle, load at 1 / 5 and 1 / 8 Mbit/s, the lowest data phase at which
    the inputs and Status fit (< 100 %) and at which the whole cycle fits."""
    out = [f"| robot | NJ | frames per cycle | bytes per cycle | load 1/5 Mbit/s | inputs + Status 1/5 | "
           f"load 1/8 Mbit/s | inputs + Status 1/8 | inputs + Status fit from | whole cycle fits from |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for robot in robots:
        fs = F.FrameSet(robot=robot)
        nbytes = sum(fs.length[n] for n in fs.cycle_frames)
        cells = []
        for d in (5e6, 8e6):
            load, ess = split_load(F.bus_load(rate, 1e6, d, robot=robot), rate)
            cells += [f"{100 * load:.1f} %", f"{100 * ess:.1f} %"]
        fit_ess = next((d for d in DATA_RATES if split_load(F.bus_load(rate, 1e6, d, robot=robot), rate)[1] < 1.0),
                       None)
        fit_all = next((d for d in DATA_RATES if split_load(F.bus_load(rate, 1e6, d, robot=robot), rate)[0] < 1.0),
                       None)
        fmt = lambda d: f"1 / {d / 1e6:g} Mbit/s" if d else "none up to 1 / 8 Mbit/s"  # noqa: E731
        out.append(f"| {robot} | {fs.nj} | {len(fs.cycle_frames)} | {nbytes} | " + " | ".join(cells) +
                   f" | {fmt(fit_ess)} | {fmt(fit_all)} |")
    return "\n".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="cycles per second (default 1000)")
    ap.add_argument("--robot", default=None, help="robot (default puma560)")
    ap.add_argument("--robots", action="store_true", help="the per-robot summary of every robot with a DBC")
    a = ap.parse_args()
    if a.robots:
        print(robots_table(a.rate, dbc_robots()))
    else:
        print(table(a.rate, a.robot))
    return 0


def dbc_robots() -> list[str]:
    """The default robot, then every robot with a robots/<name>/can/thmb.dbc."""
    root = Path(__file__).resolve().parents[1]
    return [F.DEFAULT_ROBOT] + sorted(p.parent.parent.name for p in (root / "robots").glob("*/can/thmb.dbc")
                                      if p.parent.parent.name != F.DEFAULT_ROBOT)


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""tools/busload.py - bus load of thmb's per-cycle traffic at 1 kHz, computed from firmware/can/thmb.dbc.

    .venv/bin/python tools/busload.py [--rate HZ]

Prints the markdown table of docs/frames.md ("Bus load"). Frame times are worst case (maximum bit stuffing),
formulas in thmb_host.frames.fd_frame_bits / classic_frame_bits.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "host"))

from thmb_host import frames as F  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=1000.0, help="cycles per second (default 1000)")
    a = ap.parse_args()
    cases = [("classic CAN 1 Mbit/s (8-byte frames, 5 signal bytes each)", dict(nominal_bps=1e6, classic=True)),
             ("CAN FD 1 Mbit/s, no bit-rate switch", dict(nominal_bps=1e6, data_bps=None)),
             ("CAN FD 1 / 2 Mbit/s", dict(nominal_bps=1e6, data_bps=2e6)),
             ("CAN FD 1 / 5 Mbit/s", dict(nominal_bps=1e6, data_bps=5e6)),
             ("CAN FD 1 / 8 Mbit/s", dict(nominal_bps=1e6, data_bps=8e6))]
    names = list(F.CYCLE_FRAMES)
    print("| bit rates | " + " | ".join(f"{n} [us]" for n in names) + " | cycle [us] | load at "
          f"{a.rate:g} Hz | without Telemetry |")
    print("|---" * (len(names) + 4) + "|")
    for label, kw in cases:
        r = F.bus_load(a.rate, **kw)
        per = r["per_frame_s"]
        no_tel = sum(v for k, v in per.items() if not k.startswith("Telemetry")) * a.rate
        cells = [f"{per[n] * 1e6:.1f}" + (f" ({r['frames'][n]} fr)" if r["frames"][n] > 1 else "") for n in names]
        print(f"| {label} | " + " | ".join(cells) + f" | {r['cycle_s'] * 1e6:.1f} | {100 * r['load']:.1f} % | "
              f"{100 * no_tel:.1f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""make bench: runs test/bench/bench_bounds under callgrind once and prints instructions per state per kernel.

    run_bench.py --bin build/target/bench_bounds [--valgrind valgrind] [--out DIR]

Each kernel of bench_bounds.cpp is bracketed by CALLGRIND_ZERO_STATS / CALLGRIND_DUMP_STATS_AT(name), so
callgrind writes one dump per kernel; its "totals:" (Ir, instructions executed) divided by the number of states
is the cost per step. Instruction counts are deterministic (same binary, same inputs), unlike timings.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

ROWS = [
    ("core_box", "thmb_forcing_bound, BOX (trig + model + LDL^T + X + row bounds)"),
    ("core_l2", "thmb_forcing_bound, PAPER_L2"),
    ("rows_box", "closed-form BOX rows  u_i = sum_j |X_ij| dp_j  (given X)"),
    ("rows_l2", "closed-form PAPER_L2   ||X_i||_2 * p_r  (given X)"),
    ("eigen_svd_rows", "Eigen JacobiSVD of each 1x9 row (x3)"),
    ("eigen_svd_x", "Eigen JacobiSVD of the 3x9 X (values)"),
    ("vertices_512", "enumeration of the 512 box vertices"),
]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", required=True, type=Path)
    ap.add_argument("--valgrind", default="valgrind")
    ap.add_argument("--out", type=Path, default=Path("build/target/bench"))
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    for f in a.out.glob("callgrind.out*"):
        f.unlink()
    plain = subprocess.run([str(a.bin)], capture_output=True, text=True)
    sys.stdout.write(plain.stdout)
    if plain.returncode != 0:
        sys.stderr.write(plain.stderr)
        print("bench: the kernels disagree (see the check lines)")
        return 1
    ns = int(re.search(r"bench: (\d+) states", plain.stdout).group(1))
    cmd = [a.valgrind, "--tool=callgrind", "--instr-atstart=no", "--collect-atstart=yes",
           f"--callgrind-out-file={a.out}/callgrind.out.%p", str(a.bin)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stderr[-3000:])
        return 1
    ir = {}
    for f in sorted(a.out.glob("callgrind.out.*")):
        text = f.read_text(errors="replace")
        m = re.search(r"^desc: Trigger: Client Request: (\S+)", text, re.M)
        t = re.search(r"^totals: (\d+)", text, re.M) or re.search(r"^summary: (\d+)", text, re.M)
        if m and t:
            ir[m.group(1)] = int(t.group(1))
    missing = [k for k, _ in ROWS if k not in ir]
    if missing:
        print(f"bench: callgrind dumps missing for {missing}")
        return 1
    per = {k: ir[k] / ns for k, _ in ROWS}
    print(f"\ncallgrind instructions (Ir) per state, {ns} states, g++ -O2 -ffp-contract=off, one run:")
    print(f"  {'kernel':<62} {'Ir/state':>10} {'x rows_box':>11} {'x rows_l2':>10}")
    for k, desc in ROWS:
        print(f"  {desc:<62} {per[k]:>10.1f} {per[k] / per['rows_box']:>11.1f} {per[k] / per['rows_l2']:>10.1f}")
    print(f"  ratios: 512-vertex enumeration / closed-form BOX = {per['vertices_512'] / per['rows_box']:.0f}x; "
          f"JacobiSVD per row / closed-form l2 = {per['eigen_svd_rows'] / per['rows_l2']:.0f}x; "
          f"JacobiSVD of X / closed-form l2 = {per['eigen_svd_x'] / per['rows_l2']:.0f}x")
    (a.out / "bench.json").write_text(json.dumps({"states": ns, "ir": ir, "ir_per_state": per}, indent=1))
    print(f"bench: {len(ROWS)} kernels measured; raw dumps and bench.json in {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

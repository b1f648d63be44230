#!/usr/bin/env python3
"""test/fuzz/fuzz_report.py - one-line summaries of fuzzing runs for mk/quality.mk (standard library only).

    fuzz_report.py libfuzzer NAME LOG [--min-runs N]   executions, exec/s, coverage (edges, features), corpus;
                                                       the harness's own line of totals when it printed one
    fuzz_report.py failure NAME LOG                    what libFuzzer reported, and where the reproducer is
    fuzz_report.py cov NAME LLVM_COV_REPORT            source coverage (lines, branches) per firmware file

--min-runs fails (exit 1) when the run executed fewer inputs than N (fuzz-long's 10^7 per harness).
"""
from __future__ import annotations

import re
import sys


def libfuzzer(name: str, log: str, min_runs: int | None) -> int:
    text = open(log, errors="replace").read()
    stats = dict(re.findall(r"^stat::(\w+):\s+(\d+)", text, re.M))
    done = re.findall(r"^#(\d+)\s+DONE\s+cov: (\d+) ft: (\d+) corp: (\d+)/(\S+)", text, re.M)
    inited = re.findall(r"^#\d+\s+INITED\s+cov: (\d+) ft: (\d+)", text, re.M)
    if not stats or not done:
        print(f"{name}: no final statistics in {log} (did it run?)")
        return 1
    runs = int(stats.get("number_of_executed_units", done[-1][0]))
    rate = int(stats.get("average_exec_per_sec", 0))
    _, cov, ft, corp, size = done[-1]
    secs = runs / rate if rate else 0.0
    start = f" (from {inited[0][0]} edges / {inited[0][1]} features at start)" if inited else ""
    print(f"{name}: {runs:,} executions in {secs:,.0f} s = {rate:,} exec/s; coverage {cov} edges, {ft} features"
          f"{start}; corpus {corp} inputs ({size}), {stats.get('new_units_added', '?')} new; "
          f"peak RSS {stats.get('peak_rss_mb', '?')} MB")
    # a harness's own totals at exit (fuzz_config: its thmb_init_report() calls beside the memo)
    for line in re.findall(rf"^{re.escape(name)}: \d+ inputs, .*$", text, re.M)[-1:]:
        print(line)
    if min_runs is not None and runs < min_runs:
        print(f"{name}: FAILED: {runs:,} executions, fewer than the {min_runs:,} asked for")
        return 1
    return 0


def failure(name: str, log: str) -> int:
    text = open(log, errors="replace").read()
    keep = [ln for ln in text.splitlines()
            if re.search(r"ERROR|property violated|SUMMARY|Test unit written|runtime error|==\d+==", ln)]
    print("\n".join(keep[:40]) if keep else text[-3000:])
    print(f"{name}: FOUND A FAILURE (log {log})")
    return 1


def cov(name: str, report: str) -> int:
    """llvm-cov report columns: Filename Regions Missed Cover Functions Missed Executed Lines Missed Cover
    Branches Missed Cover. The generated codec counts whole: most of its helpers (encode/decode of physical
    values, pack of the frames the monitor receives) are never called by the firmware."""
    rows = [f for f in (ln.split() for ln in open(report).read().splitlines())
            if len(f) == 13 and (f[0].endswith(".c") or f[0] == "TOTAL")]
    total = [r for r in rows if r[0] == "TOTAL"]
    files = [r for r in rows if r[0] != "TOTAL" and r[6] != "0.00%"]   # files the harness executes at all
    if not files or not total:
        print(f"{name}: no coverage rows in {report}")
        return 1
    for r in files:   # llvm-cov names them relative to firmware/
        print(f"  {name}: {r[0]:30s} lines {r[9]:>7s} of {r[7]:>5s}   branches {r[12]:>7s} of {r[10]:>5s}"
              f"   functions {r[6]:>7s} of {r[4]:>4s}")
    t = total[0]
    print(f"{name}: source coverage of firmware/ (the {len(files)} files it links): lines {t[9]} of {t[7]}, "
          f"branches {t[12]} of {t[10]} (report {report})")
    return 0


def main(argv: list[str]) -> int:
    if len(argv) < 4 or argv[1] not in ("libfuzzer", "failure", "cov"):
        print(__doc__, file=sys.stderr)
        return 2
    if argv[1] == "libfuzzer":
        mr = int(argv[argv.index("--min-runs") + 1]) if "--min-runs" in argv else None
        return libfuzzer(argv[2], argv[3], mr)
    if argv[1] == "failure":
        return failure(argv[2], argv[3])
    return cov(argv[2], argv[3])


if __name__ == "__main__":
    sys.exit(main(sys.argv))

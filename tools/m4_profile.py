#!/usr/bin/env python3
"""Per-step instruction and estimated cycle counts of thmb_step() on the emulated Cortex-M4F (QEMU mps2-an386).

Runs the profiling image (firmware/port/cortex-m4, pass "profile": every canned run, no output lines) in QEMU
with one instruction per translation block and an execution log (`-singlestep -d exec,nochain -D FIFO`), so
every executed instruction logs its PC once. The log streams through a FIFO (nothing written to disk). PCs are
mapped to functions with the ELF's symbols and DWARF line tables (`addr2line -f -i`: the innermost inlined
function) and to instructions with `objdump -d`; each executed instruction is weighted with the Cortex-M4/FPU
timing table of tools/m4_timing.py (taken branches from the next PC, load/store pipelining from the previous
instruction).

A monitor step is every instruction from the entry of thmb_step() until control is back in its caller; the
same for thmb_note_cost() and thmb_init(). Printed per canned run and over all runs: executed instructions and
estimated cycles per step (min / median / max; the estimate at P = 2 with the P = 1..3 range of the worst step),
the FP operations executed (the FLOP-count floor: the cycles of the FP arithmetic alone), and a per-function
breakdown grouped into trig, model, solve, bounds, decision (and libc).

    tools/m4_profile.py --elf build/target/thmb_profile.elf [--json out.json] [--P 2] [--quiet]
    tools/m4_profile.py --elf X --trace trace.log      # analyse an existing log instead of running QEMU

Caveats (what the estimate ignores) are in tools/m4_timing.py and docs/benchmarks.md. Instruction counts are
exact for the emulated code path; condition-failed instructions inside IT blocks count as executed.
"""
from __future__ import annotations

import argparse
import bisect
import json
import os
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import m4_timing  # noqa: E402

CROSS = os.environ.get("CROSS_COMPILE", "arm-none-eabi-")
GROUPS = ["trig", "model", "solve", "bounds", "decision", "libc"]

# Innermost (inlined) function name -> group, first match wins; then the source file; else "decision" (the
# rest of thmb_monitor.c: argument and sample checks, the tests, persistence, isolation, validation, outputs).
FUNC_RULES = [
    (r"^(sinf|cosf|sincosf|__kernel_(sin|cos|rem_pio2)f|__ieee754_rem_pio2f|floorf|scalbnf|fabsf|"
     r"__math_\w+|thmb_model_trig|wrap\w*)$", "trig"),
    (r"^(thmb_ldlt3\w*|ldlt\w*|\w*solve\w*)$", "solve"),
    (r"^(thmb_model_\w+|check_(state|vec|trig)|first_error|zero)$", "model"),
    # the monitor's bound computation: X = M^-1 Y and the row bounds, the torque/jerk/forcing bounds, and the
    # second half of each joint's step (bounds stored for the next step, envelope and window bookkeeping)
    (r"^(thmb_forcing_bound|eval_model|rows?_(acc|diag|block)|row_diag_row|motion_split|step_motion|step_model|step_joint_back|\w*bounds?\w*|forcing_\w+|\w*norm\w*|"
     r"jerk_\w+|wide_step|weighted_max|eps_weighted)$",
     "bounds"),
    (r"^(memset|memcpy|memmove|__aeabi_mem\w+|strlen)$", "libc"),
]
# Small helpers whose cost is charged to the function they are inlined into.
HELPERS = {"fin", "maxf", "minf", "finite_or0", "all_finite", "popcount32", "is_finite", "fabsf", "first_error",
           "zero", "x_column", "col_sum"}
FILE_RULES = [
    (r"thmb_model_gen", "model"),
    (r"thmb_model", "model"),
]
ENTRIES = ("thmb_step", "thmb_note_cost", "thmb_init", "thmb_update_box")


def run(cmd, **kw) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw).stdout


# ---- static information from the ELF ---------------------------------------------------------------------

class Image:
    def __init__(self, elf: Path):
        self.elf = elf
        self.funcs = []  # (lo, hi, name)
        for line in run([CROSS + "nm", "-S", "-n", "--defined-only", str(elf)]).splitlines():
            parts = line.split()
            if len(parts) == 4 and parts[2] in "TtWw":
                lo, sz = int(parts[0], 16), int(parts[1], 16)
                self.funcs.append((lo & ~1, (lo & ~1) + sz, parts[3]))
        self.funcs.sort()
        self.los = [f[0] for f in self.funcs]
        self.by_name = {f[2]: f for f in self.funcs}
        self.insns = {}  # pc -> (size, mnemonic, operands)
        rx = re.compile(r"^\s*([0-9a-f]+):\t([0-9a-f]{4}(?: [0-9a-f]{4})?)\s*\t(\S+)\s*(.*)$")
        for line in run([CROSS + "objdump", "-d", str(elf)]).splitlines():
            m = rx.match(line)
            if not m:
                continue
            raw = m.group(2)
            size = 4 if " " in raw else 2
            self.insns[int(m.group(1), 16)] = (size, m.group(3), m.group(4))

    def callees(self) -> dict:
        """Direct call/tail-call graph of the image: function -> set of functions it branches to the start of."""
        starts = {f[0]: f[2] for f in self.funcs}
        g = {f[2]: set() for f in self.funcs}
        rx = re.compile(r"^([0-9a-f]+) <")
        for pc, (_size, mn, ops) in self.insns.items():
            if not mn.startswith("b"):
                continue
            m = rx.match(ops)
            if m:
                t = int(m.group(1), 16)
                if t in starts:
                    f = self.func_of(pc)
                    if f is not None and starts[t] != f[2]:
                        g[f[2]].add(starts[t])
        return g

    def reach(self, roots) -> set:
        g = self.callees()
        seen = set()
        todo = list(roots)
        while todo:
            f = todo.pop()
            if f in seen or f not in g:
                continue
            seen.add(f)
            todo.extend(g[f])
        return seen

    def dfilter_without(self, excluded: set) -> str:
        """A QEMU -dfilter range list covering every function except `excluded` (merged ranges)."""
        ranges = []
        for lo, hi, name in self.funcs:
            if name in excluded or hi <= lo:
                continue
            if ranges and lo <= ranges[-1][1] + 16:
                ranges[-1][1] = max(ranges[-1][1], hi)
            else:
                ranges.append([lo, hi])
        return ",".join(f"0x{lo:x}..0x{hi - 1:x}" for lo, hi in ranges)

    def func_of(self, pc: int):
        i = bisect.bisect_right(self.los, pc) - 1
        if i >= 0 and self.funcs[i][0] <= pc < self.funcs[i][1]:
            return self.funcs[i]
        return None

    def inline_names(self, pcs) -> dict:
        """pc -> (function, source file, line): the innermost inlined function that is not a trivial helper
        (HELPERS: their cost goes to the function that uses them), from the DWARF info (addr2line -f -i)."""
        pcs = sorted(pcs)
        if not pcs:
            return {}
        out = run([CROSS + "addr2line", "-f", "-i", "-a", "-e", str(self.elf)],
                  input="\n".join(hex(p) for p in pcs) + "\n")
        chains = {}
        cur = None
        pending = None
        for line in out.splitlines():
            if line.startswith("0x"):
                cur = int(line, 16)
                chains[cur] = []
                pending = None
                continue
            if pending is None:
                pending = line.strip()
            else:
                loc = line.strip().split(" ")[0]
                fname, _, ln = loc.rpartition(":")
                chains[cur].append((pending, fname, int(ln) if ln.isdigit() else 0))
                pending = None
        res = {}
        for pc, chain in chains.items():
            pick = next((c for c in chain if c[0] not in HELPERS), chain[-1] if chain else ("??", "", 0))
            res[pc] = pick
        return res


def group_of(func: str, srcfile: str) -> str:
    for rx, g in FUNC_RULES:
        if re.match(rx, func):
            return g
    for rx, g in FILE_RULES:
        if re.search(rx, srcfile or ""):
            return g
    return "decision"


# ---- the trace -----------------------------------------------------------------------------------------

def qemu_cmd(qemu: str, elf: Path, log: str, append: str = "profile", dfilter: str | None = None) -> list:
    base = shlex.split(qemu)
    ver = run([base[0], "--version"]).split()
    try:
        major, minor = (int(x) for x in ver[3].split(".")[:2])
    except (ValueError, IndexError):
        major, minor = 7, 2
    one = ["-accel", "tcg,one-insn-per-tb=on"] if (major, minor) >= (8, 1) else ["-singlestep"]
    filt = ["-dfilter", dfilter] if dfilter else []
    return base + one + ["-d", "exec,nochain", "-D", log] + filt + ["-append", append, "-kernel", str(elf)]


class Profile:
    def __init__(self, img: Image, P: int, entries=ENTRIES):
        self.img = img
        self.P = P
        self.entry = {}
        for name in entries:
            f = img.by_name.get(name)
            if f is not None:
                self.entry[f[0]] = name
        if "thmb_step" not in self.entry.values():
            raise SystemExit("m4_profile: thmb_step not in the image")
        self.timing = {}
        self.unknown = {}
        for pc, (size, mn, ops) in img.insns.items():
            t = m4_timing.classify(mn, ops, size)
            if not t.known:
                self.unknown[mn] = self.unknown.get(mn, 0)
            self.timing[pc] = (size, t.base, t.base_taken, t.refill_taken, t.ls_single, t.is_load, t.fp, t.flops)
        self.calls = []         # (entry name, instr, cycles without P, refills, fp counts dict, run index)
        self.pc_count = {}      # pc -> executions inside thmb_step
        self.pc_cycles = {}     # pc -> summed cycles (without P) inside thmb_step
        self.pc_refills = {}    # pc -> summed refills inside thmb_step
        self.step_groups = []   # per thmb_step: {func: [instr, cyc, refills]}
        self.run_index = -1

    def feed(self, lines):
        timing = self.timing
        entry = self.entry
        pc_count = self.pc_count
        pc_cycles = self.pc_cycles
        pc_refills = self.pc_refills
        in_call = None     # name of the measured function we are in
        caller = None      # (lo, hi) of its caller
        prev = None        # timing tuple of the previous instruction inside the call
        prev_pc = -1
        prevprev_load = False
        last_pc = -1
        n = cyc = ref = 0
        fp = {}
        step_pcs = None
        suffixes = tuple((" " + n + "\n").encode() for n in self.entry.values())
        prev_line = b""
        for line in lines:
            if in_call is None and not line.endswith(suffixes):
                # fast path outside the measured calls: QEMU names the function of every PC at the end of its
                # line, so only a line in a measured function can be its entry
                prev_line = line
                continue
            i = line.find(b"[")
            if i < 0:
                continue
            try:
                pc = int(line[i + 10:i + 18], 16)
            except ValueError:
                continue
            if in_call is None and prev_line:
                j = prev_line.find(b"[")
                try:
                    last_pc = int(prev_line[j + 10:j + 18], 16)
                except ValueError:
                    last_pc = -1
            if in_call is not None:
                # finalize the previous instruction now that its successor is known
                if prev is not None:
                    if pc != prev_pc + prev[0]:
                        c = prev[2]
                        r = prev[3]
                    else:
                        c = prev[1]
                        r = 0
                    if prev[4] and prevprev_load:
                        c -= 1
                    prevprev_load = prev[5]
                    n += 1
                    cyc += c
                    ref += r
                    if prev[6]:
                        fp[prev[6]] = fp.get(prev[6], 0) + 1
                    if step_pcs is not None:
                        pc_count[prev_pc] = pc_count.get(prev_pc, 0) + 1
                        pc_cycles[prev_pc] = pc_cycles.get(prev_pc, 0) + c
                        if r:
                            pc_refills[prev_pc] = pc_refills.get(prev_pc, 0) + r
                        step_pcs.append((prev_pc, c, r))
                if caller[0] <= pc < caller[1]:
                    if in_call == "thmb_init":
                        self.run_index += 1
                    self.calls.append((in_call, n, cyc, ref, fp, self.run_index))
                    if step_pcs is not None:
                        self.step_groups.append(step_pcs)
                    in_call = None
                    prev = None
                    step_pcs = None
                else:
                    t = timing.get(pc)
                    if t is None:
                        t = (2, 1, 1, 1, False, False, "", 0)
                    prev = t
                    prev_pc = pc
                    continue
            name = entry.get(pc)
            if name is not None:
                f = self.img.func_of(last_pc)
                caller = (f[0], f[1]) if f else (last_pc, last_pc + 2)
                in_call = name
                n = cyc = ref = 0
                fp = {}
                prevprev_load = False
                prev = timing.get(pc, (2, 1, 1, 1, False, False, "", 0))
                prev_pc = pc
                step_pcs = [] if name == "thmb_step" else None
            last_pc = pc
            prev_line = line


def summarize(prof: Profile, runs_meta: list, P: int):
    steps = [c for c in prof.calls if c[0] == "thmb_step"]
    if runs_meta and sum(int(m.get("steps", 0)) for m in runs_meta) == len(steps):
        # the image's R lines say how many steps each run has: assign the steps in order
        k = 0
        for r, m in enumerate(runs_meta):
            for _ in range(int(m["steps"])):
                c = steps[k]
                steps[k] = c[:5] + (r,)
                k += 1
    est = [c[2] + P * c[3] for c in steps]
    res = {"P": P, "runs": [], "unknown_mnemonics": sorted(prof.unknown)}
    by_run = {}
    for k, c in enumerate(steps):
        by_run.setdefault(c[5], []).append(k)
    for r, idx in sorted(by_run.items()):
        meta = runs_meta[r] if 0 <= r < len(runs_meta) else {"name": f"run{r}"}
        ins = [steps[k][1] for k in idx]
        cy = [est[k] for k in idx]
        res["runs"].append({"run": r, "name": meta.get("name"), "steps": len(idx),
                            "instr": _mmm(ins), "cycles": _mmm(cy),
                            "worst_step": idx[max(range(len(idx)), key=lambda j: cy[j])] - idx[0]})
    ins_all = [c[1] for c in steps]
    res["all"] = {"steps": len(steps), "instr": _mmm(ins_all), "cycles": _mmm(est)}
    w = max(range(len(steps)), key=lambda k: est[k])
    ws = steps[w]
    res["worst"] = {"index": w, "run": ws[5], "step_in_run": w - by_run[ws[5]][0], "instr": ws[1],
                    "cycles": est[w], "cycles_P1": ws[2] + ws[3], "cycles_P3": ws[2] + 3 * ws[3],
                    "refills": ws[3], "fp": ws[4]}
    fpw = ws[4]
    res["worst"]["flops"] = sum(m4_timing.FLOPS.get(k, 0) * v for k, v in fpw.items())
    res["worst"]["fp_floor_cycles"] = (fpw.get("add", 0) + fpw.get("mul", 0) + 3 * fpw.get("fma", 0) +
                                       3 * fpw.get("mla", 0) + 14 * (fpw.get("div", 0) + fpw.get("sqrt", 0)))
    # FP ops over all steps (mean) and the FLOP floor of the median step
    tot = {}
    for c in steps:
        for k, v in c[4].items():
            tot[k] = tot.get(k, 0) + v
    res["fp_mean"] = {k: v / len(steps) for k, v in sorted(tot.items())}
    flops_each = [sum(m4_timing.FLOPS.get(k, 0) * v for k, v in c[4].items()) for c in steps]
    floor_each = [c[4].get("add", 0) + c[4].get("mul", 0) + 3 * c[4].get("fma", 0) + 3 * c[4].get("mla", 0) +
                  14 * (c[4].get("div", 0) + c[4].get("sqrt", 0)) for c in steps]
    res["flops"] = _mmm(flops_each)
    res["fp_floor_cycles"] = _mmm(floor_each)
    for name in ("thmb_note_cost", "thmb_init", "thmb_update_box"):
        cs = [c for c in prof.calls if c[0] == name]
        if cs:
            res[name] = {"calls": len(cs), "instr": _mmm([c[1] for c in cs]),
                         "cycles": _mmm([c[2] + P * c[3] for c in cs])}
    # per-function breakdown (innermost inlined function), mean per step and in the worst step
    names = prof.img.inline_names(prof.pc_count.keys())
    def attribute(pc):
        fn, src, _ln = names.get(pc, ("??", "", 0))
        if fn in ("??", ""):
            f = prof.img.func_of(pc)
            fn = f[2] if f else hex(pc)
        return group_of(fn, src), fn

    func_tot = {}
    for pc, cnt in prof.pc_count.items():
        g, fn = attribute(pc)
        e = func_tot.setdefault((g, fn), [0, 0])
        e[0] += cnt
        e[1] += prof.pc_cycles.get(pc, 0) + P * prof.pc_refills.get(pc, 0)
    nsteps = max(len(steps), 1)
    res["functions"] = [{"group": g, "function": fn, "instr_per_step": v[0] / nsteps,
                         "cycles_per_step": v[1] / nsteps}
                        for (g, fn), v in sorted(func_tot.items(), key=lambda kv: -kv[1][1])]
    grp = {g: [0.0, 0.0] for g in GROUPS}
    for f in res["functions"]:
        grp.setdefault(f["group"], [0.0, 0.0])
        grp[f["group"]][0] += f["instr_per_step"]
        grp[f["group"]][1] += f["cycles_per_step"]
    res["groups_mean"] = {g: {"instr": v[0], "cycles": v[1]} for g, v in grp.items()}
    wg = {g: [0, 0] for g in GROUPS}
    wf = {}
    for pc, c, r in prof.step_groups[w]:
        g, fn = attribute(pc)
        wg.setdefault(g, [0, 0])
        wg[g][0] += 1
        wg[g][1] += c + P * r
        e = wf.setdefault((g, fn), [0, 0])
        e[0] += 1
        e[1] += c + P * r
    res["groups_worst"] = {g: {"instr": v[0], "cycles": v[1]} for g, v in wg.items()}
    res["functions_worst"] = [{"group": g, "function": fn, "instr": v[0], "cycles": v[1]}
                              for (g, fn), v in sorted(wf.items(), key=lambda kv: -kv[1][1])]
    res["per_step"] = [{"run": c[5], "instr": c[1], "cycles": est[k]} for k, c in enumerate(steps)]
    return res


def write_worst_pcs(prof: "Profile", img: "Image", w: int, P: int, path: Path) -> None:
    """The worst step's instructions, per PC: how often each ran and its estimated cycles (with P per refill)."""
    acc = {}
    for pc, c, r in prof.step_groups[w]:
        e = acc.setdefault(pc, [0, 0])
        e[0] += 1
        e[1] += c + P * r
    names = img.inline_names(acc.keys())
    with open(path, "w") as f:
        f.write("# pc       count  cycles  function (innermost inlined) : line  instruction\n")
        for pc in sorted(acc):
            fn, _src, ln = names.get(pc, ("??", "", 0))
            ins = img.insns.get(pc)
            text = f"{ins[1]} {ins[2]}" if ins else "?"
            f.write(f"{pc:08x} {acc[pc][0]:6d} {acc[pc][1]:7d}  {fn}:{ln}  {text}\n")


def icount_check(res: dict, run_file: Path, shift: int) -> dict:
    """SysTick under -icount counts 2^shift/40 ticks per instruction (25 MHz SysTick clock): ticks*40/2^shift
    minus the trace's instruction count must be the same constant (the measurement's own instructions) for
    every step, to within the tick quantisation."""
    costs = []
    for line in run_file.read_text(errors="replace").splitlines():
        if line.startswith("O "):
            costs.append(int(line.rsplit("c=", 1)[1]))
    steps = res["per_step"]
    if len(costs) != len(steps):
        return {"ok": False, "why": f"{len(costs)} O lines vs {len(steps)} traced steps"}
    off = [c * 40.0 / (1 << shift) - s["instr"] for c, s in zip(costs, steps)]
    return {"ok": True, "steps": len(off), "offset_min": min(off), "offset_max": max(off),
            "spread": max(off) - min(off)}


def _mmm(v):
    if not v:
        return {"min": 0, "median": 0, "max": 0, "mean": 0}
    return {"min": min(v), "median": statistics.median_low(v), "max": max(v), "mean": sum(v) / len(v)}


def print_report(res: dict, out=sys.stdout):
    P = res["P"]
    p = lambda *a: print(*a, file=out)  # noqa: E731
    p(f"thmb_step on the emulated Cortex-M4F: executed instructions (exact, QEMU trace) and estimated cycles")
    p(f"(tools/m4_timing.py table, zero wait states, P = {P}; the worst step also at P = 1 and P = 3)")
    p("")
    p(f"{'run':<42} {'steps':>6} {'instr min/med/max':>20} {'est. cycles min/med/max':>25}")
    for r in res["runs"] + [dict(res["all"], name="all runs")]:
        i, c = r["instr"], r["cycles"]
        p(f"{str(r['name']):<42} {r['steps']:>6} {i['min']:>6}/{i['median']:>6}/{i['max']:>6} "
          f"{c['min']:>8}/{c['median']:>7}/{c['max']:>7}")
    w = res["worst"]
    name = res["runs"][[r["run"] for r in res["runs"]].index(w["run"])]["name"] if res["runs"] else "?"
    p("")
    p(f"worst step: {name} step {w['step_in_run']}: {w['instr']} instructions, {w['cycles']} cycles "
      f"(P=1: {w['cycles_P1']}, P=3: {w['cycles_P3']}; {w['refills']} pipeline refills)")
    fp = w["fp"]
    p(f"  FP ops: " + ", ".join(f"{k} {v}" for k, v in sorted(fp.items())) +
      f"  ->  {w['flops']} FLOP (+ {fp.get('div', 0)} div, {fp.get('sqrt', 0)} sqrt); "
      f"FLOP-count floor {w['fp_floor_cycles']} cycles")
    fl, ff = res["flops"], res["fp_floor_cycles"]
    p(f"  over all steps: FLOP min/med/max {fl['min']}/{fl['median']}/{fl['max']}, "
      f"FLOP-count floor cycles {ff['min']}/{ff['median']}/{ff['max']}")
    for name in ("thmb_note_cost", "thmb_init", "thmb_update_box"):
        if name in res:
            r = res[name]
            p(f"  {name}: {r['calls']} calls, {r['instr']['max']} instructions / {r['cycles']['max']} cycles at most")
    p("")
    p(f"{'group':<10} {'mean instr':>11} {'mean cycles':>12} {'worst-step instr':>17} {'worst-step cycles':>18}")
    tot_m = sum(v["cycles"] for v in res["groups_mean"].values()) or 1
    for g in res["groups_mean"]:
        m = res["groups_mean"][g]
        wv = res["groups_worst"].get(g, {"instr": 0, "cycles": 0})
        p(f"{g:<10} {m['instr']:>11.1f} {m['cycles']:>12.1f} {wv['instr']:>17} {wv['cycles']:>18}"
          f"   ({100.0 * m['cycles'] / tot_m:4.1f} %)")
    p("")
    p("functions (innermost inlined function; mean per step over all runs, and in the worst step):")
    wmap = {(f["group"], f["function"]): f for f in res["functions_worst"]}
    for f in res["functions"][:25]:
        wv = wmap.get((f["group"], f["function"]), {"instr": 0, "cycles": 0})
        p(f"  {f['group']:<9} {f['function']:<34} {f['instr_per_step']:>8.1f} instr {f['cycles_per_step']:>8.1f} cyc"
          f"   worst {wv['instr']:>5} instr {wv['cycles']:>6} cyc")
    if res["unknown_mnemonics"]:
        p(f"mnemonics not in the table (charged 1 cycle): {', '.join(res['unknown_mnemonics'])}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--elf", required=True, type=Path)
    ap.add_argument("--qemu", default="qemu-system-arm -M mps2-an386 -nographic -monitor none -serial none "
                                      "-semihosting-config enable=on,target=native")
    ap.add_argument("--trace", type=Path, help="analyse this existing -d exec log instead of running QEMU")
    ap.add_argument("--P", type=int, default=m4_timing.P_DEFAULT)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--report", type=Path, help="also write the printed report here")
    ap.add_argument("--quiet", action="store_true", help="print only the summary lines")
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--no-init", action="store_true", help="do not measure thmb_init() (faster)")
    ap.add_argument("--icount-run", type=Path,
                    help="output of the same image run with -icount shift=N (O lines with c=<SysTick ticks>): "
                         "cross-check the trace's per-step instruction counts against it")
    ap.add_argument("--icount-shift", type=int, default=7)
    ap.add_argument("--worst-pcs", type=Path,
                    help="also write the worst step's executed instructions here, one line per PC in address order: "
                         "executions, estimated cycles, function, source line, disassembly")
    a = ap.parse_args(argv)

    img = Image(a.elf)
    prof = Profile(img, a.P, tuple(e for e in ENTRIES if not (a.no_init and e == "thmb_init")))
    stdout_text = ""
    if a.trace:
        with open(a.trace, "rb") as f:
            prof.feed(f)
    else:
        with tempfile.TemporaryDirectory(prefix="m4prof") as td:
            fifo = os.path.join(td, "trace.fifo")
            os.mkfifo(fifo)
            dfilter = None
            if a.no_init:
                # do not even log the code only thmb_init() runs (its model sampling is millions of instructions);
                # what thmb_update_box() shares with it (the box constants, the eps grid) stays logged
                only_init = (img.reach(["thmb_init"]) -
                             img.reach(["thmb_step", "thmb_note_cost", "thmb_update_box"])) | {"thmb_init"}
                dfilter = img.dfilter_without(only_init)
            cmd = qemu_cmd(a.qemu, a.elf, fifo, dfilter=dfilter)
            outf = open(os.path.join(td, "stdout.txt"), "w+")
            proc = subprocess.Popen(cmd, stdout=outf, stderr=subprocess.STDOUT)
            timer = threading.Timer(a.timeout, proc.kill)
            timer.start()
            try:
                with open(fifo, "rb", buffering=1 << 20) as f:
                    prof.feed(f)
            finally:
                rc = proc.wait()
                timer.cancel()
            outf.seek(0)
            stdout_text = outf.read()
            outf.close()
            if rc != 0:
                print(stdout_text[-2000:], file=sys.stderr)
                raise SystemExit(f"m4_profile: the image exited with status {rc}")
    runs_meta = []
    for line in stdout_text.splitlines():
        if line.startswith("R "):
            parts = line.split()
            runs_meta.append({"name": parts[2], **{k: v for k, v in (x.split("=", 1) for x in parts[3:] if "=" in x)}})
    res = summarize(prof, runs_meta, a.P)
    if a.icount_run:
        res["icount_check"] = icount_check(res, a.icount_run, a.icount_shift)
    res["elf"] = str(a.elf)
    res["image_stdout_tail"] = stdout_text.splitlines()[-3:]
    if a.worst_pcs:
        write_worst_pcs(prof, img, res["worst"]["index"], a.P, a.worst_pcs)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps(res, indent=1))
    ic = res.get("icount_check")
    if ic:
        if ic.get("ok"):
            print(f"m4_profile: SysTick/-icount cross-check: ticks*40/2^{a.icount_shift} - traced instructions = "
                  f"{ic['offset_min']:.2f} .. {ic['offset_max']:.2f} over {ic['steps']} steps "
                  f"(spread {ic['spread']:.2f} instructions)")
        else:
            print(f"m4_profile: SysTick/-icount cross-check not possible: {ic['why']}")
    if a.quiet:
        w = res["worst"]
        al = res["all"]
        print(f"m4_profile: {al['steps']} steps, instructions min/median/max {al['instr']['min']}/"
              f"{al['instr']['median']}/{al['instr']['max']}, estimated cycles (P={a.P}) {al['cycles']['min']}/"
              f"{al['cycles']['median']}/{al['cycles']['max']} (worst step P=1..3: {w['cycles_P1']}..{w['cycles_P3']})")
    else:
        print_report(res)
    if a.report:
        with open(a.report, "w") as f:
            print_report(res, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())

#!/usr/bin/env python3
"""Checks of the Cortex-M4F build: link-map/symbol checks, sizes, stack depth, emulated-vs-host outputs, budgets.

    check_image.py --build build/target image          # no heap, no soft double, no printf, allowed externals
    check_image.py --build build/target size           # size report (make size-report)
    check_image.py --build build/target test --m4-run F --host-run F --m4-trig-run F --host-trig-run F \
                   --host-trig-stats F --host-general-run F --profile F.json   # every check + budgets

The budgets are in test/target/budgets.toml (each with the measurement it was set from). Run by mk/target.mk.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import struct
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
CROSS = os.environ.get("CROSS_COMPILE", "arm-none-eabi-")

# Symbols that must not be in the image at all.
HEAP = re.compile(r"^(malloc|free|calloc|realloc|reallocf|memalign|_malloc_r|_free_r|_calloc_r|_realloc_r|"
                  r"_sbrk|_sbrk_r|sbrk|__malloc_av_|__malloc_lock)$")
SOFT_FP = re.compile(r"^(__aeabi_(d\w+|f2d|d2f|i2d|ui2d|l2d|ul2d|cdcmp\w*|cdrcmp\w*|cfcmp\w*|cfrcmp\w*|"
                     r"f(add|sub|rsub|mul|div|cmp\w*|2iz|2uiz|2lz|2ulz)|i2f|ui2f|l2f|ul2f)|"
                     r"__(add|sub|mul|div|neg)[sd]f3|__extendsfdf2|__truncdfsf2|__fix\w*[sd]f\w*|__float\w*[sd]f|"
                     r"__(eq|ne|lt|le|gt|ge|un)[sd]f2)$")
STDIO = re.compile(r"(printf|scanf)|^(puts|putchar|fputs|fputc|fwrite|fflush|_write|_write_r|__sfvwrite_r|"
                   r"__swsetup_r|__sinit|_impure_ptr|__errno|errno)$")
# External symbols the core may use (everything else, e.g. errno, stdio or heap, fails the check).
CORE_EXTERNALS = {"sinf", "cosf", "sincosf", "sqrtf", "fabsf", "floorf", "ceilf", "roundf", "truncf", "fmodf",
                  "rintf", "nearbyintf", "memset", "memcpy", "memmove", "memcmp"}
# libm trig: newlib's and glibc's differ by an ULP now and then, so while the core calls one of these the M4 and
# host outputs cannot be compared bit for bit (budgets.toml [compare]).
LIBM_TRIG = {"sinf", "cosf", "sincosf"}

# The 50 words of an O line (profile_app.h).
FIELDS = ["cycle", "flags"]
for _j in range(3):
    for _ch in ("enc", "tach"):
        FIELDS += [f"j{_j}.{_ch}.residual", f"j{_j}.{_ch}.lo", f"j{_j}.{_ch}.hi", f"j{_j}.{_ch}.ratio",
                   f"j{_j}.{_ch}.bits"]
    FIELDS += [f"j{_j}.q_valid", f"j{_j}.qd_valid", f"j{_j}.q_unc", f"j{_j}.qd_unc", f"j{_j}.u", f"j{_j}.isolation"]
INT_FIELDS = {i for i, n in enumerate(FIELDS) if n in ("cycle", "flags") or n.endswith(".bits") or
              n.endswith(".isolation")}


def sh(cmd, **kw) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw).stdout


class Results:
    def __init__(self):
        self.items = []

    def check(self, name: str, ok: bool, detail: str = "", fatal: bool = True) -> bool:
        """Records a check; a non-fatal one that fails prints WARN and is not counted."""
        if fatal or ok:
            self.items.append((name, bool(ok), detail))
        tag = "PASS" if ok else ("FAIL" if fatal else "WARN")
        print(f"{tag} {name}" + (f": {detail}" if detail else ""), flush=True)
        return ok

    def summary(self) -> int:
        p = sum(1 for _, ok, _ in self.items if ok)
        f = len(self.items) - p
        print(f"test-target: {p} passed, {f} failed")
        return 0 if f == 0 else 1


DEFAULT_ROBOT = "puma560"


def budgets(robot: str = DEFAULT_ROBOT) -> dict:
    """The budgets of a robot: the top-level tables for the default robot, [robot.<name>.*] for another one (its
    own size, stack and cycle budgets; [compare] and [can] are shared). KeyError names a robot without budgets."""
    b = tomllib.loads((HERE / "budgets.toml").read_text())
    if robot == DEFAULT_ROBOT:
        return b
    own = b.get("robot", {}).get(robot)
    if own is None:
        raise KeyError(f"no budgets for robot {robot!r} in test/target/budgets.toml ([robot.{robot}.size], ...)")
    return {**{k: v for k, v in b.items() if k in ("compare", "can")}, **own}


# ---- symbols, map ----------------------------------------------------------------------------------------

def nm_defined(elf: Path) -> dict:
    out = {}
    for line in sh([CROSS + "nm", "-S", "--defined-only", str(elf)]).splitlines():
        p = line.split()
        if len(p) >= 3:
            out[p[-1]] = (p[-2] if len(p) == 4 else "", p[1] if len(p) == 4 else "")
    return out


def archive_undefined(lib: Path) -> dict:
    """member -> set of undefined symbols; plus the set of symbols the archive defines."""
    und = {}
    defined = set()
    member = None
    for line in sh([CROSS + "nm", str(lib)]).splitlines():
        if line.endswith(":") and not line.startswith(" "):
            member = line[:-1]
            und[member] = set()
            continue
        p = line.split()
        if len(p) == 2 and p[0] == "U":
            und[member].add(p[1])
        elif len(p) == 3 and p[1] in "TtDdBbRrWwCV":
            defined.add(p[2])
    return {"members": und, "defined": defined}


def parse_map(map_path: Path) -> dict:
    """Input sections placed in the image, with their owner (file or archive(member)), and the archive pulls."""
    text = map_path.read_text()
    pulls = {}
    head = text.split("Discarded input sections")[0]
    for m in re.finditer(r"^(\S+\.a\(\S+?\.o\))\n\s+(\S+)\s+\((\S+)\)", head, re.M):
        pulls[m.group(1)] = (m.group(2), m.group(3))
    body = text.split("Linker script and memory map", 1)[1]
    secs = []
    for m in re.finditer(r"^ (\.[^\s]+|COMMON)\s*\n?\s+0x([0-9a-f]+)\s+0x([0-9a-f]+)\s+(\S+)$", body, re.M):
        size = int(m.group(3), 16)
        if size:
            secs.append((m.group(1), int(m.group(2), 16), size, m.group(4)))
    return {"sections": secs, "pulls": pulls}


def _kind(sec: str) -> str:
    if sec.startswith((".text", ".rodata", ".isr_vector", ".ARM")):
        return "flash"
    if sec.startswith(".data"):
        return "data"
    if sec.startswith(".bss") or sec == "COMMON":
        return "bss"
    return "other"


def core_closure(mp: dict) -> set:
    """Archive members in the image pulled (directly or transitively) by the core library libthmb.a."""
    pulls = mp["pulls"]
    core = {m for m in pulls if "libthmb.a(" in m}
    changed = True
    while changed:
        changed = False
        for member, (by, _sym) in pulls.items():
            if member not in core and any(by == c or by.endswith(c) for c in core):
                core.add(member)
                changed = True
    return core


# ---- image checks ---------------------------------------------------------------------------------------

def _soft_double_users(lib: Path) -> list:
    users = []
    fn = None
    for line in sh([CROSS + "objdump", "-d", str(lib)]).splitlines():
        m = re.match(r"^[0-9a-f]+ <([^>]+)>:", line)
        if m:
            fn = m.group(1)
        elif fn and "__aeabi_d" in line and (not users or users[-1] != fn):
            users.append(fn)
    return users


def core_imports(build: Path) -> set:
    """External symbols of the core library libthmb.a (undefined in it, defined elsewhere)."""
    lib = archive_undefined(build / "libthmb.a")
    ext = set()
    for und in lib["members"].values():
        ext |= {u for u in und if u not in lib["defined"]}
    return ext


def image_checks(build: Path, res: Results, fatal_can: bool = True) -> None:
    elf = build / "thmb_profile.elf"
    syms = nm_defined(elf)
    heap = sorted(s for s in syms if HEAP.match(s))
    res.check("image: no heap (malloc/free/_sbrk)", not heap, ", ".join(heap) or "none linked")
    soft = sorted(s for s in syms if SOFT_FP.match(s))
    res.check("image: no soft-float/double routine (__aeabi_d*, __aeabi_f2d, ...)", not soft,
              ", ".join(soft) or "none linked")
    stdio = sorted(s for s in syms if STDIO.search(s))
    res.check("image: no printf/stdio/errno", not stdio, ", ".join(stdio) or "none linked")
    lib = archive_undefined(build / "libthmb.a")
    ext = core_imports(build)
    bad = sorted(ext - CORE_EXTERNALS)
    res.check("core library: external symbols only from the allowed libm/libc set", not bad,
              ("not allowed: " + ", ".join(bad)) if bad else "uses " + ", ".join(sorted(ext)))
    mp = parse_map(build / "thmb_profile.map")
    closure = core_closure(mp)
    lib_members = sorted(m.split("(")[1].rstrip(")") for m in closure if "libthmb.a(" not in m)
    bad_members = [m for m in lib_members if re.search(r"malloc|sbrk|printf|fvwrite|impure|errno|"
                                                       r"(add|sub|mul|div)df|extendsfdf|truncdfsf|aeabi_d", m)]
    res.check("map: library members pulled in by the core", not bad_members,
              ", ".join(lib_members) if not bad_members else "forbidden: " + ", ".join(bad_members))
    if (build / "libthmb_can.a").exists():
        can = archive_undefined(build / "libthmb_can.a")
        cext = set()
        for und in can["members"].values():
            cext |= {u for u in und if u not in can["defined"] and u not in lib["defined"]}
        cbad = sorted(cext - CORE_EXTERNALS)
        users = _soft_double_users(build / "libthmb_can.a") if cbad else []
        res.check("CAN library (firmware/can): external symbols only from the allowed set (no soft double)",
                  not cbad, (f"not allowed: {', '.join(cbad)}, called by {len(users)} functions, e.g. "
                             f"{', '.join(users[:3])}") if cbad else "uses " + (", ".join(sorted(cext)) or "nothing"),
                  fatal=fatal_can)
    # stack painting helper must be a leaf that pushes nothing (its SP is the caller's)
    dis = sh([CROSS + "objdump", "-d", "--no-show-raw-insn", str(elf)])
    m = re.search(r"<thmb_app_stack_paint>:\n(.*?)\n\n", dis, re.S)
    body = m.group(1) if m else ""
    pushes = re.findall(r"\t(push|stmdb|sub\s+sp|vpush)", body)
    res.check("port: thmb_app_stack_paint is a leaf without pushes", bool(m) and not pushes and " bl\t" not in body)


# ---- sizes ------------------------------------------------------------------------------------------------

def berkeley(path: Path) -> list:
    rows = []
    for line in sh([CROSS + "size", "-B", str(path)]).splitlines()[1:]:
        p = line.split()
        if len(p) >= 6:
            name = p[5] if len(p) == 6 else " ".join(p[5:])
            rows.append((name.split(" (ex ")[0], int(p[0]), int(p[1]), int(p[2])))
    return rows


def probe_sizes(cc: str, build: Path) -> dict:
    src = ("#include \"thmb.h\"\n"
           "const unsigned char thmb_probe_thmb_t[sizeof(thmb_t)] = {0};\n"
           "const unsigned char thmb_probe_config[sizeof(thmb_config_t)] = {0};\n"
           "const unsigned char thmb_probe_input[sizeof(thmb_input_t)] = {0};\n"
           "const unsigned char thmb_probe_output[sizeof(thmb_output_t)] = {0};\n"
           "const unsigned char thmb_probe_diag[sizeof(thmb_diag_t)] = {0};\n")
    with tempfile.TemporaryDirectory() as td:
        c = Path(td) / "probe.c"
        o = Path(td) / "probe.o"
        c.write_text(src)
        subprocess.run(shlex.split(cc) + ["-Wno-missing-variable-declarations", "-c", str(c), "-o", str(o)],
                       check=True, cwd=REPO)
        out = {}
        for line in sh([CROSS + "nm", "-S", str(o)]).splitlines():
            p = line.split()
            if len(p) == 4 and p[3].startswith("thmb_probe_"):
                out[p[3][len("thmb_probe_"):]] = int(p[1], 16)
        return out


def sizes(build: Path, cc: str) -> dict:
    lib_rows = berkeley(build / "libthmb.a")
    lib_tot = [sum(r[i] for r in lib_rows) for i in (1, 2, 3)]
    img = berkeley(build / "thmb_profile.elf")[0]
    mp = parse_map(build / "thmb_profile.map")
    closure = core_closure(mp)
    core_img = {"flash": 0, "data": 0, "bss": 0}
    libm_img = {"flash": 0, "data": 0, "bss": 0}
    canned = 0
    for sec, _addr, size, owner in mp["sections"]:
        k = _kind(sec)
        if k == "other":
            continue
        if "libthmb.a(" in owner:
            core_img[k] += size
        elif owner in closure:
            libm_img[k] += size
        if "thmb_canned" in owner and k == "flash":
            canned += size
    g474 = build / "thmb_profile_g474.elf"
    out = {
        "lib_objects": [{"object": r[0], "text": r[1], "data": r[2], "bss": r[3]} for r in lib_rows],
        "lib_total": {"text": lib_tot[0], "data": lib_tot[1], "bss": lib_tot[2]},
        "core_in_image": core_img,
        "libs_for_core_in_image": libm_img,
        "image": {"text": img[1], "data": img[2], "bss": img[3], "canned_inputs": canned},
        "types": probe_sizes(cc, build),
    }
    if (build / "libthmb_can.a").exists():
        can_rows = berkeley(build / "libthmb_can.a")
        out["can_lib_total"] = {k: sum(r[i] for r in can_rows) for k, i in (("text", 1), ("data", 2), ("bss", 3))}
    if g474.exists():
        g = berkeley(g474)[0]
        out["image_stm32g474"] = {"text": g[1], "data": g[2], "bss": g[3]}
    return out


def print_sizes(s: dict, st: dict | None = None) -> None:
    print("Cortex-M4F core library (firmware/core/*.c, arm-none-eabi-gcc, the host's warnings and FP flags, -O2):")
    print(f"  {'object':<28} {'text+rodata':>12} {'data':>6} {'bss':>6}")
    for r in s["lib_objects"]:
        print(f"  {r['object']:<28} {r['text']:>12} {r['data']:>6} {r['bss']:>6}")
    t = s["lib_total"]
    print(f"  {'total (every function)':<28} {t['text']:>12} {t['data']:>6} {t['bss']:>6}")
    c = s["core_in_image"]
    m = s["libs_for_core_in_image"]
    print(f"  linked into the image after --gc-sections: core {c['flash']} B flash, {c['data']} B data, "
          f"{c['bss']} B bss; libm/libc members the core pulls in: {m['flash']} B flash")
    if "can_lib_total" in s:
        ct = s["can_lib_total"]
        print(f"CAN library (firmware/can/*.c): text+rodata {ct['text']}, data {ct['data']}, bss {ct['bss']}")
    i = s["image"]
    print(f"profiling image thmb_profile.elf (mps2-an386): text {i['text']} (of which canned inputs "
          f"{i['canned_inputs']}), data {i['data']}, bss {i['bss']} (incl. 16 KiB stack)")
    if "image_stm32g474" in s:
        g = s["image_stm32g474"]
        print(f"same image linked for an STM32G474 (512 KiB flash, 96 KiB SRAM): text {g['text']}, data {g['data']}, "
              f"bss {g['bss']}")
    ty = s["types"]
    print("RAM of the caller-owned structures: " + ", ".join(f"sizeof({k}) = {v}" for k, v in ty.items()))
    if st:
        print(f"stack of thmb_step (worst path, static, from the disassembly): {st['worst']} B: "
              + " -> ".join(f"{f}({b})" for f, b in st["path"]))


# ---- stack and call graph -----------------------------------------------------------------------------------

def stack_analysis(build: Path, root: str = "thmb_step", exclude=()) -> dict:
    """Worst-case stack depth of root over the call graph of the linked image (disassembly), cross-checked with
    GCC's .su files for the core; fails on recursion or indirect calls."""
    elf = build / "thmb_profile.elf"
    dis = sh([CROSS + "objdump", "-d", "--no-show-raw-insn", str(elf)])
    funcs = {}
    for m in re.finditer(r"^([0-9a-f]+) <([^>]+)>:\n(.*?)(?=\n\n|\Z)", dis, re.S | re.M):
        funcs[m.group(2)] = (int(m.group(1), 16), m.group(3).splitlines())
    starts = {a: n for n, (a, _) in funcs.items()}
    frame = {}
    callees = {}
    indirect = {}
    for name, (_a, lines) in funcs.items():
        dec = 0
        cs = set()
        ind = []
        for ln in lines:
            p = ln.split("\t")
            if len(p) < 2:
                continue
            mn = p[1].strip() if len(p) > 1 else ""
            ops = p[2].strip() if len(p) > 2 else ""
            base = mn.split(".")[0]
            if base in ("push", "stmdb") and (base == "push" or ops.startswith("sp!")):
                regs = re.search(r"\{([^}]*)\}", ops)
                dec += 4 * _count_regs(regs.group(1)) if regs else 0
            elif base == "vpush" or (base == "vstmdb" and ops.startswith("sp!")):
                regs = re.search(r"\{([^}]*)\}", ops)
                dec += 4 * _count_regs(regs.group(1), fp=True) if regs else 0
            elif base in ("sub", "subw") and re.match(r"sp, (sp, )?#\d+", ops):
                dec += int(re.search(r"#(\d+)", ops).group(1))
            elif base in ("str", "strd") and re.search(r"\[sp, #-(\d+)\]!", ops):
                dec += int(re.search(r"\[sp, #-(\d+)\]!", ops).group(1))
            if base in ("bl", "b") or (base.startswith("b") and len(base) == 3 and base != "bic"
                                      and base not in ("bfc", "bfi", "bkp")):
                t = re.match(r"([0-9a-f]+) <([^>+]+)(\+0x[0-9a-f]+)?>", ops)
                if t and t.group(3) is None and t.group(2) != name and int(t.group(1), 16) in starts:
                    cs.add(t.group(2))
            if base == "blx" or (base == "bx" and ops != "lr") or (base == "mov" and ops.startswith("pc")):
                ind.append(ln.strip())
            if base == "ldr" and ops.startswith("pc,") and "[sp]" not in ops:
                ind.append(ln.strip())
        frame[name] = dec
        callees[name] = cs
        indirect[name] = ind
    if root not in funcs:
        raise SystemExit(f"check_image: {root} not found in {elf}")
    # worst path with cycle detection
    memo = {}
    onstack = []
    recursion = []

    def worst(f):
        if f in exclude:
            return (0, [])
        if f in memo:
            return memo[f]
        if f in onstack:
            recursion.append(" -> ".join(onstack[onstack.index(f):] + [f]))
            return (0, [])
        onstack.append(f)
        best = (0, [])
        for c in sorted(callees.get(f, ())):
            w = worst(c)
            if w[0] > best[0]:
                best = w
        onstack.pop()
        r = (frame.get(f, 0) + best[0], [(f, frame.get(f, 0))] + best[1])
        memo[f] = r
        return r

    total, path = worst(root)
    reach = set()
    todo = [root]
    while todo:
        f = todo.pop()
        if f in reach:
            continue
        reach.add(f)
        todo.extend(callees.get(f, ()))
    ind = {f: indirect[f] for f in reach if indirect.get(f)}
    # GCC's own numbers for the core functions on the path
    su = {}
    for p in build.rglob("*.su"):
        if p.relative_to(build).parts[0] != "core":
            continue
        for line in p.read_text().splitlines():
            parts = line.split("\t")
            if len(parts) == 3:
                fn = parts[0].rsplit(":", 1)[-1]
                su[fn] = (int(parts[1]), parts[2])
    mism = []
    dynamic = []
    for f in reach:
        base = f.split(".")[0]
        if base in su:
            if su[base][1] != "static":
                dynamic.append(f"{f} ({su[base][1]})")
            if su[base][0] != frame.get(f, 0):
                mism.append(f"{f}: .su {su[base][0]} vs disassembly {frame.get(f, 0)}")
    ci_indirect = []
    for p in build.rglob("*.ci"):
        if p.relative_to(build).parts[0] == "core" and "__indirect_call" in p.read_text():
            ci_indirect.append(p.name)
    return {"worst": total, "path": path, "reachable": sorted(reach), "recursion": recursion,
            "indirect": ind, "su_mismatch": mism, "dynamic": dynamic, "ci_indirect": ci_indirect,
            "frames": {f: frame.get(f, 0) for f in sorted(reach)}}


def _count_regs(lst: str, fp: bool = False) -> int:
    n = 0
    for item in lst.split(","):
        item = item.strip()
        if not item:
            continue
        if "-" in item:
            a, b = item.split("-")
            k = int(re.sub(r"\D", "", b)) - int(re.sub(r"\D", "", a)) + 1
            n += k * (2 if a.strip().startswith("d") else 1)
        else:
            n += 2 if item.startswith("d") else 1
    return n


# ---- run outputs -------------------------------------------------------------------------------------------

def parse_run(path: Path) -> dict:
    out = {"O": [], "D": [], "V": [], "K": [], "H": None, "E": None, "R": [], "P": [], "B": []}
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith("O "):
            p = line.split()
            cost = int(p[-1][2:]) if p[-1].startswith("c=") else None
            words = [int(x, 16) for x in p[4:54]]
            out["O"].append({"cycle": int(p[1], 16), "status": int(p[2], 16), "hash": p[3], "w": words,
                             "cost": cost})
        elif line.startswith("D "):
            out["D"].append(dict(kv.split("=", 1) for kv in line.split()[2:]) | {"run": line.split()[1]})
        elif line.startswith("V "):
            out["V"].append(dict(kv.split("=", 1) for kv in line.split()[2:]))
        elif line.startswith("K "):
            out["K"].append(dict(kv.split("=", 1) for kv in line.split()[2:]))
        elif line.startswith("R "):
            out["R"].append(line)
        elif line.startswith("B "):
            out["B"].append(dict(kv.split("=", 1) for kv in line.split()[2:]) | {"run": line.split()[1]})
        elif line.startswith("P "):
            out["P"].append(dict(kv.split("=", 1) for kv in line.split()[2:]) | {"run": line.split()[1]})
        elif line.startswith("H "):
            out["H"] = line
        elif line.startswith("E "):
            out["E"] = line
    return out


def ulp(a: int, b: int) -> int:
    """Distance of two float bit patterns in units in the last place (number of floats between them)."""
    def key(u):
        return -(u & 0x7FFFFFFF) if u & 0x80000000 else u
    return abs(key(a) - key(b))


def fval(u: int) -> float:
    return struct.unpack("<f", struct.pack("<I", u))[0]


def ulp_of(x: float) -> float:
    """Spacing of float32 numbers at magnitude x (2^-149 below the normal range)."""
    import math
    x = abs(x)
    if x < 1.1754944e-38:
        return 2.0 ** -149
    return 2.0 ** (math.frexp(x)[1] - 24)


# For lo/hi the difference is measured in ULPs of the larger end of the interval (lo = centre - half-width can
# cancel to a tiny number whose own ULP says nothing about the accuracy of the bound).
PARTNER = {}
for _i, _n in enumerate(FIELDS):
    if _n.endswith(".lo"):
        PARTNER[_i] = _i + 1
    elif _n.endswith(".hi"):
        PARTNER[_i] = _i - 1


def compare(m4: dict, host: dict, n_runs: int | None = None) -> dict:
    """Field-by-field comparison of the O lines (the first len(host O) of the M4's)."""
    mo, ho = m4["O"], host["O"]
    n = min(len(mo), len(ho))
    identical = 0
    int_diff = 0
    status_diff = 0
    per_field = {}
    first_diff = None
    for k in range(n):
        a, b = mo[k], ho[k]
        if a["status"] != b["status"]:
            status_diff += 1
        if a["w"] == b["w"] and a["status"] == b["status"]:
            identical += 1
            continue
        if first_diff is None:
            first_diff = k
        for i, (x, y) in enumerate(zip(a["w"], b["w"])):
            if x == y:
                continue
            if i in INT_FIELDS:
                int_diff += 1
                per_field.setdefault(FIELDS[i], {"steps": 0, "max_ulp": None, "max_scaled": None})["steps"] += 1
            else:
                e = per_field.setdefault(FIELDS[i], {"steps": 0, "max_ulp": 0, "max_scaled": 0.0})
                e["steps"] += 1
                e["max_ulp"] = max(e["max_ulp"], ulp(x, y))
                scale = max(abs(fval(x)), abs(fval(y)))
                if i in PARTNER:
                    j = PARTNER[i]
                    scale = max(scale, abs(fval(a["w"][j])), abs(fval(b["w"][j])))
                e["max_scaled"] = max(e["max_scaled"], abs(fval(x) - fval(y)) / ulp_of(scale))
    max_ulp = max([v["max_ulp"] for v in per_field.values() if v["max_ulp"] is not None] or [0])
    max_scaled = max([v["max_scaled"] for v in per_field.values() if v["max_scaled"] is not None] or [0.0])
    return {"steps_m4": len(mo), "steps_host": len(ho), "compared": n, "identical": identical,
            "int_field_diffs": int_diff, "status_diffs": status_diff, "fields": per_field, "max_ulp": max_ulp, "max_scaled": max_scaled,
            "first_diff": first_diff}


def identical_runs(a: dict, b: dict) -> tuple[bool, str]:
    """Whether two runs' O lines are the same bit for bit (status and every word, the same number of steps, at least
    one), and the detail the check prints."""
    c = compare(a, b)
    ok = c["identical"] == c["compared"] == len(a["O"]) == len(b["O"]) and len(b["O"]) > 0
    detail = (f"{c['identical']}/{c['compared']} steps identical"
              + (f" (first difference at step {c['first_diff']}: {sorted(c['fields'])[:4]})" if c["fields"] else ""))
    return ok, detail


def canned_runs(out: dict) -> int:
    """The number of canned runs: the leading R lines numbered 0, 1, ...; the passes after them (the overrun check's,
    repeated up to OVERRUN_TRIES times where a pass's clock moved, and the stack pass) restart the numbering."""
    n = 0
    for line in out["R"]:
        if line.split()[1] != str(n):
            break
        n += 1
    return n


def diag_equal(m4: dict, host: dict, runs: int) -> list:
    skip = {"cost_last", "cost_worst", "overruns"}
    bad = []
    for a, b in zip(m4["D"][:runs], host["D"][:runs]):
        da = {k: v for k, v in a.items() if k not in skip}
        db = {k: v for k, v in b.items() if k not in skip}
        if da != db:
            bad.append((da, db))
    return bad


# ---- commands ------------------------------------------------------------------------------------------------

def cmd_test(a, res: Results) -> None:
    robot = a.robot
    is_default = robot == DEFAULT_ROBOT
    try:
        b = budgets(robot)
    except KeyError as e:
        res.check(f"budgets of robot {robot} in budgets.toml", False, str(e))
        return
    print(f"  robot {robot}: budgets from test/target/budgets.toml" + ("" if is_default else f" [robot.{robot}]"))
    build = a.build
    image_checks(build, res, fatal_can=bool(b.get("can", {}).get("soft_double_fatal", True)))
    s = sizes(build, a.cc)
    st = stack_analysis(build)
    unreachable = b["stack"].get("unreachable", {})
    stx = stack_analysis(build, exclude=set(unreachable))
    print_sizes(s, st)
    if unreachable:
        print(f"  without the paths documented unreachable in budgets.toml ({', '.join(unreachable)}): "
              f"{stx['worst']} B: " + " -> ".join(f"{f}({b_})" for f, b_ in stx["path"]))

    # sizes
    bs = b["size"]
    lt = s["lib_total"]
    res.check("budget: core library flash (text+rodata, every function)",
              lt["text"] <= bs["core_flash_max"], f"{lt['text']} B <= {bs['core_flash_max']} B")
    res.check("budget: core library data+bss", lt["data"] + lt["bss"] <= bs["core_ram_max"],
              f"{lt['data']} + {lt['bss']} B <= {bs['core_ram_max']} B")
    res.check("budget: sizeof(thmb_t)", s["types"]["thmb_t"] <= bs["thmb_t_max"],
              f"{s['types']['thmb_t']} B <= {bs['thmb_t_max']} B")

    # stack
    bst = b["stack"]
    res.check("call graph of thmb_step: no recursion", not st["recursion"], "; ".join(st["recursion"]) or
              f"{len(st['reachable'])} functions reachable")
    res.check("call graph of thmb_step: no indirect calls (function pointers)",
              not st["indirect"] and not st["ci_indirect"],
              json.dumps(st["indirect"]) if st["indirect"] else (", ".join(st["ci_indirect"]) or "none"))
    res.check("stack: .su files agree with the disassembly, no dynamic frames",
              not st["su_mismatch"] and not st["dynamic"],
              "; ".join(st["su_mismatch"] + st["dynamic"]) or "all core frames static and equal")
    res.check("budget: worst-case stack of thmb_step (static, whole call graph incl. libm)",
              st["worst"] <= bst["step_stack_max_graph"], f"{st['worst']} B <= {bst['step_stack_max_graph']} B")
    res.check("budget: worst-case stack of thmb_step (static, without the documented-unreachable libm paths)",
              stx["worst"] <= bst["step_stack_max"], f"{stx['worst']} B <= {bst['step_stack_max']} B")

    # the emulated run
    m4 = parse_run(a.m4_run)
    host = parse_run(a.host_run)
    res.check("emulated M4 image ran to the end", m4["E"] == "E status=0", m4["E"] or "no E line (crash/timeout)")
    hs = re.search(r"sizeof_thmb_t=(\d+)", m4["H"] or "")
    res.check("sizeof(thmb_t) on the M4 (image) equals the probe", bool(hs) and int(hs.group(1)) ==
              s["types"]["thmb_t"], hs.group(0) if hs else "no H line")
    src = re.search(r"source=(.*)$", m4["H"] or "")
    if is_default:
        res.check("canned inputs recorded from the harness's closed loop (paper scenarios)",
                  bool(src) and src.group(1).startswith("harness runner"), src.group(1) if src else "no H line")
    else:
        res.check(f"canned inputs recorded from {robot}'s closed loop (test/target/canned_robot.c)",
                  bool(src) and src.group(1).startswith(f"test/target/canned_robot.c {robot}:"),
                  src.group(1) if src else "no H line")
    nsteps = len(host["O"])
    res.check("host reference ran", host["E"] == "E status=0" and nsteps > 0, f"{nsteps} steps")
    res.check("same number of steps on M4 and host", len(m4["O"]) == nsteps, f"{len(m4['O'])} vs {nsteps}")
    c = compare(m4, host)
    cmp_b = b["compare"]
    res.check("M4 vs host (native libm): status, flags, tests, isolation identical in every step",
              c["int_field_diffs"] == 0 and c["status_diffs"] == 0,
              f"{c['int_field_diffs']} integer-field and {c['status_diffs']} status differences")
    detail = (f"{c['identical']}/{c['compared']} steps bit-identical; max {c['max_scaled']:.1f} ULP of the field "
              f"(raw {c['max_ulp']})"
              + ("; " + ", ".join(f"{k}: {v['steps']} steps, {v['max_scaled']:.1f} ULP"
                                  for k, v in sorted(c["fields"].items(),
                                                     key=lambda kv: -(kv[1]['max_scaled'] or 0))[:6])
                 if c["fields"] else ""))
    core_trig = sorted(core_imports(build) & LIBM_TRIG)
    if core_trig:
        # Some core function still calls libm trig (newlib on the M4, glibc on the host): bit-for-bit equality
        # cannot hold; reported (WARN) and held to the libm allowance instead.
        res.check(f"M4 vs host (native libm): floats within {cmp_b['native_max_ulp']} ULP", c["max_scaled"] <=
                  cmp_b["native_max_ulp"], f"the core still calls {', '.join(core_trig)}: {detail}", fatal=False)
        res.check(f"M4 vs host (native libm): floats within {cmp_b['libm_trig_max_ulp']} ULP while the core calls "
                  f"{', '.join(core_trig)} (newlib vs glibc)", c["max_scaled"] <= cmp_b["libm_trig_max_ulp"], detail)
    else:
        res.check(f"M4 vs host (native libm): floats within {cmp_b['native_max_ulp']} ULP (the core calls no libm "
                  f"trig: same arithmetic)", c["max_scaled"] <= cmp_b["native_max_ulp"], detail)
    # the canned runs' counters (the overrun passes repeat one run a number of times that depends on each side's clock:
    # their counters are the V lines' checks)
    nruns = canned_runs(host)
    dbad = diag_equal(m4, host, nruns)
    nruns_m4 = canned_runs(m4)
    if nruns_m4 != nruns:
        dbad.append(({"canned runs": nruns_m4}, {"canned runs": nruns}))
    res.check("M4 vs host: diagnostics counters equal", not dbad and nruns > 0,
              str(dbad[:1]) if dbad else f"{nruns} canned runs")
    # trig replay: bit-for-bit
    mt = parse_run(a.m4_trig_run)
    ht = parse_run(a.host_trig_run)
    stats = a.host_trig_stats.read_text() if a.host_trig_stats and a.host_trig_stats.exists() else ""
    sm = re.search(r"calls=(\d+) hits=(\d+) misses=(\d+) glibc_differs=(\d+) max_ulp=(\d+)", stats)
    if core_trig:
        res.check("trig replay: every host sinf/cosf answered with the M4's value",
                  bool(sm) and int(sm.group(3)) == 0 and int(sm.group(1)) > 0,
                  (f"{sm.group(1)} calls, {sm.group(3)} misses; glibc differs from newlib in {sm.group(4)} "
                   f"(max {sm.group(5)} ULP)") if sm else "no stats")
    else:
        # the replay wrapper reports only once it is called: no stats line means no call
        res.check("trig replay: no sinf/cosf/sincosf call left to replay (the core uses its own kernel)",
                  not sm or int(sm.group(1)) == 0, f"{sm.group(1)} calls" if sm else "0 calls")
    res.check("M4 vs host with the same sinf/cosf values: bit-for-bit identical outputs", *identical_runs(mt, ht))
    res.check("trig-log image outputs equal the plain image's (logging changes nothing)",
              [o["w"] for o in mt["O"]] == [o["w"] for o in m4["O"]])
    # the copy of a joint's front half for its common state folds that state's conditions; built with
    # THMB_NO_COMMON_COPY every joint takes the general copy: the same outputs and counters, bit for bit
    hg = parse_run(a.host_general_run)
    gsame, gdetail = identical_runs(hg, host)
    gbad = diag_equal(hg, host, nruns)
    res.check("common-state copy == general copy (host, -DTHMB_NO_COMMON_COPY): bit-for-bit identical outputs "
              "and equal counters", gsame and not gbad, gdetail + (f"; counters differ: {gbad[:1]}" if gbad else ""))

    # overrun
    v = m4["V"][0] if m4["V"] else {}
    ok = (v.get("ok") == "1" and 0 < int(v.get("expected", 0)) < int(v.get("steps", 0))
          and v.get("flagged") == v.get("expected") == v.get("diag_overruns"))
    res.check("forced overrun (budget_cycles in the widest gap of the step costs): THMB_FLAG_OVERRUN and "
              "diag.overruns on exactly the steps above it, and steps on both sides",
              ok, " ".join(f"{k}={v[k]}" for k in ("run", "tries", "budget", "steps", "expected", "flagged",
                                                    "diag_overruns", "worst", "last") if k in v) or "no V line")
    vh = host["V"][0] if host["V"] else {}
    res.check("forced overrun on the host build (ns clock) as well", vh.get("ok") == "1",
              " ".join(f"{k}={vh[k]}" for k in ("tries", "budget", "expected", "flagged", "diag_overruns") if k in vh))
    # measured stack
    ks = [int(k["step_max"]) for k in m4["K"]]
    res.check("stack painted on the M4: deepest thmb_step use <= the static bound",
              bool(ks) and max(ks) <= stx["worst"],
              f"measured {max(ks) if ks else '?'} B (stack pass, every run), "
              f"static {stx['worst']} B ({st['worst']} B with every libm path)")

    # cycles (windowed profile)
    prof = json.loads(a.profile.read_text())
    bc = b["cycles"]
    w = prof["worst"]
    res.check("profile: every instruction of the step path is in the timing table",
              not prof["unknown_mnemonics"], ", ".join(prof["unknown_mnemonics"]) or "all known")
    # the paper's runs and the payload runs (a payload box adds its direction and out-of-span columns) separately
    # and a six-joint robot's double-fault run (two joints undecided at once, canned_robot.c) on its own budget
    def two(r: dict) -> bool:
        return "-two-drifts/" in str(r["name"])
    paper = [r for r in prof["runs"] if not str(r["name"]).startswith("payload-") and not two(r)]
    pay = [r for r in prof["runs"] if str(r["name"]).startswith("payload-")]
    dbl = [r for r in prof["runs"] if two(r)]
    pc = max(r["cycles"]["max"] for r in paper)
    pi = max(r["instr"]["max"] for r in paper)
    runs = "the paper's runs" if is_default else f"{robot}'s single-fault and fault-free canned runs"

    def floor(c: int) -> str:
        return f" (FLOP floor of that step: {w['flops']} FLOP)" if c == w["cycles"] and "flops" in w else ""
    res.check(f"budget: worst-case estimated cycles per thmb_step, {runs} (P=2, windowed profile)",
              pc <= bc["step_cycles_max"],
              f"{pc} <= {bc['step_cycles_max']} ({sum(r['steps'] for r in paper)} steps; instructions max {pi})")
    res.check(f"budget: worst-case executed instructions per thmb_step, {runs}", pi <= bc["step_instr_max"],
              f"{pi} <= {bc['step_instr_max']}")
    if "step_cycles_aim" in bc:
        # an aim, not a budget: reported (WARN while it is not met), never failed
        res.check(f"aim: worst-case estimated cycles per thmb_step <= {bc['step_cycles_aim']} ({runs})",
                  pc <= bc["step_cycles_aim"], f"{pc}{floor(pc)}", fatal=False)
    if dbl:
        dc = max(r["cycles"]["max"] for r in dbl)
        di = max(r["instr"]["max"] for r in dbl)
        dm = max(r["cycles"]["median"] for r in dbl)
        res.check("budget: worst-case estimated cycles per thmb_step, the two-drifts run (two joints undecided)",
                  "two_step_cycles_max" in bc and dc <= bc["two_step_cycles_max"],
                  f"{dc} <= {bc.get('two_step_cycles_max', '(no two_step_cycles_max)')} (median {dm}; "
                  f"instructions max {di})")
        res.check("budget: worst-case executed instructions per thmb_step, the two-drifts run",
                  "two_step_instr_max" in bc and di <= bc["two_step_instr_max"],
                  f"{di} <= {bc.get('two_step_instr_max', '(no two_step_instr_max)')}")
        if "step_cycles_aim" in bc:
            res.check(f"aim: worst-case estimated cycles per thmb_step <= {bc['step_cycles_aim']} (the two-drifts "
                      f"run)", dc <= bc["step_cycles_aim"], f"{dc}{floor(dc)}", fatal=False)
    if "payload_step_cycles_max" in bc:
        qc = max((r["cycles"]["max"] for r in pay), default=None)
        qm = max((r["cycles"]["median"] for r in pay), default=None)
        res.check("budget: worst-case estimated cycles per thmb_step with a payload box (the payload-grasp run)",
                  qc is not None and qc <= bc["payload_step_cycles_max"],
                  f"{qc} <= {bc['payload_step_cycles_max']} (median {qm}; P=1..3 of the worst of all runs: "
                  f"{w['cycles_P1']}..{w['cycles_P3']})" if qc is not None else "no payload run in the profile")
    else:
        print(f"SKIP payload-box cycle budget: robot {robot} has no payload run (its canned runs carry no payload; "
              f"the payload-grasp run is {DEFAULT_ROBOT}'s)")
    if "update_cycles_max" in bc:
        bu = prof.get("thmb_update_box")
        res.check("box changes ran on the M4 and the host, accepted (B lines: thmb_update_box() status 0)",
                  bool(m4["B"]) and len(m4["B"]) == len(host["B"]) and
                  all(x["status"] == "0" for x in m4["B"] + host["B"]),
                  f"{len(m4['B'])} on the M4, {len(host['B'])} on the host")
        res.check("budget: estimated cycles of a thmb_update_box() call (within one 1 kHz period at 170 MHz)",
                  bool(bu) and bu["cycles"]["max"] <= bc["update_cycles_max"],
                  (f"{bu['cycles']['max']} <= {bc['update_cycles_max']} ({bu['calls']} calls, "
                   f"{bu['instr']['max']} instructions)") if bu else "no thmb_update_box() call in the profile")
    else:
        print(f"SKIP thmb_update_box() budget: robot {robot}'s canned runs change no box (the payload-grasp run is "
              f"{DEFAULT_ROBOT}'s)")
    ic = prof.get("icount_check") or {}
    res.check("profile: trace instruction counts agree with SysTick under -icount (same image, every step)",
              bool(ic.get("ok")) and ic.get("spread", 99) <= 1.0,
              (f"ticks*40/2^7 - traced instructions in [{ic['offset_min']:.2f}, {ic['offset_max']:.2f}] over "
               f"{ic['steps']} steps") if ic.get("ok") else ic.get("why", "no cross-check in the profile"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--build", type=Path, required=True, help="the target build directory ($(BUILD)/target)")
    ap.add_argument("--cc", default=os.environ.get("TGT_CC_CMD", ""), help="target compiler command with flags")
    ap.add_argument("--robot", default=DEFAULT_ROBOT, help="the robot the image is built for: its budgets (default "
                    f"{DEFAULT_ROBOT})")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("image")
    sub.add_parser("size")
    t = sub.add_parser("test")
    for n in ("m4-run", "host-run", "m4-trig-run", "host-trig-run", "host-trig-stats", "host-general-run", "profile"):
        t.add_argument("--" + n, type=Path, required=(n != "host-trig-stats"))
    a = ap.parse_args(argv)
    res = Results()
    if a.cmd == "image":
        image_checks(a.build, res, fatal_can=False)
        bad = [n for n, ok, _ in res.items if not ok]
        if bad:
            print(f"target: {len(bad)} image check(s) failed")
            return 1
        return 0
    if a.cmd == "size":
        s = sizes(a.build, a.cc)
        st = stack_analysis(a.build)
        print_sizes(s, st)
        unreachable = budgets(a.robot)["stack"].get("unreachable", {})
        if unreachable:
            stx = stack_analysis(a.build, exclude=set(unreachable))
            print(f"  without the paths documented unreachable ({', '.join(unreachable)}): {stx['worst']} B: "
                  + " -> ".join(f"{f}({b_})" for f, b_ in stx["path"]))
        (a.build / "size-report.json").write_text(json.dumps({"sizes": s, "stack": st}, indent=1))
        return 0
    cmd_test(a, res)
    return res.summary()


if __name__ == "__main__":
    sys.exit(main())

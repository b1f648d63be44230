#!/usr/bin/env python3
"""Cortex-M4F instruction timing table for trace-weighted cycle estimates (used by tools/m4_profile.py).

Every executed instruction of a QEMU trace is weighted with the cycles below, at zero wait states. The table is
the ARM Cortex-M4 TRM's (r0p1, DDI 0439 / 100166, Table 3-1 "Cortex-M4 instruction cycle counts") and TI's
SWCU192 Tables 3-25 (integer) and 3-27 (FPU), cross-checked with GCC's pipeline model (gcc/config/arm/
cortex-m4.md, cortex-m4-fpu.md), LLVM's ARMScheduleM4.td and OTAWA's M4FCycleTiming.h; the collected table with
its sources is ../shared/reference/cortex-m4-cycles.md section 1 (docs/benchmarks.md repeats it).

    cycles(instr) = base + P * refills

P is the pipeline refill after a taken branch: "1 to 3 depending on the alignment and width of the target
instruction, and whether the processor manages to speculate the address early" (TRM). The estimate uses P = 2
and reports P = 1 and P = 3 as the range (ICEmu charges 2 for aligned/16-bit targets, 3 for unaligned 32-bit
ones; OTAWA's WCET model takes 3).

Choices where the sources differ or are data dependent:
- SDIV/UDIV: 2-12 cycles with early termination; 12 (worst case) is charged.
- LDR/STR single: 2; 1 when it directly follows a single LDR (address/data phases pipeline, TRM "neighboring
  load and store single instructions can pipeline"); nothing pipelines after a store. LDRD/STRD 3 (1+N).
- LDM/STM/PUSH/POP: 1+N, plus P when PC is loaded.
- VMOV between one core and one FPU register: 1 (measured by i-0; TI's table says 2); two core registers: 2.
- VLDR/VSTR.32: 2, .64: 3; VLDM/VSTM/VPUSH/VPOP: 1+N single registers (a D register counts 2).
- VADD/VSUB/VMUL/VNMUL/VABS/VNEG/VCMP/VCVT/VMOV/VMRS/VMSR: 1. VMLA/VMLS/VNMLA/VNMLS and VFMA/VFMS/VFNMA/VFNMS: 3.
  VDIV/VSQRT: 14.
- IT: 1 (it "may fold", i.e. issue with its neighbour: then 0). B/BL/BX/BLX and taken B<cond>/CBZ/CBNZ: 1+P,
  not taken: 1. TBB/TBH: 2+P. A data-processing instruction writing PC: 1+P.

What the estimate ignores (see docs/benchmarks.md): flash wait states and the prefetch buffer/ART accelerator;
unaligned 32-bit instructions ("groups of three or more unaligned wide instructions take one extra cycle",
"branches to unaligned wide instructions take one extra cycle"); FPU result-latency stalls (GCC models VADD/VMUL
with latency 2 and VMLA 4: a dependent FP instruction right after one waits); VDIV/VSQRT overlapping later
integer work (it can hide up to 13 cycles); condition-failed instructions inside IT blocks (charged as executed;
the real core spends 1 cycle); interrupts, bus contention, write-buffer effects. Calibrate against DWT->CYCCNT
on a board before trusting it to +-10 %.

    tools/m4_timing.py            prints the table
"""
from __future__ import annotations

import re
from dataclasses import dataclass

P_DEFAULT = 2

# Mnemonic -> (base cycles, FLOP class or "") for the FPU; integer classes handled in classify().
FP_TABLE = {
    "vadd": (1, "add"), "vsub": (1, "add"),
    "vmul": (1, "mul"), "vnmul": (1, "mul"),
    "vmla": (3, "mla"), "vmls": (3, "mla"), "vnmla": (3, "mla"), "vnmls": (3, "mla"),
    "vfma": (3, "fma"), "vfms": (3, "fma"), "vfnma": (3, "fma"), "vfnms": (3, "fma"),
    "vdiv": (14, "div"), "vsqrt": (14, "sqrt"),
    "vabs": (1, "abs"), "vneg": (1, "abs"),
    "vcmp": (1, "cmp"), "vcmpe": (1, "cmp"),
    "vcvt": (1, "cvt"), "vcvtr": (1, "cvt"), "vcvtb": (1, "cvt"), "vcvtt": (1, "cvt"),
    "vmrs": (1, ""), "vmsr": (1, ""),
    "vsel": (1, ""), "vmaxnm": (1, ""), "vminnm": (1, ""),
}
# FLOPs per FP class (an FMA or a chained multiply-accumulate counts 2; div and sqrt are counted apart).
FLOPS = {"add": 1, "mul": 1, "mla": 2, "fma": 2}

COND = ("eq", "ne", "cs", "hs", "cc", "lo", "mi", "pl", "vs", "vc", "hi", "ls", "ge", "lt", "gt", "le", "al")


@dataclass(frozen=True)
class Timing:
    """Cost of one static instruction. cycles = base (not taken) or base_taken + P * refill_taken (taken)."""
    mnemonic: str
    base: int            # cycles when sequential (not a taken branch); also the cost of a condition-failed branch
    base_taken: int      # cycles, without P, when control leaves it non-sequentially
    refill_taken: int    # number of P refills when taken (0 or 1)
    ls_single: bool      # single LDR/STR (pipelines after a single LDR: 1 cycle less)
    is_load: bool        # a single load (lets the next single LDR/STR pipeline)
    fp: str              # FP class ("add", "mul", "fma", "mla", "div", "sqrt", "abs", "cmp", "cvt", "") or ""
    flops: int           # FLOPs of one execution
    known: bool          # the mnemonic is in the table (else charged 1 cycle)


def _strip(mn: str) -> tuple[str, str]:
    """Split 'vmul.f32' -> ('vmul', 'f32'), 'ldr.w' -> ('ldr', 'w'), 'bne.n' -> ('bne', 'n')."""
    base, _, suffix = mn.partition(".")
    return base.lower(), suffix.lower()


def _reglist_count(ops: str) -> tuple[int, bool]:
    """Number of registers in a {r4, r5-r7, lr} list (a D register counts 2) and whether PC is in it."""
    m = re.search(r"\{([^}]*)\}", ops)
    if not m:
        return 1, False
    n = 0
    pc = False
    for item in m.group(1).split(","):
        item = item.strip()
        if not item:
            continue
        if "-" in item:
            a, b = item.split("-")
            a, b = a.strip(), b.strip()
            k = int(re.sub(r"\D", "", b)) - int(re.sub(r"\D", "", a)) + 1
            n += k * (2 if a.startswith("d") else 1)
        else:
            n += 2 if item.startswith("d") else 1
            pc = pc or item == "pc"
    return n, pc


def _cond_branch(base: str) -> bool:
    return len(base) == 3 and base[0] == "b" and base[1:] in COND and base[1:] != "al"


def classify(mnemonic: str, operands: str, size: int) -> Timing:
    """Timing of one instruction from its objdump mnemonic and operands (size in bytes: 2 or 4)."""
    base, suffix = _strip(mnemonic)
    if base.startswith("v") and base[-2:] in COND and len(base) > 3 and base not in FP_TABLE:
        # conditional FP instruction inside an IT block (vaddeq, vmovge, vldrne, ...); not an FP mnemonic that
        # happens to end in a condition's letters (vmls, vnmls: "ls")
        base = base[:-2]
    ops = operands.split("@")[0].strip().lower()
    first = ops.split(",")[0].strip() if ops else ""

    def t(b, bt=None, rt=0, ls=False, ld=False, fp="", known=True):
        return Timing(mnemonic, b, b if bt is None else bt, rt, ls, ld, fp, FLOPS.get(fp, 0), known)

    # ---- FPU -----------------------------------------------------------------------------------------
    if base in FP_TABLE:
        c, cls = FP_TABLE[base]
        return t(c, fp=cls)
    if base in ("vldr", "vstr"):
        c = 3 if first.startswith("d") else 2
        return t(c)
    if base in ("vldm", "vstm", "vldmia", "vstmia", "vldmdb", "vstmdb", "vpush", "vpop"):
        n, _ = _reglist_count(ops)
        return t(1 + n)
    if base == "vmov":
        regs = [r.strip() for r in ops.split(",")]
        core = [r for r in regs if re.fullmatch(r"r\d+|ip|lr|sp|fp|sl|sb", r)]
        if len(core) >= 2:
            return t(2)
        return t(1)
    # ---- branches --------------------------------------------------------------------------------------
    if base in ("b", "bl", "bx", "blx") or (base[:2] == "bx" and base[2:] in COND):
        return t(1, 1, 1)  # bxne etc. inside an IT block: 1 when not taken, 1+P when taken
    if _cond_branch(base):
        return t(1, 1, 1)
    if base in ("cbz", "cbnz"):
        return t(1, 1, 1)
    if base in ("tbb", "tbh"):
        return t(2, 2, 1)
    # ---- loads and stores ------------------------------------------------------------------------------
    lsm = re.fullmatch(r"(ldr|str)(b|h|sb|sh|d|ex|exb|exh|t|bt|ht|sbt|sht)?(" + "|".join(COND) + r")?", base)
    if lsm:
        kind, width = lsm.group(1), lsm.group(2) or ""
        if width == "d":
            return t(3)
        if kind == "ldr" and first == "pc":
            return t(2, 2, 1)
        return t(2, ls=True, ld=(kind == "ldr"))
    if re.fullmatch(r"((ldm|stm)(ia|ib|da|db|fd|ea)?|push|pop)(" + "|".join(COND) + r")?", base):
        n, pc = _reglist_count(ops)
        return t(1 + n, 1 + n, 1 if pc else 0)
    if base == "pld":
        return t(1)
    # ---- integer arithmetic ------------------------------------------------------------------------------
    cond_re = "(" + "|".join(COND) + ")?"
    if re.fullmatch(r"(s|u)div" + cond_re, base):
        return t(12)
    if base == "it" or re.fullmatch(r"it[te]{1,3}", base):
        return t(1)
    if base in ("dsb", "dmb", "isb"):
        return t(2)
    if base in ("nop", "bkpt", "svc", "wfi", "wfe", "sev", "cpsid", "cpsie", "mrs", "msr"):
        return t(1)
    alu = re.fullmatch(
        r"(mov|movs|mvn|mvns|movw|movt|add|adds|adc|adcs|sub|subs|sbc|sbcs|rsb|rsbs|and|ands|orr|orrs|orn|orns|"
        r"eor|eors|bic|bics|lsl|lsls|lsr|lsrs|asr|asrs|ror|rors|rrx|rrxs|cmp|cmn|tst|teq|neg|negs|addw|subw|adr|"
        r"mul|muls|mla|mls|smull|umull|smlal|umlal|smulbb|smlabb|smmul|smmla|sxtb|sxth|uxtb|uxth|sxtab|uxtab|"
        r"sxtah|uxtah|ubfx|sbfx|bfi|bfc|clz|rbit|rev|rev16|revsh|usat|ssat|qadd|qsub|sel|uadd8|usub8|ssub8|"
        r"sadd8|usada8|usad8|pkhbt|pkhtb)" + cond_re, base)
    if alu:
        if first == "pc":
            return t(1, 1, 1)
        return t(1)
    return t(1, known=False)


def table_rows():
    """(instruction group, cycles, note) rows for docs and the CLI."""
    return [
        ("MOV/ADD/SUB/logic/shift/CMP/TST, MUL/MLA/MLS, (S|U)MULL/(S|U)MLAL", "1", "to PC: 1+P"),
        ("SDIV/UDIV", "12", "2-12 data dependent; WCET value charged"),
        ("LDR/LDRB/LDRH/STR/STRB/STRH (single)", "2", "1 right after a single LDR (pipelined)"),
        ("LDRD/STRD", "3", ""),
        ("LDM/STM/PUSH/POP", "1+N", "+P when PC is loaded"),
        ("B, BL, BX, BLX", "1+P", ""),
        ("B<cond>, CBZ/CBNZ", "1 / 1+P", "not taken / taken (from the trace)"),
        ("TBB/TBH", "2+P", ""),
        ("IT", "1", "may fold to 0"),
        ("VADD/VSUB/VMUL/VNMUL/VABS/VNEG/VCMP/VCVT/VMOV/VMRS", "1", "result latency 2 not modelled"),
        ("VMOV 2 core regs <-> 2 S / 1 D", "2", ""),
        ("VMLA/VMLS/VNMLA/VNMLS, VFMA/VFMS/VFNMA/VFNMS", "3", ""),
        ("VDIV, VSQRT", "14", "overlap with integer work not modelled"),
        ("VLDR/VSTR .32 / .64", "2 / 3", ""),
        ("VLDM/VSTM/VPUSH/VPOP", "1+N", "N single registers (D = 2)"),
    ]


if __name__ == "__main__":
    print(f"Cortex-M4F timing table (P = pipeline refill, estimate uses P = {P_DEFAULT}, range 1..3)")
    for g, c, n in table_rows():
        print(f"  {g:<66} {c:>8}  {n}")

"""tools/m4_timing.py: the Cortex-M4F timing table resolves every FP mnemonic, including those whose name ends in a
condition code's letters (vmls, vnmls end in "ls"), and still strips the condition of an FP instruction inside an IT
block (vaddeq)."""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import m4_timing as T  # noqa: E402


def test_fp_multiply_accumulate_family_is_known():
    for m in ("vmla.f32", "vmls.f32", "vnmla.f32", "vnmls.f32", "vfma.f32", "vfms.f32", "vfnma.f32", "vfnms.f32"):
        t = T.classify(m, "s0, s1, s2", 4)
        assert t.known and t.base == 3 and t.flops == 2, (m, t)


def test_conditional_fp_instruction_inside_it_block():
    t = T.classify("vaddeq.f32", "s0, s1, s2", 4)
    assert t.known and t.base == 1 and t.fp == "add"
    assert T.classify("vmovge", "s0, s1", 4).known

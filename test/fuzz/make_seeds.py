#!/usr/bin/env python3
"""test/fuzz/make_seeds.py - writes the structured seed inputs of the fuzz harnesses into a directory.

    python3 test/fuzz/make_seeds.py fuzz_step OUTDIR
    python3 test/fuzz/make_seeds.py fuzz_rx OUTDIR

The seeds follow the input layouts documented at the top of test/fuzz/fuzz_step.c and test/fuzz/fuzz_rx.c.
They are the starting point of `make fuzz-corpus`, which fuzzes them for a short while and merges the result
(libFuzzer -merge=1, which keeps one input per new coverage feature) into test/fuzz/corpus/<harness>/.
Deterministic: the same files every run (fixed seed). Standard library only.
"""
from __future__ import annotations

import math
import pathlib
import random
import struct
import sys

DT = 1.0e-3                      # thmb_config_default() step [s]; only used to place raw values near nominal
AMP = (0.6, 0.4, 0.5)            # the harness's nominal trajectory (fuzz_step.c)
W = (3.1, 4.2, 2.3)


def f32(x: float) -> bytes:
    return struct.pack("<f", x)


def u32(x: int) -> bytes:
    return struct.pack("<I", x & 0xFFFFFFFF)


def step_header(n_over=0, substitution=False, mode=0, overrides=(), ints=0, cycle0=0) -> bytes:
    b = bytes([(n_over & 7) | (8 if substitution else 0) | ((mode & 3) << 4)])
    for field, kind, raw in overrides:
        b += bytes([field, kind]) + (f32(raw) if kind % 8 == 0 else b"")
    return b + bytes([ints]) + u32(cycle0)


def nominal(j: int, k: int) -> tuple[float, float, float]:
    t = k * DT
    s, c = math.sin(W[j] * t), math.cos(W[j] * t)
    return AMP[j] * s, AMP[j] * W[j] * c, -AMP[j] * W[j] * W[j] * s


def step_nominal(rng: random.Random, spread: int = 0, ctl_extra: int = 0, inv: int | None = None) -> bytes:
    ctl = ctl_extra | (16 if inv is not None else 0)
    b = bytes([ctl])
    if ctl & 3 == 3:
        b += bytes([rng.randrange(256)])
    b += bytes(128 + rng.randint(-spread, spread) for _ in range(6))
    if inv is not None:
        b += bytes([inv])
    return b


def step_raw_sensors(k: int, enc_off=(0.0, 0.0, 0.0), tach_off=(0.0, 0.0, 0.0), nan_at=None) -> bytes:
    b = bytes([8])
    for j in range(3):
        q, qd, _ = nominal(j, k)
        qe = q + enc_off[j]
        qt = qd + tach_off[j]
        if nan_at == (j, 0):
            qe = float("nan")
        if nan_at == (j, 1):
            qt = float("inf")
        b += f32(qe) + f32(qt)
    return b


def seeds_step() -> dict[str, bytes]:
    rng = random.Random(20240613)
    s: dict[str, bytes] = {}
    s["nominal"] = step_header() + b"".join(step_nominal(rng) for _ in range(300))
    s["nominal_noise"] = step_header() + b"".join(step_nominal(rng, 24) for _ in range(300))
    s["paper_l2"] = step_header(mode=1) + b"".join(step_nominal(rng, 16) for _ in range(200))
    s["fixed"] = step_header(mode=2) + b"".join(step_nominal(rng, 16) for _ in range(200))
    s["substitution"] = step_header(substitution=True) + b"".join(step_nominal(rng, 8) for _ in range(200))
    s["invalid_flags"] = step_header() + b"".join(
        step_nominal(rng, 8, inv=(1 << rng.randrange(6)) if k % 7 == 3 else None) for k in range(300))
    s["repeat_gap"] = step_header() + b"".join(
        step_nominal(rng, 8, ctl_extra=(2 if k % 11 == 5 else 3 if k % 13 == 7 else 0)) for k in range(300))
    s["cycle_wrap"] = step_header(cycle0=0xFFFFFFF0) + b"".join(step_nominal(rng, 8) for _ in range(64))
    s["enc_bias"] = step_header() + b"".join(
        step_raw_sensors(k, enc_off=(0.05 if k >= 150 else 0.0, 0.0, 0.0)) for k in range(300))
    s["tach_bias"] = step_header() + b"".join(
        step_raw_sensors(k, tach_off=(0.0, 0.5 if k >= 150 else 0.0, 0.0)) for k in range(300))
    s["nonfinite"] = step_header() + b"".join(
        step_raw_sensors(k, nan_at=((k // 7) % 3, k % 2) if k % 5 == 0 else None) for k in range(200))
    des = bytes([4])
    for j in range(3):
        des += f32(float("nan") if j == 1 else 0.1) + f32(0.0) + f32(0.0)
    s["desired_nan"] = step_header() + b"".join(
        (des + bytes([128] * 6)) if k % 9 == 4 else step_nominal(rng) for k in range(120))
    s["cost_reset_bound"] = step_header(ints=0x20) + b"".join(
        step_nominal(rng, 8, ctl_extra=(32 if k % 3 == 0 else 0) | (64 if k == 50 else 0) |
                     (128 if k % 10 == 0 else 0)) + (u32(rng.choice([0, 999, 1001, 0xFFFFFFFF]))
                                                     if k % 3 == 0 else b"")
        for k in range(120))
    # configuration overrides: one of each kind on a spread of fields, then a short run
    for kind in range(8):
        fields = [0, 1, 4, 7, 10, 19, 28, 31, 34, 37, 40, 43, 46, 49]
        ov = [(fields[(kind + i) % len(fields)], kind + 8 * (i + 1), 1.5 if kind == 0 else 0.0) for i in range(3)]
        s[f"config_kind{kind}"] = step_header(n_over=3, overrides=ov) + b"".join(
            step_nominal(rng, 8) for _ in range(40))
    s["persist_window"] = step_header(ints=0x01 | 0x08) + b"".join(step_nominal(rng, 16) for _ in range(300))
    s["bad_persist"] = step_header(ints=0x03)
    s["bad_window"] = step_header(ints=0x0C)
    s["bad_mode"] = step_header(mode=3, ints=0xC0)
    s["empty"] = b""
    return s


def main() -> int:
    if len(sys.argv) != 3 or sys.argv[1] not in ("fuzz_step", "fuzz_rx"):
        print(__doc__, file=sys.stderr)
        return 2
    out = pathlib.Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    if sys.argv[1] == "fuzz_step":
        seeds = seeds_step()
    else:
        sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
        from rx_seeds import seeds_rx  # written against the CAN API (test/fuzz/rx_seeds.py)
        seeds = seeds_rx()
    for name, data in seeds.items():
        (out / f"seed_{name}").write_bytes(data)
    print(f"make_seeds {sys.argv[1]}: {len(seeds)} seeds in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

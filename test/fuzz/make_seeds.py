#!/usr/bin/env python3
"""test/fuzz/make_seeds.py - writes the structured seed inputs of the fuzz harnesses into a directory.

    python3 test/fuzz/make_seeds.py HARNESS OUTDIR
        HARNESS: fuzz_step | fuzz_config | fuzz_rx | fuzz_daemon | fuzz_config_file

The seeds follow the input layouts documented at the top of test/fuzz/fuzz_*.c (and test/fuzz/fuzz_monitor.h for
the step records). They are the starting point of `make fuzz-corpus`, which fuzzes them for a short while and
merges the result (libFuzzer -merge=1, which keeps one input per new coverage feature) into
test/fuzz/corpus/<harness>/. Deterministic: the same files every run (fixed seeds). fuzz_step and fuzz_config
need only the standard library; fuzz_rx, fuzz_daemon and fuzz_config_file the project venv (cantools,
thmb_host).
"""
from __future__ import annotations

import math
import pathlib
import random
import struct
import sys

HERE = pathlib.Path(__file__).resolve().parent
DT = 1.0e-3                      # thmb_config_default() step [s]; only used to place raw values near nominal
AMP = (0.6, 0.4, 0.5)            # the harnesses' nominal trajectory (fuzz_monitor.h)
W = (3.1, 4.2, 2.3)
NCFG = 13                        # fuzz_monitor.h: FZ_NCFG configurations x FZ_NWARM warm states
NWARM = 5


def f32(x: float) -> bytes:
    return struct.pack("<f", x)


def u32(x: int) -> bytes:
    return struct.pack("<I", x & 0xFFFFFFFF)


def nominal(j: int, k: int) -> tuple[float, float, float]:
    t = k * DT
    s, c = math.sin(W[j] * t), math.cos(W[j] * t)
    return AMP[j] * s, AMP[j] * W[j] * c, -AMP[j] * W[j] * W[j] * s


# ---------------------------------------------------------------------------------------- step records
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


def desired_nan() -> bytes:
    des = bytes([4])
    for j in range(3):
        des += f32(float("nan") if j == 1 else 0.1) + f32(0.0) + f32(0.0)
    return des + bytes([128] * 6)


def cost_reset_bound(rng: random.Random, n: int) -> bytes:
    return b"".join(
        step_nominal(rng, 8, ctl_extra=(32 if k % 3 == 0 else 0) | (64 if k == n // 2 else 0) |
                     (128 if k % 10 == 0 else 0)) + (u32(rng.choice([0, 999, 1001, 0xFFFFFFFF]))
                                                     if k % 3 == 0 else b"")
        for k in range(n))


# ---------------------------------------------------------------------------------------- fuzz_step
def entry(cfg: int, warm: int = 0) -> int:
    """fuzz_monitor.h table entry index."""
    return cfg + NCFG * warm


def step_sel(sel: int, opt: int = 0, cycle: int | None = None, changes: int | None = None) -> bytes:
    """fuzz_step.c: the table entry, then how the cycle counter starts; `changes`: the box-change byte (opt bits
    2-3 set: bit 0 two changes, the first before step byte // 2, the second 8 steps later)."""
    if changes is not None:
        opt |= 0x0C
    return (bytes([sel, opt]) + (u32(cycle) if opt & 3 == 2 else b"") +
            (bytes([changes]) if changes is not None else b""))


def box_record(hold: int, base: int = 0, mods=(), payload_only: bool = False) -> bytes:
    """fuzz_monitor.h box record: hold_steps, the spec it starts from (thmb_update_payload() when payload_only),
    then (field, kind, raw) modifications."""
    b = bytes([hold, (len(mods) & 3) | ((base & 3) << 2) | (16 if payload_only else 0)])
    for field, kind, raw in mods:
        b += bytes([field, kind]) + (f32(raw) if kind % 8 == 0 else b"")
    return b


def seeds_step() -> dict[str, bytes]:
    rng = random.Random(20240614)
    s: dict[str, bytes] = {}
    names = ("paper", "paper_nosub", "underdamped", "underdamped_nosub", "fixed", "fixed_nosub", "l2", "l2_nosub",
             "underdamped_l2", "persist_window10", "persist32_window10000", "dt2ms_dp0", "payload_box")
    warms = ("fresh", "mid_window", "window_end", "enc_isolated", "tach_isolated")
    for c, cname in enumerate(names):
        for w, wname in enumerate(warms):
            s[f"{cname}_{wname}"] = step_sel(entry(c, w)) + b"".join(
                step_nominal(rng, 12) for _ in range(60 if w == 0 else 40))
    # raw sensors follow the trajectory from step 0: fresh monitors
    s["enc_bias"] = step_sel(entry(0)) + b"".join(
        step_raw_sensors(k, enc_off=(0.05 if k >= 40 else 0.0, 0.0, 0.0)) for k in range(80))
    s["tach_bias"] = step_sel(entry(2)) + b"".join(
        step_raw_sensors(k, tach_off=(0.0, 0.5 if k >= 40 else 0.0, 0.0)) for k in range(80))
    s["nonfinite"] = step_sel(entry(1)) + b"".join(
        step_raw_sensors(k, nan_at=((k // 7) % 3, k % 2) if k % 5 == 0 else None) for k in range(80))
    s["invalid_flags"] = step_sel(entry(0, 1)) + b"".join(
        step_nominal(rng, 8, inv=(1 << rng.randrange(6)) if k % 7 == 3 else None) for k in range(80))
    s["repeat_gap"] = step_sel(entry(4, 2)) + b"".join(
        step_nominal(rng, 8, ctl_extra=(2 if k % 11 == 5 else 3 if k % 13 == 7 else 0)) for k in range(80))
    s["cycle_wrap"] = step_sel(entry(0, 1), opt=3 | (8 << 4)) + b"".join(step_nominal(rng, 8) for _ in range(40))
    s["cycle_given"] = step_sel(entry(6), opt=2, cycle=123456) + b"".join(step_nominal(rng, 8) for _ in range(40))
    s["desired_nan"] = step_sel(entry(0, 1)) + b"".join(
        desired_nan() if k % 9 == 4 else step_nominal(rng) for k in range(60))
    s["cost_reset_bound"] = step_sel(entry(9, 3)) + cost_reset_bound(rng, 60)
    s["budget_1"] = step_sel(entry(10, 1)) + cost_reset_bound(rng, 30)
    # box changes (thmb_update_box) before step 10 (and 18): grasp and release on the payload box, a zero box, a
    # widened one, NaN / negative / out-of-range fields, payload min > max, a refused (too wide) union
    def steps(n: int) -> bytes:
        return b"".join(step_nominal(rng, 12) for _ in range(n))
    pb = NCFG - 1                                                      # the payload-box configuration
    s["box_grasp_release"] = step_sel(entry(pb, 1), changes=21) + steps(10) + box_record(2, base=2) + steps(8) + \
        box_record(2, mods=[(18, 3, 0.0), (19, 3, 0.0)]) + steps(30)
    s["box_grasp_nohold"] = step_sel(entry(pb), changes=20) + steps(10) + box_record(0, base=2) + steps(30)
    s["box_zero"] = step_sel(entry(0, 2), changes=20) + steps(10) + box_record(5, base=1) + steps(30)
    s["box_widen"] = step_sel(entry(6, 1), changes=21) + steps(10) + box_record(40, base=3) + steps(8) + \
        box_record(3) + steps(40)
    s["box_nan"] = step_sel(entry(pb, 2), changes=21) + steps(10) + box_record(2, mods=[(3, 5, 0.0)]) + steps(8) + \
        box_record(2, mods=[(12, 4, 0.0)]) + steps(20)
    s["box_range"] = step_sel(entry(0, 1), changes=21) + steps(10) + box_record(2, mods=[(19, 0, 2.0e3)]) + \
        steps(8) + box_record(2, mods=[(18, 0, 3.0), (19, 0, 1.0)]) + steps(20)
    s["box_too_wide"] = step_sel(entry(0, 1), changes=20) + steps(10) + \
        box_record(2, mods=[(9 + p, 0, 9.0) for p in range(3)]) + steps(20)
    s["box_isolated"] = step_sel(entry(pb, 3), changes=21) + steps(10) + box_record(4, base=2) + steps(8) + \
        box_record(4, base=1) + steps(20)
    s["box_update_payload"] = step_sel(entry(0, 1), changes=21) + steps(10) + \
        box_record(3, base=2, payload_only=True) + steps(8) + box_record(0, base=1, payload_only=True) + steps(20)
    s["empty"] = b""
    return s


# ---------------------------------------------------------------------------------------- fuzz_config
def config_header(n_over=0, substitution=False, mode=0, overrides=(), ints=0, cycle0=0) -> bytes:
    """fuzz_config.c: configuration overrides, then the cycle before the first step."""
    b = bytes([(n_over & 7) | (8 if substitution else 0) | ((mode & 3) << 4)])
    for field, kind, raw in overrides:
        b += bytes([field, kind]) + (f32(raw) if kind % 8 == 0 else b"")
    return b + bytes([ints]) + u32(cycle0)


def seeds_config() -> dict[str, bytes]:
    rng = random.Random(20240613)
    h = config_header
    s: dict[str, bytes] = {}
    s["nominal"] = h() + b"".join(step_nominal(rng) for _ in range(100))
    s["paper_l2"] = h(mode=1) + b"".join(step_nominal(rng, 16) for _ in range(60))
    s["fixed"] = h(mode=2) + b"".join(step_nominal(rng, 16) for _ in range(60))
    s["substitution"] = h(substitution=True) + b"".join(step_nominal(rng, 8) for _ in range(60))
    s["enc_bias"] = h() + b"".join(
        step_raw_sensors(k, enc_off=(0.05 if k >= 40 else 0.0, 0.0, 0.0)) for k in range(80))
    s["cycle_wrap"] = h(cycle0=0xFFFFFFF0) + b"".join(step_nominal(rng, 8) for _ in range(40))
    s["desired_nan"] = h() + b"".join(desired_nan() if k % 9 == 4 else step_nominal(rng) for k in range(40))
    s["cost_reset_bound"] = h(ints=0x20) + cost_reset_bound(rng, 40)
    # configuration overrides: one of each kind on a spread of the floats (tau_margin_acc/_vel2: 52..57)
    fields = [0, 1, 4, 7, 10, 19, 28, 31, 34, 37, 40, 43, 46, 49, 52, 55]
    for kind in range(8):
        ov = [(fields[(kind + i) % len(fields)], kind + 8 * (i + 1), 1.5 if kind == 0 else 0.0) for i in range(3)]
        s[f"config_kind{kind}"] = h(n_over=3, overrides=ov) + b"".join(step_nominal(rng, 8) for _ in range(20))
    # the uncertainty fields (dp_rel 58-66, payload_min/max_kg 67-68, payload_point 69-71, payload_com 72-74):
    # kind 7 + 8k sets k/16, kind 0 a raw value
    s["payload_box"] = h(n_over=4, overrides=[(58, 7 + 8 * 3, 0.0), (68, 7 + 8 * 24, 0.0), (72, 7 + 8 * 1, 0.0),
                                              (61, 7 + 8 * 3, 0.0)]) + b"".join(step_nominal(rng, 8) for _ in range(30))
    s["payload_bad"] = h(n_over=3, overrides=[(67, 0, 3.0), (68, 0, 1.0), (70, 0, 20.0)])
    s["dp_rel_wide"] = h(n_over=2, overrides=[(58, 0, 5.0), (62, 0, 5.0)])
    s["persist_window"] = h(ints=0x01 | 0x08) + b"".join(step_nominal(rng, 16) for _ in range(60))
    s["bad_persist"] = h(ints=0x03)
    s["bad_window"] = h(ints=0x0C)
    s["bad_mode"] = h(mode=3, ints=0xC0)
    s["empty"] = b""
    return s


# ---------------------------------------------------------------------------------------- fuzz_rx
def seeds_rx() -> dict[str, bytes]:
    sys.path.insert(0, str(HERE))
    from rx_seeds import seeds_rx as rx  # written against the CAN API (test/fuzz/rx_seeds.py)
    return rx()


# ---------------------------------------------------------------------------------------- fuzz_daemon
def seeds_daemon() -> dict[str, bytes]:
    """fuzz_daemon.c: header (node, monitor, telemetry period), then records; frames from thmb_host.frames."""
    from thmb_host.frames import FrameSet

    rng = random.Random(20240615)

    def frame(can_id: int, data: bytes) -> bytes:
        return bytes([0]) + struct.pack("<HB", can_id, len(data)) + bytes(data)

    def cycles(fs: FrameSet, k0: int, n: int, enc_off=0.0, tach_off=0.0, onset=None, fj=0, skip=None,
               invalid=None, counter0=0) -> bytes:
        out = b""
        for i in range(n):
            k = k0 + i
            q, qd, qdd = zip(*(nominal(j, k) for j in range(3)))
            qe, qt = list(q), list(qd)
            if onset is not None and i >= onset:
                qe[fj] += enc_off
                qt[fj] += tach_off
            ev = [True] * 3
            if invalid and i % invalid[0] == 0:
                ev[invalid[1]] = False
            c = (counter0 + i) % 15
            frames = [(fs.id["Sync"], fs.sync(k, c)),
                      (fs.id["Desired"], fs.desired(k, c, q, qd, qdd, strict=False)),
                      (fs.id["Encoder"], fs.encoder(k, c, qe, ev, strict=False)),
                      (fs.id["Tacho"], fs.tacho(k, c, qt, strict=False))]
            for m, (cid, data) in enumerate(frames):
                if skip and i % skip[0] == 0 and m == skip[1]:
                    continue
                out += frame(cid, data)
            if skip and i % skip[0] == 0:
                out += bytes([2])                                      # the wait bound passes
        return out

    def hdr(node: int = 1, mon: int = 0, tel: int = 0) -> bytes:
        return bytes([(node - 1) % 127, mon, tel])

    s: dict[str, bytes] = {}
    f1 = FrameSet(1)
    s["clean"] = hdr() + cycles(f1, 0, 30)
    s["clean_warm"] = hdr(mon=entry(0, 1)) + cycles(f1, 150, 30)
    s["enc_fault"] = hdr() + cycles(f1, 0, 30, enc_off=0.02, onset=10)
    s["tach_fault"] = hdr(mon=entry(2)) + cycles(f1, 0, 30, tach_off=0.5, onset=10, fj=1)
    s["fixed_small_fault"] = hdr(mon=entry(4)) + cycles(f1, 0, 30, enc_off=5e-4, onset=5, fj=2)
    s["isolated_start"] = hdr(mon=entry(0, 3)) + cycles(f1, 400, 20)
    s["telemetry_every_3"] = hdr(tel=2) + cycles(f1, 0, 20)
    s["telemetry_never"] = hdr(tel=3) + cycles(f1, 0, 10)
    s["missing_expire"] = hdr() + cycles(f1, 0, 30, skip=(3, 1)) + cycles(f1, 30, 10, skip=(2, 3), counter0=30)
    s["invalid_flags"] = hdr() + cycles(f1, 0, 20, invalid=(4, 1))
    s["node_42"] = hdr(node=42, mon=entry(6)) + cycles(FrameSet(42), 0, 20)
    junk = hdr()
    for k in range(20):
        junk += cycles(f1, k, 1, counter0=k)
        junk += frame(0x123, bytes(rng.randrange(256) for _ in range(8)))
        junk += frame(f1.id["Encoder"], bytes(20))                         # CRC error
        junk += frame(f1.id["Tacho"], bytes(7))                            # length
        junk += bytes([1]) + struct.pack("<IB", 0x80000000 | rng.randrange(1 << 20), 3) + bytes(3)
        junk += bytes([3]) + u32(rng.choice([0, 500, 2000, 0xFFFFFFFF]))   # step cost
        junk += bytes([4, rng.choice([0, 5, 127, 200])])                   # heartbeat
    s["bad_traffic"] = junk
    s["restart"] = hdr() + cycles(f1, 0, 15) + cycles(f1, 0, 10, counter0=15)
    s["empty"] = hdr()
    return s


# ---------------------------------------------------------------------------------------- fuzz_config_file
SYNTAX = "\n".join([
    "# every form the reader knows",
    "title = 'x'",
    'ml = """a',
    '"b" c"""',
    "lit = '''a\\b'''",
    "when = 1979-05-27T07:32:00Z",
    "nested = [[1, 2], [3, [4]], {a = {b = [5]}}]",
    "[[faults]]",
    "joint = 0x1",
    "[monitor]",
    'mode = "paper-l2"',
    "dt_s = 1e-3",
    "kp = [400, 4_00.0, +400.0]",
    "dp = 0.003          # every element",
    "persist_k = 0b1",
    "persist_n = 0o3",
    "window_steps = 200",
    "budget_cycles = 0",
    "substitution = false",
    '"kd" = [40.0, 40.0, 40.0]',
    ""])


def seeds_config_file() -> dict[str, bytes]:
    """fuzz_config_file.c: the shipped scenario files, the [monitor] tables the host writes for them (every
    mode), and a few files that use the rest of the syntax."""
    from thmb_host.can_transport import config_toml
    from thmb_host.runner import monitor_config
    from thmb_host.scenario import load_scenario

    s: dict[str, bytes] = {}
    for f in sorted((HERE.parents[1] / "host" / "scenarios").glob("*.toml")):
        s[f"scenario_{f.stem}"] = f.read_bytes()
        sc = load_scenario(f)
        for mode in ("box", "paper-l2", "fixed"):
            s[f"written_{f.stem}_{mode}"] = config_toml(monitor_config(sc.with_mode(mode))).encode()
    s["syntax"] = SYNTAX.encode()
    s["bare_special"] = b"dt_s = inf\nkp = [nan, -inf, 1]\nmode = 2\r\n"
    s["errors"] = b'[monitor]\nkq = 1\nkp = [1, 2]\nmode = "l3"\n'
    s["uncertainty"] = (b"[monitor]\ndp = 0\ndp_rel = 0.2\npayload_min_kg = 0.5\npayload_max_kg = 2.5\n"
                        b"payload_point = [-0.0203, 0.4331, 0.0]\npayload_com = [0.02, 0.02, 0.01]\n")
    s["uncertainty_refused"] = (b"[monitor]\ndp_rel = [3, 3, 3, 3, 3, 3, 3, 3, 3]\npayload_max_kg = 2e3\n"
                                b"payload_min_kg = 1\npayload_com = [-1, 0, 0]\n")
    s["box_too_wide"] = b"[monitor]\ndp = 0\ndp_rel = 5.0\npayload_max_kg = 50\n"
    s["empty"] = b""
    return s


SEEDS = {"fuzz_step": seeds_step, "fuzz_config": seeds_config, "fuzz_rx": seeds_rx, "fuzz_daemon": seeds_daemon,
         "fuzz_config_file": seeds_config_file}


def main() -> int:
    if len(sys.argv) != 3 or sys.argv[1] not in SEEDS:
        print(__doc__, file=sys.stderr)
        return 2
    out = pathlib.Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    seeds = SEEDS[sys.argv[1]]()
    for name, data in seeds.items():
        (out / f"seed_{name}").write_bytes(data)
    print(f"make_seeds {sys.argv[1]}: {len(seeds)} seeds in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

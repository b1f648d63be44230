#!/usr/bin/env python3
"""Export canned monitor inputs for the Cortex-M4 profiling image (and its host reference run).

The host harness runs the paper's scenarios through `thmb_host`'s runner with `record_inputs=True`; every
`MonitorInput` the monitor saw (cycle, desired q/qd/qdd, encoder, tachometer, validity flags) is written, with
the exact monitor configuration of the run, into a generated C file (`thmb_canned.c`, build directory) that
firmware/port/cortex-m4/profile_app.c links against. Floats are written as C99 hexadecimal literals, so the
target and the host reference see bit-identical inputs and configurations.

    tools/export_canned.py --out build/target/gen/thmb_canned.c            # the default runs (below)
    tools/export_canned.py --out F --run paper-encoder-fault:box --run paper-fault-free:paper-l2
    tools/export_canned.py --out F --window 1250:1650   # keep cycles [1250, 1650) of each run (the monitor then
                                                        # starts fresh at cycle 1250 on the target)

A run is SCENARIO[:MODE][@START:END] (SCENARIO = a file stem in host/scenarios/ or a path to a .toml; MODE = box,
paper-l2 or fixed; default: the scenario's own mode; @START:END keeps that run's cycles [START, END) only). A
scenario's [[payload_change]] tables become thmb_update_box() calls of the run (a change before the kept cycles is
folded into the run's configuration). With `--analytic` the inputs come instead from an analytic
sine trajectory with ideal quantized sensors and a stuck joint-1 encoder from t = 1.3 s (no plant simulation;
for a target build without the harness); the source string written into the image says which.

Needs the host library (THMB_LIB or build/host/libthmb.so) for the configuration defaults.
"""
from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "host"))

from thmb_host import firmware  # noqa: E402
from thmb_host._clib import NJ, Config, Input  # noqa: E402

# payload-grasp: +-20 % box, a 2.5 kg part grasped at cycle 1300 and released at 1400 (thmb_update_box() calls); only
# cycles 1250-1450 of it, so the image still fits the STM32G474's 512 KiB of flash
DEFAULT_RUNS = ["paper-encoder-fault:box", "paper-encoder-fault:paper-l2", "paper-fault-free:box",
                "payload-grasp:box@1250:1450"]


@dataclass
class BoxEvent:
    """A thmb_update_box() call before the step of `cycle` (the scenario's [[payload_change]])."""

    cycle: int
    hold: int
    dp: list
    dp_rel: list
    m_lo: float
    m_hi: float


@dataclass
class CannedRun:
    name: str
    cfg: Config
    inputs: list = field(default_factory=list)  # objects with the MonitorInput attributes
    boxes: list = field(default_factory=list)   # BoxEvent, in cycle order


@dataclass
class Sample:
    cycle: int
    q_des: list
    qd_des: list
    qdd_des: list
    q_enc: list
    qd_tach: list
    enc_valid: list
    tach_valid: list


# ---- sources ---------------------------------------------------------------------------------------------

class NoScenario(LookupError):
    """The scenario file does not exist (yet)."""


def _scenario_path(name: str) -> Path:
    p = Path(name)
    if p.suffix == ".toml" and p.exists():
        return p
    q = REPO / "host" / "scenarios" / f"{name}.toml"
    if not q.exists():
        raise NoScenario(f"no scenario {name!r} (looked for {q})")
    return q


def from_runner(spec: str) -> CannedRun:
    """Runs SCENARIO[:MODE] through the harness (thmb_host.runner.run_scenario, record_inputs=True) and takes the
    monitor configuration it ran with (runner.monitor_config)."""
    from thmb_host import runner  # the testbed's closed loop (Pinocchio plant, controller, sensors, faults)
    from thmb_host.scenario import load_scenario

    spec, _, win = spec.partition("@")
    scen, _, mode = spec.partition(":")
    path = _scenario_path(scen)
    s = load_scenario(path)
    if mode:
        s = s.with_mode(mode)
    res = runner.run_scenario(s, record_inputs=True, plots=False)
    if not res.inputs:
        raise SystemExit(f"export_canned: the runner recorded no inputs for {spec}")
    cfg = firmware.config_from_dict(runner.monitor_config(s))
    boxes = [BoxEvent(int(round(c["at_s"] / s.dt_s)), int(c["hold_steps"]), list(cfg.dp), list(cfg.dp_rel),
                      float(c["monitor_kg"][0]), float(c["monitor_kg"][1])) for c in s.payload_changes]
    run = CannedRun(f"{path.stem}/{mode or s.mode}", cfg, list(res.inputs), boxes)
    if win:
        lo, _, hi = win.partition(":")
        cut(run, int(lo), int(hi))
    return run


def cut(run: CannedRun, lo: int, hi: int) -> None:
    """Keeps the inputs with lo <= cycle < hi; box changes before lo go into the configuration, later ones stay."""
    run.inputs = [x for x in run.inputs if lo <= int(x.cycle) < hi]
    for b in [b for b in run.boxes if b.cycle < lo]:
        run.cfg.payload_min_kg, run.cfg.payload_max_kg = b.m_lo, b.m_hi
    run.boxes = [b for b in run.boxes if lo <= b.cycle < hi]
    run.name += f"@{lo}-{hi}"


def analytic(spec: str, steps: int = 2000) -> CannedRun:
    """Sine trajectory per joint, exact tracking, quantized encoder, ideal tachometer; encoder 1 stuck at 1.3 s
    in '*fault*' runs. A stand-in for the harness when its runner is not available."""
    scen, _, mode = spec.partition(":")
    cfg = firmware.default_config()
    if mode:
        cfg.mode = firmware.MODES[mode]
    dt = float(cfg.dt_s)
    amp = [0.8, 0.6, 0.7]
    freq = [0.5, 0.4, 0.6]
    stuck = None
    out = []
    for k in range(steps):
        t = k * dt
        qd, vd, ad = [], [], []
        for j in range(NJ):
            w = 2.0 * math.pi * freq[j]
            qd.append(amp[j] * math.sin(w * t))
            vd.append(amp[j] * w * math.cos(w * t))
            ad.append(-amp[j] * w * w * math.sin(w * t))
        enc = [round(qd[j] / cfg.enc_res_rad[j]) * cfg.enc_res_rad[j] for j in range(NJ)]
        if "fault" in scen and "free" not in scen and t >= 1.3:
            if stuck is None:
                stuck = enc[0]
            enc[0] = stuck
        out.append(Sample(k, qd, vd, ad, enc, list(vd), [True] * NJ, [True] * NJ))
    return CannedRun(f"{scen}/{mode or 'default'}-analytic", cfg, out)


# ---- C output --------------------------------------------------------------------------------------------

def cfloat(x: float) -> str:
    """A C99 float literal that reads back the float32 value of x exactly."""
    import numpy as np

    v = float(np.float32(x))
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    return v.hex() + "f"


def cvalue(v) -> str:
    import ctypes as C

    if isinstance(v, C.Array):
        return "{" + ", ".join(cvalue(x) for x in v) + "}"
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return cfloat(v)
    return f"{int(v)}U"


def config_init(cfg: Config) -> str:
    parts = []
    for name, ty in Config._fields_:
        v = getattr(cfg, name)
        if name == "budget_cycles":
            v = 0
        if name == "substitution":
            v = bool(v)
        parts.append(f".{name} = {cvalue(v)}")
    return "{" + ", ".join(parts) + "}"


def box_init(b: BoxEvent) -> str:
    arr = lambda v: "{" + ", ".join(cfloat(float(x)) for x in v) + "}"  # noqa: E731
    return (f"{{{int(b.cycle)}U, {int(b.hold)}U, {{{arr(b.dp)}, {arr(b.dp_rel)}, {cfloat(b.m_lo)}, "
            f"{cfloat(b.m_hi)}}}}}")


def input_init(s) -> str:
    def arr(vals, kind):
        if kind == "b":
            return "{" + ", ".join("true" if bool(x) else "false" for x in vals) + "}"
        return "{" + ", ".join(cfloat(float(x)) for x in vals) + "}"

    names = [f[0] for f in Input._fields_]
    parts = []
    for n in names:
        v = getattr(s, n)
        if n == "cycle":
            parts.append(f".cycle = {int(v) & 0xFFFFFFFF}U")
        else:
            parts.append(f".{n} = {arr(list(v), 'b' if n.endswith('valid') else 'f')}")
    return "{" + ", ".join(parts) + "}"


def write_c(runs: list[CannedRun], out: Path, source: str) -> None:
    lines = [
        "/* Generated by tools/export_canned.py - do not edit. Canned monitor inputs for profile_app.c. */",
        "#include <math.h>",
        "#include <stdbool.h>",
        "#include <stdint.h>",
        '#include "profile_app.h"',
        "",
        f'const char thmb_canned_source[] = "{source}";',
        "",
        "const thmb_input_t thmb_canned_inputs[] = {",
    ]
    first = 0
    table = []
    for r in runs:
        lines.append(f"    /* {r.name}: {len(r.inputs)} steps */")
        for s in r.inputs:
            lines.append("    " + input_init(s) + ",")
        table.append((r, first, len(r.inputs)))
        first += len(r.inputs)
    lines += ["};", f"const uint32_t thmb_canned_ninputs = {first}U;", "",
              "const thmb_canned_run_t thmb_canned_runs[] = {"]
    for r, f0, n in table:
        if len(r.boxes) > 2:
            raise SystemExit(f"export_canned: {r.name}: at most 2 box changes per run (thmb_canned_run_t)")
        bx = [box_init(b) for b in r.boxes] + ["{0U, 0U, {{0}, {0}, 0.0f, 0.0f}}"] * (2 - len(r.boxes))
        lines.append(f'    {{"{r.name}", {config_init(r.cfg)}, {f0}U, {n}U, {len(r.boxes)}U, {{{", ".join(bx)}}}}},')
    lines += ["};", f"const uint32_t thmb_canned_nruns = {len(runs)}U;", ""]
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".tmp")
    tmp.write_text("\n".join(lines))
    tmp.replace(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, type=Path, help="generated C file")
    ap.add_argument("--run", action="append", help="SCENARIO[:MODE], repeatable (default: %s)" % DEFAULT_RUNS)
    ap.add_argument("--window", help="START:END, keep only inputs with START <= cycle < END")
    ap.add_argument("--analytic", action="store_true", help="analytic sine inputs instead of the harness")
    a = ap.parse_args(argv)
    specs = a.run or DEFAULT_RUNS
    runs = []
    how = "harness runner"
    for spec in specs:
        if a.analytic:
            runs.append(analytic(spec))
            how = "analytic sine (not the harness)"
            continue
        try:
            runs.append(from_runner(spec))
        except NoScenario as e:
            raise SystemExit(f"export_canned: {e}") from None
    if a.window:
        lo, _, hi = a.window.partition(":")
        for r in runs:
            cut(r, int(lo), int(hi))
    source = f"{how}: " + ",".join(r.name for r in runs)
    write_c(runs, a.out, source)
    print(f"export_canned: {sum(len(r.inputs) for r in runs)} inputs in {len(runs)} runs -> {a.out} ({how})")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Speed of the closed loop (``make bench-sim``, ``thmb-harness bench``): simulated cycles per wall second, one core."""
from __future__ import annotations

import os
import platform
import time

import numpy as np

from . import plant as pl
from .runner import simulate
from .scenario import parse_scenario
from .transport import INPUT_DTYPE, OUTPUT_DTYPE


def _plant_only(backend: str, n: int) -> float:
    s = parse_scenario({"duration_s": n / 1000.0, "plant": {"param_error": "random"}})
    from .runner import prepare

    st = prepare(s)
    P, E = pl.models(st.delta)
    S = pl.Simulator(P, E, dt=s.dt_s, kp=s.kp, kd=s.kd, enc_res=st.enc_res, backend=backend)
    in_raw = np.zeros(n + 1, dtype=INPUT_DTYPE)
    out_raw = np.zeros(n, dtype=OUTPUT_DTYPE)
    S.attach(n, np.concatenate([st.des[0, :3], st.des[0, 3:6]]), st.des,
             np.zeros((n + 1, 3)), in_raw)
    S.bind_output(out_raw)
    step = S.step
    t0 = time.perf_counter()
    S.sense(0)
    for k in range(n):
        step(k, False)
    return n / (time.perf_counter() - t0)


def _closed_loop(backend: str, n: int, modes) -> float:
    s = parse_scenario({"duration_s": n / 1000.0, "plant": {"backend": backend}})
    sim = simulate(s, modes=list(modes))
    return sim.n / sim.wall_s


def bench_lines(cycles: int = 20000, repeat: int = 3) -> list[str]:
    out = [f"bench-sim: {platform.processor() or platform.machine()}, {os.cpu_count()} cores (one used), "
           f"python {platform.python_version()}; 1 cycle = 1 ms simulated; best of {repeat}"]
    have_cpp = pl.simlib() is not None
    cases = []
    if have_cpp:
        cases += [("plant+controller+sensors, C++ plant", lambda n: _plant_only("cpp", n), cycles),
                  ("closed loop + C monitor BOX, C++ plant", lambda n: _closed_loop("cpp", n, ["box"]), cycles),
                  ("closed loop + 3 monitors (BOX, PAPER_L2, FIXED), C++ plant",
                   lambda n: _closed_loop("cpp", n, ["box", "paper-l2", "fixed"]), cycles)]
    else:
        out.append(f"  (C++ plant {pl.simlib_path()} not built: `make sim`)")
    n_py = max(1000, cycles // 10)
    cases += [("closed loop + C monitor BOX, Python plant", lambda n: _closed_loop("python", n, ["box"]), n_py)]
    for label, fn, n in cases:
        best = max(fn(n) for _ in range(repeat))
        out.append(f"  {label:<62} {best:10.0f} cycles/s = {best / 1000.0:6.1f}x real time  ({n} cycles)")
    return out

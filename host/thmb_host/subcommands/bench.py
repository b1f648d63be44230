"""thmb-harness bench [--cycles N]"""
from __future__ import annotations


def add_subparser(sub):
    p = sub.add_parser("bench", help="simulated cycles per second in-process (make bench-sim)",
                       description="Measure the closed loop's speed on one core: plant + controller + sensors alone, "
                       "and with the in-process C monitor (BOX mode), for the C++ and the Python plant back ends. "
                       "Prints cycles per second and the real-time factor (1 cycle = dt = 1 ms).")
    p.add_argument("--cycles", type=int, default=20000, help="cycles per measurement (default 20000)")
    p.add_argument("--repeat", type=int, default=3, help="repetitions, best is reported (default 3)")
    p.set_defaults(func=_bench)


def _bench(args) -> int:
    from ..bench import bench_lines

    for ln in bench_lines(args.cycles, args.repeat):
        print(ln, flush=True)
    return 0

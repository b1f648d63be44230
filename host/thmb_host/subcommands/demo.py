"""thmb-harness demo [--out DIR]"""
from __future__ import annotations


def add_subparser(sub):
    p = sub.add_parser("demo", help="the paper's two scenarios, BOX vs PAPER_L2 vs FIXED (make demo)",
                       description="Run paper-fault-free and paper-encoder-fault, each fed to the three monitor "
                       "modes, print a one-screen summary, leave reports and plots in --out. Exit 1 if BOX mode "
                       "does not reproduce the paper (a false alarm, or the 1.3 s encoder failure not flagged at "
                       "cycle 1301 and isolated to the encoder).")
    p.add_argument("--out", default="out", help="output directory (default: out)")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--robot", default=None, help="another arm (robots/<name>/): its <robot>-fault-free and "
                   "<robot>-encoder-fault scenarios instead of the paper's (default puma560)")
    p.set_defaults(func=_demo)


def _demo(args) -> int:
    from ..demo import run_demo

    rc, text = run_demo(args.out, plots_on=not args.no_plots, robot=args.robot)
    print(text)
    return rc

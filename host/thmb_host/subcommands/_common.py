"""Helpers shared by the subcommands."""
from __future__ import annotations

import sys

from ..scenario import MODES, load_scenario


def add_mode(p, default=None):
    p.add_argument("--mode", choices=MODES, default=default,
                   help="monitor bound mode (default: the scenario's [monitor] mode, else box)")
    p.add_argument("--robot", default=None,
                   help="the robot (robots/<name>/), overriding the scenario's top-level robot key (default: the "
                   "scenario's, else puma560); its vectors must have that robot's joint and parameter counts")


def scenario_with_mode(path, mode, robot=None):
    s = load_scenario(path, robot=robot)
    return s.with_mode(mode) if mode else s


def fmt_cycle(c, dt):
    return "-" if c is None else f"{c * dt:.3f} s (cycle {c})"


def add_min_checked(p):
    from ..report import MIN_CHECKED

    p.add_argument("--min-checked", type=_share, default=MIN_CHECKED, metavar="SHARE",
                   help="fail when the monitor checked less than this share of the run's sensor samples, isolated "
                   f"and start-up samples excepted (0..1, default {MIN_CHECKED:g})")


def _share(x):
    import argparse

    try:
        v = float(x)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a share in [0, 1], got {x!r}") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a share in [0, 1], got {x!r}")
    return v


def coverage_failures(rep: dict, min_checked: float, quiet: bool = False, what: str = "run") -> list[str]:
    """Prints how many samples the run's monitor checked (stdout) and the warnings (stderr); returns the failures."""
    from ..report import coverage_verdict

    info, warn, fail = coverage_verdict(rep["summary"]["monitoring"], min_checked, what)
    warn = warn + fallback_warnings(rep.get("diag") or {}, what)
    if not quiet:
        for ln in info:
            print(f"  {ln}")
    for w in warn:
        sys.stderr.write(f"thmb-harness: warning: {w}\n")
    return fail


def fallback_warnings(diag: dict, what: str = "run") -> list[str]:
    """A warning when some of a run's steps were model fallbacks (THMB_FLAG_MODEL_FALLBACK, docs/method.md section
    9): their samples are checked, but against the bound of qdd_max alone, not the model's."""
    n = int(diag.get("model_fallbacks", 0) or 0)
    if n == 0:
        return []
    return [f"{what}: {n} of {diag.get('steps', '?')} steps were model fallbacks (no model bound: their tests used "
            f"the qdd_max bound alone, docs/method.md section 9)"]

"""Helpers shared by the subcommands."""
from __future__ import annotations

from ..scenario import MODES, load_scenario


def add_mode(p, default=None):
    p.add_argument("--mode", choices=MODES, default=default,
                   help="monitor bound mode (default: the scenario's [monitor] mode, else box)")


def scenario_with_mode(path, mode):
    s = load_scenario(path)
    return s.with_mode(mode) if mode else s


def fmt_cycle(c, dt):
    return "-" if c is None else f"{c * dt:.3f} s (cycle {c})"

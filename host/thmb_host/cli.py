"""``thmb-harness``: the test bed's command line (run, campaign, plot, demo, bench, and plug-ins such as replay).

Subcommands are modules of the package :mod:`thmb_host.subcommands`, loaded automatically (the cantools
``subparsers`` pattern): a module ``thmb_host/subcommands/<name>.py`` that defines

    def add_subparser(subparsers) -> None:
        p = subparsers.add_parser("<name>", help="...", description="...")
        p.add_argument(...)
        p.set_defaults(func=_do)          # _do(args) -> int exit status

becomes ``thmb-harness <name>``. Out-of-tree packages can register the same function under the entry-point
group ``thmb_harness.subcommands``. (The CAN transport adds ``replay`` this way.)

Exit status: 0 success; 1 the run failed (an [expect] check failed, the simulation diverged, a campaign job
errored); 2 bad input (unknown scenario key, out-of-range value, missing file, bad option). Errors are one line on
stderr (``thmb-harness: error: ...``), never a traceback (set THMB_DEBUG=1 to see one).
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

PROG = "thmb-harness"


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2 (argparse prints usage + message by default)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(2)


def _load_subcommands(sub) -> list[str]:
    from . import subcommands

    names = []
    for m in sorted(pkgutil.iter_modules(subcommands.__path__), key=lambda m: m.name):
        if m.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{subcommands.__name__}.{m.name}")
        if hasattr(mod, "add_subparser"):
            mod.add_subparser(sub)
            names.append(m.name)
    try:
        from importlib.metadata import entry_points

        for ep in entry_points(group="thmb_harness.subcommands"):
            ep.load()(sub)
            names.append(ep.name)
    except Exception:  # noqa: BLE001 - a broken plug-in must not break the core commands
        pass
    return names


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="thmb test bed: a simulated arm (default the PUMA 560 joints 1-3; any robot of "
                "robots/<name>/ with --robot) under computed-torque control, sensor fault injection, and the thmb "
                "adaptive-threshold monitor in the loop.")
    from . import __version__

    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _load_subcommands(sub)
    return p


def main(argv=None) -> int:
    from .scenario import ScenarioError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(args.func(args) or 0)
    except SystemExit:
        raise
    except KeyboardInterrupt:
        sys.stderr.write(f"{PROG}: interrupted\n")
        return 130
    except Exception as e:  # noqa: BLE001 - the CLI turns every error into one line
        if os.environ.get("THMB_DEBUG"):
            raise
        from ._clib import BindingError
        from .firmware import ThmbError
        from .transport import TransportError

        bad_input = isinstance(e, (ScenarioError, UsageError, FileNotFoundError, IsADirectoryError, KeyError,
                                   ValueError, PermissionError))
        msg = str(e) if isinstance(e, (ScenarioError, UsageError, ThmbError, TransportError, BindingError)) else \
            f"{type(e).__name__}: {e}"
        sys.stderr.write(f"{PROG}: error: {msg.splitlines()[0] if msg else type(e).__name__}\n")
        return 2 if bad_input else 1


if __name__ == "__main__":
    sys.exit(main())

"""Subcommands of thmb-harness: every module here with an ``add_subparser(subparsers)`` function is one command
(see thmb_host.cli)."""

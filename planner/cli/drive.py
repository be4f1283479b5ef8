"""`preempt drive`: not available yet."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `drive` subcommand."""
    parser = sub.add_parser("drive", help="(not available yet)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    print("preempt drive: not available in this version yet")
    return 1

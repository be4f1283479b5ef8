"""`preempt analyze`: not available yet."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `analyze` subcommand."""
    parser = sub.add_parser("analyze", help="(not available yet)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    print("preempt analyze: not available in this version yet")
    return 1

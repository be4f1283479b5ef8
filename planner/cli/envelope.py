"""`preempt envelope`: not available yet."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add the `envelope` subcommand."""
    parser = sub.add_parser("envelope", help="(not available yet)")
    parser.set_defaults(handler=_run)


def _run(args: argparse.Namespace) -> int:
    print("preempt envelope: not available in this version yet")
    return 1

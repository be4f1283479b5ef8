"""The ``preempt`` command line.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``;
heavy imports happen inside the handlers so ``preempt --help`` stays fast.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from common import PlannerError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    from cli import analyze, bench, demo, drive, envelope, record, study, train

    parser = argparse.ArgumentParser(
        prog="preempt",
        description="Learn pre-emptive driving around occluding hazards and plan with it.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (demo, study, analyze, train, envelope, drive, record, bench):
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``preempt`` console script; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except PlannerError as error:
        print(f"preempt {args.command}: error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

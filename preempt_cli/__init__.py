"""The ``preempt`` command line.

Each subcommand lives in its own module of this package and exposes ``register(subparsers)``;
heavy imports (CasADi, SciPy, python-control, matplotlib) happen inside the handlers so
``preempt --help`` stays fast. The shared convention (overwrite policy, ``--seed``, ``--json``,
``--quiet``/``--verbose``, progress bars, list style) is in :mod:`preempt_cli._common`.

Exit codes: 0 success, 1 run-time failure (a solver, the file system, an unexpected error),
2 usage or bad input (arguments, scenario/model/data files), 130 interrupted (Ctrl-C), 141 the
reader of standard output went away (``| head``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Iterator, Sequence

from preempt_cli.exit_codes import EXIT_BROKEN_PIPE, EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE

__all__ = ["EXIT_FAILURE", "EXIT_OK", "EXIT_USAGE", "build_parser", "main", "version"]


def version() -> str:
    """The installed package version (from the package metadata, or the source tree's pyproject)."""
    from importlib import metadata

    try:
        return metadata.version("preemptive-planner")
    except metadata.PackageNotFoundError:  # a source checkout on PYTHONPATH
        import tomllib
        from pathlib import Path

        try:
            project = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
            return str(project["project"]["version"])
        except (OSError, KeyError, tomllib.TOMLDecodeError):
            return "unknown"


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows every default in ``--help``.

    Except where the text already says it, for on/off flags and for defaults that mean "not given" (None).
    """

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if action.default is None or isinstance(action.default, bool) or "(default" in text:
            return text
        return super()._get_help_string(action)


def _subparsers(parser: argparse.ArgumentParser) -> Iterator[argparse.ArgumentParser]:
    """Every parser below ``parser`` (subcommands and bench targets), depth first."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):
                yield child
                yield from _subparsers(child)


def _add_verbosity(parser: argparse.ArgumentParser, default: object) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true", default=default,
                       help="print only errors (no progress, no summary text)")
    group.add_argument("-v", "--verbose", action="store_true", default=default,
                       help="also print the library's log lines and full tracebacks")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand registered."""
    from preempt_cli import analyze, bench, cache, demo, drive, envelope, peers, record, study, train

    parser = argparse.ArgumentParser(
        prog="preempt",
        description="Learn pre-emptive driving around occluding hazards and plan with it.",
        epilog="Exit codes: 0 success, 1 run-time failure, 2 usage or bad input. See docs/cli.md.",
        formatter_class=_HelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    _add_verbosity(parser, False)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in (demo, study, analyze, train, envelope, drive, record, bench, cache, peers):
        module.register(sub)
    for child in _subparsers(parser):
        # Defaults are shown in every --help; the sub-level flags must not reset what was given
        # before the subcommand, hence SUPPRESS.
        child.formatter_class = _HelpFormatter
        if child.get_default("handler") is not None:
            _add_verbosity(child, argparse.SUPPRESS)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``preempt`` console script; returns the process exit code.

    Parameters
    ----------
    argv
        The arguments after the program name; ``sys.argv[1:]`` when None.
    """
    try:
        code = _run(argv)
        sys.stdout.flush()  # here, so that a reader gone before the last buffer is caught below
        return code
    except BrokenPipeError:
        # The reader closed the pipe (`preempt cache info | head`): nothing is wrong with the
        # command, so no message. Standard output goes to /dev/null, or the interpreter's own
        # flush at exit fails again and prints a traceback.
        with contextlib.suppress(OSError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE


def _run(argv: Sequence[str] | None) -> int:
    """:func:`main` without the broken-pipe handling: parse, run the handler, map errors to codes."""
    from preempt_cli._common import configure_logging

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, --version (0) or a usage error (2, message printed)
        return done.code if isinstance(done.code, int) else EXIT_USAGE
    configure_logging(args)
    # Imported after parsing: `preempt --help` then loads no numerical library at all (common
    # imports numpy for its validation helpers).
    from preempt_base import InvalidInputError, ModelFileError, PlannerError, ScenarioFileError

    bad_input = (InvalidInputError, ModelFileError, ScenarioFileError)
    name = " ".join(p for p in (args.command, getattr(args, "target", None)) if p)
    try:
        return int(args.handler(args) or EXIT_OK)
    except bad_input as error:
        print(f"preempt {name}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except PlannerError as error:
        print(f"preempt {name}: error: {error}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print(f"preempt {name}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        raise  # not a file-system failure: main() ends quietly
    except OSError as error:  # a file-system failure a writer did not name (should not happen)
        from preempt_base.atomic import describe_os_error

        where = f" {error.filename}" if error.filename else ""
        print(f"preempt {name}: error:{where} {describe_os_error(error)}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception as error:
        if args.verbose:
            raise
        print(f"preempt {name}: internal error: {type(error).__name__}: {error} "
              "(run with --verbose for the traceback, and please report it)", file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

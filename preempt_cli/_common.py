"""The command line's shared convention: options, messages, JSON summaries and progress bars.

Every subcommand follows the same rules (see ``docs/cli.md``):

* ``--overwrite`` is the one way to replace an existing output, checked before any work starts
  (:func:`preempt_base.atomic.check_output`);
* ``--seed`` on every command that draws random numbers (a non-negative integer);
* ``--json`` prints a machine-readable summary on stdout instead of the human text;
* ``--quiet`` / ``--verbose`` (also before the subcommand) and ``--no-progress``;
* lists are comma-separated (``--policies rule,learned``, ``--horizons 25,50``);
* ``--no-plots`` skips every figure.

This module only imports the standard library, so ``preempt --help`` stays fast.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any, TypeVar

__all__ = [
    "Console",
    "add_json",
    "add_no_plots",
    "add_overwrite",
    "add_progress",
    "add_seed",
    "as_flag",
    "comma_list",
    "non_negative_int",
    "positive_int",
]

T = TypeVar("T")


def _integer_at_least(text: str, minimum: int, what: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be {what}, got {value}")
    return value


def positive_int(text: str) -> int:
    """Argparse type: an integer >= 1."""
    return _integer_at_least(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """Argparse type: an integer >= 0 (seeds)."""
    return _integer_at_least(text, 0, "a non-negative integer")


def non_negative_float(text: str) -> float:
    """Argparse type: a finite number >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text}")
    return value


def positive_float(text: str) -> float:
    """Argparse type: a finite number > 0 (timeouts).

    Parameters
    ----------
    text
        The argument as typed.

    Returns
    -------
    float
        The number.
    """
    value = non_negative_float(text)
    if value == 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def comma_list(item: Callable[[str], T] = str) -> Callable[[str], list[T]]:  # type: ignore[assignment]
    """Argparse type: a comma-separated list (``a,b,c``), each entry converted by ``item``."""

    def parse(text: str) -> list[T]:
        parts = [p.strip() for p in text.split(",") if p.strip()]
        if not parts:
            raise argparse.ArgumentTypeError("must be a comma-separated list with at least one entry")
        try:
            return [item(p) for p in parts]
        except (ValueError, argparse.ArgumentTypeError) as error:
            raise argparse.ArgumentTypeError(f"bad entry in {text!r}: {error}") from None

    return parse


def add_overwrite(parser: argparse.ArgumentParser) -> None:
    """``--overwrite``: replace an existing output (refused otherwise, before any work)."""
    parser.add_argument("--overwrite", action="store_true",
                        help="replace an existing output (without it the command refuses to start)")


def add_seed(parser: argparse.ArgumentParser, what: str) -> None:
    """``--seed N`` (non-negative) for a command that draws random numbers."""
    parser.add_argument("--seed", type=non_negative_int, default=0, help=f"seed of {what}")


def add_json(parser: argparse.ArgumentParser) -> None:
    """``--json``: print the summary as JSON on stdout instead of the human text."""
    parser.add_argument("--json", action="store_true",
                        help="print a machine-readable JSON summary on stdout instead of the text")


def add_progress(parser: argparse.ArgumentParser) -> None:
    """``--no-progress``: hide the progress bar (it goes to stderr)."""
    parser.add_argument("--no-progress", action="store_true", help="hide the progress bar")


def add_no_plots(parser: argparse.ArgumentParser, what: str = "the PNG plots") -> None:
    """``--no-plots``: the one spelling of "skip the figures"."""
    parser.add_argument("--no-plots", action="store_true", help=f"skip {what}")


class Console:
    """Where a command's output goes, following ``--quiet``, ``--json`` and ``--no-progress``."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.quiet = bool(getattr(args, "quiet", False))
        self.verbose = bool(getattr(args, "verbose", False))
        self.json = bool(getattr(args, "json", False))
        self.progress = not (getattr(args, "no_progress", False) or self.quiet)

    def say(self, text: str = "") -> None:
        """Human text on stdout (not with ``--quiet`` or ``--json``)."""
        if not (self.quiet or self.json):
            print(text, flush=True)

    def note(self, text: str) -> None:
        """A remark on stderr (not with ``--quiet``)."""
        if not self.quiet:
            print(text, file=sys.stderr, flush=True)

    def table(self, text: str, command: str, result: object) -> None:
        """A benchmark's table as text, or its result (dataclasses) as the JSON summary."""
        self.say(text)
        self.summary({"command": command, "result": result})

    def summary(self, data: Mapping[str, object]) -> None:
        """The machine-readable summary on stdout (only with ``--json``)."""
        if self.json:
            from preempt_base.json_output import to_json  # strict JSON: an undefined figure is null

            print(to_json(data, indent=2, default=str))

    @contextmanager
    def bar(self, total: int | None, desc: str, unit: str = "step") -> Iterator[Any]:
        """A tqdm progress bar on stderr (a no-op one when progress is off)."""
        from tqdm import tqdm

        with tqdm(total=total, desc=desc, unit=unit, disable=not self.progress, leave=False) as bar:
            yield bar


def configure_logging(args: argparse.Namespace) -> None:
    """``--verbose`` shows the library's INFO lines, ``--quiet`` only errors; warnings otherwise."""
    level = logging.WARNING
    if getattr(args, "verbose", False):
        level = logging.INFO
    if getattr(args, "quiet", False):
        level = logging.ERROR
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)


@contextmanager
def as_flag(flag: str) -> Iterator[None]:
    """Re-raise a library's :class:`preempt_base.InvalidInputError` under the flag the user typed.

    (``--k-sigma: must lie in ...`` rather than ``k_sigma must lie in ...``).
    """
    from preempt_base import InvalidInputError

    try:
        yield
    except InvalidInputError as error:
        raise InvalidInputError(f"{flag}: {error}") from None


def reject(message: str) -> Exception:
    """A usage error with the user-facing flag names (exit code 2)."""
    from preempt_base import InvalidInputError

    return InvalidInputError(message)

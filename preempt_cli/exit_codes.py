"""The exit codes of every ``preempt`` command (the CLI convention, docs/cli.md)."""

__all__ = ["EXIT_BROKEN_PIPE", "EXIT_FAILURE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_USAGE"]

EXIT_OK = 0
"""The command did what it was asked."""
EXIT_FAILURE = 1
"""A run-time failure: a solver, the file system (disk full, read-only), an unexpected error."""
EXIT_USAGE = 2
"""Usage or bad input: arguments, an existing output without ``--overwrite``, a bad input file."""
EXIT_INTERRUPTED = 130
"""Interrupted by Ctrl-C (128 + SIGINT, the shell convention)."""
EXIT_BROKEN_PIPE = 141
"""The reader of the output went away (``preempt cache info | head``): 128 + SIGPIPE, as a
command killed by that signal reports it."""

"""The project's exception hierarchy, shared by every package.

Every error the library raises on purpose derives from :class:`PlannerError`, so a user
can catch the project's errors in one place. Subclasses that describe bad input also derive
from the matching built-in (``ValueError``, ``OSError``) so generic handlers keep working.
"""

from __future__ import annotations

__all__ = [
    "InfeasibleError",
    "InvalidInputError",
    "ModelFileError",
    "OutputError",
    "PlannerError",
    "ScenarioFileError",
    "SolverError",
]


class PlannerError(Exception):
    """Base class of every error raised by preemptive-planner."""


class InvalidInputError(PlannerError, ValueError):
    """An argument, setting or data value is outside what is allowed."""


class InfeasibleError(PlannerError, RuntimeError):
    """A problem has no solution that satisfies its hard constraints."""


class SolverError(PlannerError, RuntimeError):
    """A numerical solver could not be built or failed in a way that cannot be recovered."""


class ModelFileError(PlannerError, ValueError):
    """A model, dataset or manifest file is missing, corrupt, or of an unsupported version."""


class ScenarioFileError(PlannerError, ValueError):
    """A scenario or road-network description file is malformed."""


class OutputError(PlannerError, OSError):
    """An output file or folder cannot be written.

    (disk full, read-only, path too long, a file where a folder is expected, another process writing it);
    the message names the path.
    """

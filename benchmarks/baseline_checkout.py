"""The source folder of older code that a side-by-side benchmark runs beside this code."""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from preempt_base import InvalidInputError

__all__ = ["baseline_root"]


def baseline_root(folder: str | os.PathLike[str], needs: Sequence[str]) -> Path:
    """``folder`` resolved, after checking that it holds what the benchmark runs from it.

    A side-by-side benchmark starts fresh processes with ``folder`` first on ``PYTHONPATH``;
    a folder without the packages they import would silently time the installed code instead.

    Parameters
    ----------
    folder
        The baseline's source folder (a checkout of the project at an older commit).
    needs
        Paths relative to ``folder`` that must exist: a file (``"planner/__init__.py"``) or, with
        a trailing ``/``, a folder (``"benchmarks/"``).

    Returns
    -------
    pathlib.Path
        The absolute folder, with ``~`` expanded.

    Raises
    ------
    InvalidInputError
        A path of ``needs`` is missing.
    """
    root = Path(folder).expanduser().resolve()
    missing = [need for need in needs
               if not ((root / need).is_dir() if need.endswith("/") else (root / need).is_file())]
    if missing:
        raise InvalidInputError(f"baseline {folder} must be a source folder holding "
                                f"{', '.join(needs)} (a checkout of the project); it lacks "
                                f"{', '.join(missing)}")
    return root

"""The source folder of older code that a side-by-side benchmark runs beside this code."""
from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from preempt_base import InvalidInputError

EARLIER_PACKAGE_NAMES = {"preempt_base": "common", "preempt_cli": "cli"}
"""Names a package had in older code, which a baseline checkout may still use."""

__all__ = ["EARLIER_PACKAGE_NAMES", "baseline_root", "package_in", "require_package"]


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


def package_in(root: Path, package: str) -> str | None:
    """The name ``package`` has in the checkout ``root`` (its earlier one there), or None.

    Parameters
    ----------
    root
        A baseline's source folder.
    package
        A package's name in this code (``"preempt_cli"``).

    Returns
    -------
    str or None
        ``package``, or its name in :data:`EARLIER_PACKAGE_NAMES` (``"cli"``), whichever is a
        package in ``root``; None when neither is.
    """
    for name in (package, EARLIER_PACKAGE_NAMES.get(package)):
        if name is not None and (root / name / "__init__.py").is_file():
            return name
    return None


def require_package(root: Path, package: str) -> str:
    """:func:`package_in`, for a package the benchmark runs (``-m``): its name in ``root``.

    A checkout without it would run the installed package instead, and time this code.

    Parameters
    ----------
    root
        A source folder (this code's or a baseline's).
    package
        A package's name in this code (``"preempt_cli"``).

    Returns
    -------
    str
        Its name in ``root``.

    Raises
    ------
    InvalidInputError
        ``root`` holds the package under neither name.
    """
    name = package_in(root, package)
    if name is None:
        earlier = EARLIER_PACKAGE_NAMES.get(package)
        also = f" (or {earlier}/, its earlier name)" if earlier else ""
        raise InvalidInputError(f"baseline {root} must be a source folder holding {package}/{also}: "
                                "a checkout of the project")
    return name

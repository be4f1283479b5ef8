"""Scratch folders in the system temp folder that a killed process does not leave behind.

:func:`scratch_directory` makes a folder named after the process (``<prefix><pid>-<random>``),
removes it when the block ends, and first removes the folders of the same prefix whose process
is gone: ``kill -9`` skips the clean-up at the end, so the next run does it.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["process_alive", "scratch_directory"]


def process_alive(pid: int) -> bool:
    """True while process ``pid`` exists (whoever owns it)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


@contextlib.contextmanager
def scratch_directory(prefix: str) -> Iterator[Path]:
    """A fresh folder in the system temp folder for the block, removed afterwards.

    Parameters
    ----------
    prefix
        Start of the folder's name, e.g. ``"preempt-fuzz-"``; the process id follows it.
    """
    base = Path(tempfile.gettempdir())
    pattern = re.compile(rf"{re.escape(prefix)}(\d+)-")
    for stale in base.glob(f"{prefix}*"):
        match = pattern.match(stale.name)
        if match is not None and stale.is_dir() and not process_alive(int(match.group(1))):
            shutil.rmtree(stale, ignore_errors=True)
    folder = Path(tempfile.mkdtemp(prefix=f"{prefix}{os.getpid()}-", dir=base))
    try:
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)

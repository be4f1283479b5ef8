"""Where the peers' virtual environment lives, what it holds, and how it is made.

The environment is a plain ``venv`` with the exact versions of ``requirements.txt`` (shipped
beside this module): commonroad-reactive-planner and commonroad-crime with every dependency
pinned, resolved together on CPython 3.11. Its default place is the user's data folder,
``platformdirs.user_data_dir("preemptive-planner")/peers-venv`` (``~/.local/share/...`` on
Linux); the environment variable ``PREEMPT_PEERS_VENV`` or an explicit folder overrides it.
A complete installation holds ``preempt-peers.json`` (what was installed, with which Python);
a folder without it is not an installation.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from preempt_base import InvalidInputError, PlannerError
from preempt_base.atomic import atomic_directory, atomic_write_text, check_output

__all__ = ["MARKER", "PEERS", "PeerEnvironment", "default_peers_venv", "install_hint", "install_peers",
           "peer_environment", "require_peers", "requirements_path", "script_path"]

PEERS = {"reactive-planner": "reactive_planner_run.py"}
"""Peer planner name -> its runner script in ``scripts/`` (one place for the names)."""

CRIME_SCRIPT = "crime_measures.py"
"""The script that computes CriMe's measures of a solution file."""

MARKER = "preempt-peers.json"
"""The file a complete installation holds (strict JSON: requirements, versions, Python)."""

_HERE = Path(__file__).resolve().parent


def requirements_path() -> Path:
    """The pinned requirements shipped with the package.

    Returns
    -------
    Path
        ``benchmarks/peers/requirements.txt``.
    """
    return _HERE / "requirements.txt"


def script_path(name: str) -> Path:
    """A runner script shipped with the package.

    Parameters
    ----------
    name
        File name in ``benchmarks/peers/scripts/``.

    Returns
    -------
    Path
        Its absolute path (run by the peers' Python, never imported).
    """
    return _HERE / "scripts" / name


def default_peers_venv() -> Path:
    """The folder of the peers' environment when none is given.

    Returns
    -------
    Path
        ``$PREEMPT_PEERS_VENV`` when set, else
        ``platformdirs.user_data_dir("preemptive-planner")/peers-venv``.
    """
    override = os.environ.get("PREEMPT_PEERS_VENV")
    if override:
        return Path(override)
    import platformdirs  # only the default location needs it

    return Path(platformdirs.user_data_dir("preemptive-planner")) / "peers-venv"


def install_hint(venv: Path | None = None) -> str:
    """The sentence that tells a user how to get the peers.

    Parameters
    ----------
    venv
        The folder that was looked in (default: :func:`default_peers_venv`).

    Returns
    -------
    str
        What is missing and the command that installs it.
    """
    venv = venv if venv is not None else default_peers_venv()
    extra = "" if venv == default_peers_venv() else f" --venv {venv}"
    return (f"the peers' environment is not installed at {venv}; run `preempt peers install{extra}` "
            "(a separate venv with commonroad-reactive-planner and commonroad-crime, see docs/commonroad.md)")


def _python_of(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


@dataclass(frozen=True)
class PeerEnvironment:
    """What is installed where."""

    venv: Path
    """The environment's folder."""
    python: Path
    """Its interpreter, which runs the scripts."""
    installed: bool
    """The folder holds a complete installation (:data:`MARKER` and the interpreter)."""
    packages: dict[str, str] = field(default_factory=dict)
    """Installed package -> version, as the installation recorded them."""
    python_version: str = ""
    """The interpreter's version (``3.11.7``)."""

    def summary(self) -> dict[str, object]:
        """A flat, JSON-ready description.

        Returns
        -------
        dict
            ``venv``, ``python``, ``installed``, ``python_version`` and ``packages``.
        """
        return {"venv": str(self.venv), "python": str(self.python), "installed": self.installed,
                "python_version": self.python_version, "packages": dict(self.packages)}


def peer_environment(venv: str | os.PathLike | None = None) -> PeerEnvironment:
    """The peers' environment at ``venv``, installed or not.

    Parameters
    ----------
    venv
        Its folder (default: :func:`default_peers_venv`).

    Returns
    -------
    PeerEnvironment
        ``installed`` is False when the folder, its interpreter or its record is missing or unreadable.
    """
    folder = Path(venv) if venv is not None else default_peers_venv()
    python = _python_of(folder)
    try:
        record = json.loads((folder / MARKER).read_text(encoding="utf-8"))
        packages = {str(k): str(v) for k, v in dict(record["packages"]).items()}
        version = str(record["python_version"])
    except (OSError, ValueError, KeyError, TypeError):
        return PeerEnvironment(folder, python, False)
    return PeerEnvironment(folder, python, python.exists(), packages, version)


def require_peers(venv: str | os.PathLike | None = None) -> PeerEnvironment:
    """The installed peers' environment, or the install hint as an error.

    Parameters
    ----------
    venv
        Its folder (default: :func:`default_peers_venv`).

    Returns
    -------
    PeerEnvironment
        An installed environment.

    Raises
    ------
    InvalidInputError
        Nothing complete is installed there (the message is :func:`install_hint`).
    """
    environment = peer_environment(venv)
    if not environment.installed:
        raise InvalidInputError(install_hint(environment.venv))
    return environment


def _run(command: list[str], what: str) -> str:
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = " ".join((done.stderr or done.stdout).strip().splitlines()[-3:])
        raise PlannerError(f"peers install: {what} failed (exit {done.returncode}): {tail}")
    return done.stdout


def install_peers(venv: str | os.PathLike | None = None, *, python: str | os.PathLike | None = None,
                  overwrite: bool = False, say: Callable[[str], object] | None = None) -> PeerEnvironment:
    """Make the peers' environment: a venv with the pinned requirements, checked by importing them.

    The folder is built aside and put in place when the packages import, so an interrupted or
    failed installation leaves no half environment (and an existing one stays as it was).

    Parameters
    ----------
    venv
        Target folder (default: :func:`default_peers_venv`).
    python
        Interpreter that creates the venv (default: the running one); it must be CPython 3.11,
        the version the pins were resolved on.
    overwrite
        Replace an existing folder (refused otherwise, before any work).
    say
        Called with a line of progress text per stage.

    Returns
    -------
    PeerEnvironment
        The installed environment.

    Raises
    ------
    InvalidInputError
        The folder exists and ``overwrite`` is False, or ``python`` is not CPython 3.11.
    PlannerError
        Creating the venv, pip or the import check failed (with pip's last lines).
    """
    folder = check_output(Path(venv) if venv is not None else default_peers_venv(), overwrite=overwrite,
                          kind="dir", flag="--venv")
    base = str(python) if python is not None else sys.executable
    version = _run([base, "-c", "import sys; print('%d.%d.%d' % sys.version_info[:3])"],
                   "the interpreter").strip()
    if not version.startswith("3.11."):
        raise InvalidInputError(f"--python: the peers' pins are for CPython 3.11, {base} is {version}")
    note = say if say is not None else (lambda _line: None)
    with atomic_directory(folder, replace=True) as tmp:
        note(f"creating a venv with {base} (Python {version})")
        _run([base, "-m", "venv", str(tmp)], "python -m venv")
        inner = str(_python_of(tmp))
        note(f"installing the pinned requirements of {requirements_path()} (this takes a few minutes)")
        _run([inner, "-m", "pip", "install", "--disable-pip-version-check", "-q", "-r",
              str(requirements_path())], "pip install")
        _run([inner, "-c", "import commonroad_rp.reactive_planner, commonroad_crime.measure"],
             "the import check")
        listed = json.loads(_run([inner, "-m", "pip", "list", "--format", "json",
                                  "--disable-pip-version-check"], "pip list"))
        wanted = {"commonroad-reactive-planner", "commonroad-crime", "commonroad-io",
                  "commonroad-drivability-checker", "commonroad-clcs", "osqp"}
        packages = {p["name"].lower(): p["version"] for p in listed if p["name"].lower() in wanted}
        atomic_write_text(tmp / MARKER, json.dumps({"packages": packages, "python_version": version,
                                                    "requirements": requirements_path().name},
                                                   sort_keys=True, indent=1) + "\n")
    return peer_environment(folder)

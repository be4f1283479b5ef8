"""Run a peer planner or CriMe in the peers' environment: files in, files out, failures as results.

Each call makes a scratch folder (:func:`preempt_base.scratch.scratch_directory`), runs one of
the shipped scripts with the peers' interpreter in a subprocess with a timeout, and reads the
JSON it wrote. Whatever goes wrong on the peer's side (the interpreter is missing, the script
exits non-zero, it overruns the timeout, it writes no result or a malformed one) comes back as
a result whose ``error`` says why, never as an exception: a benchmark row reports it and the
other rows run.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from benchmarks.peers.environment import CRIME_SCRIPT, PEERS, script_path
from preempt_base import InvalidInputError
from preempt_base.atomic import atomic_write_bytes
from preempt_base.scratch import scratch_directory

__all__ = ["PEER_STATUSES", "CrimeMeasures", "PeerRun", "run_crime", "run_peer"]

PEER_STATUSES = ("goal", "no-trajectory", "time-limit", "error")
"""How a peer's run ended: its own goal check held, it found no trajectory, the goal's last
time step passed, or the run failed (``error`` says why)."""

_RUN_FORMAT = "preempt-peer-run/1"
_CRIME_FORMAT = "preempt-crime/1"


@dataclass(frozen=True)
class PeerRun:
    """One scene driven by a peer planner."""

    peer: str
    """Peer name (a key of :data:`benchmarks.peers.PEERS`)."""
    status: str
    """One of :data:`PEER_STATUSES`."""
    message: str = ""
    """Why the run ended other than at the goal ("" at the goal)."""
    solution_path: Path | None = None
    """The solution file written (None: the peer wrote none)."""
    cycle_cpu_s: tuple[float, ...] = ()
    """CPU time of each planning call [s]."""
    cycle_wall_s: tuple[float, ...] = ()
    """Wall time of each planning call [s]."""
    version: str = ""
    """The peer's package version."""

    def __post_init__(self) -> None:
        if self.status not in PEER_STATUSES:
            raise InvalidInputError(f"status: {self.status!r}; allowed: {', '.join(PEER_STATUSES)}")

    @property
    def error(self) -> str:
        """Why there is no trajectory to judge ("" when there is one)."""
        if self.status == "error" or self.solution_path is None:
            return self.message or "the peer wrote no solution"
        return ""


@dataclass(frozen=True)
class CrimeMeasures:
    """CriMe's criticality measures of one ego trajectory (None: no finite value)."""

    min_ttc_s: float | None = None
    """Smallest time to collision over the trajectory and the other obstacles [s]."""
    min_thw_s: float | None = None
    """Smallest time headway [s]."""
    max_required_deceleration_mps2: float | None = None
    """Largest braking needed to avoid a collision at any step (``ALongReq``, positive) [m/s^2]."""
    dce_m: float | None = None
    """Distance of closest encounter over the trajectory [m]."""
    ttce_s: float | None = None
    """Time from the trajectory's start to the closest encounter [s]."""
    error: str = ""
    """Why the measures are missing, or the measures CriMe could not compute ("" when all were)."""


def _tail(path: Path) -> str:
    """The last meaningful line a script printed (the nanobind leak report is not one)."""
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").strip().splitlines()
    except OSError:
        return ""
    lines = [ln.strip() for ln in lines if ln.strip() and "leaked" not in ln and "nanobind" not in ln]
    return lines[-1][:200] if lines else ""


def _invoke(python: Path, script: str, args: Sequence[str], folder: Path, timeout_s: float) -> str:
    """Run the script; "" when it exited 0, else why not."""
    if not python.exists():
        return f"the peers' interpreter {python} does not exist"
    log = folder / "stderr.txt"
    with open(log, "wb") as err:
        try:
            done = subprocess.run([str(python), str(script_path(script)), *args], cwd=folder,
                                  stdin=subprocess.DEVNULL, stdout=err, stderr=err, timeout=timeout_s,
                                  check=False)
        except subprocess.TimeoutExpired:
            return f"{script} overran its timeout of {timeout_s:g} s"
        except OSError as error:
            return f"{script} could not be started: {error.strerror or error}"
    if done.returncode != 0:
        return f"{script} exited with code {done.returncode}: {_tail(log) or 'no message'}"
    return ""


def _read_json(path: Path, expected_format: str) -> dict:
    """The script's result; ValueError saying what is wrong with it."""
    if not path.is_file():
        raise ValueError(f"{path.name} was not written")
    def refuse(name: str) -> object:
        raise ValueError(f"{name} in {path.name}")

    payload = json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)
    if not isinstance(payload, dict) or payload.get("format") != expected_format:
        raise ValueError(f"{path.name} is not a {expected_format} result")
    return payload


def _seconds(values: object, what: str) -> tuple[float, ...]:
    if not isinstance(values, list):
        raise ValueError(f"{what} is not a list")
    out = tuple(float(v) for v in values)
    if any(not math.isfinite(v) or v < 0 for v in out):
        raise ValueError(f"{what} holds a negative or non-finite time")
    return out


def _ignored(ids: Sequence[int]) -> list[str]:
    return [a for oid in ids for a in ("--ignore-obstacle", str(int(oid)))]


def run_peer(peer: str, scene: str | os.PathLike, planning_problem_id: int, solution_path: str | os.PathLike,
             python: str | os.PathLike, *, ignored_obstacle_ids: Sequence[int] = (),
             timeout_s: float = 900.0) -> PeerRun:
    """Drive ``scene`` with ``peer`` in the peers' environment.

    Parameters
    ----------
    peer
        A key of :data:`benchmarks.peers.PEERS`.
    scene
        The CommonRoad scenario XML.
    planning_problem_id
        The planning problem to solve.
    solution_path
        Where the peer's solution file is copied (atomically) when it wrote one.
    python
        The peers' interpreter (:attr:`PeerEnvironment.python`).
    ignored_obstacle_ids
        Obstacles left out of the scene (the recorded ego the loader leaves out).
    timeout_s
        The run is stopped after this long [s].

    Returns
    -------
    PeerRun
        The run; a failure on the peer's side is a run with ``status == "error"`` saying why.

    Raises
    ------
    InvalidInputError
        ``peer`` is not registered or ``timeout_s`` is not positive.
    """
    if peer not in PEERS:
        raise InvalidInputError(f"--peers: unknown peer {peer!r}; registered: {', '.join(PEERS)}")
    if not (math.isfinite(timeout_s) and timeout_s > 0):
        raise InvalidInputError(f"timeout_s must be a positive number of seconds, got {timeout_s}")
    with scratch_directory("preempt-peer-") as folder:
        failure = _invoke(Path(python), PEERS[peer], [str(Path(scene).resolve()), str(folder),
                                                      "--planning-problem", str(int(planning_problem_id)),
                                                      *_ignored(ignored_obstacle_ids)], folder, timeout_s)
        if failure:
            return PeerRun(peer, "error", failure)
        try:
            result = _read_json(folder / "result.json", _RUN_FORMAT)
            status = str(result["status"])
            if status not in PEER_STATUSES:
                raise ValueError(f"status {status!r}")
            cycles = result["cycles"]
            if not isinstance(cycles, list) or not all(isinstance(c, dict) for c in cycles):
                raise ValueError("cycles is not a list of objects")
            cpu = _seconds([c["cpu_s"] for c in cycles], "cycles' cpu_s")
            wall = _seconds([c["wall_s"] for c in cycles], "cycles' wall_s")
            message, version = str(result.get("message", "")), str(result.get("planner_version", ""))
        except (ValueError, KeyError, TypeError) as error:
            return PeerRun(peer, "error", f"the peer's result.json is unusable: {error}")
        written = folder / "solution.xml"
        if not written.is_file():
            return PeerRun(peer, "error", "the peer wrote no solution.xml", None, cpu, wall, version)
        target = Path(solution_path)
        atomic_write_bytes(target, written.read_bytes())
        return PeerRun(peer, status, message, target, cpu, wall, version)


def run_crime(scene: str | os.PathLike, solution: str | os.PathLike, python: str | os.PathLike, *,
              ignored_obstacle_ids: Sequence[int] = (), timeout_s: float = 900.0) -> CrimeMeasures:
    """CriMe's measures of the ego trajectory in ``solution`` on ``scene``.

    Parameters
    ----------
    scene
        The CommonRoad scenario XML.
    solution
        A CommonRoad solution file of the ego (KS states).
    python
        The peers' interpreter.
    ignored_obstacle_ids
        Obstacles left out of the scene (the recorded ego the loader leaves out).
    timeout_s
        The run is stopped after this long [s].

    Returns
    -------
    CrimeMeasures
        The measures; a failure is a result with every measure None and ``error`` saying why.
    """
    with scratch_directory("preempt-crime-") as folder:
        # The solution is copied in: the script sees only the scratch folder's files.
        local = folder / "solution.xml"
        shutil.copyfile(solution, local)
        failure = _invoke(Path(python), CRIME_SCRIPT, [str(Path(scene).resolve()), str(local),
                                                       str(folder / "crime.json"),
                                                       *_ignored(ignored_obstacle_ids)], folder, timeout_s)
        if failure:
            return CrimeMeasures(error=f"CriMe: {failure}")
        try:
            payload = _read_json(folder / "crime.json", _CRIME_FORMAT)
            values = {}
            for key in ("min_ttc_s", "min_thw_s", "max_required_deceleration_mps2", "dce_m", "ttce_s"):
                value = payload[key]
                values[key] = None if value is None else float(value)
            errors = payload.get("errors", {})
            if not isinstance(errors, dict):
                raise ValueError("errors is not an object")
        except (ValueError, KeyError, TypeError) as error:
            return CrimeMeasures(error=f"CriMe: its result is unusable: {error}")
        note = "; ".join(f"CriMe {k}: {v}" for k, v in sorted(errors.items()))
        return CrimeMeasures(error=note, **values)

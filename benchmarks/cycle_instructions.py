"""Instructions the planner's cycle executes, counted by callgrind: a figure the machine's load does not move.

Used by ``preempt bench cycle-instructions``. Wall-clock timings of two versions side by side
(:mod:`benchmarks.cycle_side_by_side`) move by 5-20 % between runs on a shared machine, even for
code that did not change. Valgrind's callgrind counts the instructions a program executes, which
do not depend on what else the machine is doing: the same code and inputs counted twice differ
by about a part in a million (514,402,370 and 514,403,096 for lane keeping on one study scene).
So two versions can be compared to a fraction of a percent, one run each.

What is counted: every instruction inside :meth:`planner.Planner.plan` (the cycle: perception
input, generators, aggregation, the QP's assembly and solve), and nothing around it (the
simulated world, the harness's figures). The worker runs the closed loop of
:func:`benchmarks.closed_loop_benchmark.time_planner_cycles` under ``valgrind --tool=callgrind
--collect-atstart=no`` and switches collection on and off around each ``plan`` call through
callgrind's client request (a two-line C library compiled for the run; outside valgrind the
request does nothing). The same worker runs against an older checkout through ``PYTHONPATH``:
it only needs ``planner.stack.Planner.plan`` and ``time_planner_cycles``.

What it does not see: cache misses, branch mispredictions and the frequency the CPU runs at,
which decide how long the instructions take. A version that executes the same instructions
but touches more memory can still be slower; a difference in instructions is a difference in
work. The closed loops of two versions are the same episodes, but a changed plan changes the
next cycle's inputs, so the counts are per cycle (the cycles are counted too).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from benchmarks.baseline_checkout import baseline_root
from preempt_base import InvalidInputError, PlannerError
from scenarios import STUDY_SCENARIO_NAMES

__all__ = ["INSTRUCTION_GROUPS", "InstructionCount", "count_cycle_instructions",
           "format_cycle_instructions", "group_of_object", "parse_callgrind_annotate", "write_worker"]

INSTRUCTION_GROUPS = ("solver", "numpy", "python", "compiled", "other")
"""Where the instructions are counted: the QP solvers' libraries (OSQP, PIQP), NumPy's (and the
BLAS NumPy and SciPy load), the Python interpreter's, the project's compiled CasADi functions
(and CasADi's own library), everything else."""

_TOGGLE_C = """#include <valgrind/callgrind.h>
void preempt_toggle_collect(void) { CALLGRIND_TOGGLE_COLLECT; }
"""

# Run as a script with PYTHONPATH set to the code to count, so that it imports that code.
_WORKER = """
import ctypes, json, sys
toggle = ctypes.CDLL(sys.argv[1]).preempt_toggle_collect
from planner import stack
plan = stack.Planner.plan
cycles = [0]
def counted(self, *args, **kwargs):
    toggle()
    try:
        return plan(self, *args, **kwargs)
    finally:
        toggle()
        cycles[0] += 1
stack.Planner.plan = counted
from benchmarks.closed_loop_benchmark import time_planner_cycles
time_planner_cycles([sys.argv[2]], families=sys.argv[3].split(","),
                    seeds=range(int(sys.argv[4])), warmup_cycles=0)
print(json.dumps({"cycles": cycles[0]}))
"""


@dataclass(frozen=True)
class InstructionCount:
    """The instructions of one version's planner cycles for one policy."""

    version: str
    """``"now"`` (this code) or ``"before"`` (the baseline checkout)."""
    policy: str
    """The planner policy."""
    cycles: int
    """Planner cycles counted."""
    instructions: int
    """Instructions executed inside them, in all."""
    groups: Mapping[str, int]
    """Instructions per :data:`INSTRUCTION_GROUPS` entry."""

    @property
    def per_cycle(self) -> float:
        """Instructions per cycle."""
        return self.instructions / max(self.cycles, 1)


def group_of_object(path: str) -> str:
    """The :data:`INSTRUCTION_GROUPS` entry of a shared object callgrind names.

    Parameters
    ----------
    path
        The object's path, as callgrind_annotate prints it in brackets.

    Returns
    -------
    str
        The group.
    """
    name = path.rsplit("/", 1)[-1].lower()
    if name.startswith(("osqp", "ext_builtin", "piqp", "qdldl")) or "/osqp/" in path or "/piqp" in path:
        return "solver"
    if "/numpy/" in path or name.startswith("_multiarray") or "openblas" in name:
        return "numpy"
    if name.startswith("libpython") or name.startswith("python"):
        return "python"
    if "casadi" in name or "preemptive-planner" in path or name == "function.so":
        return "compiled"
    return "other"


_LINE = re.compile(r"^\s*([\d,]+)\s+\(\s*[\d.]+%\)\s+(.*?)\s*$")


def parse_callgrind_annotate(text: str) -> tuple[int, dict[str, int]]:
    """The total and the per-group instructions of ``callgrind_annotate --inclusive=no`` output.

    Parameters
    ----------
    text
        What ``callgrind_annotate --inclusive=no --threshold=100 FILE`` printed.

    Returns
    -------
    tuple
        The program's total, and the instructions per group (every group present).

    Raises
    ------
    PlannerError
        The text holds no total.
    """
    total: int | None = None
    groups = dict.fromkeys(INSTRUCTION_GROUPS, 0)
    for line in text.splitlines():
        match = _LINE.match(line)
        if match is None:
            continue
        count, rest = int(match.group(1).replace(",", "")), match.group(2)
        if rest.startswith("PROGRAM TOTALS"):
            total = count
            continue
        obj = re.search(r"\[([^\]]+)\]$", rest)
        groups[group_of_object(obj.group(1)) if obj else "other"] += count
    if total is None:
        raise PlannerError("callgrind_annotate printed no program total")
    return total, groups


def _tools() -> tuple[str, str, str]:
    """valgrind, callgrind_annotate and a C compiler, or a clear error."""
    found = [shutil.which(name) for name in ("valgrind", "callgrind_annotate")]
    compiler = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
    if found[0] is None or found[1] is None:
        raise PlannerError("counting instructions needs valgrind (with callgrind_annotate) on the "
                           "PATH: e.g. apt install valgrind")
    if compiler is None:
        raise PlannerError("counting instructions needs a C compiler for callgrind's client request "
                           "(cc or gcc on the PATH, or CC)")
    return found[0], found[1], compiler


def write_worker(folder: Path, compiler: str) -> Path:
    """Write the counting worker (``worker.py``) into ``folder`` and build its client-request library.

    Parameters
    ----------
    folder
        An empty scratch folder.
    compiler
        The C compiler.

    Returns
    -------
    Path
        The library (``toggle.so``), the worker's first argument.

    Raises
    ------
    PlannerError
        The library did not build (no ``valgrind/callgrind.h``).
    """
    (folder / "worker.py").write_text(_WORKER)
    source, library = folder / "toggle.c", folder / "toggle.so"
    source.write_text(_TOGGLE_C)
    built = subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(library), str(source)],
                           capture_output=True, text=True)
    if built.returncode != 0:
        raise PlannerError("could not build callgrind's client request (is valgrind's "
                           f"valgrind/callgrind.h installed?): {built.stderr.strip()[-300:]}")
    return library


def _count_in(version: str, root: Path, policy: str, families: Sequence[str], seeds: int, scratch: Path,
              library: Path, tools: tuple[str, str, str], timeout_s: float
              ) -> tuple[int, int, dict[str, int]]:
    """(cycles, instructions, groups) of one version and policy."""
    valgrind, annotate, _ = tools
    out = scratch / f"callgrind-{version}-{policy}.out"
    worker = scratch / "worker.py"
    env = {**os.environ, "PYTHONPATH": str(root), "PYTHONHASHSEED": "0"}
    command = [valgrind, "--tool=callgrind", "--collect-atstart=no", f"--callgrind-out-file={out}",
               sys.executable, str(worker), str(library), policy, ",".join(families), str(seeds)]
    done = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=timeout_s)
    if done.returncode != 0:
        tail = done.stderr.strip().splitlines()[-1:] or ["no message"]
        raise PlannerError(f"the counted closed loop of {root} exited with {done.returncode}: {tail[0]}")
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if not lines:
        raise PlannerError(f"the counted closed loop of {root} printed no cycle count")
    cycles = int(json.loads(lines[-1])["cycles"])
    text = subprocess.run([annotate, "--inclusive=no", "--threshold=100", str(out)], capture_output=True,
                          text=True, check=True, timeout=timeout_s).stdout
    total, groups = parse_callgrind_annotate(text)
    return cycles, total, groups


def count_cycle_instructions(policies: Sequence[str], families: Sequence[str] = STUDY_SCENARIO_NAMES,
                             seeds: int = 1, baseline: str | os.PathLike[str] | None = None,
                             timeout_s: float = 7200.0) -> list[InstructionCount]:
    """Instructions of the planner's cycles, per policy, for this code (and ``baseline``).

    Each version and policy runs the closed loop (``families`` x seeds ``0 .. seeds - 1``) once
    under callgrind, in a fresh interpreter with ``PYTHONPATH`` set to its source folder; about
    50 times slower than without (a few minutes for the 8 study scenarios at one seed).

    Parameters
    ----------
    policies
        Planner policies.
    families
        Scenario families.
    seeds
        Seeds per family.
    baseline
        Source folder of older code, or None for this code alone.
    timeout_s
        Longest a single counted run may take [s].

    Returns
    -------
    list of InstructionCount
        Per version (this code first) and policy.

    Raises
    ------
    InvalidInputError
        No policy or family, fewer than one seed, or ``baseline`` is not a checkout.
    PlannerError
        valgrind or a C compiler is missing, or a run failed.
    """
    if not policies or not families:
        raise InvalidInputError("name at least one policy and one family")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 1:
        raise InvalidInputError(f"seeds must be an integer of at least 1, got {seeds!r}")
    versions = {"now": Path(__file__).resolve().parents[1]}
    if baseline is not None:
        versions["before"] = baseline_root(baseline, ("planner/stack.py", "benchmarks/"))
    tools = _tools()
    counts = []
    # The worker, the client-request library and callgrind's files live in a folder that is
    # removed when the count ends (also when it fails).
    with tempfile.TemporaryDirectory(prefix="preempt-callgrind-") as folder:
        scratch = Path(folder)
        library = write_worker(scratch, tools[2])
        for version, root in versions.items():
            for policy in policies:
                cycles, total, groups = _count_in(version, root, policy, families, seeds, scratch, library,
                                                  tools, timeout_s)
                counts.append(InstructionCount(version, policy, cycles, total, groups))
    return counts


def _per_cycle(count: InstructionCount, group: str) -> float:
    return count.groups.get(group, 0) / max(count.cycles, 1)


def format_cycle_instructions(counts: Sequence[InstructionCount]) -> str:
    """The counts as a Markdown table, with ratios now / before when a baseline was counted.

    Parameters
    ----------
    counts
        What :func:`count_cycle_instructions` returned.

    Returns
    -------
    str
        Markdown.
    """
    head = "| policy | version | cycles | instructions per cycle [M] | " + " | ".join(
        f"{g} [M]" for g in INSTRUCTION_GROUPS) + " |"
    lines = ["Instructions inside Planner.plan, counted by callgrind (the same, to about a part in a "
             "million, for the same code and inputs, whatever the machine's load).", "", head,
             "|---|---|---:|---:|" + "---:|" * len(INSTRUCTION_GROUPS)]
    for c in counts:
        cells = " | ".join(f"{_per_cycle(c, g) / 1e6:.3f}" for g in INSTRUCTION_GROUPS)
        lines.append(f"| {c.policy} | {c.version} | {c.cycles} | {c.per_cycle / 1e6:.3f} | {cells} |")
    before = {c.policy: c for c in counts if c.version == "before"}
    ratios = []
    for c in counts:
        old = before.get(c.policy)
        if c.version != "now" or old is None:
            continue
        parts = ", ".join(f"{g} {_per_cycle(c, g) / _per_cycle(old, g):.3f}"
                          for g in INSTRUCTION_GROUPS if old.groups.get(g, 0))
        ratios.append(f"- {c.policy}: now / before per cycle {c.per_cycle / old.per_cycle:.3f} ({parts})")
    if ratios:
        lines += ["", *ratios]
    return "\n".join(lines)

"""``bench cycle-instructions``: callgrind's counts inside Planner.plan."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import cycle_instructions as ci
from preempt_base import InvalidInputError, PlannerError

ROOT = Path(__file__).resolve().parents[2]

# The shape of `callgrind_annotate --inclusive=no` output (numbers made up).
ANNOTATED = """\
--------------------------------------------------------------------------------
Ir
--------------------------------------------------------------------------------
1,000,000 (100.0%)  PROGRAM TOTALS

--------------------------------------------------------------------------------
Ir                 file:function
--------------------------------------------------------------------------------
500,000 (50.00%)  ???:QDLDL_Lsolve [/v/osqp/ext_builtin.cpython-311.so]
 50,000 ( 5.00%)  ???:piqp_solve [/v/piqp/piqp_python_avx2.so]
200,000 (20.00%)  ???:ufunc_generic_fastcall [/v/numpy/_core/_multiarray_umath.so]
150,000 (15.00%)  Python/ceval.c:_PyEval_EvalFrameDefault [/py/lib/libpython3.11.so.1.0]
 60,000 ( 6.00%)  ???:mpc_assembly_50 [/root/.cache/preemptive-planner/compiled/v1/cf0d/function.so]
 40,000 ( 4.00%)  ???:memcpy [/usr/lib/x86_64-linux-gnu/libc.so.6]
"""


def test_the_annotation_is_summed_by_group():
    total, groups = ci.parse_callgrind_annotate(ANNOTATED)
    assert total == 1_000_000
    assert groups == {"solver": 550_000, "numpy": 200_000, "python": 150_000, "compiled": 60_000,
                      "other": 40_000}
    assert sum(groups.values()) == total


def test_an_annotation_without_a_total_is_refused():
    with pytest.raises(PlannerError, match="no program total"):
        ci.parse_callgrind_annotate("nothing here\n")


@pytest.mark.parametrize(("path", "group"), [
    ("/x/site-packages/osqp/ext_builtin.cpython-311-x86_64-linux-gnu.so", "solver"),
    ("/x/site-packages/piqp/piqp_python_avx2.cpython-311-x86_64-linux-gnu.so", "solver"),
    ("/x/site-packages/numpy/_core/_multiarray_umath.cpython-311-x86_64-linux-gnu.so", "numpy"),
    ("/x/site-packages/scipy.libs/libscipy_openblas64_-32a4b2a6.so", "numpy"),
    ("/x/lib/libpython3.11.so.1.0", "python"),
    ("/x/site-packages/casadi/libcasadi.so.3.7", "compiled"),
    ("/home/u/.cache/preemptive-planner/compiled/v1/ab/function.so", "compiled"),
    ("/usr/lib/x86_64-linux-gnu/libc.so.6", "other"),
])
def test_objects_fall_in_their_groups(path, group):
    assert ci.group_of_object(path) == group


def test_ratios_are_per_cycle():
    now = ci.InstructionCount("now", "learned", 100, 600, {"solver": 400, "numpy": 200})
    before = ci.InstructionCount("before", "learned", 200, 1600, {"solver": 1200, "numpy": 400})
    text = ci.format_cycle_instructions([now, before])
    # 6 against 8 per cycle; the solver 4 against 6, NumPy 2 against 2
    assert "now / before per cycle 0.750 (solver 0.667, numpy 1.000)" in text
    assert "| learned | now | 100 | 0.000 |" in text


def test_missing_valgrind_is_said_with_the_install_hint(monkeypatch):
    monkeypatch.setattr(ci.shutil, "which", lambda name: None)
    with pytest.raises(PlannerError, match=r"needs valgrind .*apt install valgrind"):
        ci.count_cycle_instructions(["learned"], families=["van-near-uni"])


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"policies": []}, "at least one policy"),
    ({"families": []}, "at least one policy and one family"),
    ({"seeds": 0}, "seeds must be an integer of at least 1"),
    ({"baseline": "/nonexistent/checkout"}, "must be a source folder"),
])
def test_bad_requests_are_refused(kwargs, message):
    request = {"policies": ["learned"], "families": ["van-near-uni"], **kwargs}
    with pytest.raises(InvalidInputError, match=message):
        ci.count_cycle_instructions(**request)


@pytest.mark.skipif(shutil.which("gcc") is None or not Path("/usr/include/valgrind/callgrind.h").is_file(),
                    reason="needs gcc and valgrind's valgrind/callgrind.h (apt install valgrind)")
def test_the_worker_counts_the_planner_calls_of_this_code(tmp_path):
    # Outside valgrind the client request does nothing: the worker runs the closed loop and
    # counts the Planner.plan calls it switched collection around.
    library = ci.write_worker(tmp_path, "gcc")
    done = subprocess.run([sys.executable, str(tmp_path / "worker.py"), str(library), "lane-keeping",
                           "parked-row", "1"], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-500:]
    cycles = json.loads(done.stdout.strip().splitlines()[-1])["cycles"]
    assert cycles > 10


def test_the_command_refuses_unknown_names_and_says_what_is_missing(monkeypatch, capsys):
    from preempt_cli import main

    assert main(["bench", "cycle-instructions", "--families", "nope"]) == 2
    assert "--families: unknown ['nope']" in capsys.readouterr().err
    assert main(["bench", "cycle-instructions", "--policies", "nope"]) == 2
    assert "--policies: unknown ['nope']" in capsys.readouterr().err
    monkeypatch.setattr(ci.shutil, "which", lambda name: None)
    assert main(["bench", "cycle-instructions", "--families", "van-near-uni"]) == 1
    assert "needs valgrind" in capsys.readouterr().err

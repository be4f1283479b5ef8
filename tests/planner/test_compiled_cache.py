"""The per-machine cache of compiled CasADi functions: races, corruption, temporaries, eviction.

Every test that builds uses its own cache folder (``tmp_path``); the rest of the suite shares
the user's cache, so a machine compiles the MPC's functions once.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import planner.compiled_cache as cc
from planner.compiled_cache import CacheSettings, CompiledCache, compiled_function
from preempt_base import InvalidInputError

ROOT = Path(__file__).resolve().parents[2]
needs_compiler = pytest.mark.skipif(cc.find_compiler() is None,
                                    reason=f"needs a C compiler: {cc.INSTALL_HINT}")

# A small function with some arithmetic of every kind the MPC uses (a fold, min/max, a norm);
# built the same way in the test process and in the subprocesses below.
FUNCTION_SOURCE = """
import casadi as ca
x = ca.SX.sym("x", 3)
step = ca.Function("step", [x], [ca.vertcat(ca.sin(x[0]) * x[1], ca.fmax(x[1], x[2]), x[0] + ca.exp(-x[2]))])
z = ca.MX.sym("z", 3)
states = step.mapaccum("fold", 6)(z)
FUNCTION = ca.Function("cache_probe", [z], [states, ca.norm_1(states), ca.mmin(states)])
"""
INPUT = [0.3, -1.2, 2.0]


def _probe() -> ca.Function:
    scope: dict[str, object] = {}
    exec(FUNCTION_SOURCE, scope)  # the same definition the subprocesses build
    function = scope["FUNCTION"]
    assert isinstance(function, ca.Function)
    return function


def _outputs(function: ca.Function) -> list[np.ndarray]:
    return [np.asarray(value) for value in function(INPUT)]


def _entries(directory: Path) -> list[Path]:
    layout = directory / "v1"
    return sorted(p for p in layout.iterdir() if p.is_dir()) if layout.is_dir() else []


def _env(cache: Path, tmp: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT), PREEMPT_CACHE_DIR=str(cache), TMPDIR=str(tmp))
    env.pop(cc.COMPILER_ENV, None)
    return env


CHILD = FUNCTION_SOURCE + """
import json, sys
from planner.compiled_cache import compiled_function
compiled = compiled_function(FUNCTION)
assert compiled is not FUNCTION, "not compiled"
print(json.dumps([[float(v) for v in ca.DM(out).full().ravel()] for out in compiled(INPUT)]))
""".replace("INPUT", repr(INPUT))


@needs_compiler
def test_several_processes_building_at_once_load_the_same_function(tmp_path: Path) -> None:
    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    children = [subprocess.Popen([sys.executable, "-c", CHILD], env=_env(cache, tmp), stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for _ in range(4)]
    results = []
    for child in children:
        out, err = child.communicate(timeout=300)
        assert child.returncode == 0, err
        results.append(json.loads(out))
    assert all(result == results[0] for result in results)
    expected = [out.ravel().tolist() for out in _outputs(_probe())]  # the interpreted function
    np.testing.assert_allclose(np.concatenate(results[0]), np.concatenate(expected), rtol=1e-14)
    assert len(_entries(cache)) == 1
    assert list((cache / "tmp").iterdir()) == []
    assert list(tmp.iterdir()) == []


@needs_compiler
def test_a_process_leaves_nothing_in_the_temp_folder(tmp_path: Path) -> None:
    """The generated C, the compiler's temporaries: all in the cache's own area, then removed."""
    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    done = subprocess.run([sys.executable, "-c", CHILD], env=_env(cache, tmp), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert list(tmp.iterdir()) == []
    assert list((cache / "tmp").iterdir()) == []
    (entry,) = _entries(cache)
    assert sorted(p.name for p in entry.iterdir()) == ["entry.json", "function.so"]


def _replace(path: Path, data: bytes) -> None:
    """A new file at ``path``: the loaded shared object (mapped by this process) is left alone."""
    path.with_suffix(".new").write_bytes(data)
    os.replace(path.with_suffix(".new"), path)


def _corrupt_truncate(entry: Path) -> None:
    library = entry / "function.so"
    _replace(library, library.read_bytes()[:100])


def _corrupt_checksum(entry: Path) -> None:
    meta = json.loads((entry / "entry.json").read_text())
    meta["sha256"] = "0" * 64
    (entry / "entry.json").write_text(json.dumps(meta))


def _corrupt_foreign(entry: Path) -> None:
    meta = json.loads((entry / "entry.json").read_text())
    meta["key"]["casadi"] = "0.0.1"
    (entry / "entry.json").write_text(json.dumps(meta))


def _corrupt_unloadable(entry: Path) -> None:
    """Not a shared object, with a checksum that matches: the load itself fails."""
    import hashlib

    _replace(entry / "function.so", b"not an ELF file")
    meta = json.loads((entry / "entry.json").read_text())
    meta["sha256"] = hashlib.sha256(b"not an ELF file").hexdigest()
    (entry / "entry.json").write_text(json.dumps(meta))


def _corrupt_metadata(entry: Path) -> None:
    (entry / "entry.json").write_text("{torn")


@needs_compiler
@pytest.mark.parametrize("corrupt", [_corrupt_truncate, _corrupt_checksum, _corrupt_foreign,
                                     _corrupt_unloadable, _corrupt_metadata],
                         ids=lambda f: f.__name__.removeprefix("_corrupt_"))
def test_a_corrupt_or_foreign_entry_is_rebuilt(tmp_path: Path, corrupt) -> None:
    """Built, corrupted, then loaded again; a shared object that fails to load by a new process.

    (This process has the good one mapped: loading the same path again would give it back.)
    """
    import hashlib

    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    function = _probe()
    assert CompiledCache(CacheSettings(directory=cache)).function(function) is not None
    (entry,) = _entries(cache)
    corrupt(entry)
    if corrupt is _corrupt_unloadable:
        done = subprocess.run([sys.executable, "-c", CHILD], env=_env(cache, tmp), capture_output=True,
                              text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        got = json.loads(done.stdout)
    else:
        again = CompiledCache(CacheSettings(directory=cache)).function(function)
        assert again is not None
        got = [out.ravel().tolist() for out in _outputs(again)]
    expected = [out.ravel().tolist() for out in _outputs(function)]
    np.testing.assert_allclose(np.concatenate(got), np.concatenate(expected), rtol=1e-14)
    (rebuilt,) = _entries(cache)
    assert rebuilt.name == entry.name
    meta = json.loads((rebuilt / "entry.json").read_text())
    library = (rebuilt / "function.so").read_bytes()
    assert meta["sha256"] == hashlib.sha256(library).hexdigest() and meta["bytes"] == len(library) > 1000
    assert meta["key"]["casadi"] == ca.CasadiMeta.version()
    assert list((cache / "tmp").iterdir()) == []


def _dead_pid() -> int:
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    return child.pid


def test_stale_build_folders_are_removed_and_live_ones_kept(tmp_path: Path) -> None:
    settings = CacheSettings(directory=tmp_path, stale_after_s=60.0)
    tmp = tmp_path / "tmp"
    dead, old, fresh = (tmp / f"build-{_dead_pid()}-x", tmp / f"build-{os.getpid()}-old",
                        tmp / f"build-{os.getpid()}-fresh")
    for folder in (dead, old, fresh):
        folder.mkdir(parents=True)
        (folder / "probe.c").write_text("int x;")
    an_hour_ago = time.time() - 3600
    os.utime(old, (an_hour_ago, an_hour_ago))
    removed = CompiledCache(settings).clear()
    assert removed == 0
    assert sorted(p.name for p in tmp.iterdir()) == [fresh.name]


@needs_compiler
def test_a_build_killed_with_sigkill_is_cleaned_by_the_next_process(tmp_path: Path) -> None:
    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    tmp.mkdir()
    # A function large enough that its compilation is still running when the builder is killed.
    big = ("import casadi as ca\nfrom planner.compiled_cache import compiled_function\n"
           "x = ca.SX.sym('x', 200)\ny = x\nfor k in range(40):\n    y = ca.sin(y) * ca.cos(y[::-1]) + y\n"
           "compiled_function(ca.Function('killed_build', [x], [y]))\n")
    child = subprocess.Popen([sys.executable, "-c", big], env=_env(cache, tmp), start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not list((cache / "tmp").glob(f"build-{child.pid}-*/*.c")):
            assert child.poll() is None and time.monotonic() < deadline, "the build never started"
            time.sleep(0.02)
        os.kill(child.pid, signal.SIGKILL)
        child.wait()
    finally:
        with pytest.raises(ProcessLookupError):  # ends the orphaned compiler too
            while True:
                os.killpg(child.pid, signal.SIGKILL)
                time.sleep(0.05)
    assert list((cache / "tmp").glob(f"build-{child.pid}-*"))  # what a kill -9 leaves
    done = subprocess.run([sys.executable, "-c", CHILD], env=_env(cache, tmp), capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert list((cache / "tmp").iterdir()) == []
    assert list(tmp.iterdir()) == []
    assert [json.loads((e / "entry.json").read_text())["name"] for e in _entries(cache)] == ["cache_probe"]


@needs_compiler
def test_the_least_recently_used_entries_are_evicted_above_the_cap(tmp_path: Path) -> None:
    x = ca.SX.sym("x")
    functions = [ca.Function(f"evict_{k}", [x], [x * (k + 1)]) for k in range(3)]
    probe = CompiledCache(CacheSettings(directory=tmp_path / "probe", flag_sets=(("-O1",),)))
    assert probe.function(functions[0]) is not None
    one_entry = probe.info().total_bytes
    cache = CompiledCache(CacheSettings(directory=tmp_path / "capped", flag_sets=(("-O1",),),
                                        max_bytes=int(2.5 * one_entry)))
    for function in functions[:2]:
        assert cache.function(function) is not None
        time.sleep(0.05)  # distinct last-use times
    assert cache.function(functions[0]) is not None  # used again: evict_1 is now the oldest
    time.sleep(0.05)
    assert cache.function(functions[2]) is not None
    info = cache.info()
    assert info.names == ("evict_0", "evict_2")
    assert info.total_bytes <= info.max_bytes


@needs_compiler
def test_a_compiler_rejecting_the_first_flags_gets_the_next(tmp_path: Path) -> None:
    x = ca.MX.sym("x", 2)
    function = ca.Function("fallback_check", [x], [2.0 * x])
    bad = ("-flag-no-compiler-knows",)
    portable = CompiledCache(CacheSettings(directory=tmp_path, flag_sets=(bad, ("-O1",)))).function(function)
    assert portable is not None and portable.name() == "fallback_check"
    np.testing.assert_allclose(np.asarray(portable([1.0, 2.0])).ravel(), [2.0, 4.0])
    (entry,) = _entries(tmp_path)
    assert json.loads((entry / "entry.json").read_text())["key"]["flags"] == ["-O1"]
    failing = CompiledCache(CacheSettings(directory=tmp_path / "other", flag_sets=(bad,)))
    assert failing.function(function) is None
    assert "flag-no-compiler-knows" in failing.last_error


def test_without_a_compiler_one_warning_per_process_and_the_interpreted_function(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(cc.COMPILER_ENV, "none")
    monkeypatch.setenv(cc.CACHE_DIR_ENV, str(tmp_path))
    monkeypatch.setattr(cc, "_WARNED", False)
    function = _probe()
    with pytest.warns(RuntimeWarning, match=r"no C compiler found.*apt-get install gcc"):
        assert compiled_function(function) is function
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert compiled_function(function) is function  # said once per process
    assert not (tmp_path / "v1").exists()


@pytest.mark.parametrize(("changes", "message"), [
    ({"max_bytes": 0}, "max_bytes must be a positive integer"),
    ({"stale_after_s": -1.0}, "stale_after_s must be a positive number of seconds"),
    ({"compile_timeout_s": 0}, "compile_timeout_s must be a positive number"),
    ({"flag_sets": ()}, "flag_sets must be a non-empty tuple"),
    ({"flag_sets": (["-O2"],)}, "flag_sets must be a non-empty tuple of tuples"),
])
def test_settings_are_validated(tmp_path: Path, changes: dict[str, object], message: str) -> None:
    with pytest.raises(InvalidInputError, match=message):
        CacheSettings(directory=tmp_path, **changes)  # type: ignore[arg-type]


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv(cc.CACHE_DIR_ENV, str(tmp_path / "here"))
    assert cc.default_cache().settings.directory == tmp_path / "here"
    monkeypatch.delenv(cc.CACHE_DIR_ENV)
    import platformdirs

    user = Path(platformdirs.user_cache_dir("preemptive-planner"))
    assert cc.default_cache().settings.directory == user / "compiled"


def test_stored_arrays_are_returned_bit_for_bit_and_a_torn_file_is_recomputed(tmp_path: Path) -> None:
    cache = CompiledCache(CacheSettings(directory=tmp_path))
    values = np.random.default_rng(3).normal(size=(5, 4, 4))
    calls = []

    def compute() -> np.ndarray:
        calls.append(1)
        return values

    first = cache.array("probe", {"a": 1}, compute)
    second = cache.array("probe", {"a": 1}, compute)
    np.testing.assert_array_equal(second, values)
    assert first is values and len(calls) == 1
    (stored,) = (tmp_path / "arrays-v1").iterdir()
    stored.write_bytes(stored.read_bytes()[:50])
    np.testing.assert_array_equal(cache.array("probe", {"a": 1}, compute), values)
    assert len(calls) == 2
    cache.array("probe", {"a": 2}, compute)  # another key, another file
    assert len(calls) == 3 and len(list((tmp_path / "arrays-v1").iterdir())) == 2
    assert list((tmp_path / "tmp").iterdir()) == []


@needs_compiler
def test_the_interpreted_path_plans_what_the_compiled_one_does(monkeypatch: pytest.MonkeyPatch) -> None:
    """Forced to the interpreted functions (no compiler), the MPC's functions and a closed loop agree.

    The compiled side comes from the user's cache (built once per machine).
    """
    import planner.mpc.qp as qp_module
    from benchmarks.solver_timing import benchmark_curvature, hazard_envelope
    from planner import MpcController, MpcSettings
    from vehicle import KinematicBicycle, Plant, PlantSettings, VehicleParams

    params, settings = VehicleParams(), MpcSettings(horizon_steps=15)

    def build() -> MpcController:
        for cache in ("_ASSEMBLY_CACHE", "_CONSISTENCY_CACHE", "_CORRIDOR_CACHE", "_SPEED_CHECK_CACHE"):
            monkeypatch.setattr(qp_module, cache, {})  # no function built before is reused
        return MpcController(params, settings)

    compiled = build()
    monkeypatch.setenv(cc.COMPILER_ENV, "none")
    monkeypatch.setattr(cc, "_WARNED", False)
    with pytest.warns(RuntimeWarning, match="no C compiler found"):
        interpreted = build()
    assert compiled.qp._assembly.class_name() == "External"
    assert interpreted.qp._assembly.class_name() != "External"
    rng = np.random.default_rng(5)
    for name in ("_assembly", "_consistency"):
        left, right = getattr(compiled.qp, name), getattr(interpreted.qp, name)
        inputs = [rng.normal(size=left.size1_in(i)) for i in range(left.n_in())]
        for a, b in zip(left(*inputs) if left.n_out() > 1 else [left(*inputs)],
                        right(*inputs) if right.n_out() > 1 else [right(*inputs)], strict=True):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)
    envelope = hazard_envelope()
    plants = [Plant(KinematicBicycle(params), np.array([0.0, 0.2, 0.0, 11.0, 0.0]), PlantSettings(dt_s=0.1))
              for _ in range(2)]
    for _ in range(15):
        plans = [mpc.solve(plant.state.copy(), envelope, benchmark_curvature, 12.0)
                 for mpc, plant in zip((compiled, interpreted), plants, strict=True)]
        np.testing.assert_allclose(plans[0].states, plans[1].states, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(plans[0].inputs, plans[1].inputs, rtol=1e-7, atol=1e-7)
        for plan, plant in zip(plans, plants, strict=True):
            plant.step(plan.first_input)


def test_the_files_earlier_versions_left_in_the_temp_folder_are_removed_when_old(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    system_tmp = tmp_path / "system-tmp"
    legacy = system_tmp / "preempt-jit"
    legacy.mkdir(parents=True)
    old, recent = legacy / "mpc_assembly_50_abc.so", legacy / "mpc_assembly_50_def.c"
    for path in (old, recent):
        path.write_text("x")
    a_day_ago = time.time() - 86400
    os.utime(old, (a_day_ago, a_day_ago))
    monkeypatch.setattr(cc.tempfile, "tempdir", str(system_tmp))
    CompiledCache(CacheSettings(directory=tmp_path / "cache"))._prepare()
    assert sorted(p.name for p in legacy.iterdir()) == [recent.name]
    os.utime(recent, (a_day_ago, a_day_ago))
    CompiledCache(CacheSettings(directory=tmp_path / "cache"))._prepare()
    assert not legacy.exists()


@needs_compiler
def test_an_unwritable_cache_folder_warns_once_and_keeps_the_interpreted_function(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    (tmp_path / "file").write_text("not a folder")
    monkeypatch.setenv(cc.CACHE_DIR_ENV, str(tmp_path / "file" / "cache"))
    monkeypatch.setattr(cc, "_WARNED", False)
    function = _probe()
    with pytest.warns(RuntimeWarning, match=r"cannot write the compiled-code cache .*PREEMPT_CACHE_DIR"):
        assert compiled_function(function) is function

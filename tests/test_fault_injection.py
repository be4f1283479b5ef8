"""Fault injection: kill -9 at random points of study, train and a sweep, a full disk, a read-only
folder. Each fault leaves either the previous state or the complete new one, and the command
reports the project's error with the path (exit code 1)."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import read_records, run_sweep
from constraints import ScenarioModelSet
from preempt_cli import EXIT_FAILURE, main
from study import load_demonstrations, run_study

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
RNG = random.Random(20261215)  # the "random points" are drawn once, reproducibly


def _kill_after(command: list[str], delay_s: float, cwd: Path) -> int | None:
    """Start ``command``, SIGKILL it after ``delay_s`` unless it finished; its return code or None."""
    proc = subprocess.Popen(command, env=ENV, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        return proc.wait(timeout=delay_s)
    except subprocess.TimeoutExpired:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        return None


def _visible(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if not p.name.startswith(".")}


@pytest.fixture(scope="module")
def previous_study(tmp_path_factory):
    return run_study(tmp_path_factory.mktemp("prev") / "data", n_drivers=2, seed=0).path


@pytest.mark.parametrize("delay_s", sorted(RNG.uniform(0.3, 6.0) for _ in range(3)))
def test_kill_9_during_study(previous_study, tmp_path, delay_s):
    import shutil

    out = tmp_path / "data"
    shutil.copytree(previous_study, out)
    before = (out / "manifest.json").read_bytes()
    code = _kill_after([sys.executable, "-m", "preempt_cli", "study", "--out", str(out), "--drivers", "2",
                        "--seed", "1", "--overwrite", "--no-progress"], delay_s, tmp_path)
    data = load_demonstrations(out)  # complete, whichever it is: checksums verified
    seed = data.manifest["population"]["seed"]
    if code is None:
        assert seed in (0, 1)
        if seed == 0:
            assert (out / "manifest.json").read_bytes() == before
    else:
        assert code == 0 and seed == 1
    assert _visible(tmp_path) == {"data"}
    # the next run cleans what the killed one left behind
    assert main(["study", "--out", str(out), "--drivers", "1", "--overwrite", "--quiet"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data"]


@pytest.mark.parametrize("delay_s", sorted(RNG.uniform(0.2, 3.0) for _ in range(3)))
def test_kill_9_during_train(previous_study, tmp_path, delay_s):
    models = tmp_path / "models.json"
    assert main(["train", str(previous_study), "--out", str(models), "--quiet"]) == 0
    previous = models.read_bytes()
    code = _kill_after([sys.executable, "-m", "preempt_cli", "train", str(previous_study), "--out",
                        str(models),
                        "--overwrite", "--lateral-tolerance", "0.08", "--no-progress"], delay_s, tmp_path)
    loaded = ScenarioModelSet.load(models)  # never truncated
    tolerance = loaded.metadata["settings"]["keyframes"]["lateral_tolerance_m"]
    if code is None and tolerance == 0.05:
        assert models.read_bytes() == previous
    else:
        assert tolerance == 0.08
    assert _visible(tmp_path) == {"models.json"}


@pytest.mark.parametrize(("delay_s", "workers"), [(RNG.uniform(1.0, 4.0), 1), (RNG.uniform(1.5, 5.0), 2)])
def test_kill_9_during_a_sweep_then_resume(tmp_path, delay_s, workers):
    out = tmp_path / "episodes.jsonl"
    script = ("from benchmarks import run_sweep\n"
              "from tests.benchmarks.test_sweep_faults import _specs, slow_episode\n"
              "if __name__ == '__main__':\n"
              f"    run_sweep(_specs(60), {str(out)!r}, slow_episode, workers={workers}, progress=False,\n"
              "              settings={'latency_s': 0.3})\n")
    _kill_after([sys.executable, "-c", script], delay_s, tmp_path)
    from tests.benchmarks.test_sweep_faults import _specs, toy_episode

    lines = out.read_bytes().splitlines(keepends=True) if out.exists() else []
    for line in lines[:-1]:
        json.loads(line)  # only the last line may be torn
    summary = run_sweep(_specs(60), out, toy_episode, workers=1, progress=False, settings={"latency_s": 0.3})
    keys = [r["key"] for r in read_records(out)]
    assert sorted(keys) == sorted(s.key for s in _specs(60)) and len(set(keys)) == 60
    assert summary.n_quarantined == 0 and summary.n_run + summary.n_skipped == 60


@contextlib.contextmanager
def _small_tmpfs(where: Path, size: str, read_only: bool = False):
    where.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                             capture_output=True, check=False).returncode == 0
    try:
        yield mounted
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(where)], check=False)


def test_full_disk_with_a_patched_writer(previous_study, tmp_path, monkeypatch, capsys):
    def full(*_args, **_kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr("study.demonstrations._write_synced", full)
    out = tmp_path / "data"
    assert main(["study", "--out", str(out), "--drivers", "1", "--no-progress"]) == EXIT_FAILURE
    assert f"cannot write {out}: no space left on the device" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # no partial dataset, no temporaries


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="mounts a tmpfs")
def test_full_disk_on_a_small_tmpfs(previous_study, tmp_path, capsys):
    disk = tmp_path / "disk"
    with _small_tmpfs(disk, "96k") as mounted:
        if not mounted:
            pytest.skip("cannot mount a tmpfs here (needs root)")
        (disk / "models.json").write_text("previous")
        out = disk / "data"
        assert main(["study", "--out", str(out), "--drivers", "2", "--no-progress"]) == EXIT_FAILURE
        assert "no space left on the device" in capsys.readouterr().err
        assert _visible(disk) == {"models.json"}
        assert main(["train", str(previous_study), "--out", str(disk / "models.json"), "--overwrite",
                     "--no-progress"]) in (0, EXIT_FAILURE)
        text = (disk / "models.json").read_text()
        assert text == "previous" or ScenarioModelSet.load(disk / "models.json")


@pytest.mark.parametrize("argv", [
    ["study", "--out", "{ro}/data", "--drivers", "1"],
    ["train", "{data}", "--out", "{ro}/m.json"],
    ["drive", "--scenario", "van-near-uni", "--out", "{ro}/d"],
    ["envelope", "--scenario", "van-near-uni", "--out", "{ro}/e.png"],
    ["bench", "closed-loop", "--out", "{ro}/b", "--episodes", "1"],
])
def test_read_only_folder_is_refused_before_any_work(previous_study, tmp_path, capsys, argv):
    read_only = tmp_path / "ro"
    if os.geteuid() == 0:
        context = _small_tmpfs(read_only, "64k", read_only=True)
    else:
        read_only.mkdir()
        read_only.chmod(0o555)
        context = contextlib.nullcontext(True)
    with context as ready:
        if not ready:
            pytest.skip("root without mount: cannot make a read-only folder")
        code = main([a.format(ro=read_only, data=previous_study) for a in argv])
        err = capsys.readouterr().err
        assert code == EXIT_FAILURE, err
        assert f"cannot write {read_only}/" in err and ("read-only" in err or "permission denied" in err)
        assert list(read_only.iterdir()) == []

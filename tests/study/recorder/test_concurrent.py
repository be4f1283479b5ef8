"""Recording sessions and merges that run at the same time, or into each other's folders:
nothing recorded is lost, nothing merged twice, nothing deleted that the command did not write."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import tests.study.recorder.conftest  # noqa: F401  (headless SDL; skips without pygame)
from study import load_demonstrations

ROOT = Path(__file__).resolve().parents[3]
ENV = {
    **os.environ,
    "PYTHONPATH": str(ROOT),
    "SDL_VIDEODRIVER": "dummy",
    "SDL_AUDIODRIVER": "dummy",
    "PYGAME_HIDE_SUPPORT_PROMPT": "1",
}


def record_args(out: Path, participant: str) -> list[str]:
    """A headless scripted session: a simulated driver at the wheel, unpaced, a small window."""
    return [
        "record", "--input", "script:simulated", "--fast", "--no-pilot", "--scenarios", "van-near-uni",
        "--width", "160", "--height", "90", "--out", str(out), "--participant", participant,
        "--years", "3", "--hours-per-week", "4",
    ]


def run_cli(args: list[str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "preempt_cli", *args], env=ENV, capture_output=True,
                          text=True, timeout=300)


# A session that stops at the start of its first run until its stdin says "go": the test
# starts the second session while the first one is certainly in the middle of its own.
HELD_SESSION = textwrap.dedent("""
    import sys
    import preempt_cli
    from study.recorder.window import SimulatorWindow

    drive = SimulatorWindow.drive

    def held(self, *args, **kwargs):
        print("driving", flush=True)
        sys.stdin.readline()
        return drive(self, *args, **kwargs)

    SimulatorWindow.drive = held
    sys.exit(preempt_cli.main(sys.argv[1:]))
""")


def test_a_second_session_into_a_folder_being_recorded_is_refused_and_no_run_is_lost(tmp_path):
    out = tmp_path / "r4"
    first = subprocess.Popen(
        [sys.executable, "-c", HELD_SESSION, *record_args(out, "P10")],
        env=ENV, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        assert first.stdout.readline().strip() == "driving", first.stderr.read()
        second = run_cli(record_args(out, "P11"))
        assert second.returncode == 1, second
        assert "being written by another process" in second.stderr
        first.stdin.write("go\n")
        first.stdin.flush()
        stdout, stderr = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
            first.wait()
    assert first.returncode == 0, stderr
    assert "1 runs recorded" in stdout
    # Once the first session has ended, the second participant records into the same folder.
    again = run_cli(record_args(out, "P11"))
    assert again.returncode == 0, again.stderr
    data = load_demonstrations(out)
    drivers = {d["participant"]: d for d in data.manifest["population"]["drivers"]}
    assert {name: d["status"] for name, d in drivers.items()} == {"P10": "complete", "P11": "complete"}
    runs_of = {name: sorted(r.scenario for r in data.runs if r.driver_id == d["driver_id"])
               for name, d in drivers.items()}
    assert runs_of == {"P10": ["van-near-uni"], "P11": ["van-near-uni"]}


@pytest.fixture(scope="module")
def sessions(tmp_path_factory) -> dict[str, Path]:
    """Three recorded folders: r1 (P01, P02), r2 (P02 again) and r3 (P03), one run each."""
    from study import StudyProtocol
    from study.recorder import (
        ParticipantForm,
        SessionSettings,
        SimulatedDriverSource,
        SimulatorWindow,
        ViewSettings,
        WindowSettings,
        run_session,
    )

    root = tmp_path_factory.mktemp("sessions")
    settings = SessionSettings(StudyProtocol(scenario_names=("van-near-uni",)), seed=0, pilot=False)
    window = SimulatorWindow(WindowSettings(ViewSettings(160, 90), realtime=False, interactive=False))
    try:
        for k, (folder, name) in enumerate((("r1", "P01"), ("r1", "P02"), ("r2", "P02"), ("r3", "P03"))):
            run_session(window, SimulatedDriverSource(seed=k), root / folder, ParticipantForm(name, 3, 4),
                        settings)
    finally:
        window.close()
    return {name: root / name for name in ("r1", "r2", "r3")}


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize(
    ("sources", "message"),
    [
        (["r1", "r1"], "r1 is the same dataset as .*r1"),
        (["r1", "copy"], "copy is the same dataset as .*r1 .*identical runs"),
        (["r3", "r1", "r2"], r"participant ids appear in more than one dataset: 'P02' \(.*r1 and .*r2\)"),
    ],
)
def test_merging_the_same_people_twice_is_refused_naming_them(tmp_path, sessions, sources, message):
    import re
    import shutil

    shutil.copytree(sessions["r1"], tmp_path / "copy")
    folders = {**sessions, "copy": tmp_path / "copy"}
    merged = tmp_path / "m"
    done = run_cli(["record", "--merge", *(str(folders[s]) for s in sources), "--out", str(merged)])
    assert done.returncode == 2, done
    assert re.search(message, done.stderr), done.stderr
    assert not merged.exists()


def test_no_output_inside_a_source_and_no_dataset_deleted_by_a_later_session(tmp_path, sessions):
    import shutil

    r1, r3 = tmp_path / "r1", tmp_path / "r3"
    shutil.copytree(sessions["r1"], r1)
    shutil.copytree(sessions["r3"], r3)
    before = snapshot(r1)
    for out, message in ((r1 / "inside", "must not lie inside its source"),
                         (tmp_path, "lies inside the merged dataset")):
        done = run_cli(["record", "--merge", str(r1), str(r3), "--out", str(out), "--overwrite"])
        assert done.returncode == 2 and message in done.stderr, done
    assert snapshot(r1) == before and not (r1 / "inside").exists()

    # A dataset someone put inside r1 anyway (as the merge used to): a new session into r1 is
    # refused before it drives, and neither r1 nor the dataset inside it loses anything.
    shutil.copytree(r3, r1 / "inside")
    before = snapshot(r1)
    done = run_cli(record_args(r1, "P04"))
    assert done.returncode == 2, done
    assert "holds inside, which the dataset writer did not write" in done.stderr
    assert snapshot(r1) == before
    assert len(load_demonstrations(r1 / "inside").runs) == 1

    # The same for a picture of the view asked inside the folder the session rewrites.
    done = run_cli([*record_args(r3, "P04"), "--screenshot", str(r3 / "view.png")])
    assert done.returncode == 2 and "lies inside --out" in done.stderr, done

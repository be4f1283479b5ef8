"""Recording sessions and merges that run at the same time, or into each other's folders:
nothing recorded is lost, nothing merged twice, nothing deleted that the command did not write."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import tests.scenarios.recorder.conftest  # noqa: F401  (headless SDL; skips without pygame)
from scenarios import load_demonstrations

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
    return subprocess.run([sys.executable, "-m", "cli", *args], env=ENV, capture_output=True, text=True,
                          timeout=300)


# A session that stops at the start of its first run until its stdin says "go": the test
# starts the second session while the first one is certainly in the middle of its own.
HELD_SESSION = textwrap.dedent("""
    import sys
    import cli
    from scenarios.recorder.window import SimulatorWindow

    drive = SimulatorWindow.drive

    def held(self, *args, **kwargs):
        print("driving", flush=True)
        sys.stdin.readline()
        return drive(self, *args, **kwargs)

    SimulatorWindow.drive = held
    sys.exit(cli.main(sys.argv[1:]))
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

"""Item 5 of the robustness issue: no partial outputs (a 0-byte GIF, a report folder without
table1.md) and file-system failures as the project's error with the path."""

from __future__ import annotations

import errno

import pytest

from benchmarks.closed_loop import run_episode
from benchmarks.plots import animate_episode, plot_episode
from benchmarks.policies import make_policy
from preempt_base import OutputError
from preempt_cli import EXIT_FAILURE, main
from scenarios import study_scenario

SPEC = study_scenario("van-near-uni")


@pytest.fixture(scope="module")
def log():
    return run_episode(SPEC, make_policy("lane-keeping"), 0)


def test_a_gif_writer_that_dies_leaves_no_gif(log, tmp_path, monkeypatch):
    from benchmarks.gif import StreamingGifWriter

    def die(self):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(StreamingGifWriter, "finish", die)
    with pytest.raises(OutputError, match=r"episode\.gif: no space left on the device"):
        animate_episode(log, SPEC, tmp_path / "episode.gif")
    assert list(tmp_path.iterdir()) == []


def test_a_png_on_a_full_disk(log, tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(Figure, "savefig", full)
    with pytest.raises(OutputError, match=r"episode\.png: no space left"):
        plot_episode(log, SPEC, tmp_path / "episode.png")
    assert list(tmp_path.iterdir()) == []


def test_drive_on_a_full_disk_is_exit_1_with_the_path(tmp_path, monkeypatch, capsys):
    from benchmarks.gif import StreamingGifWriter

    def die(self):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(StreamingGifWriter, "finish", die)
    out = tmp_path / "d"
    assert main(["drive", "--scenario", "van-near-uni", "--policy", "lane-keeping", "--out", str(out),
                 "--no-progress"]) == EXIT_FAILURE
    assert f"cannot write {out / 'episode.gif'}: no space left on the device" in capsys.readouterr().err
    # The run is built in a temporary folder: a failure leaves no --out and no temporary beside it.
    assert not out.exists()
    assert not [p for p in tmp_path.iterdir() if ".partial" in p.name]

"""The episode GIF of a long scenario: frames capped, streamed to the file, memory bounded."""

from __future__ import annotations

import tracemalloc
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from tests.conftest import require_extra

pytestmark = require_extra("matplotlib", "PIL")

SPEC_NAME = "van-near-uni"


@pytest.fixture(scope="module")
def spec():
    from scenarios import study_scenario

    return study_scenario(SPEC_NAME)


@pytest.fixture(scope="module")
def long_log(spec):
    """A 600 s episode: a real 18 s run of the street stretched to a crawl (6,000 steps), with
    its objects on every step."""
    from benchmarks.closed_loop import ClosedLoopSettings, run_episode
    from benchmarks.policies import make_policy

    short = run_episode(spec, make_policy("human"), 3, ClosedLoopSettings())
    n = 6000
    old = np.minimum((np.arange(n) * short.n_steps) // n, short.n_steps - 1)
    rows = [np.flatnonzero(short.objects["step"] == k) for k in old]
    take = np.concatenate(rows)
    objects = {name: column[take] for name, column in short.objects.items()}
    objects["step"] = np.repeat(np.arange(n), [r.size for r in rows])
    return replace(short, times_s=np.arange(n) * 0.1, ego_states=short.ego_states[old],
                   ego_frenet=short.ego_frenet[old], applied_inputs=short.applied_inputs[old],
                   envelope_bounds=short.envelope_bounds[old], cycle_times_s=short.cycle_times_s[old],
                   fallback_flags=short.fallback_flags[old], objects=objects)


def gif_frames(path: Path) -> int:
    from PIL import GifImagePlugin, Image

    with Image.open(path) as gif:
        assert isinstance(gif, GifImagePlugin.GifImageFile)
        return gif.n_frames


@pytest.mark.parametrize("cap", [5, 12])
def test_a_long_episode_is_subsampled_to_the_frame_cap_with_progress(long_log, spec, tmp_path, cap):
    from benchmarks.plots import animate_episode

    calls: list[tuple[int, int]] = []
    path = animate_episode(long_log, spec, tmp_path / "long.gif", max_frames=cap,
                           progress=lambda k, n: calls.append((k, n)))
    assert long_log.times_s[-1] == pytest.approx(599.9)
    frames = gif_frames(path)
    assert cap - 1 <= frames <= cap
    assert calls == [(k, frames) for k in range(frames)]


def test_memory_does_not_grow_with_the_frames(long_log, spec, tmp_path):
    """Four times the frames, the same peak: the frames are written as drawn, not collected (the
    writer used before kept each as a 630 kB RGBA buffer: 16 frames would add 10 MB)."""
    from benchmarks.plots import animate_episode

    peaks = {}
    for cap in (4, 16):
        tracemalloc.start()
        animate_episode(long_log, spec, tmp_path / f"{cap}.gif", max_frames=cap)
        peaks[cap] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert gif_frames(tmp_path / f"{cap}.gif") == cap
    assert peaks[16] - peaks[4] < 1.5e6, peaks


def test_the_streamed_frames_match_matplotlibs_pillow_writer(tmp_path):
    """The same animation through matplotlib's own GIF writer (the reference) and the streaming
    one: the same number of frames, the same pictures up to palette rounding."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from PIL import Image

    from benchmarks.gif import StreamingGifWriter

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.set_xlim(0, 6)
    ax.set_ylim(-1.2, 1.2)
    (line,) = ax.plot([], [], "tab:blue", lw=2)
    (dot,) = ax.plot([], [], "mo", ms=8)
    x = np.linspace(0, 6, 200)

    def draw(k: int):
        line.set_data(x, np.sin(x + 0.4 * k))
        dot.set_data([k], [0.0])
        return line, dot

    try:
        for name, writer in (("reference", PillowWriter(fps=5)), ("streamed", StreamingGifWriter(fps=5))):
            FuncAnimation(fig, draw, frames=range(6), cache_frame_data=False).save(
                tmp_path / f"{name}.gif", writer=writer, dpi=60)
    finally:
        plt.close(fig)
    pictures = {}
    for name in ("reference", "streamed"):
        with Image.open(tmp_path / f"{name}.gif") as gif:
            assert gif.info["duration"] == 200 and gif.info["loop"] == 0
            pictures[name] = []
            for k in range(gif.n_frames):
                gif.seek(k)
                pictures[name].append(np.asarray(gif.convert("RGB"), dtype=float))
    assert len(pictures["streamed"]) == len(pictures["reference"]) == 6
    for ours, theirs in zip(pictures["streamed"], pictures["reference"], strict=True):
        assert ours.shape == theirs.shape
        assert np.mean(np.abs(ours - theirs)) < 0.5  # of 255: palette rounding only

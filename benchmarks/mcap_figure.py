"""A PNG of an episode drawn from its MCAP file's own messages (what Foxglove would show).

Only the file is read (:func:`benchmarks.episode_mcap.read_episode_mcap`), never the episode:
the figure shows what the file holds. The upper panels are the scene from above at two samples,
a second before a hidden road user is seen and when it is (the road, the driver's visible area,
every road user's box with the hidden ones in magenta, the ego box, the cycle's plan and the
envelope's corridor edges); the two below are the ``/ego/state`` channel over time: speed
against the envelope's speed bound, and the lateral offset between the corridor's edges.

Run as ``python -m benchmarks.mcap_figure EPISODE.mcap OUT.png [--time T] [--overwrite]``
(matplotlib: the extra ``plot``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.episode_mcap import McapMessage, read_episode_mcap
from benchmarks.plots import _pyplot, _save
from preempt_base import InvalidInputError, PlannerError
from preempt_base.atomic import check_output
from preempt_base.validation import require_range

__all__ = ["main", "plot_episode_mcap"]

_WINDOW_M = (-25.0, 45.0)
"""What the scene panel shows around the ego along its heading [m] (behind, ahead)."""


def _at(messages: list[McapMessage], topic: str, t_ns: int) -> McapMessage | None:
    """The last message of ``topic`` logged at or before ``t_ns``."""
    found = None
    for message in messages:
        if message.topic == topic and message.log_time_ns <= t_ns:
            found = message
    return found


def _rgba(colour: object) -> tuple[float, float, float, float]:
    return (colour.r, colour.g, colour.b, colour.a)  # type: ignore[attr-defined]


def _xy(points: Sequence[object]) -> np.ndarray:
    return np.array([[p.x, p.y] for p in points])  # type: ignore[attr-defined]


def _box_corners(cube: object) -> np.ndarray:
    """The four corners of a yaw-only cube primitive, world frame [m]."""
    pose, size = cube.pose, cube.size  # type: ignore[attr-defined]
    yaw = 2.0 * np.arctan2(pose.orientation.z, pose.orientation.w)
    half = 0.5 * np.array([[-size.x, -size.y], [size.x, -size.y], [size.x, size.y], [-size.x, size.y]])
    rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    return half @ rotation.T + np.array([pose.position.x, pose.position.y])


_SCENE_TOPICS = ("/ego/pose", "/ego/footprint", "/road_users", "/planner/trajectory", "/planner/envelope",
                 "/visibility")
"""What a scene panel draws besides the road, all logged at every sample."""


def _draw_scene(scene: Any, mcap_path: str | Path, time_s: float) -> None:
    """The scene from above at ``time_s``, from the messages of that sample and the road's."""
    t_ns = round(time_s * 1e9)
    messages = read_episode_mcap(mcap_path, ["/road"]) + read_episode_mcap(
        mcap_path, _SCENE_TOPICS, start_ns=t_ns, end_ns=t_ns + 1)
    ego = _at(messages, "/ego/pose", t_ns)
    if ego is None:
        raise InvalidInputError(f"{mcap_path}: no /ego/pose message at {time_s:g} s")
    pose = ego.message.pose  # type: ignore[attr-defined]
    heading = 2.0 * np.arctan2(pose.orientation.z, pose.orientation.w)

    def lines(topic: str, width: float, label: str | None = None) -> None:
        update = _at(messages, topic, t_ns)
        entities = update.message.entities if update is not None else []  # type: ignore[attr-defined]
        for i, line in enumerate(line for entity in entities for line in entity.lines):
            xy = _xy(line.points)
            if line.type == 1:  # LINE_LOOP: close it
                xy = np.vstack([xy, xy[:1]])
            scene.plot(xy[:, 0], xy[:, 1], color=_rgba(line.color)[:3], lw=width,
                       label=label if i == 0 else None)

    lines("/road", 1.0)
    area = _at(messages, "/visibility", t_ns)
    if area is not None:
        from matplotlib.collections import PolyCollection

        for triangles in area.message.entities[0].triangles:  # type: ignore[attr-defined]
            corners = _xy(triangles.points)[list(triangles.indices)].reshape(-1, 3, 2)
            scene.add_collection(PolyCollection(list(corners), facecolors=[(0.2, 0.8, 0.3, 0.18)],
                                                edgecolors="none", linewidths=0))
        scene.fill([], [], color=(0.2, 0.8, 0.3), alpha=0.3, label="visible area")
    labelled: set[str] = set()
    users = _at(messages, "/road_users", t_ns)
    for entity in users.message.entities if users is not None else []:  # type: ignore[attr-defined]
        meta = {kv.key: kv.value for kv in entity.metadata}
        label = f"{meta['kind']} ({'seen' if meta['visible'] == 'true' else 'hidden'})"
        corners = _box_corners(entity.cubes[0])
        scene.fill(corners[:, 0], corners[:, 1], color=_rgba(entity.cubes[0].color),
                   label=None if label in labelled else label)
        labelled.add(label)
    box = _at(messages, "/ego/footprint", t_ns)
    if box is not None:
        cube = box.message.entities[0].cubes[0]  # type: ignore[attr-defined]
        corners = _box_corners(cube)
        scene.fill(corners[:, 0], corners[:, 1], color=_rgba(cube.color), label="ego")
    lines("/planner/envelope", 1.6, "envelope corridor edges")
    plan = _at(messages, "/planner/trajectory", t_ns)
    if plan is not None:
        xy = np.array([[p.position.x, p.position.y] for p in plan.message.poses])  # type: ignore[attr-defined]
        scene.plot(xy[:, 0], xy[:, 1], color="tab:blue", lw=2.0, ls="--", label="MPC plan")
    # A window ahead of the car, long along the axis it mostly drives along, at equal scale.
    ahead = 0.5 * (_WINDOW_M[0] + _WINDOW_M[1])
    centre = (pose.position.x + ahead * np.cos(heading), pose.position.y + ahead * np.sin(heading))
    half = (0.5 * (_WINDOW_M[1] - _WINDOW_M[0]), 10.0)
    half = half if abs(np.cos(heading)) >= abs(np.sin(heading)) else half[::-1]
    scene.set_xlim(centre[0] - half[0], centre[0] + half[0])
    scene.set_ylim(centre[1] - half[1], centre[1] + half[1])
    scene.set_aspect("equal")
    scene.set_ylabel("y [m] (north)")
    scene.set_title(f"t = {time_s:.1f} s", fontsize=10)
    scene.legend(loc="upper left", fontsize=7, ncol=4)


def _first_sighting_s(messages: list[McapMessage]) -> float | None:
    """When a road user hidden at an earlier sample is first seen [s] (None: never)."""
    hidden: set[str] = set()
    for update in (m for m in messages if m.topic == "/road_users"):
        entities = update.message.entities  # type: ignore[attr-defined]
        seen_now = {e.id for e in entities
                    if {kv.key: kv.value for kv in e.metadata}.get("visible") == "true"}
        if hidden & seen_now:
            return update.log_time_ns * 1e-9
        hidden |= {e.id for e in entities} - seen_now
    return None


def plot_episode_mcap(mcap_path: str | Path, png_path: str | Path, time_s: float | None = None,
                      before_s: float = 1.0) -> Path:
    """Draw the episode in ``mcap_path`` around ``time_s`` into ``png_path`` (atomically).

    Parameters
    ----------
    mcap_path
        An episode's MCAP file (``preempt drive --format mcap``).
    png_path
        The PNG to write.
    time_s
        The sample the lower scene panel shows [s]; None takes the first at which a road user
        is seen that was hidden before (else the middle of the episode).
    before_s
        How long before ``time_s`` the upper scene panel is [s], in (0, 60]; it is left out
        when that is before the start.

    Returns
    -------
    Path
        ``png_path``.

    Raises
    ------
    InvalidInputError
        The file holds no ``/ego/state`` messages, or ``time_s`` lies outside the episode.
    PlannerError
        matplotlib, or the extra ``mcap``, is not installed.
    """
    require_range("before_s", before_s, 0.0, 60.0, unit="s")
    states = read_episode_mcap(mcap_path, ["/ego/state"])
    if not states:
        raise InvalidInputError(f"{mcap_path}: no /ego/state messages: not an episode's MCAP file")
    t = np.array([m.log_time_ns for m in states]) * 1e-9
    if time_s is None:
        sighting = _first_sighting_s(read_episode_mcap(mcap_path, ["/road_users"]))
        time_s = float(t[len(t) // 2]) if sighting is None else sighting
    if not t[0] <= time_s <= t[-1]:
        raise InvalidInputError(f"time_s must lie in [{t[0]:g}, {t[-1]:g}] s (the episode), got {time_s:g} s")
    moments = [float(t[np.searchsorted(t, m + 1e-9) - 1]) for m in (time_s - before_s, time_s) if m >= t[0]]
    plt = _pyplot()
    fig, axes = plt.subplots(len(moments) + 2, 1, figsize=(9.0, 3.4 * len(moments) + 5.2),
                             height_ratios=[1.5] * len(moments) + [1.0, 1.0])
    for ax, moment in zip(axes, moments, strict=False):
        _draw_scene(ax, mcap_path, moment)
    axes[len(moments) - 1].set_xlabel("x [m] (east)")
    fig.suptitle(f"{Path(mcap_path).name}, drawn from its own messages")
    speed, lateral = axes[-2], axes[-1]

    def series(name: str) -> np.ndarray:
        return np.array([np.nan if m.message[name] is None else m.message[name]  # type: ignore[index]
                         for m in states], dtype=float)

    speed.plot(t, series("speed_mps"), label="speed")
    speed.plot(t, series("envelope_speed_upper_mps"), color="tab:purple", ls="--",
               label="envelope speed bound")
    speed.set_ylabel("speed [m/s]")
    lateral.plot(t, series("d_m"), label="rear axle d")
    lateral.plot(t, series("envelope_lower_m"), color="tab:red", ls="--", label="corridor right edge")
    lateral.plot(t, series("envelope_upper_m"), color="tab:purple", ls="--", label="corridor left edge")
    lateral.set_ylabel("lateral offset d [m]")
    lateral.set_xlabel("t [s] (/ego/state)")
    for ax in (speed, lateral):
        for moment in moments:
            ax.axvline(moment, color="0.5", lw=0.8)
        ax.legend(loc="lower left", fontsize=7)
        ax.grid(alpha=0.3)
    return _save(fig, png_path)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m benchmarks.mcap_figure EPISODE.mcap OUT.png [--time T] [--overwrite]``.

    Parameters
    ----------
    argv
        The arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 2 for bad input (an existing PNG without ``--overwrite``), 1 for a run-time failure.
    """
    parser = argparse.ArgumentParser(prog="python -m benchmarks.mcap_figure",
                                     description="A PNG of an episode from its MCAP file's messages.")
    parser.add_argument("mcap", help="an episode's MCAP file")
    parser.add_argument("png", help="the PNG to write")
    parser.add_argument("--time", type=float, default=None,
                        help="sample the scene shows [s] (default: when a hidden road user is first seen)")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing PNG")
    args = parser.parse_args(argv)
    try:
        check_output(args.png, overwrite=args.overwrite, kind="file", flag="PNG")
        path = plot_episode_mcap(args.mcap, args.png, args.time)
    except InvalidInputError as error:
        print(f"mcap_figure: {error}", file=sys.stderr)
        return 2
    except (PlannerError, OSError) as error:
        print(f"mcap_figure: {error}", file=sys.stderr)
        return 1
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Import recorded drives from ROS 1 (``.bag``) and ROS 2 bags into the demonstration schema.

The ego comes from a ``nav_msgs/msg/Odometry`` topic (position, orientation, forward speed),
the hazard from a ``geometry_msgs/msg/PoseStamped`` or ``nav_msgs/msg/Odometry`` topic (its
first message), and optionally a pedestrian from a pose or odometry topic; topic names are
configurable. The ego is resampled to 10 Hz by linear interpolation (heading unwrapped) and
converted to the road frame of the given scenario; the hazard's size, kind, closeness and side
are taken from the scenario's hazard nearest to the recorded hazard position.

Requires the ``rosbags`` package (``pip install "preemptive-planner[ros]"``).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from preempt_base import InvalidInputError, ModelFileError
from scenarios.documents import read_document
from scenarios.objects import Hazard
from scenarios.spec import ScenarioSpec
from study.demonstrations import Run

__all__ = ["RosTopics", "import_rosbag", "import_rosbag_index"]

_ROS_EXTRA = 'pip install "preemptive-planner[ros]"'
_POSE_TYPES = ("geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry", "geometry_msgs/msg/PointStamped")


@dataclass(frozen=True)
class RosTopics:
    """Which topics hold what."""

    ego_odometry: str = "/ego/odom"
    """``nav_msgs/msg/Odometry`` of the ego (rear-axle frame; x east, y north)."""
    hazard_pose: str = "/hazard/pose"
    """Pose of the hazard's centre (``PoseStamped``, ``Odometry`` or ``PointStamped``)."""
    pedestrian_pose: str | None = None
    """Pose of the pedestrian, if recorded."""


def _yaw(q: object) -> float:
    x, y, z, w = q.x, q.y, q.z, q.w  # type: ignore[attr-defined]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _position(msg: object, msgtype: str) -> tuple[float, float]:
    if msgtype == "nav_msgs/msg/Odometry":
        p = msg.pose.pose.position  # type: ignore[attr-defined]
    elif msgtype == "geometry_msgs/msg/PoseStamped":
        p = msg.pose.position  # type: ignore[attr-defined]
    else:
        p = msg.point  # type: ignore[attr-defined]
    return float(p.x), float(p.y)


def import_rosbag(
    bag_path: str | os.PathLike,
    spec: ScenarioSpec,
    *,
    run_id: int,
    driver_id: int,
    topics: RosTopics | None = None,
    collision: str | None = None,
    pedestrian_emerged: bool = False,
    sample_rate_hz: float = 10.0,
) -> Run:
    """Read one recorded drive of ``spec`` from a ROS 1 or ROS 2 bag as a :class:`Run`.

    Parameters
    ----------
    bag_path
        A ROS 1 ``.bag`` file or a ROS 2 bag folder.
    spec
        The scenario that was driven.
    run_id
        Id of the run in the dataset.
    driver_id
        Id of the driver.
    topics
        Names of the pose, speed and input topics; the defaults when None.
    collision
        What the ego hit, if anything (a label).
    pedestrian_emerged
        Whether the pedestrian walked out in this run.
    sample_rate_hz
        Rate the run is resampled to [Hz].

    Raises
    ------
    ModelFileError
        If the bag cannot be read, a topic is missing or has an unsupported type, or the ego
        topic has fewer than two messages (the message names the bag and the topic).
    """
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:  # pragma: no cover - depends on the installation
        raise InvalidInputError(f"ROS bag import needs rosbags: {_ROS_EXTRA}") from None
    topics = topics if topics is not None else RosTopics()
    if not spec.hazards:
        raise InvalidInputError(f"scenario {spec.name!r} has no hazard to match the recorded one to")
    path = Path(bag_path)
    wanted: set[str] = {topics.ego_odometry, topics.hazard_pose}
    if topics.pedestrian_pose is not None:
        wanted.add(topics.pedestrian_pose)
    series: dict[str, list[tuple[int, object, str]]] = {t: [] for t in wanted}
    try:
        with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE)) as reader:
            available = {c.topic: c.msgtype for c in reader.connections}
            for topic in wanted:
                if topic not in available:
                    raise ModelFileError(
                        f"{path}: topic {topic!r} not found; the bag has {sorted(available)}"
                    )
            ego_type = available[topics.ego_odometry]
            if ego_type != "nav_msgs/msg/Odometry":
                raise ModelFileError(
                    f"{path}: topic {topics.ego_odometry!r} must be nav_msgs/msg/Odometry, got {ego_type}"
                )
            for topic in wanted - {topics.ego_odometry}:
                if available[topic] not in _POSE_TYPES:
                    raise ModelFileError(
                        f"{path}: topic {topic!r} has type {available[topic]}; supported: {list(_POSE_TYPES)}"
                    )
            connections = [c for c in reader.connections if c.topic in wanted]
            for conn, timestamp, raw in reader.messages(connections=connections):
                series[conn.topic].append((timestamp, reader.deserialize(raw, conn.msgtype), conn.msgtype))
    except ModelFileError:
        raise
    except Exception as error:  # rosbags raises its own reader errors for damaged bags
        raise ModelFileError(f"{path}: cannot read ROS bag: {error}") from None

    ego = sorted(series[topics.ego_odometry], key=lambda m: m[0])
    if len(ego) < 2:
        raise ModelFileError(f"{path}: topic {topics.ego_odometry!r} has {len(ego)} messages, need >= 2")
    if not series[topics.hazard_pose]:
        raise ModelFileError(f"{path}: topic {topics.hazard_pose!r} has no messages")
    t_raw = np.array([m[0] for m in ego], dtype=float) * 1e-9
    t_raw -= t_raw[0]
    x_raw = np.array([m[1].pose.pose.position.x for m in ego], dtype=np.float64)  # type: ignore[attr-defined]
    y_raw = np.array([m[1].pose.pose.position.y for m in ego], dtype=np.float64)  # type: ignore[attr-defined]
    h_raw = np.unwrap(np.array([_yaw(m[1].pose.pose.orientation) for m in ego],  # type: ignore[attr-defined]
                               dtype=np.float64))
    v_raw = np.array(
        [
            math.hypot(m[1].twist.twist.linear.x, m[1].twist.twist.linear.y)  # type: ignore[attr-defined]
            for m in ego
        ],
        dtype=np.float64,
    )
    if np.any(np.diff(t_raw) <= 0):
        raise ModelFileError(f"{path}: topic {topics.ego_odometry!r} has repeated timestamps")
    t = np.arange(0.0, t_raw[-1] + 1e-9, 1.0 / sample_rate_hz)
    x, y = np.interp(t, t_raw, x_raw), np.interp(t, t_raw, y_raw)
    heading = np.interp(t, t_raw, h_raw)
    speed = np.interp(t, t_raw, v_raw)
    path_ref = spec.road.reference_path
    s, d = path_ref.to_frenet(x, y)

    _ts, hazard_msg, hazard_type = series[topics.hazard_pose][0]
    hx, hy = _position(hazard_msg, hazard_type)
    hs, hd = (float(v) for v in path_ref.to_frenet(hx, hy))
    template = min(spec.hazards, key=lambda h: math.hypot(h.s_m - hs, h.d_m - hd))
    hazard = Hazard(
        hs, hd, template.length_m, template.width_m, template.kind, template.closeness, template.side
    )

    ped_x = ped_y = np.full(len(t), np.nan)
    if topics.pedestrian_pose is not None and series[topics.pedestrian_pose]:
        peds = sorted(series[topics.pedestrian_pose], key=lambda m: m[0])
        pt = np.array([m[0] for m in peds], dtype=float) * 1e-9 - float(ego[0][0]) * 1e-9
        pxy = np.array([_position(m[1], m[2]) for m in peds])
        ped_x, ped_y = np.interp(t, pt, pxy[:, 0]), np.interp(t, pt, pxy[:, 1])
    return Run(
        run_id=run_id,
        driver_id=driver_id,
        scenario=spec.name,
        road_type=spec.traffic,
        good=collision is None,
        collision=collision,
        pedestrian_emerged=pedestrian_emerged,
        hazard=hazard,
        hazard_xy_m=(hx, hy),
        lane_right_m=spec.road.right_edge_d_m,
        lane_left_m=spec.road.own_lane_left_d_m,
        t_s=t,
        x_m=x,
        y_m=y,
        heading_rad=heading,
        speed_mps=speed,
        s_m=s,
        d_m=d,
        ped_x_m=ped_x,
        ped_y_m=ped_y,
    )


def import_rosbag_index(
    index_path: str | os.PathLike, out_dir: str | os.PathLike, overwrite: bool = False
) -> Path:
    """Import every bag listed in an index TOML and write one dataset atomically.

    The index has an optional ``[topics]`` table (the :class:`RosTopics` fields) and one
    ``[[runs]]`` table per bag with ``bag`` (path, relative to the index), ``scenario`` (a study
    scenario name, or a scenario ``.toml``/``.json`` file relative to the index), ``driver_id``,
    and optionally ``collision`` and ``pedestrian_emerged``.

    Parameters
    ----------
    index_path
        The index TOML listing the bags and their scenarios.
    out_dir
        The dataset folder to write.
    overwrite
        Replace ``out_dir`` if it exists (as a whole, atomically).

    Raises
    ------
    ScenarioFileError
        If the index is unreadable or a field is missing or wrong (naming the file and field).
    ModelFileError
        If a bag cannot be imported.
    """
    from preempt_base import ScenarioFileError
    from scenarios.io import load_scenario
    from scenarios.spec import STUDY_SCENARIO_NAMES, study_scenario
    from study.demonstrations import write_demonstrations

    index = Path(index_path)
    data = read_document(index, "bag index", fmt="toml")
    topic_table = data.get("topics", {})
    allowed = {"ego_odometry", "hazard_pose", "pedestrian_pose"}
    if not isinstance(topic_table, dict) or set(topic_table) - allowed:
        raise ScenarioFileError(f"{index}: field 'topics' may only set {sorted(allowed)}")
    topics = RosTopics(**topic_table)
    entries = data.get("runs")
    if not isinstance(entries, list) or not entries:
        raise ScenarioFileError(f"{index}: field 'runs' must list at least one [[runs]] table")
    runs, scenarios = [], {}
    for i, entry in enumerate(entries):
        where = f"runs[{i}]"
        for key in ("bag", "scenario", "driver_id"):
            if key not in entry:
                raise ScenarioFileError(f"{index}: field '{where}.{key}' is missing")
        if not isinstance(entry["driver_id"], int):
            raise ScenarioFileError(f"{index}: field '{where}.driver_id' must be an integer")
        name = str(entry["scenario"])
        spec = study_scenario(name) if name in STUDY_SCENARIO_NAMES else load_scenario(index.parent / name)
        scenarios[spec.name] = spec.to_dict()
        collision = entry.get("collision") or None
        try:
            runs.append(
                import_rosbag(
                    index.parent / str(entry["bag"]),
                    spec,
                    run_id=i,
                    driver_id=entry["driver_id"],
                    topics=topics,
                    collision=collision,
                    pedestrian_emerged=bool(entry.get("pedestrian_emerged", False)),
                )
            )
        except InvalidInputError as error:
            raise ScenarioFileError(f"{index}: field {where!r}: {error}") from None
    return write_demonstrations(
        runs,
        out_dir,
        scenarios=scenarios,
        source="recorded",
        note=f"Recorded drives imported from the ROS bags listed in {index.name}.",
        overwrite=overwrite,
    )

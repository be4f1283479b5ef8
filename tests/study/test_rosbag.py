"""ROS 1 and ROS 2 bag import, on bags written here with rosbags itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from preempt_base import ModelFileError
from scenarios import study_scenario
from study import (
    DriverParams,
    RosTopics,
    drive_episode,
    import_rosbag,
    load_demonstrations,
    write_demonstrations,
)

SPEC = study_scenario("truck-near-uni", emergence_probability=0.0)
T0_NS = 1_700_000_000_000_000_000


def _messages(store, record, ros1):
    t = store.types
    stamp = t["builtin_interfaces/msg/Time"]

    def header(**kwargs):  # ROS 1 headers carry a sequence number
        return t["std_msgs/msg/Header"](**({"seq": 0} if ros1 else {}), **kwargs)

    point, quat = t["geometry_msgs/msg/Point"], t["geometry_msgs/msg/Quaternion"]
    pose, vec = t["geometry_msgs/msg/Pose"], t["geometry_msgs/msg/Vector3"]
    odom = []
    for k, (x, y, h, v, _steer) in enumerate(record.states):
        ns = T0_NS + round(record.t_s[k] * 1e9)
        head = header(stamp=stamp(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="map")
        body = pose(
            position=point(x=float(x), y=float(y), z=0.0),
            orientation=quat(x=0.0, y=0.0, z=math.sin(h / 2), w=math.cos(h / 2)),
        )
        twist = t["geometry_msgs/msg/Twist"](
            linear=vec(x=float(v), y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0)
        )
        msg = t["nav_msgs/msg/Odometry"](
            header=head,
            child_frame_id="base_link",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](pose=body, covariance=np.zeros(36)),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
        )
        odom.append((ns, msg))
    hz = SPEC.hazards[0]
    hx, hy = SPEC.road.reference_path.to_cartesian(hz.s_m, hz.d_m)
    hazard = t["geometry_msgs/msg/PoseStamped"](
        header=header(stamp=stamp(sec=T0_NS // 10**9, nanosec=0), frame_id="map"),
        pose=pose(
            position=point(x=float(hx), y=float(hy), z=0.0), orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0)
        ),
    )
    return odom, [(T0_NS, hazard)]


def _write(path, version, record, topics):
    if version == 1:
        store = get_typestore(Stores.ROS1_NOETIC)
        writer, serialize = Writer1(path), store.serialize_ros1
    else:
        store = get_typestore(Stores.ROS2_HUMBLE)
        writer, serialize = Writer2(path, version=9), store.serialize_cdr
    odom, hazard = _messages(store, record, version == 1)
    with writer:
        c_odom = writer.add_connection(topics.ego_odometry, "nav_msgs/msg/Odometry", typestore=store)
        c_haz = writer.add_connection(topics.hazard_pose, "geometry_msgs/msg/PoseStamped", typestore=store)
        writer.write(c_haz, hazard[0][0], serialize(hazard[0][1], "geometry_msgs/msg/PoseStamped"))
        for ns, msg in odom:
            writer.write(c_odom, ns, serialize(msg, "nav_msgs/msg/Odometry"))


@pytest.mark.parametrize("version", [1, 2], ids=["ros1", "ros2"])
def test_bag_import_reproduces_the_drive(tmp_path, version):
    record = drive_episode(SPEC, DriverParams(), seed=1)
    topics = RosTopics(ego_odometry="/car/odom", hazard_pose="/obstacles/van")
    bag = tmp_path / ("drive.bag" if version == 1 else "drive")
    _write(bag, version, record, topics)
    run = import_rosbag(bag, SPEC, run_id=7, driver_id=3, topics=topics)
    assert (run.run_id, run.driver_id, run.scenario, run.road_type, run.good) == (
        7,
        3,
        SPEC.name,
        "uni",
        True,
    )
    n = min(len(run.t_s), len(record.t_s))
    np.testing.assert_allclose(run.t_s[:n], record.t_s[:n], atol=1e-6)
    np.testing.assert_allclose(run.x_m[:n], record.states[:n, 0], atol=1e-6)
    np.testing.assert_allclose(run.d_m[:n], record.d_m[:n], atol=1e-6)
    np.testing.assert_allclose(run.heading_rad[:n], record.states[:n, 2], atol=1e-6)
    np.testing.assert_allclose(run.speed_mps[:n], record.states[:n, 3], atol=1e-6)
    assert run.hazard.s_m == pytest.approx(SPEC.hazards[0].s_m) and run.hazard.kind == "truck"
    # Imported runs go through the same schema.
    write_demonstrations([run], tmp_path / "data", source="recorded")
    assert load_demonstrations(tmp_path / "data").runs[0].scenario == SPEC.name


def test_missing_topic_raises_naming_bag_and_topic(tmp_path):
    record = drive_episode(SPEC, DriverParams(), seed=1)
    bag = tmp_path / "drive"
    _write(bag, 2, record, RosTopics())
    with pytest.raises(ModelFileError, match=r"drive: topic '/lidar/hazard' not found"):
        import_rosbag(bag, SPEC, run_id=0, driver_id=0, topics=RosTopics(hazard_pose="/lidar/hazard"))


def test_unreadable_bag_raises(tmp_path):
    bad = tmp_path / "broken.bag"
    bad.write_bytes(b"#ROSBAG V2.0\n" + b"\x00" * 20)
    with pytest.raises(ModelFileError, match=r"broken\.bag"):
        import_rosbag(bad, SPEC, run_id=0, driver_id=0)


def test_cli_imports_a_bag_index(tmp_path, capsys):
    from preempt_cli import main

    record = drive_episode(SPEC, DriverParams(), seed=2)
    for name, version in (("a.bag", 1), ("b", 2)):
        _write(tmp_path / name, version, record, RosTopics())
    index = tmp_path / "index.toml"
    index.write_text(
        '[topics]\nego_odometry = "/ego/odom"\n'
        f'[[runs]]\nbag = "a.bag"\nscenario = "{SPEC.name}"\ndriver_id = 1\n'
        f'[[runs]]\nbag = "b"\nscenario = "{SPEC.name}"\ndriver_id = 2\ncollision = "pedestrian"\n'
        "pedestrian_emerged = true\n"
    )
    assert main(["study", "--out", str(tmp_path / "data"), "--from-bags", str(index)]) == 0
    data = load_demonstrations(tmp_path / "data")
    assert [r.driver_id for r in data.runs] == [1, 2]
    assert [r.good for r in data.runs] == [True, False]
    assert data.manifest["source"] == "recorded"
    index.write_text('[[runs]]\nbag = "a.bag"\ndriver_id = 1\n')
    assert main(["study", "--out", str(tmp_path / "d2"), "--from-bags", str(index)]) == 2
    assert "runs[0].scenario" in capsys.readouterr().err

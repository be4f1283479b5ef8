"""One closed-loop episode as an MCAP file with Foxglove's schemas, for review in Foxglove.

Written through ``foxglove-sdk`` (the optional extra ``mcap``: ``pip install
"preemptive-planner[mcap]"``), one message per topic per control step (10 Hz) unless said
otherwise. The file's clock is the episode's: a message of the sample at ``t_s`` is logged at
``round(t_s * 1e9)`` ns, so the file starts at 0 (1970-01-01 in Foxglove's clock). Every
geometry is in the frame ``world`` (x east, y north, z up; metres, radians); heights are for
display only.

=======================  ============================  ==============================================
topic                    schema                        content
=======================  ============================  ==============================================
``/tf``                  ``foxglove.FrameTransform``   ``world`` -> ``ego`` at the rear axle
``/ego/pose``            ``foxglove.PoseInFrame``      rear-axle pose, yaw = heading
``/ego/footprint``       ``foxglove.SceneUpdate``      entity ``ego``: a box of the body
``/ego/state``           JSON ``preempt.EgoState``     the ego table's row (:data:`EGO_STATE_FIELDS`):
                                                       speed and the envelope's bounds at the ego's
                                                       s, for the Plot panel; a bound that is not
                                                       finite (no bound) is ``null``
``/road``                ``foxglove.SceneUpdate``      the road's edges and lane lines, once at 0
``/road_users``          ``foxglove.SceneUpdate``      one entity per road user of the step (id
                                                       ``hazard-0``, ``pedestrian-0``...): a box of
                                                       its footprint and the outline the world
                                                       checks collisions against; metadata ``kind``
                                                       and ``visible``; a user the ego could not see
                                                       is drawn translucent magenta
``/planner/trajectory``  ``foxglove.PosesInFrame``     the MPC's plan of the cycle (knots 0..N), per
                                                       planner cycle
``/planner/envelope``    ``foxglove.SceneUpdate``      entity ``envelope``: the body corridor's right
                                                       edge (red) and left edge (purple) over the
                                                       horizon as lines, per planner cycle;
                                                       unbounded stretches are left out
``/visibility``          ``foxglove.SceneUpdate``      entity ``visible-area``: the outline (and,
                                                       with shapely >= 2.1, a translucent fill) of
                                                       what the driver sees within the range
=======================  ============================  ==============================================

Plans, envelopes and the visible area come from an episode run with
:attr:`benchmarks.closed_loop.ClosedLoopSettings.keep_details` (``preempt drive --format mcap``
does); a log without them gets only the other topics. The header of ``episode.json`` is the
file's metadata record ``episode`` (every value as JSON text).

:func:`read_episode_mcap` reads such a file back with ``mcap``'s reader, decoding the
protobuf messages from the schemas the file carries.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import shapely

from preempt_base import InvalidInputError, PlannerError
from preempt_base.atomic import atomic_save
from preempt_base.json_output import to_json

if TYPE_CHECKING:
    import foxglove.messages as fm

    from scenarios import Road

__all__ = ["EGO_STATE_FIELDS", "INSTALL_HINT", "TOPICS", "EpisodeRecord", "McapMessage", "foxglove_layout",
           "read_episode_mcap", "require_mcap", "write_episode_mcap"]

INSTALL_HINT = 'MCAP logs need foxglove-sdk and mcap: pip install "preemptive-planner[mcap]"'
"""What to install when the extra is missing."""

TOPICS = ("/tf", "/ego/pose", "/ego/footprint", "/ego/state", "/road", "/road_users", "/planner/trajectory",
          "/planner/envelope", "/visibility")
"""Every topic of an episode's MCAP file (see the module docstring)."""

EGO_STATE_FIELDS = ("t_s", "x_m", "y_m", "heading_rad", "speed_mps", "steer_rad", "s_m", "d_m",
                    "accel_mps2", "steer_rate_radps", "envelope_lower_m", "envelope_upper_m",
                    "envelope_speed_upper_mps", "cycle_time_s", "fallback")
"""Fields of ``/ego/state``: the ego table's columns of the same names and units."""

_WORLD = "world"
_EGO = "ego"
_BOX_HEIGHT_M = 1.5
"""Height of every box drawn (display only: the project's world is flat)."""
_COLOURS = {
    "ego": (0.12, 0.47, 0.71, 0.9), "hazard": (0.5, 0.5, 0.5, 0.9), "pedestrian": (1.0, 0.5, 0.05, 0.95),
    "vehicle": (0.17, 0.63, 0.17, 0.9), "hidden": (0.85, 0.1, 0.85, 0.35), "lower": (0.84, 0.15, 0.16, 1.0),
    "upper": (0.58, 0.4, 0.74, 1.0), "road": (0.2, 0.2, 0.2, 1.0), "lane": (0.6, 0.6, 0.6, 1.0),
    "visible": (0.2, 0.8, 0.3, 0.15),
}
"""RGBA in [0, 1] of what is drawn; a road user takes ``pedestrian``, ``hazard`` (parked) or ``vehicle``."""


class EpisodeRecord(Protocol):
    """What the writer reads of an episode: a :class:`benchmarks.episode_log.EpisodeLog`.

    (A protocol, so that module, which hands its logs to this one, need not be imported back.)
    """

    @property
    def times_s(self) -> np.ndarray:
        """Sample times, shape (T,) [s]."""

    @property
    def ego_states(self) -> np.ndarray:
        """Cartesian ego states (x, y, heading, speed, steer), shape (T, 5)."""

    @property
    def objects(self) -> dict[str, np.ndarray]:
        """The object table as columns."""

    @property
    def extra(self) -> dict[str, Any]:
        """Details: ``steps`` (policy results) and ``visible_area`` when kept."""

    @property
    def ego_length_m(self) -> float:
        """Ego body length [m]."""

    @property
    def ego_width_m(self) -> float:
        """Ego body width [m]."""

    @property
    def ego_rear_overhang_m(self) -> float:
        """Rear axle to rear bumper [m]."""

    @property
    def ego_body_front_m(self) -> float:
        """Rear axle to front bumper [m]."""

    @property
    def n_steps(self) -> int:
        """Number of samples."""

    def ego_table(self) -> dict[str, np.ndarray]:
        """The ego table as columns.

        Returns
        -------
        dict of str to numpy.ndarray
            Column name to values.
        """

    def header(self) -> dict[str, Any]:
        """The JSON header (``episode.json``).

        Returns
        -------
        dict of str to object
            The header's fields.
        """


def require_mcap() -> tuple[ModuleType, ModuleType]:
    """Import ``foxglove`` and ``foxglove.messages``, or fail with the install hint.

    Returns
    -------
    tuple of module
        ``foxglove`` and ``foxglove.messages``.

    Raises
    ------
    PlannerError
        The extra ``mcap`` is not installed (:data:`INSTALL_HINT`).
    """
    try:
        import foxglove
        import foxglove.messages as messages
        import mcap.reader  # noqa: F401  (read_episode_mcap needs it: fail now, not after the run)
    except ImportError as error:
        raise PlannerError(INSTALL_HINT) from error
    return foxglove, messages


def _ns(t_s: float) -> int:
    return round(t_s * 1e9)


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


class _Scene:
    """Builds Foxglove messages in the world frame (one place for poses, colours and boxes)."""

    def __init__(self, messages: ModuleType) -> None:
        self.m = messages

    def timestamp(self, t_s: float) -> fm.Timestamp:
        ns = _ns(t_s)
        return self.m.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def yaw(self, yaw: float) -> fm.Quaternion:
        # A rotation of yaw about +z as a unit quaternion.
        return self.m.Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))

    def pose(self, x: float, y: float, yaw: float, z: float = 0.0) -> fm.Pose:
        return self.m.Pose(position=self.m.Vector3(x=float(x), y=float(y), z=float(z)),
                           orientation=self.yaw(float(yaw)))

    def colour(self, name: str) -> fm.Color:
        r, g, b, a = _COLOURS[name]
        return self.m.Color(r=r, g=g, b=b, a=a)

    def box(self, x: float, y: float, yaw: float, length: float, width: float, colour: str
            ) -> fm.CubePrimitive:
        return self.m.CubePrimitive(pose=self.pose(x, y, yaw, 0.5 * _BOX_HEIGHT_M),
                                    size=self.m.Vector3(x=float(length), y=float(width), z=_BOX_HEIGHT_M),
                                    color=self.colour(colour))

    def line(self, xy: np.ndarray, colour: str, thickness_m: float = 0.1, loop: bool = False
             ) -> fm.LinePrimitive:
        kind = self.m.LinePrimitiveLineType.LineLoop if loop else self.m.LinePrimitiveLineType.LineStrip
        return self.m.LinePrimitive(type=kind, pose=self.pose(0.0, 0.0, 0.0), thickness=thickness_m,
                                    points=[self.m.Point3(x=float(x), y=float(y), z=0.02) for x, y in xy],
                                    color=self.colour(colour))

    def entity(self, t_s: float, entity_id: str, metadata: dict[str, str] | None = None, *,
               cubes: list[fm.CubePrimitive] | None = None, lines: list[fm.LinePrimitive] | None = None,
               triangles: list[fm.TriangleListPrimitive] | None = None) -> fm.SceneEntity:
        return self.m.SceneEntity(timestamp=self.timestamp(t_s), frame_id=_WORLD, id=entity_id,
                                  metadata=[self.m.KeyValuePair(key=k, value=v)
                                            for k, v in (metadata or {}).items()],
                                  cubes=cubes, lines=lines, triangles=triangles)

    def update(self, entities: list[fm.SceneEntity], replace_all: bool = False) -> fm.SceneUpdate:
        # Replacing all entities drops a road user that left the scene since the last step.
        deletions = ([self.m.SceneEntityDeletion(type=self.m.SceneEntityDeletionType.All)]
                     if replace_all else [])
        return self.m.SceneUpdate(deletions=deletions, entities=entities)


def _runs(mask: np.ndarray) -> Iterator[slice]:
    """Slices of the consecutive True stretches of ``mask`` that hold at least two samples."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        if stop - start >= 2:
            yield slice(int(start), int(stop))


def _outline_xy(text: str) -> np.ndarray:
    """The ``outline_xy_m`` column's ``"x y;x y"`` as an (n, 2) array [m]."""
    if not text:
        return np.empty((0, 2))
    return np.array([[float(v) for v in point.split()] for point in text.split(";")])


def _rings(geometry: shapely.Geometry) -> list[np.ndarray]:
    """Exterior and interior rings of a (multi-)polygon as coordinate arrays [m]."""
    return [np.asarray(ring.coords) for polygon in getattr(geometry, "geoms", [geometry])
            if not polygon.is_empty for ring in (polygon.exterior, *polygon.interiors)]


def _fill(scene: _Scene, geometry: shapely.Geometry, colour: str) -> list[fm.TriangleListPrimitive]:
    """A translucent triangle fill of ``geometry`` (shapely >= 2.1; none before).

    The triangles' corners are the outline's own vertices, so each is stored once and the
    triangles index them (a third of the points of a plain triangle list).
    """
    triangulate = getattr(shapely, "constrained_delaunay_triangles", None)
    if triangulate is None or geometry.is_empty:
        return []
    # Every triangle is a closed ring of four points: the first three are its corners.
    corners = shapely.get_coordinates(triangulate(geometry)).reshape(-1, 4, 2)[:, :3].reshape(-1, 2)
    vertices, indices = np.unique(corners, axis=0, return_inverse=True)
    return [scene.m.TriangleListPrimitive(
        pose=scene.pose(0.0, 0.0, 0.0), color=scene.colour(colour),
        points=[scene.m.Point3(x=float(x), y=float(y), z=0.01) for x, y in vertices],
        indices=[int(i) for i in indices.ravel()])]


def _road_lines(road: Road) -> list[np.ndarray]:
    """World polylines of the road's edges and lane lines [m]."""
    path = road.reference_path
    s = np.linspace(0.0, path.length_m, max(2, math.ceil(path.length_m / 1.0) + 1))
    offsets = [road.right_edge_d_m + i * road.lane_width_m for i in range(road.n_lanes + 1)]
    lines = []
    for d in offsets:
        x, y = path.to_cartesian(s, np.full_like(s, d))
        lines.append(np.column_stack([x, y]))
    return lines


def _write(path: Path, log: EpisodeRecord, road: Road) -> None:
    foxglove, m = require_mcap()
    from foxglove import channels

    # A context of its own: no other sink of the process (a live viewer) receives the episode,
    # and its channels do not collide with anyone else's topics.
    context = foxglove.Context()
    scene = _Scene(m)
    steps = log.extra.get("steps", [])
    areas = log.extra.get("visible_area", [])
    ego = log.ego_table()
    objects = log.objects
    object_steps = np.asarray(objects["step"], dtype=int)
    body_centre_m = 0.5 * (log.ego_body_front_m - log.ego_rear_overhang_m)  # ahead of the rear axle
    state_schema = foxglove.Schema(name="preempt.EgoState", encoding="jsonschema", data=json.dumps({
        "type": "object", "title": "preempt.EgoState",
        "description": "The ego table's row (benchmarks.episode_log): SI units, null = no bound.",
        "properties": {name: {"type": ["number", "null"]} for name in EGO_STATE_FIELDS}}).encode())
    path_ = road.reference_path
    with foxglove.open_mcap(path, allow_overwrite=True, context=context) as writer:
        tf = channels.FrameTransformChannel("/tf", context=context)
        pose = channels.PoseInFrameChannel("/ego/pose", context=context)
        footprint = channels.SceneUpdateChannel("/ego/footprint", context=context)
        state = foxglove.Channel("/ego/state", schema=state_schema, message_encoding="json", context=context)
        road_channel = channels.SceneUpdateChannel("/road", context=context)
        users = channels.SceneUpdateChannel("/road_users", context=context)
        trajectory = channels.PosesInFrameChannel("/planner/trajectory", context=context)
        envelope = channels.SceneUpdateChannel("/planner/envelope", context=context)
        visibility = channels.SceneUpdateChannel("/visibility", context=context)
        writer.write_metadata("episode", {k: to_json(v) for k, v in log.header().items()})
        lines = _road_lines(road)
        edges = (0, len(lines) - 1)
        road_lines = [scene.line(xy, "road" if i in edges else "lane", 0.15) for i, xy in enumerate(lines)]
        road_channel.log(scene.update([scene.entity(0.0, "road", lines=road_lines)]), log_time=0)
        rows = np.searchsorted(object_steps, np.arange(log.n_steps + 1))
        for k in range(log.n_steps):
            t = float(log.times_s[k])
            ns = _ns(t)
            x, y, yaw = (float(v) for v in log.ego_states[k, :3])
            tf.log(m.FrameTransform(timestamp=scene.timestamp(t), parent_frame_id=_WORLD, child_frame_id=_EGO,
                                    translation=m.Vector3(x=x, y=y, z=0.0),
                                    rotation=scene.yaw(yaw)), log_time=ns)
            pose.log(m.PoseInFrame(timestamp=scene.timestamp(t), frame_id=_WORLD, pose=scene.pose(x, y, yaw)),
                     log_time=ns)
            cx, cy = x + body_centre_m * math.cos(yaw), y + body_centre_m * math.sin(yaw)
            footprint.log(scene.update([scene.entity(t, "ego", cubes=[
                scene.box(cx, cy, yaw, log.ego_length_m, log.ego_width_m, "ego")])]), log_time=ns)
            row = {name: _finite_or_none(float(ego[name][k])) for name in EGO_STATE_FIELDS}
            state.log(to_json(row).encode(), log_time=ns)
            entities = []
            for r in range(rows[k], rows[k + 1]):
                kind, seen = str(objects["kind"][r]), bool(objects["visible"][r])
                role = "pedestrian" if kind == "pedestrian" else ("hazard" if str(objects["object_id"][r])
                                                                   .startswith("hazard-") else "vehicle")
                colour = role if seen else "hidden"
                outline = _outline_xy(str(objects["outline_xy_m"][r]))
                entities.append(scene.entity(
                    t, str(objects["object_id"][r]), {"kind": kind, "visible": "true" if seen else "false"},
                    cubes=[scene.box(objects["x_m"][r], objects["y_m"][r], objects["heading_rad"][r],
                                     objects["length_m"][r], objects["width_m"][r], colour)],
                    lines=[scene.line(outline, colour, 0.05, loop=True)] if len(outline) else []))
            users.log(scene.update(entities, replace_all=True), log_time=ns)
            if k < len(areas):
                area = areas[k]
                rings = [scene.line(ring, "visible", 0.05, loop=True) for ring in _rings(area)]
                fill = _fill(scene, area, "visible")
                visibility.log(scene.update([scene.entity(t, "visible-area", lines=rings, triangles=fill)]),
                               log_time=ns)
            detail = steps[k] if k < len(steps) else None
            plan = getattr(detail, "plan", None)
            if plan is None:
                continue  # no planner ran this step (a human policy, or the last sample)
            knots = np.asarray(plan.states)
            px, py = path_.to_cartesian(knots[:, 0], knots[:, 1])
            heading = np.asarray(path_.heading(knots[:, 0])) + knots[:, 2]
            trajectory.log(m.PosesInFrame(timestamp=scene.timestamp(t), frame_id=_WORLD, poses=[
                scene.pose(a, b, h) for a, b, h in zip(px, py, heading, strict=True)]), log_time=ns)
            aggregate = detail.aggregate  # type: ignore[union-attr]
            bound_lines = []
            for name, values in (("lower", aggregate.lateral_lower_m), ("upper", aggregate.lateral_upper_m)):
                values = np.asarray(values, dtype=float)
                for run in _runs(np.isfinite(values)):
                    bx, by = path_.to_cartesian(aggregate.s_m[run], values[run])
                    bound_lines.append(scene.line(np.column_stack([bx, by]), name, 0.1))
            envelope.log(scene.update([scene.entity(t, "envelope", lines=bound_lines)], replace_all=True),
                         log_time=ns)


def write_episode_mcap(log: EpisodeRecord, path: str | Path, road: Road) -> Path:
    """Write ``log`` as one MCAP file at ``path``, atomically; returns ``path``.

    Parameters
    ----------
    log
        The episode; with :attr:`~benchmarks.closed_loop.ClosedLoopSettings.keep_details` its
        plans, envelopes and visible areas are written too.
    path
        The file to write (``episode.mcap``); its folder is created if missing.
    road
        The episode's road: the plans and envelopes are in its road frame, drawn in the world's.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    PlannerError
        The extra ``mcap`` is not installed (:data:`INSTALL_HINT`).
    OutputError
        The file system refused; nothing is left at ``path``.
    """
    require_mcap()
    target = Path(path)
    return atomic_save(target, lambda tmp: _write(tmp, log, road))


def foxglove_layout() -> str:
    """The Foxglove layout that opens an episode's file (``docs/foxglove-layout.json``).

    A 3D panel from above following the ego (every topic of :data:`TOPICS` shown, the plan as a
    line), beside a Plot of the speed against the envelope's speed bound, a Plot of the lateral
    offset between the corridor's edges, and the raw ``/ego/state``; built with
    ``foxglove.layouts``.

    Returns
    -------
    str
        The layout as JSON text.

    Raises
    ------
    PlannerError
        The extra ``mcap`` is not installed (:data:`INSTALL_HINT`).
    """
    require_mcap()
    import foxglove.layouts as fl

    scenes = ("/ego/footprint", "/road", "/road_users", "/planner/envelope", "/visibility")
    scene_topics = {topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True) for topic in scenes}
    topics: dict[str, fl.BaseRendererTopicSettings] = {
        **scene_topics,
        "/ego/pose": fl.BaseRendererPoseTopicSettings(visible=True, type="axis", axis_scale=2.0),
        "/planner/trajectory": fl.BaseRendererPosesTopicSettings(visible=True, type="line", line_width=0.15,
                                                                 gradient=("#1f77b4ff", "#17becfff")),
    }
    scene = fl.ThreeDeePanel(title="episode (world frame, from above)", config=fl.ThreeDeeConfig(
        follow_tf=_EGO, fixed_frame=_WORLD, follow_mode="follow-position", topics=topics,
        camera_state=fl.ThreeDeeCameraState(perspective=False, distance=70.0)))

    def plot(title: str, series: list[tuple[str, str]]) -> fl.PlotPanel:
        return fl.PlotPanel(title=title, config=fl.PlotConfig(show_legend=True, paths=[
            fl.PlotSeries(value=f"/ego/state.{field}", label=label) for field, label in series]))

    speed = plot("speed [m/s]", [("speed_mps", "speed"),
                                 ("envelope_speed_upper_mps", "envelope speed bound")])
    lateral = plot("lateral offset d [m] (positive left)", [
        ("d_m", "rear axle d"), ("envelope_lower_m", "corridor right edge"),
        ("envelope_upper_m", "corridor left edge")])
    raw = fl.RawMessagesPanel(config=fl.RawMessagesConfig(topic_path="/ego/state"))
    side = fl.SplitContainer(direction="column", items=[
        fl.SplitItem(content=speed), fl.SplitItem(content=lateral),
        fl.SplitItem(proportion=0.6, content=raw)])
    layout = fl.Layout(content=fl.SplitContainer(direction="row", items=[
        fl.SplitItem(proportion=2.0, content=scene), fl.SplitItem(proportion=1.0, content=side)]))
    return layout.to_json()


@dataclass(frozen=True)
class McapMessage:
    """One message read back from an episode's MCAP file."""

    topic: str
    """The channel's topic (:data:`TOPICS`)."""
    log_time_ns: int
    """Log time [ns]: the episode's time of the sample."""
    schema: str
    """Schema name (``foxglove.SceneUpdate``, ``preempt.EgoState``...)."""
    message: object
    """The decoded message: a protobuf message, or a dict for JSON."""


def read_episode_mcap(path: str | Path, topics: Sequence[str] | None = None, start_ns: int | None = None,
                      end_ns: int | None = None) -> list[McapMessage]:
    """Every message of an MCAP file in log-time order, decoded.

    Protobuf messages are decoded with classes built from the file's own schemas (its
    ``FileDescriptorSet``) by ``protobuf``; ``mcap-protobuf-support`` would do the same but asks
    for protobuf >= 4.25, which the ``commonroad`` extra's commonroad-io (protobuf 3.20) excludes.

    Parameters
    ----------
    path
        The MCAP file.
    topics
        Only these topics (None: all).
    start_ns
        Only messages logged at or after this time [ns] (None: from the start); decoding is
        the slow part, so a viewer of one moment asks for that moment.
    end_ns
        Only messages logged before this time [ns] (None: to the end).

    Returns
    -------
    list of McapMessage
        The messages.

    Raises
    ------
    PlannerError
        ``mcap`` or ``protobuf`` is not installed (:data:`INSTALL_HINT`).
    InvalidInputError
        A message of an encoding other than protobuf or JSON.
    """
    try:
        from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
        from mcap.reader import make_reader
    except ImportError as error:
        raise PlannerError(INSTALL_HINT) from error
    classes: dict[int, Any] = {}
    out = []
    with open(path, "rb") as handle:
        for schema, channel, record in make_reader(handle).iter_messages(topics=topics, starting_at=start_ns,
                                                                         ending_before=end_ns):
            if channel.message_encoding == "json":
                message: object = json.loads(record.data)
            elif channel.message_encoding == "protobuf" and schema is not None:
                if schema.id not in classes:
                    pool = descriptor_pool.DescriptorPool()
                    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                        pool.Add(file)
                    descriptor = pool.FindMessageTypeByName(schema.name)
                    get_class = getattr(message_factory, "GetMessageClass", None)  # protobuf >= 4.21
                    classes[schema.id] = (get_class(descriptor) if get_class is not None else
                                          message_factory.MessageFactory(pool).GetPrototype(descriptor))
                message = classes[schema.id].FromString(record.data)
            else:
                raise InvalidInputError(f"{path}: topic {channel.topic}: message encoding "
                                        f"{channel.message_encoding!r}; only protobuf and json are read")
            name = schema.name if schema is not None else ""
            out.append(McapMessage(channel.topic, int(record.log_time), name, message))
    return out

"""Outputs of a live run, each a callable ``sink(stamp, tracker, poses)`` with an optional ``close()``.

The TUM sink needs nothing; the others need optional packages and say so clearly when they are missing:
the rerun view (``pip install rerun-sdk``, :mod:`rptrack.viz`) and a ROS 2 publisher of
geometry_msgs/PoseStamped per robot, with its box as a visualization_msgs/Marker (a sourced ROS 2 with rclpy).
"""

from __future__ import annotations

from pathlib import Path

from rptrack.io.tum import TumWriter, yaw_to_quaternion


class _FileSink:
    """One file writer per robot (``self.writers``), written and flushed as poses come.

    They write beside their targets (``PATH.partial``) and :meth:`close` puts each file in place only when
    it got at least one pose: a live run that saw nothing leaves an earlier result as it was.
    """

    writers: dict

    def __call__(self, stamp, tracker, poses):
        for p in poses:
            if self._wanted(p):
                self.writers[p.robot].write(p)

    def _wanted(self, pose) -> bool:
        return True

    def close(self):
        for w in self.writers.values():
            w.close()

    def discard(self):
        """Drop what was written (a run that could not start); the targets stay as they were."""
        for w in self.writers.values():
            w.discard()

    def counts(self) -> dict[str, int]:
        """Lines written per robot so far."""
        return {name: w.count for name, w in self.writers.items()}


class TumSink(_FileSink):
    """One TUM file per robot, written (and flushed) as poses come."""

    def __init__(self, paths: dict[str, Path], header: str = "", frame: str = ""):
        self.writers = {name: TumWriter(p, title=f"{header}: robot {name}" if header else None)
                        for name, p in paths.items()}
        for w in self.writers.values():
            if frame:
                w.comment(f"frame {frame}")
            w.comment("forward-filter poses as published live (a live run does not smooth)")


class VelocitySink(_FileSink):
    """One velocity CSV per robot (the forward filter's estimates), written as poses come."""

    def __init__(self, paths: dict[str, Path], frame: str = ""):
        from rptrack.io.velocity import VelocityWriter

        self.writers = {name: VelocityWriter(p, "csv", name, frame) for name, p in paths.items()}

    def _wanted(self, pose) -> bool:
        return pose.velocity is not None


class RerunSink:
    """The 3-D view of :mod:`rptrack.viz` (points by ground/background/foreground, every cluster with its shape
    errors and whether it was accepted, tracks, robots, trajectories, sensors), the same as ``track --view``.
    ``save``: an .rrd file instead of a spawned viewer."""

    def __init__(self, name: str = "rptrack live", save: str | Path | None = None):
        from rptrack.viz import RerunView

        self.view = RerunView(name, save=save)

    def attach(self, tracker):
        """Show the ground points and every cluster of ``tracker`` (see :meth:`rptrack.viz.RerunView.attach`)."""
        self.view.attach(tracker)
        return self

    def sensors(self, poses: dict, frame: str = ""):
        self.view.sensors(poses, frame)

    def __call__(self, stamp, tracker, poses):
        self.view.frame(stamp, tracker, poses)

    def close(self):
        self.view.close()


class Ros2PoseSink:
    """Publishes each robot's pose as geometry_msgs/PoseStamped on ``<prefix>/<robot>/pose`` and its box
    as a visualization_msgs/Marker on ``<prefix>/<robot>/box``."""

    def __init__(self, frame_id: str, robots, prefix: str = "/rptrack"):
        try:
            import rclpy
            from geometry_msgs.msg import PoseStamped  # noqa: F401
            from visualization_msgs.msg import Marker  # noqa: F401
        except ImportError:
            raise RuntimeError("publishing to ROS 2 needs rclpy: source your ROS 2 installation first") from None
        if not rclpy.ok():
            rclpy.init()
        self.node = rclpy.create_node("rptrack_publisher")
        self.frame_id = frame_id
        from geometry_msgs.msg import PoseStamped
        from visualization_msgs.msg import Marker

        self.pub = {r: self.node.create_publisher(PoseStamped, f"{prefix}/{r}/pose", 10) for r in robots}
        self.box = {r: self.node.create_publisher(Marker, f"{prefix}/{r}/box", 10) for r in robots}

    def __call__(self, stamp, tracker, poses):
        from geometry_msgs.msg import PoseStamped
        from visualization_msgs.msg import Marker

        sec = int(stamp)
        nanosec = int(round((stamp - sec) * 1e9))
        for p in poses:
            msg = PoseStamped()
            msg.header.frame_id = self.frame_id
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, min(nanosec, 999_999_999)
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = (float(v) for v in p.position)
            qx, qy, qz, qw = yaw_to_quaternion(p.yaw)
            o = msg.pose.orientation
            o.x, o.y, o.z, o.w = qx, qy, qz, qw
            self.pub[p.robot].publish(msg)
            m = Marker()
            m.header = msg.header
            m.ns, m.id, m.type, m.action = p.robot, 0, Marker.CUBE, Marker.ADD
            m.pose = msg.pose
            m.scale.x, m.scale.y, m.scale.z = (max(float(v), 0.01) for v in p.dims)
            m.color.r, m.color.g, m.color.b, m.color.a = 0.2, 0.8, 0.3, 0.5
            self.box[p.robot].publish(m)

    def close(self):
        self.node.destroy_node()


class FoxgloveSink:
    """A Foxglove WebSocket server (open ws://HOST:PORT in Foxglove) with the same content as the rerun
    view: the no-ground cloud with a foreground channel (``/rptrack/points``), the track boxes with labels
    (``/rptrack/tracks``), every cluster coloured and labelled as the rerun view shows it, with its shape
    errors and whether it was accepted (``/rptrack/clusters``, :func:`rptrack.viz.frame_scene`), and each
    robot's pose (``/rptrack/NAME/pose``). Needs ``pip install
    foxglove-sdk``. ``mcap`` also records the same channels to an MCAP file."""

    def __init__(self, frame_id: str = "world", host: str = "127.0.0.1", port: int = 8765,
                 mcap: str | Path | None = None):
        try:
            import foxglove
            from foxglove import messages
        except ImportError:
            raise RuntimeError("the Foxglove server needs foxglove-sdk: pip install foxglove-sdk") from None
        self.fg, self.m, self.frame_id = foxglove, messages, frame_id
        self.watcher = None
        self.server = foxglove.start_server(name="rptrack", host=host, port=port)
        self.writer = foxglove.open_mcap(str(mcap), allow_overwrite=True) if mcap is not None else None
        m = messages
        f32 = m.PackedElementFieldNumericType.Float32
        self._fields = [m.PackedElementField(name=n, offset=4 * i, type=f32)
                        for i, n in enumerate(("x", "y", "z", "foreground"))]

    @property
    def port(self) -> int:
        return self.server.port

    def attach(self, tracker):
        """Send every cluster of ``tracker`` (see :class:`rptrack.viz.Watcher`), not only those of a track."""
        from rptrack.viz import Watcher

        self.watcher = Watcher(tracker)
        return self

    def _pose(self, position, yaw):
        m = self.m
        qx, qy, qz, qw = yaw_to_quaternion(yaw)
        return m.Pose(position=m.Vector3(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                      orientation=m.Quaternion(x=qx, y=qy, z=qz, w=qw))

    def __call__(self, stamp, tracker, poses):
        import numpy as np

        m, log = self.m, self.fg.log
        sec = int(stamp)
        ts = m.Timestamp(sec, int((stamp - sec) * 1e9))
        pts, fgm = tracker.last_no_ground, tracker.last_foreground
        if pts is not None and fgm is not None and len(pts) == len(fgm):
            rows = np.empty((len(pts), 4), np.float32)
            rows[:, :3] = pts
            rows[:, 3] = fgm
            log("/rptrack/points", m.PointCloud(timestamp=ts, frame_id=self.frame_id, pose=self._pose((0, 0, 0), 0.0),
                                                point_stride=16, fields=self._fields, data=rows.tobytes()))
        robots = {p.track_id: p.robot for p in poses}
        entities = []
        for t in tracker.tracks.tracks:
            if not t.updated:
                continue
            color = m.Color(r=0.2, g=0.8, b=0.3, a=0.6) if t.id in robots else m.Color(r=0.95, g=0.8, b=0.2, a=0.4)
            pose = self._pose(t.center, t.yaw)
            d = np.asarray(t.dims, np.float64)
            entities.append(m.SceneEntity(
                timestamp=ts, frame_id=self.frame_id, id=f"track-{t.id}",
                cubes=[m.CubePrimitive(pose=pose, size=m.Vector3(x=d[0], y=d[1], z=d[2]), color=color)],
                texts=[m.TextPrimitive(pose=pose, billboard=True, font_size=14.0, scale_invariant=True,
                                       color=color, text=robots.get(t.id, f"track {t.id}"))]))
        log("/rptrack/tracks", m.SceneUpdate(entities=entities))
        from rptrack.viz import scene_of

        clusters = []
        for k, c in enumerate(scene_of(stamp, tracker, poses, self.watcher).clusters):
            r, g, b = (v / 255 for v in c.color)
            color = m.Color(r=r, g=g, b=b, a=0.5)
            pose = self._pose(c.center, c.yaw)
            clusters.append(m.SceneEntity(
                timestamp=ts, frame_id=self.frame_id, id=f"cluster-{k}",
                cubes=[m.CubePrimitive(pose=pose, size=m.Vector3(x=c.dims[0], y=c.dims[1], z=c.dims[2]), color=color)],
                texts=[m.TextPrimitive(pose=pose, billboard=True, font_size=12.0, scale_invariant=True, color=color,
                                       text=c.label)]))
        log("/rptrack/clusters", m.SceneUpdate(entities=clusters))
        for p in poses:
            log(f"/rptrack/{p.robot}/pose", m.PoseInFrame(timestamp=ts, frame_id=self.frame_id,
                                                          pose=self._pose(p.position, p.yaw)))

    def close(self):
        if self.writer is not None:
            self.writer.close()
        self.server.stop()

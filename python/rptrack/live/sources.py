"""Sources of a live stream behind one interface: each yields :class:`StreamFrame` objects, one per
sensor message, as they arrive, from its own thread; ``stop()`` ends it.

- :class:`ReplaySource`: a recording replayed at its own pace (``rate`` 1.0) or faster; this is also how
  the live path is tested and benchmarked.
- :class:`DriverSource`: for one's own driver or SDK: call ``push(points, stamp)`` from any thread.
- :class:`Ros2Source`: a sensor_msgs/PointCloud2 topic through rclpy (imported only here).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from rptrack.io.frames import RecordingError, SkipFrame

log = logging.getLogger("rptrack")


@dataclass
class StreamFrame:
    points: np.ndarray  # (N,3) float32 in the sensor's frame
    stamp: float  # sensor stamp, seconds
    topic: str
    frame_id: str
    times: np.ndarray | None  # per-point absolute times (s) or None
    received: float  # wall-clock time (time.monotonic) at which the frame became available
    grid: object | None = None  # the image grid of an organised cloud (rptrack.io.frames), for the raw filter


class ReplaySource:
    """Replays a recording in (accelerated) real time: a message becomes available when the wall clock
    reaches its stamp (relative to the first, divided by ``rate``). Reading and decoding run ahead in
    this source's thread, so they never delay the tracker."""

    def __init__(self, recording, rate: float = 1.0):
        if not rate > 0:
            raise ValueError(f"replay rate must be positive, got {rate}")
        self.recording = recording
        self.rate = float(rate)
        self._stop = threading.Event()
        self.t0_wall: float | None = None
        self.t0_stamp: float | None = None

    @classmethod
    def open(cls, path, rate: float = 1.0, topics=None, all_topics: bool = False, extrinsics=None, up=None,
             report=None):
        """A replay of the recording at ``path`` with its sensors placed as `rptrack track` places them
        (extrinsics, /tf_static or the floor, then registration of the other sensors on their first
        messages, done here so that it does not delay the stream): returns (source, topics, poses, frame
        description). ``up``: the main sensor's up axis where its floor is found; ``report``: called with
        each sensor's line (height above the floor, tilt)."""
        from rptrack.io import open_recording
        from rptrack.offline import first_frames, sensor_poses
        from rptrack.sensors.rig import SensorRig

        with open_recording(path, topics, all_topics=all_topics) as rec:
            first = first_frames(rec)
            chosen = [t for t in rec.topics if t in first]
            poses, _, frame = sensor_poses(rec, {t: first[t] for t in chosen}, extrinsics, up=up, report=report)
        if len(chosen) > 1:
            rig = SensorRig(chosen, poses, tolerance=float("inf"))
            for t in chosen[1:]:
                rig.push(t, first[t].points, first[t].stamp)
            rig.push(chosen[0], first[chosen[0]].points, first[chosen[0]].stamp)
            poses = rig.poses
        return cls(open_recording(path, topics, all_topics=all_topics), rate=rate), chosen, poses, frame

    def wall_time_of(self, stamp: float) -> float:
        """When (time.monotonic) a message of this stamp is due: latency is measured from there."""
        return self.t0_wall + (stamp - self.t0_stamp) / self.rate

    def frames(self) -> Iterator[StreamFrame]:
        for f in self.recording:
            if self._stop.is_set():
                return
            if self.t0_wall is None:
                self.t0_wall, self.t0_stamp = time.monotonic(), f.stamp
            due = self.wall_time_of(f.stamp)
            while not self._stop.is_set():
                wait = due - time.monotonic()
                if wait <= 0:
                    break
                self._stop.wait(min(wait, 0.05))
            if self._stop.is_set():
                return
            yield StreamFrame(f.points, f.stamp, f.topic, f.frame_id, f.times, due, getattr(f, "grid", None))

    def stop(self):
        self._stop.set()


class DriverSource:
    """A stream fed by your own code: ``push(points, stamp)`` from the driver's callback or loop.

    ``stamp`` is the sensor's time in seconds on the clock given by ``clock`` (default ``time.time``), so
    that latency can be measured as clock() at the pose minus the stamp. ``close()`` ends the stream.
    """

    def __init__(self, topic: str = "driver", frame_id: str = "sensor", clock=time.time, maxsize: int = 64):
        self.topic, self.frame_id, self.clock = topic, frame_id, clock
        self._q: queue.Queue = queue.Queue(maxsize=maxsize)
        self._closed = threading.Event()
        self._error: BaseException | None = None

    def push(self, points, stamp: float, times: np.ndarray | None = None) -> bool:
        """Offers one cloud; returns False (and drops it) when the stream is closed or its buffer full."""
        if self._closed.is_set():
            return False
        pts = np.ascontiguousarray(np.asarray(points)[:, :3], dtype=np.float32)
        received = time.monotonic() - max(0.0, self.clock() - float(stamp))
        try:
            self._q.put_nowait(StreamFrame(pts, float(stamp), self.topic, self.frame_id, times, received))
            return True
        except queue.Full:
            return False

    def close(self):
        self._closed.set()

    stop = close

    def fail(self, error: BaseException):
        """Ends the stream with ``error``: :meth:`frames` raises it once the clouds pushed before are read
        (a producer thread that cannot go on must not leave the consumer waiting forever)."""
        if self._error is None:
            self._error = error
        self._closed.set()

    def frames(self) -> Iterator[StreamFrame]:
        while True:
            try:
                yield self._q.get(timeout=0.05)
            except queue.Empty:
                if self._closed.is_set():
                    if self._error is not None:
                        raise self._error from None
                    return


class Ros2Source:
    """A sensor_msgs/PointCloud2 topic of a running ROS 2 system (needs a sourced ROS 2 with rclpy)."""

    def __init__(self, topic: str, node_name: str = "rptrack_live"):
        try:
            import rclpy  # noqa: F401
            from sensor_msgs.msg import PointCloud2  # noqa: F401
        except ImportError:
            raise RuntimeError("a ROS 2 topic source needs rclpy: source your ROS 2 installation "
                               "(e.g. `source /opt/ros/humble/setup.bash`) and run rptrack from that shell") from None
        self.topic, self.node_name = topic, node_name
        self._driver = DriverSource(topic=topic, clock=self._now)
        self._node = None
        self.skipped = 0  # clouds with nothing to track (empty, all NaN)

    def _now(self) -> float:
        return self._node.get_clock().now().nanoseconds * 1e-9 if self._node is not None else time.time()

    def frames(self) -> Iterator[StreamFrame]:
        import rclpy
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import PointCloud2

        rclpy.init()
        self._node = rclpy.create_node(self.node_name)
        self._node.create_subscription(PointCloud2, self.topic, self.on_cloud, qos_profile_sensor_data)
        spin = threading.Thread(target=self._spin, args=(rclpy.spin,), daemon=True)
        spin.start()
        try:
            yield from self._driver.frames()
        finally:
            self._node.destroy_node()
            rclpy.shutdown()

    def on_cloud(self, msg):
        """The subscription's callback: decodes one PointCloud2 and pushes it to the stream.

        It must never raise: rclpy's executor re-raises a callback's exception in the spin thread, which
        then dies and leaves the stream waiting forever. A cloud with nothing to track (empty, all NaN: a
        ToF camera that sees nothing) is counted and warned about; any other error ends the stream with a
        one-line message, which the live run reports after completing its outputs.
        """
        from rptrack.io.pointcloud2 import decode_pointcloud2

        try:
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            points, times = decode_pointcloud2(msg, stamp=stamp)
        except SkipFrame as e:
            self.skipped += 1
            if self.skipped == 1 or self.skipped % 100 == 0:
                log.warning("%s: skipped %d cloud(s) with nothing to track (latest: %s)", self.topic, self.skipped, e)
            return
        except Exception as e:  # noqa: BLE001 - any decoding failure ends the run with its message
            self._driver.fail(RecordingError(f"{self.topic}: cannot decode a PointCloud2 message: {e}"))
            return
        self._driver.frame_id = msg.header.frame_id
        self._driver.push(points, stamp, times)

    def _spin(self, spin):
        try:
            spin(self._node)
        except Exception as e:  # noqa: BLE001 - the executor died: end the stream instead of hanging
            self._driver.fail(RecordingError(f"{self.topic}: the ROS 2 executor stopped: {e}"))

    def stop(self):
        self._driver.close()

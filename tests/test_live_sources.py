"""Live sources that fail: a ROS 2 callback must never kill the spin thread, a dead producer must end the run.

rclpy is not installed here: a stand-in module delivers the messages through the subscription callback the
way ``rclpy.spin`` does, and re-raises a callback's exception in the spin thread as its executor does.
"""

from __future__ import annotations

import sys
import threading
import types

import numpy as np
import pytest

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.io.frames import RecordingError
from rptrack.live import DriverSource, LiveTracker
from rptrack.live.runner import LATENCY_WINDOW, LiveStats
from rptrack.sim import iter_frames, turtlebot_scenario

FIELDS = [("x", 0, 7, 1), ("y", 4, 7, 1), ("z", 8, 7, 1)]


def _msg(points, stamp: float, fields=FIELDS):
    pts = np.ascontiguousarray(points, np.float32)
    header = types.SimpleNamespace(stamp=types.SimpleNamespace(sec=int(stamp), nanosec=int(round(stamp % 1 * 1e9))),
                                   frame_id="cam")
    return types.SimpleNamespace(header=header, fields=fields, point_step=12, row_step=12 * len(pts), width=len(pts),
                                 height=1, data=pts.tobytes(), is_bigendian=False)


class _FakeNode:
    def __init__(self):
        self.callback = None

    def create_subscription(self, _type, _topic, callback, _qos):
        self.callback = callback

    def get_clock(self):
        return types.SimpleNamespace(now=lambda: types.SimpleNamespace(nanoseconds=0))

    def destroy_node(self):
        pass


def _fake_ros(monkeypatch, messages, crash: BaseException | None = None):
    """Installs stand-ins for rclpy and sensor_msgs; spin() delivers ``messages``, then raises ``crash``
    (the executor dying) or blocks until shutdown like the real one."""
    node = _FakeNode()
    done = threading.Event()
    rclpy = types.ModuleType("rclpy")
    rclpy.init = lambda: None
    rclpy.create_node = lambda name: node
    rclpy.shutdown = done.set

    def spin(n):
        for m in messages:
            n.callback(m)  # an exception here propagates out of spin, as in SingleThreadedExecutor.spin_once
        if crash is not None:
            raise crash
        done.wait(10.0)

    rclpy.spin = spin
    qos = types.ModuleType("rclpy.qos")
    qos.qos_profile_sensor_data = None
    msgs = types.ModuleType("sensor_msgs.msg")
    msgs.PointCloud2 = object
    sensor_msgs = types.ModuleType("sensor_msgs")
    sensor_msgs.msg = msgs
    for name, mod in {"rclpy": rclpy, "rclpy.qos": qos, "sensor_msgs": sensor_msgs, "sensor_msgs.msg": msgs}.items():
        monkeypatch.setitem(sys.modules, name, mod)


def _run_with_timeout(runner: LiveTracker, timeout: float = 20.0):
    result: dict = {}

    def target():
        try:
            result["stats"] = runner.run()
        except BaseException as e:  # noqa: BLE001 - handed to the test
            result["error"] = e

    th = threading.Thread(target=target, daemon=True)
    th.start()
    th.join(timeout)
    if th.is_alive():
        runner.stop()
        pytest.fail("the live run did not end")
    return result


@pytest.fixture(scope="module")
def clouds():
    return [(p, s) for p, s in iter_frames(turtlebot_scenario("square", duration=2.0, seed=2))][:6]


def test_an_empty_cloud_is_skipped_and_a_broken_one_ends_the_run(monkeypatch, clouds):
    from rptrack.live.sources import Ros2Source

    nan = np.full((4, 3), np.nan, np.float32)
    messages = [_msg(clouds[0][0], clouds[0][1]), _msg(nan, clouds[1][1]), _msg(clouds[2][0], clouds[2][1]),
                _msg(clouds[3][0], clouds[3][1], fields=[("x", 0, 7, 1)]),  # no y, z: cannot be decoded
                _msg(clouds[4][0], clouds[4][1])]
    _fake_ros(monkeypatch, messages)
    src = Ros2Source("/cam/points")
    tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], TrackerConfig(), history=False)
    closed = []
    sink = type("Sink", (), {"__call__": lambda self, *a: None, "close": lambda self: closed.append(True)})()
    runner = LiveTracker(tracker, src, ["/cam/points"], sinks=[sink])
    result = _run_with_timeout(runner)
    err = result.get("error")
    assert isinstance(err, RecordingError), result
    assert "/cam/points" in str(err) and "\n" not in str(err)
    assert src.skipped == 1
    assert runner.stats.processed == 2  # the two good clouds before the broken one
    assert closed == [True]  # the sinks were closed: their files are complete


def test_a_dying_executor_ends_the_run_instead_of_hanging(monkeypatch, clouds):
    from rptrack.live.sources import Ros2Source

    _fake_ros(monkeypatch, [_msg(clouds[0][0], clouds[0][1])], crash=RuntimeError("context invalid"))
    src = Ros2Source("/lidar")
    tracker = Tracker([RobotModel("turtlebot", 0.36, 0.354, 0.354)], TrackerConfig(), history=False)
    result = _run_with_timeout(LiveTracker(tracker, src, ["/lidar"]))
    assert isinstance(result.get("error"), RecordingError)
    assert "executor stopped: context invalid" in str(result["error"])


def test_a_driver_source_that_fails_ends_the_stream_after_its_clouds(clouds):
    src = DriverSource()
    src.push(*clouds[0])
    src.fail(RecordingError("driver: device unplugged"))
    got = []
    with pytest.raises(RecordingError, match="unplugged"):
        for f in src.frames():
            got.append(f)
    assert len(got) == 1


def test_latency_percentiles_use_a_bounded_window_and_the_maximum_the_whole_run():
    stats = LiveStats()
    stats.add_latency(5.0)
    for _ in range(LATENCY_WINDOW + 10):
        stats.add_latency(0.01)
    assert len(stats.latencies) == LATENCY_WINDOW
    assert stats.percentile(99) == pytest.approx(0.01)
    assert stats.worst == 5.0 and "max 5000.0 ms" in stats.line()


def test_a_live_replay_of_raw_tof_data_filters_flying_pixels_as_track_does(tmp_path):
    """A ToF camera without its driver's filter (a third of the depth-edge pixels mixed), replayed live: the
    default profile's flying-pixel filter runs per message as in `rptrack track`, so the robot is tracked."""
    import warnings

    from rptrack.io.frames import RecordingWarning
    from rptrack.live import ReplaySource
    from rptrack.sim import ground_truth
    from rptrack.sim.bag import write_bag
    from rptrack.sim.camera import ToFCamera
    from rptrack.sim.scenarios import make_scenario

    sc = make_scenario("tof_turtlebot_square", duration=8.0, resolution=(176, 144))
    sc.cameras = [c.raw() if isinstance(c, ToFCamera) else c for c in sc.cameras]
    write_bag(sc, tmp_path / "raw", "mcap", organised=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RecordingWarning)
        src, topics, poses, _ = ReplaySource.open(tmp_path / "raw", rate=50.0)
        tracker = Tracker([sc.robot.model], TrackerConfig(), viewpoints=[c.position for c in sc.cameras],
                          history=False)
        got = []
        runner = LiveTracker(tracker, src, topics, poses, max_pending=100,
                             sinks=[lambda stamp, tr, ps: got.extend(ps)])
        runner.run()
    assert runner.raw.stats.organised == runner.stats.processed == 40
    assert runner.raw.stats.flying > 0
    err = np.linalg.norm(np.array([p.position for p in got]) - ground_truth(sc, [p.stamp for p in got])[:, 1:4],
                         axis=1)
    assert len(got) >= 30 and np.sqrt(np.mean(err**2)) < 0.03

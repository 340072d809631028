"""Live tracking: replay at an accelerated rate, the drop policy, clean shutdown, the driver API and the
optional sinks."""

from __future__ import annotations

import _thread
import sys
import threading
import time

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.cli import app
from rptrack.io.tum import read_tum
from rptrack.live import DriverSource, LiveTracker, ReplaySource
from rptrack.live.sinks import TumSink
from rptrack.sim import iter_frames, turtlebot_scenario
from rptrack.sim.bag import write_bag

TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    root = tmp_path_factory.mktemp("live")
    write_bag(turtlebot_scenario("square", duration=10.0, seed=3), root / "rec", "mcap")
    return root / "rec"


def runner_for(bag, rate, sinks=(), max_pending=2):
    src, topics, poses, _ = ReplaySource.open(bag, rate=rate)
    tracker = Tracker([TURTLEBOT], TrackerConfig())
    return LiveTracker(tracker, src, topics, poses, sinks=sinks, max_pending=max_pending)


def test_replay_follows_the_recording_clock_and_accounts_latency(bag, tmp_path):
    """Every frame tracked (a queue that holds them all: whether the tracker keeps up is for
    benches/bench_live.py, not a test on a shared machine), at the recording's pace, each with a latency."""
    sink = TumSink({"turtlebot": tmp_path / "t.tum"})
    t0 = time.monotonic()
    stats = runner_for(bag, rate=10.0, sinks=[sink], max_pending=100).run()
    wall = time.monotonic() - t0
    assert stats.received == 50 and stats.processed == 50 and stats.dropped == 0
    assert wall >= 0.95 * 9.8 / 10.0, "the replay must follow the recording's clock"
    lat = np.array(stats.latencies)
    assert len(lat) == 50 and (lat >= 0).all()
    assert stats.worst == lat.max() and stats.percentile(50) <= stats.worst
    assert len(read_tum(tmp_path / "t.tum")) == stats.poses > 10


def test_a_slow_consumer_drops_the_oldest_frames(bag):
    seen = []

    def slow(stamp, tracker, poses):
        seen.append(stamp)
        time.sleep(0.03)

    stats = runner_for(bag, rate=20.0, sinks=[slow], max_pending=1).run()  # a frame every 10 ms
    assert stats.dropped > 10
    assert stats.processed + stats.dropped == stats.received == 50
    assert seen == sorted(seen), "frames are processed in stamp order"
    # Latency stays bounded instead of growing with the backlog.
    assert max(stats.latencies) < 0.2


def test_ctrl_c_stops_cleanly_with_complete_tum(bag, tmp_path):
    out = tmp_path / "c.tum"
    runner = runner_for(bag, rate=1.0, sinks=[TumSink({"turtlebot": out})])
    threading.Timer(5.0, _thread.interrupt_main).start()
    with pytest.raises(KeyboardInterrupt):
        runner.run()
    rows = read_tum(out)  # every line complete (8 numbers) or read_tum would raise
    assert len(rows) == runner.stats.poses > 0


def test_driver_api(tmp_path):
    t_start = time.time()

    def sensor_clock():  # the simulated sensor runs ten times faster than the wall clock
        return 10.0 * (time.time() - t_start)

    src = DriverSource(frame_id="cam", clock=sensor_clock)
    tracker = Tracker([TURTLEBOT], TrackerConfig())
    runner = LiveTracker(tracker, src, [src.topic])  # simulated clouds are in a z-up world frame already
    frames = list(iter_frames(turtlebot_scenario("square", duration=8.0, seed=4)))

    def driver():
        for points, stamp in frames:
            while sensor_clock() < stamp:
                time.sleep(0.002)
            assert src.push(points, stamp)
        src.close()

    threading.Thread(target=driver, daemon=True).start()
    stats = runner.run()
    assert stats.processed == len(frames) - stats.dropped and stats.poses > 5
    assert 0 <= stats.percentile(50) < np.inf  # measured, not judged: latency is bench_live's (no timing here)
    assert not src.push(frames[0][0], time.time()), "a closed source refuses frames"


def test_optional_sinks_and_sources_say_what_is_missing(monkeypatch):
    monkeypatch.setitem(sys.modules, "rclpy", None)
    from rptrack.live.sinks import Ros2PoseSink
    from rptrack.live.sources import Ros2Source

    with pytest.raises(RuntimeError, match="rclpy"):
        Ros2Source("/points")
    with pytest.raises(RuntimeError, match="rclpy"):
        Ros2PoseSink("world", ["turtlebot"])
    monkeypatch.setitem(sys.modules, "rerun", None)
    from rptrack.live.sinks import RerunSink
    from rptrack.viz import ViewUnavailable

    with pytest.raises(ViewUnavailable, match="rerun-sdk"):
        RerunSink()
    monkeypatch.setitem(sys.modules, "foxglove", None)
    from rptrack.live.sinks import FoxgloveSink

    with pytest.raises(RuntimeError, match="foxglove-sdk"):
        FoxgloveSink()
    res = CliRunner().invoke(app, ["live", "ros2:/points", "-m", "turtlebot"])
    assert res.exit_code != 0 and "rclpy" in res.stderr and len(res.stderr.strip().splitlines()) == 1


def test_foxglove_sink_records_its_channels(bag, tmp_path):
    pytest.importorskip("foxglove")
    from mcap.reader import make_reader

    from rptrack.live.sinks import FoxgloveSink

    sink = FoxgloveSink(port=0, mcap=tmp_path / "fox.mcap")
    stats = runner_for(bag, rate=20.0, sinks=[sink]).run()
    with open(tmp_path / "fox.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    counts = {c.topic: summary.statistics.channel_message_counts.get(i) for i, c in summary.channels.items()}
    assert counts["/rptrack/points"] == stats.processed and counts["/rptrack/turtlebot/pose"] == stats.poses


def test_live_command_on_a_recording(bag, tmp_path):
    # A queue that holds the whole replay: every frame is tracked however busy the machine is (the drop
    # policy has its own test), so the count below does not depend on speed.
    res = CliRunner().invoke(app, ["live", str(bag), "-m", "turtlebot", "--rate", "20", "--max-pending", "100",
                                   "-o", str(tmp_path / "l.tum")])
    assert res.exit_code == 0, res.output + res.stderr
    assert "summary: 50 frames" in res.output and "dropped" in res.output
    assert len(read_tum(tmp_path / "l.tum")) > 10

"""What the tracker saw: the scene of each frame (points by stage, clusters with their shape errors and
whether they were accepted), and the .rrd file `track --rrd` / `live --rrd` write, read back with rerun's
own reader."""

from __future__ import annotations

import sys
from collections import Counter

import numpy as np
import pytest
from typer.testing import CliRunner

from rptrack import RobotModel, Tracker, TrackerConfig
from rptrack.cli import app
from rptrack.sim import iter_frames, turtlebot_scenario
from rptrack.sim.bag import write_bag
from rptrack.tracking.errors import static_error
from rptrack.viz import Watcher, frame_scene

runner = CliRunner()
BOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    sc = turtlebot_scenario("square", duration=6.0, seed=3)
    path = tmp_path_factory.mktemp("view") / "square.bag"
    write_bag(sc, path, "ros1")
    return path


def test_each_frame_shows_every_point_and_cluster_as_the_pipeline_took_them():
    sc = turtlebot_scenario("square", duration=6.0, seed=1)
    cfg = TrackerConfig()
    assert cfg.ground.outlier_radius is None  # then every input point is ground, background or foreground
    tracker = Tracker([BOT], cfg, viewpoints=[c.position for c in sc.cameras])
    watch = Watcher(tracker)
    accepted_frames = 0
    for points, stamp in iter_frames(sc):
        poses = tracker.process(points, stamp)
        ground_input, clusters = watch.take()
        assert ground_input is tracker.last_cloud and clusters is not None
        scene = frame_scene(stamp, tracker, poses, ground_input, clusters)
        n_in = len(ground_input)
        if scene.ground is not None:
            assert len(scene.ground) + len(scene.background) + len(scene.foreground) == n_in
            normal, offset = tracker.ground.plane
            assert np.all(np.abs(scene.ground @ normal + offset) <= cfg.ground.removal_distance + 1e-5)
        assert len(scene.foreground) == int(np.count_nonzero(tracker.last_foreground))
        # Every cluster the clustering made is shown, with its error against the model as the tracker's
        # error function gives it (the better of its own box and its box extended to the floor).
        assert len(scene.clusters) >= len(clusters)
        for c in scene.clusters:
            own = float(static_error(c.dims[None], BOT.dims, cfg.tracking.min_box_dim)[0])
            assert c.errors["turtlebot"] <= own + 1e-12  # the floor-extended box can only fit better
            if c.status == "candidate":
                assert c.track is not None and c.errors["turtlebot"] < cfg.tracking.max_model_error
            if c.status == "rejected" and c.track is not None:
                assert c.errors["turtlebot"] >= cfg.tracking.max_model_error
        # A published pose is the accepted cluster of its own track, and only that one.
        accepted = [c for c in scene.clusters if c.status == "accepted"]
        assert [c.track for c in accepted] == [p.track_id for p in poses]
        assert [c.robot for c in accepted] == [p.robot for p in poses]
        if accepted:
            accepted_frames += 1
            assert "turtlebot" in scene.robots and "accepted" in accepted[0].label
            np.testing.assert_allclose(scene.robots["turtlebot"][2], BOT.dims)
        assert {t[0] for t in scene.tracks} == {t.id for t in tracker.tracks.tracks if t.updated}
    assert accepted_frames > 20


def _read(rrd) -> tuple[Counter, dict]:
    from rerun.chunk import RrdReader

    rows, data = Counter(), {}
    for chunk in RrdReader(rrd).stream():
        rows[chunk.entity_path] += chunk.num_rows
        data.setdefault(chunk.entity_path, []).append(chunk.to_record_batch().to_pydict())
    return rows, data


def _column(data, entity, name):
    return [v for batch in data.get(entity, []) for v in batch.get(name, []) if v is not None]


def test_track_writes_the_view_to_an_rrd_file(bag, tmp_path):
    pytest.importorskip("rerun.chunk", reason="rerun-sdk with the chunk reader (0.25+) reads the file back")
    rrd = tmp_path / "view" / "track.rrd"
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(tmp_path / "t.tum"), "--rrd", str(rrd)])
    assert res.exit_code == 0, res.output + res.stderr
    assert f"view: {rrd}" in res.stdout
    rows, data = _read(rrd)
    frames = 30
    for entity in ("/world/points/ground", "/world/points/background", "/world/points/foreground",
                   "/world/clusters", "/world/tracks"):
        assert rows[entity] == frames, (entity, rows[entity])
    assert rows["/world/sensors/sensor0_points"] >= 1  # the sensor's pose, logged once
    poses = rows["/world/robots/turtlebot/box"]
    assert poses > 0.8 * frames and rows["/robots/turtlebot/shape_error"] == poses
    labels = [label for batch in _column(data, "/world/clusters", "Boxes3D:labels") for label in batch]
    assert sum("turtlebot" in lab and "accepted" in lab for lab in labels) == poses
    assert all(lab.startswith(("track ", "no track")) for lab in labels)
    strips = _column(data, "/world/robots/turtlebot/trajectory", "LineStrips3D:strips")
    assert len(strips[-1][0]) == poses  # the path so far: one point per pose
    errors = [v for batch in _column(data, "/robots/turtlebot/shape_error", "Scalars:scalars") for v in batch]
    assert len(errors) == poses and max(errors) < TrackerConfig().tracking.max_model_error


def test_live_writes_the_same_view(bag, tmp_path):
    pytest.importorskip("rerun.chunk", reason="rerun-sdk with the chunk reader (0.25+) reads the file back")
    rrd = tmp_path / "live.rrd"
    res = runner.invoke(app, ["live", str(bag), "-m", "turtlebot", "--rate", "50", "--rrd", str(rrd), "-q"])
    assert res.exit_code == 0, res.output + res.stderr
    rows, _ = _read(rrd)
    processed = int(res.stdout.split("summary: ")[1].split(" frames")[0])
    assert rows["/world/points/foreground"] == rows["/world/clusters"] == processed
    assert rows["/world/points/ground"] >= processed - 1 and rows["/world/sensors/sensor0_points"] >= 1


def test_track_view_without_rerun_is_one_line(bag, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "rerun", None)
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(tmp_path / "t.tum"), "--view"])
    assert res.exit_code != 0
    assert res.stderr.strip() == "rptrack: error: the 3-D view needs rerun-sdk: pip install rerun-sdk"
    assert not list(tmp_path.iterdir())  # nothing tracked, nothing written


def test_an_rrd_that_cannot_be_written_is_one_line(bag, tmp_path):
    pytest.importorskip("rerun")
    (tmp_path / "file").write_text("x")
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(tmp_path / "t.tum"),
                              "--rrd", str(tmp_path / "file" / "v.rrd")])
    assert res.exit_code != 0 and res.stderr.startswith("rptrack: error: ")
    assert len(res.stderr.strip().splitlines()) == 1 and "Traceback" not in res.stderr


def test_the_view_renders_without_the_viewer(bag, tmp_path):
    """scripts/render_view.py draws a frame of an .rrd with matplotlib (docs/view.png is made this way)."""
    pytest.importorskip("rerun.chunk", reason="rerun-sdk with the chunk reader (0.25+) reads the file back")
    import importlib.util
    from pathlib import Path

    rrd = tmp_path / "v.rrd"
    res = runner.invoke(app, ["track", str(bag), "-m", "turtlebot", "-o", str(tmp_path / "t.tum"), "--rrd", str(rrd)])
    assert res.exit_code == 0
    spec = importlib.util.spec_from_file_location("render_view", Path(__file__).parents[1] / "scripts" /
                                                  "render_view.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    static, timed = module.read(rrd)
    assert len({t for t, _ in timed["/world/clusters"]}) == 30 and "/world/sensors/sensor0_points" in static
    module.render(rrd, tmp_path / "v.png", at=3.0)
    assert (tmp_path / "v.png").stat().st_size > 20_000


def test_foxglove_sends_the_same_clusters(tmp_path):
    pytest.importorskip("foxglove")
    from mcap.reader import make_reader

    from rptrack.live.sinks import FoxgloveSink

    sc = turtlebot_scenario("square", duration=3.0, seed=4)
    tracker = Tracker([BOT], TrackerConfig(), viewpoints=[c.position for c in sc.cameras])
    sink = FoxgloveSink(port=0, mcap=tmp_path / "fox.mcap").attach(tracker)
    frames = 0
    try:
        for points, stamp in iter_frames(sc):
            sink(stamp, tracker, tracker.process(points, stamp))
            frames += 1
    finally:
        sink.close()
    with open(tmp_path / "fox.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    channels = {c.topic: (i, summary.schemas[c.schema_id].name) for i, c in summary.channels.items()}
    i, schema = channels["/rptrack/clusters"]
    assert schema == "foxglove.SceneUpdate" and summary.statistics.channel_message_counts[i] == frames

"""Threads (issue 12): the kernels and the whole pipeline give the same results with 1 and N threads.

The data-parallel paths run only on inputs past a size threshold (8192 points; 2^19 for the streaming
passes) and inside a pool of more than one thread, so the frames here are simulated ToF frames of about 40k
points (tiled past 2^19 for the streaming kernels) and the parallel runs use 2 and 3 threads whatever the
machine's core count (a pool may have more threads than cores).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from rptrack import RobotModel, Tracker, TrackerConfig, _core
from rptrack.sim import iter_frames, turtlebot_scenario

TURTLEBOT = RobotModel("turtlebot", 0.36, 0.354, 0.354)


@pytest.fixture(scope="module")
def frames():
    sc = turtlebot_scenario("square", duration=6.0, resolution=(264, 215), seed=3)
    return list(iter_frames(sc))


def with_threads(n, f, *args, **kwargs):
    _core.set_threads(n)
    try:
        return f(*args, **kwargs)
    finally:
        _core.set_threads(0)


def assert_same(a, b):
    """Equal results: tuples and arrays element by element, exactly."""
    if isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            assert_same(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b or (a != a and b != b)  # NaN boxes of empty clusters


def test_thread_setting_is_checked_and_per_thread():
    import threading

    _core.set_threads(3)
    seen = []
    t = threading.Thread(target=lambda: seen.append(_core.get_threads()))
    t.start()
    t.join()
    assert _core.get_threads() == 3 and seen == [0], "another Python thread keeps its own setting"
    with pytest.raises(ValueError, match="threads must be >= 0"):
        _core.set_threads(-1)
    assert _core.resolve_threads(0) >= 1 and _core.resolve_threads(5) == 5
    with pytest.raises(ValueError):
        TrackerConfig(threads=-1)
    assert TrackerConfig().threads == 0


def test_background_model_is_the_same_with_any_thread_count(frames):
    clouds = [np.ascontiguousarray(p, np.float32) for p, _ in frames[:8]]
    assert len(clouds[0]) > 30_000
    for matching in ("reference", "nearest"):
        runs = []
        for n in (1, 2, 3):
            model = _core.BackgroundModel(matching=matching)
            masks = [with_threads(n, model.process, c, 0.2 * k) for k, c in enumerate(clouds)]
            runs.append((masks, model.points(), model.probabilities()))
        assert any(m.any() for m in runs[0][0][1:]), "the robot is foreground"
        assert_same(runs[1], runs[0])
        assert_same(runs[2], runs[0])


def test_per_point_kernels_are_the_same_with_any_thread_count(frames):
    # Fourteen copies of a frame side by side (about 600k points): streaming passes (floor cut, crop, cell
    # coordinates) go parallel only past 2^19 points.
    one_frame = np.asarray(frames[4][0], np.float32)
    pts = np.ascontiguousarray(np.concatenate([one_frame + np.float32([7.0 * k, 0, 0]) for k in range(14)]))
    assert len(pts) > 1 << 19
    fg = np.zeros(len(pts), bool)
    fg[::97] = True
    plane = ((0.0, 0.0, 1.0), -0.02)
    labels = (np.floor(pts[:, 0] / 1.0) + 4 * np.floor(pts[:, 1] / 1.0)).astype(np.int32)
    labels -= labels.min()
    n_clusters = int(labels.max()) + 1
    calls = {
        "voxel": lambda: _core.voxel_downsample(pts, 0.05),
        "voxel_labeled": lambda: _core.voxel_downsample_labeled(pts, fg, 0.05),
        "voxel_slots": lambda: _core.voxel_downsample_slots(pts, 0.05),
        "keep_mask": lambda: _core.ground_keep_mask(pts, *plane, 0.1, 0.05),
        "remove_ground": lambda: _core.remove_ground(pts, *plane, 0.1, 0.05),
        "outliers": lambda: _core.radius_outlier_mask(pts, 0.05, 3),
        "boxes_pca": lambda: _core.cluster_boxes(pts, labels, n_clusters, "pca"),
        "boxes_min_area": lambda: _core.cluster_boxes(pts, labels, n_clusters, "min_area"),
        "grow_near": lambda: _core.grow_near(pts, (2.0, 1.5, 0.2), (0.4, 0.4, 0.4), 0.3, 0.2, 0.1),
    }
    for name, call in calls.items():
        one = with_threads(1, call)
        for n in (2, 3):
            assert_same(with_threads(n, call), one), name
    kept = with_threads(2, calls["remove_ground"])
    assert 0 < len(kept) < len(pts), "the floor cut removed something, not everything"


def test_clusters_are_the_same_with_any_thread_count(frames):
    pts = np.ascontiguousarray(frames[4][0], np.float32)
    vox = _core.voxel_downsample(pts[pts[:, 2] > 0.05], 0.05)
    rng = np.random.default_rng(0)
    for fg in (rng.random(len(vox)) < 0.02, np.ones(len(vox), bool)):
        for validity in ("early_stop", "component"):
            one = with_threads(1, _core.grow_clusters, vox, fg, 0.2, 0.5, validity)
            assert_same(with_threads(2, _core.grow_clusters, vox, fg, 0.2, 0.5, validity), one)


def test_all_foreground_clusters_are_the_connected_components(frames):
    """Every point foreground (the shape search): the clusters are the components of the radius graph,
    numbered by their lowest point, as a cKDTree pair search and scipy's connected_components find them."""
    pts = np.ascontiguousarray(frames[2][0], np.float32)
    vox = _core.voxel_downsample(pts[pts[:, 2] > 0.05], 0.05)
    for radius in (0.07, 0.2):
        labels, valid, n_fg, n_total = _core.grow_clusters(vox, np.ones(len(vox), bool), radius, 0.5, "component")
        pairs = cKDTree(vox.astype(np.float64)).query_pairs(radius * 1.0001, output_type="ndarray")
        d2 = ((vox[pairs[:, 0]] - vox[pairs[:, 1]]) ** 2).sum(axis=1, dtype=np.float32)
        pairs = pairs[d2 <= np.float32(radius) * np.float32(radius)]
        from scipy.sparse import coo_matrix

        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(vox), len(vox)))
        n, comp = connected_components(graph, directed=False)
        # Number scipy's components by their lowest point.
        first = np.full(n, len(vox))
        np.minimum.at(first, comp, np.arange(len(vox)))
        rank = np.empty(n, np.int64)
        rank[np.argsort(first)] = np.arange(n)
        assert n > 3
        np.testing.assert_array_equal(labels, rank[comp])
        assert valid.all() and (n_fg == n_total).all()
        np.testing.assert_array_equal(n_total, np.bincount(rank[comp]))


@pytest.mark.parametrize("profile", ["paper", "default"])
def test_whole_pipeline_poses_are_the_same_with_one_and_more_threads(frames, profile):
    def run(threads):
        tracker = Tracker([TURTLEBOT], TrackerConfig(profile=profile, threads=threads))
        poses = [p for points, stamp in frames for p in tracker.process(points, stamp)]
        return [(p.stamp, tuple(p.position), p.yaw, tuple(p.dims)) for p in poses]

    one = run(1)
    assert len(one) >= 5
    assert run(2) == one
    assert run(3) == one


def test_a_standing_robot_is_found_by_its_shape_the_same_with_threads():
    """The default profile's whole-cloud shape search (every point foreground) finds a robot that never
    moves; the clusters it compares come from the components kernel, with 1 thread or 2."""
    sc = turtlebot_scenario("static", duration=2.4, resolution=(264, 215), seed=2)
    frames = list(iter_frames(sc))

    def run(threads):
        tracker = Tracker([TURTLEBOT], TrackerConfig(threads=threads))
        return [(p.stamp, tuple(p.position)) for pts, st in frames for p in tracker.process(pts, st)]

    one = run(1)
    assert len(one) >= 3, "found by its shape"
    truth = np.asarray(sc.path(frames[-1][1]))[:2]  # the static path's (x, y, yaw)
    assert np.linalg.norm(np.asarray(one[-1][1][:2]) - truth) < 0.1
    assert run(2) == one


def test_cli_threads_option(tmp_path):
    """`rptrack track --threads N` writes the same trajectory for 1 and 2 threads; a bad count is one line."""
    from typer.testing import CliRunner

    from rptrack.cli import app

    def run(*args):
        return CliRunner().invoke(app, [str(a) for a in args], catch_exceptions=False)

    sim = tmp_path / "sim"
    res = run("simulate", "tof_turtlebot_square", "-o", sim, "--duration", "5")
    assert res.exit_code == 0, res.output
    outs = []
    for n in (1, 2):
        out = tmp_path / f"t{n}.tum"
        res = run("track", sim / "recording", "-m", "turtlebot", "-o", out, "--threads", n, "-q", "--no-progress")
        assert res.exit_code == 0, res.output + res.stderr
        outs.append([ln for ln in out.read_text().splitlines() if not ln.startswith("#")])
    assert len(outs[0]) > 5 and outs[0] == outs[1]
    for bad in ("0", "-2", "300"):
        res = run("track", sim / "recording", "-m", "turtlebot", "-o", tmp_path / "x.tum", "--threads", bad)
        assert res.exit_code == 2 and "--threads must be 1 to 256" in res.stderr, res.stderr
        assert len(res.stderr.strip().splitlines()) == 1
    res = run("live", sim / "recording", "-m", "turtlebot", "--threads", "0")
    assert res.exit_code == 2 and "--threads must be 1 to 256" in res.stderr


def test_a_forked_child_gets_its_own_threads(frames):
    """A process forked after the kernels' threads started (multiprocessing's fork) runs parallel kernels
    too, instead of waiting for threads it does not have."""
    import multiprocessing as mp

    cloud = np.ascontiguousarray(frames[3][0], np.float32)
    model = _core.BackgroundModel()
    with_threads(2, model.process, cloud, 0.0)
    want = with_threads(2, model.process, cloud, 0.2)  # the pool of 2 exists now
    ctx = mp.get_context("fork")
    with ctx.Pool(1) as pool:
        got = pool.apply_async(_fresh_background_mask, (cloud,)).get(timeout=60)
    np.testing.assert_array_equal(got, want)


def _fresh_background_mask(cloud):
    _core.set_threads(2)
    model = _core.BackgroundModel()
    model.process(cloud, 0.0)
    return model.process(cloud, 0.2)
